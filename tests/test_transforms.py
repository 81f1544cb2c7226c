"""Tests of grasp_env.sim.transforms: rotations and quaternions against pybullet's own."""

from __future__ import annotations

import math

import numpy as np
import pybullet
import pytest
from object_helpers import pybullet_rotation

from grasp_env.sim.transforms import (
    matrix_to_quaternion,
    quaternion_angle,
    quaternion_to_matrix,
    rotation_from_rpy,
    rpy_from_rotation,
    yaw_quaternion,
)


@pytest.mark.parametrize("rpy", [(0.3, -0.7, 1.1), (1.2, 0.4, -2.0), (0.0, 0.0, 2.5)])
def test_rotations_agree_with_pybullet(rpy):
    r = rotation_from_rpy(rpy)
    np.testing.assert_allclose(r, pybullet_rotation(rpy), atol=1e-12)
    q = matrix_to_quaternion(r)
    np.testing.assert_allclose(quaternion_to_matrix(q), r, atol=1e-12)
    q_pb = pybullet.getQuaternionFromEuler(rpy)
    assert min(np.abs(np.subtract(q, q_pb)).max(), np.abs(np.add(q, q_pb)).max()) < 1e-9


@pytest.mark.parametrize(
    "rpy", [(0.3, -0.7, 1.1), (-2.9, 1.4, -3.0), (0.0, 0.0, 2.5), (math.pi / 2, 0.0, -math.pi / 2)]
)
def test_rpy_from_rotation_inverts_rotation_from_rpy_and_agrees_with_pybullet(rpy):
    r = pybullet_rotation(rpy)
    np.testing.assert_allclose(rpy_from_rotation(r), rpy, atol=1e-12)
    np.testing.assert_allclose(
        rpy_from_rotation(r), pybullet.getEulerFromQuaternion(matrix_to_quaternion(r)), atol=1e-6
    )  # pybullet computes in float32


def test_yaw_quaternion_is_pybullets():
    for yaw in (0.0, 0.7, -2.4, math.pi):
        np.testing.assert_allclose(yaw_quaternion(yaw), pybullet.getQuaternionFromEuler((0.0, 0.0, yaw)), atol=1e-7)


def test_quaternion_angle_is_the_angle_of_the_relative_rotation():
    a = pybullet.getQuaternionFromEuler((0.3, -0.7, 1.1))
    for axis, angle in (((0.0, 0.0, 1.0), 0.4), ((1.0, 2.0, -0.5), 2.9), ((0.0, 1.0, 0.0), 1e-4)):
        turn = pybullet.getQuaternionFromAxisAngle(axis, angle)
        b = pybullet.multiplyTransforms((0, 0, 0), turn, (0, 0, 0), a)[1]
        assert quaternion_angle(a, b) == pytest.approx(angle, abs=1e-6)
        assert quaternion_angle(b, [-c for c in a]) == pytest.approx(angle, abs=1e-6)  # q and -q: the same rotation
    assert quaternion_angle(a, a) == pytest.approx(0.0, abs=1e-6)
