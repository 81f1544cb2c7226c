"""One pool of env workers for every job that runs many scenes: collection (:mod:`grasp_env.collection.collector`),
evaluation (``learners.evaluation.closed_loop.TrialRunner``) and any job that runs several steps on one env (a clearing
episode).

* A **job** is a picklable callable ``job(envs, item) -> result`` (:class:`Job`). It is pickled once and shipped
  once to each worker that runs it, so it may hold something large (a policy with a network). An **item** is
  the small input of one task: a scene's index or seed, its replay dict, a few actions; never an image. Results
  stream back to the driver as they finish.
* Each worker keeps its envs alive across items in an :class:`EnvCache`, one env per :class:`EnvSpec`
  (Gymnasium id + keyword arguments), built on first use.
* **Backends** (:func:`open_pool`): ``local`` (the default) runs ``workers`` processes on this machine
  (forkserver, one pipe each); ``ray`` runs ``workers`` actors on a Ray cluster (``pip install
  "grasp-features[ray]"``; ray is imported only here and only then). ``address`` joins a running cluster
  (``"auto"``, ``"host:6379"``: ``ray.init(address=...)``); without one a new local cluster is started for the
  pool's lifetime (``ray.init(address="local")``: plain ``ray.init()`` would join one that ``ray start`` made on
  this machine); a process already connected to Ray keeps its connection. ``workers=0`` runs the items in this
  process, one at a time, with no backend.
* A local pool starts at most one process per item to run (when the caller says how many) and per usable core
  (the process's CPU affinity), with a note on stderr when that is fewer than ``workers``; a Ray pool starts
  ``workers`` actors whatever this machine's cores.
* Each worker has up to ``depth`` (2) items queued, so that it starts its next item while the driver stores
  the last result.
* **Faults.** A worker that dies (its process killed or crashed, its Ray actor killed, its node lost) is
  replaced, and its unfinished items are run again by the workers left: nothing is lost, and a result is
  never delivered twice. :attr:`WorkerPool.retries` says what was run again and why. An item whose worker died
  under it ``max_attempts`` (3) times raises :class:`WorkerCrashed`; an exception raised by the job itself is
  not retried and raises :class:`JobFailed` with the worker's traceback (in this process: the exception).

A result's content depends on the items only (jobs are deterministic by their items), so it is the same for
any backend, number of workers, scheduling or retries; the driver orders what needs an order.

This module imports neither the simulator nor gymnasium until a worker builds an env, so configs can check a
backend without them.
"""

from __future__ import annotations

import os
import sys

from grasp_env.collection.local_pool import LocalPool
from grasp_env.collection.pool import DEFAULT_DEPTH, MAX_ATTEMPTS, InProcessPool, WorkerPool
from grasp_env.collection.ray_pool import ADDRESS_EXPECTED, RayPool, parse_address
from grasp_env.errors import UserError
from grasp_env.validate import check_choice, check_int, message

#: The backends of :func:`open_pool`.
BACKENDS = ("local", "ray")


def check_backend(backend: str, address: str | None, workers: int) -> None:
    """Raise UserError (a ValueError) unless ``backend``, ``address`` and ``workers`` go together (see the module
    docstring)."""
    check_choice("backend", backend, BACKENDS, error=UserError)
    if address is not None:
        if not isinstance(address, str):
            raise UserError(message("address", ADDRESS_EXPECTED, address))
        parse_address(address)
        if backend != "ray":
            raise UserError(
                f"address: only the ray backend joins a cluster, got address={address!r} with backend={backend!r}"
            )
    if backend == "ray" and workers == 0:
        raise UserError("workers: the ray backend needs workers >= 1 (workers=0 runs in this process)")


def usable_cores() -> int:
    """The cores this process may run on (its CPU affinity where the system says, else ``os.cpu_count()``)."""
    if hasattr(os, "sched_getaffinity"):
        return len(os.sched_getaffinity(0)) or 1
    return os.cpu_count() or 1


def local_workers(workers: int, items: int | None = None) -> tuple[int, str | None]:
    """The worker processes a local pool of ``workers`` starts: at most one per item and one per usable core
    (more only wait for a core or for work), and why it starts fewer (None when it starts them all).

    :param workers: the workers asked for (>= 1).
    :param items: the items the pool will run, when known (None: not capped by them).
    :returns: the number to start (>= 1) and the reason for a cap.
    """
    cores = usable_cores()
    limits = [(cores, f"{cores} usable core{'s' if cores != 1 else ''}")]
    if items is not None:
        limits.append((max(items, 1), f"{items} item{'s' if items != 1 else ''} to run"))
    count, reason = min([(workers, None), *limits], key=lambda limit: limit[0])
    return count, (None if count == workers else reason)


def open_pool(
    workers: int,
    backend: str = "local",
    address: str | None = None,
    depth: int = DEFAULT_DEPTH,
    max_attempts: int = MAX_ATTEMPTS,
    *,
    items: int | None = None,
) -> WorkerPool:
    """A pool of ``workers`` env workers on ``backend`` (``workers=0``: in this process); see the module docstring.
    A local pool starts no more processes than ``items`` (the items it will run, when known) and the usable cores
    (:func:`local_workers`), and says so on stderr when it starts fewer; a Ray pool starts ``workers`` actors, the
    cluster's cores being its own."""
    workers = check_int("workers", workers, 0)
    depth = check_int("depth", depth, 1)
    max_attempts = check_int("max_attempts", max_attempts, 1)
    if items is not None:
        items = check_int("items", items, 0)
    check_backend(backend, address, workers)
    if workers == 0:
        return InProcessPool()
    if backend == "ray":
        return RayPool(workers, address, depth, max_attempts)
    count, reason = local_workers(workers, items)
    if reason is not None:
        started = f"{count} local worker process{'es' if count != 1 else ''}"
        print(f"note: workers={workers}: starting {started} ({reason})", file=sys.stderr)
    return LocalPool(count, depth, max_attempts)
