"""A parametric chest of drawers, generated as URDF text and loaded with a fixed base.

Frames (URDF links, so task programs can name them ``chest/<link>``):

``body``
    The carcass (root link).  Origin at the centre of the carcass bottom face; x points
    OUT of the front face (toward whoever opens the drawer), z up.  The front face is at
    ``x = depth/2``.
``drawer``
    The top drawer, on the prismatic joint ``drawer_joint`` along ``body`` x.  Origin at
    the centre of the drawer front's outer face (flush with the carcass front when closed).
``handle``
    Fixed child of ``drawer``: origin at the centre of the bar, z along the bar (body +y),
    x pointing out of the drawer front (body +x), y = z x x (body -z).
``handle_rest``
    Fixed child of ``body`` coinciding with ``handle`` when the drawer is closed (the
    paper's {o1b}); its x axis is the opening direction.

The drawer joint value is the opening [m]: 0 closed, ``drawer_travel`` fully open.  Its
resistance is a velocity motor with target velocity 0 and maximum force
``drawer_resistance`` (PyBullet's default joint motor would otherwise lock the joint).
Links of one multibody do not collide with each other, so the drawer slides through the
carcass plates freely; only the joint limits bound it.
"""
from __future__ import annotations

import os
import tempfile
from dataclasses import dataclass
from typing import Dict, Optional, Sequence, Tuple

import numpy as np
from .world import quiet_stdout as _quiet  # noqa: F401  (imports pybullet silently first)
import pybullet as p  # noqa: E402

from .bullet_robot import _link_pose, _link_state
from .world import World

__all__ = ["ChestModel", "ChestBody", "load_chest", "LINKS", "UnbuildableObjectError", "scene_name_of", "buildable_class"]

LINKS = ("body", "drawer", "handle", "handle_rest")
JOINTS = ("drawer_joint", "handle_joint", "handle_rest_joint")
LAYOUT_TOLERANCE = 1e-9  #: m or rad: the KB's layout must equal the derived one to this


class UnbuildableObjectError(ValueError):
    """A knowledge-base object that the simulation cannot build (see :meth:`ChestModel.from_kb`)."""


def _box_inertia(m: float, sx: float, sy: float, sz: float) -> Tuple[float, float, float]:
    return (m * (sy * sy + sz * sz) / 12.0, m * (sx * sx + sz * sz) / 12.0,
            m * (sx * sx + sy * sy) / 12.0)


@dataclass(frozen=True)
class ChestModel:
    """Chest-of-drawers parameters (SI units).

    Attributes
    ----------
    width, depth, height:
        Carcass size [m] along body y, x, z.
    wall:
        Plate thickness [m].
    drawer_height:
        Height [m] of the (top) drawer front panel.
    drawer_gap:
        Clearance [m] between the drawer front and the carcass opening.
    drawer_travel:
        Upper limit [m] of ``drawer_joint`` (maximum opening).
    drawer_mass:
        Mass [kg] of the drawer including its handle.
    drawer_resistance:
        Maximum force [N] of the zero-velocity motor resisting the drawer motion
        (Coulomb-like friction).
    handle_length:
        Bar length [m] (along body y).
    handle_thickness:
        Side [m] of the bar's square cross-section.
    handle_standoff:
        Free gap [m] between the drawer front and the bar (the posts' length); the
        fingertips must fit in it.
    handle_friction:
        Lateral friction coefficient of the bar (PyBullet multiplies it with the finger's).
    """

    width: float = 0.60
    depth: float = 0.40
    height: float = 0.36
    wall: float = 0.018
    drawer_height: float = 0.14
    drawer_gap: float = 0.004
    drawer_travel: float = 0.30
    drawer_mass: float = 2.0
    drawer_resistance: float = 8.0
    handle_length: float = 0.20
    handle_thickness: float = 0.02
    handle_standoff: float = 0.05
    handle_friction: float = 1.0

    # ---------------------------------------------------------------- from the KB
    @classmethod
    def from_kb(cls, kb, obj: str) -> "ChestModel":
        """The model of the knowledge-base object ``obj`` (an ``rh:ChestOfDrawers``).

        ``kb`` is an :class:`ontology.KnowledgeBase` (only ``kb.graph`` is used).  The
        parameters are read through the object's links by class (``rh:Body``, ``rh:Drawer``,
        ``rh:Handle``, ``rh:ReferenceFrame``) and its joints (the prismatic one, the two
        fixed ones), by the mapping of ``tests/test_ontology.py``.  The KB's layout (link and
        joint names, joint origins, axis, limits) must then equal the one this model derives
        from those parameters, because the URDF is built from the parameters alone.

        Raises :class:`UnbuildableObjectError` naming the value that differs and what the
        simulation needs, or ``no simulation model for <class> yet`` for other classes.
        """
        return _ChestReader(kb.graph, obj).model(cls)

    # ---------------------------------------------------------------- geometry
    @property
    def drawer_z(self) -> float:
        """Height [m] of the drawer front centre above the body origin (carcass bottom)."""
        return self.height - self.wall - self.drawer_gap - self.drawer_height / 2.0

    @property
    def handle_offset(self) -> Tuple[float, float, float]:
        """``handle`` origin relative to the ``drawer`` frame [m] (drawer axes)."""
        return (self.handle_standoff + self.handle_thickness / 2.0, 0.0, 0.0)

    @property
    def handle_rest_position(self) -> np.ndarray:
        """``handle_rest`` origin in the ``body`` frame [m]."""
        return np.array([self.depth / 2.0 + self.handle_offset[0], 0.0, self.drawer_z])

    def validate(self) -> None:
        if min(self.width, self.depth, self.height, self.wall, self.drawer_height,
               self.handle_length, self.handle_thickness, self.handle_standoff) <= 0:
            raise ValueError("chest dimensions must be positive")
        if self.drawer_height + 2 * self.wall + 2 * self.drawer_gap > self.height:
            raise ValueError("drawer_height does not fit in the carcass height")
        if self.handle_length > self.width - 2 * self.wall:
            raise ValueError("handle longer than the drawer front")
        if not 0 < self.drawer_travel < self.depth:
            raise ValueError("drawer_travel must be in (0, depth)")

    # ---------------------------------------------------------------- URDF
    def to_urdf(self, *, plinth_height: float = 0.0, name: str = "chest") -> str:
        """URDF text of the chest.  ``plinth_height`` [m] adds a solid block below the
        carcass (from z = -plinth_height to 0) so that a raised chest reaches the floor."""
        self.validate()
        W, D, H, t, g = self.width, self.depth, self.height, self.wall, self.drawer_gap
        hd, zd = self.drawer_height, self.drawer_z
        wood = '<material name="wood"><color rgba="0.62 0.44 0.27 1"/></material>'
        front = '<material name="front"><color rgba="0.75 0.58 0.38 1"/></material>'
        metal = '<material name="metal"><color rgba="0.55 0.56 0.6 1"/></material>'

        def box(xyz, size, mat):
            xyz_s = " ".join(f"{v:.6f}" for v in xyz)
            size_s = " ".join(f"{v:.6f}" for v in size)
            geo = f'<origin xyz="{xyz_s}" rpy="0 0 0"/><geometry><box size="{size_s}"/></geometry>'
            return (f"<visual>{geo}<material name=\"{mat}\"/></visual>"
                    f"<collision>{geo}</collision>")

        def inertial(m, com, dims):
            ixx, iyy, izz = _box_inertia(m, *dims)
            c = " ".join(f"{v:.6f}" for v in com)
            return (f'<inertial><origin xyz="{c}" rpy="0 0 0"/><mass value="{m:.6f}"/>'
                    f'<inertia ixx="{ixx:.8f}" ixy="0" ixz="0" iyy="{iyy:.8f}" iyz="0" izz="{izz:.8f}"/>'
                    f"</inertial>")

        # --- body plates
        body = [
            box((0, 0, t / 2), (D, W, t), "wood"),                      # bottom
            box((0, 0, H - t / 2), (D, W, t), "wood"),                  # top
            box((0, W / 2 - t / 2, H / 2), (D, t, H), "wood"),          # left side (+y)
            box((0, -W / 2 + t / 2, H / 2), (D, t, H), "wood"),         # right side
            box((-D / 2 + t / 2, 0, H / 2), (t, W - 2 * t, H), "wood"),  # back
        ]
        below = zd - hd / 2 - g  # top of the fixed lower front
        if below - t > 1e-3:
            # rail under the drawer and a fixed lower front (the other, dummy drawers)
            body.append(box((0, 0, below - t / 2), (D - 2 * t, W - 2 * t, t), "wood"))
            body.append(box((D / 2 - t / 2, 0, (t + below) / 2),
                            (t, W - 2 * t, below - t), "front"))
        if plinth_height > 1e-4:
            body.append(box((0, 0, -plinth_height / 2), (D, W, plinth_height), "wood"))

        # --- drawer (frame: front outer face centre)
        wf = W - 2 * t - 2 * g
        dd = D - 2 * t - 2 * g            # drawer depth, front panel included
        hb = hd - 0.02                     # height of the box walls
        wb = wf - 0.01
        zb = -hd / 2 + hb / 2
        pw = min(self.handle_thickness, 0.015)
        so, L, ht = self.handle_standoff, self.handle_length, self.handle_thickness
        drawer = [
            box((-t / 2, 0, 0), (t, wf, hd), "front"),                               # front
            box((-dd / 2 - t / 2, 0, zb - hb / 2 + t / 2), (dd - t, wb, t), "front"),  # bottom
            box((-dd / 2 - t / 2, wb / 2 - t / 2, zb), (dd - t, t, hb), "front"),      # side
            box((-dd / 2 - t / 2, -wb / 2 + t / 2, zb), (dd - t, t, hb), "front"),     # side
            box((-dd + t / 2, 0, zb), (t, wb - 2 * t, hb), "front"),                 # back
            box((so / 2, L / 2 - pw / 2, 0), (so, pw, pw), "metal"),                 # posts
            box((so / 2, -L / 2 + pw / 2, 0), (so, pw, pw), "metal"),
        ]
        m_handle = min(0.1, 0.2 * self.drawer_mass)
        m_drawer = max(self.drawer_mass - m_handle, 1e-3)
        hx = self.handle_offset[0]
        rpy_h = f"{-np.pi / 2:.9f} 0 0"
        urdf = f"""<?xml version="1.0"?>
<robot name="{name}">
  {wood}{front}{metal}
  <link name="body">
    {inertial(20.0, (0, 0, H / 2), (D, W, H))}
    {''.join(body)}
  </link>
  <link name="drawer">
    {inertial(m_drawer, (-dd / 2, 0, 0), (dd, wf, hd))}
    {''.join(drawer)}
  </link>
  <link name="handle">
    {inertial(m_handle, (0, 0, 0), (ht, ht, L))}
    {box((0, 0, 0), (ht, ht, L), "metal")}
  </link>
  <link name="handle_rest">
    {inertial(0.001, (0, 0, 0), (0.01, 0.01, 0.01))}
  </link>
  <joint name="drawer_joint" type="prismatic">
    <parent link="body"/><child link="drawer"/>
    <origin xyz="{D / 2:.6f} 0 {zd:.6f}" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="0" upper="{self.drawer_travel:.6f}" effort="1000" velocity="2"/>
  </joint>
  <joint name="handle_joint" type="fixed">
    <parent link="drawer"/><child link="handle"/>
    <origin xyz="{hx:.6f} 0 0" rpy="{rpy_h}"/>
  </joint>
  <joint name="handle_rest_joint" type="fixed">
    <parent link="body"/><child link="handle_rest"/>
    <origin xyz="{D / 2 + hx:.6f} 0 {zd:.6f}" rpy="{rpy_h}"/>
  </joint>
</robot>
"""
        return urdf


def buildable_class(kb, obj: str) -> bool:
    """Whether the simulation has a model for the class of the KB object ``obj`` (today:
    chests of drawers, :meth:`ChestModel.from_kb`)."""
    from rdflib import RDF

    from ontology.kb import RH

    return (RH[obj], RDF.type, RH.ChestOfDrawers) in kb.graph


def scene_name_of(kb, obj: str) -> str:
    """``rh:sceneName`` of the KB object ``obj``: the frame prefix of its links (``chest``)."""
    from ontology.kb import RH

    name = kb.graph.value(RH[obj], RH.sceneName)
    if name is None:
        raise UnbuildableObjectError(f"{obj}: no rh:sceneName in the knowledge base")
    return str(name)


class _ChestReader:
    """Reads one chest of drawers from an (inferred) KB graph; see :meth:`ChestModel.from_kb`."""

    def __init__(self, graph, obj: str):
        from rdflib import RDF

        from ontology.kb import RH

        self.g, self.RH, self.RDF, self.obj = graph, RH, RDF, obj
        self.iri = RH[obj]
        if (self.iri, RDF.type, RH.Object) not in graph:
            known = sorted(self.local(s) for s in set(graph.subjects(RDF.type, RH.Object)))
            raise UnbuildableObjectError(f"unknown object {obj!r}; known: {', '.join(known)}")
        if (self.iri, RDF.type, RH.ChestOfDrawers) not in graph:
            raise UnbuildableObjectError(
                f"{obj}: no simulation model for rh:{self.local(self.object_class())} yet "
                "(the simulation builds rh:ChestOfDrawers objects only)")

    def local(self, node) -> str:
        s, ns = str(node), str(self.RH)
        return s[len(ns):] if s.startswith(ns) else s

    def object_class(self):
        """The most specific named class of the object below rh:Object (rh:Printer)."""
        from rdflib import OWL, RDFS

        g, RH = self.g, self.RH
        supers = {t: set(g.transitive_objects(t, RDFS.subClassOf))
                  for t in g.objects(self.iri, self.RDF.type)}
        named = [t for t, up in supers.items() if RH.Object in up
                 and (t, OWL.equivalentClass, None) not in g]  # not PullOpenable & co.
        return max(named, key=lambda t: (len(supers[t]), str(t))) if named else RH.Object

    def fail(self, message: str):
        raise UnbuildableObjectError(f"{self.obj}: {message}")

    def only(self, items, what: str):
        items = sorted(set(items), key=str)
        if len(items) != 1:
            names = ", ".join(f"rh:{self.local(i)}" for i in items) or "none"
            self.fail(f"the simulation builds exactly one {what}; the KB has {len(items)} ({names})")
        return items[0]

    def number(self, node, prop: str) -> float:
        v = self.g.value(node, self.RH[prop])
        if v is None:
            self.fail(f"rh:{self.local(node)} has no rh:{prop}; the simulation needs it")
        try:
            return float(v.toPython())
        except (TypeError, ValueError):
            self.fail(f"rh:{self.local(node)} rh:{prop} {v!r} is not a number")

    def model(self, cls) -> "ChestModel":
        g, RH, RDF = self.g, self.RH, self.RDF
        links = set(g.objects(self.iri, RH.hasLink))
        joints = set(g.objects(self.iri, RH.hasJoint))

        def of_class(c):
            return [x for x in links if (x, RDF.type, c) in g]

        body = self.only(of_class(RH.Body), "body (rh:Body link)")
        drawer = self.only(of_class(RH.Drawer), "drawer (rh:Drawer link)")
        handle = self.only(of_class(RH.Handle), "handle (rh:Handle link)")
        rest = self.only(of_class(RH.ReferenceFrame), "handle rest frame (rh:ReferenceFrame link)")
        slide = self.only([j for j in joints if (j, RDF.type, RH.PrismaticJoint) in g], "prismatic joint")
        fixed = [j for j in joints if (j, RDF.type, RH.FixedJoint) in g]
        handle_joint = self.only([j for j in fixed if g.value(j, RH.childLink) == handle],
                                 "fixed joint holding the handle")
        rest_joint = self.only([j for j in fixed if g.value(j, RH.childLink) == rest],
                               "fixed joint holding the handle rest frame")
        extra = joints - {slide, handle_joint, rest_joint}
        if extra:
            self.fail("the simulation has no counterpart for the joint(s) "
                      + ", ".join(sorted(f"rh:{self.local(j)}" for j in extra)))
        n = self.number  # the mapping of tests/test_ontology.py
        m = cls(width=n(body, "width"), depth=n(body, "depth"), height=n(body, "height"),
                wall=n(body, "wallThickness"), drawer_height=n(drawer, "height"),
                drawer_gap=n(drawer, "clearance"), drawer_travel=n(slide, "upperLimit"),
                drawer_mass=n(drawer, "mass"), drawer_resistance=n(slide, "resistance"),
                handle_length=n(handle, "length"), handle_thickness=n(handle, "thickness"),
                handle_standoff=n(handle, "standoff"), handle_friction=n(handle, "friction"))
        self.check_layout(m, dict(body=body, drawer=drawer, handle=handle, handle_rest=rest),
                          dict(drawer_joint=slide, handle_joint=handle_joint, handle_rest_joint=rest_joint))
        try:
            m.validate()
        except ValueError as e:
            self.fail(f"the simulation cannot build it: {e}")
        return m

    def check_layout(self, m: "ChestModel", links: dict, joints: dict) -> None:
        """The KB's names and joint poses must be the ones the URDF of ``m`` has."""
        g, RH = self.g, self.RH
        problems = []
        for name, link in links.items():
            got = g.value(link, RH.linkName)
            if str(got) != name:
                problems.append(f"rh:{self.local(link)} rh:linkName is {str(got)!r}; the simulation "
                                f"names this link {name!r}")
        for name, joint in joints.items():
            got = g.value(joint, RH.jointName)
            if str(got) != name:
                problems.append(f"rh:{self.local(joint)} rh:jointName is {str(got)!r}; the simulation "
                                f"names this joint {name!r}")
        tree = {"drawer_joint": ("body", "drawer"), "handle_joint": ("drawer", "handle"),
                "handle_rest_joint": ("body", "handle_rest")}
        for name, (parent, child) in tree.items():
            j = joints[name]
            if g.value(j, RH.parentLink) != links[parent] or g.value(j, RH.childLink) != links[child]:
                problems.append(f"rh:{self.local(j)} must join {parent} (parent) to {child} (child)")
        hx, zd, half_pi = m.handle_offset[0], m.drawer_z, -np.pi / 2
        rx = float(m.handle_rest_position[0])
        expected = {
            "drawer_joint": {"x": (m.depth / 2, "depth/2"), "y": (0.0, "0"),
                             "z": (zd, "height - wall - clearance - drawer height/2"),
                             "roll": (0.0, "0"), "pitch": (0.0, "0"), "yaw": (0.0, "0"),
                             "dx": (1.0, "1 (the drawer slides along body x)"), "dy": (0.0, "0"),
                             "dz": (0.0, "0"), "lowerLimit": (0.0, "0 (closed)")},
            "handle_joint": {"x": (hx, "standoff + thickness/2"), "y": (0.0, "0"), "z": (0.0, "0"),
                             "roll": (half_pi, "-pi/2"), "pitch": (0.0, "0"), "yaw": (0.0, "0")},
            "handle_rest_joint": {"x": (rx, "depth/2 + standoff + thickness/2"), "y": (0.0, "0"),
                                  "z": (zd, "height - wall - clearance - drawer height/2"),
                                  "roll": (half_pi, "-pi/2"), "pitch": (0.0, "0"), "yaw": (0.0, "0")},
        }
        for name, values in expected.items():
            j = joints[name]
            for prop, (want, rule) in values.items():
                v = g.value(j, RH[prop])
                got = 0.0 if v is None and prop in ("roll", "pitch", "yaw") else (
                    None if v is None else float(v.toPython()))
                if got is None or abs(got - want) > LAYOUT_TOLERANCE:
                    problems.append(f"rh:{self.local(j)} rh:{prop} is {'missing' if got is None else f'{got:g}'}"
                                    f"; the simulation needs {rule} = {want:.9g}")
        if problems:
            self.fail("its layout differs from the simulation model's: " + "; ".join(problems))


class ChestBody:
    """A loaded chest: body id, link indices, drawer state.

    Attributes
    ----------
    id:
        PyBullet body id.
    model:
        The :class:`ChestModel`.
    position, yaw:
        World position [m] of the ``body`` origin and its yaw [rad] (``body`` x =
        ``(cos yaw, sin yaw, 0)``, the direction the front faces).
    links:
        ``{link name: PyBullet link index}`` (``body`` -> -1).
    drawer_joint:
        Index of ``drawer_joint``.
    """

    def __init__(self, world: World, model: ChestModel, body_id: int, position, yaw: float,
                 plinth_height: float) -> None:
        self.world = world
        self.model = model
        self.id = int(body_id)
        self.position = np.asarray(position, float)
        self.yaw = float(yaw)
        self.plinth_height = float(plinth_height)
        cid = self._cid = world.client
        self.links: Dict[str, int] = {"body": -1}
        self.joints: Dict[str, int] = {}
        for i in range(p.getNumJoints(self.id, physicsClientId=cid)):
            info = p.getJointInfo(self.id, i, physicsClientId=cid)
            self.links[info[12].decode()] = i
            self.joints[info[1].decode()] = i
        self.drawer_joint = self.joints["drawer_joint"]
        p.changeDynamics(self.id, self.links["handle"], lateralFriction=model.handle_friction,
                         physicsClientId=cid)
        self.set_resistance(model.drawer_resistance)

    def link_index(self, name: str) -> int:
        """PyBullet link index of ``body`` / ``drawer`` / ``handle`` / ``handle_rest``."""
        try:
            return self.links[name]
        except KeyError:
            raise KeyError(f"chest has no link {name!r}; links: {sorted(self.links)}") from None

    def drawer_opening(self) -> float:
        """Drawer joint value [m]: 0 closed, > 0 open."""
        return float(p.getJointState(self.id, self.drawer_joint, physicsClientId=self._cid)[0])

    def drawer_velocity(self) -> float:
        """Drawer opening rate [m/s]."""
        return float(p.getJointState(self.id, self.drawer_joint, physicsClientId=self._cid)[1])

    def set_drawer_opening(self, q: float) -> None:
        """Teleport the drawer to opening ``q`` [m] (zero velocity)."""
        p.resetJointState(self.id, self.drawer_joint, float(q), 0.0, physicsClientId=self._cid)

    def set_resistance(self, force: float) -> None:
        """Drawer resistance [N]: a velocity motor with target 0 and this maximum force."""
        self.resistance = float(force)
        p.setJointMotorControl2(self.id, self.drawer_joint, p.VELOCITY_CONTROL,
                                targetVelocity=0.0, force=float(force), physicsClientId=self._cid)

    def link_pose(self, link: str) -> Tuple[np.ndarray, np.ndarray]:
        """World pose ``(pos (3,), R (3,3))`` of the URDF link frame."""
        return _link_pose(self.id, self.link_index(link), self._cid)

    def link_state(self, link: str) -> Tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(pos, R, v_lin, w_ang)`` of the URDF link frame in world [m, -, m/s, rad/s]."""
        return _link_state(self.id, self.link_index(link), self._cid)


def load_chest(world: World, model: Optional[ChestModel] = None, *,
               position: Sequence[float] = (1.0, 0.0, 0.0), yaw: float = np.pi,
               fill_to_ground: bool = True) -> ChestBody:
    """Load ``model`` with a fixed base.

    ``position`` [m] is the world position of the ``body`` origin (carcass bottom centre);
    ``yaw`` [rad] the direction its front faces (default pi: facing -x, toward a robot at
    the origin).  With ``fill_to_ground`` a chest raised above z = 0 gets a plinth down to
    the floor (cosmetic; the chest is fixed anyway).
    """
    model = model or ChestModel()
    plinth = max(0.0, float(position[2])) if fill_to_ground else 0.0
    text = model.to_urdf(plinth_height=plinth)
    fd, path = tempfile.mkstemp(prefix="robohow_chest_", suffix=".urdf")
    try:
        with os.fdopen(fd, "w") as f:
            f.write(text)
        orn = p.getQuaternionFromEuler([0.0, 0.0, float(yaw)])
        body = world.load_urdf(path, position=position, orientation=orn, fixed_base=True,
                               flags=p.URDF_USE_INERTIA_FROM_FILE)
    finally:
        os.unlink(path)
    return ChestBody(world, model, body, position, yaw, plinth)
