"""learners.model.checkpoint: the typed checkpoint and task record, their stored form, and what loading refuses."""

from __future__ import annotations

import ast
import dataclasses
import math
from pathlib import Path

import pytest
import torch

from grasp_env.errors import UserError
from learners.continual.ewc import OnlineEWC
from learners.model.checkpoint import (
    CHECKPOINT_FORMAT,
    CHECKPOINT_VERSION,
    Checkpoint,
    CheckpointError,
    EWCState,
    NonFiniteWeightsError,
    TaskRecord,
    load_checkpoint,
    load_model,
    save_checkpoint,
    trained_datasets,
    trained_objects,
)
from learners.model.network import GraspNet, GraspNetConfig
from learners.training.policy import NetworkPolicy
from learners.training.teach import checkpoint_robot, recorded_env_kwargs
from learners.training.train import history_table

REPO = Path(__file__).resolve().parents[1]
CONFIG = GraspNetConfig(image_size=(32, 32), grid_size=4, channels=(8, 16, 16), fcc_hidden=(32,))

#: A history entry as run_sequence writes it today (a continual task with replay).
RECORD = {
    "task": "block",
    "mode": "continual",
    "objects": ["block"],
    "datasets": ["runs/data/block.h5"],
    "env_kwargs": [{"objects": ["block"], "robot": "gripper", "image_size": 32, "renderer": "tiny"}],
    "epochs": 2,
    "train_scenes": 8,
    "val_scenes": 2,
    "train_trials": 64,
    "seconds": 1.25,
    "final": {
        "task": "block",
        "mode": "continual",
        "epoch": 2,
        "val_task": 0.5,
        "val_accuracy": 0.75,
        "val_auc": float("nan"),
    },
    "replayed_scenes": {"bar": 4},
}
#: A history entry as a version before env arguments and replay were recorded wrote it.
OLD_RECORD = {
    "task": "base",
    "mode": "baseline",
    "objects": ["bar", "box"],
    "datasets": ["gone/bar.h5", "gone/box.h5"],
    "epochs": 3,
    "train_scenes": 10,
    "val_scenes": 2,
    "train_trials": 80,
    "seconds": 2.5,
    "final": {"val_task": 0.25, "val_accuracy": 0.5, "val_auc": 0.5},
}


def model(seed: int = 0) -> GraspNet:
    torch.manual_seed(seed)
    net = GraspNet(CONFIG)
    net.train()
    net(torch.randn(4, 4, 32, 32, generator=torch.Generator().manual_seed(seed)))  # non-trivial BatchNorm statistics
    return net.eval()


def ewc_state(net: GraspNet) -> dict:
    ewc = OnlineEWC(lambda_reg=50.0, gamma=0.9)
    params = {n: p for n, p in net.named_parameters() if n.startswith("head.")}
    ewc.fisher = {n: torch.rand_like(p) for n, p in params.items()}
    ewc.anchor = {n: p.detach().clone() for n, p in params.items()}
    ewc.num_tasks = 2
    return ewc.state_dict()


def assert_same_stored(a, b, where="") -> None:
    """Equal stored values: tensors bit for bit, NaN equal to NaN, dicts in the same key order."""
    if isinstance(a, torch.Tensor):
        assert isinstance(b, torch.Tensor) and torch.equal(a, b), where
    elif isinstance(a, dict):
        assert isinstance(b, dict) and list(a) == list(b), (where, list(a), list(b))
        for key in a:
            assert_same_stored(a[key], b[key], f"{where}.{key}")
    elif isinstance(a, list):
        assert isinstance(b, list) and len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b)):
            assert_same_stored(x, y, f"{where}[{i}]")
    elif isinstance(a, float) and math.isnan(a):
        assert isinstance(b, float) and math.isnan(b), where
    else:
        assert type(a) is type(b) and a == b, (where, a, b)


def test_a_task_record_round_trips_through_its_stored_dict():
    for stored in (RECORD, OLD_RECORD, {"task": "a", "mode": "baseline"}, {**OLD_RECORD, "lr_used": 0.001}):
        record = TaskRecord.from_dict(stored)
        assert_same_stored(record.to_dict(), stored)  # same keys, same order: a continued history is unchanged
        assert TaskRecord.from_dict(record.to_dict()) == record
    record = TaskRecord.from_dict(RECORD)
    assert (record.name, record.mode, record.objects, record.datasets) == (
        "block",
        "continual",
        ("block",),
        ("runs/data/block.h5",),
    )
    assert (record.epochs, record.train_scenes, record.train_trials, record.seconds) == (2, 8, 64, 1.25)
    assert record.env_kwargs[0]["robot"] == "gripper" and record.replayed_scenes == {"bar": 4}
    old = TaskRecord.from_dict(OLD_RECORD)
    assert old.env_kwargs is None and old.replayed_scenes is None  # not recorded: left out of to_dict again
    assert TaskRecord.from_dict({**OLD_RECORD, "lr_used": 0.001}).extra == {"lr_used": 0.001}
    with pytest.raises(dataclasses.FrozenInstanceError):
        old.name = "other"  # type: ignore[misc]


@pytest.mark.parametrize(
    "stored, match",
    [
        ({"mode": "baseline"}, r"lacks \['task'\]"),
        ({"task": "a", "mode": "baseline", "objects": "bar"}, "objects: expected a list of strings"),
        ({"task": "a", "mode": "baseline", "epochs": 1.5}, "epochs: expected an int >= 0"),
        ({"task": "a", "mode": "baseline", "env_kwargs": {"robot": "ur10"}}, "env_kwargs: expected a list of mappings"),
        ("base", "expected a mapping"),
    ],
)
def test_a_malformed_task_record_is_refused_naming_the_key(stored, match):
    with pytest.raises(ValueError, match=match):
        TaskRecord.from_dict(stored)


def test_a_checkpoint_round_trips_through_its_dict_and_its_file(tmp_path):
    net, history = model(), [TaskRecord.from_dict(OLD_RECORD), TaskRecord.from_dict(RECORD)]
    ewc, train_config = ewc_state(net), {"name": "run", "train": {"lr": 1e-3}}
    checkpoint = Checkpoint.from_model(net, ewc_state=ewc, train_config=train_config, history=history)
    assert isinstance(checkpoint.ewc, EWCState) and checkpoint.ewc.num_tasks == 2
    stored = checkpoint.to_dict()
    assert list(stored) == [
        "format",
        "version",
        "model_config",
        "model_state",
        "train_config",
        "history",
        "ewc",
        "strategy_state",
    ]
    assert (stored["format"], stored["version"]) == (CHECKPOINT_FORMAT, CHECKPOINT_VERSION)
    assert_same_stored(Checkpoint.from_dict(stored).to_dict(), stored)

    path = save_checkpoint(
        tmp_path / "run" / "checkpoint.pt", net, ewc_state=ewc, train_config=train_config, history=history
    )
    assert path == tmp_path / "run" / "checkpoint.pt" and not path.with_suffix(".pt.tmp").exists()
    loaded = load_checkpoint(path)
    assert_same_stored(loaded.to_dict(), stored)
    assert loaded.model_config == CONFIG and loaded.history[0] == history[0]  # (the other's NaN is another float)
    x = torch.randn(2, 4, 32, 32, generator=torch.Generator().manual_seed(3))
    assert torch.equal(load_model(loaded).eval()(x), net(x))
    restored = OnlineEWC.from_state_dict(loaded.ewc.to_dict())
    assert (restored.lambda_reg, restored.gamma, restored.num_tasks) == (50.0, 0.9, 2)


def test_a_checkpoint_of_an_older_version_loads_and_keeps_its_records(tmp_path):
    net = model()
    config = CONFIG.to_dict()
    for later in ("angle_bins", "angle_harmonics"):  # settings added after the first checkpoints were written
        del config[later]
    old = {
        "format": CHECKPOINT_FORMAT,
        "version": CHECKPOINT_VERSION,
        "model_config": config,
        "model_state": {k: v.clone() for k, v in net.state_dict().items()},
        "train_config": {"name": "old", "train": {"lr": 1e-3}, "ewc": {"lambda_reg": 50.0, "gamma": 1.0}},
        "history": [dict(OLD_RECORD)],
        "ewc": None,
    }
    torch.save(old, tmp_path / "old.pt")
    loaded = load_checkpoint(tmp_path / "old.pt")
    assert loaded.model_config == CONFIG and loaded.ewc is None
    assert [record.to_dict() for record in loaded.history] == [OLD_RECORD]
    x = torch.randn(2, 4, 32, 32, generator=torch.Generator().manual_seed(4))
    assert torch.equal(load_model(tmp_path / "old.pt").eval()(x), net(x))
    # the readers of a history without recorded env arguments fall back on its stores (gone here)
    assert recorded_env_kwargs(loaded.history) == [] and checkpoint_robot(loaded.history) == "gripper"
    assert trained_objects(loaded.history) == ["bar", "box"]


def test_the_history_readers_read_the_typed_records():
    history = [
        TaskRecord.from_dict(OLD_RECORD),
        TaskRecord.from_dict(RECORD),
        TaskRecord("more", "continual", objects=("bar", "cup"), datasets=("runs/data/block.h5",)),
    ]
    assert trained_objects(history) == ["bar", "box", "block", "cup"]
    assert trained_datasets(history) == ["gone/bar.h5", "gone/box.h5", "runs/data/block.h5"]
    assert trained_objects([TaskRecord("a", "baseline")]) == [] == trained_datasets([TaskRecord("a", "baseline")])
    assert recorded_env_kwargs(history[1:2]) == RECORD["env_kwargs"]
    assert checkpoint_robot([TaskRecord.from_dict({**RECORD, "env_kwargs": [{"robot": "ur10"}]})]) == "ur10"
    table = history_table(history).splitlines()
    assert table[1].split()[:4] == ["base", "baseline", "0.2500", "0.5000"]
    assert table[3].split()[:2] == ["more", "continual"] and table[3].split()[2] == "nan"


def test_a_network_policy_takes_a_loaded_checkpoint_as_its_stored_dict(tmp_path):
    path = save_checkpoint(tmp_path / "model.pt", model())
    loaded = load_checkpoint(path)
    typed = NetworkPolicy(loaded)
    plain = NetworkPolicy({"model_config": CONFIG.to_dict(), "model_state": loaded.model_state})
    assert typed.describe() == plain.describe()


@pytest.mark.parametrize("where", ["model_state", "ewc"])
def test_a_checkpoint_with_non_finite_weights_is_refused_naming_the_file(tmp_path, where):
    net = model()
    ewc = ewc_state(net)
    if where == "model_state":
        with torch.no_grad():
            net.head[1].weight[0, 0] = float("nan")
        bad = "head.1.weight"
    else:
        name = next(iter(ewc["fisher"]))
        ewc["fisher"][name][..., 0] = float("inf")
        bad = f"ewc.fisher.{name}"
    path = save_checkpoint(tmp_path / "diverged.pt", net, ewc_state=ewc)
    with pytest.raises(NonFiniteWeightsError) as caught:
        load_checkpoint(path)
    assert isinstance(caught.value, CheckpointError) and isinstance(caught.value, UserError)
    message = str(caught.value)
    assert message.startswith(f"{path} holds non-finite values (NaN or infinity) in {bad}"), message
    with pytest.raises(NonFiniteWeightsError):
        load_model(path)


def test_a_malformed_history_or_ewc_state_is_refused_naming_the_file(tmp_path):
    stored = Checkpoint.from_model(model(), history=[OLD_RECORD]).to_dict()
    cases = {
        "no_task.pt": (
            {**stored, "history": [OLD_RECORD, {"mode": "baseline"}]},
            r"task 2 of its history is unreadable: lacks \['task'\]",
        ),
        "history.pt": ({**stored, "history": {"task": "a"}}, "its task history is not a list"),
        "ewc.pt": (
            {**stored, "ewc": {"fisher": {}, "anchor": {}}},
            r"its EWC state is unreadable: lacks \['lambda_reg'",
        ),
        "weights.pt": ({**stored, "model_state": {"head.1.weight": [1.0]}}, "its weights are unreadable"),
    }
    for name, (values, match) in cases.items():
        torch.save(values, tmp_path / name)
        with pytest.raises(CheckpointError, match=match) as caught:
            load_checkpoint(tmp_path / name)
        assert str(caught.value).startswith(f"{tmp_path / name}: "), caught.value


def test_the_old_names_are_importable_from_the_model_package():
    import learners.model as model_package
    import learners.model.checkpoint as checkpoint_module

    for name in (
        "load_checkpoint",
        "save_checkpoint",
        "load_backbone",
        "load_weights",
        "check_state_dict",
        "CheckpointError",
        "CHECKPOINT_FORMAT",
        "CHECKPOINT_VERSION",
        "CHECKPOINT_EXPECTED",
    ):
        assert getattr(model_package, name) is getattr(checkpoint_module, name), name
        assert name in model_package.__all__


def _torch_loads(path: Path) -> list[int]:
    """Lines of ``path`` that call ``torch.load`` (or import ``load`` from torch)."""
    lines = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if (
            isinstance(node, ast.Attribute)
            and node.attr == "load"
            and isinstance(node.value, ast.Name)
            and node.value.id == "torch"
        ):
            lines.append(node.lineno)
        elif isinstance(node, ast.ImportFrom) and node.module == "torch" and any(a.name == "load" for a in node.names):
            lines.append(node.lineno)
    return lines


def test_only_the_checkpoint_module_calls_torch_load():
    found = {
        str(path.relative_to(REPO)): _torch_loads(path)
        for folder in ("grasp_env", "learners", "scripts", "tests")
        for path in sorted((REPO / folder).rglob("*.py"))
    }
    calling = {path: lines for path, lines in found.items() if lines}
    assert list(calling) == ["learners/model/checkpoint.py"] and len(calling["learners/model/checkpoint.py"]) == 1


def test_a_write_that_runs_out_of_room_leaves_the_old_checkpoint_and_no_temporary_file(tmp_path):
    import errno
    import resource
    import signal

    from grasp_env.cli import user_error_message

    path = save_checkpoint(tmp_path / "checkpoint.pt", model(0))
    before = path.read_bytes()
    size = len(before)
    # A file size limit makes the kernel refuse the write (EFBIG) as a full disk does (ENOSPC): a write error with
    # its errno. torch's own writer used to turn it into "RuntimeError: unexpected pos" and leave checkpoint.pt.tmp.
    soft, hard = resource.getrlimit(resource.RLIMIT_FSIZE)
    previous = signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    resource.setrlimit(resource.RLIMIT_FSIZE, (size // 2, hard))
    try:
        with pytest.raises(OSError) as caught:
            save_checkpoint(path, model(1))
    finally:
        resource.setrlimit(resource.RLIMIT_FSIZE, (soft, hard))
        signal.signal(signal.SIGXFSZ, previous)
    assert caught.value.errno == errno.EFBIG
    assert user_error_message(caught.value) == f"{path}: file too large"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["checkpoint.pt"] and path.read_bytes() == before
