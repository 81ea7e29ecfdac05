"""Reading a simulation model out of the knowledge base's (inferred) graph: what the object
builder (:mod:`sim.articulated`) and the platform reader (:mod:`sim.platform`) share.

A reader holds one individual (``rh:<name>`` of a class) and fails with its own error type,
naming the individual and what the simulation needs of it.
"""
from __future__ import annotations

from typing import Optional, Tuple


class ModelReader:
    """The individual ``rh:<name>`` of ``cls`` in ``graph``; ``error`` is raised by :meth:`fail`
    (and for an unknown name, listing the known ones as ``kind``).  ``kb``, the knowledge
    base the graph is of, says where its asset paths are found (its user layer's
    ``assets/``: :func:`ontology.assets.asset_roots`)."""

    def __init__(self, graph, name: str, cls: str, kind: str, error: type, *, kb=None):
        from rdflib import RDF

        from ontology.kb import RH

        self.g, self.RH, self.RDF, self.name, self.error, self.kb = graph, RH, RDF, name, error, kb
        self.iri = RH[name]
        if (self.iri, RDF.type, RH[cls]) not in graph:
            known = sorted(self.local(s) for s in set(graph.subjects(RDF.type, RH[cls])))
            raise error(f"unknown {kind} {name!r}; known: {', '.join(known)}")

    def local(self, node) -> str:
        s, ns = str(node), str(self.RH)
        return s[len(ns):] if s.startswith(ns) else s

    def fail(self, message: str):
        raise self.error(f"{self.name}: {message}")

    def asset(self, node, asset: str, what: str) -> str:
        """The file of a KB asset path (absolute, or relative to ``ontology/assets`` or to a
        user layer's ``assets/``: :func:`ontology.assets.resolve_asset`); fails naming
        ``node`` and ``what`` when it does not exist."""
        from ontology.assets import asset_roots, resolve_asset

        path = resolve_asset(asset, self.kb)
        if path is None:
            where = ", ".join(str(r) for r in asset_roots(self.kb))
            self.fail(f"rh:{self.local(node)}: {what} {asset} does not exist (looked in {where})")
        return str(path)

    def text(self, node, prop: str, *, required: bool = False) -> Optional[str]:
        v = self.g.value(node, self.RH[prop])
        if v is None and required:
            self.fail(f"rh:{self.local(node)} has no rh:{prop}; the simulation needs it")
        return None if v is None else str(v)

    def number(self, node, prop: str, default: Optional[float] = None) -> Optional[float]:
        """The number ``node prop``, else ``default``; without a default a missing value fails."""
        v = self.g.value(node, self.RH[prop])
        if v is None:
            if default is None:
                self.fail(f"rh:{self.local(node)} has no rh:{prop}; the simulation needs it")
            return default
        try:
            return float(v.toPython())
        except (TypeError, ValueError):
            self.fail(f"rh:{self.local(node)} rh:{prop} {v!r} is not a number")

    def vec(self, node, props) -> Tuple[float, float, float]:
        return tuple(self.number(node, p, 0.0) for p in props)

    def is_a(self, node, cls: str) -> bool:
        return (node, self.RDF.type, self.RH[cls]) in self.g
