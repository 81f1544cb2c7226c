"""Fixtures shared by several test files."""

from __future__ import annotations

import pybullet
import pytest
from pybullet_utils.bullet_client import BulletClient


@pytest.fixture
def table_world():
    """A DIRECT client with gravity and a plane at z = 0 (the table top)."""
    client = BulletClient(connection_mode=pybullet.DIRECT)
    client.setGravity(0, 0, -9.81)
    client.createMultiBody(0, client.createCollisionShape(pybullet.GEOM_PLANE))
    yield client
    client.disconnect()
