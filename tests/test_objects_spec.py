"""Tests of grasp_env.objects.primitives and .spec: input validation and the object-frame convention."""

from __future__ import annotations

import pytest

from grasp_env import objects as O


def test_primitive_validation():
    with pytest.raises(ValueError, match="exactly one of density and mass"):
        O.Box(size=(0.1, 0.1, 0.1))
    with pytest.raises(ValueError, match="exactly one of density and mass"):
        O.Box(size=(0.1, 0.1, 0.1), density=700.0, mass=1.0)
    with pytest.raises(ValueError, match="box size"):
        O.Box(size=(0.1, -0.1, 0.1), density=700.0)
    with pytest.raises(ValueError, match="counter-clockwise"):
        O.Prism(vertices=((0, 0), (0, 0.1), (0.1, 0)), height=0.1, density=700.0)
    with pytest.raises(ValueError, match="rgba"):
        O.Sphere(radius=0.1, density=700.0, rgba=(1.0, 0.0, 0.0, 2.0))


def test_object_spec_enforces_the_object_frame_and_the_primitive_limit():
    floating = O.Box(size=(0.1, 0.1, 0.1), position=(0, 0, 0.06), density=700.0)
    with pytest.raises(ValueError, match="lowest point"):
        O.ObjectSpec(name="floating", category="user", primitives=(floating,))
    parts, _ = O.place_on_table([floating])
    assert O.ObjectSpec(name="placed", category="user", primitives=parts).aabb[0][2] == pytest.approx(0.0)
    many = [O.Box(size=(0.01, 0.01, 0.01), position=(0.02 * i, 0, 0.005), density=700.0) for i in range(17)]
    with pytest.raises(ValueError, match="at most 16"):
        O.ObjectSpec(name="many", category="user", primitives=O.place_on_table(many)[0])
