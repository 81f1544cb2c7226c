"""The markdown report and the figures of a reproduction run, rendered from its results.

Nothing here is computed: the report is a function of ``results.json`` (and, for the feature pictures,
``features.npz``), so a finished run's report can be redrawn from its folder
(:func:`learners.experiment.run.rebuild_report`). The sections that belong to one stage are that stage's
(:mod:`learners.experiment.stages`); this module holds the run-wide ones and their order.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Mapping
from pathlib import Path

import yaml

import learners.evaluation.closed_loop as ev
import learners.experiment.figures as fig
from learners.experiment.markdown import METHOD_LABELS, fmt, method_label, score_table_markdown
from learners.experiment.results import RunResults, read_results, write_results
from learners.experiment.run_comparison import comparison_markdown
from learners.experiment.stages.arm_check import arm_check_markdown
from learners.experiment.stages.clutter import clutter_markdown
from learners.experiment.stages.data import data_markdown
from learners.experiment.stages.feature_pictures import pictures_figures, pictures_markdown
from learners.experiment.stages.feature_sources import feature_source_figures, feature_sources_markdown
from learners.experiment.stages.generated import generated_markdown
from learners.experiment.stages.strategies import continual_markdown, matrix_figures, strategy_figures


def header_markdown(results: RunResults) -> list[str]:
    """:param results: a run's results.
    :returns: the title, the run (preset, start, wall time, machine load) and the command."""
    start, end = results.machine.start, results.machine.end
    return [
        f"# Reproduction report: {results.name}",
        "",
        f"Preset `{results.preset}`, started {results.started} UTC, wall time "
        f"**{results.wall_time_s:.0f} s** ({results.wall_time_s / 60:.1f} min) on "
        f"{start.get('cpus_available', start['cpu_count'])} CPUs "
        f"(load average at start {', '.join(f'{v:.1f}' for v in start.get('load_average', []))}, "
        f"at end {', '.join(f'{v:.1f}' for v in end.get('load_average', []))}; a load above "
        "the CPU count means other processes shared the machine and inflated the timings).",
        "",
        f"Command: `{' '.join(results.command)}`. Every number below is computed by the run "
        "(`results.json` holds them all, with every scene's outcome).",
        "",
        *reading_guide(results),
    ]


def reading_guide(results: RunResults) -> list[str]:
    """:param results: a run's results.
    :returns: a short guide to the report's sections, naming only the sections this run has."""
    k = results.config.evaluation.proposals
    guide = [
        f"**Reading this report.** *Headline*: each method's mean success@1..{k} on held-out scenes (success@1 is "
        "the first try; higher is better), the number to look at first. *Figures to reach*: each target with its "
        "measured value, met or not.",
        "*Per-object results*: where a method fails. *Continual learning*: what learning the objects one after "
        "another costs (forgetting) against joint training.",
    ]
    if results.clutter is not None:
        guide.append(
            "*Clutter*: the clearing benchmark (GSR: successful grasps / grasps; DR: objects cleared / objects placed)."
        )
    guide.append("*Data*, *Training* and *Configuration*: how the figures were produced.")
    return [" ".join(guide), ""]


def headline_markdown(results: RunResults, figures: Mapping[str, str]) -> list[str]:
    """:param results: a run's results.
    :param figures: the report's figure files by name.
    :returns: the mean success@1..k of every method, its weakest object, and the strategies' figures."""
    evaluation = results.config.evaluation
    k = evaluation.proposals
    md = [
        "## Headline",
        "",
        f"Closed-loop evaluation on {evaluation.scenes_per_object} held-out scenes per object "
        f"(robot `{evaluation.robot}`): the top-{k} proposals are tried in turn on the identical "
        f"restored scene; success@k = at least one of the first k succeeded. Mean over objects:",
        "",
        "| method | " + " | ".join(f"mean s@{i}" for i in range(1, k + 1)) + f" | lowest object s@{k} |",
        "|---" * (k + 2) + "|",
    ]
    for method, result in results.methods.items():
        table = result.table
        names = ev.table_objects(table)
        worst = min(names, key=lambda n: table[n]["success_at"][k - 1])
        md.append(
            f"| {method_label(method)} | "
            + " | ".join(fmt(ev.mean_success_at(table, i, names)) for i in range(1, k + 1))
            + f" | {worst} {table[worst]['success_at'][k - 1]:.2f} |"
        )
    md += [""]
    for name in ("fig8_strategy_A", "fig8_strategy_B", "fig8_comparison"):
        if name in figures:
            md += [f"![{name}]({figures[name]})", ""]
    return md


def findings_markdown(results: RunResults) -> list[str]:
    """:param results: a run's results, with their findings.
    :returns: the targets, the paper's findings and the setup's deviations from the paper."""
    md = [
        "## Figures to reach and agreement with the paper",
        "",
        "| target | measured | threshold | met | detail |",
        "|---|---|---|---|---|",
    ]
    for t in results.targets:
        md.append(f"| {t.target} | {fmt(t.value)} | {t.threshold} | {'yes' if t.met else 'no'} | {t.detail} |")
    if results.paper_observations:
        md += ["", "| the paper's finding (section 5.2) | measured here | agrees |", "|---|---|---|"]
        md += [f"| {o.claim} | {o.measured} | {'yes' if o.agrees else 'no'} |" for o in results.paper_observations]
    md += ["", "Deviations of this setup from the paper's:", ""] + [f"- {d}" for d in results.deviations]
    md += [
        "",
        "A target that is not met is a disagreement with the paper (or a property of this simulator and its "
        "data sizes); it is reported as measured, never tuned away.",
        "",
    ]
    return md


def per_object_markdown(results: RunResults, figures: Mapping[str, str]) -> list[str]:
    """:param results: a run's results.
    :param figures: the report's figure files by name.
    :returns: every method's per-object scores with Wilson intervals."""
    k = results.config.evaluation.proposals
    md = ["## Per-object results", ""]
    for method, result in results.methods.items():
        md += [f"### {method_label(method)}", ""]
        if "_policy" in result.table:
            md += [f"Policy: `{json.dumps(result.table['_policy'])}`.", ""]
        md += score_table_markdown(result.table, k) + [""]
    if "methods_success4" in figures:
        md += [f"![methods]({figures['methods_success4']})", ""]
    return md


def training_markdown(results: RunResults) -> list[str]:
    """:param results: a run's results.
    :returns: one row per training task of every trained method."""
    md = [
        "## Training",
        "",
        "| run | task | mode | scenes (train/val) | trials | epochs | val AUC | val accuracy | s |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for run, result in results.methods.items():
        for h in result.training or ():
            final = h.get("final", {})
            md.append(
                f"| {run} | {h['task']} | {h['mode']} | {h['train_scenes']}/{h['val_scenes']} | {h['train_trials']} "
                f"| {h['epochs']} | {fmt(final.get('val_auc', math.nan))} | {fmt(final.get('val_accuracy', math.nan))} "
                f"| {h['seconds']:.1f} |"
            )
    return md


def provenance_markdown(results: RunResults) -> list[str]:
    """:param results: a run's results.
    :returns: the configuration, the stage timings, the versions and the machine."""
    md = [
        "",
        "## Configuration, seeds, versions, timings",
        "",
        "```yaml",
        yaml.safe_dump(results.config.to_dict(), sort_keys=False).rstrip(),
        "```",
        "",
        "| stage | seconds |",
        "|---|---|",
    ]
    md += [f"| {stage} | {seconds:.1f} |" for stage, seconds in results.timings.items()]
    md += [
        f"| **total** | {results.wall_time_s:.1f} |",
        "",
        f"Grasp trials executed by the evaluation: {results.trials_executed_in_evaluation}.",
        "",
        "| package | version |",
        "|---|---|",
    ]
    md += [f"| {package} | {version} |" for package, version in results.versions.items()]
    md += ["", f"Machine: `{json.dumps({'start': results.machine.start, 'end': results.machine.end})}`", ""]
    return md


def build_markdown(results: RunResults, figures: Mapping[str, str]) -> str:
    """:param results: a run's results, with their findings.
    :param figures: the report's figure files by name.
    :returns: the report's markdown: the run-wide sections and each stage's, in the report's order."""
    config, k = results.config, results.config.evaluation.proposals
    stores = results.data.clutter
    sections = [
        header_markdown(results),
        headline_markdown(results, figures),
        comparison_markdown(results.comparison) if results.comparison else [],
        findings_markdown(results),
        per_object_markdown(results, figures),
        arm_check_markdown(results.arm_check, config, results.methods) if results.arm_check else [],
        generated_markdown(results.generated, config) if results.generated else [],
        clutter_markdown(results.clutter, config, stores, results.methods.get("clutter")) if results.clutter else [],
        continual_markdown(results.methods, k, figures),
        feature_sources_markdown(results.feature_sources, k, figures) if results.feature_sources else [],
        pictures_markdown(results.pictures, config, figures) if results.pictures else [],
        data_markdown(results.data, results.heldout),
        training_markdown(results),
        provenance_markdown(results),
    ]
    return "\n".join(line for section in sections for line in section)


def make_figures(results: RunResults, run_dir: Path) -> dict[str, str]:
    """Draw every figure of the report into ``run_dir``.

    :param results: a run's results.
    :param run_dir: its folder.
    :returns: figure name -> file name (relative to ``run_dir``)."""
    config = results.config
    k = config.evaluation.proposals
    order = [*config.simple_objects, *config.complex_objects] or None
    figures = strategy_figures(results.methods, k, order, run_dir)
    fig.plot_grouped(
        {label: m.table for label, m in results.methods.items()},
        k,
        f"All methods, success@{k}",
        run_dir / "methods_success4.png",
        objects=order,
        labels=METHOD_LABELS,
    )
    figures["methods_success4"] = "methods_success4.png"
    figures.update(matrix_figures(results.methods, k, run_dir))
    if results.feature_sources is not None:
        figures.update(feature_source_figures(results.feature_sources, k, run_dir))
    if results.pictures is not None:
        figures.update(pictures_figures(results.pictures, run_dir))
    return figures


def write_report(results: RunResults, run_dir: str | Path) -> Path:
    """Draw the figures and write ``results.json`` and ``report.md``.

    :param results: a run's results, with their findings (:func:`learners.experiment.findings.add_findings`).
    :param run_dir: its folder.
    :returns: the report's path."""
    run_dir = Path(run_dir)
    results = dataclasses.replace(results, figures=make_figures(results, run_dir))
    write_results(results, run_dir)
    path = run_dir / "report.md"
    path.write_text(build_markdown(results, results.figures))
    return path


def headline(run_dir: str | Path) -> str:
    """:param run_dir: a finished run's folder.
    :returns: a short text summary of its ``results.json``: mean success@1..k per method, the targets and the
        wall time."""
    run_dir = Path(run_dir)
    results = read_results(run_dir)
    k = results.config.evaluation.proposals
    lines = [
        f"{run_dir / 'report.md'}: wall time {results.wall_time_s:.0f} s",
        f"{'method':<34}" + "".join(f"{f'mean s@{i}':>11}" for i in range(1, k + 1)),
    ]
    for method, result in results.methods.items():
        names = ev.table_objects(result.table)
        lines.append(
            f"{method_label(method):<34}"
            + "".join(f"{ev.mean_success_at(result.table, i, names):>11.3f}" for i in range(1, k + 1))
        )
    for t in results.targets:
        lines.append(f"[{'met' if t.met else 'NOT met'}] {t.target}: {fmt(t.value)} ({t.threshold}) {t.detail}")
    return "\n".join(lines)
