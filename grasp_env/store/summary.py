"""Summaries of a store file: counts per object and failure reason, size on disk, as a dict and as text; the
success ratios per object of several files side by side."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from grasp_env.store.collection_writer import journal_status
from grasp_env.store.reader import GraspDataset
from grasp_env.store.schema import KNOWN_FAILURE_REASONS
from grasp_env.tables import markdown_table


def summarize(ds: GraspDataset) -> dict[str, Any]:
    """Counts of a dataset: per object scenes/trials/successes, failure reasons, size on disk."""
    trials = ds.trials()
    object_of_trial = ds.object_names[trials.scene_index] if len(trials) else np.zeros(0, dtype=str)
    per_object = {}
    for name in sorted(set(ds.object_names.tolist())):
        sel = object_of_trial == name
        n = int(sel.sum())
        per_object[name] = {
            "scenes": int((ds.object_names == name).sum()),
            "trials": n,
            "successes": int(trials.success[sel].sum()),
            "success_ratio": float(trials.success[sel].mean()) if n else float("nan"),
        }
    reasons, counts = np.unique(trials.failure_reason, return_counts=True)
    order = {r: i for i, r in enumerate(KNOWN_FAILURE_REASONS)}
    failure_counts = dict(sorted(zip(reasons.tolist(), counts.tolist()), key=lambda kv: (order.get(kv[0], 99), kv[0])))
    size = ds.path.stat().st_size
    journal = journal_status(ds.path)
    return {
        "path": str(ds.path),
        "scenes": ds.num_scenes,
        "trials": ds.num_trials,
        "success_ratio": float(trials.success.mean()) if len(trials) else float("nan"),
        "objects": per_object,
        "failure_reasons": failure_counts,
        "bytes": size,
        "bytes_per_1000_trials": size / ds.num_trials * 1000 if ds.num_trials else float("nan"),
        "image_size": ds.image_size,
        "complete": ds.attrs["complete"],
        "env_id": ds.attrs["env_id"],
        "renderer": ds.attrs["renderer"],
        "created": ds.attrs["created"],
        "journal_scenes": journal.scenes,
        "being_written": journal.writing,
    }


def collection_state(summary: Mapping[str, Any]) -> str:
    """How far the collection of a summarized file is, in words: ``""`` for a finished one; otherwise whether a
    collector is writing it now and how many more scenes its journal holds than the file shows."""
    if summary["complete"]:
        return ""
    journal = summary.get("journal_scenes", 0)
    pending = f"; its journal holds {journal} more scenes" if journal else ""
    if summary.get("being_written"):
        return f"being written by a running collection{pending}"
    return f"unfinished collection{pending}"


def format_summary(summary: Mapping[str, Any]) -> str:
    """The summary of ``summarize`` as readable text."""
    state = collection_state(summary)
    lines = [
        f"{summary['path']}: {summary['env_id']} ({summary['renderer']}), images {summary['image_size'][0]}x"
        f"{summary['image_size'][1]}, created {summary['created']}" + (f"  [{state}]" if state else ""),
        f"{summary['scenes']} scenes, {summary['trials']} trials, success ratio {summary['success_ratio']:.3f}",
        f"size {summary['bytes'] / 1e6:.3f} MB, {summary['bytes_per_1000_trials'] / 1e6:.3f} MB per 1000 trials",
        f"{'object':<20} {'scenes':>7} {'trials':>7} {'success':>8} {'ratio':>6}",
    ]
    for name, row in summary["objects"].items():
        lines.append(
            f"{name:<20} {row['scenes']:>7} {row['trials']:>7} {row['successes']:>8} {row['success_ratio']:>6.3f}"
        )
    lines.append("failure reasons: " + ", ".join(f"{k} {v}" for k, v in summary["failure_reasons"].items()))
    return "\n".join(lines)


def format_success_comparison(summaries: Mapping[str, Mapping[str, Any]]) -> str:
    """A markdown table of the success ratio per object (successes / trials) of several summaries of
    :func:`summarize`, one column per label, and the overall ratio."""
    labels = list(summaries)
    objects = sorted({name for summary in summaries.values() for name in summary["objects"]})

    def cell(row: Mapping[str, Any] | None) -> str:
        return "-" if row is None else f"{row['success_ratio']:.3f} ({row['successes']}/{row['trials']})"

    rows = [[name, *(cell(summaries[label]["objects"].get(name)) for label in labels)] for name in objects]
    totals = {
        label: {
            "success_ratio": s["success_ratio"],
            "trials": s["trials"],
            "successes": sum(row["successes"] for row in s["objects"].values()),
        }
        for label, s in summaries.items()
    }
    rows.append(["all", *(cell(totals[label]) for label in labels)])
    return "\n".join(markdown_table(["object", *labels], rows))
