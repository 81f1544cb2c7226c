"""The objects to grasp: primitives -> compound rigid bodies (the paper's Shape Decomposition).

One module per job (mass, primitives, spec, catalogue, fit, user, generated, resolve, bodies), each importable
on its own; this package re-exports their public names, so ``from grasp_env.objects import X`` works for all of
them. What each holds: docs/design/objects.md.
"""

from grasp_env.conventions import OBJECT_SETS
from grasp_env.sim.gripper import (  # the gripper the catalogue's design rules refer to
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
from grasp_env.objects.fit import FitLimits, ObjectFit, check_fit, fit_problems, measure_fit
from grasp_env.objects.generated import (GENERATED_LIMITS, GeneratedFamily, generate_object, generated_object,
                                         is_generated_name, mass_offset_of, parse_family, support_margin)
from grasp_env.objects.mass import MassProperties, box_mass_properties, is_closed_mesh, mesh_mass_properties
from grasp_env.objects.primitives import (ABS, PINE, POLYPROPYLENE, RGBA, RUBBER, STEEL, WOOD, Box, ConvexMesh,
                                          Cylinder, Primitive, Prism, Sphere, Vec3)
from grasp_env.objects.resolve import (AnyObject, expand_sets, object_key, object_keys, resolve_objects, set_members,
                                      stored_object_names)
from grasp_env.objects.spec import (CATEGORIES, DEFAULT_RESTITUTION, DEFAULT_ROLLING_FRICTION,
                                    DEFAULT_SPINNING_FRICTION, MAX_PRIMITIVES, Category, ObjectSpec, ReferenceGrasp,
                                    place_on_table)
from grasp_env.objects.user import (DEFAULT_USER_FRICTION, DEFAULT_USER_MASS, ObjectFileNotFoundError, UserObject,
                                    load_user_object, read_obj)
from grasp_env.sim.transforms import rotation_from_rpy, yaw_quaternion

__all__ = [
    "ABS", "AnyObject", "Box", "CATEGORIES", "COLOURS", "Category", "ConvexMesh", "Cylinder", "DEFAULT_RESTITUTION",
    "DEFAULT_ROLLING_FRICTION", "DEFAULT_SPINNING_FRICTION", "DEFAULT_USER_FRICTION", "DEFAULT_USER_MASS",
    "FitLimits", "GENERATED_LIMITS", "GRASP_DEPTH", "GRIPPER_MAX_OPENING", "GeneratedFamily", "HULL_MARGIN",
    "MAX_PRIMITIVES", "MIN_FINGERTIP_HEIGHT", "MassProperties", "OBJECT_SETS", "OBJECT_TABLES",
    "ObjectFileNotFoundError", "ObjectFit", "ObjectSpec", "PAD_HEIGHT", "PAD_THICKNESS", "PAD_WIDTH", "PINE",
    "POLYPROPYLENE", "Primitive", "Prism", "RGBA", "RUBBER", "ReferenceGrasp", "STEEL", "Sphere", "UserObject", "Vec3",
    "WOOD", "box_mass_properties", "build_object_spec", "cached_shape_count", "check_fit", "create_object_body",
    "fit_problems", "forget_cached_shapes", "generate_object", "generated_object", "get_object_pose",
    "get_object_spec", "is_closed_mesh", "is_generated_name", "load_user_object", "mass_offset_of", "measure_fit",
    "mesh_mass_properties", "object_key", "object_keys", "object_names", "parse_family", "place_on_table",
    "read_obj", "expand_sets", "reset_object_pose", "resolve_objects", "rotation_from_rpy", "set_members",
    "stored_object_names", "support_margin",
    "world_vertices", "yaw_quaternion",
]
