"""Stable-Baselines3 agents on GraspTuple-v0: training with a budget in grasp trials, the Grasping-Features
extractor, the closed-loop evaluation callback and the memory arithmetic of replay buffers on images.

One grasp trial is one env step and one episode (``terminated=True`` every step), so for RL the task is a
contextual bandit: the discount and bootstrapping play no part, a trial budget is a step budget.

**Budgets.** A training cycle is the trials an algorithm collects between two updates (on-policy:
``n_steps * n_envs``; off-policy: ``train_freq * n_envs``). :func:`train_agent` trains for the largest whole
number of cycles within the budget, so no trial is spent that the agent does not learn from and the budget is
never exceeded; the trials actually used are recorded. Evaluations at budget ``b`` run on the last policy
whose spent trials are ``<= b``.

**Replay buffers on images.** SB3 keeps ``buffer_size`` observations (and as many next observations unless
``optimize_memory_usage``). An episode here never truncates, so ``handle_timeout_termination`` is not needed
and ``optimize_memory_usage=True`` (next observation = the slot after; irrelevant anyway, every transition is
terminal) halves the memory. The default ``buffer_size`` is the whole budget: at 11,000 trials of 64 x 64 x 4
uint8 images that is 11,000 * 16,384 B = 180 MB, at 128 x 128 it is 721 MB; SB3's own default of 10^6 would be
65.5 GB at 128 x 128 (16.4 GB at 64 x 64). :func:`replay_buffer_bytes` computes the figure exactly and
:func:`build_agent` refuses a buffer above ``RLConfig.buffer_memory_gib`` (16 GiB: room on a 24 GiB machine
for the networks, the workers and the system).

**Gymnasium vector envs.** ``gymnasium.make_vec("GraspTuple-v0", num_envs=N, vectorization_mode="sync" or
"async")`` works. Gymnasium's vector envs take the autoreset mode from ``vector_kwargs`` (their default is
``NEXT_STEP``) and overwrite ``metadata["autoreset_mode"]`` with it, so a single env cannot declare its own.
With ``NEXT_STEP`` and one-step episodes every other step is a reset step (the action is ignored, the reward is
0, ``terminated`` is False): half the steps do no grasp. Pass
``vector_kwargs={"autoreset_mode": gymnasium.vector.AutoresetMode.SAME_STEP}`` instead: every step is a
grasp, the returned observation is already the next scene's and ``info["final_obs"]`` / ``info["final_info"]``
hold the terminal ones (see :data:`SAME_STEP_VECTOR_KWARGS`). SB3's own ``VecEnv`` resets in the same step.
"""

from __future__ import annotations

import copy
import csv
import importlib
import json
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import gymnasium as gym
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
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecEnv
from torch import nn

from grasp_env.collect_spec import CollectFn, CollectionSpec
from grasp_env.conventions import DEPTH_MAX, DEPTH_MIN, QUALIFIED_ENV_ID, SIMPLE_OBJECTS
from learners.evaluate import (MAX_PROPOSALS, HeldOutScene, TrialRunner, check_disjoint,
                               make_heldout_scenes, mean_success_at, per_object_scores, policy_actions, policy_rng)
from learners.model import load_backbone, load_checkpoint, preprocess_rgbd

#: ``gym.make`` id that imports ``grasp_env`` (and so registers the env) in any worker process.
#: ``gymnasium.make_vec(..., vector_kwargs=SAME_STEP_VECTOR_KWARGS)``: every vector step is a grasp trial.
SAME_STEP_VECTOR_KWARGS = {"autoreset_mode": AutoresetMode.SAME_STEP}
#: Algorithms of stable-baselines3 with Box actions; sb3-contrib adds those of :data:`CONTRIB_CANDIDATES`
#: that have a ``CnnPolicy`` when it is installed.
SB3_ALGORITHMS = ("PPO", "A2C", "SAC", "TD3", "DDPG")
CONTRIB_CANDIDATES = ("TQC", "TRPO", "CrossQ", "ARS")
FEATURES = ("nature", "grasping")
VEC_ENVS = {"subproc": SubprocVecEnv, "dummy": DummyVecEnv}

#: Per-algorithm defaults for one-step episodes on 2 cores (any key can be overridden by ``algo_kwargs``).
#: On-policy Gaussian policies start with std exp(-1) = 0.37: SB3's default std 1 on the [-1, 1] Box clips about
#: a third of each coordinate's samples to the image border (P(|N(0, 1)| > 1) = 0.32), so most early grasps would
#: aim at the border.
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


def _contrib_algorithms() -> dict[str, type[BaseAlgorithm]]:
    try:
        contrib = importlib.import_module("sb3_contrib")
    except ImportError:
        return {}
    found = {}
    for name in CONTRIB_CANDIDATES:
        cls = getattr(contrib, name, None)
        if cls is not None and "CnnPolicy" in getattr(cls, "policy_aliases", {}):
            found[name] = cls
    return found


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
    if name.upper() in {n.upper() for n in CONTRIB_CANDIDATES}:
        raise ValueError(f"algorithm {name!r} needs sb3-contrib, which is not installed (pip install sb3-contrib); "
                         f"available: {available_algorithms()}")
    raise ValueError(f"unknown algorithm {name!r}; expected one of {available_algorithms()}")


# --------------------------------------------------------------------------------------------
# Grasping Features as an SB3 features extractor
# --------------------------------------------------------------------------------------------


class GraspFeaturesExtractor(BaseFeaturesExtractor):
    """The learner's CNN (the Grasping Features) from a GraspNet checkpoint, followed by a trainable
    ``Linear(features, features_dim) + ReLU``.

    Input: SB3's channel-first image batch ``(N, 4, H, W)`` holding the env's raw uint8 values as floats, so the
    policy needs ``normalize_images=False`` (:func:`grasping_policy_kwargs` sets it; a normalised input is
    refused). The uint8 depth channel is decoded to metres with the env's encoding and the image goes through
    the learner's own :func:`learners.model.preprocess_rgbd`, so the CNN sees exactly what it was trained on.

    :param observation_space: ``Box(0, 255, (4, H, W), uint8)``, ``(H, W)`` the checkpoint's image size.
    :param checkpoint: a GraspNet checkpoint (path or loaded dict).
    :param fine_tune: False (default): the CNN is frozen, weights and BatchNorm statistics; True: trained by RL.
    :param features_dim: width of the trainable projection.
    """

    def __init__(self, observation_space: spaces.Box, checkpoint: str | Path | Mapping[str, Any],
                 fine_tune: bool = False, features_dim: int = 256) -> None:
        backbone = load_backbone(checkpoint)
        expected = (4, *backbone.config.image_size)
        if not isinstance(observation_space, spaces.Box) or observation_space.dtype != np.uint8 \
                or tuple(observation_space.shape) != expected:
            raise ValueError(f"GraspFeaturesExtractor needs Box(0, 255, {expected}, uint8) observations (channel-"
                             f"first, the checkpoint's image size {backbone.config.image_size}), "
                             f"got {observation_space}")
        if features_dim < 1:
            raise ValueError(f"features_dim must be >= 1, got {features_dim}")
        super().__init__(observation_space, features_dim)
        self.backbone = backbone
        self.fine_tune = bool(fine_tune)
        self.depth_scale = backbone.config.depth_scale
        for parameter in self.backbone.parameters():
            parameter.requires_grad_(self.fine_tune)
        self.projection = nn.Sequential(nn.Flatten(), nn.Linear(int(np.prod(backbone.output_shape)), features_dim),
                                        nn.ReLU())
        self.train(self.training)

    def apply(self, fn: Callable[[nn.Module], None]) -> "GraspFeaturesExtractor":
        """As ``nn.Module.apply`` but without the CNN: its weights come from the checkpoint, so initialisers
        applied to the extractor (SB3's orthogonal init of on-policy policies) must not overwrite them."""
        self.projection.apply(fn)
        fn(self)
        return self

    def train(self, mode: bool = True) -> "GraspFeaturesExtractor":
        """As ``nn.Module.train``; a frozen CNN stays in eval mode (its BatchNorm statistics never move)."""
        super().train(mode)
        if not self.fine_tune:
            self.backbone.eval()
        return self

    def network_input(self, observations: torch.Tensor) -> torch.Tensor:
        """SB3's ``(N, 4, H, W)`` float batch of raw uint8 values -> the CNN's normalised input."""
        if observations.ndim != 4 or observations.shape[1] != 4:
            raise ValueError(f"observations must have shape (N, 4, H, W), got {tuple(observations.shape)}")
        if bool((observations != torch.round(observations)).any()) or bool((observations > 255).any()) \
                or bool((observations < 0).any()):
            raise ValueError("GraspFeaturesExtractor needs the raw uint8 values (0..255): build the policy with "
                             "normalize_images=False (see grasping_policy_kwargs)")
        rgb = observations[:, :3].permute(0, 2, 3, 1).to(torch.uint8)
        # The env's decode_depth (grasp_env.camera), in float64 like the numpy version, then float32.
        depth = (DEPTH_MIN + observations[:, 3].double() / 255.0 * (DEPTH_MAX - DEPTH_MIN)).float()
        return preprocess_rgbd(rgb, depth, self.depth_scale).to(observations.device)

    def grasping_features(self, observations: torch.Tensor) -> torch.Tensor:
        """The Grasping Features ``(N, C, h, w)`` of an SB3 observation batch."""
        images = self.network_input(observations)
        if self.fine_tune:
            return self.backbone(images)
        with torch.no_grad():
            return self.backbone(images)

    def forward(self, observations: torch.Tensor) -> torch.Tensor:
        return self.projection(self.grasping_features(observations))


def grasping_policy_kwargs(checkpoint: str | Path, fine_tune: bool = False, features_dim: int = 256) -> dict[str, Any]:
    """``policy_kwargs`` for an SB3 ``CnnPolicy`` on Grasping Features (see :class:`GraspFeaturesExtractor`)."""
    return {"features_extractor_class": GraspFeaturesExtractor,
            "features_extractor_kwargs": {"checkpoint": str(checkpoint), "fine_tune": bool(fine_tune),
                                          "features_dim": int(features_dim)},
            "normalize_images": False}


def checkpoint_image_size(checkpoint: str | Path) -> tuple[int, int]:
    """The image size ``(H, W)`` a GraspNet checkpoint was trained on."""
    return tuple(int(s) for s in load_checkpoint(checkpoint)["model_config"]["image_size"])


# --------------------------------------------------------------------------------------------
# Memory of replay buffers
# --------------------------------------------------------------------------------------------


def replay_buffer_bytes(buffer_size: int, observation_space: spaces.Box, action_space: spaces.Box, n_envs: int = 1,
                        optimize_memory_usage: bool = True) -> int:
    """Bytes of SB3's ``ReplayBuffer`` arrays: observations (twice without ``optimize_memory_usage``), actions,
    rewards, dones and timeouts (float32), ``buffer_size // n_envs`` rows of ``n_envs``."""
    if buffer_size < 1 or n_envs < 1:
        raise ValueError(f"buffer_size and n_envs must be >= 1, got {buffer_size} and {n_envs}")
    rows = max(buffer_size // n_envs, 1) * n_envs
    observation = int(np.prod(observation_space.shape)) * np.dtype(observation_space.dtype).itemsize
    action_itemsize = 4 if np.dtype(action_space.dtype) == np.float64 else np.dtype(action_space.dtype).itemsize
    action = int(np.prod(action_space.shape)) * action_itemsize
    return rows * (observation * (1 if optimize_memory_usage else 2) + action + 3 * 4)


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
    :param eval_seed: seed of the held-out scenes (:func:`learners.evaluate.heldout_seed`; disjoint from training).
    :param eval_workers: processes of the evaluation's :class:`learners.evaluate.TrialRunner` (0: in this one).
    :param checkpoint_every: save the agent every this many trials (None: only at the end).
    :param log_every: write SB3's training log (``logs/progress.csv``) about every this many trials.
    :param num_threads: torch threads of the learner (None: torch's default). 1 by default: the env workers
        have the other cores, and with more threads than free cores torch's convolutions run up to 50x slower.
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
        algorithm_class(self.algo)  # validates the name
        if self.features not in FEATURES:
            raise ValueError(f"features must be one of {FEATURES}, got {self.features!r}")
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
        if self.vec_env not in VEC_ENVS:
            raise ValueError(f"vec_env must be one of {sorted(VEC_ENVS)}, got {self.vec_env!r}")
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
        return {"objects": objects, "robot": self.robot, "image_size": int(self.image_size), "render_mode": None}

    def to_dict(self) -> dict[str, Any]:
        return json.loads(json.dumps(asdict(self), default=str))


# --------------------------------------------------------------------------------------------
# Building and training
# --------------------------------------------------------------------------------------------


def make_training_env(config: RLConfig) -> VecEnv:
    """``n_envs`` monitored GraspTuple-v0 envs (SubprocVecEnv or DummyVecEnv); worker ``i`` first resets with
    ``seed + i`` and then draws its scenes from that stream."""
    return make_vec_env(QUALIFIED_ENV_ID, n_envs=config.n_envs, seed=config.seed, env_kwargs=config.env_kwargs,
                        vec_env_cls=VEC_ENVS[config.vec_env])


def algorithm_kwargs(config: RLConfig, env: VecEnv) -> dict[str, Any]:
    """The keyword arguments :func:`build_agent` passes to the algorithm: the defaults for one-step episodes,
    the replay buffer settings and the features extractor, then ``config.algo_kwargs``."""
    cls = algorithm_class(config.algo)
    kwargs: dict[str, Any] = {}
    if issubclass(cls, OnPolicyAlgorithm):
        kwargs.update(copy.deepcopy(ON_POLICY_DEFAULTS.get(cls.__name__, {})))
    elif issubclass(cls, OffPolicyAlgorithm):
        kwargs.update(OFF_POLICY_DEFAULTS)
        kwargs.update(buffer_size=config.buffer_size or config.budget, optimize_memory_usage=True,
                      replay_buffer_kwargs={"handle_timeout_termination": False})
        if cls.__name__ in EXPLORATION_NOISE_STD:
            dim = int(np.prod(env.action_space.shape))
            kwargs["action_noise"] = NormalActionNoise(np.zeros(dim), np.full(dim, EXPLORATION_NOISE_STD[cls.__name__]))
    extra = dict(config.algo_kwargs)
    # policy_kwargs merge: the defaults', then the Grasping Features', then the caller's.
    policy_kwargs = {**kwargs.pop("policy_kwargs", {}),
                     **(grasping_policy_kwargs(config.checkpoint, config.fine_tune, config.features_dim)
                        if config.features == "grasping" else {}),
                     **extra.pop("policy_kwargs", {})}
    kwargs.update(extra)
    if policy_kwargs:
        kwargs["policy_kwargs"] = policy_kwargs
    return kwargs


def check_replay_memory(config: RLConfig, env: VecEnv, kwargs: Mapping[str, Any]) -> int | None:
    """Bytes of the replay buffer ``kwargs`` ask for (None for on-policy); ValueError above the limit."""
    if "buffer_size" not in kwargs:
        return None
    observation_space = env.observation_space
    size = replay_buffer_bytes(int(kwargs["buffer_size"]), observation_space, env.action_space, env.num_envs,
                               bool(kwargs.get("optimize_memory_usage", False)))
    limit = config.buffer_memory_gib * 2**30
    if size > limit:
        raise ValueError(f"a replay buffer of {kwargs['buffer_size']} transitions of {observation_space.shape} "
                         f"{observation_space.dtype} takes {size / 2**30:.1f} GiB > buffer_memory_gib="
                         f"{config.buffer_memory_gib}: lower buffer_size or image_size, or set optimize_memory_usage")
    return size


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


def trials_per_cycle(model: BaseAlgorithm) -> int:
    """Trials collected between two updates: ``n_steps * n_envs`` on-policy, ``train_freq * n_envs`` off-policy."""
    if isinstance(model, OnPolicyAlgorithm):
        return int(model.n_steps) * model.n_envs
    if isinstance(model, OffPolicyAlgorithm):
        if model.train_freq.unit.value != "step":
            raise ValueError(f"train_freq must count steps for a trial budget, got {model.train_freq}")
        return int(model.train_freq.frequency) * model.n_envs
    return model.n_envs


def usable_trials(budget: int, cycle: int) -> int:
    """The trials of the whole cycles that fit in ``budget``; ValueError when not even one fits."""
    if budget < cycle:
        raise ValueError(f"a budget of {budget} trials is below one training cycle ({cycle} trials): raise the "
                         f"budget or lower n_steps / n_envs")
    return budget // cycle * cycle


# --------------------------------------------------------------------------------------------
# Evaluation: the supervised method's protocol (learners.evaluate), for SB3 agents
# --------------------------------------------------------------------------------------------


def agent_actions(model: BaseAlgorithm, scenes: Sequence[HeldOutScene], k: int = MAX_PROPOSALS,
                  seed: int = 0) -> list[np.ndarray]:
    """``(k, 3)`` ranked actions per held-out scene from an SB3 agent: rank 1 is the deterministic action (the
    mode of the policy's distribution), ranks 2..k are sampled from the distribution (for a deterministic policy,
    e.g. TD3's, they equal rank 1). Sampling is seeded per scene from :func:`learners.evaluate.policy_rng` and
    leaves torch's global generator as it was."""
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
    """The random policy: an action uniform in [-1, 1]^3 (a ``grasp_env.policies``-style callable)."""
    return rng.uniform(-1.0, 1.0, size=3).astype(np.float32)


def scores_record(outcomes: Sequence[Any], objects: Sequence[str], k: int) -> dict[str, Any]:
    """Mean success@1..k over objects (unweighted) and the per-object table of :func:`per_object_scores`."""
    table = per_object_scores(outcomes, k, objects)
    return {**{f"success@{j}": mean_success_at(table, j, objects) for j in range(1, k + 1)},
            "eval_trials": int(sum(o.trials for o in outcomes)), "per_object": table}


def evaluate_agent(model: BaseAlgorithm, runner: TrialRunner, scenes: Sequence[HeldOutScene],
                   k: int = MAX_PROPOSALS, seed: int = 0) -> dict[str, Any]:
    """Closed-loop success@1..k of an SB3 agent on held-out scenes (see :func:`agent_actions`)."""
    objects = list(dict.fromkeys(s.object_name for s in scenes))
    return scores_record(runner.run(scenes, agent_actions(model, scenes, k, seed), k), objects, k)


def evaluate_random_policy(runner: TrialRunner, scenes: Sequence[HeldOutScene], k: int = MAX_PROPOSALS,
                           seed: int = 0) -> dict[str, Any]:
    """Closed-loop success@1..k of :func:`uniform_random_policy` on held-out scenes."""
    objects = list(dict.fromkeys(s.object_name for s in scenes))
    return scores_record(runner.run(scenes, policy_actions(uniform_random_policy, scenes, k, seed), k), objects, k)


class BudgetEvaluationCallback(BaseCallback):
    """Evaluates the agent (:func:`evaluate_agent`) at each budget of ``budgets`` (trials) on the last policy that
    has spent at most that many trials, i.e. after that policy's update. Appends a row per budget to
    ``<output_dir>/evaluations.csv`` and a record to ``self.records``, logs ``eval/success@j`` (to TensorBoard
    too when it is on) and saves the agent as ``<output_dir>/checkpoints/budget_<b>.zip``.

    :param scenes: the held-out scenes (:func:`learners.evaluate.make_heldout_scenes`).
    :param runner: the :class:`learners.evaluate.TrialRunner` that executes the grasps.
    """

    def __init__(self, budgets: Sequence[int], scenes: Sequence[HeldOutScene], runner: TrialRunner, k: int,
                 output_dir: str | Path, policy_seed: int = 0) -> None:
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
            record = {"budget": budget, "trials": int(self.model.num_timesteps), "train_seconds": train_seconds,
                      "eval_seconds": seconds, **result}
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


def train_agent(config: RLConfig) -> TrainingResult:
    """Train ``config.algo`` on GraspTuple-v0 within ``config.budget`` trials (whole training cycles only), with
    the evaluations of :class:`BudgetEvaluationCallback` on held-out scenes and checkpoints. Writes to
    ``output_dir``: ``config.json``, ``logs/`` (SB3's ``progress.csv``, whose ``rollout/success_rate`` is the
    training episodes' ``info["is_success"]``; TensorBoard when installed), ``evaluations.csv``,
    ``checkpoints/``, ``model.zip`` and ``result.json``."""
    output = Path(config.output_dir)
    output.mkdir(parents=True, exist_ok=True)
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
            callbacks.append(CheckpointCallback(max(config.checkpoint_every // config.n_envs, 1),
                                                str(output / "checkpoints"), name_prefix=config.algo.lower()))
        started = time.perf_counter()
        model.learn(total_timesteps=trials, callback=CallbackList(callbacks), log_interval=log_interval)
        seconds = time.perf_counter() - started
        model_path = output / "model.zip"
        model.save(model_path)
        buffer = getattr(model, "replay_buffer", None)
        buffer_bytes = None if buffer is None else int(sum(
            getattr(buffer, name).nbytes for name in ("observations", "next_observations", "actions", "rewards",
                                                      "dones", "timeouts") if getattr(buffer, name, None) is not None))
    finally:
        runner.close()
        env.close()
    train_seconds = seconds - evaluation.eval_seconds
    result = TrainingResult(model_path=model_path, trials=int(model.num_timesteps), seconds=train_seconds,
                            steps_per_s=model.num_timesteps / max(train_seconds, 1e-9),
                            evaluations=evaluation.records, replay_buffer_bytes=buffer_bytes)
    (output / "result.json").write_text(json.dumps({**asdict(result), "model_path": str(model_path)}, indent=2))
    return result


# --------------------------------------------------------------------------------------------
# Throughput
# --------------------------------------------------------------------------------------------


def measure_env_throughput(env_kwargs: Mapping[str, Any], n_envs: int = 2, steps: int = 200, seed: int = 0,
                           vec_env: str = "subproc") -> dict[str, float]:
    """Env steps/s of ``n_envs`` SB3 vector workers with uniform random actions (no learning): the ceiling of RL
    training throughput on this machine."""
    env = make_vec_env(QUALIFIED_ENV_ID, n_envs=n_envs, seed=seed, env_kwargs=dict(env_kwargs), vec_env_cls=VEC_ENVS[vec_env])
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


# --------------------------------------------------------------------------------------------
# The comparison: supervised Grasping Features vs SB3 agents vs the random policy at equal trial budgets
# --------------------------------------------------------------------------------------------

#: How every method of the comparison is scored (written into the report).
PROTOCOL = (
    "Every method is scored by learners.evaluate on the same held-out scenes: their reset seeds come from the "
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
    "network, env steps + updates for RL, evaluations excluded.")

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
    :param gf_objects / gf_trials_per_object: the data the Grasping Features of PPO+GF are trained on
        (other objects than ``objects``: the transfer setting; not counted in the budgets). ``gf_checkpoint``
        reuses a trained GraspNet instead.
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
    gf_objects: list[str] = field(default_factory=lambda: ["hammer", "modified_t_shape", "modified_box", "cup",
                                                           "scissors"])
    gf_trials_per_object: int = 1000
    gf_checkpoint: str | None = None
    throughput_steps: int = 400
    #: PPO collects 125 steps x 2 envs = 250 trials per update: a cycle that divides every budget and curve point.
    agent_kwargs: dict[str, dict[str, Any]] = field(default_factory=lambda: {
        "PPO": {"n_steps": 125, "batch_size": 50}, "PPO+GF": {"n_steps": 125, "batch_size": 50}})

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


def _supervised_sequence(config: ComparisonConfig, name: str, paths: Sequence[Path], objects: Sequence[str],
                         output: Path) -> dict[str, Any]:
    """A one-task baseline sequence (the whole GraspNet trained on ``objects``) for :func:`run_sequence`."""
    return {"name": name, "output_dir": str(output),
            "model": {"image_size": [config.supervised_image_size] * 2},
            "train": {"epochs": config.supervised_epochs, "seed": config.seed, "num_threads": config.supervised_threads,
                      "progress": False, "tensorboard": False},
            "data": {"paths": [str(p) for p in paths], "val_fraction": 0.1},
            "tasks": [{"name": name, "mode": "baseline", "objects": list(objects), "epochs": config.supervised_epochs}]}


def _train_supervised(config: ComparisonConfig, collect: CollectFn, name: str, objects: Sequence[str],
                      trials_per_object: int, image_size: int) -> dict[str, Any]:
    """Collect (or resume) ``trials_per_object`` quasi-random trials per object and train a baseline GraspNet."""
    from learners.train import run_sequence

    store = config.run_dir / "data" / f"{name}.h5"
    store.parent.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    spec = CollectionSpec(trials_per_object=trials_per_object, trials_per_scene=config.trials_per_scene,
                          seed=config.seed, robot="gripper", image_size=image_size, workers=config.collect_workers)
    collected = collect(store, list(objects), spec, progress=False)
    collect_seconds = time.perf_counter() - started
    started = time.perf_counter()
    checkpoint = run_sequence(_supervised_sequence(config, name, [store], objects,
                                                   config.run_dir / "supervised" / name))
    summary = json.loads(json.dumps(dict(collected.summary), default=str))
    return {"store": store, "checkpoint": checkpoint, "collect_seconds": collect_seconds,
            "train_seconds": time.perf_counter() - started, "collection": summary}


def run_comparison(config: ComparisonConfig, collect: CollectFn, log: Callable[[str], None] = print
                   ) -> dict[str, Any]:
    """Run the comparison and write ``results.json``, ``table.md``, ``learning_curves.png`` and ``report.md`` to
    ``<output_root>/<name>/``; returns the results.

    Every method is scored the same way (:data:`PROTOCOL`) on the same held-out scenes.

    :param collect: ``grasp_env.collect.collect`` (passed in: this package does not import the simulator).
    """
    from learners.evaluate import check_heldout_against_training, evaluate_network
    from learners.experiment import machine, versions
    from learners.model import GraspNet

    run_dir = config.run_dir
    run_dir.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    results: dict[str, Any] = {"config": asdict(config), "versions": versions(), "machine_start": machine(),
                               "methods": {}, "protocol": PROTOCOL}
    objects = list(config.objects)
    env_rl = {"robot": "gripper", "image_size": config.rl_image_size}
    env_sup = {"robot": "gripper", "image_size": config.supervised_image_size}
    scenes_rl = make_heldout_scenes(objects, config.eval_scenes, config.eval_seed, env_rl)
    scenes_sup = make_heldout_scenes(objects, config.eval_scenes, config.eval_seed, env_sup)
    if [s.scene for s in scenes_rl] != [s.scene for s in scenes_sup]:
        raise RuntimeError("the held-out scenes differ between image sizes: the methods would not be comparable")
    results["heldout"] = {"seed": config.eval_seed, "scenes_per_object": config.eval_scenes,
                          "seeds": {name: [s.seed for s in scenes_rl if s.object_name == name] for name in objects}}

    def save() -> None:
        (run_dir / "results.json").write_text(json.dumps(results, indent=2, default=str))

    log(f"throughput: {config.n_envs}-worker vector env, random actions")
    results["env_throughput"] = {
        f"{size} px": measure_env_throughput({"robot": "gripper", "image_size": size, "objects": objects},
                                             config.n_envs, config.throughput_steps, config.seed, config.vec_env)
        for size in sorted({config.rl_image_size, config.supervised_image_size})}

    with TrialRunner({**env_rl, "objects": objects}, config.eval_workers) as runner:
        log("random policy")
        record = evaluate_random_policy(runner, scenes_rl, config.k, config.eval_seed)
        results["methods"]["random"] = {"kind": "random", "points": [{"budget": 0, "trials": 0, "train_seconds": 0.0,
                                                                      **record}]}
    save()

    with TrialRunner({**env_sup, "objects": objects}, config.eval_workers) as runner:
        points = []
        for budget in config.budgets:
            per_object = budget // len(objects)
            log(f"supervised: {per_object} trials per object ({per_object * len(objects)} of a {budget} budget)")
            trained = _train_supervised(config, collect, f"simple_{budget}", objects, per_object,
                                        config.supervised_image_size)
            disjoint = check_heldout_against_training(scenes_sup, [trained["store"]])
            model = GraspNet.from_checkpoint(trained["checkpoint"])
            outcomes = evaluate_network(runner, model, scenes_sup, config.k)
            points.append({"budget": budget, "trials": per_object * len(objects),
                           "train_seconds": trained["collect_seconds"] + trained["train_seconds"],
                           "collect_seconds": trained["collect_seconds"], "fit_seconds": trained["train_seconds"],
                           "new_trials_collected": int(trained["collection"].get("new_trials", -1)),
                           "heldout_check": disjoint, "checkpoint": str(trained["checkpoint"]),
                           **scores_record(outcomes, objects, config.k)})
            log(f"  success@1 {points[-1]['success@1']:.3f}, "
                f"success@{config.k} {points[-1][f'success@{config.k}']:.3f}")
            results["methods"]["supervised"] = {"kind": "supervised", "points": points}
            save()

    gf_checkpoint = config.gf_checkpoint
    if "PPO+GF" in config.agents and gf_checkpoint is None:
        log(f"Grasping Features for PPO+GF: GraspNet trained on {config.gf_objects}")
        trained = _train_supervised(config, collect, "gf_pretraining", config.gf_objects, config.gf_trials_per_object,
                                    config.supervised_image_size)
        gf_checkpoint = str(trained["checkpoint"])
        results["gf_pretraining"] = {k: v for k, v in trained.items() if k != "collection"}
        save()

    eval_at = sorted(set(config.budgets) | set(config.curve_points))
    for agent in config.agents:
        algo, features = COMPARISON_AGENTS[agent]
        log(f"{agent}: {algo} with {features} features, {config.budgets[-1]} trials")
        rl_config = RLConfig(
            algo=algo, objects=objects, budget=config.budgets[-1], features=features,
            checkpoint=gf_checkpoint if features == "grasping" else None,
            image_size=None if features == "grasping" else config.rl_image_size, n_envs=config.n_envs,
            vec_env=config.vec_env, seed=config.seed, eval_at=eval_at, eval_scenes=config.eval_scenes,
            eval_seed=config.eval_seed,
            eval_workers=config.eval_workers, output_dir=str(run_dir / "rl" / agent.replace("+", "_")),
            tensorboard=True, algo_kwargs=dict(config.agent_kwargs.get(agent, {})))
        result = train_agent(rl_config)
        results["methods"][agent] = {"kind": "rl", "algo": algo, "features": features,
                                     "image_size": rl_config.image_size, "points": result.evaluations,
                                     "trials": result.trials, "train_seconds": result.seconds,
                                     "steps_per_s": result.steps_per_s,
                                     "replay_buffer_bytes": result.replay_buffer_bytes}
        last = result.evaluations[-1]
        log(f"  {result.steps_per_s:.1f} steps/s; at {last['trials']} trials success@1 {last['success@1']:.3f}, "
            f"success@{config.k} {last[f'success@{config.k}']:.3f}")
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
    header = "| method | " + " | ".join(f"{b} trials: s@1 / s@{k} (wall)" for b in budgets) + " |"
    lines = [header, "|---|" + "---|" * len(budgets)]
    for name, method in results["methods"].items():
        cells = []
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
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def plot_learning_curves(results: Mapping[str, Any], path: Path) -> Path:
    """success@1 and success@k against trials spent, one line per method."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    k = results["config"]["k"]
    top = max(results["config"]["budgets"])
    figure, axes = plt.subplots(1, 2, figsize=(11, 4), sharey=True)
    for axis, key in zip(axes, ("success@1", f"success@{k}")):
        for name, method in results["methods"].items():
            points = method["points"]
            if method["kind"] == "random":
                axis.axhline(points[0][key], color="grey", linestyle=":", label=name)
                continue
            axis.plot([max(p["trials"], 1) for p in points], [p[key] for p in points], marker="o", label=name)
        axis.set_xscale("log")
        axis.set_xlim(right=top * 1.2)
        axis.set_xlabel("grasp trials spent (6 simple objects in all)")
        axis.set_title(f"{key} on held-out scenes")
        axis.grid(alpha=0.3)
    axes[0].set_ylabel("mean over objects")
    axes[0].set_ylim(-0.02, 1.02)
    axes[1].legend(loc="best", fontsize=8)
    figure.tight_layout()
    figure.savefig(path, dpi=120)
    plt.close(figure)
    return path


def write_comparison_report(results: Mapping[str, Any], run_dir: Path) -> Path:
    """``table.md``, ``learning_curves.png`` and ``report.md`` (table, throughput, memory, protocol, per-object)."""
    run_dir = Path(run_dir)
    table = comparison_table(results)
    (run_dir / "table.md").write_text(table + "\n")
    plot_learning_curves(results, run_dir / "learning_curves.png")
    k = results["config"]["k"]
    lines = ["# Supervised Grasping Features vs SB3 agents vs the random policy", "",
             f"Objects: {', '.join(results['config']['objects'])}; {results['config']['eval_scenes']} held-out scenes "
             f"per object (seed {results['config']['eval_seed']}). Entries: mean over objects of success@1 / "
             f"success@{k}, and the wall time spent to reach the budget (supervised: collection + fitting; RL: env "
             "steps + updates, evaluations excluded).", "", table, "",
             "![learning curves](learning_curves.png)", "", "## Protocol", "", results["protocol"], "",
             f"## Throughput (env steps/s, {results['config']['n_envs']} workers, {results['config']['vec_env']})", ""]
    for label, value in results.get("env_throughput", {}).items():
        lines.append(f"- vector env alone, random actions, {label}: {value['steps_per_s']:.1f} steps/s")
    for name, method in results["methods"].items():
        if method["kind"] == "rl":
            buffer = method.get("replay_buffer_bytes")
            memory = f"; replay buffer {buffer / 2**20:.0f} MiB" if buffer else ""
            lines.append(f"- {name} training ({method['image_size']} px, updates included): "
                         f"{method['steps_per_s']:.1f} steps/s over {method['trials']} trials{memory}")
    lines += ["", "## Per object at the largest budget", ""]
    top = results["config"]["budgets"][-1]
    names = results["config"]["objects"]
    lines.append("| method | " + " | ".join(names) + " |")
    lines.append("|---|" + "---|" * len(names))
    for name, method in results["methods"].items():
        point = _point_at(method["points"], top)
        if point is None:
            continue
        cells = [f"{point['per_object'][o]['success_at'][0]:.2f} / {point['per_object'][o]['success_at'][-1]:.2f}"
                 for o in names]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    lines += ["", f"Wall time of the whole comparison: {results.get('wall_time_s', float('nan')):.0f} s. "
              f"Load average at the start / end: {results['machine_start'].get('load_average')} / "
              f"{results.get('machine_end', {}).get('load_average')}.", ""]
    path = run_dir / "report.md"
    path.write_text("\n".join(lines))
    return path
