"""The short YAML form of a printer for ``robohow kb add``: a body, an upper cover on a
hinge at the back, a paper tray with a bar handle, a power button that latches the printer
on, and the front's picture (the recognition model).  Read and checked here
(:func:`read_printer_form`), written as Turtle with its assets (:func:`printer_entry`).

::

    object: compact_printer
    label: compact printer                     # optional, like the furniture form's
    description: ...                           # optional
    scene_name: compact_printer                # optional (default: the object name)
    support_height: 0.60                       # optional: the desk it is meant for
    refine_estimate_within: 1.3                # optional: how close the camera re-estimates it [m]
    body: {width: 0.38, depth: 0.34, height: 0.22, mass: 8.0}   # the housing below the cover
    printer:
      texture: compact_printer_front.png       # the front as the camera sees it, cover included
      cover:  {thickness: 0.03, lip: 0.04, mass: 0.4, travel: 1.75, resistance: 0.3}
      tray:   {height: 0.07, width: 0.32, bottom: 0.02, mass: 0.6, travel: 0.22, resistance: 5.0,
               handle: {length: 0.12, thickness: 0.02, standoff: 0.04, friction: 1.0}}
      button: {side: left, inset: 0.055, drop: 0.05, radius: 0.015}

Everything else follows from these numbers as in the shipped ``rh:printer``
(``ontology/objects.ttl``): the tray slides out of the front along body x from ``bottom``
above the base (value = opening [m]); the cover hinges at the back top edge of the body
(axis -y: a positive angle lifts its front) and overhangs the front by ``lip``; the button
stands 1 cm out of the face, ``inset`` from the ``side`` edge (left or right as one faces
it) and ``drop`` below the cover's seam, on a 4 mm spring-loaded travel that latches the
printer on past 3.5 mm (``<scene>/power_on``), a status light 5 cm towards the middle
shows it; the lid's grip point is 1 cm behind the lip's edge, 1.5 cm under it; the robot's
stand point is 1 m in front of the face.

``texture`` is either the name of an image file next to the YAML file (PNG or JPEG, at
most :data:`MAX_TEXTURE_BYTES`, :data:`MAX_TEXTURE_PX` px a side, its aspect that of the
front: ``width`` by ``height`` + the cover's ``thickness``; a plain relative path inside
the YAML's folder), or a mapping ``{brand, model, seed, body, cover, ink, ...}`` from which the
front is drawn like the shipped printer's (:func:`ontology.assets.front_texture`; also
``layout``: ``panel`` as the shipped one, or ``grid``, and ``tray_label``; the
button and the tray where the model puts them).  Either way the layer entry gets
``<object>/front_texture.png`` (1024 px wide) and the textured skin drawn from it,
``<object>/<object>.obj`` (+ ``.mtl``, ``_atlas.png``): :mod:`ontology.extension` stores
them in ``<layer>/assets/<object>/`` with the Turtle.
"""
from __future__ import annotations

import io
import os
import re
from decimal import Decimal
from pathlib import Path
from typing import Optional

from .furniture import HALF_PI, ZERO, _n, _text, file_header
from .short_form import ShortFormError, _brief, _number, _strings, _unknown

__all__ = ["is_printer_form", "read_printer_form", "printer_entry", "PRINTER_TOP_KEYS",
           "MAX_TEXTURE_BYTES", "MAX_TEXTURE_PX", "TEXTURE_WIDTH_PX", "texture_problem"]

MAX_TEXTURE_BYTES = 8 * 1024 * 1024  #: the largest texture file ``kb add`` reads
MAX_TEXTURE_PX = 4096  #: the largest side of a texture image [px]
MIN_TEXTURE_PX = 64
TEXTURE_WIDTH_PX = 1024  #: the stored front texture's width [px]
ASPECT_TOLERANCE = 0.03  #: relative difference allowed between the image's and the front's aspect

_IDENTIFIER = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")
_CLASS_NAME = re.compile(r"[A-Z][A-Za-z0-9]*\Z")

PRINTER_TOP_KEYS = ["object", "class", "label", "description", "scene_name", "support_height",
                    "refine_estimate_within", "body", "printer"]
BODY_KEYS = {"width": False, "depth": False, "height": False, "mass": False}
PRINTER_KEYS = ["texture", "cover", "tray", "button"]
COVER_KEYS = {"thickness": False, "lip": False, "mass": False, "travel": False, "resistance": True}
TRAY_KEYS = {"height": False, "width": False, "bottom": True, "mass": False, "travel": False, "resistance": True}
HANDLE_KEYS = {"length": False, "thickness": False, "standoff": False, "friction": True}
BUTTON_KEYS = {"side": "text", "inset": False, "drop": False, "radius": False}
STYLE_KEYS = {"brand": "text", "model": "text", "seed": "int", "body": "rgb", "cover": "rgb", "ink": "rgb",
              "layout": "text", "tray_label": "text"}

D = Decimal


def is_printer_form(data) -> bool:
    """Whether a parsed YAML mapping is the printer form (it has a ``printer`` block)."""
    return isinstance(data, dict) and "printer" in data


def _block(parent: dict, key: str, where: str, keys: dict, errors: list, *, extra=()) -> Optional[dict]:
    """``parent[key]`` checked against ``keys`` (numbers as Decimals, ``text`` as strings);
    ``extra`` keys are allowed and returned as they are."""
    block = parent.get(key)
    names = [*keys, *extra]
    if block is None:
        errors.append(f"{where}: missing (keys: {', '.join(names)})")
        return None
    if not isinstance(block, dict):
        errors.append(f"{where}: must be a mapping of {', '.join(names)}, not {_brief(block)}")
        return None
    for k in block:
        if not isinstance(k, str) or k not in names:
            errors.append(_unknown(f"{where}.{k if isinstance(k, str) else _brief(k)}", names, f"{where}."))
    out = {k: block[k] for k in extra if k in block}
    for k, kind in keys.items():
        if k not in block:
            errors.append(f"{where}.{k}: missing")
            continue
        if kind == "text":
            if not isinstance(block[k], str) or not block[k].strip():
                errors.append(f"{where}.{k}: must be a non-empty string, not {_brief(block[k])}")
            else:
                out[k] = block[k].strip()
            continue
        number = _number(f"{where}.{k}", block[k], kind, errors)
        if number is not None:
            out[k] = number
    return out if all(k in out for k in keys) else None


def _style(block, errors: list) -> Optional[dict]:
    """The drawn texture's style (``printer.texture`` as a mapping)."""
    out = {}
    for k in block:
        if not isinstance(k, str) or k not in STYLE_KEYS:
            errors.append(_unknown(f"printer.texture.{k if isinstance(k, str) else _brief(k)}", STYLE_KEYS,
                                   "printer.texture."))
    for k, kind in STYLE_KEYS.items():
        if k not in block:
            continue
        v, where = block[k], f"printer.texture.{k}"
        if kind == "text":
            if not isinstance(v, str) or not v.strip() or len(v) > 40:
                errors.append(f"{where}: must be a string of 1 to 40 characters, not {_brief(v)}")
            elif k == "layout" and v.strip() not in ("panel", "grid"):
                errors.append(f"{where}: {_brief(v)} is neither panel (display, keys, barcode) nor grid "
                              "(vents, a code matrix, stripes)")
            else:
                out[k] = v.strip()
        elif kind == "int":
            if isinstance(v, bool) or not isinstance(v, int) or not 0 <= v < 2 ** 32:
                errors.append(f"{where}: must be a whole number from 0 to 2^32 - 1, not {_brief(v)}")
            else:
                out[k] = v
        else:
            if (not isinstance(v, list) or len(v) != 3
                    or not all(isinstance(c, int) and not isinstance(c, bool) and 0 <= c <= 255 for c in v)):
                errors.append(f"{where}: must be three whole numbers from 0 to 255 (r, g, b), not {_brief(v)}")
            else:
                out[k] = tuple(v)
    return out


def read_printer_form(data: dict) -> dict:
    """Check a printer description (a mapping parsed from YAML, module docstring) and return
    its parts (Decimals, strings; ``texture`` a file name or a style mapping).  Raises
    :class:`~ontology.short_form.ShortFormError` listing every problem, each naming its key."""
    errors: list[str] = []
    for key in data:
        if not isinstance(key, str) or key not in PRINTER_TOP_KEYS:
            errors.append(_unknown(key if isinstance(key, str) else _brief(key), PRINTER_TOP_KEYS))
    strings = _strings(data, {"object": True, "class": False, "label": False, "description": False,
                              "scene_name": False}, errors)
    name = strings.get("object")
    cls = strings.get("class", "Printer")
    cls = cls[3:] if cls.startswith("rh:") else cls
    if not _CLASS_NAME.match(cls):
        errors.append(f"class: {_brief(cls)} is not an rh: class name (CamelCase, like Printer)")
    scene = strings.get("scene_name", name)
    if scene is not None and not _IDENTIFIER.match(scene):
        errors.append(f"scene_name: {_brief(scene)} is not an identifier (letters, digits, _)")
    support = _number("support_height", data["support_height"], True, errors) if "support_height" in data else ZERO
    refine = (_number("refine_estimate_within", data["refine_estimate_within"], False, errors)
              if "refine_estimate_within" in data else None)
    body = _block(data, "body", "body", BODY_KEYS, errors)
    printer = data.get("printer")
    cover = tray = handle = button = texture = None
    if not isinstance(printer, dict):
        errors.append(f"printer: must be a mapping of {', '.join(PRINTER_KEYS)}, not {_brief(printer)}")
    else:
        for k in printer:
            if not isinstance(k, str) or k not in PRINTER_KEYS:
                errors.append(_unknown(f"printer.{k if isinstance(k, str) else _brief(k)}", PRINTER_KEYS, "printer."))
        cover = _block(printer, "cover", "printer.cover", COVER_KEYS, errors)
        tray = _block(printer, "tray", "printer.tray", TRAY_KEYS, errors, extra=("handle",))
        if tray is not None or isinstance(printer.get("tray"), dict):
            handle = _block(printer.get("tray") or {}, "handle", "printer.tray.handle", HANDLE_KEYS, errors)
        button = _block(printer, "button", "printer.button", BUTTON_KEYS, errors)
        texture = printer.get("texture")
        if texture is None:
            errors.append("printer.texture: missing (an image file next to this one, or a mapping of "
                          f"{', '.join(STYLE_KEYS)} to draw it from)")
        elif isinstance(texture, dict):
            texture = _style(texture, errors)
        elif not isinstance(texture, str) or not texture.strip():
            errors.append(f"printer.texture: must be an image file name or a mapping, not {_brief(texture)}")
            texture = None
        else:
            texture = texture.strip()
    if button is not None and button["side"] not in ("left", "right"):
        errors.append(f"printer.button.side: {_brief(button['side'])} is neither left nor right (as one faces the front)")
    if body is not None:
        W, Dp, H = body["width"], body["depth"], body["height"]
        if tray is not None:
            if tray["width"] > W - D("0.02"):
                errors.append(f"printer.tray.width: {tray['width']} m does not fit in the {W} m wide body "
                              "(1 cm of wall each side)")
            if tray["bottom"] + tray["height"] > H - D("0.06"):
                errors.append(f"printer.tray: its top at {tray['bottom'] + tray['height']} m leaves less than 6 cm "
                              f"of the {H} m high body above it")
            if not tray["travel"] < Dp - D("0.04"):
                errors.append(f"printer.tray.travel: {tray['travel']} m must be below the tray's depth "
                              f"{Dp - D('0.04')} m (the body's depth less 4 cm)")
            if handle is not None and handle["length"] > tray["width"]:
                errors.append(f"printer.tray.handle.length: {handle['length']} m is longer than the tray front")
        if button is not None:
            if not button["radius"] < button["inset"] < W / 2 - D("0.05"):
                errors.append(f"printer.button.inset: {button['inset']} m from the side must be more than the "
                              f"radius and leave room for the status light (below {W / 2 - D('0.05')} m)")
            low = tray["bottom"] + tray["height"] if tray is not None else ZERO
            if not button["radius"] < button["drop"] < H - low - button["radius"]:
                errors.append(f"printer.button.drop: {button['drop']} m below the cover's seam puts the button "
                              "off the face above the tray")
        if cover is not None and not D("1.05") <= cover["travel"] <= D("3.1416"):
            errors.append(f"printer.cover.travel: {cover['travel']} rad must be from 1.05 (60 degrees, "
                          "what operate_printer checks) to pi")
        if cover is not None and not D("0.02") <= cover["lip"] <= Dp / 4:
            errors.append(f"printer.cover.lip: {cover['lip']} m must be from 0.02 m (fingers go under it) "
                          f"to a quarter of the depth")
    if errors:
        raise ShortFormError(errors)
    return dict(o=name, cls=cls, label=strings.get("label", name.replace("_", " ")),
                description=strings.get("description"), scene=scene, support=support, refine=refine, body=body,
                cover=cover, tray=tray, handle=handle, button=button, texture=texture)


# ------------------------------------------------------------------------------------------
# the front's picture
# ------------------------------------------------------------------------------------------
def texture_problem(base_dir: Path, name: str) -> tuple[Optional[str], Optional[Path]]:
    """Why ``name`` (``printer.texture``) cannot be read as a file of ``base_dir``, or
    ``(None, the file)``: a plain relative path, staying inside ``base_dir`` (symbolic
    links resolved), of a regular file of at most :data:`MAX_TEXTURE_BYTES`."""
    where = "printer.texture"
    path = Path(name)
    if path.is_absolute() or name.startswith("~"):
        return f"{where}: {name!r} must be a path relative to the description's folder, not an absolute one", None
    if ".." in path.parts or "\\" in name or "\0" in name:
        return f"{where}: {name!r} climbs out of the description's folder (no '..', no backslashes)", None
    base = Path(os.path.realpath(base_dir))
    full = Path(os.path.realpath(base / path))
    if full != base and base not in full.parents:
        return f"{where}: {name!r} leads out of the description's folder {base} (to {full})", None
    if not full.exists():
        return f"{where}: {name!r}: no such file in {base}", None
    if not full.is_file():
        return f"{where}: {name!r} is not a regular file", None
    size = full.stat().st_size
    if size > MAX_TEXTURE_BYTES:
        return (f"{where}: {name!r} is {size} bytes, more than the {MAX_TEXTURE_BYTES // (1024 * 1024)} MiB "
                "a texture may have"), None
    return None, full


def _load_texture(base_dir: Path, name: str, errors: list):
    """The picture file ``name`` as an RGB image, checked (see :func:`texture_problem`):
    a PNG or JPEG that decodes completely, sides from 64 to 4096 px."""
    from PIL import Image

    problem, path = texture_problem(base_dir, name)
    if problem:
        errors.append(problem)
        return None
    where = "printer.texture"
    with open(path, "rb") as f:
        data = f.read(MAX_TEXTURE_BYTES + 1)
    if len(data) > MAX_TEXTURE_BYTES:  # grew since it was looked at
        errors.append(f"{where}: {name!r} is more than {MAX_TEXTURE_BYTES // (1024 * 1024)} MiB")
        return None
    if not (data.startswith(b"\x89PNG\r\n\x1a\n") or data.startswith(b"\xff\xd8\xff")):
        errors.append(f"{where}: {name!r} is not an image: a PNG or a JPEG file is needed")
        return None
    try:
        with Image.open(io.BytesIO(data)) as probe:
            w, h = probe.size
            fmt = probe.format
        if fmt not in ("PNG", "JPEG"):
            raise ValueError(f"a {fmt} file")
        if not (MIN_TEXTURE_PX <= w <= MAX_TEXTURE_PX and MIN_TEXTURE_PX <= h <= MAX_TEXTURE_PX):
            errors.append(f"{where}: {name!r} is {w} x {h} px; each side must be from {MIN_TEXTURE_PX} to "
                          f"{MAX_TEXTURE_PX} px")
            return None
        image = Image.open(io.BytesIO(data))
        image.load()  # decodes it all: a truncated or corrupt file fails here
        return image.convert("RGB")
    except Exception as e:  # PIL raises many kinds
        errors.append(f"{where}: {name!r} is not a readable image ({' '.join(str(e).split()) or type(e).__name__})")
        return None


def _front(spec: dict, width_px: int, height_px: int):
    """The :class:`ontology.assets.PrinterFront` of the model (what the texture shows)."""
    from .assets import PrinterFront

    b, c, t, h, btn = spec["body"], spec["cover"], spec["tray"], spec["handle"], spec["button"]
    g = _geometry(spec)
    return PrinterFront(width=float(b["width"]), depth=float(b["depth"]), height=float(b["height"] + c["thickness"]),
                        width_px=width_px, height_px=height_px, button_y=float(g["button_y"]),
                        button_z=float(g["button_z"]), button_radius=float(btn["radius"]),
                        tray_z=float(g["tray_z"]), tray_width=float(t["width"]), tray_height=float(t["height"]),
                        handle_length=float(h["length"]), cover_z=float(b["height"]))


def _texture_size(spec: dict) -> tuple[int, int]:
    b = spec["body"]
    return TEXTURE_WIDTH_PX, int(round(TEXTURE_WIDTH_PX * float(b["height"] + spec["cover"]["thickness"])
                                       / float(b["width"])))


def front_picture(spec: dict, *, base_dir: Path, errors: list):
    """The front texture of a checked spec (an image file of ``base_dir``, or drawn from a
    style), 1024 px wide, or None after reporting why not."""
    from PIL import Image

    from .assets import FrontStyle, front_texture

    W_px, H_px = _texture_size(spec)
    if H_px > 1024:
        errors.append(f"printer: a front higher than it is wide ({spec['body']['height'] + spec['cover']['thickness']} m "
                      f"by {spec['body']['width']} m) does not fit the skin's texture atlas")
        return None
    if isinstance(spec["texture"], dict):
        style = FrontStyle(**spec["texture"])
        return front_texture(_front(spec, W_px, H_px), style=style)
    image = _load_texture(base_dir, spec["texture"], errors)
    if image is None:
        return None
    w, h = image.size
    face = float(spec["body"]["width"]) / float(spec["body"]["height"] + spec["cover"]["thickness"])
    if abs(w / h - face) > ASPECT_TOLERANCE * face:
        errors.append(f"printer.texture: {spec['texture']!r} is {w} x {h} px (aspect {w / h:.3f}), but the front is "
                      f"{spec['body']['width']} m wide and {spec['body']['height'] + spec['cover']['thickness']} m "
                      f"high (aspect {face:.3f}; the cover's thickness included)")
        return None
    return image.resize((W_px, H_px), Image.LANCZOS) if (w, h) != (W_px, H_px) else image


# ------------------------------------------------------------------------------------------
# the model
# ------------------------------------------------------------------------------------------
def _geometry(spec: dict) -> dict:
    b, t, btn = spec["body"], spec["tray"], spec["button"]
    sign = D(-1) if btn["side"] == "left" else D(1)  # left as one faces the front is body -y
    button_y = sign * (b["width"] / 2 - btn["inset"])
    return dict(tray_z=t["bottom"] + t["height"] / 2, button_y=button_y,
                button_z=b["height"] - btn["drop"], light_y=button_y - sign * D("0.05"))


def printer_entry(data: dict, *, source: str, base_dir: Path) -> tuple[str, dict[str, bytes]]:
    """The Turtle of a printer in the short form and its assets (path relative to the asset
    folder -> contents: ``<object>/front_texture.png`` and the skin).  Raises
    :class:`~ontology.short_form.ShortFormError` listing every problem."""
    from .assets import _png, skin_files

    spec = read_printer_form(data)
    errors: list[str] = []
    picture = front_picture(spec, base_dir=base_dir, errors=errors)
    if errors:
        raise ShortFormError(errors)
    o = spec["o"]
    front = _front(spec, *picture.size)
    assets = {f"{o}/front_texture.png": _png(picture)}
    assets.update({f"{o}/{name}": data for name, data in skin_files(front, picture, stem=o).items()})
    return file_header(o, spec["label"], source).replace("ontology/furniture.py", "ontology/printer_form.py") \
        + _turtle(spec, picture.size), assets


def _turtle(spec: dict, size: tuple[int, int]) -> str:
    o, b, c, t, h, btn = spec["o"], spec["body"], spec["cover"], spec["tray"], spec["handle"], spec["button"]
    g = _geometry(spec)
    W, Dp, H = b["width"], b["depth"], b["height"]
    total = H + c["thickness"]
    fx = Dp / 2  # the front face
    tray_depth = Dp - D("0.04")
    box_depth = tray_depth - D("0.002")
    handle_x = h["standoff"] + h["thickness"] / 2
    post = min(D("0.015"), h["thickness"])
    post_z = h["length"] / 2 - D("0.01")
    cover_depth = Dp + c["lip"]
    button_x = fx + D("0.01")
    n = _n
    desc = f"    rh:description {_text(spec['description'])} ;\n" if spec["description"] else ""
    sup = f"    rh:supportHeight {n(spec['support'])} ;\n" if spec["support"] else ""
    if spec.get("refine") is not None:
        sup += f"    rh:refineEstimateWithin {n(spec['refine'])} ;\n"
    r = f"rh:{o}"
    side = "left" if btn["side"] == "left" else "right"
    return f"""{r} a owl:NamedIndividual, rh:{spec['cls']} ;
    rdfs:label {_text(spec['label'])} ;
{desc}    rh:sceneName {_text(spec['scene'])} ;
    rh:modelAsset "{o}/{o}.obj" ;
    rh:frontTextureAsset "{o}/front_texture.png" ;
    rh:textureWidthPx {size[0]} ; rh:textureHeightPx {size[1]} ;
    rh:width {n(W)} ; rh:depth {n(Dp)} ; rh:height {n(total)} ;
{sup}    rh:rootLink {r}_body ;
    rh:hasLink {r}_body, {r}_lower_tray, {r}_tray_handle, {r}_tray_handle_rest,
               {r}_upper_cover, {r}_power_button, {r}_status_light ;
    rh:hasPart {r}_body, {r}_lower_tray, {r}_upper_cover, {r}_power_button ;
    rh:hasJoint {r}_lower_tray_joint, {r}_tray_handle_joint, {r}_tray_handle_rest_joint,
                {r}_upper_cover_joint, {r}_power_button_joint, {r}_status_light_joint ;
    rh:hasFeature {r}_front, {r}_stand_point,
                  {r}_tray_handle_point, {r}_tray_handle_axis, {r}_tray_handle_normal,
                  {r}_tray_handle_rest_point, {r}_tray_opening_axis,
                  {r}_hinge_axis, {r}_lid_grip_point, {r}_lid_plane, {r}_lid_rest_plane,
                  {r}_button_point, {r}_button_normal, {r}_button_rest_plane .

{r}_body a owl:NamedIndividual, rh:Body ;
    rdfs:comment "Housing below the cover. Origin at the centre of the bottom face, x out of the front face (at x = {n(fx)}), z up." ;
    rh:linkName "body" ; rh:width {n(W)} ; rh:depth {n(Dp)} ; rh:height {n(H)} ; rh:mass {n(b['mass'])} ;
    rh:hasShape {r}_skin, {r}_housing .
{r}_skin a owl:NamedIndividual, rh:MeshShape ; rh:meshAsset "{o}/{o}.obj" ; rh:visualOnly true ;
    rdfs:comment "The textured recognition model (the outer box, cover included) as the camera sees it." .
{r}_housing a owl:NamedIndividual, rh:BoxShape ; rh:collisionOnly true ;
    rh:x 0.0 ; rh:y 0.0 ; rh:z {n(H / 2)} ; rh:depth {n(Dp)} ; rh:width {n(W)} ; rh:height {n(H)} .
{r}_lower_tray a owl:NamedIndividual, rh:PaperTray ;
    rdfs:comment "Paper tray at the bottom of the front. Origin at the centre of its front face; its box ends 2 mm behind the face, hidden by the skin while closed." ;
    rh:linkName "lower_tray" ;
    rh:hasPart {r}_tray_handle ;
    rh:width {n(t['width'])} ; rh:depth {n(tray_depth)} ; rh:height {n(t['height'])} ; rh:clearance 0.004 ; rh:mass {n(t['mass'])} ;
    rh:hasShape {r}_tray_box .
{r}_tray_box a owl:NamedIndividual, rh:BoxShape ;
    rh:x {n(-(D('0.002') + box_depth / 2))} ; rh:y 0.0 ; rh:z 0.0 ; rh:depth {n(box_depth)} ; rh:width {n(t['width'])} ; rh:height {n(t['height'])} ; rh:colour "0.82 0.82 0.80 1" .
{r}_tray_handle a owl:NamedIndividual, rh:Handle ;
    rdfs:comment "Bar handle on the tray front (handle frame convention: z along the bar, x out of the tray front)." ;
    rh:linkName "tray_handle" ; rh:length {n(h['length'])} ; rh:thickness {n(h['thickness'])} ; rh:standoff {n(h['standoff'])} ; rh:friction {n(h['friction'])} ;
    rh:hasShape {r}_tray_bar, {r}_tray_post_1, {r}_tray_post_2 .
{r}_tray_bar a owl:NamedIndividual, rh:BoxShape ;
    rh:x 0.0 ; rh:y 0.0 ; rh:z 0.0 ; rh:depth {n(h['thickness'])} ; rh:width {n(h['thickness'])} ; rh:height {n(h['length'])} ; rh:colour "0.25 0.25 0.28 1" .
{r}_tray_post_1 a owl:NamedIndividual, rh:BoxShape ;
    rh:x {n(-handle_x + h['standoff'] / 2)} ; rh:y 0.0 ; rh:z {n(post_z)} ; rh:depth {n(h['standoff'])} ; rh:width {n(post)} ; rh:height {n(post)} ; rh:colour "0.25 0.25 0.28 1" .
{r}_tray_post_2 a owl:NamedIndividual, rh:BoxShape ;
    rh:x {n(-handle_x + h['standoff'] / 2)} ; rh:y 0.0 ; rh:z {n(-post_z)} ; rh:depth {n(h['standoff'])} ; rh:width {n(post)} ; rh:height {n(post)} ; rh:colour "0.25 0.25 0.28 1" .
{r}_tray_handle_rest a owl:NamedIndividual, rh:ReferenceFrame ;
    rdfs:comment "Fixed to the body where the tray handle frame is when the tray is closed." ;
    rh:linkName "tray_handle_rest" .
{r}_upper_cover a owl:NamedIndividual, rh:Lid ;
    rdfs:comment "Top cover on a hinge at the back top edge. Origin on the hinge axis; closed: x toward the front along the cover, z up; it overhangs the front by {n(c['lip'])} m (a lip to lift it by)." ;
    rh:linkName "upper_cover" ; rh:width {n(W)} ; rh:depth {n(cover_depth)} ; rh:thickness {n(c['thickness'])} ; rh:mass {n(c['mass'])} ;
    rh:hasShape {r}_cover_plate .
{r}_cover_plate a owl:NamedIndividual, rh:BoxShape ;
    rh:x {n(cover_depth / 2)} ; rh:y 0.0 ; rh:z {n((c['thickness'] + D('0.001')) / 2)} ; rh:depth {n(cover_depth)} ; rh:width {n(W)} ; rh:height {n(c['thickness'] + D('0.001'))} ; rh:colour "0.86 0.86 0.84 1" .
{r}_power_button a owl:NamedIndividual, rh:Button ;
    rdfs:comment "Round power button on the upper {side} of the front as one faces it. Origin at the centre of its surface, x out of it." ;
    rh:linkName "power_button" ; rh:radius {n(btn['radius'])} ; rh:thickness 0.01 ; rh:mass 0.01 ;
    rh:hasShape {r}_button_cap .
{r}_button_cap a owl:NamedIndividual, rh:CylinderShape ;
    rh:x -0.005 ; rh:y 0.0 ; rh:z 0.0 ; rh:pitch {HALF_PI} ; rh:radius {n(btn['radius'])} ; rh:length 0.01 ; rh:colour "0.15 0.55 0.2 1" .
{r}_status_light a owl:NamedIndividual, rh:ReferenceFrame ;
    rdfs:comment "The status light beside the power button: dark while off, green while on." ;
    rh:linkName "status_light" ; rh:hasShape {r}_light_lens .
{r}_light_lens a owl:NamedIndividual, rh:CylinderShape ;
    rh:x 0.0 ; rh:y 0.0 ; rh:z 0.0 ; rh:pitch {HALF_PI} ; rh:radius 0.008 ; rh:length 0.004 ; rh:colour "0.3 0.05 0.05 1" .

{r}_lower_tray_joint a owl:NamedIndividual, rh:PrismaticJoint ;
    rh:jointName "lower_tray_joint" ; rh:parentLink {r}_body ; rh:childLink {r}_lower_tray ;
    rh:x {n(fx)} ; rh:y 0.0 ; rh:z {n(g['tray_z'])} ; rh:roll 0.0 ; rh:pitch 0.0 ; rh:yaw 0.0 ;
    rh:dx 1.0 ; rh:dy 0.0 ; rh:dz 0.0 ; rh:lowerLimit 0.0 ; rh:upperLimit {n(t['travel'])} ; rh:resistance {n(t['resistance'])} .
{r}_tray_handle_joint a owl:NamedIndividual, rh:FixedJoint ;
    rh:jointName "tray_handle_joint" ; rh:parentLink {r}_lower_tray ; rh:childLink {r}_tray_handle ;
    rh:x {n(handle_x)} ; rh:y 0.0 ; rh:z 0.0 ; rh:roll -{HALF_PI} ; rh:pitch 0.0 ; rh:yaw 0.0 .
{r}_tray_handle_rest_joint a owl:NamedIndividual, rh:FixedJoint ;
    rh:jointName "tray_handle_rest_joint" ; rh:parentLink {r}_body ; rh:childLink {r}_tray_handle_rest ;
    rh:x {n(fx + handle_x)} ; rh:y 0.0 ; rh:z {n(g['tray_z'])} ; rh:roll -{HALF_PI} ; rh:pitch 0.0 ; rh:yaw 0.0 .
{r}_upper_cover_joint a owl:NamedIndividual, rh:RevoluteJoint ;
    rh:jointName "upper_cover_joint" ; rh:parentLink {r}_body ; rh:childLink {r}_upper_cover ;
    rh:x {n(-fx)} ; rh:y 0.0 ; rh:z {n(H)} ; rh:roll 0.0 ; rh:pitch 0.0 ; rh:yaw 0.0 ;
    rh:dx 0.0 ; rh:dy -1.0 ; rh:dz 0.0 ; rh:lowerLimit 0.0 ; rh:upperLimit {n(c['travel'])} ; rh:resistance {n(c['resistance'])} ;
    rdfs:comment "A positive angle lifts the front of the cover." .
{r}_power_button_joint a owl:NamedIndividual, rh:PrismaticJoint ;
    rh:jointName "power_button_joint" ; rh:parentLink {r}_body ; rh:childLink {r}_power_button ;
    rh:x {n(button_x)} ; rh:y {n(g['button_y'])} ; rh:z {n(g['button_z'])} ; rh:roll 0.0 ; rh:pitch 0.0 ; rh:yaw 0.0 ;
    rh:dx -1.0 ; rh:dy 0.0 ; rh:dz 0.0 ; rh:lowerLimit 0.0 ; rh:upperLimit 0.004 ; rh:resistance 1.0 ;
    rh:springStiffness 500.0 ; rh:springRestPosition 0.0 ;
    rh:latchPosition 0.0035 ; rh:latchSignal "power_on" ;
    rh:latchIndicator {r}_status_light ; rh:indicatorColour "0.1 0.95 0.2 1" ;
    rdfs:comment "Value = how far the button is pressed in [m]; it stands 1 cm out of the face. Pressed past 3.5 mm it toggles the printer on or off." .
{r}_status_light_joint a owl:NamedIndividual, rh:FixedJoint ;
    rh:jointName "status_light_joint" ; rh:parentLink {r}_body ; rh:childLink {r}_status_light ;
    rh:x {n(fx + D('0.002'))} ; rh:y {n(g['light_y'])} ; rh:z {n(g['button_z'])} ; rh:roll 0.0 ; rh:pitch 0.0 ; rh:yaw 0.0 .

{r}_front a owl:NamedIndividual, rh:PlaneFeature ;
    rh:hasRole rh:FrontPlane ; rh:locatedIn {r}_body ;
    rh:x {n(fx)} ; rh:y 0.0 ; rh:z {n(total / 2)} ; rh:dx 1.0 ; rh:dy 0.0 ; rh:dz 0.0 ;
    rdfs:comment "The textured front face (the recognition model's plane)." .
{r}_stand_point a owl:NamedIndividual, rh:PointFeature ;
    rh:hasRole rh:StandPoint ; rh:locatedIn {r}_body ; rh:x {n(fx + 1)} ; rh:y 0.0 ; rh:z 0.0 ;
    rdfs:comment "1 m in front of the face." .
{r}_tray_handle_point a owl:NamedIndividual, rh:PointFeature ;
    rh:hasRole rh:HandlePoint ; rh:locatedIn {r}_tray_handle ; rh:x 0.0 ; rh:y 0.0 ; rh:z 0.0 .
{r}_tray_handle_axis a owl:NamedIndividual, rh:LineFeature ;
    rh:hasRole rh:HandleAxis ; rh:locatedIn {r}_tray_handle ;
    rh:x 0.0 ; rh:y 0.0 ; rh:z 0.0 ; rh:dx 0.0 ; rh:dy 0.0 ; rh:dz 1.0 .
{r}_tray_handle_normal a owl:NamedIndividual, rh:VersorFeature ;
    rh:hasRole rh:HandleNormal ; rh:locatedIn {r}_tray_handle ; rh:dx 1.0 ; rh:dy 0.0 ; rh:dz 0.0 .
{r}_tray_handle_rest_point a owl:NamedIndividual, rh:PointFeature ;
    rh:hasRole rh:HandleRestPoint ; rh:locatedIn {r}_tray_handle_rest ; rh:x 0.0 ; rh:y 0.0 ; rh:z 0.0 .
{r}_tray_opening_axis a owl:NamedIndividual, rh:LineFeature ;
    rh:hasRole rh:OpeningAxis ; rh:locatedIn {r}_tray_handle_rest ;
    rh:x 0.0 ; rh:y 0.0 ; rh:z 0.0 ; rh:dx 1.0 ; rh:dy 0.0 ; rh:dz 0.0 .
{r}_hinge_axis a owl:NamedIndividual, rh:LineFeature ;
    rh:hasRole rh:HingeAxis ; rh:locatedIn {r}_body ;
    rh:x {n(-fx)} ; rh:y 0.0 ; rh:z {n(H)} ; rh:dx 0.0 ; rh:dy -1.0 ; rh:dz 0.0 .
{r}_lid_grip_point a owl:NamedIndividual, rh:PointFeature ;
    rh:hasRole rh:LidGripPoint ; rh:locatedIn {r}_upper_cover ; rh:x {n(cover_depth - D('0.01'))} ; rh:y 0.0 ; rh:z -0.015 ;
    rdfs:comment "1.5 cm under the front lip, 1 cm behind its edge." .
{r}_lid_plane a owl:NamedIndividual, rh:PlaneFeature ;
    rh:hasRole rh:LidPlane ; rh:locatedIn {r}_upper_cover ;
    rh:x {n(cover_depth / 2)} ; rh:y 0.0 ; rh:z {n(c['thickness'])} ; rh:dx 0.0 ; rh:dy 0.0 ; rh:dz 1.0 .
{r}_lid_rest_plane a owl:NamedIndividual, rh:PlaneFeature ;
    rh:hasRole rh:LidRestPlane ; rh:locatedIn {r}_body ;
    rh:x 0.0 ; rh:y 0.0 ; rh:z {n(total)} ; rh:dx 0.0 ; rh:dy 0.0 ; rh:dz 1.0 .
{r}_button_point a owl:NamedIndividual, rh:PointFeature ;
    rh:hasRole rh:ButtonPoint ; rh:locatedIn {r}_power_button ; rh:x 0.0 ; rh:y 0.0 ; rh:z 0.0 .
{r}_button_normal a owl:NamedIndividual, rh:VersorFeature ;
    rh:hasRole rh:ButtonNormal ; rh:locatedIn {r}_power_button ; rh:dx 1.0 ; rh:dy 0.0 ; rh:dz 0.0 .
{r}_button_rest_plane a owl:NamedIndividual, rh:PlaneFeature ;
    rh:hasRole rh:ButtonRestPlane ; rh:locatedIn {r}_body ;
    rh:x {n(button_x)} ; rh:y {n(g['button_y'])} ; rh:z {n(g['button_z'])} ; rh:dx 1.0 ; rh:dy 0.0 ; rh:dz 0.0 .
"""


def main(argv=None) -> int:
    """Draw the picture a printer description names (``printer.texture``, a file) from
    its own numbers, in a style: how ``examples/compact_printer_front.png`` was made.
    A user would take a photograph of the printer's front instead."""
    import argparse

    from controller.documents import parse_yaml, read_text

    from .assets import FrontStyle, front_texture

    ap = argparse.ArgumentParser(description=main.__doc__)
    ap.add_argument("yaml", help="a printer description (the short form)")
    ap.add_argument("--brand", default="NORDLYS")
    ap.add_argument("--model", default="Compact 38 w")
    ap.add_argument("--seed", type=int, default=21)
    ap.add_argument("--body", default="176 188 200", help="r g b of the face")
    ap.add_argument("--cover", default="84 96 118", help="r g b of the cover strip")
    ap.add_argument("--ink", default="170 36 40", help="r g b of the brand")
    ap.add_argument("--layout", default="grid", choices=("panel", "grid"))
    ap.add_argument("--tray-label", default="A4  250 sheets")
    args = ap.parse_args(argv)
    path = Path(args.yaml)
    spec = read_printer_form(parse_yaml(read_text(path)))
    if not isinstance(spec["texture"], str):
        raise SystemExit(f"{path}: printer.texture is drawn at kb add, not a file")
    rgb = lambda s: tuple(int(c) for c in s.split())  # noqa: E731
    style = FrontStyle(brand=args.brand, model=args.model, body=rgb(args.body), cover=rgb(args.cover),
                       ink=rgb(args.ink), text=(30, 30, 36), seed=args.seed, layout=args.layout,
                       tray_label=args.tray_label)
    W_px, H_px = _texture_size(spec)
    out = path.parent / spec["texture"]
    front_texture(_front(spec, W_px, H_px), style=style).save(out, format="PNG", optimize=False)
    print(out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
