"""What every check of a file for the user layer shares (:mod:`ontology.object_check`,
:mod:`ontology.platform_check`): a pass over the new graph ``g`` against the knowledge
base it is added to, collecting one plain-English message per problem.

A file adds knowledge, it does not edit it: every subject it describes must be new
(:meth:`GraphChecker.new_names`); its classes must be known or declared in it; its
literals must lie in the declared ranges of their properties (numbers ``xsd:decimal``,
not ``2e-1``) and its object properties take IRIs.
"""
from __future__ import annotations

import difflib
import math
from collections import defaultdict
from typing import Callable, Iterable, Optional, Sequence

from rdflib import OWL, RDF, RDFS, XSD, Graph, Literal, URIRef
from rdflib.term import Node

from .kb import NUMERIC_DATATYPES, RH, literal_in_range

__all__ = ["GraphChecker", "UNIT_TOLERANCE"]

UNIT_TOLERANCE = 1e-6           # |norm - 1| allowed for unit vectors

_XYZ = (RH.x, RH.y, RH.z)
_DXYZ = (RH.dx, RH.dy, RH.dz)
_NAMES = Graph(bind_namespaces="none")  # only for its prefixes, to print names short
for _prefix, _ns in (("rh", RH), ("xsd", XSD), ("owl", OWL), ("rdf", RDF), ("rdfs", RDFS)):
    _NAMES.bind(_prefix, _ns)


class GraphChecker:
    """One pass over a new graph ``g`` against the ``base`` graph (shipped + layer, reasoned)."""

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


    def new_names(self, entities: Sequence[URIRef], kind: str, parts: Callable[[Node], set[Node]]) -> None:
        """Everything the file describes must be new: it adds to the KB, it does not edit it.
        ``entities`` are the file's objects (robots); ``parts(e)`` what each one owns."""
        taken = sorted((s for s in set(self.g.subjects()) if isinstance(s, URIRef)
                        and (s, None, None) in self.base
                        and (s, RDF.type, OWL.Ontology) not in self.g), key=str)
        covered: set[Node] = set()
        for e in entities:
            if e in taken:
                self.err(f"{self.short(e)}: {'an' if kind[0] in 'aeiou' else 'a'} {kind} of this name is already "
                         "in the knowledge base; pick a new name (or remove the stored file to replace it)")
                covered |= {e} | parts(e)
        rest = [s for s in taken if s not in covered]
        if rest:
            shown = ", ".join(self.short(s) for s in rest[:6])
            more = f" and {len(rest) - 6} more" if len(rest) > 6 else ""
            self.err(f"{shown}{more}: {'this name is' if len(rest) == 1 else 'these names are'} "
                     "already used in the knowledge base; a new file must use new names")

    def individuals_of(self, cls: URIRef) -> list[URIRef]:
        """The file's individuals of ``cls`` (or a subclass), sorted."""
        return sorted((s for s in set(self.g.subjects(RDF.type, None))
                       if isinstance(s, URIRef) and self.is_a(s, cls)), key=str)

    def result(self) -> list[str]:
        return list(dict.fromkeys(self.errors))  # one message per problem, in order

    def unknown_classes(self, *, skip: set[Node]) -> None:
        for s, t in sorted(self.g.subject_objects(RDF.type), key=str):
            if s in skip or not isinstance(t, URIRef):
                continue
            if str(t).startswith((str(OWL), str(RDFS), str(RDF))) or t in self.classes:
                continue
            self.err(f"{self.short(s)}: class {self.short(t)} unknown (not in the knowledge base, "
                     f"not declared in this file){self.did_you_mean(t, self.classes)}")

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

    def orphans(self, owned: set[Node], kinds: Sequence[tuple[str, URIRef, str]], owner: str) -> None:
        """Individuals of the file of a part class that nothing of the file owns (likely a
        missing rh:has...): ``kinds`` are ``(kind, class, property)``, ``owner`` what owns them."""
        for kind, cls, prop in kinds:
            for s in sorted(set(self.g.subjects(RDF.type, None)), key=str):
                if s not in owned and isinstance(s, URIRef) and self.is_a(s, cls):
                    self.err(f"{self.short(s)}: a {kind} that no {owner} of this file lists ({prop})")
