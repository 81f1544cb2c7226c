"""Tests of the mass properties (grasp_env.objects.mass, the primitives' closed forms): closed forms,
the parallel-axis theorem, a Monte Carlo integral of a compound, closed and non-convex meshes."""

from __future__ import annotations

import math

import numpy as np
import pytest
from object_helpers import BLOCK_OBJ, compound_spec, density_of, inside, pybullet_rotation

from grasp_env import objects as O


def test_box_cylinder_sphere_closed_forms():
    a, b, c, rho = 0.1, 0.04, 0.03, 700.0
    box = O.Box(size=(a, b, c), density=rho).mass_properties()
    m = rho * a * b * c
    assert box.mass == pytest.approx(m)
    np.testing.assert_allclose(
        np.diag(box.inertia), m / 12 * np.array([b * b + c * c, a * a + c * c, a * a + b * b]), rtol=1e-12
    )

    r, h = 0.02, 0.07
    cyl = O.Cylinder(radius=r, height=h, mass=0.3).mass_properties()
    np.testing.assert_allclose(
        np.diag(cyl.inertia),
        0.3 * np.array([(3 * r * r + h * h) / 12, (3 * r * r + h * h) / 12, r * r / 2]),
        rtol=1e-12,
    )

    sph = O.Sphere(radius=0.03, density=rho).mass_properties()
    m = rho * 4 / 3 * math.pi * 0.03**3
    assert sph.mass == pytest.approx(m)
    np.testing.assert_allclose(sph.inertia, np.eye(3) * 0.4 * m * 0.03**2, rtol=1e-12)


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
    pair = O.MassProperties.combine(
        [O.Sphere(radius=rad, mass=m, position=(s * d, 0, 0)).mass_properties() for s in (-1, 1)]
    )
    j = 0.4 * m * rad**2
    np.testing.assert_allclose(pair.com, 0.0, atol=1e-15)
    np.testing.assert_allclose(np.diag(pair.inertia), [2 * j, 2 * (j + m * d * d), 2 * (j + m * d * d)], rtol=1e-12)


def test_compound_mass_properties_match_a_monte_carlo_integral():
    spec = compound_spec()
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
    """An L-shaped solid: a 0.2 x 0.1 x 0.1 m bar with a 0.1 m cube on one end (non-convex), loaded at a scale
    of 0.4 (at full size it would not fit the view)."""
    s = 0.4
    a = O.box_mass_properties((0.2 * s, 0.1 * s, 0.1 * s), 2.0, (0.1 * s, 0.05 * s, 0.05 * s))
    b = O.box_mass_properties((0.1 * s, 0.1 * s, 0.1 * s), 1.0, (0.05 * s, 0.05 * s, 0.15 * s))
    expected = O.MassProperties.combine([a, b])
    profile = [(0, 0), (0.2, 0), (0.2, 0.1), (0.1, 0.1), (0.1, 0.2), (0, 0.2)]  # in (x, z), counter-clockwise
    lines = [f"v {x} {y} {z}" for y in (0.0, 0.1) for x, z in profile]
    n = len(profile)
    faces = [
        "f " + " ".join(str(i + 1) for i in (0, 1, 2, 3, 4, 5)),  # y = 0 side, facing -y
        "f " + " ".join(str(n + i + 1) for i in (5, 4, 3, 2, 1, 0)),
    ]
    for i in range(n):
        j = (i + 1) % n
        faces.append(f"f {i + 1} {n + i + 1} {n + j + 1} {j + 1}")
    path = tmp_path / "l_shape.obj"
    path.write_text("\n".join(lines + faces) + "\n")
    props = O.load_user_object(path, mass=3.0, scale=s).mass_properties
    shift = np.array([-0.1, -0.05, 0.0]) * s  # the loader centres the footprint
    np.testing.assert_allclose(props.com, expected.com + shift, atol=1e-12)
    np.testing.assert_allclose(props.inertia, expected.inertia, atol=1e-12)


def test_every_primitive_mesh_is_closed_and_encloses_its_volume():
    parts = [
        O.Box(size=(0.1, 0.04, 0.03), rpy=(0.3, -0.2, 0.7), position=(0.01, 0.0, 0.02), density=700.0),
        O.Cylinder(radius=0.02, height=0.06, rpy=(1.0, 0.2, 0.0), density=700.0),
        O.Sphere(radius=0.025, position=(0.0, 0.08, 0.03), density=700.0),
        O.Prism(vertices=((0.0, 0.0), (0.05, 0.0), (0.01, 0.04)), height=0.02, density=700.0),
    ]
    for part in parts:
        vertices, triangles = part.mesh()
        assert O.is_closed_mesh(triangles)
        props = O.mesh_mass_properties(vertices, triangles, 1.0)
        volume = (
            np.einsum(
                "ij,ij->i", vertices[triangles[:, 0]], np.cross(vertices[triangles[:, 1]], vertices[triangles[:, 2]])
            ).sum()
            / 6.0
        )
        # polygons of 32 sides inside the round surfaces: at most 2 % less volume
        assert part.volume * 0.98 <= volume <= part.volume * (1 + 1e-12), type(part).__name__
        np.testing.assert_allclose(props.com, part.mass_properties().com, atol=1e-12)


def test_a_convex_mesh_cube_has_the_box_mass_properties_and_insets_exactly():
    box = O.Box(size=(0.04, 0.03, 0.02), density=900.0, position=(0.01, 0.02, 0.03), rpy=(0.1, 0.2, 0.3))
    vertices, triangles = box.local_mesh()
    mesh = O.ConvexMesh(vertices=vertices, triangles=triangles, density=900.0, position=box.position, rpy=box.rpy)
    assert mesh.volume == pytest.approx(box.volume, rel=1e-12)
    np.testing.assert_allclose(mesh.mass_properties().com, box.mass_properties().com, atol=1e-12)
    np.testing.assert_allclose(mesh.mass_properties().inertia, box.mass_properties().inertia, atol=1e-15)
    inner, _ = mesh.collision_mesh(0.001)
    np.testing.assert_allclose(np.abs(inner).max(axis=0), [0.019, 0.014, 0.009], atol=1e-12)
    dented = np.array(vertices)
    dented[0] *= 0.5  # a corner pushed in: the neighbouring faces fold
    with pytest.raises(ValueError, match="not convex"):
        O.ConvexMesh(vertices=dented, triangles=triangles, density=900.0)
    with pytest.raises(ValueError, match="closed"):
        O.ConvexMesh(vertices=vertices, triangles=triangles[:-1], density=900.0)


def test_a_superquadric_ellipsoid_cut_flat_encloses_the_analytic_volume():
    from grasp_env.objects.generated import superquadric_mesh

    a, b, c, cut = 0.05, 0.03, 0.02, 0.5
    vertices, triangles = superquadric_mesh((a, b, c), (1.0, 1.0), cut, segments=48, rings=24)
    mesh = O.ConvexMesh(vertices=vertices, triangles=triangles, density=1000.0)
    exact = math.pi * a * b * c * ((1 + cut) - (1 + cut**3) / 3)  # the ellipsoid above z = -cut * c
    assert 0.97 * exact <= mesh.volume <= exact
    assert vertices[:, 2].min() == pytest.approx(-cut * c) and vertices[:, 2].max() == pytest.approx(c)
