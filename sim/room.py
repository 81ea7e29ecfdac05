"""A room built around the task's object: walls, furnishings along them, the object on one of
its supports, the robot near the centre with the object out of its view (``in_room``).

The room's model comes from the knowledge base (``rh:Room``): a floor of ``depth`` (x) ×
``width`` (y) centred on the world origin, walls ``wall_height`` high, the furnishings
(``rh:hasFurnishing``, objects built by their kinds like any other) and the supports the
task's object may stand on (``rh:objectSupport``).  From the seed, :func:`furnish`

1. draws a slot for every furnishing: slots are spaced along the walls, away from the
   corners, each with the furnishing's back to the wall and its front (+x) into the room;
2. draws the object's support and puts the object on it, its root at the support's top
   (the root link's highest shape), its front face flush with the support's front edge;
3. draws the robot's start: a point within ``start_radius`` of the centre that keeps
   ``clearance`` from every furnishing and sees the object's front within ``face_view`` of
   its normal and ``face_range`` of it (the recogniser finds a face up to about 45 degrees
   off it and 3 m away: from farther, turning in place could not find it; seed 3 drew a
   start 49 degrees aside, where the best image had 18 inliers of the 25 needed), and a
   heading that keeps the object at least ``hidden_margin`` outside the camera's half
   field of view.

Same seed, same room.  The walls' inner planes are in :attr:`RoomLayout.walls` (for safety
constraints that keep a base off them).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional, Sequence, Tuple

import numpy as np

from .articulated import UnbuildableObjectError
from .model_reader import ModelReader
from .world import quiet_stdout as _quiet  # noqa: F401  (imports pybullet silently first)
import pybullet as p  # noqa: E402

from .world import World

__all__ = ["RoomModel", "Slot", "RoomLayout", "furnish", "build_walls", "object_hidden", "WALL_THICKNESS"]

WALL_THICKNESS = 0.10  #: m
CORNER_MARGIN = 0.35  #: m, no slot closer than this (plus half a furnishing) to a corner
SLOT_GAP = 0.25  #: m, free space between two furnishings along a wall


@dataclass(frozen=True)
class RoomModel:
    """A room as the knowledge base models it (see the module docstring)."""

    name: str
    depth: float
    width: float
    wall_height: float
    furnishings: Tuple[str, ...]
    supports: Tuple[str, ...]
    start_radius: float = 1.0
    wall_texture: Optional[str] = None

    @classmethod
    def from_kb(cls, kb, name: str) -> "RoomModel":
        return _RoomReader(kb.graph, name, kb=kb).model()


class _RoomReader(ModelReader):
    def __init__(self, graph, name: str, *, kb=None):
        super().__init__(graph, name, "Room", "room", UnbuildableObjectError, kb=kb)

    def model(self) -> RoomModel:
        g, RH, iri = self.g, self.RH, self.iri
        depth, width, height = (self.number(iri, p) for p in ("depth", "width", "wallHeight"))
        if not (depth > 2.0 and width > 2.0 and height > 0.5):
            self.fail(f"needs rh:depth and rh:width above 2 m and rh:wallHeight above 0.5 m "
                      f"(has {depth:g} × {width:g} m, walls {height:g} m)")
        furnishings = tuple(sorted(self.local(o) for o in g.objects(iri, RH.hasFurnishing)))
        supports = tuple(sorted(self.local(o) for o in g.objects(iri, RH.objectSupport)))
        stray = sorted(set(supports) - set(furnishings))
        if stray:
            self.fail(f"its rh:objectSupport {', '.join(stray)} is not among its rh:hasFurnishing")
        texture = self.text(iri, "wallTexture")
        if texture is not None:
            texture = self.asset(iri, texture, "rh:wallTexture")
        radius = self.number(iri, "startRadius", 1.0)
        if not 0.0 <= radius < min(depth, width) / 2:
            self.fail(f"rh:startRadius {radius:g} m does not fit in the room")
        return RoomModel(self.name, depth, width, height, furnishings, supports, radius, texture)


@dataclass(frozen=True)
class Slot:
    """Where a furnishing stands: its root at ``position`` (on the floor), turned by ``yaw``
    (its +x, the front, into the room)."""

    position: np.ndarray
    yaw: float


@dataclass
class RoomLayout:
    """What :func:`furnish` drew: a slot per furnishing (by KB name), the support the object
    stands on, the object's root pose, the robot's start and the walls' inner planes
    (point, inward normal)."""

    slots: dict
    support: Optional[str]
    object_position: np.ndarray
    object_yaw: float
    robot_xy: np.ndarray
    robot_yaw: float
    walls: list


def _rz(yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _walls(room: RoomModel) -> list:
    """The walls' inner planes: (a point on it, its inward normal), as (x, y) pairs."""
    hx, hy = room.depth / 2, room.width / 2
    return [(np.array([hx, 0.0]), np.array([-1.0, 0.0])), (np.array([-hx, 0.0]), np.array([1.0, 0.0])),
            (np.array([0.0, hy]), np.array([0.0, -1.0])), (np.array([0.0, -hy]), np.array([0.0, 1.0]))]


def _footprint(model) -> Tuple[np.ndarray, np.ndarray]:
    """(min, max) of the root link's shapes in the root frame; a model without shapes on its
    root (articulated objects hang parts on joints) counts as its extent."""
    lo, hi = model.footprint()
    return np.asarray(lo, float), np.asarray(hi, float)


def _corners(lo, hi, position, yaw) -> np.ndarray:
    R = _rz(yaw)[:2, :2]
    pts = np.array([[lo[0], lo[1]], [lo[0], hi[1]], [hi[0], lo[1]], [hi[0], hi[1]]])
    return pts @ R.T + np.asarray(position)[:2]


def _point_box_distance(point, lo, hi, position, yaw) -> float:
    """Distance from a floor point to a furnishing's footprint rectangle."""
    local = _rz(-yaw)[:2, :2] @ (np.asarray(point) - np.asarray(position)[:2])
    d = np.maximum(np.maximum(lo[:2] - local, local - hi[:2]), 0.0)
    return float(np.linalg.norm(d))


def furnish(room: RoomModel, furnishing_models: dict, object_model, *, seed: int, camera_hfov: float,
            clearance: float = 0.75, hidden_margin: float = math.radians(20.0),
            face_view: float = math.radians(40.0), face_range: float = 2.8) -> RoomLayout:
    """Draw the room's layout from ``seed`` (module docstring).  ``furnishing_models`` maps
    each furnishing's KB name to its model; ``camera_hfov`` is the robot camera's horizontal
    field of view [rad]."""
    rng = np.random.default_rng([int(seed), 7207])  # a stream of its own: the room, not the scene's other draws
    walls = _walls(room)
    names = sorted(furnishing_models)
    if room.supports:
        support = str(rng.choice(list(room.supports)))
    else:
        support = None
    order = list(rng.permutation(names))
    if support is not None:  # the object's support takes the first slot drawn
        order.remove(support)
        order.insert(0, support)
    # free stretches along each wall: (wall index, from, to) in the wall's own coordinate
    free = []
    for i, (_, n) in enumerate(walls):
        half = (room.width if abs(n[0]) > 0 else room.depth) / 2
        free.append([i, -half + CORNER_MARGIN, half - CORNER_MARGIN])
    slots = {}
    for name in order:
        lo, hi = _footprint(furnishing_models[name])
        along = hi[1] - lo[1]
        candidates = [k for k, (_, a, b) in enumerate(free) if b - a >= along]
        if not candidates:
            raise UnbuildableObjectError(f"room {room.name}: no wall space left for {name}")
        k = int(rng.choice(candidates))
        i, a, b = free[k]
        s = float(rng.uniform(a + along / 2, b - along / 2))
        point, normal = walls[i]
        tangent = np.array([-normal[1], normal[0]])
        yaw = math.atan2(normal[1], normal[0])  # front into the room
        centre = point + tangent * s + normal * (-lo[0])  # its back (x = lo) against the wall
        slots[name] = Slot(np.array([centre[0], centre[1], 0.0]), yaw)
        # what is left of that wall, on both sides of the furnishing
        free[k] = [i, a, s - along / 2 - SLOT_GAP]
        free.append([i, s + along / 2 + SLOT_GAP, b])
    # the object on its support, front face flush with the support's front edge
    o_lo, o_hi = _footprint(object_model)
    if support is not None:
        s_lo, s_hi = _footprint(furnishing_models[support])
        slot = slots[support]
        local = np.array([s_hi[0] - o_hi[0], 0.0, s_hi[2]])
        object_position = slot.position + _rz(slot.yaw) @ local
        object_yaw = slot.yaw
    else:
        raise UnbuildableObjectError(f"room {room.name} has no rh:objectSupport for the task's object")
    # the robot: near the centre, clear of the furnishings, in front of the object's face
    front = np.array([math.cos(object_yaw), math.sin(object_yaw)])
    for _ in range(500):
        r = room.start_radius * math.sqrt(rng.uniform())
        phi = rng.uniform(-math.pi, math.pi)
        xy = np.array([r * math.cos(phi), r * math.sin(phi)])
        seen_from = xy - object_position[:2]
        d = float(np.linalg.norm(seen_from))
        in_front = float(seen_from @ front) >= math.cos(face_view) * d and d <= face_range
        if in_front and all(_point_box_distance(xy, *_footprint(furnishing_models[n]), slots[n].position,
                                                slots[n].yaw) >= clearance for n in names):
            break
    else:
        raise UnbuildableObjectError(f"room {room.name}: no start {clearance:g} m clear of the furnishings "
                                     f"within {room.start_radius:g} m of the centre, {face_range:g} m and "
                                     f"{math.degrees(face_view):.0f} degrees from the object's front")
    to_object = object_position[:2] - xy
    bearing = math.atan2(to_object[1], to_object[0])
    away = camera_hfov / 2 + hidden_margin
    robot_yaw = bearing + float(rng.choice([-1.0, 1.0])) * float(rng.uniform(away, math.pi))
    robot_yaw = math.atan2(math.sin(robot_yaw), math.cos(robot_yaw))
    return RoomLayout(slots, support, object_position, object_yaw, xy, robot_yaw,
                      [(np.array([pt[0], pt[1], 0.0]), np.array([n[0], n[1], 0.0])) for pt, n in walls])


def build_walls(world: World, room: RoomModel) -> list:
    """The four walls as static boxes (textured on every face when the room has a texture)."""
    cid = world.client
    hx, hy, h, t = room.depth / 2, room.width / 2, room.wall_height, WALL_THICKNESS
    tex = p.loadTexture(room.wall_texture, physicsClientId=cid) if room.wall_texture else None
    ids = []
    for centre, half in (((hx + t / 2, 0.0), (t / 2, hy + t, h / 2)), ((-hx - t / 2, 0.0), (t / 2, hy + t, h / 2)),
                         ((0.0, hy + t / 2), (hx + t, t / 2, h / 2)), ((0.0, -hy - t / 2), (hx + t, t / 2, h / 2))):
        col = p.createCollisionShape(p.GEOM_BOX, halfExtents=list(half), physicsClientId=cid)
        vis = p.createVisualShape(p.GEOM_BOX, halfExtents=list(half), rgbaColor=[1, 1, 1, 1], physicsClientId=cid)
        body = p.createMultiBody(0.0, col, vis, [centre[0], centre[1], h / 2], physicsClientId=cid)
        if tex is not None:
            p.changeVisualShape(body, -1, textureUniqueId=tex, physicsClientId=cid)
        ids.append(body)
    return ids


def object_hidden(layout: RoomLayout, camera_hfov: float) -> bool:
    """Whether the object is outside the robot's horizontal field of view at its start."""
    to_object = layout.object_position[:2] - layout.robot_xy
    off = math.atan2(to_object[1], to_object[0]) - layout.robot_yaw
    return abs(math.atan2(math.sin(off), math.cos(off))) > camera_hfov / 2

