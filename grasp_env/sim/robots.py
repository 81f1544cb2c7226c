"""The robots: a UR-10 arm carrying the jaw gripper, and a free-floating copy of the same gripper.

Both share the gripper URDF (hence the same image geometry) and the same grasp planner (:class:`GraspPlanner`:
the UR-10's inverse kinematics for every waypoint), so a grasp is reachable identically in both modes, and both
start a grasp at rest at its pre-grasp pose, 10 cm above the grasp. The arm executes the joint paths with its
motors, the free gripper the TCP waypoints through a constraint. Why and how it was validated:
docs/design/simulation.md.
"""

from __future__ import annotations

import tempfile
import xml.etree.ElementTree as ET
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

import grasp_env.sim.kinematics as kinematics
from grasp_env.conventions import wrap_low
from grasp_env.sim.bullet import pybullet
from grasp_env.sim.camera import Camera, CameraIntrinsics
from grasp_env.sim.gripper import FINGER_SPEED, GRIP_FORCE, GRIPPER_MAX_OPENING, PAD_FRICTION
from grasp_env.sim.transforms import matrix_to_pose, pose_matrix, rotation_x, rotation_z, translation
from grasp_env.sim.world import Simulation, asset_path

#: Gripper geometry, as in ``assets/gripper.urdf`` (tests check the two agree).
FLANGE_TO_TCP = translation([0.0, 0.0, 0.135])
FLANGE_TO_CAMERA = translation([0.0, 0.065, 0.07])
TCP_TO_FLANGE = np.linalg.inv(FLANGE_TO_TCP)
MAX_FINGER_TRAVEL = GRIPPER_MAX_OPENING / 2.0  # per finger: the opening between the pads is twice this

#: A finger slower than this (m/s) has stopped (the jaws closed on something or fully).
JAWS_MOVING_SPEED = 0.02

#: Top-down orientation: the gripper's approach axis (+z) points at world -z, jaws along world x.
DOWN = rotation_x(np.pi)

#: Home: the eye-in-hand camera 0.55 m above the workspace centre (0.70, 0.0), looking straight down.
WORKSPACE_CENTRE = np.array([0.70, 0.0])
CAMERA_HEIGHT = 0.55
CAMERA_FOV_Y_DEG = 45.0
CAMERA_NEAR, CAMERA_FAR = 0.05, 2.0


def home_tcp_pose() -> np.ndarray:
    """The TCP pose at home (4 x 4, world): the camera then sits above the workspace centre."""
    camera_in_tcp = np.linalg.inv(FLANGE_TO_TCP) @ FLANGE_TO_CAMERA
    rotation = np.eye(4)
    rotation[:3, :3] = DOWN
    camera_offset_world = (rotation @ camera_in_tcp)[:3, 3]
    pose = rotation.copy()
    pose[:3, 3] = np.array([WORKSPACE_CENTRE[0], WORKSPACE_CENTRE[1], CAMERA_HEIGHT]) - camera_offset_world
    return pose


def home_camera(width: int, height: int) -> Camera:
    """The eye-in-hand camera at the home pose (identical in both robot modes)."""
    intrinsics = CameraIntrinsics(width, height, CAMERA_FOV_Y_DEG, CAMERA_NEAR, CAMERA_FAR)
    camera_pose = home_tcp_pose() @ np.linalg.inv(FLANGE_TO_TCP) @ FLANGE_TO_CAMERA
    return Camera(intrinsics, camera_pose)


def top_down_tcp_pose(position: np.ndarray, closing_direction: np.ndarray) -> np.ndarray:
    """A top-down TCP pose at ``position`` whose jaws close along the world direction given.

    The two-jaw gripper is symmetric, so of the two rolls that align the jaws the one nearest to the
    home roll is chosen (the wrist turns by at most pi/2).
    """
    local = DOWN.T @ np.asarray(closing_direction, dtype=np.float64)
    roll = float(np.arctan2(local[1], local[0]))
    roll = wrap_low(roll, np.pi / 2.0)
    pose = np.eye(4)
    pose[:3, :3] = DOWN @ rotation_z(roll)
    pose[:3, 3] = position
    return pose


@dataclass
class GraspPlan:
    """Every motion of one grasp, sampled at the simulation time step.

    ``*_joints`` are UR-10 joint targets (N, 6); ``*_tcp`` the matching TCP poses (N, 4, 4);
    ``pregrasp_joints`` (6,) the arm's configuration at ``pregrasp_tcp``.
    """

    pregrasp_tcp: np.ndarray
    pregrasp_joints: np.ndarray
    descend_joints: np.ndarray
    descend_tcp: np.ndarray
    lift_joints: np.ndarray
    lift_tcp: np.ndarray


def line_waypoints(start: np.ndarray, goal: np.ndarray, speed: float, dt: float) -> np.ndarray:
    """TCP poses (N, 4, 4) on the straight line start -> goal (orientation of ``goal``), with a
    smooth (cubic ease-in/out) profile whose peak speed is 1.5 x ``speed``."""
    distance = float(np.linalg.norm(goal[:3, 3] - start[:3, 3]))
    steps = max(2, int(np.ceil(distance / speed / dt)))
    s = np.linspace(0.0, 1.0, steps + 1)[1:]
    s = 3.0 * s**2 - 2.0 * s**3
    poses = np.repeat(goal[None], steps, axis=0)
    poses[:, :3, 3] = start[:3, 3] + s[:, None] * (goal[:3, 3] - start[:3, 3])
    return poses


def solve_line(
    q_start: np.ndarray, tcp_poses: np.ndarray, knot_spacing: float = 0.02, max_joint_step: float = 0.2
) -> np.ndarray | None:
    """Joint targets for TCP waypoints on a line, or None if a waypoint is unreachable or the arm
    would jump between IK branches.

    IK is solved at knots about ``knot_spacing`` apart (each seeded by the previous solution) and
    the joints are interpolated linearly in between: over 2 cm the TCP strays from the line by less than
    0.2 mm (tests/test_robots.py), and a plan costs a few IK calls, not one per step.
    """
    start = kinematics.forward_kinematics(q_start, tool=FLANGE_TO_TCP)[:3, 3]
    along = np.linalg.norm(tcp_poses[:, :3, 3] - start, axis=1)  # distance travelled on the line
    knot_count = max(1, int(np.ceil(along[-1] / knot_spacing)))
    knots = np.searchsorted(along, along[-1] * np.arange(1, knot_count + 1) / knot_count - 1e-12)
    knots = np.unique(np.minimum(knots, len(tcp_poses) - 1))
    q_prev = np.asarray(q_start, dtype=np.float64)
    knot_joints = [q_prev]
    for index in knots:
        q = kinematics.inverse_kinematics(tcp_poses[index], q_prev, tool=FLANGE_TO_TCP)
        if q is None or np.max(np.abs(q - q_prev)) > max_joint_step:
            return None
        knot_joints.append(q)
        q_prev = q
    knot_along = np.r_[0.0, along[knots]]
    knot_q = np.asarray(knot_joints)
    return np.stack([np.interp(along, knot_along, knot_q[:, j]) for j in range(6)], axis=1)


class GraspPlanner:
    """Plans a grasp with the UR-10's kinematics: joint-space approach to a pre-grasp above the grasp,
    a straight descent, and a straight lift."""

    def __init__(
        self,
        time_step: float,
        approach_height: float = 0.10,
        lift_height: float = 0.15,
        descend_speed: float = 0.5,
        lift_speed: float = 0.5,
    ) -> None:
        self.time_step = time_step
        self.approach_height = approach_height
        self.lift_height = lift_height
        self.descend_speed = descend_speed
        self.lift_speed = lift_speed
        q_home = kinematics.home_configuration(home_tcp_pose(), tool=FLANGE_TO_TCP)
        if q_home is None:
            raise RuntimeError("the UR-10 cannot reach its home pose: check the kinematics constants")
        self.q_home: np.ndarray = q_home

    def plan(self, grasp_tcp: np.ndarray) -> GraspPlan | None:
        """The whole motion for a grasp at TCP pose ``grasp_tcp`` (world), or None if unreachable."""
        pregrasp = grasp_tcp.copy()
        pregrasp[2, 3] += self.approach_height
        q_pre = kinematics.inverse_kinematics(pregrasp, self.q_home, tool=FLANGE_TO_TCP)
        if q_pre is None:
            return None
        descend_tcp = line_waypoints(pregrasp, grasp_tcp, self.descend_speed, self.time_step)
        descend = solve_line(q_pre, descend_tcp)
        if descend is None:
            return None
        lift = self._lift(descend[-1], grasp_tcp)
        if lift is None:
            return None
        return GraspPlan(pregrasp, q_pre, descend, descend_tcp, *lift)

    def _lift(self, q_start: np.ndarray, tcp_start: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
        lifted = tcp_start.copy()
        lifted[2, 3] += self.lift_height
        lift_tcp = line_waypoints(tcp_start, lifted, self.lift_speed, self.time_step)
        lift = solve_line(q_start, lift_tcp)
        return None if lift is None else (lift, lift_tcp)

    def lift_from(self, plan: GraspPlan, tcp_start: np.ndarray) -> GraspPlan | None:
        """The plan with its lift starting at ``tcp_start`` (where a blocked descent stopped), or None."""
        q_start = kinematics.inverse_kinematics(tcp_start, plan.descend_joints[-1], tool=FLANGE_TO_TCP)
        lift = None if q_start is None else self._lift(q_start, tcp_start)
        if lift is None:
            return None
        return GraspPlan(plan.pregrasp_tcp, plan.pregrasp_joints, plan.descend_joints, plan.descend_tcp, *lift)


#: A per-step callback during a motion: return True to stop the motion early.
StopCondition = Callable[[], bool]


class Robot:
    """What the grasp executor needs from a robot; see :class:`FreeGripper` and :class:`UR10`."""

    sim: Simulation
    body: int
    finger_joints: tuple[int, int]
    finger_links: tuple[int, int]
    tcp_link: int

    def reset_home(self) -> None:
        """Puts the robot at its home pose with open jaws, at rest (used between episodes)."""
        raise NotImplementedError

    def move_to_pregrasp(self, plan: GraspPlan) -> None:
        """Puts the robot at rest at the plan's pre-grasp pose, jaws open (see the module docstring)."""
        raise NotImplementedError

    def follow(self, plan: GraspPlan, phase: str, stop: StopCondition | None = None) -> bool:
        """Executes the plan's ``phase`` ("descend" or "lift"); False if ``stop`` ended it early."""
        raise NotImplementedError

    def halt(self) -> None:
        """Makes the current pose the motion target: the robot stops where it is."""
        raise NotImplementedError

    def hold(self, steps: int, stop: StopCondition | None = None) -> bool:
        """Keeps the last commanded pose for ``steps`` steps; False if ``stop`` ended it early."""
        for _ in range(steps):
            self.sim.step()
            if stop is not None and stop():
                return False
        return True

    def _find_links(self) -> None:
        client = self.sim.client
        names = {}
        for j in range(client.getNumJoints(self.body)):
            info = client.getJointInfo(self.body, j)
            names[info[12].decode()] = j
            names[info[1].decode()] = j
        self.finger_joints = (names["left_finger_joint"], names["right_finger_joint"])
        self.finger_links = self.finger_joints
        self.tcp_link = names["tcp"]
        self._link_index = names
        for link in self.finger_links:
            client.changeDynamics(self.body, link, lateralFriction=PAD_FRICTION, spinningFriction=0.002)

    def command_jaws(self, open_jaws: bool) -> None:
        """Drives both fingers open or closed with the finite grip force."""
        target = MAX_FINGER_TRAVEL if open_jaws else 0.0
        for joint in self.finger_joints:
            self.sim.client.setJointMotorControl2(
                self.body,
                joint,
                pybullet.POSITION_CONTROL,
                targetPosition=target,
                force=GRIP_FORCE,
                maxVelocity=FINGER_SPEED,
            )

    def _reset_jaws_open(self) -> None:
        for joint in self.finger_joints:
            self.sim.client.resetJointState(self.body, joint, MAX_FINGER_TRAVEL, 0.0)
        self.command_jaws(open_jaws=True)

    def jaw_state(self) -> tuple[float, float]:
        """The current distance between the pads (m) and the larger of the two finger speeds (m/s)."""
        (left, left_speed, _, _), (right, right_speed, _, _) = self.sim.joint_states(self.body, self.finger_joints)
        return left + right, max(abs(left_speed), abs(right_speed))

    def jaw_opening(self) -> float:
        """The current distance between the pads (m)."""
        return self.jaw_state()[0]

    def tcp_position(self) -> np.ndarray:
        """The current TCP position (3,), world."""
        return np.array(self.sim.link_world_pose(self.body, self.tcp_link)[0])

    def tcp_pose(self) -> np.ndarray:
        """The current TCP pose (4 x 4, world)."""
        return pose_matrix(*self.sim.link_world_pose(self.body, self.tcp_link))

    def camera_link_pose(self) -> np.ndarray:
        """The current pose of the camera link (4 x 4, world): equals the camera pose at home."""
        state = self.sim.client.getLinkState(self.body, self._link_index["camera_link"], computeForwardKinematics=True)
        return pose_matrix(state[4], state[5])


class FreeGripper(Robot):
    """The jaw gripper alone, floating, held by a stiff fixed constraint that follows the TCP waypoints.

    It has the UR-10's reachability (the planner is shared); like the arm, it starts a grasp at rest
    at the pre-grasp pose.
    """

    CONSTRAINT_FORCE = 2000.0
    SETTLE_TOLERANCE = 5e-4  # m
    MAX_SETTLE_STEPS = 60

    def __init__(self, sim: Simulation) -> None:
        self.sim = sim
        self._home_flange = home_tcp_pose() @ TCP_TO_FLANGE
        position, orientation = matrix_to_pose(self._home_flange)
        self.body = sim.client.loadURDF(str(asset_path("gripper.urdf")), position, orientation, useFixedBase=False)
        self._find_links()
        # Constraint frames are relative to the base's centre of mass: pin the flange origin instead.
        self._com_offset = np.array(sim.client.getDynamicsInfo(self.body, -1)[3])
        self.constraint = sim.client.createConstraint(
            self.body,
            -1,
            -1,
            -1,
            pybullet.JOINT_FIXED,
            [0, 0, 0],
            parentFramePosition=-self._com_offset,
            childFramePosition=position,
            childFrameOrientation=orientation,
        )
        self.reset_home()

    def _set_flange(self, flange: np.ndarray, teleport: bool) -> None:
        position, orientation = matrix_to_pose(flange)
        client = self.sim.client
        if teleport:
            com = flange[:3, :3] @ self._com_offset + flange[:3, 3]
            client.resetBasePositionAndOrientation(self.body, com, orientation)
            client.resetBaseVelocity(self.body, [0, 0, 0], [0, 0, 0])
        client.changeConstraint(self.constraint, position, orientation, maxForce=self.CONSTRAINT_FORCE)

    def halt(self) -> None:
        self._set_flange(self.tcp_pose() @ TCP_TO_FLANGE, teleport=False)

    def reset_home(self) -> None:
        self._set_flange(self._home_flange, teleport=True)
        self._reset_jaws_open()

    def move_to_pregrasp(self, plan: GraspPlan) -> None:
        self._set_flange(plan.pregrasp_tcp @ TCP_TO_FLANGE, teleport=True)

    def follow(self, plan: GraspPlan, phase: str, stop: StopCondition | None = None) -> bool:
        waypoints = plan.descend_tcp if phase == "descend" else plan.lift_tcp
        flanges = waypoints @ TCP_TO_FLANGE
        _, orientation = matrix_to_pose(flanges[-1])  # a line keeps its orientation
        change_constraint = self.sim.direct("changeConstraint")
        for position in flanges[:, :3, 3]:
            change_constraint(self.constraint, position, orientation, maxForce=self.CONSTRAINT_FORCE)
            self.sim.step()
            if stop is not None and stop():
                return False
        # The constraint trails its target slightly: wait until the TCP is there, as the arm does.
        goal = waypoints[-1][:3, 3]
        for _ in range(self.MAX_SETTLE_STEPS):
            if np.linalg.norm(self.tcp_position() - goal) < self.SETTLE_TOLERANCE:
                break
            self.sim.step()
            if stop is not None and stop():
                return False
        return True


def _merged_arm_urdf() -> Path:
    """Writes (once per process) a URDF of the UR-10 with the gripper fixed to its ``tool0`` flange."""
    global _MERGED_URDF
    if _MERGED_URDF is not None and _MERGED_URDF.exists():
        return _MERGED_URDF
    arm = ET.parse(asset_path("ur10.urdf")).getroot()
    gripper = ET.parse(asset_path("gripper.urdf")).getroot()
    for element in gripper:
        if element.tag in ("link", "joint", "material"):
            arm.append(element)
    joint = ET.SubElement(arm, "joint", name="flange_to_gripper", type="fixed")
    ET.SubElement(joint, "parent", link="tool0")
    ET.SubElement(joint, "child", link="gripper_base")
    ET.SubElement(joint, "origin", xyz="0 0 0", rpy="0 0 0")
    directory = Path(tempfile.mkdtemp(prefix="grasp_env_"))
    path = directory / "ur10_with_gripper.urdf"
    ET.ElementTree(arm).write(path)
    _MERGED_URDF = path
    return path


_MERGED_URDF: Path | None = None


class UR10(Robot):
    """A UR-10 (real DH kinematics, joint limits and torques) with the gripper on its flange.

    From the pre-grasp on, the arm is never teleported: it follows the planned joint paths with its
    position-controlled joint motors (limited by the UR-10's joint torques).
    """

    POSITION_GAIN = 0.3
    VELOCITY_GAIN = 1.0
    SETTLE_TOLERANCE = 1e-3  # rad
    MAX_SETTLE_STEPS = 60

    def __init__(self, sim: Simulation) -> None:
        self.sim = sim
        self.body = sim.client.loadURDF(str(_merged_arm_urdf()), [0, 0, 0], [0, 0, 0, 1], useFixedBase=True)
        client = sim.client
        self.arm_joints = [
            j
            for j in range(client.getNumJoints(self.body))
            if client.getJointInfo(self.body, j)[2] == pybullet.JOINT_REVOLUTE
        ]
        if len(self.arm_joints) != 6:
            raise RuntimeError(f"expected 6 revolute joints in the UR-10 URDF, found {len(self.arm_joints)}")
        self._find_links()
        # The arm's base is bolted to the table: their contact is not a collision.
        for link in (-1, 0):
            client.setCollisionFilterPair(self.body, sim.table, link, -1, enableCollision=0)
        self.q_home = GraspPlanner(sim.time_step).q_home
        self._motor_settings = {
            "forces": kinematics.JOINT_EFFORT_LIMITS.tolist(),
            "positionGains": [self.POSITION_GAIN] * 6,
            "velocityGains": [self.VELOCITY_GAIN] * 6,
        }
        self._set_motors = sim.direct("setJointMotorControlArray")
        self.reset_home()

    def _command_joints(self, q: np.ndarray) -> None:
        self._set_motors(
            self.body, self.arm_joints, pybullet.POSITION_CONTROL, targetPositions=q.tolist(), **self._motor_settings
        )

    def joint_positions(self) -> np.ndarray:
        """The arm's six joint angles."""
        return np.array([s[0] for s in self.sim.joint_states(self.body, self.arm_joints)])

    def halt(self) -> None:
        self._command_joints(self.joint_positions())

    def _set_joints(self, q: np.ndarray) -> None:
        """The arm at rest at ``q``, its motors holding it there."""
        for joint, angle in zip(self.arm_joints, q):
            self.sim.client.resetJointState(self.body, joint, angle, 0.0)
        self._command_joints(q)

    def reset_home(self) -> None:
        self._set_joints(self.q_home)
        self._reset_jaws_open()

    def _track(self, targets: np.ndarray, stop: StopCondition | None) -> bool:
        for q in targets:
            self._command_joints(q)
            self.sim.step()
            if stop is not None and stop():
                return False
        for _ in range(self.MAX_SETTLE_STEPS):
            if np.max(np.abs(self.joint_positions() - targets[-1])) < self.SETTLE_TOLERANCE:
                break
            self.sim.step()
            if stop is not None and stop():
                return False
        return True

    def move_to_pregrasp(self, plan: GraspPlan) -> None:
        self._set_joints(plan.pregrasp_joints)

    def follow(self, plan: GraspPlan, phase: str, stop: StopCondition | None = None) -> bool:
        return self._track(plan.descend_joints if phase == "descend" else plan.lift_joints, stop)


#: The robots by name, each made in a simulation.
ROBOTS: dict[str, Callable[[Simulation], Robot]] = {"gripper": FreeGripper, "ur10": UR10}
