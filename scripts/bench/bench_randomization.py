"""Benchmark of domain randomization: whole GraspTuple-v0 episodes with every randomizer on against nominal.

A whole episode as in scripts/bench/bench_env.py: ``reset()`` (a new scene, settled, rendered), one grasp of the
analytic principal-axis policy, ``step()``, objects="all", in one env per setting. The two settings alternate block
by block (``--blocks``) so that a shared machine's load falls on both; the figure is CPU time per episode
(``time.process_time``) and the ratio randomized / nominal (target <= 1.3).

    python scripts/bench/bench_randomization.py                        # --randomization default, 40 episodes each
    python scripts/bench/bench_randomization.py --episodes 100 --randomization my_randomization.yaml
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np

import grasp_env  # noqa: F401  (registers the envs)
from grasp_env.cli import require_at_least, run_script
from grasp_env.collection.policies import PrincipalAxisPolicy

#: Randomized episodes may cost at most this many nominal ones.
RATIO_TARGET = 1.3


def episode_cpu_seconds(env: gym.Env, count: int, seed: int) -> tuple[float, int]:
    """CPU seconds of ``count`` whole episodes (the first reset, with ``seed``, before the clock) and the successes."""
    policy, rng = PrincipalAxisPolicy(), np.random.default_rng(seed)
    observation, info = env.reset(seed=seed)
    successes, start = 0, time.process_time()
    for _ in range(count):
        successes += int(float(env.step(policy(observation, info, rng))[1]))
        observation, info = env.reset()
    return time.process_time() - start, successes


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--episodes", type=int, default=40, help="episodes per setting")
    parser.add_argument("--blocks", type=int, default=4, help="alternating blocks the episodes are split into")
    parser.add_argument("--randomization", default="default", help="'default' or a YAML file")
    parser.add_argument("--robot", default="gripper", choices=["gripper", "ur10"])
    parser.add_argument("--image-size", type=int, default=128)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    require_at_least(1, blocks=args.blocks)
    require_at_least(args.blocks, episodes=args.episodes)  # at least one episode per block
    kwargs = {"robot": args.robot, "image_size": args.image_size}
    envs = {
        "nominal": gym.make("GraspTuple-v0", **kwargs),
        "randomized": gym.make("GraspTuple-v0", **kwargs, randomization=args.randomization),
    }
    per_block = max(1, args.episodes // args.blocks)
    cpu = dict.fromkeys(envs, 0.0)
    successes = dict.fromkeys(envs, 0)
    for block in range(args.blocks):
        for name, env in envs.items():
            seconds, won = episode_cpu_seconds(env, per_block, args.seed + block)
            cpu[name] += seconds
            successes[name] += won
    count = per_block * args.blocks
    for name in envs:
        print(
            f"{name:10s} {1e3 * cpu[name] / count:7.1f} ms CPU per episode  ({count / cpu[name]:5.1f} episodes/CPU s, "
            f"success {successes[name] / count:.2f})"
        )
    ratio = cpu["randomized"] / cpu["nominal"]
    verdict = "meets" if ratio <= RATIO_TARGET else "misses"
    print(f"ratio randomized / nominal: {ratio:.2f} ({verdict} the target <= {RATIO_TARGET}; {count} episodes each)")
    for env in envs.values():
        env.close()
    return 0


if __name__ == "__main__":
    run_script(main)
