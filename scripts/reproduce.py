"""Reproduce the paper's experiment end to end and write runs/<name>/report.md + results.json (learners.experiment.run).

    python scripts/reproduce.py --preset quick            # about 4 min on 2 cores: the README's main job
    python scripts/reproduce.py --preset paper            # the full experiment (1000 trials per object)
    python scripts/reproduce.py --preset best             # the strongest learned method on the same data, compared
                                                          # with runs/paper (its report's "Presets side by side")
    python scripts/reproduce.py --config my.yaml --name my_run
    python scripts/reproduce.py --rebuild-report runs/quick   # redraw figures and report.md from results.json
    python scripts/reproduce.py --preset quick --compare runs/paper   # compare with another run's results.json

The data are collected once and reused from runs/data/<key>/ (the key hashes the collection arguments and the
grasp_env sources, so a change of the simulator or of the objects collects anew).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from grasp_env.cli import run_script

REPO = Path(__file__).resolve().parents[1]
PRESETS = {
    name: REPO / "configs" / "reproduce" / f"{name}.yaml" for name in ("tiny", "quick", "quick_paper", "paper", "best")
}
#: Options that set config values: option -> the key (or keys) it sets.
FLAG_KEYS = {
    "name": "name",
    "output_root": "output_root",
    "compare": "compare_with",
    "workers": ("data.workers", "evaluation.workers"),
    "backend": ("data.backend", "evaluation.backend"),
    "address": ("data.address", "evaluation.address"),
}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    source = parser.add_mutually_exclusive_group(required=True)
    source.add_argument("--preset", choices=sorted(PRESETS))
    source.add_argument("--config", type=Path, help="an experiment YAML (see configs/reproduce/)")
    source.add_argument("--rebuild-report", type=Path, metavar="RUN_DIR", help="redraw a finished run's report")
    parser.add_argument("--name", help="run name (default: the preset's); the report goes to <output-root>/<name>/")
    parser.add_argument("--output-root", help="default: the config's (runs)")
    parser.add_argument("--workers", type=int, help="collection and evaluation env workers")
    parser.add_argument("--backend", choices=["local", "ray"], help="where the workers run (default: the config's)")
    parser.add_argument("--address", help="the Ray cluster to join ('auto', host:6379); none starts a local one")
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a config entry (YAML value), e.g. --set ewc.lambda_reg=10000 --set augment=true",
    )
    parser.add_argument(
        "--compare",
        action="append",
        type=Path,
        metavar="RUN_DIR",
        help="another run's directory (its results.json) to compare with; replaces the config's "
        "compare_with (repeatable)",
    )
    parser.add_argument("--data-only", action="store_true", help="collect (or check) the data and stop")
    parser.add_argument(
        "--overwrite",
        action="store_true",
        help="replace a finished run of the same name (without it, such a run is refused at once)",
    )
    parser.add_argument("--quiet", action="store_true")
    args = parser.parse_args()

    from grasp_env.config import flag_overrides, load_config
    from learners.experiment.config import ExperimentConfig
    from learners.experiment.provenance import grasp_env_fingerprint
    from learners.experiment.report import headline
    from learners.experiment.run import rebuild_report, run_experiment
    from learners.experiment.stages.data import ensure_data

    if args.rebuild_report:
        print(rebuild_report(args.rebuild_report, [str(p) for p in args.compare] if args.compare else None))
        return 0
    path = PRESETS[args.preset] if args.preset else args.config
    overrides = flag_overrides(args, FLAG_KEYS)
    config = load_config(ExperimentConfig, path, [*overrides, *args.set])

    from grasp_env.collection.collector import collect, format_collection_summary

    if args.data_only:
        _, summary = ensure_data(config, collect, grasp_env_fingerprint())
        print(format_collection_summary(summary))
        return 0
    started = time.perf_counter()
    run_dir = run_experiment(
        config,
        collect,
        data_fingerprint=grasp_env_fingerprint(),
        preset=args.preset or str(path),
        quiet=args.quiet,
        overwrite=args.overwrite,
    )
    print(headline(run_dir))
    print(f"process wall time (report writing included): {time.perf_counter() - started:.0f} s")
    return 0


if __name__ == "__main__":
    run_script(
        main,
        interrupted="interrupted: rerun the same command to resume (the data collected so far are kept; the stages "
        "after the data run again)",
    )
