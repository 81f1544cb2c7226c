"""Writing a complete store file: the HDF5 layout of the schema, its compression and chunking, and
:func:`write_dataset`, which writes one atomically."""

from __future__ import annotations

import os
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from grasp_env.store.atomic import atomic_replace
from grasp_env.store.attrs import complete_attrs, encode_attrs, source_entry
from grasp_env.store.schema import (
    IMAGE_FIELDS,
    SCENE_SPEC,
    SCHEMA,
    SCHEMA_VERSION,
    STR,
    TRIAL_SPEC,
    SceneRecord,
    TrialTable,
    coerce_array,
    scene_field_value,
)

# Compression of every dataset: gzip level 4 + shuffle, readable by every HDF5 tool (why, and the figures that
# chose it: docs/design/store.md).
DEFAULT_COMPRESSION: tuple[str, int | None] = ("gzip", 4)


def filter_kwargs(compression: tuple[str, int | None]) -> dict[str, Any]:
    """h5py's dataset filters for ``compression`` (``("gzip", level)`` or ``("lzf", None)``), shuffle and checksums."""
    name, level = compression
    if name not in ("gzip", "lzf"):
        raise ValueError(f"compression: expected 'gzip' or 'lzf', got {name!r}")
    return {
        "compression": name,
        "compression_opts": level if name == "gzip" else None,
        "shuffle": True,
        "fletcher32": True,
    }


def _str_array(values: np.ndarray) -> np.ndarray:
    encoded = np.char.encode(np.asarray(values, dtype=str), "utf-8")
    return encoded.astype(f"S{max(1, encoded.dtype.itemsize)}")


def _write_array(group: h5py.Group, name: str, data: np.ndarray, is_str: bool, filters: dict) -> None:
    if is_str:
        data = _str_array(data)
        data = data.astype(h5py.string_dtype("utf-8", data.dtype.itemsize))
    row_bytes = max(1, data.dtype.itemsize * int(np.prod(data.shape[1:])))
    rows = max(1, min(len(data), 2**18 // row_bytes))  # chunks of about 256 KiB
    group.create_dataset(name, data=data, chunks=(rows, *data.shape[1:]), maxshape=(None, *data.shape[1:]), **filters)


def write_h5(
    path: Path,
    num_scenes: int,
    scene_at: Callable[[int], SceneRecord],
    trials: TrialTable,
    attrs: Mapping[str, Any],
    collection_index: np.ndarray,
    source: np.ndarray,
    compression: tuple[str, int | None],
) -> None:
    """Write a complete file (not atomically); ``scene_at(i)`` is called once per row, in order."""
    height, width = attrs["image_height"], attrs["image_width"]
    filters = filter_kwargs(compression)
    small: dict[str, list] = {name: [] for name in SCENE_SPEC if name not in IMAGE_FIELDS}
    with h5py.File(path, "w") as f:
        stored = {k: v for k, v in attrs.items() if k not in ("schema", "schema_version")}
        for key, value in encode_attrs(stored).items():
            f.attrs[key] = value
        f.attrs["schema"] = SCHEMA
        f.attrs["schema_version"] = SCHEMA_VERSION
        scenes = f.create_group("scenes")
        images = {}
        for name in IMAGE_FIELDS:
            dtype, tail = SCENE_SPEC[name]
            shape = tuple(height if d == "H" else width if d == "W" else d for d in tail)
            images[name] = scenes.create_dataset(
                name, shape=(num_scenes, *shape), dtype=dtype, chunks=(1, *shape), maxshape=(None, *shape), **filters
            )
        for i in range(num_scenes):
            record = scene_at(i)
            if record.image_size != (height, width):
                raise ValueError(f"scene {i}: image size {record.image_size}, file is {(height, width)}")
            for name in IMAGE_FIELDS:
                images[name][i] = getattr(record, name)
            for name in small:
                small[name].append(scene_field_value(record, name))
        for name, values in small.items():
            dtype, tail = SCENE_SPEC[name]
            empty = np.zeros((0, *tail), dtype="<U1" if dtype is STR else dtype)
            array = coerce_array(name, values if values else empty, dtype, tail, batched=True)
            _write_array(scenes, name, array, dtype is STR, filters)
        for name, column in (("collection_index", collection_index), ("source", source)):
            _write_array(scenes, name, coerce_array(name, column, np.int64, (), batched=True), False, filters)
        group = f.create_group("trials")
        for name, (dtype, _) in TRIAL_SPEC.items():
            _write_array(group, name, getattr(trials, name), dtype is STR, filters)


def _check_trials_for_file(trials: TrialTable, num_scenes: int, image_size: tuple[int, int]) -> None:
    trials.check_semantics(image_size)
    if len(trials) and trials.scene_index.max() >= num_scenes:
        raise ValueError(f"trials.scene_index: max {trials.scene_index.max()} but only {num_scenes} scenes")
    if len(trials) > 1 and (np.diff(trials.scene_index) < 0).any():
        raise ValueError("trials.scene_index: must be non-decreasing (trials grouped by scene, in order)")


def write_dataset(
    path: str | os.PathLike,
    scenes: Sequence[SceneRecord],
    trials: TrialTable,
    attrs: Mapping[str, Any],
    compression: tuple[str, int | None] = DEFAULT_COMPRESSION,
) -> None:
    """Write a complete dataset atomically (temp file + os.replace; replaces an existing file).

    ``attrs`` needs env_id, env_kwargs (dict) and renderer; image size, package_version, created and
    collection are filled in when missing. ``trials.scene_index`` are rows of ``scenes``, non-decreasing.
    """
    path = Path(path)
    image_size = scenes[0].image_size if len(scenes) else None
    full = complete_attrs(attrs, image_size)
    _check_trials_for_file(trials, len(scenes), (full["image_height"], full["image_width"]))
    full["complete"] = True
    full["sources"] = [source_entry(full)]
    n = len(scenes)
    atomic_replace(
        path,
        lambda tmp: write_h5(
            tmp, n, scenes.__getitem__, trials, full, np.arange(n), np.zeros(n, dtype=np.int64), compression
        ),
    )
