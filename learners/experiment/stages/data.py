"""The data stages: the run's single-object store and clutter stores (collected, or resumed and reused from the
cache by key) and the held-out scenes (their own seed stream, checked disjoint from the stored training scenes);
also the report's data section."""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import learners.evaluation.closed_loop as ev
from grasp_env.collection.spec import CollectFn, CollectionSpec
from learners.experiment.config import ExperimentConfig
from learners.experiment.context import Log
from learners.experiment.provenance import data_key

#: The collector's summary of a store (:func:`grasp_env.collection.collector.collect`'s ``summary``, JSON-able).
CollectionSummary = Mapping[str, Any]


@dataclass(frozen=True)
class ClutterStore:
    """:param path: a clutter store.
    :param summary: its collector's summary.
    :param seed: its collection seed."""

    path: str
    summary: CollectionSummary
    seed: int


@dataclass(frozen=True)
class RandomizedStore:
    """:param path: the single-object store collected under domain randomization (``robustness.randomization``).
    :param summary: its collector's summary.
    :param key: its cache key (:func:`learners.experiment.provenance.data_key`, the randomization hashed in)."""

    path: str
    summary: CollectionSummary
    key: str


@dataclass(frozen=True)
class DataResult:
    """:param path: the single-object store.
    :param summary: its collector's summary.
    :param fingerprint: the caller's facts that shape the data beside the collection arguments (part of the key).
    :param collection_seeds: how the scene seeds are made, in words.
    :param clutter: layout -> its clutter store (None: no clutter network).
    :param randomized: the store collected under domain randomization (None: ``robustness.train_randomized`` off)."""

    path: str
    summary: CollectionSummary
    fingerprint: Mapping[str, Any]
    collection_seeds: str
    clutter: Mapping[str, ClutterStore] | None = None
    randomized: RandomizedStore | None = None


@dataclass(frozen=True)
class HeldOutResult:
    """:param seed: the evaluation seed.
    :param scenes_per_object: held-out scenes per object.
    :param seed_rule: how their reset seeds are made, in words.
    :param seeds: object -> its scenes' reset seeds.
    :param disjoint_from_training: their check against the training store
        (:func:`learners.evaluation.closed_loop.check_heldout_against_training`)."""

    seed: int
    scenes_per_object: int
    seed_rule: str
    seeds: Mapping[str, tuple[int, ...]]
    disjoint_from_training: Mapping[str, Any]


def ensure_data(
    config: ExperimentConfig, collect: CollectFn, fingerprint: Mapping[str, Any], log: Log | None = None
) -> tuple[Path, dict[str, Any]]:
    """Collect the run's store, or resume or reuse it: ``<cache_dir>/<data_key(...)>/grasps.h5``.

    :param config: the run's configuration (``data``, the objects).
    :param collect: the collector, called as ``collect(path, objects, spec, progress=log.progress)``.
    :param fingerprint: JSON-able facts that change the data without changing the collection arguments.
    :param log: the run's log (None: a new one).
    :returns: the store's path and the collector's summary."""
    return ensure_objects_data(config, config.all_objects, collect, fingerprint, log)


def ensure_objects_data(
    config: ExperimentConfig,
    objects: Sequence[str],
    collect: CollectFn,
    fingerprint: Mapping[str, Any],
    log: Log | None = None,
) -> tuple[Path, dict[str, Any]]:
    """:func:`ensure_data` for other ``objects`` than the run's, collected as the run's data are (its
    ``data`` section and cache)."""
    from grasp_env.collection.policies import QuasiRandomPolicy

    return _ensure_store(
        config.data,
        list(objects),
        QuasiRandomPolicy().describe(),
        fingerprint,
        config.data.cache_dir,
        collect,
        log or Log(),
    )


def ensure_clutter_data(
    config: ExperimentConfig, collect: CollectFn, fingerprint: Mapping[str, Any], log: Log | None = None
) -> dict[str, tuple[Path, dict[str, Any]]]:
    """Collect (or resume or reuse) the clutter store of each of ``clutter.layouts``
    (``<cache_dir>/<layout>_<data_key(...)>/grasps.h5``, :meth:`learners.experiment.config.ClutterSpec.collection`).

    :param config: the run's configuration.
    :param collect: the collector.
    :param fingerprint: as for :func:`ensure_data`.
    :param log: the run's log (None: a new one).
    :returns: layout -> its store's path and the collector's summary."""
    from grasp_env.collection.collector import clutter_quasi_random

    policy, log = clutter_quasi_random().describe(), log or Log()
    return {
        layout: _ensure_store(
            config.clutter.collection(config.data, layout),
            config.all_objects,
            policy,
            fingerprint,
            config.data.cache_dir,
            collect,
            log,
            prefix=f"{layout}_",
        )
        for layout in config.clutter.layouts
    }


def ensure_randomized_data(
    config: ExperimentConfig, collect: CollectFn, fingerprint: Mapping[str, Any], log: Log | None = None
) -> RandomizedStore:
    """Collect (or resume or reuse) the run's single-object store under ``robustness.randomization``: the same
    collection as :func:`ensure_data`'s otherwise, in ``<cache_dir>/randomized_<data_key(...)>/grasps.h5``
    (the key hashes the randomization, so the nominal store is never reused).

    :param config: the run's configuration.
    :param collect: the collector.
    :param fingerprint: as for :func:`ensure_data`.
    :param log: the run's log (None: a new one).
    :returns: the store."""
    from grasp_env.collection.policies import QuasiRandomPolicy

    spec, policy = config.robustness.collection(config.data), QuasiRandomPolicy().describe()
    path, summary = _ensure_store(
        spec, config.all_objects, policy, fingerprint, config.data.cache_dir, collect, log or Log(), "randomized_"
    )
    return RandomizedStore(str(path), summary, path.parent.name)


def _ensure_store(
    spec: CollectionSpec,
    objects: Sequence[str],
    policy: Mapping[str, Any],
    fingerprint: Mapping[str, Any],
    cache_dir: str,
    collect: CollectFn,
    log: Log,
    prefix: str = "",
) -> tuple[Path, dict[str, Any]]:
    key = prefix + data_key(spec, objects, policy, fingerprint)
    path = Path(cache_dir) / key / "grasps.h5"
    path.parent.mkdir(parents=True, exist_ok=True)
    log(f"data: {path} ({'reusing/resuming' if path.exists() else 'collecting'})")
    result = collect(path, list(objects), spec, progress=log.progress)
    summary = dict(result.summary)
    return Path(result.path), json.loads(json.dumps(summary, default=str))


def run(
    config: ExperimentConfig, collect: CollectFn, fingerprint: Mapping[str, Any], log: Log
) -> tuple[DataResult, dict[str, Path]]:
    """The data stage: the single-object store, with ``robustness.train_randomized`` its copy collected under the
    randomization and, when the run benchmarks a clutter network, the clutter stores.

    :param config: the run's configuration.
    :param collect: the collector.
    :param fingerprint: as for :func:`ensure_data`.
    :param log: the run's log.
    :returns: the stores' record and layout -> clutter store (empty: none)."""
    store, summary = ensure_data(config, collect, fingerprint, log)
    seeds = f"scene i: SeedSequence([{config.data.seed}, i]) (grasp_env.collection.collector)"
    randomized = (
        ensure_randomized_data(config, collect, fingerprint, log) if config.robustness.train_randomized else None
    )
    if not (config.clutter.rounds and config.clutter.trains_network):
        return DataResult(str(store), summary, dict(fingerprint), seeds, randomized=randomized), {}
    collected = ensure_clutter_data(config, collect, fingerprint, log)
    clutter = {
        layout: ClutterStore(str(path), found, config.clutter.collection(config.data, layout).seed)
        for layout, (path, found) in collected.items()
    }
    return DataResult(str(store), summary, dict(fingerprint), seeds, clutter, randomized), {
        layout: path for layout, (path, _) in collected.items()
    }


def heldout(
    config: ExperimentConfig, store: Path, env_kwargs: Mapping[str, Any]
) -> tuple[list[ev.HeldOutScene], HeldOutResult]:
    """The held-out-scenes stage.

    :param config: the run's configuration.
    :param store: the single-object store.
    :param env_kwargs: the GraspTuple-v0 arguments of the scenes.
    :returns: ``evaluation.scenes_per_object`` held-out scenes per object and their record.
    :raises ValueError: when a held-out scene shares a seed or a pose with a stored training scene."""
    evaluation = config.evaluation
    scenes = ev.make_heldout_scenes(config.all_objects, evaluation.scenes_per_object, evaluation.seed, env_kwargs)
    disjoint = ev.check_heldout_against_training(scenes, [store])
    return scenes, HeldOutResult(
        evaluation.seed,
        evaluation.scenes_per_object,
        f"SeedSequence([{evaluation.seed}, {ev.HELDOUT_TAG:#x}, object_key(name), k])",
        {name: tuple(s.seed for s in scenes if s.object_name == name) for name in config.all_objects},
        disjoint,
    )


def data_markdown(data: DataResult, held: HeldOutResult) -> list[str]:
    """:param data: the stores' record.
    :param held: the held-out scenes' record.
    :returns: the section of the store, its per-object counts and the held-out scenes' disjointness check."""
    summary = data.summary
    md = [
        "## Data",
        "",
        f"Store `{data.path}`: {summary['scenes']} scenes, {summary['trials']} trials, quasi-random success ratio "
        f"{summary['success_ratio']:.3f}. Collection seeds: {data.collection_seeds}.",
        "",
        "| object | scenes | trials | successes | success ratio |",
        "|---|---|---|---|---|",
    ]
    for name, row in summary["objects"].items():
        md.append(f"| {name} | {row['scenes']} | {row['trials']} | {row['successes']} | {row['success_ratio']:.3f} |")
    if data.randomized is not None:
        found = data.randomized.summary
        md += [
            "",
            f"Store under domain randomization `{data.randomized.path}` (the same collection, key "
            f"`{data.randomized.key}`): {found['scenes']} scenes, {found['trials']} trials, quasi-random success "
            f"ratio {found['success_ratio']:.3f}.",
        ]
    d = held.disjoint_from_training
    md += [
        "",
        f"Held-out scenes: {held.scenes_per_object} per object, reset seeds {held.seed_rule}; checked "
        f"against the {d['training_scenes']} stored training scenes: {d['shared_seeds']} shared seeds, "
        f"{d['shared_poses']} shared object poses.",
        "",
    ]
    return md
