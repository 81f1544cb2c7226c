"""Tests of grasp_env.objects.bodies: the pybullet bodies carry the computed mass properties, rest on
the table, are hit by rays at their reference grasps, report and take object-frame poses, reuse their shapes."""

from __future__ import annotations

import math

import numpy as np
import pybullet
import pytest
from object_helpers import (
    BLOCK_OBJ,
    PYBULLET_ANGLE_PRECISION,
    PYBULLET_POSITION_PRECISION,
    compound_spec,
    object_pose_after_settling,
    pybullet_rotation,
    tilt,
)
from pybullet_utils.bullet_client import BulletClient

from grasp_env import objects as O
from grasp_env.sim.transforms import quaternion_to_matrix


@pytest.mark.parametrize("name", O.object_names())
def test_pybullet_uses_the_computed_mass_com_and_inertia(table_world, name):
    spec = O.get_object_spec(name)
    props = spec.mass_properties
    position, yaw = np.array([0.12, -0.05, 0.0]), 0.8
    body = O.create_object_body(table_world, spec, position, yaw)
    info = table_world.getDynamicsInfo(body, -1)
    assert info[0] == pytest.approx(props.mass)
    assert info[1] == pytest.approx(spec.lateral_friction)
    assert (info[6], info[7], info[5]) == pytest.approx(
        (spec.rolling_friction, spec.spinning_friction, spec.restitution)
    )
    r_yaw = pybullet_rotation((0, 0, yaw))
    com_world, com_orn = table_world.getBasePositionAndOrientation(body)
    np.testing.assert_allclose(com_world, position + r_yaw @ props.com, atol=PYBULLET_POSITION_PRECISION)
    # the inertia pybullet holds, expressed in the world, equals the object's rotated by the yaw
    r_inertial = np.array(pybullet.getMatrixFromQuaternion(com_orn)).reshape(3, 3)  # inertial frame in the world
    inertia_world = r_inertial @ np.diag(info[2]) @ r_inertial.T
    np.testing.assert_allclose(inertia_world, r_yaw @ props.inertia @ r_yaw.T, atol=1e-9 * np.abs(props.inertia).max())
    got_position, got_orn = O.get_object_pose(table_world, body, spec)
    np.testing.assert_allclose(got_position, position, atol=PYBULLET_POSITION_PRECISION)
    np.testing.assert_allclose(quaternion_to_matrix(got_orn), r_yaw, atol=PYBULLET_ANGLE_PRECISION)


def test_angular_acceleration_follows_the_inertia_tensor():
    """A torque applied to a resting body in zero gravity spins it as I^-1 tau predicts."""
    client = BulletClient(connection_mode=pybullet.DIRECT)
    try:
        spec = compound_spec()  # rotated parts: a full, non-diagonal inertia tensor
        body = O.create_object_body(client, spec, (0, 0, 0.5), 0.3)
        tau = np.array([0.002, -0.001, 0.003])
        client.applyExternalTorque(body, -1, tau.tolist(), pybullet.WORLD_FRAME)
        client.stepSimulation()
        omega = np.array(client.getBaseVelocity(body)[1])
        r = pybullet_rotation((0, 0, 0.3))
        expected = np.linalg.solve(r @ spec.mass_properties.inertia @ r.T, tau) / 240.0
        np.testing.assert_allclose(omega, expected, rtol=1e-6)
    finally:
        client.disconnect()


@pytest.mark.parametrize("name", O.object_names())
def test_builtin_objects_rest_on_the_table(table_world, name):
    spec = O.get_object_spec(name)
    for position, yaw in (((0.0, 0.0, 0.0), 0.0), ((0.1, -0.07, 0.0), 2.2)):
        body = O.create_object_body(table_world, spec, position, yaw)
        settled, orn = object_pose_after_settling(table_world, body, spec)
        assert np.linalg.norm(settled - np.asarray(position)) < 0.003
        assert tilt(orn) < math.radians(2.0)
        table_world.removeBody(body)


@pytest.mark.parametrize("name", O.object_names())
def test_rays_hit_the_object_at_its_reference_grasps(table_world, name):
    """The grasp points lie on the object (and pybullet's ray test sees the compound)."""
    spec = O.get_object_spec(name)
    position, yaw = (0.05, 0.02, 0.0), -1.1
    body = O.create_object_body(table_world, spec, position, yaw)
    for grasp in spec.reference_grasps:
        x, y, _ = grasp.in_world(position, yaw)
        hit = table_world.rayTest([x, y, 0.5], [x, y, -0.01])[0]
        assert hit[0] == body, grasp


def test_world_vertices_bound_the_body(table_world):
    # boxes only; pybullet's AABB of a compound is its local bounding box transformed: exact for a
    # single box and the box with its centred knob, conservative for the T and the (tilted) hammer
    for name in ("bar", "hammer", "t_shape", "modified_box"):
        spec = O.get_object_spec(name)
        body = O.create_object_body(table_world, spec, (0.03, 0.04, 0.0), 0.6)
        position, orn = O.get_object_pose(table_world, body, spec)
        vertices = O.world_vertices(spec, position, orn)
        lo, hi = table_world.getAABB(body)
        assert np.all(vertices.min(axis=0) >= np.asarray(lo) - 1e-6)
        assert np.all(vertices.max(axis=0) <= np.asarray(hi) + 1e-6)
        if name in ("bar", "modified_box"):
            np.testing.assert_allclose(vertices.min(axis=0), lo, atol=1e-6)
            np.testing.assert_allclose(vertices.max(axis=0), hi, atol=1e-6)
        np.testing.assert_allclose(O.world_vertices(spec, position, 0.6), vertices, atol=0.2 * PYBULLET_ANGLE_PRECISION)
        table_world.removeBody(body)


def test_reset_object_pose_round_trips(table_world):
    spec = O.get_object_spec("hammer")
    body = O.create_object_body(table_world, spec, (0, 0, 0), 0.0)
    O.reset_object_pose(table_world, body, spec, (0.1, 0.2, 0.0), 1.3)
    position, orn = O.get_object_pose(table_world, body, spec)
    np.testing.assert_allclose(position, [0.1, 0.2, 0.0], atol=PYBULLET_POSITION_PRECISION)
    np.testing.assert_allclose(quaternion_to_matrix(orn), pybullet_rotation((0, 0, 1.3)), atol=PYBULLET_ANGLE_PRECISION)
    quaternion = pybullet.getQuaternionFromEuler((0.1, 0.2, 0.3))
    O.reset_object_pose(table_world, body, spec, (0.0, 0.0, 0.2), quaternion)
    np.testing.assert_allclose(
        quaternion_to_matrix(O.get_object_pose(table_world, body, spec)[1]),
        pybullet_rotation((0.1, 0.2, 0.3)),
        atol=PYBULLET_ANGLE_PRECISION,
    )


def test_recreating_bodies_reuses_shapes_and_leaves_no_bodies(table_world):
    specs = [O.get_object_spec(n) for n in ("cup", "triangle", "hammer")]
    user = O.load_user_object(BLOCK_OBJ)
    bodies_before = table_world.getNumBodies()
    first = [O.create_object_body(table_world, s, (0, 0, 0), 0) for s in specs + [user]]
    for b in first:
        table_world.removeBody(b)
    probe_before = table_world.createCollisionShape(pybullet.GEOM_SPHERE, radius=0.01)
    for i in range(100):
        for s in specs + [user]:
            table_world.removeBody(O.create_object_body(table_world, s, (0.001 * i, 0, 0), 0.1 * i))
    probe_after = table_world.createCollisionShape(pybullet.GEOM_SPHERE, radius=0.01)
    assert probe_after == probe_before + 1  # no collision shape was created in the loop
    assert table_world.getNumBodies() == bodies_before
    assert O.cached_shape_count(table_world) == 4


def test_fresh_bodies_are_independent_of_history():
    """The same object created at the same pose moves identically whatever the client did before."""

    def trajectory(history: bool) -> list:
        client = BulletClient(connection_mode=pybullet.DIRECT)
        client.setGravity(0, 0, -9.81)
        client.createMultiBody(0, client.createCollisionShape(pybullet.GEOM_PLANE))
        spec = O.get_object_spec("hammer")
        if history:
            for name in ("cup", "hammer"):
                other = O.create_object_body(client, O.get_object_spec(name), (0.2, 0, 0), 0.3)
                for _ in range(30):
                    client.stepSimulation()
                client.removeBody(other)
        body = O.create_object_body(client, spec, (0.01, 0.02, 0.004), 0.4)
        out = []
        for _ in range(120):
            client.stepSimulation()
            out.append(client.getBasePositionAndOrientation(body))
        client.disconnect()
        return out

    assert trajectory(False) == trajectory(True)


def test_shapes_are_rebuilt_after_reset_simulation(table_world):
    spec = O.get_object_spec("triangle")
    O.create_object_body(table_world, spec, (0, 0, 0), 0)
    table_world.resetSimulation()
    O.forget_cached_shapes(table_world)
    assert O.cached_shape_count(table_world) == 0
    table_world.setGravity(0, 0, -9.81)
    table_world.createMultiBody(0, table_world.createCollisionShape(pybullet.GEOM_PLANE))
    body = O.create_object_body(table_world, spec, (0, 0, 0), 0)
    settled, orn = object_pose_after_settling(table_world, body, spec, 0.5)
    assert np.linalg.norm(settled) < 0.003 and tilt(orn) < math.radians(2.0)
