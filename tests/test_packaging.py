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


def test_the_env_alone_runs_without_the_extras_packages():
    """``pip install -e .`` installs only the env's requirements: making and stepping both envs (randomized too)
    must not import what the extras bring (the store's h5py, the configs' yaml, tqdm, matplotlib, torch)."""
    code = (
        "import sys, importlib.abc\n"
        "class Block(importlib.abc.MetaPathFinder):\n"
        "    def find_spec(self, name, path, target=None):\n"
        "        if name.split('.')[0] in {'h5py', 'yaml', 'tqdm', 'matplotlib', 'torch'}:\n"
        "            raise ImportError(f'{name} is not installed')\n"
        "sys.meta_path.insert(0, Block())\n"
        "import gymnasium as gym, grasp_env\n"
        "for kwargs in ({}, {'randomization': 'default'}):\n"
        "    env = gym.make('GraspTuple-v0', image_size=32, **kwargs)\n"
        "    env.reset(seed=0)\n"
        "    env.step(env.action_space.sample())\n"
        "clear = gym.make('GraspClear-v0', image_size=32)\n"
        "clear.reset(seed=0)\n"
        "print('ok')\n"
    )
    result = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr[-2000:]
    assert result.stdout.strip().endswith("ok")
