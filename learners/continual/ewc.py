"""Elastic weight consolidation (EWC) on the FCC head: online (eq. (2) of the paper) and offline, as a strategy.

One anchor and one diagonal empirical Fisher accumulated over the tasks (``F <- gamma * F + F_task``);
``penalty(p) = lambda_reg * sum_n F_n (p_n - anchor_n)^2``. Hooks, as in Avalanche's EWC plugin: call
:meth:`OnlineEWC.consolidate` after a task and add :meth:`OnlineEWC.penalty` to the loss before ``backward``.
The estimator and its references: docs/design/network.md.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import torch
from torch import nn
from torch.func import functional_call, grad, vmap

from grasp_env.validate import check_float
from learners.continual.strategy import Batches, LossFn, Strategy, TaskContext, quadratic_penalty
from learners.model.checkpoint import Checkpoint
from learners.model.loss import GridTargets
from learners.model.network import GraspNet

__all__ = ["EWC", "Batches", "LossFn", "OnlineEWC", "empirical_fisher", "regularised_parameters"]


def regularised_parameters(model: nn.Module, prefix: str) -> dict[str, nn.Parameter]:
    """The parameters whose name starts with ``prefix`` (``"head."``: the FCC)."""
    params = {name: p for name, p in model.named_parameters() if name.startswith(prefix)}
    if not params:
        raise ValueError(f"model has no parameters starting with {prefix!r}")
    return params


def empirical_fisher(
    model: nn.Module, batches: Batches, loss_fn: LossFn, prefix: str = "head."
) -> dict[str, torch.Tensor]:
    """Mean over all images in ``batches`` of the squared per-image gradients of ``loss_fn`` with
    respect to the ``prefix`` parameters, evaluated in eval mode (the mode is restored)."""
    names = list(regularised_parameters(model, prefix))
    was_training = model.training
    model.eval()
    try:
        params = {n: p.detach() for n, p in regularised_parameters(model, prefix).items()}
        sums = {n: torch.zeros_like(p) for n, p in params.items()}
        count = 0

        def image_loss(p: dict[str, torch.Tensor], image: torch.Tensor, target: GridTargets) -> torch.Tensor:
            grid = functional_call(model, p, (image[None],))
            return loss_fn(grid, GridTargets(*(t[None] for t in target)))

        per_image_grad = vmap(grad(image_loss), in_dims=(None, 0, 0))
        device = next(model.parameters()).device
        with torch.no_grad():
            for images, targets in batches:
                grads = per_image_grad(params, images.to(device), targets.to(device))
                for n in names:
                    sums[n] += grads[n].square().sum(0)
                count += images.shape[0]
    finally:
        model.train(was_training)
    if count == 0:
        raise ValueError("cannot estimate the Fisher information from an empty data set")
    return {n: s / count for n, s in sums.items()}


class OnlineEWC:
    """Online EWC regulariser of the parameters named ``prefix*`` (the FCC head by default).

    :param lambda_reg: weight of the penalty (eq. 2); 0 gives naive fine-tuning.
    :param gamma: decay of the previous Fisher, ``F = gamma * F_prev + F_task`` (1: no decay).
    :param prefix: name prefix of the regularised parameters.
    """

    def __init__(self, lambda_reg: float = 1000.0, gamma: float = 1.0, prefix: str = "head.") -> None:
        self._set_hyperparameters(lambda_reg, gamma, prefix)
        self.fisher: dict[str, torch.Tensor] = {}
        self.anchor: dict[str, torch.Tensor] = {}
        self.num_tasks = 0

    def _set_hyperparameters(self, lambda_reg: float, gamma: float, prefix: str) -> None:
        if not lambda_reg >= 0.0:
            raise ValueError(f"lambda_reg must be >= 0, got {lambda_reg}")
        check_float("gamma", gamma, 0, 1)
        self.lambda_reg = float(lambda_reg)
        self.gamma = float(gamma)
        self.prefix = prefix

    def penalty(self, model: nn.Module) -> torch.Tensor:
        """``lambda_reg * sum F (p - anchor)^2``; zero before the first :meth:`consolidate`."""
        device = next(model.parameters()).device
        if not self.fisher:
            return torch.zeros((), device=device)
        params = regularised_parameters(model, self.prefix)
        self._check_names(params)
        if any(f.device != device for f in self.fisher.values()):  # move once, not at every step
            self.fisher = {n: f.to(device) for n, f in self.fisher.items()}
            self.anchor = {n: a.to(device) for n, a in self.anchor.items()}
        total = torch.zeros((), device=device)
        for name, fisher in self.fisher.items():
            total = total + (fisher * (params[name] - self.anchor[name]).square()).sum()
        return self.lambda_reg * total

    def consolidate(self, model: nn.Module, batches: Batches, loss_fn: LossFn) -> None:
        """After a task: fold that task's empirical Fisher into ``F`` and move the anchor to ``model``."""
        task_fisher = empirical_fisher(model, batches, loss_fn, self.prefix)
        if self.fisher:
            self._check_names(task_fisher)
            task_fisher = {n: self.gamma * self.fisher[n].to(f.device) + f for n, f in task_fisher.items()}
        self.fisher = {n: f.detach().clone() for n, f in task_fisher.items()}
        self.anchor = {n: p.detach().clone() for n, p in regularised_parameters(model, self.prefix).items()}
        self.num_tasks += 1

    def state_dict(self) -> dict[str, Any]:
        """Plain dict for checkpoints (``weights_only=True`` loadable)."""
        return {
            "lambda_reg": self.lambda_reg,
            "gamma": self.gamma,
            "prefix": self.prefix,
            "num_tasks": self.num_tasks,
            "fisher": {n: t.detach().cpu().clone() for n, t in self.fisher.items()},
            "anchor": {n: t.detach().cpu().clone() for n, t in self.anchor.items()},
        }

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        """Restore :meth:`state_dict` output (hyper-parameters included)."""
        fisher, anchor = dict(state["fisher"]), dict(state["anchor"])
        if set(fisher) != set(anchor) or any(fisher[n].shape != anchor[n].shape for n in fisher):
            raise ValueError("EWC state has Fisher and anchor tensors that do not correspond")
        self._set_hyperparameters(state["lambda_reg"], state["gamma"], state["prefix"])
        self.fisher, self.anchor, self.num_tasks = fisher, anchor, int(state["num_tasks"])

    @classmethod
    def from_state_dict(cls, state: Mapping[str, Any]) -> OnlineEWC:
        ewc = cls()
        ewc.load_state_dict(state)
        return ewc

    def _check_names(self, params: Mapping[str, torch.Tensor]) -> None:
        missing = sorted(set(self.fisher) - set(params))
        extra = sorted(set(params) - set(self.fisher))
        shapes = [
            f"{n}: EWC {tuple(self.fisher[n].shape)} vs model {tuple(params[n].shape)}"
            for n in self.fisher
            if n in params and self.fisher[n].shape != params[n].shape
        ]
        if missing or extra or shapes:
            raise ValueError(
                f"EWC state does not match the model's {self.prefix!r} parameters: "
                f"missing in model {missing}, not in EWC state {extra}, shape mismatches {shapes}"
            )


class EWC(Strategy):
    """EWC as a strategy: the penalty in continual tasks, a consolidation after every task (baseline included).

    Online (``online=True``, Schwarz et al. 2018, the paper's eq. 2): one anchor and one decayed Fisher sum, the
    :class:`OnlineEWC` object, whose state the checkpoints keep. Offline (Kirkpatrick et al. 2017): one Fisher and
    one anchor per task, ``penalty = lambda_reg * sum_t sum_n F_t,n (p_n - anchor_t,n)^2`` (``gamma`` unused; the
    state is not kept in checkpoints).

    :param lambda_reg: weight of the penalty; 0 gives naive fine-tuning's numbers.
    :param gamma: online EWC's decay of the previous Fisher.
    :param online: online or offline EWC.
    :param prefix: name prefix of the regularised parameters.
    """

    def __init__(
        self, lambda_reg: float = 1000.0, gamma: float = 1.0, online: bool = True, prefix: str = "head."
    ) -> None:
        self.ewc = OnlineEWC(lambda_reg, gamma, prefix)
        self.online = bool(online)
        self.name = "ewc" if self.online else "ewc_offline"
        self.tasks: list[tuple[dict[str, torch.Tensor], dict[str, torch.Tensor]]] = []  # offline: (F_t, anchor_t)
        self._active = False

    def begin(self, checkpoint: Checkpoint | None) -> None:
        """Continue the checkpoint's EWC state (its Fisher as one task for offline EWC), with this strategy's
        ``lambda_reg`` and ``gamma``."""
        if checkpoint is None or checkpoint.ewc is None:
            return
        lambda_reg, gamma = self.ewc.lambda_reg, self.ewc.gamma
        self.ewc.load_state_dict(checkpoint.ewc.to_dict())
        self.ewc.lambda_reg, self.ewc.gamma = lambda_reg, gamma
        if not self.online:
            self.tasks = [(dict(self.ewc.fisher), dict(self.ewc.anchor))]

    def before_task(self, context: TaskContext) -> None:
        self._active = context.regularised

    def penalty(self, model: GraspNet, images: torch.Tensor, grid: torch.Tensor) -> torch.Tensor:
        if not self._active:
            return torch.zeros((), device=grid.device)
        if self.online:
            return self.ewc.penalty(model)
        total = torch.zeros((), device=grid.device)
        for fisher, anchor in self.tasks:
            total = total + quadratic_penalty(model, fisher, anchor, self.ewc.prefix)
        return self.ewc.lambda_reg * total

    def after_task(self, context: TaskContext) -> None:
        if self.online:
            self.ewc.consolidate(context.model, context.batches(), context.loss_fn)
            return
        fisher = empirical_fisher(context.model, context.batches(), context.loss_fn, self.ewc.prefix)
        anchor = {n: p.detach().clone() for n, p in regularised_parameters(context.model, self.ewc.prefix).items()}
        self.tasks.append((fisher, anchor))

    def ewc_state(self) -> dict[str, Any] | None:
        return self.ewc.state_dict() if self.online else None
