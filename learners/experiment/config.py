"""The configuration of a reproduction run: one :class:`ExperimentConfig` (YAML presets in ``configs/reproduce/``)
with a section per stage, each checked when it is built."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import learners.evaluation.closed_loop as ev
from grasp_env.collection.spec import CollectionSpec, check_int
from grasp_env.collection.workers import check_backend
from grasp_env.config import build, load_config
from grasp_env.conventions import (
    COMPLEX_OBJECTS,
    SCENE_LAYOUTS,
    SCENE_OUT_OF_VIEW,
    SIMPLE_OBJECTS,
    check_num_objects,
)
from grasp_env.validate import check_choice
from learners.continual.strategies import build_strategy, describe_continual
from learners.continual.strategy import Strategy
from learners.model.data import augmentation_name
from learners.model.network import GraspNetConfig
from learners.training.sequence_config import EWCConfig, TrainConfig

#: The frozen CNNs the feature-source stage compares.
FEATURE_SOURCES = ("grasping", "visual", "random")
#: Each strategy's order of the object groups: the baseline task's group, then the group taught one at a time.
STRATEGIES = {"A": ("complex", "simple"), "B": ("simple", "complex")}
#: The scene layouts of the clearing benchmark.
CLUTTER_LAYOUTS = tuple(layout for layout in SCENE_LAYOUTS if layout != "single")
#: The policy baselines of the clearing benchmark (:func:`learners.evaluation.clearing.baseline_policies`), run
#: when named in ``baselines``.
CLEARING_BASELINES = ("analytic", "quasi_random")
#: The names ``baselines`` accepts.
BASELINES = ("naive", "joint", "quasi_random", "analytic")


@dataclass(frozen=True)
class DataSpec(CollectionSpec):
    """The run's collection (one file, every object, the quasi-random policy).

    :param cache_dir: the folder the collections are cached in, one sub-folder per cache key
        (:func:`learners.experiment.provenance.data_key`).

    The other fields are :class:`grasp_env.collection.spec.CollectionSpec`'s.
    """

    cache_dir: str = "runs/data"


@dataclass
class EvaluationSpec:
    """Closed-loop evaluation on held-out scenes.

    :param scenes_per_object: held-out scenes per object.
    :param proposals: proposals tried per scene, in rank order (k of success@k), 1..64.
    :param seed: the evaluation seed (held-out scenes, policy draws, clearing rounds, depth noise).
    :param workers: env workers (0: in this process).
    :param robot: the robot that executes the grasps (``gripper`` or ``ur10``).
    :param arm_check: methods whose final network is run again by the UR-10 arm on the same scenes.
    :param backend: where the workers run (``local`` or ``ray``, :mod:`grasp_env.collection.workers`).
    :param address: the Ray cluster to join (None: a local one).
    :param test_time_symmetries: average the network's outputs over the 8 symmetries of the image.
    :param min_distance_px: a proposal within this many pixels of a better one (and turned by less than
        ``min_angle_deg`` from it) is dropped; 0: the k most confident cells.
    :param min_angle_deg: degrees; None: the distance alone decides.
    :raises ValueError: for a backend, address, distance or angle out of range.
    """

    scenes_per_object: int = 50
    proposals: int = ev.MAX_PROPOSALS
    seed: int = 1
    workers: int = 2
    robot: str = "gripper"
    arm_check: list[str] = field(default_factory=list)
    backend: str = "local"
    address: str | None = None
    test_time_symmetries: bool = False
    min_distance_px: float = 0.0
    min_angle_deg: float | None = None

    def __post_init__(self) -> None:
        check_backend(self.backend, self.address, self.workers)
        self.proposal_options()

    def proposal_options(self) -> dict[str, Any]:
        """:returns: the keyword arguments of :func:`learners.evaluation.closed_loop.evaluate_network` this
            section sets.
        :raises ValueError: for a distance or angle out of range, naming the ``evaluation`` key."""
        try:
            return ev.proposal_options(self.test_time_symmetries, self.min_distance_px, self.min_angle_deg)
        except ValueError as error:
            raise ValueError(f"evaluation.{error}") from None

    def runner(self, env_kwargs: Mapping[str, Any]) -> ev.TrialRunner:
        """:param env_kwargs: the GraspTuple-v0 arguments of the workers' envs.
        :returns: a :class:`learners.evaluation.closed_loop.TrialRunner` on this section's workers."""
        return ev.TrialRunner(env_kwargs, self.workers, backend=self.backend, address=self.address)


@dataclass
class FeatureSourcesSpec:
    """The feature-source comparison: a frozen CNN from each source, a fresh FCC per data size.

    :param sources: among :data:`FEATURE_SOURCES`.
    :param trials_per_object: the data sizes, trials per new object (each at most ``data.trials_per_object``).
    :param epochs: epochs of each FCC.
    :param visual_epochs: epochs of the visual (classification + segmentation) pretraining.
    :param visual_batch_size: its batch size.
    """

    sources: list[str] = field(default_factory=lambda: list(FEATURE_SOURCES))
    trials_per_object: list[int] = field(default_factory=lambda: [100, 300, 1000])
    epochs: int = 15
    visual_epochs: int = 15
    visual_batch_size: int = 16


@dataclass
class PicturesSpec:
    """Feature pictures.

    :param objects: the objects shown (none: no pictures).
    :param depth_noise: the standard deviation (m) of the depth noise of the noisy render.
    """

    objects: list[str] = field(default_factory=lambda: ["hammer", "cup"])
    depth_noise: float = 0.003


def generated_members(family: str, key: str) -> list[str]:
    """:param family: a generated family (:func:`grasp_env.objects.generated.parse_family`), e.g. ``generated:eval``.
    :param key: the configuration key that holds it, for the message.
    :returns: the names of the family's objects.
    :raises ValueError: naming ``key`` when ``family`` names no generated family (a name that only starts with
        ``generated``, such as ``generated_eval``, included)."""
    from grasp_env.objects.generated import parse_family  # (pybullet: imported when a config is made)

    try:
        parsed = parse_family(family)
    except ValueError as error:
        raise ValueError(f"{key}: {error}") from None
    if parsed is None:
        raise ValueError(f"{key}: expected a generated family such as 'generated:eval', got {family!r}")
    return list(parsed.names())


@dataclass
class GeneratedSpec:
    """Zero-shot evaluation on procedurally generated objects that nothing was trained on
    (:mod:`grasp_env.objects.generated`).

    :param objects: the generated family, e.g. ``generated:eval``.
    :param scenes_per_object: held-out scenes per generated object (0: the stage is skipped).
    :param methods: the methods whose final networks are evaluated (beside the run's policy baselines).
    :raises ValueError: for a negative scene count or a family that is not generated.
    """

    objects: str = "generated:eval"
    scenes_per_object: int = 0
    methods: list[str] = field(default_factory=list)

    def __post_init__(self) -> None:
        if self.scenes_per_object < 0:
            raise ValueError(f"generated.scenes_per_object: expected >= 0, got {self.scenes_per_object}")
        self.members()

    def members(self) -> list[str]:
        """:returns: the names of the family's objects.
        :raises ValueError: when ``objects`` names no generated family."""
        return generated_members(self.objects, "generated.objects")


@dataclass
class ClutterSpec:
    """The clearing benchmark (:mod:`learners.evaluation.clearing`) and the clutter network.

    :param rounds: rounds per layout, on held-out round seeds of the evaluation seed (0: the stage is skipped).
    :param num_objects: objects per round, drawn from the run's objects (>= 2).
    :param layouts: distinct layouts among :data:`CLUTTER_LAYOUTS`.
    :param methods: the networks benchmarked beside the policy baselines (``clutter``: the clutter network).
    :param threshold: a network declines below this best confidence, in [0, 1] (0: never).
    :param trials_per_layout: quasi-random clutter trials collected per layout to train the ``clutter`` network
        on, with the single-object store (0: no clutter network).
    :param trials_per_scene: trials per clutter scene.
    :param data_seed: the collection seed of the first layout (the next layouts: + their place in ``layouts``).
    :param init_from: the run's network whose weights the clutter network starts from (None: from scratch).
    :param epochs: the clutter network's epochs (None: ``baseline_epochs`` from scratch, ``continual_epochs``
        from ``init_from``).
    :param avoid_failed: ``[pixels, degrees]``: a network takes its best grasp that is no near copy of one
        failed since the last success (:class:`grasp_env.collection.policies.FailedGraspAvoidance`); None: off.
    :param analytic_avoid_failed: the same for the analytic grasp.
    :param generated_objects: a generated family the headline network and the policy baselines are
        benchmarked on again (None: none).
    :param headline: the network of ``methods`` the clearing targets are measured on.
    :param picture_methods: methods whose round ``picture_round`` of each layout is drawn step by step.
    :param picture_round: that round, below ``rounds``.
    :param seeds: the evaluation seeds the benchmark runs on, ``rounds`` rounds each (None: the run's
        ``evaluation.seed`` alone); with several, the report gives each rate's mean +- std across them beside the
        pooled interval (:func:`learners.evaluation.clearing.run_seeds_benchmark`).
    :param scene_out_of_view: GraspClear-v0's rule for a drawn scene with an object out of view: ``redraw`` or
        ``lost`` (VGN's: kept, the object counted as lost) (:class:`grasp_env.collection.clearing.ClearingProtocol`).
    :raises ValueError: for a setting out of range, naming its ``clutter`` key.
    """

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
    seeds: list[int] | None = None
    scene_out_of_view: str = "redraw"

    def __post_init__(self) -> None:
        check_int("clutter.rounds", self.rounds, 0)
        if self.seeds is not None:
            if not self.seeds or len(set(self.seeds)) < len(self.seeds):
                raise ValueError(f"clutter.seeds: expected distinct evaluation seeds, got {self.seeds!r}")
            for seed in self.seeds:
                check_int("clutter.seeds", seed, 0)
        check_choice("clutter.scene_out_of_view", self.scene_out_of_view, SCENE_OUT_OF_VIEW)
        check_int("clutter.num_objects", self.num_objects, 2)
        check_int("clutter.trials_per_layout", self.trials_per_layout, 0)
        check_int("clutter.trials_per_scene", self.trials_per_scene, 1)
        check_int("clutter.data_seed", self.data_seed, 0)
        check_int("clutter.picture_round", self.picture_round, 0)
        if self.epochs is not None:
            check_int("clutter.epochs", self.epochs, 1)
        if not self.layouts or set(self.layouts) - set(CLUTTER_LAYOUTS) or len(set(self.layouts)) < len(self.layouts):
            raise ValueError(
                f"clutter.layouts: expected distinct layouts among {list(CLUTTER_LAYOUTS)}, got {self.layouts}"
            )
        for layout in self.layouts:  # every layout's scenes hold num_objects objects (a known layout's bounds)
            check_num_objects(self.num_objects, layout, "clutter.num_objects")
        if isinstance(self.threshold, bool) or not 0.0 <= float(self.threshold) <= 1.0:
            raise ValueError(f"clutter.threshold: expected a confidence in [0, 1], got {self.threshold!r}")
        if self.generated_objects is not None:
            generated_members(self.generated_objects, "clutter.generated_objects")
        if self.rounds and self.picture_round >= self.rounds:
            raise ValueError(
                f"clutter.picture_round: expected a round below clutter.rounds = {self.rounds}, got "
                f"{self.picture_round}"
            )
        if self.headline is not None and self.headline not in self.methods:
            raise ValueError(f"clutter.headline: expected one of clutter.methods {self.methods}, got {self.headline!r}")
        for key in ("avoid_failed", "analytic_avoid_failed"):
            self.avoidance(key)
        unknown = set(self.picture_methods) - {*self.methods, *CLEARING_BASELINES}
        if unknown:
            raise ValueError(
                f"clutter.picture_methods: expected methods the benchmark runs ({self.methods} or "
                f"{list(CLEARING_BASELINES)}), got {sorted(unknown)}"
            )

    def avoidance(self, key: str) -> Any:
        """:param key: ``avoid_failed`` or ``analytic_avoid_failed``.
        :returns: its :class:`grasp_env.collection.policies.FailedGraspAvoidance`, or None when unset.
        :raises ValueError: for a setting that is not ``[pixels, degrees]`` in range."""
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
        """:returns: whether the run collects clutter data and trains the ``clutter`` network."""
        return self.trials_per_layout > 0

    def collection(self, data: CollectionSpec, layout: str) -> CollectionSpec:
        """:param data: the run's single-object collection (its robot, image size, workers and backend are kept).
        :param layout: one of ``layouts``.
        :returns: the clutter collection of ``layout``."""
        return dataclasses.replace(
            data,
            trials_per_object=self.trials_per_layout,
            trials_per_scene=self.trials_per_scene,
            seed=self.data_seed + self.layouts.index(layout),
            min_positives=0,
            max_extra_scenes=None,
            layout=layout,
            num_objects=self.num_objects,
        )


@dataclass
class RobustnessSpec:
    """The final networks evaluated again under domain randomization, on the same held-out scenes (their reset
    seeds: the scenes hold the same object at the same pose, with randomized physics and images), and a joint
    network trained on a store collected under that randomization (docs/guides/sim-to-real.md).

    :param methods: the methods whose final networks are evaluated again.
    :param randomization: the env's ``randomization`` (:func:`grasp_env.sim.randomization.resolve_randomization`):
        ``default``, a YAML file's path (kept as its mapping) or a mapping.
    :param scenes_per_object: held-out scenes per object, the first of the evaluation's (None: all of them).
    :param train_randomized: also collect the run's store under the randomization and train the ``randomized``
        network on it (joint training on every object, ``baseline_epochs``).
    :raises ValueError: for a randomization that does not fit or turns nothing on, or a scene count out of range.
    """

    methods: list[str] = field(default_factory=list)
    randomization: Any = "default"
    scenes_per_object: int | None = None
    train_randomized: bool = False

    def __post_init__(self) -> None:
        from grasp_env.sim.randomization import resolve_randomization  # (numpy only)

        if self.scenes_per_object is not None:
            check_int("robustness.scenes_per_object", self.scenes_per_object, 1)
        try:
            resolved = resolve_randomization(self.randomization)
        except (ValueError, TypeError) as error:
            raise ValueError(f"robustness.randomization: {error}") from None
        if resolved is None:
            raise ValueError(
                f"robustness.randomization: expected one that varies something, got {self.randomization!r}"
            )
        if self.randomization != "default":
            self.randomization = resolved.to_dict()  # a file's content, so the run does not depend on the file

    @property
    def active(self) -> bool:
        """:returns: whether the run evaluates or trains anything under the randomization."""
        return bool(self.methods) or self.train_randomized

    def scenes(self, evaluation: EvaluationSpec) -> int:
        """:param evaluation: the run's evaluation.
        :returns: the held-out scenes per object evaluated under the randomization.
        :raises ValueError: for more than ``evaluation.scenes_per_object``."""
        n = evaluation.scenes_per_object if self.scenes_per_object is None else self.scenes_per_object
        if n > evaluation.scenes_per_object:
            raise ValueError(
                f"robustness.scenes_per_object: expected at most evaluation.scenes_per_object = "
                f"{evaluation.scenes_per_object} (the same held-out scenes), got {n}"
            )
        return n

    def collection(self, data: CollectionSpec) -> CollectionSpec:
        """:param data: the run's single-object collection.
        :returns: the same collection under the randomization."""
        return dataclasses.replace(data, randomization=self.randomization)


@dataclass
class ExperimentConfig:
    """A whole reproduction run.

    :param name: the run's name: its folder is ``<output_root>/<name>``.
    :param output_root: the folder of the runs.
    :param simple_objects: the simple objects (non-empty).
    :param complex_objects: the complex objects (non-empty, none of them simple).
    :param strategies: among :data:`STRATEGIES`.
    :param data: the collection.
    :param model: the network (:class:`learners.model.network.GraspNetConfig`; ``image_size`` is always
        ``data.image_size``).
    :param train: the training (:class:`learners.training.sequence_config.TrainConfig`).
    :param ewc: online EWC (:class:`learners.training.sequence_config.EWCConfig`): strategies A and B's continual method
        when ``continual`` is None, and the naive fine-tuning controls' settings (at ``lambda_reg`` 0).
    :param continual: strategies A and B's continual method as a sequence config's ``continual`` section
        (``{strategy: <name>, <hyper-parameter>: <value>, ...}``, :mod:`learners.continual.strategies`); None:
        online EWC with ``ewc``.
    :param baseline_epochs: epochs of a baseline task (and of joint training).
    :param continual_epochs: epochs of a continual task.
    :param val_fraction: the fraction of each task's scenes held out for validation.
    :param augment: the training augmentation (:func:`learners.model.data.augmentation_name`).
    :param evaluation: the closed-loop evaluation.
    :param baselines: among :data:`BASELINES`.
    :param feature_sources: the feature-source comparison.
    :param pictures: the feature pictures.
    :param generated: the zero-shot evaluation on generated objects.
    :param clutter: the clearing benchmark.
    :param robustness: the networks evaluated (and one trained) under domain randomization.
    :param headline: the method the headline targets are measured on
        (:func:`learners.experiment.findings.headline_targets`).
    :param compare_with: other runs' folders whose learned methods the report shows beside this run's
        (:mod:`learners.experiment.run_comparison`).
    :param justification: a setting's key (``model.head``, ...) -> the validation figure that chose it, quoted by
        the report's deviations (:func:`learners.experiment.findings.deviations`).
    :raises ValueError: for a setting out of range or a method the run does not train, naming its key.
    """

    name: str = "reproduce"
    output_root: str = "runs"
    simple_objects: list[str] = field(default_factory=lambda: list(SIMPLE_OBJECTS))
    complex_objects: list[str] = field(default_factory=lambda: list(COMPLEX_OBJECTS))
    strategies: list[str] = field(default_factory=lambda: ["A", "B"])
    data: DataSpec = field(default_factory=DataSpec)
    model: dict[str, Any] = field(default_factory=dict)
    train: dict[str, Any] = field(default_factory=dict)
    ewc: dict[str, Any] = field(default_factory=lambda: {"lambda_reg": 1000.0, "gamma": 1.0})
    continual: dict[str, Any] | None = None
    baseline_epochs: int = 15
    continual_epochs: int = 7
    val_fraction: float = 0.1
    augment: bool | str = False
    evaluation: EvaluationSpec = field(default_factory=EvaluationSpec)
    baselines: list[str] = field(default_factory=lambda: list(BASELINES))
    feature_sources: FeatureSourcesSpec = field(default_factory=FeatureSourcesSpec)
    pictures: PicturesSpec = field(default_factory=PicturesSpec)
    generated: GeneratedSpec = field(default_factory=GeneratedSpec)
    clutter: ClutterSpec = field(default_factory=ClutterSpec)
    robustness: RobustnessSpec = field(default_factory=RobustnessSpec)
    headline: str = "strategy_B"
    compare_with: list[str] = field(default_factory=list)
    justification: dict[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for name in self.strategies:
            if name not in STRATEGIES:
                raise ValueError(f"strategies: expected names among {sorted(STRATEGIES)}, got {name!r}")
        if set(self.baselines) - set(BASELINES):
            raise ValueError(f"baselines: expected some of {sorted(BASELINES)}, got {self.baselines}")
        if set(self.feature_sources.sources) - set(FEATURE_SOURCES):
            raise ValueError(
                f"feature_sources.sources: expected some of {FEATURE_SOURCES}, got {self.feature_sources.sources}"
            )
        if "grasping" in self.feature_sources.sources and "B" not in self.strategies:
            raise ValueError("the grasping feature source is strategy B's baseline CNN: keep strategy B")
        if not self.simple_objects or not self.complex_objects:
            raise ValueError("simple_objects and complex_objects must both be non-empty")
        overlap = set(self.simple_objects) & set(self.complex_objects)
        if overlap:
            raise ValueError(f"objects {sorted(overlap)} are both simple and complex")
        augmentation_name(self.augment)
        networks = self.trained_methods
        for key, chosen in (
            ("evaluation.arm_check", self.evaluation.arm_check),
            ("generated.methods", self.generated.methods),
            ("robustness.methods", self.robustness.methods),
            ("headline", [self.headline]),
        ):
            if set(chosen) - set(networks):
                raise ValueError(f"{key}: expected methods this run trains ({networks}), got {chosen}")
        if self.clutter.init_from is not None and self.clutter.init_from not in networks:
            raise ValueError(
                f"clutter.init_from: expected a method this run trains ({networks}), got {self.clutter.init_from!r}"
            )
        clutter_networks = networks + (["clutter"] if self.clutter.trains_network else [])
        if set(self.clutter.methods) - set(clutter_networks):
            raise ValueError(
                f"clutter.methods: expected methods this run trains ({clutter_networks}; 'clutter' when "
                f"clutter.trials_per_layout > 0), got {self.clutter.methods}"
            )
        self.robustness.scenes(self.evaluation)
        if not 1 <= self.evaluation.proposals <= 64:
            raise ValueError(f"evaluation.proposals: expected 1..64, got {self.evaluation.proposals}")
        if not all(0 < n <= self.data.trials_per_object for n in self.feature_sources.trials_per_object):
            raise ValueError(
                f"feature_sources.trials_per_object {self.feature_sources.trials_per_object} must lie in "
                f"(0, data.trials_per_object = {self.data.trials_per_object}]"
            )
        # model, train and ewc stay mappings; building their configurations now (and dropping them) refuses a bad
        # key or value when the experiment is configured, not when a stage first trains
        _ = self.model_config, self.train_config, self.ewc_config, self.continual_strategy

    @property
    def continual_strategy(self) -> Strategy | None:
        """:returns: a fresh strategy object of ``continual`` (None: online EWC with ``ewc``).
        :raises ValueError: an unknown strategy, hyper-parameter or value, naming the key."""
        if self.continual is None:
            return None
        try:
            return build_strategy(self.continual)
        except (ValueError, TypeError) as error:
            raise ValueError(f"continual: {error}") from None

    @property
    def trained_methods(self) -> list[str]:
        """:returns: the single-object networks this run trains, in run order (the ``clutter`` network aside)."""
        networks = [f"strategy_{s}" for s in self.strategies]
        networks += [f"naive_{s}" for s in self.strategies if "naive" in self.baselines]
        return networks + (["joint"] if "joint" in self.baselines else [])

    @property
    def continual_method(self) -> str:
        """:returns: strategies A and B's continual method in words: ``online EWC``, else the ``continual``
        section's strategy with its hyper-parameters (``replay_ewc (buffer_size 300, ...)``)."""
        return "online EWC" if self.continual is None else describe_continual(self.continual)

    @property
    def all_objects(self) -> list[str]:
        """:returns: the simple objects, then the complex ones."""
        return [*self.simple_objects, *self.complex_objects]

    @property
    def model_config(self) -> GraspNetConfig:
        """:returns: the network's configuration (``model`` with ``data``'s image size)."""
        return GraspNetConfig.from_dict({**self.model, "image_size": list(self.data.image_shape)})

    @property
    def train_config(self) -> TrainConfig:
        """:returns: the training's configuration (``train``, without progress bars or TensorBoard by default)."""
        return build(TrainConfig, {"progress": False, "tensorboard": False, **self.train}, "train")

    @property
    def ewc_config(self) -> EWCConfig:
        """:returns: online EWC's configuration (``ewc``)."""
        return build(EWCConfig, self.ewc, "ewc")

    def to_dict(self) -> dict[str, Any]:
        """:returns: the configuration as plain data (every section a mapping), as ``results.json`` holds it."""
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, values: Mapping[str, Any]) -> ExperimentConfig:
        """:param values: a parsed YAML mapping.
        :returns: the configuration (:func:`grasp_env.config.build`).
        :raises ValueError: for unknown keys and mistyped values, in every section."""
        return build(cls, values)

    @classmethod
    def from_yaml(cls, path: str | Path) -> ExperimentConfig:
        """:param path: a YAML preset.
        :returns: the configuration (:func:`grasp_env.config.load_config`)."""
        return load_config(cls, path)
