"""The short YAML form of a robot for ``robohow kb add`` (:func:`platform_turtle`).

The form is the knowledge base's own vocabulary in YAML: every key is a property of
``ontology/robohow.ttl`` written in snake case (``max_opening`` is ``rh:maxOpening``,
``chain_root`` is ``rh:chainRoot``), so a property the ontology gains is usable here with
no change to this module.  Values: numbers become ``xsd:decimal`` (the YAML's digits),
strings ``xsd:string``, names (the values of object properties) ``rh:`` individuals;
lists of names or links become one space-separated string (``left_pad_links``), a
``{joint: value}`` mapping or a list of rows becomes the ``"a 1, b 2"`` pairs the
platform properties use (``home_posture``, ``joint_force_limits``, ``mimic_joints``,
``opening_table``).  Four keys are structured::

    robot: tiago_pro                  # the name (--robot); IRIs rh:tiago_pro_<part>
    label: PAL Robotics TIAGo Pro     # optional; description: ... too
    control_framework: robohow_qp
    simulation_model: tiago_pro       # example-robot-data (else urdf_path is absolute)
    urdf_path: tiago_pro_description/robots/tiago_pro.urdf
    base_link_name: base_footprint
    home_posture: {torso_lift_joint: 0.35, arm_right_1_joint: -1.929}
    components:                       # rh:hasComponent: name + class + its properties,
      - {name: right_arm, class: Arm, dof: 7, chain_root: torso_lift_link, chain_tip: gripper_right_base_link}
      - {name: base, class: MobileBase}
      - ros_navigation                # or a component the knowledge base has, by name
    frames:                           # rh:hasFrame: the generic frame (robot/tool) ...
      tool: {parent_link_name: gripper_right_base_link, z: 0.15, yaw: 3.141592653589793}
      left_sole: {parent_link_name: left_sole_link, footprint: {x: 0, y: 0, z: 0.01, depth: 0.2, width: 0.1, height: 0.02}}
    reach_region: {x: 0.78, y: -0.15, z: 0.818, depth: 0.12, width: 0.16, height: 0.06}

The Turtle written is checked like any platform file (:mod:`ontology.platform_check`);
this module reports only what it cannot translate: unknown keys (with the nearest
property), values of the wrong shape.
"""
from __future__ import annotations

import difflib
import math
import re
from decimal import Decimal
from functools import lru_cache
from pathlib import Path
from typing import Optional

from rdflib import OWL, RDF, RDFS, XSD, Graph, Literal, URIRef

from .kb import RH

__all__ = ["platform_turtle", "PlatformFormError", "is_platform_form"]

_NAME = re.compile(r"[a-z][a-z0-9_]*\Z")
_CLASS = re.compile(r"[A-Z][A-Za-z0-9]*\Z")
_STRUCTURED = ("robot", "components", "frames", "reach_region", "base_footprint", "label")


class PlatformFormError(ValueError):
    """The YAML cannot be translated; ``errors``: one message per problem, naming the key."""

    def __init__(self, errors: list[str]):
        self.errors = list(errors)
        super().__init__("; ".join(self.errors))


def is_platform_form(data: dict) -> bool:
    """A robot's short form (its top key is ``robot``), not furniture's (``object``)."""
    return "robot" in data and "object" not in data


@lru_cache(maxsize=1)
def _vocabulary() -> tuple[dict[str, URIRef], frozenset, frozenset, dict]:
    """snake_case key -> rh: property of the shipped vocabulary; its object properties; its
    classes; the declared ranges."""
    g = Graph().parse(str(Path(__file__).with_name("robohow.ttl")), format="turtle")
    props: dict[str, URIRef] = {}
    objects = set()
    for kind in (OWL.DatatypeProperty, OWL.ObjectProperty):
        for p in g.subjects(RDF.type, kind):
            if isinstance(p, URIRef) and str(p).startswith(str(RH)):
                local = str(p)[len(str(RH)):]
                props[re.sub(r"(?<!^)([A-Z])", r"_\1", local).lower()] = p
                if kind == OWL.ObjectProperty:
                    objects.add(p)
    classes = frozenset(c for c in g.subjects(RDF.type, OWL.Class) if isinstance(c, URIRef))
    ranges = {p: r for p, r in g.subject_objects(RDFS.range) if isinstance(r, URIRef)}
    return props, frozenset(objects), classes, ranges


def platform_turtle(data: dict, *, source: str) -> str:
    """The Turtle of a robot's short YAML form (module docstring); raises
    :class:`PlatformFormError` listing every key it cannot translate."""
    return _Writer(source).robot(data)


def _brief(value) -> str:
    from controller.documents import brief

    return brief(value)


class _Writer:
    def __init__(self, source: str):
        self.source = source
        self.props, self.object_props, self.classes, self.ranges = _vocabulary()
        self.g = Graph()
        self.g.bind("rh", RH)
        self.g.bind("owl", OWL)
        self.g.bind("rdfs", RDFS)
        self.errors: list[str] = []

    def robot(self, data: dict) -> str:
        name = data.get("robot")
        if not isinstance(name, str) or not _NAME.match(name):
            raise PlatformFormError([f"robot: must be a lower-case name (a-z, 0-9, _), not {_brief(name)}"])
        robot = RH[name]
        self.individual(robot, RH.Platform)
        if "label" in data:
            if not isinstance(data["label"], str):
                self.errors.append(f"label: must be text, not {_brief(data['label'])}")
            else:
                self.g.add((robot, RDFS.label, Literal(data["label"])))
        components = data.get("components", [])
        if not isinstance(components, list):
            self.errors.append(f"components: must be a list, not {_brief(components)}")
            components = []
        for i, c in enumerate(components):
            self.component(robot, name, c, f"components[{i}]")
        frames = data.get("frames", {})
        if not isinstance(frames, dict):
            self.errors.append(f"frames: must be a mapping (generic frame: its properties), not {_brief(frames)}")
            frames = {}
        for alias, spec in frames.items():
            self.frame(robot, name, alias, spec)
        if "reach_region" in data:
            region = RH[f"{name}_reach"]
            self.region(region, data["reach_region"], "reach_region")
            self.g.add((robot, RH.reachRegion, region))
        if "base_footprint" in data:
            region = RH[f"{name}_base_footprint"]
            self.region(region, data["base_footprint"], "base_footprint")
            self.g.add((robot, RH.baseFootprint, region))
        self.properties(robot, {k: v for k, v in data.items() if k not in _STRUCTURED}, "")
        if self.errors:
            raise PlatformFormError(self.errors)
        text = self.g.serialize(format="turtle")
        return f"# {name}: generated by robohow (ontology/platform_form.py) from {self.source}\n" + text

    # ------------------------------------------------------------------ parts
    def individual(self, node: URIRef, cls: URIRef) -> None:
        self.g.add((node, RDF.type, OWL.NamedIndividual))
        self.g.add((node, RDF.type, cls))

    def component(self, robot: URIRef, name: str, spec, where: str) -> None:
        if isinstance(spec, str):  # a shared component of the knowledge base
            if not _NAME.match(spec):
                self.errors.append(f"{where}: {spec!r} is not a component name")
                return
            self.g.add((robot, RH.hasComponent, RH[spec]))
            return
        if not isinstance(spec, dict):
            self.errors.append(f"{where}: must be a mapping (name, class, properties) or a name, not {_brief(spec)}")
            return
        part, cls = spec.get("name"), spec.get("class")
        if not isinstance(part, str) or not _NAME.match(part):
            self.errors.append(f"{where}.name: must be a lower-case name, not {_brief(part)}")
            return
        if not isinstance(cls, str) or not _CLASS.match(cls):
            self.errors.append(f"{where}.class: must be a class name (Arm, ParallelGripper, ...), not {_brief(cls)}")
            return
        node = RH[f"{name}_{part}"]
        self.individual(node, RH[cls])
        if RH[cls] not in self.classes:
            close = difflib.get_close_matches(cls, [str(c)[len(str(RH)):] for c in self.classes], n=1)
            self.errors.append(f"{where}.class: {cls} is not a class of the knowledge base"
                               + (f"; did you mean {close[0]}?" if close else ""))
        self.g.add((robot, RH.hasComponent, node))
        self.properties(node, {k: v for k, v in spec.items() if k not in ("name", "class")}, f"{where}.")

    def frame(self, robot: URIRef, name: str, alias, spec) -> None:
        where = f"frames.{alias}"
        if not isinstance(alias, str) or not _NAME.match(alias):
            self.errors.append(f"frames: {_brief(alias)} is not a generic frame name (tool, hand, left_sole, ...)")
            return
        if not isinstance(spec, dict):
            self.errors.append(f"{where}: must be a mapping (parent_link_name, x, y, z, roll, pitch, yaw), "
                               f"not {_brief(spec)}")
            return
        node = RH[f"{name}_{alias}_frame"]
        self.individual(node, RH.RobotFrame)
        self.g.add((node, RH.aliasOf, RH[f"robot_{alias}"]))
        self.g.add((robot, RH.hasFrame, node))
        rest = dict(spec)
        if "footprint" in rest:
            box = RH[f"{name}_{alias}_footprint"]
            self.region(box, rest.pop("footprint"), f"{where}.footprint")
            self.g.add((node, RH.footprint, box))
        self.properties(node, rest, f"{where}.")

    def region(self, node: URIRef, spec, where: str) -> None:
        if not isinstance(spec, dict):
            self.errors.append(f"{where}: must be a mapping (x, y, z, depth, width, height), not {_brief(spec)}")
            return
        self.individual(node, RH.Region)
        self.properties(node, spec, f"{where}.")

    # ------------------------------------------------------------------ values
    def properties(self, node: URIRef, spec: dict, where: str) -> None:
        for key, value in spec.items():
            prop = self.props.get(key) if isinstance(key, str) else None
            if prop is None:
                close = difflib.get_close_matches(str(key), list(self.props), n=1)
                self.errors.append(f"{where}{key}: unknown key (not a property of the knowledge base)"
                                   + (f"; did you mean {where}{close[0]}?" if close else ""))
                continue
            values = value if isinstance(value, list) and prop in self.object_props else [value]
            for v in values:
                term = self.term(prop, v, f"{where}{key}")
                if term is not None:
                    self.g.add((node, prop, term))

    def term(self, prop: URIRef, value, where: str) -> Optional[object]:
        if prop in self.object_props:
            if isinstance(value, str) and _NAME.match(value):
                return RH[value]
            self.errors.append(f"{where}: must be the name of an individual (or a list of them), not {_brief(value)}")
            return None
        if isinstance(value, bool):
            return Literal(value)
        if isinstance(value, (int, float)):
            if self.ranges.get(prop) == XSD.integer:
                if isinstance(value, int) or (math.isfinite(value) and value == int(value)):
                    return Literal(int(value), datatype=XSD.integer)
                self.errors.append(f"{where}: must be a whole number, not {_brief(value)}")
                return None
            return self.number(value, where)
        if isinstance(value, str):
            return Literal(value)
        if isinstance(value, dict):  # {joint: value or [values]} -> "joint v, joint v"
            rows = [[k, *(v if isinstance(v, list) else [v])] for k, v in value.items()]
            return self.rows(rows, where)
        if isinstance(value, list):
            if all(isinstance(v, list) for v in value):  # rows -> "a b, c d"
                return self.rows(value, where)
            if all(isinstance(v, str) for v in value):  # links -> "a b"
                return Literal(" ".join(value))
        self.errors.append(f"{where}: cannot be written as a value: {_brief(value)}")
        return None

    def number(self, value, where: str) -> Optional[Literal]:
        if not math.isfinite(value):
            self.errors.append(f"{where}: must be a finite number, not {_brief(value)}")
            return None
        return Literal(Decimal(repr(value)) if isinstance(value, float) else Decimal(value), datatype=XSD.decimal)

    def rows(self, rows: list, where: str) -> Optional[Literal]:
        out = []
        for row in rows:
            if not all(isinstance(x, (str, int, float)) and not isinstance(x, bool) for x in row):
                self.errors.append(f"{where}: each entry must be names and numbers, not {_brief(row)}")
                return None
            if any(isinstance(x, float) and not math.isfinite(x) for x in row):
                self.errors.append(f"{where}: {_brief(row)} has a number that is not finite")
                return None
            out.append(" ".join(repr(x) if isinstance(x, float) else str(x) for x in row))
        return Literal(", ".join(out))
