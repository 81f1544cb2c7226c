"""Online EWC: the penalty, its gradient, the empirical Fisher, accumulation, and that it forgets less."""

from __future__ import annotations

import copy

import pytest
import torch

from learners.continual.ewc import OnlineEWC, empirical_fisher
from learners.model.checkpoint import load_checkpoint, save_checkpoint
from learners.model.data import GraspSceneDataset, make_loader
from learners.model.loss import LossWeights, grasp_loss
from learners.model.network import GraspNet, GraspNetConfig
from learners.synthetic import SyntheticObject, synthetic_scenes
from learners.training.sequence_config import TrainConfig
from learners.training.train import consolidate, evaluate, train_task

CONFIG = GraspNetConfig(image_size=(32, 32), grid_size=4, channels=(8, 16, 16), fcc_hidden=(24,))
RED_BAR = SyntheticObject("red_bar", (220, 60, 60), length=0.55, width=0.2, grasp_axis="short")
BLUE_BLOCK = SyntheticObject("blue_block", (60, 60, 220), length=0.35, width=0.3, grasp_axis="any")


def loss_fn(grid, targets):
    return grasp_loss(grid, targets, CONFIG.theta_encoding, LossWeights())["task"]


def dataset(obj: SyntheticObject, n: int, seed: int, config: GraspNetConfig = CONFIG) -> GraspSceneDataset:
    return GraspSceneDataset([s.sample for s in synthetic_scenes(obj, n, 32, 10, seed=seed)], config)


def trained_model(seed: int = 0) -> GraspNet:
    torch.manual_seed(seed)
    model = GraspNet(CONFIG)
    model.train()
    images = torch.stack([dataset(RED_BAR, 6, seed=5)[i][0] for i in range(6)])
    model(images)  # non-trivial BatchNorm statistics
    return model


def brute_force_fisher(model: GraspNet, data: GraspSceneDataset, gamma_prev=None):
    model.eval()
    params = {n: p for n, p in model.named_parameters() if n.startswith("head.")}
    sums = {n: torch.zeros_like(p) for n, p in params.items()}
    for i in range(len(data)):
        image, target = data[i]
        loss = loss_fn(model(image[None]), type(target)(*(t[None] for t in target)))
        grads = torch.autograd.grad(loss, list(params.values()))
        for n, g in zip(params, grads):
            sums[n] += g**2
    return {n: s / len(data) for n, s in sums.items()}


def test_fisher_is_the_mean_of_squared_per_image_gradients():
    model = trained_model()
    data = dataset(RED_BAR, 10, seed=1)
    fisher = empirical_fisher(model, make_loader(data, 4, shuffle=False), loss_fn)
    assert model.training  # the caller's mode is restored
    expected = brute_force_fisher(model, data)
    assert set(fisher) == set(expected) and all(n.startswith("head.") for n in fisher)
    for name in expected:
        torch.testing.assert_close(fisher[name], expected[name], rtol=1e-4, atol=1e-9)
    # and it is not the square of the mean gradient
    model.eval()
    mean_loss = sum(
        loss_fn(model(data[i][0][None]), type(data[i][1])(*(t[None] for t in data[i][1]))) for i in range(len(data))
    ) / len(data)
    mean_grad = torch.autograd.grad(mean_loss, model.head[-1].weight)[0]
    assert not torch.allclose(fisher["head.3.weight"], mean_grad**2, rtol=0.1)


def test_penalty_is_zero_at_the_anchor_positive_away_and_its_gradient_matches():
    model = trained_model()
    ewc = OnlineEWC(lambda_reg=7.0, gamma=1.0)
    assert ewc.penalty(model).item() == 0.0  # nothing consolidated yet
    ewc.consolidate(model, make_loader(dataset(RED_BAR, 8, seed=1), 4, shuffle=False), loss_fn)
    assert ewc.penalty(model).item() == 0.0
    with torch.no_grad():
        for p in model.parameters():
            p.add_(0.01 * torch.randn_like(p))
    penalty = ewc.penalty(model)
    assert penalty.item() > 0.0
    head = dict(model.head.named_parameters())
    grads = torch.autograd.grad(penalty, list(head.values()))
    for (name, p), g in zip(head.items(), grads):
        key = f"head.{name}"
        torch.testing.assert_close(g, 2 * 7.0 * ewc.fisher[key] * (p.detach() - ewc.anchor[key]))
    # the backbone is not regularised
    backbone_grads = torch.autograd.grad(ewc.penalty(model), list(model.backbone.parameters()), allow_unused=True)
    assert all(g is None for g in backbone_grads)


def test_online_accumulation_keeps_one_anchor_and_a_decayed_fisher_sum():
    model = trained_model()
    first, second = dataset(RED_BAR, 6, seed=1), dataset(BLUE_BLOCK, 6, seed=2)
    ewc = OnlineEWC(lambda_reg=1.0, gamma=0.5)
    ewc.consolidate(model, make_loader(first, 4, shuffle=False), loss_fn)
    f1 = brute_force_fisher(model, first)
    with torch.no_grad():
        model.head[-1].bias.add_(0.3)
    ewc.consolidate(model, make_loader(second, 4, shuffle=False), loss_fn)
    f2 = brute_force_fisher(model, second)
    assert ewc.num_tasks == 2
    for name in f1:
        torch.testing.assert_close(ewc.fisher[name], 0.5 * f1[name] + f2[name], rtol=1e-4, atol=1e-9)
    torch.testing.assert_close(ewc.anchor["head.3.bias"], model.head[-1].bias.detach())


def test_state_dict_round_trip_through_a_weights_only_file(tmp_path):
    model = trained_model()
    ewc = OnlineEWC(lambda_reg=3.0, gamma=0.9)
    ewc.consolidate(model, make_loader(dataset(RED_BAR, 4, seed=1), 4, shuffle=False), loss_fn)
    path = save_checkpoint(tmp_path / "model.pt", model, ewc_state=ewc.state_dict())
    restored = OnlineEWC.from_state_dict(load_checkpoint(path).ewc.to_dict())  # read with weights_only=True
    assert (restored.lambda_reg, restored.gamma, restored.num_tasks) == (3.0, 0.9, 1)
    with torch.no_grad():
        model.head[1].weight.mul_(1.1)
    assert restored.penalty(model).item() == pytest.approx(ewc.penalty(model).item(), rel=1e-6)
    other = GraspNet(GraspNetConfig(image_size=(32, 32), grid_size=4, channels=(8, 16, 16), fcc_hidden=(12,)))
    with pytest.raises(ValueError, match="shape mismatches"):
        restored.penalty(other)
    with pytest.raises(ValueError, match="lambda_reg"):
        OnlineEWC(lambda_reg=-1.0)
    with pytest.raises(ValueError, match="gamma"):
        OnlineEWC(gamma=1.5)


@pytest.mark.slow
def test_ewc_forgets_less_than_naive_fine_tuning():
    """Task A (red bars, grasp across the short side), then task B (blue blocks, any angle) with the
    CNN frozen. Forgetting = increase of A's held-out loss after B. EWC must forget under half as much
    as naive fine-tuning (lambda_reg = 0), which itself must forget clearly."""
    torch.set_num_threads(2)
    config = GraspNetConfig(image_size=(32, 32), grid_size=4, channels=(8, 16, 16), fcc_hidden=(64,))
    scenes_a = synthetic_scenes(RED_BAR, 140, 32, 10, seed=10)
    train_a = GraspSceneDataset([s.sample for s in scenes_a[:100]], config)
    val_a = GraspSceneDataset([s.sample for s in scenes_a[100:]], config)
    train_b = dataset(BLUE_BLOCK, 100, seed=20, config=config)
    settings = TrainConfig(epochs=6, progress=False, seed=0)
    torch.manual_seed(0)
    model = GraspNet(config)
    train_task(model, train_a, None, "baseline", settings)
    before = evaluate(model, val_a, settings.loss_weights)["task"]
    forgetting = {}
    for lambda_reg in (0.0, 1000.0):
        learner = copy.deepcopy(model)
        ewc = OnlineEWC(lambda_reg=lambda_reg)
        consolidate(ewc, learner, train_a, settings)
        train_task(learner, train_b, None, "continual", settings, ewc=ewc)
        forgetting[lambda_reg] = evaluate(learner, val_a, settings.loss_weights)["task"] - before
    assert forgetting[0.0] > 0.3, forgetting
    assert forgetting[1000.0] < 0.5 * forgetting[0.0], forgetting
