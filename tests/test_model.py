"""GraspNet: preprocessing, grid geometry, decoding to proposals and env actions, checkpoints."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import torch

from grasp_env.conventions import canonical_theta, wrap_angle
from learners.model.checkpoint import load_backbone, load_checkpoint, load_model, save_checkpoint
from learners.model.network import (
    GraspNet,
    GraspNetConfig,
    GraspProposal,
    angle_bin_of,
    decode_grid,
    pixel_to_cell,
    prediction_to_proposals,
    preprocess_rgbd,
    proposals_to_actions,
)

SMALL = GraspNetConfig(image_size=(32, 32), grid_size=4, channels=(8, 16, 16), fcc_hidden=(32,))


def random_images(n: int, config: GraspNetConfig = SMALL, seed: int = 0) -> torch.Tensor:
    return torch.randn(n, 4, *config.image_size, generator=torch.Generator().manual_seed(seed))


def test_preprocess_normalises_colour_and_depth_to_height_above_table():
    rgb = np.zeros((6, 8, 3), dtype=np.uint8)
    rgb[0, 0] = (255, 0, 128)
    depth = np.full((6, 8), 0.6, dtype=np.float32)
    depth[1, 2] = 0.55  # 5 cm above the table
    depth[2, 3] = 0.62  # 2 cm below it
    x = preprocess_rgbd(rgb, depth, depth_scale=0.05)
    assert x.shape == (1, 4, 6, 8) and x.dtype == torch.float32
    np.testing.assert_allclose(
        x[0, :3, 0, 0].numpy(), [(1 - 0.5) / 0.25, (0 - 0.5) / 0.25, (128 / 255 - 0.5) / 0.25], atol=1e-6
    )
    assert x[0, 3, 0, 0] == 0.0
    assert x[0, 3, 1, 2].item() == pytest.approx(1.0, rel=1e-5)
    assert x[0, 3, 2, 3].item() == pytest.approx(-0.4, rel=1e-4)


def test_preprocess_of_a_batch_equals_preprocess_of_each_image():
    rng = np.random.default_rng(0)
    rgb = rng.integers(0, 256, size=(3, 8, 8, 3), dtype=np.uint8)
    depth = rng.uniform(0.5, 0.7, size=(3, 8, 8)).astype(np.float32)
    batch = preprocess_rgbd(rgb, depth)
    for i in range(3):
        torch.testing.assert_close(batch[i : i + 1], preprocess_rgbd(rgb[i], depth[i]), rtol=0, atol=0)


@pytest.mark.parametrize(
    "rgb, depth, error",
    [
        (np.zeros((4, 4, 3), np.float32), np.zeros((4, 4), np.float32), TypeError),
        (np.zeros((4, 4, 3), np.uint8), np.zeros((4, 4), np.uint16), TypeError),
        (np.zeros((4, 4, 3), np.uint8), np.zeros((4, 5), np.float32), ValueError),
        (np.zeros((4, 4, 4), np.uint8), np.zeros((4, 4), np.float32), ValueError),
        (np.zeros((4, 4, 3), np.uint8), np.full((4, 4), np.inf, np.float32), ValueError),
    ],
)
def test_preprocess_rejects_bad_input(rgb, depth, error):
    with pytest.raises(error):
        preprocess_rgbd(rgb, depth)


def test_pixel_to_cell_follows_the_grid_convention():
    pixels = np.array([[0.0, 0.0], [7.99, 8.0], [31.5, 12.25], [32.0, 32.0]])
    row, col, rel = pixel_to_cell(pixels, (32, 32), 4)
    assert row.tolist() == [0, 1, 1, 3]
    assert col.tolist() == [0, 0, 3, 3]
    np.testing.assert_allclose(rel, [[0, 0], [7.99 / 8, 0], [31.5 / 8 - 3, 12.25 / 8 - 1], [1, 1]])
    # non-square image: u along the width, v along the height
    row, col, rel = pixel_to_cell(np.array([[30.0, 5.0]]), (10, 40), 2)
    assert (row[0], col[0]) == (1, 1)
    np.testing.assert_allclose(rel, [[0.5, 0.0]])
    with pytest.raises(ValueError, match="outside"):
        pixel_to_cell(np.array([[-0.1, 3.0]]), (32, 32), 4)
    with pytest.raises(ValueError, match="outside"):
        pixel_to_cell(np.array([[3.0, 32.5]]), (32, 32), 4)


def test_angle_helpers():
    angles = np.array([-math.pi, -3.0, 0.5, math.pi, 4.0, 7.0])
    wrapped = wrap_angle(angles)
    assert ((wrapped > -math.pi) & (wrapped <= math.pi)).all()
    np.testing.assert_allclose(np.cos(wrapped), np.cos(angles), atol=1e-12)
    canon = canonical_theta(angles)
    assert ((canon > -math.pi / 2) & (canon <= math.pi / 2)).all()
    np.testing.assert_allclose(np.cos(2 * canon), np.cos(2 * angles), atol=1e-12)
    torch.testing.assert_close(canonical_theta(torch.tensor(angles)), torch.tensor(canon))


def test_forward_shapes_ranges_and_features():
    for encoding, k in (("cos_sin", 5), ("direct", 4)):
        config = GraspNetConfig(
            image_size=(32, 48), grid_size=3, channels=(8, 16), fcc_hidden=(16, 16), theta_encoding=encoding
        )
        model = GraspNet(config)
        x = torch.randn(2, 4, 32, 48)
        grid = model(x)
        assert grid.shape == (2, 3, 3, k)
        assert ((grid[..., :2] >= 0) & (grid[..., :2] <= 1)).all()
        assert ((grid[..., -1] >= 0) & (grid[..., -1] <= 1)).all()
        features = model.features(x)
        assert tuple(features.shape[1:]) == model.backbone.output_shape == (16, 8, 12)
        torch.testing.assert_close(model.head_forward(features), grid)
    with pytest.raises(ValueError, match="shape"):
        model(torch.randn(2, 3, 32, 48))


def test_config_validation_and_round_trip():
    assert GraspNetConfig.from_dict(SMALL.to_dict()) == SMALL
    with pytest.raises(ValueError, match="theta_encoding"):
        GraspNetConfig(theta_encoding="angle")
    with pytest.raises(ValueError, match="too small"):
        GraspNetConfig(image_size=(8, 8), channels=(8, 8, 8, 8))
    with pytest.raises(ValueError, match=r"unknown keys \[.grid.\] in model"):
        GraspNetConfig.from_dict({"grid": 7})


def test_decode_grid_maps_cells_to_pixels_and_angles():
    config = GraspNetConfig(image_size=(32, 64), grid_size=2, channels=(8,), fcc_hidden=())
    grid = torch.zeros(1, 2, 2, 5)
    grid[0, 1, 0] = torch.tensor([0.25, 0.5, math.cos(2 * 2.0), math.sin(2 * 2.0), 0.9])
    prediction = decode_grid(grid, config)
    assert prediction.u[0, 1, 0].item() == pytest.approx(0.25 * 32)  # col 0, cells are 32 px wide
    assert prediction.v[0, 1, 0].item() == pytest.approx((1 + 0.5) * 16)  # row 1, cells are 16 px tall
    assert prediction.theta[0, 1, 0].item() == pytest.approx(2.0 - math.pi, abs=1e-6)  # same grasp, in (-pi/2, pi/2]
    direct = GraspNetConfig(image_size=(32, 64), grid_size=2, channels=(8,), fcc_hidden=(), theta_encoding="direct")
    grid = torch.zeros(1, 2, 2, 4)
    grid[0, 0, 1, 2] = 4.0
    assert decode_grid(grid, direct).theta[0, 0, 1].item() == pytest.approx(4.0 - 2 * math.pi, abs=1e-6)


def test_proposals_are_sorted_by_confidence_and_become_env_actions():
    model = GraspNet(SMALL)
    x = random_images(2)
    proposals = model.propose(x)
    assert [len(p) for p in proposals] == [16, 16]
    grid = model.eval()(x)
    for i, props in enumerate(proposals):
        confidences = [p.confidence for p in props]
        assert confidences == sorted(confidences, reverse=True)
        assert {(p.row, p.col) for p in props} == {(r, c) for r in range(4) for c in range(4)}
        best = props[0]
        assert best.confidence == pytest.approx(grid[i, ..., -1].max().item())
    top = model.propose(x, top_k=3)
    assert [p.confidence for p in top[0]] == [p.confidence for p in proposals[0][:3]]

    actions = proposals_to_actions(proposals[0], SMALL.image_size)
    assert actions.shape == (16, 3) and actions.dtype == np.float32
    for action, p in zip(actions, proposals[0]):
        # the env's convention: u = (ax + 1) / 2 * W, v = (ay + 1) / 2 * H, theta = pi * at
        assert (action[0] + 1) / 2 * 32 == pytest.approx(p.u, abs=1e-4)
        assert (action[1] + 1) / 2 * 32 == pytest.approx(p.v, abs=1e-4)
        assert action[2] * math.pi == pytest.approx(p.theta, abs=1e-5)
    with pytest.raises(ValueError, match="outside the image"):
        proposals_to_actions([GraspProposal(u=40.0, v=1.0, theta=0.0, confidence=1.0, row=0, col=0)], (32, 32))


def test_propose_restores_training_mode_and_accepts_rgbd():
    model = GraspNet(SMALL).train()
    rgb = np.random.default_rng(0).integers(0, 256, size=(32, 32, 3), dtype=np.uint8)
    depth = np.full((32, 32), 0.6, dtype=np.float32)
    proposals = model.propose_rgbd(rgb, depth, top_k=4)
    assert model.training and len(proposals) == 1 and len(proposals[0]) == 4
    expected = model.propose(preprocess_rgbd(rgb, depth, SMALL.depth_scale), top_k=4)
    assert proposals == expected


def test_checkpoint_round_trip_gives_bit_identical_predictions(tmp_path):
    torch.manual_seed(0)
    model = GraspNet(SMALL)
    model.train()
    model(random_images(8, seed=1))  # move the BatchNorm running statistics away from their init
    model.eval()
    x = random_images(3, seed=2)
    path = save_checkpoint(
        tmp_path / "model.pt", model, history=[{"task": "a", "mode": "baseline"}], train_config={"lr": 1e-3}
    )
    state = load_checkpoint(path)  # weights_only: plain dicts only
    assert [record.to_dict() for record in state.history] == [{"task": "a", "mode": "baseline"}]
    assert state.train_config == {"lr": 1e-3} and state.ewc is None
    loaded = load_model(path).eval()
    assert loaded.config == SMALL
    assert torch.equal(loaded(x), model(x))
    backbone = load_backbone(path).eval()
    assert torch.equal(backbone(x), model.features(x))


def test_loading_into_a_mismatched_architecture_names_the_keys(tmp_path):
    path = save_checkpoint(tmp_path / "model.pt", GraspNet(SMALL))
    state = load_checkpoint(path)
    other = GraspNet(GraspNetConfig(image_size=(32, 32), grid_size=4, channels=(8, 16, 24), fcc_hidden=(32,)))
    from learners.model.checkpoint import load_weights

    with pytest.raises(
        ValueError,
        match=r"shape mismatches \[backbone\.6\.weight: checkpoint \(16, 16, 3, 3\) vs model \(24, 16, 3, 3\)",
    ):
        load_weights(other, state.model_state)
    deeper = GraspNet(GraspNetConfig(image_size=(32, 32), grid_size=4, channels=(8, 16, 16), fcc_hidden=(32, 32)))
    with pytest.raises(
        ValueError,
        match=r"missing keys \['head\.5\.bias', 'head\.5\.weight'\], "
        r"shape mismatches \[head\.3\.weight: checkpoint \(80, 32\) vs model \(32, 32\)",
    ):
        load_weights(deeper, state.model_state)
    with pytest.raises(ValueError, match="not a GraspNet checkpoint"):
        torch.save({"weights": 1}, tmp_path / "other.pt")
        load_checkpoint(tmp_path / "other.pt")


def test_a_file_that_is_not_a_checkpoint_is_named_so_and_never_loaded_unsafely(tmp_path):
    from store_helpers import STORE_ATTRS

    from grasp_env.store import write_dataset
    from grasp_env.testing import random_store_data
    from learners.model.checkpoint import CHECKPOINT_VERSION, CheckpointError

    (tmp_path / "notes.txt").write_text("not a checkpoint\n")
    (tmp_path / "empty.pt").write_bytes(b"")
    torch.save(torch.nn.Linear(2, 2), tmp_path / "module.pt")  # a whole pickled module: loading it runs code
    write_dataset(tmp_path / "store.h5", *random_store_data(1), STORE_ATTRS)
    import zipfile

    with zipfile.ZipFile(tmp_path / "model.zip", "w") as archive:  # what an SB3 agent saves
        archive.writestr("policy.pth", b"x")
    torch.save({"weights": 1}, tmp_path / "state_dict.pt")
    path = save_checkpoint(tmp_path / "model.pt", GraspNet(SMALL))
    state = load_checkpoint(path).to_dict()
    torch.save({**state, "version": CHECKPOINT_VERSION + 1}, tmp_path / "newer.pt")
    torch.save({k: v for k, v in state.items() if k != "model_state"}, tmp_path / "truncated.pt")
    torch.save({**state, "model_config": {**state["model_config"], "kernel": 5}}, tmp_path / "other_config.pt")
    expected = {
        "notes.txt": "it is a text file, not a torch file",
        "empty.pt": "the file is empty, not a torch file",
        "module.pt": "it holds more than tensors and plain values (a whole pickled module?)",
        "store.h5": "it is an HDF5 file (a grasp store?",
        "model.zip": "it is a zip archive (an SB3 agent's model.zip?), not a torch file",
        "state_dict.pt": "it is a torch file holding a dict of keys ['weights']",
        "newer.pt": f"is a GraspNet checkpoint of version {CHECKPOINT_VERSION + 1}; this code reads version "
        f"{CHECKPOINT_VERSION}",
        "truncated.pt": "is a truncated GraspNet checkpoint: it lacks ['model_state']",
        "other_config.pt": "its model config does not fit this version's GraspNetConfig (unknown keys ['kernel']",
    }
    for name, phrase in expected.items():
        with pytest.raises(CheckpointError) as caught:
            load_checkpoint(tmp_path / name)
        message = str(caught.value)
        assert phrase in message, (name, message)
        assert "weights_only=False" not in message and "trust" not in message, message  # torch's unsafe advice
        if name not in ("newer.pt", "truncated.pt", "other_config.pt"):
            assert f"{tmp_path / name} is not a GraspNet checkpoint (format 'grasp-features/graspnet'" in message
    with pytest.raises(FileNotFoundError, match="no checkpoint at"):
        load_checkpoint(tmp_path / "missing.pt")


BINNED = GraspNetConfig(
    image_size=(32, 32), grid_size=8, channels=(8, 16), head="conv", conv_width=8, conv_dilations=(1, 2), angle_bins=4
)


def test_angle_bins_hold_both_ends_of_a_grasp_and_propose_their_centres():
    centres = BINNED.bin_centres()
    np.testing.assert_allclose(centres, [-3 * math.pi / 8, -math.pi / 8, math.pi / 8, 3 * math.pi / 8])
    assert angle_bin_of(centres, 4).tolist() == [0, 1, 2, 3]
    angles = np.random.default_rng(0).uniform(-10, 10, 200)
    np.testing.assert_array_equal(angle_bin_of(angles, 4), angle_bin_of(angles + math.pi, 4))
    assert (np.abs(canonical_theta(angles - centres[angle_bin_of(angles, 4)])) <= math.pi / 8 + 1e-9).all()


def test_binned_conv_head_scores_every_cell_and_bin_with_shared_weights():
    torch.manual_seed(0)
    model = GraspNet(BINNED).eval()
    x = torch.zeros(1, 4, 32, 32)
    x[0, :, 10:16, 12:18] = torch.randn(4, 6, 6)
    grid = model(x)
    assert grid.shape == (1, 8, 8, 6) and ((grid >= 0) & (grid <= 1)).all()
    # shifting the image by one cell (4 px: two stride-2 blocks) shifts the output by one cell
    shifted = model(torch.roll(x, shifts=(4, 4), dims=(2, 3)))
    torch.testing.assert_close(shifted[0, 3:7, 3:7], grid[0, 2:6, 2:6], atol=1e-5, rtol=1e-5)
    prediction = decode_grid(grid, BINNED)
    assert prediction.confidence.shape == (1, 8, 8, 4)
    torch.testing.assert_close(prediction.theta[0, 5, 2], torch.tensor(BINNED.bin_centres(), dtype=torch.float32))
    proposals = prediction_to_proposals(prediction)[0]
    assert len(proposals) == 8 * 8 * 4
    best = proposals[0]
    assert best.confidence == pytest.approx(grid[0, best.row, best.col, 2 + best.angle_bin].item())
    assert best.theta == pytest.approx(BINNED.bin_centres()[best.angle_bin])
    with pytest.raises(ValueError, match="grid_size 4 must equal the feature map"):
        GraspNetConfig(image_size=(32, 32), grid_size=4, channels=(8, 16), head="conv")
    with pytest.raises(ValueError, match="angle_bins"):
        GraspNetConfig(angle_bins=3)


@pytest.mark.parametrize("config", [SMALL, BINNED])
def test_symmetrised_prediction_turns_and_mirrors_with_the_image(config):
    """The test-time average over the 8 symmetries is exactly equivariant, whatever the network."""
    torch.manual_seed(1)
    model = GraspNet(config).eval()
    x = random_images(2, config)
    base = model.predict(x, symmetries=True)
    n, bins = config.image_size[0], config.angle_bins
    # a quarter turn of the image: cells turn, (u, v) -> (v, N - u), theta -> theta - pi/2
    turned = model.predict(torch.rot90(x, 1, dims=(-2, -1)), symmetries=True)
    expect = [torch.rot90(t, 1, dims=(1, 2)) for t in (base.u, base.v, base.theta, base.confidence)]
    torch.testing.assert_close(turned.u, expect[1], atol=1e-4, rtol=0)
    torch.testing.assert_close(turned.v, n - expect[0], atol=1e-4, rtol=0)
    if bins:
        torch.testing.assert_close(
            turned.confidence, expect[3][..., (torch.arange(bins) + bins // 2) % bins], atol=1e-6, rtol=0
        )
    else:
        torch.testing.assert_close(turned.confidence, expect[3], atol=1e-6, rtol=0)
        torch.testing.assert_close(
            torch.cos(2 * turned.theta), torch.cos(2 * (expect[2] - math.pi / 2)), atol=1e-4, rtol=0
        )
    # a mirror image: cells mirror, u -> N - u, theta -> pi - theta
    mirrored = model.predict(torch.flip(x, dims=(-1,)), symmetries=True)
    flip = [torch.flip(t, dims=(2,)) for t in (base.u, base.v, base.theta, base.confidence)]
    torch.testing.assert_close(mirrored.u, n - flip[0], atol=1e-4, rtol=0)
    expected_c = flip[3][..., torch.arange(bins - 1, -1, -1)] if bins else flip[3]
    torch.testing.assert_close(mirrored.confidence, expected_c, atol=1e-6, rtol=0)
    # and it is not the plain prediction
    assert not torch.allclose(model.predict(x).confidence, base.confidence)


def test_spread_out_proposals_keep_their_distance_in_confidence_order():
    model = GraspNet(BINNED)
    prediction = model.predict(random_images(1, BINNED))
    plain = prediction_to_proposals(prediction)[0]
    spread = prediction_to_proposals(prediction, top_k=6, min_distance_px=9.0)[0]
    assert len(spread) == 6 and spread[0] == plain[0]
    assert [p.confidence for p in spread] == sorted((p.confidence for p in spread), reverse=True)
    for i, a in enumerate(spread):
        for b in spread[:i]:
            assert math.hypot(a.u - b.u, a.v - b.v) >= 9.0
    # each one is the best candidate far enough from those before it
    for i, p in enumerate(spread):
        allowed = [q for q in plain if all(math.hypot(q.u - s.u, q.v - s.v) >= 9.0 for s in spread[:i])]
        assert p == allowed[0]
    assert prediction_to_proposals(prediction, top_k=5, min_distance_px=0.0)[0] == plain[:5]


def test_angle_harmonics_give_each_cell_a_smooth_confidence_over_the_bins():
    config = GraspNetConfig(
        image_size=(32, 32),
        grid_size=8,
        channels=(8, 16),
        head="conv",
        conv_width=8,
        conv_dilations=(1,),
        angle_bins=16,
        angle_harmonics=1,
    )
    torch.manual_seed(2)
    model = GraspNet(config).eval()
    x = random_images(1, config)
    grid = model(x)
    assert grid.shape == (1, 8, 8, 18)
    # the logits over the bins are a + b cos 2 theta + c sin 2 theta, from the head's 3 coefficients
    raw = model.head(model.features(x)).view(1, 8, 8, 5)
    theta = torch.as_tensor(config.bin_centres(), dtype=torch.float32)
    logits = raw[..., 2:3] + raw[..., 3:4] * torch.cos(2 * theta) + raw[..., 4:5] * torch.sin(2 * theta)
    torch.testing.assert_close(grid[..., 2:], torch.sigmoid(logits), atol=1e-5, rtol=1e-5)
    assert len(model.state_dict()) == len(GraspNet(dataclasses.replace(config, angle_harmonics=0)).state_dict())
    with pytest.raises(ValueError, match="angle_harmonics"):
        GraspNetConfig(angle_harmonics=2)


def test_distinct_proposals_may_share_a_place_when_they_turn_the_jaws_enough():
    model = GraspNet(BINNED)
    prediction = model.predict(random_images(1, BINNED, seed=3))
    plain = prediction_to_proposals(prediction)[0]
    angle = math.pi / 3
    distinct = prediction_to_proposals(prediction, min_distance_px=9.0, min_angle=angle)[0]
    for i, a in enumerate(distinct):
        for b in distinct[:i]:
            assert math.hypot(a.u - b.u, a.v - b.v) >= 9.0 or abs(canonical_theta(a.theta - b.theta)) >= angle - 1e-6
    # with 4 bins pi/4 apart, a turn of pi/3 or more leaves at most the bin at right angles in the same cell
    for cell in {(p.row, p.col) for p in distinct}:
        same = [p for p in distinct if (p.row, p.col) == cell]
        assert len(same) <= 2
        if len(same) == 2:
            assert abs(canonical_theta(same[0].theta - same[1].theta)) == pytest.approx(math.pi / 2, abs=1e-5)
    places_only = prediction_to_proposals(prediction, min_distance_px=9.0)[0]
    assert len(distinct) > len(places_only) and distinct[0] == places_only[0] == plain[0]
    with pytest.raises(ValueError, match="min_angle"):
        prediction_to_proposals(prediction, min_distance_px=1.0, min_angle=0.0)
