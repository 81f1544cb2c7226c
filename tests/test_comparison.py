"""The RL-vs-supervised comparison (learners/comparison.py) end to end at toy size, and the options of
scripts/compare_rl.py mapped onto its config."""

import importlib.util
import json
from pathlib import Path

import pytest

from learners.rl import comparison

SIZE = 36  # the smallest image SB3's NatureCNN takes
REPO = Path(__file__).resolve().parents[1]


pytestmark = pytest.mark.usefixtures("one_torch_thread")


def compare_script():
    spec = importlib.util.spec_from_file_location("compare_rl", REPO / "scripts" / "compare_rl.py")
    script = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(script)
    return script


def test_compare_script_keeps_the_default_agent_settings_under_its_options():
    script = compare_script()
    config = script.config_from_args(script.parse_args(["--agent-kwargs", '{"PPO": {"n_epochs": 2}}']))
    assert config.agent_kwargs["PPO"] == {**comparison.ComparisonConfig().agent_kwargs["PPO"], "n_epochs": 2}
    assert config.agent_kwargs["PPO+GF"] == comparison.ComparisonConfig().agent_kwargs["PPO+GF"]


def test_comparison_writes_the_table_and_curves_for_every_method(tmp_path):
    from grasp_env.collection.collector import collect

    config = comparison.ComparisonConfig(
        name="tiny",
        output_root=str(tmp_path),
        objects=["box"],
        budgets=[16, 32],
        curve_points=[24],
        agents=["PPO", "PPO+GF"],
        vec_env="dummy",
        eval_workers=0,
        rl_image_size=SIZE,
        supervised_image_size=32,
        eval_scenes=1,
        trials_per_scene=8,
        collect_workers=0,
        supervised_epochs=1,
        supervised_threads=1,
        gf_objects=["cylinder"],
        gf_trials_per_object=8,
        throughput_steps=4,
        agent_kwargs={"PPO": {"n_steps": 4, "batch_size": 8}, "PPO+GF": {"n_steps": 4, "batch_size": 8}},
    )
    results = comparison.run_comparison(config, collect, log=lambda message: None)
    run_dir = tmp_path / "tiny"
    assert set(results["methods"]) == {"random", "supervised", "PPO", "PPO+GF"}
    assert [p["trials"] for p in results["methods"]["supervised"]["points"]] == [16, 32]
    for agent in ("PPO", "PPO+GF"):
        points = results["methods"][agent]["points"]
        assert [p["budget"] for p in points] == [16, 24, 32] and all(p["trials"] <= p["budget"] for p in points)
    assert results["methods"]["PPO+GF"]["image_size"] == 32  # the Grasping Features' checkpoint size
    table = (run_dir / "table.md").read_text().splitlines()
    assert table[0].startswith("| method | 16 trials") and len(table) == 2 + 4
    assert (run_dir / "learning_curves.png").stat().st_size > 0
    assert json.loads((run_dir / "results.json").read_text())["methods"]["supervised"]["points"][0]["budget"] == 16
    assert "## Throughput" in (run_dir / "report.md").read_text()
