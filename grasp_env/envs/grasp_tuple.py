"""GraspTuple-v0: one grasp trial per episode, from an eye-in-hand RGBD image, with a UR-10 and a jaw gripper."""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from numbers import Real
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.core import RenderFrame

from grasp_env.conventions import (
    SCENE_LAYOUTS,
    action_to_pixel,
    check_num_objects,
    pixel_index,
    pixel_to_action,
    rgbd_observation,
)
from grasp_env.envs.scenes import PLACEMENT_HALF_SIDE, SCENE_KEYS, CheckedScenes, Scene, SceneWorld
from grasp_env.objects import object_key, resolve_objects
from grasp_env.seeds import RANDOMIZATION_TAG
from grasp_env.sim.camera import Camera, CameraIntrinsics
from grasp_env.sim.camera_models import CameraModel, resolve_camera_model
from grasp_env.sim.grasping import GraspExecutor, GraspOutcome, grasp_pose_from_pixel
from grasp_env.sim.randomization import Randomization, RandomizationConfig, draw_randomization, resolve_randomization
from grasp_env.sim.randomized_world import WorldRandomizer, check_objects_randomizable, noisy_depth, true_camera
from grasp_env.sim.robots import ROBOTS, GraspPlanner, home_camera
from grasp_env.sim.transforms import matrix_to_pose
from grasp_env.sim.world import DEFAULT_LIGHT, RENDERERS, Simulation
from grasp_env.validate import check_choice, check_float, check_int, message

__all__ = ["PLACEMENT_HALF_SIDE", "SCENE_KEYS", "GraspTupleEnv"]

#: What the env holds that lives in its physics server: a copy builds these anew (see ``__getstate__``).
_WORLD_ATTRIBUTES = ("sim", "robot", "planner", "executor", "world", "_randomizer")


class GraspTupleEnv(gym.Env):
    """
    ## Description
    A table with one object on it (or several: ``layout="pile"`` or ``"packed"``), a UR-10 arm carrying a
    parallel two-jaw gripper (85 mm stroke, 40 N per finger) and an RGBD camera on the gripper. At the start
    of an episode the robot is at its home pose, looking straight down at the table; the observation is the
    camera's image. The action
    is a grasp tuple ``[x, y, theta]`` in the image plane (the paper's Grasping Tuple): the env
    deprojects the pixel with its depth into the world, plans a joint-space path for the arm (IK to a
    pre-grasp 10 cm above the grasp point, a straight descent, closing, a straight 15 cm lift, a
    0.5 s hold) and executes it in pybullet from the pre-grasp on (see :mod:`grasp_env.sim.robots`).
    One grasp trial per episode.

    ## Action Space
    ``Box(-1, 1, (3,), float32)``: ``u = (x + 1) / 2 * W`` and ``v = (y + 1) / 2 * H`` are the grasp
    point in continuous pixel coordinates (pixel (row i, col j) covers ``[j, j+1) x [i, i+1)``), and
    ``theta = pi * t`` is the image-plane angle of the jaw-closing axis from +u towards +v, in
    (-pi, pi] (-1 and 1 give the same grasp). Values outside [-1, 1], non-finite values or a wrong shape
    raise a ValueError: the env never clips. :func:`grasp_env.conventions.action_to_pixel` and
    :func:`~grasp_env.conventions.pixel_to_action`, and :meth:`action_to_world_pose` convert between pixels, actions and
    poses.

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
    :mod:`grasp_env.sim.grasping`).

    ## Starting State
    ``layout="single"`` (the default): one object (drawn uniformly from ``objects`` with ``self.np_random``)
    is dropped at a uniformly random position within 8 cm of the view centre, with a uniformly random yaw,
    and settles until it is at rest, checked as a replay would start from its pose; a drop still moving
    after 3 s is dropped again at a new pose, up to 5 drops (then a RuntimeError names the object).
    ``layout="pile"``: ``num_objects`` objects (drawn with replacement) dropped into a tray that is then
    taken away; ``"packed"``: ``num_objects`` objects placed upright side by side, not touching. Every object
    of a pile or packed scene lies entirely in the camera's view and at rest (:mod:`grasp_env.envs.scenes`).
    ``info["settle"]`` reports ``{"steps": physics steps, "drops": drops used, "at_rest": True}``. The
    robot is at home with its jaws open.

    ## Episode End
    Every episode is a single grasp trial: ``step`` returns ``terminated=True``, ``truncated=False``, and
    as the terminal observation a copy of the image the grasp was chosen on.
    ``info``: ``is_success``, ``object``, ``grasped``, ``grasped_index``, ``lifted``, ``grasp_pose`` (TCP
    position and quaternion xyzw in the world, (7,)), ``pixel``, ``theta``, ``lift_height`` (m),
    ``failure_reason`` (one of :data:`grasp_env.conventions.FAILURE_REASONS`) and ``sim_steps``. ``grasped`` is
    the key of the object between both jaws once they closed (None if none was) and ``grasped_index`` its
    place in the scene's objects; ``lifted`` lists the places of the objects raised by 10 cm or more. A
    success lifts exactly one object and holds it; lifting two or more at once is the failure
    ``"multiple_objects"``. ``object`` is the scene's object when it holds one (whatever the outcome, as for
    the single layout), else ``grasped``.

    ## Scene replay
    ``reset``'s info holds ``scene``: a JSON-serialisable dict ``{"object": key, "position": [x, y, z],
    "orientation": [qx, qy, qz, qw]}``, the settled pose of the object's base (its centre of mass frame,
    as pybullet reports it); a scene of several objects is ``{"layout": ..., "objects": [one such dict per
    object]}``. ``reset(options={"scene": scene})`` restores exactly that scene (no new settling), so several
    grasps can be tried on identical scenes; results are bit-identical. A replayed scene must have each
    object's centre in the camera's view and each object resting on the table or on another of its objects
    (within 2 mm): a floating, sunk, overlapping or out-of-view object raises a ValueError saying by how much.
    A single-layout env replays single-object scenes; a pile or packed env replays both kinds. A replay's
    ``info["settle"]`` is ``{"steps": 0, "drops": 0, "at_rest": True}`` for a scene this env settled; a scene
    from elsewhere is checked once, as a sampled one is (``steps`` then counts the check), and ``at_rest`` says
    whether it starts at rest: False for a scene that topples or slides.

    With several objects per scene the physics of a pile (its drop, a grasp in it) also depends on the env's
    history: a pybullet world's internal order of collision objects and contacts follows the collision-filter
    changes made before, and contact-rich scenes follow that order (docs/design/scenes.md). A pile is exactly
    repeatable in a fresh env (``gymnasium.make``, then the same resets and steps), which is how the collector,
    the evaluation and the clearing benchmark play every pile or packed scene
    (:meth:`grasp_env.collection.pool.EnvCache.for_scene`); single-object scenes keep one env across scenes.

    ## Rendering
    ``render_mode="rgb_array"``: ``render()`` returns the current third-person view (240 x 320 x 3 uint8).
    ``"rgb_array_list"``: ``step`` also records that view every ``1 / render_fps`` s of simulated time during
    the grasp (descent, closing, lift, hold), and ``render()`` returns (and clears) the frames since the
    last ``reset`` or ``render``: ``gymnasium.utils.save_video.save_video(env.render(), ...)`` or
    :class:`grasp_env.video.RecordEpisodeVideo` make a video of the grasp. ``"human"`` opens the pybullet
    GUI; where no display can be opened it raises :class:`grasp_env.sim.world.DisplayUnavailableError`. With no
    render mode nothing is rendered beyond the observation.

    ## Copies and closing
    ``copy.deepcopy(env)`` and pickling (into another process too) give an independent env with its own
    physics server, built from the same arguments and put in the same state (scene, random generators,
    whether a step is awaited): it returns what the original would. An env in ``"human"`` mode (the one GUI
    window of a process) cannot be copied. ``close()`` disconnects the env's own server; a later ``reset()``
    connects a new one and builds the world again (Stable-Baselines3's ``check_env`` does this).

    ## Reset info
    ``scene``, ``objects`` (the keys of the scene's objects, in order), ``object`` (the key when the scene holds
    one object, else None), ``depth``, ``mask`` (uint8, 1 on any object), ``segmentation`` (int16: 1 + the
    place in ``objects`` of the object seen at each pixel, 0 for none), ``intrinsics``, ``extrinsics``,
    ``object_poses`` ((K, 7): each object's own frame, x y z qx qy qz qw), ``object_pose`` (the one object's,
    (7,), else None) and ``settle``.

    ## Arguments
    - ``objects``: an object name, a set name (``"simple"``, ``"complex"``, ``"all"``), a family of generated
      objects (``"generated"``: 24 evaluation objects; ``"generated:train"``, ``"generated:hard"`` with
      strongly off-centre mass, ``"generated:<seed>:<count>"``; see :mod:`grasp_env.objects.generated`), one
      generated object's name (``"gen_eval_007"``), a path to a ``.urdf``/``.obj`` file (refused with its
      figures when it cannot fit the view or the jaws), or a list of those (see
      :func:`grasp_env.objects.resolve_objects`). ``info["object"]`` and a scene's ``"object"`` are the
      object's stable key (:func:`grasp_env.objects.object_key`: a built-in's or generated object's name,
      ``name@hash`` of a user object's file and arguments).
    - ``num_objects``: objects per scene (1 for the single layout; 1 to 10 for a pile, 1 to 6 packed:
      :data:`grasp_env.conventions.MAX_SCENE_OBJECTS`); ``layout``: ``"single"`` (default),
      ``"pile"`` or ``"packed"`` (:mod:`grasp_env.envs.scenes`).
    - ``robot``: ``"ur10"`` (the arm, default) or ``"gripper"`` (a free-floating copy of the same gripper
      and camera for fast data collection; the same planner decides reachability).
    - ``image_size``: ``int`` or ``(height, width)``, default 128.
    - ``observation_mode``: ``"uint8"`` or ``"float32"``.
    - ``depth_noise``: standard deviation (m) of the depth noise, default 0 (off).
    - ``render_mode``: ``None``, ``"rgb_array"`` (a third-person view), ``"rgb_array_list"`` (the frames of
      the grasp's motion) or ``"human"`` (the pybullet GUI).
    - ``renderer``: ``"tiny"`` (CPU, deterministic, default) or ``"opengl"``.
    - ``randomization``: domain randomization (:mod:`grasp_env.sim.randomization`): None (nominal, the default),
      ``"default"``, a YAML file's path, or a :class:`~grasp_env.sim.randomization.RandomizationConfig`. Each reset
      draws from its own stream (``[seed, RANDOMIZATION_TAG, 0, 0]``, reseeded by ``reset(seed=...)``);
      ``info["randomization"]`` reports the draw (None when nominal) and ``info["scene"]`` carries it, so a replay
      reproduces it. The camera's jitter moves the true camera only: ``info["extrinsics"]`` and the grasp's
      deprojection keep the calibrated pose, as a real robot's do.
    - ``camera``: the camera model (:mod:`grasp_env.sim.camera_models`): ``"ideal"`` (default), ``"d435"``,
      ``"d405"`` or a :class:`~grasp_env.sim.camera_models.CameraModel`, rendered at ``image_size`` with its
      fields of view (its native image resized); nearer than its ``min_depth`` the depth reads 0.
    """

    # gymnasium.Env declares metadata as an instance attribute: mypy refuses a ClassVar override, and
    # gym.make reads it from the class, so it stays a class-level dict
    metadata = {"render_modes": ["rgb_array", "rgb_array_list", "human"], "render_fps": 30}  # noqa: RUF012
    #: Whether a clutter scene drawn at reset must lie wholly in the camera's view (else it is drawn again).
    _scenes_in_view: bool = True

    def __init__(
        self,
        objects: str | Sequence[Any] = "all",
        robot: str = "ur10",
        image_size: int | tuple[int, int] = 128,
        observation_mode: str = "uint8",
        depth_noise: float = 0.0,
        render_mode: str | None = None,
        renderer: str = "tiny",
        num_objects: int = 1,
        layout: str = "single",
        randomization: str | RandomizationConfig | None = None,
        camera: str | CameraModel = "ideal",
    ) -> None:
        check_choice("robot", robot, sorted(ROBOTS), type_error=TypeError)
        check_choice("observation_mode", observation_mode, ["uint8", "float32"], type_error=TypeError)
        check_choice("render_mode", render_mode, self.metadata["render_modes"], optional=True, type_error=TypeError)
        check_choice("renderer", renderer, sorted(RENDERERS), type_error=TypeError)
        check_choice("layout", layout, list(SCENE_LAYOUTS), type_error=TypeError)
        if layout != "single":
            check_num_objects(num_objects, layout)  # 1 to MAX_SCENE_OBJECTS[layout]
        else:
            check_int("num_objects", num_objects, 1, note="objects per scene")
        if layout == "single" and num_objects != 1:
            raise ValueError(
                f"layout='single' holds one object, got num_objects={num_objects}; give "
                f"layout='pile' or 'packed' for scenes of several objects"
            )
        check_float("depth_noise", depth_noise, 0, note="a standard deviation in m", type_error=TypeError)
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
        self.num_objects = int(num_objects)
        self.layout = layout

        self.randomization = resolve_randomization(randomization)
        self.camera_model = resolve_camera_model(camera)
        if self.randomization is not None and self.randomization.objects.com_offset:
            check_objects_randomizable(self.objects, self.object_names)
        self.camera: Camera = home_camera(self.width, self.height)
        if self.camera_model.name != "ideal" or self.camera_model.fov_x_deg is not None:
            self.camera = Camera(self.camera_model.intrinsics_at(self.width, self.height), self.camera.pose)
        self._randomization_rng: np.random.Generator | None = None
        self._checked_scenes = CheckedScenes()
        self._build_world()

        self.action_space = spaces.Box(-1.0, 1.0, shape=(3,), dtype=np.float32)
        shape = (self.height, self.width, 4)
        if observation_mode == "uint8":
            self.observation_space = spaces.Box(0, 255, shape=shape, dtype=np.uint8)
        else:
            self.observation_space = spaces.Box(0.0, np.inf, shape=shape, dtype=np.float32)

        self._scene: Scene | None = None
        self._rendered: tuple[tuple, tuple[np.ndarray, np.ndarray, np.ndarray]] | None = None  # scene key, images
        self._resting_heights: list[float] = []
        self._depth: np.ndarray | None = None
        self._awaiting_step = False
        self._frames: list[RenderFrame] = []  # rgb_array_list: the frames (arrays) since the last reset or render

    def _build_world(self) -> None:
        """Connects a physics server of this env's own and builds the table, the robot and the objects in it."""
        self.sim = Simulation(gui=self.render_mode == "human", renderer=self.renderer)
        self._randomizer: WorldRandomizer | None = None  # made when a scene first needs it
        try:
            self.robot = ROBOTS[self.robot_name](self.sim)
            self.planner = GraspPlanner(self.sim.time_step)
            self.executor = GraspExecutor(self.sim, self.robot, self.planner)
            self.world = SceneWorld(
                self.sim,
                self.camera,
                self.objects,
                self.object_names,
                self.layout,
                self.num_objects,
                self.robot.reset_home,
                self._checked_scenes,
            )
        except BaseException:
            self.sim.close()
            raise
        self._closed = False

    # -- copies and pickling: a new physics server in the same state --------------------------------

    def __getstate__(self) -> dict[str, Any]:
        if self.render_mode == "human":
            raise TypeError(
                "an env with render_mode='human' holds the pybullet GUI window (one per process) "
                "and cannot be copied or pickled; make another with gymnasium.make (render_mode="
                "'rgb_array' renders off screen)"
            )
        state = {key: value for key, value in self.__dict__.items() if key not in _WORLD_ATTRIBUTES}
        if not self._closed:
            state["_world"] = {
                "bodies": self.world.body_order,
                "steps_taken": self.sim.steps_taken,
                "kinematic_state": None if self._awaiting_step else self.sim.kinematic_state(),
            }
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        world = state.pop("_world", None)
        self.__dict__.update(state)
        if world is None:  # a copy of a closed env is closed; reset() reopens it
            # A closed copy has no world (no robot, no planner either); nothing reads sim while it is closed.
            self.sim = None  # type: ignore[assignment]
            return
        self._build_world()
        for name, instance in world["bodies"]:  # the same bodies in the same order: the same body ids
            if (name, instance) not in self.world.bodies:
                self.world.create_body(name, instance)
        self.sim.steps_taken = world["steps_taken"]
        if self._scene is None:
            return
        # Placing the scene puts a new world in exactly the state a reset left (as a replay does); after the
        # step, the bodies are put where the grasp left them (for render() and the poses; the next call is a
        # reset, which places everything anew).
        self._set_randomization(self._scene.randomization)
        self._place_scene(self._scene)
        if not self._awaiting_step:
            self.sim.restore_kinematic_state(world["kinematic_state"])

    # -- the Gymnasium API -------------------------------------------------------------------------

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[np.ndarray, dict]:
        self._awaiting_step = False  # a reset that raises leaves no scene to grasp
        if options is None:
            options = {}
        elif not isinstance(options, Mapping):
            raise TypeError(
                f"reset options must be a dict such as {{'scene': info['scene']}} or None, got "
                f"{type(options).__name__}: {options!r}"
            )
        unknown = set(options) - {"scene"}
        if unknown:
            raise ValueError(f"unknown reset options {sorted(map(str, unknown))}; the only option is 'scene'")
        if self._closed:
            self._build_world()
        super().reset(seed=seed)
        if self.randomization is not None and (seed is not None or self._randomization_rng is None):
            entropy = None if seed is None else [int(seed), RANDOMIZATION_TAG, 0, 0]
            self._randomization_rng = np.random.default_rng(np.random.SeedSequence(entropy))
        if "scene" in options:
            scene = self._replayable_scene(options["scene"])
            self._set_randomization(scene.randomization)
            self._place_scene(scene)
            self.world.check_rests(scene)
            settle = self.world.check_replayed(scene)
        else:
            draw = self._draw()
            self._set_randomization(draw)
            scene, settle = self.world.sample(self.np_random, require_in_view=self._scenes_in_view)
            if draw is not None:
                scene = Scene(scene.layout, scene.objects, draw.for_places(len(scene.objects)))
                self._checked_scenes.remember(scene, True)
            self._place_scene(scene)
        observation, info = self._observe(scene)
        self._awaiting_step = True
        if self.render_mode == "rgb_array_list":
            self._frames = [self._third_person_frame()]
        info["settle"] = settle
        return observation, info

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
        self._check_open()
        if not self._awaiting_step:
            raise RuntimeError("step() called without a scene: call reset() first (one grasp per episode)")
        info = self._grasp(self._validated_action(action))
        self._awaiting_step = False
        # The episode ends with the trial: the terminal observation is (a copy of) the image the grasp
        # was chosen on, which spares a render per trial.
        return self._last_observation.copy(), float(info["is_success"]), True, False, info

    def render(self) -> np.ndarray | list[RenderFrame] | None:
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
            self.world.close()
            self.sim.close()
            self._closed = True
            self._awaiting_step = False

    # -- one grasp ---------------------------------------------------------------------------------

    def _grasp(self, action: np.ndarray) -> dict[str, Any]:
        """Executes the grasp of a validated action on the current scene; returns the step's info."""
        assert self._depth is not None, "a step follows a reset, which rendered the scene"
        pixel, theta = action_to_pixel(action, self.width, self.height)
        grasp_tcp, on_object = grasp_pose_from_pixel(self.camera, self._depth, pixel, theta)
        if on_object:
            self.sim.after_step = self._frame_recorder() if self.render_mode == "rgb_array_list" else None
            try:
                outcome = self.executor.execute(grasp_tcp, self.world.active, self._resting_heights)
            finally:
                self.sim.after_step = None
        else:
            outcome = GraspOutcome(False, "nothing_under_pixel", grasp_tcp, 0.0, 0)
        if self.render_mode == "rgb_array_list":
            self._frames.append(self._third_person_frame())
        keys = self._placed_scene().keys
        grasped = keys[outcome.grasped] if outcome.grasped is not None else None
        position, orientation = matrix_to_pose(grasp_tcp)
        return {
            "is_success": bool(outcome.success),
            "object": keys[0] if len(keys) == 1 else grasped,
            "grasped": grasped,
            "grasped_index": outcome.grasped,
            "lifted": list(outcome.lifted),
            "grasp_pose": np.concatenate([position, orientation]),
            "pixel": pixel.astype(np.float32),
            "theta": np.float32(theta),
            "lift_height": float(outcome.lift_height),
            "failure_reason": outcome.failure_reason,
            "sim_steps": int(outcome.sim_steps),
        }

    def _observe(self, scene: Scene) -> tuple[np.ndarray, dict[str, Any]]:
        """The observation of the scene just placed, and the info that describes it (all but ``settle``)."""
        rgb, depth, segmentation = self._render_scene(scene)
        if scene.randomization is not None and scene.randomization.has_depth_noise:
            depth = noisy_depth(depth, scene.randomization)
        if self.camera_model.min_depth > 0:
            depth = np.where(depth < self.camera_model.min_depth, np.float32(0.0), depth)
        if self.depth_noise > 0:
            depth = (depth + self.np_random.normal(0.0, self.depth_noise, depth.shape)).astype(np.float32)
        else:
            depth = depth.copy()  # the caller's, not the cached images'
        self._depth = depth
        bodies = self.world.active
        labels = np.zeros(segmentation.shape, dtype=np.int16)
        for place, body in enumerate(bodies):
            labels[segmentation == body] = place + 1
        poses = self.world.frame_poses()
        one = len(bodies) == 1
        info = {
            "scene": scene.to_dict(),
            "object": scene.keys[0] if one else None,
            "objects": scene.keys,
            "depth": depth,
            "mask": (segmentation == bodies[0]).astype(np.uint8) if one else (labels > 0).astype(np.uint8),
            "segmentation": labels,
            "intrinsics": self.camera.intrinsics.matrix,
            "extrinsics": self.camera.pose.copy(),
            "object_pose": poses[0] if one else None,
            "object_poses": poses,
            "randomization": scene.randomization.to_dict() if scene.randomization is not None else None,
        }
        return self._observation(rgb, depth), info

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
        """The current (first) object's frame pose (x, y, z, qx, qy, qz, qw) in the world (its own frame, not
        its COM); :meth:`object_frame_poses` gives every object's."""
        return self.object_frame_poses()[0]

    def object_frame_poses(self) -> np.ndarray:
        """The frame poses (K, 7) of the current scene's objects, in its order."""
        self._check_open()
        return self.world.frame_poses()

    @property
    def object_body(self) -> int | None:
        """The pybullet body id of the current (first) object (for tests and tools)."""
        return self.world.active[0] if not self._closed and self.world.active else None

    @property
    def object_bodies(self) -> list[int]:
        """The pybullet body ids of the current scene's objects, in its order."""
        return [] if self._closed else list(self.world.active)

    def _check_open(self) -> None:
        if self._closed:
            raise RuntimeError(f"this {type(self).__name__} is closed; reset() reopens it (with a new physics server)")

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

    def _validated_action(self, action: Any, size: int = 3, what: str = "[x, y, theta]") -> np.ndarray:
        array = np.asarray(action)
        if array.dtype.kind not in "iuf":
            raise ValueError(f"action must be {size} real numbers {what}, got {action!r} (dtype {array.dtype})")
        array = array.astype(np.float64)
        if array.shape != (size,):
            raise ValueError(f"action must have shape ({size},) = {what}, got shape {array.shape}")
        if not np.all(np.isfinite(array)):
            raise ValueError(f"action must be finite, got {array.tolist()}")
        if np.any(np.abs(array) > 1.0):
            raise ValueError(
                f"action must lie in [-1, 1]^{size} (x, y in the image, theta / pi"
                f"{', grasp or decline' if size == 4 else ''}), got {array.tolist()}"
            )
        return array

    def _replayable_scene(self, value: Any) -> Scene:
        """A scene dict checked and parsed; a single-layout env replays single-object scenes only."""
        scene = Scene.from_dict(value, self.object_names)
        if self.layout == "single" and scene.layout != "single":
            raise ValueError(
                f"a scene of layout {scene.layout!r} ({len(scene.objects)} objects) needs an env made "
                f"with layout='pile' or 'packed' (and num_objects >= the count of each object); this "
                f"env's layout is 'single'"
            )
        return scene

    def _render_scene(self, scene: Scene) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The camera's images of the scene just placed. A scene's images depend on the scene alone (the
        robot is at home), so a replay of the scene rendered last reuses them: a collector renders each
        scene once, not once per trial."""
        key = scene.key
        if self._rendered is None or self._rendered[0] != key:
            draw = scene.randomization
            light = None
            if self._randomizer is not None:  # the renderer keeps a light once given one: always give it
                light = dict(DEFAULT_LIGHT)
                if draw is not None and draw.light_direction is not None:
                    light["lightDirection"] = list(draw.light_direction)
                if draw is not None and draw.light_colour is not None:
                    light["lightColor"] = list(draw.light_colour)
            self._rendered = (key, self.sim.render(true_camera(self.camera, draw), light=light))
        return self._rendered[1]

    # -- domain randomization ----------------------------------------------------------------------

    def _draw(self) -> Randomization | None:
        """This reset's draw from the randomization stream (None for a nominal env)."""
        if self.randomization is None:
            return None
        assert self._randomization_rng is not None
        seed = int(self._randomization_rng.integers(2**63))
        places = 1 if self.layout == "single" else self.num_objects
        return draw_randomization(self.randomization, seed, places, (self.height, self.width))

    def _set_randomization(self, draw: Randomization | None) -> None:
        """Gives the world ``draw``'s physics and appearance (None: nominal). A world never randomized is left
        untouched by None, so a nominal env runs exactly as one without randomization."""
        if draw is None and self._randomizer is None:
            return
        if self._randomizer is None:
            self._randomizer = WorldRandomizer(self.sim, self.robot.body, self.robot.finger_links)
            self.world.prepare_body = self._randomizer.prepare_body
        self._randomizer.apply_surfaces(draw)
        self.world.table_top = self._randomizer.table_top

    def _use_object_draws(self, draw: Randomization | None) -> None:
        """The object draws the next placed objects take (a scene whose objects changed, same surfaces)."""
        if self._randomizer is not None:
            self._randomizer.draw = draw

    def _placed_scene(self) -> Scene:
        """The scene placed last (by a reset, or a step of a clearing episode)."""
        assert self._scene is not None, "no scene yet: reset() places one"
        return self._scene

    def _place_scene(self, scene: Scene) -> None:
        """Puts the scene's objects at their settled poses, at rest, with the robot at home
        (:meth:`grasp_env.envs.scenes.SceneWorld.place`)."""
        self.world.place(scene)
        self._scene = scene
        self._resting_heights = [float(placed.position[2]) for placed in scene.objects]

    def _observation(self, rgb: np.ndarray, depth: np.ndarray) -> np.ndarray:
        if self.observation_mode == "uint8":
            observation = rgbd_observation(rgb, depth)
        else:
            observation = np.concatenate([rgb.astype(np.float32) / 255.0, depth[..., None]], axis=-1)
        self._last_observation = observation
        return observation


def _image_height_width(image_size: Any) -> tuple[int, int]:
    """(height, width) from ``image_size``: an int, or a (height, width) pair of ints, each >= 8."""
    pair = tuple(image_size) if isinstance(image_size, (tuple, list, np.ndarray)) else (image_size, image_size)
    whole = [isinstance(v, Real) and not isinstance(v, (bool, np.bool_)) and float(v).is_integer() for v in pair]
    if len(pair) != 2 or not all(whole):
        raise ValueError(message("image_size", "an int or (height, width) of ints, e.g. 128 or (96, 128)", image_size))
    if min(pair) < 8:
        raise ValueError(message("image_size", "at least 8 pixels on each side", image_size))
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
