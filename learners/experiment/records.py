"""The typed pieces of a run's results that several stages share: a method's evaluation, a continual-learning
matrix, a target and a finding.

The payloads other packages define keep their own shapes: a score table is
:func:`learners.evaluation.closed_loop.per_object_scores`'s mapping, a training history
:func:`learners.training.train.run_sequence`'s list of per-task mappings.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

import learners.evaluation.closed_loop as ev

#: Per-object scores (:func:`learners.evaluation.closed_loop.per_object_scores`: object -> ``n``, ``trials``,
#: ``success_at``, ``successes``, ``ci95``, ...); a policy baseline's also holds its description under ``_policy``.
ScoreTable = Mapping[str, Any]
#: One task of a training history (the checkpoint's ``history``, :mod:`learners.training.train`).
TaskHistory = Mapping[str, Any]


@dataclass(frozen=True)
class ContinualResult:
    """A continual-learning matrix: every task's checkpoint scored on the objects.

    :param tasks: the task names, in training order.
    :param objects: the objects (columns), in the order they are taught.
    :param learned_at: per object, the index of the task that teaches it.
    :param matrix: k -> ``R[i][j]`` = success@k on object j after task i (NaN: not evaluated), k = 1..proposals.
    :param rows: the score table of each task's checkpoint.
    :param metrics: k (1 and proposals) -> :func:`learners.evaluation.closed_loop.continual_metrics`, its
        per-object ``forgetting`` and ``learning_gain`` by object name.
    """

    tasks: tuple[str, ...]
    objects: tuple[str, ...]
    learned_at: tuple[int, ...]
    matrix: Mapping[int, tuple[tuple[float, ...], ...]]
    rows: tuple[ScoreTable, ...]
    metrics: Mapping[int, Mapping[str, Any]]


def continual_result(
    rows: Sequence[ScoreTable], tasks: Sequence[str], objects: Sequence[str], learned_at: Sequence[int], k: int
) -> ContinualResult:
    """:param rows: the score table after each task (objects it was not evaluated on are missing).
    :param tasks: the task names.
    :param objects: the matrix's columns.
    :param learned_at: per object, the task that teaches it.
    :param k: the proposals per scene.
    :returns: the matrices at every k and the metrics at 1 and k."""
    matrix = {
        kk: tuple(
            tuple(row.get(name, {}).get("success_at", [math.nan] * k)[kk - 1] for name in objects) for row in rows
        )
        for kk in range(1, k + 1)
    }
    metrics: dict[int, Mapping[str, Any]] = {}
    for kk in (1, k):
        found = ev.continual_metrics(np.array(matrix[kk]), learned_at)
        for per_object in ("forgetting", "learning_gain"):
            found[per_object] = {objects[j]: v for j, v in found[per_object].items()}
        metrics[kk] = found
    return ContinualResult(tuple(tasks), tuple(objects), tuple(learned_at), matrix, tuple(rows), metrics)


@dataclass(frozen=True)
class MethodResult:
    """A method evaluated on the held-out scenes of the run's objects.

    :param table: its score table.
    :param outcomes: every scene's trials (None: not recorded).
    :param training: its training history (None: a policy, not trained).
    :param continual: its continual-learning matrix (None: not a task sequence).
    """

    table: ScoreTable
    outcomes: tuple[ev.SceneOutcome, ...] | None = None
    training: tuple[TaskHistory, ...] | None = None
    continual: ContinualResult | None = None


@dataclass(frozen=True)
class Target:
    """A figure to reach, measured on the run.

    :param target: what is measured.
    :param value: the measured value.
    :param threshold: the condition it is held to, in words (``>= 0.9``).
    :param met: whether it holds.
    :param detail: what else the reader needs (the weakest object, the figures compared).
    """

    target: str
    value: float
    threshold: str
    met: bool | None
    detail: str = ""


@dataclass(frozen=True)
class Observation:
    """A qualitative finding of the paper checked on the run.

    :param claim: the paper's finding.
    :param measured: what the run measured, in words.
    :param agrees: whether the run agrees.
    """

    claim: str
    measured: str
    agrees: bool
