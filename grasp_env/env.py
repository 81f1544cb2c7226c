"""GraspTuple-v0: one grasp trial per episode, from an eye-in-hand RGBD image, with a UR-10 and a jaw gripper."""

from __future__ import annotations

from typing import Any, Sequence

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from grasp_env.camera import Camera, CameraIntrinsics
from grasp_env.conventions import action_to_pixel, encode_depth, pixel_index, pixel_to_action
from grasp_env.grasping import GraspExecutor, grasp_pose_from_pixel
from grasp_env.objects import create_object_body, get_object_pose, reset_object_pose, resolve_objects
from grasp_env.robots import ROBOTS, WORKSPACE_CENTRE, GraspPlanner, home_camera
from grasp_env.sim import Simulation
from grasp_env.transforms import matrix_to_pose

#: Objects are dropped uniformly in this square (half side, m) around the camera's view centre.
PLACEMENT_HALF_SIDE = 0.08
SETTLE_MAX_STEPS = 240
#: Objects not in the scene wait out of collision far from the table, along x from here (m).
PARKING_X = 100.0
#: pybullet's default collision filter for dynamic bodies: group 1, colliding with everything.
COLLISION_GROUP, COLLISION_MASK = 1, -1
SETTLE_SPEED = 1e-3  # m/s and rad/s below which an object counts as at rest
SCENE_KEYS = ("object", "position", "orientation")


class GraspTupleEnv(gym.Env):
    """
    ## Description
    A table with one object on it, a UR-10 arm carrying a parallel two-jaw gripper (85 mm stroke,
    40 N per finger) and an RGBD camera on the gripper. At the start of an episode the robot is at its
    home pose, looking straight down at the table; the observation is the camera's image. The action
    is a grasp tuple ``[x, y, theta]`` in the image plane (the paper's Grasping Tuple): the env
    deprojects the pixel with its depth into the world, plans a joint-space path for the arm (IK to a
    pre-grasp 10 cm above the grasp point, a straight descent, closing, a straight 15 cm lift, a
    0.5 s hold) and executes it in pybullet. One grasp trial per episode.

    ## Action Space
    ``Box(-1, 1, (3,), float32)``: ``u = (x + 1) / 2 * W`` and ``v = (y + 1) / 2 * H`` are the grasp
    point in continuous pixel coordinates (pixel (row i, col j) covers ``[j, j+1) x [i, i+1)``), and
    ``theta = pi * t`` is the image-plane angle of the jaw-closing axis from +u towards +v, in
    (-pi, pi] (-1 and 1 give the same grasp). Values outside [-1, 1], non-finite values or a wrong shape
    raise a ValueError: the env never clips. :func:`grasp_env.conventions.action_to_pixel` and
    :func:`~grasp_env.conventions.pixel_to_action`, and :meth:`action_to_world_pose` convert between pixels, actions and poses.

    ## Observation Space
    ``observation_mode="uint8"`` (default): ``Box(0, 255, (H, W, 4), uint8)``, channels R, G, B, D where
    ``D = round(255 * (depth - 0.25) / (0.60 - 0.25))`` (clipped) encodes the metric depth along the
    optical axis; :func:`decode_depth` inverts it to within 1.4 mm. The exact metric depth (float32,
    metres) is in ``info["depth"]`` of every reset. ``observation_mode="float32"``:
    ``Box(0, inf, (H, W, 4), float32)`` with RGB in [0, 1] and the exact metric depth in metres.
    With ``depth_noise > 0`` the depth the agent sees (and the env deprojects) carries Gaussian noise of
    that standard deviation (m), as the paper's Fig. 4; ``info["depth"]`` then holds the noisy depth too.

    ## Rewards
    1.0 if the grasp succeeds, else 0.0. Success: the object's rise above its resting height is at least
    0.10 m and both fingers still touch it after a hold of 0.5 s of simulated time at the lifted pose.

    ## Starting State
    One object (drawn uniformly from ``objects`` with ``self.np_random``) is dropped at a uniformly random
    position within 8 cm of the view centre, with a uniformly random yaw, and left to settle; the robot
    is at home with its jaws open.

    ## Episode End
    Every episode is a single grasp trial: ``step`` returns ``terminated=True``, ``truncated=False``, and
    as the terminal observation a copy of the image the grasp was chosen on.
    ``info``: ``is_success``, ``object``, ``grasp_pose`` (TCP position and quaternion xyzw in the world,
    (7,)), ``pixel``, ``theta``, ``lift_height`` (m), ``failure_reason`` (one of
    :data:`grasp_env.grasping.FAILURE_REASONS`) and ``sim_steps``.

    ## Scene replay
    ``reset``'s info holds ``scene``: a JSON-serialisable dict ``{"object": name, "position": [x, y, z],
    "orientation": [qx, qy, qz, qw]}``, the settled pose of the object's base (its centre of mass frame,
    as pybullet reports it). ``reset(options={"scene": scene})`` restores exactly that scene (no new
    settling), so several grasps can be tried on identical scenes; results are bit-identical.

    ## Arguments
    - ``objects``: an object name, a set name (``"simple"``, ``"complex"``, ``"all"``), a path to a
      ``.urdf``/``.obj`` file, or a list of those (see :func:`grasp_env.objects.resolve_objects`).
    - ``robot``: ``"ur10"`` (the arm, default) or ``"gripper"`` (a free-floating copy of the same gripper
      and camera for fast data collection; the same planner decides reachability).
    - ``image_size``: ``int`` or ``(height, width)``, default 128.
    - ``observation_mode``: ``"uint8"`` or ``"float32"``.
    - ``depth_noise``: standard deviation (m) of the depth noise, default 0 (off).
    - ``render_mode``: ``None``, ``"rgb_array"`` (a third-person view) or ``"human"`` (the pybullet GUI).
    - ``renderer``: ``"tiny"`` (CPU, deterministic, default) or ``"opengl"``.
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 4}

    def __init__(
        self,
        objects: str | Sequence[Any] = "all",
        robot: str = "ur10",
        image_size: int | tuple[int, int] = 128,
        observation_mode: str = "uint8",
        depth_noise: float = 0.0,
        render_mode: str | None = None,
        renderer: str = "tiny",
    ) -> None:
        if robot not in ROBOTS:
            raise ValueError(f"robot must be one of {sorted(ROBOTS)}, got {robot!r}")
        if observation_mode not in ("uint8", "float32"):
            raise ValueError(f"observation_mode must be 'uint8' or 'float32', got {observation_mode!r}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or one of {self.metadata['render_modes']}, got {render_mode!r}")
        if not np.isfinite(depth_noise) or depth_noise < 0:
            raise ValueError(f"depth_noise must be a finite standard deviation >= 0 (m), got {depth_noise!r}")
        height, width = (image_size, image_size) if np.isscalar(image_size) else tuple(image_size)
        if int(height) != height or int(width) != width or height < 8 or width < 8:
            raise ValueError(f"image_size must be an int or (height, width) of ints >= 8, got {image_size!r}")
        self.height, self.width = int(height), int(width)
        self.objects = resolve_objects(objects)
        self.object_names = [spec.name for spec in self.objects]
        if len(set(self.object_names)) != len(self.object_names):
            raise ValueError(f"object names must be unique, got {self.object_names}")
        self.robot_name = robot
        self.observation_mode = observation_mode
        self.depth_noise = float(depth_noise)
        self.render_mode = render_mode
        self.renderer = renderer

        self.sim = Simulation(gui=render_mode == "human", renderer=renderer)
        self.robot = ROBOTS[robot](self.sim)
        self.planner = GraspPlanner(self.sim.time_step)
        self.executor = GraspExecutor(self.sim, self.robot, self.planner)
        self.camera: Camera = home_camera(self.width, self.height)

        self.action_space = spaces.Box(-1.0, 1.0, shape=(3,), dtype=np.float32)
        shape = (self.height, self.width, 4)
        if observation_mode == "uint8":
            self.observation_space = spaces.Box(0, 255, shape=shape, dtype=np.uint8)
        else:
            self.observation_space = spaces.Box(0.0, np.inf, shape=shape, dtype=np.float32)

        self._body: int | None = None
        self._bodies: dict[str, int] = {}
        self._scene: dict | None = None
        self._resting_height = 0.0
        self._depth: np.ndarray | None = None
        self._awaiting_step = False
        self._closed = False

    # -- the Gymnasium API -------------------------------------------------------------------------

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[np.ndarray, dict]:
        self._check_open()
        super().reset(seed=seed)
        options = options or {}
        unknown = set(options) - {"scene"}
        if unknown:
            raise ValueError(f"unknown reset options {sorted(unknown)}; the only option is 'scene'")
        scene = self._validated_scene(options["scene"]) if "scene" in options else self._sample_scene()
        self._place_scene(scene)
        rgb, depth, segmentation = self.sim.render(self.camera)
        if self.depth_noise > 0:
            depth = (depth + self.np_random.normal(0.0, self.depth_noise, depth.shape)).astype(np.float32)
        self._depth = depth
        self._awaiting_step = True
        info = {
            "scene": scene,
            "object": scene["object"],
            "depth": depth,
            "mask": (segmentation == self._body).astype(np.uint8),
            "intrinsics": self.camera.intrinsics.matrix,
            "extrinsics": self.camera.pose.copy(),
            "object_pose": self.object_frame_pose(),
        }
        return self._observation(rgb, depth), info

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
        self._check_open()
        if not self._awaiting_step:
            raise RuntimeError("step() called without a scene: call reset() first (one grasp per episode)")
        action = self._validated_action(action)
        pixel, theta = action_to_pixel(action, self.width, self.height)
        grasp_tcp, on_object = grasp_pose_from_pixel(self.camera, self._depth, pixel, theta)
        if on_object:
            outcome = self.executor.execute(grasp_tcp, self._body, self._resting_height)
            success, reason, lift, steps = outcome.success, outcome.failure_reason, outcome.lift_height, outcome.sim_steps
        else:
            success, reason, lift, steps = False, "nothing_under_pixel", 0.0, 0
        self._awaiting_step = False
        position, orientation = matrix_to_pose(grasp_tcp)
        info = {
            "is_success": bool(success),
            "object": self._scene["object"],
            "grasp_pose": np.concatenate([position, orientation]),
            "pixel": pixel.astype(np.float32),
            "theta": np.float32(theta),
            "lift_height": float(lift),
            "failure_reason": reason,
            "sim_steps": int(steps),
        }
        # The episode ends with the trial: the terminal observation is (a copy of) the image the grasp
        # was chosen on, which spares a render per trial.
        return self._last_observation.copy(), float(success), True, False, info

    def render(self) -> np.ndarray | None:
        self._check_open()
        if self.render_mode != "rgb_array":
            return None
        return self.sim.render(_third_person_camera(), segmentation=False)[0]

    def close(self) -> None:
        if not self._closed:
            self.sim.close()
            self._closed = True

    # -- helpers -----------------------------------------------------------------------------------

    def action_to_world_pose(self, action: np.ndarray, depth: np.ndarray | None = None) -> np.ndarray:
        """The TCP pose (4 x 4, world) the env would grasp at for ``action`` on the current (or given) depth."""
        self._check_open()
        action = self._validated_action(action)
        pixel, theta = action_to_pixel(action, self.width, self.height)
        depth = self._depth if depth is None else depth
        if depth is None:
            raise RuntimeError("no depth image yet: call reset() first or pass depth")
        return grasp_pose_from_pixel(self.camera, depth, pixel, theta)[0]

    def world_to_action(self, point: np.ndarray, closing_direction: np.ndarray) -> np.ndarray:
        """The action whose pixel is the projection of the world ``point``, with the jaws closing along
        the world ``closing_direction``."""
        pixel, _ = self.camera.world_to_pixel(np.asarray(point, dtype=np.float64))
        theta = self.camera.world_direction_to_image_angle(closing_direction)
        return pixel_to_action(pixel, theta, self.width, self.height)

    def action_for_grasp_at(self, xy: np.ndarray, closing_direction: np.ndarray) -> np.ndarray:
        """The action that grasps the current scene at the world table position ``xy``: the pixel whose
        deprojected surface point lies above ``xy`` (found on the current depth image)."""
        self._check_open()
        if self._depth is None:
            raise RuntimeError("no depth image yet: call reset() first")
        point = np.array([xy[0], xy[1], 0.0])
        for _ in range(4):  # the camera sees a taller surface at a slightly different pixel: iterate
            pixel, _ = self.camera.world_to_pixel(point)
            row, col = pixel_index(pixel, self.width, self.height)
            point[2] = self.camera.pixel_to_world(pixel, float(self._depth[row, col]))[2]
        return self.world_to_action(point, closing_direction)

    def object_frame_pose(self) -> np.ndarray:
        """The current object's frame pose (x, y, z, qx, qy, qz, qw) in the world (its own frame, not its COM)."""
        position, orientation = get_object_pose(self.sim.client, self._body, self._spec(self._scene["object"]))
        return np.concatenate([position, orientation])

    @property
    def object_body(self) -> int | None:
        """The pybullet body id of the current object (for tests and tools)."""
        return self._body

    def _check_open(self) -> None:
        if self._closed:
            raise RuntimeError("this GraspTupleEnv is closed; make a new one")

    def _validated_action(self, action: Any) -> np.ndarray:
        array = np.asarray(action, dtype=np.float64)
        if array.shape != (3,):
            raise ValueError(f"action must have shape (3,) = [x, y, theta], got shape {array.shape}")
        if not np.all(np.isfinite(array)):
            raise ValueError(f"action must be finite, got {array.tolist()}")
        if np.any(np.abs(array) > 1.0):
            raise ValueError(f"action must lie in [-1, 1]^3 (x, y in the image, theta / pi), got {array.tolist()}")
        return array

    def _validated_scene(self, scene: Any) -> dict:
        if not isinstance(scene, dict) or set(scene) != set(SCENE_KEYS):
            raise ValueError(f"a scene must be a dict with keys {list(SCENE_KEYS)}, got {scene!r}")
        if scene["object"] not in self.object_names:
            raise ValueError(f"scene object {scene['object']!r} is not among this env's objects {self.object_names}")
        position = np.asarray(scene["position"], dtype=np.float64)
        orientation = np.asarray(scene["orientation"], dtype=np.float64)
        if position.shape != (3,) or orientation.shape != (4,) or not np.all(np.isfinite(np.r_[position, orientation])):
            raise ValueError(f"scene position must be 3 finite numbers and orientation a quaternion (4), got {scene!r}")
        return {"object": scene["object"], "position": position.tolist(), "orientation": orientation.tolist()}

    def _spec(self, name: str) -> Any:
        return self.objects[self.object_names.index(name)]

    def _sample_scene(self) -> dict:
        """Drops a random object at a random pose and lets it settle; returns its settled scene."""
        rng = self.np_random
        name = self.object_names[int(rng.integers(len(self.objects)))]
        position = np.array([*(WORKSPACE_CENTRE + rng.uniform(-PLACEMENT_HALF_SIDE, PLACEMENT_HALF_SIDE, 2)), 0.001])
        yaw = float(rng.uniform(-np.pi, np.pi))
        self.robot.reset_home()
        body = self._activate(name)
        client = self.sim.client
        reset_object_pose(client, body, self._spec(name), position, yaw)
        for step in range(SETTLE_MAX_STEPS):
            self.sim.step()
            linear, angular = client.getBaseVelocity(body)
            if step > 10 and max(np.abs(linear).max(), np.abs(angular).max()) < SETTLE_SPEED:
                break
        com_position, com_orientation = client.getBasePositionAndOrientation(body)
        return {"object": name, "position": list(com_position), "orientation": list(com_orientation)}

    def _place_scene(self, scene: dict) -> None:
        """Puts the scene's object at its settled pose, at rest, with the robot at home.

        Every object is taken out of collision first, which drops all contacts (and their cached
        impulses) left from earlier trials: a scene then starts from the same simulator state whether
        it was just sampled or restored later, which is what makes replay bit-identical.
        """
        self.robot.reset_home()
        self._body = self._activate(scene["object"])
        self.sim.client.resetBasePositionAndOrientation(self._body, scene["position"], scene["orientation"])
        self.sim.client.resetBaseVelocity(self._body, [0, 0, 0], [0, 0, 0])
        self._scene = scene
        self._resting_height = float(scene["position"][2])

    def _activate(self, name: str) -> int:
        """Parks every object body out of collision, then returns ``name``'s body with collisions on.

        Bodies are made once per env and reused: pybullet's removeBody does not free a compound
        body's memory (about 0.5 KB per primitive each time), so re-creating them would leak.
        """
        client = self.sim.client
        for index, (other, body) in enumerate(self._bodies.items()):
            for link in range(-1, client.getNumJoints(body)):
                client.setCollisionFilterGroupMask(body, link, 0, 0)
            client.resetBasePositionAndOrientation(body, [PARKING_X + index, 0.0, 0.0], [0, 0, 0, 1])
            client.resetBaseVelocity(body, [0, 0, 0], [0, 0, 0])
        if name not in self._bodies:
            self._bodies[name] = create_object_body(client, self._spec(name), [PARKING_X - 1.0, 0.0, 0.0], 0.0)
        body = self._bodies[name]
        for link in range(-1, client.getNumJoints(body)):
            client.setCollisionFilterGroupMask(body, link, COLLISION_GROUP, COLLISION_MASK)
        self._body = body
        return body

    def _observation(self, rgb: np.ndarray, depth: np.ndarray) -> np.ndarray:
        if self.observation_mode == "uint8":
            observation = np.concatenate([rgb, encode_depth(depth)[..., None]], axis=-1)
        else:
            observation = np.concatenate([rgb.astype(np.float32) / 255.0, depth[..., None]], axis=-1)
        self._last_observation = observation
        return observation


def _third_person_camera() -> Camera:
    """A fixed side view of the robot and the table, for videos."""
    eye = np.array([1.55, -0.95, 0.85])
    target = np.array([0.55, 0.0, 0.15])
    forward = (target - eye) / np.linalg.norm(target - eye)
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    down = np.cross(forward, right)
    pose = np.eye(4)
    pose[:3, :3] = np.column_stack([right, down, forward])
    pose[:3, 3] = eye
    return Camera(CameraIntrinsics(320, 240, 50.0, 0.05, 5.0), pose)

