"""Memory Aware Synapses (Aljundi et al., 2018) on the FCC head.

After every task, each parameter's importance is the mean over the task's images of the absolute gradient of the
squared L2 norm of the network's grid outputs, ``Omega_n = 1/N sum_k |d ||F(x_k)||^2 / d p_n|`` (no labels needed),
folded in as ``Omega <- gamma * Omega + Omega_task``; the anchor moves to the network and
``penalty = lambda_reg * sum_n Omega_n (p_n - anchor_n)^2`` in continual tasks.
"""

from __future__ import annotations

import torch
from torch import nn
from torch.func import functional_call, grad, vmap

from grasp_env.validate import check_float
from learners.continual.strategy import (
    AnchoredImportance,
    Batches,
    TaskContext,
    head_parameters,
)


def output_sensitivity(model: nn.Module, batches: Batches, prefix: str = "head.") -> dict[str, torch.Tensor]:
    """Mean over the images of ``batches`` of ``|d ||model(x)||^2 / d p|`` for the ``prefix`` parameters, in eval
    mode (the mode is restored)."""
    was_training = model.training
    model.eval()
    try:
        params = {n: p.detach() for n, p in head_parameters(model, prefix).items()}
        sums = {n: torch.zeros_like(p) for n, p in params.items()}
        count = 0

        def squared_norm(p: dict[str, torch.Tensor], image: torch.Tensor) -> torch.Tensor:
            return functional_call(model, p, (image[None],)).square().sum()

        per_image = vmap(grad(squared_norm), in_dims=(None, 0))
        device = next(model.parameters()).device
        with torch.no_grad():
            for images, _ in batches:
                grads = per_image(params, images.to(device))
                for n in sums:
                    sums[n] += grads[n].abs().sum(0)
                count += images.shape[0]
    finally:
        model.train(was_training)
    if count == 0:
        raise ValueError("cannot estimate MAS importance from an empty data set")
    return {n: s / count for n, s in sums.items()}


class MAS(AnchoredImportance):
    """Memory Aware Synapses (see the module docstring).

    :param lambda_reg: weight of the penalty.
    :param gamma: decay of the earlier tasks' importance at each task (1: summed).
    :param prefix: name prefix of the regularised parameters.
    """

    name = "mas"

    def __init__(self, lambda_reg: float = 1.0, gamma: float = 1.0, prefix: str = "head.") -> None:
        if not lambda_reg >= 0.0:
            raise ValueError(f"mas: lambda_reg must be >= 0, got {lambda_reg}")
        super().__init__(lambda_reg, prefix)
        self.gamma = check_float("mas.gamma", gamma, 0, 1)

    def after_task(self, context: TaskContext) -> None:
        task = output_sensitivity(context.model, context.batches(), self.prefix)
        self.importance = {
            n: self.gamma * self.importance[n].to(t.device) + t if n in self.importance else t for n, t in task.items()
        }
        self.anchor = {n: p.detach().clone() for n, p in head_parameters(context.model, self.prefix).items()}
