"""The structural check of a new robot's description (:func:`check_platform_graph`), before
``robohow kb add`` gives it to HermiT (:mod:`ontology.extension`).

A platform file describes one or more ``rh:Platform`` individuals with their components,
generic frames and regions (VOCABULARY.md, "Platform models").  What the simulation needs of
the model (the URDF exists, its links and joints are those named) is checked after HermiT,
on the reasoned knowledge base, by reading the model as a run would
(:meth:`sim.platform.PlatformModel.from_kb`, the command line's last check).
"""
from __future__ import annotations

import os
import re

from rdflib import RDF, Graph, URIRef
from rdflib.term import Node

from .graph_check import GraphChecker
from .kb import RH, KnowledgeBase

__all__ = ["check_platform_graph"]

_ROBOT_NAME = re.compile(r"[a-z][a-z0-9_]*\Z")
_REGION_SIZES = (RH.depth, RH.width, RH.height)
ORPHAN_KINDS = (("component", RH.Component, "rh:hasComponent"), ("frame", RH.RobotFrame, "rh:hasFrame"),
                ("region", RH.Region, "rh:reachRegion, rh:baseFootprint or rh:footprint"))


def check_platform_graph(new: Graph, base: KnowledgeBase) -> list[str]:
    """The structural problems of the robots described in ``new``, one message each.

    ``base`` is the knowledge base the file is added to (shipped files + layer, reasoned).
    An empty list means the file may go to HermiT.  The rules:

    * at least one ``rh:Platform``, named ``rh:<lower_case>``; every subject of the file
      new to the knowledge base; no unknown classes; literals in their declared ranges;
    * one ``rh:controlFramework``, a known ``rh:ControlFramework``;
    * every ``rh:hasComponent`` a ``rh:Component``: described in the file with a component
      class (``rh:Arm``, ``rh:ParallelGripper``, ``rh:MobileBase``, ...), or a shipped one
      shared with other robots (``rh:ros_navigation``);
    * every ``rh:hasFrame`` described in the file: a ``rh:RobotFrame``, ``rh:aliasOf`` a
      known generic frame (``rh:robot_tool``, ...), with a ``rh:parentLinkName``; no two
      frames of a robot alias the same generic frame;
    * ``rh:reachRegion``, ``rh:baseFootprint`` and ``rh:footprint``: a ``rh:Region`` described in the file, its
      centre (x y z) and positive sizes (depth width height);
    * ``rh:hasSafetyTemplate``: known ``rh:ConstraintTemplate`` individuals;
    * a simulation model has both ``rh:urdfPath`` and ``rh:baseLinkName``; the path is
      inside example-robot-data when ``rh:simulationModel`` is given, else absolute;
    * components, frames and regions belong to a robot of the file.
    """
    return PlatformChecker(new, base.graph).run()


class PlatformChecker(GraphChecker):
    """One pass of :func:`check_platform_graph` over a new graph ``g`` against ``base``."""

    def run(self) -> list[str]:
        robots = self.individuals_of(RH.Platform)
        self.literals()
        self.new_names(robots, "robot", self.parts)
        if not robots:
            self.err("the file describes no rh:Platform (an individual of class rh:Platform)")
        owned: set[Node] = set()
        for robot in robots:
            owned |= self.check_robot(robot)
        self.unknown_classes(skip=set())
        if robots:
            self.orphans(owned | set(robots), ORPHAN_KINDS, "robot")
        return self.result()

    def parts(self, robot: Node) -> set[Node]:
        """The components, frames and regions the new graph describes for ``robot``."""
        out = {c for c in self.g.objects(robot, RH.hasComponent) if (c, RDF.type, None) in self.g}
        frames = set(self.g.objects(robot, RH.hasFrame))
        regions = set(self.g.objects(robot, RH.reachRegion)) | set(self.g.objects(robot, RH.baseFootprint)) | {
            r for f in frames for r in self.g.objects(f, RH.footprint)}
        return out | frames | regions

    def check_robot(self, robot: URIRef) -> set[Node]:
        name = self.short(robot)
        if not str(robot).startswith(str(RH)) or not _ROBOT_NAME.match(str(robot)[len(str(RH)):]):
            self.err(f"{name}: a robot's name must be rh:<lower_case_name> (a-z, 0-9, _), "
                     "the name used on the command line (--robot)")
        framework = self.one(robot, RH.controlFramework)
        if framework is not None and not self.known(framework, RH.ControlFramework):
            self.err(f"{name}: rh:controlFramework {self.short(framework)} is not a known rh:ControlFramework"
                     f"{self.did_you_mean(framework, self.base.subjects(RDF.type, RH.ControlFramework))}")
        for c in sorted(set(self.g.objects(robot, RH.hasComponent)), key=str):
            if not self.known(c, RH.Component):
                described = (c, RDF.type, None) in self.g
                self.err(f"{self.short(c)}: a component of {name} " + (
                    "whose class is not a component class (a subclass of rh:Component: rh:Arm, "
                    "rh:ParallelGripper, rh:MobileBase, rh:ForceTorqueSensor, ...)" if described else
                    "that is neither described in this file nor a component of the knowledge base"))
        for template in sorted(set(self.g.objects(robot, RH.hasSafetyTemplate)), key=str):
            if not self.known(template, RH.ConstraintTemplate):
                self.err(f"{name}: rh:hasSafetyTemplate {self.short(template)} is not a known "
                         "rh:ConstraintTemplate")
        self.check_frames(robot)
        region = self.one(robot, RH.reachRegion, required=False)
        if region is not None:
            self.check_region(region, f"the reach region of {name}")
        footprint = self.one(robot, RH.baseFootprint, required=False)
        if footprint is not None:
            self.check_region(footprint, f"the base footprint of {name}")
        self.check_model(robot)
        return self.parts(robot)

    def known(self, node: Node, cls: URIRef) -> bool:
        """``node`` is a ``cls`` in the file or in the knowledge base."""
        return self.is_a(node, cls) or self.is_a(node, cls, self.base)

    def check_frames(self, robot: URIRef) -> None:
        aliases: dict[Node, Node] = {}
        for frame in sorted(set(self.g.objects(robot, RH.hasFrame)), key=str):
            f = self.short(frame)
            if (frame, RDF.type, None) not in self.g:
                self.err(f"{f}: listed as a frame of {self.short(robot)} but not described in this file")
                continue
            if not self.is_a(frame, RH.RobotFrame):
                self.err(f"{f}: a frame needs the class rh:RobotFrame")
            alias = self.one(frame, RH.aliasOf)
            if alias is not None:
                if not self.is_a(alias, RH.RobotFrameRole, self.base):
                    roles = sorted(self.base.subjects(RDF.type, RH.RobotFrameRole), key=str)
                    self.err(f"{f}: rh:aliasOf {self.short(alias)} is not a generic robot frame "
                             f"(known: {self.shorts(roles)}){self.did_you_mean(alias, roles)}")
                elif alias in aliases:
                    self.err(f"{f}: {self.short(robot)} has two frames for {self.short(alias)} "
                             f"({self.short(aliases[alias])} and {f})")
                else:
                    aliases[alias] = frame
            self.one(frame, RH.parentLinkName)
            for p in (RH.x, RH.y, RH.z, RH.roll, RH.pitch, RH.yaw):
                self.number(frame, p, required=False)
            box = self.one(frame, RH.footprint, required=False)
            if box is not None:
                self.check_region(box, f"the footprint of {f}")

    def check_region(self, region: Node, what: str) -> None:
        r = self.short(region)
        if (region, RDF.type, None) not in self.g or not self.is_a(region, RH.Region):
            self.err(f"{r}: {what} must be described in this file as a rh:Region")
            return
        for p in (RH.x, RH.y, RH.z):
            self.number(region, p)
        for p in _REGION_SIZES:
            v = self.number(region, p)
            if v is not None and not v > 0:
                self.err(f"{r}: {self.short(p)} {v:g} must be positive ({what})")

    def check_model(self, robot: URIRef) -> None:
        """The simulation's model: URDF and base link together; where the URDF is."""
        name = self.short(robot)
        path = self.one(robot, RH.urdfPath, required=False)
        base_link = self.one(robot, RH.baseLinkName, required=False)
        if (path is None) != (base_link is None):
            self.err(f"{name}: a simulation model needs both rh:urdfPath and rh:baseLinkName "
                     "(without both it is for reasoning only)")
        if path is None:
            return
        erd = self.one(robot, RH.simulationModel, required=False)
        if erd is None and not os.path.isabs(str(path)):
            self.err(f"{name}: rh:urdfPath {str(path)!r} must be an absolute path (or, with "
                     "rh:simulationModel, a path inside example-robot-data's robots directory)")
