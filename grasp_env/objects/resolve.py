"""Resolving an ``objects=`` argument (names, set names, generated families, paths, dicts, specs, lists) into
objects, and the stable key that identifies each object."""

from __future__ import annotations

import os
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

from grasp_env.conventions import OBJECT_SETS
from grasp_env.errors import UserError
from grasp_env.objects.catalogue import OBJECT_TABLES, get_object_spec, unknown_object_message
from grasp_env.objects.generated import FAMILY_FORMS, generated_object, is_generated_name, parse_family
from grasp_env.objects.spec import ObjectSpec
from grasp_env.objects.user import UserObject, load_user_object

#: Anything :func:`grasp_env.objects.bodies.create_object_body` builds.
AnyObject = ObjectSpec | UserObject
_USER_KEYS = ("path", "mass", "scale", "name", "friction", "rgba")


def resolve_objects(objects: Any) -> list[AnyObject]:
    """Resolve an ``objects=`` argument into a list of objects, in the order given (repeats kept).

    Accepts a built-in name, a set name (``simple``, ``complex``, ``all``), a generated family
    (``generated``, ``generated:train``, ... see :mod:`grasp_env.objects.generated`) or one generated
    object's name (``gen_eval_007``), a path to a ``.urdf`` or ``.obj`` file, a dict ``{"path": ...,
    "mass": ..., "scale": ..., "name": ..., "friction": ..., "rgba": ...}`` or ``{"generated": ..., "count":
    ..., "mass_offset": ...}``, an ObjectSpec/UserObject, or a list/tuple mixing these. Unknown names raise a
    UserError (a ValueError) listing the valid names, sets and families; a missing file raises one naming the
    path; a user object that does not fit the workspace raises one with its figures
    (:func:`grasp_env.objects.fit.check_fit`).
    """
    resolved = list(_resolve(objects))
    if not resolved:
        raise UserError("objects must name at least one object")
    by_name: dict[str, AnyObject] = {}
    for obj in resolved:
        if by_name.setdefault(obj.name, obj) != obj:
            raise UserError(f"two different objects are named {obj.name!r}; give one of them another name")
    return resolved


def set_members(entry: Any) -> tuple[str, ...] | None:
    """The object names a set name (``"simple"``) or a generated family (``"generated:eval"``, a
    ``{"generated": ...}`` dict) stands for, or None when ``entry`` is neither."""
    if isinstance(entry, str) and entry in OBJECT_SETS:
        return OBJECT_SETS[entry]
    family = parse_family(entry)
    return None if family is None else family.names()


def expand_sets(entries: Iterable[str]) -> list[str]:
    """Command-line object entries with each set name or generated family replaced by its members, each once, in
    order (other entries, names or paths, as given)."""
    return list(dict.fromkeys(name for entry in entries for name in set_members(entry) or (entry,)))


def object_key(obj: Any) -> str:
    """The stable key of one object: a built-in's or a generated object's name; a user object's
    ``name@hash`` of its file's content and its loading arguments (however the path is spelled).

    ``obj`` is an object or anything :func:`resolve_objects` resolves to exactly one object."""
    if not isinstance(obj, (ObjectSpec, UserObject)):
        resolved = resolve_objects(obj)
        if len(resolved) != 1:
            raise UserError(f"object_key needs one object, {obj!r} names {len(resolved)}")
        obj = resolved[0]
    return obj.key


def object_keys(objects: Any) -> list[str]:
    """The stable keys (:func:`object_key`) of every object ``objects`` resolves to, in order."""
    return [obj.key for obj in resolve_objects(objects)]


def _resolve(item: Any) -> Sequence[AnyObject]:
    if isinstance(item, (ObjectSpec, UserObject)):
        return [item]
    if isinstance(item, os.PathLike):
        return [load_user_object(item)]
    if isinstance(item, str):
        members = set_members(item)
        if members is not None:
            return [_named(name) for name in members]
        if item in OBJECT_TABLES or is_generated_name(item):
            return [_named(item)]
        if item.lower().endswith((".obj", ".urdf")):
            return [load_user_object(item)]
        raise UserError(
            f"{unknown_object_message(item)}; generated families: {', '.join(FAMILY_FORMS)}, or "
            f"one generated object's name such as gen_eval_007"
        )
    if isinstance(item, Mapping):
        family = parse_family(item)
        if family is not None:
            return family.objects()
        unknown = sorted(set(item) - set(_USER_KEYS))
        if unknown or "path" not in item:
            raise UserError(
                f"a user object dict needs 'path' and may have {list(_USER_KEYS[1:])} (a generated "
                f"family dict: 'generated', 'count', 'mass_offset'); got keys {sorted(item)}"
            )
        return [load_user_object(item["path"], **{k: v for k, v in item.items() if k != "path"})]
    if isinstance(item, (list, tuple)):
        return [obj for sub in item for obj in _resolve(sub)]
    raise TypeError(f"objects must be a name, a path, a dict or a list of those, got {type(item).__name__}: {item!r}")


def _named(name: str) -> ObjectSpec:
    return generated_object(name) if is_generated_name(name) else get_object_spec(name)


def stored_object_names(entries: Iterable[Any], held: Iterable[str]) -> list[str]:
    """The names under which store files holding the objects ``held`` store the objects of ``entries`` (a task's
    ``objects``): an entry they hold as is stays; a user object's path or dict, a set or a generated family becomes
    its objects' stable keys (:func:`grasp_env.objects.object_keys`, what the collector stores), however the path
    is spelled. Any other entry is kept as given (a name the files lack, for the caller to refuse); a user
    object's file that is missing or unreadable raises its own error."""
    held = set(held)
    names: list[str] = []
    for entry in entries:
        if isinstance(entry, str) and entry in held:
            names.append(entry)
            continue
        try:
            names += object_keys(entry)
        except ValueError:
            if _names_a_file(entry):
                raise
            names.append(entry)
    return list(dict.fromkeys(names))


def _names_a_file(entry: Any) -> bool:
    return isinstance(entry, Mapping) or str(entry).lower().endswith((".obj", ".urdf"))
