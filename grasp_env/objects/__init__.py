"""The objects to grasp: primitives -> compound rigid bodies (the paper's Shape Decomposition).

One module per job, each importable on its own; this package re-exports their public names, so
``from grasp_env.objects import X`` works for all of them.

- :mod:`~grasp_env.objects.mass`: :class:`MassProperties` (mass, COM, inertia; combined with the
  parallel-axis theorem), closed forms for boxes and closed meshes. Numpy only.
- :mod:`~grasp_env.objects.primitives`: :class:`Box`, :class:`Cylinder`, :class:`Sphere`, :class:`Prism`
  with their exact mass properties and bounding boxes; material densities. Numpy only.
- :mod:`~grasp_env.objects.spec`: :class:`ObjectSpec`, a named compound of primitives with friction,
  restitution and :class:`ReferenceGrasp` s, in the object frame (see that module); :func:`place_on_table`.
- :mod:`~grasp_env.objects.catalogue`: the paper's 11 objects, each built from one readable dimension
  table (``OBJECT_TABLES``); :func:`build_object_spec` rebuilds one with changed entries for tuning.
- :mod:`~grasp_env.objects.user`: :class:`UserObject` from the user's ``.obj`` meshes or ``.urdf`` files.
- :mod:`~grasp_env.objects.resolve`: :func:`resolve_objects` turns names, set names, paths and dicts
  into a list of objects (what ``objects=`` of the env and the collector accepts).
- :mod:`~grasp_env.objects.bodies`: :func:`create_object_body` builds any of them in a ``BulletClient``
  (shapes cached per client), and the object-frame pose of a body.

A further family of objects (e.g. generated ones) is one more module producing :class:`ObjectSpec` s,
which :mod:`~grasp_env.objects.resolve` then names.
"""

from grasp_env.conventions import OBJECT_SETS
from grasp_env.gripper import (  # the gripper the catalogue's design rules refer to
    GRASP_DEPTH,
    GRIPPER_MAX_OPENING,
    MIN_FINGERTIP_HEIGHT,
    PAD_HEIGHT,
    PAD_THICKNESS,
    PAD_WIDTH,
)
from grasp_env.objects.bodies import (HULL_MARGIN, cached_shape_count, create_object_body, forget_cached_shapes,
                                      get_object_pose, reset_object_pose, world_vertices)
from grasp_env.objects.catalogue import COLOURS, OBJECT_TABLES, build_object_spec, get_object_spec, object_names
from grasp_env.objects.mass import MassProperties, box_mass_properties, mesh_mass_properties
from grasp_env.objects.primitives import (ABS, PINE, POLYPROPYLENE, RGBA, RUBBER, STEEL, WOOD, Box, Cylinder,
                                          Primitive, Prism, Sphere, Vec3)
from grasp_env.objects.resolve import AnyObject, resolve_objects
from grasp_env.objects.spec import (DEFAULT_RESTITUTION, DEFAULT_ROLLING_FRICTION, DEFAULT_SPINNING_FRICTION,
                                    MAX_PRIMITIVES, Category, ObjectSpec, ReferenceGrasp, place_on_table)
from grasp_env.objects.user import (DEFAULT_USER_FRICTION, DEFAULT_USER_MASS, ObjectFileNotFoundError, UserObject,
                                    load_user_object, read_obj)
from grasp_env.transforms import rotation_from_rpy, yaw_quaternion

__all__ = [
    "ABS", "AnyObject", "Box", "COLOURS", "Category", "Cylinder", "DEFAULT_RESTITUTION", "DEFAULT_ROLLING_FRICTION",
    "DEFAULT_SPINNING_FRICTION", "DEFAULT_USER_FRICTION", "DEFAULT_USER_MASS", "GRASP_DEPTH", "GRIPPER_MAX_OPENING",
    "HULL_MARGIN", "MAX_PRIMITIVES", "MIN_FINGERTIP_HEIGHT", "MassProperties", "OBJECT_SETS", "OBJECT_TABLES",
    "ObjectFileNotFoundError", "ObjectSpec", "PAD_HEIGHT", "PAD_THICKNESS", "PAD_WIDTH", "PINE", "POLYPROPYLENE",
    "Primitive", "Prism", "RGBA", "RUBBER", "ReferenceGrasp", "STEEL", "Sphere", "UserObject", "Vec3", "WOOD",
    "box_mass_properties", "build_object_spec", "cached_shape_count", "create_object_body", "forget_cached_shapes",
    "get_object_pose", "get_object_spec", "load_user_object", "mesh_mass_properties", "object_names",
    "place_on_table", "read_obj", "reset_object_pose", "resolve_objects", "rotation_from_rpy", "world_vertices",
    "yaw_quaternion",
]
