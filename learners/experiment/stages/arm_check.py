"""The arm-check stage: the final networks of ``evaluation.arm_check`` run again by the UR-10 arm on the same
held-out scenes (the camera images, so the ranked proposals, are the same in both modes), and its report
section."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

import learners.evaluation.closed_loop as ev
from learners.experiment.config import ExperimentConfig
from learners.experiment.context import RunContext
from learners.experiment.markdown import fmt, method_label, score_table_markdown
from learners.experiment.records import MethodResult, ScoreTable
from learners.model.checkpoint import load_model


@dataclass(frozen=True)
class ArmCheckMethod:
    """One network executed by the arm.

    :param table: its score table with the arm.
    :param same_first_success: the fraction of scenes whose first success has the same rank as with the
        evaluation's robot.
    :param outcomes: every scene's trials with the arm.
    """

    table: ScoreTable
    same_first_success: float
    outcomes: tuple[ev.SceneOutcome, ...]


@dataclass(frozen=True)
class ArmCheckResult:
    """:param robot: the arm (``ur10``).
    :param methods: method -> its run by the arm."""

    robot: str
    methods: Mapping[str, ArmCheckMethod]


def run(ctx: RunContext) -> tuple[ArmCheckResult | None, int]:
    """:param ctx: the run (the methods of ``evaluation.arm_check`` recorded).
    :returns: the arm check (None: no method named) and the grasp trials it ran."""
    config = ctx.config
    labels = config.evaluation.arm_check
    if not labels:
        return None, 0
    k = config.evaluation.proposals
    env_kwargs = {"robot": "ur10", "image_size": config.data.image_size, "objects": config.all_objects}
    out: dict[str, ArmCheckMethod] = {}
    with ctx.log.stage("UR-10 arm check"), ev.TrialRunner(env_kwargs, pool=ctx.runner.pool) as arm:
        for label in labels:
            free_method = ctx.methods[label]
            objects = ev.table_objects(free_method.table)
            model = load_model(ctx.final_checkpoints[label])
            outcomes = ev.evaluate_network(
                arm, model, ctx.scenes_of(objects), k, **config.evaluation.proposal_options()
            )
            free = {(o.object_name, o.number): o for o in free_method.outcomes or ()}
            same = [free[(o.object_name, o.number)].first_success == o.first_success for o in outcomes]
            out[label] = ArmCheckMethod(
                ev.per_object_scores(outcomes, k, objects), float(np.mean(same)), tuple(outcomes)
            )
            ctx.log(
                f"  {label} on the UR-10: mean success@{k} {ev.mean_success_at(out[label].table, k):.3f} "
                f"(gripper {ev.mean_success_at(free_method.table, k):.3f})"
            )
        trials = arm.trials_run
    return ArmCheckResult("ur10", out), trials


def arm_check_markdown(
    check: ArmCheckResult, config: ExperimentConfig, methods: Mapping[str, MethodResult]
) -> list[str]:
    """:param check: the arm check.
    :param config: the run's configuration.
    :param methods: the run's methods (their scores with the evaluation's robot).
    :returns: the section of the networks executed by the evaluation's robot and by the arm, side by side."""
    if not check.methods:
        return []
    k = config.evaluation.proposals
    robot = config.evaluation.robot
    md = [
        "## The same networks executed by the UR-10 arm",
        "",
        f"The scores above execute every grasp with robot `{robot}`. Here the final network of each method below is "
        "run again by the UR-10 arm (joint-space motion to the pre-grasp, Cartesian descent and lift through its "
        "inverse kinematics, joint motors with the UR-10's torques) on the identical held-out scenes; the camera "
        "images, and so the ranked proposals, are the same in both modes.",
        "",
        f"| method | mean s@1 {robot} | mean s@1 UR-10 | mean s@{k} {robot} | mean s@{k} UR-10 "
        f"| lowest object s@{k} UR-10 | scenes with the same first success |",
        "|---|---|---|---|---|---|---|",
    ]
    for label, entry in check.methods.items():
        table, free = entry.table, methods[label].table
        worst = min(ev.table_objects(table), key=lambda n: table[n]["success_at"][k - 1])
        md.append(
            f"| {method_label(label)} | {fmt(ev.mean_success_at(free, 1))} "
            f"| {fmt(ev.mean_success_at(table, 1))} | {fmt(ev.mean_success_at(free, k))} "
            f"| {fmt(ev.mean_success_at(table, k))} | {worst} {table[worst]['success_at'][k - 1]:.2f} "
            f"| {fmt(entry.same_first_success)} |"
        )
    md += [""]
    for label, entry in check.methods.items():
        md += [f"### {method_label(label)}, UR-10 arm", ""] + score_table_markdown(entry.table, k) + [""]
    return md
