"""The feature-pictures stage: what the frozen CNNs respond to on a stored scene of each of ``pictures.objects``,
clean and with depth noise (:mod:`learners.experiment.pictures`); also its report section and figure."""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

import learners.experiment.figures as fig
from learners.experiment.config import ExperimentConfig
from learners.experiment.context import RunContext
from learners.experiment.markdown import fmt
from learners.experiment.pictures import PicturesResult, compute_pictures
from learners.experiment.stages.feature_sources import SOURCE_LABELS


def run(ctx: RunContext, backbones: Mapping[str, Any], env_kwargs: Mapping[str, Any]) -> PicturesResult | None:
    """:param ctx: the run.
    :param backbones: source -> its CNN.
    :param env_kwargs: the GraspTuple-v0 arguments of the noisy render.
    :returns: the pictures, saved to ``features.npz`` in the run's folder (None: no object configured)."""
    config = ctx.config
    if not config.pictures.objects:
        return None
    with ctx.log.stage("feature pictures"):
        return compute_pictures(
            ctx.store,
            config.pictures.objects,
            backbones,
            env_kwargs,
            config.pictures.depth_noise,
            noise_seed=config.evaluation.seed,
            depth_scale=config.model_config.depth_scale,
            out_file=ctx.run_dir / "features.npz",
        )


def pictures_figures(pictures: PicturesResult, run_dir: Path) -> dict[str, str]:
    """Draw the feature pictures from their ``.npz`` file.

    :param pictures: the pictures.
    :param run_dir: the run's folder (the ``.npz`` file's and the PNG's).
    :returns: figure name -> file name."""
    with np.load(run_dir / pictures.file) as arrays:
        fig.plot_feature_pictures(pictures, dict(arrays), run_dir / "feature_pictures.png", labels=SOURCE_LABELS)
    return {"feature_pictures": "feature_pictures.png"}


def pictures_markdown(pictures: PicturesResult, config: ExperimentConfig, figures: Mapping[str, str]) -> list[str]:
    """:param pictures: the pictures.
    :param config: the run's configuration.
    :param figures: the report's figure files by name.
    :returns: the section of the feature maps' statistics and their figure."""
    md = [
        "## Feature pictures (Figs. 3 and 4)",
        "",
        "The channel mean of the last CNN block (what the FCC reads), upsampled to the image and scaled to [0, 1], "
        "on the stored scene of each object with the most successful trials, clean and with depth noise "
        f"(sigma {config.pictures.depth_noise} m). `succ/object` = mean activation at the "
        "successful trial pixels / mean over the object: above 1 means the activations peak where grasps "
        "succeed.",
        "",
        "| scene | source | succ/object | at failures / object | peak on object | peak to nearest success (px) |",
        "|---|---|---|---|---|---|",
    ]
    for panel in pictures.panels:
        for source, s in panel.statistics.items():
            fail = s.mean_at_failures / s.mean_on_object if s.mean_on_object else math.nan
            md.append(
                f"| {panel.key} ({panel.successes}/{panel.trials} successes) | {source} | "
                f"{fmt(s.success_to_object_ratio)} | {fmt(fail)} | {s.peak_on_object} | "
                f"{fmt(s.peak_to_nearest_success_px, 1)} |"
            )
    md += [""]
    if "feature_pictures" in figures:
        md += [f"![features]({figures['feature_pictures']})", ""]
    return md
