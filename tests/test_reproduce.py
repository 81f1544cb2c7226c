"""The pipeline end to end (scripts/reproduce.py --preset tiny -> learners.experiment.run ->
learners.experiment.report): the report and results.json are produced, everything in them is consistent with the data
and with recomputation, the held-out seeds are disjoint from the stored training seeds, and the data are reused by
key."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

import learners.evaluation.closed_loop as ev
from learners.experiment.config import DataSpec, ExperimentConfig
from learners.experiment.markdown import method_label
from learners.experiment.provenance import data_key
from learners.experiment.stages.data import ensure_data

REPO = Path(__file__).resolve().parents[1]
TINY = REPO / "configs" / "reproduce" / "tiny.yaml"


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory) -> tuple[Path, dict, str]:
    root = tmp_path_factory.mktemp("reproduce")
    command = [
        sys.executable,
        str(REPO / "scripts" / "reproduce.py"),
        "--preset",
        "tiny",
        "--output-root",
        str(root),
        "--set",
        f"data.cache_dir={root / 'data'}",
        "--set",
        f"compare_with=[{root / 'no_such_run'}]",
        "--quiet",
    ]
    done = subprocess.run(command, cwd=root, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    run_dir = root / "tiny"
    return run_dir, json.loads((run_dir / "results.json").read_text()), done.stdout + done.stderr


@pytest.mark.slow
def test_tiny_preset_writes_the_report_with_every_section_and_figure(tiny_run):
    run_dir, results, stdout = tiny_run
    text = (run_dir / "report.md").read_text()
    for heading in (
        "## Headline",
        "## Figures to reach",
        "## Per-object results",
        "## Continual learning",
        "## Feature sources",
        "## Feature pictures",
        "## Data",
        "## Training",
        "## Clutter: the clearing benchmark",
        "## Robustness under domain randomization",
        "## Configuration, seeds, versions, timings",
    ):
        assert heading in text
    for name, file in results["figures"].items():
        assert (run_dir / file).read_bytes()[:4] == b"\x89PNG", name
        assert f"({file})" in text
    assert set(results["figures"]) >= {
        "fig8_strategy_A",
        "fig8_strategy_B",
        "fig8_comparison",
        "learning_curves",
        "feature_pictures",
        "matrix_strategy_A",
        "matrix_naive_B",
    }
    assert set(results["methods"]) == {
        "strategy_A",
        "strategy_B",
        "naive_A",
        "naive_B",
        "joint",
        "quasi_random",
        "analytic",
        "clutter",
    }
    assert results["versions"]["torch"] and results["timings"]["data"] > 0 and results["wall_time_s"] > 0
    assert "wall time" in stdout and "Strategy B" in stdout


@pytest.mark.slow
def test_scores_cover_every_object_with_the_configured_scenes(tiny_run):
    _, results, _ = tiny_run
    scenes = results["config"]["evaluation"]["scenes_per_object"]
    for method, table in results["methods"].items():
        objects = [k for k in table if not k.startswith("_")]
        assert sorted(objects) == ["bar", "cup"], method
        for name in objects:
            row = table[name]
            assert row["n"] == scenes
            assert row["success_at"] == sorted(row["success_at"]), "success@k is non-decreasing in k"
            outcomes = [ev.SceneOutcome.from_dict(o) for o in results["outcomes"][method] if o["object"] == name]
            assert ev.success_at_k(ev.first_success_ranks(outcomes), 4).tolist() == pytest.approx(row["success_at"])
    assert results["methods"]["analytic"]["_policy"]["proposals_per_scene"] == 1
    assert all(
        len(o["successes"]) == 1 or o["failure_reasons"][1:] == [ev.NO_PROPOSAL] * 3
        for o in results["outcomes"]["analytic"]
        if not o["successes"][0]
    )


@pytest.mark.slow
def test_heldout_seeds_are_disjoint_from_the_stored_training_seeds(tiny_run):
    _, results, _ = tiny_run
    stored, _poses = ev.store_scene_keys([results["data"]["path"]])
    heldout = [s for seeds in results["heldout"]["seeds"].values() for s in seeds]
    assert len(stored) == results["data"]["summary"]["scenes"] and len(heldout) == 4
    assert not set(heldout) & set(stored.tolist())
    assert results["heldout"]["disjoint_from_training"]["shared_seeds"] == 0
    expected = ev.heldout_seeds(results["config"]["evaluation"]["seed"], ["bar", "cup"], 2)
    assert results["heldout"]["seeds"] == expected


@pytest.mark.slow
def test_continual_matrices_and_metrics_are_consistent(tiny_run):
    _, results, _ = tiny_run
    a, b = results["continual"]["strategy_A"], results["continual"]["strategy_B"]
    assert a["objects"] == ["cup", "bar"] and a["tasks"] == ["baseline_complex", "bar"]
    assert b["objects"] == ["bar", "cup"] and b["learned_at"] == [0, 1]
    for label, entry in results["continual"].items():
        matrix = np.array([[np.nan if v is None else v for v in row] for row in entry["matrix"]["4"]])
        assert matrix.shape == (2, 2)
        metrics = ev.continual_metrics(matrix, entry["learned_at"])
        assert entry["metrics"]["4"]["average_final"] == pytest.approx(metrics["average_final"])
        assert entry["metrics"]["4"]["forgetting"] == pytest.approx(
            {entry["objects"][j]: v for j, v in metrics["forgetting"].items()}
        )
        final = results["methods"][label]
        assert matrix[-1].tolist() == pytest.approx([final[n]["success_at"][3] for n in entry["objects"]])
    # Naive fine-tuning starts from the same baseline checkpoint: its first row is the strategy's.
    assert results["continual"]["naive_B"]["rows"][0] == b["rows"][0]
    assert np.isnan(results["continual"]["naive_B"]["matrix"]["4"][0][1] or np.nan), "unseen objects are not scored"
    # each strategy against joint training, learned in sequence against all at once
    by_label = {t["target"]: t for t in results["targets"]}
    joint1 = np.mean([results["methods"]["joint"][n]["success_at"][0] for n in ("bar", "cup")])
    for s, entry in (("A", a), ("B", b)):
        mean1 = np.mean([results["methods"][f"strategy_{s}"][n]["success_at"][0] for n in ("bar", "cup")])
        gap = by_label[f"strategy {s} mean success@1 within 0.02 of joint training's"]
        assert gap["value"] == pytest.approx(mean1 - joint1) and gap["met"] == (mean1 >= joint1 - 0.02)
        forgotten = by_label[f"strategy {s} forgetting (success@1) on every object"]
        assert forgotten["value"] == pytest.approx(max(entry["metrics"]["1"]["forgetting"].values()))


@pytest.mark.slow
def test_feature_sources_and_pictures(tiny_run):
    run_dir, results, _ = tiny_run
    fs = results["feature_sources"]
    assert set(fs["curves"]) == {"grasping", "visual", "random"}
    for curve in fs["curves"].values():
        assert [c["trials_per_object"] for c in curve] == [4, 8]
        assert [c["train_trials"] for c in curve] == [4, 8]  # 4 trials per scene, one object (cup)
    assert fs["visual_training"]["classes"] == ["bar"]
    with np.load(run_dir / "features.npz") as arrays:
        clean, noisy = arrays["cup_clean_depth"], arrays["cup_noisy_depth"]
        assert not np.array_equal(clean, noisy)
        assert np.std(noisy - clean) == pytest.approx(results["config"]["pictures"]["depth_noise"], rel=0.2)
        assert arrays["cup_clean_grasping"].shape == clean.shape
        assert not np.allclose(arrays["cup_clean_grasping"], arrays["cup_clean_visual"])


@pytest.mark.slow
def test_data_are_reused_by_key(tiny_run):
    from grasp_env.collection.collector import collect

    _, results, _ = tiny_run
    values = yaml.safe_load(TINY.read_text())
    store = Path(results["data"]["path"])
    values["data"]["cache_dir"] = str(store.parents[1])
    fingerprint = results["data"]["fingerprint"]
    from grasp_env.store import GraspDataset, trial_tables_equal

    with GraspDataset(store) as ds:
        before = ds.trials()
    path, summary = ensure_data(ExperimentConfig.from_dict(values), collect, fingerprint)
    assert path == store and summary["new_trials"] == 0 and summary["resumed_scenes"] == summary["scenes"]
    with GraspDataset(store) as ds:
        assert trial_tables_equal(ds.trials(), before)


def test_data_key_changes_with_every_collection_argument():
    spec = DataSpec(trials_per_object=8, trials_per_scene=4, image_size=32)
    base = data_key(spec, ["bar", "cup"], {"name": "quasi_random"}, {"sources": "a"})
    changed = [
        data_key(
            DataSpec(**{**spec.__dict__, field: value}), ["bar", "cup"], {"name": "quasi_random"}, {"sources": "a"}
        )
        for field, value in (
            ("trials_per_object", 9),
            ("trials_per_scene", 2),
            ("seed", 1),
            ("image_size", 48),
            ("robot", "ur10"),
            ("min_positives", 5),
            ("balance_threshold", 0.1),
            ("max_extra_scenes", 3),
            ("renderer", "opengl"),
            ("randomization", "default"),
        )
    ]
    changed += [
        data_key(spec, ["cup", "bar"], {"name": "quasi_random"}, {"sources": "a"}),
        data_key(spec, ["bar", "cup"], {"name": "other"}, {"sources": "a"}),
        data_key(spec, ["bar", "cup"], {"name": "quasi_random"}, {"sources": "b"}),
    ]
    assert len({base, *changed}) == len(changed) + 1
    # Worker count is not part of the content.
    assert (
        data_key(
            DataSpec(**{**spec.__dict__, "workers": 7}), ["bar", "cup"], {"name": "quasi_random"}, {"sources": "a"}
        )
        == base
    )


def test_config_rejects_unknown_keys_and_impossible_sizes():
    values = yaml.safe_load(TINY.read_text())
    with pytest.raises(ValueError, match="unknown keys"):
        ExperimentConfig.from_dict({**values, "epochz": 3})
    with pytest.raises(ValueError, match="unknown keys"):
        ExperimentConfig.from_dict({**values, "evaluation": {**values["evaluation"], "scenez": 3}})
    with pytest.raises(ValueError, match=r"unknown keys \['lambda'\] in ewc"):
        ExperimentConfig.from_dict({**values, "ewc": {"lambda": 3}})
    with pytest.raises(ValueError, match=r"train.lr: expected a number, got 'fast'"):
        ExperimentConfig.from_dict({**values, "train": {"lr": "fast"}})
    with pytest.raises(ValueError, match=r"data.workers: expected an int, got 'two'"):
        ExperimentConfig.from_dict({**values, "data": {**values["data"], "workers": "two"}})
    with pytest.raises(ValueError, match="trials_per_object"):
        ExperimentConfig.from_dict(
            {**values, "feature_sources": {**values["feature_sources"], "trials_per_object": [4, 9]}}
        )
    with pytest.raises(ValueError, match="both simple and complex"):
        ExperimentConfig.from_dict({**values, "complex_objects": ["bar"]})
    with pytest.raises(ValueError, match=r"arm_check: expected methods this run trains .*'joint'\]"):
        ExperimentConfig.from_dict(
            {**values, "baselines": ["naive"], "evaluation": {**values["evaluation"], "arm_check": ["joint"]}}
        )
    with pytest.raises(ValueError, match="augment must be"):
        ExperimentConfig.from_dict({**values, "augment": "sideways"})
    clutter = values["clutter"]
    with pytest.raises(ValueError, match=r"clutter.methods: expected methods this run trains .*got \['clutter'\]"):
        ExperimentConfig.from_dict(
            {
                **values,
                "clutter": {
                    **clutter,
                    "trials_per_layout": 0,
                    "methods": ["clutter"],
                    "headline": None,
                    "picture_methods": [],
                },
            }
        )
    with pytest.raises(
        ValueError,
        match=r"clutter.layouts: expected distinct layouts among \['pile', 'packed'\], "
        r"got \['single'\]",
    ):
        ExperimentConfig.from_dict({**values, "clutter": {**clutter, "layouts": ["single"]}})
    with pytest.raises(ValueError, match=r"clutter.picture_methods: .* got \['joint'\]"):
        ExperimentConfig.from_dict({**values, "clutter": {**clutter, "picture_methods": ["joint"]}})
    with pytest.raises(ValueError, match=r"clutter.picture_round: expected a round below clutter.rounds = 1, got 1"):
        ExperimentConfig.from_dict({**values, "clutter": {**clutter, "picture_round": 1}})
    with pytest.raises(ValueError, match=r"clutter.threshold: expected a confidence in \[0, 1\], got 2"):
        ExperimentConfig.from_dict({**values, "clutter": {**clutter, "threshold": 2}})
    with pytest.raises(ValueError, match=r"clutter.init_from: expected a method this run trains .* got 'clutter'"):
        ExperimentConfig.from_dict({**values, "clutter": {**clutter, "init_from": "clutter"}})
    with pytest.raises(
        ValueError, match=r"clutter.avoid_failed: min_angle_deg: expected degrees in \(0, 90\], got 120"
    ):
        ExperimentConfig.from_dict({**values, "clutter": {**clutter, "avoid_failed": [3, 120]}})
    with pytest.raises(ValueError, match=r"clutter.epochs: expected an int >= 1, got 0"):
        ExperimentConfig.from_dict({**values, "clutter": {**clutter, "epochs": 0}})
    with pytest.raises(ValueError, match=r"clutter.num_objects: expected an int >= 2, got 1"):
        ExperimentConfig.from_dict({**values, "clutter": {**clutter, "num_objects": 1}})
    with pytest.raises(
        ValueError, match=r"clutter.num_objects: expected an int from 1 to 6 for layout 'packed' .*got 7"
    ):
        ExperimentConfig.from_dict({**values, "clutter": {**clutter, "num_objects": 7, "layouts": ["pile", "packed"]}})


def test_config_refuses_a_generated_family_that_names_none():
    """A name that only starts with ``generated`` (``generated_eval`` for ``generated:eval``) or a malformed family
    is refused with the configuration, not as a TypeError or UserError in the stage after training."""
    values = yaml.safe_load(TINY.read_text())
    generated, clutter = values.get("generated", {}), values["clutter"]
    with pytest.raises(ValueError, match=r"generated.objects: expected a generated family .*got 'generated_eval'"):
        ExperimentConfig.from_dict({**values, "generated": {**generated, "objects": "generated_eval"}})
    with pytest.raises(ValueError, match=r"generated.objects: 'generated:evil' is no generated family"):
        ExperimentConfig.from_dict({**values, "generated": {**generated, "objects": "generated:evil"}})
    with pytest.raises(ValueError, match=r"generated.objects: expected a generated family .*got 'simple'"):
        ExperimentConfig.from_dict({**values, "generated": {**generated, "objects": "simple"}})
    with pytest.raises(ValueError, match=r"clutter.generated_objects: expected a generated family .*got 'generatedx'"):
        ExperimentConfig.from_dict({**values, "clutter": {**clutter, "generated_objects": "generatedx"}})
    config = ExperimentConfig.from_dict({**values, "generated": {**generated, "objects": "generated:eval:3"}})
    assert config.generated.members() == ["gen_eval_000", "gen_eval_001", "gen_eval_002"]


@pytest.mark.slow
def test_arm_check_reruns_the_final_network_on_the_same_scenes_with_the_ur10(tiny_run):
    run_dir, results, _ = tiny_run
    check = results["arm_check"]
    assert check["robot"] == "ur10" and list(check["methods"]) == ["strategy_B"]
    entry = check["methods"]["strategy_B"]
    free = results["outcomes"]["strategy_B"]
    arm = entry["outcomes"]
    assert [(o["object"], o["number"], o["seed"]) for o in arm] == [(o["object"], o["number"], o["seed"]) for o in free]
    first = lambda o: o["successes"].index(True) if True in o["successes"] else None
    assert entry["same_first_success"] == pytest.approx(np.mean([first(a) == first(f) for a, f in zip(arm, free)]))
    scenes = results["config"]["evaluation"]["scenes_per_object"]
    assert sorted(entry["table"]) == ["bar", "cup"] and all(row["n"] == scenes for row in entry["table"].values())
    text = (run_dir / "report.md").read_text()
    assert "## The same networks executed by the UR-10 arm" in text and "UR-10 arm check" in text


@pytest.mark.slow
def test_generated_objects_are_scored_zero_shot_beside_the_policy_baselines(tiny_run):
    run_dir, results, _ = tiny_run
    generated = results["generated"]
    assert generated["objects"] == ["gen_eval_000", "gen_eval_001"] and generated["family"] == "generated:eval:2"
    assert list(generated["methods"]) == ["strategy_B", "joint", "analytic", "quasi_random"]
    for label, table in generated["methods"].items():
        assert ev.table_objects(table) == generated["objects"] and all(table[n]["n"] == 1 for n in generated["objects"])
        outcomes = [ev.SceneOutcome.from_dict(o) for o in generated["outcomes"][label]]
        assert (
            ev.per_object_scores(outcomes, 4, generated["objects"])["gen_eval_001"]["successes"]
            == table["gen_eval_001"]["successes"]
        )
    # their own held-out scenes: the seeds of the generated names, disjoint from the training store
    assert [o["seed"] for o in generated["outcomes"]["joint"]] == [
        ev.heldout_seed(results["config"]["evaluation"]["seed"], n, 0) for n in generated["objects"]
    ]
    assert generated["disjoint_from_training"]["shared_seeds"] == 0
    assert "## Generated objects, zero-shot" in (run_dir / "report.md").read_text()


@pytest.mark.slow
def test_robustness_reruns_the_final_networks_on_the_same_scenes_under_randomization(tiny_run):
    run_dir, results, _ = tiny_run
    robust = results["robustness"]
    assert robust["randomization"] == "default" and robust["scenes_per_object"] == 2
    assert list(robust["methods"]) == ["strategy_B", "joint", "randomized"]
    assert robust["seeds"] == results["heldout"]["seeds"]  # the nominal evaluation's reset seeds
    trained = robust["randomized_network"]
    nominal_outcomes = {**results["outcomes"], "randomized": trained["outcomes"]}
    scene_ids = lambda outcomes: [(o["object"], o["number"], o["seed"]) for o in outcomes]
    for label, entry in robust["methods"].items():
        assert scene_ids(entry["outcomes"]) == scene_ids(nominal_outcomes[label]), label
        outcomes = [ev.SceneOutcome.from_dict(o) for o in entry["outcomes"]]
        recomputed = ev.per_object_scores(outcomes, 4, ["bar", "cup"])
        assert all(entry["randomized"][n]["successes"] == recomputed[n]["successes"] for n in ("bar", "cup"))
        nominal = trained["table"] if label == "randomized" else results["methods"][label]
        assert all(entry["nominal"][n]["successes"] == nominal[n]["successes"] for n in ("bar", "cup"))
    # the randomized network: joint training (one baseline task on every object) on the randomized store
    assert [h["task"] for h in trained["training"]] == ["randomized_all"]
    assert trained["training"][0]["datasets"] == [results["data"]["randomized"]["path"]]
    assert trained["training"][0]["epochs"] == results["config"]["baseline_epochs"]
    by_label = {t["target"]: t for t in results["targets"]}
    assert by_label["joint: drop of mean success@1 under the randomization"]["met"] is None
    within = by_label["randomized: mean success@1 under the randomization within 0.03 of joint's at nominal conditions"]
    randomized1 = np.mean([robust["methods"]["randomized"]["randomized"][n]["success_at"][0] for n in ("bar", "cup")])
    joint1 = np.mean([results["methods"]["joint"][n]["success_at"][0] for n in ("bar", "cup")])
    assert within["value"] == pytest.approx(randomized1 - joint1) and within["met"] == (randomized1 - joint1 >= -0.03)
    assert "randomized: mean success@1 under the randomization no more than 0.02 below its own nominal" in by_label
    text = (run_dir / "report.md").read_text()
    assert "| Joint training on randomized data |" in text and "| reported |" in text


@pytest.mark.slow
def test_the_randomized_store_is_collected_under_a_key_of_its_own(tiny_run):
    from grasp_env.store import GraspDataset

    _, results, _ = tiny_run
    nominal, randomized = Path(results["data"]["path"]), Path(results["data"]["randomized"]["path"])
    assert randomized.parent.name == results["data"]["randomized"]["key"] != nominal.parent.name
    assert randomized.parent.parent == nominal.parent.parent  # the same cache folder
    with GraspDataset(nominal) as plain, GraspDataset(randomized) as varied:
        assert "randomization" not in plain.attrs["env_kwargs"]
        assert varied.attrs["env_kwargs"]["randomization"] == "default"
        assert "randomization" in varied.scene(0).scene and "randomization" not in plain.scene(0).scene
        # the same collection otherwise: the same scene seeds
        assert [varied.scene(i).seed for i in range(len(varied))] == [plain.scene(i).seed for i in range(len(plain))]


def test_config_refuses_robustness_settings_out_of_range():
    values = yaml.safe_load(TINY.read_text())
    robustness = values["robustness"]
    with pytest.raises(ValueError, match=r"robustness.methods: expected methods this run trains .*got \['nope'\]"):
        ExperimentConfig.from_dict({**values, "robustness": {**robustness, "methods": ["nope"]}})
    with pytest.raises(ValueError, match=r"robustness.methods: .*got \['randomized'\]"):  # train_randomized's
        ExperimentConfig.from_dict({**values, "robustness": {**robustness, "methods": ["randomized"]}})
    with pytest.raises(ValueError, match=r"robustness.scenes_per_object: expected at most .* = 2 .*got 3"):
        ExperimentConfig.from_dict({**values, "robustness": {**robustness, "scenes_per_object": 3}})
    with pytest.raises(ValueError, match=r"robustness.randomization: expected one that varies something"):
        ExperimentConfig.from_dict({**values, "robustness": {**robustness, "randomization": {}}})
    with pytest.raises(ValueError, match=r"robustness.*no file 'no_such.yaml'"):
        ExperimentConfig.from_dict({**values, "robustness": {**robustness, "randomization": "no_such.yaml"}})
    # a mapping is kept as the resolved config, so results.json reads back to the same configuration
    config = ExperimentConfig.from_dict({**values, "robustness": {"randomization": {"depth": {"holes": [1, 2]}}}})
    assert config.robustness.randomization["depth"]["holes"] == (1, 2) and not config.robustness.active
    assert ExperimentConfig.from_dict(json.loads(json.dumps(config.to_dict()))) == config


@pytest.mark.slow
def test_clearing_benchmark_section_scores_every_method_on_held_out_rounds(tiny_run):
    from grasp_env.collection.clearing import round_seeds

    run_dir, results, _ = tiny_run
    config, clutter = results["config"]["clutter"], results["clutter"]
    assert list(clutter["families"]) == ["built-in", "generated"]
    assert list(clutter["families"]["built-in"]["methods"]) == ["strategy_B", "clutter", "analytic", "quasi_random"]
    assert clutter["families"]["generated"]["objects"] == ["gen_eval_000", "gen_eval_001"]
    stored, _ = ev.store_scene_keys(
        [results["data"]["path"], *(d["path"] for d in results["data"]["clutter"].values())]
    )
    assert list(clutter["families"]["generated"]["methods"]) == ["clutter", "analytic", "quasi_random"]  # headline
    for family, entry in clutter["families"].items():
        assert list(entry["methods"])[-2:] == ["analytic", "quasi_random"], family
        for layouts in entry["methods"].values():
            assert list(layouts) == ["pile", "packed"]
            for layout, run in layouts.items():
                rounds, scores = run["rounds"], run["scores"]
                assert [(r["seed"], r["policy_seed"]) for r in rounds] == [
                    tuple(s) for s in round_seeds(clutter["seed"], layout, config["rounds"])
                ]
                assert not {r["seed"] for r in rounds} & set(stored.tolist())  # held out from every store
                grasps, successes = sum(r["grasps"] for r in rounds), sum(r["successes"] for r in rounds)
                assert scores["grasps"] == grasps and scores["successes"] == successes
                assert scores["objects_total"] == config["num_objects"] * config["rounds"]
                assert scores["dr"] == pytest.approx(
                    sum(r["objects_cleared"] for r in rounds) / scores["objects_total"]
                )
                assert all(len(r["failure_reasons"]) == r["grasps"] for r in rounds)
                assert all(set(r["objects"]) <= set(entry["objects"]) for r in rounds)
                assert run["protocol"] == clutter["protocols"][layout]  # recorded with every result
                assert run["protocol"]["name"] == f"vgn-{layout} (num_objects={config['num_objects']})"
                assert "across_seeds" not in run  # one seed: the entry as before
    # the clutter network learned from the single-object store and both clutter stores, and is scored on single
    # objects like every method
    history = results["training"]["clutter"]  # from the joint network's weights: its task, then the clutter task
    assert [h["task"] for h in history] == ["joint_all", "clutter_all"]
    assert history[-1]["epochs"] == config["epochs"] == 2 != results["config"]["continual_epochs"]
    assert "for 2 epochs starting from the weights of `joint`" in (run_dir / "report.md").read_text()
    datasets = history[-1]["datasets"]
    assert datasets == [results["data"]["path"], *(d["path"] for d in results["data"]["clutter"].values())]
    assert [d["seed"] for d in results["data"]["clutter"].values()] == [11, 12]
    assert all(d["summary"]["trials"] == config["trials_per_layout"] for d in results["data"]["clutter"].values())
    assert ev.table_objects(results["methods"]["clutter"]) == ["bar", "cup"]
    policies = clutter["families"]["built-in"]["methods"]
    assert policies["clutter"]["pile"]["policy"]["avoid_failed"] is not None
    assert policies["analytic"]["pile"]["policy"]["avoid_failed"] is not None
    # the picture is the benchmark's round 0, drawn
    text = (run_dir / "report.md").read_text()
    for layout, picture in clutter["pictures"]["clutter"].items():
        assert (run_dir / picture["file"]).read_bytes()[:4] == b"\x89PNG" and f"({picture['file']})" in text
        assert picture["round"] == clutter["families"]["built-in"]["methods"]["clutter"][layout]["rounds"][0]
    assert [t for t in results["targets"] if t["target"] == "clutter: pile GSR"]
    assert clutter["seeds"] == [clutter["seed"]] and f"protocol vgn-pile (num_objects={config['num_objects']})" in text


def test_presets_load_and_share_the_pipeline():
    configs = {
        p: ExperimentConfig.from_yaml(REPO / "configs" / "reproduce" / f"{p}.yaml")
        for p in ("tiny", "quick", "quick_paper", "paper", "best")
    }
    quick, paper = configs["quick_paper"], configs["paper"]
    # The quick_paper preset is the paper's pipeline on less data: same stages, model, optimiser and epochs.
    for field in (
        "simple_objects",
        "complex_objects",
        "strategies",
        "baselines",
        "model",
        "train",
        "ewc",
        "baseline_epochs",
        "continual_epochs",
        "val_fraction",
        "augment",
    ):
        assert getattr(quick, field) == getattr(paper, field), field
    assert paper.data.trials_per_object == 1000 and paper.evaluation.scenes_per_object >= 50
    assert paper.feature_sources.trials_per_object == [100, 300, 1000]
    assert (paper.baseline_epochs, paper.continual_epochs) == (15, 7)
    # The best preset learns from the paper preset's data (the same collection, so the same cached store) in the
    # same stages and with the same epochs.
    best = configs["best"]
    assert best.data == paper.data and best.all_objects == paper.all_objects
    for field in ("strategies", "baselines", "baseline_epochs", "continual_epochs", "feature_sources"):
        assert getattr(best, field) == getattr(paper, field), field
    # The quick preset (the main job) is the best preset's recipe on the quick_paper preset's budget.
    main = configs["quick"]
    for field in (
        "strategies",
        "model",
        "train",
        "ewc",
        "baseline_epochs",
        "val_fraction",
        "augment",
        "headline",
    ):
        assert getattr(main, field) == getattr(best, field), field
    for field in ("test_time_symmetries", "min_distance_px", "min_angle_deg", "proposals", "robot"):
        assert getattr(main.evaluation, field) == getattr(best.evaluation, field), field
    for field in ("init_from", "avoid_failed", "analytic_avoid_failed", "num_objects", "layouts", "headline"):
        assert getattr(main.clutter, field) == getattr(best.clutter, field), field
    assert main.data == configs["quick_paper"].data and main.compare_with == []
    assert best.evaluation.scenes_per_object == paper.evaluation.scenes_per_object and best.evaluation.seed == 1
    # robustness under the default randomization: the tiny preset covers the stage, the best preset measures it
    for name, methods in (("tiny", ["strategy_B", "joint"]), ("best", ["joint", "strategy_B"])):
        spec = configs[name].robustness
        assert spec.methods == methods and spec.train_randomized and spec.randomization == "default", name


def test_config_names_are_unique_across_the_config_folders():
    """Runs are named by their config (reproduce presets and task sequences); the benchmark's hyperparameter file
    names no run."""
    names = {}
    for path in sorted((REPO / "configs").rglob("*.yaml")):
        if path.parent.name == "benchmark":
            continue
        name = yaml.safe_load(path.read_text())["name"]
        assert name not in names, f"{path} and {names[name]} are both named {name!r}"
        names[name] = path
    assert {p.parent.name for p in names.values()} == {"reproduce", "sequence"}


@pytest.mark.slow
def test_a_rebuilt_report_states_the_clutter_settings_left_unset(tiny_run, tmp_path):
    """results.json stores no number as null, so unset settings (None) are read from the config section, which
    is read as written: a rebuilt report says the networks may repeat a failure and the network was trained from
    scratch."""
    import shutil

    from learners.experiment.run import rebuild_report

    run_dir, _results, _ = tiny_run
    copy = tmp_path / "tiny"
    shutil.copytree(run_dir, copy)
    stored = json.loads((copy / "results.json").read_text())
    stored["config"]["clutter"].update(avoid_failed=None, analytic_avoid_failed=None, init_from=None)
    (copy / "results.json").write_text(json.dumps(stored))
    text = rebuild_report(copy).read_text()
    assert "the networks may repeat it; the analytic grasp may repeat it" in text
    assert "uniformly), for 2 epochs from scratch:" in text
    assert "starting from the weights of `joint`" in (run_dir / "report.md").read_text()


@pytest.mark.slow
def test_a_run_to_compare_with_that_is_missing_is_skipped_with_a_note(tiny_run):
    _, results, output = tiny_run
    assert "note: comparison skipped for" in output and "no_such_run" in output
    assert results["config"]["compare_with"] == []


@pytest.mark.slow
def test_a_finished_run_is_never_replaced_without_overwrite(tiny_run):
    run_dir, _, _ = tiny_run
    before = {name: (run_dir / name).read_bytes() for name in ("results.json", "report.md")}
    command = [
        sys.executable,
        str(REPO / "scripts" / "reproduce.py"),
        "--preset",
        "tiny",
        "--output-root",
        str(run_dir.parent),
        "--set",
        f"data.cache_dir={run_dir.parent / 'data'}",
        "--set",
        "train.seed=1",
    ]
    done = subprocess.run(command, cwd=run_dir.parent, capture_output=True, text=True, timeout=120)
    assert done.returncode == 2 and "Traceback" not in done.stderr
    assert done.stderr.strip().splitlines() == [
        f"error: {run_dir} already holds a finished reproduction run (report.md, results.json); refusing to replace "
        "it: give another name or folder, or --overwrite to replace it"
    ]
    assert {name: (run_dir / name).read_bytes() for name in before} == before


def test_runs_to_compare_with_split_into_present_and_missing(tmp_path):
    from learners.experiment.run import split_compared_runs

    (tmp_path / "done").mkdir()
    (tmp_path / "done" / "results.json").write_text("{}")
    (tmp_path / "started").mkdir()
    dirs = [tmp_path / "started", tmp_path / "done", tmp_path / "absent"]
    assert split_compared_runs(dirs) == (
        [str(tmp_path / "done")],
        [str(tmp_path / "started"), str(tmp_path / "absent")],
    )


@pytest.mark.slow
def test_results_pages_and_the_readme_block_are_rendered_from_results_json(tiny_run, tmp_path):
    """Every figure of the page and of the README block is the run's own (no hand-typed number), and rendering
    again replaces the block instead of adding to it."""
    run_dir, results, _ = tiny_run
    readme = tmp_path / "README.md"
    readme.write_text("intro\n<!-- results:begin -->\nstale\n<!-- results:end -->\nrest\n")
    command = [
        sys.executable,
        str(REPO / "scripts" / "render_results.py"),
        str(run_dir),
        "--pages",
        str(tmp_path / "results"),
        "--readme",
        str(readme),
    ]
    for _ in range(2):
        done = subprocess.run(command, capture_output=True, text=True, timeout=120)
        assert done.returncode == 0, done.stderr
    page = (tmp_path / "results" / "tiny.md").read_text()
    k = results["config"]["evaluation"]["proposals"]
    for method, table in results["methods"].items():
        objects = [name for name in table if not name.startswith("_")]
        successes = sum(table[name]["successes"][k - 1] for name in objects)
        scenes = sum(table[name]["n"] for name in objects)
        mean = sum(table[name]["success_at"][k - 1] for name in objects) / len(objects)
        low, high = ev.wilson_interval(successes, scenes)
        assert f"{mean:.3f} [{low:.3f}, {high:.3f}]" in page, method
    assert results["versions"]["git_commit"] in page and " ".join(results["command"]) in page
    # the robustness section: each network's nominal and randomized mean success@1, as the run's report has them
    robust = page.split("## Robustness under domain randomization", 1)[1].split("\n## ", 1)[0]
    report = (run_dir / "report.md").read_text().split("## Robustness under domain randomization", 1)[1]
    assert robust.strip() and report.startswith(robust.split("\n## ")[0])
    for label in results["robustness"]["methods"]:
        assert f"| {method_label(label)} |" in robust
    for line in page.splitlines():
        if line.startswith("![") and "](" in line:
            assert (tmp_path / "results" / line.split("](")[1].rstrip(")")).read_bytes()[:4] == b"\x89PNG"
    text = readme.read_text()
    assert text.startswith("intro\n<!-- results:begin -->\n") and text.endswith("<!-- results:end -->\nrest\n")
    assert "stale" not in text and text.count("| method |") == 1 and "(" + f"{tmp_path / 'results'}/tiny.md" in text
    assert "- [tiny](tiny.md)" in (tmp_path / "results" / "index.md").read_text()


def test_rendering_a_folder_without_results_is_a_user_error(tmp_path):
    done = subprocess.run(
        [sys.executable, str(REPO / "scripts" / "render_results.py"), str(tmp_path)],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert done.returncode == 2 and done.stderr.startswith("error: ") and "results.json" in done.stderr
