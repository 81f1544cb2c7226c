"""The worker pool's interface and what its backends share: how a worker builds its envs (:class:`EnvSpec`) and
keeps them (:class:`EnvCache`), the job it runs (:class:`Job`) and its state (:class:`WorkerState`), the pool
(:class:`WorkerPool`: submit items, wait for their results, close), the pool of ``workers=0`` that runs in this
process (:class:`InProcessPool`), and the driver loop that keeps a pool full (:func:`drive`, :func:`run_all`).

The backends are :mod:`grasp_env.collection.local_pool` and :mod:`grasp_env.collection.ray_pool`;
:func:`grasp_env.collection.workers.open_pool` opens a pool. This module imports neither the simulator nor
gymnasium until a worker builds an env.
"""

from __future__ import annotations

import json
import pickle
import time
import traceback
from abc import ABC, abstractmethod
from collections import deque
from collections.abc import Callable, Hashable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any, Protocol, TypeVar

from grasp_env.conventions import CLEAR_ENV_ID, QUALIFIED_CLEAR_ENV_ID

#: Items queued per worker.
DEFAULT_DEPTH = 2
#: How often an item may have its worker die under it before :class:`WorkerCrashed`.
MAX_ATTEMPTS = 3
#: The longest a pool waits for results before it returns to its driver loop (s).
POLL_S = 1.0
#: What names an item :func:`drive` submits; its result comes back with it.
Tag = TypeVar("Tag", bound=Hashable)


# ----------------------------------------------------------------------------------------------------
# What a worker holds


@dataclass(frozen=True)
class EnvSpec:
    """How a worker builds an env: ``gymnasium.make(env_id, **kwargs)`` (kwargs JSON-able; the key of the env)."""

    env_id: str
    kwargs_json: str

    @classmethod
    def of(cls, env_id: str, kwargs: Mapping[str, Any]) -> EnvSpec:
        try:
            return cls(env_id, json.dumps(dict(kwargs), sort_keys=True, default=_json_scalar))
        except TypeError as err:
            raise TypeError(
                f"env kwargs: expected JSON-able values (they key a worker's envs), got {kwargs!r}: {err}"
            ) from None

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


class WorkerState:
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
        except Exception:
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

    tag: Any  # what the driver submitted (of its own tag type, see drive), handed back unexamined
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
class Task:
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
        self._queue: deque[Task] = deque()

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
        self._queue.append(Task(tag, self._job_keys[id(job)], item, label))
        self._dispatch()

    @abstractmethod
    def wait(self, timeout: float = POLL_S) -> list[Finished]:
        """The results that finished, waiting up to ``timeout`` s for the first; [] when none did."""

    @abstractmethod
    def close(self) -> None:
        """Stop the workers now (items in flight are abandoned)."""

    @abstractmethod
    def _new_job(self, key: int, job: Job) -> None:
        """Called once per job, before its first item."""

    @abstractmethod
    def _dispatch(self) -> None:
        """Hand queued items to workers with room."""

    def _requeue(self, tasks: Sequence[Task], reason: str) -> None:
        """A worker died holding ``tasks`` (in the order it runs them; the first was running): queue them again,
        first in line, or raise WorkerCrashed for the first when it has used up its attempts."""
        if not tasks:
            return
        tasks[0].attempts += 1
        if tasks[0].attempts >= self.max_attempts:
            raise WorkerCrashed(
                f"{reason} while running {tasks[0].label}; a worker died under it "
                f"{tasks[0].attempts} times (max_attempts={self.max_attempts})"
            )
        for i, task in enumerate(tasks):
            self.retries.append(Retry(task.label, reason + (" while running it" if i == 0 else " with it queued")))
        self._queue.extendleft(reversed(tasks))

    def __enter__(self) -> WorkerPool:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()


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

    def add(self, other: DriveStats) -> None:
        for name in ("items", "wall_s", "driver_s", "driver_cpu_s", "worker_cpu_s"):
            setattr(self, name, getattr(self, name) + getattr(other, name))

    def to_dict(self) -> dict[str, float]:
        per = 1 / self.items if self.items else float("nan")
        return {
            "items": self.items,
            "wall_s": self.wall_s,
            "driver_s": self.driver_s,
            "driver_cpu_s": self.driver_cpu_s,
            "worker_cpu_s": self.worker_cpu_s,
            "driver_s_per_item": self.driver_s * per,
            "driver_cpu_s_per_item": self.driver_cpu_s * per,
            "worker_cpu_s_per_item": self.worker_cpu_s * per,
        }


def drive(
    pool: WorkerPool,
    job: Job,
    next_item: Callable[[], tuple[Tag, Any, str] | None],
    accept: Callable[[Tag, Any], None],
    flush: Callable[[], None] | None = None,
) -> DriveStats:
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


def run_all(
    pool: WorkerPool, job: Job, items: Sequence[Any], labels: Sequence[str] | None = None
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


class InProcessPool(WorkerPool):
    """Runs each item in this process when :meth:`wait` is called; a job's exception propagates as it is."""

    backend = "in-process"

    def __init__(self) -> None:
        super().__init__(0, 1, 1)
        self.state = WorkerState()

    @property
    def envs(self) -> EnvCache:
        """The envs of this process's worker."""
        return self.state.envs

    @property
    def in_flight(self) -> int:
        return len(self._queue)

    def _new_job(self, key: int, job: Job) -> None:
        self.state.add(key, job)  # no pickling: the same object

    def _dispatch(self) -> None:
        """Nothing to hand out: :meth:`wait` runs the queued items here, one per call."""

    def wait(self, timeout: float = POLL_S) -> list[Finished]:
        if not self._queue:
            return []
        task = self._queue.popleft()
        return [Finished(task.tag, *self.state.run(task.job_key, task.item))]

    def close(self) -> None:
        self._queue.clear()
        self.state.envs.close()
