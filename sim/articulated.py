"""One generator for every articulated object, built from its knowledge-base model.

:meth:`ArticulatedModel.from_kb` reads an object (``rh:Object``) generically: its links with
their shapes (``rh:BoxShape``, ``rh:CylinderShape``, ``rh:MeshShape``), masses and friction,
and its joints (fixed, prismatic, revolute) with origins, axes, limits, resistance, damping
and, where the model says so, a spring and a latch.  :meth:`ArticulatedModel.to_urdf` writes
the URDF, :func:`load_articulated` loads it with a fixed base, and :class:`SimObject` is the
loaded object: link frames, joint values, and the values it publishes.

Physics of the joints:

* resistance: a velocity motor with target 0 and the resistance as its maximum force
  (Coulomb-like friction; PyBullet's default motor would lock the joint);
* damping: the URDF ``<dynamics damping>``;
* a spring: a force (prismatic) or torque (revolute) ``-k (q - q_rest)`` applied before
  every physics step;
* a latch: a state that toggles each time the joint passes its latch position going up
  (pressed in) after having come back below half of it (a finger resting on the button
  does not toggle it back and forth), published as ``<object>/<signal>`` (0 or 1), and shown by an indicator
  link's colour where the model names one (a status light).

Shapes are seen and touched unless the model says ``rh:visualOnly`` (a textured skin) or
``rh:collisionOnly`` (the box under it); a mesh brings its texture in its material file, a
box takes one from ``rh:textureAsset``.

Links of one multibody do not collide with each other (no ``URDF_USE_SELF_COLLISION``): a
drawer slides through its carcass and only the joint limits bound it.
"""
from __future__ import annotations

import math
import os
import tempfile
from dataclasses import dataclass
from typing import Dict, Mapping, Optional, Sequence, Tuple

import numpy as np
from .model_reader import ModelReader
from .world import quiet_stdout as _quiet  # noqa: F401  (imports pybullet silently first)
import pybullet as p  # noqa: E402

from .bullet_robot import _link_pose, _link_state, rpy_matrix
from .world import World

__all__ = ["ArticulatedModel", "LinkModel", "JointModel", "ShapeModel", "FeatureModel", "SimObject",
           "UnbuildableObjectError", "load_articulated", "ASSET_DIR"]

ASSET_DIR = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "ontology", "assets")
DENSITY = 500.0  # [kg/m3] for links the model gives no mass (a wooden carcass)
REFERENCE_MASS = 1e-3  # [kg] a link that only carries a frame
LATCH_REARM = 0.5  # a latch re-arms once its joint is back below this fraction of its position (no chatter)


class UnbuildableObjectError(ValueError):
    """A knowledge-base object the simulation cannot build (the message says what is missing)."""


@dataclass(frozen=True)
class ShapeModel:
    kind: str  # box, cylinder, mesh
    xyz: Tuple[float, float, float]
    rpy: Tuple[float, float, float]
    size: Tuple[float, float, float] = (0.0, 0.0, 0.0)  # box (x, y, z); cylinder (r, r, length)
    mesh: Optional[str] = None
    scale: float = 1.0
    colour: Tuple[float, float, float, float] = (0.7, 0.7, 0.7, 1.0)
    visual: bool = True  # seen (rh:collisionOnly false)
    collision: bool = True  # touched (rh:visualOnly false)
    texture: Optional[str] = None  # image drawn on it (rh:textureAsset), absolute path

    @property
    def volume(self) -> float:
        if self.kind == "box":
            return self.size[0] * self.size[1] * self.size[2]
        if self.kind == "cylinder":
            return math.pi * self.size[0] ** 2 * self.size[2]
        return 0.0


@dataclass(frozen=True)
class LinkModel:
    name: str
    shapes: Tuple[ShapeModel, ...] = ()
    mass: Optional[float] = None
    friction: Optional[float] = None
    rolling_friction: Optional[float] = None  # [m] (rh:rollingFriction): a round body comes to rest


@dataclass(frozen=True)
class JointModel:
    name: str
    type: str  # fixed, prismatic, revolute
    parent: str
    child: str
    xyz: Tuple[float, float, float]
    rpy: Tuple[float, float, float]
    axis: Tuple[float, float, float] = (1.0, 0.0, 0.0)
    lower: float = 0.0
    upper: float = 0.0
    resistance: float = 0.0
    damping: float = 0.0
    spring: Optional[Tuple[float, float]] = None  # (stiffness, rest position)
    latch: Optional[Tuple[float, str]] = None  # (position, signal name)
    indicator: Optional[Tuple[str, Tuple[float, float, float, float]]] = None  # (link, colour while on)

    @property
    def movable(self) -> bool:
        return self.type != "fixed"


@dataclass(frozen=True)
class FeatureModel:
    """A geometric feature: its role, link, kind, point and direction in the link frame, and
    the part (link) it belongs to when the object has several alike (rh:ofPart)."""

    name: str
    role: str
    link: str
    kind: str  # point, versor, line, plane
    xyz: Tuple[float, float, float]
    dxyz: Tuple[float, float, float]
    part: Optional[str] = None


@dataclass(frozen=True)
class ArticulatedModel:
    """An object's links, joints and features as the knowledge base models them."""

    name: str
    scene_name: str
    root: str
    links: Tuple[LinkModel, ...]
    joints: Tuple[JointModel, ...]
    features: Tuple[FeatureModel, ...] = ()
    support_height: float = 0.0
    default_part: Optional[str] = None  # the link tasks act on (rh:defaultPart)
    free_body: bool = False  # a loose object (rh:freeBody: a tool), not fixed in place

    @classmethod
    def from_kb(cls, kb, obj: str) -> "ArticulatedModel":
        """The model of the knowledge-base object ``obj`` (``kb``: an
        :class:`ontology.kb.KnowledgeBase`); raises :class:`UnbuildableObjectError` naming
        what the simulation needs."""
        return _Reader(kb.graph, obj, kb=kb).model(cls)

    # ---------------------------------------------------------------- geometry
    def link(self, name: str) -> LinkModel:
        for link in self.links:
            if link.name == name:
                return link
        raise KeyError(f"{self.scene_name} has no link {name!r}; links: {sorted(l.name for l in self.links)}")

    def joint_of(self, link: str) -> Optional[JointModel]:
        """The joint whose child ``link`` is (None for the root)."""
        return next((j for j in self.joints if j.child == link), None)

    def moving_joint(self, link: str) -> Optional[JointModel]:
        """The first movable joint from ``link`` up to the root (fixed joints carry along)."""
        j = self.joint_of(link)
        while j is not None and not j.movable:
            j = self.joint_of(j.parent)
        return j

    def rest_pose(self, link: str, q: Optional[Mapping[str, float]] = None) -> Tuple[np.ndarray, np.ndarray]:
        """Pose (position, rotation) of ``link`` in the root frame with the joints at ``q``
        (default: all at 0, the closed object)."""
        q = q or {}
        chain = []
        j = self.joint_of(link)
        while j is not None:
            chain.append(j)
            j = self.joint_of(j.parent)
        P, R = np.zeros(3), np.eye(3)
        for j in reversed(chain):
            R_j = rpy_matrix(j.rpy)
            P, R = P + R @ np.asarray(j.xyz), R @ R_j
            value = q.get(j.name, 0.0)
            axis = np.asarray(j.axis, float)
            if j.type == "prismatic":
                P = P + R @ (axis * value)
            elif j.type == "revolute":
                R = R @ _axis_angle(axis, value)
        return P, R

    def feature(self, role: str, part: Optional[str] = None) -> Optional[FeatureModel]:
        """The feature playing ``role`` for ``part`` (default: the default part): one of that
        part, or one that belongs to no part."""
        part = part or self.default_part
        return next((f for f in self.features if f.role == role and f.part in (None, part)), None)

    def feature_position(self, role: str, part: Optional[str] = None) -> Optional[np.ndarray]:
        """Where the feature playing ``role`` is, in the root frame, with the object closed."""
        f = self.feature(role, part)
        if f is None:
            return None
        P, R = self.rest_pose(f.link)
        return P + R @ np.asarray(f.xyz)

    def footprint(self) -> Tuple[np.ndarray, np.ndarray]:
        """The (min, max) corners of the root link's shapes in the root frame (x, y, z)."""
        lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
        for shape in self.link(self.root).shapes:
            c, half = np.asarray(shape.xyz), _half_extent(shape)
            lo, hi = np.minimum(lo, c - half), np.maximum(hi, c + half)
        if not np.all(np.isfinite(lo)):
            return np.zeros(3), np.zeros(3)
        return lo, hi

    # ---------------------------------------------------------------- URDF
    def to_urdf(self) -> str:
        """URDF text of the object (see the module docstring)."""
        def f(v) -> str:
            return " ".join(f"{float(x):.9g}" for x in v)

        materials, links = {}, []
        for link in self.links:
            parts = []
            for shape in link.shapes:
                key = f"c{len(materials)}"
                mat = materials.setdefault(shape.colour, key)
                if shape.kind == "box":
                    geo = f'<box size="{f(shape.size)}"/>'
                elif shape.kind == "cylinder":
                    geo = f'<cylinder radius="{shape.size[0]:.9g}" length="{shape.size[2]:.9g}"/>'
                else:
                    geo = f'<mesh filename="{shape.mesh}" scale="{f([shape.scale] * 3)}"/>'
                origin = f'<origin xyz="{f(shape.xyz)}" rpy="{f(shape.rpy)}"/>'
                if shape.visual:
                    parts.append(f'<visual>{origin}<geometry>{geo}</geometry><material name="{mat}"/></visual>')
                if shape.collision:
                    parts.append(f'<collision>{origin}<geometry>{geo}</geometry></collision>')
            mass, com, inertia = _inertial(link)
            parts.insert(0, f'<inertial><origin xyz="{f(com)}" rpy="0 0 0"/><mass value="{mass:.9g}"/>'
                            f'<inertia ixx="{inertia[0]:.9g}" ixy="0" ixz="0" iyy="{inertia[1]:.9g}" iyz="0" '
                            f'izz="{inertia[2]:.9g}"/></inertial>')
            links.append(f'  <link name="{link.name}">{"".join(parts)}</link>')
        joints = []
        for j in self.joints:
            body = (f'<parent link="{j.parent}"/><child link="{j.child}"/>'
                    f'<origin xyz="{f(j.xyz)}" rpy="{f(j.rpy)}"/>')
            if j.movable:
                body += (f'<axis xyz="{f(j.axis)}"/><limit lower="{j.lower:.9g}" upper="{j.upper:.9g}" '
                         f'effort="1000" velocity="10"/>')
                if j.damping:
                    body += f'<dynamics damping="{j.damping:.9g}" friction="0"/>'
            joints.append(f'  <joint name="{j.name}" type="{j.type}">{body}</joint>')
        mats = "".join(f'<material name="{k}"><color rgba="{f(c)}"/></material>' for c, k in materials.items())
        return (f'<?xml version="1.0"?>\n<robot name="{self.scene_name}">\n  {mats}\n'
                + "\n".join(links) + "\n" + "\n".join(joints) + "\n</robot>\n")


def _axis_angle(axis: np.ndarray, angle: float) -> np.ndarray:
    a = axis / np.linalg.norm(axis)
    K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + math.sin(angle) * K + (1 - math.cos(angle)) * K @ K


def _half_extent(shape: ShapeModel) -> np.ndarray:
    R = np.abs(rpy_matrix(shape.rpy))
    if shape.kind == "box":
        half = np.asarray(shape.size) / 2
    elif shape.kind == "cylinder":
        half = np.array([shape.size[0], shape.size[0], shape.size[2] / 2])
    else:
        half = np.zeros(3)
    return R @ half


def _inertial(link: LinkModel) -> Tuple[float, np.ndarray, Tuple[float, float, float]]:
    """Mass, centre of mass and principal-axes inertia of a link from its shapes (uniform
    density; the model's mass when it gives one)."""
    solids = [s for s in link.shapes if s.volume > 0]
    volume = sum(s.volume for s in solids)
    if not solids:
        m = link.mass if link.mass is not None else REFERENCE_MASS
        return m, np.zeros(3), (m * 1e-4,) * 3
    m = link.mass if link.mass is not None else DENSITY * volume
    com = sum(s.volume * np.asarray(s.xyz) for s in solids) / volume
    I = np.zeros(3)
    for s in solids:
        ms = m * s.volume / volume
        if s.kind == "box":
            sx, sy, sz = np.abs(rpy_matrix(s.rpy)) @ np.asarray(s.size)
            own = ms / 12 * np.array([sy * sy + sz * sz, sx * sx + sz * sz, sx * sx + sy * sy])
        else:
            r, h = s.size[0], s.size[2]
            own = ms * np.array([(3 * r * r + h * h) / 12, (3 * r * r + h * h) / 12, r * r / 2])
        d = np.asarray(s.xyz) - com
        I += own + ms * np.array([d[1] ** 2 + d[2] ** 2, d[0] ** 2 + d[2] ** 2, d[0] ** 2 + d[1] ** 2])
    return m, com, tuple(np.maximum(I, 1e-9))


class _Reader(ModelReader):
    """Reads one object's links, joints and features from an (inferred) KB graph."""

    def __init__(self, graph, obj: str, *, kb=None):
        super().__init__(graph, obj, "Object", "object", UnbuildableObjectError, kb=kb)
        self.obj = obj

    def model(self, cls) -> ArticulatedModel:
        g, RH = self.g, self.RH
        scene = self.text(self.iri, "sceneName")
        if scene is None:
            self.fail("no rh:sceneName")
        root = g.value(self.iri, RH.rootLink)
        if root is None:
            self.fail("no rh:rootLink")
        link_nodes = sorted(set(g.objects(self.iri, RH.hasLink)), key=str)
        names = {}
        links = []
        for node in link_nodes:
            name = self.text(node, "linkName")
            if name is None:
                self.fail(f"rh:{self.local(node)} has no rh:linkName")
            names[node] = name
            links.append(LinkModel(name, tuple(self.shape(s) for s in sorted(g.objects(node, RH.hasShape), key=str)),
                                   self.number(node, "mass", math.nan), self.number(node, "friction", math.nan),
                                   self.number(node, "rollingFriction", math.nan)))
        links = [LinkModel(l.name, l.shapes, *(None if math.isnan(v) else v
                                               for v in (l.mass, l.friction, l.rolling_friction))) for l in links]
        if not any(l.shapes for l in links):
            self.fail("its links have no geometry (rh:hasShape): the simulation cannot build it")
        joints = []
        for node in sorted(set(g.objects(self.iri, RH.hasJoint)), key=str):
            joints.append(self.joint(node, names))
        children = [j.child for j in joints]
        if len(set(children)) != len(children):
            self.fail("a link is the child of two joints")
        if root not in names:
            self.fail(f"its rh:rootLink rh:{self.local(root)} is not among its rh:hasLink")
        if names[root] in children:
            self.fail("the root link is the child of a joint")
        orphans = sorted(n for n in names.values() if n != names[root] and n not in children)
        if orphans:
            self.fail(f"links {', '.join(orphans)} hang on no joint")
        parent_of = {j.child: j.parent for j in joints}
        for name in names.values():  # every link hangs from the root: no cycle of joints
            seen = set()
            while name != names[root]:
                if name in seen:
                    self.fail(f"the joints make a cycle through link {name} (not connected to the root)")
                seen.add(name)
                name = parent_of[name]
        features = self.features(names)
        default = g.value(self.iri, RH.defaultPart)
        return cls(name=self.obj, scene_name=scene, root=names[root], links=tuple(links), joints=tuple(joints),
                   features=features, support_height=self.number(self.iri, "supportHeight", 0.0),
                   default_part=names.get(default), free_body=self.flag(self.iri, "freeBody"))

    def features(self, names: Mapping) -> Tuple[FeatureModel, ...]:
        """The object's features located in its links (``names``: link node -> link name)."""
        g, RH = self.g, self.RH
        features = []
        for node in sorted(set(g.objects(self.iri, RH.hasFeature)), key=str):
            role, link = g.value(node, RH.hasRole), g.value(node, RH.locatedIn)
            if role is None or link not in names:
                continue
            kind = next((k for k, c in (("point", "PointFeature"), ("versor", "VersorFeature"),
                                        ("line", "LineFeature"), ("plane", "PlaneFeature")) if self.is_a(node, c)), None)
            if kind is None:
                continue
            part = g.value(node, RH.ofPart)
            features.append(FeatureModel(self.local(node), self.local(role), names[link], kind,
                                         self.vec(node, ("x", "y", "z")), self.vec(node, ("dx", "dy", "dz")),
                                         names.get(part)))
        return tuple(features)

    def shape(self, node) -> ShapeModel:
        xyz, rpy = self.vec(node, ("x", "y", "z")), self.vec(node, ("roll", "pitch", "yaw"))
        rgba = self.colour(node, "colour", "0.7 0.7 0.7 1")
        visual_only, collision_only = self.flag(node, "visualOnly"), self.flag(node, "collisionOnly")
        if visual_only and collision_only:
            self.fail(f"rh:{self.local(node)} is both rh:visualOnly and rh:collisionOnly: neither seen nor touched")
        texture = self.text(node, "textureAsset")
        if texture is not None:
            texture = self.asset(node, texture, "texture")
        common = dict(colour=rgba, visual=not collision_only, collision=not visual_only, texture=texture)
        if self.is_a(node, "BoxShape"):
            size = tuple(self.number(node, p) for p in ("depth", "width", "height"))
            if min(size) <= 0:
                self.fail(f"rh:{self.local(node)}: a box needs a positive size")
            return ShapeModel("box", xyz, rpy, size, **common)
        if self.is_a(node, "CylinderShape"):
            r, length = self.number(node, "radius"), self.number(node, "length")
            if r <= 0 or length <= 0:
                self.fail(f"rh:{self.local(node)}: a cylinder needs a positive radius and length")
            return ShapeModel("cylinder", xyz, rpy, (r, r, length), **common)
        if self.is_a(node, "MeshShape"):
            asset = self.text(node, "meshAsset")
            if asset is None:
                self.fail(f"rh:{self.local(node)} has no rh:meshAsset")
            return ShapeModel("mesh", xyz, rpy, mesh=self.asset(node, asset, "mesh"),
                              scale=self.number(node, "scale", 1.0), **common)
        self.fail(f"rh:{self.local(node)} is not a box, cylinder or mesh shape")

    def colour(self, node, prop: str, default: str) -> Tuple[float, float, float, float]:
        colour = self.text(node, prop) or default
        try:
            rgba = tuple(float(c) for c in colour.split())
            if len(rgba) != 4 or not all(0.0 <= c <= 1.0 for c in rgba):
                raise ValueError
        except ValueError:
            self.fail(f"rh:{self.local(node)} rh:{prop} {colour!r} is not four numbers in [0, 1]")
        return rgba

    def flag(self, node, prop: str) -> bool:
        value = self.g.value(node, self.RH[prop])
        return value is not None and str(value).strip().lower() in ("true", "1")


    def joint(self, node, names: dict) -> JointModel:
        g, RH = self.g, self.RH
        name = self.text(node, "jointName")
        parent, child = g.value(node, RH.parentLink), g.value(node, RH.childLink)
        if name is None or parent not in names or child not in names:
            self.fail(f"rh:{self.local(node)} needs rh:jointName and a parent and child link of the object")
        kind = ("prismatic" if self.is_a(node, "PrismaticJoint") else "revolute" if self.is_a(node, "RevoluteJoint")
                else "fixed" if self.is_a(node, "FixedJoint") else None)
        if kind is None:
            self.fail(f"rh:{self.local(node)} is not a fixed, prismatic or revolute joint")
        xyz, rpy = self.vec(node, ("x", "y", "z")), self.vec(node, ("roll", "pitch", "yaw"))
        if kind == "fixed":
            return JointModel(name, kind, names[parent], names[child], xyz, rpy)
        axis = self.vec(node, ("dx", "dy", "dz"))
        if abs(np.linalg.norm(axis) - 1.0) > 1e-6:
            self.fail(f"rh:{self.local(node)}: the joint axis must be a unit vector")
        lower, upper = self.number(node, "lowerLimit"), self.number(node, "upperLimit")
        if not lower < upper:
            self.fail(f"rh:{self.local(node)}: lower limit {lower:g} is not below upper limit {upper:g}")
        k = self.number(node, "springStiffness", 0.0)
        latch = self.number(node, "latchPosition", math.nan)
        signal = self.text(node, "latchSignal")
        if math.isfinite(latch) != (signal is not None):
            self.fail(f"rh:{self.local(node)}: a latch needs both rh:latchPosition and rh:latchSignal")
        indicator = g.value(node, RH.latchIndicator)
        if indicator is not None:
            if signal is None:
                self.fail(f"rh:{self.local(node)}: rh:latchIndicator without a latch")
            if indicator not in names:
                self.fail(f"rh:{self.local(node)}: its rh:latchIndicator is not a link of the object")
            indicator = (names[indicator], self.colour(node, "indicatorColour", "0.1 0.95 0.2 1"))
        return JointModel(name, kind, names[parent], names[child], xyz, rpy, axis, lower, upper,
                          self.number(node, "resistance", 0.0), self.number(node, "damping", 0.0),
                          (k, self.number(node, "springRestPosition", 0.0)) if k else None,
                          (latch, signal) if signal is not None else None, indicator)


class SimObject:
    """A loaded articulated object (see the module docstring).

    ``position``, ``yaw``: world pose of the root link; ``links``: ``{link: PyBullet index}``
    (root -> -1); ``joints``: ``{joint: index}``.
    """

    def __init__(self, world: World, model: ArticulatedModel, body_id: int, position, yaw: float):
        self.world = world
        self.model = model
        self.name = model.scene_name
        self.id = int(body_id)
        self.position = np.asarray(position, float)
        self.yaw = float(yaw)
        cid = self._cid = world.client
        self.links: Dict[str, int] = {model.root: -1}
        self.joints: Dict[str, int] = {}
        for i in range(p.getNumJoints(self.id, physicsClientId=cid)):
            info = p.getJointInfo(self.id, i, physicsClientId=cid)
            self.links[info[12].decode()] = i
            self.joints[info[1].decode()] = i
        self.movable = [j for j in model.joints if j.movable]
        for link in model.links:
            if link.friction is not None:
                p.changeDynamics(self.id, self.links[link.name], lateralFriction=link.friction, physicsClientId=cid)
            if link.rolling_friction is not None:
                p.changeDynamics(self.id, self.links[link.name], rollingFriction=link.rolling_friction,
                                 spinningFriction=link.rolling_friction, physicsClientId=cid)
        for j in self.movable:
            self.set_resistance(j.name, j.resistance)
        for link in model.links:
            for texture in sorted({s.texture for s in link.shapes if s.texture and s.visual}):
                tex = p.loadTexture(texture, physicsClientId=cid)
                p.changeVisualShape(self.id, self.links[link.name], textureUniqueId=tex, physicsClientId=cid)
        self._springs = [(self.joints[j.name], self.links[j.child], j) for j in self.movable if j.spring]
        self._latches = {j.name: (self.joints[j.name], j.latch[0], j.latch[1]) for j in self.movable if j.latch}
        self._indicators = {j.latch[1]: (self.links[j.indicator[0]], j.indicator[1],
                                         next((s.colour for s in model.link(j.indicator[0]).shapes), (0.3, 0.3, 0.3, 1)))
                            for j in self.movable if j.latch and j.indicator}
        self.latch_state = {signal: 0.0 for _, _, signal in self._latches.values()}
        self._pressed = {name: False for name in self._latches}
        if self._springs or self._latches:
            world.add_pre_step(self._pre_step)

    def link_index(self, name: str) -> int:
        try:
            return self.links[name]
        except KeyError:
            raise KeyError(f"{self.name} has no link {name!r}; links: {sorted(self.links)}") from None

    def joint_value(self, name: str) -> float:
        return float(p.getJointState(self.id, self.joints[name], physicsClientId=self._cid)[0])

    def set_joint_value(self, name: str, value: float, velocity: float = 0.0) -> None:
        """Teleport a joint (at ``velocity``, zero by default: the link velocities that
        :meth:`link_state` reads follow from it)."""
        p.resetJointState(self.id, self.joints[name], float(value), float(velocity), physicsClientId=self._cid)

    def set_resistance(self, joint: str, force: float) -> None:
        """Joint resistance [N or N m]: a velocity motor with target 0 and this maximum force."""
        p.setJointMotorControl2(self.id, self.joints[joint], p.VELOCITY_CONTROL, targetVelocity=0.0,
                                force=float(force), physicsClientId=self._cid)

    def link_pose(self, link: str) -> Tuple[np.ndarray, np.ndarray]:
        return _link_pose(self.id, self.link_index(link), self._cid)

    def hide(self) -> None:
        """Make every link invisible to cameras (alpha 0: the renderer skips it); it still
        collides.  A test of what a robot does when it cannot see the object."""
        for li in self.links.values():
            p.changeVisualShape(self.id, li, rgbaColor=[1.0, 1.0, 1.0, 0.0], physicsClientId=self._cid)
        self._indicators = {}  # a status light must not show it again

    def link_state(self, link: str) -> Tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(pos, R, v_lin, w_ang)`` of the link frame in world [m, -, m/s, rad/s]."""
        return _link_state(self.id, self.link_index(link), self._cid)

    def published_values(self) -> Dict[str, float]:
        """``<object>/<joint>`` for every movable joint, ``<object>/<signal>`` for latches."""
        out = {f"{self.name}/{j.name}": self.joint_value(j.name) for j in self.movable}
        out.update({f"{self.name}/{signal}": v for signal, v in self.latch_state.items()})
        return out

    def _pre_step(self) -> None:
        cid = self._cid
        for ji, li, j in self._springs:
            k, rest = j.spring
            q = p.getJointState(self.id, ji, physicsClientId=cid)[0]
            P, R = _link_pose(self.id, li, cid)
            axis_w = R @ np.asarray(j.axis)  # the child's frame carries the joint axis
            f = -k * (q - rest)
            if j.type == "prismatic":
                p.applyExternalForce(self.id, li, (f * axis_w).tolist(), P.tolist(), p.WORLD_FRAME, physicsClientId=cid)
            else:
                p.applyExternalTorque(self.id, li, (f * axis_w).tolist(), p.WORLD_FRAME, physicsClientId=cid)
        self.update_latches()

    def update_latches(self) -> None:
        """Toggle each latch whose joint has passed its latch position going up since the
        last call (before every physics step; a kinematic dry run calls it itself)."""
        for name, (ji, position, signal) in self._latches.items():
            q = p.getJointState(self.id, ji, physicsClientId=self._cid)[0]
            if q >= position and not self._pressed[name]:
                self.latch_state[signal] = 1.0 - self.latch_state[signal]
                self._show(signal)
                self._pressed[name] = True
            elif q < LATCH_REARM * position:  # released: the next press toggles again
                self._pressed[name] = False

    def _show(self, signal: str) -> None:
        """Colour the latch's indicator link (a status light) by its state."""
        if signal in self._indicators:
            link, on, off = self._indicators[signal]
            colour = on if self.latch_state[signal] else off
            p.changeVisualShape(self.id, link, rgbaColor=list(colour), physicsClientId=self._cid)


def load_articulated(world: World, model: ArticulatedModel, *, position: Sequence[float], yaw: float) -> SimObject:
    """Load ``model`` with its root at world ``position`` [m] turned by ``yaw``: fixed in
    place, or as a free body (``model.free_body``: a tool that can be picked up)."""
    fd, path = tempfile.mkstemp(prefix=f"robohow_{model.scene_name}_", suffix=".urdf")
    try:
        with os.fdopen(fd, "w") as f:
            f.write(model.to_urdf())
        orn = p.getQuaternionFromEuler([0.0, 0.0, float(yaw)])
        body = world.load_urdf(path, position=position, orientation=orn, fixed_base=not model.free_body,
                               flags=p.URDF_USE_INERTIA_FROM_FILE)
    finally:
        os.unlink(path)
    return SimObject(world, model, body, position, yaw)
