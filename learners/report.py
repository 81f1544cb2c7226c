"""Tables, figures and the markdown report of a reproduction run (:mod:`learners.experiment`).

Everything here is computed from the run's ``results`` dict (written as ``results.json``) and, for the
feature pictures, from ``features.npz``; :func:`write_report` can therefore rebuild a report from a finished
run directory (:func:`rebuild_report`). Figures (matplotlib, Agg backend):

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
from typing import TYPE_CHECKING, Any, Mapping

import numpy as np

from learners import evaluate as ev

if TYPE_CHECKING:
    from learners.experiment import _Context

METHOD_LABELS = {
    "strategy_B": "Strategy B (simple first, EWC)", "strategy_A": "Strategy A (complex first, EWC)",
    "naive_B": "Naive fine-tuning B (lambda 0)", "naive_A": "Naive fine-tuning A (lambda 0)",
    "joint": "Joint training (all objects)", "quasi_random": "Quasi-random policy", "analytic": "Analytic (principal axis)",
}
RANK_COLOURS = ("#1b5e20", "#43a047", "#a5d6a7", "#e8f5e9")
SOURCE_LABELS = {"grasping": "Grasping Features", "visual": "Visual features", "random": "Random features"}


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


# ----------------------------------------------------------------------------------------------------
# Figures


def plot_success_histogram(table: Mapping[str, Any], title: str, path: Path) -> Path:
    """Stacked bars per object: success@1, then what ranks 2, 3, 4 add, with the Wilson interval of success@k_max."""
    plt = _plt()
    names = ev.table_objects(table)
    k = len(table[names[0]]["success_at"])
    fig, ax = plt.subplots(figsize=(max(6.0, 0.7 * len(names) + 2), 3.6))
    bottom = np.zeros(len(names))
    for rank in range(k):
        values = np.array([table[n]["success_at"][rank] for n in names])
        ax.bar(names, values - bottom, bottom=bottom, color=RANK_COLOURS[rank % 4], edgecolor="black", linewidth=0.4,
               label=f"success with {rank + 1} proposal{'s' if rank else ''}")
        bottom = values
    lo = np.array([table[n]["ci95"][-1][0] for n in names])
    hi = np.array([table[n]["ci95"][-1][1] for n in names])
    ax.errorbar(np.arange(len(names)), bottom, yerr=[bottom - lo, hi - bottom], fmt="none", ecolor="black", capsize=3,
                linewidth=0.8)
    ax.set_ylim(0, 1.05)
    ax.set_ylabel("success rate")
    ax.set_title(f"{title}\nN = {table[names[0]]['n']} scenes per object; bars: 95% Wilson CI of success@{k}",
                 fontsize=9)
    ax.tick_params(axis="x", rotation=35, labelsize=8)
    ax.legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def plot_grouped(tables: Mapping[str, Mapping[str, Any]], k: int, title: str, path: Path,
                 objects: list[str] | None = None) -> Path:
    """Grouped bars of success@k per object (in ``objects`` order, default: first appearance), one bar per
    method, with Wilson intervals."""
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
        ax.bar(xs, values, width=width, label=METHOD_LABELS.get(method, method), edgecolor="black", linewidth=0.3)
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


def plot_matrix(entry: Mapping[str, Any], k: int, title: str, path: Path) -> Path:
    """Heatmap of R[i][j] = success@k on object j after task i (blank: not evaluated)."""
    plt = _plt()
    matrix = np.array(entry["matrix"][str(k)], dtype=np.float64)
    fig, ax = plt.subplots(figsize=(0.65 * matrix.shape[1] + 2.5, 0.45 * matrix.shape[0] + 1.8))
    image = ax.imshow(np.ma.masked_invalid(matrix), vmin=0, vmax=1, cmap="viridis")
    for i in range(matrix.shape[0]):
        for j in range(matrix.shape[1]):
            if np.isfinite(matrix[i, j]):
                ax.text(j, i, f"{matrix[i, j]:.2f}", ha="center", va="center", fontsize=7,
                        color="white" if matrix[i, j] < 0.6 else "black")
    ax.set_xticks(range(matrix.shape[1]), entry["objects"], rotation=45, ha="right", fontsize=8)
    ax.set_yticks(range(matrix.shape[0]), [f"after {t}" for t in entry["tasks"]], fontsize=8)
    ax.set_title(title, fontsize=9)
    fig.colorbar(image, ax=ax, fraction=0.03)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def plot_learning_curves(feature_sources: Mapping[str, Any], k: int, path: Path) -> Path:
    """Mean success@k on the new objects against trials per new object, one line per feature source, with
    the mean of the per-object Wilson bounds as a band."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(5.5, 3.6))
    for source, curve in feature_sources["curves"].items():
        xs = [c["trials_per_object"] for c in curve]
        ys = [c["mean_success_at"][k - 1] for c in curve]
        lo = [np.mean([row["ci95"][k - 1][0] for row in c["per_object"].values()]) for c in curve]
        hi = [np.mean([row["ci95"][k - 1][1] for row in c["per_object"].values()]) for c in curve]
        line, = ax.plot(xs, ys, marker="o", label=SOURCE_LABELS.get(source, source))
        ax.fill_between(xs, lo, hi, color=line.get_color(), alpha=0.15)
    ax.set_xscale("log")
    ax.set_xlabel("trials per new object (FCC training)")
    ax.set_ylabel(f"mean success@{k} on new objects")
    ax.set_ylim(0, 1.05)
    ax.set_title("Frozen CNN features, FCC trained on\n" + ", ".join(feature_sources["new_objects"]), fontsize=8)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


# ----------------------------------------------------------------------------------------------------
# Feature pictures (Figs. 3 and 4)


def feature_map(backbone: Any, rgb: np.ndarray, depth: np.ndarray, depth_scale: float) -> np.ndarray:
    """The backbone's activations averaged over channels, upsampled bilinearly to the image (H, W) and scaled
    to [0, 1] over the image."""
    import torch
    from torch.nn import functional as F

    from learners.model import preprocess_rgbd

    was_training = backbone.training
    backbone.eval()
    try:
        with torch.no_grad():
            features = backbone(preprocess_rgbd(rgb, depth, depth_scale))
    finally:
        backbone.train(was_training)
    activation = F.interpolate(features.mean(dim=1, keepdim=True), size=depth.shape, mode="bilinear",
                               align_corners=False)[0, 0].numpy().astype(np.float64)
    span = activation.max() - activation.min()
    return (activation - activation.min()) / span if span > 0 else np.zeros_like(activation)


def peak_statistics(activation: np.ndarray, mask: np.ndarray, pixels: np.ndarray, success: np.ndarray) -> dict:
    """How the activation relates to the object and to the grasp trials: its mean over the object, at the
    successful and at the failed trial pixels, the ratio success / object, and the distance (px) from the
    activation's maximum to the nearest successful trial."""
    height, width = activation.shape
    cols = np.minimum(np.floor(pixels[:, 0]).astype(int), width - 1)
    rows = np.minimum(np.floor(pixels[:, 1]).astype(int), height - 1)
    at = activation[rows, cols]
    on_object = float(activation[mask > 0].mean()) if mask.any() else math.nan
    peak_row, peak_col = np.unravel_index(int(np.argmax(activation)), activation.shape)
    good = pixels[success]
    distance = (float(np.min(np.hypot(good[:, 0] - (peak_col + 0.5), good[:, 1] - (peak_row + 0.5))))
                if len(good) else math.nan)
    return {"mean_on_object": on_object, "mean_at_successes": float(at[success].mean()) if success.any() else math.nan,
            "mean_at_failures": float(at[~success].mean()) if (~success).any() else math.nan,
            "success_to_object_ratio": (float(at[success].mean()) / on_object if success.any() and on_object > 0
                                        else math.nan),
            "peak_on_object": bool(mask[peak_row, peak_col] > 0), "peak_to_nearest_success_px": distance}


def compute_pictures(ctx: "_Context", backbones: Mapping[str, Any], run_dir: Path) -> dict[str, Any]:
    """For each picture object: its stored scene with the most successful trials, rendered clean and with depth
    noise; the feature maps of every backbone; saved to ``features.npz``; returns their statistics."""
    from grasp_env.store import GraspDataset

    config = ctx.config
    arrays: dict[str, np.ndarray] = {}
    panels = []
    model_cfg = config.model_config
    with GraspDataset(ctx.store) as dataset:
        trials = dataset.trials()
        for name in config.pictures.objects:
            rows = dataset.scenes_of_object(name)
            if len(rows) == 0:
                raise ValueError(f"pictures.objects: {name!r} has no scenes in {ctx.store}")
            counts = [int(trials.success[trials.scene_index == r].sum()) for r in rows]
            row = int(rows[int(np.argmax(counts))])
            record = dataset.scene(row)
            scene_trials = dataset.trials_for_scene(row)
            env = ev.make_env({"robot": config.evaluation.robot, "image_size": config.data.image_size,
                               "objects": [name], "depth_noise": config.pictures.depth_noise})
            try:
                env.reset(seed=config.evaluation.seed)  # seeds the noise
                observation, info = env.reset(options={"scene": record.scene})
            finally:
                env.close()
            for variant, rgb, depth in (("clean", record.rgb, record.depth),
                                        ("noisy", observation[..., :3], info["depth"])):
                key = f"{name}_{variant}"
                arrays[f"{key}_rgb"], arrays[f"{key}_depth"] = rgb, depth
                arrays[f"{key}_mask"] = record.mask
                arrays[f"{key}_pixels"] = scene_trials.pixel.astype(np.float64)
                arrays[f"{key}_success"] = scene_trials.success.astype(bool)
                stats = {}
                for source, backbone in backbones.items():
                    activation = feature_map(backbone, rgb, depth, model_cfg.depth_scale)
                    arrays[f"{key}_{source}"] = activation
                    stats[source] = peak_statistics(activation, record.mask, arrays[f"{key}_pixels"],
                                                    arrays[f"{key}_success"])
                panels.append({"key": key, "object": name, "variant": variant, "scene_row": row,
                               "trials": len(scene_trials), "successes": int(scene_trials.success.sum()),
                               "depth_noise": config.pictures.depth_noise if variant == "noisy" else 0.0,
                               "statistics": stats})
    np.savez_compressed(run_dir / "features.npz", **arrays)
    return {"file": "features.npz", "sources": list(backbones), "panels": panels}


def plot_feature_pictures(pictures: Mapping[str, Any], arrays: Mapping[str, np.ndarray], path: Path) -> Path:
    """Rows: each object clean and noisy; columns: RGB, depth, then each source's activations, trials on top."""
    plt = _plt()
    sources = [s for s in ("visual", "grasping", "random") if s in pictures["sources"]]
    panels = pictures["panels"]
    columns = 2 + len(sources)
    fig, axes = plt.subplots(len(panels), columns, figsize=(2.3 * columns, 2.3 * len(panels)), squeeze=False)
    for r, panel in enumerate(panels):
        key = panel["key"]
        pixels, success = arrays[f"{key}_pixels"], arrays[f"{key}_success"]
        depth = arrays[f"{key}_depth"]
        images = [(arrays[f"{key}_rgb"], None, "RGB"), (depth, "gray_r", f"depth ({panel['variant']})")]
        images += [(arrays[f"{key}_{s}"], "inferno", SOURCE_LABELS[s]) for s in sources]
        for c, (image, cmap, label) in enumerate(images):
            ax = axes[r, c]
            ax.imshow(image, cmap=cmap, vmin=np.percentile(depth, 1) if c == 1 else None,
                      vmax=np.percentile(depth, 99) if c == 1 else None, interpolation="nearest")
            if c != 1:
                ax.scatter(pixels[success, 0] - 0.5, pixels[success, 1] - 0.5, s=14, c="lime", marker="o",
                           edgecolors="black", linewidths=0.4)
                ax.scatter(pixels[~success, 0] - 0.5, pixels[~success, 1] - 0.5, s=10, c="red", marker="x",
                           linewidths=0.8)
            ax.set_xticks([])
            ax.set_yticks([])
            if c >= 2:
                stats = panel["statistics"][sources[c - 2]]
                label += f"\nsucc/object {stats['success_to_object_ratio']:.2f}"
            ax.set_title(label if r == 0 or c >= 2 else "", fontsize=7)
        axes[r, 0].set_ylabel(f"{panel['object']}\n{panel['variant']}", fontsize=8)
    fig.suptitle("Input, visual features and Grasping Features (green: successful trials, red: failed)", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


# ----------------------------------------------------------------------------------------------------
# Targets, comparisons and the markdown


def _fmt(value: Any, digits: int = 3) -> str:
    if isinstance(value, (float, np.floating)):
        return "n/a" if not math.isfinite(value) else f"{value:.{digits}f}"
    return str(value)


def targets(results: Mapping[str, Any]) -> list[dict[str, Any]]:
    """The issue's figures to reach, measured on this run (each: what, value, threshold, met)."""
    k = results["config"]["evaluation"]["proposals"]
    methods, continual = results["methods"], results.get("continual", {})
    out = []

    def add(what: str, value: float, threshold: str, met: bool | None, detail: str = "") -> None:
        out.append({"target": what, "value": value, "threshold": threshold, "met": met, "detail": detail})

    def success_targets(table: Mapping[str, Any], suffix: str = "") -> None:
        names = ev.table_objects(table)
        worst = min(names, key=lambda n: table[n]["success_at"][k - 1])
        add(f"strategy B success@{k} on every object{suffix}", table[worst]["success_at"][k - 1], ">= 0.9",
            all(table[n]["success_at"][k - 1] >= 0.9 for n in names), f"lowest: {worst}")
        mean1 = ev.mean_success_at(table, 1, names)
        add(f"strategy B mean success@1{suffix}", mean1, ">= 0.75", mean1 >= 0.75)

    if "strategy_B" in methods:
        success_targets(methods["strategy_B"])
        forgetting = continual["strategy_B"]["metrics"][str(k)]["forgetting"]
        if forgetting:
            worst_f = max(forgetting, key=forgetting.get)
            add(f"strategy B forgetting (success@{k}) on every object", forgetting[worst_f], "<= 0.1",
                all(v <= 0.1 for v in forgetting.values()), f"highest: {worst_f}")
    arm = results.get("arm_check", {}).get("methods", {}).get("strategy_B")
    if arm:
        success_targets(arm["table"], ", UR-10 arm check")
    if "strategy_A" in methods and "strategy_B" in methods:
        a, b = ev.mean_success_at(methods["strategy_A"], k), ev.mean_success_at(methods["strategy_B"], k)
        add(f"strategy B mean success@{k} >= strategy A's", b - a, "B - A >= 0", b >= a, f"B {b:.3f}, A {a:.3f}")
    for s in ("A", "B"):
        if f"naive_{s}" in continual and f"strategy_{s}" in continual:
            e = continual[f"strategy_{s}"]["metrics"][str(k)]["average_forgetting"]
            n = continual[f"naive_{s}"]["metrics"][str(k)]["average_forgetting"]
            la_e = continual[f"strategy_{s}"]["metrics"][str(k)].get("learning_accuracy", math.nan)
            la_n = continual[f"naive_{s}"]["metrics"][str(k)].get("learning_accuracy", math.nan)
            add(f"strategy {s}: EWC average forgetting below naive fine-tuning's", e - n, "EWC - naive < 0", e < n,
                f"EWC {e:.3f}, naive {n:.3f}; learning accuracy EWC {la_e:.3f}, naive {la_n:.3f}")
    curves = results.get("feature_sources", {}).get("curves", {})
    if "grasping" in curves:
        top = curves["grasping"][-1]
        gf = top["mean_success_at"][k - 1]
        for other in ("visual", "random"):
            if other in curves:
                o = curves[other][-1]["mean_success_at"][k - 1]
                add(f"Grasping Features beat {other} features at {top['trials_per_object']} trials per new object",
                    gf - o, "GF - other > 0", gf > o, f"GF {gf:.3f}, {other} {o:.3f}")
    return out


def paper_observations(results: Mapping[str, Any]) -> list[dict[str, Any]]:
    """The paper's qualitative findings of section 5.2 checked on this run (each: claim, measured, agrees)."""
    k = results["config"]["evaluation"]["proposals"]
    methods = results["methods"]
    out = []
    if "strategy_A" in methods:
        a = methods["strategy_A"]
        simple = [n for n in ev.table_objects(a) if n in results["config"].get("simple_objects", [])]
        watched = [n for n in ("bar", "cylinder") if n in simple]
        if watched and len(simple) > len(watched):
            mean_simple = ev.mean_success_at(a, k, simple)
            values = {n: a[n]["success_at"][k - 1] for n in watched}
            out.append({"claim": "strategy A degrades on the bar and the cylinder (below its other simple objects)",
                        "measured": ", ".join(f"{n} {v:.2f}" for n, v in values.items())
                        + f"; mean over A's simple objects {mean_simple:.2f}",
                        "agrees": all(v < mean_simple for v in values.values())})
            if "strategy_B" in methods:
                b = methods["strategy_B"]
                out.append({"claim": "strategy B reduces that degradation (bar, cylinder at least as good as in A)",
                            "measured": ", ".join(f"{n} B {b[n]['success_at'][k - 1]:.2f} vs A {values[n]:.2f}"
                                                  for n in watched),
                            "agrees": all(b[n]["success_at"][k - 1] >= values[n] for n in watched)})
    return out


def deviations(config: Mapping[str, Any]) -> list[str]:
    """Where this run's setup differs from the paper's (section 5), read from the run's configuration."""
    out = []
    augmentation = {True: "rotations", False: "none", None: "none"}.get(config.get("augment"), config.get("augment"))
    if augmentation == "rotations":
        out.append("training images are augmented by random quarter-turn rotations (the paper does not augment)")
    elif augmentation == "dihedral":
        out.append("training images are augmented by random quarter-turn rotations and left-right mirroring "
                   "(the paper does not augment)")
    train = config.get("train", {})
    weights = {name: train.get(f"lambda_{name}", 1.0) for name in ("position", "orientation", "confidence")}
    if any(w != 1.0 for w in weights.values()):
        out.append("eq. (1) weights " + ", ".join(f"lambda_{n} = {w:g}" for n, w in weights.items())
                   + " (the paper gives no values)")
    if config.get("model", {}).get("theta_encoding", "cos_sin") == "cos_sin":
        out.append("the FCC predicts (cos 2theta, sin 2theta) instead of regressing theta directly (eq. 1)")
    out.append(f"online EWC lambda_reg = {config.get('ewc', {}).get('lambda_reg')} (the paper gives no value)")
    if config.get("evaluation", {}).get("robot") == "gripper" or config.get("data", {}).get("robot") == "gripper":
        arm = config.get("evaluation", {}).get("arm_check") or []
        out.append("grasps are executed by the free-floating gripper (robot='gripper', the same gripper, camera and "
                   "reachability as the UR-10 arm) in pybullet, not by the UR-10 in Gazebo"
                   + (f"; the final networks of {', '.join(arm)} are also run by the UR-10 arm (see its section)"
                      if arm else ""))
    out.append("the quasi-random policy's box comes from a depth/colour segmentation, not selective search")
    out.append("one object per scene: the paper's Fig. 3 shows a set of real objects; here every picture has one")
    out.append(f"images are {config.get('data', {}).get('image_size')} x {config.get('data', {}).get('image_size')} "
               "pixels (the paper does not state its size)")
    return out


def arm_check_markdown(results: Mapping[str, Any]) -> list[str]:
    """The section comparing the final networks executed by the evaluation's robot and by the UR-10 arm."""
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


def score_table_markdown(table: Mapping[str, Any], k: int) -> list[str]:
    lines = [f"| object | N | trials | " + " | ".join(f"s@{i}" for i in range(1, k + 1))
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


def build_markdown(results: Mapping[str, Any], figures: Mapping[str, str]) -> str:
    """The report's markdown, from the results and the figure file names."""
    config = results["config"]
    k = config["evaluation"]["proposals"]
    methods = results["methods"]
    md = [f"# Reproduction report: {results['name']}", ""]
    md += [f"Preset `{results.get('preset')}`, started {results['started']} UTC, wall time "
           f"**{results['wall_time_s']:.0f} s** ({results['wall_time_s'] / 60:.1f} min) on "
           f"{results['machine']['start'].get('cpus_available', results['machine']['start']['cpu_count'])} CPUs "
           f"(load average at start {', '.join(f'{v:.1f}' for v in results['machine']['start'].get('load_average', []))}, "
           f"at end {', '.join(f'{v:.1f}' for v in results['machine']['end'].get('load_average', []))}; a load above "
           "the CPU count means other processes shared the machine and inflated the timings).", "",
           f"Command: `{' '.join(results.get('command') or [])}`. Every number below is computed by the run "
           "(`results.json` holds them all, with every scene's outcome).", ""]

    md += ["## Headline", "",
           f"Closed-loop evaluation on {config['evaluation']['scenes_per_object']} held-out scenes per object "
           f"(robot `{config['evaluation']['robot']}`): the top-{k} proposals are tried in turn on the identical "
           f"restored scene; success@k = at least one of the first k succeeded. Mean over objects:", "",
           "| method | " + " | ".join(f"mean s@{i}" for i in range(1, k + 1)) + " | lowest object s@%d |" % k,
           "|---" * (k + 2) + "|"]
    for method, table in methods.items():
        names = ev.table_objects(table)
        worst = min(names, key=lambda n: table[n]["success_at"][k - 1])
        md.append(f"| {METHOD_LABELS.get(method, method)} | "
                  + " | ".join(_fmt(ev.mean_success_at(table, i, names)) for i in range(1, k + 1))
                  + f" | {worst} {table[worst]['success_at'][k - 1]:.2f} |")
    md += [""]
    for name in ("fig8_strategy_A", "fig8_strategy_B", "fig8_comparison"):
        if name in figures:
            md += [f"![{name}]({figures[name]})", ""]

    md += ["## Figures to reach (issue 5) and agreement with the paper", "",
           "| target | measured | threshold | met | detail |", "|---|---|---|---|---|"]
    for t in results["targets"]:
        md.append(f"| {t['target']} | {_fmt(t['value'])} | {t['threshold']} | "
                  f"{'yes' if t['met'] else 'no'} | {t['detail']} |")
    observations = paper_observations(results)
    if observations:
        md += ["", "| the paper's finding (section 5.2) | measured here | agrees |", "|---|---|---|"]
        md += [f"| {o['claim']} | {o['measured']} | {'yes' if o['agrees'] else 'no'} |" for o in observations]
    md += ["", "Deviations of this setup from the paper's:", ""] + [f"- {d}" for d in deviations(config)]
    md += ["", "A target that is not met is a disagreement with the paper (or a property of this simulator and its "
           "data sizes); it is reported as measured, never tuned away.", ""]

    md += ["## Per-object results", ""]
    for method, table in methods.items():
        md += [f"### {METHOD_LABELS.get(method, method)}", ""]
        if "_policy" in table:
            md += [f"Policy: `{json.dumps(table['_policy'])}`.", ""]
        md += score_table_markdown(table, k) + [""]
    if "methods_success4" in figures:
        md += [f"![methods]({figures['methods_success4']})", ""]
    md += arm_check_markdown(results)

    continual = results.get("continual", {})
    if continual:
        md += ["## Continual learning", "",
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

    fs = results.get("feature_sources")
    if fs:
        md += ["## Feature sources (the paper's central claim)", "",
               f"Each CNN is frozen and a fresh FCC (same initialisation) is trained for grasping the new objects "
               f"({', '.join(fs['new_objects'])}) for {fs['epochs']} epochs with the first scenes of each object in the "
               f"store; evaluated closed loop on their held-out scenes. Sources: Grasping Features = strategy B's "
               f"baseline CNN (trained for grasping {', '.join(fs['pretraining_objects'])}); visual features = the same "
               "CNN trained for object classification + segmentation (simulator labels) on the same renders; random = "
               "the CNN at its initialisation.", ""]
        sizes = fs["trials_per_object"]
        md += ["| source | " + " | ".join(f"{n} trials/object" for n in sizes) + " |", "|---" * (len(sizes) + 1) + "|"]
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

    pictures = results.get("pictures")
    if pictures:
        md += ["## Feature pictures (Figs. 3 and 4)", "",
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

    md += ["## Data", ""]
    data = results["data"]
    summary = data["summary"]
    md += [f"Store `{data['path']}`: {summary['scenes']} scenes, {summary['trials']} trials, quasi-random success ratio "
           f"{summary['success_ratio']:.3f}. Collection seeds: {data['collection_seeds']}.", "",
           "| object | scenes | trials | successes | success ratio |", "|---|---|---|---|---|"]
    for name, row in summary["objects"].items():
        md.append(f"| {name} | {row['scenes']} | {row['trials']} | {row['successes']} | {row['success_ratio']:.3f} |")
    held = results["heldout"]
    d = held["disjoint_from_training"]
    md += ["", f"Held-out scenes: {held['scenes_per_object']} per object, reset seeds {held['seed_rule']}; checked "
           f"against the {d['training_scenes']} stored training scenes: {d['shared_seeds']} shared seeds, "
           f"{d['shared_poses']} shared object poses.", ""]

    md += ["## Training", "", "| run | task | mode | scenes (train/val) | trials | epochs | val AUC | val accuracy | s |",
           "|---|---|---|---|---|---|---|---|---|"]
    for run, history in results.get("training", {}).items():
        for h in history:
            final = h.get("final", {})
            md.append(f"| {run} | {h['task']} | {h['mode']} | {h['train_scenes']}/{h['val_scenes']} | {h['train_trials']} "
                      f"| {h['epochs']} | {_fmt(final.get('val_auc', math.nan))} | {_fmt(final.get('val_accuracy', math.nan))} "
                      f"| {h['seconds']:.1f} |")
    md += ["", "## Configuration, seeds, versions, timings", "", "```yaml"]
    import yaml

    md += [yaml.safe_dump(config, sort_keys=False).rstrip(), "```", "",
           "| stage | seconds |", "|---|---|"]
    md += [f"| {stage} | {seconds:.1f} |" for stage, seconds in results["timings"].items()]
    md += [f"| **total** | {results['wall_time_s']:.1f} |", "",
           f"Grasp trials executed by the evaluation: {results['trials_executed_in_evaluation']}.", "",
           "| package | version |", "|---|---|"]
    md += [f"| {k_} | {v} |" for k_, v in results["versions"].items()]
    md += ["", f"Machine: `{json.dumps(results['machine'])}`", ""]
    return "\n".join(md)


def make_figures(results: Mapping[str, Any], run_dir: Path) -> dict[str, str]:
    """Every figure of the report; returns name -> file name (relative to ``run_dir``)."""
    k = results["config"]["evaluation"]["proposals"]
    methods = results["methods"]
    order = [*results["config"].get("simple_objects", []), *results["config"].get("complex_objects", [])] or None
    figures: dict[str, str] = {}

    def save(name: str, function: Any, *args: Any) -> None:
        function(*args, run_dir / f"{name}.png")
        figures[name] = f"{name}.png"

    for s in ("A", "B"):
        if f"strategy_{s}" in methods:
            save(f"fig8_strategy_{s}", plot_success_histogram, methods[f"strategy_{s}"], METHOD_LABELS[f"strategy_{s}"])
    if "strategy_A" in methods and "strategy_B" in methods:
        save("fig8_comparison", lambda *a: plot_grouped(*a, objects=order),
             {m: methods[m] for m in ("strategy_A", "strategy_B")}, k, f"Strategy A vs B, success@{k}")
    save("methods_success4", lambda *a: plot_grouped(*a, objects=order), dict(methods), k, f"All methods, success@{k}")
    for label, entry in results.get("continual", {}).items():
        save(f"matrix_{label}", plot_matrix, entry, k, f"{METHOD_LABELS.get(label, label)}: R[i][j] = success@{k}")
    if results.get("feature_sources", {}).get("curves"):
        save("learning_curves", plot_learning_curves, results["feature_sources"], k)
    if results.get("pictures"):
        with np.load(run_dir / results["pictures"]["file"]) as arrays:
            save("feature_pictures", plot_feature_pictures, results["pictures"], dict(arrays))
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


def write_report(results: dict[str, Any], run_dir: Path) -> Path:
    """Compute the targets, draw the figures and write ``results.json`` and ``report.md`` into ``run_dir``."""
    run_dir = Path(run_dir)
    results["targets"] = targets(results)
    figures = make_figures(results, run_dir)
    results["figures"] = figures
    with open(run_dir / "results.json", "w") as f:
        json.dump(_json_safe(results), f, indent=1)
    path = run_dir / "report.md"
    path.write_text(build_markdown(results, figures))
    return path


def rebuild_report(run_dir: str | Path) -> Path:
    """Rewrite the figures and ``report.md`` of a finished run from its ``results.json``."""
    run_dir = Path(run_dir)
    with open(run_dir / "results.json") as f:
        results = _from_json(json.load(f))
    results["preset"] = results.get("preset") if not isinstance(results.get("preset"), float) else None
    return write_report(results, run_dir)


def headline(run_dir: str | Path) -> str:
    """A short text summary of a finished run (from its ``results.json``): mean success@k per method, the
    targets and the wall time."""
    run_dir = Path(run_dir)
    with open(run_dir / "results.json") as f:
        results = _from_json(json.load(f))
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
