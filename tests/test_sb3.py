"""SB3 agents on GraspTuple-v0 (learners/rl.py): every Box-action algorithm trains within its trial budget and is
evaluated on held-out scenes through ``is_success``; the Grasping-Features extractor reproduces the learner's CNN;
replay-buffer memory is what the formula says."""

import csv
import dataclasses
import json
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch
from gymnasium import spaces
from stable_baselines3 import PPO, SAC
from stable_baselines3.common.preprocessing import preprocess_obs

import grasp_env  # noqa: F401
import learners.rl as rl
from grasp_env.conventions import FAILURE_REASONS, decode_depth
from grasp_env.envs.reference_grasps import reference_grasp_action
from grasp_env.errors import UserError
from learners.evaluation.closed_loop import NO_PROPOSAL, TrialRunner, make_heldout_scenes
from learners.model.checkpoint import load_backbone, save_checkpoint
from learners.model.network import GraspNet, GraspNetConfig, preprocess_rgbd

SIZE = 36  # the smallest image SB3's NatureCNN takes
OBJECTS = ["box", "cylinder"]
#: Short runs: 2 workers in this process, tiny cycles and buffers.
SHORT = {
    "PPO": {"n_steps": 16, "batch_size": 16, "n_epochs": 1},
    "A2C": {"n_steps": 8},
    "SAC": {"learning_starts": 16, "batch_size": 8},
    "TD3": {"learning_starts": 16, "batch_size": 8},
    "DDPG": {"learning_starts": 16, "batch_size": 8},
}


pytestmark = pytest.mark.usefixtures("one_torch_thread")


def short_config(tmp_path, algo: str, **overrides) -> rl.RLConfig:
    values = dict(
        algo=algo,
        objects=OBJECTS,
        budget=64,
        image_size=SIZE,
        n_envs=2,
        vec_env="dummy",
        eval_at=[32, 64],
        eval_scenes=2,
        output_dir=str(tmp_path / algo),
        algo_kwargs=SHORT.get(algo, {}),
        tensorboard=False,
        log_every=16,
    )
    values.update(overrides)
    return rl.RLConfig(**values)


def parameters(module: torch.nn.Module) -> list[np.ndarray]:
    return [p.detach().clone().numpy() for p in module.parameters()]


@pytest.mark.parametrize("algo", rl.SB3_ALGORITHMS)
def test_each_algorithm_trains_within_its_budget_and_is_evaluated_on_held_out_scenes(tmp_path, algo):
    config = short_config(tmp_path, algo)
    env = rl.make_training_env(config)
    initial = parameters(rl.build_agent(config, env).policy)
    env.close()
    result = rl.train_agent(config)

    assert result.trials <= config.budget and result.trials % 2 == 0
    model = rl.algorithm_class(algo).load(result.model_path)
    assert model.num_timesteps == result.trials
    assert any(not np.array_equal(a, b) for a, b in zip(initial, parameters(model.policy))), "no update happened"
    # Evaluations at both budgets, each on the last policy that spent no more than the budget.
    assert [r["budget"] for r in result.evaluations] == [32, 64]
    assert all(r["trials"] <= r["budget"] for r in result.evaluations)
    for record in result.evaluations:
        assert set(record["per_object"]) == set(OBJECTS)
        for table in record["per_object"].values():
            assert table["n"] == 2 and 1 <= table["trials"] <= 2 * config.eval_attempts
            assert set(table["outcomes"]) <= set(FAILURE_REASONS) | {NO_PROPOSAL}
            assert np.all(np.diff(table["success_at"]) >= 0)
    with open(tmp_path / algo / "evaluations.csv") as f:
        rows = list(csv.DictReader(f))
    assert [int(r["budget"]) for r in rows] == [32, 64] and "box/success@4" in rows[0]
    assert (tmp_path / algo / "checkpoints" / "budget_64.zip").is_file()
    # Training success comes from info["is_success"] (SB3's rollout/success_rate).
    with open(tmp_path / algo / "logs" / "progress.csv") as f:
        logged = [r for r in csv.DictReader(f) if r.get("rollout/success_rate")]
    assert logged and all(0.0 <= float(r["rollout/success_rate"]) <= 1.0 for r in logged)
    assert json.loads((tmp_path / algo / "result.json").read_text())["trials"] == result.trials


def test_budget_counts_whole_cycles_and_evaluates_the_last_policy_within_each_budget(tmp_path):
    # PPO collects 16 steps x 2 envs = 32 trials per update: 100 trials allow 3 updates (96 trials).
    config = short_config(tmp_path, "PPO", budget=100, eval_at=[50, 100], eval_scenes=1)
    result = rl.train_agent(config)
    assert result.trials == 96
    assert [(r["budget"], r["trials"]) for r in result.evaluations] == [(50, 32), (100, 96)]
    with pytest.raises(ValueError, match="below one training cycle"):
        rl.train_agent(short_config(tmp_path / "small", "PPO", budget=20, eval_at=None))


def test_a_trained_agent_is_never_replaced_without_overwrite(tmp_path):
    from grasp_env.outputs import OutputExistsError

    config = short_config(tmp_path, "PPO", budget=32, eval_at=None, eval_scenes=1)
    rl.train_agent(config)
    output = Path(config.output_dir)
    before = {name: (output / name).read_bytes() for name in ("model.zip", "result.json", "config.json")}
    with pytest.raises(OutputExistsError, match="already holds a trained agent .*model.zip, result.json.*--overwrite"):
        rl.train_agent(dataclasses.replace(config, seed=1))
    assert {name: (output / name).read_bytes() for name in before} == before
    (output / "checkpoints" / "stale.zip").write_bytes(b"stale")
    rl.train_agent(dataclasses.replace(config, seed=1), overwrite=True)
    assert json.loads((output / "config.json").read_text())["seed"] == 1
    assert not (output / "checkpoints" / "stale.zip").exists()  # the replaced run's files are gone, not mixed in


def test_evaluation_counts_ranks_from_is_success_on_the_restored_scenes(make_env):
    """Rank 1 misses (nothing under the pixel), rank 2 is a reference grasp that holds the cylinder, ranks 3-4
    are the agent's: the scene's first success is rank 2, as a direct replay in the env says."""
    env_kwargs = {"robot": "gripper", "image_size": 64}
    scenes = make_heldout_scenes(["cylinder"], 2, seed=5, env_kwargs=env_kwargs)
    env = make_env(objects=["cylinder"], **env_kwargs)
    model = PPO("CnnPolicy", env, seed=0, n_steps=16, batch_size=16)
    agent = rl.agent_actions(model, scenes, k=4, seed=1)
    assert all(a.shape == (4, 3) and np.abs(a).max() <= 1 for a in agent)
    np.testing.assert_array_equal(agent, rl.agent_actions(model, scenes, k=4, seed=1))  # repeatable
    assert not np.array_equal(agent[0][1], agent[0][2]), "ranks 2..4 are samples of the policy"
    good = next(g for g in env.unwrapped.objects[0].reference_grasps if g.expect_success)
    actions = []
    for scene, acts in zip(scenes, agent):
        env.reset(options={"scene": scene.scene})
        corner = np.array([-0.99, -0.99, 0.0], np.float32)
        actions.append(np.vstack([corner, reference_grasp_action(env.unwrapped, good), acts[:2]]).astype(np.float32))
    direct = []
    for scene, acts in zip(scenes, actions):
        ranks = []
        for action in acts:
            env.reset(options={"scene": scene.scene})
            ranks.append(bool(env.step(action)[4]["is_success"]))
        direct.append(ranks)
    env.close()
    assert [r[:2] for r in direct] == [[False, True]] * 2
    with TrialRunner({**env_kwargs, "objects": ["cylinder"]}) as runner:
        record = rl.scores_record(runner.run(scenes, actions, 4), ["cylinder"], 4)
    assert [record[f"success@{k}"] for k in range(1, 5)] == [0.0, 1.0, 1.0, 1.0]
    assert record["eval_trials"] == 4  # the runner stops at the first success


def test_random_policy_is_evaluated_with_the_same_protocol():
    env_kwargs = {"robot": "gripper", "image_size": SIZE}
    scenes = make_heldout_scenes(OBJECTS, 2, seed=0, env_kwargs=env_kwargs)
    with TrialRunner({**env_kwargs, "objects": OBJECTS}) as runner:
        first = rl.evaluate_random_policy(runner, scenes, 4, seed=3)
        again = rl.evaluate_random_policy(runner, scenes, 4, seed=3)
    assert first["per_object"] == again["per_object"]
    assert first["eval_trials"] >= len(scenes)


# --------------------------------------------------------------------------------------------
# The Grasping-Features extractor


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory):
    """A small GraspNet with non-trivial BatchNorm statistics, saved as the learner saves it."""
    torch.manual_seed(0)
    net = GraspNet(GraspNetConfig(image_size=(SIZE, SIZE), grid_size=3, channels=(8, 16), fcc_hidden=(16,)))
    for module in net.backbone.modules():
        if isinstance(module, torch.nn.BatchNorm2d):
            module.running_mean.uniform_(-0.5, 0.5)
            module.running_var.uniform_(0.5, 2.0)
    net.eval()
    path = tmp_path_factory.mktemp("ckpt") / "graspnet.pt"
    save_checkpoint(path, net)
    return path, net


@pytest.fixture(scope="module")
def grasp_obs():
    env = gym.make("GraspTuple-v0", objects=["box"], robot="gripper", image_size=SIZE)
    obs, _ = env.reset(seed=0)
    env.close()
    return obs


def test_extractor_gives_the_learners_grasping_features_inside_an_sb3_policy(checkpoint, grasp_obs):
    path, net = checkpoint
    env = gym.make("GraspTuple-v0", objects=["box"], robot="gripper", image_size=SIZE)
    model = PPO("CnnPolicy", env, policy_kwargs=rl.grasping_policy_kwargs(path), n_steps=16, batch_size=16)
    env.close()
    policy = model.policy
    policy.set_training_mode(False)
    extractor = policy.features_extractor
    assert isinstance(extractor, rl.GraspFeaturesExtractor)
    # The learner's way: uint8 RGB and metric depth decoded with the env's encoding -> preprocess -> CNN.
    with torch.no_grad():
        expected = net.features(
            preprocess_rgbd(grasp_obs[..., :3], decode_depth(grasp_obs[..., 3]), net.config.depth_scale)
        )
    # SB3's way: the observation through the policy's own transposition and preprocessing.
    tensor, _ = policy.obs_to_tensor(grasp_obs)
    prepared = preprocess_obs(tensor, policy.observation_space, normalize_images=policy.normalize_images)
    with torch.no_grad():
        got = extractor.grasping_features(prepared)
        features = policy.extract_features(tensor, extractor)
    assert expected.abs().sum() > 0
    torch.testing.assert_close(got, expected, rtol=1e-5, atol=1e-6)
    with torch.no_grad():
        torch.testing.assert_close(features, extractor.projection(expected), rtol=1e-5, atol=1e-6)


def test_extractor_refuses_normalised_images_and_wrong_shapes(checkpoint, grasp_obs):
    path, _ = checkpoint
    extractor = rl.GraspFeaturesExtractor(spaces.Box(0, 255, (4, SIZE, SIZE), np.uint8), path)
    normalised = torch.as_tensor(grasp_obs).permute(2, 0, 1)[None].float() / 255.0
    with pytest.raises(ValueError, match="normalize_images=False"):
        extractor(normalised)
    with pytest.raises(ValueError, match="image size"):
        rl.GraspFeaturesExtractor(spaces.Box(0, 255, (4, 48, 48), np.uint8), path)
    with pytest.raises(ValueError, match="differs from the checkpoint"):
        rl.RLConfig(features="grasping", checkpoint=str(path), image_size=64)
    assert rl.RLConfig(features="grasping", checkpoint=str(path)).image_size == SIZE


@pytest.mark.parametrize("fine_tune", [False, True])
def test_frozen_features_stay_bit_identical_and_fine_tuned_ones_learn(tmp_path, checkpoint, fine_tune):
    path, _ = checkpoint
    config = short_config(
        tmp_path,
        "PPO",
        features="grasping",
        checkpoint=str(path),
        fine_tune=fine_tune,
        features_dim=32,
        image_size=None,
        budget=32,
        eval_at=None,
    )
    env = rl.make_training_env(config)
    model = rl.build_agent(config, env)
    extractor = model.policy.features_extractor
    original = load_backbone(path).state_dict()
    assert all(torch.equal(v, original[k]) for k, v in extractor.backbone.state_dict().items()), (
        "the policy starts from the checkpoint's CNN (SB3's initialisation must not touch it)"
    )
    projection = parameters(extractor.projection)
    model.learn(total_timesteps=32)
    env.close()
    same = [torch.equal(v, original[k]) for k, v in extractor.backbone.state_dict().items()]
    if fine_tune:
        assert not all(same), "fine-tuning must change the CNN"
    else:
        assert all(same), "a frozen CNN keeps its weights and BatchNorm statistics"
        assert not any(p.requires_grad for p in extractor.backbone.parameters())
    assert any(not np.array_equal(a, b) for a, b in zip(projection, parameters(extractor.projection)))


# --------------------------------------------------------------------------------------------
# Memory and algorithm names


@pytest.mark.parametrize("optimize", [True, False])
def test_replay_buffer_bytes_match_sb3s_arrays(make_env, optimize):
    env = make_env(objects=["box"], robot="gripper", image_size=SIZE)
    kwargs = {"replay_buffer_kwargs": {"handle_timeout_termination": False}} if optimize else {}
    model = SAC("CnnPolicy", env, buffer_size=1000, optimize_memory_usage=optimize, **kwargs)
    buffer = model.replay_buffer
    arrays = [buffer.observations, buffer.actions, buffer.rewards, buffer.dones, buffer.timeouts]
    if not optimize:
        arrays.append(buffer.next_observations)
    assert rl.replay_buffer_bytes(1000, model.observation_space, model.action_space, 1, optimize) == sum(
        a.nbytes for a in arrays
    )


def test_a_replay_buffer_above_the_memory_limit_is_refused_before_it_is_allocated(tmp_path, monkeypatch):
    config = short_config(tmp_path, "SAC", buffer_size=10**6, buffer_memory_gib=1.0)
    env = rl.make_training_env(config)
    try:
        with pytest.raises(UserError, match=r"GiB > buffer_memory_gib=1.0: lower buffer_size \(at most 2\d{5} fit"):
            rl.build_agent(config, env)
        # Below the limit, but above the memory this machine has free: refused too (SB3 allocates it lazily and
        # the process would die as the buffer fills).
        monkeypatch.setattr(rl.agents, "available_memory_bytes", lambda: 2**29)
        config = short_config(tmp_path, "SAC", buffer_size=2 * 10**5, buffer_memory_gib=16.0)
        with pytest.raises(
            UserError,
            match=r"takes 1.0 GiB > the 0.5 GiB of memory available: lower buffer_size "
            r"\(at most 1\d{5} fit",
        ):
            rl.build_agent(config, env)
    finally:
        env.close()


def test_sb3s_default_buffer_size_and_what_a_plain_sb3_user_is_told(make_env, monkeypatch):
    env = make_env(image_size=64)
    bytes_64 = rl.replay_buffer_bytes(10**6, env.observation_space, env.action_space, 1, False)
    assert rl.env_replay_buffer_bytes(10**6, 64, optimize_memory_usage=False) == bytes_64
    assert bytes_64 / 2**30 == pytest.approx(30.54, abs=0.01)  # SB3's defaults: 10^6 transitions, stored twice
    # The rl extra installs psutil, so SB3 itself warns a plain SAC("CnnPolicy", env) of a buffer that does not fit.
    import psutil

    monkeypatch.setattr(psutil, "virtual_memory", lambda: type("Memory", (), {"available": 2**20})())
    with pytest.warns(UserWarning, match="not have apparently enough memory to store the complete replay buffer"):
        SAC("CnnPolicy", make_env(image_size=SIZE), buffer_size=1000, learning_starts=0, device="cpu")


def test_policy_kwargs_merge_defaults_grasping_features_and_the_callers(tmp_path, checkpoint):
    path, _ = checkpoint
    config = short_config(
        tmp_path,
        "PPO",
        features="grasping",
        checkpoint=str(path),
        image_size=None,
        algo_kwargs={"n_steps": 8, "policy_kwargs": {"net_arch": [16]}},
    )
    kwargs = rl.algorithm_kwargs(config, env=None)
    assert kwargs["n_steps"] == 8 and kwargs["n_epochs"] == rl.ON_POLICY_DEFAULTS["PPO"]["n_epochs"]
    assert kwargs["policy_kwargs"]["log_std_init"] == -1.0 and kwargs["policy_kwargs"]["net_arch"] == [16]
    assert kwargs["policy_kwargs"]["features_extractor_class"] is rl.GraspFeaturesExtractor
    assert kwargs["policy_kwargs"]["normalize_images"] is False
    assert rl.ON_POLICY_DEFAULTS["PPO"]["policy_kwargs"] == {"log_std_init": -1.0}  # the defaults stay untouched


def test_algorithm_names():
    import sb3_contrib  # the rl extra installs it

    assert rl.algorithm_class("ppo") is PPO and rl.algorithm_class("SAC") is SAC
    with pytest.raises(UserError, match="unknown algorithm"):
        rl.algorithm_class("DQN")
    assert rl.algorithm_class("TQC") is sb3_contrib.TQC and rl.algorithm_class("trpo") is sb3_contrib.TRPO
    assert rl.available_algorithms() == ["PPO", "A2C", "SAC", "TD3", "DDPG", "TQC", "TRPO"]


@pytest.mark.parametrize("algo, policies", [("ARS", "MlpPolicy, LinearPolicy"), ("CrossQ", "MlpPolicy")])
def test_an_sb3_contrib_algorithm_without_a_cnn_policy_is_refused_for_that_reason(algo, policies):
    # (It used to say that sb3-contrib was not installed, with sb3-contrib installed.)
    with pytest.raises(UserError) as caught:
        rl.algorithm_class(algo)
    assert str(caught.value) == (
        f"algorithm {algo!r} of sb3-contrib has no CnnPolicy (its policies: {policies}), so "
        "it cannot learn from GraspTuple-v0's RGBD images; the algorithms that work: "
        f"{rl.available_algorithms()}"
    )


def test_an_unknown_object_is_refused_when_the_config_is_made(tmp_path):
    # Not later, as a SubprocVecEnv worker that died (ConnectionResetError).
    with pytest.raises(UserError, match="unknown object 'nosuch'"):
        short_config(tmp_path, "PPO", objects=["box", "nosuch"])


def test_algorithm_arguments_it_does_not_take_are_refused_when_the_config_is_made(tmp_path):
    # Not as a TypeError traceback once the envs are built and config.json is written.
    with pytest.raises(
        UserError,
        match=r"^algo_kwargs: expected keyword arguments of PPO \(some of \[.*'n_steps'.*: PPO takes no \['nope'\]$",
    ):
        short_config(tmp_path, "PPO", algo_kwargs={"nope": 1, "n_steps": 8})
    with pytest.raises(
        UserError, match=r"SAC takes no \['seed'\] \(seed, device and verbose are RLConfig's own fields\)"
    ):
        short_config(tmp_path, "SAC", algo_kwargs={"seed": 1})
    with pytest.raises(
        UserError, match=r"^algo_kwargs: expected a mapping of keyword arguments of the algorithm, got \[1\]$"
    ):
        short_config(tmp_path, "PPO", algo_kwargs=[1])
    assert short_config(tmp_path, "PPO", algo_kwargs={"n_steps": 8}).algo_kwargs == {"n_steps": 8}
    assert not any(tmp_path.iterdir())
