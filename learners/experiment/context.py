"""What a stage of a run is given: the run's configuration, store, held-out scenes, trial runner, log and the
methods evaluated so far (:class:`RunContext`), and the log that times the stages (:class:`Log`)."""

from __future__ import annotations

import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import grasp_env.cli
import learners.evaluation.closed_loop as ev
from grasp_env.cli import ShowProgress
from learners.experiment.config import ExperimentConfig
from learners.experiment.records import MethodResult, ScoreTable
from learners.model.checkpoint import load_model
from learners.model.network import GraspNet


class Log:
    """Timestamped progress lines on stdout and the wall time of each stage.

    While a stage runs, a log that said nothing for :data:`grasp_env.cli.MAX_INTERVAL_S` (30 s) says that the
    stage is still running, so that a log written to a file shows the run alive; a stage that counts its work
    (collecting, training) hands its lines to the log instead (:attr:`progress`).

    :param quiet: print nothing (the timings are still kept).
    """

    def __init__(self, quiet: bool = False) -> None:
        self.start = time.perf_counter()
        self.quiet = quiet
        self.timings: dict[str, float] = {}
        self._lock = threading.RLock()
        self._last = time.monotonic()
        self._stages: list[StageTimer] = []
        self._heartbeat: threading.Thread | None = None
        self._wake = threading.Event()

    def __call__(self, message: str) -> None:
        """:param message: printed after the seconds since the log was made."""
        with self._lock:
            self._last = time.monotonic()
            if not self.quiet:
                print(f"[{time.perf_counter() - self.start:7.1f} s] {message}", flush=True)

    @property
    def progress(self) -> ShowProgress:
        """Where a stage's counted progress goes (:func:`grasp_env.cli.open_progress`): this log, or nowhere
        when quiet."""
        return False if self.quiet else self

    def stage(self, name: str) -> StageTimer:
        """:param name: the stage's name in the timings (a stage run twice adds up).
        :returns: a context manager that logs the stage's start and end and records its seconds."""
        return StageTimer(self, name)

    def _enter(self, stage: StageTimer) -> None:
        with self._lock:
            self._stages.append(stage)
            if not self.quiet and (self._heartbeat is None or not self._heartbeat.is_alive()):
                self._wake.clear()
                self._heartbeat = threading.Thread(target=self._beat, name="run log", daemon=True)
                self._heartbeat.start()

    def _exit(self, stage: StageTimer) -> None:
        with self._lock:
            self._stages.remove(stage)
            if not self._stages:
                self._wake.set()
        if not self._stages and self._heartbeat is not None and self._heartbeat is not threading.current_thread():
            self._heartbeat.join()

    def _beat(self) -> None:
        """Say that the innermost stage still runs when the log was silent for ``MAX_INTERVAL_S``."""
        while True:
            with self._lock:
                if not self._stages:
                    return
                wait = self._last + grasp_env.cli.MAX_INTERVAL_S - time.monotonic()
            if self._wake.wait(max(wait, 0.01)):
                return
            with self._lock:
                if self._stages and time.monotonic() - self._last >= grasp_env.cli.MAX_INTERVAL_S:
                    stage = self._stages[-1]
                    running = grasp_env.cli.duration(time.perf_counter() - stage.started)
                    self(f"{stage.name}: still running ({running})")


class StageTimer:
    """The timer of one stage (:meth:`Log.stage`)."""

    def __init__(self, log: Log, name: str) -> None:
        self.log, self.name = log, name

    def __enter__(self) -> StageTimer:
        self.started = time.perf_counter()
        self.log(f"{self.name} ...")
        self.log._enter(self)
        return self

    def __exit__(self, *exc: Any) -> None:
        self.log._exit(self)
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
