"""Objects as pybullet bodies: creating them in a ``BulletClient``, their pose, their shapes.

:func:`create_object_body` builds any object (built-in, OBJ, URDF), with collision and visual shapes cached per
client. ``getBasePositionAndOrientation`` reports the centre-of-mass frame: use :func:`get_object_pose` /
:func:`reset_object_pose` for the object frame, and call :func:`forget_cached_shapes` before ``resetSimulation``.
Costs and pybullet's memory per body: docs/design/objects.md.
"""

from __future__ import annotations

import atexit
import hashlib
import os
import shutil
import tempfile
import weakref
from collections.abc import Sequence
from typing import Any

import numpy as np

from grasp_env.objects.primitives import Box, ConvexMesh, Cylinder, Primitive, Prism, Sphere, finite_vector
from grasp_env.objects.resolve import AnyObject
from grasp_env.objects.spec import ObjectSpec
from grasp_env.objects.user import UserObject
from grasp_env.sim.bullet import BulletClient, pybullet
from grasp_env.sim.transforms import matrix_to_quaternion, quaternion_to_matrix, rotation_from_rpy
from grasp_env.validate import check_float

HULL_MARGIN = 0.0005  # m, collision margin set on bodies with convex hulls (zero breaks pybullet ray tests)

_SHAPES: weakref.WeakKeyDictionary[BulletClient, dict[Any, tuple[int, int]]] = weakref.WeakKeyDictionary()
#: The maximal-coordinate bodies made per client (their inertial frame is their link frame).
_MAXIMAL: weakref.WeakKeyDictionary[BulletClient, set[int]] = weakref.WeakKeyDictionary()


def _link_frame(obj: AnyObject) -> tuple[np.ndarray, np.ndarray]:
    """Pose (position, rotation) in the object frame of the body's pybullet base link frame.

    Built-in and OBJ bodies put their link frame at the COM along the principal axes (so pybullet needs no
    inertial offset: with one, its rayTest misses parts of compound shapes). A URDF keeps its own link
    frame, shifted by the object's offset.
    """
    if isinstance(obj, UserObject) and obj.kind == "urdf":
        return -np.asarray(obj.offset), np.eye(3)
    props = obj.mass_properties
    assert props is not None
    return props.com, props.principal_axes


def create_object_body(
    client: BulletClient,
    obj: AnyObject,
    position: Sequence[float] = (0.0, 0.0, 0.0),
    yaw: float = 0.0,
    inertial_offset: Sequence[float] | None = None,
    maximal_coordinates: bool = False,
) -> int:
    """Create ``obj`` as one rigid body with its object frame at ``position`` (x, y, z), rotated ``yaw``
    about z; with z = 0 it rests on the table. Returns the pybullet body id.

    Built-in and OBJ objects: one base link with a compound collision shape and a matching visual shape
    (both cached per client and object, so repeated creation allocates no new shapes), the link frame at
    the computed COM along the principal axes, the principal moments as the inertia diagonal, and the
    object's friction and restitution. URDF objects are loaded with ``loadURDF`` (graphics shapes cached
    by pybullet). Query and set the object frame with :func:`get_object_pose` / :func:`reset_object_pose`.
    ``inertial_offset`` (m, in the base link frame; built-in and OBJ objects) moves the centre of mass away from
    the computed one (domain randomization). ``maximal_coordinates`` makes a maximal-coordinate rigid body instead
    of a multibody (cheaper to step in contact, but its contacts resolve otherwise: for making clutter, never for
    a grasp); its mass is passed with its inertia, since ``localInertiaDiagonal`` alone sets such a body's mass to 0.
    """
    if not isinstance(obj, (ObjectSpec, UserObject)):
        raise TypeError(f"obj must be an ObjectSpec or UserObject, got {type(obj).__name__}")
    pos = np.asarray(finite_vector(position, 3, "position"))
    yaw = check_float("yaw", float(yaw))
    rotation = rotation_from_rpy((0.0, 0.0, yaw))
    link_pos, link_rot = _link_frame(obj)
    base_position = (pos + rotation @ link_pos).tolist()
    base_orientation = matrix_to_quaternion(rotation @ link_rot)
    if isinstance(obj, UserObject) and obj.kind == "urdf":
        body = client.loadURDF(
            obj.path,
            basePosition=base_position,
            baseOrientation=base_orientation,
            globalScaling=obj.scale,
            flags=pybullet.URDF_ENABLE_CACHED_GRAPHICS_SHAPES,
            **({"useMaximalCoordinates": True} if maximal_coordinates else {}),
        )
        dynamics: dict[str, Any] = {  # changeDynamics' keyword arguments
            "spinningFriction": obj.spinning_friction,
            "rollingFriction": obj.rolling_friction,
            "restitution": obj.restitution,
        }
        if obj.lateral_friction is not None:
            dynamics["lateralFriction"] = obj.lateral_friction
        for link in range(-1, client.getNumJoints(body)):
            client.changeDynamics(body, link, **dynamics)
        if maximal_coordinates:
            _MAXIMAL.setdefault(client, set()).add(body)
        return body
    collision, visual = _cached_shapes(client, obj, with_visual=not maximal_coordinates)
    props = obj.mass_properties
    assert props is not None
    body = client.createMultiBody(
        baseMass=props.mass,
        baseCollisionShapeIndex=collision,
        baseVisualShapeIndex=visual,
        basePosition=base_position,
        baseOrientation=base_orientation,
        **({"baseInertialFramePosition": list(inertial_offset)} if inertial_offset is not None else {}),
        **({"useMaximalCoordinates": True} if maximal_coordinates else {}),
    )
    dynamics = {
        **({"mass": props.mass} if maximal_coordinates else {}),
        "localInertiaDiagonal": props.principal_moments.tolist(),
        "lateralFriction": obj.lateral_friction,
        "spinningFriction": obj.spinning_friction,
        "rollingFriction": obj.rolling_friction,
        "restitution": obj.restitution,
    }
    if isinstance(obj, UserObject) or any(isinstance(p, (Prism, ConvexMesh)) for p in obj.primitives):
        dynamics["collisionMargin"] = HULL_MARGIN
    client.changeDynamics(body, -1, **dynamics)
    if maximal_coordinates:
        _MAXIMAL.setdefault(client, set()).add(body)
    return body


def _cached_shapes(client: BulletClient, obj: AnyObject, with_visual: bool = True) -> tuple[int, int]:
    per_client = _SHAPES.setdefault(client, {})
    key = obj if with_visual else (obj, "no visual")
    if key not in per_client:
        per_client[key] = _create_shapes(client, obj, with_visual)
    return per_client[key]


def _create_shapes(client: BulletClient, obj: AnyObject, with_visual: bool = True) -> tuple[int, int]:
    """The object's collision shape and (``with_visual``, else -1) its visual shape in ``client``."""
    link_pos, link_rot = _link_frame(obj)
    to_link = link_rot.T  # object frame -> link frame
    if isinstance(obj, UserObject):
        scale = [obj.scale] * 3
        frame = to_link @ (-np.asarray(obj.offset) - link_pos)
        orientation = matrix_to_quaternion(to_link)
        # the convex hull is inflated by the margin: lift it so that it rests on the table
        lifted = frame + to_link @ np.array([0.0, 0.0, HULL_MARGIN])
        collision = client.createCollisionShape(
            pybullet.GEOM_MESH,
            fileName=obj.path,
            meshScale=scale,
            collisionFramePosition=lifted.tolist(),
            collisionFrameOrientation=orientation,
        )
        visual = -1
        if with_visual:
            visual = client.createVisualShape(
                pybullet.GEOM_MESH,
                fileName=obj.path,
                meshScale=scale,
                visualFramePosition=frame.tolist(),
                visualFrameOrientation=orientation,
                rgbaColor=list(obj.rgba),
            )
    else:
        positions = [(to_link @ (np.asarray(p.position) - link_pos)).tolist() for p in obj.primitives]
        orientations = [list(matrix_to_quaternion(to_link @ p.rotation)) for p in obj.primitives]
        collision = client.createCollisionShapeArray(
            collisionFramePositions=positions,
            collisionFrameOrientations=orientations,
            **_shape_arrays([_primitive_shape(p, collision=True) for p in obj.primitives]),
        )
        visual = -1
        if with_visual:
            visual = client.createVisualShapeArray(
                visualFramePositions=positions,
                visualFrameOrientations=orientations,
                rgbaColors=[list(p.rgba) for p in obj.primitives],
                **_shape_arrays([_primitive_shape(p, collision=False) for p in obj.primitives]),
            )
    if collision < 0 or (with_visual and visual < 0):
        raise RuntimeError(f"pybullet could not create the shapes of {obj.name!r}")
    return collision, visual


def _primitive_shape(primitive: Primitive, collision: bool) -> dict[str, Any]:
    """pybullet shape-array entries of one primitive (its collision or its visual geometry)."""
    if isinstance(primitive, Box):
        return {"shapeType": pybullet.GEOM_BOX, "halfExtents": [0.5 * s for s in primitive.size]}
    if isinstance(primitive, Cylinder):
        return {"shapeType": pybullet.GEOM_CYLINDER, "radius": primitive.radius, "length": primitive.height}
    if isinstance(primitive, Sphere):
        return {"shapeType": pybullet.GEOM_SPHERE, "radius": primitive.radius}
    if isinstance(primitive, (Prism, ConvexMesh)):
        # pybullet inflates convex hulls by their collision margin: shrink the hull by as much
        mesh = primitive.collision_mesh(HULL_MARGIN) if collision else primitive.local_mesh()
        return {"shapeType": pybullet.GEOM_MESH, "fileName": _mesh_obj_file(*mesh), "meshScale": [1.0, 1.0, 1.0]}
    raise TypeError(f"no pybullet shape for a {type(primitive).__name__}")


def _shape_arrays(shapes: list[dict[str, Any]]) -> dict[str, list[Any]]:
    return {
        "shapeTypes": [s["shapeType"] for s in shapes],
        "radii": [s.get("radius", 0.0) for s in shapes],
        "halfExtents": [s.get("halfExtents", [0.0, 0.0, 0.0]) for s in shapes],
        "lengths": [s.get("length", 0.0) for s in shapes],
        "fileNames": [s.get("fileName", "") for s in shapes],
        "meshScales": [s.get("meshScale", [1.0, 1.0, 1.0]) for s in shapes],
    }


def forget_cached_shapes(client: BulletClient) -> None:
    """Drop the shape ids cached for ``client`` (call it after ``client.resetSimulation()``)."""
    _SHAPES.pop(client, None)
    _MAXIMAL.pop(client, None)


def cached_shape_count(client: BulletClient) -> int:
    """How many objects have shapes cached in ``client`` (for leak tests)."""
    return len(_SHAPES.get(client, {}))


def get_object_pose(client: BulletClient, body: int, obj: AnyObject) -> tuple[np.ndarray, np.ndarray]:
    """World pose (position (3,), quaternion (x, y, z, w)) of the object frame of ``body`` (created from
    ``obj``). Not ``getBasePositionAndOrientation``, which reports the COM frame."""
    com_pos, com_orn = client.getBasePositionAndOrientation(body)
    local_pos, local_orn = _inertial_frame(client, body)
    link_world_pos, link_world_orn = client.multiplyTransforms(
        com_pos, com_orn, *client.invertTransform(local_pos, local_orn)
    )
    link_pos, link_rot = _link_frame(obj)
    rotation = quaternion_to_matrix(link_world_orn) @ link_rot.T
    position = np.asarray(link_world_pos) - rotation @ link_pos
    return position, matrix_to_quaternion(rotation)


def reset_object_pose(
    client: BulletClient,
    body: int,
    obj: AnyObject,
    position: Sequence[float] | np.ndarray,
    orientation: float | Sequence[float] | np.ndarray,
) -> None:
    """Teleport ``body`` so that its object frame is at ``position`` with ``orientation`` (a yaw or a
    quaternion (x, y, z, w)), and zero its velocity."""
    pos = np.asarray(finite_vector(position, 3, "position"))
    rotation = _orientation_matrix(orientation)
    link_pos, link_rot = _link_frame(obj)
    link_world_pos = (pos + rotation @ link_pos).tolist()
    link_world_orn = matrix_to_quaternion(rotation @ link_rot)
    local_pos, local_orn = _inertial_frame(client, body)
    com_pos, com_orn = client.multiplyTransforms(link_world_pos, link_world_orn, local_pos, local_orn)
    client.resetBasePositionAndOrientation(body, com_pos, com_orn)
    client.resetBaseVelocity(body, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0])


def _inertial_frame(client: BulletClient, body: int) -> tuple[Sequence[float], Sequence[float]]:
    """The base's inertial frame in its link frame. A maximal-coordinate body (made with none) has its link frame
    as inertial frame; ``getDynamicsInfo`` leaves that entry unset for such a body."""
    if body in _MAXIMAL.get(client, ()):
        return (0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0)
    local_pos, local_orn = client.getDynamicsInfo(body, -1)[3:5]
    return local_pos, local_orn


def world_vertices(
    obj: AnyObject, position: Sequence[float] | np.ndarray, orientation: float | Sequence[float] | np.ndarray
) -> np.ndarray:
    """World-frame points of the object's collision geometry (round surfaces as 32-gons; a URDF as the
    corners of its bounding box) for its object frame at ``position`` with ``orientation`` (a yaw or a
    quaternion (x, y, z, w)), (N, 3)."""
    rotation = _orientation_matrix(orientation)
    return obj.vertices @ rotation.T + np.asarray(finite_vector(position, 3, "position"))


def _orientation_matrix(orientation: float | Sequence[float] | np.ndarray) -> np.ndarray:
    """A yaw (radians about z) or a quaternion (x, y, z, w) as a rotation matrix."""
    if isinstance(orientation, (int, float, np.floating, np.integer)):
        return rotation_from_rpy((0.0, 0.0, float(orientation)))
    values = tuple(orientation)
    if len(values) != 4:
        raise ValueError(f"orientation must be a yaw (float) or a quaternion (x, y, z, w), got {values!r}")
    return quaternion_to_matrix(values)


# Prism and convex meshes: pybullet's shape arrays take meshes only from files, written once per process.

_MESH_DIR: dict[int, str] = {}  # pid -> directory, so a forked child never deletes its parent's files


def _mesh_dir() -> str:
    pid = os.getpid()
    if pid not in _MESH_DIR:
        path = tempfile.mkdtemp(prefix="grasp_env_meshes_")
        _MESH_DIR[pid] = path
        atexit.register(_remove_mesh_dir, pid, path)
    return _MESH_DIR[pid]


def _remove_mesh_dir(pid: int, path: str) -> None:
    if os.getpid() == pid:
        shutil.rmtree(path, ignore_errors=True)


_MESH_FILES: dict[tuple, str] = {}  # (pid, the mesh's arrays) -> the path of its file


def _mesh_obj_file(vertices: np.ndarray, triangles: np.ndarray) -> str:
    """Path of an OBJ file holding a closed mesh (flat-shaded, outward faces), written once per content."""
    vertices, triangles = np.asarray(vertices), np.asarray(triangles)
    key: tuple = (os.getpid(), vertices.dtype.str, vertices.shape, vertices.tobytes(), triangles.dtype.str)
    key += (triangles.shape, triangles.tobytes())
    known = _MESH_FILES.get(key)
    if known is not None and os.path.exists(known):
        return known
    _MESH_FILES[key] = path = _write_mesh_obj_file(vertices, triangles)
    return path


def _write_mesh_obj_file(vertices: np.ndarray, triangles: np.ndarray) -> str:
    text = ["# grasp_env mesh"] + [f"v {x:.9g} {y:.9g} {z:.9g}" for x, y, z in vertices]
    normals = []
    for a, b, c in triangles:
        n = np.cross(vertices[b] - vertices[a], vertices[c] - vertices[a])
        normals.append(n / np.linalg.norm(n))
    text += [f"vn {x:.6f} {y:.6f} {z:.6f}" for x, y, z in normals]
    text += [f"f {a + 1}//{k + 1} {b + 1}//{k + 1} {c + 1}//{k + 1}" for k, (a, b, c) in enumerate(triangles)]
    content = "\n".join(text) + "\n"
    path = os.path.join(_mesh_dir(), hashlib.sha1(content.encode()).hexdigest()[:16] + ".obj")
    if not os.path.exists(path):
        tmp = f"{path}.{os.getpid()}.tmp"
        with open(tmp, "w", encoding="utf-8") as f:
            f.write(content)
        os.replace(tmp, path)
    return path
