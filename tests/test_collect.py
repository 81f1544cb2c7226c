"""Tests of the collector (grasp_env.collection.collector, scripts/collect.py): exact round trip and replay, determinism
for any number of workers, SIGKILL/Ctrl-C of a real collector then resume, class balance, refusals."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from grasp_env.collection.collector import CollectionPlan, WorkerCrashed, collect, scene_seeds
from grasp_env.collection.policies import QuasiRandomPolicy
from grasp_env.envs.grasp_tuple import GraspTupleEnv
from grasp_env.objects import object_names
from grasp_env.store import (
    CollectionMismatchError,
    GraspDataset,
    identity,
    parts_dir,
    scene_records_equal,
    trial_tables_equal,
)

REPO = Path(__file__).resolve().parents[1]
SIZE = 64
# The run that the interruption tests kill and resume: 2 objects x 30 scenes of 3 trials.
KILL_ARGS = {"objects": ["bar", "box"], "trials": 90, "trials_per_scene": 3, "seed": 5}


def assert_same_content(path_a: Path, path_b: Path) -> None:
    """Both files complete, with the same defining attributes, scenes and trials (creation times may differ)."""
    with GraspDataset(path_a) as a, GraspDataset(path_b) as b:
        assert a.attrs["complete"] and b.attrs["complete"]
        assert identity(a.attrs) == identity(b.attrs)
        assert np.array_equal(a.collection_indices, b.collection_indices)
        assert trial_tables_equal(a.trials(), b.trials())
        assert a.num_scenes == b.num_scenes
        for i in range(a.num_scenes):
            assert scene_records_equal(a.scene(i), b.scene(i)), f"scene {i} differs"


def run_collect(path: Path, workers: int = 0, **overrides) -> dict:
    args = {"objects": ["bar", "box"], "trials": 12, "trials_per_scene": 3, "seed": 1, **overrides}
    return collect(path, workers=workers, image_size=SIZE, progress=False, **args).summary


def script_command(path: Path, workers: int = 2) -> list[str]:
    return [
        sys.executable,
        str(REPO / "scripts" / "collect.py"),
        "--objects",
        *KILL_ARGS["objects"],
        "--trials",
        str(KILL_ARGS["trials"]),
        "--trials-per-scene",
        str(KILL_ARGS["trials_per_scene"]),
        "--seed",
        str(KILL_ARGS["seed"]),
        "--workers",
        str(workers),
        "--image-size",
        str(SIZE),
        "--out",
        str(path),
        "--no-progress",
    ]


def descendants(pid: int) -> set[int]:
    """Process ids below ``pid`` (from /proc)."""
    parents = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                with open(f"/proc/{entry}/stat") as stat:
                    parents[int(entry)] = int(stat.read().rsplit(")", 1)[1].split()[1])
            except (OSError, IndexError, ValueError):
                continue
    found, frontier = set(), {pid}
    while frontier:
        frontier = {child for child, parent in parents.items() if parent in frontier} - found
        found |= frontier
    return found


def stored_scene_count(path: Path) -> int:
    """Scenes in the file plus those journaled beside it (a journal part holds one or more)."""
    journal = parts_dir(path)
    parts = 0
    for part in journal.glob("*.npz") if journal.exists() else ():
        try:
            with np.load(part) as z:
                parts += np.atleast_1d(z["index"]).size
        except (OSError, ValueError, KeyError):  # gone (a snapshot took it in) or being replaced
            continue
    if not path.exists():
        return parts
    try:
        with GraspDataset(path) as ds:
            return ds.num_scenes + parts
    except Exception:
        return parts


@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> Path:
    """An uninterrupted run of KILL_ARGS, in this process."""
    path = tmp_path_factory.mktemp("reference") / "reference.h5"
    collect(path, workers=0, image_size=SIZE, progress=False, **KILL_ARGS)
    return path


# ---------------------------------------------------------------------------------------------------- content


def test_a_small_collection_of_every_object_round_trips_and_replays_exactly(tmp_path):
    seed = 11
    summary = collect(
        tmp_path / "all.h5", "all", trials=2, trials_per_scene=2, seed=seed, workers=0, image_size=SIZE, progress=False
    ).summary
    names = object_names()
    policy = QuasiRandomPolicy()
    with GraspDataset(tmp_path / "all.h5") as ds:
        assert ds.attrs["complete"] and ds.num_scenes == len(names) and ds.num_trials == 2 * len(names)
        assert ds.attrs["env_kwargs"] == {
            "objects": list(names),
            "robot": "gripper",
            "image_size": [SIZE, SIZE],
            "renderer": "tiny",
        }
        assert ds.attrs["collection"]["policy"] == policy.describe()
        assert ds.object_names.tolist() == list(names)  # scene i shows objects[i % n]
        for row in range(ds.num_scenes):
            scene, trials = ds.scene(row), ds.trials_for_scene(row)
            index = int(ds.collection_indices[row])
            assert index == row and (trials.scene_index == row).all()
            env_seed, rng = scene_seeds(seed, index)
            assert scene.seed == env_seed
            env = GraspTupleEnv(objects=[names[index]], robot="gripper", image_size=SIZE)
            try:
                _, info = env.reset(seed=env_seed)
                assert info["scene"] == scene.scene
                for t in range(len(trials)):
                    observation, info = env.reset(options={"scene": scene.scene})
                    if t == 0:  # the stored scene is what the env showed, bit for bit
                        assert np.array_equal(observation[..., :3], scene.rgb)
                        for key in ("depth", "mask", "intrinsics", "extrinsics", "object_pose"):
                            stored = getattr(scene, key)
                            assert info[key].dtype == stored.dtype and np.array_equal(info[key], stored), key
                        assert info["object"] == scene.object_name
                    action = policy(observation, info, rng)
                    assert np.array_equal(action, trials.action[t])
                    out = env.step(action)[4]
                    assert np.array_equal(out["pixel"], trials.pixel[t]) and out["theta"] == trials.theta[t]
                    assert out["is_success"] == trials.success[t] and out["failure_reason"] == trials.failure_reason[t]
                    assert np.array_equal(out["grasp_pose"], trials.grasp_pose[t])
                    assert np.float32(out["lift_height"]) == trials.lift_height[t]
            finally:
                env.close()
        for name in names:
            row = summary["objects"][name]
            sel = ds.object_names[ds.trials().scene_index] == name
            assert row["trials"] == sel.sum() == 2 and row["successes"] == ds.trials().success[sel].sum()


@pytest.mark.slow
def test_same_seed_gives_the_same_file_for_any_number_of_workers(tmp_path):
    run_collect(tmp_path / "w2.h5", workers=2)
    run_collect(tmp_path / "w2_again.h5", workers=2)
    run_collect(tmp_path / "w1.h5", workers=1)
    assert_same_content(tmp_path / "w2.h5", tmp_path / "w2_again.h5")
    assert_same_content(tmp_path / "w2.h5", tmp_path / "w1.h5")
    run_collect(tmp_path / "seed2.h5", workers=0, seed=2)
    with GraspDataset(tmp_path / "w1.h5") as a, GraspDataset(tmp_path / "seed2.h5") as b:
        assert not np.array_equal(a.trials().action, b.trials().action)
        assert a.scene(0).scene != b.scene(0).scene


def test_scene_plan_cycles_objects_and_gives_the_remainder_to_the_last_base_scene():
    plan = CollectionPlan(("a", "b", "c"), trials=10, trials_per_scene=4)
    assert plan.base_scenes == 3 and plan.base_indices() == list(range(9))
    for obj in range(3):
        indices = [plan.index_of(obj, k) for k in range(plan.base_scenes)]
        assert [plan.object_of(i) for i in indices] == [obj] * 3
        assert [plan.trials_in(i) for i in indices] == [4, 4, 2]
    assert plan.is_extra(plan.index_of(1, 3)) and plan.trials_in(plan.index_of(1, 3)) == 4


# ---------------------------------------------------------------------------------------------------- interruptions


@pytest.mark.slow
def test_sigkill_of_the_collector_then_resume_equals_an_uninterrupted_run(tmp_path, reference):
    path = tmp_path / "killed.h5"
    proc = subprocess.Popen(script_command(path), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 60
        while stored_scene_count(path) < 4 and time.monotonic() < deadline and proc.poll() is None:
            time.sleep(0.02)
        workers = descendants(proc.pid)
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == -signal.SIGKILL, "the collector finished before it was killed"
    stored = stored_scene_count(path)
    assert 4 <= stored < 60, stored
    # Its workers notice that the collector is gone and exit.
    deadline = time.monotonic() + 15
    while any(os.path.exists(f"/proc/{pid}") and _not_zombie(pid) for pid in workers) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not any(os.path.exists(f"/proc/{pid}") and _not_zombie(pid) for pid in workers), "orphaned workers"
    with GraspDataset(path) as ds:  # the killed run's file opens
        assert not ds.attrs["complete"]
    resumed = subprocess.run(script_command(path), capture_output=True, text=True, timeout=120)
    assert resumed.returncode == 0, resumed.stderr
    assert f"{stored} scenes were already stored" in resumed.stdout
    assert_same_content(path, reference)


def _not_zombie(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as stat:
            return stat.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


@pytest.mark.slow
def test_ctrl_c_writes_the_complete_scenes_and_a_rerun_finishes(tmp_path, reference):
    path = tmp_path / "interrupted.h5"
    # Its own session, so that the SIGINT goes to the whole group, as a terminal's Ctrl-C does.
    # A runner started in the background inherits SIGINT ignored; a Ctrl-C test needs it at its default.
    proc = subprocess.Popen(
        script_command(path),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    deadline = time.monotonic() + 60
    while stored_scene_count(path) < 4 and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.02)
    os.killpg(proc.pid, signal.SIGINT)
    _, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130, stderr
    assert "rerun the same command to resume" in stderr
    with GraspDataset(path) as ds:
        assert not ds.attrs["complete"] and 4 <= ds.num_scenes < 60
        assert (ds.collection_indices == np.sort(ds.collection_indices)).all()
    assert not parts_dir(path).exists()  # everything complete is in the file itself
    collect(path, workers=1, image_size=SIZE, progress=False, **KILL_ARGS)
    assert_same_content(path, reference)


def test_a_crashing_worker_is_reported_with_its_scene(tmp_path):
    with pytest.raises(WorkerCrashed, match=r"SIGKILL.*scene 0 \(object 'bar'"):
        run_collect(tmp_path / "crash.h5", workers=1, objects=["bar"], policy=SuicidalPolicy())


@dataclass(frozen=True)
class SuicidalPolicy:
    """Kills its own process, as a segfault in the simulator would."""

    def __call__(self, observation, info, rng):
        os.kill(os.getpid(), signal.SIGKILL)

    def describe(self) -> dict:
        return {"name": "suicidal"}


# ---------------------------------------------------------------------------------------------------- resume, refusals


def test_a_rerun_of_a_finished_collection_adds_nothing_and_other_arguments_are_refused(tmp_path):
    path = tmp_path / "done.h5"
    run_collect(path)
    before = path.read_bytes()
    again = run_collect(path)
    assert again["new_trials"] == 0 and again["resumed_scenes"] == 8
    with pytest.raises(CollectionMismatchError, match="trials"):
        run_collect(path, trials=13)
    with pytest.raises(CollectionMismatchError, match="seed"):
        run_collect(path, seed=4)
    assert path.read_bytes() == before


def test_the_collect_script_passes_its_box_method_to_the_policy(tmp_path):
    args = [
        "--objects",
        "bar",
        "--trials",
        "2",
        "--trials-per-scene",
        "2",
        "--seed",
        "4",
        "--workers",
        "0",
        "--image-size",
        str(SIZE),
        "--no-progress",
    ]
    run = subprocess.run(
        [
            sys.executable,
            str(REPO / "scripts" / "collect.py"),
            *args,
            "--box-method",
            "selective_search",
            "--out",
            str(tmp_path / "ss.h5"),
        ],
        capture_output=True,
        text=True,
    )
    assert run.returncode == 0, run.stderr
    collect(
        tmp_path / "direct.h5",
        ["bar"],
        trials=2,
        trials_per_scene=2,
        seed=4,
        workers=0,
        image_size=SIZE,
        progress=False,
        policy=QuasiRandomPolicy(box_method="selective_search"),
    )
    with GraspDataset(tmp_path / "ss.h5") as ds:
        assert ds.attrs["collection"]["policy"] == QuasiRandomPolicy(box_method="selective_search").describe()
    assert_same_content(tmp_path / "ss.h5", tmp_path / "direct.h5")


def test_bad_arguments_are_refused(tmp_path):
    for overrides, error, message in [
        ({"trials": 0}, ValueError, "trials"),
        ({"trials_per_scene": 1.5}, ValueError, "trials_per_scene"),
        ({"seed": -1}, ValueError, "seed"),
        ({"objects": [3]}, TypeError, "objects"),
        ({"objects": ["vase"]}, ValueError, "vase"),
        ({"robot": "arm"}, ValueError, "robot"),
        ({"min_positives": -2}, ValueError, "min_positives"),
    ]:
        with pytest.raises(error, match=message):
            run_collect(tmp_path / "bad.h5", **overrides)
    with pytest.raises(ValueError, match="workers"):
        run_collect(tmp_path / "bad.h5", workers=-1)
    assert not (tmp_path / "bad.h5").exists()


# ---------------------------------------------------------------------------------------------------- class balance


def positives_per_scene(path: Path) -> tuple[np.ndarray, np.ndarray]:
    with GraspDataset(path) as ds:
        trials = ds.trials()
        return ds.collection_indices.copy(), np.bincount(trials.scene_index, trials.success, ds.num_scenes)


@pytest.mark.slow
def test_min_positives_adds_the_fewest_extra_scenes_the_same_for_any_workers(tmp_path):
    # balance_threshold=1 makes any ratio "low"; 4 base trials of the box hold fewer than 4 successes.
    args = {
        "objects": ["box"],
        "trials": 4,
        "trials_per_scene": 2,
        "seed": 3,
        "min_positives": 4,
        "balance_threshold": 1.0,
        "max_extra_scenes": 40,
    }
    summary = run_collect(tmp_path / "w0.h5", workers=0, **args)
    row = summary["objects"]["box"]
    assert row["base_trials"] == 4 and row["base_successes"] < 4 and row["extra_scenes"] > 0
    indices, positives = positives_per_scene(tmp_path / "w0.h5")
    assert indices.tolist() == list(range(2 + row["extra_scenes"]))  # extras continue the box's scene numbers
    assert positives.sum() >= 4 > positives[:-1].sum()  # the last extra is the one that reached min_positives
    assert row["successes"] == positives.sum() and "reached min_positives=4" in row["balance"]
    run_collect(tmp_path / "w2.h5", workers=2, **args)  # speculative extras beyond the stop are dropped
    assert_same_content(tmp_path / "w0.h5", tmp_path / "w2.h5")


def test_extra_scenes_stop_at_the_cap_and_need_a_low_ratio(tmp_path):
    capped = run_collect(
        tmp_path / "capped.h5",
        objects=["box"],
        trials=4,
        trials_per_scene=2,
        min_positives=1000,
        balance_threshold=1.0,
        max_extra_scenes=2,
    )
    assert capped["objects"]["box"]["extra_scenes"] == 2 and capped["scenes"] == 4
    assert "cap of 2 extra scenes" in capped["objects"]["box"]["balance"]
    off = run_collect(
        tmp_path / "off.h5",
        objects=["box"],
        trials=4,
        trials_per_scene=2,
        min_positives=1000,
        balance_threshold=0.0,
        max_extra_scenes=2,
    )
    assert off["objects"]["box"]["extra_scenes"] == 0 and off["scenes"] == 2
