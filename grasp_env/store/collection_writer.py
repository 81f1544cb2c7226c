"""The crash-safe writer of one collection run (:class:`CollectionWriter`), with its journal.

Crash safety of a collection (``CollectionWriter``): the HDF5 file at ``path`` is never open for writing.
Each batch of finished scenes (one scene, or every scene a driver received at once: one fsync for all) is
journaled as one small ``.npz`` in ``<path>.parts/`` (temp name, fsync, ``os.replace``, fsync of the directory),
named after its first scene; and ``path`` is rewritten atomically from time to time from its
previous content plus the journal (temp file, fsync, ``os.replace``), after which the journaled scenes it
now holds are deleted. ``path`` therefore always holds a complete, valid file, and the journal plus
``path`` always hold every scene ``add_scene`` returned from. All state is re-derived from disk, so a
crash (or KeyboardInterrupt) between any two steps is harmless.
"""

from __future__ import annotations

import fcntl
import json
import os
import time
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, cast

import numpy as np

from grasp_env.store.atomic import atomic_replace, fsync_path
from grasp_env.store.attrs import complete_attrs, describe_difference, identity, source_entry
from grasp_env.store.reader import GraspDataset
from grasp_env.store.schema import (
    SCENE_SPEC_V2_FIELDS,
    TRIAL_SPEC,
    VOLATILE_ATTRS,
    CollectionMismatchError,
    DatasetError,
    SceneRecord,
    TrialTable,
    canonical_json,
    scene_field_value,
)
from grasp_env.store.write import DEFAULT_COMPRESSION, filter_kwargs, write_h5

_PART_PREFIX = "scene_"
_PART_SUFFIX = ".npz"
_MANIFEST = "collection.json"


def parts_dir(path: str | os.PathLike) -> Path:
    """The journal directory of a collection writing to ``path``."""
    path = Path(path)
    return path.with_name(path.name + ".parts")


_SCENE_ARRAYS = ("rgb", "depth", "mask", "intrinsics", "extrinsics", "object_pose")


def _write_part(directory: Path, entries: Sequence[tuple[int, SceneRecord, TrialTable]]) -> Path:
    """Journal the scenes ``entries`` (index, scene, trials) in one file, durable on return (one fsync)."""
    final = directory / f"{_PART_PREFIX}{entries[0][0]:09d}{_PART_SUFFIX}"
    tmp = final.with_name(final.name + ".tmp")
    scenes = [scene for _, scene, _ in entries]
    arrays = {name: np.stack([getattr(scene, name) for scene in scenes]) for name in _SCENE_ARRAYS}
    arrays.update(
        object_name=np.asarray([scene.object_name for scene in scenes]),
        seed=np.asarray([scene.seed for scene in scenes], dtype=np.int64),
        index=np.asarray([index for index, _, _ in entries], dtype=np.int64),
    )
    arrays.update(
        {
            name: np.asarray([scene_field_value(scene, name) for scene in scenes])
            for name in ("scene", *SCENE_SPEC_V2_FIELDS)
        }
    )
    trials = TrialTable.concat([table for _, _, table in entries])
    arrays.update({f"trial_{name}": getattr(trials, name) for name in TRIAL_SPEC})
    with open(tmp, "wb") as fh:
        # about the store's size per scene (the images are most of it); numpy's stub types **kwds as if a key
        # could be its allow_pickle flag
        np.savez_compressed(fh, **cast(dict[str, Any], arrays))
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, final)
    fsync_path(directory, directory=True)
    return final


def _part_indices(path: Path) -> list[int]:
    """The collection indices a journal part holds."""
    with np.load(path, allow_pickle=False) as z:
        return np.atleast_1d(z["index"]).astype(int).tolist()


def _read_part(path: Path) -> list[tuple[int, SceneRecord, TrialTable]]:
    """The scenes of a journal part, in the order written (a part of one scene without a batch axis, as
    written before batches, reads too)."""
    with np.load(path, allow_pickle=False) as z:
        batched = z["index"].ndim == 1
        take = (lambda name: z[name]) if batched else (lambda name: z[name][None])
        indices, names, seeds, scenes = take("index"), take("object_name"), take("seed"), take("scene")
        images = {name: take(name) for name in _SCENE_ARRAYS}
        trials = TrialTable(**{name: z[f"trial_{name}"] for name in TRIAL_SPEC})
        clutter = {name: take(name) for name in SCENE_SPEC_V2_FIELDS if name in z.files}  # absent in v1 parts
    out = []
    for i, index in enumerate(indices.tolist()):
        extra: dict[str, Any] = (  # SceneRecord's keyword arguments of a version-2 scene
            {}
            if not clutter
            else {
                "layout": str(clutter["layout"][i]),
                "objects": tuple(json.loads(str(clutter["objects"][i]))),
                "object_poses": np.asarray(json.loads(str(clutter["object_poses"][i])), dtype=np.float64).reshape(
                    -1, 7
                ),
            }
        )
        record = SceneRecord(
            **{name: images[name][i] for name in _SCENE_ARRAYS},
            object_name=str(names[i]),
            seed=int(seeds[i]),
            scene=json.loads(str(scenes[i])),
            **extra,
        )
        out.append((int(index), record, trials.select(trials.scene_index == index)))
    return out


@dataclass(frozen=True)
class JournalStatus:
    """The journal beside a store file: how many scenes it holds that the file does not yet show, and whether a
    collector is writing the file now (it holds the journal's lock).

    :param scenes: scenes journaled and not yet in the file (0 without a journal).
    :param writing: True while a :class:`CollectionWriter` holds the lock.
    """

    scenes: int
    writing: bool


def journal_status(path: str | os.PathLike) -> JournalStatus:
    """What the journal of the store file at ``path`` holds, read without disturbing a running collector.

    :param path: the store file (its journal is ``<path>.parts/``).
    :returns: the journal's pending scenes and whether a collector holds its lock; ``JournalStatus(0, False)``
        when there is no journal.
    """
    directory = parts_dir(path)
    if not directory.is_dir():
        return JournalStatus(0, False)
    scenes = 0
    for part in sorted(directory.iterdir()):
        if _is_part(part):
            try:
                scenes += len(_part_indices(part))
            except (OSError, ValueError, KeyError):
                continue  # a part being replaced as we read: counted on the next look
    writing = False
    lock = directory / "lock"
    if lock.exists():
        fd = os.open(lock, os.O_RDONLY)
        try:
            fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
        except BlockingIOError:
            writing = True
        finally:
            os.close(fd)
    return JournalStatus(scenes, writing)


def _is_part(path: Path) -> bool:
    stem = path.name[len(_PART_PREFIX) : -len(_PART_SUFFIX)]
    return path.name.startswith(_PART_PREFIX) and path.name.endswith(_PART_SUFFIX) and stem.isdigit()


class CollectionWriter:
    """Crash-safe writer of one collection run (the design: the module docstring, docs/design/store.md).

    ``path`` holds a valid file from the constructor on. A path that exists with other arguments is
    refused (CollectionMismatchError); with the same arguments the run resumes and ``completed`` lists
    the collection indices already stored. ``add_scene`` is durable when it returns. ``finalize`` writes
    the final file (scenes sorted by collection index) and removes the journal. As a context manager it
    finalizes on normal exit, and on an exception (e.g. KeyboardInterrupt) writes what is complete with
    ``complete=False`` before re-raising; a rerun resumes from that file.

    One writer per path at a time (enforced with a lock); call it from one process.
    """

    def __init__(
        self,
        path: str | os.PathLike,
        attrs: Mapping[str, Any],
        collection: Mapping[str, Any],
        snapshot_interval_s: float = 30.0,
        snapshot_every: int | None = None,
        compression: tuple[str, int | None] = DEFAULT_COMPRESSION,
    ) -> None:
        """``snapshot_interval_s``/``snapshot_every``: rewrite ``path`` after that many seconds/scenes
        (the journal makes every scene durable regardless; snapshots only refresh what ``path`` shows).
        The interval grows to at least 20x the last rewrite's duration, so rewriting costs <= 5%."""
        self._lock_fd: int | None = None
        self.path = Path(path)
        self.parts = parts_dir(self.path)
        if "collection" in attrs:
            raise ValueError("attrs: pass the collection arguments as `collection`, not in attrs")
        self._compression = compression
        filter_kwargs(compression)
        self._snapshot_interval_s = float(snapshot_interval_s)
        if snapshot_every is not None and (not isinstance(snapshot_every, int) or snapshot_every < 1):
            raise ValueError(f"snapshot_every: expected None or an int >= 1, got {snapshot_every!r}")
        self._snapshot_every = snapshot_every
        self._finalized = False
        requested = complete_attrs({**attrs, "collection": dict(collection)}, None)

        stored: dict[str, Any] | None = None
        if self.path.exists():
            try:
                with GraspDataset(self.path) as ds:
                    stored = ds.attrs
            except DatasetError as err:
                raise DatasetError(
                    self.path, f"exists but is not a readable grasp dataset ({err.problem}); refusing to overwrite it"
                ) from err
            self._refuse_if_different(self.path, stored, requested)
        self.parts.mkdir(exist_ok=True)
        self._lock()
        try:
            self.attrs: dict[str, Any] = self._resume_attrs(requested, stored)
            self._clean_journal()
            if not self.path.exists():
                self._snapshot(complete=False)
        except BaseException:
            self._unlock()
            raise
        self.completed: set[int] = self._stored_indices() | self._journaled_indices()
        self._since_snapshot = 0
        self._last_snapshot = time.monotonic()
        self._last_snapshot_cost = 0.0

    def _resume_attrs(self, requested: dict[str, Any], stored: dict[str, Any] | None) -> dict[str, Any]:
        """The attributes of this run: the requested ones, with the creation time and versions of the
        first run when resuming. Checks (and on a first run writes) the journal's manifest."""
        manifest_path = self.parts / _MANIFEST
        if manifest_path.exists():
            try:
                manifest = json.loads(manifest_path.read_text())
            except ValueError as err:
                raise DatasetError(manifest_path, f"corrupt journal manifest: {err}") from err
            self._refuse_if_different(manifest_path, manifest, requested)
            stored = stored or manifest
        attrs = requested
        if stored:
            attrs = {**requested, **{k: stored[k] for k in VOLATILE_ATTRS if k in stored}}
            finished = stored.get("complete") is True  # reused as it is: nothing is added under today's code
            for key in ("package_version", "git_commit"):
                if stored.get(key) != requested.get(key) and not finished:
                    warnings.warn(
                        f"{self.path}: resuming a collection started with {key}={stored.get(key)!r} "
                        f"using {requested.get(key)!r}; the file keeps the original",
                        stacklevel=3,
                    )
        if not manifest_path.exists():
            atomic_replace(manifest_path, lambda tmp: tmp.write_text(canonical_json(attrs)), self.parts)
        return attrs

    # -- state, always derived from disk
    @staticmethod
    def _refuse_if_different(where: Path, stored: Mapping[str, Any], requested: Mapping[str, Any]) -> None:
        if canonical_json(identity(stored)) != canonical_json(identity(requested)):
            raise CollectionMismatchError(
                where,
                "was collected with different arguments, refusing to overwrite it or mix data: "
                f"{describe_difference(identity(stored), identity(requested))}. Use another output path, "
                "or delete the file (and its .parts/ journal) to start over.",
            )

    def _lock(self) -> None:
        fd = os.open(self.parts / "lock", os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            raise DatasetError(self.path, "another CollectionWriter is writing this file") from None
        self._lock_fd = fd

    def _unlock(self) -> None:
        if self._lock_fd is not None:
            os.close(self._lock_fd)
            self._lock_fd = None

    def _journal(self) -> dict[Path, list[int]]:
        """The journal's parts and the collection indices each holds."""
        if not self.parts.exists():
            return {}
        return {p: _part_indices(p) for p in sorted(self.parts.iterdir()) if _is_part(p)}

    def _journaled_indices(self) -> set[int]:
        return {index for indices in self._journal().values() for index in indices}

    def _stored_indices(self) -> set[int]:
        if not self.path.exists():
            return set()
        with GraspDataset(self.path) as ds:
            return set(ds.collection_indices.tolist())

    def _clean_journal(self) -> None:
        """Remove temp files of interrupted writes and journal entries the file at path already holds."""
        for p in self.parts.iterdir():
            if p.name.endswith(".tmp"):
                p.unlink()
        stored = self._stored_indices()
        for p in sorted(self.parts.iterdir()):
            if not _is_part(p):
                continue
            try:
                indices = [index for index, _, _ in _read_part(p)]
            except Exception as err:
                p.rename(p.with_name(p.name + ".corrupt"))
                warnings.warn(
                    f"{p}: unreadable journal entry ({err}); its scenes will be collected again", stacklevel=3
                )
                continue
            if set(indices) <= stored:  # a snapshot took them in; it died before removing the part
                p.unlink()

    def _snapshot(self, complete: bool) -> None:
        """Rewrite ``path`` atomically from its current content plus the journal."""
        start = time.monotonic()
        journal = self._journal()
        base: GraspDataset | None = GraspDataset(self.path) if self.path.exists() else None
        try:
            rows: dict[int, tuple[str, Any]] = (
                {int(c): ("file", r) for r, c in enumerate(base.collection_indices)} if base else {}
            )
            for p in journal:
                try:
                    entries = _read_part(p)
                except Exception as err:
                    raise DatasetError(p, f"unreadable journal entry: {err}") from err
                for index, scene, table in entries:
                    rows.setdefault(index, ("part", (scene, table)))
            order = sorted(rows)
            tables = []
            for new_row, index in enumerate(order):
                kind, where = rows[index]
                if kind == "file":
                    assert base is not None, "rows of kind 'file' are the file's"
                    table = base.trials_for_scene(where)
                else:
                    table = where[1]
                tables.append(table.with_scene_index(new_row))
            trials = TrialTable.concat(tables)

            def scene_at(i: int) -> SceneRecord:
                kind, where = rows.pop(order[i])
                if kind == "file":
                    assert base is not None, "rows of kind 'file' are the file's"
                    return base.scene(where)
                return where[0]

            attrs = {**self.attrs, "complete": complete, "sources": [source_entry(self.attrs)]}
            n = len(order)
            atomic_replace(
                self.path,
                lambda tmp: write_h5(
                    tmp, n, scene_at, trials, attrs, np.asarray(order), np.zeros(n, dtype=np.int64), self._compression
                ),
                self.parts,
            )
        finally:
            if base is not None:
                base.close()
        for p in journal:
            p.unlink()
        self._since_snapshot = 0
        self._last_snapshot = time.monotonic()
        self._last_snapshot_cost = self._last_snapshot - start

    # -- public
    def add_scene(self, index: int, scene: SceneRecord, trials: TrialTable) -> None:
        """Store one scene and its trials (``trials.scene_index`` must all equal ``index``); durable on return."""
        self.add_scenes([(index, scene, trials)])

    def add_scenes(self, entries: Sequence[tuple[int, SceneRecord, TrialTable]]) -> None:
        """Store several scenes (``(index, scene, trials)`` each, as :meth:`add_scene`) with one fsync; durable on
        return. A driver that receives several finished scenes at once stores them so."""
        if self._finalized:
            raise RuntimeError(f"{self.path}: add_scene after finalize")
        entries = list(entries)
        if not entries:
            return
        size = (self.attrs["image_height"], self.attrs["image_width"])
        seen: set[int] = set()
        for index, scene, trials in entries:
            if isinstance(index, (bool, np.bool_)) or not isinstance(index, (int, np.integer)) or index < 0:
                raise ValueError(f"index: expected a non-negative int, got {index!r}")
            if index in self.completed or index in seen:
                raise ValueError(
                    f"scene {index} is already stored in {self.path} (check `completed` before collecting)"
                )
            seen.add(int(index))
            if not isinstance(scene, SceneRecord) or not isinstance(trials, TrialTable):
                raise TypeError("add_scene: expected a SceneRecord and a TrialTable")
            if scene.image_size != size:
                raise ValueError(f"scene {index}: image size {scene.image_size}, collection is {size}")
            if len(trials) and not (trials.scene_index == index).all():
                raise ValueError(
                    f"scene {index}: trials.scene_index must all equal {index}, got "
                    f"{np.unique(trials.scene_index).tolist()}"
                )
            trials.check_semantics(size)
        _write_part(self.parts, [(int(index), scene, trials) for index, scene, trials in entries])
        self.completed |= seen
        self._since_snapshot += len(entries)
        interval = max(self._snapshot_interval_s, 20 * self._last_snapshot_cost)
        due_by_count = self._snapshot_every is not None and self._since_snapshot >= self._snapshot_every
        if due_by_count or time.monotonic() - self._last_snapshot >= interval:
            self._snapshot(complete=False)

    def stored_trials(self) -> TrialTable:
        """The trials of every stored scene (file and journal), ``scene_index`` = collection index, sorted.

        For a resumed collector's running counts (success ratio, positives so far)."""
        tables = {}
        with GraspDataset(self.path) as ds:
            for row, index in enumerate(ds.collection_indices):
                tables[int(index)] = ds.trials_for_scene(row).with_scene_index(int(index))
        for p in self._journal():
            with np.load(p, allow_pickle=False) as z:
                trials = TrialTable(**{name: z[f"trial_{name}"] for name in TRIAL_SPEC})
            for index in np.unique(trials.scene_index).tolist():
                tables.setdefault(index, trials.select(trials.scene_index == index))
        return TrialTable.concat([tables[i] for i in sorted(tables)])

    def flush(self) -> None:
        """Rewrite ``path`` now so that it shows every stored scene."""
        self._snapshot(complete=False)

    def finalize(self, complete: bool = True) -> Path:
        """Write the final file (scenes sorted by index), remove the journal, release the lock."""
        if self._finalized:
            return self.path
        self._snapshot(complete=complete)
        for p in self.parts.iterdir():
            if p.name != "lock":
                p.unlink()
        (self.parts / "lock").unlink()
        self.parts.rmdir()
        self._unlock()
        self._finalized = True
        return self.path

    def close(self) -> None:
        """Release the lock without finalizing (the journal stays for a resume)."""
        self._unlock()

    def __enter__(self) -> CollectionWriter:
        return self

    def __exit__(self, exc_type: Any, exc: Any, tb: Any) -> None:
        if not self._finalized:
            self.finalize(complete=exc_type is None)

    def __del__(self) -> None:
        if getattr(self, "_lock_fd", None) is not None:
            self._unlock()
