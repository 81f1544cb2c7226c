"""Every script (scripts/*.py and scripts/bench/*.py, found by glob, so a new one is covered) answers ``--help``:
exit status 0 and a usage line that names it. A script that no longer imports (a module moved, a name renamed)
fails here, whatever it does."""

from __future__ import annotations

import os
import re
import subprocess
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest
from script_helpers import REPO, all_scripts, run_script

SCRIPTS = all_scripts()


@pytest.fixture(scope="module")
def help_runs(tmp_path_factory) -> dict[Path, subprocess.CompletedProcess]:
    """``python <script> --help`` of every script, as many at a time as there are cores (most of a run is starting
    the interpreter and importing)."""
    cwd = tmp_path_factory.mktemp("help")
    with ThreadPoolExecutor(max_workers=os.cpu_count() or 2) as pool:
        runs = {path: pool.submit(run_script, path, "--help", cwd=cwd, timeout=120) for path in SCRIPTS}
        return {path: run.result() for path, run in runs.items()}


def test_scripts_are_found_and_their_names_are_unique():
    names = [path.name for path in SCRIPTS]
    assert {"collect.py", "train.py", "bench_env.py", "validate_physics.py"} <= set(names)
    assert len(names) == len(set(names)), "a script of scripts/bench/ is called like one of scripts/"


@pytest.mark.parametrize("path", SCRIPTS, ids=[path.relative_to(REPO / "scripts").as_posix() for path in SCRIPTS])
def test_help_exits_0_and_its_usage_names_the_script(path, help_runs):
    run = help_runs[path]
    assert run.returncode == 0, f"{path.name} --help exited {run.returncode}:\n{run.stderr}"
    assert "Traceback" not in run.stderr, run.stderr
    assert re.match(rf"usage: {re.escape(path.name)}(\s|$)", run.stdout), run.stdout[:300]
