"""Continual learning: the strategy interface (strategy) and its strategies (naive, EWC online and offline, SI, MAS,
LwF, replay, replay with EWC, PackNet; by name in strategies), the scores of a task sequence (scores) and the
benchmark (benchmark, imported on its own: it trains)."""

from learners.continual.ewc import EWC, Batches, LossFn, OnlineEWC, empirical_fisher, regularised_parameters
from learners.continual.lwf import LwF
from learners.continual.mas import MAS, output_sensitivity
from learners.continual.packnet import PackNet
from learners.continual.replay import ExperienceReplay, ReplayBuffer, mix_batches
from learners.continual.scores import (
    continual_summary,
    learned_rows,
    matrix_table,
    run_task_checkpoints,
    score_runs,
    summary_table,
    trained_objects,
)
from learners.continual.si import SI
from learners.continual.strategies import STRATEGIES, build_strategy
from learners.continual.strategy import Composite, Naive, Strategy, TaskContext

__all__ = [
    "EWC",
    "MAS",
    "SI",
    "STRATEGIES",
    "Batches",
    "Composite",
    "ExperienceReplay",
    "LossFn",
    "LwF",
    "Naive",
    "OnlineEWC",
    "PackNet",
    "ReplayBuffer",
    "Strategy",
    "TaskContext",
    "build_strategy",
    "continual_summary",
    "empirical_fisher",
    "learned_rows",
    "matrix_table",
    "mix_batches",
    "output_sensitivity",
    "regularised_parameters",
    "run_task_checkpoints",
    "score_runs",
    "summary_table",
    "trained_objects",
]
