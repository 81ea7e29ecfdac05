"""Load the robohow ontology, reason over it with HermiT and query the inferred graph.

Pipeline (:meth:`KnowledgeBase.load`):

1. the Turtle files are parsed with rdflib (the *asserted* graph);
2. unless a cached result exists, the graph is handed as RDF/XML (from memory) to a
   fresh owlready2 ``World`` and classified and realised by HermiT
   (``sync_reasoner_hermit(world, infer_property_values=True)``), whose JVM dies with
   this process and whose input file has no name on disk (:func:`_contained_hermit`).  An inconsistent
   ontology raises :class:`InconsistentKnowledgeBaseError` naming the clash when it can be
   found among the asserted facts (disjoint classes, functional properties, data ranges);
3. the inferred triples (HermiT's, plus the closures it leaves implicit: every named
   superclass of an individual's types, inverse properties) are added to the asserted
   graph, and the union is cached as N-Triples under a key made of the input files'
   contents, so that later loads skip the reasoner.

The result, :attr:`KnowledgeBase.graph`, is a plain rdflib graph: query it with SPARQL
(:meth:`KnowledgeBase.sparql`) or hand it to SWI-Prolog's semweb as Turtle
(:meth:`KnowledgeBase.export_turtle`).
"""
from __future__ import annotations

import hashlib
import io
import os
import shutil
import tempfile
import threading
import time
from collections import defaultdict
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterable, Iterator, Optional, Sequence, Union

import rdflib
from rdflib import OWL, RDF, RDFS, XSD, BNode, Graph, Literal, Namespace, URIRef
from rdflib.term import Node

__all__ = [
    "RH",
    "Document",
    "ONTOLOGY_DIR",
    "SHIPPED_FILES",
    "KnowledgeBase",
    "KnowledgeBaseError",
    "InconsistentKnowledgeBaseError",
    "ReasonerUnavailableError",
    "UnknownNameError",
    "default_cache_dir",
]

RH = Namespace("https://robohow.invalid/ontology#")
ONTOLOGY_DIR = Path(__file__).resolve().parent
SHIPPED_FILES: tuple[Path, ...] = tuple(
    ONTOLOGY_DIR / name for name in ("robohow.ttl", "objects.ttl", "platforms.ttl", "tasks.ttl")
)
CACHE_FORMAT = "robohow-kb-1"  # bump when the inferred-graph construction changes
_INFERRED_ONTOLOGY = "http://inferrences/"  # owlready2's (sic) ontology for reasoner output
_PREFIXES = {"rh": RH, "rdf": RDF, "rdfs": RDFS, "owl": OWL, "xsd": XSD}

PathLike = Union[str, os.PathLike]


class KnowledgeBaseError(Exception):
    """A knowledge-base file cannot be read, parsed or reasoned over."""


class ReasonerUnavailableError(KnowledgeBaseError):
    """HermiT cannot run (no Java runtime)."""


class UnknownNameError(KnowledgeBaseError, LookupError):
    """A robot, object, task or other name that the knowledge base does not contain."""


class InconsistentKnowledgeBaseError(KnowledgeBaseError):
    """HermiT found the ontology inconsistent.

    Attributes
    ----------
    causes:
        One sentence per clash found among the asserted facts, e.g.
        ``"rh:panda is both a rh:Platform and a rh:Object, which are disjoint"``; empty
        when the clash needs inferred facts to show.
    individuals:
        The individuals named in ``causes``.
    files:
        The files that were loaded.
    """

    def __init__(self, causes: Sequence[str], individuals: Sequence[str], files: Sequence[Path]):
        self.causes = list(causes)
        self.individuals = list(individuals)
        self.files = list(files)
        if causes:
            detail = "; ".join(self.causes)
        else:
            detail = ("no clash among the asserted facts (disjoint classes, functional "
                      "properties, data ranges): the contradiction involves inferred facts")
        super().__init__(f"the knowledge base is inconsistent: {detail}")


def default_cache_dir() -> Path:
    """``$ROBOHOW_CACHE_DIR``, else ``$XDG_CACHE_HOME/robohow/kb``, else ``~/.cache/robohow/kb``."""
    env = os.environ.get("ROBOHOW_CACHE_DIR")
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "robohow" / "kb"


# ------------------------------------------------------------------------------------------
# loading and reasoning
# ------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Document:
    """A knowledge-base file given by its contents, for :meth:`KnowledgeBase.load`:
    ``path`` names it (in messages, for its format and base IRI) but is not read.  ``kb
    add`` reasons over a candidate file this way, so that nothing is written before the
    file is accepted (and nothing is left behind when the command is killed)."""

    path: Path
    data: bytes


def _read_files(paths: Sequence[Union[Path, Document]]) -> list[tuple[Path, bytes]]:
    out = []
    for p in paths:
        if isinstance(p, Document):
            out.append((p.path, p.data))
            continue
        try:
            out.append((p, p.read_bytes()))
        except OSError as e:
            raise KnowledgeBaseError(f"{p}: cannot read: {e.strerror or e}") from None
    return out


def _cache_key(contents: Sequence[bytes]) -> str:
    """A key that depends on the files' contents only (not their names or order)."""
    h = hashlib.sha256()
    h.update(f"{CACHE_FORMAT}|owlready2 {_owlready2_version()}|rdflib {rdflib.__version__}".encode())
    for digest in sorted(hashlib.sha256(c).hexdigest() for c in contents):
        h.update(digest.encode())
    return h.hexdigest()[:32]


def _owlready2_version() -> str:
    """owlready2's version without importing it (the cached path never needs the reasoner)."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("owlready2")
    except PackageNotFoundError:
        return "absent"


def _parse(files: Sequence[tuple[Path, bytes]]) -> Graph:
    g = Graph()
    for path, data in files:
        fmt = "xml" if path.suffix in (".owl", ".rdf", ".xml") else "turtle"
        try:
            g.parse(data=data, format=fmt, publicID=path.resolve().as_uri())
        except Exception as e:  # rdflib raises several types (BadSyntax, SAX errors, ...)
            raise KnowledgeBaseError(f"{path}: not valid {fmt}: {e}") from None
    for prefix, ns in _PREFIXES.items():
        g.bind(prefix, ns)
    return g


def _hermit(asserted: Graph) -> Graph:
    """Run HermiT through owlready2 on ``asserted``; return the triples it inferred.

    Nothing of the run is left behind however the process ends (see
    :func:`_contained_hermit`): the ontology goes to owlready2 from memory, the file
    HermiT reads has no name on disk, and the JVM dies with this process.
    """
    import owlready2
    from owlready2.base import OwlReadyInconsistentOntologyError, OwlReadyJavaError

    if shutil.which(owlready2.JAVA_EXE) is None:
        raise ReasonerUnavailableError(
            f"HermiT needs a Java runtime and {owlready2.JAVA_EXE!r} is not on the PATH "
            "(Debian/Ubuntu: apt-get install -y default-jre-headless)")
    for_owl = Graph()
    for t in asserted:
        if t[1] != OWL.imports:  # all files are loaded together: nothing to fetch
            for_owl.add(t)
    rdfxml = for_owl.serialize(format="xml", encoding="utf-8")
    world = owlready2.World()
    try:
        world.get_ontology(_REASONED_ONTOLOGY).load(fileobj=io.BytesIO(rdfxml))
        with _contained_hermit():
            try:
                owlready2.sync_reasoner_hermit(world, infer_property_values=True, debug=0,
                                               keep_tmp_file=True)  # an fd, see _UnnamedFile
            except OwlReadyInconsistentOntologyError:
                raise _InconsistentSignal() from None
            except OwlReadyJavaError as e:
                raise KnowledgeBaseError(f"HermiT failed: {e}") from None
        buf = io.BytesIO()
        world.get_ontology(_INFERRED_ONTOLOGY).save(buf, format="ntriples")
    finally:
        world.close()
    inferred = Graph()
    inferred.parse(data=buf.getvalue().decode("utf-8"), format="nt")
    return inferred


_REASONED_ONTOLOGY = "https://robohow.invalid/reasoned.owl"  # the name of the loaded union
_HERMIT_LOCK = threading.Lock()  # one HermiT run at a time per process (it patches owlready2)


class _UnnamedFile:
    """owlready2's temporary file for HermiT's input, without a name on disk: an unlinked
    temporary file that the JVM inherits and opens as ``/dev/fd/N``.  It disappears with
    this process, even when the process is killed (SIGKILL) during the run."""

    def __init__(self, *args, **kwargs):
        self._file = tempfile.TemporaryFile()  # O_TMPFILE or unlinked at once
        self.fd = self._file.fileno()
        self.name = f"/dev/fd/{self.fd}"

    def write(self, data) -> int:
        return self._file.write(data)

    def close(self) -> None:  # owlready2 closes it before starting the JVM, which reads it
        self._file.flush()

    def dispose(self) -> None:
        self._file.close()


def _die_with_parent(parent: int, signal_mask=None) -> Callable[[], None]:
    """A ``preexec_fn`` that makes the child get SIGKILL when ``parent`` dies
    (``prctl(PR_SET_PDEATHSIG)``, Linux), checking that the parent did not die first, and
    gives it ``signal_mask`` (the parent blocks signals while it starts the child)."""
    import ctypes
    import signal

    libc = ctypes.CDLL(None, use_errno=True)
    prctl = libc.prctl
    PR_SET_PDEATHSIG = 1

    def preexec() -> None:
        prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
        if os.getppid() != parent:  # the parent died before the prctl: the signal is lost
            os._exit(1)
        if signal_mask is not None:
            signal.pthread_sigmask(signal.SIG_SETMASK, signal_mask)

    return preexec


def _run_jvm(files: list, command: Sequence[str], stderr=None, **kwargs) -> bytes:
    """owlready2's ``subprocess.check_output`` for HermiT: the JVM gets the unnamed input
    files, writes no perf-data file (``-XX:-UsePerfData``: /tmp/hsperfdata_*), runs in
    its own session (Ctrl-C reaches this process, which kills it) and dies with this
    process (PR_SET_PDEATHSIG).  Any exception here (KeyboardInterrupt included) kills
    and reaps it first.  SIGINT and SIGTERM wait while it starts: one that came while
    ``Popen`` waited for the exec would leave the JVM running with no ``proc`` to kill."""
    import signal
    import subprocess

    command = [command[0], "-XX:-UsePerfData", *command[1:]]
    mask = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT, signal.SIGTERM})
    try:
        proc = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=stderr, stdin=subprocess.DEVNULL,
                                pass_fds=[f.fd for f in files], start_new_session=True,
                                preexec_fn=_die_with_parent(os.getpid(), mask))
    except BaseException:
        signal.pthread_sigmask(signal.SIG_SETMASK, mask)
        raise
    try:
        signal.pthread_sigmask(signal.SIG_SETMASK, mask)  # a signal that came meanwhile is raised here
        output, _ = proc.communicate()
    except BaseException:
        proc.kill()
        proc.wait()
        raise
    if proc.returncode:
        raise subprocess.CalledProcessError(proc.returncode, command, output=output)
    return output


@contextmanager
def _contained_hermit() -> Iterator[None]:
    """Run owlready2's ``sync_reasoner_hermit`` with its temporary file and its JVM
    replaced by :class:`_UnnamedFile` and :func:`_run_jvm` (owlready2 starts Java with
    ``subprocess.check_output`` on a ``NamedTemporaryFile(delete=False)`` in /tmp, which a
    killed command would leave behind, with the JVM running)."""
    import subprocess
    import types

    import owlready2.reasoning as reasoning

    files: list[_UnnamedFile] = []

    def named_temporary_file(*args, **kwargs) -> _UnnamedFile:
        files.append(_UnnamedFile())
        return files[-1]

    with _HERMIT_LOCK:
        saved = reasoning.tempfile, reasoning.subprocess
        reasoning.tempfile = types.SimpleNamespace(NamedTemporaryFile=named_temporary_file)
        reasoning.subprocess = types.SimpleNamespace(
            check_output=lambda command, **kw: _run_jvm(files, command, **kw),
            CalledProcessError=subprocess.CalledProcessError, STDOUT=subprocess.STDOUT)
        try:
            yield
        finally:
            reasoning.tempfile, reasoning.subprocess = saved
            for f in files:
                f.dispose()


class _InconsistentSignal(Exception):
    """Internal: HermiT reported an inconsistent ontology."""


def _materialise(asserted: Graph, inferred: Graph) -> Graph:
    """Asserted ∪ HermiT's triples ∪ the closures a triple store needs spelled out.

    HermiT (through owlready2) reports the most specific types of an individual and skips
    the inverse of an asserted property value; Prolog and SPARQL want both explicit.
    """
    out = Graph()
    out += asserted
    for s, p, o in inferred:
        if isinstance(s, BNode) or isinstance(o, BNode):
            continue
        if p == RDF.type and o == OWL.Thing:
            continue
        if str(s).startswith(_INFERRED_ONTOLOGY.rstrip("/")):
            continue  # owlready2's own ontology header
        out.add((s, p, o))

    # named superclasses
    supers: dict[Node, set[Node]] = defaultdict(set)
    for c, d in out.subject_objects(RDFS.subClassOf):
        if isinstance(c, URIRef) and isinstance(d, URIRef):
            supers[c].add(d)
    for c, d in out.subject_objects(OWL.equivalentClass):
        if isinstance(c, URIRef) and isinstance(d, URIRef):
            supers[c].add(d)
            supers[d].add(c)

    def closure(c: Node) -> set[Node]:
        seen, todo = set(), [c]
        while todo:
            x = todo.pop()
            for y in supers.get(x, ()):
                if y not in seen:
                    seen.add(y)
                    todo.append(y)
        return seen

    cache: dict[Node, set[Node]] = {}
    for s, c in list(out.subject_objects(RDF.type)):
        if not isinstance(s, URIRef) or not isinstance(c, URIRef) or str(c).startswith(str(OWL)):
            continue
        if c not in cache:
            cache[c] = closure(c)
        for d in cache[c]:
            if d != OWL.Thing:
                out.add((s, RDF.type, d))

    # inverse properties
    inverses = [(p, q) for p, q in out.subject_objects(OWL.inverseOf)
                if isinstance(p, URIRef) and isinstance(q, URIRef)]
    for p, q in inverses:
        for s, o in list(out.subject_objects(p)):
            if isinstance(o, URIRef):
                out.add((o, q, s))
        for s, o in list(out.subject_objects(q)):
            if isinstance(o, URIRef):
                out.add((o, p, s))

    # super-properties (HermiT reports none for a property only used in a chain, rh:uses)
    super_props: dict[Node, set[Node]] = defaultdict(set)
    for p, q in out.subject_objects(RDFS.subPropertyOf):
        if isinstance(p, URIRef) and isinstance(q, URIRef):
            super_props[p].add(q)
    for p in list(super_props):
        ups, todo = set(), [p]
        while todo:
            for q in super_props.get(todo.pop(), ()):
                if q not in ups:
                    ups.add(q)
                    todo.append(q)
        for s, o in list(out.subject_objects(p)):
            if isinstance(s, URIRef):
                for q in ups:
                    out.add((s, q, o))
    for prefix, ns in _PREFIXES.items():
        out.bind(prefix, ns)
    return out


# ------------------------------------------------------------------------------------------
# explaining an inconsistency from the asserted facts
# ------------------------------------------------------------------------------------------
NUMERIC_DATATYPES = {XSD.decimal, XSD.integer, XSD.int, XSD.long, XSD.short, XSD.byte,
            XSD.nonNegativeInteger, XSD.positiveInteger, XSD.negativeInteger,
            XSD.nonPositiveInteger, XSD.unsignedInt, XSD.unsignedLong}
_INTEGER = NUMERIC_DATATYPES - {XSD.decimal}


def _rdf_list(g: Graph, head: Node) -> list[Node]:
    items = []
    while head is not None and head != RDF.nil:
        first = g.value(head, RDF.first)
        if first is None:
            break
        items.append(first)
        head = g.value(head, RDF.rest)
    return items


def _short(g: Graph, node: Node) -> str:
    if isinstance(node, URIRef):
        try:
            prefix, _, local = g.compute_qname(node, generate=False)
            return f"{prefix}:{local}"
        except (KeyError, ValueError):
            return f"<{node}>"
    return str(node)


def _diagnose(g: Graph) -> tuple[list[str], list[str]]:
    """Clashes visible in the asserted graph: disjoint types, functional properties, ranges."""
    causes: list[str] = []
    culprits: list[str] = []

    disjoint: set[frozenset] = set()
    for a, b in g.subject_objects(OWL.disjointWith):
        disjoint.add(frozenset((a, b)))
    for node in set(g.subjects(RDF.type, OWL.AllDisjointClasses)):
        members = _rdf_list(g, g.value(node, OWL.members))
        disjoint.update(frozenset((a, b)) for i, a in enumerate(members) for b in members[i + 1:])
    for _, lst in g.subject_objects(OWL.disjointUnionOf):
        members = _rdf_list(g, lst)
        disjoint.update(frozenset((a, b)) for i, a in enumerate(members) for b in members[i + 1:])

    supers: dict[Node, set[Node]] = defaultdict(set)
    for c, d in g.subject_objects(RDFS.subClassOf):
        if isinstance(d, URIRef):
            supers[c].add(d)
    for owner, lst in g.subject_objects(OWL.disjointUnionOf):
        for m in _rdf_list(g, lst):
            supers[m].add(owner)

    def up(c: Node) -> set[Node]:
        seen, todo = {c}, [c]
        while todo:
            for y in supers.get(todo.pop(), ()):
                if y not in seen:
                    seen.add(y)
                    todo.append(y)
        return seen

    # an individual's classes: asserted types, and domains / ranges of the properties it uses
    why: dict[Node, dict[Node, str]] = defaultdict(dict)
    for s, c in g.subject_objects(RDF.type):
        if isinstance(s, URIRef) and isinstance(c, URIRef) and not str(c).startswith(str(OWL)):
            why[s].setdefault(c, "asserted")
    domains = {p: d for p, d in g.subject_objects(RDFS.domain) if isinstance(d, URIRef)}
    ranges = {p: r for p, r in g.subject_objects(RDFS.range) if isinstance(r, URIRef)}
    object_props = set(g.subjects(RDF.type, OWL.ObjectProperty))
    for s, p, o in g:
        if not isinstance(s, URIRef):
            continue
        if p in domains:
            why[s].setdefault(domains[p], f"subject of {_short(g, p)}")
        if p in object_props and p in ranges and isinstance(o, URIRef):
            why[o].setdefault(ranges[p], f"value of {_short(g, p)}")

    for ind, classes in why.items():
        expanded: dict[Node, Node] = {}
        for c in classes:
            for d in up(c):
                expanded.setdefault(d, c)
        for pair in disjoint:
            a, b = tuple(pair)
            if a in expanded and b in expanded:
                causes.append(
                    f"{_short(g, ind)} is both {_as(g, a, expanded[a], classes[expanded[a]])} "
                    f"and {_as(g, b, expanded[b], classes[expanded[b]])}, which are disjoint")
                culprits.append(_short(g, ind))

    functional = set(g.subjects(RDF.type, OWL.FunctionalProperty))
    data_props = set(g.subjects(RDF.type, OWL.DatatypeProperty))
    for p in functional & data_props:
        values: dict[Node, set] = defaultdict(set)
        for s, o in g.subject_objects(p):
            if isinstance(o, Literal):
                values[s].add(o.toPython() if o.datatype in NUMERIC_DATATYPES else o)
        for s, vals in values.items():
            if len(vals) > 1:
                causes.append(f"{_short(g, s)} has {len(vals)} different values for the functional "
                              f"property {_short(g, p)}: {', '.join(sorted(map(str, vals)))}")
                culprits.append(_short(g, s))
    for p in data_props:
        rng = ranges.get(p)
        if rng is None:
            continue
        for s, o in g.subject_objects(p):
            if isinstance(o, Literal) and not literal_in_range(o, rng):
                causes.append(f"{_short(g, s)} {_short(g, p)} {o.n3()}: not a {_short(g, rng)}")
                culprits.append(_short(g, s))
    return sorted(set(causes)), sorted(set(culprits))


def _as(g: Graph, cls: Node, source: Node, how: str) -> str:
    """``a rh:Link``, ``a rh:Link (being a rh:Handle)``, ``a rh:Joint (being the value of rh:p)``."""
    if how == "asserted":
        return f"a {_short(g, cls)}" if source == cls else f"a {_short(g, cls)} (being a {_short(g, source)})"
    return f"a {_short(g, cls)} (being the {how})"


def literal_in_range(lit: Literal, rng: Node) -> bool:
    """Whether ``lit`` is a value of the data range ``rng`` (the ranges the ontology uses)."""
    dt = lit.datatype or XSD.string
    if rng == XSD.decimal:
        return dt in NUMERIC_DATATYPES and lit.ill_typed is not True
    if rng == XSD.integer:
        return dt in _INTEGER and lit.ill_typed is not True
    if rng in (XSD.string, XSD.boolean, XSD.double, XSD.float):
        return dt == rng and lit.ill_typed is not True
    return True


# ------------------------------------------------------------------------------------------
# the query API
# ------------------------------------------------------------------------------------------
@dataclass(eq=False)
class KnowledgeBase:
    """The loaded (and, by default, reasoned) knowledge base.

    Attributes
    ----------
    graph:
        The inferred graph (asserted ∪ inferred triples) when reasoned, else the asserted one.
    paths:
        The files loaded.
    reasoned:
        Whether HermiT's conclusions are in ``graph``.
    from_cache:
        Whether they came from the cache (no reasoner run).
    load_seconds:
        Wall time of :meth:`load`.
    cache_file:
        The cache file read or written, if any.
    """

    graph: Graph
    paths: tuple[Path, ...]
    reasoned: bool
    from_cache: bool
    load_seconds: float
    cache_file: Optional[Path] = None

    @classmethod
    def load(cls, paths: Optional[Iterable[Union[PathLike, Document]]] = None, *,
             cache_dir: Optional[PathLike] = None, reason: bool = True,
             progress: Optional[Callable[[str], None]] = None) -> "KnowledgeBase":
        """Load ``paths`` (default: the shipped ontology files; a :class:`Document` is a
        file given by its contents) and reason over them.

        With ``reason`` the inferred graph is read from ``cache_dir`` (default
        :func:`default_cache_dir`) when the same file contents were reasoned over before,
        else HermiT runs and the result is cached.  Raises :class:`KnowledgeBaseError`
        for unreadable or malformed files, :class:`InconsistentKnowledgeBaseError` and
        :class:`ReasonerUnavailableError`.  ``progress`` is told when the reasoner has to
        run (a few seconds).
        """
        t0 = time.perf_counter()
        given = tuple(p if isinstance(p, Document) else Path(p)
                      for p in (SHIPPED_FILES if paths is None else paths))
        if not given:
            raise KnowledgeBaseError("no knowledge-base files given")
        contents = _read_files(given)
        files = tuple(path for path, _ in contents)
        if not reason:
            g = _parse(contents)
            return cls(g, files, False, False, time.perf_counter() - t0)

        cache_root = Path(cache_dir) if cache_dir is not None else default_cache_dir()
        cache_file = cache_root / f"inferred-{_cache_key([c for _, c in contents])}.nt"
        if cache_file.is_file():
            g = Graph()
            try:
                g.parse(str(cache_file), format="nt")
            except Exception:  # a damaged cache entry: reason again
                g = None
            if g is not None and len(g):
                for prefix, ns in _PREFIXES.items():
                    g.bind(prefix, ns)
                return cls(g, files, True, True, time.perf_counter() - t0, cache_file)

        asserted = _parse(contents)
        if progress is not None:
            progress(f"reasoning over {len(files)} knowledge-base files with HermiT "
                     "(once per change of the files; a few seconds)")
        try:
            inferred = _hermit(asserted)
        except _InconsistentSignal:
            causes, individuals = _diagnose(asserted)
            raise InconsistentKnowledgeBaseError(causes, individuals, files) from None
        g = _materialise(asserted, inferred)
        _write_cache(g, cache_file)
        return cls(g, files, True, False, time.perf_counter() - t0, cache_file)

    # --- names -----------------------------------------------------------------------
    def iri(self, name: Union[str, URIRef]) -> URIRef:
        """The IRI of ``name`` (``"panda"``, ``"rh:panda"`` or a full IRI)."""
        if isinstance(name, URIRef):
            return name
        if name.startswith("rh:"):
            return RH[name[3:]]
        if "://" in name:
            return URIRef(name)
        return RH[name]

    @staticmethod
    def name(iri: Node) -> str:
        """The local name of an rh: IRI, else the IRI itself."""
        s = str(iri)
        return s[len(str(RH)):] if s.startswith(str(RH)) else s

    def _individual(self, name: Union[str, URIRef], cls: URIRef, what: str) -> URIRef:
        iri = self.iri(name)
        if (iri, RDF.type, cls) not in self.graph:
            raise UnknownNameError(f"unknown {what} {self.name(iri)!r}; known: "
                                   f"{', '.join(self._instances(cls))}")
        return iri

    def _instances(self, cls: URIRef) -> list[str]:
        return sorted(self.name(s) for s in set(self.graph.subjects(RDF.type, cls))
                      if isinstance(s, URIRef))

    # --- listings --------------------------------------------------------------------
    def robots(self) -> list[str]:
        """Platform names (``panda``, ``pr2``, ...), sorted."""
        return self._instances(RH.Platform)

    def objects(self) -> list[str]:
        """Object names (``chest_of_drawers``, ``printer``, ...), sorted."""
        return self._instances(RH.Object)

    def tasks(self) -> list[str]:
        """Task names (``open_drawer``, ``operate_printer``, ``roll_dough``), sorted; skills excluded."""
        return self._instances(RH.Task)

    def capabilities(self, robot: Union[str, URIRef]) -> list[str]:
        """The robot's capabilities, asserted and inferred, sorted."""
        iri = self._individual(robot, RH.Platform, "robot")
        return sorted(self.name(c) for c in set(self.graph.objects(iri, RH.hasCapability)))

    def actions(self, task: Union[str, URIRef], *, expand: bool = False) -> list[str]:
        """The task's actions in order (their program names: ``approach``, ``grasp``, ...).

        With ``expand``, composite actions are replaced by the actions of the activity they
        perform, as ``"<composite>/<action>"`` (``open_lower_tray/approach``).
        """
        iri = self.iri(task)
        if (iri, RDF.type, RH.Activity) not in self.graph:
            raise UnknownNameError(f"unknown task {self.name(iri)!r}; known: {', '.join(self.tasks())}")
        out: list[str] = []
        for action in self._ordered_actions(iri):
            label = str(self.graph.value(action, RH.programName) or self.name(action))
            performed = self.graph.value(action, RH.performs)
            if expand and performed is not None:
                out.extend(f"{label}/{sub}" for sub in self.actions(performed, expand=True))
            else:
                out.append(label)
        return out

    def _ordered_actions(self, activity: URIRef) -> list[URIRef]:
        actions = [a for a in set(self.graph.objects(activity, RH.hasAction)) if isinstance(a, URIRef)]

        def index(a: URIRef) -> int:
            v = self.graph.value(a, RH.actionIndex)
            return int(v.toPython()) if v is not None else 1 << 30

        return sorted(actions, key=lambda a: (index(a), str(a)))

    # --- queries and export ------------------------------------------------------------
    def sparql(self, query: str, **bindings: Union[str, Node]) -> list[tuple]:
        """Run a SPARQL query (prefixes rh, rdf, rdfs, owl, xsd predefined).

        ``bindings`` pre-bind variables: a ``str`` is read as a name (see :meth:`iri`).
        SELECT gives a list of row tuples of rdflib terms, ASK ``[(bool,)]``, CONSTRUCT and
        DESCRIBE a list of triples.
        """
        init = {k: (self.iri(v) if isinstance(v, str) else v) for k, v in bindings.items()}
        prepared = _prepare(query)
        try:
            result = self.graph.query(prepared, initBindings=init or None)
            if result.type == "ASK":
                return [(bool(result.askAnswer),)]
            # rdflib evaluates lazily: errors (a bad regex, ...) surface while reading
            return [tuple(row) for row in result]
        except Exception as e:  # pyparsing / rdflib errors
            raise KnowledgeBaseError(f"bad SPARQL query: {e}") from None

    def sparql_stream(self, query: str) -> tuple[str, list[str], Iterator[tuple]]:
        """Run a read-only SPARQL query lazily: ``(kind, columns, rows)``.

        SELECT rows come one by one as rdflib's evaluation produces them and none is kept,
        so a caller that stops after N rows (``robohow kb query --limit``) runs in bounded
        memory even on a cross product; ORDER BY, DISTINCT, GROUP BY and CONSTRUCT still
        see every solution before the first row (bound them in time).  ASK gives
        ``[(bool,)]``, CONSTRUCT and DESCRIBE triples.  Raises
        :class:`KnowledgeBaseError` for a query that does not parse, an update, SERVICE or
        FROM, and (while the rows are read) for an evaluation error.
        """
        prepared = _prepare(query)
        main = prepared.algebra
        if main.name == "SelectQuery":
            return "SELECT", [str(v) for v in (main.get("PV") or [])], self._select_rows(prepared)
        rows = self.sparql(query)
        return ("ASK" if main.name == "AskQuery" else "GRAPH"), [], iter(rows)

    def _select_rows(self, prepared) -> Iterator[tuple]:
        """evalSelectQuery without rdflib's Result, which keeps every row it yields."""
        from rdflib.plugins.sparql.evaluate import evalPart
        from rdflib.plugins.sparql.sparql import QueryContext

        main = prepared.algebra
        ctx = QueryContext(self.graph, initBindings={}, datasetClause=main.datasetClause)
        ctx.prologue = prepared.prologue
        variables = list(main.get("PV") or [])
        try:
            for b in evalPart(ctx, main.p):
                if b:
                    yield tuple(b.get(v) for v in variables)
        except Exception as e:  # a bad regex, a type error in an expression, ...
            raise KnowledgeBaseError(f"bad SPARQL query: {' '.join(str(e).split())}") from None

    def sparql_variables(self, query: str) -> list[str]:
        """The names of a SELECT query's result columns (empty for ASK, CONSTRUCT, DESCRIBE)."""
        algebra = _prepare(query).algebra
        if algebra.name != "SelectQuery":
            return []
        return [str(v) for v in (algebra.get("PV") or [])]

    def export_turtle(self, path: PathLike) -> Path:
        """Write :attr:`graph` as Turtle (for SWI-Prolog's ``rdf_load/2``); return the path."""
        out = Path(path)
        out.parent.mkdir(parents=True, exist_ok=True)
        self.graph.serialize(destination=str(out), format="turtle")
        return out


READ_ONLY = ("the knowledge base is read-only: SELECT, ASK, CONSTRUCT or DESCRIBE only "
             "(robohow kb add and kb remove change the user layer)")


def _prepare(query: str):
    """Parse and translate a SPARQL query (prefixes of the KB predefined).  Refused: an
    update (INSERT, DELETE, LOAD, CLEAR, ...: the store is read-only), a SERVICE pattern
    and a FROM clause (rdflib would fetch from the network, and the knowledge base is
    local; checked on the algebra, so escapes or the words in a literal do not matter)."""
    from rdflib.plugins.sparql.algebra import translateQuery
    from rdflib.plugins.sparql.parser import parseQuery, parseUpdate
    from rdflib.plugins.sparql.parserutils import CompValue

    try:
        prepared = translateQuery(parseQuery(query), initNs=_PREFIXES)
    except Exception as e:  # pyparsing / rdflib errors
        try:
            parseUpdate(query)
        except Exception:
            raise KnowledgeBaseError(f"bad SPARQL query: {' '.join(str(e).split())} (a read-only "
                                     "knowledge base: SELECT, ASK, CONSTRUCT or DESCRIBE)") from None
        raise KnowledgeBaseError(f"not run: an update; {READ_ONLY}") from None

    def has_service(node) -> bool:
        if isinstance(node, CompValue):
            return node.name == "ServiceGraphPattern" or any(has_service(v) for v in node.values())
        if isinstance(node, (list, tuple)):
            return any(has_service(v) for v in node)
        return False

    if has_service(prepared.algebra):
        raise KnowledgeBaseError("bad SPARQL query: SERVICE (federated queries) is not supported")
    if prepared.algebra.get("datasetClause"):
        raise KnowledgeBaseError("bad SPARQL query: FROM and FROM NAMED (loading other graphs) are "
                                 f"not supported; {READ_ONLY}")
    return prepared


def _write_cache(g: Graph, cache_file: Path) -> None:
    """Write the inferred graph atomically; a cache that cannot be written is skipped."""
    tmp = None
    try:
        cache_file.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=".inferred-", suffix=".nt", dir=cache_file.parent)
        with os.fdopen(fd, "wb") as f:
            g.serialize(destination=f, format="nt", encoding="utf-8")
        os.replace(tmp, cache_file)
    except OSError:
        _unlink_quietly(tmp)
    except BaseException:  # interrupted: no half-written file left in the cache
        _unlink_quietly(tmp)
        raise


def _unlink_quietly(path: Optional[str]) -> None:
    if path is not None:
        try:
            os.unlink(path)
        except OSError:
            pass
