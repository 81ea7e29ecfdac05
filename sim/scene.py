"""A simulated scene: a robot and the objects a task binds, each built from its model.

Objects are built through *object kinds* registered by knowledge-base class
(:func:`register_kind`): the kind of an object is the one registered for its most specific
class.  :class:`ArticulatedKind` (registered for ``rh:Object``) builds any object whose links
have geometry (``sim/articulated.py``); a deformable dough or a camera-tracked object adds a
kind of its own, with no change here or in the run loop.

Placement (:func:`build_scene`) belongs to the scene, not to the robot or the object:

* the object stands on the floor, or on a support of its modelled height
  (``rh:supportHeight``) that the scene builds under it; it is never lifted or sunk to suit
  a robot;
* ``near``: the robot stands at the origin facing +x; the object faces it, turned by a
  seed-drawn yaw within ±10°, placed so that its *anchor* (the feature playing the task's
  placement role, a handle point) lies at a seed-drawn point of the robot's reach region
  (``rh:reachRegion``, x and y); the anchor's height is the object's own, and a robot that
  does not reach it is told so (:class:`PlacementError`);
* ``far``: the anchor is 1.5-3 m from the robot at a seed-drawn bearing, the object facing
  the robot; a mobile robot must go there first;
* ``in_room``: the task's room (:mod:`sim.room`) with its furnishings along the walls, the
  object on one of its supports, the robot near the centre with the object out of its
  camera's view; the robot must search for it first.

A kind may bring a setting of its own (``build_setting``): then it builds the whole scene
from the task's objects (the dough on its table with the rolling pin beside it,
:mod:`sim.dough_scene`).

Same seed, same scene.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Dict, Optional, Protocol, Sequence, Tuple

import numpy as np
from .world import quiet_stdout as _quiet  # noqa: F401  (imports pybullet silently first)
import pybullet as p  # noqa: E402

from .articulated import ArticulatedModel, SimObject, UnbuildableObjectError, load_articulated
from .bullet_robot import BulletRobot
from .platform import PlatformModel
from .world import World

__all__ = ["Scene", "ObstacleFace", "ObjectKind", "ArticulatedKind", "register_kind", "kind_for", "build_scene",
           "PlacementError", "PLACEMENTS", "MAX_YAW", "FAR_DISTANCE", "object_model", "base_signals", "RoomSetting"]

PLACEMENTS = ("near", "far", "in_room")
MAX_YAW = math.radians(10.0)  #: rad, the object's yaw about facing the robot squarely
FAR_DISTANCE = (1.5, 3.0)  #: m, robot base to the anchor for ``far``


class PlacementError(ValueError):
    """The scene cannot put the object where the robot can act on it (the message says why)."""


class ObjectKind(Protocol):
    """How the simulation builds objects of one knowledge-base class."""

    kb_class: str  # the class's local name (rh:<kb_class>)

    def model_from_kb(self, kb, name: str):
        """The object's simulation model; raises UnbuildableObjectError saying what is missing."""

    def build(self, world: World, model, position: Sequence[float], yaw: float):
        """Load the object with its root at ``position``, turned by ``yaw``; returns a
        :class:`~sim.articulated.SimObject`-like body (link_state, published_values)."""


class ArticulatedKind:
    """Any object whose links have geometry (``sim/articulated.py``)."""

    kb_class = "Object"

    def model_from_kb(self, kb, name: str) -> ArticulatedModel:
        return ArticulatedModel.from_kb(kb, name)

    def build(self, world: World, model: ArticulatedModel, position, yaw: float) -> SimObject:
        return load_articulated(world, model, position=position, yaw=yaw)


_KINDS: Dict[str, ObjectKind] = {}


def register_kind(kind: ObjectKind) -> None:
    """Register the kind that builds objects of ``kind.kb_class`` (and its subclasses)."""
    _KINDS[kind.kb_class] = kind


register_kind(ArticulatedKind())


def _register_shipped_kinds() -> None:
    from .dough_scene import DoughKind

    register_kind(DoughKind())


_register_shipped_kinds()


def kind_for(kb, obj: str) -> ObjectKind:
    """The kind registered for the most specific class of ``obj`` (UnbuildableObjectError if
    none: no class of it has a kind)."""
    from rdflib import RDF, RDFS

    from ontology.kb import RH

    g = kb.graph
    types = [t for t in g.objects(RH[obj], RDF.type) if str(t).startswith(str(RH))]
    candidates = []
    for t in types:
        local = str(t)[len(str(RH)):]
        if local in _KINDS:
            depth = len(set(g.transitive_objects(t, RDFS.subClassOf)))
            candidates.append((depth, local))
    if not candidates:
        raise UnbuildableObjectError(f"{obj}: the simulation has no object kind for its classes")
    return _KINDS[max(candidates)[1]]


def object_model(kb, obj: str):
    """The simulation model of the knowledge-base object ``obj``, through its kind."""
    return kind_for(kb, obj).model_from_kb(kb, obj)


def base_signals(position, rotation) -> Dict[str, float]:
    """``robot/base_tilt`` (the angle of the base's z axis from the vertical [rad]) and
    ``robot/base_height`` (the base origin's height [m]) of a base at this world pose."""
    tilt = math.acos(max(-1.0, min(1.0, float(rotation[2][2]))))
    return {"robot/base_tilt": float(tilt), "robot/base_height": float(position[2])}


def _rz(yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def face_distances(points: np.ndarray, centres: np.ndarray, normals: np.ndarray,
                   half_lengths: np.ndarray, tangents: Optional[np.ndarray] = None) -> tuple[np.ndarray, np.ndarray]:
    """Floor distances of points (P, 2) from faces (centres (F, 2), unit outward normals
    (F, 2), half lengths (F,)): (signed distance to each face's plane, positive on its outer
    side; distance to each face's segment), each (P, F).  With d = x - c, tangent
    t = (-n_y, n_x) (``tangents``, computed when not given): signed = d·n,
    segment = hypot(d·n, max(|d·t| - half, 0))."""
    d = np.asarray(points, float)[:, None, :2] - centres[None, :, :]
    if tangents is None:
        tangents = np.column_stack((-normals[:, 1], normals[:, 0]))
    signed = np.einsum("pfi,fi->pf", d, normals)
    excess = np.maximum(np.abs(np.einsum("pfi,fi->pf", d, tangents)) - half_lengths, 0.0)
    return signed, np.hypot(signed, excess)


@dataclass(frozen=True)
class ObstacleFace:
    """A vertical face the base must keep clear of: ``centre`` (x, y) on the floor, the
    outward horizontal ``normal`` (x, y), and ``half_length`` along the face (inf for a wall,
    which spans the room)."""

    centre: np.ndarray
    normal: np.ndarray
    half_length: float
    owner: str

    def _distances(self, xy) -> tuple[np.ndarray, np.ndarray]:
        return face_distances(np.asarray(xy, float)[None, :2], np.asarray(self.centre, float)[None],
                              np.asarray(self.normal, float)[None], np.array([self.half_length]))

    def distance(self, xy: np.ndarray) -> float:
        """Floor distance [m] from ``xy`` to the face (the segment, not its plane)."""
        return float(self._distances(xy)[1][0, 0])

    def signed_distance(self, xy: np.ndarray) -> float:
        """Distance [m] of ``xy`` from the face's plane, positive on its outer side."""
        return float(self._distances(xy)[0][0, 0])


@dataclass
class Scene:
    """A built scene: the world, the robot, the objects by scene name and what the scene
    drew from its seed (``anchor``: the world position of the placement feature)."""

    world: World
    robot: BulletRobot
    objects: Dict[str, object]
    seed: int
    placement: str
    anchor: np.ndarray
    object_yaw: float
    supports: list = field(default_factory=list)

    def link_state(self, frame: str) -> Tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(pos, R, v, w)`` in the world of ``<object>/<link>`` (the simulation's truth)."""
        obj, _, link = frame.partition("/")
        try:
            body = self.objects[obj]
        except KeyError:
            raise KeyError(f"unknown object {obj!r}; objects: {sorted(self.objects)}") from None
        return body.link_state(link)

    def obstacle_faces(self, exclude: Sequence[str] = ()) -> list[ObstacleFace]:
        """The walls' inner faces (a room's) and the four sides of every object's root
        footprint (furniture), the objects in ``exclude`` (the one the task acts on) left out:
        the map a mobile base keeps clear of."""
        faces = [ObstacleFace(np.asarray(point, float)[:2], np.asarray(normal, float)[:2], math.inf, "wall")
                 for point, normal in getattr(getattr(self, "layout", None), "walls", None) or []]
        for name, body in sorted(self.objects.items()):
            if name in exclude:
                continue
            lo, hi = body.model.footprint()
            if not np.all(hi[:2] > lo[:2]):
                continue
            P, R = body.link_pose(body.model.root)
            c = 0.5 * (lo[:2] + hi[:2])
            half = 0.5 * (hi[:2] - lo[:2])
            R2 = np.asarray(R, float)[:2, :2]
            for axis, other in ((0, 1), (1, 0)):
                for sign in (1.0, -1.0):
                    n_local = np.zeros(2)
                    n_local[axis] = sign
                    centre_local = c + n_local * half[axis]
                    faces.append(ObstacleFace(np.asarray(P, float)[:2] + R2 @ centre_local, R2 @ n_local,
                                              float(half[other]), name))
        return faces

    def object_values(self) -> Dict[str, float]:
        """What the objects publish: ``<object>/<joint>`` for every joint, latches."""
        out: Dict[str, float] = {}
        for body in self.objects.values():
            out.update(body.published_values())
        return out

    def robot_signals(self) -> Dict[str, float]:
        """``robot/grip_force``: the smaller of the two finger pads' normal forces on anything
        but the robot (pad pressure sensing: positive only when both fingers press), and
        ``robot/left_grip_force`` for a second driven hand's gripper;
        ``robot/base_tilt``: the angle of the base's z axis from the vertical [rad];
        ``robot/base_height``: the base origin's height [m];
        ``robot/<sole>_force`` for every sole frame with a footprint (``robot/left_sole_force``):
        the normal force on that foot's contact box from the floor (or anything else but the
        robot) [N], what ankle force-torque or foot pressure sensors measure."""
        r = self.robot
        P, R, _ = r.base_state()
        out = base_signals(P, R)
        d = r.description
        foot_links = {f.link for f in d.feet}
        for alias, frame in d.frames.items():
            if frame.parent_link in foot_links:
                out[f"robot/{alias}_force"] = r.link_contact_force(frame.parent_link)
        for g in d.grippers:  # a second hand's: robot/left_grip_force
            pads = r.finger_contacts(None, hand=g.hand)
            out[f"robot/{g.hand}grip_force"] = min(pads["finger_left"], pads["finger_right"])
        return out

    def render(self, width: int = 320, height: int = 240) -> np.ndarray:
        """An RGB frame looking at the robot and the object from the side (for run.gif)."""
        base = self.robot.base_state()[0]
        target = 0.5 * (np.asarray(self.anchor, float) + np.array([base[0], base[1], 0.5]))
        span = float(np.linalg.norm(self.anchor[:2] - base[:2]))
        return self.world.render_rgb(width, height, target=target, distance=max(1.6, 1.2 + span),
                                     yaw=-25.0 + math.degrees(self.object_yaw - math.pi), pitch=-20.0)


def _support(world: World, model: ArticulatedModel, position: np.ndarray, yaw: float) -> Optional[int]:
    """A stand under the object (its root's footprint) from the floor to its support height."""
    h = model.support_height
    if h <= 1e-6:
        return None
    lo, hi = model.footprint()
    half = np.array([(hi[0] - lo[0]) / 2, (hi[1] - lo[1]) / 2, h / 2])
    if not np.all(half[:2] > 0):
        return None
    centre_local = np.array([(hi[0] + lo[0]) / 2, (hi[1] + lo[1]) / 2, 0.0])
    c = position + _rz(yaw) @ centre_local
    cid = world.client
    col = p.createCollisionShape(p.GEOM_BOX, halfExtents=half.tolist(), physicsClientId=cid)
    vis = p.createVisualShape(p.GEOM_BOX, halfExtents=half.tolist(), rgbaColor=[0.45, 0.45, 0.48, 1],
                              physicsClientId=cid)
    return p.createMultiBody(0.0, col, vis, [c[0], c[1], h / 2], p.getQuaternionFromEuler([0, 0, yaw]),
                             physicsClientId=cid)


@dataclass(frozen=True)
class RoomSetting:
    """What an ``in_room`` placement needs besides the object: the room's model, its
    furnishings' models and kinds by KB name, and the robot camera's horizontal field of
    view (the robot starts with the object outside it)."""

    room: object  # sim.room.RoomModel
    furnishings: Dict[str, Tuple[object, ObjectKind]]
    camera_hfov: float


def build_scene(world: World, platform: PlatformModel, models: Sequence, *, seed: int,
                placement: str = "near", anchor_role: str = "HandlePoint", kinds: Sequence[ObjectKind] = (),
                part: Optional[str] = None, room: Optional[RoomSetting] = None) -> Scene:
    """Build the robot and the task's objects in ``world`` (see the module docstring).

    ``models`` are the objects' simulation models, the task's own object first (only that
    one is placed for now: a task that binds further objects needs their kinds to place
    them); ``kinds`` the kind of each (default: articulated); ``part`` the part acted on
    (its feature playing ``anchor_role`` is placed; default: the object's default part);
    ``room`` the room of an ``in_room`` placement (:mod:`sim.room`).
    """
    if placement not in PLACEMENTS:
        raise PlacementError(f"unknown placement {placement!r} (known: {', '.join(PLACEMENTS)})")
    if not models:
        raise PlacementError("no object to place")
    kind = kinds[0] if kinds else _KINDS["Object"]
    build_setting = getattr(kind, "build_setting", None)
    if build_setting is not None:  # a kind that brings its own setting (a dough on its table)
        return build_setting(world, platform, models, kinds, seed=int(seed), placement=placement)
    if len(models) > 1:
        raise UnbuildableObjectError("the scene places the task's own object only; the task binds "
                                     f"{len(models) - 1} more object(s), which have no placement yet")
    model = models[0]
    rng = np.random.default_rng(int(seed))
    anchor_local = model.feature_position(anchor_role, part)
    if anchor_local is None:
        raise PlacementError(f"{model.name} has no feature playing {anchor_role}, which the scene places by")
    if placement == "in_room":
        if room is None:
            raise PlacementError(f"the in_room placement needs a room (rh:takesPlaceIn); {model.name}'s task has none")
        return _room_scene(world, platform, model, kind, room, anchor_local, seed=int(seed))
    dyaw = float(rng.uniform(-MAX_YAW, MAX_YAW))
    z = model.support_height + float(anchor_local[2])
    robot = BulletRobot(world, platform)
    base_z = float(robot.base_state()[0][2])  # the reach region is in the base frame (a humanoid's pelvis)
    if placement == "near":
        if platform.reach is None:
            raise PlacementError(f"{platform.name} has no reach region (rh:reachRegion) to place {model.name} in")
        lo, hi = platform.reach.lower, platform.reach.upper
        xy = rng.uniform(lo[:2], hi[:2])
        if not lo[2] - 1e-9 <= z - base_z <= hi[2] + 1e-9:
            raise PlacementError(
                f"{model.name}'s {anchor_role} is {z:.2f} m high (on a {model.support_height:.2f} m support), "
                f"outside {platform.name}'s reach of {lo[2] + base_z:.2f}-{hi[2] + base_z:.2f} m")
        anchor = np.array([xy[0], xy[1], z])
        yaw = math.pi + dyaw
    else:
        distance = float(rng.uniform(*FAR_DISTANCE))
        bearing = float(rng.uniform(-math.pi, math.pi))
        anchor = np.array([distance * math.cos(bearing), distance * math.sin(bearing), z])
        yaw = bearing + math.pi + dyaw
    position = anchor - _rz(yaw) @ np.asarray(anchor_local, float)
    position[2] = model.support_height
    body = kind.build(world, model, position, yaw)
    supports = [s for s in [_support(world, model, position, yaw)] if s is not None]
    return Scene(world=world, robot=robot, objects={model.scene_name: body}, seed=int(seed),
                 placement=placement, anchor=anchor, object_yaw=yaw, supports=supports)


def _room_scene(world: World, platform: PlatformModel, model, kind, setting: RoomSetting, anchor_local,
                *, seed: int) -> Scene:
    from .room import build_walls, furnish

    furniture = {name: m for name, (m, _) in setting.furnishings.items()}
    try:
        layout = furnish(setting.room, furniture, model, seed=seed, camera_hfov=setting.camera_hfov)
    except UnbuildableObjectError as exc:
        raise PlacementError(str(exc)) from None
    build_walls(world, setting.room)
    objects: Dict[str, object] = {}
    for name, (m, k) in sorted(setting.furnishings.items()):
        slot = layout.slots[name]
        objects[m.scene_name] = k.build(world, m, slot.position, slot.yaw)
    if model.scene_name in objects:
        raise PlacementError(f"{model.name} and a furnishing of {setting.room.name} share the scene name "
                             f"{model.scene_name!r}")
    objects[model.scene_name] = kind.build(world, model, layout.object_position, layout.object_yaw)
    robot = BulletRobot(world, platform, base_position=(layout.robot_xy[0], layout.robot_xy[1], 0.0),
                        base_yaw=layout.robot_yaw)
    anchor = layout.object_position + _rz(layout.object_yaw) @ np.asarray(anchor_local, float)
    scene = Scene(world=world, robot=robot, objects=objects, seed=seed, placement="in_room", anchor=anchor,
                  object_yaw=layout.object_yaw)
    scene.layout = layout
    return scene
