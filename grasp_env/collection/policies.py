"""Grasp policies that read an RGBD image: the paper's quasi-random policy and an analytic baseline.

A policy is called as ``policy(observation, info, rng) -> action`` with the env's reset observation and info
(``depth``, ``intrinsics``, ``extrinsics``) and a ``numpy.random.Generator``, its only source of randomness; it
returns the normalised action (float32, shape (3,)) of :mod:`grasp_env.conventions`, or raises
:class:`NoGraspError` (:class:`NoObjectFoundError` when it sees no object) when it has no grasp to propose.
Objects are found by segmenting the image against the table (:func:`object_components`). Why each threshold is
what it is, and how selective search picks its box: docs/design/policies.md.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass
from typing import Any, NamedTuple, Protocol

import cv2
import numpy as np

from grasp_env.conventions import action_to_pixel, near_grasps, pixel_centres, pixel_to_action, wrap_angle
from grasp_env.errors import UserError
from grasp_env.sim.camera import deproject
from grasp_env.validate import check_choice, check_int

#: A surface this far above the table plane (m) or more is an object, not the table.
OBJECT_MIN_HEIGHT = 0.005
#: A pixel whose colour differs from the table's by more than this (max over R, G, B, 0-255) is an object.
COLOUR_TOLERANCE = 30
BOX_METHODS = ("segmentation", "selective_search")
#: Which box among several objects (QuasiRandomPolicy.boxes) and which object first (PrincipalAxisPolicy.order).
BOX_CHOICES = ("largest", "per_object", "all")
OBJECT_ORDERS = ("largest", "highest")
#: A component other than the largest is an object when it covers at least this fraction of the image.
MIN_COMPONENT_FRACTION = 0.001
#: The height jump (m) that separates touching objects in clutter (``split_jump``; docs/design/policies.md).
CLUTTER_SPLIT_JUMP = 0.01
SELECTIVE_SEARCH_MISSING = (
    "box_method='selective_search' needs cv2.ximgproc, which only "
    "opencv-contrib-python-headless has: install the selective_search extra as "
    "scripts/setup.sh does (over opencv-python-headless, same version, --no-deps "
    "--force-reinstall)"
)


class NoGraspError(UserError):
    """A policy has no grasp to propose on this image (in GraspClear-v0: it declines)."""


class NoObjectFoundError(NoGraspError):
    """The image shows no object above the table."""


class SelectiveSearchUnavailableError(UserError, ImportError):
    """Selective search was asked for, but this cv2 has no ``ximgproc`` (opencv-contrib is not installed)."""


class GraspPolicy(Protocol):
    """What the collector and the evaluation call."""

    def __call__(self, observation: np.ndarray, info: Mapping[str, Any], rng: np.random.Generator) -> np.ndarray: ...

    def describe(self) -> dict[str, Any]:
        """A JSON-serialisable description (name and parameters), recorded with the data."""
        ...


class BoundingBox(NamedTuple):
    """An axis-aligned box of whole pixels, as ``cv2.boundingRect`` returns it: columns ``x .. x + width - 1``
    and rows ``y .. y + height - 1``; in continuous pixel coordinates it spans ``[x, x + width] x [y, y + height]``."""

    x: int
    y: int
    width: int
    height: int

    def grown(self, margin: int, image_width: int, image_height: int) -> BoundingBox:
        """The box grown by ``margin`` pixels on every side, cut to the image."""
        x0, y0 = max(self.x - margin, 0), max(self.y - margin, 0)
        x1 = min(self.x + self.width + margin, image_width)
        y1 = min(self.y + self.height + margin, image_height)
        return BoundingBox(x0, y0, x1 - x0, y1 - y0)

    @property
    def area(self) -> int:
        return self.width * self.height

    def iou(self, other: BoundingBox) -> float:
        """Intersection over union of the two boxes' areas (0 for disjoint boxes)."""
        overlap_w = min(self.x + self.width, other.x + other.width) - max(self.x, other.x)
        overlap_h = min(self.y + self.height, other.y + other.height) - max(self.y, other.y)
        overlap = max(overlap_w, 0) * max(overlap_h, 0)
        union = self.area + other.area - overlap
        return overlap / union if union > 0 else 0.0

    def contains(self, pixels: np.ndarray) -> np.ndarray:
        """Whether each continuous pixel ``(..., 2)`` lies in ``[x, x + width] x [y, y + height]``."""
        pixels = np.asarray(pixels, dtype=np.float64)
        u, v = pixels[..., 0], pixels[..., 1]
        return (u >= self.x) & (u <= self.x + self.width) & (v >= self.y) & (v <= self.y + self.height)


# ----------------------------------------------------------------------------------------------------
# Segmentation against the table


def _check_image_inputs(depth: np.ndarray, intrinsics: np.ndarray, extrinsics: np.ndarray) -> tuple[np.ndarray, ...]:
    depth = np.asarray(depth)
    if depth.ndim != 2 or depth.dtype.kind != "f":
        raise ValueError(f"depth: expected an (H, W) float image of metres, got {depth.dtype} {depth.shape}")
    intrinsics = np.asarray(intrinsics, dtype=np.float64)
    extrinsics = np.asarray(extrinsics, dtype=np.float64)
    if intrinsics.shape != (3, 3):
        raise ValueError(f"intrinsics: expected a (3, 3) matrix K, got shape {intrinsics.shape}")
    if extrinsics.shape != (4, 4):
        raise ValueError(f"extrinsics: expected a (4, 4) camera-to-world matrix, got shape {extrinsics.shape}")
    return depth, intrinsics, extrinsics


def surface_heights(depth: np.ndarray, intrinsics: np.ndarray, extrinsics: np.ndarray) -> np.ndarray:
    """The world height z (m) of the surface seen at each pixel centre, (H, W) float64.

    ``depth`` is the metric depth along the optical axis, ``intrinsics`` K in the continuous pixel
    convention, ``extrinsics`` the camera-to-world transform (OpenCV camera frame)."""
    depth, intrinsics, extrinsics = _check_image_inputs(depth, intrinsics, extrinsics)
    return deproject(pixel_centres(*depth.shape), depth, intrinsics, extrinsics)[..., 2]


def largest_component(mask: np.ndarray) -> np.ndarray:
    """The largest 8-connected component of a binary mask (uint8, 1 = in); all zeros if the mask is empty."""
    mask = (np.asarray(mask) > 0).astype(np.uint8)
    count, labels, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
    if count <= 1:
        return np.zeros_like(mask)
    biggest = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
    return (labels == biggest).astype(np.uint8)


def object_pixels(
    rgb: np.ndarray | None,
    depth: np.ndarray,
    intrinsics: np.ndarray,
    extrinsics: np.ndarray,
    min_height: float = OBJECT_MIN_HEIGHT,
    colour_tolerance: int | None = COLOUR_TOLERANCE,
) -> tuple[np.ndarray, np.ndarray]:
    """The pixels of objects (bool (H, W)): higher than ``min_height`` above the table or (when ``rgb`` is given
    and ``colour_tolerance`` is not None) of a colour unlike the table's; and the surface heights (m). The
    table's colour is the median colour of the pixels that lie on the table plane (within ``min_height / 2``);
    "unlike" means more than ``colour_tolerance`` away in some channel."""
    heights = surface_heights(depth, intrinsics, extrinsics)
    candidates = heights > min_height
    if rgb is not None and colour_tolerance is not None:
        rgb = np.asarray(rgb)
        if rgb.shape != heights.shape + (3,):
            raise ValueError(f"rgb: expected shape {heights.shape + (3,)}, got {rgb.shape}")
        # A sparse grid of table pixels is plenty for a median colour, and faster than all of them.
        on_table = np.abs(heights[::3, ::3]) < min_height / 2
        if on_table.any():
            table_colour = np.median(rgb[::3, ::3][on_table], axis=0)
            lower = np.clip(table_colour - colour_tolerance, 0, 255)
            upper = np.clip(table_colour + colour_tolerance, 0, 255)
            candidates |= cv2.inRange(np.ascontiguousarray(rgb, dtype=np.uint8), lower, upper) == 0
    return candidates, heights


def segment_object(
    rgb: np.ndarray | None,
    depth: np.ndarray,
    intrinsics: np.ndarray,
    extrinsics: np.ndarray,
    min_height: float = OBJECT_MIN_HEIGHT,
    colour_tolerance: int | None = COLOUR_TOLERANCE,
) -> np.ndarray:
    """The object's pixels (uint8 mask, 1 = object): the largest 8-connected component of
    :func:`object_pixels`."""
    return largest_component(object_pixels(rgb, depth, intrinsics, extrinsics, min_height, colour_tolerance)[0])


def components(mask: np.ndarray, min_pixels: int) -> list[np.ndarray]:
    """The 8-connected components of a binary mask as uint8 masks, largest first (ties: in label order): the
    largest, and each other of at least ``min_pixels`` pixels. [] for an empty mask."""
    mask = (np.asarray(mask) > 0).astype(np.uint8)
    count, labels, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
    if count <= 1:
        return []
    areas = stats[1:, cv2.CC_STAT_AREA]
    order = 1 + np.argsort(-areas, kind="stable")
    kept = [order[0]] + [label for label in order[1:] if stats[label, cv2.CC_STAT_AREA] >= min_pixels]
    return [(labels == label).astype(np.uint8) for label in kept]


def height_jumps(heights: np.ndarray, objects: np.ndarray, jump: float) -> np.ndarray:
    """The object pixels (bool) whose surface height differs by more than ``jump`` (m) from one of their 4
    neighbours that is an object pixel too (``objects``, bool): the seams between objects, not their borders with
    the table (which would take thin objects away)."""
    edges = np.zeros(heights.shape, dtype=bool)
    vertical = (np.abs(np.diff(heights, axis=0)) > jump) & objects[1:] & objects[:-1]
    horizontal = (np.abs(np.diff(heights, axis=1)) > jump) & objects[:, 1:] & objects[:, :-1]
    edges[1:] |= vertical
    edges[:-1] |= vertical
    edges[:, 1:] |= horizontal
    edges[:, :-1] |= horizontal
    return edges


def object_components(
    rgb: np.ndarray | None,
    depth: np.ndarray,
    intrinsics: np.ndarray,
    extrinsics: np.ndarray,
    min_height: float = OBJECT_MIN_HEIGHT,
    colour_tolerance: int | None = COLOUR_TOLERANCE,
    min_fraction: float = MIN_COMPONENT_FRACTION,
    split_jump: float | None = None,
) -> tuple[list[np.ndarray], np.ndarray]:
    """The objects seen (one uint8 mask per component of :func:`object_pixels`, largest first: the largest, and
    each other covering at least ``min_fraction`` of the image) and the surface heights (m). With ``split_jump``
    (m), pixels at a height jump larger than that (:func:`height_jumps`) are left out first, so that objects that
    touch in the image but not in height (one on or beside a taller one) make separate components."""
    candidates, heights = object_pixels(rgb, depth, intrinsics, extrinsics, min_height, colour_tolerance)
    if split_jump is not None:
        candidates = candidates & ~height_jumps(heights, candidates, split_jump)
    return components(candidates, max(1, int(np.ceil(min_fraction * candidates.size)))), heights


def mask_bounding_box(mask: np.ndarray) -> BoundingBox:
    """``cv2.boundingRect`` of a binary mask; NoObjectFoundError if it is empty."""
    mask = np.asarray(mask)
    if not mask.any():
        raise NoObjectFoundError("no object pixels in the image (nothing above the table)")
    return BoundingBox(*(int(c) for c in cv2.boundingRect((mask > 0).astype(np.uint8))))


def selective_search_available() -> bool:
    """Whether this cv2 has selective search (``cv2.ximgproc``, from opencv-contrib)."""
    return hasattr(cv2, "ximgproc") and hasattr(cv2.ximgproc, "segmentation")


def selective_search_boxes(rgb: np.ndarray) -> list[BoundingBox]:
    """The box proposals of OpenCV's selective search (fast mode: Uijlings et al.'s "fast" strategies) on an RGB
    image, in OpenCV's order (which varies between calls; the set does not)."""
    if not selective_search_available():
        raise SelectiveSearchUnavailableError(SELECTIVE_SEARCH_MISSING)
    rgb = np.asarray(rgb)
    if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
        raise ValueError(f"rgb: expected an (H, W, 3) uint8 image, got {rgb.dtype} {rgb.shape}")
    search = cv2.ximgproc.segmentation.createSelectiveSearchSegmentation()
    search.setBaseImage(cv2.cvtColor(np.ascontiguousarray(rgb), cv2.COLOR_RGB2BGR))
    search.switchToSelectiveSearchFast()
    return [BoundingBox(*(int(c) for c in rect)) for rect in search.process()]


def best_overlap_box(proposals: list[BoundingBox], target: BoundingBox) -> BoundingBox:
    """The proposal of highest intersection over union with ``target``; ties go to the smaller box, then to the
    first in (x, y, width, height) order, so the choice does not depend on the proposals' order."""
    if not proposals:
        raise NoObjectFoundError("selective search proposed no box")
    return min(proposals, key=lambda box: (-box.iou(target), box.area, tuple(box)))


def observation_rgb(observation: np.ndarray) -> np.ndarray:
    """The RGB channels of an env observation (uint8 RGBD, or float32 with RGB in [0, 1]) as uint8."""
    observation = np.asarray(observation)
    if observation.ndim != 3 or observation.shape[2] < 3:
        raise ValueError(f"observation: expected an (H, W, 4) RGBD image, got shape {observation.shape}")
    rgb = observation[..., :3]
    if rgb.dtype == np.uint8:
        return rgb
    return np.clip(np.rint(rgb * 255.0), 0, 255).astype(np.uint8)


def camera_inputs(info: Mapping[str, Any]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(depth, intrinsics, extrinsics)`` of an env reset's info (ValueError naming what is missing)."""
    missing = [k for k in ("depth", "intrinsics", "extrinsics") if k not in info]
    if missing:
        raise ValueError(f"info: missing {missing}; pass the info of GraspTupleEnv.reset")
    return info["depth"], info["intrinsics"], info["extrinsics"]


# ----------------------------------------------------------------------------------------------------
# Policies


def failed_grasps(info: Mapping[str, Any]) -> np.ndarray:
    """The grasps tried and failed since the last success of a GraspClear-v0 episode (``info["failed_grasps"]``)
    as actions ``(k, 3)`` float32; none (``(0, 3)``) for an info without them (GraspTuple-v0's, one grasp per
    episode)."""
    failed = np.asarray(info.get("failed_grasps", ()), dtype=np.float32)
    if failed.size and (failed.ndim != 2 or failed.shape[1] != 3):
        raise ValueError(f"info['failed_grasps']: expected [x, y, theta] actions, got shape {failed.shape}")
    return failed.reshape(-1, 3)


@dataclass(frozen=True)
class FailedGraspAvoidance:
    """What a clearing policy does after a failed grasp: its next grasp on that table is none of those that
    failed since the last success (:func:`failed_grasps`) again, nor a near copy of one (closer than
    ``min_distance_px`` pixels and turned by less than ``min_angle`` radians, :func:`near_grasps`): it takes its
    best grasp that is no such copy, and declines (:class:`NoGraspError`) when it has none. Deterministic policies
    otherwise repeat a failed grasp on a scene that the failure left nearly unchanged.

    :param min_distance_px: pixels, > 0.
    :param min_angle: radians, in (0, pi/2], or ``math.inf`` for any turn (distance alone).
    """

    min_distance_px: float
    min_angle: float = math.inf

    def __post_init__(self) -> None:
        if not (np.isfinite(self.min_distance_px) and self.min_distance_px > 0):
            raise ValueError(f"min_distance_px: expected a distance in pixels > 0, got {self.min_distance_px!r}")
        if not (0 < self.min_angle <= math.pi / 2 or self.min_angle == math.inf):
            raise ValueError(f"min_angle: expected radians in (0, pi/2] or inf (any turn), got {self.min_angle!r}")

    @classmethod
    def in_degrees(cls, min_distance_px: float, min_angle_deg: float) -> FailedGraspAvoidance:
        """From the user-facing pixels and degrees (in (0, 90])."""
        if not 0 < min_angle_deg <= 90:
            raise ValueError(f"min_angle_deg: expected degrees in (0, 90], got {min_angle_deg!r}")
        return cls(float(min_distance_px), math.radians(min_angle_deg))

    def best_allowed(
        self, pixels: np.ndarray, thetas: np.ndarray, info: Mapping[str, Any], width: int, height: int
    ) -> int:
        """The index of the first of the candidate grasps (continuous pixels ``(n, 2)`` and angles ``(n,)`` in an
        image of ``width`` x ``height``, best first) that is no near copy of a failed grasp of ``info``;
        NoGraspError when every one is."""
        failed = failed_grasps(info)
        if not len(failed):
            return 0
        seen = [action_to_pixel(action, width, height) for action in failed]
        near = near_grasps(
            pixels,
            thetas,
            np.array([p for p, _ in seen]),
            np.array([t for _, t in seen]),
            self.min_distance_px,
            self.min_angle,
        )
        if near.all():
            raise NoGraspError(
                f"each of the {len(near)} candidate grasps is near one of the {len(failed)} that "
                "failed since the last success"
            )
        return int(np.argmin(near))


class Proposal(NamedTuple):
    """A grasp chosen by a policy: the action and what it was derived from."""

    action: np.ndarray  # (3,) float32, normalised
    pixel: np.ndarray  # (2,) float64, continuous (u, v)
    theta: float  # radians, (-pi, pi]
    box: BoundingBox  # the box the grasp point was drawn in (the object's box for the baseline)


@dataclass(frozen=True)
class QuasiRandomPolicy:
    """The paper's quasi-random policy: a grasp point uniform in a box around the object, theta uniform in (-pi, pi].

    :param box_method: ``"segmentation"``: the box of the object segmented against the table; ``"selective_search"``:
        the selective-search proposal of best overlap with that box (:func:`best_overlap_box`).
    :param margin_px: pixels added on every side of the segmented box (cut to the image), so that the box also
        holds the rim of the object's silhouette that covers a pixel without covering its centre.
    :param min_height: the segmentation's height threshold above the table (m).
    :param colour_tolerance: the segmentation's colour threshold, or None for depth alone.
    :param boxes: among several objects (components), the box of the largest (``"largest"``), of one drawn
        uniformly (``"per_object"``), or around them all (``"all"``); the same on one object.
    :param min_component_fraction, split_jump: see :func:`object_components` (not with ``boxes="largest"``).
    """

    box_method: str = "segmentation"
    margin_px: int = 2
    min_height: float = OBJECT_MIN_HEIGHT
    colour_tolerance: int | None = COLOUR_TOLERANCE
    boxes: str = "largest"
    min_component_fraction: float = MIN_COMPONENT_FRACTION
    split_jump: float | None = None

    def __post_init__(self) -> None:
        check_choice("box_method", self.box_method, BOX_METHODS)
        check_choice("boxes", self.boxes, BOX_CHOICES)
        if self.box_method == "selective_search" and not selective_search_available():
            raise SelectiveSearchUnavailableError(SELECTIVE_SEARCH_MISSING)
        check_int("margin_px", self.margin_px, 0)
        if not (np.isfinite(self.min_height) and self.min_height > 0):
            raise ValueError(f"min_height: expected a positive height in metres, got {self.min_height!r}")

    def describe(self) -> dict[str, Any]:
        return {"name": "quasi_random", **asdict(self)}

    def box(
        self,
        rgb: np.ndarray,
        depth: np.ndarray,
        intrinsics: np.ndarray,
        extrinsics: np.ndarray,
        rng: np.random.Generator | None = None,
    ) -> BoundingBox:
        """The box the grasp point is drawn in (``boxes="per_object"`` draws the object with ``rng`` when there
        are several)."""
        height, width = np.shape(depth)
        if self.boxes == "largest":
            mask = segment_object(rgb, depth, intrinsics, extrinsics, self.min_height, self.colour_tolerance)
        else:
            found, _ = object_components(
                rgb,
                depth,
                intrinsics,
                extrinsics,
                self.min_height,
                self.colour_tolerance,
                self.min_component_fraction,
                self.split_jump,
            )
            if self.boxes == "all" or len(found) <= 1:
                mask = np.any(found, axis=0) if found else np.zeros((height, width), np.uint8)
            else:
                if rng is None:
                    raise TypeError("boxes='per_object' draws an object among several: pass rng")
                mask = found[int(rng.integers(len(found)))]
        box = mask_bounding_box(mask)
        if self.box_method == "selective_search":
            box = best_overlap_box(selective_search_boxes(rgb), box)
        return box.grown(self.margin_px, width, height)

    def propose(
        self,
        rgb: np.ndarray,
        depth: np.ndarray,
        intrinsics: np.ndarray,
        extrinsics: np.ndarray,
        rng: np.random.Generator,
    ) -> Proposal:
        """A grasp for the image; all randomness from ``rng``."""
        if not isinstance(rng, np.random.Generator):
            raise TypeError(f"rng: expected a numpy.random.Generator, got {type(rng).__name__}")
        box = self.box(rgb, depth, intrinsics, extrinsics, rng)
        height, width = np.shape(depth)
        pixel = np.array([rng.uniform(box.x, box.x + box.width), rng.uniform(box.y, box.y + box.height)])
        theta = -rng.uniform(-np.pi, np.pi)  # uniform on [-pi, pi) negated: uniform on (-pi, pi]
        return Proposal(pixel_to_action(pixel, theta, width, height), pixel, float(theta), box)

    def __call__(self, observation: np.ndarray, info: Mapping[str, Any], rng: np.random.Generator) -> np.ndarray:
        return self.propose(observation_rgb(observation), *camera_inputs(info), rng).action


@dataclass(frozen=True)
class PrincipalAxisPolicy:
    """Analytic baseline: grasp at the centroid of an object's pixels, the jaws closing along the minor
    principal axis of those pixels (the jaws straddle the object's long axis). Among several objects (components
    of :func:`object_components`) one grasp per object, ranked by ``order``: ``"largest"`` (most pixels) or
    ``"highest"`` (highest surface point) first; the policy's grasp is the first, or with ``avoid_failed`` the first
    that is no near copy of a grasp failed since the last success (:class:`FailedGraspAvoidance`; in clutter the next
    object's). Deterministic; ``rng`` is accepted for a common interface and left untouched. ``split_jump``: see
    :func:`object_components`."""

    min_height: float = OBJECT_MIN_HEIGHT
    colour_tolerance: int | None = COLOUR_TOLERANCE
    order: str = "largest"
    min_component_fraction: float = MIN_COMPONENT_FRACTION
    split_jump: float | None = None
    avoid_failed: FailedGraspAvoidance | None = None

    def __post_init__(self) -> None:
        if self.split_jump is not None and not self.split_jump > 0:
            raise ValueError(f"split_jump: expected a height (m) > 0 or None, got {self.split_jump!r}")
        check_choice("order", self.order, OBJECT_ORDERS)
        if self.avoid_failed is not None and not isinstance(self.avoid_failed, FailedGraspAvoidance):
            raise TypeError(f"avoid_failed: expected a FailedGraspAvoidance or None, got {self.avoid_failed!r}")

    def describe(self) -> dict[str, Any]:
        return {"name": "principal_axis", **asdict(self)}

    def propose_all(
        self, rgb: np.ndarray | None, depth: np.ndarray, intrinsics: np.ndarray, extrinsics: np.ndarray
    ) -> list[Proposal]:
        """One grasp per object seen, in ``order``; NoObjectFoundError when there is none."""
        found, heights = object_components(
            rgb,
            depth,
            intrinsics,
            extrinsics,
            self.min_height,
            self.colour_tolerance,
            self.min_component_fraction,
            self.split_jump,
        )
        if not found:
            raise NoObjectFoundError("no object pixels in the image (nothing above the table)")
        if self.order == "highest":
            tops = [float(heights[mask > 0].max()) for mask in found]
            found = [found[i] for i in np.argsort(-np.asarray(tops), kind="stable")]
        return [self._grasp_of(mask) for mask in found]

    def propose(
        self,
        rgb: np.ndarray | None,
        depth: np.ndarray,
        intrinsics: np.ndarray,
        extrinsics: np.ndarray,
        rng: np.random.Generator | None = None,
    ) -> Proposal:
        """The grasp for the image (of the first object in ``order``)."""
        if self.order == "largest" and self.split_jump is None:  # one segmentation only
            return self._grasp_of(
                segment_object(rgb, depth, intrinsics, extrinsics, self.min_height, self.colour_tolerance)
            )
        return self.propose_all(rgb, depth, intrinsics, extrinsics)[0]

    @staticmethod
    def _grasp_of(mask: np.ndarray) -> Proposal:
        box = mask_bounding_box(mask)
        rows, cols = np.nonzero(mask)
        points = np.stack([cols + 0.5, rows + 0.5], axis=1)
        centroid = points.mean(axis=0)
        # eigh sorts eigenvalues ascending: the first eigenvector is the minor axis.
        _, vectors = np.linalg.eigh(np.cov(points, rowvar=False) if len(points) > 1 else np.eye(2))
        minor = vectors[:, 0]
        theta = float(wrap_angle(np.arctan2(minor[1], minor[0])))
        height, width = mask.shape
        return Proposal(pixel_to_action(centroid, theta, width, height), centroid, theta, box)

    def __call__(self, observation: np.ndarray, info: Mapping[str, Any], rng: np.random.Generator) -> np.ndarray:
        if self.avoid_failed is None:
            return self.propose(observation_rgb(observation), *camera_inputs(info)).action
        depth, intrinsics, extrinsics = camera_inputs(info)
        proposals = self.propose_all(observation_rgb(observation), depth, intrinsics, extrinsics)
        best = self.avoid_failed.best_allowed(
            np.array([p.pixel for p in proposals]),
            np.array([p.theta for p in proposals]),
            info,
            depth.shape[1],
            depth.shape[0],
        )
        return proposals[best].action
