"""Feature pictures (learners.experiment.pictures): the activation statistics on a constructed map, the feature map's
scaling, and the pictures of a stored scene rendered clean and noisy."""

from __future__ import annotations

import numpy as np
import pytest

from learners.experiment import pictures


def test_peak_statistics_on_a_constructed_activation():
    activation = np.zeros((8, 8))
    mask = np.zeros((8, 8), np.uint8)
    mask[2:6, 2:6] = 1
    activation[mask > 0] = 0.5
    activation[3, 4] = 1.0  # the peak, under the one successful trial
    pixels = np.array([[4.5, 3.5], [2.2, 2.7], [7.5, 7.5]])
    success = np.array([True, False, False])
    stats = pictures.peak_statistics(activation, mask, pixels, success)
    on_object = (15 * 0.5 + 1.0) / 16
    assert stats.mean_on_object == pytest.approx(on_object)
    assert stats.mean_at_successes == pytest.approx(1.0)
    assert stats.mean_at_failures == pytest.approx((0.5 + 0.0) / 2)
    assert stats.success_to_object_ratio == pytest.approx(1.0 / on_object)
    assert stats.peak_on_object and stats.peak_to_nearest_success_px == pytest.approx(0.0)


def test_feature_map_is_scaled_to_the_image():
    import torch

    from learners.model.network import GraspNet, GraspNetConfig

    torch.manual_seed(0)
    backbone = GraspNet(GraspNetConfig(image_size=(32, 32), channels=(8, 8), grid_size=4)).backbone
    rng = np.random.default_rng(0)
    rgb = rng.integers(0, 256, (32, 32, 3), dtype=np.uint8)
    depth = rng.uniform(0.5, 0.6, (32, 32)).astype(np.float32)
    activation = pictures.feature_map(backbone, rgb, depth, 0.05)
    assert activation.shape == (32, 32)
    assert activation.min() == pytest.approx(0.0) and activation.max() == pytest.approx(1.0)
    assert backbone.training, "the backbone's mode is restored"


def test_pictures_of_a_stored_scene_clean_and_noisy(tmp_path):
    import torch

    from grasp_env.collection.collector import CollectionSpec, collect
    from grasp_env.store import GraspDataset
    from learners.model.network import GraspNet, GraspNetConfig

    store = collect(
        tmp_path / "box.h5",
        ["box"],
        CollectionSpec(trials_per_object=6, trials_per_scene=2, image_size=32, workers=0),
        progress=False,
    ).path
    torch.manual_seed(0)
    backbone = GraspNet(GraspNetConfig(image_size=(32, 32), channels=(8, 8), grid_size=4)).backbone
    out = pictures.compute_pictures(
        store,
        ["box"],
        {"random": backbone},
        {"robot": "gripper", "image_size": 32},
        depth_noise=0.01,
        noise_seed=3,
        depth_scale=0.05,
        out_file=tmp_path / "f.npz",
    )
    assert out.file == "f.npz" and out.sources == ("random",)
    assert [p.key for p in out.panels] == ["box_clean", "box_noisy"]
    with GraspDataset(store) as dataset:
        trials = dataset.trials()
        successes = [int(trials.success[trials.scene_index == r].sum()) for r in dataset.scenes_of_object("box")]
        chosen = out.panels[0].scene_row
        assert successes[chosen] == max(successes) == out.panels[0].successes
        record = dataset.scene(chosen)
    with np.load(tmp_path / "f.npz") as arrays:
        assert np.array_equal(arrays["box_clean_depth"], record.depth)
        noise = arrays["box_noisy_depth"] - arrays["box_clean_depth"]
        assert np.std(noise) == pytest.approx(0.01, rel=0.25)
        assert arrays["box_noisy_random"].shape == (32, 32) and arrays["box_clean_pixels"].shape == (2, 2)
    with pytest.raises(ValueError, match="'cup' has no scenes"):
        pictures.compute_pictures(
            store,
            ["cup"],
            {"random": backbone},
            {"robot": "gripper", "image_size": 32},
            depth_noise=0.01,
            noise_seed=3,
            depth_scale=0.05,
            out_file=tmp_path / "g.npz",
        )
