"""UR-10 kinematics: the URDF against the DH model in pybullet, IK, Jacobian and path generation."""

from __future__ import annotations

import itertools
import math
import runpy
from pathlib import Path

import numpy as np
import pybullet
import pytest
from hypothesis import assume, example, given, settings
from hypothesis import strategies as st
from pybullet_utils.bullet_client import BulletClient

from grasp_env.sim import kinematics as kin

REPO = Path(__file__).resolve().parents[1]
TWO_PI = 2 * math.pi
angles = st.floats(-math.pi, math.pi, allow_nan=False, allow_infinity=False)
joint_vectors = st.lists(angles, min_size=6, max_size=6).map(np.array)


def tool_offset(length: float) -> np.ndarray:
    tool = np.eye(4)
    tool[2, 3] = length
    return tool


def top_down(x: float, y: float, z: float, yaw: float = 0.0) -> np.ndarray:
    """TCP pose with its z axis pointing at world -z and its x axis at angle ``yaw`` from world x."""
    c, s = math.cos(yaw), math.sin(yaw)
    pose = np.eye(4)
    pose[:3, :3] = [[c, s, 0.0], [s, -c, 0.0], [0.0, 0.0, -1.0]]
    pose[:3, 3] = x, y, z
    return pose


def rotation_z(angle: float) -> np.ndarray:
    T = np.eye(4)
    T[:2, :2] = [[math.cos(angle), -math.sin(angle)], [math.sin(angle), math.cos(angle)]]
    return T


def same_angles(a: np.ndarray, b: np.ndarray, tol: float = 1e-6) -> bool:
    """Equal modulo 2 pi, joint by joint."""
    d = (np.asarray(a) - np.asarray(b) + math.pi) % TWO_PI - math.pi
    return bool(np.abs(d).max() < tol)


def brute_force_nearest_distance(solutions: np.ndarray, seed: np.ndarray, limits: np.ndarray) -> float:
    """Smallest joint distance to the seed over every branch and every 2 pi shift within the limits."""
    best = math.inf
    shifts = TWO_PI * np.arange(-3, 4)
    for q in solutions:
        candidates = q[:, None] + shifts  # (6, 7)
        inside = (candidates >= limits[0][:, None] - 1e-12) & (candidates <= limits[1][:, None] + 1e-12)
        per_joint = np.where(inside, np.abs(candidates - seed[:, None]), np.inf).min(axis=1)
        best = min(best, float(np.sqrt(np.square(per_joint).sum())))
    return best


# --- the URDF --------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def arm() -> tuple[BulletClient, int, dict[str, int]]:
    client = BulletClient(connection_mode=pybullet.DIRECT)
    body = client.loadURDF(str(kin.URDF_PATH), useFixedBase=True)
    links = {client.getJointInfo(body, j)[12].decode(): j for j in range(client.getNumJoints(body))}
    yield client, body, links
    client.disconnect()


def link_pose(client: BulletClient, body: int, link: int) -> np.ndarray:
    state = client.getLinkState(body, link, computeForwardKinematics=True)
    pose = np.eye(4)
    pose[:3, :3] = np.reshape(client.getMatrixFromQuaternion(state[5]), (3, 3))
    pose[:3, 3] = state[4]
    return pose


def test_urdf_tool0_and_link_frames_match_the_dh_model(arm) -> None:
    client, body, links = arm
    rng = np.random.default_rng(0)
    revolute = [
        j for j in range(client.getNumJoints(body)) if client.getJointInfo(body, j)[2] == pybullet.JOINT_REVOLUTE
    ]
    assert [client.getJointInfo(body, j)[1].decode() for j in revolute] == list(kin.JOINT_NAMES)
    link_names = ["shoulder_link", "upper_arm_link", "forearm_link", "wrist_1_link", "wrist_2_link", "wrist_3_link"]
    for _ in range(300):
        q = rng.uniform(kin.JOINT_LIMITS[0], kin.JOINT_LIMITS[1])
        for j, angle in zip(revolute, q):
            client.resetJointState(body, j, angle)
        # pybullet hands back link orientations with about 1e-7 of rounding: the 1e-6 bound is ample
        # for the model but meaningful (a wrong offset or sign is off by millimetres or radians).
        position_error, rotation_error = kin.pose_error(
            link_pose(client, body, links["tool0"]), kin.forward_kinematics(q)
        )
        assert position_error < 1e-6 and rotation_error < 1e-6
        frames = kin.joint_frames(q)
        for i, name in enumerate(link_names):  # link i+1 = DH frame i turned by q_{i+1}
            expected = frames[i] @ rotation_z(q[i])
            position_error, rotation_error = kin.pose_error(link_pose(client, body, links[name]), expected)
            assert position_error < 1e-6 and rotation_error < 1e-6


def test_urdf_carries_the_limits_and_masses(arm) -> None:
    client, body, links = arm
    for i, name in enumerate(kin.JOINT_NAMES):
        info = client.getJointInfo(body, i)
        assert info[1].decode() == name
        assert info[8] == pytest.approx(kin.JOINT_LIMITS[0, i]) and info[9] == pytest.approx(kin.JOINT_LIMITS[1, i])
        assert info[10] == pytest.approx(kin.JOINT_EFFORT_LIMITS[i])
        assert info[11] == pytest.approx(kin.JOINT_VELOCITY_LIMITS[i])
    floating = client.loadURDF(str(kin.URDF_PATH), basePosition=[5.0, 0.0, 0.0])  # a fixed base reports mass 0
    try:
        masses = [client.getDynamicsInfo(floating, link)[0] for link in range(-1, 6)]
        assert masses == pytest.approx(kin.LINK_MASSES.tolist())
        assert client.getDynamicsInfo(floating, links["tool0"])[0] < 0.01
    finally:
        client.removeBody(floating)


def test_committed_urdf_is_what_the_builder_generates() -> None:
    builder = runpy.run_path(str(REPO / "scripts" / "bench" / "build_ur10_urdf.py"), run_name="build_ur10_urdf")
    assert kin.URDF_PATH.read_text() == builder["build_urdf"]()


# --- forward kinematics and Jacobian ---------------------------------------------------------
def test_zero_configuration_is_the_published_geometry() -> None:
    # All joints at zero: the arm lies along base -x; the flange points along -y (UR convention).
    T = kin.forward_kinematics(np.zeros(6))
    d1, _, _, d4, d5, d6 = kin.DH_D
    a2, a3 = kin.DH_A[1], kin.DH_A[2]
    np.testing.assert_allclose(T[:3, 3], [a2 + a3, -(d4 + d6), d1 - d5], atol=1e-12)
    np.testing.assert_allclose(T[:3, 2], [0.0, -1.0, 0.0], atol=1e-12)


@given(joint_vectors)
@settings(max_examples=50, deadline=None)
def test_jacobian_matches_finite_differences(q: np.ndarray) -> None:
    tool = tool_offset(0.2)
    J = kin.jacobian(q, tool)
    h = 1e-6
    T0 = kin.forward_kinematics(q, tool)
    for j in range(6):
        dq = np.zeros(6)
        dq[j] = h
        T1 = kin.forward_kinematics(q + dq, tool)
        np.testing.assert_allclose((T1[:3, 3] - T0[:3, 3]) / h, J[:3, j], atol=1e-5)
        dR = T1[:3, :3] @ T0[:3, :3].T  # ~ I + [omega]_x h
        omega = np.array([dR[2, 1] - dR[1, 2], dR[0, 2] - dR[2, 0], dR[1, 0] - dR[0, 1]]) / (2 * h)
        np.testing.assert_allclose(omega, J[3:, j], atol=1e-5)


# --- inverse kinematics ----------------------------------------------------------------------
@given(q=joint_vectors, seed=joint_vectors, tool_length=st.floats(0.0, 0.3))
@example(q=np.array([0.0, 0.0, 0.0, -2.0, 2.9854773644029367e-12, 0.0]), seed=np.zeros(6), tool_length=0.0)
@example(q=np.array([0.0, 0.0, 0.0, 1.0, 1e-09, 0.0]), seed=np.zeros(6), tool_length=0.0)
@settings(max_examples=300, deadline=None)
def test_ik_finds_every_branch_and_returns_the_nearest(q: np.ndarray, seed: np.ndarray, tool_length: float) -> None:
    tool = tool_offset(tool_length)
    target = kin.forward_kinematics(q, tool)
    solutions = kin.inverse_kinematics_all(target, seed, tool)
    assert 1 <= len(solutions) <= 8
    for s in solutions:  # every branch reproduces the target and respects the limits
        position_error, rotation_error = kin.pose_error(kin.forward_kinematics(s, tool), target)
        assert position_error < 1e-6 and rotation_error < 1e-6
        assert np.all(s >= kin.JOINT_LIMITS[0]) and np.all(s <= kin.JOINT_LIMITS[1])
    # The configuration the target came from is one of them (a completeness check of the branches).
    # Near a singularity a 1e-6 pose pins the joints only loosely (at the wrist singularity itself,
    # sin q5 = 0, the solutions form a continuum), hence the tolerance and the exclusion.
    if abs(math.sin(q[4])) > 1e-3:
        assert any(same_angles(s, q, tol=1e-4) for s in solutions)
    best = kin.inverse_kinematics(target, seed, tool)
    assert best is not None
    distance = float(np.linalg.norm(best - seed))
    assert distance == pytest.approx(brute_force_nearest_distance(solutions, seed, kin.JOINT_LIMITS), abs=1e-9)


@given(
    q=joint_vectors,
    seed=st.lists(st.floats(-6.0, 6.0), min_size=6, max_size=6).map(np.array),
    half_width=st.floats(1.0, 2 * math.pi),
)
@settings(max_examples=200, deadline=None)
def test_ik_respects_a_working_range_and_picks_the_nearest_inside(q, seed, half_width) -> None:
    # away from the wrist singularity, where the solutions are finitely many (see the test below)
    assume(abs(math.sin(q[4])) > 1e-6)
    limits = np.array([[-half_width] * 6, [half_width] * 6])
    target = kin.forward_kinematics(q)
    solutions = kin.inverse_kinematics_all(target, seed, limits=limits)
    best = kin.inverse_kinematics(target, seed, limits=limits)
    # Joint values equal modulo 2 pi reach the same pose: q is attainable if every joint has one inside.
    attainable = all(any(limits[0, j] <= q[j] + k * TWO_PI <= limits[1, j] for k in (-1, 0, 1)) for j in range(6))
    if attainable:
        assert best is not None
    if best is None:
        assert len(solutions) == 0
        return
    assert np.all(best >= limits[0]) and np.all(best <= limits[1])
    full_range = kin.inverse_kinematics_all(target, np.zeros(6))
    assert float(np.linalg.norm(best - seed)) == pytest.approx(
        brute_force_nearest_distance(full_range, seed, limits), abs=1e-9
    )


@pytest.mark.parametrize(
    "q",
    [
        [0.3, -1.2, 0.0, -1.0, 0.7, 0.2],  # elbow stretched (q3 = 0)
        [0.3, -1.2, 1.0, -1.0, 0.0, 0.2],  # wrist singular (q5 = 0): q4 and q6 coupled
        [0.3, -1.2, 1.0, -1.0, math.pi, 0.2],  # wrist singular (q5 = pi)
    ],
)
def test_ik_at_singular_configurations(q: list[float]) -> None:
    q = np.array(q)
    target = kin.forward_kinematics(q)
    seed = q + 0.05
    best = kin.inverse_kinematics(target, seed)
    assert best is not None
    position_error, rotation_error = kin.pose_error(kin.forward_kinematics(best), target)
    assert position_error < 1e-6 and rotation_error < 1e-6
    if abs(math.sin(q[4])) < 1e-6:
        assert best[5] == pytest.approx(seed[5])  # the documented choice within the continuum
    else:
        assert np.linalg.norm(best - seed) < np.linalg.norm(q - seed) + 1e-9


def test_ik_returns_none_out_of_reach() -> None:
    far = top_down(2.0, 0.0, 0.3)
    assert kin.inverse_kinematics(far, kin.ELBOW_UP_WRIST_DOWN_SEED, tool_offset(0.2)) is None
    assert len(kin.inverse_kinematics_all(far, kin.ELBOW_UP_WRIST_DOWN_SEED)) == 0
    # inside the cylinder of radius d4 around the base axis the wrist centre cannot be placed
    assert kin.inverse_kinematics(top_down(0.0, 0.0, 0.9), np.zeros(6)) is None


def test_ik_returns_none_when_the_limits_exclude_every_branch() -> None:
    target = kin.forward_kinematics(kin.ELBOW_UP_WRIST_DOWN_SEED)
    narrow = np.array([[-0.5] * 6, [0.5] * 6])  # q1 of every branch is near +-pi or near 0.24 +- pi
    assert kin.inverse_kinematics(target, np.zeros(6), limits=narrow) is None


def test_bad_input_is_rejected() -> None:
    with pytest.raises(ValueError, match="shape"):
        kin.forward_kinematics(np.zeros(5))
    with pytest.raises(ValueError, match="finite"):
        kin.forward_kinematics(np.array([0, 0, np.nan, 0, 0, 0]))
    with pytest.raises(ValueError, match="rotation"):
        kin.inverse_kinematics(np.diag([1.0, 1.0, 2.0, 1.0]), np.zeros(6))
    with pytest.raises(ValueError, match="limits"):
        kin.inverse_kinematics(np.eye(4), np.zeros(6), limits=np.array([[-7.0] * 6, [7.0] * 6]))
    with pytest.raises(ValueError, match="dt"):
        kin.joint_space_path(np.zeros(6), np.ones(6), dt=0.0)
    with pytest.raises(ValueError, match="orientation"):
        kin.cartesian_line_path(np.zeros(6), top_down(0.7, 0, 0.3), top_down(0.7, 0, 0.2, yaw=0.1), None, 0.1, 0.01)


# --- the workspace the env uses --------------------------------------------------------------
def elbow_up_wrist_down(q: np.ndarray) -> bool:
    """Elbow above the shoulder -> wrist line, and wrist 1 hanging down (frame 4's x axis at -z)."""
    frames = kin.joint_frames(q)
    shoulder, elbow, wrist = frames[1, :3, 3], frames[2, :3, 3], frames[3, :3, 3]
    t = np.dot(elbow - shoulder, wrist - shoulder) / np.dot(wrist - shoulder, wrist - shoulder)
    return bool(elbow[2] > (shoulder + t * (wrist - shoulder))[2] + 0.02 and frames[4, 2, 0] < -0.99)


@pytest.mark.parametrize("tool_length", [0.135, 0.20])
def test_top_down_workspace_is_reachable_without_branch_flips(tool_length: float) -> None:
    tool = tool_offset(tool_length)
    home = kin.home_configuration(top_down(0.70, 0.0, 0.58), tool)
    assert home is not None and elbow_up_wrist_down(home)
    for x, y, yaw in itertools.product([0.45, 0.6, 0.8, 0.95], [-0.25, 0.0, 0.25], [-math.pi / 2, 0.0, math.pi / 2]):
        top = top_down(x, y, 0.65, yaw)
        q_top = kin.inverse_kinematics(top, home, tool)
        assert q_top is not None and elbow_up_wrist_down(q_top), (x, y, yaw)
        path = kin.cartesian_line_path(q_top, top, top_down(x, y, 0.003, yaw), tool, speed=0.5, dt=1 / 60)
        assert path is not None, (x, y, yaw)
        assert all(elbow_up_wrist_down(q) for q in path), (x, y, yaw)
        assert np.abs(np.diff(np.vstack([q_top, path]), axis=0)).max() < 0.05


# --- paths -----------------------------------------------------------------------------------
@given(start=joint_vectors, goal=joint_vectors, speed_scale=st.floats(0.1, 1.0))
@settings(max_examples=60, deadline=None)
def test_joint_space_path_respects_the_limits_and_ends_at_the_goal(start, goal, speed_scale) -> None:
    dt = 1 / 240
    path = kin.joint_space_path(start, goal, dt, speed_scale=speed_scale)
    assert path.shape[1] == 6
    assert np.array_equal(path[-1], goal)
    full = np.vstack([start, path])
    velocity = np.diff(full, axis=0) / dt
    velocity_limit = speed_scale * kin.JOINT_VELOCITY_LIMITS
    assert np.all(np.abs(velocity) <= velocity_limit * (1 + 1e-9))
    accel = np.diff(np.vstack([start, full, goal]), n=2, axis=0) / dt**2  # at rest before and after
    assert np.all(np.abs(accel) <= speed_scale * kin.JOINT_ACCELERATION_LIMITS * (1 + 1e-6))
    # synchronised: every joint is at the same fraction of its move at every sample
    delta = goal - start
    moving = np.abs(delta) > 1e-6
    if moving.any():
        fraction = (full[:, moving] - start[moving]) / delta[moving]
        assert np.allclose(fraction, fraction[:, :1], atol=1e-9)
        # not needlessly slow: the limiting joint gets near its velocity or acceleration limit
        peak_v = np.max(np.abs(velocity) / velocity_limit)
        peak_a = np.max(np.abs(accel) / (speed_scale * kin.JOINT_ACCELERATION_LIMITS))
        if len(path) > 20:
            assert max(peak_v, peak_a) > 0.9


def test_joint_space_path_rejects_goals_outside_the_limits() -> None:
    with pytest.raises(ValueError, match="joint limits"):
        kin.joint_space_path(np.zeros(6), np.full(6, 7.0), dt=0.01)


@given(
    start=st.tuples(st.floats(0.5, 0.9), st.floats(-0.2, 0.2), st.floats(0.05, 0.6)),
    goal=st.tuples(st.floats(0.5, 0.9), st.floats(-0.2, 0.2), st.floats(0.05, 0.6)),
    yaw=st.floats(-math.pi / 2, math.pi / 2),
)
@settings(max_examples=25, deadline=None)
def test_cartesian_line_path_keeps_the_tcp_on_the_line(start, goal, yaw) -> None:
    tool = tool_offset(0.2)
    pose_start, pose_goal = top_down(*start, yaw), top_down(*goal, yaw)
    q_start = kin.home_configuration(pose_start, tool)
    assert q_start is not None
    speed, dt = 0.25, 1 / 120
    path = kin.cartesian_line_path(q_start, pose_start, pose_goal, tool, speed=speed, dt=dt)
    assert path is not None
    p0, p1 = pose_start[:3, 3], pose_goal[:3, 3]
    direction = (p1 - p0) / max(np.linalg.norm(p1 - p0), 1e-12)
    tcp = np.array([kin.forward_kinematics(q, tool) for q in path])
    offsets = tcp[:, :3, 3] - p0
    along = offsets @ direction
    assert np.abs(offsets - along[:, None] * direction).max() < 1e-6  # on the line
    assert np.all(np.diff(along) >= -1e-9) and along.max() <= np.linalg.norm(p1 - p0) + 1e-9  # forward only
    assert max(kin.pose_error(T, pose_start)[1] for T in tcp) < 1e-6  # constant orientation
    position_error, rotation_error = kin.pose_error(tcp[-1], pose_goal)
    assert position_error < 1e-6 and rotation_error < 1e-6
    tcp_speed = np.linalg.norm(np.diff(np.vstack([p0, tcp[:, :3, 3]]), axis=0), axis=1) / dt
    assert tcp_speed.max() <= speed * (1 + 1e-9)


def test_cartesian_line_path_fails_through_unreachable_space() -> None:
    tool = tool_offset(0.2)
    start = top_down(0.7, 0.0, 0.3)
    q_start = kin.home_configuration(start, tool)
    assert kin.cartesian_line_path(q_start, start, top_down(2.0, 0.0, 0.3), tool, speed=0.5, dt=1 / 60) is None


def test_cartesian_line_path_refuses_a_branch_flip() -> None:
    # A descent whose elbow must pass beyond a working-range limit halfway: the nearest IK solution
    # then lies on another branch (or 2 pi away), which the path must refuse rather than jump to.
    tool = tool_offset(0.2)
    top, bottom = top_down(0.7, 0.0, 0.6), top_down(0.7, 0.0, 0.05)
    q_top = kin.home_configuration(top, tool)
    free = kin.cartesian_line_path(q_top, top, bottom, tool, speed=0.5, dt=1 / 60)
    assert free is not None
    limits = kin.JOINT_LIMITS.copy()
    limits[1, 2] = (q_top[2] + free[-1, 2]) / 2  # the elbow opens monotonically on the way down
    assert np.all(np.diff(free[:, 2]) > 0)
    assert len(kin.inverse_kinematics_all(bottom, q_top, tool, limits)) > 0  # other branches remain
    assert kin.cartesian_line_path(q_top, top, bottom, tool, speed=0.5, dt=1 / 60, limits=limits) is None
