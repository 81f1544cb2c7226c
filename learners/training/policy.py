"""A trained GraspNet as a grasp policy of the collector, with exploration, for on-policy data collection.

:class:`NetworkPolicy` is called like the policies of :mod:`grasp_env.collection.policies` (``policy(observation,
info, rng) -> action``, all randomness from ``rng``): it draws one of its ``top_m`` best candidates by
``softmax(C / temperature)``, or with probability ``explore`` a quasi-random grasp. It is picklable (it carries the
checkpoint's weights) and builds its network on first use. Why: docs/design/training.md.
"""

from __future__ import annotations

import hashlib
from collections.abc import Mapping
from typing import Any

import numpy as np
import torch

from grasp_env.collection.policies import QuasiRandomPolicy, camera_inputs, observation_rgb
from grasp_env.conventions import pixel_to_action
from grasp_env.validate import check_choice, check_int
from learners.model.checkpoint import Checkpoint, load_weights
from learners.model.network import GraspNet, GraspNetConfig, prediction_to_proposals

JITTERS = ("none", "cell")


class NetworkPolicy:
    """A GraspNet checkpoint as an exploring grasp policy (see the module docstring).

    :param checkpoint: a checkpoint as :func:`learners.model.checkpoint.load_checkpoint` returns it (or any mapping
        with ``model_config`` and ``model_state``).
    :param top_m: the number of best candidates the grasp is drawn from (1: always the best).
    :param temperature: of the softmax over their confidences (> 0).
    :param explore: the probability of a quasi-random grasp instead.
    :param jitter: ``"none"`` or ``"cell"`` (a uniform point of the drawn candidate's cell and angle bin).
    :param symmetries: rank by the test-time augmented prediction (:meth:`GraspNet.predict`).
    :param min_distance_px: see :func:`learners.model.network.prediction_to_proposals`.
    """

    def __init__(
        self,
        checkpoint: Checkpoint | Mapping[str, Any],
        top_m: int = 8,
        temperature: float = 0.1,
        explore: float = 0.1,
        jitter: str = "cell",
        symmetries: bool = False,
        min_distance_px: float = 0.0,
    ) -> None:
        check_int("top_m", top_m, 1)
        if not temperature > 0:
            raise ValueError(f"temperature: expected a number > 0, got {temperature!r}")
        if not 0.0 <= explore <= 1.0:
            raise ValueError(f"explore: expected a probability in [0, 1], got {explore!r}")
        check_choice("jitter", jitter, JITTERS)
        if isinstance(checkpoint, Checkpoint):
            model_config, model_state = checkpoint.model_config.to_dict(), checkpoint.model_state
        elif isinstance(checkpoint, Mapping) and "model_config" in checkpoint and "model_state" in checkpoint:
            model_config, model_state = checkpoint["model_config"], checkpoint["model_state"]
        else:
            raise ValueError(
                "checkpoint: expected a Checkpoint (as learners.model.checkpoint.load_checkpoint returns) "
                "or a mapping with 'model_config' and 'model_state'"
            )
        self.model_config = dict(model_config)
        self.model_state = {k: v.detach().cpu().clone() for k, v in model_state.items()}
        self.top_m, self.temperature, self.explore = top_m, float(temperature), float(explore)
        self.jitter, self.symmetries, self.min_distance_px = jitter, bool(symmetries), float(min_distance_px)
        self.quasi_random = QuasiRandomPolicy()
        self._model: GraspNet | None = None

    def __getstate__(self) -> dict[str, Any]:
        state = dict(self.__dict__)
        state["_model"] = None  # rebuilt in the process that unpickles it
        return state

    @property
    def model(self) -> GraspNet:
        """The network (built on first use, in eval mode, one torch thread)."""
        if self._model is None:
            torch.set_num_threads(1)
            model = GraspNet(GraspNetConfig.from_dict(self.model_config))
            load_weights(model, self.model_state)
            self._model = model.eval()
        return self._model

    def weights_digest(self) -> str:
        """A short sha256 of the weights (what the collection's record names)."""
        digest = hashlib.sha256()
        for key in sorted(self.model_state):
            digest.update(key.encode())
            digest.update(self.model_state[key].numpy().tobytes())
        return digest.hexdigest()[:16]

    def describe(self) -> dict[str, Any]:
        return {
            "name": "network",
            "weights_sha256": self.weights_digest(),
            "model": self.model_config,
            "top_m": self.top_m,
            "temperature": self.temperature,
            "explore": self.explore,
            "jitter": self.jitter,
            "symmetries": self.symmetries,
            "min_distance_px": self.min_distance_px,
            "quasi_random": self.quasi_random.describe(),
        }

    def __call__(self, observation: np.ndarray, info: Mapping[str, Any], rng: np.random.Generator) -> np.ndarray:
        if not isinstance(rng, np.random.Generator):
            raise TypeError(f"rng: expected a numpy.random.Generator, got {type(rng).__name__}")
        if rng.random() < self.explore:
            return self.quasi_random(observation, info, rng)
        depth = camera_inputs(info)[0]
        model = self.model
        prediction = model.predict(
            model.preprocess(observation_rgb(observation), np.asarray(depth, dtype=np.float32)), self.symmetries
        )
        candidates = prediction_to_proposals(prediction, self.top_m, self.min_distance_px)[0]
        confidence = np.array([c.confidence for c in candidates])
        weights = np.exp((confidence - confidence.max()) / self.temperature)
        chosen = candidates[int(rng.choice(len(candidates), p=weights / weights.sum()))]
        height, width = model.config.image_size
        u, v, theta = chosen.u, chosen.v, chosen.theta
        if self.jitter == "cell":
            s = model.config.grid_size
            u = (chosen.col + rng.random()) * width / s
            v = (chosen.row + rng.random()) * height / s
            if model.config.angle_bins:
                theta += (rng.random() - 0.5) * model.config.angle_bin_width
        return pixel_to_action(np.array([u, v]), theta, width, height)
