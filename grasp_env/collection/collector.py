"""The supervised grasp collector: quasi-random grasp trials on GraspTuple-v0 scenes, stored crash-safely.

One run writes one file (:class:`grasp_env.store.CollectionWriter`). Scene ``i`` shows object ``objects[i % n]``
and takes every seed from ``numpy.random.SeedSequence([seed, i])``; its trials start from the replayed scene. A
file's content is a function of the arguments alone (not of the workers, their scheduling, faults or resumes);
the same arguments resume an interrupted file. Seeding, class balance and resuming: docs/design/collection.md.
"""

from __future__ import annotations

import dataclasses
import math
import os
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from grasp_env.cli import Progress, ShowProgress, open_progress
from grasp_env.collection.policies import GraspPolicy, QuasiRandomPolicy
from grasp_env.collection.pool import EnvCache, EnvSpec, WorkerCrashed, drive
from grasp_env.collection.spec import BALANCE_THRESHOLD, CollectionSpec
from grasp_env.collection.workers import open_pool
from grasp_env.conventions import ENV_ID, QUALIFIED_ENV_ID
from grasp_env.objects import object_key, resolve_objects, set_members
from grasp_env.seeds import reset_seed
from grasp_env.sim.robots import ROBOTS
from grasp_env.sim.world import RENDERERS
from grasp_env.store import CollectionWriter, GraspDataset, SceneRecord, TrialTable
from grasp_env.validate import check_choice

__all__ = [
    "BALANCE_THRESHOLD",
    "CollectionPlan",
    "CollectionResult",
    "CollectionSpec",
    "SceneJob",
    "WorkerCrashed",
    "clutter_quasi_random",
    "collect",
    "format_collection_summary",
    "normalise_objects",
    "scene_seeds",
    "summarize_collection",
]


# ----------------------------------------------------------------------------------------------------
# The plan: which scenes exist, what each one holds


def normalise_objects(objects: str | Sequence[Any]) -> list[str | dict]:
    """The ``objects`` argument as a flat JSON-able list, one entry per object: set names (``"simple"``) and
    generated families (``"generated:eval"``) expanded into object names; names, paths (str) and user-object
    dicts kept as given."""
    if isinstance(objects, (str, os.PathLike, Mapping)):
        objects = [objects]
    if not isinstance(objects, (list, tuple)):
        raise TypeError(
            f"objects: expected a name, a set name, a path, a dict or a list of those, got "
            f"{type(objects).__name__} {objects!r}"
        )
    out: list[str | dict] = []
    for entry in objects:
        if isinstance(entry, os.PathLike):
            entry = os.fspath(entry)
        members = set_members(entry)
        if members is not None:
            out.extend(members)
        elif isinstance(entry, str):
            out.append(entry)
        elif isinstance(entry, Mapping):
            out.append({k: (os.fspath(v) if isinstance(v, os.PathLike) else v) for k, v in entry.items()})
        else:
            raise TypeError(
                f"objects: entries must be names, paths or user-object dicts (recorded in the file), "
                f"got {type(entry).__name__} {entry!r}"
            )
    if not out:
        raise ValueError("objects: expected at least one object")
    return out


@dataclass(frozen=True)
class CollectionPlan:
    """The scenes of a collection run and what each holds (pure bookkeeping, no simulation)."""

    object_names: tuple[str, ...]
    trials: int  # per object, on the base scenes
    trials_per_scene: int
    min_positives: int = 0
    balance_threshold: float = BALANCE_THRESHOLD
    max_extra_scenes: int = 0  # per object

    @property
    def num_objects(self) -> int:
        return len(self.object_names)

    @property
    def base_scenes(self) -> int:
        """Base scenes per object."""
        return math.ceil(self.trials / self.trials_per_scene)

    def object_of(self, index: int) -> int:
        """The position in ``object_names`` of scene ``index``'s object."""
        return index % self.num_objects

    def scene_number(self, index: int) -> int:
        """Scene ``index``'s number among its object's scenes."""
        return index // self.num_objects

    def index_of(self, obj: int, number: int) -> int:
        return number * self.num_objects + obj

    def is_extra(self, index: int) -> bool:
        return self.scene_number(index) >= self.base_scenes

    def trials_in(self, index: int) -> int:
        """Trials of scene ``index``: ``trials_per_scene``, the remainder for an object's last base scene."""
        if self.scene_number(index) == self.base_scenes - 1:
            return self.trials - (self.base_scenes - 1) * self.trials_per_scene
        return self.trials_per_scene

    def base_indices(self) -> list[int]:
        return list(range(self.base_scenes * self.num_objects))

    def max_items(self) -> int:
        """The most scenes a run of this plan collects: the base scenes and, with class balance on, every extra."""
        extras = self.max_extra_scenes if self.min_positives > 0 else 0
        return (self.base_scenes + extras) * self.num_objects

    def needs_extras(self, base_trials: int, base_successes: int) -> bool:
        """Whether an object with these base counts gets extra scenes."""
        return (
            self.min_positives > 0
            and self.max_extra_scenes > 0
            and base_successes < self.min_positives
            and base_successes < self.balance_threshold * base_trials
        )


def clutter_quasi_random() -> QuasiRandomPolicy:
    """The collector's policy on pile and packed scenes: the paper's quasi-random grasp in the box of one segmented
    object drawn uniformly, objects being the plain components of the height map (no ``split_jump``; why:
    docs/design/policies.md)."""
    return QuasiRandomPolicy(boxes="per_object")


def scene_seeds(seed: int, index: int) -> tuple[int, np.random.Generator]:
    """The env reset seed (int in [0, 2^63)) and the policy's generator of scene ``index``."""
    env_sequence, policy_sequence = np.random.SeedSequence([seed, index]).spawn(2)
    return reset_seed(env_sequence), np.random.default_rng(policy_sequence)


# ----------------------------------------------------------------------------------------------------
# Collecting one scene (the job of the workers of grasp_env.collection.workers)


@dataclass(frozen=True)
class SceneJob:
    """Collects any scene of a run: ``job(envs, (index, obj, num_trials))`` is scene ``index`` (of object
    ``obj``) and its trials. Picklable; shipped once to each worker, with its policy."""

    objects: tuple[Any, ...]  # normalised entries, one per object
    seed: int
    robot: str
    image_size: tuple[int, int]
    renderer: str
    policy: GraspPolicy
    layout: str = "single"
    num_objects: int = 1
    randomization: Any = None  # the env's randomization argument ("default" or a config mapping), None: nominal

    def env_kwargs(self) -> dict[str, Any]:
        """The env arguments recorded in the file (with all the run's objects)."""
        clutter = {} if self.layout == "single" else {"layout": self.layout, "num_objects": self.num_objects}
        return {
            "objects": list(self.objects),
            "robot": self.robot,
            "image_size": list(self.image_size),
            "renderer": self.renderer,
            **clutter,
            **({"randomization": self.randomization} if self.randomization is not None else {}),
        }

    def env_spec(self, obj: int) -> EnvSpec:
        """The env of object ``obj`` alone (one per object, kept by each worker across its scenes); for a pile or
        packed run, the env of all the objects (made anew for each scene)."""
        if self.layout != "single":
            return EnvSpec.of(QUALIFIED_ENV_ID, self.env_kwargs())
        return EnvSpec.of(QUALIFIED_ENV_ID, {**self.env_kwargs(), "objects": [self.objects[obj]]})

    def scene_record(self, observation: np.ndarray, info: Mapping[str, Any], env_seed: int) -> SceneRecord:
        """The stored record of a scene from its reset (a pile or packed scene is named by its layout, schema v2)."""
        common = dict(
            rgb=observation[..., :3].copy(),
            depth=info["depth"],
            mask=info["mask"],
            intrinsics=info["intrinsics"],
            extrinsics=info["extrinsics"],
            seed=env_seed,
            scene=info["scene"],
        )
        if self.layout == "single":
            return SceneRecord(**common, object_name=info["object"], object_pose=info["object_pose"])
        return SceneRecord(
            **common,
            object_name=self.layout,
            object_pose=np.full(7, np.nan),
            layout=self.layout,
            objects=tuple(info["objects"]),
            object_poses=info["object_poses"],
        )

    def __call__(self, envs: EnvCache, item: tuple[int, int, int]) -> tuple[SceneRecord, TrialTable]:
        index, obj, num_trials = item
        env_seed, rng = scene_seeds(self.seed, index)
        record: SceneRecord | None = None
        rows = []
        with envs.for_scene(self.env_spec(obj)) as env:  # a pile's own env: see EnvCache.for_scene
            _, info = env.reset(seed=env_seed)
            scene = info["scene"]
            for _ in range(num_trials):
                observation, info = env.reset(options={"scene": scene})
                if record is None:
                    record = self.scene_record(observation, info, env_seed)
                action = self.policy(observation, info, rng)
                _, _, _, _, outcome = env.step(action)
                rows.append(
                    {
                        "scene_index": index,
                        "pixel": outcome["pixel"],
                        "theta": outcome["theta"],
                        "action": action,
                        "success": outcome["is_success"],
                        "grasp_pose": outcome["grasp_pose"],
                        "failure_reason": outcome["failure_reason"],
                        "lift_height": outcome["lift_height"],
                    }
                )
        assert record is not None, "a scene has at least one trial"
        return record, TrialTable.from_rows(rows)


# ----------------------------------------------------------------------------------------------------
# The run


@dataclass
class _ObjectState:
    """Running counts of one object and the state of its extra scenes."""

    base_done: int = 0
    base_trials: int = 0
    base_successes: int = 0
    extras_active: bool = False
    extras_finished: bool = False
    extras_stored: int = 0
    extra_successes: int = 0
    next_extra: int = 0  # scene number of the next extra to dispatch
    in_flight: int = 0  # extras dispatched and not returned
    buffer: dict[int, tuple[SceneRecord, TrialTable]] = field(default_factory=dict)

    @property
    def successes(self) -> int:
        return self.base_successes + self.extra_successes


class CollectionResult(NamedTuple):
    """What :func:`collect` returns: the file and the run's summary (see :func:`format_collection_summary`)."""

    path: Path
    summary: dict[str, Any]


class _Run:
    """The scheduling of one collection run: base scenes, then extras in order where balance needs them."""

    def __init__(self, plan: CollectionPlan, writer: CollectionWriter, window: int) -> None:
        self.plan = plan
        self.writer = writer
        self.window = max(window, 1)  # extras of one object in flight at once
        self.progress: Progress | None = None  # once the resumed counts are known
        self.states = [_ObjectState() for _ in plan.object_names]
        self.pending = [i for i in plan.base_indices() if i not in writer.completed]
        self.pending.reverse()  # pop() from the end gives ascending indices
        self.trials_stored = 0
        self.successes_stored = 0
        self.new_trials = 0
        self.dropped_extra_trials = 0
        self._unwritten: list[tuple[int, SceneRecord, TrialTable]] = []  # accepted, not yet written
        self._restore(writer)

    def _restore(self, writer: CollectionWriter) -> None:
        """Counts of a resumed run from what the writer already holds."""
        stored = writer.stored_trials()  # sorted by scene index
        indices, starts = np.unique(stored.scene_index, return_index=True)
        ends = np.append(starts[1:], len(stored))
        for index, begin, end in zip(indices.tolist(), starts.tolist(), ends.tolist()):
            self._count(index, stored.select(slice(begin, end)), new=False)
        for obj in range(self.plan.num_objects):
            state = self.states[obj]
            state.next_extra = self.plan.base_scenes + state.extras_stored
            self._update_extras(obj)

    def _count(self, index: int, trials: TrialTable, new: bool) -> None:
        state = self.states[self.plan.object_of(index)]
        successes = int(trials.success.sum())
        if self.plan.is_extra(index):
            state.extras_stored += 1
            state.extra_successes += successes
        else:
            state.base_done += 1
            state.base_trials += len(trials)
            state.base_successes += successes
        self.trials_stored += len(trials)
        self.successes_stored += successes
        if new:
            self.new_trials += len(trials)
            if self.progress is not None:
                if self.plan.is_extra(index):
                    self.progress.add_total(len(trials))
                self.progress.set_note(f"success {self.successes_stored / self.trials_stored:.3f}")
                self.progress.update(len(trials))

    def _update_extras(self, obj: int) -> None:
        """Start or stop an object's extra scenes after its counts changed."""
        state, plan = self.states[obj], self.plan
        if state.extras_finished or state.base_done < plan.base_scenes:
            return
        if not state.extras_active:
            if not plan.needs_extras(state.base_trials, state.base_successes):
                state.extras_finished = True
                return
            state.extras_active = True
        if state.successes >= plan.min_positives or state.extras_stored >= plan.max_extra_scenes:
            state.extras_finished = True
            state.buffer.clear()

    def _store(self, index: int, scene: SceneRecord, trials: TrialTable) -> None:
        self._unwritten.append((index, scene, trials))
        self._count(index, trials, new=True)
        self._update_extras(self.plan.object_of(index))

    def write(self) -> None:
        """Store the scenes accepted since the last call, with one fsync (durable on return)."""
        self.writer.add_scenes(self._unwritten)
        self._unwritten.clear()

    def accept(self, index: int, result: tuple[SceneRecord, TrialTable]) -> None:
        """A scene came back: store it, or (an extra) hold it until the extras before it are stored."""
        scene, trials = result
        obj = self.plan.object_of(index)
        state = self.states[obj]
        if not self.plan.is_extra(index):
            self._store(index, scene, trials)
            return
        state.in_flight -= 1
        if state.extras_finished:
            self.dropped_extra_trials += len(trials)
            return
        state.buffer[self.plan.scene_number(index)] = (scene, trials)
        while not state.extras_finished:
            number = self.plan.base_scenes + state.extras_stored
            if number not in state.buffer:
                break
            self._store(self.plan.index_of(obj, number), *state.buffer.pop(number))

    def next_item(self) -> tuple[int, tuple[int, int, int], str] | None:
        """The next scene to collect as ``(index, (index, object, trials), label)`` (what
        :func:`grasp_env.collection.pool.drive` asks for), or None for now."""
        if self.pending:
            index = self.pending.pop()
            return self._item(index, self.plan.trials_in(index))
        for obj, state in enumerate(self.states):
            limit = self.plan.base_scenes + self.plan.max_extra_scenes
            if (
                state.extras_active
                and not state.extras_finished
                and state.in_flight < self.window
                and state.next_extra < limit
            ):
                index = self.plan.index_of(obj, state.next_extra)
                state.next_extra += 1
                state.in_flight += 1
                return self._item(index, self.plan.trials_per_scene)
        return None

    def _item(self, index: int, trials: int) -> tuple[int, tuple[int, int, int], str]:
        obj = self.plan.object_of(index)
        return index, (index, obj, trials), f"scene {index} (object {self.plan.object_names[obj]!r}, {trials} trials)"


def collect(
    path: str | os.PathLike,
    objects: str | Sequence[Any],
    spec: CollectionSpec | None = None,
    *,
    policy: GraspPolicy | None = None,
    progress: ShowProgress = True,
    snapshot_interval_s: float = 30.0,
    **spec_fields: Any,
) -> CollectionResult:
    """Collect (or resume collecting) a grasp dataset at ``path`` (docs/design/collection.md).

    :param objects: object names, set names, paths or user-object dicts (as for the env); scenes cycle through them.
    :param spec: trials, seed, robot, image size, class balance, renderer, workers and their backend
        (:class:`CollectionSpec`).
    :param spec_fields: fields of ``spec`` set by name (on the default spec when ``spec`` is None); ``trials``
        is accepted for ``trials_per_object``: ``collect(path, objects, trials=..., trials_per_scene=...,
        seed=..., workers=...)``.
    :param policy: the grasp policy (default: :class:`QuasiRandomPolicy()`); recorded in the file.
    :param progress: where the trials done, their rate, the time left and the running success ratio go
        (:func:`grasp_env.cli.open_progress`): True, stderr (a bar on a terminal, a line every 10-30 s
        otherwise); a callable, its lines; False, nowhere.
    :returns: the path and a summary (per object: scenes, trials, successes, ratios, what balance did; the
        scenes ``retried`` after a worker died; the ``pool``'s costs, :class:`grasp_env.collection.pool.DriveStats`).

    An existing file (or journal) made with other arguments raises CollectionMismatchError; one made with
    the same arguments is resumed. KeyboardInterrupt stops the workers, writes the complete scenes
    (``complete=False``) and is re-raised.
    """
    if "trials" in spec_fields:
        if "trials_per_object" in spec_fields:
            raise TypeError("collect: give trials or trials_per_object, not both")
        spec_fields["trials_per_object"] = spec_fields.pop("trials")
    unknown = set(spec_fields) - {f.name for f in dataclasses.fields(CollectionSpec)}
    if unknown:
        raise TypeError(
            f"collect: unknown arguments {sorted(unknown)}; CollectionSpec fields are "
            f"{[f.name for f in dataclasses.fields(CollectionSpec)]}"
        )
    spec = dataclasses.replace(spec or CollectionSpec(), **spec_fields)
    entries = normalise_objects(objects)
    keys = tuple(object_key(obj) for obj in resolve_objects(entries))  # as the env's info["object"] names them
    names = keys if spec.layout == "single" else (spec.layout,)  # a clutter run's one "object" is its layout
    check_choice("robot", spec.robot, sorted(ROBOTS))
    check_choice("renderer", spec.renderer, sorted(RENDERERS))
    trials, trials_per_scene, workers = spec.trials_per_object, spec.trials_per_scene, spec.workers
    height, width = spec.image_shape
    if policy is None:
        policy = QuasiRandomPolicy() if spec.layout == "single" else clutter_quasi_random()
    job = SceneJob(
        objects=tuple(entries),
        seed=spec.seed,
        robot=spec.robot,
        image_size=(height, width),
        renderer=spec.renderer,
        policy=policy,
        layout=spec.layout,
        num_objects=spec.num_objects,
        randomization=spec.randomization,
    )
    plan = CollectionPlan(
        object_names=names,
        trials=trials,
        trials_per_scene=trials_per_scene,
        min_positives=spec.min_positives,
        balance_threshold=float(spec.balance_threshold),
        max_extra_scenes=spec.extra_scene_cap,
    )
    attrs = {
        "env_id": ENV_ID,
        "env_kwargs": job.env_kwargs(),
        "renderer": spec.renderer,
        "image_height": height,
        "image_width": width,
    }
    collection = {
        "objects": list(names),
        "trials": trials,
        "trials_per_scene": trials_per_scene,
        "seed": spec.seed,
        "policy": policy.describe(),
        "min_positives": spec.min_positives,
        "balance_threshold": float(spec.balance_threshold),
        "max_extra_scenes": spec.extra_scene_cap,
        "scenes": "scene i: objects[i % len(objects)], env reset seed and policy rng from "
        "SeedSequence([seed, i]).spawn(2); every trial on the replayed scene",
    }
    if spec.layout != "single":
        collection.update(
            layout=spec.layout,
            num_objects=spec.num_objects,
            scene_objects=list(keys),
            scenes=f"scene i: {spec.num_objects} objects drawn from scene_objects in a {spec.layout}, "
            "env reset seed and policy rng from SeedSequence([seed, i]).spawn(2); every trial "
            "on the replayed scene",
        )
    start = time.monotonic()
    # The pool first: a cluster that cannot be reached (or workers that cannot start) leaves no file behind.
    with (
        open_pool(workers, spec.backend, spec.address, items=plan.max_items()) as pool,
        CollectionWriter(path, attrs, collection, snapshot_interval_s=snapshot_interval_s) as writer,
    ):
        run = _Run(plan, writer, window=workers)
        resumed_scenes = len(writer.completed)
        extra_trials = sum(state.extras_stored for state in run.states) * trials_per_scene
        with open_progress(
            trials * len(names) + extra_trials, Path(path).name, "trial", progress, initial=run.trials_stored
        ) as run.progress:
            stats = drive(pool, job, run.next_item, run.accept, run.write)
            retries = [r.to_dict() for r in pool.retries]
    elapsed = time.monotonic() - start
    summary = summarize_collection(Path(path), plan, run.states)
    summary.update(
        elapsed_s=elapsed,
        new_trials=run.new_trials,
        resumed_scenes=resumed_scenes,
        trials_per_s=run.new_trials / elapsed if elapsed > 0 else float("nan"),
        dropped_extra_trials=run.dropped_extra_trials,
        workers=pool.workers,
        backend=spec.backend,
        retried=retries,
        pool=stats.to_dict(),
    )
    return CollectionResult(Path(path), summary)


# ----------------------------------------------------------------------------------------------------
# Summary


def _balance_note(plan: CollectionPlan, state: _ObjectState) -> str:
    ratio = state.base_successes / state.base_trials if state.base_trials else float("nan")
    if state.extras_stored:
        reached = state.successes >= plan.min_positives
        how = "reached" if reached else f"stopped at the cap of {plan.max_extra_scenes} extra scenes, short of"
        return (
            f"ratio {ratio:.3f} < {plan.balance_threshold:g}: {state.extras_stored} extra scenes "
            f"({state.extras_stored * plan.trials_per_scene} trials) collected; {how} min_positives="
            f"{plan.min_positives} ({state.successes} positives)"
        )
    if ratio < plan.balance_threshold:
        if plan.min_positives == 0:
            return f"ratio {ratio:.3f} < {plan.balance_threshold:g} and min_positives=0: nothing done"
        if state.base_successes >= plan.min_positives:
            return (
                f"ratio {ratio:.3f} < {plan.balance_threshold:g}, but {state.base_successes} >= "
                f"min_positives={plan.min_positives} positives: nothing needed"
            )
        if plan.max_extra_scenes == 0:
            return f"ratio {ratio:.3f} < {plan.balance_threshold:g} and max_extra_scenes=0: nothing done"
    return "not needed"


def summarize_collection(path: Path, plan: CollectionPlan, states: Sequence[_ObjectState]) -> dict[str, Any]:
    """Per object and in total: scenes, trials, successes, success ratios (base scenes and all), balance,
    failure reasons."""
    per_object = {}
    for obj, name in enumerate(plan.object_names):
        state = states[obj]
        extra_trials = state.extras_stored * plan.trials_per_scene
        trials = state.base_trials + extra_trials
        per_object[name] = {
            "scenes": state.base_done + state.extras_stored,
            "trials": trials,
            "successes": state.successes,
            "success_ratio": state.successes / trials if trials else float("nan"),
            "base_trials": state.base_trials,
            "base_successes": state.base_successes,
            "base_success_ratio": state.base_successes / state.base_trials if state.base_trials else float("nan"),
            "extra_scenes": state.extras_stored,
            "extra_trials": extra_trials,
            "balance": _balance_note(plan, state),
        }
    with GraspDataset(path) as ds:
        num_scenes, num_trials = ds.num_scenes, ds.num_trials
        table = ds.trials()
        successes = int(table.success.sum())
        object_of_trial = ds.object_names[table.scene_index]
    for name, row in per_object.items():
        reasons, counts = np.unique(table.failure_reason[object_of_trial == name], return_counts=True)
        row["failure_reasons"] = dict(zip(reasons.tolist(), counts.tolist()))
    size = path.stat().st_size
    return {
        "path": str(path),
        "scenes": num_scenes,
        "trials": num_trials,
        "successes": successes,
        "success_ratio": successes / num_trials if num_trials else float("nan"),
        "bytes": size,
        "bytes_per_1000_trials": size / num_trials * 1000 if num_trials else float("nan"),
        "objects": per_object,
    }


def format_collection_summary(summary: Mapping[str, Any]) -> str:
    """The summary of :func:`collect` as readable text."""
    lines = [
        f"{summary['path']}: {summary['scenes']} scenes, {summary['trials']} trials, success ratio "
        f"{summary['success_ratio']:.3f}, {summary['bytes'] / 1e6:.2f} MB "
        f"({summary['bytes_per_1000_trials'] / 1e6:.3f} MB per 1000 trials)",
    ]
    if "elapsed_s" in summary:
        lines.append(
            f"this run: {summary['new_trials']} new trials in {summary['elapsed_s']:.1f} s "
            f"({summary['trials_per_s']:.1f} trials/s, {summary['workers']} workers, backend "
            f"{summary['backend']}); "
            f"{summary['resumed_scenes']} scenes were already stored"
        )
    for row in summary.get("retried", []):
        lines.append(f"retried: {row['item']}: {row['reason']}")
    lines.append(f"{'object':<18} {'scenes':>6} {'trials':>6} {'succ':>5} {'ratio':>6} {'base ratio':>10}  balance")
    for name, row in summary["objects"].items():
        lines.append(
            f"{name:<18} {row['scenes']:>6} {row['trials']:>6} {row['successes']:>5} "
            f"{row['success_ratio']:>6.3f} {row['base_success_ratio']:>10.3f}  {row['balance']}"
        )
    return "\n".join(lines)
