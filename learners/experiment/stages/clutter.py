"""The clutter stages: the ``clutter`` network (one task on the single-object store and the clutter stores) and
the clearing benchmark (:mod:`learners.evaluation.clearing`) of ``clutter.methods`` and the policy baselines on
held-out rounds, with rounds drawn step by step; also their report section and the clearing targets."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import learners.evaluation.closed_loop as ev
from learners.evaluation.clearing import mean_std_text, score_cells
from learners.experiment.config import CLEARING_BASELINES, ClutterSpec, ExperimentConfig, generated_members
from learners.experiment.context import RunContext
from learners.experiment.markdown import fmt, method_label
from learners.experiment.records import MethodResult, Target
from learners.experiment.stages.data import ClutterStore
from learners.experiment.stages.training import train_and_evaluate

#: How a clearing round ended (GraspClear-v0's ``end_reason``), in words.
ROUND_ENDS = {
    "cleared": "with the table clear",
    "failures": "after two failed grasps in a row",
    "declined": "when the policy declined",
}
#: Published clearing figures (GSR / DR, %) of 5-object rounds, shown for scale beside the run's.
PUBLISHED_CLEARING = {
    "VGN (Breyer et al. 2020)": {"packed": (74.5, 79.2), "pile": (60.7, 44.0)},
    "GIGA-HR (Jiang et al. 2021)": {"packed": (87.9, 86.0), "pile": (69.8, 51.1)},
}
#: The clearing targets of ``clutter.headline``, per layout: the least GSR and DR.
CLEARING_TARGETS = {"packed": {"gsr": 0.90, "dr": 0.88}, "pile": {"gsr": 0.75, "dr": 0.60}}
#: One benchmark entry of :func:`learners.evaluation.clearing.run_benchmark` (``scores``, ``wall_s``,
#: ``worker_cpu_s``, ``policy``, ``rounds``).
BenchmarkEntry = Mapping[str, Any]


@dataclass(frozen=True)
class ClearingFamily:
    """The benchmark on one object family.

    :param objects: the objects the rounds draw from.
    :param methods: method -> layout -> its benchmark entry.
    """

    objects: tuple[str, ...]
    methods: Mapping[str, Mapping[str, BenchmarkEntry]]


@dataclass(frozen=True)
class ClearingPicture:
    """A round drawn step by step.

    :param file: the PNG, in the run's folder.
    :param round: the round played (:meth:`grasp_env.collection.clearing.ClearingRound.to_dict`).
    """

    file: str
    round: Mapping[str, Any]


@dataclass(frozen=True)
class ClutterResult:
    """:param seed: the evaluation seed the rounds are drawn from.
    :param rounds: rounds per layout.
    :param num_objects: objects per round.
    :param layouts: the layouts.
    :param threshold: the networks' decline threshold.
    :param seed_rule: how the round seeds are made, in words.
    :param families: ``built-in`` (and ``generated``) -> the benchmark on those objects.
    :param pictures: method -> layout -> its drawn round.
    :param seeds: the evaluation seeds, ``rounds`` rounds each (empty in results made before several were
        possible: ``seed`` alone); with several, each entry holds ``across_seeds`` and ``per_seed``.
    :param protocols: layout -> its protocol (:meth:`grasp_env.collection.clearing.ClearingProtocol.to_dict`).
    """

    seed: int
    rounds: int
    num_objects: int
    layouts: tuple[str, ...]
    threshold: float
    seed_rule: str
    families: Mapping[str, ClearingFamily]
    pictures: Mapping[str, Mapping[str, ClearingPicture]]
    seeds: tuple[int, ...] = ()
    protocols: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)


def train_network(ctx: RunContext) -> tuple[MethodResult, Path]:
    """Train ``clutter`` (one task on the single-object store and the clutter stores, from scratch or from
    ``clutter.init_from``'s weights, for ``clutter.epochs``) and evaluate it on the single-object held-out scenes.

    :param ctx: the run (its clutter stores collected; ``clutter.init_from`` recorded).
    :returns: its evaluation and its final checkpoint."""
    config, start = ctx.config, ctx.config.clutter.init_from
    datasets = [str(ctx.store), *(str(p) for p in ctx.clutter_stores.values())]
    epochs = config.clutter.epochs or (config.baseline_epochs if start is None else config.continual_epochs)
    return train_and_evaluate(
        ctx,
        "clutter",
        {"name": "clutter_all", "mode": "baseline", "objects": None, "datasets": datasets, "epochs": epochs},
        init_checkpoint=None if start is None else ctx.final_checkpoints[start],
    )


def run_benchmark(ctx: RunContext) -> ClutterResult:
    """The clearing benchmark of ``clutter.methods`` and the policy baselines on the run's objects (and on
    ``clutter.generated_objects``, for the headline network and the policy baselines), on the evaluation's
    workers; one round per layout drawn for each of ``clutter.picture_methods``.

    :param ctx: the run (the methods of ``clutter.methods`` recorded).
    :returns: the benchmark.
    :raises ValueError: when a round seed is a training scene's, or the generated family shares an object with
        the training objects."""
    from grasp_env.collection.clearing import ClearingProtocol
    from learners.evaluation.clearing import (
        BENCHMARK_HEADER,
        ClearingNetworkPolicy,
        baseline_policies,
        check_rounds_held_out,
        draw_round,
        run_seeds_benchmark,
    )
    from learners.model.checkpoint import load_checkpoint

    config, spec = ctx.config, ctx.config.clutter
    policies: dict[str, Any] = {}
    for label in spec.methods:
        policies[label] = ClearingNetworkPolicy(
            load_checkpoint(ctx.final_checkpoints[label]),
            spec.threshold,
            config.evaluation.test_time_symmetries,
            spec.avoidance("avoid_failed"),
        )
    baselines = baseline_policies(spec.avoidance("analytic_avoid_failed"))
    policies.update({name: baselines[name] for name in CLEARING_BASELINES if name in config.baselines})
    seeds = list(spec.seeds) if spec.seeds else [config.evaluation.seed]
    for seed in seeds:
        check_rounds_held_out([ctx.store, *ctx.clutter_stores.values()], seed, spec.layouts, spec.rounds)
    env_kwargs = {
        "robot": config.evaluation.robot,
        "image_size": config.data.image_size,
        "num_objects": spec.num_objects,
        "scene_out_of_view": spec.scene_out_of_view,
    }
    protocols = {layout: ClearingProtocol.of({**env_kwargs, "layout": layout}).to_dict() for layout in spec.layouts}
    for layout in spec.layouts:
        ctx.log(f"  protocol {ClearingProtocol.of({**env_kwargs, 'layout': layout}).describe()}")
    family_objects = {"built-in": list(config.all_objects)}
    if spec.generated_objects:
        family_objects["generated"] = generated_members(spec.generated_objects, "clutter.generated_objects")
        trained = sorted(set(family_objects["generated"]) & set(config.all_objects))
        if trained:
            raise ValueError(f"clutter.generated_objects {spec.generated_objects!r}: {trained} are also trained on")
    families: dict[str, ClearingFamily] = {}
    for family, objects in family_objects.items():
        with ctx.log.stage(f"clearing benchmark, {family} objects"):
            ctx.log("  " + BENCHMARK_HEADER)
            methods = {
                name: (policy, {**env_kwargs, "objects": objects})
                for name, policy in policies.items()
                if family == "built-in" or name in (spec.headline, *CLEARING_BASELINES)
            }
            families[family] = ClearingFamily(
                tuple(objects),
                run_seeds_benchmark(
                    ctx.runner.pool,
                    methods,
                    spec.layouts,
                    spec.rounds,
                    seeds,
                    log=lambda line: ctx.log("  " + line),
                ),
            )
    pictures: dict[str, dict[str, ClearingPicture]] = {}
    with ctx.log.stage("clearing pictures"):
        for name in spec.picture_methods:
            for layout in spec.layouts:
                file = f"clearing_{name}_{layout}.png"
                played, _ = draw_round(
                    policies[name],
                    {**env_kwargs, "objects": family_objects["built-in"], "layout": layout},
                    seeds[0],
                    spec.picture_round,
                    ctx.run_dir / file,
                )
                pictures.setdefault(name, {})[layout] = ClearingPicture(file, played.to_dict())
    seed_rule = (
        "round r of layout L: env reset seed from SeedSequence([seed, CLEARING_TAG, crc32(L), r]), the "
        "policy's from the same with a last entry 1 (grasp_env.collection.clearing.round_seeds)"
    )
    return ClutterResult(
        seeds[0],
        spec.rounds,
        spec.num_objects,
        tuple(spec.layouts),
        spec.threshold,
        seed_rule,
        families,
        pictures,
        tuple(seeds),
        protocols,
    )


# ----------------------------------------------------------------------------------------------------
# Findings


def clearing_targets(
    clutter: ClutterResult, config: ExperimentConfig, methods: Mapping[str, MethodResult]
) -> list[Target]:
    """The clearing figures of ``clutter.headline`` on the built-in objects: GSR and DR per layout
    (:data:`CLEARING_TARGETS`), its GSR above the analytic grasp's, and its single-object mean success@1 and
    success@k not below those of the run's ``headline``.

    :param clutter: the benchmark.
    :param config: the run's configuration.
    :param methods: the run's methods.
    :returns: the targets (none without a headline network benchmarked on the built-in objects)."""
    label = config.clutter.headline
    built_in = clutter.families.get("built-in")
    if not label or not built_in or label not in built_in.methods:
        return []
    out: list[Target] = []
    for layout, run in built_in.methods[label].items():
        scores = run["scores"]
        for rate, minimum in CLEARING_TARGETS.get(layout, {}).items():
            low, high = scores[f"{rate}_ci95"] or (math.nan, math.nan)
            out.append(
                Target(
                    f"{label}: {layout} {rate.upper()}",
                    scores[rate],
                    f">= {minimum}",
                    scores[rate] >= minimum,
                    f"{clutter.rounds} rounds, 95% CI [{low:.3f}, {high:.3f}]",
                )
            )
        analytic = built_in.methods.get("analytic", {}).get(layout)
        if analytic:
            a = analytic["scores"]["gsr"]
            out.append(
                Target(
                    f"{label}: {layout} GSR above the analytic grasp's",
                    scores["gsr"] - a,
                    "> 0",
                    scores["gsr"] > a,
                    f"network {scores['gsr']:.3f}, analytic {a:.3f}",
                )
            )
    k, reference = config.evaluation.proposals, config.headline
    if label != reference and label in methods and reference in methods:
        for at in (1, k):
            mine, theirs = (ev.mean_success_at(methods[m].table, at) for m in (label, reference))
            out.append(
                Target(
                    f"{label}: single-object mean success@{at} not below {reference}'s",
                    mine - theirs,
                    ">= 0",
                    mine >= theirs,
                    f"{label} {mine:.3f}, {reference} {theirs:.3f}",
                )
            )
    return out


# ----------------------------------------------------------------------------------------------------
# Report


def _avoidance_sentence(spec: ClutterSpec) -> str:
    """How the benchmark's policies treat a grasp that failed (GraspClear-v0's ``info["failed_grasps"]``)."""
    parts = []
    for who, skip, value in (
        ("the networks", "skip", spec.avoid_failed),
        ("the analytic grasp", "skips", spec.analytic_avoid_failed),
    ):
        parts.append(
            f"{who} {skip} grasps closer than {value[0]:g} px to one failed since the last success and "
            f"turned by less than {value[1]:g} degrees from it"
            if value
            else f"{who} may repeat it"
        )
    return (
        "After a failed grasp " + "; ".join(parts) + " (grasp_env.collection.policies.FailedGraspAvoidance: the best "
        "other grasp is taken, and a policy with none left declines)."
    )


def _seeds_text(clutter: ClutterResult) -> str:
    """The evaluation seeds in words."""
    if len(clutter.seeds) > 1:
        return f"evaluation seeds {', '.join(map(str, clutter.seeds))}"
    return f"seed {clutter.seed}"


def _protocol_lines(clutter: ClutterResult) -> list[str]:
    """One line per layout's protocol (:class:`grasp_env.collection.clearing.ClearingProtocol`), if recorded."""
    if not clutter.protocols:
        return []
    from grasp_env.collection.clearing import ClearingProtocol

    lines = []
    for layout, recorded in clutter.protocols.items():
        fields = {k: recorded[k] for k in ClearingProtocol.__dataclass_fields__ if k in recorded}
        lines.append(f"- {layout}: protocol {ClearingProtocol(**fields).describe()}.")
    return [*lines, ""]


def clutter_markdown(
    clutter: ClutterResult,
    config: ExperimentConfig,
    stores: Mapping[str, ClutterStore] | None,
    network: MethodResult | None,
) -> list[str]:
    """:param clutter: the benchmark.
    :param config: the run's configuration.
    :param stores: layout -> the clutter store the ``clutter`` network learned from (None: no clutter network).
    :param network: the ``clutter`` network's evaluation (None: not trained).
    :returns: the section of the clearing benchmark (GSR and DR per method, layout and object family), the
        clutter network's data and the rounds drawn step by step."""
    symmetries = config.evaluation.test_time_symmetries
    published = "; ".join(
        f"{name}: " + ", ".join(f"{layout} {g} / {d}" for layout, (g, d) in rows.items())
        for name, rows in PUBLISHED_CLEARING.items()
    )
    rounds = clutter.rounds
    several = len(clutter.seeds) > 1
    threshold = f"below {clutter.threshold:g}" if clutter.threshold > 0 else "below 0, so never"
    md = [
        "## Clutter: the clearing benchmark",
        "",
        f"{rounds} round{'s' if rounds != 1 else ''} per layout of {clutter.num_objects} objects drawn from the "
        "object family named in the table (`pile`: dropped together into a small region; `packed`: upright side "
        f"by side), robot `{config.evaluation.robot}`, VGN's rule: a lifted object is taken away, a round ends "
        "when the table is clear, after two failed grasps in a row, or when the policy declines (a network when "
        f"its best confidence is {threshold}"
        + (", confidences averaged over the 8 symmetries of the image" if symmetries else "")
        + "; the analytic and quasi-random policies when they see no object). Round seeds are held out "
        f"({clutter.seed_rule}; {_seeds_text(clutter)}) and checked disjoint from every training store. "
        "GSR = successes / grasps, DR = objects cleared / objects placed, pooled over the rounds, with 95% "
        "Wilson intervals (grasps and objects taken as independent trials)"
        + (
            f"; beside them, as the field reports them, the mean +- sample std of each rate across the "
            f"{len(clutter.seeds)} evaluation seeds ({rounds} rounds each)."
            if several
            else "."
        ),
        "",
        *_protocol_lines(clutter),
        _avoidance_sentence(config.clutter),
        "",
        f"Published figures, GSR / DR in %, for scale only (on their own objects, which differ from these): "
        f"{published}.",
        "",
    ]
    if stores:
        start = config.clutter.init_from
        epochs = (network.training or [{}])[-1].get("epochs") if network is not None else None
        md += [
            "The clutter network (`clutter`) is trained on the single-object store and these clutter stores "
            "together (quasi-random grasps in the box of one segmented object drawn uniformly), "
            + (f"for {epochs} epochs " if epochs else "")
            + (f"starting from the weights of `{start}`:" if start else "from scratch:"),
            "",
            "| layout | trials | success ratio | collection seed | store |",
            "|---|---|---|---|---|",
        ]
        for layout, store in stores.items():
            md.append(
                f"| {layout} | {store.summary['trials']} | {fmt(store.summary['success_ratio'])} | {store.seed} | "
                f"`{store.path}` |"
            )
        md += [""]
    spread_header = " GSR mean +- std | DR mean +- std |" if several else ""
    md += [
        "| method | objects | layout | GSR | 95% CI | DR | 95% CI |" + spread_header + " grasps | rounds cleared / "
        "ended by 2 failures / declined |",
        "|---|---|---|---|---|---|---|" + ("---|---|" if several else "") + "---|---|",
    ]
    for family, entry in clutter.families.items():
        for method, layouts in entry.methods.items():
            for layout, run in layouts.items():
                sc = run["scores"]
                gsr_ci, dr_ci, ends = score_cells(sc)
                spread = run.get("across_seeds")
                cells = (
                    f" {mean_std_text(spread['gsr_mean'], spread['gsr_std'])} | "
                    f"{mean_std_text(spread['dr_mean'], spread['dr_std'])} |"
                    if several and spread
                    else (" - | - |" if several else "")
                )
                md.append(
                    f"| {method_label(method)} | {family} ({len(entry.objects)}) | {layout} | "
                    f"{fmt(sc['gsr'])} | {gsr_ci} | {fmt(sc['dr'])} | {dr_ci} |{cells} {sc['grasps']} | "
                    f"{' / '.join(map(str, ends))} |"
                )
    md += [""]
    for method, drawn in clutter.pictures.items():
        for layout, picture in drawn.items():
            played = picture.round
            md += [
                f"{method_label(method)}, {layout} round {config.clutter.picture_round} step by "
                f"step (green: lifted and taken away, red: failed): {played['objects_cleared']} of "
                f"{played['objects_total']} objects cleared in {played['grasps']} grasps; the round ended "
                f"{ROUND_ENDS.get(played['end_reason'], played['end_reason'])}.",
                "",
                f"![clearing {method} {layout}]({picture.file})",
                "",
            ]
    return md
