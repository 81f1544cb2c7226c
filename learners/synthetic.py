"""Synthetic grasp scenes for tests and benchmarks: a flat coloured box on a grey table, seen from
above, with trials drawn like the paper's quasi-random policy (a point in the object's bounding box,
theta uniform in (-pi, pi]). A trial succeeds when its pixel lies on the object and the jaw-closing
axis is within ``angle_tolerance`` of the object's graspable axis (its short side for a bar).

The scenes follow the store's conventions, so :func:`write_synthetic_dataset` can put them in a real
store file; :func:`synthetic_scenes` keeps them in memory.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from learners.evaluation.closed_loop import success_at_k
from learners.model.data import SceneSample

if TYPE_CHECKING:
    from learners.model.network import GraspNet

TABLE_DEPTH = 0.6  # metres from the camera to the table top
TABLE_RGB = (110, 110, 110)


@dataclass(frozen=True)
class SyntheticObject:
    """A rectangle of ``length`` x ``width`` (fractions of the image side) and ``height`` metres.

    ``grasp_axis`` is ``"short"`` (jaws close across the width, like a bar), ``"long"`` (across the
    length) or ``"any"`` (every angle works)."""

    name: str
    colour: tuple[int, int, int]
    length: float = 0.55
    width: float = 0.2
    height: float = 0.04
    grasp_axis: str = "short"
    angle_tolerance: float = math.radians(30)


def render_object(
    obj: SyntheticObject, image_size: int, centre: tuple[float, float], phi: float, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """RGB uint8, depth float32 (metres) and mask uint8 of ``obj`` with its length along ``phi``."""
    n = image_size
    centres = np.arange(n) + 0.5
    u, v = np.meshgrid(centres, centres)  # u along columns, v along rows
    du, dv = u - centre[0], v - centre[1]
    along = du * math.cos(phi) + dv * math.sin(phi)
    across = -du * math.sin(phi) + dv * math.cos(phi)
    mask = (np.abs(along) <= obj.length * n / 2) & (np.abs(across) <= obj.width * n / 2)
    rgb = np.empty((n, n, 3), dtype=np.float64)
    rgb[:] = TABLE_RGB
    rgb[mask] = obj.colour
    rgb += rng.normal(0.0, 4.0, size=rgb.shape)
    depth = np.full((n, n), TABLE_DEPTH) + rng.normal(0.0, 0.0005, size=(n, n))
    depth[mask] -= obj.height
    return (np.clip(rgb, 0, 255).astype(np.uint8), depth.astype(np.float32), mask.astype(np.uint8))


def trial_success(
    obj: SyntheticObject, mask: np.ndarray, phi: float, pixels: np.ndarray, thetas: np.ndarray
) -> np.ndarray:
    """The rule that labels synthetic trials (see the module docstring)."""
    rows = np.floor(pixels[:, 1]).astype(int)
    cols = np.floor(pixels[:, 0]).astype(int)
    on_object = mask[rows, cols].astype(bool)
    if obj.grasp_axis == "any":
        return on_object
    axis = phi + math.pi / 2 if obj.grasp_axis == "short" else phi
    diff = np.abs(np.remainder(thetas - axis + math.pi / 2, math.pi) - math.pi / 2)
    return on_object & (diff <= obj.angle_tolerance)


@dataclass
class SyntheticScene:
    """A generated scene: the sample (image + trials) and the ground truth that labels grasps."""

    sample: SceneSample
    obj: SyntheticObject
    mask: np.ndarray
    centre: tuple[float, float]
    phi: float

    def grasp_succeeds(self, pixels: np.ndarray, thetas: np.ndarray) -> np.ndarray:
        """Whether grasps at pixels ``(M, 2)`` with angles ``(M,)`` succeed (pixels off the image fail)."""
        pixels = np.asarray(pixels, dtype=np.float64).reshape(-1, 2)
        n = self.mask.shape[0]
        inside = ((pixels >= 0) & (pixels < n)).all(axis=1)
        result = np.zeros(len(pixels), dtype=bool)
        result[inside] = trial_success(
            self.obj, self.mask, self.phi, pixels[inside], np.asarray(thetas, dtype=np.float64).reshape(-1)[inside]
        )
        return result


def synthetic_scene(obj: SyntheticObject, image_size: int, num_trials: int, rng: np.random.Generator) -> SyntheticScene:
    """One scene with ``num_trials`` quasi-random trials."""
    margin = obj.length * image_size / 2 + 1
    centre = tuple(rng.uniform(margin, image_size - margin, size=2))
    phi = float(rng.uniform(-math.pi, math.pi))
    rgb, depth, mask = render_object(obj, image_size, centre, phi, rng)
    rows, cols = np.nonzero(mask)
    low = np.array([cols.min(), rows.min()], dtype=np.float64)
    high = np.array([cols.max() + 1, rows.max() + 1], dtype=np.float64)
    pixels = rng.uniform(low, high, size=(num_trials, 2)).astype(np.float32)
    thetas = (-rng.uniform(-math.pi, math.pi, size=num_trials)).astype(np.float32)  # in (-pi, pi]
    successes = trial_success(obj, mask, phi, pixels.astype(np.float64), thetas.astype(np.float64))
    sample = SceneSample(rgb=rgb, depth=depth, pixels=pixels, thetas=thetas, successes=successes, object_name=obj.name)
    return SyntheticScene(sample=sample, obj=obj, mask=mask, centre=(float(centre[0]), float(centre[1])), phi=phi)


def synthetic_scenes(
    obj: SyntheticObject, num_scenes: int, image_size: int = 32, trials_per_scene: int = 10, seed: int = 0
) -> list[SyntheticScene]:
    """``num_scenes`` in-memory scenes of one object, repeatable by ``seed``."""
    rng = np.random.default_rng(seed)
    return [synthetic_scene(obj, image_size, trials_per_scene, rng) for _ in range(num_scenes)]


def synthetic_success_at(model: GraspNet, scenes: Sequence[SyntheticScene], k: int = 1) -> float:
    """success@k of ``model`` on synthetic scenes judged offline: its ``k`` most confident grasps are labelled
    by the synthetic rule (:meth:`SyntheticScene.grasp_succeeds`) instead of being executed in the simulator,
    and scored like the closed-loop evaluation (:func:`learners.evaluation.closed_loop.success_at_k` of the
    first-success ranks)."""
    return synthetic_success(model, scenes, k)[k - 1]


def synthetic_success(model: GraspNet, scenes: Sequence[SyntheticScene], k: int) -> list[float]:
    """success@1 .. success@k of ``model`` on synthetic scenes, from one pass of the network (the ``j`` most
    confident grasps are the first ``j`` of the ``k``): :func:`synthetic_success_at` for every ``j <= k``."""
    rgb = np.stack([s.sample.rgb for s in scenes])
    depth = np.stack([s.sample.depth for s in scenes])
    proposals = model.propose_rgbd(rgb, depth, top_k=k)
    ranks = []
    for scene, props in zip(scenes, proposals):
        hits = scene.grasp_succeeds(np.array([[p.u, p.v] for p in props]), np.array([p.theta for p in props]))
        ranks.append(int(np.argmax(hits)) + 1 if hits.any() else 0)
    return [float(v) for v in success_at_k(ranks, k)]


def write_synthetic_dataset(
    path: str | Path,
    objects: Sequence[SyntheticObject],
    num_scenes: int,
    image_size: int = 32,
    trials_per_scene: int = 10,
    seed: int = 0,
) -> Path:
    """Write ``num_scenes`` scenes of each object to a store file with ``grasp_env.store.write_dataset``."""
    from grasp_env.store import SceneRecord, TrialTable, write_dataset
    from grasp_env.testing import grasp_trials, top_down_camera

    rng = np.random.default_rng(seed)
    n = image_size
    intrinsics, extrinsics = top_down_camera(n, n, focal_length=n, position=(0.0, 0.0, TABLE_DEPTH))
    scenes, trial_parts = [], []
    for obj in objects:
        for _ in range(num_scenes):
            scene_seed = int(rng.integers(2**31))
            generated = synthetic_scene(obj, n, trials_per_scene, np.random.default_rng(scene_seed))
            sample, half = generated.sample, generated.phi / 2
            scenes.append(
                SceneRecord(
                    rgb=sample.rgb,
                    depth=sample.depth,
                    mask=generated.mask,
                    intrinsics=intrinsics,
                    extrinsics=extrinsics,
                    object_name=obj.name,
                    object_pose=np.array([*generated.centre, obj.height / 2, 0.0, 0.0, math.sin(half), math.cos(half)]),
                    seed=scene_seed,
                    scene={"synthetic": True, "object": obj.name, "phi": generated.phi},
                )
            )
            trial_parts.append(
                grasp_trials(
                    np.full(len(sample.thetas), len(scenes) - 1), sample.pixels, sample.thetas, sample.successes, (n, n)
                )
            )
    trials = TrialTable.concat(trial_parts)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    write_dataset(
        path,
        scenes,
        trials,
        {
            "env_id": "synthetic",
            "env_kwargs": {"seed": seed, "trials_per_scene": trials_per_scene},
            "renderer": "learners.synthetic",
        },
    )
    return path
