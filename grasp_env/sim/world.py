"""A thin wrapper over one pybullet client: the world (table), stepping, rendering and contact queries.

Each env owns one :class:`Simulation`, hence one :class:`~grasp_env.sim.bullet.OwnedClient` (a ``BulletClient``
that cannot be shared by copying): several envs in a process are independent. The world is built once; robots and
objects are added by their own layers.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import functools
import os
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any, Literal, overload

import numpy as np

from grasp_env.sim.bullet import OwnedClient, pybullet
from grasp_env.sim.camera import Camera
from grasp_env.validate import check_choice

#: Simulation time step (s) and solver iterations: 240 Hz is pybullet's tuned default.
TIME_STEP = 1.0 / 240.0
SOLVER_ITERATIONS = 50
GRAVITY = -9.81

#: At rest: no component of a body's linear (m/s) or angular (rad/s) velocity above these.
REST_SPEED = 1e-3
REST_ANGULAR_SPEED = 2e-2

#: The table: its top surface is the world plane z = 0.
TABLE_HALF_EXTENTS = (0.75, 0.55, 0.025)
TABLE_CENTRE_XY = (0.45, 0.0)
TABLE_FRICTION = 0.6
TABLE_COLOUR = (0.78, 0.68, 0.52, 1.0)

#: TinyRenderer's own light when none is given (z up): a light once given stays with the client, so a renderer
#: that was given one gets these back explicitly to render as before.
DEFAULT_LIGHT = {"lightDirection": [-50.0, 30.0, 100.0], "lightColor": [1.0, 1.0, 1.0]}

RENDERERS = {"tiny": pybullet.ER_TINY_RENDERER, "opengl": pybullet.ER_BULLET_HARDWARE_OPENGL}
#: Where each renderer samples a pixel relative to its centre (u, v in pixels): TinyRenderer rasterises
#: at integer coordinates of a bottom-up frame; OpenGL at pixel centres (measured in tests/test_camera.py).
SAMPLE_OFFSETS = {"tiny": (-0.5, 0.5), "opengl": (0.0, 0.0)}


@dataclass(frozen=True)
class Settling:
    """How a body settled: physics steps taken, and whether it came to rest within them."""

    steps: int
    at_rest: bool


def asset_path(name: str) -> Path:
    """The path of a URDF/OBJ file shipped in ``grasp_env/assets``."""
    return Path(str(resources.files("grasp_env") / "assets" / name))


class DisplayUnavailableError(RuntimeError):
    """The pybullet GUI (``render_mode="human"``) was asked for where no display can be opened."""


_HEADLESS_ADVICE = (
    "use render_mode='rgb_array' (one frame per render()) or 'rgb_array_list' (the frames of "
    "the motion), which render off screen, or run under a display (e.g. xvfb-run python ...)"
)


def check_gui_display() -> None:
    """Raises :class:`DisplayUnavailableError` where pybullet's GUI cannot open a window.

    On Linux the GUI needs an X display: pybullet ends the whole process (exit status 1, "cannot connect to
    X server") when it cannot open one, so it is tried here first, with Xlib, from Python.
    """
    if not sys.platform.startswith("linux"):
        return
    display = os.environ.get("DISPLAY", "")
    if not display:
        raise DisplayUnavailableError(
            f"render_mode='human' opens the pybullet GUI, which needs an X display, "
            f"but DISPLAY is not set on this machine: {_HEADLESS_ADVICE}"
        )
    library = ctypes.util.find_library("X11")
    if library is None:
        raise DisplayUnavailableError(
            f"render_mode='human' opens the pybullet GUI, which needs libX11, and "
            f"libX11 is not installed: {_HEADLESS_ADVICE}"
        )
    xlib = ctypes.CDLL(library)
    xlib.XOpenDisplay.restype = ctypes.c_void_p
    xlib.XOpenDisplay.argtypes = [ctypes.c_char_p]
    xlib.XCloseDisplay.argtypes = [ctypes.c_void_p]
    handle = xlib.XOpenDisplay(display.encode())
    if not handle:
        raise DisplayUnavailableError(
            f"render_mode='human' opens the pybullet GUI, but the X display "
            f"DISPLAY={display!r} cannot be opened: {_HEADLESS_ADVICE}"
        )
    xlib.XCloseDisplay(handle)


class Simulation:
    """One physics world: a table at z = 0, gravity, a fixed time step, sleeping disabled.

    :param gui: open the pybullet GUI (``render_mode="human"``) instead of a headless DIRECT client; where
        no display can be opened this raises :class:`DisplayUnavailableError` before connecting.
    :param renderer: ``"tiny"`` (CPU TinyRenderer, deterministic, the default) or ``"opengl"``.
    :param maximal_coordinates: make the table (and, through :attr:`maximal_coordinates`, the bodies its users add)
        a maximal-coordinate rigid body rather than a multibody: the world where clutter is made
        (:class:`grasp_env.envs.scenes.SceneWorld`), never one where a grasp runs.

    ``after_step``, when set, is called after every physics step (the env records video frames with it).
    """

    def __init__(self, gui: bool = False, renderer: str = "tiny", maximal_coordinates: bool = False) -> None:
        check_choice("renderer", renderer, sorted(RENDERERS))
        if gui:
            check_gui_display()
        self.renderer = renderer
        self.maximal_coordinates = bool(maximal_coordinates)
        self._client: OwnedClient | None = OwnedClient(pybullet.GUI if gui else pybullet.DIRECT)
        self.client.setPhysicsEngineParameter(
            fixedTimeStep=TIME_STEP,
            numSolverIterations=SOLVER_ITERATIONS,
            deterministicOverlappingPairs=1,
        )
        self.client.setGravity(0.0, 0.0, GRAVITY)
        self._step_simulation = self.direct("stepSimulation")
        self._contact_points = self.direct("getContactPoints")
        self._base_velocity = self.direct("getBaseVelocity")
        self._base_pose = self.direct("getBasePositionAndOrientation")
        self._joint_states = self.direct("getJointStates")
        self._link_state = self.direct("getLinkState")
        self._num_joints = self.direct("getNumJoints")
        self._set_collision_filter = self.direct("setCollisionFilterGroupMask")
        self._reset_base_pose = self.direct("resetBasePositionAndOrientation")
        self._reset_base_velocity = self.direct("resetBaseVelocity")
        self.time_step = TIME_STEP
        self.table = self._create_table()
        self.steps_taken = 0
        self.physics_seconds = 0.0  # wall time spent inside stepSimulation (for benchmarks)
        self.after_step: Callable[[], None] | None = None

    @property
    def client(self) -> OwnedClient:
        """This simulation's pybullet client; a RuntimeError once :meth:`close` has disconnected it."""
        if self._client is None:
            raise RuntimeError("this Simulation is closed: its pybullet client was disconnected")
        return self._client

    def direct(self, name: str) -> Callable[..., Any]:
        """The pybullet function ``name`` bound to this simulation's client, for calls made every step:
        ``self.client.<name>`` builds a new partial on every call, which costs as much as a short query."""
        return functools.partial(getattr(pybullet, name), physicsClientId=self.client.client_id)

    def _create_table(self) -> int:
        client = self.client
        half = TABLE_HALF_EXTENTS
        collision = client.createCollisionShape(pybullet.GEOM_BOX, halfExtents=half)
        visual = client.createVisualShape(pybullet.GEOM_BOX, halfExtents=half, rgbaColor=TABLE_COLOUR)
        table = client.createMultiBody(
            baseMass=0.0,
            baseCollisionShapeIndex=collision,
            baseVisualShapeIndex=visual,
            basePosition=(TABLE_CENTRE_XY[0], TABLE_CENTRE_XY[1], -half[2]),
            **({"useMaximalCoordinates": True} if self.maximal_coordinates else {}),
        )
        client.changeDynamics(
            table, -1, lateralFriction=TABLE_FRICTION, activationState=pybullet.ACTIVATION_STATE_DISABLE_SLEEPING
        )
        return table

    def step(self, count: int = 1) -> None:
        """Advances the physics by ``count`` fixed time steps, calling ``after_step`` after each when set."""
        step_simulation = self._step_simulation
        if self.after_step is None:
            start = time.perf_counter()
            for _ in range(count):
                step_simulation()
            self.physics_seconds += time.perf_counter() - start
            self.steps_taken += count
            return
        for _ in range(count):
            start = time.perf_counter()
            step_simulation()
            self.physics_seconds += time.perf_counter() - start
            self.steps_taken += 1
            self.after_step()

    def contact_points(self, body_a: int, body_b: int = -1, link_a: int = -2) -> tuple:
        """pybullet's contact points of ``body_a`` (with ``body_b`` and/or of ``link_a`` only, if given)."""
        return self._contact_points(bodyA=body_a, bodyB=body_b, linkIndexA=link_a)

    def base_velocity(self, body: int) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """Linear (m/s) and angular (rad/s) velocity of ``body``'s base."""
        return self._base_velocity(body)

    def base_pose(self, body: int) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """Position and quaternion (x, y, z, w) of ``body``'s base (its centre of mass frame)."""
        return self._base_pose(body)

    def joint_states(self, body: int, joints: Sequence[int]) -> tuple:
        """pybullet's joint states (position, velocity, reaction, motor torque) of ``joints``."""
        return self._joint_states(body, joints)

    def link_world_pose(self, body: int, link: int) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """World position and quaternion of a link's frame (forward kinematics of the current state)."""
        state = self._link_state(body, link, computeForwardKinematics=True)
        return state[4], state[5]

    def at_rest(self, body: int, linear_speed: float, angular_speed: float) -> bool:
        """True when no component of ``body``'s linear (m/s) or angular (rad/s) velocity exceeds the limits."""
        linear, angular = self._base_velocity(body)
        return max(map(abs, linear)) < linear_speed and max(map(abs, angular)) < angular_speed

    def settle(
        self,
        body: int | Sequence[int],
        max_steps: int,
        still_steps: int,
        give_up: Callable[[], bool] | None = None,
        give_up_every: int = 8,
    ) -> Settling:
        """Steps until ``body`` (or every body of a sequence) has been at rest (``REST_SPEED``,
        ``REST_ANGULAR_SPEED``) for ``still_steps`` consecutive steps, or ``max_steps`` steps have passed.

        ``give_up``, when given, is asked every ``give_up_every`` steps (while not at rest) whether settling is
        hopeless; once it says True, settling stops there, not at rest (``Settling(steps taken, False)``)."""
        bodies = [int(body)] if isinstance(body, (int, np.integer)) else list(body)
        still = 0
        for step in range(1, max_steps + 1):
            self.step()
            at_rest = all(self.at_rest(one, REST_SPEED, REST_ANGULAR_SPEED) for one in bodies)
            still = still + 1 if at_rest else 0
            if still >= still_steps:
                return Settling(step, True)
            if give_up is not None and not at_rest and step % give_up_every == 0 and give_up():
                return Settling(step, False)
        return Settling(max_steps, False)

    @overload
    def render(
        self, camera: Camera, segmentation: Literal[True] = True, light: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]: ...
    @overload
    def render(
        self, camera: Camera, segmentation: bool, light: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]: ...
    def render(
        self, camera: Camera, segmentation: bool = True, light: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """Renders ``camera``: RGB (H, W, 3) uint8, metric depth (H, W) float32, segmentation ids or None.
        ``light``: ``getCameraImage``'s light arguments (``lightDirection``, ``lightColor``), None: its default."""
        intr = camera.intrinsics
        flags = 0 if segmentation else pybullet.ER_NO_SEGMENTATION_MASK
        _, _, rgba, z_buffer, seg = self.client.getCameraImage(
            intr.width,
            intr.height,
            viewMatrix=camera.view_matrix(),
            projectionMatrix=intr.projection_matrix(SAMPLE_OFFSETS[self.renderer]),
            renderer=RENDERERS[self.renderer],
            flags=flags,
            **(light or {}),
        )
        rgb = np.asarray(rgba, dtype=np.uint8).reshape(intr.height, intr.width, 4)[..., :3].copy()
        depth = intr.depth_buffer_to_metres(np.asarray(z_buffer).reshape(intr.height, intr.width))
        seg_ids = np.asarray(seg, dtype=np.int32).reshape(intr.height, intr.width) if segmentation else None
        return rgb, depth, seg_ids

    def set_collision_filter(self, body: int, group: int, mask: int) -> None:
        """Sets the collision filter group and mask of every link of ``body`` (0, 0: out of collision)."""
        for link in range(-1, self._num_joints(body)):
            self._set_collision_filter(body, link, group, mask)

    def reset_base(self, body: int, position: Sequence[float], orientation: Sequence[float]) -> None:
        """Puts ``body``'s base (its centre of mass frame) at the pose, at rest."""
        self._reset_base_pose(body, position, orientation)
        self._reset_base_velocity(body, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))

    def in_contact(self, body_a: int, body_b: int, link_a: int | None = None) -> bool:
        """True when the two bodies (optionally one link of ``body_a``) touch."""
        return len(self.contact_points(body_a, body_b, -2 if link_a is None else link_a)) > 0

    def distance_to_table(self, body: int, max_distance: float = 10.0) -> float:
        """The signed distance (m) between ``body``'s collision shapes and the table: positive while apart,
        negative by the penetration depth; ``inf`` when farther than ``max_distance``."""
        points = self.client.getClosestPoints(body, self.table, max_distance)
        return min((float(point[8]) for point in points), default=float("inf"))

    def kinematic_state(self) -> list[dict[str, Any]]:
        """Every body's base pose and velocity and its joints' positions and velocities, in body order."""
        client = self.client
        state = []
        for body in self._body_ids():
            joints = client.getJointStates(body, list(range(client.getNumJoints(body)))) or []
            state.append(
                {
                    "base": client.getBasePositionAndOrientation(body),
                    "velocity": client.getBaseVelocity(body),
                    "joints": [joint[:2] for joint in joints],
                }
            )
        return state

    def restore_kinematic_state(self, state: list[dict[str, Any]]) -> None:
        """Puts every body back where :meth:`kinematic_state` found it (the same bodies, in the same order)."""
        client = self.client
        bodies = self._body_ids()
        if len(state) != len(bodies):
            raise ValueError(f"the state holds {len(state)} bodies, this world {len(bodies)}")
        for body, entry in zip(bodies, state):
            client.resetBasePositionAndOrientation(body, *entry["base"])
            client.resetBaseVelocity(body, *entry["velocity"])
            for joint, (position, velocity) in enumerate(entry["joints"]):
                client.resetJointState(body, joint, position, velocity)

    def _body_ids(self) -> list[int]:
        return [self.client.getBodyUniqueId(index) for index in range(self.client.getNumBodies())]

    def close(self) -> None:
        """Disconnects the client; safe to call twice."""
        if self._client is not None:
            try:
                self._client.disconnect()
            except pybullet.error:
                pass
            self._client = None
