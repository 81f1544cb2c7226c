"""Tests of grasp_env.collection.policies: segmentation against the table, the quasi-random policy's box and draws,
and the principal-axis baseline."""

from __future__ import annotations

import numpy as np
import pytest

import grasp_env.collection.policies
import grasp_env.conventions
from grasp_env.collection.policies import (
    BoundingBox,
    FailedGraspAvoidance,
    NoGraspError,
    NoObjectFoundError,
    PrincipalAxisPolicy,
    QuasiRandomPolicy,
    best_overlap_box,
    failed_grasps,
    mask_bounding_box,
    object_components,
    segment_object,
    selective_search_boxes,
    surface_heights,
)
from grasp_env.conventions import action_to_pixel, pixel_to_action
from grasp_env.envs.grasp_tuple import GraspTupleEnv
from grasp_env.objects import get_object_spec, object_names, world_vertices
from grasp_env.testing import top_down_camera

SIZE = 64
TABLE_RGB = (186, 162, 124)


def table_scene(
    blocks: list[tuple[slice, slice, float]],
    size: int = SIZE,
    table_height: float = 0.55,
    colour_patches: list[tuple[slice, slice]] = (),
) -> dict:
    """An env-like (observation, info) of a flat table with raised blocks (rows, cols, height in m) and flat
    patches of another colour, seen from ``table_height`` above by a 45-degree camera looking straight down."""
    focal_length = 0.5 * size / np.tan(np.deg2rad(45) / 2)
    intrinsics, extrinsics = top_down_camera(size, size, focal_length, (0.7, 0.0, table_height))
    depth = np.full((size, size), table_height, dtype=np.float32)
    rgb = np.empty((size, size, 3), dtype=np.uint8)
    rgb[:] = TABLE_RGB
    for rows, cols, height in blocks:
        depth[rows, cols] = table_height - height
        rgb[rows, cols] = TABLE_RGB  # same colour as the table: only the depth shows it
    for rows, cols in colour_patches:
        rgb[rows, cols] = (40, 90, 200)
    observation = np.concatenate([rgb, np.zeros((size, size, 1), np.uint8)], axis=-1)
    return {"observation": observation, "info": {"depth": depth, "intrinsics": intrinsics, "extrinsics": extrinsics}}


def rotated_bar_scene(angle: float, length_px: float = 30, width_px: float = 8, size: int = SIZE) -> dict:
    """A 2 cm high bar whose long axis is at ``angle`` (from +u towards +v), centred at (30.5, 33.5)."""
    v, u = np.mgrid[0:size, 0:size] + 0.5
    du, dv = u - 30.5, v - 33.5
    along = du * np.cos(angle) + dv * np.sin(angle)
    across = -du * np.sin(angle) + dv * np.cos(angle)
    inside = (np.abs(along) <= length_px / 2) & (np.abs(across) <= width_px / 2)
    scene = table_scene([])
    scene["info"]["depth"][inside] -= 0.02
    return scene


# ---------------------------------------------------------------------------------------------------- segmentation


def test_surface_heights_deproject_the_table_to_zero_and_blocks_to_their_height():
    scene = table_scene([(slice(10, 20), slice(30, 40), 0.03)])
    info = scene["info"]
    heights = surface_heights(info["depth"], info["intrinsics"], info["extrinsics"])
    assert np.allclose(heights[info["depth"] == 0.55], 0.0, atol=1e-6)
    assert np.allclose(heights[10:20, 30:40], 0.03, atol=1e-6)


def test_segmentation_takes_the_largest_component_above_5_mm():
    scene = table_scene(
        [
            (slice(10, 30), slice(20, 35), 0.04),  # the object
            (slice(50, 52), slice(5, 7), 0.01),  # a small speck: not the largest
            (slice(40, 48), slice(40, 48), 0.004),
        ]
    )  # 4 mm: table, not object
    info = scene["info"]
    mask = segment_object(None, info["depth"], info["intrinsics"], info["extrinsics"])
    expected = np.zeros((SIZE, SIZE), np.uint8)
    expected[10:30, 20:35] = 1
    assert mask.dtype == np.uint8 and np.array_equal(mask, expected)
    assert mask_bounding_box(mask) == BoundingBox(20, 10, 15, 20)


def test_colour_counts_for_surfaces_too_low_for_the_depth_cue():
    # A 3 mm thin blade (coloured) attached to a raised handle: depth alone sees only the handle.
    scene = table_scene([(slice(20, 30), slice(10, 20), 0.02)], colour_patches=[(slice(23, 27), slice(20, 45))])
    rgb, info = scene["observation"][..., :3], scene["info"]
    info["depth"][23:27, 20:45] = 0.55 - 0.003
    depth_only = segment_object(None, info["depth"], info["intrinsics"], info["extrinsics"])
    with_colour = segment_object(rgb, info["depth"], info["intrinsics"], info["extrinsics"])
    assert mask_bounding_box(depth_only) == BoundingBox(10, 20, 10, 10)
    assert mask_bounding_box(with_colour) == BoundingBox(10, 20, 35, 10)
    off = segment_object(rgb, info["depth"], info["intrinsics"], info["extrinsics"], colour_tolerance=None)
    assert np.array_equal(off, depth_only)


def test_empty_table_raises():
    scene = table_scene([])
    with pytest.raises(NoObjectFoundError, match="no object"):
        QuasiRandomPolicy()(scene["observation"], scene["info"], np.random.default_rng(0))


def test_bad_inputs_raise_clear_errors():
    scene = table_scene([(slice(10, 20), slice(10, 20), 0.02)])
    info = scene["info"]
    with pytest.raises(ValueError, match="depth"):
        surface_heights(info["depth"].astype(np.uint8), info["intrinsics"], info["extrinsics"])
    with pytest.raises(ValueError, match="intrinsics"):
        surface_heights(info["depth"], np.eye(4), info["extrinsics"])
    with pytest.raises(ValueError, match="missing"):
        QuasiRandomPolicy()(scene["observation"], {"depth": info["depth"]}, np.random.default_rng(0))
    with pytest.raises(TypeError, match="Generator"):
        QuasiRandomPolicy()(scene["observation"], info, 0)
    with pytest.raises(ValueError, match="box_method: expected one of"):
        QuasiRandomPolicy(box_method="edge_boxes")
    with pytest.raises(ValueError, match="margin_px"):
        QuasiRandomPolicy(margin_px=-1)


# ---------------------------------------------------------------------------------------------------- quasi-random


def test_quasi_random_draws_are_uniform_in_the_box_and_in_theta():
    scene = table_scene([(slice(10, 30), slice(20, 35), 0.04)])
    policy = QuasiRandomPolicy(margin_px=2)
    rgb, info = scene["observation"][..., :3], scene["info"]
    rng = np.random.default_rng(5)
    proposals = [policy.propose(rgb, info["depth"], info["intrinsics"], info["extrinsics"], rng) for _ in range(4000)]
    box = proposals[0].box
    assert box == BoundingBox(18, 8, 19, 24)
    pixels = np.array([p.pixel for p in proposals])
    thetas = np.array([p.theta for p in proposals])
    assert box.contains(pixels).all()
    assert (thetas > -np.pi).all() and (thetas <= np.pi).all()
    # Uniform: each of 4 equal bins of u, v and theta holds a quarter (binomial sd ~27 of 1000).
    for values, lo, hi in (
        (pixels[:, 0], box.x, box.x + box.width),
        (pixels[:, 1], box.y, box.y + box.height),
        (thetas, -np.pi, np.pi),
    ):
        counts = np.histogram(values, bins=4, range=(lo, hi))[0]
        assert np.all(np.abs(counts - 1000) < 120), counts
    # The action is the proposal's pixel and theta in the env's convention, float32.
    for p in proposals[:50]:
        assert p.action.dtype == np.float32 and p.action.shape == (3,) and np.abs(p.action).max() <= 1
        pixel, theta = action_to_pixel(p.action, SIZE, SIZE)
        assert np.allclose(pixel, p.pixel, atol=1e-4) and np.isclose(theta, p.theta, atol=1e-6)


def test_quasi_random_uses_only_the_given_generator():
    scene = table_scene([(slice(10, 30), slice(20, 35), 0.04)])
    policy = QuasiRandomPolicy()
    first = [policy(scene["observation"], scene["info"], np.random.default_rng(3)) for _ in range(2)]
    np.random.seed(123)  # the global generator plays no part
    again = policy(scene["observation"], scene["info"], np.random.default_rng(3))
    other = policy(scene["observation"], scene["info"], np.random.default_rng(4))
    assert np.array_equal(first[0], first[1]) and np.array_equal(first[0], again)
    assert not np.array_equal(first[0], other)


def test_the_box_grows_by_the_margin_but_stays_in_the_image():
    assert BoundingBox(0, 5, 10, 10).grown(2, 64, 64) == BoundingBox(0, 3, 12, 14)
    assert BoundingBox(60, 60, 4, 4).grown(2, 64, 64) == BoundingBox(58, 58, 6, 6)


@pytest.mark.parametrize("name", object_names())
def test_box_contains_the_projected_footprint_of_every_built_in_object(name):
    spec = get_object_spec(name)
    env = GraspTupleEnv(objects=[spec], robot="gripper", image_size=SIZE)
    policy = QuasiRandomPolicy()
    try:
        for seed in range(4):
            observation, info = env.reset(seed=seed)
            rgb = observation[..., :3]
            # The segmentation recovers exactly the env's (simulator) object mask...
            mask = segment_object(rgb, info["depth"], info["intrinsics"], info["extrinsics"])
            assert np.array_equal(mask, info["mask"]), f"{name} seed {seed}: segmentation != env mask"
            box = policy.box(rgb, info["depth"], info["intrinsics"], info["extrinsics"])
            # ... the box holds every object pixel ...
            rows, cols = np.nonzero(info["mask"])
            corners = np.concatenate([np.stack([cols, rows], 1), np.stack([cols + 1, rows + 1], 1)])
            assert box.contains(corners).all()
            # ... and every vertex of the object's geometry, projected into the image.
            pose = info["object_pose"]
            pixels, _ = env.camera.world_to_pixel(world_vertices(spec, pose[:3], pose[3:]))
            outside = pixels[~box.contains(pixels)]
            assert len(outside) == 0, f"{name} seed {seed}: vertices {outside[:3].tolist()} outside {box}"
    finally:
        env.close()


# ---------------------------------------------------------------------------------------------------- selective search


def test_box_overlap_is_intersection_over_union():
    box = BoundingBox(0, 0, 10, 10)
    assert box.iou(box) == 1.0 and box.iou(BoundingBox(20, 20, 5, 5)) == 0.0
    assert box.iou(BoundingBox(5, 0, 10, 10)) == pytest.approx(50 / 150)
    assert box.iou(BoundingBox(2, 2, 5, 5)) == pytest.approx(25 / 100)  # inside


def test_the_best_overlap_proposal_does_not_depend_on_the_proposals_order():
    target = BoundingBox(10, 10, 20, 20)
    proposals = [
        BoundingBox(0, 0, 64, 64),
        BoundingBox(11, 10, 20, 20),
        BoundingBox(9, 10, 20, 20),
        BoundingBox(10, 10, 19, 20),
        BoundingBox(30, 30, 5, 5),
    ]
    # (11, 10) and (9, 10) overlap 19/21 of a union; (10, 10, 19, 20) overlaps 19/20: it wins.
    rng = np.random.default_rng(0)
    for _ in range(10):
        shuffled = [proposals[i] for i in rng.permutation(len(proposals))]
        assert best_overlap_box(shuffled, target) == BoundingBox(10, 10, 19, 20)
    tied = [BoundingBox(11, 10, 20, 20), BoundingBox(9, 10, 20, 20)]  # same overlap, same size: first by (x, y)
    assert best_overlap_box(tied, target) == best_overlap_box(tied[::-1], target) == BoundingBox(9, 10, 20, 20)
    with pytest.raises(NoObjectFoundError):
        best_overlap_box([], target)


@pytest.mark.parametrize("name", ["bar", "hammer", "cup"])
def test_selective_search_box_is_the_proposal_of_best_overlap_with_the_object(name):
    env = GraspTupleEnv(objects=name, robot="gripper", image_size=SIZE)
    segmentation, search = QuasiRandomPolicy(), QuasiRandomPolicy(box_method="selective_search")
    assert search.describe()["box_method"] == "selective_search"
    try:
        for seed in range(3):
            observation, info = env.reset(seed=seed)
            rgb, camera = observation[..., :3], (info["depth"], info["intrinsics"], info["extrinsics"])
            object_box = mask_bounding_box(segment_object(rgb, *camera))
            proposals = selective_search_boxes(rgb)
            assert len(proposals) > 1 and all(isinstance(p, BoundingBox) for p in proposals)
            chosen = best_overlap_box(proposals, object_box)
            assert chosen in proposals and all(chosen.iou(object_box) >= p.iou(object_box) for p in proposals)
            # Selective search finds the object: overlap above 0.5, Uijlings et al.'s (PASCAL's) criterion.
            assert chosen.iou(object_box) > 0.5, (name, seed, chosen, object_box)
            box = search.box(rgb, *camera)
            assert box == chosen.grown(search.margin_px, SIZE, SIZE)
            assert segmentation.box(rgb, *camera) == object_box.grown(2, SIZE, SIZE)
            # OpenCV shuffles its proposals on every call; the policy's grasps depend on its rng alone.
            draws = [search.propose(rgb, *camera, np.random.default_rng(7)) for _ in range(3)]
            assert all(np.array_equal(d.action, draws[0].action) for d in draws)
            assert box.contains(draws[0].pixel[None]).all()
    finally:
        env.close()


def test_without_opencv_contrib_selective_search_names_the_extra(monkeypatch):
    monkeypatch.delattr(grasp_env.collection.policies.cv2, "ximgproc")
    with pytest.raises(ImportError, match="selective_search extra"):
        QuasiRandomPolicy(box_method="selective_search")
    with pytest.raises(ImportError, match="opencv-contrib-python-headless"):
        selective_search_boxes(np.zeros((8, 8, 3), np.uint8))
    assert QuasiRandomPolicy().box_method == "segmentation"  # the default needs no contrib


# ---------------------------------------------------------------------------------------------------- baseline


@pytest.mark.parametrize("angle", [0.0, 0.4, np.pi / 2, 2.5, -1.0])
def test_principal_axis_grasps_the_centroid_across_the_long_axis(angle):
    scene = rotated_bar_scene(angle)
    policy = PrincipalAxisPolicy()
    info = scene["info"]
    proposal = policy.propose(scene["observation"][..., :3], info["depth"], info["intrinsics"], info["extrinsics"])
    assert np.allclose(proposal.pixel, [30.5, 33.5], atol=0.5)
    # The jaws close along the minor axis: perpendicular to the bar, modulo pi (a jaw pair is symmetric).
    difference = np.mod(proposal.theta - (angle + np.pi / 2) + np.pi / 2, np.pi) - np.pi / 2
    assert abs(difference) < np.deg2rad(3)
    assert np.array_equal(policy(scene["observation"], info, np.random.default_rng(0)), proposal.action)


def test_principal_axis_lifts_the_bar_and_the_rotated_grasp_does_not():
    env = GraspTupleEnv(objects="bar", robot="gripper", image_size=SIZE)
    policy = PrincipalAxisPolicy()
    try:
        for seed in range(3):
            observation, info = env.reset(seed=seed)
            action = policy(observation, info, np.random.default_rng(0))
            assert env.step(action)[4]["is_success"], f"seed {seed}"
            observation, info = env.reset(options={"scene": info["scene"]})
            turned = action.copy()
            turned[2] = (turned[2] + 1.5) % 2 - 1  # theta + pi/2: the jaws along the bar, longer than the opening
            assert not env.step(turned)[4]["is_success"], f"seed {seed}"
    finally:
        env.close()


# ---------------------------------------------------------------------------------------------------- several objects


def test_objects_are_the_components_and_a_height_jump_splits_two_that_touch():
    scene = table_scene(
        [
            (slice(10, 30), slice(10, 20), 0.02),  # a low block ...
            (slice(10, 30), slice(20, 30), 0.06),  # ... against a tall one: one component
            (slice(45, 55), slice(40, 56), 0.03),  # apart: its own component
            (slice(60, 61), slice(2, 3), 0.02),
        ]
    )  # a one-pixel speck (< 0.1% of the image)
    info = scene["info"]
    found, _ = object_components(None, info["depth"], info["intrinsics"], info["extrinsics"])
    assert [int(mask.sum()) for mask in found] == [400, 160]
    split, _ = object_components(None, info["depth"], info["intrinsics"], info["extrinsics"], split_jump=0.01)
    assert len(split) == 3 and not (split[0] & split[1]).any()  # the two blocks, each less its jump column
    assert sorted(int(mask.sum()) for mask in split) == [160, 180, 180]
    highest = PrincipalAxisPolicy(order="highest", split_jump=0.01)
    proposals = highest.propose_all(None, info["depth"], info["intrinsics"], info["extrinsics"])
    assert proposals[0].pixel.tolist() == [25.5, 20.0]  # the tall block's centre, less its seam column
    with pytest.raises(ValueError, match="split_jump"):
        PrincipalAxisPolicy(split_jump=0.0)


def test_near_grasps_are_close_and_turned_by_less_than_the_angle_the_jaws_symmetric():
    others = np.array([[10.0, 10.0]])
    pixels = np.array([[11.0, 10.0], [11.0, 10.0], [11.0, 10.0], [14.0, 10.0]])
    # the same pixel turned by 20, 45 and 170 degrees (170: 10 degrees for two symmetric jaws), then 4 px away
    thetas = np.radians([20.0, 45.0, 170.0, 0.0])
    near = grasp_env.conventions.near_grasps(pixels, thetas, others, np.array([0.0]), 3.0, np.radians(30.0))
    assert near.tolist() == [True, False, True, False]
    assert grasp_env.conventions.near_grasps(pixels, thetas, others, np.array([0.0]), 3.0).tolist() == [
        True,
        True,
        True,
        False,
    ]  # distance alone
    assert not grasp_env.conventions.near_grasps(pixels, thetas, np.zeros((0, 2)), np.zeros(0), 3.0).any()


def test_avoiding_failed_grasps_takes_the_next_objects_grasp_and_declines_when_each_failed():
    scene = table_scene(
        [(slice(8, 20), slice(8, 30), 0.06), (slice(30, 40), slice(10, 20), 0.04), (slice(44, 56), slice(36, 60), 0.02)]
    )
    observation, info = scene["observation"], scene["info"]
    off = PrincipalAxisPolicy(order="highest")
    on = PrincipalAxisPolicy(order="highest", avoid_failed=FailedGraspAvoidance.in_degrees(3.0, 30.0))
    proposals = off.propose_all(None, info["depth"], info["intrinsics"], info["extrinsics"])
    assert len(proposals) == 3
    rng = np.random.default_rng(0)
    first, second = proposals[0].action, proposals[1].action
    assert np.array_equal(on(observation, info, rng), first)  # no failure (GraspTuple-v0's info has no list)
    assert np.array_equal(on(observation, {**info, "failed_grasps": []}, rng), first)
    failed = {**info, "failed_grasps": [first]}
    assert np.array_equal(off(observation, failed, rng), first)  # off: the failure is tried again
    assert np.array_equal(on(observation, failed, rng), second)
    pixel, theta = proposals[0].pixel, proposals[0].theta
    moved = pixel_to_action(pixel + [2.0, 0.0], theta + np.radians(20.0), SIZE, SIZE)  # a near copy
    assert np.array_equal(on(observation, {**info, "failed_grasps": [moved]}, rng), second)
    for other in (
        pixel_to_action(pixel, theta + np.radians(45.0), SIZE, SIZE),  # the jaws turned: another grasp
        pixel_to_action(pixel + [0.0, 4.0], theta, SIZE, SIZE),
    ):  # 4 px away
        assert np.array_equal(on(observation, {**info, "failed_grasps": [other]}, rng), first)
    with pytest.raises(NoGraspError, match="each of the 3 candidate grasps is near one of the 3"):
        on(observation, {**info, "failed_grasps": [p.action for p in proposals]}, rng)
    assert on.describe()["avoid_failed"] == {"min_distance_px": 3.0, "min_angle": np.radians(30.0)}
    assert off.describe()["avoid_failed"] is None


def test_failed_grasp_avoidance_refuses_bad_settings_and_lists():
    with pytest.raises(ValueError, match="min_distance_px: expected a distance in pixels > 0, got 0"):
        FailedGraspAvoidance(0.0)
    with pytest.raises(ValueError, match="min_angle_deg: expected degrees in \\(0, 90\\], got 120"):
        FailedGraspAvoidance.in_degrees(3.0, 120)
    with pytest.raises(ValueError, match="min_angle: expected radians"):
        FailedGraspAvoidance(3.0, 2.0)
    with pytest.raises(TypeError, match="avoid_failed: expected a FailedGraspAvoidance"):
        PrincipalAxisPolicy(avoid_failed=(3.0, 30.0))
    with pytest.raises(ValueError, match="expected \\[x, y, theta\\] actions, got shape \\(1, 2\\)"):
        failed_grasps({"failed_grasps": [[0.1, 0.2]]})
    assert failed_grasps({}).shape == (0, 3)
