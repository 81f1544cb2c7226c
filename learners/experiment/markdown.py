"""What the report's sections share: the methods' names in words, number formatting and the per-object score
table."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

import learners.evaluation.closed_loop as ev
from learners.experiment.records import ScoreTable

#: The methods' names in the report.
METHOD_LABELS = {
    "strategy_B": "Strategy B (simple first)",
    "strategy_A": "Strategy A (complex first)",
    "naive_B": "Naive fine-tuning B (lambda 0)",
    "naive_A": "Naive fine-tuning A (lambda 0)",
    "joint": "Joint training (all objects)",
    "quasi_random": "Quasi-random policy",
    "analytic": "Analytic (principal axis)",
    "clutter": "Joint training on single + clutter scenes",
    "randomized": "Joint training on randomized data",
}


def method_label(method: str) -> str:
    """:param method: a method's name in the results.
    :returns: its name in the report (:data:`METHOD_LABELS`, else the name itself)."""
    return METHOD_LABELS.get(method, method)


def met_word(met: bool | None, yes: str = "yes", no: str = "no") -> str:
    """:param met: whether a target is met (None: a figure reported without a threshold).
    :param yes: the word for met.
    :param no: the word for not met.
    :returns: the word (``reported`` for None)."""
    return "reported" if met is None else yes if met else no


def fmt(value: Any, digits: int = 3) -> str:
    """:param value: a number or anything else.
    :param digits: decimals of a float.
    :returns: a float with ``digits`` decimals (``n/a`` when not finite), anything else as ``str``."""
    if isinstance(value, (float, np.floating)):
        return "n/a" if not math.isfinite(value) else f"{value:.{digits}f}"
    return str(value)


def score_table_markdown(table: ScoreTable, k: int) -> list[str]:
    """:param table: a score table.
    :param k: the proposals per scene.
    :returns: the markdown lines of one row per object (scenes, trials, success@1..k, the Wilson intervals of
        success@1 and success@k) and a mean row."""
    lines = [
        "| object | N | trials | " + " | ".join(f"s@{i}" for i in range(1, k + 1)) + f" | 95% CI s@1 | 95% CI s@{k} |",
        "|---" * (k + 5) + "|",
    ]
    for name in ev.table_objects(table):
        row = table[name]
        cells = " | ".join(fmt(v) for v in row["success_at"])
        lines.append(
            f"| {name} | {row['n']} | {row['trials']} | {cells} | [{row['ci95'][0][0]:.2f}, "
            f"{row['ci95'][0][1]:.2f}] | [{row['ci95'][-1][0]:.2f}, {row['ci95'][-1][1]:.2f}] |"
        )
    names = ev.table_objects(table)
    means = " | ".join(fmt(ev.mean_success_at(table, i, names)) for i in range(1, k + 1))
    lines.append(
        f"| **mean** | {sum(table[n]['n'] for n in names)} | {sum(table[n]['trials'] for n in names)} | {means} | | |"
    )
    return lines
