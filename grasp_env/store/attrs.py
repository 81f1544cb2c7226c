"""File attributes and provenance: the defaults the store fills in (versions, commit, creation time), their
checks, their HDF5 encoding (dicts and lists as JSON), and the identity of a collection run."""

from __future__ import annotations

import functools
import json
import subprocess
from collections.abc import Mapping
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import numpy as np

from grasp_env.store.schema import RESERVED_ATTRS, VOLATILE_ATTRS, canonical_json
from grasp_env.validate import check_int


@functools.lru_cache(maxsize=1)
def package_version() -> str:
    """The installed version of this package ("unknown" when it is not installed)."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("grasp-features")
    except PackageNotFoundError:
        return "unknown"


@functools.lru_cache(maxsize=1)
def _git_commit() -> str:
    try:
        out = subprocess.run(
            ["git", "rev-parse", "HEAD"],
            cwd=Path(__file__).parent,
            capture_output=True,
            text=True,
            timeout=5,
            check=True,
        )
        return out.stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def default_attrs() -> dict[str, Any]:
    """The attributes the store fills in when the caller does not: version, commit, creation time."""
    return {
        "package_version": package_version(),
        "git_commit": _git_commit(),
        "created": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "collection": {},
    }


def complete_attrs(attrs: Mapping[str, Any], image_size: tuple[int, int] | None) -> dict[str, Any]:
    """Caller attributes + defaults, checked; image size taken from the scenes where not given."""
    bad = [k for k in RESERVED_ATTRS if k in attrs]
    if bad:
        raise ValueError(f"attrs: {bad} are set by the store, not by the caller")
    out = {**default_attrs(), **attrs}
    for key in ("image_height", "image_width"):
        if key not in out:
            if image_size is None:
                raise ValueError(f"attrs: {key!r} is required when there are no scenes")
            out[key] = image_size[0] if key == "image_height" else image_size[1]
        out[key] = check_int(f"attrs[{key!r}]", out[key], 1)
    if image_size is not None and image_size != (out["image_height"], out["image_width"]):
        raise ValueError(
            f"attrs: image size {(out['image_height'], out['image_width'])} differs from the scenes' {image_size}"
        )
    for key in ("env_id", "renderer"):
        if not isinstance(out.get(key), str):
            raise ValueError(f"attrs[{key!r}]: expected a string, got {out.get(key)!r}")
    for key in ("env_kwargs", "collection"):
        if not isinstance(out.get(key), dict):
            raise ValueError(f"attrs[{key!r}]: expected a dict, got {out.get(key)!r}")
    # Normalise through JSON so that what is compared and written equals what is read back.
    return json.loads(canonical_json(out))


def source_entry(attrs: Mapping[str, Any]) -> dict[str, Any]:
    """What ``sources`` records of one collection run."""
    keys = ("env_id", "env_kwargs", "renderer", "collection", "created", "package_version", "git_commit")
    return {k: attrs[k] for k in keys if k in attrs}


def encode_attrs(attrs: Mapping[str, Any]) -> dict[str, Any]:
    """Attributes as HDF5 stores them: dicts, lists and None as JSON, named in ``json_attrs``."""
    encoded: dict[str, Any] = {}
    json_keys = []
    for key, value in attrs.items():
        if isinstance(value, (dict, list, tuple)):
            encoded[key] = canonical_json(value)
            json_keys.append(key)
        elif value is None or isinstance(value, (str, bool, int, float, np.generic)):
            encoded[key] = "null" if value is None else value
            if value is None:
                json_keys.append(key)
        else:
            raise TypeError(f"attrs[{key!r}]: cannot store a {type(value).__name__}")
    encoded["json_attrs"] = canonical_json(sorted(json_keys))
    return encoded


def decode_attrs(raw: Mapping[str, Any]) -> dict[str, Any]:
    """The inverse of :func:`encode_attrs` on what h5py reads back."""
    out = {}
    for key, value in raw.items():
        if isinstance(value, bytes):
            value = value.decode("utf-8")
        elif isinstance(value, np.generic):
            value = value.item()
        out[key] = value
    json_keys = json.loads(out.pop("json_attrs", "[]"))
    for key in json_keys:
        out[key] = json.loads(out[key])
    return out


def identity(attrs: Mapping[str, Any]) -> dict[str, Any]:
    """The attributes that define a collection: all but the volatile ones and those the store sets."""
    return {k: v for k, v in attrs.items() if k not in VOLATILE_ATTRS and k not in RESERVED_ATTRS}


def describe_difference(old: Mapping[str, Any], new: Mapping[str, Any]) -> str:
    """The entries where two attribute dicts differ, for an error message."""
    diffs = []
    for key in sorted(set(old) | set(new)):
        if key not in old or key not in new or canonical_json(old[key]) != canonical_json(new[key]):
            if isinstance(old.get(key), dict) and isinstance(new.get(key), dict):
                inner = describe_difference(old[key], new[key])
                diffs.append(f"{key}: {{{inner}}}")
            else:
                diffs.append(f"{key}: stored {old.get(key, '<absent>')!r}, requested {new.get(key, '<absent>')!r}")
    return "; ".join(diffs)
