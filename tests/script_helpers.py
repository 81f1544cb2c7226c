"""Helpers of the tests that run the scripts: where the scripts are, running one in a fresh interpreter with this
checkout's packages first on the path, and reading the figures it prints."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
SCRIPTS = REPO / "scripts"
#: The benchmark and maintenance programs.
BENCH = SCRIPTS / "bench"
#: A number as the scripts print them: 12, -0.5, +1.0, 3e-05, 1,234 (thousands separators), nan.
NUMBER = re.compile(r"[-+]?(?:\d{1,3}(?:,\d{3})+|\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?|\bnan\b")


def user_scripts() -> list[Path]:
    """The user commands, scripts/*.py."""
    return sorted(SCRIPTS.glob("*.py"))


def bench_programs() -> list[Path]:
    """The benchmark and maintenance programs, scripts/bench/*.py."""
    return sorted(BENCH.glob("*.py"))


def all_scripts() -> list[Path]:
    """Every script: the user commands, then the benchmark and maintenance programs."""
    return user_scripts() + bench_programs()


def script_path(name: str) -> Path:
    """The script called ``name`` (e.g. ``"collect.py"``), in scripts/ or scripts/bench/."""
    found = [path for path in all_scripts() if path.name == name]
    if len(found) != 1:
        raise LookupError(f"{len(found)} scripts are called {name!r}: {found}")
    return found[0]


def script_env() -> dict[str, str]:
    """The environment of a script's process: this one's, with this checkout first on PYTHONPATH (so its packages
    win over an installed copy) and without GRASP_DEBUG (a user error stays one line)."""
    env = {k: v for k, v in os.environ.items() if k != "GRASP_DEBUG"}
    env["PYTHONPATH"] = os.pathsep.join(p for p in (str(REPO), os.environ.get("PYTHONPATH")) if p)
    return env


def start_script(script: str | Path, *args: str, cwd: Path) -> subprocess.Popen:
    """``python <script> <args>`` started in ``cwd``; ``script`` is a path or a name for :func:`script_path`."""
    path = script if isinstance(script, Path) else script_path(script)
    return subprocess.Popen(
        [sys.executable, str(path), *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=cwd,
        env=script_env(),
    )


def finish(proc: subprocess.Popen, timeout: float = 300) -> subprocess.CompletedProcess:
    """The finished run of a started script (killed after ``timeout`` seconds)."""
    try:
        out, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, err = proc.communicate()
        raise AssertionError(f"{proc.args} ran over {timeout} s:\n{out}\n{err}") from None
    return subprocess.CompletedProcess(proc.args, proc.returncode, out, err)


def run_script(script: str | Path, *args: str, cwd: Path, timeout: float = 300) -> subprocess.CompletedProcess:
    """``python <script> <args>`` run to the end in ``cwd``."""
    return finish(start_script(script, *args, cwd=cwd), timeout)


def run_ok(script: str | Path, *args: str, cwd: Path, timeout: float = 300) -> str:
    """The stdout of a run that must exit 0 with no traceback (its output is in the message when it does not)."""
    done = run_script(script, *args, cwd=cwd, timeout=timeout)
    assert done.returncode == 0 and "Traceback" not in done.stderr, (
        f"{' '.join(map(str, done.args))} exited {done.returncode}:\n{done.stdout}\n{done.stderr}"
    )
    return done.stdout


def numbers(text: str) -> list[float]:
    """Every number in ``text``, in order."""
    return [float(match.replace(",", "")) for match in NUMBER.findall(text)]


def lines_starting(output: str, prefix: str) -> list[str]:
    """The lines of ``output`` that start with ``prefix`` (leading blanks ignored)."""
    return [line for line in output.splitlines() if line.lstrip().startswith(prefix)]


def one_line(output: str, prefix: str) -> str:
    """The one line of ``output`` that starts with ``prefix``."""
    found = lines_starting(output, prefix)
    assert len(found) == 1, f"{len(found)} lines start with {prefix!r} in:\n{output}"
    return found[0]
