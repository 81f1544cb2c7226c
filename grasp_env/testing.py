"""Synthetic store data for tests and benchmarks of code that reads or writes the store (no simulator).

Numpy only: no pybullet, no env. :func:`random_scene_record` fills every field of a scene and its trials
with random values that obey the store's conventions (its images mean nothing; use it to test storage,
not learning). :func:`grasp_trials` turns labelled grasps (pixels, angles, outcomes) into a trial table, and
:func:`top_down_camera` gives the camera of a scene seen straight from above, as the env's camera at rest
sees the table; :mod:`learners.synthetic` builds learnable scenes from both. :class:`SyntheticSceneJob` is a job
of the worker pool (:mod:`grasp_env.collection.workers`) that returns such scenes without simulating anything: what a
driver costs per scene when its workers are infinitely fast.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from grasp_env.conventions import FAILURE_REASONS, pixel_to_action
from grasp_env.store.schema import SceneRecord, TrialTable

#: The lift height (m) :func:`grasp_trials` records for a successful grasp.
SUCCESS_LIFT_HEIGHT = 0.12


def top_down_camera(
    height: int, width: int, focal_length: float, position: Sequence[float]
) -> tuple[np.ndarray, np.ndarray]:
    """Intrinsics K (3, 3) and camera-to-world extrinsics (4, 4) of a pinhole camera at ``position`` looking
    straight down: its optical axis along world -z, the image's +u along world +x and +v along world -y,
    the principal point at the image centre, ``focal_length`` in pixels."""
    intrinsics = np.array([[focal_length, 0.0, width / 2], [0.0, focal_length, height / 2], [0.0, 0.0, 1.0]])
    extrinsics = np.eye(4)
    extrinsics[:3, :3] = np.diag([1.0, -1.0, -1.0])
    extrinsics[:3, 3] = position
    return intrinsics, extrinsics


def grasp_trials(
    scene_index: np.ndarray,
    pixels: np.ndarray,
    thetas: np.ndarray,
    successes: np.ndarray,
    image_size: tuple[int, int],
    failure_reason: str = "missed",
) -> TrialTable:
    """Trials of labelled grasps at ``pixels`` (T, 2) with ``thetas`` (T,): actions by the convention of
    :func:`grasp_env.conventions.pixel_to_action`, failures named ``failure_reason``, successes lifted
    :data:`SUCCESS_LIFT_HEIGHT`, grasp poses left at zero (no simulator placed a gripper)."""
    height, width = image_size
    pixels = np.asarray(pixels, dtype=np.float32).reshape(-1, 2)
    thetas = np.asarray(thetas, dtype=np.float32).reshape(-1)
    successes = np.asarray(successes, dtype=bool).reshape(-1)
    actions = pixel_to_action(pixels.T.astype(np.float64), thetas.astype(np.float64), width, height).T
    return TrialTable(
        scene_index=np.asarray(scene_index, dtype=np.int64),
        pixel=pixels,
        theta=thetas,
        action=actions,
        success=successes,
        grasp_pose=np.zeros((len(pixels), 7)),
        failure_reason=np.where(successes, "none", failure_reason).astype(str),
        lift_height=np.where(successes, SUCCESS_LIFT_HEIGHT, 0.0).astype(np.float32),
    )


def random_scene_record(
    rng: np.random.Generator,
    index: int = 0,
    height: int = 32,
    width: int = 32,
    trials_per_scene: int = 5,
    object_name: str = "box",
) -> tuple[SceneRecord, TrialTable]:
    """A scene and its trials with every field random but valid (random images, camera 0.7 m above the
    table, pose, seed, actions, outcomes, failure reasons, lift heights), for tests of the store."""
    rgb = rng.integers(0, 256, size=(height, width, 3), dtype=np.uint8)
    depth = rng.uniform(0.5, 1.0, size=(height, width)).astype(np.float32)
    mask = (rng.random((height, width)) < 0.2).astype(np.uint8)
    focal_length = 0.5 * width / np.tan(np.deg2rad(30))
    intrinsics, extrinsics = top_down_camera(height, width, focal_length, (0.0, 0.0, 0.7 + rng.uniform(-0.01, 0.01)))
    quat = rng.normal(size=4)
    pose = np.concatenate([rng.uniform(-0.1, 0.1, 3), quat / np.linalg.norm(quat)])
    action = rng.uniform(-1, 1, size=(trials_per_scene, 3)).astype(np.float32)
    pixel = np.stack([(action[:, 0] + 1) / 2 * width, (action[:, 1] + 1) / 2 * height], axis=1)
    success = rng.random(trials_per_scene) < 0.3
    reasons = rng.choice(np.array(FAILURE_REASONS[1:]), size=trials_per_scene)
    grasp = rng.normal(size=(trials_per_scene, 7))
    grasp[:, 3:] /= np.linalg.norm(grasp[:, 3:], axis=1, keepdims=True)
    scene = SceneRecord(
        rgb=rgb,
        depth=depth,
        mask=mask,
        intrinsics=intrinsics,
        extrinsics=extrinsics,
        object_name=object_name,
        object_pose=pose,
        seed=int(rng.integers(0, 2**62)),
        scene={"object": object_name, "pose": pose.tolist(), "index": index},
    )
    trials = TrialTable(
        scene_index=np.full(trials_per_scene, index),
        pixel=pixel.astype(np.float32),
        theta=(np.pi * action[:, 2]).astype(np.float32),
        action=action,
        success=success,
        grasp_pose=grasp,
        failure_reason=np.where(success, "none", reasons),
        lift_height=np.where(success, rng.uniform(0.1, 0.2, trials_per_scene), 0.0).astype(np.float32),
    )
    return scene, trials


def random_store_data(
    n_scenes: int,
    seed: int = 0,
    height: int = 24,
    width: int = 40,
    trials_per_scene: int = 4,
    objects: Sequence[str] = ("box", "mug"),
) -> tuple[list[SceneRecord], TrialTable]:
    """``n_scenes`` scenes of :func:`random_scene_record` (objects in turn) and their trials, repeatable by
    ``seed``: what :func:`grasp_env.store.write_dataset` takes."""
    rng = np.random.default_rng(seed)
    scenes, tables = [], []
    for i in range(n_scenes):
        scene, trials = random_scene_record(rng, i, height, width, trials_per_scene, objects[i % len(objects)])
        scenes.append(scene)
        tables.append(trials)
    return scenes, TrialTable.concat(tables)


@dataclass(frozen=True)
class SyntheticSceneJob:
    """A worker-pool job: ``job(envs, index)`` is a scene of :func:`random_scene_record` of the given size and its
    trials, numbered ``index``, without an env: the same random images each time (made once per worker), so that
    the workers outrun any driver, whose cost per scene it measures."""

    height: int = 128
    width: int = 128
    trials_per_scene: int = 10

    def __call__(self, envs: Any, index: int) -> tuple[SceneRecord, TrialTable]:
        key = (self.height, self.width, self.trials_per_scene)
        if key not in _SYNTHETIC_SCENES:
            _SYNTHETIC_SCENES[key] = random_scene_record(np.random.default_rng(0), 0, *key)
        scene, trials = _SYNTHETIC_SCENES[key]
        return scene, trials.with_scene_index(index)


#: SyntheticSceneJob's scene per size, in each worker process.
_SYNTHETIC_SCENES: dict[tuple[int, int, int], tuple[SceneRecord, TrialTable]] = {}
