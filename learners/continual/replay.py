"""Experience replay: a fixed-size buffer of earlier tasks' scenes, mixed into every batch of a later task.

After each task the buffer is offered that task's training scenes and keeps a seeded reservoir sample of at most
``capacity`` of all scenes offered; a later task's batches are joined by ``per_batch`` scenes from it. It holds
scene references (store file and index), not pixels. Background: docs/design/training.md.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Iterator, Sequence

import numpy as np
import torch

from grasp_env.validate import check_int
from learners.model.data import GraspSceneDataset, SceneRef, make_loader
from learners.model.loss import GridTargets
from learners.model.network import GraspNetConfig


class ReplayBuffer:
    """A reservoir of at most ``capacity`` scenes of the tasks offered so far (:meth:`offer`), seeded by ``seed``."""

    def __init__(self, capacity: int, seed: int = 0) -> None:
        self.capacity = check_int("capacity", capacity, 1, note="scenes")
        self.scenes: list[SceneRef] = []
        self.offered = 0
        self._rng = np.random.default_rng(seed)

    def __len__(self) -> int:
        return len(self.scenes)

    def offer(self, scenes: Sequence[SceneRef]) -> None:
        """Offer a finished task's scenes: each is kept with probability ``capacity / scenes offered so far``,
        replacing a uniformly drawn kept one once the buffer is full (Vitter's algorithm R)."""
        for scene in scenes:
            self.offered += 1
            if len(self.scenes) < self.capacity:
                self.scenes.append(scene)
                continue
            slot = int(self._rng.integers(self.offered))
            if slot < self.capacity:
                self.scenes[slot] = scene

    def object_counts(self) -> dict[str, int]:
        """Scenes kept per object."""
        return dict(sorted(Counter(scene.object_name for scene in self.scenes).items()))

    def batches(
        self, config: GraspNetConfig, per_batch: int, augment: bool | str = False, seed: int = 0
    ) -> Iterator[tuple[torch.Tensor, GridTargets]]:
        """An endless stream of ``per_batch``-scene batches of the kept scenes (reshuffled on each pass, seeded)."""
        if not self.scenes:
            raise ValueError("the replay buffer is empty: offer a task's scenes first")
        dataset = GraspSceneDataset(self.scenes, config, augment=augment, seed=seed).preload()
        passes = 0
        while True:
            yield from make_loader(dataset, per_batch, shuffle=True, seed=seed + passes)
            passes += 1


def mix_batches(
    images: torch.Tensor, targets: GridTargets, replayed: tuple[torch.Tensor, GridTargets]
) -> tuple[torch.Tensor, GridTargets]:
    """A task's batch with a batch of replayed scenes appended (images and every target field)."""
    extra_images, extra_targets = replayed
    return (
        torch.cat([images, extra_images.to(images.device)]),
        GridTargets(*(torch.cat([a, b.to(a.device)]) for a, b in zip(targets, extra_targets))),
    )
