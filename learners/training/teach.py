"""Teaching a trained GraspNet new objects from its checkpoint alone: collect, continue, evaluate before and after.

:func:`teach` is the whole flow of ``scripts/teach.py`` in an output folder of its own: collect quasi-random trials
of the new objects, evaluate the checkpoint on held-out scenes of the new and old objects, continue it with one
continual task in its own settings, evaluate again, and write ``teach.md``, ``scores.json`` and ``checkpoint.pt``.
An unfinished run of the same request is resumed; any other non-empty folder is refused unless ``overwrite``.
The steps in full: docs/design/teaching.md.
"""

from __future__ import annotations

import json
import os
import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import learners.evaluation.closed_loop as ev
from grasp_env.collection.spec import CollectFn, CollectionSpec
from grasp_env.config import load_config
from grasp_env.errors import UserError
from grasp_env.tables import interval_cell, markdown_table
from grasp_env.validate import check_int
from learners.continual.strategies import CHOSEN_STRATEGY, build_strategy, describe_continual, uses_replay
from learners.model.checkpoint import (
    Checkpoint,
    TaskRecord,
    load_checkpoint,
    load_model,
    trained_datasets,
    trained_objects,
)
from learners.training.checks import TRAINING_OUTPUTS, OutputDirError, remove_outputs, store_env_kwargs
from learners.training.sequence_config import SequenceConfig, single_task_values
from learners.training.train import check_sequence_data, run_sequence

#: The store of the new objects' trials, inside the output folder.
STORE = Path("data") / "grasps.h5"
#: What :func:`teach` writes into its output folder (``overwrite`` removes these and nothing else).
TEACH_OUTPUTS = ("teach.json", "data", "scores.json", "teach.md", *TRAINING_OUTPUTS)


class TeachError(UserError):
    """A teaching request that cannot be carried out as given (e.g. an old object whose file is unknown)."""


@dataclass(frozen=True)
class TeachSpec:
    """One teaching request.

    :param checkpoint: the GraspNet checkpoint to teach (``learners.training.train``).
    :param objects: the new objects: ``.obj``/``.urdf`` paths, generated or built-in names, sets or families.
    :param output_dir: the folder of this run (store, new checkpoint, scores).
    :param trials: quasi-random trials collected per new object.
    :param trials_per_scene: trials on each collected scene.
    :param seed: the collection's seed.
    :param scenes: held-out scenes per object (new and old) in each evaluation.
    :param proposals: k, the proposals tried per held-out scene.
    :param eval_seed: the evaluation seed (held-out scenes).
    :param robot: the env's robot for collection and evaluation; None: the robot of the checkpoint's first
        training store that can be read, else ``gripper``.
    :param old_objects: the old objects to evaluate, as entries; None: the checkpoint's objects (a user object's
        file is found through the env arguments recorded in its training store).
    :param epochs: epochs of the continual task; None: the checkpoint's last continual task's.
    :param overrides: training-config overrides (``"train.lr=0.0005"`` or ``(key, value)``), applied last.
    :param symmetries: average the network's outputs over the image's 8 symmetries in both evaluations.
    :param min_distance_px: distinct proposals: drop one within this many pixels of a better one (and turned
        by less than ``min_angle_deg`` from it); 0: the k most confident cells.
    :param min_angle_deg: see ``min_distance_px``; None: distance alone.
    :param workers: env workers for collection and evaluation (0: in this process); not part of the request.
    :param randomization: the env's domain randomization for collection and evaluation (``"default"`` or a config
        mapping, :func:`grasp_env.sim.randomization.randomization_argument`); None: nominal.
    :param continual: the continual method of the new task, a sequence config's ``continual`` section (default:
        :data:`learners.continual.strategies.CHOSEN_STRATEGY`); None: the checkpoint's own (its online EWC, or the
        strategy its run named). Replay draws the old objects' scenes from the checkpoint's training stores.
    """

    checkpoint: str
    objects: tuple[str, ...]
    output_dir: str
    trials: int = 300
    trials_per_scene: int = 10
    seed: int = 0
    scenes: int = 20
    proposals: int = ev.MAX_PROPOSALS
    eval_seed: int = 1
    robot: str | None = None
    old_objects: tuple[str, ...] | None = None
    epochs: int | None = None
    overrides: tuple[Any, ...] = ()
    symmetries: bool = False
    min_distance_px: float = 0.0
    min_angle_deg: float | None = None
    workers: int = 2
    randomization: Any = None
    continual: Mapping[str, Any] | None = field(default_factory=lambda: dict(CHOSEN_STRATEGY))

    def __post_init__(self) -> None:
        if not self.objects:
            raise ValueError("objects: name at least one new object")
        for name in ("trials", "trials_per_scene", "scenes", "proposals"):
            check_int(name, getattr(self, name), 1)
        for name in ("seed", "eval_seed", "workers"):
            check_int(name, getattr(self, name), 0)
        if self.epochs is not None:
            check_int("epochs", self.epochs, 0)
        self.proposal_options()
        if self.continual is not None:
            build_strategy(self.continual)  # an unknown strategy or hyper-parameter, named

    def proposal_options(self) -> dict[str, Any]:
        """The proposal keyword arguments of :func:`learners.evaluation.closed_loop.evaluate_network` for both
        evaluations."""
        return ev.proposal_options(self.symmetries, self.min_distance_px, self.min_angle_deg)

    def request(self) -> dict[str, Any]:
        """What shapes the run's results, JSON-able (all but the folder and ``workers``; the checkpoint's path made
        absolute): a rerun resumes only the same request."""
        values = asdict(self)
        del values["workers"], values["output_dir"]
        values["checkpoint"] = os.path.abspath(self.checkpoint)
        values["overrides"] = [list(o) if isinstance(o, (tuple, list)) else o for o in self.overrides]
        return json.loads(json.dumps(values))


@dataclass
class TeachResult:
    """What :func:`teach` measured: the new checkpoint, the new and old objects' keys, the scores before and after
    (:func:`learners.evaluation.closed_loop.per_object_scores` tables) and the table as markdown."""

    checkpoint: Path
    new_objects: list[str]
    old_objects: list[str]
    before: dict[str, Any]
    after: dict[str, Any]
    table: str
    notes: list[str] = field(default_factory=list)


def teach(
    spec: TeachSpec,
    collect: CollectFn,
    *,
    overwrite: bool = False,
    progress: bool = True,
    log: Callable[[str], None] = print,
) -> TeachResult:
    """Teach ``spec.checkpoint`` the objects ``spec.objects`` (docs/design/teaching.md) with the collector
    ``collect`` (``grasp_env.collection.collector.collect``); ``log`` is told each step."""
    state = load_checkpoint(spec.checkpoint)
    model = load_model(state)
    check_replay_stores(spec, state)
    (new_entries, new_keys), (old_entries, old_keys) = teaching_objects(spec, state)
    robot = spec.robot or checkpoint_robot(state.history)
    request = {**spec.request(), "object_keys": new_keys}  # a user object however its path is spelled
    output = claim_teach_dir(Path(spec.output_dir), request, overwrite, log)

    store = output / STORE
    store.parent.mkdir(parents=True, exist_ok=True)
    height = model.config.image_size[0]
    log(f"collecting {spec.trials} quasi-random trials of each of {new_keys} into {store} ...")
    collected = collect(
        store,
        new_entries,
        CollectionSpec(
            trials_per_object=spec.trials,
            trials_per_scene=spec.trials_per_scene,
            seed=spec.seed,
            robot=robot,
            image_size=model.config.image_size,
            workers=spec.workers,
            randomization=spec.randomization,
        ),
        progress=progress,
    )
    config = teaching_config(spec, new_keys, store, output, progress)
    check_sequence_data(config)  # e.g. no successful trial of a new object: refused before anything is evaluated
    env_kwargs: dict[str, Any] = {"robot": robot, "image_size": height}
    if spec.randomization is not None:
        env_kwargs["randomization"] = spec.randomization
    scenes = ev.make_heldout_scenes(new_entries + old_entries, spec.scenes, spec.eval_seed, env_kwargs)
    recorded = trained_datasets(state.history)
    training = [p for p in recorded if Path(p).is_file()]
    disjoint = ev.check_heldout_against_training(scenes, [*training, str(store)])
    notes = [continual_note(spec, state)]
    if len(training) < len(recorded):
        notes.append(
            "some of the checkpoint's training stores were not found here: the held-out scenes were "
            "checked against the others and the new store only"
        )
    objects = [*new_keys, *old_keys]
    with ev.TrialRunner({**env_kwargs, "objects": new_entries + old_entries}, spec.workers) as runner:
        log(f"evaluating the checkpoint on {spec.scenes} held-out scenes of each of {len(objects)} objects ...")
        options = spec.proposal_options()
        before = ev.per_object_scores(
            ev.evaluate_network(runner, model, scenes, spec.proposals, **options), spec.proposals, objects
        )
        log("continuing from the checkpoint on the new objects' data ...")
        checkpoint = run_sequence(config, overwrite=True)
        log("evaluating the new checkpoint on the same scenes ...")
        after_model = load_model(checkpoint)
        after = ev.per_object_scores(
            ev.evaluate_network(runner, after_model, scenes, spec.proposals, **options), spec.proposals, objects
        )
    table = "\n".join(before_after_table(before, after, new_keys, old_keys, spec.proposals))
    result = TeachResult(checkpoint, new_keys, old_keys, before, after, table, notes)
    write_results(output, spec, request, result, collected.summary, disjoint)
    return result


def check_replay_stores(spec: TeachSpec, state: Checkpoint) -> None:
    """Refuse, before anything is collected, a replay method whose old scenes cannot be read: replay draws them
    from the checkpoint's training stores (:func:`learners.model.checkpoint.trained_datasets`)."""
    if spec.continual is None or not uses_replay(spec.continual):
        return
    recorded = trained_datasets(state.history)
    missing = [p for p in recorded if not Path(p).is_file()]
    if missing or not recorded:
        raise TeachError(
            f"continual: {spec.continual['strategy']!r} replays the checkpoint's training scenes, but its stores "
            f"are not found here ({missing or 'none recorded'}); copy them back, or teach without replay "
            "(continual=None / --strategy checkpoint: the checkpoint's own method, or --strategy ewc)"
        )


def continual_note(spec: TeachSpec, state: Checkpoint) -> str:
    """The report's line on the new task's continual method."""
    if spec.continual is not None:
        return f"continual method: {describe_continual(spec.continual)}"
    recorded = state.train_config.get("continual")
    if recorded:
        return f"continual method: the checkpoint's own, {describe_continual(recorded)}"
    return "online EWC from the checkpoint: " + (
        f"the Fisher of {state.ewc.num_tasks} earlier tasks" if state.ewc is not None else "none recorded (no penalty)"
    )


def teaching_objects(
    spec: TeachSpec, state: Checkpoint
) -> tuple[tuple[list[Any], list[str]], tuple[list[Any], list[str]]]:
    """``((new entries, new keys), (old entries, old keys))``: the new objects of ``spec`` for the collector and
    the env, and the old ones to evaluate (``spec.old_objects``, else the checkpoint's objects that are not new)."""
    from grasp_env.objects import object_keys

    new_entries = user_entries(spec.objects)
    new_keys = object_keys(new_entries)
    if spec.old_objects is not None:
        old_entries = user_entries(spec.old_objects)
        return (new_entries, new_keys), (old_entries, object_keys(old_entries))
    old_keys = [key for key in checkpoint_objects(state.history) if key not in new_keys]
    return (new_entries, new_keys), (old_object_entries(old_keys, state), old_keys)


def user_entries(entries: Sequence[str]) -> list[str]:
    """The new objects' entries for the collector: sets and families expanded, a user file's path made absolute
    (the store records it as given, so a later run can find the file from anywhere)."""
    from grasp_env.objects import set_members

    out: list[str] = []
    for entry in entries:
        members = set_members(entry)
        if members is not None:
            out += members
        elif str(entry).lower().endswith((".obj", ".urdf")):
            out.append(os.path.abspath(os.path.expanduser(str(entry))))
        else:
            out.append(str(entry))
    return list(dict.fromkeys(out))


def checkpoint_objects(history: Sequence[TaskRecord]) -> list[str]:
    """The objects (stable keys) a checkpoint was trained on, in the order its tasks first taught them."""
    return trained_objects(history)


def old_object_entries(keys: Sequence[str], state: Checkpoint) -> list[Any]:
    """An entry the env resolves for each old object key: a built-in or generated name as it is; a user object
    through the object entries its training stores recorded (:func:`recorded_object_entries`). TeachError for one
    not found."""
    from grasp_env.objects import is_generated_name, object_names

    known = set(object_names())
    recorded = recorded_object_entries(state.history)
    entries, missing = [], []
    for key in keys:
        if key in known or is_generated_name(key):
            entries.append(key)
        elif key in recorded:
            entries.append(recorded[key])
        else:
            missing.append(key)
    if missing:
        raise TeachError(
            f"the checkpoint's objects {missing} are neither built-in nor generated, and no file that "
            "its training stores recorded is found unchanged for them: give the old objects to "
            "evaluate with --old-objects (their .obj/.urdf paths and names)"
        )
    return entries


def recorded_object_entries(history: Sequence[TaskRecord]) -> dict[str, Any]:
    """Stable key -> object entry, for the user objects whose entries ``history`` records (:func:`recorded_env_kwargs`)
    and whose files are still there unchanged (an entry recorded as a relative path is tried from here)."""
    from grasp_env.objects import object_key

    found: dict[str, Any] = {}
    for entry in _stored_env_entries(history):
        if isinstance(entry, str) and not entry.lower().endswith((".obj", ".urdf")):
            continue
        try:
            found.setdefault(object_key(entry), entry)
        except (ValueError, OSError):
            continue  # moved, edited or deleted since: it is not the object trained on
    return found


def checkpoint_robot(history: Sequence[TaskRecord]) -> str:
    """The robot of the checkpoint's training data (the first recorded), else ``gripper``."""
    for env_kwargs in recorded_env_kwargs(history):
        if env_kwargs.get("robot"):
            return str(env_kwargs["robot"])
    return "gripper"


def recorded_env_kwargs(history: Sequence[TaskRecord]) -> list[Mapping[str, Any]]:
    """The env arguments of the stores each task of ``history`` was trained on: as the checkpoint records them
    (``env_kwargs``), or for a checkpoint written before it did, read from those stores still found here."""
    return [
        kwargs
        for record in history
        for kwargs in (record.env_kwargs if record.env_kwargs is not None else store_env_kwargs(record.datasets or ()))
    ]


def _stored_env_entries(history: Sequence[TaskRecord]) -> list[Any]:
    return [entry for kwargs in recorded_env_kwargs(history) for entry in kwargs.get("objects", [])]


def claim_teach_dir(
    path: Path, request: Mapping[str, Any], overwrite: bool, log: Callable[[str], None] = print
) -> Path:
    """The run's folder, created, with the request in ``teach.json``. An absent or empty folder is used; one whose
    ``teach.json`` is this request and which holds no ``scores.json`` yet is resumed; any other non-empty one is
    refused with OutputDirError unless ``overwrite``, which removes :data:`TEACH_OUTPUTS` and leaves other files."""
    if path.exists() and not path.is_dir():
        raise OutputDirError(f"output folder {path} is a file; give a folder")
    held = sorted(p.name + ("/" if p.is_dir() else "") for p in path.iterdir()) if path.is_dir() else []
    record = path / "teach.json"
    if held and not overwrite:
        previous = json.loads(record.read_text()) if record.is_file() else None
        if previous == dict(request) and not (path / "scores.json").exists():
            log(f"resuming the unfinished teaching run in {path}")
            return path
        what = (
            "a finished teaching run"
            if (path / "scores.json").exists()
            else "a teaching run of another request"
            if previous is not None
            else "other files"
        )
        shown = ", ".join(held[:6]) + (", ..." if len(held) > 6 else "")
        raise OutputDirError(
            f"output folder {path} already holds {what} ({shown}); refusing to replace it: give "
            "another --output-dir, or pass --overwrite to replace what teaching wrote there"
        )
    if overwrite:
        remove_outputs(path, TEACH_OUTPUTS)
    path.mkdir(parents=True, exist_ok=True)
    record.write_text(json.dumps(dict(request), indent=1))
    return path


def teaching_config(
    spec: TeachSpec, new_keys: Sequence[str], store: Path, output: Path, progress: bool
) -> SequenceConfig:
    """The one-task continual sequence from the checkpoint on the new store, in the checkpoint's own settings
    (:func:`learners.training.sequence_config.single_task_values`) with ``spec.continual`` (when given) and
    ``spec.overrides`` last."""
    name = "teach_" + re.sub(r"[^\w.-]+", "_", "_".join(key.split("@")[0] for key in new_keys))[:60]
    values = single_task_values("continual", name, list(new_keys), spec.epochs, spec.checkpoint)
    if spec.continual is not None:
        values.pop("ewc", None)
        values["continual"] = dict(spec.continual)
    overrides = [
        ("data.paths", [str(store)]),
        ("data.pattern", None),
        ("output_dir", str(output)),
        ("train.progress", progress),
        *spec.overrides,
    ]
    return load_config(SequenceConfig, None, overrides, values=values)


def _cell(row: Mapping[str, Any], k: int) -> str:
    return interval_cell(row["success_at"][k - 1], *row["ci95"][k - 1])


def before_after_table(
    before: Mapping[str, Any], after: Mapping[str, Any], new: Sequence[str], old: Sequence[str], k: int
) -> list[str]:
    """Markdown rows: per object (new, then old) success@1 and success@k before and after (95% Wilson intervals),
    and the mean over the new and over the old objects."""
    ks = sorted({1, k})
    header = ["object", "", "scenes", *(f"s@{i} {when}" for i in ks for when in ("before", "after"))]
    rows = [
        [name, role, before[name]["n"], *(_cell(table[name], i) for i in ks for table in (before, after))]
        for role, names in (("new", new), ("old", old))
        for name in names
    ]
    rows += [
        [
            f"**mean ({role}, {len(names)})**",
            "",
            sum(before[n]["n"] for n in names),
            *(f"{ev.mean_success_at(table, i, names):.3f}" for i in ks for table in (before, after)),
        ]
        for role, names in (("new", new), ("old", old))
        if names
    ]
    return markdown_table(header, rows)


def write_results(
    output: Path,
    spec: TeachSpec,
    request: Mapping[str, Any],
    result: TeachResult,
    collection: Mapping[str, Any],
    disjoint: Mapping[str, Any],
) -> None:
    """``teach.md`` (the table and notes) and ``scores.json`` (request, objects, both score tables, the collection
    summary, the disjointness counts); ``scores.json`` last, since it marks the run finished."""
    text = [
        f"# Teaching {', '.join(result.new_objects)} to {spec.checkpoint}",
        "",
        f"{spec.trials} quasi-random trials per new object; {spec.scenes} held-out scenes per object (evaluation "
        f"seed {spec.eval_seed}), top-{spec.proposals}{proposal_note(spec)}; 95% Wilson intervals. New checkpoint: "
        f"{result.checkpoint}",
        "",
        result.table,
        "",
        *[f"- {note}" for note in result.notes],
    ]
    (output / "teach.md").write_text("\n".join(text) + "\n")
    scores = {
        "request": dict(request),
        "checkpoint": str(result.checkpoint),
        "new_objects": result.new_objects,
        "old_objects": result.old_objects,
        "before": result.before,
        "after": result.after,
        "collection": collection,
        "disjoint": dict(disjoint),
        "notes": result.notes,
    }
    tmp = output / "scores.json.tmp"
    tmp.write_text(json.dumps(scores, indent=1, default=str))
    tmp.replace(output / "scores.json")


def proposal_note(spec: TeachSpec) -> str:
    """How the proposals were ranked, for the report line (empty for the paper's plain top-k)."""
    parts = ["test-time symmetries"] if spec.symmetries else []
    if spec.min_distance_px > 0.0:
        angle = "" if spec.min_angle_deg is None else f", {spec.min_angle_deg:g} degrees"
        parts.append(f"distinct proposals ({spec.min_distance_px:g} px{angle})")
    return f" ({', '.join(parts)})" if parts else ""
