"""gymnasium.make_vec on GraspTuple-v0: shapes, and the autoreset modes as documented in learners/rl.py."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import grasp_env  # noqa: F401  (registers GraspTuple-v0)
from learners.rl.agents import SAME_STEP_VECTOR_KWARGS

SIZE = 32
KWARGS = {"objects": ["box", "cylinder"], "robot": "gripper", "image_size": SIZE}
#: Actions at the image corner: nothing is under them, so the trials are fast and fail.
CORNER = np.array([[-0.99, -0.99, 0.0], [0.99, 0.99, 0.5]], dtype=np.float32)


@pytest.fixture(params=["sync", "async"])
def mode(request):
    return request.param


def make(mode: str, **vector_kwargs) -> gym.vector.VectorEnv:
    return gym.make_vec("GraspTuple-v0", num_envs=2, vectorization_mode=mode, vector_kwargs=vector_kwargs, **KWARGS)


def test_shapes_and_spaces(mode):
    envs = make(mode, **SAME_STEP_VECTOR_KWARGS)
    try:
        assert envs.single_observation_space == gym.spaces.Box(0, 255, (SIZE, SIZE, 4), np.uint8)
        assert envs.observation_space.shape == (2, SIZE, SIZE, 4)
        assert envs.action_space.shape == (2, 3)
        obs, info = envs.reset(seed=0)
        assert obs.shape == (2, SIZE, SIZE, 4) and obs.dtype == np.uint8
        assert info["depth"].shape == (2, SIZE, SIZE)
        obs, reward, terminated, truncated, info = envs.step(envs.action_space.sample())
        assert obs.shape == (2, SIZE, SIZE, 4) and reward.shape == (2,)
        assert terminated.tolist() == [True, True] and truncated.tolist() == [False, False]
    finally:
        envs.close()


def test_seeded_vector_resets_repeat(mode):
    first = make(mode, **SAME_STEP_VECTOR_KWARGS)
    second = make(mode, **SAME_STEP_VECTOR_KWARGS)
    try:
        a, _ = first.reset(seed=3)
        b, _ = second.reset(seed=3)
        np.testing.assert_array_equal(a, b)
        assert not np.array_equal(a[0], a[1]), "sub-envs are seeded seed, seed + 1: different scenes"
    finally:
        first.close()
        second.close()


def test_same_step_every_step_is_a_grasp_and_returns_the_next_scene(mode):
    envs = make(mode, **SAME_STEP_VECTOR_KWARGS)
    try:
        assert envs.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP
        obs, _ = envs.reset(seed=0)
        for _ in range(3):
            next_obs, _reward, terminated, truncated, info = envs.step(CORNER)
            assert terminated.all() and not truncated.any()
            # The terminal observation is the image the grasp was chosen on; the returned one is a new scene.
            np.testing.assert_array_equal(np.stack(info["final_obs"]), obs)
            assert not np.array_equal(next_obs, obs)
            assert info["_final_info"].all()
            final = info["final_info"]  # batched: a dict of arrays
            assert final["failure_reason"].tolist() == ["nothing_under_pixel"] * 2
            assert final["is_success"].tolist() == [False, False]
            assert "scene" in info  # the reset info of the new scenes
            obs = next_obs
    finally:
        envs.close()


def test_next_step_default_alternates_grasp_and_reset_steps(mode):
    envs = make(mode)  # Gymnasium's default
    try:
        assert envs.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
        obs, _ = envs.reset(seed=0)
        for _ in range(2):
            terminal_obs, reward, terminated, _, info = envs.step(CORNER)
            assert terminated.all() and "failure_reason" in info
            np.testing.assert_array_equal(terminal_obs, obs)
            # The next step only resets: the action is ignored, no grasp, reward 0, not terminated.
            obs, reward, terminated, truncated, info = envs.step(CORNER)
            assert reward.tolist() == [0.0, 0.0] and not terminated.any() and not truncated.any()
            assert "scene" in info and "failure_reason" not in info
    finally:
        envs.close()
