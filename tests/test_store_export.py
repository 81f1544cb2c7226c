"""Exports of the store (grasp_env.store.export, scripts/export_dataset.py): an export loaded back with the
format's own library (minari, lerobot) equals the store trial by trial: images bit-exact, actions, rewards and
every piece of metadata; bad requests are refused and leave nothing behind."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from grasp_env.collection.collector import collect
from grasp_env.conventions import encode_depth, rgbd_observation
from grasp_env.store import GraspDataset, canonical_json, write_dataset
from grasp_env.store.export import ExportError, export_dataset
from grasp_env.testing import random_store_data

REPO = Path(__file__).resolve().parents[1]
LEROBOT_PYTHON = REPO / ".venv-lerobot" / "bin" / "python"
SIZE = 32  # Minari treats a uint8 Box of at least 32 x 32 as an image (and would JPEG-encode it)


@pytest.fixture(scope="module")
def store(tmp_path_factory) -> Path:
    """A small collection: 2 objects x 2 scenes x 2 trials (seed 5 has a success among the failures)."""
    path = tmp_path_factory.mktemp("store") / "grasps.h5"
    collect(path, ["bar", "box"], trials=4, trials_per_scene=2, seed=5, workers=0, image_size=SIZE, progress=False)
    return path


def store_trials(path: Path) -> list[dict]:
    """Every trial of the store, in order, with its scene (read with GraspDataset: the reference)."""
    with GraspDataset(path) as ds:
        trials = ds.trials()
        scenes = [ds.scene(row) for row in range(ds.num_scenes)]
        return [
            {
                "trial": i,
                "row": int(trials.scene_index[i]),
                "scene": scenes[trials.scene_index[i]],
                "collection_index": int(ds.collection_indices[trials.scene_index[i]]),
                **{
                    name: getattr(trials, name)[i]
                    for name in ("pixel", "theta", "action", "success", "grasp_pose", "failure_reason", "lift_height")
                },
            }
            for i in range(len(trials))
        ]


def exact(a, b) -> bool:
    a, b = np.asarray(a), np.asarray(b)
    return a.dtype == b.dtype and a.shape == b.shape and np.array_equal(a, b)


# ---------------------------------------------------------------------------------------------------- Minari


def test_a_minari_export_loads_with_minari_equals_the_store_and_recovers_the_env(store, tmp_path, monkeypatch):
    import minari

    out = tmp_path / "minari"
    run = subprocess.run(
        [
            sys.executable,
            str(REPO / "scripts" / "export_dataset.py"),
            str(store),
            "--format",
            "minari",
            "--out",
            "minari",
        ],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        timeout=300,
    )
    assert run.returncode == 0, run.stderr  # a relative --out too
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(out))
    dataset = minari.load_dataset("grasp-features/grasps-v0")
    expected = store_trials(store)
    assert dataset.total_episodes == len(expected) and dataset.total_steps == len(expected)
    assert dataset.observation_space.shape == (SIZE, SIZE, 4) and dataset.observation_space.dtype == np.uint8
    assert not dataset.storage.metadata["jpeg_encoding"]
    metadata = list(dataset.storage.get_episode_metadata(range(len(expected))))
    for want, episode, meta in zip(expected, dataset.iterate_episodes(), metadata):
        scene = want["scene"]
        observation = rgbd_observation(scene.rgb, scene.depth)
        assert exact(episode.observations, np.stack([observation, observation])), want["trial"]
        assert exact(episode.observations[0, ..., :3], scene.rgb)
        assert exact(episode.infos["depth"], np.stack([scene.depth, scene.depth]))
        assert exact(episode.infos["mask"], np.stack([scene.mask, scene.mask]))
        assert exact(episode.actions, want["action"][None])
        assert episode.rewards.tolist() == [float(want["success"])]
        assert episode.terminations.tolist() == [True] and episode.truncations.tolist() == [False]
        assert meta["seed"] == scene.seed
        assert {
            "object": meta["options"]["scene"]["object"],
            **{k: meta["options"]["scene"][k].tolist() for k in ("position", "orientation")},
        } == scene.scene
        assert meta["trial"] == want["trial"] and meta["scene_row"] == want["row"]
        assert meta["collection_index"] == want["collection_index"] and meta["object"] == scene.object_name
        assert meta["scene"] == canonical_json(scene.scene) and bool(meta["success"]) == want["success"]
        assert meta["failure_reason"] == want["failure_reason"]
        for key in ("pixel", "theta", "grasp_pose", "lift_height"):
            assert exact(meta[key], want[key]), key
        for key in ("object_pose", "intrinsics", "extrinsics"):
            assert exact(meta[key], getattr(scene, key)), key

    env = dataset.recover_environment()
    try:  # the recovered env replays a trial's scene from the episode's seed and options, bit for bit
        observation, info = env.reset(seed=int(metadata[-1]["seed"]), options=metadata[-1]["options"])
        assert exact(observation, dataset[len(expected) - 1].observations[0])
        assert exact(info["depth"], expected[-1]["scene"].depth)
    finally:
        env.close()


def test_export_refusals_name_the_problem_and_leave_nothing_behind(store, tmp_path):
    with pytest.raises(ExportError, match="format: expected one of"):
        export_dataset(store, "rlds", tmp_path / "x")
    taken = tmp_path / "taken"
    taken.mkdir()
    (taken / "keep.txt").write_text("mine")
    with pytest.raises(FileExistsError, match="exists"):
        export_dataset(store, "minari", taken)
    assert (taken / "keep.txt").read_text() == "mine"
    with pytest.raises(ExportError, match="dataset_id"):
        export_dataset(store, "minari", tmp_path / "bad_id", dataset_id="no version")
    # A store whose images the env cannot observe fails before any export is visible.
    scenes, trials = random_store_data(2, height=24, width=40)
    odd = tmp_path / "odd.h5"
    write_dataset(
        odd,
        scenes,
        trials,
        {"env_id": "GraspTuple-v0", "renderer": "tiny", "env_kwargs": {"objects": ["box"], "image_size": [32, 32]}},
    )
    with pytest.raises(ExportError, match=r"observes Box\(0, 255, \(32, 32, 4\)"):
        export_dataset(odd, "minari", tmp_path / "odd_export")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["odd.h5", "taken"]


# ---------------------------------------------------------------------------------------------------- LeRobot


def test_lerobot_needs_its_extra_and_says_where_to_get_it(store, tmp_path):
    try:
        import lerobot  # noqa: F401
    except ImportError:
        pass
    else:
        pytest.skip("lerobot is importable here; the message is for interpreters without it")
    with pytest.raises(ImportError, match=r"grasp-features\[lerobot\].*\.venv-lerobot"):
        export_dataset(store, "lerobot", tmp_path / "lerobot")
    assert not (tmp_path / "lerobot").exists()


@pytest.mark.slow
def test_a_lerobot_export_loads_with_lerobot_and_equals_the_store(store, tmp_path):
    if not LEROBOT_PYTHON.exists():
        message = f"{LEROBOT_PYTHON} is missing: `bash scripts/setup.sh` makes it (the lerobot venv)"
        if os.environ.get("CI"):
            pytest.fail(message)
        pytest.skip(message)
    out, dump = tmp_path / "lerobot", tmp_path / "frames.npz"
    for command in (
        [str(REPO / "scripts" / "export_dataset.py"), str(store), "--format", "lerobot", "--out", str(out)],
        [str(REPO / "tests" / "lerobot_readback.py"), str(out), "grasp-features/grasps", str(dump)],
    ):
        run = subprocess.run([str(LEROBOT_PYTHON), *command], capture_output=True, text=True, cwd=REPO, timeout=300)
        assert run.returncode == 0, run.stderr[-3000:]
    frames = np.load(dump)
    expected = store_trials(store)
    n = len(expected)
    assert int(frames["num_episodes"]) == n and frames["episode_index"].tolist() == list(range(n))
    assert frames["frame_index"].tolist() == [0] * n
    for i, want in enumerate(expected):
        scene = want["scene"]
        assert exact(frames["observation.images.rgb"][i], scene.rgb), i
        assert exact(frames["observation.images.depth"][i], np.repeat(encode_depth(scene.depth)[..., None], 3, -1))
        assert exact(frames["observation.depth"][i], scene.depth)
        assert exact(frames["observation.images.mask"][i], np.repeat(scene.mask[..., None], 3, -1))
        assert exact(frames["action"][i], want["action"])
        assert frames["next.reward"][i] == np.float32(want["success"]) and frames["next.done"][i]
        assert frames["next.success"][i] == want["success"]
        assert exact(frames["grasp.pixel"][i], want["pixel"])
        assert frames["grasp.theta"][i] == want["theta"] and frames["grasp.lift_height"][i] == want["lift_height"]
        assert exact(frames["grasp.pose"][i], want["grasp_pose"])
        assert frames["grasp.failure_reason"][i] == want["failure_reason"]
        assert frames["object.name"][i] == scene.object_name and frames["task"][i] == f"grasp the {scene.object_name}"
        assert exact(frames["object.pose"][i], scene.object_pose)
        assert frames["scene.seed"][i] == scene.seed and frames["scene.row"][i] == want["row"]
        assert frames["scene.collection_index"][i] == want["collection_index"]
        assert frames["scene.json"][i] == canonical_json(scene.scene) and frames["trial.index"][i] == i
        assert exact(frames["camera.intrinsics"][i], scene.intrinsics)
        assert exact(frames["camera.extrinsics"][i], scene.extrinsics)
