"""Applying a :class:`~grasp_env.sim.randomization.Randomization` to one env: its physics (objects, pads, table),
its camera (the true pose against the calibrated one), its light and its depth images.

A :class:`WorldRandomizer` remembers each body's nominal values the first time it changes them, so a nominal draw
(or None) puts every value back exactly; an env that is never randomized never calls it (bit-identical to an env
without randomization).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from grasp_env.objects import create_object_body
from grasp_env.objects.user import UserObject
from grasp_env.sim.bullet import OwnedClient
from grasp_env.sim.camera import Camera
from grasp_env.sim.randomization import ObjectDraw, Randomization
from grasp_env.sim.transforms import rotation_from_rpy
from grasp_env.sim.world import Simulation

#: Where a rebuilt body waits before a scene places it (x, m; far from the table).
PARKING_POSITION = 99.0

__all__ = ["WorldRandomizer", "check_objects_randomizable", "noisy_depth", "true_camera"]


def check_objects_randomizable(objects: Sequence[Any], names: Sequence[str]) -> None:
    """ValueError when the centre of mass is randomized for a URDF object (its links keep their own frames)."""
    urdf = [name for spec, name in zip(objects, names) if isinstance(spec, UserObject) and spec.kind == "urdf"]
    if urdf:
        raise ValueError(
            f"randomization objects.com_offset shifts the centre of mass of built-in and mesh objects only; "
            f"the URDF objects {urdf} cannot take it: set objects.com_offset to null or leave them out"
        )


class WorldRandomizer:
    """One env's randomized physics and appearance.

    :param sim: the env's simulation.
    :param robot_body: the robot's body id.
    :param pad_links: the links of the gripper's finger pads.
    """

    def __init__(self, sim: Simulation, robot_body: int, pad_links: Sequence[int]) -> None:
        self.sim = sim
        self.robot_body = robot_body
        self.pad_links = list(pad_links)
        client = self.client
        self._table_position, self._table_orientation = client.getBasePositionAndOrientation(sim.table)
        self._table_friction = client.getDynamicsInfo(sim.table, -1)[1]
        self._table_colour = client.getVisualShapeData(sim.table)[0][7]
        self._pad_friction = [client.getDynamicsInfo(robot_body, link)[1] for link in self.pad_links]
        self._nominal: dict[tuple[str, int], list[tuple[int, tuple, float, float, float, float]]] = {}
        self._colours: dict[tuple[str, int], list[tuple[int, tuple]]] = {}
        self.com_offsets: dict[tuple[str, int], tuple[float, float, float]] = {}
        self.draw: Randomization | None = None
        self.table_top = 0.0

    @property
    def client(self) -> OwnedClient:
        assert self.sim.client is not None, "the simulation is closed"
        return self.sim.client

    def apply_surfaces(self, draw: Randomization | None) -> None:
        """Sets the table (friction, height, colour) and the pads' friction of ``draw`` (None: nominal)."""
        self.draw = draw
        client, table = self.client, self.sim.table
        height = draw.table_height if draw is not None else 0.0
        position = (self._table_position[0], self._table_position[1], self._table_position[2] + height)
        client.resetBasePositionAndOrientation(table, position, self._table_orientation)
        self.table_top = float(height)
        friction = draw.table_friction if draw is not None and draw.table_friction is not None else self._table_friction
        client.changeDynamics(table, -1, lateralFriction=friction)
        colour = draw.table_colour if draw is not None else None
        client.changeVisualShape(table, -1, rgbaColor=(*colour, 1.0) if colour is not None else self._table_colour)
        for link, nominal in zip(self.pad_links, self._pad_friction):
            pad = draw.pad_friction if draw is not None and draw.pad_friction is not None else nominal
            client.changeDynamics(self.robot_body, link, lateralFriction=pad)

    def prepare_body(self, world: Any, place: int, key: tuple[str, int], body: int) -> int:
        """Gives the body at ``key`` (the scene's object at ``place``) its draw; returns its body id (a new one
        when its centre of mass moves: pybullet fixes the inertial frame at creation)."""
        draw = self.draw.object(place) if self.draw is not None else ObjectDraw()
        client = self.client
        if self.com_offsets.get(key, (0.0, 0.0, 0.0)) != draw.com_offset:
            body = self._rebuild(world, key, body, draw.com_offset)
        if key not in self._nominal:
            self._nominal[key] = [
                _dynamics(client.getDynamicsInfo(body, link), link) for link in range(-1, client.getNumJoints(body))
            ]
            self._colours[key] = [(int(shape[1]), tuple(shape[7])) for shape in client.getVisualShapeData(body)]
        for link, inertia, mass, lateral, rolling, spinning in self._nominal[key]:
            client.changeDynamics(
                body,
                link,
                mass=mass * draw.mass_scale,
                localInertiaDiagonal=[value * draw.mass_scale for value in inertia],
                lateralFriction=lateral * draw.lateral_friction_scale,
                rollingFriction=rolling * draw.rolling_friction_scale,
                spinningFriction=spinning * draw.spinning_friction_scale,
            )
        for link, colour in self._colours[key]:
            client.changeVisualShape(body, link, rgbaColor=(*draw.colour, 1.0) if draw.colour is not None else colour)
        return body

    def _rebuild(self, world: Any, key: tuple[str, int], body: int, offset: tuple[float, float, float]) -> int:
        client = self.client
        client.removeBody(body)
        new = create_object_body(client, world.spec(key[0]), [PARKING_POSITION, 0.0, 0.0], 0.0, inertial_offset=offset)
        world.bodies[key] = new
        self.com_offsets[key] = offset
        return new


def _dynamics(info: Sequence[Any], link: int) -> tuple[int, tuple, float, float, float, float]:
    """(link, inertia diagonal, mass, lateral, rolling, spinning friction) from ``getDynamicsInfo``."""
    return link, tuple(info[2]), float(info[0]), float(info[1]), float(info[6]), float(info[7])


def true_camera(camera: Camera, draw: Randomization | None) -> Camera:
    """Where the camera really is for ``draw``: the calibrated ``camera`` moved by ``camera_offset`` (world)
    and tilted by ``camera_tilt`` about its own x and y axes."""
    if draw is None or (draw.camera_offset == (0.0, 0.0, 0.0) and draw.camera_tilt == (0.0, 0.0)):
        return camera
    pose = camera.pose.copy()
    pose[:3, :3] = pose[:3, :3] @ rotation_from_rpy((draw.camera_tilt[0], draw.camera_tilt[1], 0.0))
    pose[:3, 3] = pose[:3, 3] + np.asarray(draw.camera_offset)
    return Camera(camera.intrinsics, pose)


def noisy_depth(depth: np.ndarray, draw: Randomization) -> np.ndarray:
    """The depth a camera with ``draw``'s noise models reads (float32 m; 0 where it reads nothing): additive
    Gaussian, multiplicative Gamma, dropout at depth edges, round holes, in that order, each from its own
    generator ``[noise_seed, index]``."""
    out = np.asarray(depth, dtype=np.float64).copy()
    seed = draw.noise_seed
    if draw.depth_gaussian_std > 0:
        out += np.random.default_rng([seed, 0]).normal(0.0, draw.depth_gaussian_std, out.shape)
    if draw.depth_gamma_shape is not None:
        k = draw.depth_gamma_shape
        out *= np.random.default_rng([seed, 1]).gamma(k, 1.0 / k, out.shape)
    if draw.depth_edge_dropout > 0:
        edges = depth_edges(np.asarray(depth, dtype=np.float64), draw.depth_edge_threshold)
        drop = np.random.default_rng([seed, 2]).uniform(size=out.shape) < draw.depth_edge_dropout
        out[edges & drop] = 0.0
    if draw.depth_holes:
        rows, cols = np.indices(out.shape)
        for u, v, radius in draw.depth_holes:
            out[(cols + 0.5 - u) ** 2 + (rows + 0.5 - v) ** 2 <= radius**2] = 0.0
    return np.maximum(out, 0.0).astype(np.float32)


def depth_edges(depth: np.ndarray, threshold: float) -> np.ndarray:
    """Pixels whose depth differs by more than ``threshold`` from one of their four neighbours."""
    edges = np.zeros(depth.shape, dtype=bool)
    jump_v = np.abs(np.diff(depth, axis=0)) > threshold
    jump_u = np.abs(np.diff(depth, axis=1)) > threshold
    edges[:-1] |= jump_v
    edges[1:] |= jump_v
    edges[:, :-1] |= jump_u
    edges[:, 1:] |= jump_u
    return edges
