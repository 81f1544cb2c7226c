"""Resolving an ``objects=`` argument (names, set names, paths, dicts, specs, lists) into objects."""

from __future__ import annotations

import os
from typing import Any, Mapping, Union

from grasp_env.conventions import OBJECT_SETS
from grasp_env.errors import UserError
from grasp_env.objects.catalogue import OBJECT_TABLES, get_object_spec, unknown_object_message
from grasp_env.objects.spec import ObjectSpec
from grasp_env.objects.user import UserObject, load_user_object

#: Anything :func:`grasp_env.objects.bodies.create_object_body` builds.
AnyObject = Union[ObjectSpec, UserObject]
_USER_KEYS = ("path", "mass", "scale", "name", "friction", "rgba")


def resolve_objects(objects: Any) -> list[AnyObject]:
    """Resolve an ``objects=`` argument into a list of objects, in the order given (repeats kept).

    Accepts a built-in name, a set name (``simple``, ``complex``, ``all``), a path to a ``.urdf`` or
    ``.obj`` file, a dict ``{"path": ..., "mass": ..., "scale": ..., "name": ..., "friction": ...,
    "rgba": ...}``, an ObjectSpec/UserObject, or a list/tuple mixing these. Unknown names raise a
    UserError (a ValueError) listing the valid names and sets; a missing file raises one naming the path.
    """
    resolved = list(_resolve(objects))
    if not resolved:
        raise UserError("objects must name at least one object")
    by_name: dict[str, AnyObject] = {}
    for obj in resolved:
        if by_name.setdefault(obj.name, obj) != obj:
            raise UserError(f"two different objects are named {obj.name!r}; give one of them another name")
    return resolved


def _resolve(item: Any) -> list[AnyObject]:
    if isinstance(item, (ObjectSpec, UserObject)):
        return [item]
    if isinstance(item, os.PathLike):
        return [load_user_object(item)]
    if isinstance(item, str):
        if item in OBJECT_SETS:
            return [get_object_spec(n) for n in OBJECT_SETS[item]]
        if item in OBJECT_TABLES:
            return [get_object_spec(item)]
        if item.lower().endswith((".obj", ".urdf")):
            return [load_user_object(item)]
        raise UserError(unknown_object_message(item))
    if isinstance(item, Mapping):
        unknown = sorted(set(item) - set(_USER_KEYS))
        if unknown or "path" not in item:
            raise UserError(f"a user object dict needs 'path' and may have {list(_USER_KEYS[1:])}; "
                             f"got keys {sorted(item)}")
        return [load_user_object(item["path"], **{k: v for k, v in item.items() if k != "path"})]
    if isinstance(item, (list, tuple)):
        return [obj for sub in item for obj in _resolve(sub)]
    raise TypeError(f"objects must be a name, a path, a dict or a list of those, got {type(item).__name__}: "
                    f"{item!r}")
