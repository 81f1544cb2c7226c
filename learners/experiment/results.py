"""A run's results (:class:`RunResults`) and their on-disk form, ``results.json``: the one place that maps the
typed results to JSON keys and back.

The mapping is generic: a dataclass is a JSON object of its fields in declaration order (a field whose
default is None is left out while it is None), a mapping an object (int keys as strings), a tuple or list an
array, a float that is not finite null (read back as NaN where a float is declared), a scene outcome
:meth:`learners.evaluation.closed_loop.SceneOutcome.to_dict`, the configuration :meth:`ExperimentConfig.to_dict`.
Payloads declared ``Any`` (other packages' mappings: score tables, summaries, histories) are written as they
are and read back with every null as NaN; a null where None is declared (``X | None``) stays None. The methods
are the one exception to field-by-field: ``RunResults.methods`` is written as the four objects ``methods``
(score tables), ``outcomes``, ``continual`` and ``training``, each keyed by method.
"""

from __future__ import annotations

import dataclasses
import json
import math
import types
import typing
from collections.abc import Mapping
from collections.abc import Mapping as AbcMapping
from collections.abc import Sequence as AbcSequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Union

import numpy as np

import learners.evaluation.closed_loop as ev
from learners.experiment.config import ExperimentConfig
from learners.experiment.pictures import PicturesResult
from learners.experiment.records import MethodResult, Observation, Target
from learners.experiment.run_comparison import ComparedRun, Comparison
from learners.experiment.stages.arm_check import ArmCheckResult
from learners.experiment.stages.clutter import ClutterResult
from learners.experiment.stages.data import DataResult, HeldOutResult
from learners.experiment.stages.feature_sources import FeatureSourcesResult
from learners.experiment.stages.generated import GeneratedResult
from learners.experiment.stages.robustness import RobustnessResult

#: The parts of a method written as objects of their own, keyed by method (``methods`` holds the tables).
METHOD_PARTS = ("outcomes", "continual", "training")


@dataclass(frozen=True)
class MachineRecord:
    """:param start: the machine at the run's start (:func:`learners.experiment.provenance.machine`).
    :param end: the machine at its end."""

    start: Mapping[str, Any]
    end: Mapping[str, Any]


@dataclass(frozen=True)
class RunResults:
    """Everything a run measured, in the order ``results.json`` holds it.

    :param name: the run's name.
    :param preset: its preset (None: a config file's run).
    :param started: its start, ISO 8601 UTC.
    :param config: its configuration.
    :param versions: the packages' versions and the git commit (:func:`learners.experiment.provenance.versions`).
    :param command: the command line.
    :param data: the stores.
    :param heldout: the held-out scenes.
    :param methods: method -> its evaluation on the held-out scenes, in run order.
    :param arm_check: the UR-10 arm check (None: not run).
    :param generated: the zero-shot scores on generated objects (None: not run).
    :param clutter: the clearing benchmark (None: not run).
    :param robustness: the networks under domain randomization (None: not run).
    :param feature_sources: the feature-source comparison (None: not run).
    :param pictures: the feature pictures (None: not drawn).
    :param trials_executed_in_evaluation: grasp trials run by every evaluation.
    :param evaluation_retried: the scenes run again after a worker died
        (:meth:`learners.evaluation.closed_loop.TrialRunner.retries`).
    :param timings: stage -> its wall time (s).
    :param wall_time_s: the run's wall time before the report (s).
    :param machine: the machine at the start and the end.
    :param comparison: the comparison with other runs (None: none).
    :param targets: the figures to reach (:mod:`learners.experiment.findings`).
    :param paper_observations: the paper's findings checked.
    :param deviations: where the setup differs from the paper's.
    :param figures: figure name -> its file in the run's folder.
    """

    name: str
    preset: str | None
    started: str
    config: ExperimentConfig
    versions: Mapping[str, str]
    command: tuple[str, ...]
    data: DataResult
    heldout: HeldOutResult
    methods: Mapping[str, MethodResult]
    arm_check: ArmCheckResult | None = None
    generated: GeneratedResult | None = None
    clutter: ClutterResult | None = None
    robustness: RobustnessResult | None = None
    feature_sources: FeatureSourcesResult | None = None
    pictures: PicturesResult | None = None
    trials_executed_in_evaluation: int = 0
    evaluation_retried: tuple[Mapping[str, Any], ...] = ()
    timings: Mapping[str, float] = field(default_factory=dict)
    wall_time_s: float = math.nan
    machine: MachineRecord = field(default_factory=lambda: MachineRecord({}, {}))
    comparison: Comparison | None = None
    targets: tuple[Target, ...] = ()
    paper_observations: tuple[Observation, ...] = ()
    deviations: tuple[str, ...] = ()
    figures: Mapping[str, str] = field(default_factory=dict)

    def compared(self) -> ComparedRun:
        """:returns: what :func:`learners.experiment.run_comparison.compare_runs` reads of this run."""
        return ComparedRun(
            self.name,
            self.preset,
            self.config.evaluation.proposals,
            self.config.data.image_size,
            self.heldout.seeds,
            {label: m.table for label, m in self.methods.items()},
        )


# ----------------------------------------------------------------------------------------------------
# To JSON


def to_json(value: Any) -> Any:
    """:param value: typed results or any part of them.
    :returns: their JSON-able form (see the module docstring)."""
    if isinstance(value, RunResults):
        return _results_to_json(value)
    if isinstance(value, ExperimentConfig):
        return to_json(value.to_dict())
    if isinstance(value, ev.SceneOutcome):
        return value.to_dict()
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {
            f.name: to_json(getattr(value, f.name))
            for f in dataclasses.fields(value)
            if not (f.default is None and getattr(value, f.name) is None)
        }
    if isinstance(value, AbcMapping):
        return {str(k): to_json(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [to_json(v) for v in value]
    if isinstance(value, (np.floating, float)):
        return float(value) if math.isfinite(value) else None
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, Path):
        return str(value)
    return value


def _results_to_json(results: RunResults) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for f in dataclasses.fields(results):
        value = getattr(results, f.name)
        if f.name == "methods":
            out["methods"] = {label: to_json(m.table) for label, m in value.items()}
            for part in METHOD_PARTS:
                out[part] = {
                    label: to_json(getattr(m, part)) for label, m in value.items() if getattr(m, part) is not None
                }
        elif not (f.default is None and value is None):
            out[f.name] = to_json(value)
    return out


def write_results(results: RunResults, run_dir: str | Path) -> Path:
    """:param results: a run's results.
    :param run_dir: its folder.
    :returns: the ``results.json`` written there."""
    path = Path(run_dir) / "results.json"
    with open(path, "w") as f:
        json.dump(to_json(results), f, indent=1)
    return path


# ----------------------------------------------------------------------------------------------------
# From JSON


def from_json(stored: Mapping[str, Any]) -> RunResults:
    """:param stored: a parsed ``results.json``.
    :returns: the typed results.
    :raises ValueError: for a missing or unknown key or a value of the wrong shape, naming where it is."""
    if not isinstance(stored, AbcMapping):
        raise ValueError(f"results: expected a mapping, got {type(stored).__name__}")
    stored = dict(stored)
    tables = stored.pop("methods", {})
    parts = {part: stored.pop(part, {}) for part in METHOD_PARTS}
    for part, by_method in parts.items():
        unknown = sorted(set(by_method) - set(tables))
        if unknown:
            raise ValueError(f"results.{part}: methods {unknown} have no entry in results.methods")
    hints = _hints(MethodResult)
    methods = {
        label: MethodResult(
            _raw(table),
            **{
                part: _load(hints[part], parts[part][label], f"results.{part}.{label}")
                for part in METHOD_PARTS
                if label in parts[part]
            },
        )
        for label, table in tables.items()
    }
    return _load_dataclass(RunResults, stored, "results", methods=methods)


def read_results(run_dir: str | Path) -> RunResults:
    """:param run_dir: a finished run's folder.
    :returns: its ``results.json``, typed.
    :raises FileNotFoundError: when it has none.
    :raises ValueError: when it does not hold a run's results."""
    with open(Path(run_dir) / "results.json") as f:
        return from_json(json.load(f))


def _hints(cls: type) -> dict[str, Any]:
    return typing.get_type_hints(cls)


def _load_dataclass(cls: type, value: Any, where: str, **given: Any) -> Any:
    if not isinstance(value, AbcMapping):
        raise ValueError(f"{where}: expected a mapping, got {type(value).__name__}")
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(value) - set(fields))
    if unknown:
        raise ValueError(f"{where}: unknown keys {unknown}")
    hints = _hints(cls)
    kwargs = dict(given)
    for name, f in fields.items():
        if name in kwargs:
            continue
        if name in value:
            kwargs[name] = _load(hints[name], value[name], f"{where}.{name}")
        elif f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
            raise ValueError(f"{where}: missing key {name!r}")
    return cls(**kwargs)


def _load(hint: Any, value: Any, where: str) -> Any:
    origin = typing.get_origin(hint)
    if hint is Any:
        return _raw(value)
    if origin in (Union, types.UnionType):
        return _load_optional(hint, value, where)
    if hint is ExperimentConfig:
        return ExperimentConfig.from_dict(value)
    if hint is ev.SceneOutcome:
        return ev.SceneOutcome.from_dict(value)
    if isinstance(hint, type) and dataclasses.is_dataclass(hint):
        return _load_dataclass(hint, value, where)
    if origin in (AbcMapping, dict):
        return _load_mapping(hint, value, where)
    if origin in (tuple, list, AbcSequence):
        return _load_sequence(hint, origin, value, where)
    if hint in (float, int, str, bool):
        return _load_scalar(hint, value, where)
    raise TypeError(f"{where}: cannot read a value of {hint}")


def _load_optional(hint: Any, value: Any, where: str) -> Any:
    """``X | None``: None for a null, else ``value`` read as ``X`` (the one union results hold)."""
    options = [a for a in typing.get_args(hint) if a is not type(None)]
    if value is None:
        return None
    if len(options) != 1:
        raise TypeError(f"{where}: cannot read a value of {hint}")
    return _load(options[0], value, where)


def _load_mapping(hint: Any, value: Any, where: str) -> dict[Any, Any]:
    """A mapping, its keys back to int where ``int`` is declared (JSON has string keys only)."""
    if not isinstance(value, AbcMapping):
        raise ValueError(f"{where}: expected a mapping, got {type(value).__name__}")
    key_hint, value_hint = typing.get_args(hint) or (str, Any)
    return {(int(k) if key_hint is int else k): _load(value_hint, v, f"{where}.{k}") for k, v in value.items()}


def _load_sequence(hint: Any, origin: Any, value: Any, where: str) -> list[Any] | tuple[Any, ...]:
    """A JSON array as the declared list, tuple (one type per item, or ``X, ...``) or sequence (a tuple)."""
    if not isinstance(value, list):
        raise ValueError(f"{where}: expected a list, got {type(value).__name__}")
    args = [a for a in typing.get_args(hint) if a is not Ellipsis]
    if origin is tuple and len(args) > 1:
        return tuple(_load(a, v, f"{where}[{i}]") for i, (a, v) in enumerate(zip(args, value)))
    loaded = [_load(args[0] if args else Any, v, f"{where}[{i}]") for i, v in enumerate(value)]
    return loaded if origin is list else tuple(loaded)


def _load_scalar(hint: type, value: Any, where: str) -> Any:
    """A float (null back to NaN; an int is a number too), an int, a str or a bool, checked (a bool is no number)."""
    if hint is float:
        if value is None:
            return math.nan
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ValueError(f"{where}: expected a number, got {value!r}")
        return value
    if not isinstance(value, hint) or (hint is int and isinstance(value, bool)):
        raise ValueError(f"{where}: expected {hint.__name__}, got {value!r}")
    return value


def _raw(value: Any) -> Any:
    """Another package's payload: JSON null back to NaN (its numbers), the rest as it is."""
    if isinstance(value, dict):
        return {k: _raw(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_raw(v) for v in value]
    return math.nan if value is None else value
