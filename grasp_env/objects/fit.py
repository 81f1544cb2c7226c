"""Whether an object fits the workspace: the camera's view at the home pose, a sane size and mass, and the
gripper's stroke. Numpy only (the camera's numbers come from :mod:`grasp_env.sim.robots`).

:func:`measure_fit` measures an object in its frame (:class:`ObjectFit`: size, footprint radius, view margin,
narrowest grasp width on a height map to within :data:`GRID`); :func:`fit_problems` compares the figures with
:class:`FitLimits` and says what is wrong in numbers; :func:`check_fit` raises that as a UserError. What each
measure means and why the limits are what they are: docs/design/objects.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from grasp_env.conventions import DEPTH_MIN
from grasp_env.errors import UserError
from grasp_env.objects.mass import MassProperties
from grasp_env.objects.primitives import Box
from grasp_env.objects.spec import ObjectSpec
from grasp_env.sim.gripper import (
    GRASP_DEPTH,
    GRIP_FORCE,
    GRIPPER_MAX_OPENING,
    MIN_FINGERTIP_HEIGHT,
    PAD_FRICTION,
    PAD_WIDTH,
)
from grasp_env.sim.robots import CAMERA_FOV_Y_DEG, CAMERA_HEIGHT

#: Objects are dropped uniformly in this square (half side, m) around the view centre (the env's starting
#: state; tests/test_objects_fit.py checks that the env uses the same).
PLACEMENT_HALF_SIDE = 0.08
#: The camera takes surfaces lower than 5 mm above the table for the table (grasp_env.collection.policies and
#: grasp_env.sim.grasping): an object must rise clearly above that to be seen.
MIN_HEIGHT = 0.008
#: The depth channel encodes depths from DEPTH_MIN: a surface higher than this above the table is clipped.
MAX_HEIGHT = CAMERA_HEIGHT - DEPTH_MIN
#: The heaviest object the jaws' friction could hold at all (both pads, GRIP_FORCE each).
MAX_MASS = 2.0 * GRIP_FORCE * PAD_FRICTION / 9.81
#: Height-map cell (m); a larger object is mapped on at most MAX_CELLS cells per side, and its grasp width
#: is not measured when that makes a cell larger than a fifth of a pad (such an object is far too large).
GRID = 0.002
MAX_CELLS = 256
#: Closing directions tried (over half a turn: a two-jaw grasp is symmetric).
DIRECTIONS = 36
#: The sides the pads meet may lean this much (tan of the angle) from square to the closing axis: 30
#: degrees, about where wood (friction 0.6) on the rubber pads starts to slip out of the jaws.
FACE_SLOPE = math.tan(math.radians(30.0))
_TAN_HALF_FOV = math.tan(math.radians(CAMERA_FOV_Y_DEG) / 2.0)


class UserMesh(Protocol):
    """What is measured of a :class:`~grasp_env.objects.user.UserObject` (which checks its fit with this module,
    so it is not imported here): its ``kind``, ``vertices``, ``triangles`` and ``aabb``."""

    @property
    def name(self) -> str: ...
    @property
    def kind(self) -> str: ...
    @property
    def vertices(self) -> np.ndarray: ...
    @property
    def triangles(self) -> np.ndarray: ...
    @property
    def aabb(self) -> tuple[np.ndarray, np.ndarray]: ...
    @property
    def mass_properties(self) -> MassProperties | None: ...


#: What is measured: an :class:`~grasp_env.objects.spec.ObjectSpec` or a user object.
Measurable = ObjectSpec | UserMesh


def view_half_width(height: float) -> float:
    """Half the side of the square the home camera sees at ``height`` (m) above the table."""
    return (CAMERA_HEIGHT - height) * _TAN_HALF_FOV


@dataclass(frozen=True)
class FitLimits:
    """The limits an object is checked against.

    :param opening: the narrowest grasp must be at most this wide (m): the jaws' full opening, or less for a
        margin.
    :param placement_offset: the object must stay in view when dropped this far (m) off the view centre;
        ``PLACEMENT_HALF_SIDE`` is along an image axis, ``sqrt(2)`` times that is the placement area's corner.
    """

    opening: float = GRIPPER_MAX_OPENING
    placement_offset: float = PLACEMENT_HALF_SIDE
    min_height: float = MIN_HEIGHT
    max_height: float = MAX_HEIGHT
    max_mass: float = MAX_MASS


@dataclass(frozen=True)
class ObjectFit:
    """What :func:`measure_fit` found: size (x, y, z extents, m), footprint radius (m), the narrowest grasp
    (width in m, inf if no strip can be grasped, None if not measured; closing direction ``grasp_yaw``
    about z; the strip's centre ``grasp_point`` (x, y) in the object frame) and mass (kg, None for a URDF,
    which keeps its own)."""

    size: tuple[float, float, float]
    footprint_radius: float
    grasp_width: float | None
    grasp_yaw: float
    grasp_point: tuple[float, float]
    mass: float | None

    @property
    def height(self) -> float:
        return self.size[2]


@dataclass(frozen=True, eq=False)
class HeightMap:
    """An object's surface as the camera sees it at rest: the highest point above each sample of a grid,
    ``spacing`` apart (m), over its footprint, with the object-frame origin's drop point at x = y = 0 and the
    table at z = 0: sample x (C,), y (R,) and heights (R, C), 0 where nothing is; ``at_rest``: False when the
    object was still moving when it was mapped."""

    xs: np.ndarray
    ys: np.ndarray
    heights: np.ndarray
    spacing: float
    at_rest: bool = True


def grasp_cell(extent: float) -> float:
    """The cell (m) the narrowest grasp is measured on for an object ``extent`` (m) across; its height map is
    sampled half a cell apart."""
    return max(GRID, float(extent) / MAX_CELLS)


def surface_height_map(
    vertices: np.ndarray, triangles: np.ndarray, cell: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The highest surface point above each cell of a grid over the footprint of a triangle mesh: the
    cell centres' x (C,) and y (R,) and the heights (R, C), 0 where the mesh covers no cell centre."""
    v = np.asarray(vertices, dtype=float)
    lo, hi = v[:, :2].min(axis=0), v[:, :2].max(axis=0)
    xs = np.arange(lo[0] + 0.5 * cell, hi[0], cell)
    ys = np.arange(lo[1] + 0.5 * cell, hi[1], cell)
    xs = xs if len(xs) else np.array([0.5 * (lo[0] + hi[0])])  # thinner than a cell: one cell at its middle
    ys = ys if len(ys) else np.array([0.5 * (lo[1] + hi[1])])
    heights = np.zeros((len(ys), len(xs)))
    for a, b, c in v[np.asarray(triangles, dtype=int)]:
        det = (b[0] - a[0]) * (c[1] - a[1]) - (c[0] - a[0]) * (b[1] - a[1])
        if abs(det) < 1e-14:  # seen edge-on from above
            continue
        x0, x1 = np.searchsorted(xs, min(a[0], b[0], c[0])), np.searchsorted(xs, max(a[0], b[0], c[0]), "right")
        y0, y1 = np.searchsorted(ys, min(a[1], b[1], c[1])), np.searchsorted(ys, max(a[1], b[1], c[1]), "right")
        if x0 >= x1 or y0 >= y1:
            continue
        px, py = np.meshgrid(xs[x0:x1], ys[y0:y1])
        s = ((c[1] - a[1]) * (px - a[0]) - (c[0] - a[0]) * (py - a[1])) / det
        t = ((b[0] - a[0]) * (py - a[1]) - (b[1] - a[1]) * (px - a[0])) / det
        inside = (s >= -1e-9) & (t >= -1e-9) & (s + t <= 1.0 + 1e-9)
        z = np.where(inside, a[2] + s * (b[2] - a[2]) + t * (c[2] - a[2]), 0.0)
        heights[y0:y1, x0:x1] = np.maximum(heights[y0:y1, x0:x1], z)
    return xs, ys, heights


def narrowest_grasp(
    points: np.ndarray, heights: np.ndarray, cell: float, directions: int = DIRECTIONS
) -> tuple[float, float, tuple[float, float]]:
    """The narrowest width the open jaws must straddle (docs/design/objects.md), from surface points
    (N, 2) with their heights (N,) sampled at most ``cell / 2`` apart: (width, closing yaw, strip centre).

    A strip counts if the object is there under its centre line and the sides the pads meet are square to
    the closing axis to within ``FACE_SLOPE`` (a corner met at 45 degrees squeezes out of the jaws)."""
    points = np.asarray(points, dtype=float).reshape(-1, 2)
    heights = np.asarray(heights, dtype=float).reshape(-1)
    if not len(points):
        return math.inf, 0.0, (0.0, 0.0)
    band = max(1, round(PAD_WIDTH / cell) // 2 * 2 + 1)  # odd: a centre row
    candidates = []
    for yaw in np.arange(directions) * math.pi / directions:
        along = np.array([math.cos(yaw), math.sin(yaw)])
        across = np.array([-along[1], along[0]])
        u, w = points @ along, points @ across
        cols = np.floor((u - u.min()) / cell).astype(int)
        rows = np.floor((w - w.min()) / cell).astype(int) + band // 2  # empty rows on both sides
        grid = np.zeros((rows.max() + 1 + band // 2, cols.max() + 1))
        np.maximum.at(grid, (rows, cols), heights)
        windows = np.lib.stride_tricks.sliding_window_view(grid, band, axis=0)  # (strips, cols, band)
        fingertips = np.maximum(windows.max(axis=(1, 2)) - GRASP_DEPTH, MIN_FINGERTIP_HEIGHT)
        above = windows > fingertips[:, None, None]  # what the pads must straddle
        covered = above.any(axis=1)  # (strips, band): pad rows that meet the object
        count = covered.sum(axis=1)
        first = np.where(covered, np.argmax(above, axis=1), np.iinfo(int).max)
        last = np.where(covered, above.shape[1] - 1 - np.argmax(above[:, ::-1], axis=1), -1)
        slope = FACE_SLOPE * (count - 1) + 1  # cells a side may move across the covered rows
        first_lo, first_hi = first.min(axis=1), np.where(covered, first, -1).max(axis=1)
        last_lo, last_hi = np.where(covered, last, np.iinfo(int).max).min(axis=1), last.max(axis=1)
        square = (first_hi - first_lo <= slope) & (last_hi - last_lo <= slope)
        usable = covered[:, band // 2] & square
        if not usable.any():
            continue
        widths = np.where(usable, (last_hi - first_lo + 1) * cell, np.inf)
        centres = (u.min() + 0.5 * (first_lo + last_hi + 1) * cell)[:, None] * along + (
            w.min() + (np.arange(len(widths)) + 0.5) * cell
        )[:, None] * across  # window k: rows k .. k + band - 1
        candidates.append((widths, np.full(len(widths), yaw), centres))
    if not candidates:
        return math.inf, 0.0, (0.0, 0.0)
    widths, yaws, centres = (np.concatenate(c) for c in zip(*candidates))
    # of the narrowest (to within a cell), the one nearest the object-frame origin
    near = np.flatnonzero(widths <= widths.min() + cell)
    k = int(near[np.argmin(np.hypot(*centres[near].T))])
    return float(widths[k]), float(yaws[k]), (float(centres[k, 0]), float(centres[k, 1]))


def _surface(obj: Measurable) -> tuple[np.ndarray, np.ndarray]:
    """Vertices and triangles of the object's surface in its frame: its primitives' meshes, a user OBJ's own
    triangles, a URDF's bounding box."""
    if isinstance(obj, ObjectSpec):
        meshes = [p.mesh() for p in obj.primitives]
    elif len(getattr(obj, "triangles", ())) and obj.kind == "obj":
        meshes = [(obj.vertices, obj.triangles)]
    else:
        lo, hi = obj.aabb
        meshes = [Box(size=tuple(np.maximum(hi - lo, 1e-9)), position=tuple(0.5 * (lo + hi)), mass=1.0).mesh()]
    offsets = np.cumsum([0] + [len(v) for v, _ in meshes[:-1]])
    return (
        np.concatenate([v for v, _ in meshes]),
        np.concatenate([np.asarray(t, dtype=int) + o for (_, t), o in zip(meshes, offsets)]),
    )


def measure_fit(obj: Measurable) -> ObjectFit:
    """Measure ``obj`` (a built-in, generated or user object) for :func:`fit_problems`: its surface mesh, or
    the :class:`HeightMap` it carries as ``height_map`` (a URDF's collision shapes where it comes to rest)."""
    mass = obj.mass_properties.mass if obj.mass_properties is not None else None
    surface = getattr(obj, "height_map", None)
    if surface is not None:
        return _measure_height_map(surface, mass)
    vertices, triangles = _surface(obj)
    lo, hi = vertices.min(axis=0), vertices.max(axis=0)
    cell = grasp_cell(np.max(hi[:2] - lo[:2]))
    width, yaw, point = None, 0.0, (0.0, 0.0)
    if cell <= PAD_WIDTH / 5.0:
        xs, ys, heights = surface_height_map(vertices, triangles, 0.5 * cell)
        px, py = np.meshgrid(xs, ys)
        covered = heights > 0.0
        width, yaw, point = narrowest_grasp(np.c_[px[covered], py[covered]], heights[covered], cell)
    return ObjectFit(
        size=tuple((hi - lo).tolist()),
        footprint_radius=float(np.hypot(*vertices[:, :2].T).max()),
        grasp_width=width,
        grasp_yaw=yaw,
        grasp_point=point,
        mass=mass,
    )


def _measure_height_map(surface: HeightMap, mass: float | None) -> ObjectFit:
    """:func:`measure_fit` of a height map: each sample stands for a square ``spacing`` wide around it."""
    px, py = np.meshgrid(surface.xs, surface.ys)
    heights = np.asarray(surface.heights, dtype=float)
    covered = heights > 0.0
    if not covered.any():
        return ObjectFit(
            size=(0.0, 0.0, 0.0),
            footprint_radius=0.0,
            grasp_width=math.inf,
            grasp_yaw=0.0,
            grasp_point=(0.0, 0.0),
            mass=mass,
        )
    x, y, half = px[covered], py[covered], 0.5 * surface.spacing
    size = (float(np.ptp(x)) + surface.spacing, float(np.ptp(y)) + surface.spacing, float(heights.max()))
    radius = float(np.hypot(np.abs(x) + half, np.abs(y) + half).max())
    cell = 2.0 * surface.spacing
    width, yaw, point = None, 0.0, (0.0, 0.0)
    if cell <= PAD_WIDTH / 5.0:
        width, yaw, point = narrowest_grasp(np.c_[x, y], heights[covered], cell)
    return ObjectFit(size=size, footprint_radius=radius, grasp_width=width, grasp_yaw=yaw, grasp_point=point, mass=mass)


def fit_problems(fit: ObjectFit, limits: FitLimits = FitLimits()) -> list[str]:
    """What is wrong with an object measured as ``fit``, one sentence per problem with the figures (empty:
    it fits)."""
    problems = []
    x, y, z = fit.size
    if z < limits.min_height:
        problems.append(
            f"it is {z * 1000:.1f} mm tall; the camera sees objects from {limits.min_height * 1000:.0f} "
            f"mm up (lower surfaces pass for the table)"
        )
    if z > limits.max_height:
        problems.append(f"it is {z:.3f} m tall; the depth channel reaches {limits.max_height:.2f} m above the table")
    reach = view_half_width(min(z, limits.max_height)) - limits.placement_offset
    if fit.footprint_radius > reach:
        problems.append(
            f"its footprint ({x:.3f} m x {y:.3f} m) reaches {fit.footprint_radius:.3f} m from its "
            f"centre; dropped {limits.placement_offset:.3f} m off the view centre it must reach at most "
            f"{reach:.3f} m to stay in the camera's view"
        )
    if fit.grasp_width is not None and fit.grasp_width > limits.opening:
        problems.append(
            f"its narrowest cross-section within the grasp depth is {fit.grasp_width * 1000:.0f} mm "
            f"wide; the jaws open {limits.opening * 1000:.0f} mm"
            if math.isfinite(fit.grasp_width)
            else "no part of it can be taken between the jaws (no strip as wide as a pad with sides the pads can grip)"
        )
    if fit.mass is not None and fit.mass > limits.max_mass:
        problems.append(f"it weighs {fit.mass:.2f} kg; the jaws' friction holds at most {limits.max_mass:.1f} kg")
    return problems


def check_fit(obj: Measurable, limits: FitLimits = FitLimits()) -> ObjectFit:
    """Measure ``obj`` and raise a UserError (a ValueError) saying what does not fit (with the figures); return
    the measures when it fits."""
    fit = measure_fit(obj)
    problems = fit_problems(fit, limits)
    if problems:
        surface = getattr(obj, "height_map", None)
        scale = getattr(obj, "scale", 1.0)
        raise UserError(
            f"object {obj.name!r} does not fit the workspace: "
            + "; ".join(problems)
            + (f" (scale {scale:g})" if scale != 1.0 else "")
            + (
                " (placed upright on the table it was still moving when the settling ended, and was "
                "measured where it was then)"
                if surface is not None and not surface.at_rest
                else ""
            )
        )
    return fit
