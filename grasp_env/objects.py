"""The object catalogue: primitives -> compound rigid bodies (the paper's Shape Decomposition).

Contents
- Primitives (:class:`Box`, :class:`Cylinder`, :class:`Sphere`, :class:`Prism`), frozen dataclasses with
  their dimensions, pose in the object frame, density or mass and RGBA colour, and their exact mass
  properties.
- :class:`ObjectSpec`: a named compound of primitives with friction, restitution and reference grasps;
  :class:`MassProperties` combines the parts analytically (parallel-axis theorem, rotated parts).
- The paper's 11 objects (``OBJECT_SETS``), each built from one readable dimension table
  (``OBJECT_TABLES``); :func:`build_object_spec` rebuilds one with changed entries for tuning.
- User objects (:class:`UserObject`) from ``.obj`` meshes or ``.urdf`` files, and :func:`resolve_objects`,
  which turns names, set names, paths and dicts into a list of objects.
- :func:`create_object_body` builds any of them in a ``BulletClient``; collision/visual shapes are cached
  per client, so re-creating the same object every episode costs little (0.3-1.3 ms) and creates no new
  shapes. pybullet itself keeps its per-body copy of the compound for every body created and removed,
  until ``resetSimulation``: measured 0.9 KB per body for a one-primitive object, 7 KB for the
  16-primitive cup, 4 KB per ``loadURDF``. An env that must run 10^5 episodes can park bodies instead.

The object frame: z up; the object rests in its stable upright pose on the table when its frame is at
z = 0 with only a yaw rotation (its lowest point at z = 0); the origin is at the centre of the axis-aligned
bounding box of its footprint. Reference grasps are given in this frame.

Mass: a compound's mass properties are the sum of its primitives'. Built-in objects never overlap their
primitives (tests check it), so the sum is the solid's. Overlapping primitives would count twice.

pybullet details worth knowing: ``getBasePositionAndOrientation`` reports the base *inertial* frame (the
centre of mass), not the object frame; use :func:`get_object_pose` / :func:`reset_object_pose`. After
``resetSimulation`` the cached shape ids are gone: call :func:`forget_cached_shapes` first.
"""

from __future__ import annotations

import atexit
import hashlib
import itertools
import math
import os
import shutil
import tempfile
import weakref
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field, replace
from functools import cached_property
from pathlib import Path
from types import MappingProxyType
from typing import Any, Literal, Mapping, Sequence, Union

import numpy as np
import pybullet
from pybullet_utils.bullet_client import BulletClient

from grasp_env.gripper import (  # noqa: F401  (part of the object-design vocabulary)
    GRASP_DEPTH,
    GRIPPER_MAX_OPENING,
    MIN_FINGERTIP_HEIGHT,
    PAD_HEIGHT,
    PAD_THICKNESS,
    PAD_WIDTH,
)
from grasp_env.conventions import OBJECT_SETS
from grasp_env.transforms import matrix_to_quaternion, quaternion_to_matrix

Vec3 = tuple[float, float, float]
RGBA = tuple[float, float, float, float]

# --------------------------------------------------------------------------------------------------
# Materials and the gripper this catalogue is designed for (see grasp_env.gripper)
# --------------------------------------------------------------------------------------------------

WOOD = 700.0  # kg/m^3, beech
PINE = 500.0  # kg/m^3, light softwood
STEEL = 7850.0  # kg/m^3
ABS = 1050.0  # kg/m^3, hard plastic
POLYPROPYLENE = 900.0  # kg/m^3, cup plastic
RUBBER = 1100.0  # kg/m^3


DEFAULT_USER_MASS = 0.2  # kg, for an OBJ when the user gives none
DEFAULT_USER_FRICTION = 0.8
DEFAULT_SPINNING_FRICTION = 0.001  # m (pybullet: torque = coefficient * normal force)
DEFAULT_ROLLING_FRICTION = 0.0001  # m
DEFAULT_RESTITUTION = 0.1
HULL_MARGIN = 0.0005  # m, collision margin set on bodies with convex hulls (zero breaks pybullet ray tests)

MAX_PRIMITIVES = 16  # pybullet's shape arrays hold at most 16 shapes (more are dropped or crash)
_CIRCLE_SEGMENTS = 32  # polygon resolution of round surfaces in vertex lists (footprints, not physics)


# --------------------------------------------------------------------------------------------------
# Rotations (pybullet's conventions: rpy = extrinsic x, y, z; quaternions x, y, z, w)
# --------------------------------------------------------------------------------------------------


def rotation_from_rpy(rpy: Sequence[float]) -> np.ndarray:
    """Rotation matrix Rz(yaw) @ Ry(pitch) @ Rx(roll), as ``pybullet.getQuaternionFromEuler``."""
    roll, pitch, yaw = (float(a) for a in rpy)
    cr, sr, cp, sp, cy, sy = (math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch),
                              math.cos(yaw), math.sin(yaw))
    return np.array([
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ])


def yaw_quaternion(yaw: float) -> tuple[float, float, float, float]:
    """Quaternion (x, y, z, w) of a rotation by ``yaw`` radians about z."""
    return (0.0, 0.0, math.sin(0.5 * yaw), math.cos(0.5 * yaw))


def _orientation_matrix(orientation: float | Sequence[float]) -> np.ndarray:
    if isinstance(orientation, (int, float, np.floating, np.integer)):
        return rotation_from_rpy((0.0, 0.0, float(orientation)))
    values = tuple(orientation)
    if len(values) != 4:
        raise ValueError(f"orientation must be a yaw (float) or a quaternion (x, y, z, w), got {values!r}")
    return quaternion_to_matrix(values)


# --------------------------------------------------------------------------------------------------
# Mass properties
# --------------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class MassProperties:
    """Mass (kg), centre of mass (m) and inertia tensor about the COM (kg m^2), in the object frame."""

    mass: float
    com: np.ndarray
    inertia: np.ndarray

    def __post_init__(self) -> None:
        if not (math.isfinite(self.mass) and self.mass > 0.0):
            raise ValueError(f"mass must be positive and finite, got {self.mass!r}")
        object.__setattr__(self, "com", np.asarray(self.com, dtype=float).reshape(3))
        inertia = np.asarray(self.inertia, dtype=float).reshape(3, 3)
        object.__setattr__(self, "inertia", 0.5 * (inertia + inertia.T))

    @staticmethod
    def combine(parts: Sequence["MassProperties"]) -> "MassProperties":
        """Mass properties of a rigid union of parts (parallel-axis theorem)."""
        if not parts:
            raise ValueError("cannot combine an empty list of mass properties")
        mass = sum(p.mass for p in parts)
        com = sum(p.mass * p.com for p in parts) / mass
        inertia = np.zeros((3, 3))
        for p in parts:
            d = p.com - com
            inertia += p.inertia + p.mass * (float(d @ d) * np.eye(3) - np.outer(d, d))
        return MassProperties(mass, com, inertia)

    def transformed(self, position: Sequence[float], rotation: np.ndarray) -> "MassProperties":
        """The same body moved by ``rotation`` then ``position`` (a frame change)."""
        r = np.asarray(rotation, dtype=float)
        return MassProperties(self.mass, r @ self.com + np.asarray(position, dtype=float),
                              r @ self.inertia @ r.T)

    @property
    def principal_moments(self) -> np.ndarray:
        """Principal moments of inertia (ascending), the diagonal pybullet takes."""
        return self._principal[0]

    @property
    def principal_axes(self) -> np.ndarray:
        """Right-handed rotation whose columns are the principal axes in the object frame."""
        return self._principal[1]

    @property
    def principal_quaternion(self) -> tuple[float, float, float, float]:
        """The principal axes as a quaternion (x, y, z, w), the inertial frame orientation."""
        return matrix_to_quaternion(self.principal_axes)

    @cached_property
    def _principal(self) -> tuple[np.ndarray, np.ndarray]:
        inertia = self.inertia
        off_diagonal = np.abs(inertia - np.diag(np.diag(inertia))).max()
        if off_diagonal <= 1e-12 * np.abs(inertia).max():
            return np.diag(inertia).copy(), np.eye(3)
        moments, axes = np.linalg.eigh(inertia)
        # the permutation and signs closest to the object axes, so an axis-aligned object keeps its axes
        best = max(itertools.permutations(range(3)), key=lambda perm: sum(abs(axes[i, perm[i]]) for i in range(3)))
        axes, moments = axes[:, best], moments[list(best)]
        axes = axes * np.where(np.diag(axes) < 0.0, -1.0, 1.0)
        if np.linalg.det(axes) < 0.0:
            weakest = int(np.argmin(np.abs(np.diag(axes))))
            axes[:, weakest] = -axes[:, weakest]
        return moments, axes


def mesh_mass_properties(vertices: np.ndarray, triangles: np.ndarray, mass: float) -> MassProperties:
    """Mass properties of a closed, consistently oriented triangle mesh of uniform density.

    Sums signed tetrahedra from the origin (divergence theorem); works for non-convex solids.
    """
    v = np.asarray(vertices, dtype=float)
    a, b, c = (v[np.asarray(triangles)[:, k]] for k in range(3))
    det = np.einsum("ij,ij->i", a, np.cross(b, c))  # 6 x signed volume of each tetrahedron
    volume = det.sum() / 6.0
    if abs(volume) < 1e-15:
        raise ValueError("the mesh encloses no volume")
    first = (det[:, None] * (a + b + c)).sum(axis=0) / 24.0
    s = a + b + c
    second = np.einsum("i,ij,ik->jk", det, a, a) + np.einsum("i,ij,ik->jk", det, b, b) \
        + np.einsum("i,ij,ik->jk", det, c, c) + np.einsum("i,ij,ik->jk", det, s, s)
    second /= 120.0  # integral of x x^T over the solid (signed)
    density = mass / volume  # the sign cancels for inward-oriented meshes
    com = first / volume
    covariance = density * second - mass * np.outer(com, com)
    return MassProperties(mass, com, np.trace(covariance) * np.eye(3) - covariance)


def box_mass_properties(size: Sequence[float], mass: float, centre: Sequence[float] = (0, 0, 0)
                        ) -> MassProperties:
    """Mass properties of a solid axis-aligned box of full extents ``size``."""
    x, y, z = (float(s) for s in size)
    inertia = mass / 12.0 * np.diag([y * y + z * z, x * x + z * z, x * x + y * y])
    return MassProperties(mass, np.asarray(centre, dtype=float), inertia)


# --------------------------------------------------------------------------------------------------
# Primitives
# --------------------------------------------------------------------------------------------------


def _vec(value: Any, length: int, what: str) -> tuple[float, ...]:
    try:
        values = tuple(float(v) for v in value)
    except TypeError:
        raise TypeError(f"{what} must be a sequence of {length} numbers, got {value!r}") from None
    if len(values) != length or not all(math.isfinite(v) for v in values):
        raise ValueError(f"{what} must be {length} finite numbers, got {value!r}")
    return values


def _positive(value: Any, what: str) -> float:
    v = float(value)
    if not (math.isfinite(v) and v > 0.0):
        raise ValueError(f"{what} must be positive and finite, got {value!r}")
    return v


@dataclass(frozen=True, kw_only=True)
class Primitive:
    """Common fields: pose in the object frame, density (kg/m^3) or mass (kg), colour.

    Give exactly one of ``density`` and ``mass``.
    """

    position: Vec3 = (0.0, 0.0, 0.0)
    rpy: Vec3 = (0.0, 0.0, 0.0)
    density: float | None = None
    mass: float | None = None
    rgba: RGBA = (0.7, 0.7, 0.7, 1.0)

    def __post_init__(self) -> None:
        object.__setattr__(self, "position", _vec(self.position, 3, "position"))
        object.__setattr__(self, "rpy", _vec(self.rpy, 3, "rpy"))
        rgba = _vec(self.rgba, 4, "rgba")
        if not all(0.0 <= c <= 1.0 for c in rgba):
            raise ValueError(f"rgba components must lie in [0, 1], got {self.rgba!r}")
        object.__setattr__(self, "rgba", rgba)
        if (self.density is None) == (self.mass is None):
            raise ValueError(f"give exactly one of density and mass, got density={self.density!r}, "
                             f"mass={self.mass!r}")
        if self.density is not None:
            object.__setattr__(self, "density", _positive(self.density, "density"))
        else:
            object.__setattr__(self, "mass", _positive(self.mass, "mass"))

    # -- geometry in the primitive's own frame (overridden by each shape) --
    @property
    def volume(self) -> float:
        raise NotImplementedError

    def _local_centroid(self) -> np.ndarray:
        return np.zeros(3)

    def _local_unit_inertia(self) -> np.ndarray:
        """Inertia per unit mass about the centroid, in the primitive frame."""
        raise NotImplementedError

    def _local_points(self) -> np.ndarray:
        raise NotImplementedError


    # -- derived, in the object frame --
    @property
    def rotation(self) -> np.ndarray:
        return rotation_from_rpy(self.rpy)

    @property
    def total_mass(self) -> float:
        return float(self.mass) if self.mass is not None else float(self.density) * self.volume

    def mass_properties(self) -> MassProperties:
        """Mass, COM and inertia about the COM in the object frame."""
        m = self.total_mass
        local = MassProperties(m, self._local_centroid(), m * self._local_unit_inertia())
        return local.transformed(self.position, self.rotation)

    def points(self) -> np.ndarray:
        """Points on the surface (vertices; round parts as polygons) in the object frame, (N, 3)."""
        return self._local_points() @ self.rotation.T + np.asarray(self.position)

    def aabb(self) -> tuple[np.ndarray, np.ndarray]:
        """Exact axis-aligned bounding box (min, max) in the object frame (polytopes: their vertices)."""
        points = self.points()
        return points.min(axis=0), points.max(axis=0)

    def _shape(self, collision: bool) -> dict[str, Any]:
        """pybullet shape-array entries of this primitive (its collision or its visual geometry)."""
        raise NotImplementedError


@dataclass(frozen=True, kw_only=True)
class Box(Primitive):
    """A box with full extents ``size`` (x, y, z), centred at ``position``."""

    size: Vec3

    def __post_init__(self) -> None:
        super().__post_init__()
        object.__setattr__(self, "size", tuple(_positive(s, "box size") for s in _vec(self.size, 3, "size")))

    @property
    def volume(self) -> float:
        return self.size[0] * self.size[1] * self.size[2]

    def _local_unit_inertia(self) -> np.ndarray:
        return box_mass_properties(self.size, 1.0).inertia

    def _local_points(self) -> np.ndarray:
        h = 0.5 * np.asarray(self.size)
        return np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * h

    def _shape(self, collision: bool) -> dict[str, Any]:
        return {"shapeType": pybullet.GEOM_BOX, "halfExtents": [0.5 * s for s in self.size]}


@dataclass(frozen=True, kw_only=True)
class Cylinder(Primitive):
    """A solid cylinder of ``radius`` and ``height`` with its axis along its local z, centred."""

    radius: float
    height: float

    def __post_init__(self) -> None:
        super().__post_init__()
        object.__setattr__(self, "radius", _positive(self.radius, "cylinder radius"))
        object.__setattr__(self, "height", _positive(self.height, "cylinder height"))

    @property
    def volume(self) -> float:
        return math.pi * self.radius ** 2 * self.height

    def _local_unit_inertia(self) -> np.ndarray:
        r2, h2 = self.radius ** 2, self.height ** 2
        return np.diag([(3 * r2 + h2) / 12.0, (3 * r2 + h2) / 12.0, r2 / 2.0])

    def _local_points(self) -> np.ndarray:
        a = np.linspace(0.0, 2 * math.pi, _CIRCLE_SEGMENTS, endpoint=False)
        ring = np.stack([self.radius * np.cos(a), self.radius * np.sin(a)], axis=1)
        h = 0.5 * self.height
        return np.concatenate([np.c_[ring, np.full(len(a), -h)], np.c_[ring, np.full(len(a), h)]])

    def aabb(self) -> tuple[np.ndarray, np.ndarray]:
        axis = self.rotation[:, 2]
        half = 0.5 * self.height * np.abs(axis) + self.radius * np.sqrt(np.clip(1.0 - axis ** 2, 0.0, 1.0))
        return np.asarray(self.position) - half, np.asarray(self.position) + half

    def _shape(self, collision: bool) -> dict[str, Any]:
        return {"shapeType": pybullet.GEOM_CYLINDER, "radius": self.radius, "length": self.height}


@dataclass(frozen=True, kw_only=True)
class Sphere(Primitive):
    """A solid sphere of ``radius`` centred at ``position``."""

    radius: float

    def __post_init__(self) -> None:
        super().__post_init__()
        object.__setattr__(self, "radius", _positive(self.radius, "sphere radius"))

    @property
    def volume(self) -> float:
        return 4.0 / 3.0 * math.pi * self.radius ** 3

    def _local_unit_inertia(self) -> np.ndarray:
        return np.eye(3) * 0.4 * self.radius ** 2

    def _local_points(self) -> np.ndarray:
        lat = np.linspace(-0.5 * math.pi, 0.5 * math.pi, _CIRCLE_SEGMENTS // 2 + 1)
        lon = np.linspace(0.0, 2 * math.pi, _CIRCLE_SEGMENTS, endpoint=False)
        la, lo = np.meshgrid(lat, lon, indexing="ij")
        pts = np.stack([np.cos(la) * np.cos(lo), np.cos(la) * np.sin(lo), np.sin(la)], axis=-1)
        return self.radius * pts.reshape(-1, 3)

    def aabb(self) -> tuple[np.ndarray, np.ndarray]:
        return np.asarray(self.position) - self.radius, np.asarray(self.position) + self.radius

    def _shape(self, collision: bool) -> dict[str, Any]:
        return {"shapeType": pybullet.GEOM_SPHERE, "radius": self.radius}


@dataclass(frozen=True, kw_only=True)
class Prism(Primitive):
    """A right prism: a convex polygon ``vertices`` (x, y) in the primitive frame, counter-clockwise,
    extruded along local z from -height/2 to +height/2. Three vertices make a triangular prism.

    Built in pybullet as a convex mesh (a generated OBJ file).
    """

    vertices: tuple[tuple[float, float], ...]
    height: float

    def __post_init__(self) -> None:
        super().__post_init__()
        verts = tuple(_vec(v, 2, "prism vertex") for v in self.vertices)
        if len(verts) < 3:
            raise ValueError(f"a prism needs at least 3 vertices, got {len(verts)}")
        object.__setattr__(self, "vertices", verts)
        object.__setattr__(self, "height", _positive(self.height, "prism height"))
        p = np.asarray(verts)
        edges = np.roll(p, -1, axis=0) - p
        turns = edges[:, 0] * np.roll(edges, -1, axis=0)[:, 1] - edges[:, 1] * np.roll(edges, -1, axis=0)[:, 0]
        if not np.all(turns > 1e-12):
            raise ValueError(f"prism vertices must form a convex polygon in counter-clockwise order, got {verts!r}")

    def _fan(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        p = np.asarray(self.vertices)
        return p[0], p[1:-1], p[2:]

    @property
    def area(self) -> float:
        a, b, c = self._fan()
        return float(0.5 * np.sum((b - a)[:, 0] * (c - a)[:, 1] - (b - a)[:, 1] * (c - a)[:, 0]))

    @property
    def volume(self) -> float:
        return self.area * self.height

    def _polygon_moments(self) -> tuple[float, np.ndarray, np.ndarray]:
        """Area, centroid (2,) and second moments about the centroid [[Sxx, Sxy], [Sxy, Syy]]."""
        a, b, c = self._fan()
        areas = 0.5 * ((b - a)[:, 0] * (c - a)[:, 1] - (b - a)[:, 1] * (c - a)[:, 0])
        area = areas.sum()
        centroid = (areas[:, None] * (a + b + c)).sum(axis=0) / (3.0 * area)
        s = a + b + c
        # integral of x x^T over a triangle: A/12 (sum v v^T + (sum v)(sum v)^T)
        second = sum(areas[i] / 12.0 * (np.outer(a, a) + np.outer(b[i], b[i]) + np.outer(c[i], c[i])
                                        + np.outer(s[i], s[i])) for i in range(len(areas)))
        return area, centroid, second - area * np.outer(centroid, centroid)

    def _local_centroid(self) -> np.ndarray:
        _, centroid, _ = self._polygon_moments()
        return np.array([centroid[0], centroid[1], 0.0])

    def _local_unit_inertia(self) -> np.ndarray:
        area, _, s = self._polygon_moments()
        h = self.height
        z2 = h * h / 12.0  # mean of z^2 over the height
        return np.array([
            [s[1, 1] / area + z2, -s[0, 1] / area, 0.0],
            [-s[0, 1] / area, s[0, 0] / area + z2, 0.0],
            [0.0, 0.0, (s[0, 0] + s[1, 1]) / area],
        ])

    def _local_points(self) -> np.ndarray:
        p = np.asarray(self.vertices)
        h = 0.5 * self.height
        return np.concatenate([np.c_[p, np.full(len(p), -h)], np.c_[p, np.full(len(p), h)]])

    def mesh(self) -> tuple[np.ndarray, np.ndarray]:
        """Vertices (2n, 3) and outward-oriented triangles of the prism in its own frame."""
        n = len(self.vertices)
        tris = [(0, i + 1, i) for i in range(1, n - 1)]  # bottom, facing -z
        tris += [(n, n + i, n + i + 1) for i in range(1, n - 1)]  # top, facing +z
        for i in range(n):
            j = (i + 1) % n
            tris += [(i, j, n + j), (i, n + j, n + i)]
        return self._local_points(), np.array(tris)

    def inset(self, distance: float) -> "Prism":
        """The prism shrunk by ``distance`` on every face (same pose and mass)."""
        if 2.0 * distance >= self.height:
            raise ValueError(f"a prism {self.height} m thick cannot be shrunk by {distance} m per face "
                             f"(pybullet's hull margin); make it thicker")
        p = np.asarray(self.vertices)
        edges = np.roll(p, -1, axis=0) - p
        normals = np.stack([edges[:, 1], -edges[:, 0]], axis=1) / np.linalg.norm(edges, axis=1)[:, None]
        offsets = np.einsum("ij,ij->i", normals, p) - distance  # outward normal . x = offset, moved in
        verts = []
        for i in range(len(p)):
            a = np.stack([normals[i - 1], normals[i]])
            verts.append(tuple(np.linalg.solve(a, [offsets[i - 1], offsets[i]])))
        return replace(self, vertices=tuple(verts), height=self.height - 2.0 * distance)

    def _shape(self, collision: bool) -> dict[str, Any]:
        # pybullet inflates convex hulls by their collision margin: shrink the hull by as much
        prism = self.inset(HULL_MARGIN) if collision else self
        return {"shapeType": pybullet.GEOM_MESH, "fileName": _prism_obj_file(prism), "meshScale": [1.0, 1.0, 1.0]}


# --------------------------------------------------------------------------------------------------
# Object specifications
# --------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class ReferenceGrasp:
    """A grasp in the object frame: point (x, y) in metres on the footprint, ``yaw`` the angle of the
    jaw-closing axis about z (radians); whether it should succeed, and why."""

    x: float
    y: float
    yaw: float
    expect_success: bool
    note: str = ""

    def __post_init__(self) -> None:
        for what in ("x", "y", "yaw"):
            value = float(getattr(self, what))
            if not math.isfinite(value):
                raise ValueError(f"reference grasp {what} must be finite, got {getattr(self, what)!r}")
            object.__setattr__(self, what, value)
        object.__setattr__(self, "expect_success", bool(self.expect_success))

    def in_world(self, position: Sequence[float], yaw: float) -> tuple[float, float, float]:
        """World (x, y, closing-axis yaw) of this grasp for an object at ``position`` with ``yaw``."""
        c, s = math.cos(yaw), math.sin(yaw)
        return (float(position[0]) + c * self.x - s * self.y, float(position[1]) + s * self.x + c * self.y,
                float(yaw) + self.yaw)


Category = Literal["simple", "complex", "user"]
_TOLERANCE = 1e-6  # m, for the object-frame conventions


@dataclass(frozen=True)
class ObjectSpec:
    """A rigid object built from primitives (the paper's Shape Decomposition).

    Frictions are pybullet's coefficients: ``lateral_friction`` (Coulomb, dimensionless; pybullet
    multiplies the two bodies' values), ``spinning_friction`` and ``rolling_friction`` (metres: torque per
    newton of normal force). Its primitives must put the lowest point at z = 0 and the footprint's
    bounding-box centre at the origin (see :func:`place_on_table`).
    """

    name: str
    category: Category
    primitives: tuple[Primitive, ...]
    lateral_friction: float = 0.7
    spinning_friction: float = DEFAULT_SPINNING_FRICTION
    rolling_friction: float = DEFAULT_ROLLING_FRICTION
    restitution: float = DEFAULT_RESTITUTION
    reference_grasps: tuple[ReferenceGrasp, ...] = ()
    description: str = ""

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise ValueError(f"object name must be a non-empty string, got {self.name!r}")
        if self.category not in ("simple", "complex", "user"):
            raise ValueError(f"category must be 'simple', 'complex' or 'user', got {self.category!r}")
        object.__setattr__(self, "primitives", tuple(self.primitives))
        object.__setattr__(self, "reference_grasps", tuple(self.reference_grasps))
        if not self.primitives or not all(isinstance(p, Primitive) for p in self.primitives):
            raise ValueError(f"{self.name}: primitives must be a non-empty sequence of Primitive")
        if len(self.primitives) > MAX_PRIMITIVES:
            raise ValueError(f"{self.name}: at most {MAX_PRIMITIVES} primitives per object (pybullet's limit), "
                             f"got {len(self.primitives)}")
        _positive(self.lateral_friction, "lateral_friction")
        for what in ("spinning_friction", "rolling_friction"):
            if not (math.isfinite(getattr(self, what)) and getattr(self, what) >= 0.0):
                raise ValueError(f"{what} must be >= 0, got {getattr(self, what)!r}")
        if not 0.0 <= self.restitution <= 1.0:
            raise ValueError(f"restitution must lie in [0, 1], got {self.restitution!r}")
        lo, hi = self.aabb
        centre = 0.5 * (lo[:2] + hi[:2])
        if abs(lo[2]) > _TOLERANCE or np.abs(centre).max() > _TOLERANCE:
            raise ValueError(f"{self.name}: the lowest point must be at z = 0 and the footprint centred at the "
                             f"origin, got z_min={lo[2]:.6f}, footprint centre={tuple(np.round(centre, 6))}; "
                             f"use place_on_table()")

    @cached_property
    def mass_properties(self) -> MassProperties:
        return MassProperties.combine([p.mass_properties() for p in self.primitives])

    @property
    def mass(self) -> float:
        return self.mass_properties.mass

    @cached_property
    def vertices(self) -> np.ndarray:
        """Object-frame points of the collision geometry (round surfaces as polygons), (N, 3)."""
        return np.concatenate([p.points() for p in self.primitives])

    @cached_property
    def aabb(self) -> tuple[np.ndarray, np.ndarray]:
        """Exact axis-aligned bounding box (min, max) of the object in its frame."""
        boxes = [p.aabb() for p in self.primitives]
        return np.min([b[0] for b in boxes], axis=0), np.max([b[1] for b in boxes], axis=0)

    @property
    def good_grasps(self) -> tuple[ReferenceGrasp, ...]:
        return tuple(g for g in self.reference_grasps if g.expect_success)

    @property
    def bad_grasps(self) -> tuple[ReferenceGrasp, ...]:
        return tuple(g for g in self.reference_grasps if not g.expect_success)


def place_on_table(primitives: Sequence[Primitive], grasps: Sequence[ReferenceGrasp] = ()
                   ) -> tuple[tuple[Primitive, ...], tuple[ReferenceGrasp, ...]]:
    """Translate primitives (and grasps given in the same frame) into the object-frame convention:
    lowest point at z = 0, footprint bounding-box centre at the origin."""
    lo = np.min([p.aabb()[0] for p in primitives], axis=0)
    hi = np.max([p.aabb()[1] for p in primitives], axis=0)
    shift = np.array([-0.5 * (lo[0] + hi[0]), -0.5 * (lo[1] + hi[1]), -lo[2]])
    moved = tuple(replace(p, position=tuple(np.asarray(p.position) + shift)) for p in primitives)
    moved_grasps = tuple(ReferenceGrasp(g.x + shift[0], g.y + shift[1], g.yaw, g.expect_success, g.note)
                         for g in grasps)
    return moved, moved_grasps


# --------------------------------------------------------------------------------------------------
# The paper's 11 objects. One table per object: every dimension (m), density (kg/m^3) and friction.
# Frames below are "design frames"; place_on_table() moves each object (and its grasps) into the
# object-frame convention. Grasp yaw = direction of the jaw-closing axis (0: along x, pi/2: along y).
# Design rules (the notes of the reference grasps say which one applies):
# - a good grasp closes across a dimension < 70 mm close to the COM, with both pads clear of the rest;
# - a bad grasp lies on the object and fails for a physical reason: a pad lands on top of the object
#   (the chord along the closing axis, from the grasp point, exceeds the 42.5 mm half-opening; the
#   force-limited descent stops there), or the gravity torque about the closing axis exceeds what
#   friction on the pads can resist (the hammer's handle end), or a pad lands on the ball's shoulder.
# All were checked in the env (scripts/check_reference_grasps.py, both robot modes, 20 poses each).
# --------------------------------------------------------------------------------------------------

_HALF_OPEN = 0.5 * GRIPPER_MAX_OPENING

OBJECT_TABLES: Mapping[str, Mapping[str, float]] = MappingProxyType({
    # a square wooden bar lying along x
    "bar": MappingProxyType(dict(length=0.200, width=0.025, height=0.025, density=WOOD, friction=0.6)),
    # a painted wooden ball; friction 0.5 so that pads squeezing it far off-centre push it out
    "sphere": MappingProxyType(dict(diameter=0.065, density=PINE, friction=0.5)),
    # an isosceles triangular prism standing on its triangle: base along x, apex at +y
    "triangle": MappingProxyType(dict(base=0.100, apex_height=0.060, thickness=0.040, density=WOOD,
                                      friction=0.6)),
    # an upright wooden cylinder
    "cylinder": MappingProxyType(dict(diameter=0.060, height=0.080, density=WOOD, friction=0.6)),
    # a wooden box: longer than the opening along x, graspable across y
    "box": MappingProxyType(dict(length=0.120, width=0.050, height=0.050, density=PINE, friction=0.6)),
    # a T: crossbar along x at the +y end, stem along y
    "t_shape": MappingProxyType(dict(bar_length=0.120, stem_length=0.090, width=0.030, height=0.030,
                                     density=WOOD, friction=0.6)),
    # a hammer along x: wooden handle from x=0, steel head at the +x end
    "hammer": MappingProxyType(dict(handle_length=0.180, handle_width=0.030, handle_height=0.020,
                                    head_length=0.030, head_width=0.080, head_height=0.025,
                                    handle_density=WOOD, head_density=STEEL, friction=0.6)),
    # a T (arms along x, stem along -y) with a tall cylindrical hub at the junction, like a pipe tee
    "modified_t_shape": MappingProxyType(dict(arm_length=0.040, stem_length=0.080, width=0.028, height=0.028,
                                              hub_diameter=0.050, hub_height=0.055, density=WOOD,
                                              friction=0.6)),
    # a box too wide to grasp in any direction, with a knob on its lid (the only graspable part)
    "modified_box": MappingProxyType(dict(length=0.100, width=0.090, height=0.040, knob_length=0.060,
                                          knob_width=0.025, knob_height=0.030, density=PINE, friction=0.6)),
    # a mug: wall as a ring of trapezoidal segments, open at the top, bottom disc, handle at +x
    "cup": MappingProxyType(dict(outer_diameter=0.100, wall=0.015, height=0.075, bottom=0.006, segments=12,
                                 handle_reach=0.028, handle_width=0.016, handle_bar=0.012, handle_arm=0.012,
                                 handle_gap_bottom=0.012, density=POLYPROPYLENE, friction=0.6)),
    # closed scissors along x: plastic finger loops at -x, steel pivot block, steel blades towards +x
    "scissors": MappingProxyType(dict(loop_length=0.045, loop_width=0.030, loop_bar=0.012, loop_gap=0.0,
                                      loop_height=0.010, pivot_size=0.024, pivot_height=0.010,
                                      blade_length=0.100, blade_root_width=0.018, blade_tip_width=0.010,
                                      blade_thickness=0.006, handle_density=ABS, pivot_density=STEEL,
                                      blade_density=STEEL, friction=0.6)),
})

COLOURS: Mapping[str, RGBA] = MappingProxyType({
    "bar": (0.95, 0.55, 0.10, 1.0),  # orange
    "sphere": (0.85, 0.12, 0.12, 1.0),  # red
    "triangle": (0.95, 0.85, 0.15, 1.0),  # yellow
    "cylinder": (0.15, 0.35, 0.85, 1.0),  # blue
    "box": (0.20, 0.70, 0.30, 1.0),  # green
    "t_shape": (0.55, 0.25, 0.75, 1.0),  # purple
    "hammer_handle": (0.80, 0.62, 0.40, 1.0),  # light wood
    "hammer_head": (0.30, 0.32, 0.36, 1.0),  # dark steel
    "modified_t_shape": (0.00, 0.60, 0.60, 1.0),  # teal
    "modified_t_shape_hub": (0.00, 0.40, 0.45, 1.0),  # dark teal
    "modified_box": (0.95, 0.50, 0.70, 1.0),  # pink
    "modified_box_knob": (0.60, 0.15, 0.35, 1.0),  # maroon
    "cup": (0.45, 0.75, 0.95, 1.0),  # sky blue
    "scissors_handle": (0.60, 0.85, 0.10, 1.0),  # lime
    "scissors_blade": (0.78, 0.80, 0.83, 1.0),  # silver
})


def _bar(t: Mapping[str, float]) -> tuple[list[Primitive], list[ReferenceGrasp], str]:
    L, W, H = t["length"], t["width"], t["height"]
    parts = [Box(size=(L, W, H), position=(0, 0, H / 2), density=t["density"], rgba=COLOURS["bar"])]
    grasps = [
        ReferenceGrasp(0.0, 0.0, math.pi / 2, True, "across the width at the centre"),
        ReferenceGrasp(0.25 * L, 0.0, math.pi / 2, True, "across the width, a quarter length off-centre"),
        ReferenceGrasp(0.0, 0.0, 0.0, False, "along the length: longer than the opening, pads land on top"),
        ReferenceGrasp(-0.25 * L, 0.0, 0.0, False, "along the length off-centre: pads land on top"),
    ]
    return parts, grasps, "a square bar; graspable across its width anywhere, never along it"


def _sphere(t: Mapping[str, float]) -> tuple[list[Primitive], list[ReferenceGrasp], str]:
    R = 0.5 * t["diameter"]
    parts = [Sphere(radius=R, position=(0, 0, R), density=t["density"], rgba=COLOURS["sphere"])]
    # Centred, the fingertips stop 12.5 mm above the equator: the pad edges meet the ball at
    # asin(12.5/32.5) = 23 deg below the horizontal, tan 23 = 0.42 < friction 0.5, so it holds (at a
    # diameter of 70 mm, tan = 0.48, it slips out: keep the diameter <= 68 mm). Offset along the closing
    # axis by more than the clearance (42.5 mm - 30 mm at the fingertips), a pad lands on the ball's
    # shoulder; the force-limited descent stops there, far above the equator, and the squeezed ball
    # slips out. (Offsets across the pads are held up to ~0.9 R: the pads are 22 mm wide.)
    grasps = [
        ReferenceGrasp(0.0, 0.0, 0.0, True, "centred"),
        ReferenceGrasp(0.0, 0.0, math.pi / 2, True, "centred, other direction"),
        ReferenceGrasp(0.5 * R, 0.0, 0.0, False,
                       "off-centre along the closing axis: a pad lands on the shoulder, the ball slips out"),
        ReferenceGrasp(0.6 * R * math.cos(2.0), 0.6 * R * math.sin(2.0), 2.0, False,
                       "off-centre along the closing axis, another direction"),
    ]
    return parts, grasps, "a ball too large to be grasped off-centre"


def _triangle(t: Mapping[str, float]) -> tuple[list[Primitive], list[ReferenceGrasp], str]:
    B, Hy, T = t["base"], t["apex_height"], t["thickness"]
    parts = [Prism(vertices=((-B / 2, 0.0), (B / 2, 0.0), (0.0, Hy)), height=T, position=(0, 0, T / 2),
                   density=t["density"], rgba=COLOURS["triangle"])]
    grasps = [
        ReferenceGrasp(0.0, Hy / 2, math.pi / 2, True, "base face to apex, mid-height"),
        ReferenceGrasp(0.0, Hy / 3, math.pi / 2, True, "base face to apex, through the centroid"),
        ReferenceGrasp(0.3 * B, 0.08 * Hy, 0.0, False, "along the base near a corner: a pad lands on top"),
        ReferenceGrasp(-0.3 * B, 0.08 * Hy, 0.0, False, "along the base near the other corner"),
    ]
    return parts, grasps, ("a triangular prism standing on its triangle (the outline the camera sees; "
                           "the pads meet vertical faces)")


def _cylinder(t: Mapping[str, float]) -> tuple[list[Primitive], list[ReferenceGrasp], str]:
    R, H = 0.5 * t["diameter"], t["height"]
    parts = [Cylinder(radius=R, height=H, position=(0, 0, H / 2), density=t["density"], rgba=COLOURS["cylinder"])]
    off = _HALF_OPEN - R + 0.012  # a pad lands 12 mm inside the rim of the flat top
    grasps = [
        ReferenceGrasp(0.0, 0.0, 0.0, True, "centred"),
        ReferenceGrasp(0.0, 0.0, math.pi / 3, True, "centred, another direction"),
        ReferenceGrasp(off, 0.0, 0.0, False, "offset along the closing axis: a pad lands on the top face"),
        ReferenceGrasp(-off * math.cos(math.pi / 4), -off * math.sin(math.pi / 4), math.pi / 4, False,
                       "offset along the closing axis: a pad lands on the top face"),
    ]
    return parts, grasps, "an upright cylinder; graspable when centred between the jaws"


def _box(t: Mapping[str, float]) -> tuple[list[Primitive], list[ReferenceGrasp], str]:
    L, W, H = t["length"], t["width"], t["height"]
    parts = [Box(size=(L, W, H), position=(0, 0, H / 2), density=t["density"], rgba=COLOURS["box"])]
    grasps = [
        ReferenceGrasp(0.0, 0.0, math.pi / 2, True, "across the narrow side at the centre"),
        ReferenceGrasp(0.25 * L, 0.0, math.pi / 2, True, "across the narrow side, off-centre"),
        ReferenceGrasp(0.0, 0.0, 0.0, False, "across the long side: wider than the opening"),
        ReferenceGrasp(0.25 * L, 0.0, 0.0, False, "along the long side off-centre: a pad lands on top"),
    ]
    return parts, grasps, "a box wider than the opening one way and narrower the other"


def _t_shape(t: Mapping[str, float]) -> tuple[list[Primitive], list[ReferenceGrasp], str]:
    Lb, Ls, W, H = t["bar_length"], t["stem_length"], t["width"], t["height"]
    c, d = COLOURS["t_shape"], t["density"]
    parts = [
        Box(size=(Lb, W, H), position=(0, Ls + W / 2, H / 2), density=d, rgba=c),  # crossbar
        Box(size=(W, Ls, H), position=(0, Ls / 2, H / 2), density=d, rgba=c),  # stem
    ]
    grasps = [
        ReferenceGrasp(0.0, Ls - 0.020, 0.0, True, "across the stem near the crossbar"),
        ReferenceGrasp(0.25 * Lb, Ls + W / 2, math.pi / 2, True, "across the crossbar beside the stem"),
        ReferenceGrasp(0.0, Ls + W / 2, 0.0, False, "along the crossbar: longer than the opening"),
        ReferenceGrasp(0.0, Ls / 3, math.pi / 2, False, "along the stem: a pad lands on the stem"),
    ]
    return parts, grasps, "a T of two bars"


def _hammer(t: Mapping[str, float]) -> tuple[list[Primitive], list[ReferenceGrasp], str]:
    Lh, Wh, Hh = t["handle_length"], t["handle_width"], t["handle_height"]
    Lk, Wk, Hk = t["head_length"], t["head_width"], t["head_height"]
    parts = [
        Box(size=(Lh, Wh, Hh), position=(Lh / 2, 0, Hh / 2), density=t["handle_density"],
            rgba=COLOURS["hammer_handle"]),
        Box(size=(Lk, Wk, Hk), position=(Lh + Lk / 2, 0, Hk / 2), density=t["head_density"],
            rgba=COLOURS["hammer_head"]),
    ]
    head_x = Lh + Lk / 2
    grasps = [
        ReferenceGrasp(Lh - 0.025, 0.0, math.pi / 2, True, "across the handle next to the head (near the COM)"),
        ReferenceGrasp(head_x, Wk / 2 - 0.007, 0.0, True, "across the head near its end, pads clear of the handle"),
        ReferenceGrasp(0.015, 0.0, math.pi / 2, False,
                       "far end of the handle: the head's weight twists the hammer out of the jaws"),
        ReferenceGrasp(0.06, 0.0, math.pi / 2, False, "handle, far from the head: twists out"),
        ReferenceGrasp(head_x, 0.25 * Wk, math.pi / 2, False, "along the head: wider than the opening"),
    ]
    return parts, grasps, "a hammer: wooden handle, steel head (COM near the head)"


def _modified_t_shape(t: Mapping[str, float]) -> tuple[list[Primitive], list[ReferenceGrasp], str]:
    La, Ls, W, H = t["arm_length"], t["stem_length"], t["width"], t["height"]
    R, Hc = 0.5 * t["hub_diameter"], t["hub_height"]
    c, d = COLOURS["modified_t_shape"], t["density"]
    parts = [
        Cylinder(radius=R, height=Hc, position=(0, 0, Hc / 2), density=d, rgba=COLOURS["modified_t_shape_hub"]),
        Box(size=(La, W, H), position=(-R - La / 2, 0, H / 2), density=d, rgba=c),  # left arm
        Box(size=(La, W, H), position=(R + La / 2, 0, H / 2), density=d, rgba=c),  # right arm
        Box(size=(W, Ls, H), position=(0, -R - Ls / 2, H / 2), density=d, rgba=c),  # stem
    ]
    grasps = [
        ReferenceGrasp(0.0, 0.0, 0.0, True, "across the hub (pads pass above the arms)"),
        ReferenceGrasp(0.0, 0.0, math.pi / 2, True, "across the hub (pads pass above the stem)"),
        ReferenceGrasp(0.0, -R - 0.025, math.pi / 2, False, "along the stem: pads land on the stem and the hub"),
        ReferenceGrasp(0.0, -R - Ls + 0.020, math.pi / 2, False, "along the stem near its end: a pad lands on it"),
    ]
    return parts, grasps, "a T with a tall cylindrical hub at the junction, like a pipe tee"


def _modified_box(t: Mapping[str, float]) -> tuple[list[Primitive], list[ReferenceGrasp], str]:
    L, W, H = t["length"], t["width"], t["height"]
    Lk, Wk, Hk = t["knob_length"], t["knob_width"], t["knob_height"]
    d = t["density"]
    parts = [
        Box(size=(L, W, H), position=(0, 0, H / 2), density=d, rgba=COLOURS["modified_box"]),
        Box(size=(Lk, Wk, Hk), position=(0, 0, H + Hk / 2), density=d, rgba=COLOURS["modified_box_knob"]),
    ]
    grasps = [
        ReferenceGrasp(0.0, 0.0, math.pi / 2, True, "across the knob (pads stay above the lid)"),
        ReferenceGrasp(0.0, 0.0, 0.0, True, "along the knob"),
        ReferenceGrasp(0.35 * L, 0.3 * W, 0.0, False, "on the lid near a corner: the pads land on the lid"),
        ReferenceGrasp(-0.42 * L, -0.3 * W, math.pi / 2, False,
                       "on the lid beyond the knob's end: the pads land on the lid and close on nothing"),
    ]
    return parts, grasps, "a box too wide to grasp either way, with a knob on its lid"


def _cup(t: Mapping[str, float]) -> tuple[list[Primitive], list[ReferenceGrasp], str]:
    Ro, wall, H, Hb, n = 0.5 * t["outer_diameter"], t["wall"], t["height"], t["bottom"], int(t["segments"])
    Ri = Ro - wall
    d, c = t["density"], COLOURS["cup"]
    half = math.pi / n
    # the bottom: the polygon inside the ring (exactly, so that it neither overlaps nor leaves gaps)
    inner = tuple((Ri * math.cos((2 * k - 1) * half), Ri * math.sin((2 * k - 1) * half)) for k in range(n))
    parts: list[Primitive] = [Prism(vertices=inner, height=Hb, position=(0, 0, Hb / 2), density=d, rgba=c)]
    # ring segment k: a trapezoid between the inner and outer circles (exact ring polygon, no overlaps)
    seg = ((Ri * math.cos(half), -Ri * math.sin(half)), (Ro * math.cos(half), -Ro * math.sin(half)),
           (Ro * math.cos(half), Ro * math.sin(half)), (Ri * math.cos(half), Ri * math.sin(half)))
    for k in range(n):
        parts.append(Prism(vertices=seg, height=H, position=(0, 0, H / 2), rpy=(0, 0, 2 * half * k),
                           density=d, rgba=c))
    # handle at +x: two arms and an outer bar, a vertical loop; starts at the flat of segment 0
    x0 = Ro * math.cos(half)
    reach, Wd, bar, arm, gap = (t["handle_reach"], t["handle_width"], t["handle_bar"], t["handle_arm"],
                                t["handle_gap_bottom"])
    arm_len = reach - bar
    parts += [
        Box(size=(arm_len, Wd, arm), position=(x0 + arm_len / 2, 0, H - arm / 2), density=d, rgba=c),
        Box(size=(arm_len, Wd, arm), position=(x0 + arm_len / 2, 0, gap + arm / 2), density=d, rgba=c),
        Box(size=(bar, Wd, H - gap), position=(x0 + reach - bar / 2, 0, gap + (H - gap) / 2), density=d, rgba=c),
    ]
    rim = 0.5 * (Ri + Ro)
    grasps = [
        ReferenceGrasp(0.0, rim, math.pi / 2, True, "rim, one jaw inside the cup"),
        ReferenceGrasp(-rim, 0.0, 0.0, True, "rim opposite the handle, one jaw inside"),
        ReferenceGrasp(x0 + reach - 0.012, 0.0, math.pi / 2, True, "across the handle"),
        ReferenceGrasp(0.0, 0.0, 0.0, False, "across the full width: wider than the opening, pads land on the rim"),
        ReferenceGrasp(0.0, 0.0, math.pi / 2, False, "across the full width, the other way"),
    ]
    return parts, grasps, "a mug, open at the top, with a handle"


def _scissors(t: Mapping[str, float]) -> tuple[list[Primitive], list[ReferenceGrasp], str]:
    Ll, Wl, bar, gap, Hl = t["loop_length"], t["loop_width"], t["loop_bar"], t["loop_gap"], t["loop_height"]
    P, Hp = t["pivot_size"], t["pivot_height"]
    Lb, Wr, Wt, Tb = t["blade_length"], t["blade_root_width"], t["blade_tip_width"], t["blade_thickness"]
    dh, db, ch = t["handle_density"], t["blade_density"], COLOURS["scissors_handle"]
    parts: list[Primitive] = [Box(size=(P, P, Hp), position=(0, 0, Hp / 2), density=t["pivot_density"],
                                  rgba=COLOURS["scissors_blade"])]
    for sign in (-1.0, 1.0):  # two finger loops behind the pivot, side by side in y
        yc = sign * (gap / 2 + Wl / 2)
        xc = -P / 2 - Ll / 2
        side = Ll - 2 * bar  # the side bars between the two end bars (each part >= bar wide in the image)
        parts += [
            Box(size=(bar, Wl, Hl), position=(xc - Ll / 2 + bar / 2, yc, Hl / 2), density=dh, rgba=ch),
            Box(size=(bar, Wl, Hl), position=(xc + Ll / 2 - bar / 2, yc, Hl / 2), density=dh, rgba=ch),
            Box(size=(side, bar, Hl), position=(xc, yc - Wl / 2 + bar / 2, Hl / 2), density=dh, rgba=ch),
            Box(size=(side, bar, Hl), position=(xc, yc + Wl / 2 - bar / 2, Hl / 2), density=dh, rgba=ch),
        ]
    x0 = P / 2
    parts.append(Prism(vertices=((x0, -Wr / 2), (x0 + Lb, -Wt / 2), (x0 + Lb, Wt / 2), (x0, Wr / 2)),
                       height=Tb, position=(0, 0, Tb / 2), density=db, rgba=COLOURS["scissors_blade"]))
    grasps = [
        ReferenceGrasp(0.0, 0.0, math.pi / 2, True, "across the pivot block"),
        ReferenceGrasp(-P / 2 - 0.3 * Ll, 0.0, math.pi / 2, True, "across both finger loops, near the pivot"),
        ReferenceGrasp(x0 + 0.45 * Lb, 0.0, 0.0, False, "along the blades: both pads land on them"),
        ReferenceGrasp(x0 + 0.55 * Lb, 0.0, 0.3, False, "along the blades, slanted: both pads land on them"),
    ]
    return parts, grasps, "closed scissors: plastic finger loops, steel pivot block and blades"


_BUILDERS = {
    "bar": _bar, "sphere": _sphere, "triangle": _triangle, "cylinder": _cylinder, "box": _box,
    "t_shape": _t_shape, "hammer": _hammer, "modified_t_shape": _modified_t_shape,
    "modified_box": _modified_box, "cup": _cup, "scissors": _scissors,
}



def object_names() -> tuple[str, ...]:
    """Names of the built-in objects, in the paper's order."""
    return OBJECT_SETS["all"]


def build_object_spec(name: str, **overrides: float) -> ObjectSpec:
    """Build a built-in object from its table, with some entries replaced (for tuning), e.g.
    ``build_object_spec("hammer", head_density=5000.0, friction=0.5)``."""
    if name not in OBJECT_TABLES:
        raise ValueError(_unknown_name_message(name))
    table = dict(OBJECT_TABLES[name])
    unknown = sorted(set(overrides) - set(table))
    if unknown:
        raise ValueError(f"{name}: unknown table entries {unknown}; valid entries: {sorted(table)}")
    for key, value in overrides.items():
        table[key] = float(value)
        if not (math.isfinite(table[key]) and table[key] >= 0.0):
            raise ValueError(f"{name}.{key} must be finite and >= 0, got {value!r}")
    parts, grasps, description = _BUILDERS[name](table)
    parts, grasps = place_on_table(parts, grasps)
    category: Category = "simple" if name in OBJECT_SETS["simple"] else "complex"
    return ObjectSpec(name=name, category=category, primitives=parts, lateral_friction=table["friction"],
                      reference_grasps=grasps, description=description)


_SPECS: dict[str, ObjectSpec] = {}


def get_object_spec(name: str) -> ObjectSpec:
    """The built-in object ``name`` (built once, then shared)."""
    if name not in _SPECS:
        _SPECS[name] = build_object_spec(name)
    return _SPECS[name]


def _unknown_name_message(name: Any) -> str:
    return (f"unknown object {name!r}; valid names: {', '.join(object_names())}; sets: "
            f"{', '.join(OBJECT_SETS)}; or a path to a .urdf or .obj file")


# --------------------------------------------------------------------------------------------------
# User objects: OBJ meshes and URDF files
# --------------------------------------------------------------------------------------------------


class ObjectFileNotFoundError(FileNotFoundError, ValueError):
    """A user object file does not exist (both a FileNotFoundError and a ValueError)."""


@dataclass(frozen=True)
class UserObject:
    """An object from the user's ``.obj`` mesh or ``.urdf`` file; build it with :func:`load_user_object`.

    OBJ: the collision shape is the convex hull of the mesh (one hull per ``o`` group: pybullet's
    GEOM_MESH for moving bodies); the mass is the user's (default 0.2 kg), spread uniformly over the mesh
    volume when the mesh is closed, else over its bounding box. URDF: loaded with ``loadURDF`` with its own
    masses, inertias and (unless given) friction. Both are shifted so that they rest on the table (lowest
    point at z = 0, footprint centred) in the frame the file defines.
    """

    name: str
    kind: Literal["obj", "urdf"]
    path: str
    scale: float = 1.0
    user_mass: float | None = None
    lateral_friction: float | None = None
    rgba: RGBA = (0.85, 0.45, 0.15, 1.0)
    spinning_friction: float = DEFAULT_SPINNING_FRICTION
    rolling_friction: float = DEFAULT_ROLLING_FRICTION
    restitution: float = DEFAULT_RESTITUTION
    # derived from the file (not part of equality):
    offset: Vec3 = field(default=(0.0, 0.0, 0.0), compare=False)  # object-frame origin in file coordinates
    vertices: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)), compare=False, repr=False)
    mass_properties: MassProperties | None = field(default=None, compare=False, repr=False)
    category: Category = field(default="user", init=False)
    reference_grasps: tuple[ReferenceGrasp, ...] = field(default=(), init=False, compare=False)

    @property
    def mass(self) -> float | None:
        """Total mass for an OBJ; None for a URDF (its own, read it from pybullet)."""
        return None if self.mass_properties is None else self.mass_properties.mass

    @property
    def aabb(self) -> tuple[np.ndarray, np.ndarray]:
        return self.vertices.min(axis=0), self.vertices.max(axis=0)


def read_obj(path: str | os.PathLike[str]) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (N, 3) and triangles (M, 3) of a Wavefront OBJ file (polygons fan-triangulated)."""
    vertices: list[tuple[float, float, float]] = []
    triangles: list[tuple[int, int, int]] = []
    with open(path, encoding="utf-8", errors="replace") as f:
        for line_no, line in enumerate(f, 1):
            parts = line.split()
            if not parts:
                continue
            try:
                if parts[0] == "v":
                    vertices.append((float(parts[1]), float(parts[2]), float(parts[3])))
                elif parts[0] == "f":
                    idx = [int(p.split("/")[0]) for p in parts[1:]]
                    idx = [i - 1 if i > 0 else len(vertices) + i for i in idx]
                    triangles += [(idx[0], idx[k], idx[k + 1]) for k in range(1, len(idx) - 1)]
            except (IndexError, ValueError):
                raise ValueError(f"{path}:{line_no}: cannot parse OBJ line {line.strip()!r}") from None
    if len(vertices) < 4:
        raise ValueError(f"{path}: an OBJ object needs at least 4 vertices, found {len(vertices)}")
    v = np.asarray(vertices, dtype=float)
    t = np.asarray(triangles, dtype=int).reshape(-1, 3)
    if t.size and (t.min() < 0 or t.max() >= len(v)):
        raise ValueError(f"{path}: a face refers to a vertex that does not exist")
    if not np.all(np.isfinite(v)):
        raise ValueError(f"{path}: vertices must be finite")
    return v, t


def _is_closed(triangles: np.ndarray) -> bool:
    """Every directed edge appears once and its reverse once: a closed, consistently oriented surface."""
    if len(triangles) < 4:
        return False
    edges = np.concatenate([triangles[:, [0, 1]], triangles[:, [1, 2]], triangles[:, [2, 0]]])
    forward = {tuple(e) for e in edges.tolist()}
    return len(forward) == len(edges) and all((b, a) in forward for a, b in forward)


def load_user_object(path: str | os.PathLike[str], *, mass: float | None = None, scale: float = 1.0,
                     name: str | None = None, friction: float | None = None,
                     rgba: Sequence[float] | None = None) -> UserObject:
    """Read a user's ``.obj`` or ``.urdf`` file into a :class:`UserObject`.

    :param mass: OBJ only: total mass in kg (default 0.2). A URDF keeps the masses it declares.
    :param scale: uniform scale of the file's geometry.
    :param name: the object's name (default: the file stem).
    :param friction: lateral friction (OBJ default 0.8; a URDF keeps its own unless given).
    :param rgba: OBJ only: colour.
    """
    p = Path(path).expanduser()
    if not p.is_file():
        raise ObjectFileNotFoundError(f"object file not found: {str(path)!r}")
    kind = p.suffix.lower().lstrip(".")
    if kind not in ("obj", "urdf"):
        raise ValueError(f"a user object must be a .obj or .urdf file, got {str(path)!r}")
    scale = _positive(scale, "scale")
    if friction is not None:
        friction = _positive(friction, "friction")
    name = name if name is not None else p.stem
    if not isinstance(name, str) or not name:
        raise ValueError(f"object name must be a non-empty string, got {name!r}")
    if kind == "urdf" and (mass is not None or rgba is not None):
        raise ValueError(f"{str(path)!r}: a URDF declares its own masses and colours; mass/rgba apply to OBJ only")
    if kind == "obj":
        verts, tris = read_obj(p)
        verts = verts * scale
        lo, hi = verts.min(axis=0), verts.max(axis=0)
        offset = np.array([0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1]), lo[2]])
        verts = verts - offset
        total = DEFAULT_USER_MASS if mass is None else _positive(mass, "mass")
        if _is_closed(tris):
            props = mesh_mass_properties(verts, tris, total)
        else:
            lo, hi = verts.min(axis=0), verts.max(axis=0)
            props = box_mass_properties(hi - lo, total, 0.5 * (lo + hi))
        colour = _vec(rgba, 4, "rgba") if rgba is not None else UserObject.rgba
        return UserObject(name=name, kind="obj", path=str(p.resolve()), scale=scale, user_mass=total,
                          lateral_friction=friction if friction is not None else DEFAULT_USER_FRICTION,
                          rgba=colour, offset=tuple(offset), vertices=verts, mass_properties=props)
    lo, hi = _urdf_bounds(p, scale)
    offset = np.array([0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1]), lo[2]])
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    return UserObject(name=name, kind="urdf", path=str(p.resolve()), scale=scale, lateral_friction=friction,
                      offset=tuple(offset), vertices=corners - offset)


def _urdf_bounds(path: Path, scale: float) -> tuple[np.ndarray, np.ndarray]:
    """Axis-aligned bounds of a URDF's collision geometry in its base-link frame (one private DIRECT
    client; pybullet's AABBs, which include small collision margins)."""
    try:
        ET.parse(path)
    except ET.ParseError as e:
        raise ValueError(f"{str(path)!r} is not a valid URDF (XML) file: {e}") from None
    client = BulletClient(connection_mode=pybullet.DIRECT)
    try:
        try:
            body = client.loadURDF(str(path), globalScaling=scale)
        except pybullet.error as e:
            raise ValueError(f"pybullet cannot load {str(path)!r}: {e}") from None
        boxes = [client.getAABB(body, link) for link in range(-1, client.getNumJoints(body))]
        lo = np.min([b[0] for b in boxes], axis=0)
        hi = np.max([b[1] for b in boxes], axis=0)
        # loadURDF placed the base link frame at the origin with identity orientation
        return lo, hi
    finally:
        client.disconnect()


AnyObject = Union[ObjectSpec, UserObject]
_USER_KEYS = ("path", "mass", "scale", "name", "friction", "rgba")


def resolve_objects(objects: Any) -> list[AnyObject]:
    """Resolve an ``objects=`` argument into a list of objects, in the order given (repeats kept).

    Accepts a built-in name, a set name (``simple``, ``complex``, ``all``), a path to a ``.urdf`` or
    ``.obj`` file, a dict ``{"path": ..., "mass": ..., "scale": ..., "name": ..., "friction": ...,
    "rgba": ...}``, an ObjectSpec/UserObject, or a list/tuple mixing these. Unknown names raise a
    ValueError listing the valid names and sets; a missing file raises one naming the path.
    """
    resolved = list(_resolve(objects))
    if not resolved:
        raise ValueError("objects must name at least one object")
    by_name: dict[str, AnyObject] = {}
    for obj in resolved:
        if by_name.setdefault(obj.name, obj) != obj:
            raise ValueError(f"two different objects are named {obj.name!r}; give one of them another name")
    return resolved


def _resolve(item: Any) -> list[AnyObject]:
    if isinstance(item, (ObjectSpec, UserObject)):
        return [item]
    if isinstance(item, os.PathLike):
        return [load_user_object(item)]
    if isinstance(item, str):
        if item in OBJECT_SETS:
            return [get_object_spec(n) for n in OBJECT_SETS[item]]
        if item in OBJECT_TABLES:
            return [get_object_spec(item)]
        if item.lower().endswith((".obj", ".urdf")):
            return [load_user_object(item)]
        raise ValueError(_unknown_name_message(item))
    if isinstance(item, Mapping):
        unknown = sorted(set(item) - set(_USER_KEYS))
        if unknown or "path" not in item:
            raise ValueError(f"a user object dict needs 'path' and may have {list(_USER_KEYS[1:])}; "
                             f"got keys {sorted(item)}")
        return [load_user_object(item["path"], **{k: v for k, v in item.items() if k != "path"})]
    if isinstance(item, (list, tuple)):
        return [obj for sub in item for obj in _resolve(sub)]
    raise TypeError(f"objects must be a name, a path, a dict or a list of those, got {type(item).__name__}: "
                    f"{item!r}")


# --------------------------------------------------------------------------------------------------
# Building bodies in a BulletClient
# --------------------------------------------------------------------------------------------------

_SHAPES: "weakref.WeakKeyDictionary[BulletClient, dict[Any, tuple[int, int]]]" = weakref.WeakKeyDictionary()


def _link_frame(obj: AnyObject) -> tuple[np.ndarray, np.ndarray]:
    """Pose (position, rotation) in the object frame of the body's pybullet base link frame.

    Built-in and OBJ bodies put their link frame at the COM along the principal axes (so pybullet needs no
    inertial offset: with one, its rayTest misses parts of compound shapes). A URDF keeps its own link
    frame, shifted by the object's offset.
    """
    if isinstance(obj, UserObject) and obj.kind == "urdf":
        return -np.asarray(obj.offset), np.eye(3)
    props = obj.mass_properties
    assert props is not None
    return props.com, props.principal_axes


def create_object_body(client: BulletClient, obj: AnyObject, position: Sequence[float] = (0.0, 0.0, 0.0),
                       yaw: float = 0.0) -> int:
    """Create ``obj`` as one rigid body with its object frame at ``position`` (x, y, z), rotated ``yaw``
    about z; with z = 0 it rests on the table. Returns the pybullet body id.

    Built-in and OBJ objects: one base link with a compound collision shape and a matching visual shape
    (both cached per client and object, so repeated creation allocates no new shapes), the link frame at
    the computed COM along the principal axes, the principal moments as the inertia diagonal, and the
    object's friction and restitution. URDF objects are loaded with ``loadURDF`` (graphics shapes cached
    by pybullet). Query and set the object frame with :func:`get_object_pose` / :func:`reset_object_pose`.
    """
    if not isinstance(obj, (ObjectSpec, UserObject)):
        raise TypeError(f"obj must be an ObjectSpec or UserObject, got {type(obj).__name__}")
    pos = np.asarray(_vec(position, 3, "position"))
    yaw = float(yaw)
    if not math.isfinite(yaw):
        raise ValueError(f"yaw must be finite, got {yaw!r}")
    rotation = rotation_from_rpy((0.0, 0.0, yaw))
    link_pos, link_rot = _link_frame(obj)
    base_position = (pos + rotation @ link_pos).tolist()
    base_orientation = matrix_to_quaternion(rotation @ link_rot)
    if isinstance(obj, UserObject) and obj.kind == "urdf":
        body = client.loadURDF(obj.path, basePosition=base_position, baseOrientation=base_orientation,
                               globalScaling=obj.scale, flags=pybullet.URDF_ENABLE_CACHED_GRAPHICS_SHAPES)
        dynamics: dict[str, float] = {"spinningFriction": obj.spinning_friction,
                                      "rollingFriction": obj.rolling_friction, "restitution": obj.restitution}
        if obj.lateral_friction is not None:
            dynamics["lateralFriction"] = obj.lateral_friction
        for link in range(-1, client.getNumJoints(body)):
            client.changeDynamics(body, link, **dynamics)
        return body
    collision, visual = _cached_shapes(client, obj)
    props = obj.mass_properties
    assert props is not None
    body = client.createMultiBody(baseMass=props.mass, baseCollisionShapeIndex=collision,
                                  baseVisualShapeIndex=visual, basePosition=base_position,
                                  baseOrientation=base_orientation)
    dynamics = {"localInertiaDiagonal": props.principal_moments.tolist(), "lateralFriction": obj.lateral_friction,
                "spinningFriction": obj.spinning_friction, "rollingFriction": obj.rolling_friction,
                "restitution": obj.restitution}
    if isinstance(obj, UserObject) or any(isinstance(p, Prism) for p in obj.primitives):
        dynamics["collisionMargin"] = HULL_MARGIN
    client.changeDynamics(body, -1, **dynamics)
    return body


def _cached_shapes(client: BulletClient, obj: AnyObject) -> tuple[int, int]:
    per_client = _SHAPES.setdefault(client, {})
    if obj not in per_client:
        per_client[obj] = _create_shapes(client, obj)
    return per_client[obj]


def _create_shapes(client: BulletClient, obj: AnyObject) -> tuple[int, int]:
    link_pos, link_rot = _link_frame(obj)
    to_link = link_rot.T  # object frame -> link frame
    if isinstance(obj, UserObject):
        scale = [obj.scale] * 3
        frame = to_link @ (-np.asarray(obj.offset) - link_pos)
        orientation = matrix_to_quaternion(to_link)
        # the convex hull is inflated by the margin: lift it so that it rests on the table
        lifted = frame + to_link @ np.array([0.0, 0.0, HULL_MARGIN])
        collision = client.createCollisionShape(pybullet.GEOM_MESH, fileName=obj.path, meshScale=scale,
                                                collisionFramePosition=lifted.tolist(),
                                                collisionFrameOrientation=orientation)
        visual = client.createVisualShape(pybullet.GEOM_MESH, fileName=obj.path, meshScale=scale,
                                          visualFramePosition=frame.tolist(), visualFrameOrientation=orientation,
                                          rgbaColor=list(obj.rgba))
    else:
        positions = [(to_link @ (np.asarray(p.position) - link_pos)).tolist() for p in obj.primitives]
        orientations = [list(matrix_to_quaternion(to_link @ p.rotation)) for p in obj.primitives]
        collision = client.createCollisionShapeArray(
            collisionFramePositions=positions, collisionFrameOrientations=orientations,
            **_shape_arrays([p._shape(collision=True) for p in obj.primitives]))
        visual = client.createVisualShapeArray(
            visualFramePositions=positions, visualFrameOrientations=orientations,
            rgbaColors=[list(p.rgba) for p in obj.primitives],
            **_shape_arrays([p._shape(collision=False) for p in obj.primitives]))
    if collision < 0 or visual < 0:
        raise RuntimeError(f"pybullet could not create the shapes of {obj.name!r}")
    return collision, visual


def _shape_arrays(shapes: list[dict[str, Any]]) -> dict[str, list[Any]]:
    return {
        "shapeTypes": [s["shapeType"] for s in shapes],
        "radii": [s.get("radius", 0.0) for s in shapes],
        "halfExtents": [s.get("halfExtents", [0.0, 0.0, 0.0]) for s in shapes],
        "lengths": [s.get("length", 0.0) for s in shapes],
        "fileNames": [s.get("fileName", "") for s in shapes],
        "meshScales": [s.get("meshScale", [1.0, 1.0, 1.0]) for s in shapes],
    }


def forget_cached_shapes(client: BulletClient) -> None:
    """Drop the shape ids cached for ``client`` (call it after ``client.resetSimulation()``)."""
    _SHAPES.pop(client, None)


def cached_shape_count(client: BulletClient) -> int:
    """How many objects have shapes cached in ``client`` (for leak tests)."""
    return len(_SHAPES.get(client, {}))


def get_object_pose(client: BulletClient, body: int, obj: AnyObject
                    ) -> tuple[np.ndarray, tuple[float, float, float, float]]:
    """World pose (position (3,), quaternion (x, y, z, w)) of the object frame of ``body`` (created from
    ``obj``). Not ``getBasePositionAndOrientation``, which reports the COM frame."""
    com_pos, com_orn = client.getBasePositionAndOrientation(body)
    local_pos, local_orn = client.getDynamicsInfo(body, -1)[3:5]  # inertial frame in the link frame
    link_world_pos, link_world_orn = client.multiplyTransforms(com_pos, com_orn,
                                                               *client.invertTransform(local_pos, local_orn))
    link_pos, link_rot = _link_frame(obj)
    rotation = quaternion_to_matrix(link_world_orn) @ link_rot.T
    position = np.asarray(link_world_pos) - rotation @ link_pos
    return position, matrix_to_quaternion(rotation)


def reset_object_pose(client: BulletClient, body: int, obj: AnyObject, position: Sequence[float],
                      orientation: float | Sequence[float]) -> None:
    """Teleport ``body`` so that its object frame is at ``position`` with ``orientation`` (a yaw or a
    quaternion (x, y, z, w)), and zero its velocity."""
    pos = np.asarray(_vec(position, 3, "position"))
    rotation = _orientation_matrix(orientation)
    link_pos, link_rot = _link_frame(obj)
    link_world_pos = (pos + rotation @ link_pos).tolist()
    link_world_orn = matrix_to_quaternion(rotation @ link_rot)
    local_pos, local_orn = client.getDynamicsInfo(body, -1)[3:5]
    com_pos, com_orn = client.multiplyTransforms(link_world_pos, link_world_orn, local_pos, local_orn)
    client.resetBasePositionAndOrientation(body, com_pos, com_orn)
    client.resetBaseVelocity(body, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0])


def world_vertices(obj: AnyObject, position: Sequence[float], orientation: float | Sequence[float]) -> np.ndarray:
    """World-frame points of the object's collision geometry (round surfaces as 32-gons; a URDF as the
    corners of its bounding box) for its object frame at ``position`` with ``orientation`` (a yaw or a
    quaternion (x, y, z, w)), (N, 3)."""
    rotation = _orientation_matrix(orientation)
    return obj.vertices @ rotation.T + np.asarray(_vec(position, 3, "position"))


# --------------------------------------------------------------------------------------------------
# Generated mesh files for prisms (pybullet's shape arrays take meshes only from files)
# --------------------------------------------------------------------------------------------------

_MESH_DIR: dict[int, str] = {}  # pid -> directory, so a forked child never deletes its parent's files


def _mesh_dir() -> str:
    pid = os.getpid()
    if pid not in _MESH_DIR:
        path = tempfile.mkdtemp(prefix="grasp_env_meshes_")
        _MESH_DIR[pid] = path
        atexit.register(_remove_mesh_dir, pid, path)
    return _MESH_DIR[pid]


def _remove_mesh_dir(pid: int, path: str) -> None:
    if os.getpid() == pid:
        shutil.rmtree(path, ignore_errors=True)


def _prism_obj_file(prism: Prism) -> str:
    """Path of an OBJ file holding ``prism`` in its own frame (flat-shaded, outward faces)."""
    vertices, triangles = prism.mesh()
    text = ["# grasp_env prism"] + [f"v {x:.9g} {y:.9g} {z:.9g}" for x, y, z in vertices]
    normals = []
    for a, b, c in triangles:
        n = np.cross(vertices[b] - vertices[a], vertices[c] - vertices[a])
        normals.append(n / np.linalg.norm(n))
    text += [f"vn {x:.6f} {y:.6f} {z:.6f}" for x, y, z in normals]
    text += [f"f {a + 1}//{k + 1} {b + 1}//{k + 1} {c + 1}//{k + 1}" for k, (a, b, c) in enumerate(triangles)]
    content = "\n".join(text) + "\n"
    path = os.path.join(_mesh_dir(), hashlib.sha1(content.encode()).hexdigest()[:16] + ".obj")
    if not os.path.exists(path):
        tmp = f"{path}.{os.getpid()}.tmp"
        with open(tmp, "w", encoding="utf-8") as f:
            f.write(content)
        os.replace(tmp, path)
    return path
