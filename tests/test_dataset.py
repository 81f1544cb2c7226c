"""Tests of the dataset store (grasp_env.dataset) and of the grasp drawing (grasp_env.visualize)."""

from __future__ import annotations

import json
import multiprocessing
import os
import pickle
import signal
import subprocess
import sys
import time
from pathlib import Path

import cv2
import h5py
import numpy as np
import pytest

from grasp_env.dataset import (SCENE_SPEC, TRIAL_SPEC, VOLATILE_ATTRS, CollectionMismatchError, CollectionWriter,
                               DatasetError, GraspDataset, SceneRecord, TrialTable, merge_datasets, parts_dir,
                               scene_records_equal, select_objects, split_dataset, summarize, synthetic_scene,
                               trial_tables_equal, write_dataset)
from grasp_env.visualize import (FAILURE_RGB, SUCCESS_RGB, contact_sheet, dataset_contact_sheet, draw_grasps,
                                 opening_in_pixels)

REPO = Path(__file__).resolve().parents[1]
ATTRS = {"env_id": "GraspTuple-v0", "env_kwargs": {"object": "box", "robot": "gripper", "noise": [0.1, 0.2]},
         "renderer": "tiny"}


def make_data(n_scenes: int, seed: int = 0, height: int = 24, width: int = 40, trials_per_scene: int = 4,
              objects: tuple[str, ...] = ("box", "mug")) -> tuple[list[SceneRecord], TrialTable]:
    rng = np.random.default_rng(seed)
    scenes, tables = [], []
    for i in range(n_scenes):
        scene, trials = synthetic_scene(rng, i, height, width, trials_per_scene, objects[i % len(objects)])
        scenes.append(scene)
        tables.append(trials)
    return scenes, TrialTable.concat(tables)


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


# ---------------------------------------------------------------------------------------------------- round trip


def test_round_trip_is_exact_for_every_field_dtype_and_shape(tmp_path: Path) -> None:
    scenes, trials = make_data(5, objects=("box", "mug", "tasse à café"))
    attrs = {**ATTRS, "note": "extra attributes survive", "camera": {"fov_deg": 50.0}, "repeats": 3}
    path = tmp_path / "d.h5"
    write_dataset(path, scenes, trials, attrs)
    with GraspDataset(path) as ds:
        assert (ds.num_scenes, ds.num_trials) == (5, 20)
        assert ds.object_names.tolist() == [s.object_name for s in scenes]
        for key, value in attrs.items():
            assert ds.attrs[key] == value
        assert ds.attrs["schema_version"] == 1 and ds.attrs["complete"] is True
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
                if isinstance(value, np.ndarray):
                    assert value.dtype == dtype, name
        ds.verify()


def _first_scene_rgb(ds: GraspDataset, queue) -> None:
    queue.put(ds.scene(1).rgb)


def test_reader_works_after_fork_and_pickles_by_path(tmp_path: Path) -> None:
    scenes, trials = make_data(2)
    write_dataset(tmp_path / "d.h5", scenes, trials, ATTRS)
    with GraspDataset(tmp_path / "d.h5") as ds:
        ds.scene(0)  # the parent has the file open
        ctx = multiprocessing.get_context("fork")
        queue = ctx.Queue()
        child = ctx.Process(target=_first_scene_rgb, args=(ds, queue))
        child.start()
        assert np.array_equal(queue.get(timeout=30), scenes[1].rgb)
        child.join(timeout=30)
        assert child.exitcode == 0
        copy = pickle.loads(pickle.dumps(ds))
        assert scene_records_equal(copy.scene(1), scenes[1]) and trial_tables_equal(copy.trials(), trials)
        copy.close()
        assert scene_records_equal(ds.scene(1), scenes[1])


def test_empty_dataset_round_trips(tmp_path: Path) -> None:
    path = tmp_path / "empty.h5"
    write_dataset(path, [], TrialTable.empty(), {**ATTRS, "image_height": 8, "image_width": 9})
    mask = os.umask(0o022)
    os.umask(mask)
    assert path.stat().st_mode & 0o777 == 0o666 & ~mask  # not the 0600 of a temp file
    with GraspDataset(path) as ds:
        assert (ds.num_scenes, ds.num_trials, ds.image_size) == (0, 0, (8, 9))
        assert len(ds.trials()) == 0 and list(ds.iter_scenes()) == []


def test_trial_table_helpers() -> None:
    _, trials = make_data(3)
    rows = [{name: getattr(trials, name)[k] for name in TRIAL_SPEC} for k in range(len(trials))]
    assert trial_tables_equal(TrialTable.from_rows(rows), trials)
    parts = [trials.select(slice(0, 5)), trials.select(slice(5, None))]
    assert trial_tables_equal(TrialTable.concat(parts), trials)
    picked = trials.select(trials.success)
    assert len(picked) == int(trials.success.sum()) and picked.success.all()
    with pytest.raises(ValueError, match="different lengths"):
        TrialTable(**{**{n: getattr(trials, n) for n in TRIAL_SPEC}, "theta": trials.theta[:-1]})


@pytest.mark.parametrize("change, error, message", [
    (lambda s, t: (s, t.with_scene_index(t.scene_index[::-1])), ValueError, "non-decreasing"),
    (lambda s, t: (s, TrialTable(**{**vars(t), "failure_reason": np.full(len(t), "missed")})), ValueError,
     "success"),
    (lambda s, t: (s, TrialTable(**{**vars(t), "action": t.action * 3})), ValueError, r"action.*\[-1, 1\]"),
    (lambda s, t: (s, TrialTable(**{**vars(t), "pixel": t.pixel + 100})), ValueError, "pixel"),
    (lambda s, t: (s, t.with_scene_index(7)), ValueError, "scene_index"),
])
def test_write_rejects_inconsistent_trials(tmp_path: Path, change, error, message) -> None:
    scenes, trials = make_data(3)
    scenes, trials = change(scenes, trials)
    with pytest.raises(error, match=message):
        write_dataset(tmp_path / "bad.h5", scenes, trials, ATTRS)
    assert not (tmp_path / "bad.h5").exists()


def test_scene_record_rejects_lossy_or_malformed_input() -> None:
    scene, _ = synthetic_scene(np.random.default_rng(0))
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


# ---------------------------------------------------------------------------------------------------- merge/split


def test_merge_select_split_keep_everything_and_split_by_scene(tmp_path: Path) -> None:
    scenes_a, trials_a = make_data(4, seed=1, objects=("box",))
    scenes_b, trials_b = make_data(6, seed=2, objects=("mug", "bar"))
    write_dataset(tmp_path / "a.h5", scenes_a, trials_a, {**ATTRS, "env_kwargs": {"object": "box", "robot": "g"}})
    write_dataset(tmp_path / "b.h5", scenes_b, trials_b, {**ATTRS, "env_kwargs": {"object": "mug", "robot": "g"}})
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
        again = split_dataset(tmp_path / "m.h5", {tmp_path / f"x{i}.h5": f for i, f in enumerate(outputs.values())},
                              seed=3)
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


# ---------------------------------------------------------------------------------------------------- bad files


@pytest.fixture
def good_file(tmp_path: Path) -> Path:
    scenes, trials = make_data(3)
    path = tmp_path / "good.h5"
    write_dataset(path, scenes, trials, ATTRS)
    return path


def corrupt_truncated(path: Path) -> str:
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    return "truncated"


def corrupt_random_bytes(path: Path) -> str:
    path.write_bytes(np.random.default_rng(0).integers(0, 256, 5000, dtype=np.uint8).tobytes())
    return "not a readable HDF5"


def corrupt_other_version(path: Path) -> str:
    with h5py.File(path, "r+") as f:
        f.attrs["schema_version"] = 2
    return "schema_version 2"


def corrupt_missing_dataset(path: Path) -> str:
    with h5py.File(path, "r+") as f:
        del f["/scenes/depth"]
    return "missing dataset /scenes/depth"


def corrupt_other_schema(path: Path) -> str:
    with h5py.File(path, "w") as f:
        f["images"] = np.zeros((2, 4, 4))
    return "not a grasp dataset"


def corrupt_wrong_shape(path: Path) -> str:
    with h5py.File(path, "r+") as f:
        del f["/trials/pixel"]
        f["/trials/pixel"] = np.zeros((12, 3), np.float32)
    return r"/trials/pixel has shape \(12, 3\)"


def corrupt_bad_scene_index(path: Path) -> str:
    with h5py.File(path, "r+") as f:
        f["/trials/scene_index"][0] = 99
    return "scene_index out of range"


@pytest.mark.parametrize("corrupt", [corrupt_truncated, corrupt_random_bytes, corrupt_other_version,
                                     corrupt_missing_dataset, corrupt_other_schema, corrupt_wrong_shape,
                                     corrupt_bad_scene_index])
def test_bad_files_raise_dataset_error_naming_file_and_problem(good_file: Path, corrupt) -> None:
    problem = corrupt(good_file)
    with pytest.raises(DatasetError, match=problem) as info:
        GraspDataset(good_file)
    assert str(good_file) in str(info.value) and info.value.path == good_file


def test_missing_file_and_corrupted_image_chunk(good_file: Path, tmp_path: Path) -> None:
    with pytest.raises(DatasetError, match="no such file"):
        GraspDataset(tmp_path / "absent.h5")
    with h5py.File(good_file, "r") as f:
        chunk = f["/scenes/rgb"].id.get_chunk_info(1)
    with open(good_file, "r+b") as fh:  # flip bytes inside scene 1's compressed rgb chunk
        fh.seek(chunk.byte_offset + chunk.size // 2)
        fh.write(b"\x00\xff\x00\xff")
    with GraspDataset(good_file) as ds:
        ds.scene(0)  # other scenes are fine
        with pytest.raises(DatasetError, match=r"/scenes/rgb\[1\]") as info:
            ds.scene(1)
        assert str(good_file) in str(info.value)
        with pytest.raises(DatasetError):
            ds.verify()


# ---------------------------------------------------------------------------------------------------- collection

HEIGHT, WIDTH, TRIALS_PER_SCENE, N_SCENES = 16, 20, 3, 40
COLLECTION = {"objects": ["box"], "trials": N_SCENES * TRIALS_PER_SCENE, "trials_per_scene": TRIALS_PER_SCENE,
              "seed": 7, "workers": 1, "policy": "quasi_random", "min_positives": 0}
WRITER_ATTRS = {**ATTRS, "image_height": HEIGHT, "image_width": WIDTH}


def scene_for(index: int, seed: int = 7) -> tuple[SceneRecord, TrialTable]:
    """Deterministic synthetic scene of a collection index (what a seeded collector would produce)."""
    return synthetic_scene(np.random.default_rng([seed, index]), index, HEIGHT, WIDTH, TRIALS_PER_SCENE)


# A collector in a subprocess: prints "ready <completed>" once the writer exists, then each index once stored.
WRITER_SCRIPT = r"""
import json, sys, time
sys.path.insert(0, {tests!r})
from test_dataset import COLLECTION, N_SCENES, WRITER_ATTRS, scene_for
from grasp_env.dataset import CollectionWriter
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
""".format(tests=str(Path(__file__).parent))


def start_writer(path: Path, delay: float = 0.0) -> subprocess.Popen:
    # A runner started in the background inherits SIGINT ignored; Ctrl-C tests need it at its default.
    return subprocess.Popen([sys.executable, "-c", WRITER_SCRIPT, str(path), str(delay)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, cwd=REPO,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))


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
        writer.add_scene(6, *synthetic_scene(np.random.default_rng(0), 6, HEIGHT + 1, WIDTH, 2))
    writer.close()  # not finalized: the file and the journal keep the scenes for the next run
    resumed = CollectionWriter(path, WRITER_ATTRS, COLLECTION)
    assert resumed.completed == {1, 2, 3}
    assert trial_tables_equal(resumed.stored_trials(), expected)
    assert resumed.finalize() == path
    with GraspDataset(path) as ds:
        assert ds.collection_indices.tolist() == [1, 2, 3] and ds.attrs["complete"] is True


# ---------------------------------------------------------------------------------------------------- drawing


def grey(height: int = 64, width: int = 64) -> np.ndarray:
    return np.full((height, width, 3), 128, dtype=np.uint8)


def colour_at(image: np.ndarray, u: float, v: float) -> tuple[int, ...]:
    return tuple(int(c) for c in image[int(np.floor(v)), int(np.floor(u))])


def coloured_near(image: np.ndarray, u: float, v: float, colour: tuple[int, int, int], radius: int = 1) -> bool:
    i, j = int(np.floor(v)), int(np.floor(u))
    patch = image[max(0, i - radius): i + radius + 1, max(0, j - radius): j + radius + 1].reshape(-1, 3)
    return bool((patch == colour).all(axis=1).any())


@pytest.mark.parametrize("theta", [0.0, np.pi / 2, np.pi / 4, -np.pi / 3, 2.0])
def test_draw_grasps_follows_theta_and_colours(theta: float) -> None:
    centre = np.array([32.5, 30.5])
    opening = 30.0
    axis = np.array([np.cos(theta), np.sin(theta)])  # from +u towards +v
    across = np.array([-axis[1], axis[0]])
    for success, colour in ((True, SUCCESS_RGB), (False, FAILURE_RGB)):
        image = draw_grasps(grey(), centre[None], np.array([theta]), np.array([success]), opening)
        assert image.shape == (64, 64, 3)
        for t in (-0.4, -0.2, 0.2, 0.4):  # along the jaw axis: drawn
            assert coloured_near(image, *(centre + t * opening * axis), colour), (theta, t)
        for end in (-0.5, 0.5):  # jaws: bars across the axis at both ends
            assert coloured_near(image, *(centre + end * opening * axis + 3 * across), colour)
        for t in (-0.4, -0.2, 0.2, 0.4):  # across the axis, away from the jaws: untouched
            assert colour_at(image, *(centre + t * opening * across)) == (128, 128, 128), (theta, t)
        other = FAILURE_RGB if success else SUCCESS_RGB
        assert not (image.reshape(-1, 3) == other).all(axis=1).any()
    same = draw_grasps(grey(), centre[None], np.array([theta + np.pi]), np.array([True]), opening)
    assert np.array_equal(same, draw_grasps(grey(), centre[None], np.array([theta]), np.array([True]), opening))


def test_draw_grasps_scale_and_input_checks() -> None:
    image = grey(20, 30)
    drawn = draw_grasps(image, np.array([[15.0, 10.0]]), np.array([0.0]), np.array([True]), 10.0, scale=3)
    assert drawn.shape == (60, 90, 3) and coloured_near(drawn, 15.0 * 3 + 12, 30.0, SUCCESS_RGB)
    assert np.array_equal(image, grey(20, 30))  # the input is not modified
    with pytest.raises(ValueError, match="pixels"):
        draw_grasps(image, np.zeros(2), np.zeros(1), np.array([True]), 5.0)
    with pytest.raises(TypeError, match="success"):
        draw_grasps(image, np.zeros((1, 2)), np.zeros(1), np.array([1]), 5.0)
    with pytest.raises(ValueError, match="rgb"):
        draw_grasps(image.astype(np.float32), np.zeros((1, 2)), np.zeros(1), np.array([True]), 5.0)


def test_opening_in_pixels_is_the_pinhole_projection() -> None:
    k = np.array([[200.0, 0, 32], [0, 100.0, 32], [0, 0, 1]])
    depth = np.full((64, 64), 0.5)
    px = opening_in_pixels(k, depth, np.array([[10.0, 10.0], [10.0, 10.0]]), np.array([0.0, np.pi / 2]), 0.085)
    assert np.allclose(px, [200 * 0.085 / 0.5, 100 * 0.085 / 0.5])


def test_contact_sheet_and_inspect_script(tmp_path: Path) -> None:
    scenes, trials = make_data(5, height=32, width=32, objects=("box", "mug"))
    path = tmp_path / "d.h5"
    write_dataset(path, scenes, trials, ATTRS)
    with GraspDataset(path) as ds:
        sheet = dataset_contact_sheet(ds, max_scenes=3, columns=2, scale=2, with_depth=True)
        assert sheet.shape[1] == 2 * 2 * 64 + 3 * 4 and sheet.shape[0] > 2 * 64
        assert (sheet.reshape(-1, 3) == SUCCESS_RGB).all(axis=1).any()
        assert (sheet.reshape(-1, 3) == FAILURE_RGB).all(axis=1).any()
        summary = summarize(ds)
    assert contact_sheet([grey(4, 4)] * 3, columns=2, pad=1).shape == (2 * 5 + 1, 2 * 5 + 1, 3)
    out = tmp_path / "sheet.png"
    run = subprocess.run([sys.executable, str(REPO / "scripts" / "inspect_dataset.py"), str(path), "--sheet",
                          str(out), "--max-scenes", "4"], capture_output=True, text=True, timeout=60)
    assert run.returncode == 0, run.stderr
    assert cv2.imread(str(out)) is not None
    for name in ("box", "mug"):
        expected = trials.success[np.isin(trials.scene_index, [i for i, s in enumerate(scenes)
                                                                if s.object_name == name])].mean()
        assert abs(summary["objects"][name]["success_ratio"] - expected) < 1e-12
        assert f"{expected:.3f}" in run.stdout
    assert f"{len(scenes)} scenes, {len(trials)} trials" in run.stdout
    for reason, count in zip(*np.unique(trials.failure_reason, return_counts=True)):
        assert f"{reason} {count}" in run.stdout
