"""How often robot="ur10" and robot="gripper" agree on the outcome of the same grasp on the same scene.

Both modes render identical images, so the same scene and the same action are replayed in each; grasps
are aimed at the object (a random pixel of its mask, a random theta) so that the physics decides.

    python scripts/bench/mode_agreement.py --trials 300
"""

from __future__ import annotations

import argparse
from collections import Counter

import gymnasium as gym
import numpy as np

import grasp_env  # noqa: F401
from grasp_env.cli import require_at_least, run_script
from grasp_env.conventions import pixel_to_action


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--trials", type=int, default=300)
    parser.add_argument("--objects", default="all")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    require_at_least(1, trials=args.trials)

    arm = gym.make("GraspTuple-v0", robot="ur10", objects=args.objects)
    free = gym.make("GraspTuple-v0", robot="gripper", objects=args.objects)
    rng = np.random.default_rng(args.seed)
    agree, identical_images = 0, 0
    both = Counter()
    per_object: dict[str, list[int]] = {}
    for trial in range(args.trials):
        obs_arm, info = arm.reset(seed=args.seed + trial)
        obs_free, _ = free.reset(options={"scene": info["scene"]})
        identical_images += int(np.array_equal(obs_arm, obs_free))
        rows, cols = np.nonzero(info["mask"])
        k = int(rng.integers(len(rows)))
        action = pixel_to_action(
            np.array([cols[k] + rng.uniform(), rows[k] + rng.uniform()]),
            rng.uniform(-np.pi, np.pi),
            obs_arm.shape[1],
            obs_arm.shape[0],
        )
        arm_info = arm.step(action)[4]
        free_info = free.step(action)[4]
        same = arm_info["is_success"] == free_info["is_success"]
        agree += int(same)
        both[(arm_info["failure_reason"], free_info["failure_reason"])] += 1
        per_object.setdefault(info["object"], []).append(int(same))
    arm.close()
    free.close()
    print(f"{args.trials} grasps aimed at the object, same scene and action in both modes")
    print(f"identical images: {identical_images}/{args.trials}")
    print(f"outcome agreement (success vs failure): {agree / args.trials:.3f}")
    for name, flags in sorted(per_object.items()):
        print(f"  {name:18s} {np.mean(flags):.3f}  ({len(flags)} grasps)")
    print("failure reasons (ur10, gripper) -> count:")
    for pair, count in both.most_common():
        print(f"  {pair}: {count}")


if __name__ == "__main__":
    run_script(main)
