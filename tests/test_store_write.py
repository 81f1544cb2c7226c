"""Tests of grasp_env.store.write (with the reader): exact round trips, empty files, refused input."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
from store_helpers import STORE_ATTRS

from grasp_env.store import (
    SCENE_SPEC,
    TRIAL_SPEC,
    GraspDataset,
    TrialTable,
    scene_records_equal,
    trial_tables_equal,
    write_dataset,
)
from grasp_env.store.schema import JSON_SCENE_FIELDS, SCHEMA_VERSION
from grasp_env.testing import random_store_data


def test_round_trip_is_exact_for_every_field_dtype_and_shape(tmp_path: Path) -> None:
    scenes, trials = random_store_data(5, objects=("box", "mug", "tasse à café"))
    attrs = {**STORE_ATTRS, "note": "extra attributes survive", "camera": {"fov_deg": 50.0}, "repeats": 3}
    path = tmp_path / "d.h5"
    write_dataset(path, scenes, trials, attrs)
    with GraspDataset(path) as ds:
        assert (ds.num_scenes, ds.num_trials) == (5, 20)
        assert ds.object_names.tolist() == [s.object_name for s in scenes]
        for key, value in attrs.items():
            assert ds.attrs[key] == value
        assert ds.attrs["schema_version"] == SCHEMA_VERSION and ds.attrs["complete"] is True
        assert (ds.attrs["image_height"], ds.attrs["image_width"]) == (24, 40)
        for key in ("package_version", "created", "collection", "git_commit"):
            assert key in ds.attrs
        read = ds.trials()
        assert trial_tables_equal(read, trials)
        for name, (dtype, _) in TRIAL_SPEC.items():
            assert getattr(read, name).dtype.kind == "U" if dtype == "str" else getattr(read, name).dtype == dtype
        for i, (scene, table) in enumerate(ds.iter_scenes()):
            assert scene_records_equal(scene, scenes[i])
            assert trial_tables_equal(table, trials.select(trials.scene_index == i))
            for name, (dtype, _) in SCENE_SPEC.items():
                value = getattr(scene, name)
                if isinstance(value, np.ndarray) and name not in JSON_SCENE_FIELDS:
                    assert value.dtype == dtype, name
            assert scene.object_poses.dtype == np.float64 and scene.object_poses.shape == (1, 7)
        ds.verify()


def test_empty_dataset_round_trips(tmp_path: Path) -> None:
    path = tmp_path / "empty.h5"
    write_dataset(path, [], TrialTable.empty(), {**STORE_ATTRS, "image_height": 8, "image_width": 9})
    mask = os.umask(0o022)
    os.umask(mask)
    assert path.stat().st_mode & 0o777 == 0o666 & ~mask  # not the 0600 of a temp file
    with GraspDataset(path) as ds:
        assert (ds.num_scenes, ds.num_trials, ds.image_size) == (0, 0, (8, 9))
        assert len(ds.trials()) == 0 and list(ds.iter_scenes()) == []


@pytest.mark.parametrize(
    "change, error, message",
    [
        (lambda s, t: (s, t.with_scene_index(t.scene_index[::-1])), ValueError, "non-decreasing"),
        (
            lambda s, t: (s, TrialTable(**{**vars(t), "failure_reason": np.full(len(t), "missed")})),
            ValueError,
            "success",
        ),
        (lambda s, t: (s, TrialTable(**{**vars(t), "action": t.action * 3})), ValueError, r"action.*\[-1, 1\]"),
        (lambda s, t: (s, TrialTable(**{**vars(t), "pixel": t.pixel + 100})), ValueError, "pixel"),
        (lambda s, t: (s, t.with_scene_index(7)), ValueError, "scene_index"),
    ],
)
def test_write_rejects_inconsistent_trials(tmp_path: Path, change, error, message) -> None:
    scenes, trials = random_store_data(3)
    scenes, trials = change(scenes, trials)
    with pytest.raises(error, match=message):
        write_dataset(tmp_path / "bad.h5", scenes, trials, STORE_ATTRS)
    assert not (tmp_path / "bad.h5").exists()
