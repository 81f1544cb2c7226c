"""Torch data over the grasp store: one item per scene (its image and all its trials as grid targets).

Store files are opened lazily and each scene is decoded and preprocessed once, then kept in memory; splits are by
scene, stratified by object (:func:`split_by_scene`); augmentation (:func:`rotate90`, :func:`mirror`,
:func:`rotate_about_centre`) is off by default and never applied to validation. Details: docs/design/training.md.
"""

from __future__ import annotations

import itertools
import math
from collections import defaultdict
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TypeVar

import cv2
import numpy as np
import torch
from torch.utils.data import DataLoader, Dataset

from grasp_env.conventions import wrap_angle
from grasp_env.validate import check_float
from learners.model.loss import GridTargets, build_targets, stack_targets
from learners.model.network import GraspNetConfig, preprocess_rgbd


@dataclass
class SceneSample:
    """One scene in memory: uint8 RGB ``(H, W, 3)``, metric depth ``(H, W)`` and its trials
    (pixels ``(M, 2)`` (u, v), thetas ``(M,)``, successes ``(M,)`` bool)."""

    rgb: np.ndarray
    depth: np.ndarray
    pixels: np.ndarray
    thetas: np.ndarray
    successes: np.ndarray
    object_name: str


@dataclass(frozen=True)
class StoreScene:
    """A reference to scene ``index`` of the store file ``path``."""

    path: Path
    index: int
    object_name: str


SceneRef = SceneSample | StoreScene
#: A kind of scene reference, kept by the functions that pass references through (:func:`split_by_scene`).
SceneRefT = TypeVar("SceneRefT", bound=SceneRef)


class _StoreFile:
    """One lazily opened store file with its trial table grouped by scene."""

    def __init__(self, path: Path) -> None:
        from grasp_env.store import GraspDataset

        self.dataset = GraspDataset(path)
        table = self.dataset.trials()
        order = np.argsort(table.scene_index, kind="stable")
        starts = np.searchsorted(table.scene_index[order], np.arange(self.dataset.num_scenes + 1))
        self.trials = {
            i: (table.pixel[order[a:b]], table.theta[order[a:b]], table.success[order[a:b]])
            for i, (a, b) in enumerate(itertools.pairwise(starts))
        }

    def sample(self, index: int) -> SceneSample:
        record = self.dataset.scene(index)
        pixels, thetas, successes = self.trials[index]
        return SceneSample(
            rgb=record.rgb,
            depth=record.depth,
            pixels=pixels,
            thetas=thetas,
            successes=np.asarray(successes, dtype=bool),
            object_name=record.object_name,
        )


def scenes_in_store(paths: Iterable[str | Path], objects: Sequence[str] | None = None) -> list[StoreScene]:
    """References to the scenes of the given store files, only those of ``objects`` if given."""
    from grasp_env.store import GraspDataset

    stored = {}
    for path in paths:
        with GraspDataset(Path(path)) as dataset:
            stored[Path(path)] = [str(name) for name in dataset.object_names]
    available = {name for names in stored.values() for name in names}
    if objects is not None:
        from grasp_env.objects.resolve import stored_object_names  # loads pybullet: only when needed

        objects = stored_object_names(objects, available)
    scenes = [
        StoreScene(path, i, name)
        for path, names in stored.items()
        for i, name in enumerate(names)
        if objects is None or name in objects
    ]
    if objects is not None:
        absent = sorted(set(objects) - available)
        if absent:
            raise ValueError(f"objects {absent} are not in the data; the files hold {sorted(available)}")
    if not scenes:
        raise ValueError(f"no scenes found in {list(paths)}")
    return scenes


def split_by_scene(
    scenes: Sequence[SceneRefT], val_fraction: float, seed: int
) -> tuple[list[SceneRefT], list[SceneRefT]]:
    """Split scenes (never trials) into train and validation, per object: ``round(val_fraction * n)``
    scenes of each object (at least one when ``val_fraction > 0`` and the object has two or more)."""
    check_float("val_fraction", val_fraction, 0, 1, exclusive_maximum=True)
    rng = np.random.default_rng(seed)
    by_object: dict[str, list[SceneRefT]] = defaultdict(list)
    for scene in scenes:
        by_object[scene.object_name].append(scene)
    train: list[SceneRefT] = []
    val: list[SceneRefT] = []
    for name in sorted(by_object):
        group = by_object[name]
        order = rng.permutation(len(group))
        n_val = round(val_fraction * len(group))
        if val_fraction > 0 and len(group) >= 2:
            n_val = min(max(n_val, 1), len(group) - 1)
        val += [group[i] for i in order[:n_val]]
        train += [group[i] for i in order[n_val:]]
    return train, val


def rotate90(
    image: torch.Tensor, pixels: np.ndarray, thetas: np.ndarray, k: int
) -> tuple[torch.Tensor, np.ndarray, np.ndarray]:
    """Rotate a square channel-first image by ``k`` quarter turns (``torch.rot90`` on (H, W)) and its
    trials with it: one turn maps ``(u, v) -> (v, N - u)`` and ``theta -> theta - pi/2`` (so ``u = 0``
    lands on the far edge ``v = N``, which belongs to the last row)."""
    n = image.shape[-1]
    if image.shape[-2] != n:
        raise ValueError(f"rotation augmentation needs a square image, got {tuple(image.shape[-2:])}")
    pixels = np.asarray(pixels, dtype=np.float64).copy()
    thetas = np.asarray(thetas, dtype=np.float64).copy()
    for _ in range(k % 4):
        pixels = np.stack([pixels[:, 1], n - pixels[:, 0]], axis=1)
        thetas = thetas - math.pi / 2
    return torch.rot90(image, k % 4, dims=(-2, -1)).contiguous(), pixels, wrap_angle(thetas)


def mirror(image: torch.Tensor, pixels: np.ndarray, thetas: np.ndarray) -> tuple[torch.Tensor, np.ndarray, np.ndarray]:
    """Mirror a channel-first image left to right and its trials with it: ``(u, v) -> (W - u, v)`` and
    ``theta -> pi - theta``. The mirror image of a scene is a physically valid scene (gravity is along the
    camera axis), and the mirror image of a grasp on it succeeds exactly when the original does."""
    width = image.shape[-1]
    pixels = np.asarray(pixels, dtype=np.float64).copy()
    pixels[:, 0] = width - pixels[:, 0]
    thetas = math.pi - np.asarray(thetas, dtype=np.float64)
    return torch.flip(image, dims=(-1,)).contiguous(), pixels, wrap_angle(thetas)


def rotate_about_centre(
    image: torch.Tensor, pixels: np.ndarray, thetas: np.ndarray, angle: float
) -> tuple[torch.Tensor, np.ndarray, np.ndarray]:
    """Rotate a channel-first image by ``angle`` radians about its centre (the camera's principal point), in the
    sense of theta (from +u towards +v), and its trials with it: ``p -> c + R(angle) (p - c)``,
    ``theta -> theta + angle``. For the top-down camera this is the image of the scene turned about the optical
    axis (exact up to the resampling: bilinear, the border pixels (the table) extended into the corners).
    ``angle = -pi/2`` is one quarter turn of :func:`rotate90`."""
    height, width = image.shape[-2:]
    centre = np.array([width / 2.0, height / 2.0])
    cos, sin = math.cos(angle), math.sin(angle)
    rotation = np.array([[cos, -sin], [sin, cos]])
    pixels = (np.asarray(pixels, dtype=np.float64).reshape(-1, 2) - centre) @ rotation.T + centre
    # cv2 puts pixel centres at integers: the continuous centre c is at c - 0.5 there.
    pivot = centre - 0.5
    matrix = np.hstack([rotation, (pivot - rotation @ pivot)[:, None]])
    channels = image.permute(1, 2, 0).contiguous().numpy()
    warped = cv2.warpAffine(channels, matrix, (width, height), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    warped = warped.reshape(height, width, -1)
    return (
        torch.from_numpy(np.ascontiguousarray(warped.transpose(2, 0, 1))),
        pixels,
        wrap_angle(np.asarray(thetas, dtype=np.float64) + angle),
    )


AUGMENTATIONS = ("none", "rotations", "dihedral", "any_angle")


def augmentation_name(augment: bool | str) -> str:
    """The augmentation of an ``augment`` setting: ``False`` is ``"none"``; ``True`` is ``"rotations"`` (random
    quarter turns); ``"dihedral"`` adds left-right mirroring (the 8 symmetries of the square); ``"any_angle"``
    a mirror and a rotation by a uniform angle about the principal point (:func:`rotate_about_centre`); the
    trials it would move off the image are dropped."""
    if augment is False or augment is None:
        return "none"
    if augment is True:
        return "rotations"
    if augment not in AUGMENTATIONS:
        raise ValueError(f"augment must be true, false or one of {AUGMENTATIONS}, got {augment!r}")
    return str(augment)


class GraspSceneDataset(Dataset):
    """Scenes as ``(image (4, H, W) float32, GridTargets)`` items for one model configuration.

    :param scenes: in-memory :class:`SceneSample` or :class:`StoreScene` references (read lazily).
    :param config: the model configuration (image size, grid size, depth scale).
    :param augment: training-only augmentation (see :func:`augmentation_name`): ``True`` or ``"rotations"``
        for random quarter turns, ``"dihedral"`` for quarter turns and left-right mirroring.
    :param seed: seed of the augmentation's random generator.
    """

    def __init__(
        self, scenes: Sequence[SceneRef], config: GraspNetConfig, augment: bool | str = False, seed: int = 0
    ) -> None:
        self.augmentation = augmentation_name(augment)
        if self.augmentation != "none" and config.image_size[0] != config.image_size[1]:
            raise ValueError(f"augmentation needs square images, the model expects {config.image_size}")
        self.scenes = list(scenes)
        self.config = config
        self.rng = np.random.default_rng(seed)
        self._files: dict[Path, _StoreFile] = {}
        self._cache: dict[int, tuple[torch.Tensor, np.ndarray, np.ndarray, np.ndarray, GridTargets]] = {}

    def __len__(self) -> int:
        return len(self.scenes)

    @property
    def object_names(self) -> list[str]:
        return sorted({s.object_name for s in self.scenes})

    def num_trials(self) -> int:
        """Trials over all scenes (loads every scene)."""
        return sum(len(self._load(i)[1]) for i in range(len(self)))

    def __getitem__(self, i: int) -> tuple[torch.Tensor, GridTargets]:
        image, pixels, thetas, successes, targets = self._load(i)
        if not self.augment:
            return image, targets
        if self.augmentation == "any_angle":
            if self.rng.integers(2):
                image, pixels, thetas = mirror(image, pixels, thetas)
            image, pixels, thetas = rotate_about_centre(
                image, pixels, thetas, float(self.rng.uniform(-math.pi, math.pi))
            )
            height, width = self.config.image_size
            inside = (pixels[:, 0] >= 0) & (pixels[:, 0] <= width) & (pixels[:, 1] >= 0) & (pixels[:, 1] <= height)
            return image, self._targets(pixels[inside], thetas[inside], successes[inside])
        k = int(self.rng.integers(4))
        flip = self.augmentation == "dihedral" and bool(self.rng.integers(2))
        if k == 0 and not flip:
            return image, targets
        if flip:
            image, pixels, thetas = mirror(image, pixels, thetas)
        image, pixels, thetas = rotate90(image, pixels, thetas, k)
        return image, self._targets(pixels, thetas, successes)

    def _targets(self, pixels: np.ndarray, thetas: np.ndarray, successes: np.ndarray) -> GridTargets:
        return build_targets(
            pixels, thetas, successes, self.config.image_size, self.config.grid_size, self.config.angle_bins
        )

    @property
    def augment(self) -> bool:
        """Whether training items are augmented."""
        return self.augmentation != "none"

    def without_augmentation(self) -> GraspSceneDataset:
        """The same scenes, never augmented, sharing this dataset's decoded cache."""
        plain = GraspSceneDataset(self.scenes, self.config, augment=False)
        plain._cache = self._cache
        return plain

    def preload(self) -> GraspSceneDataset:
        """Decode every scene now (one pass over the files) and close them."""
        for i in range(len(self)):
            self._load(i)
        self.close()
        return self

    def close(self) -> None:
        """Close the open store files (the decoded cache stays)."""
        for store in self._files.values():
            store.dataset.close()
        self._files.clear()

    def _load(self, i: int) -> tuple[torch.Tensor, np.ndarray, np.ndarray, np.ndarray, GridTargets]:
        if i not in self._cache:
            ref = self.scenes[i]
            sample = ref if isinstance(ref, SceneSample) else self._store(ref.path).sample(ref.index)
            where = f"scene {ref.index} of {ref.path}" if isinstance(ref, StoreScene) else f"scene {i}"
            if tuple(sample.depth.shape) != self.config.image_size:
                raise ValueError(
                    f"{where} has image size {tuple(sample.depth.shape)}, the model expects "
                    f"{self.config.image_size} (set model.image_size)"
                )
            image = preprocess_rgbd(sample.rgb, sample.depth, self.config.depth_scale)[0]
            pixels = np.asarray(sample.pixels, dtype=np.float64).reshape(-1, 2)
            thetas = np.asarray(sample.thetas, dtype=np.float64).reshape(-1)
            successes = np.asarray(sample.successes).reshape(-1)
            try:
                targets = self._targets(pixels, thetas, successes)
            except (ValueError, TypeError) as error:
                raise ValueError(f"{where}: {error}") from error
            self._cache[i] = (image, pixels, thetas, successes, targets)
        return self._cache[i]

    def _store(self, path: Path) -> _StoreFile:
        if path not in self._files:
            self._files[path] = _StoreFile(path)
        return self._files[path]


def collate_scenes(items: Sequence[tuple[torch.Tensor, GridTargets]]) -> tuple[torch.Tensor, GridTargets]:
    """Stack items into ``(images (N, 4, H, W), batched GridTargets)``."""
    images, targets = zip(*items)
    return torch.stack(images), stack_targets(targets)


def make_loader(dataset: GraspSceneDataset, batch_size: int, shuffle: bool, seed: int = 0) -> DataLoader:
    """A single-process loader (the scenes are cached in memory) with a seeded shuffle."""
    if batch_size < 1:
        raise ValueError(f"batch_size must be >= 1, got {batch_size}")
    generator = torch.Generator().manual_seed(seed)
    return DataLoader(
        dataset, batch_size=batch_size, shuffle=shuffle, collate_fn=collate_scenes, generator=generator, num_workers=0
    )


def load_task_data(
    paths: Iterable[str | Path],
    config: GraspNetConfig,
    objects: Sequence[str] | None = None,
    val_fraction: float = 0.1,
    seed: int = 0,
    augment: bool | str = False,
) -> tuple[GraspSceneDataset, GraspSceneDataset]:
    """Train and validation datasets (split by scene, per object) of ``objects`` in the store files."""
    train, val = split_by_scene(scenes_in_store(paths, objects), val_fraction, seed)
    return (
        GraspSceneDataset(train, config, augment=augment, seed=seed).preload(),
        GraspSceneDataset(val, config, augment=False).preload(),
    )
