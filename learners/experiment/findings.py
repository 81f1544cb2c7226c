"""What a reproduction run found, derived from its results (:mod:`learners.experiment.run`): the issue's figures to
reach (each measured, with its threshold and whether it is met), the paper's qualitative findings of section 5.2
checked on the run, and where the run's setup deviates from the paper's. :func:`add_findings` stores all three in
the results, which :mod:`learners.experiment.report` renders.
"""

from __future__ import annotations

import math
from typing import Any, Mapping

import learners.evaluation.closed_loop as ev
def add_findings(results: dict[str, Any]) -> dict[str, Any]:
    """Set ``results["targets"]``, ``["paper_observations"]`` and ``["deviations"]`` from the rest; returns
    ``results``."""
    results["targets"] = targets(results)
    results["paper_observations"] = paper_observations(results)
    results["deviations"] = deviations(results["config"])
    return results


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
    out += _issue10_targets(results)
    out += _issue11_targets(results)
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


#: Issue 10's figures to reach on the run's headline method (a learned policy that beats the analytic grasp).
FIRST_TRY_MEAN = 0.90          # mean success@1 over the built-in objects
FIRST_TRY_MARGIN = 0.05        # ... and on all but one object success@1 at most this far below the analytic grasp's
EVERY_OBJECT_AT_K = 0.95       # success@k on every built-in object (free gripper and UR-10 arm)
GENERATED_FIRST_TRY = 0.85     # zero-shot mean success@1 on the generated objects (and above the analytic grasp's)
TRIAL_BUDGET = 1000            # quasi-random trials per built-in object
WALL_BUDGET_S = 1800.0         # the run after collection, on 2 cores


def _issue10_targets(results: Mapping[str, Any]) -> list[dict[str, Any]]:
    """Issue 10's figures on ``config.headline`` (default strategy B), each: target, value, threshold, met."""
    config = results["config"]
    k = config["evaluation"]["proposals"]
    label = config.get("headline", "strategy_B")
    methods = results["methods"]
    if label not in methods:
        return []
    out: list[dict[str, Any]] = []

    def add(what: str, value: float, threshold: str, met: bool, detail: str = "", of_run: bool = False) -> None:
        where = "the run" if of_run else label
        out.append({"target": f"{where}: {what} (issue 10)", "value": value, "threshold": threshold, "met": met,
                    "detail": detail})

    table = methods[label]
    names = ev.table_objects(table)
    mean1 = ev.mean_success_at(table, 1, names)
    add("mean success@1", mean1, f">= {FIRST_TRY_MEAN}", mean1 >= FIRST_TRY_MEAN)
    if "analytic" in methods:
        analytic = methods["analytic"]
        behind = [n for n in names if table[n]["success_at"][0] < analytic[n]["success_at"][0] - FIRST_TRY_MARGIN - 1e-9]
        add(f"objects with success@1 at most {FIRST_TRY_MARGIN} below the analytic grasp's", len(names) - len(behind),
            f">= {len(names) - 1} of {len(names)}", len(behind) <= 1,
            "behind: " + (", ".join(f"{n} {table[n]['success_at'][0]:.2f} vs {analytic[n]['success_at'][0]:.2f}"
                                    for n in behind) or "none"))
    tables = {"free gripper": table}
    arm = results.get("arm_check", {}).get("methods", {}).get(label)
    if arm:
        tables["UR-10 arm check"] = arm["table"]
    for where, t in tables.items():
        worst = min(ev.table_objects(t), key=lambda n: t[n]["success_at"][k - 1])
        add(f"success@{k} on every object, {where}", t[worst]["success_at"][k - 1], f">= {EVERY_OBJECT_AT_K}",
            t[worst]["success_at"][k - 1] >= EVERY_OBJECT_AT_K, f"lowest: {worst}")
    generated = results.get("generated", {}).get("methods", {})
    if label in generated:
        g1 = ev.mean_success_at(generated[label], 1)
        add(f"generated objects, zero-shot mean success@1", g1, f">= {GENERATED_FIRST_TRY}", g1 >= GENERATED_FIRST_TRY,
            f"{len(ev.table_objects(generated[label]))} objects of {results['generated']['family']}")
        if "analytic" in generated:
            a1 = ev.mean_success_at(generated["analytic"], 1)
            add("generated objects, zero-shot mean success@1 above the analytic grasp's", g1 - a1, "> 0", g1 > a1,
                f"network {g1:.3f}, analytic {a1:.3f}")
    trials = config.get("data", {}).get("trials_per_object")
    if trials is not None:
        add("trials per built-in object", trials, f"<= {TRIAL_BUDGET}", trials <= TRIAL_BUDGET, of_run=True)
    timings = results.get("timings", {})
    if "data" in timings and "wall_time_s" in results:
        after = results["wall_time_s"] - timings["data"]
        add("wall time after collection (s)", after, f"<= {WALL_BUDGET_S:.0f} on 2 cores", after <= WALL_BUDGET_S,
            "load average at start " + ", ".join(f"{v:.1f}" for v in results["machine"]["start"].get("load_average", [])),
            of_run=True)
    return out


#: Issue 11's figures to reach on ``clutter.headline`` (100 rounds of 5 objects): GSR and DR per layout.
CLEARING_TARGETS = {"packed": {"gsr": 0.90, "dr": 0.88}, "pile": {"gsr": 0.75, "dr": 0.60}}


def _issue11_targets(results: Mapping[str, Any]) -> list[dict[str, Any]]:
    """Issue 11's figures on the clearing benchmark's headline network (on the built-in objects): GSR and DR per
    layout, its GSR above the analytic grasp's, and its single-object figures not below the run's headline's."""
    config = results["config"]
    label = config.get("clutter", {}).get("headline")
    clutter = results.get("clutter", {}).get("families", {}).get("built-in")
    if not label or not clutter or label not in clutter["methods"]:
        return []
    out: list[dict[str, Any]] = []

    def add(what: str, value: float, threshold: str, met: bool, detail: str = "") -> None:
        out.append({"target": f"{label}: {what} (issue 11)", "value": value, "threshold": threshold, "met": met,
                    "detail": detail})

    rounds = results["clutter"]["rounds"]
    for layout, run in clutter["methods"][label].items():
        scores = run["scores"]
        for rate, minimum in CLEARING_TARGETS.get(layout, {}).items():
            low, high = scores[f"{rate}_ci95"] or (math.nan, math.nan)
            add(f"{layout} {rate.upper()}", scores[rate], f">= {minimum}", scores[rate] >= minimum,
                f"{rounds} rounds, 95% CI [{low:.3f}, {high:.3f}]")
        analytic = clutter["methods"].get("analytic", {}).get(layout)
        if analytic:
            a = analytic["scores"]["gsr"]
            add(f"{layout} GSR above the analytic grasp's", scores["gsr"] - a, "> 0", scores["gsr"] > a,
                f"network {scores['gsr']:.3f}, analytic {a:.3f}")
    methods, k = results["methods"], config["evaluation"]["proposals"]
    reference = config.get("headline", "strategy_B")
    if label != reference and label in methods and reference in methods:
        for at in (1, k):
            mine, theirs = ev.mean_success_at(methods[label], at), ev.mean_success_at(methods[reference], at)
            add(f"single-object mean success@{at} not below {reference}'s", mine - theirs, ">= 0", mine >= theirs,
                f"{label} {mine:.3f}, {reference} {theirs:.3f}")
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


def _learner_deviations(config: Mapping[str, Any]) -> list[str]:
    """The learner's and the ranking's departures from the paper's network and top-k (the ``best`` preset's),
    each with the validation figure that chose it (``config.justification``, by setting key)."""
    model, train, evaluation = config.get("model", {}), config.get("train", {}), config.get("evaluation", {})
    why = config.get("justification", {})
    found: list[tuple[str, str]] = []
    if model.get("head", "fcc") == "conv":
        found.append(("model.head", "a fully convolutional head (the same weights score every cell) instead of the "
                      "paper's fully connected cascade over the flattened Grasping Features"))
    if model.get("angle_bins", 0):
        found.append(("model.angle_bins", f"one confidence per (cell, angle bin), {model['angle_bins']} bins, instead "
                      "of one angle and one confidence per cell (Pinto and Gupta, 2016)"))
    if model.get("angle_harmonics", 0):
        found.append(("model.angle_harmonics", f"each cell's confidence over the angle a Fourier series in 2 theta "
                      f"of order {model['angle_harmonics']}, read at the bins' centres"))
    if train.get("confidence_loss", "squared") != "squared":
        found.append(("train.confidence_loss", f"the confidence's loss is {train['confidence_loss']} (binary cross-"
                      "entropy on the logit) instead of the squared error of eq. (1)"))
    if evaluation.get("test_time_symmetries"):
        found.append(("evaluation.test_time_symmetries", "the network's outputs are averaged over the 8 symmetries "
                      "of the image at test time"))
    if evaluation.get("min_distance_px"):
        angle = evaluation.get("min_angle_deg")
        found.append(("evaluation.min_distance_px", f"the top-k are distinct grasps: a proposal within "
                      f"{evaluation['min_distance_px']:g} px of a better one"
                      + (f" and turned by less than {angle:g} degrees from it" if angle is not None else "")
                      + " is skipped (the paper ranks cells by confidence alone)"))
    return [text + (f"; chosen on validation: {why[key]}" if key in why else "") for key, text in found]


def deviations(config: Mapping[str, Any]) -> list[str]:
    """Where this run's setup differs from the paper's (section 5), read from the run's configuration."""
    out = _learner_deviations(config)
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
    if config.get("model", {}).get("theta_encoding", "cos_sin") == "cos_sin" and not config.get("model", {}).get(
            "angle_bins", 0):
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

