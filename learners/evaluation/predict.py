"""Grasps from a user's own RGBD images: read and check them, run a network, give poses in the camera frame.

No simulator here: a real camera's images go through the same preprocessing as the env's (resized to the network's
input as a camera model's image is, :mod:`grasp_env.sim.camera_models`). A grasp's pose is in the OpenCV camera frame
(x right, y down, z along the optical axis, metres): its x axis is the jaws' closing direction, its z axis the
approach (along the optical axis, top-down). ``scripts/predict.py`` is the command; docs/guides/sim-to-real.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from grasp_env.errors import UserError

__all__ = [
    "IDEAL_FOV_Y_DEG",
    "JAW_STROKE",
    "ImageError",
    "PredictedGrasp",
    "check_rgbd",
    "draw_grasps",
    "ideal_intrinsics",
    "load_rgbd",
    "predict_grasps",
]

#: The env's ideal camera's vertical field of view (degrees): the intrinsics assumed when none are given.
IDEAL_FOV_Y_DEG = 45.0
#: The jaws' full opening (m): the network proposes no width, so a grasp opens the jaws fully.
JAW_STROKE = 0.085
#: A depth image's median valid depth must lie in this range (m) to be taken as metres after its scale.
PLAUSIBLE_DEPTH = (0.05, 5.0)


class ImageError(UserError):
    """An image that cannot be used (the message says why and what would do)."""


@dataclass(frozen=True)
class PredictedGrasp:
    """One grasp: its pixel (u, v) in the input image, angle theta (rad, from +u towards +v), jaw opening (m),
    confidence in [0, 1], depth (m) at the pixel, and its pose (4 x 4) in the camera frame."""

    u: float
    v: float
    theta: float
    opening: float
    confidence: float
    depth: float
    pose: np.ndarray

    def to_dict(self) -> dict[str, Any]:
        return {
            "pixel": [self.u, self.v],
            "theta": self.theta,
            "opening": self.opening,
            "confidence": self.confidence,
            "depth": self.depth,
            "position": self.pose[:3, 3].tolist(),
            "rotation": self.pose[:3, :3].tolist(),
        }


def ideal_intrinsics(width: int, height: int) -> tuple[float, float, float, float]:
    """(fx, fy, cx, cy) of the env's ideal camera at ``width`` x ``height`` (square pixels, 45 degrees up-down)."""
    f = 0.5 * height / math.tan(math.radians(IDEAL_FOV_Y_DEG) / 2.0)
    return f, f, width / 2.0, height / 2.0


def load_rgbd(
    rgb_path: str | Path, depth_path: str | Path, depth_scale: float = 0.001
) -> tuple[np.ndarray, np.ndarray]:
    """The RGB (H, W, 3) uint8 and the metric depth (H, W) float32 (0: no depth) of two image files.

    :param depth_scale: metres per unit of a 16-bit depth image (0.001: millimetres). A floating-point depth file
        (TIFF, EXR) is read as metres times ``depth_scale`` too.
    :raises ImageError: a file that cannot be read, or images :func:`check_rgbd` refuses.
    """
    if not depth_scale > 0:
        raise ImageError(f"--depth-scale must be > 0 (metres per depth unit, 0.001 for millimetres), got {depth_scale}")
    rgb_raw = _read(rgb_path, cv2.IMREAD_UNCHANGED)
    if rgb_raw.ndim == 3 and rgb_raw.shape[2] == 4:
        rgb_raw = rgb_raw[..., :3]
    if rgb_raw.ndim != 3 or rgb_raw.shape[2] != 3:
        raise ImageError(f"{rgb_path}: expected a colour image (H, W, 3), got shape {rgb_raw.shape}")
    if rgb_raw.dtype != np.uint8:
        raise ImageError(f"{rgb_path}: expected 8-bit colour, got {rgb_raw.dtype}")
    rgb = cv2.cvtColor(rgb_raw, cv2.COLOR_BGR2RGB)
    depth_raw = _read(depth_path, cv2.IMREAD_UNCHANGED)
    if depth_raw.ndim != 2:
        raise ImageError(f"{depth_path}: a depth image has one channel, got shape {depth_raw.shape}")
    if depth_raw.dtype == np.uint8:
        raise ImageError(
            f"{depth_path}: an 8-bit depth image has no known units; save depth as 16-bit (e.g. millimetres, "
            "--depth-scale 0.001) or as floating point"
        )
    if depth_raw.dtype not in (np.uint16, np.float32, np.float64):
        raise ImageError(f"{depth_path}: expected 16-bit or floating-point depth, got {depth_raw.dtype}")
    depth = (depth_raw.astype(np.float64) * depth_scale).astype(np.float32)
    check_rgbd(rgb, depth, f"{depth_path} (with --depth-scale {depth_scale})")
    return rgb, depth


def _read(path: str | Path, flags: int) -> np.ndarray:
    if not Path(path).is_file():
        raise ImageError(f"no image file {str(path)!r}")
    image = cv2.imread(str(path), flags)
    if image is None:
        raise ImageError(f"{path}: not an image OpenCV can read")
    return image


def check_rgbd(rgb: np.ndarray, depth: np.ndarray, what: str = "depth") -> None:
    """ImageError unless ``rgb`` (H, W, 3) uint8 and ``depth`` (H, W) metres are one usable image: the same
    size, a depth that is not all zero and whose median valid depth is a plausible distance."""
    if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
        raise ImageError(f"rgb must be (H, W, 3) uint8, got shape {rgb.shape} {rgb.dtype}")
    if depth.shape != rgb.shape[:2]:
        raise ImageError(
            f"the depth image is {depth.shape[1]} x {depth.shape[0]} pixels and the colour image "
            f"{rgb.shape[1]} x {rgb.shape[0]}: align them to the same size (the camera's depth-to-colour alignment)"
        )
    if min(depth.shape) < 8:
        raise ImageError(f"the images are {depth.shape[1]} x {depth.shape[0]} pixels: too small (at least 8 x 8)")
    valid = depth[np.isfinite(depth) & (depth > 0)]
    if valid.size == 0:
        raise ImageError(f"{what}: every pixel is 0 (no depth)")
    median = float(np.median(valid))
    low, high = PLAUSIBLE_DEPTH
    if not low <= median <= high:
        raise ImageError(
            f"{what}: the median depth is {median:.4g} m, outside [{low}, {high}] m: the depth is in unknown units; "
            "give --depth-scale (metres per unit: 0.001 for millimetres, 0.0001 for tenths of a millimetre)"
        )


def predict_grasps(
    model: Any,
    rgb: np.ndarray,
    depth: np.ndarray,
    intrinsics: tuple[float, float, float, float] | None = None,
    top_k: int = 4,
    symmetries: bool = False,
) -> list[PredictedGrasp]:
    """The network's ``top_k`` most confident grasps on one RGBD image, best first.

    :param model: a :class:`learners.model.network.GraspNet`.
    :param rgb: (H, W, 3) uint8.
    :param depth: (H, W) metres, 0 where the camera read nothing (filled with the median valid depth, the table,
        for the network).
    :param intrinsics: (fx, fy, cx, cy) in pixels of the input image; None: :func:`ideal_intrinsics`.
    :raises ImageError: images :func:`check_rgbd` refuses, or ``top_k < 1``.
    """
    check_rgbd(rgb, depth)
    if top_k < 1:
        raise ImageError(f"--top-k must be at least 1, got {top_k}")
    height, width = depth.shape
    fx, fy, cx, cy = intrinsics if intrinsics is not None else ideal_intrinsics(width, height)
    valid = np.isfinite(depth) & (depth > 0)
    filled = np.where(valid, depth, np.float32(np.median(depth[valid]))).astype(np.float32)
    net_h, net_w = model.config.image_size
    if (height, width) != (net_h, net_w):
        # As an image of a camera model is: the native image resized to the network's input.
        rgb_in = cv2.resize(rgb, (net_w, net_h), interpolation=cv2.INTER_AREA)
        depth_in = cv2.resize(filled, (net_w, net_h), interpolation=cv2.INTER_NEAREST)
    else:
        rgb_in, depth_in = rgb, filled
    (proposals,) = model.propose_rgbd(rgb_in, depth_in, top_k=top_k, symmetries=symmetries)
    grasps = []
    for proposal in proposals:
        u = proposal.u * width / net_w
        v = proposal.v * height / net_h
        # The image-plane angle scales with the pixels' aspect when the image is resized.
        theta = math.atan2(math.sin(proposal.theta) * height / net_h, math.cos(proposal.theta) * width / net_w)
        row, col = min(int(v), height - 1), min(int(u), width - 1)
        z = float(filled[row, col])
        closing = np.array([math.cos(theta) / fx, math.sin(theta) / fy, 0.0])
        x_axis = closing / np.linalg.norm(closing)
        z_axis = np.array([0.0, 0.0, 1.0])
        pose = np.eye(4)
        pose[:3, :3] = np.column_stack([x_axis, np.cross(z_axis, x_axis), z_axis])
        pose[:3, 3] = [(u - cx) / fx * z, (v - cy) / fy * z, z]
        grasps.append(PredictedGrasp(u, v, theta, JAW_STROKE, float(proposal.confidence), z, pose))
    return grasps


def draw_grasps(rgb: np.ndarray, grasps: list[PredictedGrasp], fx: float | None = None) -> np.ndarray:
    """A copy of ``rgb`` with each grasp drawn: a line along the jaws' closing axis (the opening at the grasp's
    depth when ``fx`` is given, else a fifth of the image), a dot at the grasp point; the best in green."""
    picture = np.ascontiguousarray(rgb.copy())
    height, width = rgb.shape[:2]
    for rank, grasp in reversed(list(enumerate(grasps))):
        half = 0.5 * (grasp.opening * fx / grasp.depth if fx else min(width, height) / 5.0)
        du, dv = half * math.cos(grasp.theta), half * math.sin(grasp.theta)
        colour = (0, 220, 0) if rank == 0 else (230, 160, 0)
        start = (round(grasp.u - du), round(grasp.v - dv))
        end = (round(grasp.u + du), round(grasp.v + dv))
        thickness = max(1, round(min(width, height) / 120))
        cv2.line(picture, start, end, colour, thickness)
        cv2.circle(picture, (round(grasp.u), round(grasp.v)), thickness + 1, (220, 0, 0), -1)
    return picture
