"""User objects: the user's ``.obj`` meshes and ``.urdf`` files, read into :class:`UserObject`.

An OBJ's collision shape is the convex hull of the mesh, its mass the user's over the mesh volume or bounding
box; a URDF keeps its own masses and inertias. :attr:`UserObject.key` is ``name@hash`` of the file's bytes and
the loading arguments. Every user object is checked with :func:`grasp_env.objects.fit.check_fit` when loaded, and
refused with the figures when it does not fit. Details: docs/design/objects.md.
"""

from __future__ import annotations

import hashlib
import json
import os
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal, Sequence

import numpy as np

from grasp_env.sim.bullet import OwnedClient, pybullet
from grasp_env.errors import UserError
from grasp_env.validate import check_positive
from grasp_env.objects.fit import check_fit
from grasp_env.objects.mass import MassProperties, box_mass_properties, is_closed_mesh, mesh_mass_properties
from grasp_env.objects.primitives import RGBA, Vec3, finite_vector
from grasp_env.objects.spec import (DEFAULT_RESTITUTION, DEFAULT_ROLLING_FRICTION, DEFAULT_SPINNING_FRICTION,
                                    Category, ReferenceGrasp)

DEFAULT_USER_MASS = 0.2  # kg, for an OBJ when the user gives none
DEFAULT_USER_FRICTION = 0.8
#: Hex digits of the content hash in a user object's key.
KEY_HASH_DIGITS = 12


class ObjectFileNotFoundError(FileNotFoundError, UserError):
    """A user object file does not exist (both a FileNotFoundError and a UserError, so a ValueError)."""


@dataclass(frozen=True)
class UserObject:
    """An object from the user's ``.obj`` mesh or ``.urdf`` file; build it with :func:`load_user_object`.

    OBJ: the collision shape is the convex hull of the mesh (one hull per ``o`` group: pybullet's
    GEOM_MESH for moving bodies); the mass is the user's (default 0.2 kg), spread uniformly over the mesh
    volume when the mesh is closed, else over its bounding box. URDF: loaded with ``loadURDF`` with its own
    masses, inertias and (unless given) friction. Both are shifted so that they rest on the table (lowest
    point at z = 0, footprint centred) in the frame the file defines.
    """

    name: str
    kind: Literal["obj", "urdf"]
    path: str
    scale: float = 1.0
    user_mass: float | None = None
    lateral_friction: float | None = None
    rgba: RGBA = (0.85, 0.45, 0.15, 1.0)
    spinning_friction: float = DEFAULT_SPINNING_FRICTION
    rolling_friction: float = DEFAULT_ROLLING_FRICTION
    restitution: float = DEFAULT_RESTITUTION
    content_hash: str = ""  # of the file(s) and the loading arguments (see the module docstring)
    # derived from the file (not part of equality):
    offset: Vec3 = field(default=(0.0, 0.0, 0.0), compare=False)  # object-frame origin in file coordinates
    vertices: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)), compare=False, repr=False)
    triangles: np.ndarray = field(default_factory=lambda: np.zeros((0, 3), dtype=int), compare=False, repr=False)
    mass_properties: MassProperties | None = field(default=None, compare=False, repr=False)
    category: Category = field(default="user", init=False)
    reference_grasps: tuple[ReferenceGrasp, ...] = field(default=(), init=False, compare=False)

    @property
    def mass(self) -> float | None:
        """Total mass for an OBJ; None for a URDF (its own, read it from pybullet)."""
        return None if self.mass_properties is None else self.mass_properties.mass

    @property
    def aabb(self) -> tuple[np.ndarray, np.ndarray]:
        return self.vertices.min(axis=0), self.vertices.max(axis=0)

    @property
    def key(self) -> str:
        """The object's stable identity: ``name@content_hash`` (see the module docstring)."""
        return f"{self.name}@{self.content_hash}" if self.content_hash else self.name


def read_obj(path: str | os.PathLike[str]) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (N, 3) and triangles (M, 3) of a Wavefront OBJ file (polygons fan-triangulated)."""
    vertices: list[tuple[float, float, float]] = []
    triangles: list[tuple[int, int, int]] = []
    with open(path, encoding="utf-8", errors="replace") as f:
        for line_no, line in enumerate(f, 1):
            parts = line.split()
            if not parts:
                continue
            try:
                if parts[0] == "v":
                    vertices.append((float(parts[1]), float(parts[2]), float(parts[3])))
                elif parts[0] == "f":
                    idx = [int(p.split("/")[0]) for p in parts[1:]]
                    idx = [i - 1 if i > 0 else len(vertices) + i for i in idx]
                    triangles += [(idx[0], idx[k], idx[k + 1]) for k in range(1, len(idx) - 1)]
            except (IndexError, ValueError):
                raise ValueError(f"{path}:{line_no}: cannot parse OBJ line {line.strip()!r}") from None
    if len(vertices) < 4:
        raise ValueError(f"{path}: an OBJ object needs at least 4 vertices, found {len(vertices)}")
    v = np.asarray(vertices, dtype=float)
    t = np.asarray(triangles, dtype=int).reshape(-1, 3)
    if t.size and (t.min() < 0 or t.max() >= len(v)):
        raise ValueError(f"{path}: a face refers to a vertex that does not exist")
    if not np.all(np.isfinite(v)):
        raise ValueError(f"{path}: vertices must be finite")
    return v, t


def load_user_object(path: str | os.PathLike[str], *, mass: float | None = None, scale: float = 1.0,
                     name: str | None = None, friction: float | None = None,
                     rgba: Sequence[float] | None = None) -> UserObject:
    """Read a user's ``.obj`` or ``.urdf`` file into a :class:`UserObject`.

    :param mass: OBJ only: total mass in kg (default 0.2). A URDF keeps the masses it declares.
    :param scale: uniform scale of the file's geometry.
    :param name: the object's name (default: the file stem).
    :param friction: lateral friction (OBJ default 0.8; a URDF keeps its own unless given).
    :param rgba: OBJ only: colour.

    Raises ValueError when the object does not fit the workspace (too large, too small, too heavy, too wide
    for the jaws; :func:`grasp_env.objects.fit.check_fit`), naming what was found and the limit.
    """
    p = Path(path).expanduser()
    if not p.is_file():
        raise ObjectFileNotFoundError(f"object file not found: {str(path)!r}")
    kind = p.suffix.lower().lstrip(".")
    if kind not in ("obj", "urdf"):
        raise ValueError(f"a user object must be a .obj or .urdf file, got {str(path)!r}")
    scale = check_positive("scale", scale)
    if friction is not None:
        friction = check_positive("friction", friction)
    name = name if name is not None else p.stem
    if not isinstance(name, str) or not name:
        raise ValueError(f"object name must be a non-empty string, got {name!r}")
    if kind == "urdf" and (mass is not None or rgba is not None):
        raise ValueError(f"{str(path)!r}: a URDF declares its own masses and colours; mass/rgba apply to OBJ only")
    if kind == "obj":
        verts, tris = read_obj(p)
        verts = verts * scale
        lo, hi = verts.min(axis=0), verts.max(axis=0)
        offset = np.array([0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1]), lo[2]])
        verts = verts - offset
        total = DEFAULT_USER_MASS if mass is None else check_positive("mass", mass)
        if is_closed_mesh(tris):
            props = mesh_mass_properties(verts, tris, total)
        else:
            lo, hi = verts.min(axis=0), verts.max(axis=0)
            props = box_mass_properties(hi - lo, total, 0.5 * (lo + hi))
        colour = finite_vector(rgba, 4, "rgba") if rgba is not None else UserObject.rgba
        friction = friction if friction is not None else DEFAULT_USER_FRICTION
        obj = UserObject(name=name, kind="obj", path=str(p.resolve()), scale=scale, user_mass=total,
                         lateral_friction=friction, rgba=colour,
                         content_hash=_content_hash(p, kind, scale, total, friction, colour), offset=tuple(offset),
                         vertices=verts, triangles=tris, mass_properties=props)
    else:
        lo, hi = _urdf_bounds(p, scale)
        offset = np.array([0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1]), lo[2]])
        corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
        obj = UserObject(name=name, kind="urdf", path=str(p.resolve()), scale=scale, lateral_friction=friction,
                         content_hash=_content_hash(p, kind, scale, None, friction, None), offset=tuple(offset),
                         vertices=corners - offset)
    check_fit(obj)
    return obj


def _content_hash(path: Path, kind: str, scale: float, mass: float | None, friction: float | None,
                  rgba: Sequence[float] | None) -> str:
    """The hash in a user object's key: the file's bytes (a URDF's with those of the mesh files it names that
    exist) and the loading arguments."""
    digest = hashlib.sha256()
    files = [path]
    if kind == "urdf":
        names = [m.get("filename", "") for m in ET.parse(path).iter("mesh")]
        files += sorted({(path.parent / n).resolve() for n in names if n and (path.parent / n).is_file()})
    for f in files:
        digest.update(f.read_bytes())
    arguments = {"kind": kind, "scale": scale, "mass": mass, "friction": friction,
                 "rgba": None if rgba is None else list(rgba)}
    digest.update(json.dumps(arguments, sort_keys=True).encode())
    return digest.hexdigest()[:KEY_HASH_DIGITS]


def _urdf_bounds(path: Path, scale: float) -> tuple[np.ndarray, np.ndarray]:
    """Axis-aligned bounds of a URDF's collision geometry in its base-link frame (one private DIRECT
    client; pybullet's AABBs, which include small collision margins)."""
    try:
        ET.parse(path)
    except ET.ParseError as e:
        raise ValueError(f"{str(path)!r} is not a valid URDF (XML) file: {e}") from None
    client = OwnedClient(pybullet.DIRECT)
    try:
        try:
            body = client.loadURDF(str(path), globalScaling=scale)
        except pybullet.error as e:
            raise ValueError(f"pybullet cannot load {str(path)!r}: {e}") from None
        boxes = [client.getAABB(body, link) for link in range(-1, client.getNumJoints(body))]
        lo = np.min([b[0] for b in boxes], axis=0)
        hi = np.max([b[1] for b in boxes], axis=0)
        # loadURDF placed the base link frame at the origin with identity orientation
        return lo, hi
    finally:
        client.disconnect()
