"""Experience replay: the reservoir keeps a seeded uniform sample of every task offered, and a later task's
batches carry the earlier tasks' scenes."""

from __future__ import annotations

from dataclasses import dataclass

import pytest
import torch

import learners.continual.replay as replay_module
from grasp_env.config import ConfigError
from learners.continual.replay import ReplayBuffer
from learners.model.checkpoint import load_checkpoint
from learners.model.data import GraspSceneDataset, scenes_in_store
from learners.model.network import GraspNetConfig
from learners.synthetic import SyntheticObject, synthetic_scenes, write_synthetic_dataset
from learners.training.sequence_config import ReplayConfig
from learners.training.train import run_sequence

CONFIG = GraspNetConfig(image_size=(32, 32), grid_size=4, channels=(8, 16, 16), fcc_hidden=(32,))


@dataclass(frozen=True)
class Ref:
    object_name: str
    index: int


def offered(buffer: ReplayBuffer, tasks: dict[str, int]) -> ReplayBuffer:
    for name, count in tasks.items():
        buffer.offer([Ref(name, i) for i in range(count)])
    return buffer


def test_the_reservoir_keeps_at_most_its_capacity_as_a_seeded_uniform_sample_of_all_tasks():
    first = offered(ReplayBuffer(20, seed=4), {"bar": 10})
    assert [r.index for r in first.scenes] == list(range(10))  # not full: everything kept, in order
    buffers = [offered(ReplayBuffer(60, seed=seed), {"a": 300, "b": 300, "c": 300}) for seed in (4, 4, 5)]
    assert all(len(b) == 60 and b.offered == 900 for b in buffers)
    assert buffers[0].scenes == buffers[1].scenes != buffers[2].scenes
    assert len(set(buffers[0].scenes)) == 60
    # uniform over the 900 offered: each task's share of the 60 near 20, the last task not favoured
    counts = [offered(ReplayBuffer(60, seed=s), {"a": 300, "b": 300, "c": 300}).object_counts() for s in range(40)]
    for name in "abc":
        mean = sum(c.get(name, 0) for c in counts) / len(counts)
        assert 17.0 < mean < 23.0, (name, mean)


def test_a_full_buffer_is_not_refilled_by_a_small_later_task():
    buffer = offered(ReplayBuffer(50, seed=0), {"old": 1000, "new": 10})
    assert buffer.object_counts().get("new", 0) <= 5  # 10 of 1010 offered: about 0.5 expected


def test_bad_buffer_settings_are_refused_with_the_value():
    with pytest.raises(ValueError, match=r"capacity: expected an int >= 1 \(scenes\), got 0"):
        ReplayBuffer(0)
    with pytest.raises(ValueError, match=r"replay: buffer_size \(8\) and per_batch \(0\)"):
        ReplayConfig(buffer_size=8, per_batch=0)
    with pytest.raises(ValueError, match="replay.per_batch: expected an int >= 0, got -1"):
        ReplayConfig(buffer_size=8, per_batch=-1)


def test_replayed_batches_come_from_the_kept_scenes():
    bar = SyntheticObject("bar", (220, 60, 60))
    scenes = [s.sample for s in synthetic_scenes(bar, 6, 32, 5, seed=1)]
    buffer = ReplayBuffer(4, seed=0)
    buffer.offer(scenes)
    stream = buffer.batches(CONFIG, per_batch=3, seed=0)
    batches = [next(stream) for _ in range(6)]  # 4 kept scenes in batches of 3: passes of 3 + 1, reshuffled
    assert [len(images) for images, _ in batches] == [3, 1, 3, 1, 3, 1]
    kept = GraspSceneDataset(buffer.scenes, CONFIG)
    one_pass = torch.cat([batches[0][0], batches[1][0]])
    assert sorted(next(i for i in range(4) if torch.equal(image, kept[i][0])) for image in one_pass) == [0, 1, 2, 3]
    assert not torch.equal(one_pass, torch.cat([batches[2][0], batches[3][0]]))  # the next pass reshuffled


def test_a_later_tasks_batches_carry_the_earlier_tasks_scenes(tmp_path, monkeypatch):
    objects = (
        SyntheticObject("bar", (220, 60, 60)),
        SyntheticObject("block", (60, 60, 220), length=0.3, width=0.3, grasp_axis="any"),
    )
    for i, obj in enumerate(objects):
        write_synthetic_dataset(
            tmp_path / f"{obj.name}.h5", [obj], num_scenes=8, image_size=32, trials_per_scene=6, seed=i
        )
    seen: list[tuple[int, torch.Tensor]] = []  # (own scenes, replayed images) of each mixed batch
    mix = replay_module.mix_batches

    def spying_mix(images, targets, replayed):
        seen.append((len(images), replayed[0]))
        return mix(images, targets, replayed)

    monkeypatch.setattr(replay_module, "mix_batches", spying_mix)
    config = {
        "name": "replay",
        "output_dir": str(tmp_path / "run"),
        "model": CONFIG.to_dict(),
        "train": {"epochs": 1, "batch_size": 2, "seed": 0, "progress": False, "tensorboard": False},
        "ewc": {"lambda_reg": 0.0},
        "data": {"pattern": str(tmp_path / "{object}.h5"), "val_fraction": 0.0},
        "replay": {"buffer_size": 5, "per_batch": 2, "seed": 1},
        "tasks": [
            {"name": "bar", "mode": "baseline", "objects": ["bar"]},
            {"name": "block", "mode": "continual", "objects": ["block"]},
        ],
    }
    history = load_checkpoint(run_sequence(config)).history
    assert history[0].replayed_scenes is None and history[1].replayed_scenes == {"bar": 5}
    assert "replayed_scenes" not in history[0].to_dict()
    assert len(seen) == 4  # only the second task's 8 scenes (batches of 2) are joined by replayed ones
    assert all(own == 2 and len(extra) in (1, 2) for own, extra in seen)
    stored = {name: GraspSceneDataset(scenes_in_store([tmp_path / f"{name}.h5"]), CONFIG) for name in ("bar", "block")}
    replayed = torch.cat([extra for _, extra in seen])
    assert all(any(torch.equal(image, stored["bar"][i][0]) for i in range(8)) for image in replayed)
    assert not any(torch.equal(image, stored["block"][i][0]) for image in replayed for i in range(8))
    assert len({image.sum().item() for image in replayed}) == 5  # each pass through the buffer shows all 5


def test_a_run_from_a_checkpoint_replays_the_checkpoints_own_tasks(tmp_path):
    bar = SyntheticObject("bar", (220, 60, 60))
    block = SyntheticObject("block", (60, 60, 220), length=0.3, width=0.3, grasp_axis="any")
    for i, obj in enumerate((bar, block)):
        write_synthetic_dataset(
            tmp_path / f"{obj.name}.h5", [obj], num_scenes=6, image_size=32, trials_per_scene=6, seed=i
        )
    base = {
        "name": "base",
        "output_dir": str(tmp_path / "base"),
        "model": CONFIG.to_dict(),
        "train": {"epochs": 1, "seed": 0, "progress": False, "tensorboard": False},
        "data": {"pattern": str(tmp_path / "{object}.h5"), "val_fraction": 0.0},
        "tasks": [{"name": "bar", "mode": "baseline", "objects": ["bar"]}],
    }
    checkpoint = run_sequence(base)
    more = {
        **base,
        "output_dir": str(tmp_path / "more"),
        "model": None,
        "init_checkpoint": str(checkpoint),
        "replay": {"buffer_size": 4, "per_batch": 1},
        "tasks": [{"name": "block", "mode": "continual", "objects": ["block"]}],
    }
    history = load_checkpoint(run_sequence(more)).history
    assert history[-1].replayed_scenes == {"bar": 4}
    (tmp_path / "bar.h5").unlink()
    with pytest.raises(ConfigError, match=r"replay: the stores of the checkpoint's task 'bar' are not found"):
        run_sequence({**more, "output_dir": str(tmp_path / "gone")})
    assert not (tmp_path / "gone").exists()  # refused before anything is written
