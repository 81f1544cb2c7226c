"""Collect a grasp dataset with the paper's quasi-random policy (thin over grasp_env.collection.collector.collect).

    python scripts/collect.py --objects bar --trials 1000 --trials-per-scene 10 --workers 2 --seed 0 \\
        --out runs/data/bar.h5
    python scripts/collect.py --objects simple --trials 1000 --workers 2 --min-positives 50 --out runs/data/simple.h5
    python scripts/collect.py --objects all --trials 1000 --workers 64 --backend ray --address auto \\
        --out runs/data/all.h5                 # on a Ray cluster (README: "Collecting on many machines")
    python scripts/collect.py --objects all --trials 200 --box-method selective_search --out runs/data/all_ss.h5
    python scripts/collect.py --objects all --layout pile --num-objects 5 --trials 1000 --out runs/data/pile.h5

Rerunning the same command resumes an interrupted collection; other arguments on an existing file are refused.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

from grasp_env.cli import DISK_FULL_ERRNOS, add_pool_arguments, checking_input, os_error_message, run_script
from grasp_env.collection.collector import (
    BALANCE_THRESHOLD,
    CollectionSpec,
    clutter_quasi_random,
    collect,
    format_collection_summary,
)
from grasp_env.collection.policies import BOX_METHODS, QuasiRandomPolicy
from grasp_env.errors import UserError
from grasp_env.objects import resolve_objects
from grasp_env.sim.randomization import randomization_argument
from grasp_env.store import DatasetError, GraspDataset


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument(
        "--objects",
        nargs="+",
        required=True,
        help="object names, set names (simple, complex, all), generated families (generated, "
        "generated:train, generated:hard, ...) or .urdf/.obj paths",
    )
    parser.add_argument("--trials", type=int, required=True, help="grasp trials per object")
    parser.add_argument("--trials-per-scene", type=int, default=10)
    add_pool_arguments(parser, workers=1)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, required=True, help="the HDF5 file to write (or resume)")
    parser.add_argument("--robot", default="gripper", choices=["gripper", "ur10"])
    parser.add_argument("--image-size", type=int, default=128)
    parser.add_argument(
        "--min-positives",
        type=int,
        default=0,
        help="collect extra scenes for an object whose success ratio is below the balance "
        "threshold until it has this many successes (0: off)",
    )
    parser.add_argument("--balance-threshold", type=float, default=BALANCE_THRESHOLD)
    parser.add_argument("--max-extra-scenes", type=int, default=None, help="per object (default 10x its base scenes)")
    parser.add_argument(
        "--box-method",
        default="segmentation",
        choices=BOX_METHODS,
        help="the quasi-random policy's box: the segmented object's, or the paper's selective search",
    )
    parser.add_argument(
        "--layout",
        default="single",
        choices=["single", "pile", "packed"],
        help="single: one object per scene, the objects cycling; pile / packed: --num-objects drawn "
        "from --objects in every scene, the quasi-random box around one segmented object",
    )
    parser.add_argument("--num-objects", type=int, default=None, help="objects per pile or packed scene (5)")
    parser.add_argument(
        "--randomization",
        metavar="FILE|default",
        help="domain randomization of the env: 'default' or a YAML file (docs/guides/sim-to-real.md); none: nominal",
    )
    parser.add_argument("--no-progress", action="store_true")
    args = parser.parse_args()
    with checking_input():
        spec = CollectionSpec(
            trials_per_object=args.trials,
            trials_per_scene=args.trials_per_scene,
            seed=args.seed,
            robot=args.robot,
            image_size=args.image_size,
            min_positives=args.min_positives,
            balance_threshold=args.balance_threshold,
            max_extra_scenes=args.max_extra_scenes,
            workers=args.workers,
            backend=args.backend,
            address=args.address,
            layout=args.layout,
            num_objects=(args.num_objects if args.num_objects is not None else 1 if args.layout == "single" else 5),
            randomization=randomization_argument(args.randomization),
        )
        resolve_objects(args.objects)
        base = QuasiRandomPolicy() if args.layout == "single" else clutter_quasi_random()
        policy = dataclasses.replace(base, box_method=args.box_method)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    try:
        result = collect(args.out, args.objects, spec, policy=policy, progress=not args.no_progress)
    except KeyboardInterrupt:
        try:
            with GraspDataset(args.out) as ds:
                stored = f"{ds.num_scenes} scenes, {ds.num_trials} trials"
        except DatasetError as err:
            stored = f"unreadable ({err.problem})"
        print(f"\ninterrupted: {args.out} holds {stored}; rerun the same command to resume", file=sys.stderr)
        return 130
    except OSError as err:
        if err.errno not in DISK_FULL_ERRNOS:
            raise
        raise UserError(
            f"{os_error_message(err)}; every scene stored so far is kept: make room and rerun the same "
            "command to resume"
        ) from err
    print(format_collection_summary(result.summary))
    return 0


if __name__ == "__main__":
    run_script(main)
