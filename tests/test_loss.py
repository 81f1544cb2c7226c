"""Grid targets and the loss of eq. (1)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from learners.model.loss import GridTargets, LossWeights, build_targets, grasp_loss, stack_targets

# 4 x 4 image, 2 x 2 grid of 2-pixel cells; cell (1, 0) has no trial, cell (1, 1) two trials.
PIXELS = np.array([[1.0, 1.0], [3.0, 0.5], [2.5, 3.5], [3.5, 2.5]])
THETAS = np.array([0.3, 1.0, 2.0, -0.5])
SUCCESSES = np.array([True, False, True, False])
WEIGHTS = LossWeights(lambda_position=2.0, lambda_orientation=0.5, lambda_confidence=3.0, empty_cell_weight=0.25)


def tiny_targets() -> GridTargets:
    return build_targets(PIXELS, THETAS, SUCCESSES, (4, 4), 2)


def test_targets_of_a_tiny_example():
    t = tiny_targets()
    torch.testing.assert_close(t.confidence, torch.tensor([[1.0, 0.0], [0.0, 0.5]]))
    torch.testing.assert_close(t.labelled, torch.tensor([[1.0, 1.0], [0.0, 1.0]]))
    torch.testing.assert_close(t.has_success, torch.tensor([[1.0, 0.0], [0.0, 1.0]]))
    torch.testing.assert_close(t.xy[0, 0], torch.tensor([0.5, 0.5]))
    torch.testing.assert_close(t.xy[1, 1], torch.tensor([0.25, 0.75]))
    assert t.theta[1, 1].item() == pytest.approx(2.0 - math.pi, abs=1e-6)  # reduced to (-pi/2, pi/2]
    torch.testing.assert_close(t.theta_vec[0, 0], torch.tensor([math.cos(0.6), math.sin(0.6)]))
    torch.testing.assert_close(t.n_success, torch.tensor([[1.0, 0.0], [0.0, 1.0]]))
    torch.testing.assert_close(t.n_failure, torch.tensor([[0.0, 1.0], [0.0, 1.0]]))


def test_loss_equals_the_hand_computed_value_cos_sin():
    grid = torch.tensor(
        [
            [
                [[0.4, 0.7, 0.9, 0.5, 0.8], [0.1, 0.2, 0.3, 0.4, 0.6]],
                [[0.5, 0.5, 0.0, 1.0, 0.3], [0.2, 0.9, -0.6, -0.7, 0.5]],
            ]
        ]
    )
    terms = grasp_loss(grid, stack_targets([tiny_targets()]), "cos_sin", WEIGHTS)
    position = 2.0 * ((0.4 - 0.5) ** 2 + (0.7 - 0.5) ** 2 + (0.2 - 0.25) ** 2 + (0.9 - 0.75) ** 2)
    orientation = 0.5 * (
        (0.9 - math.cos(0.6)) ** 2
        + (0.5 - math.sin(0.6)) ** 2
        + (-0.6 - math.cos(4.0)) ** 2
        + (-0.7 - math.sin(4.0)) ** 2
    )
    confidence = 3.0 * ((0.8 - 1.0) ** 2 + (0.6 - 0.0) ** 2 + (0.5 - 0.5) ** 2 + 0.25 * (0.3 - 0.0) ** 2)
    assert terms["position"].item() == pytest.approx(position, rel=1e-5)
    assert terms["orientation"].item() == pytest.approx(orientation, rel=1e-5)
    assert terms["confidence"].item() == pytest.approx(confidence, rel=1e-5)
    assert terms["task"].item() == pytest.approx(position + orientation + confidence, rel=1e-5)
    # the batch loss is the mean over images of the per-image sums over cells
    empty = build_targets(np.zeros((0, 2)), np.zeros(0), np.zeros(0, bool), (4, 4), 2)
    both = grasp_loss(torch.cat([grid, grid]), stack_targets([tiny_targets(), empty]), "cos_sin", WEIGHTS)
    empty_confidence = 3.0 * 0.25 * (0.8**2 + 0.6**2 + 0.3**2 + 0.5**2)
    assert both["confidence"].item() == pytest.approx((confidence + empty_confidence) / 2, rel=1e-5)
    assert both["position"].item() == pytest.approx(position / 2, rel=1e-5)


def test_loss_equals_the_hand_computed_value_direct():
    grid = torch.tensor([[[[0.4, 0.7, 0.2, 0.8], [0.1, 0.2, 3.0, 0.6]], [[0.5, 0.5, 1.0, 0.3], [0.2, 0.9, -1.0, 0.5]]]])
    terms = grasp_loss(grid, stack_targets([tiny_targets()]), "direct", WEIGHTS)
    orientation = 0.5 * ((0.2 - 0.3) ** 2 + (-1.0 - (2.0 - math.pi)) ** 2)
    assert terms["orientation"].item() == pytest.approx(orientation, rel=1e-5)
    with pytest.raises(ValueError, match="outputs per cell"):
        grasp_loss(grid, stack_targets([tiny_targets()]), "cos_sin", WEIGHTS)


def test_several_trials_in_one_cell_give_the_gradient_of_the_per_trial_average():
    """Two successes and one failure in a cell: the gradient equals that of the mean per-trial
    squared error (confidence over all three trials, position and angle over the two successes)."""
    pixels = np.array([[0.5, 0.5], [1.5, 1.0], [1.0, 1.8]])
    thetas = np.array([0.2, 1.1, -2.0])
    successes = np.array([True, True, False])
    targets = stack_targets([build_targets(pixels, thetas, successes, (4, 4), 2)])
    torch.manual_seed(0)
    grid = torch.rand(1, 2, 2, 5, requires_grad=True)
    ours = grasp_loss(grid, targets, "cos_sin", LossWeights(empty_cell_weight=0.0))["task"]
    (g_ours,) = torch.autograd.grad(ours, grid)

    cell = grid[0, 0, 0]
    rel = pixels / 2.0  # cell (0, 0) of 2-pixel cells
    position = sum((cell[0] - rel[i, 0]) ** 2 + (cell[1] - rel[i, 1]) ** 2 for i in (0, 1)) / 2
    angle = sum((cell[2] - math.cos(2 * thetas[i])) ** 2 + (cell[3] - math.sin(2 * thetas[i])) ** 2 for i in (0, 1)) / 2
    confidence = sum((cell[4] - float(s)) ** 2 for s in successes) / 3
    (g_ref,) = torch.autograd.grad(position + angle + confidence, grid)
    torch.testing.assert_close(g_ours, g_ref)


def test_targets_are_symmetric_under_theta_plus_pi():
    a = build_targets(PIXELS, THETAS, SUCCESSES, (4, 4), 2)
    b = build_targets(PIXELS, THETAS + math.pi, SUCCESSES, (4, 4), 2)
    torch.testing.assert_close(a.theta_vec, b.theta_vec, atol=1e-6, rtol=0)
    torch.testing.assert_close(a.theta, b.theta, atol=1e-6, rtol=0)


def test_empty_cells_are_pulled_towards_zero_with_their_own_weight():
    targets = stack_targets([build_targets(np.zeros((0, 2)), np.zeros(0), np.zeros(0, bool), (4, 4), 2)])
    grid = torch.full((1, 2, 2, 5), 0.5)
    for weight in (0.0, 0.1, 1.0):
        terms = grasp_loss(grid, targets, "cos_sin", LossWeights(empty_cell_weight=weight))
        assert terms["confidence"].item() == pytest.approx(weight * 4 * 0.25)
        assert terms["position"].item() == 0.0 and terms["orientation"].item() == 0.0


def test_bad_trials_are_rejected():
    with pytest.raises(ValueError, match="2 pixels, 1 thetas"):
        build_targets(PIXELS[:2], THETAS[:1], SUCCESSES[:2], (4, 4), 2)
    with pytest.raises(TypeError, match="bool"):
        build_targets(PIXELS, THETAS, SUCCESSES.astype(int), (4, 4), 2)
    with pytest.raises(ValueError, match="outside"):
        build_targets(PIXELS + 2.0, THETAS, SUCCESSES, (4, 4), 2)
    with pytest.raises(ValueError, match="non-finite"):
        build_targets(PIXELS, np.array([0.0, np.nan, 0.0, 0.0]), SUCCESSES, (4, 4), 2)
    with pytest.raises(ValueError, match=">= 0"):
        LossWeights(lambda_position=-1.0)


def test_binned_targets_count_each_trial_in_its_cell_and_angle_bin():
    # two bins: [-pi/2, 0) and [0, pi/2) modulo pi; theta 2.0 is the grasp -1.14, in bin 0
    t = build_targets(PIXELS, THETAS, SUCCESSES, (4, 4), 2, angle_bins=2)
    torch.testing.assert_close(t.bin_success, torch.tensor([[[0.0, 1.0], [0.0, 0.0]], [[0.0, 0.0], [1.0, 0.0]]]))
    torch.testing.assert_close(t.bin_failure, torch.tensor([[[0.0, 0.0], [0.0, 1.0]], [[0.0, 0.0], [1.0, 0.0]]]))
    # the per-cell targets are those of the unbinned grid
    for field in ("confidence", "labelled", "xy", "n_success"):
        torch.testing.assert_close(getattr(t, field), getattr(tiny_targets(), field))
    assert tiny_targets().bin_success.shape == (2, 2, 0)


@pytest.mark.parametrize("kind", ["squared", "bce"])
def test_binned_loss_equals_the_hand_computed_value(kind):
    weights = LossWeights(lambda_position=2.0, lambda_confidence=3.0, empty_cell_weight=0.25, confidence_loss=kind)
    c = torch.tensor([[[0.2, 0.9], [0.6, 0.3]], [[0.1, 0.4], [0.7, 0.8]]])
    xy = torch.tensor([[[0.4, 0.7], [0.1, 0.2]], [[0.5, 0.5], [0.2, 0.9]]])
    grid = torch.cat([xy, c], dim=-1)[None]
    targets = stack_targets([build_targets(PIXELS, THETAS, SUCCESSES, (4, 4), 2, angle_bins=2)])
    terms = grasp_loss(grid, targets, "cos_sin", weights, angle_bins=2)
    if kind == "squared":  # slots with trials: (0,0,1) rate 1, (0,1,1) rate 0, (1,1,0) rate 1/2; cell (1,0) empty
        confidence = (0.9 - 1) ** 2 + 0.3**2 + (0.7 - 0.5) ** 2 + 0.25 * (0.1**2 + 0.4**2)
    else:
        confidence = (
            -math.log(0.9)
            - math.log(1 - 0.3)
            - math.log(0.7)
            - math.log(1 - 0.7)
            - 0.25 * (math.log(1 - 0.1) + math.log(1 - 0.4))
        )
    position = 2.0 * ((0.4 - 0.5) ** 2 + (0.7 - 0.5) ** 2 + (0.2 - 0.25) ** 2 + (0.9 - 0.75) ** 2)
    assert terms["confidence"].item() == pytest.approx(3.0 * confidence, rel=1e-5)
    assert terms["position"].item() == pytest.approx(position, rel=1e-5)
    assert terms["orientation"].item() == 0.0
    assert terms["task"].item() == pytest.approx(3.0 * confidence + position, rel=1e-5)
    with pytest.raises(ValueError, match="angle bins"):
        grasp_loss(grid, stack_targets([tiny_targets()]), "cos_sin", weights, angle_bins=2)
    with pytest.raises(ValueError, match="confidence_loss"):
        LossWeights(confidence_loss="hinge")
