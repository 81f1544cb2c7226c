"""Teaching a checkpoint a new object from the checkpoint alone (learners.training.teach, scripts/teach.py): the whole
flow on a user OBJ written here, from a tiny checkpoint trained on synthetic scenes of two built-in objects; the
folder's rules."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from learners.continual.strategies import CHOSEN_STRATEGY, build_strategy, teaching_strategy
from learners.model.checkpoint import load_checkpoint
from learners.model.network import GraspNetConfig
from learners.synthetic import SyntheticObject, write_synthetic_dataset
from learners.training.checks import OutputDirError
from learners.training.teach import (
    TeachError,
    TeachSpec,
    check_replay_stores,
    claim_teach_dir,
    old_object_entries,
    proposal_note,
    teaching_config,
)
from learners.training.train import run_sequence

REPO = Path(__file__).resolve().parents[1]
CONFIG = GraspNetConfig(image_size=(32, 32), grid_size=4, channels=(8, 16, 16), fcc_hidden=(32,))
# Built-in names, so that the sim can evaluate the checkpoint's old objects.
OLD = (
    SyntheticObject("bar", (220, 60, 60)),
    SyntheticObject("box", (60, 60, 220), length=0.3, width=0.3, grasp_axis="any"),
)
# A 30 mm x 30 mm x 60 mm block with its faces pointing outwards.
BLOCK_OBJ = """o little_block
v -0.015 -0.015 0
v 0.015 -0.015 0
v 0.015 0.015 0
v -0.015 0.015 0
v -0.015 -0.015 0.06
v 0.015 -0.015 0.06
v 0.015 0.015 0.06
v -0.015 0.015 0.06
f 1 4 3 2
f 5 6 7 8
f 1 2 6 5
f 2 3 7 6
f 3 4 8 7
f 4 1 5 8
"""


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory) -> Path:
    """A tiny strategy-B-like checkpoint: a baseline on bar, then box in continual mode, trained with dihedral
    augmentation, validation fraction 0.25, lambda_reg 50 and 2-epoch continual tasks."""
    folder = tmp_path_factory.mktemp("teach_checkpoint")
    for i, obj in enumerate(OLD):
        write_synthetic_dataset(
            folder / f"{obj.name}.h5", [obj], num_scenes=8, image_size=32, trials_per_scene=8, seed=i
        )
    return run_sequence(
        {
            "name": "tiny",
            "output_dir": str(folder / "run"),
            "model": CONFIG.to_dict(),
            "train": {"epochs": 1, "seed": 3, "num_threads": 1, "progress": False, "tensorboard": False},
            "ewc": {"lambda_reg": 50.0, "gamma": 0.9},
            "data": {"pattern": str(folder / "{object}.h5"), "val_fraction": 0.25, "augment": "dihedral"},
            "tasks": [
                {"name": "base", "mode": "baseline", "objects": ["bar"], "epochs": 1},
                {"name": "box", "mode": "continual", "objects": ["box"], "epochs": 2},
            ],
        }
    )


def run_teach(cwd: Path, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, str(REPO / "scripts" / "teach.py"), *args, "--no-progress"],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=cwd,
    )


@pytest.mark.slow
def test_teaching_a_user_obj_from_a_checkpoint_end_to_end(checkpoint, tmp_path):
    from grasp_env.objects import object_key

    (tmp_path / "little_block.obj").write_text(BLOCK_OBJ)
    key = object_key(str(tmp_path / "little_block.obj"))
    args = (
        "--checkpoint",
        str(checkpoint),
        "--objects",
        "little_block.obj",
        "--trials",
        "20",
        "--scenes",
        "2",
        "--workers",
        "0",
        "--output-dir",
        "taught",
        "--strategy",
        "checkpoint",
    )
    result = run_teach(tmp_path, *args)
    assert result.returncode == 0, result.stderr
    out = tmp_path / "taught"
    state = load_checkpoint(out / "checkpoint.pt")
    before = load_checkpoint(checkpoint)

    # the new object was taught as one continual task from the checkpoint, with its own history and Fisher
    assert [h.name for h in state.history] == ["base", "box", "teach_little_block"]
    assert state.history[-1].objects == (key,) and state.history[-1].mode == "continual"
    assert state.ewc.num_tasks == 3
    for name, value in before.model_state.items():
        if name.startswith("backbone."):
            assert torch.equal(state.model_state[name], value), name  # the CNN stays frozen
    assert any(not torch.equal(state.model_state[n], v) for n, v in before.model_state.items() if n.startswith("head."))
    # in the checkpoint's own settings: augmentation, validation fraction, EWC, its last continual task's epochs
    settings = state.train_config
    assert settings["data"]["augment"] == "dihedral" and settings["data"]["val_fraction"] == 0.25
    assert settings["ewc"] == {"lambda_reg": 50.0, "gamma": 0.9}
    assert state.history[-1].epochs == 2

    # the new object and the old ones, on the same held-out scenes before and after
    scores = json.loads((out / "scores.json").read_text())
    assert scores["new_objects"] == [key] and scores["old_objects"] == ["bar", "box"]
    for table in (scores["before"], scores["after"]):
        assert list(table) == [key, "bar", "box"]
        assert all(row["n"] == 2 and row["trials"] >= 2 for row in table.values())
    assert scores["collection"]["objects"][key]["trials"] == 20
    assert f"| {key} | new | 2 |" in result.stdout and "| bar | old | 2 |" in result.stdout
    assert "the Fisher of 2 earlier tasks" in result.stdout
    assert (out / "teach.md").read_text().count("| old |") == 2

    # the new checkpoint records where its user object is, so it can be taught (and evaluated) again from itself
    block = str(tmp_path / "little_block.obj")
    assert state.history[-1].env_kwargs[0]["objects"] == [block]
    assert old_object_entries([key, "bar"], state) == [block, "bar"]
    (tmp_path / "little_block.obj").write_text(BLOCK_OBJ.replace("0.06", "0.07"))  # edited: another object
    with pytest.raises(TeachError, match=rf"objects \['{key}'\] are neither built-in .* --old-objects"):
        old_object_entries([key, "bar"], state)

    # a finished run is not replaced, and nothing of it is lost
    kept = (out / "checkpoint.pt").read_bytes()
    again = run_teach(tmp_path, *args[:-3], str(out), *args[-2:])  # the same folder, spelled absolute
    assert again.returncode == 2, again.stderr
    assert again.stderr.startswith(f"error: output folder {out} already holds a finished teaching run")
    assert "--overwrite" in again.stderr and "Traceback" not in again.stderr
    assert (out / "checkpoint.pt").read_bytes() == kept


def test_the_teaching_folder_is_fresh_resumed_for_the_same_request_or_refused(tmp_path):
    spec = TeachSpec(checkpoint="c.pt", objects=("gen_eval_000",), output_dir=str(tmp_path / "t"))
    folder = claim_teach_dir(tmp_path / "t", spec.request(), overwrite=False, log=lambda _: None)
    assert json.loads((folder / "teach.json").read_text()) == spec.request()
    (folder / "data").mkdir()
    (folder / "data" / "grasps.h5").write_bytes(b"partial")
    notes: list[str] = []
    assert claim_teach_dir(folder, spec.request(), overwrite=False, log=notes.append) == folder  # resumed
    assert notes == [f"resuming the unfinished teaching run in {folder}"]
    assert (folder / "data" / "grasps.h5").read_bytes() == b"partial"
    other = TeachSpec(checkpoint="c.pt", objects=("gen_eval_000",), output_dir=str(folder), trials=100)
    with pytest.raises(OutputDirError, match="a teaching run of another request"):
        claim_teach_dir(folder, other.request(), overwrite=False)
    (folder / "scores.json").write_text("{}")
    (folder / "notes.txt").write_text("mine")
    with pytest.raises(OutputDirError, match="a finished teaching run"):
        claim_teach_dir(folder, spec.request(), overwrite=False)
    claim_teach_dir(folder, other.request(), overwrite=True)
    assert sorted(p.name for p in folder.iterdir()) == ["notes.txt", "teach.json"]  # only teaching's outputs went
    assert (
        TeachSpec(checkpoint="c.pt", objects=("x",), output_dir="t", workers=5).request()
        == TeachSpec(checkpoint="c.pt", objects=("x",), output_dir="t").request()
    )  # workers do not shape the results
    with pytest.raises(ValueError, match=r"trials: expected an int >= 1, got 0"):
        TeachSpec(checkpoint="c.pt", objects=("x",), output_dir="t", trials=0)
    ranked = TeachSpec(
        checkpoint="c.pt", objects=("x",), output_dir="t", symmetries=True, min_distance_px=3.0, min_angle_deg=30.0
    )
    assert ranked.request() != TeachSpec(checkpoint="c.pt", objects=("x",), output_dir="t").request()  # not resumed
    assert (
        ranked.proposal_options()["symmetries"]
        and proposal_note(ranked) == " (test-time symmetries, distinct proposals (3 px, 30 degrees))"
    )
    with pytest.raises(ValueError, match="min_distance_px: expected >= 0 pixels, got -2"):
        TeachSpec(checkpoint="c.pt", objects=("x",), output_dir="t", min_distance_px=-2.0)


def test_teaching_by_default_replays_the_checkpoints_own_scenes_beside_the_new_ones(checkpoint, tmp_path):
    state = load_checkpoint(checkpoint)
    spec = TeachSpec(checkpoint=str(checkpoint), objects=("gen_eval_000",), output_dir=str(tmp_path / "t"))
    assert spec.continual == CHOSEN_STRATEGY
    new_store = tmp_path / "new.h5"
    write_synthetic_dataset(new_store, [OLD[0]], num_scenes=2, image_size=32, trials_per_scene=4, seed=9)
    config = teaching_config(spec, ["bar"], new_store, tmp_path / "t", progress=False)
    assert config.continual == CHOSEN_STRATEGY  # the chosen method, not the checkpoint's online EWC
    replay = config.strategy()
    replay.begin(state)
    # the buffer holds the checkpoint's own training scenes (8 of bar, 8 of box), read back from its stores
    assert replay.buffer.object_counts() == {"bar": 8, "box": 8}

    own = TeachSpec(checkpoint=str(checkpoint), objects=("x",), output_dir="t", continual=None)
    own_config = teaching_config(own, ["bar"], new_store, tmp_path / "t", progress=False)
    assert own_config.continual is None and own_config.ewc.lambda_reg == 50.0 and own_config.ewc.gamma == 0.9

    # replay needs the old stores: refused before anything is collected when they are gone
    for path in sorted(checkpoint.parents[1].glob("*.h5")):
        path.rename(path.with_suffix(".moved"))
    try:
        with pytest.raises(TeachError, match="replays the checkpoint's training scenes, but its stores are not found"):
            check_replay_stores(spec, state)
        check_replay_stores(own, state)  # online EWC needs no old data
    finally:
        for path in sorted(checkpoint.parents[1].glob("*.moved")):
            path.rename(path.with_suffix(".h5"))

    assert teaching_strategy(None) == CHOSEN_STRATEGY and teaching_strategy("checkpoint") is None
    assert teaching_strategy("lwf") == {"strategy": "lwf"}
    build_strategy(teaching_strategy("lwf"))
    with pytest.raises(ValueError, match="strategy: expected 'checkpoint' or one of"):
        teaching_strategy("replay_everything")
