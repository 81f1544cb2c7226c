"""The ``ray`` backend of the worker pool: ``workers`` actors on a Ray cluster, joined or started on first use; an
actor that dies (or its node) is replaced and its items are run again (:class:`grasp_env.collection.pool.WorkerPool`).
Ray is imported only when a pool of this backend opens (``pip install "grasp-features[ray]"``)."""

from __future__ import annotations

import logging
import os
import pickle
import socket
import threading
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, TypeVar

from grasp_env.collection.pool import POLL_S, Finished, Job, JobFailed, Task, WorkerCrashed, WorkerPool, WorkerState
from grasp_env.errors import UserError
from grasp_env.validate import message

T = TypeVar("T")

#: A Ray pool none of whose actors started in this long (s) warns that the cluster has no CPU free for them.
RAY_START_WARNING_S = 60.0
#: How long (s) the probe of a cluster's address waits for its port to take a connection.
PROBE_TIMEOUT_S = 5.0
#: How long (s) joining a cluster whose port took the probe's connection may take (``ray.init`` retries for
#: minutes on a port that is open but no Ray head's).
JOIN_TIMEOUT_S = 20.0
#: What an address is, for messages.
ADDRESS_EXPECTED = "a Ray address: 'auto', 'local' or a head node's HOST:PORT ('10.0.0.5:6379', 'ray://HOST:10001')"
#: How to get a cluster to join, for messages.
START_HINT = "start one with `ray start --head` (it prints the address to join, port 6379 by default)"


def parse_address(address: str) -> tuple[str, int] | None:
    """The host and port of a Ray address that names one (``HOST:PORT``, ``ray://HOST:PORT``, ``[IPv6]:PORT``);
    None for ``"auto"`` and ``"local"``, which Ray resolves itself.

    :raises UserError: for anything else (``"foo"``, ``"host:notaport"``, a port outside 1-65535).
    """
    if address in ("auto", "local"):
        return None
    rest = address[len("ray://") :] if address.startswith("ray://") else address
    host, sep, port = rest.rpartition(":")
    host = host[1:-1] if host.startswith("[") and host.endswith("]") else host
    if not sep or not host or not port.isdigit() or not 1 <= int(port) <= 65535:
        raise UserError(message("address", ADDRESS_EXPECTED, address))
    return host, int(port)


def probe_address(host: str, port: int, address: str, timeout_s: float = PROBE_TIMEOUT_S) -> None:
    """Check that ``host:port`` takes a TCP connection within ``timeout_s``, before ``ray.init`` retries it for
    minutes.

    :param address: the address as the user gave it, named in the message.
    :raises UserError: ``cannot reach the Ray cluster at <address> (<why>)``.
    """
    try:
        with socket.create_connection((host, port), timeout=timeout_s):
            return
    except socket.gaierror as err:
        why = f"unknown host {host!r}: {err.strerror or err}"
    except TimeoutError:
        why = f"no answer from {host}:{port} in {timeout_s:g} s"
    except OSError as err:
        why = (err.strerror or str(err)).lower()
    raise UserError(f"cannot reach the Ray cluster at {address} ({why}): {START_HINT}, or correct the address")


def call_with_timeout(call: Callable[[], T], timeout_s: float, on_timeout: str) -> T:
    """``call()`` in a daemon thread, its exception re-raised here; UserError ``on_timeout`` when it has not
    returned in ``timeout_s`` seconds (the thread is left to finish or to die with the process)."""
    outcome: dict[str, Any] = {}

    def run() -> None:
        try:
            outcome["value"] = call()
        except BaseException as err:  # handed to the caller
            outcome["error"] = err

    thread = threading.Thread(target=run, name="ray-join", daemon=True)
    thread.start()
    thread.join(timeout_s)
    if thread.is_alive():
        raise UserError(on_timeout)
    if "error" in outcome:
        raise outcome["error"]
    return outcome["value"]


class _NotMainThreadNote(logging.Filter):
    """Drops Ray's note that a join off the main thread sets no SIGTERM handler (the driver's default is kept)."""

    def filter(self, record: logging.LogRecord) -> bool:
        return "SIGTERM handler is not set" not in record.getMessage()


def join_cluster(ray: Any, address: str, options: dict[str, Any]) -> None:
    """``ray.init(address=address, **options)``, failing in seconds with a UserError when no cluster answers
    there: the address is checked (:func:`parse_address`), ``auto`` resolved to the cluster running on this
    machine, its port probed (:func:`probe_address`) and the join itself given :data:`JOIN_TIMEOUT_S`."""
    where, shown = parse_address(address), address
    if where is None:  # "auto": RAY_ADDRESS, else the cluster that `ray start` made on this machine
        try:
            from ray._private.services import get_ray_address_from_environment

            resolved = get_ray_address_from_environment("auto", None)
        except ConnectionError as err:
            raise UserError(
                f"address 'auto': no Ray cluster is running on this machine ({err}); {START_HINT}"
            ) from None
        except Exception:  # Ray's private helper moved or failed: ray.init below says what it finds
            resolved = None
        where = parse_address(resolved) if isinstance(resolved, str) and resolved != "auto" else None
        shown = f"auto ({resolved})"
    if where is not None:
        probe_address(*where, shown)
    note = _NotMainThreadNote()
    worker_log = logging.getLogger("ray._private.worker")
    worker_log.addFilter(note)
    try:
        call_with_timeout(
            lambda: ray.init(address=address, **options),
            JOIN_TIMEOUT_S,
            f"cannot reach the Ray cluster at {address} (its port is open, but no Ray cluster answered in "
            f"{JOIN_TIMEOUT_S:g} s: is it a head node's GCS port, 6379 by default, not e.g. the dashboard's 8265?)",
        )
    except ConnectionError as err:  # Ray's own "could not find / connect to" (an OSError without errno)
        raise UserError(f"cannot reach the Ray cluster at {address} ({err}): {START_HINT}") from None
    finally:
        worker_log.removeFilter(note)


class _RayConnection:
    """This process's use of Ray: joined or started on first use, shut down with the last pool if started here."""

    users = 0
    started_here = False

    @classmethod
    def acquire(cls, address: str | None, workers: int) -> Any:
        try:
            import ray
        except ImportError as err:
            raise UserError(
                "backend 'ray': Ray is not installed here: pip install -e '.[ray]' (or pip install ray)"
            ) from err
        if not ray.is_initialized():
            options: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False}
            if address is None or address == "local":  # a new cluster, even if `ray start` made one here
                options["num_cpus"] = max(workers, os.cpu_count() or 1)
                ray.init(address="local", **options)
            else:
                join_cluster(ray, address, options)
            cls.started_here = True
        cls.users += 1
        return ray

    @classmethod
    def release(cls) -> None:
        import ray

        cls.users -= 1
        if cls.users == 0 and cls.started_here:
            ray.shutdown()
            cls.started_here = False


class RayEnvWorker:
    """The Ray actor of the ray backend: one worker's jobs and envs (a
    :class:`grasp_env.collection.pool.WorkerState`)."""

    def __init__(self) -> None:
        self.state = WorkerState()

    def where(self) -> tuple[int, str]:
        """Its process id and host name (returns once the actor is up)."""
        import socket

        return os.getpid(), socket.gethostname()

    def install(self, key: int, payload: bytes) -> None:
        self.state.install(key, payload)

    def run(self, key: int, item: Any) -> tuple[Any, float]:
        return self.state.run(key, item)


@dataclass
class _Actor:
    handle: Any
    ready_ref: Any  # the pending where() call; None once up
    name: str = "a Ray actor (starting)"
    tasks: dict[Any, Task] = field(default_factory=dict)  # result ref -> task, in the order it runs them
    jobs: set[int] = field(default_factory=set)


class RayPool(WorkerPool):
    backend = "ray"

    def __init__(self, workers: int, address: str | None, depth: int, max_attempts: int) -> None:
        super().__init__(workers, depth, max_attempts)
        self._ray = ray = _RayConnection.acquire(address, workers)
        self._lost = (
            ray.exceptions.RayActorError,
            ray.exceptions.WorkerCrashedError,
            ray.exceptions.ObjectLostError,
            ray.exceptions.NodeDiedError,
        )
        self._actor_class = ray.remote(num_cpus=1, max_restarts=0, max_task_retries=0)(RayEnvWorker)
        self._payloads: dict[int, Any] = {}
        self._actors: list[_Actor] = []
        try:
            cpus = ray.cluster_resources().get("CPU", 0)
            if workers > cpus:
                warnings.warn(
                    f"workers={workers} but the Ray cluster has {cpus:g} CPUs: the actors beyond them wait "
                    "for CPUs, the others do the work",
                    stacklevel=3,
                )
            self._actors = [self._start() for _ in range(workers)]
        except BaseException:
            self.close()
            raise
        self._opened = time.monotonic()
        self._warned = False

    def _start(self) -> _Actor:
        handle = self._actor_class.remote()
        return _Actor(handle, handle.where.remote())

    @property
    def in_flight(self) -> int:
        return len(self._queue) + sum(len(a.tasks) for a in self._actors)

    def _new_job(self, key: int, job: Job) -> None:
        self._payloads[key] = self._ray.put(pickle.dumps(job, protocol=pickle.HIGHEST_PROTOCOL))

    def _dispatch(self) -> None:
        up = [a for a in self._actors if a.ready_ref is None]
        while self._queue and up:
            actor = min(up, key=lambda a: len(a.tasks))
            if len(actor.tasks) >= self.depth:
                return
            task = self._queue.popleft()
            if task.job_key not in actor.jobs:
                actor.handle.install.remote(task.job_key, self._payloads[task.job_key])
                actor.jobs.add(task.job_key)
            actor.tasks[actor.handle.run.remote(task.job_key, task.item)] = task

    def wait(self, timeout: float = POLL_S) -> list[Finished]:
        ray = self._ray
        self._dispatch()
        refs = [ref for a in self._actors for ref in a.tasks] + [
            a.ready_ref for a in self._actors if a.ready_ref is not None
        ]
        if not refs:
            return []
        first, _ = ray.wait(refs, num_returns=1, timeout=timeout)
        if not first:
            self._warn_if_none_started()
            return []
        received_from = time.perf_counter()
        ready = set(ray.wait(refs, num_returns=len(refs), timeout=0)[0]) | set(first)
        finished: list[Finished] = []
        for actor in list(self._actors):
            if actor.ready_ref is not None and actor.ready_ref in ready:
                self._started(actor)
            for ref in list(actor.tasks):
                if ref not in ready:
                    break  # an actor runs its items in order
                try:
                    result, cpu_s = ray.get(ref)
                except self._lost as err:
                    self._replace(actor, f"{actor.name} died ({_first_line(err)})")
                    break
                except ray.exceptions.RayTaskError as err:
                    raise JobFailed(f"{actor.tasks[ref].label} failed in {actor.name}:\n{err}") from None
                finished.append(Finished(actor.tasks.pop(ref).tag, result, cpu_s))
        self._dispatch()
        self.receive_s += time.perf_counter() - received_from
        return finished

    def _warn_if_none_started(self) -> None:
        if (
            self._warned
            or any(a.ready_ref is None for a in self._actors)
            or time.monotonic() - self._opened < RAY_START_WARNING_S
        ):
            return
        self._warned = True
        free = self._ray.available_resources().get("CPU", 0)
        warnings.warn(
            f"none of the {self.workers} Ray actors started in {RAY_START_WARNING_S:g} s: the cluster has "
            f"{free:g} of {self._ray.cluster_resources().get('CPU', 0):g} CPUs free (another pool or job "
            "holding them?); waiting on",
            stacklevel=3,
        )

    def _started(self, actor: _Actor) -> None:
        try:
            pid, host = self._ray.get(actor.ready_ref)
        except self._lost as err:
            raise WorkerCrashed(
                f"a Ray actor died before it started ({_first_line(err)}); is grasp-features "
                f"installed, at this version, on every node?\n{err}"
            ) from None
        actor.ready_ref, actor.name = None, f"Ray actor pid {pid} on {host}"

    def _replace(self, actor: _Actor, reason: str) -> None:
        tasks = list(actor.tasks.values())
        try:
            self._ray.kill(actor.handle, no_restart=True)
        except Exception:
            pass
        self._actors[self._actors.index(actor)] = self._start()
        self._requeue(tasks, reason)

    def close(self) -> None:
        for actor in self._actors:
            try:
                self._ray.kill(actor.handle, no_restart=True)
            except Exception:
                pass
        self._actors.clear()
        self._queue.clear()
        _RayConnection.release()


def _first_line(err: BaseException) -> str:
    lines = [line.strip() for line in str(err).splitlines() if line.strip()]
    return f"{type(err).__name__}: {lines[0] if lines else ''}"
