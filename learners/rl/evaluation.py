"""SB3 agents scored by the supervised method's closed-loop protocol (learners.evaluation.closed_loop): ranked
actions per held-out scene, the random policy, and the callback that evaluates an agent at trial budgets."""

from __future__ import annotations

import csv
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm
from stable_baselines3.common.on_policy_algorithm import OnPolicyAlgorithm
from stable_baselines3.common.type_aliases import TrainFreq

from learners.evaluation.closed_loop import (
    MAX_PROPOSALS,
    HeldOutScene,
    TrialRunner,
    mean_success_at,
    per_object_scores,
    policy_actions,
    policy_rng,
)


def trials_per_cycle(model: BaseAlgorithm) -> int:
    """Trials collected between two updates: ``n_steps * n_envs`` on-policy, ``train_freq * n_envs`` off-policy."""
    if isinstance(model, OnPolicyAlgorithm):
        return int(model.n_steps) * model.n_envs
    if isinstance(model, OffPolicyAlgorithm):
        train_freq = model.train_freq  # SB3 turns the int or (int, unit) given into a TrainFreq when set up
        if not isinstance(train_freq, TrainFreq):
            raise ValueError(f"train_freq is not set up (the model's _setup_model has not run): {train_freq!r}")
        if train_freq.unit.value != "step":
            raise ValueError(f"train_freq must count steps for a trial budget, got {train_freq}")
        return int(train_freq.frequency) * model.n_envs
    return model.n_envs


def agent_actions(
    model: BaseAlgorithm, scenes: Sequence[HeldOutScene], k: int = MAX_PROPOSALS, seed: int = 0
) -> list[np.ndarray]:
    """``(k, 3)`` ranked actions per held-out scene from an SB3 agent: rank 1 is the deterministic action (the
    mode of the policy's distribution), ranks 2..k are sampled from the distribution (for a deterministic policy,
    e.g. TD3's, they equal rank 1). Sampling is seeded per scene from
    :func:`learners.evaluation.closed_loop.policy_rng` and leaves torch's global generator as it was."""
    out = []
    for scene in scenes:
        best, _ = model.predict(scene.observation, deterministic=True)
        rows = [np.asarray(best, dtype=np.float32).reshape(3)]
        if k > 1:
            torch_seed = int(policy_rng(seed, scene).integers(2**63))
            with torch.random.fork_rng(devices=[]):
                torch.manual_seed(torch_seed)
                sampled, _ = model.predict(np.repeat(scene.observation[None], k - 1, axis=0), deterministic=False)
            rows.extend(np.asarray(sampled, dtype=np.float32).reshape(k - 1, 3))
        # SB3 clips a Gaussian policy's samples to the Box in float32; keep them exactly inside it.
        out.append(np.clip(np.stack(rows), -1.0, 1.0))
    return out


def uniform_random_policy(observation: np.ndarray, info: Mapping[str, Any], rng: np.random.Generator) -> np.ndarray:
    """The random policy: an action uniform in [-1, 1]^3 (a ``grasp_env.collection.policies``-style callable)."""
    return rng.uniform(-1.0, 1.0, size=3).astype(np.float32)


def scores_record(outcomes: Sequence[Any], objects: Sequence[str], k: int) -> dict[str, Any]:
    """Mean success@1..k over objects (unweighted) and the per-object table of :func:`per_object_scores`."""
    table = per_object_scores(outcomes, k, objects)
    return {
        **{f"success@{j}": mean_success_at(table, j, objects) for j in range(1, k + 1)},
        "eval_trials": int(sum(o.trials for o in outcomes)),
        "per_object": table,
    }


def evaluate_agent(
    model: BaseAlgorithm, runner: TrialRunner, scenes: Sequence[HeldOutScene], k: int = MAX_PROPOSALS, seed: int = 0
) -> dict[str, Any]:
    """Closed-loop success@1..k of an SB3 agent on held-out scenes (see :func:`agent_actions`)."""
    objects = list(dict.fromkeys(s.object_name for s in scenes))
    return scores_record(runner.run(scenes, agent_actions(model, scenes, k, seed), k), objects, k)


def evaluate_random_policy(
    runner: TrialRunner, scenes: Sequence[HeldOutScene], k: int = MAX_PROPOSALS, seed: int = 0
) -> dict[str, Any]:
    """Closed-loop success@1..k of :func:`uniform_random_policy` on held-out scenes."""
    objects = list(dict.fromkeys(s.object_name for s in scenes))
    return scores_record(runner.run(scenes, policy_actions(uniform_random_policy, scenes, k, seed), k), objects, k)


class BudgetEvaluationCallback(BaseCallback):
    """Evaluates the agent (:func:`evaluate_agent`) at each budget of ``budgets`` (trials) on the last policy that
    has spent at most that many trials, i.e. after that policy's update. Appends a row per budget to
    ``<output_dir>/evaluations.csv`` and a record to ``self.records``, logs ``eval/success@j`` (to TensorBoard
    too when it is on) and saves the agent as ``<output_dir>/checkpoints/budget_<b>.zip``.

    :param scenes: the held-out scenes (:func:`learners.evaluation.closed_loop.make_heldout_scenes`).
    :param runner: the :class:`learners.evaluation.closed_loop.TrialRunner` that executes the grasps.
    """

    def __init__(
        self,
        budgets: Sequence[int],
        scenes: Sequence[HeldOutScene],
        runner: TrialRunner,
        k: int,
        output_dir: str | Path,
        policy_seed: int = 0,
    ) -> None:
        super().__init__()
        self.pending = sorted(int(b) for b in budgets)
        self.scenes, self.runner, self.k = list(scenes), runner, int(k)
        self.output_dir = Path(output_dir)
        self.policy_seed = int(policy_seed)
        self.records: list[dict[str, Any]] = []
        self.eval_seconds = 0.0
        self._cycle = 1
        self._started = 0.0

    def _on_training_start(self) -> None:
        self._cycle = trials_per_cycle(self.model)
        self._started = time.perf_counter()

    def _on_step(self) -> bool:
        return True

    def _on_rollout_start(self) -> None:
        # The previous cycle's update is done here; the next cycle would spend more than the budgets below.
        spent = self.model.num_timesteps
        due = [b for b in self.pending if spent + self._cycle > b]
        if due:
            self._evaluate(due)

    def _on_training_end(self) -> None:
        if self.pending:
            self._evaluate(list(self.pending))

    def _evaluate(self, budgets: list[int]) -> None:
        started = time.perf_counter()
        train_seconds = started - self._started - self.eval_seconds
        result = evaluate_agent(self.model, self.runner, self.scenes, self.k, self.policy_seed)
        seconds = time.perf_counter() - started
        self.eval_seconds += seconds
        (self.output_dir / "checkpoints").mkdir(parents=True, exist_ok=True)
        for budget in budgets:
            self.pending.remove(budget)
            record = {
                "budget": budget,
                "trials": int(self.model.num_timesteps),
                "train_seconds": train_seconds,
                "eval_seconds": seconds,
                **result,
            }
            self.records.append(record)
            self._append_csv(record)
            self.model.save(self.output_dir / "checkpoints" / f"budget_{budget}.zip")
        for j in range(1, self.k + 1):
            self.logger.record(f"eval/success@{j}", result[f"success@{j}"])
        self.logger.dump(self.model.num_timesteps)

    def _append_csv(self, record: Mapping[str, Any]) -> None:
        path = self.output_dir / "evaluations.csv"
        row = {key: value for key, value in record.items() if key != "per_object"}
        for name, values in record["per_object"].items():
            row.update({f"{name}/success@{j + 1}": v for j, v in enumerate(values["success_at"])})
        new = not path.exists()
        with open(path, "a", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=list(row))
            if new:
                writer.writeheader()
            writer.writerow(row)
