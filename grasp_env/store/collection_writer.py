"""The crash-safe writer of one collection run (:class:`CollectionWriter`), with its journal.

Crash safety of a collection (``CollectionWriter``): the HDF5 file at ``path`` is never open for writing.
Each finished scene is journaled as one small ``.npz`` in ``<path>.parts/`` (temp name, fsync,
``os.replace``, fsync of the directory), and ``path`` is rewritten atomically from time to time from its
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
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from grasp_env.store.atomic import atomic_replace, fsync_path
from grasp_env.store.attrs import complete_attrs, describe_difference, identity, source_entry
from grasp_env.store.reader import GraspDataset
from grasp_env.store.schema import (TRIAL_SPEC, VOLATILE_ATTRS, CollectionMismatchError, DatasetError, SceneRecord,
                                    TrialTable, canonical_json)
from grasp_env.store.write import DEFAULT_COMPRESSION, filter_kwargs, write_h5


_PART_PREFIX = "scene_"
_PART_SUFFIX = ".npz"
_MANIFEST = "collection.json"


def parts_dir(path: str | os.PathLike) -> Path:
    """The journal directory of a collection writing to ``path``."""
    path = Path(path)
    return path.with_name(path.name + ".parts")


def _write_part(directory: Path, index: int, scene: SceneRecord, trials: TrialTable) -> Path:
    final = directory / f"{_PART_PREFIX}{index:09d}{_PART_SUFFIX}"
    tmp = final.with_name(final.name + ".tmp")
    arrays = {name: getattr(scene, name) for name in ("rgb", "depth", "mask", "intrinsics", "extrinsics",
                                                      "object_pose")}
    arrays.update(object_name=np.asarray(scene.object_name), seed=np.asarray(scene.seed, dtype=np.int64),
                  scene=np.asarray(canonical_json(scene.scene)), index=np.asarray(index, dtype=np.int64))
    arrays.update({f"trial_{name}": getattr(trials, name) for name in TRIAL_SPEC})
    with open(tmp, "wb") as fh:
        np.savez(fh, **arrays)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, final)
    fsync_path(directory, directory=True)
    return final


def _read_part(path: Path) -> tuple[int, SceneRecord, TrialTable]:
    with np.load(path, allow_pickle=False) as z:
        scene = SceneRecord(rgb=z["rgb"], depth=z["depth"], mask=z["mask"], intrinsics=z["intrinsics"],
                            extrinsics=z["extrinsics"], object_name=str(z["object_name"]),
                            object_pose=z["object_pose"], seed=int(z["seed"]), scene=json.loads(str(z["scene"])))
        trials = TrialTable(**{name: z[f"trial_{name}"] for name in TRIAL_SPEC})
        return int(z["index"]), scene, trials


def _part_index(path: Path) -> int | None:
    stem = path.name[len(_PART_PREFIX):-len(_PART_SUFFIX)]
    if path.name.startswith(_PART_PREFIX) and path.name.endswith(_PART_SUFFIX) and stem.isdigit():
        return int(stem)
    return None


class CollectionWriter:
    """Crash-safe writer of one collection run (see the module docstring for the design).

    ``path`` holds a valid file from the constructor on. A path that exists with other arguments is
    refused (CollectionMismatchError); with the same arguments the run resumes and ``completed`` lists
    the collection indices already stored. ``add_scene`` is durable when it returns. ``finalize`` writes
    the final file (scenes sorted by collection index) and removes the journal. As a context manager it
    finalizes on normal exit, and on an exception (e.g. KeyboardInterrupt) writes what is complete with
    ``complete=False`` before re-raising; a rerun resumes from that file.

    One writer per path at a time (enforced with a lock); call it from one process.
    """

    def __init__(self, path: str | os.PathLike, attrs: Mapping[str, Any], collection: Mapping[str, Any],
                 snapshot_interval_s: float = 30.0, snapshot_every: int | None = None,
                 compression: tuple[str, int | None] = DEFAULT_COMPRESSION) -> None:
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
                raise DatasetError(self.path, f"exists but is not a readable grasp dataset ({err.problem}); "
                                              "refusing to overwrite it") from err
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
        self.completed: set[int] = self._stored_indices() | set(self._journal())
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
            for key in ("package_version", "git_commit"):
                if stored.get(key) != requested.get(key):
                    warnings.warn(f"{self.path}: resuming a collection started with {key}={stored.get(key)!r} "
                                  f"using {requested.get(key)!r}; the file keeps the original", stacklevel=3)
        if not manifest_path.exists():
            atomic_replace(manifest_path, lambda tmp: tmp.write_text(canonical_json(attrs)), self.parts)
        return attrs

    # -- state, always derived from disk
    @staticmethod
    def _refuse_if_different(where: Path, stored: Mapping[str, Any], requested: Mapping[str, Any]) -> None:
        if canonical_json(identity(stored)) != canonical_json(identity(requested)):
            raise CollectionMismatchError(
                where, "was collected with different arguments, refusing to overwrite it or mix data: "
                f"{describe_difference(identity(stored), identity(requested))}. Use another output path, "
                "or delete the file (and its .parts/ journal) to start over.")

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

    def _journal(self) -> dict[int, Path]:
        if not self.parts.exists():
            return {}
        found = {}
        for p in self.parts.iterdir():
            index = _part_index(p)
            if index is not None:
                found[index] = p
        return found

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
        for index, p in self._journal().items():
            if index in stored:
                p.unlink()
                continue
            try:
                _read_part(p)
            except Exception as err:  # noqa: BLE001 - fsync makes this a disk fault; recollect the scene
                p.rename(p.with_name(p.name + ".corrupt"))
                warnings.warn(f"{p}: unreadable journal entry ({err}); scene {index} will be collected again",
                              stacklevel=3)

    def _snapshot(self, complete: bool) -> None:
        """Rewrite ``path`` atomically from its current content plus the journal."""
        start = time.monotonic()
        journal = self._journal()
        base: GraspDataset | None = GraspDataset(self.path) if self.path.exists() else None
        try:
            rows = {int(c): ("file", r) for r, c in enumerate(base.collection_indices)} if base else {}
            for index, p in journal.items():
                rows.setdefault(index, ("part", p))
            order = sorted(rows)
            tables, cache = [], {}
            for new_row, index in enumerate(order):
                kind, where = rows[index]
                if kind == "file":
                    table = base.trials_for_scene(where)
                else:
                    try:
                        _, scene, table = _read_part(where)
                    except Exception as err:  # noqa: BLE001 - any unreadable journal entry
                        raise DatasetError(where, f"unreadable journal entry: {err}") from err
                    cache[index] = scene
                tables.append(table.with_scene_index(new_row))
            trials = TrialTable.concat(tables)

            def scene_at(i: int) -> SceneRecord:
                kind, where = rows[order[i]]
                return base.scene(where) if kind == "file" else cache.pop(order[i])

            attrs = {**self.attrs, "complete": complete, "sources": [source_entry(self.attrs)]}
            n = len(order)
            atomic_replace(self.path, lambda tmp: write_h5(tmp, n, scene_at, trials, attrs, np.asarray(order),
                                                             np.zeros(n, dtype=np.int64), self._compression),
                            self.parts)
        finally:
            if base is not None:
                base.close()
        for index, p in journal.items():
            p.unlink()
        self._since_snapshot = 0
        self._last_snapshot = time.monotonic()
        self._last_snapshot_cost = self._last_snapshot - start

    # -- public
    def add_scene(self, index: int, scene: SceneRecord, trials: TrialTable) -> None:
        """Store one scene and its trials (``trials.scene_index`` must all equal ``index``); durable on return."""
        if self._finalized:
            raise RuntimeError(f"{self.path}: add_scene after finalize")
        if isinstance(index, (bool, np.bool_)) or not isinstance(index, (int, np.integer)) or index < 0:
            raise ValueError(f"index: expected a non-negative int, got {index!r}")
        index = int(index)
        if index in self.completed:
            raise ValueError(f"scene {index} is already stored in {self.path} (check `completed` before collecting)")
        if not isinstance(scene, SceneRecord) or not isinstance(trials, TrialTable):
            raise TypeError("add_scene: expected a SceneRecord and a TrialTable")
        size = (self.attrs["image_height"], self.attrs["image_width"])
        if scene.image_size != size:
            raise ValueError(f"scene {index}: image size {scene.image_size}, collection is {size}")
        if len(trials) and not (trials.scene_index == index).all():
            raise ValueError(f"scene {index}: trials.scene_index must all equal {index}, got "
                             f"{np.unique(trials.scene_index).tolist()}")
        trials.check_semantics(size)
        _write_part(self.parts, index, scene, trials)
        self.completed.add(index)
        self._since_snapshot += 1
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
        for index, p in self._journal().items():
            if index not in tables:
                with np.load(p, allow_pickle=False) as z:
                    tables[index] = TrialTable(**{name: z[f"trial_{name}"] for name in TRIAL_SPEC})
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
