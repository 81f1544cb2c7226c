"""The figures of the reports (matplotlib, Agg backend): success bars per object, grouped comparisons, the
continual-learning matrix, learning curves and feature pictures. Each function draws what it is given into one
PNG and returns its path."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

import learners.evaluation.closed_loop as ev
from learners.experiment.pictures import PicturesResult

#: The bar colour of each rank, first success at rank 1 darkest.
RANK_COLOURS = ("#1b5e20", "#43a047", "#a5d6a7", "#e8f5e9")


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_success_histogram(table: Mapping[str, Any], title: str, path: Path) -> Path:
    """Stacked bars per object: success@1, then what each further rank adds, with the Wilson interval of the
    last rank's success.

    :param table: a score table (:func:`learners.evaluation.closed_loop.per_object_scores`).
    :param title: the figure's title.
    :param path: the PNG written.
    :returns: ``path``."""
    plt = _plt()
    names = ev.table_objects(table)
    k = len(table[names[0]]["success_at"])
    fig, ax = plt.subplots(figsize=(max(6.0, 0.7 * len(names) + 2), 3.6))
    bottom = np.zeros(len(names))
    for rank in range(k):
        values = np.array([table[n]["success_at"][rank] for n in names])
        ax.bar(
            names,
            values - bottom,
            bottom=bottom,
            color=RANK_COLOURS[rank % 4],
            edgecolor="black",
            linewidth=0.4,
            label=f"success with {rank + 1} proposal{'s' if rank else ''}",
        )
        bottom = values
    lo = np.array([table[n]["ci95"][-1][0] for n in names])
    hi = np.array([table[n]["ci95"][-1][1] for n in names])
    ax.errorbar(
        np.arange(len(names)),
        bottom,
        yerr=[bottom - lo, hi - bottom],
        fmt="none",
        ecolor="black",
        capsize=3,
        linewidth=0.8,
    )
    ax.set_ylim(0, 1.05)
    ax.set_ylabel("success rate")
    ax.set_title(
        f"{title}\nN = {table[names[0]]['n']} scenes per object; bars: 95% Wilson CI of success@{k}", fontsize=9
    )
    ax.tick_params(axis="x", rotation=35, labelsize=8)
    ax.legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def plot_grouped(
    tables: Mapping[str, Mapping[str, Any]],
    k: int,
    title: str,
    path: Path,
    objects: list[str] | None = None,
    labels: Mapping[str, str] | None = None,
) -> Path:
    """Grouped bars of success@k per object, one bar per method, with Wilson intervals.

    :param tables: method -> its score table.
    :param k: the rank.
    :param title: the figure's title.
    :param path: the PNG written.
    :param objects: the objects' order (None: first appearance).
    :param labels: method -> its name in the legend (default: the method).
    :returns: ``path``."""
    labels = labels or {}
    plt = _plt()
    methods = list(tables)
    names = objects or list(dict.fromkeys(n for t in tables.values() for n in ev.table_objects(t)))
    width = 0.8 / len(methods)
    fig, ax = plt.subplots(figsize=(max(7.0, 0.9 * len(names) + 2), 3.8))
    for m, method in enumerate(methods):
        xs, values, lo, hi = [], [], [], []
        for i, name in enumerate(names):
            if name in tables[method]:
                row = tables[method][name]
                xs.append(i + (m - (len(methods) - 1) / 2) * width)
                values.append(row["success_at"][k - 1])
                lo.append(row["success_at"][k - 1] - row["ci95"][k - 1][0])
                hi.append(row["ci95"][k - 1][1] - row["success_at"][k - 1])
        ax.bar(xs, values, width=width, label=labels.get(method, method), edgecolor="black", linewidth=0.3)
        ax.errorbar(xs, values, yerr=[lo, hi], fmt="none", ecolor="black", capsize=1.5, linewidth=0.6)
    ax.set_xticks(np.arange(len(names)), names, rotation=35, fontsize=8)
    ax.set_ylim(0, 1.05)
    ax.set_ylabel(f"success@{k}")
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=6.5, ncol=4, loc="upper center", bbox_to_anchor=(0.5, -0.3))
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def plot_matrix(
    matrix: Sequence[Sequence[float]], objects: Sequence[str], tasks: Sequence[str], title: str, path: Path
) -> Path:
    """Heatmap of a continual-learning matrix.

    :param matrix: ``R[i][j]``, the score on object j after task i (NaN: not evaluated, drawn blank).
    :param objects: the columns' objects.
    :param tasks: the rows' tasks.
    :param title: the figure's title.
    :param path: the PNG written.
    :returns: ``path``."""
    plt = _plt()
    values = np.array(matrix, dtype=np.float64)
    fig, ax = plt.subplots(figsize=(0.65 * values.shape[1] + 2.5, 0.45 * values.shape[0] + 1.8))
    image = ax.imshow(np.ma.masked_invalid(values), vmin=0, vmax=1, cmap="viridis")
    for i in range(values.shape[0]):
        for j in range(values.shape[1]):
            if np.isfinite(values[i, j]):
                ax.text(
                    j,
                    i,
                    f"{values[i, j]:.2f}",
                    ha="center",
                    va="center",
                    fontsize=7,
                    color="white" if values[i, j] < 0.6 else "black",
                )
    ax.set_xticks(range(values.shape[1]), list(objects), rotation=45, ha="right", fontsize=8)
    ax.set_yticks(range(values.shape[0]), [f"after {t}" for t in tasks], fontsize=8)
    ax.set_title(title, fontsize=9)
    fig.colorbar(image, ax=ax, fraction=0.03)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


@dataclass
class Curve:
    """One line of a learning-curve panel.

    :param label: its legend entry.
    :param xs: the data sizes.
    :param ys: the success at each.
    :param band: ``(low, high)`` drawn shaded around it (None: none).
    :param level: draw a dotted horizontal line at ``ys[0]`` (a method that does not learn).
    """

    label: str
    xs: Sequence[float]
    ys: Sequence[float]
    band: tuple[Sequence[float], Sequence[float]] | None = None
    level: bool = False


def plot_learning_curves(
    panels: Mapping[str, Sequence[Curve]],
    path: Path,
    xlabel: str,
    ylabel: str,
    title: str | None = None,
    xmax: float | None = None,
) -> Path:
    """Success against training data on a log x axis, one panel per entry, sharing the y axis in [0, 1].

    :param panels: a panel's title -> its curves.
    :param path: the PNG written.
    :param xlabel: the x axis's label.
    :param ylabel: the y axis's label.
    :param title: the figure's title (None: none).
    :param xmax: the x axis's right end (None: automatic).
    :returns: ``path``."""
    plt = _plt()
    figure, axes = plt.subplots(1, len(panels), figsize=(5.5 * len(panels), 3.8), sharey=True, squeeze=False)
    for axis, (panel_title, curves) in zip(axes[0], panels.items()):
        for curve in curves:
            if curve.level:
                axis.axhline(curve.ys[0], color="grey", linestyle=":", label=curve.label)
                continue
            (line,) = axis.plot(curve.xs, curve.ys, marker="o", label=curve.label)
            if curve.band is not None:
                axis.fill_between(curve.xs, curve.band[0], curve.band[1], color=line.get_color(), alpha=0.15)
        axis.set_xscale("log")
        if xmax is not None:
            axis.set_xlim(right=xmax)
        axis.set_xlabel(xlabel)
        axis.set_title(panel_title, fontsize=8)
        axis.grid(alpha=0.3)
    axes[0, 0].set_ylabel(ylabel)
    axes[0, 0].set_ylim(-0.02, 1.05)
    axes[0, -1].legend(loc="best", fontsize=8)
    if title:
        figure.suptitle(title, fontsize=9)
    figure.tight_layout()
    figure.savefig(path, dpi=120)
    plt.close(figure)
    return path


def plot_feature_pictures(
    pictures: PicturesResult, arrays: Mapping[str, np.ndarray], path: Path, labels: Mapping[str, str] | None = None
) -> Path:
    """Rows: each object clean and noisy; columns: RGB, depth, then each source's activations, trials on top.

    :param pictures: the panels (:func:`learners.experiment.pictures.compute_pictures`).
    :param arrays: the arrays of its ``.npz`` file.
    :param path: the PNG written.
    :param labels: source -> its name in the figure (default: the source).
    :returns: ``path``."""
    labels = labels or {}
    plt = _plt()
    sources = [s for s in ("visual", "grasping", "random") if s in pictures.sources]
    panels = pictures.panels
    columns = 2 + len(sources)
    fig, axes = plt.subplots(len(panels), columns, figsize=(2.3 * columns, 2.3 * len(panels)), squeeze=False)
    for r, panel in enumerate(panels):
        key = panel.key
        pixels, success = arrays[f"{key}_pixels"], arrays[f"{key}_success"]
        depth = arrays[f"{key}_depth"]
        images = [(arrays[f"{key}_rgb"], None, "RGB"), (depth, "gray_r", f"depth ({panel.variant})")]
        images += [(arrays[f"{key}_{s}"], "inferno", labels.get(s, s)) for s in sources]
        for c, (image, cmap, label) in enumerate(images):
            ax = axes[r, c]
            ax.imshow(
                image,
                cmap=cmap,
                vmin=np.percentile(depth, 1) if c == 1 else None,
                vmax=np.percentile(depth, 99) if c == 1 else None,
                interpolation="nearest",
            )
            if c != 1:
                ax.scatter(
                    pixels[success, 0] - 0.5,
                    pixels[success, 1] - 0.5,
                    s=14,
                    c="lime",
                    marker="o",
                    edgecolors="black",
                    linewidths=0.4,
                )
                ax.scatter(
                    pixels[~success, 0] - 0.5, pixels[~success, 1] - 0.5, s=10, c="red", marker="x", linewidths=0.8
                )
            ax.set_xticks([])
            ax.set_yticks([])
            if c >= 2:
                stats = panel.statistics[sources[c - 2]]
                label += f"\nsucc/object {stats.success_to_object_ratio:.2f}"
            ax.set_title(label if r == 0 or c >= 2 else "", fontsize=7)
        axes[r, 0].set_ylabel(f"{panel.object}\n{panel.variant}", fontsize=8)
    fig.suptitle("Input, visual features and Grasping Features (green: successful trials, red: failed)", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
