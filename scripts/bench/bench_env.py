"""Benchmark of GraspTuple-v0 on one core: whole episodes/s and trials/s per robot mode, where a trial's
time goes (settling, render, physics, the rest), memory growth over many episodes, and per-object success
rates of uniformly random actions.

Rates are given per CPU second of the measuring process (``time.process_time``), which other programs
on a shared machine inflate far less than wall time, and per wall second.

- whole episode: ``reset()`` (a new scene, settled), the 128-pixel render, one grasp proposed by the
  analytic principal-axis policy (it always lands on the object), ``step()``; objects="all";
- on-object trial: ``reset()`` then a grasp at a random pixel of the object's mask with a random theta;
- uniform trial: ``reset()`` then ``action_space.sample()`` (mostly no object under the pixel).

``--clutter`` measures whole episodes and collector trials (a new scene every 10 on-object trials, the others
on the replayed scene) in the single, pile and packed layouts in one run, with each clutter layout's cost ratio.

``--baseline DIR`` measures the headline figures (whole episodes and on-object trials, both modes) with the
grasp_env in DIR too (e.g. main exported with ``git archive main | tar -x -C DIR``), alternating the two
versions measurement by measurement in fresh processes, and prints them side by side with their ratio.

    python scripts/bench/bench_env.py                                   # all figures
    python scripts/bench/bench_env.py --baseline runs/physics/main_code --trials 300 --skip-extras
    python scripts/bench/bench_env.py --clutter --trials 200                  # pile and packed beside single, 5 objects
    python scripts/bench/bench_env.py --phases pile --trials 30 --image-size 64     # steps and CPU per phase
    python scripts/bench/bench_env.py --trials 1 --image-size 32 --memory-episodes 2 --warmup-episodes 1 \
        --random-trials 1                                               # every code path in seconds, not figures
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import grasp_env
from grasp_env.cli import require_at_least, run_script
from grasp_env.collection.policies import PrincipalAxisPolicy
from grasp_env.conventions import OBJECT_SETS, pixel_to_action

TARGETS = {("episode", "gripper"): 60.0, ("episode", "ur10"): 30.0, ("on_object", "gripper"): 80.0}
#: The collector's trials per scene (scripts/collect.py's default): a "collector" trial settles a new scene once
#: every this many trials.
COLLECTOR_TRIALS_PER_SCENE = 10
#: --clutter: a clutter trial may cost at most this many single-object trials.
CLUTTER_COST_TARGET = 2.0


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


def time_trials(
    robot: str, kind: str, count: int, image_size: int, seed: int, layout: str = "single", num_objects: int = 1
) -> dict[str, float]:
    """Runs ``count`` episodes (reset + one grasp of ``kind``: "episode", "on_object", "uniform" or "collector")
    in one env over all objects (``num_objects`` per scene in ``layout``) and splits their CPU time into settling
    (the physics of reset), render, the physics of the grasps and the rest (Python, planning, the policy). A
    "collector" trial is an on-object grasp on a scene replayed as the collector does: a new scene every
    COLLECTOR_TRIALS_PER_SCENE trials (of several objects: in a newly made env, counted in the rest), replayed for
    the others."""

    def make_env() -> Any:
        made = gym.make("GraspTuple-v0", robot=robot, image_size=image_size, layout=layout, num_objects=num_objects)
        sim = made.unwrapped.sim
        original_render, original_step = sim.render, sim.step

        def timed_render(*args, **kwargs):
            start = time.process_time()
            result = original_render(*args, **kwargs)
            cpu["render"] += time.process_time() - start
            return result

        def timed_step(count_: int = 1) -> None:
            start = time.process_time()
            original_step(count_)
            cpu[phase] += time.process_time() - start
            steps[phase] += count_

        sim.render, sim.step = timed_render, timed_step
        return made

    cpu = {"render": 0.0, "settle": 0.0, "grasp": 0.0}
    steps = {"settle": 0, "grasp": 0}
    phase = "settle"
    rng = np.random.default_rng(seed)
    policy = PrincipalAxisPolicy()
    # The collector plays a scene of several objects in an env made for it (EnvCache.for_scene): so does this.
    fresh_env_per_scene = kind == "collector" and layout != "single"
    env = make_env()
    env.action_space.seed(seed)
    observation, info = env.reset(seed=seed)
    # The first scene's settling and render happen before the clock starts: they are not counted.
    cpu.update(render=0.0, settle=0.0, grasp=0.0)
    steps.update(settle=0, grasp=0)
    successes = 0
    wall, cpu_start = time.perf_counter(), time.process_time()
    for trial in range(count):
        if kind == "episode":
            action = policy(observation, info, rng)
        elif kind in ("on_object", "collector"):
            action = on_object_action(rng, info["mask"])
        else:
            action = env.action_space.sample()
        phase = "grasp"
        successes += env.step(action)[1]
        phase = "settle"
        if kind == "collector" and (trial + 1) % COLLECTOR_TRIALS_PER_SCENE:
            observation, info = env.reset(options={"scene": info["scene"]})
        elif fresh_env_per_scene:
            env.close()
            env = make_env()
            observation, info = env.reset(seed=seed + trial + 1)
        else:
            observation, info = env.reset()
    total = time.process_time() - cpu_start
    wall = time.perf_counter() - wall
    env.close()
    return {
        "per_cpu_s": count / total,
        "per_wall_s": count / wall,
        "success": successes / count,
        "ms": 1e3 * total / count,
        "render_ms": 1e3 * cpu["render"] / count,
        "settle_ms": 1e3 * cpu["settle"] / count,
        "grasp_physics_ms": 1e3 * cpu["grasp"] / count,
        "rest_ms": 1e3 * (total - sum(cpu.values())) / count,
        "settle_steps": steps["settle"] / count,
        "grasp_steps": steps["grasp"] / count,
        "step_us": 1e6 * (cpu["settle"] + cpu["grasp"]) / max(1, steps["settle"] + steps["grasp"]),
    }


def memory_growth(episodes: int, seed: int, warmup: int = 200) -> tuple[float, float]:
    """RSS after a warm-up of ``warmup`` episodes and after ``episodes`` more (MB), robot="gripper"."""
    env = gym.make("GraspTuple-v0", robot="gripper")
    env.reset(seed=seed)
    for _ in range(warmup):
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


def measure_in_process(
    grasp_env_dir: Path | None,
    robot: str,
    kind: str,
    count: int,
    image_size: int,
    seed: int,
    layout: str = "single",
    num_objects: int = 1,
) -> dict[str, float]:
    """:func:`time_trials` in a fresh process, with the grasp_env in ``grasp_env_dir`` (None: this one)."""
    env = dict(os.environ, OMP_NUM_THREADS="1")
    if grasp_env_dir is not None:
        env["PYTHONPATH"] = os.pathsep.join([str(grasp_env_dir.resolve()), env.get("PYTHONPATH", "")])
    command = [
        sys.executable,
        __file__,
        "--measure",
        f"{robot}:{kind}",
        "--count",
        str(count),
        "--image-size",
        str(image_size),
        "--seed",
        str(seed),
    ]
    if layout != "single":  # a baseline grasp_env may not know these arguments
        command += ["--layout", layout, "--num-objects", str(num_objects)]
    result = subprocess.run(command, env=env, capture_output=True, text=True, check=True)
    return json.loads(result.stdout.strip().splitlines()[-1])


def print_row(label: str, robot: str, kind: str, r: dict[str, float], with_target: bool = True) -> None:
    target = TARGETS.get((kind, robot)) if with_target else None
    verdict = (
        ""
        if target is None
        else f"  [target >= {target:.0f}/s per core: {'ok' if r['per_cpu_s'] >= target else 'MISSED'}]"
    )
    print(
        f"{label:9s} {robot:8s} {kind:10s} {r['per_cpu_s']:7.1f} {r['per_wall_s']:7.1f} {r['ms']:6.1f} "
        f"{r['settle_ms']:6.2f} {r['render_ms']:6.2f} {r['grasp_physics_ms']:7.2f} {r['rest_ms']:6.2f} "
        f"{r['settle_steps']:6.1f} {r['grasp_steps']:6.1f} {r['step_us']:6.1f} {r['success']:6.3f}{verdict}"
    )


HEADER = (
    f"{'code':9s} {'robot':8s} {'trial':10s} {'/cpu s':>7s} {'/wall s':>7s} {'ms':>6s} {'settle':>6s} "
    f"{'render':>6s} {'grasp':>7s} {'rest':>6s} {'st.set':>6s} {'st.gr':>6s} {'us/st':>6s} {'succ':>6s}"
)
LEGEND = (
    "(per cpu s / per wall s: trials per second; ms: CPU ms per trial, split into the physics of settling, the "
    "render, the physics of the grasp and the rest; st.set / st.gr: physics steps per trial in reset / step; "
    "us/st: CPU us per physics step)"
)


def clutter_vs_single(trials: int, image_size: int, seed: int, num_objects: int) -> None:
    """Prints episodes and collector trials (robot=gripper) in the single, pile and packed layouts, each measured
    in a fresh process one after the other in this run, and each clutter layout's cost per trial (CPU ms) over the
    single layout's."""
    print(
        f"clutter vs single (robot=gripper, {image_size} x {image_size}, {trials} trials each, {num_objects} objects "
        f"per pile or packed scene; a collector trial: on-object grasps, a new scene every "
        f"{COLLECTOR_TRIALS_PER_SCENE} trials)"
    )
    print(HEADER.replace("code     ", "layout   "))
    for kind in ("episode", "collector"):
        single = measure_in_process(None, "gripper", kind, trials, image_size, seed)
        print_row("single", "gripper", kind, single, with_target=False)
        for layout in ("pile", "packed"):
            clutter = measure_in_process(None, "gripper", kind, trials, image_size, seed, layout, num_objects)
            print_row(layout, "gripper", kind, clutter, with_target=False)
            ratio = clutter["ms"] / single["ms"]
            verdict = "ok" if ratio <= CLUTTER_COST_TARGET else "MISSED"
            print(
                f"{'':9s} {'gripper':8s} {kind:10s} {layout} costs {ratio:.2f}x a single-object trial per CPU "
                f"second [target <= {CLUTTER_COST_TARGET:.0f}x: {verdict}]"
            )
    print(LEGEND)


#: The phases of a whole episode that --phases times: (label, object, method) wrapped while it runs.
EPISODE_PHASES = (
    ("reset: drops", "world", "_drop_pile"),
    ("reset: drops", "world", "_drop_packed"),
    ("reset: settle", "world", "settle_to_rest"),
    ("reset: replay check", "world", "replay_stays_put"),
    ("grasp: descend", "executor", "_descend"),
    ("grasp: close", "executor", "_close_jaws"),
    ("grasp: lift and hold", "executor", "_lift_and_hold"),
)


def episode_phases(layout: str, num_objects: int, episodes: int, image_size: int, seed: int) -> dict[str, Any]:
    """Whole episodes (robot=gripper, the analytic grasp) in ``layout``: per phase (:data:`EPISODE_PHASES`; a step
    outside them is "other"), the physics steps and the CPU seconds inside ``stepSimulation``, summed over the
    ``episodes`` (the first scene's reset is not counted); with the episodes' CPU seconds in all ("total")."""
    env = gym.make("GraspTuple-v0", robot="gripper", image_size=image_size, layout=layout, num_objects=num_objects)
    unwrapped = env.unwrapped
    owners = {"world": unwrapped.world, "executor": unwrapped.executor}
    stack = ["other"]
    steps: dict[str, int] = {}
    cpu: dict[str, float] = {}
    step_simulation = unwrapped.sim._step_simulation

    def timed_step() -> None:
        start = time.process_time()
        step_simulation()
        cpu[stack[-1]] = cpu.get(stack[-1], 0.0) + time.process_time() - start
        steps[stack[-1]] = steps.get(stack[-1], 0) + 1

    def in_phase(label: str, method: Any) -> Any:
        def wrapped(*args: Any, **kwargs: Any) -> Any:
            stack.append(label)
            try:
                return method(*args, **kwargs)
            finally:
                stack.pop()

        return wrapped

    unwrapped.sim._step_simulation = timed_step
    for label, owner, name in EPISODE_PHASES:
        setattr(owners[owner], name, in_phase(label, getattr(owners[owner], name)))
    rng = np.random.default_rng(seed)
    policy = PrincipalAxisPolicy()
    observation, info = env.reset(seed=seed)
    steps.clear()
    cpu.clear()
    start = time.process_time()
    for _ in range(episodes):
        env.step(policy(observation, info, rng))
        observation, info = env.reset()
    total = time.process_time() - start
    env.close()
    return {"steps": steps, "cpu": cpu, "total": total}


def print_phases(layout: str, num_objects: int, episodes: int, image_size: int, seed: int) -> None:
    """Prints :func:`episode_phases`: per phase, steps and CPU ms per episode and CPU us per step."""
    r = episode_phases(layout, num_objects, episodes, image_size, seed)
    objects = num_objects if layout != "single" else 1
    print(
        f"where a whole episode's physics goes (robot=gripper, layout={layout}, {objects} object(s), {episodes} "
        f"episodes, {image_size} x {image_size}): {1e3 * r['total'] / episodes:.1f} CPU ms per episode, of them "
        f"{1e3 * sum(r['cpu'].values()) / episodes:.1f} in stepSimulation"
    )
    print(f"{'phase':22s} {'steps/ep':>8s} {'ms/ep':>7s} {'us/step':>7s}")
    for label in dict.fromkeys([phase for phase, _, _ in EPISODE_PHASES] + ["other"]):
        if label in r["steps"]:
            n, seconds = r["steps"][label], r["cpu"][label]
            print(f"{label:22s} {n / episodes:8.1f} {1e3 * seconds / episodes:7.2f} {1e6 * seconds / n:7.1f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--trials", type=int, default=300, help="trials (episodes) per robot mode and kind")
    parser.add_argument("--image-size", type=int, default=128)
    parser.add_argument("--baseline", type=Path, default=None, help="a folder holding another grasp_env to compare")
    parser.add_argument("--skip-extras", action="store_true", help="only the trial rates (no memory, no random rates)")
    parser.add_argument("--memory-episodes", type=int, default=10000)
    parser.add_argument("--warmup-episodes", type=int, default=200, help="episodes before the memory is first read")
    parser.add_argument("--random-trials", type=int, default=1000, help="random-action trials per object")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--clutter",
        action="store_true",
        help="only clutter vs single: episodes and collector trials in the single, pile and packed "
        "layouts (robot=gripper), side by side with their cost ratio",
    )
    parser.add_argument("--num-objects", type=int, default=5, help="objects per pile or packed scene (--clutter)")
    parser.add_argument(
        "--phases",
        choices=["single", "pile", "packed"],
        default=None,
        help="only where whole episodes' physics goes in this layout: steps and CPU per phase of reset and grasp",
    )
    parser.add_argument("--measure", default=None, help=argparse.SUPPRESS)  # robot:kind, in a child process
    parser.add_argument("--count", type=int, default=0, help=argparse.SUPPRESS)
    parser.add_argument("--layout", default="single", help=argparse.SUPPRESS)
    args = parser.parse_args()
    require_at_least(1, trials=args.trials, image_size=args.image_size, num_objects=args.num_objects)
    require_at_least(
        0, memory_episodes=args.memory_episodes, random_trials=args.random_trials, warmup_episodes=args.warmup_episodes
    )

    if args.measure:
        robot, kind = args.measure.split(":")
        print(
            json.dumps(
                time_trials(
                    robot,
                    kind,
                    args.count,
                    args.image_size,
                    args.seed,
                    args.layout,
                    args.num_objects if args.layout != "single" else 1,
                )
            )
        )
        return
    if args.phases:
        print_phases(args.phases, args.num_objects, args.trials, args.image_size, args.seed)
        return
    if args.clutter:
        clutter_vs_single(args.trials, args.image_size, args.seed, args.num_objects)
        return

    print(
        f"GraspTuple-v0 benchmark, one process per measurement, {args.image_size} x {args.image_size}, "
        f"{args.trials} trials each, grasp_env from {Path(grasp_env.__file__).parent}"
    )
    print(HEADER)
    for robot in ("gripper", "ur10"):
        for kind in ("episode", "on_object", "uniform"):
            if args.baseline is not None and kind == "uniform":
                continue
            new = measure_in_process(None, robot, kind, args.trials, args.image_size, args.seed)
            print_row("this", robot, kind, new)
            if args.baseline is not None:
                old = measure_in_process(args.baseline, robot, kind, args.trials, args.image_size, args.seed)
                print_row("baseline", robot, kind, old)
                print(
                    f"{'':9s} {robot:8s} {kind:10s} speed-up {new['per_cpu_s'] / old['per_cpu_s']:.2f}x per CPU "
                    f"second, {new['per_wall_s'] / old['per_wall_s']:.2f}x per wall second"
                )
    print(LEGEND)
    if args.baseline is not None:
        print(f"baseline: the grasp_env in {args.baseline}")
    if args.skip_extras:
        return

    if args.memory_episodes:
        before, after = memory_growth(args.memory_episodes, args.seed, args.warmup_episodes)
        print(
            f"memory: RSS {before:.1f} MB after a warm-up of {args.warmup_episodes} episodes, {after:.1f} MB after "
            f"{args.memory_episodes} more episodes: growth {after - before:+.1f} MB"
        )
    if args.random_trials:
        print(f"success of uniformly random actions ({args.random_trials} trials per object, robot=gripper):")
        for name, rate in random_success_per_object(args.random_trials, args.seed).items():
            print(f"  {name:18s} {rate:.3f}")


if __name__ == "__main__":
    run_script(main)
