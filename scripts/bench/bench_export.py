"""Benchmark of the store's exports: export speed (trials/s) and size on disk per 1000 trials, per format.

    .venv-lerobot/bin/python scripts/bench/bench_export.py [--store PATH] [--trials 100] [--size 128] [--formats ...]
                                                          [--out-dir runs/bench_export]

Without --store, collects a store first (every built-in object, --trials trials each, 10 per scene, seed 0,
robot "gripper") under --out-dir. The formats default to those this interpreter can export (lerobot
needs .venv-lerobot; minari is in both venvs). Each export goes to a fresh folder beside the store.
"""

from __future__ import annotations

import argparse
import importlib.util
import shutil
import time
from pathlib import Path

from grasp_env.cli import require_at_least, run_script
from grasp_env.collection.collector import collect
from grasp_env.store import GraspDataset
from grasp_env.store.export import EXPORT_FORMATS, export_dataset


def directory_bytes(path: Path) -> int:
    """Bytes of all files under ``path``."""
    return sum(p.stat().st_size for p in path.rglob("*") if p.is_file())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--store", type=Path, default=None)
    parser.add_argument("--trials", type=int, default=100, help="trials per object of the collected store")
    parser.add_argument("--size", type=int, default=128)
    parser.add_argument(
        "--out-dir",
        type=Path,
        default=Path("runs/bench_export"),
        help="where the collected store goes (without --store)",
    )
    parser.add_argument(
        "--formats",
        nargs="+",
        choices=EXPORT_FORMATS,
        default=[f for f in EXPORT_FORMATS if importlib.util.find_spec(f) is not None],
    )
    args = parser.parse_args()
    require_at_least(1, trials=args.trials)
    require_at_least(8, size=args.size)
    store = args.store
    if store is None:
        store = args.out_dir / f"all_{args.trials}_{args.size}.h5"
        store.parent.mkdir(parents=True, exist_ok=True)
        collect(
            store,
            "all",
            trials=args.trials,
            trials_per_scene=10,
            seed=0,
            workers=1,
            image_size=args.size,
            progress=False,
        )
    with GraspDataset(store) as ds:
        trials, size = ds.num_trials, ds.image_size
    print(
        f"store {store}: {trials} trials, {size[0]}x{size[1]} images, "
        f"{store.stat().st_size / trials * 1000 / 1e6:.2f} MB per 1000 trials"
    )
    print(f"{'format':<8} {'seconds':>8} {'trials/s':>9} {'MB per 1000 trials':>19}")
    for fmt in args.formats:
        out = store.parent / f"{store.stem}_{fmt}"
        shutil.rmtree(out, ignore_errors=True)
        started = time.perf_counter()
        export_dataset(store, fmt, out)
        seconds = time.perf_counter() - started
        print(f"{fmt:<8} {seconds:>8.1f} {trials / seconds:>9.1f} {directory_bytes(out) / trials * 1000 / 1e6:>19.1f}")


if __name__ == "__main__":
    run_script(main)
