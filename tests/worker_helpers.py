"""Helpers of the worker-pool tests: policies that fail as a worker can and a job that probes its worker (shipped to
the workers, so they live in a module that Ray's workers import too), a fixed clock for byte-identical files, and
the tests' Ray connections."""

from __future__ import annotations

import datetime
import os
import signal
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest

from grasp_env.collection.policies import QuasiRandomPolicy
from grasp_env.collection.pool import EnvCache, EnvSpec

TESTS = Path(__file__).resolve().parent

#: Calls of a KillingPolicy in this process, per marker.
_CALLS: dict[str, int] = {}


@dataclass(frozen=True)
class KillingPolicy:
    """The quasi-random policy, except that it SIGKILLs its own process (as a segfault in the simulator
    would) on its ``kill_at``-th call in that process, once per ``marker`` file, which it creates then. It
    describes itself as the quasi-random policy, so the file it makes is that policy's."""

    marker: str
    kill_at: int
    policy: QuasiRandomPolicy = field(default_factory=QuasiRandomPolicy)

    def __call__(self, observation, info, rng):
        _CALLS[self.marker] = _CALLS.get(self.marker, 0) + 1
        if _CALLS[self.marker] == self.kill_at:
            try:
                os.close(os.open(self.marker, os.O_CREAT | os.O_EXCL | os.O_WRONLY))
            except FileExistsError:
                pass  # another worker was killed already
            else:
                os.kill(os.getpid(), signal.SIGKILL)
        return self.policy(observation, info, rng)

    def describe(self) -> dict:
        return self.policy.describe()


@dataclass(frozen=True)
class SlowPolicy:
    """The quasi-random policy, ``delay_s`` slower per grasp: a run lasts long enough to lose a node in it."""

    delay_s: float = 0.05
    policy: QuasiRandomPolicy = field(default_factory=QuasiRandomPolicy)

    def __call__(self, observation, info, rng):
        time.sleep(self.delay_s)
        return self.policy(observation, info, rng)

    def describe(self) -> dict:
        return self.policy.describe()


@dataclass(frozen=True)
class EnvProbe:
    """A job that says which worker ran it, on which of its envs, and how many envs it holds."""

    env: EnvSpec

    def __call__(self, envs: EnvCache, item: int) -> tuple[int, int, int, int]:
        return item, os.getpid(), id(envs.get(self.env)), len(envs)


class FixedClock(datetime.datetime):
    """A clock at one instant: files written under it have the same creation time."""

    @classmethod
    def now(cls, tz=None):
        return datetime.datetime(2024, 1, 1, tzinfo=tz)


def import_ray() -> Any:
    """ray; CI installs it (scripts/setup.sh) and must test it, elsewhere its tests are skipped without it."""
    return __import__("ray") if os.environ.get("CI") else pytest.importorskip("ray")


def ray_runtime_env() -> dict:
    """The runtime env of the tests' Ray connections: its workers import this module (the policies above)."""
    path = os.pathsep.join(p for p in (str(TESTS), os.environ.get("PYTHONPATH")) if p)
    return {"env_vars": {"PYTHONPATH": path}}
