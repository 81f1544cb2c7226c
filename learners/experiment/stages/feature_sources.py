"""The feature-source stage: each source's CNN frozen (the Grasping Features: strategy B's baseline CNN; visual
features: the same CNN trained for classification + segmentation on the same renders; random: the CNN at its
initialisation) and a fresh FCC trained for grasping the complex objects with each trial budget; also its
report section, learning-curve figure and targets."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

import learners.evaluation.closed_loop as ev
import learners.experiment.figures as fig
from learners.experiment.context import RunContext
from learners.experiment.markdown import fmt
from learners.experiment.records import ScoreTable, Target
from learners.model.checkpoint import load_backbone
from learners.model.data import GraspSceneDataset, scenes_in_store, split_by_scene
from learners.model.visual import (
    VisualTrainConfig,
    describe,
    graspnet_with_backbone,
    load_recognition_data,
    train_recognition,
)
from learners.training.train import train_task

#: The sources' names in the report.
SOURCE_LABELS = {"grasping": "Grasping Features", "visual": "Visual features", "random": "Random features"}
#: The seed offset (from ``train.seed``) of the FCC's initialisation and of the random CNN.
FCC_SEED_OFFSET = 7919


@dataclass(frozen=True)
class CurvePoint:
    """One FCC of a learning curve.

    :param trials_per_object: its trial budget per new object.
    :param train_trials: the trials it trained on.
    :param train_scenes: the scenes they came from.
    :param mean_success_at: mean success@1..k over the new objects.
    :param per_object: its score table.
    """

    trials_per_object: int
    train_trials: int
    train_scenes: int
    mean_success_at: tuple[float, ...]
    per_object: ScoreTable


@dataclass(frozen=True)
class FeatureSourcesResult:
    """:param new_objects: the objects the FCCs learn (the complex ones).
    :param pretraining_objects: the objects the grasping and visual CNNs were trained on (the simple ones).
    :param trials_per_object: the trial budgets.
    :param epochs: each FCC's epochs.
    :param curves: source -> its learning curve, one point per budget.
    :param visual_training: the visual pretraining (:func:`learners.model.visual.describe` and its ``scenes``;
        None: not trained)."""

    new_objects: tuple[str, ...]
    pretraining_objects: tuple[str, ...]
    trials_per_object: tuple[int, ...]
    epochs: int
    curves: Mapping[str, tuple[CurvePoint, ...]]
    visual_training: Mapping[str, Any] | None = None


def first_scenes(store: Path, objects: Sequence[str], trials_per_object: int, trials_per_scene: int) -> list:
    """:param store: a store.
    :param objects: object names.
    :param trials_per_object: the trials wanted per object.
    :param trials_per_scene: the store's trials per scene.
    :returns: the first ``ceil(trials_per_object / trials_per_scene)`` stored scenes of each object (collection
        order).
    :raises ValueError: when an object has fewer scenes."""
    per_object = math.ceil(trials_per_object / trials_per_scene)
    refs = scenes_in_store([store], objects)
    chosen = []
    for name in objects:
        group = [r for r in refs if r.object_name == name]
        if len(group) < per_object:
            raise ValueError(f"{name}: {trials_per_object} trials need {per_object} scenes, the store has {len(group)}")
        chosen += group[:per_object]
    return chosen


def run(ctx: RunContext, checkpoints: Mapping[str, list[Path]]) -> tuple[FeatureSourcesResult | None, dict[str, Any]]:
    """:param ctx: the run.
    :param checkpoints: strategy -> its checkpoint after each task.
    :returns: the comparison (None: no source configured) and source -> its CNN (for the feature pictures;
        the visual CNN is also trained when pictures are configured)."""
    config = ctx.config
    spec = config.feature_sources
    model_cfg, train_cfg = config.model_config, config.train_config
    new_objects = list(config.complex_objects)
    base_objects = list(config.simple_objects)
    backbones: dict[str, Any] = {}
    visual_training = None
    if "B" in checkpoints:
        backbones["grasping"] = load_backbone(checkpoints["B"][0])
    if "visual" in spec.sources or config.pictures.objects:
        with ctx.log.stage("visual pretraining"):
            train_refs, _ = split_by_scene(
                scenes_in_store([ctx.store], base_objects), config.val_fraction, seed=train_cfg.seed
            )
            recognition = load_recognition_data([(r.path, r.index) for r in train_refs], model_cfg)
            visual_cfg = VisualTrainConfig(
                epochs=spec.visual_epochs, batch_size=spec.visual_batch_size, lr=train_cfg.lr, seed=train_cfg.seed
            )
            net, history = train_recognition(recognition, model_cfg, visual_cfg)
            backbones["visual"] = net.backbone
            visual_training = {**describe(visual_cfg, recognition.classes, history), "scenes": len(recognition.labels)}
    k = config.evaluation.proposals
    curves: dict[str, tuple[CurvePoint, ...]] = {}
    for source in spec.sources:
        curve = []
        with ctx.log.stage(f"feature source {source}"):
            for n in spec.trials_per_object:
                refs = first_scenes(ctx.store, new_objects, n, config.data.trials_per_scene)
                data = GraspSceneDataset(refs, model_cfg, augment=config.augment, seed=train_cfg.seed).preload()
                model = graspnet_with_backbone(
                    model_cfg,
                    backbones.get(source) if source != "random" else None,
                    seed=train_cfg.seed + FCC_SEED_OFFSET,
                )
                fcc_cfg = dataclasses.replace(train_cfg, epochs=spec.epochs)
                train_task(model, data, None, "transfer", fcc_cfg, task_name=f"{source}_{n}")
                table, _ = ctx.evaluate_model(model, new_objects)
                curve.append(
                    CurvePoint(
                        n,
                        data.num_trials(),
                        len(data),
                        tuple(ev.mean_success_at(table, kk) for kk in range(1, k + 1)),
                        table,
                    )
                )
                ctx.log(f"  {source} features, {n} trials/object: mean success@{k} {curve[-1].mean_success_at[-1]:.3f}")
        curves[source] = tuple(curve)
    if "random" in spec.sources:
        backbones["random"] = graspnet_with_backbone(model_cfg, None, seed=train_cfg.seed + FCC_SEED_OFFSET).backbone
    if not spec.sources:
        return None, backbones
    return FeatureSourcesResult(
        tuple(new_objects), tuple(base_objects), tuple(spec.trials_per_object), spec.epochs, curves, visual_training
    ), backbones


def feature_source_targets(fs: FeatureSourcesResult, k: int) -> list[Target]:
    """:param fs: the comparison.
    :param k: the proposals per scene.
    :returns: whether the Grasping Features beat each other source at the largest budget (mean success@k)."""
    out: list[Target] = []
    if "grasping" in fs.curves:
        top = fs.curves["grasping"][-1]
        gf = top.mean_success_at[k - 1]
        for other in ("visual", "random"):
            if other in fs.curves:
                o = fs.curves[other][-1].mean_success_at[k - 1]
                out.append(
                    Target(
                        f"Grasping Features beat {other} features at {top.trials_per_object} trials per new object",
                        gf - o,
                        "GF - other > 0",
                        gf > o,
                        f"GF {gf:.3f}, {other} {o:.3f}",
                    )
                )
    return out


def feature_source_curves(fs: FeatureSourcesResult, k: int) -> list[fig.Curve]:
    """:param fs: the comparison.
    :param k: the proposals per scene.
    :returns: each source's learning curve: mean success@k on the new objects against trials per new object,
        with the mean of the per-object Wilson bounds as a band."""
    curves = []
    for source, curve in fs.curves.items():
        bounds = [
            [np.mean([row["ci95"][k - 1][side] for row in c.per_object.values()]) for c in curve] for side in (0, 1)
        ]
        curves.append(
            fig.Curve(
                SOURCE_LABELS.get(source, source),
                [c.trials_per_object for c in curve],
                [c.mean_success_at[k - 1] for c in curve],
                band=(bounds[0], bounds[1]),
            )
        )
    return curves


def feature_source_figures(fs: FeatureSourcesResult, k: int, run_dir: Path) -> dict[str, str]:
    """Draw the learning curves (none without a curve).

    :param fs: the comparison.
    :param k: the proposals per scene.
    :param run_dir: the folder the PNG goes to.
    :returns: figure name -> file name."""
    if not fs.curves:
        return {}
    panel = "Frozen CNN features, FCC trained on\n" + ", ".join(fs.new_objects)
    fig.plot_learning_curves(
        {panel: feature_source_curves(fs, k)},
        run_dir / "learning_curves.png",
        xlabel="trials per new object (FCC training)",
        ylabel=f"mean success@{k} on new objects",
    )
    return {"learning_curves": "learning_curves.png"}


def feature_sources_markdown(fs: FeatureSourcesResult, k: int, figures: Mapping[str, str]) -> list[str]:
    """:param fs: the comparison.
    :param k: the proposals per scene.
    :param figures: the report's figure files by name.
    :returns: the section of the mean success on the new objects per source and trial budget."""
    sizes = fs.trials_per_object
    md = [
        "## Feature sources (the paper's central claim)",
        "",
        f"Each CNN is frozen and a fresh FCC (same initialisation) is trained for grasping the new objects "
        f"({', '.join(fs.new_objects)}) for {fs.epochs} epochs with the first scenes of each object in the "
        f"store; evaluated closed loop on their held-out scenes. Sources: Grasping Features = strategy B's "
        f"baseline CNN (trained for grasping {', '.join(fs.pretraining_objects)}); visual features = the same "
        "CNN trained for object classification + segmentation (simulator labels) on the same renders; random = "
        "the CNN at its initialisation.",
        "",
        "| source | " + " | ".join(f"{n} trials/object" for n in sizes) + " |",
        "|---" * (len(sizes) + 1) + "|",
    ]
    for source, curve in fs.curves.items():
        md.append(
            f"| {SOURCE_LABELS.get(source, source)} | "
            + " | ".join(
                f"{c.mean_success_at[k - 1]:.3f} (s@1 {c.mean_success_at[0]:.2f}; {c.train_trials} trials)"
                for c in curve
            )
            + " |"
        )
    md += ["", f"Cells: mean success@{k} over the new objects (mean s@1; trials actually used in total)."]
    if fs.visual_training is not None:
        final = fs.visual_training["final"]
        md += [
            "",
            f"Visual pretraining: {fs.visual_training['scenes']} scenes, classes "
            f"{fs.visual_training['classes']}, final training accuracy {fmt(final.get('accuracy', math.nan))}, "
            f"mask IoU {fmt(final.get('mask_iou', math.nan))}.",
        ]
    md += [""]
    if "learning_curves" in figures:
        md += [f"![learning curves]({figures['learning_curves']})", ""]
    return md
