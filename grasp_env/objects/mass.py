"""Mass properties of rigid bodies: a body's mass, centre of mass and inertia tensor, combined exactly.

Numpy only. :class:`MassProperties` adds parts with the parallel-axis theorem and moves a body between
frames; its principal axes are what pybullet takes as the inertial frame. Closed forms for a solid box
and the divergence-theorem integral of a closed triangle mesh are here too; the primitives' own closed
forms live with the primitives (:mod:`grasp_env.objects.primitives`).
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from grasp_env.sim.transforms import matrix_to_quaternion
from grasp_env.validate import check_positive


@dataclass(frozen=True, eq=False)
class MassProperties:
    """Mass (kg), centre of mass (m) and inertia tensor about the COM (kg m^2), in the object frame."""

    mass: float
    com: np.ndarray
    inertia: np.ndarray

    def __post_init__(self) -> None:
        check_positive("mass", self.mass)
        object.__setattr__(self, "com", np.asarray(self.com, dtype=float).reshape(3))
        inertia = np.asarray(self.inertia, dtype=float).reshape(3, 3)
        object.__setattr__(self, "inertia", 0.5 * (inertia + inertia.T))

    @staticmethod
    def combine(parts: Sequence[MassProperties]) -> MassProperties:
        """Mass properties of a rigid union of parts (parallel-axis theorem)."""
        if not parts:
            raise ValueError("cannot combine an empty list of mass properties")
        mass = sum(p.mass for p in parts)
        com = np.asarray(sum(p.mass * p.com for p in parts)) / mass
        inertia = np.zeros((3, 3))
        for p in parts:
            d = p.com - com
            inertia += p.inertia + p.mass * (float(d @ d) * np.eye(3) - np.outer(d, d))
        return MassProperties(mass, com, inertia)

    def transformed(self, position: Sequence[float], rotation: np.ndarray) -> MassProperties:
        """The same body moved by ``rotation`` then ``position`` (a frame change)."""
        r = np.asarray(rotation, dtype=float)
        return MassProperties(self.mass, r @ self.com + np.asarray(position, dtype=float), r @ self.inertia @ r.T)

    @property
    def principal_moments(self) -> np.ndarray:
        """Principal moments of inertia (ascending), the diagonal pybullet takes."""
        return self._principal[0]

    @property
    def principal_axes(self) -> np.ndarray:
        """Right-handed rotation whose columns are the principal axes in the object frame."""
        return self._principal[1]

    @property
    def principal_quaternion(self) -> np.ndarray:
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


def is_closed_mesh(triangles: np.ndarray) -> bool:
    """Every directed edge appears once and its reverse once: a closed, consistently oriented surface."""
    triangles = np.asarray(triangles, dtype=int).reshape(-1, 3)
    if len(triangles) < 4:
        return False
    edges = np.concatenate([triangles[:, [0, 1]], triangles[:, [1, 2]], triangles[:, [2, 0]]])
    forward = {tuple(e) for e in edges.tolist()}
    return len(forward) == len(edges) and all((b, a) in forward for a, b in forward)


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
    second = (
        np.einsum("i,ij,ik->jk", det, a, a)
        + np.einsum("i,ij,ik->jk", det, b, b)
        + np.einsum("i,ij,ik->jk", det, c, c)
        + np.einsum("i,ij,ik->jk", det, s, s)
    )
    second /= 120.0  # integral of x x^T over the solid (signed)
    density = mass / volume  # the sign cancels for inward-oriented meshes
    com = first / volume
    covariance = density * second - mass * np.outer(com, com)
    return MassProperties(mass, com, np.trace(covariance) * np.eye(3) - covariance)


def box_mass_properties(size: Sequence[float], mass: float, centre: Sequence[float] = (0, 0, 0)) -> MassProperties:
    """Mass properties of a solid axis-aligned box of full extents ``size``."""
    x, y, z = (float(s) for s in size)
    inertia = mass / 12.0 * np.diag([y * y + z * z, x * x + z * z, x * x + y * y])
    return MassProperties(mass, np.asarray(centre, dtype=float), inertia)
