"""Teach a trained GraspNet checkpoint new objects, from the checkpoint alone (thin over learners.training.teach.teach).

    python scripts/teach.py --checkpoint runs/quick/train/strategy_B/checkpoint.pt --objects my_mug.obj \\
        --output-dir runs/teach/my_mug
    python scripts/teach.py --checkpoint ckpt.pt --objects gen_eval_000 gen_eval_001 --trials 300 --scenes 20 \\
        --output-dir runs/teach/gen

Collects --trials quasi-random trials of each new object (a .obj/.urdf path, a generated or built-in name),
continues from the checkpoint with the chosen continual method (--strategy; default: experience replay of the
checkpoint's training scenes with online EWC, learners.continual.strategies.CHOSEN_STRATEGY) in the checkpoint's own
training and data settings (--epochs and --set override them, e.g. --set continual.buffer_size=500), and evaluates
the new objects and the checkpoint's own objects on the same held-out scenes before and after. Prints (and writes to
<output-dir>/teach.md, scores.json) success@1 and success@k per object with 95% Wilson intervals; the new checkpoint
is <output-dir>/checkpoint.pt. An interrupted run is resumed by the same command; an output folder holding anything
else is refused unless --overwrite.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from grasp_env.cli import checking_input, require_at_least, run_script
from learners.cli import add_proposal_arguments, add_threads_argument


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--checkpoint", type=Path, required=True, help="the GraspNet checkpoint to teach")
    parser.add_argument(
        "--objects",
        nargs="+",
        required=True,
        help="the new objects: .obj/.urdf paths, generated names (gen_eval_003) or families, built-in names",
    )
    parser.add_argument("--trials", type=int, default=300, help="quasi-random trials collected per new object")
    parser.add_argument("--output-dir", type=Path, required=True, help="where the data, checkpoint and scores go")
    parser.add_argument("--overwrite", action="store_true", help="replace what an earlier run wrote to --output-dir")
    parser.add_argument("--trials-per-scene", type=int, default=10)
    parser.add_argument("--seed", type=int, default=0, help="collection seed")
    parser.add_argument("--scenes", type=int, default=20, help="held-out scenes per object, new and old")
    parser.add_argument("--proposals", type=int, default=4, help="k: proposals tried per held-out scene")
    parser.add_argument("--eval-seed", type=int, default=1, help="evaluation seed (held-out scenes)")
    parser.add_argument("--robot", choices=["gripper", "ur10"], help="default: the checkpoint's training data's")
    parser.add_argument(
        "--randomization",
        metavar="FILE|default",
        help="domain randomization of the env: 'default' or a YAML file (docs/guides/sim-to-real.md); none: nominal",
    )
    parser.add_argument(
        "--old-objects",
        nargs="+",
        help="the old objects to evaluate (default: the checkpoint's; needed only for user objects "
        "whose files its training stores no longer lead to)",
    )
    parser.add_argument(
        "--epochs", type=int, help="epochs of the new task (default: the checkpoint's last continual task's)"
    )
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a training setting (learners.training.sequence_config.SequenceConfig), "
        "e.g. --set train.lr=0.0005",
    )
    parser.add_argument(
        "--strategy",
        metavar="NAME|checkpoint",
        help="the continual method (learners.continual.strategies.STRATEGIES; default: the chosen one, "
        "CHOSEN_STRATEGY); 'checkpoint': the checkpoint's own (its online EWC)",
    )
    parser.add_argument("--workers", type=int, default=2, help="env workers (0: in this process)")
    add_threads_argument(parser)
    parser.add_argument("--no-progress", action="store_true")
    add_proposal_arguments(parser)
    args = parser.parse_args()

    import torch

    from grasp_env.collection.collector import collect
    from grasp_env.sim.randomization import randomization_argument
    from learners.continual.strategies import teaching_strategy
    from learners.training.teach import TeachSpec, teach

    require_at_least(1, threads=args.threads)
    torch.set_num_threads(args.threads)
    with checking_input():
        spec = TeachSpec(
            checkpoint=str(args.checkpoint),
            objects=tuple(args.objects),
            output_dir=str(args.output_dir),
            trials=args.trials,
            trials_per_scene=args.trials_per_scene,
            seed=args.seed,
            scenes=args.scenes,
            proposals=args.proposals,
            eval_seed=args.eval_seed,
            robot=args.robot,
            old_objects=tuple(args.old_objects) if args.old_objects else None,
            epochs=args.epochs,
            overrides=tuple(args.set),
            symmetries=args.symmetries,
            min_distance_px=args.min_distance,
            min_angle_deg=args.min_angle,
            workers=args.workers,
            randomization=randomization_argument(args.randomization),
            continual=teaching_strategy(args.strategy),
        )
    try:
        result = teach(spec, collect, overwrite=args.overwrite, progress=not args.no_progress)
    except KeyboardInterrupt:
        print(
            f"\ninterrupted: the trials collected so far are kept in {args.output_dir}; rerun the same command to "
            "resume",
            file=sys.stderr,
        )
        return 130
    print(result.table)
    for note in result.notes:
        print(f"- {note}")
    print(f"checkpoint: {result.checkpoint}")
    return 0


if __name__ == "__main__":
    run_script(main)
