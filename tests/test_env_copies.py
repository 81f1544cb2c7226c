"""Copies of GraspTuple-v0 (deepcopy, pickle, into another process) are independent envs in the same state;
no env's garbage collection or close() disconnects another env's physics server."""

import copy
import gc
import pickle
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

from grasp_env.collection.policies import PrincipalAxisPolicy
from grasp_env.envs.grasp_tuple import GraspTupleEnv

ROOT = Path(__file__).resolve().parents[1]


def centred_grasp(obs: np.ndarray, info: dict) -> np.ndarray:
    """A grasp that lifts the box (a centred grasp across its minor axis)."""
    return PrincipalAxisPolicy()(obs, info, np.random.default_rng(0))


def assert_same_step(a: tuple, b: tuple) -> None:
    np.testing.assert_array_equal(a[0], b[0])
    assert a[1:4] == b[1:4]
    for key in ("failure_reason", "lift_height", "sim_steps", "object"):
        assert a[4][key] == b[4][key], key
    np.testing.assert_array_equal(a[4]["grasp_pose"], b[4]["grasp_pose"])


def client_id(environment) -> int:
    return environment.unwrapped.sim.client.client_id


@pytest.mark.parametrize("robot", ["gripper", "ur10"])
def test_deepcopy_is_an_independent_env_in_the_same_state(make_env, robot):
    original = make_env(robot=robot, objects=["box", "cylinder"], image_size=48)
    original.reset(seed=5)
    original.step(original.action_space.sample())  # some history before the copy
    obs, info = original.reset(seed=2)
    original.action_space.seed(3)
    action = centred_grasp(obs, info)
    pose = original.unwrapped.object_frame_pose()

    duplicate = copy.deepcopy(original)
    assert client_id(duplicate) != client_id(original)
    copied_step = duplicate.step(action)
    assert copied_step[1] == 1.0, "the centred grasp lifts the copy's object"
    np.testing.assert_array_equal(original.unwrapped.object_frame_pose(), pose)  # the original is untouched
    assert_same_step(original.step(action), copied_step)

    # The random generators were copied too: the next episode and the next sampled action agree.
    next_obs, next_info = original.reset()
    copy_obs, copy_info = duplicate.reset()
    np.testing.assert_array_equal(next_obs, copy_obs)
    assert next_info["scene"] == copy_info["scene"]
    np.testing.assert_array_equal(original.action_space.sample(), duplicate.action_space.sample())
    action = centred_grasp(next_obs, next_info)
    assert_same_step(original.step(action), duplicate.step(action))
    duplicate.close()


def test_a_copy_after_the_step_shows_the_same_world_and_awaits_a_reset(make_env):
    original = make_env(robot="gripper", objects="box", image_size=48, render_mode="rgb_array")
    obs, info = original.reset(seed=1)
    assert original.step(centred_grasp(obs, info))[1] == 1.0
    duplicate = copy.deepcopy(original)
    np.testing.assert_array_equal(duplicate.unwrapped.object_frame_pose(), original.unwrapped.object_frame_pose())
    np.testing.assert_array_equal(duplicate.render(), original.render())  # the object held up in the gripper
    with pytest.raises(RuntimeError, match="reset"):
        duplicate.step(centred_grasp(obs, info))
    duplicate.close()


def test_pickle_round_trip_into_another_process_behaves_like_the_original(make_env, tmp_path):
    original = make_env(robot="gripper", objects=["box", "bar"], image_size=48)
    obs, info = original.reset(seed=4)
    action = centred_grasp(obs, info)
    (tmp_path / "env.pkl").write_bytes(pickle.dumps(original))
    np.save(tmp_path / "action.npy", action)
    code = (
        "import pickle, sys, numpy as np\n"
        "from pathlib import Path\n"
        "folder = Path(sys.argv[1])\n"
        "env = pickle.loads((folder / 'env.pkl').read_bytes())\n"
        "obs, reward, terminated, truncated, info = env.step(np.load(folder / 'action.npy'))\n"
        "np.save(folder / 'obs.npy', obs)\n"
        "np.save(folder / 'pose.npy', info['grasp_pose'])\n"
        "print(repr((reward, info['failure_reason'], info['lift_height'], info['sim_steps'])))\n"
    )
    result = subprocess.run([sys.executable, "-c", code, str(tmp_path)], capture_output=True, text=True, cwd=ROOT)
    assert result.returncode == 0, result.stderr
    _, reward, _, _, step_info = original.step(action)
    expected = (reward, step_info["failure_reason"], step_info["lift_height"], step_info["sim_steps"])
    assert result.stdout.strip() == repr(expected) and reward == 1.0
    np.testing.assert_array_equal(np.load(tmp_path / "pose.npy"), step_info["grasp_pose"])
    np.testing.assert_array_equal(np.load(tmp_path / "obs.npy"), obs)


def test_wrappers_pickle_and_keep_their_state(make_env):
    made = make_env(robot="gripper", image_size=32)
    restored = pickle.loads(pickle.dumps(made))
    # gym.make's OrderEnforcing still refuses a step before the first reset ...
    with pytest.raises(gym.error.ResetNeeded):
        restored.step(restored.action_space.sample())
    made.reset(seed=0)
    after_reset = copy.deepcopy(made)  # ... and knows that a reset happened in the original
    assert type(after_reset) is type(made) and type(after_reset.env) is type(made.env)
    after_reset.step(after_reset.action_space.sample())
    for environment in (restored, after_reset):
        environment.close()


def test_a_copy_of_a_closed_env_is_closed_and_reopens_on_reset():
    environment = GraspTupleEnv(robot="gripper", image_size=32)
    environment.reset(seed=0)
    environment.close()
    duplicate = copy.deepcopy(environment)
    with pytest.raises(RuntimeError, match="closed"):
        duplicate.render()
    fresh = GraspTupleEnv(robot="gripper", image_size=32)
    np.testing.assert_array_equal(duplicate.reset(seed=6)[0], fresh.reset(seed=6)[0])
    for env in (duplicate, fresh):
        env.close()


def test_garbage_collection_and_close_never_disconnect_another_env():
    first = GraspTupleEnv(robot="gripper", image_size=32)
    second = GraspTupleEnv(robot="gripper", image_size=32)
    first.reset(seed=0)
    second.reset(seed=0)
    duplicate = copy.deepcopy(second)
    del duplicate
    gc.collect()
    second.step(second.action_space.sample())  # still connected after its copy was collected
    first.close()
    third = GraspTupleEnv(robot="gripper", image_size=32)  # may be given the number first's server had
    del first
    gc.collect()
    for environment in (second, third):
        environment.reset(seed=1)
        environment.step(environment.action_space.sample())
        environment.close()


def test_the_client_itself_refuses_to_be_copied(make_env):
    client = make_env(robot="gripper", image_size=32).unwrapped.sim.client
    for duplicate in (copy.copy, copy.deepcopy, pickle.dumps):
        with pytest.raises(TypeError, match="copy the env"):
            duplicate(client)


def test_an_env_holding_the_gui_refuses_to_be_copied(make_env):
    environment = make_env(robot="gripper", image_size=32)
    environment.unwrapped.render_mode = "human"  # as if it held the GUI window, which a headless run cannot open
    with pytest.raises(TypeError, match="GUI.*gymnasium.make"):
        copy.deepcopy(environment)
    environment.unwrapped.render_mode = None
