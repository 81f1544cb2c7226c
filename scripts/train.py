"""Train GraspNet: a whole task sequence from a YAML config, or one task from the command line.

    python scripts/train.py --config configs/sequence/paper_simple_first.yaml [--data-pattern runs/data/{object}.h5]
    python scripts/train.py --mode baseline --data runs/data/bar.h5 runs/data/box.h5 --output-dir runs/train/base
    python scripts/train.py --mode continual --init-checkpoint runs/train/base/checkpoint.pt \\
        --data runs/data/cup.h5 --objects cup --epochs 7 --output-dir runs/train/base_cup

A single task started from a checkpoint keeps its architecture, task history, Fisher and anchor, and takes the
checkpoint's own training, EWC and data settings (augmentation, validation fraction; epochs: its last task's of
the same mode), so a new object is taught with only that object's data the way the earlier ones were; an option
given here overrides them. A new single-task model takes the image size of its data. --objects takes what
collect.py and evaluate.py take (names, sets, generated families, .obj/.urdf paths): a user object is found in
the data by its stable key (grasp_env.objects.object_key), however its path is spelled.
The options override the config (or the single task's defaults,
learners.training.sequence_config.single_task_values), then each --set KEY=VALUE (any key of
learners.training.sequence_config.SequenceConfig).

An existing non-empty output folder (--output-dir or the config's output_dir) is refused (--overwrite replaces the
training files in it); without --output-dir (and no output_dir in the config) the run gets a fresh folder
runs/train/<name>[_N]. The data are checked first: a task without a successful grasp, or with images of another
size than the model's, is refused.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from grasp_env.cli import run_script
from grasp_env.config import flag_overrides, load_config
from learners.cli import add_threads_argument
from learners.model.checkpoint import load_checkpoint
from learners.model.data import AUGMENTATIONS
from learners.training.checks import data_image_size
from learners.training.sequence_config import MODES, SequenceConfig, single_task_values
from learners.training.train import data_paths, history_table, run_sequence


def parse_args() -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--config", type=Path, help="YAML task sequence (see configs/sequence/)")
    parser.add_argument("--mode", choices=MODES, help="train one task in this mode instead of a config")
    parser.add_argument("--data", nargs="+", help="store files (for --mode, or replacing the config's data.paths)")
    parser.add_argument("--data-pattern", help="store file per object, e.g. runs/data/{object}.h5")
    parser.add_argument(
        "--objects",
        nargs="+",
        help="objects of the single task: names as stored, sets, families or "
        "the .obj/.urdf paths collected (default: all in --data)",
    )
    parser.add_argument("--name", help="name of the single task (default: the mode)")
    parser.add_argument(
        "--epochs",
        type=int,
        help="epochs of the single task (default: the checkpoint's last task's "
        "of the mode, else 15 baseline, 7 otherwise)",
    )
    parser.add_argument("--init-checkpoint", help="start from this checkpoint (weights, history, EWC state)")
    parser.add_argument(
        "--output-dir",
        help="where metrics, config and checkpoints go (default: the config's, else a fresh runs/train/<name>[_N])",
    )
    parser.add_argument(
        "--overwrite",
        action="store_true",
        help="replace the training files of an existing --output-dir (otherwise refused)",
    )
    parser.add_argument("--lambda-reg", type=float, help="EWC weight (0: naive fine-tuning)")
    parser.add_argument("--gamma", type=float, help="online EWC decay of the previous Fisher")
    parser.add_argument("--theta-encoding", choices=("cos_sin", "direct"), help="model theta encoding")
    parser.add_argument(
        "--augment",
        nargs="?",
        const="rotations",
        choices=AUGMENTATIONS,
        help="training augmentation (alone: rotations); default: the config's, or for a task from "
        "--init-checkpoint the checkpoint's own",
    )
    add_threads_argument(parser, default=None)
    parser.add_argument("--device", help="auto, cpu, cuda, cuda:1, ...")
    parser.add_argument("--seed", type=int)
    parser.add_argument("--no-progress", action="store_true", help="no tqdm bar")
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a config entry (YAML value), e.g. --set train.lr=0.0005 --set tasks.0.epochs=3",
    )
    args = parser.parse_args()
    if (args.config is None) == (args.mode is None):
        parser.error("give exactly one of --config or --mode")
    if args.mode and not (args.data or args.data_pattern):
        parser.error("--mode needs --data or --data-pattern")
    return args


#: Options that set one config value: option -> dotted key.
FLAG_KEYS = {
    "lambda_reg": "ewc.lambda_reg",
    "gamma": "ewc.gamma",
    "threads": "train.num_threads",
    "device": "train.device",
    "seed": "train.seed",
    "theta_encoding": "model.theta_encoding",
    "data_pattern": "data.pattern",
    "init_checkpoint": "init_checkpoint",
    "output_dir": "output_dir",
    "augment": "data.augment",
}


def overrides_from_args(args: argparse.Namespace) -> list:
    """The options as config overrides (grasp_env.config), then ``--set``."""
    overrides: list = []
    if args.data:
        overrides.append(("data.paths", list(args.data)))
        if args.mode is None:
            overrides.append(("data.pattern", None))
    overrides += flag_overrides(args, FLAG_KEYS)
    if args.no_progress:
        overrides.append(("train.progress", False))
    return overrides + args.set


def override_key(override: tuple[str, object] | str) -> str:
    """The config key of an override, given as a (key, value) pair or as --set's ``KEY=VALUE``."""
    return override[0] if isinstance(override, tuple) else override.split("=", 1)[0].strip()


def main() -> None:
    args = parse_args()
    single = (
        None
        if args.config
        else single_task_values(args.mode, args.name, args.objects, args.epochs, args.init_checkpoint)
    )
    overrides = overrides_from_args(args)
    if single is not None and not args.init_checkpoint:  # a new model of its data's image size (unless --set)
        # The data are found without the model's overrides: those may only fit the data's size (a conv head's grid).
        data_only = [o for o in overrides if not override_key(o).startswith("model.")]
        size = data_image_size(data_paths(load_config(SequenceConfig, None, data_only, values=single)))
        overrides = [("model.image_size", list(size)), *overrides]
    config = load_config(SequenceConfig, args.config, overrides, values=single)
    checkpoint = run_sequence(config, overwrite=args.overwrite)
    print(history_table(load_checkpoint(checkpoint).history))
    print(f"checkpoint: {checkpoint}")


if __name__ == "__main__":
    run_script(main)
