"""Grid targets from labelled trials and the loss of eq. (1) of the paper.

:func:`scene_targets` turns a scene's trials into per-cell targets: the confidence target is the success rate of
the cell's trials, the position and angle targets the means over its successful trials. :func:`grasp_loss`
returns eq. (1)'s weighted ``position``, ``orientation`` and ``confidence`` terms and their sum ``task``, summed
over cells and averaged over images. The formulas and why cell means suffice: docs/design/loss.md.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import torch

from grasp_env.conventions import canonical_theta
from grasp_env.validate import check_choice
from learners.model.network import THETA_ENCODINGS, GraspNet, angle_bin_of, pixel_to_cell


class GridTargets(NamedTuple):
    """Per-cell targets, tensors of shape ``(S, S)`` (``(N, S, S)`` when batched) unless noted.

    A NamedTuple, so ``torch.func.vmap`` treats it as a pytree.
    """

    confidence: torch.Tensor  # float32, success rate of the cell's trials, 0 without trials
    labelled: torch.Tensor  # float32 0/1: the cell holds at least one trial
    has_success: torch.Tensor  # float32 0/1: the cell holds at least one successful trial
    xy: torch.Tensor  # (..., S, S, 2) float32, mean relative position of the successful trials
    theta: torch.Tensor  # float32, mean canonical theta of the successful trials (direct encoding)
    theta_vec: torch.Tensor  # (..., S, S, 2) float32, mean (cos 2theta, sin 2theta) of the successes
    n_success: torch.Tensor  # float32 count of successful trials in the cell
    n_failure: torch.Tensor  # float32 count of failed trials in the cell
    bin_success: torch.Tensor  # (..., S, S, B) float32 successful trials per cell and angle bin (B = 0: none)
    bin_failure: torch.Tensor  # (..., S, S, B) float32 failed trials per cell and angle bin

    def to(self, device: torch.device | str) -> GridTargets:
        """All fields on ``device``."""
        return GridTargets(*(t.to(device) for t in self))


def build_targets(
    pixels: np.ndarray,
    thetas: np.ndarray,
    successes: np.ndarray,
    image_size: tuple[int, int],
    grid_size: int,
    angle_bins: int = 0,
) -> GridTargets:
    """Targets of one image from its trials: pixels ``(M, 2)`` (u, v), thetas ``(M,)`` radians,
    successes ``(M,)`` bool. ``M = 0`` gives an all-empty grid. With ``angle_bins = B > 0`` the trials are
    also counted per cell and angle bin (:func:`learners.model.network.angle_bin_of`)."""
    pixels = np.asarray(pixels, dtype=np.float64).reshape(-1, 2)
    thetas = np.asarray(thetas, dtype=np.float64).reshape(-1)
    successes = np.asarray(successes).reshape(-1)
    if not (len(pixels) == len(thetas) == len(successes)):
        raise ValueError(f"got {len(pixels)} pixels, {len(thetas)} thetas and {len(successes)} successes")
    if successes.dtype != np.bool_:
        raise TypeError(f"successes must be bool, got {successes.dtype}")
    if not np.isfinite(thetas).all():
        raise ValueError("thetas contain non-finite values")
    s = grid_size
    row, col, rel = pixel_to_cell(pixels, image_size, s)
    cell = row * s + col
    ok = successes.astype(np.float64)
    n_trials = np.bincount(cell, minlength=s * s).astype(np.float64)
    n_success = np.bincount(cell, weights=ok, minlength=s * s)

    def mean_of_successes(values: np.ndarray) -> np.ndarray:
        sums = np.bincount(cell, weights=values * ok, minlength=s * s)
        return np.divide(sums, n_success, out=np.zeros(s * s), where=n_success > 0)

    canonical = canonical_theta(thetas)
    grid = lambda a: torch.as_tensor(a.reshape(s, s), dtype=torch.float32)

    def per_bin(w: np.ndarray) -> torch.Tensor:
        if not angle_bins:
            return torch.zeros(s, s, 0)
        slot = cell * angle_bins + angle_bin_of(thetas, angle_bins)
        counts = np.bincount(slot, weights=w, minlength=s * s * angle_bins)
        return torch.as_tensor(counts.reshape(s, s, angle_bins), dtype=torch.float32)

    return GridTargets(
        confidence=grid(np.divide(n_success, n_trials, out=np.zeros(s * s), where=n_trials > 0)),
        labelled=grid((n_trials > 0).astype(np.float64)),
        has_success=grid((n_success > 0).astype(np.float64)),
        xy=torch.stack([grid(mean_of_successes(rel[:, 0])), grid(mean_of_successes(rel[:, 1]))], dim=-1),
        theta=grid(mean_of_successes(canonical)),
        theta_vec=torch.stack(
            [grid(mean_of_successes(np.cos(2 * thetas))), grid(mean_of_successes(np.sin(2 * thetas)))], dim=-1
        ),
        n_success=grid(n_success),
        n_failure=grid(n_trials - n_success),
        bin_success=per_bin(ok),
        bin_failure=per_bin(1.0 - ok),
    )


def stack_targets(targets: Sequence[GridTargets]) -> GridTargets:
    """Batch per-image targets along a new first dimension."""
    if not targets:
        raise ValueError("cannot stack an empty list of targets")
    return GridTargets(*(torch.stack(field) for field in zip(*targets)))


CONFIDENCE_LOSSES = ("squared", "bce")


@dataclass(frozen=True)
class LossWeights:
    """The lambdas of eq. (1), the weight pulling cells without trials towards C = 0 and the form of the
    confidence term: ``"squared"`` (eq. (1)) or ``"bce"`` (binary cross-entropy summed over the trials)."""

    lambda_position: float = 1.0
    lambda_orientation: float = 1.0
    lambda_confidence: float = 1.0
    empty_cell_weight: float = 0.1
    confidence_loss: str = "squared"

    def __post_init__(self) -> None:
        for name in ("lambda_position", "lambda_orientation", "lambda_confidence", "empty_cell_weight"):
            if not getattr(self, name) >= 0.0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)}")
        check_choice("confidence_loss", self.confidence_loss, CONFIDENCE_LOSSES)


LOSS_TERMS = ("position", "orientation", "confidence", "task")


def grasp_loss(
    grid: torch.Tensor,
    targets: GridTargets,
    theta_encoding: str,
    weights: LossWeights = LossWeights(),
    angle_bins: int = 0,
) -> dict[str, torch.Tensor]:
    """Eq. (1). ``grid`` is the network output ``(N, S, S, K)``; ``targets`` batched ``(N, S, S)``.

    Returns the weighted terms ``position``, ``orientation``, ``confidence`` and their sum ``task``,
    each a scalar averaged over the N images (each image's terms are sums over its cells).

    With ``angle_bins = B > 0`` (the network predicts one C per cell and angle bin, no angle), the orientation
    term is 0 and the confidence term sums over the (cell, bin) slots: squared, ``(C - success rate)^2`` over
    the slots with trials; bce, the cross-entropy of each trial against its slot's C. Slots of cells without
    any trial are pulled towards 0 with ``empty_cell_weight`` (per slot); the other slots without trials have
    no target.
    """
    check_choice("theta_encoding", theta_encoding, THETA_ENCODINGS)
    expected_k = 2 + angle_bins if angle_bins else 4 if theta_encoding == "direct" else 5
    if (
        grid.ndim != 4
        or grid.shape[-1] != expected_k
        or grid.shape[:3] != targets.confidence.shape
        or targets.bin_success.shape[-1] != angle_bins
    ):
        raise ValueError(
            f"grid shape {tuple(grid.shape)} does not fit targets {tuple(targets.confidence.shape)} "
            f"(with {targets.bin_success.shape[-1]} angle bins) with {expected_k} outputs per cell "
            f"({f'{angle_bins} angle bins' if angle_bins else theta_encoding})"
        )
    positive = targets.has_success
    position = (positive * (grid[..., :2] - targets.xy).square().sum(-1)).sum((1, 2))
    if angle_bins:
        terms = {
            "position": weights.lambda_position * position.mean(),
            "orientation": torch.zeros((), dtype=grid.dtype, device=grid.device),
            "confidence": weights.lambda_confidence * binned_confidence_loss(grid[..., 2:], targets, weights).mean(),
        }
        terms["task"] = terms["position"] + terms["confidence"]
        return terms
    if theta_encoding == "direct":
        theta_error = (grid[..., 2] - targets.theta).square()
    else:
        theta_error = (grid[..., 2:4] - targets.theta_vec).square().sum(-1)
    orientation = (positive * theta_error).sum((1, 2))
    cell_weight = targets.labelled + (1.0 - targets.labelled) * weights.empty_cell_weight
    confidence = (cell_weight * (grid[..., -1] - targets.confidence).square()).sum((1, 2))
    terms = {
        "position": weights.lambda_position * position.mean(),
        "orientation": weights.lambda_orientation * orientation.mean(),
        "confidence": weights.lambda_confidence * confidence.mean(),
    }
    terms["task"] = terms["position"] + terms["orientation"] + terms["confidence"]
    return terms


def binned_confidence_loss(confidence: torch.Tensor, targets: GridTargets, weights: LossWeights) -> torch.Tensor:
    """Per image ``(N,)``: the confidence term of :func:`grasp_loss` for per-(cell, bin) confidences
    ``(N, S, S, B)``."""
    n_s, n_f = targets.bin_success, targets.bin_failure
    empty = (1.0 - targets.labelled)[..., None] * weights.empty_cell_weight
    if weights.confidence_loss == "bce":
        log_c = torch.log(confidence.clamp_min(1e-7))
        log_not_c = torch.log((1.0 - confidence).clamp_min(1e-7))
        per_slot = -(n_s * log_c + (n_f + empty) * log_not_c)
    else:
        trials = n_s + n_f
        rate = torch.where(trials > 0, n_s / trials.clamp_min(1.0), torch.zeros_like(trials))
        per_slot = ((trials > 0).to(confidence.dtype) + empty) * (confidence - rate).square()
    return per_slot.sum((1, 2, 3))


def task_loss_fn(model: GraspNet, weights: LossWeights) -> Callable[[torch.Tensor, GridTargets], torch.Tensor]:
    """:param model: the network whose grid is scored (its angle encoding and bins).
    :param weights: the loss terms' weights.
    :returns: the task loss as ``loss_fn(grid, targets) -> scalar`` (e.g. for
        :meth:`learners.continual.ewc.OnlineEWC.consolidate`)."""
    encoding, bins = model.config.theta_encoding, model.config.angle_bins
    return lambda grid, targets: grasp_loss(grid, targets, encoding, weights, bins)["task"]
