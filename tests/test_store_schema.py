"""Tests of grasp_env.store.schema: the in-memory records check their input and their helpers keep every row."""

from __future__ import annotations

import numpy as np
import pytest

from grasp_env.store import TRIAL_SPEC, SceneRecord, TrialTable, trial_tables_equal
from grasp_env.testing import random_scene_record, random_store_data


def test_trial_table_helpers() -> None:
    _, trials = random_store_data(3)
    rows = [{name: getattr(trials, name)[k] for name in TRIAL_SPEC} for k in range(len(trials))]
    assert trial_tables_equal(TrialTable.from_rows(rows), trials)
    parts = [trials.select(slice(0, 5)), trials.select(slice(5, None))]
    assert trial_tables_equal(TrialTable.concat(parts), trials)
    picked = trials.select(trials.success)
    assert len(picked) == int(trials.success.sum()) and picked.success.all()
    with pytest.raises(ValueError, match="different lengths"):
        TrialTable(**{**{n: getattr(trials, n) for n in TRIAL_SPEC}, "theta": trials.theta[:-1]})


def test_scene_record_rejects_lossy_or_malformed_input() -> None:
    scene, _ = random_scene_record(np.random.default_rng(0))
    fields = dict(vars(scene))
    with pytest.raises(TypeError, match="rgb"):
        SceneRecord(**{**fields, "rgb": scene.rgb.astype(np.float32)})
    with pytest.raises(ValueError, match="mask"):
        SceneRecord(**{**fields, "mask": scene.mask * 255})
    with pytest.raises(ValueError, match="depth"):
        SceneRecord(**{**fields, "depth": scene.depth[:-1]})
    with pytest.raises(ValueError, match="object_pose"):
        SceneRecord(**{**fields, "object_pose": np.zeros(6)})
    with pytest.raises(TypeError, match="scene"):
        SceneRecord(**{**fields, "scene": {"x": object()}})
