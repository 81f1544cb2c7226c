"""Synaptic Intelligence (Zenke, Poole and Ganguli, 2017) on the FCC head.

During every task each parameter's contribution to the drop of the task loss is summed along the optimiser's path,
``w_n += -g_n * delta_n`` per step (``g`` the gradient of the task loss alone, without the SI penalty, as in the
authors' code; ``delta`` the step's change). At the end of the task it becomes importance,
``Omega_n += w_n / (Delta_n^2 + xi)`` with ``Delta`` the change over the whole task, and the anchor moves to the
network; ``penalty = c * sum_n Omega_n (p_n - anchor_n)^2`` in continual tasks.
"""

from __future__ import annotations

import torch

from learners.continual.strategy import AnchoredImportance, TaskContext, head_parameters
from learners.model.network import GraspNet


class SI(AnchoredImportance):
    """Synaptic Intelligence (see the module docstring).

    :param c: weight of the penalty.
    :param xi: damping of the importance's denominator (``> 0``).
    :param prefix: name prefix of the regularised parameters.
    """

    name = "si"

    def __init__(self, c: float = 1.0, xi: float = 0.1, prefix: str = "head.") -> None:
        if not c >= 0.0:
            raise ValueError(f"si: c must be >= 0, got {c}")
        if not xi > 0.0:
            raise ValueError(f"si: xi must be > 0, got {xi}")
        super().__init__(c, prefix)
        self.xi = float(xi)
        self.path: dict[str, torch.Tensor] = {}  # the running sum w of the task under way
        self._start: dict[str, torch.Tensor] = {}
        self._before: dict[str, torch.Tensor] = {}
        self._grad: dict[str, torch.Tensor] = {}

    def before_task(self, context: TaskContext) -> None:
        super().before_task(context)
        params = head_parameters(context.model, self.prefix)
        self._start = {n: p.detach().clone() for n, p in params.items()}
        self.path = {n: torch.zeros_like(p) for n, p in params.items()}

    def after_backward(self, model: GraspNet) -> None:
        """Keep the task loss's gradient (the penalty's, ``2 c Omega (p - anchor)``, taken off) and the values."""
        params = head_parameters(model, self.prefix)
        self._before = {n: p.detach().clone() for n, p in params.items()}
        grads = {n: p.grad.detach().clone() if p.grad is not None else torch.zeros_like(p) for n, p in params.items()}
        if self._active and self.importance:
            for n in grads:
                grads[n] -= 2 * self.weight * self.importance[n] * (self._before[n] - self.anchor[n])
        self._grad = grads

    def after_step(self, model: GraspNet) -> None:
        if not self.path:
            return  # trained outside before_task/after_task: nothing is accumulated
        for n, p in head_parameters(model, self.prefix).items():
            self.path[n] -= self._grad[n] * (p.detach() - self._before[n])

    def after_task(self, context: TaskContext) -> None:
        params = head_parameters(context.model, self.prefix)
        for n, p in params.items():
            change = p.detach() - self._start[n]
            task_importance = self.path[n] / (change.square() + self.xi)
            earlier = self.importance[n].to(p.device) if n in self.importance else torch.zeros_like(p)
            self.importance[n] = earlier + task_importance
        self.anchor = {n: p.detach().clone() for n, p in params.items()}
        self.path = {}
