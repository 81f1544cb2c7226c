"""learners.training.policy.NetworkPolicy: a GraspNet as an exploring collector policy."""

from __future__ import annotations

import math
import pickle

import numpy as np
import pytest
import torch

from grasp_env.collection.policies import QuasiRandomPolicy
from grasp_env.conventions import action_to_pixel
from learners.model.network import GraspNet, GraspNetConfig, proposals_to_actions
from learners.training.policy import NetworkPolicy

CONFIG = GraspNetConfig(
    image_size=(32, 32), grid_size=8, channels=(8, 16), head="conv", conv_width=8, conv_dilations=(1, 2), angle_bins=4
)


def scene() -> tuple[np.ndarray, dict]:
    """A table 0.55 m below a straight-down camera with a 2 cm high block on it (as the env's reset)."""
    size = 32
    f = 0.5 * size / np.tan(np.deg2rad(45) / 2)
    extrinsics = np.eye(4)
    extrinsics[:3, :3] = np.diag([1.0, -1.0, -1.0])
    extrinsics[:3, 3] = [0.7, 0.0, 0.55]
    depth = np.full((size, size), 0.55, dtype=np.float32)
    depth[12:20, 10:22] -= 0.02
    rgb = np.full((size, size, 3), (186, 162, 124), dtype=np.uint8)
    observation = np.concatenate([rgb, np.zeros((size, size, 1), np.uint8)], axis=-1)
    return observation, {
        "depth": depth,
        "intrinsics": np.array([[f, 0, 16], [0, f, 16], [0, 0, 1.0]]),
        "extrinsics": extrinsics,
    }


@pytest.fixture(scope="module")
def checkpoint() -> dict:
    torch.manual_seed(0)
    model = GraspNet(CONFIG)
    return {"model_config": CONFIG.to_dict(), "model_state": model.state_dict()}


def test_greedy_policy_takes_the_best_proposal(checkpoint):
    observation, info = scene()
    policy = NetworkPolicy(checkpoint, top_m=1, explore=0.0, jitter="none")
    best = policy.model.propose_rgbd(observation[..., :3], info["depth"], top_k=1)[0]
    expected = proposals_to_actions(best, CONFIG.image_size)[0]
    np.testing.assert_allclose(policy(observation, info, np.random.default_rng(0)), expected, atol=1e-6)


def test_jittered_draws_stay_in_their_cell_and_angle_bin(checkpoint):
    observation, info = scene()
    policy = NetworkPolicy(checkpoint, top_m=1, explore=0.0, jitter="cell")
    best = policy.model.propose_rgbd(observation[..., :3], info["depth"], top_k=1)[0][0]
    rng = np.random.default_rng(1)
    actions = np.array([policy(observation, info, rng) for _ in range(50)])
    pixels = np.array([action_to_pixel(a, 32, 32)[0] for a in actions])
    assert ((pixels[:, 0] >= best.col * 4) & (pixels[:, 0] <= best.col * 4 + 4)).all()
    assert ((pixels[:, 1] >= best.row * 4) & (pixels[:, 1] <= best.row * 4 + 4)).all()
    offsets = np.angle(np.exp(2j * (actions[:, 2] * math.pi - best.theta))) / 2
    assert (np.abs(offsets) <= math.pi / 8 + 1e-5).all() and np.ptp(offsets) > 0.1
    assert len({tuple(a) for a in actions}) == 50


def test_sampling_spreads_over_the_top_candidates_and_exploration_is_quasi_random(checkpoint):
    observation, info = scene()
    policy = NetworkPolicy(checkpoint, top_m=4, temperature=10.0, explore=0.0, jitter="none")
    top = proposals_to_actions(policy.model.propose_rgbd(observation[..., :3], info["depth"], top_k=4)[0], (32, 32))
    rng = np.random.default_rng(2)
    drawn = np.array([policy(observation, info, rng) for _ in range(80)])
    matches = [int(np.argmin(np.abs(top - a).sum(1))) for a in drawn]
    assert np.abs(drawn - top[matches]).max() < 1e-6 and set(matches) == {0, 1, 2, 3}
    # explore = 1: the quasi-random policy's draw from the same generator (after the exploration coin)
    explorer = NetworkPolicy(checkpoint, explore=1.0)
    rng_a, rng_b = np.random.default_rng(3), np.random.default_rng(3)
    rng_b.random()
    np.testing.assert_array_equal(explorer(observation, info, rng_a), QuasiRandomPolicy()(observation, info, rng_b))


def test_policy_survives_pickling_for_worker_processes(checkpoint):
    observation, info = scene()
    policy = NetworkPolicy(checkpoint, top_m=8, explore=0.2)
    policy(observation, info, np.random.default_rng(0))  # builds the network
    copy = pickle.loads(pickle.dumps(policy))
    assert copy.describe() == policy.describe() and copy.describe()["weights_sha256"]
    a = [policy(observation, info, np.random.default_rng(s)) for s in range(5)]
    b = [copy(observation, info, np.random.default_rng(s)) for s in range(5)]
    np.testing.assert_array_equal(np.array(a), np.array(b))


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"top_m": 0}, "top_m"),
        ({"temperature": 0.0}, "temperature"),
        ({"explore": 1.5}, "explore"),
        ({"jitter": "pixel"}, "jitter"),
    ],
)
def test_bad_settings_are_rejected(checkpoint, kwargs, match):
    with pytest.raises(ValueError, match=match):
        NetworkPolicy(checkpoint, **kwargs)
    with pytest.raises(ValueError, match="model_config"):
        NetworkPolicy({"weights": {}})
