"""The continual benchmark: the quick suite's results, report and pictures, and a finished folder refused."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from grasp_env.outputs import OutputExistsError
from learners.continual.benchmark import SUITES, BenchmarkConfig, run_benchmark, run_metrics

REPO = Path(__file__).resolve().parents[1]


def test_metrics_of_a_hand_made_matrix():
    # two objects: a learned at row 0, b at row 1; success@1 = success@4 here
    rows = [[[0.8] * 4, [0.1] * 4], [[0.5] * 4, [0.9] * 4]]
    m = run_metrics(rows, [0, 1], untrained=[[0.0] * 4, [0.05] * 4])["1"]
    assert m["final"] == pytest.approx(0.7)
    assert m["forgetting"] == pytest.approx(0.3) and m["max_forgetting_object"] == 0
    assert m["backward_transfer"] == pytest.approx(-0.3)
    assert m["learning_gain"] == pytest.approx(0.8)
    assert m["forward_transfer"] == pytest.approx(0.05)  # b before its task (0.1) minus untrained (0.05)


def test_unknown_suites_and_strategies_are_refused():
    with pytest.raises(ValueError, match="suite must be one of"):
        BenchmarkConfig(suite="huge")
    with pytest.raises(ValueError, match="unknown strategies"):
        BenchmarkConfig(strategies={"gem": {}})
    assert {"quick", "paper_a", "paper_b", "hard"} <= set(SUITES)
    with pytest.raises(ValueError, match="unknown strategies"):
        BenchmarkConfig(strategies={"mine": {"strategy": "gem"}})
    with pytest.raises(ValueError, match=r"strategy 'replay' takes \['buffer_size', 'per_batch', 'seed'\]"):
        BenchmarkConfig(strategies={"big_replay": {"strategy": "replay", "bufer": 3}})


def tiny_suite(tmp_path: Path, monkeypatch, name: str, **fields) -> None:
    """Register a suite built from the tiny preset (its data cached in ``tmp_path``) as ``name``."""
    import yaml

    from learners.continual import benchmark

    values = yaml.safe_load((REPO / "configs" / "reproduce" / "tiny.yaml").read_text())
    values["data"]["cache_dir"] = str(tmp_path / "cache")
    (tmp_path / "tiny.yaml").write_text(yaml.safe_dump(values))
    monkeypatch.setitem(
        benchmark.SUITES, name, benchmark.Suite(name, 1, experiment=str(tmp_path / "tiny.yaml"), **fields)
    )


@pytest.mark.slow
def test_a_sweep_scores_named_settings_on_their_final_checkpoints_only(tmp_path, monkeypatch):
    from learners.model.checkpoint import load_checkpoint

    tiny_suite(tmp_path, monkeypatch, "tiny_b", order="B")
    setting = {"strategy": "replay", "buffer_size": 50, "per_batch": 3}
    config = BenchmarkConfig("tiny_b", {"replay_50x3": setting}, [0], workers=0, final_only=True, joint=False)
    results = run_benchmark(config, tmp_path / "sweep", log=lambda line: None)
    run = results["strategies"]["replay_50x3"]["seeds"]["0"]
    assert results["objects"] == ["bar", "cup"] and run["tasks"] == ["baseline_simple", "cup"]
    assert len(run["metrics"]["1"]["matrix"]) == 1  # the final checkpoint alone
    assert 0.0 <= run["metrics"]["1"]["final"] <= 1.0
    assert math.isnan(run["metrics"]["1"]["forgetting"]) and math.isnan(run["metrics"]["1"]["gap"])
    assert results["joint"]["seeds"] == {} and not (tmp_path / "sweep" / "runs" / "joint").exists()
    state = load_checkpoint(tmp_path / "sweep" / "runs" / "replay_50x3" / "seed0" / "checkpoint.pt")
    assert state.train_config["continual"] == setting
    assert state.history[-1].replayed_scenes == {"bar": 2}  # the named setting's strategy trained it


@pytest.mark.slow
def test_the_quick_suite_writes_results_a_report_and_matrices(tmp_path):
    config = BenchmarkConfig("quick", {"naive": {}, "packnet": {"keep_fraction": 0.5}}, seeds=[0])
    run_benchmark(config, tmp_path / "bench", log=lambda line: None)
    results = json.loads((tmp_path / "bench" / "results.json").read_text())
    assert results["objects"] == ["bar", "block", "plank", "tile"] and results["eval_seed"] == 1
    summary = results["strategies"]["packnet"]["summary"]["1"]
    for key in ("final", "forgetting", "max_forgetting", "backward_transfer", "learning_gain", "forward_transfer"):
        assert 0.0 <= abs(summary[key]["mean"]) <= 1.0 and summary[key]["std"] == 0.0  # one seed
    assert summary["gap"]["mean"] == pytest.approx(results["joint"]["summary"]["1"]["mean"] - summary["final"]["mean"])
    report = (tmp_path / "bench" / "report.md").read_text()
    assert "| packnet |" in report and "![naive](matrices/naive.png)" in report
    assert (tmp_path / "bench" / "matrices" / "packnet.png").stat().st_size > 0
    with pytest.raises(OutputExistsError, match="--overwrite"):
        run_benchmark(config, tmp_path / "bench", log=lambda line: None)


@pytest.mark.slow
def test_a_suite_built_from_a_reproduction_config_collects_its_extra_objects_and_continues_its_joint_network(
    tmp_path, monkeypatch
):
    """The ``hard`` suite's shape on the tiny preset: a baseline task on the config's objects, then one continual
    task per extra object, on the config's store and a store of the extra objects, scored in closed loop."""
    from learners.model.checkpoint import load_checkpoint

    tiny_suite(tmp_path, monkeypatch, "tiny_hard", extra_objects=("gen_hard_000",))
    config = BenchmarkConfig("tiny_hard", {"replay": {"buffer_size": 50, "per_batch": 1}}, [0], workers=0)
    results = run_benchmark(config, tmp_path / "bench", log=lambda line: None)

    assert results["objects"] == ["bar", "cup", "gen_hard_000"]
    run = results["strategies"]["replay"]["seeds"]["0"]
    assert run["tasks"] == ["baseline_all", "gen_hard_000"] and run["learned_at"] == [0, 0, 1]
    assert len(run["metrics"]["1"]["matrix"]) == 2  # both task checkpoints scored on all three objects
    state = load_checkpoint(tmp_path / "bench" / "runs" / "replay" / "seed0" / "checkpoint.pt")
    assert state.history[-1].replayed_scenes == {"bar": 2, "cup": 2}  # the joint network's own scenes replayed
    stores = state.train_config["data"]["paths"]
    assert len(stores) == 2 and all(str(tmp_path / "cache") in p for p in stores)
    assert "0" in results["joint"]["seeds"]  # one baseline task on all three objects


@pytest.mark.slow
def test_the_clutter_suite_scores_each_layout_by_its_clearing_success_and_the_objects_by_closed_loop(
    tmp_path, monkeypatch
):
    from learners.model.checkpoint import load_checkpoint

    tiny_suite(tmp_path, monkeypatch, "tiny_clutter", clutter_layouts=("pile", "packed"))
    config = BenchmarkConfig("tiny_clutter", {"naive": {}}, [0], workers=0)
    results = run_benchmark(config, tmp_path / "bench", log=lambda line: None)

    assert results["objects"] == ["bar", "cup", "pile", "packed"]
    run = results["strategies"]["naive"]["seeds"]["0"]
    assert run["tasks"] == ["baseline_all", "pile", "packed"] and run["learned_at"] == [0, 0, 1, 2]
    matrix = run["metrics"]["1"]["matrix"]
    assert len(matrix) == 3 and all(0.0 <= v <= 1.0 for row in matrix for v in row)
    # a layout's cell is its clearing GSR, the same at every k
    assert [row[2:] for row in matrix] == [row[2:] for row in run["metrics"]["4"]["matrix"]]
    state = load_checkpoint(tmp_path / "bench" / "runs" / "naive" / "seed0" / "checkpoint.pt")
    baseline, pile, packed = state.history
    assert pile.datasets != packed.datasets and len(pile.datasets) == 1 and "pile_" in pile.datasets[0]
    assert (
        baseline.datasets == (results_store := state.train_config["data"]["paths"][0],) and "pile_" not in results_store
    )
    joint = load_checkpoint(tmp_path / "bench" / "runs" / "joint" / "seed0" / "checkpoint.pt")
    assert len(joint.history) == 1 and len(joint.history[0].datasets) == 3  # all of it at once
