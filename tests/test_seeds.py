"""Tests of the seed streams (grasp_env.seeds): the tags are distinct and keep their values (a changed tag would
change every scene, round and generated object drawn from it), and the streams give disjoint seeds."""

from __future__ import annotations

import numpy as np

from grasp_env import seeds


def test_the_tags_are_distinct_and_keep_their_values():
    assert seeds.STREAM_TAGS == {
        "heldout": 0x48454C44,
        "policy": 0x504F4C49,
        "clearing": 0x434C4541,
        "generator": 0x47454E,
        "randomization": 0x52414E44,
    }
    assert len(set(seeds.STREAM_TAGS.values())) == len(seeds.STREAM_TAGS)
    assert dict(seeds.GENERATED_SPLITS) == {"train": 1, "eval": 2, "hard": 3}
    assert seeds.GENERATED_CUSTOM_STREAM not in seeds.GENERATED_SPLITS.values()


def test_reset_seed_is_the_first_word_of_the_sequence_in_63_bits():
    sequence = np.random.SeedSequence([3, 7])
    seed = seeds.reset_seed(sequence)
    assert type(seed) is int and 0 <= seed < 2**63
    assert seed == int(np.random.SeedSequence([3, 7]).generate_state(1, np.uint64)[0]) >> 1


def test_the_streams_give_disjoint_seeds():
    from grasp_env.collection.clearing import round_seeds
    from grasp_env.collection.collector import scene_seeds
    from learners.evaluation.closed_loop import heldout_seed

    for seed in (0, 1):
        collected = {scene_seeds(seed, i)[0] for i in range(200)}
        held_out = {heldout_seed(seed, name, n) for name in ("bar", "box") for n in range(50)}
        clearing = {s for layout in ("pile", "packed") for pair in round_seeds(seed, layout, 50) for s in pair}
        assert len(collected) + len(held_out) + len(clearing) == len(collected | held_out | clearing)
