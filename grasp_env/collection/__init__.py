"""Collecting grasp trials: the typed spec of a run (spec), the grasp policies that read an image (policies), the
supervised collector (collector), the pool of env workers, local or on Ray (workers), and clearing rounds on that
pool (clearing).

The names are loaded on first use, so that importing one module of the package (a constant of the gripper, the
collection spec) does not load pybullet.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from grasp_env.lazy import lazy_attribute

if TYPE_CHECKING:
    from grasp_env.collection.clearing import (
        ClearingJob, ClearingRound, ClearingStep, clearing_totals, record_round, round_seeds, run_round
    )
    from grasp_env.collection.collector import (
        BALANCE_THRESHOLD, CollectionPlan, CollectionResult, CollectionSpec, SceneJob, WorkerCrashed,
        clutter_quasi_random, collect, format_collection_summary, normalise_objects, scene_seeds,
        summarize_collection
    )
    from grasp_env.collection.policies import (
        BOX_CHOICES, BOX_METHODS, BoundingBox, CLUTTER_SPLIT_JUMP, COLOUR_TOLERANCE, FailedGraspAvoidance,
        GraspPolicy, MIN_COMPONENT_FRACTION, NoGraspError, NoObjectFoundError, OBJECT_MIN_HEIGHT, OBJECT_ORDERS,
        PrincipalAxisPolicy, Proposal, QuasiRandomPolicy, SELECTIVE_SEARCH_MISSING,
        SelectiveSearchUnavailableError, best_overlap_box, camera_inputs, components, failed_grasps,
        height_jumps, largest_component, mask_bounding_box, object_components, object_pixels, observation_rgb,
        segment_object, selective_search_available, selective_search_boxes, surface_heights
    )
    from grasp_env.collection.spec import (
        CollectFn
    )
    from grasp_env.collection.local_pool import (
        LocalPool, describe_exit
    )
    from grasp_env.collection.pool import (
        DEFAULT_DEPTH, DriveStats, EnvCache, EnvSpec, Finished, InProcessPool, Job, JobFailed, MAX_ATTEMPTS, POLL_S,
        Retry, WorkerPool, WorkerState, drive, run_all
    )
    from grasp_env.collection.ray_pool import (
        RAY_START_WARNING_S, RayEnvWorker, RayPool
    )
    from grasp_env.collection.workers import (
        BACKENDS, check_backend, open_pool
    )

_EXPORTS: dict[str, tuple[str, ...]] = {
    "grasp_env.collection.clearing": (
        "ClearingJob", "ClearingRound", "ClearingStep", "clearing_totals", "record_round", "round_seeds",
        "run_round"
    ),
    "grasp_env.collection.collector": (
        "BALANCE_THRESHOLD", "CollectionPlan", "CollectionResult", "CollectionSpec", "SceneJob",
        "WorkerCrashed", "clutter_quasi_random", "collect", "format_collection_summary", "normalise_objects",
        "scene_seeds", "summarize_collection"
    ),
    "grasp_env.collection.policies": (
        "BOX_CHOICES", "BOX_METHODS", "BoundingBox", "CLUTTER_SPLIT_JUMP", "COLOUR_TOLERANCE",
        "FailedGraspAvoidance", "GraspPolicy", "MIN_COMPONENT_FRACTION", "NoGraspError", "NoObjectFoundError",
        "OBJECT_MIN_HEIGHT", "OBJECT_ORDERS", "PrincipalAxisPolicy", "Proposal", "QuasiRandomPolicy",
        "SELECTIVE_SEARCH_MISSING", "SelectiveSearchUnavailableError", "best_overlap_box", "camera_inputs",
        "components", "failed_grasps", "height_jumps", "largest_component", "mask_bounding_box",
        "object_components", "object_pixels", "observation_rgb", "segment_object", "selective_search_available",
        "selective_search_boxes", "surface_heights"
    ),
    "grasp_env.collection.spec": (
        "CollectFn",
    ),
    "grasp_env.collection.local_pool": (
        "LocalPool", "describe_exit"
    ),
    "grasp_env.collection.pool": (
        "DEFAULT_DEPTH", "DriveStats", "EnvCache", "EnvSpec", "Finished", "InProcessPool", "Job", "JobFailed",
        "MAX_ATTEMPTS", "POLL_S", "Retry", "WorkerPool", "WorkerState", "drive", "run_all"
    ),
    "grasp_env.collection.ray_pool": (
        "RAY_START_WARNING_S", "RayEnvWorker", "RayPool"
    ),
    "grasp_env.collection.workers": (
        "BACKENDS", "check_backend", "open_pool"
    ),
}

__all__ = [
    "BACKENDS", "BALANCE_THRESHOLD", "BOX_CHOICES", "BOX_METHODS", "BoundingBox", "CLUTTER_SPLIT_JUMP",
    "COLOUR_TOLERANCE", "ClearingJob", "ClearingRound", "ClearingStep", "CollectFn", "CollectionPlan",
    "CollectionResult", "CollectionSpec", "DEFAULT_DEPTH", "DriveStats", "EnvCache", "EnvSpec", "FailedGraspAvoidance",
    "Finished", "GraspPolicy", "InProcessPool", "Job", "JobFailed", "LocalPool", "MAX_ATTEMPTS",
    "MIN_COMPONENT_FRACTION", "NoGraspError", "NoObjectFoundError", "OBJECT_MIN_HEIGHT", "OBJECT_ORDERS", "POLL_S",
    "PrincipalAxisPolicy", "Proposal", "QuasiRandomPolicy", "RAY_START_WARNING_S", "RayEnvWorker", "RayPool", "Retry",
    "SELECTIVE_SEARCH_MISSING", "SceneJob", "SelectiveSearchUnavailableError", "WorkerCrashed", "WorkerPool",
    "WorkerState", "best_overlap_box", "camera_inputs", "check_backend", "clearing_totals", "clutter_quasi_random",
    "collect", "components", "describe_exit", "drive", "failed_grasps", "format_collection_summary", "height_jumps",
    "largest_component", "mask_bounding_box", "normalise_objects", "object_components", "object_pixels",
    "observation_rgb", "open_pool", "record_round", "round_seeds", "run_all", "run_round", "scene_seeds",
    "segment_object", "selective_search_available", "selective_search_boxes", "summarize_collection", "surface_heights"
]


def __getattr__(name: str) -> Any:
    return lazy_attribute(__name__, _EXPORTS, name)
