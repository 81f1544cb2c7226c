"""What a stage of a run is given: the run's configuration, store, held-out scenes, trial runner, log and the
methods evaluated so far (:class:`RunContext`), and the log that times the stages (:class:`Log`)."""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import learners.evaluation.closed_loop as ev
from learners.experiment.config import ExperimentConfig
from learners.experiment.records import MethodResult, ScoreTable
from learners.model.checkpoint import load_model
from learners.model.network import GraspNet


class Log:
    """Timestamped progress lines on stdout and the wall time of each stage.

    :param quiet: print nothing (the timings are still kept).
    """

    def __init__(self, quiet: bool = False) -> None:
        self.start = time.perf_counter()
        self.quiet = quiet
        self.timings: dict[str, float] = {}

    def __call__(self, message: str) -> None:
        """:param message: printed after the seconds since the log was made."""
        if not self.quiet:
            print(f"[{time.perf_counter() - self.start:7.1f} s] {message}", flush=True)

    def stage(self, name: str) -> StageTimer:
        """:param name: the stage's name in the timings (a stage run twice adds up).
        :returns: a context manager that logs the stage's start and end and records its seconds."""
        return StageTimer(self, name)


class StageTimer:
    """The timer of one stage (:meth:`Log.stage`)."""

    def __init__(self, log: Log, name: str) -> None:
        self.log, self.name = log, name

    def __enter__(self) -> StageTimer:
        self.started = time.perf_counter()
        self.log(f"{self.name} ...")
        return self

    def __exit__(self, *exc: Any) -> None:
        seconds = time.perf_counter() - self.started
        self.log.timings[self.name] = self.log.timings.get(self.name, 0.0) + seconds
        self.log(f"{self.name} done in {seconds:.1f} s")


@dataclass
class RunContext:
    """The state a run's stages share.

    :param config: the run's configuration.
    :param run_dir: the run's folder.
    :param store: the single-object store.
    :param scenes: the held-out scenes of every object.
    :param runner: the trial runner on the evaluation's workers.
    :param log: the run's log.
    :param clutter_stores: layout -> its clutter store (empty: no clutter network).
    :param methods: the methods evaluated so far, in run order (:meth:`record`).
    :param final_checkpoints: method -> its final network's checkpoint.
    """

    config: ExperimentConfig
    run_dir: Path
    store: Path
    scenes: list[ev.HeldOutScene]
    runner: ev.TrialRunner
    log: Log
    clutter_stores: dict[str, Path] = field(default_factory=dict)
    methods: dict[str, MethodResult] = field(default_factory=dict)
    final_checkpoints: dict[str, Path] = field(default_factory=dict)

    def record(self, label: str, method: MethodResult, final_checkpoint: Path | None = None) -> None:
        """:param label: the method's name.
        :param method: its evaluation.
        :param final_checkpoint: its final network (None: a policy)."""
        self.methods[label] = method
        if final_checkpoint is not None:
            self.final_checkpoints[label] = final_checkpoint

    def scenes_of(self, objects: Sequence[str]) -> list[ev.HeldOutScene]:
        """:param objects: object names.
        :returns: their held-out scenes."""
        return [s for s in self.scenes if s.object_name in objects]

    def evaluate_checkpoint(self, path: Path, objects: Sequence[str]) -> tuple[ScoreTable, list[ev.SceneOutcome]]:
        """:param path: a network's checkpoint.
        :param objects: the objects whose held-out scenes it is evaluated on.
        :returns: its score table and the scenes' outcomes."""
        return self.evaluate_model(load_model(path), objects)

    def evaluate_model(self, model: GraspNet, objects: Sequence[str]) -> tuple[ScoreTable, list[ev.SceneOutcome]]:
        """:param model: a network.
        :param objects: the objects whose held-out scenes it is evaluated on (the evaluation's proposals and
            ranking options).
        :returns: its score table and the scenes' outcomes."""
        evaluation = self.config.evaluation
        k = evaluation.proposals
        outcomes = ev.evaluate_network(self.runner, model, self.scenes_of(objects), k, **evaluation.proposal_options())
        return ev.per_object_scores(outcomes, k, objects), outcomes
