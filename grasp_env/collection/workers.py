"""One pool of env workers for every job that runs many scenes: collection (:mod:`grasp_env.collection.collector`), evaluation
(``learners.evaluation.closed_loop.TrialRunner``) and any job that runs several steps on one env (a clearing episode).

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

import json
import multiprocessing
import os
import pickle
import signal
import time
import traceback
import warnings
from abc import ABC, abstractmethod
from collections import deque
from contextlib import contextmanager
from dataclasses import dataclass, field
from multiprocessing.connection import Connection, wait
from typing import Any, Callable, Hashable, Iterator, Mapping, Protocol, Sequence

from grasp_env.conventions import CLEAR_ENV_ID, QUALIFIED_CLEAR_ENV_ID
from grasp_env.errors import UserError
from grasp_env.validate import check_choice, check_int

#: The backends of :func:`open_pool`.
BACKENDS = ("local", "ray")
#: Items queued per worker.
DEFAULT_DEPTH = 2
#: How often an item may have its worker die under it before :class:`WorkerCrashed`.
MAX_ATTEMPTS = 3
#: The longest a pool waits for results before it returns to its driver loop (s).
POLL_S = 1.0
#: A Ray pool none of whose actors started in this long (s) warns that the cluster has no CPU free for them.
RAY_START_WARNING_S = 60.0


def check_backend(backend: str, address: str | None, workers: int) -> None:
    """Raise UserError (a ValueError) unless ``backend``, ``address`` and ``workers`` go together (see the module
    docstring)."""
    check_choice("backend", backend, BACKENDS, error=UserError)
    if address is not None:
        if not isinstance(address, str) or not address.strip():
            raise UserError(f"address: expected a Ray address such as 'auto' or 'host:6379', got {address!r}")
        if backend != "ray":
            raise UserError(f"address: only the ray backend joins a cluster, got address={address!r} with "
                            f"backend={backend!r}")
    if backend == "ray" and workers == 0:
        raise UserError("workers: the ray backend needs workers >= 1 (workers=0 runs in this process)")


# ----------------------------------------------------------------------------------------------------
# What a worker holds


@dataclass(frozen=True)
class EnvSpec:
    """How a worker builds an env: ``gymnasium.make(env_id, **kwargs)`` (kwargs JSON-able; the key of the env)."""

    env_id: str
    kwargs_json: str

    @classmethod
    def of(cls, env_id: str, kwargs: Mapping[str, Any]) -> "EnvSpec":
        try:
            return cls(env_id, json.dumps(dict(kwargs), sort_keys=True, default=_json_scalar))
        except TypeError as err:
            raise TypeError(f"env kwargs: expected JSON-able values (they key a worker's envs), got {kwargs!r}: "
                            f"{err}") from None

    @property
    def kwargs(self) -> dict[str, Any]:
        return json.loads(self.kwargs_json)

    @property
    def several_objects_per_scene(self) -> bool:
        """Whether the env's scenes hold several objects (a pile or packed layout, or a GraspClear-v0)."""
        default = "pile" if self.env_id in (CLEAR_ENV_ID, QUALIFIED_CLEAR_ENV_ID) else "single"
        return self.kwargs.get("layout", default) != "single"

    def make(self) -> Any:
        import gymnasium

        return gymnasium.make(self.env_id, disable_env_checker=True, **self.kwargs)


def _json_scalar(value: Any) -> Any:
    """numpy scalars as Python numbers (``json.dumps``'s ``default``)."""
    if hasattr(value, "item") and getattr(value, "shape", None) == ():
        return value.item()
    raise TypeError(f"{type(value).__name__} {value!r} is not JSON-able")


class EnvCache:
    """A worker's envs, one per :class:`EnvSpec`, each built on first use and kept until :meth:`close`."""

    def __init__(self) -> None:
        self._envs: dict[EnvSpec, Any] = {}

    def get(self, spec: EnvSpec) -> Any:
        if spec not in self._envs:
            self._envs[spec] = spec.make()
        return self._envs[spec]

    @contextmanager
    def for_scene(self, spec: EnvSpec) -> Iterator[Any]:
        """An env of ``spec`` for a job that plays one scene (or clearing round) from its start: the cached one
        when a scene holds one object; a freshly made one, closed after the job, when it holds several (a pile
        or packed layout, and every GraspClear-v0). A pybullet world's internal order (its collision objects
        and contact manifolds, which every collision-filter change reshuffles) follows the world's history, and
        the contact-rich physics of several objects follows that order: on a reused env a pile drawn from a
        seed, and a clearing round, depended on the scenes the worker had played before (measured: 1 of 8 piles
        of 3 objects, 1 of 12 analytic clearing rounds), and so on which items a worker happened to get. Made
        afresh, the job's result depends on its item only, for any number of workers and either backend."""
        if spec.several_objects_per_scene:
            env = spec.make()
            try:
                yield env
            finally:
                env.close()
        else:
            yield self.get(spec)

    def __len__(self) -> int:
        return len(self._envs)

    def close(self) -> None:
        for env in self._envs.values():
            env.close()
        self._envs.clear()


class Job(Protocol):
    """What workers run: ``job(envs, item) -> result``; picklable, deterministic by ``item``."""

    def __call__(self, envs: EnvCache, item: Any) -> Any: ...


class _WorkerState:
    """The jobs a worker was given (by key) and its envs: the same in a process and in a Ray actor."""

    def __init__(self) -> None:
        self.envs = EnvCache()
        self._jobs: dict[int, Any] = {}
        self._broken: dict[int, str] = {}

    def add(self, key: int, job: Job) -> None:
        self._jobs[key] = job

    def install(self, key: int, payload: bytes) -> None:
        """Add the pickled job ``payload``; a job that does not unpickle here fails each of its items."""
        try:
            self.add(key, pickle.loads(payload))
        except Exception:  # noqa: BLE001 - reported by every run of the job
            self._broken[key] = traceback.format_exc()

    def run(self, key: int, item: Any) -> tuple[Any, float]:
        """The job's result on ``item`` and the CPU seconds it took in this worker."""
        if key in self._broken:
            raise RuntimeError(f"the job could not be unpickled in this worker:\n{self._broken[key]}")
        start = time.process_time()
        result = self._jobs[key](self.envs, item)
        return result, time.process_time() - start


# ----------------------------------------------------------------------------------------------------
# The pool's interface


class WorkerCrashed(RuntimeError):
    """An item's worker died under it (not by an exception of Python) ``max_attempts`` times."""


class JobFailed(RuntimeError):
    """A job raised an exception in a worker; the message holds the worker's traceback."""


@dataclass(frozen=True)
class Finished:
    """A result: the driver's ``tag`` of the item, the job's result, the CPU seconds it took in the worker."""

    tag: Hashable
    result: Any
    worker_cpu_s: float


@dataclass(frozen=True)
class Retry:
    """An item run again: its label, and why (the worker that died, and how)."""

    label: str
    reason: str

    def to_dict(self) -> dict[str, str]:
        return {"item": self.label, "reason": self.reason}


@dataclass
class _Task:
    tag: Hashable
    job_key: int
    item: Any
    label: str
    attempts: int = 0  # times its worker died while running it


class WorkerPool(ABC):
    """Workers with envs; :meth:`submit` items, :meth:`wait` for results as they finish, :meth:`close` (or
    use as a context manager). Call it from one thread."""

    backend: str

    def __init__(self, workers: int, depth: int, max_attempts: int) -> None:
        self.workers = workers
        self.depth = depth
        self.max_attempts = max_attempts
        self.retries: list[Retry] = []
        self.receive_s = 0.0  # wall time in wait() taking results in, not waiting for them
        self._job_keys: dict[int, int] = {}
        self._jobs: list[Any] = []  # kept alive so that id() keys stay unique
        self._queue: deque[_Task] = deque()

    @property
    def capacity(self) -> int:
        """Items the pool holds at once (running and queued)."""
        return max(self.workers, 1) * self.depth

    @property
    @abstractmethod
    def in_flight(self) -> int:
        """Items submitted and not yet returned by :meth:`wait`."""

    def has_room(self) -> bool:
        return self.in_flight < self.capacity

    def submit(self, tag: Hashable, job: Job, item: Any, label: str) -> None:
        """Queue ``job(envs, item)``; its result comes back from :meth:`wait` with ``tag``. ``label`` names the
        item in messages (e.g. ``"scene 5 (object 'bar', 10 trials)"``)."""
        if id(job) not in self._job_keys:
            self._job_keys[id(job)] = len(self._jobs)
            self._jobs.append(job)
            self._new_job(self._job_keys[id(job)], job)
        self._queue.append(_Task(tag, self._job_keys[id(job)], item, label))
        self._dispatch()

    @abstractmethod
    def wait(self, timeout: float = POLL_S) -> list[Finished]:
        """The results that finished, waiting up to ``timeout`` s for the first; [] when none did."""

    @abstractmethod
    def close(self) -> None:
        """Stop the workers now (items in flight are abandoned)."""

    def _new_job(self, key: int, job: Job) -> None:
        """Called once per job, before its first item."""

    def _dispatch(self) -> None:
        """Hand queued items to workers with room."""

    def _requeue(self, tasks: Sequence[_Task], reason: str) -> None:
        """A worker died holding ``tasks`` (in the order it runs them; the first was running): queue them again,
        first in line, or raise WorkerCrashed for the first when it has used up its attempts."""
        if not tasks:
            return
        tasks[0].attempts += 1
        if tasks[0].attempts >= self.max_attempts:
            raise WorkerCrashed(f"{reason} while running {tasks[0].label}; a worker died under it "
                                f"{tasks[0].attempts} times (max_attempts={self.max_attempts})")
        for i, task in enumerate(tasks):
            self.retries.append(Retry(task.label, reason + (" while running it" if i == 0 else
                                                            " with it queued")))
        self._queue.extendleft(reversed(tasks))

    def __enter__(self) -> "WorkerPool":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()


def open_pool(workers: int, backend: str = "local", address: str | None = None, depth: int = DEFAULT_DEPTH,
              max_attempts: int = MAX_ATTEMPTS) -> WorkerPool:
    """A pool of ``workers`` env workers on ``backend`` (``workers=0``: in this process); see the module docstring."""
    workers = check_int("workers", workers, 0)
    depth = check_int("depth", depth, 1)
    max_attempts = check_int("max_attempts", max_attempts, 1)
    check_backend(backend, address, workers)
    if workers == 0:
        return _InProcessPool()
    if backend == "ray":
        return _RayPool(workers, address, depth, max_attempts)
    return _LocalPool(workers, depth, max_attempts)


# ----------------------------------------------------------------------------------------------------
# Driving a pool


@dataclass
class DriveStats:
    """What a :func:`drive` loop cost: items, wall time; the driver's time spent on them (``driver_s``: submitting,
    taking results in and accepting them, not waiting; what bounds the workers one driver can feed) and its
    process CPU time; the CPU seconds the items took in the workers."""

    items: int = 0
    wall_s: float = 0.0
    driver_s: float = 0.0
    driver_cpu_s: float = 0.0
    worker_cpu_s: float = 0.0

    def add(self, other: "DriveStats") -> None:
        for name in ("items", "wall_s", "driver_s", "driver_cpu_s", "worker_cpu_s"):
            setattr(self, name, getattr(self, name) + getattr(other, name))

    def to_dict(self) -> dict[str, float]:
        per = 1 / self.items if self.items else float("nan")
        return {"items": self.items, "wall_s": self.wall_s, "driver_s": self.driver_s,
                "driver_cpu_s": self.driver_cpu_s, "worker_cpu_s": self.worker_cpu_s,
                "driver_s_per_item": self.driver_s * per, "driver_cpu_s_per_item": self.driver_cpu_s * per,
                "worker_cpu_s_per_item": self.worker_cpu_s * per}


def drive(pool: WorkerPool, job: Job, next_item: Callable[[], tuple[Hashable, Any, str] | None],
          accept: Callable[[Hashable, Any], None], flush: Callable[[], None] | None = None) -> DriveStats:
    """Keep ``pool`` full from ``next_item()`` (``(tag, item, label)``, or None for nothing now) and hand each
    result to ``accept(tag, result)`` as it arrives, until nothing is in flight and ``next_item`` has nothing.
    ``flush()`` follows each batch of results that arrived together (to store them with one fsync)."""
    stats = DriveStats()
    start, cpu_start, received = time.perf_counter(), time.process_time(), pool.receive_s
    busy = 0.0
    while True:
        busy_from = time.perf_counter()
        while pool.has_room() and (entry := next_item()) is not None:
            pool.submit(entry[0], job, entry[1], entry[2])
        busy += time.perf_counter() - busy_from
        if pool.in_flight == 0:
            break
        finished = pool.wait(POLL_S)
        busy_from = time.perf_counter()
        for done in finished:
            accept(done.tag, done.result)
            stats.items += 1
            stats.worker_cpu_s += done.worker_cpu_s
        if finished and flush is not None:
            flush()
        busy += time.perf_counter() - busy_from
    stats.wall_s = time.perf_counter() - start
    stats.driver_s = busy + pool.receive_s - received
    stats.driver_cpu_s = time.process_time() - cpu_start
    return stats


def run_all(pool: WorkerPool, job: Job, items: Sequence[Any], labels: Sequence[str] | None = None
            ) -> tuple[list[Any], DriveStats]:
    """``[job(envs, item) for item in items]`` on ``pool`` (in the order of ``items``), and what it cost."""
    results: dict[int, Any] = {}
    pending = iter(range(len(items)))

    def next_item() -> tuple[int, Any, str] | None:
        i = next(pending, None)
        return None if i is None else (i, items[i], labels[i] if labels is not None else f"item {i}")

    stats = drive(pool, job, next_item, results.__setitem__)
    return [results[i] for i in range(len(items))], stats


# ----------------------------------------------------------------------------------------------------
# workers = 0: in this process


class _InProcessPool(WorkerPool):
    """Runs each item in this process when :meth:`wait` is called; a job's exception propagates as it is."""

    backend = "in-process"

    def __init__(self) -> None:
        super().__init__(0, 1, 1)
        self.state = _WorkerState()

    @property
    def envs(self) -> EnvCache:
        """The envs of this process's worker."""
        return self.state.envs

    @property
    def in_flight(self) -> int:
        return len(self._queue)

    def _new_job(self, key: int, job: Job) -> None:
        self.state.add(key, job)  # no pickling: the same object

    def wait(self, timeout: float = POLL_S) -> list[Finished]:
        if not self._queue:
            return []
        task = self._queue.popleft()
        return [Finished(task.tag, *self.state.run(task.job_key, task.item))]

    def close(self) -> None:
        self._queue.clear()
        self.state.envs.close()


# ----------------------------------------------------------------------------------------------------
# local: processes on this machine


def _local_worker_main(conn: Connection) -> None:
    """A worker process: install jobs and run items until told to stop or the driver goes away."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the driver's to handle
    state = _WorkerState()
    try:
        while True:
            try:
                message = conn.recv()
            except (EOFError, OSError):
                return
            if message is None:
                return
            kind, key, payload = message
            if kind == "job":
                state.install(key, payload)
                continue
            try:
                reply: tuple = ("ok", *state.run(key, payload))
            except Exception:  # noqa: BLE001 - reported to the driver, which raises
                reply = ("error", traceback.format_exc())
            try:
                conn.send(reply)
            except (BrokenPipeError, OSError):
                return
    finally:
        state.envs.close()


def describe_exit(code: int | None) -> str:
    """How a process ended, from its exit code (negative: the signal)."""
    if code is not None and code < 0:
        try:
            return f"killed by {signal.Signals(-code).name}"
        except ValueError:
            return f"killed by signal {-code}"
    return f"exit code {code}"


@dataclass
class _Process:
    proc: Any
    conn: Connection
    tasks: deque[_Task] = field(default_factory=deque)
    jobs: set[int] = field(default_factory=set)


class _LocalPool(WorkerPool):
    backend = "local"

    def __init__(self, workers: int, depth: int, max_attempts: int) -> None:
        super().__init__(workers, depth, max_attempts)
        self._context = multiprocessing.get_context("forkserver")
        # Workers fork from a server that has the simulator imported already.
        self._context.set_forkserver_preload(["grasp_env.collection.workers", "grasp_env.envs.grasp_tuple"])
        self._payloads: dict[int, bytes] = {}
        self._procs: list[_Process] = []
        try:
            for _ in range(workers):
                self._procs.append(self._start())
        except BaseException:
            self.close()
            raise

    def _start(self) -> _Process:
        parent, child = self._context.Pipe()
        proc = self._context.Process(target=_local_worker_main, args=(child,), daemon=True)
        proc.start()
        child.close()
        return _Process(proc, parent)

    @property
    def in_flight(self) -> int:
        return len(self._queue) + sum(len(p.tasks) for p in self._procs)

    def _new_job(self, key: int, job: Job) -> None:
        self._payloads[key] = pickle.dumps(job, protocol=pickle.HIGHEST_PROTOCOL)

    def _dispatch(self) -> None:
        while self._queue:
            worker = min(self._procs, key=lambda p: len(p.tasks))
            if len(worker.tasks) >= self.depth:
                return
            task = self._queue.popleft()
            worker.tasks.append(task)
            try:
                if task.job_key not in worker.jobs:
                    worker.conn.send(("job", task.job_key, self._payloads[task.job_key]))
                    worker.jobs.add(task.job_key)
                worker.conn.send(("run", task.job_key, task.item))
            except (BrokenPipeError, OSError):
                pass  # it died: its sentinel says so at the next wait, and the task is run again

    def wait(self, timeout: float = POLL_S) -> list[Finished]:
        self._dispatch()
        sentinels = {p.proc.sentinel: p for p in self._procs}
        busy = {id(p.conn): p for p in self._procs if p.tasks}
        ready = wait([p.conn for p in busy.values()] + list(sentinels), timeout=timeout)
        received_from = time.perf_counter()
        finished: list[Finished] = []
        for item in ready:
            if isinstance(item, Connection):
                finished += self._receive(busy[id(item)])
        for item in ready:
            if not isinstance(item, Connection):
                worker = sentinels[item]
                finished += self._receive(worker)  # what it sent before it died
                self._replace(worker)
        self._dispatch()
        self.receive_s += time.perf_counter() - received_from
        return finished

    def _receive(self, worker: _Process) -> list[Finished]:
        out = []
        while worker.tasks:
            try:
                if not worker.conn.poll():
                    break
                reply = worker.conn.recv()
            except (EOFError, OSError):
                break  # it died: its sentinel says how
            task = worker.tasks.popleft()
            if reply[0] == "error":
                raise JobFailed(f"{task.label} failed in worker {worker.proc.pid}:\n{reply[1]}")
            out.append(Finished(task.tag, reply[1], reply[2]))
        return out

    def _replace(self, worker: _Process) -> None:
        worker.proc.join()
        reason = f"worker {worker.proc.pid} died ({describe_exit(worker.proc.exitcode)})"
        worker.conn.close()
        tasks = list(worker.tasks)
        self._procs[self._procs.index(worker)] = self._start()
        self._requeue(tasks, reason)

    def close(self) -> None:
        for worker in self._procs:
            if worker.proc.is_alive():
                worker.proc.terminate()
        for worker in self._procs:
            worker.proc.join(timeout=10)
            if worker.proc.is_alive():
                worker.proc.kill()
                worker.proc.join()
            worker.conn.close()
        self._procs.clear()
        self._queue.clear()


# ----------------------------------------------------------------------------------------------------
# ray: actors on a Ray cluster


class _RayConnection:
    """This process's use of Ray: joined or started on first use, shut down with the last pool if started here."""

    users = 0
    started_here = False

    @classmethod
    def acquire(cls, address: str | None, workers: int) -> Any:
        try:
            import ray
        except ImportError as err:
            raise UserError("backend 'ray': Ray is not installed here: pip install -e '.[ray]' (or pip install ray)"
                            ) from err
        if not ray.is_initialized():
            options: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False}
            if address is None:  # "local": a new cluster even if `ray start` made one here (init() would join it)
                address, options["num_cpus"] = "local", max(workers, os.cpu_count() or 1)
            ray.init(address=address, **options)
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
    """The Ray actor of the ray backend: one worker's jobs and envs (see :class:`_WorkerState`)."""

    def __init__(self) -> None:
        self.state = _WorkerState()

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
    tasks: dict[Any, _Task] = field(default_factory=dict)  # result ref -> task, in the order it runs them
    jobs: set[int] = field(default_factory=set)


class _RayPool(WorkerPool):
    backend = "ray"

    def __init__(self, workers: int, address: str | None, depth: int, max_attempts: int) -> None:
        super().__init__(workers, depth, max_attempts)
        self._ray = ray = _RayConnection.acquire(address, workers)
        self._lost = (ray.exceptions.RayActorError, ray.exceptions.WorkerCrashedError,
                      ray.exceptions.ObjectLostError, ray.exceptions.NodeDiedError)
        self._actor_class = ray.remote(num_cpus=1, max_restarts=0, max_task_retries=0)(RayEnvWorker)
        self._payloads: dict[int, Any] = {}
        self._actors: list[_Actor] = []
        try:
            cpus = ray.cluster_resources().get("CPU", 0)
            if workers > cpus:
                warnings.warn(f"workers={workers} but the Ray cluster has {cpus:g} CPUs: the actors beyond them wait "
                              "for CPUs, the others do the work", stacklevel=3)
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
        refs = [ref for a in self._actors for ref in a.tasks] + \
               [a.ready_ref for a in self._actors if a.ready_ref is not None]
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
        if self._warned or any(a.ready_ref is None for a in self._actors) or \
                time.monotonic() - self._opened < RAY_START_WARNING_S:
            return
        self._warned = True
        free = self._ray.available_resources().get("CPU", 0)
        warnings.warn(f"none of the {self.workers} Ray actors started in {RAY_START_WARNING_S:g} s: the cluster has "
                      f"{free:g} of {self._ray.cluster_resources().get('CPU', 0):g} CPUs free (another pool or job "
                      "holding them?); waiting on", stacklevel=3)

    def _started(self, actor: _Actor) -> None:
        try:
            pid, host = self._ray.get(actor.ready_ref)
        except self._lost as err:
            raise WorkerCrashed(f"a Ray actor died before it started ({_first_line(err)}); is grasp-features "
                                f"installed, at this version, on every node?\n{err}") from None
        actor.ready_ref, actor.name = None, f"Ray actor pid {pid} on {host}"

    def _replace(self, actor: _Actor, reason: str) -> None:
        tasks = list(actor.tasks.values())
        try:
            self._ray.kill(actor.handle, no_restart=True)
        except Exception:  # noqa: BLE001 - it is gone already
            pass
        self._actors[self._actors.index(actor)] = self._start()
        self._requeue(tasks, reason)

    def close(self) -> None:
        for actor in self._actors:
            try:
                self._ray.kill(actor.handle, no_restart=True)
            except Exception:  # noqa: BLE001 - gone already
                pass
        self._actors.clear()
        self._queue.clear()
        _RayConnection.release()


def _first_line(err: BaseException) -> str:
    lines = [line.strip() for line in str(err).splitlines() if line.strip()]
    return f"{type(err).__name__}: {lines[0] if lines else ''}"

