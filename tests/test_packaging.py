"""A non-editable install carries the URDF assets: build the wheel, install it into a bare folder, and
make the env from there (not from the source tree)."""

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_wheel_install_makes_a_working_env(tmp_path):
    wheel_dir, target = tmp_path / "wheel", tmp_path / "site"
    subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "wheel",
            str(ROOT),
            "--no-deps",
            "--no-build-isolation",
            "-q",
            "-w",
            str(wheel_dir),
        ],
        check=True,
        capture_output=True,
    )
    wheel = next(wheel_dir.glob("*.whl"))
    subprocess.run(
        [sys.executable, "-m", "pip", "install", "--no-deps", "-q", "--target", str(target), str(wheel)],
        check=True,
        capture_output=True,
    )
    code = (
        "import gymnasium as gym, grasp_env, pathlib; "
        f"assert pathlib.Path(grasp_env.__file__).resolve().is_relative_to(pathlib.Path(r'{target}').resolve()); "
        "env = gym.make('GraspTuple-v0', robot='ur10', image_size=32); obs, info = env.reset(seed=0); "
        "print('ok', obs.shape)"
    )
    result = subprocess.run(
        [sys.executable, "-c", code],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        env={"PYTHONPATH": str(target), "PATH": "/usr/bin:/bin"},
    )
    assert result.returncode == 0, result.stderr
    assert "ok (32, 32, 4)" in result.stdout


def test_the_wheel_ships_the_type_markers_and_needs_only_the_env_requirements(tmp_path):
    """Type checkers read the packages' annotations (PEP 561), and the bare install is the env alone."""
    import zipfile

    subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "wheel",
            str(ROOT),
            "--no-deps",
            "--no-build-isolation",
            "-q",
            "-w",
            str(tmp_path),
        ],
        check=True,
        capture_output=True,
    )
    with zipfile.ZipFile(next(tmp_path.glob("*.whl"))) as wheel:
        names = set(wheel.namelist())
        metadata = next(wheel.read(n).decode() for n in names if n.endswith(".dist-info/METADATA"))
    assert {"grasp_env/py.typed", "learners/py.typed"} <= names
    required = sorted(
        line.split(":", 1)[1].split(">")[0].split("<")[0].strip()
        for line in metadata.splitlines()
        if line.startswith("Requires-Dist:") and "extra ==" not in line
    )
    assert required == ["gymnasium", "numpy", "opencv-python-headless", "pybullet"]
