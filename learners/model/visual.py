"""Visual features: the same CNN as GraspNet's backbone, trained for image recognition instead of grasping.

The "visual features" source of the paper's comparison (section 4.1): the backbone is trained on the renders to
classify and segment the object (labels from the simulator); :func:`graspnet_with_backbone` then puts it (or a
random one) into a :class:`~learners.model.network.GraspNet` whose head is trained with the backbone frozen.
Details: docs/design/network.md.
"""

from __future__ import annotations

import time
from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F

from learners.model.checkpoint import load_weights
from learners.model.network import Backbone, GraspNet, GraspNetConfig, preprocess_rgbd


@dataclass(frozen=True)
class VisualTrainConfig:
    """Training of the recognition network (Adam as for grasping)."""

    epochs: int = 15
    batch_size: int = 16
    lr: float = 1e-3
    segmentation_weight: float = 1.0
    seed: int = 0

    def __post_init__(self) -> None:
        if self.epochs < 0 or self.batch_size < 1 or not self.lr > 0 or self.segmentation_weight < 0:
            raise ValueError(
                f"bad visual training config {self}: epochs >= 0, batch_size >= 1, lr > 0 and "
                "segmentation_weight >= 0 expected"
            )


class RecognitionNet(nn.Module):
    """Backbone -> (class logits (N, classes), mask logits (N, H, W))."""

    def __init__(self, config: GraspNetConfig, num_classes: int) -> None:
        super().__init__()
        if num_classes < 1:
            raise ValueError(f"num_classes: expected >= 1, got {num_classes}")
        self.config = config
        self.backbone = Backbone(config)
        channels = config.channels[-1]
        self.classifier = nn.Linear(channels, num_classes)
        self.segmenter = nn.Conv2d(channels, 1, kernel_size=1)

    def forward(self, images: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        features = self.backbone(images)
        logits = self.classifier(features.mean(dim=(2, 3)))
        mask = F.interpolate(self.segmenter(features), size=images.shape[-2:], mode="bilinear", align_corners=False)
        return logits, mask[:, 0]


@dataclass
class RecognitionData:
    """Preprocessed images (N, 4, H, W), class labels (N,) int64, masks (N, H, W) float32 and class names."""

    images: torch.Tensor
    labels: torch.Tensor
    masks: torch.Tensor
    classes: list[str]


def load_recognition_data(scenes: Iterable[tuple[str | Path, int]], config: GraspNetConfig) -> RecognitionData:
    """The images, object names and masks of store scenes given as ``(path, scene row)`` pairs."""
    from grasp_env.store import GraspDataset

    by_path: dict[Path, list[int]] = {}
    for path, index in scenes:
        by_path.setdefault(Path(path), []).append(int(index))
    images, names, masks = [], [], []
    for path, rows in by_path.items():
        with GraspDataset(path) as dataset:
            for row in rows:
                record = dataset.scene(row)
                if tuple(record.depth.shape) != config.image_size:
                    raise ValueError(
                        f"scene {row} of {path} has image size {record.depth.shape}, the network expects "
                        f"{config.image_size}"
                    )
                images.append(preprocess_rgbd(record.rgb, record.depth, config.depth_scale)[0])
                names.append(record.object_name)
                masks.append(torch.from_numpy(record.mask.astype(np.float32)))
    if not images:
        raise ValueError("no scenes to train the recognition network on")
    classes = sorted(set(names))
    labels = torch.tensor([classes.index(n) for n in names], dtype=torch.int64)
    return RecognitionData(torch.stack(images), labels, torch.stack(masks), classes)


def train_recognition(
    data: RecognitionData, config: GraspNetConfig, train: VisualTrainConfig, progress: bool = False
) -> tuple[RecognitionNet, list[dict[str, Any]]]:
    """Train a :class:`RecognitionNet` on ``data``; returns it (eval mode) and one record per epoch
    (losses, classification accuracy, mask IoU at logit 0, on the training images)."""
    torch.manual_seed(train.seed)
    net = RecognitionNet(config, len(data.classes))
    optimiser = torch.optim.Adam(net.parameters(), lr=train.lr, betas=(0.9, 0.999))
    generator = torch.Generator().manual_seed(train.seed)
    n = len(data.labels)
    history = []
    for epoch in range(1, train.epochs + 1):
        net.train()
        start = time.perf_counter()
        sums = {"classification": 0.0, "segmentation": 0.0, "correct": 0.0, "intersection": 0.0, "union": 0.0}
        for batch in torch.randperm(n, generator=generator).split(train.batch_size):
            logits, mask_logits = net(data.images[batch])
            target_mask = data.masks[batch]
            classification = F.cross_entropy(logits, data.labels[batch])
            segmentation = F.binary_cross_entropy_with_logits(mask_logits, target_mask)
            loss = classification + train.segmentation_weight * segmentation
            optimiser.zero_grad(set_to_none=True)
            loss.backward()
            optimiser.step()
            m = len(batch)
            with torch.no_grad():
                predicted = mask_logits > 0
                truth = target_mask > 0.5
                sums["classification"] += float(classification) * m
                sums["segmentation"] += float(segmentation) * m
                sums["correct"] += float((logits.argmax(1) == data.labels[batch]).sum())
                sums["intersection"] += float((predicted & truth).sum())
                sums["union"] += float((predicted | truth).sum())
        history.append(
            {
                "epoch": epoch,
                "classification_loss": sums["classification"] / n,
                "segmentation_loss": sums["segmentation"] / n,
                "accuracy": sums["correct"] / n,
                "mask_iou": sums["intersection"] / max(sums["union"], 1.0),
                "seconds": time.perf_counter() - start,
            }
        )
        if progress:
            print(f"visual epoch {epoch}: {history[-1]}")
    net.eval()
    return net, history


def graspnet_with_backbone(config: GraspNetConfig, backbone: Backbone | None, seed: int) -> GraspNet:
    """A GraspNet with a fresh FCC head (initialised from ``seed``) and the given backbone's weights
    (``None``: the backbone stays at its random initialisation, also from ``seed``)."""
    torch.manual_seed(seed)
    model = GraspNet(config)
    if backbone is not None:
        load_weights(model.backbone, backbone.state_dict(), "backbone")  # raises on any shape mismatch
    return model


def describe(train: VisualTrainConfig, classes: Sequence[str], history: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """A JSON-able summary of a recognition training."""
    return {
        "config": asdict(train),
        "classes": list(classes),
        "history": list(history),
        "final": dict(history[-1]) if history else {},
    }
