"""What a training run checks before it writes anything (learners.training.checks, through run_sequence): its output
folder is fresh or replaced only when asked, and its data hold scenes, both labels and the model's image size."""

from __future__ import annotations

import csv
import dataclasses
from pathlib import Path

import numpy as np
import pytest
from store_helpers import STORE_ATTRS

from grasp_env.store import CollectionWriter, TrialTable, write_dataset
from grasp_env.testing import random_scene_record, random_store_data
from learners.model.checkpoint import load_checkpoint
from learners.model.network import GraspNetConfig
from learners.synthetic import SyntheticObject, write_synthetic_dataset
from learners.training.checks import OutputDirError, TrainingDataError, claim_output_dir, data_image_size
from learners.training.train import run_sequence

CONFIG = GraspNetConfig(image_size=(32, 32), grid_size=4, channels=(8, 16), fcc_hidden=(16,))
BAR = SyntheticObject("bar", (220, 60, 60))


@pytest.fixture(scope="module")
def bar_store(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("stores") / "bar.h5"
    return write_synthetic_dataset(path, [BAR], num_scenes=5, image_size=32, trials_per_scene=6, seed=0)


def one_task(data: list[Path], output: Path | None, **model) -> dict:
    return {
        "name": "tiny",
        "output_dir": None if output is None else str(output),
        "model": {**CONFIG.to_dict(), **model},
        "train": {"epochs": 1, "seed": 0, "num_threads": 1, "progress": False, "tensorboard": False},
        "data": {"paths": [str(p) for p in data], "val_fraction": 0.2},
        "tasks": [{"name": "base", "mode": "baseline", "epochs": 1}],
    }


def folder_bytes(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def test_an_output_folder_that_holds_a_run_is_refused_and_kept_byte_for_byte(bar_store, tmp_path):
    run = tmp_path / "run"
    run_sequence(one_task([bar_store], run))
    before = folder_bytes(run)
    with pytest.raises(
        OutputDirError,
        match=r"already holds a training run \(checkpoint.pt, config.yaml, "
        r"metrics.csv, tasks/\); refusing to replace it.*--overwrite",
    ):
        run_sequence(one_task([bar_store], run))
    assert folder_bytes(run) == before
    (tmp_path / "notes").mkdir()
    (tmp_path / "notes" / "todo.txt").write_text("mine")
    with pytest.raises(OutputDirError, match=r"already holds other files \(todo.txt\)"):
        run_sequence(one_task([bar_store], tmp_path / "notes"))
    (tmp_path / "a_file").write_text("x")
    with pytest.raises(OutputDirError, match="is a file"):
        claim_output_dir(tmp_path / "a_file", "tiny")


def test_overwrite_replaces_only_the_training_files(bar_store, tmp_path):
    run = tmp_path / "run"
    run_sequence(one_task([bar_store], run))
    (run / "notes.txt").write_text("mine")
    run_sequence(one_task([bar_store], run), overwrite=True)
    with open(run / "metrics.csv") as f:
        assert [r["task"] for r in csv.DictReader(f)] == ["base"]  # the new run's epoch only, not appended
    assert (run / "notes.txt").read_text() == "mine"
    assert sorted(p.name for p in (run / "tasks").iterdir()) == ["01_base.pt"]


def test_without_an_output_folder_each_run_gets_a_fresh_one(bar_store, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    first = run_sequence(one_task([bar_store], None))
    second = run_sequence(one_task([bar_store], None))
    assert first == Path("runs/train/tiny/checkpoint.pt") and second == Path("runs/train/tiny_2/checkpoint.pt")
    assert load_checkpoint(second).train_config["output_dir"] == "runs/train/tiny_2"
    assert first.is_file() and second.is_file()


def with_successes(trials: TrialTable, success: np.ndarray) -> TrialTable:
    """``trials`` with these outcomes (and the failure reasons and lift heights that go with them)."""
    return dataclasses.replace(
        trials,
        success=success,
        failure_reason=np.where(success, "none", "slipped"),
        lift_height=np.where(success, 0.15, 0.0).astype(np.float32),
    )


def store_without_successes(path: Path) -> Path:
    scenes, trials = random_store_data(4, height=32, width=32, trials_per_scene=6, objects=("bar",))
    write_dataset(path, scenes, with_successes(trials, np.zeros(len(trials), bool)), STORE_ATTRS)
    return path


def test_data_without_a_successful_grasp_is_refused_with_the_counts(tmp_path):
    store = store_without_successes(tmp_path / "failures.h5")
    with pytest.raises(
        TrainingDataError,
        match=r"task 'base': its data hold no successful grasp \(successes per "
        r"object: bar 0 of 24\).*predicts failure everywhere",
    ):
        run_sequence(one_task([store], tmp_path / "run"))
    assert not (tmp_path / "run").exists()  # refused before anything was written
    with pytest.warns(UserWarning, match="no successful grasp"):  # a pipeline may train it anyway, warned
        run_sequence(one_task([store], tmp_path / "run"), require_both_labels=False)


def test_data_of_another_image_size_is_refused_naming_both(bar_store, tmp_path):
    with pytest.raises(
        TrainingDataError,
        match=r"bar.h5 holds 32x32 images, but model.image_size is 64x64.*"
        r"--set model.image_size=\[32, 32\]",
    ):
        run_sequence(one_task([bar_store], tmp_path / "run", image_size=[64, 64]))
    assert not (tmp_path / "run").exists()
    checkpoint = run_sequence(one_task([bar_store], tmp_path / "base"))
    larger = write_synthetic_dataset(tmp_path / "bar64.h5", [BAR], num_scenes=3, image_size=64, trials_per_scene=4)
    more = {**one_task([larger], tmp_path / "more"), "model": None, "init_checkpoint": str(checkpoint)}
    more["tasks"] = [{"name": "bar64", "mode": "continual", "epochs": 1}]
    with pytest.raises(
        TrainingDataError,
        match=r"bar64.h5 holds 64x64 images, but the checkpoint .*base/checkpoint.pt "
        r"was trained on 32x32",
    ):
        run_sequence(more)
    assert data_image_size([bar_store]) == (32, 32)
    with pytest.raises(TrainingDataError, match=r"different sizes: .*bar.h5 32x32, .*bar64.h5 64x64"):
        data_image_size([bar_store, larger])


def unfinished_store(path: Path, scenes: int) -> Path:
    """What an interrupted collection leaves: a file with complete=False (and its journal)."""
    attrs = {**STORE_ATTRS, "image_height": 32, "image_width": 32}
    collection = {"objects": ["bar"], "trials": 40, "trials_per_scene": 4, "seed": 3}
    writer = CollectionWriter(path, attrs, collection)
    rng = np.random.default_rng(0)
    for index in range(scenes):
        scene, trials = random_scene_record(rng, index, 32, 32, 4, "bar")
        writer.add_scene(index, scene, with_successes(trials, np.arange(4) % 2 == 0))
    writer.flush()
    writer.close()
    return path


def test_an_unfinished_collection_says_that_rerunning_its_command_resumes_it(tmp_path):
    empty = unfinished_store(tmp_path / "empty.h5", scenes=0)
    with pytest.raises(
        TrainingDataError,
        match=r"no scenes in .*empty.h5 is an unfinished collection \(0 scenes "
        r"stored so far; collection: objects \['bar'\], trials 40, "
        r"trials_per_scene 4, seed 3\): rerun the command that collected it",
    ):
        run_sequence(one_task([empty], tmp_path / "run"))
    partial = unfinished_store(tmp_path / "partial.h5", scenes=3)
    with pytest.warns(
        UserWarning,
        match=r"task 'base' trains on the scenes stored so far. .*partial.h5 is an "
        r"unfinished collection \(3 scenes stored so far",
    ):
        assert run_sequence(one_task([partial], tmp_path / "run")).is_file()


def test_objects_missing_from_the_data_are_refused_before_anything_is_written(bar_store, tmp_path):
    config = one_task([bar_store], tmp_path / "run")
    config["tasks"][0]["objects"] = ["bar", "cup"]
    with pytest.raises(TrainingDataError, match=r"objects \['cup'\] are not in its data; .* hold \['bar'\]"):
        run_sequence(config)
    assert not (tmp_path / "run").exists()
