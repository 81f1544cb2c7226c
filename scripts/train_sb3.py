"""Train a Stable-Baselines3 agent on GraspTuple-v0 within a budget of grasp trials (learners.rl.agents.train_agent).

    python scripts/train_sb3.py --algo PPO --objects simple --budget 11000
    python scripts/train_sb3.py --algo SAC --budget 3000 --eval-at 1000 3000
    python scripts/train_sb3.py --algo PPO --features grasping --checkpoint runs/train/x/checkpoint.pt
    python scripts/train_sb3.py --list-algorithms

Writes to --output (default runs/sb3/<algo>): config.json, logs/ (progress.csv; TensorBoard when installed),
evaluations.csv (success@1..4 on held-out scenes at each --eval-at budget), checkpoints/, model.zip, result.json.
"""

from __future__ import annotations

import argparse
import json
from typing import Any

import learners.rl as rl
from grasp_env.cli import checking_input, run_script
from grasp_env.errors import UserError
from grasp_env.validate import message

#: For the help: the replay buffer of this script's default (the budget), and SB3's own default (what an off-policy
#: agent gets in plain SB3: 10^6 transitions, observations stored twice).
DEFAULT_BUFFER_MIB = rl.env_replay_buffer_bytes(11000, 64) / 2**20
SB3_DEFAULT_BUFFER_GIB = {
    size: rl.env_replay_buffer_bytes(10**6, size, optimize_memory_usage=False) / 2**30 for size in (64, 128)
}


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--algo", default="PPO", help=f"one of {rl.available_algorithms()} (those with a CnnPolicy)")
    parser.add_argument("--list-algorithms", action="store_true", help="print the available algorithms and exit")
    parser.add_argument("--objects", nargs="+", default=["simple"], help="object names or sets (simple, complex, all)")
    parser.add_argument("--budget", type=int, default=11000, help="grasp trials the agent may spend")
    parser.add_argument("--image-size", type=int, help="default: 64 (NatureCNN) or the checkpoint's (grasping)")
    parser.add_argument("--robot", default="gripper", choices=["gripper", "ur10"])
    parser.add_argument("--features", default="nature", choices=rl.FEATURES)
    parser.add_argument("--checkpoint", help="GraspNet checkpoint for --features grasping")
    parser.add_argument("--fine-tune", action="store_true", help="train the Grasping-Features CNN too")
    parser.add_argument("--n-envs", type=int, default=2)
    parser.add_argument("--vec-env", default="subproc", choices=sorted(rl.VEC_ENVS))
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--buffer-size",
        type=int,
        help="replay buffer transitions of an off-policy agent (SAC, TD3, DDPG, TQC); default and "
        f"recommended: the whole budget (11000 trials at 64 px: {DEFAULT_BUFFER_MIB:.0f} MiB). SB3's own default, "
        f"10^6, takes {SB3_DEFAULT_BUFFER_GIB[64]:.1f} GiB at 64 px and "
        f"{SB3_DEFAULT_BUFFER_GIB[128]:.0f} GiB at 128 px; a buffer above the memory "
        "available is refused",
    )
    parser.add_argument("--eval-at", type=int, nargs="+", help="budgets to evaluate at (default: the budget)")
    parser.add_argument("--eval-scenes", type=int, default=20, help="held-out scenes per object")
    parser.add_argument("--eval-seed", type=int, default=0)
    parser.add_argument("--eval-workers", type=int, default=0)
    parser.add_argument("--checkpoint-every", type=int, help="save every this many trials")
    parser.add_argument("--num-threads", type=int, default=1, help="torch threads of the learner")
    parser.add_argument(
        "--algo-kwargs",
        default="{}",
        help="a JSON object of the algorithm's arguments, e.g. '{\"learning_rate\": 1e-4}'",
    )
    parser.add_argument("--output", help="output directory (default runs/sb3/<algo>)")
    parser.add_argument(
        "--overwrite",
        action="store_true",
        help="replace a trained agent in --output (without it, such a folder is refused at once)",
    )
    parser.add_argument("--no-tensorboard", action="store_true")
    parser.add_argument("--verbose", type=int, default=0)
    return parser.parse_args(argv)


def json_object(option: str, text: str) -> dict[str, Any]:
    """The JSON object ``text`` given to ``option``; a UserError naming the option and what is wrong otherwise."""
    expected = "a JSON object such as '{\"learning_rate\": 1e-4}'"
    try:
        value = json.loads(text)
    except json.JSONDecodeError as err:
        raise UserError(message(option, expected, text) + f" ({err.msg} at character {err.pos + 1})") from None
    if not isinstance(value, dict):
        raise UserError(message(option, expected, text))
    return value


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    if args.list_algorithms:
        print(" ".join(rl.available_algorithms()))
        return 0
    objects = args.objects[0] if len(args.objects) == 1 else args.objects
    algo_kwargs = json_object("--algo-kwargs", args.algo_kwargs)
    with checking_input():
        config = rl.RLConfig(
            algo=args.algo,
            objects=objects,
            budget=args.budget,
            image_size=args.image_size,
            robot=args.robot,
            features=args.features,
            checkpoint=args.checkpoint,
            fine_tune=args.fine_tune,
            n_envs=args.n_envs,
            vec_env=args.vec_env,
            seed=args.seed,
            buffer_size=args.buffer_size,
            eval_at=args.eval_at,
            eval_scenes=args.eval_scenes,
            eval_seed=args.eval_seed,
            eval_workers=args.eval_workers,
            checkpoint_every=args.checkpoint_every,
            num_threads=args.num_threads,
            algo_kwargs=algo_kwargs,
            output_dir=args.output or f"runs/sb3/{args.algo.lower()}",
            tensorboard=not args.no_tensorboard,
            verbose=args.verbose,
        )
    result = rl.train_agent(config, overwrite=args.overwrite)
    print(
        f"{config.algo}: {result.trials} trials in {result.seconds:.0f} s ({result.steps_per_s:.1f} env steps/s, "
        f"updates included, evaluations excluded)"
    )
    if result.replay_buffer_bytes is not None:
        print(f"replay buffer: {result.replay_buffer_bytes / 2**20:.1f} MiB")
    for record in result.evaluations:
        scores = " ".join(f"{k}={v:.3f}" for k, v in record.items() if k.startswith("success@"))
        print(f"budget {record['budget']:>6} (trials {record['trials']:>6}): {scores}")
    print(f"model: {result.model_path}")
    return 0


if __name__ == "__main__":
    run_script(main)
