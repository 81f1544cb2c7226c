"""Training modes, metrics, logging, task sequences, checkpoints and the training script."""

from __future__ import annotations

import csv
import dataclasses
import itertools
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
import yaml

from grasp_env.errors import UserError
from learners.continual.ewc import OnlineEWC
from learners.model.checkpoint import load_checkpoint
from learners.model.data import GraspSceneDataset
from learners.model.loss import build_targets, stack_targets
from learners.model.network import GraspNet, GraspNetConfig
from learners.synthetic import SyntheticObject, synthetic_scenes, write_synthetic_dataset
from learners.training.numerics import TrainingDivergedError
from learners.training.sequence_config import EWCConfig, SequenceConfig, TrainConfig
from learners.training.train import (
    LOG_FIELDS,
    confidence_metrics,
    evaluate,
    load_training_state,
    roc_auc,
    run_sequence,
    train_task,
)

REPO = Path(__file__).resolve().parents[1]
CONFIG = GraspNetConfig(image_size=(32, 32), grid_size=4, channels=(8, 16, 16), fcc_hidden=(32,))
BAR = SyntheticObject("bar", (220, 60, 60))
BLOCK = SyntheticObject("block", (60, 60, 220), length=0.3, width=0.3, grasp_axis="any")
QUIET = dict(progress=False, tensorboard=False)


def dataset(obj: SyntheticObject, n: int, seed: int) -> GraspSceneDataset:
    return GraspSceneDataset([s.sample for s in synthetic_scenes(obj, n, 32, 10, seed=seed)], CONFIG)


def state_copy(module: torch.nn.Module) -> dict[str, torch.Tensor]:
    return {k: v.detach().clone() for k, v in module.state_dict().items()}


@pytest.fixture(scope="module")
def stores(tmp_path_factory):
    folder = tmp_path_factory.mktemp("stores")
    for i, obj in enumerate((BAR, BLOCK)):
        write_synthetic_dataset(
            folder / f"{obj.name}.h5", [obj], num_scenes=10, image_size=32, trials_per_scene=8, seed=i
        )
    return folder


def sequence_dict(stores: Path, output: Path, **train) -> dict:
    return {
        "name": "tiny",
        "output_dir": str(output),
        "model": CONFIG.to_dict(),
        "train": {"epochs": 2, "seed": 3, "num_threads": 2, **QUIET, **train},
        "ewc": {"lambda_reg": 50.0, "gamma": 0.9},
        "data": {"pattern": str(stores / "{object}.h5"), "val_fraction": 0.2},
        "tasks": [
            {"name": "base", "mode": "baseline", "objects": ["bar"], "epochs": 2},
            {"name": "block", "mode": "continual", "objects": ["block"], "epochs": 2},
        ],
    }


@pytest.mark.slow
def test_a_short_training_run_lowers_the_loss():
    torch.manual_seed(0)
    data = dataset(BAR, 40, seed=1)
    model = GraspNet(CONFIG)
    settings = TrainConfig(epochs=5, **QUIET)
    before = evaluate(model, data, settings.loss_weights)["task"]
    history = train_task(model, data, data, "baseline", settings)
    after = evaluate(model, data, settings.loss_weights)["task"]
    assert after < 0.6 * before, (before, after)
    assert len(history) == 5 and history[-1]["val_task"] == pytest.approx(after, rel=1e-5)
    assert history[-1]["train_task"] < history[0]["train_task"]


def test_transfer_keeps_the_cnn_bit_identical_and_trains_the_head():
    torch.manual_seed(0)
    model = GraspNet(CONFIG)
    data = dataset(BAR, 12, seed=1)
    train_task(model, data, None, "baseline", TrainConfig(epochs=1, **QUIET))
    backbone, head = state_copy(model.backbone), state_copy(model.head)
    for mode, ewc in (("transfer", None), ("continual", OnlineEWC(10.0))):
        train_task(model, dataset(BLOCK, 12, seed=2), None, mode, TrainConfig(epochs=2, **QUIET), ewc=ewc)
        after = model.backbone.state_dict()
        assert set(after) == set(backbone)
        for key in backbone:  # weights, BatchNorm running mean/var and num_batches_tracked
            assert torch.equal(after[key], backbone[key]), key
        assert all(not p.requires_grad for p in model.backbone.parameters())
        assert not model.backbone.training and model.head.training
        assert any(not torch.equal(v, head[k]) for k, v in model.head.state_dict().items())
    # baseline training moves the CNN, BatchNorm statistics included
    train_task(model, data, None, "baseline", TrainConfig(epochs=1, **QUIET))
    assert not torch.equal(model.backbone[1].running_mean, backbone["1.running_mean"])
    assert not torch.equal(model.backbone[0].weight, backbone["0.weight"])


def test_modes_and_ewc_go_together():
    model, data = GraspNet(CONFIG), dataset(BAR, 4, seed=1)
    with pytest.raises(ValueError, match="continual mode needs"):
        train_task(model, data, None, "continual", TrainConfig(epochs=1, **QUIET))
    with pytest.raises(ValueError, match="only used in continual mode"):
        train_task(model, data, None, "transfer", TrainConfig(epochs=1, **QUIET), ewc=OnlineEWC())
    with pytest.raises(
        ValueError, match=r"mode: expected one of \['baseline', 'transfer', 'continual'\], got 'finetune'"
    ):
        train_task(model, data, None, "finetune", TrainConfig(epochs=1, **QUIET))


def brute_force_auc(scores, labels):
    pos = [s for s, label in zip(scores, labels) if label]
    neg = [s for s, label in zip(scores, labels) if not label]
    wins = sum(1.0 if p > n else 0.5 if p == n else 0.0 for p, n in itertools.product(pos, neg))
    return wins / (len(pos) * len(neg))


def test_roc_auc_matches_pair_counting_with_ties_and_weights():
    rng = np.random.default_rng(0)
    scores = rng.integers(0, 6, size=60) / 5.0  # many ties
    labels = rng.random(60) < 0.4
    assert roc_auc(scores, labels) == pytest.approx(brute_force_auc(scores, labels))
    weights = rng.integers(0, 4, size=60)
    repeated = np.repeat(np.arange(60), weights)
    assert roc_auc(scores, labels, weights) == pytest.approx(brute_force_auc(scores[repeated], labels[repeated]))
    assert roc_auc([0.1, 0.9], [False, True]) == 1.0 and roc_auc([0.9, 0.1], [False, True]) == 0.0
    assert np.isnan(roc_auc([0.2, 0.3], [True, True]))


def test_confidence_metrics_score_each_labelled_trial_by_its_cell():
    # cell (0, 0): 2 successes, 1 failure; cell (1, 1): 1 failure; cell (0, 1) empty, ignored
    targets = stack_targets(
        [
            build_targets(
                np.array([[0.5, 0.5], [1.0, 1.5], [1.5, 0.2], [3.0, 3.0]]),
                np.zeros(4),
                np.array([True, True, False, False]),
                (4, 4),
                2,
            )
        ]
    )
    confidence = torch.tensor([[[0.7, 0.9], [0.1, 0.2]]])
    parts = confidence_metrics(confidence, targets)
    keep = parts["weights"] > 0
    got = sorted(zip(parts["scores"][keep].round(6), parts["labels"][keep], parts["weights"][keep]))
    assert got == [(0.2, 0.0, 1.0), (0.7, 0.0, 1.0), (0.7, 1.0, 2.0)]


def test_run_sequence_writes_logs_and_checkpoints_and_continues_from_one(stores, tmp_path):
    checkpoint = run_sequence(sequence_dict(stores, tmp_path / "run"))
    assert checkpoint == tmp_path / "run" / "checkpoint.pt"
    state = load_checkpoint(checkpoint)
    assert [h.name for h in state.history] == ["base", "block"]
    assert [h.mode for h in state.history] == ["baseline", "continual"]
    assert state.history[1].objects == ("block",) and state.history[1].train_scenes == 8
    assert state.ewc.num_tasks == 2 and set(state.ewc.fisher) == set(state.ewc.anchor)
    assert all(k.startswith("head.") for k in state.ewc.fisher)
    assert sorted(p.name for p in (tmp_path / "run" / "tasks").iterdir()) == ["01_base.pt", "02_block.pt"]
    with open(tmp_path / "run" / "metrics.csv") as f:
        rows = list(csv.DictReader(f))
    assert [r["task"] for r in rows] == ["base", "base", "block", "block"]
    assert list(rows[0]) == LOG_FIELDS
    for row in rows:
        for key in (
            "train_position",
            "train_orientation",
            "train_confidence",
            "ewc_penalty",
            "val_task",
            "val_accuracy",
        ):
            assert np.isfinite(float(row[key])), key
    assert float(rows[0]["ewc_penalty"]) == 0.0 and float(rows[3]["ewc_penalty"]) > 0.0
    saved = SequenceConfig.from_yaml(tmp_path / "run" / "config.yaml")
    assert saved.model == CONFIG and saved.ewc.lambda_reg == 50.0

    # teach a third task from the checkpoint, with only that task's data
    model, _ewc, _history, _ = load_training_state(checkpoint)
    more = sequence_dict(stores, tmp_path / "more")
    more.update(
        model=None,
        init_checkpoint=str(checkpoint),
        tasks=[{"name": "bar_again", "mode": "continual", "objects": ["bar"], "epochs": 1}],
    )
    second = load_checkpoint(run_sequence(more))
    assert [h.name for h in second.history] == ["base", "block", "bar_again"]
    assert repr(second.history[:2]) == repr(state.history)  # the checkpoint's own records, continued unchanged
    assert second.ewc.num_tasks == 3
    for key, value in model.backbone.state_dict().items():
        assert torch.equal(second.model_state[f"backbone.{key}"], value)

    # a mismatched architecture is refused with the offending keys
    mismatched = dict(more, model={**CONFIG.to_dict(), "fcc_hidden": [16]}, output_dir=str(tmp_path / "bad"))
    with pytest.raises(ValueError, match=r"shape mismatches \[head\.1\.weight"):
        run_sequence(mismatched)


@pytest.mark.slow
def test_a_training_that_diverges_stops_naming_task_and_epoch_and_saves_nothing_of_it(stores, tmp_path):
    # lr=1e12 turned every weight into NaN; the run ended with status 0 and saved them, and so did a continuation.
    diverging = sequence_dict(stores, tmp_path / "run", lr=1.0e12)
    diverging["tasks"][0]["epochs"] = 0  # the first task saves the initial weights; the second diverges
    with pytest.raises(TrainingDivergedError) as caught:
        run_sequence(diverging)
    assert isinstance(caught.value, UserError)
    assert re.fullmatch(
        r"task 'block', epoch 1: the training diverged \(the loss of batch \d of \d was nan\) with train.lr=1e\+12; "
        rf"{re.escape(str(tmp_path / 'run' / 'checkpoint.pt'))}, of the tasks before it, is kept; train again with a "
        r"lower train.lr \(e.g. --set train.lr=0.001\)",
        str(caught.value),
    ), caught.value
    kept = load_checkpoint(tmp_path / "run" / "checkpoint.pt")  # finite: loading refuses NaN weights
    assert [h.name for h in kept.history] == ["base"]
    assert sorted(p.name for p in (tmp_path / "run" / "tasks").iterdir()) == ["01_base.pt"]
    # Continuing from the good checkpoint with the same lr: nothing is written as its continuation.
    before = (tmp_path / "run" / "checkpoint.pt").read_bytes()
    more = dict(diverging, model=None, init_checkpoint=str(tmp_path / "run" / "checkpoint.pt"))
    more.update(
        output_dir=str(tmp_path / "more"),
        tasks=[{"name": "bar_again", "mode": "continual", "objects": ["bar"], "epochs": 1}],
    )
    with pytest.raises(TrainingDivergedError, match=r"^task 'bar_again', epoch 1: .*; no checkpoint was written in"):
        run_sequence(more)
    assert not (tmp_path / "more" / "checkpoint.pt").exists() and not (tmp_path / "more" / "tasks").exists()
    assert (tmp_path / "run" / "checkpoint.pt").read_bytes() == before


def test_runs_are_repeatable_with_a_seed(stores, tmp_path):
    first = load_checkpoint(run_sequence(sequence_dict(stores, tmp_path / "a")))
    second = load_checkpoint(run_sequence(sequence_dict(stores, tmp_path / "b")))
    for key, value in first.model_state.items():
        assert torch.equal(value, second.model_state[key]), key


def test_config_files_parse_and_unknown_keys_are_rejected(stores, tmp_path):
    # configs/reproduce/ holds the experiment presets of scripts/reproduce.py (tests/test_reproduce.py).
    paths = sorted((REPO / "configs" / "sequence").glob("*.yaml"))
    assert len(paths) == 5
    for path in paths:
        config = SequenceConfig.from_yaml(path)
        assert config.tasks, path
        if config.init_checkpoint:  # a sequence continued from a trained network: its architecture, tasks continual
            assert config.model is None and all(t.mode == "continual" for t in config.tasks), path
        else:
            assert config.model is not None and config.tasks[0].mode == "baseline", path
            assert all(t.mode == "continual" for t in config.tasks[1:]), path
    bad = sequence_dict(stores, tmp_path / "x")
    bad["train"]["learning_rate"] = 0.1
    with pytest.raises(ValueError, match=r"unknown keys \['learning_rate'\] in train"):
        SequenceConfig.from_dict(bad)
    bad = sequence_dict(stores, tmp_path / "x")
    bad["tasks"][0]["mode"] = "joint"
    with pytest.raises(ValueError, match=r"task '\w+' mode: expected one of \[.*\], got 'joint'"):
        SequenceConfig.from_dict(bad)


@pytest.mark.slow
def test_training_script_single_tasks_from_the_command_line(stores, tmp_path):
    config = tmp_path / "tiny.yaml"
    tiny = sequence_dict(stores, tmp_path / "cli_base")
    tiny["tasks"] = tiny["tasks"][:1]
    config.write_text(yaml.safe_dump(tiny))
    run = lambda *args: subprocess.run(
        [sys.executable, str(REPO / "scripts" / "train.py"), *args, "--no-progress"],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=tmp_path,
    )
    result = run("--config", str(config))
    assert result.returncode == 0, result.stderr
    base = tmp_path / "cli_base" / "checkpoint.pt"
    result = run(
        "--mode",
        "continual",
        "--init-checkpoint",
        str(base),
        "--data",
        str(stores / "block.h5"),
        "--epochs",
        "1",
        "--name",
        "block",
        "--output-dir",
        str(tmp_path / "cli_block"),
    )
    assert result.returncode == 0, result.stderr
    assert "block" in result.stdout and "checkpoint:" in result.stdout
    state = load_checkpoint(tmp_path / "cli_block" / "checkpoint.pt")
    assert [h.name for h in state.history] == ["base", "block"]
    assert state.ewc.lambda_reg == 50.0  # carried over from the first run
    result = run("--mode", "baseline")
    assert result.returncode != 0 and "--mode needs --data" in result.stderr


@pytest.mark.slow
def test_training_script_refuses_to_replace_a_run_and_takes_the_image_size_of_its_data(stores, tmp_path):
    run = lambda *args: subprocess.run(
        [
            sys.executable,
            str(REPO / "scripts" / "train.py"),
            "--mode",
            "baseline",
            "--data",
            str(stores / "bar.h5"),
            "--epochs",
            "1",
            "--no-progress",
            "--set",
            "model.channels=[8, 16]",
            *args,
        ],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=tmp_path,
    )
    # No image size given: the model's is the data's (32 px here; the default, 128, would not fit them).
    result = run("--output-dir", "first")
    assert result.returncode == 0, result.stderr
    checkpoint = tmp_path / "first" / "checkpoint.pt"
    assert load_checkpoint(checkpoint).model_config.image_size == (32, 32)
    # a conv head whose grid fits only the data's size (8 x 8 cells at 32 px; 32 x 32 at the default 128)
    result = run("--output-dir", "conv", "--set", "model.head=conv", "--set", "model.grid_size=8")
    assert result.returncode == 0, result.stderr
    assert load_checkpoint(tmp_path / "conv" / "checkpoint.pt").model_config.image_size == (32, 32)
    before = checkpoint.read_bytes()
    result = run("--output-dir", "first", "--set", "train.seed=5")
    assert result.returncode == 2 and result.stderr.startswith(
        "error: output folder first already holds a training run"
    ), result.stderr
    assert "--overwrite" in result.stderr and "Traceback" not in result.stderr
    assert checkpoint.read_bytes() == before  # nothing written, nothing lost
    result = run("--output-dir", "first", "--set", "train.seed=5", "--overwrite")
    assert result.returncode == 0, result.stderr
    assert checkpoint.read_bytes() != before


def test_a_task_from_a_checkpoint_takes_its_own_settings_unless_given(stores, tmp_path):
    from grasp_env.config import load_config
    from learners.training.sequence_config import single_task_values

    values = sequence_dict(stores, tmp_path / "run")
    values["data"]["augment"] = "dihedral"
    checkpoint = run_sequence(values)
    inherited = load_config(
        SequenceConfig,
        None,
        [("data.paths", [str(stores / "bar.h5")])],
        values=single_task_values("continual", "more", ["bar"], None, checkpoint),
    )
    assert inherited.data.augment == "dihedral" and inherited.data.val_fraction == 0.2
    assert inherited.data.pattern is None and inherited.data.paths == [str(stores / "bar.h5")]  # its own files
    assert inherited.ewc == EWCConfig(50.0, 0.9) and inherited.train.seed == 3 and inherited.model is None
    assert inherited.tasks[0].epochs == 2  # the checkpoint's last continual task's
    given = load_config(
        SequenceConfig,
        None,
        [("data.augment", "rotations"), ("ewc.lambda_reg", 0.0)],
        values=single_task_values("continual", "more", ["bar"], 4, checkpoint),
    )
    assert given.data.augment == "rotations" and given.ewc.lambda_reg == 0.0 and given.tasks[0].epochs == 4

    # a checkpoint written before the data settings were recorded: their defaults, and a warning naming them
    state = load_checkpoint(checkpoint)
    old = dataclasses.replace(state, train_config={k: v for k, v in state.train_config.items() if k != "data"})
    old.save(tmp_path / "old.pt")
    with pytest.warns(UserWarning, match=r"does not record \['data.augment', 'data.val_fraction'\]"):
        values_old = single_task_values("continual", "more", ["bar"], None, tmp_path / "old.pt")
    assert load_config(SequenceConfig, None, values=values_old).data.augment is False


def test_a_user_objects_task_is_the_same_however_its_path_is_spelled(tmp_path, monkeypatch):
    import shutil

    from grasp_env.objects import object_key
    from grasp_env.sim.world import asset_path

    shutil.copy(asset_path("example_block.obj"), tmp_path / "block.obj")
    monkeypatch.chdir(tmp_path)
    key = object_key("block.obj")
    stored = SyntheticObject(key, (60, 60, 220), length=0.3, width=0.3, grasp_axis="any")  # stored by its key
    write_synthetic_dataset(tmp_path / "both.h5", [stored, BAR], num_scenes=6, image_size=32, trials_per_scene=8)
    runs = {}
    for spelling in ("block.obj", str(tmp_path / "block.obj"), "./block.obj"):
        values = sequence_dict(tmp_path, tmp_path / f"run{len(runs)}")
        values.update(
            data={"paths": [str(tmp_path / "both.h5")], "val_fraction": 0.2},
            tasks=[{"name": "block", "mode": "baseline", "objects": [spelling], "epochs": 1}],
        )
        runs[spelling] = load_checkpoint(run_sequence(values))
    for state in runs.values():
        assert state.history[0].objects == (key,) and state.history[0].train_scenes == 5
        for name, value in state.model_state.items():  # the same scenes, split and seed: the same weights
            assert torch.equal(value, runs["block.obj"].model_state[name]), name
