"""The paper's 11 objects: each built from one readable dimension table, with its reference grasps.

``OBJECT_TABLES`` holds every dimension (m), density (kg/m^3) and friction; ``COLOURS`` the colours;
:func:`build_object_spec` rebuilds an object with changed entries (for tuning) and :func:`get_object_spec`
shares one built copy. The object sets are :data:`grasp_env.conventions.OBJECT_SETS`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from types import MappingProxyType
from typing import Any

from grasp_env.conventions import OBJECT_SETS
from grasp_env.objects.primitives import (
    ABS,
    PINE,
    POLYPROPYLENE,
    RGBA,
    STEEL,
    WOOD,
    Box,
    Cylinder,
    Primitive,
    Prism,
    Sphere,
)
from grasp_env.objects.spec import Category, ObjectSpec, ReferenceGrasp, place_on_table
from grasp_env.sim.gripper import GRIPPER_MAX_OPENING
from grasp_env.validate import check_float

# --------------------------------------------------------------------------------------------------
# The paper's 11 objects. One table per object: every dimension (m), density (kg/m^3) and friction.
# Frames below are "design frames"; place_on_table() moves each object (and its grasps) into the
# object-frame convention. Grasp yaw = direction of the jaw-closing axis (0: along x, pi/2: along y).
# Design rules (the notes of the reference grasps say which one applies):
# - a good grasp closes across a dimension < 70 mm close to the COM, with both pads clear of the rest;
# - a bad grasp lies on the object and fails for a physical reason: a pad lands on top of the object
#   (the chord along the closing axis, from the grasp point, exceeds the 42.5 mm half-opening; the
#   force-limited descent stops there), or the gravity torque about the closing axis exceeds what
#   friction on the pads can resist (the hammer's handle end), or a pad lands on the ball's shoulder.
# All were checked in the env (scripts/bench/check_reference_grasps.py, both robot modes, 20 poses each).
# --------------------------------------------------------------------------------------------------

_HALF_OPEN = 0.5 * GRIPPER_MAX_OPENING

OBJECT_TABLES: Mapping[str, Mapping[str, float]] = MappingProxyType(
    {
        # a square wooden bar lying along x
        "bar": MappingProxyType(dict(length=0.200, width=0.025, height=0.025, density=WOOD, friction=0.6)),
        # a painted wooden ball; friction 0.5 so that pads squeezing it far off-centre push it out
        "sphere": MappingProxyType(dict(diameter=0.065, density=PINE, friction=0.5)),
        # an isosceles triangular prism standing on its triangle: base along x, apex at +y
        "triangle": MappingProxyType(dict(base=0.100, apex_height=0.060, thickness=0.040, density=WOOD, friction=0.6)),
        # an upright wooden cylinder
        "cylinder": MappingProxyType(dict(diameter=0.060, height=0.080, density=WOOD, friction=0.6)),
        # a wooden box: longer than the opening along x, graspable across y
        "box": MappingProxyType(dict(length=0.120, width=0.050, height=0.050, density=PINE, friction=0.6)),
        # a T: crossbar along x at the +y end, stem along y
        "t_shape": MappingProxyType(
            dict(bar_length=0.120, stem_length=0.090, width=0.030, height=0.030, density=WOOD, friction=0.6)
        ),
        # a hammer along x: wooden handle from x=0, steel head at the +x end
        "hammer": MappingProxyType(
            dict(
                handle_length=0.180,
                handle_width=0.030,
                handle_height=0.020,
                head_length=0.030,
                head_width=0.080,
                head_height=0.025,
                handle_density=WOOD,
                head_density=STEEL,
                friction=0.6,
            )
        ),
        # a T (arms along x, stem along -y) with a tall cylindrical hub at the junction, like a pipe tee
        "modified_t_shape": MappingProxyType(
            dict(
                arm_length=0.040,
                stem_length=0.080,
                width=0.028,
                height=0.028,
                hub_diameter=0.050,
                hub_height=0.055,
                density=WOOD,
                friction=0.6,
            )
        ),
        # a box too wide to grasp in any direction, with a knob on its lid (the only graspable part)
        "modified_box": MappingProxyType(
            dict(
                length=0.100,
                width=0.090,
                height=0.040,
                knob_length=0.060,
                knob_width=0.025,
                knob_height=0.030,
                density=PINE,
                friction=0.6,
            )
        ),
        # a mug: wall as a ring of trapezoidal segments, open at the top, bottom disc, handle at +x
        "cup": MappingProxyType(
            dict(
                outer_diameter=0.100,
                wall=0.015,
                height=0.075,
                bottom=0.006,
                segments=12,
                handle_reach=0.028,
                handle_width=0.016,
                handle_bar=0.012,
                handle_arm=0.012,
                handle_gap_bottom=0.012,
                density=POLYPROPYLENE,
                friction=0.6,
            )
        ),
        # closed scissors along x: plastic finger loops at -x, steel pivot block, steel blades towards +x
        "scissors": MappingProxyType(
            dict(
                loop_length=0.045,
                loop_width=0.030,
                loop_bar=0.012,
                loop_gap=0.0,
                loop_height=0.010,
                pivot_size=0.024,
                pivot_height=0.010,
                blade_length=0.100,
                blade_root_width=0.018,
                blade_tip_width=0.010,
                blade_thickness=0.006,
                handle_density=ABS,
                pivot_density=STEEL,
                blade_density=STEEL,
                friction=0.6,
            )
        ),
    }
)

COLOURS: Mapping[str, RGBA] = MappingProxyType(
    {
        "bar": (0.95, 0.55, 0.10, 1.0),  # orange
        "sphere": (0.85, 0.12, 0.12, 1.0),  # red
        "triangle": (0.95, 0.85, 0.15, 1.0),  # yellow
        "cylinder": (0.15, 0.35, 0.85, 1.0),  # blue
        "box": (0.20, 0.70, 0.30, 1.0),  # green
        "t_shape": (0.55, 0.25, 0.75, 1.0),  # purple
        "hammer_handle": (0.80, 0.62, 0.40, 1.0),  # light wood
        "hammer_head": (0.30, 0.32, 0.36, 1.0),  # dark steel
        "modified_t_shape": (0.00, 0.60, 0.60, 1.0),  # teal
        "modified_t_shape_hub": (0.00, 0.40, 0.45, 1.0),  # dark teal
        "modified_box": (0.95, 0.50, 0.70, 1.0),  # pink
        "modified_box_knob": (0.60, 0.15, 0.35, 1.0),  # maroon
        "cup": (0.45, 0.75, 0.95, 1.0),  # sky blue
        "scissors_handle": (0.60, 0.85, 0.10, 1.0),  # lime
        "scissors_blade": (0.78, 0.80, 0.83, 1.0),  # silver
    }
)


#: What a builder makes of its table: the primitives and reference grasps (in one frame) and a description.
Built = tuple[Sequence[Primitive], Sequence[ReferenceGrasp], str]


def _bar(t: Mapping[str, float]) -> Built:
    L, W, H = t["length"], t["width"], t["height"]
    parts = [Box(size=(L, W, H), position=(0, 0, H / 2), density=t["density"], rgba=COLOURS["bar"])]
    grasps = [
        ReferenceGrasp(0.0, 0.0, math.pi / 2, True, "across the width at the centre"),
        ReferenceGrasp(0.25 * L, 0.0, math.pi / 2, True, "across the width, a quarter length off-centre"),
        ReferenceGrasp(0.0, 0.0, 0.0, False, "along the length: longer than the opening, pads land on top"),
        ReferenceGrasp(-0.25 * L, 0.0, 0.0, False, "along the length off-centre: pads land on top"),
    ]
    return parts, grasps, "a square bar; graspable across its width anywhere, never along it"


def _sphere(t: Mapping[str, float]) -> Built:
    R = 0.5 * t["diameter"]
    parts = [Sphere(radius=R, position=(0, 0, R), density=t["density"], rgba=COLOURS["sphere"])]
    # Centred, the fingertips stop 12.5 mm above the equator: the pad edges meet the ball at
    # asin(12.5/32.5) = 23 deg below the horizontal, tan 23 = 0.42 < friction 0.5, so it holds (at a
    # diameter of 70 mm, tan = 0.48, it slips out: keep the diameter <= 68 mm). Offset along the closing
    # axis by more than the clearance (42.5 mm - 30 mm at the fingertips), a pad lands on the ball's
    # shoulder; the force-limited descent stops there, far above the equator, and the squeezed ball
    # slips out. (Offsets across the pads are held up to ~0.9 R: the pads are 22 mm wide.)
    grasps = [
        ReferenceGrasp(0.0, 0.0, 0.0, True, "centred"),
        ReferenceGrasp(0.0, 0.0, math.pi / 2, True, "centred, other direction"),
        ReferenceGrasp(
            0.5 * R,
            0.0,
            0.0,
            False,
            "off-centre along the closing axis: a pad lands on the shoulder, the ball slips out",
        ),
        ReferenceGrasp(
            0.6 * R * math.cos(2.0),
            0.6 * R * math.sin(2.0),
            2.0,
            False,
            "off-centre along the closing axis, another direction",
        ),
    ]
    return parts, grasps, "a ball too large to be grasped off-centre"


def _triangle(t: Mapping[str, float]) -> Built:
    B, Hy, T = t["base"], t["apex_height"], t["thickness"]
    parts = [
        Prism(
            vertices=((-B / 2, 0.0), (B / 2, 0.0), (0.0, Hy)),
            height=T,
            position=(0, 0, T / 2),
            density=t["density"],
            rgba=COLOURS["triangle"],
        )
    ]
    grasps = [
        ReferenceGrasp(0.0, Hy / 2, math.pi / 2, True, "base face to apex, mid-height"),
        ReferenceGrasp(0.0, Hy / 3, math.pi / 2, True, "base face to apex, through the centroid"),
        ReferenceGrasp(0.3 * B, 0.08 * Hy, 0.0, False, "along the base near a corner: a pad lands on top"),
        ReferenceGrasp(-0.3 * B, 0.08 * Hy, 0.0, False, "along the base near the other corner"),
    ]
    return (
        parts,
        grasps,
        ("a triangular prism standing on its triangle (the outline the camera sees; the pads meet vertical faces)"),
    )


def _cylinder(t: Mapping[str, float]) -> Built:
    R, H = 0.5 * t["diameter"], t["height"]
    parts = [Cylinder(radius=R, height=H, position=(0, 0, H / 2), density=t["density"], rgba=COLOURS["cylinder"])]
    off = _HALF_OPEN - R + 0.012  # a pad lands 12 mm inside the rim of the flat top
    grasps = [
        ReferenceGrasp(0.0, 0.0, 0.0, True, "centred"),
        ReferenceGrasp(0.0, 0.0, math.pi / 3, True, "centred, another direction"),
        ReferenceGrasp(off, 0.0, 0.0, False, "offset along the closing axis: a pad lands on the top face"),
        ReferenceGrasp(
            -off * math.cos(math.pi / 4),
            -off * math.sin(math.pi / 4),
            math.pi / 4,
            False,
            "offset along the closing axis: a pad lands on the top face",
        ),
    ]
    return parts, grasps, "an upright cylinder; graspable when centred between the jaws"


def _box(t: Mapping[str, float]) -> Built:
    L, W, H = t["length"], t["width"], t["height"]
    parts = [Box(size=(L, W, H), position=(0, 0, H / 2), density=t["density"], rgba=COLOURS["box"])]
    grasps = [
        ReferenceGrasp(0.0, 0.0, math.pi / 2, True, "across the narrow side at the centre"),
        ReferenceGrasp(0.25 * L, 0.0, math.pi / 2, True, "across the narrow side, off-centre"),
        ReferenceGrasp(0.0, 0.0, 0.0, False, "across the long side: wider than the opening"),
        ReferenceGrasp(0.25 * L, 0.0, 0.0, False, "along the long side off-centre: a pad lands on top"),
    ]
    return parts, grasps, "a box wider than the opening one way and narrower the other"


def _t_shape(t: Mapping[str, float]) -> Built:
    Lb, Ls, W, H = t["bar_length"], t["stem_length"], t["width"], t["height"]
    c, d = COLOURS["t_shape"], t["density"]
    parts = [
        Box(size=(Lb, W, H), position=(0, Ls + W / 2, H / 2), density=d, rgba=c),  # crossbar
        Box(size=(W, Ls, H), position=(0, Ls / 2, H / 2), density=d, rgba=c),  # stem
    ]
    grasps = [
        ReferenceGrasp(0.0, Ls - 0.020, 0.0, True, "across the stem near the crossbar"),
        ReferenceGrasp(0.25 * Lb, Ls + W / 2, math.pi / 2, True, "across the crossbar beside the stem"),
        ReferenceGrasp(0.0, Ls + W / 2, 0.0, False, "along the crossbar: longer than the opening"),
        ReferenceGrasp(0.0, Ls / 3, math.pi / 2, False, "along the stem: a pad lands on the stem"),
    ]
    return parts, grasps, "a T of two bars"


def _hammer(t: Mapping[str, float]) -> Built:
    Lh, Wh, Hh = t["handle_length"], t["handle_width"], t["handle_height"]
    Lk, Wk, Hk = t["head_length"], t["head_width"], t["head_height"]
    parts = [
        Box(
            size=(Lh, Wh, Hh), position=(Lh / 2, 0, Hh / 2), density=t["handle_density"], rgba=COLOURS["hammer_handle"]
        ),
        Box(
            size=(Lk, Wk, Hk), position=(Lh + Lk / 2, 0, Hk / 2), density=t["head_density"], rgba=COLOURS["hammer_head"]
        ),
    ]
    head_x = Lh + Lk / 2
    grasps = [
        ReferenceGrasp(Lh - 0.025, 0.0, math.pi / 2, True, "across the handle next to the head (near the COM)"),
        ReferenceGrasp(head_x, Wk / 2 - 0.007, 0.0, True, "across the head near its end, pads clear of the handle"),
        ReferenceGrasp(
            0.015, 0.0, math.pi / 2, False, "far end of the handle: the head's weight twists the hammer out of the jaws"
        ),
        ReferenceGrasp(0.06, 0.0, math.pi / 2, False, "handle, far from the head: twists out"),
        ReferenceGrasp(head_x, 0.25 * Wk, math.pi / 2, False, "along the head: wider than the opening"),
    ]
    return parts, grasps, "a hammer: wooden handle, steel head (COM near the head)"


def _modified_t_shape(t: Mapping[str, float]) -> Built:
    La, Ls, W, H = t["arm_length"], t["stem_length"], t["width"], t["height"]
    R, Hc = 0.5 * t["hub_diameter"], t["hub_height"]
    c, d = COLOURS["modified_t_shape"], t["density"]
    parts = [
        Cylinder(radius=R, height=Hc, position=(0, 0, Hc / 2), density=d, rgba=COLOURS["modified_t_shape_hub"]),
        Box(size=(La, W, H), position=(-R - La / 2, 0, H / 2), density=d, rgba=c),  # left arm
        Box(size=(La, W, H), position=(R + La / 2, 0, H / 2), density=d, rgba=c),  # right arm
        Box(size=(W, Ls, H), position=(0, -R - Ls / 2, H / 2), density=d, rgba=c),  # stem
    ]
    grasps = [
        ReferenceGrasp(0.0, 0.0, 0.0, True, "across the hub (pads pass above the arms)"),
        ReferenceGrasp(0.0, 0.0, math.pi / 2, True, "across the hub (pads pass above the stem)"),
        ReferenceGrasp(0.0, -R - 0.025, math.pi / 2, False, "along the stem: pads land on the stem and the hub"),
        ReferenceGrasp(0.0, -R - Ls + 0.020, math.pi / 2, False, "along the stem near its end: a pad lands on it"),
    ]
    return parts, grasps, "a T with a tall cylindrical hub at the junction, like a pipe tee"


def _modified_box(t: Mapping[str, float]) -> Built:
    L, W, H = t["length"], t["width"], t["height"]
    Lk, Wk, Hk = t["knob_length"], t["knob_width"], t["knob_height"]
    d = t["density"]
    parts = [
        Box(size=(L, W, H), position=(0, 0, H / 2), density=d, rgba=COLOURS["modified_box"]),
        Box(size=(Lk, Wk, Hk), position=(0, 0, H + Hk / 2), density=d, rgba=COLOURS["modified_box_knob"]),
    ]
    grasps = [
        ReferenceGrasp(0.0, 0.0, math.pi / 2, True, "across the knob (pads stay above the lid)"),
        ReferenceGrasp(0.0, 0.0, 0.0, True, "along the knob"),
        ReferenceGrasp(0.35 * L, 0.3 * W, 0.0, False, "on the lid near a corner: the pads land on the lid"),
        ReferenceGrasp(
            -0.42 * L,
            -0.3 * W,
            math.pi / 2,
            False,
            "on the lid beyond the knob's end: the pads land on the lid and close on nothing",
        ),
    ]
    return parts, grasps, "a box too wide to grasp either way, with a knob on its lid"


def _cup(t: Mapping[str, float]) -> Built:
    Ro, wall, H, Hb, n = 0.5 * t["outer_diameter"], t["wall"], t["height"], t["bottom"], int(t["segments"])
    Ri = Ro - wall
    d, c = t["density"], COLOURS["cup"]
    half = math.pi / n
    # the bottom: the polygon inside the ring (exactly, so that it neither overlaps nor leaves gaps)
    inner = tuple((Ri * math.cos((2 * k - 1) * half), Ri * math.sin((2 * k - 1) * half)) for k in range(n))
    parts: list[Primitive] = [Prism(vertices=inner, height=Hb, position=(0, 0, Hb / 2), density=d, rgba=c)]
    # ring segment k: a trapezoid between the inner and outer circles (exact ring polygon, no overlaps)
    seg = (
        (Ri * math.cos(half), -Ri * math.sin(half)),
        (Ro * math.cos(half), -Ro * math.sin(half)),
        (Ro * math.cos(half), Ro * math.sin(half)),
        (Ri * math.cos(half), Ri * math.sin(half)),
    )
    for k in range(n):
        parts.append(Prism(vertices=seg, height=H, position=(0, 0, H / 2), rpy=(0, 0, 2 * half * k), density=d, rgba=c))
    # handle at +x: two arms and an outer bar, a vertical loop; starts at the flat of segment 0
    x0 = Ro * math.cos(half)
    reach, Wd, bar, arm, gap = (
        t["handle_reach"],
        t["handle_width"],
        t["handle_bar"],
        t["handle_arm"],
        t["handle_gap_bottom"],
    )
    arm_len = reach - bar
    parts += [
        Box(size=(arm_len, Wd, arm), position=(x0 + arm_len / 2, 0, H - arm / 2), density=d, rgba=c),
        Box(size=(arm_len, Wd, arm), position=(x0 + arm_len / 2, 0, gap + arm / 2), density=d, rgba=c),
        Box(size=(bar, Wd, H - gap), position=(x0 + reach - bar / 2, 0, gap + (H - gap) / 2), density=d, rgba=c),
    ]
    rim = 0.5 * (Ri + Ro)
    grasps = [
        ReferenceGrasp(0.0, rim, math.pi / 2, True, "rim, one jaw inside the cup"),
        ReferenceGrasp(-rim, 0.0, 0.0, True, "rim opposite the handle, one jaw inside"),
        ReferenceGrasp(x0 + reach - 0.012, 0.0, math.pi / 2, True, "across the handle"),
        ReferenceGrasp(0.0, 0.0, 0.0, False, "across the full width: wider than the opening, pads land on the rim"),
        ReferenceGrasp(0.0, 0.0, math.pi / 2, False, "across the full width, the other way"),
    ]
    return parts, grasps, "a mug, open at the top, with a handle"


def _scissors(t: Mapping[str, float]) -> Built:
    Ll, Wl, bar, gap, Hl = t["loop_length"], t["loop_width"], t["loop_bar"], t["loop_gap"], t["loop_height"]
    P, Hp = t["pivot_size"], t["pivot_height"]
    Lb, Wr, Wt, Tb = t["blade_length"], t["blade_root_width"], t["blade_tip_width"], t["blade_thickness"]
    dh, db, ch = t["handle_density"], t["blade_density"], COLOURS["scissors_handle"]
    parts: list[Primitive] = [
        Box(size=(P, P, Hp), position=(0, 0, Hp / 2), density=t["pivot_density"], rgba=COLOURS["scissors_blade"])
    ]
    for sign in (-1.0, 1.0):  # two finger loops behind the pivot, side by side in y
        yc = sign * (gap / 2 + Wl / 2)
        xc = -P / 2 - Ll / 2
        side = Ll - 2 * bar  # the side bars between the two end bars (each part >= bar wide in the image)
        parts += [
            Box(size=(bar, Wl, Hl), position=(xc - Ll / 2 + bar / 2, yc, Hl / 2), density=dh, rgba=ch),
            Box(size=(bar, Wl, Hl), position=(xc + Ll / 2 - bar / 2, yc, Hl / 2), density=dh, rgba=ch),
            Box(size=(side, bar, Hl), position=(xc, yc - Wl / 2 + bar / 2, Hl / 2), density=dh, rgba=ch),
            Box(size=(side, bar, Hl), position=(xc, yc + Wl / 2 - bar / 2, Hl / 2), density=dh, rgba=ch),
        ]
    x0 = P / 2
    parts.append(
        Prism(
            vertices=((x0, -Wr / 2), (x0 + Lb, -Wt / 2), (x0 + Lb, Wt / 2), (x0, Wr / 2)),
            height=Tb,
            position=(0, 0, Tb / 2),
            density=db,
            rgba=COLOURS["scissors_blade"],
        )
    )
    grasps = [
        ReferenceGrasp(0.0, 0.0, math.pi / 2, True, "across the pivot block"),
        ReferenceGrasp(-P / 2 - 0.3 * Ll, 0.0, math.pi / 2, True, "across both finger loops, near the pivot"),
        ReferenceGrasp(x0 + 0.45 * Lb, 0.0, 0.0, False, "along the blades: both pads land on them"),
        ReferenceGrasp(x0 + 0.55 * Lb, 0.0, 0.3, False, "along the blades, slanted: both pads land on them"),
    ]
    return parts, grasps, "closed scissors: plastic finger loops, steel pivot block and blades"


_BUILDERS = {
    "bar": _bar,
    "sphere": _sphere,
    "triangle": _triangle,
    "cylinder": _cylinder,
    "box": _box,
    "t_shape": _t_shape,
    "hammer": _hammer,
    "modified_t_shape": _modified_t_shape,
    "modified_box": _modified_box,
    "cup": _cup,
    "scissors": _scissors,
}


def object_names() -> tuple[str, ...]:
    """Names of the built-in objects, in the paper's order."""
    return OBJECT_SETS["all"]


def build_object_spec(name: str, **overrides: float) -> ObjectSpec:
    """Build a built-in object from its table, with some entries replaced (for tuning), e.g.
    ``build_object_spec("hammer", head_density=5000.0, friction=0.5)``."""
    if name not in OBJECT_TABLES:
        raise ValueError(unknown_object_message(name))
    table = dict(OBJECT_TABLES[name])
    unknown = sorted(set(overrides) - set(table))
    if unknown:
        raise ValueError(f"{name}: unknown table entries {unknown}; valid entries: {sorted(table)}")
    for key, value in overrides.items():
        table[key] = check_float(f"{name}.{key}", float(value), 0)
    parts, grasps, description = _BUILDERS[name](table)
    placed, placed_grasps = place_on_table(parts, grasps)
    category: Category = "simple" if name in OBJECT_SETS["simple"] else "complex"
    return ObjectSpec(
        name=name,
        category=category,
        primitives=placed,
        lateral_friction=table["friction"],
        reference_grasps=placed_grasps,
        description=description,
    )


_SPECS: dict[str, ObjectSpec] = {}


def get_object_spec(name: str) -> ObjectSpec:
    """The built-in object ``name`` (built once, then shared)."""
    if name not in _SPECS:
        _SPECS[name] = build_object_spec(name)
    return _SPECS[name]


def unknown_object_message(name: Any) -> str:
    """The error message for a name that is no object: every valid name and set, and the file alternative."""
    return (
        f"unknown object {name!r}; valid names: {', '.join(object_names())}; sets: "
        f"{', '.join(OBJECT_SETS)}; or a path to a .urdf or .obj file"
    )
