"""Scenes of several objects (pile, packed), GraspClear-v0's clearing rule and the clearing benchmark's counts."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from grasp_env.collection.clearing import ClearingJob, clearing_totals, round_seeds
from grasp_env.collection.policies import NoGraspError, PrincipalAxisPolicy
from grasp_env.collection.pool import EnvSpec, run_all
from grasp_env.collection.workers import open_pool
from grasp_env.conventions import (
    CLEAR_ENV_ID,
    DECLINE_ACTION,
    ENV_ID,
    FAILURE_REASONS,
    MAX_SCENE_OBJECTS,
    clearing_action,
)
from grasp_env.envs import scenes
from grasp_env.envs.scenes import SCENE_REST_TOLERANCE
from grasp_env.store.schema import SCHEMA_VERSION

SIZE = 48
#: A corner of the image: the table, nothing under the pixel (a failure without physics).
MISS = np.array([-0.99, -0.99, 0.0], dtype=np.float32)


def object_grasp(info: dict, place: int) -> np.ndarray:
    """The analytic grasp of the object at ``place`` on its true segment (what a perfect segmentation gives)."""
    mask = (info["segmentation"] == place + 1).astype(np.uint8)
    return PrincipalAxisPolicy._grasp_of(mask).action


@pytest.mark.parametrize("layout", ["pile", "packed"])
def test_a_scene_settles_with_every_object_on_the_table_at_rest_and_in_view(make_env, layout):
    env = make_env(objects="simple", robot="gripper", image_size=SIZE, num_objects=4, layout=layout)
    _, info = env.reset(seed=3)
    world = env.unwrapped.world
    assert len(info["objects"]) == 4 and info["settle"]["at_rest"]
    assert world.scene_in_view()
    sim = env.unwrapped.sim
    for body, placed in zip(world.active, info["scene"]["objects"]):
        assert sim.at_rest(body, 1e-2, 1e-1)
        assert sim.distance_to_table(body) > -SCENE_REST_TOLERANCE  # not inside the table
        assert placed["position"][2] > 0.0
    # Every object rests on the table or on another object: none floats, none overlaps (check_rests raises).
    world.check_rests(env.unwrapped._scene)
    assert info["object_poses"].shape == (4, 7) and info["object"] is None
    assert set(np.unique(info["segmentation"])) <= set(range(5)) and info["mask"].any()


def test_a_pile_scene_replays_bit_identically_in_another_env(make_env):
    kwargs = dict(objects="simple", robot="gripper", image_size=SIZE, num_objects=3, layout="pile")
    first, other = make_env(**kwargs), make_env(**kwargs)
    observation, info = first.reset(seed=5)
    action = object_grasp(info, 0)
    step = first.step(action)
    for env in (first, other):
        replayed, replay_info = env.reset(options={"scene": info["scene"]})
        assert np.array_equal(replayed, observation)
        assert np.array_equal(replay_info["object_poses"], info["object_poses"])
        assert replay_info["settle"]["at_rest"]
        again = env.step(action)
        assert again[1] == step[1]
        for key in ("failure_reason", "lift_height", "sim_steps", "grasped", "lifted"):
            assert again[4][key] == step[4][key], key
        assert np.array_equal(again[4]["grasp_pose"], step[4]["grasp_pose"])


def test_a_pile_is_made_on_maximal_coordinate_copies_but_grasped_on_the_envs_own_bodies(make_env, monkeypatch):
    from grasp_env.objects import bodies as object_bodies

    monkeypatch.setattr(scenes, "PILES_ON_COPIES", True)
    env = make_env(objects="simple", robot="gripper", image_size=SIZE, num_objects=3, layout="pile")
    _, info = env.reset(seed=2)
    unwrapped = env.unwrapped
    world, building = unwrapped.world, unwrapped.world.building_world()
    assert building.sim is not unwrapped.sim and building.sim.client is not unwrapped.sim.client
    assert building.sim.maximal_coordinates and not unwrapped.sim.maximal_coordinates
    made = set(building.bodies.values())
    assert len(made) >= 3 and made <= object_bodies._MAXIMAL[building.sim.client]
    assert not object_bodies._MAXIMAL.get(unwrapped.sim.client)  # the grasp's world holds no maximal body
    assert world.active and set(world.active) <= set(world.bodies.values())
    stored = [placed["position"] for placed in info["scene"]["objects"]]
    assert [list(unwrapped.sim.base_pose(body)[0]) for body in world.active] == stored
    copies = [building.sim.base_pose(body) for body in building.active]
    moved = unwrapped.sim.steps_taken
    env.step(object_grasp(info, 0))
    assert unwrapped.sim.steps_taken > moved  # the grasp ran in the env's own world ...
    assert [building.sim.base_pose(body) for body in building.active] == copies  # ... and not on the copies


def test_a_pile_made_on_copies_is_accepted_only_once_it_stays_put_on_the_envs_own_bodies(make_env, monkeypatch):
    checks = []
    original = scenes.SceneWorld.replay_stays_put

    def recording(self, scene):
        stays, steps = original(self, scene)
        checks.append((self, scene.key, stays))
        return stays, steps

    monkeypatch.setattr(scenes.SceneWorld, "replay_stays_put", recording)
    monkeypatch.setattr(scenes, "PILES_ON_COPIES", True)
    kwargs = dict(objects="simple", robot="gripper", image_size=SIZE, num_objects=3, layout="pile")
    env = make_env(**kwargs)
    _, info = env.reset(seed=4)
    world = env.unwrapped.world
    assert checks and all(checked is world for checked, _, _ in checks)  # checked on the env's bodies only
    assert checks[-1][1] == env.unwrapped._scene.key and checks[-1][2]
    _, replayed = make_env(**kwargs).reset(options={"scene": info["scene"]})
    assert replayed["settle"]["at_rest"] and replayed["settle"]["steps"] >= scenes.REPLAY_STILL_STEPS
    # A candidate that never stays put on the env's own bodies is never accepted, however still the copies lie.
    monkeypatch.setattr(scenes, "CLUTTER_MAX_DROPS", 2)
    monkeypatch.setattr(scenes.SceneWorld, "replay_stays_put", lambda self, scene: (False, scenes.REPLAY_CHECK_STEPS))
    with pytest.raises(RuntimeError, match="never accepted: 2 times it was still moving"):
        make_env(**kwargs).reset(seed=4)


def test_a_single_layout_env_refuses_a_clutter_scene_and_bad_arguments(make_env):
    pile = make_env(objects="simple", robot="gripper", image_size=SIZE, num_objects=2, layout="pile")
    _, info = pile.reset(seed=1)
    single = make_env(objects="simple", robot="gripper", image_size=SIZE)
    with pytest.raises(ValueError, match="layout='pile' or 'packed'"):
        single.reset(options={"scene": info["scene"]})
    with pytest.raises(ValueError, match="num_objects"):
        make_env(num_objects=3)
    with pytest.raises(ValueError, match="layout"):
        make_env(num_objects=3, layout="heap")
    assert "multiple_objects" in FAILURE_REASONS


def test_a_clearing_episode_removes_what_it_lifts_and_ends_after_two_failures(make_env):
    env = make_env(CLEAR_ENV_ID, objects="box", robot="gripper", image_size=SIZE, num_objects=3, layout="packed")
    _, info = env.reset(seed=2)
    assert (info["objects_total"], info["objects_left"], info["grasps"]) == (3, 3, 0)
    successes = 0
    for _ in range(3):  # up to three true-segment grasps: each success takes its object away
        before = len(info["objects"])
        _, reward, terminated, _, info = env.step(clearing_action(object_grasp(info, 0)))
        if reward:
            successes += 1
            assert len(info["objects"]) == before - 1 - len(info["lost"])
            assert len(env.unwrapped.world.active) == len(info["objects"])
            assert info["consecutive_failures"] == 0
        else:
            assert len(info["objects"]) == before - len(info["lost"])
        assert info["successes"] == info["objects_cleared"] == successes
        if terminated:
            break
    assert successes >= 1, "no true-segment grasp of a box succeeded"
    if not terminated:  # objects left: two misses in a row end the round
        _, _, terminated, _, info = env.step(clearing_action(MISS))
        assert not terminated and info["consecutive_failures"] == 1 and info["failure_reason"] == "nothing_under_pixel"
        _, _, terminated, _, info = env.step(clearing_action(MISS))
        assert terminated and info["end_reason"] == "failures"
    else:
        assert info["end_reason"] == "cleared" and info["objects_left"] == 0
    with pytest.raises(RuntimeError, match="reset"):
        env.step(clearing_action(MISS))


def test_a_clearing_episode_ends_when_the_policy_declines_or_the_table_is_clear(make_env):
    env = make_env(CLEAR_ENV_ID, objects="box", robot="gripper", image_size=SIZE, num_objects=1, layout="packed")
    observation, info = env.reset(seed=4)
    same, reward, terminated, _, declined = env.step(DECLINE_ACTION)
    assert terminated and reward == 0.0 and declined["end_reason"] == "declined" and declined["grasps"] == 0
    assert np.array_equal(same, observation)
    for seed in range(5, 12):  # a lone box: a true-segment grasp clears the table
        _, info = env.reset(seed=seed)
        _, reward, terminated, _, info = env.step(clearing_action(object_grasp(info, 0)))
        if reward:
            break
    assert reward and terminated and info["end_reason"] == "cleared" and info["objects"] == []
    assert (info["objects_cleared"], info["objects_left"], info["grasps"]) == (1, 0, 1)


def test_the_step_info_lists_the_grasps_failed_since_the_last_success(make_env):
    env = make_env(
        CLEAR_ENV_ID,
        objects="box",
        robot="gripper",
        image_size=SIZE,
        num_objects=3,
        layout="packed",
        max_consecutive_failures=3,
    )
    _, info = env.reset(seed=2)
    assert info["failed_grasps"] == []
    other_miss = np.array([0.99, -0.99, 0.5], dtype=np.float32)  # another corner of the table
    _, _, _, _, info = env.step(clearing_action(MISS))
    assert len(info["failed_grasps"]) == 1 and np.array_equal(info["failed_grasps"][0], MISS)
    _, _, _, _, info = env.step(clearing_action(other_miss))
    assert info["failure_reason"] == "nothing_under_pixel"
    assert np.array_equal(np.stack(info["failed_grasps"]), np.stack([MISS, other_miss]))
    _, reward, terminated, _, info = env.step(clearing_action(object_grasp(info, 0)))
    assert reward == 1.0 and not terminated and info["failed_grasps"] == []
    _, _, _, _, info = env.step(clearing_action(MISS))
    _, _, terminated, _, declined = env.step(DECLINE_ACTION)
    assert terminated and len(declined["failed_grasps"]) == 1 and np.array_equal(declined["failed_grasps"][0], MISS)
    assert env.reset(seed=2)[1]["failed_grasps"] == []


class ScriptedPolicy:
    """Misses on its first call in a round, then grasps the first object on its true segment, and declines once
    one object is left: its counts per round are known from the env's outcomes."""

    def __call__(self, observation, info, rng):
        if len(info["objects"]) <= 1:
            raise NoGraspError("one object left")
        return MISS if "is_success" not in info else object_grasp(info, 0)  # a reset's info has no outcome

    def describe(self):
        return {"name": "scripted"}


def test_the_benchmark_counts_are_the_sums_of_its_rounds_on_a_scripted_policy():
    kwargs = dict(objects="box", robot="gripper", image_size=SIZE, num_objects=3, layout="packed")
    seeds = round_seeds(7, "packed", 3)
    assert len(set(seeds)) == 3 and seeds == round_seeds(7, "packed", 3) and seeds != round_seeds(7, "pile", 3)
    job = ClearingJob(EnvSpec.of(f"grasp_env:{CLEAR_ENV_ID}", kwargs), ScriptedPolicy())
    with open_pool(0) as pool:
        rounds, _ = run_all(pool, job, seeds)
    for r in rounds:
        # The first grasp misses (nothing under the pixel); then true-segment grasps until one object is left
        # (a decline) or two failures in a row.
        assert r.failure_reasons[0] == "nothing_under_pixel"
        assert r.grasps == len(r.failure_reasons) and r.successes == r.failure_reasons.count("none")
        assert r.objects_cleared == r.successes and r.objects_total == 3
        left = r.objects_total - r.objects_cleared - r.objects_lost
        if r.end_reason == "declined":
            assert left == 1
        elif r.end_reason == "cleared":
            assert left == 0
        else:
            assert r.end_reason == "failures" and "none" not in r.failure_reasons[-2:] and left >= 2
    totals = clearing_totals(rounds)
    assert totals["grasps"] == sum(r.grasps for r in rounds)
    assert totals["gsr"] == sum(r.successes for r in rounds) / totals["grasps"]
    assert totals["dr"] == sum(r.objects_cleared for r in rounds) / 9
    assert sum(totals["end_reasons"].values()) == 3
    assert totals["failure_reasons"]["nothing_under_pixel"] >= 3
    # On these scenes every true-segment grasp of a lone box holds it: the counts are exactly the script's.
    assert (totals["grasps"], totals["successes"], totals["objects_cleared"]) == (9, 6, 6)
    assert totals["end_reasons"] == {"declined": 3}

    from learners.evaluation.clearing import clearing_scores
    from learners.evaluation.closed_loop import wilson_interval

    scores = clearing_scores(rounds)
    assert scores["gsr_ci95"] == list(wilson_interval(6, 9)) and scores["dr_ci95"] == list(wilson_interval(6, 9))


def test_the_collector_stores_pile_scenes_that_replay_to_the_stored_outcomes(tmp_path, make_env):
    from grasp_env.collection.collector import collect
    from grasp_env.store import GraspDataset

    path = tmp_path / "pile.h5"
    result = collect(
        path,
        "simple",
        trials=4,
        trials_per_scene=2,
        seed=0,
        workers=0,
        layout="pile",
        num_objects=2,
        image_size=SIZE,
        progress=False,
    )
    assert list(result.summary["objects"]) == ["pile"]
    env = make_env(objects="simple", robot="gripper", image_size=SIZE, num_objects=2, layout="pile")
    with GraspDataset(path) as ds:
        assert ds.schema_version == SCHEMA_VERSION and ds.layouts.tolist() == ["pile", "pile"]
        trials = ds.trials()
        for i in range(ds.num_scenes):
            scene = ds.scene(i)
            assert scene.object_name == "pile" and len(scene.objects) == 2 and scene.object_poses.shape == (2, 7)
            assert np.isnan(scene.object_pose).all()
            rows = np.flatnonzero(trials.scene_index == i)
            assert len(rows) == 2
            for row in rows:
                observation, info = env.reset(options={"scene": scene.scene})
                assert np.array_equal(observation[..., :3], scene.rgb) and info["objects"] == list(scene.objects)
                outcome = env.step(trials.action[row])[4]
                assert outcome["failure_reason"] == trials.failure_reason[row]
                assert outcome["is_success"] == bool(trials.success[row])

    # The learner reads the pile scenes as it reads single-object ones, named by their layout.
    from learners.model.data import GraspSceneDataset, scenes_in_store
    from learners.model.network import GraspNetConfig

    refs = scenes_in_store([path], objects=["pile"])
    assert [ref.object_name for ref in refs] == ["pile", "pile"]
    image, _ = GraspSceneDataset(refs, GraspNetConfig(image_size=(SIZE, SIZE)))[0]
    assert image.shape == (4, SIZE, SIZE) and image.isfinite().all()


def test_a_network_policy_proposes_its_most_confident_cell_or_declines_below_its_threshold(make_env, one_torch_thread):
    import pickle

    import torch

    from learners.evaluation.clearing import ClearingNetworkPolicy
    from learners.model.network import GraspNet, GraspNetConfig, proposals_to_actions

    torch.manual_seed(0)
    model = GraspNet(GraspNetConfig(image_size=(SIZE, SIZE)))
    checkpoint = {"model_config": model.config.to_dict(), "model_state": model.state_dict()}
    env = make_env(CLEAR_ENV_ID, objects="box", robot="gripper", image_size=SIZE, num_objects=2, layout="packed")
    observation, info = env.reset(seed=0)
    best = model.eval().propose_rgbd(observation[..., :3], info["depth"], top_k=1)[0][0]
    policy = ClearingNetworkPolicy(checkpoint, threshold=0.0)
    action = policy(observation, info, np.random.default_rng(0))
    assert np.array_equal(action, proposals_to_actions([best], (SIZE, SIZE))[0])
    assert np.array_equal(pickle.loads(pickle.dumps(policy))(observation, info, None), action)  # as a worker gets it
    with pytest.raises(NoGraspError, match="below"):
        ClearingNetworkPolicy(checkpoint, threshold=min(1.0, best.confidence + 1e-3))(observation, info, None)
    with pytest.raises(ValueError, match="threshold"):
        ClearingNetworkPolicy(checkpoint, threshold=1.5)
    # With test-time symmetries: the most confident cell of the prediction averaged over the 8 symmetries.
    averaged = model.propose_rgbd(observation[..., :3], info["depth"], top_k=1, symmetries=True)[0][0]
    assert averaged.confidence != best.confidence  # the averaged prediction is another one
    tta = pickle.loads(pickle.dumps(ClearingNetworkPolicy(checkpoint, threshold=0.0, symmetries=True)))
    assert np.array_equal(tta(observation, info, None), proposals_to_actions([averaged], (SIZE, SIZE))[0])
    assert tta.describe()["symmetries"] is True


def test_a_network_policy_avoiding_failed_grasps_takes_its_most_confident_other_proposal(make_env, one_torch_thread):
    import math
    import pickle

    import torch

    from grasp_env.collection.policies import FailedGraspAvoidance
    from grasp_env.conventions import action_to_pixel, canonical_theta
    from learners.evaluation.clearing import ClearingNetworkPolicy
    from learners.model.network import GraspNet, GraspNetConfig, proposals_to_actions

    torch.manual_seed(0)
    model = GraspNet(GraspNetConfig(image_size=(SIZE, SIZE))).eval()
    checkpoint = {"model_config": model.config.to_dict(), "model_state": model.state_dict()}
    env = make_env(CLEAR_ENV_ID, objects="box", robot="gripper", image_size=SIZE, num_objects=2, layout="packed")
    observation, info = env.reset(seed=0)
    candidates = model.propose_rgbd(observation[..., :3], info["depth"])[0]
    best_action = proposals_to_actions(candidates[:1], (SIZE, SIZE))[0]
    avoid = FailedGraspAvoidance.in_degrees(4.0, 30.0)
    on = ClearingNetworkPolicy(checkpoint, threshold=0.0, avoid_failed=avoid)
    assert np.array_equal(on(observation, info, None), best_action)  # no failure yet
    failed = {**info, "failed_grasps": [best_action]}
    assert np.array_equal(ClearingNetworkPolicy(checkpoint, threshold=0.0)(observation, failed, None), best_action)
    (u, v), theta = action_to_pixel(best_action, SIZE, SIZE)
    expected = next(
        c
        for c in candidates
        if not (math.hypot(c.u - u, c.v - v) < 4.0 and abs(canonical_theta(c.theta - theta)) < math.radians(30.0))
    )
    assert expected != candidates[0]
    expected_action = proposals_to_actions([expected], (SIZE, SIZE))[0]
    worker = pickle.loads(pickle.dumps(on))  # as a worker gets it
    assert np.array_equal(on(observation, failed, None), expected_action)
    assert np.array_equal(worker(observation, failed, None), expected_action)
    assert worker.describe()["avoid_failed"] == {"min_distance_px": 4.0, "min_angle": math.radians(30.0)}
    # the threshold applies to the proposal taken: between the two confidences, only the avoiding policy declines
    between = (expected.confidence + candidates[0].confidence) / 2
    assert expected.confidence < between < candidates[0].confidence
    with pytest.raises(NoGraspError, match="below"):
        ClearingNetworkPolicy(checkpoint, threshold=between, avoid_failed=avoid)(observation, failed, None)
    assert np.array_equal(ClearingNetworkPolicy(checkpoint, threshold=between)(observation, failed, None), best_action)


#: A settled pile (collected with seed 0): a T-shape lying on another; the grasp below closes on the upper one.
STACKED_T_SHAPES = {
    "layout": "pile",
    "objects": [
        {
            "object": "cylinder",
            "position": [0.8099728464159562, -0.03386295057208653, 0.02998916228827543],
            "orientation": [-0.5882810654380886, -0.39233321581138736, -0.3929160982830848, 0.5878919760705362],
        },
        {
            "object": "t_shape",
            "position": [0.6291517066891115, -0.00853542940221191, 0.014989811964559481],
            "orientation": [-0.12525681853201473, 0.9921243517162524, 8.651996482115959e-07, 1.1920377601092754e-05],
        },
        {
            "object": "t_shape",
            "position": [0.649330362677124, -0.05966495714774802, 0.04498058826846266],
            "orientation": [-0.5896660684305124, 0.8076471551648351, -9.638170782414162e-06, 2.007378721029133e-05],
        },
    ],
}
STACKED_GRASP = np.array([-0.21522082388401031, -0.16015420854091644, -0.7020480036735535], dtype=np.float32)


def test_lifting_two_objects_at_once_is_the_failure_multiple_objects(make_env):
    env = make_env(objects="simple", robot="gripper", image_size=SIZE, num_objects=3, layout="pile")
    _, info = env.reset(options={"scene": STACKED_T_SHAPES})
    assert info["settle"]["at_rest"]
    _, reward, _, _, info = env.step(STACKED_GRASP)
    assert reward == 0.0 and info["failure_reason"] == "multiple_objects"
    assert info["lifted"] == [1, 2] and info["grasped"] == "t_shape" and info["grasped_index"] in (1, 2)
    assert info["lift_height"] >= 0.1


def test_a_recorded_round_is_the_benchmarks_round_and_its_sheet_draws_every_grasp():
    from grasp_env.collection.clearing import record_round
    from grasp_env.visualize import FAILURE_RGB, SUCCESS_RGB, clearing_sheet

    kwargs = dict(objects="box", robot="gripper", image_size=SIZE, num_objects=3, layout="packed")
    job = ClearingJob(EnvSpec.of(f"grasp_env:{CLEAR_ENV_ID}", kwargs), ScriptedPolicy())
    with open_pool(0) as pool:
        (benchmark_round,), _ = run_all(pool, job, round_seeds(7, "packed", 2)[1:])
    recorded, steps = record_round(ScriptedPolicy(), kwargs, seed=7, round_index=1)
    assert recorded == benchmark_round
    # One step per image the policy saw (each grasp, then the decline) and the table at the end.
    assert len(steps) == recorded.grasps + (recorded.end_reason == "declined") + 1
    tried = [s for s in steps if s.grasp is not None]
    assert [s.failure_reason for s in tried] == recorded.failure_reasons
    assert [len(s.objects) for s in steps[:2]] == [3, 3] and len(steps[-1].objects) == 3 - recorded.objects_cleared
    assert all(s.grasped in s.objects for s in tried if s.success)
    sheet = clearing_sheet(steps, scale=2, columns=len(steps))
    tile = SIZE * 2
    assert sheet.shape[0] < 2 * tile and sheet.shape[1] >= len(steps) * tile  # one row of upscaled tiles
    colours = {tuple(c) for c in sheet.reshape(-1, 3)}
    assert FAILURE_RGB in colours and SUCCESS_RGB in colours  # the first grasp misses, a later one clears a box
    with pytest.raises(ValueError, match="round_index"):
        record_round(ScriptedPolicy(), kwargs, seed=7, round_index=-1)


def test_a_clearing_round_does_not_depend_on_the_rounds_its_worker_played_before():
    """Round 1 of seed 0 (3 objects in a pile, 32 px, the analytic grasp) ended otherwise when its worker's env
    had played round 0 before it (every object cleared alone, two failures after round 0): a round now gets
    an env of its own."""
    from grasp_env.collection.policies import CLUTTER_SPLIT_JUMP
    from grasp_env.collection.pool import EnvCache

    spec = EnvSpec.of(
        f"grasp_env:{CLEAR_ENV_ID}",
        {"objects": "all", "robot": "gripper", "image_size": 32, "num_objects": 3, "layout": "pile"},
    )
    job = ClearingJob(spec, PrincipalAxisPolicy(order="highest", split_jump=CLUTTER_SPLIT_JUMP))
    first, second = round_seeds(0, "pile", 2)
    worker = EnvCache()
    job(worker, first)
    after_another = job(worker, second)
    assert after_another == job(EnvCache(), second)
    assert len(worker) == 0, "a clearing round's env is made for it, not cached"


def test_scene_jobs_of_several_objects_get_an_env_of_their_own():
    """The collector's and the evaluation's jobs play a pile or packed scene in an env made for it (the world's
    history changes a pile's physics, EnvCache.for_scene) and keep one env per single-object spec."""
    from grasp_env.collection.collector import SceneJob, clutter_quasi_random
    from grasp_env.collection.pool import EnvCache
    from learners.evaluation.closed_loop import SceneTrialsJob

    for layout, num_objects, cached in (("single", 1, 1), ("packed", 2, 0)):
        job = SceneJob(
            objects=("bar", "box"),
            seed=0,
            robot="gripper",
            image_size=(32, 32),
            renderer="tiny",
            policy=clutter_quasi_random(),
            layout=layout,
            num_objects=num_objects,
        )
        worker = EnvCache()
        record, trials = job(worker, (0, 0, 2))
        assert len(trials.success) == 2 and len(worker) == cached, layout
        SceneTrialsJob(job.env_spec(0))(worker, (record.scene, np.zeros((1, 3), np.float32), 1, True))
        assert len(worker) == cached, layout
        worker.close()


@pytest.mark.parametrize("layout", ["pile", "packed"])
@pytest.mark.parametrize("env_id", [ENV_ID, CLEAR_ENV_ID])
def test_num_objects_outside_what_fits_the_view_is_refused_when_the_env_is_made(layout, env_id):
    most = MAX_SCENE_OBJECTS[layout]
    for count in (0, -1, most + 1, 30):  # 30: a pile of them had not been made after 240 s
        with pytest.raises(
            ValueError,
            match=rf"num_objects: expected an int from 1 to {most} for layout '{layout}' "
            rf"\(more do not fit the camera's view\), got {count}$",
        ):
            gym.make(env_id, objects="simple", robot="gripper", image_size=SIZE, layout=layout, num_objects=count)


@pytest.mark.slow
@pytest.mark.parametrize("layout", ["pile", "packed"])
def test_the_most_objects_a_layout_holds_make_scenes_in_view(make_env, layout):
    env = make_env(
        objects="all", robot="gripper", image_size=SIZE, layout=layout, num_objects=MAX_SCENE_OBJECTS[layout]
    )
    for seed in range(3):
        _, info = env.reset(seed=seed)
        assert len(info["objects"]) == MAX_SCENE_OBJECTS[layout] and info["settle"]["at_rest"]
        assert info["settle"]["drops"] <= scenes.CLUTTER_MAX_DROPS // 4  # far from the last drop allowed
        assert env.unwrapped.world.scene_in_view()


@pytest.mark.parametrize(
    "layout, patch, reason",
    [
        ("packed", "in_view", r"3 times an object found no place in view in 50 tries"),
        ("pile", "scene_in_view", r"3 times it came to rest out of the camera's view"),
        ("pile", "SETTLE_MAX_STEPS", r"3 times it was still moving after 10 steps"),
    ],
)
def test_a_scene_never_accepted_ends_after_the_last_drop_with_the_reasons(make_env, monkeypatch, layout, patch, reason):
    monkeypatch.setattr(scenes, "CLUTTER_MAX_DROPS", 3)
    if patch == "SETTLE_MAX_STEPS":
        monkeypatch.setattr(scenes, "SETTLE_MAX_STEPS", 10)
    else:
        monkeypatch.setattr(scenes.SceneWorld, patch, lambda *args: False)
    env = make_env(objects="box", robot="gripper", image_size=SIZE, layout=layout, num_objects=2)
    with pytest.raises(
        RuntimeError,
        match=rf"a {layout} of 2 objects .* was drawn 3 times \(\d+ physics steps\) and "
        rf"never accepted: {reason}; use fewer or smaller objects",
    ):
        env.reset(seed=0)


def test_the_held_out_clutter_objects_are_at_least_40_that_fit_and_share_nothing_with_the_training_family():
    from grasp_env.objects.fit import fit_problems, measure_fit
    from grasp_env.objects.generated import (
        CLUTTER_EVAL_FAMILY,
        CLUTTER_TRAIN_FAMILY,
        GENERATED_LIMITS,
        generated_object,
        geometry_seed,
        parse_family,
    )

    held_out, training = (parse_family(f) for f in (CLUTTER_EVAL_FAMILY, CLUTTER_TRAIN_FAMILY))
    assert held_out is not None and training is not None
    assert held_out.count >= 40 and training.count >= 4 * held_out.count
    assert not set(held_out.names()) & set(training.names())
    assert not {geometry_seed(n) for n in held_out.names()} & {geometry_seed(n) for n in training.names()}
    assert len({geometry_seed(n) for n in held_out.names()}) == held_out.count
    for name in held_out.names():
        spec = generated_object(name)
        assert not fit_problems(measure_fit(spec), GENERATED_LIMITS), name
        assert 0.0 < spec.mass <= GENERATED_LIMITS.max_mass


class CoinPolicy:
    """Misses or grasps the first object on its true segment as its round's generator says, and declines once
    one object is left: rounds and seeds differ, so their spread is not zero."""

    def __call__(self, observation, info, rng):
        if len(info["objects"]) <= 1:
            raise NoGraspError("one object left")
        return MISS if rng.random() < 0.4 else object_grasp(info, 0)

    def describe(self):
        return {"name": "coin"}


def test_the_benchmark_over_seeds_reports_the_mean_and_std_of_the_seeds_beside_the_pooled_interval():
    import math

    from grasp_env.collection.clearing import ClearingRound
    from learners.evaluation.clearing import clearing_scores, format_seeds_row, run_seeds_benchmark
    from learners.evaluation.closed_loop import wilson_interval

    kwargs = dict(objects="box", robot="gripper", image_size=SIZE, num_objects=3)
    lines: list[str] = []
    with open_pool(0) as pool:
        results = run_seeds_benchmark(pool, {"coin": (CoinPolicy(), kwargs)}, ["packed"], 2, [3, 8], log=lines.append)
    entry = results["coin"]["packed"]
    assert entry["seeds"] == [3, 8] and len(entry["rounds"]) == 4
    assert [r["eval_seed"] for r in entry["rounds"]] == [3, 3, 8, 8]
    rates = {}
    for seed in (3, 8):
        played = [ClearingRound(**{k: v for k, v in r.items() if k != "eval_seed"}) for r in entry["rounds"]]
        mine = [p for p, r in zip(played, entry["rounds"]) if r["eval_seed"] == seed]
        assert [(p.seed, p.policy_seed) for p in mine] == round_seeds(seed, "packed", 2)
        scores = clearing_scores(mine)
        assert entry["per_seed"][str(seed)] == scores
        rates[seed] = (scores["successes"] / scores["grasps"], scores["objects_cleared"] / scores["objects_total"])
    spread = entry["across_seeds"]
    for i, rate in enumerate(("gsr", "dr")):
        a, b = rates[3][i], rates[8][i]
        assert spread[f"{rate}_mean"] == pytest.approx((a + b) / 2)
        assert spread[f"{rate}_std"] == pytest.approx(abs(a - b) / math.sqrt(2))  # the sample std of two
    assert rates[3][0] != rates[8][0]  # the seeds differ, so the std above is no zero by chance
    pooled = entry["scores"]
    assert pooled["grasps"] == sum(r["grasps"] for r in entry["rounds"])
    assert pooled["gsr_ci95"] == list(wilson_interval(pooled["successes"], pooled["grasps"]))
    assert (
        entry["protocol"]["name"] == "vgn-packed (num_objects=3)" and entry["protocol"]["max_consecutive_failures"] == 2
    )
    row = format_seeds_row("coin", "packed", entry)
    assert f"{spread['gsr_mean']:.3f} +- {spread['gsr_std']:.3f}" in row and f"{spread['dr_mean']:.3f} +-" in row
    assert len(lines) == 2
    assert sum("seed 3" in line for line in lines) == 1 and sum("seed 8" in line for line in lines) == 1


def test_a_clearing_protocol_is_named_recorded_and_rebuilt_from_the_env_arguments():
    from grasp_env.collection.clearing import CLEARING_PROTOCOLS, ClearingProtocol

    for name, protocol in CLEARING_PROTOCOLS.items():
        assert protocol.name == name and ClearingProtocol.of(protocol.env_kwargs()) == protocol
        assert protocol.to_dict()["name"] == name and name in protocol.describe()
    assert ClearingProtocol.of({"layout": "pile"}).name == "vgn-pile"
    assert ClearingProtocol.of({"layout": "pile", "scene_out_of_view": "lost"}).name == "vgn-pile-keep"
    assert ClearingProtocol.of({"layout": "pile", "num_objects": 2}).name == "vgn-pile (num_objects=2)"
    with pytest.raises(ValueError, match="scene_out_of_view"):
        ClearingProtocol("pile", scene_out_of_view="drop")
    with pytest.raises(ValueError, match="scene_out_of_view"):
        gym.make(f"grasp_env:{CLEAR_ENV_ID}", objects="box", robot="gripper", scene_out_of_view="drop")


def test_a_kept_pile_counts_the_objects_that_came_to_rest_out_of_view_as_lost_and_a_redrawn_one_counts_draws(
    make_env,
):
    # Seed 1039 of the built-in objects: the first drop comes to rest with an object's centre out of view.
    common = dict(objects="all", robot="gripper", image_size=64, num_objects=5, layout="pile")
    kept = make_env(CLEAR_ENV_ID, **common, scene_out_of_view="lost")
    _, info = kept.reset(seed=1039)
    assert info["objects_total"] == 5 and info["objects_lost"] == 1 and len(info["lost"]) == 1
    assert info["objects_left"] == 4 == len(info["objects"]) and info["settle"]["drops"] == 1
    redrawn = make_env(CLEAR_ENV_ID, **common)
    _, info = redrawn.reset(seed=1039)
    assert info["objects_lost"] == 0 and len(info["objects"]) == 5 and info["settle"]["drops"] >= 2


def test_the_clutter_report_gains_mean_and_std_columns_and_the_protocols_when_several_seeds_ran():
    from pathlib import Path

    import yaml

    from grasp_env.collection.clearing import ClearingProtocol
    from learners.experiment.config import ExperimentConfig
    from learners.experiment.stages.clutter import ClearingFamily, ClutterResult, clutter_markdown

    tiny = Path(__file__).resolve().parents[1] / "configs" / "reproduce" / "tiny.yaml"
    config = ExperimentConfig.from_dict(yaml.safe_load(tiny.read_text()))
    scores = {
        "gsr": 0.5,
        "dr": 0.75,
        "gsr_ci95": [0.2, 0.8],
        "dr_ci95": [0.4, 0.9],
        "grasps": 8,
        "end_reasons": {"cleared": 2},
    }
    spread = {"seeds": 2, "gsr_mean": 0.5, "gsr_std": 0.1, "dr_mean": 0.75, "dr_std": 0.05}
    protocol = ClearingProtocol("pile", num_objects=2).to_dict()
    entry = {"scores": scores, "across_seeds": spread, "protocol": protocol, "rounds": []}
    family = ClearingFamily(("bar", "cup"), {"analytic": {"pile": entry}})

    def result(seeds: tuple[int, ...]) -> ClutterResult:
        return ClutterResult(
            seeds[0], 2, 2, ("pile",), 0.0, "rule", {"built-in": family}, {}, seeds, {"pile": protocol}
        )

    several = "\n".join(clutter_markdown(result((1, 2)), config, None, None))
    assert "GSR mean +- std | DR mean +- std |" in several and "| 0.500 +- 0.100 | 0.750 +- 0.050 |" in several
    assert "evaluation seeds 1, 2" in several and "protocol vgn-pile (num_objects=2): 2 objects" in several
    one = "\n".join(clutter_markdown(result((1,)), config, None, None))
    assert "mean +- std" not in one and "seed 1)" in one and "protocol vgn-pile (num_objects=2)" in one
