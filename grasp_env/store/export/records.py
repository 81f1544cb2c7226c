"""What every export shares: the store's trials one by one with their scenes (:func:`iter_trial_records`),
the staging of the output directory (:func:`staged_directory`), the default dataset name and the error for
a missing extra."""

from __future__ import annotations

import contextlib
import os
import re
import shutil
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from grasp_env.errors import UserError
from grasp_env.store.reader import GraspDataset
from grasp_env.store.schema import SceneRecord


@dataclass(frozen=True)
class TrialRecord:
    """One trial of a store with its scene: what one exported episode holds."""

    trial: int  # row in /trials
    scene_row: int  # row in /scenes
    collection_index: int  # the scene's index in the collection run that made it
    scene: SceneRecord
    pixel: np.ndarray  # (2,) float32, (u, v)
    theta: np.float32  # radians
    action: np.ndarray  # (3,) float32, normalised
    success: bool
    grasp_pose: np.ndarray  # (7,) float64
    failure_reason: str
    lift_height: np.float32  # metres


def iter_trial_records(ds: GraspDataset) -> Iterator[TrialRecord]:
    """Every trial of ``ds`` in store order, each scene's images read from disk once."""
    first_trial = 0
    for row in range(ds.num_scenes):
        scene, trials = ds.scene(row), ds.trials_for_scene(row)
        for t in range(len(trials)):
            yield TrialRecord(
                trial=first_trial + t,
                scene_row=row,
                collection_index=int(ds.collection_indices[row]),
                scene=scene,
                pixel=trials.pixel[t],
                theta=trials.theta[t],
                action=trials.action[t],
                success=bool(trials.success[t]),
                grasp_pose=trials.grasp_pose[t],
                failure_reason=str(trials.failure_reason[t]),
                lift_height=trials.lift_height[t],
            )
        first_trial += len(trials)


def default_export_name(store: str | os.PathLike) -> str:
    """A dataset name made from the store's file name: letters, digits, ``-`` and ``_`` only."""
    return re.sub(r"[^-\w]", "_", Path(store).stem) or "grasps"


@contextlib.contextmanager
def staged_directory(out: str | os.PathLike) -> Iterator[Path]:
    """A path (not yet created) in a temporary directory beside ``out``, renamed to ``out`` when the block
    ends normally; on an exception everything written there is removed. ``out`` must not exist yet (an
    export never replaces data)."""
    out = Path(out)
    if out.exists():
        raise FileExistsError(f"{out}: exists; an export writes a new directory (choose another --out or remove it)")
    out.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=f".{out.name}.", suffix=".partial", dir=out.parent))
    try:
        yield staging / out.name
        os.rename(staging / out.name, out)
    finally:
        shutil.rmtree(staging, ignore_errors=True)


class ExportError(UserError):
    """An export that cannot be made as asked: an unknown format, a bad dataset name, a store with no trials or
    one whose images its env does not observe."""


class MissingExtraError(UserError, ImportError):
    """An export needs a package that this interpreter cannot import."""


def missing_extra_error(package: str, extra: str, hint: str = "") -> MissingExtraError:
    """The error raised when an export needs a package that is not installed."""
    return MissingExtraError(
        f"exporting to {package} needs the {package!r} package, which this interpreter "
        f"cannot import: pip install 'grasp-features[{extra}]'{hint}"
    )
