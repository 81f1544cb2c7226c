"""Export a store file to a LeRobotDataset (format v3.0 of lerobot 0.4): :func:`export_lerobot`.

Episode ``i`` is trial ``i`` of the store, one frame long, written locally with lerobot's own API and loaded with
``LeRobotDataset(repo_id, root=out)``; images (RGB, the uint8 depth channel, the mask) are lossless PNG, the exact
metric depth and every trial and scene field are features of their own. lerobot needs its own torch
(``.venv-lerobot``, made by scripts/setup.sh) and is imported only when an export runs. The features and why they
are shaped so: docs/design/store.md.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from grasp_env.conventions import encode_depth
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

#: Frames per second recorded in the dataset; nominal, since every episode is one frame.
FPS = 1
_LEROBOT_HINT = (
    ", or use .venv-lerobot/bin/python, made by scripts/setup.sh (lerobot needs torch < 2.11, "
    "which the project's venv does not have)"
)


def lerobot_features(height: int, width: int) -> dict[str, dict[str, Any]]:
    """The LeRobot feature specification of an export of (height, width) images."""
    image = {"dtype": "image", "shape": (height, width, 3), "names": ["height", "width", "channels"]}
    plane = {"shape": (height, width), "names": ["height", "width"]}

    def vector(dtype: str, *names: str) -> dict[str, Any]:
        return {"dtype": dtype, "shape": (len(names),), "names": list(names)}

    return {
        "observation.images.rgb": image,
        "observation.images.depth": image,
        "observation.depth": {"dtype": "float32", **plane},
        "observation.images.mask": image,
        "action": vector("float32", "x", "y", "theta"),
        "next.reward": vector("float32", "reward"),
        "next.done": vector("bool", "done"),
        "next.success": vector("bool", "success"),
        "grasp.pixel": vector("float32", "u", "v"),
        "grasp.theta": vector("float32", "theta"),
        "grasp.pose": vector("float64", "x", "y", "z", "qx", "qy", "qz", "qw"),
        "grasp.lift_height": vector("float32", "lift_height"),
        "grasp.failure_reason": {"dtype": "string", "shape": (1,), "names": None},
        "object.name": {"dtype": "string", "shape": (1,), "names": None},
        "object.pose": vector("float64", "x", "y", "z", "qx", "qy", "qz", "qw"),
        "scene.seed": vector("int64", "seed"),
        "scene.row": vector("int64", "row"),
        "scene.collection_index": vector("int64", "collection_index"),
        "scene.json": {"dtype": "string", "shape": (1,), "names": None},
        "camera.intrinsics": {"dtype": "float64", "shape": (3, 3), "names": None},
        "camera.extrinsics": {"dtype": "float64", "shape": (4, 4), "names": None},
        "trial.index": vector("int64", "index"),
    }


def task_of(object_name: str) -> str:
    """The LeRobot task (language instruction) of a trial on ``object_name``."""
    return f"grasp the {object_name}"


def lerobot_frame(record: TrialRecord) -> dict[str, Any]:
    """The frame of one trial (the features of :func:`lerobot_features` and its task)."""
    scene = record.scene
    depth_channel = encode_depth(scene.depth)
    return {
        "observation.images.rgb": scene.rgb,
        "observation.images.depth": np.repeat(depth_channel[..., None], 3, axis=-1),
        "observation.depth": scene.depth,
        "observation.images.mask": np.repeat(scene.mask[..., None], 3, axis=-1),
        "action": record.action,
        "next.reward": np.array([float(record.success)], dtype=np.float32),
        "next.done": np.array([True]),
        "next.success": np.array([record.success]),
        "grasp.pixel": record.pixel,
        "grasp.theta": np.array([record.theta], dtype=np.float32),
        "grasp.pose": record.grasp_pose,
        "grasp.lift_height": np.array([record.lift_height], dtype=np.float32),
        "grasp.failure_reason": record.failure_reason,
        "object.name": scene.object_name,
        "object.pose": scene.object_pose,
        "scene.seed": np.array([scene.seed], dtype=np.int64),
        "scene.row": np.array([record.scene_row], dtype=np.int64),
        "scene.collection_index": np.array([record.collection_index], dtype=np.int64),
        "scene.json": canonical_json(scene.scene),
        "camera.intrinsics": scene.intrinsics,
        "camera.extrinsics": scene.extrinsics,
        "trial.index": np.array([record.trial], dtype=np.int64),
        "task": task_of(scene.object_name),
    }


def export_lerobot(store: str | os.PathLike, out: str | os.PathLike, repo_id: str | None = None) -> Path:
    """Export the store file ``store`` as a LeRobotDataset in the new directory ``out`` (see the module
    docstring for the features); ``repo_id`` (default ``grasp-features/<store name>``) names it, locally.
    Returns ``out``."""
    try:
        import datasets
        from lerobot.datasets.lerobot_dataset import LeRobotDataset
    except ImportError as err:
        raise missing_extra_error("lerobot", "lerobot", _LEROBOT_HINT) from err
    repo_id = repo_id if repo_id is not None else f"grasp-features/{default_export_name(store)}"
    with GraspDataset(store) as ds:
        if ds.num_trials == 0:
            raise ExportError(f"{ds.path}: the store has no trials to export")
        robot = ds.attrs["env_kwargs"].get("robot")
        bars_were_on = datasets.is_progress_bar_enabled()
        datasets.disable_progress_bars()  # save_episode would draw one bar per trial
        try:
            with staged_directory(out) as root:
                dataset = LeRobotDataset.create(
                    repo_id,
                    fps=FPS,
                    features=lerobot_features(*ds.image_size),
                    root=root,
                    robot_type=robot,
                    use_videos=False,
                )
                try:
                    for record in iter_trial_records(ds):
                        dataset.add_frame(lerobot_frame(record))
                        dataset.save_episode()
                finally:
                    dataset.finalize()
        finally:
            if bars_were_on:
                datasets.enable_progress_bars()
    return Path(out)
