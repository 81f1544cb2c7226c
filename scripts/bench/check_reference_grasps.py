"""Success rates of every built-in object's reference grasps over many random poses, in both robot modes.

Targets: known-good grasps succeed on at least 95% of poses, known-bad on at most 5%.

    python scripts/bench/check_reference_grasps.py --poses 40 [--objects hammer cup] [--robots gripper ur10]
"""

from __future__ import annotations

import argparse
from collections import Counter

from grasp_env.cli import require_at_least, run_script
from grasp_env.envs.grasp_tuple import GraspTupleEnv
from grasp_env.envs.reference_grasps import try_reference_grasps
from grasp_env.objects import OBJECT_SETS


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--poses", type=int, default=40)
    parser.add_argument("--objects", nargs="*", default=list(OBJECT_SETS["all"]))
    parser.add_argument("--robots", nargs="*", default=["gripper", "ur10"])
    parser.add_argument("--seed", type=int, default=5000)
    args = parser.parse_args()
    require_at_least(1, poses=args.poses)
    worst_good, worst_bad = 1.0, 0.0
    print(f"{'object':17s} {'robot':8s} {'expect':7s} {'rate':>6s}  reasons  (grasp)")
    for name in args.objects:
        for robot in args.robots:
            env = GraspTupleEnv(objects=name, robot=robot)
            for r in try_reference_grasps(env, args.poses, args.seed):
                kind = "good" if r.grasp.expect_success else "bad"
                if r.grasp.expect_success:
                    worst_good = min(worst_good, r.success_rate)
                else:
                    worst_bad = max(worst_bad, r.success_rate)
                print(
                    f"{name:17s} {robot:8s} {kind:7s} {r.success_rate:6.3f}  "
                    f"{dict(Counter(r.reasons))}  ({r.grasp.note})"
                )
            env.close()
    print(
        f"worst known-good success rate: {worst_good:.3f} (target >= 0.95); "
        f"worst known-bad success rate: {worst_bad:.3f} (target <= 0.05); {args.poses} poses each"
    )


if __name__ == "__main__":
    run_script(main)
