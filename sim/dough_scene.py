"""The dough on its table: the scene kind of ``rh:Dough`` (issue #9).

:class:`DoughKind` is registered for the knowledge-base class ``rh:Dough``.  It builds a
setting of its own (:meth:`DoughKind.build_setting`), from the task's objects and their
models in the knowledge base:

* the support the dough ``rh:restsOn`` (a table, an articulated object fixed in place, its
  root at its top) stands on the floor; the dough lies on its ``rh:WorkSpot``;
* the tools (the task's other objects, free bodies: the rolling pin) lie on the support's
  ``rh:ToolSpot`` (a line: where, and which way the tool's axis points), or on its
  ``rh:TwoHandedToolSpot`` where it has one and the robot's program drives a second hand
  (the pin taken by both handles lies across in front of the dough), shifted by up to
  ``TOOL_SHIFT`` and turned by up to ``TOOL_YAW``, drawn from the seed;
* the robot faces +x from the origin with the work spot at a seed-drawn point of its
  ``rh:workSurfaceRegion`` (x, y in its base frame); a fixed base is mounted so that the
  support's top is at the region's height; a robot that stands on the floor must find it
  there (:class:`~sim.scene.PlacementError` otherwise);
* the dough starts as the knowledge base's ellipse with its major axis at a seed-drawn yaw.

:class:`DoughBody` is the dough in the physics.  Its model (``sim.dough``) is the truth; a
PyBullet height field mirrors it for cameras (replaced in place at most every
``REFRESH_PERIOD`` of simulated time, and only when it changed; its corner cells anchor the field's height
range, ``ANCHOR_HEIGHT``, and it sinks ``SINK`` below the top so that only dough shows) and collides with nothing: Bullet's contact impulses on a height field are no
dough physics.  Before every physics step the tool's roller (the widest cylinder of the
tool's root link) presses the model: where its lowest line is under the dough's top a
stroke starts (:class:`sim.dough.Stroke`, along the roller's normal; when the roller goes
the other way, a stroke that way starts where the last one got to), and
the model's force pushes the roller up at its contact line, where the lanes push (a pin
that is not level is pushed harder at its lower end, and turns back level in the hand),
an external force: that is what the hand holding it feels, and what the robot's force
sensing measures.

Published (the simulation's truth; perception publishes the same names from images):
``<dough>/circularity``, ``<dough>/major``, ``<dough>/minor`` [m], ``<dough>/orientation``
[rad], ``<dough>/thickness`` (mean over the outline) and ``<dough>/max_thickness`` [m],
``<dough>/volume`` [m³], ``<dough>/volume_drift`` (relative), ``<dough>/rolling_force`` [N]
``<dough>/rolls`` (how many times the roller has come down and pressed) and
``<dough>/model_error`` (1 once the model could not go on: rolled off its grid).  The dough's
links: ``body`` (its frame: the grid's centre on the top, world axes) and ``shape`` (the
fitted outline: origin at its centre, x along the minor axis, the way with x ≥ 0 in the
world, y along the major axis, z up).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np

from .world import quiet_stdout as _quiet  # noqa: F401  (imports pybullet silently first)
import pybullet as p  # noqa: E402

from .articulated import FeatureModel, SimObject, UnbuildableObjectError  # noqa: E402
from .dough import DoughError, DoughModel, DoughParameters, Outline, Stroke  # noqa: E402
from .world import World  # noqa: E402

__all__ = ["DoughKind", "DoughSceneModel", "DoughBody", "RollRecord", "TOOL_SHIFT", "TOOL_YAW"]

TOOL_SHIFT = 0.02  #: m, the tool's seed-drawn shift from its spot (x and y)
TOOL_YAW = math.radians(15.0)  #: rad, the tool's seed-drawn turn about its spot's direction
REFRESH_PERIOD = 0.25  #: s, simulated time between height-field replacements
ANCHOR_HEIGHT = 0.06  #: m, the height field's range (its corner cells); above any dough
SINK = 0.001  #: m, the field below the top: only dough higher than this shows
LIFT_OFF = 0.003  #: m, the roller this far above the dough's top ends a stroke
TURN_BACK = 0.003  #: m, the roller this far back from its stroke's furthest point starts a new one
DOUGH_COLOUR = (0.93, 0.82, 0.6, 1.0)


@dataclass(frozen=True)
class DoughSceneModel:
    """What the knowledge base says of a dough: its start (``sim.dough``), the support it
    rests on and its features (in its ``shape`` link, for the programs)."""

    name: str
    scene_name: str
    major: float
    minor: float
    thickness: float
    params: DoughParameters
    support: str
    features: Tuple[FeatureModel, ...] = ()
    root: str = "body"
    support_height: float = 0.0
    default_part: Optional[str] = None
    free_body: bool = False

    def start(self, yaw: float) -> DoughModel:
        """The dough at its start, its major axis at ``yaw``."""
        return DoughModel.ellipse(self.major, self.minor, self.thickness, self.params, yaw=yaw)

    def feature(self, role: str, part: Optional[str] = None) -> Optional[FeatureModel]:
        return next((f for f in self.features if f.role == role), None)

    def feature_position(self, role: str, part: Optional[str] = None) -> Optional[np.ndarray]:
        f = self.feature(role)
        return None if f is None else np.asarray(f.xyz, float)

    def footprint(self) -> Tuple[np.ndarray, np.ndarray]:
        return np.zeros(3), np.zeros(3)  # it lies on its support: no obstacle of its own

    def moving_joint(self, link: str):
        return None


class DoughKind:
    """Builds doughs (``rh:Dough``) with their table and tools (module docstring)."""

    kb_class = "Dough"
    #: why ``robohow run`` and ``feasible`` make no kinematic dry run of its scene
    no_dry_run = ("no dry run for a dough: how it yields and what the robot feels come from the physics, "
                  "and its shape from the camera")

    def model_from_kb(self, kb, name: str) -> DoughSceneModel:
        from .articulated import _Reader

        try:
            start = DoughModel.from_kb(kb, name)
        except DoughError as exc:
            raise UnbuildableObjectError(str(exc)) from None
        r = _Reader(kb.graph, name, kb=kb)
        scene = r.text(r.iri, "sceneName")
        if scene is None:
            r.fail("no rh:sceneName")
        support = r.g.value(r.iri, r.RH.restsOn)
        if support is None:
            r.fail("it rests on nothing (rh:restsOn): the scene needs the table it lies on")
        names = {node: r.text(node, "linkName") for node in r.g.objects(r.iri, r.RH.hasLink)}
        names = {node: n for node, n in names.items() if n in ("body", "shape")}
        major = r.number(r.iri, "initialMajorAxis")
        if not r.number(r.iri, "initialThickness") < ANCHOR_HEIGHT:
            r.fail(f"rh:initialThickness must be below the height field's {ANCHOR_HEIGHT * 1e3:.0f} mm range")
        return DoughSceneModel(
            name=name, scene_name=scene, major=major, minor=r.number(r.iri, "initialMinorAxis"),
            thickness=r.number(r.iri, "initialThickness"), params=start.params, support=r.local(support),
            features=r.features(names))

    def build(self, world: World, model, position, yaw: float):
        raise UnbuildableObjectError(f"{model.name} is built with its table and tools (DoughKind.build_setting)")

    def build_setting(self, world: World, platform, models: Sequence, kinds: Sequence, *, seed: int,
                      placement: str):
        """The scene of the dough ``models[0]`` with its support and tools among ``models``
        (module docstring)."""
        from .bullet_robot import BulletRobot
        from .scene import PlacementError, Scene

        dough = models[0]
        if placement != "near":
            raise PlacementError(f"{dough.name} lies on its table with the robot at it: only the near "
                                 f"placement (got {placement!r})")
        others = list(zip(models[1:], kinds[1:]))
        support = [(m, k) for m, k in others if m.name == dough.support]
        if not support:
            raise PlacementError(f"{dough.name} rests on {dough.support}, which the task does not use "
                                 "(rh:usesObject)")
        table, table_kind = support[0]
        tools = [(m, k) for m, k in others if m.name != dough.support]
        spot = table.feature("WorkSpot")
        if spot is None:
            raise PlacementError(f"{table.name} has no rh:WorkSpot feature to put {dough.name} on")
        region = platform.work_surface
        if region is None:
            raise PlacementError(f"{platform.name} has no rh:workSurfaceRegion: where it works on a table "
                                 "tool-down is not known")
        rng = np.random.default_rng(int(seed))
        lo, hi = region.lower, region.upper
        work_xy = rng.uniform(lo[:2], hi[:2])
        dough_yaw = float(rng.uniform(0.0, math.pi))
        top = -float(table.footprint()[0][2])  # its root is its top; its lowest point on the floor
        if not top > 0:
            raise PlacementError(f"{table.name}'s shapes do not reach below its top: it cannot stand on the floor")
        if platform.base_kind == "fixed":
            base_z = top - float(region.centre[2])
            robot = BulletRobot(world, platform, base_position=(0.0, 0.0, base_z))
        else:
            robot = BulletRobot(world, platform)
            base_z = float(robot.base_state()[0][2])
            if not lo[2] - 1e-9 <= top - base_z <= hi[2] + 1e-9:
                raise PlacementError(f"{table.name}'s top is {top:.2f} m high, outside the "
                                     f"{lo[2] + base_z:.2f}-{hi[2] + base_z:.2f} m {platform.name} works on")
        centre = np.array([work_xy[0], work_xy[1], top])
        spot_local = np.asarray(table.feature_position("WorkSpot"), float)
        table_position = np.array([centre[0] - spot_local[0], centre[1] - spot_local[1], top])
        objects: Dict[str, object] = {table.scene_name: table_kind.build(world, table, table_position, 0.0)}
        body = DoughBody(world, dough, dough.start(dough_yaw), centre)
        objects[dough.scene_name] = body
        # where a tool lies depends on how many hands will take it
        tool_spot = (platform.other_grippers and table.feature("TwoHandedToolSpot")) or table.feature("ToolSpot")
        for model, kind in tools:
            if tool_spot is None:
                raise PlacementError(f"{table.name} has no rh:ToolSpot feature to lay {model.name} on")
            if not model.free_body:
                raise PlacementError(f"{model.name} is no loose tool (rh:freeBody): it cannot lie on {table.name}")
            at = table_position + np.asarray(tool_spot.xyz, float) + np.append(rng.uniform(-TOOL_SHIFT, TOOL_SHIFT, 2), 0.0)
            d = np.asarray(tool_spot.dxyz, float)
            yaw = math.atan2(d[1], d[0]) + float(rng.uniform(-TOOL_YAW, TOOL_YAW))
            at[2] = top - float(model.footprint()[0][2]) + 1e-4  # its lowest point on the top
            tool = kind.build(world, model, at, yaw)
            objects[model.scene_name] = tool
            roller = _roller(model)
            if roller is not None:
                body.roll_with(tool, *roller)
        scene = Scene(world=world, robot=robot, objects=objects, seed=int(seed), placement=placement,
                      anchor=centre.copy(), object_yaw=0.0)
        return scene


def _roller(model) -> Optional[Tuple[float, float]]:
    """(radius, length) of the widest cylinder of a tool's root link whose axis is the
    link's x (what rolls), or None."""
    best = None
    for shape in model.link(model.root).shapes:
        if shape.kind != "cylinder" or not shape.collision:
            continue
        axis = _axis_of(shape.rpy)
        if abs(abs(axis[0]) - 1.0) > 1e-6:
            continue
        r, length = float(shape.size[0]), float(shape.size[2])
        if best is None or r > best[0]:
            best = (r, length)
    return best


def _axis_of(rpy) -> np.ndarray:
    from .bullet_robot import rpy_matrix

    return rpy_matrix(rpy) @ np.array([0.0, 0.0, 1.0])


@dataclass
class RollRecord:
    """One time the roller came down on the dough and pressed it (its strokes), for the
    summary: when, which way each stroke went (world angle [rad]) and how far, the volume it
    displaced and the model's force over the steps that pressed [N]."""

    t_start: float
    t_end: float = math.nan
    directions: List[float] = field(default_factory=list)
    travels: List[float] = field(default_factory=list)  # [m] how far each stroke went
    displaced_m3: float = 0.0
    forces: List[float] = field(default_factory=list)

    @property
    def direction(self) -> float:
        """The direction of the stroke that went furthest [rad]: the roll's."""
        return self.directions[int(np.argmax(self.travels))] if self.directions else math.nan

    def as_dict(self) -> dict:
        f = np.asarray(self.forces, float)
        return {"t_start": round(self.t_start, 3), "t_end": round(self.t_end, 3) if math.isfinite(self.t_end) else None,
                "direction_deg": round(math.degrees(self.direction), 1) if self.directions else None,
                "stroke_directions_deg": [round(math.degrees(d), 1) for d in self.directions],
                "displaced_cm3": round(1e6 * self.displaced_m3, 3),
                "mean_force_n": round(float(f.mean()), 3) if len(f) else 0.0,
                "peak_force_n": round(float(f.max()), 3) if len(f) else 0.0}


class DoughBody:
    """The dough in the physics (module docstring)."""

    def __init__(self, world: World, model: DoughSceneModel, dough: DoughModel, centre: Sequence[float]):
        self.world, self.model, self.name = world, model, model.scene_name
        self.dough = dough
        self.centre = np.asarray(centre, float)  # the grid's centre on the top
        self.v0 = dough.volume
        self._cid = world.client
        self._tool: Optional[Tuple[SimObject, float, float]] = None
        self._stroke: Optional[Stroke] = None
        self._s_max = 0.0
        self.force = 0.0
        self.rolls: List[RollRecord] = []
        self.error: Optional[str] = None  # why the model stopped (then nothing presses it any more)
        self._top = float(dough.h.max())
        self._version = 0  # bumped at every press: the outline and the field follow it
        self._outline_version, self._outline = -1, None
        self._shown_version, self._shown_at = 0, -math.inf
        self._colour = DOUGH_COLOUR
        self._n = dough.h.shape[0]
        self.id = self._create()
        world.add_pre_step(self._pre_step)

    # --- the height field -----------------------------------------------------------------
    def _field(self) -> list:
        h = self.dough.h
        if float(h.max()) >= ANCHOR_HEIGHT:
            raise DoughError(f"the dough is {h.max() * 1e3:.0f} mm high somewhere, above the height field's "
                             f"{ANCHOR_HEIGHT * 1e3:.0f} mm range")
        f = h.copy()
        f[0, 0], f[-1, -1] = ANCHOR_HEIGHT, 0.0  # the corners fix the range (Bullet centres on it)
        return f.reshape(-1).tolist()

    def _create(self) -> int:
        """The height field's body, showing the dough now."""
        n, cell = self._n, self.dough.params.cell
        col = self._shape = p.createCollisionShape(
            p.GEOM_HEIGHTFIELD, meshScale=[cell, cell, 1.0], heightfieldData=self._field(),
            numHeightfieldRows=n, numHeightfieldColumns=n, physicsClientId=self._cid)
        body = p.createMultiBody(0.0, col, -1, [self.centre[0], self.centre[1],
                                                self.centre[2] + ANCHOR_HEIGHT / 2.0 - SINK], physicsClientId=self._cid)
        p.changeVisualShape(body, -1, textureUniqueId=-1, rgbaColor=list(self._colour), physicsClientId=self._cid)
        p.setCollisionFilterGroupMask(body, -1, 0, 0, physicsClientId=self._cid)  # a picture, not a solid
        return body

    def show(self) -> None:
        """Show the dough as its model is now, at once (the model was changed outside the
        physics: a benchmark rolling it directly)."""
        self._version += 1
        self._top = float(self.dough.h.max())
        self._remake()

    def _refresh(self) -> None:
        """Show the dough as it is now when it changed and that was not done lately."""
        if self._version != self._shown_version and self.world.time - self._shown_at >= REFRESH_PERIOD:
            self._remake()

    def _remake(self) -> None:
        """The field's data replaced in place (``replaceHeightfieldIndex``).  Removing the body
        and making a new one, as this did before, leaks the old field inside PyBullet (its
        collision shape stays "in use": about 24 MB a time, 2.5 GB over a TALOS run of 54 s);
        in place, the camera measures the same outlines after each roll (panda seeds 0, 1)."""
        n, cell = self._n, self.dough.params.cell
        p.createCollisionShape(p.GEOM_HEIGHTFIELD, meshScale=[cell, cell, 1.0], heightfieldData=self._field(),
                               numHeightfieldRows=n, numHeightfieldColumns=n, replaceHeightfieldIndex=self._shape,
                               physicsClientId=self._cid)
        self._shown_version, self._shown_at = self._version, self.world.time

    # --- the roller -------------------------------------------------------------------------
    def roll_with(self, tool: SimObject, radius: float, length: float) -> None:
        """The tool whose roller (``radius``, ``length`` [m], along its root link's x) presses the dough."""
        self._tool = (tool, float(radius), float(length))

    def _pre_step(self) -> None:
        if self.error is None:
            try:
                self._press()
            except DoughError as exc:  # the model cannot go on (rolled off its grid): the dough stays as it is
                self.error = f"t={self.world.time:.2f}s: {exc}"
                self.force = 0.0
                self._version += 1  # what was pressed before the error is shown and measured
                self._top = float(self.dough.h.max())
        self._refresh()

    def _press(self) -> None:
        self.force = 0.0
        if self._tool is None:
            return
        tool, radius, length = self._tool
        P, R = tool.link_pose(tool.model.root)
        axis = R[:, 0]
        horizontal = float(math.hypot(axis[0], axis[1]))
        if horizontal < 0.5:
            self._end_roll()
            return  # the roller stands up more than it lies: it does not roll
        # the roller's bottom line under its centre, and its lowest point (a roller that is
        # not quite level touches with its lower end first)
        z = float(P[2] - self.centre[2] - radius / horizontal)
        rise = abs(axis[2]) / horizontal  # [m/m] along the pin
        if z - rise * length / 2.0 > self._top + LIFT_OFF or z < self.dough.params.edge_height:
            self._end_roll()  # above the dough, or lying on the table (where no dough is that thin)
            return
        c = P[:2] - self.centre[:2]
        normal = np.array([-axis[1], axis[0]]) / horizontal
        if self._stroke is None:
            self._start_stroke(c, math.atan2(normal[1], normal[0]))
        st = self._stroke
        e = np.array([math.cos(st.theta), math.sin(st.theta)])
        w = np.array([-e[1], e[0]])
        s = float((c - np.asarray(st.origin)) @ e)
        if s < self._s_max - TURN_BACK:
            # it goes back: a stroke the other way, from the furthest point the last one
            # reached (the strips between there and here are pressed on the way back: a
            # first stroke aimed along the pin's normal, against the way it moved, leaves
            # no ridge unpressed)
            turn = np.asarray(st.origin) + self._s_max * e
            self._start_stroke(turn, st.theta + math.pi)
            st, w = self._stroke, -w
            s = float((c - turn) @ -e)
        # the bottom's height over the stroke's line (w = 0) and its slope along w
        along_w = float(axis[:2] @ w)
        slope = float(axis[2] / along_w) if abs(along_w) > 1e-6 else 0.0
        z_line = z - slope * float((c - np.asarray(st.origin)) @ w)
        self.force, w_force = st.force_and_centre(s, z_line, slope)
        moved = st.advance(s, z_line, slope)
        self._s_max = max(self._s_max, s)
        roll = self.rolls[-1]
        roll.travels[-1] = max(roll.travels[-1], s)
        if moved > 0.0:
            roll.displaced_m3 += moved
            self._version += 1
            self._top = float(self.dough.h.max())
        if self.force > 0.0:
            roll.forces.append(self.force)
            # at the pin's bottom line, where along it the lanes push (the lower end harder)
            offset = (w_force - float((c - np.asarray(st.origin)) @ w)) / along_w if abs(along_w) > 1e-6 else 0.0
            at = P + offset * axis - np.array([0.0, 0.0, radius])
            p.applyExternalForce(tool.id, -1, [0.0, 0.0, self.force], at.tolist(), p.WORLD_FRAME, physicsClientId=self._cid)

    def _start_stroke(self, origin, theta: float) -> None:
        _, radius, length = self._tool
        if self._stroke is None and (not self.rolls or math.isfinite(self.rolls[-1].t_end)):
            self.rolls.append(RollRecord(self.world.time))
        self._stroke = Stroke(self.dough, origin, theta, pin_length=length, pin_radius=radius)
        self._s_max = 0.0
        self.rolls[-1].directions.append(math.atan2(math.sin(theta), math.cos(theta)))
        self.rolls[-1].travels.append(0.0)

    def _end_roll(self) -> None:
        if self._stroke is None:
            return
        self._stroke = None
        roll = self.rolls[-1]
        if roll.displaced_m3 > 0.0:
            roll.t_end = self.world.time
        else:
            self.rolls.pop()  # touched, pressed nothing: no roll

    # --- what it publishes ------------------------------------------------------------------
    def outline(self) -> Outline:
        """The true outline now (cached until the next press)."""
        if self._outline_version != self._version:
            self._outline, self._outline_version = self.dough.outline(), self._version
        return self._outline

    def _shape_pose(self) -> Tuple[np.ndarray, np.ndarray]:
        o = self.outline()
        return shape_frame(self.centre + np.array([o.centre[0], o.centre[1], 0.0]), o.orientation)

    def link_pose(self, link: str) -> Tuple[np.ndarray, np.ndarray]:
        if link == "body":
            return self.centre.copy(), np.eye(3)
        if link == "shape":
            return self._shape_pose()
        raise KeyError(f"{self.name} has no link {link!r}; links: body, shape")

    def link_state(self, link: str):
        P, R = self.link_pose(link)
        return P, R, np.zeros(3), np.zeros(3)

    def published_values(self) -> Dict[str, float]:
        o = self.outline()
        v = self.dough.volume
        rolled = sum(1 for r in self.rolls if r.displaced_m3 > 0.0)
        n = self.name
        return {f"{n}/circularity": o.circularity, f"{n}/major": o.major, f"{n}/minor": o.minor,
                f"{n}/orientation": o.orientation, f"{n}/thickness": o.mean_thickness,
                f"{n}/max_thickness": o.max_thickness, f"{n}/volume": v,
                f"{n}/volume_drift": abs(v - self.v0) / self.v0, f"{n}/rolling_force": self.force,
                f"{n}/rolls": float(rolled), f"{n}/model_error": 0.0 if self.error is None else 1.0}

    def summary(self) -> dict:
        """What summary.json records of the dough: every roll, and the shape at the end."""
        o = self.outline()
        return {"rolls": [r.as_dict() for r in self.rolls], "model_error": self.error, "volume_start_m3": self.v0,
                "volume_end_m3": self.dough.volume, "volume_drift": abs(self.dough.volume - self.v0) / self.v0,
                "final": {"major_m": round(o.major, 5), "minor_m": round(o.minor, 5),
                          "circularity": round(o.circularity, 4), "mean_thickness_m": round(o.mean_thickness, 5),
                          "max_thickness_m": round(o.max_thickness, 5)}}

    def hide(self) -> None:
        self._colour = (1.0, 1.0, 1.0, 0.0)
        p.changeVisualShape(self.id, -1, rgbaColor=list(self._colour), physicsClientId=self._cid)


def shape_frame(centre: np.ndarray, orientation: float) -> Tuple[np.ndarray, np.ndarray]:
    """The frame of a fitted outline: origin ``centre``, x along the minor axis (the way
    with a non-negative world x: where the next roll goes first), y along the major axis
    (``orientation``: its angle from world x), z up."""
    minor = orientation + math.pi / 2.0
    x = np.array([math.cos(minor), math.sin(minor), 0.0])
    if x[0] < 0.0 or (x[0] == 0.0 and x[1] < 0.0):
        x = -x
    z = np.array([0.0, 0.0, 1.0])
    return np.asarray(centre, float), np.column_stack((x, np.cross(z, x), z))
