"""How the scripts report errors (grasp_env.cli): a user error is one line ``error: <message>`` on stderr with exit
status 2, a bug keeps its traceback; and every script, given a user error, says so that way."""

from __future__ import annotations

import errno
import fcntl
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import pytest
from script_helpers import all_scripts, finish, script_env, script_path, start_script

from grasp_env.cli import checking_input, require_at_least, run_script, user_error_message
from grasp_env.errors import UserError
from grasp_env.store import parts_dir

#: What pybullet prints on the C-level streams when it loads (not the script's own output).
PYBULLET_BANNERS = ("pybullet build time", "argv[0]=")


def exit_of(main, capsys) -> tuple[int, str]:
    """(exit status, stderr) of ``run_script(main)``."""
    with pytest.raises(SystemExit) as stop:
        run_script(main)
    return stop.value.code, capsys.readouterr().err


def raising(error: BaseException):
    def main():
        raise error

    return main


def test_a_user_error_is_one_line_and_status_2_and_a_bug_keeps_its_traceback(capsys, monkeypatch):
    monkeypatch.delenv("GRASP_DEBUG", raising=False)
    assert exit_of(raising(UserError("trials: expected an int >= 1, got 0")), capsys) == (
        2,
        "error: trials: expected an int >= 1, got 0\n",
    )
    with pytest.raises(ValueError, match="operands could not be broadcast"):  # a bug's ValueError is not the user's
        run_script(raising(ValueError("operands could not be broadcast")))
    with pytest.raises(KeyError):
        run_script(raising(KeyError("x")))
    assert exit_of(lambda: 130, capsys) == (130, "")
    assert exit_of(lambda: None, capsys) == (0, "")
    monkeypatch.setenv("GRASP_DEBUG", "1")  # the traceback of a user error, on request
    with pytest.raises(UserError):
        run_script(raising(UserError("bad")))


def test_ctrl_c_is_one_line_saying_how_to_go_on_and_status_130(capsys, monkeypatch):
    monkeypatch.delenv("GRASP_DEBUG", raising=False)
    assert exit_of(raising(KeyboardInterrupt()), capsys) == (130, "\ninterrupted\n")
    with pytest.raises(SystemExit) as stop:
        run_script(raising(KeyboardInterrupt()), interrupted="interrupted: rerun the same command to resume")
    assert (stop.value.code, capsys.readouterr().err) == (130, "\ninterrupted: rerun the same command to resume\n")
    monkeypatch.setenv("GRASP_DEBUG", "1")
    with pytest.raises(KeyboardInterrupt):
        run_script(raising(KeyboardInterrupt()))


def test_os_errors_about_paths_and_the_disk_are_the_users(tmp_path):
    try:
        open(tmp_path / "missing.yaml")
    except OSError as err:
        assert user_error_message(err) == f"{tmp_path / 'missing.yaml'}: no such file or directory"
    try:
        open(tmp_path, "w")
    except OSError as err:
        assert user_error_message(err) == f"{tmp_path}: is a directory"
    # h5py's full disk: a plain OSError with errno 28 and a message over two lines
    full = OSError(
        errno.ENOSPC,
        "Unable to synchronously create file (file write failed: time = Tue\n, filename = 'a.h5', errno = 28)",
    )
    assert user_error_message(full) == (
        "no space left on device (Unable to synchronously create file (file write "
        "failed: time = Tue , filename = 'a.h5', errno = 28))"
    )
    assert user_error_message(FileNotFoundError("no checkpoint at x.pt")) == "no checkpoint at x.pt"
    assert user_error_message(OSError(errno.EIO, "Input/output error")) is None  # not the user's to fix
    assert user_error_message(ConnectionResetError(errno.ECONNRESET, "reset")) is None


def test_checking_input_makes_the_checks_of_arguments_user_errors():
    with pytest.raises(UserError, match="expected an int >= 1, got 0") as caught:
        with checking_input():
            raise ValueError("trials_per_object: expected an int >= 1, got 0")
    assert isinstance(caught.value.__cause__, ValueError)
    with pytest.raises(UserError, match=r"^--scenes: expected an int >= 1, got 0$"):
        require_at_least(1, proposals=4, workers=None, scenes=0)
    require_at_least(0, workers=0)


def script(name: str, *args: str, cwd: Path) -> subprocess.CompletedProcess:
    return finish(start_script(name, *args, cwd=cwd))


def assert_user_error(result: subprocess.CompletedProcess, *fragments: str) -> None:
    """Exit status 2, stderr (less pybullet's banner) is ``error: <message>`` naming ``fragments``, no traceback."""
    lines = [line for line in result.stderr.splitlines() if not line.startswith(PYBULLET_BANNERS)]
    assert result.returncode == 2, result.stderr
    assert lines and lines[0].startswith("error: ") and len(lines) == 1, result.stderr
    assert "Traceback" not in result.stderr + result.stdout
    for fragment in fragments:
        assert fragment in lines[0], (fragment, lines[0])


@pytest.fixture(scope="module")
def bad_files(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("bad_files")
    (folder / "corrupt.h5").write_bytes(b"\x89HDF\r\n\x1a\n" + b"truncated")
    (folder / "notes.txt").write_text("not a checkpoint\n")
    return folder


#: One user error per script: its arguments and what the message must name.
USER_ERRORS = {
    "collect.py": (["--objects", "bar", "--trials", "0", "--out", "a.h5"], ["trials_per_object", "got 0"]),
    "train.py": (["--config", "missing.yaml"], ["missing.yaml: no such file or directory"]),
    "evaluate.py": (["--checkpoint", "notes.txt"], ["notes.txt is not a GraspNet checkpoint", "a text file"]),
    "evaluate_sequence.py": (
        ["--before", "notes.txt", "--runs", "ewc", "--objects", "bar"],
        ["--runs: expected LABEL=FOLDER, got 'ewc'"],
    ),
    "teach.py": (
        ["--checkpoint", "notes.txt", "--objects", "bar", "--output-dir", "taught"],
        ["notes.txt is not a GraspNet checkpoint", "a text file"],
    ),
    "evaluate_clear.py": (["--checkpoint", "notes.txt"], ["notes.txt is not a GraspNet checkpoint", "a text file"]),
    "train_sb3.py": (["--algo", "ARS"], ["'ARS' of sb3-contrib has no CnnPolicy", "'PPO'"]),
    "reproduce.py": (["--preset", "tiny", "--set", "nosuch=1"], ["unknown key 'nosuch'"]),
    "compare_rl.py": (["--rebuild-report", "missing"], ["results.json: no such file or directory"]),
    "inspect_dataset.py": (["corrupt.h5"], ["corrupt.h5: not a readable HDF5 file"]),
    "inspect_objects.py": (["--objects", "nosuch.obj"], ["object file not found: 'nosuch.obj'"]),
    "demo.py": (["--objects", "nosuch", "--out", "demo"], ["unknown object 'nosuch'", "valid names: bar"]),
    "mode_agreement.py": (["--trials", "0"], ["--trials: expected an int >= 1, got 0"]),
    "check_reference_grasps.py": (["--objects", "nosuch", "--poses", "1"], ["unknown object 'nosuch'"]),
    "bench_collect.py": (["--trials", "0", "--no-full"], ["--trials: expected an int >= 1, got 0"]),
    "bench_dataset.py": (["--from", "missing.h5"], ["missing.h5: no such file"]),
    "bench_env.py": (["--trials", "0"], ["--trials: expected an int >= 1, got 0"]),
    "bench_kinematics.py": (["--calls", "0"], ["--calls: expected an int >= 1, got 0"]),
    "bench_workers.py": (["--rounds", "0"], ["--rounds: expected an int >= 1, got 0"]),
    "bench_scene_size.py": (["--scenes", "0"], ["--scenes: expected an int >= 1, got 0"]),
    "render_results.py": (["missing_run"], ["missing_run: expected a finished run's folder holding results.json"]),
    "bench_randomization.py": (["--episodes", "0"], ["--episodes: expected an int >= 4, got 0"]),
    "predict.py": (["--checkpoint", "notes.txt", "--rgb", "a.png", "--depth", "b.png"], ["a.png"]),
    "continual_benchmark.py": (["--out", "bench", "--set", "nosuch.x=1"], ["--set 'nosuch.x=1': expected STRATEGY"]),
    "bench_learner.py": (["--scenes-per-object", "0"], ["--scenes-per-object: expected an int >= 1, got 0"]),
    "build_ur10_urdf.py": (["--output", "."], [": is a directory"]),
    "export_dataset.py": (["corrupt.h5", "--format", "minari", "--out", "export"], ["corrupt.h5: not a readable HDF5"]),
    "compare_box_methods.py": (["--trials", "0"], ["--trials: expected an int >= 1, got 0"]),
    "bench_export.py": (["--store", "missing.h5"], ["missing.h5: no such file"]),
    "validate_physics.py": (["replay", "missing.json"], ["missing.json: no such file or directory"]),
}


@pytest.fixture(scope="module")
def user_error_runs(bad_files) -> dict[str, subprocess.CompletedProcess]:
    """Every script of USER_ERRORS run once, all at the same time (most of their time is importing)."""
    started = {name: start_script(name, *args, cwd=bad_files) for name, (args, _) in USER_ERRORS.items()}
    return {name: finish(proc) for name, proc in started.items()}


def test_every_script_is_covered():
    assert set(USER_ERRORS) == {p.name for p in all_scripts()}


@pytest.mark.parametrize("name", sorted(USER_ERRORS))
def test_each_script_reports_a_user_error_as_one_line(name, user_error_runs):
    assert_user_error(user_error_runs[name], *USER_ERRORS[name][1])


def test_collect_reports_its_user_errors_and_never_touches_the_file(bad_files, tmp_path):
    corrupt = bad_files / "corrupt.h5"
    before = corrupt.read_bytes()
    assert_user_error(
        script("collect.py", "--objects", "bar", "--trials", "4", "--out", str(corrupt), cwd=tmp_path),
        "exists but is not a readable grasp dataset",
        "refusing to overwrite it",
    )
    assert corrupt.read_bytes() == before
    assert_user_error(
        script("collect.py", "--objects", "nosuch", "--trials", "4", "--out", "a.h5", cwd=tmp_path),
        "unknown object 'nosuch'",
    )
    assert_user_error(
        script("collect.py", "--objects", "missing.obj", "--trials", "4", "--out", "a.h5", cwd=tmp_path),
        "object file not found: 'missing.obj'",
    )
    assert not (tmp_path / "a.h5").exists()
    # A second writer on the same file: the first holds the journal's lock.
    out = tmp_path / "held.h5"
    parts_dir(out).mkdir()
    with open(parts_dir(out) / "lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        assert_user_error(
            script(
                "collect.py",
                "--objects",
                "bar",
                "--trials",
                "4",
                "--trials-per-scene",
                "4",
                "--workers",
                "0",
                "--image-size",
                "32",
                "--out",
                str(out),
                "--no-progress",
                cwd=tmp_path,
            ),
            "another CollectionWriter is writing this file",
        )


def test_collect_refuses_a_pile_of_no_objects_instead_of_making_it_one_of_five(tmp_path):
    for count, most in (("0", 10), ("-3", 10), ("11", 10)):
        assert_user_error(
            script(
                "collect.py",
                "--objects",
                "bar",
                "--trials",
                "4",
                "--layout",
                "pile",
                "--num-objects",
                count,
                "--workers",
                "0",
                "--image-size",
                "32",
                "--out",
                "a.h5",
                "--no-progress",
                cwd=tmp_path,
            ),
            f"num_objects: expected an int from 1 to {most} for layout 'pile'",
            f"got {count}",
        )
    assert not (tmp_path / "a.h5").exists()


@pytest.mark.skipif(not Path("/dev/full").exists(), reason="needs /dev/full (a device that is always full)")
def test_a_full_disk_is_a_user_error(tmp_path):
    result = script(
        "evaluate.py",
        "--policy",
        "analytic",
        "--objects",
        "bar",
        "--scenes",
        "1",
        "--workers",
        "0",
        "--image-size",
        "32",
        "--out",
        "/dev/full",
        "--overwrite",
        cwd=tmp_path,
    )
    assert_user_error(result, "no space left on device")
    assert Path("/dev/full").is_char_device()  # written in place: a device is never replaced by a file


def interrupted_run(script_name: str, args: list[str], cwd: Path, started: Callable[[], bool]) -> tuple[int, str]:
    """(exit status, stderr) of ``script_name`` sent Ctrl-C, as a terminal does (SIGINT to its whole process group,
    its workers included), once ``started()`` holds."""
    env = script_env()
    proc = subprocess.Popen(
        [sys.executable, str(script_path(script_name)), *args],
        cwd=cwd,
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),  # a shell's background job ignores it
    )
    try:
        deadline = time.monotonic() + 120
        while not started():
            assert proc.poll() is None and time.monotonic() < deadline, "the script ended before it was interrupted"
            time.sleep(0.1)
        time.sleep(1.0)  # well into the work, its workers busy
        os.killpg(proc.pid, signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    return proc.returncode, err


@pytest.mark.slow
def test_ctrl_c_of_reproduce_and_collect_is_one_line_from_the_driver_and_status_130(tmp_path):
    data = tmp_path / "data"
    args = ["--preset", "tiny", "--output-root", str(tmp_path / "runs"), "--set", f"data.cache_dir={data}"]
    args += ["--set", "data.trials_per_object=4000", "--set", "data.workers=2"]
    status, err = interrupted_run("reproduce.py", args, tmp_path, lambda: any(data.glob("*/grasps.h5.parts/*.npz")))
    lines = [line for line in err.splitlines() if line.strip() and not line.startswith(PYBULLET_BANNERS)]
    assert status == 130 and "Traceback" not in err and "KeyboardInterrupt" not in err, err
    assert lines == [
        "interrupted: rerun the same command to resume (the data collected so far are kept; the stages after the data "
        "run again)"
    ]
    out = tmp_path / "bar.h5"
    args = ["--objects", "bar", "--trials", "4000", "--workers", "2", "--image-size", "32", "--out", str(out)]
    status, err = interrupted_run("collect.py", [*args, "--no-progress"], tmp_path, lambda: parts_dir(out).is_dir())
    lines = [line for line in err.splitlines() if line.strip() and not line.startswith(PYBULLET_BANNERS)]
    assert status == 130 and "Traceback" not in err, err
    assert len(lines) == 1 and lines[0].startswith(f"interrupted: {out} holds ") and lines[0].endswith("to resume")
