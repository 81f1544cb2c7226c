"""Closed-loop evaluation of a trained GraspNet checkpoint (or a baseline policy) on held-out scenes.

    python scripts/evaluate.py --checkpoint runs/paper/train/strategy_B/checkpoint.pt --objects all --scenes 50
    python scripts/evaluate.py --policy analytic --objects simple --scenes 20 --image-size 64
    python scripts/evaluate.py --checkpoint ckpt.pt --objects hammer cup --training-data runs/data/<key>/grasps.h5

For each object, ``--scenes`` held-out scenes (seeds from learners.evaluation.closed_loop.heldout_seed, never the
collector's); on each scene the top-k proposals are tried in turn on the identical restored scene. The store files the
checkpoint was trained on (from its history) and any --training-data are checked: a held-out scene sharing a seed or a
pose with them is an error. Prints the per-object success@1..k with Wilson intervals; --out writes them as JSON.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from grasp_env.cli import add_pool_arguments, checking_input, run_script
from learners.cli import add_heldout_arguments, require_heldout_arguments


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    what = parser.add_mutually_exclusive_group(required=True)
    what.add_argument("--checkpoint", type=Path, help="a GraspNet checkpoint (learners.training.train)")
    what.add_argument("--policy", choices=["quasi_random", "analytic"], help="a grasp_env.collection.policies baseline")
    parser.add_argument(
        "--objects",
        nargs="+",
        default=["all"],
        help="object names, sets (simple, complex, all), generated families (generated, generated:hard, ...) or paths",
    )
    add_heldout_arguments(parser, seed_help="evaluation seed (held-out scenes, random policies)")
    add_pool_arguments(parser)
    parser.add_argument("--image-size", type=int, default=64, help="for --policy (a checkpoint has its own)")
    parser.add_argument(
        "--training-data", nargs="*", type=Path, default=[], help="store files to check disjointness against"
    )
    parser.add_argument(
        "--randomization",
        metavar="FILE|default",
        help="domain randomization of the env: 'default' or a YAML file (docs/guides/sim-to-real.md); none: nominal",
    )
    parser.add_argument("--out", type=Path, help="write the scores and every scene's outcome as JSON")
    parser.add_argument("--overwrite", action="store_true", help="replace an existing --out file")
    args = parser.parse_args()
    require_heldout_arguments(args)

    import torch

    import learners.evaluation.closed_loop as ev
    from grasp_env.collection.policies import PrincipalAxisPolicy, QuasiRandomPolicy
    from grasp_env.objects import expand_sets
    from grasp_env.outputs import atomic_write_text, claim_output_file
    from grasp_env.sim.randomization import randomization_argument
    from learners.experiment.markdown import score_table_markdown
    from learners.model.checkpoint import load_checkpoint, load_model, trained_datasets

    if args.out:
        claim_output_file(args.out, args.overwrite)  # before the evaluation, not after it
    torch.set_num_threads(args.threads)
    with checking_input():
        options = ev.proposal_options(args.symmetries, args.min_distance, args.min_angle)
    objects = expand_sets(args.objects)
    training = list(args.training_data)
    if args.checkpoint:
        state = load_checkpoint(args.checkpoint)
        model = load_model(state)
        image_size = model.config.image_size[0]
        training += [Path(p) for p in trained_datasets(state.history) if Path(p).is_file()]
    else:
        image_size = args.image_size
    env_kwargs = {"robot": args.robot, "image_size": image_size}
    with checking_input():
        randomization = randomization_argument(args.randomization)
    if randomization is not None:
        env_kwargs["randomization"] = randomization
    scenes = ev.make_heldout_scenes(objects, args.scenes, args.seed, env_kwargs)
    with checking_input():  # a held-out scene that is also a training scene
        checked = ev.check_heldout_against_training(scenes, sorted(set(training))) if training else None
    with ev.TrialRunner(
        {**env_kwargs, "objects": objects}, args.workers, backend=args.backend, address=args.address
    ) as runner:
        if args.checkpoint:
            outcomes = ev.evaluate_network(runner, model, scenes, args.proposals, **options)
        else:
            policy, draws = (
                (QuasiRandomPolicy(), args.proposals) if args.policy == "quasi_random" else (PrincipalAxisPolicy(), 1)
            )
            outcomes = runner.run(scenes, ev.policy_actions(policy, scenes, draws, args.seed), args.proposals)
        retried = [r.to_dict() for r in runner.retries]
    table = ev.per_object_scores(outcomes, args.proposals)  # rows: the objects' keys, in the order given
    print(
        f"{args.checkpoint or args.policy}: {args.scenes} held-out scenes per object, seed {args.seed}, "
        f"top-{args.proposals}, robot {args.robot}; "
        + (f"disjoint from {checked['training_scenes']} training scenes" if checked else "no training data checked")
    )
    print("\n".join(score_table_markdown(table, args.proposals)))
    for row in retried:
        print(f"retried: {row['item']}: {row['reason']}")
    if args.out:
        atomic_write_text(
            args.out,
            json.dumps(
                {
                    "args": {k: str(v) for k, v in vars(args).items()},
                    "scores": table,
                    "disjoint": checked,
                    "outcomes": [o.to_dict() for o in outcomes],
                    "retried": retried,
                },
                indent=1,
            ),
        )
    return 0


if __name__ == "__main__":
    run_script(main)
