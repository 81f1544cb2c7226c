"""Export a store file to a LeRobotDataset (format v3.0 of lerobot 0.4): :func:`export_lerobot`.

The export is written with lerobot's own API (``LeRobotDataset.create``, ``add_frame``, ``save_episode``,
``finalize``), locally only, and loads with ``LeRobotDataset(repo_id, root=out)``. Episode ``i`` is trial
``i`` of the store (store order), one frame long; its task is ``"grasp the <object>"``. The features:

- ``observation.images.rgb`` image (H, W, 3): the scene's RGB.
- ``observation.images.depth`` image (H, W, 3): the env's uint8 depth channel
  (:func:`grasp_env.conventions.encode_depth`, 1.4 mm steps) in all three channels, since LeRobot images are
  3-channel uint8; ``observation.depth`` float32 (H, W): the exact metric depth (m).
- ``observation.images.mask`` image (H, W, 3): the object's pixels, 1 on the object and 0 elsewhere (as the
  store has them) in all three channels. An image rather than a (H, W) array: LeRobot keeps statistics of an
  array per element and rewrites them all after every episode (for ``observation.depth`` alone, at 128 x 128,
  0.9 s of the 1.3 s an episode took under cProfile), of an image per channel. Images are PNG
  (``use_videos=False``): lossless.
- ``action`` float32 (3,): the stored normalised action ``[x, y, theta]``; ``next.reward`` float32 (1,):
  1.0 for a success, else 0.0; ``next.done`` bool (1,): always true; ``next.success`` bool (1,).
- ``grasp.pixel`` float32 (2,), ``grasp.theta`` float32 (1,), ``grasp.pose`` float64 (7,),
  ``grasp.lift_height`` float32 (1,), ``grasp.failure_reason`` string.
- ``object.name`` string, ``object.pose`` float64 (7,), ``scene.seed`` int64 (the scene's env reset seed),
  ``scene.row`` and ``scene.collection_index`` int64, ``scene.json`` string (the scene's replay record),
  ``camera.intrinsics`` float64 (3, 3), ``camera.extrinsics`` float64 (4, 4), ``trial.index`` int64.

LeRobotDataset hands images out as float32 tensors in [0, 1] (``round(255 * x)`` gives the stored uint8
exactly) and, like ``torch.tensor`` on Python floats, float64 features as float32 tensors; the exact float64
values are in ``dataset.hf_dataset.with_format(None)`` (the parquet columns, as Python floats).

lerobot needs its own torch (``lerobot`` 0.4 wants torch < 2.11); scripts/setup.sh makes ``.venv-lerobot``
for it. lerobot is imported when an export runs, never by ``import grasp_env``.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from grasp_env.conventions import encode_depth
from grasp_env.store.export.records import (ExportError, TrialRecord, default_export_name, iter_trial_records,
                                            missing_extra_error, staged_directory)
from grasp_env.store.reader import GraspDataset
from grasp_env.store.schema import canonical_json

#: Frames per second recorded in the dataset; nominal, since every episode is one frame.
FPS = 1
_LEROBOT_HINT = (", or use .venv-lerobot/bin/python, made by scripts/setup.sh (lerobot needs torch < 2.11, "
                 "which the project's venv does not have)")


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
                dataset = LeRobotDataset.create(repo_id, fps=FPS, features=lerobot_features(*ds.image_size),
                                                root=root, robot_type=robot, use_videos=False)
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
