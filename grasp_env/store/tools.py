"""Tools over store files: merge several into one, select objects, split by scene (by fraction or by
object). Every output is written atomically, keeps each scene's trials and records where it came from."""

from __future__ import annotations

import contextlib
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from grasp_env.store.atomic import atomic_replace
from grasp_env.store.attrs import default_attrs, package_version
from grasp_env.store.reader import GraspDataset
from grasp_env.store.schema import TrialTable, canonical_json
from grasp_env.store.write import DEFAULT_COMPRESSION, write_h5


def _copy_rows(
    output: Path,
    parts: Sequence[tuple[GraspDataset, np.ndarray]],
    attrs: dict[str, Any],
    source_of: Sequence[np.ndarray],
    overwrite: bool,
) -> None:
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
    atomic_replace(
        output,
        lambda tmp: write_h5(
            tmp,
            n,
            lambda i: plan[i][0].scene(plan[i][1]),
            trials,
            attrs,
            np.asarray(collection_index, dtype=np.int64),
            source,
            DEFAULT_COMPRESSION,
        ),
    )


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
                    raise ValueError(
                        f"merge_datasets: {ds.path} has {key}={ds.attrs[key]!r} but "
                        f"{first.path} has {first.attrs[key]!r}"
                    )
        common_kwargs = {
            k: v
            for k, v in first.attrs["env_kwargs"].items()
            if all(
                k in ds.attrs["env_kwargs"] and canonical_json(ds.attrs["env_kwargs"][k]) == canonical_json(v)
                for ds in datasets
            )
        }
        sources: list[dict[str, Any]] = []
        source_of: list[np.ndarray] = []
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
    attrs.update(
        created=default_attrs()["created"],
        package_version=package_version(),
        collection={**description, "from": ds.path.name, "from_collection": ds.attrs["collection"]},
    )
    return attrs


def _write_subset(
    ds: GraspDataset, rows: np.ndarray, output: Path, description: dict[str, Any], overwrite: bool
) -> None:
    rows = np.sort(np.asarray(rows, dtype=np.int64))
    _copy_rows(output, [(ds, rows)], _subset_attrs(ds, description), [ds.scene_sources[rows]], overwrite)


def select_objects(
    input: str | os.PathLike, output: str | os.PathLike, names: Sequence[str], overwrite: bool = False
) -> None:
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


def split_dataset(
    input: str | os.PathLike,
    outputs: Mapping[str | os.PathLike, float | Sequence[str]],
    seed: int = 0,
    overwrite: bool = False,
) -> dict[Path, np.ndarray]:
    """Split by scene (never by trial) into several files; return each output's rows of the input.

    ``outputs`` maps each output path either to a fraction (all fractions > 0 summing to 1; every
    object's scenes are shuffled with ``seed`` and cut by the fractions) or to a list of object names
    (disjoint groups). The two forms cannot be mixed.
    """
    if not outputs:
        raise ValueError("split_dataset: no outputs")
    values = list(outputs.values())
    given_fractions = [v for v in values if isinstance(v, (float, int)) and not isinstance(v, bool)]
    groups = [v for v in values if isinstance(v, (list, tuple)) and all(isinstance(n, str) for n in v)]
    by_fraction = len(given_fractions) == len(values)
    by_object = len(groups) == len(values)
    if not (by_fraction or by_object):
        raise TypeError(
            "split_dataset: outputs must map every path to a fraction, or every path to a list "
            f"of object names; got {values!r}"
        )
    paths = [Path(p) for p in outputs]
    descriptions: list[dict[str, Any]]
    with GraspDataset(input) as ds:
        if by_fraction:
            fractions = np.asarray(given_fractions, dtype=float)
            if (fractions <= 0).any() or abs(fractions.sum() - 1.0) > 1e-9:
                raise ValueError(f"split_dataset: fractions must be > 0 and sum to 1, got {values}")
            rows_per_output = _fraction_rows(ds, given_fractions, seed)
            descriptions = [{"split_fraction": float(fr), "split_seed": seed} for fr in given_fractions]
        else:
            names = [n for v in groups for n in v]
            if len(names) != len(set(names)):
                raise ValueError(f"split_dataset: object groups overlap: {values}")
            unknown = sorted(set(names) - set(ds.object_names.tolist()))
            if unknown:
                raise ValueError(f"split_dataset: objects {unknown} not in {ds.path}")
            rows_per_output = [np.flatnonzero(np.isin(ds.object_names, list(v))) for v in groups]
            descriptions = [{"selected_objects": sorted(v)} for v in groups]
        for path in paths:
            if path.exists() and not overwrite:
                raise FileExistsError(f"{path}: exists (pass overwrite=True to replace it)")
        for path, rows, description in zip(paths, rows_per_output, descriptions):
            _write_subset(ds, rows, path, description, overwrite)
    return dict(zip(paths, rows_per_output))
