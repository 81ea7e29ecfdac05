"""The short YAML form of furniture for ``robohow kb add``: read and checked here
(:func:`read_short_form`), written as Turtle by :mod:`ontology.furniture`
(:func:`short_form_turtle`).

A chest has ``body`` and either ``drawer`` + ``handle`` (one drawer) or ``drawers`` (a list,
top to bottom, each with a ``name`` and a ``handle``; ``target`` names the one tasks act on);
a cupboard has ``body`` and ``door`` (its ``hinge``, left or right as one faces it, and its
``handle``, ``offset`` from the free edge).  Every length in m, mass in kg, force in N, angle
in rad; numbers are kept as the YAML's digits (exact decimals).  VOCABULARY.md ("The user
layer") shows the form; unknown keys, missing keys, wrong types and parts that do not fit
are errors naming the key.
"""
from __future__ import annotations

import difflib
import math
import re
from decimal import Decimal
from typing import Optional

from .furniture import TWO, ZERO, BodySpec, DoorSpec, DrawerSpec, HandleSpec, chest_turtle, cupboard_turtle, file_header

__all__ = ["read_short_form", "short_form_turtle", "ShortFormError", "TOP_KEYS"]


_OBJECT_NAME = re.compile(r"[a-z][a-z0-9_]*\Z")
_IDENTIFIER = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")
_CLASS_NAME = re.compile(r"[A-Z][A-Za-z0-9]*\Z")

#: key -> whether 0 is allowed (else the number must be positive); "?" marks an optional key
BODY_KEYS = {"width": False, "depth": False, "height": False, "wall_thickness": False}
DRAWER_KEYS = {"height": False, "clearance": True, "mass": False, "travel": False, "resistance": True}
HANDLE_KEYS = {"length": False, "thickness": False, "standoff": False, "friction": True, "offset?": "any",
               "height?": False}
DOOR_KEYS = {"hinge": "text", "thickness": False, "mass": False, "travel": False, "resistance": True,
             "damping?": True, "clearance?": True}
STRINGS = {"object": True, "class": False, "label": False, "description": False, "scene_name": False,
           "target": False}  # key -> required
TOP_KEYS = [*STRINGS, "support_height", "body", "drawer", "handle", "drawers", "door"]


def _brief(value) -> str:
    from controller.documents import brief

    return brief(value)


def _strings(data: dict, keys: dict, errors: list) -> dict:
    """The text fields ``keys`` (name -> required) of ``data``, stripped; a missing required
    one, an empty or non-text value and an ``object`` that is no lower-case name are errors."""
    strings = {}
    for key, required in keys.items():
        if key not in data:
            if required:
                errors.append(f"{key}: missing")
            continue
        value = data[key]
        if not isinstance(value, str) or not value.strip():
            errors.append(f"{key}: must be a non-empty string, not {_brief(value)}")
            continue
        strings[key] = value.strip()
    name = strings.get("object")
    if name is not None and not _OBJECT_NAME.match(name):
        errors.append(f"object: {_brief(name)} is not a lower-case name (a-z, 0-9, _; starting with a letter)")
    return strings


def _unknown(key: str, known, prefix: str = "") -> str:
    known = [k.rstrip("?") for k in known]
    close = difflib.get_close_matches(key[len(prefix):], known, n=1)
    hint = f"; did you mean {prefix}{close[0]}?" if close else ""
    return f"{key}: unknown key (known: {', '.join(prefix + k for k in known)}){hint}"


def _number(key: str, value, zero_ok, errors: list) -> Optional[Decimal]:
    """``value`` as an exact decimal (the YAML's digits), or None after reporting why not."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        errors.append(f"{key}: must be a number, not {_brief(value)}")
        return None
    if not math.isfinite(value):
        errors.append(f"{key}: must be a finite number, not {_brief(value)}")
        return None
    number = Decimal(repr(value)) if isinstance(value, float) else Decimal(value)
    if zero_ok != "any" and (number < 0 or (number == 0 and not zero_ok)):
        errors.append(f"{key}: must be {'non-negative' if zero_ok else 'positive'}, not {_brief(value)}")
        return None
    return number


def _section(data: dict, name: str, keys: dict, errors: list) -> Optional[dict]:
    """The mapping ``data[name]`` checked against ``keys`` (values as Decimals or strings)."""
    block = data.get(name)
    if block is None:
        errors.append(f"{name}: missing (keys: {', '.join(k.rstrip('?') for k in keys)})")
        return None
    if not isinstance(block, dict):
        errors.append(f"{name}: must be a mapping of {', '.join(k.rstrip('?') for k in keys)}, not {_brief(block)}")
        return None
    plain = {k.rstrip("?"): v for k, v in keys.items()}
    for key in block:
        if not isinstance(key, str) or key not in plain:
            errors.append(_unknown(f"{name}.{_brief(key) if not isinstance(key, str) else key}", keys, f"{name}."))
    out = {}
    for key, kind in keys.items():
        optional, key = key.endswith("?"), key.rstrip("?")
        if key not in block:
            if not optional:
                errors.append(f"{name}.{key}: missing")
            continue
        if kind == "text":
            if not isinstance(block[key], str):
                errors.append(f"{name}.{key}: must be a string, not {_brief(block[key])}")
            else:
                out[key] = block[key]
            continue
        number = _number(f"{name}.{key}", block[key], kind, errors)
        if number is not None:
            out[key] = number
    return out


def _handle(block: Optional[dict]) -> Optional[HandleSpec]:
    if block is None or not {"length", "thickness", "standoff", "friction"} <= set(block):
        return None
    return HandleSpec(block["length"], block["thickness"], block["standoff"], block["friction"],
                      block.get("offset", ZERO), block.get("height"))


def short_form_turtle(data: dict, *, source: str) -> str:
    """The Turtle of an object in the short form (see :func:`read_short_form`)."""
    kind, spec = read_short_form(data)
    header = file_header(spec["o"], spec["label"], source)
    try:
        if kind == "cupboard":
            return header + cupboard_turtle(source=source, **spec)
        return header + chest_turtle(source=source, **spec)
    except ValueError as exc:  # a drawer that does not fit, an unknown target
        raise ShortFormError([str(exc)]) from None


class ShortFormError(ValueError):
    """One message per problem of a short-form description, each naming its key."""

    def __init__(self, errors):
        self.errors = list(errors)
        super().__init__("; ".join(self.errors))


def read_short_form(data: dict) -> tuple[str, dict]:
    """Check a short-form description (a mapping parsed from YAML) and return its kind
    (``chest`` or ``cupboard``) and the keyword arguments of :func:`chest_turtle` /
    :func:`cupboard_turtle`.

    A chest has ``body`` and either ``drawer`` + ``handle`` (one drawer) or ``drawers`` (a
    list, top to bottom, each with a ``name`` and a ``handle``; ``target`` names the one
    tasks act on, default the first); a cupboard has ``body`` and ``door`` (with its
    ``hinge``, left or right as one faces it, and its ``handle``, ``offset`` from the free
    edge).  Raises :class:`ShortFormError` listing every problem, each naming its key.
    """
    errors: list[str] = []
    for key in data:
        if not isinstance(key, str) or key not in TOP_KEYS:
            errors.append(_unknown(key if isinstance(key, str) else _brief(key), TOP_KEYS))
    strings = _strings(data, STRINGS, errors)
    name = strings.get("object")
    body = _section(data, "body", BODY_KEYS, errors)
    support = _number("support_height", data["support_height"], True, errors) if "support_height" in data else ZERO
    forms = [k for k in ("drawer", "drawers", "door") if k in data]
    kind = "cupboard" if forms == ["door"] else "chest"
    if len(forms) != 1:
        errors.append("a chest has a drawer (with its handle) or a list of drawers, a cupboard a door: "
                      + (f"not {', '.join(forms)} together" if forms else "none is given"))
    cls = strings.get("class", "Cabinet" if kind == "cupboard" else "ChestOfDrawers")
    cls = cls[3:] if cls.startswith("rh:") else cls
    if not _CLASS_NAME.match(cls):
        errors.append(f"class: {_brief(cls)} is not an rh: class name (CamelCase, like ChestOfDrawers)")
    scene = strings.get("scene_name", name)
    if scene is not None and not _IDENTIFIER.match(scene):
        errors.append(f"scene_name: {_brief(scene)} is not an identifier (letters, digits, _)")
    drawers, door = [], None
    if "drawer" in data:
        d = _section(data, "drawer", DRAWER_KEYS, errors)
        h = _handle(_section(data, "handle", HANDLE_KEYS, errors))
        if d is not None and h is not None and len(d) == len(DRAWER_KEYS):
            drawers.append(DrawerSpec("top", d["height"], d["clearance"], d["mass"], d["travel"], d["resistance"], h))
    elif "handle" in data:
        errors.append("handle: goes with drawer (one drawer); each of drawers has its own handle")
    if "drawers" in data:
        items = data["drawers"]
        if not isinstance(items, list) or not items:
            errors.append(f"drawers: must be a list of drawers, not {_brief(items)}")
            items = []
        seen = set()
        for i, item in enumerate(items):
            where = f"drawers.{i}"
            if not isinstance(item, dict):
                errors.append(f"{where}: must be a mapping, not {_brief(item)}")
                continue
            dname = item.get("name")
            if not isinstance(dname, str) or not _OBJECT_NAME.match(dname):
                errors.append(f"{where}.name: a lower-case name is needed, not {_brief(dname)}")
            elif dname in seen:
                errors.append(f"{where}.name: {dname!r} names two drawers")
            seen.add(dname)
            d = _section({where: {k: v for k, v in item.items() if k not in ("name", "handle")}}, where,
                         DRAWER_KEYS, errors)
            h = _handle(_section({f"{where}.handle": item.get("handle")}, f"{where}.handle", HANDLE_KEYS, errors))
            if d is not None and h is not None and len(d) == len(DRAWER_KEYS) and isinstance(dname, str):
                drawers.append(DrawerSpec(dname, d["height"], d["clearance"], d["mass"], d["travel"],
                                          d["resistance"], h))
    if "target" in strings and "drawers" not in data:
        errors.append("target: names one of drawers (a chest with several)")
    elif "target" in strings and drawers and strings["target"] not in [d.name for d in drawers]:
        errors.append(f"target: {_brief(strings['target'])} is none of the drawers "
                      f"({', '.join(d.name for d in drawers)})")
    if "door" in data:
        block = data["door"]
        own = {"door": {k: v for k, v in block.items() if k != "handle"}} if isinstance(block, dict) else data
        d = _section(own, "door", DOOR_KEYS, errors)
        h = _handle(_section({"door.handle": block.get("handle") if isinstance(block, dict) else None},
                             "door.handle", HANDLE_KEYS, errors))
        required = [k for k in DOOR_KEYS if not k.endswith("?")]
        if d is not None and h is not None and all(k in d for k in required):
            if d["hinge"] not in ("left", "right"):
                errors.append(f"door.hinge: {_brief(d['hinge'])} is neither left nor right (as one faces the door)")
            door = DoorSpec(d["hinge"], d["thickness"], d["mass"], d["travel"], d["resistance"], h,
                            d.get("clearance", Decimal("0.004")), d.get("damping", ZERO))
    if body is not None and len(body) == len(BODY_KEYS):
        b = BodySpec(body["width"], body["depth"], body["height"], body["wall_thickness"])
        stack = sum((d.height + 2 * d.clearance + b.wall for d in drawers), ZERO) + b.wall
        if drawers and stack > b.height:
            errors.append(f"drawers: their fronts, clearances and rails take {stack} m, more than the body's height {b.height} m")
        for d in drawers:
            if d.handle.length > b.width - 2 * b.wall:
                errors.append(f"handle of the {d.name} drawer: {d.handle.length} m is longer than the drawer front")
            if abs(d.handle.offset) + d.handle.length / TWO > (b.width - 2 * b.wall) / TWO:
                errors.append(f"handle of the {d.name} drawer: offset {d.handle.offset} m puts it beyond the front")
            if not ZERO < d.travel < b.depth:
                errors.append(f"travel of the {d.name} drawer: {d.travel} m must be below the body's depth {b.depth} m")
            if d.handle.height is not None:
                errors.append(f"handle of the {d.name} drawer: height is for a door's handle (a drawer's is centred)")
        if door is not None:
            h, wd, hd = door.handle, b.width - door.clearance, b.height - door.clearance
            hz = h.height if h.height is not None else hd / TWO
            if not ZERO <= h.offset <= wd:
                errors.append(f"door.handle.offset: {h.offset} m from the free edge is off the {wd} m wide door")
            if not (h.length / TWO <= hz <= hd - h.length / TWO):
                errors.append(f"door.handle: a {h.length} m bar at {hz} m up does not fit on the {hd} m high door")
            if not ZERO < door.travel <= Decimal("3.1416"):
                errors.append(f"door.travel: {door.travel} rad must be in (0, pi]")
    if errors:
        raise ShortFormError(errors)
    common = dict(o=name, cls=cls, label=strings.get("label", name.replace("_", " ")),
                  description=strings.get("description"), scene=scene, body=b, support=support)
    if kind == "cupboard":
        return kind, {**common, "door": door}
    return kind, {**common, "drawers": drawers, "target": strings.get("target")}
