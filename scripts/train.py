"""Train GraspNet: a whole task sequence from a YAML config, or one task from the command line.

    python scripts/train.py --config configs/paper_simple_first.yaml [--data-pattern runs/data/{object}.h5]
    python scripts/train.py --mode baseline --data runs/data/bar.h5 runs/data/box.h5 --output-dir runs/train/base
    python scripts/train.py --mode continual --init-checkpoint runs/train/base/checkpoint.pt \
        --data runs/data/cup.h5 --objects cup --epochs 7 --output-dir runs/train/base_cup

A single task started from a checkpoint keeps its architecture, task history, Fisher and anchor, so a
new object is taught with only that object's data.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import yaml

from learners.model import load_checkpoint
from learners.train import MODES, SequenceConfig, history_table, run_sequence


def parse_args() -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--config", type=Path, help="YAML task sequence (see configs/)")
    parser.add_argument("--mode", choices=MODES, help="train one task in this mode instead of a config")
    parser.add_argument("--data", nargs="+", help="store files (for --mode, or replacing the config's data.paths)")
    parser.add_argument("--data-pattern", help="store file per object, e.g. runs/data/{object}.h5")
    parser.add_argument("--objects", nargs="+", help="objects of the single task (default: all in --data)")
    parser.add_argument("--name", help="name of the single task (default: the mode)")
    parser.add_argument("--epochs", type=int, help="epochs of the single task (default 15 baseline, 7 otherwise)")
    parser.add_argument("--init-checkpoint", help="start from this checkpoint (weights, history, EWC state)")
    parser.add_argument("--output-dir", help="where metrics, config and checkpoints go")
    parser.add_argument("--lambda-reg", type=float, help="EWC weight (0: naive fine-tuning)")
    parser.add_argument("--gamma", type=float, help="online EWC decay of the previous Fisher")
    parser.add_argument("--theta-encoding", choices=("cos_sin", "direct"), help="model theta encoding")
    parser.add_argument("--augment", action="store_true", help="random quarter-turn rotations in training")
    parser.add_argument("--threads", type=int, help="CPU threads")
    parser.add_argument("--device", help="auto, cpu, cuda, cuda:1, ...")
    parser.add_argument("--seed", type=int)
    parser.add_argument("--no-progress", action="store_true", help="no tqdm bar")
    args = parser.parse_args()
    if (args.config is None) == (args.mode is None):
        parser.error("give exactly one of --config or --mode")
    if args.mode and not (args.data or args.data_pattern):
        parser.error("--mode needs --data or --data-pattern")
    return args


def build_config(args: argparse.Namespace) -> dict[str, Any]:
    """The sequence config as a dict: the YAML file (or a one-task sequence) with the flags applied."""
    if args.config:
        with open(args.config) as f:
            config = yaml.safe_load(f) or {}
    else:
        epochs = args.epochs if args.epochs is not None else (15 if args.mode == "baseline" else 7)
        config = {"name": args.name or args.mode,
                  "tasks": [{"name": args.name or args.mode, "mode": args.mode, "objects": args.objects, "epochs": epochs}]}
        if args.init_checkpoint:
            config["model"] = None  # the checkpoint's architecture
            previous = load_checkpoint(args.init_checkpoint)["train_config"]
            config["train"], config["ewc"] = dict(previous.get("train", {})), dict(previous.get("ewc", {}))
    for section in ("train", "ewc", "data"):
        config[section] = dict(config.get(section) or {})
    if args.data:
        config["data"]["paths"] = list(args.data)
        if args.mode is None:
            config["data"]["pattern"] = None
    if args.data_pattern:
        config["data"]["pattern"] = args.data_pattern
    if args.augment:
        config["data"]["augment"] = True
    for flag, section, key in (("lambda_reg", "ewc", "lambda_reg"), ("gamma", "ewc", "gamma"),
                               ("threads", "train", "num_threads"), ("device", "train", "device"),
                               ("seed", "train", "seed")):
        if getattr(args, flag) is not None:
            config[section][key] = getattr(args, flag)
    if args.no_progress:
        config["train"]["progress"] = False
    if args.theta_encoding:
        if config.get("model") is None and "model" in config:
            raise SystemExit("--theta-encoding cannot change the architecture of --init-checkpoint")
        config.setdefault("model", {})["theta_encoding"] = args.theta_encoding
    if args.init_checkpoint:
        config["init_checkpoint"] = args.init_checkpoint
    if args.output_dir:
        config["output_dir"] = args.output_dir
    return config


def main() -> None:
    args = parse_args()
    checkpoint = run_sequence(SequenceConfig.from_dict(build_config(args)))
    print(history_table(load_checkpoint(checkpoint)["history"]))
    print(f"checkpoint: {checkpoint}")


if __name__ == "__main__":
    main()
