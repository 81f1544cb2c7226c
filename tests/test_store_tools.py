"""Tests of grasp_env.store.tools: merge, select and split keep every scene and trial and split by scene."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from store_helpers import STORE_ATTRS

from grasp_env.store import (
    GraspDataset,
    TrialTable,
    merge_datasets,
    scene_records_equal,
    select_objects,
    split_dataset,
    trial_tables_equal,
    write_dataset,
)
from grasp_env.testing import random_store_data


def test_merge_select_split_keep_everything_and_split_by_scene(tmp_path: Path) -> None:
    scenes_a, trials_a = random_store_data(4, seed=1, objects=("box",))
    scenes_b, trials_b = random_store_data(6, seed=2, objects=("mug", "bar"))
    write_dataset(tmp_path / "a.h5", scenes_a, trials_a, {**STORE_ATTRS, "env_kwargs": {"object": "box", "robot": "g"}})
    write_dataset(tmp_path / "b.h5", scenes_b, trials_b, {**STORE_ATTRS, "env_kwargs": {"object": "mug", "robot": "g"}})
    merge_datasets([tmp_path / "a.h5", tmp_path / "b.h5"], tmp_path / "m.h5")
    all_scenes = scenes_a + scenes_b
    all_trials = TrialTable.concat([trials_a, trials_b.with_scene_index(trials_b.scene_index + 4)])
    with GraspDataset(tmp_path / "m.h5") as m:
        assert m.num_scenes == 10 and trial_tables_equal(m.trials(), all_trials)
        assert all(scene_records_equal(m.scene(i), all_scenes[i]) for i in range(10))
        assert m.attrs["env_kwargs"] == {"robot": "g"}  # only what both inputs agree on ...
        assert [s["env_kwargs"]["object"] for s in m.sources] == ["box", "mug"]  # ... each input's in sources
        assert m.scene_sources.tolist() == [0] * 4 + [1] * 6

        def check_subset(path: Path, expected_rows: np.ndarray) -> None:
            with GraspDataset(path) as sub:
                assert sub.num_scenes == len(expected_rows)
                for new, old in enumerate(expected_rows):
                    assert scene_records_equal(sub.scene(new), m.scene(int(old)))
                    expected = m.trials_for_scene(int(old))
                    got = sub.trials_for_scene(new)
                    assert trial_tables_equal(got, expected.with_scene_index(new))
                    assert sub.scene_sources[new] == m.scene_sources[old]
                    assert sub.sources == m.sources

        select_objects(tmp_path / "m.h5", tmp_path / "mug.h5", ["mug"])
        check_subset(tmp_path / "mug.h5", m.scenes_of_object("mug"))

        outputs = {tmp_path / "train.h5": 0.5, tmp_path / "val.h5": 0.3, tmp_path / "test.h5": 0.2}
        rows = split_dataset(tmp_path / "m.h5", outputs, seed=3)
        union = np.concatenate(list(rows.values()))
        assert sorted(union.tolist()) == list(range(10))  # every scene exactly once: split by scene
        for path, picked in rows.items():
            check_subset(path, picked)
        total_trials = sum(GraspDataset(p).num_trials for p in outputs)
        assert total_trials == m.num_trials
        for name in ("box", "mug", "bar"):  # stratified: every object's scenes are cut by the fractions
            counts = [int(np.isin(picked, m.scenes_of_object(name)).sum()) for picked in rows.values()]
            assert sum(counts) == len(m.scenes_of_object(name)) and counts[0] >= counts[2]
        again = split_dataset(
            tmp_path / "m.h5", {tmp_path / f"x{i}.h5": f for i, f in enumerate(outputs.values())}, seed=3
        )
        assert all(np.array_equal(x, y) for x, y in zip(rows.values(), again.values()))

        by_object = split_dataset(tmp_path / "m.h5", {tmp_path / "o1.h5": ["box"], tmp_path / "o2.h5": ["mug", "bar"]})
        for path, picked in by_object.items():
            check_subset(path, picked)

    with pytest.raises(FileExistsError, match="train.h5"):
        split_dataset(tmp_path / "m.h5", outputs, seed=3)
    with pytest.raises(ValueError, match="sum to 1"):
        split_dataset(tmp_path / "m.h5", {tmp_path / "y.h5": 0.5}, overwrite=True)
    with pytest.raises(ValueError, match="teapot"):
        select_objects(tmp_path / "m.h5", tmp_path / "t.h5", ["teapot"])
