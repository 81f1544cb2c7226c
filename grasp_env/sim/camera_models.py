"""Models of real RGBD cameras: fields of view, native resolution and working range, with presets.

The env renders a camera model at its own ``image_size`` with the model's fields of view: the image a network
sees is the camera's native image resized to that size (non-square pixels when the aspect ratios differ), as
training resizes, and :meth:`CameraModel.intrinsics_at` gives the K of either. Figures: docs/guides/sim-to-real.md.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np

from grasp_env.sim.camera import CameraIntrinsics

__all__ = ["CAMERA_MODELS", "CameraModel", "resolve_camera_model"]


@dataclass(frozen=True)
class CameraModel:
    """A depth camera's model.

    :param name: the preset's name.
    :param fov_x_deg: horizontal field of view (degrees); None: square pixels at any image size.
    :param fov_y_deg: vertical field of view (degrees).
    :param width: the native width (pixels) its fields of view are given at.
    :param height: the native height (pixels).
    :param min_depth: the nearest depth (m) it measures; nearer surfaces read 0 (no depth). 0: none.
    :param near: the renderer's near clipping plane (m).
    :param far: the renderer's far clipping plane (m).
    """

    name: str
    fov_y_deg: float
    width: int
    height: int
    fov_x_deg: float | None = None
    min_depth: float = 0.0
    near: float = 0.05
    far: float = 2.0

    def __post_init__(self) -> None:
        CameraIntrinsics(self.width, self.height, self.fov_y_deg, self.near, self.far, self.fov_x_deg)
        if not 0.0 <= self.min_depth < self.far:
            raise ValueError(f"min_depth must lie in [0, far={self.far}) m, got {self.min_depth}")

    def intrinsics_at(self, width: int, height: int) -> CameraIntrinsics:
        """The intrinsics of the native image resized to ``width`` x ``height`` (the fields of view kept)."""
        return CameraIntrinsics(width, height, self.fov_y_deg, self.near, self.far, self.fov_x_deg)

    @property
    def native_matrix(self) -> np.ndarray:
        """K (3 x 3) at the native resolution."""
        return self.intrinsics_at(self.width, self.height).matrix

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


#: ``camera=``: ``"ideal"`` (the env's camera: 45 degrees vertically, square pixels, no working range), the Intel
#: RealSense D435 (depth stream 848 x 480, 87 x 58 degrees, min-Z about 0.28 m) and D405 (1280 x 720,
#: 87 x 58 degrees, from 0.07 m), as their datasheets give them.
CAMERA_MODELS: dict[str, CameraModel] = {
    "ideal": CameraModel("ideal", fov_y_deg=45.0, width=128, height=128),
    "d435": CameraModel("d435", fov_y_deg=58.0, width=848, height=480, fov_x_deg=87.0, min_depth=0.28),
    "d405": CameraModel("d405", fov_y_deg=58.0, width=1280, height=720, fov_x_deg=87.0, min_depth=0.07),
}


def resolve_camera_model(value: Any) -> CameraModel:
    """The env's ``camera`` argument: a preset's name (:data:`CAMERA_MODELS`) or a :class:`CameraModel`."""
    if isinstance(value, CameraModel):
        return value
    if isinstance(value, str) and value in CAMERA_MODELS:
        return CAMERA_MODELS[value]
    raise ValueError(f"camera must be one of {sorted(CAMERA_MODELS)} or a CameraModel, got {value!r}")
