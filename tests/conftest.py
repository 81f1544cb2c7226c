"""Fixtures shared by several test files."""

from __future__ import annotations

import gymnasium as gym
import pybullet
import pytest
from pybullet_utils.bullet_client import BulletClient

from grasp_env.conventions import ENV_ID


@pytest.fixture
def table_world():
    """A DIRECT client with gravity and a plane at z = 0 (the table top)."""
    client = BulletClient(connection_mode=pybullet.DIRECT)
    client.setGravity(0, 0, -9.81)
    client.createMultiBody(0, client.createCollisionShape(pybullet.GEOM_PLANE))
    yield client
    client.disconnect()


@pytest.fixture
def make_env():
    """A factory of envs: ``make_env(**kwargs)`` is ``gymnasium.make(ENV_ID, **kwargs)`` (``env_id=`` for
    another id); every env it made is closed after the test, whether it passed or failed."""
    made = []

    def make(env_id: str = ENV_ID, **kwargs):
        environment = gym.make(env_id, **kwargs)
        made.append(environment)
        return environment

    yield make
    for environment in made:
        environment.close()


@pytest.fixture(scope="module")
def one_torch_thread():
    """As train_agent does: more torch threads than free cores make the small convolutions crawl. (torch is
    imported here, not at the top: the grasp_env tests run without it.)"""
    import torch

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)
