"""Rigid transforms in numpy, in pybullet's conventions: quaternions are (x, y, z, w); roll-pitch-yaw
angles are extrinsic rotations about x, then y, then z (URDF's ``rpy``), so R = Rz(yaw) Ry(pitch) Rx(roll)."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike


def quaternion_to_matrix(quaternion: ArrayLike) -> np.ndarray:
    """Quaternion (x, y, z, w), not necessarily normalised -> 3 x 3 rotation matrix."""
    q = np.asarray(quaternion, dtype=np.float64)
    norm = float(np.linalg.norm(q))
    if q.shape != (4,) or not norm > 0.0 or not np.isfinite(norm):
        raise ValueError(f"quaternion must be 4 finite numbers, not all zero, got {quaternion!r}")
    x, y, z, w = q / norm
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def quaternion_angle(a: ArrayLike, b: ArrayLike) -> float:
    """The angle (rad, in [0, pi]) of the rotation between two orientations given as quaternions (x, y, z, w)."""
    qa = np.asarray(a, dtype=np.float64)
    qb = np.asarray(b, dtype=np.float64)
    cosine = abs(float(np.dot(qa, qb))) / (float(np.linalg.norm(qa)) * float(np.linalg.norm(qb)))
    return 2.0 * float(np.arccos(min(cosine, 1.0)))


def matrix_to_quaternion(rotation: ArrayLike) -> np.ndarray:
    """3 x 3 rotation matrix -> unit quaternion (x, y, z, w) with w >= 0."""
    m = np.asarray(rotation, dtype=np.float64)
    trace = np.trace(m)
    if trace > 0.0:
        s = 2.0 * np.sqrt(trace + 1.0)
        xyzw = [(m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s, 0.25 * s]
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = 2.0 * np.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
        xyzw = [0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s, (m[2, 1] - m[1, 2]) / s]
    elif m[1, 1] > m[2, 2]:
        s = 2.0 * np.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
        xyzw = [(m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s, (m[0, 2] - m[2, 0]) / s]
    else:
        s = 2.0 * np.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
        xyzw = [(m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s, (m[1, 0] - m[0, 1]) / s]
    q = np.asarray(xyzw)
    q /= np.linalg.norm(q)
    return q if q[3] >= 0 else -q


def rotation_from_rpy(rpy: Sequence[float]) -> np.ndarray:
    """Rotation matrix Rz(yaw) @ Ry(pitch) @ Rx(roll), as ``pybullet.getQuaternionFromEuler``."""
    roll, pitch, yaw = (float(a) for a in rpy)
    cr, sr, cp, sp, cy, sy = (
        math.cos(roll),
        math.sin(roll),
        math.cos(pitch),
        math.sin(pitch),
        math.cos(yaw),
        math.sin(yaw),
    )
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def rpy_from_rotation(rotation: ArrayLike) -> tuple[float, float, float]:
    """Roll, pitch, yaw of a rotation matrix: the inverse of :func:`rotation_from_rpy` for pitch in
    (-pi/2, pi/2) (at pitch = +-pi/2 roll and yaw are not separable)."""
    r = np.asarray(rotation, dtype=np.float64)
    return (math.atan2(r[2, 1], r[2, 2]), math.asin(max(-1.0, min(1.0, -r[2, 0]))), math.atan2(r[1, 0], r[0, 0]))


def yaw_quaternion(yaw: float) -> tuple[float, float, float, float]:
    """Quaternion (x, y, z, w) of a rotation by ``yaw`` radians about z."""
    return (0.0, 0.0, math.sin(0.5 * yaw), math.cos(0.5 * yaw))


def pose_matrix(position: ArrayLike, quaternion: ArrayLike) -> np.ndarray:
    """Position and quaternion -> 4 x 4 homogeneous transform."""
    pose = np.eye(4)
    pose[:3, :3] = quaternion_to_matrix(quaternion)
    pose[:3, 3] = position
    return pose


def matrix_to_pose(pose: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """4 x 4 homogeneous transform -> (position, quaternion)."""
    return np.array(pose[:3, 3], dtype=np.float64), matrix_to_quaternion(pose[:3, :3])


def rotation_x(angle: float) -> np.ndarray:
    """Rotation matrix about x."""
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rotation_z(angle: float) -> np.ndarray:
    """Rotation matrix about z."""
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def translation(offset: ArrayLike) -> np.ndarray:
    """A pure translation as a 4 x 4 transform."""
    pose = np.eye(4)
    pose[:3, 3] = offset
    return pose
