#!/usr/bin/env bash
# Creates .venv and installs the package with everything the tests, the learner, the SB3 agents, videos and the
# Ray backend of the worker pool need.
# torch is pinned to the CPU build first, so that the normal range in setup.cfg installs nothing more.
set -euo pipefail
cd "$(dirname "$0")/.."
python3 -m venv .venv
.venv/bin/python -m pip install --quiet --upgrade pip
.venv/bin/python -m pip install --quiet torch==2.13.0
.venv/bin/python -m pip install --quiet -e ".[learn,rl,test,video,ray]"
