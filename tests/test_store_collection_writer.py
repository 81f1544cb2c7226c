"""Tests of grasp_env.store.collection_writer: killed (SIGKILL, Ctrl-C, exceptions) at any moment, a
collection resumes to the file of an uninterrupted run; other arguments are refused; one writer per file."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from store_helpers import STORE_ATTRS

from grasp_env.store import (
    VOLATILE_ATTRS,
    CollectionMismatchError,
    CollectionWriter,
    DatasetError,
    GraspDataset,
    SceneRecord,
    TrialTable,
    parts_dir,
    scene_records_equal,
    trial_tables_equal,
)
from grasp_env.store.schema import TRIAL_SPEC
from grasp_env.testing import random_scene_record

REPO = Path(__file__).resolve().parents[1]


def assert_same_content(a: GraspDataset, b: GraspDataset) -> None:
    """Every array equal, every attribute equal except the volatile ones (creation time, versions)."""

    def stable(attrs: dict) -> dict:
        out = {k: v for k, v in attrs.items() if k not in VOLATILE_ATTRS}
        out["sources"] = [{k: v for k, v in s.items() if k not in VOLATILE_ATTRS} for s in attrs["sources"]]
        return out

    assert stable(a.attrs) == stable(b.attrs)
    assert a.num_scenes == b.num_scenes and a.num_trials == b.num_trials
    assert np.array_equal(a.collection_indices, b.collection_indices)
    assert np.array_equal(a.scene_sources, b.scene_sources)
    assert trial_tables_equal(a.trials(), b.trials())
    for i in range(a.num_scenes):
        assert scene_records_equal(a.scene(i), b.scene(i)), f"scene {i} differs"


HEIGHT, WIDTH, TRIALS_PER_SCENE, N_SCENES = 16, 20, 3, 40
COLLECTION = {
    "objects": ["box"],
    "trials": N_SCENES * TRIALS_PER_SCENE,
    "trials_per_scene": TRIALS_PER_SCENE,
    "seed": 7,
    "workers": 1,
    "policy": "quasi_random",
    "min_positives": 0,
}
WRITER_ATTRS = {**STORE_ATTRS, "image_height": HEIGHT, "image_width": WIDTH}


def scene_for(index: int, seed: int = 7) -> tuple[SceneRecord, TrialTable]:
    """Deterministic random scene of a collection index (what a seeded collector would produce)."""
    return random_scene_record(np.random.default_rng([seed, index]), index, HEIGHT, WIDTH, TRIALS_PER_SCENE)


# A collector in a subprocess: prints "ready <completed>" once the writer exists, then each index once stored.
WRITER_SCRIPT = rf"""
import json, sys, time
sys.path.insert(0, {str(Path(__file__).parent)!r})
from test_store_collection_writer import COLLECTION, N_SCENES, WRITER_ATTRS, scene_for
from grasp_env.store import CollectionWriter
path, delay = sys.argv[1], float(sys.argv[2])
try:
    with CollectionWriter(path, WRITER_ATTRS, COLLECTION, snapshot_every=2) as writer:
        print("ready", json.dumps(sorted(writer.completed)), flush=True)
        for index in range(N_SCENES):
            if index in writer.completed:
                continue
            writer.add_scene(index, *scene_for(index))
            print(index, flush=True)
            time.sleep(delay)
except KeyboardInterrupt:
    print("interrupted", flush=True)
    sys.exit(130)
print("done", flush=True)
"""


def start_writer(path: Path, delay: float = 0.0) -> subprocess.Popen:
    # A runner started in the background inherits SIGINT ignored; Ctrl-C tests need it at its default.
    return subprocess.Popen(
        [sys.executable, "-c", WRITER_SCRIPT, str(path), str(delay)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=REPO,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )


def stored_lines(output: str) -> tuple[list[int] | None, list[int]]:
    """(completed at start, indices stored) from a writer's output."""
    completed, stored = None, []
    for line in output.splitlines():
        if line.startswith("ready "):
            completed = json.loads(line[6:])
        elif line.strip().isdigit():
            stored.append(int(line))
    return completed, stored


def uninterrupted(path: Path) -> Path:
    with CollectionWriter(path, WRITER_ATTRS, COLLECTION) as writer:
        for index in range(N_SCENES):
            writer.add_scene(index, *scene_for(index))
    return path


@pytest.mark.slow
def test_sigkill_at_random_moments_then_resume_gives_identical_file(tmp_path: Path) -> None:
    (tmp_path / "ref").mkdir()
    (tmp_path / "run").mkdir()
    reference = uninterrupted(tmp_path / "ref" / "data.h5")
    path = tmp_path / "run" / "data.h5"
    rng = np.random.default_rng(2024)
    stored_before: set[int] = set()  # what the killed runs reported as stored (add_scene returned)
    kills = 0
    while kills < 8:
        proc = start_writer(path)
        seen = ""  # the output read before the kill
        if kills == 0:
            time.sleep(rng.uniform(0.0, 0.3))  # maybe before the writer even exists
        else:  # wait for the writer, for a few stored scenes, then a random moment within a scene
            seen = proc.stdout.readline()
            assert seen.startswith("ready"), proc.communicate()[1]
            for _ in range(rng.integers(0, 4)):
                seen += proc.stdout.readline()
            time.sleep(rng.uniform(0.0, 0.03))
        assert proc.poll() is None, "the writer finished before it could be killed"
        proc.send_signal(signal.SIGKILL)
        out = seen + proc.communicate(timeout=30)[0]
        completed, stored = stored_lines(out)
        kills += 1
        if completed is not None:  # every scene a killed run stored is there when the next one starts
            assert stored_before <= set(completed)
        stored_before |= set(stored)
        if path.exists():  # it exists from the writer's start on; killed at any moment, it opens
            with GraspDataset(path) as ds:
                for row, index in enumerate(ds.collection_indices):
                    expected_scene, expected_trials = scene_for(int(index))
                    assert scene_records_equal(ds.scene(row), expected_scene)
                    assert trial_tables_equal(ds.trials_for_scene(row), expected_trials.with_scene_index(row))
    proc = start_writer(path)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, err
    assert stored_before <= set(stored_lines(out)[0])
    assert set(stored_lines(out)[1]).isdisjoint(stored_before)  # nothing stored twice
    assert out.strip().endswith("done") and not parts_dir(path).exists()
    with GraspDataset(path) as resumed, GraspDataset(reference) as ref:
        assert resumed.attrs["complete"] and resumed.num_scenes == N_SCENES
        assert_same_content(resumed, ref)


@pytest.mark.slow
def test_ctrl_c_finalizes_what_is_complete_and_a_rerun_finishes(tmp_path: Path) -> None:
    reference = uninterrupted(tmp_path / "reference.h5")
    path = tmp_path / "data.h5"
    proc = start_writer(path, delay=0.05)
    assert proc.stdout.readline().startswith("ready")
    for _ in range(3):
        proc.stdout.readline()
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=30)
    assert proc.returncode == 130 and "interrupted" in out, err
    _, stored = stored_lines(out)
    assert not parts_dir(path).exists()
    with GraspDataset(path) as ds:
        assert ds.attrs["complete"] is False
        assert set(range(3)) <= set(ds.collection_indices.tolist()) and set(stored) <= set(ds.collection_indices)
        assert ds.num_scenes < N_SCENES
    proc = start_writer(path)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, err
    with GraspDataset(path) as resumed, GraspDataset(reference) as ref:
        assert_same_content(resumed, ref)


def test_exception_in_context_writes_partial_file_and_resume_matches(tmp_path: Path) -> None:
    path = tmp_path / "data.h5"
    with pytest.raises(KeyboardInterrupt):
        with CollectionWriter(path, WRITER_ATTRS, COLLECTION) as writer:
            for index in (4, 0, 2):  # out of order, as parallel workers deliver them
                writer.add_scene(index, *scene_for(index))
            raise KeyboardInterrupt
    with GraspDataset(path) as ds:
        assert ds.collection_indices.tolist() == [0, 2, 4] and ds.attrs["complete"] is False
        assert ds.trials().scene_index.tolist() == np.repeat([0, 1, 2], TRIALS_PER_SCENE).tolist()
        assert scene_records_equal(ds.scene(2), scene_for(4)[0])
    with CollectionWriter(path, WRITER_ATTRS, COLLECTION) as writer:
        assert writer.completed == {0, 2, 4}
        for index in sorted(set(range(N_SCENES)) - writer.completed):
            writer.add_scene(index, *scene_for(index))
    with GraspDataset(path) as resumed, GraspDataset(uninterrupted(tmp_path / "ref.h5")) as ref:
        assert_same_content(resumed, ref)


def test_refuses_existing_file_collected_with_other_arguments(tmp_path: Path) -> None:
    path = uninterrupted(tmp_path / "data.h5")
    before = path.read_bytes()
    with pytest.raises(CollectionMismatchError, match=r"seed: stored 7, requested 8") as info:
        CollectionWriter(path, WRITER_ATTRS, {**COLLECTION, "seed": 8})
    assert str(path) in str(info.value)
    with pytest.raises(CollectionMismatchError, match="env_kwargs"):
        CollectionWriter(path, {**WRITER_ATTRS, "env_kwargs": {"object": "mug"}}, COLLECTION)
    assert path.read_bytes() == before and not parts_dir(path).exists()
    # same arguments: a finished collection resumes with everything done and rewrites the same content
    with CollectionWriter(path, WRITER_ATTRS, COLLECTION) as writer:
        assert writer.completed == set(range(N_SCENES))
    with GraspDataset(path) as again, GraspDataset(uninterrupted(tmp_path / "ref.h5")) as ref:
        assert_same_content(again, ref)
    (tmp_path / "junk.h5").write_bytes(b"not hdf5 at all")
    with pytest.raises(DatasetError, match="refusing to overwrite"):
        CollectionWriter(tmp_path / "junk.h5", WRITER_ATTRS, COLLECTION)
    assert (tmp_path / "junk.h5").read_bytes() == b"not hdf5 at all"


def test_writer_file_is_valid_from_the_start_and_single_writer(tmp_path: Path) -> None:
    path = tmp_path / "data.h5"
    writer = CollectionWriter(path, WRITER_ATTRS, COLLECTION, snapshot_interval_s=1e9)
    with GraspDataset(path) as ds:
        assert ds.num_scenes == 0 and ds.attrs["collection"] == COLLECTION and ds.attrs["complete"] is False
    with pytest.raises(DatasetError, match="another CollectionWriter"):
        CollectionWriter(path, WRITER_ATTRS, COLLECTION)
    writer.add_scene(3, *scene_for(3))
    writer.add_scene(1, *scene_for(1))
    writer.flush()  # 1 and 3 now in the file
    writer.add_scene(2, *scene_for(2))  # 2 only in the journal
    expected = TrialTable.concat([scene_for(i)[1] for i in (1, 2, 3)])
    assert trial_tables_equal(writer.stored_trials(), expected)
    with pytest.raises(ValueError, match="already stored"):
        writer.add_scene(3, *scene_for(3))
    scene, trials = scene_for(5)
    with pytest.raises(ValueError, match="scene_index must all equal 6"):
        writer.add_scene(6, scene, trials)
    with pytest.raises(ValueError, match="image size"):
        writer.add_scene(6, *random_scene_record(np.random.default_rng(0), 6, HEIGHT + 1, WIDTH, 2))
    writer.close()  # not finalized: the file and the journal keep the scenes for the next run
    resumed = CollectionWriter(path, WRITER_ATTRS, COLLECTION)
    assert resumed.completed == {1, 2, 3}
    assert trial_tables_equal(resumed.stored_trials(), expected)
    assert resumed.finalize() == path
    with GraspDataset(path) as ds:
        assert ds.collection_indices.tolist() == [1, 2, 3] and ds.attrs["complete"] is True


def test_a_batch_of_scenes_is_stored_as_the_same_scenes_one_by_one(tmp_path: Path) -> None:
    reference = uninterrupted(tmp_path / "one_by_one.h5")
    path = tmp_path / "batched.h5"
    with CollectionWriter(path, WRITER_ATTRS, COLLECTION) as writer:
        # Out of order and in uneven batches, as a driver receives them from its workers.
        order = np.random.default_rng(3).permutation(N_SCENES).tolist()
        for start, stop in ((0, 1), (1, 8), (8, 9), (9, 25), (25, N_SCENES)):
            writer.add_scenes([(i, *scene_for(i)) for i in order[start:stop]])
        assert len(list(writer.parts.glob("scene_*.npz"))) == 5  # one journal part (one fsync) per batch
        assert trial_tables_equal(writer.stored_trials(), TrialTable.concat([scene_for(i)[1] for i in range(N_SCENES)]))
        with pytest.raises(ValueError, match="scene 3 is already stored"):
            writer.add_scenes([(3, *scene_for(3))])
        with pytest.raises(ValueError, match="scene 41 is already stored"):
            writer.add_scenes([(41, *scene_for(41)), (41, *scene_for(41))])
        assert len(writer.completed) == N_SCENES  # a refused batch stores nothing
    with GraspDataset(path) as batched, GraspDataset(reference) as ref:
        assert_same_content(batched, ref)


def test_a_journal_of_single_scene_parts_written_before_batches_resumes(tmp_path: Path) -> None:
    path = tmp_path / "old_journal.h5"
    killed = CollectionWriter(path, WRITER_ATTRS, COLLECTION)
    killed.close()  # as if killed after its start: the journal stays
    for index in range(5):  # parts as journaled before batches: one scene each, without a batch axis
        scene, trials = scene_for(index)
        arrays = {
            name: getattr(scene, name) for name in ("rgb", "depth", "mask", "intrinsics", "extrinsics", "object_pose")
        }
        arrays.update(
            object_name=np.asarray(scene.object_name),
            seed=np.asarray(scene.seed, dtype=np.int64),
            scene=np.asarray(json.dumps(scene.scene, sort_keys=True)),
            index=np.asarray(index, dtype=np.int64),
        )
        arrays.update({f"trial_{name}": getattr(trials, name) for name in TRIAL_SPEC})
        np.savez(parts_dir(path) / f"scene_{index:09d}.npz", **arrays)
    with CollectionWriter(path, WRITER_ATTRS, COLLECTION) as resumed:
        assert resumed.completed == set(range(5))
        assert trial_tables_equal(resumed.stored_trials(), TrialTable.concat([scene_for(i)[1] for i in range(5)]))
        resumed.add_scenes([(i, *scene_for(i)) for i in range(5, N_SCENES)])
    with GraspDataset(path) as ds, GraspDataset(uninterrupted(tmp_path / "reference.h5")) as ref:
        assert_same_content(ds, ref)


def test_a_store_being_written_says_so_with_the_scenes_its_journal_holds(tmp_path):
    """While a collector holds the lock, a reader sees the file's scenes, the journal's and that it is being
    written (not an unfinished collection to rerun); once finalized, neither."""
    from grasp_env.store import collection_state, format_summary, journal_status, summarize
    from learners.training.checks import read_store_counts

    path = tmp_path / "grasps.h5"
    with CollectionWriter(path, WRITER_ATTRS, COLLECTION, snapshot_interval_s=1e9) as writer:
        for index in range(3):
            writer.add_scene(index, *scene_for(index))
        assert journal_status(path).scenes == 3 and journal_status(path).writing
        with GraspDataset(path) as ds:
            summary = summarize(ds)
        assert summary["scenes"] == 0 and summary["journal_scenes"] == 3 and summary["being_written"]
        assert "being written by a running collection; its journal holds 3 more scenes" in format_summary(summary)
        note = read_store_counts(path).unfinished_note()
        assert "being written" in note and "3 more in its journal" in note and "rerun" not in note
    assert journal_status(path) == type(journal_status(path))(0, False)
    with GraspDataset(path) as ds:
        assert collection_state(summarize(ds)) == "" and ds.num_scenes == 3


def test_an_interrupted_store_advises_a_rerun_and_counts_its_journal(tmp_path):
    from learners.training.checks import read_store_counts

    path = tmp_path / "grasps.h5"
    writer = CollectionWriter(path, WRITER_ATTRS, COLLECTION, snapshot_interval_s=1e9)
    for index in range(2):
        writer.add_scene(index, *scene_for(index))
    writer._unlock()  # the collector died: its lock is gone, its journal stays
    note = read_store_counts(path).unfinished_note()
    assert "unfinished collection" in note and "2 more in its journal" in note and "rerun" in note


def table_scene(scene: SceneRecord, rng: np.random.Generator) -> SceneRecord:
    """The scene with images like a camera's: a flat table with one box on it (random pixels do not compress, a
    rendered scene does)."""
    import dataclasses

    height, width = scene.depth.shape
    x0, y0 = rng.integers(5, width // 2), rng.integers(5, height // 2)
    rgb = np.full((height, width, 3), (200, 170, 130), np.uint8)
    depth = np.full((height, width), 0.7, np.float32)
    mask = np.zeros((height, width), np.uint8)
    rgb[y0 : y0 + 20, x0 : x0 + 12] = (40, 90, 200)
    depth[y0 : y0 + 20, x0 : x0 + 12] = 0.65
    mask[y0 : y0 + 20, x0 : x0 + 12] = 1
    return dataclasses.replace(scene, rgb=rgb, depth=depth, mask=mask)


def test_the_journal_takes_about_the_finished_files_size_per_scene(tmp_path):
    """A full disk meets the journal first: a journaled scene must not cost many times its stored size."""
    rng = np.random.default_rng(0)
    path = tmp_path / "grasps.h5"
    height, width = 64, 64
    attrs = {**STORE_ATTRS, "image_height": height, "image_width": width}
    collection = {**COLLECTION, "trials": 10 * TRIALS_PER_SCENE}
    with CollectionWriter(path, attrs, collection, snapshot_interval_s=1e9) as writer:
        for index in range(10):
            scene, trials = random_scene_record(rng, index, height, width, TRIALS_PER_SCENE)
            writer.add_scene(index, table_scene(scene, rng), trials)
        journal = sum(p.stat().st_size for p in parts_dir(path).glob("scene_*.npz"))
    stored = path.stat().st_size
    assert journal <= 2.0 * stored, (journal, stored)


def test_only_an_unfinished_collection_resumed_under_another_commit_warns(tmp_path: Path) -> None:
    import warnings

    later = {**WRITER_ATTRS, "git_commit": "a later commit"}
    finished = uninterrupted(tmp_path / "finished.h5")
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # reused as it is: no warning
        with CollectionWriter(finished, later, COLLECTION) as writer:
            assert writer.completed == set(range(N_SCENES))
    partial = tmp_path / "partial.h5"
    with pytest.raises(KeyboardInterrupt):
        with CollectionWriter(partial, WRITER_ATTRS, COLLECTION) as writer:
            writer.add_scene(0, *scene_for(0))
            raise KeyboardInterrupt
    with pytest.warns(UserWarning, match="resuming a collection started with git_commit="):
        with CollectionWriter(partial, later, COLLECTION) as writer:
            assert writer.completed == {0}
