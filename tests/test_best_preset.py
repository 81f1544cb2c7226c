"""The best preset (configs/reproduce/best.yaml): its settings reach the network and the evaluation in a run, each
deviation from the paper carries its validation figure, and the report compares the run with another run's
results (learners.experiment.run_comparison)."""

from __future__ import annotations

import dataclasses
import json
import math
import shutil

import pytest
from test_reproduce import REPO

import learners.evaluation.closed_loop as ev
from learners.experiment.config import ExperimentConfig
from learners.experiment.findings import deviations
from learners.experiment.run import rebuild_report, run_experiment
from learners.experiment.run_comparison import ComparedRun, compare_runs, comparison_rows, pooled_interval
from learners.model.checkpoint import load_checkpoint, load_model

BEST = REPO / "configs" / "reproduce" / "best.yaml"


def _outcomes(name: str, first_successes: list[int | None]) -> list[ev.SceneOutcome]:
    """One scene per entry: its first success at that rank (1-based), or four failures."""
    out = []
    for number, rank in enumerate(first_successes):
        successes = [False] * 4 if rank is None else [False] * (rank - 1) + [True]
        out.append(ev.SceneOutcome(name, number, number, successes, ["missed"] * (len(successes) - (rank is not None))))
    return out


def _run(name: str, tables: dict, seeds: dict, image_size: int = 64) -> ComparedRun:
    return ComparedRun(name, name, 4, image_size, seeds, tables)


def test_comparison_rows_hold_each_runs_scores_and_wilson_intervals():
    a = {"bar": _outcomes("bar", [1, 1, 2, None]), "cup": _outcomes("cup", [None, None, 4, 1])}
    b = {"bar": _outcomes("bar", [1, 1, 1, 1]), "cup": _outcomes("cup", [2, None, None, None])}
    table = lambda outcomes: ev.per_object_scores([o for group in outcomes.values() for o in group], 4)
    seeds = {"bar": [1, 2, 3, 4], "cup": [5, 6, 7, 8]}
    other = _run("paper", {"strategy_B": table(a), "joint": table(b)}, seeds)
    this = _run(
        "best",
        {"joint": table(b), "analytic": table(a), "quasi_random": {"bar": table(a)["bar"]}},
        {**seeds, "cup": [5, 6, 7, 9]},
    )
    comparison = compare_runs(this, {"paper": other})
    assert [(c.run, c.method) for c in comparison.columns] == [
        ("paper", "strategy_B"),
        ("paper", "joint"),
        ("best", "joint"),
        ("best", "analytic"),
        ("best", "quasi_random"),
    ]
    assert comparison.same_scenes == {"paper": False} and comparison.objects == ("bar", "cup")
    rows = {row.object: row.cells for row in comparison_rows(comparison)}
    assert list(rows) == ["bar", "cup", "mean"]
    # strategy B of the other run on the cup: first success only at rank 4 on one scene, at rank 1 on another
    assert rows["cup"][0][1].value == 0.25 and rows["cup"][0][4].value == 0.5
    assert rows["cup"][0][4].ci95 == pytest.approx(ev.wilson_interval(2, 4))
    # the mean row pools the scenes: 3 + 1 first-try successes of 8 for strategy B
    assert rows["mean"][0][1].value == pytest.approx((0.5 + 0.25) / 2)
    assert rows["mean"][0][1].ci95 == pytest.approx(ev.wilson_interval(3, 8))
    assert (
        rows["mean"][2][4].ci95
        == pooled_interval(table(b), 4, ["bar", "cup"])
        == pytest.approx(ev.wilson_interval(5, 8))
    )
    # a column without the cup has no cup cell and no mean
    assert rows["cup"][4] is None and rows["mean"][4] is None and rows["bar"][4][1].value == 0.5
    with pytest.raises(ValueError, match="proposals"):
        compare_runs(this, {"paper": dataclasses.replace(other, proposals=1)})


def test_every_learner_deviation_of_the_best_preset_quotes_its_validation_figure():
    config = ExperimentConfig.from_yaml(BEST)
    found = deviations(config)
    learner = [d for d in found if "chosen on validation" in d]
    # conv head, angle bins, harmonics, cross-entropy, TTA, distinct proposals, the continual method
    assert len(learner) == 7, found
    for key, text in config.justification.items():
        assert any(text in d for d in learner), key
    assert not any("cos 2theta" in d for d in found), "the angle bins replace the angle regression"
    assert config.headline == "joint" and config.compare_with == ["runs/paper"]
    assert any(d.startswith("strategies A and B learn each later object with replay (") for d in learner)


def test_the_strategies_train_with_the_runs_continual_method_and_the_naive_controls_without_one(tmp_path):
    from learners.experiment.stages.training import experiment_sequence
    from learners.training.sequence_config import SequenceConfig

    best, paper = ExperimentConfig.from_yaml(BEST), ExperimentConfig.from_yaml(REPO / "configs/reproduce/paper.yaml")
    tasks = [
        {"name": "a", "mode": "baseline", "objects": ["bar"]},
        {"name": "b", "mode": "continual", "objects": ["cup"]},
    ]
    stores = [tmp_path / "grasps.h5"]
    strategy = SequenceConfig.from_dict(experiment_sequence(best, stores, tmp_path, "s", tasks))
    assert strategy.continual == best.continual == {"strategy": "replay", "buffer_size": 300, "per_batch": 4}
    assert type(strategy.strategy()).__name__ == "ExperienceReplay"
    naive = SequenceConfig.from_dict(experiment_sequence(best, stores, tmp_path, "n", tasks, lambda_reg=0.0))
    assert naive.continual is None and naive.ewc.lambda_reg == 0.0
    own = SequenceConfig.from_dict(experiment_sequence(paper, stores, tmp_path, "p", tasks))
    assert own.continual is None and own.ewc.lambda_reg == paper.ewc["lambda_reg"]
    with pytest.raises(ValueError, match=r"continual: .*takes \['buffer_size', 'per_batch', 'seed'\]"):
        ExperimentConfig.from_dict({**best.to_dict(), "continual": {"strategy": "replay", "size": 3}})


@pytest.mark.slow
def test_best_settings_reach_the_network_the_evaluation_and_the_report(tmp_path, monkeypatch):
    """A tiny-scale run of the best preset: its network is the conv head with angle bins and harmonics, trained
    with the cross-entropy, every evaluation (held-out, arm check, generated objects, robustness) ranks with
    test-time symmetries and distinct proposals; rebuilding its report with another run compares the two."""
    from grasp_env.collection.collector import collect

    calls = []
    network_actions = ev.network_actions

    def recording(model, scenes, k=ev.MAX_PROPOSALS, **options):
        calls.append((model.config, {s.object_name for s in scenes}, options))
        return network_actions(model, scenes, k, **options)

    monkeypatch.setattr(ev, "network_actions", recording)
    overrides = {
        "name": "best_tiny",
        "output_root": str(tmp_path),
        "simple_objects": ["bar"],
        "complex_objects": ["cup"],
        "strategies": ["B"],
        "baselines": ["joint", "analytic"],
        "baseline_epochs": 1,
        "continual_epochs": 1,
        "feature_sources": {"sources": [], "trials_per_object": [4]},
        "pictures": {"objects": []},
        "compare_with": [],
        "generated": {"objects": "generated:eval:1", "scenes_per_object": 1, "methods": ["joint"]},
        "clutter": {"rounds": 0},
    }  # the clearing benchmark's stage: tests/test_reproduce.py (tiny preset)
    values = {**ExperimentConfig.from_yaml(BEST).to_dict(), **overrides}
    values["data"] = {
        **values["data"],
        "trials_per_object": 4,
        "trials_per_scene": 4,
        "image_size": 32,
        "workers": 0,
        "cache_dir": str(tmp_path / "data"),
    }
    values["model"] = {**values["model"], "grid_size": 8, "channels": [8, 16], "conv_width": 8}
    values["evaluation"] = {**values["evaluation"], "scenes_per_object": 1, "workers": 0, "arm_check": ["joint"]}
    run_dir = run_experiment(values, collect, quiet=True)

    checkpoint = run_dir / "train" / "joint" / "checkpoint.pt"
    joint = load_model(checkpoint)
    assert (joint.config.head, joint.config.angle_bins, joint.config.angle_harmonics) == ("conv", 16, 2)
    assert load_checkpoint(checkpoint).train_config["train"]["confidence_loss"] == "bce"
    results = json.loads((run_dir / "results.json").read_text())
    assert {c[0].head for c in calls} == {"conv"} and {(c[0].angle_bins, c[0].angle_harmonics) for c in calls} == {
        (16, 2)
    }
    assert {json.dumps(c[2], sort_keys=True) for c in calls} == {
        json.dumps({"symmetries": True, "min_distance_px": 3.0, "min_angle": math.radians(30.0)}, sort_keys=True)
    }
    assert {"gen_eval_000"} in [c[1] for c in calls], "the generated objects are ranked the same way"
    # strategy B's two tasks, joint, its UR-10 arm check, the generated objects; then the robustness stage: joint and
    # strategy B under the randomization, the randomized network at nominal and at randomized conditions
    assert len(calls) == 2 + 1 + 1 + 1 + 2 + 2
    assert list(results["robustness"]["methods"]) == ["joint", "strategy_B", "randomized"]
    assert any("chosen on validation" in d for d in results["deviations"])
    assert any(t["target"] == "joint: mean success@1" for t in results["targets"])

    # Another run (here: a copy renamed, its joint network's cup made to fail) read back for the comparison.
    other = tmp_path / "other"
    other.mkdir()
    stored = json.loads((run_dir / "results.json").read_text())
    stored["name"] = "other"
    cup = stored["methods"]["joint"]["cup"]
    cup.update(success_at=[0.0] * 4, successes=[0] * 4, ci95=[[0.0, 0.79]] * 4)
    (other / "results.json").write_text(json.dumps(stored))
    text = rebuild_report(run_dir, [other]).read_text()
    section = text.split("## Presets side by side", 1)[1].split("\n## ", 1)[0]
    assert (
        "other: Joint training (all objects) s@1" in section and "best_tiny: Analytic (principal axis) s@1" in section
    )
    assert "`other` was evaluated on the same held-out scenes" in section
    cup_row = next(line for line in section.splitlines() if line.startswith("| cup |"))
    assert cup_row.split(" | ")[1] == "0.00 [0.00, 0.79]"
    with pytest.raises(FileNotFoundError, match="results.json"):
        rebuild_report(run_dir, [tmp_path / "missing"])
    shutil.rmtree(other)
