"""The progress of long stages (grasp_env.cli.open_progress): a bar on a terminal, plain lines at a bounded rate in
a log, and the scripts' progress when their stderr is a file."""

from __future__ import annotations

import io
import re
import time

import pytest
from script_helpers import run_script

import grasp_env.cli
from grasp_env.cli import duration, open_progress

LINE = re.compile(r"^stage: \d+/\d+ items \(\d+%\), (?:[\d.e+]+ items/s, \w+ left|none done in \w+)(?:, .*)?$")


class Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_durations_read_as_a_person_writes_them():
    assert [duration(s) for s in (0, 44.6, 60, 185, 3599, 3600, 7620)] == [
        "0s",
        "45s",
        "1m00s",
        "3m05s",
        "59m59s",
        "1h00m",
        "2h07m",
    ]


def test_lines_come_at_most_every_min_interval_while_the_work_advances():
    lines: list[str] = []
    with open_progress(1000, "stage", "item", lines.append, min_interval_s=0.2, max_interval_s=60) as progress:
        started = time.monotonic()
        while time.monotonic() - started < 1.0:
            progress.set_note("success 0.250")
            progress.update(1)
            time.sleep(0.001)
    advancing, last = lines[:-1], lines[-1]
    assert 2 <= len(advancing) <= 6, lines  # about 1.0 / 0.2, never one per update
    assert all(LINE.match(line) and line.endswith(", success 0.250") for line in advancing), lines
    assert re.match(r"^stage: \d+/1000 items in 1s \([\d.e+]+ items/s\), success 0.250$", last), last


def test_a_stage_that_stalls_still_says_so_every_max_interval():
    lines: list[str] = []
    with open_progress(10, "stage", "item", lines.append, min_interval_s=0.05, max_interval_s=0.2):
        time.sleep(0.9)  # no item finishes
    assert 3 <= len(lines) <= 6, lines
    assert all(line.startswith("stage: 0/10 items (0%), none done in ") for line in lines[:-1]), lines


def test_a_short_stage_prints_nothing_and_false_prints_nowhere(capsys):
    lines: list[str] = []
    with open_progress(3, "stage", "item", lines.append) as progress:
        progress.update(3)
    with open_progress(3, "stage", "item", False, min_interval_s=0, max_interval_s=0.01) as progress:
        time.sleep(0.05)
        progress.update(3)
    assert lines == [] and capsys.readouterr() == ("", "")


def test_stderr_gets_a_bar_on_a_terminal_and_plain_lines_in_a_file(monkeypatch):
    terminal, file = Terminal(), io.StringIO()
    for stream in (terminal, file):
        with open_progress(100, "stage", "item", True, stream=stream, min_interval_s=0, max_interval_s=60) as p:
            for _ in range(100):
                p.update(1)
    assert "\r" in terminal.getvalue() and "100/100" in terminal.getvalue()  # tqdm's frames
    assert "\r" not in file.getvalue()
    lines = file.getvalue().splitlines()
    assert len(lines) == 101 and all(LINE.match(line) for line in lines[:-1]) and "100/100 items in" in lines[-1]
    # The module's intervals are read when a progress opens (so a test or a program can set them).
    monkeypatch.setattr(grasp_env.cli, "MIN_INTERVAL_S", 3600.0)
    file = io.StringIO()
    with open_progress(100, "stage", "item", True, stream=file) as p:
        p.update(100)
    assert file.getvalue() == ""


@pytest.mark.slow
def test_collect_writes_plain_progress_lines_not_bar_frames_into_a_file(tmp_path):
    # tqdm wrote carriage-return frames into a pipe or a file, one per update, and nothing a log could read.
    done = run_script(
        "collect.py",
        *("--objects", "bar", "--trials", "40", "--trials-per-scene", "2", "--workers", "0"),
        *("--image-size", "32", "--out", "bar.h5"),
        cwd=tmp_path,
    )
    assert done.returncode == 0, done.stderr
    # (text mode reads each "\r" as a line end.) A run shorter than the first line's interval prints none.
    assert [line for line in done.stderr.splitlines() if not line.startswith("pybullet build time")] == []


def test_a_run_log_says_a_silent_stage_is_still_running_and_takes_counted_progress(capsys, monkeypatch):
    from learners.experiment.context import Log

    monkeypatch.setattr(grasp_env.cli, "MAX_INTERVAL_S", 0.2)
    log = Log()
    with log.stage("evaluation"):
        time.sleep(0.7)
    with log.stage("training"), open_progress(4, "task base", "batch", log.progress, min_interval_s=0) as p:
        for _ in range(4):
            p.update(1)
            time.sleep(0.1)  # each batch's line keeps the log from being silent
    lines = [line.split("] ", 1)[1] for line in capsys.readouterr().out.splitlines()]
    assert lines[0] == "evaluation ..." and lines[-1].startswith("training done in ")
    still = [line for line in lines if "still running" in line]
    assert 2 <= len(still) <= 4 and all(re.fullmatch(r"evaluation: still running \(\ds\)", line) for line in still)
    assert [line.split(" (")[0] for line in lines if line.startswith("task base")] == [
        "task base: 1/4 batches",
        "task base: 2/4 batches",
        "task base: 3/4 batches",
        "task base: 4/4 batches",
        "task base: 4/4 batches in 0s",
    ]
    assert Log(quiet=True).progress is False
