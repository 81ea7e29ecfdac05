"""The user layer of the knowledge base: new objects added next to the shipped ontology.

``robohow kb add FILE`` (library part: :func:`add_object`) takes the description of a new
object, checks it and stores it as Turtle in the *layer directory*
(:func:`default_layer_dir`).  Every later load of the knowledge base reads the shipped
files plus the layer's ``*.ttl`` files (:func:`layer_files`)::

    kb = KnowledgeBase.load([*SHIPPED_FILES, *layer_files(default_layer_dir())])

A file is accepted only when

1. it parses (Turtle ``.ttl``, RDF/XML ``.owl``/``.rdf``, or the short YAML form below);
2. :func:`check_object_graph` finds no structural problem: the objects have a scene name,
   links, a joint tree, well-formed features with unit directions, and every feature role
   that the tasks for their class need (a new ``rh:ChestOfDrawers`` must offer what
   ``rh:open_drawer`` binds), with new names only;
3. HermiT finds the shipped files + the layer + the new file consistent;
4. HermiT infers nothing new about the shipped individuals, classes and properties with
   the file (:mod:`ontology.shipped_facts`): a layer adds knowledge, it does not change
   what shipped robots can do.  Loading the knowledge base (:func:`load_layered`, every
   command) applies the same rule to the files already in the layer, so that one placed
   there by hand is refused (:class:`LayerError`) with the file named.

Only then is the Turtle written to ``<layer_dir>/<object>.ttl`` (atomically).  A rejected
file raises :class:`ExtensionError` with one plain-English message per problem and leaves
the layer directory exactly as it was (it is not even created).

The short YAML form
-------------------
Furniture in a few lines (:mod:`ontology.furniture` writes its links with their geometry,
joints and features); all lengths in m, masses in kg, forces in N, angles in rad::

    object: bedside_cabinet          # KB name (lower case); IRIs are rh:<object>_body, ...
    class: ChestOfDrawers            # optional (default ChestOfDrawers, Cabinet with a door)
    label: bedside cabinet           # optional (default: the name with spaces)
    description: A small cabinet...  # optional
    scene_name: cabinet              # optional (default: object): frame prefix, cabinet/handle
    support_height: 0.40             # optional: it stands on a stand this high (default: the floor)
    body:   {width: 0.45, depth: 0.35, height: 0.55, wall_thickness: 0.018}
    drawer: {height: 0.12, clearance: 0.004, mass: 1.2, travel: 0.25, resistance: 5.0}
    handle: {length: 0.12, thickness: 0.02, standoff: 0.045, friction: 1.0}

``body``: carcass size along x (depth), y (width), z (height) and plate thickness.
``drawer``: front panel height, gap to the opening, mass (handle included), maximum
opening (the joint's upper limit) and resistance (friction force of the slide).
``handle``: bar length, side of its square section, free gap behind it (fingers go
there), friction coefficient, and optionally ``offset``, its distance from the front's
centre along y (an off-centre handle).  Several drawers, top to bottom, each with its own
handle, and the one tasks act on (its features are the chest's rh:defaultPart's)::

    drawers:
      - {name: top, height: 0.14, clearance: 0.004, mass: 1.5, travel: 0.25, resistance: 6.0,
         handle: {length: 0.14, thickness: 0.02, standoff: 0.045, friction: 1.0}}
      - {name: middle, ...}
    target: middle

A cupboard with a door on a vertical hinge at its left or right edge (as one faces it)
and a vertical bar handle ``offset`` from the free edge, ``height`` above the door's bottom::

    door: {hinge: left, thickness: 0.018, mass: 1.5, travel: 1.9, resistance: 0.3,
           handle: {length: 0.12, thickness: 0.02, standoff: 0.04, friction: 1.0, offset: 0.05}}

Unknown keys, missing keys and wrong types are errors naming the key
(``drawer.travel: missing``), and so are drawers that do not fit in the body.
"""
from __future__ import annotations

import dataclasses
import difflib
import math
import os
import re
import tempfile
from collections import defaultdict
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterable, Iterator, Optional, Sequence

from rdflib import OWL, RDF, RDFS, XSD, Graph, Literal, URIRef
from rdflib.term import Node

from controller.documents import DocumentError, read_text

from .kb import (
    NUMERIC_DATATYPES,
    RH,
    SHIPPED_FILES,
    Document,
    InconsistentKnowledgeBaseError,
    KnowledgeBase,
    KnowledgeBaseError,
    PathLike,
    ReasonerUnavailableError,
    literal_in_range,
)

__all__ = [
    "AddResult",
    "ExtensionError",
    "LayerError",
    "add_object",
    "check_object_graph",
    "default_layer_dir",
    "layer_files",
    "layer_lock",
    "layer_objects",
    "load_layered",
    "remove_object",
    "yaml_to_turtle",
]

UNIT_TOLERANCE = 1e-6           # |norm - 1| allowed for unit vectors
RESERVED_SCENE_NAMES = ("robot", "world")  # frame prefixes the task language already uses

_OBJECT_NAME = re.compile(r"[a-z][a-z0-9_]*\Z")
_IDENTIFIER = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")
_CLASS_NAME = re.compile(r"[A-Z][A-Za-z0-9]*\Z")

JOINT_TYPES = (RH.FixedJoint, RH.PrismaticJoint, RH.RevoluteJoint)
FEATURE_TYPES = (RH.PointFeature, RH.VersorFeature, RH.LineFeature, RH.PlaneFeature)
_XYZ = (RH.x, RH.y, RH.z)
_DXYZ = (RH.dx, RH.dy, RH.dz)
# coordinates each feature type needs, and what its direction is called in messages
_NAMES = Graph(bind_namespaces="none")  # only for its prefixes, to print names short
for _prefix, _ns in (("rh", RH), ("xsd", XSD), ("owl", OWL), ("rdf", RDF), ("rdfs", RDFS)):
    _NAMES.bind(_prefix, _ns)
_FEATURE_COORDS = {RH.PointFeature: (_XYZ, None), RH.VersorFeature: (_DXYZ, "a versor"),
                   RH.LineFeature: (_XYZ + _DXYZ, "a line direction"),
                   RH.PlaneFeature: (_XYZ + _DXYZ, "a plane normal")}


class ExtensionError(KnowledgeBaseError):
    """A file was rejected by :func:`add_object` (or :func:`yaml_to_turtle`).

    Attributes
    ----------
    errors:
        One plain-English message per problem, each naming the key, individual or
        property concerned.
    source:
        The file, when known.
    """

    def __init__(self, errors: Sequence[str], *, source: Optional[str] = None):
        self.errors = list(errors)
        self.source = source
        head = f"{source}: " if source else ""
        if len(self.errors) == 1:
            message = f"{head}rejected: {self.errors[0]}"
        else:
            message = (f"{head}rejected, {len(self.errors)} problems:\n"
                       + "\n".join(f"  - {e}" for e in self.errors))
        super().__init__(message)


class LayerError(KnowledgeBaseError):
    """A file of the user layer changes what the knowledge base infers about shipped
    terms (:mod:`ontology.shipped_facts`): one placed there by hand, since ``kb add``
    refuses such files.  Every command that loads the knowledge base refuses to run on it.

    Attributes
    ----------
    files:
        The layer files responsible (all of them when no single file is).
    changes:
        The plain-English lines of :func:`ontology.shipped_facts.describe_changes`.
    """

    def __init__(self, files: Sequence[Path], changes: Sequence[str], removal: str):
        self.files = list(files)
        self.changes = list(changes)
        which = (f"the user-layer file {self.files[0]}" if len(self.files) == 1 else
                 "the user-layer files " + ", ".join(map(str, self.files)) + " together")
        super().__init__(
            f"{which} would change what the shipped knowledge base infers (a layer may add "
            "knowledge, not change the facts of shipped individuals and classes):\n"
            + "\n".join(f"  - {c}" for c in self.changes) + f"\n{removal}")


@dataclass(frozen=True)
class AddResult:
    """What :func:`add_object` stored.

    Attributes
    ----------
    objects:
        The names of the objects added (``["bedside_cabinet"]``), sorted.
    path:
        The Turtle file written in the layer directory.
    kb:
        The knowledge base reasoned over the shipped files + the layer (new file included).
    """

    objects: list[str]
    path: Path
    kb: KnowledgeBase


# ------------------------------------------------------------------------------------------
# the layer directory
# ------------------------------------------------------------------------------------------
def default_layer_dir() -> Path:
    """``$ROBOHOW_KB``, else ``$XDG_DATA_HOME/robohow/kb``, else ``~/.local/share/robohow/kb``."""
    env = os.environ.get("ROBOHOW_KB")
    if env:
        return Path(env)
    base = os.environ.get("XDG_DATA_HOME") or str(Path.home() / ".local" / "share")
    return Path(base) / "robohow" / "kb"


def layer_files(layer_dir: PathLike) -> list[Path]:
    """The layer's ``*.ttl`` files, sorted by name (empty when the directory does not exist)."""
    d = Path(layer_dir)
    if not d.is_dir():
        return []
    return sorted(p for p in d.glob("*.ttl") if p.is_file() and not p.name.startswith("."))


def load_layered(layer_dir: Optional[PathLike] = None, *, cache_dir: Optional[PathLike] = None,
                 progress: Optional[Callable[[str], None]] = None) -> KnowledgeBase:
    """The knowledge base of the shipped files + the layer's files, reasoned, after
    checking that the layer changes nothing that the shipped files infer (see
    :mod:`ontology.shipped_facts`; the verdict is cached with the inferred graph, so a
    warm load costs one file lookup more).  Raises :class:`LayerError` naming the layer
    file that would change shipped facts and how to remove it, else what
    :meth:`KnowledgeBase.load` raises."""
    layer = Path(layer_dir) if layer_dir is not None else default_layer_dir()
    files = layer_files(layer)
    kb = KnowledgeBase.load([*SHIPPED_FILES, *files], cache_dir=cache_dir, progress=progress)
    if files:
        _check_layer(kb, files, cache_dir=cache_dir, progress=progress)
    return kb


def _check_layer(kb: KnowledgeBase, files: Sequence[Path], *, cache_dir, progress) -> None:
    """Raise :class:`LayerError` when the layer ``files`` (loaded in ``kb``) change shipped
    facts; find the file(s) responsible by loading the shipped files with each alone."""
    from .shipped_facts import describe_changes, record_verdict, shipped_changes, verdict_file

    marker = verdict_file(kb)
    if marker is not None and marker.exists():
        return
    shipped = KnowledgeBase.load(list(SHIPPED_FILES), cache_dir=cache_dir, progress=progress)
    changes = shipped_changes(shipped.graph, kb.graph, [_asserted(f) for f in files])
    if not changes:
        record_verdict(kb)
        return
    culprits, own_changes = [], changes
    if len(files) > 1:
        for f in files:
            try:
                alone = KnowledgeBase.load([*SHIPPED_FILES, f], cache_dir=cache_dir, progress=progress)
            except ReasonerUnavailableError:
                raise
            except KnowledgeBaseError:  # needs another layer file: not the one alone
                continue
            own = shipped_changes(shipped.graph, alone.graph, [_asserted(f)])
            if own:
                culprits.append(f)
                own_changes = own
    if len(culprits) == 1:
        changes = own_changes
    culprits = culprits or list(files)
    raise LayerError(culprits, describe_changes(changes), _removal(culprits))


def _removal(files: Sequence[Path]) -> str:
    """How to remove layer files: ``robohow kb remove NAME`` for a file of one object,
    else deleting the file."""
    ways = []
    for f in files:
        names = sorted(layer_objects([f]))
        ways.append(f"robohow kb remove {names[0]} (or delete {f})" if len(names) == 1 else f"delete {f}")
    return f"to remove {'it' if len(files) == 1 else 'them'}: " + "; ".join(ways)


def _asserted(path: Path) -> Graph:
    """A layer file's own triples (empty when it does not parse: loading said why)."""
    g = Graph()
    try:
        g.parse(str(path), format="turtle")
    except Exception:
        pass
    return g


# ------------------------------------------------------------------------------------------
# the short YAML form
# ------------------------------------------------------------------------------------------
def _yaml_mapping(text: str) -> dict:
    """Parse YAML text into a mapping (within the limits of :mod:`controller.documents`:
    nesting, aliases, duplicate keys); syntax errors name the line and column."""
    from controller.documents import parse_yaml

    try:
        data = parse_yaml(text)
    except DocumentError as e:
        raise ExtensionError([e.problem]) from None
    if not isinstance(data, dict):
        from .furniture import TOP_KEYS

        raise ExtensionError(["not an object description: the YAML must be a mapping with the "
                              f"keys {', '.join(TOP_KEYS)}"])
    return data


def yaml_to_turtle(text: str, *, source: str) -> str:
    """Turn the short YAML description of a piece of furniture (a chest of drawers, a
    cupboard with a hinged door: :func:`ontology.furniture.read_short_form`) into complete
    OWL Turtle with its geometry, joints and features (:mod:`ontology.furniture`), in exact
    decimal arithmetic on the YAML's digits (``0.36 - 0.018 - 0.004 - 0.07`` is written
    ``0.268``).  ``source`` names the file in the header comment and in errors.  Raises
    :class:`ExtensionError` listing every problem of the YAML, each naming its key.
    """
    from .furniture import ShortFormError, short_form_turtle

    try:
        return short_form_turtle(_yaml_mapping(text), source=source)
    except ExtensionError as e:
        raise ExtensionError(e.errors, source=source) from None
    except ShortFormError as e:
        raise ExtensionError(e.errors, source=source) from None


# ------------------------------------------------------------------------------------------
# structural checks
# ------------------------------------------------------------------------------------------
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
    return _Checker(new, base.graph).run()


class _Checker:
    """One pass of :func:`check_object_graph` over a new graph ``g`` against ``base``."""

    def __init__(self, g: Graph, base: Graph):
        self.g, self.base = g, base
        self.errors: list[str] = []
        both = (base, g)
        self.classes = {c for gr in both for c in gr.subjects(RDF.type, OWL.Class)
                        if isinstance(c, URIRef)}
        self.supers: dict[Node, set[Node]] = defaultdict(set)
        for gr in both:
            for c, d in gr.subject_objects(RDFS.subClassOf):
                if isinstance(c, URIRef) and isinstance(d, URIRef):
                    self.supers[c].add(d)
        self.roles = {r for gr in both for r in gr.subjects(RDF.type, RH.FeatureRole)}
        self.ranges = {p: r for p, r in base.subject_objects(RDFS.range) if isinstance(r, URIRef)}
        self.object_props = set(base.subjects(RDF.type, OWL.ObjectProperty))
        self.data_props = set(base.subjects(RDF.type, OWL.DatatypeProperty))
        self._up: dict[Node, set[Node]] = {}

    # --- helpers -------------------------------------------------------------------------
    def err(self, message: str) -> None:
        self.errors.append(message)

    def short(self, node: Node) -> str:
        """``rh:chest_body``, ``xsd:decimal``, ``"2e-1"^^xsd:double``."""
        if isinstance(node, (URIRef, Literal)):
            return node.n3(_NAMES.namespace_manager)
        return str(node)

    def shorts(self, nodes: Iterable[Node]) -> str:
        return ", ".join(sorted(self.short(n) for n in nodes))

    def up(self, c: Node) -> set[Node]:
        """``c`` and all its named superclasses (base + new graph)."""
        if c not in self._up:
            seen, todo = {c}, [c]
            while todo:
                for d in self.supers.get(todo.pop(), ()):
                    if d not in seen:
                        seen.add(d)
                        todo.append(d)
            self._up[c] = seen
        return self._up[c]

    def is_a(self, individual: Node, cls: Node, graph: Optional[Graph] = None) -> bool:
        gr = self.g if graph is None else graph
        return any(cls in self.up(t) for t in gr.objects(individual, RDF.type))

    def one(self, s: Node, p: URIRef, *, required: bool = True) -> Optional[Node]:
        values = sorted(set(self.g.objects(s, p)), key=str)
        if not values:
            if required:
                self.err(f"{self.short(s)}: {self.short(p)} missing")
            return None
        if len(values) > 1:
            self.err(f"{self.short(s)}: {len(values)} values for {self.short(p)} "
                     f"({', '.join(self.short(v) for v in values)}), one expected")
            return None
        return values[0]

    def number(self, s: Node, p: URIRef, *, required: bool = True) -> Optional[float]:
        """The numeric value of ``s p``; ill-typed literals are reported by :meth:`literals`."""
        v = self.one(s, p, required=required)
        if v is None:
            return None
        if isinstance(v, Literal) and v.datatype in NUMERIC_DATATYPES and v.ill_typed is not True:
            return float(v.toPython())
        if p not in self.ranges:  # no declared range: nobody else reports it
            self.err(f"{self.short(s)} {self.short(p)} {self.short(v)}: not a number")
        return None

    def unit_vector(self, s: Node, what: str) -> None:
        """dx dy dz of ``s`` present and of unit norm (``what``: 'a versor', ...)."""
        d = [self.number(s, p) for p in _DXYZ]
        if None in d:
            return
        norm = math.sqrt(sum(c * c for c in d))
        if abs(norm - 1.0) > UNIT_TOLERANCE:
            self.err(f"{self.short(s)}: {what} must have unit norm, this one has norm {norm:.6g} "
                     f"(dx dy dz = {' '.join(f'{c:g}' for c in d)})")

    def did_you_mean(self, node: Node, candidates: Iterable[Node]) -> str:
        names = {self.short(c): c for c in candidates}
        close = difflib.get_close_matches(self.short(node), list(names), n=1, cutoff=0.7)
        return f"; did you mean {close[0]}?" if close else ""

    # --- the checks ----------------------------------------------------------------------
    def run(self) -> list[str]:
        objects = sorted((s for s in set(self.g.subjects(RDF.type, None))
                          if isinstance(s, URIRef) and self.is_a(s, RH.Object)), key=str)
        self.literals()
        self.new_names(objects)
        if not objects:
            self.err("the file describes no rh:Object (an individual whose class is rh:Object "
                     "or a subclass, such as rh:ChestOfDrawers)")
        owned: set[Node] = set()
        scene_names: dict[str, Node] = {str(n): o for o, n in self.base.subject_objects(RH.sceneName)}
        for obj in objects:
            owned |= self.check_object(obj, scene_names)
        self.unknown_classes(skip=owned)
        if objects:  # without one, every part is an orphan: the message above says it all
            self.orphans(owned | set(objects))
        return list(dict.fromkeys(self.errors))  # one message per problem, in order

    def parts(self, obj: Node) -> set[Node]:
        """The links, joints and features the new graph lists for ``obj``."""
        return {v for p in (RH.hasLink, RH.rootLink, RH.hasJoint, RH.hasFeature)
                for v in self.g.objects(obj, p)}

    def literals(self) -> None:
        """Numbers must be xsd:decimal-compatible (and so on: every declared data range)."""
        for s, p, o in sorted(self.g, key=lambda t: tuple(map(str, t))):
            if p in self.object_props and isinstance(o, Literal):
                self.err(f"{self.short(s)} {self.short(p)} {self.short(o)}: must be an IRI "
                         "(rh:name), not a literal")
            if not isinstance(o, Literal) or p not in self.data_props or p not in self.ranges:
                continue
            rng = self.ranges[p]
            if not literal_in_range(o, rng):
                hint = (" (write 0.2, not 2e-1: OWL keeps xsd:double apart from xsd:decimal)"
                        if o.datatype in (XSD.double, XSD.float) and rng == XSD.decimal else "")
                self.err(f"{self.short(s)} {self.short(p)} {self.short(o)}: not an "
                         f"{self.short(rng)}{hint}")

    def new_names(self, objects: list[URIRef]) -> None:
        """Everything the file describes must be new: it adds to the KB, it does not edit it."""
        taken = sorted((s for s in set(self.g.subjects()) if isinstance(s, URIRef)
                        and (s, None, None) in self.base
                        and (s, RDF.type, OWL.Ontology) not in self.g), key=str)
        covered: set[Node] = set()
        for obj in objects:
            if obj in taken:
                self.err(f"{self.short(obj)}: an object of this name is already in the knowledge "
                         "base; pick a new name (or remove the stored file to replace it)")
                covered |= {obj} | self.parts(obj)
        rest = [s for s in taken if s not in covered]
        if rest:
            shown = ", ".join(self.short(s) for s in rest[:6])
            more = f" and {len(rest) - 6} more" if len(rest) > 6 else ""
            self.err(f"{shown}{more}: {'this name is' if len(rest) == 1 else 'these names are'} "
                     "already used in the knowledge base; a new file must use new names")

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

    def kinds(self, node: Node, what: str, known_types: Sequence[Node], generic: Node) -> set[Node]:
        """The types of ``node`` among ``known_types`` (a joint's, a feature's), with an error
        for an unknown type, for none and for more than one."""
        known = self.shorts(known_types)
        n = self.short(node)
        types = set(self.g.objects(node, RDF.type)) - {OWL.NamedIndividual, generic}
        kinds = types & set(known_types)
        for t in sorted(types - kinds, key=str):
            self.err(f"{n}: {what} type {self.short(t)} unknown (known: {known})"
                     f"{self.did_you_mean(t, known_types)}")
        if not types:
            self.err(f"{n}: no {what} type (known: {known})")
        elif len(kinds) > 1:
            self.err(f"{n}: {len(kinds)} {what} types ({self.shorts(kinds)}); a {what} has exactly one")
        return kinds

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

    def unknown_classes(self, *, skip: set[Node]) -> None:
        for s, t in sorted(self.g.subject_objects(RDF.type), key=str):
            if s in skip or not isinstance(t, URIRef):
                continue
            if str(t).startswith((str(OWL), str(RDFS), str(RDF))) or t in self.classes:
                continue
            self.err(f"{self.short(s)}: class {self.short(t)} unknown (not in the knowledge base, "
                     f"not declared in this file){self.did_you_mean(t, self.classes)}")

    def orphans(self, owned: set[Node]) -> None:
        """Links, joints and features must belong to an object (likely a missing rh:has...)."""
        for kind, cls, prop in (("link", RH.Link, "rh:hasLink"), ("joint", RH.Joint, "rh:hasJoint"),
                                ("feature", RH.GeometricFeature, "rh:hasFeature")):
            for s in sorted(set(self.g.subjects(RDF.type, None)), key=str):
                if s not in owned and isinstance(s, URIRef) and self.is_a(s, cls):
                    self.err(f"{self.short(s)}: a {kind} that no object of this file lists ({prop})")


# ------------------------------------------------------------------------------------------
# adding a file to the layer
# ------------------------------------------------------------------------------------------
_TURTLE, _RDFXML, _YAML = (".ttl",), (".owl", ".rdf", ".xml"), (".yaml", ".yml")


def _parse_error(e: Exception) -> str:
    """rdflib's parse errors with their line number when rdflib gives one."""
    lines = getattr(e, "lines", None)  # notation3.BadSyntax: 0-based line
    why = getattr(e, "_why", None)
    if lines is not None and why:
        return f"line {lines + 1}: {why}"
    if hasattr(e, "getLineNumber"):  # SAXParseException (RDF/XML)
        return f"line {e.getLineNumber()}, column {e.getColumnNumber()}: {e.getMessage()}"
    return " ".join(str(e).split())


def _to_turtle(path: Path) -> tuple[str, Graph]:
    """The file as Turtle text, and its graph."""
    suffix = path.suffix.lower()
    if suffix not in _TURTLE + _RDFXML + _YAML:
        raise ExtensionError([f"unsupported file type {path.suffix!r}: use .ttl (Turtle), "
                              ".owl/.rdf (RDF/XML) or .yaml/.yml (the short form)"], source=str(path))
    try:
        text = read_text(path)  # at most 4 MiB (controller.documents)
    except DocumentError as e:
        raise ExtensionError([e.problem], source=str(path)) from None
    if suffix in _YAML:
        text = yaml_to_turtle(text, source=str(path))
    elif suffix in _RDFXML:
        g = Graph()
        try:
            g.parse(data=text, format="xml", publicID=path.resolve().as_uri())
        except Exception as e:  # SAX and rdflib errors
            raise ExtensionError([f"not valid RDF/XML: {_parse_error(e)}"], source=str(path)) from None
        g.bind("rh", RH)
        text = g.serialize(format="turtle")
    g = Graph()
    try:
        g.parse(data=text, format="turtle", publicID=path.resolve().as_uri())
    except Exception as e:  # rdflib raises BadSyntax and others
        raise ExtensionError([f"not valid Turtle: {_parse_error(e)}"], source=str(path)) from None
    return text, g


def _object_names(g: Graph, base: KnowledgeBase) -> list[str]:
    checker = _Checker(g, base.graph)
    return sorted(KnowledgeBase.name(s) for s in set(g.subjects(RDF.type, None))
                  if isinstance(s, URIRef) and checker.is_a(s, RH.Object))


def add_object(path: PathLike, *, layer_dir: Optional[PathLike] = None,
               cache_dir: Optional[PathLike] = None,
               check: Optional[Callable[[KnowledgeBase, list[str]], list[str]]] = None) -> AddResult:
    """Check the object description ``path`` and store it in the user layer.

    ``path``: Turtle (``.ttl``), RDF/XML (``.owl``/``.rdf``) or the short YAML form
    (``.yaml``/``.yml``).  ``layer_dir`` defaults to :func:`default_layer_dir`,
    ``cache_dir`` (HermiT's results) to :func:`ontology.kb.default_cache_dir`.

    The file is parsed, checked by :func:`check_object_graph` against the shipped files +
    the layer, and reasoned over by HermiT together with them (from memory: nothing is
    written for a rejected file); HermiT's facts about shipped terms must not change
    (:mod:`ontology.shipped_facts`).  Only then is its Turtle written to
    ``<layer_dir>/<object>.ttl`` (a temporary file in the same directory, then
    ``os.replace``), under the layer's lock (:func:`layer_lock`); if another change of
    the layer happened during the checks, they are done again under the lock, so that
    two concurrent adds of one name (or of one scene name) cannot both be stored.
    ``check(kb, objects)``, when given, is a last check on the
    reasoned knowledge base with the new objects (the command line makes sure the
    simulation can build them); the problems it returns reject the file too.  Raises
    :class:`ExtensionError` before anything is written (also for a layer path that is not
    a writable directory); :class:`~ontology.kb.ReasonerUnavailableError` without Java,
    :class:`~ontology.kb.KnowledgeBaseError` when the layer's existing files are broken.
    """
    source = Path(path)
    layer = Path(layer_dir) if layer_dir is not None else default_layer_dir()
    problem = _layer_problem(layer)
    if problem:
        raise ExtensionError([problem], source=str(source))
    text, graph = _to_turtle(source)
    # checked first without the lock (a rejected file does not even create the layer),
    # then, if the layer changed meanwhile, again under it: the checks see what is written
    seen = _layer_state(layer)
    kb, names, target = _checked(source, text, graph, layer, cache_dir=cache_dir, check=check)
    with layer_lock(layer):
        if _layer_state(layer) != seen:
            kb, names, target = _checked(source, text, graph, layer, cache_dir=cache_dir, check=check)
        from .shipped_facts import record_verdict

        record_verdict(kb)  # the layer's next load need not compare again
        _write_atomically(target, text)
    # the graph is the one HermiT just produced; only the file list changes
    kb = dataclasses.replace(kb, paths=tuple([*SHIPPED_FILES, *layer_files(layer)]))
    return AddResult(objects=names, path=target, kb=kb)


def _checked(source: Path, text: str, graph: Graph, layer: Path, *, cache_dir,
             check) -> tuple[KnowledgeBase, list[str], Path]:
    """Every check of :func:`add_object` against the layer as it is now; returns the
    reasoned knowledge base with the file, the new objects and the file to write."""
    existing = layer_files(layer)
    base = load_layered(layer, cache_dir=cache_dir)  # LayerError for a hand-placed file

    errors = check_object_graph(graph, base)
    names = _object_names(graph, base)
    target = layer / f"{names[0]}.ttl" if names else None
    if target is not None and target.exists() and not errors:  # e.g. a hand-made layer file
        errors.append(f"{target}: the layer already has a file of this name; remove it first "
                      "to replace it")
    if errors:
        raise ExtensionError(errors, source=str(source))

    candidate = Document(target, text.encode("utf-8"))  # reasoned over from memory
    try:
        kb = KnowledgeBase.load([*SHIPPED_FILES, *existing, candidate], cache_dir=cache_dir)
    except InconsistentKnowledgeBaseError as e:
        causes = e.causes or [str(e).split(": ", 1)[-1]]
        raise ExtensionError([f"HermiT finds the knowledge base inconsistent with this file: {c}"
                              for c in causes], source=str(source)) from None
    except ReasonerUnavailableError:
        raise  # not the file's fault
    except KnowledgeBaseError as e:
        raise ExtensionError([str(e).replace(str(target), str(source))],
                             source=str(source)) from None
    changes = _shipped_changes_of(kb, graph, cache_dir=cache_dir)
    if changes:
        raise ExtensionError(changes, source=str(source))
    if check is not None:
        problems = check(kb, names)
        if problems:
            raise ExtensionError(problems, source=str(source))
    return kb, names, target


LOCK_NAME = ".lock"


@contextmanager
def layer_lock(layer: Path) -> Iterator[None]:
    """Hold the layer's exclusive lock (``fcntl.flock`` on ``<layer>/.lock``, created with
    the layer directory): ``kb add`` and ``kb remove`` change the layer under it, so that
    two concurrent changes are serialised and the second one's checks see the first.
    The lock goes with the process that holds it, however it ends."""
    import fcntl

    layer.mkdir(parents=True, exist_ok=True)
    fd = os.open(layer / LOCK_NAME, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o666)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)  # releases the lock


def _layer_state(layer: Path) -> tuple[tuple[str, bytes], ...]:
    """The layer's files with their contents' digests: equal states mean equal checks."""
    import hashlib

    out = []
    for f in layer_files(layer):
        try:
            out.append((f.name, hashlib.sha256(f.read_bytes()).digest()))
        except OSError:
            out.append((f.name, b""))
    return tuple(out)


def _shipped_changes_of(kb: KnowledgeBase, graph: Graph, *, cache_dir) -> list[str]:
    """What the new file would change of the shipped facts (``kb``: shipped + layer +
    the file; the layer itself was checked), as the lines of an :class:`ExtensionError`."""
    from .shipped_facts import describe_changes, shipped_changes

    shipped = KnowledgeBase.load(list(SHIPPED_FILES), cache_dir=cache_dir)
    changes = shipped_changes(shipped.graph, kb.graph, [graph])
    if not changes:
        return []
    return describe_changes(changes) + [
        "a layer file may add knowledge but not change what the knowledge base infers about "
        "shipped individuals and classes (above: what HermiT would conclude with this file)"]


def _layer_problem(layer: Path) -> Optional[str]:
    """Why ``layer`` cannot hold the user layer, or ``None`` (a missing directory is
    created on the first accepted file, if its nearest existing parent is writable)."""
    if layer.exists():
        if not layer.is_dir():
            return f"the layer {layer} is not a directory"
        return None if os.access(layer, os.W_OK | os.X_OK) else f"the layer {layer} is not writable"
    parent = layer.parent
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir() or not os.access(parent, os.W_OK | os.X_OK):
        return f"cannot create the layer {layer} ({parent} is not a writable directory)"
    return None


def _write_atomically(target: Path, text: str) -> None:
    """Write ``text`` to ``target`` via a temporary file in the same directory + os.replace,
    so that a reader of the layer never sees half a file."""
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.stem}-", suffix=".tmp", dir=target.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes it 0600; a layer file is an ordinary file
        os.replace(tmp, target)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def remove_object(name: str, *, layer_dir: Optional[PathLike] = None,
                  cache_dir: Optional[PathLike] = None) -> Path:
    """Remove the object ``name`` from the user layer: delete the layer file that describes
    it, and return its path.

    Refused (:class:`ExtensionError`, nothing deleted) for an object that is not in the
    layer (a shipped one, or an unknown name), for a file that describes other objects
    too, and when the rest of the layer needs the file (another layer file uses a class or
    individual it declares: the remaining files must load and be consistent without it).
    The checks and the deletion are done under the layer's lock (:func:`layer_lock`).
    The file may be one that changes shipped facts (placed in the layer by hand): removing
    it is how such a layer is repaired.
    """
    layer = Path(layer_dir) if layer_dir is not None else default_layer_dir()
    if not layer.is_dir():
        return _remove_checked(name, layer, cache_dir=cache_dir)  # refused: nothing to remove
    with layer_lock(layer):
        return _remove_checked(name, layer, cache_dir=cache_dir)


def _remove_checked(name: str, layer: Path, *, cache_dir) -> Path:
    """:func:`remove_object`'s checks and the deletion (under the layer's lock)."""
    iri = RH[name]
    files = layer_files(layer)
    owner, others = None, []
    for path in files:
        g = Graph()
        try:
            g.parse(str(path), format="turtle")
        except Exception as e:
            raise ExtensionError([f"{path}: not valid Turtle: {_parse_error(e)}"], source=name) from None
        if (iri, RDF.type, None) in g and (iri, RH.sceneName, None) in g:
            owner = (path, g)
        else:
            others.append(path)
    if owner is None:
        shipped = KnowledgeBase.load(list(SHIPPED_FILES), cache_dir=cache_dir)
        where = "is shipped with robohow, not in the user layer" if name in shipped.objects() else \
            "is not an object of the user layer"
        known = ", ".join(sorted(layer_objects(files))) or "none"
        raise ExtensionError([f"{name} {where} ({layer}; its objects: {known})"], source=name)
    path, g = owner
    described = sorted(KnowledgeBase.name(s) for s in set(g.subjects(RH.sceneName, None)))
    if described != [name]:
        raise ExtensionError([f"{path} describes {', '.join(described)}: remove the file by hand "
                              "to remove them all"], source=name)
    if others:  # what stays must stand on its own
        declared = {s for s in g.subjects() if isinstance(s, URIRef)}
        for other in others:
            og = Graph().parse(str(other), format="turtle")
            used = {o for o in og.objects() if o in declared} | {p for p in og.predicates() if p in declared}
            if used:
                raise ExtensionError([f"{other.name} uses {', '.join(sorted(KnowledgeBase.name(u) for u in used))}, "
                                      f"declared in {path.name}: remove it first"], source=name)
        try:
            KnowledgeBase.load([*SHIPPED_FILES, *others], cache_dir=cache_dir)
        except ReasonerUnavailableError:
            raise
        except KnowledgeBaseError as e:
            raise ExtensionError([f"the rest of the layer needs {path.name}: without it, {e}"],
                                 source=name) from None
    path.unlink()
    return path


def layer_objects(files: Sequence[Path]) -> dict[str, Path]:
    """Object name -> the layer file that describes it (files that do not parse are skipped:
    loading the knowledge base reports them)."""
    out: dict[str, Path] = {}
    for path in files:
        g = Graph()
        try:
            g.parse(str(path), format="turtle")
        except Exception:
            continue
        for s in set(g.subjects(RH.sceneName, None)):
            if isinstance(s, URIRef):
                out[KnowledgeBase.name(s)] = path
    return out
