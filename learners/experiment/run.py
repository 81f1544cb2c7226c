"""The paper's experiment end to end (Fig. 6 and 8): data, the two strategies, baselines, feature sources, report.

:func:`run_experiment` runs, from one :class:`ExperimentConfig` (YAML presets ``configs/reproduce/*.yaml``):

1. **Data**: one store file with every object (quasi-random policy), collected by the ``collect`` function the
   caller passes (``grasp_env.collection.collector.collect``; this package never imports the simulator itself) or reused
   from ``<cache_dir>/<key>/grasps.h5``, where ``key`` (:func:`learners.experiment.provenance.data_key`) hashes every
   collection argument and the caller's ``data_fingerprint`` (e.g. the object tables).
2. **Held-out scenes**: ``scenes_per_object`` per object from their own seed stream
   (:func:`learners.evaluation.closed_loop.heldout_seed`), checked disjoint from the stored training scenes (seeds and poses).
3. **Strategy A** (baseline on the complex objects, then the simple ones one at a time, CNN frozen, online
   EWC) and **strategy B** (simple first, then complex), with :func:`learners.training.train.run_sequence`; every task's
   checkpoint is evaluated on every object: ``R[i][j]``.
4. **Baselines**: naive fine-tuning (the same continual tasks from the same baseline checkpoint with
   ``lambda_reg = 0``, evaluated on the objects seen so far), joint training on all objects, the quasi-random
   collector policy (4 draws per scene) and the analytic principal-axis policy (deterministic: 1 trial).
5. **Feature sources**: the Grasping Features (strategy B's baseline CNN, trained for grasping on the simple
   objects), visual features (the same CNN trained for classification + segmentation on the same renders,
   :mod:`learners.model.visual`) and random features (the CNN at its initialisation); each frozen, a fresh FCC is
   trained for grasping the new (complex) objects with each of ``trials_per_object`` trials per object.
6. **Pictures** of the feature maps (Figs. 3-4) on a clean and a depth-noisy render (:mod:`learners.experiment.pictures`),
   the **findings** (:mod:`learners.experiment.findings`) and the **report** (:mod:`learners.experiment.report`):
   ``<output_root>/<name>/report.md``, ``results.json`` and the figures.

This module only orchestrates: each step's work is a call into the modules named above.
"""

from __future__ import annotations

import dataclasses
import json
import math
import sys
import time
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np
import torch

from grasp_env.collection.spec import CollectFn, CollectionSpec, check_int
from grasp_env.config import build, load_config
from grasp_env.conventions import COMPLEX_OBJECTS, SCENE_LAYOUTS, SIMPLE_OBJECTS, check_num_objects
from grasp_env.collection.workers import check_backend
import learners.evaluation.closed_loop as ev
from learners.model.data import GraspSceneDataset, augmentation_name, scenes_in_store, split_by_scene
from learners.experiment.findings import add_findings
from learners.model.network import GraspNet, GraspNetConfig, load_backbone
from learners.experiment.pictures import compute_pictures
from learners.experiment.provenance import data_key, machine, versions
from learners.experiment.report import read_results, write_report
from learners.experiment.run_comparison import compare_runs
from learners.training.train import PIPELINE_TRAINING, EWCConfig, TrainConfig, run_sequence, train_task
from learners.model.visual import VisualTrainConfig, describe, graspnet_with_backbone, load_recognition_data, \
    train_recognition

#: The paper's order of the objects (section 5.2).
FEATURE_SOURCES = ("grasping", "visual", "random")
STRATEGIES = {"A": ("complex", "simple"), "B": ("simple", "complex")}
CLUTTER_LAYOUTS = tuple(layout for layout in SCENE_LAYOUTS if layout != "single")
#: The policy baselines of the clearing benchmark (:func:`learners.evaluation.clearing.baseline_policies`), run when in
#: ``baselines``.
CLEARING_BASELINES = ("analytic", "quasi_random")


# ----------------------------------------------------------------------------------------------------
# Configuration


@dataclass(frozen=True)
class DataSpec(CollectionSpec):
    """The run's collection (one file, all objects, the quasi-random policy; the fields of
    :class:`grasp_env.collection.spec.CollectionSpec`) and the folder its files are cached in."""

    cache_dir: str = "runs/data"


@dataclass
class EvaluationSpec:
    """Closed-loop evaluation: held-out scenes per object, proposals tried per scene, seed, workers and where they
    run (``backend``, ``address``: :mod:`grasp_env.collection.workers`), robot."""

    scenes_per_object: int = 50
    proposals: int = ev.MAX_PROPOSALS
    seed: int = 1
    workers: int = 2
    robot: str = "gripper"
    #: methods whose final network is run again by the UR-10 arm on the same scenes and proposals
    arm_check: list[str] = field(default_factory=list)
    backend: str = "local"
    address: str | None = None
    #: average the network's outputs over the 8 symmetries of the image (test-time augmentation)
    test_time_symmetries: bool = False
    #: a proposal within this many pixels of a better one and turned by less than ``min_angle_deg`` from it is
    #: dropped (0: the k most confident cells, the paper's ranking); ``min_angle_deg`` None: distance alone
    min_distance_px: float = 0.0
    min_angle_deg: float | None = None

    def __post_init__(self) -> None:
        check_backend(self.backend, self.address, self.workers)
        self.proposal_options()  # a distance or angle out of range is refused here

    def proposal_options(self) -> dict[str, Any]:
        """The keyword arguments of :func:`learners.evaluation.closed_loop.evaluate_network` this section sets."""
        try:
            return ev.proposal_options(self.test_time_symmetries, self.min_distance_px, self.min_angle_deg)
        except ValueError as error:
            raise ValueError(f"evaluation.{error}") from None

    def runner(self, env_kwargs: Mapping[str, Any]) -> ev.TrialRunner:
        """A :class:`learners.evaluation.closed_loop.TrialRunner` of ``env_kwargs`` on this section's workers."""
        return ev.TrialRunner(env_kwargs, self.workers, backend=self.backend, address=self.address)


@dataclass
class FeatureSourcesSpec:
    """The feature-source comparison: frozen CNN from each source, a fresh FCC per size."""

    sources: list[str] = field(default_factory=lambda: list(FEATURE_SOURCES))
    trials_per_object: list[int] = field(default_factory=lambda: [100, 300, 1000])
    epochs: int = 15
    visual_epochs: int = 15
    visual_batch_size: int = 16


@dataclass
class PicturesSpec:
    """Feature pictures (Figs. 3-4): objects shown, the depth noise (m) of the noisy render."""

    objects: list[str] = field(default_factory=lambda: ["hammer", "cup"])
    depth_noise: float = 0.003


@dataclass
class GeneratedSpec:
    """Zero-shot evaluation on procedurally generated objects that nothing was trained on
    (:mod:`grasp_env.objects.generated`): the final networks of ``methods`` and the run's policy baselines on
    ``scenes_per_object`` held-out scenes of each object of the family ``objects`` (0: skipped)."""

    objects: str = "generated:eval"
    scenes_per_object: int = 0
    methods: list[str] = field(default_factory=list)

    def __post_init__(self) -> None:
        if self.scenes_per_object < 0:
            raise ValueError(f"generated.scenes_per_object: expected >= 0, got {self.scenes_per_object}")
        if not self.objects.startswith("generated"):
            raise ValueError(f"generated.objects: expected a generated family such as 'generated:eval', got "
                             f"{self.objects!r}")


@dataclass
class ClutterSpec:
    """The clearing benchmark (VGN's clutter removal, :mod:`learners.evaluation.clearing`): ``rounds`` rounds per layout of
    ``num_objects`` objects drawn from the run's objects, for the final networks of ``methods`` and the run's
    policy baselines (analytic, quasi-random), on held-out round seeds of the evaluation seed (0 rounds: skipped).

    With ``trials_per_layout`` > 0 the run also collects that many quasi-random trials per layout (the collector's
    clutter policy, ``trials_per_scene`` per scene, seed ``data_seed`` + the layout's place in ``layouts``) and
    trains ``clutter``: one network on the single-object store and the clutter stores together (the run's model
    and training, for ``epochs`` epochs: by default ``baseline_epochs`` from scratch, or ``continual_epochs`` from
    the weights of the run's final network ``init_from``), evaluated on the single-object held-out scenes like the
    other methods and benchmarked beside them (name it in ``methods``). A network declines below ``threshold`` (its best
    confidence; 0: never); with ``avoid_failed`` ([pixels, degrees]) it takes its best grasp that is no near copy
    of one failed since the last success, and the analytic grasp with ``analytic_avoid_failed``
    (:class:`grasp_env.collection.policies.FailedGraspAvoidance`); ``headline`` is the network the issue-11 figures are measured on;
    ``generated_objects`` (a generated family, or None) runs the benchmark again on those objects, never trained
    on, for the headline network and the policy baselines; each method of ``picture_methods`` has round
    ``picture_round`` of each layout drawn step by step."""

    rounds: int = 0
    num_objects: int = 5
    layouts: list[str] = field(default_factory=lambda: ["pile", "packed"])
    methods: list[str] = field(default_factory=list)
    threshold: float = 0.0
    trials_per_layout: int = 0
    trials_per_scene: int = 10
    data_seed: int = 11
    init_from: str | None = None
    epochs: int | None = None
    avoid_failed: list[float] | None = None
    analytic_avoid_failed: list[float] | None = None
    generated_objects: str | None = None
    headline: str | None = None
    picture_methods: list[str] = field(default_factory=list)
    picture_round: int = 0

    def __post_init__(self) -> None:
        check_int("clutter.rounds", self.rounds, 0)
        check_int("clutter.num_objects", self.num_objects, 2)
        check_int("clutter.trials_per_layout", self.trials_per_layout, 0)
        check_int("clutter.trials_per_scene", self.trials_per_scene, 1)
        check_int("clutter.data_seed", self.data_seed, 0)
        check_int("clutter.picture_round", self.picture_round, 0)
        if self.epochs is not None:
            check_int("clutter.epochs", self.epochs, 1)
        if not self.layouts or set(self.layouts) - set(CLUTTER_LAYOUTS) or len(set(self.layouts)) < len(self.layouts):
            raise ValueError(f"clutter.layouts: expected distinct layouts among {list(CLUTTER_LAYOUTS)}, got "
                             f"{self.layouts}")
        for layout in self.layouts:  # every layout's scenes hold num_objects objects
            check_num_objects(self.num_objects, layout, "clutter.num_objects")
        if isinstance(self.threshold, bool) or not 0.0 <= float(self.threshold) <= 1.0:
            raise ValueError(f"clutter.threshold: expected a confidence in [0, 1], got {self.threshold!r}")
        if self.generated_objects is not None and not self.generated_objects.startswith("generated"):
            raise ValueError(f"clutter.generated_objects: expected a generated family such as 'generated:eval', got "
                             f"{self.generated_objects!r}")
        if self.rounds and self.picture_round >= self.rounds:
            raise ValueError(f"clutter.picture_round: expected a round below clutter.rounds = {self.rounds}, got "
                             f"{self.picture_round}")
        if self.headline is not None and self.headline not in self.methods:
            raise ValueError(f"clutter.headline: expected one of clutter.methods {self.methods}, got {self.headline!r}")
        for key in ("avoid_failed", "analytic_avoid_failed"):
            self.avoidance(key)  # a setting out of range is refused here
        unknown = set(self.picture_methods) - {*self.methods, *CLEARING_BASELINES}
        if unknown:
            raise ValueError(f"clutter.picture_methods: expected methods the benchmark runs ({self.methods} or "
                             f"{list(CLEARING_BASELINES)}), got {sorted(unknown)}")

    def avoidance(self, key: str) -> Any:
        """The :class:`grasp_env.collection.policies.FailedGraspAvoidance` of ``avoid_failed`` or ``analytic_avoid_failed``
        (None when unset)."""
        from grasp_env.collection.policies import FailedGraspAvoidance

        value = getattr(self, key)
        if value is None:
            return None
        if len(value) != 2:
            raise ValueError(f"clutter.{key}: expected [pixels, degrees], got {value!r}")
        try:
            return FailedGraspAvoidance.in_degrees(*value)
        except ValueError as error:
            raise ValueError(f"clutter.{key}: {error}") from None

    @property
    def trains_network(self) -> bool:
        """Whether the run collects clutter data and trains the ``clutter`` network."""
        return self.trials_per_layout > 0

    def collection(self, data: CollectionSpec, layout: str) -> CollectionSpec:
        """The clutter collection of ``layout``: ``data``'s robot, image size, workers and backend."""
        return dataclasses.replace(data, trials_per_object=self.trials_per_layout, trials_per_scene=self.trials_per_scene,
                                   seed=self.data_seed + self.layouts.index(layout), min_positives=0,
                                   max_extra_scenes=None, layout=layout, num_objects=self.num_objects)


@dataclass
class ExperimentConfig:
    """A whole reproduction run (see the module docstring). ``model``/``train``/``ewc`` are the learner's
    sections (:class:`learners.model.network.GraspNetConfig`, :class:`learners.training.train.TrainConfig`, ``EWCConfig``);
    ``model.image_size`` is always ``data.image_size``. ``headline`` is the method the issue-10 figures are
    measured on (:func:`learners.experiment.findings.targets`); ``compare_with`` lists other runs' directories whose
    learned methods the report shows beside this run's (:mod:`learners.experiment.run_comparison`); ``justification`` maps
    a setting's key (``model.head``, ``evaluation.test_time_symmetries``, ...) to the validation figure that
    chose it, quoted by the report's deviations (:func:`learners.experiment.findings.deviations`)."""

    name: str = "reproduce"
    output_root: str = "runs"
    simple_objects: list[str] = field(default_factory=lambda: list(SIMPLE_OBJECTS))
    complex_objects: list[str] = field(default_factory=lambda: list(COMPLEX_OBJECTS))
    strategies: list[str] = field(default_factory=lambda: ["A", "B"])
    data: DataSpec = field(default_factory=DataSpec)
    model: dict[str, Any] = field(default_factory=dict)
    train: dict[str, Any] = field(default_factory=dict)
    ewc: dict[str, Any] = field(default_factory=lambda: {"lambda_reg": 1000.0, "gamma": 1.0})
    baseline_epochs: int = 15
    continual_epochs: int = 7
    val_fraction: float = 0.1
    augment: bool | str = False  # see learners.model.data.augmentation_name
    evaluation: EvaluationSpec = field(default_factory=EvaluationSpec)
    baselines: list[str] = field(default_factory=lambda: ["naive", "joint", "quasi_random", "analytic"])
    feature_sources: FeatureSourcesSpec = field(default_factory=FeatureSourcesSpec)
    pictures: PicturesSpec = field(default_factory=PicturesSpec)
    generated: GeneratedSpec = field(default_factory=GeneratedSpec)
    clutter: ClutterSpec = field(default_factory=ClutterSpec)
    headline: str = "strategy_B"
    compare_with: list[str] = field(default_factory=list)
    justification: dict[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for name in self.strategies:
            if name not in STRATEGIES:
                raise ValueError(f"strategies: expected names among {sorted(STRATEGIES)}, got {name!r}")
        known = {"naive", "joint", "quasi_random", "analytic"}
        if set(self.baselines) - known:
            raise ValueError(f"baselines: expected some of {sorted(known)}, got {self.baselines}")
        if set(self.feature_sources.sources) - set(FEATURE_SOURCES):
            raise ValueError(f"feature_sources.sources: expected some of {FEATURE_SOURCES}, got "
                             f"{self.feature_sources.sources}")
        if "grasping" in self.feature_sources.sources and "B" not in self.strategies:
            raise ValueError("the grasping feature source is strategy B's baseline CNN: keep strategy B")
        if not self.simple_objects or not self.complex_objects:
            raise ValueError("simple_objects and complex_objects must both be non-empty")
        overlap = set(self.simple_objects) & set(self.complex_objects)
        if overlap:
            raise ValueError(f"objects {sorted(overlap)} are both simple and complex")
        augmentation_name(self.augment)
        networks = [f"strategy_{s}" for s in self.strategies]
        networks += [f"naive_{s}" for s in self.strategies if "naive" in self.baselines]
        networks += ["joint"] if "joint" in self.baselines else []
        for key, chosen in (("evaluation.arm_check", self.evaluation.arm_check),
                            ("generated.methods", self.generated.methods), ("headline", [self.headline])):
            if set(chosen) - set(networks):
                raise ValueError(f"{key}: expected methods this run trains ({networks}), got {chosen}")
        if self.clutter.init_from is not None and self.clutter.init_from not in networks:
            raise ValueError(f"clutter.init_from: expected a method this run trains ({networks}), got "
                             f"{self.clutter.init_from!r}")
        clutter_networks = networks + (["clutter"] if self.clutter.trains_network else [])
        if set(self.clutter.methods) - set(clutter_networks):
            raise ValueError(f"clutter.methods: expected methods this run trains ({clutter_networks}; 'clutter' when "
                             f"clutter.trials_per_layout > 0), got {self.clutter.methods}")
        if not 1 <= self.evaluation.proposals <= 64:
            raise ValueError(f"evaluation.proposals: expected 1..64, got {self.evaluation.proposals}")
        if not all(0 < n <= self.data.trials_per_object for n in self.feature_sources.trials_per_object):
            raise ValueError(f"feature_sources.trials_per_object {self.feature_sources.trials_per_object} must lie in "
                             f"(0, data.trials_per_object = {self.data.trials_per_object}]")
        self.model_config  # validates the learner's sections
        self.train_config
        build(EWCConfig, self.ewc, "ewc")

    @property
    def all_objects(self) -> list[str]:
        return [*self.simple_objects, *self.complex_objects]

    @property
    def model_config(self) -> GraspNetConfig:
        return GraspNetConfig.from_dict({**self.model, "image_size": list(self.data.image_shape)})

    @property
    def train_config(self) -> TrainConfig:
        return build(TrainConfig, {"progress": False, "tensorboard": False, **self.train}, "train")

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, values: Mapping[str, Any]) -> "ExperimentConfig":
        """Build from a parsed YAML mapping (:func:`grasp_env.config.build`: unknown keys and mistyped values are
        refused in every section)."""
        return build(cls, values)

    @classmethod
    def from_yaml(cls, path: str | Path) -> "ExperimentConfig":
        return load_config(cls, path)


# ----------------------------------------------------------------------------------------------------
# Helpers


class Log:
    """Timestamped progress lines on stdout and per-stage wall times."""

    def __init__(self, quiet: bool = False) -> None:
        self.start = time.perf_counter()
        self.quiet = quiet
        self.timings: dict[str, float] = {}

    def __call__(self, message: str) -> None:
        if not self.quiet:
            print(f"[{time.perf_counter() - self.start:7.1f} s] {message}", flush=True)

    def stage(self, name: str) -> "_Stage":
        return _Stage(self, name)


class _Stage:
    def __init__(self, log: Log, name: str) -> None:
        self.log, self.name = log, name

    def __enter__(self) -> "_Stage":
        self.started = time.perf_counter()
        self.log(f"{self.name} ...")
        return self

    def __exit__(self, *exc: Any) -> None:
        seconds = time.perf_counter() - self.started
        self.log.timings[self.name] = self.log.timings.get(self.name, 0.0) + seconds
        self.log(f"{self.name} done in {seconds:.1f} s")


def _first_scenes(store: Path, objects: Sequence[str], trials_per_object: int, trials_per_scene: int) -> list:
    """The first ``ceil(trials_per_object / trials_per_scene)`` stored scenes of each object (collection order)."""
    per_object = math.ceil(trials_per_object / trials_per_scene)
    refs = scenes_in_store([store], objects)
    chosen = []
    for name in objects:
        group = [r for r in refs if r.object_name == name]
        if len(group) < per_object:
            raise ValueError(f"{name}: {trials_per_object} trials need {per_object} scenes, the store has {len(group)}")
        chosen += group[:per_object]
    return chosen


# ----------------------------------------------------------------------------------------------------
# The run


@dataclass
class _Context:
    config: ExperimentConfig
    run_dir: Path
    store: Path
    scenes: list[ev.HeldOutScene]
    runner: ev.TrialRunner
    log: Log
    results: dict[str, Any]
    final_checkpoints: dict[str, Path] = field(default_factory=dict)
    clutter_stores: dict[str, Path] = field(default_factory=dict)

    def scenes_of(self, objects: Sequence[str]) -> list[ev.HeldOutScene]:
        return [s for s in self.scenes if s.object_name in objects]

    def evaluate_checkpoint(self, path: Path, objects: Sequence[str]) -> tuple[dict, list[ev.SceneOutcome]]:
        model = GraspNet.from_checkpoint(path)
        return self.evaluate_model(model, objects)

    def evaluate_model(self, model: GraspNet, objects: Sequence[str]) -> tuple[dict, list[ev.SceneOutcome]]:
        evaluation = self.config.evaluation
        k = evaluation.proposals
        outcomes = ev.evaluate_network(self.runner, model, self.scenes_of(objects), k, **evaluation.proposal_options())
        return ev.per_object_scores(outcomes, k, objects), outcomes


def run_experiment(config: ExperimentConfig | Mapping[str, Any] | str | Path, collect: CollectFn,
                   data_fingerprint: Mapping[str, Any] | None = None, preset: str | None = None,
                   quiet: bool = False) -> Path:
    """Run the whole experiment and write the report; returns the run directory ``<output_root>/<name>``.

    :param collect: the collector, called as ``collect(path, objects, spec, progress=False)``
        (``grasp_env.collection.collector.collect``); it resumes or reuses a file made with the same arguments.
    :param data_fingerprint: JSON-able facts that change the data without changing the collection arguments
        (the object definitions); part of the cache key.
    """
    if isinstance(config, (str, Path)):
        config = ExperimentConfig.from_yaml(config)
    elif not isinstance(config, ExperimentConfig):
        config = ExperimentConfig.from_dict(config)
    missing = [d for d in config.compare_with if not (Path(d) / "results.json").is_file()]
    if missing:  # before any work, not after it
        raise FileNotFoundError(f"compare_with: no results.json in {missing}; run those presets first or leave them "
                                "out (--set compare_with=[])")
    log = Log(quiet)
    started_at = datetime.now(timezone.utc).isoformat(timespec="seconds")
    machine_start = machine()
    train_cfg = config.train_config
    if train_cfg.num_threads is not None:
        torch.set_num_threads(train_cfg.num_threads)
    run_dir = Path(config.output_root) / config.name
    run_dir.mkdir(parents=True, exist_ok=True)
    results: dict[str, Any] = {"name": config.name, "preset": preset, "started": started_at,
                               "config": config.to_dict(), "versions": versions(), "command": sys.argv}

    with log.stage("data"):
        store, summary = ensure_data(config, collect, data_fingerprint or {}, log)
        results["data"] = {"path": str(store), "summary": summary, "fingerprint": dict(data_fingerprint or {}),
                           "collection_seeds": f"scene i: SeedSequence([{config.data.seed}, i]) (grasp_env.collection.collector)"}
        clutter_stores: dict[str, Path] = {}
        if config.clutter.rounds and config.clutter.trains_network:
            collected = ensure_clutter_data(config, collect, data_fingerprint or {}, log)
            clutter_stores = {layout: path for layout, (path, _) in collected.items()}
            results["data"]["clutter"] = {
                layout: {"path": str(path), "summary": summary, "seed": config.clutter.collection(config.data, layout).seed}
                for layout, (path, summary) in collected.items()}

    env_kwargs = {"robot": config.evaluation.robot, "image_size": config.data.image_size}
    with log.stage("held-out scenes"):
        scenes = ev.make_heldout_scenes(config.all_objects, config.evaluation.scenes_per_object,
                                        config.evaluation.seed, env_kwargs)
        disjoint = ev.check_heldout_against_training(scenes, [store])
        results["heldout"] = {
            "seed": config.evaluation.seed, "scenes_per_object": config.evaluation.scenes_per_object,
            "seed_rule": f"SeedSequence([{config.evaluation.seed}, {ev.HELDOUT_TAG:#x}, object_key(name), k])",
            "seeds": {name: [s.seed for s in scenes if s.object_name == name] for name in config.all_objects},
            "disjoint_from_training": disjoint}

    runner = config.evaluation.runner({**env_kwargs, "objects": config.all_objects})
    ctx = _Context(config, run_dir, store, scenes, runner, log, results, clutter_stores=clutter_stores)
    try:
        results["methods"], results["outcomes"], results["continual"], results["training"] = {}, {}, {}, {}
        checkpoints: dict[str, list[Path]] = {}
        for strategy in config.strategies:
            checkpoints[strategy] = _run_strategy(ctx, strategy)
        if "naive" in config.baselines:
            for strategy in config.strategies:
                _run_naive(ctx, strategy, checkpoints[strategy][0])
        if "joint" in config.baselines:
            _run_joint(ctx)
        if "quasi_random" in config.baselines or "analytic" in config.baselines:
            _run_policy_baselines(ctx)
        arm_trials = _run_arm_check(ctx)
        generated_trials = _run_generated(ctx)
        _run_clutter(ctx)
        backbones = _run_feature_sources(ctx, checkpoints)
        if config.pictures.objects:
            with log.stage("feature pictures"):
                results["pictures"] = compute_pictures(
                    store, config.pictures.objects, backbones, env_kwargs, config.pictures.depth_noise,
                    noise_seed=config.evaluation.seed, depth_scale=config.model_config.depth_scale,
                    out_file=run_dir / "features.npz")
    finally:
        runner.close()
    results["trials_executed_in_evaluation"] = runner.trials_run + arm_trials + generated_trials
    # the scenes run again after a worker died (the arm check's too: it runs on the same pool)
    results["evaluation_retried"] = [r.to_dict() for r in runner.retries]
    results["timings"] = dict(log.timings)
    results["wall_time_s"] = time.perf_counter() - log.start
    results["machine"] = {"start": machine_start, "end": machine()}
    with log.stage("report"):
        write_report(add_findings(_with_comparison(results, config.compare_with)), run_dir)
    log(f"report: {run_dir / 'report.md'} ({results['wall_time_s']:.0f} s)")
    return run_dir


def rebuild_report(run_dir: str | Path, compare_with: Sequence[str | Path] | None = None) -> Path:
    """Derive the findings of a finished run again from its ``results.json`` (so a change of their code shows) and
    rewrite its figures and ``report.md``, compared with the runs of ``compare_with`` (default: the run's
    ``compare_with`` setting) read again; returns the report's path."""
    results = read_results(run_dir)
    others = results["config"].get("compare_with", []) if compare_with is None else compare_with
    return write_report(add_findings(_with_comparison(results, others)), Path(run_dir))


def load_compared_runs(run_dirs: Sequence[str | Path]) -> dict[str, dict[str, Any]]:
    """The results of each run directory, by run name; a missing ``results.json`` raises a FileNotFoundError
    naming it."""
    out: dict[str, dict[str, Any]] = {}
    for run_dir in run_dirs:
        path = Path(run_dir) / "results.json"
        if not path.is_file():
            raise FileNotFoundError(f"compare_with: {path} not found (run that preset first, or leave {run_dir!s} out)")
        results = read_results(run_dir)
        out[results["name"]] = results
    return out


def _with_comparison(results: dict[str, Any], run_dirs: Sequence[str | Path]) -> dict[str, Any]:
    """``results`` with ``results["comparison"]`` (:func:`learners.experiment.run_comparison.compare_runs`) against the runs
    in ``run_dirs`` (none: no comparison)."""
    results.pop("comparison", None)
    if run_dirs:
        others = {label: run for label, run in load_compared_runs(run_dirs).items() if label != results["name"]}
        results["comparison"] = {**compare_runs(results, others), "run_dirs": [str(d) for d in run_dirs]}
    return results


def ensure_data(config: ExperimentConfig, collect: CollectFn, fingerprint: Mapping[str, Any],
                log: Log | None = None) -> tuple[Path, dict]:
    """Collect the run's store, or resume/reuse it: ``<cache_dir>/<data_key(...)>/grasps.h5``; returns its path
    and the collector's summary."""
    from grasp_env.collection.policies import QuasiRandomPolicy

    return _ensure_store(config.data, config.all_objects, QuasiRandomPolicy().describe(), fingerprint,
                         config.data.cache_dir, collect, log or Log())


def ensure_clutter_data(config: ExperimentConfig, collect: CollectFn, fingerprint: Mapping[str, Any],
                        log: Log | None = None) -> dict[str, tuple[Path, dict]]:
    """Collect (or resume/reuse) the clutter store of each of ``clutter.layouts``
    (``<cache_dir>/<layout>_<data_key(...)>/grasps.h5``, :meth:`ClutterSpec.collection`); returns layout -> its
    path and the collector's summary."""
    from grasp_env.collection.collector import clutter_quasi_random

    policy, log = clutter_quasi_random().describe(), log or Log()
    return {layout: _ensure_store(config.clutter.collection(config.data, layout), config.all_objects, policy,
                                  fingerprint, config.data.cache_dir, collect, log, prefix=f"{layout}_")
            for layout in config.clutter.layouts}


def _ensure_store(spec: CollectionSpec, objects: Sequence[str], policy: Mapping[str, Any],
                  fingerprint: Mapping[str, Any], cache_dir: str, collect: CollectFn, log: Log,
                  prefix: str = "") -> tuple[Path, dict]:
    key = prefix + data_key(spec, objects, policy, fingerprint)
    path = Path(cache_dir) / key / "grasps.h5"
    path.parent.mkdir(parents=True, exist_ok=True)
    log(f"data: {path} ({'reusing/resuming' if path.exists() else 'collecting'})")
    result = collect(path, list(objects), spec, progress=False)
    summary = dict(result.summary)
    return Path(result.path), json.loads(json.dumps(summary, default=str))


def _sequence_dict(ctx: _Context, name: str, tasks: list[dict], lambda_reg: float | None = None,
                   init_checkpoint: Path | None = None) -> dict[str, Any]:
    config = ctx.config
    ewc = dict(config.ewc)
    if lambda_reg is not None:
        ewc["lambda_reg"] = lambda_reg
    train = {"progress": False, "tensorboard": False, **config.train}
    return {"name": name, "output_dir": str(ctx.run_dir / "train" / name),
            "model": None if init_checkpoint else config.model_config.to_dict(), "train": train, "ewc": ewc,
            "data": {"paths": [str(ctx.store)], "val_fraction": config.val_fraction, "augment": config.augment},
            "init_checkpoint": str(init_checkpoint) if init_checkpoint else None, "tasks": tasks}


def _strategy_tasks(config: ExperimentConfig, strategy: str) -> tuple[list[str], list[str], list[dict]]:
    first, then = STRATEGIES[strategy]
    base = config.simple_objects if first == "simple" else config.complex_objects
    rest = config.simple_objects if then == "simple" else config.complex_objects
    tasks = [{"name": f"baseline_{first}", "mode": "baseline", "objects": list(base), "epochs": config.baseline_epochs}]
    tasks += [{"name": name, "mode": "continual", "objects": [name], "epochs": config.continual_epochs} for name in rest]
    return list(base), list(rest), tasks


def _task_checkpoints(train_dir: Path, history_length: int) -> list[Path]:
    paths = sorted((train_dir / "tasks").glob("*.pt"))
    if len(paths) != history_length:
        raise RuntimeError(f"expected {history_length} task checkpoints in {train_dir / 'tasks'}, found {len(paths)}")
    return paths


def _matrix_entry(ctx: _Context, label: str, matrix_rows: list, tasks: list[str], objects: list[str],
                  learned_at: list[int]) -> dict[str, Any]:
    k = ctx.config.evaluation.proposals
    matrices = {str(kk): [[row.get(name, {}).get("success_at", [math.nan] * k)[kk - 1] for name in objects]
                          for row in matrix_rows] for kk in range(1, k + 1)}
    entry = {"tasks": tasks, "objects": objects, "learned_at": learned_at, "matrix": matrices,
             "rows": matrix_rows, "metrics": {}}
    for kk in (1, k):
        entry["metrics"][str(kk)] = ev.continual_metrics(np.array(matrices[str(kk)]), learned_at)
        for per_object in ("forgetting", "learning_gain"):
            entry["metrics"][str(kk)][per_object] = {objects[j]: v for j, v in entry["metrics"][str(kk)][per_object].items()}
    ctx.results["continual"][label] = entry
    return entry


def _run_strategy(ctx: _Context, strategy: str) -> list[Path]:
    config, label = ctx.config, f"strategy_{strategy}"
    base, rest, tasks = _strategy_tasks(config, strategy)
    with ctx.log.stage(f"{label} training"):
        final = run_sequence(_sequence_dict(ctx, label, tasks), **PIPELINE_TRAINING)
    history = torch.load(final, weights_only=True)["history"]
    ctx.results["training"][label] = history
    checkpoints = _task_checkpoints(final.parent, len(tasks))
    objects = [*base, *rest]
    rows = []
    with ctx.log.stage(f"{label} evaluation"):
        for i, path in enumerate(checkpoints):
            table, outcomes = ctx.evaluate_checkpoint(path, objects)
            rows.append(table)
            ctx.log(f"  after task {tasks[i]['name']}: mean success@{config.evaluation.proposals} "
                    f"{ev.mean_success_at(table, config.evaluation.proposals):.3f}")
    ctx.results["methods"][label] = rows[-1]
    ctx.results["outcomes"][label] = [o.to_dict() for o in outcomes]
    ctx.final_checkpoints[label] = checkpoints[-1]
    learned_at = [0] * len(base) + list(range(1, len(rest) + 1))
    _matrix_entry(ctx, label, rows, [t["name"] for t in tasks], objects, learned_at)
    return checkpoints


def _run_naive(ctx: _Context, strategy: str, baseline_checkpoint: Path) -> None:
    config, label = ctx.config, f"naive_{strategy}"
    base, rest, tasks = _strategy_tasks(config, strategy)
    with ctx.log.stage(f"{label} training"):
        final = run_sequence(_sequence_dict(ctx, label, tasks[1:], lambda_reg=0.0, init_checkpoint=baseline_checkpoint),
                             **PIPELINE_TRAINING)
    ctx.results["training"][label] = torch.load(final, weights_only=True)["history"][1:]
    checkpoints = _task_checkpoints(final.parent, len(tasks) - 1)
    objects = [*base, *rest]
    rows = [ctx.results["continual"][f"strategy_{strategy}"]["rows"][0]]  # the shared baseline checkpoint
    with ctx.log.stage(f"{label} evaluation"):
        for i, path in enumerate(checkpoints, start=1):
            seen = objects[:len(base) + i]
            table, outcomes = ctx.evaluate_checkpoint(path, seen)
            rows.append(table)
    ctx.results["methods"][label] = rows[-1]
    ctx.results["outcomes"][label] = [o.to_dict() for o in outcomes]
    ctx.final_checkpoints[label] = checkpoints[-1]
    learned_at = [0] * len(base) + list(range(1, len(rest) + 1))
    _matrix_entry(ctx, label, rows, [t["name"] for t in tasks], objects, learned_at)


def _run_joint(ctx: _Context) -> None:
    config = ctx.config
    _train_and_evaluate(ctx, "joint", {"name": "joint_all", "mode": "baseline", "objects": config.all_objects,
                                       "epochs": config.baseline_epochs})


def _train_and_evaluate(ctx: _Context, label: str, task: dict[str, Any], init_checkpoint: Path | None = None) -> None:
    """Train the one-task network ``label`` (from ``init_checkpoint``'s weights if given) and evaluate it on the
    held-out scenes of every object."""
    with ctx.log.stage(f"{label} training"):
        final = run_sequence(_sequence_dict(ctx, label, [task], init_checkpoint=init_checkpoint), **PIPELINE_TRAINING)
    ctx.results["training"][label] = torch.load(final, weights_only=True)["history"]
    with ctx.log.stage(f"{label} evaluation"):
        table, outcomes = ctx.evaluate_checkpoint(final, ctx.config.all_objects)
    ctx.results["methods"][label] = table
    ctx.results["outcomes"][label] = [o.to_dict() for o in outcomes]
    ctx.final_checkpoints[label] = final


def _run_arm_check(ctx: _Context) -> int:
    """Run the final networks of ``evaluation.arm_check`` again with the UR-10 arm, on the same held-out scenes
    (the camera images are the same in both modes) and so the same ranked proposals; returns the trials run."""
    config = ctx.config
    labels = config.evaluation.arm_check
    if not labels:
        return 0
    k = config.evaluation.proposals
    env_kwargs = {"robot": "ur10", "image_size": config.data.image_size, "objects": config.all_objects}
    out: dict[str, Any] = {}
    # On the evaluation's workers (a second pool would wait for CPUs that the first holds on a full Ray cluster).
    with ctx.log.stage("UR-10 arm check"), ev.TrialRunner(env_kwargs, pool=ctx.runner.pool) as arm:
        for label in labels:
            objects = ev.table_objects(ctx.results["methods"][label])
            model = GraspNet.from_checkpoint(ctx.final_checkpoints[label])
            outcomes = ev.evaluate_network(arm, model, ctx.scenes_of(objects), k, **config.evaluation.proposal_options())
            free = {(o["object"], o["number"]): ev.SceneOutcome.from_dict(o) for o in ctx.results["outcomes"][label]}
            same = [free[(o.object_name, o.number)].first_success == o.first_success for o in outcomes]
            out[label] = {"table": ev.per_object_scores(outcomes, k, objects),
                          "same_first_success": float(np.mean(same)),
                          "outcomes": [o.to_dict() for o in outcomes]}
            ctx.log(f"  {label} on the UR-10: mean success@{k} {ev.mean_success_at(out[label]['table'], k):.3f} "
                    f"(gripper {ev.mean_success_at(ctx.results['methods'][label], k):.3f})")
        trials = arm.trials_run
    ctx.results["arm_check"] = {"robot": "ur10", "methods": out}
    return trials


def _policy_baseline(config: ExperimentConfig, name: str, runner: ev.TrialRunner, scenes: Sequence[ev.HeldOutScene],
                     objects: Sequence[str]) -> tuple[dict, list[ev.SceneOutcome]]:
    """The per-object table (its policy described under ``_policy``) and the outcomes of the policy baseline
    ``name`` (``quasi_random``: k draws per scene; ``analytic``: its one deterministic grasp) on ``scenes``."""
    from grasp_env.collection.policies import PrincipalAxisPolicy, QuasiRandomPolicy

    k = config.evaluation.proposals
    policy, draws = {"quasi_random": (QuasiRandomPolicy(), k), "analytic": (PrincipalAxisPolicy(), 1)}[name]
    outcomes = runner.run(scenes, ev.policy_actions(policy, scenes, draws, config.evaluation.seed), k)
    table = ev.per_object_scores(outcomes, k, objects)
    table["_policy"] = {**policy.describe(), "proposals_per_scene": draws}
    return table, outcomes


def _run_policy_baselines(ctx: _Context) -> None:
    config = ctx.config
    for name in ("quasi_random", "analytic"):
        if name not in config.baselines:
            continue
        with ctx.log.stage(f"{name} evaluation"):
            table, outcomes = _policy_baseline(config, name, ctx.runner, ctx.scenes, config.all_objects)
        ctx.results["methods"][name] = table
        ctx.results["outcomes"][name] = [o.to_dict() for o in outcomes]


def _run_generated(ctx: _Context) -> int:
    """Evaluate the final networks of ``generated.methods`` and the policy baselines zero-shot on the generated
    objects (their own held-out scenes, on the evaluation's workers); returns the trials run."""
    from grasp_env.objects.resolve import set_members

    config, spec = ctx.config, ctx.config.generated
    if not spec.scenes_per_object:
        return 0
    objects = list(set_members(spec.objects))
    trained = sorted(set(objects) & set(config.all_objects))
    if trained:
        raise ValueError(f"generated.objects {spec.objects!r}: {trained} are also trained on; pick a family "
                         "disjoint from simple_objects and complex_objects")
    k = config.evaluation.proposals
    env_kwargs = {"robot": config.evaluation.robot, "image_size": config.data.image_size}
    out: dict[str, Any] = {"family": spec.objects, "objects": objects, "scenes_per_object": spec.scenes_per_object,
                           "methods": {}, "outcomes": {}}
    with ctx.log.stage("generated objects"), \
            ev.TrialRunner({**env_kwargs, "objects": objects}, pool=ctx.runner.pool) as runner:
        scenes = ev.make_heldout_scenes(objects, spec.scenes_per_object, config.evaluation.seed, env_kwargs)
        out["disjoint_from_training"] = ev.check_heldout_against_training(scenes, [ctx.store])
        for label in spec.methods:
            model = GraspNet.from_checkpoint(ctx.final_checkpoints[label])
            outcomes = ev.evaluate_network(runner, model, scenes, k, **config.evaluation.proposal_options())
            out["methods"][label] = ev.per_object_scores(outcomes, k, objects)
            out["outcomes"][label] = [o.to_dict() for o in outcomes]
        for name in ("analytic", "quasi_random"):
            if name in config.baselines:
                out["methods"][name], outcomes = _policy_baseline(config, name, runner, scenes, objects)
                out["outcomes"][name] = [o.to_dict() for o in outcomes]
        for label, table in out["methods"].items():
            ctx.log(f"  {label} on {len(objects)} generated objects: mean success@1 "
                    f"{ev.mean_success_at(table, 1):.3f}, success@{k} {ev.mean_success_at(table, k):.3f}")
        trials = runner.trials_run
    ctx.results["generated"] = out
    return trials


def _run_clutter(ctx: _Context) -> None:
    """The clearing benchmark of ``clutter.methods`` and the policy baselines on the run's objects (and on
    ``clutter.generated_objects``), after training the ``clutter`` network when the run collected clutter data;
    its rounds run on the evaluation's workers and one round per layout is drawn for ``clutter.picture_methods``."""
    from grasp_env.objects.resolve import set_members
    from learners.evaluation.clearing import (BENCHMARK_HEADER, ClearingNetworkPolicy, baseline_policies, check_rounds_held_out,
                                   draw_round, run_benchmark)
    from learners.model.network import load_checkpoint

    config, spec = ctx.config, ctx.config.clutter
    if not spec.rounds:
        return
    if spec.trains_network:
        _run_clutter_network(ctx)
    policies: dict[str, Any] = {}
    for label in spec.methods:
        policies[label] = ClearingNetworkPolicy(load_checkpoint(ctx.final_checkpoints[label]), spec.threshold,
                                                config.evaluation.test_time_symmetries, spec.avoidance("avoid_failed"))
    baselines = baseline_policies(spec.avoidance("analytic_avoid_failed"))
    policies.update({name: baselines[name] for name in CLEARING_BASELINES if name in config.baselines})
    check_rounds_held_out([ctx.store, *ctx.clutter_stores.values()], config.evaluation.seed, spec.layouts, spec.rounds)
    env_kwargs = {"robot": config.evaluation.robot, "image_size": config.data.image_size,
                  "num_objects": spec.num_objects}
    families = {"built-in": list(config.all_objects)}
    if spec.generated_objects:
        families["generated"] = list(set_members(spec.generated_objects))
        trained = sorted(set(families["generated"]) & set(config.all_objects))
        if trained:
            raise ValueError(f"clutter.generated_objects {spec.generated_objects!r}: {trained} are also trained on")
    out: dict[str, Any] = {"seed": config.evaluation.seed, "rounds": spec.rounds, "num_objects": spec.num_objects,
                           "layouts": list(spec.layouts), "threshold": spec.threshold,
                           "seed_rule": "round r of layout L: env reset seed from SeedSequence([seed, CLEARING_TAG, "
                                        "crc32(L), r]), the policy's from the same with a last entry 1 "
                                        "(grasp_env.collection.clearing.round_seeds)",
                           "families": {}, "pictures": {}}
    for family, objects in families.items():
        with ctx.log.stage(f"clearing benchmark, {family} objects"):
            ctx.log("  " + BENCHMARK_HEADER)
            methods = {name: (policy, {**env_kwargs, "objects": objects}) for name, policy in policies.items()
                       if family == "built-in" or name in (spec.headline, *CLEARING_BASELINES)}
            out["families"][family] = {
                "objects": objects,
                "methods": run_benchmark(ctx.runner.pool, methods, spec.layouts, spec.rounds, config.evaluation.seed,
                                         log=lambda line: ctx.log("  " + line))}
    with ctx.log.stage("clearing pictures"):
        for name in spec.picture_methods:
            for layout in spec.layouts:
                file = f"clearing_{name}_{layout}.png"
                played, _ = draw_round(policies[name], {**env_kwargs, "objects": families["built-in"], "layout": layout},
                                       config.evaluation.seed, spec.picture_round, ctx.run_dir / file)
                out["pictures"].setdefault(name, {})[layout] = {"file": file, "round": played.to_dict()}
    ctx.results["clutter"] = out


def _run_clutter_network(ctx: _Context) -> None:
    """Train ``clutter`` (one task on the single-object store and the clutter stores, from scratch or from
    ``clutter.init_from``'s weights, for ``clutter.epochs``) and evaluate it on the single-object held-out scenes."""
    config, start = ctx.config, ctx.config.clutter.init_from
    datasets = [str(ctx.store), *(str(p) for p in ctx.clutter_stores.values())]
    epochs = config.clutter.epochs or (config.baseline_epochs if start is None else config.continual_epochs)
    _train_and_evaluate(ctx, "clutter", {"name": "clutter_all", "mode": "baseline", "objects": None,
                                         "datasets": datasets, "epochs": epochs},
                        init_checkpoint=None if start is None else ctx.final_checkpoints[start])


def _run_feature_sources(ctx: _Context, checkpoints: Mapping[str, list[Path]]) -> dict[str, Any]:
    """Frozen CNN per source + a fresh FCC trained on the new objects with each trial budget; returns the
    backbones (for the pictures)."""
    config = ctx.config
    spec = config.feature_sources
    model_cfg, train_cfg = config.model_config, config.train_config
    new_objects = list(config.complex_objects)
    base_objects = list(config.simple_objects)
    backbones: dict[str, Any] = {}
    out: dict[str, Any] = {"new_objects": new_objects, "pretraining_objects": base_objects,
                           "trials_per_object": list(spec.trials_per_object), "epochs": spec.epochs, "curves": {}}
    if "B" in checkpoints:
        backbones["grasping"] = load_backbone(checkpoints["B"][0])
    if "visual" in spec.sources or config.pictures.objects:
        with ctx.log.stage("visual pretraining"):
            # The same renders the Grasping Features were trained on: strategy B's baseline training split.
            train_refs, _ = split_by_scene(scenes_in_store([ctx.store], base_objects), config.val_fraction,
                                           seed=train_cfg.seed)
            data = load_recognition_data([(r.path, r.index) for r in train_refs], model_cfg)
            visual_cfg = VisualTrainConfig(epochs=spec.visual_epochs, batch_size=spec.visual_batch_size,
                                           lr=train_cfg.lr, seed=train_cfg.seed)
            net, history = train_recognition(data, model_cfg, visual_cfg)
            backbones["visual"] = net.backbone
            out["visual_training"] = {**describe(visual_cfg, data.classes, history), "scenes": len(data.labels)}
    for source in spec.sources:
        curve = []
        with ctx.log.stage(f"feature source {source}"):
            for n in spec.trials_per_object:
                refs = _first_scenes(ctx.store, new_objects, n, config.data.trials_per_scene)
                data = GraspSceneDataset(refs, model_cfg, augment=config.augment, seed=train_cfg.seed).preload()
                model = graspnet_with_backbone(model_cfg, backbones.get(source) if source != "random" else None,
                                               seed=train_cfg.seed + 7919)
                fcc_cfg = dataclasses.replace(train_cfg, epochs=spec.epochs)
                train_task(model, data, None, "transfer", fcc_cfg, task_name=f"{source}_{n}")
                table, _ = ctx.evaluate_model(model, new_objects)
                k = config.evaluation.proposals
                curve.append({"trials_per_object": n, "train_trials": data.num_trials(), "train_scenes": len(data),
                              "mean_success_at": [ev.mean_success_at(table, kk) for kk in range(1, k + 1)],
                              "per_object": table})
                ctx.log(f"  {source} features, {n} trials/object: mean success@{k} {curve[-1]['mean_success_at'][-1]:.3f}")
        out["curves"][source] = curve
    if "random" in spec.sources:
        backbones["random"] = graspnet_with_backbone(model_cfg, None, seed=train_cfg.seed + 7919).backbone
    if spec.sources:
        ctx.results["feature_sources"] = out
    return backbones
