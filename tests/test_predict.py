"""scripts/predict.py and learners.evaluation.predict: a user's images in, grasps in the camera frame out."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest
import torch

import learners.evaluation.closed_loop as ev
from learners.evaluation.predict import ImageError, check_rgbd, load_rgbd, predict_grasps
from learners.model.checkpoint import load_model, save_checkpoint
from learners.model.network import GraspNet, GraspNetConfig

ROOT = Path(__file__).resolve().parents[1]
SIZE = 32


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory) -> Path:
    torch.manual_seed(0)
    model = GraspNet(GraspNetConfig(image_size=(SIZE, SIZE), grid_size=4, channels=(8, 16, 16), fcc_hidden=(16,)))
    return save_checkpoint(tmp_path_factory.mktemp("ckpt") / "model.pt", model)


def write_pngs(folder: Path, rgb: np.ndarray, depth_m: np.ndarray) -> tuple[Path, Path]:
    rgb_path, depth_path = folder / "rgb.png", folder / "depth.png"
    cv2.imwrite(str(rgb_path), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
    cv2.imwrite(str(depth_path), np.round(depth_m * 1000).astype(np.uint16))  # 16-bit millimetres
    return rgb_path, depth_path


def test_an_env_image_saved_as_pngs_gives_the_evaluations_top_grasp(tmp_path, checkpoint):
    model = load_model(checkpoint)
    (scene,) = ev.make_heldout_scenes(["box"], 1, 0, {"robot": "gripper", "image_size": SIZE})
    (actions,) = ev.network_actions(model, [scene], k=1)
    rgb_path, depth_path = write_pngs(tmp_path, scene.rgb, scene.depth)
    rgb, depth = load_rgbd(rgb_path, depth_path, 0.001)
    assert np.array_equal(rgb, scene.rgb)
    K = scene.intrinsics
    (best,) = predict_grasps(model, rgb, depth, (K[0, 0], K[1, 1], K[0, 2], K[1, 2]), top_k=1)
    u = (actions[0, 0] + 1) / 2 * SIZE
    v = (actions[0, 1] + 1) / 2 * SIZE
    assert (best.u, best.v) == pytest.approx((u, v), abs=1e-4)
    assert np.isclose(np.cos(2 * best.theta), np.cos(2 * np.pi * actions[0, 2]), atol=1e-4)
    # the pose in the camera frame is the env's deprojection of that pixel
    camera_point = np.linalg.inv(scene.extrinsics) @ np.array([*_env_point(scene, best), 1.0])
    assert best.pose[:3, 3] == pytest.approx(camera_point[:3], abs=2e-3)


def _env_point(scene, best) -> np.ndarray:
    from grasp_env.sim.camera import deproject

    row, col = int(best.v), int(best.u)
    return deproject(np.array([best.u, best.v]), scene.depth[row, col], scene.intrinsics, scene.extrinsics)


def run_predict(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, str(ROOT / "scripts" / "predict.py"), *args],
        capture_output=True,
        text=True,
        env={"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin"},
        timeout=120,
    )


def test_the_script_prints_grasps_and_draws_them(tmp_path, checkpoint):
    rng = np.random.default_rng(0)
    rgb = rng.integers(0, 255, (60, 80, 3), dtype=np.uint8)
    depth = np.full((60, 80), 0.5)
    depth[20:40, 30:50] = 0.45
    rgb_path, depth_path = write_pngs(tmp_path, rgb, depth)
    out = tmp_path / "picture.png"
    result = run_predict(
        "--checkpoint", str(checkpoint), "--rgb", str(rgb_path), "--depth", str(depth_path),
        "--intrinsics", "70", "70", "40", "30", "--top-k", "3", "--out", str(out),
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    assert result.stdout.count("confidence") == 3 and "position (" in result.stdout
    picture = cv2.imread(str(out))
    assert picture is not None and picture.shape == (60, 80, 3)


@pytest.mark.parametrize(
    "case, message",
    [
        ("all_zero", "every pixel is 0"),
        ("metres_as_mm", "unknown units"),
        ("mismatch", "align them"),
        ("eight_bit", "8-bit depth"),
        ("grey_rgb", "colour image"),
    ],
)
def test_the_script_refuses_images_it_cannot_use(tmp_path, checkpoint, case, message):
    rgb = np.zeros((40, 40, 3), np.uint8)
    depth = np.full((40, 40), 500, np.uint16)
    if case == "all_zero":
        depth[:] = 0
    elif case == "metres_as_mm":
        depth[:] = 1  # 1 mm: a depth saved in metres and cast
    elif case == "mismatch":
        depth = np.full((30, 40), 500, np.uint16)
    elif case == "eight_bit":
        depth = np.full((40, 40), 50, np.uint8)
    rgb_path, depth_path = tmp_path / "rgb.png", tmp_path / "depth.png"
    cv2.imwrite(str(rgb_path), rgb[..., 0] if case == "grey_rgb" else rgb)
    cv2.imwrite(str(depth_path), depth)
    result = run_predict("--checkpoint", str(checkpoint), "--rgb", str(rgb_path), "--depth", str(depth_path))
    assert result.returncode == 2 and result.stderr.startswith("error: ") and message in result.stderr, result.stderr


def test_check_rgbd_refuses_a_wrong_rgb_shape():
    with pytest.raises(ImageError, match="uint8"):
        check_rgbd(np.zeros((8, 8), np.uint8), np.ones((8, 8), np.float32))
