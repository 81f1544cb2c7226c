"""Tests of grasp_env.objects.resolve: names, sets, paths, dicts and lists, and the errors for bad ones."""

from __future__ import annotations

import pytest
from object_helpers import BLOCK_OBJ, MALLET_URDF

from grasp_env import objects as O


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
