"""Reproduction runs side by side: the learned methods of several runs (e.g. ``--preset paper`` and ``--preset
best``) and this run's analytic and quasi-random grasps, per object and on average, with Wilson intervals.

:func:`compare_runs` builds the comparison from the runs' results (``results.json`` of
:mod:`learners.experiment.run`); :func:`comparison_rows` turns it into the numbers of the report's table
(:mod:`learners.experiment.report` renders them).
"""

from __future__ import annotations

from typing import Any, Mapping, Sequence

import learners.evaluation.closed_loop as ev
#: The learned methods a run contributes to the comparison, when it has them.
COMPARED_NETWORKS = ("strategy_B", "joint")
#: This run's policy baselines shown beside them.
COMPARED_POLICIES = ("analytic", "quasi_random")


def pooled_interval(table: Mapping[str, Any], k: int, objects: Sequence[str]) -> tuple[float, float]:
    """The 95% Wilson interval of success@k over all the scenes of ``objects`` pooled (with the same number of
    scenes per object, its centre is the mean over objects)."""
    successes = sum(int(table[name]["successes"][k - 1]) for name in objects)
    return ev.wilson_interval(successes, sum(int(table[name]["n"]) for name in objects))


def compare_runs(results: Mapping[str, Any], others: Mapping[str, Mapping[str, Any]]) -> dict[str, Any]:
    """The comparison of this run (``results``) with the runs in ``others`` (label -> their results): one column
    per learned method of :data:`COMPARED_NETWORKS` of every run (the others first), then this run's
    :data:`COMPARED_POLICIES`; ``objects``: every column's objects in order of appearance; ``same_scenes`` says, per other run, whether its held-out scenes had the same
    reset seeds and image size as this run's (the scores are then paired scene by scene)."""
    k = results["config"]["evaluation"]["proposals"]
    runs = {**others, results["name"]: results}
    columns, same_scenes = [], {}
    for label, run in runs.items():
        if run["config"]["evaluation"]["proposals"] < k:
            raise ValueError(f"run {label!r} tried {run['config']['evaluation']['proposals']} proposals per scene, "
                             f"this run {k}: success@{k} is not comparable")
        if run is not results:
            same_scenes[label] = (run["heldout"]["seeds"] == results["heldout"]["seeds"]
                                  and run["config"]["data"]["image_size"] == results["config"]["data"]["image_size"])
        columns += [{"run": label, "method": m, "table": run["methods"][m]} for m in COMPARED_NETWORKS
                    if m in run["methods"]]
    columns += [{"run": results["name"], "method": m, "table": results["methods"][m]} for m in COMPARED_POLICIES
                if m in results["methods"]]
    objects = list(dict.fromkeys(name for column in columns for name in ev.table_objects(column["table"])))
    return {"k": k, "objects": objects, "columns": columns, "same_scenes": same_scenes,
            "presets": {label: run.get("preset") for label, run in runs.items()}}


def comparison_rows(comparison: Mapping[str, Any]) -> list[dict[str, Any]]:
    """One row per object of the comparison and a last ``mean`` row: per column, success@1 and success@k with
    their 95% Wilson intervals (pooled over the objects' scenes in the mean row). Objects that a column lacks
    are None in that column; the mean row of a column covers the comparison's objects only if it has them all."""
    k, objects = comparison["k"], list(comparison["objects"])
    rows = []
    for name in [*objects, "mean"]:
        cells = []
        for column in comparison["columns"]:
            table = column["table"]
            if name == "mean":
                if not all(o in table for o in objects):
                    cells.append(None)
                    continue
                cells.append({kk: {"value": ev.mean_success_at(table, kk, objects),
                                   "ci95": pooled_interval(table, kk, objects)} for kk in (1, k)})
            elif name in table:
                cells.append({kk: {"value": table[name]["success_at"][kk - 1], "ci95": tuple(table[name]["ci95"][kk - 1])}
                              for kk in (1, k)})
            else:
                cells.append(None)
        rows.append({"object": name, "cells": cells})
    return rows

