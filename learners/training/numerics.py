"""Keeping a training's numbers sound: denormal floats flushed to zero while it runs, and a stop when a loss or a
weight is no longer a finite number.

A run whose learning rate is far too high (``train.lr=1e12``) turns its weights into NaN within a few steps and,
left alone, saves them: every later evaluation of that checkpoint fails. :func:`check_loss` (each batch, before the
step) and :func:`check_weights` (after each epoch) raise :class:`TrainingDivergedError` instead, so that the task's
checkpoint is never written; :func:`saying_what_is_kept` adds what the run saved before.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import torch
from torch import nn

from grasp_env.errors import UserError

#: The learning rate a diverged run is pointed to at most (the default of ``train.lr``).
DEFAULT_LR = 1e-3


class TrainingDivergedError(UserError):
    """A task's loss or weights became NaN or infinite: the run stops before it saves them.

    :param task: the task's name.
    :param epoch: the epoch (from 1).
    :param lr: the learning rate, named in the advice.
    :param detail: what was not finite.
    :param kept: what the run has saved (default: nothing of this task).
    """

    def __init__(self, task: str, epoch: int, lr: float, detail: str, kept: str = "its weights were not saved") -> None:
        self.task, self.epoch, self.lr, self.detail = task, epoch, lr, detail
        lower = min(lr / 10, DEFAULT_LR)
        super().__init__(
            f"task {task!r}, epoch {epoch}: the training diverged ({detail}) with train.lr={lr:g}; {kept}; train "
            f"again with a lower train.lr (e.g. --set train.lr={lower:g})"
        )

    def keeping(self, kept: str) -> TrainingDivergedError:
        """The same error, saying what the run has saved (``kept``)."""
        return TrainingDivergedError(self.task, self.epoch, self.lr, self.detail, kept)


def check_loss(loss: float, task: str, epoch: int, batch: int, batches: int, lr: float) -> None:
    """Raise :class:`TrainingDivergedError` when ``loss`` (of batch ``batch`` of ``batches``) is not finite.

    :param loss: the batch's total loss.
    :param task: the task's name.
    :param epoch: the epoch (from 1).
    :param batch: the batch in the epoch (from 1).
    :param batches: the batches per epoch.
    :param lr: the learning rate, named in the advice.
    """
    if not math.isfinite(loss):
        raise TrainingDivergedError(task, epoch, lr, f"the loss of batch {batch} of {batches} was {loss}")


def check_weights(model: nn.Module, task: str, epoch: int, lr: float) -> None:
    """Raise :class:`TrainingDivergedError` when a parameter or buffer of ``model`` holds a NaN or an infinity.

    :param model: the network after an epoch.
    :param task: the task's name.
    :param epoch: the epoch (from 1).
    :param lr: the learning rate, named in the advice.
    """
    tensors = [*model.named_parameters(), *model.named_buffers()]
    bad = [name for name, t in tensors if t.is_floating_point() and not bool(t.detach().isfinite().all())]
    if bad:
        shown = ", ".join(bad[:3]) + (f" and {len(bad) - 3} more" if len(bad) > 3 else "")
        raise TrainingDivergedError(task, epoch, lr, f"NaN or infinity in the weights {shown}")


@contextmanager
def saying_what_is_kept(checkpoint: Path, output: Path) -> Iterator[None]:
    """A :class:`TrainingDivergedError` raised inside says what the run has saved: ``checkpoint`` (the tasks
    before the one that diverged), or no checkpoint in ``output``."""
    try:
        yield
    except TrainingDivergedError as err:
        kept = (
            f"{checkpoint}, of the tasks before it, is kept"
            if checkpoint.exists()
            else f"no checkpoint was written in {output}"
        )
        raise err.keeping(kept) from None


@contextmanager
def flushing_denormals() -> Iterator[None]:
    """Denormal floats (tiny EWC gradients in Adam's moments) slow CPU training ~10x: flush them to
    zero, and restore torch's default afterwards (a process-wide flag: left on, it breaks other code,
    e.g. hypothesis refuses to generate floats)."""
    torch.set_flush_denormal(True)
    try:
        yield
    finally:
        torch.set_flush_denormal(False)
