"""The primitives objects are built from: boxes, cylinders, spheres and right prisms, with exact mass properties.

Numpy only (what pybullet makes of them is :mod:`grasp_env.objects.bodies`). Each primitive is a frozen
dataclass holding its dimensions, its pose in the object frame (``position``, ``rpy`` as URDF's), its
density or mass and its RGBA colour; it gives its closed-form mass properties, surface points and exact
axis-aligned bounding box in the object frame. Materials: densities (kg/m^3) for ``density=``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from grasp_env.objects.mass import MassProperties, box_mass_properties
from grasp_env.transforms import rotation_from_rpy

Vec3 = tuple[float, float, float]
RGBA = tuple[float, float, float, float]

WOOD = 700.0  # kg/m^3, beech
PINE = 500.0  # kg/m^3, light softwood
STEEL = 7850.0  # kg/m^3
ABS = 1050.0  # kg/m^3, hard plastic
POLYPROPYLENE = 900.0  # kg/m^3, cup plastic
RUBBER = 1100.0  # kg/m^3

_CIRCLE_SEGMENTS = 32  # polygon resolution of round surfaces in vertex lists (footprints, not physics)


def finite_vector(value: Any, length: int, what: str) -> tuple[float, ...]:
    """``value`` as a tuple of ``length`` finite floats; a TypeError/ValueError naming ``what`` otherwise."""
    try:
        if isinstance(value, (str, bytes)):
            raise TypeError
        values = tuple(float(v) for v in value)
    except (TypeError, ValueError):  # not a sequence, or an entry that is no number ("a", a complex)
        raise TypeError(f"{what} must be a sequence of {length} numbers, got {value!r}") from None
    if len(values) != length or not all(math.isfinite(v) for v in values):
        raise ValueError(f"{what} must be {length} finite numbers, got {value!r}")
    return values


def positive_float(value: Any, what: str) -> float:
    """``value`` as a positive finite float; a ValueError naming ``what`` otherwise."""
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
        object.__setattr__(self, "position", finite_vector(self.position, 3, "position"))
        object.__setattr__(self, "rpy", finite_vector(self.rpy, 3, "rpy"))
        rgba = finite_vector(self.rgba, 4, "rgba")
        if not all(0.0 <= c <= 1.0 for c in rgba):
            raise ValueError(f"rgba components must lie in [0, 1], got {self.rgba!r}")
        object.__setattr__(self, "rgba", rgba)
        if (self.density is None) == (self.mass is None):
            raise ValueError(f"give exactly one of density and mass, got density={self.density!r}, "
                             f"mass={self.mass!r}")
        if self.density is not None:
            object.__setattr__(self, "density", positive_float(self.density, "density"))
        else:
            object.__setattr__(self, "mass", positive_float(self.mass, "mass"))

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


@dataclass(frozen=True, kw_only=True)
class Box(Primitive):
    """A box with full extents ``size`` (x, y, z), centred at ``position``."""

    size: Vec3

    def __post_init__(self) -> None:
        super().__post_init__()
        size = tuple(positive_float(s, "box size") for s in finite_vector(self.size, 3, "size"))
        object.__setattr__(self, "size", size)

    @property
    def volume(self) -> float:
        return self.size[0] * self.size[1] * self.size[2]

    def _local_unit_inertia(self) -> np.ndarray:
        return box_mass_properties(self.size, 1.0).inertia

    def _local_points(self) -> np.ndarray:
        h = 0.5 * np.asarray(self.size)
        return np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * h


@dataclass(frozen=True, kw_only=True)
class Cylinder(Primitive):
    """A solid cylinder of ``radius`` and ``height`` with its axis along its local z, centred."""

    radius: float
    height: float

    def __post_init__(self) -> None:
        super().__post_init__()
        object.__setattr__(self, "radius", positive_float(self.radius, "cylinder radius"))
        object.__setattr__(self, "height", positive_float(self.height, "cylinder height"))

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


@dataclass(frozen=True, kw_only=True)
class Sphere(Primitive):
    """A solid sphere of ``radius`` centred at ``position``."""

    radius: float

    def __post_init__(self) -> None:
        super().__post_init__()
        object.__setattr__(self, "radius", positive_float(self.radius, "sphere radius"))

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
        verts = tuple(finite_vector(v, 2, "prism vertex") for v in self.vertices)
        if len(verts) < 3:
            raise ValueError(f"a prism needs at least 3 vertices, got {len(verts)}")
        object.__setattr__(self, "vertices", verts)
        object.__setattr__(self, "height", positive_float(self.height, "prism height"))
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
