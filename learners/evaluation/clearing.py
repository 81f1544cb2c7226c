"""The clearing benchmark (VGN's clutter removal): R rounds of K objects per layout, GSR and DR with 95% intervals.

Rounds run on a worker pool as :class:`grasp_env.collection.clearing.ClearingJob`, so the scores depend on the
seeds only. A policy has the interface of :mod:`grasp_env.collection.policies`; :class:`ClearingNetworkPolicy`
makes one of a GraspNet (its most confident cell, declining below ``threshold``), :func:`baseline_policies` the
analytic and quasi-random ones. :func:`clearing_scores` adds Wilson intervals on the pooled counts. How the
settings were chosen: docs/design/clearing.md.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from grasp_env.collection.clearing import (
    ClearingJob,
    ClearingProtocol,
    ClearingRound,
    clearing_totals,
    round_seeds,
)
from grasp_env.collection.policies import FailedGraspAvoidance, NoGraspError, failed_grasps
from grasp_env.collection.pool import DriveStats, EnvSpec, WorkerPool, run_all
from grasp_env.conventions import QUALIFIED_CLEAR_ENV_ID
from grasp_env.tables import interval
from learners.evaluation.closed_loop import check_disjoint, store_scene_keys, wilson_interval

if TYPE_CHECKING:
    from learners.model.checkpoint import Checkpoint
    from learners.model.network import GraspNet


#: The analytic grasp's order on clutter (grasp_env.collection.policies.PrincipalAxisPolicy), chosen with its
#: split_jump (docs/design/clearing.md).
ANALYTIC_ORDER = "highest"


def baseline_policies(avoid_failed: FailedGraspAvoidance | None = None) -> dict[str, Any]:
    """The benchmark's baselines by name: ``analytic`` (the principal-axis grasp of each segmented object, the
    highest first; with ``avoid_failed``, the first that is no near copy of a grasp failed since the last success)
    and ``quasi_random`` (the collector's policy on clutter: the paper's quasi-random grasp in the box of one
    segmented object drawn uniformly, :func:`grasp_env.collection.collector.clutter_quasi_random`; random, so it
    does not repeat itself)."""
    from grasp_env.collection.collector import clutter_quasi_random
    from grasp_env.collection.policies import CLUTTER_SPLIT_JUMP, PrincipalAxisPolicy

    return {
        "analytic": PrincipalAxisPolicy(order=ANALYTIC_ORDER, split_jump=CLUTTER_SPLIT_JUMP, avoid_failed=avoid_failed),
        "quasi_random": clutter_quasi_random(),
    }


def clearing_scores(rounds: Sequence[ClearingRound]) -> dict[str, Any]:
    """:func:`grasp_env.collection.clearing.clearing_totals` with the 95% Wilson intervals ``gsr_ci95`` and
    ``dr_ci95``."""
    totals = clearing_totals(rounds)
    totals["gsr_ci95"] = list(wilson_interval(totals["successes"], totals["grasps"])) if totals["grasps"] else None
    totals["dr_ci95"] = list(wilson_interval(totals["objects_cleared"], totals["objects_total"]))
    return totals


def run_clearing(
    pool: WorkerPool,
    policy: Any,
    env_kwargs: Mapping[str, Any],
    rounds: int,
    seed: int,
    env_id: str = QUALIFIED_CLEAR_ENV_ID,
) -> tuple[list[ClearingRound], DriveStats]:
    """``rounds`` clearing rounds of ``policy`` on ``pool`` in GraspClear-v0 made with ``env_kwargs`` (its
    ``layout`` picks the held-out seeds, :func:`grasp_env.collection.clearing.round_seeds`), in round order."""
    layout = env_kwargs.get("layout", "pile")
    items = round_seeds(seed, layout, rounds)
    labels = [f"{layout} round {r}" for r in range(rounds)]
    return run_all(pool, ClearingJob(EnvSpec.of(env_id, env_kwargs), policy), items, labels)


#: The columns :func:`format_benchmark_row` fills, for a header above its rows.
BENCHMARK_HEADER = (
    f"{'method':16s} {'layout':7s} {'GSR':>6s} {'95% CI':>15s} {'DR':>6s} {'95% CI':>15s} "
    f"{'grasps':>6s} {'ends (cleared/failures/declined)':>33s} {'wall s':>7s}"
)


def check_rounds_held_out(stores: Sequence[str | Path], seed: int, layouts: Sequence[str], rounds: int) -> None:
    """Raise a ValueError when a benchmark round's scene seed is also a training scene's of ``stores``."""
    if not stores:
        return
    stored_seeds, _ = store_scene_keys(sorted({Path(p) for p in stores}))
    for layout in layouts:
        check_disjoint([s for s, _ in round_seeds(seed, layout, rounds)], stored_seeds.tolist())


def run_benchmark(
    pool: WorkerPool,
    methods: Mapping[str, tuple[Any, Mapping[str, Any]]],
    layouts: Sequence[str],
    rounds: int,
    seed: int,
    log: Callable[[str], None] | None = None,
) -> dict[str, dict[str, Any]]:
    """The clearing benchmark of every method on every layout: ``methods`` maps a name to its policy and the
    GraspClear-v0 arguments it runs with (its image size, objects, robot, number of objects; the layout is set
    here). Returns ``{name: {layout: {"scores", "wall_s", "worker_cpu_s", "policy", "protocol", "rounds"}}}``
    (JSON-able; ``protocol``: :meth:`ClearingProtocol.to_dict` of the env the rounds ran in); ``log`` gets one
    :func:`format_benchmark_row` per method and layout as it ends."""
    results: dict[str, dict[str, Any]] = {}
    for name, (policy, env_kwargs) in methods.items():
        for layout in layouts:
            start = time.perf_counter()
            kwargs = {**env_kwargs, "layout": layout}
            played, stats = run_clearing(pool, policy, kwargs, rounds, seed)
            entry = {
                "scores": clearing_scores(played),
                "wall_s": time.perf_counter() - start,
                "worker_cpu_s": stats.worker_cpu_s,
                "policy": policy.describe(),
                "protocol": ClearingProtocol.of(kwargs).to_dict(),
                "rounds": [r.to_dict() for r in played],
            }
            results.setdefault(name, {})[layout] = entry
            if log is not None:
                log(format_benchmark_row(name, layout, entry))
    return results


def seed_spread(per_seed: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """The field's figures over evaluation seeds: the mean and sample standard deviation (``ddof=1``; None for
    one seed) across ``per_seed`` (:func:`clearing_scores` of each seed's rounds) of GSR and DR, as
    ``gsr_mean``, ``gsr_std``, ``dr_mean``, ``dr_std``, and ``seeds`` (how many). A seed without a grasp has no
    GSR and is left out of the GSR's figures."""
    if not per_seed:
        raise ValueError("seed_spread: no seeds")
    out: dict[str, Any] = {"seeds": len(per_seed)}
    for rate in ("gsr", "dr"):
        values = np.array([float(s[rate]) for s in per_seed if not np.isnan(float(s[rate]))])
        out[f"{rate}_mean"] = float(values.mean()) if len(values) else None
        out[f"{rate}_std"] = float(values.std(ddof=1)) if len(values) > 1 else None
    return out


def run_seeds_benchmark(
    pool: WorkerPool,
    methods: Mapping[str, tuple[Any, Mapping[str, Any]]],
    layouts: Sequence[str],
    rounds: int,
    seeds: Sequence[int],
    log: Callable[[str], None] | None = None,
) -> dict[str, dict[str, Any]]:
    """:func:`run_benchmark` on each evaluation seed of ``seeds`` (``rounds`` rounds per seed and layout), as the
    field reports it. One seed: :func:`run_benchmark`'s result. Several: each entry's ``scores`` pool every seed's
    rounds (:func:`clearing_scores`, the Wilson intervals), ``across_seeds`` is :func:`seed_spread` of the seeds'
    own ``per_seed`` scores (keyed by the seed as text), ``seeds`` lists them, ``wall_s`` and ``worker_cpu_s`` are
    sums and ``rounds`` holds every seed's rounds in seed order, each with its ``eval_seed``. ``log`` gets one
    :func:`format_benchmark_row` per seed, method and layout as it ends, the seed at its end (the across-seed rows:
    :func:`format_seeds_row`)."""
    if not seeds or len(set(seeds)) < len(seeds):
        raise ValueError(f"seeds: expected distinct evaluation seeds, got {list(seeds)}")
    if len(seeds) == 1:
        return run_benchmark(pool, methods, layouts, rounds, seeds[0], log)
    by_seed = {
        seed: run_benchmark(
            pool,
            methods,
            layouts,
            rounds,
            seed,
            None if log is None else _with_seed(log, seed),
        )
        for seed in seeds
    }
    results: dict[str, dict[str, Any]] = {}
    for name in methods:
        for layout in layouts:
            entries = [by_seed[seed][name][layout] for seed in seeds]
            played = [ClearingRound(**r) for e in entries for r in e["rounds"]]
            entry = {
                "scores": clearing_scores(played),
                "across_seeds": seed_spread([e["scores"] for e in entries]),
                "per_seed": {str(seed): e["scores"] for seed, e in zip(seeds, entries)},
                "seeds": [int(seed) for seed in seeds],
                "wall_s": sum(e["wall_s"] for e in entries),
                "worker_cpu_s": sum(e["worker_cpu_s"] for e in entries),
                "policy": entries[0]["policy"],
                "protocol": entries[0]["protocol"],
                "rounds": [{**r, "eval_seed": int(seed)} for seed, e in zip(seeds, entries) for r in e["rounds"]],
            }
            results.setdefault(name, {})[layout] = entry
    return results


def _with_seed(log: Callable[[str], None], seed: int) -> Callable[[str], None]:
    """``log`` of each line with ``seed`` at its end."""
    return lambda line: log(f"{line}  seed {seed}")


#: The columns :func:`format_seeds_row` fills.
SEEDS_HEADER = (
    f"{'method':16s} {'layout':7s} {'seeds':>5s} {'GSR mean +- std':>17s} {'pooled 95% CI':>15s} "
    f"{'DR mean +- std':>17s} {'pooled 95% CI':>15s}"
)


def mean_std_text(mean: float | None, std: float | None, digits: int = 3) -> str:
    """``mean +- std`` (``-`` for no mean; the mean alone for no std)."""
    if mean is None:
        return "-"
    return f"{mean:.{digits}f}" if std is None else f"{mean:.{digits}f} +- {std:.{digits}f}"


def format_seeds_row(name: str, layout: str, entry: Mapping[str, Any]) -> str:
    """One line of a several-seed entry of :func:`run_seeds_benchmark` under :data:`SEEDS_HEADER`."""
    spread, scores = entry["across_seeds"], entry["scores"]
    gsr_ci, dr_ci, _ = score_cells(scores)
    gsr = mean_std_text(spread["gsr_mean"], spread["gsr_std"])
    dr = mean_std_text(spread["dr_mean"], spread["dr_std"])
    return f"{name:16s} {layout:7s} {spread['seeds']:5d} {gsr:>17s} {gsr_ci:>15s} {dr:>17s} {dr_ci:>15s}"


#: How a round can end (GraspClear-v0's ``end_reason``), in the order the benchmark's rows count them.
END_ORDER = ("cleared", "failures", "declined")


def score_cells(scores: Mapping[str, Any]) -> tuple[str, str, list[int]]:
    """The GSR and DR intervals of :func:`clearing_scores` as text (``-`` for the GSR of no grasps) and the rounds
    that ended in each way of :data:`END_ORDER`."""
    gsr_ci = _interval_text(scores["gsr_ci95"]) if scores["gsr_ci95"] else "-"
    dr_ci = _interval_text(scores["dr_ci95"])
    return gsr_ci, dr_ci, [int(scores["end_reasons"].get(k, 0)) for k in END_ORDER]


def _interval_text(ci: Sequence[float]) -> str:
    low, high = ci
    return interval(low, high, digits=3)


def format_benchmark_row(name: str, layout: str, entry: Mapping[str, Any]) -> str:
    """One line of a benchmark entry of :func:`run_benchmark` under :data:`BENCHMARK_HEADER`."""
    scores = entry["scores"]
    gsr_ci, dr_ci, ends = score_cells(scores)
    return (
        f"{name:16s} {layout:7s} {scores['gsr']:6.3f} {gsr_ci:>15s} {scores['dr']:6.3f} {dr_ci:>15s} "
        f"{scores['grasps']:6d} {'/'.join(map(str, ends)):>33s} {entry['wall_s']:7.1f}"
    )


def draw_round(
    policy: Any, env_kwargs: Mapping[str, Any], seed: int, round_index: int, path: str | Path
) -> tuple[ClearingRound, Path]:
    """Play round ``round_index`` of the benchmark of ``seed`` on ``env_kwargs``'s layout again (the same seeds, so
    the benchmark's round) and write it step by step as a PNG (:func:`grasp_env.visualize.clearing_sheet`: each
    image with the chosen grasp drawn); returns the round and the file."""
    from grasp_env.collection.clearing import record_round
    from grasp_env.visualize import clearing_sheet, save_png

    played, steps = record_round(policy, dict(env_kwargs), seed, round_index)
    return played, save_png(path, clearing_sheet(steps))


@dataclass
class ClearingNetworkPolicy:
    """A GraspNet as a clearing policy: the most confident of its S x S proposals, or a decline
    (``NoGraspError``) when that confidence is below ``threshold``; with ``symmetries`` the confidences are averaged
    over the 8 symmetries of the image (test-time augmentation, :meth:`learners.model.network.GraspNet.predict`); with
    ``avoid_failed`` the most confident proposal that is no near copy of a grasp failed since the last success
    (:class:`grasp_env.collection.policies.FailedGraspAvoidance`; the threshold applies to it). Holds
    the checkpoint (a :class:`learners.model.checkpoint.Checkpoint` of tensors and plain values, or a mapping with its
    ``model_config`` and ``model_state``), so it pickles to workers anywhere; the network is built on first use
    with one torch thread."""

    checkpoint: Checkpoint | Mapping[str, Any]
    threshold: float = 0.5
    symmetries: bool = False
    avoid_failed: FailedGraspAvoidance | None = None

    def __post_init__(self) -> None:
        if not 0.0 <= float(self.threshold) <= 1.0:
            raise ValueError(f"threshold: expected a confidence in [0, 1], got {self.threshold!r}")
        if self.avoid_failed is not None and not isinstance(self.avoid_failed, FailedGraspAvoidance):
            raise TypeError(f"avoid_failed: expected a FailedGraspAvoidance or None, got {self.avoid_failed!r}")
        self._model: GraspNet | None = None

    def __getstate__(self) -> dict[str, Any]:
        return {
            "checkpoint": self.checkpoint,
            "threshold": self.threshold,
            "symmetries": self.symmetries,
            "avoid_failed": self.avoid_failed,
        }

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._model = None

    @property
    def model(self) -> GraspNet:
        if self._model is None:
            import torch

            from learners.model.checkpoint import load_model

            torch.set_num_threads(1)
            self._model = load_model(self.checkpoint).eval()
        return self._model

    def describe(self) -> dict[str, Any]:
        avoid = None if self.avoid_failed is None else asdict(self.avoid_failed)
        return {"name": "graspnet", "threshold": self.threshold, "symmetries": self.symmetries, "avoid_failed": avoid}

    def __call__(self, observation: np.ndarray, info: Mapping[str, Any], rng: np.random.Generator) -> np.ndarray:
        from learners.model.network import proposals_to_actions

        model = self.model
        # the avoidance in force for this grasp: none until a grasp has failed
        avoid = self.avoid_failed if self.avoid_failed is not None and len(failed_grasps(info)) > 0 else None
        candidates = model.propose_rgbd(
            np.asarray(observation[..., :3], dtype=np.uint8),
            info["depth"],
            top_k=None if avoid is not None else 1,
            symmetries=self.symmetries,
        )[0]
        best = candidates[0]
        if avoid is not None:
            height, width = model.config.image_size
            best = candidates[
                avoid.best_allowed(
                    np.array([[c.u, c.v] for c in candidates]),
                    np.array([c.theta for c in candidates]),
                    info,
                    width,
                    height,
                )
            ]
        if best.confidence < self.threshold:
            raise NoGraspError(f"the network's best confidence {best.confidence:.3f} is below {self.threshold}")
        return proposals_to_actions([best], model.config.image_size)[0]
