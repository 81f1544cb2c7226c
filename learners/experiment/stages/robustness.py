"""The robustness stage: the final networks of ``robustness.methods`` evaluated again on the same held-out scenes
(the same reset seeds: the same object at the same pose) in envs made under ``robustness.randomization``, and,
with ``robustness.train_randomized``, the ``randomized`` network (joint training on the store collected under that
randomization) evaluated at nominal and randomized conditions; its report section and its targets."""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import learners.evaluation.closed_loop as ev
from learners.experiment.config import ExperimentConfig
from learners.experiment.context import RunContext
from learners.experiment.markdown import fmt, method_label
from learners.experiment.records import MethodResult, ScoreTable, Target
from learners.experiment.run_comparison import pooled_interval
from learners.experiment.stages.baselines import run_joint
from learners.experiment.stages.data import RandomizedStore
from learners.model.checkpoint import load_model

#: The method name of the network trained on the store collected under the randomization.
RANDOMIZED = "randomized"
#: The nominal network the randomized one is held to: its mean success@1 under the randomization at most this
#: far below ``joint``'s at nominal conditions.
JOINT_MARGIN = 0.03
#: ... and at most this far below its own at nominal conditions.
OWN_MARGIN = 0.02


@dataclass(frozen=True)
class RobustMethod:
    """One network at nominal and randomized conditions, on the same scenes.

    :param nominal: its score table on the nominal held-out scenes (the first ``scenes_per_object`` of each object).
    :param randomized: its score table on the same scenes under the randomization.
    :param outcomes: every randomized scene's trials.
    """

    nominal: ScoreTable
    randomized: ScoreTable
    outcomes: tuple[ev.SceneOutcome, ...]


@dataclass(frozen=True)
class RobustnessResult:
    """:param randomization: the env's randomization, ``default`` or its mapping as JSON text.
    :param scenes_per_object: held-out scenes per object.
    :param seeds: object -> the randomized scenes' reset seeds (the nominal scenes').
    :param methods: method -> its two evaluations (``randomized``: the network trained under randomization).
    :param randomized_network: the ``randomized`` network's evaluation on every nominal held-out scene, with its
        training history (None: ``robustness.train_randomized`` off).
    """

    randomization: str
    scenes_per_object: int
    seeds: Mapping[str, tuple[int, ...]]
    methods: Mapping[str, RobustMethod]
    randomized_network: MethodResult | None = None


def randomization_text(randomization: Any) -> str:
    """:param randomization: ``robustness.randomization`` (``default`` or a mapping).
    :returns: it as the result records it: the name, or the mapping as JSON text."""
    return randomization if isinstance(randomization, str) else json.dumps(randomization, sort_keys=True)


def first_scenes(method: MethodResult, scenes_per_object: int, k: int, objects: Sequence[str]) -> ScoreTable:
    """:param method: a method evaluated on the nominal held-out scenes (its outcomes recorded).
    :param scenes_per_object: how many of each object's first scenes to score.
    :param k: the proposals per scene.
    :param objects: the table's objects.
    :returns: its score table on those scenes alone."""
    outcomes = [o for o in method.outcomes or () if o.number < scenes_per_object]
    return ev.per_object_scores(outcomes, k, objects)


def run(ctx: RunContext, store: RandomizedStore | None) -> tuple[RobustnessResult | None, int]:
    """:param ctx: the run (the methods of ``robustness.methods`` recorded).
    :param store: the store collected under the randomization (None: no ``randomized`` network).
    :returns: the robustness evaluation (None: ``robustness`` names nothing to do) and the grasp trials it ran under
        the randomization (the ``randomized`` network's nominal evaluation runs on the run's runner)."""
    config, spec = ctx.config, ctx.config.robustness
    if not spec.active:
        return None, 0
    k, objects = config.evaluation.proposals, config.all_objects
    n = spec.scenes(config.evaluation)
    networks = {label: (ctx.methods[label], ctx.final_checkpoints[label]) for label in spec.methods}
    trained = None
    if store is not None:
        trained, final = run_joint(ctx, RANDOMIZED, Path(store.path))
        networks[RANDOMIZED] = (trained, final)
    env_kwargs = {
        "robot": config.evaluation.robot,
        "image_size": config.data.image_size,
        "randomization": spec.randomization,
    }
    out: dict[str, RobustMethod] = {}
    with (
        ctx.log.stage("robustness under randomization"),
        ev.TrialRunner({**env_kwargs, "objects": objects}, pool=ctx.runner.pool) as runner,
    ):
        scenes = ev.make_heldout_scenes(objects, n, config.evaluation.seed, env_kwargs)
        for label, (method, checkpoint) in networks.items():
            found = ev.evaluate_network(
                runner, load_model(checkpoint), scenes, k, **config.evaluation.proposal_options()
            )
            entry = RobustMethod(
                first_scenes(method, n, k, objects), ev.per_object_scores(found, k, objects), tuple(found)
            )
            out[label] = entry
            ctx.log(
                f"  {label}: mean success@1 {ev.mean_success_at(entry.nominal, 1):.3f} nominal, "
                f"{ev.mean_success_at(entry.randomized, 1):.3f} randomized"
            )
        trials = runner.trials_run
    seeds = {name: tuple(s.seed for s in scenes if s.object_name == name) for name in objects}
    return RobustnessResult(randomization_text(spec.randomization), n, seeds, out, trained), trials


def _means(table: ScoreTable, k: int) -> tuple[float, tuple[float, float]]:
    objects = ev.table_objects(table)
    return ev.mean_success_at(table, k, objects), pooled_interval(table, k, objects)


def robustness_markdown(result: RobustnessResult, config: ExperimentConfig) -> list[str]:
    """:param result: the stage's result.
    :param config: the run's configuration.
    :returns: the section of the networks' nominal and randomized scores side by side, and their drop."""
    k = config.evaluation.proposals
    md = [
        "## Robustness under domain randomization",
        "",
        f"Each network below is evaluated again on the first {result.scenes_per_object} held-out scenes of every "
        "object, with the same reset seeds as the nominal evaluation (the same object at the same pose), in envs "
        f"made with `randomization={result.randomization}` (grasp_env.sim.randomization: masses, frictions, "
        "colours, table, camera pose, depth noise, light), with the evaluation's proposal options."
        + (
            f" `{RANDOMIZED}` is joint training on the run's collection made again under that randomization."
            if RANDOMIZED in result.methods
            else ""
        )
        + " Mean over the objects, 95% Wilson interval pooled over the scenes; the drop is nominal minus randomized.",
        "",
        f"| method | nominal s@1 | 95% CI | randomized s@1 | 95% CI | drop s@1 | nominal s@{k} | 95% CI "
        f"| randomized s@{k} | 95% CI | drop s@{k} |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for label, entry in result.methods.items():
        cells = []
        for kk in (1, k):
            (nominal, low_n), (randomized, low_r) = _means(entry.nominal, kk), _means(entry.randomized, kk)
            cells += [
                fmt(nominal),
                f"[{low_n[0]:.2f}, {low_n[1]:.2f}]",
                fmt(randomized),
                f"[{low_r[0]:.2f}, {low_r[1]:.2f}]",
                fmt(nominal - randomized),
            ]
        md.append(f"| {method_label(label)} | " + " | ".join(cells) + " |")
    return md + [""]


def robustness_targets(result: RobustnessResult, methods: Mapping[str, MethodResult], k: int) -> list[Target]:
    """The ``randomized`` network's mean success@1 under the randomization against ``joint``'s at nominal conditions
    (at most :data:`JOINT_MARGIN` below, on the same scenes) and against its own nominal figure (at most
    :data:`OWN_MARGIN` below); each nominal network's drop, reported without a threshold.

    :param result: the stage's result.
    :param methods: the run's methods (``joint``'s nominal outcomes).
    :param k: the proposals per scene.
    :returns: the targets (the ``randomized`` ones only when that network was trained)."""
    out: list[Target] = []
    n = result.scenes_per_object
    for label, entry in result.methods.items():
        if label == RANDOMIZED:
            continue
        nominal, randomized = ev.mean_success_at(entry.nominal, 1), ev.mean_success_at(entry.randomized, 1)
        out.append(
            Target(
                f"{label}: drop of mean success@1 under the randomization",
                nominal - randomized,
                "no target",
                None,
                f"nominal {nominal:.3f}, randomized {randomized:.3f}",
            )
        )
    trained = result.methods.get(RANDOMIZED)
    if trained is None:
        return out
    randomized, own = ev.mean_success_at(trained.randomized, 1), ev.mean_success_at(trained.nominal, 1)
    if "joint" in methods:
        objects = ev.table_objects(trained.nominal)
        joint = ev.mean_success_at(first_scenes(methods["joint"], n, k, objects), 1)
        out.append(
            Target(
                f"{RANDOMIZED}: mean success@1 under the randomization within {JOINT_MARGIN} of joint's at nominal "
                "conditions",
                randomized - joint,
                f">= -{JOINT_MARGIN}",
                randomized - joint >= -JOINT_MARGIN - 1e-9,
                f"{RANDOMIZED} under the randomization {randomized:.3f}, joint nominal {joint:.3f}",
            )
        )
    out.append(
        Target(
            f"{RANDOMIZED}: mean success@1 under the randomization no more than {OWN_MARGIN} below its own nominal",
            randomized - own,
            f">= -{OWN_MARGIN}",
            randomized - own >= -OWN_MARGIN - 1e-9,
            f"randomized {randomized:.3f}, nominal {own:.3f}",
        )
    )
    return out
