"""The on-disk grasp dataset: an HDF5 store (schema version 1), its reader, and a crash-safe writer.

Layout of a file (first axis = scene for ``/scenes``, trial for ``/trials``)::

    /scenes/rgb (N,H,W,3) uint8        /trials/scene_index (T,) int64 (row in /scenes, non-decreasing)
    /scenes/depth (N,H,W) float32 [m]  /trials/pixel (T,2) float32 (u, v)
    /scenes/mask (N,H,W) uint8 {0,1}   /trials/theta (T,) float32 [rad]
    /scenes/intrinsics (N,3,3) float64 /trials/action (T,3) float32 in [-1, 1]
    /scenes/extrinsics (N,4,4) float64 /trials/success (T,) bool
    /scenes/object_name (N,) utf-8     /trials/grasp_pose (T,7) float64 (x, y, z, qx, qy, qz, qw)
    /scenes/object_pose (N,7) float64  /trials/failure_reason (T,) utf-8
    /scenes/seed (N,) int64            /trials/lift_height (T,) float32 [m]
    /scenes/scene (N,) utf-8 JSON
    /scenes/collection_index (N,) int64   index of the scene in the collection run that made it
    /scenes/source (N,) int64             index into the ``sources`` attribute (which run made it)

Images are chunked one scene per chunk; every dataset is compressed and Fletcher-32 checksummed, so a
corrupted chunk raises instead of returning wrong pixels. Strings are fixed-length UTF-8 so that they
compress. File attributes (see ``REQUIRED_ATTRS``) make a file self-describing; dict/list attributes are
stored as JSON and named in the ``json_attrs`` attribute.

Crash safety of a collection (``CollectionWriter``): the HDF5 file at ``path`` is never open for writing.
Each finished scene is journaled as one small ``.npz`` in ``<path>.parts/`` (temp name, fsync,
``os.replace``, fsync of the directory), and ``path`` is rewritten atomically from time to time from its
previous content plus the journal (temp file, fsync, ``os.replace``), after which the journaled scenes it
now holds are deleted. ``path`` therefore always holds a complete, valid file, and the journal plus
``path`` always hold every scene ``add_scene`` returned from. All state is re-derived from disk, so a
crash (or KeyboardInterrupt) between any two steps is harmless.
"""

from __future__ import annotations

import contextlib
import fcntl
import functools
import json
import os
import subprocess
import tempfile
import time
import warnings
from dataclasses import dataclass, fields
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, Callable, Iterator, Mapping, Sequence

import h5py
import numpy as np

from grasp_env.conventions import FAILURE_REASONS

SCHEMA = "grasp_features.dataset"
SCHEMA_VERSION = 1

# Compression of every dataset: gzip level 4 + shuffle. Measured by scripts/bench_dataset.py (128x128,
# 100 scenes x 10 trials, TinyRenderer scenes): gzip-4 0.36 MB per 1000 trials, written in 0.08 s; lzf 0.56 MB
# in 0.05 s; gzip-6 0.33 MB in 0.10 s. gzip is 36% smaller than lzf for a negligible time, and unlike lzf
# (an h5py-only filter) every HDF5 tool and language can read it. On 100 GraspTuple-v0 renders (robot="gripper",
# simple objects): gzip-4 0.31 MB per 1000 trials, lzf 0.50 MB.
DEFAULT_COMPRESSION: tuple[str, int | None] = ("gzip", 4)

# Attributes every file carries. Those in VOLATILE_ATTRS may differ between runs of the same collection.
REQUIRED_ATTRS = (
    "schema", "schema_version", "env_id", "env_kwargs", "renderer", "image_height", "image_width",
    "package_version", "created", "collection", "complete", "sources",
)
RESERVED_ATTRS = ("schema", "schema_version", "json_attrs", "sources", "complete")
VOLATILE_ATTRS = ("created", "package_version", "git_commit")

# The failure reasons of the env, in display order. Others are stored as given.
KNOWN_FAILURE_REASONS = FAILURE_REASONS

_STR = "str"  # marker dtype of string fields


class DatasetError(ValueError):
    """A dataset file that is missing, unreadable, truncated, corrupt, or of another schema."""

    def __init__(self, path: str | os.PathLike, problem: str) -> None:
        self.path = Path(path)
        self.problem = problem
        super().__init__(f"{self.path}: {problem}")


class CollectionMismatchError(DatasetError):
    """An existing file (or journal) was collected with different arguments; it is never overwritten."""


# ----------------------------------------------------------------------------------------------------
# Records


def _coerce(name: str, value: Any, dtype: Any, tail: tuple[int, ...], batched: bool) -> np.ndarray:
    """Return ``value`` as an array of ``dtype`` and shape ``(n, *tail)`` (or ``tail``); raise if lossy."""
    arr = np.asarray(value)
    expected_ndim = len(tail) + (1 if batched else 0)
    shape_ok = arr.ndim == expected_ndim and tuple(arr.shape[expected_ndim - len(tail):]) == tail
    if not shape_ok:
        want = ("(n, " + ", ".join(map(str, tail)) + ")") if batched else str(tail)
        raise ValueError(f"{name}: expected shape {want}, got {arr.shape}")
    if dtype is _STR:
        if arr.dtype.kind == "U":
            return arr
        if arr.dtype.kind == "S":
            return np.char.decode(arr, "utf-8")
        if arr.dtype.kind == "O" and all(isinstance(x, str) for x in arr.flat):
            return arr.astype(str) if arr.size else np.zeros(arr.shape, dtype="<U1")
        raise TypeError(f"{name}: expected strings, got dtype {arr.dtype}")
    dtype = np.dtype(dtype)
    if arr.dtype == dtype:
        return arr
    src = arr.dtype.kind
    if arr.size == 0 and src in "fiubO":  # e.g. np.array([]) is float64
        return arr.astype(dtype)
    allowed = {"b": "b", "u": "uib", "i": "uib", "f": "fui"}[dtype.kind]
    if src not in allowed:
        raise TypeError(f"{name}: expected {dtype} values, got dtype {arr.dtype}")
    out = arr.astype(dtype)
    if dtype.kind in "ui" and not np.array_equal(out, arr):
        raise ValueError(f"{name}: values do not fit {dtype} (range {arr.min()}..{arr.max()})")
    return out


# name -> (dtype, shape after the first axis; "H"/"W" are the image size)
SCENE_SPEC: dict[str, tuple[Any, tuple]] = {
    "rgb": (np.uint8, ("H", "W", 3)),
    "depth": (np.float32, ("H", "W")),
    "mask": (np.uint8, ("H", "W")),
    "intrinsics": (np.float64, (3, 3)),
    "extrinsics": (np.float64, (4, 4)),
    "object_name": (_STR, ()),
    "object_pose": (np.float64, (7,)),
    "seed": (np.int64, ()),
    "scene": (_STR, ()),
}
# Per-scene datasets kept by the store beyond SceneRecord's fields.
SCENE_EXTRA_SPEC: dict[str, tuple[Any, tuple]] = {
    "collection_index": (np.int64, ()),
    "source": (np.int64, ()),
}
TRIAL_SPEC: dict[str, tuple[Any, tuple]] = {
    "scene_index": (np.int64, ()),
    "pixel": (np.float32, (2,)),
    "theta": (np.float32, ()),
    "action": (np.float32, (3,)),
    "success": (np.bool_, ()),
    "grasp_pose": (np.float64, (7,)),
    "failure_reason": (_STR, ()),
    "lift_height": (np.float32, ()),
}
IMAGE_FIELDS = ("rgb", "depth", "mask")


def _json_default(obj: Any) -> Any:
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, (Path, os.PathLike)):
        return os.fspath(obj)
    raise TypeError(f"{type(obj).__name__} {obj!r} is not JSON serialisable")


def canonical_json(obj: Any) -> str:
    """JSON with sorted keys and no whitespace: equal objects give equal strings."""
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), default=_json_default, allow_nan=True)


@dataclass(eq=False)
class SceneRecord:
    """One scene: the rendered images, the camera, the object and what is needed to replay it."""

    rgb: np.ndarray          # (H, W, 3) uint8
    depth: np.ndarray        # (H, W) float32, metres
    mask: np.ndarray         # (H, W) uint8, 1 = object pixel
    intrinsics: np.ndarray   # (3, 3) float64, K
    extrinsics: np.ndarray   # (4, 4) float64, camera-to-world
    object_name: str
    object_pose: np.ndarray  # (7,) float64, x y z qx qy qz qw
    seed: int
    scene: dict              # the env's scene description (JSON-serialisable)

    def __post_init__(self) -> None:
        rgb = np.asarray(self.rgb)
        if rgb.dtype != np.uint8:
            raise TypeError(f"rgb: expected uint8, got {rgb.dtype}")
        if rgb.ndim != 3 or rgb.shape[2] != 3:
            raise ValueError(f"rgb: expected shape (H, W, 3), got {rgb.shape}")
        height, width = rgb.shape[:2]
        self.rgb = rgb
        depth = np.asarray(self.depth)
        if depth.dtype.kind != "f":
            raise TypeError(f"depth: expected float metres, got {depth.dtype}")
        self.depth = _coerce("depth", depth, np.float32, (height, width), batched=False)
        mask = np.asarray(self.mask)
        if mask.dtype not in (np.uint8, np.bool_):
            raise TypeError(f"mask: expected uint8 or bool, got {mask.dtype}")
        mask = _coerce("mask", mask, np.uint8, (height, width), batched=False)
        if mask.size and mask.max() > 1:
            raise ValueError(f"mask: expected values in {{0, 1}}, got max {mask.max()}")
        self.mask = mask
        self.intrinsics = _coerce("intrinsics", self.intrinsics, np.float64, (3, 3), batched=False)
        self.extrinsics = _coerce("extrinsics", self.extrinsics, np.float64, (4, 4), batched=False)
        self.object_pose = _coerce("object_pose", self.object_pose, np.float64, (7,), batched=False)
        if not isinstance(self.object_name, str) or not self.object_name or "\0" in self.object_name:
            raise ValueError(f"object_name: expected a non-empty string without NUL, got {self.object_name!r}")
        if isinstance(self.seed, (bool, np.bool_)) or not isinstance(self.seed, (int, np.integer)):
            raise TypeError(f"seed: expected an int, got {type(self.seed).__name__} {self.seed!r}")
        self.seed = int(self.seed)
        if not -(2**63) <= self.seed < 2**63:
            raise ValueError(f"seed: {self.seed} does not fit int64")
        if not isinstance(self.scene, dict):
            raise TypeError(f"scene: expected a dict, got {type(self.scene).__name__}")
        try:
            canonical_json(self.scene)
        except (TypeError, ValueError) as err:
            raise TypeError(f"scene: not JSON-serialisable ({err})") from err

    @property
    def image_size(self) -> tuple[int, int]:
        """(height, width) of the images."""
        return self.rgb.shape[0], self.rgb.shape[1]


@dataclass(eq=False)
class TrialTable:
    """Grasp trials as parallel numpy arrays (one row per trial); see TRIAL_SPEC for dtypes."""

    scene_index: np.ndarray     # (T,) int64
    pixel: np.ndarray           # (T, 2) float32, (u, v)
    theta: np.ndarray           # (T,) float32, radians
    action: np.ndarray          # (T, 3) float32, normalised action
    success: np.ndarray         # (T,) bool
    grasp_pose: np.ndarray      # (T, 7) float64, world TCP pose
    failure_reason: np.ndarray  # (T,) str
    lift_height: np.ndarray     # (T,) float32, metres

    def __post_init__(self) -> None:
        for name, (dtype, tail) in TRIAL_SPEC.items():
            setattr(self, name, _coerce(name, getattr(self, name), dtype, tail, batched=True))
        lengths = {name: len(getattr(self, name)) for name in TRIAL_SPEC}
        if len(set(lengths.values())) > 1:
            raise ValueError(f"TrialTable: fields have different lengths {lengths}")

    def __len__(self) -> int:
        return len(self.scene_index)

    @classmethod
    def empty(cls) -> TrialTable:
        """A table with no trials."""
        return cls(**{name: np.zeros((0, *tail), dtype=("<U1" if dt is _STR else dt))
                      for name, (dt, tail) in TRIAL_SPEC.items()})

    @classmethod
    def concat(cls, tables: Sequence[TrialTable]) -> TrialTable:
        """Stack tables row-wise, in order."""
        if not tables:
            return cls.empty()
        return cls(**{name: np.concatenate([getattr(t, name) for t in tables]) for name in TRIAL_SPEC})

    @classmethod
    def from_rows(cls, rows: Sequence[Mapping[str, Any]]) -> TrialTable:
        """Build a table from one mapping per trial (keys = the field names)."""
        if not rows:
            return cls.empty()
        for i, row in enumerate(rows):
            if set(row) != set(TRIAL_SPEC):
                raise ValueError(f"row {i}: expected keys {sorted(TRIAL_SPEC)}, got {sorted(row)}")
        return cls(**{name: [row[name] for row in rows] for name in TRIAL_SPEC})

    def select(self, index: np.ndarray | slice | Sequence[int]) -> TrialTable:
        """Rows picked by a boolean mask, an index array or a slice (copies)."""
        if isinstance(index, slice):
            return TrialTable(**{name: getattr(self, name)[index].copy() for name in TRIAL_SPEC})
        index = np.asarray(index)
        if index.dtype == np.bool_ and index.shape != (len(self),):
            raise ValueError(f"boolean index of shape {index.shape}, expected ({len(self)},)")
        return TrialTable(**{name: getattr(self, name)[index] for name in TRIAL_SPEC})

    def with_scene_index(self, scene_index: np.ndarray | int) -> TrialTable:
        """A copy whose scene_index is replaced (broadcast from an int)."""
        values = {name: getattr(self, name) for name in TRIAL_SPEC}
        values["scene_index"] = np.broadcast_to(np.asarray(scene_index, dtype=np.int64), (len(self),)).copy()
        return TrialTable(**values)

    def check_semantics(self, image_size: tuple[int, int] | None = None) -> None:
        """Raise ValueError where values break the project conventions (ranges, success <=> "none").

        With ``image_size`` = (H, W), pixels must also lie in [0, W] x [0, H]."""
        if len(self) == 0:
            return
        for name in ("pixel", "theta", "action", "grasp_pose", "lift_height"):
            bad = ~np.isfinite(getattr(self, name))
            if bad.any():
                rows = np.flatnonzero(bad.reshape(len(self), -1).any(axis=1))
                raise ValueError(f"{name}: non-finite values in trials {rows[:10].tolist()}")
        if np.abs(self.action).max() > 1.0:
            raise ValueError(f"action: values outside [-1, 1] (max |a| = {np.abs(self.action).max()})")
        if (self.pixel < 0).any():
            raise ValueError(f"pixel: negative coordinates (min {self.pixel.min()})")
        if image_size is not None and ((self.pixel[:, 0] > image_size[1]) | (self.pixel[:, 1] > image_size[0])).any():
            raise ValueError(f"pixel: coordinates beyond the image (W, H) = {image_size[::-1]} "
                             f"(max u {self.pixel[:, 0].max()}, max v {self.pixel[:, 1].max()})")
        if (self.scene_index < 0).any():
            raise ValueError(f"scene_index: negative values (min {self.scene_index.min()})")
        mismatch = self.success != (self.failure_reason == "none")
        if mismatch.any():
            i = int(np.flatnonzero(mismatch)[0])
            raise ValueError(f"trial {i}: success={bool(self.success[i])} but failure_reason="
                             f"{self.failure_reason[i]!r} (\"none\" iff success)")
        if (np.char.str_len(self.failure_reason) == 0).any() or any("\0" in r for r in self.failure_reason):
            raise ValueError("failure_reason: empty strings or NUL characters")


def _arrays_equal(x: np.ndarray, y: np.ndarray) -> bool:
    """Same shape, same dtype (for strings: both str, any width), same values (NaN equals NaN)."""
    same_type = (x.dtype.kind == y.dtype.kind == "U") or x.dtype == y.dtype
    return same_type and x.shape == y.shape and np.array_equal(x, y, equal_nan=x.dtype.kind == "f")


def trial_tables_equal(a: TrialTable, b: TrialTable) -> bool:
    """Exact equality of every field."""
    return all(_arrays_equal(getattr(a, name), getattr(b, name)) for name in TRIAL_SPEC)


def scene_records_equal(a: SceneRecord, b: SceneRecord) -> bool:
    """Exact equality of every field."""
    for f in fields(SceneRecord):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if isinstance(x, np.ndarray):
            if not _arrays_equal(x, y):
                return False
        elif f.name == "scene":
            if canonical_json(x) != canonical_json(y):
                return False
        elif x != y:
            return False
    return True


# ----------------------------------------------------------------------------------------------------
# Attributes


@functools.lru_cache(maxsize=1)
def _package_version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("grasp-features")
    except PackageNotFoundError:
        return "unknown"


@functools.lru_cache(maxsize=1)
def _git_commit() -> str:
    try:
        out = subprocess.run(["git", "rev-parse", "HEAD"], cwd=Path(__file__).parent, capture_output=True,
                             text=True, timeout=5, check=True)
        return out.stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def default_attrs() -> dict[str, Any]:
    """The attributes the store fills in when the caller does not: version, commit, creation time."""
    return {
        "package_version": _package_version(),
        "git_commit": _git_commit(),
        "created": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "collection": {},
    }


def _complete_attrs(attrs: Mapping[str, Any], image_size: tuple[int, int] | None) -> dict[str, Any]:
    """Caller attributes + defaults, checked; image size taken from the scenes where not given."""
    bad = [k for k in RESERVED_ATTRS if k in attrs]
    if bad:
        raise ValueError(f"attrs: {bad} are set by the store, not by the caller")
    out = {**default_attrs(), **attrs}
    for key in ("image_height", "image_width"):
        if key not in out:
            if image_size is None:
                raise ValueError(f"attrs: {key!r} is required when there are no scenes")
            out[key] = image_size[0] if key == "image_height" else image_size[1]
        value = out[key]
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value <= 0:
            raise ValueError(f"attrs[{key!r}]: expected a positive int, got {value!r}")
        out[key] = int(value)
    if image_size is not None and image_size != (out["image_height"], out["image_width"]):
        raise ValueError(f"attrs: image size {(out['image_height'], out['image_width'])} "
                         f"differs from the scenes' {image_size}")
    for key in ("env_id", "renderer"):
        if not isinstance(out.get(key), str):
            raise ValueError(f"attrs[{key!r}]: expected a string, got {out.get(key)!r}")
    for key in ("env_kwargs", "collection"):
        if not isinstance(out.get(key), dict):
            raise ValueError(f"attrs[{key!r}]: expected a dict, got {out.get(key)!r}")
    # Normalise through JSON so that what is compared and written equals what is read back.
    return json.loads(canonical_json(out))


def _source_entry(attrs: Mapping[str, Any]) -> dict[str, Any]:
    """What ``sources`` records of one collection run."""
    keys = ("env_id", "env_kwargs", "renderer", "collection", "created", "package_version", "git_commit")
    return {k: attrs[k] for k in keys if k in attrs}


def _encode_attrs(attrs: Mapping[str, Any]) -> dict[str, Any]:
    encoded: dict[str, Any] = {}
    json_keys = []
    for key, value in attrs.items():
        if isinstance(value, (dict, list, tuple)):
            encoded[key] = canonical_json(value)
            json_keys.append(key)
        elif value is None or isinstance(value, (str, bool, int, float, np.generic)):
            encoded[key] = "null" if value is None else value
            if value is None:
                json_keys.append(key)
        else:
            raise TypeError(f"attrs[{key!r}]: cannot store a {type(value).__name__}")
    encoded["json_attrs"] = canonical_json(sorted(json_keys))
    return encoded


def _decode_attrs(raw: Mapping[str, Any]) -> dict[str, Any]:
    out = {}
    for key, value in raw.items():
        if isinstance(value, bytes):
            value = value.decode("utf-8")
        elif isinstance(value, np.generic):
            value = value.item()
        out[key] = value
    json_keys = json.loads(out.pop("json_attrs", "[]"))
    for key in json_keys:
        out[key] = json.loads(out[key])
    return out


def identity(attrs: Mapping[str, Any]) -> dict[str, Any]:
    """The attributes that define a collection: all but the volatile ones and those the store sets."""
    return {k: v for k, v in attrs.items() if k not in VOLATILE_ATTRS and k not in RESERVED_ATTRS}


def _describe_difference(old: Mapping[str, Any], new: Mapping[str, Any]) -> str:
    diffs = []
    for key in sorted(set(old) | set(new)):
        if key not in old or key not in new or canonical_json(old[key]) != canonical_json(new[key]):
            if isinstance(old.get(key), dict) and isinstance(new.get(key), dict):
                inner = _describe_difference(old[key], new[key])
                diffs.append(f"{key}: {{{inner}}}")
            else:
                diffs.append(f"{key}: stored {old.get(key, '<absent>')!r}, requested {new.get(key, '<absent>')!r}")
    return "; ".join(diffs)


# ----------------------------------------------------------------------------------------------------
# Writing


def _filter_kwargs(compression: tuple[str, int | None]) -> dict[str, Any]:
    name, level = compression
    if name not in ("gzip", "lzf"):
        raise ValueError(f"compression: expected 'gzip' or 'lzf', got {name!r}")
    return {"compression": name, "compression_opts": level if name == "gzip" else None,
            "shuffle": True, "fletcher32": True}


def _str_array(values: np.ndarray) -> np.ndarray:
    encoded = np.char.encode(np.asarray(values, dtype=str), "utf-8")
    return encoded.astype(f"S{max(1, encoded.dtype.itemsize)}")


def _write_array(group: h5py.Group, name: str, data: np.ndarray, is_str: bool, filters: dict) -> None:
    if is_str:
        data = _str_array(data)
        data = data.astype(h5py.string_dtype("utf-8", data.dtype.itemsize))
    row_bytes = max(1, data.dtype.itemsize * int(np.prod(data.shape[1:])))
    rows = max(1, min(len(data), 2**18 // row_bytes))  # chunks of about 256 KiB
    group.create_dataset(name, data=data, chunks=(rows, *data.shape[1:]),
                         maxshape=(None, *data.shape[1:]), **filters)


def _fsync_path(path: Path, directory: bool = False) -> None:
    fd = os.open(path, os.O_RDONLY | (os.O_DIRECTORY if directory else 0))
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


@functools.lru_cache(maxsize=1)
def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def _atomic_replace(path: Path, write: Callable[[Path], None], tmp_dir: Path | None = None) -> None:
    """Write via ``write(tmp)``, fsync, then rename over ``path``: readers see the old or the new file."""
    path = Path(path)
    tmp_dir = Path(tmp_dir) if tmp_dir is not None else path.parent
    fd, tmp_name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=tmp_dir)
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        write(tmp)
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; give the file the usual permissions
        _fsync_path(tmp)
        os.replace(tmp, path)
        _fsync_path(path.parent, directory=True)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
        raise


def _write_h5(path: Path, num_scenes: int, scene_at: Callable[[int], SceneRecord], trials: TrialTable,
              attrs: Mapping[str, Any], collection_index: np.ndarray, source: np.ndarray,
              compression: tuple[str, int | None]) -> None:
    """Write a complete file (not atomically); ``scene_at(i)`` is called once per row, in order."""
    height, width = attrs["image_height"], attrs["image_width"]
    filters = _filter_kwargs(compression)
    small: dict[str, list] = {name: [] for name in SCENE_SPEC if name not in IMAGE_FIELDS}
    with h5py.File(path, "w") as f:
        stored = {k: v for k, v in attrs.items() if k not in ("schema", "schema_version")}
        for key, value in _encode_attrs(stored).items():
            f.attrs[key] = value
        f.attrs["schema"] = SCHEMA
        f.attrs["schema_version"] = SCHEMA_VERSION
        scenes = f.create_group("scenes")
        images = {}
        for name in IMAGE_FIELDS:
            dtype, tail = SCENE_SPEC[name]
            shape = tuple(height if d == "H" else width if d == "W" else d for d in tail)
            images[name] = scenes.create_dataset(name, shape=(num_scenes, *shape), dtype=dtype,
                                                 chunks=(1, *shape), maxshape=(None, *shape), **filters)
        for i in range(num_scenes):
            record = scene_at(i)
            if record.image_size != (height, width):
                raise ValueError(f"scene {i}: image size {record.image_size}, file is {(height, width)}")
            for name in IMAGE_FIELDS:
                images[name][i] = getattr(record, name)
            for name in small:
                small[name].append(canonical_json(record.scene) if name == "scene" else getattr(record, name))
        for name, values in small.items():
            dtype, tail = SCENE_SPEC[name]
            empty = np.zeros((0, *tail), dtype="<U1" if dtype is _STR else dtype)
            array = _coerce(name, values if values else empty, dtype, tail, batched=True)
            _write_array(scenes, name, array, dtype is _STR, filters)
        for name, values in (("collection_index", collection_index), ("source", source)):
            _write_array(scenes, name, _coerce(name, values, np.int64, (), batched=True), False, filters)
        group = f.create_group("trials")
        for name, (dtype, _) in TRIAL_SPEC.items():
            _write_array(group, name, getattr(trials, name), dtype is _STR, filters)


def _check_trials_for_file(trials: TrialTable, num_scenes: int, image_size: tuple[int, int]) -> None:
    trials.check_semantics(image_size)
    if len(trials) and trials.scene_index.max() >= num_scenes:
        raise ValueError(f"trials.scene_index: max {trials.scene_index.max()} but only {num_scenes} scenes")
    if len(trials) > 1 and (np.diff(trials.scene_index) < 0).any():
        raise ValueError("trials.scene_index: must be non-decreasing (trials grouped by scene, in order)")


def write_dataset(path: str | os.PathLike, scenes: Sequence[SceneRecord], trials: TrialTable,
                  attrs: Mapping[str, Any], compression: tuple[str, int | None] = DEFAULT_COMPRESSION) -> None:
    """Write a complete dataset atomically (temp file + os.replace; replaces an existing file).

    ``attrs`` needs env_id, env_kwargs (dict) and renderer; image size, package_version, created and
    collection are filled in when missing. ``trials.scene_index`` are rows of ``scenes``, non-decreasing.
    """
    path = Path(path)
    image_size = scenes[0].image_size if len(scenes) else None
    full = _complete_attrs(attrs, image_size)
    _check_trials_for_file(trials, len(scenes), (full["image_height"], full["image_width"]))
    full["complete"] = True
    full["sources"] = [_source_entry(full)]
    n = len(scenes)
    _atomic_replace(path, lambda tmp: _write_h5(tmp, n, scenes.__getitem__, trials, full, np.arange(n),
                                                np.zeros(n, dtype=np.int64), compression))


# ----------------------------------------------------------------------------------------------------
# Reading


class GraspDataset:
    """Reader of a dataset file: validates it on open, keeps the trials in memory, loads images lazily.

    Attributes: ``attrs`` (decoded file attributes), ``num_scenes``, ``num_trials``, ``image_size`` (H, W),
    ``object_names``, ``collection_indices`` and ``scene_sources`` (per scene), ``sources`` (the collection
    runs the scenes came from). Use as a context manager. Works after ``fork`` (each process reopens the
    file) and pickles by path (for spawned DataLoader workers).
    """

    def __init__(self, path: str | os.PathLike) -> None:
        self.path = Path(path)
        self._file: h5py.File | None = None
        self._pid = -1
        if not self.path.exists():
            raise DatasetError(self.path, "no such file")
        if not self.path.is_file():
            raise DatasetError(self.path, "not a regular file")
        try:
            self._validate_and_load()
        except BaseException:
            self.close()
            raise

    # -- opening and validation
    def _h5(self) -> h5py.File:
        if self._file is None or self._pid != os.getpid():
            try:
                self._file = h5py.File(self.path, "r")
            except OSError as err:
                size = self.path.stat().st_size
                raise DatasetError(self.path, f"not a readable HDF5 file ({size} bytes; truncated or "
                                              f"corrupt?): {err}") from err
            self._pid = os.getpid()
        return self._file

    def _read(self, dataset: str, index: Any = ()) -> np.ndarray:
        try:
            return self._h5()[dataset][index]
        except (OSError, ValueError, KeyError) as err:
            raise DatasetError(self.path, f"cannot read {dataset}{'' if index == () else f'[{index}]'} "
                                          f"(corrupt data?): {err}") from err

    def _validate_and_load(self) -> None:
        f = self._h5()
        try:
            raw_attrs = dict(f.attrs)
        except OSError as err:
            raise DatasetError(self.path, f"cannot read file attributes (corrupt?): {err}") from err
        def plain(value: Any) -> Any:
            return value.item() if isinstance(value, np.generic) else value

        schema = plain(raw_attrs.get("schema"))
        if not isinstance(schema, str) or schema != SCHEMA:
            raise DatasetError(self.path, f"not a grasp dataset (attribute schema={schema!r}, "
                                          f"expected {SCHEMA!r})")
        version = plain(raw_attrs.get("schema_version"))
        if version != SCHEMA_VERSION:
            raise DatasetError(self.path, f"schema_version {version!r} is not supported (this reader "
                                          f"reads version {SCHEMA_VERSION})")
        try:
            self.attrs: dict[str, Any] = _decode_attrs(raw_attrs)
        except (ValueError, KeyError, TypeError) as err:
            raise DatasetError(self.path, f"malformed JSON attribute: {err}") from err
        missing = [k for k in REQUIRED_ATTRS if k not in self.attrs]
        if missing:
            raise DatasetError(self.path, f"missing file attributes {missing}")
        height, width = self.attrs["image_height"], self.attrs["image_width"]
        if not (isinstance(height, int) and isinstance(width, int) and height > 0 and width > 0):
            raise DatasetError(self.path, f"bad image size attributes {height!r} x {width!r}")
        self.image_size = (height, width)

        lengths = {}
        for group, spec in (("scenes", {**SCENE_SPEC, **SCENE_EXTRA_SPEC}), ("trials", TRIAL_SPEC)):
            for name, (dtype, tail) in spec.items():
                key = f"/{group}/{name}"
                obj = f.get(key)
                if not isinstance(obj, h5py.Dataset):
                    raise DatasetError(self.path, f"missing dataset {key} (required by schema v{SCHEMA_VERSION})")
                shape = tuple(height if d == "H" else width if d == "W" else d for d in tail)
                if obj.ndim != 1 + len(shape) or obj.shape[1:] != shape:
                    raise DatasetError(self.path, f"dataset {key} has shape {obj.shape}, expected (n, "
                                                  f"{', '.join(map(str, shape))})")
                kind_ok = obj.dtype.kind == "S" if dtype is _STR else obj.dtype == np.dtype(dtype)
                if not kind_ok:
                    raise DatasetError(self.path, f"dataset {key} has dtype {obj.dtype}, expected "
                                                  f"{'utf-8 string' if dtype is _STR else np.dtype(dtype)}")
                lengths.setdefault(group, {})[name] = obj.shape[0]
        for group, by_name in lengths.items():
            if len(set(by_name.values())) > 1:
                raise DatasetError(self.path, f"datasets of /{group} have different lengths {by_name}")
        self.num_scenes: int = lengths["scenes"]["rgb"]
        self.num_trials: int = lengths["trials"]["scene_index"]

        def load(group: str, name: str) -> np.ndarray:
            data = self._read(f"/{group}/{name}")
            return np.char.decode(data, "utf-8") if data.dtype.kind == "S" else data

        self.object_names: np.ndarray = load("scenes", "object_name")
        self.collection_indices: np.ndarray = load("scenes", "collection_index")
        self.scene_sources: np.ndarray = load("scenes", "source")
        self._small = {name: load("scenes", name) for name in SCENE_SPEC if name not in IMAGE_FIELDS}
        try:
            self._trials = TrialTable(**{name: load("trials", name) for name in TRIAL_SPEC})
        except (TypeError, ValueError) as err:
            raise DatasetError(self.path, f"malformed trials: {err}") from err
        index = self._trials.scene_index
        if len(index) and (index.min() < 0 or index.max() >= self.num_scenes):
            raise DatasetError(self.path, f"/trials/scene_index out of range [0, {self.num_scenes}) "
                                          f"(min {index.min()}, max {index.max()})")
        if len(index) > 1 and (np.diff(index) < 0).any():
            raise DatasetError(self.path, "/trials/scene_index is not sorted (trials must be grouped by scene)")
        self._offsets = np.searchsorted(index, np.arange(self.num_scenes + 1))
        sources = self.attrs["sources"]
        if not isinstance(sources, list):
            raise DatasetError(self.path, f"attribute sources: expected a JSON list, got {sources!r}")
        src = self.scene_sources
        if self.num_scenes and (src.min() < 0 or src.max() >= len(sources)):
            raise DatasetError(self.path, f"/scenes/source refers outside the {len(sources)} entries of "
                                          "the sources attribute")
        self.sources: list[dict] = sources

    # -- access
    def _check_index(self, i: int) -> int:
        if isinstance(i, (bool, np.bool_)) or not isinstance(i, (int, np.integer)):
            raise TypeError(f"scene index: expected an int, got {type(i).__name__}")
        if not -self.num_scenes <= i < self.num_scenes:
            raise IndexError(f"scene index {i} out of range for {self.num_scenes} scenes in {self.path}")
        return int(i) % self.num_scenes

    def scene(self, i: int) -> SceneRecord:
        """Scene at row ``i`` (reads its images from disk)."""
        i = self._check_index(i)
        small = self._small
        try:
            scene = json.loads(small["scene"][i])
        except ValueError as err:
            raise DatasetError(self.path, f"/scenes/scene[{i}] is not valid JSON: {err}") from err
        return SceneRecord(
            rgb=self._read("/scenes/rgb", i), depth=self._read("/scenes/depth", i),
            mask=self._read("/scenes/mask", i), intrinsics=small["intrinsics"][i].copy(),
            extrinsics=small["extrinsics"][i].copy(), object_name=str(small["object_name"][i]),
            object_pose=small["object_pose"][i].copy(), seed=int(small["seed"][i]), scene=scene)

    def trials(self) -> TrialTable:
        """All trials (a copy)."""
        return self._trials.select(slice(None))

    def trials_for_scene(self, i: int) -> TrialTable:
        """The trials of the scene at row ``i``."""
        i = self._check_index(i)
        return self._trials.select(slice(self._offsets[i], self._offsets[i + 1]))

    def iter_scenes(self) -> Iterator[tuple[SceneRecord, TrialTable]]:
        """(scene, its trials) for every row, in order."""
        for i in range(self.num_scenes):
            yield self.scene(i), self.trials_for_scene(i)

    def scenes_of_object(self, name: str) -> np.ndarray:
        """Rows of the scenes of one object."""
        return np.flatnonzero(self.object_names == name)

    def verify(self) -> None:
        """Read every chunk (checksums included); raise DatasetError on the first bad one."""
        for name in IMAGE_FIELDS:
            for i in range(self.num_scenes):
                self._read(f"/scenes/{name}", i)

    def close(self) -> None:
        """Close the file (idempotent)."""
        if self._file is not None and self._pid == os.getpid():
            with contextlib.suppress(Exception):
                self._file.close()
        self._file = None

    def __enter__(self) -> GraspDataset:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    def __getstate__(self) -> dict[str, Any]:
        return {"path": self.path}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__init__(state["path"])  # type: ignore[misc]

    def __len__(self) -> int:
        return self.num_scenes

    def __repr__(self) -> str:
        return f"GraspDataset({str(self.path)!r}, scenes={self.num_scenes}, trials={self.num_trials})"


# ----------------------------------------------------------------------------------------------------
# Merge, select, split


def _copy_rows(output: Path, parts: Sequence[tuple[GraspDataset, np.ndarray]], attrs: dict[str, Any],
               source_of: Sequence[np.ndarray], overwrite: bool) -> None:
    """Write the rows ``rows`` of each dataset, in order, to ``output`` (atomically)."""
    if output.exists() and not overwrite:
        raise FileExistsError(f"{output}: exists (pass overwrite=True to replace it)")
    for ds, _ in parts:
        if output.resolve() == ds.path.resolve():
            raise ValueError(f"{output}: the output is also an input")
    plan = [(ds, int(r)) for ds, rows in parts for r in rows]
    tables, collection_index = [], []
    for new_row, (ds, row) in enumerate(plan):
        tables.append(ds.trials_for_scene(row).with_scene_index(new_row))
        collection_index.append(ds.collection_indices[row])
    trials = TrialTable.concat(tables)
    source = np.concatenate([np.asarray(s, dtype=np.int64) for s in source_of]) if source_of else np.zeros(0, np.int64)
    n = len(plan)
    _atomic_replace(output, lambda tmp: _write_h5(tmp, n, lambda i: plan[i][0].scene(plan[i][1]), trials, attrs,
                                                  np.asarray(collection_index, dtype=np.int64), source,
                                                  DEFAULT_COMPRESSION))


def merge_datasets(inputs: Sequence[str | os.PathLike], output: str | os.PathLike, overwrite: bool = False) -> None:
    """Concatenate files (scenes in input order) into ``output``.

    Inputs must share env_id, renderer and image size. The merged ``env_kwargs`` keeps the entries all
    inputs agree on; each input's own attributes stay in ``sources`` (and ``/scenes/source`` says which).
    """
    if not inputs:
        raise ValueError("merge_datasets: no inputs")
    output = Path(output)
    with contextlib.ExitStack() as stack:
        datasets = [stack.enter_context(GraspDataset(p)) for p in inputs]
        first = datasets[0]
        for ds in datasets[1:]:
            for key in ("env_id", "renderer", "image_height", "image_width"):
                if ds.attrs[key] != first.attrs[key]:
                    raise ValueError(f"merge_datasets: {ds.path} has {key}={ds.attrs[key]!r} but "
                                     f"{first.path} has {first.attrs[key]!r}")
        common_kwargs = {k: v for k, v in first.attrs["env_kwargs"].items()
                         if all(k in ds.attrs["env_kwargs"] and canonical_json(ds.attrs["env_kwargs"][k])
                                == canonical_json(v) for ds in datasets)}
        sources, source_of = [], []
        for ds in datasets:
            offset = len(sources)
            sources.extend({**s, "file": ds.path.name} for s in ds.sources)
            source_of.append(ds.scene_sources + offset)
        attrs = {
            **default_attrs(),
            **{k: first.attrs[k] for k in ("env_id", "renderer", "image_height", "image_width")},
            "env_kwargs": common_kwargs,
            "collection": {"merged_from": [ds.path.name for ds in datasets]},
            "complete": all(ds.attrs["complete"] for ds in datasets),
            "sources": sources,
        }
        _copy_rows(output, [(ds, np.arange(ds.num_scenes)) for ds in datasets], attrs, source_of, overwrite)


def _subset_attrs(ds: GraspDataset, description: dict[str, Any]) -> dict[str, Any]:
    attrs = dict(ds.attrs)
    attrs.update(created=default_attrs()["created"], package_version=_package_version(),
                 collection={**description, "from": ds.path.name, "from_collection": ds.attrs["collection"]})
    return attrs


def _write_subset(ds: GraspDataset, rows: np.ndarray, output: Path, description: dict[str, Any],
                  overwrite: bool) -> None:
    rows = np.sort(np.asarray(rows, dtype=np.int64))
    _copy_rows(output, [(ds, rows)], _subset_attrs(ds, description), [ds.scene_sources[rows]], overwrite)


def select_objects(input: str | os.PathLike, output: str | os.PathLike, names: Sequence[str],
                   overwrite: bool = False) -> None:
    """Write the scenes (and their trials) of the named objects to ``output``, in their original order."""
    if isinstance(names, str):
        names = [names]
    with GraspDataset(input) as ds:
        available = sorted(set(ds.object_names.tolist()))
        unknown = [n for n in names if n not in available]
        if unknown:
            raise ValueError(f"select_objects: objects {unknown} not in {ds.path} (it has {available})")
        rows = np.flatnonzero(np.isin(ds.object_names, list(names)))
        _write_subset(ds, rows, Path(output), {"selected_objects": sorted(names)}, overwrite)


def _fraction_rows(ds: GraspDataset, fractions: Sequence[float], seed: int) -> list[np.ndarray]:
    """Scene rows per output: each object's scenes shuffled and cut by the fractions (largest remainder)."""
    rng = np.random.default_rng(seed)
    out: list[list[int]] = [[] for _ in fractions]
    for name in sorted(set(ds.object_names.tolist())):
        rows = rng.permutation(ds.scenes_of_object(name))
        exact = np.asarray(fractions) * len(rows)
        counts = np.floor(exact).astype(int)
        remainder_order = np.argsort(-(exact - counts), kind="stable")
        counts[remainder_order[: len(rows) - counts.sum()]] += 1
        for k, piece in enumerate(np.split(rows, np.cumsum(counts)[:-1])):
            out[k].extend(piece.tolist())
    return [np.sort(np.asarray(rows, dtype=np.int64)) for rows in out]


def split_dataset(input: str | os.PathLike, outputs: Mapping[str | os.PathLike, float | Sequence[str]],
                  seed: int = 0, overwrite: bool = False) -> dict[Path, np.ndarray]:
    """Split by scene (never by trial) into several files; return each output's rows of the input.

    ``outputs`` maps each output path either to a fraction (all fractions > 0 summing to 1; every
    object's scenes are shuffled with ``seed`` and cut by the fractions) or to a list of object names
    (disjoint groups). The two forms cannot be mixed.
    """
    if not outputs:
        raise ValueError("split_dataset: no outputs")
    values = list(outputs.values())
    by_fraction = all(isinstance(v, (float, int)) and not isinstance(v, bool) for v in values)
    by_object = all(isinstance(v, (list, tuple)) and all(isinstance(n, str) for n in v) for v in values)
    if not (by_fraction or by_object):
        raise TypeError("split_dataset: outputs must map every path to a fraction, or every path to a list "
                        f"of object names; got {values!r}")
    paths = [Path(p) for p in outputs]
    with GraspDataset(input) as ds:
        if by_fraction:
            fractions = np.asarray(values, dtype=float)
            if (fractions <= 0).any() or abs(fractions.sum() - 1.0) > 1e-9:
                raise ValueError(f"split_dataset: fractions must be > 0 and sum to 1, got {values}")
            rows_per_output = _fraction_rows(ds, values, seed)
            descriptions = [{"split_fraction": float(fr), "split_seed": seed} for fr in values]
        else:
            names = [n for v in values for n in v]
            if len(names) != len(set(names)):
                raise ValueError(f"split_dataset: object groups overlap: {values}")
            unknown = sorted(set(names) - set(ds.object_names.tolist()))
            if unknown:
                raise ValueError(f"split_dataset: objects {unknown} not in {ds.path}")
            rows_per_output = [np.flatnonzero(np.isin(ds.object_names, list(v))) for v in values]
            descriptions = [{"selected_objects": sorted(v)} for v in values]
        for path in paths:
            if path.exists() and not overwrite:
                raise FileExistsError(f"{path}: exists (pass overwrite=True to replace it)")
        for path, rows, description in zip(paths, rows_per_output, descriptions):
            _write_subset(ds, rows, path, description, overwrite)
    return dict(zip(paths, rows_per_output))


# ----------------------------------------------------------------------------------------------------
# Crash-safe collection writer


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
    _fsync_path(directory, directory=True)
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
        _filter_kwargs(compression)
        self._snapshot_interval_s = float(snapshot_interval_s)
        if snapshot_every is not None and (not isinstance(snapshot_every, int) or snapshot_every < 1):
            raise ValueError(f"snapshot_every: expected None or an int >= 1, got {snapshot_every!r}")
        self._snapshot_every = snapshot_every
        self._finalized = False
        requested = _complete_attrs({**attrs, "collection": dict(collection)}, None)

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
            _atomic_replace(manifest_path, lambda tmp: tmp.write_text(canonical_json(attrs)), self.parts)
        return attrs

    # -- state, always derived from disk
    @staticmethod
    def _refuse_if_different(where: Path, stored: Mapping[str, Any], requested: Mapping[str, Any]) -> None:
        if canonical_json(identity(stored)) != canonical_json(identity(requested)):
            raise CollectionMismatchError(
                where, "was collected with different arguments, refusing to overwrite it or mix data: "
                f"{_describe_difference(identity(stored), identity(requested))}. Use another output path, "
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

            attrs = {**self.attrs, "complete": complete, "sources": [_source_entry(self.attrs)]}
            n = len(order)
            _atomic_replace(self.path, lambda tmp: _write_h5(tmp, n, scene_at, trials, attrs, np.asarray(order),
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


# ----------------------------------------------------------------------------------------------------
# Summary and synthetic data


def summarize(ds: GraspDataset) -> dict[str, Any]:
    """Counts of a dataset: per object scenes/trials/successes, failure reasons, size on disk."""
    trials = ds.trials()
    object_of_trial = ds.object_names[trials.scene_index] if len(trials) else np.zeros(0, dtype=str)
    per_object = {}
    for name in sorted(set(ds.object_names.tolist())):
        sel = object_of_trial == name
        n = int(sel.sum())
        per_object[name] = {"scenes": int((ds.object_names == name).sum()), "trials": n,
                            "successes": int(trials.success[sel].sum()),
                            "success_ratio": float(trials.success[sel].mean()) if n else float("nan")}
    reasons, counts = np.unique(trials.failure_reason, return_counts=True)
    order = {r: i for i, r in enumerate(KNOWN_FAILURE_REASONS)}
    failure_counts = dict(sorted(zip(reasons.tolist(), counts.tolist()), key=lambda kv: (order.get(kv[0], 99), kv[0])))
    size = ds.path.stat().st_size
    return {"path": str(ds.path), "scenes": ds.num_scenes, "trials": ds.num_trials,
            "success_ratio": float(trials.success.mean()) if len(trials) else float("nan"),
            "objects": per_object, "failure_reasons": failure_counts, "bytes": size,
            "bytes_per_1000_trials": size / ds.num_trials * 1000 if ds.num_trials else float("nan"),
            "image_size": ds.image_size, "complete": ds.attrs["complete"], "env_id": ds.attrs["env_id"],
            "renderer": ds.attrs["renderer"], "created": ds.attrs["created"]}


def format_summary(summary: Mapping[str, Any]) -> str:
    """The summary of ``summarize`` as readable text."""
    lines = [
        f"{summary['path']}: {summary['env_id']} ({summary['renderer']}), images {summary['image_size'][0]}x"
        f"{summary['image_size'][1]}, created {summary['created']}" + ("" if summary["complete"] else
                                                                          "  [INCOMPLETE collection]"),
        f"{summary['scenes']} scenes, {summary['trials']} trials, success ratio {summary['success_ratio']:.3f}",
        f"size {summary['bytes'] / 1e6:.3f} MB, {summary['bytes_per_1000_trials'] / 1e6:.3f} MB per 1000 trials",
        f"{'object':<20} {'scenes':>7} {'trials':>7} {'success':>8} {'ratio':>6}",
    ]
    for name, row in summary["objects"].items():
        lines.append(f"{name:<20} {row['scenes']:>7} {row['trials']:>7} {row['successes']:>8} "
                     f"{row['success_ratio']:>6.3f}")
    lines.append("failure reasons: " + ", ".join(f"{k} {v}" for k, v in summary["failure_reasons"].items()))
    return "\n".join(lines)


def synthetic_scene(rng: np.random.Generator, index: int = 0, height: int = 32, width: int = 32,
                    trials_per_scene: int = 5, object_name: str = "box") -> tuple[SceneRecord, TrialTable]:
    """A random scene and its trials with every field filled (for tests of code that reads the store)."""
    rgb = rng.integers(0, 256, size=(height, width, 3), dtype=np.uint8)
    depth = rng.uniform(0.5, 1.0, size=(height, width)).astype(np.float32)
    mask = (rng.random((height, width)) < 0.2).astype(np.uint8)
    f = 0.5 * width / np.tan(np.deg2rad(30))
    intrinsics = np.array([[f, 0, width / 2], [0, f, height / 2], [0, 0, 1]])
    extrinsics = np.eye(4)
    extrinsics[:3, :3] = np.diag([1.0, -1.0, -1.0])
    extrinsics[:3, 3] = [0.0, 0.0, 0.7 + rng.uniform(-0.01, 0.01)]
    quat = rng.normal(size=4)
    pose = np.concatenate([rng.uniform(-0.1, 0.1, 3), quat / np.linalg.norm(quat)])
    action = rng.uniform(-1, 1, size=(trials_per_scene, 3)).astype(np.float32)
    pixel = np.stack([(action[:, 0] + 1) / 2 * width, (action[:, 1] + 1) / 2 * height], axis=1)
    success = rng.random(trials_per_scene) < 0.3
    reasons = rng.choice(np.array(KNOWN_FAILURE_REASONS[1:]), size=trials_per_scene)
    grasp = rng.normal(size=(trials_per_scene, 7))
    grasp[:, 3:] /= np.linalg.norm(grasp[:, 3:], axis=1, keepdims=True)
    scene = SceneRecord(rgb=rgb, depth=depth, mask=mask, intrinsics=intrinsics, extrinsics=extrinsics,
                        object_name=object_name, object_pose=pose, seed=int(rng.integers(0, 2**62)),
                        scene={"object": object_name, "pose": pose.tolist(), "index": index})
    trials = TrialTable(scene_index=np.full(trials_per_scene, index), pixel=pixel.astype(np.float32),
                        theta=(np.pi * action[:, 2]).astype(np.float32), action=action, success=success,
                        grasp_pose=grasp, failure_reason=np.where(success, "none", reasons),
                        lift_height=np.where(success, rng.uniform(0.1, 0.2, trials_per_scene), 0.0).astype(np.float32))
    return scene, trials
