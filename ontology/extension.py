"""The user layer of the knowledge base: new objects and new robots added next to the
shipped ontology.

``robohow kb add FILE`` (library part: :func:`add_file`) takes the description of new
objects (furniture, appliances) or of new robots (platforms), checks it and stores it as
Turtle in the *layer directory* (:func:`default_layer_dir`).  Every later load of the
knowledge base reads the shipped files plus the layer's ``*.ttl`` files
(:func:`layer_files`)::

    kb = KnowledgeBase.load([*SHIPPED_FILES, *layer_files(default_layer_dir())])

A file is accepted only when

1. it parses (Turtle ``.ttl``, RDF/XML ``.owl``/``.rdf``, or a short YAML form);
2. the structural check finds no problem, with new names only:
   :func:`~ontology.object_check.check_object_graph` for objects (a scene name, links, a
   joint tree, well-formed features with unit directions, and every feature role that
   the tasks for their class need: a new ``rh:ChestOfDrawers`` must offer what
   ``rh:open_drawer`` binds), :func:`~ontology.platform_check.check_platform_graph` for
   robots (a control framework, known component classes, generic frames, regions, a
   simulation model with both URDF and base link);
3. HermiT finds the shipped files + the layer + the new file consistent;
4. HermiT infers nothing new about the shipped individuals, classes and properties with
   the file (:mod:`ontology.shipped_facts`): a layer adds knowledge, it does not change
   what shipped robots can do.  Loading the knowledge base (:func:`load_layered`, every
   command) applies the same rule to the files already in the layer, so that one placed
   there by hand is refused (:class:`LayerError`) with the file named;
5. the caller's last check passes (the command line: the simulation can build the objects
   and set up the robots that have a simulation model).

Only then is the Turtle written to ``<layer_dir>/<name>.ttl`` (atomically).  A rejected
file raises :class:`ExtensionError` with one plain-English message per problem and leaves
the layer directory exactly as it was (it is not even created).  ``robohow kb remove NAME``
(:func:`remove_entry`) deletes the file of one object or robot again.

The short YAML forms
--------------------
Furniture in a few lines (:mod:`ontology.short_form` reads it, :mod:`ontology.furniture`
writes its links with their geometry, joints and features), a robot in the knowledge base's
own vocabulary (:mod:`ontology.platform_form`); VOCABULARY.md ("The user layer", "Platform
models") shows both, ``examples/`` has one of each kind.  Unknown keys, missing keys and
wrong types are errors naming the key (``drawer.travel: missing``).
"""
from __future__ import annotations

import contextlib
import dataclasses
import os
import re
import shutil
import tempfile
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterator, Optional, Sequence

from rdflib import RDF, Graph, URIRef

from controller.documents import DocumentError, read_text

from .kb import (
    RH,
    SHIPPED_FILES,
    Document,
    InconsistentKnowledgeBaseError,
    KnowledgeBase,
    KnowledgeBaseError,
    PathLike,
    ReasonerUnavailableError,
)
from .object_check import ObjectChecker, check_object_graph
from .platform_check import check_platform_graph

__all__ = [
    "AddResult",
    "ExtensionError",
    "LayerError",
    "add_file",
    "check_object_graph",
    "default_layer_dir",
    "directory_lock",
    "layer_files",
    "layer_lock",
    "layer_entries",
    "LayerEntry",
    "load_layered",
    "remove_entry",
    "write_atomically",
    "yaml_to_turtle",
    "yaml_entry",
    "entry_asset_dir",
]



class ExtensionError(KnowledgeBaseError):
    """A file was rejected by :func:`add_file` (or :func:`yaml_to_turtle`), or a name by
    :func:`remove_entry`.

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
    """What :func:`add_file` stored.

    Attributes
    ----------
    objects:
        The names of the objects added (``["bedside_cabinet"]``), sorted (empty for a
        platform file).
    robots:
        The names of the robots added (``["tiago_pro"]``), sorted (empty for an object file).
    path:
        The Turtle file written in the layer directory.
    kb:
        The knowledge base reasoned over the shipped files + the layer (new file included).
    """

    objects: list[str]
    robots: list[str]
    path: Path
    kb: KnowledgeBase

    @property
    def names(self) -> list[str]:
        return self.objects or self.robots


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
    """How to remove layer files: ``robohow kb remove NAME`` for a file of one object (or
    robot), else deleting the file."""
    ways = []
    for f in files:
        names = sorted(layer_entries([f]))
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
        from .short_form import TOP_KEYS

        raise ExtensionError(["not a description: the YAML must be a mapping, of an object (keys "
                              f"{', '.join(TOP_KEYS)}) or of a robot (key robot: ontology/platform_form.py)"])
    return data


def yaml_entry(text: str, *, source: str) -> tuple[str, dict[str, bytes]]:
    """:func:`yaml_to_turtle` with the assets the description brings (a printer's front
    picture and skin, :mod:`ontology.printer_form`: relative asset path -> contents;
    empty for furniture and robots).  A printer's picture file is read from the folder
    of ``source``."""
    from .printer_form import is_printer_form, printer_entry
    from .short_form import ShortFormError

    data = _yaml_mapping_of(text, source)
    if is_printer_form(data):
        try:
            return printer_entry(data, source=source, base_dir=Path(source).parent)
        except ShortFormError as e:
            raise ExtensionError(e.errors, source=source) from None
    return yaml_to_turtle(text, source=source), {}


def _yaml_mapping_of(text: str, source: str) -> dict:
    try:
        return _yaml_mapping(text)
    except ExtensionError as e:
        raise ExtensionError(e.errors, source=source) from None


def yaml_to_turtle(text: str, *, source: str) -> str:
    """Turn a short YAML description into complete OWL Turtle: a piece of furniture (a
    chest of drawers, a cupboard with a hinged door: :func:`ontology.short_form.read_short_form`)
    with its geometry, joints and features, in exact decimal arithmetic on the YAML's digits
    (``0.36 - 0.018 - 0.004 - 0.07`` is written ``0.268``); or a robot (top key ``robot``:
    :mod:`ontology.platform_form`).  ``source`` names the file in the header comment and in
    errors.  Raises :class:`ExtensionError` listing every problem of the YAML, each naming
    its key.
    """
    from .short_form import ShortFormError, short_form_turtle
    from .platform_form import PlatformFormError, is_platform_form, platform_turtle

    from .printer_form import is_printer_form

    try:
        data = _yaml_mapping(text)
        if is_platform_form(data):
            return platform_turtle(data, source=source)
        if is_printer_form(data):
            return yaml_entry(text, source=source)[0]
        return short_form_turtle(data, source=source)
    except (ExtensionError, ShortFormError, PlatformFormError) as e:
        raise ExtensionError(e.errors, source=source) from None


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


def _to_turtle(path: Path) -> tuple[str, Graph, dict[str, bytes]]:
    """The file as Turtle text, its graph, and the assets it brings (:func:`yaml_entry`)."""
    suffix = path.suffix.lower()
    if suffix not in _TURTLE + _RDFXML + _YAML:
        raise ExtensionError([f"unsupported file type {path.suffix!r}: use .ttl (Turtle), "
                              ".owl/.rdf (RDF/XML) or .yaml/.yml (the short form)"], source=str(path))
    try:
        text = read_text(path)  # at most 4 MiB (controller.documents)
    except DocumentError as e:
        raise ExtensionError([e.problem], source=str(path)) from None
    assets: dict[str, bytes] = {}
    if suffix in _YAML:
        text, assets = yaml_entry(text, source=str(path))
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
    return text, g, assets


def _described(g: Graph, base: KnowledgeBase) -> tuple[list[str], list[str]]:
    """The names of the objects and of the robots that ``g`` describes."""
    checker = ObjectChecker(g, base.graph)
    return ([KnowledgeBase.name(s) for s in checker.individuals_of(RH.Object)],
            [KnowledgeBase.name(s) for s in checker.individuals_of(RH.Platform)])


def add_file(path: PathLike, *, layer_dir: Optional[PathLike] = None,
             cache_dir: Optional[PathLike] = None,
             check: Optional[Callable[[KnowledgeBase, AddResult], list[str]]] = None) -> AddResult:
    """Check the description of new objects, or of new robots, in ``path`` and store it in
    the user layer.

    ``path``: Turtle (``.ttl``), RDF/XML (``.owl``/``.rdf``) or the short YAML forms
    (``.yaml``/``.yml``: furniture, :mod:`ontology.furniture`; a robot,
    :mod:`ontology.platform_form`).  ``layer_dir`` defaults to :func:`default_layer_dir`,
    ``cache_dir`` (HermiT's results) to :func:`ontology.kb.default_cache_dir`.  A file
    describes objects or robots (``rh:Platform``), not both.

    The file is parsed, checked by :func:`~ontology.object_check.check_object_graph` (or
    :func:`~ontology.platform_check.check_platform_graph`) against the shipped files +
    the layer, and reasoned over by HermiT together with them (from memory: nothing is
    written for a rejected file); HermiT's facts about shipped terms must not change
    (:mod:`ontology.shipped_facts`).  Only then is its Turtle written to
    ``<layer_dir>/<name>.ttl`` (a temporary file in the same directory, then
    ``os.replace``), under the layer's lock (:func:`layer_lock`); if another change of
    the layer happened during the checks, they are done again under the lock, so that
    two concurrent adds of one name (or of one scene name) cannot both be stored.
    ``check(kb, result)``, when given, is a last check on the reasoned knowledge base with
    what the file adds (the command line makes sure the simulation can build the objects
    and set up the robots); the problems it returns reject the file too.  Raises
    :class:`ExtensionError` before anything is written (also for a layer path that is not
    a writable directory); :class:`~ontology.kb.ReasonerUnavailableError` without Java,
    :class:`~ontology.kb.KnowledgeBaseError` when the layer's existing files are broken.
    """
    source = Path(path)
    layer = Path(layer_dir) if layer_dir is not None else default_layer_dir()
    problem = _layer_problem(layer)
    if problem:
        raise ExtensionError([problem], source=str(source))
    text, graph, assets = _to_turtle(source)
    # a file without assets stages nothing: a SIGKILLed add can leave no temporary folder
    with (tempfile.TemporaryDirectory(prefix="robohow-assets-") if assets else contextlib.nullcontext()) as where:
        # the assets wait outside the layer while the file is checked (the simulation's check
        # finds them there: ontology.assets.staged_assets); nothing is in the layer yet
        staging = Path(where) if where is not None else None
        if staging is not None:
            _write_assets(staging, assets)
        # checked first without the lock (a rejected file does not even create the layer),
        # then, if the layer changed meanwhile, again under it: the checks see what is written
        seen = _layer_state(layer)
        result = _checked(source, text, graph, layer, cache_dir=cache_dir, check=check, assets=assets,
                          staging=staging)
        with layer_lock(layer):
            if _layer_state(layer) != seen:
                result = _checked(source, text, graph, layer, cache_dir=cache_dir, check=check, assets=assets,
                                  staging=staging)
            from .shipped_facts import record_verdict

            record_verdict(result.kb)  # the layer's next load need not compare again
            # the assets first, the Turtle last: the Turtle file is what makes the entry
            # exist, so an add stopped in between leaves only an asset folder that no
            # layer file names (the next add or remove of that name clears it)
            entry_assets = _store_assets(layer, result.names[0], assets) if assets else None
            try:
                write_atomically(result.path, text)
            except BaseException:
                if entry_assets is not None:
                    shutil.rmtree(entry_assets, ignore_errors=True)
                raise
    # the graph is the one HermiT just produced; only the file list changes
    kb = dataclasses.replace(result.kb, paths=tuple([*SHIPPED_FILES, *layer_files(layer)]))
    return dataclasses.replace(result, kb=kb)


def _checked(source: Path, text: str, graph: Graph, layer: Path, *, cache_dir, check,
             assets: Optional[dict] = None, staging: Optional[Path] = None) -> AddResult:
    """Every check of :func:`add_file` against the layer as it is now; returns what would
    be stored (the reasoned knowledge base with the file, the names, the file to write).
    ``assets`` (relative path -> contents) wait in ``staging`` and must all lie in the
    folder of the one object the file describes."""
    from .assets import staged_assets

    existing = layer_files(layer)
    base = load_layered(layer, cache_dir=cache_dir)  # LayerError for a hand-placed file

    objects, robots = _described(graph, base)
    if objects and robots:
        raise ExtensionError([f"the file describes objects ({', '.join(objects)}) and robots "
                              f"({', '.join(robots)}): add them in separate files"], source=str(source))
    errors = check_platform_graph(graph, base) if robots else check_object_graph(graph, base)
    names = objects or robots
    target = layer / f"{names[0]}.ttl" if names else None
    if target is not None and target.exists() and not errors:  # e.g. a hand-made layer file
        errors.append(f"{target}: the layer already has a file of this name; remove it first "
                      "to replace it")
    if assets and not errors:
        errors += _asset_problems(assets, objects)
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
    result = AddResult(objects=objects, robots=robots, path=target, kb=kb)
    if check is not None:
        with staged_assets(staging) if staging is not None else contextlib.nullcontext():
            problems = check(kb, result)
        if problems:
            raise ExtensionError(problems, source=str(source))
    return result


def _asset_problems(assets: dict, objects: Sequence[str]) -> list[str]:
    """Why a file's assets cannot be stored with its entry: they must all be plain file
    names in the folder of its one object, ``<object>/<file>``, and no shipped asset
    folder may have that name (it would hide the layer's)."""
    from .assets import ASSET_DIR

    if len(objects) != 1:
        return [f"a file that brings assets describes one object, not {len(objects)}"]
    problems = []
    for rel in assets:
        parts = Path(rel).parts
        if len(parts) != 2 or parts[0] != objects[0] or parts[1] in ("..", ".") or "/" in parts[1] \
                or not re.fullmatch(r"[A-Za-z0-9_][A-Za-z0-9_.-]*", parts[1]):
            problems.append(f"asset {rel!r}: an added object's assets are files of its own folder "
                            f"({objects[0]}/<file>)")
    if (ASSET_DIR / objects[0]).exists():
        problems.append(f"the shipped assets have a folder {objects[0]}/ already; choose another object name")
    return problems


def _write_assets(folder: Path, assets: dict) -> None:
    for rel, data in assets.items():
        path = folder / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(data)


def entry_asset_dir(layer: Path, name: str) -> Path:
    """Where the user layer keeps the assets of its entry ``name``: ``<layer>/assets/<name>``."""
    from .assets import LAYER_ASSET_DIR

    return Path(layer) / LAYER_ASSET_DIR / name


def _store_assets(layer: Path, name: str, assets: dict) -> Path:
    """Put the entry's assets in ``<layer>/assets/<name>`` at once: written into a
    temporary folder beside it (files synced), which then takes the folder's name (a
    leftover folder of that name, whose entry has no Turtle file, is replaced)."""
    final = entry_asset_dir(layer, name)
    final.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{name}-", suffix=".tmp", dir=final.parent))
    try:
        for rel, data in assets.items():
            path = tmp / Path(rel).name
            with open(path, "wb") as f:
                f.write(data)
                f.flush()
                os.fsync(f.fileno())
            os.chmod(path, 0o644)
        os.chmod(tmp, 0o755)
        if final.exists():  # an orphan of an interrupted add or remove (checked: no Turtle names it)
            shutil.rmtree(final)
        os.replace(tmp, final)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return final


LOCK_NAME = ".lock"


@contextmanager
def directory_lock(folder: Path, *, wait: bool = True) -> Iterator[None]:
    """Hold a directory's exclusive lock (``fcntl.flock`` on ``<folder>/.lock``, created with
    the directory); without ``wait``, BlockingIOError at once when another process holds
    it.  The lock goes with the process that holds it, however it ends."""
    import fcntl

    folder.mkdir(parents=True, exist_ok=True)
    fd = os.open(folder / LOCK_NAME, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o666)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX if wait else fcntl.LOCK_EX | fcntl.LOCK_NB)
        yield
    finally:
        os.close(fd)  # releases the lock


@contextmanager
def layer_lock(layer: Path) -> Iterator[None]:
    """Hold the layer's exclusive lock (:func:`directory_lock`): ``kb add`` and ``kb
    remove`` change the layer under it, so that two concurrent changes are serialised and
    the second one's checks see the first."""
    with directory_lock(layer):
        yield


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


def write_atomically(target: Path, text: str) -> None:
    """Write ``text`` to ``target`` via a temporary file in the same directory + os.replace,
    so that a reader (of the layer, of a campaign) never sees half a file."""
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.stem}-", suffix=".tmp", dir=target.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes it 0600; the file is an ordinary one
        os.replace(tmp, target)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def remove_entry(name: str, *, layer_dir: Optional[PathLike] = None,
                 cache_dir: Optional[PathLike] = None) -> LayerEntry:
    """Remove the object or robot ``name`` from the user layer: delete the layer file that
    describes it, and return what it was.

    Refused (:class:`ExtensionError`, nothing deleted) for a name that is not in the layer
    (a shipped one, or an unknown name), for a file that describes others too, and when
    the rest of the layer needs the file (another layer file uses a class or individual it
    declares: the remaining files must load and be consistent without it).  The checks and
    the deletion are done under the layer's lock (:func:`layer_lock`).  The file may be one
    that changes shipped facts (placed in the layer by hand): removing it is how such a
    layer is repaired.
    """
    layer = Path(layer_dir) if layer_dir is not None else default_layer_dir()
    if not layer.is_dir():
        return _remove_checked(name, layer, cache_dir=cache_dir)  # refused: nothing to remove
    with layer_lock(layer):
        return _remove_checked(name, layer, cache_dir=cache_dir)


def _remove_checked(name: str, layer: Path, *, cache_dir) -> LayerEntry:
    """:func:`remove_entry`'s checks and the deletion (under the layer's lock)."""
    files = layer_files(layer)
    for path in files:  # a file that does not parse cannot be matched: say so
        try:
            Graph().parse(str(path), format="turtle")
        except Exception as e:
            raise ExtensionError([f"{path}: not valid Turtle: {_parse_error(e)}"], source=name) from None
    entries = layer_entries(files)
    entry = entries.get(name)
    if entry is None:
        shipped = KnowledgeBase.load(list(SHIPPED_FILES), cache_dir=cache_dir)
        where = ("is shipped with robohow, not in the user layer" if name in (*shipped.objects(), *shipped.robots())
                 else "is neither an object nor a robot of the user layer")
        known = ", ".join(f"{n} ({e.kind})" for n, e in sorted(entries.items())) or "none"
        raise ExtensionError([f"{name} {where} ({layer}; it holds: {known})"], source=name)
    described = sorted(n for n, e in entries.items() if e.path == entry.path)
    if described != [name]:
        raise ExtensionError([f"{entry.path} describes {', '.join(described)}: remove the file by hand "
                              "to remove them all"], source=name)
    others = [f for f in files if f != entry.path]
    if others:  # what stays must stand on its own
        g = Graph().parse(str(entry.path), format="turtle")
        declared = {s for s in g.subjects() if isinstance(s, URIRef)}
        for other in others:
            og = Graph().parse(str(other), format="turtle")
            used = {o for o in og.objects() if o in declared} | {p for p in og.predicates() if p in declared}
            if used:
                raise ExtensionError([f"{other.name} uses {', '.join(sorted(KnowledgeBase.name(u) for u in used))}, "
                                      f"declared in {entry.path.name}: remove it first"], source=name)
        try:
            KnowledgeBase.load([*SHIPPED_FILES, *others], cache_dir=cache_dir)
        except ReasonerUnavailableError:
            raise
        except KnowledgeBaseError as e:
            raise ExtensionError([f"the rest of the layer needs {entry.path.name}: without it, {e}"],
                                 source=name) from None
    entry.path.unlink()  # the entry is gone with its Turtle; then its assets
    assets = entry_asset_dir(layer, name)
    if assets.is_dir():
        shutil.rmtree(assets, ignore_errors=True)
    return entry


@dataclass(frozen=True)
class LayerEntry:
    """An object or a robot of the user layer: ``kind`` is ``"object"`` or ``"robot"``."""

    name: str
    kind: str
    path: Path


def layer_entries(files: Sequence[Path]) -> dict[str, LayerEntry]:
    """Name -> the object (an individual with an rh:sceneName) or robot (an rh:Platform)
    a layer file describes, and the file (files that do not parse are skipped: loading the
    knowledge base reports them)."""
    out: dict[str, LayerEntry] = {}
    for path in files:
        g = Graph()
        try:
            g.parse(str(path), format="turtle")
        except Exception:
            continue
        for kind, subjects in (("object", g.subjects(RH.sceneName, None)),
                               ("robot", g.subjects(RDF.type, RH.Platform))):
            for s in set(subjects):
                if isinstance(s, URIRef):
                    out[KnowledgeBase.name(s)] = LayerEntry(KnowledgeBase.name(s), kind, path)
    return out
