"""Furniture models written out as knowledge-base Turtle from a few dimensions.

The short YAML forms of ``robohow kb add`` (a chest of drawers, a cupboard with a hinged
door; read by :mod:`ontology.short_form`) and the shipped chest of ``objects.ttl`` are made here:
the links with their geometry (``rh:BoxShape``), the joints with their origins, limits and
resistance, and the geometric features that the tasks bind.  The simulation builds any
object from that model alone (``sim/articulated.py``); nothing here is needed to run it.

All arithmetic is exact (``decimal.Decimal`` on the YAML's digits), so that a derived origin
is written ``0.268``, not ``0.26799999999999996``.

Frames (the object conventions of VOCABULARY.md):

* ``body``: origin at the centre of the carcass' bottom face, x out of the front, z up;
* a drawer: origin at the centre of its front's outer face (flush with the carcass front
  when closed), on a prismatic joint along body x (value = opening [m]);
* a door: origin on its hinge axis at the door's bottom, x out of the door, z up; on a
  revolute joint whose positive rotation swings the door outward (value = opening angle);
* a handle: origin at the centre of the bar, z along the bar, x out of the surface it is
  mounted on; ``<part>_handle_rest`` is fixed to the body where the handle is when closed.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from decimal import Decimal
from typing import Optional, Sequence

__all__ = ["Box", "HandleSpec", "DrawerSpec", "DoorSpec", "BodySpec", "chest_turtle", "cupboard_turtle",
           "file_header", "HALF_PI"]

HALF_PI = "1.5707963267948966"  # pi/2 as written in objects.ttl (the handle frames' roll)
ZERO = Decimal(0)
TWO = Decimal(2)
WOOD = "0.62 0.44 0.27 1"
FRONT = "0.75 0.58 0.38 1"
METAL = "0.55 0.56 0.6 1"
POST = Decimal("0.015")  # [m] side of a handle post (at most the bar's thickness)


def _d(x) -> Decimal:
    return x if isinstance(x, Decimal) else Decimal(str(x))


def _n(x: Decimal) -> str:
    """A Turtle decimal (always with a point: xsd:decimal, not xsd:integer)."""
    text = format(x.normalize(), "f") if x != 0 else "0"
    return text if "." in text else text + ".0"


def _text(s: str) -> str:
    from rdflib import Literal

    return Literal(s).n3()


@dataclass(frozen=True)
class Box:
    """A box shape of a link: centre and size (x, y, z) in the link frame, and a colour."""

    centre: tuple
    size: tuple
    colour: str


@dataclass(frozen=True)
class HandleSpec:
    """A bar handle: length, square section, free gap behind it, friction, and where it sits
    on its part (``offset``: along body y for a drawer, from the free edge for a door; ``height``:
    a door handle's height above the door's bottom)."""

    length: Decimal
    thickness: Decimal
    standoff: Decimal
    friction: Decimal
    offset: Decimal = ZERO
    height: Optional[Decimal] = None


@dataclass(frozen=True)
class DrawerSpec:
    name: str
    height: Decimal
    clearance: Decimal
    mass: Decimal
    travel: Decimal
    resistance: Decimal
    handle: HandleSpec


@dataclass(frozen=True)
class DoorSpec:
    hinge: str  # "left" or "right", as one faces the front
    thickness: Decimal
    mass: Decimal
    travel: Decimal  # [rad]
    resistance: Decimal  # [N m]
    handle: HandleSpec
    clearance: Decimal = Decimal("0.004")
    damping: Decimal = ZERO  # [N m s/rad] of the hinge


@dataclass(frozen=True)
class BodySpec:
    width: Decimal
    depth: Decimal
    height: Decimal
    wall: Decimal


@dataclass
class _Writer:
    """Accumulates the Turtle of one object's links, joints and features (their IRIs are
    ``rh:<o>_<key>``)."""

    o: str
    links: list = field(default_factory=list)
    parts: list = field(default_factory=list)
    joints: list = field(default_factory=list)
    features: list = field(default_factory=list)
    text: list = field(default_factory=list)
    shapes: int = 0

    def link(self, key: str, cls: str, link_name: str, boxes: Sequence[Box], *, comment: str = "",
             props: str = "", part: bool = True, has_part: Sequence[str] = ()) -> str:
        iri = f"rh:{self.o}_{key}"
        self.links.append(iri)
        if part:
            self.parts.append(iri) if cls != "Handle" else None
        lines = [f"{iri} a owl:NamedIndividual, rh:{cls} ;"]
        if comment:
            lines.append(f"    rdfs:comment {_text(comment)} ;")
        lines.append(f'    rh:linkName "{link_name}"' + (" ;" if (props or boxes or has_part) else " ."))
        if has_part:
            lines.append("    rh:hasPart " + ", ".join(f"rh:{self.o}_{p}" for p in has_part)
                         + (" ;" if (props or boxes) else " ."))
        if props:
            lines.append(f"    {props}" + (" ;" if boxes else " ."))
        shape_iris = []
        for box in boxes:
            self.shapes += 1
            shape_iris.append(f"rh:{self.o}_shape_{self.shapes}")
        if boxes:
            lines.append("    rh:hasShape " + ", ".join(shape_iris) + " .")
        for s_iri, box in zip(shape_iris, boxes):
            (x, y, z), (sx, sy, sz) = box.centre, box.size
            lines.append(f"{s_iri} a owl:NamedIndividual, rh:BoxShape ; rh:x {_n(x)} ; rh:y {_n(y)} ; rh:z {_n(z)} ; "
                         f"rh:depth {_n(sx)} ; rh:width {_n(sy)} ; rh:height {_n(sz)} ; rh:colour \"{box.colour}\" .")
        self.text.append("\n".join(lines))
        return iri

    def joint(self, key: str, cls: str, joint_name: str, parent: str, child: str, xyz, rpy=(ZERO, ZERO, ZERO),
              *, axis=None, lower=None, upper=None, resistance=None, damping=None, comment: str = "") -> None:
        iri = f"rh:{self.o}_{key}"
        self.joints.append(iri)
        roll, pitch, yaw = (r if isinstance(r, str) else _n(r) for r in rpy)
        lines = [f"{iri} a owl:NamedIndividual, rh:{cls} ;",
                 f'    rh:jointName "{joint_name}" ; rh:parentLink {parent} ; rh:childLink {child} ;',
                 f"    rh:x {_n(xyz[0])} ; rh:y {_n(xyz[1])} ; rh:z {_n(xyz[2])} ; "
                 f"rh:roll {roll} ; rh:pitch {pitch} ; rh:yaw {yaw}"]
        if axis is not None:
            lines[-1] += " ;"
            lines.append(f"    rh:dx {_n(axis[0])} ; rh:dy {_n(axis[1])} ; rh:dz {_n(axis[2])} ; "
                         f"rh:lowerLimit {_n(lower)} ; rh:upperLimit {_n(upper)} ; rh:resistance {_n(resistance)}"
                         + (f" ; rh:damping {_n(damping)}" if damping else ""))
        if comment:
            lines[-1] += " ;"
            lines.append(f"    rdfs:comment {_text(comment)}")
        lines[-1] += " ."
        self.text.append("\n".join(lines))

    def feature(self, key: str, cls: str, role: str, link: str, xyz=None, dxyz=None, comment: str = "",
                part: Optional[str] = None) -> None:
        iri = f"rh:{self.o}_{key}"
        self.features.append(iri)
        parts = [f"{iri} a owl:NamedIndividual, rh:{cls} ;", f"    rh:hasRole rh:{role} ; rh:locatedIn {link}"]
        if part is not None:
            parts[-1] += f" ; rh:ofPart {part}"
        if xyz is not None:
            parts[-1] += f" ; rh:x {_n(xyz[0])} ; rh:y {_n(xyz[1])} ; rh:z {_n(xyz[2])}"
        if dxyz is not None:
            parts[-1] += f" ; rh:dx {_n(dxyz[0])} ; rh:dy {_n(dxyz[1])} ; rh:dz {_n(dxyz[2])}"
        if comment:
            parts[-1] += f" ;\n    rdfs:comment {_text(comment)}"
        self.text.append("\n".join(parts) + " .")

    def handle_features(self, prefix: str, handle: str, rest: Optional[str], part: Optional[str] = None) -> None:
        self.feature(f"{prefix}handle_point", "PointFeature", "HandlePoint", handle, (ZERO,) * 3, part=part)
        self.feature(f"{prefix}handle_axis", "LineFeature", "HandleAxis", handle, (ZERO,) * 3,
                     (ZERO, ZERO, Decimal(1)), part=part)
        self.feature(f"{prefix}handle_normal", "VersorFeature", "HandleNormal", handle, None,
                     (Decimal(1), ZERO, ZERO), part=part)
        if rest is not None:
            self.feature(f"{prefix}handle_rest_point", "PointFeature", "HandleRestPoint", rest, (ZERO,) * 3, part=part)


def file_header(o: str, label: str, source: str) -> str:
    """The header of a layer file holding the object ``o``."""
    origin = " ".join(str(source).split())
    return (f"# {o}: generated by robohow (ontology/furniture.py) from {origin}\n"
            "@prefix rh:   <https://robohow.invalid/ontology#> .\n"
            "@prefix owl:  <http://www.w3.org/2002/07/owl#> .\n"
            "@prefix rdfs: <http://www.w3.org/2000/01/rdf-schema#> .\n"
            "@prefix xsd:  <http://www.w3.org/2001/XMLSchema#> .\n\n"
            f"<https://robohow.invalid/ontology/layer/{o}> a owl:Ontology ;\n"
            "    owl:imports <https://robohow.invalid/ontology> ;\n"
            f"    rdfs:label {_text(label)} .\n\n")


def _header(o: str, cls: str, label: str, description: Optional[str], scene: str, body: BodySpec,
            support: Decimal, source: str) -> str:
    desc = f"    rh:description {_text(description)} ;\n" if description else ""
    sup = f"    rh:supportHeight {_n(support)} ;\n" if support else ""
    return (f"rh:{o} a owl:NamedIndividual, rh:{cls} ;\n"
            f"    rdfs:label {_text(label)} ;\n{desc}"
            f"    rh:sceneName {_text(scene)} ;\n{sup}"
            f"    rh:width {_n(body.width)} ; rh:depth {_n(body.depth)} ; rh:height {_n(body.height)} ;\n")


def _object_lists(w: _Writer, default_part: Optional[str] = None) -> str:
    return (f"    rh:rootLink rh:{w.o}_body ;\n"
            + (f"    rh:defaultPart {default_part} ;\n" if default_part else "") +
            f"    rh:hasLink {', '.join(w.links)} ;\n"
            f"    rh:hasPart {', '.join(w.parts)} ;\n"
            f"    rh:hasJoint {', '.join(w.joints)} ;\n"
            f"    rh:hasFeature {', '.join(w.features)} .\n")


def _carcass(b: BodySpec, *, front_open: bool = True) -> list[Box]:
    W, D, H, t = b.width, b.depth, b.height, b.wall
    return [Box((ZERO, ZERO, t / TWO), (D, W, t), WOOD),                          # bottom
            Box((ZERO, ZERO, H - t / TWO), (D, W, t), WOOD),                      # top
            Box((ZERO, W / TWO - t / TWO, H / TWO), (D, t, H), WOOD),             # left side (+y)
            Box((ZERO, -W / TWO + t / TWO, H / TWO), (D, t, H), WOOD),            # right side
            Box((-D / TWO + t / TWO, ZERO, H / TWO), (t, W - 2 * t, H), WOOD)]    # back


def chest_turtle(o: str, *, cls: str = "ChestOfDrawers", label: str, description: Optional[str] = None,
                 scene: str, body: BodySpec, drawers: Sequence[DrawerSpec], support: Decimal = ZERO,
                 source: str = "", single_names: bool = True, iri_prefix: Optional[str] = None,
                 target: Optional[str] = None) -> str:
    """A chest of drawers: ``drawers`` stacked from the top, a rail under each, a fixed lower
    front below the last.  With one drawer and ``single_names`` its links are ``drawer``,
    ``handle``, ``handle_rest`` (the shipped chest's names); else ``<name>_drawer``, ...
    Every drawer has its own features (HandlePoint, ... of its handle); with several they are
    ``rh:ofPart`` their drawer and the ``target`` one (default: the first) is the object's
    ``rh:defaultPart``.  The parts' IRIs are ``rh:<iri_prefix>_<part>`` (default: the
    object's name)."""
    W, D, H, t = body.width, body.depth, body.height, body.wall
    w = _Writer(iri_prefix or o)
    body_boxes = _carcass(body)
    z_top = H - t
    placed = []
    for d in drawers:
        z = z_top - d.clearance - d.height / TWO
        below = z - d.height / TWO - d.clearance
        placed.append((d, z))
        z_top = below - t
    last_below = placed[-1][1] - placed[-1][0].height / TWO - placed[-1][0].clearance
    for d, z in placed:
        below = z - d.height / TWO - d.clearance
        if below - t > Decimal("0.001"):
            body_boxes.append(Box((ZERO, ZERO, below - t / TWO), (D - 2 * t, W - 2 * t, t), WOOD))  # rail
    if last_below - t > Decimal("0.001"):
        body_boxes.append(Box((D / TWO - t / TWO, ZERO, (t + last_below) / TWO),
                              (t, W - 2 * t, last_below - t), FRONT))  # fixed lower front
    body_iri = w.link("body", "Body", "body", body_boxes,
                      comment="The carcass. Origin at the centre of its bottom face, x out of the front face (front at x = depth/2), z up.",
                      props=f"rh:width {_n(W)} ; rh:depth {_n(D)} ; rh:height {_n(H)} ; rh:wallThickness {_n(t)}")
    single = single_names and len(drawers) == 1
    target = target or drawers[0].name
    default_part = None
    for d, z in placed:
        pre = "" if single else f"{d.name}_"
        part = None if len(drawers) == 1 else f"rh:{w.o}_{pre}drawer"
        if d.name == target and part is not None:
            default_part = part
        h = d.handle
        wf = W - 2 * t - 2 * d.clearance
        dd = D - 2 * t - 2 * d.clearance
        hb = d.height - Decimal("0.02")
        wb = wf - Decimal("0.01")
        zb = -d.height / TWO + hb / TWO
        pw = min(h.thickness, POST)
        y = h.offset
        boxes = [Box((-t / TWO, ZERO, ZERO), (t, wf, d.height), FRONT),
                 Box((-dd / TWO - t / TWO, ZERO, zb - hb / TWO + t / TWO), (dd - t, wb, t), FRONT),
                 Box((-dd / TWO - t / TWO, wb / TWO - t / TWO, zb), (dd - t, t, hb), FRONT),
                 Box((-dd / TWO - t / TWO, -wb / TWO + t / TWO, zb), (dd - t, t, hb), FRONT),
                 Box((-dd + t / TWO, ZERO, zb), (t, wb - 2 * t, hb), FRONT),
                 Box((h.standoff / TWO, y + h.length / TWO - pw / TWO, ZERO), (h.standoff, pw, pw), METAL),
                 Box((h.standoff / TWO, y - h.length / TWO + pw / TWO, ZERO), (h.standoff, pw, pw), METAL)]
        m_handle = min(Decimal("0.1"), d.mass / 5)
        drawer = w.link(f"{pre}drawer", "Drawer", f"{pre}drawer", boxes,
                        comment=f"The {d.name} drawer. Origin at the centre of its front's outer face (flush with the carcass front when closed).",
                        props=f"rh:height {_n(d.height)} ; rh:clearance {_n(d.clearance)} ; rh:mass {_n(d.mass - m_handle)}",
                        has_part=[f"{pre}handle"])
        handle = w.link(f"{pre}handle", "Handle", f"{pre}handle",
                        [Box((ZERO,) * 3, (h.thickness, h.thickness, h.length), METAL)],
                        comment="The bar handle: origin at the centre of the bar, z along the bar (body +y), x out of the drawer front (body +x), y = z x x (body -z).",
                        props=f"rh:length {_n(h.length)} ; rh:thickness {_n(h.thickness)} ; rh:standoff {_n(h.standoff)} ; "
                              f"rh:friction {_n(h.friction)} ; rh:mass {_n(m_handle)}")
        rest = w.link(f"{pre}handle_rest", "ReferenceFrame", f"{pre}handle_rest", [], part=False,
                      comment="Fixed to the body where the handle frame is when the drawer is closed; x is the opening direction.")
        hx = h.standoff + h.thickness / TWO
        w.joint(f"{pre}drawer_joint", "PrismaticJoint", f"{pre}drawer_joint", body_iri, drawer, (D / TWO, ZERO, z),
                axis=(Decimal(1), ZERO, ZERO), lower=ZERO, upper=d.travel, resistance=d.resistance,
                comment="Value = opening [m]; origin = (depth/2, 0, the drawer front's centre height).")
        w.joint(f"{pre}handle_joint", "FixedJoint", f"{pre}handle_joint", drawer, handle, (hx, y, ZERO),
                (f"-{HALF_PI}", ZERO, ZERO), comment="origin x = standoff + thickness/2.")
        w.joint(f"{pre}handle_rest_joint", "FixedJoint", f"{pre}handle_rest_joint", body_iri, rest,
                (D / TWO + hx, y, z), (f"-{HALF_PI}", ZERO, ZERO))
        w.handle_features(pre, handle, rest, part)
        w.feature(f"{pre}opening_axis", "LineFeature", "OpeningAxis", rest, (ZERO,) * 3, (Decimal(1), ZERO, ZERO),
                  part=part)
        w.feature(f"{pre}drawer_front", "PlaneFeature", "FrontPlane", drawer, (ZERO,) * 3, (Decimal(1), ZERO, ZERO),
                  part=part)
    if len(drawers) > 1 and default_part is None:
        raise ValueError(f"target: {target!r} is not one of the drawers ({', '.join(d.name for d in drawers)})")
    head = _header(o, cls, label, description, scene, body, support, source)
    return head + _object_lists(w, default_part) + "\n" + "\n".join(w.text) + "\n"


def cupboard_turtle(o: str, *, cls: str = "Cabinet", label: str, description: Optional[str] = None,
                    scene: str, body: BodySpec, door: DoorSpec, support: Decimal = ZERO, source: str = "",
                    iri_prefix: Optional[str] = None) -> str:
    """A cupboard: an open carcass and a door over its front on a vertical hinge at its left or
    right edge (as one faces it), with a vertical bar handle near the free edge."""
    W, D, H, t = body.width, body.depth, body.height, body.wall
    w = _Writer(iri_prefix or o)
    body_iri = w.link("body", "Body", "body", _carcass(body),
                      comment="The carcass (open at the front). Origin at the centre of its bottom face, x out of the front, z up.",
                      props=f"rh:width {_n(W)} ; rh:depth {_n(D)} ; rh:height {_n(H)} ; rh:wallThickness {_n(t)}")
    if door.hinge not in ("left", "right"):
        raise ValueError(f"door.hinge: {door.hinge!r} is neither left nor right")
    # facing the front (looking along body -x) the viewer's left is body -y
    side = Decimal(-1) if door.hinge == "left" else Decimal(1)  # y of the hinge edge
    toward = -side  # from the hinge toward the free edge (body y)
    wd = W - door.clearance  # door width
    hd = H - door.clearance
    h = door.handle
    hz = h.height if h.height is not None else hd / TWO
    handle_y = toward * (wd - h.offset)
    door_iri = w.link("door", "Door", "door",
                      [Box((door.thickness / TWO, toward * wd / TWO, hd / TWO), (door.thickness, wd, hd), FRONT),
                       Box((door.thickness + h.standoff / TWO, handle_y, hz + h.length / TWO - POST / TWO),
                           (h.standoff, POST, POST), METAL),
                       Box((door.thickness + h.standoff / TWO, handle_y, hz - h.length / TWO + POST / TWO),
                           (h.standoff, POST, POST), METAL)],
                      comment=f"The door, hinged at its {door.hinge} edge. Origin on the hinge axis at the door's bottom, x out of the door, z up.",
                      props=f"rh:width {_n(wd)} ; rh:height {_n(hd)} ; rh:thickness {_n(door.thickness)} ; rh:mass {_n(door.mass)}",
                      has_part=["handle"])
    handle = w.link("handle", "Handle", "handle", [Box((ZERO,) * 3, (h.thickness, h.thickness, h.length), METAL)],
                    comment="A vertical bar handle near the free edge: origin at the centre of the bar, z along the bar (up), x out of the door.",
                    props=f"rh:length {_n(h.length)} ; rh:thickness {_n(h.thickness)} ; rh:standoff {_n(h.standoff)} ; "
                          f"rh:friction {_n(h.friction)} ; rh:mass 0.05")
    hinge = (D / TWO, side * W / TWO, door.clearance / TWO)
    axis_z = Decimal(-1) if door.hinge == "left" else Decimal(1)  # a positive angle swings the door out
    w.joint("door_joint", "RevoluteJoint", "door_joint", body_iri, door_iri, hinge,
            axis=(ZERO, ZERO, axis_z), lower=ZERO, upper=door.travel, resistance=door.resistance, damping=door.damping,
            comment="Value = opening angle [rad]; a positive angle swings the free edge out of the front.")
    hx = door.thickness + h.standoff + h.thickness / TWO
    w.joint("handle_joint", "FixedJoint", "handle_joint", door_iri, handle, (hx, handle_y, hz))
    w.handle_features("", handle, None)
    w.feature("hinge_axis", "LineFeature", "HingeAxis", body_iri, hinge, (ZERO, ZERO, axis_z))
    w.feature("hinge_lever", "VersorFeature", "HingeLever", body_iri, None, (ZERO, toward, ZERO),
              comment="From the hinge toward the handle along the closed door.")
    w.feature("door_front", "PlaneFeature", "FrontPlane", door_iri, (door.thickness, toward * wd / TWO, hd / TWO),
              (Decimal(1), ZERO, ZERO))
    w.feature("door_plane", "PlaneFeature", "DoorPlane", door_iri, (ZERO, toward * wd / TWO, hd / TWO),
              (Decimal(1), ZERO, ZERO))
    w.feature("door_rest_plane", "PlaneFeature", "DoorRestPlane", body_iri,
              (hinge[0], hinge[1] + toward * wd / TWO, hd / TWO), (Decimal(1), ZERO, ZERO))
    head = _header(o, cls, label, description, scene, body, support, source)
    return head + _object_lists(w) + "\n" + "\n".join(w.text) + "\n"
