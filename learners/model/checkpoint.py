"""GraspNet checkpoints: the one module that writes and reads them.

A checkpoint file is a plain dict of tensors and Python values, written with ``torch.save`` and read only with
``torch.load(weights_only=True)`` (a file that needs unpickling of anything else is refused, never loaded)::

    {"format": CHECKPOINT_FORMAT, "version": CHECKPOINT_VERSION,
     "model_config": GraspNetConfig.to_dict(), "model_state": {name: tensor},
     "train_config": {...},                  # the SequenceConfig of the run that wrote it, as a dict
     "history": [{...}, ...],                # one TaskRecord.to_dict() per task trained, in order
     "ewc": {...} | None}                    # EWCState.to_dict(): online EWC's Fisher and anchor

:class:`Checkpoint` is that dict typed (:meth:`Checkpoint.from_dict` / :meth:`Checkpoint.to_dict`), with the task
history as :class:`TaskRecord` and the EWC state as :class:`EWCState`. :func:`save_checkpoint` and
:func:`load_checkpoint` write and read files; :func:`load_model` and :func:`load_backbone` build the network (or its
CNN) of one.
"""

from __future__ import annotations

import io
import warnings
import zipfile
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import torch
from torch import nn

from grasp_env.config import ConfigError
from grasp_env.errors import UserError
from learners.model.network import Backbone, GraspNet, GraspNetConfig

CHECKPOINT_FORMAT = "grasp-features/graspnet"
CHECKPOINT_VERSION = 1
#: What a checkpoint is, for error messages.
CHECKPOINT_EXPECTED = (
    f"a GraspNet checkpoint (format {CHECKPOINT_FORMAT!r}, version {CHECKPOINT_VERSION}, written "
    "by learners.model.checkpoint.save_checkpoint, e.g. runs/train/<run>/checkpoint.pt)"
)


class CheckpointError(UserError):
    """A file that is not a GraspNet checkpoint of this version, or whose weights do not fit the model."""


class NonFiniteWeightsError(CheckpointError):
    """A checkpoint whose weights (or EWC Fisher and anchor) hold NaN or infinite values."""


# --------------------------------------------------------------------------------------------
# The task history
# --------------------------------------------------------------------------------------------


def _strings(key: str, value: Any) -> tuple[str, ...]:
    if isinstance(value, (str, bytes)) or not isinstance(value, Sequence) or not all(isinstance(v, str) for v in value):
        raise ValueError(f"{key}: expected a list of strings, got {value!r}")
    return tuple(value)


def _count(key: str, value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < 0:
        raise ValueError(f"{key}: expected an int >= 0, got {value!r}")
    return value


def _mapping(key: str, value: Any) -> dict[str, Any]:
    if not isinstance(value, Mapping):
        raise ValueError(f"{key}: expected a mapping, got {value!r}")
    return dict(value)


@dataclass(frozen=True)
class TaskRecord:
    """One task of a checkpoint's history, as :func:`learners.training.train.run_sequence` recorded it when the task
    ended. A field that is None was not recorded (a record written by an older version, or by hand); such a field
    is left out of :meth:`to_dict` again.

    :param name: the task's name (stored as ``"task"``).
    :param mode: ``"baseline"``, ``"transfer"`` or ``"continual"``.
    :param objects: the objects (stable keys) its training scenes hold, in the order of its data; None: not recorded
        (then all the objects of ``datasets``).
    :param datasets: the store files it was trained on, as given to the run (relative to the run's working folder).
    :param env_kwargs: the env arguments that each of ``datasets`` that could be read records (objects as given to
        the collector, robot, image size, renderer); None: not recorded (read them from the stores).
    :param epochs: epochs trained.
    :param train_scenes: training scenes (after the validation split).
    :param val_scenes: validation scenes.
    :param train_trials: labelled grasp trials in the training scenes.
    :param seconds: wall-clock seconds of the task (data loading, training and EWC consolidation).
    :param final: the scalar values of the task's last epoch (the ``train_*`` and ``val_*`` loss terms,
        ``val_accuracy``, ``val_auc``, ``ewc_penalty``, ``seconds``, ``images_per_s``, ...); empty for 0 epochs.
    :param replayed_scenes: with experience replay, the scenes per object the replay buffer held while the task
        trained; None: no replay in this task.
    :param extra: keys of the stored record that this version does not know, kept so that a checkpoint continued
        from this one keeps them.
    :raises ValueError: a field of the wrong type (a count that is no int >= 0, objects that are no list of
        strings, ...), naming its key.
    """

    name: str
    mode: str
    objects: tuple[str, ...] | None = None
    datasets: tuple[str, ...] | None = None
    env_kwargs: tuple[dict[str, Any], ...] | None = None
    epochs: int | None = None
    train_scenes: int | None = None
    val_scenes: int | None = None
    train_trials: int | None = None
    seconds: float | None = None
    final: dict[str, Any] | None = None
    replayed_scenes: dict[str, int] | None = None
    extra: dict[str, Any] = field(default_factory=dict)

    #: The stored keys of the fields, in the order the record is stored.
    KEYS = (
        "task",
        "mode",
        "objects",
        "datasets",
        "env_kwargs",
        "epochs",
        "train_scenes",
        "val_scenes",
        "train_trials",
        "seconds",
        "final",
        "replayed_scenes",
    )

    def __post_init__(self) -> None:
        for key in ("name", "mode"):
            if not isinstance(getattr(self, key), str):
                raise ValueError(f"{key}: expected a string, got {getattr(self, key)!r}")
        for key in ("objects", "datasets"):
            if getattr(self, key) is not None:
                object.__setattr__(self, key, _strings(key, getattr(self, key)))
        if self.env_kwargs is not None:
            if isinstance(self.env_kwargs, Mapping) or not isinstance(self.env_kwargs, Sequence):
                raise ValueError(f"env_kwargs: expected a list of mappings, got {self.env_kwargs!r}")
            object.__setattr__(self, "env_kwargs", tuple(_mapping("env_kwargs", k) for k in self.env_kwargs))
        for key in ("epochs", "train_scenes", "val_scenes", "train_trials"):
            if getattr(self, key) is not None:
                _count(key, getattr(self, key))
        if self.seconds is not None and (isinstance(self.seconds, bool) or not isinstance(self.seconds, (int, float))):
            raise ValueError(f"seconds: expected a number, got {self.seconds!r}")
        for key in ("final", "replayed_scenes", "extra"):
            if getattr(self, key) is not None:
                object.__setattr__(self, key, _mapping(key, getattr(self, key)))

    @classmethod
    def from_dict(cls, values: Mapping[str, Any]) -> TaskRecord:
        """The record of a stored history entry (any subset of :attr:`KEYS` beside ``task`` and ``mode``; other keys
        go to ``extra``).

        :param values: one entry of a checkpoint's ``history`` list.
        :returns: the record; ``to_dict()`` of it equals ``values``.
        :raises ValueError: ``values`` is no mapping, lacks ``task`` or ``mode``, or holds a value of the wrong type.
        """
        if not isinstance(values, Mapping):
            raise ValueError(f"expected a mapping, got {values!r}")
        missing = [key for key in ("task", "mode") if key not in values]
        if missing:
            raise ValueError(f"lacks {missing}")
        known = {("name" if key == "task" else key): values[key] for key in cls.KEYS if key in values}
        return cls(**known, extra={k: v for k, v in values.items() if k not in cls.KEYS})

    def to_dict(self) -> dict[str, Any]:
        """The stored form: plain lists and dicts, ``name`` as ``"task"``, the fields that are None left out, then
        ``extra``."""
        out: dict[str, Any] = {}
        for key in self.KEYS:
            value = getattr(self, "name" if key == "task" else key)
            if value is None:
                continue
            if key == "env_kwargs":
                value = [dict(kwargs) for kwargs in value]
            elif isinstance(value, tuple):
                value = list(value)
            elif isinstance(value, dict):
                value = dict(value)
            out[key] = value
        out.update(self.extra)
        return out


def trained_objects(history: Iterable[TaskRecord]) -> list[str]:
    """The objects a task history trained on, in the order its tasks first taught them (a record that names no
    objects adds none).

    :param history: task records, oldest first.
    :returns: stable object keys, each once.
    """
    return list(dict.fromkeys(name for record in history for name in record.objects or ()))


def trained_datasets(history: Iterable[TaskRecord]) -> list[str]:
    """The store files a task history trained on, in the order its tasks first used them, each once (as recorded:
    they may be gone or relative to another folder).

    :param history: task records, oldest first.
    :returns: store paths as recorded.
    """
    return list(dict.fromkeys(path for record in history for path in record.datasets or ()))


# --------------------------------------------------------------------------------------------
# The checkpoint
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class EWCState:
    """Online EWC's state after the checkpoint's last task (:meth:`learners.continual.ewc.OnlineEWC.state_dict`).

    :param lambda_reg: weight of the penalty.
    :param gamma: decay of the previous Fisher at each consolidation.
    :param prefix: name prefix of the regularised parameters (``"head."``: the FCC head).
    :param num_tasks: tasks consolidated into ``fisher``.
    :param fisher: parameter name -> its (decayed, summed) empirical Fisher, the shape of the parameter.
    :param anchor: parameter name -> its value after the last task; the same names and shapes as ``fisher``.
    """

    lambda_reg: float
    gamma: float
    prefix: str
    num_tasks: int
    fisher: Mapping[str, torch.Tensor]
    anchor: Mapping[str, torch.Tensor]

    #: The stored keys, in the order they are stored.
    KEYS = ("lambda_reg", "gamma", "prefix", "num_tasks", "fisher", "anchor")

    @classmethod
    def from_dict(cls, values: Mapping[str, Any]) -> EWCState:
        """:param values: a checkpoint's ``ewc`` entry.
        :returns: the state; ``to_dict()`` of it equals ``values``.
        :raises ValueError: a key is missing, or the Fisher and anchor tensors do not correspond.
        """
        if not isinstance(values, Mapping):
            raise ValueError(f"expected a mapping, got {type(values).__name__}")
        missing = [key for key in cls.KEYS if key not in values]
        if missing:
            raise ValueError(f"lacks {missing}")
        fisher, anchor = (_tensors(key, values[key]) for key in ("fisher", "anchor"))
        if set(fisher) != set(anchor) or any(fisher[n].shape != anchor[n].shape for n in fisher):
            raise ValueError("its Fisher and anchor tensors do not correspond (names or shapes differ)")
        return cls(
            values["lambda_reg"],
            values["gamma"],
            values["prefix"],
            _count("num_tasks", values["num_tasks"]),
            fisher,
            anchor,
        )

    def to_dict(self) -> dict[str, Any]:
        """The stored form, which :meth:`learners.continual.ewc.OnlineEWC.load_state_dict` reads."""
        return {
            "lambda_reg": self.lambda_reg,
            "gamma": self.gamma,
            "prefix": self.prefix,
            "num_tasks": self.num_tasks,
            "fisher": dict(self.fisher),
            "anchor": dict(self.anchor),
        }


def _tensors(key: str, value: Any) -> dict[str, torch.Tensor]:
    if not isinstance(value, Mapping) or not all(
        isinstance(k, str) and isinstance(v, torch.Tensor) for k, v in value.items()
    ):
        raise ValueError(f"{key}: expected a mapping of names to tensors")
    return dict(value)


@dataclass(frozen=True, eq=False)
class Checkpoint:
    """A GraspNet checkpoint: the network and how it was trained (see the module docstring for the stored form).

    :param model_config: the network's architecture.
    :param model_state: the network's ``state_dict()``: parameter and buffer name -> tensor (on the CPU when saved).
    :param train_config: the run's config as a plain dict (``learners.training.sequence_config.SequenceConfig.to_dict``), or
        ``{}``.
    :param history: every task the weights were trained on, oldest first (a run started from a checkpoint continues
        its history).
    :param ewc: the online-EWC state after the last task; None: none recorded.
    """

    model_config: GraspNetConfig
    model_state: Mapping[str, torch.Tensor]
    train_config: Mapping[str, Any] = field(default_factory=dict)
    history: tuple[TaskRecord, ...] = ()
    ewc: EWCState | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "history", tuple(self.history))

    @classmethod
    def from_model(
        cls,
        model: GraspNet,
        *,
        ewc_state: EWCState | Mapping[str, Any] | None = None,
        train_config: Mapping[str, Any] | None = None,
        history: Sequence[TaskRecord | Mapping[str, Any]] = (),
    ) -> Checkpoint:
        """The checkpoint of ``model`` as it is now (its weights copied to the CPU).

        :param model: the network.
        :param ewc_state: an :class:`EWCState` or :meth:`learners.continual.ewc.OnlineEWC.state_dict`; None: none.
        :param train_config: the run's config as a plain dict.
        :param history: the task records (or their stored dicts), oldest first.
        :raises ValueError: a history entry or the EWC state is malformed (see :meth:`TaskRecord.from_dict`).
        """
        return cls(
            model.config,
            {k: v.detach().cpu().clone() for k, v in model.state_dict().items()},
            dict(train_config or {}),
            tuple(h if isinstance(h, TaskRecord) else TaskRecord.from_dict(h) for h in history),
            ewc_state if ewc_state is None or isinstance(ewc_state, EWCState) else EWCState.from_dict(ewc_state),
        )

    @classmethod
    def from_dict(cls, values: Any, source: str | Path = "the checkpoint") -> Checkpoint:
        """The typed form of a stored checkpoint dict (as this version or an older one of the same format version
        wrote it).

        :param values: the dict ``torch.load`` read.
        :param source: what ``values`` were read from (a path), named at the start of every error message.
        :returns: the checkpoint; ``to_dict()`` of it holds the same values (a model config written before a setting
            existed gains that setting's default).
        :raises CheckpointError: ``values`` is no GraspNet checkpoint of this version, lacks an entry, or holds a model
            config, weights, task record or EWC state this version cannot read.
        """
        if not isinstance(values, Mapping) or values.get("format") != CHECKPOINT_FORMAT:
            held = (
                f"a dict of keys {sorted(map(str, values))[:8]}"
                if isinstance(values, Mapping)
                else f"a {type(values).__name__}"
            )
            raise CheckpointError(f"{source} is not {CHECKPOINT_EXPECTED}: it holds {held}")
        if values.get("version") != CHECKPOINT_VERSION:
            raise CheckpointError(
                f"{source} is a GraspNet checkpoint of version {values.get('version')!r}; this code "
                f"reads version {CHECKPOINT_VERSION}"
            )
        missing = [k for k in ("model_config", "model_state", "history") if k not in values]
        if missing:
            raise CheckpointError(f"{source} is a truncated GraspNet checkpoint: it lacks {missing}")
        try:
            config = GraspNetConfig.from_dict(values["model_config"])
        except ConfigError as err:
            raise CheckpointError(
                f"{source}: its model config does not fit this version's GraspNetConfig ({err})"
            ) from None
        try:
            state = _tensors("model_state", values["model_state"])
        except ValueError as err:
            raise CheckpointError(f"{source}: its weights are unreadable ({err})") from None
        history = values["history"]
        if isinstance(history, (str, bytes, Mapping)) or not isinstance(history, Sequence):
            raise CheckpointError(f"{source}: its task history is not a list (a {type(history).__name__})")
        records = []
        for i, entry in enumerate(history):
            try:
                records.append(TaskRecord.from_dict(entry))
            except ValueError as err:
                raise CheckpointError(f"{source}: task {i + 1} of its history is unreadable: {err}") from None
        try:
            ewc = EWCState.from_dict(values["ewc"]) if values.get("ewc") else None
        except ValueError as err:
            raise CheckpointError(f"{source}: its EWC state is unreadable: {err}") from None
        train_config = values.get("train_config") or {}
        if not isinstance(train_config, Mapping):
            raise CheckpointError(f"{source}: its training config is not a mapping (a {type(train_config).__name__})")
        return cls(config, state, dict(train_config), tuple(records), ewc)

    def to_dict(self) -> dict[str, Any]:
        """The stored form (see the module docstring): plain dicts, lists, numbers, strings and tensors."""
        return {
            "format": CHECKPOINT_FORMAT,
            "version": CHECKPOINT_VERSION,
            "model_config": self.model_config.to_dict(),
            "model_state": dict(self.model_state),
            "train_config": dict(self.train_config),
            "history": [record.to_dict() for record in self.history],
            "ewc": self.ewc.to_dict() if self.ewc is not None else None,
        }

    def save(self, path: str | Path) -> Path:
        """Write the checkpoint to ``path`` (its folder created), atomically and durably
        (:func:`grasp_env.store.atomic.atomic_replace`): an interrupted or failed write leaves the previous file as
        it was and no temporary file behind.

        :returns: ``path``.
        :raises OSError: the write failed (a full disk: ``ENOSPC``), with its errno and ``path``; torch's own writer
            would say only ``RuntimeError: ... unexpected pos``, so the file is serialised in memory first.
        """
        from grasp_env.store.atomic import atomic_replace  # (h5py with the store: imported when a file is written)

        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        buffer = io.BytesIO()
        torch.save(self.to_dict(), buffer)

        def write(tmp: Path) -> None:
            tmp.write_bytes(buffer.getbuffer())

        try:
            atomic_replace(path, write)
        except OSError as err:
            if err.errno is None or err.filename is not None:
                raise
            raise OSError(err.errno, err.strerror, str(path)) from err
        return path

    def non_finite_tensors(self) -> list[str]:
        """The names of the weights (and EWC Fisher and anchor tensors, as ``ewc.fisher.<name>``) holding a NaN or an
        infinity, in stored order; empty for a sound checkpoint."""
        tensors = dict(self.model_state)
        if self.ewc is not None:
            tensors.update(
                {
                    f"ewc.{part}.{name}": t
                    for part in ("fisher", "anchor")
                    for name, t in getattr(self.ewc, part).items()
                }
            )
        return [
            name
            for name, t in tensors.items()
            if (t.is_floating_point() or t.is_complex()) and not bool(torch.isfinite(t).all())
        ]


def save_checkpoint(
    path: str | Path,
    model: GraspNet,
    *,
    ewc_state: EWCState | Mapping[str, Any] | None = None,
    train_config: Mapping[str, Any] | None = None,
    history: Sequence[TaskRecord | Mapping[str, Any]] = (),
) -> Path:
    """Write the weights, model config, training config, task history and EWC state (Fisher, anchor) of ``model``
    (:meth:`Checkpoint.from_model`, :meth:`Checkpoint.save`).

    :returns: ``path``.
    :raises ValueError: a history entry or the EWC state is malformed.
    """
    return Checkpoint.from_model(model, ewc_state=ewc_state, train_config=train_config, history=history).save(path)


def load_checkpoint(path: str | Path, map_location: str | torch.device = "cpu") -> Checkpoint:
    """Read a checkpoint written by :func:`save_checkpoint`, only ever with ``torch.load(weights_only=True)``.

    :param path: the checkpoint file.
    :param map_location: the device its tensors are loaded to.
    :returns: the checkpoint.
    :raises FileNotFoundError: no file at ``path``.
    :raises CheckpointError: anything but a GraspNet checkpoint of this version (another file, a pickled module,
        another format or version, a model config this code does not know, a malformed history); the message starts
        with ``path``.
    :raises NonFiniteWeightsError: its weights or EWC tensors hold NaN or infinite values (a diverged run).
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no checkpoint at {path}" + (" (a folder)" if path.is_dir() else ""))
    try:
        with warnings.catch_warnings():  # torch's notes on pickle protocols: the error below says it all
            warnings.simplefilter("ignore")
            state = torch.load(path, map_location=map_location, weights_only=True)
    except Exception:
        # torch's own message advises weights_only=False, an unsafe load of a file of unknown origin: not passed on
        kind = _non_torch_kind(path)
        raise CheckpointError(
            f"{path} is not {CHECKPOINT_EXPECTED}: "
            + (
                f"{kind}, not a torch file"
                if kind
                else "it is a pickle that torch's safe loader (weights_only=True) "
                "refuses: it holds more than tensors and plain values (a whole pickled module?) or was not written by "
                "torch.save; this code never unpickles such a file, which could run any code"
            )
        ) from None
    if not isinstance(state, dict) or state.get("format") != CHECKPOINT_FORMAT:
        held = (
            f"a dict of keys {sorted(map(str, state))[:8]}" if isinstance(state, dict) else f"a {type(state).__name__}"
        )
        raise CheckpointError(f"{path} is not {CHECKPOINT_EXPECTED}: it is a torch file holding {held}")
    checkpoint = Checkpoint.from_dict(state, path)
    bad = checkpoint.non_finite_tensors()
    if bad:
        shown = ", ".join(bad[:5]) + (f" and {len(bad) - 5} more" if len(bad) > 5 else "")
        raise NonFiniteWeightsError(
            f"{path} holds non-finite values (NaN or infinity) in {shown}: the training run "
            "that wrote it diverged; use an earlier checkpoint of the run (tasks/NN_<task>.pt) "
            "or train again (e.g. with a lower train.lr)"
        )
    return checkpoint


def _non_torch_kind(path: Path) -> str | None:
    """What a file seems to be from its first bytes, in words; None for a torch file (a zip holding a data.pkl)
    or a pickle."""
    with open(path, "rb") as f:
        head = f.read(8)
    if not head:
        return "the file is empty"
    if head.startswith(b"\x89HDF"):
        return "it is an HDF5 file (a grasp store? stores go to --data or --training-data)"
    if zipfile.is_zipfile(path):
        with zipfile.ZipFile(path) as archive:
            if any(name.endswith("data.pkl") for name in archive.namelist()):
                return None
        return "it is a zip archive (an SB3 agent's model.zip?)"
    if head[0] == 0x80:  # the PROTO opcode that starts every pickle of protocol 2 or later
        return None
    if all(32 <= b < 127 or b in b"\t\r\n" for b in head):
        return "it is a text file"
    return "it is a file of another kind"


# --------------------------------------------------------------------------------------------
# Weights into modules
# --------------------------------------------------------------------------------------------


def check_state_dict(module: nn.Module, state: Mapping[str, torch.Tensor], what: str = "model") -> None:
    """Check that ``state`` fits ``module``.

    :param what: the module's name in the message (``"model"``, ``"backbone"``).
    :raises CheckpointError: naming the missing, unexpected and wrongly shaped keys.
    """
    own = module.state_dict()
    missing = sorted(set(own) - set(state))
    unexpected = sorted(set(state) - set(own))
    shapes = [
        f"{k}: checkpoint {tuple(state[k].shape)} vs {what} {tuple(own[k].shape)}"
        for k in own
        if k in state and tuple(state[k].shape) != tuple(own[k].shape)
    ]
    if missing or unexpected or shapes:
        parts = []
        if missing:
            parts.append(f"missing keys {missing}")
        if unexpected:
            parts.append(f"unexpected keys {unexpected}")
        if shapes:
            parts.append("shape mismatches [" + "; ".join(shapes) + "]")
        raise CheckpointError(f"checkpoint weights do not match the {what} architecture: " + ", ".join(parts))


def load_weights(module: nn.Module, state: Mapping[str, torch.Tensor], what: str = "model") -> None:
    """``module.load_state_dict(state)`` after :func:`check_state_dict` (which raises CheckpointError)."""
    check_state_dict(module, state, what)
    module.load_state_dict(state)


def _model_parts(
    source: str | Path | Checkpoint | Mapping[str, Any], map_location: str | torch.device
) -> tuple[GraspNetConfig, Mapping[str, torch.Tensor]]:
    if isinstance(source, Checkpoint):
        return source.model_config, source.model_state
    if isinstance(source, Mapping):
        return GraspNetConfig.from_dict(source["model_config"]), source["model_state"]
    checkpoint = load_checkpoint(source, map_location)
    return checkpoint.model_config, checkpoint.model_state


def load_model(
    source: str | Path | Checkpoint | Mapping[str, Any], map_location: str | torch.device = "cpu"
) -> GraspNet:
    """The network of a checkpoint, with its weights (in training mode, as a new module is).

    :param source: a checkpoint file, a :class:`Checkpoint`, or a mapping with ``model_config`` (a
        :meth:`GraspNetConfig.to_dict`) and ``model_state``.
    :param map_location: the device a file's tensors are loaded to.
    :returns: the network.
    :raises FileNotFoundError: see :func:`load_checkpoint`.
    :raises CheckpointError: see :func:`load_checkpoint`; also for weights that do not fit the model config.
    """
    config, state = _model_parts(source, map_location)
    model = GraspNet(config)
    load_weights(model, state)
    return model


def load_backbone(
    source: str | Path | Checkpoint | Mapping[str, Any], map_location: str | torch.device = "cpu"
) -> Backbone:
    """Only the CNN (the Grasping Features extractor) of a checkpoint, e.g. for an SB3 features extractor.

    :param source: as for :func:`load_model`.
    :returns: the backbone; ``backbone.config`` holds the architecture, ``backbone.output_shape`` the feature shape.
    :raises FileNotFoundError: as :func:`load_model`.
    :raises CheckpointError: as :func:`load_model`.
    """
    config, state = _model_parts(source, map_location)
    backbone = Backbone(config)
    prefix = "backbone."
    load_weights(backbone, {k[len(prefix) :]: v for k, v in state.items() if k.startswith(prefix)}, "backbone")
    return backbone
