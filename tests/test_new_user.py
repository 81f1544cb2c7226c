"""What a new user's mistakes give: every command, run on a bad input, exits with status 2 and one ``error:`` line on
stderr, no traceback, and leaves every file as it was (its bytes and its modification time); the inputs that are
fine (``--set train.lr=1e-4``) are taken. One row per mistake; each row runs in a copy of the same small folder
(a synthetic store, a checkpoint with NaN weights, finished runs to be replaced, a file where a folder is wanted)."""

from __future__ import annotations

import hashlib
import shutil
import subprocess
import time
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import pytest
from script_helpers import finish, start_script

#: What pybullet prints on the C-level streams when it loads (not the script's own output).
BANNERS = ("pybullet build time", "argv[0]=")
#: A training of one epoch on the synthetic store, quiet.
TRAIN = ("--mode", "baseline", "--data", "store.h5", "--epochs", "1", "--threads", "1", "--no-progress")
#: The store's image size and objects, for the scripts that build their own envs.
SMALL = ("--image-size", "32")


@dataclass(frozen=True)
class Row:
    """One mistake: the script, its arguments, what its error line must say (None: it must be accepted), and the
    paths (in the row's folder) it may create."""

    script: str
    args: tuple[str, ...]
    says: str | None
    creates: tuple[str, ...] = ()
    slow: bool = False  # over ~3 s (importing SB3, or the experiment's stages)


REFUSED = {
    "reproduce twice without --overwrite": Row(
        "reproduce.py",
        ("--preset", "tiny", "--output-root", "runs", "--set", "data.cache_dir=runs/data"),
        "runs/tiny already holds a finished reproduction run (report.md, results.json); refusing to replace it",
        slow=True,
    ),
    "train_sb3 twice": Row(
        "train_sb3.py",
        ("--algo", "PPO", "--objects", "bar", "--budget", "16", "--output", "sb3", "--n-envs", "1", *SMALL),
        "sb3 already holds a trained agent (model.zip, result.json); refusing to replace it",
        slow=True,
    ),
    "evaluate --out onto an existing file": Row(
        "evaluate.py",
        ("--policy", "analytic", "--objects", "bar", "--scenes", "1", "--workers", "0", *SMALL, "--out", "old.json"),
        "old.json already exists; refusing to replace it: give another path, or --overwrite to replace it",
    ),
    "evaluate --out onto a folder": Row(
        "evaluate.py",
        ("--policy", "analytic", "--objects", "bar", "--scenes", "1", "--workers", "0", *SMALL, "--out", "runs"),
        "runs is a folder; expected the path of a file to write",
    ),
    "evaluate a checkpoint with NaN weights": Row(
        "evaluate.py",
        ("--checkpoint", "nan.pt", "--objects", "bar", "--scenes", "1", "--workers", "0"),
        "nan.pt holds non-finite values (NaN or infinity) in",
    ),
    "collect --num-objects 0": Row(
        "collect.py",
        ("--objects", "bar", "box", "--trials", "4", "--layout", "pile", "--num-objects", "0", "--out", "pile.h5"),
        "num_objects: expected an int from 1 to 10 for layout 'pile'",
    ),
    "collect on an unreachable Ray cluster": Row(
        "collect.py",
        ("--objects", "bar", "--trials", "4", "--backend", "ray", "--address", "127.0.0.1:1", "--out", "ray.h5"),
        "cannot reach the Ray cluster at 127.0.0.1:1 (connection refused)",
    ),
    "collect --address that is no address": Row(
        "collect.py",
        ("--objects", "bar", "--trials", "4", "--backend", "ray", "--address", "host:notaport", "--out", "ray.h5"),
        "address: expected a Ray address: 'auto', 'local' or a head node's HOST:PORT",
    ),
    "evaluate_clear --threshold nan": Row(
        "evaluate_clear.py",
        ("--checkpoint", "nan.pt", "--threshold", "nan", "--rounds", "1"),
        "--threshold: expected a finite number in [0, 1] (a confidence), got nan",
    ),
    "evaluate_clear --pictures under a file": Row(
        "evaluate_clear.py",
        ("--methods", "analytic", "--rounds", "1", "--pictures", "a_file/pictures"),
        "a_file/pictures: cannot write there",
    ),
    "train_sb3 --algo-kwargs with an unknown key": Row(
        "train_sb3.py",
        ("--algo", "PPO", "--objects", "bar", "--output", "new_sb3", "--algo-kwargs", '{"nope": 1}'),
        "algo_kwargs: expected keyword arguments of PPO",
        slow=True,
    ),
    "train_sb3 --algo-kwargs that is no JSON": Row(
        "train_sb3.py",
        ("--algo", "PPO", "--objects", "bar", "--output", "new_sb3", "--algo-kwargs", "{nope"),
        "--algo-kwargs: expected a JSON object such as",
    ),
    "train --set of a number that is no number": Row(
        "train.py", (*TRAIN, "--output-dir", "trained", "--set", "train.lr=fast"), "train.lr: expected a number"
    ),
}
#: Rows that train (over ~3 s each): marked slow.
TRAINING = {
    "train --set train.lr=1e-4 is taken": Row(
        "train.py", (*TRAIN, "--output-dir", "trained", "--set", "train.lr=1e-4"), None, creates=("trained",)
    ),
    "a training whose lr diverges": Row(
        "train.py",
        (*TRAIN, "--output-dir", "diverged", "--set", "train.lr=1.0e+12"),
        "task 'baseline', epoch 1: the training diverged",
        creates=("diverged",),  # its config.yaml and metrics.csv (and TensorBoard's log): never weights
    ),
}


def snapshot(folder: Path) -> dict[str, tuple[str, int]]:
    """Every file under ``folder``: its relative path -> (its bytes' digest, its modification time in ns)."""
    return {
        str(path.relative_to(folder)): (hashlib.sha256(path.read_bytes()).hexdigest(), path.stat().st_mtime_ns)
        for path in sorted(folder.rglob("*"))
        if path.is_file()
    }


@pytest.fixture(scope="module")
def inputs(tmp_path_factory) -> Path:
    """The folder every row starts from: a synthetic store, a checkpoint of NaN weights, finished runs of reproduce
    and train_sb3, an evaluation's output, a plain file."""
    import torch

    from learners.model.checkpoint import save_checkpoint
    from learners.model.network import GraspNet, GraspNetConfig
    from learners.synthetic import SyntheticObject, write_synthetic_dataset

    folder = tmp_path_factory.mktemp("new_user")
    bar = SyntheticObject("bar", (220, 60, 60))
    write_synthetic_dataset(folder / "store.h5", [bar], num_scenes=8, image_size=32, trials_per_scene=8, seed=0)
    net = GraspNet(GraspNetConfig(image_size=(32, 32), grid_size=4, channels=(8, 16), fcc_hidden=(32,)))
    with torch.no_grad():
        next(net.parameters()).fill_(float("nan"))
    save_checkpoint(folder / "nan.pt", net)
    for name in ("runs/tiny/results.json", "runs/tiny/report.md", "sb3/model.zip", "sb3/result.json"):
        (folder / name).parent.mkdir(parents=True, exist_ok=True)
        (folder / name).write_text("finished\n")
    (folder / "old.json").write_text("{}\n")
    (folder / "a_file").write_text("")
    return folder


def row_folders(inputs: Path, rows: Iterable[str], root: Path) -> dict[str, Path]:
    """A copy of ``inputs`` per row (modification times kept)."""
    folders = {}
    for i, name in enumerate(rows):
        folders[name] = shutil.copytree(inputs, root / f"row{i:02d}", copy_function=shutil.copy2)
    return folders


def check_row(name: str, row: Row, folder: Path, before: dict, done: subprocess.CompletedProcess) -> None:
    where = f"{name}: {' '.join(map(str, done.args[1:]))}\nstdout:\n{done.stdout}\nstderr:\n{done.stderr}"
    lines = [line for line in done.stderr.splitlines() if line.strip() and not line.startswith(BANNERS)]
    assert "Traceback" not in done.stderr, where
    errors = [line for line in lines if line.startswith("error:")]
    if row.says is None:
        assert done.returncode == 0 and errors == [], where
    else:
        assert done.returncode == 2 and len(errors) == 1 and row.says in errors[0], where
        assert not [line for line in done.stderr.splitlines() if "error:" in line and line not in errors], where
    after = snapshot(folder)
    assert {k: v for k, v in after.items() if k in before} == before, f"{where}\nchanged files"
    made = sorted(set(after) - set(before))
    assert all(any(path == c or path.startswith(c + "/") for c in row.creates) for path in made), (where, made)
    if row.says is not None:
        assert not [path for path in made if path.endswith(".pt")], (where, made)  # a refused run saves no weights


def run_rows(
    rows: dict[str, Row], inputs: Path, root: Path
) -> dict[str, tuple[Path, dict, subprocess.CompletedProcess]]:
    """Every row of ``rows`` run once, all at the same time (most of their time is importing), each in its folder."""
    folders = row_folders(inputs, rows, root)
    before = {name: snapshot(folder) for name, folder in folders.items()}
    started = {name: start_script(row.script, *row.args, cwd=folders[name]) for name, row in rows.items()}
    done = {name: finish(proc, timeout=240) for name, proc in started.items()}
    return {name: (folders[name], before[name], done[name]) for name in rows}


FAST = sorted(name for name, row in REFUSED.items() if not row.slow)
SLOW = sorted(name for name, row in REFUSED.items() if row.slow)


@pytest.fixture(scope="module")
def fast_runs(inputs, tmp_path_factory):
    return run_rows({name: REFUSED[name] for name in FAST}, inputs, tmp_path_factory.mktemp("fast"))


@pytest.fixture(scope="module")
def slow_runs(inputs, tmp_path_factory):
    return run_rows({name: REFUSED[name] for name in SLOW}, inputs, tmp_path_factory.mktemp("slow"))


@pytest.mark.parametrize("name", FAST)
def test_a_mistake_is_one_error_line_status_2_and_no_file_touched(name, fast_runs):
    check_row(name, REFUSED[name], *fast_runs[name])


@pytest.mark.slow
@pytest.mark.parametrize("name", SLOW)
def test_a_mistake_of_a_slower_command_is_one_error_line_status_2_and_no_file_touched(name, slow_runs):
    check_row(name, REFUSED[name], *slow_runs[name])


def test_an_unreachable_ray_cluster_is_given_up_in_seconds(inputs, tmp_path):
    # ray.init retried 127.0.0.1:1 for minutes (a GCS timeout logged every 40 s) and ended only on SIGTERM.
    (folder,) = row_folders(inputs, ["ray"], tmp_path).values()
    row = REFUSED["collect on an unreachable Ray cluster"]
    before, started = snapshot(folder), time.monotonic()
    done = finish(start_script(row.script, *row.args, cwd=folder), timeout=60)
    assert time.monotonic() - started < 30
    check_row("ray", row, folder, before, done)


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(TRAINING))
def test_a_training_is_taken_or_refused_as_a_new_user_expects(name, inputs, tmp_path):
    (folder,) = row_folders(inputs, [name], tmp_path).values()
    row = TRAINING[name]
    before = snapshot(folder)
    done = finish(start_script(row.script, *row.args, cwd=folder), timeout=240)
    check_row(name, row, folder, before, done)
    if row.says is None:
        assert (folder / "trained" / "checkpoint.pt").is_file()
        assert "lr: 0.0001" in (folder / "trained" / "config.yaml").read_text()
