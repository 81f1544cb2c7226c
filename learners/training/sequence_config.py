"""The configuration of a training run: the training, EWC, replay and data settings, the task list
(:class:`SequenceConfig`, YAML under ``configs/sequence/``), and the settings a task started from a checkpoint
takes from it."""

from __future__ import annotations

import dataclasses
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, cast

from grasp_env.config import ConfigError, build, load_config
from grasp_env.validate import check_choice, check_int
from learners.continual.strategies import build_strategy, legacy_strategy
from learners.continual.strategy import Strategy
from learners.model.checkpoint import Checkpoint, load_checkpoint
from learners.model.data import augmentation_name
from learners.model.loss import LossWeights
from learners.model.network import GraspNetConfig

MODES = ("baseline", "transfer", "continual")
#: How a pipeline (learners.experiment.run, learners.rl.comparison) runs :func:`run_sequence` in the run folder it owns:
#: a rerun replaces its training files, and a task whose data hold one label only (an object no quasi-random
#: trial grasped, in a small budget) is trained with a warning, as part of what the pipeline measures.
PIPELINE_TRAINING = {"overwrite": True, "require_both_labels": False}


# --------------------------------------------------------------------------------------------
# Configuration
# --------------------------------------------------------------------------------------------


@dataclass
class TrainConfig:
    """Optimisation and loss settings (defaults as in the paper: Adam, lr 1e-3, betas (0.9, 0.999),
    4 images per batch, 15 epochs for the baseline; tasks override ``epochs``)."""

    lr: float = 1e-3
    betas: tuple[float, float] = (0.9, 0.999)
    weight_decay: float = 0.0
    batch_size: int = 4
    epochs: int = 15
    lambda_position: float = 1.0
    lambda_orientation: float = 1.0
    lambda_confidence: float = 1.0
    empty_cell_weight: float = 0.1
    confidence_loss: str = "squared"
    seed: int = 0
    num_threads: int | None = None
    device: str = "auto"
    progress: bool = True
    tensorboard: bool = True
    fisher_batch_size: int = 32

    def __post_init__(self) -> None:
        self.betas = cast("tuple[float, float]", tuple(float(b) for b in self.betas))  # two: checked below
        if not self.lr > 0:
            raise ValueError(f"lr must be > 0, got {self.lr}")
        if len(self.betas) != 2 or not all(0 <= b < 1 for b in self.betas):
            raise ValueError(f"betas must be two numbers in [0, 1), got {self.betas}")
        for name in ("batch_size", "epochs", "fisher_batch_size"):
            if getattr(self, name) < (0 if name == "epochs" else 1):
                raise ValueError(f"{name} must be positive, got {getattr(self, name)}")
        if self.num_threads is not None and self.num_threads < 1:
            raise ValueError(f"num_threads must be >= 1 or null, got {self.num_threads}")
        _ = self.loss_weights  # built only to validate the lambdas

    @property
    def loss_weights(self) -> LossWeights:
        return LossWeights(
            self.lambda_position,
            self.lambda_orientation,
            self.lambda_confidence,
            self.empty_cell_weight,
            self.confidence_loss,
        )


@dataclass
class EWCConfig:
    """Online EWC (eq. 2): ``lambda_reg`` (0 = naive fine-tuning) and the Fisher decay ``gamma``."""

    lambda_reg: float = 1000.0
    gamma: float = 1.0


@dataclass
class ReplayConfig:
    """Experience replay (:mod:`learners.continual.replay`): a reservoir of ``buffer_size`` scenes of the earlier tasks
    (0: none), ``per_batch`` of them appended to each batch of a later task, drawn with ``seed``. A run started
    from a checkpoint first offers the buffer the scenes of the checkpoint's own tasks (from the stores its
    history records, which must still be there)."""

    buffer_size: int = 0
    per_batch: int = 0
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("buffer_size", "per_batch", "seed"):
            check_int(f"replay.{name}", getattr(self, name), 0)
        if (self.buffer_size == 0) != (self.per_batch == 0):
            raise ValueError(
                f"replay: buffer_size ({self.buffer_size}) and per_batch ({self.per_batch}) are both 0 "
                "(no replay) or both positive"
            )

    @property
    def enabled(self) -> bool:
        return self.buffer_size > 0


@dataclass
class DataConfig:
    """Where each task's scenes come from: the task's own ``datasets``, else ``pattern`` formatted
    with each object name (e.g. ``runs/data/{object}.h5``), else the shared ``paths``; always
    filtered by the task's ``objects``. Relative paths are relative to the working directory."""

    paths: list[str] = field(default_factory=list)
    pattern: str | None = None
    val_fraction: float = 0.1
    augment: bool | str = False  # see learners.model.data.augmentation_name

    def __post_init__(self) -> None:
        augmentation_name(self.augment)


@dataclass
class TaskSpec:
    """One task of a sequence: a name, a mode, its objects (None: all in its files), its files, epochs."""

    name: str
    mode: str
    objects: list[str] | None = None
    datasets: list[str] | None = None
    epochs: int | None = None

    def __post_init__(self) -> None:
        check_choice(f"task {self.name!r} mode", self.mode, MODES)
        if self.epochs is not None and self.epochs < 0:
            raise ValueError(f"task {self.name!r}: epochs must be >= 0, got {self.epochs}")


@dataclass
class SequenceConfig:
    """A whole run: model, training, EWC and data settings, the task list and where to write.
    ``model`` None means: the architecture of ``init_checkpoint``; ``output_dir`` None: a fresh folder
    ``runs/train/<name>`` (numbered when taken, see :func:`learners.training.checks.claim_output_dir`)."""

    tasks: list[TaskSpec]
    output_dir: str | None = None
    model: GraspNetConfig | None = field(default_factory=GraspNetConfig)
    train: TrainConfig = field(default_factory=TrainConfig)
    ewc: EWCConfig = field(default_factory=EWCConfig)
    data: DataConfig = field(default_factory=DataConfig)
    replay: ReplayConfig = field(default_factory=ReplayConfig)
    init_checkpoint: str | None = None
    name: str = "sequence"
    #: ``{strategy: <name>, <hyper-parameter>: <value>, ...}`` (:mod:`learners.continual.strategies`); None: the
    #: ``ewc`` and ``replay`` sections (online EWC, with replay when ``replay.buffer_size`` is positive).
    continual: dict[str, Any] | None = None

    def __post_init__(self) -> None:
        if not self.tasks:
            raise ValueError("config needs a non-empty 'tasks' list")
        if self.continual is not None:
            if self.ewc != EWCConfig() or self.replay.enabled:
                raise ConfigError("give the strategy in 'continual' or the older 'ewc'/'replay' sections, not both")
            build_strategy(self.continual)  # refuses an unknown strategy or hyper-parameter now

    def strategy(self) -> Strategy:
        """A fresh strategy object of the run (see ``continual``)."""
        if self.continual is not None:
            return build_strategy(self.continual)
        ewc, replay = self.ewc, self.replay
        return legacy_strategy(ewc.lambda_reg, ewc.gamma, replay.buffer_size, replay.per_batch, replay.seed)

    def to_dict(self) -> dict[str, Any]:
        """Plain dict (YAML- and checkpoint-safe)."""
        out = {k: v for k, v in dataclasses.asdict(self).items() if k != "model"}
        out["model"] = self.model.to_dict() if self.model is not None else None
        out["train"]["betas"] = list(self.train.betas)
        return out

    @classmethod
    def from_dict(cls, values: Mapping[str, Any]) -> SequenceConfig:
        """Build from a dict (a parsed YAML file) with :func:`grasp_env.config.build`: unknown keys and mistyped
        values are refused at every level."""
        return build(cls, values)

    @classmethod
    def from_yaml(cls, path: str | Path) -> SequenceConfig:
        return load_config(cls, path)


#: The data settings that a task started from a checkpoint takes from it (the files are the new task's own).
INHERITED_DATA_KEYS = ("augment", "val_fraction")
#: Epochs of a single task when neither it nor (for one started from a checkpoint) the checkpoint's history says.
DEFAULT_EPOCHS = {"baseline": 15, "transfer": 7, "continual": 7}


def checkpoint_settings(state: Checkpoint, path: str | Path = "the checkpoint") -> dict[str, dict[str, Any]]:
    """The training (``train``), continual method (``ewc``, or ``continual`` when the run named a strategy) and
    data settings (:data:`INHERITED_DATA_KEYS`) that the run which wrote checkpoint ``state`` used, as raw config
    sections. A checkpoint written before a setting was recorded
    lacks it; that setting then takes its default here (``augment``: none) and a warning names it."""
    config = state.train_config
    sections = {
        "train": dict(config.get("train") or {}),
        "ewc": dict(config.get("ewc") or {}),
        "data": {k: v for k, v in (config.get("data") or {}).items() if k in INHERITED_DATA_KEYS},
    }
    if config.get("continual"):
        sections["continual"] = dict(config["continual"])
        del sections["ewc"]
    missing = [f"data.{k}" for k in INHERITED_DATA_KEYS if k not in sections["data"]]
    missing += [name for name in ("train", "ewc") if name in sections and not sections[name]]
    if missing:
        warnings.warn(
            f"{path} does not record {missing} (written by an older version): they take their defaults "
            "(no augmentation); set them explicitly to teach it the way it was trained",
            stacklevel=2,
        )
    return sections


def single_task_values(
    mode: str,
    name: str | None = None,
    objects: Sequence[str] | None = None,
    epochs: int | None = None,
    init_checkpoint: str | Path | None = None,
) -> dict[str, Any]:
    """The raw config of a one-task sequence (for :func:`grasp_env.config.load_config`, whose overrides win): the
    task, and with ``init_checkpoint`` the checkpoint's architecture (``model: None``) and its own training, EWC
    and data settings (:func:`checkpoint_settings`: augmentation and validation fraction, not its files), so a new
    object is taught the way the earlier ones were. Epochs default to those of the checkpoint's last task of the
    same mode, else :data:`DEFAULT_EPOCHS`."""
    check_choice("mode", mode, MODES)
    name = name or mode
    values: dict[str, Any] = {"name": name}
    if init_checkpoint:
        state = load_checkpoint(init_checkpoint)
        values.update(model=None, init_checkpoint=str(init_checkpoint), **checkpoint_settings(state, init_checkpoint))
        if epochs is None:
            epochs = next(
                (
                    int(record.epochs)
                    for record in reversed(state.history)
                    if record.mode == mode and record.epochs is not None
                ),
                None,
            )
    epochs = DEFAULT_EPOCHS[mode] if epochs is None else epochs
    values["tasks"] = [
        {"name": name, "mode": mode, "objects": None if objects is None else list(objects), "epochs": epochs}
    ]
    return values
