"""The generated-objects stage: the final networks of ``generated.methods`` and the run's policy baselines
zero-shot on procedurally generated objects nothing was trained on (their own held-out scenes), and its report
section."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import learners.evaluation.closed_loop as ev
from learners.experiment.config import ExperimentConfig
from learners.experiment.context import RunContext
from learners.experiment.markdown import fmt, method_label
from learners.experiment.records import ScoreTable
from learners.experiment.run_comparison import pooled_interval
from learners.experiment.stages.baselines import policy_baseline
from learners.model.checkpoint import load_model


@dataclass(frozen=True)
class GeneratedResult:
    """:param family: the generated family (``generated.objects``).
    :param objects: its objects.
    :param scenes_per_object: held-out scenes per object.
    :param methods: method -> its score table (networks first, then the policy baselines).
    :param outcomes: method -> every scene's trials.
    :param disjoint_from_training: the scenes' check against the training store
        (:func:`learners.evaluation.closed_loop.check_heldout_against_training`).
    """

    family: str
    objects: tuple[str, ...]
    scenes_per_object: int
    methods: Mapping[str, ScoreTable]
    outcomes: Mapping[str, tuple[ev.SceneOutcome, ...]]
    disjoint_from_training: Mapping[str, Any]


def run(ctx: RunContext) -> tuple[GeneratedResult | None, int]:
    """:param ctx: the run (the methods of ``generated.methods`` recorded).
    :returns: the zero-shot scores (None: ``generated.scenes_per_object`` is 0) and the grasp trials run.
    :raises ValueError: when the family shares an object with the run's training objects."""
    config, spec = ctx.config, ctx.config.generated
    if not spec.scenes_per_object:
        return None, 0
    objects = spec.members()
    trained = sorted(set(objects) & set(config.all_objects))
    if trained:
        raise ValueError(
            f"generated.objects {spec.objects!r}: {trained} are also trained on; pick a family "
            "disjoint from simple_objects and complex_objects"
        )
    k = config.evaluation.proposals
    env_kwargs = {"robot": config.evaluation.robot, "image_size": config.data.image_size}
    methods: dict[str, ScoreTable] = {}
    outcomes: dict[str, tuple[ev.SceneOutcome, ...]] = {}
    with (
        ctx.log.stage("generated objects"),
        ev.TrialRunner({**env_kwargs, "objects": objects}, pool=ctx.runner.pool) as runner,
    ):
        scenes = ev.make_heldout_scenes(objects, spec.scenes_per_object, config.evaluation.seed, env_kwargs)
        disjoint = ev.check_heldout_against_training(scenes, [ctx.store])
        for label in spec.methods:
            model = load_model(ctx.final_checkpoints[label])
            found = ev.evaluate_network(runner, model, scenes, k, **config.evaluation.proposal_options())
            methods[label], outcomes[label] = ev.per_object_scores(found, k, objects), tuple(found)
        for name in ("analytic", "quasi_random"):
            if name in config.baselines:
                methods[name], found = policy_baseline(config, name, runner, scenes, objects)
                outcomes[name] = tuple(found)
        for label, table in methods.items():
            ctx.log(
                f"  {label} on {len(objects)} generated objects: mean success@1 "
                f"{ev.mean_success_at(table, 1):.3f}, success@{k} {ev.mean_success_at(table, k):.3f}"
            )
        trials = runner.trials_run
    return GeneratedResult(spec.objects, tuple(objects), spec.scenes_per_object, methods, outcomes, disjoint), trials


def generated_markdown(generated: GeneratedResult, config: ExperimentConfig) -> list[str]:
    """:param generated: the stage's result.
    :param config: the run's configuration.
    :returns: the section of the methods' zero-shot scores on the generated objects."""
    k = config.evaluation.proposals
    methods = generated.methods
    objects = list(generated.objects)
    md = [
        "## Generated objects, zero-shot",
        "",
        f"{len(objects)} procedurally generated objects (`{generated.family}`, grasp_env.objects.generated), "
        f"never trained on; {generated.scenes_per_object} held-out scenes each (reset seeds from the evaluation "
        "seed and each object's name, checked disjoint from the training store). Mean over the objects, 95% Wilson "
        "interval pooled over the scenes:",
        "",
        f"| method | mean s@1 | 95% CI | mean s@{k} | 95% CI | lowest object s@1 |",
        "|---|---|---|---|---|---|",
    ]
    for label, table in methods.items():
        worst = min(objects, key=lambda n: table[n]["success_at"][0])
        low1, low_k = (pooled_interval(table, kk, objects) for kk in (1, k))
        md.append(
            f"| {method_label(label)} | {fmt(ev.mean_success_at(table, 1))} | [{low1[0]:.2f}, "
            f"{low1[1]:.2f}] | {fmt(ev.mean_success_at(table, k))} | [{low_k[0]:.2f}, {low_k[1]:.2f}] | "
            f"{worst} {table[worst]['success_at'][0]:.2f} |"
        )
    md += [
        "",
        f"Per object, success@1 / success@{k}:",
        "",
        "| object | " + " | ".join(method_label(m) for m in methods) + " |",
        "|---" * (len(methods) + 1) + "|",
    ]
    for name in objects:
        md.append(
            f"| {name} | "
            + " | ".join(
                f"{t[name]['success_at'][0]:.2f} / {t[name]['success_at'][k - 1]:.2f}" for t in methods.values()
            )
            + " |"
        )
    return md + [""]
