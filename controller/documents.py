"""Reading a JSON or YAML document from a user's file, within bounds.

Every program file (``robohow validate``, ``run --program``) and every object file of
``robohow kb add`` is read here, and nowhere else, so that a hostile or broken file is bad
input (a :class:`DocumentError` naming the file and the problem) and never a hang, a
memory blow-up or an internal error:

* **size**: at most :data:`MAX_DOCUMENT_BYTES` (4 MiB).  At most that many bytes plus one
  are read, so ``/dev/zero``, a FIFO or a growing file are refused as soon as they pass
  the cap, without reading them to the end.
* **nesting**: at most :data:`MAX_DEPTH` (64) levels of lists and mappings.  The depth of
  a JSON text is counted with a flat scan before ``json`` (whose parser recurses) sees
  it; YAML's composer is stopped at the level that passes the cap.
* **YAML aliases** (``*name``) are allowed but bounded: the nodes they stand for, counted
  as if expanded, may not exceed :data:`MAX_ALIAS_NODES` (100 000), and an alias of a
  node that contains itself is refused.  A "billion laughs" file is refused after
  composing a few hundred nodes, in little memory.
* **duplicate keys** in a mapping are an error naming the key and the line (YAML's
  default and JSON's keep the last value silently).

Error messages name the file, the line where one is known and the limit; they never
render the document's content beyond a key.
"""
from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any, Optional

import yaml

__all__ = ["DocumentError", "MAX_ALIAS_NODES", "MAX_DEPTH", "MAX_DOCUMENT_BYTES",
           "brief", "parse_json", "parse_yaml", "read_document", "read_text"]

MAX_DOCUMENT_BYTES = 4 * 1024 * 1024  #: the size cap of a program or object file (4 MiB)
MAX_DEPTH = 64                        #: nesting levels of lists and mappings allowed
MAX_ALIAS_NODES = 100_000             #: nodes that YAML aliases may stand for, in all

YAML_SUFFIXES = (".yaml", ".yml")


class DocumentError(ValueError):
    """A document that cannot be read or parsed, or that passes a limit.

    ``str(error)`` is one line: ``"<file>: <problem>"``; ``problem`` is the part after
    the file name (``"not valid YAML: line 3, column 1: ..."``).
    """

    def __init__(self, problem: str, *, source: Optional[str] = None):
        self.problem = problem
        self.source = source
        super().__init__(f"{source}: {problem}" if source else problem)


def _size(n: int) -> str:
    return f"{n // (1024 * 1024)} MiB" if n % (1024 * 1024) == 0 else f"{n} bytes"


def read_text(path, *, max_bytes: int = MAX_DOCUMENT_BYTES) -> str:
    """The UTF-8 text of ``path``, read up to ``max_bytes`` + 1 bytes.

    Raises :class:`DocumentError` for an unreadable file, a file larger than
    ``max_bytes`` (a device or pipe that does not end is refused at the cap) and for
    text that is not UTF-8.
    """
    path = Path(path)
    try:
        with open(path, "rb") as f:
            data = f.read(max_bytes + 1)
    except OSError as e:
        raise DocumentError(f"cannot read: {e.strerror or e}", source=str(path)) from None
    if len(data) > max_bytes:
        raise DocumentError(f"larger than {_size(max_bytes)}, the limit for a program or object file",
                            source=str(path))
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as e:
        raise DocumentError(f"not UTF-8 text: {e.reason} at byte {e.start}", source=str(path)) from None


def read_document(path, *, max_bytes: int = MAX_DOCUMENT_BYTES, max_depth: int = MAX_DEPTH) -> Any:
    """The data of the JSON or YAML file ``path`` (YAML for ``.yaml``/``.yml``, else JSON),
    within the limits of this module; raises :class:`DocumentError`."""
    path = Path(path)
    text = read_text(path, max_bytes=max_bytes)
    if path.suffix.lower() in YAML_SUFFIXES:
        return parse_yaml(text, source=str(path), max_depth=max_depth)
    return parse_json(text, source=str(path), max_depth=max_depth)


# ------------------------------------------------------------------------------------------
# JSON
# ------------------------------------------------------------------------------------------
_JSON_TOKENS = re.compile(r'"(?:[^"\\]|\\.)*"|[\[\]{}]', re.DOTALL)


def _json_depth_problem(text: str, max_depth: int) -> Optional[str]:
    """Where the JSON text nests deeper than ``max_depth``, by a flat scan of its brackets
    outside strings (``json`` itself recurses and would raise RecursionError)."""
    if text.count("[") + text.count("{") <= max_depth:
        return None  # cannot be that deep: the common case costs two counts
    depth = 0
    for m in _JSON_TOKENS.finditer(text):
        c = m.group()
        if c in "[{":
            depth += 1
            if depth > max_depth:
                line = text.count("\n", 0, m.start()) + 1
                return f"nested deeper than {max_depth} levels (line {line})"
        elif c in "]}":
            depth -= 1
    return None


class _DuplicateKey(Exception):
    def __init__(self, key: str):
        self.key = key


def _no_duplicates(pairs: list) -> dict:
    out: dict = {}
    for k, v in pairs:
        if k in out:
            raise _DuplicateKey(k)
        out[k] = v
    return out


def _json_duplicate_line(text: str) -> Optional[int]:
    """The line of the object holding the first duplicate key (a second, rare pass with
    the pure-Python scanner, which tells where each object starts)."""
    from json.decoder import JSONObject
    from json.scanner import py_make_scanner

    decoder = json.JSONDecoder(object_pairs_hook=_no_duplicates)

    def parse_object(s_and_end, *args, **kwargs):
        try:
            return JSONObject(s_and_end, *args, **kwargs)
        except _DuplicateKey as e:
            if not hasattr(e, "line"):
                e.line = s_and_end[0].count("\n", 0, s_and_end[1]) + 1
            raise

    decoder.parse_object = parse_object
    decoder.scan_once = py_make_scanner(decoder)
    try:
        decoder.decode(text)
    except _DuplicateKey as e:
        return getattr(e, "line", None)
    except ValueError:
        return None
    return None


def parse_json(text: str, *, source: Optional[str] = None, max_depth: int = MAX_DEPTH) -> Any:
    """Parse JSON text: depth-capped, duplicate keys refused; raises :class:`DocumentError`."""
    problem = _json_depth_problem(text, max_depth)
    if problem:
        raise DocumentError(problem, source=source)
    try:
        return json.loads(text, object_pairs_hook=_no_duplicates)
    except _DuplicateKey as e:
        line = _json_duplicate_line(text)
        where = f" in the object starting on line {line}" if line else ""
        raise DocumentError(f"duplicate key {brief(e.key)}{where}", source=source) from None
    except json.JSONDecodeError as e:
        raise DocumentError(f"not valid JSON: {e.msg}: line {e.lineno} column {e.colno} (char {e.pos})",
                            source=source) from None
    except (ValueError, RecursionError) as e:  # e.g. an integer of more than 4300 digits
        raise DocumentError(f"not valid JSON: {' '.join(str(e).split())[:200]}", source=source) from None


# ------------------------------------------------------------------------------------------
# YAML
# ------------------------------------------------------------------------------------------
class _BoundedLoader(yaml.SafeLoader):
    """PyYAML's safe loader with a nesting cap, bounded aliases and no duplicate keys.

    Each composed node is measured (nodes counted as if aliases were expanded, height);
    an alias adds its target's count to a running total.  The composer recurses once
    per level, so the depth is checked on the way down, before Python's stack is at risk.
    """

    max_depth = MAX_DEPTH
    max_alias_nodes = MAX_ALIAS_NODES

    def __init__(self, stream):
        super().__init__(stream)
        self._depth = 0
        self._aliased = 0
        self._measure: dict[int, tuple[int, int]] = {}  # id(node) -> (expanded nodes, height)

    def _fail(self, problem: str, mark) -> None:
        where = f"line {mark.line + 1}: " if mark is not None else ""
        raise DocumentError(f"{where}{problem}")

    def compose_node(self, parent, index):
        if self.check_event(yaml.AliasEvent):
            event = self.peek_event()
            target = self.anchors.get(event.anchor)
            if target is not None:
                measured = self._measure.get(id(target))
                if measured is None:
                    self._fail(f"the alias *{event.anchor} refers to a node that contains it", event.start_mark)
                size, height = measured
                self._aliased += size
                if self._aliased > self.max_alias_nodes:
                    self._fail(f"aliases stand for more than {self.max_alias_nodes} nodes "
                               f"(at *{event.anchor})", event.start_mark)
                if self._depth + height > self.max_depth:
                    self._fail(f"nested deeper than {self.max_depth} levels (through *{event.anchor})",
                               event.start_mark)
            return super().compose_node(parent, index)  # an unknown alias: PyYAML's error
        self._depth += 1
        if self._depth > self.max_depth:
            self._fail(f"nested deeper than {self.max_depth} levels", self.peek_event().start_mark)
        try:
            node = super().compose_node(parent, index)
        finally:
            self._depth -= 1
        self._measure[id(node)] = self._measure_node(node)
        return node

    def _measure_node(self, node) -> tuple[int, int]:
        if isinstance(node, yaml.ScalarNode):
            return 1, 1
        children = node.value if isinstance(node, yaml.SequenceNode) else [n for kv in node.value for n in kv]
        size, height = 1, 0
        for child in children:
            s, h = self._measure.get(id(child), (1, 1))
            size += s
            height = max(height, h)
        return size, height + 1

    def construct_mapping(self, node, deep=False):
        if isinstance(node, yaml.MappingNode):
            seen: dict[Any, int] = {}
            for key_node, _ in node.value:
                if key_node.tag == "tag:yaml.org,2002:merge":
                    continue  # `<<: *base` keys are merged, then overridden: not duplicates
                key = self.construct_object(key_node, deep=True)
                try:
                    first = seen.get(key)
                except TypeError:  # an unhashable key: PyYAML reports it
                    continue
                line = key_node.start_mark.line + 1
                if first is not None:
                    raise DocumentError(f"duplicate key {brief(key)} on line {line} "
                                        f"(first on line {first})")
                seen[key] = line
        return super().construct_mapping(node, deep=deep)


def _yaml_problem(e: yaml.YAMLError) -> str:
    """PyYAML's error as one line: ``line 5, column 3: <problem> (<context> started on line 2)``."""
    if isinstance(e, yaml.MarkedYAMLError):
        mark = e.problem_mark or e.context_mark
        where = f"line {mark.line + 1}, column {mark.column + 1}: " if mark else ""
        what = e.problem or e.context or "syntax error"
        if e.context and e.problem:
            started = (f" started on line {e.context_mark.line + 1}"
                       if e.context_mark and e.context_mark is not mark else "")
            what += f" ({e.context}{started})"
        return " ".join(f"{where}{what}".split())
    return " ".join(str(e).split())[:200]


def parse_yaml(text: str, *, source: Optional[str] = None, max_depth: int = MAX_DEPTH) -> Any:
    """Parse one YAML document (safe tags only) within the limits; raises :class:`DocumentError`."""
    loader = _BoundedLoader(text)
    loader.max_depth = max_depth
    try:
        return loader.get_single_data()
    except DocumentError as e:
        raise DocumentError(e.problem, source=source) from None
    except yaml.YAMLError as e:
        raise DocumentError(f"not valid YAML: {_yaml_problem(e)}", source=source) from None
    except RecursionError:  # a safeguard: the depth cap stops the composer first
        raise DocumentError(f"nested deeper than {max_depth} levels", source=source) from None
    except (ValueError, OverflowError) as e:  # PyYAML's constructors: 2020-13-45, a 5000-digit int
        raise DocumentError(f"not valid YAML: {' '.join(str(e).split())[:200]}", source=source) from None
    finally:
        loader.dispose()


def brief(value: Any, limit: int = 60) -> str:
    """``repr(value)`` shortened (a few items, ``limit`` characters a string): for naming a
    value in an error message without rendering a document (or what its aliases expand to)."""
    import reprlib

    r = reprlib.Repr()
    r.maxstring = r.maxother = limit
    r.maxlevel, r.maxlist, r.maxdict = 2, 4, 4
    return r.repr(value)
