"""GraspTuple-v0: one grasp trial per episode, from an eye-in-hand RGBD image, with a UR-10 and a jaw gripper."""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Mapping
from numbers import Real
from typing import Any, Callable, Sequence

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from grasp_env.camera import Camera, CameraIntrinsics
from grasp_env.conventions import action_to_pixel, pixel_index, pixel_to_action, rgbd_observation
from grasp_env.grasping import GraspExecutor, grasp_pose_from_pixel
from grasp_env.objects import create_object_body, get_object_pose, object_key, reset_object_pose, resolve_objects
from grasp_env.objects.primitives import finite_vector
from grasp_env.robots import ROBOTS, WORKSPACE_CENTRE, GraspPlanner, home_camera
from grasp_env.sim import REST_ANGULAR_SPEED, REST_SPEED, RENDERERS, Simulation
from grasp_env.transforms import matrix_to_pose, quaternion_angle

#: Objects are dropped uniformly in this square (half side, m) around the camera's view centre.
PLACEMENT_HALF_SIDE = 0.08
#: Settling (see GraspTupleEnv._sample_scene): a falling object is a candidate for rest once it has been
#: at rest (grasp_env.sim.REST_SPEED, REST_ANGULAR_SPEED) for SETTLE_STILL_STEPS steps in a row; the
#: candidate pose is accepted once, put there afresh as a replay puts it, the object lies within REST_DRIFT
#: (m) and REST_TURN (rad) of it, at rest, after REPLAY_STILL_STEPS (0.1 s) at rest in a row or at most
#: REPLAY_CHECK_STEPS (0.2 s; a mesh placed afresh may rock a little first).
#: A drop not accepted within SETTLE_MAX_STEPS (3 s) is dropped again at a new pose, up to
#: SETTLE_MAX_DROPS drops.
SETTLE_STILL_STEPS = 8
REPLAY_STILL_STEPS = 24
REPLAY_CHECK_STEPS = 48
REST_DRIFT = 5e-4
REST_TURN = float(np.radians(0.5))
SETTLE_MAX_STEPS = 720
SETTLE_MAX_DROPS = 5
#: How many scenes an env remembers as checked (settled here, or checked when first replayed).
CHECKED_SCENES = 256
#: Objects not in the scene wait out of collision far from the table, along x from here (m).
PARKING_X = 100.0
#: pybullet's default collision filter for dynamic bodies: group 1, colliding with everything.
COLLISION_GROUP, COLLISION_MASK = 1, -1
SCENE_KEYS = ("object", "position", "orientation")
#: How far (m) a replayed scene's object may float above or sink into the table: a settled object touches
#: it to within 0.02 mm (measured over the built-in and example objects).
SCENE_REST_TOLERANCE = 0.002
#: What the env holds that lives in its physics server: a copy builds these anew (see ``__getstate__``).
_WORLD_ATTRIBUTES = ("sim", "robot", "planner", "executor", "_body", "_bodies")


class GraspTupleEnv(gym.Env):
    """
    ## Description
    A table with one object on it, a UR-10 arm carrying a parallel two-jaw gripper (85 mm stroke,
    40 N per finger) and an RGBD camera on the gripper. At the start of an episode the robot is at its
    home pose, looking straight down at the table; the observation is the camera's image. The action
    is a grasp tuple ``[x, y, theta]`` in the image plane (the paper's Grasping Tuple): the env
    deprojects the pixel with its depth into the world, plans a joint-space path for the arm (IK to a
    pre-grasp 10 cm above the grasp point, a straight descent, closing, a straight 15 cm lift, a
    0.5 s hold) and executes it in pybullet from the pre-grasp on (see :mod:`grasp_env.robots`).
    One grasp trial per episode.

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
    0.10 m and both fingers still touch it after a hold of 0.5 s of simulated time at the lifted pose
    (a hold that ends once the object has been at rest in the jaws for 0.1 s; see
    :mod:`grasp_env.grasping`).

    ## Starting State
    One object (drawn uniformly from ``objects`` with ``self.np_random``) is dropped at a uniformly random
    position within 8 cm of the view centre, with a uniformly random yaw, and settles until it is at
    rest, checked as a replay would start from its pose (:meth:`_sample_scene`); a drop still moving
    after 3 s is dropped again at a new pose, up to 5 drops (then a RuntimeError names the object).
    ``info["settle"]`` reports ``{"steps": physics steps, "drops": drops used, "at_rest": True}``. The
    robot is at home with its jaws open.

    ## Episode End
    Every episode is a single grasp trial: ``step`` returns ``terminated=True``, ``truncated=False``, and
    as the terminal observation a copy of the image the grasp was chosen on.
    ``info``: ``is_success``, ``object``, ``grasp_pose`` (TCP position and quaternion xyzw in the world,
    (7,)), ``pixel``, ``theta``, ``lift_height`` (m), ``failure_reason`` (one of
    :data:`grasp_env.grasping.FAILURE_REASONS`) and ``sim_steps``.

    ## Scene replay
    ``reset``'s info holds ``scene``: a JSON-serialisable dict ``{"object": key, "position": [x, y, z],
    "orientation": [qx, qy, qz, qw]}``, the settled pose of the object's base (its centre of mass frame,
    as pybullet reports it). ``reset(options={"scene": scene})`` restores exactly that scene (no new
    settling), so several grasps can be tried on identical scenes; results are bit-identical. A replayed
    scene must have its object in the camera's view and resting on the table (within 2 mm): a floating,
    sunk or out-of-view object raises a ValueError saying by how much. A replay's ``info["settle"]`` is
    ``{"steps": 0, "drops": 0, "at_rest": True}`` for a scene this env settled; a scene from elsewhere is
    checked once, as a sampled one is (``steps`` then counts the check), and ``at_rest`` says whether it
    starts at rest: False for a scene that topples or slides.

    ## Rendering
    ``render_mode="rgb_array"``: ``render()`` returns the current third-person view (240 x 320 x 3 uint8).
    ``"rgb_array_list"``: ``step`` also records that view every ``1 / render_fps`` s of simulated time during
    the grasp (descent, closing, lift, hold), and ``render()`` returns (and clears) the frames since the
    last ``reset`` or ``render``: ``gymnasium.utils.save_video.save_video(env.render(), ...)`` or
    :class:`grasp_env.video.RecordEpisodeVideo` make a video of the grasp. ``"human"`` opens the pybullet
    GUI; where no display can be opened it raises :class:`grasp_env.sim.DisplayUnavailableError`. With no
    render mode nothing is rendered beyond the observation.

    ## Copies and closing
    ``copy.deepcopy(env)`` and pickling (into another process too) give an independent env with its own
    physics server, built from the same arguments and put in the same state (scene, random generators,
    whether a step is awaited): it returns what the original would. An env in ``"human"`` mode (the one GUI
    window of a process) cannot be copied. ``close()`` disconnects the env's own server; a later ``reset()``
    connects a new one and builds the world again (Stable-Baselines3's ``check_env`` does this).

    ## Arguments
    - ``objects``: an object name, a set name (``"simple"``, ``"complex"``, ``"all"``), a family of generated
      objects (``"generated"``: 24 evaluation objects; ``"generated:train"``, ``"generated:hard"`` with
      strongly off-centre mass, ``"generated:<seed>:<count>"``; see :mod:`grasp_env.objects.generated`), one
      generated object's name (``"gen_eval_007"``), a path to a ``.urdf``/``.obj`` file (refused with its
      figures when it cannot fit the view or the jaws), or a list of those (see
      :func:`grasp_env.objects.resolve_objects`). ``info["object"]`` and a scene's ``"object"`` are the
      object's stable key (:func:`grasp_env.objects.object_key`: a built-in's or generated object's name,
      ``name@hash`` of a user object's file and arguments).
    - ``robot``: ``"ur10"`` (the arm, default) or ``"gripper"`` (a free-floating copy of the same gripper
      and camera for fast data collection; the same planner decides reachability).
    - ``image_size``: ``int`` or ``(height, width)``, default 128.
    - ``observation_mode``: ``"uint8"`` or ``"float32"``.
    - ``depth_noise``: standard deviation (m) of the depth noise, default 0 (off).
    - ``render_mode``: ``None``, ``"rgb_array"`` (a third-person view), ``"rgb_array_list"`` (the frames of
      the grasp's motion) or ``"human"`` (the pybullet GUI).
    - ``renderer``: ``"tiny"`` (CPU, deterministic, default) or ``"opengl"``.
    """

    metadata = {"render_modes": ["rgb_array", "rgb_array_list", "human"], "render_fps": 30}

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
        _check_choice("robot", robot, sorted(ROBOTS))
        _check_choice("observation_mode", observation_mode, ["uint8", "float32"])
        if render_mode is not None:
            _check_choice("render_mode", render_mode, self.metadata["render_modes"], "None or ")
        _check_choice("renderer", renderer, sorted(RENDERERS))
        if isinstance(depth_noise, bool) or not isinstance(depth_noise, Real):
            raise TypeError(f"depth_noise must be a number (a standard deviation in m), got "
                            f"{type(depth_noise).__name__}: {depth_noise!r}")
        if not np.isfinite(depth_noise) or depth_noise < 0:
            raise ValueError(f"depth_noise must be a finite standard deviation >= 0 (m), got {depth_noise!r}")
        self.height, self.width = _image_height_width(image_size)
        self.objects = resolve_objects(objects)
        self.object_names = [object_key(spec) for spec in self.objects]  # what info["object"] names
        if len(set(self.object_names)) != len(self.object_names):
            raise ValueError(f"object names must be unique, got {self.object_names}")
        self.robot_name = robot
        self.observation_mode = observation_mode
        self.depth_noise = float(depth_noise)
        self.render_mode = render_mode
        self.renderer = renderer

        self._build_world()
        self.camera: Camera = home_camera(self.width, self.height)

        self.action_space = spaces.Box(-1.0, 1.0, shape=(3,), dtype=np.float32)
        shape = (self.height, self.width, 4)
        if observation_mode == "uint8":
            self.observation_space = spaces.Box(0, 255, shape=shape, dtype=np.uint8)
        else:
            self.observation_space = spaces.Box(0.0, np.inf, shape=shape, dtype=np.float32)

        self._scene: dict | None = None
        self._checked_scenes: OrderedDict[tuple, bool] = OrderedDict()  # scene key -> at rest
        self._rendered: tuple[tuple, tuple[np.ndarray, np.ndarray, np.ndarray]] | None = None  # scene key, images
        self._resting_height = 0.0
        self._depth: np.ndarray | None = None
        self._awaiting_step = False
        self._frames: list[np.ndarray] = []  # rgb_array_list: the frames since the last reset or render

    def _build_world(self) -> None:
        """Connects a physics server of this env's own and builds the table and the robot in it."""
        self.sim = Simulation(gui=self.render_mode == "human", renderer=self.renderer)
        try:
            self.robot = ROBOTS[self.robot_name](self.sim)
        except BaseException:
            self.sim.close()
            raise
        self.planner = GraspPlanner(self.sim.time_step)
        self.executor = GraspExecutor(self.sim, self.robot, self.planner)
        self._body: int | None = None
        self._bodies: dict[str, int] = {}
        self._closed = False

    # -- copies and pickling: a new physics server in the same state --------------------------------

    def __getstate__(self) -> dict[str, Any]:
        if self.render_mode == "human":
            raise TypeError("an env with render_mode='human' holds the pybullet GUI window (one per process) "
                            "and cannot be copied or pickled; make another with gymnasium.make (render_mode="
                            "'rgb_array' renders off screen)")
        state = {key: value for key, value in self.__dict__.items() if key not in _WORLD_ATTRIBUTES}
        if not self._closed:
            state["_world"] = {"bodies": list(self._bodies), "steps_taken": self.sim.steps_taken,
                               "kinematic_state": None if self._awaiting_step else self.sim.kinematic_state()}
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        world = state.pop("_world", None)
        self.__dict__.update(state)
        if world is None:  # a copy of a closed env is closed; reset() reopens it
            self.sim = None
            self._body, self._bodies = None, {}
            return
        self._build_world()
        for name in world["bodies"]:  # the same bodies in the same order: the same body ids
            self._create_body(name)
        self.sim.steps_taken = world["steps_taken"]
        if self._scene is None:
            return
        # Placing the scene puts a new world in exactly the state a reset left (as a replay does); after the
        # step, the bodies are put where the grasp left them (for render() and the poses; the next call is a
        # reset, which places everything anew).
        self._place_scene(self._scene)
        if not self._awaiting_step:
            self.sim.restore_kinematic_state(world["kinematic_state"])

    # -- the Gymnasium API -------------------------------------------------------------------------

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[np.ndarray, dict]:
        self._awaiting_step = False  # a reset that raises leaves no scene to grasp
        if options is None:
            options = {}
        elif not isinstance(options, Mapping):
            raise TypeError(f"reset options must be a dict such as {{'scene': info['scene']}} or None, got "
                            f"{type(options).__name__}: {options!r}")
        unknown = set(options) - {"scene"}
        if unknown:
            raise ValueError(f"unknown reset options {sorted(map(str, unknown))}; the only option is 'scene'")
        if self._closed:
            self._build_world()
        super().reset(seed=seed)
        if "scene" in options:
            scene = self._validated_scene(options["scene"])
            self._place_scene(scene)
            self._check_scene_rests(scene)
            settle = self._check_replayed_scene(scene)
        else:
            scene, settle = self._sample_scene()
            self._place_scene(scene)
        rgb, depth, segmentation = self._render_scene(scene)
        if self.depth_noise > 0:
            depth = (depth + self.np_random.normal(0.0, self.depth_noise, depth.shape)).astype(np.float32)
        else:
            depth = depth.copy()  # the caller's, not the cached images'
        self._depth = depth
        self._awaiting_step = True
        if self.render_mode == "rgb_array_list":
            self._frames = [self._third_person_frame()]
        info = {
            "scene": scene,
            "object": scene["object"],
            "depth": depth,
            "mask": (segmentation == self._body).astype(np.uint8),
            "intrinsics": self.camera.intrinsics.matrix,
            "extrinsics": self.camera.pose.copy(),
            "object_pose": self.object_frame_pose(),
            "settle": settle,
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
            self.sim.after_step = self._frame_recorder() if self.render_mode == "rgb_array_list" else None
            try:
                outcome = self.executor.execute(grasp_tcp, self._body, self._resting_height)
            finally:
                self.sim.after_step = None
            success, reason, lift, steps = outcome.success, outcome.failure_reason, outcome.lift_height, outcome.sim_steps
        else:
            success, reason, lift, steps = False, "nothing_under_pixel", 0.0, 0
        self._awaiting_step = False
        if self.render_mode == "rgb_array_list":
            self._frames.append(self._third_person_frame())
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

    def render(self) -> np.ndarray | list[np.ndarray] | None:
        self._check_open()
        if self.render_mode == "rgb_array":
            return self._third_person_frame()
        if self.render_mode == "rgb_array_list":
            frames, self._frames = self._frames, []
            return frames
        return None

    def close(self) -> None:
        """Disconnects this env's physics server (only its own); safe to call twice. ``reset()`` reopens."""
        if not self._closed:
            self.sim.close()
            self._closed = True
            self._awaiting_step = False
            self._body, self._bodies = None, {}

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
            raise RuntimeError("this GraspTupleEnv is closed; reset() reopens it (with a new physics server)")

    def _third_person_frame(self) -> np.ndarray:
        return self.sim.render(_third_person_camera(), segmentation=False)[0]

    def _frame_recorder(self) -> Callable[[], None]:
        """A per-physics-step callback that appends a frame every ``1 / render_fps`` s of simulated time."""
        every = max(1, round(1.0 / (self.metadata["render_fps"] * self.sim.time_step)))
        steps = 0

        def record() -> None:
            nonlocal steps
            steps += 1
            if steps % every == 0:
                self._frames.append(self._third_person_frame())

        return record

    def _validated_action(self, action: Any) -> np.ndarray:
        array = np.asarray(action)
        if array.dtype.kind not in "iuf":
            raise ValueError(f"action must be 3 real numbers [x, y, theta], got {action!r} (dtype {array.dtype})")
        array = array.astype(np.float64)
        if array.shape != (3,):
            raise ValueError(f"action must have shape (3,) = [x, y, theta], got shape {array.shape}")
        if not np.all(np.isfinite(array)):
            raise ValueError(f"action must be finite, got {array.tolist()}")
        if np.any(np.abs(array) > 1.0):
            raise ValueError(f"action must lie in [-1, 1]^3 (x, y in the image, theta / pi), got {array.tolist()}")
        return array

    def _validated_scene(self, scene: Any) -> dict:
        """The scene's fields checked and as plain lists (its pose is checked once placed: _check_scene_rests)."""
        if not isinstance(scene, Mapping) or set(scene) != set(SCENE_KEYS):
            raise ValueError(f"a scene must be a dict with keys {list(SCENE_KEYS)} (reset()'s info['scene']), "
                             f"got {scene!r}")
        if not isinstance(scene["object"], str) or scene["object"] not in self.object_names:
            raise ValueError(f"scene object {scene['object']!r} is not among this env's objects {self.object_names}")
        position = finite_vector(scene["position"], 3, "scene position")
        orientation = finite_vector(scene["orientation"], 4, "scene orientation (a quaternion x, y, z, w)")
        norm = float(np.linalg.norm(orientation))
        if abs(norm - 1.0) > 1e-6:
            raise ValueError(f"scene orientation must be a unit quaternion (x, y, z, w), got {list(orientation)} "
                             f"of norm {norm:.6g}")
        return {"object": scene["object"], "position": list(position), "orientation": list(orientation)}

    def _check_scene_rests(self, scene: dict) -> None:
        """A replayed scene must be one a reset could have made: the object's centre in the camera's view,
        and the object resting on the table (touching it, within :data:`SCENE_REST_TOLERANCE`)."""
        name = scene["object"]
        x, y, z = scene["position"]
        low, high = self._view_on_table()
        if not (low[0] <= x <= high[0] and low[1] <= y <= high[1]):
            raise ValueError(f"scene object {name!r} has its centre at x, y = ({x:.3f}, {y:.3f}) m, outside the "
                             f"camera's view of the table (x in [{low[0]:.3f}, {high[0]:.3f}], y in "
                             f"[{low[1]:.3f}, {high[1]:.3f}] m)")
        if z < 0.0:
            raise ValueError(f"scene object {name!r} has its centre {-z * 1000:.1f} mm below the table top "
                             f"(z = 0): it is inside or under the table")
        gap = self.sim.distance_to_table(self._body)
        if gap > SCENE_REST_TOLERANCE:
            raise ValueError(f"scene object {name!r} floats {gap * 1000:.1f} mm above the table (more than "
                             f"{SCENE_REST_TOLERANCE * 1000:.0f} mm): a scene must be a settled one, as reset()'s "
                             f"info['scene']")
        if gap < -SCENE_REST_TOLERANCE:
            raise ValueError(f"scene object {name!r} sinks {-gap * 1000:.1f} mm into the table (more than "
                             f"{SCENE_REST_TOLERANCE * 1000:.0f} mm): a scene must be a settled one, as reset()'s "
                             f"info['scene']")

    def _view_on_table(self) -> tuple[np.ndarray, np.ndarray]:
        """The corners (x, y low and high, m) of the table area the camera sees at home (it looks straight down)."""
        corners = np.array([[0.0, 0.0], [self.width, self.height]])
        points = self.camera.pixel_to_world(corners, np.full(2, self.camera.pose[2, 3]))
        return points[:, :2].min(axis=0), points[:, :2].max(axis=0)

    def _spec(self, name: str) -> Any:
        return self.objects[self.object_names.index(name)]

    def _render_scene(self, scene: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The camera's images of the scene just placed. A scene's images depend on the scene alone (the
        robot is at home), so a replay of the scene rendered last reuses them: a collector renders each
        scene once, not once per trial."""
        key = _scene_key(scene)
        if self._rendered is None or self._rendered[0] != key:
            self._rendered = (key, self.sim.render(self.camera))
        return self._rendered[1]

    def _sample_scene(self) -> tuple[dict, dict]:
        """Drops a random object at a random pose and lets it settle until at rest; returns the scene
        and the settling report ``{"steps", "drops", "at_rest"}``. RuntimeError if no drop comes to rest.

        A pose is accepted only once a replay of it stays put (:meth:`_replay_stays_put`): put there
        afresh, with no velocity and none of the contacts built up during the fall, a convex mesh stands
        on one contact point for its first steps (pybullet adds one per step) and may tip over. A candidate
        that moves is settled on from where it goes; a drop not accepted within ``SETTLE_MAX_STEPS`` is
        dropped again at a new pose drawn from ``self.np_random`` (so the scene stays a function of the seed).
        """
        rng = self.np_random
        name = self.object_names[int(rng.integers(len(self.objects)))]
        self.robot.reset_home()
        body = self._activate(name)
        steps = 0
        for drop in range(1, SETTLE_MAX_DROPS + 1):
            position = [*(WORKSPACE_CENTRE + rng.uniform(-PLACEMENT_HALF_SIDE, PLACEMENT_HALF_SIDE, 2)), 0.001]
            reset_object_pose(self.sim.client, body, self._spec(name), position, float(rng.uniform(-np.pi, np.pi)))
            budget = SETTLE_MAX_STEPS
            while budget > 0:
                settling = self.sim.settle(body, budget, SETTLE_STILL_STEPS)
                steps, budget = steps + settling.steps, budget - settling.steps
                if not settling.at_rest:
                    break
                com_position, com_orientation = self.sim.base_pose(body)
                scene = {"object": name, "position": list(com_position), "orientation": list(com_orientation)}
                if budget < REPLAY_CHECK_STEPS:
                    break
                stays, check_steps = self._replay_stays_put(scene)
                steps, budget = steps + check_steps, budget - check_steps
                if stays:
                    self._remember_checked(scene, True)
                    return scene, {"steps": steps, "drops": drop, "at_rest": True}
        linear, angular = self.sim.base_velocity(body)
        raise RuntimeError(
            f"object {name!r} did not come to rest in {SETTLE_MAX_DROPS} drops of up to {SETTLE_MAX_STEPS} steps "
            f"(last velocity {np.round(linear, 4).tolist()} m/s, {np.round(angular, 4).tolist()} rad/s); check "
            "its mass, inertia and friction")

    def _replay_stays_put(self, scene: dict) -> tuple[bool, int]:
        """Places ``scene`` as a replay does and simulates it until the object has been at rest for
        ``REPLAY_STILL_STEPS`` steps in a row, or for ``REPLAY_CHECK_STEPS``: whether it then lies within
        ``REST_DRIFT`` and ``REST_TURN`` of its pose, at rest, and the steps taken. These steps are
        bit-identical to the first steps of every replay of the scene."""
        self._place_scene(scene)
        settling = self.sim.settle(self._body, REPLAY_CHECK_STEPS, REPLAY_STILL_STEPS)
        position, orientation = self.sim.base_pose(self._body)
        drift = float(np.linalg.norm(np.subtract(position, scene["position"])))
        turn = quaternion_angle(orientation, scene["orientation"])
        at_rest = settling.at_rest or self.sim.at_rest(self._body, REST_SPEED, REST_ANGULAR_SPEED)
        return drift < REST_DRIFT and turn < REST_TURN and at_rest, settling.steps

    def _check_replayed_scene(self, scene: dict) -> dict:
        """The settling report of a replayed scene: at rest if this env settled it or checked it before;
        otherwise checked once (:meth:`_replay_stays_put`, then placed again) and remembered."""
        key = _scene_key(scene)
        steps = 0
        if key not in self._checked_scenes:
            stays, steps = self._replay_stays_put(scene)
            self._remember_checked(scene, stays)
            self._place_scene(scene)
        self._checked_scenes.move_to_end(key)
        return {"steps": steps, "drops": 0, "at_rest": self._checked_scenes[key]}

    def _remember_checked(self, scene: dict, at_rest: bool) -> None:
        self._checked_scenes[_scene_key(scene)] = at_rest
        if len(self._checked_scenes) > CHECKED_SCENES:
            self._checked_scenes.popitem(last=False)

    def _place_scene(self, scene: dict) -> None:
        """Puts the scene's object at its settled pose, at rest, with the robot at home.

        Every object is taken out of collision first, which drops all contacts (and their cached
        impulses) left from earlier trials: a scene then starts from the same simulator state whether
        it was just sampled or restored later, which is what makes replay bit-identical.
        """
        self.robot.reset_home()
        self._body = self._activate(scene["object"])
        self.sim.reset_base(self._body, scene["position"], scene["orientation"])
        self._scene = scene
        self._resting_height = float(scene["position"][2])

    def _activate(self, name: str) -> int:
        """Parks every object body out of collision, then returns ``name``'s body with collisions on.

        Bodies are made once per env and reused: pybullet's removeBody does not free a compound
        body's memory (about 0.5 KB per primitive each time), so re-creating them would leak.
        """
        for index, body in enumerate(self._bodies.values()):
            self.sim.set_collision_filter(body, 0, 0)
            self.sim.reset_base(body, [PARKING_X + index, 0.0, 0.0], [0, 0, 0, 1])
        body = self._bodies[name] if name in self._bodies else self._create_body(name)
        self.sim.set_collision_filter(body, COLLISION_GROUP, COLLISION_MASK)
        self._body = body
        return body

    def _create_body(self, name: str) -> int:
        """Creates ``name``'s body (once per env), out of the way, and returns its id."""
        body = create_object_body(self.sim.client, self._spec(name), [PARKING_X - 1.0, 0.0, 0.0], 0.0)
        self._bodies[name] = body
        return body

    def _observation(self, rgb: np.ndarray, depth: np.ndarray) -> np.ndarray:
        if self.observation_mode == "uint8":
            observation = rgbd_observation(rgb, depth)
        else:
            observation = np.concatenate([rgb.astype(np.float32) / 255.0, depth[..., None]], axis=-1)
        self._last_observation = observation
        return observation


def _scene_key(scene: dict) -> tuple:
    return (scene["object"], *scene["position"], *scene["orientation"])


def _check_choice(what: str, value: Any, choices: list[str], also: str = "") -> None:
    """A TypeError for a value that is not a string, a ValueError for one not among ``choices``."""
    if not isinstance(value, str):
        raise TypeError(f"{what} must be {also}one of {choices} (a string), got {type(value).__name__}: {value!r}")
    if value not in choices:
        raise ValueError(f"{what} must be {also}one of {choices}, got {value!r}")


def _image_height_width(image_size: Any) -> tuple[int, int]:
    """(height, width) from ``image_size``: an int, or a (height, width) pair of ints, each >= 8."""
    pair = tuple(image_size) if isinstance(image_size, (tuple, list, np.ndarray)) else (image_size, image_size)
    whole = [isinstance(v, Real) and not isinstance(v, (bool, np.bool_)) and float(v).is_integer() for v in pair]
    if len(pair) != 2 or not all(whole):
        raise ValueError(f"image_size must be an int or (height, width) of ints, e.g. 128 or (96, 128); got "
                         f"{image_size!r}")
    if min(pair) < 8:
        raise ValueError(f"image_size must be at least 8 pixels on each side, got {image_size!r}")
    return int(pair[0]), int(pair[1])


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

