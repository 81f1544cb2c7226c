"""The RL-vs-supervised comparison: the supervised Grasping-Features pipeline (collector + GraspNet), SB3 agents
(:mod:`learners.rl.agents`) and the random policy at equal budgets of grasp trials, all scored by the same closed-loop
protocol (:data:`PROTOCOL`) on the same held-out scenes; with its table, learning curves and report
(``scripts/compare_rl.py``).
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from grasp_env.collection.spec import CollectFn, CollectionSpec
from grasp_env.conventions import COMPLEX_OBJECTS, SIMPLE_OBJECTS
from grasp_env.tables import markdown_table
from learners.evaluation.closed_loop import (
    MAX_PROPOSALS,
    TrialRunner,
    check_heldout_against_training,
    evaluate_network,
    make_heldout_scenes,
)
from learners.experiment.figures import Curve, plot_learning_curves
from learners.experiment.provenance import machine, versions
from learners.model.checkpoint import load_model
from learners.rl.agents import RLConfig, measure_env_throughput, train_agent
from learners.rl.evaluation import evaluate_random_policy, scores_record
from learners.training.sequence_config import PIPELINE_TRAINING
from learners.training.train import run_sequence

#: How every method of the comparison is scored (written into the report).
PROTOCOL = (
    "Every method is scored by learners.evaluation.closed_loop on the same held-out scenes: "
    "their reset seeds come from the "
    "evaluation's own seed stream (checked disjoint from the seeds and poses of the supervised training files and "
    "from the RL workers' seeds), so the object poses are identical for every method, rendered at each method's "
    "image size. On each scene up to k = 4 grasps are tried in rank order on the restored scene; success@j is the "
    "fraction of scenes whose first success has rank <= j, averaged over the objects. The ranks: the supervised "
    "network's 4 most confident cells; an SB3 agent's deterministic action (the mode of its policy) and then 3 "
    "samples of its policy (SAC: the tanh-squashed Gaussian; PPO: the Gaussian, clipped to the action box); the "
    "random policy's 4 uniform actions. Budgets count every grasp trial spent on the 6 objects: the supervised "
    "collector's trials (budget // 6 per object; 10% of the scenes are held back for validation) and the RL agents' "
    "env steps (one trial each; an evaluation at budget b uses the last policy that spent <= b trials). PPO+GF's CNN "
    "was trained beforehand on the complex objects (not counted: the transfer setting). Wall times are training "
    "times on 2 shared cores (other developers' jobs ran alongside): collection + fitting for the supervised "
    "network, env steps + updates for RL, evaluations excluded."
)

#: RL agents of the comparison: name -> (algorithm, features).
COMPARISON_AGENTS = {"PPO": ("PPO", "nature"), "SAC": ("SAC", "nature"), "PPO+GF": ("PPO", "grasping")}


@dataclass
class ComparisonConfig:
    """The comparison of :func:`run_comparison`.

    :param objects: the objects every method learns and is evaluated on (the 6 simple ones).
    :param budgets: total grasp trials on those objects (the table's columns); the supervised collector gets
        ``budget // len(objects)`` trials per object.
    :param curve_points: more budgets at which the RL agents are evaluated (the learning curves).
    :param agents: keys of :data:`COMPARISON_AGENTS`.
    :param rl_image_size: the image side of the NatureCNN agents (PPO+GF uses its checkpoint's, 128).
    :param supervised_image_size: the image side of the supervised network (the paper preset's).
    :param gf_objects: the objects the Grasping Features of PPO+GF are trained on (other objects than
        ``objects``: the transfer setting; not counted in the budgets). ``gf_checkpoint`` reuses a trained
        GraspNet instead.
    :param gf_trials_per_object: the trials per object of that training.
    """

    name: str = "rl_comparison"
    output_root: str = "runs"
    objects: list[str] = field(default_factory=lambda: list(SIMPLE_OBJECTS))
    budgets: list[int] = field(default_factory=lambda: [1000, 3000, 11000])
    curve_points: list[int] = field(default_factory=lambda: [500, 2000, 5000, 8000])
    agents: list[str] = field(default_factory=lambda: list(COMPARISON_AGENTS))
    rl_image_size: int = 64
    supervised_image_size: int = 128
    n_envs: int = 2
    vec_env: str = "subproc"
    seed: int = 0
    eval_scenes: int = 30
    eval_seed: int = 1
    eval_workers: int = 2
    k: int = MAX_PROPOSALS
    trials_per_scene: int = 10
    collect_workers: int = 2
    supervised_epochs: int = 15
    supervised_threads: int = 1
    gf_objects: list[str] = field(default_factory=lambda: list(COMPLEX_OBJECTS))
    gf_trials_per_object: int = 1000
    gf_checkpoint: str | None = None
    throughput_steps: int = 400
    #: PPO collects 125 steps x 2 envs = 250 trials per update: a cycle that divides every budget and curve point.
    agent_kwargs: dict[str, dict[str, Any]] = field(
        default_factory=lambda: {
            "PPO": {"n_steps": 125, "batch_size": 50},
            "PPO+GF": {"n_steps": 125, "batch_size": 50},
        }
    )

    def __post_init__(self) -> None:
        unknown = set(self.agents) - set(COMPARISON_AGENTS)
        if unknown:
            raise ValueError(f"unknown agents {sorted(unknown)}; expected some of {list(COMPARISON_AGENTS)}")
        self.budgets = sorted(int(b) for b in self.budgets)
        if not self.budgets or self.budgets[0] < len(self.objects):
            raise ValueError(f"budgets must be >= the number of objects ({len(self.objects)}), got {self.budgets}")
        self.curve_points = sorted(int(b) for b in self.curve_points if int(b) <= self.budgets[-1])

    @property
    def run_dir(self) -> Path:
        return Path(self.output_root) / self.name


def _supervised_sequence(
    config: ComparisonConfig, name: str, paths: Sequence[Path], objects: Sequence[str], output: Path
) -> dict[str, Any]:
    """A one-task baseline sequence (the whole GraspNet trained on ``objects``) for :func:`run_sequence`."""
    return {
        "name": name,
        "output_dir": str(output),
        "model": {"image_size": [config.supervised_image_size] * 2},
        "train": {
            "epochs": config.supervised_epochs,
            "seed": config.seed,
            "num_threads": config.supervised_threads,
            "progress": False,
            "tensorboard": False,
        },
        "data": {"paths": [str(p) for p in paths], "val_fraction": 0.1},
        "tasks": [{"name": name, "mode": "baseline", "objects": list(objects), "epochs": config.supervised_epochs}],
    }


def _train_supervised(
    config: ComparisonConfig,
    collect: CollectFn,
    name: str,
    objects: Sequence[str],
    trials_per_object: int,
    image_size: int,
) -> dict[str, Any]:
    """Collect (or resume) ``trials_per_object`` quasi-random trials per object and train a baseline GraspNet."""
    store = config.run_dir / "data" / f"{name}.h5"
    store.parent.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    spec = CollectionSpec(
        trials_per_object=trials_per_object,
        trials_per_scene=config.trials_per_scene,
        seed=config.seed,
        robot="gripper",
        image_size=image_size,
        workers=config.collect_workers,
    )
    collected = collect(store, list(objects), spec, progress=False)
    collect_seconds = time.perf_counter() - started
    started = time.perf_counter()
    checkpoint = run_sequence(
        _supervised_sequence(config, name, [store], objects, config.run_dir / "supervised" / name), **PIPELINE_TRAINING
    )
    summary = json.loads(json.dumps(dict(collected.summary), default=str))
    return {
        "store": store,
        "checkpoint": checkpoint,
        "collect_seconds": collect_seconds,
        "train_seconds": time.perf_counter() - started,
        "collection": summary,
    }


def run_comparison(config: ComparisonConfig, collect: CollectFn, log: Callable[[str], None] = print) -> dict[str, Any]:
    """Run the comparison and write ``results.json``, ``table.md``, ``learning_curves.png`` and ``report.md`` to
    ``<output_root>/<name>/``; returns the results.

    Every method is scored the same way (:data:`PROTOCOL`) on the same held-out scenes.

    :param collect: ``grasp_env.collection.collector.collect`` (passed in: this package does not import the simulator).
    """
    run_dir = config.run_dir
    run_dir.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    results: dict[str, Any] = {
        "config": asdict(config),
        "versions": versions(),
        "machine_start": machine(),
        "methods": {},
        "protocol": PROTOCOL,
    }
    objects = list(config.objects)
    env_rl = {"robot": "gripper", "image_size": config.rl_image_size}
    env_sup = {"robot": "gripper", "image_size": config.supervised_image_size}
    scenes_rl = make_heldout_scenes(objects, config.eval_scenes, config.eval_seed, env_rl)
    scenes_sup = make_heldout_scenes(objects, config.eval_scenes, config.eval_seed, env_sup)
    if [s.scene for s in scenes_rl] != [s.scene for s in scenes_sup]:
        raise RuntimeError("the held-out scenes differ between image sizes: the methods would not be comparable")
    results["heldout"] = {
        "seed": config.eval_seed,
        "scenes_per_object": config.eval_scenes,
        "seeds": {name: [s.seed for s in scenes_rl if s.object_name == name] for name in objects},
    }

    def save() -> None:
        (run_dir / "results.json").write_text(json.dumps(results, indent=2, default=str))

    log(f"throughput: {config.n_envs}-worker vector env, random actions")
    results["env_throughput"] = {
        f"{size} px": measure_env_throughput(
            {"robot": "gripper", "image_size": size, "objects": objects},
            config.n_envs,
            config.throughput_steps,
            config.seed,
            config.vec_env,
        )
        for size in sorted({config.rl_image_size, config.supervised_image_size})
    }

    with TrialRunner({**env_rl, "objects": objects}, config.eval_workers) as runner:
        log("random policy")
        record = evaluate_random_policy(runner, scenes_rl, config.k, config.eval_seed)
        results["methods"]["random"] = {
            "kind": "random",
            "points": [{"budget": 0, "trials": 0, "train_seconds": 0.0, **record}],
        }
    save()

    with TrialRunner({**env_sup, "objects": objects}, config.eval_workers) as runner:
        points = []
        for budget in config.budgets:
            per_object = budget // len(objects)
            log(f"supervised: {per_object} trials per object ({per_object * len(objects)} of a {budget} budget)")
            trained = _train_supervised(
                config, collect, f"simple_{budget}", objects, per_object, config.supervised_image_size
            )
            disjoint = check_heldout_against_training(scenes_sup, [trained["store"]])
            model = load_model(trained["checkpoint"])
            outcomes = evaluate_network(runner, model, scenes_sup, config.k)
            points.append(
                {
                    "budget": budget,
                    "trials": per_object * len(objects),
                    "train_seconds": trained["collect_seconds"] + trained["train_seconds"],
                    "collect_seconds": trained["collect_seconds"],
                    "fit_seconds": trained["train_seconds"],
                    "new_trials_collected": int(trained["collection"].get("new_trials", -1)),
                    "heldout_check": disjoint,
                    "checkpoint": str(trained["checkpoint"]),
                    **scores_record(outcomes, objects, config.k),
                }
            )
            log(
                f"  success@1 {points[-1]['success@1']:.3f}, success@{config.k} {points[-1][f'success@{config.k}']:.3f}"
            )
            results["methods"]["supervised"] = {"kind": "supervised", "points": points}
            save()

    gf_checkpoint = config.gf_checkpoint
    if "PPO+GF" in config.agents and gf_checkpoint is None:
        log(f"Grasping Features for PPO+GF: GraspNet trained on {config.gf_objects}")
        trained = _train_supervised(
            config,
            collect,
            "gf_pretraining",
            config.gf_objects,
            config.gf_trials_per_object,
            config.supervised_image_size,
        )
        gf_checkpoint = str(trained["checkpoint"])
        results["gf_pretraining"] = {k: v for k, v in trained.items() if k != "collection"}
        save()

    eval_at = sorted(set(config.budgets) | set(config.curve_points))
    for agent in config.agents:
        algo, features = COMPARISON_AGENTS[agent]
        log(f"{agent}: {algo} with {features} features, {config.budgets[-1]} trials")
        rl_config = RLConfig(
            algo=algo,
            objects=objects,
            budget=config.budgets[-1],
            features=features,
            checkpoint=gf_checkpoint if features == "grasping" else None,
            image_size=None if features == "grasping" else config.rl_image_size,
            n_envs=config.n_envs,
            vec_env=config.vec_env,
            seed=config.seed,
            eval_at=eval_at,
            eval_scenes=config.eval_scenes,
            eval_seed=config.eval_seed,
            eval_workers=config.eval_workers,
            output_dir=str(run_dir / "rl" / agent.replace("+", "_")),
            tensorboard=True,
            algo_kwargs=dict(config.agent_kwargs.get(agent, {})),
        )
        result = train_agent(rl_config)
        results["methods"][agent] = {
            "kind": "rl",
            "algo": algo,
            "features": features,
            "image_size": rl_config.image_size,
            "points": result.evaluations,
            "trials": result.trials,
            "train_seconds": result.seconds,
            "steps_per_s": result.steps_per_s,
            "replay_buffer_bytes": result.replay_buffer_bytes,
        }
        last = result.evaluations[-1]
        log(
            f"  {result.steps_per_s:.1f} steps/s; at {last['trials']} trials success@1 {last['success@1']:.3f}, "
            f"success@{config.k} {last[f'success@{config.k}']:.3f}"
        )
        save()

    results["wall_time_s"] = time.perf_counter() - started
    results["machine_end"] = machine()
    save()
    write_comparison_report(results, run_dir)
    return results


def _point_at(points: Sequence[Mapping[str, Any]], budget: int) -> Mapping[str, Any] | None:
    """The evaluation of a method at ``budget`` (the random policy's single point serves every budget)."""
    if len(points) == 1 and points[0]["budget"] == 0:
        return points[0]
    return next((p for p in points if p["budget"] == budget), None)


def comparison_table(results: Mapping[str, Any]) -> str:
    """The markdown table: per method and budget, success@1 / success@k and the training wall time."""
    config = results["config"]
    k = config["k"]
    budgets = config["budgets"]
    rows = []
    for name, method in results["methods"].items():
        cells = [name]
        for budget in budgets:
            point = _point_at(method["points"], budget)
            if point is None:
                cells.append("-")
                continue
            if method["kind"] == "random":
                wall = ""
            elif method["kind"] == "supervised":
                reused = ", data reused" if point.get("new_trials_collected") == 0 else ""
                wall = f" ({point['collect_seconds']:.0f} + {point['fit_seconds']:.0f} s{reused})"
            else:
                wall = f" ({point['train_seconds']:.0f} s)"
            cells.append(f"{point['success@1']:.3f} / {point[f'success@{k}']:.3f}{wall}")
        rows.append(cells)
    return "\n".join(markdown_table(["method", *(f"{b} trials: s@1 / s@{k} (wall)" for b in budgets)], rows))


def comparison_curves(results: Mapping[str, Any]) -> dict[str, list[Curve]]:
    """The learning curves of every method: one panel for success@1 and one for success@k, each method's
    success against the trials it spent (the random policy, which does not learn, as a level)."""
    k = results["config"]["k"]
    panels: dict[str, list[Curve]] = {}
    for key in ("success@1", f"success@{k}"):
        panels[f"{key} on held-out scenes"] = [
            Curve(
                name,
                [max(p["trials"], 1) for p in method["points"]],
                [p[key] for p in method["points"]],
                level=method["kind"] == "random",
            )
            for name, method in results["methods"].items()
        ]
    return panels


def write_comparison_report(results: Mapping[str, Any], run_dir: Path) -> Path:
    """``table.md``, ``learning_curves.png`` and ``report.md`` (table, throughput, memory, protocol, per-object)."""
    run_dir = Path(run_dir)
    table = comparison_table(results)
    (run_dir / "table.md").write_text(table + "\n")
    plot_learning_curves(
        comparison_curves(results),
        run_dir / "learning_curves.png",
        xlabel=f"grasp trials spent ({len(results['config']['objects'])} objects in all)",
        ylabel="mean over objects",
        xmax=max(results["config"]["budgets"]) * 1.2,
    )
    k = results["config"]["k"]
    lines = [
        "# Supervised Grasping Features vs SB3 agents vs the random policy",
        "",
        f"Objects: {', '.join(results['config']['objects'])}; {results['config']['eval_scenes']} held-out scenes "
        f"per object (seed {results['config']['eval_seed']}). Entries: mean over objects of success@1 / "
        f"success@{k}, and the wall time spent to reach the budget (supervised: collection + fitting; RL: env "
        "steps + updates, evaluations excluded).",
        "",
        table,
        "",
        "![learning curves](learning_curves.png)",
        "",
        "## Protocol",
        "",
        results["protocol"],
        "",
        f"## Throughput (env steps/s, {results['config']['n_envs']} workers, {results['config']['vec_env']})",
        "",
    ]
    for label, value in results.get("env_throughput", {}).items():
        lines.append(f"- vector env alone, random actions, {label}: {value['steps_per_s']:.1f} steps/s")
    for name, method in results["methods"].items():
        if method["kind"] == "rl":
            buffer = method.get("replay_buffer_bytes")
            memory = f"; replay buffer {buffer / 2**20:.0f} MiB" if buffer else ""
            lines.append(
                f"- {name} training ({method['image_size']} px, updates included): "
                f"{method['steps_per_s']:.1f} steps/s over {method['trials']} trials{memory}"
            )
    lines += ["", "## Per object at the largest budget", ""]
    top = results["config"]["budgets"][-1]
    names = results["config"]["objects"]
    rows = []
    for name, method in results["methods"].items():
        point = _point_at(method["points"], top)
        if point is None:
            continue
        rows.append(
            [
                name,
                *(
                    f"{point['per_object'][o]['success_at'][0]:.2f} / {point['per_object'][o]['success_at'][-1]:.2f}"
                    for o in names
                ),
            ]
        )
    lines += markdown_table(["method", *names], rows)
    lines += [
        "",
        f"Wall time of the whole comparison: {results.get('wall_time_s', float('nan')):.0f} s. "
        f"Load average at the start / end: {results['machine_start'].get('load_average')} / "
        f"{results.get('machine_end', {}).get('load_average')}.",
        "",
    ]
    path = run_dir / "report.md"
    path.write_text("\n".join(lines))
    return path


def rebuild_comparison_report(run_dir: str | Path) -> Path:
    """Rewrite ``table.md``, ``learning_curves.png`` and ``report.md`` of a finished comparison from its
    ``results.json``; returns the report's path."""
    run_dir = Path(run_dir)
    return write_comparison_report(json.loads((run_dir / "results.json").read_text()), run_dir)
