"""Domain randomization: what may vary between resets (a typed config) and what one reset drew (plain values).

:class:`RandomizationConfig` is the config (YAML-loadable with :func:`grasp_env.config.load_config`); every
randomizer is off by default, so ``RandomizationConfig()`` is the nominal env. :func:`draw_randomization` turns a
config and a draw seed into a :class:`Randomization`: the values one scene uses, JSON-able (``to_dict`` /
``from_dict``) so that a scene replays with exactly the same physics, camera, light and depth noise. Each
randomizer draws from a generator of its own (``[seed, index]``), so turning one on leaves the others' values
unchanged. Numpy only; :mod:`grasp_env.sim.randomized_world` applies a draw to a simulation and to images.
"""

from __future__ import annotations

import dataclasses
import json
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from grasp_env.config import build, load_config

__all__ = [
    "DEFAULT_RANDOMIZATION",
    "AppearanceRandomization",
    "CameraJitter",
    "DepthNoise",
    "ObjectDraw",
    "ObjectRandomization",
    "Randomization",
    "RandomizationConfig",
    "SurfaceRandomization",
    "draw_randomization",
    "randomization_argument",
    "resolve_randomization",
]

Interval = tuple[float, float]


def _check_interval(name: str, value: Interval | None, low: float, high: float = float("inf")) -> None:
    if value is None:
        return
    if len(value) != 2 or not low <= value[0] <= value[1] <= high:
        raise ValueError(f"{name} must be [low, high] with {low} <= low <= high <= {high}, got {list(value)}")


def _check_bound(name: str, value: float | None, high: float) -> None:
    if value is not None and not 0.0 <= value <= high:
        raise ValueError(f"{name} must lie in [0, {high}], got {value}")


@dataclass(frozen=True)
class ObjectRandomization:
    """Per object of a scene. Scales multiply the object's own value; None leaves it nominal.

    :param mass_scale: [low, high] factor on the mass (the inertia is scaled alike).
    :param com_offset: the largest shift (m) of the centre of mass along each axis of the object's frame,
        drawn uniformly in [-com_offset, com_offset] (built-in and mesh objects; URDF objects are refused).
    :param lateral_friction_scale: [low, high] factor on the lateral friction.
    :param spinning_friction_scale: [low, high] factor on the spinning friction.
    :param rolling_friction_scale: [low, high] factor on the rolling friction.
    :param colour: draw each object's colour uniformly in RGB (all of its shapes take it).
    """

    mass_scale: Interval | None = None
    com_offset: float | None = None
    lateral_friction_scale: Interval | None = None
    spinning_friction_scale: Interval | None = None
    rolling_friction_scale: Interval | None = None
    colour: bool = False

    def __post_init__(self) -> None:
        _check_interval("objects.mass_scale", self.mass_scale, 0.01, 100.0)
        _check_bound("objects.com_offset", self.com_offset, 0.05)
        for name in ("lateral_friction_scale", "spinning_friction_scale", "rolling_friction_scale"):
            _check_interval(f"objects.{name}", getattr(self, name), 0.0, 100.0)


@dataclass(frozen=True)
class SurfaceRandomization:
    """The table and the gripper pads (absolute values; None leaves them nominal).

    :param pad_friction: [low, high] lateral friction coefficient of the finger pads (nominal 1.0).
    :param table_friction: [low, high] lateral friction coefficient of the table (nominal 0.6).
    :param table_height: [low, high] offset (m) of the table top from z = 0; the robot and the camera keep
        believing the nominal table (as a calibrated real robot does), so this tests that belief.
    :param table_colour: draw the table's colour uniformly in RGB.
    """

    pad_friction: Interval | None = None
    table_friction: Interval | None = None
    table_height: Interval | None = None
    table_colour: bool = False

    def __post_init__(self) -> None:
        _check_interval("surfaces.pad_friction", self.pad_friction, 0.0, 10.0)
        _check_interval("surfaces.table_friction", self.table_friction, 0.0, 10.0)
        _check_interval("surfaces.table_height", self.table_height, -0.05, 0.05)


@dataclass(frozen=True)
class CameraJitter:
    """Where the camera really is, against the calibrated pose the env deprojects with.

    :param position: the largest offset (m) along each world axis, drawn uniformly.
    :param tilt_deg: the largest rotation (degrees) about the camera's x and y axes, drawn uniformly.
    """

    position: float | None = None
    tilt_deg: float | None = None

    def __post_init__(self) -> None:
        _check_bound("camera.position", self.position, 0.05)
        _check_bound("camera.tilt_deg", self.tilt_deg, 10.0)


@dataclass(frozen=True)
class DepthNoise:
    """Noise models of a depth camera, applied in this order; a pixel that reads 0 has no depth (a hole).

    :param gaussian_std: [low, high] standard deviation (m) of additive Gaussian noise, drawn per scene.
    :param gamma_shape: shape k of a multiplicative Gamma(k, 1/k) factor per pixel (mean 1, std 1/sqrt(k)).
    :param edge_dropout: probability that a pixel at a depth edge (a jump over ``edge_threshold`` m to a
        neighbour) reads 0, as a structured-light camera loses the shadowed side of an edge.
    :param edge_threshold: the jump (m) that makes an edge.
    :param holes: [low, high] number of round holes (pixels that read 0) per image, drawn per scene.
    :param hole_radius: [low, high] radius of a hole as a fraction of the image's shorter side.
    """

    gaussian_std: Interval | None = None
    gamma_shape: float | None = None
    edge_dropout: float | None = None
    edge_threshold: float = 0.01
    holes: tuple[int, int] | None = None
    hole_radius: Interval = (0.01, 0.04)

    def __post_init__(self) -> None:
        _check_interval("depth.gaussian_std", self.gaussian_std, 0.0, 0.05)
        if self.gamma_shape is not None and not self.gamma_shape > 0:
            raise ValueError(f"depth.gamma_shape must be > 0, got {self.gamma_shape}")
        _check_bound("depth.edge_dropout", self.edge_dropout, 1.0)
        if not self.edge_threshold > 0:
            raise ValueError(f"depth.edge_threshold must be > 0 m, got {self.edge_threshold}")
        _check_interval("depth.holes", self.holes, 0, 100)
        _check_interval("depth.hole_radius", self.hole_radius, 0.0, 0.5)

    @property
    def active(self) -> bool:
        return any(v is not None for v in (self.gaussian_std, self.gamma_shape, self.edge_dropout, self.holes))


@dataclass(frozen=True)
class AppearanceRandomization:
    """The light of the TinyRenderer (object and table colours: :class:`ObjectRandomization`,
    :class:`SurfaceRandomization`).

    :param light_direction_deg: the largest angle (degrees) of the light direction from straight above.
    :param light_colour: [low, high] factor per RGB channel of the white light.
    """

    light_direction_deg: float | None = None
    light_colour: Interval | None = None

    def __post_init__(self) -> None:
        _check_bound("appearance.light_direction_deg", self.light_direction_deg, 89.0)
        _check_interval("appearance.light_colour", self.light_colour, 0.0, 2.0)


@dataclass(frozen=True)
class RandomizationConfig:
    """Every randomizer of the env, all off by default (docs/guides/sim-to-real.md)."""

    objects: ObjectRandomization = field(default_factory=ObjectRandomization)
    surfaces: SurfaceRandomization = field(default_factory=SurfaceRandomization)
    camera: CameraJitter = field(default_factory=CameraJitter)
    depth: DepthNoise = field(default_factory=DepthNoise)
    appearance: AppearanceRandomization = field(default_factory=AppearanceRandomization)

    @property
    def active(self) -> bool:
        """Whether any randomizer is on."""
        return self != RandomizationConfig()

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


#: ``randomization="default"``: moderate ranges of every randomizer (the documented set).
DEFAULT_RANDOMIZATION = RandomizationConfig(
    objects=ObjectRandomization(
        mass_scale=(0.5, 2.0),
        com_offset=None,  # a ball with an off-centre mass rocks past the settling cap (docs/guides/sim-to-real.md)
        lateral_friction_scale=(0.5, 1.5),
        spinning_friction_scale=(0.5, 2.0),
        rolling_friction_scale=(0.5, 2.0),
        colour=True,
    ),
    surfaces=SurfaceRandomization(
        pad_friction=(0.7, 1.3), table_friction=(0.4, 0.9), table_height=(-0.01, 0.01), table_colour=True
    ),
    camera=CameraJitter(position=0.005, tilt_deg=1.0),
    depth=DepthNoise(gaussian_std=(0.0, 0.002), gamma_shape=40000.0, edge_dropout=0.3, holes=(0, 3)),
    appearance=AppearanceRandomization(light_direction_deg=45.0, light_colour=(0.7, 1.3)),
)


def resolve_randomization(value: Any) -> RandomizationConfig | None:
    """The env's ``randomization`` argument as a config: None (nominal), ``"default"``
    (:data:`DEFAULT_RANDOMIZATION`), a path to a YAML file, a mapping, or a :class:`RandomizationConfig`.
    A config with every randomizer off is None.

    :raises TypeError: another type.
    :raises grasp_env.config.ConfigError: a file or mapping that does not fit.
    """
    if value is None:
        return None
    if isinstance(value, RandomizationConfig):
        config = value
    elif isinstance(value, str) and value == "default":
        config = DEFAULT_RANDOMIZATION
    elif isinstance(value, (str, os.PathLike)):
        if not os.path.isfile(value):
            raise ValueError(
                f"randomization must be None, 'default', a YAML file or a RandomizationConfig; no file {value!r}"
            )
        config = load_config(RandomizationConfig, value)
    elif isinstance(value, Mapping):
        config = build(RandomizationConfig, dict(value), "randomization")
    else:
        raise TypeError(
            f"randomization must be None, 'default', a YAML file path, a mapping or a RandomizationConfig, "
            f"got {type(value).__name__}: {value!r}"
        )
    return config if config.active else None


# ----------------------------------------------------------------------------------------------------
# What one scene drew


@dataclass(frozen=True)
class ObjectDraw:
    """One object's draw: factors on its mass and frictions, its centre-of-mass offset (m, object frame) and
    its colour (RGB in [0, 1], None: its own)."""

    mass_scale: float = 1.0
    com_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    lateral_friction_scale: float = 1.0
    spinning_friction_scale: float = 1.0
    rolling_friction_scale: float = 1.0
    colour: tuple[float, float, float] | None = None


@dataclass(frozen=True)
class Randomization:
    """What one scene drew (None: nominal). ``objects`` holds one entry per place of the scene.

    Camera: ``camera_offset`` (m, world) and ``camera_tilt`` (rad about the camera's x and y axes) of the true
    camera from the calibrated one. Depth: the noise models' parameters and ``noise_seed``, which seeds the
    per-pixel noise, so that a replay reproduces the image exactly.
    """

    objects: tuple[ObjectDraw, ...] = ()
    pad_friction: float | None = None
    table_friction: float | None = None
    table_height: float = 0.0
    table_colour: tuple[float, float, float] | None = None
    camera_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    camera_tilt: tuple[float, float] = (0.0, 0.0)
    light_direction: tuple[float, float, float] | None = None
    light_colour: tuple[float, float, float] | None = None
    depth_gaussian_std: float = 0.0
    depth_gamma_shape: float | None = None
    depth_edge_dropout: float = 0.0
    depth_edge_threshold: float = 0.01
    depth_holes: tuple[tuple[float, float, float], ...] = ()  # (u, v, radius) in pixels of the image
    noise_seed: int = 0

    def object(self, place: int) -> ObjectDraw:
        """The draw of the scene's object at ``place`` (nominal beyond the drawn ones)."""
        return self.objects[place] if place < len(self.objects) else ObjectDraw()

    def without(self, places: Sequence[int]) -> Randomization:
        """The draw of the scene with the objects at ``places`` taken away."""
        gone = set(places)
        return dataclasses.replace(self, objects=tuple(o for i, o in enumerate(self.objects) if i not in gone))

    def at_places(self, places: Sequence[int]) -> Randomization:
        """The draw of the scene made of the objects at ``places`` (in that order)."""
        return dataclasses.replace(self, objects=tuple(self.object(place) for place in places))

    def for_places(self, count: int) -> Randomization:
        """The draw of a scene of ``count`` objects (the first ``count`` object draws)."""
        return dataclasses.replace(self, objects=self.objects[:count])

    @property
    def has_depth_noise(self) -> bool:
        return bool(
            self.depth_gaussian_std > 0
            or self.depth_gamma_shape is not None
            or self.depth_edge_dropout > 0
            or self.depth_holes
        )

    def to_dict(self) -> dict[str, Any]:
        """A JSON-able dict (lists for tuples); :meth:`from_dict` inverts it exactly."""
        return json.loads(json.dumps(dataclasses.asdict(self)))

    @classmethod
    def from_dict(cls, values: Any) -> Randomization:
        """The draw of a scene dict's ``"randomization"`` entry; ValueError naming what does not fit."""
        if not isinstance(values, Mapping):
            raise ValueError(f"a scene's randomization must be a dict (info['randomization']), got {values!r}")
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = set(values) - names
        if unknown:
            raise ValueError(f"unknown keys {sorted(unknown)} in a scene's randomization; known: {sorted(names)}")
        try:
            raw = dict(values)
            raw["objects"] = tuple(_object_draw(entry) for entry in raw.get("objects", ()))
            raw["depth_holes"] = tuple(_floats(hole, 3) for hole in raw.get("depth_holes", ()))
            for name, size in (("camera_offset", 3), ("camera_tilt", 2)):
                if name in raw:
                    raw[name] = _floats(raw[name], size)
            for name in ("table_colour", "light_direction", "light_colour"):
                if raw.get(name) is not None:
                    raw[name] = _floats(raw[name], 3)
            return cls(**raw)
        except (TypeError, ValueError) as err:
            raise ValueError(f"a scene's randomization does not fit: {err}") from None

    @property
    def key(self) -> str:
        """A hashable identity (canonical JSON)."""
        return json.dumps(self.to_dict(), sort_keys=True)


def _floats(value: Any, size: int) -> tuple[float, ...]:
    array = np.asarray(value, dtype=np.float64)
    if array.shape != (size,) or not np.all(np.isfinite(array)):
        raise ValueError(f"expected {size} finite numbers, got {value!r}")
    return tuple(float(v) for v in array)


def _object_draw(entry: Any) -> ObjectDraw:
    if not isinstance(entry, Mapping):
        raise ValueError(f"an object's draw must be a dict, got {entry!r}")
    raw = dict(entry)
    if "com_offset" in raw:
        raw["com_offset"] = _floats(raw["com_offset"], 3)
    if raw.get("colour") is not None:
        raw["colour"] = _floats(raw["colour"], 3)
    return ObjectDraw(**raw)


#: The index of each randomizer's own generator ``[seed, index]`` (fixed: a new randomizer takes a new index).
_STREAMS = {"objects": 0, "surfaces": 1, "camera": 2, "depth": 3, "appearance": 4, "noise": 5}


def draw_randomization(
    config: RandomizationConfig, seed: int, places: int, image_size: tuple[int, int]
) -> Randomization:
    """The values one scene uses, a function of ``(config, seed, places, image_size)`` only.

    :param config: what varies.
    :param seed: the draw seed (an int >= 0).
    :param places: objects per scene.
    :param image_size: (height, width) of the observation (for the depth holes).
    """

    def rng(name: str) -> np.random.Generator:
        return np.random.default_rng([int(seed), _STREAMS[name]])

    objects_config = config.objects
    objects_rng = rng("objects")
    objects: list[ObjectDraw] = []
    for _ in range(places):
        # Every value of an object is drawn whether or not its randomizer is on (then discarded), so that
        # each object's values do not depend on which other randomizers are on.
        raw = objects_rng.uniform(size=9)
        objects.append(
            ObjectDraw(
                mass_scale=_scaled(raw[0], objects_config.mass_scale),
                com_offset=tuple(float(objects_config.com_offset * (2 * r - 1)) for r in raw[1:4])  # type: ignore[arg-type]
                if objects_config.com_offset
                else (0.0, 0.0, 0.0),
                lateral_friction_scale=_scaled(raw[4], objects_config.lateral_friction_scale),
                spinning_friction_scale=_scaled(raw[5], objects_config.spinning_friction_scale),
                rolling_friction_scale=_scaled(raw[6], objects_config.rolling_friction_scale),
                colour=_colour(np.random.default_rng([int(seed), _STREAMS["objects"], 1, len(objects)]))
                if objects_config.colour
                else None,
            )
        )
    surfaces = config.surfaces
    surfaces_raw = rng("surfaces").uniform(size=6)
    camera = config.camera
    camera_raw = rng("camera").uniform(-1.0, 1.0, size=5)
    appearance = config.appearance
    appearance_raw = rng("appearance").uniform(size=5)
    depth = config.depth
    depth_rng = rng("depth")
    std_raw = depth_rng.uniform()
    height, width = image_size
    holes: list[tuple[float, float, float]] = []
    if depth.holes is not None:
        count = int(depth_rng.integers(depth.holes[0], depth.holes[1] + 1))
        side = min(height, width)
        for u, v, r in depth_rng.uniform(size=(count, 3)):
            radius = side * (depth.hole_radius[0] + r * (depth.hole_radius[1] - depth.hole_radius[0]))
            holes.append((float(u * width), float(v * height), float(radius)))
    light_direction = None
    if appearance.light_direction_deg is not None:
        tilt = np.deg2rad(appearance.light_direction_deg) * appearance_raw[0]
        azimuth = 2 * np.pi * appearance_raw[1]
        light_direction = (
            float(np.sin(tilt) * np.cos(azimuth)),
            float(np.sin(tilt) * np.sin(azimuth)),
            float(np.cos(tilt)),
        )
    return Randomization(
        objects=tuple(objects),
        pad_friction=_scaled(surfaces_raw[0], surfaces.pad_friction, None),
        table_friction=_scaled(surfaces_raw[1], surfaces.table_friction, None),
        table_height=_scaled(surfaces_raw[2], surfaces.table_height, 0.0),
        table_colour=_colour(np.random.default_rng([int(seed), _STREAMS["surfaces"], 1]))
        if surfaces.table_colour
        else None,
        camera_offset=tuple(float(camera.position * r) for r in camera_raw[:3])  # type: ignore[arg-type]
        if camera.position
        else (0.0, 0.0, 0.0),
        camera_tilt=tuple(float(np.deg2rad(camera.tilt_deg) * r) for r in camera_raw[3:])  # type: ignore[arg-type]
        if camera.tilt_deg
        else (0.0, 0.0),
        light_direction=light_direction,
        light_colour=tuple(_scaled(r, appearance.light_colour) for r in appearance_raw[2:])
        if appearance.light_colour is not None
        else None,
        depth_gaussian_std=_scaled(std_raw, depth.gaussian_std, 0.0),
        depth_gamma_shape=depth.gamma_shape,
        depth_edge_dropout=float(depth.edge_dropout or 0.0),
        depth_edge_threshold=float(depth.edge_threshold),
        depth_holes=tuple(holes),
        noise_seed=int(rng("noise").integers(2**63)),
    )


def _scaled(raw: float, interval: Interval | None, nominal: float | None = 1.0) -> Any:
    """``raw`` in [0, 1) mapped onto ``interval`` (``nominal`` when the interval is None)."""
    if interval is None:
        return nominal
    return float(interval[0] + raw * (interval[1] - interval[0]))


def _colour(rng: np.random.Generator) -> tuple[float, float, float]:
    r, g, b = (float(v) for v in rng.uniform(0.05, 0.95, size=3))
    return (r, g, b)


def randomization_argument(value: str | None) -> str | dict[str, Any] | None:
    """A script's ``--randomization FILE|default`` as the env argument a run records: None, ``"default"``, or the
    file's config as a mapping (so the run does not depend on the file staying where it was).

    :raises ValueError: a file that does not exist.
    :raises grasp_env.config.ConfigError: a file that does not fit.
    """
    if value is None or value == "default":
        return value
    config = resolve_randomization(value)
    return None if config is None else config.to_dict()
