"""Tests of grasp_env.objects.user: the user's OBJ and URDF files load with their masses and rest on the table."""

from __future__ import annotations

import math

import numpy as np
import pytest
from object_helpers import BLOCK_OBJ, MALLET_URDF, object_pose_after_settling, tilt

from grasp_env import objects as O
from grasp_env.errors import UserError


def test_user_obj_loads_with_its_mass_and_rests_on_the_table(table_world):
    default, custom = O.resolve_objects(
        [str(BLOCK_OBJ), {"path": BLOCK_OBJ, "mass": 0.35, "scale": 0.8, "name": "small", "friction": 0.9}]
    )
    assert default.mass == pytest.approx(O.DEFAULT_USER_MASS)
    assert custom.mass == pytest.approx(0.35)
    np.testing.assert_allclose(custom.aabb[0], [-0.016, -0.016, 0.0], atol=1e-12)
    np.testing.assert_allclose(custom.aabb[1], [0.016, 0.016, 0.08], atol=1e-12)
    for obj, position in ((default, (0.0, 0.0, 0.0)), (custom, (0.15, 0.1, 0.0))):
        body = O.create_object_body(table_world, obj, position, 0.5)
        info = table_world.getDynamicsInfo(body, -1)
        assert info[0] == pytest.approx(obj.mass)
        assert info[1] == pytest.approx(obj.lateral_friction)
        np.testing.assert_allclose(sorted(info[2]), sorted(obj.mass_properties.principal_moments), rtol=1e-9)
        settled, orn = object_pose_after_settling(table_world, body, obj)
        assert np.linalg.norm(settled - np.asarray(position)) < 0.003
        assert tilt(orn) < math.radians(2.0)
        x, y = position[:2]
        hit = table_world.rayTest([x, y, 0.5], [x, y, -0.01])[0]
        assert hit[0] == body and hit[3][2] == pytest.approx(obj.aabb[1][2], abs=0.0015)
    assert custom.lateral_friction == pytest.approx(0.9)


def test_user_urdf_loads_with_its_own_mass_and_rests_on_the_table(table_world):
    (mallet,) = O.resolve_objects(str(MALLET_URDF))
    assert mallet.kind == "urdf" and mallet.mass is None
    position = (0.05, -0.08, 0.0)
    body = O.create_object_body(table_world, mallet, position, 1.0)
    masses = [table_world.getDynamicsInfo(body, link)[0] for link in range(-1, table_world.getNumJoints(body))]
    assert masses == pytest.approx([0.14, 0.03])
    settled, orn = object_pose_after_settling(table_world, body, mallet)
    assert np.linalg.norm(settled - np.asarray(position)) < 0.003
    assert tilt(orn) < math.radians(2.0)
    lowest = min(table_world.getAABB(body, link)[0][2] for link in range(-1, table_world.getNumJoints(body)))
    assert abs(lowest) < 0.003
    vertices = O.world_vertices(mallet, settled, orn)
    assert vertices[:, 2].min() == pytest.approx(0.0, abs=0.003)
    assert vertices[:, 2].max() == pytest.approx(0.1, abs=0.004)


def test_user_urdf_friction_override(table_world):
    (mallet,) = O.resolve_objects({"path": str(MALLET_URDF), "friction": 0.95})
    body = O.create_object_body(table_world, mallet, (0, 0, 0), 0)
    assert [table_world.getDynamicsInfo(body, link)[1] for link in (-1, 0)] == pytest.approx([0.95, 0.95])


ONE_FACE = "v 0 0 0\nv 0.03 0 0\nv 0 0.03 0\nf 1 2 3\n"
FLAT = "v 0 0 0\nv 0.03 0 0\nv 0.03 0.03 0\nv 0 0.03 0\nf 1 2 3\nf 1 3 4\n"
# a tetrahedron's corners, but only one of its faces: pybullet's hull of that face is flat
ONE_FACE_OF_FOUR = "v 0 0 0\nv 0.03 0 0\nv 0 0.03 0\nv 0 0 0.03\nf 1 2 3\n"
NO_FACES = "v 0 0 0\nv 0.03 0 0\nv 0 0.03 0\nv 0 0 0.03\n"
NUMPY_OR_CONVERSION = ("zero-size array", "could not convert", "identity", "Traceback")


def urdf_with(path, collision: str):
    path.write_text(f"""<robot name="{path.stem}"><link name="body">
  <inertial><mass value="0.1"/><inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial>
  <collision><geometry>{collision}</geometry></collision></link></robot>""")
    return path


@pytest.mark.parametrize(
    "text, problem",
    [
        (ONE_FACE, r"needs at least 4 vertices, found 3"),
        (FLAT, r"the mesh has no volume: the 4 vertices of its 2 faces lie in one plane"),
        (ONE_FACE_OF_FOUR, r"the mesh has no volume: the 3 vertices of its 1 face lie in one plane"),
        (NO_FACES, r"the mesh has no faces"),
    ],
)
def test_an_obj_that_cannot_be_a_solid_is_refused_naming_the_file(tmp_path, text, problem):
    path = tmp_path / "sheet.obj"
    path.write_text(text)
    with pytest.raises(UserError, match=problem) as error:
        O.load_user_object(path)
    assert str(path) in str(error.value)
    assert not any(word in str(error.value) for word in NUMPY_OR_CONVERSION)


@pytest.mark.parametrize(
    "mesh, geometry, problem",
    [
        (ONE_FACE, '<mesh filename="m.obj"/>', r"the collision mesh 'm\.obj': .* needs at least 4 vertices"),
        (FLAT, '<mesh filename="m.obj" scale="1 1 1"/>', r"the collision mesh 'm\.obj': .* the mesh has no volume"),
        (ONE_FACE_OF_FOUR, '<mesh filename="m.obj"/>', r"the collision mesh 'm\.obj': .* the mesh has no volume"),
        (NO_FACES, '<mesh filename="m.obj"/>', r"the collision mesh 'm\.obj': .* the mesh has no faces"),
        # pybullet reads a scale it cannot parse as 0 (with a warning): an object of collision margins
        (
            None,
            '<mesh filename="m.obj" scale="abc"/>',
            r"the collision mesh 'm\.obj' has scale='abc'; it must be 1 or "
            r"3 non-zero numbers",
        ),
        (
            None,
            '<mesh filename="m.obj" scale="0.01 0 0.01"/>',
            r"has scale='0\.01 0 0\.01'; it must be 1 or 3 non-zero",
        ),
        (
            None,
            '<box size="0.05 abc 0.05"/>',
            r"a collision <box> has size='0\.05 abc 0\.05'; it must be 3 positive "
            r"numbers",
        ),
        (
            None,
            '<cylinder radius="0.02" length="-1"/>',
            r"a collision <cylinder> has length='-1'; it must be 1 positive "
            r"number",
        ),
        (
            None,
            '<mesh filename="missing.obj"/>',
            r"pybullet cannot load .* \(mesh files not found next to it: "
            r"\['missing\.obj'\]\)",
        ),
    ],
)
def test_a_urdf_whose_geometry_cannot_work_is_refused_naming_the_file(tmp_path, mesh, geometry, problem):
    (tmp_path / "m.obj").write_text(
        mesh
        or "o block\n"
        + "".join(f"v {x} {y} {z}\n" for z in (0, 0.04) for x, y in ((0, 0), (0.03, 0), (0.03, 0.03), (0, 0.03)))
        + "f 1 4 3 2\nf 5 6 7 8\nf 1 2 6 5\nf 2 3 7 6\nf 3 4 8 7\nf 4 1 5 8\n"
    )
    path = urdf_with(tmp_path / "thing.urdf", geometry)
    with pytest.raises(UserError, match=problem) as error:
        O.load_user_object(path)
    assert str(path) in str(error.value)
    assert not any(word in str(error.value) for word in NUMPY_OR_CONVERSION)


@pytest.mark.parametrize(
    "argument", [{"scale": "abc"}, {"mass": "abc"}, {"friction": "x"}, {"scale": -2.0}, {"rgba": "red"}]
)
def test_a_loading_argument_that_is_no_number_is_refused_naming_the_file(argument):
    ((name, value),) = argument.items()
    with pytest.raises(UserError, match=rf"example_block\.obj'.*{name}: expected .*{value!r}") as error:
        O.load_user_object(BLOCK_OBJ, **argument)
    assert not any(word in str(error.value) for word in NUMPY_OR_CONVERSION)
