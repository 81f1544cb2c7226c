"""The continual-learning benchmark: every strategy on a named suite, several training seeds, the metrics of the
success matrices ``R`` (Continual World / LIBERO) with their mean and standard deviation across seeds.

A suite is a task sequence (a :class:`learners.training.sequence_config.SequenceConfig`; its ``ewc``, ``replay`` and
``continual`` sections are replaced by each strategy's) and its joint-training reference (one task on all the
sequence's data). Each run's checkpoint after each of its tasks is scored on held-out scenes of every object of
the sequence: the ``quick`` suite on synthetic scenes judged offline (:func:`learners.synthetic.synthetic_success_at`),
the others in closed loop in the simulator. The evaluation seed picks the held-out scenes: 1 for reported figures,
2 for choosing hyper-parameters.
"""

from __future__ import annotations

import contextlib
import copy
import json
import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import torch

from grasp_env.outputs import claim_run_dir
from grasp_env.tables import markdown_table
from grasp_env.validate import check_int
from learners.continual.scores import run_task_checkpoints
from learners.continual.strategies import STRATEGIES, build_strategy
from learners.evaluation.closed_loop import continual_metrics
from learners.experiment.config import ExperimentConfig
from learners.model.checkpoint import load_checkpoint, load_model
from learners.model.network import GraspNet, GraspNetConfig
from learners.synthetic import SyntheticObject, synthetic_scenes, synthetic_success, write_synthetic_dataset
from learners.training.sequence_config import PIPELINE_TRAINING, SequenceConfig
from learners.training.train import run_sequence

if TYPE_CHECKING:
    from learners.evaluation.closed_loop import TrialRunner

#: The files a finished benchmark leaves in its folder.
FINISHED_FILES = ("results.json", "report.md")
#: success@k reported besides success@1.
TOP_K = 4
#: Evaluation seeds: the report's and the one hyper-parameters are chosen on.
REPORT_SEED, VALIDATION_SEED = 1, 2

#: The quick suite's objects: a bar (grasped across), a block (any angle), a plank (across, wider) and a tile
#: (grasped along its length), each its own colour.
QUICK_OBJECTS = (
    SyntheticObject("bar", (220, 60, 60), length=0.55, width=0.2, grasp_axis="short"),
    SyntheticObject("block", (60, 60, 220), length=0.3, width=0.3, grasp_axis="any"),
    SyntheticObject("plank", (60, 200, 60), length=0.45, width=0.25, grasp_axis="short"),
    SyntheticObject("tile", (200, 200, 60), length=0.4, width=0.3, grasp_axis="long"),
)
QUICK_MODEL = GraspNetConfig(image_size=(32, 32), grid_size=4, channels=(8, 16, 16), fcc_hidden=(64,))


@dataclass(frozen=True)
class Suite:
    """A benchmark suite.

    :param name: its name.
    :param scenes_per_object: held-out scenes per object.
    :param description: one line for the report.
    :param experiment: a reproduction config (``configs/reproduce/*.yaml``; None: the synthetic quick sequence)
        whose strategy ``order`` is the sequence: its data (collected, or reused from its cache like
        ``scripts/reproduce.py``), model, training and evaluation options, so the suite measures that preset's
        strategies.
    :param order: ``A`` or ``B`` (:data:`learners.experiment.config.STRATEGIES`), with ``experiment``; None with
        ``extra_objects``: a baseline task on all the experiment's objects (its joint network), then one continual
        task per extra object.
    :param extra_objects: objects beyond the experiment's, collected as its data are.
    :param clutter_layouts: with ``experiment`` and no ``order``: after the baseline task on the experiment's
        single objects, one continual task per layout on the experiment's clutter store of it (its ``clutter``
        section's collection). Each layout is a column of the matrix scored by the clearing benchmark's grasp
        success rate (its ``clutter`` rounds, objects per round and protocol, the same value at every k): the
        learning gain is the layout's GSR, the forgetting the single objects' success.
    """

    name: str
    scenes_per_object: int = 20
    description: str = ""
    experiment: str | None = None
    order: str | None = None
    extra_objects: tuple[str, ...] = ()
    clutter_layouts: tuple[str, ...] = ()


SUITES = {
    "quick": Suite(
        "quick",
        scenes_per_object=30,
        description="synthetic: bar (baseline), then block, plank and tile; 32 px, judged offline",
    ),
    "paper_a": Suite(
        "paper_a",
        scenes_per_object=50,
        description="the paper's strategy A on the best preset's recipe and data: five complex objects, then the "
        "six simple ones",
        experiment="configs/reproduce/best.yaml",
        order="A",
    ),
    "paper_b": Suite(
        "paper_b",
        scenes_per_object=50,
        description="the paper's strategy B on the best preset's recipe and data: six simple objects, then the "
        "five complex ones",
        experiment="configs/reproduce/best.yaml",
        order="B",
    ),
    "hard": Suite(
        "hard",
        scenes_per_object=30,
        description="the best preset's joint network (trained on its 11 objects), then three generated hammers "
        "hard for it (configs/sequence/hard_continual.yaml says how they were chosen), one task each",
        experiment="configs/reproduce/best.yaml",
        extra_objects=("gen_hard_026", "gen_hard_086", "gen_hard_100"),
    ),
    "clutter": Suite(
        "clutter",
        scenes_per_object=30,
        description="the best preset's joint network (its 11 objects), then pile clutter, then packed clutter, one "
        "task each on the preset's clutter stores; pile and packed scored by the clearing benchmark's GSR",
        experiment="configs/reproduce/best.yaml",
        clutter_layouts=("pile", "packed"),
    ),
}


@dataclass
class BenchmarkConfig:
    """What a benchmark runs.

    :param suite: a :data:`SUITES` name.
    :param strategies: strategy name -> its hyper-parameters (:data:`learners.continual.strategies.STRATEGIES`).
    :param seeds: training seeds (``train.seed`` of every run).
    :param eval_seed: the held-out scenes' seed (1 reported, 2 validation).
    :param scenes_per_object: held-out scenes per object (None: the suite's).
    :param workers: env workers of the closed-loop scoring (0: in this process).
    :param final_only: score each run's final checkpoint only, for hyper-parameter sweeps (forgetting, backward
        and forward transfer and learning gain are then not measured: NaN).
    :param joint: train and score the joint reference (False: the gap to it is not measured: NaN).

    A strategy entry whose name is not a strategy names its strategy with a ``strategy`` key (``{"replay_300":
    {"strategy": "replay", "buffer_size": 300}}``), so one benchmark can hold several settings of one strategy.
    """

    suite: str = "quick"
    strategies: dict[str, dict[str, Any]] = field(default_factory=lambda: {name: {} for name in STRATEGIES})
    seeds: list[int] = field(default_factory=lambda: [0, 1, 2])
    eval_seed: int = REPORT_SEED
    scenes_per_object: int | None = None
    workers: int = 2
    final_only: bool = False
    joint: bool = True

    def __post_init__(self) -> None:
        if self.suite not in SUITES:
            raise ValueError(f"suite must be one of {sorted(SUITES)}, got {self.suite!r}")
        unknown = sorted(name for name, p in self.strategies.items() if strategy_of(name, p) not in STRATEGIES)
        if unknown:
            raise ValueError(f"unknown strategies {unknown}; known: {sorted(STRATEGIES)}")
        for name, params in self.strategies.items():
            build_strategy({**params, "strategy": strategy_of(name, params)})  # a bad hyper-parameter, now
        if self.scenes_per_object is not None:
            check_int("scenes_per_object", self.scenes_per_object, 1)
        check_int("workers", self.workers, 0)
        if not self.seeds:
            raise ValueError("give at least one training seed")


def strategy_of(name: str, params: Mapping[str, Any]) -> str:
    """The strategy of a benchmark entry: its ``strategy`` key, else its name."""
    return str(params.get("strategy", name))


# --------------------------------------------------------------------------------------------
# The sequences
# --------------------------------------------------------------------------------------------


def quick_sequence(data_dir: Path) -> dict[str, Any]:
    """The quick suite's sequence (writing its synthetic stores into ``data_dir`` once)."""
    for i, obj in enumerate(QUICK_OBJECTS):
        path = data_dir / f"{obj.name}.h5"
        if not path.exists():
            write_synthetic_dataset(path, [obj], num_scenes=48, image_size=32, trials_per_scene=10, seed=100 + i)
    first, *rest = QUICK_OBJECTS
    return {
        "name": "quick",
        "model": QUICK_MODEL.to_dict(),
        "train": {"epochs": 4, "batch_size": 4, "num_threads": 2, "progress": False, "tensorboard": False},
        "data": {"pattern": str(data_dir / "{object}.h5"), "val_fraction": 0.0},
        "tasks": [
            {"name": first.name, "mode": "baseline", "objects": [first.name], "epochs": 6},
            *({"name": o.name, "mode": "continual", "objects": [o.name], "epochs": 4} for o in rest),
        ],
    }


def experiment_suite(suite: Suite, data_dir: Path) -> tuple[dict[str, Any], ExperimentConfig]:
    """An ``experiment`` suite's sequence (strategy ``order`` of that reproduction config on its store, reused from
    the config's data cache when ``scripts/reproduce.py`` collected it) and the config."""
    from grasp_env.collection.collector import collect
    from grasp_env.config import load_config
    from learners.experiment.provenance import grasp_env_fingerprint
    from learners.experiment.stages.data import ensure_clutter_data, ensure_data, ensure_objects_data
    from learners.experiment.stages.strategies import strategy_tasks
    from learners.experiment.stages.training import experiment_sequence

    assert suite.experiment is not None
    config = load_config(ExperimentConfig, suite.experiment)
    fingerprint = grasp_env_fingerprint()
    stores = [ensure_data(config, collect, fingerprint)[0]]
    if suite.order is not None:
        tasks = strategy_tasks(config, suite.order)[2]
        return experiment_sequence(config, stores, data_dir.parent / "runs", suite.name, tasks), config
    epochs = config.baseline_epochs
    tasks = [{"name": "baseline_all", "mode": "baseline", "objects": config.all_objects, "epochs": epochs}]
    if suite.extra_objects:
        stores.append(ensure_objects_data(config, suite.extra_objects, collect, fingerprint)[0])
        tasks += [
            {"name": name, "mode": "continual", "objects": [name], "epochs": config.continual_epochs}
            for name in suite.extra_objects
        ]
    if suite.clutter_layouts:
        missing = sorted(set(suite.clutter_layouts) - set(config.clutter.layouts))
        if missing or not config.clutter.trains_network:
            raise ValueError(
                f"suite {suite.name!r}: {suite.experiment} collects no clutter data of {missing or 'any layout'} "
                "(its clutter.layouts and clutter.trials_per_layout)"
            )
        clutter = ensure_clutter_data(config, collect, fingerprint)
        tasks[0]["datasets"] = [str(stores[0])]
        tasks += [
            {
                "name": layout,
                "mode": "continual",
                "objects": None,
                "datasets": [str(clutter[layout][0])],
                "epochs": config.continual_epochs,
            }
            for layout in suite.clutter_layouts
        ]
        stores += [clutter[layout][0] for layout in suite.clutter_layouts]
    return experiment_sequence(config, stores, data_dir.parent / "runs", suite.name, tasks), config


def strategy_sequence(base: Mapping[str, Any], strategy: str, params: Mapping[str, Any], seed: int, out: Path) -> dict:
    """``base`` with the strategy's ``continual`` section (its ``ewc`` and ``replay`` sections dropped), ``seed``
    and the run folder ``out``."""
    values = copy.deepcopy(dict(base))
    values.pop("ewc", None)
    values.pop("replay", None)
    values["continual"] = {**params, "strategy": strategy}
    values["train"] = {**values.get("train", {}), "seed": seed, "progress": False, "tensorboard": False}
    values["output_dir"] = str(out)
    return values


def joint_sequence(base: Mapping[str, Any], seed: int, out: Path) -> dict:
    """The joint reference: one baseline task on every task's objects (the first task's epochs); when a task names
    its own stores, on every store of the sequence, all their objects."""
    values = copy.deepcopy(dict(base))
    for section in ("ewc", "replay", "continual"):
        values.pop(section, None)
    tasks = values["tasks"]
    joint: dict[str, Any] = {"name": "joint", "mode": "baseline", "epochs": tasks[0].get("epochs")}
    if any(task.get("datasets") for task in tasks):
        joint.update(objects=None, datasets=list(values["data"]["paths"]))
    else:
        joint["objects"] = list(dict.fromkeys(o for task in tasks for o in task.get("objects") or ()))
    values["tasks"] = [joint]
    values["train"] = {**values.get("train", {}), "seed": seed, "progress": False, "tensorboard": False}
    values["output_dir"] = str(out)
    return values


# --------------------------------------------------------------------------------------------
# Scoring
# --------------------------------------------------------------------------------------------

#: scorer(model) -> object -> [success@1, ..., success@TOP_K]
Scorer = Callable[[GraspNet], dict[str, list[float]]]


def synthetic_scorer(objects: Sequence[SyntheticObject], scenes_per_object: int, eval_seed: int) -> Scorer:
    """Scores on held-out synthetic scenes of ``eval_seed`` (never the stores' seeds), judged offline."""
    heldout = {
        obj.name: synthetic_scenes(obj, scenes_per_object, 32, 1, seed=10_000 * eval_seed + i)
        for i, obj in enumerate(objects)
    }

    def score(model: GraspNet) -> dict[str, list[float]]:
        model.eval()
        return {name: synthetic_success(model, scenes, TOP_K) for name, scenes in heldout.items()}

    return score


def closed_loop_scorer(
    objects: Sequence[str],
    scenes_per_object: int,
    eval_seed: int,
    env_kwargs: dict,
    runner: TrialRunner,
    options: Mapping[str, Any] | None = None,
) -> Scorer:
    """Scores in closed loop on held-out simulator scenes of ``eval_seed`` with the proposal ``options``
    (:func:`learners.evaluation.closed_loop.proposal_options`; None: the network's plain top-k), played by
    ``runner`` (its envs made with ``env_kwargs`` and the ``objects``)."""
    import learners.evaluation.closed_loop as ev

    scenes = ev.make_heldout_scenes(list(objects), scenes_per_object, eval_seed, env_kwargs)

    def score(model: GraspNet) -> dict[str, list[float]]:
        outcomes = ev.evaluate_network(runner, model, scenes, TOP_K, **dict(options or {}))
        table = ev.per_object_scores(outcomes, TOP_K, objects)
        return {name: list(table[name]["success_at"]) for name in objects}

    return score


def with_clearing(
    score: Scorer,
    objects: Sequence[str],
    layouts: Sequence[str],
    experiment: ExperimentConfig,
    runner: TrialRunner,
    eval_seed: int,
) -> Scorer:
    """``score`` with a column per layout: the clearing benchmark's grasp success rate of the network (the
    experiment's ``clutter`` rounds of its objects per round, protocol, threshold and failure avoidance, on the
    held-out round seeds of ``eval_seed``), the same value at every k."""
    from learners.evaluation.clearing import ClearingNetworkPolicy, clearing_scores, run_clearing
    from learners.model.checkpoint import Checkpoint

    spec = experiment.clutter
    env_kwargs = {
        "robot": experiment.evaluation.robot,
        "image_size": experiment.data.image_size,
        "num_objects": spec.num_objects,
        "scene_out_of_view": spec.scene_out_of_view,
        "objects": list(objects),
    }

    def scored(model: GraspNet) -> dict[str, list[float]]:
        found = score(model)
        policy = ClearingNetworkPolicy(
            Checkpoint.from_model(model),
            spec.threshold,
            experiment.evaluation.test_time_symmetries,
            spec.avoidance("avoid_failed"),
        )
        for layout in layouts:
            played, _ = run_clearing(runner.pool, policy, {**env_kwargs, "layout": layout}, spec.rounds, eval_seed)
            gsr = float(clearing_scores(played)["gsr"])
            found[layout] = [gsr if math.isfinite(gsr) else 0.0] * TOP_K  # no grasp tried: none succeeded
        return found

    return scored


def run_rows(
    run_dir: Path, objects: Sequence[str], score: Scorer, final_only: bool = False
) -> tuple[list[str], list[list[list[float]]], list[int]]:
    """The run's tasks, its score rows (one per task checkpoint; ``final_only``: the last one alone) and per
    object (or layout: the task of its name) the row that taught it."""
    paths = run_task_checkpoints(run_dir)
    last = load_checkpoint(paths[-1])
    own = last.history[len(last.history) - len(paths) :]
    rows = []
    for path in paths[-1:] if final_only else paths:
        found = score(load_model(last if path == paths[-1] else load_checkpoint(path)))
        rows.append([found[name] for name in objects])
    learned = []
    for name in objects:
        row = next((i for i, r in enumerate(own) if name in (r.objects or ()) or r.name == name), None)
        learned.append(0 if row is None else row)  # an object of the starting network: learned before row 0
    return [r.name for r in own], rows, learned


def run_metrics(
    rows: Sequence[Sequence[Sequence[float]]], learned_at: Sequence[int], untrained: Sequence[Sequence[float]]
) -> dict[str, Any]:
    """The metrics of one run at success@1 and success@TOP_K: final average, forgetting (mean, largest),
    backward transfer, learning gain, forward transfer (``R[t_j - 1][j]`` minus the untrained network's score, over
    the objects taught after the first task; Lopez-Paz and Ranzato 2017)."""
    out: dict[str, Any] = {}
    for k in (1, TOP_K):
        matrix = np.array([[cell[k - 1] for cell in row] for row in rows])
        m = continual_metrics(matrix, learned_at)
        later = [j for j, t in enumerate(learned_at) if t >= 1]
        fwt = [matrix[learned_at[j] - 1, j] - untrained[j][k - 1] for j in later]
        worst = max(m["forgetting"], key=m["forgetting"].get) if m["forgetting"] else None
        out[str(k)] = {
            "final": m["average_final"],
            "forgetting": m["average_forgetting"],
            "max_forgetting": m["max_forgetting"],
            "max_forgetting_object": worst,
            "backward_transfer": m["backward_transfer"],
            "learning_gain": m["average_learning_gain"],
            "forward_transfer": float(np.mean(fwt)) if fwt else math.nan,
            "matrix": matrix.tolist(),
        }
    return out


def final_metrics(row: Sequence[Sequence[float]]) -> dict[str, Any]:
    """:func:`run_metrics` of a run scored on its final checkpoint alone: the final average; the metrics of the
    matrix are NaN."""
    out: dict[str, Any] = {}
    for k in (1, TOP_K):
        out[str(k)] = {key: math.nan for key in SCALARS if key != "gap"}
        out[str(k)].update(
            final=float(np.mean([cell[k - 1] for cell in row])),
            max_forgetting_object=None,
            matrix=[[cell[k - 1] for cell in row]],
        )
    return out


# --------------------------------------------------------------------------------------------
# The benchmark
# --------------------------------------------------------------------------------------------

SCALARS = ("final", "forgetting", "max_forgetting", "backward_transfer", "learning_gain", "forward_transfer", "gap")


def run_benchmark(
    config: BenchmarkConfig, out: str | Path, overwrite: bool = False, log: Callable[[str], None] = print
) -> dict[str, Any]:
    """Run every strategy of ``config`` (and the joint reference) on its suite for each seed, score them, and write
    ``results.json``, ``report.md`` and the matrices' pictures into ``out`` (refused when it holds a finished
    benchmark, unless ``overwrite``)."""
    suite = SUITES[config.suite]
    out = claim_run_dir(out, FINISHED_FILES, overwrite, what="a finished benchmark")
    scenes_per_object = config.scenes_per_object or suite.scenes_per_object
    experiment = None
    if suite.experiment is not None:
        base, experiment = experiment_suite(suite, out / "data")
    else:
        base = quick_sequence(out / "data")
    SequenceConfig.from_dict(base)  # refuse a broken suite before training
    objects = list(dict.fromkeys(o for task in base["tasks"] for o in task.get("objects") or ()))
    with contextlib.ExitStack() as stack:
        if experiment is None:
            score = synthetic_scorer(QUICK_OBJECTS, scenes_per_object, config.eval_seed)
        else:
            from learners.evaluation.closed_loop import TrialRunner

            env_kwargs = {"robot": experiment.evaluation.robot, "image_size": experiment.data.image_size}
            options = experiment.evaluation.proposal_options()
            runner = stack.enter_context(TrialRunner({**env_kwargs, "objects": objects}, config.workers))
            score = closed_loop_scorer(objects, scenes_per_object, config.eval_seed, env_kwargs, runner, options)
            if suite.clutter_layouts:
                score = with_clearing(score, objects, suite.clutter_layouts, experiment, runner, config.eval_seed)
        columns = [*objects, *suite.clutter_layouts]
        results = _run_all(config, suite, base, columns, scenes_per_object, score, out, log)
    summarise(results)
    with open(out / "results.json", "w") as f:
        json.dump(results, f, indent=1, default=float)
    write_report(results, out)
    return results


def _run_all(
    config: BenchmarkConfig,
    suite: Suite,
    base: Mapping[str, Any],
    objects: list[str],
    scenes_per_object: int,
    score: Scorer,
    out: Path,
    log: Callable[[str], None],
) -> dict[str, Any]:
    """Train and score the joint reference and every strategy for each seed: the results before their summary."""
    results: dict[str, Any] = {
        "suite": suite.name,
        "description": suite.description,
        "objects": objects,
        "seeds": list(config.seeds),
        "eval_seed": config.eval_seed,
        "scenes_per_object": scenes_per_object,
        "strategies": {name: {"params": params, "seeds": {}} for name, params in config.strategies.items()},
        "joint": {"seeds": {}},
    }
    model_config = GraspNetConfig.from_dict(base["model"]) if base.get("model") else None
    for seed in config.seeds:
        joint_final = {str(k): math.nan for k in (1, TOP_K)}
        if config.joint:
            started = time.perf_counter()
            run_sequence(joint_sequence(base, seed, out / "runs" / "joint" / f"seed{seed}"), **PIPELINE_TRAINING)
            joint_rows = run_rows(out / "runs" / "joint" / f"seed{seed}", objects, score, final_only=True)[1]
            joint_final = {str(k): float(np.mean([cell[k - 1] for cell in joint_rows[-1]])) for k in (1, TOP_K)}
            results["joint"]["seeds"][str(seed)] = {"final": joint_final, "seconds": time.perf_counter() - started}
        if model_config is not None and not config.final_only:
            torch.manual_seed(seed)
            untrained = [score(GraspNet(model_config))[name] for name in objects]
        else:
            untrained = [[math.nan] * TOP_K for _ in objects]
        for name, params in config.strategies.items():
            run_dir = out / "runs" / name / f"seed{seed}"
            started = time.perf_counter()
            run_sequence(strategy_sequence(base, strategy_of(name, params), params, seed, run_dir), **PIPELINE_TRAINING)
            train_seconds = time.perf_counter() - started
            tasks, rows, learned_at = run_rows(run_dir, objects, score, config.final_only)
            metrics = final_metrics(rows[-1]) if config.final_only else run_metrics(rows, learned_at, untrained)
            for k in metrics:
                metrics[k]["gap"] = joint_final[k] - metrics[k]["final"]
            results["strategies"][name]["seeds"][str(seed)] = {
                "tasks": tasks,
                "learned_at": learned_at,
                "metrics": metrics,
                "seconds_per_task": train_seconds / len(tasks),
            }
            m = metrics["1"]
            log(f"{suite.name} seed {seed} {name}: final s@1 {m['final']:.3f}, forgetting {m['forgetting']:.3f}")
    return results


def _mean_std(values: Sequence[float]) -> dict[str, float]:
    array = np.array([v for v in values if v is not None], dtype=np.float64)
    if not np.isfinite(array).any():
        return {"mean": math.nan, "std": math.nan}
    return {"mean": float(np.nanmean(array)), "std": float(np.nanstd(array))}


def summarise(results: dict[str, Any]) -> None:
    """Add per strategy the mean and standard deviation across seeds of every metric (``summary``)."""
    for entry in results["strategies"].values():
        runs = list(entry["seeds"].values())
        entry["summary"] = {
            k: {key: _mean_std([run["metrics"][k][key] for run in runs]) for key in SCALARS} for k in ("1", str(TOP_K))
        }
        entry["summary"]["seconds_per_task"] = _mean_std([run["seconds_per_task"] for run in runs])
        entry["mean_matrix"] = np.mean([run["metrics"]["1"]["matrix"] for run in runs], axis=0).tolist()
    joint = list(results["joint"]["seeds"].values())
    results["joint"]["summary"] = {k: _mean_std([run["final"][k] for run in joint]) for k in ("1", str(TOP_K))}


def _cell(stat: Mapping[str, float], signed: bool = False) -> str:
    return f"{stat['mean']:+.3f} ± {stat['std']:.3f}" if signed else f"{stat['mean']:.3f} ± {stat['std']:.3f}"


def write_report(results: Mapping[str, Any], out: Path) -> Path:
    """``report.md``: the suite's table (mean ± std across seeds) and each strategy's mean success@1 matrix."""
    from learners.experiment.figures import plot_matrix

    k = str(TOP_K)
    header = [
        "strategy",
        "final s@1",
        f"final s@{k}",
        "forgetting s@1",
        "max forgetting s@1",
        "BWT s@1",
        "gain s@1",
        "FWT s@1",
        "gap to joint s@1",
        "s / task",
    ]
    rows = []
    for name, entry in results["strategies"].items():
        s1, sk = entry["summary"]["1"], entry["summary"][k]
        rows.append(
            [
                name,
                _cell(s1["final"]),
                _cell(sk["final"]),
                _cell(s1["forgetting"]),
                _cell(s1["max_forgetting"]),
                _cell(s1["backward_transfer"], True),
                _cell(s1["learning_gain"], True),
                _cell(s1["forward_transfer"], True),
                _cell(s1["gap"], True),
                f"{entry['summary']['seconds_per_task']['mean']:.2f}",
            ]
        )
    joint = results["joint"]["summary"]
    lines = [
        f"# Continual benchmark: suite `{results['suite']}`",
        "",
        f"{results['description']}. Training seeds {results['seeds']}, held-out scenes of evaluation seed "
        f"{results['eval_seed']} ({results['scenes_per_object']} per object). Mean ± std across seeds; forgetting "
        "is the drop from an object's best score to its final one (Chaudhry et al.), BWT the final minus the score "
        "right after its task, gain what its own task added, FWT the score before its task minus the untrained "
        "network's, gap the joint network's final minus the strategy's.",
        "",
        f"Joint training: final s@1 {_cell(joint['1'])}, s@{k} {_cell(joint[k])}.",
        "",
        *markdown_table(header, rows),
        "",
        "## Success matrices (success@1, mean over seeds)",
        "",
    ]
    pictures = out / "matrices"
    pictures.mkdir(exist_ok=True)
    first = next(iter(results["strategies"].values()))
    tasks = next(iter(first["seeds"].values()))["tasks"]
    for name, entry in results["strategies"].items():
        scored = tasks[len(tasks) - len(entry["mean_matrix"]) :]  # the last task alone when only it was scored
        path = plot_matrix(entry["mean_matrix"], results["objects"], scored, name, pictures / f"{name}.png")
        lines += [f"![{name}](matrices/{path.name})", ""]
    report = out / "report.md"
    report.write_text("\n".join(lines))
    return report
