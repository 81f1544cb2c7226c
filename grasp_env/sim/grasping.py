"""Executes one grasp trial and judges it: descend, close, lift, hold; success and the failure reason.

Success: the object rises at least ``SUCCESS_LIFT`` (m) above its resting height and both fingers still touch it
after a ``HOLD_TIME`` (s) hold, which ends early once the object has been at rest in the jaws for
``HOLD_STILL_STEPS``. Among several objects the grasped one is between both jaws once they closed; lifting two or
more is the failure ``"multiple_objects"``. Rationale and validation: docs/design/grasping.md.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from grasp_env.conventions import pixel_index
from grasp_env.sim.camera import Camera
from grasp_env.sim.gripper import GRASP_DEPTH, MIN_FINGERTIP_HEIGHT
from grasp_env.sim.robots import JAWS_MOVING_SPEED, GraspPlan, GraspPlanner, Robot, top_down_tcp_pose
from grasp_env.sim.transforms import quaternion_to_matrix
from grasp_env.sim.world import REST_ANGULAR_SPEED, REST_SPEED, Simulation

SUCCESS_LIFT = 0.10  # m
HOLD_TIME = 0.5  # s
EMPTY_HEIGHT = 0.005  # a surface point lower than this above the table is the table itself
BLOCKED_FORCE = 10.0  # N: a descent pushing harder than this on the object stops where it is
CLOSE_TIMEOUT = 0.5  # s
CLOSED_OPENING = 0.002  # m: jaws closer than this hold nothing
GRIP_NORMAL_COSINE = 0.5  # a pad grips when its contact normal lies within 60 degrees of the closing axis
CHECK_EVERY = 8  # steps between checks for a dropped object during lift and hold
HOLD_STILL_STEPS = (
    24  # steps at rest in the jaws (grasp_env.sim.world.REST_SPEED, REST_ANGULAR_SPEED) that end the hold
)


@dataclass
class GraspOutcome:
    """The result of one trial. ``grasped`` and ``lifted`` are positions in the ``bodies`` the grasp was given."""

    success: bool
    failure_reason: str
    grasp_pose: np.ndarray  # (4, 4) TCP pose of the grasp in the world
    lift_height: float  # the grasped object's rise above its resting height at the end (m; with none, the largest)
    sim_steps: int
    grasped: int | None = None  # the object between both jaws once they closed
    lifted: tuple[int, ...] = ()  # the objects raised by at least SUCCESS_LIFT at the end


def grasp_pose_from_pixel(
    camera: Camera, depth: np.ndarray, pixel: np.ndarray, theta: float
) -> tuple[np.ndarray, bool]:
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
        contacts = self.sim.contact_points(self.robot.body, body)
        if not contacts:
            return False
        closing_axis = quaternion_to_matrix(self.sim.link_world_pose(self.robot.body, self.robot.tcp_link)[1])[:, 0]
        gripping = {c[3] for c in contacts if abs(float(np.dot(c[7], closing_axis))) > GRIP_NORMAL_COSINE}
        return all(link in gripping for link in self.robot.finger_links)

    def _descent_blocked(self, bodies: frozenset[int]) -> tuple[bool, bool]:
        """(stop, collided): whether the descent must stop, and whether because the robot touches the
        table (else the robot pushes on the objects with more than ``BLOCKED_FORCE`` in all)."""
        force = 0.0
        for contact in self.sim.contact_points(self.robot.body):  # one query for the table and the objects
            if contact[2] == self.sim.table:
                return True, True
            if contact[2] in bodies:
                force += contact[9]
        return force > BLOCKED_FORCE, False

    def _descend(self, plan: GraspPlan, objects: frozenset[int]) -> tuple[GraspPlan | None, str]:
        """Follow ``plan``'s descent. Returns the plan to lift with and ``""``, or None and the failure: the
        robot touched the table (``"table_collision"``), or it was stopped by the ``objects`` (a force-limited
        descent: it halts there) and no lift from where it stopped is reachable (``"unreachable"``)."""
        collided = False

        def stop_descent() -> bool:
            nonlocal collided
            stop, collided = self._descent_blocked(objects)
            return stop

        if self.robot.follow(plan, "descend", stop_descent):
            return plan, ""
        if collided:
            return None, "table_collision"
        # Blocked by an object: stop there (a force-limited descent) and lift from there.
        self.robot.halt()
        lift_plan = self.planner.lift_from(plan, self.robot.tcp_pose())
        if lift_plan is None:
            return None, "unreachable"
        return lift_plan, ""

    def _close_jaws(self) -> None:
        """Close the jaws and step until they are shut, or stop moving after the first 10 steps, or
        ``CLOSE_TIMEOUT`` has passed."""
        self.robot.command_jaws(open_jaws=False)
        close_steps = int(CLOSE_TIMEOUT / self.sim.time_step)
        for step in range(close_steps):
            self.sim.step()
            opening, finger_speed = self.robot.jaw_state()
            if opening < CLOSED_OPENING or (step > 10 and finger_speed <= JAWS_MOVING_SPEED):
                break

    def _lift_and_hold(self, plan: GraspPlan, body: int) -> None:
        """Follow ``plan``'s lift, checking every ``CHECK_EVERY`` steps that ``body`` is still held; if it
        is at the top, hold it there for ``HOLD_TIME``, ending early when it is dropped or has been at rest
        in the jaws for ``HOLD_STILL_STEPS``."""
        steps = 0
        still_steps = 0

        def dropped() -> bool:
            nonlocal steps
            steps += 1
            return steps % CHECK_EVERY == 0 and not self._held(body)

        def dropped_or_still() -> bool:
            nonlocal still_steps
            if dropped():
                return True
            at_rest = self.sim.at_rest(body, REST_SPEED, REST_ANGULAR_SPEED)
            still_steps = still_steps + 1 if at_rest else 0
            return still_steps >= HOLD_STILL_STEPS

        if self.robot.follow(plan, "lift", dropped):
            self.robot.hold(round(HOLD_TIME / self.sim.time_step), dropped_or_still)

    def execute(self, grasp_tcp: np.ndarray, bodies: Sequence[int], resting_heights: Sequence[float]) -> GraspOutcome:
        """One grasp at the TCP pose ``grasp_tcp`` among the objects ``bodies`` (their base z at rest in
        ``resting_heights``). A success lifts exactly one object and holds it; two or more objects lifted
        at once are the failure ``"multiple_objects"``."""
        start_steps = self.sim.steps_taken
        client = self.sim.client
        grasped: int | None = None

        def rises() -> list[float]:
            return [
                float(client.getBasePositionAndOrientation(body)[0][2] - rest)
                for body, rest in zip(bodies, resting_heights)
            ]

        def outcome(success: bool, reason: str, lift: list[float] | None = None) -> GraspOutcome:
            lift = rises() if lift is None else lift
            lifted = tuple(i for i, rise in enumerate(lift) if rise >= SUCCESS_LIFT)
            height = lift[grasped] if grasped is not None else max(lift)
            return GraspOutcome(success, reason, grasp_tcp, height, self.sim.steps_taken - start_steps, grasped, lifted)

        plan = self.planner.plan(grasp_tcp)
        if plan is None:
            return outcome(False, "unreachable")
        self.robot.move_to_pregrasp(plan)
        if self._touches_table():
            return outcome(False, "table_collision")
        lift_plan, failure = self._descend(plan, frozenset(bodies))
        if lift_plan is None:
            return outcome(False, failure)
        self._close_jaws()
        if self.robot.jaw_opening() < CLOSED_OPENING:
            return outcome(False, "missed")
        grasped = next((i for i, body in enumerate(bodies) if self._held(body)), None)
        if grasped is None:
            return outcome(False, "missed")
        body = bodies[grasped]
        self._lift_and_hold(lift_plan, body)
        lift = rises()
        if sum(rise >= SUCCESS_LIFT for rise in lift) >= 2:
            return outcome(False, "multiple_objects", lift)
        if lift[grasped] >= SUCCESS_LIFT and self._held(body):
            return outcome(True, "none", lift)
        return outcome(False, "slipped", lift)
