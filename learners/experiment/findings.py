"""What a run found, derived from its results: the figures to reach (each measured, with its threshold and
whether it is met; each stage's own and the headline method's), the paper's qualitative findings checked on
the run, and where the run's setup deviates from the paper's."""

from __future__ import annotations

import dataclasses

import learners.evaluation.closed_loop as ev
from learners.experiment.config import ExperimentConfig
from learners.experiment.records import Observation, Target
from learners.experiment.results import RunResults
from learners.experiment.stages.clutter import clearing_targets
from learners.experiment.stages.feature_sources import feature_source_targets
from learners.experiment.stages.robustness import robustness_targets
from learners.experiment.stages.strategies import paper_observations as strategy_observations
from learners.experiment.stages.strategies import strategy_targets
from learners.model.data import augmentation_name

#: The headline method's least mean success@1 over the built-in objects.
FIRST_TRY_MEAN = 0.90
#: On all but one object, its success@1 at most this far below the analytic grasp's.
FIRST_TRY_MARGIN = 0.05
#: Its least success@k on every built-in object (free gripper and UR-10 arm).
EVERY_OBJECT_AT_K = 0.95
#: Its least zero-shot mean success@1 on the generated objects (and above the analytic grasp's).
GENERATED_FIRST_TRY = 0.85
#: The most quasi-random trials per built-in object.
TRIAL_BUDGET = 1000
#: The most wall time (s) of the run after collection, on 2 cores.
WALL_BUDGET_S = 1800.0


def add_findings(results: RunResults) -> RunResults:
    """:param results: a run's results.
    :returns: them with their targets, paper observations and deviations derived afresh."""
    return dataclasses.replace(
        results,
        targets=tuple(targets(results)),
        paper_observations=tuple(paper_observations(results)),
        deviations=tuple(deviations(results.config)),
    )


def targets(results: RunResults) -> list[Target]:
    """:param results: a run's results.
    :returns: every figure to reach the run can measure: the strategies' (the paper's), the headline method's,
        the clearing benchmark's, the networks' under domain randomization and the feature sources'."""
    k = results.config.evaluation.proposals
    out = strategy_targets(results.methods, results.arm_check, k, results.config.continual_method)
    out += headline_targets(results)
    if results.clutter is not None:
        out += clearing_targets(results.clutter, results.config, results.methods)
    if results.robustness is not None:
        out += robustness_targets(results.robustness, results.methods, k)
    if results.feature_sources is not None:
        out += feature_source_targets(results.feature_sources, k)
    return out


def headline_targets(results: RunResults) -> list[Target]:
    """The figures of a learned policy that beats the analytic grasp, measured on ``config.headline``: its mean
    success@1, its success@1 per object against the analytic grasp's, its success@k on every object (free
    gripper and UR-10 arm), its zero-shot success on generated objects, and the run's trial and time budgets.

    :param results: a run's results.
    :returns: the targets (none when the headline method was not evaluated)."""
    config = results.config
    k = config.evaluation.proposals
    label = config.headline
    methods = results.methods
    if label not in methods:
        return []
    out: list[Target] = []

    def add(what: str, value: float, threshold: str, met: bool, detail: str = "", of_run: bool = False) -> None:
        out.append(Target(f"{'the run' if of_run else label}: {what}", value, threshold, met, detail))

    table = methods[label].table
    names = ev.table_objects(table)
    mean1 = ev.mean_success_at(table, 1, names)
    add("mean success@1", mean1, f">= {FIRST_TRY_MEAN}", mean1 >= FIRST_TRY_MEAN)
    if "analytic" in methods:
        analytic = methods["analytic"].table
        behind = [
            n for n in names if table[n]["success_at"][0] < analytic[n]["success_at"][0] - FIRST_TRY_MARGIN - 1e-9
        ]
        add(
            f"objects with success@1 at most {FIRST_TRY_MARGIN} below the analytic grasp's",
            len(names) - len(behind),
            f">= {len(names) - 1} of {len(names)}",
            len(behind) <= 1,
            "behind: "
            + (
                ", ".join(f"{n} {table[n]['success_at'][0]:.2f} vs {analytic[n]['success_at'][0]:.2f}" for n in behind)
                or "none"
            ),
        )
    tables = {"free gripper": table}
    arm = results.arm_check.methods.get(label) if results.arm_check else None
    if arm:
        tables["UR-10 arm check"] = arm.table
    for where, t in tables.items():
        worst = min(ev.table_objects(t), key=lambda n: t[n]["success_at"][k - 1])
        add(
            f"success@{k} on every object, {where}",
            t[worst]["success_at"][k - 1],
            f">= {EVERY_OBJECT_AT_K}",
            t[worst]["success_at"][k - 1] >= EVERY_OBJECT_AT_K,
            f"lowest: {worst}",
        )
    generated = results.generated
    if generated is not None and label in generated.methods:
        g1 = ev.mean_success_at(generated.methods[label], 1)
        add(
            "generated objects, zero-shot mean success@1",
            g1,
            f">= {GENERATED_FIRST_TRY}",
            g1 >= GENERATED_FIRST_TRY,
            f"{len(ev.table_objects(generated.methods[label]))} objects of {generated.family}",
        )
        if "analytic" in generated.methods:
            a1 = ev.mean_success_at(generated.methods["analytic"], 1)
            add(
                "generated objects, zero-shot mean success@1 above the analytic grasp's",
                g1 - a1,
                "> 0",
                g1 > a1,
                f"network {g1:.3f}, analytic {a1:.3f}",
            )
    trials = config.data.trials_per_object
    add("trials per built-in object", trials, f"<= {TRIAL_BUDGET}", trials <= TRIAL_BUDGET, of_run=True)
    if "data" in results.timings:
        after = results.wall_time_s - results.timings["data"]
        add(
            "wall time after collection (s)",
            after,
            f"<= {WALL_BUDGET_S:.0f} on 2 cores",
            after <= WALL_BUDGET_S,
            "load average at start " + ", ".join(f"{v:.1f}" for v in results.machine.start.get("load_average", [])),
            of_run=True,
        )
    return out


def paper_observations(results: RunResults) -> list[Observation]:
    """:param results: a run's results.
    :returns: the paper's qualitative findings of section 5.2 checked on the run."""
    return strategy_observations(results.methods, results.config.simple_objects, results.config.evaluation.proposals)


def _learner_deviations(config: ExperimentConfig) -> list[str]:
    """The learner's and the ranking's departures from the paper's network and top-k, each with the validation
    figure that chose it (``config.justification``, by setting key)."""
    model, train, evaluation = config.model_config, config.train_config, config.evaluation
    why = config.justification
    found: list[tuple[str, str]] = []
    if model.head == "conv":
        found.append(
            (
                "model.head",
                "a fully convolutional head (the same weights score every cell) instead of the "
                "paper's fully connected cascade over the flattened Grasping Features",
            )
        )
    if model.angle_bins:
        found.append(
            (
                "model.angle_bins",
                f"one confidence per (cell, angle bin), {model.angle_bins} bins, instead "
                "of one angle and one confidence per cell (Pinto and Gupta, 2016)",
            )
        )
    if model.angle_harmonics:
        found.append(
            (
                "model.angle_harmonics",
                f"each cell's confidence over the angle a Fourier series in 2 theta "
                f"of order {model.angle_harmonics}, read at the bins' centres",
            )
        )
    if train.confidence_loss != "squared":
        found.append(
            (
                "train.confidence_loss",
                f"the confidence's loss is {train.confidence_loss} (binary cross-"
                "entropy on the logit) instead of the squared error of eq. (1)",
            )
        )
    if evaluation.test_time_symmetries:
        found.append(
            (
                "evaluation.test_time_symmetries",
                "the network's outputs are averaged over the 8 symmetries of the image at test time",
            )
        )
    if evaluation.min_distance_px:
        angle = evaluation.min_angle_deg
        found.append(
            (
                "evaluation.min_distance_px",
                f"the top-k are distinct grasps: a proposal within "
                f"{evaluation.min_distance_px:g} px of a better one"
                + (f" and turned by less than {angle:g} degrees from it" if angle is not None else "")
                + " is skipped (the paper ranks cells by confidence alone)",
            )
        )
    if config.continual is not None:
        found.append(
            (
                "continual",
                f"strategies A and B learn each later object with {config.continual_method} instead of the "
                "paper's online EWC",
            )
        )
    return [text + (f"; chosen on validation: {why[key]}" if key in why else "") for key, text in found]


def deviations(config: ExperimentConfig) -> list[str]:
    """:param config: a run's configuration.
    :returns: where the run's setup differs from the paper's (section 5)."""
    out = _learner_deviations(config)
    augmentation = augmentation_name(config.augment)
    if augmentation == "rotations":
        out.append("training images are augmented by random quarter-turn rotations (the paper does not augment)")
    elif augmentation == "dihedral":
        out.append(
            "training images are augmented by random quarter-turn rotations and left-right mirroring "
            "(the paper does not augment)"
        )
    train = config.train_config
    weights = {
        "position": train.lambda_position,
        "orientation": train.lambda_orientation,
        "confidence": train.lambda_confidence,
    }
    if any(w != 1.0 for w in weights.values()):
        out.append(
            "eq. (1) weights "
            + ", ".join(f"lambda_{n} = {w:g}" for n, w in weights.items())
            + " (the paper gives no values)"
        )
    if config.model_config.theta_encoding == "cos_sin" and not config.model_config.angle_bins:
        out.append("the FCC predicts (cos 2theta, sin 2theta) instead of regressing theta directly (eq. 1)")
    if config.continual is None:
        out.append(f"online EWC lambda_reg = {config.ewc.get('lambda_reg')} (the paper gives no value)")
    else:
        out.append(
            f"strategies A and B learn each later object with {config.continual_method} instead of the paper's "
            "online EWC" + (f" ({config.justification['continual']})" if "continual" in config.justification else "")
        )
    if config.evaluation.robot == "gripper" or config.data.robot == "gripper":
        arm = config.evaluation.arm_check
        out.append(
            "grasps are executed by the free-floating gripper (robot='gripper', the same gripper, camera and "
            "reachability as the UR-10 arm) in pybullet, not by the UR-10 in Gazebo"
            + (
                f"; the final networks of {', '.join(arm)} are also run by the UR-10 arm (see its section)"
                if arm
                else ""
            )
        )
    out.append("the quasi-random policy's box comes from a depth/colour segmentation, not selective search")
    out.append("one object per scene: the paper's Fig. 3 shows a set of real objects; here every picture has one")
    out.append(
        f"images are {config.data.image_size} x {config.data.image_size} pixels (the paper does not state its size)"
    )
    return out
