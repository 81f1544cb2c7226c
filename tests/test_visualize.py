"""Tests of grasp_env.visualize (the grasp drawing, contact sheets) and of scripts/inspect_dataset.py
(the store's summary)."""

from __future__ import annotations

import errno
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest
from store_helpers import STORE_ATTRS

from grasp_env.cli import user_error_message
from grasp_env.store import GraspDataset, summarize, write_dataset
from grasp_env.testing import random_store_data
from grasp_env.visualize import (
    FAILURE_RGB,
    SUCCESS_RGB,
    contact_sheet,
    dataset_contact_sheet,
    draw_grasps,
    opening_in_pixels,
    save_png,
)

REPO = Path(__file__).resolve().parents[1]


def grey(height: int = 64, width: int = 64) -> np.ndarray:
    return np.full((height, width, 3), 128, dtype=np.uint8)


def colour_at(image: np.ndarray, u: float, v: float) -> tuple[int, ...]:
    return tuple(int(c) for c in image[int(np.floor(v)), int(np.floor(u))])


def coloured_near(image: np.ndarray, u: float, v: float, colour: tuple[int, int, int], radius: int = 1) -> bool:
    i, j = int(np.floor(v)), int(np.floor(u))
    patch = image[max(0, i - radius) : i + radius + 1, max(0, j - radius) : j + radius + 1].reshape(-1, 3)
    return bool((patch == colour).all(axis=1).any())


@pytest.mark.parametrize("theta", [0.0, np.pi / 2, np.pi / 4, -np.pi / 3, 2.0])
def test_draw_grasps_follows_theta_and_colours(theta: float) -> None:
    centre = np.array([32.5, 30.5])
    opening = 30.0
    axis = np.array([np.cos(theta), np.sin(theta)])  # from +u towards +v
    across = np.array([-axis[1], axis[0]])
    for success, colour in ((True, SUCCESS_RGB), (False, FAILURE_RGB)):
        image = draw_grasps(grey(), centre[None], np.array([theta]), np.array([success]), opening)
        assert image.shape == (64, 64, 3)
        for t in (-0.4, -0.2, 0.2, 0.4):  # along the jaw axis: drawn
            assert coloured_near(image, *(centre + t * opening * axis), colour), (theta, t)
        for end in (-0.5, 0.5):  # jaws: bars across the axis at both ends
            assert coloured_near(image, *(centre + end * opening * axis + 3 * across), colour)
        for t in (-0.4, -0.2, 0.2, 0.4):  # across the axis, away from the jaws: untouched
            assert colour_at(image, *(centre + t * opening * across)) == (128, 128, 128), (theta, t)
        other = FAILURE_RGB if success else SUCCESS_RGB
        assert not (image.reshape(-1, 3) == other).all(axis=1).any()
    same = draw_grasps(grey(), centre[None], np.array([theta + np.pi]), np.array([True]), opening)
    assert np.array_equal(same, draw_grasps(grey(), centre[None], np.array([theta]), np.array([True]), opening))


def test_draw_grasps_scale_and_input_checks() -> None:
    image = grey(20, 30)
    drawn = draw_grasps(image, np.array([[15.0, 10.0]]), np.array([0.0]), np.array([True]), 10.0, scale=3)
    assert drawn.shape == (60, 90, 3) and coloured_near(drawn, 15.0 * 3 + 12, 30.0, SUCCESS_RGB)
    assert np.array_equal(image, grey(20, 30))  # the input is not modified
    with pytest.raises(ValueError, match="pixels"):
        draw_grasps(image, np.zeros(2), np.zeros(1), np.array([True]), 5.0)
    with pytest.raises(TypeError, match="success"):
        draw_grasps(image, np.zeros((1, 2)), np.zeros(1), np.array([1]), 5.0)
    with pytest.raises(ValueError, match="rgb"):
        draw_grasps(image.astype(np.float32), np.zeros((1, 2)), np.zeros(1), np.array([True]), 5.0)


def test_opening_in_pixels_is_the_pinhole_projection() -> None:
    k = np.array([[200.0, 0, 32], [0, 100.0, 32], [0, 0, 1]])
    depth = np.full((64, 64), 0.5)
    px = opening_in_pixels(k, depth, np.array([[10.0, 10.0], [10.0, 10.0]]), np.array([0.0, np.pi / 2]), 0.085)
    assert np.allclose(px, [200 * 0.085 / 0.5, 100 * 0.085 / 0.5])


def test_contact_sheet_and_inspect_script(tmp_path: Path) -> None:
    scenes, trials = random_store_data(5, height=32, width=32, objects=("box", "mug"))
    path = tmp_path / "d.h5"
    write_dataset(path, scenes, trials, STORE_ATTRS)
    with GraspDataset(path) as ds:
        sheet = dataset_contact_sheet(ds, max_scenes=3, columns=2, scale=2, with_depth=True)
        assert sheet.shape[1] == 2 * 2 * 64 + 3 * 4 and sheet.shape[0] > 2 * 64
        assert (sheet.reshape(-1, 3) == SUCCESS_RGB).all(axis=1).any()
        assert (sheet.reshape(-1, 3) == FAILURE_RGB).all(axis=1).any()
        summary = summarize(ds)
    assert contact_sheet([grey(4, 4)] * 3, columns=2, pad=1).shape == (2 * 5 + 1, 2 * 5 + 1, 3)
    out = tmp_path / "sheet.png"
    run = subprocess.run(
        [
            sys.executable,
            str(REPO / "scripts" / "inspect_dataset.py"),
            str(path),
            "--sheet",
            str(out),
            "--max-scenes",
            "4",
        ],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert run.returncode == 0, run.stderr
    assert cv2.imread(str(out)) is not None
    for name in ("box", "mug"):
        expected = trials.success[
            np.isin(trials.scene_index, [i for i, s in enumerate(scenes) if s.object_name == name])
        ].mean()
        assert abs(summary["objects"][name]["success_ratio"] - expected) < 1e-12
        assert f"{expected:.3f}" in run.stdout
    assert f"{len(scenes)} scenes, {len(trials)} trials" in run.stdout
    for reason, count in zip(*np.unique(trials.failure_reason, return_counts=True)):
        assert f"{reason} {count}" in run.stdout


def test_a_png_that_cannot_be_written_raises_the_os_error_the_scripts_print_as_one_line(tmp_path):
    # cv2.imwrite only returns False; the scripts printed a traceback for the OSError without errno raised then.
    image = grey(4, 6)
    image[1, 2] = SUCCESS_RGB
    written = save_png(tmp_path / "new" / "ok.png", image)
    assert np.array_equal(cv2.cvtColor(cv2.imread(str(written)), cv2.COLOR_BGR2RGB), image)
    (tmp_path / "a_file").write_text("")
    for target, codes in (
        (tmp_path / "a_file" / "pictures" / "p.png", {errno.ENOTDIR, errno.EEXIST}),  # a folder under a file
        (tmp_path / ("x" * 300 + ".png"), {errno.ENAMETOOLONG}),
    ):
        with pytest.raises(OSError) as caught:
            save_png(target, image)
        assert caught.value.errno in codes
        message = user_error_message(caught.value)
        assert message is not None and str(tmp_path) in message and "\n" not in message
