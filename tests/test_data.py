"""The torch data pipeline over the store: items, lazy cached reads, scene split, augmentation."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from grasp_env.store import GraspDataset
from learners.model.data import (
    GraspSceneDataset,
    StoreScene,
    augmentation_name,
    collate_scenes,
    load_task_data,
    make_loader,
    mirror,
    rotate90,
    rotate_about_centre,
    scenes_in_store,
    split_by_scene,
)
from learners.model.loss import build_targets
from learners.model.network import GraspNetConfig, preprocess_rgbd
from learners.synthetic import SyntheticObject, synthetic_scene, trial_success, write_synthetic_dataset

CONFIG = GraspNetConfig(image_size=(32, 32), grid_size=4, channels=(8, 16, 16), fcc_hidden=(16,))
BAR = SyntheticObject("bar", (220, 60, 60))
BLOCK = SyntheticObject("block", (60, 60, 220), length=0.3, width=0.3, grasp_axis="any")


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    path = tmp_path_factory.mktemp("data") / "two_objects.h5"
    return write_synthetic_dataset(path, [BAR, BLOCK], num_scenes=10, image_size=32, trials_per_scene=6, seed=3)


def test_items_are_the_preprocessed_image_and_the_targets_of_all_its_trials(store):
    scenes = scenes_in_store([store])
    data = GraspSceneDataset(scenes, CONFIG)
    assert len(data) == 20 and data.object_names == ["bar", "block"]
    with GraspDataset(store) as reader:
        for i in (0, 13):
            record, trials = reader.scene(i), reader.trials_for_scene(i)
            image, targets = data[i]
            torch.testing.assert_close(image, preprocess_rgbd(record.rgb, record.depth)[0], rtol=0, atol=0)
            expected = build_targets(trials.pixel, trials.theta, trials.success, (32, 32), 4)
            for got, want in zip(targets, expected):
                torch.testing.assert_close(got, want, rtol=0, atol=0)
            assert targets.n_success.sum() + targets.n_failure.sum() == len(trials) == 6
    images, batch = collate_scenes([data[0], data[1], data[2]])
    assert images.shape == (3, 4, 32, 32) and batch.confidence.shape == (3, 4, 4) and batch.xy.shape == (3, 4, 4, 2)


def test_reads_are_lazy_and_cached(store, monkeypatch):
    reads = []
    original = GraspDataset.scene
    monkeypatch.setattr(GraspDataset, "scene", lambda self, i: reads.append(i) or original(self, i))
    data = GraspSceneDataset(scenes_in_store([store]), CONFIG)
    assert reads == []  # nothing is read before it is needed
    loader = make_loader(data, batch_size=4, shuffle=True, seed=0)
    for _ in range(3):
        for _ in loader:
            pass
    assert sorted(reads) == list(range(20))  # each scene decoded exactly once over three epochs


def test_split_is_by_scene_per_object_and_repeatable(store):
    scenes = scenes_in_store([store])
    train, val = split_by_scene(scenes, val_fraction=0.2, seed=1)
    assert len(train) == 16 and len(val) == 4
    assert {(s.path, s.index) for s in train}.isdisjoint({(s.path, s.index) for s in val})
    assert sorted(s.object_name for s in val) == ["bar", "bar", "block", "block"]
    again = split_by_scene(scenes, val_fraction=0.2, seed=1)
    assert again == (train, val)
    assert split_by_scene(scenes, val_fraction=0.2, seed=2) != (train, val)
    # all trials of a validation scene stay out of training: items are whole scenes
    train_data, val_data = load_task_data([store], CONFIG, val_fraction=0.2, seed=1)
    assert train_data.num_trials() + val_data.num_trials() == 120
    with pytest.raises(ValueError, match="val_fraction"):
        split_by_scene(scenes, val_fraction=1.0, seed=0)


def test_object_selection(store):
    only = scenes_in_store([store], objects=["block"])
    assert len(only) == 10 and all(isinstance(s, StoreScene) and s.object_name == "block" for s in only)
    with pytest.raises(ValueError, match=r"objects \['cup'\] are not in the data; the files hold \['bar', 'block'\]"):
        scenes_in_store([store], objects=["block", "cup"])


def test_objects_are_selected_by_path_or_set_through_their_keys(tmp_path):
    from grasp_env.objects import object_key
    from grasp_env.sim.world import asset_path

    block = str(asset_path("example_block.obj"))
    stored = SyntheticObject(object_key(block), (60, 60, 220))  # the collector stores the key
    path = write_synthetic_dataset(
        tmp_path / "keys.h5", [stored, BAR], num_scenes=4, image_size=32, trials_per_scene=2, seed=0
    )
    assert {s.object_name for s in scenes_in_store([path], objects=[block])} == {stored.name}
    assert {s.object_name for s in scenes_in_store([path], objects=[stored.name, "bar"])} == {stored.name, "bar"}
    with pytest.raises(ValueError, match=r"objects \['box', 'cylinder', .*\] are not in the data"):
        scenes_in_store([path], objects=["simple"])  # a set stands for its objects


def test_image_size_mismatch_is_reported(store):
    data = GraspSceneDataset(scenes_in_store([store]), GraspNetConfig(image_size=(64, 64), grid_size=4))
    with pytest.raises(ValueError, match=r"has image size \(32, 32\), the model expects \(64, 64\)"):
        data[0]


@pytest.mark.parametrize("k", [1, 2, 3])
def test_rotation_moves_pixels_and_angles_with_the_image(k):
    rng = np.random.default_rng(k)
    scene = synthetic_scene(BAR, 32, 40, rng)
    sample = scene.sample
    image = preprocess_rgbd(sample.rgb, sample.depth)[0]
    rotated, pixels, thetas = rotate90(image, sample.pixels, sample.thetas, k)
    assert ((thetas > -math.pi) & (thetas <= math.pi)).all()
    # the image content under each trial moves with the trial
    old = image[:, np.floor(sample.pixels[:, 1]).astype(int), np.floor(sample.pixels[:, 0]).astype(int)]
    new = rotated[
        :, np.minimum(np.floor(pixels[:, 1]), 31).astype(int), np.minimum(np.floor(pixels[:, 0]), 31).astype(int)
    ]
    torch.testing.assert_close(new, old, rtol=0, atol=0)
    # the labels stay true for the rotated object: a quarter turn of the image turns the bar by -pi/2
    rotated_mask = np.rot90(scene.mask, k)
    labels = trial_success(BAR, rotated_mask, scene.phi - k * math.pi / 2, pixels, thetas)
    np.testing.assert_array_equal(labels, sample.successes)


def test_mirror_moves_pixels_and_angles_with_the_image():
    rng = np.random.default_rng(5)
    scene = synthetic_scene(BAR, 32, 40, rng)
    sample = scene.sample
    image = preprocess_rgbd(sample.rgb, sample.depth)[0]
    mirrored, pixels, thetas = mirror(image, sample.pixels, sample.thetas)
    assert ((thetas > -math.pi) & (thetas <= math.pi)).all()
    np.testing.assert_allclose(pixels[:, 1], sample.pixels[:, 1])
    old = image[:, np.floor(sample.pixels[:, 1]).astype(int), np.floor(sample.pixels[:, 0]).astype(int)]
    new = mirrored[:, np.floor(pixels[:, 1]).astype(int), np.minimum(np.floor(pixels[:, 0]), 31).astype(int)]
    torch.testing.assert_close(new, old, rtol=0, atol=0)
    # the labels stay true for the mirrored bar, whose axis angle phi becomes pi - phi
    labels = trial_success(BAR, scene.mask[:, ::-1], math.pi - scene.phi, pixels, thetas)
    np.testing.assert_array_equal(labels, sample.successes)
    # mirroring twice is the identity
    back, pixels2, thetas2 = mirror(mirrored, pixels, thetas)
    torch.testing.assert_close(back, image, rtol=0, atol=0)
    np.testing.assert_allclose(pixels2, sample.pixels, atol=1e-5)
    np.testing.assert_allclose(np.cos(2 * thetas2), np.cos(2 * sample.thetas), atol=1e-5)


def test_rotation_by_any_angle_moves_pixels_and_angles_with_the_image():
    rng = np.random.default_rng(7)
    scene = synthetic_scene(BAR, 32, 40, rng)
    sample = scene.sample
    image = preprocess_rgbd(sample.rgb, sample.depth)[0]
    # a quarter turn the other way is rotate90's turn, exactly
    turned, pixels, thetas = rotate_about_centre(image, sample.pixels, sample.thetas, -math.pi / 2)
    expected = rotate90(image, sample.pixels, sample.thetas, 1)
    torch.testing.assert_close(turned, expected[0], atol=1e-5, rtol=0)
    np.testing.assert_allclose(pixels, expected[1], atol=1e-9)
    np.testing.assert_allclose(np.cos(2 * thetas), np.cos(2 * expected[2]), atol=1e-9)
    # any angle: the labels stay true for the bar turned by that angle about the image centre
    angle = 0.7
    turned, pixels, thetas = rotate_about_centre(image, sample.pixels, sample.thetas, angle)
    v, u = np.mgrid[0:32, 0:32] + 0.5
    back = (
        np.stack([u - 16, v - 16], -1)
        @ np.array([[math.cos(angle), -math.sin(angle)], [math.sin(angle), math.cos(angle)]])
        + 16
    )
    source = np.clip(np.floor(back).astype(int), 0, 31)
    turned_mask = scene.mask[source[..., 1], source[..., 0]]
    labels = trial_success(BAR, turned_mask, scene.phi + angle, pixels, thetas)
    assert (labels == sample.successes).mean() >= 0.95  # up to pixels on the resampled outline
    # and the corners the turn brings in show the table (height ~0, not the edge of the object)
    assert image[3].max() > 0.5 and (turned[3, :2, :2].abs() < 0.05).all()


def test_any_angle_augmentation_draws_turned_and_mirrored_images(store):
    data = GraspSceneDataset(scenes_in_store([store]), CONFIG, augment="any_angle", seed=2).preload()
    plain_image, plain_targets = data.without_augmentation()[0]
    items = [data[0] for _ in range(6)]
    assert all(not torch.allclose(image, plain_image) for image, _ in items)
    counts = [float(t.n_success.sum() + t.n_failure.sum()) for _, t in items]
    assert max(counts) <= float(plain_targets.n_success.sum() + plain_targets.n_failure.sum())


def test_dihedral_augmentation_draws_mirrored_images_and_rotations_alone_never_do(store):
    data = GraspSceneDataset(scenes_in_store([store]), CONFIG, augment="dihedral", seed=1).preload()
    image = data.without_augmentation()[0][0]
    turns = [torch.rot90(image, k, dims=(-2, -1)) for k in range(4)]
    mirrored = [torch.rot90(torch.flip(image, dims=(-1,)), k, dims=(-2, -1)) for k in range(4)]

    def kinds(dataset):
        seen = set()
        for _ in range(60):
            item = dataset[0][0]
            seen |= {("turn", k) for k, t in enumerate(turns) if torch.equal(item, t)}
            seen |= {("mirror", k) for k, t in enumerate(mirrored) if torch.equal(item, t)}
        return seen

    assert kinds(data) == {(kind, k) for kind in ("turn", "mirror") for k in range(4)}
    rotations = GraspSceneDataset(scenes_in_store([store]), CONFIG, augment=True, seed=1).preload()
    assert kinds(rotations) == {("turn", k) for k in range(4)}


def test_augmentation_settings_are_named_and_checked():
    assert augmentation_name(False) == "none" and augmentation_name(True) == "rotations"
    assert augmentation_name("dihedral") == "dihedral"
    with pytest.raises(ValueError, match=r"augment must be .*'flips'"):
        augmentation_name("flips")


def test_augmentation_is_off_by_default_and_never_on_validation(store):
    train, val = load_task_data([store], CONFIG, val_fraction=0.2, seed=0)
    assert not train.augment and not val.augment
    torch.testing.assert_close(train[0][0], train[0][0], rtol=0, atol=0)
    train, val = load_task_data([store], CONFIG, val_fraction=0.2, seed=0, augment=True)
    assert train.augment and not val.augment
    seen = {tuple(train[0][0][3].flatten()[:64].tolist()) for _ in range(20)}
    assert len(seen) > 1  # random quarter turns
    first = val[0][0]
    assert all(torch.equal(val[0][0], first) for _ in range(5))
    assert not train.without_augmentation().augment
