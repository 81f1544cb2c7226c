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

from grasp_env.collection.local_pool import LocalPool
from grasp_env.collection.pool import DEFAULT_DEPTH, MAX_ATTEMPTS, InProcessPool, WorkerPool
from grasp_env.collection.ray_pool import RayPool
from grasp_env.errors import UserError
from grasp_env.validate import check_choice, check_int

#: The backends of :func:`open_pool`.
BACKENDS = ("local", "ray")


def check_backend(backend: str, address: str | None, workers: int) -> None:
    """Raise UserError (a ValueError) unless ``backend``, ``address`` and ``workers`` go together (see the module
    docstring)."""
    check_choice("backend", backend, BACKENDS, error=UserError)
    if address is not None:
        if not isinstance(address, str) or not address.strip():
            raise UserError(f"address: expected a Ray address such as 'auto' or 'host:6379', got {address!r}")
        if backend != "ray":
            raise UserError(
                f"address: only the ray backend joins a cluster, got address={address!r} with backend={backend!r}"
            )
    if backend == "ray" and workers == 0:
        raise UserError("workers: the ray backend needs workers >= 1 (workers=0 runs in this process)")


def open_pool(
    workers: int,
    backend: str = "local",
    address: str | None = None,
    depth: int = DEFAULT_DEPTH,
    max_attempts: int = MAX_ATTEMPTS,
) -> WorkerPool:
    """A pool of ``workers`` env workers on ``backend`` (``workers=0``: in this process); see the module docstring."""
    workers = check_int("workers", workers, 0)
    depth = check_int("depth", depth, 1)
    max_attempts = check_int("max_attempts", max_attempts, 1)
    check_backend(backend, address, workers)
    if workers == 0:
        return InProcessPool()
    if backend == "ray":
        return RayPool(workers, address, depth, max_attempts)
    return LocalPool(workers, depth, max_attempts)
