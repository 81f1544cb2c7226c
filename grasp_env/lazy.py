"""Lazy re-exports for packages whose modules load pybullet: a name is imported from its module on first use."""

from __future__ import annotations

import importlib
from collections.abc import Mapping
from typing import Any


def lazy_attribute(package: str, exports: Mapping[str, tuple[str, ...]], name: str) -> Any:
    """The attribute ``name`` of ``package``, imported from the module of ``exports`` (module -> names) that
    lists it.

    :raises AttributeError: when no module lists ``name`` (what a plain module's missing attribute raises).
    """
    for module, names in exports.items():
        if name in names:
            return getattr(importlib.import_module(module), name)
    raise AttributeError(f"module {package!r} has no attribute {name!r}")
