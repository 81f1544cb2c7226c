"""The report (learners.experiment.report) and the findings it renders (learners.experiment.findings): targets computed
from the results, tables and figures written, the report rebuilt identically from results.json, and results.json read
back to the same typed results (learners.experiment.results)."""

from __future__ import annotations

import json

import numpy as np
import pytest

import learners.evaluation.closed_loop as ev
from learners.experiment import findings, report
from learners.experiment.results import from_json, read_results, to_json
from learners.experiment.run import rebuild_report

K = 4


def table_from_ranks(ranks_by_object: dict[str, list[int]]) -> dict:
    """A per-object score table from first-success ranks (0 = none) via the real counting code."""
    outcomes = []
    for name, ranks in ranks_by_object.items():
        for number, rank in enumerate(ranks):
            successes = [False] * (rank - 1) + [True] if rank else [False] * K
            outcomes.append(
                ev.SceneOutcome(name, number, number, successes, ["none" if s else "missed" for s in successes])
            )
    return ev.per_object_scores(outcomes, K, list(ranks_by_object))


def continual_entry(rows: list[dict], tasks: list[str], objects: list[str], learned_at: list[int]) -> dict:
    matrices = {
        str(k): [[row.get(n, {}).get("success_at", [np.nan] * K)[k - 1] for n in objects] for row in rows]
        for k in range(1, K + 1)
    }
    metrics = {}
    for k in ("1", str(K)):
        m = ev.continual_metrics(np.array(matrices[k]), learned_at)
        m["forgetting"] = {objects[j]: v for j, v in m["forgetting"].items()}
        metrics[k] = m
    return {
        "tasks": tasks,
        "objects": objects,
        "learned_at": learned_at,
        "matrix": matrices,
        "rows": rows,
        "metrics": metrics,
    }


@pytest.fixture
def results() -> dict:
    # Ten scenes per object. Strategy B: bar always at rank 1; cup 9/10 by rank 4 (one never).
    b_base = table_from_ranks({"bar": [1] * 10, "cup": [0] * 10})
    b_final = table_from_ranks({"bar": [1] * 9 + [2], "cup": [1] * 6 + [2, 3, 4, 0]})
    a_base = table_from_ranks({"cup": [1] * 5 + [0] * 5, "bar": [0] * 10})
    a_final = table_from_ranks({"cup": [1] * 3 + [0] * 7, "bar": [1] * 8 + [0] * 2})
    n_final = table_from_ranks({"bar": [1] * 4 + [0] * 6, "cup": [1] * 10})
    curves = {
        source: [
            {
                "trials_per_object": n,
                "train_trials": 2 * n,
                "train_scenes": n // 5,
                "mean_success_at": [v / 2, v, v, v],
                "per_object": table_from_ranks({"cup": [1] * int(10 * v) + [0] * (10 - int(10 * v))}),
            }
            for n, v in ((10, value), (20, value + 0.1))
        ]
        for source, value in (("grasping", 0.5), ("visual", 0.3), ("random", 0.6))
    }
    timing = {"data": 1.0, "strategy_B training": 2.0}
    load = {"cpu_count": 2, "cpus_available": 2, "load_average": [1.0, 1.0, 1.0]}
    return {
        "name": "unit",
        "preset": "unit",
        "started": "2026-01-01T00:00:00+00:00",
        "command": ["test"],
        "config": {
            "evaluation": {"proposals": K, "scenes_per_object": 10, "robot": "gripper"},
            "pictures": {"depth_noise": 0.003},
        },
        "versions": {"python": "3"},
        "machine": {"start": load, "end": load},
        "timings": timing,
        "wall_time_s": 3.0,
        "trials_executed_in_evaluation": 123,
        "data": {
            "path": "x.h5",
            "collection_seeds": "rule",
            "fingerprint": {},
            "summary": {
                "scenes": 4,
                "trials": 40,
                "success_ratio": 0.1,
                "objects": {
                    "bar": {"scenes": 2, "trials": 20, "successes": 2, "success_ratio": 0.1},
                    "cup": {"scenes": 2, "trials": 20, "successes": 2, "success_ratio": 0.1},
                },
            },
        },
        "heldout": {
            "seed": 1,
            "scenes_per_object": 10,
            "seed_rule": "rule",
            "seeds": {"bar": [1], "cup": [2]},
            "disjoint_from_training": {"training_scenes": 4, "shared_seeds": 0, "shared_poses": 0},
        },
        "methods": {"strategy_A": a_final, "strategy_B": b_final, "naive_B": n_final},
        "continual": {
            "strategy_B": continual_entry([b_base, b_final], ["baseline_simple", "cup"], ["bar", "cup"], [0, 1]),
            "strategy_A": continual_entry([a_base, a_final], ["baseline_complex", "bar"], ["cup", "bar"], [0, 1]),
            "naive_B": continual_entry([b_base, n_final], ["baseline_simple", "cup"], ["bar", "cup"], [0, 1]),
        },
        "feature_sources": {
            "new_objects": ["cup"],
            "pretraining_objects": ["bar"],
            "trials_per_object": [10, 20],
            "epochs": 1,
            "curves": curves,
        },
        "training": {
            "strategy_B": [
                {
                    "task": "baseline_simple",
                    "mode": "baseline",
                    "train_scenes": 2,
                    "val_scenes": 0,
                    "train_trials": 20,
                    "epochs": 1,
                    "seconds": 0.5,
                    "final": {},
                }
            ]
        },
    }


def test_targets_are_computed_from_the_results(results):
    by_name = {t.target: t for t in findings.targets(from_json(results))}
    every = by_name["strategy B success@4 on every object"]
    assert every.value == pytest.approx(0.9) and every.met and every.detail == "lowest: cup"
    mean1 = by_name["strategy B mean success@1"]
    assert mean1.value == pytest.approx((0.9 + 0.6) / 2) and mean1.met is True
    forgetting = by_name["strategy B forgetting (success@4) on every object"]
    assert forgetting.value == pytest.approx(0.0) and forgetting.met  # bar: 1.0 -> 1.0
    ab = by_name["strategy B mean success@4 >= strategy A's"]
    assert ab.value == pytest.approx((1.0 + 0.9) / 2 - (0.3 + 0.8) / 2) and ab.met
    naive = by_name["strategy B: online EWC average forgetting below naive fine-tuning's"]
    assert naive.value == pytest.approx(0.0 - 0.6) and naive.met  # naive: bar 1.0 -> 0.4
    gf_visual = by_name["Grasping Features beat visual features at 20 trials per new object"]
    assert gf_visual.value == pytest.approx(0.2) and gf_visual.met
    gf_random = by_name["Grasping Features beat random features at 20 trials per new object"]
    assert gf_random.value == pytest.approx(-0.1) and gf_random.met is False


def test_headline_targets_are_measured_on_the_headline_method(results):
    results["config"].update(headline="joint", data={"trials_per_object": 1000})
    results["methods"]["joint"] = table_from_ranks({"bar": [1] * 9 + [3], "cup": [1] * 6 + [2] * 4})
    results["methods"]["analytic"] = table_from_ranks({"bar": [1] * 10, "cup": [0] * 10})
    results["generated"] = {
        "family": "generated:eval:2",
        "objects": ["gen_eval_000", "gen_eval_001"],
        "scenes_per_object": 10,
        "methods": {
            "joint": table_from_ranks({"gen_eval_000": [1] * 9 + [0], "gen_eval_001": [1] * 8 + [2, 2]}),
            "analytic": table_from_ranks({"gen_eval_000": [1] * 10, "gen_eval_001": [1] * 5 + [0] * 5}),
        },
        "outcomes": {},
        "disjoint_from_training": {"shared_seeds": 0},
    }
    found = findings.targets(from_json(results))
    by_name = {t.target.removeprefix("joint: ").removeprefix("the run: "): t for t in found}
    assert by_name["mean success@1"].value == pytest.approx((0.9 + 0.6) / 2) and not by_name["mean success@1"].met
    behind = by_name["objects with success@1 at most 0.05 below the analytic grasp's"]
    assert behind.value == 1 and behind.met and behind.detail == "behind: bar 0.90 vs 1.00"
    every = by_name["success@4 on every object, free gripper"]
    assert every.value == 1.0 and every.met
    assert by_name["generated objects, zero-shot mean success@1"].value == pytest.approx(0.85)
    above = by_name["generated objects, zero-shot mean success@1 above the analytic grasp's"]
    assert above.value == pytest.approx(0.85 - 0.75) and above.met
    assert by_name["trials per built-in object"].met and "the run: trials per built-in object" in [
        t.target for t in found
    ]
    assert by_name["wall time after collection (s)"].value == pytest.approx(2.0)


def test_a_missed_target_is_reported_as_not_met(results):
    results["methods"]["strategy_B"] = table_from_ranks({"bar": [1] * 10, "cup": [1] * 8 + [0, 0]})
    by_name = {t.target: t for t in findings.targets(from_json(results))}
    assert by_name["strategy B success@4 on every object"].met is False


def test_report_files_tables_and_rebuild(results, tmp_path):
    results["config"]["data"] = {"image_size": 32, "max_extra_scenes": None}  # a null setting stays null
    typed = findings.add_findings(from_json(results))
    path = report.write_report(typed, tmp_path)
    text = path.read_text()
    for name in (
        "fig8_strategy_A",
        "fig8_strategy_B",
        "fig8_comparison",
        "methods_success4",
        "matrix_strategy_B",
        "matrix_naive_B",
        "learning_curves",
    ):
        png = tmp_path / f"{name}.png"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name
        assert f"({name}.png)" in text
    # Per-object rows with N, trials, s@1..4 and the Wilson interval, as computed.
    cup = results["methods"]["strategy_B"]["cup"]
    lo, hi = cup["ci95"][-1]
    assert f"| cup | 10 | {cup['trials']} | 0.600 | 0.700 | 0.800 | 0.900 |" in text
    assert f"[{lo:.2f}, {hi:.2f}]" in text
    # The R matrix of strategy B and its metrics.
    assert "| baseline_simple | 1.00 | 0.00 | 1.000 |" in text and "| cup | 1.00 | 0.90 | 0.950 |" in text
    assert "Chaudhry" in text and "Lopez-Paz" in text
    # One row per training task, from the task records of the run's checkpoint.
    assert "| strategy_B | baseline_simple | baseline | 2/0 | 20 | 1 | n/a | n/a | 0.5 |" in text
    stored = json.loads((tmp_path / "results.json").read_text())
    assert stored["targets"] == json.loads(json.dumps(to_json(list(typed.targets))))
    assert stored["continual"]["strategy_A"]["matrix"]["4"][0] == [pytest.approx(0.5), 0.0]
    # The report is a function of results.json: rebuilding it gives the same markdown.
    rebuild_report(tmp_path)
    assert (tmp_path / "report.md").read_text() == text
    assert "strategy B success@4 on every object" in report.headline(tmp_path)


def test_paper_observations_on_bar_and_cylinder(results):
    results["config"]["simple_objects"] = ["bar", "cylinder", "box"]
    results["methods"]["strategy_A"] = table_from_ranks(
        {"bar": [1] * 5 + [0] * 5, "cylinder": [1] * 6 + [0] * 4, "box": [1] * 9 + [0]}
    )
    results["methods"]["strategy_B"] = table_from_ranks(
        {"bar": [1] * 7 + [0] * 3, "cylinder": [1] * 5 + [0] * 5, "box": [1] * 10}
    )
    degrade, reduce = findings.paper_observations(from_json(results))
    assert degrade.agrees is True and "mean over A's simple objects 0.67" in degrade.measured
    assert reduce.agrees is False and "cylinder B 0.50 vs A 0.60" in reduce.measured


def test_results_json_reads_back_to_the_same_results_and_refuses_what_it_does_not_know(results, tmp_path):
    typed = findings.add_findings(from_json(results))
    report.write_report(typed, tmp_path)
    stored = json.loads((tmp_path / "results.json").read_text())
    again = read_results(tmp_path)
    assert json.loads(json.dumps(to_json(again))) == stored
    strategy_b = again.methods["strategy_B"]
    assert strategy_b.continual.objects == ("bar", "cup") and strategy_b.training[0]["task"] == "baseline_simple"
    assert again.methods["naive_B"].training is None and again.config.evaluation.proposals == K
    with pytest.raises(ValueError, match=r"results: unknown keys \['extra'\]"):
        from_json({**stored, "extra": 1})
    with pytest.raises(ValueError, match=r"results.heldout: missing key 'seeds'"):
        from_json({**stored, "heldout": {k: v for k, v in stored["heldout"].items() if k != "seeds"}})
    with pytest.raises(ValueError, match=r"results.training: methods \['ghost'\] have no entry in results.methods"):
        from_json({**stored, "training": {**stored["training"], "ghost": []}})
