"""The primitives objects are built from: boxes, cylinders, spheres, right prisms and convex meshes, with exact
mass properties.

Numpy only (what pybullet makes of them is :mod:`grasp_env.objects.bodies`). Each primitive is a frozen
dataclass holding its dimensions, its pose in the object frame (``position``, ``rpy`` as URDF's), its
density or mass and its RGBA colour; it gives its closed-form mass properties, surface points, a triangle
mesh of its surface (round surfaces as polygons) and exact axis-aligned bounding box in the object frame.
Materials: densities (kg/m^3) for ``density=``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from grasp_env.objects.mass import MassProperties, box_mass_properties, is_closed_mesh, mesh_mass_properties
from grasp_env.sim.transforms import rotation_from_rpy
from grasp_env.validate import check_positive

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
        raise TypeError(f"{what}: expected a sequence of {length} numbers, got {value!r}") from None
    if len(values) != length or not all(math.isfinite(v) for v in values):
        raise ValueError(f"{what}: expected {length} finite numbers, got {value!r}")
    return values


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
            raise ValueError(f"give exactly one of density and mass, got density={self.density!r}, mass={self.mass!r}")
        if self.density is not None:
            object.__setattr__(self, "density", check_positive("density", self.density))
        else:
            object.__setattr__(self, "mass", check_positive("mass", self.mass))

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

    def local_mesh(self) -> tuple[np.ndarray, np.ndarray]:
        """Vertices (N, 3) and outward-oriented triangles (M, 3) of the surface in the primitive's own frame
        (round surfaces as polygons)."""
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

    def mesh(self) -> tuple[np.ndarray, np.ndarray]:
        """Vertices (N, 3) in the object frame and outward-oriented triangles (M, 3) of the surface."""
        vertices, triangles = self.local_mesh()
        return vertices @ self.rotation.T + np.asarray(self.position), triangles

    def aabb(self) -> tuple[np.ndarray, np.ndarray]:
        """Exact axis-aligned bounding box (min, max) in the object frame (polytopes: their vertices)."""
        points = self.points()
        return points.min(axis=0), points.max(axis=0)


def ring_mesh(rings: np.ndarray, bottom: Any = None, top: Any = None) -> tuple[np.ndarray, np.ndarray]:
    """A closed surface through rings of ``k`` points each, counter-clockwise seen from +z, listed bottom to top
    (R, k, 3), closed by a ``bottom`` and a ``top`` point (fans), or by flat caps around the first and last
    ring's centres when those are None. Triangles face outwards; each quad between two rings is split along
    the diagonal that keeps a convex surface convex."""
    count, k = rings.shape[:2]
    flat = rings.reshape(-1, 3)
    triangles = []
    for r in range(count - 1):
        for i in range(k):
            a, b = r * k + i, r * k + (i + 1) % k
            c, d = b + k, a + k
            normal = np.cross(flat[b] - flat[a], flat[c] - flat[a])
            if np.dot(flat[d] - flat[a], normal) <= 0.0:  # d lies below the plane of (a, b, c)
                triangles += [(a, b, c), (a, c, d)]
            else:
                triangles += [(a, b, d), (b, c, d)]
    ends = []
    for end, ring, outward_up in ((bottom, 0, False), (top, count - 1, True)):
        ends.append(rings[ring].mean(axis=0) if end is None else np.asarray(end, dtype=float))
        centre = count * k + len(ends) - 1
        for i in range(k):
            a, b = ring * k + i, ring * k + (i + 1) % k
            triangles.append((a, b, centre) if outward_up else (b, a, centre))
    return np.concatenate([flat, np.asarray(ends)]), np.asarray(triangles)


@dataclass(frozen=True, kw_only=True)
class Box(Primitive):
    """A box with full extents ``size`` (x, y, z), centred at ``position``."""

    size: Vec3

    def __post_init__(self) -> None:
        super().__post_init__()
        size = tuple(check_positive("box size", s) for s in finite_vector(self.size, 3, "size"))
        object.__setattr__(self, "size", size)

    @property
    def volume(self) -> float:
        return self.size[0] * self.size[1] * self.size[2]

    def _local_unit_inertia(self) -> np.ndarray:
        return box_mass_properties(self.size, 1.0).inertia

    def _local_points(self) -> np.ndarray:
        h = 0.5 * np.asarray(self.size)
        return np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * h

    def local_mesh(self) -> tuple[np.ndarray, np.ndarray]:
        h = 0.5 * np.asarray(self.size)
        square = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]]) * h[:2]
        rings = np.stack([np.c_[square, np.full(4, -h[2])], np.c_[square, np.full(4, h[2])]])
        return ring_mesh(rings, None, None)


@dataclass(frozen=True, kw_only=True)
class Cylinder(Primitive):
    """A solid cylinder of ``radius`` and ``height`` with its axis along its local z, centred."""

    radius: float
    height: float

    def __post_init__(self) -> None:
        super().__post_init__()
        object.__setattr__(self, "radius", check_positive("cylinder radius", self.radius))
        object.__setattr__(self, "height", check_positive("cylinder height", self.height))

    @property
    def volume(self) -> float:
        return math.pi * self.radius**2 * self.height

    def _local_unit_inertia(self) -> np.ndarray:
        r2, h2 = self.radius**2, self.height**2
        return np.diag([(3 * r2 + h2) / 12.0, (3 * r2 + h2) / 12.0, r2 / 2.0])

    def _local_points(self) -> np.ndarray:
        a = np.linspace(0.0, 2 * math.pi, _CIRCLE_SEGMENTS, endpoint=False)
        ring = np.stack([self.radius * np.cos(a), self.radius * np.sin(a)], axis=1)
        h = 0.5 * self.height
        return np.concatenate([np.c_[ring, np.full(len(a), -h)], np.c_[ring, np.full(len(a), h)]])

    def local_mesh(self) -> tuple[np.ndarray, np.ndarray]:
        return ring_mesh(self._local_points().reshape(2, _CIRCLE_SEGMENTS, 3), None, None)

    def aabb(self) -> tuple[np.ndarray, np.ndarray]:
        axis = self.rotation[:, 2]
        half = 0.5 * self.height * np.abs(axis) + self.radius * np.sqrt(np.clip(1.0 - axis**2, 0.0, 1.0))
        return np.asarray(self.position) - half, np.asarray(self.position) + half


@dataclass(frozen=True, kw_only=True)
class Sphere(Primitive):
    """A solid sphere of ``radius`` centred at ``position``."""

    radius: float

    def __post_init__(self) -> None:
        super().__post_init__()
        object.__setattr__(self, "radius", check_positive("sphere radius", self.radius))

    @property
    def volume(self) -> float:
        return 4.0 / 3.0 * math.pi * self.radius**3

    def _local_unit_inertia(self) -> np.ndarray:
        return np.eye(3) * 0.4 * self.radius**2

    def _local_points(self) -> np.ndarray:
        lat = np.linspace(-0.5 * math.pi, 0.5 * math.pi, _CIRCLE_SEGMENTS // 2 + 1)
        lon = np.linspace(0.0, 2 * math.pi, _CIRCLE_SEGMENTS, endpoint=False)
        la, lo = np.meshgrid(lat, lon, indexing="ij")
        pts = np.stack([np.cos(la) * np.cos(lo), np.cos(la) * np.sin(lo), np.sin(la)], axis=-1)
        return self.radius * pts.reshape(-1, 3)

    def local_mesh(self) -> tuple[np.ndarray, np.ndarray]:
        rings = self._local_points().reshape(_CIRCLE_SEGMENTS // 2 + 1, _CIRCLE_SEGMENTS, 3)[1:-1]
        return ring_mesh(rings, (0.0, 0.0, -self.radius), (0.0, 0.0, self.radius))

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
        object.__setattr__(self, "height", check_positive("prism height", self.height))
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
        second = sum(
            areas[i] / 12.0 * (np.outer(a, a) + np.outer(b[i], b[i]) + np.outer(c[i], c[i]) + np.outer(s[i], s[i]))
            for i in range(len(areas))
        )
        return area, centroid, second - area * np.outer(centroid, centroid)

    def _local_centroid(self) -> np.ndarray:
        _, centroid, _ = self._polygon_moments()
        return np.array([centroid[0], centroid[1], 0.0])

    def _local_unit_inertia(self) -> np.ndarray:
        area, _, s = self._polygon_moments()
        h = self.height
        z2 = h * h / 12.0  # mean of z^2 over the height
        return np.array(
            [
                [s[1, 1] / area + z2, -s[0, 1] / area, 0.0],
                [-s[0, 1] / area, s[0, 0] / area + z2, 0.0],
                [0.0, 0.0, (s[0, 0] + s[1, 1]) / area],
            ]
        )

    def _local_points(self) -> np.ndarray:
        p = np.asarray(self.vertices)
        h = 0.5 * self.height
        return np.concatenate([np.c_[p, np.full(len(p), -h)], np.c_[p, np.full(len(p), h)]])

    def local_mesh(self) -> tuple[np.ndarray, np.ndarray]:
        """Vertices (2n, 3) and outward-oriented triangles of the prism in its own frame."""
        n = len(self.vertices)
        tris = [(0, i + 1, i) for i in range(1, n - 1)]  # bottom, facing -z
        tris += [(n, n + i, n + i + 1) for i in range(1, n - 1)]  # top, facing +z
        for i in range(n):
            j = (i + 1) % n
            tris += [(i, j, n + j), (i, n + j, n + i)]
        return self._local_points(), np.array(tris)

    def collision_mesh(self, margin: float) -> tuple[np.ndarray, np.ndarray]:
        """The prism's mesh (own frame) shrunk by ``margin`` on every face, for pybullet, which inflates convex
        hulls by their collision margin."""
        return self.inset(margin).local_mesh()

    def inset(self, distance: float) -> Prism:
        """The prism shrunk by ``distance`` on every face (same pose and mass)."""
        if 2.0 * distance >= self.height:
            raise ValueError(
                f"a prism {self.height} m thick cannot be shrunk by {distance} m per face "
                f"(pybullet's hull margin); make it thicker"
            )
        p = np.asarray(self.vertices)
        edges = np.roll(p, -1, axis=0) - p
        normals = np.stack([edges[:, 1], -edges[:, 0]], axis=1) / np.linalg.norm(edges, axis=1)[:, None]
        offsets = np.einsum("ij,ij->i", normals, p) - distance  # outward normal . x = offset, moved in
        verts = []
        for i in range(len(p)):
            a = np.stack([normals[i - 1], normals[i]])
            verts.append(tuple(np.linalg.solve(a, [offsets[i - 1], offsets[i]])))
        return replace(self, vertices=tuple(verts), height=self.height - 2.0 * distance)


@dataclass(frozen=True, kw_only=True)
class ConvexMesh(Primitive):
    """A convex polyhedron: ``vertices`` (x, y, z) in the primitive frame and ``triangles`` (indices into
    them) forming a closed surface whose faces point outwards, every vertex on or inside every face's plane.

    Its mass properties are those of the solid polyhedron (uniform density). Built in pybullet as a convex
    mesh (a generated OBJ file), like a :class:`Prism`.
    """

    vertices: tuple[tuple[float, float, float], ...]
    triangles: tuple[tuple[int, int, int], ...]

    #: How far (relative to the mesh's size) a vertex may lie outside a face's plane and still count as convex.
    CONVEXITY_TOLERANCE = 1e-6

    def __post_init__(self) -> None:
        super().__post_init__()
        verts = tuple(finite_vector(v, 3, "mesh vertex") for v in self.vertices)
        try:
            tris = tuple(tuple(int(i) for i in t) for t in self.triangles)
        except (TypeError, ValueError):
            raise TypeError(f"mesh triangles must be triples of vertex indices, got {self.triangles!r}") from None
        object.__setattr__(self, "vertices", verts)
        object.__setattr__(self, "triangles", tris)
        v, t = np.asarray(verts), np.asarray(tris, dtype=int).reshape(-1, 3)
        if (
            len(v) < 4
            or len(t) < 4
            or t.min() < 0
            or t.max() >= len(v)
            or np.any(t[:, 0] == t[:, 1])
            or np.any(t[:, 1] == t[:, 2])
            or np.any(t[:, 0] == t[:, 2])
        ):
            raise ValueError(
                f"a convex mesh needs at least 4 vertices and 4 triangles of 3 distinct existing "
                f"vertices, got {len(v)} vertices and triangles {t.tolist()[:4]}..."
            )
        if not is_closed_mesh(t):
            raise ValueError(
                "a convex mesh must be closed and consistently oriented (every edge shared by two "
                "triangles, traversed once each way)"
            )
        normals = np.cross(v[t[:, 1]] - v[t[:, 0]], v[t[:, 2]] - v[t[:, 0]])
        lengths = np.linalg.norm(normals, axis=1)
        if np.any(lengths <= 0.0):
            raise ValueError("a convex mesh has a degenerate (zero-area) triangle")
        size = float(np.ptp(v, axis=0).max())
        outside = np.einsum("fj,vfj->vf", normals / lengths[:, None], v[:, None, :] - v[t[:, 0]][None])
        if outside.max() > self.CONVEXITY_TOLERANCE * size:
            raise ValueError(
                f"the mesh is not convex with outward faces: a vertex lies {outside.max():.3g} m outside a face's plane"
            )

    def _arrays(self) -> tuple[np.ndarray, np.ndarray]:
        return np.asarray(self.vertices), np.asarray(self.triangles, dtype=int)

    @property
    def volume(self) -> float:
        v, t = self._arrays()
        return float(np.einsum("ij,ij->i", v[t[:, 0]], np.cross(v[t[:, 1]], v[t[:, 2]])).sum() / 6.0)

    def _local_centroid(self) -> np.ndarray:
        return mesh_mass_properties(*self._arrays(), 1.0).com

    def _local_unit_inertia(self) -> np.ndarray:
        return mesh_mass_properties(*self._arrays(), 1.0).inertia

    def _local_points(self) -> np.ndarray:
        return self._arrays()[0]

    def local_mesh(self) -> tuple[np.ndarray, np.ndarray]:
        return self._arrays()

    def collision_mesh(self, margin: float) -> tuple[np.ndarray, np.ndarray]:
        """The mesh (own frame) with every face moved ``margin`` inwards, for pybullet, which inflates convex
        hulls by their collision margin: each vertex moves to where the planes of its faces meet after the
        move (least squares where more than three planes meet, so that is exact to second order only)."""
        v, t = self._arrays()
        normals = np.cross(v[t[:, 1]] - v[t[:, 0]], v[t[:, 2]] - v[t[:, 0]])
        normals /= np.linalg.norm(normals, axis=1)[:, None]
        moved = v.copy()
        for i in range(len(v)):
            planes = normals[np.any(t == i, axis=1)]
            moved[i] = v[i] + np.linalg.lstsq(planes, np.full(len(planes), -float(margin)), rcond=None)[0]
        if np.ptp(v, axis=0).min() < 4.0 * margin:
            raise ValueError(
                f"a mesh {np.ptp(v, axis=0).min():.4f} m thick cannot be shrunk by {margin} m per "
                f"face (pybullet's hull margin); make it thicker"
            )
        return moved, t
