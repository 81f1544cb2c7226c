"""Summary of a grasp dataset and a contact sheet of its scenes with their grasps drawn.

python scripts/inspect_dataset.py PATH [--sheet OUT.png] [--max-scenes N] [--columns C] [--scale S]
"""

from __future__ import annotations

import argparse
from pathlib import Path

from grasp_env.cli import require_at_least, run_script
from grasp_env.store import GraspDataset, format_summary, summarize
from grasp_env.visualize import dataset_contact_sheet, save_png


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("path", type=Path)
    parser.add_argument("--sheet", type=Path, default=None, help="write a contact-sheet PNG here")
    parser.add_argument("--max-scenes", type=int, default=16)
    parser.add_argument("--columns", type=int, default=4)
    parser.add_argument("--scale", type=int, default=2, help="upscaling of the images in the sheet")
    parser.add_argument("--no-depth", action="store_true", help="draw RGB only")
    args = parser.parse_args()
    require_at_least(1, max_scenes=args.max_scenes, columns=args.columns, scale=args.scale)
    with GraspDataset(args.path) as ds:
        print(format_summary(summarize(ds)))
        if args.sheet is not None:
            sheet = dataset_contact_sheet(ds, args.max_scenes, args.columns, args.scale, not args.no_depth)
            print(f"contact sheet: {save_png(args.sheet, sheet)}")


if __name__ == "__main__":
    run_script(main)
