"""Scene descriptions: what lies on the table (its layout, objects and their poses) as data and as JSON dicts.

A scene dict (``info["scene"]``) is ``{"object", "position", "orientation"}`` for one object, ``{"layout",
"objects": [...]}`` for several, with an optional ``"randomization"`` entry. Numpy only. Rationale:
docs/design/scenes.md.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from grasp_env.conventions import SCENE_LAYOUTS
from grasp_env.objects.primitives import finite_vector
from grasp_env.sim.randomization import Randomization

SCENE_KEYS = ("object", "position", "orientation")
#: The optional entry of a scene dict that holds a randomized env's draw for the scene.
RANDOMIZATION_KEY = "randomization"
CLUTTER_SCENE_KEYS = ("layout", "objects")


@dataclass(frozen=True)
class PlacedObject:
    """One object of a scene: its stable key and the pose of its body's base (centre-of-mass frame)."""

    key: str
    position: tuple[float, ...]
    orientation: tuple[float, ...]

    def to_dict(self) -> dict[str, Any]:
        return {"object": self.key, "position": list(self.position), "orientation": list(self.orientation)}


@dataclass(frozen=True)
class Scene:
    """What lies on the table: the layout it was made with and its objects, in order, and what a randomized
    env drew for it (None: nominal; :mod:`grasp_env.sim.randomization`)."""

    layout: str
    objects: tuple[PlacedObject, ...]
    randomization: Randomization | None = None

    @property
    def keys(self) -> list[str]:
        return [placed.key for placed in self.objects]

    @property
    def key(self) -> tuple:
        """A hashable identity of the scene (its objects and their exact poses, and its draw if any)."""
        poses = tuple((o.key, *o.position, *o.orientation) for o in self.objects)
        return poses if self.randomization is None else (*poses, self.randomization.key)

    def to_dict(self) -> dict[str, Any]:
        """The JSON-able scene dict (a single-object dict for the single layout; docs/design/scenes.md)."""
        if self.layout == "single" and len(self.objects) == 1:
            values = self.objects[0].to_dict()
        else:
            values = {"layout": self.layout, "objects": [placed.to_dict() for placed in self.objects]}
        if self.randomization is not None:
            values[RANDOMIZATION_KEY] = self.randomization.to_dict()
        return values

    def without(self, indices: Sequence[int]) -> Scene:
        """The scene with the objects at ``indices`` taken away."""
        gone = set(indices)
        draw = self.randomization.without(indices) if self.randomization is not None else None
        return Scene(self.layout, tuple(o for i, o in enumerate(self.objects) if i not in gone), draw)

    @classmethod
    def from_dict(cls, value: Any, known: Sequence[str]) -> Scene:
        """A scene dict checked (keys, objects among ``known``, finite poses, unit quaternions); its poses are
        checked against the table once placed (:meth:`SceneWorld.check_rests`). An optional ``"randomization"``
        entry is the scene's draw (:meth:`grasp_env.sim.randomization.Randomization.from_dict`)."""
        if isinstance(value, Mapping) and RANDOMIZATION_KEY in value:
            scene = cls.from_dict({k: v for k, v in value.items() if k != RANDOMIZATION_KEY}, known)
            return Scene(scene.layout, scene.objects, Randomization.from_dict(value[RANDOMIZATION_KEY]))
        if isinstance(value, Mapping) and set(value) == set(SCENE_KEYS):
            return cls("single", (_placed(value, known, "scene"),))
        if not isinstance(value, Mapping) or set(value) != set(CLUTTER_SCENE_KEYS):
            raise ValueError(
                f"a scene must be a dict with keys {list(SCENE_KEYS)} (one object) or "
                f"{list(CLUTTER_SCENE_KEYS)} (several; reset()'s info['scene']), got {value!r}"
            )
        layout = value["layout"]
        if layout not in SCENE_LAYOUTS[1:]:
            raise ValueError(
                f"scene layout must be one of {list(SCENE_LAYOUTS[1:])} in a scene of several objects, got {layout!r}"
            )
        objects = value["objects"]
        if not isinstance(objects, (list, tuple)) or not objects:
            raise ValueError(
                f"scene objects must be a non-empty list of {{'object', 'position', 'orientation'}} "
                f"dicts, got {objects!r}"
            )
        placed = []
        for i, entry in enumerate(objects):
            if not isinstance(entry, Mapping) or set(entry) != set(SCENE_KEYS):
                raise ValueError(f"scene object {i} must be a dict with keys {list(SCENE_KEYS)}, got {entry!r}")
            placed.append(_placed(entry, known, f"scene object {i}"))
        return cls(layout, tuple(placed))


def _placed(entry: Mapping[str, Any], known: Sequence[str], what: str) -> PlacedObject:
    key = entry["object"]
    if not isinstance(key, str) or key not in known:
        label = "scene object" if what == "scene" else what
        raise ValueError(f"{label} {key!r} is not among this env's objects {list(known)}")
    position = finite_vector(entry["position"], 3, f"{what} position")
    orientation = finite_vector(entry["orientation"], 4, f"{what} orientation (a quaternion x, y, z, w)")
    norm = float(np.linalg.norm(orientation))
    if abs(norm - 1.0) > 1e-6:
        raise ValueError(
            f"{what} orientation must be a unit quaternion (x, y, z, w), got {list(orientation)} of norm {norm:.6g}"
        )
    return PlacedObject(key, tuple(position), tuple(orientation))


def scene_objects(scene: Mapping[str, Any]) -> list[Mapping[str, Any]]:
    """The per-object dicts (``object``, ``position``, ``orientation``) of a scene dict of either form."""
    return list(scene["objects"]) if "objects" in scene else [scene]
