"""Reading a store file: :class:`GraspDataset` validates a file against the schema on open, keeps the trials
in memory and loads images lazily; every problem is a :class:`~grasp_env.store.schema.DatasetError` naming
the file and what is wrong with it."""

from __future__ import annotations

import contextlib
import json
import os
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from grasp_env.store.attrs import decode_attrs
from grasp_env.store.schema import (
    IMAGE_FIELDS,
    READABLE_VERSIONS,
    REQUIRED_ATTRS,
    SCENE_EXTRA_SPEC,
    SCENE_SPEC,
    SCENE_SPEC_V2_FIELDS,
    SCHEMA,
    STR,
    TRIAL_SPEC,
    DatasetError,
    SceneRecord,
    TrialTable,
)


def _plain(value: Any) -> Any:
    """A numpy scalar (as h5py reads an attribute) as the Python value it holds."""
    return value.item() if isinstance(value, np.generic) else value


class GraspDataset:
    """Reader of a dataset file: validates it on open, keeps the trials in memory, loads images lazily.

    Attributes: ``attrs`` (decoded file attributes), ``schema_version`` (1 or 2: version-1 files read as
    single-object scenes), ``num_scenes``, ``num_trials``, ``image_size`` (H, W), ``object_names``,
    ``layouts``, ``collection_indices`` and ``scene_sources`` (per scene), ``sources`` (the collection runs the
    scenes came from). Use as a context manager. Works after ``fork`` (each process reopens the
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
                raise DatasetError(
                    self.path, f"not a readable HDF5 file ({size} bytes; truncated or corrupt?): {err}"
                ) from err
            self._pid = os.getpid()
        return self._file

    def _read(self, dataset: str, index: Any = ()) -> np.ndarray:
        try:
            return self._h5()[dataset][index]
        except (OSError, ValueError, KeyError) as err:
            raise DatasetError(
                self.path, f"cannot read {dataset}{'' if index == () else f'[{index}]'} (corrupt data?): {err}"
            ) from err

    def _validate_and_load(self) -> None:
        f = self._h5()
        version = self._read_attributes(f)
        scene_spec = {
            name: spec for name, spec in SCENE_SPEC.items() if version >= 2 or name not in SCENE_SPEC_V2_FIELDS
        }
        specs = {"scenes": {**scene_spec, **SCENE_EXTRA_SPEC}, "trials": TRIAL_SPEC}
        lengths = self._check_datasets(f, specs, version)
        self.num_scenes: int = lengths["scenes"]["rgb"]
        self.num_trials: int = lengths["trials"]["scene_index"]
        self._load_scenes(scene_spec)
        self._load_trials()
        self._check_sources()

    def _read_attributes(self, f: h5py.File) -> Any:
        """Check the file attributes (the schema and its version first, then the JSON attributes, the required
        ones and the image size) and keep them; returns the schema version as stored (a value equal to one of
        ``READABLE_VERSIONS``, which messages quote as it is)."""
        try:
            raw_attrs = dict(f.attrs)
        except OSError as err:
            raise DatasetError(self.path, f"cannot read file attributes (corrupt?): {err}") from err
        schema = _plain(raw_attrs.get("schema"))
        if not isinstance(schema, str) or schema != SCHEMA:
            raise DatasetError(self.path, f"not a grasp dataset (attribute schema={schema!r}, expected {SCHEMA!r})")
        version = _plain(raw_attrs.get("schema_version"))
        if version not in READABLE_VERSIONS:
            raise DatasetError(
                self.path,
                f"schema_version {version!r} is not supported (this reader "
                f"reads versions {', '.join(map(str, READABLE_VERSIONS))})",
            )
        self.schema_version: int = int(version)
        try:
            self.attrs: dict[str, Any] = decode_attrs(raw_attrs)
        except (ValueError, KeyError, TypeError) as err:
            raise DatasetError(self.path, f"malformed JSON attribute: {err}") from err
        missing = [k for k in REQUIRED_ATTRS if k not in self.attrs]
        if missing:
            raise DatasetError(self.path, f"missing file attributes {missing}")
        height, width = self.attrs["image_height"], self.attrs["image_width"]
        if not (isinstance(height, int) and isinstance(width, int) and height > 0 and width > 0):
            raise DatasetError(self.path, f"bad image size attributes {height!r} x {width!r}")
        self.image_size = (height, width)
        return version

    def _check_datasets(
        self, f: h5py.File, specs: dict[str, dict[str, tuple[Any, tuple[Any, ...]]]], version: Any
    ) -> dict[str, dict[str, int]]:
        """Check that every dataset of each group's spec is there with its shape and dtype, and that the
        datasets of a group have one length; returns the lengths by group and name."""
        lengths: dict[str, dict[str, int]] = {}
        for group, spec in specs.items():
            for name, (dtype, tail) in spec.items():
                key = f"/{group}/{name}"
                lengths.setdefault(group, {})[name] = self._check_dataset(f, key, dtype, tail, version)
        for group, by_name in lengths.items():
            if len(set(by_name.values())) > 1:
                raise DatasetError(self.path, f"datasets of /{group} have different lengths {by_name}")
        return lengths

    def _check_dataset(self, f: h5py.File, key: str, dtype: Any, tail: tuple[Any, ...], version: Any) -> int:
        """Check that ``key`` is a dataset of rows shaped ``tail`` (``"H"``, ``"W"``: the image size) and of
        ``dtype``; returns its length."""
        obj = f.get(key)
        if not isinstance(obj, h5py.Dataset):
            raise DatasetError(self.path, f"missing dataset {key} (required by schema v{version})")
        height, width = self.image_size
        shape = tuple(height if d == "H" else width if d == "W" else d for d in tail)
        if obj.ndim != 1 + len(shape) or obj.shape[1:] != shape:
            raise DatasetError(
                self.path, f"dataset {key} has shape {obj.shape}, expected (n, {', '.join(map(str, shape))})"
            )
        kind_ok = obj.dtype.kind == "S" if dtype is STR else obj.dtype == np.dtype(dtype)
        if not kind_ok:
            raise DatasetError(
                self.path,
                f"dataset {key} has dtype {obj.dtype}, expected {'utf-8 string' if dtype is STR else np.dtype(dtype)}",
            )
        return obj.shape[0]

    def _load(self, group: str, name: str) -> np.ndarray:
        """A whole dataset, its byte strings decoded as UTF-8."""
        data = self._read(f"/{group}/{name}")
        return np.char.decode(data, "utf-8") if data.dtype.kind == "S" else data

    def _load_scenes(self, scene_spec: dict[str, Any]) -> None:
        """Keep each scene's object, collection, source and the small per-scene fields (not the images)."""
        self.object_names: np.ndarray = self._load("scenes", "object_name")
        self.collection_indices: np.ndarray = self._load("scenes", "collection_index")
        self.scene_sources: np.ndarray = self._load("scenes", "source")
        self._small = {name: self._load("scenes", name) for name in scene_spec if name not in IMAGE_FIELDS}
        self.layouts: np.ndarray = (
            self._small["layout"] if self.schema_version >= 2 else np.full(self.num_scenes, "single")
        )

    def _load_trials(self) -> None:
        """Keep the trials, checking that they refer to scenes of the file and are grouped by scene, and
        where each scene's trials begin."""
        try:
            self._trials = TrialTable(**{name: self._load("trials", name) for name in TRIAL_SPEC})
        except (TypeError, ValueError) as err:
            raise DatasetError(self.path, f"malformed trials: {err}") from err
        index = self._trials.scene_index
        if len(index) and (index.min() < 0 or index.max() >= self.num_scenes):
            raise DatasetError(
                self.path,
                f"/trials/scene_index out of range [0, {self.num_scenes}) (min {index.min()}, max {index.max()})",
            )
        if len(index) > 1 and (np.diff(index) < 0).any():
            raise DatasetError(self.path, "/trials/scene_index is not sorted (trials must be grouped by scene)")
        self._offsets = np.searchsorted(index, np.arange(self.num_scenes + 1))

    def _check_sources(self) -> None:
        """Keep the collection runs the scenes came from, checking that every scene's source is one of them."""
        sources = self.attrs["sources"]
        if not isinstance(sources, list):
            raise DatasetError(self.path, f"attribute sources: expected a JSON list, got {sources!r}")
        src = self.scene_sources
        if self.num_scenes and (src.min() < 0 or src.max() >= len(sources)):
            raise DatasetError(
                self.path, f"/scenes/source refers outside the {len(sources)} entries of the sources attribute"
            )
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
        parsed = {}
        for name in ("scene", *(SCENE_SPEC_V2_FIELDS[1:] if self.schema_version >= 2 else ())):
            try:
                parsed[name] = json.loads(small[name][i])
            except ValueError as err:
                raise DatasetError(self.path, f"/scenes/{name}[{i}] is not valid JSON: {err}") from err
        clutter: dict[str, Any] = (  # SceneRecord's keyword arguments of a version-2 scene
            {}
            if self.schema_version < 2
            else {
                "layout": str(small["layout"][i]),
                "objects": tuple(parsed["objects"]),
                "object_poses": np.asarray(parsed["object_poses"], dtype=np.float64).reshape(-1, 7),
            }
        )
        try:
            return SceneRecord(
                rgb=self._read("/scenes/rgb", i),
                depth=self._read("/scenes/depth", i),
                mask=self._read("/scenes/mask", i),
                intrinsics=small["intrinsics"][i].copy(),
                extrinsics=small["extrinsics"][i].copy(),
                object_name=str(small["object_name"][i]),
                object_pose=small["object_pose"][i].copy(),
                seed=int(small["seed"][i]),
                scene=parsed["scene"],
                **clutter,
            )
        except (TypeError, ValueError) as err:
            raise DatasetError(self.path, f"/scenes row {i} is malformed: {err}") from err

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
