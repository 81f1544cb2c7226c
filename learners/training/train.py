"""Baseline, transfer and continual training of GraspNet, task sequences, logging and metrics.

Modes (paper, sections 3.2 and 5): ``baseline`` trains the whole network; ``transfer`` freezes the CNN backbone
(weights and BatchNorm statistics) and trains the FCC head; ``continual`` adds the online-EWC penalty
(:class:`learners.continual.ewc.OnlineEWC`). :func:`run_sequence` runs a :class:`SequenceConfig` (YAML under
``configs/sequence/``), consolidating EWC after every task. Details: docs/design/training.md.
"""

from __future__ import annotations

import csv
import dataclasses
import math
import time
import warnings
from collections.abc import Iterable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch
import yaml

from grasp_env.cli import ShowProgress, open_progress
from grasp_env.config import ConfigError
from grasp_env.validate import check_choice
from learners.continual.ewc import OnlineEWC
from learners.continual.replay import mix_batches
from learners.continual.strategy import Strategy, TaskContext
from learners.model.checkpoint import TaskRecord, load_checkpoint, load_model, load_weights, save_checkpoint
from learners.model.data import GraspSceneDataset, load_task_data, make_loader
from learners.model.loss import LOSS_TERMS, GridTargets, LossWeights, grasp_loss, task_loss_fn
from learners.model.network import GraspNet
from learners.training.checks import check_task_data, claim_output_dir, store_env_kwargs
from learners.training.numerics import check_loss, check_weights, flushing_denormals, saying_what_is_kept
from learners.training.sequence_config import MODES, DataConfig, SequenceConfig, TaskSpec, TrainConfig


def resolve_device(name: str) -> torch.device:
    """``"auto"``: CUDA when available, else CPU; otherwise the named torch device."""
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    return torch.device(name)


# --------------------------------------------------------------------------------------------
# Metrics
# --------------------------------------------------------------------------------------------


def roc_auc(scores: np.ndarray, labels: np.ndarray, weights: np.ndarray | None = None) -> float:
    """Area under the ROC curve (Mann-Whitney, ties count one half; optional sample weights);
    NaN when one class is absent."""
    scores = np.asarray(scores, dtype=np.float64).ravel()
    labels = np.asarray(labels).astype(bool).ravel()
    weights = np.ones_like(scores) if weights is None else np.asarray(weights, dtype=np.float64).ravel()
    if not (len(scores) == len(labels) == len(weights)):
        raise ValueError(f"got {len(scores)} scores, {len(labels)} labels and {len(weights)} weights")
    unique, group = np.unique(scores, return_inverse=True)
    pos = np.bincount(group, weights=weights * labels, minlength=len(unique))
    neg = np.bincount(group, weights=weights * ~labels, minlength=len(unique))
    total_pos, total_neg = pos.sum(), neg.sum()
    if total_pos <= 0 or total_neg <= 0:
        return float("nan")
    neg_below = np.cumsum(neg) - neg
    return float((pos * (neg_below + 0.5 * neg)).sum() / (total_pos * total_neg))


def confidence_metrics(confidence: torch.Tensor, targets: GridTargets) -> dict[str, np.ndarray]:
    """Per-trial scores of labelled cells: each trial is scored by its cell's predicted C ``(N, S, S)``, or by its
    cell and angle bin's C for the per-bin confidences ``(N, S, S, B)`` of a binned network."""
    if confidence.ndim == targets.confidence.ndim + 1:
        n_s, n_f = targets.bin_success, targets.bin_failure
    else:
        n_s, n_f = targets.n_success, targets.n_failure
    c = confidence.detach().cpu().numpy().ravel()
    return {
        "scores": np.concatenate([c, c]),
        "labels": np.r_[np.ones_like(c), np.zeros_like(c)],
        "weights": np.concatenate([n_s.cpu().numpy().ravel(), n_f.cpu().numpy().ravel()]),
    }


@torch.no_grad()
def evaluate(model: GraspNet, data: GraspSceneDataset, weights: LossWeights, batch_size: int = 32) -> dict[str, float]:
    """Loss terms averaged over images, and the confidence accuracy (threshold 0.5) and ROC AUC over
    the labelled trials of ``data``, in eval mode (the mode is restored)."""
    was_training = model.training
    model.eval()
    device = next(model.parameters()).device
    sums = dict.fromkeys(LOSS_TERMS, 0.0)
    parts: list[dict[str, np.ndarray]] = []
    count = 0
    try:
        for images, targets in make_loader(data, batch_size, shuffle=False):
            images, targets = images.to(device), targets.to(device)
            grid = model(images)
            terms = grasp_loss(grid, targets, model.config.theta_encoding, weights, model.config.angle_bins)
            for k in sums:
                sums[k] += float(terms[k]) * len(images)
            count += len(images)
            parts.append(confidence_metrics(grid[..., 2:] if model.config.angle_bins else grid[..., -1], targets))
    finally:
        model.train(was_training)
    if count == 0:
        raise ValueError("cannot evaluate on an empty data set")
    scores, labels, w = (np.concatenate([p[k] for p in parts]) for k in ("scores", "labels", "weights"))
    correct = ((scores > 0.5) == labels.astype(bool)) * w
    return {
        **{k: v / count for k, v in sums.items()},
        "accuracy": float(correct.sum() / w.sum()) if w.sum() > 0 else float("nan"),
        "auc": roc_auc(scores, labels, w),
    }


# --------------------------------------------------------------------------------------------
# Logging
# --------------------------------------------------------------------------------------------

LOG_FIELDS = (
    ["task", "mode", "epoch"]
    + [f"train_{t}" for t in LOSS_TERMS]
    + ["ewc_penalty", "train_total"]
    + [f"val_{t}" for t in LOSS_TERMS]
    + ["val_accuracy", "val_auc", "seconds", "images_per_s"]
)


class TrainingLogger:
    """Per-epoch records to ``metrics.csv`` (always) and TensorBoard (when installed and enabled)."""

    def __init__(self, directory: str | Path, tensorboard: bool = True) -> None:
        self.directory = Path(directory)
        self.directory.mkdir(parents=True, exist_ok=True)
        self.csv_path = self.directory / "metrics.csv"
        new = not self.csv_path.exists()
        self._file = open(self.csv_path, "a", newline="")
        self._csv = csv.DictWriter(self._file, fieldnames=LOG_FIELDS)
        if new:
            self._csv.writeheader()
        self._writer = None
        if tensorboard:
            try:
                from torch.utils.tensorboard import SummaryWriter
            except ImportError:
                warnings.warn(
                    "TensorBoard logging is on but tensorboard is not installed (pip install "
                    "'grasp-features[tensorboard]'); logging to metrics.csv only",
                    stacklevel=2,
                )
            else:
                self._writer = SummaryWriter(str(self.directory / "tensorboard"))
        self._step = 0

    def log(self, record: Mapping[str, Any]) -> None:
        """Write one epoch's record (keys of :data:`LOG_FIELDS`)."""
        self._csv.writerow({k: record.get(k, "") for k in LOG_FIELDS})
        self._file.flush()
        self._step += 1
        if self._writer is not None:
            for key, value in record.items():
                if isinstance(value, float) and math.isfinite(value):
                    self._writer.add_scalar(f"{record.get('task', 'task')}/{key}", value, self._step)

    def close(self) -> None:
        self._file.close()
        if self._writer is not None:
            self._writer.close()


# --------------------------------------------------------------------------------------------
# Training
# --------------------------------------------------------------------------------------------


def set_mode(model: GraspNet, mode: str) -> list[torch.nn.Parameter]:
    """Put ``model`` in training mode for ``mode`` and return the parameters to optimise."""
    check_choice("mode", mode, MODES)
    frozen = mode != "baseline"
    for p in model.backbone.parameters():
        p.requires_grad_(not frozen)
    for p in model.head.parameters():
        p.requires_grad_(True)
    model.train()
    if frozen:
        model.backbone.eval()  # BatchNorm keeps its running statistics
    return [p for p in model.parameters() if p.requires_grad]


@flushing_denormals()
def train_task(
    model: GraspNet,
    train_data: GraspSceneDataset,
    val_data: GraspSceneDataset | None,
    mode: str,
    config: TrainConfig,
    *,
    ewc: OnlineEWC | None = None,
    logger: TrainingLogger | None = None,
    task_name: str = "task",
    replay: Iterator[tuple[torch.Tensor, GridTargets]] | None = None,
    strategy: Strategy | None = None,
    progress: ShowProgress | None = None,
) -> list[dict[str, Any]]:
    """Train ``model`` on one task for ``config.epochs`` epochs and return one record per epoch
    (the loss terms, the EWC penalty, validation loss, accuracy and AUC). ``ewc`` is required in
    ``continual`` mode and not accepted otherwise; ``replay`` (:meth:`learners.continual.replay.ReplayBuffer.batches`)
    appends its next batch to each batch; ``strategy`` (not with ``ewc``) gets its per-batch hooks (its task hooks are
    the caller's, as in :func:`run_sequence`); ``progress`` says where the batches done go
    (:func:`grasp_env.cli.open_progress`; None: ``config.progress``). Flushes denormal floats to zero while it
    runs."""
    if strategy is not None and ewc is not None:
        raise ValueError("give a strategy or an OnlineEWC object, not both")
    if mode == "continual" and ewc is None and strategy is None:
        raise ValueError("continual mode needs an OnlineEWC object")
    if mode != "continual" and ewc is not None:
        raise ValueError(f"ewc is only used in continual mode, not in {mode!r}")
    if len(train_data) == 0:
        raise ValueError(f"task {task_name!r} has no training scenes")
    weights = config.loss_weights
    encoding = model.config.theta_encoding
    params = set_mode(model, mode)
    optimiser = torch.optim.Adam(
        strategy.trainable(model, params) if strategy is not None else params,
        lr=config.lr,
        betas=config.betas,
        weight_decay=config.weight_decay,
    )
    loader = make_loader(train_data, config.batch_size, shuffle=True, seed=config.seed)
    device = next(model.parameters()).device
    history = []
    show = config.progress if progress is None else progress
    with open_progress(config.epochs * len(loader), f"task {task_name}", "batch", show, leave=False) as bar:
        for epoch in range(1, config.epochs + 1):
            set_mode(model, mode)
            start = time.perf_counter()
            sums = dict.fromkeys([*LOSS_TERMS, "ewc_penalty", "total"], 0.0)
            count = 0
            for batch, (images, targets) in enumerate(loader, 1):
                if replay is not None:
                    images, targets = mix_batches(images, targets, next(replay))
                if strategy is not None:
                    images, targets = strategy.compose_batch(images, targets)
                images, targets = images.to(device), targets.to(device)
                grid = model(images)
                terms = grasp_loss(grid, targets, encoding, weights, model.config.angle_bins)
                penalty = (
                    strategy.penalty(model, images, grid)
                    if strategy is not None
                    else (ewc.penalty(model) if ewc is not None else torch.zeros((), device=device))
                )
                total = terms["task"] + penalty
                check_loss(float(total.detach()), task_name, epoch, batch, len(loader), config.lr)
                optimiser.zero_grad(set_to_none=True)
                total.backward()
                if strategy is not None:
                    strategy.after_backward(model)
                optimiser.step()
                if strategy is not None:
                    strategy.after_step(model)
                n = len(images)
                for k in LOSS_TERMS:
                    sums[k] += float(terms[k].detach()) * n
                sums["ewc_penalty"] += float(penalty.detach()) * n
                sums["total"] += float(total.detach()) * n
                count += n
                bar.set_note(f"loss {float(total.detach()):.3f}")
                bar.update(1)
            check_weights(model, task_name, epoch, config.lr)
            seconds = time.perf_counter() - start
            record: dict[str, Any] = {
                "task": task_name,
                "mode": mode,
                "epoch": epoch,
                **{f"train_{k}": sums[k] / count for k in LOSS_TERMS},
                "ewc_penalty": sums["ewc_penalty"] / count,
                "train_total": sums["total"] / count,
                "seconds": seconds,
                "images_per_s": count / seconds,
            }
            if val_data is not None and len(val_data) > 0:
                record.update({f"val_{k}": v for k, v in evaluate(model, val_data, weights).items()})
            history.append(record)
            if logger is not None:
                logger.log(record)
    set_mode(model, mode)
    return history


@flushing_denormals()
def consolidate(ewc: OnlineEWC, model: GraspNet, data: GraspSceneDataset, config: TrainConfig) -> None:
    """Fold the Fisher of ``data`` (never augmented) into ``ewc`` and move its anchor to ``model``."""
    loader = make_loader(data.without_augmentation(), config.fisher_batch_size, shuffle=False)
    ewc.consolidate(model, loader, task_loss_fn(model, config.loss_weights))


def task_paths(task: TaskSpec, data: DataConfig) -> list[str]:
    """The store files of ``task`` (see :class:`DataConfig`)."""
    if task.datasets:
        return list(task.datasets)
    if data.pattern:
        if not task.objects:
            raise ConfigError(f"task {task.name!r} needs 'objects' to fill the pattern {data.pattern!r}")
        return [data.pattern.format(object=o) for o in task.objects]
    if data.paths:
        return list(data.paths)
    raise ConfigError(f"task {task.name!r} has no data: give task datasets, data.pattern or data.paths")


def data_paths(config: SequenceConfig) -> list[str]:
    """Every store file of the run's tasks, in task order, each once."""
    return list(dict.fromkeys(p for task in config.tasks for p in task_paths(task, config.data)))


def check_sequence_data(config: SequenceConfig, require_both_labels: bool = True) -> None:
    """Refuse, before anything is written, a run whose tasks cannot train on their data
    (:func:`learners.training.checks.check_task_data`: objects, scenes, labels, image size of the model)."""
    if config.init_checkpoint:
        stored = load_checkpoint(config.init_checkpoint).model_config.image_size
        if config.model is not None and config.model.image_size != stored:
            raise ConfigError(
                f"model.image_size {config.model.image_size} differs from {stored} of the "
                f"init_checkpoint {config.init_checkpoint}"
            )
        size = stored
    elif config.model is None:
        raise ConfigError("model config is null but no init_checkpoint is given")
    else:
        size = config.model.image_size
    for task in config.tasks:
        check_task_data(
            task.name, task_paths(task, config.data), task.objects, size, config.init_checkpoint, require_both_labels
        )


def run_sequence(
    config: SequenceConfig | Mapping[str, Any] | str | Path,
    *,
    overwrite: bool = False,
    require_both_labels: bool = True,
    progress: ShowProgress | None = None,
) -> Path:
    """Run every task of ``config`` in order and return the path of the final checkpoint (``progress``: where each
    task's batches done go, None: ``train.progress``; see :func:`train_task`).

    Writes to ``output_dir``: ``metrics.csv`` (and TensorBoard logs), ``config.yaml``, one checkpoint
    per task under ``tasks/NN_<name>.pt`` and the final ``checkpoint.pt``. Before it writes anything, it checks
    the data (:func:`check_sequence_data`; ``require_both_labels=False`` only warns about a task whose data hold
    no success or no failure) and claims the output folder: an existing non-empty one is refused unless
    ``overwrite`` (its training files are then replaced), and without ``output_dir`` it is a fresh one.
    """
    if isinstance(config, (str, Path)):
        config = SequenceConfig.from_yaml(config)
    elif not isinstance(config, SequenceConfig):
        config = SequenceConfig.from_dict(config)
    check_sequence_data(config, require_both_labels)
    strategy = config.strategy()
    # before the folder is claimed: a checkpoint's missing store (for replay) is refused first
    strategy.begin(load_checkpoint(config.init_checkpoint) if config.init_checkpoint else None)
    output = claim_output_dir(config.output_dir, config.name, overwrite)
    config = dataclasses.replace(config, output_dir=str(output))
    train_cfg = config.train
    if train_cfg.num_threads is not None:
        torch.set_num_threads(train_cfg.num_threads)
    torch.manual_seed(train_cfg.seed)
    device = resolve_device(train_cfg.device)

    history: list[TaskRecord] = []
    if config.init_checkpoint:
        state = load_checkpoint(config.init_checkpoint)
        model = GraspNet(config.model or state.model_config)
        load_weights(model, state.model_state)
        history = list(state.history)
    else:
        model = GraspNet(config.model)
    config = dataclasses.replace(config, model=model.config)
    with open(output / "config.yaml", "w") as f:
        yaml.safe_dump(config.to_dict(), f, sort_keys=False)
    model.to(device)

    logger = TrainingLogger(output, tensorboard=train_cfg.tensorboard)
    checkpoint = output / "checkpoint.pt"
    try:
        for task in config.tasks:
            started = time.perf_counter()
            paths = task_paths(task, config.data)
            train_data, val_data = load_task_data(
                paths,
                model.config,
                task.objects,
                config.data.val_fraction,
                seed=train_cfg.seed + len(history),
                augment=config.data.augment,
            )
            task_cfg = dataclasses.replace(
                train_cfg, epochs=task.epochs if task.epochs is not None else train_cfg.epochs
            )
            context = TaskContext.for_task(
                model,
                task.mode,
                len(history),
                train_data,
                task_cfg.loss_weights,
                task_cfg.fisher_batch_size,
                config.data.augment,
            )
            strategy.before_task(context)
            with saying_what_is_kept(checkpoint, output):
                epochs = train_task(
                    model,
                    train_data,
                    val_data,
                    task.mode,
                    task_cfg,
                    logger=logger,
                    task_name=task.name,
                    strategy=strategy,
                    progress=progress,
                )
            with flushing_denormals():
                strategy.after_task(context)
            history.append(
                TaskRecord(
                    name=task.name,
                    mode=task.mode,
                    objects=tuple(train_data.object_names),
                    datasets=tuple(str(p) for p in paths),
                    env_kwargs=tuple(store_env_kwargs(paths)),
                    epochs=task_cfg.epochs,
                    train_scenes=len(train_data),
                    val_scenes=len(val_data),
                    train_trials=train_data.num_trials(),
                    seconds=time.perf_counter() - started,
                    final={k: v for k, v in (epochs[-1] if epochs else {}).items() if isinstance(v, (int, float, str))},
                    replayed_scenes=strategy.replayed_scenes(),
                )
            )
            payload: dict[str, Any] = dict(
                ewc_state=strategy.ewc_state(), train_config=config.to_dict(), history=history
            )
            save_checkpoint(output / "tasks" / f"{len(history):02d}_{task.name}.pt", model, **payload)
            save_checkpoint(checkpoint, model, **payload)
    finally:
        logger.close()
    return checkpoint


def load_training_state(path: str | Path) -> tuple[GraspNet, OnlineEWC | None, list[TaskRecord], dict[str, Any]]:
    """Model, EWC object (None if the checkpoint has none), task history and config of a checkpoint."""
    state = load_checkpoint(path)
    model = load_model(state)
    ewc = OnlineEWC.from_state_dict(state.ewc.to_dict()) if state.ewc is not None else None
    return model, ewc, list(state.history), dict(state.train_config)


def history_table(history: Iterable[TaskRecord], keys: Sequence[str] = ("val_task", "val_accuracy", "val_auc")) -> str:
    """A short text table of the tasks of a history (for scripts)."""
    lines = [f"{'task':<20} {'mode':<10} " + " ".join(f"{k:>12}" for k in keys)]
    for record in history:
        final = record.final or {}
        values = " ".join(f"{final.get(k, float('nan')):>12.4f}" for k in keys)
        lines.append(f"{record.name:<20} {record.mode:<10} {values}")
    return "\n".join(lines)
