"""The camera model: pixel <-> world <-> action conversions, and agreement with pybullet's renderer."""

import math

import numpy as np
import pybullet
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from grasp_env.conventions import action_to_pixel, pixel_to_action, wrap_angle, wrap_low
from grasp_env.sim.camera import CameraIntrinsics
from grasp_env.sim.robots import home_camera
from grasp_env.sim.world import Simulation

CAMERA = home_camera(128, 96)


@settings(max_examples=300, deadline=None)
@given(
    u=st.floats(0.0, 128.0, exclude_max=True),
    v=st.floats(0.0, 96.0, exclude_max=True),
    depth=st.floats(0.06, 1.9),
)
def test_pixel_world_pixel_round_trip(u, v, depth):
    world = CAMERA.pixel_to_world(np.array([u, v]), depth)
    pixel, back_depth = CAMERA.world_to_pixel(world)
    np.testing.assert_allclose(pixel, [u, v], atol=1e-9)
    assert back_depth == pytest.approx(depth, abs=1e-12)


@settings(max_examples=300, deadline=None)
@given(
    ax=st.floats(-1.0, 1.0),
    ay=st.floats(-1.0, 1.0),
    at=st.floats(-1.0, 1.0, exclude_min=True),
)
def test_action_pixel_action_round_trip(ax, ay, at):
    pixel, theta = action_to_pixel(np.array([ax, ay, at]), 128, 96)
    assert -np.pi < theta <= np.pi
    back = pixel_to_action(pixel, theta, 128, 96)
    np.testing.assert_allclose(back[:2], [ax, ay], atol=1e-6)
    # theta = -pi and pi are the same angle: (-pi, pi] keeps pi.
    assert wrap_angle(np.pi * (back[2] - at)) == pytest.approx(0.0, abs=1e-5)


@settings(max_examples=200, deadline=None)
@given(theta=st.floats(-np.pi, np.pi))
def test_image_angle_world_direction_round_trip(theta):
    direction = CAMERA.image_angle_to_world_direction(theta)
    assert np.linalg.norm(direction) == pytest.approx(1.0)
    back = CAMERA.world_direction_to_image_angle(direction)
    assert wrap_angle(back - theta) == pytest.approx(0.0, abs=1e-9)


def test_angle_is_measured_from_u_towards_v():
    # theta = pi/2 points along +v: a world direction that moves a point down the image.
    origin = CAMERA.pixel_to_world(np.array([64.0, 48.0]), 0.55)
    moved = origin + 0.01 * CAMERA.image_angle_to_world_direction(np.pi / 2)
    (u0, v0), _ = CAMERA.world_to_pixel(origin)
    (u1, v1), _ = CAMERA.world_to_pixel(moved)
    assert abs(u1 - u0) < 1e-9 and v1 > v0 + 1.0


def test_wrap_angle_range():
    angles = np.linspace(-10, 10, 1001)
    wrapped = wrap_angle(angles)
    assert np.all(wrapped > -np.pi) and np.all(wrapped <= np.pi)
    np.testing.assert_allclose(np.cos(wrapped), np.cos(angles), atol=1e-12)
    assert wrap_angle(-np.pi) == pytest.approx(np.pi)


def test_wrap_low_closes_the_lower_end():
    for angle in np.linspace(-10, 10, 1001):
        for half in (np.pi, np.pi / 2):
            wrapped = wrap_low(float(angle), half)
            assert -half <= wrapped < half and math.isclose(math.cos(2 * np.pi / (2 * half) * (wrapped - angle)), 1.0)
    assert wrap_low(np.pi) == -np.pi and wrap_low(np.pi / 2, np.pi / 2) == -np.pi / 2


def test_invalid_intrinsics_are_refused():
    with pytest.raises(ValueError, match="near"):
        CameraIntrinsics(64, 64, 45.0, 0.0, 2.0)
    with pytest.raises(ValueError, match="fov"):
        CameraIntrinsics(64, 64, 190.0, 0.1, 2.0)


@pytest.mark.parametrize("renderer", ["tiny"])
@pytest.mark.parametrize("fraction", [0.2, 0.4, 0.6, 0.8])
def test_rendered_pixels_are_sampled_at_their_centres(renderer, fraction):
    """A box whose corner lies at (64 + f, 40 + f): pixel (40, 64) is covered iff its centre
    (64.5, 40.5) lies inside the box, i.e. iff f <= 0.5."""
    sim = Simulation(renderer=renderer)
    try:
        camera = home_camera(128, 96)
        client = sim.client
        half = [0.1, 0.1, 0.01]
        shape = client.createCollisionShape(pybullet.GEOM_BOX, halfExtents=half)
        corner = camera.pixel_to_world(np.array([64 + fraction, 40 + fraction]), camera.pose[2, 3] - 0.1)
        # u grows with world x and v with world -y: the box extends towards +u and +v from its corner.
        body = client.createMultiBody(0.0, shape, basePosition=[corner[0] + 0.1, corner[1] - 0.1, 0.09])
        _, _, segmentation = sim.render(camera)
        covered = segmentation == body
        assert covered[40, 64] == (fraction <= 0.5)
        assert covered[41, 65]
    finally:
        sim.close()


def test_rendered_depth_and_projection_match_the_model():
    """A small sphere placed at a known world point is rendered where the model projects it, at the
    depth the model predicts; the bare table reads the camera height exactly."""
    sim = Simulation()
    try:
        camera = home_camera(128, 96)
        client = sim.client
        centre = np.array([0.74, 0.05, 0.10])
        radius = 0.012
        shape = client.createCollisionShape(pybullet.GEOM_SPHERE, radius=radius)
        visual = client.createVisualShape(pybullet.GEOM_SPHERE, radius=radius, rgbaColor=[1, 0, 0, 1])
        body = client.createMultiBody(0.0, shape, visual, basePosition=centre)
        _, depth, segmentation = sim.render(camera)
        rows, cols = np.nonzero(segmentation == body)
        assert len(rows) > 10
        observed = np.array([cols.mean() + 0.5, rows.mean() + 0.5])
        predicted, predicted_depth = camera.world_to_pixel(centre)
        np.testing.assert_allclose(observed, predicted, atol=0.25)
        # The sphere's nearest point to the camera lies one radius above its centre.
        assert depth[segmentation == body].min() == pytest.approx(predicted_depth - radius, abs=2e-3)
        table = depth[segmentation == sim.table]
        np.testing.assert_allclose(table, camera.pose[2, 3], atol=1e-4)
        world = camera.pixel_to_world(np.array([cols[0] + 0.5, rows[0] + 0.5]), depth[rows[0], cols[0]])
        assert np.linalg.norm(world - centre) == pytest.approx(radius, abs=3e-3)
    finally:
        sim.close()
