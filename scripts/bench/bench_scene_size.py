"""How the size of a pile or packed scene costs: ``reset()`` (a new scene drawn, dropped and settled) for each
``--num-objects``, in a fresh env per size, over ``--scenes`` seeds.

For every size it prints the wall and CPU seconds of a reset (median and worst), the drops a scene took (a drop
is drawn again when the settled scene does not lie in the camera's view or an object finds no place), the
resets that failed (no drop accepted), and how much of the camera's view the settled scene spans: the largest
distance of an object's point from the view centre along an image axis, over the view's half side on the table.

    python scripts/bench/bench_scene_size.py                                  # pile, 5 8 10 12 objects
    python scripts/bench/bench_scene_size.py --layout packed --num-objects 5 8 10 12 --scenes 3
"""

from __future__ import annotations

import argparse
import statistics
import time

import gymnasium as gym
import numpy as np

import grasp_env  # noqa: F401  (registers GraspTuple-v0)
from grasp_env.cli import require_at_least, run_script
from grasp_env.conventions import ENV_ID


def measure(layout: str, num_objects: int, scenes: int, objects: str) -> dict[str, float]:
    """Resets of one env (``scenes`` seeds from 0): times, drops, failures and the settled scenes' spread."""
    env = gym.make(ENV_ID, objects=objects, layout=layout, num_objects=num_objects, image_size=64)
    world = env.unwrapped.world
    low, high = world.view_on_table()
    centre, half = 0.5 * (low + high), 0.5 * (high - low)
    walls, cpus, drops, spreads, failed = [], [], [], [], 0
    try:
        for seed in range(scenes):
            wall, cpu = time.perf_counter(), time.process_time()
            try:
                _, info = env.reset(seed=seed)
            except RuntimeError:
                failed += 1
                continue
            finally:
                walls.append(time.perf_counter() - wall)
                cpus.append(time.process_time() - cpu)
            drops.append(info["settle"]["drops"])
            points = np.concatenate(
                [world._vertices(name, body) for name, body in zip(world._active_names(), world.active)]
            )
            spreads.append(float(np.max(np.abs(points[:, :2] - centre) / half)))
    finally:
        env.close()
    return {
        "wall_median": statistics.median(walls),
        "wall_max": max(walls),
        "cpu_median": statistics.median(cpus),
        "drops_median": statistics.median(drops) if drops else float("nan"),
        "drops_max": max(drops, default=0),
        "failed": failed,
        "spread_median": statistics.median(spreads) if spreads else float("nan"),
        "spread_max": max(spreads, default=float("nan")),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--layout", default="pile", choices=["pile", "packed"])
    parser.add_argument("--num-objects", type=int, nargs="+", default=[5, 8, 10, 12])
    parser.add_argument("--scenes", type=int, default=5, help="resets (seeds 0, 1, ...) per size")
    parser.add_argument("--objects", default="all")
    args = parser.parse_args()
    require_at_least(1, scenes=args.scenes, num_objects=min(args.num_objects))
    print(
        f"{args.layout} of {args.objects}, {args.scenes} resets per size (seconds: median / worst; spread: the "
        f"settled scene's reach from the view centre over the view's half side, median / worst)"
    )
    print(f"{'objects':>7s} {'wall s':>13s} {'cpu s':>7s} {'drops':>9s} {'failed':>6s} {'spread':>11s}")
    for count in args.num_objects:
        row = measure(args.layout, count, args.scenes, args.objects)
        print(
            f"{count:7d} {row['wall_median']:6.1f} / {row['wall_max']:4.1f} {row['cpu_median']:7.1f} "
            f"{row['drops_median']:4.0f} / {row['drops_max']:2d} {row['failed']:6d} "
            f"{row['spread_median']:5.2f} / {row['spread_max']:4.2f}",
            flush=True,
        )


if __name__ == "__main__":
    run_script(main)
