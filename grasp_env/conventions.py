"""The conventions every layer shares (the env, the store, the learner, the scripts): numpy only.

This module is the one home of each: the env ids, the scene layouts, clearing actions, continuous pixel
coordinates ``(u, v)`` and the OpenCV camera frame, the normalised action ``[ax, ay, at]`` and its angle
symmetry, the depth channel's encoding, the object sets and the failure reasons. The conventions written out:
docs/design/conventions.md.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from types import MappingProxyType
from typing import Any

import numpy as np

#: The id ``import grasp_env`` registers.
ENV_ID = "GraspTuple-v0"
#: The same env with its module prefix: ``gymnasium.make`` imports ``grasp_env`` first (safe in a new process).
QUALIFIED_ENV_ID = f"grasp_env:{ENV_ID}"

#: The clearing env: one grasp per step until the table is clear (grasp_env.envs.grasp_clear).
CLEAR_ENV_ID = "GraspClear-v0"
QUALIFIED_CLEAR_ENV_ID = f"grasp_env:{CLEAR_ENV_ID}"

#: How the objects of a scene are laid out (the envs' ``layout=``); ``single`` holds one object.
SCENE_LAYOUTS: tuple[str, ...] = ("single", "pile", "packed")
#: What GraspClear-v0's reset does with a drawn clutter scene that comes to rest with an object out of the
#: camera's view (its ``scene_out_of_view=``): ``redraw`` draws the scene again (every round starts with all its
#: objects in view), ``lost`` keeps it and takes the objects whose centre lies out of view away as lost (VGN's way).
SCENE_OUT_OF_VIEW: tuple[str, ...] = ("redraw", "lost")
#: The most objects a scene of each layout holds (the envs' ``num_objects=``): with more, a pile spreads out of
#: the camera's view and is dropped again and again, and packed objects find no place in it
#: (scripts/bench/bench_scene_size.py measures both).
MAX_SCENE_OBJECTS: Mapping[str, int] = MappingProxyType({"single": 1, "pile": 10, "packed": 6})


def check_num_objects(num_objects: Any, layout: str, what: str = "num_objects") -> int:
    """``num_objects`` as an int from 1 to ``MAX_SCENE_OBJECTS[layout]``; a ValueError naming ``what``, the value
    and that range otherwise (``layout`` must be one of :data:`SCENE_LAYOUTS`)."""
    most = MAX_SCENE_OBJECTS[layout]
    if (
        isinstance(num_objects, (bool, np.bool_))
        or not isinstance(num_objects, (int, np.integer))
        or not 1 <= num_objects <= most
    ):
        if layout == "single":
            raise ValueError(
                f"{what}: layout 'single' holds one object, got {num_objects!r}; give layout 'pile' "
                f"(1 to {MAX_SCENE_OBJECTS['pile']} objects) or 'packed' (1 to "
                f"{MAX_SCENE_OBJECTS['packed']}) for scenes of several objects"
            )
        raise ValueError(
            f"{what}: expected an int from 1 to {most} for layout {layout!r} (more do not fit the "
            f"camera's view), got {num_objects!r}"
        )
    return int(num_objects)


#: The metric depth range (m, along the optical axis) encoded by the env's uint8 depth channel.
DEPTH_MIN, DEPTH_MAX = 0.25, 0.60

SIMPLE_OBJECTS: tuple[str, ...] = ("bar", "sphere", "triangle", "cylinder", "box", "t_shape")
COMPLEX_OBJECTS: tuple[str, ...] = ("hammer", "modified_t_shape", "modified_box", "cup", "scissors")
#: The named object sets ``objects=`` accepts, in the paper's order.
OBJECT_SETS: Mapping[str, tuple[str, ...]] = MappingProxyType(
    {
        "simple": SIMPLE_OBJECTS,
        "complex": COMPLEX_OBJECTS,
        "all": SIMPLE_OBJECTS + COMPLEX_OBJECTS,
    }
)

#: The failure reasons reported in ``info["failure_reason"]``.
FAILURE_REASONS: tuple[str, ...] = (
    "none",  # success
    "nothing_under_pixel",  # the grasp point is on the table, not on an object: nothing was tried
    "unreachable",  # the UR-10 has no IK solution along the planned motion: nothing was tried
    "table_collision",  # the gripper touched the table on its way down: the trial was stopped
    "missed",  # the jaws closed without holding the object between both fingers
    "slipped",  # the object was held between both fingers but fell during the lift or the hold
    "multiple_objects",  # two or more objects were lifted at once (clutter only): a failure, none is kept
)

#: GraspClear-v0's action that declines: the policy has no grasp worth trying, and the episode ends.
DECLINE_ACTION = np.array([0.0, 0.0, 0.0, -1.0], dtype=np.float32)


def clearing_action(grasp: np.ndarray | None) -> np.ndarray:
    """GraspClear-v0's action for a GraspTuple-v0 grasp action ``[x, y, theta]``, or for None: decline."""
    if grasp is None:
        return DECLINE_ACTION.copy()
    grasp = np.asarray(grasp, dtype=np.float32)
    if grasp.shape != (3,):
        raise ValueError(f"grasp: expected a GraspTuple-v0 action of shape (3,) [x, y, theta], got shape {grasp.shape}")
    return np.append(grasp, np.float32(1.0))


def _wrap(theta: Any, half_period: float) -> Any:
    """``theta`` wrapped to ``(-half_period, half_period]``: numpy arrays and floats (a float for a 0-d input),
    or any array type whose ``%`` takes the divisor's sign (torch tensors), kept in its own type."""
    if isinstance(theta, (np.ndarray, float, int, np.number)):
        wrapped = half_period - np.mod(half_period - np.asarray(theta, dtype=np.float64), 2.0 * half_period)
        return float(wrapped) if np.ndim(wrapped) == 0 else wrapped
    return half_period - (half_period - theta) % (2.0 * half_period)


def wrap_angle(theta: Any) -> Any:
    """Angles wrapped to ``(-pi, pi]`` (numpy arrays, floats or torch tensors)."""
    return _wrap(theta, math.pi)


def wrap_low(theta: float, half_period: float = math.pi) -> float:
    """``theta`` wrapped to ``[-half_period, half_period)``, the lower end closed where :func:`wrap_angle` closes the
    upper one: ``(theta + half_period) % (2 * half_period) - half_period`` in Python floats, so that a joint angle
    or a wrist roll computed with it keeps its last bit.

    :param theta: an angle (radians).
    :param half_period: half the period (``pi``: angles; ``pi / 2``: the roll of a symmetric two-jaw gripper).
    :returns: the wrapped angle.
    """
    return (theta + half_period) % (2.0 * half_period) - half_period


def canonical_theta(theta: Any) -> Any:
    """The representative of a symmetric two-jaw grasp angle in ``(-pi/2, pi/2]`` (numpy, floats or torch)."""
    return _wrap(theta, math.pi / 2)


def near_grasps(
    pixels: np.ndarray,
    thetas: np.ndarray,
    others: np.ndarray,
    other_thetas: np.ndarray,
    min_distance: float,
    min_angle: float = math.inf,
) -> np.ndarray:
    """Whether each grasp (continuous pixels ``(n, 2)``, angles ``(n,)`` in radians) is a near copy of one of the
    ``others`` (``(m, 2)``, ``(m,)``): closer than ``min_distance`` pixels to it and turned by less than
    ``min_angle`` (radians, the jaws symmetric under theta + pi; ``inf``: any turn). Bool ``(n,)``; all False when
    there are no others. The arithmetic keeps the inputs' dtype."""
    pixels, others = np.asarray(pixels).reshape(-1, 2), np.asarray(others).reshape(-1, 2)
    thetas, other_thetas = np.asarray(thetas).reshape(-1), np.asarray(other_thetas).reshape(-1)
    if len(thetas) != len(pixels) or len(other_thetas) != len(others):
        raise ValueError(
            f"near_grasps: {len(pixels)} pixels with {len(thetas)} angles, {len(others)} others with "
            f"{len(other_thetas)} angles"
        )
    if not len(others):
        return np.zeros(len(pixels), dtype=bool)
    close = (pixels[:, None, 0] - others[None, :, 0]) ** 2 + (
        pixels[:, None, 1] - others[None, :, 1]
    ) ** 2 < min_distance**2
    turned = np.abs(canonical_theta(thetas[:, None] - other_thetas[None, :])) < min_angle
    return np.any(close & turned, axis=1)


def action_to_pixel(action: np.ndarray, width: int, height: int) -> tuple[np.ndarray, float]:
    """Normalised action ``[ax, ay, at]`` -> continuous pixel ``(u, v)`` and theta in [-pi, pi]."""
    action = np.asarray(action, dtype=np.float64)
    pixel = np.array([(action[0] + 1.0) / 2.0 * width, (action[1] + 1.0) / 2.0 * height])
    return pixel, float(np.pi * action[2])


def pixel_to_action(pixel: np.ndarray, theta: float | np.ndarray, width: int, height: int) -> np.ndarray:
    """Continuous pixel ``(u, v)`` and theta -> normalised action (float32); theta is wrapped to (-pi, pi].
    Pixels (2, T) and thetas (T,) give the actions (3, T)."""
    pixel = np.asarray(pixel, dtype=np.float64)
    return np.array(
        [2.0 * pixel[0] / width - 1.0, 2.0 * pixel[1] / height - 1.0, wrap_angle(theta) / np.pi],
        dtype=np.float32,
    )


def pixel_index(pixel: np.ndarray, width: int, height: int) -> tuple[int, int]:
    """The (row, col) of the pixel containing a continuous pixel coordinate (clamped to the image)."""
    col = int(np.clip(np.floor(pixel[0]), 0, width - 1))
    row = int(np.clip(np.floor(pixel[1]), 0, height - 1))
    return row, col


def pixel_centres(height: int, width: int) -> np.ndarray:
    """The continuous coordinates (u, v) of every pixel centre, (H, W, 2)."""
    u, v = np.meshgrid(np.arange(width) + 0.5, np.arange(height) + 0.5)
    return np.stack([u, v], axis=-1)


def encode_depth(depth: np.ndarray) -> np.ndarray:
    """Metric depth (m) -> the uint8 depth channel: ``round(255 * (d - DEPTH_MIN) / (DEPTH_MAX - DEPTH_MIN))``,
    clipped to [0, 255]."""
    scaled = (np.asarray(depth, dtype=np.float64) - DEPTH_MIN) / (DEPTH_MAX - DEPTH_MIN) * 255.0
    return np.clip(np.rint(scaled), 0, 255).astype(np.uint8)


def rgbd_observation(rgb: np.ndarray, depth: np.ndarray) -> np.ndarray:
    """The env's uint8 observation (H, W, 4): the RGB channels and the depth channel of :func:`encode_depth`."""
    return np.concatenate([rgb, encode_depth(depth)[..., None]], axis=-1)


def decode_depth(channel: np.ndarray) -> np.ndarray:
    """The uint8 depth channel -> metric depth (m, float32), exact to the quantisation step
    ``(DEPTH_MAX - DEPTH_MIN) / 255`` (about 1.4 mm) inside [DEPTH_MIN, DEPTH_MAX]."""
    return (DEPTH_MIN + np.asarray(channel, dtype=np.float64) / 255.0 * (DEPTH_MAX - DEPTH_MIN)).astype(np.float32)
