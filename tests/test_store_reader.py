"""Tests of grasp_env.store.reader: the reader after fork and pickling, and bad files raising DatasetError."""

from __future__ import annotations

import json
import multiprocessing
import pickle
from pathlib import Path

import h5py
import numpy as np
import pytest
from store_helpers import STORE_ATTRS

from grasp_env.store import (
    TRIAL_SPEC,
    DatasetError,
    GraspDataset,
    scene_records_equal,
    trial_tables_equal,
    write_dataset,
)
from grasp_env.testing import random_store_data


def _first_scene_rgb(ds: GraspDataset, queue) -> None:
    queue.put(ds.scene(1).rgb)


def test_reader_works_after_fork_and_pickles_by_path(tmp_path: Path) -> None:
    scenes, trials = random_store_data(2)
    write_dataset(tmp_path / "d.h5", scenes, trials, STORE_ATTRS)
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


@pytest.fixture
def good_file(tmp_path: Path) -> Path:
    scenes, trials = random_store_data(3)
    path = tmp_path / "good.h5"
    write_dataset(path, scenes, trials, STORE_ATTRS)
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
        f.attrs["schema_version"] = 99
    return "schema_version 99 is not supported"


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


@pytest.mark.parametrize(
    "corrupt",
    [
        corrupt_truncated,
        corrupt_random_bytes,
        corrupt_other_version,
        corrupt_missing_dataset,
        corrupt_other_schema,
        corrupt_wrong_shape,
        corrupt_bad_scene_index,
    ],
)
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


def test_a_schema_v1_file_written_with_h5py_alone_reads_exactly(tmp_path: Path) -> None:
    """The on-disk layout is the contract: a file laid out as grasp_env.store.schema documents it, written
    without the store's writer (no compression, h5py's default chunking), reads back every value."""
    scenes, trials = random_store_data(2, height=6, width=5, trials_per_scene=3, objects=("box", "tasse à café"))
    attrs = {
        "env_id": "GraspTuple-v0",
        "env_kwargs": {"robot": "gripper", "noise": [0.1]},
        "renderer": "tiny",
        "image_height": 6,
        "image_width": 5,
        "package_version": "0.1.0",
        "created": "2024-05-01T12:00:00+00:00",
        "collection": {"seed": 3},
        "complete": True,
        "sources": [{"env_id": "GraspTuple-v0", "file": "a.h5"}],
    }

    def utf8(values) -> np.ndarray:
        encoded = [v.encode("utf-8") for v in values]
        return np.array(encoded, dtype=h5py.string_dtype("utf-8", max(len(e) for e in encoded)))

    path = tmp_path / "v1.h5"
    with h5py.File(path, "w") as f:
        f.attrs["schema"], f.attrs["schema_version"] = "grasp_features.dataset", 1
        for key, value in attrs.items():
            f.attrs[key] = json.dumps(value) if isinstance(value, (dict, list)) else value
        f.attrs["json_attrs"] = json.dumps(["collection", "env_kwargs", "sources"])
        group = f.create_group("scenes")
        for name, dtype in (
            ("rgb", np.uint8),
            ("depth", np.float32),
            ("mask", np.uint8),
            ("intrinsics", np.float64),
            ("extrinsics", np.float64),
            ("object_pose", np.float64),
            ("seed", np.int64),
        ):
            group[name] = np.stack([np.asarray(getattr(s, name), dtype=dtype) for s in scenes])
        group["object_name"] = utf8([s.object_name for s in scenes])
        group["scene"] = utf8([json.dumps(s.scene) for s in scenes])
        group["collection_index"] = np.array([5, 9], dtype=np.int64)
        group["source"] = np.zeros(2, dtype=np.int64)
        group = f.create_group("trials")
        for name in TRIAL_SPEC:
            values = getattr(trials, name)
            group[name] = utf8(values.tolist()) if values.dtype.kind == "U" else values
    with GraspDataset(path) as ds:
        assert {k: ds.attrs[k] for k in attrs} == attrs
        assert ds.collection_indices.tolist() == [5, 9] and ds.sources == attrs["sources"]
        assert trial_tables_equal(ds.trials(), trials)
        for i, scene in enumerate(scenes):
            assert scene_records_equal(ds.scene(i), scene)
