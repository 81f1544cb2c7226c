"""Clearing rounds: one policy clears one GraspClear-v0 table (VGN's clutter-removal protocol), on a worker pool.

A round is one GraspClear-v0 episode from a seeded scene; a policy that raises
:class:`~grasp_env.collection.policies.NoGraspError` declines, which ends it. Round ``r`` on layout ``L`` of
evaluation seed ``s`` is seeded from ``SeedSequence([s, CLEARING_TAG, L, r])`` (:func:`round_seeds`), a stream no
training data draws from. :func:`clearing_totals` pools GSR and DR over rounds; :class:`ClearingJob` runs rounds on
:mod:`grasp_env.collection.workers`. Protocol and rationale: docs/design/clearing.md.
"""

from __future__ import annotations

import zlib
from collections import Counter
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field, replace
from typing import Any

import numpy as np

from grasp_env.collection.policies import GraspPolicy, NoGraspError
from grasp_env.collection.pool import EnvCache, EnvSpec
from grasp_env.conventions import QUALIFIED_CLEAR_ENV_ID, SCENE_LAYOUTS, SCENE_OUT_OF_VIEW, clearing_action
from grasp_env.seeds import CLEARING_POLICY_ENTRY, CLEARING_TAG, reset_seed
from grasp_env.validate import check_choice, check_int


@dataclass
class ClearingRound:
    """What one round did: its seeds, the objects placed and cleared, the grasps tried and their outcomes."""

    seed: int
    policy_seed: int
    objects: list[str]
    objects_total: int
    objects_cleared: int
    objects_lost: int
    grasps: int
    successes: int
    end_reason: str
    failure_reasons: list[str] = field(default_factory=list)  # one per grasp tried, "none" for a success
    scene_draws: int = 1  # scenes drawn for this round (GraspClear-v0's info["settle"]["drops"]): 1 + rejected

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def round_seeds(seed: int, layout: str, rounds: int) -> list[tuple[int, int]]:
    """The (env reset seed, policy seed) of each of ``rounds`` rounds on ``layout``: ``SeedSequence([seed,
    CLEARING_TAG, layout, r])`` and the same with ``POLICY`` appended."""
    check_int("seed", seed, 0)
    check_choice("layout", layout, SCENE_LAYOUTS)
    check_int("rounds", rounds, 1)
    layout_key = zlib.crc32(layout.encode("ascii"))

    def draw(*entries: int) -> int:
        return reset_seed(np.random.SeedSequence([int(seed), CLEARING_TAG, layout_key, *entries]))

    return [(draw(r), draw(r, CLEARING_POLICY_ENTRY)) for r in range(int(rounds))]


@dataclass
class ClearingStep:
    """One image of a recorded round and what came of it: the RGB image and depth the policy saw, the camera's
    intrinsics, the grasp tried (``[x, y, theta]``, None when the policy declined or the round had ended), its
    outcome (``failure_reason`` "none" for a success), the object grasped, and the objects on the table."""

    rgb: np.ndarray
    depth: np.ndarray
    intrinsics: np.ndarray
    objects: list[str]
    grasp: np.ndarray | None = None
    failure_reason: str | None = None
    grasped: str | None = None

    @property
    def success(self) -> bool:
        return self.failure_reason == "none"


def run_round(
    env: Any, policy: GraspPolicy, seed: int, policy_seed: int, record: list[ClearingStep] | None = None
) -> ClearingRound:
    """One clearing round of ``policy`` on the GraspClear-v0 ``env`` from the scene of reset seed ``seed``.

    With a list ``record``, appends a :class:`ClearingStep` per image the policy saw and one for the table at the
    end (the round's outcome does not depend on it)."""
    rng = np.random.default_rng(policy_seed)
    observation, info = env.reset(seed=seed)
    objects = list(info["objects"]) + list(info.get("lost", []))  # placed: in view, and lost at the start
    scene_draws = int(info["settle"]["drops"])
    reasons: list[str] = []
    terminated = False
    while not terminated:
        step = _clearing_step(observation, info) if record is not None else None
        try:
            action = clearing_action(np.asarray(policy(observation, info, rng), dtype=np.float32))
        except NoGraspError:
            action = clearing_action(None)
        observation, _, terminated, truncated, info = env.step(action)
        if info["grasps"] > len(reasons):
            reasons.append(str(info["failure_reason"]))
            if step is not None:
                step.grasp, step.failure_reason, step.grasped = action[:3].copy(), reasons[-1], info["grasped"]
        if record is not None and step is not None:
            record.append(step)
        if truncated:
            raise RuntimeError("a GraspClear-v0 episode was truncated; its rounds end by the clearing rule only")
    if record is not None:  # a decline returns the same image without describing it again: the last step's
        record.append(_clearing_step(observation, info) if "depth" in info else replace(record[-1], grasp=None))
    return ClearingRound(
        seed=int(seed),
        policy_seed=int(policy_seed),
        objects=objects,
        objects_total=int(info["objects_total"]),
        objects_cleared=int(info["objects_cleared"]),
        objects_lost=int(info["objects_lost"]),
        grasps=int(info["grasps"]),
        successes=int(info["successes"]),
        end_reason=str(info["end_reason"]),
        failure_reasons=reasons,
        scene_draws=max(1, scene_draws),
    )


def _clearing_step(observation: np.ndarray, info: dict[str, Any]) -> ClearingStep:
    return ClearingStep(
        rgb=np.asarray(observation[..., :3], dtype=np.uint8).copy(),
        depth=np.asarray(info["depth"]).copy(),
        intrinsics=np.asarray(info["intrinsics"]).copy(),
        objects=list(info["objects"]),
    )


def record_round(
    policy: GraspPolicy,
    env_kwargs: dict[str, Any],
    seed: int,
    round_index: int = 0,
    env_id: str = QUALIFIED_CLEAR_ENV_ID,
) -> tuple[ClearingRound, list[ClearingStep]]:
    """Round ``round_index`` of the benchmark of evaluation seed ``seed`` (the same seeds, so the same round as
    the benchmark's on ``env_kwargs``'s layout), played here in an env made as a worker makes it, recorded step by
    step (:func:`run_round`'s ``record``)."""
    check_int("round_index", round_index, 0)
    layout = env_kwargs.get("layout", "pile")
    round_seed, policy_seed = round_seeds(seed, layout, round_index + 1)[round_index]
    env = EnvSpec.of(env_id, env_kwargs).make()
    try:
        record: list[ClearingStep] = []
        return run_round(env, policy, round_seed, policy_seed, record), record
    finally:
        env.close()


@dataclass(frozen=True)
class ClearingJob:
    """The benchmark's job for :mod:`grasp_env.collection.workers`: ``job(envs, (seed, policy_seed))`` is
    :func:`run_round` of ``policy`` in a GraspClear-v0 env of ``env`` made for this round alone
    (:meth:`grasp_env.collection.pool.EnvCache.for_scene`), so a round depends on its seeds only, as
    :func:`record_round` plays it."""

    env: EnvSpec
    policy: Any

    def __call__(self, envs: EnvCache, item: tuple[int, int]) -> ClearingRound:
        seed, policy_seed = item
        with envs.for_scene(self.env) as env:
            return run_round(env, self.policy, seed, policy_seed)


def clearing_totals(rounds: Sequence[ClearingRound]) -> dict[str, Any]:
    """The pooled counts and rates of rounds: ``rounds``, ``grasps``, ``successes``, ``objects_total``,
    ``objects_cleared``, ``objects_lost``, ``rejected_draws`` (scenes drawn again before a round began), ``gsr``,
    ``dr``, and how the rounds ended and the grasps failed."""
    if not rounds:
        raise ValueError("clearing_totals: no rounds")
    totals = {
        name: sum(getattr(r, name) for r in rounds)
        for name in ("grasps", "successes", "objects_total", "objects_cleared", "objects_lost")
    }
    return {
        "rounds": len(rounds),
        **totals,
        "rejected_draws": sum(r.scene_draws - 1 for r in rounds),
        "gsr": totals["successes"] / totals["grasps"] if totals["grasps"] else float("nan"),
        "dr": totals["objects_cleared"] / totals["objects_total"],
        "end_reasons": dict(Counter(r.end_reason for r in rounds)),
        "failure_reasons": dict(Counter(reason for r in rounds for reason in r.failure_reasons if reason != "none")),
    }


# ----------------------------------------------------------------------------------------------------
# Protocols

#: How the benchmark treats objects that leave the view during a round (fixed; GraspClear-v0 does it).
DURING_ROUND_RULE = (
    "an object lifted and held is taken away; an object whose centre leaves the camera's view (or falls below the "
    "table) is taken away and counted as lost"
)


@dataclass(frozen=True)
class ClearingProtocol:
    """The rules of a clearing benchmark: what GraspClear-v0 is made with beyond the objects, robot and image size.

    :param layout: ``pile`` or ``packed``.
    :param num_objects: objects per round.
    :param camera: GraspClear-v0's ``camera`` (a preset name).
    :param depth_noise: GraspClear-v0's ``depth_noise`` (m, the standard deviation).
    :param max_consecutive_failures: a round ends after this many failed grasps in a row.
    :param scene_out_of_view: a drawn scene with an object out of view is drawn again (``redraw``) or kept, the
        object counted as lost (``lost``, VGN's way): GraspClear-v0's argument.
    """

    layout: str
    num_objects: int = 5
    camera: str = "ideal"
    depth_noise: float = 0.0
    max_consecutive_failures: int = 2
    scene_out_of_view: str = "redraw"

    def __post_init__(self) -> None:
        check_choice("layout", self.layout, [x for x in SCENE_LAYOUTS if x != "single"])
        check_int("num_objects", self.num_objects, 1)
        check_int("max_consecutive_failures", self.max_consecutive_failures, 1)
        check_choice("scene_out_of_view", self.scene_out_of_view, SCENE_OUT_OF_VIEW)
        if not isinstance(self.camera, str):
            raise TypeError(f"camera: expected a camera preset's name, got {self.camera!r}")
        if not float(self.depth_noise) >= 0.0:
            raise ValueError(f"depth_noise: expected metres >= 0, got {self.depth_noise!r}")

    @classmethod
    def of(cls, env_kwargs: Mapping[str, Any]) -> ClearingProtocol:
        """The protocol of GraspClear-v0 made with ``env_kwargs`` (its defaults for what they leave out)."""
        return cls(
            layout=str(env_kwargs.get("layout", "pile")),
            num_objects=int(env_kwargs.get("num_objects", 5)),
            camera=str(env_kwargs.get("camera", "ideal")),
            depth_noise=float(env_kwargs.get("depth_noise", 0.0)),
            max_consecutive_failures=int(env_kwargs.get("max_consecutive_failures", 2)),
            scene_out_of_view=str(env_kwargs.get("scene_out_of_view", "redraw")),
        )

    def env_kwargs(self) -> dict[str, Any]:
        """GraspClear-v0's arguments for this protocol (beside the objects, robot and image size)."""
        return {
            "layout": self.layout,
            "num_objects": self.num_objects,
            "camera": self.camera,
            "depth_noise": self.depth_noise,
            "max_consecutive_failures": self.max_consecutive_failures,
            "scene_out_of_view": self.scene_out_of_view,
        }

    @property
    def name(self) -> str:
        """Its name in :data:`CLEARING_PROTOCOLS`, or the name of that layout's named protocol with what differs,
        e.g. ``vgn-pile (num_objects=2)``."""
        for name, protocol in CLEARING_PROTOCOLS.items():
            if protocol == self:
                return name
        base_name = f"vgn-{self.layout}" + ("-keep" if self.scene_out_of_view == "lost" else "")
        base = CLEARING_PROTOCOLS[base_name]
        changed = [
            f"{k}={v!r}" if isinstance(v, str) else f"{k}={v:g}"
            for k, v in asdict(self).items()
            if v != getattr(base, k)
        ]
        return f"{base_name} ({', '.join(changed)})"

    def describe(self) -> str:
        """The protocol in one sentence."""
        start = (
            "scenes drawn again until every object lies in view"
            if self.scene_out_of_view == "redraw"
            else "scenes kept as they fall, objects out of view at the start counted as lost"
        )
        return (
            f"{self.name}: {self.num_objects} objects, {self.layout} layout, camera {self.camera}, depth noise "
            f"{self.depth_noise:g} m, a round ends when the table is clear, after {self.max_consecutive_failures} "
            f"failed grasps in a row or when the policy declines; {start}; {DURING_ROUND_RULE}"
        )

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, **asdict(self), "during_round": DURING_ROUND_RULE}


#: The named protocols: VGN's clutter removal (5 objects, rounds end after 2 failures in a row, objects leaving
#: the view are lost) on each layout, the scenes drawn again until every object lies in view; ``-keep``: VGN's
#: way with the drawn scene, kept as it falls and the objects out of view counted as lost (docs/design/clearing.md).
CLEARING_PROTOCOLS: dict[str, ClearingProtocol] = {}
CLEARING_PROTOCOLS.update(
    {
        "vgn-pile": ClearingProtocol("pile"),
        "vgn-packed": ClearingProtocol("packed"),
        "vgn-pile-keep": ClearingProtocol("pile", scene_out_of_view="lost"),
        "vgn-packed-keep": ClearingProtocol("packed", scene_out_of_view="lost"),
    }
)
