"""The paper's experiment end to end: :func:`run_experiment` runs the stages of
:mod:`learners.experiment.stages` in order from one :class:`learners.experiment.config.ExperimentConfig` and
writes ``<output_root>/<name>/report.md``, ``results.json`` and the figures; :func:`rebuild_report` redraws a
finished run's report from its ``results.json``.

The stages, in run order: data (the single-object store, its copy under domain randomization and the clutter
stores), held-out scenes, strategies A and B, naive fine-tuning, joint training, the policy baselines, the UR-10 arm
check, the generated objects, the clutter network and the clearing benchmark, the networks under domain
randomization (and the one trained under it), the feature sources, the feature pictures; then the findings
(:mod:`learners.experiment.findings`) and the report (:mod:`learners.experiment.report`).
"""

from __future__ import annotations

import dataclasses
import sys
import time
from collections.abc import Mapping, Sequence
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import torch

import learners.experiment.stages.arm_check as arm_check
import learners.experiment.stages.baselines as baselines
import learners.experiment.stages.clutter as clutter
import learners.experiment.stages.data as data
import learners.experiment.stages.feature_pictures as feature_pictures
import learners.experiment.stages.feature_sources as feature_sources
import learners.experiment.stages.generated as generated
import learners.experiment.stages.robustness as robustness
import learners.experiment.stages.strategies as strategies
from grasp_env.collection.spec import CollectFn
from grasp_env.outputs import claim_run_dir
from learners.experiment.config import ExperimentConfig
from learners.experiment.context import Log, RunContext
from learners.experiment.findings import add_findings
from learners.experiment.provenance import machine, versions
from learners.experiment.report import write_report
from learners.experiment.results import MachineRecord, RunResults, read_results
from learners.experiment.run_comparison import compare_runs
from learners.experiment.stages.data import ensure_clutter_data, ensure_data

__all__ = [
    "FINISHED_RUN_FILES",
    "ensure_clutter_data",
    "ensure_data",
    "load_compared_runs",
    "rebuild_report",
    "run_experiment",
    "split_compared_runs",
]

#: The files a finished run leaves in its folder: a folder holding one is never written into without ``overwrite``.
FINISHED_RUN_FILES = ("results.json", "report.md")


def run_experiment(
    config: ExperimentConfig | Mapping[str, Any] | str | Path,
    collect: CollectFn,
    data_fingerprint: Mapping[str, Any] | None = None,
    preset: str | None = None,
    quiet: bool = False,
    overwrite: bool = False,
) -> Path:
    """Run the whole experiment and write its report.

    :param config: the configuration, a mapping of it or a YAML preset's path.
    :param collect: the collector, called as ``collect(path, objects, spec, progress=log.progress)``
        (``grasp_env.collection.collector.collect``); it resumes or reuses a file made with the same arguments.
    :param data_fingerprint: JSON-able facts that change the data without changing the collection arguments
        (the object definitions); part of the cache key.
    :param preset: the preset's name, recorded.
    :param quiet: print no progress.
    :param overwrite: replace a finished run of the same name (else refused before any work).
    :returns: the run's folder, ``<output_root>/<name>``.
    :raises grasp_env.outputs.OutputExistsError: when the run's folder holds a finished run and not ``overwrite``.
    :raises grasp_env.outputs.OutputNotWritableError: when the run's folder cannot be written.
    :raises ValueError: for an invalid configuration.

    A run of ``compare_with`` without ``results.json`` is left out of the comparison, and the log says so."""
    if isinstance(config, (str, Path)):
        config = ExperimentConfig.from_yaml(config)
    elif not isinstance(config, ExperimentConfig):
        config = ExperimentConfig.from_dict(config)
    log = Log(quiet)
    run_dir = claim_run_dir(
        Path(config.output_root) / config.name, FINISHED_RUN_FILES, overwrite, "a finished reproduction run"
    )
    present, missing = split_compared_runs(config.compare_with)
    if missing:
        print(
            f"note: comparison skipped for {', '.join(missing)}: no results.json there (run that preset first, "
            f"then scripts/reproduce.py --rebuild-report {run_dir} --compare {' '.join(missing)} to add it)",
            file=sys.stderr,
        )
        config = dataclasses.replace(config, compare_with=present)
    started_at = datetime.now(timezone.utc).isoformat(timespec="seconds")
    machine_start = machine()
    train_cfg = config.train_config
    if train_cfg.num_threads is not None:
        torch.set_num_threads(train_cfg.num_threads)
    run_versions = versions()

    with log.stage("data"):
        stores, clutter_stores = data.run(config, collect, data_fingerprint or {}, log)
    store = Path(stores.path)
    env_kwargs = {"robot": config.evaluation.robot, "image_size": config.data.image_size}
    with log.stage("held-out scenes"):
        scenes, heldout = data.heldout(config, store, env_kwargs)

    runner = config.evaluation.runner({**env_kwargs, "objects": config.all_objects})
    ctx = RunContext(config, run_dir, store, scenes, runner, log, clutter_stores=clutter_stores)
    try:
        checkpoints: dict[str, list[Path]] = {}
        for strategy in config.strategies:
            method, checkpoints[strategy] = strategies.run_strategy(ctx, strategy)
            ctx.record(f"strategy_{strategy}", method, checkpoints[strategy][-1])
        if "naive" in config.baselines:
            for strategy in config.strategies:
                ctx.record(f"naive_{strategy}", *strategies.run_naive(ctx, strategy, checkpoints[strategy][0]))
        if "joint" in config.baselines:
            ctx.record("joint", *baselines.run_joint(ctx))
        for name, method in baselines.run_policy_baselines(ctx).items():
            ctx.record(name, method)
        arm, arm_trials = arm_check.run(ctx)
        zero_shot, generated_trials = generated.run(ctx)
        clearing = None
        if config.clutter.rounds:
            if config.clutter.trains_network:
                ctx.record("clutter", *clutter.train_network(ctx))
            clearing = clutter.run_benchmark(ctx)
        robust, robust_trials = robustness.run(ctx, stores.randomized)
        sources, backbones = feature_sources.run(ctx, checkpoints)
        pictures = feature_pictures.run(ctx, backbones, env_kwargs)
    finally:
        runner.close()
    results = RunResults(
        name=config.name,
        preset=preset,
        started=started_at,
        config=config,
        versions=run_versions,
        command=tuple(sys.argv),
        data=stores,
        heldout=heldout,
        methods=dict(ctx.methods),
        arm_check=arm,
        generated=zero_shot,
        clutter=clearing,
        robustness=robust,
        feature_sources=sources,
        pictures=pictures,
        trials_executed_in_evaluation=runner.trials_run + arm_trials + generated_trials + robust_trials,
        evaluation_retried=tuple(r.to_dict() for r in runner.retries),
        timings=dict(log.timings),
        wall_time_s=time.perf_counter() - log.start,
        machine=MachineRecord(machine_start, machine()),
    )
    with log.stage("report"):
        write_report(add_findings(with_comparison(results, config.compare_with)), run_dir)
    log(f"report: {run_dir / 'report.md'} ({results.wall_time_s:.0f} s)")
    return run_dir


def rebuild_report(run_dir: str | Path, compare_with: Sequence[str | Path] | None = None) -> Path:
    """Derive a finished run's findings again from its ``results.json`` (so a change of their code shows) and
    rewrite its figures, ``results.json`` and ``report.md``.

    :param run_dir: the run's folder.
    :param compare_with: the folders of the runs to compare it with, read again (None: its ``compare_with``).
    :returns: the report's path.
    :raises FileNotFoundError: when the run or a compared run has no ``results.json``."""
    results = read_results(run_dir)
    others = results.config.compare_with if compare_with is None else compare_with
    return write_report(add_findings(with_comparison(results, others)), Path(run_dir))


def split_compared_runs(run_dirs: Sequence[str | Path]) -> tuple[list[str], list[str]]:
    """:param run_dirs: the folders of the runs to compare with.
    :returns: those that hold a ``results.json`` and those that do not, each in the given order."""
    present = [str(d) for d in run_dirs if (Path(d) / "results.json").is_file()]
    return present, [str(d) for d in run_dirs if str(d) not in present]


def load_compared_runs(run_dirs: Sequence[str | Path]) -> dict[str, RunResults]:
    """:param run_dirs: runs' folders.
    :returns: each run's results, by run name.
    :raises FileNotFoundError: naming a folder without ``results.json``."""
    out: dict[str, RunResults] = {}
    for run_dir in run_dirs:
        path = Path(run_dir) / "results.json"
        if not path.is_file():
            raise FileNotFoundError(f"compare_with: {path} not found (run that preset first, or leave {run_dir!s} out)")
        results = read_results(run_dir)
        out[results.name] = results
    return out


def with_comparison(results: RunResults, run_dirs: Sequence[str | Path]) -> RunResults:
    """:param results: a run's results.
    :param run_dirs: the folders of the runs to compare it with (none: no comparison).
    :returns: the results with their comparison (:func:`learners.experiment.run_comparison.compare_runs`)."""
    if not run_dirs:
        return dataclasses.replace(results, comparison=None)
    others = {label: run.compared() for label, run in load_compared_runs(run_dirs).items() if label != results.name}
    return dataclasses.replace(results, comparison=compare_runs(results.compared(), others, [str(d) for d in run_dirs]))
