"""GraspClear-v0: clearing a table of several objects, one grasp per step on a fresh image (VGN's clutter removal)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from gymnasium import spaces

from grasp_env.conventions import SCENE_OUT_OF_VIEW
from grasp_env.envs.grasp_tuple import GraspTupleEnv
from grasp_env.envs.scenes import SETTLE_MAX_STEPS, Scene
from grasp_env.validate import check_choice, check_int

#: VGN's and GIGA's rule: a round ends after this many failed grasps in a row.
MAX_CONSECUTIVE_FAILURES = 2
#: Why an episode ended (``info["end_reason"]``).
END_REASONS = ("cleared", "failures", "declined")


@dataclass
class ClearingCounts:
    """What a clearing episode has done so far (the counts of GSR and DR)."""

    objects_total: int
    objects_cleared: int = 0
    objects_lost: int = 0
    grasps: int = 0
    successes: int = 0
    consecutive_failures: int = 0
    declined: bool = False
    end_reason: str | None = None

    @property
    def objects_left(self) -> int:
        return self.objects_total - self.objects_cleared - self.objects_lost

    def to_info(self) -> dict[str, Any]:
        return {**asdict(self), "objects_left": self.objects_left}


class GraspClearEnv(GraspTupleEnv):
    """
    ## Description
    GraspTuple-v0's table, robot and camera with several objects on the table (``layout="pile"`` by default, or
    ``"packed"``; :mod:`grasp_env.envs.scenes`), to be cleared one grasp at a time: each step is one grasp trial
    (as a GraspTuple-v0 step) chosen on a fresh image of what is left. An object lifted and held is taken away;
    the others settle to rest before the next image; an object pushed out of the camera's view (its centre
    outside the view of the table) is taken away as lost (VGN removes objects that leave its workspace).

    ## Action Space
    ``Box(-1, 1, (4,), float32)``: ``[x, y, theta, d]``: GraspTuple-v0's grasp tuple and ``d``: ``d >= 0``
    grasps, ``d < 0`` declines (the policy has no grasp worth trying: the episode ends without a grasp).
    :func:`grasp_env.conventions.clearing_action` makes one from a grasp action (or None: decline).

    ## Observation Space
    As GraspTuple-v0's: the camera's RGBD image at home, after the scene has settled.

    ## Rewards
    1.0 for each successful grasp (GraspTuple-v0's rule: one object lifted by 10 cm and held), else 0.0.

    ## Starting State
    GraspTuple-v0's with ``num_objects`` (5) objects in ``layout``; ``reset(options={"scene": ...})`` starts from
    a given scene (a GraspTuple-v0 or GraspClear-v0 ``info["scene"]``, including one of the middle of an episode).
    A drawn scene that comes to rest with an object out of the camera's view is drawn again
    (``scene_out_of_view="redraw"``; ``info["settle"]["drops"]`` counts the draws) or kept, its objects whose
    centre is out of view taken away and counted in ``objects_lost`` from the start (``"lost"``, VGN's way).

    ## Episode End
    ``terminated`` when the table is clear (no object left in view), after ``max_consecutive_failures`` (2)
    failed grasps in a row, or when the policy declines; never truncated (every step either takes an object
    away or counts a failure, so an episode has at most ``2 * num_objects + 1`` steps).

    ## Info
    Every reset and step: the counts ``objects_total``, ``objects_cleared`` (successful grasps),
    ``objects_lost``, ``objects_left``, ``grasps`` (grasps tried; a decline is none), ``successes``,
    ``consecutive_failures``, ``declined`` and ``end_reason`` (None until the end, then one of
    :data:`END_REASONS`): over rounds, the grasp success rate is ``sum(successes) / sum(grasps)`` and the
    declutter rate ``sum(objects_cleared) / sum(objects_total)``. ``failed_grasps``: the grasps (``[x, y, theta]``
    float32 actions, oldest first) tried and failed since the episode's last success (``[]`` at reset and after
    a success), so that a policy, stateless, need not try one of them again on a scene that the failures left
    nearly unchanged (:class:`grasp_env.collection.policies.FailedGraspAvoidance`). A step's info also holds
    GraspTuple-v0's step info (``is_success``, ``grasped``, ``failure_reason``, ...), ``lost`` (the keys of the objects
    lost in this step) and the reset info of the new image (``scene``, ``objects``, ``depth``, ``mask``,
    ``segmentation``, ``intrinsics``, ``extrinsics``, ``object_poses``, ``settle``), so that a policy can choose
    the next grasp from the step's observation and info as from a reset's. A scene's ``settle`` after a grasp
    reports the steps taken to come to rest and whether it did within 3 s (if not, the scene goes on from where
    the objects are).

    ## Arguments
    GraspTuple-v0's (``objects``, ``robot``, ``image_size``, ``observation_mode``, ``depth_noise``,
    ``render_mode``, ``renderer``), ``num_objects`` (5), ``layout`` (``"pile"``),
    ``max_consecutive_failures`` (2) and ``scene_out_of_view`` (``"redraw"`` or ``"lost"``).
    """

    def __init__(
        self,
        objects: str | Sequence[Any] = "all",
        robot: str = "ur10",
        image_size: int | tuple[int, int] = 128,
        observation_mode: str = "uint8",
        depth_noise: float = 0.0,
        render_mode: str | None = None,
        renderer: str = "tiny",
        num_objects: int = 5,
        layout: str = "pile",
        max_consecutive_failures: int = MAX_CONSECUTIVE_FAILURES,
        randomization: Any = None,
        camera: Any = "ideal",
        scene_out_of_view: str = "redraw",
    ) -> None:
        check_int("max_consecutive_failures", max_consecutive_failures, 1)
        self.scene_out_of_view = check_choice("scene_out_of_view", scene_out_of_view, SCENE_OUT_OF_VIEW)
        self._scenes_in_view = self.scene_out_of_view == "redraw"
        super().__init__(
            objects=objects,
            robot=robot,
            image_size=image_size,
            observation_mode=observation_mode,
            depth_noise=depth_noise,
            render_mode=render_mode,
            renderer=renderer,
            num_objects=num_objects,
            layout=layout,
            randomization=randomization,
            camera=camera,
        )
        self.max_consecutive_failures = int(max_consecutive_failures)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(4,), dtype=np.float32)
        self._counts: ClearingCounts | None = None
        self._failed_grasps: list[np.ndarray] = []

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[np.ndarray, dict]:
        observation, info = super().reset(seed=seed, options=options)
        self._counts = ClearingCounts(objects_total=len(self._placed_scene().objects))
        self._failed_grasps = []
        lost: list[str] = []
        if not self._scenes_in_view and (options is None or "scene" not in options):
            if any(
                p.position[2] < 0.0 or not self.world.centre_in_view(p.position) for p in self._placed_scene().objects
            ):
                scene, settle, lost = self._settle_what_is_left([])
                self._counts.objects_lost = len(lost)
                self._place_scene(scene)
                observation, scene_info = self._observe(scene)
                info.update(scene_info, settle={**info["settle"], "steps": info["settle"]["steps"] + settle["steps"]})
        info.update(lost=lost, **self._episode_info())
        return observation, info

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
        self._check_open()
        if not self._awaiting_step:
            raise RuntimeError(
                "step() called without a scene to clear: call reset() first (the episode ended, or none began)"
            )
        action = self._validated_action(action, 4, "[x, y, theta, grasp (>= 0) or decline (< 0)]")
        counts = self._episode_counts()
        if action[3] < 0:
            counts.declined, counts.end_reason = True, "declined"
            self._awaiting_step = False
            info = {"is_success": False, "lost": [], **self._episode_info()}
            return self._last_observation.copy(), 0.0, True, False, info
        info = self._grasp(action[:3])
        counts.grasps += 1
        if info["is_success"]:
            counts.successes += 1
            counts.objects_cleared += 1
            counts.consecutive_failures = 0
            self._failed_grasps = []
        else:
            counts.consecutive_failures += 1
            self._failed_grasps.append(action[:3].astype(np.float32))
        taken = [info["grasped_index"]] if info["is_success"] else []
        scene, settle, lost = self._settle_what_is_left(taken)
        counts.objects_lost += len(lost)
        self._place_scene(scene)
        observation, scene_info = self._observe(scene)
        if not scene.objects:
            counts.end_reason = "cleared"
        elif counts.consecutive_failures >= self.max_consecutive_failures:
            counts.end_reason = "failures"
        terminated = counts.end_reason is not None
        self._awaiting_step = not terminated
        info.update(scene_info, settle=settle, lost=lost, **self._episode_info())
        return observation, float(info["is_success"]), terminated, False, info

    def _episode_counts(self) -> ClearingCounts:
        """This episode's counts, which its reset began."""
        assert self._counts is not None, "a clearing episode begins with a reset"
        return self._counts

    def _episode_info(self) -> dict[str, Any]:
        """The counts and the failed grasps since the last success (the class docstring's Info)."""
        return {**self._episode_counts().to_info(), "failed_grasps": list(self._failed_grasps)}

    def _settle_what_is_left(self, taken: Sequence[int]) -> tuple[Scene, dict, list[str]]:
        """Takes the lifted object away, puts the robot at home, lets the rest settle to rest and takes away what
        left the view (settling again after that); returns the new scene, its settling report and the lost keys."""
        world = self.world
        layout = self._placed_scene().layout
        names = self._placed_scene().keys
        keep = [name for place, name in enumerate(names) if place not in set(taken)]
        places = [place for place in range(len(names)) if place not in set(taken)]  # in the first scene
        draw = self._scene.randomization if self._scene is not None else None
        self._use_object_draws(draw.at_places(places) if draw is not None else None)
        world.take_away(taken)
        self.robot.reset_home()
        steps, at_rest, lost = 0, True, []
        rounds = len(keep) + 1  # each round but the last takes at least one object away
        for _ in range(rounds):
            if not world.active:
                scene = Scene(layout, (), draw.at_places([]) if draw is not None else None)
                break
            settled = world.settle_to_rest(SETTLE_MAX_STEPS)
            steps += settled.steps
            if settled.scene is None:  # still moving after 3 s: go on from where the objects are
                at_rest = False
                scene = world.current_scene(layout)
                world.place(scene)
            else:
                scene = settled.scene
            scene = Scene(layout, scene.objects, draw.at_places(places) if draw is not None else None)
            gone = [
                place
                for place, placed in enumerate(scene.objects)
                if placed.position[2] < 0.0 or not world.centre_in_view(placed.position)
            ]
            if not gone:
                break
            lost += [keep[place] for place in gone]
            keep = [name for place, name in enumerate(keep) if place not in set(gone)]
            places = [first for place, first in enumerate(places) if place not in set(gone)]
            self._use_object_draws(draw.at_places(places) if draw is not None else None)
            world.take_away(gone)
        else:
            raise RuntimeError(
                f"the objects left on the table ({keep}) were settled {rounds} times without all coming to rest in view"
            )
        if at_rest and scene.objects:
            self._checked_scenes.remember(scene, True)
        return scene, {"steps": steps, "drops": 0, "at_rest": at_rest}, lost
