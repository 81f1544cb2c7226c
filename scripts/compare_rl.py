"""Compare, at equal budgets of grasp trials, the supervised Grasping-Features pipeline, SB3 agents (PPO, SAC, PPO
on the Grasping Features) and the random policy, on held-out scenes of the 6 simple objects
(learners.comparison.run_comparison). Writes runs/<name>/: results.json, table.md, learning_curves.png, report.md.

    python scripts/compare_rl.py                                   # budgets 1000 3000 11000 (about an hour on 2 cores)
    python scripts/compare_rl.py --name rl_small --budgets 300 1000 --curve-points 600 --eval-scenes 10
    python scripts/compare_rl.py --gf-checkpoint runs/x/checkpoint.pt   # reuse a GraspNet for PPO+GF
    python scripts/compare_rl.py --rebuild-report runs/rl_comparison

Run it in the background: nohup python scripts/compare_rl.py > runs/rl_comparison.log 2>&1 &
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import fields
from pathlib import Path

from learners import comparison


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    defaults = comparison.ComparisonConfig()
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--name", default=defaults.name)
    parser.add_argument("--output-root", default=defaults.output_root)
    parser.add_argument("--objects", nargs="+", default=defaults.objects)
    parser.add_argument("--budgets", type=int, nargs="+", default=defaults.budgets, help="total trials")
    parser.add_argument("--curve-points", type=int, nargs="*", default=defaults.curve_points)
    parser.add_argument("--agents", nargs="+", default=defaults.agents, choices=list(comparison.COMPARISON_AGENTS))
    parser.add_argument("--rl-image-size", type=int, default=defaults.rl_image_size)
    parser.add_argument("--eval-scenes", type=int, default=defaults.eval_scenes, help="held-out scenes per object")
    parser.add_argument("--eval-seed", type=int, default=defaults.eval_seed)
    parser.add_argument("--eval-workers", type=int, default=defaults.eval_workers)
    parser.add_argument("--seed", type=int, default=defaults.seed)
    parser.add_argument("--supervised-epochs", type=int, default=defaults.supervised_epochs)
    parser.add_argument("--gf-trials-per-object", type=int, default=defaults.gf_trials_per_object)
    parser.add_argument("--gf-checkpoint", help="a GraspNet checkpoint trained on other objects, for PPO+GF")
    parser.add_argument("--agent-kwargs", type=json.loads, default={},
                        help='JSON per agent, merged into the defaults, e.g. \'{"SAC": {"batch_size": 32}}\'')
    parser.add_argument("--rebuild-report", type=Path, metavar="RUN_DIR", help="redraw a finished run's report")
    return parser.parse_args(argv)


def config_from_args(args: argparse.Namespace) -> comparison.ComparisonConfig:
    """The comparison's config: the options given, ``--agent-kwargs`` merged per agent into the defaults."""
    names = {f.name for f in fields(comparison.ComparisonConfig)}
    values = {k: v for k, v in vars(args).items() if k in names}
    defaults = comparison.ComparisonConfig().agent_kwargs
    values["agent_kwargs"] = {agent: {**defaults.get(agent, {}), **args.agent_kwargs.get(agent, {})}
                              for agent in set(defaults) | set(args.agent_kwargs)}
    return comparison.ComparisonConfig(**values)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    if args.rebuild_report:
        print(comparison.rebuild_comparison_report(args.rebuild_report))
        return 0
    config = config_from_args(args)

    from grasp_env.collect import collect

    results = comparison.run_comparison(config, collect, log=lambda message: print(message, flush=True))
    print(comparison.comparison_table(results))
    print(f"report: {config.run_dir / 'report.md'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
