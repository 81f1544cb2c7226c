"""The markdown report and the figures of a reproduction run (:mod:`learners.experiment.run`), rendered from its
results.

Everything here renders the run's ``results`` dict (written as ``results.json``, the findings of
:mod:`learners.experiment.findings` included) and, for the feature pictures, ``features.npz``: nothing is computed here, so a
finished run's report can be redrawn from its directory (:func:`learners.experiment.run.rebuild_report`). The markdown
is one function per section (:data:`SECTIONS`). Figures (:mod:`learners.experiment.figures`):

* ``fig8_strategy_<X>.png``: per-object success@1..4 as stacked bars (the paper's Fig. 8, top and centre),
  with the 95% Wilson interval of success@4;
* ``fig8_comparison.png``: success@4 of the two strategies per object (Fig. 8, bottom), and
  ``methods_success4.png`` with every method and baseline;
* ``matrix_<run>.png``: the continual-learning matrix R[i][j] (success@4 on object j after task i);
* ``learning_curves.png``: mean success@4 on the new objects against trials per new object, per feature source;
* ``feature_pictures.png``: input, visual-feature and grasping-feature activations on clean and depth-noisy
  renders, with the stored grasp trials on top (Figs. 3 and 4).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any, Mapping

import numpy as np
import yaml

import learners.evaluation.closed_loop as ev
import learners.experiment.figures as fig
from learners.evaluation.clearing import score_cells
from learners.experiment.run_comparison import comparison_rows, pooled_interval
from learners.model.checkpoint import TaskRecord

METHOD_LABELS = {
    "strategy_B": "Strategy B (simple first, EWC)", "strategy_A": "Strategy A (complex first, EWC)",
    "naive_B": "Naive fine-tuning B (lambda 0)", "naive_A": "Naive fine-tuning A (lambda 0)",
    "joint": "Joint training (all objects)", "quasi_random": "Quasi-random policy", "analytic": "Analytic (principal axis)",
    "clutter": "Joint training on single + clutter scenes",
}
#: How a clearing round ended (GraspClear-v0's ``end_reason``), in words.
ROUND_ENDS = {"cleared": "with the table clear", "failures": "after two failed grasps in a row",
              "declined": "when the policy declined"}
#: Published clearing figures (GSR / DR, %) of 5-object rounds, for scale only: their objects are not this package's.
PUBLISHED_CLEARING = {"VGN (Breyer et al. 2020)": {"packed": (74.5, 79.2), "pile": (60.7, 44.0)},
                      "GIGA-HR (Jiang et al. 2021)": {"packed": (87.9, 86.0), "pile": (69.8, 51.1)}}
SOURCE_LABELS = {"grasping": "Grasping Features", "visual": "Visual features", "random": "Random features"}


# ----------------------------------------------------------------------------------------------------
# Tables


def _fmt(value: Any, digits: int = 3) -> str:
    if isinstance(value, (float, np.floating)):
        return "n/a" if not math.isfinite(value) else f"{value:.{digits}f}"
    return str(value)


def score_table_markdown(table: Mapping[str, Any], k: int) -> list[str]:
    lines = ["| object | N | trials | " + " | ".join(f"s@{i}" for i in range(1, k + 1))
             + f" | 95% CI s@1 | 95% CI s@{k} |", "|---" * (k + 5) + "|"]
    for name in ev.table_objects(table):
        row = table[name]
        cells = " | ".join(_fmt(v) for v in row["success_at"])
        lines.append(f"| {name} | {row['n']} | {row['trials']} | {cells} | [{row['ci95'][0][0]:.2f}, "
                     f"{row['ci95'][0][1]:.2f}] | [{row['ci95'][-1][0]:.2f}, {row['ci95'][-1][1]:.2f}] |")
    names = ev.table_objects(table)
    means = " | ".join(_fmt(ev.mean_success_at(table, i, names)) for i in range(1, k + 1))
    lines.append(f"| **mean** | {sum(table[n]['n'] for n in names)} | {sum(table[n]['trials'] for n in names)} | "
                 f"{means} | | |")
    return lines


def _matrix_table(entry: Mapping[str, Any], k: int) -> list[str]:
    objects = entry["objects"]
    lines = ["| after task | " + " | ".join(objects) + " | mean (seen) |", "|---" * (len(objects) + 2) + "|"]
    for i, task in enumerate(entry["tasks"]):
        values = entry["matrix"][str(k)][i]
        seen = [v for j, v in enumerate(values) if entry["learned_at"][j] <= i and math.isfinite(v)]
        lines.append(f"| {task} | " + " | ".join("" if not math.isfinite(v) else f"{v:.2f}" for v in values)
                     + f" | {_fmt(float(np.mean(seen)) if seen else math.nan)} |")
    return lines


# ----------------------------------------------------------------------------------------------------
# The sections of the markdown


def header_markdown(results: Mapping[str, Any], figures: Mapping[str, str]) -> list[str]:
    """The title, the run (preset, start, wall time, machine load) and the command."""
    start, end = results["machine"]["start"], results["machine"]["end"]
    return [f"# Reproduction report: {results['name']}", "",
            f"Preset `{results.get('preset')}`, started {results['started']} UTC, wall time "
            f"**{results['wall_time_s']:.0f} s** ({results['wall_time_s'] / 60:.1f} min) on "
            f"{start.get('cpus_available', start['cpu_count'])} CPUs "
            f"(load average at start {', '.join(f'{v:.1f}' for v in start.get('load_average', []))}, "
            f"at end {', '.join(f'{v:.1f}' for v in end.get('load_average', []))}; a load above "
            "the CPU count means other processes shared the machine and inflated the timings).", "",
            f"Command: `{' '.join(results.get('command') or [])}`. Every number below is computed by the run "
            "(`results.json` holds them all, with every scene's outcome).", ""]


def headline_markdown(results: Mapping[str, Any], figures: Mapping[str, str]) -> list[str]:
    """Mean success@1..k of every method, its weakest object, and the Fig. 8 figures."""
    evaluation = results["config"]["evaluation"]
    k = evaluation["proposals"]
    md = ["## Headline", "",
          f"Closed-loop evaluation on {evaluation['scenes_per_object']} held-out scenes per object "
          f"(robot `{evaluation['robot']}`): the top-{k} proposals are tried in turn on the identical "
          f"restored scene; success@k = at least one of the first k succeeded. Mean over objects:", "",
          "| method | " + " | ".join(f"mean s@{i}" for i in range(1, k + 1)) + " | lowest object s@%d |" % k,
          "|---" * (k + 2) + "|"]
    for method, table in results["methods"].items():
        names = ev.table_objects(table)
        worst = min(names, key=lambda n: table[n]["success_at"][k - 1])
        md.append(f"| {METHOD_LABELS.get(method, method)} | "
                  + " | ".join(_fmt(ev.mean_success_at(table, i, names)) for i in range(1, k + 1))
                  + f" | {worst} {table[worst]['success_at'][k - 1]:.2f} |")
    md += [""]
    for name in ("fig8_strategy_A", "fig8_strategy_B", "fig8_comparison"):
        if name in figures:
            md += [f"![{name}]({figures[name]})", ""]
    return md


def findings_markdown(results: Mapping[str, Any], figures: Mapping[str, str]) -> list[str]:
    """The issue's figures to reach, the paper's findings and the setup's deviations from the paper."""
    md = ["## Figures to reach (issues 5, 10 and 11) and agreement with the paper", "",
          "| target | measured | threshold | met | detail |", "|---|---|---|---|---|"]
    for t in results["targets"]:
        md.append(f"| {t['target']} | {_fmt(t['value'])} | {t['threshold']} | "
                  f"{'yes' if t['met'] else 'no'} | {t['detail']} |")
    observations = results.get("paper_observations", [])
    if observations:
        md += ["", "| the paper's finding (section 5.2) | measured here | agrees |", "|---|---|---|"]
        md += [f"| {o['claim']} | {o['measured']} | {'yes' if o['agrees'] else 'no'} |" for o in observations]
    md += ["", "Deviations of this setup from the paper's:", ""] + [f"- {d}" for d in results.get("deviations", [])]
    md += ["", "A target that is not met is a disagreement with the paper (or a property of this simulator and its "
           "data sizes); it is reported as measured, never tuned away.", ""]
    return md


def per_object_markdown(results: Mapping[str, Any], figures: Mapping[str, str]) -> list[str]:
    """Every method's per-object scores with Wilson intervals."""
    k = results["config"]["evaluation"]["proposals"]
    md = ["## Per-object results", ""]
    for method, table in results["methods"].items():
        md += [f"### {METHOD_LABELS.get(method, method)}", ""]
        if "_policy" in table:
            md += [f"Policy: `{json.dumps(table['_policy'])}`.", ""]
        md += score_table_markdown(table, k) + [""]
    if "methods_success4" in figures:
        md += [f"![methods]({figures['methods_success4']})", ""]
    return md


def arm_check_markdown(results: Mapping[str, Any], figures: Mapping[str, str]) -> list[str]:
    """The final networks executed by the evaluation's robot and by the UR-10 arm, side by side."""
    check = results.get("arm_check")
    if not check or not check["methods"]:
        return []
    k = results["config"]["evaluation"]["proposals"]
    robot = results["config"]["evaluation"]["robot"]
    md = ["## The same networks executed by the UR-10 arm", "",
          f"The scores above execute every grasp with robot `{robot}`. Here the final network of each method below is "
          "run again by the UR-10 arm (joint-space motion to the pre-grasp, Cartesian descent and lift through its "
          "inverse kinematics, joint motors with the UR-10's torques) on the identical held-out scenes; the camera "
          "images, and so the ranked proposals, are the same in both modes.", "",
          f"| method | mean s@1 {robot} | mean s@1 UR-10 | mean s@{k} {robot} | mean s@{k} UR-10 "
          f"| lowest object s@{k} UR-10 | scenes with the same first success |", "|---|---|---|---|---|---|---|"]
    for label, entry in check["methods"].items():
        table, free = entry["table"], results["methods"][label]
        worst = min(ev.table_objects(table), key=lambda n: table[n]["success_at"][k - 1])
        md.append(f"| {METHOD_LABELS.get(label, label)} | {_fmt(ev.mean_success_at(free, 1))} "
                  f"| {_fmt(ev.mean_success_at(table, 1))} | {_fmt(ev.mean_success_at(free, k))} "
                  f"| {_fmt(ev.mean_success_at(table, k))} | {worst} {table[worst]['success_at'][k - 1]:.2f} "
                  f"| {_fmt(entry['same_first_success'])} |")
    md += [""]
    for label, entry in check["methods"].items():
        md += [f"### {METHOD_LABELS.get(label, label)}, UR-10 arm", ""] + score_table_markdown(entry["table"], k) + [""]
    return md


def _cell(cell: Mapping[int, Mapping[str, Any]] | None, k: int) -> str:
    if cell is None:
        return " | "
    return " | ".join(f"{cell[kk]['value']:.2f} [{cell[kk]['ci95'][0]:.2f}, {cell[kk]['ci95'][1]:.2f}]" for kk in (1, k))


def comparison_markdown(results: Mapping[str, Any], figures: Mapping[str, str]) -> list[str]:
    """The learned methods of the compared runs beside this run's, and this run's policy baselines, per object."""
    comparison = results.get("comparison")
    if not comparison or not comparison["columns"]:
        return []
    k = comparison["k"]
    columns = comparison["columns"]
    md = ["## Presets side by side", "",
          f"Each column: a method of a run (`run: method`; presets {json.dumps(comparison['presets'])}), success@1 and "
          f"success@{k} with 95% Wilson intervals (the mean row: pooled over every scene). Runs compared, read from "
          f"their `results.json`: {', '.join(f'`{d}`' for d in comparison['run_dirs'])}. "
          + " ".join(f"`{label}` was evaluated on {'the same' if same else 'other'} held-out scenes (reset seeds "
                     "and image size)." for label, same in comparison["same_scenes"].items()), "",
          "| object | " + " | ".join(f"{c['run']}: {METHOD_LABELS.get(c['method'], c['method'])} s@1 | s@{k}"
                                    for c in columns) + " |", "|---" * (2 * len(columns) + 1) + "|"]
    for row in comparison_rows(comparison):
        name = f"**{row['object']}**" if row["object"] == "mean" else row["object"]
        md.append(f"| {name} | " + " | ".join(_cell(cell, k) for cell in row["cells"]) + " |")
    return md + [""]


def generated_markdown(results: Mapping[str, Any], figures: Mapping[str, str]) -> list[str]:
    """The final networks and the policy baselines zero-shot on the generated objects."""
    generated = results.get("generated")
    if not generated:
        return []
    k = results["config"]["evaluation"]["proposals"]
    methods = generated["methods"]
    objects = generated["objects"]
    md = ["## Generated objects, zero-shot", "",
          f"{len(objects)} procedurally generated objects (`{generated['family']}`, grasp_env.objects.generated), "
          f"never trained on; {generated['scenes_per_object']} held-out scenes each (reset seeds from the evaluation "
          "seed and each object's name, checked disjoint from the training store). Mean over the objects, 95% Wilson "
          "interval pooled over the scenes:", "",
          f"| method | mean s@1 | 95% CI | mean s@{k} | 95% CI | lowest object s@1 |", "|---|---|---|---|---|---|"]
    for label, table in methods.items():
        worst = min(objects, key=lambda n: table[n]["success_at"][0])
        low1, low_k = (pooled_interval(table, kk, objects) for kk in (1, k))
        md.append(f"| {METHOD_LABELS.get(label, label)} | {_fmt(ev.mean_success_at(table, 1))} | [{low1[0]:.2f}, "
                  f"{low1[1]:.2f}] | {_fmt(ev.mean_success_at(table, k))} | [{low_k[0]:.2f}, {low_k[1]:.2f}] | "
                  f"{worst} {table[worst]['success_at'][0]:.2f} |")
    md += ["", "Per object, success@1 / success@%d:" % k, "",
           "| object | " + " | ".join(METHOD_LABELS.get(m, m) for m in methods) + " |", "|---" * (len(methods) + 1) + "|"]
    for name in objects:
        md.append(f"| {name} | " + " | ".join(f"{t[name]['success_at'][0]:.2f} / {t[name]['success_at'][k - 1]:.2f}"
                                              for t in methods.values()) + " |")
    return md + [""]


def clutter_markdown(results: Mapping[str, Any], figures: Mapping[str, str]) -> list[str]:
    """The clearing benchmark (GSR and DR per method, layout and object family), the clutter network's data and a
    round drawn step by step."""
    clutter = results.get("clutter")
    if not clutter:
        return []
    config = results["config"]
    symmetries = config["evaluation"].get("test_time_symmetries")
    published = "; ".join(f"{name}: " + ", ".join(f"{layout} {g} / {d}" for layout, (g, d) in rows.items())
                          for name, rows in PUBLISHED_CLEARING.items())
    rounds = clutter["rounds"]
    threshold = f"below {clutter['threshold']:g}" if clutter["threshold"] > 0 else "below 0, so never"
    md = ["## Clutter: the clearing benchmark", "",
          f"{rounds} round{'s' if rounds != 1 else ''} per layout of {clutter['num_objects']} objects drawn from the object family "
          "named in the table (`pile`: dropped together into a small region; `packed`: upright side by side), robot "
          f"`{config['evaluation']['robot']}`, VGN's rule: a lifted object is taken away, a round ends when the "
          "table is clear, after two failed grasps in a row, or when the policy declines (a network when its best "
          f"confidence is {threshold}"
          + (", confidences averaged over the 8 symmetries of the image" if symmetries else "")
          + "; the analytic and quasi-random policies when they see no object). Round seeds are held out "
          f"({clutter['seed_rule']}; seed {clutter['seed']}) and checked disjoint from every training store. "
          "GSR = successes / grasps, DR = objects cleared / objects placed, pooled over the rounds, with 95% "
          "Wilson intervals (grasps and objects taken as independent trials).", "",
          _avoidance_sentence(config["clutter"]), "",
          f"Published figures, GSR / DR in %, for scale only (on their own objects, which differ from these): "
          f"{published}.", ""]
    data = results.get("data", {}).get("clutter")
    if data:
        start = config["clutter"].get("init_from")
        clutter_history = results.get("training", {}).get("clutter")
        epochs = TaskRecord.from_dict(clutter_history[-1]).epochs if clutter_history else None
        md += ["The clutter network (`clutter`) is trained on the single-object store and these clutter stores "
               "together (quasi-random grasps in the box of one segmented object drawn uniformly), "
               + (f"for {epochs} epochs " if epochs else "")
               + (f"starting from the weights of `{start}`:" if start else "from scratch:"), "",
               "| layout | trials | success ratio | collection seed | store |", "|---|---|---|---|---|"]
        for layout, entry in data.items():
            summary = entry["summary"]
            md.append(f"| {layout} | {summary['trials']} | {_fmt(summary['success_ratio'])} | {entry['seed']} | "
                      f"`{entry['path']}` |")
        md += [""]
    md += ["| method | objects | layout | GSR | 95% CI | DR | 95% CI | grasps | rounds cleared / ended by 2 failures "
           "/ declined |", "|---|---|---|---|---|---|---|---|---|"]
    for family, entry in clutter["families"].items():
        for method, layouts in entry["methods"].items():
            for layout, run in layouts.items():
                sc = run["scores"]
                gsr_ci, dr_ci, ends = score_cells(sc)
                md.append(f"| {METHOD_LABELS.get(method, method)} | {family} ({len(entry['objects'])}) | {layout} | "
                          f"{_fmt(sc['gsr'])} | {gsr_ci} | {_fmt(sc['dr'])} | {dr_ci} | {sc['grasps']} | "
                          f"{' / '.join(map(str, ends))} |")
    md += [""]
    for method, layouts in clutter.get("pictures", {}).items():
        for layout, picture in layouts.items():
            played = picture["round"]
            md += [f"{METHOD_LABELS.get(method, method)}, {layout} round {config['clutter']['picture_round']} step by "
                   f"step (green: lifted and taken away, red: failed): {played['objects_cleared']} of "
                   f"{played['objects_total']} objects cleared in {played['grasps']} grasps; the round ended "
                   f"{ROUND_ENDS.get(played['end_reason'], played['end_reason'])}.", "",
                   f"![clearing {method} {layout}]({picture['file']})", ""]
    return md


def _avoidance_sentence(settings: Mapping[str, Any]) -> str:
    """How the benchmark's policies treat a grasp that failed (GraspClear-v0's ``info["failed_grasps"]``), from the
    config's ``clutter`` section."""
    parts = []
    for who, skip, key in (("the networks", "skip", "avoid_failed"),
                           ("the analytic grasp", "skips", "analytic_avoid_failed")):
        value = settings.get(key)
        parts.append(f"{who} {skip} grasps closer than {value[0]:g} px to one failed since the last success and "
                     f"turned by less than {value[1]:g} degrees from it" if value else f"{who} may repeat it")
    return ("After a failed grasp " + "; ".join(parts) + " (grasp_env.collection.policies.FailedGraspAvoidance: the best "
            "other grasp is taken, and a policy with none left declines).")


def continual_markdown(results: Mapping[str, Any], figures: Mapping[str, str]) -> list[str]:
    """The continual-learning metrics (defined in the text) and each run's matrix ``R[i][j]``."""
    continual = results.get("continual", {})
    if not continual:
        return []
    k = results["config"]["evaluation"]["proposals"]
    md = ["## Continual learning", "",
          f"R[i][j] = success@{k} on object j after task i (each task's checkpoint evaluated on the same held-out "
          "scenes). Naive fine-tuning is evaluated on the objects seen so far only. Definitions, with t_j the task "
          "that teaches object j and T the last task:", "",
          "- **average final success**: mean over objects of R[T][j];",
          "- **backward transfer** (Lopez-Paz and Ranzato, 2017): mean over the objects learned before the last "
          "task of R[T][j] - R[t_j][j] (negative = forgotten);",
          "- **forgetting** (Chaudhry et al., 2018): per object learned before the last task, "
          "max_{t_j <= i < T} R[i][j] - R[T][j], the drop from its best score to its final one; we report the "
          "average and the maximum over objects;",
          "- **learning accuracy** (Riemer et al., 2019): mean over objects of R[t_j][j], the score right after "
          "the object's own task (low forgetting means little if the new objects are not learned);",
          "- **learning gain**: per object taught after the baseline, R[t_j][j] - R[t_j - 1][j], what its own "
          "task added (needs the score before the task, so only the strategy runs, which evaluate every object "
          "after every task, have it).", "",
          "| run | avg final s@%d | BWT s@%d | avg forgetting s@%d | max forgetting s@%d | avg forgetting s@1 "
          "| learning accuracy s@%d | avg learning gain s@%d |" % (k, k, k, k, k, k),
          "|---|---|---|---|---|---|---|---|"]
    for label, entry in continual.items():
        m, m1 = entry["metrics"][str(k)], entry["metrics"]["1"]
        md.append(f"| {METHOD_LABELS.get(label, label)} | {_fmt(m['average_final'])} | {_fmt(m['backward_transfer'])} "
                  f"| {_fmt(m['average_forgetting'])} | {_fmt(m['max_forgetting'])} | {_fmt(m1['average_forgetting'])} "
                  f"| {_fmt(m.get('learning_accuracy', math.nan))} | {_fmt(m.get('average_learning_gain', math.nan))} |")
    md += [""]
    for label, entry in continual.items():
        md += [f"### {METHOD_LABELS.get(label, label)}: R (success@{k})", ""] + _matrix_table(entry, k) + [""]
        for key, what in (("forgetting", "Forgetting"), ("learning_gain", "Learning gain")):
            per_object = entry["metrics"][str(k)].get(key)
            if per_object:
                md += [f"{what} per object: " + ", ".join(f"{n} {v:+.2f}" if key == "learning_gain" else f"{n} {v:.2f}"
                                                         for n, v in per_object.items()), ""]
        if f"matrix_{label}" in figures:
            md += [f"![{label}]({figures[f'matrix_{label}']})", ""]
    return md


def feature_sources_markdown(results: Mapping[str, Any], figures: Mapping[str, str]) -> list[str]:
    """The feature-source comparison: mean success on the new objects per source and data size."""
    fs = results.get("feature_sources")
    if not fs:
        return []
    k = results["config"]["evaluation"]["proposals"]
    sizes = fs["trials_per_object"]
    md = ["## Feature sources (the paper's central claim)", "",
          f"Each CNN is frozen and a fresh FCC (same initialisation) is trained for grasping the new objects "
          f"({', '.join(fs['new_objects'])}) for {fs['epochs']} epochs with the first scenes of each object in the "
          f"store; evaluated closed loop on their held-out scenes. Sources: Grasping Features = strategy B's "
          f"baseline CNN (trained for grasping {', '.join(fs['pretraining_objects'])}); visual features = the same "
          "CNN trained for object classification + segmentation (simulator labels) on the same renders; random = "
          "the CNN at its initialisation.", "",
          "| source | " + " | ".join(f"{n} trials/object" for n in sizes) + " |", "|---" * (len(sizes) + 1) + "|"]
    for source, curve in fs["curves"].items():
        md.append(f"| {SOURCE_LABELS.get(source, source)} | "
                  + " | ".join(f"{c['mean_success_at'][k - 1]:.3f} (s@1 {c['mean_success_at'][0]:.2f}; "
                               f"{c['train_trials']} trials)" for c in curve) + " |")
    md += ["", f"Cells: mean success@{k} over the new objects (mean s@1; trials actually used in total)."]
    if "visual_training" in fs:
        final = fs["visual_training"]["final"]
        md += ["", f"Visual pretraining: {fs['visual_training']['scenes']} scenes, classes "
               f"{fs['visual_training']['classes']}, final training accuracy {_fmt(final.get('accuracy', math.nan))}, "
               f"mask IoU {_fmt(final.get('mask_iou', math.nan))}."]
    md += [""]
    if "learning_curves" in figures:
        md += [f"![learning curves]({figures['learning_curves']})", ""]
    return md


def pictures_markdown(results: Mapping[str, Any], figures: Mapping[str, str]) -> list[str]:
    """The feature pictures' statistics (Figs. 3 and 4) and their figure."""
    pictures = results.get("pictures")
    if not pictures:
        return []
    md = ["## Feature pictures (Figs. 3 and 4)", "",
          "The channel mean of the last CNN block (what the FCC reads), upsampled to the image and scaled to [0, 1], "
          "on the stored scene of each object with the most successful trials, clean and with depth noise "
          f"(sigma {results['config']['pictures']['depth_noise']} m). `succ/object` = mean activation at the "
          "successful trial pixels / mean over the object: above 1 means the activations peak where grasps "
          "succeed.", "", "| scene | source | succ/object | at failures / object | peak on object | peak to nearest success (px) |",
          "|---|---|---|---|---|---|"]
    for panel in pictures["panels"]:
        for source, s in panel["statistics"].items():
            fail = s["mean_at_failures"] / s["mean_on_object"] if s["mean_on_object"] else math.nan
            md.append(f"| {panel['key']} ({panel['successes']}/{panel['trials']} successes) | {source} | "
                      f"{_fmt(s['success_to_object_ratio'])} | {_fmt(fail)} | {s['peak_on_object']} | "
                      f"{_fmt(s['peak_to_nearest_success_px'], 1)} |")
    md += [""]
    if "feature_pictures" in figures:
        md += [f"![features]({figures['feature_pictures']})", ""]
    return md


def data_markdown(results: Mapping[str, Any], figures: Mapping[str, str]) -> list[str]:
    """The store, its per-object counts and the held-out scenes' disjointness check."""
    data = results["data"]
    summary = data["summary"]
    md = ["## Data", "",
          f"Store `{data['path']}`: {summary['scenes']} scenes, {summary['trials']} trials, quasi-random success ratio "
          f"{summary['success_ratio']:.3f}. Collection seeds: {data['collection_seeds']}.", "",
          "| object | scenes | trials | successes | success ratio |", "|---|---|---|---|---|"]
    for name, row in summary["objects"].items():
        md.append(f"| {name} | {row['scenes']} | {row['trials']} | {row['successes']} | {row['success_ratio']:.3f} |")
    held = results["heldout"]
    d = held["disjoint_from_training"]
    md += ["", f"Held-out scenes: {held['scenes_per_object']} per object, reset seeds {held['seed_rule']}; checked "
           f"against the {d['training_scenes']} stored training scenes: {d['shared_seeds']} shared seeds, "
           f"{d['shared_poses']} shared object poses.", ""]
    return md


def training_markdown(results: Mapping[str, Any], figures: Mapping[str, str]) -> list[str]:
    """One row per training task of every run."""
    md = ["## Training", "", "| run | task | mode | scenes (train/val) | trials | epochs | val AUC | val accuracy | s |",
          "|---|---|---|---|---|---|---|---|---|"]
    for run, history in results.get("training", {}).items():
        for h in map(TaskRecord.from_dict, history):
            final = h.final or {}
            md.append(f"| {run} | {h.name} | {h.mode} | {h.train_scenes}/{h.val_scenes} | {h.train_trials} "
                      f"| {h.epochs} | {_fmt(final.get('val_auc', math.nan))} | {_fmt(final.get('val_accuracy', math.nan))} "
                      f"| {h.seconds:.1f} |")
    return md


def provenance_markdown(results: Mapping[str, Any], figures: Mapping[str, str]) -> list[str]:
    """The configuration, the stage timings, the versions and the machine."""
    md = ["", "## Configuration, seeds, versions, timings", "", "```yaml",
          yaml.safe_dump(results["config"], sort_keys=False).rstrip(), "```", "", "| stage | seconds |", "|---|---|"]
    md += [f"| {stage} | {seconds:.1f} |" for stage, seconds in results["timings"].items()]
    md += [f"| **total** | {results['wall_time_s']:.1f} |", "",
           f"Grasp trials executed by the evaluation: {results['trials_executed_in_evaluation']}.", "",
           "| package | version |", "|---|---|"]
    md += [f"| {package} | {version} |" for package, version in results["versions"].items()]
    md += ["", f"Machine: `{json.dumps(results['machine'])}`", ""]
    return md


#: The report's sections in order; each renders its part of the results as markdown lines.
SECTIONS = (header_markdown, headline_markdown, comparison_markdown, findings_markdown, per_object_markdown,
            arm_check_markdown, generated_markdown, clutter_markdown, continual_markdown, feature_sources_markdown, pictures_markdown, data_markdown, training_markdown,
            provenance_markdown)


def build_markdown(results: Mapping[str, Any], figures: Mapping[str, str]) -> str:
    """The report's markdown, from the results and the figure file names."""
    return "\n".join(line for section in SECTIONS for line in section(results, figures))


# ----------------------------------------------------------------------------------------------------
# Figures and files


def feature_source_curves(feature_sources: Mapping[str, Any], k: int) -> list[fig.Curve]:
    """The learning curve of each feature source: mean success@k on the new objects against trials per new
    object, with the mean of the per-object Wilson bounds as a band."""
    curves = []
    for source, curve in feature_sources["curves"].items():
        bounds = [[np.mean([row["ci95"][k - 1][side] for row in c["per_object"].values()]) for c in curve]
                  for side in (0, 1)]
        curves.append(fig.Curve(SOURCE_LABELS.get(source, source), [c["trials_per_object"] for c in curve],
                                [c["mean_success_at"][k - 1] for c in curve], band=(bounds[0], bounds[1])))
    return curves


def make_figures(results: Mapping[str, Any], run_dir: Path) -> dict[str, str]:
    """Every figure of the report; returns name -> file name (relative to ``run_dir``)."""
    k = results["config"]["evaluation"]["proposals"]
    methods = results["methods"]
    order = [*results["config"].get("simple_objects", []), *results["config"].get("complex_objects", [])] or None
    figures: dict[str, str] = {}

    def save(name: str, function: Any, *args: Any, **kwargs: Any) -> None:
        function(*args, run_dir / f"{name}.png", **kwargs)
        figures[name] = f"{name}.png"

    for s in ("A", "B"):
        if f"strategy_{s}" in methods:
            save(f"fig8_strategy_{s}", fig.plot_success_histogram, methods[f"strategy_{s}"],
                 METHOD_LABELS[f"strategy_{s}"])
    if "strategy_A" in methods and "strategy_B" in methods:
        save("fig8_comparison", fig.plot_grouped, {m: methods[m] for m in ("strategy_A", "strategy_B")}, k,
             f"Strategy A vs B, success@{k}", objects=order, labels=METHOD_LABELS)
    save("methods_success4", fig.plot_grouped, dict(methods), k, f"All methods, success@{k}", objects=order,
         labels=METHOD_LABELS)
    for label, entry in results.get("continual", {}).items():
        save(f"matrix_{label}", fig.plot_matrix, entry, k, f"{METHOD_LABELS.get(label, label)}: R[i][j] = success@{k}")
    feature_sources = results.get("feature_sources", {})
    if feature_sources.get("curves"):
        panel = "Frozen CNN features, FCC trained on\n" + ", ".join(feature_sources["new_objects"])
        save("learning_curves", fig.plot_learning_curves, {panel: feature_source_curves(feature_sources, k)},
             xlabel="trials per new object (FCC training)", ylabel=f"mean success@{k} on new objects")
    if results.get("pictures"):
        with np.load(run_dir / results["pictures"]["file"]) as arrays:
            save("feature_pictures", fig.plot_feature_pictures, results["pictures"], dict(arrays), labels=SOURCE_LABELS)
    return figures


def _json_safe(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(k): _json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_safe(v) for v in value]
    if isinstance(value, (np.floating, float)):
        return float(value) if math.isfinite(value) else None
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, Path):
        return str(value)
    return value


def _from_json(value: Any) -> Any:
    """JSON null back to NaN in numeric lists (the matrices and metrics)."""
    if isinstance(value, dict):
        return {k: _from_json(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_from_json(v) for v in value]
    return math.nan if value is None else value


#: Entries of ``results.json`` read as they are: settings, where a null means None, not a missing number.
SETTINGS = ("config", "preset")


def read_results(run_dir: str | Path) -> dict[str, Any]:
    """A finished run's ``results.json`` (JSON nulls back to NaN, except in :data:`SETTINGS`)."""
    with open(Path(run_dir) / "results.json") as f:
        stored = json.load(f)
    results = _from_json({key: value for key, value in stored.items() if key not in SETTINGS})
    results.update({key: stored[key] for key in SETTINGS if key in stored})
    return results


def write_report(results: dict[str, Any], run_dir: Path) -> Path:
    """Draw the figures and write ``results.json`` and ``report.md`` into ``run_dir`` (``results`` holds the
    findings already, :func:`learners.experiment.findings.add_findings`); returns the report's path."""
    run_dir = Path(run_dir)
    figures = make_figures(results, run_dir)
    results["figures"] = figures
    with open(run_dir / "results.json", "w") as f:
        json.dump(_json_safe(results), f, indent=1)
    path = run_dir / "report.md"
    path.write_text(build_markdown(results, figures))
    return path


def headline(run_dir: str | Path) -> str:
    """A short text summary of a finished run (from its ``results.json``): mean success@k per method, the
    targets and the wall time."""
    run_dir = Path(run_dir)
    results = read_results(run_dir)
    k = results["config"]["evaluation"]["proposals"]
    lines = [f"{run_dir / 'report.md'}: wall time {results['wall_time_s']:.0f} s",
             f"{'method':<34}" + "".join(f"{f'mean s@{i}':>11}" for i in range(1, k + 1))]
    for method, table in results["methods"].items():
        names = ev.table_objects(table)
        lines.append(f"{METHOD_LABELS.get(method, method):<34}"
                     + "".join(f"{ev.mean_success_at(table, i, names):>11.3f}" for i in range(1, k + 1)))
    for t in results["targets"]:
        lines.append(f"[{'met' if t['met'] else 'NOT met'}] {t['target']}: {_fmt(t['value'])} ({t['threshold']}) "
                     f"{t['detail']}")
    return "\n".join(lines)
