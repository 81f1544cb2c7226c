"""Feature pictures (the paper's Figs. 3 and 4): what the frozen CNNs respond to on a stored scene, clean and
with depth noise, and how their activations relate to the object and to the stored grasp trials.

Everything comes in as arguments (the store, the objects, the env's arguments, the backbones): this module reads
the store and renders through ``grasp_env`` (via :func:`learners.evaluation.closed_loop.make_env`), and draws
nothing (the figure is :func:`learners.experiment.figures.plot_feature_pictures`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch.nn import functional as F

import learners.evaluation.closed_loop as ev
from learners.model.network import Backbone, preprocess_rgbd


@dataclass(frozen=True)
class PeakStatistics:
    """How a feature map relates to the object and to the grasp trials on its scene.

    :param mean_on_object: the mean activation over the object's mask.
    :param mean_at_successes: the mean at the successful trials' pixels (NaN: none).
    :param mean_at_failures: the mean at the failed trials' pixels (NaN: none).
    :param success_to_object_ratio: ``mean_at_successes / mean_on_object`` (NaN: undefined).
    :param peak_on_object: whether the activation's maximum lies on the object.
    :param peak_to_nearest_success_px: the distance (pixels) from the maximum to the nearest successful trial
        (NaN: none).
    """

    mean_on_object: float
    mean_at_successes: float
    mean_at_failures: float
    success_to_object_ratio: float
    peak_on_object: bool
    peak_to_nearest_success_px: float


@dataclass(frozen=True)
class PicturePanel:
    """One render of one object.

    :param key: ``<object>_<variant>``, the prefix of its arrays in the ``.npz`` file.
    :param object: the object.
    :param variant: ``clean`` (as stored) or ``noisy`` (rendered again with depth noise).
    :param scene_row: the scene's row in the store.
    :param trials: the scene's stored trials.
    :param successes: how many succeeded.
    :param depth_noise: the render's depth noise (m).
    :param statistics: source -> its feature map's statistics.
    """

    key: str
    object: str
    variant: str
    scene_row: int
    trials: int
    successes: int
    depth_noise: float
    statistics: Mapping[str, PeakStatistics]


@dataclass(frozen=True)
class PicturesResult:
    """:param file: the ``.npz`` file of the images, masks, trials and maps (in the run's folder).
    :param sources: the feature sources shown.
    :param panels: each object clean, then noisy."""

    file: str
    sources: tuple[str, ...]
    panels: tuple[PicturePanel, ...]


def feature_map(backbone: Backbone, rgb: np.ndarray, depth: np.ndarray, depth_scale: float) -> np.ndarray:
    """:param backbone: a CNN.
    :param rgb: the image (H, W, 3), uint8.
    :param depth: its depth (H, W), metres.
    :param depth_scale: metres of height that map to 1 in the depth channel.
    :returns: the backbone's activations averaged over channels, upsampled bilinearly to (H, W) and scaled to
        [0, 1] over the image (zero where they are constant)."""
    was_training = backbone.training
    backbone.eval()
    try:
        with torch.no_grad():
            features = backbone(preprocess_rgbd(rgb, depth, depth_scale))
    finally:
        backbone.train(was_training)
    activation = (
        F.interpolate(features.mean(dim=1, keepdim=True), size=depth.shape, mode="bilinear", align_corners=False)[0, 0]
        .numpy()
        .astype(np.float64)
    )
    span = activation.max() - activation.min()
    return (activation - activation.min()) / span if span > 0 else np.zeros_like(activation)


def peak_statistics(
    activation: np.ndarray, mask: np.ndarray, pixels: np.ndarray, success: np.ndarray
) -> PeakStatistics:
    """:param activation: a feature map (H, W).
    :param mask: the object's mask (H, W), non-zero on the object.
    :param pixels: the trials' pixels (N, 2), (column, row).
    :param success: the trials' outcomes (N,), bool.
    :returns: how the activation relates to the object and to the trials."""
    height, width = activation.shape
    cols = np.minimum(np.floor(pixels[:, 0]).astype(int), width - 1)
    rows = np.minimum(np.floor(pixels[:, 1]).astype(int), height - 1)
    at = activation[rows, cols]
    on_object = float(activation[mask > 0].mean()) if mask.any() else math.nan
    peak_row, peak_col = np.unravel_index(int(np.argmax(activation)), activation.shape)
    good = pixels[success]
    distance = (
        float(np.min(np.hypot(good[:, 0] - (peak_col + 0.5), good[:, 1] - (peak_row + 0.5)))) if len(good) else math.nan
    )
    return PeakStatistics(
        on_object,
        float(at[success].mean()) if success.any() else math.nan,
        float(at[~success].mean()) if (~success).any() else math.nan,
        (float(at[success].mean()) / on_object if success.any() and on_object > 0 else math.nan),
        bool(mask[peak_row, peak_col] > 0),
        distance,
    )


def compute_pictures(
    store: str | Path,
    objects: Sequence[str],
    backbones: Mapping[str, Backbone],
    env_kwargs: Mapping[str, Any],
    depth_noise: float,
    noise_seed: int,
    depth_scale: float,
    out_file: str | Path,
) -> PicturesResult:
    """For each of ``objects``: its scene in ``store`` with the most successful trials, as stored (clean) and
    rendered again with depth noise; the feature map of every backbone on both. Saves the images, masks, trials
    and maps to ``out_file``.

    :param store: a store.
    :param objects: the objects shown.
    :param backbones: source -> its CNN.
    :param env_kwargs: the GraspTuple-v0 arguments of the noisy render.
    :param depth_noise: the noisy render's depth noise (m).
    :param noise_seed: its seed.
    :param depth_scale: metres of height that map to 1 in the depth channel.
    :param out_file: the ``.npz`` file written.
    :returns: the panels and their statistics.
    :raises ValueError: when an object has no scene in the store."""
    from grasp_env.store import GraspDataset

    out_file = Path(out_file)
    arrays: dict[str, np.ndarray] = {}
    panels = []
    with GraspDataset(store) as dataset:
        trials = dataset.trials()
        for name in objects:
            rows = dataset.scenes_of_object(name)
            if len(rows) == 0:
                raise ValueError(f"pictures.objects: {name!r} has no scenes in {store}")
            counts = [int(trials.success[trials.scene_index == r].sum()) for r in rows]
            row = int(rows[int(np.argmax(counts))])
            record = dataset.scene(row)
            scene_trials = dataset.trials_for_scene(row)
            env = ev.make_env({**env_kwargs, "objects": [name], "depth_noise": depth_noise})
            try:
                env.reset(seed=noise_seed)  # seeds the noise
                observation, info = env.reset(options={"scene": record.scene})
            finally:
                env.close()
            for variant, rgb, depth in (
                ("clean", record.rgb, record.depth),
                ("noisy", observation[..., :3], info["depth"]),
            ):
                key = f"{name}_{variant}"
                arrays[f"{key}_rgb"], arrays[f"{key}_depth"] = rgb, depth
                arrays[f"{key}_mask"] = record.mask
                arrays[f"{key}_pixels"] = scene_trials.pixel.astype(np.float64)
                arrays[f"{key}_success"] = scene_trials.success.astype(bool)
                stats: dict[str, PeakStatistics] = {}
                for source, backbone in backbones.items():
                    activation = feature_map(backbone, rgb, depth, depth_scale)
                    arrays[f"{key}_{source}"] = activation
                    stats[source] = peak_statistics(
                        activation, record.mask, arrays[f"{key}_pixels"], arrays[f"{key}_success"]
                    )
                panels.append(
                    PicturePanel(
                        key,
                        name,
                        variant,
                        row,
                        len(scene_trials),
                        int(scene_trials.success.sum()),
                        depth_noise if variant == "noisy" else 0.0,
                        stats,
                    )
                )
    np.savez_compressed(out_file, allow_pickle=False, **arrays)  # plain numbers: nothing to pickle
    return PicturesResult(out_file.name, tuple(backbones), tuple(panels))
