"""Compare, at equal budgets of grasp trials, the supervised Grasping-Features pipeline, SB3 agents (PPO, SAC, PPO
on the Grasping Features) and the random policy, on held-out scenes of the 6 simple objects
(learners.rl.comparison.run_comparison). Writes runs/<name>/: results.json, table.md, learning_curves.png, report.md.

    python scripts/compare_rl.py                                   # budgets 1000 3000 11000 (about an hour on 2 cores)
    python scripts/compare_rl.py --name rl_small --budgets 300 1000 --curve-points 600 --eval-scenes 10
    python scripts/compare_rl.py --gf-checkpoint runs/x/checkpoint.pt   # reuse a GraspNet for PPO+GF
    python scripts/compare_rl.py --config my_comparison.yaml --set eval_scenes=10   # any ComparisonConfig key
    python scripts/compare_rl.py --rebuild-report runs/rl_comparison

The options override the --config file (default: learners.rl.comparison.ComparisonConfig's defaults), then --set.
Run it in the background: nohup python scripts/compare_rl.py > runs/rl_comparison.log 2>&1 &
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from grasp_env.cli import run_script
from grasp_env.config import flag_overrides, load_config
from learners.rl import comparison

#: Options that set the ComparisonConfig field of the same name.
FIELD_OPTIONS = (
    "name",
    "output_root",
    "objects",
    "budgets",
    "curve_points",
    "agents",
    "rl_image_size",
    "eval_scenes",
    "eval_seed",
    "eval_workers",
    "seed",
    "supervised_epochs",
    "gf_trials_per_object",
    "gf_checkpoint",
)


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--config", type=Path, help="a YAML mapping of ComparisonConfig keys")
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a config entry (YAML value), e.g. --set eval_workers=0",
    )
    parser.add_argument("--name")
    parser.add_argument("--output-root")
    parser.add_argument("--objects", nargs="+")
    parser.add_argument("--budgets", type=int, nargs="+", help="total trials")
    parser.add_argument("--curve-points", type=int, nargs="*")
    parser.add_argument("--agents", nargs="+", choices=list(comparison.COMPARISON_AGENTS))
    parser.add_argument("--rl-image-size", type=int)
    parser.add_argument("--eval-scenes", type=int, help="held-out scenes per object")
    parser.add_argument("--eval-seed", type=int)
    parser.add_argument("--eval-workers", type=int)
    parser.add_argument("--seed", type=int)
    parser.add_argument("--supervised-epochs", type=int)
    parser.add_argument("--gf-trials-per-object", type=int)
    parser.add_argument("--gf-checkpoint", help="a GraspNet checkpoint trained on other objects, for PPO+GF")
    parser.add_argument(
        "--agent-kwargs",
        type=json.loads,
        default={},
        help='JSON per agent, merged into the defaults, e.g. \'{"SAC": {"batch_size": 32}}\'',
    )
    parser.add_argument("--rebuild-report", type=Path, metavar="RUN_DIR", help="redraw a finished run's report")
    return parser.parse_args(argv)


def config_from_args(args: argparse.Namespace) -> comparison.ComparisonConfig:
    """The comparison's config: the file, the options given (``--agent-kwargs`` merged per agent into the
    config's agent settings), then ``--set``."""
    overrides: list = flag_overrides(args, FIELD_OPTIONS)
    overrides += [
        (f"agent_kwargs.{agent}.{key}", value)
        for agent, kwargs in args.agent_kwargs.items()
        for key, value in kwargs.items()
    ]
    return load_config(comparison.ComparisonConfig, args.config, overrides + args.set)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    if args.rebuild_report:
        print(comparison.rebuild_comparison_report(args.rebuild_report))
        return 0
    config = config_from_args(args)

    from grasp_env.collection.collector import collect

    results = comparison.run_comparison(config, collect, log=lambda message: print(message, flush=True))
    print(comparison.comparison_table(results))
    print(f"report: {config.run_dir / 'report.md'}")
    return 0


if __name__ == "__main__":
    run_script(main)
