"""Experience replay: a fixed-size buffer of earlier tasks' scenes, mixed into every batch of a later task.

After each task the buffer is offered that task's training scenes and keeps a seeded reservoir sample of at most
``capacity`` of all scenes offered; a later task's batches are joined by ``per_batch`` scenes from it. It holds
scene references (store file and index), not pixels. Background: docs/design/training.md.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Iterator, Sequence
from pathlib import Path

import numpy as np
import torch

from grasp_env.config import ConfigError
from grasp_env.validate import check_int
from learners.continual.strategy import Strategy, TaskContext
from learners.model.checkpoint import Checkpoint, TaskRecord
from learners.model.data import GraspSceneDataset, SceneRef, make_loader, scenes_in_store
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


def recorded_task_scenes(record: TaskRecord) -> list[SceneRef]:
    """The training scenes of a finished task, from the stores and objects its history ``record`` names (all
    its scenes: a validation split is not recorded); ConfigError naming a store that is gone."""
    datasets = list(record.datasets or ())
    missing = [p for p in datasets if not Path(p).is_file()]
    if missing or not datasets:
        raise ConfigError(
            f"replay: the stores of the checkpoint's task {record.name!r} are not found "
            f"({missing or 'none recorded'}); the buffer cannot hold its scenes"
        )
    return list(scenes_in_store(datasets, None if record.objects is None else list(record.objects)))


class ExperienceReplay(Strategy):
    """Experience replay as a strategy: a :class:`ReplayBuffer` offered every finished task's training scenes (and,
    at the start, those of the starting checkpoint's tasks), ``per_batch`` of them appended to every batch once it
    holds any (in every mode, as the buffer is the earlier tasks' data).

    :param buffer_size: the buffer's capacity in scenes.
    :param per_batch: replayed scenes appended to each batch.
    :param seed: the reservoir's seed; a task's replayed batches are drawn with ``seed + tasks trained before it``.
    """

    name = "replay"

    def __init__(self, buffer_size: int = 100, per_batch: int = 2, seed: int = 0) -> None:
        check_int("replay.buffer_size", buffer_size, 1)
        self.per_batch = check_int("replay.per_batch", per_batch, 1)
        self.seed = check_int("replay.seed", seed, 0)
        self.buffer = ReplayBuffer(buffer_size, seed)
        self._stream: Iterator[tuple[torch.Tensor, GridTargets]] | None = None
        self._replaying: dict[str, int] | None = None
        self._replayed: dict[str, int] | None = None

    def begin(self, checkpoint: Checkpoint | None) -> None:
        if checkpoint is not None:
            for record in checkpoint.history:
                self.buffer.offer(recorded_task_scenes(record))

    def before_task(self, context: TaskContext) -> None:
        replaying = len(self.buffer) > 0  # nothing to replay during the first task
        self._stream = (
            self.buffer.batches(context.model.config, self.per_batch, context.augment, self.seed + context.index)
            if replaying
            else None
        )
        self._replaying = self.buffer.object_counts() if replaying else None

    def compose_batch(self, images: torch.Tensor, targets: GridTargets) -> tuple[torch.Tensor, GridTargets]:
        if self._stream is None:
            return images, targets
        return mix_batches(images, targets, next(self._stream))

    def after_task(self, context: TaskContext) -> None:
        self._replayed, self._stream = self._replaying, None
        self.buffer.offer(context.scenes)

    def replayed_scenes(self) -> dict[str, int] | None:
        return self._replayed
