"""Closed-loop evaluation of grasp policies in GraspTuple-v0 on held-out scenes, and continual-learning metrics.

Held-out scenes come from their own seed stream (:func:`heldout_seed`), checked disjoint from the training files
(:func:`check_disjoint`). A policy's ranked actions are tried on the restored scene until a success or ``k``
attempts (:class:`TrialRunner`, on a worker pool; outcomes depend on the seeds only). Scores: :func:`success_at_k`
with :func:`wilson_interval`; :func:`continual_metrics` over ``R[i][j]``. The procedure: docs/design/evaluation.md.
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from grasp_env.collection.pool import DriveStats, EnvCache, EnvSpec, Retry, WorkerPool, run_all
from grasp_env.collection.workers import check_backend, open_pool
from grasp_env.conventions import QUALIFIED_ENV_ID
from grasp_env.seeds import HELDOUT_TAG, POLICY_TAG, reset_seed
from grasp_env.validate import check_int

if TYPE_CHECKING:
    from learners.model.network import GraspNet

#: The paper's number of proposals tried per scene.
MAX_PROPOSALS = 4
#: z of the two-sided 95% normal interval.
Z_95 = 1.959963984540054
#: Recorded for a rank the policy could not propose (e.g. it found no object): counts as a failure, no trial.
NO_PROPOSAL = "no_proposal"


# ----------------------------------------------------------------------------------------------------
# Seeds and held-out scenes


def object_key(name: str) -> int:
    """A stable 64-bit integer for an object name (for seed sequences; independent of any object list)."""
    if not isinstance(name, str) or not name:
        raise TypeError(f"object name: expected a non-empty str, got {name!r}")
    return int.from_bytes(hashlib.sha256(name.encode("utf-8")).digest()[:8], "little")


def heldout_seed(seed: int, object_name: str, number: int) -> int:
    """The env reset seed (an int in [0, 2^63)) of held-out scene ``number`` of ``object_name``."""
    check_int("seed", seed, 0)
    check_int("number", number, 0)
    return reset_seed(np.random.SeedSequence([int(seed), HELDOUT_TAG, object_key(object_name), int(number)]))


def heldout_seeds(seed: int, objects: Sequence[str], scenes_per_object: int) -> dict[str, list[int]]:
    """Per object, the reset seeds of its ``scenes_per_object`` held-out scenes."""
    check_int("scenes_per_object", scenes_per_object, 1)
    return {name: [heldout_seed(seed, name, k) for k in range(scenes_per_object)] for name in objects}


def check_disjoint(heldout: Iterable[int], training: Iterable[int], what: str = "seeds") -> None:
    """Raise ValueError naming the overlap if any held-out value is also a training value."""
    overlap = sorted({int(s) for s in heldout} & {int(s) for s in training})
    if overlap:
        raise ValueError(
            f"held-out {what} overlap the training {what}: {overlap[:5]}"
            f"{' ...' if len(overlap) > 5 else ''} ({len(overlap)} in common)"
        )


def store_scene_keys(paths: Iterable[str | Path]) -> tuple[np.ndarray, set[tuple]]:
    """The env reset seeds of the scenes stored in the training files, and their (object, position) poses,
    read from the store's ``/scenes/seed`` and ``/scenes/scene`` (schema v1)."""
    import h5py

    from grasp_env.store import GraspDataset

    seeds, poses = [], set()
    for path in paths:
        with GraspDataset(path):  # validates the file
            pass
        with h5py.File(path, "r") as f:
            seeds.append(np.asarray(f["/scenes/seed"][:], dtype=np.int64))
            for raw in f["/scenes/scene"][:]:
                poses.add(scene_pose_key(json.loads(raw.decode("utf-8"))))
    return (np.concatenate(seeds) if seeds else np.zeros(0, np.int64)), poses


def scene_pose_key(scene: Mapping[str, Any]) -> tuple:
    """A hashable key of a scene's object and pose (to compare scenes, not only seeds)."""
    return (scene.get("object"), *np.round(np.asarray(scene.get("position", []), dtype=np.float64), 9).tolist())


@dataclass
class HeldOutScene:
    """A held-out scene: its object, number among the object's scenes, reset seed, the env's scene dict
    (for replay) and what the camera sees (the env's observation (H, W, 4) uint8 and reset info fields)."""

    object_name: str
    number: int
    seed: int
    scene: dict
    observation: np.ndarray
    depth: np.ndarray
    mask: np.ndarray
    intrinsics: np.ndarray
    extrinsics: np.ndarray

    @property
    def rgb(self) -> np.ndarray:
        return self.observation[..., :3]

    def info(self) -> dict[str, Any]:
        """The fields of the env's reset info that the policies read."""
        return {
            "scene": self.scene,
            "depth": self.depth,
            "mask": self.mask,
            "intrinsics": self.intrinsics,
            "extrinsics": self.extrinsics,
            "object": self.object_name,
        }


def make_env(env_kwargs: Mapping[str, Any], env_id: str = QUALIFIED_ENV_ID) -> Any:
    """``gymnasium.make(env_id, **env_kwargs)`` (the only way this package reaches the simulator), built as the
    workers of :class:`TrialRunner` build theirs."""
    return EnvSpec.of(env_id, env_kwargs).make()


def make_heldout_scenes(
    objects: Sequence[Any],
    scenes_per_object: int,
    seed: int,
    env_kwargs: Mapping[str, Any],
    env_id: str = QUALIFIED_ENV_ID,
) -> list[HeldOutScene]:
    """Sample the held-out scenes (object by object, each with its own env of that one object): scene
    ``k`` of an object is ``reset(seed=heldout_seed(seed, key, k))`` with the object's stable key (the env's
    ``object_names``: grasp_env.objects.object_key), which is also the scenes' ``object_name``."""
    if "objects" in env_kwargs:
        raise ValueError("env_kwargs: leave out 'objects' (each object gets its own env here)")
    scenes = []
    for entry in objects:
        env = make_env({**env_kwargs, "objects": [entry]}, env_id)
        try:
            (name,) = env.unwrapped.object_names
            for number, env_seed in enumerate(heldout_seeds(seed, [name], scenes_per_object)[name]):
                observation, info = env.reset(seed=env_seed)
                scenes.append(
                    HeldOutScene(
                        object_name=name,
                        number=number,
                        seed=env_seed,
                        scene=info["scene"],
                        observation=observation,
                        depth=info["depth"],
                        mask=info["mask"],
                        intrinsics=info["intrinsics"],
                        extrinsics=info["extrinsics"],
                    )
                )
        finally:
            env.close()
    return scenes


def check_heldout_against_training(scenes: Sequence[HeldOutScene], training_paths: Iterable[str | Path]) -> dict:
    """Raise ValueError if a held-out scene shares its reset seed or its object pose with a stored training
    scene; return the counts that were compared."""
    seeds, poses = store_scene_keys(training_paths)
    check_disjoint([s.seed for s in scenes], seeds.tolist(), "reset seeds")
    shared = [s for s in scenes if scene_pose_key(s.scene) in poses]
    if shared:
        raise ValueError(
            f"held-out scenes {[(s.object_name, s.number) for s in shared[:5]]} have the same object "
            "pose as a training scene"
        )
    return {"heldout_scenes": len(scenes), "training_scenes": len(seeds), "shared_seeds": 0, "shared_poses": 0}


# ----------------------------------------------------------------------------------------------------
# Outcomes and scores


@dataclass
class SceneOutcome:
    """The trials on one held-out scene, in rank order (they stop after the first success)."""

    object_name: str
    number: int
    seed: int
    successes: list[bool] = field(default_factory=list)
    failure_reasons: list[str] = field(default_factory=list)

    @property
    def first_success(self) -> int | None:
        """The rank (1-based) of the first successful proposal, or None."""
        return self.successes.index(True) + 1 if True in self.successes else None

    @property
    def trials(self) -> int:
        """Grasp trials executed (ranks without a proposal are not trials)."""
        return sum(reason != NO_PROPOSAL for reason in self.failure_reasons)

    def to_dict(self) -> dict[str, Any]:
        return {
            "object": self.object_name,
            "number": self.number,
            "seed": self.seed,
            "successes": list(self.successes),
            "failure_reasons": list(self.failure_reasons),
        }

    @classmethod
    def from_dict(cls, values: Mapping[str, Any]) -> SceneOutcome:
        return cls(
            values["object"],
            int(values["number"]),
            int(values["seed"]),
            [bool(s) for s in values["successes"]],
            [str(r) for r in values["failure_reasons"]],
        )


def first_success_ranks(outcomes: Sequence[SceneOutcome]) -> np.ndarray:
    """Per scene, the rank of its first success, 0 for none (int64)."""
    return np.array([o.first_success or 0 for o in outcomes], dtype=np.int64)


def success_at_k(ranks: Sequence[int] | np.ndarray, k_max: int = MAX_PROPOSALS) -> np.ndarray:
    """success@1..k_max (float64, shape (k_max,)) from the first-success ranks (1-based, 0 = none)."""
    ranks = np.asarray(ranks, dtype=np.int64).reshape(-1)
    check_int("k_max", k_max, 1)
    if len(ranks) == 0:
        raise ValueError("success@k of zero scenes is undefined")
    if (ranks < 0).any():
        raise ValueError(f"ranks must be >= 0 (0 = no success), got {ranks[ranks < 0][:5].tolist()}")
    hit = ranks > 0
    return np.array([np.mean(hit & (ranks <= k)) for k in range(1, k_max + 1)], dtype=np.float64)


def wilson_interval(successes: int, n: int, z: float = Z_95) -> tuple[float, float]:
    """The Wilson score interval of a binomial proportion ``successes / n`` (95% by default)."""
    if n < 1 or not 0 <= successes <= n:
        raise ValueError(f"need 0 <= successes <= n and n >= 1, got successes={successes!r}, n={n!r}")
    p = successes / n
    denominator = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / denominator
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denominator
    # The bounds are exactly 0 at p = 0 and 1 at p = 1; say so instead of leaving rounding residue.
    return (0.0 if successes == 0 else centre - half), (1.0 if successes == n else centre + half)


def per_object_scores(
    outcomes: Sequence[SceneOutcome], k_max: int = MAX_PROPOSALS, objects: Sequence[str] | None = None
) -> dict[str, dict[str, Any]]:
    """Per object (in ``objects`` order, default: first appearance): ``n`` scenes, ``success_at`` (k = 1..k_max),
    ``successes`` counts, ``ci95`` Wilson intervals per k, ``trials`` executed and the failure reasons of the
    executed trials."""
    names = list(objects) if objects is not None else list(dict.fromkeys(o.object_name for o in outcomes))
    table = {}
    for name in names:
        group = [o for o in outcomes if o.object_name == name]
        if not group:
            raise ValueError(f"no outcomes for object {name!r}")
        ranks = first_success_ranks(group)
        counts = [int(np.sum((ranks > 0) & (ranks <= k))) for k in range(1, k_max + 1)]
        reasons: dict[str, int] = {}
        for o in group:
            for r in o.failure_reasons:
                reasons[r] = reasons.get(r, 0) + 1
        table[name] = {
            "n": len(group),
            "success_at": success_at_k(ranks, k_max).tolist(),
            "successes": counts,
            "ci95": [list(wilson_interval(c, len(group))) for c in counts],
            "trials": int(sum(o.trials for o in group)),
            "outcomes": dict(sorted(reasons.items())),
        }
    return table


def table_objects(table: Mapping[str, Any]) -> list[str]:
    """The object names of a :func:`per_object_scores` table (keys starting with ``_`` are annotations)."""
    return [name for name in table if not name.startswith("_")]


def mean_success_at(table: Mapping[str, Mapping[str, Any]], k: int, objects: Sequence[str] | None = None) -> float:
    """The unweighted mean over objects of success@k."""
    names = list(objects) if objects is not None else table_objects(table)
    return float(np.mean([table[name]["success_at"][k - 1] for name in names]))


# ----------------------------------------------------------------------------------------------------
# Policies -> ranked actions per scene


def network_actions(
    model: GraspNet,
    scenes: Sequence[HeldOutScene],
    k: int = MAX_PROPOSALS,
    batch_size: int = 64,
    symmetries: bool = False,
    min_distance_px: float = 0.0,
    min_angle: float = math.inf,
) -> list[np.ndarray]:
    """The network's ``k`` most confident proposals per scene as env actions ``(k, 3)`` (eval mode); see
    :meth:`learners.model.network.GraspNet.propose` for ``symmetries`` (test-time augmentation), ``min_distance_px``
    and ``min_angle`` (proposals that are distinct grasps)."""
    from learners.model.network import proposals_to_actions

    actions: list[np.ndarray] = []
    for start in range(0, len(scenes), batch_size):
        batch = scenes[start : start + batch_size]
        rgb = np.stack([s.rgb for s in batch])
        depth = np.stack([s.depth for s in batch])
        for proposals in model.propose_rgbd(
            rgb, depth, top_k=k, symmetries=symmetries, min_distance_px=min_distance_px, min_angle=min_angle
        ):
            actions.append(proposals_to_actions(proposals, model.config.image_size))
    return actions


def policy_rng(seed: int, scene: HeldOutScene) -> np.random.Generator:
    """The generator a random policy uses on ``scene`` (from the evaluation seed and the scene's identity)."""
    return np.random.default_rng(
        np.random.SeedSequence([int(seed), POLICY_TAG, object_key(scene.object_name), scene.number])
    )


def policy_actions(
    policy: Callable[[np.ndarray, Mapping[str, Any], np.random.Generator], np.ndarray],
    scenes: Sequence[HeldOutScene],
    k: int,
    seed: int,
) -> list[np.ndarray]:
    """``k`` actions per scene from a ``grasp_env.collection.policies`` policy (``policy(observation, info, rng)``),
    each drawn in turn from the scene's :func:`policy_rng`. A policy that finds no object gives no action
    (``grasp_env.collection.policies.NoObjectFoundError``); its ranks then count as failures without a trial."""
    from grasp_env.collection.policies import NoObjectFoundError

    out = []
    for scene in scenes:
        rng = policy_rng(seed, scene)
        rows = []
        for _ in range(k):
            try:
                rows.append(np.asarray(policy(scene.observation, scene.info(), rng), dtype=np.float32))
            except NoObjectFoundError:
                break
        out.append(np.array(rows, dtype=np.float32).reshape(-1, 3))
    return out


# ----------------------------------------------------------------------------------------------------
# Running trials


def run_scene_trials(
    env: Any, scene: Mapping[str, Any], actions: np.ndarray, k: int, stop_at_success: bool = True
) -> tuple[list[bool], list[str]]:
    """Try ``actions`` in order on the restored ``scene`` (each on a fresh replay) until a success (if
    ``stop_at_success``) or ``k`` ranks; ranks beyond the given actions are recorded as :data:`NO_PROPOSAL`."""
    successes, reasons = [], []
    for rank in range(k):
        if rank >= len(actions):
            successes.append(False)
            reasons.append(NO_PROPOSAL)
            continue
        env.reset(options={"scene": scene})
        _, _, _, _, info = env.step(np.asarray(actions[rank], dtype=np.float32))
        successes.append(bool(info["is_success"]))
        reasons.append(str(info["failure_reason"]))
        if stop_at_success and successes[-1]:
            break
    return successes, reasons


@dataclass(frozen=True)
class SceneTrialsJob:
    """The evaluation's job for :mod:`grasp_env.collection.workers`:
    ``job(envs, (scene, actions, k, stop_at_success))`` is :func:`run_scene_trials` on the worker's env of ``env``."""

    env: EnvSpec

    def __call__(self, envs: EnvCache, item: tuple[dict, np.ndarray, int, bool]) -> tuple[list[bool], list[str]]:
        scene, actions, k, stop_at_success = item
        with envs.for_scene(self.env) as env:  # made anew for a scene of several objects: EnvCache.for_scene
            return run_scene_trials(env, scene, actions, k, stop_at_success)


class TrialRunner:
    """Executes ranked actions on held-out scenes on a pool of env workers (:mod:`grasp_env.collection.workers`).

    :param env_kwargs: the env's arguments (``objects`` must hold every object of the scenes to run).
    :param workers: env workers, each with its own env (0: in this process).
    :param env_id: the Gymnasium id (tests use scripted envs).
    :param backend: ``local`` (processes) or ``ray`` (actors on a Ray cluster); ``address``: the cluster to join.
    :param pool: an open pool to run on instead (e.g. another runner's, for another env: its workers keep an env
        per env spec); this runner does not close it.

    Use as a context manager; one runner (one pool, started on the first :meth:`run`) serves any number of
    :meth:`run` calls. ``retries`` lists the scenes its pool ran again after a worker died; ``stats`` what the
    runs cost.
    """

    def __init__(
        self,
        env_kwargs: Mapping[str, Any],
        workers: int = 0,
        env_id: str = QUALIFIED_ENV_ID,
        backend: str = "local",
        address: str | None = None,
        pool: WorkerPool | None = None,
    ) -> None:
        check_int("workers", workers, 0)
        check_backend(backend, address, workers)
        self.env_kwargs = dict(env_kwargs)
        self.workers = workers
        self.env_id = env_id
        self.backend = backend
        self.address = address
        self.job = SceneTrialsJob(EnvSpec.of(env_id, self.env_kwargs))
        self.trials_run = 0
        self.stats = DriveStats()
        self._pool = pool
        self._owns_pool = pool is None
        self._retries_before_close: list[Retry] = []

    def __enter__(self) -> TrialRunner:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    def close(self) -> None:
        """Stop the workers and close their envs (unless the pool was given)."""
        if self._pool is not None and self._owns_pool:
            self._retries_before_close = list(self._pool.retries)
            self._pool.close()
            self._pool = None

    @property
    def pool(self) -> WorkerPool:
        """The runner's pool of workers (started on first use)."""
        if self._pool is None:
            self._pool = open_pool(self.workers, self.backend, self.address)
        return self._pool

    @property
    def retries(self) -> list[Retry]:
        return list(self._pool.retries) if self._pool is not None else list(self._retries_before_close)

    def run(
        self,
        scenes: Sequence[HeldOutScene],
        actions: Sequence[np.ndarray],
        k: int = MAX_PROPOSALS,
        stop_at_success: bool = True,
    ) -> list[SceneOutcome]:
        """The outcome of each scene's ranked ``actions`` (``(m, 3)`` each, m may be < k), in scene order."""
        if len(scenes) != len(actions):
            raise ValueError(f"got {len(scenes)} scenes but {len(actions)} action lists")
        items = [
            (scene.scene, np.asarray(acts, dtype=np.float32).reshape(-1, 3)[:k], k, stop_at_success)
            for scene, acts in zip(scenes, actions)
        ]
        labels = [f"held-out scene {s.number} of {s.object_name!r}" for s in scenes]
        results, stats = run_all(self.pool, self.job, items, labels)
        self.stats.add(stats)
        outcomes = [SceneOutcome(s.object_name, s.number, s.seed, *result) for s, result in zip(scenes, results)]
        self.trials_run += sum(o.trials for o in outcomes)
        return outcomes


def proposal_options(
    symmetries: bool = False, min_distance_px: float = 0.0, min_angle_deg: float | None = None
) -> dict[str, Any]:
    """The proposal keyword arguments of :func:`evaluate_network` from their user-facing form (``min_angle_deg``
    None: distance alone), ValueError naming a value out of range."""
    if min_distance_px < 0.0:
        raise ValueError(f"min_distance_px: expected >= 0 pixels, got {min_distance_px}")
    if min_angle_deg is not None and not 0.0 < min_angle_deg <= 90.0:
        raise ValueError(f"min_angle_deg: expected None or a value in (0, 90] degrees, got {min_angle_deg}")
    angle = math.inf if min_angle_deg is None else math.radians(min_angle_deg)
    return {"symmetries": bool(symmetries), "min_distance_px": float(min_distance_px), "min_angle": angle}


def evaluate_network(
    runner: TrialRunner,
    model: GraspNet,
    scenes: Sequence[HeldOutScene],
    k: int = MAX_PROPOSALS,
    symmetries: bool = False,
    min_distance_px: float = 0.0,
    min_angle: float = math.inf,
) -> list[SceneOutcome]:
    """Closed-loop top-k evaluation of a network on ``scenes`` (the proposal options: :func:`network_actions`)."""
    actions = network_actions(
        model, scenes, k, symmetries=symmetries, min_distance_px=min_distance_px, min_angle=min_angle
    )
    return runner.run(scenes, actions, k)


# ----------------------------------------------------------------------------------------------------
# Continual-learning metrics


def continual_metrics(matrix: np.ndarray, learned_at: Sequence[int]) -> dict[str, Any]:
    """Metrics of a continual-learning matrix ``R`` (T tasks x J objects; ``R[i][j]`` the score on object j
    after task i; entries before an object is learned may be NaN) given the task that teaches each object.

    * ``average_final``: mean over objects of ``R[T-1][j]``.
    * ``backward_transfer`` (Lopez-Paz and Ranzato, 2017): mean over objects learned before the last task of
      ``R[T-1][j] - R[t_j][j]``: negative is forgetting, positive is improvement.
    * ``forgetting`` (Chaudhry et al., 2018), per object learned before the last task:
      ``max_{t_j <= i < T-1} R[i][j] - R[T-1][j]``, the drop from the best score the object ever had to
      its final one (>= 0 where the final score is not the best); ``average_forgetting`` and
      ``max_forgetting`` over those objects.
    * ``learning_accuracy`` (Riemer et al., 2019): mean over objects of ``R[t_j][j]``, the score right after
      the object's own task. Low forgetting means little unless the objects were learned in the first place.
    * ``learning_gain``, per object taught by a later task (``t_j >= 1``) whose score was also measured before
      that task: ``R[t_j][j] - R[t_j - 1][j]``, what its own task added; ``average_learning_gain`` over them.
    """
    matrix = np.asarray(matrix, dtype=np.float64)
    if matrix.ndim != 2:
        raise ValueError(f"matrix: expected a (tasks, objects) array, got shape {matrix.shape}")
    tasks, objects = matrix.shape
    task_of = np.asarray(learned_at, dtype=np.int64)
    if task_of.shape != (objects,) or (task_of < 0).any() or (task_of >= tasks).any():
        raise ValueError(f"learned_at: expected {objects} task indices in [0, {tasks}), got {task_of.tolist()}")
    for j in range(objects):
        column = matrix[task_of[j] :, j]
        if not np.isfinite(column).all():
            raise ValueError(f"matrix column {j} has non-finite entries at or after its task {task_of[j]}")
    final = matrix[-1]
    earlier = np.flatnonzero(task_of < tasks - 1)
    transfer = [final[j] - matrix[task_of[j], j] for j in earlier]
    forgetting = {int(j): float(np.max(matrix[task_of[j] : tasks - 1, j]) - final[j]) for j in earlier}
    gain = {
        int(j): float(matrix[task_of[j], j] - matrix[task_of[j] - 1, j])
        for j in range(objects)
        if task_of[j] >= 1 and np.isfinite(matrix[task_of[j] - 1, j])
    }
    return {
        "average_final": float(np.mean(final)),
        "backward_transfer": float(np.mean(transfer)) if transfer else float("nan"),
        "forgetting": forgetting,
        "average_forgetting": float(np.mean(list(forgetting.values()))) if forgetting else float("nan"),
        "max_forgetting": float(np.max(list(forgetting.values()))) if forgetting else float("nan"),
        "learning_accuracy": float(np.mean([matrix[task_of[j], j] for j in range(objects)])),
        "learning_gain": gain,
        "average_learning_gain": float(np.mean(list(gain.values()))) if gain else float("nan"),
    }
