"""A robot's URDF as the simulation and the controller need it: joints by name, the chain of
joints between two links, and derived copies for PyBullet.

:class:`Urdf` reads a URDF with ElementTree (no pinocchio, no PyBullet): every joint with
its type, parent and child link, limits, effort, velocity and mimic tag.  :meth:`Urdf.chain`
gives the movable joints from one link to another (an arm is described in the knowledge
base by its root and tip links).

:func:`derived_urdf` writes a copy that PyBullet loads as the platform needs it:

* mesh paths made absolute (``package://example-robot-data/robots/...`` becomes a path in
  example-robot-data's robots directory, relative paths become paths next to the URDF),
  so the copy can live anywhere;
* for a wheeled base, three *virtual joints* in front of the root link: prismatic x,
  prismatic y (world axes) and a continuous yaw, from a new fixed root ``world_anchor``.
  PyBullet then moves the base by velocity motors on them and the base stops at walls
  (measured: a teleported base passes through walls, a base driven free on its wheels tips
  over);
* for a foot, a box collision shape (the knowledge base's footprint) in place of its mesh,
  whose contacts touch the floor at 2-4 points only.

The copies are cached by content under ``$XDG_CACHE_HOME/robohow/urdf``.
"""
from __future__ import annotations

import hashlib
import os
import tempfile
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping, Optional, Sequence

__all__ = ["Urdf", "UrdfJoint", "UrdfError", "derived_urdf", "VIRTUAL_BASE_JOINTS", "FootBox"]

#: PyBullet joints of a wheeled base in the derived URDF (x, y in world axes; yaw)
VIRTUAL_BASE_JOINTS = ("base_virtual_x", "base_virtual_y", "base_virtual_yaw")
MOVABLE = ("revolute", "continuous", "prismatic")


def _joint(j: ET.Element) -> UrdfJoint:
    limit, mimic = j.find("limit"), j.find("mimic")
    get = (lambda key, default: float(limit.get(key, default))) if limit is not None else (lambda k, d: d)
    return UrdfJoint(
        name=j.get("name"), type=j.get("type"), parent=j.find("parent").get("link"),
        child=j.find("child").get("link"),
        lower=get("lower", 0.0), upper=get("upper", 0.0), effort=get("effort", 0.0),
        velocity=get("velocity", 0.0),
        mimic=(mimic.get("joint"), float(mimic.get("multiplier", 1.0)), float(mimic.get("offset", 0.0)))
        if mimic is not None else None)


class UrdfError(ValueError):
    """A URDF that cannot be read, or a link or joint it does not have."""


@dataclass(frozen=True)
class UrdfJoint:
    name: str
    type: str  # revolute, continuous, prismatic, fixed, floating, planar
    parent: str
    child: str
    lower: float
    upper: float
    effort: float
    velocity: float
    mimic: Optional[tuple[str, float, float]] = None  # (master, multiplier, offset)

    @property
    def movable(self) -> bool:
        return self.type in MOVABLE


class Urdf:
    """The joints and links of one URDF file (see the module docstring)."""

    _cache: dict[str, "Urdf"] = {}

    def __init__(self, path: str | os.PathLike):
        self.path = str(path)
        try:
            self.root_element = ET.parse(self.path).getroot()
        except (OSError, ET.ParseError) as exc:
            raise UrdfError(f"cannot read the URDF {self.path}: {exc}") from None
        self.links = [l.get("name") for l in self.root_element.findall("link")]
        self.links_without_inertial = tuple(l.get("name") for l in self.root_element.findall("link")
                                            if l.find("inertial") is None)
        self.joints: dict[str, UrdfJoint] = {}
        for j in self.root_element.findall("joint"):
            try:
                self.joints[j.get("name")] = _joint(j)
            except (AttributeError, TypeError, ValueError) as exc:  # a missing element, a non-number
                raise UrdfError(f"{self.path}: joint {j.get('name')!r} is malformed ({exc})") from None
        self._joint_of_child = {j.child: j for j in self.joints.values()}
        children = set(self._joint_of_child)
        roots = [l for l in self.links if l not in children]
        if len(roots) != 1:
            raise UrdfError(f"{self.path}: expected one root link, found {roots}")
        self.root_link = roots[0]
        for link in self.links:  # every link hangs from the root (no cycle: chain() terminates)
            seen = set()
            while link != self.root_link:
                if link in seen or link not in self._joint_of_child:
                    raise UrdfError(f"{self.path}: link {link!r} is not connected to the root {self.root_link!r}")
                seen.add(link)
                link = self._joint_of_child[link].parent

    @classmethod
    def read(cls, path: str | os.PathLike) -> "Urdf":
        """The parsed URDF, once per path and process."""
        key = os.path.realpath(path)
        if key not in cls._cache:
            cls._cache[key] = cls(key)
        return cls._cache[key]

    def joint(self, name: str) -> UrdfJoint:
        try:
            return self.joints[name]
        except KeyError:
            raise UrdfError(f"{self.path} has no joint {name!r}") from None

    def has_link(self, name: str) -> bool:
        return name in self._joint_of_child or name == self.root_link

    def chain(self, root: str, tip: str) -> list[str]:
        """The movable joints from link ``root`` to link ``tip``, root first."""
        for link in (root, tip):
            if not self.has_link(link):
                raise UrdfError(f"{self.path} has no link {link!r}")
        out, link = [], tip
        while link != root:
            j = self._joint_of_child.get(link)
            if j is None:
                raise UrdfError(f"link {tip!r} is not below {root!r} in {self.path}")
            if j.movable:
                out.append(j.name)
            link = j.parent
        return out[::-1]

    def movable_joints(self) -> list[str]:
        return [n for n, j in self.joints.items() if j.movable]


@dataclass(frozen=True)
class FootBox:
    """A box collision shape for a foot: put on ``link`` (the sole's link) at ``xyz`` with
    ``size``; the collision shapes of ``replaces`` (the ankle link) are removed."""

    link: str
    xyz: tuple[float, float, float]
    size: tuple[float, float, float]
    replaces: str


def _absolute_meshes(root: ET.Element, urdf_dir: Path, erd_robots: Optional[str]) -> None:
    for mesh in root.iter("mesh"):
        name = mesh.get("filename", "")
        if name.startswith("package://example-robot-data/robots/") and erd_robots:
            mesh.set("filename", os.path.join(erd_robots, name[len("package://example-robot-data/robots/"):]))
        elif name.startswith("package://"):
            # a ROS package: look for it above the URDF (example-robot-data's layout)
            rel = name[len("package://"):]
            for parent in (urdf_dir, *urdf_dir.parents):
                if (parent / rel).exists():
                    mesh.set("filename", str(parent / rel))
                    break
                if (parent / rel.split("/", 1)[-1]).exists():
                    mesh.set("filename", str(parent / rel.split("/", 1)[-1]))
                    break
        elif name and not os.path.isabs(name):
            mesh.set("filename", str(urdf_dir / name))


def _virtual_base(root: ET.Element, base_link: str) -> None:
    """Prismatic x, prismatic y and continuous yaw from a fixed ``world_anchor`` to the base."""
    def link(name: str) -> ET.Element:
        el = ET.Element("link", name=name)
        inertial = ET.SubElement(el, "inertial")
        ET.SubElement(inertial, "mass", value="0.01")
        ET.SubElement(inertial, "inertia", ixx="1e-5", ixy="0", ixz="0", iyy="1e-5", iyz="0", izz="1e-5")
        return el

    def joint(name: str, kind: str, parent: str, child: str, axis: str) -> ET.Element:
        el = ET.Element("joint", name=name, type=kind)
        ET.SubElement(el, "parent", link=parent)
        ET.SubElement(el, "child", link=child)
        ET.SubElement(el, "origin", xyz="0 0 0", rpy="0 0 0")
        ET.SubElement(el, "axis", xyz=axis)
        if kind == "prismatic":
            ET.SubElement(el, "limit", lower="-1000", upper="1000", effort="100000", velocity="10")
        else:
            ET.SubElement(el, "limit", effort="100000", velocity="10")
        return el

    x, y, yaw = VIRTUAL_BASE_JOINTS
    new = [link("world_anchor"), link("base_virtual_x_link"), link("base_virtual_y_link"),
           joint(x, "prismatic", "world_anchor", "base_virtual_x_link", "1 0 0"),
           joint(y, "prismatic", "base_virtual_x_link", "base_virtual_y_link", "0 1 0"),
           joint(yaw, "continuous", "base_virtual_y_link", base_link, "0 0 1")]
    for i, el in enumerate(new):
        root.insert(i, el)


def _foot_box(root: ET.Element, box: FootBox) -> None:
    for link in root.findall("link"):
        if link.get("name") == box.replaces:
            for c in link.findall("collision"):
                link.remove(c)
    for link in root.findall("link"):
        if link.get("name") == box.link:
            col = ET.SubElement(link, "collision")
            ET.SubElement(col, "origin", xyz=" ".join(f"{v:.6f}" for v in box.xyz), rpy="0 0 0")
            geo = ET.SubElement(col, "geometry")
            ET.SubElement(geo, "box", size=" ".join(f"{v:.6f}" for v in box.size))
            if link.find("inertial") is None:  # PyBullet gives a link without one a mass of 1 kg
                inertial = ET.SubElement(link, "inertial")
                ET.SubElement(inertial, "mass", value="0.001")
                ET.SubElement(inertial, "inertia", ixx="1e-7", ixy="0", ixz="0", iyy="1e-7", iyz="0", izz="1e-7")
            return
    raise UrdfError(f"no link {box.link!r} for a foot box")


def derived_urdf(path: str, *, erd_robots: Optional[str], virtual_base: bool = False,
                 feet: Sequence[FootBox] = ()) -> str:
    """The path of a copy of ``path`` for PyBullet (see the module docstring)."""
    src = Path(path)
    text = src.read_bytes()
    key = hashlib.sha256(text + repr((str(src.parent), erd_robots, virtual_base, tuple(feet))).encode()).hexdigest()[:24]
    cache = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "robohow" / "urdf"
    target = cache / f"{src.stem}-{key}.urdf"
    if target.is_file():
        return str(target)
    root = ET.fromstring(text)
    _absolute_meshes(root, src.parent, erd_robots)
    if virtual_base:
        _virtual_base(root, Urdf.read(path).root_link)
    for box in feet:
        _foot_box(root, box)
    cache.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{src.stem}-", suffix=".urdf", dir=cache)
    with os.fdopen(fd, "wb") as f:
        f.write(ET.tostring(root, encoding="utf-8", xml_declaration=True))
    os.replace(tmp, target)
    return str(target)


def parse_pairs(text: str, what: str, arity: int = 2) -> list[tuple]:
    """``"a 1.0, b 2.0"`` -> ``[("a", 1.0), ("b", 2.0)]`` (names then numbers, comma-separated);
    raises ValueError naming ``what`` for a malformed entry."""
    out = []
    for item in (p.strip() for p in text.split(",")):
        if not item:
            continue
        parts = item.split()
        if len(parts) != arity:
            raise ValueError(f"{what}: {item!r} is not {arity} space-separated fields")
        try:
            values = [float(v) for v in parts[1:]]
        except ValueError:
            raise ValueError(f"{what}: {item!r} has a value that is not a number") from None
        out.append((parts[0], *values))
    return out


def parse_numbers(text: str, what: str) -> list[tuple[float, float]]:
    """``"0 0, 0.04 0.08"`` -> ``[(0.0, 0.0), (0.04, 0.08)]``."""
    out = []
    for item in (p.strip() for p in text.split(",")):
        if not item:
            continue
        try:
            a, b = (float(v) for v in item.split())
        except ValueError:
            raise ValueError(f"{what}: {item!r} is not two numbers") from None
        out.append((a, b))
    return out


def mapping_of(pairs: Sequence[tuple]) -> Mapping[str, float]:
    return {p[0]: p[1] for p in pairs}
