"""User objects: the user's ``.obj`` meshes and ``.urdf`` files, read into :class:`UserObject`.

An OBJ's collision shape is the convex hull of the mesh, its mass the user's over the mesh volume or bounding
box; a URDF keeps its own masses and inertias. :attr:`UserObject.key` is ``name@hash`` of the file's bytes and
the loading arguments. Every user object is checked with :func:`grasp_env.objects.fit.check_fit` when loaded, and
refused with the figures when it does not fit. Details: docs/design/objects.md.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import numpy as np

from grasp_env.errors import UserError
from grasp_env.objects.fit import HeightMap, check_fit, grasp_cell
from grasp_env.objects.mass import MassProperties, box_mass_properties, is_closed_mesh, mesh_mass_properties
from grasp_env.objects.primitives import RGBA, Vec3, finite_vector
from grasp_env.objects.spec import (
    DEFAULT_RESTITUTION,
    DEFAULT_ROLLING_FRICTION,
    DEFAULT_SPINNING_FRICTION,
    Category,
    ReferenceGrasp,
)
from grasp_env.sim.bullet import OwnedClient, pybullet
from grasp_env.sim.world import TABLE_CENTRE_XY, Simulation
from grasp_env.validate import check_positive, message

DEFAULT_USER_MASS = 0.2  # kg, for an OBJ when the user gives none
DEFAULT_USER_FRICTION = 0.8
#: Hex digits of the content hash in a user object's key.
KEY_HASH_DIGITS = 12
#: A URDF is measured where it comes to rest when placed as the single and packed layouts place it (upright in
#: the file's pose, its lowest point this high above the table), settling as long as the env lets one drop
#: settle (grasp_env.envs.scenes.SETTLE_MAX_STEPS and SETTLE_STILL_STEPS: tests check they agree).
REST_DROP_HEIGHT = 0.001
REST_MAX_STEPS = 720
REST_STILL_STEPS = 8
#: Rays cast down in one batch to map a URDF's surface (pybullet takes at most 16384).
RAY_BATCH = 8192
#: A mesh whose faces' vertices spread less than this (relative to its size) out of their best plane is flat.
FLAT_MESH_TOLERANCE = 1e-6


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
    height_map: HeightMap | None = field(default=None, compare=False, repr=False)  # URDF: what the fit measures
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
                raise UserError(f"{path}:{line_no}: cannot parse OBJ line {line.strip()!r}") from None
    if len(vertices) < 4:
        raise UserError(f"{path}: an OBJ object needs at least 4 vertices, found {len(vertices)}")
    v = np.asarray(vertices, dtype=float)
    t = np.asarray(triangles, dtype=int).reshape(-1, 3)
    if t.size and (t.min() < 0 or t.max() >= len(v)):
        raise UserError(f"{path}: a face refers to a vertex that does not exist")
    if not np.all(np.isfinite(v)):
        raise UserError(f"{path}: vertices must be finite")
    return v, t


def load_user_object(
    path: str | os.PathLike[str],
    *,
    mass: float | None = None,
    scale: float = 1.0,
    name: str | None = None,
    friction: float | None = None,
    rgba: Sequence[float] | None = None,
) -> UserObject:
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
    scale = _positive(scale, "scale", p)
    if friction is not None:
        friction = _positive(friction, "friction", p)
    name = name if name is not None else p.stem
    if not isinstance(name, str) or not name:
        raise ValueError(f"object name must be a non-empty string, got {name!r}")
    if kind == "urdf" and (mass is not None or rgba is not None):
        raise ValueError(f"{str(path)!r}: a URDF declares its own masses and colours; mass/rgba apply to OBJ only")
    if kind == "obj":
        verts, tris = read_obj(p)
        _check_mesh_volume(verts * scale, tris, str(p))
        verts = verts * scale
        lo, hi = verts.min(axis=0), verts.max(axis=0)
        offset = np.array([0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1]), lo[2]])
        verts = verts - offset
        total = DEFAULT_USER_MASS if mass is None else _positive(mass, "mass", p)
        if is_closed_mesh(tris):
            props = mesh_mass_properties(verts, tris, total)
        else:
            lo, hi = verts.min(axis=0), verts.max(axis=0)
            props = box_mass_properties(hi - lo, total, 0.5 * (lo + hi))
        try:
            colour = _rgba(rgba) if rgba is not None else UserObject.rgba
        except (TypeError, ValueError) as e:
            raise UserError(f"{str(p)!r}: {e}") from None
        friction = friction if friction is not None else DEFAULT_USER_FRICTION
        obj = UserObject(
            name=name,
            kind="obj",
            path=str(p.resolve()),
            scale=scale,
            user_mass=total,
            lateral_friction=friction,
            rgba=colour,
            content_hash=_content_hash(p, kind, scale, total, friction, colour),
            offset=tuple(offset),
            vertices=verts,
            triangles=tris,
            mass_properties=props,
        )
    else:
        _check_urdf_geometry(p, scale)
        lo, hi = _urdf_bounds(p, scale)
        offset = np.array([0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1]), lo[2]])
        corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
        obj = UserObject(
            name=name,
            kind="urdf",
            path=str(p.resolve()),
            scale=scale,
            lateral_friction=friction,
            content_hash=_content_hash(p, kind, scale, None, friction, None),
            offset=tuple(offset),
            vertices=corners - offset,
            height_map=_urdf_rest_height_map(p, scale, offset, friction),
        )
    check_fit(obj)
    return obj


def _rgba(value: object) -> RGBA:
    """``value`` as four finite floats (a TypeError/ValueError naming ``rgba`` otherwise)."""
    red, green, blue, alpha = finite_vector(value, 4, "rgba")
    return red, green, blue, alpha


def _positive(value: object, what: str, path: Path) -> float:
    """``value`` as a positive finite float; a UserError naming the file, ``what`` and the value otherwise."""
    try:
        return check_positive(what, value)
    except (TypeError, ValueError):
        raise UserError(f"{str(path)!r}: {message(what, 'a finite number > 0', value)}") from None


def _check_mesh_volume(vertices: np.ndarray, triangles: np.ndarray, what: str) -> None:
    """A UserError naming ``what`` (the file) unless the mesh has faces whose vertices enclose a volume (pybullet
    collides with the convex hull of the faces' vertices: a single face or a flat sheet has none)."""
    triangles = np.asarray(triangles, dtype=int).reshape(-1, 3)
    if not len(triangles):
        raise UserError(
            f"{what}: the mesh has no faces ('f' lines); pybullet builds its collision shape from the faces' vertices"
        )
    used = np.asarray(vertices, dtype=float)[np.unique(triangles)]
    spread = np.linalg.svd(used - used.mean(axis=0), compute_uv=False) if len(used) >= 3 else np.zeros(3)
    if len(used) < 4 or spread[-1] <= FLAT_MESH_TOLERANCE * max(spread[0], 1e-300):
        raise UserError(
            f"{what}: the mesh has no volume: the {len(used)} vertices of its {len(triangles)} "
            f"face{'s' if len(triangles) != 1 else ''} lie in one plane (a solid needs at least 4 "
            "vertices off any one plane)"
        )


def _content_hash(
    path: Path, kind: str, scale: float, mass: float | None, friction: float | None, rgba: Sequence[float] | None
) -> str:
    """The hash in a user object's key: the file's bytes (a URDF's with those of the mesh files it names that
    exist) and the loading arguments."""
    digest = hashlib.sha256()
    files = [path]
    if kind == "urdf":
        names = [m.get("filename", "") for m in ET.parse(path).iter("mesh")]
        files += sorted({(path.parent / n).resolve() for n in names if n and (path.parent / n).is_file()})
    for f in files:
        digest.update(f.read_bytes())
    arguments = {
        "kind": kind,
        "scale": scale,
        "mass": mass,
        "friction": friction,
        "rgba": None if rgba is None else list(rgba),
    }
    digest.update(json.dumps(arguments, sort_keys=True).encode())
    return digest.hexdigest()[:KEY_HASH_DIGITS]


def _urdf_bounds(path: Path, scale: float) -> tuple[np.ndarray, np.ndarray]:
    """Axis-aligned bounds of a URDF's collision geometry in its base-link frame (one private DIRECT
    client; pybullet's AABBs, which include small collision margins)."""
    client = OwnedClient(pybullet.DIRECT)
    try:
        try:
            body = client.loadURDF(str(path), globalScaling=scale)
        except pybullet.error as e:
            missing = [name for name, found in _urdf_mesh_files(path) if found is None]
            raise UserError(
                f"pybullet cannot load {str(path)!r}: {e}"
                + (f" (mesh files not found next to it: {missing})" if missing else "")
            ) from None
        boxes = [client.getAABB(body, link) for link in range(-1, client.getNumJoints(body))]
        lo = np.min([b[0] for b in boxes], axis=0)
        hi = np.max([b[1] for b in boxes], axis=0)
        # loadURDF placed the base link frame at the origin with identity orientation
        return lo, hi
    finally:
        client.disconnect()


def _urdf_mesh_files(path: Path) -> list[tuple[str, Path | None]]:
    """The mesh file names a URDF gives and where each is (None where it is not next to the URDF)."""
    return [(mesh.get("filename", ""), _mesh_file(path, mesh)) for mesh in ET.parse(path).iter("mesh")]


def _mesh_file(path: Path, mesh: ET.Element) -> Path | None:
    """Where the file of a URDF's ``<mesh>`` is, relative to the URDF as pybullet looks first; None if not there."""
    local = mesh.get("filename", "").removeprefix("package://").removeprefix("file://")
    candidate = path.parent / local
    return candidate if local and candidate.is_file() else None


def _numbers(
    element: ET.Element,
    attribute: str,
    lengths: tuple[int, ...],
    path: Path,
    what: str,
    default: str | None = None,
    nonzero: bool = False,
    positive: bool = False,
) -> tuple[float, ...]:
    """An attribute of a URDF element as ``lengths`` finite numbers; a UserError naming the file otherwise
    (pybullet itself reads such a value as zeros, with a warning at most)."""
    raw = element.get(attribute, default)
    if raw is None:
        raise UserError(f"{str(path)!r}: {what} has no {attribute!r}")
    try:
        values = tuple(float(v) for v in raw.split())
    except ValueError:
        values = ()
    valid = (
        len(values) in lengths
        and all(math.isfinite(v) for v in values)
        and not (nonzero and any(v == 0.0 for v in values))
        and not (positive and any(v <= 0.0 for v in values))
    )
    if not valid:
        kind = "positive" if positive else "non-zero" if nonzero else "finite"
        count = " or ".join(str(n) for n in lengths)
        raise UserError(
            f"{str(path)!r}: {what} has {attribute}={raw!r}; it must be {count} {kind} number"
            f"{'s' if lengths != (1,) else ''}"
        )
    return values


def _check_urdf_geometry(path: Path, scale: float) -> None:
    """Refuse (UserError naming the file) what pybullet would load as something else: an origin, a primitive's
    size or a mesh scale that is not numbers (pybullet reads ``scale="abc"`` as 0), a size or scale of 0, and
    an OBJ collision mesh that cannot be parsed or has no volume."""
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as e:
        raise UserError(f"{str(path)!r} is not a valid URDF (XML) file: {e}") from None
    for origin in root.iter("origin"):
        for attribute in ("xyz", "rpy"):
            _numbers(origin, attribute, (3,), path, "an <origin>", default="0 0 0")
    for collision in root.iter("collision"):
        geometry = collision.find("geometry")
        for shape in () if geometry is None else list(geometry):
            what = f"a collision <{shape.tag}>"
            if shape.tag == "box":
                _numbers(shape, "size", (3,), path, what, positive=True)
            elif shape.tag == "sphere":
                _numbers(shape, "radius", (1,), path, what, positive=True)
            elif shape.tag in ("cylinder", "capsule"):
                _numbers(shape, "radius", (1,), path, what, positive=True)
                _numbers(shape, "length", (1,), path, what, positive=True)
            elif shape.tag == "mesh":
                name, found = shape.get("filename", ""), _mesh_file(path, shape)
                what = f"the collision mesh {name!r}"
                mesh_scale = np.broadcast_to(
                    _numbers(shape, "scale", (1, 3), path, what, default="1 1 1", nonzero=True), 3
                )
                if found is not None and found.suffix.lower() == ".obj":
                    try:
                        vertices, triangles = read_obj(found)
                        _check_mesh_volume(vertices * mesh_scale * scale, triangles, str(found))
                    except UserError as e:
                        raise UserError(f"{str(path)!r}: {what}: {e}") from None


def _urdf_rest_height_map(path: Path, scale: float, offset: np.ndarray, friction: float | None) -> HeightMap:
    """The surface of a URDF's collision shapes as seen from above where it comes to rest when placed as the
    env places it (see REST_DROP_HEIGHT), mapped by rays cast down (one private simulation with the env's
    physics; the object-frame origin dropped at x = y = 0)."""
    sim = Simulation()
    try:
        client = sim.client
        assert client is not None
        drop = np.array([TABLE_CENTRE_XY[0], TABLE_CENTRE_XY[1], REST_DROP_HEIGHT])
        body = client.loadURDF(
            str(path),
            basePosition=(drop - offset).tolist(),
            globalScaling=scale,
            flags=pybullet.URDF_ENABLE_CACHED_GRAPHICS_SHAPES,
        )
        links = range(-1, client.getNumJoints(body))
        dynamics: dict[str, float] = {
            "spinningFriction": DEFAULT_SPINNING_FRICTION,
            "rollingFriction": DEFAULT_ROLLING_FRICTION,
            "restitution": DEFAULT_RESTITUTION,
        }
        if friction is not None:
            dynamics["lateralFriction"] = friction
        for link in links:
            client.changeDynamics(body, link, **dynamics)
        settling = sim.settle(body, REST_MAX_STEPS, REST_STILL_STEPS)
        client.removeBody(sim.table)  # the rays see the object alone
        boxes = [client.getAABB(body, link) for link in links]
        lo, hi = np.min([b[0] for b in boxes], axis=0), np.max([b[1] for b in boxes], axis=0)
        spacing = 0.5 * grasp_cell(float(np.max(hi[:2] - lo[:2])))
        axes = []
        for k in range(2):
            samples = np.arange(lo[k] + 0.5 * spacing, hi[k], spacing)
            axes.append(samples if len(samples) else np.array([0.5 * (lo[k] + hi[k])]))
        px, py = np.meshgrid(*axes)
        starts = np.c_[px.ravel(), py.ravel(), np.full(px.size, hi[2] + 0.01)]
        ends = np.c_[px.ravel(), py.ravel(), np.full(px.size, lo[2] - 0.01)]
        heights = np.zeros(px.size)
        for first in range(0, px.size, RAY_BATCH):
            hits = client.rayTestBatch(
                starts[first : first + RAY_BATCH].tolist(), ends[first : first + RAY_BATCH].tolist()
            )
            for index, hit in enumerate(hits, start=first):
                if hit[0] == body:
                    heights[index] = max(hit[3][2], 0.0)
        return HeightMap(
            xs=axes[0] - drop[0],
            ys=axes[1] - drop[1],
            heights=heights.reshape(px.shape),
            spacing=spacing,
            at_rest=settling.at_rest,
        )
    finally:
        sim.close()
