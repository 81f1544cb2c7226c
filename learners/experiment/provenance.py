"""Where a run's numbers come from: package versions and the git commit, the machine the timings ran on, and
the cache key of a collection (its arguments and the sources of the simulator that produced it)."""

from __future__ import annotations

import hashlib
import json
import os
import platform
import subprocess
from collections.abc import Mapping, Sequence
from importlib import metadata
from pathlib import Path
from typing import Any

import torch

from grasp_env.collection.spec import CollectionSpec

#: The packages whose versions shape the results.
PACKAGES = ("grasp-features", "torch", "numpy", "pybullet", "gymnasium", "h5py", "opencv-python-headless", "matplotlib")


def versions() -> dict[str, str]:
    """:returns: the versions of Python and of :data:`PACKAGES` (``not installed`` for a missing one) and the
    git commit of this package's checkout (marked when it has uncommitted changes; ``unknown`` without git)."""
    out = {"python": platform.python_version()}
    for package in PACKAGES:
        try:
            out[package] = metadata.version(package)
        except metadata.PackageNotFoundError:
            out[package] = "not installed"
    try:
        root = Path(__file__).resolve().parent
        commit = subprocess.run(
            ["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True, text=True, timeout=10
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
            capture_output=True,
            text=True,
            timeout=10,
        ).stdout.strip()
        out["git_commit"] = (commit or "unknown") + (" (with uncommitted changes)" if dirty else "")
    except (OSError, subprocess.SubprocessError):
        out["git_commit"] = "unknown"
    return out


def machine() -> dict[str, Any]:
    """:returns: what the timings run on: ``platform``, ``cpu_count``, ``torch_threads`` and, where the system
    tells, ``cpus_available`` and ``load_average`` (1, 5, 15 min)."""
    info: dict[str, Any] = {
        "platform": platform.platform(),
        "cpu_count": os.cpu_count(),
        "torch_threads": torch.get_num_threads(),
    }
    try:
        info["cpus_available"] = len(os.sched_getaffinity(0))
    except AttributeError:
        pass
    try:
        info["load_average"] = list(os.getloadavg())
    except OSError:
        pass
    return info


def grasp_env_fingerprint() -> dict[str, str]:
    """:returns: grasp_env's version and a hash of its sources and assets (``.py``, ``.urdf``, ``.obj``)."""
    import grasp_env

    root = Path(grasp_env.__file__).parent
    digest = hashlib.sha256()
    for path in sorted(p for p in root.rglob("*") if p.is_file() and p.suffix in {".py", ".urdf", ".obj"}):
        digest.update(str(path.relative_to(root)).encode())
        digest.update(path.read_bytes())
    return {"grasp_env_version": grasp_env.__version__, "grasp_env_sources_sha256": digest.hexdigest()[:16]}


def data_key(
    spec: CollectionSpec, objects: Sequence[str], policy: Mapping[str, Any], fingerprint: Mapping[str, Any]
) -> str:
    """:param spec: the collection.
    :param objects: its objects, in order.
    :param policy: the collection policy's description.
    :param fingerprint: the caller's facts that shape the data beside the arguments.
    :returns: the cache folder's name: readable sizes and a hash of everything that shapes the content (the
        objects, :meth:`CollectionSpec.content`, the randomization when set, the policy, the fingerprint; not the
        workers). A nominal collection's key does not depend on the randomization field at all."""
    content = {"objects": list(objects), **spec.content(), "policy": dict(policy), "fingerprint": dict(fingerprint)}
    if spec.randomization is not None:
        content["randomization"] = spec.randomization
    digest = hashlib.sha256(json.dumps(content, sort_keys=True, default=str).encode()).hexdigest()[:12]
    height, width = spec.image_shape
    size = f"{height}px" if height == width else f"{height}x{width}px"
    return f"{len(objects)}obj_{spec.trials_per_object}t_{size}_seed{spec.seed}_{digest}"
