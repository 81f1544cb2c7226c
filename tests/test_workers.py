"""Tests of the worker pool (grasp_env.collection.workers) on both backends, the Ray one on a local 2-CPU cluster
started here: the collection file is byte-identical for either backend and any worker count; a worker SIGKILLed
mid-scene has its scenes run again and the file is still the same; a job's exception is not retried; each
worker keeps one env per env spec; evaluation gives the outcomes of one process; bad backends are refused."""

from __future__ import annotations

import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from worker_helpers import EnvProbe, FixedClock, KillingPolicy, import_ray, ray_runtime_env

import grasp_env.collection.ray_pool
import grasp_env.collection.workers
import grasp_env.store.attrs
from grasp_env.collection.collector import SceneJob, collect
from grasp_env.collection.policies import QuasiRandomPolicy
from grasp_env.collection.pool import EnvSpec, JobFailed, run_all
from grasp_env.collection.spec import CollectionSpec
from grasp_env.collection.workers import check_backend, local_workers, open_pool
from grasp_env.errors import UserError

REPO = Path(__file__).resolve().parents[1]
SIZE = 64
#: 2 objects x 3 base scenes of 3 trials, and extra scenes (balance_threshold=1 makes every ratio low).
ARGS = {
    "objects": ["bar", "box"],
    "trials": 9,
    "trials_per_scene": 3,
    "seed": 7,
    "min_positives": 3,
    "balance_threshold": 1.0,
    "max_extra_scenes": 2,
    "image_size": SIZE,
}


@pytest.fixture(scope="module")
def ray_cluster():
    """A local Ray cluster of 2 CPUs for this module; its workers import the test modules (the jobs and
    policies they are sent)."""
    ray = import_ray()
    ray.init(address="local", num_cpus=2, include_dashboard=False, log_to_driver=False, runtime_env=ray_runtime_env())
    yield ray
    ray.shutdown()


@pytest.fixture(params=["local", "ray"])
def backend(request) -> str:
    if request.param == "ray":
        request.getfixturevalue("ray_cluster")
    return request.param


@pytest.fixture
def fixed_clock(monkeypatch):
    monkeypatch.setattr(grasp_env.store.attrs, "datetime", FixedClock)


@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> bytes:
    """The bytes of ARGS's file collected in this process (workers=0) at the fixed creation time."""
    path = tmp_path_factory.mktemp("reference") / "reference.h5"
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(grasp_env.store.attrs, "datetime", FixedClock)
        collect(path, workers=0, progress=False, **ARGS)
    return path.read_bytes()


@pytest.mark.slow
def test_the_file_is_byte_identical_for_either_backend_and_any_worker_count(backend, reference, tmp_path, fixed_clock):
    for workers in (1, 2):
        path = tmp_path / f"{backend}_{workers}.h5"
        summary = collect(path, workers=workers, backend=backend, progress=False, **ARGS).summary
        assert summary["backend"] == backend and summary["retried"] == []
        assert summary["pool"]["items"] >= summary["scenes"]  # speculative extras may be dropped
        assert path.read_bytes() == reference, f"{backend} with {workers} workers"


@pytest.mark.slow
def test_a_worker_killed_mid_scene_has_its_scenes_run_again_and_nothing_is_lost(
    backend, reference, tmp_path, fixed_clock
):
    marker = tmp_path / "killed"
    # The 5th grasp in a worker is the 2nd trial of its 2nd scene.
    policy = KillingPolicy(str(marker), kill_at=5)
    summary = collect(tmp_path / "killed.h5", workers=2, backend=backend, policy=policy, progress=False, **ARGS).summary
    assert marker.exists(), "no worker was killed"
    running = [r for r in summary["retried"] if r["reason"].endswith("while running it")]
    assert len(running) == 1 and running[0]["item"].startswith("scene ")
    assert all("died" in r["reason"] for r in summary["retried"])
    if backend == "local":
        assert "killed by SIGKILL" in running[0]["reason"]
    assert (tmp_path / "killed.h5").read_bytes() == reference  # every scene once, as without the fault


def test_a_job_that_raises_fails_the_run_with_its_traceback_and_is_not_retried():
    job = SceneJob(
        objects=("bar",), seed=0, robot="gripper", image_size=(32, 32), renderer="tiny", policy=QuasiRandomPolicy()
    )
    with open_pool(1) as pool:
        pool.submit(0, job, (0, 3, 1), "scene 0 of object 3")  # there is no object 3
        with pytest.raises(JobFailed, match=r"(?s)scene 0 of object 3 failed in worker \d+.*IndexError"):
            while pool.in_flight:
                pool.wait()
        assert pool.retries == []


@pytest.mark.slow
def test_a_job_that_raises_on_ray_fails_the_run_with_its_traceback(ray_cluster):
    job = SceneJob(
        objects=("bar",), seed=0, robot="gripper", image_size=(32, 32), renderer="tiny", policy=QuasiRandomPolicy()
    )
    with open_pool(1, "ray") as pool:
        with pytest.raises(JobFailed, match=r"(?s)scene 0 of object 3 failed in Ray actor pid \d+.*IndexError"):
            run_all(pool, job, [(0, 3, 1)], ["scene 0 of object 3"])
        assert pool.retries == []


@pytest.mark.slow
def test_each_worker_keeps_one_env_per_spec_across_items(backend):
    bar = EnvSpec.of("grasp_env:GraspTuple-v0", {"objects": ["bar"], "image_size": 32})
    box = EnvSpec.of("grasp_env:GraspTuple-v0", {"objects": ["box"], "image_size": 32})
    with open_pool(2, backend) as pool:
        results, stats = run_all(pool, EnvProbe(bar), list(range(6)))
        more, _ = run_all(pool, EnvProbe(box), list(range(6, 12)))
    assert [r[0] for r in results + more] == list(range(12))  # in the order of the items
    assert stats.items == 6 and stats.worker_cpu_s > 0
    envs = {}
    for (_, pid, env, count), spec in zip(results + more, [bar] * 6 + [box] * 6):
        assert envs.setdefault((pid, spec), env) == env, "a worker built a second env for the same spec"
        assert count <= 2
    assert len({pid for pid, _ in envs}) <= 2


@pytest.mark.slow
def test_evaluation_on_ray_gives_the_outcomes_of_one_process(ray_cluster):
    import learners.evaluation.closed_loop as ev

    kwargs = {"robot": "gripper", "image_size": 32}
    scenes = ev.make_heldout_scenes(["bar", "box"], 2, seed=4, env_kwargs=kwargs)
    actions = ev.policy_actions(QuasiRandomPolicy(), scenes, 4, seed=3)
    with ev.TrialRunner({**kwargs, "objects": ["bar", "box"]}, workers=0) as runner:
        serial = runner.run(scenes, actions, 4, stop_at_success=False)
    with ev.TrialRunner({**kwargs, "objects": ["bar", "box"]}, workers=2, backend="ray") as runner:
        remote = runner.run(scenes, actions, 4, stop_at_success=False)
        assert runner.retries == [] and runner.trials_run == 16
    assert [o.to_dict() for o in remote] == [o.to_dict() for o in serial]


@pytest.mark.slow
def test_a_ray_pool_whose_actors_find_no_free_cpu_says_so_and_starts_when_one_frees(ray_cluster, monkeypatch):
    probe = EnvProbe(EnvSpec.of("grasp_env:GraspTuple-v0", {"objects": ["bar"], "image_size": 32}))
    holder = open_pool(2, "ray")
    try:
        run_all(holder, probe, [0, 1])  # its two actors are up and hold both CPUs
        monkeypatch.setattr(grasp_env.collection.ray_pool, "RAY_START_WARNING_S", 0.5)
        with open_pool(1, "ray") as waiting:
            waiting.submit(0, probe, 7, "probe 7")
            with pytest.warns(UserWarning, match=r"none of the 1 Ray actors started .* 0 of 2 CPUs free"):
                for _ in range(3):
                    assert waiting.wait(timeout=0.5) == []
            holder.close()
            finished = []
            while not finished:
                finished = waiting.wait()
            assert finished[0].tag == 0 and finished[0].result[0] == 7
    finally:
        holder.close()


def test_backends_addresses_and_workers_that_do_not_go_together_are_refused():
    check_backend("local", None, 0)
    check_backend("ray", "auto", 4)
    for args, message in [
        (("slurm", None, 2), "backend: expected one of"),
        (("local", "auto", 2), "only the ray backend joins a cluster"),
        (("ray", "", 2), "address: expected a Ray address"),
        (("ray", None, 0), "the ray backend needs workers >= 1"),
    ]:
        with pytest.raises(ValueError, match=message):
            check_backend(*args)
    with pytest.raises(ValueError, match="backend"):
        CollectionSpec(backend="threads")
    assert CollectionSpec(backend="ray", address="auto").content() == CollectionSpec().content()
    with pytest.raises(ValueError, match="workers"):
        open_pool(-1)
    with pytest.raises(TypeError, match="JSON-able"):
        EnvSpec.of("grasp_env:GraspTuple-v0", {"objects": [object()]})
    assert EnvSpec.of("x", {"image_size": np.int64(32)}).kwargs == {"image_size": 32}


def test_collect_script_refuses_an_address_without_the_ray_backend(tmp_path):
    done = subprocess.run(
        [
            sys.executable,
            str(REPO / "scripts" / "collect.py"),
            "--objects",
            "bar",
            "--trials",
            "2",
            "--address",
            "auto",
            "--out",
            str(tmp_path / "x.h5"),
            "--no-progress",
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode != 0 and "only the ray backend joins a cluster" in done.stderr
    assert not (tmp_path / "x.h5").exists()


def test_reproduce_passes_the_backend_down_to_the_collection_and_the_evaluation():
    def run(*flags: str) -> subprocess.CompletedProcess:
        return subprocess.run(
            [sys.executable, str(REPO / "scripts" / "reproduce.py"), "--preset", "tiny", *flags, "--data-only"],
            capture_output=True,
            text=True,
            timeout=120,
        )

    # The tiny preset runs in this process (workers 0): the ray backend needs workers, in either section.
    done = run("--backend", "ray")
    assert done.returncode == 2 and "data: workers: the ray backend needs workers >= 1" in done.stderr
    done = run("--address", "auto", "--workers", "2")
    assert done.returncode == 2 and "only the ray backend joins a cluster" in done.stderr


def closed_local_port() -> int:
    """A port of 127.0.0.1 that nothing listens on (bound, then released)."""
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


class NoRay:
    """A stand-in for the ray module whose init must never be reached."""

    def init(self, **kwargs):
        raise AssertionError(f"ray.init was called with {kwargs}")


def test_a_ray_address_is_host_port_auto_or_local_and_anything_else_is_refused():
    parse = grasp_env.collection.ray_pool.parse_address
    assert parse("auto") is None and parse("local") is None
    assert parse("10.0.0.5:6379") == ("10.0.0.5", 6379)
    assert parse("ray://head:10001") == ("head", 10001)
    assert parse("[::1]:6379") == ("::1", 6379)
    for bad in ("foo", "host:notaport", ":6379", "host:", "host:0", "host:70000", ""):
        with pytest.raises(UserError, match=rf"^address: expected a Ray address: .*, got {bad!r}$"):
            check_backend("ray", bad, 2)


def test_joining_a_cluster_nobody_serves_fails_in_seconds_without_calling_ray(monkeypatch):
    port = closed_local_port()
    started = time.monotonic()
    with pytest.raises(UserError, match=rf"^cannot reach the Ray cluster at 127.0.0.1:{port} \(connection refused\)"):
        grasp_env.collection.ray_pool.join_cluster(NoRay(), f"127.0.0.1:{port}", {})
    # 'auto' takes RAY_ADDRESS first: probed the same way.
    monkeypatch.setenv("RAY_ADDRESS", f"127.0.0.1:{port}")
    with pytest.raises(UserError, match=rf"cannot reach the Ray cluster at auto \(127.0.0.1:{port}\)"):
        grasp_env.collection.ray_pool.join_cluster(NoRay(), "auto", {})
    assert time.monotonic() - started < grasp_env.collection.ray_pool.PROBE_TIMEOUT_S


def test_auto_with_no_cluster_on_this_machine_says_so(monkeypatch):
    import_ray()
    import ray._private.services

    def nothing_running(address, temp_dir):  # what Ray raises when it finds no cluster here
        raise ConnectionError("Could not find any running Ray instance.")

    monkeypatch.setattr(ray._private.services, "get_ray_address_from_environment", nothing_running)
    with pytest.raises(UserError, match=r"^address 'auto': no Ray cluster is running on this machine .*ray start"):
        grasp_env.collection.ray_pool.join_cluster(NoRay(), "auto", {})


def test_a_join_that_does_not_return_is_given_up_with_a_user_error():
    call_with_timeout = grasp_env.collection.ray_pool.call_with_timeout
    assert call_with_timeout(lambda: 3, 1.0, "never") == 3
    with pytest.raises(KeyError):
        call_with_timeout(lambda: {}["x"], 1.0, "never")
    started = time.monotonic()
    with pytest.raises(UserError, match="^no answer$"):
        call_with_timeout(lambda: time.sleep(30), 0.2, "no answer")
    assert time.monotonic() - started < 5


def test_a_local_pool_starts_no_more_processes_than_items_and_cores(monkeypatch, capsys):
    monkeypatch.setattr(grasp_env.collection.workers, "usable_cores", lambda: 4)
    assert local_workers(2) == (2, None)
    assert local_workers(32) == (4, "4 usable cores")
    assert local_workers(32, items=1) == (1, "1 item to run")
    assert local_workers(3, items=10) == (3, None)
    with open_pool(32, items=1) as pool:
        assert pool.workers == 1 and len(pool._procs) == 1
    assert capsys.readouterr().err == "note: workers=32: starting 1 local worker process (1 item to run)\n"
