"""Executes one grasp trial and judges it: descend, close, lift, hold; success and the failure reason.

Success rule: the object's rise above its resting height is at least ``SUCCESS_LIFT`` (0.10 m) and
both fingers still touch it at the end of a ``HOLD_TIME`` (0.5 s) hold at the lifted pose.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from grasp_env.camera import Camera
from grasp_env.conventions import FAILURE_REASONS, pixel_index
from grasp_env.gripper import GRASP_DEPTH, MIN_FINGERTIP_HEIGHT
from grasp_env.robots import GraspPlanner, Robot, top_down_tcp_pose
from grasp_env.sim import Simulation

SUCCESS_LIFT = 0.10  # m
HOLD_TIME = 0.5  # s
EMPTY_HEIGHT = 0.005  # a surface point lower than this above the table is the table itself
BLOCKED_FORCE = 10.0  # N: a descent pushing harder than this on the object stops where it is
CLOSE_TIMEOUT = 0.5  # s
CLOSED_OPENING = 0.002  # m: jaws closer than this hold nothing
GRIP_NORMAL_COSINE = 0.5  # a pad grips when its contact normal lies within 60 degrees of the closing axis
CHECK_EVERY = 8  # steps between checks for a dropped object during lift and hold

@dataclass
class GraspOutcome:
    """The result of one trial."""

    success: bool
    failure_reason: str
    grasp_pose: np.ndarray  # (4, 4) TCP pose of the grasp in the world
    lift_height: float  # the object's rise above its resting height at the end (m)
    sim_steps: int


def grasp_pose_from_pixel(camera: Camera, depth: np.ndarray, pixel: np.ndarray, theta: float) -> tuple[np.ndarray, bool]:
    """The top-down TCP pose for the grasp tuple (pixel, theta) on a metric depth image.

    Returns the pose and whether there is an object under the pixel (a surface above the table).
    """
    row, col = pixel_index(pixel, camera.intrinsics.width, camera.intrinsics.height)
    surface = camera.pixel_to_world(pixel, float(depth[row, col]))
    tcp_height = max(surface[2] - GRASP_DEPTH, MIN_FINGERTIP_HEIGHT)
    position = np.array([surface[0], surface[1], tcp_height])
    pose = top_down_tcp_pose(position, camera.image_angle_to_world_direction(theta))
    return pose, bool(surface[2] >= EMPTY_HEIGHT)


class GraspExecutor:
    """Runs grasp trials for one robot in one simulation."""

    def __init__(self, sim: Simulation, robot: Robot, planner: GraspPlanner) -> None:
        self.sim = sim
        self.robot = robot
        self.planner = planner

    def _touches_table(self) -> bool:
        return self.sim.in_contact(self.robot.body, self.sim.table)

    def _held(self, body: int) -> bool:
        """Both finger pads press on the object from the side (not a pad resting on its top)."""
        closing_axis = self.robot.tcp_pose()[:3, 0]
        client = self.sim.client
        for link in self.robot.finger_links:
            contacts = client.getContactPoints(bodyA=self.robot.body, bodyB=body, linkIndexA=link)
            if not any(abs(float(np.dot(c[7], closing_axis))) > GRIP_NORMAL_COSINE for c in contacts):
                return False
        return True

    def execute(self, grasp_tcp: np.ndarray, body: int, resting_height: float) -> GraspOutcome:
        """One grasp of ``body`` at the TCP pose ``grasp_tcp``; ``resting_height`` is its base z at rest."""
        start_steps = self.sim.steps_taken
        client = self.sim.client

        def outcome(success: bool, reason: str) -> GraspOutcome:
            lift = float(client.getBasePositionAndOrientation(body)[0][2] - resting_height)
            return GraspOutcome(success, reason, grasp_tcp, lift, self.sim.steps_taken - start_steps)

        plan = self.planner.plan(grasp_tcp)
        if plan is None:
            return outcome(False, "unreachable")
        self.robot.move_to_pregrasp(plan)
        if self._touches_table():
            return outcome(False, "table_collision")

        collided = False

        def stop_descent() -> bool:
            nonlocal collided
            if self._touches_table():
                collided = True
                return True
            return self.sim.contact_force(self.robot.body, body) > BLOCKED_FORCE

        if not self.robot.follow(plan, "descend", stop_descent):
            if collided:
                return outcome(False, "table_collision")
            # Blocked by the object: stop there (a force-limited descent) and lift from there.
            self.robot.halt()
            plan = self.planner.lift_from(plan, self.robot.tcp_pose())
            if plan is None:
                return outcome(False, "unreachable")

        self.robot.command_jaws(open_jaws=False)
        close_steps = int(CLOSE_TIMEOUT / self.sim.time_step)
        for step in range(close_steps):
            self.sim.step()
            if self.robot.jaw_opening() < CLOSED_OPENING or (step > 10 and not self.robot.jaws_moving()):
                break
        if self.robot.jaw_opening() < CLOSED_OPENING or not self._held(body):
            return outcome(False, "missed")

        steps = 0

        def dropped() -> bool:
            nonlocal steps
            steps += 1
            return steps % CHECK_EVERY == 0 and not self._held(body)

        if self.robot.follow(plan, "lift", dropped):
            self.robot.hold(int(round(HOLD_TIME / self.sim.time_step)), dropped)
        result = outcome(False, "slipped")
        if result.lift_height >= SUCCESS_LIFT and self._held(body):
            result.success, result.failure_reason = True, "none"
        return result
