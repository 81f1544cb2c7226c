"""Tests of the object catalogue: mass properties, pybullet bodies, the built-in objects, user objects."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pybullet
import pytest
from pybullet_utils.bullet_client import BulletClient

from grasp_env import objects as O
from grasp_env.transforms import matrix_to_quaternion, quaternion_to_matrix

ASSETS = Path(O.__file__).parent / "assets"
BLOCK_OBJ = ASSETS / "example_block.obj"
PYBULLET_ANGLE_PRECISION = 1e-6  # pybullet hands orientations back at about float32 precision (~1e-7)
PYBULLET_POSITION_PRECISION = 1e-7  # m, float32 rounding of the frame offsets at 0.1 m
MALLET_URDF = ASSETS / "example_mallet.urdf"


# ---------------------------------------------------------------------------------------------- helpers


@pytest.fixture
def world():
    """A DIRECT client with gravity and a plane at z = 0 (the table top)."""
    client = BulletClient(connection_mode=pybullet.DIRECT)
    client.setGravity(0, 0, -9.81)
    client.createMultiBody(0, client.createCollisionShape(pybullet.GEOM_PLANE))
    yield client
    client.disconnect()


def pybullet_rotation(rpy) -> np.ndarray:
    """Rotation matrix from pybullet itself (independent of the module under test)."""
    return np.array(pybullet.getMatrixFromQuaternion(pybullet.getQuaternionFromEuler(rpy))).reshape(3, 3)


def inside(primitive: O.Primitive, points: np.ndarray) -> np.ndarray:
    """Membership of points (N, 3) in a primitive, written independently of the module."""
    local = (points - np.asarray(primitive.position)) @ pybullet_rotation(primitive.rpy)
    if isinstance(primitive, O.Box):
        return np.all(np.abs(local) <= 0.5 * np.asarray(primitive.size), axis=1)
    if isinstance(primitive, O.Cylinder):
        return (local[:, 0] ** 2 + local[:, 1] ** 2 <= primitive.radius ** 2) & \
            (np.abs(local[:, 2]) <= 0.5 * primitive.height)
    if isinstance(primitive, O.Sphere):
        return np.einsum("ij,ij->i", local, local) <= primitive.radius ** 2
    if isinstance(primitive, O.Prism):
        ok = np.abs(local[:, 2]) <= 0.5 * primitive.height
        v = np.asarray(primitive.vertices)
        for a, b in zip(v, np.roll(v, -1, axis=0)):  # left of every counter-clockwise edge
            ok &= (b[0] - a[0]) * (local[:, 1] - a[1]) - (b[1] - a[1]) * (local[:, 0] - a[0]) >= 0.0
        return ok
    raise TypeError(primitive)


def density_of(primitive: O.Primitive) -> float:
    return primitive.total_mass / primitive.volume


def object_pose_after_settling(client, body, obj, seconds: float = 1.0):
    for _ in range(int(240 * seconds)):
        client.stepSimulation()
    return O.get_object_pose(client, body, obj)


def tilt(quaternion) -> float:
    """Angle between the body's z axis and the world's z axis."""
    return math.acos(min(1.0, quaternion_to_matrix(quaternion)[2, 2]))


# ----------------------------------------------------------------------------------- rotations, inputs


@pytest.mark.parametrize("rpy", [(0.3, -0.7, 1.1), (1.2, 0.4, -2.0), (0.0, 0.0, 2.5)])
def test_rotations_agree_with_pybullet(rpy):
    r = O.rotation_from_rpy(rpy)
    np.testing.assert_allclose(r, pybullet_rotation(rpy), atol=1e-12)
    q = matrix_to_quaternion(r)
    np.testing.assert_allclose(quaternion_to_matrix(q), r, atol=1e-12)
    q_pb = pybullet.getQuaternionFromEuler(rpy)
    assert min(np.abs(np.subtract(q, q_pb)).max(), np.abs(np.add(q, q_pb)).max()) < 1e-9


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


# -------------------------------------------------------------------------------- mass: closed forms


def test_box_cylinder_sphere_closed_forms():
    a, b, c, rho = 0.1, 0.04, 0.03, 700.0
    box = O.Box(size=(a, b, c), density=rho).mass_properties()
    m = rho * a * b * c
    assert box.mass == pytest.approx(m)
    np.testing.assert_allclose(np.diag(box.inertia), m / 12 * np.array([b*b + c*c, a*a + c*c, a*a + b*b]), rtol=1e-12)

    r, h = 0.02, 0.07
    cyl = O.Cylinder(radius=r, height=h, mass=0.3).mass_properties()
    np.testing.assert_allclose(np.diag(cyl.inertia), 0.3 * np.array([(3*r*r + h*h) / 12, (3*r*r + h*h) / 12, r*r / 2]),
                               rtol=1e-12)

    sph = O.Sphere(radius=0.03, density=rho).mass_properties()
    m = rho * 4 / 3 * math.pi * 0.03 ** 3
    assert sph.mass == pytest.approx(m)
    np.testing.assert_allclose(sph.inertia, np.eye(3) * 0.4 * m * 0.03 ** 2, rtol=1e-12)


def test_equilateral_triangular_prism_closed_form():
    s, h, m = 0.06, 0.02, 0.25
    verts = ((0.0, 0.0), (s, 0.0), (s / 2, s * math.sqrt(3) / 2))
    props = O.Prism(vertices=verts, height=h, mass=m, position=(0.01, 0.02, 0.03)).mass_properties()
    np.testing.assert_allclose(props.com, [0.01 + s / 2, 0.02 + s * math.sqrt(3) / 6, 0.03], atol=1e-12)
    ixx = m * (s * s / 24 + h * h / 12)  # about the centroid; in-plane moments equal by symmetry
    np.testing.assert_allclose(props.inertia, np.diag([ixx, ixx, m * s * s / 12]), atol=1e-15)
    area = math.sqrt(3) / 4 * s * s
    assert O.Prism(vertices=verts, height=h, density=500.0).total_mass == pytest.approx(500.0 * area * h)


def test_rotated_box_and_parallel_axis():
    size, rpy = (0.1, 0.04, 0.02), (0.4, -0.3, 1.0)
    body = O.Box(size=size, rpy=rpy, position=(0.1, -0.2, 0.3), mass=2.0).mass_properties()
    r = pybullet_rotation(rpy)
    local = np.diag(2.0 / 12 * np.array([0.04**2 + 0.02**2, 0.1**2 + 0.02**2, 0.1**2 + 0.04**2]))
    np.testing.assert_allclose(body.inertia, r @ local @ r.T, atol=1e-15)
    # principal moments are the box's, principal axes its rotated axes (up to order and sign)
    np.testing.assert_allclose(np.sort(body.principal_moments), np.sort(np.diag(local)), rtol=1e-9)
    axes = body.principal_axes
    assert np.linalg.det(axes) == pytest.approx(1.0)
    np.testing.assert_allclose(axes @ np.diag(body.principal_moments) @ axes.T, body.inertia, atol=1e-15)
    # two point-like spheres at +-d along x: I_yy = I_zz = 2 (2/5 m r^2 + m d^2), I_xx = 2 (2/5 m r^2)
    m, rad, d = 0.5, 0.001, 0.1
    pair = O.MassProperties.combine([O.Sphere(radius=rad, mass=m, position=(s * d, 0, 0)).mass_properties()
                                     for s in (-1, 1)])
    j = 0.4 * m * rad ** 2
    np.testing.assert_allclose(pair.com, 0.0, atol=1e-15)
    np.testing.assert_allclose(np.diag(pair.inertia), [2 * j, 2 * (j + m * d * d), 2 * (j + m * d * d)], rtol=1e-12)


def test_axis_aligned_objects_keep_their_axes_as_principal_axes():
    for name in ("bar", "box", "t_shape", "cylinder", "sphere"):  # (the hammer's head is taller: I_xz != 0)
        np.testing.assert_allclose(O.get_object_spec(name).mass_properties.principal_axes, np.eye(3), atol=1e-9)


# ------------------------------------------------------------------------------- mass: Monte Carlo


def _compound() -> O.ObjectSpec:
    parts = [
        O.Box(size=(0.10, 0.04, 0.03), position=(0.02, 0.0, 0.03), rpy=(0.3, -0.2, 0.7), density=700.0),
        O.Cylinder(radius=0.02, height=0.06, position=(-0.07, 0.03, 0.04), rpy=(1.0, 0.2, 0.0), mass=0.3),
        O.Sphere(radius=0.025, position=(0.0, 0.08, 0.03), density=7850.0),
        O.Prism(vertices=((0.0, 0.0), (0.05, 0.0), (0.01, 0.04)), height=0.02, position=(0.04, -0.09, 0.02),
                rpy=(0.0, 0.5, 0.3), density=1000.0),
    ]
    placed, _ = O.place_on_table(parts)
    return O.ObjectSpec(name="compound", category="user", primitives=placed)


def test_compound_mass_properties_match_a_monte_carlo_integral():
    spec = _compound()
    lo, hi = spec.aabb
    rng = np.random.default_rng(12345)
    n = 400_000
    pts = rng.uniform(lo, hi, size=(n, 3))
    rho = np.zeros(n)
    for p in spec.primitives:
        rho += density_of(p) * inside(p, pts)
    volume = float(np.prod(hi - lo))

    def estimate(values: np.ndarray) -> tuple[float, float]:
        """Monte Carlo integral over the box and its standard error."""
        return volume * values.mean(), volume * values.std() / math.sqrt(n)

    props = spec.mass_properties
    about_origin = props.inertia + props.mass * (props.com @ props.com * np.eye(3) - np.outer(props.com, props.com))
    checks = [(props.mass, estimate(rho))]
    checks += [(props.mass * props.com[i], estimate(rho * pts[:, i])) for i in range(3)]
    r2 = np.einsum("ij,ij->i", pts, pts)
    for i in range(3):
        for j in range(i, 3):
            integrand = rho * ((r2 if i == j else 0.0) - pts[:, i] * pts[:, j])
            checks.append((about_origin[i, j], estimate(integrand)))
    for analytic, (mc, se) in checks:
        assert abs(analytic - mc) < 5 * se, (analytic, mc, se)


def test_closed_mesh_integral_matches_the_box_and_ignores_orientation():
    block = O.load_user_object(BLOCK_OBJ, mass=0.4)
    expected = O.box_mass_properties((0.04, 0.04, 0.1), 0.4, (0.0, 0.0, 0.05))
    np.testing.assert_allclose(block.mass_properties.com, expected.com, atol=1e-12)
    np.testing.assert_allclose(block.mass_properties.inertia, expected.inertia, atol=1e-12)
    vertices, triangles = O.read_obj(BLOCK_OBJ)
    flipped = O.mesh_mass_properties(vertices, triangles[:, ::-1], 0.4)  # inward-facing triangles
    np.testing.assert_allclose(flipped.inertia, expected.inertia, atol=1e-12)


def test_non_convex_mesh_integral(tmp_path):
    """An L-shaped solid: a 0.2 x 0.1 x 0.1 m bar with a 0.1 m cube on one end (non-convex)."""
    a = O.box_mass_properties((0.2, 0.1, 0.1), 2.0, (0.1, 0.05, 0.05))
    b = O.box_mass_properties((0.1, 0.1, 0.1), 1.0, (0.05, 0.05, 0.15))
    expected = O.MassProperties.combine([a, b])
    profile = [(0, 0), (0.2, 0), (0.2, 0.1), (0.1, 0.1), (0.1, 0.2), (0, 0.2)]  # in (x, z), counter-clockwise
    lines = [f"v {x} {y} {z}" for y in (0.0, 0.1) for x, z in profile]
    n = len(profile)
    faces = ["f " + " ".join(str(i + 1) for i in (0, 1, 2, 3, 4, 5)),  # y = 0 side, facing -y
             "f " + " ".join(str(n + i + 1) for i in (5, 4, 3, 2, 1, 0))]
    for i in range(n):
        j = (i + 1) % n
        faces.append(f"f {i + 1} {n + i + 1} {n + j + 1} {j + 1}")
    path = tmp_path / "l_shape.obj"
    path.write_text("\n".join(lines + faces) + "\n")
    props = O.load_user_object(path, mass=3.0).mass_properties
    shift = np.array([-0.1, -0.05, 0.0])  # the loader centres the footprint
    np.testing.assert_allclose(props.com, expected.com + shift, atol=1e-12)
    np.testing.assert_allclose(props.inertia, expected.inertia, atol=1e-12)


# ----------------------------------------------------------------------------------- pybullet bodies


@pytest.mark.parametrize("name", O.object_names())
def test_pybullet_uses_the_computed_mass_com_and_inertia(world, name):
    spec = O.get_object_spec(name)
    props = spec.mass_properties
    position, yaw = np.array([0.12, -0.05, 0.0]), 0.8
    body = O.create_object_body(world, spec, position, yaw)
    info = world.getDynamicsInfo(body, -1)
    assert info[0] == pytest.approx(props.mass)
    assert info[1] == pytest.approx(spec.lateral_friction)
    assert (info[6], info[7], info[5]) == pytest.approx((spec.rolling_friction, spec.spinning_friction,
                                                         spec.restitution))
    r_yaw = pybullet_rotation((0, 0, yaw))
    com_world, com_orn = world.getBasePositionAndOrientation(body)
    np.testing.assert_allclose(com_world, position + r_yaw @ props.com, atol=PYBULLET_POSITION_PRECISION)
    # the inertia pybullet holds, expressed in the world, equals the object's rotated by the yaw
    r_inertial = np.array(pybullet.getMatrixFromQuaternion(com_orn)).reshape(3, 3)  # inertial frame in the world
    inertia_world = r_inertial @ np.diag(info[2]) @ r_inertial.T
    np.testing.assert_allclose(inertia_world, r_yaw @ props.inertia @ r_yaw.T, atol=1e-9 * np.abs(props.inertia).max())
    got_position, got_orn = O.get_object_pose(world, body, spec)
    np.testing.assert_allclose(got_position, position, atol=PYBULLET_POSITION_PRECISION)
    np.testing.assert_allclose(quaternion_to_matrix(got_orn), r_yaw, atol=PYBULLET_ANGLE_PRECISION)


def test_angular_acceleration_follows_the_inertia_tensor():
    """A torque applied to a resting body in zero gravity spins it as I^-1 tau predicts."""
    client = BulletClient(connection_mode=pybullet.DIRECT)
    try:
        spec = _compound()  # rotated parts: a full, non-diagonal inertia tensor
        body = O.create_object_body(client, spec, (0, 0, 0.5), 0.3)
        tau = np.array([0.002, -0.001, 0.003])
        client.applyExternalTorque(body, -1, tau.tolist(), pybullet.WORLD_FRAME)
        client.stepSimulation()
        omega = np.array(client.getBaseVelocity(body)[1])
        r = pybullet_rotation((0, 0, 0.3))
        expected = np.linalg.solve(r @ spec.mass_properties.inertia @ r.T, tau) / 240.0
        np.testing.assert_allclose(omega, expected, rtol=1e-6)
    finally:
        client.disconnect()


@pytest.mark.parametrize("name", O.object_names())
def test_builtin_objects_rest_on_the_table(world, name):
    spec = O.get_object_spec(name)
    for position, yaw in (((0.0, 0.0, 0.0), 0.0), ((0.1, -0.07, 0.0), 2.2)):
        body = O.create_object_body(world, spec, position, yaw)
        settled, orn = object_pose_after_settling(world, body, spec)
        assert np.linalg.norm(settled - np.asarray(position)) < 0.003
        assert tilt(orn) < math.radians(2.0)
        world.removeBody(body)


@pytest.mark.parametrize("name", O.object_names())
def test_rays_hit_the_object_at_its_reference_grasps(world, name):
    """The grasp points lie on the object (and pybullet's ray test sees the compound)."""
    spec = O.get_object_spec(name)
    position, yaw = (0.05, 0.02, 0.0), -1.1
    body = O.create_object_body(world, spec, position, yaw)
    for grasp in spec.reference_grasps:
        x, y, _ = grasp.in_world(position, yaw)
        hit = world.rayTest([x, y, 0.5], [x, y, -0.01])[0]
        assert hit[0] == body, grasp


def test_world_vertices_bound_the_body(world):
    # boxes only; pybullet's AABB of a compound is its local bounding box transformed: exact for a
    # single box and the box with its centred knob, conservative for the T and the (tilted) hammer
    for name in ("bar", "hammer", "t_shape", "modified_box"):
        spec = O.get_object_spec(name)
        body = O.create_object_body(world, spec, (0.03, 0.04, 0.0), 0.6)
        position, orn = O.get_object_pose(world, body, spec)
        vertices = O.world_vertices(spec, position, orn)
        lo, hi = world.getAABB(body)
        assert np.all(vertices.min(axis=0) >= np.asarray(lo) - 1e-6)
        assert np.all(vertices.max(axis=0) <= np.asarray(hi) + 1e-6)
        if name in ("bar", "modified_box"):
            np.testing.assert_allclose(vertices.min(axis=0), lo, atol=1e-6)
            np.testing.assert_allclose(vertices.max(axis=0), hi, atol=1e-6)
        np.testing.assert_allclose(O.world_vertices(spec, position, 0.6), vertices,
                                   atol=0.2 * PYBULLET_ANGLE_PRECISION)
        world.removeBody(body)


def test_reset_object_pose_round_trips(world):
    spec = O.get_object_spec("hammer")
    body = O.create_object_body(world, spec, (0, 0, 0), 0.0)
    O.reset_object_pose(world, body, spec, (0.1, 0.2, 0.0), 1.3)
    position, orn = O.get_object_pose(world, body, spec)
    np.testing.assert_allclose(position, [0.1, 0.2, 0.0], atol=PYBULLET_POSITION_PRECISION)
    np.testing.assert_allclose(quaternion_to_matrix(orn), pybullet_rotation((0, 0, 1.3)),
                               atol=PYBULLET_ANGLE_PRECISION)
    quaternion = pybullet.getQuaternionFromEuler((0.1, 0.2, 0.3))
    O.reset_object_pose(world, body, spec, (0.0, 0.0, 0.2), quaternion)
    np.testing.assert_allclose(quaternion_to_matrix(O.get_object_pose(world, body, spec)[1]),
                               pybullet_rotation((0.1, 0.2, 0.3)), atol=PYBULLET_ANGLE_PRECISION)


def test_recreating_bodies_reuses_shapes_and_leaves_no_bodies(world):
    specs = [O.get_object_spec(n) for n in ("cup", "triangle", "hammer")]
    user = O.load_user_object(BLOCK_OBJ)
    bodies_before = world.getNumBodies()
    first = [O.create_object_body(world, s, (0, 0, 0), 0) for s in specs + [user]]
    for b in first:
        world.removeBody(b)
    probe_before = world.createCollisionShape(pybullet.GEOM_SPHERE, radius=0.01)
    for i in range(100):
        for s in specs + [user]:
            world.removeBody(O.create_object_body(world, s, (0.001 * i, 0, 0), 0.1 * i))
    probe_after = world.createCollisionShape(pybullet.GEOM_SPHERE, radius=0.01)
    assert probe_after == probe_before + 1  # no collision shape was created in the loop
    assert world.getNumBodies() == bodies_before
    assert O.cached_shape_count(world) == 4


def test_fresh_bodies_are_independent_of_history():
    """The same object created at the same pose moves identically whatever the client did before."""
    def trajectory(history: bool) -> list:
        client = BulletClient(connection_mode=pybullet.DIRECT)
        client.setGravity(0, 0, -9.81)
        client.createMultiBody(0, client.createCollisionShape(pybullet.GEOM_PLANE))
        spec = O.get_object_spec("hammer")
        if history:
            for name in ("cup", "hammer"):
                other = O.create_object_body(client, O.get_object_spec(name), (0.2, 0, 0), 0.3)
                for _ in range(30):
                    client.stepSimulation()
                client.removeBody(other)
        body = O.create_object_body(client, spec, (0.01, 0.02, 0.004), 0.4)
        out = []
        for _ in range(120):
            client.stepSimulation()
            out.append(client.getBasePositionAndOrientation(body))
        client.disconnect()
        return out

    assert trajectory(False) == trajectory(True)


def test_shapes_are_rebuilt_after_reset_simulation(world):
    spec = O.get_object_spec("triangle")
    O.create_object_body(world, spec, (0, 0, 0), 0)
    world.resetSimulation()
    O.forget_cached_shapes(world)
    assert O.cached_shape_count(world) == 0
    world.setGravity(0, 0, -9.81)
    world.createMultiBody(0, world.createCollisionShape(pybullet.GEOM_PLANE))
    body = O.create_object_body(world, spec, (0, 0, 0), 0)
    settled, orn = object_pose_after_settling(world, body, spec, 0.5)
    assert np.linalg.norm(settled) < 0.003 and tilt(orn) < math.radians(2.0)


# -------------------------------------------------------------------------------- the 11 objects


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
        for b in names[i + 1:]:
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


# -------------------------------------------------------------------------------- resolving objects


def test_resolve_names_sets_and_lists():
    assert [o.name for o in O.resolve_objects("simple")] == list(O.OBJECT_SETS["simple"])
    assert [o.name for o in O.resolve_objects("hammer")] == ["hammer"]
    mixed = O.resolve_objects(["bar", "complex", str(BLOCK_OBJ), {"path": BLOCK_OBJ, "name": "big", "scale": 1.5}])
    assert [o.name for o in mixed] == ["bar", *O.OBJECT_SETS["complex"], "example_block", "big"]
    assert O.resolve_objects(["bar", "bar"])[0] is O.resolve_objects(["bar", "bar"])[1]


@pytest.mark.parametrize("bad", ["anvil", ["bar", "anvil"]])
def test_unknown_names_list_the_valid_ones(bad):
    with pytest.raises(ValueError) as err:
        O.resolve_objects(bad)
    message = str(err.value)
    assert "anvil" in message
    for name in (*O.object_names(), *O.OBJECT_SETS):
        assert name in message


def test_bad_object_arguments():
    with pytest.raises(FileNotFoundError, match="no_such_mesh.obj"):
        O.resolve_objects("/tmp/no_such_mesh.obj")
    with pytest.raises(ValueError, match="no_such_robot.urdf"):
        O.resolve_objects({"path": "no_such_robot.urdf"})
    with pytest.raises(ValueError, match="may have"):
        O.resolve_objects({"path": str(BLOCK_OBJ), "colour": "red"})
    with pytest.raises(ValueError, match="at least one"):
        O.resolve_objects([])
    with pytest.raises(TypeError):
        O.resolve_objects(3)
    with pytest.raises(ValueError, match="two different objects"):
        O.resolve_objects([{"path": str(BLOCK_OBJ), "name": "bar"}, "bar"])
    with pytest.raises(ValueError, match="OBJ only"):
        O.resolve_objects({"path": str(MALLET_URDF), "mass": 1.0})
    with pytest.raises(ValueError, match="mass"):
        O.resolve_objects({"path": str(BLOCK_OBJ), "mass": -1.0})


# -------------------------------------------------------------------------------- user objects


def test_user_obj_loads_with_its_mass_and_rests_on_the_table(world):
    default, custom = O.resolve_objects([str(BLOCK_OBJ), {"path": BLOCK_OBJ, "mass": 0.35, "scale": 0.8,
                                                          "name": "small", "friction": 0.9}])
    assert default.mass == pytest.approx(O.DEFAULT_USER_MASS)
    assert custom.mass == pytest.approx(0.35)
    np.testing.assert_allclose(custom.aabb[0], [-0.016, -0.016, 0.0], atol=1e-12)
    np.testing.assert_allclose(custom.aabb[1], [0.016, 0.016, 0.08], atol=1e-12)
    for obj, position in ((default, (0.0, 0.0, 0.0)), (custom, (0.15, 0.1, 0.0))):
        body = O.create_object_body(world, obj, position, 0.5)
        info = world.getDynamicsInfo(body, -1)
        assert info[0] == pytest.approx(obj.mass)
        assert info[1] == pytest.approx(obj.lateral_friction)
        np.testing.assert_allclose(sorted(info[2]), sorted(obj.mass_properties.principal_moments), rtol=1e-9)
        settled, orn = object_pose_after_settling(world, body, obj)
        assert np.linalg.norm(settled - np.asarray(position)) < 0.003
        assert tilt(orn) < math.radians(2.0)
        x, y = position[:2]
        hit = world.rayTest([x, y, 0.5], [x, y, -0.01])[0]
        assert hit[0] == body and hit[3][2] == pytest.approx(obj.aabb[1][2], abs=0.0015)
    assert custom.lateral_friction == pytest.approx(0.9)


def test_user_urdf_loads_with_its_own_mass_and_rests_on_the_table(world):
    (mallet,) = O.resolve_objects(str(MALLET_URDF))
    assert mallet.kind == "urdf" and mallet.mass is None
    position = (0.05, -0.08, 0.0)
    body = O.create_object_body(world, mallet, position, 1.0)
    masses = [world.getDynamicsInfo(body, link)[0] for link in range(-1, world.getNumJoints(body))]
    assert masses == pytest.approx([0.14, 0.03])
    settled, orn = object_pose_after_settling(world, body, mallet)
    assert np.linalg.norm(settled - np.asarray(position)) < 0.003
    assert tilt(orn) < math.radians(2.0)
    lowest = min(world.getAABB(body, link)[0][2] for link in range(-1, world.getNumJoints(body)))
    assert abs(lowest) < 0.003
    vertices = O.world_vertices(mallet, settled, orn)
    assert vertices[:, 2].min() == pytest.approx(0.0, abs=0.003)
    assert vertices[:, 2].max() == pytest.approx(0.1, abs=0.004)


def test_user_urdf_friction_override(world):
    (mallet,) = O.resolve_objects({"path": str(MALLET_URDF), "friction": 0.95})
    body = O.create_object_body(world, mallet, (0, 0, 0), 0)
    assert [world.getDynamicsInfo(body, link)[1] for link in (-1, 0)] == pytest.approx([0.95, 0.95])
