"""Success ratio per object of the quasi-random policy with each box method, on the same scenes.

    python scripts/bench/compare_box_methods.py --objects all --trials 200 --workers 1 --out-dir runs/box_methods

Collects one store per box method (grasp_env.collection.policies.BOX_METHODS) with the same seed, so both see the same
scenes, and the same policy generator draws (the grasp point's position inside the box and theta); prints a
markdown table. Rerunning resumes the collections.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from grasp_env.cli import require_at_least, run_script
from grasp_env.collection.collector import collect
from grasp_env.collection.policies import BOX_METHODS, QuasiRandomPolicy
from grasp_env.store import GraspDataset, format_success_comparison, summarize


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--objects", nargs="+", default=["all"])
    parser.add_argument("--trials", type=int, default=200, help="grasp trials per object")
    parser.add_argument("--trials-per-scene", type=int, default=10)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--image-size", type=int, default=128)
    parser.add_argument("--out-dir", type=Path, default=Path("runs/box_methods"))
    args = parser.parse_args()
    require_at_least(1, trials=args.trials, trials_per_scene=args.trials_per_scene)
    require_at_least(0, workers=args.workers, seed=args.seed)
    summaries = {}
    for method in BOX_METHODS:
        path = args.out_dir / f"{method}.h5"
        path.parent.mkdir(parents=True, exist_ok=True)
        collect(
            path,
            args.objects,
            trials=args.trials,
            trials_per_scene=args.trials_per_scene,
            seed=args.seed,
            workers=args.workers,
            image_size=args.image_size,
            policy=QuasiRandomPolicy(box_method=method),
            progress=False,
        )
        with GraspDataset(path) as ds:
            summaries[method] = summarize(ds)
    print(format_success_comparison(summaries))


if __name__ == "__main__":
    run_script(main)
