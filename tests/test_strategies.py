"""Continual strategies: each penalty against its paper's formula on a tiny model (hand-computed values), each
mechanism switched off shown to matter, the config's strategy selection, and today's EWC/replay numbers pinned."""

from __future__ import annotations

import copy
import csv
import math
from pathlib import Path
from typing import Any

import pytest
import torch
from torch import nn

import learners.training.train as training
from grasp_env.config import ConfigError
from learners.continual.ewc import EWC
from learners.continual.lwf import LwF
from learners.continual.mas import MAS, output_sensitivity
from learners.continual.packnet import PackNet
from learners.continual.si import SI
from learners.continual.strategies import STRATEGIES, build_strategy
from learners.continual.strategy import Naive, TaskContext
from learners.model.checkpoint import load_checkpoint
from learners.model.data import GraspSceneDataset
from learners.model.network import GraspNet, GraspNetConfig
from learners.synthetic import SyntheticObject, synthetic_scenes, write_synthetic_dataset
from learners.training.sequence_config import SequenceConfig, TrainConfig
from learners.training.train import evaluate, run_sequence, train_task

CONFIG = GraspNetConfig(image_size=(32, 32), grid_size=4, channels=(8, 16, 16), fcc_hidden=(24,))
BAR = SyntheticObject("bar", (220, 60, 60), length=0.55, width=0.2, grasp_axis="short")
BLOCK = SyntheticObject("block", (60, 60, 220), length=0.3, width=0.3, grasp_axis="any")
STICK = SyntheticObject("stick", (60, 200, 60), length=0.45, width=0.25, grasp_axis="short")


class Tiny(nn.Module):
    """``head``: a linear map without bias, the only parameters."""

    def __init__(self, weight: list[float]) -> None:
        super().__init__()
        self.head = nn.Linear(len(weight), 1, bias=False)
        with torch.no_grad():
            self.head.weight.copy_(torch.tensor([weight]))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.head(x)


def tiny(weight: list[float]) -> Any:
    """A :class:`Tiny` typed loosely: strategies take any module with ``head.`` parameters."""
    return Tiny(weight)


def context(model: nn.Module, index: int = 1, mode: str = "continual", batches=()) -> TaskContext:
    return TaskContext(model, mode, index, [], False, lambda g, t: g.sum(), lambda: batches)  # type: ignore[arg-type]


def set_weight(model: Any, values: list[float]) -> None:
    with torch.no_grad():
        model.head.weight.copy_(torch.tensor([values]))


# --------------------------------------------------------------------------------------------
# The formulas, by hand
# --------------------------------------------------------------------------------------------


def test_offline_ewc_sums_one_quadratic_per_task():
    model = tiny([1.0, 2.0])
    ewc = EWC(lambda_reg=3.0, online=False)
    ewc.tasks = [
        ({"head.weight": torch.tensor([[1.0, 0.5]])}, {"head.weight": torch.tensor([[0.0, 2.0]])}),
        ({"head.weight": torch.tensor([[2.0, 4.0]])}, {"head.weight": torch.tensor([[1.0, 1.0]])}),
    ]
    ewc.before_task(context(model))
    # 3 * ((1 * 1^2 + 0.5 * 0^2) + (2 * 0^2 + 4 * 1^2)) = 15
    assert ewc.penalty(model, torch.zeros(1), torch.zeros(1)).item() == pytest.approx(15.0)
    ewc.before_task(context(model, mode="baseline"))
    assert ewc.penalty(model, torch.zeros(1), torch.zeros(1)).item() == 0.0  # only in continual tasks


def si_task(si: SI, model: Any, accumulate: bool = True) -> None:
    """One task of two optimiser steps on w (1 -> 0.5 -> 0.25) with gradients 2 then 1."""
    si.before_task(context(model))
    for grad, value in ((2.0, 0.5), (1.0, 0.25)):
        model.head.weight.grad = torch.tensor([[grad]])
        si.after_backward(model)
        set_weight(model, [value])
        if accumulate:
            si.after_step(model)
    si.after_task(context(model))


def test_si_importance_is_the_path_integral_over_the_squared_change_plus_xi():
    model, si = tiny([1.0]), SI(c=2.0, xi=0.1)
    si_task(si, model)
    # w = -(2 * -0.5) - (1 * -0.25) = 1.25; Delta = -0.75: Omega = 1.25 / (0.5625 + 0.1)
    omega = 1.25 / (0.75**2 + 0.1)
    assert si.importance["head.weight"].item() == pytest.approx(omega)
    set_weight(model, [1.25])
    si.before_task(context(model))
    assert si.penalty(model, torch.zeros(1), torch.zeros(1)).item() == pytest.approx(2.0 * omega * 1.0**2)


def test_si_without_its_accumulation_has_no_importance_and_no_penalty():
    model, si = tiny([1.0]), SI(c=2.0, xi=0.1)
    si_task(si, model, accumulate=False)
    assert si.importance["head.weight"].item() == 0.0
    set_weight(model, [1.25])
    si.before_task(context(model))
    assert si.penalty(model, torch.zeros(1), torch.zeros(1)).item() == 0.0


def test_si_takes_its_own_penalty_off_the_gradient():
    model, si = tiny([1.0]), SI(c=2.0, xi=0.1)
    si.importance, si.anchor = {"head.weight": torch.tensor([[3.0]])}, {"head.weight": torch.tensor([[0.5]])}
    si.before_task(context(model))
    model.head.weight.grad = torch.tensor([[10.0]])
    si.after_backward(model)
    assert si._grad["head.weight"].item() == pytest.approx(10.0 - 2 * 2.0 * 3.0 * 0.5)


def test_mas_importance_is_the_mean_absolute_gradient_of_the_squared_output_norm():
    model = tiny([1.0, -2.0])
    images = torch.tensor([[1.0, 1.0], [2.0, 0.5]])  # outputs -1 and 1: gradients 2 F x = (-2, -2) and (4, 1)
    batches: Any = [(images, None)]
    omega = output_sensitivity(model, batches)["head.weight"]
    torch.testing.assert_close(omega, torch.tensor([[3.0, 1.5]]))
    mas = MAS(lambda_reg=2.0, gamma=0.5)
    mas.after_task(context(model, batches=batches))
    mas.after_task(context(model, batches=batches))  # 0.5 * Omega + Omega
    torch.testing.assert_close(mas.importance["head.weight"], torch.tensor([[4.5, 2.25]]))
    set_weight(model, [2.0, 0.0])
    mas.before_task(context(model))
    # 2 * (4.5 * 1^2 + 2.25 * 2^2) = 27
    assert mas.penalty(model, images, torch.zeros(1)).item() == pytest.approx(27.0)


def test_mas_without_importance_has_no_penalty():
    model, mas = tiny([1.0, -2.0]), MAS(lambda_reg=2.0)
    mas.before_task(context(model))
    set_weight(model, [2.0, 0.0])
    assert mas.penalty(model, torch.ones(1, 2), torch.zeros(1)).item() == 0.0


def test_lwf_penalty_is_the_mean_squared_distance_to_the_network_before_the_task():
    model, lwf = tiny([1.0, -2.0]), LwF(lambda_distill=3.0)
    lwf.before_task(context(model))
    set_weight(model, [2.0, -2.0])
    images = torch.tensor([[1.0, 1.0], [2.0, 0.5]])  # teacher -1, 1; student 0, 3: squared 1, 4
    assert lwf.penalty(model, images, model(images)).item() == pytest.approx(3.0 * 2.5)
    lwf.before_task(context(model, index=0))  # a first task has no earlier network
    assert lwf.penalty(model, images, model(images)).item() == 0.0


def test_packnet_keeps_the_largest_free_weights_and_zeroes_the_rest():
    model, packnet = tiny([0.1, -3.0, 0.5, 2.0]), PackNet(keep_fraction=0.5)
    packnet.claim(model)
    assert packnet.owned["head.weight"].tolist() == [[False, True, False, True]]
    assert model.head.weight.tolist() == [[0.0, -3.0, 0.0, 2.0]]
    assert packnet.free_fraction() == 0.5


# --------------------------------------------------------------------------------------------
# Mechanisms on a synthetic sequence
# --------------------------------------------------------------------------------------------


#: A wider head than CONFIG's: bar then block forgets clearly with it (the held-out bar loss rises by ~0.09).
WIDE = GraspNetConfig(image_size=(32, 32), grid_size=4, channels=(8, 16, 16), fcc_hidden=(64,))


def synthetic(obj: SyntheticObject, n: int, seed: int) -> GraspSceneDataset:
    return GraspSceneDataset([s.sample for s in synthetic_scenes(obj, n, 32, 10, seed=seed)], WIDE)


def task_context(model: GraspNet, mode: str, index: int, data: GraspSceneDataset, config: TrainConfig, augment):
    return TaskContext.for_task(model, mode, index, data, config.loss_weights, config.fisher_batch_size, augment)


def run_tasks(strategy, tasks, epochs=(6, 6)) -> GraspNet:
    """``tasks`` (datasets) in order with ``strategy``'s hooks as run_sequence calls them: baseline, then continual."""
    torch.manual_seed(0)
    model = GraspNet(WIDE)
    for index, (data, task_epochs) in enumerate(zip(tasks, epochs)):
        mode = "baseline" if index == 0 else "continual"
        config = TrainConfig(epochs=task_epochs, batch_size=4, seed=index, progress=False, tensorboard=False)
        ctx = task_context(model, mode, index, data, config, False)
        strategy.before_task(ctx)
        train_task(model, data, None, mode, config, strategy=strategy)
        strategy.after_task(ctx)
    return model


@pytest.fixture(scope="module")
def bar_then_block():
    """Bar's and block's training scenes, bar's held-out scenes, and bar's held-out loss after its own task."""
    bar, block, bar_val = synthetic(BAR, 40, seed=1), synthetic(BLOCK, 40, seed=2), synthetic(BAR, 30, seed=3)
    learned = evaluate(run_tasks(Naive(), [bar], epochs=(6,)), bar_val, TrainConfig().loss_weights)["task"]
    return bar, block, bar_val, learned


def forgetting(strategy, bar_then_block) -> float:
    """The rise of bar's held-out loss over the block task."""
    bar, block, bar_val, learned = bar_then_block
    model = run_tasks(strategy, [bar, block])
    return evaluate(model, bar_val, TrainConfig().loss_weights)["task"] - learned


@pytest.mark.slow
def test_lwf_forgets_less_than_without_its_distillation(bar_then_block):
    without = forgetting(LwF(lambda_distill=0.0), bar_then_block)
    assert without > 0.05  # the sequence does forget
    assert forgetting(LwF(lambda_distill=20.0), bar_then_block) < without - 0.05


def test_packnet_leaves_the_old_tasks_weights_bit_identical(bar_then_block):
    bar, block, _, _ = bar_then_block
    packnet = PackNet(keep_fraction=0.5)
    model = run_tasks(packnet, [bar], epochs=(2,))
    before = {n: p.detach().clone() for n, p in model.head.named_parameters()}
    config = TrainConfig(epochs=2, batch_size=4, progress=False, tensorboard=False)
    ctx = task_context(model, "continual", 1, block, config, False)
    packnet.before_task(ctx)
    train_task(model, block, None, "continual", config, strategy=packnet)
    for name, p in model.head.named_parameters():
        owned = packnet.owned[f"head.{name}"]
        assert torch.equal(p[owned], before[name][owned])
        assert not torch.equal(p[~owned], before[name][~owned])  # the free weights did train
    packnet.after_task(ctx)
    assert packnet.free_fraction() == pytest.approx(0.25, abs=0.01)


@pytest.mark.slow
@pytest.mark.parametrize("strategy", [SI(c=50.0), MAS(lambda_reg=50.0), EWC(1000.0, online=False)], ids=str)
def test_the_regularisers_forget_less_than_naive_fine_tuning(bar_then_block, strategy):
    naive = forgetting(Naive(), bar_then_block)
    assert forgetting(strategy, bar_then_block) < naive - 0.05


# --------------------------------------------------------------------------------------------
# The config and run_sequence
# --------------------------------------------------------------------------------------------


def test_every_strategy_is_built_from_its_name_and_bad_settings_are_refused():
    for name in STRATEGIES:
        assert build_strategy({"strategy": name}) is not None
    assert build_strategy({"strategy": "lwf", "lambda_distill": 2.0}).lambda_distill == 2.0  # type: ignore[attr-defined]
    with pytest.raises(ValueError, match="must be one of"):
        build_strategy({"strategy": "gem"})
    with pytest.raises(ValueError, match="takes \\['lambda_distill'\\], not \\['lambda_reg'\\]"):
        build_strategy({"strategy": "lwf", "lambda_reg": 1.0})
    task = [{"name": "a", "mode": "baseline"}]
    with pytest.raises(ConfigError, match="not both"):
        SequenceConfig.from_dict({"tasks": task, "continual": {"strategy": "si"}, "ewc": {"lambda_reg": 5.0}})


def write_stores(folder: Path) -> None:
    for i, obj in enumerate((BAR, BLOCK, STICK)):
        write_synthetic_dataset(
            folder / f"{obj.name}.h5", [obj], num_scenes=6, image_size=32, trials_per_scene=6, seed=i
        )


def sequence(folder: Path, name: str, **sections) -> dict:
    return {
        "name": name,
        "output_dir": str(folder / name),
        "model": CONFIG.to_dict(),
        "train": {"epochs": 2, "batch_size": 2, "seed": 0, "progress": False, "tensorboard": False, "num_threads": 1},
        "data": {"pattern": str(folder / "{object}.h5"), "val_fraction": 0.0},
        "tasks": [
            {"name": "bar", "mode": "baseline", "objects": ["bar"]},
            {"name": "block", "mode": "continual", "objects": ["block"]},
            {"name": "stick", "mode": "continual", "objects": ["stick"]},
        ],
        **sections,
    }


def penalties(run: Path) -> list[float]:
    with open(run / "metrics.csv") as f:
        return [float(row["ewc_penalty"]) for row in csv.DictReader(f)]


def test_the_ewc_and_replay_sections_give_the_numbers_of_the_loop_before_strategies(tmp_path):
    """Online EWC with replay, from the older sections: the values the training loop gave before it called
    strategies (the same sequence and seeds)."""
    write_stores(tmp_path)
    config = sequence(
        tmp_path,
        "legacy",
        ewc={"lambda_reg": 1000.0, "gamma": 0.9},
        replay={"buffer_size": 4, "per_batch": 1, "seed": 3},
    )
    state = load_checkpoint(run_sequence(config))
    pinned = [0.0, 0.0, 0.002588804578408599, 0.005944251082837582, 0.0034633620331684747, 0.010296644642949104]
    assert penalties(tmp_path / "legacy") == pytest.approx(pinned, rel=1e-4)
    fisher = {n: float(f.sum()) for n, f in state.ewc.fisher.items()}  # type: ignore[union-attr]
    expected = {"head.1.weight": 4.953399, "head.1.bias": 2.710651, "head.3.weight": 1.183541, "head.3.bias": 16.99785}
    assert fisher == pytest.approx(expected, rel=1e-4)
    assert [r.replayed_scenes for r in state.history] == [None, {"bar": 4}, {"bar": 3, "block": 1}]
    config = sequence(tmp_path, "naive", continual={"strategy": "naive"})
    state = load_checkpoint(run_sequence(config))
    assert state.ewc is None and set(penalties(tmp_path / "naive")) == {0.0}
    assert SequenceConfig.from_yaml(tmp_path / "naive" / "config.yaml").continual == {"strategy": "naive"}


@pytest.mark.parametrize("name", ["ewc_offline", "si", "mas", "lwf", "packnet", "replay_ewc"])
def test_each_strategy_runs_a_sequence_and_penalises_only_continual_tasks(tmp_path, name):
    write_stores(tmp_path)
    run_sequence(sequence(tmp_path, name, continual={"strategy": name}))
    values = penalties(tmp_path / name)
    assert values[:2] == [0.0, 0.0] and all(math.isfinite(v) for v in values)
    if name != "packnet":
        assert any(v > 0 for v in values[2:])


def test_copying_a_strategy_is_not_needed_between_runs():
    """Each run builds its own strategy object from the config."""
    config = SequenceConfig.from_dict({"tasks": [{"name": "a", "mode": "baseline"}], "continual": {"strategy": "si"}})
    assert config.strategy() is not config.strategy()
    assert copy.deepcopy(config).continual == {"strategy": "si"}
    assert training.SequenceConfig is SequenceConfig
