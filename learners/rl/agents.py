"""Stable-Baselines3 agents on GraspTuple-v0: training within a budget of grasp trials and the memory of replay
buffers on images (the features extractor: :mod:`learners.rl.features`; evaluation: :mod:`learners.rl.evaluation`).

One grasp trial is one env step and one episode, so a trial budget is a step budget: :func:`train_agent` trains
whole update cycles within it. :func:`build_agent` refuses a replay buffer (:func:`replay_buffer_bytes`) above
``RLConfig.buffer_memory_gib`` or the memory available. For vector envs pass :data:`SAME_STEP_VECTOR_KWARGS`.
The arithmetic and the defaults' reasons: docs/design/rl_memory.md.
"""

from __future__ import annotations

import copy
import importlib
import inspect
import json
import time
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
from gymnasium import spaces
from gymnasium.vector import AutoresetMode
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback, CallbackList, CheckpointCallback
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.logger import configure
from stable_baselines3.common.noise import NormalActionNoise
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm
from stable_baselines3.common.on_policy_algorithm import OnPolicyAlgorithm
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecEnv

from grasp_env.conventions import QUALIFIED_ENV_ID
from grasp_env.errors import UserError
from grasp_env.outputs import claim_run_dir
from grasp_env.validate import check_choice, message
from learners.evaluation.closed_loop import (
    TrialRunner,
    check_disjoint,
    make_heldout_scenes,
)
from learners.rl.evaluation import BudgetEvaluationCallback, trials_per_cycle
from learners.rl.features import checkpoint_image_size, grasping_policy_kwargs
from learners.training.checks import remove_outputs

#: ``gymnasium.make_vec(..., vector_kwargs=SAME_STEP_VECTOR_KWARGS)``: every vector step is a grasp trial.
SAME_STEP_VECTOR_KWARGS = {"autoreset_mode": AutoresetMode.SAME_STEP}
#: Algorithms of stable-baselines3 with Box actions; sb3-contrib (in the rl extra) adds those of
#: :data:`CONTRIB_CANDIDATES` that have a ``CnnPolicy`` (TQC, TRPO; CrossQ and ARS have none).
SB3_ALGORITHMS = ("PPO", "A2C", "SAC", "TD3", "DDPG")
CONTRIB_CANDIDATES = ("TQC", "TRPO", "CrossQ", "ARS")
FEATURES = ("nature", "grasping")
VEC_ENVS: dict[str, type[SubprocVecEnv] | type[DummyVecEnv]] = {"subproc": SubprocVecEnv, "dummy": DummyVecEnv}

#: Per-algorithm defaults for one-step episodes on 2 cores (any key can be overridden by ``algo_kwargs``).
#: On-policy Gaussian policies start with std exp(-1), not SB3's 1, which would clip a third of each coordinate's
#: samples to the image border (docs/design/rl_memory.md).
ON_POLICY_DEFAULTS: dict[str, dict[str, Any]] = {
    "PPO": {"n_steps": 128, "batch_size": 64, "n_epochs": 4, "policy_kwargs": {"log_std_init": -1.0}},
    "A2C": {"n_steps": 32, "policy_kwargs": {"log_std_init": -1.0}},
    "TRPO": {"n_steps": 128, "batch_size": 64, "policy_kwargs": {"log_std_init": -1.0}},
}
OFF_POLICY_DEFAULTS: dict[str, Any] = {"learning_starts": 256, "batch_size": 64, "train_freq": 1, "gradient_steps": 1}
EXPLORATION_NOISE_STD = {"TD3": 0.3, "DDPG": 0.3}


# --------------------------------------------------------------------------------------------
# Algorithms
# --------------------------------------------------------------------------------------------


def _contrib_module() -> Any | None:
    try:
        return importlib.import_module("sb3_contrib")
    except ImportError:
        return None


def _contrib_algorithms() -> dict[str, type[BaseAlgorithm]]:
    contrib = _contrib_module()
    if contrib is None:
        return {}
    found = {}
    for name in CONTRIB_CANDIDATES:
        cls = getattr(contrib, name, None)
        if cls is not None and "CnnPolicy" in getattr(cls, "policy_aliases", {}):
            found[name] = cls
    return found


def _unusable_contrib_reason(name: str) -> str:
    """Why the sb3-contrib algorithm ``name`` (one of CONTRIB_CANDIDATES) cannot be used here."""
    contrib = _contrib_module()
    if contrib is None:
        return (
            f"algorithm {name!r} needs sb3-contrib, which is not installed (pip install sb3-contrib, or the rl extra)"
        )
    cls = getattr(contrib, name, None)
    if cls is None:
        return f"the installed sb3-contrib {getattr(contrib, '__version__', '')} has no algorithm {name!r}"
    policies = ", ".join(getattr(cls, "policy_aliases", {})) or "none"
    return (
        f"algorithm {name!r} of sb3-contrib has no CnnPolicy (its policies: {policies}), so it cannot learn from "
        "GraspTuple-v0's RGBD images"
    )


def available_algorithms() -> list[str]:
    """Names accepted by :func:`algorithm_class`: SB3's Box-action algorithms, plus sb3-contrib's when installed."""
    return [*SB3_ALGORITHMS, *_contrib_algorithms()]


def algorithm_class(name: str) -> type[BaseAlgorithm]:
    """The SB3 (or sb3-contrib) class called ``name`` (case-insensitive)."""
    import stable_baselines3

    upper = {n.upper(): n for n in SB3_ALGORITHMS}
    if name.upper() in upper:
        return getattr(stable_baselines3, upper[name.upper()])
    contrib = {n.upper(): cls for n, cls in _contrib_algorithms().items()}
    if name.upper() in contrib:
        return contrib[name.upper()]
    candidate = {n.upper(): n for n in CONTRIB_CANDIDATES}.get(name.upper())
    if candidate is not None:
        raise UserError(f"{_unusable_contrib_reason(candidate)}; the algorithms that work: {available_algorithms()}")
    raise UserError(f"unknown algorithm {name!r}; expected one of {available_algorithms()}")


#: The constructor arguments of an algorithm that :func:`build_agent` sets itself (not ``algo_kwargs``'s).
SET_BY_THE_CONFIG = ("policy", "env", "seed", "device", "verbose")


def check_algo_kwargs(algo: str, algo_kwargs: Any) -> dict[str, Any]:
    """``algo_kwargs`` checked to be keyword arguments that the constructor of algorithm ``algo`` takes.

    :returns: them as a dict.
    :raises UserError: for something else than a mapping, a key the constructor does not take, or one the config
        sets (:data:`SET_BY_THE_CONFIG`), naming the keys it takes.
    """
    if not isinstance(algo_kwargs, Mapping):
        raise UserError(message("algo_kwargs", "a mapping of keyword arguments of the algorithm", algo_kwargs))
    cls = algorithm_class(algo)
    parameters = inspect.signature(cls.__init__).parameters
    if any(p.kind is inspect.Parameter.VAR_KEYWORD for p in parameters.values()):
        return dict(algo_kwargs)
    taken = set(parameters) - {"self", *SET_BY_THE_CONFIG}
    refused = sorted(str(key) for key in algo_kwargs if key not in taken)
    if refused:
        shown = sorted(name for name in taken if not name.startswith("_"))
        own = (
            " (seed, device and verbose are RLConfig's own fields)"
            if {"seed", "device", "verbose"} & set(refused)
            else ""
        )
        raise UserError(
            message("algo_kwargs", f"keyword arguments of {cls.__name__} (some of {shown})", dict(algo_kwargs))
            + f": {cls.__name__} takes no {refused}{own}"
        )
    return dict(algo_kwargs)


# --------------------------------------------------------------------------------------------
def replay_buffer_bytes(
    buffer_size: int,
    observation_space: spaces.Box,
    action_space: spaces.Box,
    n_envs: int = 1,
    optimize_memory_usage: bool = True,
) -> int:
    """Bytes of SB3's ``ReplayBuffer`` arrays: observations (twice without ``optimize_memory_usage``), actions,
    rewards, dones and timeouts (float32), ``buffer_size // n_envs`` rows of ``n_envs``."""
    if buffer_size < 1 or n_envs < 1:
        raise ValueError(f"buffer_size and n_envs must be >= 1, got {buffer_size} and {n_envs}")
    rows = max(buffer_size // n_envs, 1) * n_envs
    observation = int(np.prod(observation_space.shape)) * np.dtype(observation_space.dtype).itemsize
    action_itemsize = 4 if np.dtype(action_space.dtype) == np.float64 else np.dtype(action_space.dtype).itemsize
    action = int(np.prod(action_space.shape)) * action_itemsize
    return rows * (observation * (1 if optimize_memory_usage else 2) + action + 3 * 4)


def box_space(space: spaces.Space, what: str) -> spaces.Box:
    """:returns: ``space``, an env's Box space (GraspTuple-v0's are; SB3's ``VecEnv`` types them as any space).
    :raises TypeError: for another kind of space, which has no fixed shape to size a buffer or noise by."""
    if not isinstance(space, spaces.Box):
        raise TypeError(f"the {what} space: expected a Box, got {space}")
    return space


def env_replay_buffer_bytes(buffer_size: int, image_size: int, optimize_memory_usage: bool = True) -> int:
    """:func:`replay_buffer_bytes` of GraspTuple-v0 at ``image_size`` (square RGBD uint8 images, 3 float32 actions).

    :param buffer_size: transitions held; ``optimize_memory_usage``: SB3's flag (False stores next observations).
    :returns: bytes (worked figures in docs/design/rl_memory.md)."""
    observations = spaces.Box(0, 255, (image_size, image_size, 4), np.uint8)
    return replay_buffer_bytes(
        buffer_size, observations, spaces.Box(-1.0, 1.0, (3,), np.float32), 1, optimize_memory_usage
    )


def available_memory_bytes() -> int | None:
    """The memory a new allocation can have without swapping: psutil's figure, else Linux's MemAvailable; None
    when neither is known."""
    try:
        import psutil
    except ImportError:
        try:
            with open("/proc/meminfo") as f:
                fields = dict(line.split(":", 1) for line in f if ":" in line)
            return int(fields["MemAvailable"].split()[0]) * 1024
        except (OSError, KeyError, ValueError):
            return None
    return int(psutil.virtual_memory().available)


# --------------------------------------------------------------------------------------------
# Configuration
# --------------------------------------------------------------------------------------------


@dataclass
class RLConfig:
    """One SB3 training run on GraspTuple-v0.

    :param algo: an algorithm of :func:`available_algorithms`.
    :param objects: the env's ``objects`` (names or set names).
    :param budget: grasp trials (env steps) the agent may spend.
    :param image_size: the env's image side; None: 64 for SB3's NatureCNN, the checkpoint's for Grasping Features.
    :param features: ``"nature"`` (SB3's CnnPolicy default) or ``"grasping"`` (:class:`GraspFeaturesExtractor`).
    :param checkpoint: the GraspNet checkpoint for ``features="grasping"``.
    :param fine_tune: train the Grasping-Features CNN too (default: frozen).
    :param n_envs: env workers; ``vec_env``: ``"subproc"`` (one process each) or ``"dummy"`` (in this process).
    :param seed: worker ``i`` resets first with ``seed + i``; the agent's torch seed.
    :param buffer_size: replay buffer transitions (off-policy); None: the whole budget.
    :param buffer_memory_gib: the most memory a replay buffer may take.
    :param eval_at: budgets (trials) at which to evaluate; None: the budget only.
    :param eval_scenes: held-out scenes per object; ``eval_attempts``: k of success@k.
    :param eval_seed: seed of the held-out scenes (:func:`learners.evaluation.closed_loop.heldout_seed`; disjoint
        from training).
    :param eval_workers: processes of the evaluation's :class:`learners.evaluation.closed_loop.TrialRunner` (0: in
        this one).
    :param checkpoint_every: save the agent every this many trials (None: only at the end).
    :param log_every: write SB3's training log (``logs/progress.csv``) about every this many trials.
    :param num_threads: torch threads of the learner (None: torch's default). 1 by default: the env workers
        have the other cores (docs/design/rl_memory.md).
    :param algo_kwargs: extra keyword arguments of the algorithm (override the defaults).
    """

    algo: str = "PPO"
    objects: str | list[str] = "simple"
    budget: int = 11000
    image_size: int | None = None
    robot: str = "gripper"
    features: str = "nature"
    checkpoint: str | None = None
    fine_tune: bool = False
    features_dim: int = 256
    n_envs: int = 2
    vec_env: str = "subproc"
    seed: int = 0
    buffer_size: int | None = None
    buffer_memory_gib: float = 16.0
    eval_at: list[int] | None = None
    eval_scenes: int = 20
    eval_attempts: int = 4
    eval_seed: int = 0
    eval_workers: int = 0
    checkpoint_every: int | None = None
    log_every: int = 256
    output_dir: str = "runs/sb3/default"
    tensorboard: bool = True
    num_threads: int | None = 1
    device: str = "auto"
    verbose: int = 0
    algo_kwargs: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        from grasp_env.objects import resolve_objects  # (pybullet: imported when a config is made, not with rl)

        self.algo_kwargs = check_algo_kwargs(self.algo, self.algo_kwargs)  # the name too
        resolve_objects(self.objects)  # an unknown name here, not as a dead env worker later
        check_choice("features", self.features, FEATURES)
        if self.features == "grasping":
            if not self.checkpoint:
                raise ValueError("features='grasping' needs a GraspNet checkpoint")
            size = checkpoint_image_size(self.checkpoint)
            if size[0] != size[1]:
                raise ValueError(f"the checkpoint's image size {size} is not square; the env needs a square image")
            if self.image_size is None:
                self.image_size = size[0]
            elif (self.image_size, self.image_size) != size:
                raise ValueError(f"image_size {self.image_size} differs from the checkpoint's {size}")
        elif self.image_size is None:
            self.image_size = 64
        check_choice("vec_env", self.vec_env, sorted(VEC_ENVS))
        for name in ("budget", "n_envs", "eval_scenes", "eval_attempts", "features_dim", "log_every"):
            if int(getattr(self, name)) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
        if self.eval_workers < 0:
            raise ValueError(f"eval_workers must be >= 0, got {self.eval_workers}")
        if self.seed < 0 or self.eval_seed < 0:
            raise ValueError(f"seed and eval_seed must be >= 0, got {self.seed} and {self.eval_seed}")
        if self.eval_at is not None:
            self.eval_at = sorted(int(b) for b in self.eval_at)
            if not self.eval_at or self.eval_at[0] < 1 or self.eval_at[-1] > self.budget:
                raise ValueError(f"eval_at must be budgets in [1, budget={self.budget}], got {self.eval_at}")
        if self.buffer_size is not None and self.buffer_size < 1:
            raise ValueError(f"buffer_size must be >= 1 or None, got {self.buffer_size}")
        if self.checkpoint_every is not None and self.checkpoint_every < 1:
            raise ValueError(f"checkpoint_every must be >= 1 trials or None, got {self.checkpoint_every}")

    @property
    def env_kwargs(self) -> dict[str, Any]:
        """The keyword arguments of ``gym.make(QUALIFIED_ENV_ID, ...)``."""
        objects = self.objects if isinstance(self.objects, str) else list(self.objects)
        assert self.image_size is not None, "__post_init__ sets the image size"
        return {"objects": objects, "robot": self.robot, "image_size": int(self.image_size), "render_mode": None}

    def to_dict(self) -> dict[str, Any]:
        return json.loads(json.dumps(asdict(self), default=str))


# --------------------------------------------------------------------------------------------
# Building and training
# --------------------------------------------------------------------------------------------


def make_training_env(config: RLConfig) -> VecEnv:
    """``n_envs`` monitored GraspTuple-v0 envs (SubprocVecEnv or DummyVecEnv); worker ``i`` first resets with
    ``seed + i`` and then draws its scenes from that stream."""
    return make_vec_env(
        QUALIFIED_ENV_ID,
        n_envs=config.n_envs,
        seed=config.seed,
        env_kwargs=config.env_kwargs,
        vec_env_cls=VEC_ENVS[config.vec_env],
    )


def algorithm_kwargs(config: RLConfig, env: VecEnv) -> dict[str, Any]:
    """The keyword arguments :func:`build_agent` passes to the algorithm: the defaults for one-step episodes,
    the replay buffer settings and the features extractor, then ``config.algo_kwargs``."""
    cls = algorithm_class(config.algo)
    kwargs: dict[str, Any] = {}
    if issubclass(cls, OnPolicyAlgorithm):
        kwargs.update(copy.deepcopy(ON_POLICY_DEFAULTS.get(cls.__name__, {})))
    elif issubclass(cls, OffPolicyAlgorithm):
        kwargs.update(OFF_POLICY_DEFAULTS)
        kwargs.update(
            buffer_size=config.buffer_size or config.budget,
            optimize_memory_usage=True,
            replay_buffer_kwargs={"handle_timeout_termination": False},
        )
        if cls.__name__ in EXPLORATION_NOISE_STD:
            dim = int(np.prod(box_space(env.action_space, "action").shape))
            kwargs["action_noise"] = NormalActionNoise(np.zeros(dim), np.full(dim, EXPLORATION_NOISE_STD[cls.__name__]))
    extra = dict(config.algo_kwargs)
    features: dict[str, Any] = {}
    if config.features == "grasping":
        assert config.checkpoint is not None, "RLConfig refuses grasping features without a checkpoint"
        features = grasping_policy_kwargs(config.checkpoint, config.fine_tune, config.features_dim)
    # policy_kwargs merge: the defaults', then the Grasping Features', then the caller's.
    policy_kwargs = {**kwargs.pop("policy_kwargs", {}), **features, **extra.pop("policy_kwargs", {})}
    kwargs.update(extra)
    if policy_kwargs:
        kwargs["policy_kwargs"] = policy_kwargs
    return kwargs


def check_replay_memory(config: RLConfig, env: VecEnv, kwargs: Mapping[str, Any]) -> int | None:
    """Bytes of the replay buffer ``kwargs`` ask for (None for on-policy); a UserError when they exceed
    ``config.buffer_memory_gib`` or the memory available now (:func:`available_memory_bytes`)."""
    if "buffer_size" not in kwargs:
        return None
    observation_space = box_space(env.observation_space, "observation")
    buffer_size, optimize = int(kwargs["buffer_size"]), bool(kwargs.get("optimize_memory_usage", False))
    size = replay_buffer_bytes(
        buffer_size, observation_space, box_space(env.action_space, "action"), env.num_envs, optimize
    )
    limit = config.buffer_memory_gib * 2**30
    available = available_memory_bytes()
    if size > limit:
        over = f"buffer_memory_gib={config.buffer_memory_gib}"
    elif available is not None and size > available:
        over = f"the {available / 2**30:.1f} GiB of memory available"
    else:
        return size
    fits = int(min(limit, available if available is not None else limit) * buffer_size // size)
    raise UserError(
        f"a replay buffer of {buffer_size} transitions of {observation_space.shape} "
        f"{observation_space.dtype} takes {size / 2**30:.1f} GiB > {over}: lower buffer_size (at "
        f"most {fits} fit; default: the budget) or image_size"
        + ("" if optimize else ", or set optimize_memory_usage=True (half the memory)")
    )


def tensorboard_available() -> bool:
    try:
        importlib.import_module("torch.utils.tensorboard")
    except ImportError:
        return False
    return True


def build_agent(config: RLConfig, env: VecEnv) -> BaseAlgorithm:
    """The algorithm of ``config`` on ``env`` with a ``CnnPolicy``, its logger writing CSV (and TensorBoard
    when installed) under ``output_dir``."""
    cls = algorithm_class(config.algo)
    kwargs = algorithm_kwargs(config, env)
    check_replay_memory(config, env, kwargs)
    model = cls("CnnPolicy", env, seed=config.seed, device=config.device, verbose=config.verbose, **kwargs)
    formats = ["csv"] + (["tensorboard"] if config.tensorboard and tensorboard_available() else [])
    model.set_logger(configure(str(Path(config.output_dir) / "logs"), formats))
    return model


def usable_trials(budget: int, cycle: int) -> int:
    """The trials of the whole cycles that fit in ``budget``; ValueError when not even one fits."""
    if budget < cycle:
        raise ValueError(
            f"a budget of {budget} trials is below one training cycle ({cycle} trials): raise the "
            f"budget or lower n_steps / n_envs"
        )
    return budget // cycle * cycle


# --------------------------------------------------------------------------------------------
@dataclass
class TrainingResult:
    """What :func:`train_agent` did: the trials spent, the training wall time (without the evaluations), the
    training throughput in env steps/s (updates included) and the evaluations."""

    model_path: Path
    trials: int
    seconds: float
    steps_per_s: float
    evaluations: list[dict[str, Any]]
    replay_buffer_bytes: int | None


#: What :func:`train_agent` writes in its output folder; a folder holding a finished agent is never replaced
#: without ``overwrite``.
AGENT_OUTPUTS = ("config.json", "logs", "evaluations.csv", "checkpoints", "model.zip", "result.json")
FINISHED_AGENT_FILES = ("model.zip", "result.json")


def train_agent(config: RLConfig, overwrite: bool = False) -> TrainingResult:
    """Train ``config.algo`` on GraspTuple-v0 within ``config.budget`` trials (whole training cycles only), with
    the evaluations of :class:`BudgetEvaluationCallback` on held-out scenes and checkpoints.

    Writes to ``output_dir``: ``config.json``, ``logs/`` (SB3's ``progress.csv``, whose ``rollout/success_rate``
    is the training episodes' ``info["is_success"]``; TensorBoard when installed), ``evaluations.csv``,
    ``checkpoints/``, ``model.zip`` and ``result.json``.

    :param config: the agent, its env and its budget.
    :param overwrite: replace a finished agent in ``output_dir`` (its files in :data:`AGENT_OUTPUTS`; other files
        stay); without it such a folder is refused before any work.
    :returns: the trained agent's figures.
    :raises grasp_env.outputs.OutputExistsError: when ``output_dir`` holds a finished agent and not ``overwrite``.
    :raises grasp_env.outputs.OutputNotWritableError: when ``output_dir`` cannot be written.
    """
    output = claim_run_dir(config.output_dir, FINISHED_AGENT_FILES, overwrite, "a trained agent")
    remove_outputs(output, AGENT_OUTPUTS)  # an interrupted or replaced run's files, never mixed with this one's
    (output / "config.json").write_text(json.dumps(config.to_dict(), indent=2))
    if config.num_threads is not None:
        torch.set_num_threads(config.num_threads)
    env = make_training_env(config)
    env_kwargs = {k: v for k, v in config.env_kwargs.items() if k != "objects"}
    objects = list(env.get_attr("object_names")[0])
    scenes = make_heldout_scenes(objects, config.eval_scenes, config.eval_seed, env_kwargs)
    check_disjoint([s.seed for s in scenes], [config.seed + i for i in range(config.n_envs)], "reset seeds")
    runner = TrialRunner({**env_kwargs, "objects": objects}, workers=config.eval_workers)
    try:
        model = build_agent(config, env)
        cycle = trials_per_cycle(model)
        trials = usable_trials(config.budget, cycle)
        # SB3 counts log_interval in updates on-policy and in episodes (= trials here) off-policy.
        log_interval = max(config.log_every // cycle, 1) if isinstance(model, OnPolicyAlgorithm) else config.log_every
        budgets = config.eval_at or [config.budget]
        evaluation = BudgetEvaluationCallback(budgets, scenes, runner, config.eval_attempts, output, config.seed)
        callbacks: list[BaseCallback] = [evaluation]
        if config.checkpoint_every:
            callbacks.append(
                CheckpointCallback(
                    max(config.checkpoint_every // config.n_envs, 1),
                    str(output / "checkpoints"),
                    name_prefix=config.algo.lower(),
                )
            )
        started = time.perf_counter()
        model.learn(total_timesteps=trials, callback=CallbackList(callbacks), log_interval=log_interval)
        seconds = time.perf_counter() - started
        model_path = output / "model.zip"
        model.save(model_path)
        buffer = getattr(model, "replay_buffer", None)
        buffer_bytes = (
            None
            if buffer is None
            else int(
                sum(
                    getattr(buffer, name).nbytes
                    for name in ("observations", "next_observations", "actions", "rewards", "dones", "timeouts")
                    if getattr(buffer, name, None) is not None
                )
            )
        )
    finally:
        runner.close()
        env.close()
    train_seconds = seconds - evaluation.eval_seconds
    result = TrainingResult(
        model_path=model_path,
        trials=int(model.num_timesteps),
        seconds=train_seconds,
        steps_per_s=model.num_timesteps / max(train_seconds, 1e-9),
        evaluations=evaluation.records,
        replay_buffer_bytes=buffer_bytes,
    )
    (output / "result.json").write_text(json.dumps({**asdict(result), "model_path": str(model_path)}, indent=2))
    return result


# --------------------------------------------------------------------------------------------
# Throughput
# --------------------------------------------------------------------------------------------


def measure_env_throughput(
    env_kwargs: Mapping[str, Any], n_envs: int = 2, steps: int = 200, seed: int = 0, vec_env: str = "subproc"
) -> dict[str, float]:
    """Env steps/s of ``n_envs`` SB3 vector workers with uniform random actions (no learning): the ceiling of RL
    training throughput on this machine."""
    env = make_vec_env(
        QUALIFIED_ENV_ID, n_envs=n_envs, seed=seed, env_kwargs=dict(env_kwargs), vec_env_cls=VEC_ENVS[vec_env]
    )
    try:
        rng = np.random.default_rng(seed)
        env.reset()
        env.step(rng.uniform(-1, 1, (n_envs, 3)).astype(np.float32))  # workers warm
        rounds = max(steps // n_envs, 1)
        started = time.perf_counter()
        for _ in range(rounds):
            env.step(rng.uniform(-1, 1, (n_envs, 3)).astype(np.float32))
        seconds = time.perf_counter() - started
    finally:
        env.close()
    return {"n_envs": n_envs, "steps": rounds * n_envs, "seconds": seconds, "steps_per_s": rounds * n_envs / seconds}
