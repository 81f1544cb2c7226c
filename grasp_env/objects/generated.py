"""Objects nobody designed: seeded families of random compounds of primitives and random convex meshes.

Numpy only: makes :class:`~grasp_env.objects.spec.ObjectSpec` s that fit :data:`GENERATED_LIMITS` and rest stably
(:data:`STABILITY_MARGIN`). A family is named as in :data:`FAMILY_FORMS` (``"generated"``, ``"generated:hard:24"``,
...); object ``i`` is drawn from ``SeedSequence([GENERATOR_TAG, GENERATOR_VERSION, *stream, mass offset, i])``, so
a name such as ``gen_eval_007`` always means the same object: bump :data:`GENERATOR_VERSION` when the generator
changes. The kinds, the hard family and why: docs/design/generated_objects.md.
"""

from __future__ import annotations

import colorsys
import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from functools import lru_cache
from typing import Any

import numpy as np

from grasp_env.errors import UserError
from grasp_env.objects.fit import PLACEMENT_HALF_SIDE, FitLimits, fit_problems, measure_fit
from grasp_env.objects.primitives import RGBA, Box, ConvexMesh, Cylinder, Primitive, Prism, Sphere, ring_mesh
from grasp_env.objects.spec import ObjectSpec, place_on_table
from grasp_env.seeds import GENERATED_CUSTOM_STREAM, GENERATED_SPLITS, GENERATOR_TAG
from grasp_env.sim.gripper import GRIPPER_MAX_OPENING
from grasp_env.validate import check_int, message

GENERATOR_VERSION = 1
DEFAULT_COUNTS: Mapping[str, int] = {"train": 200, "eval": 24, "hard": 24}
#: The clearing benchmark's held-out objects (no preset trains on the eval stream) and the disjoint training
#: family beside it, five times larger: docs/guides/clutter.md.
CLUTTER_EVAL_FAMILY = "generated:eval:40"
CLUTTER_TRAIN_FAMILY = "generated:train:200"
#: What every generated object must fit: a grasp of at most 70 mm (the catalogue's design rule), entirely in
#: view at the corner of the placement area, 15 mm to 0.3 m tall, at most 1 kg.
GENERATED_LIMITS = FitLimits(
    opening=GRIPPER_MAX_OPENING - 0.015,
    placement_offset=PLACEMENT_HALF_SIDE * math.sqrt(2.0),
    min_height=0.015,
    max_mass=1.0,
)
STABILITY_MARGIN = 0.006  # m: the centre of mass lies this far inside the support polygon, at least
MAX_ATTEMPTS = 1000
DENSITY_RANGE = (400.0, 1200.0)  # kg/m^3 of the light material (wood, plastics)
LIGHT_RANGE = (400.0, 700.0)  # kg/m^3 of a dense-ended compound's other parts (light woods)
DENSE_RANGE = (400.0, 11300.0)  # kg/m^3 a part made dense may take (up to lead)
BALLAST_MAX_DENSITY = 19300.0  # kg/m^3, tungsten
FRICTION_RANGE = (0.5, 0.8)
PREFIX = "gen_"
_NAME = re.compile(r"^gen_(train|eval|hard|s(\d+))(?:_m(\d\d))?_(\d{3,})$")
FAMILY_FORMS = (
    "generated",
    "generated:train[:<count>]",
    "generated:eval[:<count>]",
    "generated:hard[:<count>]",
    "generated:<seed>:<count>",
    "{'generated': <split or seed>, 'count': <n>, 'mass_offset': <f>}",
)


# ----------------------------------------------------------------------------------------------------
# Families and names


@dataclass(frozen=True)
class Profile:
    """What a family's objects are drawn from: the kinds (object ``i`` is ``kinds[i % len(kinds)]``), the
    length along x (m), the height of a compound's parts on the table (m), the mass offset range (the centre of
    mass's distance from the footprint's centre along x, a fraction of the half-length) and the least mass
    (kg). ``dense_end``: a compound's last part is a head, short (12 to 25 % of the length), 45 to 65 mm wide,
    up to 1.6 times the parts' height, and the dense one; its other parts (``part_width`` wide) are light and
    carry nothing on top (a hammer's head and handle); otherwise any part may be made dense."""

    kinds: tuple[str, ...] = ("compound", "mesh")
    length: tuple[float, float] = (0.06, 0.14)
    part_width: tuple[float, float] = (0.02, 0.065)
    part_height: tuple[float, float] = (0.015, 0.07)
    mass_offset: tuple[float, float] = (0.0, 0.3)
    min_mass: float = 0.0
    dense_end: bool = False

    def __post_init__(self) -> None:
        if not self.kinds or not set(self.kinds) <= {"compound", "mesh"}:
            raise ValueError(f"kinds must be 'compound' and/or 'mesh', got {self.kinds!r}")
        low, high = self.mass_offset
        if not 0.0 <= low <= high < 1.0:
            raise ValueError(
                f"mass_offset must be a range (low, high) with 0 <= low <= high < 1, got {self.mass_offset!r}"
            )


#: The profiles of the named splits; custom seeds use DEFAULT_PROFILE.
DEFAULT_PROFILE = Profile()
HARD_PROFILE = Profile(
    kinds=("compound",),
    length=(0.13, 0.18),
    part_width=(0.02, 0.035),
    part_height=(0.012, 0.022),
    mass_offset=(0.7, 0.85),
    min_mass=0.5,
    dense_end=True,
)
PROFILES: Mapping[str, Profile] = {"train": DEFAULT_PROFILE, "eval": DEFAULT_PROFILE, "hard": HARD_PROFILE}


@dataclass(frozen=True)
class GeneratedFamily:
    """A family of generated objects: its seed stream (a split name or a seed >= 0), how many objects, and a
    fixed mass offset (None: the stream's range)."""

    stream: str | int
    count: int
    mass_offset: float | None = None

    def __post_init__(self) -> None:
        if isinstance(self.stream, str):
            if self.stream not in GENERATED_SPLITS:
                raise UserError(
                    message(
                        "a generated family's stream", f"one of {list(GENERATED_SPLITS)} or a seed >= 0", self.stream
                    )
                )
        else:
            object.__setattr__(self, "stream", check_int("a generated family's seed", self.stream, 0, error=UserError))
        object.__setattr__(self, "count", check_int("a generated family's count", self.count, 1, error=UserError))
        if self.mass_offset is not None:
            percent = round(float(self.mass_offset) * 100.0)
            if not (0 <= percent <= 90 and math.isclose(percent / 100.0, float(self.mass_offset), abs_tol=1e-9)):
                raise UserError(f"mass_offset must be a multiple of 0.01 in [0, 0.9], got {self.mass_offset!r}")
            object.__setattr__(self, "mass_offset", percent / 100.0)

    @property
    def label(self) -> str:
        """The middle of the family's names: ``eval``, ``s42``, ``s42_m60``."""
        stream = self.stream if isinstance(self.stream, str) else f"s{self.stream}"
        return stream if self.mass_offset is None else f"{stream}_m{round(self.mass_offset * 100):02d}"

    def names(self) -> tuple[str, ...]:
        return tuple(f"{PREFIX}{self.label}_{i:03d}" for i in range(self.count))

    def objects(self) -> list[ObjectSpec]:
        return [generated_object(name) for name in self.names()]


def parse_family(entry: Any) -> GeneratedFamily | None:
    """The family an ``objects=`` entry names (a ``"generated..."`` string or a ``{"generated": ...}`` dict),
    or None if it names none. A malformed family raises UserError listing the forms."""
    if isinstance(entry, Mapping) and "generated" in entry:
        unknown = sorted(set(entry) - {"generated", "count", "mass_offset"})
        if unknown:
            raise UserError(f"a generated family dict takes 'generated', 'count' and 'mass_offset', got {unknown}")
        stream = entry["generated"]
        count = entry.get("count", DEFAULT_COUNTS.get(stream) if isinstance(stream, str) else None)
        if count is None:
            raise UserError(f"a generated family with seed {stream!r} needs a 'count'")
        return GeneratedFamily(stream, count, entry.get("mass_offset"))
    if not isinstance(entry, str) or not (entry == "generated" or entry.startswith("generated:")):
        return None
    parts = entry.split(":")[1:] or ["eval"]
    try:
        if parts[0] in GENERATED_SPLITS and len(parts) <= 2:
            return GeneratedFamily(parts[0], int(parts[1]) if len(parts) == 2 else DEFAULT_COUNTS[parts[0]])
        if len(parts) == 2 and parts[0].isdigit():
            return GeneratedFamily(int(parts[0]), int(parts[1]))
    except ValueError as error:
        raise UserError(f"{entry!r}: {error}") from None
    raise UserError(f"{entry!r} is no generated family; the forms are {', '.join(FAMILY_FORMS)}")


def is_generated_name(name: Any) -> bool:
    """Whether ``name`` is the name of one generated object (``gen_eval_007``)."""
    return isinstance(name, str) and _NAME.match(name) is not None


@lru_cache(maxsize=4096)
def generated_object(name: str) -> ObjectSpec:
    """The generated object called ``name`` (made once per process, then shared)."""
    match = _NAME.match(name) if isinstance(name, str) else None
    if match is None:
        raise UserError(
            f"{name!r} is no generated object's name (gen_<split or s<seed>>[_m<percent>]_<index>, e.g. gen_eval_007)"
        )
    split, _, percent, index = match.groups()
    profile = PROFILES.get(split, DEFAULT_PROFILE)
    if percent is not None:
        profile = replace(profile, mass_offset=(int(percent) / 100.0,) * 2)
    sequence = np.random.SeedSequence(list(geometry_seed(name)))
    kind = profile.kinds[int(index) % len(profile.kinds)]
    return generate_object(name, np.random.default_rng(sequence), kind, profile)


def geometry_seed(name: str) -> tuple[int, ...]:
    """The entropy of the ``SeedSequence`` the generated object ``name`` is drawn from:
    ``(GENERATOR_TAG, GENERATOR_VERSION, *stream, mass offset entry, index)``; two names with different seeds are
    drawn from independent streams. UserError for a name that is no generated object's."""
    match = _NAME.match(name) if isinstance(name, str) else None
    if match is None:
        raise UserError(
            f"{name!r} is no generated object's name (gen_<split or s<seed>>[_m<percent>]_<index>, e.g. gen_eval_007)"
        )
    split, seed, percent, index = match.groups()
    stream: tuple[int, ...] = (GENERATED_SPLITS[split],) if seed is None else (GENERATED_CUSTOM_STREAM, int(seed))
    return (GENERATOR_TAG, GENERATOR_VERSION, *stream, 0 if percent is None else 1 + int(percent), int(index))


# ----------------------------------------------------------------------------------------------------
# The generator


def generate_object(
    name: str, rng: np.random.Generator, kind: str = "compound", profile: Profile = DEFAULT_PROFILE
) -> ObjectSpec:
    """One random object of ``kind`` (``"compound"`` or ``"mesh"``) drawn from ``rng`` as ``profile`` says
    (its mass offset drawn uniformly from the profile's range); redrawn until it fits :data:`GENERATED_LIMITS`,
    rests stably and weighs at least the profile's least mass. RuntimeError if :data:`MAX_ATTEMPTS` draws all
    fail."""
    if kind not in ("compound", "mesh"):
        raise ValueError(f"kind must be 'compound' or 'mesh', got {kind!r}")
    low, high = profile.mass_offset
    draw = _compound if kind == "compound" else _mesh
    for _ in range(MAX_ATTEMPTS):
        target = float(rng.uniform(low, high)) if high > low else low
        made = draw(rng, target, profile)
        if made is None:
            continue
        parts, ballast, description = made
        placed, _ = place_on_table(parts)
        shift = np.asarray(placed[0].position) - np.asarray(parts[0].position)
        ballast = tuple(replace(b, position=tuple(np.asarray(b.position) + shift)) for b in ballast)
        spec = ObjectSpec(
            name=name,
            category="generated",
            primitives=placed,
            ballast=ballast,
            lateral_friction=float(rng.uniform(*FRICTION_RANGE)),
            description=description,
        )
        if (
            spec.mass < profile.min_mass
            or support_margin(spec) < STABILITY_MARGIN
            or fit_problems(measure_fit(spec), GENERATED_LIMITS)
        ):
            continue
        return replace(spec, description=f"{description}; mass offset {mass_offset_of(spec):.2f}")
    raise RuntimeError(f"{name}: no {kind} fit the limits in {MAX_ATTEMPTS} draws ({profile})")


def mass_offset_of(spec: ObjectSpec) -> float:
    """How far along x the centre of mass lies from the footprint's centre (the object-frame origin), as a
    fraction of the footprint's half-length along x."""
    lo, hi = spec.aabb
    return float(abs(spec.mass_properties.com[0]) / (0.5 * (hi[0] - lo[0])))


def support_margin(spec: ObjectSpec) -> float:
    """How far (m) the centre of mass lies inside the polygon of the points resting on the table (negative:
    outside; 0 for a single point or a line)."""
    points = spec.vertices[spec.vertices[:, 2] <= 1e-6][:, :2]
    hull = _convex_hull_2d(points)
    if len(hull) < 3:
        return 0.0
    com = spec.mass_properties.com[:2]
    edges = np.roll(hull, -1, axis=0) - hull
    # counter-clockwise hull: the inside is to the left of every edge
    distances = (edges[:, 0] * (com[1] - hull[:, 1]) - edges[:, 1] * (com[0] - hull[:, 0])) / np.linalg.norm(
        edges, axis=1
    )
    return float(distances.min())


def _convex_hull_2d(points: np.ndarray) -> np.ndarray:
    """The convex hull of 2-D points, counter-clockwise (Andrew's monotone chain)."""
    pts = sorted(set(map(tuple, np.round(np.asarray(points, dtype=float), 12).tolist())))
    if len(pts) < 3:
        return np.asarray(pts).reshape(-1, 2)

    def half(sequence: list) -> list:
        out: list = []
        for p in sequence:
            while (
                len(out) >= 2
                and ((out[-1][0] - out[-2][0]) * (p[1] - out[-2][1]) - (out[-1][1] - out[-2][1]) * (p[0] - out[-2][0]))
                <= 0.0
            ):
                out.pop()
            out.append(p)
        return out

    lower, upper = half(pts), half(pts[::-1])
    return np.asarray(lower[:-1] + upper[:-1])


def _colour(rng: np.random.Generator, hue: float | None = None) -> RGBA:
    """A saturated colour (unlike the pale wooden table), around ``hue`` if given."""
    h = float(rng.uniform(0.0, 1.0)) if hue is None else (hue + float(rng.uniform(-0.06, 0.06))) % 1.0
    r, g, b = colorsys.hsv_to_rgb(h, float(rng.uniform(0.6, 0.95)), float(rng.uniform(0.35, 0.9)))
    return (r, g, b, 1.0)


def _compound(
    rng: np.random.Generator, target: float, profile: Profile
) -> tuple[tuple[Primitive, ...], tuple[Primitive, ...], str] | None:
    """Parts along x, as long and tall as ``profile`` says, one of them dense enough that the mass offset is
    ``target`` (None if none can be)."""
    count = int(rng.integers(2, 5))
    total = float(rng.uniform(*profile.length))
    if profile.dense_end:
        end = float(rng.uniform(0.12, 0.25))
        fractions = np.append((1.0 - end) * rng.dirichlet(np.full(count - 1, 2.0)), end)
    else:
        fractions = rng.dirichlet(np.full(count, 2.0))
    lengths = np.maximum(0.018, fractions * total)
    hue = float(rng.uniform(0.0, 1.0))
    density = float(rng.uniform(*(LIGHT_RANGE if profile.dense_end else DENSITY_RANGE)))
    parts: list[Primitive] = []
    kinds: list[str] = []
    x, y_previous, w_previous = 0.0, 0.0, None
    for i, length in enumerate(lengths):
        kind = str(rng.choice(["box", "cylinder", "prism", "rod"], p=[0.4, 0.2, 0.3, 0.1]))
        if profile.dense_end and i == count - 1:  # the head: wider and taller than the handle
            width = float(rng.uniform(0.045, 0.065))
            height = float(rng.uniform(profile.part_height[1], 1.6 * profile.part_height[1]))
        else:
            width = float(rng.uniform(*profile.part_width))
            height = float(rng.uniform(*profile.part_height))
        if w_previous is None:
            y = 0.0
        else:  # the y ranges overlap by 12 mm at least, so the parts touch
            slack = max(0.0, 0.5 * (w_previous + width) - 0.012)
            y = y_previous + float(rng.uniform(-slack, slack))
        part = _table_part(rng, kind, float(length), width, height, y, density, _colour(rng, hue))
        lo, hi = part.aabb()
        part = replace(part, position=(part.position[0] + x - lo[0], part.position[1], part.position[2]))
        parts.append(part)
        kinds.append(kind)
        x, y_previous, w_previous = x + hi[0] - lo[0], y, hi[1] - lo[1]
    hosts = [i for i, k in enumerate(kinds) if k in ("box", "prism", "cylinder")]
    if hosts and not profile.dense_end and rng.random() < 0.5:
        top = _top_part(rng, parts[int(rng.choice(hosts))], density, _colour(rng, hue))
        parts.append(top)
        kinds.append(f"{type(top).__name__.lower()} on top")
    dense = _with_dense_part(rng, parts, target, [count - 1] if profile.dense_end else range(len(parts)))
    if dense is None:
        return None
    return tuple(dense), (), f"generated compound: {', '.join(kinds)}"


def _table_part(
    rng: np.random.Generator,
    kind: str,
    length: float,
    width: float,
    height: float,
    y: float,
    density: float,
    rgba: RGBA,
) -> Primitive:
    """A part standing on the table, ``length`` along x and ``width`` along y, centred at (0, y)."""
    if kind == "box":
        return Box(size=(length, width, height), position=(0.0, y, height / 2), density=density, rgba=rgba)
    if kind == "cylinder":
        return Cylinder(radius=width / 2, height=height, position=(0.0, y, height / 2), density=density, rgba=rgba)
    if kind == "rod":  # lying along x
        radius = 0.5 * min(width, height)
        return Cylinder(
            radius=radius,
            height=length,
            position=(0.0, y, radius),
            rpy=(0.0, math.pi / 2, 0.0),
            density=density,
            rgba=rgba,
        )
    # a prism: square ends (the neighbours meet flat faces), a bulge on either long side
    a, b = (float(v) for v in rng.uniform(0.3, 0.45, 2) * width)
    outline = [(-length / 2, -a), (length / 2, -b), (length / 2, b), (-length / 2, a)]
    if rng.random() < 0.5:
        outline.insert(1, (float(rng.uniform(-0.3, 0.3)) * length, -width / 2))
    if rng.random() < 0.5:
        outline.insert(len(outline) - 1, (float(rng.uniform(-0.3, 0.3)) * length, width / 2))
    return Prism(vertices=tuple(outline), height=height, position=(0.0, y, height / 2), density=density, rgba=rgba)


def _top_part(rng: np.random.Generator, host: Primitive, density: float, rgba: RGBA) -> Primitive:
    """A box, cylinder or ball standing on the middle of ``host``'s flat top, inside its outline."""
    if isinstance(host, Box):
        half = 0.5 * np.asarray(host.size[:2])
    elif isinstance(host, Prism):  # the rectangle between its square ends
        verts = np.asarray(host.vertices)
        half = np.array([verts[:, 0].max(), np.abs(verts[:, 1]).min()])
    else:
        assert isinstance(host, Cylinder), "the hosts are boxes, prisms and cylinders"
        half = np.full(2, host.radius / math.sqrt(2.0))
    top = host.aabb()[1][2]
    cx, cy = host.position[0], host.position[1]
    half = 0.7 * half
    kind = rng.choice(["box", "cylinder", "sphere"])
    if kind == "box":
        size = rng.uniform(0.4, 1.0, 2) * 2 * half
        height = float(rng.uniform(0.01, 0.04))
        return Box(
            size=(float(size[0]), float(size[1]), height),
            position=(cx, cy, top + height / 2),
            density=density,
            rgba=rgba,
        )
    radius = float(rng.uniform(0.4, 1.0) * half.min())
    if kind == "cylinder":
        height = float(rng.uniform(0.01, 0.04))
        return Cylinder(radius=radius, height=height, position=(cx, cy, top + height / 2), density=density, rgba=rgba)
    return Sphere(radius=radius, position=(cx, cy, top + radius), density=density, rgba=rgba)


def _with_dense_part(
    rng: np.random.Generator, parts: list[Primitive], target: float, candidates: Sequence[int]
) -> list[Primitive] | None:
    """``parts`` with one of the ``candidates`` (tried in random order) given the density that puts the centre
    of mass ``target`` of the half-length from the footprint's centre, towards that part; None if none can."""
    lo = min(p.aabb()[0][0] for p in parts)
    hi = max(p.aabb()[1][0] for p in parts)
    centre, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
    props = [p.mass_properties() for p in parts]
    for k in rng.permutation(np.asarray(candidates)):
        x_k = props[k].com[0]
        side = 1.0 if x_k >= centre else -1.0
        goal = centre + side * target * half
        others = [q for i, q in enumerate(props) if i != k]
        mass = sum(q.mass for q in others)
        x_others = sum(q.mass * q.com[0] for q in others) / mass
        if abs(x_k - goal) < 1e-9:
            continue
        dense = mass * (goal - x_others) / (parts[k].volume * (x_k - goal))
        if DENSE_RANGE[0] <= dense <= DENSE_RANGE[1]:
            out = list(parts)
            out[k] = replace(parts[k], density=float(dense))
            return out
    return None


def superquadric_mesh(
    half_sizes: tuple[float, float, float],
    exponents: tuple[float, float],
    cut: float,
    segments: int = 24,
    rings: int = 10,
) -> tuple[np.ndarray, np.ndarray]:
    """A superquadric ``|x/a|^(2/e) ...`` with half sizes (a, b, c) and exponents (vertical, horizontal) in
    (0, 1] (convex: boxy to round), cut flat at ``z = -cut * c`` (``cut`` in [0, 1)): vertices and outward
    triangles of a closed convex mesh (base ring, ``rings`` latitudes, a pole)."""
    a, b, c = half_sizes
    vertical, horizontal = exponents

    def power(value: np.ndarray, e: float) -> np.ndarray:
        return np.sign(value) * np.abs(value) ** e

    bottom = -math.asin(cut ** (1.0 / vertical)) if cut > 0 else 0.0
    latitudes = np.linspace(bottom, math.pi / 2, rings + 1)[:-1]
    longitudes = np.linspace(0.0, 2 * math.pi, segments, endpoint=False)
    radius = power(np.cos(latitudes), vertical)[:, None]
    ring_points = np.stack(
        [
            a * radius * power(np.cos(longitudes), horizontal)[None],
            b * radius * power(np.sin(longitudes), horizontal)[None],
            np.broadcast_to(c * power(np.sin(latitudes), vertical)[:, None], (rings, segments)),
        ],
        axis=-1,
    )
    return ring_mesh(ring_points, None, (0.0, 0.0, c))


def _mesh(
    rng: np.random.Generator, target: float, profile: Profile
) -> tuple[tuple[Primitive, ...], tuple[Primitive, ...], str] | None:
    """A cut superquadric as long as ``profile`` says with a ballast sphere inside putting the mass offset at
    ``target`` (None if it cannot)."""
    a = 0.5 * float(rng.uniform(*profile.length))
    b, c = float(rng.uniform(0.012, min(0.033, a))), float(rng.uniform(0.012, 0.045))
    vertical, horizontal = (float(v) for v in rng.uniform(0.3, 1.0, 2))
    cut = float(rng.uniform(0.0, 0.6))
    vertices, triangles = superquadric_mesh((a, b, c), (vertical, horizontal), cut)
    try:
        shell = ConvexMesh(
            vertices=tuple(map(tuple, vertices)),
            triangles=tuple(map(tuple, triangles)),
            density=float(rng.uniform(*DENSITY_RANGE)),
            rgba=_colour(rng),
        )
    except ValueError:  # a draw whose polygons are not convex enough
        return None
    description = (
        f"generated superquadric: half sizes {a * 1000:.0f} x {b * 1000:.0f} x {c * 1000:.0f} mm, "
        f"exponents {vertical:.2f}/{horizontal:.2f}, cut at {cut:.2f}"
    )
    if target <= 0.0:
        return (shell,), (), description
    ballast = _ballast(shell, 1.0 if rng.random() < 0.5 else -1.0, target)
    if ballast is None:
        return None
    return (shell,), (ballast,), description + f", ballast {ballast.total_mass * 1000:.0f} g"


def _ballast(shell: ConvexMesh, side: float, target: float) -> Sphere | None:
    """The sphere inside ``shell`` on its long axis, as far towards ``side`` as it fits, that puts the mass
    offset at ``target``; None if that takes more than tungsten's density."""
    vertices, triangles = shell.local_mesh()
    normals = np.cross(
        vertices[triangles[:, 1]] - vertices[triangles[:, 0]], vertices[triangles[:, 2]] - vertices[triangles[:, 0]]
    )
    normals /= np.linalg.norm(normals, axis=1)[:, None]
    offsets = np.einsum("ij,ij->i", normals, vertices[triangles[:, 0]])
    lo, hi = shell.aabb()
    z = 0.5 * (lo[2] + hi[2])
    radius = 0.8 * min(0.5 * (hi[1] - lo[1]), 0.5 * (hi[2] - lo[2]))
    for x in np.arange(hi[0] if side > 0 else -lo[0], 0.0, -0.001) * side:
        centre = np.array([x, 0.0, z])
        if np.all(normals @ centre + radius <= offsets):  # the whole sphere behind every face
            break
    else:
        return None
    props = shell.mass_properties()
    goal = 0.5 * (lo[0] + hi[0]) + side * target * 0.5 * (hi[0] - lo[0])
    if side * (x - goal) <= 0.0:
        return None
    mass = props.mass * (goal - props.com[0]) / (x - goal)
    sphere = Sphere(
        radius=radius, position=(float(x), 0.0, float(z)), mass=float(max(mass, 1e-9)), rgba=(0.2, 0.2, 0.2, 1.0)
    )
    return sphere if 0.0 < mass <= BALLAST_MAX_DENSITY * sphere.volume else None
