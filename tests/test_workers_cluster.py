"""The ray backend on a Ray cluster of several nodes (ray.cluster_utils.Cluster, all on this machine): a node
lost in the middle of a collection has its scenes run again on the node left, and the file is the same as
without the fault. (Its own file: it needs a Ray connection of its own, not test_workers.py's cluster.)"""

from __future__ import annotations

import threading
import time

import pytest
from worker_helpers import FixedClock, SlowPolicy, import_ray, ray_runtime_env

import grasp_env.store.attrs
from grasp_env.collection.collector import collect
from grasp_env.store import parts_dir

ARGS = {"objects": ["bar", "box"], "trials": 30, "trials_per_scene": 3, "seed": 2, "image_size": 48}


@pytest.mark.slow
def test_a_node_lost_mid_collection_has_its_scenes_run_again_elsewhere(tmp_path, monkeypatch):
    monkeypatch.setattr(grasp_env.store.attrs, "datetime", FixedClock)
    ray = import_ray()
    from ray.cluster_utils import Cluster

    assert not ray.is_initialized(), "another test left a Ray connection open"
    cluster = Cluster(initialize_head=True, head_node_args={"num_cpus": 0, "include_dashboard": False})
    try:
        doomed = cluster.add_node(num_cpus=1)
        cluster.add_node(num_cpus=1)
        ray.init(address=cluster.address, log_to_driver=False, runtime_env=ray_runtime_env())
        out = tmp_path / "node_lost.h5"
        removed = threading.Event()

        def remove_a_node_after_two_scenes() -> None:
            deadline = time.monotonic() + 120
            while time.monotonic() < deadline and len(list(parts_dir(out).glob("*.npz"))) < 2:
                time.sleep(0.02)
            cluster.remove_node(doomed)
            removed.set()

        remover = threading.Thread(target=remove_a_node_after_two_scenes, daemon=True)
        remover.start()
        summary = collect(out, workers=2, backend="ray", policy=SlowPolicy(), progress=False, **ARGS).summary
        remover.join(timeout=60)
        assert removed.is_set()
    finally:
        ray.shutdown()
        cluster.shutdown()
    assert summary["retried"] and all("died" in r["reason"] for r in summary["retried"])
    assert sum(r["reason"].endswith("while running it") for r in summary["retried"]) == 1
    collect(tmp_path / "reference.h5", workers=0, progress=False, **ARGS)
    assert out.read_bytes() == (tmp_path / "reference.h5").read_bytes()
