"""The continual-learning strategy interface: a few hooks around the training of each task of a sequence.

:func:`learners.training.train.run_sequence` calls :meth:`Strategy.begin` once with the checkpoint the run starts
from, then for every task :meth:`Strategy.before_task`, trains it with :func:`learners.training.train.train_task`
(which calls :meth:`Strategy.trainable` once and, per batch, :meth:`Strategy.compose_batch`,
:meth:`Strategy.penalty`, :meth:`Strategy.after_backward` and :meth:`Strategy.after_step`) and ends it with
:meth:`Strategy.after_task`. Every hook defaults to doing nothing, so a strategy overrides only what it changes, as
Avalanche's plugins do. Why the interface has this shape: docs/design/continual.md.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import torch
from torch import nn

from learners.model.checkpoint import Checkpoint
from learners.model.data import GraspSceneDataset, SceneRef, make_loader
from learners.model.loss import GridTargets, LossWeights, grasp_loss
from learners.model.network import GraspNet

#: loss_fn(grid (N, S, S, K), targets batched) -> scalar; on a batch of one it is that image's loss.
LossFn = Callable[[torch.Tensor, GridTargets], torch.Tensor]
Batches = Iterable[tuple[torch.Tensor, GridTargets]]
#: strategy name -> group -> parameter name -> tensor (:meth:`Strategy.strategy_state`).
StrategyState = dict[str, dict[str, dict[str, torch.Tensor]]]

#: The modes in which regularising strategies add their penalty (the backbone is frozen there).
REGULARISED_MODES = ("continual",)


@dataclass
class TaskContext:
    """What a strategy sees of a task at its start and end.

    :param model: the network being trained.
    :param mode: the task's mode (``baseline``, ``transfer`` or ``continual``).
    :param index: tasks the network was trained on before this one (a starting checkpoint's included).
    :param scenes: the task's training scenes.
    :param augment: the run's augmentation (:func:`learners.model.data.augmentation_name`).
    :param loss_fn: the task loss, ``loss_fn(grid, targets) -> scalar``.
    :param batches: a fresh pass over the task's training images, never augmented, in a fixed order (for importance
        estimates).
    """

    model: GraspNet
    mode: str
    index: int
    scenes: Sequence[SceneRef]
    augment: bool | str
    loss_fn: LossFn
    batches: Callable[[], Batches]

    @classmethod
    def for_task(
        cls,
        model: GraspNet,
        mode: str,
        index: int,
        data: GraspSceneDataset,
        weights: LossWeights,
        batch_size: int,
        augment: bool | str,
    ) -> TaskContext:
        """The context of a task training on ``data``: the task loss of ``weights``, importance passes over ``data``
        never augmented in batches of ``batch_size``."""
        encoding, bins = model.config.theta_encoding, model.config.angle_bins

        def loss_fn(grid: torch.Tensor, targets: GridTargets) -> torch.Tensor:
            return grasp_loss(grid, targets, encoding, weights, bins)["task"]

        def batches() -> Batches:
            return make_loader(data.without_augmentation(), batch_size, shuffle=False)

        return cls(model, mode, index, data.scenes, augment, loss_fn, batches)

    @property
    def regularised(self) -> bool:
        """Whether a regularising strategy's penalty applies in this task (:data:`REGULARISED_MODES`)."""
        return self.mode in REGULARISED_MODES


class Strategy:
    """A continual-learning strategy; every hook is a no-op here (this class is naive fine-tuning)."""

    #: The name the sequence config selects it by (``continual: {strategy: <name>}``).
    name = "naive"

    def begin(self, checkpoint: Checkpoint | None) -> None:
        """Before the run's first task, with the checkpoint it starts from (None: from scratch)."""

    def before_task(self, context: TaskContext) -> None:
        """At the start of a task."""

    def trainable(self, model: GraspNet, params: list[nn.Parameter]) -> list[nn.Parameter]:
        """The parameters the task's optimiser trains, given those its mode trains."""
        return params

    def compose_batch(self, images: torch.Tensor, targets: GridTargets) -> tuple[torch.Tensor, GridTargets]:
        """The batch the network trains on, given the task's own batch (on the CPU)."""
        return images, targets

    def penalty(self, model: GraspNet, images: torch.Tensor, grid: torch.Tensor) -> torch.Tensor:
        """An extra loss term for the composed batch ``images`` whose outputs are ``grid`` (zero here)."""
        return torch.zeros((), device=grid.device)

    def after_backward(self, model: GraspNet) -> None:
        """After ``backward``, before the optimiser's step (the gradients are in ``.grad``)."""

    def after_step(self, model: GraspNet) -> None:
        """After the optimiser's step."""

    def after_task(self, context: TaskContext) -> None:
        """At the end of a task."""

    def ewc_state(self) -> dict[str, Any] | None:
        """Online EWC's state for the checkpoint (:class:`learners.model.checkpoint.EWCState`), if it keeps one."""
        return None

    def strategy_state(self) -> StrategyState:
        """What the strategy keeps across tasks for the checkpoint, so a run continued from it (teaching) goes on
        where this one ended: strategy name -> group (``importance``, ``anchor``, ...) -> parameter name -> tensor;
        empty when it keeps nothing there (online EWC keeps its own :meth:`ewc_state`)."""
        return {}

    def saved_groups(self, checkpoint: Checkpoint | None) -> dict[str, dict[str, torch.Tensor]] | None:
        """This strategy's groups in ``checkpoint``'s strategy state (None: none saved, or no checkpoint)."""
        if checkpoint is None or self.name not in checkpoint.strategy_state:
            return None
        return {group: dict(tensors) for group, tensors in checkpoint.strategy_state[self.name].items()}

    def replayed_scenes(self) -> dict[str, int] | None:
        """Scenes per object replayed during the task that just ended (None: no replay)."""
        return None


class Naive(Strategy):
    """Naive fine-tuning: each task trains on its own data only."""

    name = "naive"


class Composite(Strategy):
    """Several strategies at once (e.g. replay with EWC): batches composed in order, penalties summed, every other
    hook called on each in order."""

    def __init__(self, parts: Sequence[Strategy], name: str = "composite") -> None:
        if not parts:
            raise ValueError("a composite strategy needs at least one part")
        self.parts = list(parts)
        self.name = name

    def begin(self, checkpoint: Checkpoint | None) -> None:
        for part in self.parts:
            part.begin(checkpoint)

    def before_task(self, context: TaskContext) -> None:
        for part in self.parts:
            part.before_task(context)

    def trainable(self, model: GraspNet, params: list[nn.Parameter]) -> list[nn.Parameter]:
        for part in self.parts:
            params = part.trainable(model, params)
        return params

    def compose_batch(self, images: torch.Tensor, targets: GridTargets) -> tuple[torch.Tensor, GridTargets]:
        for part in self.parts:
            images, targets = part.compose_batch(images, targets)
        return images, targets

    def penalty(self, model: GraspNet, images: torch.Tensor, grid: torch.Tensor) -> torch.Tensor:
        total = torch.zeros((), device=grid.device)
        for part in self.parts:
            total = total + part.penalty(model, images, grid)
        return total

    def after_backward(self, model: GraspNet) -> None:
        for part in self.parts:
            part.after_backward(model)

    def after_step(self, model: GraspNet) -> None:
        for part in self.parts:
            part.after_step(model)

    def after_task(self, context: TaskContext) -> None:
        for part in self.parts:
            part.after_task(context)

    def ewc_state(self) -> dict[str, Any] | None:
        return next((s for s in (part.ewc_state() for part in self.parts) if s is not None), None)

    def strategy_state(self) -> StrategyState:
        return {name: groups for part in self.parts for name, groups in part.strategy_state().items()}

    def replayed_scenes(self) -> dict[str, int] | None:
        return next((s for s in (part.replayed_scenes() for part in self.parts) if s is not None), None)


def head_parameters(model: nn.Module, prefix: str = "head.") -> dict[str, nn.Parameter]:
    """The parameters whose name starts with ``prefix``; ValueError when there are none."""
    params = {name: p for name, p in model.named_parameters() if name.startswith(prefix)}
    if not params:
        raise ValueError(f"model has no parameters starting with {prefix!r}")
    return params


def quadratic_penalty(
    model: nn.Module, importance: dict[str, torch.Tensor], anchor: dict[str, torch.Tensor], prefix: str
) -> torch.Tensor:
    """``sum_n importance_n (p_n - anchor_n)^2`` over the ``prefix`` parameters (moving the state to the model's
    device in place)."""
    params = head_parameters(model, prefix)
    device = next(model.parameters()).device
    total = torch.zeros((), device=device)
    for name, weight in importance.items():
        if weight.device != device:
            importance[name] = weight = weight.to(device)
            anchor[name] = anchor[name].to(device)
        total = total + (weight * (params[name] - anchor[name]).square()).sum()
    return total


class AnchoredImportance(Strategy):
    """What the importance-weighted regularisers (SI, MAS) share: a per-parameter ``importance`` and an ``anchor``
    (the weights after the last task), the penalty ``weight * sum_n importance_n (p_n - anchor_n)^2`` in the
    tasks :attr:`TaskContext.regularised` marks, and both kept in the checkpoint (:meth:`strategy_state`)."""

    def __init__(self, weight: float, prefix: str) -> None:
        self.weight, self.prefix = float(weight), prefix
        self.importance: dict[str, torch.Tensor] = {}
        self.anchor: dict[str, torch.Tensor] = {}
        self._active = False

    def begin(self, checkpoint: Checkpoint | None) -> None:
        saved = self.saved_groups(checkpoint)
        if saved is not None:
            self.importance, self.anchor = saved["importance"], saved["anchor"]

    def strategy_state(self) -> StrategyState:
        if not self.importance:
            return {}
        return {self.name: {"importance": dict(self.importance), "anchor": dict(self.anchor)}}

    def before_task(self, context: TaskContext) -> None:
        self._active = context.regularised

    def penalty(self, model: GraspNet, images: torch.Tensor, grid: torch.Tensor) -> torch.Tensor:
        if not (self._active and self.importance):
            return torch.zeros((), device=grid.device)
        return self.weight * quadratic_penalty(model, self.importance, self.anchor, self.prefix)
