"""Training a network in the run's folder and evaluating it: what the strategy, baseline and clutter stages
share."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from grasp_env.cli import ShowProgress
from learners.experiment.config import ExperimentConfig
from learners.experiment.context import RunContext
from learners.experiment.records import MethodResult, TaskHistory
from learners.model.checkpoint import load_checkpoint
from learners.training.sequence_config import PIPELINE_TRAINING
from learners.training.train import run_sequence


def sequence_dict(
    ctx: RunContext,
    name: str,
    tasks: list[dict[str, Any]],
    lambda_reg: float | None = None,
    init_checkpoint: Path | None = None,
    store: Path | None = None,
) -> dict[str, Any]:
    """:param ctx: the run.
    :param name: the sequence's name; it trains in ``<run_dir>/train/<name>``.
    :param tasks: its tasks (:func:`learners.training.train.run_sequence`).
    :param lambda_reg: online EWC's weight (None: the run's continual method, ``continual`` or ``ewc``); the naive
        controls give 0.
    :param init_checkpoint: the weights it starts from (None: the run's model, initialised afresh).
    :param store: the store it trains on (None: the run's single-object store).
    :returns: the sequence's configuration, on the store, the run's training and augmentation."""
    return experiment_sequence(
        ctx.config, [store or ctx.store], ctx.run_dir / "train" / name, name, tasks, lambda_reg, init_checkpoint
    )


def experiment_sequence(
    config: ExperimentConfig,
    stores: Sequence[Path],
    output_dir: Path,
    name: str,
    tasks: list[dict[str, Any]],
    lambda_reg: float | None = None,
    init_checkpoint: Path | None = None,
) -> dict[str, Any]:
    """:func:`sequence_dict` outside a run: the sequence ``config`` trains on ``stores`` into ``output_dir``."""
    train = {"progress": False, "tensorboard": False, **config.train}
    sequence: dict[str, Any] = {
        "name": name,
        "output_dir": str(output_dir),
        "model": None if init_checkpoint else config.model_config.to_dict(),
        "train": train,
    }
    if lambda_reg is None and config.continual is not None:
        sequence["continual"] = dict(config.continual)
    else:
        sequence["ewc"] = {**config.ewc, **({} if lambda_reg is None else {"lambda_reg": lambda_reg})}
    return {
        **sequence,
        "data": {"paths": [str(p) for p in stores], "val_fraction": config.val_fraction, "augment": config.augment},
        "init_checkpoint": str(init_checkpoint) if init_checkpoint else None,
        "tasks": tasks,
    }


def train_sequence(sequence: dict[str, Any], progress: ShowProgress = False) -> tuple[Path, tuple[TaskHistory, ...]]:
    """:param sequence: a sequence's configuration (:func:`sequence_dict`).
    :param progress: where each task's batches done go (the run's :attr:`learners.experiment.context.Log.progress`).
    :returns: its final checkpoint and the training history that checkpoint holds."""
    final = run_sequence(sequence, progress=progress, **PIPELINE_TRAINING)
    return final, tuple(record.to_dict() for record in load_checkpoint(final).history)


def task_checkpoints(train_dir: Path, count: int) -> list[Path]:
    """:param train_dir: a sequence's training folder.
    :param count: the tasks it trained.
    :returns: the checkpoint after each task, in task order.
    :raises RuntimeError: when the folder holds another number of task checkpoints."""
    paths = sorted((train_dir / "tasks").glob("*.pt"))
    if len(paths) != count:
        raise RuntimeError(f"expected {count} task checkpoints in {train_dir / 'tasks'}, found {len(paths)}")
    return paths


def train_and_evaluate(
    ctx: RunContext,
    label: str,
    task: dict[str, Any],
    init_checkpoint: Path | None = None,
    store: Path | None = None,
) -> tuple[MethodResult, Path]:
    """Train the one-task network ``label`` and evaluate it on the held-out scenes of every object.

    :param ctx: the run.
    :param label: the method's name (its training folder and stage names).
    :param task: its one task.
    :param init_checkpoint: the weights it starts from (None: from scratch).
    :param store: the store it trains on (None: the run's single-object store).
    :returns: its evaluation and its final checkpoint."""
    with ctx.log.stage(f"{label} training"):
        final, history = train_sequence(
            sequence_dict(ctx, label, [task], init_checkpoint=init_checkpoint, store=store), ctx.log.progress
        )
    with ctx.log.stage(f"{label} evaluation"):
        table, outcomes = ctx.evaluate_checkpoint(final, ctx.config.all_objects)
    return MethodResult(table, tuple(outcomes), history), final
