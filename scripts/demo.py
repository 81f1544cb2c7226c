"""A short demo of GraspTuple-v0: a few grasp trials with random actions, and a picture of the RGBD
observations with the chosen grasps drawn on them (green success, red failure), in runs/demo/.

    python scripts/demo.py [--trials 8] [--robot ur10] [--objects all] [--out runs/demo]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import gymnasium as gym
import numpy as np

import grasp_env  # noqa: F401
from grasp_env.cli import run_script
from grasp_env.conventions import decode_depth
from grasp_env.visualize import contact_sheet, depth_to_rgb, draw_grasps, opening_in_pixels, save_png


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--trials", type=int, default=8)
    parser.add_argument("--robot", default="ur10", choices=["ur10", "gripper"])
    parser.add_argument("--objects", default="all")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=Path("runs/demo"))
    args = parser.parse_args()

    env = gym.make("GraspTuple-v0", robot=args.robot, objects=args.objects, render_mode="rgb_array")
    env.action_space.seed(args.seed)
    tiles, labels = [], []
    obs, info = env.reset(seed=args.seed)
    for trial in range(args.trials):
        action = env.action_space.sample()
        _, reward, _, _, step_info = env.step(action)
        print(
            f"trial {trial}: {info['object']:17s} action {np.round(action, 2)} -> reward {reward:.0f} "
            f"({step_info['failure_reason']}, lift {step_info['lift_height']:.3f} m)"
        )
        depth = decode_depth(obs[..., 3])
        opening = opening_in_pixels(info["intrinsics"], depth, step_info["pixel"][None], step_info["theta"][None])
        rgb = draw_grasps(
            obs[..., :3], step_info["pixel"][None], step_info["theta"][None], np.array([reward > 0]), opening, scale=2
        )
        depth_tile = draw_grasps(
            depth_to_rgb(depth),
            step_info["pixel"][None],
            step_info["theta"][None],
            np.array([reward > 0]),
            opening,
            scale=2,
        )
        tiles += [rgb, depth_tile]
        labels += [f"{info['object']} {step_info['failure_reason']}", "depth"]
        obs, info = env.reset()
    third_person = env.render()
    env.close()
    sheet = save_png(args.out / "observations.png", contact_sheet(tiles, columns=4, labels=labels))
    view = save_png(args.out / "third_person.png", third_person)
    print(f"wrote {sheet} and {view}")


if __name__ == "__main__":
    run_script(main)
