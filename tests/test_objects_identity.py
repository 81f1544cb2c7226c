"""Tests of the objects' stable keys (grasp_env.objects.object_key): a built-in's and a generated object's
name; a user object's name with a hash of its file and loading arguments, whatever the path's spelling."""

from __future__ import annotations

import shutil

import pytest
from object_helpers import BLOCK_OBJ, MALLET_URDF

from grasp_env import objects as O


def test_built_in_and_generated_keys_are_their_names():
    assert O.object_key("hammer") == O.get_object_spec("hammer").key == "hammer"
    assert O.object_key("gen_eval_003") == "gen_eval_003"
    assert O.object_keys("simple") == list(O.OBJECT_SETS["simple"])
    with pytest.raises(ValueError, match="object_key needs one object, 'complex' names 5"):
        O.object_key("complex")


def test_a_user_objects_key_follows_its_content_not_its_path(tmp_path, monkeypatch):
    copy = tmp_path / "block.obj"
    shutil.copy(BLOCK_OBJ, copy)
    monkeypatch.chdir(tmp_path)
    key = O.object_key("block.obj")
    assert key.startswith("block@") and len(key) == len("block@") + 12
    assert O.object_key(str(copy)) == O.object_key(copy) == O.object_key({"path": "./block.obj"}) == key
    elsewhere = tmp_path / "sub" / "block.obj"
    elsewhere.parent.mkdir()
    shutil.copy(BLOCK_OBJ, elsewhere)
    assert O.object_key(elsewhere) == key  # the same content and name: the same object
    others = {
        O.object_key({"path": "block.obj", "scale": 0.9}),
        O.object_key({"path": "block.obj", "mass": 0.3}),
        O.object_key({"path": "block.obj", "friction": 0.5}),
        O.object_key({"path": "block.obj", "name": "b"}),
    }
    assert len(others) == 4 and key not in others
    elsewhere.write_text(elsewhere.read_text().replace("v  0.02  0.02  0.05", "v  0.021  0.02  0.05"))
    assert O.object_key(elsewhere) != key  # an edited file is another object


def test_a_urdf_key_covers_the_meshes_it_names(tmp_path):
    mesh = tmp_path / "part.obj"
    shutil.copy(BLOCK_OBJ, mesh)
    urdf = tmp_path / "thing.urdf"
    urdf.write_text(
        MALLET_URDF.read_text().replace(
            '<geometry><box size="0.05 0.05 0.08"/></geometry>\n    </collision>',
            '<geometry><mesh filename="part.obj"/></geometry>\n    </collision>',
        )
    )
    assert 'mesh filename="part.obj"' in urdf.read_text()
    key = O.object_key(urdf)
    mesh.write_text(mesh.read_text() + "# edited\n")
    assert O.object_key(urdf) != key
