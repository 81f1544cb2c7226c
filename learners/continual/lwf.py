"""Learning without Forgetting (Li and Hoiem, 2017) for the grid network.

At the start of every continual task a frozen copy of the network (the teacher: the network before the task) is
kept; each batch then adds ``lambda_distill * mean((grid - teacher(images))^2)`` over every output of every cell
(the grid's position, angle and confidence outputs: a regression network's analogue of the soft-target
cross-entropy of the classification paper).
"""

from __future__ import annotations

import copy

import torch

from learners.continual.strategy import Strategy, TaskContext
from learners.model.network import GraspNet


class LwF(Strategy):
    """Learning without Forgetting (see the module docstring).

    :param lambda_distill: weight of the distillation term (0: naive fine-tuning).
    """

    name = "lwf"

    def __init__(self, lambda_distill: float = 1.0) -> None:
        if not lambda_distill >= 0.0:
            raise ValueError(f"lwf: lambda_distill must be >= 0, got {lambda_distill}")
        self.lambda_distill = float(lambda_distill)
        self.teacher: GraspNet | None = None

    def before_task(self, context: TaskContext) -> None:
        self.teacher = None
        if context.regularised and context.index > 0:
            self.teacher = copy.deepcopy(context.model).eval()
            self.teacher.requires_grad_(False)

    def penalty(self, model: GraspNet, images: torch.Tensor, grid: torch.Tensor) -> torch.Tensor:
        if self.teacher is None:
            return torch.zeros((), device=grid.device)
        with torch.no_grad():
            target = self.teacher(images)
        return self.lambda_distill * (grid - target).square().mean()

    def after_task(self, context: TaskContext) -> None:
        self.teacher = None
