"""Tests of grasp_env.store.summary's side-by-side table: one row per object with each file's successes / trials."""

from __future__ import annotations

import numpy as np
from store_helpers import STORE_ATTRS

from grasp_env.store import GraspDataset, format_success_comparison, summarize, write_dataset
from grasp_env.testing import random_store_data


def test_the_success_comparison_lists_every_object_of_every_file(tmp_path):
    summaries, counts = {}, {}
    for label, seed, objects in (("first", 0, ("box", "mug")), ("second", 1, ("box", "bar"))):
        scenes, trials = random_store_data(6, seed=seed, objects=objects)
        write_dataset(tmp_path / f"{label}.h5", scenes, trials, STORE_ATTRS)
        with GraspDataset(tmp_path / f"{label}.h5") as ds:
            summaries[label] = summarize(ds)
        names = np.array([s.object_name for s in scenes])[trials.scene_index]
        counts[label] = {
            name: (int(trials.success[names == name].sum()), int((names == name).sum())) for name in objects
        }
        counts[label]["all"] = (int(trials.success.sum()), len(trials))
    lines = format_success_comparison(summaries).splitlines()
    assert lines[:2] == ["| object | first | second |", "|---|---|---|"]
    rows = {line.split(" | ")[0].lstrip("| "): line for line in lines[2:]}
    assert list(rows) == ["bar", "box", "mug", "all"]
    for name, line in rows.items():
        cells = [cell.strip() for cell in line.strip("|").split("|")][1:]
        for label, text in zip(("first", "second"), cells):
            if name not in counts[label]:
                assert text == "-"
            else:
                successes, total = counts[label][name]
                assert text == f"{successes / total:.3f} ({successes}/{total})", (name, label)
