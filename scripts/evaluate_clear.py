"""The clearing benchmark (VGN's clutter removal) in GraspClear-v0: R rounds of K objects per layout and method.

    python scripts/evaluate_clear.py --rounds 100 --seed 1                       # analytic and quasi-random
    python scripts/evaluate_clear.py --rounds 100 --seeds 1 2 3 4 5 --objects generated:eval:40  # the field's
        # figures: mean +- std across 5 evaluation seeds beside the pooled interval, on the held-out objects
    python scripts/evaluate_clear.py --rounds 100 --objects generated --out runs/clear/generated.json
    python scripts/evaluate_clear.py --checkpoint runs/paper/train/strategy_B/checkpoint.pt --threshold 0.5
    python scripts/evaluate_clear.py --checkpoint CKPT --threshold 0 --symmetries --methods \\
        --pictures runs/clear/pictures        # a best-preset network; round 0 of each layout drawn step by step
    python scripts/evaluate_clear.py --checkpoint CKPT --threshold 0 --symmetries --avoid-failed 3 30 \\
        --analytic-avoid-failed 10 90                              # neither repeats a failed grasp

Each round places ``--num-objects`` objects drawn from ``--objects`` (``pile`` or ``packed``) on a held-out scene
seed (grasp_env.collection.clearing.round_seeds: never the collector's) and lets the method grasp until the table is
clear, two grasps in a row fail, or it declines (the analytic and quasi-random policies decline when they see no object;
a network when its best confidence is below ``--threshold``). Prints the grasp success rate GSR = successes /
grasps and the declutter rate DR = objects cleared / objects placed, pooled over the rounds, with 95% Wilson
intervals; with ``--seeds`` also the mean +- std across the seeds (the field's figures: VGN and GIGA report 5 seeds).
Every result records its protocol (grasp_env.collection.clearing.ClearingProtocol: vgn-pile, vgn-packed, with
``--scene-out-of-view lost`` vgn-pile-keep: a pile kept as it falls, objects out of view counted as lost), printed
before the table. ``--out`` writes them and every round as JSON. The baselines
(learners.evaluation.clearing.baseline_policies): the analytic grasp (principal axis of each segmented object, the
highest first) and the quasi-random policy on the box of one segmented object drawn uniformly; objects are the connected
components of the height map, for the analytic grasp split where the surface jumps by more than 1 cm. With
``--avoid-failed PX DEG`` the network (``--analytic-avoid-failed PX DEG``: the analytic grasp) never tries again a grasp
that failed since the last success, nor one closer than PX pixels to it and turned by less than DEG degrees
(grasp_env.collection.policies.FailedGraspAvoidance): it takes its best other grasp; left out, a deterministic
policy may repeat a failure on a scene the failure left unchanged. How the settings in the examples were chosen:
docs/design/clearing.md.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from grasp_env.cli import add_pool_arguments, checking_input, require_at_least, run_script
from grasp_env.errors import UserError
from grasp_env.sim.randomization import randomization_argument
from grasp_env.validate import check_float
from learners.cli import add_symmetries_argument

METHODS = ("analytic", "quasi_random")


def clearing_env_kwargs(args: argparse.Namespace, image_size: int) -> dict[str, object]:
    """GraspClear-v0's arguments (all but the layout) for a method of images of ``image_size``."""
    kwargs = {
        "objects": args.objects,
        "robot": args.robot,
        "image_size": image_size,
        "num_objects": args.num_objects,
        "scene_out_of_view": args.scene_out_of_view,
    }
    if args.randomization is not None:
        kwargs["randomization"] = randomization_argument(args.randomization)
    return kwargs


def evaluation_seeds(args: argparse.Namespace, parser: argparse.ArgumentParser) -> list[int]:
    """``--seeds`` (distinct, >= 0), or ``[--seed]``."""
    seeds = list(args.seeds) if args.seeds else [args.seed]
    require_at_least(0, seeds=min(seeds))
    if len(set(seeds)) < len(seeds):
        parser.error(f"--seeds: expected distinct seeds, got {seeds}")
    return seeds


def print_protocols(args: argparse.Namespace) -> None:
    """The protocol of each layout (grasp_env.collection.clearing.ClearingProtocol), one line each."""
    from grasp_env.collection.clearing import ClearingProtocol

    for layout in args.layouts:
        kwargs = {**clearing_env_kwargs(args, args.image_size), "layout": layout}
        print("protocol " + ClearingProtocol.of(kwargs).describe())


def print_across_seeds(results: dict[str, dict[str, dict]], seeds: int) -> None:
    """The benchmark's rows across seeds (learners.evaluation.clearing.format_seeds_row)."""
    from learners.evaluation.clearing import SEEDS_HEADER, format_seeds_row

    print(f"across {seeds} seeds (std: the sample std of the seeds' rates; the intervals pool every round)")
    print(SEEDS_HEADER)
    for name, layouts in results.items():
        for layout, entry in layouts.items():
            print(format_seeds_row(name, layout, entry))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--methods", nargs="*", default=list(METHODS), choices=METHODS, help="baseline policies")
    parser.add_argument("--checkpoint", type=Path, help="also a GraspNet checkpoint (learners.training.train)")
    parser.add_argument("--threshold", type=float, default=0.5, help="the network declines below this confidence")
    add_symmetries_argument(parser)
    parser.add_argument(
        "--avoid-failed",
        nargs=2,
        type=float,
        metavar=("PX", "DEG"),
        help="the network skips grasps closer than PX pixels to one failed since the last success "
        "and turned by less than DEG degrees (in (0, 90]); chosen: 3 30",
    )
    parser.add_argument(
        "--analytic-avoid-failed",
        nargs=2,
        type=float,
        metavar=("PX", "DEG"),
        help="the same for the analytic grasp (in clutter: another object's grasp); chosen: 10 90",
    )
    parser.add_argument("--layouts", nargs="+", default=["pile", "packed"], choices=["pile", "packed"])
    parser.add_argument("--rounds", type=int, default=100, help="rounds per layout and method")
    parser.add_argument("--num-objects", type=int, default=5, help="objects per round")
    parser.add_argument(
        "--objects",
        nargs="+",
        default=["all"],
        help="object names, sets (simple, complex, all), generated families (generated, ...) or paths",
    )
    parser.add_argument("--seed", type=int, default=1, help="evaluation seed (held-out scenes, random policies)")
    parser.add_argument(
        "--seeds",
        type=int,
        nargs="+",
        help="several evaluation seeds, --rounds each: mean +- std across them beside the pooled figures "
        "(replaces --seed; the field's protocol: 1 2 3 4 5)",
    )
    parser.add_argument(
        "--scene-out-of-view",
        default="redraw",
        choices=["redraw", "lost"],
        help="a drawn scene with an object out of view: drawn again, or kept with the object counted as lost (VGN)",
    )
    add_pool_arguments(parser)
    parser.add_argument("--robot", default="gripper", choices=["gripper", "ur10"])
    parser.add_argument(
        "--randomization",
        metavar="FILE|default",
        help="domain randomization of the env: 'default' or a YAML file (docs/guides/sim-to-real.md); none: nominal",
    )
    parser.add_argument("--image-size", type=int, default=64, help="for the baselines (a checkpoint has its own)")
    parser.add_argument(
        "--training-data",
        nargs="*",
        type=Path,
        default=[],
        help="store files whose scene seeds the rounds must not share",
    )
    parser.add_argument("--out", type=Path, help="write the scores and every round as JSON")
    parser.add_argument("--overwrite", action="store_true", help="replace an existing --out file")
    parser.add_argument(
        "--pictures",
        type=Path,
        help="folder (e.g. runs/clear/pictures) for a PNG per method and layout of one benchmark "
        "round step by step, the chosen grasps drawn",
    )
    parser.add_argument("--picture-round", type=int, default=0, help="which round --pictures draws")
    args = parser.parse_args()
    require_at_least(1, rounds=args.rounds, num_objects=args.num_objects)
    require_at_least(0, workers=args.workers, picture_round=args.picture_round)
    seeds = evaluation_seeds(args, parser)
    if not args.methods and args.checkpoint is None:
        parser.error("nothing to evaluate: give --methods or --checkpoint")
    check_float("--threshold", args.threshold, 0, 1, note="a confidence", error=UserError)

    from grasp_env.outputs import atomic_write_text, check_writable_dir, claim_output_file

    if args.out:
        claim_output_file(args.out, args.overwrite)  # before the benchmark, not after it
    if args.pictures:
        check_writable_dir(args.pictures)

    from grasp_env.collection.policies import FailedGraspAvoidance
    from grasp_env.collection.workers import open_pool
    from learners.evaluation.clearing import (
        BENCHMARK_HEADER,
        ClearingNetworkPolicy,
        baseline_policies,
        check_rounds_held_out,
        draw_round,
        run_seeds_benchmark,
    )

    with checking_input():
        avoid, analytic_avoid = (
            None if value is None else FailedGraspAvoidance.in_degrees(*value)
            for value in (args.avoid_failed, args.analytic_avoid_failed)
        )
    methods: dict[str, tuple[object, dict[str, object]]] = {}
    training = list(args.training_data)
    baselines = baseline_policies(analytic_avoid)
    for name in args.methods:
        methods[name] = (baselines[name], clearing_env_kwargs(args, args.image_size))
    if args.checkpoint is not None:
        from learners.model.checkpoint import load_checkpoint, trained_datasets

        state = load_checkpoint(args.checkpoint)
        size = state.model_config.image_size[0]
        label = f"graspnet@{args.threshold:g}" + ("+tta" if args.symmetries else "")
        methods[label] = (
            ClearingNetworkPolicy(state, args.threshold, args.symmetries, avoid),
            clearing_env_kwargs(args, size),
        )
        training += [Path(p) for p in trained_datasets(state.history) if Path(p).is_file()]
    with checking_input():  # a round's scene seed that is also a training scene's
        for seed in seeds:
            check_rounds_held_out(training, seed, args.layouts, args.rounds)

    print(
        f"clearing benchmark: {args.rounds} rounds of {args.num_objects} objects from {args.objects}, "
        f"seed{'s' if len(seeds) > 1 else ''} {' '.join(map(str, seeds))}, robot {args.robot}, {args.workers} "
        f"{args.backend} workers"
    )
    print_protocols(args)
    print(BENCHMARK_HEADER)
    with open_pool(args.workers, args.backend, args.address, items=args.rounds) as pool:  # rounds run at once
        results = run_seeds_benchmark(pool, methods, args.layouts, args.rounds, seeds, log=print)
        retried = [r.to_dict() for r in pool.retries]
    if len(seeds) > 1:
        print_across_seeds(results, len(seeds))
    for row in retried:
        print(f"retried: {row['item']}: {row['reason']}")
    if args.pictures:
        for name, (policy, env_kwargs) in methods.items():
            for layout in args.layouts:
                played, path = draw_round(
                    policy,
                    {**env_kwargs, "layout": layout},
                    seeds[0],
                    args.picture_round,
                    args.pictures / f"{name}_{layout}_round{args.picture_round}.png",
                )
                print(
                    f"{path}: {layout} round {args.picture_round} of {name}, {played.objects_cleared} of "
                    f"{played.objects_total} cleared in {played.grasps} grasps ({played.end_reason})"
                )
    if args.out:
        atomic_write_text(
            args.out,
            json.dumps(
                {"args": {k: str(v) for k, v in vars(args).items()}, "results": results, "retried": retried}, indent=1
            ),
        )
    return 0


if __name__ == "__main__":
    run_script(main)
