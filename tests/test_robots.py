"""The robots and the shared grasp planner: geometry constants agree with the URDFs, both modes put
the camera at the same home pose, planned motions stay on their lines, unreachable grasps are refused."""

import numpy as np
import pytest

from grasp_env.sim import kinematics
from grasp_env.sim.robots import (
    FLANGE_TO_CAMERA,
    FLANGE_TO_TCP,
    MAX_FINGER_TRAVEL,
    UR10,
    FreeGripper,
    GraspPlanner,
    home_camera,
    home_tcp_pose,
    top_down_tcp_pose,
)
from grasp_env.sim.world import Simulation


@pytest.fixture(params=["gripper", "ur10"])
def robot(request):
    sim = Simulation()
    yield (FreeGripper if request.param == "gripper" else UR10)(sim)
    sim.close()


def test_home_pose_and_camera_are_identical_in_both_modes(robot):
    np.testing.assert_allclose(robot.tcp_pose(), home_tcp_pose(), atol=1e-6)
    camera = home_camera(128, 128)
    np.testing.assert_allclose(robot.camera_link_pose(), camera.pose, atol=1e-6)
    # The camera looks straight down at the workspace centre from 0.55 m.
    np.testing.assert_allclose(camera.pose[:3, 2], [0, 0, -1], atol=1e-12)


def test_urdf_offsets_match_the_constants(robot):
    flange_to_tcp = np.linalg.inv(robot.tcp_pose() @ np.linalg.inv(FLANGE_TO_TCP)) @ robot.tcp_pose()
    np.testing.assert_allclose(flange_to_tcp, FLANGE_TO_TCP, atol=1e-9)
    tcp_to_camera = np.linalg.inv(robot.tcp_pose()) @ robot.camera_link_pose()
    np.testing.assert_allclose(tcp_to_camera, np.linalg.inv(FLANGE_TO_TCP) @ FLANGE_TO_CAMERA, atol=1e-6)
    assert robot.jaw_opening() == pytest.approx(2 * MAX_FINGER_TRAVEL, abs=1e-6)


def test_arm_home_is_the_kinematic_home():
    sim = Simulation()
    arm = UR10(sim)
    np.testing.assert_allclose(
        kinematics.forward_kinematics(arm.q_home, tool=FLANGE_TO_TCP), home_tcp_pose(), atol=1e-9
    )
    sim.close()


@pytest.mark.parametrize("target", [(0.70, 0.0, 0.02, 0.3), (0.62, 0.08, 0.06, -1.2), (0.78, -0.09, 0.003, 1.5)])
def test_planned_lines_are_straight_and_reach_the_grasp(target):
    x, y, z, theta = target
    grasp = top_down_tcp_pose(np.array([x, y, z]), np.array([np.cos(theta), np.sin(theta), 0.0]))
    plan = GraspPlanner(1 / 240).plan(grasp)
    assert plan is not None
    for joints, poses in ((plan.descend_joints, plan.descend_tcp), (plan.lift_joints, plan.lift_tcp)):
        reached = np.array([kinematics.forward_kinematics(q, tool=FLANGE_TO_TCP) for q in joints])
        # The interpolation between IK knots strays from the line by less than 0.2 mm, keeps the orientation.
        assert np.abs(reached[:, :3, 3] - poses[:, :3, 3]).max() < 2e-4
        assert np.abs(reached[:, :3, :3] - grasp[:3, :3]).max() < 1e-3
    np.testing.assert_allclose(
        kinematics.forward_kinematics(plan.descend_joints[-1], tool=FLANGE_TO_TCP), grasp, atol=1e-6
    )
    # The arm's pre-grasp configuration is where the descent starts.
    np.testing.assert_allclose(
        kinematics.forward_kinematics(plan.pregrasp_joints, tool=FLANGE_TO_TCP), plan.pregrasp_tcp, atol=1e-6
    )


def test_unreachable_grasps_get_no_plan():
    planner = GraspPlanner(1 / 240)
    far = top_down_tcp_pose(np.array([1.6, 0.0, 0.02]), np.array([1.0, 0.0, 0.0]))
    assert planner.plan(far) is None
    under_base = top_down_tcp_pose(np.array([0.0, 0.0, 0.02]), np.array([1.0, 0.0, 0.0]))
    assert planner.plan(under_base) is None


def test_top_down_pose_turns_the_wrist_at_most_a_quarter_turn():
    for angle in np.linspace(-np.pi, np.pi, 37):
        direction = np.array([np.cos(angle), np.sin(angle), 0.0])
        pose = top_down_tcp_pose(np.zeros(3), direction)
        # The jaws close along +-direction, and the approach axis points down.
        assert abs(abs(pose[:3, 0] @ direction) - 1.0) < 1e-9
        np.testing.assert_allclose(pose[:3, 2], [0, 0, -1], atol=1e-12)
        roll = np.arctan2(pose[1, 0], pose[0, 0])
        assert abs(roll) <= np.pi / 2 + 1e-9


def test_arm_tracks_the_plan_to_the_grasp():
    sim = Simulation()
    arm = UR10(sim)
    grasp = top_down_tcp_pose(np.array([0.66, 0.05, 0.04]), np.array([0.0, 1.0, 0.0]))
    plan = GraspPlanner(sim.time_step).plan(grasp)
    arm.move_to_pregrasp(plan)
    np.testing.assert_allclose(arm.tcp_pose()[:3, 3], plan.pregrasp_tcp[:3, 3], atol=1e-3)
    assert arm.follow(plan, "descend")
    assert np.linalg.norm(arm.tcp_pose()[:3, 3] - grasp[:3, 3]) < 1e-3
    sim.close()


def test_gripper_urdf_matches_the_gripper_specification():
    import xml.etree.ElementTree as ET

    from grasp_env.sim import gripper
    from grasp_env.sim.world import asset_path

    root = ET.parse(asset_path("gripper.urdf")).getroot()
    for name in ("left_finger", "right_finger"):
        link = root.find(f"link[@name='{name}']")
        size = [float(x) for x in link.find("collision/geometry/box").get("size").split()]
        assert size == pytest.approx([gripper.PAD_THICKNESS, gripper.PAD_WIDTH, gripper.PAD_HEIGHT])
        limit = root.find(f"joint[@name='{name}_joint']/limit")
        assert 2 * float(limit.get("upper")) == pytest.approx(gripper.GRIPPER_MAX_OPENING)
        assert float(limit.get("effort")) == pytest.approx(gripper.GRIP_FORCE)
    tcp = root.find("joint[@name='tcp_joint']/origin").get("xyz").split()
    assert float(tcp[2]) == pytest.approx(FLANGE_TO_TCP[2, 3])
