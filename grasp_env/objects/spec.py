"""The object specification: a named rigid compound of primitives with its surface properties and
reference grasps (the paper's Shape Decomposition).

The object frame: z up, the object resting upright on the table at z = 0, the origin at the centre of its
footprint's bounding box; reference grasps are in this frame (:func:`place_on_table` moves primitives into it).
Mass properties are the sum of the primitives' and the ballast's (primitives must not overlap). A spec's
:attr:`ObjectSpec.key` is its name. Details: docs/design/objects.md.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from functools import cached_property
from typing import Literal, get_args

import numpy as np

from grasp_env.objects.mass import MassProperties
from grasp_env.objects.primitives import Primitive
from grasp_env.validate import check_choice, check_float, check_positive

DEFAULT_SPINNING_FRICTION = 0.001  # m (pybullet: torque = coefficient * normal force)
DEFAULT_ROLLING_FRICTION = 0.0001  # m
DEFAULT_RESTITUTION = 0.1
MAX_PRIMITIVES = 16  # pybullet's shape arrays hold at most 16 shapes (more are dropped or crash)


@dataclass(frozen=True)
class ReferenceGrasp:
    """A grasp in the object frame: point (x, y) in metres on the footprint, ``yaw`` the angle of the
    jaw-closing axis about z (radians); whether it should succeed, and why."""

    x: float
    y: float
    yaw: float
    expect_success: bool
    note: str = ""

    def __post_init__(self) -> None:
        for what in ("x", "y", "yaw"):
            object.__setattr__(self, what, check_float(f"reference grasp {what}", float(getattr(self, what))))
        object.__setattr__(self, "expect_success", bool(self.expect_success))

    def in_world(self, position: Sequence[float], yaw: float) -> tuple[float, float, float]:
        """World (x, y, closing-axis yaw) of this grasp for an object at ``position`` with ``yaw``."""
        c, s = math.cos(yaw), math.sin(yaw)
        return (
            float(position[0]) + c * self.x - s * self.y,
            float(position[1]) + s * self.x + c * self.y,
            float(yaw) + self.yaw,
        )


Category = Literal["simple", "complex", "user", "generated"]
CATEGORIES: tuple[str, ...] = get_args(Category)
_TOLERANCE = 1e-6  # m, for the object-frame conventions


@dataclass(frozen=True)
class ObjectSpec:
    """A rigid object built from primitives (the paper's Shape Decomposition).

    Frictions are pybullet's coefficients: ``lateral_friction`` (Coulomb, dimensionless; pybullet
    multiplies the two bodies' values), ``spinning_friction`` and ``rolling_friction`` (metres: torque per
    newton of normal force). Its primitives must put the lowest point at z = 0 and the footprint's
    bounding-box centre at the origin (see :func:`place_on_table`).

    ``ballast``: primitives that add their mass properties but build no shape (a lead weight inside a
    plastic shell: a centre of mass the camera cannot see); each must lie inside the bounding box of the
    object's geometry. Their mass adds to that of the primitives around them.
    """

    name: str
    category: Category
    primitives: tuple[Primitive, ...]
    lateral_friction: float = 0.7
    spinning_friction: float = DEFAULT_SPINNING_FRICTION
    rolling_friction: float = DEFAULT_ROLLING_FRICTION
    restitution: float = DEFAULT_RESTITUTION
    reference_grasps: tuple[ReferenceGrasp, ...] = ()
    description: str = ""
    ballast: tuple[Primitive, ...] = ()

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise ValueError(f"object name must be a non-empty string, got {self.name!r}")
        check_choice("category", self.category, CATEGORIES)
        object.__setattr__(self, "primitives", tuple(self.primitives))
        object.__setattr__(self, "ballast", tuple(self.ballast))
        object.__setattr__(self, "reference_grasps", tuple(self.reference_grasps))
        if not self.primitives or not all(isinstance(p, Primitive) for p in self.primitives):
            raise ValueError(f"{self.name}: primitives must be a non-empty sequence of Primitive")
        if len(self.primitives) > MAX_PRIMITIVES:
            raise ValueError(
                f"{self.name}: at most {MAX_PRIMITIVES} primitives per object (pybullet's limit), "
                f"got {len(self.primitives)}"
            )
        check_positive("lateral_friction", self.lateral_friction)
        for what in ("spinning_friction", "rolling_friction"):
            check_float(what, getattr(self, what), 0)
        check_float("restitution", self.restitution, 0, 1)
        lo, hi = self.aabb
        centre = 0.5 * (lo[:2] + hi[:2])
        if abs(lo[2]) > _TOLERANCE or np.abs(centre).max() > _TOLERANCE:
            raise ValueError(
                f"{self.name}: the lowest point must be at z = 0 and the footprint centred at the "
                f"origin, got z_min={lo[2]:.6f}, footprint centre={tuple(np.round(centre, 6))}; "
                f"use place_on_table()"
            )
        for weight in self.ballast:
            if not isinstance(weight, Primitive):
                raise ValueError(f"{self.name}: ballast must be a sequence of Primitive, got {weight!r}")
            w_lo, w_hi = weight.aabb()
            if np.any(w_lo < lo - _TOLERANCE) or np.any(w_hi > hi + _TOLERANCE):
                raise ValueError(
                    f"{self.name}: ballast at {weight.position} reaches outside the object's bounding "
                    f"box {lo.round(4).tolist()} .. {hi.round(4).tolist()}"
                )

    @property
    def key(self) -> str:
        """The object's stable identity: its name (built-in and generated names never collide with user keys)."""
        return self.name

    @cached_property
    def mass_properties(self) -> MassProperties:
        return MassProperties.combine([p.mass_properties() for p in (*self.primitives, *self.ballast)])

    @property
    def mass(self) -> float:
        return self.mass_properties.mass

    @cached_property
    def vertices(self) -> np.ndarray:
        """Object-frame points of the collision geometry (round surfaces as polygons), (N, 3)."""
        return np.concatenate([p.points() for p in self.primitives])

    @cached_property
    def aabb(self) -> tuple[np.ndarray, np.ndarray]:
        """Exact axis-aligned bounding box (min, max) of the object in its frame."""
        boxes = [p.aabb() for p in self.primitives]
        return np.min([b[0] for b in boxes], axis=0), np.max([b[1] for b in boxes], axis=0)

    @property
    def good_grasps(self) -> tuple[ReferenceGrasp, ...]:
        return tuple(g for g in self.reference_grasps if g.expect_success)

    @property
    def bad_grasps(self) -> tuple[ReferenceGrasp, ...]:
        return tuple(g for g in self.reference_grasps if not g.expect_success)


def place_on_table(
    primitives: Sequence[Primitive], grasps: Sequence[ReferenceGrasp] = ()
) -> tuple[tuple[Primitive, ...], tuple[ReferenceGrasp, ...]]:
    """Translate primitives (and grasps given in the same frame) into the object-frame convention:
    lowest point at z = 0, footprint bounding-box centre at the origin."""
    lo = np.min([p.aabb()[0] for p in primitives], axis=0)
    hi = np.max([p.aabb()[1] for p in primitives], axis=0)
    shift = np.array([-0.5 * (lo[0] + hi[0]), -0.5 * (lo[1] + hi[1]), -lo[2]])
    moved = tuple(replace(p, position=tuple(np.asarray(p.position) + shift)) for p in primitives)
    moved_grasps = tuple(
        ReferenceGrasp(g.x + shift[0], g.y + shift[1], g.yaw, g.expect_success, g.note) for g in grasps
    )
    return moved, moved_grasps
