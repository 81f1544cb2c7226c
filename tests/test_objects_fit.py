"""Tests of grasp_env.objects.fit: the workspace it checks against is the env's, the built-in objects fit with
their known narrowest grasps, and user objects that cannot be seen or grasped are refused when loaded, with
the figures (a 1 m cube, ``scale: 1000``)."""

from __future__ import annotations

import math
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from object_helpers import BLOCK_OBJ, MALLET_URDF

from grasp_env import objects as O
from grasp_env.conventions import ENV_ID
from grasp_env.errors import UserError
from grasp_env.objects import fit as F


def box_obj(path: Path, size: tuple[float, float, float]) -> Path:
    """Write a closed box mesh of full extents ``size`` (m), centred on the origin, as an OBJ file."""
    x, y, z = (0.5 * s for s in size)
    corners = [(-x, -y, -z), (x, -y, -z), (x, y, -z), (-x, y, -z), (-x, -y, z), (x, -y, z), (x, y, z), (-x, y, z)]
    faces = ["1 4 3 2", "5 6 7 8", "1 2 6 5", "2 3 7 6", "3 4 8 7", "4 1 5 8"]
    path.write_text("".join(f"v {a} {b} {c}\n" for a, b, c in corners) + "".join(f"f {f}\n" for f in faces))
    return path


def test_the_workspace_is_the_envs():
    from grasp_env.envs import scenes as env
    from grasp_env.sim.robots import home_camera

    assert F.PLACEMENT_HALF_SIDE == env.PLACEMENT_HALF_SIDE
    camera = home_camera(64, 64)
    for height in (0.0, 0.1):
        # the image's corner pixel seen at this height lies view_half_width off the view centre along each axis
        depth = camera.pose[2, 3] - height
        corner = camera.pixel_to_world(np.array([0.0, 0.0]), depth)
        centre = camera.pixel_to_world(np.array([32.0, 32.0]), depth)
        np.testing.assert_allclose(np.abs(corner - centre)[:2], F.view_half_width(height), rtol=1e-9)


def test_built_in_objects_fit_with_their_known_narrowest_grasp():
    expected = {  # m: what the open jaws straddle at best
        "bar": 0.025,
        "box": 0.050,
        "cylinder": 0.060,
        "t_shape": 0.030,
        "hammer": 0.030,
        "cup": 0.015,
        # the ball's slice at the fingertips, GRASP_DEPTH below its top
        "sphere": 2.0 * math.sqrt(0.0325**2 - (0.0325 - O.GRASP_DEPTH) ** 2),
    }
    for name in O.object_names():
        fit = O.check_fit(O.get_object_spec(name))
        assert fit.grasp_width <= 0.070, name
        if name in expected:
            assert expected[name] - F.GRID <= fit.grasp_width <= expected[name] + 2 * F.GRID, name


def test_a_1m_cube_is_refused_with_its_figures(tmp_path):
    cube = box_obj(tmp_path / "cube.obj", (1.0, 1.0, 1.0))
    with pytest.raises(
        UserError,
        match=r"object 'cube' does not fit the workspace: it is 1\.000 m tall; the depth "
        r"channel reaches 0\.30 m above the table; its footprint \(1\.000 m x 1\.000 "
        r"m\) reaches 0\.707 m from its centre; .* at most 0\.0[0-9]+ m to stay in "
        r"the camera's view; its narrowest cross-section within the grasp depth is "
        r"1000 mm wide; the jaws open 85 mm",
    ):
        O.load_user_object(cube)


def test_scale_1000_is_refused_by_the_env_and_the_resolver(tmp_path):
    entry = {"path": str(BLOCK_OBJ), "scale": 1000}
    with pytest.raises(
        ValueError,
        match=r"'example_block' does not fit the workspace: it is 100\.000 m tall.* "
        r"\(scale 1000\)",
    ):
        O.resolve_objects(entry)
    with pytest.raises(ValueError, match="does not fit the workspace"):
        gym.make(ENV_ID, objects=[entry])


@pytest.mark.parametrize(
    "size, mass, problem",
    [
        (
            (0.12, 0.12, 0.02),
            None,
            r"its narrowest cross-section within the grasp depth is 12\d mm wide; the jaws open "
            r"85 mm$",
        ),
        (
            (0.04, 0.04, 0.002),
            None,
            r"it is 2\.0 mm tall; the camera sees objects from 8 mm up \(lower surfaces pass "
            r"for the table\); no part of it can be taken between the jaws",
        ),  # below the tips
        ((0.04, 0.04, 0.05), 50.0, r"it weighs 50\.00 kg; the jaws' friction holds at most 8\.2 kg$"),
        (
            (0.14, 0.04, 0.25),
            None,
            r"its footprint \(0\.140 m x 0\.040 m\) reaches 0\.073 m from its centre; dropped "
            r"0\.080 m off the view centre it must reach at most 0\.044 m to stay in the camera's "
            r"view$",
        ),
    ],
)
def test_each_limit_is_named_alone(tmp_path, size, mass, problem):
    path = box_obj(tmp_path / "thing.obj", size)
    with pytest.raises(ValueError, match=r"'thing' does not fit the workspace: " + problem) as error:
        O.load_user_object(path, mass=mass)
    assert str(error.value).count(";") <= problem.count(";")  # nothing else is wrong


def test_the_example_assets_still_load_and_fit():
    block = O.load_user_object(BLOCK_OBJ)
    mallet = O.load_user_object(MALLET_URDF)
    assert O.check_fit(block).grasp_width == pytest.approx(0.040, abs=2 * F.GRID)
    assert O.check_fit(mallet).grasp_width <= 0.055  # its bounding box, 50 mm across and a little margin
    assert O.fit_problems(O.measure_fit(block)) == O.fit_problems(O.measure_fit(mallet)) == []


def box_faces(corner: tuple[float, float, float], size: tuple[float, float, float], first: int) -> str:
    """OBJ lines of a closed box, lowest corner ``corner`` and extents ``size``, its vertices numbered from
    ``first`` (1-based) on."""
    (x0, y0, z0), (dx, dy, dz) = corner, size
    corners = [(x0 + i * dx, y0 + j * dy, z0 + k * dz) for k in (0, 1) for i, j in ((0, 0), (1, 0), (1, 1), (0, 1))]
    faces = [(1, 4, 3, 2), (5, 6, 7, 8), (1, 2, 6, 5), (2, 3, 7, 6), (3, 4, 8, 7), (4, 1, 5, 8)]
    return "".join(f"v {a} {b} {c}\n" for a, b, c in corners) + "".join(
        "f " + " ".join(str(first - 1 + i) for i in face) + "\n" for face in faces
    )


def mesh_urdf(path: Path, mesh: str, scale: str = "1 1 1", rpy: str = "0 0 0") -> Path:
    """Write a one-link URDF whose collision geometry is the OBJ file ``mesh`` (next to it)."""
    path.write_text(f"""<robot name="{path.stem}"><link name="body">
  <inertial><mass value="0.1"/><inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial>
  <visual><origin rpy="{rpy}"/><geometry><mesh filename="{mesh}" scale="{scale}"/></geometry></visual>
  <collision><origin rpy="{rpy}"/><geometry><mesh filename="{mesh}" scale="{scale}"/></geometry></collision>
</link></robot>""")
    return path


def plate_with_post(folder: Path) -> Path:
    """A 100 x 100 x 10 mm plate with a 20 x 20 x 30 mm post on its middle, as two OBJ objects (pybullet makes
    one convex hull of each), in a URDF: its bounding box is 100 mm wide, its top 20 mm."""
    (folder / "plate_post.obj").write_text(
        "o plate\n"
        + box_faces((-0.05, -0.05, 0.0), (0.1, 0.1, 0.01), 1)
        + "o post\n"
        + box_faces((-0.01, -0.01, 0.01), (0.02, 0.02, 0.03), 9)
    )
    return mesh_urdf(folder / "plate_post.urdf", "plate_post.obj")


def test_a_urdf_is_measured_by_its_collision_meshes_not_its_bounding_box(tmp_path):
    plate = O.load_user_object(plate_with_post(tmp_path))  # refused as a 100 mm box before
    fit = O.check_fit(plate)
    assert 0.020 <= fit.grasp_width <= 0.020 + 2 * F.GRID + 0.002  # the post, with pybullet's hull margins
    assert fit.height == pytest.approx(0.04, abs=0.002)
    # pybullet's hull margin (1 mm each side) and one sample more
    assert 0.100 <= fit.size[0] <= 0.105 and 0.100 <= fit.size[1] <= 0.105

    (tmp_path / "cube.obj").write_text(box_faces((-0.05, -0.05, -0.05), (0.1, 0.1, 0.1), 1))
    with pytest.raises(
        UserError,
        match=r"object 'cube' does not fit the workspace: .*its narrowest cross-section "
        r"within the grasp depth is 10\d mm wide; the jaws open 85 mm",
    ):
        O.load_user_object(mesh_urdf(tmp_path / "cube.urdf", "cube.obj"))


def test_a_urdf_of_primitive_shapes_is_measured_by_them_with_their_origins(tmp_path):
    def urdf(name: str, shapes: str) -> Path:
        path = tmp_path / f"{name}.urdf"
        path.write_text(f"""<robot name="{name}"><link name="body">
  <inertial><mass value="0.2"/><inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial>
  {shapes}</link></robot>""")
        return path

    plate = '<collision><geometry><box size="0.1 0.1 0.01"/></geometry></collision>'
    post = '<collision><origin xyz="0 0 0.02"/><geometry><cylinder radius="0.01" length="0.03"/></geometry></collision>'
    fit = O.check_fit(O.load_user_object(urdf("plate_post", plate + post)))
    assert 0.020 <= fit.grasp_width <= 0.020 + 2 * F.GRID + 0.002
    assert fit.height == pytest.approx(0.04, abs=0.002)
    with pytest.raises(UserError, match=r"narrowest cross-section within the grasp depth is 10\d mm wide"):
        O.load_user_object(urdf("wide_box", '<collision><geometry><box size="0.1 0.1 0.1"/></geometry></collision>'))


def test_a_urdf_is_measured_where_it_comes_to_rest(tmp_path):
    # a 100 x 100 x 12 mm plate leaning 15 degrees off upright in its file: narrow seen from above as the file
    # stands, but placed on the table it falls flat
    (tmp_path / "plate.obj").write_text(box_faces((-0.05, -0.006, -0.05), (0.1, 0.012, 0.1), 1))
    path = mesh_urdf(tmp_path / "leaning_plate.urdf", "plate.obj", rpy="0.2618 0 0")
    with pytest.raises(
        UserError,
        match=r"narrowest cross-section within the grasp depth "
        r"is 1\d\d mm wide",
    ):
        O.load_user_object(path)


def test_the_urdf_rest_pose_settles_as_the_env_does():
    from grasp_env.envs import scenes
    from grasp_env.objects import user

    assert (user.REST_MAX_STEPS, user.REST_STILL_STEPS) == (scenes.SETTLE_MAX_STEPS, scenes.SETTLE_STILL_STEPS)


@pytest.mark.slow
def test_pybullets_random_urdfs_are_accepted_unless_they_cannot_be_used():
    """The meshes a pybullet user tries first: pybullet_data's random_urdfs 600-639 (15 of 40 were accepted
    when a URDF was measured by its bounding box)."""
    pybullet_data = pytest.importorskip("pybullet_data")
    root = Path(pybullet_data.getDataPath()) / "random_urdfs"
    paths = [root / f"{n:03d}" / f"{n:03d}.urdf" for n in range(600, 640)]
    if not all(path.is_file() for path in paths):
        pytest.skip(f"pybullet_data has no random_urdfs 600-639 in {root}")
    accepted, refused = [], {}
    for path in paths:
        try:
            accepted.append(O.check_fit(O.load_user_object(path)).grasp_width)
        except UserError as error:
            refused[path.stem] = str(error)
    print(f"random_urdfs 600-639: {len(accepted)} of {len(paths)} accepted; refused: {refused}")
    assert len(accepted) >= 36 and max(accepted) <= 0.060
    assert not any("narrowest cross-section" in message for message in refused.values())
    assert {"603", "605", "608"}.isdisjoint(refused)  # narrow at the top in the file's own pose
