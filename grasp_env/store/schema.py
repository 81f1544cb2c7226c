"""The store's schema (version 3; versions 1 and 2 read too): the layout of a file, its attributes, and its records
in memory.

:data:`SCENE_SPEC` and :data:`TRIAL_SPEC` give each dataset's dtype and shape (``/scenes/...`` per scene,
``/trials/...`` per trial); :data:`REQUIRED_ATTRS` the file attributes. A scene of several objects stores its
layout as ``object_name`` and its objects in ``objects`` / ``object_poses``; a version-1 file reads as single-object
scenes. :class:`SceneRecord` and :class:`TrialTable` check dtypes and shapes and refuse lossy conversions. Numpy
only. The layout table and the storage choices: docs/design/store.md.
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np

from grasp_env.conventions import FAILURE_REASONS, SCENE_LAYOUTS
from grasp_env.errors import UserError
from grasp_env.validate import check_choice

SCHEMA = "grasp_features.dataset"
#: Version 3: a scene of a randomized env holds its draw in the scene's ``"randomization"`` entry (replayed with
#: it; :mod:`grasp_env.sim.randomization`); a version 1 or 2 file's scenes are nominal.
SCHEMA_VERSION = 3
#: The versions the reader reads.
READABLE_VERSIONS = (1, 2, 3)

# Attributes every file carries. Those in VOLATILE_ATTRS may differ between runs of the same collection.
REQUIRED_ATTRS = (
    "schema",
    "schema_version",
    "env_id",
    "env_kwargs",
    "renderer",
    "image_height",
    "image_width",
    "package_version",
    "created",
    "collection",
    "complete",
    "sources",
)
RESERVED_ATTRS = ("schema", "schema_version", "json_attrs", "sources", "complete")
VOLATILE_ATTRS = ("created", "package_version", "git_commit")

# The failure reasons of the env, in display order. Others are stored as given.
KNOWN_FAILURE_REASONS = FAILURE_REASONS

STR = "str"  # marker dtype of string fields


class DatasetError(UserError):
    """A dataset file that is missing, unreadable, truncated, corrupt, or of another schema."""

    def __init__(self, path: str | os.PathLike, problem: str) -> None:
        self.path = Path(path)
        self.problem = problem
        super().__init__(f"{self.path}: {problem}")


class CollectionMismatchError(DatasetError):
    """An existing file (or journal) was collected with different arguments; it is never overwritten."""


def coerce_array(name: str, value: Any, dtype: Any, tail: tuple[int, ...], batched: bool) -> np.ndarray:
    """Return ``value`` as an array of ``dtype`` and shape ``(n, *tail)`` (or ``tail``); raise if lossy."""
    arr = np.asarray(value)
    expected_ndim = len(tail) + (1 if batched else 0)
    shape_ok = arr.ndim == expected_ndim and tuple(arr.shape[expected_ndim - len(tail) :]) == tail
    if not shape_ok:
        want = ("(n, " + ", ".join(map(str, tail)) + ")") if batched else str(tail)
        raise ValueError(f"{name}: expected shape {want}, got {arr.shape}")
    if dtype is STR:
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
    "object_name": (STR, ()),
    "object_pose": (np.float64, (7,)),
    "seed": (np.int64, ()),
    "scene": (STR, ()),
    "layout": (STR, ()),
    "objects": (STR, ()),
    "object_poses": (STR, ()),
}
#: The scene datasets version 2 added (a version-1 file has the others).
SCENE_SPEC_V2_FIELDS = ("layout", "objects", "object_poses")
#: SceneRecord fields stored as JSON strings in a file.
JSON_SCENE_FIELDS = ("scene", "objects", "object_poses")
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
    "failure_reason": (STR, ()),
    "lift_height": (np.float32, ()),
}
IMAGE_FIELDS = ("rgb", "depth", "mask")


def scene_field_value(record: SceneRecord, name: str) -> Any:
    """The value a file stores for the SceneRecord field ``name`` (JSON strings for :data:`JSON_SCENE_FIELDS`)."""
    value = getattr(record, name)
    if name == "objects":
        return canonical_json(list(value))
    if name == "object_poses":
        return canonical_json(value.tolist())
    return canonical_json(value) if name == "scene" else value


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
    """One scene: the rendered images, the camera, the object(s) and what is needed to replay it.

    A single-object scene needs only the first nine fields (``layout``, ``objects`` and ``object_poses`` follow
    from them); a scene of several objects has ``object_name`` = its layout, ``object_pose`` NaN, and its objects'
    keys and frame poses in ``objects`` and ``object_poses`` (docs/design/store.md)."""

    rgb: np.ndarray  # (H, W, 3) uint8
    depth: np.ndarray  # (H, W) float32, metres
    mask: np.ndarray  # (H, W) uint8, 1 = object pixel
    intrinsics: np.ndarray  # (3, 3) float64, K
    extrinsics: np.ndarray  # (4, 4) float64, camera-to-world
    object_name: str
    object_pose: np.ndarray  # (7,) float64, x y z qx qy qz qw
    seed: int
    scene: dict  # the env's scene description (JSON-serialisable)
    layout: str = "single"
    objects: tuple[str, ...] | None = None  # default: (object_name,)
    object_poses: np.ndarray | None = None  # (K, 7) float64; default: object_pose[None]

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
        self.depth = coerce_array("depth", depth, np.float32, (height, width), batched=False)
        mask = np.asarray(self.mask)
        if mask.dtype not in (np.uint8, np.bool_):
            raise TypeError(f"mask: expected uint8 or bool, got {mask.dtype}")
        mask = coerce_array("mask", mask, np.uint8, (height, width), batched=False)
        if mask.size and mask.max() > 1:
            raise ValueError(f"mask: expected values in {{0, 1}}, got max {mask.max()}")
        self.mask = mask
        self.intrinsics = coerce_array("intrinsics", self.intrinsics, np.float64, (3, 3), batched=False)
        self.extrinsics = coerce_array("extrinsics", self.extrinsics, np.float64, (4, 4), batched=False)
        self.object_pose = coerce_array("object_pose", self.object_pose, np.float64, (7,), batched=False)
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
        self._check_objects()

    def _check_objects(self) -> None:
        check_choice("layout", self.layout, SCENE_LAYOUTS)
        single = self.layout == "single"
        if self.objects is None:
            if not single:
                raise ValueError(f"objects: a {self.layout} scene needs its objects' keys")
            self.objects = (self.object_name,)
        self.objects = tuple(self.objects)
        if not self.objects or not all(isinstance(k, str) and k and "\0" not in k for k in self.objects):
            raise ValueError(f"objects: expected non-empty keys without NUL, got {self.objects!r}")
        if single and self.objects != (self.object_name,):
            raise ValueError(
                f"objects: a single-object scene holds (object_name,) = ({self.object_name!r},), got {self.objects!r}"
            )
        if not single and self.object_name != self.layout:
            raise ValueError(
                f"object_name: a scene of several objects is named by its layout {self.layout!r}, "
                f"got {self.object_name!r}"
            )
        if self.object_poses is None:
            if not single:
                raise ValueError(f"object_poses: a {self.layout} scene needs its objects' poses")
            self.object_poses = self.object_pose[None]
        self.object_poses = coerce_array("object_poses", self.object_poses, np.float64, (7,), batched=True)
        if len(self.object_poses) != len(self.objects):
            raise ValueError(f"object_poses: {len(self.object_poses)} poses for {len(self.objects)} objects")

    @property
    def image_size(self) -> tuple[int, int]:
        """(height, width) of the images."""
        return self.rgb.shape[0], self.rgb.shape[1]


@dataclass(eq=False)
class TrialTable:
    """Grasp trials as parallel numpy arrays (one row per trial); see TRIAL_SPEC for dtypes."""

    scene_index: np.ndarray  # (T,) int64
    pixel: np.ndarray  # (T, 2) float32, (u, v)
    theta: np.ndarray  # (T,) float32, radians
    action: np.ndarray  # (T, 3) float32, normalised action
    success: np.ndarray  # (T,) bool
    grasp_pose: np.ndarray  # (T, 7) float64, world TCP pose
    failure_reason: np.ndarray  # (T,) str
    lift_height: np.ndarray  # (T,) float32, metres

    def __post_init__(self) -> None:
        for name, (dtype, tail) in TRIAL_SPEC.items():
            setattr(self, name, coerce_array(name, getattr(self, name), dtype, tail, batched=True))
        lengths = {name: len(getattr(self, name)) for name in TRIAL_SPEC}
        if len(set(lengths.values())) > 1:
            raise ValueError(f"TrialTable: fields have different lengths {lengths}")

    def __len__(self) -> int:
        return len(self.scene_index)

    @classmethod
    def empty(cls) -> TrialTable:
        """A table with no trials."""
        return cls(
            **{
                name: np.zeros((0, *tail), dtype=("<U1" if dt is STR else dt))
                for name, (dt, tail) in TRIAL_SPEC.items()
            }
        )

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
        # lists, which __post_init__ coerces to the fields' arrays (as it does any array-like)
        columns: dict[str, Any] = {name: [row[name] for row in rows] for name in TRIAL_SPEC}
        return cls(**columns)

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
            raise ValueError(
                f"pixel: coordinates beyond the image (W, H) = {image_size[::-1]} "
                f"(max u {self.pixel[:, 0].max()}, max v {self.pixel[:, 1].max()})"
            )
        if (self.scene_index < 0).any():
            raise ValueError(f"scene_index: negative values (min {self.scene_index.min()})")
        mismatch = self.success != (self.failure_reason == "none")
        if mismatch.any():
            i = int(np.flatnonzero(mismatch)[0])
            raise ValueError(
                f"trial {i}: success={bool(self.success[i])} but failure_reason="
                f'{self.failure_reason[i]!r} ("none" iff success)'
            )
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
