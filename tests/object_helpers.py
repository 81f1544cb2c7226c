"""Helpers of the object tests: independent oracles (membership in a primitive, rotations from pybullet
itself), a compound test object, settling, and the example files shipped with the package."""

from __future__ import annotations

import math

import numpy as np
import pybullet

from grasp_env import objects as O
from grasp_env.sim.transforms import quaternion_to_matrix
from grasp_env.sim.world import asset_path

BLOCK_OBJ = asset_path("example_block.obj")
MALLET_URDF = asset_path("example_mallet.urdf")
PYBULLET_ANGLE_PRECISION = 1e-6  # pybullet hands orientations back at about float32 precision (~1e-7)
PYBULLET_POSITION_PRECISION = 1e-7  # m, float32 rounding of the frame offsets at 0.1 m


def pybullet_rotation(rpy) -> np.ndarray:
    """Rotation matrix from pybullet itself (independent of the module under test)."""
    return np.array(pybullet.getMatrixFromQuaternion(pybullet.getQuaternionFromEuler(rpy))).reshape(3, 3)


def inside(primitive: O.Primitive, points: np.ndarray) -> np.ndarray:
    """Membership of points (N, 3) in a primitive, written independently of the module."""
    local = (points - np.asarray(primitive.position)) @ pybullet_rotation(primitive.rpy)
    if isinstance(primitive, O.Box):
        return np.all(np.abs(local) <= 0.5 * np.asarray(primitive.size), axis=1)
    if isinstance(primitive, O.Cylinder):
        return (local[:, 0] ** 2 + local[:, 1] ** 2 <= primitive.radius**2) & (
            np.abs(local[:, 2]) <= 0.5 * primitive.height
        )
    if isinstance(primitive, O.Sphere):
        return np.einsum("ij,ij->i", local, local) <= primitive.radius**2
    if isinstance(primitive, O.Prism):
        ok = np.abs(local[:, 2]) <= 0.5 * primitive.height
        v = np.asarray(primitive.vertices)
        for a, b in zip(v, np.roll(v, -1, axis=0)):  # left of every counter-clockwise edge
            ok &= (b[0] - a[0]) * (local[:, 1] - a[1]) - (b[1] - a[1]) * (local[:, 0] - a[0]) >= 0.0
        return ok
    if isinstance(primitive, O.ConvexMesh):  # behind every face's plane
        v, t = np.asarray(primitive.vertices), np.asarray(primitive.triangles)
        normals = np.cross(v[t[:, 1]] - v[t[:, 0]], v[t[:, 2]] - v[t[:, 0]])
        return np.all(np.einsum("fj,nfj->nf", normals, local[:, None, :] - v[t[:, 0]][None]) <= 1e-12, axis=1)
    raise TypeError(primitive)


def solid_points(obj: O.ObjectSpec, spacing: float = 0.002) -> np.ndarray:
    """Points of a grid ``spacing`` apart inside the object's primitives (an oracle of its solid), (N, 3)."""
    lo, hi = obj.aabb
    axes = [np.arange(a + 0.5 * spacing, b, spacing) for a, b in zip(lo, hi)]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    return grid[np.any([inside(p, grid) for p in obj.primitives], axis=0)]


def density_of(primitive: O.Primitive) -> float:
    return primitive.total_mass / primitive.volume


def compound_spec() -> O.ObjectSpec:
    """Four rotated primitives of every kind: a full, non-diagonal inertia tensor."""
    parts = [
        O.Box(size=(0.10, 0.04, 0.03), position=(0.02, 0.0, 0.03), rpy=(0.3, -0.2, 0.7), density=700.0),
        O.Cylinder(radius=0.02, height=0.06, position=(-0.07, 0.03, 0.04), rpy=(1.0, 0.2, 0.0), mass=0.3),
        O.Sphere(radius=0.025, position=(0.0, 0.08, 0.03), density=7850.0),
        O.Prism(
            vertices=((0.0, 0.0), (0.05, 0.0), (0.01, 0.04)),
            height=0.02,
            position=(0.04, -0.09, 0.02),
            rpy=(0.0, 0.5, 0.3),
            density=1000.0,
        ),
    ]
    placed, _ = O.place_on_table(parts)
    return O.ObjectSpec(name="compound", category="user", primitives=placed)


def object_pose_after_settling(client, body, obj, seconds: float = 1.0):
    for _ in range(int(240 * seconds)):
        client.stepSimulation()
    return O.get_object_pose(client, body, obj)


def tilt(quaternion) -> float:
    """Angle between the body's z axis and the world's z axis."""
    return math.acos(min(1.0, quaternion_to_matrix(quaternion)[2, 2]))
