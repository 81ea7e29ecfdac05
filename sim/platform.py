"""A robot platform as the simulation and the controller need it, read from the knowledge base.

:meth:`PlatformModel.from_kb` reads a platform's model (``ontology/platforms.ttl``, or a
platform file added with ``robohow kb add``; VOCABULARY.md, "Platform models"): its URDF,
the joints the controller drives (the chains of its arms, legs and torso and its grippers'
master joints), the generic frames (``robot/tool``, ``robot/left_sole``, ...), the grippers,
the start posture, motor limits, the reach region and the control defaults.  Nothing about
a particular robot is written in Python: a new robot is a knowledge-base file.

Conventions
-----------
* Units: metres, radians, seconds, newtons, newton-metres.
* A frame is ``(parent URDF link, xyz [m], rpy [rad])``: ``T_world_parent * T(xyz, rpy)``,
  rpy in the URDF convention (``R = Rz(yaw) Ry(pitch) Rx(roll)``).
* ``tool``: origin at the centre of the grasp between the finger pads; z = approach
  direction; y = the axis the fingers close along (``finger_left`` on the +y side).
* ``finger_left`` / ``finger_right``: centres of the inner pad surfaces.
* A second hand (``rh:toolFrame`` of its gripper: ``robot/left_tool``) has the same frames
  with its prefix (``left_tool``, ``left_finger_left``, ``left_finger_right``).  Its arm
  is driven only by a program that names one of its frames
  (:meth:`PlatformModel.for_frames`); otherwise it stays at its start posture, held by
  position control, as an undriven joint is.
* The base kind follows from the components: legs -> ``floating`` (pinocchio free-flyer,
  the robot stands on its feet in the physics); a mobile base -> ``planar`` (pinocchio
  planar root; a differential drive adds the no-lateral-motion constraint through its
  safety template); none -> ``fixed``.
"""
from __future__ import annotations

import importlib.util
import math
import os
from dataclasses import dataclass, field, replace
from pathlib import Path
from types import MappingProxyType
from typing import Mapping, Optional, Tuple

from controller.language import BASE_DOFS  # the base variables per base kind

from .model_reader import ModelReader
from .urdf import FootBox, Urdf, UrdfError, mapping_of, parse_numbers, parse_pairs

__all__ = ["PlatformModel", "GripperModel", "CameraModel", "Region", "FrameOffset", "PlatformModelError",
           "erd_robots_dir", "BASE_DOFS", "simulated_platforms"]

Vec3 = Tuple[float, float, float]

#: QP box of the base variables [m/s, rad/s]: wide; the platform's safety template holds
#: the real base velocity limits
BASE_VELOCITY_BOX = {"planar": (1.0, 1.0, 2.0), "floating": (10.0,) * 6}

#: the frames of a hand (a second hand's with its prefix: ``left_tool``, ...)
HAND_FRAMES = ("tool", "hand", "lift", "finger_left", "finger_right")


class PlatformModelError(ValueError):
    """A platform the simulation cannot set up from its knowledge-base model (the message
    says what is missing or wrong)."""


def _interp(x: float, xs, ys) -> float:
    if x <= xs[0]:
        return ys[0]
    for (x0, y0), (x1, y1) in zip(zip(xs, ys), zip(xs[1:], ys[1:])):
        if x <= x1:
            return y0 + (y1 - y0) * (x - x0) / (x1 - x0)
    return ys[-1]


def _ro(d: Mapping) -> Mapping:
    return MappingProxyType(dict(d))


@dataclass(frozen=True)
class FrameOffset:
    """A generic frame on a URDF link (see the module docstring)."""

    parent_link: str
    xyz: Vec3 = (0.0, 0.0, 0.0)
    rpy: Vec3 = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class Region:
    """An axis-aligned box: ``centre`` and ``size`` (x, y, z) [m]."""

    centre: Vec3
    size: Vec3

    @property
    def lower(self) -> Vec3:
        return tuple(c - s / 2 for c, s in zip(self.centre, self.size))

    @property
    def upper(self) -> Vec3:
        return tuple(c + s / 2 for c, s in zip(self.centre, self.size))


@dataclass(frozen=True)
class CameraModel:
    """A camera on the robot: its optical frame (the generic frame ``frame``: z along the
    optical axis, x right, y down) and a pinhole with square pixels, ``vfov`` [rad]."""

    frame: str
    width: int
    height: int
    vfov: float

    @property
    def hfov(self) -> float:
        """The horizontal field of view [rad]."""
        return 2.0 * math.atan(math.tan(self.vfov / 2) * self.width / self.height)


@dataclass(frozen=True)
class GripperModel:
    """A gripper: its master joint, opening, force, friction and pads.

    ``force`` is the finger motor limit [N or Nm]: the master's velocity motor squeezes
    with it once blocked (``squeeze_speed``: PyBullet's velocity motor, blocked by a
    contact, only applies a force that grows with the target speed, so a blocked closing
    master is commanded at least this speed).  ``squeezing_followers`` are mimic joints of
    the opposite finger: they get the master's velocity motor and force, so both pads press
    equally; other followers track the master with position motors.  ``width_table``:
    ``((master position, pad distance [m]), ...)`` measured in PyBullet.  ``hand_joint``:
    the joint between arm and hand; the wrench at the tool is what acts beyond it.
    """

    joints: Tuple[str, ...]
    open_position: float
    closed_position: float
    open_width: float
    closed_width: float
    force: float
    friction: float
    close_speed: float
    squeeze_speed: float
    left_links: Tuple[str, ...]
    right_links: Tuple[str, ...]
    width_table: Tuple[Tuple[float, float], ...] = ()
    pad_stiffness: float = 5000.0
    pad_damping: float = 100.0
    squeezing_followers: Tuple[str, ...] = ()
    hand_joint: Optional[str] = None
    hand: str = ""  #: its frames' prefix: '' for robot/tool's gripper, 'left_' for robot/left_tool's

    def frame(self, name: str) -> str:
        """The alias of this gripper's frame ``name`` (``tool``, ``finger_left``, ...)."""
        return f"{self.hand}{name}"

    def width_for_position(self, q: float) -> float:
        qs, ws = zip(*self.width_table)
        return float(_interp(q, qs, ws))

    def position_for_width(self, width: float) -> float:
        """The inverse of :meth:`width_for_position` (the width falls with the master joint on
        some grippers: tiago's, TALOS')."""
        ws, qs = zip(*sorted((w, q) for q, w in self.width_table))
        return float(_interp(width, ws, qs))


@dataclass(frozen=True)
class PlatformModel:
    """Everything the simulation and the controller need of one robot (see the module
    docstring).

    ``controlled_joints`` are the URDF joints the controller drives (not the base
    variables, :data:`BASE_DOFS`); ``mimic`` maps a follower to ``(master, multiplier,
    offset)``; ``home`` is the start posture (every other movable joint is held where the
    URDF zero puts it); ``frames`` the generic frames by alias (``tool``, ``base``,
    ``reach``, ...); ``joint_force_limits`` replace URDF efforts; ``joint_velocity_limits``
    are the URDF's; ``control_defaults`` are :class:`controller.behaviours.PlatformDefaults`
    fields.
    """

    name: str
    urdf: str
    base_link: str
    base_kind: str
    controlled_joints: Tuple[str, ...]
    mimic: Mapping[str, Tuple[str, float, float]]
    home: Mapping[str, float]
    frames: Mapping[str, FrameOffset]
    gripper: Optional[GripperModel]  # robot/tool's
    joint_force_limits: Mapping[str, float]
    joint_velocity_limits: Mapping[str, float]
    velocity_scale: float
    reach: Optional[Region]
    control_defaults: Mapping[str, float] = field(default_factory=lambda: _ro({}))
    joint_drive: str = "velocity"
    feet: Tuple[FootBox, ...] = ()
    drive_force: float = 2000.0
    erd_robots: Optional[str] = None
    collision_free_links: Tuple[str, ...] = ()  # links that collide with nothing (safety volumes)
    camera: Optional[CameraModel] = None  # the camera perception renders (rh:cameraFrame)
    physics_rate: float = 240.0  # [Hz] the physics steps of a run (rh:physicsRate)
    # [Hz] on one sole (rh:singleSupportPhysicsRate; from_kb defaults it to physics_rate,
    # None in a model built by hand means the same)
    single_support_physics_rate: Optional[float] = None
    # where a surface the robot works on tool-down lies in its base frame (rh:workSurfaceRegion;
    # x, y: the work spot; z: the surface's height): a fixed base is mounted so, a base that
    # stands on the floor must find the surface at that height
    work_surface: Optional[Region] = None
    # the grippers of the other hands (robot/left_tool's, ...) and the joints driven for each
    # hand only (its arm and its gripper), by the hand's prefix
    other_grippers: Tuple[GripperModel, ...] = ()
    hand_joints: Mapping[str, Tuple[str, ...]] = field(default_factory=lambda: _ro({}))

    @property
    def grippers(self) -> Tuple[GripperModel, ...]:
        """Every driven gripper, robot/tool's first."""
        return ((self.gripper,) if self.gripper is not None else ()) + self.other_grippers

    def for_frames(self, frames) -> "PlatformModel":
        """This platform as a program that names the robot frames ``frames`` (``robot/...``)
        drives it: the other hands that the program names no frame of are left out (their
        arms and grippers are not driven; they keep their start posture)."""
        names = {f[len("robot/"):] for f in frames if f.startswith("robot/")}
        unused = {g.hand for g in self.other_grippers if not names & {g.frame(n) for n in HAND_FRAMES}}
        if not unused:
            return self
        dropped = {j for h in unused for j in self.hand_joints.get(h, ())}
        return replace(self, controlled_joints=tuple(j for j in self.controlled_joints if j not in dropped),
                       mimic=_ro({j: m for j, m in self.mimic.items() if m[0] not in dropped}),
                       other_grippers=tuple(g for g in self.other_grippers if g.hand not in unused),
                       hand_joints=_ro({h: js for h, js in self.hand_joints.items() if h not in unused}))

    def physics_rate_for(self, support: str) -> float:
        """The physics rate [Hz] while the robot stands on ``support`` (a task's field:
        ``double``, ``left``, ``right``): the single-support rate on one sole."""
        if support != "double" and self.single_support_physics_rate is not None:
            return self.single_support_physics_rate
        return self.physics_rate

    @property
    def base_dofs(self) -> Tuple[str, ...]:
        return BASE_DOFS[self.base_kind]

    @property
    def ft_sensor_joint(self) -> Optional[str]:
        return self.gripper.hand_joint if self.gripper else None

    def velocity_limit(self, joint: str) -> float:
        """The controller's velocity bound [m/s or rad/s]: URDF limit x ``velocity_scale``."""
        return self.joint_velocity_limits[joint] * self.velocity_scale

    def with_mimic(self, values: Mapping[str, float]) -> dict:
        """``values`` completed with the mimic joints of any master it contains."""
        out = dict(values)
        for j, (master, mult, off) in self.mimic.items():
            if master in out and j not in values:
                out[j] = mult * out[master] + off
        return out

    def bullet_urdf(self) -> str:
        """The URDF PyBullet loads (:func:`sim.urdf.derived_urdf`)."""
        from .urdf import derived_urdf

        return derived_urdf(self.urdf, erd_robots=self.erd_robots, virtual_base=self.base_kind == "planar",
                            feet=self.feet)

    # ---------------------------------------------------------------- from the KB
    @classmethod
    def from_kb(cls, kb, name: str) -> "PlatformModel":
        """The model of the platform ``name`` of the knowledge base ``kb`` (an
        :class:`ontology.kb.KnowledgeBase`); raises :class:`PlatformModelError` naming
        what is missing."""
        return _PlatformReader(kb.graph, name).model()


def erd_robots_dir() -> Optional[str]:
    """example-robot-data's ``robots`` directory, located without importing the package
    (``$ROBOHOW_ERD_ROBOTS`` if set)."""
    env = os.environ.get("ROBOHOW_ERD_ROBOTS")
    if env:
        return env
    try:
        spec = importlib.util.find_spec("example_robot_data")
    except (ImportError, ValueError):
        spec = None
    if spec is None or not spec.submodule_search_locations:
        return None
    pkg = Path(list(spec.submodule_search_locations)[0])
    # <prefix>/lib/pythonX.Y/site-packages/example_robot_data -> <prefix>/share/...
    for cand in (pkg.parents[2] / "share" / "example-robot-data" / "robots",
                 pkg.parents[3] / "share" / "example-robot-data" / "robots"):
        if cand.is_dir():
            return str(cand)
    return None


def simulated_platforms(kb) -> list[str]:
    """The platforms of ``kb`` with a model the simulation can set up (URDF and base link
    given), by name."""
    from ontology.kb import RH

    g = kb.graph
    return sorted(kb.name(r) for r in set(g.subjects(RH.urdfPath, None))
                  if g.value(r, RH.baseLinkName) is not None)


class _PlatformReader(ModelReader):
    def __init__(self, graph, name: str):
        super().__init__(graph, name, "Platform", "robot", PlatformModelError)

    def model(self) -> PlatformModel:
        g, RH, iri = self.g, self.RH, self.iri
        erd = self.text(iri, "simulationModel")
        rel = self.text(iri, "urdfPath")
        base_link = self.text(iri, "baseLinkName")
        if rel is None or base_link is None:
            self.fail("is described for reasoning only (no rh:urdfPath and rh:baseLinkName)")
        robots = erd_robots_dir()
        if erd is not None:
            if robots is None:
                self.fail("example-robot-data is not installed")
            path = os.path.join(robots, rel)
        else:
            path = rel
        if not os.path.isabs(path) or not os.path.isfile(path):
            self.fail(f"its URDF {path} does not exist")
        try:
            urdf = Urdf.read(path)
        except UrdfError as exc:
            self.fail(str(exc))
        if base_link != urdf.root_link:
            self.fail(f"rh:baseLinkName {base_link!r} is not the URDF's root link {urdf.root_link!r}")
        components = sorted(set(g.objects(iri, RH.hasComponent)), key=str)

        # base kind
        if any(self.is_a(c, "Leg") for c in components):
            base_kind = "floating"
        elif any(self.is_a(c, "MobileBase") for c in components):
            base_kind = "planar"
        else:
            base_kind = "fixed"
        drive_force = 2000.0
        for c in components:
            if self.is_a(c, "MobileBase"):
                drive_force = self.number(c, "driveForce", drive_force)

        # driven joints: chains and explicit lists of components, then the gripper master
        driven: list[str] = []
        try:
            for c in components:
                root, tip = self.text(c, "chainRoot"), self.text(c, "chainTip")
                if (root is None) != (tip is None):
                    self.fail(f"rh:{self.local(c)} needs both rh:chainRoot and rh:chainTip")
                if root is not None:
                    chain = urdf.chain(root, tip)
                    if not chain:
                        self.fail(f"rh:{self.local(c)}: no movable joint from {root} to {tip}")
                    driven += chain
                names = self.text(c, "jointNames")
                if names:
                    for j in names.split():
                        if not urdf.joint(j).movable:
                            self.fail(f"rh:{self.local(c)}: joint {j} is not movable")
                        driven.append(j)
        except UrdfError as exc:
            self.fail(str(exc))

        # the grippers (robot/tool's first), each with its master joint and mimic followers
        frames = self.frames(urdf)
        components_of = sorted(((self.gripper(c, urdf, frames), c) for c in components
                                if self.is_a(c, "Gripper") and self.text(c, "masterJoint")), key=lambda gc: gc[0].hand != "")
        grippers = [g_model for g_model, _ in components_of]
        hands = [g_model.hand for g_model in grippers]
        if len(set(hands)) != len(hands):
            self.fail("two grippers serve the same tool frame (rh:toolFrame): the simulation drives one per hand")
        if grippers and hands[0] != "":
            self.fail("no gripper serves robot/tool (a gripper without rh:toolFrame does)")
        mimic: dict[str, tuple[str, float, float]] = {}
        for g_model, c in components_of:
            driven += list(g_model.joints)
            try:
                for j, mult, off in parse_pairs(self.text(c, "mimicJoints") or "", f"rh:{self.local(c)} rh:mimicJoints", 3):
                    urdf.joint(j)
                    mimic[j] = (g_model.joints[0], mult, off)
            except (ValueError, UrdfError) as exc:
                self.fail(str(exc))
        gripper = grippers[0] if grippers else None
        hand_joints = {g_model.hand: self.hand_joints(g_model, driven, frames, urdf) for g_model in grippers[1:]}
        if len(set(driven)) != len(driven):
            self.fail("a joint is driven by two components")
        controlled = tuple(driven)  # components by name, each chain root to tip, the gripper last

        home = self.pairs(iri, "homePosture", urdf)
        forces = self.pairs(iri, "jointForceLimits", urdf)
        for g_model in grippers:  # the finger motor's force, unless the limits say otherwise
            forces.setdefault(g_model.joints[0], g_model.force)
        free = tuple((self.text(iri, "collisionFreeLinks") or "").split())
        for link in free:
            if not urdf.has_link(link):
                self.fail(f"rh:collisionFreeLinks: the URDF has no link {link!r}")
        frames.setdefault("base", FrameOffset(base_link))
        reach = None
        region = g.value(iri, RH.reachRegion)
        if region is not None:
            reach = self.region(region)
            frames["reach"] = FrameOffset(base_link, reach.centre)
        work = g.value(iri, RH.workSurfaceRegion)
        work_surface = self.region(work) if work is not None else None
        footprint = g.value(iri, RH.baseFootprint)
        if footprint is not None:  # its corners keep clear of obstacles: front left, front right, back right, back left
            box = self.region(footprint)
            if not (box.size[0] > 0 and box.size[1] > 0):
                self.fail(f"rh:baseFootprint rh:{self.local(footprint)}: depth and width must be positive")
            for i, (sx, sy) in enumerate(((1, 1), (1, -1), (-1, -1), (-1, 1)), 1):
                frames[f"base_corner_{i}"] = FrameOffset(
                    base_link, (box.centre[0] + sx * box.size[0] / 2, box.centre[1] + sy * box.size[1] / 2, 0.0))
        feet = self.feet(urdf)
        camera = self.camera(components, frames)
        velocity = {j: urdf.joint(j).velocity for j in controlled}
        for j, v in velocity.items():
            if not v > 0:
                self.fail(f"joint {j} has no velocity limit in the URDF")
        defaults = {}
        for prop, field_name in (("positioningPole", "positioning_pole"), ("defaultStiffness", "stiffness"),
                                 ("contactStiffness", "contact_stiffness")):
            v = self.number(iri, prop, math.nan)
            if math.isfinite(v):
                defaults[field_name] = v
        drive = self.text(iri, "jointDrive") or "velocity"
        if drive not in ("velocity", "position"):
            self.fail(f"rh:jointDrive is {drive!r}; use velocity or position")
        rate = self.number(iri, "physicsRate", 240.0)
        single = self.number(iri, "singleSupportPhysicsRate", rate)
        for prop, value in (("physicsRate", rate), ("singleSupportPhysicsRate", single)):
            if not 60.0 <= value <= 4800.0:
                self.fail(f"rh:{prop} is {value:g} Hz; use 60-4800 Hz")
        return PlatformModel(
            name=self.name, urdf=os.path.realpath(path), base_link=base_link, base_kind=base_kind,
            controlled_joints=controlled, mimic=_ro(mimic), home=_ro(home), frames=_ro(frames),
            gripper=gripper, joint_force_limits=_ro(forces), joint_velocity_limits=_ro(velocity),
            velocity_scale=self.number(iri, "velocityScale", 0.5), reach=reach,
            control_defaults=_ro(defaults), joint_drive=drive, feet=tuple(feet), drive_force=drive_force,
            erd_robots=robots, collision_free_links=free, camera=camera, physics_rate=rate,
            single_support_physics_rate=single, work_surface=work_surface, other_grippers=tuple(grippers[1:]),
            hand_joints=_ro(hand_joints))

    def pairs(self, node, prop: str, urdf: Urdf) -> dict[str, float]:
        text = self.text(node, prop) or ""
        try:
            values = mapping_of(parse_pairs(text, f"rh:{prop}"))
            for j in values:
                urdf.joint(j)
        except (ValueError, UrdfError) as exc:
            self.fail(str(exc))
        return values

    def camera(self, components, frames) -> Optional[CameraModel]:
        """The camera with an rh:cameraFrame (at most one: the one perception renders)."""
        cams = [c for c in components if self.is_a(c, "Camera") and self.g.value(c, self.RH.cameraFrame) is not None]
        if not cams:
            return None
        if len(cams) > 1:
            self.fail("more than one camera has rh:cameraFrame; perception renders one")
        c = cams[0]
        frame = self.g.value(c, self.RH.cameraFrame)
        role = self.g.value(frame, self.RH.aliasOf)
        lang = self.g.value(role, self.RH.languageName) if role is not None else None
        alias = str(lang)[len("robot/"):] if lang is not None else None
        if alias not in frames or (frame, None, None) not in self.g or \
                frame not in set(self.g.objects(self.iri, self.RH.hasFrame)):
            self.fail(f"rh:{self.local(c)}'s rh:cameraFrame is not one of the platform's rh:hasFrame")
        w, h = self.number(c, "imageWidth"), self.number(c, "imageHeight")
        vfov = self.number(c, "verticalFieldOfView")
        if not (16 <= w <= 4096 and 16 <= h <= 4096 and float(w).is_integer() and float(h).is_integer()):
            self.fail(f"rh:{self.local(c)}: rh:imageWidth and rh:imageHeight must be whole numbers of pixels "
                      f"in 16-4096 (has {w:g} × {h:g})")
        if not 0.05 < vfov < 3.0:
            self.fail(f"rh:{self.local(c)}: rh:verticalFieldOfView {vfov:g} rad is not in (0.05, 3)")
        return CameraModel(alias, int(w), int(h), float(vfov))

    def region(self, node) -> Region:
        return Region(self.vec(node, ("x", "y", "z")),
                      tuple(self.number(node, p) for p in ("depth", "width", "height")))

    def frames(self, urdf: Urdf) -> dict[str, FrameOffset]:
        out: dict[str, FrameOffset] = {}
        for f in sorted(set(self.g.objects(self.iri, self.RH.hasFrame)), key=str):
            role = self.g.value(f, self.RH.aliasOf)
            lang = self.g.value(role, self.RH.languageName) if role is not None else None
            if lang is None or not str(lang).startswith("robot/"):
                self.fail(f"rh:{self.local(f)} has no rh:aliasOf a generic robot frame")
            alias = str(lang)[len("robot/"):]
            parent = self.text(f, "parentLinkName", required=True)
            if not urdf.has_link(parent):
                self.fail(f"rh:{self.local(f)}: the URDF has no link {parent!r}")
            if alias in out:
                self.fail(f"two frames are robot/{alias}")
            out[alias] = FrameOffset(parent, self.vec(f, ("x", "y", "z")), self.vec(f, ("roll", "pitch", "yaw")))
        return out

    def feet(self, urdf: Urdf) -> list[FootBox]:
        out = []
        for f in sorted(set(self.g.objects(self.iri, self.RH.hasFrame)), key=str):
            box = self.g.value(f, self.RH.footprint)
            if box is None:
                continue
            region = self.region(box)
            link = self.text(f, "parentLinkName", required=True)
            if any(self.vec(f, ("roll", "pitch", "yaw"))):
                self.fail(f"rh:{self.local(f)}: a footprint needs a sole frame without rotation")
            offset = self.vec(f, ("x", "y", "z"))
            joint = next((j for j in urdf.joints.values() if j.child == link), None)
            out.append(FootBox(link, tuple(o + c for o, c in zip(offset, region.centre)), region.size,
                               joint.parent if joint is not None else link))
        return out

    def gripper(self, c, urdf: Urdf, frames: Mapping[str, FrameOffset]) -> GripperModel:
        n, t = self.number, self.text
        master = t(c, "masterJoint", required=True)
        hand = ""
        tool = self.g.value(c, self.RH.toolFrame)
        if tool is not None:  # a second hand's: its frames are robot/<hand>tool, <hand>finger_left, ...
            role = self.g.value(tool, self.RH.aliasOf)
            lang = str(self.g.value(role, self.RH.languageName) or "") if role is not None else ""
            if tool not in set(self.g.objects(self.iri, self.RH.hasFrame)) or not lang.endswith("tool"):
                self.fail(f"rh:{self.local(c)} rh:toolFrame rh:{self.local(tool)} is not one of the platform's "
                          "frames aliasing a robot/<hand>tool")
            hand = lang[len("robot/"):-len("tool")]
        for name in ("tool", "finger_left", "finger_right"):
            if hand and f"{hand}{name}" not in frames:
                self.fail(f"rh:{self.local(c)} serves robot/{hand}tool but the platform has no robot/{hand}{name} frame")
        try:
            if not urdf.joint(master).movable:
                self.fail(f"gripper master joint {master} is not movable")
            table = tuple(parse_numbers(t(c, "openingTable") or "", "rh:openingTable"))
            hand_joint = t(c, "handJoint")
            if hand_joint is not None:
                urdf.joint(hand_joint)
            left = tuple((t(c, "leftPadLinks", required=True)).split())
            right = tuple((t(c, "rightPadLinks", required=True)).split())
            for link in left + right:
                if not urdf.has_link(link):
                    self.fail(f"pad link {link} is not in the URDF")
        except (ValueError, UrdfError) as exc:
            self.fail(str(exc))
        opened, closed = n(c, "openPosition"), n(c, "closedPosition")
        width_open, width_closed = n(c, "maxOpening"), n(c, "closedWidth", 0.0)
        if not table:
            table = tuple(sorted(((closed, width_closed), (opened, width_open))))
        return GripperModel(
            joints=(master,), open_position=opened, closed_position=closed, open_width=width_open,
            closed_width=width_closed, force=n(c, "fingerForce"), friction=n(c, "padFriction", 1.0),
            close_speed=n(c, "closeSpeed"), squeeze_speed=n(c, "squeezeSpeed", n(c, "closeSpeed")),
            left_links=left, right_links=right, width_table=table,
            pad_stiffness=n(c, "padStiffness", 5000.0), pad_damping=n(c, "padDamping", 100.0),
            squeezing_followers=tuple((t(c, "squeezingFollowers") or "").split()), hand_joint=hand_joint, hand=hand)

    def hand_joints(self, gripper: GripperModel, driven, frames: Mapping[str, FrameOffset], urdf: Urdf) -> tuple:
        """The driven joints that move the hand of ``gripper`` only: its gripper's and those
        between its tool and the first link another frame also hangs from (TALOS' left arm,
        not its torso)."""
        def above(link: str) -> set:
            return set(urdf.chain(urdf.root_link, link))

        own = above(frames[gripper.frame("tool")].parent_link)
        mine = {gripper.frame(n) for n in HAND_FRAMES}
        shared = set().union(*(above(f.parent_link) for a, f in frames.items() if a not in mine))
        return tuple(j for j in driven if j in gripper.joints or (j in own and j not in shared))
