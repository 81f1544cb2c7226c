"""The baseline stages beside the continual strategies: joint training on every object and the collector's
policies (quasi-random: ``proposals`` draws per scene; analytic principal axis: its one deterministic grasp)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import learners.evaluation.closed_loop as ev
from learners.experiment.config import ExperimentConfig
from learners.experiment.context import RunContext
from learners.experiment.records import MethodResult, ScoreTable
from learners.experiment.stages.training import train_and_evaluate

#: The policy baselines, in the order they run.
POLICY_BASELINES = ("quasi_random", "analytic")


def run_joint(ctx: RunContext, label: str = "joint", store: Path | None = None) -> tuple[MethodResult, Path]:
    """:param ctx: the run.
    :param label: the network's name (``joint``; ``randomized`` on the store collected under randomization).
    :param store: the store it trains on (None: the run's single-object store).
    :returns: the evaluation of ``label`` (one baseline task on every object, ``baseline_epochs``, evaluated on
        the nominal held-out scenes) and its final checkpoint."""
    config = ctx.config
    return train_and_evaluate(
        ctx,
        label,
        {"name": f"{label}_all", "mode": "baseline", "objects": config.all_objects, "epochs": config.baseline_epochs},
        store=store,
    )


def policy_baseline(
    config: ExperimentConfig,
    name: str,
    runner: ev.TrialRunner,
    scenes: Sequence[ev.HeldOutScene],
    objects: Sequence[str],
) -> tuple[ScoreTable, list[ev.SceneOutcome]]:
    """:param config: the run's configuration (proposals, evaluation seed).
    :param name: ``quasi_random`` or ``analytic``.
    :param runner: the trial runner of ``scenes``.
    :param scenes: held-out scenes.
    :param objects: their objects, the table's rows.
    :returns: the policy's score table (its description under ``_policy``) and the scenes' outcomes."""
    from grasp_env.collection.policies import GraspPolicy, PrincipalAxisPolicy, QuasiRandomPolicy

    k = config.evaluation.proposals
    baselines: dict[str, tuple[GraspPolicy, int]] = {
        "quasi_random": (QuasiRandomPolicy(), k),
        "analytic": (PrincipalAxisPolicy(), 1),
    }
    policy, draws = baselines[name]
    outcomes = runner.run(scenes, ev.policy_actions(policy, scenes, draws, config.evaluation.seed), k)
    table: dict[str, Any] = ev.per_object_scores(outcomes, k, objects)
    table["_policy"] = {**policy.describe(), "proposals_per_scene": draws}
    return table, outcomes


def run_policy_baselines(ctx: RunContext) -> dict[str, MethodResult]:
    """:param ctx: the run.
    :returns: the evaluation of each policy baseline named in ``baselines``, in :data:`POLICY_BASELINES` order."""
    config = ctx.config
    out: dict[str, MethodResult] = {}
    for name in POLICY_BASELINES:
        if name not in config.baselines:
            continue
        with ctx.log.stage(f"{name} evaluation"):
            table, outcomes = policy_baseline(config, name, ctx.runner, ctx.scenes, config.all_objects)
        out[name] = MethodResult(table, tuple(outcomes))
    return out
