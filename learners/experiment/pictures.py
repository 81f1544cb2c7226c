"""Feature pictures (the paper's Figs. 3 and 4): what the frozen CNNs respond to on a stored scene, clean and
with depth noise, and how their activations relate to the object and to the stored grasp trials.

Everything comes in as arguments (the store, the objects, the env's arguments, the backbones): this module reads
the store and renders through ``grasp_env`` (via :func:`learners.evaluation.closed_loop.make_env`), and draws nothing (the
figure is :func:`learners.experiment.figures.plot_feature_pictures`).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np
import torch
from torch.nn import functional as F

import learners.evaluation.closed_loop as ev
from learners.model.network import Backbone, preprocess_rgbd


def feature_map(backbone: Backbone, rgb: np.ndarray, depth: np.ndarray, depth_scale: float) -> np.ndarray:
    """The backbone's activations averaged over channels, upsampled bilinearly to the image (H, W) and scaled
    to [0, 1] over the image."""
    was_training = backbone.training
    backbone.eval()
    try:
        with torch.no_grad():
            features = backbone(preprocess_rgbd(rgb, depth, depth_scale))
    finally:
        backbone.train(was_training)
    activation = F.interpolate(features.mean(dim=1, keepdim=True), size=depth.shape, mode="bilinear",
                               align_corners=False)[0, 0].numpy().astype(np.float64)
    span = activation.max() - activation.min()
    return (activation - activation.min()) / span if span > 0 else np.zeros_like(activation)



def peak_statistics(activation: np.ndarray, mask: np.ndarray, pixels: np.ndarray, success: np.ndarray) -> dict:
    """How the activation relates to the object and to the grasp trials: its mean over the object, at the
    successful and at the failed trial pixels, the ratio success / object, and the distance (px) from the
    activation's maximum to the nearest successful trial."""
    height, width = activation.shape
    cols = np.minimum(np.floor(pixels[:, 0]).astype(int), width - 1)
    rows = np.minimum(np.floor(pixels[:, 1]).astype(int), height - 1)
    at = activation[rows, cols]
    on_object = float(activation[mask > 0].mean()) if mask.any() else math.nan
    peak_row, peak_col = np.unravel_index(int(np.argmax(activation)), activation.shape)
    good = pixels[success]
    distance = (float(np.min(np.hypot(good[:, 0] - (peak_col + 0.5), good[:, 1] - (peak_row + 0.5))))
                if len(good) else math.nan)
    return {"mean_on_object": on_object, "mean_at_successes": float(at[success].mean()) if success.any() else math.nan,
            "mean_at_failures": float(at[~success].mean()) if (~success).any() else math.nan,
            "success_to_object_ratio": (float(at[success].mean()) / on_object if success.any() and on_object > 0
                                        else math.nan),
            "peak_on_object": bool(mask[peak_row, peak_col] > 0), "peak_to_nearest_success_px": distance}



def compute_pictures(store: str | Path, objects: Sequence[str], backbones: Mapping[str, Backbone],
                     env_kwargs: Mapping[str, Any], depth_noise: float, noise_seed: int, depth_scale: float,
                     out_file: str | Path) -> dict[str, Any]:
    """For each of ``objects``: its scene in ``store`` with the most successful trials, as stored (clean) and
    rendered again with ``depth_noise`` (m; the env made from ``env_kwargs``, its noise seeded by ``noise_seed``);
    the feature map of every backbone on both (inputs scaled by ``depth_scale``). Saves the images, masks, trials
    and maps to ``out_file`` (``.npz``) and returns the statistics per panel (:func:`peak_statistics`)."""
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
            for variant, rgb, depth in (("clean", record.rgb, record.depth),
                                        ("noisy", observation[..., :3], info["depth"])):
                key = f"{name}_{variant}"
                arrays[f"{key}_rgb"], arrays[f"{key}_depth"] = rgb, depth
                arrays[f"{key}_mask"] = record.mask
                arrays[f"{key}_pixels"] = scene_trials.pixel.astype(np.float64)
                arrays[f"{key}_success"] = scene_trials.success.astype(bool)
                stats = {}
                for source, backbone in backbones.items():
                    activation = feature_map(backbone, rgb, depth, depth_scale)
                    arrays[f"{key}_{source}"] = activation
                    stats[source] = peak_statistics(activation, record.mask, arrays[f"{key}_pixels"],
                                                    arrays[f"{key}_success"])
                panels.append({"key": key, "object": name, "variant": variant, "scene_row": row,
                               "trials": len(scene_trials), "successes": int(scene_trials.success.sum()),
                               "depth_noise": depth_noise if variant == "noisy" else 0.0, "statistics": stats})
    np.savez_compressed(out_file, **arrays)
    return {"file": out_file.name, "sources": list(backbones), "panels": panels}
