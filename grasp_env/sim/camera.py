"""Pinhole camera model: intrinsics, extrinsics, depth-buffer decoding, pixel <-> world.

Pure numpy (no pybullet), so every conversion can be tested on its own. The pixel, camera-frame and action
conventions it follows are written out in :mod:`grasp_env.conventions`, which also holds the action <-> pixel
conversions and the depth channel's encoding.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from grasp_env.conventions import wrap_angle
from grasp_env.validate import check_float

#: OpenCV camera frame -> OpenGL eye frame (y up, looking down -z).
_CV_TO_GL = np.diag([1.0, -1.0, -1.0])


@dataclass(frozen=True)
class CameraIntrinsics:
    """A pinhole camera with square pixels, given the way pybullet renders it.

    :param width: image width in pixels.
    :param height: image height in pixels.
    :param fov_y_deg: vertical field of view in degrees.
    :param near: near clipping plane in metres (> 0).
    :param far: far clipping plane in metres.
    :param fov_x_deg: horizontal field of view in degrees; None (the default): square pixels, the horizontal
        field of view following from the vertical one and the aspect ratio.
    """

    width: int
    height: int
    fov_y_deg: float
    near: float
    far: float
    fov_x_deg: float | None = None

    def __post_init__(self) -> None:
        if self.width < 1 or self.height < 1:
            raise ValueError(f"image size must be positive, got {self.width} x {self.height}")
        if not 0.0 < self.near < self.far:
            raise ValueError(f"need 0 < near < far, got near={self.near}, far={self.far}")
        check_float("fov_y_deg", self.fov_y_deg, 0, 180, exclusive_minimum=True, exclusive_maximum=True)
        if self.fov_x_deg is not None:
            check_float("fov_x_deg", self.fov_x_deg, 0, 180, exclusive_minimum=True, exclusive_maximum=True)

    @property
    def focal_length(self) -> float:
        """Focal length in pixels (the same along u and v)."""
        return 0.5 * self.height / np.tan(np.deg2rad(self.fov_y_deg) / 2.0)

    @property
    def focal_length_x(self) -> float:
        """Focal length in pixels along u (:attr:`focal_length` for square pixels)."""
        if self.fov_x_deg is None:
            return self.focal_length
        return 0.5 * self.width / np.tan(np.deg2rad(self.fov_x_deg) / 2.0)

    @property
    def matrix(self) -> np.ndarray:
        """The 3 x 3 matrix K in the continuous pixel convention (principal point at the image centre)."""
        f = self.focal_length
        return np.array([[self.focal_length_x, 0.0, self.width / 2.0], [0.0, f, self.height / 2.0], [0.0, 0.0, 1.0]])

    def projection_matrix(self, sample_offset: tuple[float, float] = (0.0, 0.0)) -> list[float]:
        """OpenGL projection matrix, column-major, as pybullet's ``getCameraImage`` takes it.

        ``sample_offset`` is where the renderer samples pixel (i, j), relative to its centre
        (j + 0.5, i + 0.5), in pixels along (u, v): the matrix is shifted so that the sample lands on
        the centre, and the rendered image agrees with :attr:`matrix` to a fraction of a pixel.
        """
        f = 1.0 / np.tan(np.deg2rad(self.fov_y_deg) / 2.0)
        aspect = self.width / self.height
        n, fa = self.near, self.far
        shift_x = -2.0 * sample_offset[0] / self.width
        shift_y = 2.0 * sample_offset[1] / self.height
        scale_x = f / aspect if self.fov_x_deg is None else 1.0 / np.tan(np.deg2rad(self.fov_x_deg) / 2.0)
        proj = np.array(
            [
                [scale_x, 0.0, shift_x, 0.0],
                [0.0, f, shift_y, 0.0],
                [0.0, 0.0, (fa + n) / (n - fa), 2.0 * fa * n / (n - fa)],
                [0.0, 0.0, -1.0, 0.0],
            ]
        )
        return proj.T.reshape(-1).tolist()

    def depth_buffer_to_metres(self, z_buffer: np.ndarray) -> np.ndarray:
        """Converts pybullet's non-linear depth buffer (values in [0, 1]) to metric depth (float32)."""
        z = np.asarray(z_buffer, dtype=np.float64)
        return (self.far * self.near / (self.far - (self.far - self.near) * z)).astype(np.float32)


@dataclass(frozen=True)
class Camera:
    """A camera at a fixed pose: intrinsics plus the camera-to-world transform (OpenCV camera frame)."""

    intrinsics: CameraIntrinsics
    pose: np.ndarray  # (4, 4) camera-to-world

    def view_matrix(self) -> list[float]:
        """OpenGL view matrix (world -> eye), column-major, as pybullet takes it."""
        gl_pose = self.pose.copy()
        gl_pose[:3, :3] = self.pose[:3, :3] @ _CV_TO_GL
        return np.linalg.inv(gl_pose).T.reshape(-1).tolist()

    def pixel_to_world(self, pixel: np.ndarray, depth: np.ndarray | float) -> np.ndarray:
        """Deprojects continuous pixels ``(..., 2)`` with their depth ``(...)`` to world points ``(..., 3)``."""
        return deproject(pixel, depth, self.intrinsics.matrix, self.pose)

    def world_to_camera(self, points: np.ndarray) -> np.ndarray:
        """World points ``(..., 3)`` in the camera frame."""
        points = np.asarray(points, dtype=np.float64)
        return (points - self.pose[:3, 3]) @ self.pose[:3, :3]

    def world_to_pixel(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Projects world points ``(..., 3)``; returns continuous pixels ``(..., 2)`` and depths ``(...)``."""
        cam = self.world_to_camera(points)
        K = self.intrinsics.matrix
        depth = cam[..., 2]
        u = K[0, 0] * cam[..., 0] / depth + K[0, 2]
        v = K[1, 1] * cam[..., 1] / depth + K[1, 2]
        return np.stack([u, v], axis=-1), depth

    def image_angle_to_world_direction(self, theta: float) -> np.ndarray:
        """The world direction (unit 3-vector) of an image-plane direction at angle ``theta`` from +u to +v."""
        direction = self.pose[:3, :3] @ np.array([np.cos(theta), np.sin(theta), 0.0])
        return direction / np.linalg.norm(direction)

    def world_direction_to_image_angle(self, direction: np.ndarray) -> float:
        """Inverse of :meth:`image_angle_to_world_direction`, wrapped to (-pi, pi]."""
        local = self.pose[:3, :3].T @ np.asarray(direction, dtype=np.float64)
        return wrap_angle(float(np.arctan2(local[1], local[0])))


def deproject(
    pixel: np.ndarray, depth: np.ndarray | float, intrinsics: np.ndarray, camera_to_world: np.ndarray
) -> np.ndarray:
    """Continuous pixels ``(..., 2)`` with depths ``(...)`` -> world points ``(..., 3)``, for a camera given
    by its K matrix and camera-to-world transform (as the store keeps them)."""
    pixel = np.asarray(pixel, dtype=np.float64)
    depth = np.asarray(depth, dtype=np.float64)
    K = np.asarray(intrinsics, dtype=np.float64)
    x = (pixel[..., 0] - K[0, 2]) / K[0, 0] * depth
    y = (pixel[..., 1] - K[1, 2]) / K[1, 1] * depth
    points_cam = np.stack([x, y, depth], axis=-1)
    return points_cam @ camera_to_world[:3, :3].T + camera_to_world[:3, 3]
