"""Helpers of the store tests: the attributes test files are written with."""

from __future__ import annotations

#: What write_dataset needs (env id, env kwargs, renderer); the list in env_kwargs round-trips through JSON.
STORE_ATTRS = {
    "env_id": "GraspTuple-v0",
    "env_kwargs": {"object": "box", "robot": "gripper", "noise": [0.1, 0.2]},
    "renderer": "tiny",
}
