"""Typed configuration: dataclasses built from YAML mappings and ``key.sub=value`` overrides.

:func:`load_config` turns a YAML file (or a mapping) into the config's dataclass, refusing unknown keys and values
that do not match a field's annotation; an override ``a.b.c=VALUE`` (YAML) or ``("a.b.c", value)`` changes one value
of the effective config. Generic (dataclasses, typing, PyYAML and :mod:`grasp_env.errors`), so both ``grasp_env``
and ``learners`` use it. The rules in full: docs/design/cli.md.
"""

from __future__ import annotations

import argparse
import copy
import dataclasses
import numbers
import os
import types
import typing
from collections.abc import Iterable, Mapping, Sequence
from typing import Any, TypeGuard, TypeVar, Union

from grasp_env.errors import UserError

T = TypeVar("T")
#: ``"a.b=yaml value"``, or ``("a.b", value)`` with the value used as is.
Override = str | tuple[str, Any]


class ConfigError(UserError):
    """A config key or value that does not fit its dataclass; the message says where and what was expected."""


def load_config(
    cls: type[T],
    path: str | os.PathLike | None = None,
    overrides: Iterable[Override] = (),
    values: Mapping[str, Any] | None = None,
) -> T:
    """The dataclass ``cls`` built from the YAML file at ``path`` (or from ``values``; neither: all defaults)
    with ``overrides`` applied in order; ConfigError on an unknown key or a value of the wrong type."""
    if path is not None and values is not None:
        raise TypeError("load_config: give path or values, not both")
    raw = read_yaml(path) if path is not None else copy.deepcopy(dict(values or {}))
    apply_overrides(cls, raw, overrides)
    return build(cls, raw)


def read_yaml(path: str | os.PathLike) -> dict[str, Any]:
    """The mapping at the top of a YAML file (an empty file is an empty mapping)."""
    import yaml  # the collect extra's: the env alone takes its settings as objects

    with open(path) as f:
        values = yaml.safe_load(f)
    if values is None:
        return {}
    if not isinstance(values, dict):
        raise ConfigError(f"{path}: expected a mapping of config keys, got {type(values).__name__} {values!r}")
    return values


def parse_override(item: str) -> tuple[str, Any]:
    """``"a.b=value"`` -> ``("a.b", yaml(value))``."""
    import yaml

    key, sep, text = item.partition("=")
    key = key.strip()
    if not sep or not key or not all(key.split(".")):
        raise ConfigError(f"an override is KEY=VALUE with KEY like section.name, got {item!r}")
    try:
        return key, yaml.safe_load(text)
    except yaml.YAMLError as err:
        raise ConfigError(f"override {item!r}: the value is not YAML ({err})") from None


def apply_overrides(cls: type, raw: dict[str, Any], overrides: Iterable[Override]) -> dict[str, Any]:
    """Apply ``overrides`` to the raw mapping ``raw`` of a ``cls`` config, in place (and return it); keys are
    checked against the dataclass fields on the way down."""
    for item in overrides:
        if isinstance(item, str):
            key, value = parse_override(item)
        else:
            key, value = item
        _set(cls, raw, key.split("."), value, key, "")
    return raw


def build(cls: type[T], values: Any, where: str = "") -> T:
    """The dataclass ``cls`` from a mapping, nested dataclasses and typed values checked (see the module
    docstring); ``where`` names the section in error messages (empty: the top level, called ``config``). A
    ValueError of a dataclass's own checks comes out as a ConfigError naming its section."""
    return _convert(cls, values, where)


def flag_overrides(
    args: argparse.Namespace | Mapping[str, Any], keys: Mapping[str, str | Sequence[str]] | Sequence[str]
) -> list[tuple[str, Any]]:
    """The ``(key, value)`` overrides that a script's command-line options stand for, for :func:`load_config`.

    :param args: the parsed options (``argparse.Namespace``) or a mapping of them.
    :param keys: option (its argparse ``dest``) -> the config key it sets, or several keys it sets to the same
        value (``{"workers": ("data.workers", "evaluation.workers")}``); a sequence of option names: each sets
        the key of its own name.
    :returns: one override per key of every option given (not None), in the order of ``keys``; a path (or a list
        of paths) as its string(s).
    :raises KeyError: for an option ``args`` does not hold.
    """
    values = vars(args) if isinstance(args, argparse.Namespace) else args
    targets = {name: name for name in keys} if not isinstance(keys, Mapping) else keys
    overrides: list[tuple[str, Any]] = []
    for option, key_or_keys in targets.items():
        value = values[option]
        if value is None:
            continue
        if isinstance(value, os.PathLike):
            value = os.fspath(value)
        elif isinstance(value, list):
            value = [os.fspath(v) if isinstance(v, os.PathLike) else v for v in value]
        for key in [key_or_keys] if isinstance(key_or_keys, str) else key_or_keys:
            overrides.append((key, value))
    return overrides


def to_raw(value: Any) -> Any:
    """A config (or any value) as plain YAML-able data: dataclasses as mappings of their init fields,
    tuples as lists."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: to_raw(getattr(value, f.name)) for f in dataclasses.fields(value) if f.init}
    if isinstance(value, (list, tuple)):
        return [to_raw(v) for v in value]
    if isinstance(value, Mapping):
        return {k: to_raw(v) for k, v in value.items()}
    return value


# ----------------------------------------------------------------------------------------------------
# Overrides


def _label(where: str) -> str:
    return where or "config"


def _join(where: str, name: str) -> str:
    return f"{where}.{name}" if where else name


def _init_fields(cls: type) -> dict[str, dataclasses.Field]:
    return {f.name: f for f in dataclasses.fields(cls) if f.init}


def _hints(cls: type) -> dict[str, Any]:
    return typing.get_type_hints(cls)


def _is_dataclass_type(hint: Any) -> TypeGuard[type]:
    """Whether the annotation ``hint`` is a dataclass (a class, not an instance of one)."""
    return isinstance(hint, type) and dataclasses.is_dataclass(hint)


def _non_none(hint: Any) -> list[Any]:
    if typing.get_origin(hint) in (Union, types.UnionType):
        return [a for a in typing.get_args(hint) if a is not type(None)]
    return [hint]


def _field_default(f: dataclasses.Field) -> Any:
    if f.default_factory is not dataclasses.MISSING:
        return to_raw(f.default_factory())
    if f.default is not dataclasses.MISSING:
        return to_raw(f.default)
    return dataclasses.MISSING


def _set(hint: Any, container: Any, parts: list[str], value: Any, key: str, where: str) -> None:
    """Set ``value`` at ``parts`` below ``container``, the raw data of a value annotated ``hint``."""
    head, rest = parts[0], parts[1:]
    candidates = _non_none(hint)
    hint = candidates[0] if len(candidates) == 1 else Any
    child_where = _join(where, head)
    if _is_dataclass_type(hint):
        fields = _init_fields(hint)
        if head not in fields:
            raise ConfigError(
                f"override {key!r}: unknown key {head!r} in {_label(where)}; expected one of {sorted(fields)}"
            )
        child_hint = _hints(hint)[head]
        if rest and head not in container:
            default = _field_default(fields[head])
            container[head] = {} if default is dataclasses.MISSING else default
    elif isinstance(container, list):
        if not head.lstrip("-").isdigit() or not -len(container) <= int(head) < len(container):
            raise ConfigError(
                f"override {key!r}: {_label(where)} is a list of {len(container)}; {head!r} is not one of its indices"
            )
        child_hint = typing.get_args(hint)[0] if typing.get_args(hint) else Any
        if not rest:
            container[int(head)] = value
            return
        _descend(child_hint, container[int(head)], rest, value, key, f"{_label(where)}[{head}]")
        return
    else:
        args = typing.get_args(hint)
        child_hint = args[1] if len(args) == 2 else Any
        if rest and head not in container:
            container[head] = {}
    if not rest:
        container[head] = value
        return
    _descend(child_hint, container[head], rest, value, key, child_where)


def _descend(hint: Any, child: Any, rest: list[str], value: Any, key: str, where: str) -> None:
    if child is None:
        raise ConfigError(f"override {key!r}: {where} is null, so it has no {rest[0]!r} to set")
    if not isinstance(child, (dict, list)):
        raise ConfigError(f"override {key!r}: {where} is {child!r}, not a section")
    _set(hint, child, rest, value, key, where)


# ----------------------------------------------------------------------------------------------------
# Building and checking


def _describe(hint: Any) -> str:
    if hint is type(None):
        return "null"
    if hint is bool:
        return "true or false"
    if hint is int:
        return "an int"
    if hint is float:
        return "a number"
    if hint is str:
        return "a string"
    if _is_dataclass_type(hint):
        return f"a mapping of {hint.__name__}'s keys"
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin in (Union, types.UnionType):
        return " or ".join(_describe(a) for a in args)
    if origin in (list, tuple):
        return f"a list of {_describe(args[0])}" if args else "a list"
    if origin in (dict, Mapping):
        return "a mapping"
    if origin is typing.Literal:
        return f"one of {list(args)}"
    return getattr(hint, "__name__", str(hint))


def _shape_fits(hint: Any, value: Any) -> bool:
    """Whether ``value`` has the outer shape ``hint`` asks for (its contents are checked by _convert)."""
    if hint is Any:
        return True
    if hint is type(None):
        return value is None
    if hint is bool:
        return isinstance(value, bool)
    if hint is int:
        return isinstance(value, numbers.Integral) and not isinstance(value, bool)
    if hint is float:
        return (isinstance(value, numbers.Real) and not isinstance(value, bool)) or _number_text(value) is not None
    if hint is str:
        return isinstance(value, (str, os.PathLike))
    if _is_dataclass_type(hint):
        return isinstance(value, (Mapping, hint))
    origin = typing.get_origin(hint)
    if origin in (list, tuple):
        return isinstance(value, (list, tuple))
    if origin in (dict, Mapping):
        return isinstance(value, Mapping)
    if origin is typing.Literal:
        return value in typing.get_args(hint)
    return isinstance(value, origin or hint)


def _convert_union(hint: Any, value: Any, where: str) -> Any:
    """``value`` as the first member of the union ``hint`` that it fits and converts to; None if allowed."""
    args = typing.get_args(hint)
    if value is None and type(None) in args:
        return None
    fitting = [a for a in args if a is not type(None) and _shape_fits(a, value)]
    if not fitting:
        raise ConfigError(f"{_label(where)}: expected {_describe(hint)}, got {value!r}")
    for candidate in fitting[:-1]:
        try:
            return _convert(candidate, value, where)
        except ConfigError:
            continue
    return _convert(fitting[-1], value, where)


def _number_text(value: Any) -> float | None:
    """A number written as text that YAML 1.1 reads as a string (``1e-4``, ``1E-4``, ``1_000.5``) as the float
    that Python's ``float()`` reads; None for anything else."""
    if not isinstance(value, str):
        return None
    try:
        return float(value)
    except ValueError:
        return None


def _convert(hint: Any, value: Any, where: str) -> Any:
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin in (Union, types.UnionType):
        return _convert_union(hint, value, where)
    if not _shape_fits(hint, value):
        raise ConfigError(f"{_label(where)}: expected {_describe(hint)}, got {value!r}")
    if _is_dataclass_type(hint):
        return value if isinstance(value, hint) else _build_dataclass(hint, value, where)
    if hint is float:
        return float(value) if _number_text(value) is None else _number_text(value)
    if hint is int:
        return int(value)
    if hint is str:
        return os.fspath(value)
    if origin is list:
        item = args[0] if args else Any
        return [_convert(item, v, f"{_label(where)}[{i}]") for i, v in enumerate(value)]
    if origin is tuple:
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_convert(args[0], v, f"{_label(where)}[{i}]") for i, v in enumerate(value))
        if args and len(args) != len(value):
            raise ConfigError(f"{_label(where)}: expected {len(args)} values, got {value!r}")
        return (
            tuple(_convert(a, v, f"{_label(where)}[{i}]") for i, (a, v) in enumerate(zip(args, value)))
            if args
            else tuple(value)
        )
    if origin in (dict, Mapping):
        key_hint, value_hint = args if len(args) == 2 else (Any, Any)
        return {_convert(key_hint, k, where): _convert(value_hint, v, _join(where, str(k))) for k, v in value.items()}
    return value


def _build_dataclass(cls: type, values: Mapping[str, Any], where: str) -> Any:
    fields = _init_fields(cls)
    unknown = set(values) - set(fields)
    if unknown:
        raise ConfigError(
            f"unknown keys {sorted(map(str, unknown))} in {_label(where)}; expected some of {sorted(fields)}"
        )
    missing = [
        name
        for name, f in fields.items()
        if name not in values and f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING
    ]
    if missing:
        raise ConfigError(f"{_label(where)}: missing required keys {missing}")
    hints = _hints(cls)
    kwargs = {name: _convert(hints[name], value, _join(where, name)) for name, value in values.items()}
    try:
        return cls(**kwargs)
    except ConfigError:
        raise
    except ValueError as err:  # the dataclass's own check, named by its section
        raise ConfigError(f"{where}: {err}" if where else str(err)) from err
