"""Tests of grasp_env.objects.catalogue: the paper's 11 objects, their design rules and tuning overrides."""

from __future__ import annotations

import numpy as np
import pytest
from object_helpers import inside

from grasp_env import objects as O


def test_axis_aligned_objects_keep_their_axes_as_principal_axes():
    for name in ("bar", "box", "t_shape", "cylinder", "sphere"):  # (the hammer's head is taller: I_xz != 0)
        np.testing.assert_allclose(O.get_object_spec(name).mass_properties.principal_axes, np.eye(3), atol=1e-9)


def test_sets_and_names():
    assert O.OBJECT_SETS["simple"] == ("bar", "sphere", "triangle", "cylinder", "box", "t_shape")
    assert O.OBJECT_SETS["complex"] == ("hammer", "modified_t_shape", "modified_box", "cup", "scissors")
    assert O.OBJECT_SETS["all"] == O.OBJECT_SETS["simple"] + O.OBJECT_SETS["complex"]
    assert O.object_names() == O.OBJECT_SETS["all"]
    for name in O.object_names():
        spec = O.get_object_spec(name)
        assert spec.name == name
        assert spec.category == ("simple" if name in O.OBJECT_SETS["simple"] else "complex")
    for name in O.OBJECT_SETS["complex"]:
        assert len(O.get_object_spec(name).primitives) >= 2


@pytest.mark.parametrize("name", O.object_names())
def test_builtin_object_design(name):
    spec = O.get_object_spec(name)
    lo, hi = spec.aabb
    assert lo[2] == pytest.approx(0.0, abs=1e-9)
    np.testing.assert_allclose(0.5 * (lo[:2] + hi[:2]), 0.0, atol=1e-9)
    assert max(hi[:2] - lo[:2]) <= 0.25  # fits the ~0.40 m camera view at any yaw
    assert 0.03 <= spec.mass <= 1.0
    assert 0.5 <= spec.lateral_friction <= 1.0
    assert len(spec.good_grasps) >= 2 and len(spec.bad_grasps) >= 2
    for p in spec.primitives:  # every part at least ~3 pixels (3.5 mm each) wide in the top view
        plo, phi = p.aabb()
        assert min(phi[:2] - plo[:2]) >= 0.010, p


@pytest.mark.parametrize("name", O.object_names())
def test_builtin_primitives_do_not_overlap(name):
    """So that the summed mass properties are those of the solid."""
    spec = O.get_object_spec(name)
    lo, hi = spec.aabb
    pts = np.random.default_rng(7).uniform(lo, hi, size=(200_000, 3))
    count = sum(inside(p, pts).astype(int) for p in spec.primitives)
    assert count.max() <= 1
    assert count.sum() > 0


def test_builtin_colours_are_distinct():
    main = {}
    for name in O.object_names():
        spec = O.get_object_spec(name)
        volumes = {}
        for p in spec.primitives:
            volumes[p.rgba] = volumes.get(p.rgba, 0.0) + p.volume
        main[name] = np.array(max(volumes, key=volumes.get)[:3])
    names = list(main)
    for i, a in enumerate(names):
        for b in names[i + 1 :]:
            assert np.abs(main[a] - main[b]).max() > 0.15, (a, b)


def test_hammer_centre_of_mass_is_near_its_head():
    spec = O.get_object_spec("hammer")
    lo, hi = spec.aabb
    assert spec.mass_properties.com[0] > hi[0] - 0.35 * (hi[0] - lo[0])


def test_cup_is_open_and_wider_than_the_opening():
    spec = O.get_object_spec("cup")
    lo, hi = spec.aabb
    assert hi[1] - lo[1] > O.GRIPPER_MAX_OPENING + 0.01
    inside_cup = np.array([[0.0, 0.0, z] for z in np.linspace(0.01, hi[2] + 0.01, 20)]) + [-0.01, 0.0, 0.0]
    assert not any(inside(p, inside_cup).any() for p in spec.primitives)


def test_build_object_spec_overrides():
    heavier = O.build_object_spec("hammer", head_density=9000.0)
    assert heavier.mass > O.get_object_spec("hammer").mass
    with pytest.raises(ValueError, match="valid entries"):
        O.build_object_spec("hammer", head_colour=1.0)
    with pytest.raises(ValueError, match="valid names"):
        O.build_object_spec("anvil")
