"""The continual-learning stage: strategies A and B (a baseline task on one object group, then the other
group's objects one task each with the run's continual method: the paper's online EWC, or the ``continual``
section's strategy) and their naive fine-tuning controls (the
same continual tasks from the same baseline checkpoint with ``lambda_reg = 0``); every task's checkpoint is
scored on the objects: the matrix ``R[i][j]``. Also the stage's report section, figures and targets."""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

import learners.evaluation.closed_loop as ev
import learners.experiment.figures as fig
from learners.experiment.config import STRATEGIES, ExperimentConfig
from learners.experiment.context import RunContext
from learners.experiment.markdown import METHOD_LABELS, fmt, method_label
from learners.experiment.records import ContinualResult, MethodResult, Observation, Target, continual_result
from learners.experiment.stages.arm_check import ArmCheckResult
from learners.experiment.stages.training import sequence_dict, task_checkpoints, train_sequence


def strategy_tasks(config: ExperimentConfig, strategy: str) -> tuple[list[str], list[str], list[dict[str, Any]]]:
    """:param config: the run's configuration.
    :param strategy: ``A`` or ``B`` (:data:`learners.experiment.config.STRATEGIES`).
    :returns: the baseline task's objects, the objects taught one at a time after it, and the tasks."""
    first, then = STRATEGIES[strategy]
    base = config.simple_objects if first == "simple" else config.complex_objects
    rest = config.simple_objects if then == "simple" else config.complex_objects
    tasks = [{"name": f"baseline_{first}", "mode": "baseline", "objects": list(base), "epochs": config.baseline_epochs}]
    tasks += [
        {"name": name, "mode": "continual", "objects": [name], "epochs": config.continual_epochs} for name in rest
    ]
    return list(base), list(rest), tasks


def run_strategy(ctx: RunContext, strategy: str) -> tuple[MethodResult, list[Path]]:
    """Train ``strategy_<strategy>`` and score every task's checkpoint on every object.

    :param ctx: the run.
    :param strategy: ``A`` or ``B``.
    :returns: its evaluation (the final checkpoint's table and outcomes, the matrix) and the checkpoint after
        each task."""
    config, label = ctx.config, f"strategy_{strategy}"
    k = config.evaluation.proposals
    base, rest, tasks = strategy_tasks(config, strategy)
    with ctx.log.stage(f"{label} training"):
        final, history = train_sequence(sequence_dict(ctx, label, tasks), ctx.log.progress)
    checkpoints = task_checkpoints(final.parent, len(tasks))
    objects = [*base, *rest]
    rows = []
    with ctx.log.stage(f"{label} evaluation"):
        for i, path in enumerate(checkpoints):
            table, outcomes = ctx.evaluate_checkpoint(path, objects)
            rows.append(table)
            ctx.log(f"  after task {tasks[i]['name']}: mean success@{k} {ev.mean_success_at(table, k):.3f}")
    learned_at = [0] * len(base) + list(range(1, len(rest) + 1))
    continual = continual_result(rows, [t["name"] for t in tasks], objects, learned_at, k)
    return MethodResult(rows[-1], tuple(outcomes), history, continual), checkpoints


def run_naive(ctx: RunContext, strategy: str, baseline_checkpoint: Path) -> tuple[MethodResult, Path]:
    """Train ``naive_<strategy>``: the strategy's continual tasks from its baseline checkpoint without EWC, each
    task's checkpoint scored on the objects seen so far.

    :param ctx: the run (``strategy_<strategy>`` already recorded).
    :param strategy: ``A`` or ``B``.
    :param baseline_checkpoint: the strategy's checkpoint after its baseline task.
    :returns: its evaluation and its final checkpoint."""
    config, label = ctx.config, f"naive_{strategy}"
    base, rest, tasks = strategy_tasks(config, strategy)
    with ctx.log.stage(f"{label} training"):
        final, history = train_sequence(
            sequence_dict(ctx, label, tasks[1:], lambda_reg=0.0, init_checkpoint=baseline_checkpoint), ctx.log.progress
        )
    checkpoints = task_checkpoints(final.parent, len(tasks) - 1)
    objects = [*base, *rest]
    shared = ctx.methods[f"strategy_{strategy}"].continual
    assert shared is not None
    rows = [shared.rows[0]]
    with ctx.log.stage(f"{label} evaluation"):
        for i, path in enumerate(checkpoints, start=1):
            table, outcomes = ctx.evaluate_checkpoint(path, objects[: len(base) + i])
            rows.append(table)
    learned_at = [0] * len(base) + list(range(1, len(rest) + 1))
    continual = continual_result(rows, [t["name"] for t in tasks], objects, learned_at, config.evaluation.proposals)
    return MethodResult(rows[-1], tuple(outcomes), history[1:], continual), checkpoints[-1]


# ----------------------------------------------------------------------------------------------------
# Findings


def strategy_targets(
    methods: Mapping[str, MethodResult], arm_check: ArmCheckResult | None, k: int, method: str = "online EWC"
) -> list[Target]:
    """The paper's figures to reach on strategy B (success@k >= 0.9 on every object, mean success@1 >= 0.75,
    forgetting <= 0.1, also on the UR-10 arm), strategy B against A, the continual method against naive
    fine-tuning, and each strategy against joint training (:func:`joint_gap_targets`).

    :param methods: the run's methods.
    :param arm_check: the arm check (None: not run).
    :param k: the proposals per scene.
    :param method: the strategies' continual method in words (:attr:`ExperimentConfig.continual_method`).
    :returns: the targets of the methods the run has."""
    out: list[Target] = []

    def success_targets(table: Mapping[str, Any], suffix: str = "") -> None:
        names = ev.table_objects(table)
        worst = min(names, key=lambda n: table[n]["success_at"][k - 1])
        out.append(
            Target(
                f"strategy B success@{k} on every object{suffix}",
                table[worst]["success_at"][k - 1],
                ">= 0.9",
                all(table[n]["success_at"][k - 1] >= 0.9 for n in names),
                f"lowest: {worst}",
            )
        )
        mean1 = ev.mean_success_at(table, 1, names)
        out.append(Target(f"strategy B mean success@1{suffix}", mean1, ">= 0.75", mean1 >= 0.75))

    if "strategy_B" in methods:
        success_targets(methods["strategy_B"].table)
        continual = methods["strategy_B"].continual
        forgetting: Mapping[str, float] = continual.metrics[k]["forgetting"] if continual else {}
        if forgetting:
            worst_f = max(forgetting, key=forgetting.__getitem__)
            out.append(
                Target(
                    f"strategy B forgetting (success@{k}) on every object",
                    forgetting[worst_f],
                    "<= 0.1",
                    all(v <= 0.1 for v in forgetting.values()),
                    f"highest: {worst_f}",
                )
            )
    arm = arm_check.methods.get("strategy_B") if arm_check else None
    if arm:
        success_targets(arm.table, ", UR-10 arm check")
    if "strategy_A" in methods and "strategy_B" in methods:
        a, b = ev.mean_success_at(methods["strategy_A"].table, k), ev.mean_success_at(methods["strategy_B"].table, k)
        out.append(
            Target(f"strategy B mean success@{k} >= strategy A's", b - a, "B - A >= 0", b >= a, f"B {b:.3f}, A {a:.3f}")
        )
    for s in ("A", "B"):
        ewc, naive = (
            methods[label].continual if label in methods else None for label in (f"strategy_{s}", f"naive_{s}")
        )
        if ewc is not None and naive is not None:
            e, n = ewc.metrics[k]["average_forgetting"], naive.metrics[k]["average_forgetting"]
            la_e = ewc.metrics[k].get("learning_accuracy", math.nan)
            la_n = naive.metrics[k].get("learning_accuracy", math.nan)
            out.append(
                Target(
                    f"strategy {s}: {method} average forgetting below naive fine-tuning's",
                    e - n,
                    f"{method} - naive < 0",
                    e < n,
                    f"{method} {e:.3f}, naive {n:.3f}; learning accuracy {method} {la_e:.3f}, naive {la_n:.3f}",
                )
            )
    return out + joint_gap_targets(methods, k)


#: How close a continual strategy must come to joint training: final mean success@1 at most this far below.
JOINT_GAP = 0.02
#: ... success@k on every object at least this.
CONTINUAL_SUCCESS_AT_K = 0.98
#: ... and no object's success@1 forgetting above this.
CONTINUAL_FORGETTING = 0.03


def joint_gap_targets(methods: Mapping[str, MethodResult], k: int) -> list[Target]:
    """Learning in sequence against learning everything at once, for each strategy the run has beside ``joint``:
    final mean success@1 at least joint training's minus :data:`JOINT_GAP`, success@k at least
    :data:`CONTINUAL_SUCCESS_AT_K` on every object, no object's success@1 forgetting above
    :data:`CONTINUAL_FORGETTING`.

    :param methods: the run's methods.
    :param k: the proposals per scene.
    :returns: the targets (none without a joint network)."""
    if "joint" not in methods:
        return []
    joint1 = ev.mean_success_at(methods["joint"].table, 1)
    out: list[Target] = []
    for label in ("strategy_A", "strategy_B"):
        entry = methods.get(label)
        if entry is None:
            continue
        s = label[-1]
        table = entry.table
        names = ev.table_objects(table)
        mean1 = ev.mean_success_at(table, 1, names)
        out.append(
            Target(
                f"strategy {s} mean success@1 within {JOINT_GAP} of joint training's",
                mean1 - joint1,
                f">= -{JOINT_GAP}",
                mean1 >= joint1 - JOINT_GAP,
                f"strategy {s} {mean1:.3f}, joint {joint1:.3f}",
            )
        )
        worst = min(names, key=lambda n: table[n]["success_at"][k - 1])
        out.append(
            Target(
                f"strategy {s} success@{k} on every object (against joint training's bar)",
                table[worst]["success_at"][k - 1],
                f">= {CONTINUAL_SUCCESS_AT_K}",
                table[worst]["success_at"][k - 1] >= CONTINUAL_SUCCESS_AT_K,
                f"lowest: {worst}",
            )
        )
        forgetting: Mapping[str, float] = entry.continual.metrics[1]["forgetting"] if entry.continual else {}
        if forgetting:
            most = max(forgetting, key=forgetting.__getitem__)
            out.append(
                Target(
                    f"strategy {s} forgetting (success@1) on every object",
                    forgetting[most],
                    f"<= {CONTINUAL_FORGETTING}",
                    forgetting[most] <= CONTINUAL_FORGETTING,
                    f"highest: {most}",
                )
            )
    return out


def paper_observations(methods: Mapping[str, MethodResult], simple_objects: list[str], k: int) -> list[Observation]:
    """The paper's qualitative findings on the strategies (section 5.2): strategy A degrades on the bar and the
    cylinder, and strategy B reduces that degradation.

    :param methods: the run's methods.
    :param simple_objects: the run's simple objects.
    :param k: the proposals per scene.
    :returns: the findings the run can check."""
    out = []
    if "strategy_A" in methods:
        a = methods["strategy_A"].table
        simple = [n for n in ev.table_objects(a) if n in simple_objects]
        watched = [n for n in ("bar", "cylinder") if n in simple]
        if watched and len(simple) > len(watched):
            mean_simple = ev.mean_success_at(a, k, simple)
            values = {n: a[n]["success_at"][k - 1] for n in watched}
            out.append(
                Observation(
                    "strategy A degrades on the bar and the cylinder (below its other simple objects)",
                    ", ".join(f"{n} {v:.2f}" for n, v in values.items())
                    + f"; mean over A's simple objects {mean_simple:.2f}",
                    all(v < mean_simple for v in values.values()),
                )
            )
            if "strategy_B" in methods:
                b = methods["strategy_B"].table
                out.append(
                    Observation(
                        "strategy B reduces that degradation (bar, cylinder at least as good as in A)",
                        ", ".join(f"{n} B {b[n]['success_at'][k - 1]:.2f} vs A {values[n]:.2f}" for n in watched),
                        all(b[n]["success_at"][k - 1] >= values[n] for n in watched),
                    )
                )
    return out


# ----------------------------------------------------------------------------------------------------
# Report


def _matrix_table(entry: ContinualResult, k: int) -> list[str]:
    lines = [
        "| after task | " + " | ".join(entry.objects) + " | mean (seen) |",
        "|---" * (len(entry.objects) + 2) + "|",
    ]
    for i, task in enumerate(entry.tasks):
        values = entry.matrix[k][i]
        seen = [v for j, v in enumerate(values) if entry.learned_at[j] <= i and math.isfinite(v)]
        lines.append(
            f"| {task} | "
            + " | ".join("" if not math.isfinite(v) else f"{v:.2f}" for v in values)
            + f" | {fmt(float(np.mean(seen)) if seen else math.nan)} |"
        )
    return lines


def continual_markdown(
    methods: Mapping[str, MethodResult], k: int, figures: Mapping[str, str], method: str = "online EWC"
) -> list[str]:
    """:param methods: the run's methods.
    :param k: the proposals per scene.
    :param method: strategies A and B's continual method in words.
    :param figures: the report's figure files by name.
    :returns: the section of the continual-learning metrics (defined in the text) and each matrix ``R[i][j]``
        (none without a matrix)."""
    continual = {label: m.continual for label, m in methods.items() if m.continual is not None}
    if not continual:
        return []
    md = [
        "## Continual learning",
        "",
        f"Strategies A and B learn each object after their baseline task with {method}. "
        f"R[i][j] = success@{k} on object j after task i (each task's checkpoint evaluated on the same held-out "
        "scenes). Naive fine-tuning is evaluated on the objects seen so far only. Definitions, with t_j the task "
        "that teaches object j and T the last task:",
        "",
        "- **average final success**: mean over objects of R[T][j];",
        "- **backward transfer** (Lopez-Paz and Ranzato, 2017): mean over the objects learned before the last "
        "task of R[T][j] - R[t_j][j] (negative = forgotten);",
        "- **forgetting** (Chaudhry et al., 2018): per object learned before the last task, "
        "max_{t_j <= i < T} R[i][j] - R[T][j], the drop from its best score to its final one; we report the "
        "average and the maximum over objects;",
        "- **learning accuracy** (Riemer et al., 2019): mean over objects of R[t_j][j], the score right after "
        "the object's own task (low forgetting means little if the new objects are not learned);",
        "- **learning gain**: per object taught after the baseline, R[t_j][j] - R[t_j - 1][j], what its own "
        "task added (needs the score before the task, so only the strategy runs, which evaluate every object "
        "after every task, have it).",
        "",
        f"| run | avg final s@{k} | BWT s@{k} | avg forgetting s@{k} | max forgetting s@{k} | avg forgetting s@1 "
        f"| learning accuracy s@{k} | avg learning gain s@{k} |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for label, entry in continual.items():
        m, m1 = entry.metrics[k], entry.metrics[1]
        md.append(
            f"| {method_label(label)} | {fmt(m['average_final'])} | {fmt(m['backward_transfer'])} "
            f"| {fmt(m['average_forgetting'])} | {fmt(m['max_forgetting'])} | {fmt(m1['average_forgetting'])} "
            f"| {fmt(m.get('learning_accuracy', math.nan))} | {fmt(m.get('average_learning_gain', math.nan))} |"
        )
    md += [""]
    for label, entry in continual.items():
        md += [f"### {method_label(label)}: R (success@{k})", ""] + _matrix_table(entry, k) + [""]
        for key, what in (("forgetting", "Forgetting"), ("learning_gain", "Learning gain")):
            per_object = entry.metrics[k].get(key)
            if per_object:
                md += [
                    f"{what} per object: "
                    + ", ".join(
                        f"{n} {v:+.2f}" if key == "learning_gain" else f"{n} {v:.2f}" for n, v in per_object.items()
                    ),
                    "",
                ]
        if f"matrix_{label}" in figures:
            md += [f"![{label}]({figures[f'matrix_{label}']})", ""]
    return md


def strategy_figures(
    methods: Mapping[str, MethodResult], k: int, order: list[str] | None, run_dir: Path
) -> dict[str, str]:
    """Draw each strategy's per-object success@1..k bars and, with both strategies, their success@k side by
    side (the paper's Fig. 8).

    :param methods: the run's methods.
    :param k: the proposals per scene.
    :param order: the objects' order on the x axis (None: first appearance).
    :param run_dir: the folder the PNGs go to.
    :returns: figure name -> file name."""
    figures: dict[str, str] = {}
    for s in ("A", "B"):
        if f"strategy_{s}" in methods:
            fig.plot_success_histogram(
                methods[f"strategy_{s}"].table, METHOD_LABELS[f"strategy_{s}"], run_dir / f"fig8_strategy_{s}.png"
            )
            figures[f"fig8_strategy_{s}"] = f"fig8_strategy_{s}.png"
    if "strategy_A" in methods and "strategy_B" in methods:
        fig.plot_grouped(
            {m: methods[m].table for m in ("strategy_A", "strategy_B")},
            k,
            f"Strategy A vs B, success@{k}",
            run_dir / "fig8_comparison.png",
            objects=order,
            labels=METHOD_LABELS,
        )
        figures["fig8_comparison"] = "fig8_comparison.png"
    return figures


def matrix_figures(methods: Mapping[str, MethodResult], k: int, run_dir: Path) -> dict[str, str]:
    """Draw each continual-learning matrix R[i][j] = success@k.

    :param methods: the run's methods.
    :param k: the proposals per scene.
    :param run_dir: the folder the PNGs go to.
    :returns: figure name -> file name."""
    figures: dict[str, str] = {}
    for label, method in methods.items():
        if method.continual is not None:
            entry = method.continual
            fig.plot_matrix(
                entry.matrix[k],
                entry.objects,
                entry.tasks,
                f"{method_label(label)}: R[i][j] = success@{k}",
                run_dir / f"matrix_{label}.png",
            )
            figures[f"matrix_{label}"] = f"matrix_{label}.png"
    return figures
