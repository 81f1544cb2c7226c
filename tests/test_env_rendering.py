"""Rendering GraspTuple-v0: the render modes through Gymnasium's and SB3's checkers, the GUI refused cleanly where
there is no display, and videos that show the grasp."""

import json
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
from gymnasium.utils.passive_env_checker import env_render_passive_checker

from grasp_env.collection.policies import PrincipalAxisPolicy
from grasp_env.envs.grasp_tuple import GraspTupleEnv
from grasp_env.sim.world import TIME_STEP
from grasp_env.video import RecordEpisodeVideo

ROOT = Path(__file__).resolve().parents[1]

#: Run in a child process: before the display check, pybullet ended the process that asked for the GUI.
HEADLESS_SCRIPT = """
import json, os, warnings
import gymnasium as gym
from gymnasium.utils.env_checker import check_env
import grasp_env
from grasp_env.sim.world import DisplayUnavailableError

messages = {}
os.environ.pop("DISPLAY", None)
try:
    gym.make("GraspTuple-v0", robot="gripper", render_mode="human")
except DisplayUnavailableError as error:
    messages["unset"] = str(error)
os.environ["DISPLAY"] = ":97"  # no X server there
try:
    gym.make("GraspTuple-v0", robot="gripper", render_mode="human")
except DisplayUnavailableError as error:
    messages["unreachable"] = str(error)
os.environ.pop("DISPLAY")
# Gymnasium's checker renders the env's own mode, then makes one env per declared mode: the off-screen
# modes pass (a warning would be an error here), and the GUI is refused last.
with warnings.catch_warnings():
    warnings.simplefilter("error")
    try:
        check_env(gym.make("GraspTuple-v0", robot="gripper", image_size=32, render_mode="rgb_array").unwrapped,
                  skip_render_check=False)
    except DisplayUnavailableError as error:
        messages["check_env"] = str(error)
print(json.dumps(messages))
"""


@pytest.mark.skipif(Path("/tmp/.X11-unix/X97").exists(), reason="an X server listens on :97 here")
def test_human_mode_without_a_display_raises_instead_of_ending_the_process():
    result = subprocess.run(
        [sys.executable, "-c", HEADLESS_SCRIPT], capture_output=True, text=True, cwd=ROOT, timeout=120
    )
    assert result.returncode == 0, f"the process ended: {result.stdout} {result.stderr}"
    messages = json.loads(result.stdout.strip().splitlines()[-1])
    assert "DISPLAY is not set" in messages["unset"] and "rgb_array" in messages["unset"]
    assert "DISPLAY=':97' cannot be opened" in messages["unreachable"]
    assert "DISPLAY is not set" in messages["check_env"]


@pytest.mark.parametrize("render_mode", ["rgb_array", "rgb_array_list"])
def test_off_screen_modes_pass_the_render_checks(make_env, render_mode):
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    made = make_env(robot="gripper", image_size=32, render_mode=render_mode)
    made.reset(seed=0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        rendered = env_render_passive_checker(made.unwrapped)
        # SB3 renders, closes the env, then goes on using it (its NaN check): a reset reopens it.
        checked = GraspTupleEnv(robot="gripper", image_size=48, render_mode=render_mode)
        sb3_check_env(checked, warn=True, skip_render_check=False)
        checked.close()
    frames = rendered if render_mode == "rgb_array_list" else [rendered]
    assert len(frames) == 1 and frames[0].shape == (240, 320, 3) and frames[0].dtype == np.uint8


def test_render_list_holds_the_frames_since_the_last_reset_or_render(make_env):
    environment = make_env(robot="gripper", objects="box", image_size=48, render_mode="rgb_array_list")
    obs, info = environment.reset(seed=0)
    assert len(environment.render()) == 1  # the scene at reset
    assert environment.render() == []
    _, _, _, _, step_info = environment.step(PrincipalAxisPolicy()(obs, info, np.random.default_rng(0)))
    every = round(1 / (environment.metadata["render_fps"] * TIME_STEP))
    assert len(environment.render()) == step_info["sim_steps"] // every + 1  # the motion, then its end


def test_no_frames_are_rendered_without_a_render_mode(make_env):
    environment = make_env(robot="gripper", objects="box", image_size=48)
    obs, info = environment.reset(seed=0)
    environment.step(PrincipalAxisPolicy()(obs, info, np.random.default_rng(0)))
    assert environment.unwrapped.sim.after_step is None and environment.unwrapped._frames == []


def test_a_recorded_episode_shows_the_gripper_going_down_and_the_object_rising(make_env, tmp_path):
    import imageio.v3 as iio

    environment = RecordEpisodeVideo(
        make_env(robot="gripper", objects="box", image_size=48, render_mode="rgb_array_list"),
        str(tmp_path / "videos"),
        episode_trigger=lambda episode: True,
    )
    obs, info = environment.reset(seed=0)
    _, reward, _, _, step_info = environment.step(PrincipalAxisPolicy()(obs, info, np.random.default_rng(0)))
    environment.close()
    assert reward == 1.0
    video = iio.imread(tmp_path / "videos" / "rl-video-episode-0.mp4").astype(int)
    every = round(1 / (environment.metadata["render_fps"] * TIME_STEP))
    assert len(video) == 2 + step_info["sim_steps"] // every  # at reset, every 1/render_fps s, at the end
    assert len(video) >= 20
    # In this view the box is the only green thing and the free gripper the only dark one.
    red, green, blue = video[..., 0], video[..., 1], video[..., 2]
    box_rows = [np.nonzero(mask)[0].mean() for mask in (green > red + 40) & (green > blue + 40)]
    gripper_bottom = [np.nonzero(mask)[0].max() for mask in video.max(axis=-1) < 70]
    lowest = int(np.argmax(gripper_bottom))
    assert gripper_bottom[lowest] - gripper_bottom[1] >= 10, "the gripper descends from the pre-grasp pose"
    assert box_rows[0] - box_rows[-1] >= 15, "the box is lifted"
    rising = np.nonzero(np.asarray(box_rows) < box_rows[0] - 3)[0]
    assert lowest < rising[0], "first the descent, then the lift"
    assert gripper_bottom[lowest] - gripper_bottom[-1] >= 15, "the gripper goes up with the box"
