"""Every seed stream of the project, its tag, and the rule that keeps the streams disjoint.

Every random draw comes from a :class:`numpy.random.SeedSequence` whose entropy names its stream (``s`` is the
run's or the evaluation's seed):

* a collected scene ``i``: ``[s, i]``, spawned in two (env reset seed, policy generator), by
  :mod:`grasp_env.collection.collector`;
* held-out scene ``n`` of an object: ``[s, HELDOUT_TAG, object key, n]``, and a random policy's generator on it
  ``[s, POLICY_TAG, object key, n]``, by :mod:`learners.evaluation.closed_loop`;
* clearing round ``r`` on layout ``L``: ``[s, CLEARING_TAG, crc32(L), r]``, its policy's generator
  ``[s, CLEARING_TAG, crc32(L), r, CLEARING_POLICY_ENTRY]``, by :mod:`grasp_env.collection.clearing`;
* the domain randomization of an env reset with seed ``s``: ``[s, RANDOMIZATION_TAG, 0, 0]`` (each reset then
  draws its draw seed from that generator), by :mod:`grasp_env.envs.grasp_tuple`;
* generated object ``i`` of a family: ``[GENERATOR_TAG, version, *family stream, mass offset, i]`` (a family
  stream from :data:`GENERATED_SPLITS` or ``(GENERATED_CUSTOM_STREAM, seed)``), by :mod:`grasp_env.objects.generated`.

**The rule.** Every stream but the collector's carries a tag of its own (the tags are distinct) and has at least
four entries, so none of its sequences is a collector's two-entry ``[s, i]`` or another stream's, for any seeds:
the seeds they give coincide only by chance (2^-63 per pair). So held-out scenes and clearing rounds are never
training scenes; :func:`learners.evaluation.closed_loop.check_disjoint` verifies it against the seeds a store
holds. A new stream takes a new tag here.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

#: Second entry of a held-out scene's sequence (ASCII "HELD").
HELDOUT_TAG = 0x48454C44
#: Second entry of the sequence of a random policy's generator on a held-out scene (ASCII "POLI").
POLICY_TAG = 0x504F4C49
#: Second entry of a clearing round's sequence (ASCII "CLEA").
CLEARING_TAG = 0x434C4541
#: Last entry of the sequence of the policy's generator in a clearing round.
CLEARING_POLICY_ENTRY = 1
#: First entry of a generated object's sequence (ASCII "GEN").
GENERATOR_TAG = 0x47454E
#: Second entry of an env's domain-randomization sequence (ASCII "RAND").
RANDOMIZATION_TAG = 0x52414E44
#: The family streams of the named splits of generated objects (``generated:train``, ...).
GENERATED_SPLITS: Mapping[str, int] = {"train": 1, "eval": 2, "hard": 3}
#: The family stream of a custom seed ``s`` of generated objects is ``(GENERATED_CUSTOM_STREAM, s)``.
GENERATED_CUSTOM_STREAM = 4

#: Every tag, by name (they are distinct).
STREAM_TAGS: Mapping[str, int] = {
    "heldout": HELDOUT_TAG,
    "policy": POLICY_TAG,
    "clearing": CLEARING_TAG,
    "generator": GENERATOR_TAG,
    "randomization": RANDOMIZATION_TAG,
}


def reset_seed(sequence: np.random.SeedSequence) -> int:
    """The env reset seed a sequence gives: its first 64-bit word shifted to an int in ``[0, 2^63)``.

    :param sequence: the stream's sequence.
    :returns: the seed, a Python int.
    """
    return int(sequence.generate_state(1, np.uint64)[0] >> np.uint64(1))
