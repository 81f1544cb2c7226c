"""Scenes: the objects on the table when a grasp starts. Layouts, sampling, settling to rest, replay.

Layouts (:data:`grasp_env.conventions.SCENE_LAYOUTS`): ``single``, ``pile``, ``packed``. A sampled scene is a
function of the generator, at rest (it stays put when replayed) and, with several objects, entirely in view; a
drop that is not is drawn again, up to ``SETTLE_MAX_DROPS`` (``CLUTTER_MAX_DROPS``), then RuntimeError. A scene
dict (:mod:`grasp_env.envs.scene_dicts`) replays bit-identically. Bodies are made once per env (with
``PILES_ON_COPIES``, piles are made on maximal-coordinate copies in a world of their own, then checked on them).
Rationale: docs/design/scenes.md.
"""

from __future__ import annotations

from collections import Counter, OrderedDict
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from grasp_env.envs.scene_dicts import CLUTTER_SCENE_KEYS as CLUTTER_SCENE_KEYS  # re-exported
from grasp_env.envs.scene_dicts import RANDOMIZATION_KEY as RANDOMIZATION_KEY
from grasp_env.envs.scene_dicts import SCENE_KEYS as SCENE_KEYS
from grasp_env.envs.scene_dicts import PlacedObject as PlacedObject
from grasp_env.envs.scene_dicts import Scene as Scene
from grasp_env.envs.scene_dicts import scene_objects as scene_objects
from grasp_env.objects import create_object_body, get_object_pose, reset_object_pose, world_vertices
from grasp_env.objects.user import UserObject
from grasp_env.sim.bullet import pybullet
from grasp_env.sim.camera import Camera
from grasp_env.sim.robots import WORKSPACE_CENTRE
from grasp_env.sim.transforms import quaternion_angle
from grasp_env.sim.world import REST_ANGULAR_SPEED, REST_SPEED, Simulation

#: single: objects are dropped uniformly in this square (half side, m) around the camera's view centre.
PLACEMENT_HALF_SIDE = 0.08
#: Settling to rest: steps at rest in a row, the replay check's steps and tolerances (m, rad), the step and drop
#: caps (docs/design/scenes.md).
SETTLE_STILL_STEPS = 8
REPLAY_STILL_STEPS = 24
REPLAY_CHECK_STEPS = 48
REST_DRIFT = 5e-4
REST_TURN = float(np.radians(0.5))
SETTLE_MAX_STEPS = 720
SETTLE_MAX_DROPS = 5
#: A pile or packed scene may be dropped this many times (a drop is drawn again when an object leaves the view).
CLUTTER_MAX_DROPS = 40
#: A clutter drop is drawn again as soon as, while settling, an object's centre lies this far (m) beyond the
#: camera's view of the table (or below the table top), instead of once it has stopped out of view.
LEFT_VIEW_MARGIN = 0.02
#: Whether a nominal env makes its piles on maximal-coordinate copies (:meth:`SceneWorld.building_world`) and
#: checks them on its own bodies: half a pile episode's CPU, but off, since the piles so made measured harder
#: (more redrawn, lower analytic success; docs/design/simulation.md).
PILES_ON_COPIES = False
#: How many scenes an env remembers as checked (settled here, or checked when first replayed).
CHECKED_SCENES = 256
#: Objects not in the scene wait out of collision far from the table, along x from here (m).
PARKING_X = 100.0
#: pybullet's default collision filter for dynamic bodies: group 1, colliding with everything.
COLLISION_GROUP, COLLISION_MASK = 1, -1
#: How far (m) a replayed scene's object may float above or sink into what supports it.
SCENE_REST_TOLERANCE = 0.002

#: pile: the tray's inner half side and wall height (m), the half side of the square the objects are dropped
#: over, the drop height of an object's lowest point above the table and above the pile, and the steps each
#: drop may fall before the next (1 s).
PILE_TRAY_HALF_SIDE = 0.14
PILE_TRAY_WALL_HEIGHT = 0.30
PILE_TRAY_WALL_THICKNESS = 0.01
PILE_DROP_HALF_SIDE = 0.03
PILE_DROP_HEIGHT = 0.15
PILE_DROP_CLEARANCE = 0.02
PILE_DROP_STEPS = 240
#: packed: the half side of the square of the objects' origins (m), the gap kept to the objects already placed
#: (m), and the tries per object.
PACKED_HALF_SIDE = 0.12
PACKED_GAP = 0.003
PACKED_ATTEMPTS = 50


# ----------------------------------------------------------------------------------------------------
# The objects in one env's world


class CheckedScenes:
    """The last :data:`CHECKED_SCENES` scenes an env knows to start at rest or not (settled there, or checked
    when first replayed). Plain data: it travels with an env's copies."""

    def __init__(self) -> None:
        self._entries: OrderedDict[tuple, bool] = OrderedDict()

    def __contains__(self, scene: Scene) -> bool:
        return scene.key in self._entries

    def get(self, scene: Scene) -> bool:
        self._entries.move_to_end(scene.key)
        return self._entries[scene.key]

    def remember(self, scene: Scene, at_rest: bool) -> None:
        self._entries[scene.key] = at_rest
        if len(self._entries) > CHECKED_SCENES:
            self._entries.popitem(last=False)


@dataclass(frozen=True)
class Settled:
    """The result of settling to rest: the scene accepted (None if none was within the budget) and the steps."""

    scene: Scene | None
    steps: int
    out_of_view: bool = False  # no scene because the one at rest does not lie in the camera's view


class SceneWorld:
    """An env's objects in its physics world: their bodies, placing a scene, sampling one of the env's layout
    and settling it to rest, checking a replayed one (docs/design/scenes.md).

    :param sim: the env's simulation; ``camera``: its camera at home (what "in view" means).
    :param objects: the env's objects (specs) and ``names`` their keys, in the same order.
    :param layout: one of :data:`grasp_env.conventions.SCENE_LAYOUTS`; ``num_objects``: objects per scene.
    :param robot_home: puts the robot at home with its jaws open (called before a scene is placed).
    :param checked: the env's :class:`CheckedScenes`.
    :param bodies_on_demand: make each object's bodies when a scene first needs them rather than all at once
        (the world where clutter is made; body ids then follow the scenes drawn before).

    With :data:`PILES_ON_COPIES`, a nominal env makes its piles in a world of their own (:meth:`building_world`:
    objects as maximal-coordinate bodies, cheaper to step in contact), then puts its own bodies at the poses found
    and accepts them only once they stay put there as a replay (:meth:`replay_stays_put`); the grasp always runs on
    the env's own bodies.
    """

    def __init__(
        self,
        sim: Simulation,
        camera: Camera,
        objects: Sequence[Any],
        names: Sequence[str],
        layout: str,
        num_objects: int,
        robot_home: Callable[[], None],
        checked: CheckedScenes,
        bodies_on_demand: bool = False,
    ) -> None:
        self.sim = sim
        self.camera = camera
        self.objects = list(objects)
        self.names = list(names)
        self.layout = layout
        self.num_objects = num_objects
        self.robot_home = robot_home
        self.checked = checked
        self.bodies_on_demand = bodies_on_demand
        self.bodies: dict[tuple[str, int], int] = {}  # (key, instance) -> body id, in creation order
        self.tray: list[int] = []
        self.active: list[int] = []  # the bodies of the scene placed last, in its order
        #: Called as ``prepare_body(self, place, (key, instance), body)`` before an object joins a scene; returns
        #: its body id (a randomized env sets the object's draw with it). None: nothing to do.
        self.prepare_body: Callable[[SceneWorld, int, tuple[str, int], int], int] | None = None
        self.table_top = 0.0  # z of the table top (m): 0 but under randomization of the table's height
        self._building: SceneWorld | None = None  # where clutter is made, made when first needed
        if layout != "single":
            self.tray = self._create_tray() if layout == "pile" else []
            for name in [] if bodies_on_demand else self.names:
                for instance in range(num_objects):
                    self.create_body(name, instance)

    # -- bodies

    def spec(self, name: str) -> Any:
        return self.objects[self.names.index(name)]

    def create_body(self, name: str, instance: int = 0) -> int:
        """Creates instance ``instance`` of ``name``'s body (once per env), out of the way, and returns its id."""
        body = create_object_body(
            self.sim.client,
            self.spec(name),
            [PARKING_X - 1.0, 0.0, 0.0],
            0.0,
            maximal_coordinates=self.sim.maximal_coordinates,
        )
        self.bodies[(name, instance)] = body
        return body

    @property
    def body_order(self) -> list[tuple[str, int]]:
        """The bodies' (key, instance) in creation order: creating them in this order gives the same ids."""
        return list(self.bodies)

    def _create_tray(self) -> list[int]:
        """The pile's tray: four static walls, parked out of collision."""
        client, walls = self.sim.client, []
        half, thick, height = PILE_TRAY_HALF_SIDE, PILE_TRAY_WALL_THICKNESS / 2, PILE_TRAY_WALL_HEIGHT / 2
        for extents in ([half + 2 * thick, thick, height], [thick, half + 2 * thick, height]) * 2:
            shape = client.createCollisionShape(pybullet.GEOM_BOX, halfExtents=extents)
            wall = client.createMultiBody(
                baseMass=0.0,
                baseCollisionShapeIndex=shape,
                basePosition=[PARKING_X, -5, 0],
                **({"useMaximalCoordinates": True} if self.sim.maximal_coordinates else {}),
            )
            self.sim.set_collision_filter(wall, 0, 0)
            walls.append(wall)
        return walls

    def building_world(self) -> SceneWorld:
        """The world where this env's clutter is made: a simulation of its own whose table, tray and objects are
        maximal-coordinate bodies (without visual shapes; an object's when a scene first needs it); made on
        first use."""
        if self._building is None:
            sim = Simulation(maximal_coordinates=True)
            try:
                self._building = SceneWorld(
                    sim,
                    self.camera,
                    self.objects,
                    self.names,
                    self.layout,
                    self.num_objects,
                    lambda: None,
                    CheckedScenes(),
                    bodies_on_demand=True,
                )
            except BaseException:
                sim.close()
                raise
        return self._building

    def close(self) -> None:
        """Disconnects the world where clutter is made, if one was made (the env's own simulation is the env's
        to close); safe to call twice."""
        if self._building is not None:
            self._building.sim.close()
            self._building = None

    def _set_tray(self, present: bool) -> None:
        half, thick = PILE_TRAY_HALF_SIDE, PILE_TRAY_WALL_THICKNESS / 2
        cx, cy = WORKSPACE_CENTRE
        offsets = [(0.0, half + thick), (half + thick, 0.0), (0.0, -half - thick), (-half - thick, 0.0)]
        for index, (wall, (dx, dy)) in enumerate(zip(self.tray, offsets)):
            if present:
                self.sim.reset_base(wall, [cx + dx, cy + dy, self.table_top + PILE_TRAY_WALL_HEIGHT / 2], [0, 0, 0, 1])
                self.sim.set_collision_filter(wall, COLLISION_GROUP, COLLISION_MASK)
            else:
                self.sim.set_collision_filter(wall, 0, 0)
                self.sim.reset_base(wall, [PARKING_X + index, -5.0, 0.0], [0, 0, 0, 1])

    def activate(self, names: Sequence[str]) -> list[int]:
        """Parks every object body out of collision, then turns collisions on for the bodies of ``names``
        (the j-th occurrence of a name is its instance j) and returns them in order."""
        for index, body in enumerate(self.bodies.values()):
            self.sim.set_collision_filter(body, 0, 0)
            self.sim.reset_base(body, [PARKING_X + index, 0.0, 0.0], [0, 0, 0, 1])
        seen: Counter[str] = Counter()
        bodies = []
        for place, name in enumerate(names):
            key = (name, seen[name])
            seen[name] += 1
            if key not in self.bodies:
                if not self.bodies_on_demand and (self.layout != "single" or key[1] > 0):
                    raise ValueError(
                        f"the scene holds {seen[name]} x {name!r}; this env has bodies for "
                        f"{self.num_objects if self.layout != 'single' else 1} of each object "
                        f"(num_objects={self.num_objects}, layout={self.layout!r})"
                    )
                self.create_body(name, key[1])
            body = self.bodies[key]
            if self.prepare_body is not None:
                body = self.prepare_body(self, place, key, body)
            self.sim.set_collision_filter(body, COLLISION_GROUP, COLLISION_MASK)
            bodies.append(body)
        self.active = bodies
        return bodies

    def take_away(self, places: Sequence[int]) -> None:
        """Parks the active objects at ``places`` out of collision (a lifted or lost object); the others stay
        where they are, moving as they were."""
        gone = set(places)
        for place in sorted(gone):
            body = self.active[place]
            self.sim.set_collision_filter(body, 0, 0)
            self.sim.reset_base(body, [PARKING_X + list(self.bodies.values()).index(body), 0.0, 0.0], [0, 0, 0, 1])
        self.active = [body for place, body in enumerate(self.active) if place not in gone]

    def place(self, scene: Scene) -> list[int]:
        """Puts the scene's objects at their poses, at rest, with the robot at home; returns their bodies.

        Every object is taken out of collision first, which drops all contacts (and their cached impulses)
        left from earlier trials: a scene then starts from the same simulator state whether it was just
        sampled or restored later, which is what makes replay bit-identical.
        """
        self.robot_home()
        bodies = self.activate(scene.keys)
        for body, placed in zip(bodies, scene.objects):
            self.sim.reset_base(body, placed.position, placed.orientation)
        return bodies

    def current_scene(self, layout: str | None = None) -> Scene:
        """The scene the active bodies make now (their poses from the simulation)."""
        names = self._active_names()
        objects = []
        for name, body in zip(names, self.active):
            position, orientation = self.sim.base_pose(body)
            objects.append(PlacedObject(name, tuple(position), tuple(orientation)))
        return Scene(layout or self.layout, tuple(objects))

    def _active_names(self) -> list[str]:
        by_body = {body: name for (name, _), body in self.bodies.items()}
        return [by_body[body] for body in self.active]

    def frame_poses(self) -> np.ndarray:
        """The active objects' frame poses (x, y, z, qx, qy, qz, qw) in the world (their own frames), (K, 7)."""
        poses = [
            np.concatenate(get_object_pose(self.sim.client, body, self.spec(name)))
            for name, body in zip(self._active_names(), self.active)
        ]
        return np.asarray(poses, dtype=np.float64).reshape(-1, 7)

    # -- sampling

    def sample(self, rng: np.random.Generator, require_in_view: bool = True) -> tuple[Scene, dict]:
        """A new scene of the env's layout drawn with ``rng``, settled to rest, and the settling report
        ``{"steps", "drops", "at_rest"}``; RuntimeError if no drop comes to rest. A clutter drop that comes to
        rest with an object out of the camera's view is drawn again unless ``require_in_view`` is False (then the
        scene is kept as it lies)."""
        if self.layout == "single":
            return self._sample_single(rng)
        names = [self.names[int(i)] for i in rng.integers(len(self.names), size=self.num_objects)]
        # Piles are made on maximal-coordinate copies (packed scenes, placed upright, gain nothing), except in a
        # randomized env, whose objects and table take their draws' physics, or with a URDF object, which keeps
        # its own link and inertial frames: those are made on the env's own bodies.
        urdf = any(isinstance(spec, UserObject) and spec.kind == "urdf" for spec in self.objects)
        on_copies = (
            PILES_ON_COPIES
            and self.layout == "pile"
            and self.prepare_body is None
            and self.table_top == 0.0
            and not urdf
        )
        steps = 0
        rejected: Counter[str] = Counter()  # why each drop was drawn again
        for drop in range(1, CLUTTER_MAX_DROPS + 1):
            settled = (
                self._made_on_copies(names, rng, require_in_view)
                if on_copies
                else self._made_here(names, rng, require_in_view)
            )
            if settled is None:
                rejected[f"an object found no place in view in {PACKED_ATTEMPTS} tries"] += 1
                continue
            steps += settled.steps
            if settled.scene is not None:
                self.checked.remember(settled.scene, True)
                return settled.scene, {"steps": steps, "drops": drop, "at_rest": True}
            rejected[
                "it came to rest out of the camera's view"
                if settled.out_of_view
                else f"it was still moving after {SETTLE_MAX_STEPS} steps"
            ] += 1
        reasons = "; ".join(f"{count} time{'s' if count != 1 else ''} {why}" for why, count in rejected.most_common())
        raise RuntimeError(
            f"a {self.layout} of {len(names)} objects {names} was drawn {CLUTTER_MAX_DROPS} times "
            f"({steps} physics steps) and never accepted: {reasons}; use fewer or smaller objects, or "
            "check the objects' mass, inertia and friction"
        )

    def _sample_single(self, rng: np.random.Generator) -> tuple[Scene, dict]:
        """The single layout: one object dropped within PLACEMENT_HALF_SIDE of the view centre at a random yaw;
        a drop not accepted within SETTLE_MAX_STEPS is dropped again at a new pose."""
        name = self.names[int(rng.integers(len(self.objects)))]
        self.robot_home()
        (body,) = self.activate([name])
        steps = 0
        for drop in range(1, SETTLE_MAX_DROPS + 1):
            position = [
                *(WORKSPACE_CENTRE + rng.uniform(-PLACEMENT_HALF_SIDE, PLACEMENT_HALF_SIDE, 2)),
                self.table_top + 0.001,
            ]
            reset_object_pose(self.sim.client, body, self.spec(name), position, float(rng.uniform(-np.pi, np.pi)))
            settled = self.settle_to_rest(SETTLE_MAX_STEPS)
            steps += settled.steps
            if settled.scene is not None:
                self.checked.remember(settled.scene, True)
                return settled.scene, {"steps": steps, "drops": drop, "at_rest": True}
        linear, angular = self.sim.base_velocity(body)
        raise RuntimeError(
            f"object {name!r} did not come to rest in {SETTLE_MAX_DROPS} drops of up to {SETTLE_MAX_STEPS} steps "
            f"(last velocity {np.round(linear, 4).tolist()} m/s, {np.round(angular, 4).tolist()} rad/s); check "
            "its mass, inertia and friction"
        )

    def _made_here(self, names: Sequence[str], rng: np.random.Generator, require_in_view: bool) -> Settled | None:
        """One drop of ``names`` made on this env's own bodies and settled to rest; None when an object found
        no place (packed)."""
        self.robot_home()
        bodies = self.activate(names)
        dropped, steps = (self._drop_pile if self.layout == "pile" else self._drop_packed)(names, bodies, rng)
        if not dropped:
            return None
        settled = self.settle_to_rest(SETTLE_MAX_STEPS, require_in_view=require_in_view)
        return Settled(settled.scene, steps + settled.steps, settled.out_of_view)

    def _made_on_copies(self, names: Sequence[str], rng: np.random.Generator, require_in_view: bool) -> Settled | None:
        """One drop of ``names`` made in :meth:`building_world` (the same draws from ``rng`` as
        :meth:`_made_here`) until at rest; then this env's bodies are put at the poses found and the candidate is
        accepted once it stays put as a replay, or settled on from where it goes (:meth:`settle_to_rest`) within
        what is left of ``SETTLE_MAX_STEPS``. None when an object found no place (packed). The steps of both
        worlds are counted."""
        building = self.building_world()
        bodies = building.activate(names)
        dropped, steps = (building._drop_pile if self.layout == "pile" else building._drop_packed)(names, bodies, rng)
        if not dropped:
            return None
        give_up = building._left_view if require_in_view else None
        settling = building.sim.settle(bodies, SETTLE_MAX_STEPS, SETTLE_STILL_STEPS, give_up)
        steps += settling.steps
        if not settling.at_rest:
            return Settled(None, steps, out_of_view=give_up is not None and give_up())
        budget = SETTLE_MAX_STEPS - settling.steps
        if budget < REPLAY_CHECK_STEPS:  # the check is part of the budget, as in settle_to_rest
            return Settled(None, steps)
        if require_in_view and not building.scene_in_view():
            return Settled(None, steps, out_of_view=True)
        candidate = building.current_scene()
        stays, check_steps = self.replay_stays_put(candidate)
        steps += check_steps
        if stays:
            if require_in_view and not self.scene_in_view():
                return Settled(None, steps, out_of_view=True)
            return Settled(candidate, steps)
        settled = self.settle_to_rest(budget - check_steps, require_in_view)
        return Settled(settled.scene, steps + settled.steps, settled.out_of_view)

    def _drop_pile(self, names: Sequence[str], bodies: Sequence[int], rng: np.random.Generator) -> tuple[bool, int]:
        """Drops the objects one after the other into the tray (each falls until at rest, at most
        PILE_DROP_STEPS), then takes the tray away. Returns (True, steps)."""
        self._set_tray(True)
        steps, top = 0, 0.0
        for count, (name, body) in enumerate(zip(names, bodies), start=1):
            orientation = random_quaternion(rng)
            centre = WORKSPACE_CENTRE + rng.uniform(-PILE_DROP_HALF_SIDE, PILE_DROP_HALF_SIDE, 2)
            points = world_vertices(self.spec(name), np.zeros(3), orientation)
            low, high = points.min(axis=0), points.max(axis=0)
            lowest = max(self.table_top + PILE_DROP_HEIGHT, top + PILE_DROP_CLEARANCE)
            frame = [centre[0] - (low[0] + high[0]) / 2, centre[1] - (low[1] + high[1]) / 2, lowest - low[2]]
            reset_object_pose(self.sim.client, body, self.spec(name), frame, orientation)
            settling = self.sim.settle(list(bodies[:count]), PILE_DROP_STEPS, SETTLE_STILL_STEPS)
            steps += settling.steps
            top = max(top, *(self._vertices(n, b)[:, 2].max() for n, b in zip(names[:count], bodies[:count])))
        self._set_tray(False)
        return True, steps

    def _drop_packed(self, names: Sequence[str], bodies: Sequence[int], rng: np.random.Generator) -> tuple[bool, int]:
        """Places the objects upright one after the other at random points and yaws, keeping PACKED_GAP from
        those placed and the whole object in view; (False, 0) when an object finds no place in its tries."""
        client = self.sim.client
        for count, (name, body) in enumerate(zip(names, bodies)):
            for _ in range(PACKED_ATTEMPTS):
                position = [
                    *(WORKSPACE_CENTRE + rng.uniform(-PACKED_HALF_SIDE, PACKED_HALF_SIDE, 2)),
                    self.table_top + 0.001,
                ]
                reset_object_pose(client, body, self.spec(name), position, float(rng.uniform(-np.pi, np.pi)))
                if not self.in_view(self._vertices(name, body)):
                    continue
                if all(not client.getClosestPoints(body, other, PACKED_GAP) for other in bodies[:count]):
                    break
            else:
                return False, 0
        return True, 0

    # -- settling to rest

    def settle_to_rest(self, budget: int, require_in_view: bool = False) -> Settled:
        """Settles the active bodies from where they are until a candidate stays put as a replay
        (:meth:`replay_stays_put`) within ``budget`` steps; with ``require_in_view`` the accepted scene must
        also lie in the camera's view. These steps and those of the check are part of the budget."""
        bodies = self.active
        target: int | list[int] = bodies[0] if self.layout == "single" else list(bodies)
        give_up = self._left_view if require_in_view and self.layout != "single" else None
        steps = 0
        while budget > 0:
            settling = self.sim.settle(target, budget, SETTLE_STILL_STEPS, give_up)
            steps, budget = steps + settling.steps, budget - settling.steps
            if not settling.at_rest:
                if give_up is not None and give_up():
                    return Settled(None, steps, out_of_view=True)
                break
            scene = self.current_scene()
            if budget < REPLAY_CHECK_STEPS:
                break
            stays, check_steps = self.replay_stays_put(scene)
            steps, budget = steps + check_steps, budget - check_steps
            if stays:  # at rest: a scene out of view will not come back into it
                if require_in_view and not self.scene_in_view():
                    return Settled(None, steps, out_of_view=True)
                return Settled(scene, steps)
        return Settled(None, steps)

    def _left_view(self) -> bool:
        """Whether an active object has left the camera's view of the table for good while settling: fallen
        below the table top, or its centre ``LEFT_VIEW_MARGIN`` beyond the view on the table (a clutter drop
        with such an object is drawn again; waiting for it to stop would not bring it back)."""
        low, high = self.view_on_table()
        low, high = low - LEFT_VIEW_MARGIN, high + LEFT_VIEW_MARGIN
        for body in self.active:
            (x, y, z), _ = self.sim.base_pose(body)
            if z < self.table_top or not (low[0] <= x <= high[0] and low[1] <= y <= high[1]):
                return True
        return False

    def replay_stays_put(self, scene: Scene) -> tuple[bool, int]:
        """Places ``scene`` as a replay does and simulates it until every object has been at rest for
        ``REPLAY_STILL_STEPS`` steps in a row, or for ``REPLAY_CHECK_STEPS``: whether each then lies within
        ``REST_DRIFT`` and ``REST_TURN`` of its pose, at rest, and the steps taken. These steps are
        bit-identical to the first steps of every replay of the scene."""
        bodies = self.place(scene)
        target: int | list[int] = bodies[0] if len(bodies) == 1 and self.layout == "single" else bodies
        settling = self.sim.settle(target, REPLAY_CHECK_STEPS, REPLAY_STILL_STEPS)
        stays = True
        for body, placed in zip(bodies, scene.objects):
            position, orientation = self.sim.base_pose(body)
            drift = float(np.linalg.norm(np.subtract(position, placed.position)))
            turn = quaternion_angle(orientation, placed.orientation)
            at_rest = settling.at_rest or self.sim.at_rest(body, REST_SPEED, REST_ANGULAR_SPEED)
            stays = stays and drift < REST_DRIFT and turn < REST_TURN and at_rest
        return stays, settling.steps

    def check_replayed(self, scene: Scene) -> dict:
        """The settling report of a replayed scene: at rest if this env settled it or checked it before;
        otherwise checked once (:meth:`replay_stays_put`, then placed again) and remembered."""
        steps = 0
        if scene not in self.checked:
            stays, steps = self.replay_stays_put(scene)
            self.checked.remember(scene, stays)
            self.place(scene)
        return {"steps": steps, "drops": 0, "at_rest": self.checked.get(scene)}

    # -- views and checks

    def _vertices(self, name: str, body: int) -> np.ndarray:
        position, orientation = get_object_pose(self.sim.client, body, self.spec(name))
        return world_vertices(self.spec(name), position, orientation)

    def in_view(self, points: np.ndarray) -> bool:
        """Whether every world point projects into the camera's image (at home)."""
        pixels, depth = self.camera.world_to_pixel(np.asarray(points, dtype=np.float64))
        width, height = self.camera.intrinsics.width, self.camera.intrinsics.height
        return bool(np.all(depth > 0) and np.all((pixels >= 0) & (pixels <= [width, height])))

    def scene_in_view(self) -> bool:
        """Whether every active object lies entirely in the camera's view."""
        return all(self.in_view(self._vertices(name, body)) for name, body in zip(self._active_names(), self.active))

    def view_on_table(self) -> tuple[np.ndarray, np.ndarray]:
        """The corners (x, y low and high, m) of the table area the camera sees at home (it looks straight down)."""
        corners = np.array([[0.0, 0.0], [self.camera.intrinsics.width, self.camera.intrinsics.height]])
        points = self.camera.pixel_to_world(corners, np.full(2, self.camera.pose[2, 3]))
        return points[:, :2].min(axis=0), points[:, :2].max(axis=0)

    def centre_in_view(self, position: Sequence[float]) -> bool:
        low, high = self.view_on_table()
        return bool(low[0] <= position[0] <= high[0] and low[1] <= position[1] <= high[1])

    def check_rests(self, scene: Scene) -> None:
        """A replayed scene (just placed) must be one a reset could have made: each object's centre in the
        camera's view, not inside the table, and resting on the table or on another of its objects (touching,
        within :data:`SCENE_REST_TOLERANCE`); objects may not overlap by more than that. ValueError otherwise."""
        low, high = self.view_on_table()
        several = len(scene.objects) > 1
        for i, (placed, body) in enumerate(zip(scene.objects, self.active)):
            label = f"scene object {i} ({placed.key!r})" if several else f"scene object {placed.key!r}"
            x, y, z = placed.position
            if not self.centre_in_view(placed.position):
                raise ValueError(
                    f"{label} has its centre at x, y = ({x:.3f}, {y:.3f}) m, outside the camera's "
                    f"view of the table (x in [{low[0]:.3f}, {high[0]:.3f}], y in "
                    f"[{low[1]:.3f}, {high[1]:.3f}] m)"
                )
            if z < self.table_top:
                raise ValueError(
                    f"{label} has its centre {-z * 1000:.1f} mm below the table top (z = 0): it is "
                    "inside or under the table"
                )
            gap = self.sim.distance_to_table(body)
            if gap < -SCENE_REST_TOLERANCE:
                raise ValueError(
                    f"{label} sinks {-gap * 1000:.1f} mm into the table (more than "
                    f"{SCENE_REST_TOLERANCE * 1000:.0f} mm): a scene must be a settled one, as "
                    "reset()'s info['scene']"
                )
            others = [self._distance(body, other) for j, other in enumerate(self.active) if j != i]
            if gap > SCENE_REST_TOLERANCE and min(others, default=np.inf) > SCENE_REST_TOLERANCE:
                what = "the table" + (" and the other objects" if several else "")
                support = min([gap, *others])
                raise ValueError(
                    f"{label} floats {support * 1000:.1f} mm above {what} (more than "
                    f"{SCENE_REST_TOLERANCE * 1000:.0f} mm): a scene must be a settled one, as "
                    "reset()'s info['scene']"
                )
            for j, distance in zip([j for j in range(len(self.active)) if j != i], others):
                if j > i and distance < -SCENE_REST_TOLERANCE:
                    raise ValueError(
                        f"{label} and scene object {j} ({scene.objects[j].key!r}) overlap by "
                        f"{-distance * 1000:.1f} mm (more than {SCENE_REST_TOLERANCE * 1000:.0f} mm)"
                    )

    def _distance(self, body_a: int, body_b: int, max_distance: float = 0.05) -> float:
        points = self.sim.client.getClosestPoints(body_a, body_b, max_distance)
        return min((float(point[8]) for point in points), default=float("inf"))


def random_quaternion(rng: np.random.Generator) -> np.ndarray:
    """A uniformly random rotation as a unit quaternion (x, y, z, w) (four normal draws, normalised)."""
    quaternion = rng.normal(size=4)
    return quaternion / np.linalg.norm(quaternion)
