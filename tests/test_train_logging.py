"""The training logger's TensorBoard output (the tensorboard extra): the event file holds every scalar of
metrics.csv, under ``<task>/<field>`` at the record's step, for every epoch of two tasks; without tensorboard
the logger says so and writes the CSV alone."""

from __future__ import annotations

import csv
import math
import sys

import numpy as np
import pytest
import torch
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

from learners.model.data import GraspSceneDataset
from learners.model.network import GraspNet, GraspNetConfig
from learners.synthetic import SyntheticObject, synthetic_scenes
from learners.training.sequence_config import TrainConfig
from learners.training.train import LOG_FIELDS, TrainingLogger, train_task

CONFIG = GraspNetConfig(image_size=(32, 32), grid_size=4, channels=(8, 16, 16), fcc_hidden=(32,))
NOT_SCALARS = ("task", "mode", "epoch")


@pytest.mark.slow
def test_tensorboard_event_file_holds_the_scalars_of_the_csv(tmp_path):
    torch.manual_seed(0)
    bar = SyntheticObject("bar", (220, 60, 60))
    data = GraspSceneDataset([s.sample for s in synthetic_scenes(bar, 8, 32, 6, seed=1)], CONFIG)
    model = GraspNet(CONFIG)
    settings = TrainConfig(epochs=2, progress=False, tensorboard=True, num_threads=1)
    logger = TrainingLogger(tmp_path, tensorboard=settings.tensorboard)
    try:
        train_task(model, data, data, "baseline", settings, logger=logger, task_name="base")
        train_task(model, data, data, "transfer", settings, logger=logger, task_name="again")
    finally:
        logger.close()

    with open(tmp_path / "metrics.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert [(r["task"], r["epoch"]) for r in rows] == [("base", "1"), ("base", "2"), ("again", "1"), ("again", "2")]
    events = list((tmp_path / "tensorboard").glob("events.out.tfevents.*"))
    assert len(events) == 1, "no TensorBoard event file: is the tensorboard extra installed?"
    accumulator = EventAccumulator(str(events[0]), size_guidance={"scalars": 0})
    accumulator.Reload()

    expected: dict[str, list[tuple[int, float]]] = {}
    for step, row in enumerate(rows, start=1):
        for field in LOG_FIELDS:
            if field in NOT_SCALARS or row[field] == "" or not math.isfinite(float(row[field])):
                continue
            expected.setdefault(f"{row['task']}/{field}", []).append((step, float(row[field])))
    assert set(accumulator.Tags()["scalars"]) == set(expected)
    assert {"base/train_total", "base/val_auc", "again/val_accuracy", "again/images_per_s"} <= set(expected)
    for tag, points in expected.items():
        logged = [(event.step, event.value) for event in accumulator.Scalars(tag)]
        # TensorBoard stores a scalar as float32; the CSV has the float64 value.
        assert logged == [(step, float(np.float32(value))) for step, value in points], tag


def test_tensorboard_on_without_tensorboard_warns_and_still_writes_the_csv(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "torch.utils.tensorboard", None)  # makes the import fail
    with pytest.warns(UserWarning, match=r"grasp-features\[tensorboard\]"):
        logger = TrainingLogger(tmp_path, tensorboard=True)
    logger.log({"task": "t", "mode": "baseline", "epoch": 1, "train_total": 0.5})
    logger.close()
    assert not (tmp_path / "tensorboard").exists()
    with open(tmp_path / "metrics.csv", newline="") as f:
        assert [row["train_total"] for row in csv.DictReader(f)] == ["0.5"]
