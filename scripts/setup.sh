#!/usr/bin/env bash
# Everything: .venv with the env, the collector, the learner, the SB3 agents, videos, the Ray backend of the worker
# pool, TensorBoard, the Minari export, selective search, the docs and the dev tools (tests, ruff, mypy, pre-commit),
# and .venv-lerobot for the LeRobot export (lerobot needs an older torch). For less, see docs/getting-started.md.
# torch is pinned to the CPU build first, so that the normal range in setup.cfg installs nothing more.
set -euo pipefail
cd "$(dirname "$0")/.."
python3 -m venv .venv
.venv/bin/python -m pip install --quiet --upgrade pip
.venv/bin/python -m pip install --quiet torch==2.13.0
.venv/bin/python -m pip install --quiet -e ".[collect,learn,rl,test,video,ray,tensorboard,minari,docs,dev]"
# Selective search: cv2.ximgproc is in opencv-contrib-python-headless, which ships the same cv2 package as
# opencv-python-headless. Installed over it at the same version, its files replace the plain ones (both stay
# recorded, so pip sees the requirement met and never reinstalls the plain wheel over it).
cv2_version=$(.venv/bin/python -c "from importlib.metadata import version; print(version('opencv-python-headless'))")
.venv/bin/python -m pip install --quiet --no-deps --force-reinstall "opencv-contrib-python-headless==${cv2_version}"
# LeRobot export: lerobot 0.4 needs torch<2.11 and torchvision<0.26, which do not import beside torch 2.13.
python3 -m venv .venv-lerobot
.venv-lerobot/bin/python -m pip install --quiet --upgrade pip
.venv-lerobot/bin/python -m pip install --quiet torch==2.9.1 torchvision==0.24.1
.venv-lerobot/bin/python -m pip install --quiet -e ".[collect,lerobot,minari]"
