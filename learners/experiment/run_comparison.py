"""Reproduction runs side by side: the learned methods of several runs (e.g. ``--preset paper`` and ``--preset
best``) and this run's analytic and quasi-random grasps, per object and on average, with Wilson intervals; also
the report's section of the comparison."""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import learners.evaluation.closed_loop as ev
from learners.experiment.markdown import method_label
from learners.experiment.records import ScoreTable

#: The learned methods a run contributes to the comparison, when it has them.
COMPARED_NETWORKS = ("strategy_B", "joint")
#: This run's policy baselines shown beside them.
COMPARED_POLICIES = ("analytic", "quasi_random")


@dataclass(frozen=True)
class ComparedRun:
    """What the comparison reads of a run.

    :param name: the run's name.
    :param preset: its preset (None: a config file's run).
    :param proposals: its proposals per scene.
    :param image_size: its image size.
    :param heldout_seeds: object -> its held-out scenes' reset seeds.
    :param methods: method -> its score table.
    """

    name: str
    preset: str | None
    proposals: int
    image_size: Any
    heldout_seeds: Mapping[str, Sequence[int]]
    methods: Mapping[str, ScoreTable]


@dataclass(frozen=True)
class ComparisonColumn:
    """:param run: the run's name.
    :param method: the method.
    :param table: its score table."""

    run: str
    method: str
    table: ScoreTable


@dataclass(frozen=True)
class Comparison:
    """:param k: the proposals per scene compared (this run's).
    :param objects: every column's objects, in order of appearance.
    :param columns: the compared runs' learned methods, then this run's, then this run's policy baselines.
    :param same_scenes: per other run, whether its held-out scenes had the same reset seeds and image size
        (the scores are then paired scene by scene).
    :param presets: run -> its preset.
    :param run_dirs: the compared runs' folders."""

    k: int
    objects: tuple[str, ...]
    columns: tuple[ComparisonColumn, ...]
    same_scenes: Mapping[str, bool]
    presets: Mapping[str, str | None]
    run_dirs: tuple[str, ...] = ()


@dataclass(frozen=True)
class ComparedScore:
    """:param value: a success rate.
    :param ci95: its 95% Wilson interval."""

    value: float
    ci95: tuple[float, float]


@dataclass(frozen=True)
class ComparisonRow:
    """:param object: an object, or ``mean``.
    :param cells: per column, k (1 and the comparison's k) -> the score (None: the column lacks the object)."""

    object: str
    cells: tuple[Mapping[int, ComparedScore] | None, ...]


def pooled_interval(table: ScoreTable, k: int, objects: Sequence[str]) -> tuple[float, float]:
    """:param table: a score table.
    :param k: the rank.
    :param objects: the objects pooled.
    :returns: the 95% Wilson interval of success@k over all the scenes of ``objects`` pooled (with the same
        number of scenes per object, its centre is the mean over objects)."""
    successes = sum(int(table[name]["successes"][k - 1]) for name in objects)
    return ev.wilson_interval(successes, sum(int(table[name]["n"]) for name in objects))


def compare_runs(this: ComparedRun, others: Mapping[str, ComparedRun], run_dirs: Sequence[str] = ()) -> Comparison:
    """:param this: this run.
    :param others: label -> another run.
    :param run_dirs: the other runs' folders, recorded.
    :returns: one column per learned method of :data:`COMPARED_NETWORKS` of every run (the others first), then
        this run's :data:`COMPARED_POLICIES`.
    :raises ValueError: when a run tried fewer proposals per scene than this one."""
    k = this.proposals
    runs = {**others, this.name: this}
    columns, same_scenes = [], {}
    for label, run in runs.items():
        if run.proposals < k:
            raise ValueError(
                f"run {label!r} tried {run.proposals} proposals per scene, this run {k}: success@{k} is not comparable"
            )
        if run is not this:
            same_scenes[label] = run.heldout_seeds == this.heldout_seeds and run.image_size == this.image_size
        columns += [ComparisonColumn(label, m, run.methods[m]) for m in COMPARED_NETWORKS if m in run.methods]
    columns += [ComparisonColumn(this.name, m, this.methods[m]) for m in COMPARED_POLICIES if m in this.methods]
    objects = tuple(dict.fromkeys(name for column in columns for name in ev.table_objects(column.table)))
    return Comparison(
        k,
        objects,
        tuple(columns),
        same_scenes,
        {label: run.preset for label, run in runs.items()},
        tuple(str(d) for d in run_dirs),
    )


def comparison_rows(comparison: Comparison) -> list[ComparisonRow]:
    """:param comparison: a comparison.
    :returns: one row per object and a last ``mean`` row: per column, success@1 and success@k with their 95%
        Wilson intervals (pooled over the objects' scenes in the mean row). A column's mean covers the
        comparison's objects only if it has them all (else None)."""
    k, objects = comparison.k, list(comparison.objects)
    rows = []
    for name in [*objects, "mean"]:
        cells: list[Mapping[int, ComparedScore] | None] = []
        for column in comparison.columns:
            table = column.table
            if name == "mean":
                if not all(o in table for o in objects):
                    cells.append(None)
                    continue
                cells.append(
                    {
                        kk: ComparedScore(ev.mean_success_at(table, kk, objects), pooled_interval(table, kk, objects))
                        for kk in (1, k)
                    }
                )
            elif name in table:
                cells.append(
                    {
                        kk: ComparedScore(table[name]["success_at"][kk - 1], tuple(table[name]["ci95"][kk - 1]))
                        for kk in (1, k)
                    }
                )
            else:
                cells.append(None)
        rows.append(ComparisonRow(name, tuple(cells)))
    return rows


def _cell(cell: Mapping[int, ComparedScore] | None, k: int) -> str:
    if cell is None:
        return " | "
    return " | ".join(f"{cell[kk].value:.2f} [{cell[kk].ci95[0]:.2f}, {cell[kk].ci95[1]:.2f}]" for kk in (1, k))


def comparison_markdown(comparison: Comparison) -> list[str]:
    """:param comparison: the comparison.
    :returns: the section of the compared runs' learned methods beside this run's, and this run's policy
        baselines, per object (none without a column)."""
    if not comparison.columns:
        return []
    k = comparison.k
    columns = comparison.columns
    md = [
        "## Presets side by side",
        "",
        f"Each column: a method of a run (`run: method`; presets {json.dumps(dict(comparison.presets))}), success@1 "
        f"and success@{k} with 95% Wilson intervals (the mean row: pooled over every scene). Runs compared, read "
        f"from their `results.json`: {', '.join(f'`{d}`' for d in comparison.run_dirs)}. "
        + " ".join(
            f"`{label}` was evaluated on {'the same' if same else 'other'} held-out scenes (reset seeds "
            "and image size)."
            for label, same in comparison.same_scenes.items()
        ),
        "",
        "| object | " + " | ".join(f"{c.run}: {method_label(c.method)} s@1 | s@{k}" for c in columns) + " |",
        "|---" * (2 * len(columns) + 1) + "|",
    ]
    for row in comparison_rows(comparison):
        name = f"**{row.object}**" if row.object == "mean" else row.object
        md.append(f"| {name} | " + " | ".join(_cell(cell, k) for cell in row.cells) + " |")
    return md + [""]
