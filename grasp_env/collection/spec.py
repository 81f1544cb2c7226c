"""The typed specification of a collection run (:func:`grasp_env.collection.collector.collect`), free of the simulator
so that configs (``learners.experiment.run.DataSpec`` builds on it) can hold and check one without importing
pybullet."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from grasp_env.cli import ShowProgress
from grasp_env.collection.workers import check_backend
from grasp_env.conventions import SCENE_LAYOUTS, check_num_objects
from grasp_env.validate import check_choice, check_float, check_int

#: The success ratio below which ``min_positives`` takes effect (docs/design/collection.md).
BALANCE_THRESHOLD = 0.05


@dataclass(frozen=True)
class CollectionSpec:
    """How a collection run samples each object (see :mod:`grasp_env.collection.collector`).

    Every field but ``workers``, ``backend`` and ``address`` shapes the file's content and is recorded in it: an
    existing file is resumed only with the same values, and the same spec and objects give the same file for any
    number of workers on either backend.

    :param trials_per_object: grasp trials per object on its base scenes.
    :param trials_per_scene: trials on each scene (the scene is replayed between them).
    :param seed: the run's seed; scene ``i`` uses ``SeedSequence([seed, i])``.
    :param robot: the env's ``robot`` (``gripper`` or ``ur10``).
    :param image_size: the image side, or ``(height, width)``.
    :param min_positives: class balance: the successes an object with a low success ratio must reach; 0: off.
    :param balance_threshold: the base success ratio below which ``min_positives`` applies.
    :param max_extra_scenes: the most extra scenes per object; None: 10x its base scenes.
    :param renderer: the env's renderer (``tiny`` or ``opengl``).
    :param workers: env workers; 0 collects in the calling process. Not part of the content.
    :param backend: where the workers run (:mod:`grasp_env.collection.workers`): ``local`` processes or ``ray`` actors.
    :param address: the Ray cluster to join (``"auto"``, ``"host:6379"``); None starts a local one.
    :param layout: ``single`` (one object per scene, the objects cycling) or ``pile`` / ``packed`` (``num_objects``
        drawn from all the objects in every scene; the run's one "object" is then its layout, whose trials,
        balance and summary are counted as one object's).
    :param randomization: the env's domain randomization (:func:`grasp_env.sim.randomization.randomization_argument`:
        ``"default"`` or a config mapping); None: nominal. Each scene's draw is stored with the scene.
    """

    trials_per_object: int = 1000
    trials_per_scene: int = 10
    seed: int = 0
    robot: str = "gripper"
    image_size: int | tuple[int, int] = 128
    min_positives: int = 0
    balance_threshold: float = BALANCE_THRESHOLD
    max_extra_scenes: int | None = None
    renderer: str = "tiny"
    workers: int = 1
    backend: str = "local"
    address: str | None = None
    layout: str = "single"
    num_objects: int = 1
    randomization: Any = None

    def __post_init__(self) -> None:
        check_choice("layout", self.layout, SCENE_LAYOUTS)
        if self.layout != "single":
            check_num_objects(self.num_objects, self.layout)  # 1 to MAX_SCENE_OBJECTS[layout]
        check_int("num_objects", self.num_objects, 1)
        if self.layout == "single" and self.num_objects != 1:
            raise ValueError(
                f"num_objects: layout 'single' holds one object, got {self.num_objects}; give layout "
                f"'pile' or 'packed' for scenes of several objects"
            )
        check_int("trials_per_object", self.trials_per_object, 1)
        check_int("trials_per_scene", self.trials_per_scene, 1)
        check_int("seed", self.seed, 0)
        check_int("min_positives", self.min_positives, 0)
        check_int("workers", self.workers, 0)
        check_backend(self.backend, self.address, self.workers)
        if self.max_extra_scenes is not None:
            check_int("max_extra_scenes", self.max_extra_scenes, 0)
        check_float("balance_threshold", self.balance_threshold, 0, 1, note="a ratio")
        _ = self.image_shape  # validates image_size

    @property
    def image_shape(self) -> tuple[int, int]:
        """``(height, width)`` of the images."""
        image_size: Any = self.image_size  # as given, checked here
        size = (image_size, image_size) if np.isscalar(image_size) else tuple(image_size)
        if len(size) != 2:
            raise ValueError(f"image_size: expected an int or (height, width), got {self.image_size!r}")
        return check_int("image_size", size[0], 8), check_int("image_size", size[1], 8)

    @property
    def base_scenes(self) -> int:
        """Base scenes per object."""
        return math.ceil(self.trials_per_object / self.trials_per_scene)

    @property
    def extra_scene_cap(self) -> int:
        """The most extra scenes per object (``max_extra_scenes``, by default 10x the base scenes)."""
        return 10 * self.base_scenes if self.max_extra_scenes is None else int(self.max_extra_scenes)

    def content(self) -> dict[str, Any]:
        """The fields that shape the data (all but ``workers``, ``backend``, ``address``), JSON-able: what a cache
        key hashes."""
        height, width = self.image_shape
        return {
            "trials": int(self.trials_per_object),
            "trials_per_scene": int(self.trials_per_scene),
            "seed": int(self.seed),
            "robot": self.robot,
            "image_size": height if height == width else [height, width],
            "min_positives": int(self.min_positives),
            "balance_threshold": float(self.balance_threshold),
            "max_extra_scenes": self.extra_scene_cap,
            "renderer": self.renderer,
            **({} if self.layout == "single" else {"layout": self.layout, "num_objects": int(self.num_objects)}),
        }


class CollectFn(Protocol):
    """The signature of :func:`grasp_env.collection.collector.collect`, for code that is handed the collector instead of
    importing the simulator (``learners``): collects, resumes or reuses ``objects`` at ``path`` as ``spec`` says and
    returns a result with ``path`` and ``summary``."""

    def __call__(self, path: Path, objects: Sequence[str], spec: CollectionSpec, *, progress: ShowProgress) -> Any: ...
