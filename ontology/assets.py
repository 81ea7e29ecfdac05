"""Assets the knowledge base references: the printer's recognition model.

The KB names an object's 3D model (``rh:modelAsset``) and the image of its front face
(``rh:frontTextureAsset``) by paths relative to :data:`ASSET_DIR` (``ontology/assets``),
"stored where the robot can retrieve them" (seed, ch. 3).  For the printer both are
generated here from the KB's own numbers, so that the picture agrees with the model:

``printer/front_texture.png``
    The front face as the camera sees it, ``rh:textureWidthPx`` × ``rh:textureHeightPx``
    pixels for the printer's ``rh:width`` × ``rh:height``: brand and model lines, a
    control panel (display, keys), the power button drawn where the KB puts it
    (``printer_power_button_joint``), the paper tray's outline and handle slot where the
    tray is, the cover's seam, a barcode and a few blocks and blobs that give a feature
    detector (SIFT, ORB) something to hold on to.  Image u runs along the printer's +y
    (the viewer's right when facing the front), v down along -z.
``printer/printer.obj`` (+ ``printer.mtl``, ``printer_atlas.png``)
    The printer's outer box (``rh:depth`` × ``rh:width`` × ``rh:height``, origin at the
    centre of the bottom face, x out of the front) as an OBJ with explicit texture
    coordinates: the +x face shows the front texture, the other faces a grey strip of the
    atlas.  Written by hand rather than with trimesh: six quads with chosen UVs are
    clearer as text, and PyBullet's box shapes crop and scale a texture on every face.

``office/*.png``
    Busy textures for the office's walls and distractors (words, blocks, blobs): what the
    printer's recogniser must not mistake for the printer.

Regenerate with ``python -m ontology.assets`` (deterministic for one Pillow version).
"""
from __future__ import annotations

import argparse
import contextlib
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Optional

import numpy as np
from PIL import Image, ImageDraw, ImageFont

__all__ = ["ASSET_DIR", "PrinterFront", "FrontStyle", "printer_front_from_kb", "front_texture", "skin_files",
           "make_printer_assets", "asset_path", "asset_roots", "resolve_asset", "staged_assets",
           "LAYER_ASSET_DIR"]

ASSET_DIR = Path(__file__).resolve().parent / "assets"
_ATLAS = 1024  # px, square texture of the OBJ: the front on top, a grey strip below


@dataclass(frozen=True)
class PrinterFront:
    """What the front texture shows, in the printer's body frame [m]."""

    width: float            # along y
    depth: float            # along x
    height: float           # along z, cover included
    width_px: int
    height_px: int
    button_y: float         # power button centre
    button_z: float
    button_radius: float
    tray_z: float           # tray front centre height
    tray_width: float
    tray_height: float
    handle_length: float
    cover_z: float          # the seam between body and cover

    def pixel(self, y: float, z: float) -> tuple[float, float]:
        """Image coordinates (u right, v down) [px] of the front-face point (y, z) [m]."""
        return ((y + self.width / 2) / self.width * self.width_px,
                (self.height - z) / self.height * self.height_px)

    def px(self, metres: float) -> float:
        return metres / self.width * self.width_px


def printer_front_from_kb(graph, obj: str = "printer") -> PrinterFront:
    """The printer's front from an rdflib graph of the KB (the asserted files suffice)."""
    from .kb import RH

    def num(node, prop) -> float:
        v = graph.value(RH[node], RH[prop])
        if v is None:
            raise ValueError(f"rh:{node} has no rh:{prop}")
        return float(v.toPython())

    return PrinterFront(
        width=num(obj, "width"), depth=num(obj, "depth"), height=num(obj, "height"),
        width_px=int(num(obj, "textureWidthPx")), height_px=int(num(obj, "textureHeightPx")),
        button_y=num(f"{obj}_power_button_joint", "y"), button_z=num(f"{obj}_power_button_joint", "z"),
        button_radius=num(f"{obj}_power_button", "radius"),
        tray_z=num(f"{obj}_lower_tray_joint", "z"), tray_width=num(f"{obj}_lower_tray", "width"),
        tray_height=num(f"{obj}_lower_tray", "height"), handle_length=num(f"{obj}_tray_handle", "length"),
        cover_z=num(f"{obj}_body", "height"))


@dataclass(frozen=True)
class FrontStyle:
    """How :func:`front_texture` paints a front: the brand and model lines, the colours
    (RGB) of the body, the cover strip and the brand, and the seed of the barcode and the
    blobs.  The defaults are the shipped printer's."""

    brand: str = "ROBOHOW"
    model: str = "LaserPrint 45 dn"
    body: tuple = (214, 216, 220)
    cover: tuple = (188, 190, 196)
    ink: tuple = (24, 52, 120)
    text: tuple = (40, 40, 46)
    seed: int = 7
    layout: str = "panel"  # "panel": display, keys, barcode (the shipped); "grid": vents, a code matrix, stripes
    tray_label: str = "A4 / Letter  500"


def _font(size: int) -> ImageFont.ImageFont:
    return ImageFont.load_default(size=size)


def front_texture(front: PrinterFront, *, seed: Optional[int] = None,
                  style: FrontStyle = FrontStyle()) -> Image.Image:
    """The front face image (see the module docstring), painted in ``style`` (``seed``,
    when given, replaces the style's)."""
    W, H = front.width_px, front.height_px
    img = Image.new("RGB", (W, H), tuple(style.body))
    d = ImageDraw.Draw(img)
    rng = np.random.default_rng(style.seed if seed is None else seed)

    # cover (top strip) and its seam
    _, v_seam = front.pixel(0.0, front.cover_z)
    d.rectangle([0, 0, W, v_seam], fill=tuple(style.cover))
    d.line([0, v_seam, W, v_seam], fill=(90, 92, 98), width=3)

    if style.layout not in ("panel", "grid"):
        raise ValueError(f"front layout {style.layout!r} unknown (panel, grid)")
    if style.layout == "grid":
        return _grid_front(front, img, d, rng, style, v_seam)
    # brand and model lines (upper middle)
    d.text((W * 0.30, H * 0.16), style.brand, font=_font(72), fill=tuple(style.ink))
    d.text((W * 0.31, H * 0.27), style.model, font=_font(34), fill=tuple(style.text))

    # control panel right of the brand: display and four keys
    d.rounded_rectangle([W * 0.70, H * 0.13, W * 0.96, H * 0.40], radius=12, fill=(60, 62, 70))
    d.rectangle([W * 0.72, H * 0.16, W * 0.94, H * 0.25], fill=(150, 200, 140))
    d.text((W * 0.75, H * 0.175), "READY", font=_font(36), fill=(20, 40, 20))
    for i, (colour, label) in enumerate([((40, 170, 60), "START"), ((200, 40, 40), "STOP"),
                                         ((230, 190, 40), "MENU"), ((60, 110, 220), "OK")]):
        cx, cy = W * (0.74 + 0.06 * i), H * 0.33
        d.ellipse([cx - 14, cy - 14, cx + 14, cy + 14], fill=colour, outline=(20, 20, 20), width=2)
        d.text((cx - 20, cy + 18), label, font=_font(14), fill=(230, 230, 230))

    _button_and_tray(front, d, style)
    return _barcode_and_blobs(front, img, d, rng, v_seam)


def _button_and_tray(front: PrinterFront, d, style: FrontStyle) -> None:
    """The power button and the tray's outline and handle slot, where the model has them."""
    # the power button where the KB puts it, with its symbol
    cx, cy = front.pixel(front.button_y, front.button_z)
    r = front.px(front.button_radius)
    d.ellipse([cx - r - 6, cy - r - 6, cx + r + 6, cy + r + 6], fill=(70, 72, 80))
    d.ellipse([cx - r, cy - r, cx + r, cy + r], fill=(30, 30, 34), outline=(120, 220, 120), width=3)
    d.arc([cx - r * 0.55, cy - r * 0.55, cx + r * 0.55, cy + r * 0.55], start=-60, end=240,
          fill=(120, 220, 120), width=4)
    d.line([cx, cy - r * 0.7, cx, cy - r * 0.1], fill=(120, 220, 120), width=4)
    d.text((cx - r, cy + r + 8), "POWER", font=_font(18), fill=(40, 40, 46))

    # paper tray outline and the slot of its handle
    u0, v0 = front.pixel(-front.tray_width / 2, front.tray_z + front.tray_height / 2)
    u1, v1 = front.pixel(front.tray_width / 2, front.tray_z - front.tray_height / 2)
    d.rectangle([u0, v0, u1, v1], fill=(200, 202, 208), outline=(70, 72, 78), width=3)
    hu0, hv = front.pixel(-front.handle_length / 2, front.tray_z)
    hu1, _ = front.pixel(front.handle_length / 2, front.tray_z)
    d.rounded_rectangle([hu0, hv - 10, hu1, hv + 10], radius=8, fill=(45, 45, 50))
    d.text((u0 + 12, v0 + 8), style.tray_label, font=_font(20), fill=(50, 50, 56))


def _tray_box(front: PrinterFront):
    u0, v0 = front.pixel(-front.tray_width / 2, front.tray_z + front.tray_height / 2)
    u1, v1 = front.pixel(front.tray_width / 2, front.tray_z - front.tray_height / 2)
    _, hv = front.pixel(-front.handle_length / 2, front.tray_z)
    return u0, v0, u1, v1, hv


def _barcode_and_blobs(front: PrinterFront, img, d, rng, v_seam) -> Image.Image:
    W, H = front.width_px, front.height_px
    u0, v0, u1, v1, hv = _tray_box(front)
    # output slot, barcode and checker blocks between the panel and the tray
    # (kept above the tray's outline, whose top is at v0, on a front with a tall tray)
    d.rectangle([W * 0.25, H * 0.45, W * 0.75, H * 0.50], fill=(40, 40, 44))
    bar_bottom = min(H * 0.66, v0 - 8)
    x = W * 0.06
    for bar in rng.integers(1, 5, size=48):
        d.rectangle([x, bar_bottom - H * 0.10, x + bar * 2, bar_bottom], fill=(15, 15, 15))
        x += bar * 2 + int(rng.integers(2, 6))
    checker_top = min(H * 0.55, v0 - 8 - 66)
    for i in range(6):
        for j in range(3):
            if (i + j) % 2 == 0:
                u, v = W * 0.62 + i * 22, checker_top + j * 22
                d.rectangle([u, v, u + 21, v + 21], fill=(25, 25, 25))
    # coloured blobs: texture for the feature detector, on the cover strip and on the tray
    # front below its handle, away from the labelled parts
    bands = [(18.0, v_seam - 18.0), (hv + 32.0, v1 - 20.0)]
    for k in range(16):
        top, bottom = bands[k % 2]
        u, v = rng.uniform(0.08, 0.92) * W, rng.uniform(top, bottom)
        rr = rng.uniform(6, 14)
        colour = tuple(int(c) for c in rng.integers(40, 230, size=3))
        d.ellipse([u - rr, v - rr, u + rr, v + rr], fill=colour)
    return img


def _grid_front(front: PrinterFront, img, d, rng, style: FrontStyle, v_seam) -> Image.Image:
    """The ``grid`` layout: the brand on the side away from the button, a field of drawn
    shapes (triangles, discs, bars: large, high-contrast, none repeated) beside it, a code
    matrix and a big model number above the tray, the button and the tray where the model
    has them, blobs on the cover strip and the tray front."""
    W, H = front.width_px, front.height_px
    u0, v0, u1, v1, hv = _tray_box(front)
    bu, bv = front.pixel(front.button_y, front.button_z)
    left = bu > W / 2  # the brand goes on the side away from the button
    bx = W * (0.06 if left else 0.30)
    d.text((bx, v_seam + H * 0.05), style.brand, font=_font(64), fill=tuple(style.ink))
    d.text((bx + 4, v_seam + H * 0.05 + 72), style.model, font=_font(30), fill=tuple(style.text))

    def shapes(x0, x1, y0, y1, n, size):
        for _ in range(n):
            u, v = rng.uniform(x0, x1), rng.uniform(y0, y1)
            r = rng.uniform(*size)
            colour = tuple(int(c) for c in rng.integers(0, 256, size=3))
            if sum(colour) > 450:  # keep them darker than the face
                colour = tuple(c // 3 for c in colour)
            kind = rng.integers(0, 3)
            if kind == 0:
                a = rng.uniform(0, 2 * np.pi)
                pts = [(u + r * np.cos(a + k * 2.1), v + r * np.sin(a + k * 2.1)) for k in range(3)]
                d.polygon(pts, fill=colour)
            elif kind == 1:
                d.ellipse([u - r, v - r, u + r, v + r], fill=colour, outline=(10, 10, 10), width=2)
            else:
                w = r * rng.uniform(0.3, 0.8)
                d.rectangle([u - r, v - w, u + r, v + w], fill=colour)

    # the shape field beside the brand, clear of the button and its label
    fx0, fx1 = (W * 0.64, W * 0.96) if not left else (W * 0.04, W * 0.36)
    shapes(fx0, fx1, v_seam + H * 0.06, v_seam + H * 0.42, 18, (16, 34))
    # a code matrix and the big model number between the brand and the tray
    bottom = v0 - 10
    cell = 20
    rows = max(2, min(6, int((bottom - (v_seam + H * 0.42)) // cell)))
    mx = W * (0.62 if not left else 0.06)
    for r in range(rows):
        for c in range(16):
            if rng.random() < 0.5:
                x, y = mx + c * cell, bottom - (rows - r) * cell
                d.rectangle([x, y, x + cell - 1, y + cell - 1], fill=(20, 20, 24))
    nx = W * (0.30 if not left else 0.62)
    d.text((nx, bottom - rows * cell - 6), "".join(c for c in style.model if c.isdigit())[:3] or "01",
           font=_font(rows * cell + 4), fill=tuple(style.ink))
    sx0, sx1 = (W * 0.04, W * 0.28) if not left else (W * 0.40, W * 0.60)
    if not left:  # below the button's label
        shapes(sx0, sx1, min(bv + front.px(front.button_radius) + 40, bottom - 20), bottom - 12, 5, (10, 18))
    else:
        shapes(sx0, sx1, bottom - rows * cell, bottom - 12, 5, (10, 18))
    _button_and_tray(front, d, style)
    bands = [(14.0, v_seam - 14.0), (hv + 30.0, v1 - 16.0)]
    for k in range(20):
        top, bot = bands[k % 2]
        if bot <= top:
            continue
        u, v = rng.uniform(0.06, 0.94) * W, rng.uniform(top, bot)
        rr = rng.uniform(6, 14)
        colour = tuple(int(c) for c in rng.integers(40, 230, size=3))
        (d.ellipse if k % 3 else d.rectangle)([u - rr, v - rr, u + rr, v + rr], fill=colour)
    return img


def _obj_text(front: PrinterFront, *, mtl: str) -> str:
    """The outer box with the front (+x face) mapped to the top of the atlas."""
    dx, wy, hz = front.depth / 2, front.width / 2, front.height
    v = [(-dx, -wy, 0), (dx, -wy, 0), (dx, wy, 0), (-dx, wy, 0),
         (-dx, -wy, hz), (dx, -wy, hz), (dx, wy, hz), (-dx, wy, hz)]
    front_v = 1.0 - front.height_px / _ATLAS  # OBJ v = 0 is the image bottom
    uv = [(0.0, front_v), (1.0, front_v), (1.0, 1.0), (0.0, 1.0),   # the front texture
          (0.0, 0.0), (1.0, 0.0), (1.0, 0.05), (0.0, 0.05)]          # the grey strip
    lines = ["# robohow printer recognition model (generated by ontology/assets.py)",
             f"mtllib {mtl}", "o printer"]
    lines += [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in v]
    lines += [f"vt {a:.6f} {b:.6f}" for a, b in uv]
    lines += ["vn 1 0 0", "vn -1 0 0", "vn 0 1 0", "vn 0 -1 0", "vn 0 0 1", "vn 0 0 -1", "usemtl front"]
    # front (+x), seen from outside: -y bottom (u=0, v low) ... counter-clockwise
    lines.append("f 2/1/1 3/2/1 7/3/1 6/4/1")
    grey = [("4/5/2 1/6/2 5/7/2 8/8/2"),   # back (-x)
            ("3/5/3 4/6/3 8/7/3 7/8/3"),   # +y side
            ("1/5/4 2/6/4 6/7/4 5/8/4"),   # -y side
            ("5/5/5 6/6/5 7/7/5 8/8/5"),   # top
            ("1/5/6 4/6/6 3/7/6 2/8/6")]   # bottom
    lines += [f"f {f}" for f in grey]
    return "\n".join(lines) + "\n"


def _png(image: Image.Image) -> bytes:
    import io

    buf = io.BytesIO()
    image.save(buf, format="PNG", optimize=False)
    return buf.getvalue()


def skin_files(front: PrinterFront, texture: Image.Image, *, stem: str = "printer") -> dict[str, bytes]:
    """The textured skin of a printer showing ``texture`` on its front (+x) face: file name
    -> contents of ``<stem>.obj``, ``<stem>.mtl`` and ``<stem>_atlas.png`` (the OBJ names
    the MTL, the MTL the atlas, both by bare file name: the three stay together)."""
    if front.height_px > _ATLAS:
        raise ValueError(f"a front texture at most {_ATLAS} px high fits the atlas, not {front.height_px}")
    atlas = Image.new("RGB", (_ATLAS, _ATLAS), (150, 152, 158))
    atlas.paste(texture.convert("RGB").resize((_ATLAS, front.height_px)), (0, 0))
    mtl = (f"# robohow printer (generated by ontology/assets.py)\n"
           f"newmtl front\nKa 1 1 1\nKd 1 1 1\nmap_Kd {stem}_atlas.png\n")
    return {f"{stem}_atlas.png": _png(atlas), f"{stem}.mtl": mtl.encode(),
            f"{stem}.obj": _obj_text(front, mtl=f"{stem}.mtl").encode()}


def make_printer_assets(out_dir: Path, front: PrinterFront) -> list[Path]:
    """Write the printer's assets into ``out_dir/printer``; returns the files written."""
    folder = Path(out_dir) / "printer"
    folder.mkdir(parents=True, exist_ok=True)
    texture = front_texture(front)
    files = {"front_texture.png": _png(texture), **skin_files(front, texture, stem="printer")}
    written = []
    for name in ("front_texture.png", "printer_atlas.png", "printer.mtl", "printer.obj"):
        path = folder / name
        path.write_bytes(files[name])
        written.append(path)
    return written


#: the office's distractor textures: file -> (background colour, words, seed).  Busy on
#: purpose: words, blocks and blobs give the printer's recogniser features to reject.
OFFICE_TEXTURES = {
    "wall.png": ((226, 222, 210), ("EXIT", "MEETING 3", "FIRE DOOR", "QUIET"), 11),
    "storage_box.png": ((176, 136, 92), ("FRAGILE", "THIS SIDE UP", "ARCHIVE 2019"), 12),
    "filing_cabinet.png": ((120, 128, 140), ("FILES A-K", "FILES L-Z", "KEEP LOCKED"), 13),
    "poster.png": ((240, 240, 236), ("SAFETY FIRST", "ROBOTICS LAB", "PRINT LESS"), 14),
}


def distractor_texture(background, words, *, seed: int, size: int = 512) -> Image.Image:
    """A busy texture: the words, coloured blocks, blobs and lines on ``background``."""
    img = Image.new("RGB", (size, size), tuple(background))
    d = ImageDraw.Draw(img)
    rng = np.random.default_rng(seed)
    for _ in range(14):
        x, y = rng.uniform(0, size, 2)
        w, h = rng.uniform(20, 110, 2)
        colour = tuple(int(c) for c in rng.integers(30, 230, 3))
        (d.rectangle if rng.random() < 0.5 else d.ellipse)([x, y, x + w, y + h], fill=colour)
    for _ in range(8):
        x0, y0, x1, y1 = rng.uniform(0, size, 4)
        d.line([x0, y0, x1, y1], fill=tuple(int(c) for c in rng.integers(0, 120, 3)), width=int(rng.integers(2, 6)))
    for i, word in enumerate(words):
        d.text((rng.uniform(10, size * 0.45), 40 + i * size / (len(words) + 0.5)), word,
               font=_font(int(rng.integers(36, 60))), fill=tuple(int(c) for c in rng.integers(0, 90, 3)))
    return img


def make_office_assets(out_dir: Path) -> list[Path]:
    """Write the office's textures into ``out_dir/office``; returns the files written."""
    folder = Path(out_dir) / "office"
    folder.mkdir(parents=True, exist_ok=True)
    written = []
    for name, (background, words, seed) in OFFICE_TEXTURES.items():
        path = folder / name
        distractor_texture(background, words, seed=seed).save(path, format="PNG", optimize=False)
        written.append(path)
    return written


#: the folder of a user layer that holds its entries' assets, one folder per object:
#: ``<layer>/assets/<object>/...``, named in the layer's Turtle as ``"<object>/<file>"``
LAYER_ASSET_DIR = "assets"

_STAGED: list = []  # roots searched while kb add checks a file whose assets are not stored yet


@contextlib.contextmanager
def staged_assets(root: Path):
    """While in the block, :func:`asset_roots` also searches ``root`` (``kb add`` checks
    a new object with its assets in a staging folder, before anything is stored)."""
    _STAGED.append(Path(root))
    try:
        yield
    finally:
        _STAGED.remove(Path(root))


def asset_roots(kb=None) -> list[Path]:
    """Where KB asset paths are looked up, in order: the shipped :data:`ASSET_DIR`, the
    assets being staged by ``kb add`` (:func:`staged_assets`), then ``assets/`` of every
    user layer that ``kb`` was loaded from (the folders of its non-shipped files; for a
    plain graph, or a ``kb`` without layer files, the default layer's)."""
    from .kb import SHIPPED_FILES

    roots = [ASSET_DIR, *reversed(_STAGED)]
    shipped = {Path(p).resolve() for p in SHIPPED_FILES}
    layers = []
    for path in getattr(kb, "paths", ()) or ():
        path = Path(path)
        if path.resolve() not in shipped and path.parent not in layers:
            layers.append(path.parent)
    if not layers:
        from .extension import default_layer_dir

        layers = [default_layer_dir()]
    roots += [layer / LAYER_ASSET_DIR for layer in layers]
    out = []
    for r in roots:
        if r not in out:
            out.append(r)
    return out


def resolve_asset(asset: str, kb=None) -> Optional[Path]:
    """The file of a KB asset path: an absolute path as it is, else the first of
    :func:`asset_roots` that has it.  ``None`` when none has it, or when the relative path
    climbs out of its root (``..``)."""
    path = Path(asset)
    if path.is_absolute():
        return path if path.is_file() else None
    if ".." in path.parts or not path.parts:
        return None
    for root in asset_roots(kb):
        candidate = root / path
        if candidate.is_file():
            return candidate
    return None


def asset_path(relative: str, *, root: Optional[Path] = None) -> Path:
    """The file of a KB asset path (``rh:modelAsset``, ``rh:frontTextureAsset``)."""
    path = (root or ASSET_DIR) / relative
    if not path.is_file():
        raise FileNotFoundError(f"knowledge-base asset {relative!r} is not in {root or ASSET_DIR} "
                                "(python -m ontology.assets regenerates the shipped ones)")
    return path


def main(argv: Optional[list[str]] = None) -> int:
    import rdflib

    from .kb import ONTOLOGY_DIR

    ap = argparse.ArgumentParser(description="Regenerate the assets the knowledge base references.")
    ap.add_argument("--out", default=str(ASSET_DIR), help=f"asset directory (default {ASSET_DIR})")
    args = ap.parse_args(argv)
    g = rdflib.Graph().parse(os.fspath(ONTOLOGY_DIR / "objects.ttl"), format="turtle")
    for path in make_printer_assets(Path(args.out), printer_front_from_kb(g)) + make_office_assets(Path(args.out)):
        print(path)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
