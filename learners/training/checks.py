"""What a training run checks before it writes anything: its data (readable, finished, labelled with both
successes and failures, of the model's image size) and its output folder (a fresh one, or one replaced only
when asked).

:func:`learners.training.train.run_sequence` makes these checks first, so a refused run leaves no file behind and
replaces none. Every refusal is a :class:`grasp_env.errors.UserError` naming the files, the counts or the sizes.
"""

from __future__ import annotations

import re
import shutil
import warnings
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from grasp_env.errors import UserError

#: Where a run without an output folder goes: ``<root>/<run name>``, numbered when taken.
DEFAULT_OUTPUT_ROOT = Path("runs") / "train"
#: What a run writes into its output folder; ``overwrite`` removes these and nothing else.
TRAINING_OUTPUTS = ("config.yaml", "metrics.csv", "checkpoint.pt", "checkpoint.pt.tmp", "tasks", "tensorboard")


class TrainingDataError(UserError):
    """Store files a task cannot be trained on: missing objects, no scenes, one label only, another image size."""


class OutputDirError(UserError):
    """An output folder that already holds files, which a run would replace."""


# --------------------------------------------------------------------------------------------
# The output folder
# --------------------------------------------------------------------------------------------


def claim_output_dir(
    output_dir: str | Path | None, name: str, overwrite: bool = False, root: str | Path = DEFAULT_OUTPUT_ROOT
) -> Path:
    """The folder a run writes to, created.

    ``output_dir`` None: a fresh folder ``root/<name>`` (``<name>_2``, ``<name>_3``, ... when taken), never one
    that another run uses. Given: it must be absent or empty; a folder holding anything is refused with
    OutputDirError, unless ``overwrite``, which removes the training outputs in it (:data:`TRAINING_OUTPUTS`)
    and leaves every other file.
    """
    if output_dir is None:
        return _fresh_dir(Path(root), re.sub(r"[^\w.-]+", "_", name) or "run")
    path = Path(output_dir)
    if path.exists() and not path.is_dir():
        raise OutputDirError(f"output folder {path} is a file; give a folder")
    held = sorted(p.name + ("/" if p.is_dir() else "") for p in path.iterdir()) if path.is_dir() else []
    if held and not overwrite:
        what = "a training run" if any(n.rstrip("/") in TRAINING_OUTPUTS for n in held) else "other files"
        shown = ", ".join(held[:6]) + (", ..." if len(held) > 6 else "")
        raise OutputDirError(
            f"output folder {path} already holds {what} ({shown}); refusing to replace it: give "
            "another --output-dir (or none, for a fresh folder under "
            f"{Path(root)}/), or pass --overwrite to replace the training files in it"
        )
    if overwrite:
        remove_outputs(path, TRAINING_OUTPUTS)
    path.mkdir(parents=True, exist_ok=True)
    return path


def remove_outputs(folder: Path, names: Iterable[str]) -> None:
    """Remove the files and folders ``names`` from ``folder`` (a link itself, never what it points to)."""
    for entry in names:
        target = folder / entry
        if target.is_dir() and not target.is_symlink():
            shutil.rmtree(target)
        elif target.exists() or target.is_symlink():
            target.unlink()


def _fresh_dir(root: Path, name: str) -> Path:
    root.mkdir(parents=True, exist_ok=True)
    number = 1
    while True:
        candidate = root / (name if number == 1 else f"{name}_{number}")
        try:
            candidate.mkdir()  # atomic: two runs started together never get the same folder
        except FileExistsError:
            number += 1
            continue
        return candidate


# --------------------------------------------------------------------------------------------
# The data
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class StoreCounts:
    """What one store file holds, per object: ``{"scenes", "trials", "successes"}``; its image size ``(H, W)``,
    whether its collection finished, and the collection's arguments (as stored)."""

    path: Path
    image_size: tuple[int, int]
    complete: bool
    collection: Mapping[str, Any]
    objects: Mapping[str, Mapping[str, int]]
    journal_scenes: int = 0
    being_written: bool = False

    def unfinished_note(self) -> str:
        """Why the file holds fewer scenes than asked for, and what to do: wait for the collector writing it,
        or rerun the command that collected it to resume."""
        scenes = sum(row["scenes"] for row in self.objects.values())
        arguments = ", ".join(
            f"{key} {self.collection[key]}"
            for key in ("objects", "trials", "trials_per_scene", "seed")
            if key in self.collection
        )
        journal = f", {self.journal_scenes} more in its journal" if self.journal_scenes else ""
        if self.being_written:
            return (
                f"{self.path} is being written by a running collection ({scenes} scenes in the file{journal}; "
                f"collection: {arguments}): wait for it to finish"
            )
        return (
            f"{self.path} is an unfinished collection ({scenes} scenes stored so far{journal}; collection: "
            f"{arguments}): rerun the command that collected it (scripts/collect.py or scripts/reproduce.py, "
            "same arguments) to resume it"
        )


def read_store_counts(path: str | Path) -> StoreCounts:
    """The counts of the store file at ``path`` (a DatasetError if it is missing or unreadable)."""
    from grasp_env.store import GraspDataset, summarize

    with GraspDataset(path) as ds:
        summary = summarize(ds)
        collection = ds.attrs.get("collection") or {}
    height, width = summary["image_size"]
    return StoreCounts(
        Path(path),
        (int(height), int(width)),
        bool(summary["complete"]),
        dict(collection) if isinstance(collection, Mapping) else {},
        {name: {k: int(row[k]) for k in ("scenes", "trials", "successes")} for name, row in summary["objects"].items()},
        int(summary["journal_scenes"]),
        bool(summary["being_written"]),
    )


def store_env_kwargs(paths: Iterable[str | Path]) -> list[dict[str, Any]]:
    """The env arguments recorded in each readable store file (its objects as given to the collector, robot, image
    size, renderer; ``{}`` for a file that records none); a missing or unreadable file is skipped."""
    from grasp_env.store import DatasetError, GraspDataset

    out = []
    for path in dict.fromkeys(paths):
        if not Path(path).is_file():
            continue
        try:
            with GraspDataset(path) as ds:
                recorded = ds.attrs.get("env_kwargs")
        except DatasetError:
            continue
        out.append(dict(recorded) if isinstance(recorded, Mapping) else {})
    return out


def data_image_size(paths: Iterable[str | Path]) -> tuple[int, int]:
    """The one image size ``(H, W)`` of the store files; TrainingDataError when they differ (or there are none)."""
    sizes = {Path(p): read_store_counts(p).image_size for p in dict.fromkeys(paths)}
    if not sizes:
        raise TrainingDataError("no store files given")
    if len(set(sizes.values())) > 1:
        raise TrainingDataError(
            "the store files hold images of different sizes: "
            + ", ".join(f"{p} {h}x{w}" for p, (h, w) in sizes.items())
        )
    return next(iter(sizes.values()))


def check_task_data(
    task: str,
    paths: Sequence[str | Path],
    objects: Sequence[str] | None,
    image_size: tuple[int, int],
    checkpoint: str | Path | None = None,
    require_both_labels: bool = True,
) -> None:
    """Refuse (TrainingDataError) the data of task ``task`` (its store ``paths``, only ``objects`` if given) when
    the files lack an object asked for, hold no scene of them, hold images of another size than
    ``image_size`` (the model's: ``model.image_size``, or that of the ``checkpoint`` it starts from), or hold no
    successful (or no failed) grasp of them: a network trained without a positive label predicts failure
    everywhere. With
    ``require_both_labels=False`` that last case is a warning. Training on an unfinished collection is a
    warning; on one with no scenes yet, a refusal that says how to resume it."""
    counts = [read_store_counts(p) for p in dict.fromkeys(paths)]
    files = [str(c.path) for c in counts]
    unfinished = "".join(f". {c.unfinished_note()}" for c in counts if not c.complete)
    held = {name for c in counts for name in c.objects}
    if objects is not None:
        from grasp_env.objects.resolve import stored_object_names  # loads pybullet: only when needed

        objects = stored_object_names(objects, held)
        absent = [o for o in dict.fromkeys(objects) if o not in held]
        if absent:
            raise TrainingDataError(
                f"task {task!r}: objects {absent} are not in its data; {files} hold {sorted(held)}{unfinished}"
            )
    wanted = [c for c in counts if any(objects is None or name in objects for name in c.objects)]
    totals: dict[str, dict[str, int]] = {}
    for c in wanted:
        for name, row in c.objects.items():
            if objects is None or name in objects:
                total = totals.setdefault(name, dict.fromkeys(row, 0))
                for key, value in row.items():
                    total[key] += value
    scenes = sum(t["scenes"] for t in totals.values())
    if scenes == 0:
        raise TrainingDataError(f"task {task!r}: no scenes in {files}{unfinished}")
    if unfinished:
        warnings.warn(f"task {task!r} trains on the scenes stored so far{unfinished}", stacklevel=3)
    for c in wanted:
        if c.image_size != tuple(image_size):
            (h, w), (model_h, model_w) = c.image_size, image_size
            collected = f"data collected at {model_h}x{model_w} (scripts/collect.py --image-size {model_h})"
            raise TrainingDataError(
                f"task {task!r}: {c.path} holds {h}x{w} images, but "
                + (
                    f"the checkpoint {checkpoint} was trained on {model_h}x{model_w}: a checkpoint keeps its "
                    f"image size, so teach it with {collected}"
                    if checkpoint is not None
                    else f"model.image_size is {model_h}x{model_w}: train a model of the data's size (--set "
                    f"model.image_size=[{h}, {w}]), or use {collected}"
                )
            )
    _check_labels(task, totals, require_both_labels)


def _check_labels(task: str, totals: Mapping[str, Mapping[str, int]], require_both_labels: bool) -> None:
    successes = sum(t["successes"] for t in totals.values())
    trials = sum(t["trials"] for t in totals.values())
    counts = ", ".join(f"{name} {t['successes']} of {t['trials']}" for name, t in sorted(totals.items()))
    if successes in (0, trials):
        label, other = ("successful", "failure") if successes == 0 else ("failed", "success")
        message = (
            f"task {task!r}: its data hold no {label} grasp (successes per object: {counts}); a network "
            f"trained without both labels predicts {other} everywhere and its validation AUC is undefined: "
            "collect more trials (scripts/collect.py --min-positives N collects until each object has N "
            "successes) or leave these objects out"
        )
        if require_both_labels:
            raise TrainingDataError(message)
        warnings.warn(message, stacklevel=3)
        return
    hopeless = sorted(name for name, t in totals.items() if t["successes"] == 0)
    if hopeless:
        warnings.warn(
            f"task {task!r}: no successful grasp of {hopeless} in the data (successes per object: "
            f"{counts}); the network learns that they cannot be grasped",
            stacklevel=3,
        )
