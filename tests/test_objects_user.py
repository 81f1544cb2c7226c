"""Tests of grasp_env.objects.user: the user's OBJ and URDF files load with their masses and rest on the table."""

from __future__ import annotations

import math

import numpy as np
import pytest

from grasp_env import objects as O
from object_helpers import BLOCK_OBJ, MALLET_URDF, object_pose_after_settling, tilt


def test_user_obj_loads_with_its_mass_and_rests_on_the_table(table_world):
    default, custom = O.resolve_objects([str(BLOCK_OBJ), {"path": BLOCK_OBJ, "mass": 0.35, "scale": 0.8,
                                                          "name": "small", "friction": 0.9}])
    assert default.mass == pytest.approx(O.DEFAULT_USER_MASS)
    assert custom.mass == pytest.approx(0.35)
    np.testing.assert_allclose(custom.aabb[0], [-0.016, -0.016, 0.0], atol=1e-12)
    np.testing.assert_allclose(custom.aabb[1], [0.016, 0.016, 0.08], atol=1e-12)
    for obj, position in ((default, (0.0, 0.0, 0.0)), (custom, (0.15, 0.1, 0.0))):
        body = O.create_object_body(table_world, obj, position, 0.5)
        info = table_world.getDynamicsInfo(body, -1)
        assert info[0] == pytest.approx(obj.mass)
        assert info[1] == pytest.approx(obj.lateral_friction)
        np.testing.assert_allclose(sorted(info[2]), sorted(obj.mass_properties.principal_moments), rtol=1e-9)
        settled, orn = object_pose_after_settling(table_world, body, obj)
        assert np.linalg.norm(settled - np.asarray(position)) < 0.003
        assert tilt(orn) < math.radians(2.0)
        x, y = position[:2]
        hit = table_world.rayTest([x, y, 0.5], [x, y, -0.01])[0]
        assert hit[0] == body and hit[3][2] == pytest.approx(obj.aabb[1][2], abs=0.0015)
    assert custom.lateral_friction == pytest.approx(0.9)


def test_user_urdf_loads_with_its_own_mass_and_rests_on_the_table(table_world):
    (mallet,) = O.resolve_objects(str(MALLET_URDF))
    assert mallet.kind == "urdf" and mallet.mass is None
    position = (0.05, -0.08, 0.0)
    body = O.create_object_body(table_world, mallet, position, 1.0)
    masses = [table_world.getDynamicsInfo(body, link)[0] for link in range(-1, table_world.getNumJoints(body))]
    assert masses == pytest.approx([0.14, 0.03])
    settled, orn = object_pose_after_settling(table_world, body, mallet)
    assert np.linalg.norm(settled - np.asarray(position)) < 0.003
    assert tilt(orn) < math.radians(2.0)
    lowest = min(table_world.getAABB(body, link)[0][2] for link in range(-1, table_world.getNumJoints(body)))
    assert abs(lowest) < 0.003
    vertices = O.world_vertices(mallet, settled, orn)
    assert vertices[:, 2].min() == pytest.approx(0.0, abs=0.003)
    assert vertices[:, 2].max() == pytest.approx(0.1, abs=0.004)


def test_user_urdf_friction_override(table_world):
    (mallet,) = O.resolve_objects({"path": str(MALLET_URDF), "friction": 0.95})
    body = O.create_object_body(table_world, mallet, (0, 0, 0), 0)
    assert [table_world.getDynamicsInfo(body, link)[1] for link in (-1, 0)] == pytest.approx([0.95, 0.95])
