"""Tests of grasp_env.objects.primitives and .spec: input validation and the object-frame convention."""

from __future__ import annotations

import numpy as np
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


def test_ballast_adds_mass_but_must_lie_inside_the_object():
    shell = O.place_on_table([O.Box(size=(0.1, 0.04, 0.03), density=500.0)])[0]
    weight = O.Sphere(radius=0.005, position=(0.04, 0.0, 0.015), mass=0.2)
    spec = O.ObjectSpec(name="weighted", category="generated", primitives=shell, ballast=(weight,))
    assert spec.mass == pytest.approx(shell[0].total_mass + 0.2)
    assert spec.mass_properties.com[0] == pytest.approx(0.2 * 0.04 / spec.mass)
    np.testing.assert_array_equal(
        spec.vertices, O.ObjectSpec(name="plain", category="simple", primitives=shell).vertices
    )  # no shape of its own
    with pytest.raises(ValueError, match="ballast at .* reaches outside the object's bounding box"):
        O.ObjectSpec(
            name="leaky",
            category="generated",
            primitives=shell,
            ballast=(O.Sphere(radius=0.005, position=(0.06, 0.0, 0.015), mass=0.2),),
        )
