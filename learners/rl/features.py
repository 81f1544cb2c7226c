"""Grasping Features as a Stable-Baselines3 features extractor: a GraspNet checkpoint's CNN in an SB3 policy."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import torch
from gymnasium import spaces
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from torch import nn

from grasp_env.conventions import DEPTH_MAX, DEPTH_MIN
from learners.model.checkpoint import load_backbone, load_checkpoint
from learners.model.network import preprocess_rgbd

# Grasping Features as an SB3 features extractor
# --------------------------------------------------------------------------------------------


class GraspFeaturesExtractor(BaseFeaturesExtractor):
    """The learner's CNN (the Grasping Features) from a GraspNet checkpoint, followed by a trainable
    ``Linear(features, features_dim) + ReLU``.

    Input: SB3's channel-first image batch ``(N, 4, H, W)`` holding the env's raw uint8 values as floats, so the
    policy needs ``normalize_images=False`` (:func:`grasping_policy_kwargs` sets it; a normalised input is
    refused). The uint8 depth channel is decoded to metres with the env's encoding and the image goes through
    the learner's own :func:`learners.model.network.preprocess_rgbd`, so the CNN sees exactly what it was trained on.

    :param observation_space: ``Box(0, 255, (4, H, W), uint8)``, ``(H, W)`` the checkpoint's image size.
    :param checkpoint: a GraspNet checkpoint (path or loaded dict).
    :param fine_tune: False (default): the CNN is frozen, weights and BatchNorm statistics; True: trained by RL.
    :param features_dim: width of the trainable projection.
    """

    def __init__(
        self,
        observation_space: spaces.Box,
        checkpoint: str | Path | Mapping[str, Any],
        fine_tune: bool = False,
        features_dim: int = 256,
    ) -> None:
        backbone = load_backbone(checkpoint)
        expected = (4, *backbone.config.image_size)
        if (
            not isinstance(observation_space, spaces.Box)
            or observation_space.dtype != np.uint8
            or tuple(observation_space.shape) != expected
        ):
            raise ValueError(
                f"GraspFeaturesExtractor needs Box(0, 255, {expected}, uint8) observations (channel-"
                f"first, the checkpoint's image size {backbone.config.image_size}), "
                f"got {observation_space}"
            )
        if features_dim < 1:
            raise ValueError(f"features_dim must be >= 1, got {features_dim}")
        super().__init__(observation_space, features_dim)
        self.backbone = backbone
        self.fine_tune = bool(fine_tune)
        self.depth_scale = backbone.config.depth_scale
        for parameter in self.backbone.parameters():
            parameter.requires_grad_(self.fine_tune)
        self.projection = nn.Sequential(
            nn.Flatten(), nn.Linear(int(np.prod(backbone.output_shape)), features_dim), nn.ReLU()
        )
        self.train(self.training)

    def apply(self, fn: Callable[[nn.Module], None]) -> GraspFeaturesExtractor:
        """As ``nn.Module.apply`` but without the CNN: its weights come from the checkpoint, so initialisers
        applied to the extractor (SB3's orthogonal init of on-policy policies) must not overwrite them."""
        self.projection.apply(fn)
        fn(self)
        return self

    def train(self, mode: bool = True) -> GraspFeaturesExtractor:
        """As ``nn.Module.train``; a frozen CNN stays in eval mode (its BatchNorm statistics never move)."""
        super().train(mode)
        if not self.fine_tune:
            self.backbone.eval()
        return self

    def network_input(self, observations: torch.Tensor) -> torch.Tensor:
        """SB3's ``(N, 4, H, W)`` float batch of raw uint8 values -> the CNN's normalised input."""
        if observations.ndim != 4 or observations.shape[1] != 4:
            raise ValueError(f"observations must have shape (N, 4, H, W), got {tuple(observations.shape)}")
        if (
            bool((observations != torch.round(observations)).any())
            or bool((observations > 255).any())
            or bool((observations < 0).any())
        ):
            raise ValueError(
                "GraspFeaturesExtractor needs the raw uint8 values (0..255): build the policy with "
                "normalize_images=False (see grasping_policy_kwargs)"
            )
        rgb = observations[:, :3].permute(0, 2, 3, 1).to(torch.uint8)
        # The env's decode_depth (grasp_env.sim.camera), in float64 like the numpy version, then float32.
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
    return {
        "features_extractor_class": GraspFeaturesExtractor,
        "features_extractor_kwargs": {
            "checkpoint": str(checkpoint),
            "fine_tune": bool(fine_tune),
            "features_dim": int(features_dim),
        },
        "normalize_images": False,
    }


def checkpoint_image_size(checkpoint: str | Path) -> tuple[int, int]:
    """The image size ``(H, W)`` a GraspNet checkpoint was trained on."""
    height, width = load_checkpoint(checkpoint).model_config.image_size
    return int(height), int(width)


# --------------------------------------------------------------------------------------------
# Memory of replay buffers
# --------------------------------------------------------------------------------------------
