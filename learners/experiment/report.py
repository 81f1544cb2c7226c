"""The markdown report and the figures of a reproduction run, and its results page and README block, rendered from
its results.

Nothing here is computed: the report is a function of ``results.json`` (and, for the feature pictures,
``features.npz``), so a finished run's report can be redrawn from its folder
(:func:`learners.experiment.run.rebuild_report`). The sections that belong to one stage are that stage's
(:mod:`learners.experiment.stages`); this module holds the run-wide ones and their order.
"""

from __future__ import annotations

import dataclasses
import json
import math
import shutil
from collections.abc import Mapping, Sequence
from pathlib import Path

import yaml

import learners.evaluation.closed_loop as ev
import learners.experiment.figures as fig
from grasp_env.tables import interval_cell, markdown_table
from learners.evaluation.clearing import score_cells
from learners.experiment.markdown import METHOD_LABELS, fmt, met_word, method_label, score_table_markdown
from learners.experiment.results import RunResults, read_results, write_results
from learners.experiment.run_comparison import comparison_markdown, pooled_interval
from learners.experiment.stages.arm_check import arm_check_markdown
from learners.experiment.stages.clutter import clutter_markdown
from learners.experiment.stages.data import data_markdown
from learners.experiment.stages.feature_pictures import pictures_figures, pictures_markdown
from learners.experiment.stages.feature_sources import feature_source_figures, feature_sources_markdown
from learners.experiment.stages.generated import generated_markdown
from learners.experiment.stages.robustness import robustness_markdown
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
        md.append(f"| {t.target} | {fmt(t.value)} | {t.threshold} | {met_word(t.met)} | {t.detail} |")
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
        robustness_markdown(results.robustness, config) if results.robustness else [],
        continual_markdown(results.methods, k, figures, results.config.continual_method),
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
        lines.append(f"[{met_word(t.met, 'met', 'NOT met')}] {t.target}: {fmt(t.value)} ({t.threshold}) {t.detail}")
    return "\n".join(lines)


# Results pages and the README's headline block
# --------------------------------------------------------------------------------------------

#: The markers between which the README holds the generated headline block.
README_BEGIN, README_END = "<!-- results:begin -->", "<!-- results:end -->"
#: The report's figures a results page shows (those the run drew), in this order, before the clearing rounds.
PAGE_FIGURES = ("fig8_comparison", "methods_success4", "matrix_strategy_B")


def cell(value: float, bounds: Sequence[float]) -> str:
    """:param value: a rate.
    :param bounds: its interval (low, high).
    :returns: ``"value [low, high]"`` to 3 digits."""
    low, high = bounds
    return interval_cell(value, low, high, digits=3)


def method_rows(results: RunResults) -> list[list[str]]:
    """:param results: a finished run's results.
    :returns: one row per evaluated method: its name, mean success@1 and success@k over the objects with the 95%
        Wilson interval of all their scenes pooled, and its weakest object at success@k."""
    k = results.config.evaluation.proposals
    rows = []
    for method, result in results.methods.items():
        table = result.table
        objects = ev.table_objects(table)
        cells = [cell(ev.mean_success_at(table, i, objects), pooled_interval(table, i, objects)) for i in (1, k)]
        worst = min(objects, key=lambda name: table[name]["success_at"][k - 1])
        rows.append([method_label(method), *cells, f"{worst} {table[worst]['success_at'][k - 1]:.2f}"])
    return rows


def method_table(results: RunResults) -> list[str]:
    """:param results: a finished run's results.
    :returns: the markdown table of :func:`method_rows`."""
    k = results.config.evaluation.proposals
    return markdown_table(
        ["method", "mean success@1 [95% CI]", f"mean success@{k} [95% CI]", f"weakest object (success@{k})"],
        method_rows(results),
    )


def clearing_table(results: RunResults) -> list[str]:
    """:param results: a finished run's results.
    :returns: the clearing benchmark's GSR and DR with their 95% Wilson intervals per object family, method and
        layout (empty when the run had no clearing benchmark)."""
    if results.clutter is None:
        return []
    rows = []
    for family, bench in results.clutter.families.items():
        for method, layouts in bench.methods.items():
            for layout, entry in layouts.items():
                scores = entry["scores"]
                gsr_ci, dr_ci, _ = score_cells(scores)
                gsr = "-" if gsr_ci == "-" else f"{fmt(scores['gsr'])} {gsr_ci}"
                rows.append(
                    [family, method_label(method), layout, gsr, f"{fmt(scores['dr'])} {dr_ci}", str(scores["grasps"])]
                )
    return markdown_table(["objects", "method", "layout", "GSR [95% CI]", "DR [95% CI]", "grasps"], rows)


def provenance_lines(results: RunResults) -> list[str]:
    """:param results: a finished run's results.
    :returns: what produced the figures: the command, the commit, the versions, the machine and the wall time."""
    start = results.machine.start
    cpus = start.get("cpus_available", start.get("cpu_count"))
    load = ", ".join(f"{value:.1f}" for value in start.get("load_average", []))
    packages = ", ".join(f"{name} {version}" for name, version in results.versions.items() if name != "git_commit")
    return [
        f"- command: `{' '.join(results.command)}` (preset `{results.preset}`)",
        f"- commit: `{results.versions.get('git_commit', 'unknown')}`",
        f"- started {results.started} UTC; wall time {results.wall_time_s:.0f} s before the report, on {cpus} CPUs "
        f"(load average at the start {load})",
        f"- machine: {start.get('platform', 'unknown')}; {packages}",
    ]


def results_page(results: RunResults, figures: Mapping[str, str]) -> str:
    """:param results: a finished run's results.
    :param figures: figure name -> its path relative to the page.
    :returns: the run's results page: what was run, the methods' scores with intervals, the clearing benchmark,
        the robustness under domain randomization, the targets, the figures and the provenance."""
    evaluation = results.config.evaluation
    md = [
        f"# Results: the `{results.name}` run",
        "",
        "Generated by `scripts/render_results.py` from the run's `results.json`; every figure on this page was "
        "measured by that run.",
        "",
        "## Grasp success on held-out scenes",
        "",
        f"{evaluation.scenes_per_object} held-out scenes per object, robot `{evaluation.robot}`: the network's top "
        f"{evaluation.proposals} proposals are tried in turn on the identical scene; success@k is the share of "
        "scenes where one of the first k lifted the object, averaged over the objects.",
        "",
        *method_table(results),
        "",
    ]
    clearing = clearing_table(results)
    if clearing and results.clutter is not None:
        md += [
            "## Clearing benchmark",
            "",
            f"{results.clutter.rounds} rounds per layout of {results.clutter.num_objects} objects (VGN's clutter "
            "removal): GSR = successful grasps / grasps, DR = objects cleared / objects placed.",
            "",
            *clearing,
            "",
        ]
    if results.robustness is not None:
        md += robustness_markdown(results.robustness, results.config)
    if results.targets:
        md += [
            "## Targets",
            "",
            *markdown_table(
                ["target", "measured", "threshold", "met"],
                [[t.target, fmt(t.value), t.threshold, met_word(t.met, "yes", "**no**")] for t in results.targets],
            ),
            "",
        ]
    for name, path in figures.items():
        md += [f"![{name}]({path})", ""]
    md += ["## Provenance", "", *provenance_lines(results), ""]
    return "\n".join(md)


def readme_block(pages: Sequence[tuple[RunResults, str]]) -> str:
    """:param pages: each rendered run with the link to its results page.
    :returns: the README's headline block (between :data:`README_BEGIN` and :data:`README_END`)."""
    md: list[str] = []
    for results, link in pages:
        evaluation = results.config.evaluation
        md += [
            f"The `{results.name}` run ({evaluation.scenes_per_object} held-out scenes per object, "
            f"[its page]({link})):",
            "",
            *method_table(results),
            "",
        ]
    return "\n".join(md).rstrip()


def replace_between_markers(text: str, block: str) -> str:
    """:param text: a document holding :data:`README_BEGIN` and :data:`README_END` once each, in that order.
    :param block: what goes between them.
    :returns: the document with the block between the markers.
    :raises ValueError: when the markers are missing or out of order."""
    start, end = text.find(README_BEGIN), text.find(README_END)
    if start < 0 or end < start:
        raise ValueError(f"expected the markers {README_BEGIN} and {README_END}, in that order")
    return text[: start + len(README_BEGIN)] + "\n" + block + "\n" + text[end:]


def render_run(run_dir: str | Path, pages_dir: str | Path) -> tuple[RunResults, Path]:
    """Write a finished run's results page into ``pages_dir`` (``<name>.md``) with its figures copied into
    ``<name>/``.

    :param run_dir: the run's folder (its ``results.json`` and figures).
    :param pages_dir: the folder of the results pages.
    :returns: the run's results and its page's path.
    :raises FileNotFoundError: when the run has no ``results.json``."""
    run_dir, pages_dir = Path(run_dir), Path(pages_dir)
    results = read_results(run_dir)
    figure_dir = pages_dir / results.name
    figure_dir.mkdir(parents=True, exist_ok=True)
    files = {name: results.figures[name] for name in PAGE_FIGURES if name in results.figures}
    if results.clutter is not None:
        files.update(
            {
                f"{method}, {layout} round": picture.file
                for method, layouts in results.clutter.pictures.items()
                for layout, picture in layouts.items()
            }
        )
    shown = {}
    for name, file in files.items():
        if (run_dir / file).is_file():
            shutil.copyfile(run_dir / file, figure_dir / Path(file).name)
            shown[name] = f"{results.name}/{Path(file).name}"
    page = pages_dir / f"{results.name}.md"
    page.write_text(results_page(results, shown))
    return results, page
