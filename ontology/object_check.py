"""The structural check of a new object's description (:func:`check_object_graph`), before
``robohow kb add`` gives it to HermiT (:mod:`ontology.extension`)."""
from __future__ import annotations

import re
from collections import defaultdict

from rdflib import OWL, RDF, Graph, URIRef
from rdflib.term import Node

from .graph_check import _DXYZ, _XYZ, GraphChecker
from .kb import RH, KnowledgeBase

__all__ = ["check_object_graph", "RESERVED_SCENE_NAMES", "JOINT_TYPES", "FEATURE_TYPES"]

RESERVED_SCENE_NAMES = ("robot", "world")  # frame prefixes the task language already uses

_OBJECT_NAME = re.compile(r"[a-z][a-z0-9_]*\Z")
_IDENTIFIER = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")

ORPHAN_KINDS = (("link", RH.Link, "rh:hasLink"), ("joint", RH.Joint, "rh:hasJoint"),
                ("feature", RH.GeometricFeature, "rh:hasFeature"))
JOINT_TYPES = (RH.FixedJoint, RH.PrismaticJoint, RH.RevoluteJoint)
FEATURE_TYPES = (RH.PointFeature, RH.VersorFeature, RH.LineFeature, RH.PlaneFeature)
# coordinates each feature type needs, and what its direction is called in messages
_FEATURE_COORDS = {RH.PointFeature: (_XYZ, None), RH.VersorFeature: (_DXYZ, "a versor"),
                   RH.LineFeature: (_XYZ + _DXYZ, "a line direction"),
                   RH.PlaneFeature: (_XYZ + _DXYZ, "a plane normal")}


def check_object_graph(new: Graph, base: KnowledgeBase) -> list[str]:
    """The structural problems of the objects described in ``new``, one message each.

    ``base`` is the knowledge base the file is added to (shipped files + layer, reasoned):
    its graph gives the vocabulary (classes, roles, property ranges), the names already
    taken, and the feature roles the tasks need (``rh:requiresRole``, inferred).  An
    empty list means the file may go to HermiT.  The rules:

    * at least one ``rh:Object``, named ``rh:<lower_case>``; every subject of the file new
      to the knowledge base (a file adds, it does not edit); no unknown classes;
    * ``rh:sceneName``: one, an identifier, not ``robot``/``world``, not another object's;
    * ``rh:rootLink`` among ``rh:hasLink``; each link of a link class, with a ``rh:linkName``
      unique within the object; links, joints and features described in the file and
      listed by their object;
    * joints: exactly one of ``rh:PrismaticJoint``/``rh:RevoluteJoint``/``rh:FixedJoint``,
      a unique ``rh:jointName``, parent and child among the object's links, an origin
      (x y z; rpy default 0); movable ones a unit axis and ``lowerLimit < upperLimit``;
      the joints make a tree rooted at the root link;
    * features: one feature type, one known ``rh:FeatureRole``, ``rh:locatedIn`` a link of
      the object, the coordinates the type needs, unit directions (within 1e-6); at most
      one feature per role, and exactly one for every role that the tasks for the object's
      class need (tasks whose ``rh:defaultObject`` is of that class or a superclass of it;
      roles that the task's ``rh:usesObject`` objects play excepted);
    * literals in the declared range of their property (numbers ``xsd:decimal``, not
      ``2e-1``), IRIs for object properties.
    """
    return ObjectChecker(new, base.graph).run()



class ObjectChecker(GraphChecker):
    """One pass of :func:`check_object_graph` over a new graph ``g`` against ``base``."""

    def __init__(self, g: Graph, base: Graph):
        super().__init__(g, base)
        self.roles = {r for gr in (base, g) for r in gr.subjects(RDF.type, RH.FeatureRole)}

    # --- the checks ----------------------------------------------------------------------
    def run(self) -> list[str]:
        objects = self.individuals_of(RH.Object)
        self.literals()
        self.new_names(objects, "object", self.parts)
        if not objects:
            self.err("the file describes no rh:Object (an individual whose class is rh:Object "
                     "or a subclass, such as rh:ChestOfDrawers)")
        owned: set[Node] = set()
        scene_names: dict[str, Node] = {str(n): o for o, n in self.base.subject_objects(RH.sceneName)}
        for obj in objects:
            owned |= self.check_object(obj, scene_names)
        self.unknown_classes(skip=owned)
        if objects:  # without one, every part is an orphan: the message above says it all
            self.orphans(owned | set(objects), ORPHAN_KINDS, "object")
        return self.result()

    def parts(self, obj: Node) -> set[Node]:
        """The links (and their shapes), joints and features the new graph lists for ``obj``."""
        out = {v for p in (RH.hasLink, RH.rootLink, RH.hasJoint, RH.hasFeature)
               for v in self.g.objects(obj, p)}
        return out | {s for link in self.g.objects(obj, RH.hasLink) for s in self.g.objects(link, RH.hasShape)}


    def check_object(self, obj: URIRef, scene_names: dict[str, Node]) -> set[Node]:
        """Check one object; return its links, joints and features."""
        name = self.short(obj)
        if not str(obj).startswith(str(RH)) or not _OBJECT_NAME.match(str(obj)[len(str(RH)):]):
            self.err(f"{name}: an object's name must be rh:<lower_case_name> (a-z, 0-9, _), "
                     "the name used on the command line")
        scene = self.one(obj, RH.sceneName)
        if scene is not None:
            s = str(scene)
            if not _IDENTIFIER.match(s):
                self.err(f"{name}: rh:sceneName {s!r} is not an identifier (letters, digits, _)")
            elif s in RESERVED_SCENE_NAMES:
                self.err(f"{name}: rh:sceneName {s!r} is reserved (task programs use "
                         f"{'/'.join(RESERVED_SCENE_NAMES)} frames)")
            elif s in scene_names and scene_names[s] != obj:
                self.err(f"{name}: rh:sceneName {s!r} is already used by {self.short(scene_names[s])}")
            else:
                scene_names[s] = obj

        links = self.members(obj, "link", RH.hasLink, RH.rootLink)
        joints = self.members(obj, "joint", RH.hasJoint)
        features = self.members(obj, "feature", RH.hasFeature)
        if not links:
            self.err(f"{name}: no links (rh:hasLink)")
        root = self.one(obj, RH.rootLink)
        if root is not None and root not in set(self.g.objects(obj, RH.hasLink)):
            self.err(f"{name}: its rh:rootLink {self.short(root)} is not among its rh:hasLink")
        for holder in sorted({obj, *links}, key=str):
            for part in self.g.objects(holder, RH.hasPart):
                if part not in links:
                    self.err(f"{self.short(holder)}: rh:hasPart {self.short(part)} is not a link "
                             f"of {name} (rh:hasLink)")

        self.check_links(obj, links)
        children = self.check_joints(obj, links, joints)
        if root is not None:
            self.check_tree(obj, root, links, children)
        self.check_features(obj, links, features)
        self.required_roles(obj, features)
        return links | joints | features

    def members(self, obj: URIRef, kind: str, *props: URIRef) -> set[Node]:
        """The object's links / joints / features that this file describes (others reported)."""
        out = set()
        for m in sorted({m for p in props for m in self.g.objects(obj, p)}, key=str):
            if (m, RDF.type, None) in self.g:
                out.add(m)
            else:
                self.err(f"{self.short(m)}: listed as a {kind} of {self.short(obj)} but not "
                         "described in this file (it needs at least its class)")
        return out

    def check_links(self, obj: URIRef, links: set[Node]) -> None:
        names: dict[str, Node] = {}
        for link in sorted(links, key=str):
            if not (self.is_a(link, RH.ObjectPart) or self.is_a(link, RH.ReferenceFrame)):
                self.err(f"{self.short(link)}: a link needs a link class, a subclass of rh:ObjectPart "
                         "(rh:Body, rh:Drawer, rh:Handle, ...) or rh:ReferenceFrame")
            ln = self.one(link, RH.linkName)
            if ln is None:
                continue
            s = str(ln)
            if not _IDENTIFIER.match(s):
                self.err(f"{self.short(link)}: rh:linkName {s!r} is not an identifier (letters, digits, _)")
            elif s in names:
                self.err(f"{self.short(link)}: rh:linkName {s!r} is also the name of "
                         f"{self.short(names[s])}; link names must be unique within {self.short(obj)}")
            else:
                names[s] = link

    def check_joints(self, obj: URIRef, links: set[Node], joints: set[Node]) -> dict[Node, list[Node]]:
        """Check the joints; return ``{child link: [joints]}`` for the tree check."""
        children: dict[Node, list[Node]] = defaultdict(list)
        names: dict[str, Node] = {}
        for joint in sorted(joints, key=str):
            j = self.short(joint)
            kinds = self.kinds(joint, "joint", JOINT_TYPES, RH.Joint)
            jn = self.one(joint, RH.jointName)
            if jn is not None:
                if str(jn) in names:
                    self.err(f"{j}: rh:jointName {str(jn)!r} is also the name of "
                             f"{self.short(names[str(jn)])}; joint names must be unique within "
                             f"{self.short(obj)}")
                names[str(jn)] = joint
            parent, child = self.one(joint, RH.parentLink), self.one(joint, RH.childLink)
            for role, link in (("parent", parent), ("child", child)):
                if link is not None and link not in links:
                    self.err(f"{j}: its {role} link {self.short(link)} is not a link of {self.short(obj)}")
            if parent is not None and parent == child:
                self.err(f"{j}: parent and child are the same link {self.short(parent)}")
            if child is not None:
                children[child].append(joint)
            for p in _XYZ:
                self.number(joint, p)
            for p in (RH.roll, RH.pitch, RH.yaw):
                self.number(joint, p, required=False)  # URDF default: 0
            if kinds and kinds <= {RH.PrismaticJoint, RH.RevoluteJoint}:
                self.unit_vector(joint, "a joint axis")
                lo, hi = self.number(joint, RH.lowerLimit), self.number(joint, RH.upperLimit)
                if lo is not None and hi is not None and not lo < hi:
                    self.err(f"{j}: rh:lowerLimit {lo:g} must be less than rh:upperLimit {hi:g}")
                self.number(joint, RH.resistance, required=False)
        return children

    def check_tree(self, obj: URIRef, root: Node, links: set[Node],
                   children: dict[Node, list[Node]]) -> None:
        """The joints make a tree over the links, rooted at the root link."""
        ok = True
        for link in sorted(links, key=str):
            parents = children.get(link, [])
            if link == root and parents:
                self.err(f"{self.short(link)}: the root link of {self.short(obj)} is the child of "
                         f"{self.shorts(parents)}; the root has no parent joint")
                ok = False
            elif link != root and len(parents) != 1:
                held = f"{len(parents)} joints ({self.shorts(parents)})" if parents else "no joint"
                self.err(f"{self.short(link)}: the child of {held}; every link but the root "
                         "needs exactly one joint from its parent")
                ok = False
        if not ok:
            return
        reached, todo = {root}, [root]
        edges = defaultdict(list)
        for child in links - {root}:
            edges[self.g.value(children[child][0], RH.parentLink)].append(child)
        while todo:
            for c in edges.get(todo.pop(), ()):
                if c not in reached:
                    reached.add(c)
                    todo.append(c)
        for link in sorted(links - reached, key=str):
            self.err(f"{self.short(link)}: not connected to the root link {self.short(root)} by joints")

    def check_features(self, obj: URIRef, links: set[Node], features: set[Node]) -> None:
        for feature in sorted(features, key=str):
            f = self.short(feature)
            kinds = self.kinds(feature, "feature", FEATURE_TYPES, RH.GeometricFeature)
            role = self.one(feature, RH.hasRole)
            if role is not None and role not in self.roles:
                self.err(f"{f}: rh:hasRole {self.short(role)} is not a known rh:FeatureRole"
                         f"{self.did_you_mean(role, self.roles)}")
            where = self.one(feature, RH.locatedIn)
            if where is not None and where not in links:
                self.err(f"{f}: rh:locatedIn {self.short(where)} is not a link of {self.short(obj)}")
            if len(kinds) == 1:
                (kind,) = kinds
                coords, direction = _FEATURE_COORDS[kind]
                for p in coords:
                    if direction is None or p not in _DXYZ:
                        self.number(feature, p)
                if direction is not None:
                    self.unit_vector(feature, direction)

    def required_roles(self, obj: URIRef, features: set[Node]) -> None:
        """One feature per role (per part, for features rh:ofPart a part of the object), and
        every role the tasks for the object's class need (for its rh:defaultPart)."""
        players: dict[tuple, list[Node]] = defaultdict(list)
        parts = set(self.g.objects(obj, RH.hasLink))
        default = self.one(obj, RH.defaultPart, required=False)
        if default is not None and default not in parts:
            self.err(f"{self.short(obj)}: rh:defaultPart {self.short(default)} is not a part of it")
        for feature in features:
            part = self.one(feature, RH.ofPart, required=False)
            if part is not None and part not in parts:
                self.err(f"{self.short(feature)}: rh:ofPart {self.short(part)} is not a part of {self.short(obj)}")
            for role in self.g.objects(feature, RH.hasRole):
                players[(role, part)].append(feature)
        owned = {part for (_, part) in players if part is not None}
        if owned and default is None:
            self.err(f"{self.short(obj)}: its features belong to parts ({self.shorts(owned)}): "
                     "give it an rh:defaultPart, the one tasks act on")
        for (role, part), fs in sorted(players.items(), key=lambda kv: (str(kv[0][0]), str(kv[0][1]))):
            if len(fs) > 1:
                where = f" of {self.short(part)}" if part is not None else ""
                self.err(f"{self.short(obj)}: {len(fs)} features{where} play {self.short(role)} "
                         f"({self.shorts(fs)}); an object has at most one feature per role (and part)")
        bound = {role for (role, part) in players if part in (None, default)}
        for role, task, cls in self.needed_roles(obj):
            if role not in bound:
                self.err(f"{self.short(obj)}: no feature plays {self.short(role)}, which "
                         f"{self.short(task)} needs (the task for {self.short(cls)} objects)")

    def needed_roles(self, obj: URIRef) -> list[tuple[Node, Node, Node]]:
        """``(role, task, class)``: feature roles of the tasks whose default object has the
        new object's class (or a superclass of it), less those the task's other objects play."""
        b, out = self.base, []
        for task, default in sorted(b.subject_objects(RH.defaultObject), key=str):
            for cls in self.specific_classes(default):
                if not self.is_a(obj, cls):
                    continue
                others = {b.value(f, RH.hasRole) for o in b.objects(task, RH.usesObject)
                          for f in b.objects(o, RH.hasFeature)}
                for role in sorted(set(b.objects(task, RH.requiresRole)), key=str):
                    if (role, RDF.type, RH.FeatureRole) in b and role not in others:
                        out.append((role, task, cls))
        return list(dict.fromkeys(out))

    def specific_classes(self, individual: Node) -> list[Node]:
        """The most specific named, non-defined object classes of a base individual
        (``rh:ChestOfDrawers`` for the chest, not ``rh:Furniture`` nor ``rh:PullOpenable``)."""
        types = {t for t in self.base.objects(individual, RDF.type)
                 if isinstance(t, URIRef) and RH.Object in self.up(t) and t != RH.Object
                 and (t, OWL.equivalentClass, None) not in self.base}
        return sorted((t for t in types if not any(u != t and t in self.up(u) for u in types)), key=str)
