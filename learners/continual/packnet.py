"""PackNet-style parameter isolation on the FCC head (Mallya and Lazebnik, 2018), without a task label at test time.

After every task, the head's weights that no earlier task owns are pruned by magnitude: the largest
``keep_fraction`` of them become the task's own (frozen, bit-identical, for every later task), the rest are set
to zero and stay free for the next task, which trains only them (its optimiser's step is undone on owned entries).
A run started from a checkpoint goes on with the masks it saved; from one trained otherwise it first claims the
starting network's weights the same way. Evaluation is
never told which object it sees, so the network answers with all its weights (the last task's mask, PackNet's
mask of the newest task): an old task's weights are untouched, but the weights later tasks own still add to its
outputs. PackNet's short retraining after each pruning is not done.
"""

from __future__ import annotations

import torch

from learners.continual.strategy import Strategy, StrategyState, TaskContext, head_parameters
from learners.model.checkpoint import Checkpoint
from learners.model.network import GraspNet


class PackNet(Strategy):
    """Parameter isolation by magnitude pruning (see the module docstring).

    :param keep_fraction: the fraction of the free weights each task keeps, in (0, 1).
    :param prefix: name prefix of the isolated parameters.
    """

    name = "packnet"

    def __init__(self, keep_fraction: float = 0.5, prefix: str = "head.") -> None:
        if not 0.0 < keep_fraction < 1.0:
            raise ValueError(f"packnet: keep_fraction must be in (0, 1), got {keep_fraction}")
        self.keep_fraction = float(keep_fraction)
        self.prefix = prefix
        self.owned: dict[str, torch.Tensor] = {}  # True where an earlier task owns the entry
        self._frozen: dict[str, torch.Tensor] = {}

    def begin(self, checkpoint: Checkpoint | None) -> None:
        saved = self.saved_groups(checkpoint)
        if saved is not None:
            self.owned = {n: mask.bool() for n, mask in saved["owned"].items()}

    def strategy_state(self) -> StrategyState:
        return {self.name: {"owned": dict(self.owned)}} if self.owned else {}

    def before_task(self, context: TaskContext) -> None:
        if not self.owned and context.index > 0:  # a trained starting network keeps its most important weights
            self.claim(context.model)
        params = head_parameters(context.model, self.prefix)
        self._frozen = {n: p.detach().clone() for n, p in params.items()}

    def after_backward(self, model: GraspNet) -> None:
        for n, p in head_parameters(model, self.prefix).items():
            if n in self.owned and p.grad is not None:
                p.grad.masked_fill_(self.owned[n].to(p.device), 0.0)

    @torch.no_grad()
    def after_step(self, model: GraspNet) -> None:
        for n, p in head_parameters(model, self.prefix).items():
            if n in self.owned:
                owned = self.owned[n].to(p.device)
                p.copy_(torch.where(owned, self._frozen[n].to(p.device), p))

    def after_task(self, context: TaskContext) -> None:
        self.claim(context.model)

    @torch.no_grad()
    def claim(self, model: GraspNet) -> None:
        """Give the largest ``keep_fraction`` of the free head weights (per tensor) to the task just trained and
        zero the other free ones."""
        for n, p in head_parameters(model, self.prefix).items():
            owned = self.owned.get(n, torch.zeros_like(p, dtype=torch.bool)).to(p.device)
            free = ~owned
            count = int(free.sum())
            keep = round(self.keep_fraction * count)
            kept = torch.zeros_like(owned)
            if keep > 0:
                magnitude = torch.where(free, p.abs(), torch.full_like(p, -1.0)).flatten()
                kept.view(-1)[torch.topk(magnitude, keep).indices] = True
            p.masked_fill_(free & ~kept, 0.0)
            self.owned[n] = owned | kept

    def free_fraction(self) -> float:
        """The fraction of the head's entries no task owns yet (1 before the first claim)."""
        if not self.owned:
            return 1.0
        total = sum(m.numel() for m in self.owned.values())
        return 1.0 - sum(int(m.sum()) for m in self.owned.values()) / total
