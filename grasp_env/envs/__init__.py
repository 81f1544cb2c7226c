"""The Gymnasium envs: GraspTuple-v0 (grasp_tuple: one grasp trial per episode), GraspClear-v0 (grasp_clear:
clearing a table, one grasp per step), the scenes they play (scenes: single, pile and packed layouts, settling,
replay) and the objects' reference grasps tried in the env (reference_grasps).

The names are loaded on first use, so that importing one module of the package (a constant of the gripper, the
collection spec) does not load pybullet.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from grasp_env.lazy import lazy_attribute

if TYPE_CHECKING:
    from grasp_env.envs.grasp_clear import END_REASONS, MAX_CONSECUTIVE_FAILURES, ClearingCounts, GraspClearEnv
    from grasp_env.envs.grasp_tuple import PLACEMENT_HALF_SIDE, SCENE_KEYS, GraspTupleEnv
    from grasp_env.envs.reference_grasps import ReferenceResult, reference_grasp_action, try_reference_grasps
    from grasp_env.envs.scenes import (
        CHECKED_SCENES,
        CLUTTER_MAX_DROPS,
        CLUTTER_SCENE_KEYS,
        PACKED_ATTEMPTS,
        PACKED_GAP,
        PACKED_HALF_SIDE,
        PARKING_X,
        PILE_DROP_CLEARANCE,
        PILE_DROP_HALF_SIDE,
        PILE_DROP_HEIGHT,
        PILE_DROP_STEPS,
        PILE_TRAY_HALF_SIDE,
        PILE_TRAY_WALL_HEIGHT,
        PILE_TRAY_WALL_THICKNESS,
        REPLAY_CHECK_STEPS,
        REPLAY_STILL_STEPS,
        REST_DRIFT,
        REST_TURN,
        SCENE_REST_TOLERANCE,
        SETTLE_MAX_DROPS,
        SETTLE_MAX_STEPS,
        SETTLE_STILL_STEPS,
        CheckedScenes,
        PlacedObject,
        Scene,
        SceneWorld,
        Settled,
        random_quaternion,
        scene_objects,
    )

_EXPORTS: dict[str, tuple[str, ...]] = {
    "grasp_env.envs.grasp_clear": ("ClearingCounts", "END_REASONS", "GraspClearEnv", "MAX_CONSECUTIVE_FAILURES"),
    "grasp_env.envs.grasp_tuple": ("GraspTupleEnv", "PLACEMENT_HALF_SIDE", "SCENE_KEYS"),
    "grasp_env.envs.reference_grasps": ("ReferenceResult", "reference_grasp_action", "try_reference_grasps"),
    "grasp_env.envs.scenes": (
        "CHECKED_SCENES",
        "CLUTTER_MAX_DROPS",
        "CLUTTER_SCENE_KEYS",
        "CheckedScenes",
        "PACKED_ATTEMPTS",
        "PACKED_GAP",
        "PACKED_HALF_SIDE",
        "PARKING_X",
        "PILE_DROP_CLEARANCE",
        "PILE_DROP_HALF_SIDE",
        "PILE_DROP_HEIGHT",
        "PILE_DROP_STEPS",
        "PILE_TRAY_HALF_SIDE",
        "PILE_TRAY_WALL_HEIGHT",
        "PILE_TRAY_WALL_THICKNESS",
        "PlacedObject",
        "REPLAY_CHECK_STEPS",
        "REPLAY_STILL_STEPS",
        "REST_DRIFT",
        "REST_TURN",
        "SCENE_REST_TOLERANCE",
        "SETTLE_MAX_DROPS",
        "SETTLE_MAX_STEPS",
        "SETTLE_STILL_STEPS",
        "Scene",
        "SceneWorld",
        "Settled",
        "random_quaternion",
        "scene_objects",
    ),
}

__all__ = [
    "CHECKED_SCENES",
    "CLUTTER_MAX_DROPS",
    "CLUTTER_SCENE_KEYS",
    "END_REASONS",
    "MAX_CONSECUTIVE_FAILURES",
    "PACKED_ATTEMPTS",
    "PACKED_GAP",
    "PACKED_HALF_SIDE",
    "PARKING_X",
    "PILE_DROP_CLEARANCE",
    "PILE_DROP_HALF_SIDE",
    "PILE_DROP_HEIGHT",
    "PILE_DROP_STEPS",
    "PILE_TRAY_HALF_SIDE",
    "PILE_TRAY_WALL_HEIGHT",
    "PILE_TRAY_WALL_THICKNESS",
    "PLACEMENT_HALF_SIDE",
    "REPLAY_CHECK_STEPS",
    "REPLAY_STILL_STEPS",
    "REST_DRIFT",
    "REST_TURN",
    "SCENE_KEYS",
    "SCENE_REST_TOLERANCE",
    "SETTLE_MAX_DROPS",
    "SETTLE_MAX_STEPS",
    "SETTLE_STILL_STEPS",
    "CheckedScenes",
    "ClearingCounts",
    "GraspClearEnv",
    "GraspTupleEnv",
    "PlacedObject",
    "ReferenceResult",
    "Scene",
    "SceneWorld",
    "Settled",
    "random_quaternion",
    "reference_grasp_action",
    "scene_objects",
    "try_reference_grasps",
]


def __getattr__(name: str) -> Any:
    return lazy_attribute(__name__, _EXPORTS, name)
