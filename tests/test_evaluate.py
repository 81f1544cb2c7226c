"""Closed-loop evaluation (learners.evaluation.closed_loop): success@k counting on scripted outcomes, Wilson intervals,
held-out seeds disjoint from the collector's, continual-learning metrics on hand-computed matrices, and the
real env: parallel workers give the same outcomes as one process, and the evaluation repeats by seed."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import gymnasium
import numpy as np
import pytest
import yaml
from gymnasium import spaces

import learners.evaluation.closed_loop as ev

REPO = Path(__file__).resolve().parents[1]
SCRIPTED_ID = "ScriptedGraspTest-v0"


class ScriptedGraspEnv(gymnasium.Env):
    """A grasp env whose outcome is scripted by the scene: an action succeeds iff its x equals the scene's
    ``good_x``. It records every (scene, action) it executes and checks that each step follows a replay."""

    # gymnasium.Env declares metadata as an instance attribute: mypy refuses a ClassVar override, and
    # gym.make reads it from the class, so it stays a class-level dict
    metadata = {"render_modes": []}  # noqa: RUF012

    def __init__(self, objects=None, **_: object) -> None:
        self.action_space = spaces.Box(-1, 1, (3,), np.float32)
        self.observation_space = spaces.Box(0, 255, (4, 4, 4), np.uint8)
        self.scene: dict | None = None
        self.executed: list[tuple[str, int, float]] = []

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.scene = dict(options["scene"])
        return np.zeros((4, 4, 4), np.uint8), {"scene": self.scene}

    def step(self, action):
        assert self.scene is not None, "step without a replayed scene"
        success = bool(np.isclose(action[0], self.scene["good_x"]))
        self.executed.append((self.scene["object"], self.scene["number"], float(action[0])))
        self.scene = None
        return (
            np.zeros((4, 4, 4), np.uint8),
            float(success),
            True,
            False,
            {"is_success": success, "failure_reason": "none" if success else "missed"},
        )


if SCRIPTED_ID not in gymnasium.registry:
    gymnasium.register(SCRIPTED_ID, entry_point=ScriptedGraspEnv)


def scripted_scene(name: str, number: int, good_x: float) -> ev.HeldOutScene:
    blank = np.zeros((4, 4))
    return ev.HeldOutScene(
        object_name=name,
        number=number,
        seed=100 + number,
        scene={"object": name, "number": number, "good_x": good_x},
        observation=np.zeros((4, 4, 4), np.uint8),
        depth=blank,
        mask=blank.astype(np.uint8),
        intrinsics=np.eye(3),
        extrinsics=np.eye(4),
    )


def ranked(xs: list[float]) -> np.ndarray:
    return np.array([[x, 0.0, 0.0] for x in xs], dtype=np.float32).reshape(-1, 3)


# ----------------------------------------------------------------------------------------------------
# Counting


def test_success_at_k_counts_first_success_ranks():
    # Six scenes: first success at rank 1, never, 3, 2, 4, never.
    ranks = [1, 0, 3, 2, 4, 0]
    assert ev.success_at_k(ranks, 4).tolist() == pytest.approx([1 / 6, 2 / 6, 3 / 6, 4 / 6])
    assert ev.success_at_k(ranks, 2).tolist() == pytest.approx([1 / 6, 2 / 6])
    with pytest.raises(ValueError):
        ev.success_at_k([], 4)
    with pytest.raises(ValueError):
        ev.success_at_k([-1, 2], 4)


def test_runner_tries_ranks_in_order_on_replayed_scenes_and_stops_at_first_success():
    # Good action at rank 2 for the bar, never for the box, rank 1 for scene 2, and a policy that gave
    # only two proposals for the last scene (ranks 3-4 are counted as failures without a trial).
    scenes = [
        scripted_scene("bar", 0, 0.2),
        scripted_scene("box", 1, 0.9),
        scripted_scene("bar", 2, 0.1),
        scripted_scene("box", 3, 0.7),
    ]
    actions = [
        ranked([0.1, 0.2, 0.3, 0.4]),
        ranked([0.1, 0.2, 0.3, 0.4]),
        ranked([0.1, 0.2, 0.3, 0.4]),
        ranked([0.5, 0.6]),
    ]
    with ev.TrialRunner({}, workers=0, env_id=SCRIPTED_ID) as runner:
        outcomes = runner.run(scenes, actions, k=4)
        executed = list(runner.pool.envs.get(runner.job.env).unwrapped.executed)
    assert [o.successes for o in outcomes] == [[False, True], [False] * 4, [True], [False] * 4]
    assert outcomes[3].failure_reasons == ["missed", "missed", ev.NO_PROPOSAL, ev.NO_PROPOSAL]
    assert [o.first_success for o in outcomes] == [2, None, 1, None]
    assert executed == [
        ("bar", 0, pytest.approx(0.1)),
        ("bar", 0, pytest.approx(0.2)),
        *[("box", 1, pytest.approx(x)) for x in (0.1, 0.2, 0.3, 0.4)],
        ("bar", 2, pytest.approx(0.1)),
        ("box", 3, pytest.approx(0.5)),
        ("box", 3, pytest.approx(0.6)),
    ]
    assert runner.trials_run == 2 + 4 + 1 + 2
    table = ev.per_object_scores(outcomes, 4, ["bar", "box"])
    assert table["bar"]["n"] == 2 and table["bar"]["success_at"] == [0.5, 1.0, 1.0, 1.0]
    assert table["box"]["success_at"] == [0.0, 0.0, 0.0, 0.0]
    assert table["bar"]["successes"] == [1, 2, 2, 2]
    assert table["bar"]["ci95"][0] == pytest.approx(list(ev.wilson_interval(1, 2)))
    assert table["box"]["outcomes"] == {"missed": 6, ev.NO_PROPOSAL: 2}
    assert ev.mean_success_at(table, 1) == pytest.approx(0.25)


def test_runner_k_limits_the_ranks_tried():
    scenes = [scripted_scene("bar", 0, 0.4)]
    with ev.TrialRunner({}, workers=0, env_id=SCRIPTED_ID) as runner:
        (outcome,) = runner.run(scenes, [ranked([0.1, 0.2, 0.3, 0.4])], k=2)
    assert outcome.successes == [False, False] and outcome.first_success is None


def test_outcome_round_trips_through_dict():
    outcome = ev.SceneOutcome("cup", 3, 12345, [False, True], ["missed", "none"])
    assert ev.SceneOutcome.from_dict(outcome.to_dict()) == outcome


# ----------------------------------------------------------------------------------------------------
# Wilson interval


def test_wilson_interval_matches_known_values():
    # Reference values (Newcombe 1998, table I; e.g. 81/263 -> 0.2553-0.3662) and 8/10 -> 0.4902-0.9433.
    assert ev.wilson_interval(81, 263) == pytest.approx((0.2553, 0.3662), abs=1e-4)
    assert ev.wilson_interval(8, 10) == pytest.approx((0.4902, 0.9433), abs=1e-4)
    low, high = ev.wilson_interval(0, 10)
    assert low == 0.0 and high == pytest.approx(0.2775, abs=1e-4)
    low, high = ev.wilson_interval(10, 10)
    assert high == 1.0 and low == pytest.approx(0.7225, abs=1e-4)
    with pytest.raises(ValueError):
        ev.wilson_interval(3, 2)
    with pytest.raises(ValueError):
        ev.wilson_interval(0, 0)


# ----------------------------------------------------------------------------------------------------
# Seeds


def test_heldout_seeds_are_disjoint_from_the_collectors_seeds_of_every_preset():
    from grasp_env.collection.collector import scene_seeds

    for preset in ("tiny", "quick", "quick_paper", "paper", "best"):
        with open(REPO / "configs" / "reproduce" / f"{preset}.yaml") as f:
            config = yaml.safe_load(f)
        objects = config["simple_objects"] + config["complex_objects"]
        data, evaluation = config["data"], config["evaluation"]
        scenes = len(objects) * -(-data["trials_per_object"] // data["trials_per_scene"])
        # Extras of class balance come after the base scenes: cover 10x more indices than the base.
        training = {scene_seeds(data["seed"], i)[0] for i in range(scenes * (11 if data["min_positives"] else 1))}
        heldout = ev.heldout_seeds(evaluation["seed"], objects, evaluation["scenes_per_object"])
        flat = [s for seeds in heldout.values() for s in seeds]
        assert len(set(flat)) == len(flat), "held-out seeds repeat"
        ev.check_disjoint(flat, training)
        assert not set(flat) & training


def test_heldout_seeds_are_repeatable_and_depend_on_seed_object_and_number():
    a = ev.heldout_seeds(1, ["bar", "cup"], 3)
    assert a == ev.heldout_seeds(1, ["bar", "cup"], 3)
    assert a["bar"] == ev.heldout_seeds(1, ["bar"], 3)["bar"], "an object's seeds must not depend on the list"
    assert set(a["bar"]).isdisjoint(a["cup"])
    assert set(a["bar"]).isdisjoint(ev.heldout_seeds(2, ["bar"], 3)["bar"])
    assert all(0 <= s < 2**63 for s in a["bar"])


def test_check_disjoint_raises_on_overlap():
    ev.check_disjoint([1, 2, 3], [4, 5])
    with pytest.raises(ValueError, match="overlap"):
        ev.check_disjoint([1, 2, 3], [3, 4])


def test_check_against_training_store_catches_a_shared_seed_or_pose(tmp_path):
    from grasp_env.store import TrialTable, write_dataset
    from grasp_env.testing import random_scene_record

    rng = np.random.default_rng(0)
    scene, trials = random_scene_record(rng, 0)
    heldout_seed = ev.heldout_seed(1, "box", 0)
    heldout = [
        dataclasses.replace(
            scripted_scene("box", 0, 0.0), seed=heldout_seed, scene={"object": "box", "position": [0.6, 0.0, 0.01]}
        )
    ]
    clean = tmp_path / "clean.h5"
    write_dataset(clean, [scene], trials, {"env_id": "test", "env_kwargs": {}, "renderer": "test"})
    assert ev.check_heldout_against_training(heldout, [clean])["shared_seeds"] == 0

    same_seed = tmp_path / "same_seed.h5"
    write_dataset(
        same_seed,
        [dataclasses.replace(scene, seed=heldout_seed)],
        trials,
        {"env_id": "test", "env_kwargs": {}, "renderer": "test"},
    )
    with pytest.raises(ValueError, match="reset seeds"):
        ev.check_heldout_against_training(heldout, [same_seed])

    same_pose = tmp_path / "same_pose.h5"
    write_dataset(
        same_pose,
        [
            dataclasses.replace(
                scene, scene={"object": "box", "position": [0.6, 0.0, 0.01], "orientation": [0, 0, 0, 1]}
            )
        ],
        TrialTable.concat([trials]),
        {"env_id": "test", "env_kwargs": {}, "renderer": "test"},
    )
    with pytest.raises(ValueError, match="pose"):
        ev.check_heldout_against_training(heldout, [same_pose])


# ----------------------------------------------------------------------------------------------------
# Continual-learning metrics


def test_continual_metrics_match_hand_computed_values():
    # 3 tasks x 4 objects: objects 0, 1 learned at task 0 (baseline), 2 at task 1, 3 at task 2; NaN = not seen.
    nan = np.nan
    matrix = np.array([[0.8, 0.6, nan, nan], [0.7, 0.7, 0.9, nan], [0.5, 0.65, 0.6, 1.0]])
    metrics = ev.continual_metrics(matrix, [0, 0, 1, 2])
    assert metrics["average_final"] == pytest.approx((0.5 + 0.65 + 0.6 + 1.0) / 4)
    # BWT over objects 0-2: (0.5 - 0.8) + (0.65 - 0.6) + (0.6 - 0.9) = -0.55, / 3
    assert metrics["backward_transfer"] == pytest.approx(-0.55 / 3)
    # Forgetting: max over tasks before the last minus final: 0.8 - 0.5, 0.7 - 0.65, 0.9 - 0.6.
    assert metrics["forgetting"] == pytest.approx({0: 0.3, 1: 0.05, 2: 0.3})
    assert metrics["average_forgetting"] == pytest.approx(0.65 / 3)
    assert metrics["max_forgetting"] == pytest.approx(0.3)
    # Learning accuracy: each object's score right after its own task: 0.8, 0.6, 0.9, 1.0.
    assert metrics["learning_accuracy"] == pytest.approx(3.3 / 4)
    # Learning gain needs the score before the task, which is NaN here for objects 2 and 3 (naive runs
    # evaluate only the objects seen so far).
    assert metrics["learning_gain"] == {}


def test_learning_gain_is_what_each_task_adds_to_its_own_object():
    # Strategy runs evaluate every object after every task, so the score before a task is known.
    matrix = np.array([[0.8, 0.2, 0.3], [0.7, 0.6, 0.35], [0.7, 0.5, 0.3]])
    metrics = ev.continual_metrics(matrix, [0, 1, 2])
    assert metrics["learning_gain"] == pytest.approx({1: 0.6 - 0.2, 2: 0.3 - 0.35})
    assert metrics["average_learning_gain"] == pytest.approx((0.4 - 0.05) / 2)
    assert metrics["learning_accuracy"] == pytest.approx((0.8 + 0.6 + 0.3) / 3)


def test_continual_metrics_refuse_missing_entries_after_learning():
    with pytest.raises(ValueError, match="non-finite"):
        ev.continual_metrics(np.array([[0.5, np.nan], [np.nan, 0.5]]), [0, 1])
    with pytest.raises(ValueError, match="learned_at"):
        ev.continual_metrics(np.zeros((2, 2)), [0, 2])


def test_continual_metrics_of_a_single_task_have_no_forgetting():
    metrics = ev.continual_metrics(np.array([[0.4, 0.6]]), [0, 0])
    assert metrics["average_final"] == pytest.approx(0.5)
    assert metrics["forgetting"] == {} and np.isnan(metrics["average_forgetting"])


# ----------------------------------------------------------------------------------------------------
# The real env


@pytest.fixture(scope="module")
def real_scenes():
    return ev.make_heldout_scenes(["bar", "box"], 3, seed=4, env_kwargs={"robot": "gripper", "image_size": 32})


def test_heldout_scenes_repeat_by_seed_and_show_their_object(real_scenes):
    again = ev.make_heldout_scenes(["box"], 3, seed=4, env_kwargs={"robot": "gripper", "image_size": 32})
    boxes = [s for s in real_scenes if s.object_name == "box"]
    assert [s.scene for s in again] == [s.scene for s in boxes]
    assert all(np.array_equal(a.observation, b.observation) for a, b in zip(again, boxes))
    assert all(s.scene["object"] == s.object_name and s.mask.any() for s in real_scenes)
    assert [s.seed for s in boxes] == ev.heldout_seeds(4, ["box"], 3)["box"]


def test_policies_give_ranked_actions_repeatable_by_seed(real_scenes):
    from grasp_env.collection.policies import PrincipalAxisPolicy, QuasiRandomPolicy

    first = ev.policy_actions(QuasiRandomPolicy(), real_scenes, 4, seed=7)
    assert all(a.shape == (4, 3) and len(np.unique(a, axis=0)) == 4 for a in first)
    assert all(np.array_equal(a, b) for a, b in zip(first, ev.policy_actions(QuasiRandomPolicy(), real_scenes, 4, 7)))
    assert not np.array_equal(first[0], ev.policy_actions(QuasiRandomPolicy(), real_scenes, 4, 8)[0])
    analytic = ev.policy_actions(PrincipalAxisPolicy(), real_scenes, 1, seed=7)
    assert all(a.shape == (1, 3) for a in analytic)


def test_parallel_workers_give_the_same_outcomes_as_one_process(real_scenes):
    from grasp_env.collection.policies import QuasiRandomPolicy

    actions = ev.policy_actions(QuasiRandomPolicy(), real_scenes, 4, seed=3)
    kwargs = {"robot": "gripper", "image_size": 32, "objects": ["bar", "box"]}
    with ev.TrialRunner(kwargs, workers=0) as runner:
        serial = runner.run(real_scenes, actions, 4, stop_at_success=False)
    with ev.TrialRunner(kwargs, workers=2) as runner:
        parallel = runner.run(real_scenes, actions, 4, stop_at_success=False)
        # The same actions again on the restored scenes: replay is exact, outcomes repeat.
        again = runner.run(real_scenes, actions, 4, stop_at_success=False)
    assert [o.to_dict() for o in serial] == [o.to_dict() for o in parallel] == [o.to_dict() for o in again]
    assert all(len(o.successes) == 4 for o in serial)
    assert all(
        r in ("none", "nothing_under_pixel", "unreachable", "table_collision", "missed", "slipped")
        for o in serial
        for r in o.failure_reasons
    )


def test_evaluate_script_scores_a_policy_and_writes_json(tmp_path):
    import json
    import subprocess
    import sys

    out = tmp_path / "scores.json"
    done = subprocess.run(
        [
            sys.executable,
            str(REPO / "scripts" / "evaluate.py"),
            "--policy",
            "analytic",
            "--objects",
            "bar",
            "--scenes",
            "2",
            "--workers",
            "0",
            "--image-size",
            "32",
            "--out",
            str(out),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr[-2000:]
    result = json.loads(out.read_text())
    assert result["scores"]["bar"]["n"] == 2 and result["scores"]["bar"]["trials"] == 2
    assert [o["seed"] for o in result["outcomes"]] == ev.heldout_seeds(1, ["bar"], 2)["bar"]
    row = f"| bar | 2 | 2 | {result['scores']['bar']['success_at'][0]:.3f} |"
    assert row in done.stdout


def test_a_user_objects_heldout_scenes_do_not_depend_on_how_its_path_is_spelled(tmp_path, monkeypatch):
    import shutil

    from grasp_env.objects import object_key
    from grasp_env.sim.world import asset_path

    shutil.copy(asset_path("example_block.obj"), tmp_path / "block.obj")
    monkeypatch.chdir(tmp_path)
    kwargs = {"robot": "gripper", "image_size": 16}
    relative = ev.make_heldout_scenes(["block.obj"], 2, seed=5, env_kwargs=kwargs)
    absolute = ev.make_heldout_scenes([str(tmp_path / "block.obj")], 2, seed=5, env_kwargs=kwargs)
    key = object_key("block.obj")
    assert [s.object_name for s in relative] == [s.object_name for s in absolute] == [key, key]
    assert [s.seed for s in relative] == [s.seed for s in absolute] == ev.heldout_seeds(5, [key], 2)[key]
    assert [s.scene for s in relative] == [s.scene for s in absolute]
    heavier = ev.make_heldout_scenes([{"path": "block.obj", "mass": 0.5}], 1, seed=5, env_kwargs=kwargs)
    assert heavier[0].seed != relative[0].seed  # another object, other scenes


def test_proposal_options_are_converted_from_their_command_line_form_and_checked():
    assert ev.proposal_options(True, 3.0, 30.0) == {
        "symmetries": True,
        "min_distance_px": 3.0,
        "min_angle": pytest.approx(np.pi / 6),
    }
    assert ev.proposal_options() == {"symmetries": False, "min_distance_px": 0.0, "min_angle": float("inf")}
    with pytest.raises(ValueError, match="min_distance_px: expected >= 0 pixels, got -1"):
        ev.proposal_options(min_distance_px=-1)
    with pytest.raises(ValueError, match=r"min_angle_deg: expected None or a value in \(0, 90\] degrees, got 120"):
        ev.proposal_options(min_distance_px=3.0, min_angle_deg=120)
