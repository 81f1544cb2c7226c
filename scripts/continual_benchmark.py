"""Every continual strategy on a named suite, several training seeds: results.json and report.md.

    python scripts/continual_benchmark.py --suite quick --out runs/benchmark/quick
    python scripts/continual_benchmark.py --suite quick --eval-seed 2 --strategies lwf --set lwf.lambda_distill=10 \\
        --out runs/benchmark/quick_val_lwf10

Suites (learners.continual.benchmark.SUITES): quick (synthetic, a few minutes on 2 cores), paper_a and paper_b
(the paper's orders of the 11 objects), hard (generated hammers continued from the best preset's joint network).
Hyper-parameters come from --config (configs/benchmark/continual.yaml: chosen on evaluation seed 2) and --set.
A folder holding a finished benchmark is refused without --overwrite.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import yaml

from grasp_env.cli import run_script
from grasp_env.errors import UserError
from learners.continual.benchmark import SUITES, BenchmarkConfig, run_benchmark
from learners.continual.strategies import STRATEGIES


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--suite", choices=sorted(SUITES), default="quick")
    parser.add_argument(
        "--strategies",
        nargs="+",
        metavar="NAME",
        help="strategies, or entries of the suite's section in --config (default: every strategy)",
    )
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2], help="training seeds")
    parser.add_argument("--eval-seed", type=int, default=1, help="held-out scenes: 1 reported, 2 validation")
    parser.add_argument("--config", type=Path, default=Path("configs/benchmark/continual.yaml"))
    parser.add_argument("--set", nargs="*", default=[], metavar="STRATEGY.PARAM=VALUE")
    parser.add_argument("--scenes", type=int, help="held-out scenes per object (default: the suite's)")
    parser.add_argument("--workers", type=int, default=2, help="env workers of the closed-loop scoring")
    parser.add_argument(
        "--final-only",
        action="store_true",
        help="score each run's final checkpoint only (hyper-parameter sweeps: no forgetting figures)",
    )
    parser.add_argument("--no-joint", action="store_true", help="skip the joint-training reference")
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--overwrite", action="store_true", help="replace a finished benchmark in --out")
    args = parser.parse_args()
    chosen = yaml.safe_load(args.config.read_text()) if args.config.is_file() else {}
    params = dict((chosen or {}).get(args.suite) or {})
    names = args.strategies or list(STRATEGIES)
    unknown = [name for name in names if name not in STRATEGIES and name not in params]
    if unknown:
        raise UserError(
            f"--strategies {unknown}: expected strategies {sorted(STRATEGIES)} or entries of {args.config}'s "
            f"{args.suite!r} section {sorted(params)}"
        )
    strategies = {name: dict(params.get(name) or {}) for name in names}
    for item in args.set:
        key, _, value = item.partition("=")
        name, _, param = key.partition(".")
        if name not in strategies or not param or not value:
            raise UserError(f"--set {item!r}: expected STRATEGY.PARAM=VALUE for one of {names}")
        strategies[name][param] = yaml.safe_load(value)
    options = (args.scenes, args.workers, args.final_only, not args.no_joint)
    config = BenchmarkConfig(args.suite, strategies, args.seeds, args.eval_seed, *options)
    run_benchmark(config, args.out, args.overwrite)
    return 0


if __name__ == "__main__":
    run_script(main)
