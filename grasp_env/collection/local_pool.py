"""The ``local`` backend of the worker pool: ``workers`` processes on this machine (forkserver, one pipe each); a
worker that dies is replaced and its items are run again (:class:`grasp_env.collection.pool.WorkerPool`)."""

from __future__ import annotations

import multiprocessing
import pickle
import signal
import time
import traceback
from collections import deque
from dataclasses import dataclass, field
from multiprocessing.connection import Connection, wait
from typing import Any

from grasp_env.collection.pool import POLL_S, Finished, Job, JobFailed, Task, WorkerPool, WorkerState


def _local_worker_main(conn: Connection) -> None:
    """A worker process: install jobs and run items until told to stop or the driver goes away."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the driver's to handle
    state = WorkerState()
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
            except Exception:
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
    tasks: deque[Task] = field(default_factory=deque)
    jobs: set[int] = field(default_factory=set)


class LocalPool(WorkerPool):
    backend = "local"

    def __init__(self, workers: int, depth: int, max_attempts: int) -> None:
        super().__init__(workers, depth, max_attempts)
        self._context = multiprocessing.get_context("forkserver")
        # Workers fork from a server that has the simulator imported already.
        self._context.set_forkserver_preload(["grasp_env.collection.local_pool", "grasp_env.envs.grasp_tuple"])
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
