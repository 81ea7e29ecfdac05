"""What a user-layer file may not do: change what the knowledge base infers about the
shipped individuals, classes and properties.

A layer adds knowledge (new objects, new platforms, new tasks).  OWL lets a file on new
names change old ones all the same: ``rh:x owl:sameAs rh:pr2`` with new components, a
new property ``owl:inverseOf rh:hasComponent`` asserted of a platform, a new class
``owl:equivalentClass rh:Platform`` with a ``hasValue rh:ForceSensingAtTool``
restriction (every robot gains force sensing).  So the layer is judged by its effect:
HermiT's conclusions about the shipped terms with the layer are compared with those
without it (both inferred graphs are cached by content, so this is cheap after the first
time, and the verdict for a layer is cached too, see :func:`verdict_file`).

A *shipped term* is an IRI that is the subject of a triple of the shipped inferred
graph.  A *fact about* it is a triple of the inferred graph with it as subject and a
named object or a literal, plus, for the symmetric ``owl:sameAs``,
``owl:equivalentClass``, ``owl:equivalentProperty`` and ``owl:inverseOf``, a triple with
it as object.  With the layer, a shipped term may gain only

* the inverse of what a new individual asserts about it, through an inverse pair of
  properties declared in the shipped ontology (a new link ``rh:childLink`` of a new
  joint gives the link ``rh:movedByJoint``; both are new here, but a future shipped
  inverse such as "role played by feature" would point from a shipped role to a new
  feature).

Anything else is a change: a new type of a shipped individual, a new property value
between shipped terms (``rh:pr2 rh:hasCapability rh:ForceSensingAtTool``), a new
component of a shipped platform, a sameAs, a subclass or equivalence involving a
shipped class, a lost fact.  So is an axiom that a layer file asserts directly about a
shipped term with an anonymous class expression (``rh:Platform rdfs:subClassOf [...]``,
possible only in a file placed in the layer by hand: ``kb add`` refuses old subjects).
Instances of shipped classes are fine: a new arm ``a rh:Arm`` is a fact about the new
arm.
"""
from __future__ import annotations

from collections import defaultdict
from pathlib import Path
from typing import Iterable, Optional, Sequence

from rdflib import OWL, RDF, RDFS, BNode, Graph, Literal, URIRef
from rdflib.term import Node

from .kb import RH, KnowledgeBase

__all__ = ["MAX_CHANGE_LINES", "describe_changes", "record_verdict", "shipped_changes", "verdict_file"]

VERDICT_FORMAT = "shipped-facts-1"  # bump when the comparison changes
MAX_CHANGE_LINES = 8                # shipped terms named in a message; the rest are counted
MAX_VALUES = 4                      # values named per property

_SYMMETRIC = (OWL.sameAs, OWL.equivalentClass, OWL.equivalentProperty, OWL.inverseOf)

#: a change: (shipped term, property, value, gained?)
Change = tuple[URIRef, URIRef, Node, bool]


def _named(node: Node) -> bool:
    return not isinstance(node, BNode)


def _facts(g: Graph, terms: set[Node]) -> set[tuple[Node, Node, Node]]:
    """The facts about ``terms`` in ``g`` (see the module docstring), symmetric
    properties turned to have the term as subject."""
    out = set()
    for s, p, o in g:
        if isinstance(s, URIRef) and s in terms and _named(o):
            out.add((s, p, o))
    for p in _SYMMETRIC:
        for s, o in g.subject_objects(p):
            if isinstance(o, URIRef) and o in terms and isinstance(s, URIRef) and s != o:
                out.add((o, p, s))
    return out


def shipped_changes(shipped: Graph, combined: Graph,
                    asserted: Iterable[Graph] = ()) -> list[Change]:
    """The changes that ``combined`` (shipped + layer, inferred) makes to the facts of
    ``shipped`` (shipped only, inferred) about the shipped terms, sorted; ``asserted``
    are the layer files' own graphs, for the axioms with an anonymous class that they
    state about shipped terms.  Empty when the layer only adds."""
    terms = {s for s in shipped.subjects() if isinstance(s, URIRef)}
    before, after = _facts(shipped, terms), _facts(combined, terms)
    inverse: dict[Node, set[Node]] = defaultdict(set)
    for p, q in shipped.subject_objects(OWL.inverseOf):
        inverse[p].add(q)
        inverse[q].add(p)

    changes: set[Change] = set()
    for s, p, o in after - before:
        if isinstance(o, URIRef) and o not in terms and p not in _SYMMETRIC \
                and any((o, q, s) in combined for q in inverse.get(p, ())):
            continue  # the inverse of what the new individual o asserts about s
        changes.add((s, p, o, True))
    for s, p, o in before - after:
        changes.add((s, p, o, False))
    for g in asserted:
        for s, p, o in g:
            if isinstance(s, URIRef) and s in terms and isinstance(o, BNode):
                changes.add((s, p, o, True))
    return sorted(changes, key=lambda c: (str(c[0]), not c[3], str(c[1]), str(c[2])))


def _short(node: Node) -> str:
    if isinstance(node, BNode):
        return "an anonymous class expression"
    if isinstance(node, Literal):
        return node.n3()
    s = str(node)
    for prefix, ns in (("rh", RH), ("owl", OWL), ("rdfs", RDFS), ("rdf", RDF)):
        if s.startswith(str(ns)):
            return f"{prefix}:{s[len(str(ns)):]}"
    return f"<{s}>"


def _phrase(p: Node, values: list[Node]) -> str:
    """``hasCapability rh:A, rh:B`` / ``the type rh:X`` / ``owl:sameAs rh:y``, values capped."""
    shown = ", ".join(_short(v) for v in values[:MAX_VALUES])
    if len(values) > MAX_VALUES:
        shown += f" and {len(values) - MAX_VALUES} more"
    if p == RDF.type:
        return f"the type{'s' if len(values) > 1 else ''} {shown}"
    name = _short(p)
    return f"{name[3:] if name.startswith('rh:') else name} {shown}"


def describe_changes(changes: Sequence[Change], *, limit: int = MAX_CHANGE_LINES) -> list[str]:
    """One plain-English line per changed shipped term (``rh:pr2 would gain hasCapability
    rh:ForceSensingAtTool, ...; the types rh:ForceLimitPlatform, ...``), those that gain
    capabilities first, then those a layer file states an axiom about, then new types, at most ``limit`` lines and a count of the rest."""
    by_term: dict[Node, dict[bool, dict[Node, list[Node]]]] = defaultdict(lambda: {True: {}, False: {}})
    for s, p, o, gained in changes:
        by_term[s][gained].setdefault(p, []).append(o)

    def rank(term: Node) -> tuple:
        gained = by_term[term][True]
        direct = any(isinstance(v, BNode) for vs in gained.values() for v in vs)  # an axiom of the file
        return (RH.hasCapability not in gained, not direct, RDF.type not in gained, str(term))

    lines = []
    terms = sorted(by_term, key=rank)
    for term in terms[:limit]:
        parts = []
        for gained, verb in ((True, "gain"), (False, "lose")):
            props = by_term[term][gained]
            if props:
                order = sorted(props, key=lambda p: (p != RH.hasCapability, p != RDF.type, str(p)))
                parts.append(f"would {verb} " + "; ".join(_phrase(p, sorted(props[p], key=str)) for p in order))
        lines.append(f"{_short(term)} {' and '.join(parts)}")
    if len(terms) > limit:
        lines.append(f"... and {len(terms) - limit} more shipped individuals, classes or properties would change")
    return lines


def verdict_file(kb: KnowledgeBase) -> Optional[Path]:
    """Where the verdict "this layer changes nothing shipped" is cached: next to the
    inferred graph, keyed by the same content key (None without a cache file)."""
    if kb.cache_file is None:
        return None
    return kb.cache_file.with_name(f"{kb.cache_file.stem}.{VERDICT_FORMAT}.ok")


def record_verdict(kb: KnowledgeBase) -> None:
    """Cache the verdict that ``kb``'s layer changes nothing shipped (skipped when the
    cache cannot be written)."""
    path = verdict_file(kb)
    if path is not None:
        try:
            path.touch()
        except OSError:
            pass
