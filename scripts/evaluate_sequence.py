"""Learning gain beside forgetting of task sequences continued from one network (thin over learners.continual.scores).

    python scripts/evaluate_sequence.py --before runs/best/train/joint/checkpoint.pt \\
        --runs ewc=runs/hard/ewc naive=runs/hard/naive replay=runs/hard/replay joint=runs/hard/joint \\
        --objects all gen_hard_017 gen_hard_043 --scenes 50 --seed 1 --symmetries --min-distance 3 --min-angle 30 \\
        --out runs/hard/scores.json

Scores the --before network and each run's checkpoint after each of its tasks on the same held-out scenes of every
object (top-k, closed loop), and prints per run the learning gain (what a task added to its own objects), the
forgetting (the drop of the objects learned earlier from their best) and the final mean, at success@1 and
success@k, then each run's success@k matrix; --out writes everything as JSON.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from grasp_env.cli import checking_input, run_script
from learners.cli import add_heldout_arguments, require_heldout_arguments


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--before", type=Path, required=True, help="the network the sequences start from")
    parser.add_argument(
        "--runs",
        nargs="+",
        required=True,
        metavar="LABEL=FOLDER",
        help="training-run folders (scripts/train.py output), each with a label",
    )
    parser.add_argument("--objects", nargs="+", required=True, help="the objects scored (names, sets, families)")
    add_heldout_arguments(parser)
    parser.add_argument("--workers", type=int, default=2, help="env workers (0: in this process)")
    parser.add_argument("--out", type=Path, help="write the matrices, score tables and metrics as JSON")
    args = parser.parse_args()
    require_heldout_arguments(args)

    import torch

    import learners.continual.scores as ce
    import learners.evaluation.closed_loop as ev
    from grasp_env.objects import expand_sets
    from learners.model.checkpoint import load_model

    torch.set_num_threads(args.threads)
    with checking_input():
        runs = {}
        for entry in args.runs:
            label, sep, folder = entry.partition("=")
            if not sep or not label or not folder:
                raise ValueError(f"--runs: expected LABEL=FOLDER, got {entry!r}")
            runs[label] = folder
        options = ev.proposal_options(args.symmetries, args.min_distance, args.min_angle)
        image_size = load_model(args.before).config.image_size[0]
        objects = expand_sets(args.objects)
        results = ce.score_runs(
            args.before,
            runs,
            objects,
            args.scenes,
            args.seed,
            {"robot": args.robot, "image_size": image_size},
            args.proposals,
            options,
            args.workers,
        )
    print(f"from {args.before}: {args.scenes} held-out scenes per object, seed {args.seed}, top-{args.proposals}")
    print("\n".join(ce.summary_table(results)))
    for label in runs:
        print(f"\n{label}: success@{args.proposals} after each task")
        print("\n".join(ce.matrix_table(results, label, args.proposals)))
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps({"args": {k: str(v) for k, v in vars(args).items()}, **results}, indent=1))
    return 0


if __name__ == "__main__":
    run_script(main)
