"""Learning gain beside forgetting for task sequences continued from one network.

Each compared run (a :func:`learners.training.train.run_sequence` folder: online EWC, naive fine-tuning, replay,
or a joint network trained on everything at once) is scored as a continual-learning matrix ``R``: row 0 is the
network the sequences start from (``before``), row ``i`` the run's checkpoint after its task ``i``
(``tasks/NN_<name>.pt``); the columns are the objects, each on the same held-out scenes, top-k closed loop. An
object the ``before`` network was trained on is learned at row 0, any other at the first of the run's tasks that
trained on it, so :func:`learners.evaluation.closed_loop.continual_metrics` gives what each task added to its own
objects (learning gain) and what the later tasks took from the earlier ones (forgetting).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

import learners.evaluation.closed_loop as ev
from grasp_env.tables import markdown_table
from learners.model.checkpoint import Checkpoint, load_checkpoint, load_model, trained_objects


def run_task_checkpoints(run_dir: str | Path) -> list[Path]:
    """The run's checkpoint after each of its own tasks, in order; ValueError for a folder without them."""
    paths = sorted(Path(run_dir, "tasks").glob("*.pt"))
    if not paths:
        raise ValueError(f"{run_dir}: expected a training run's folder with tasks/NN_<name>.pt checkpoints, found none")
    return paths


def learned_rows(objects: Sequence[str], before: Sequence[str], run_tasks: Sequence[Sequence[str]]) -> list[int]:
    """Per object, the matrix row that teaches it: 0 for one of ``before``'s objects, else ``1 + i`` for the first
    of ``run_tasks`` (each task's objects) that holds it; ValueError naming an object no task teaches."""
    rows = []
    for name in objects:
        if name in before:
            rows.append(0)
            continue
        row = next((i + 1 for i, task in enumerate(run_tasks) if name in task), None)
        if row is None:
            raise ValueError(f"object {name!r}: neither the starting network nor any task of the run trained on it")
        rows.append(row)
    return rows


def score_runs(
    before: str | Path,
    runs: Mapping[str, str | Path],
    objects: Sequence[str],
    scenes_per_object: int,
    seed: int,
    env_kwargs: Mapping[str, Any],
    proposals: int = ev.MAX_PROPOSALS,
    options: Mapping[str, Any] | None = None,
    workers: int = 2,
) -> dict[str, Any]:
    """Score ``runs`` (label -> run folder) against the network ``before`` on ``objects`` (held-out scenes of
    ``seed``, see the module docstring): per run its tasks, learned rows, per-row score tables, the matrices of
    success@1..k and :func:`learners.evaluation.closed_loop.continual_metrics` at success@1 and success@k."""
    options = dict(options or {})
    start = load_checkpoint(before)
    before_objects = trained_objects(start.history)
    scenes = ev.make_heldout_scenes(list(objects), scenes_per_object, seed, env_kwargs)
    results: dict[str, Any] = {
        "before": str(before),
        "objects": list(objects),
        "scenes_per_object": scenes_per_object,
        "seed": seed,
        "proposals": proposals,
        "runs": {},
    }
    with ev.TrialRunner({**env_kwargs, "objects": list(objects)}, workers) as runner:

        def scores(state: Checkpoint) -> dict[str, Any]:
            outcomes = ev.evaluate_network(runner, load_model(state), scenes, proposals, **options)
            return ev.per_object_scores(outcomes, proposals, objects)

        first_row = scores(start)
        for label, run_dir in runs.items():
            states = [load_checkpoint(path) for path in run_task_checkpoints(run_dir)]
            history = states[-1].history
            own = history[len(history) - len(states) :]  # the tasks this run added
            learned_at = learned_rows(objects, before_objects, [record.objects or () for record in own])
            rows = [first_row, *(scores(state) for state in states)]
            results["runs"][label] = {
                "run": str(run_dir),
                "tasks": [record.name for record in own],
                "learned_at": learned_at,
                "rows": rows,
                **continual_summary(rows, objects, learned_at, proposals),
            }
    return results


def continual_summary(
    rows: Sequence[Mapping[str, Any]], objects: Sequence[str], learned_at: Sequence[int], proposals: int
) -> dict[str, Any]:
    """The matrices (k = 1..proposals) of the score tables ``rows`` and their metrics at success@1 and
    success@proposals, per-object forgetting and gain keyed by object name."""
    matrices = {
        k: np.array([[row[name]["success_at"][k - 1] for name in objects] for row in rows])
        for k in range(1, proposals + 1)
    }
    metrics = {}
    for k in sorted({1, proposals}):
        found = ev.continual_metrics(matrices[k], learned_at)
        for per_object in ("forgetting", "learning_gain"):
            found[per_object] = {objects[j]: value for j, value in found[per_object].items()}
        metrics[str(k)] = found
    return {"matrix": {str(k): m.tolist() for k, m in matrices.items()}, "metrics": metrics}


def summary_table(results: Mapping[str, Any]) -> list[str]:
    """Markdown rows: per run, at success@1 and success@k, the mean learning gain of the objects its tasks taught,
    the mean and largest forgetting of the objects learned before its last task, and the mean final score."""
    ks = sorted({1, results["proposals"]})
    header = [
        "run",
        "tasks",
        *(title for i in ks for title in (f"gain s@{i}", f"forgetting s@{i} (max)", f"final s@{i}")),
    ]
    rows = []
    for label, run in results["runs"].items():
        cells: list[Any] = [label, len(run["tasks"])]
        for i in ks:
            m = run["metrics"][str(i)]
            cells += [
                f"{m['average_learning_gain']:+.3f}",
                f"{m['average_forgetting']:.3f} ({m['max_forgetting']:.2f})",
                f"{m['average_final']:.3f}",
            ]
        rows.append(cells)
    return markdown_table(header, rows)


def matrix_table(results: Mapping[str, Any], label: str, k: int) -> list[str]:
    """Markdown rows of one run's success@k matrix: a row per network (before, then after each task)."""
    run, objects = results["runs"][label], results["objects"]
    networks = zip(["(start)", *run["tasks"]], run["matrix"][str(k)])
    return markdown_table(["after", *objects], ([name, *(f"{v:.2f}" for v in row)] for name, row in networks))
