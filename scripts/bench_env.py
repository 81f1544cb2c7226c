"""Benchmark of GraspTuple-v0 on one core: trials/s per robot mode, render and physics-step times,
the ratio of a trial's time to its floor, memory growth over many episodes, and per-object success
rates of uniformly random actions.

    python scripts/bench_env.py                      # all figures, default sizes
    python scripts/bench_env.py --trials 200 --memory-episodes 10000
"""

from __future__ import annotations

import argparse
import os
import resource
import time

import gymnasium as gym
import numpy as np

import grasp_env  # noqa: F401  (registers GraspTuple-v0)
from grasp_env.cli import require_at_least, run_script
from grasp_env.conventions import pixel_to_action
from grasp_env.objects import OBJECT_SETS


def rss_mb() -> float:
    """Current resident memory of this process (MB)."""
    with open(f"/proc/{os.getpid()}/statm") as statm:
        return int(statm.read().split()[1]) * resource.getpagesize() / 1e6


def on_object_action(rng: np.random.Generator, mask: np.ndarray) -> np.ndarray:
    """A uniformly random pixel of the object's mask with a random theta: every trial runs the physics."""
    rows, cols = np.nonzero(mask)
    k = int(rng.integers(len(rows)))
    pixel = np.array([cols[k] + rng.uniform(), rows[k] + rng.uniform()])
    return pixel_to_action(pixel, rng.uniform(-np.pi, np.pi), mask.shape[1], mask.shape[0])


def time_trials(robot: str, trials: int, image_size: int, on_object: bool, seed: int) -> dict:
    """Runs ``trials`` episodes (reset + one grasp) and splits their wall time into render and physics."""
    env = gym.make("GraspTuple-v0", robot=robot, image_size=image_size)
    sim = env.unwrapped.sim
    rng = np.random.default_rng(seed)
    _, info = env.reset(seed=seed)
    render_seconds, renders = 0.0, 0
    original_render = sim.render

    def timed_render(*args, **kwargs):
        nonlocal render_seconds, renders
        start = time.perf_counter()
        result = original_render(*args, **kwargs)
        render_seconds += time.perf_counter() - start
        renders += 1
        return result

    sim.render = timed_render
    sim.physics_seconds, steps_before = 0.0, sim.steps_taken
    start = time.perf_counter()
    successes = 0
    for _ in range(trials):
        action = on_object_action(rng, info["mask"]) if on_object else env.action_space.sample()
        _, reward, _, _, _ = env.step(action)
        successes += reward
        _, info = env.reset()
    elapsed = time.perf_counter() - start
    steps = sim.steps_taken - steps_before
    env.close()
    floor = render_seconds + sim.physics_seconds
    return {
        "trials_per_s": trials / elapsed,
        "render_ms": 1e3 * render_seconds / renders,
        "step_us": 1e6 * sim.physics_seconds / max(steps, 1),
        "steps_per_trial": steps / trials,
        "floor_ratio": elapsed / floor,
        "success": successes / trials,
    }


def memory_growth(episodes: int, seed: int) -> tuple[float, float]:
    """RSS after a warm-up of 200 episodes and after ``episodes`` more (MB), robot="gripper"."""
    env = gym.make("GraspTuple-v0", robot="gripper")
    env.reset(seed=seed)
    for _ in range(200):
        env.step(env.action_space.sample())
        env.reset()
    before = rss_mb()
    for _ in range(episodes):
        env.step(env.action_space.sample())
        env.reset()
    after = rss_mb()
    env.close()
    return before, after


def random_success_per_object(trials: int, seed: int) -> dict[str, float]:
    """Success rate of uniformly random actions on each built-in object (robot="gripper")."""
    rates = {}
    for name in OBJECT_SETS["all"]:
        env = gym.make("GraspTuple-v0", objects=name, robot="gripper")
        env.reset(seed=seed)
        env.action_space.seed(seed)
        wins = 0
        for _ in range(trials):
            wins += env.step(env.action_space.sample())[1]
            env.reset()
        rates[name] = wins / trials
        env.close()
    return rates


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--trials", type=int, default=200, help="timed trials per mode and action kind")
    parser.add_argument("--image-size", type=int, default=128)
    parser.add_argument("--memory-episodes", type=int, default=10000)
    parser.add_argument("--random-trials", type=int, default=1000, help="random-action trials per object")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    require_at_least(1, trials=args.trials, image_size=args.image_size, memory_episodes=args.memory_episodes,
                     random_trials=args.random_trials)

    print(f"GraspTuple-v0 benchmark, one process, {args.image_size} x {args.image_size}")
    print(f"{'robot':8s} {'actions':10s} {'trials/s':>9s} {'render ms':>10s} {'step us':>8s} "
          f"{'steps/trial':>12s} {'time/floor':>11s} {'success':>8s}")
    for robot in ("gripper", "ur10"):
        for on_object in (False, True):
            r = time_trials(robot, args.trials, args.image_size, on_object, args.seed)
            kind = "on-object" if on_object else "uniform"
            print(f"{robot:8s} {kind:10s} {r['trials_per_s']:9.1f} {r['render_ms']:10.2f} {r['step_us']:8.1f} "
                  f"{r['steps_per_trial']:12.1f} {r['floor_ratio']:11.2f} {r['success']:8.3f}")
    print("(uniform: actions from action_space.sample(); on-object: a random pixel of the object's mask and"
          " a random theta, so every trial runs the grasp physics; floor = renders + physics steps)")

    if args.memory_episodes:
        before, after = memory_growth(args.memory_episodes, args.seed)
        print(f"memory: RSS {before:.1f} MB after warm-up, {after:.1f} MB after {args.memory_episodes} more episodes:"
              f" growth {after - before:+.1f} MB")

    if args.random_trials:
        print(f"success of uniformly random actions ({args.random_trials} trials per object, robot=gripper):")
        for name, rate in random_success_per_object(args.random_trials, args.seed).items():
            print(f"  {name:18s} {rate:.3f}")


if __name__ == "__main__":
    run_script(main)
