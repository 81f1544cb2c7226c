"""Time the UR-10 kinematics (FK, Jacobian, IK, paths) on one core and print microseconds per call.

Usage: ``python scripts/bench/bench_kinematics.py [--calls N] [--repeats R] [--path-calls P]``. Targets are
random reachable poses (FK of random joint angles) and top-down TCP poses over the env's workspace; each figure
is the best of R rounds; the Cartesian line path is timed over P calls, the joint-space path over 10 P.
``--calls 5 --repeats 1 --path-calls 1`` runs in a second.
"""

from __future__ import annotations

import argparse
import math
import time
from collections.abc import Callable

import numpy as np

from grasp_env.cli import require_at_least, run_script
from grasp_env.sim import kinematics as kin


def per_call_us(function: Callable[[int], object], calls: int, repeats: int = 5) -> float:
    """Best-of-``repeats`` mean time of ``function(i)`` for i in range(calls), in microseconds."""
    best = math.inf
    for _ in range(repeats):
        start = time.perf_counter()
        for i in range(calls):
            function(i)
        best = min(best, (time.perf_counter() - start) / calls)
    return best * 1e6


def top_down(x: float, y: float, z: float, yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    pose = np.eye(4)
    pose[:3, :3] = [[c, s, 0.0], [s, -c, 0.0], [0.0, 0.0, -1.0]]
    pose[:3, 3] = x, y, z
    return pose


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--calls", type=int, default=2000, help="calls per FK, Jacobian and IK figure")
    parser.add_argument("--repeats", type=int, default=5, help="rounds per figure (the best is printed)")
    parser.add_argument(
        "--path-calls",
        type=int,
        default=20,
        help="calls of cartesian_line_path per round (joint_space_path: 10 times as many)",
    )
    args = parser.parse_args()
    require_at_least(1, calls=args.calls, repeats=args.repeats, path_calls=args.path_calls)
    rng = np.random.default_rng(0)
    tool = np.eye(4)
    tool[2, 3] = 0.2
    qs = rng.uniform(-math.pi, math.pi, (args.calls, 6))
    random_targets = [kin.forward_kinematics(q, tool) for q in qs]
    workspace = [
        top_down(
            rng.uniform(0.45, 0.95), rng.uniform(-0.25, 0.25), rng.uniform(0.003, 0.65), rng.uniform(-math.pi, math.pi)
        )
        for _ in range(args.calls)
    ]
    home = kin.home_configuration(top_down(0.7, 0.0, 0.58, 0.0), tool)

    def us(function: Callable[[int], object], calls: int = args.calls) -> float:
        return per_call_us(function, calls, args.repeats)

    print(f"forward_kinematics        {us(lambda i: kin.forward_kinematics(qs[i])):8.1f} us")
    print(f"jacobian                  {us(lambda i: kin.jacobian(qs[i])):8.1f} us")
    print(
        f"IK, random reachable pose {us(lambda i: kin.inverse_kinematics(random_targets[i], qs[i - 1], tool)):8.1f} us"
    )
    print(f"IK, top-down workspace    {us(lambda i: kin.inverse_kinematics(workspace[i], home, tool)):8.1f} us")
    q_pre = kin.inverse_kinematics(top_down(0.8, 0.1, 0.25, 0.5), home, tool)
    dt = 1 / 240
    path = kin.joint_space_path(home, q_pre, dt)
    timing = us(lambda i: kin.joint_space_path(home, q_pre, dt), 10 * args.path_calls)
    print(f"joint_space_path ({len(path)} samples) {timing:8.1f} us")
    top, bottom = top_down(0.8, 0.1, 0.25, 0.5), top_down(0.8, 0.1, 0.02, 0.5)
    line = kin.cartesian_line_path(q_pre, top, bottom, tool, 0.25, dt)
    timing = us(lambda i: kin.cartesian_line_path(q_pre, top, bottom, tool, 0.25, dt), args.path_calls)
    print(f"cartesian_line_path ({len(line)} samples) {timing:8.1f} us ({timing / len(line):.1f} us per sample)")


if __name__ == "__main__":
    run_script(main)
