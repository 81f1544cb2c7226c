"""Export a store file to Minari (Farama's dataset standard for Gymnasium): :func:`export_minari`.

The export is a Minari datasets root (``MINARI_DATASETS_PATH=out``) holding one dataset, ``dataset_id`` (default
``grasp-features/<store name>-v0``); episode ``i`` is trial ``i`` of the store, one step long, as GraspTuple-v0
records it, with the scene's replay options in its metadata. Observations are raw uint8 arrays, bit-exact
(Minari's JPEG encoding is turned off). The episode layout: docs/design/store.md.
"""

from __future__ import annotations

import contextlib
import dataclasses
import os
import warnings
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from grasp_env.conventions import rgbd_observation
from grasp_env.envs.grasp_tuple import SCENE_KEYS
from grasp_env.store.export.records import (
    ExportError,
    TrialRecord,
    default_export_name,
    iter_trial_records,
    missing_extra_error,
    staged_directory,
)
from grasp_env.store.reader import GraspDataset
from grasp_env.store.schema import canonical_json

#: Trials held in memory at a time while exporting.
CHUNK_TRIALS = 128
#: Minari's warnings about optional metadata this export has no value for.
_UNSET_METADATA = r"`(code_permalink|author|author_email|eval_env)` is set to None"


def _import_minari() -> Any:
    try:
        import minari
        import minari.data_collector
    except ImportError as err:
        raise missing_extra_error("minari", "minari") from err
    return minari


@contextlib.contextmanager
def datasets_root(path: Path) -> Iterator[None]:
    """``MINARI_DATASETS_PATH`` set to ``path`` (made absolute: minari mangles relative roots) inside the block,
    restored after it."""
    previous = os.environ.get("MINARI_DATASETS_PATH")
    os.environ["MINARI_DATASETS_PATH"] = str(Path(path).absolute())
    try:
        yield
    finally:
        if previous is None:
            os.environ.pop("MINARI_DATASETS_PATH", None)
        else:
            os.environ["MINARI_DATASETS_PATH"] = previous


def env_spec_of(ds: GraspDataset) -> gym.envs.registration.EnvSpec:
    """The registered spec of the store's env id with the store's env arguments."""
    env_id = ds.attrs["env_id"]
    try:
        spec = gym.spec(env_id)
    except gym.error.Error as err:
        raise ExportError(f"{ds.path}: env_id {env_id!r} is not a registered Gymnasium env") from err
    return dataclasses.replace(spec, kwargs={**spec.kwargs, **ds.attrs["env_kwargs"]})


def _episode(record: TrialRecord, episode_buffer: type) -> Any:
    scene = record.scene
    observation = rgbd_observation(scene.rgb, scene.depth)
    replay = {"scene": scene.scene} if set(scene.scene) == set(SCENE_KEYS) else None
    return episode_buffer(
        id=record.trial,
        seed=scene.seed,
        options=replay,
        observations=np.stack([observation, observation]),
        actions=record.action[None].copy(),
        rewards=[float(record.success)],
        terminations=[True],
        truncations=[False],
        infos={"depth": np.stack([scene.depth, scene.depth]), "mask": np.stack([scene.mask, scene.mask])},
    )


def _episode_metadata(record: TrialRecord) -> dict[str, Any]:
    scene = record.scene
    return {
        "trial": record.trial,
        "scene_row": record.scene_row,
        "collection_index": record.collection_index,
        "object": scene.object_name,
        "scene": canonical_json(scene.scene),
        "success": record.success,
        "failure_reason": record.failure_reason,
        "pixel": record.pixel,
        "theta": record.theta,
        "grasp_pose": record.grasp_pose,
        "lift_height": record.lift_height,
        "object_pose": scene.object_pose,
        "intrinsics": scene.intrinsics,
        "extrinsics": scene.extrinsics,
    }


def _chunks(records: Iterator[TrialRecord], size: int) -> Iterator[Sequence[TrialRecord]]:
    chunk: list[TrialRecord] = []
    for record in records:
        chunk.append(record)
        if len(chunk) == size:
            yield chunk
            chunk = []
    if chunk:
        yield chunk


def export_minari(store: str | os.PathLike, out: str | os.PathLike, dataset_id: str | None = None) -> Path:
    """Export the store file ``store`` as the Minari dataset ``dataset_id`` in the new datasets root ``out``
    (layout: docs/design/store.md). Returns ``out``.

    The store's env (its ``env_id`` and ``env_kwargs``) is built once, for its spaces and spec, so its objects
    must load here."""
    minari = _import_minari()
    from minari.dataset.minari_dataset import parse_dataset_id

    dataset_id = dataset_id if dataset_id is not None else f"grasp-features/{default_export_name(store)}-v0"
    try:
        parse_dataset_id(dataset_id)
    except (ValueError, TypeError) as err:
        raise ExportError(
            f"dataset_id: expected '(namespace/)name-v<version>' of letters, digits, '-' and '_', got {dataset_id!r}"
        ) from err
    with GraspDataset(store) as ds:
        if ds.num_trials == 0:
            raise ExportError(f"{ds.path}: the store has no trials to export")
        spec = env_spec_of(ds)
        expected = gym.spaces.Box(0, 255, (*ds.image_size, 4), np.uint8)
        policy = ds.attrs["collection"].get("policy", {})
        with staged_directory(out) as root, datasets_root(root), contextlib.closing(gym.make(spec)) as env:
            if env.observation_space != expected:
                raise ExportError(
                    f"{ds.path}: the env {spec.id} with {spec.kwargs} observes {env.observation_space}, "
                    f"but the store's images need {expected}"
                )
            dataset = None
            for chunk in _chunks(iter_trial_records(ds), CHUNK_TRIALS):
                buffers = [_episode(record, minari.data_collector.EpisodeBuffer) for record in chunk]
                if dataset is None:
                    with warnings.catch_warnings():
                        warnings.filterwarnings("ignore", message=_UNSET_METADATA, category=UserWarning)
                        dataset = minari.create_dataset_from_buffers(
                            dataset_id,
                            buffers,
                            env=env,
                            algorithm_name=policy.get("name", "unknown"),
                            description=f"Grasp trials of {ds.path.name} ({ds.num_scenes} scenes, {ds.num_trials} "
                            "trials), one one-step episode per trial; see "
                            "grasp_env.store.export.to_minari",
                            jpeg_encoding=False,
                        )
                else:
                    dataset.update_dataset_from_buffer(buffers)
                dataset.storage.update_episode_metadata([_episode_metadata(r) for r in chunk], [r.trial for r in chunk])
    return Path(out)
