"""Tests of grasp_env.objects.generated: the families and their names, the same name always making the same
object, train and eval never sharing one, and generated objects that fit the jaws (checked against their
solid), rest on the table inside the camera's view and are lifted by a centred principal-axis grasp."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest
from object_helpers import density_of, inside, solid_points, tilt

from grasp_env import objects as O
from grasp_env.objects import generated as G
from grasp_env.objects.fit import view_half_width

EVAL_COUNT = G.DEFAULT_COUNTS["eval"]


@pytest.fixture(scope="module")
def eval_set() -> list[O.ObjectSpec]:
    return O.resolve_objects("generated")


def test_family_strings_and_dicts_name_their_objects():
    assert O.set_members("generated") == tuple(f"gen_eval_{i:03d}" for i in range(EVAL_COUNT))
    assert O.set_members("generated:eval") == O.set_members("generated")
    assert O.set_members("generated:train:3") == ("gen_train_000", "gen_train_001", "gen_train_002")
    assert len(O.set_members("generated:train")) == G.DEFAULT_COUNTS["train"]
    assert O.set_members("generated:hard:2") == ("gen_hard_000", "gen_hard_001")
    assert O.set_members("generated:7:2") == ("gen_s7_000", "gen_s7_001")
    assert O.set_members({"generated": 7, "count": 2, "mass_offset": 0.6}) == ("gen_s7_m60_000", "gen_s7_m60_001")
    assert O.set_members({"generated": "eval", "count": 1}) == ("gen_eval_000",)
    assert O.set_members("hammer") is None and O.set_members("simple") == O.OBJECT_SETS["simple"]
    (single,) = O.resolve_objects("gen_s7_001")
    assert single is O.resolve_objects("generated:7:2")[1]  # a name alone is that object
    assert single.category == "generated" and single.key == single.name == "gen_s7_001"
    assert not any(name.startswith(G.PREFIX) for name in O.object_names())  # never a built-in's name
    for bad in (
        "generated:foo",
        "generated:7",
        "generated:train:0",
        "generated:eval:2:3",
        {"generated": 7},
        {"generated": "eval", "mass_offset": 0.123},
        {"generated": "test"},
        {"generated": 7, "count": 2, "colour": "red"},
    ):
        with pytest.raises(ValueError, match="generated|mass_offset|count|stream|seed"):
            O.resolve_objects(bad)
    with pytest.raises(
        ValueError,
        match=r"unknown object 'gen_eval_x'.*generated families: generated, "
        r"generated:train\[:<count>\]",
    ):
        O.resolve_objects("gen_eval_x")


def test_the_same_name_makes_the_same_object_in_any_process():
    names = ("gen_eval_000", "gen_eval_001", "gen_hard_001")  # a compound, a mesh, a mesh with ballast
    first = [O.generated_object(n) for n in names]
    O.generated_object.cache_clear()
    again = [O.generated_object(n) for n in names]
    for a, b in zip(first, again):
        assert a is not b and a == b
        assert a.mass == b.mass
        np.testing.assert_array_equal(a.mass_properties.com, b.mass_properties.com)
        np.testing.assert_array_equal(a.mass_properties.inertia, b.mass_properties.inertia)
    code = (
        "import sys; from grasp_env.objects import generated_object as g; o = g(sys.argv[1]); "
        "print(repr((o.primitives, o.ballast, o.mass_properties.inertia.tolist())))"
    )
    done = subprocess.run([sys.executable, "-c", code, "gen_eval_001"], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.strip().splitlines()[-1] == repr(
        (first[1].primitives, first[1].ballast, first[1].mass_properties.inertia.tolist())
    )


def test_train_eval_and_custom_families_share_no_object():
    families = ["generated:train:6", "generated:eval:6", "generated:hard:6", "generated:3:6"]
    objects = [obj for family in families for obj in O.resolve_objects(family)]
    assert len({obj.name for obj in objects}) == len(objects)
    geometries = [(obj.primitives, obj.ballast) for obj in objects]
    assert all(geometries.count(g) == 1 for g in geometries)
    assert {type(p) for obj in objects for p in obj.primitives} == {O.Box, O.Cylinder, O.Sphere, O.Prism, O.ConvexMesh}


@pytest.mark.slow
def test_every_object_of_the_eval_set_fits_the_jaws_and_the_view(eval_set):
    """Every object fits the generator's limits; for the first eight (four compounds, four meshes) the
    narrowest grasp the fit module reports is checked against the object's solid (a grid of points inside its
    primitives): the part the pads must straddle spans at most the generator's 70 mm."""
    assert len(eval_set) == EVAL_COUNT
    fits = [O.measure_fit(obj) for obj in eval_set]
    assert [obj.name for obj, fit in zip(eval_set, fits) if O.fit_problems(fit, O.GENERATED_LIMITS)] == []
    for obj, fit in list(zip(eval_set, fits))[:8]:
        points = solid_points(obj)
        along = np.array([math.cos(fit.grasp_yaw), math.sin(fit.grasp_yaw)])
        offset = points[:, :2] - np.asarray(fit.grasp_point)
        strip = points[np.abs(offset @ np.array([-along[1], along[0]])) <= O.PAD_WIDTH / 2]
        # the grid's 2 mm: its top may lie up to 2 mm low, its points 1 mm inside the surface
        fingertips = max(strip[:, 2].max() + 0.002 - O.GRASP_DEPTH, O.MIN_FINGERTIP_HEIGHT)
        between = (strip[strip[:, 2] > fingertips][:, :2] - np.asarray(fit.grasp_point)) @ along
        assert len(between) > 0, obj.name
        assert np.abs(between).max() <= O.GENERATED_LIMITS.opening / 2 + 0.002, obj.name
        height = obj.aabb[1][2]
        assert 0.015 <= height <= 0.3
        reach = np.hypot(points[:, 0], points[:, 1]).max()
        assert reach <= view_half_width(height) - G.PLACEMENT_HALF_SIDE * math.sqrt(2.0), obj.name
        assert obj.mass <= 1.0


@pytest.mark.slow
def test_generated_objects_rest_in_view_and_a_centred_grasp_lifts_them(make_env):
    """Six objects (three compounds, three meshes), two drops each: every one rests upright on the table
    entirely inside the image; the principal-axis grasp lifts most of them."""
    from grasp_env.collection.policies import PrincipalAxisPolicy

    policy, rng = PrincipalAxisPolicy(), np.random.default_rng(0)
    lifted = {}
    for name in O.set_members("generated:eval:6"):
        environment = make_env(objects=[name], robot="gripper", image_size=64)
        lifted[name] = 0
        for seed in range(2):
            observation, info = environment.reset(seed=seed)
            pose = info["object_pose"]
            assert abs(pose[2]) < 0.002 and tilt(pose[3:]) < math.radians(2.0), (name, seed)
            mask = info["mask"]
            assert mask.sum() > 20 and not (mask[0].any() or mask[-1].any() or mask[:, 0].any() or mask[:, -1].any())
            lifted[name] += environment.step(policy(observation, info, rng))[1]
    assert sum(count > 0 for count in lifted.values()) >= 5, lifted


@pytest.mark.slow
def test_centres_of_mass_are_where_the_family_puts_them(table_world):
    """The centre of mass, estimated independently from a grid of the solid (each primitive's density) and the
    ballast: the hard family's lies 0.7 to 0.85 of the half-length off the footprint's centre, in objects of
    at least 0.5 kg; a mesh's ballast builds no shape and stays within tungsten's density."""
    hard = O.resolve_objects("generated:hard:2")
    (weighted,) = O.resolve_objects("gen_eval_003")  # a mesh with a ballast sphere
    for obj in [*hard, weighted]:
        points = solid_points(obj, spacing=0.002)
        masses, centres = [], []
        for part in obj.primitives:
            inner = points[inside(part, points)]
            masses.append(density_of(part) * len(inner) * 0.002**3)
            centres.append(inner.mean(axis=0))
        masses += [b.total_mass for b in obj.ballast]
        centres += [np.asarray(b.position) for b in obj.ballast]
        com = np.average(centres, axis=0, weights=masses)
        half = 0.5 * (obj.aabb[1][0] - obj.aabb[0][0])
        assert abs(com[0]) / half == pytest.approx(O.mass_offset_of(obj), abs=0.03), obj.name
        body = O.create_object_body(table_world, obj, (0.0, 0.0, 0.0), 0.0)
        assert table_world.getDynamicsInfo(body, -1)[0] == pytest.approx(obj.mass)
        assert len(table_world.getCollisionShapeData(body, -1)) == len(obj.primitives)
        np.testing.assert_allclose(
            table_world.getBasePositionAndOrientation(body)[0], obj.mass_properties.com, atol=1e-6
        )
    for obj in hard:
        assert 0.7 - 1e-9 <= O.mass_offset_of(obj) <= 0.85 + 1e-9 and obj.mass >= 0.5 and not obj.ballast
    assert len(weighted.ballast) == 1 and O.mass_offset_of(weighted) > 0.1
    assert weighted.ballast[0].total_mass <= G.BALLAST_MAX_DENSITY * weighted.ballast[0].volume


def test_a_fixed_mass_offset_is_met():
    for obj in O.resolve_objects({"generated": 11, "count": 2, "mass_offset": 0.4}):
        assert O.mass_offset_of(obj) == pytest.approx(0.4, abs=1e-6)
