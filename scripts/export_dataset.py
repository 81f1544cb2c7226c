"""Export a grasp store to LeRobotDataset or Minari: one grasp trial per one-step episode (grasp_env.store.export).

    .venv-lerobot/bin/python scripts/export_dataset.py runs/data/bar.h5 --format lerobot --out runs/export/bar_lerobot
    .venv/bin/python scripts/export_dataset.py runs/data/bar.h5 --format minari --out runs/export/minari

--out is a new directory. LeRobot: load it with LeRobotDataset(repo_id, root=OUT). Minari: OUT is a datasets
root; MINARI_DATASETS_PATH=OUT, then minari.load_dataset(dataset_id). lerobot needs its own torch, hence the
second venv that scripts/setup.sh makes (README, "Exporting the data").
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from grasp_env.cli import run_script
from grasp_env.store.export import EXPORT_FORMATS, export_dataset


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("store", type=Path, help="the HDF5 grasp store to export")
    parser.add_argument("--format", required=True, choices=EXPORT_FORMATS)
    parser.add_argument("--out", type=Path, required=True, help="the directory to create")
    parser.add_argument(
        "--name",
        default=None,
        help="LeRobot repo_id (default grasp-features/<store name>) or Minari dataset_id "
        "(default grasp-features/<store name>-v0)",
    )
    args = parser.parse_args()
    options = {} if args.name is None else {"repo_id" if args.format == "lerobot" else "dataset_id": args.name}
    started = time.perf_counter()
    out = export_dataset(args.store, args.format, args.out, **options)
    print(f"{args.store} -> {out} ({args.format}) in {time.perf_counter() - started:.1f} s")


if __name__ == "__main__":
    run_script(main)
