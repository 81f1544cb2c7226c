"""grasp_env.sim.bullet: pybullet's own output quieted at the file-descriptor level, nothing else lost."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

from grasp_env.sim.bullet import filtered_fd_output

ROOT = Path(__file__).resolve().parents[1]


def test_making_and_using_envs_prints_nothing_of_pybullets():
    code = (
        "import gymnasium as gym, grasp_env\n"
        "for _ in range(2):\n"
        "    env = gym.make('GraspTuple-v0', robot='gripper', image_size=32)\n"
        "    env.reset(seed=0)\n"
        "    env.close()\n"
        "print('done')\n"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, check=True)
    assert result.stdout == "done\n"  # no "argv[0]=" per connect
    assert "pybullet build time" not in result.stderr and "argv" not in result.stderr


def test_the_filter_drops_only_the_named_lines_and_restores_the_descriptor_on_error(capfd):
    with pytest.raises(KeyError):
        with filtered_fd_output(1, ("argv[0]=",)):
            os.write(1, b"argv[0]=\nkept line\n")
            raise KeyError("inside")
    print("after", flush=True)
    assert capfd.readouterr().out == "kept line\nafter\n"
