"""Continual learning: online EWC (ewc), experience replay (replay) and the scores of a task sequence (scores)."""

from learners.continual.ewc import Batches, LossFn, OnlineEWC, empirical_fisher, regularised_parameters
from learners.continual.replay import ReplayBuffer, mix_batches
from learners.continual.scores import (
    continual_summary,
    learned_rows,
    matrix_table,
    run_task_checkpoints,
    score_runs,
    summary_table,
    trained_objects,
)

__all__ = [
    "Batches",
    "LossFn",
    "OnlineEWC",
    "ReplayBuffer",
    "continual_summary",
    "empirical_fisher",
    "learned_rows",
    "matrix_table",
    "mix_batches",
    "regularised_parameters",
    "run_task_checkpoints",
    "score_runs",
    "summary_table",
    "trained_objects",
]
