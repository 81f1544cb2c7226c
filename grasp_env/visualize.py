"""Drawing of grasps, depth maps and contact sheets (OpenCV + numpy only). Images are RGB uint8 (H, W, 3).

Grasps follow :mod:`grasp_env.conventions`: a grasp at continuous pixel (u, v) with angle theta has its jaw-closing axis
along (cos theta, sin theta) in (u, v), i.e. from +u towards +v (clockwise on screen, v points down).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import cv2
import numpy as np

from grasp_env.conventions import action_to_pixel
from grasp_env.sim.gripper import GRIPPER_MAX_OPENING
from grasp_env.validate import check_int

if TYPE_CHECKING:
    from grasp_env.collection.clearing import ClearingStep
    from grasp_env.store import GraspDataset

SUCCESS_RGB = (0, 255, 0)
FAILURE_RGB = (255, 0, 0)
_SHIFT = 4  # cv2 fixed-point bits: sub-pixel accurate end points


def _check_rgb(image: np.ndarray, name: str = "rgb") -> np.ndarray:
    image = np.asarray(image)
    if image.dtype != np.uint8 or image.ndim != 3 or image.shape[2] != 3:
        raise ValueError(f"{name}: expected an (H, W, 3) uint8 image, got {image.dtype} {image.shape}")
    return image


def opening_in_pixels(
    intrinsics: np.ndarray,
    depth: np.ndarray,
    pixels: np.ndarray,
    thetas: np.ndarray,
    opening_m: float = GRIPPER_MAX_OPENING,
) -> np.ndarray:
    """Length in pixels of an opening of ``opening_m`` along each grasp's jaw axis at the depth under it."""
    pixels = np.asarray(pixels, dtype=np.float64).reshape(-1, 2)
    thetas = np.asarray(thetas, dtype=np.float64).reshape(-1)
    height, width = depth.shape
    cols = np.clip(np.floor(pixels[:, 0]).astype(int), 0, width - 1)  # u = W lies on the last column's edge
    rows = np.clip(np.floor(pixels[:, 1]).astype(int), 0, height - 1)
    z = depth[rows, cols].astype(np.float64)
    fx, fy = intrinsics[0, 0], intrinsics[1, 1]
    return opening_m / z * np.hypot(fx * np.cos(thetas), fy * np.sin(thetas))


def draw_grasps(
    rgb: np.ndarray,
    pixels: np.ndarray,
    thetas: np.ndarray,
    success: np.ndarray,
    opening_px: float | np.ndarray,
    jaw_px: float | np.ndarray | None = None,
    scale: int = 1,
    thickness: int = 1,
) -> np.ndarray:
    """A copy of ``rgb`` (upscaled ``scale`` times, nearest) with each grasp drawn.

    A grasp is a line of length ``opening_px`` (image pixels) along its jaw-closing axis, centred on its
    pixel, with a bar of length ``jaw_px`` (default: a third of the opening, at least 3 px) across each end
    for the jaws; green for success, red for failure (successes drawn on top).
    """
    image = _check_rgb(rgb)
    pixels = np.asarray(pixels, dtype=np.float64)
    if pixels.ndim != 2 or pixels.shape[1] != 2:
        raise ValueError(f"pixels: expected shape (n, 2), got {pixels.shape}")
    n = len(pixels)
    thetas = np.asarray(thetas, dtype=np.float64)
    success = np.asarray(success)
    if thetas.shape != (n,) or success.shape != (n,):
        raise ValueError(f"thetas and success: expected shape ({n},), got {thetas.shape} and {success.shape}")
    if success.dtype != np.bool_:
        raise TypeError(f"success: expected bool, got {success.dtype}")
    opening = np.broadcast_to(np.asarray(opening_px, dtype=np.float64), (n,))
    jaw = np.maximum(opening / 3, 3.0) if jaw_px is None else np.broadcast_to(np.asarray(jaw_px, float), (n,))
    if not (np.isfinite(pixels).all() and np.isfinite(thetas).all() and np.isfinite(opening).all()):
        raise ValueError("draw_grasps: pixels, thetas and opening_px must be finite")
    check_int("scale", scale, 1)
    out = np.ascontiguousarray(image.repeat(scale, axis=0).repeat(scale, axis=1))
    one = 1 << _SHIFT

    def point(uv: np.ndarray) -> tuple[int, int]:
        # continuous (u, v) -> cv2 pixel-centre coordinates of the upscaled image, fixed point
        return round((uv[0] * scale - 0.5) * one), round((uv[1] * scale - 0.5) * one)

    for k in sorted(range(n), key=lambda k: bool(success[k])):
        colour = SUCCESS_RGB if success[k] else FAILURE_RGB
        axis = np.array([np.cos(thetas[k]), np.sin(thetas[k])])
        across = np.array([-axis[1], axis[0]])
        centre = pixels[k]
        ends = [centre - axis * opening[k] / 2, centre + axis * opening[k] / 2]
        cv2.line(out, point(ends[0]), point(ends[1]), colour, thickness, cv2.LINE_8, _SHIFT)
        for end in ends:
            cv2.line(
                out,
                point(end - across * jaw[k] / 2),
                point(end + across * jaw[k] / 2),
                colour,
                thickness + 1,
                cv2.LINE_8,
                _SHIFT,
            )
    return out


def depth_to_rgb(depth: np.ndarray, near: float | None = None, far: float | None = None) -> np.ndarray:
    """A depth map (metres) as a colour image: near is bright (viridis), NaN/inf black."""
    depth = np.asarray(depth, dtype=np.float64)
    if depth.ndim != 2:
        raise ValueError(f"depth: expected an (H, W) array, got shape {depth.shape}")
    finite = np.isfinite(depth)
    lo = near if near is not None else (depth[finite].min() if finite.any() else 0.0)
    hi = far if far is not None else (depth[finite].max() if finite.any() else 1.0)
    scaled = np.zeros(depth.shape, dtype=np.uint8)
    if hi > lo:
        scaled[finite] = np.round(255 * (hi - np.clip(depth[finite], lo, hi)) / (hi - lo)).astype(np.uint8)
    coloured = cv2.cvtColor(cv2.applyColorMap(scaled, cv2.COLORMAP_VIRIDIS), cv2.COLOR_BGR2RGB)
    coloured[~finite] = 0
    return coloured


def contact_sheet(
    tiles: Sequence[np.ndarray],
    columns: int,
    labels: Sequence[str] | None = None,
    pad: int = 4,
    background: tuple[int, int, int] = (255, 255, 255),
) -> np.ndarray:
    """Tiles (RGB uint8, any sizes) in a grid of ``columns``, each with an optional label above it."""
    if not tiles:
        raise ValueError("contact_sheet: no tiles")
    if columns < 1:
        raise ValueError(f"columns: expected >= 1, got {columns}")
    if labels is not None and len(labels) != len(tiles):
        raise ValueError(f"labels: {len(labels)} for {len(tiles)} tiles")
    tiles = [_check_rgb(t, f"tile {i}") for i, t in enumerate(tiles)]
    label_h = 14 if labels is not None else 0
    cell_h = max(t.shape[0] for t in tiles) + label_h
    cell_w = max(t.shape[1] for t in tiles)
    rows = -(-len(tiles) // columns)
    sheet = np.empty((rows * (cell_h + pad) + pad, columns * (cell_w + pad) + pad, 3), dtype=np.uint8)
    sheet[:] = background
    for i, tile in enumerate(tiles):
        top = pad + (i // columns) * (cell_h + pad)
        left = pad + (i % columns) * (cell_w + pad)
        if labels is not None:
            cv2.putText(
                sheet, labels[i], (left, top + label_h - 4), cv2.FONT_HERSHEY_SIMPLEX, 0.35, (0, 0, 0), 1, cv2.LINE_AA
            )
        sheet[top + label_h : top + label_h + tile.shape[0], left : left + tile.shape[1]] = tile
    return sheet


def save_png(path: str | Path, rgb: np.ndarray) -> Path:
    """Write an RGB image as PNG (creating parent folders).

    :raises OSError: with the errno and the path when the folder cannot be made or the file written (a file where
        a folder should be, no permission, a full disk): ``cv2.imwrite`` only says False.
    """
    path = Path(path)
    encoded, png = cv2.imencode(".png", cv2.cvtColor(_check_rgb(rgb), cv2.COLOR_RGB2BGR))
    if not encoded:
        raise ValueError(f"rgb: OpenCV could not encode an image of shape {rgb.shape} as PNG")
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(png.tobytes())
    return path


def spread_rows(object_names: np.ndarray, count: int) -> np.ndarray:
    """Up to ``count`` scene rows taken round-robin over objects (first scenes of each object first)."""
    groups = [np.flatnonzero(object_names == name) for name in sorted(set(object_names.tolist()))]
    picked: list[int] = []
    depth = 0
    while len(picked) < count and any(depth < len(g) for g in groups):
        picked.extend(int(g[depth]) for g in groups if depth < len(g))
        depth += 1
    return np.asarray(picked[:count], dtype=np.int64)


def dataset_contact_sheet(
    dataset: GraspDataset, max_scenes: int = 16, columns: int = 4, scale: int = 2, with_depth: bool = True
) -> np.ndarray:
    """Contact sheet of a dataset's scenes (spread over objects): RGB (and depth) with their grasps drawn."""
    if dataset.num_scenes == 0:
        raise ValueError(f"{dataset.path}: no scenes to draw")
    tiles, labels = [], []
    for row in spread_rows(dataset.object_names, max_scenes):
        scene, trials = dataset.scene(int(row)), dataset.trials_for_scene(int(row))
        opening = opening_in_pixels(scene.intrinsics, scene.depth, trials.pixel, trials.theta)
        views = [scene.rgb] + ([depth_to_rgb(scene.depth)] if with_depth else [])
        drawn = [draw_grasps(v, trials.pixel, trials.theta, trials.success, opening, scale=scale) for v in views]
        tiles.append(np.concatenate(drawn, axis=1))
        labels.append(f"{scene.object_name} #{row}: {int(trials.success.sum())}/{len(trials)}")
    return contact_sheet(tiles, columns=min(columns, len(tiles)), labels=labels)


def clearing_sheet(steps: Sequence[ClearingStep], scale: int = 3, columns: int = 8) -> np.ndarray:
    """A recorded clearing round step by step (:func:`grasp_env.collection.clearing.record_round`): each image the
    policy saw with the grasp it chose drawn (green: the object lifted and taken away, red: a failure), labelled with
    the step, the objects on the table and what came of the grasp (the object cleared, the failure, or a decline),
    then the table at the end."""
    if not steps:
        raise ValueError("clearing_sheet: no steps recorded")
    tiles, labels = [], []
    for number, step in enumerate(steps, start=1):
        rgb = _check_rgb(step.rgb, f"step {number}'s rgb")
        if step.grasp is None:
            tiles.append(draw_grasps(rgb, np.zeros((0, 2)), np.zeros(0), np.zeros(0, bool), 0.0, scale=scale))
            last = number == len(steps)
            labels.append(f"end: {len(step.objects)} left" if last else f"{number}: declined, {len(step.objects)} left")
            continue
        height, width = rgb.shape[:2]
        pixel, theta = action_to_pixel(step.grasp, width, height)
        opening = opening_in_pixels(step.intrinsics, step.depth, pixel[None], np.array([theta]))
        tiles.append(
            draw_grasps(
                rgb, pixel[None], np.array([theta]), np.array([step.success]), opening, scale=scale, thickness=2
            )
        )
        outcome = step.grasped if step.success else step.failure_reason
        labels.append(f"{number}: {len(step.objects)} on table, {outcome}")
    return contact_sheet(tiles, columns=min(columns, len(tiles)), labels=labels)
