"""The typed spec of a collection run (grasp_env.collection.spec.CollectionSpec) and the two ways collect() takes it."""

from __future__ import annotations

import dataclasses

import pytest

from grasp_env.collection.collector import collect
from grasp_env.collection.spec import CollectionSpec
from grasp_env.store import GraspDataset, trial_tables_equal


def test_spec_checks_its_fields_by_name():
    for field, value in (
        ("trials_per_object", 0),
        ("trials_per_scene", 1.5),
        ("seed", -1),
        ("workers", -1),
        ("min_positives", True),
        ("max_extra_scenes", -3),
        ("balance_threshold", 1.5),
        ("image_size", 4),
        ("image_size", (32, 32, 3)),
    ):
        with pytest.raises(ValueError, match=field):
            CollectionSpec(**{field: value})


def test_spec_content_is_what_shapes_the_data():
    spec = CollectionSpec(trials_per_object=25, trials_per_scene=10, image_size=(48, 64))
    assert spec.image_shape == (48, 64) and spec.base_scenes == 3 and spec.extra_scene_cap == 30
    assert CollectionSpec(max_extra_scenes=0).extra_scene_cap == 0
    assert "workers" not in spec.content() and spec.content()["trials"] == 25
    assert dataclasses.replace(spec, workers=4).content() == spec.content()
    assert all(
        dataclasses.replace(spec, **{f: v}).content() != spec.content()
        for f, v in (("seed", 1), ("robot", "ur10"), ("renderer", "opengl"), ("min_positives", 2))
    )


def test_collect_takes_a_spec_or_its_fields_by_keyword(tmp_path):
    spec = CollectionSpec(trials_per_object=4, trials_per_scene=2, seed=3, image_size=32, workers=0)
    by_spec = collect(tmp_path / "spec.h5", ["box"], spec, progress=False)
    by_keyword = collect(
        tmp_path / "keyword.h5",
        objects=["box"],
        trials=4,
        trials_per_scene=2,
        seed=3,
        image_size=32,
        workers=0,
        progress=False,
    )
    with GraspDataset(by_spec.path) as a, GraspDataset(by_keyword.path) as b:
        assert trial_tables_equal(a.trials(), b.trials())
        assert a.attrs["collection"] == b.attrs["collection"]
    # A field given by keyword replaces the spec's; unknown or doubled names are refused.
    again = collect(tmp_path / "spec.h5", ["box"], dataclasses.replace(spec, workers=2), workers=0, progress=False)
    assert again.summary["new_trials"] == 0 and again.summary["workers"] == 0
    with pytest.raises(TypeError, match=r"unknown arguments \['trails'\]"):
        collect(tmp_path / "x.h5", ["box"], spec, trails=3)
    with pytest.raises(TypeError, match="trials or trials_per_object"):
        collect(tmp_path / "x.h5", ["box"], trials=3, trials_per_object=3)


def test_spec_refuses_scenes_of_more_objects_than_fit_the_view():
    for layout, most in (("pile", 10), ("packed", 6)):
        assert CollectionSpec(layout=layout, num_objects=most).num_objects == most
        for count in (0, -2, most + 1):
            with pytest.raises(
                ValueError,
                match=rf"num_objects: expected an int from 1 to {most} for layout '{layout}'"
                rf" .*, got {count}$",
            ):
                CollectionSpec(layout=layout, num_objects=count)
