"""A second printer from a file (issue #8): the short YAML form of a printer
(ontology/printer_form.py), its front picture copied into the user layer with the skin drawn
from it (ontology/extension.py), found there by the object builder and the recogniser.

The checks of the picture run before HermiT (fast); adding the example reasons once over
the shipped files + the printer (module fixture, a minute on a loaded machine).  The whole
pr2 run on the new printer is marked ``sweep``.
"""
from __future__ import annotations

import json
import math
import os
import shutil
from decimal import Decimal
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
import rdflib

from ontology.extension import (ExtensionError, add_file, entry_asset_dir, layer_entries, layer_files,
                                remove_entry, yaml_entry)
from ontology.kb import RH
from ontology.printer_form import MAX_TEXTURE_BYTES

REPO = Path(__file__).resolve().parents[1]
EXAMPLE = REPO / "examples" / "compact_printer.yaml"
PICTURE = REPO / "examples" / "compact_printer_front.png"
ASSET_FILES = ["compact_printer.mtl", "compact_printer.obj", "compact_printer_atlas.png", "front_texture.png"]


def _snapshot(d: Path):
    if not d.exists():
        return None
    return {str(p.relative_to(d)): (p.read_bytes() if p.is_file() else None) for p in sorted(d.rglob("*"))}


def _example_in(folder: Path, texture: str = "front.png", *, picture: bool = True, **replace) -> Path:
    """The example printer, renamed, in ``folder`` with its texture key set to ``texture``
    (and the example's picture copied as ``front.png`` when ``picture``)."""
    text = EXAMPLE.read_text().replace("compact_printer_front.png", texture)
    for old, new in replace.items():
        text = text.replace(old, new)
    path = folder / "printer.yaml"
    path.write_text(text)
    if picture:
        shutil.copy(PICTURE, folder / "front.png")
    return path


def _num(g, s, p) -> Decimal:
    return g.value(RH[s], RH[p]).toPython()


# ------------------------------------------------------------------------------ the form
def test_the_model_follows_from_the_dimensions():
    text, assets = yaml_entry(EXAMPLE.read_text(), source=str(EXAMPLE))
    g = rdflib.Graph().parse(data=text, format="turtle")
    o = "compact_printer"
    assert (RH[o], rdflib.RDF.type, RH.Printer) in g
    assert (_num(g, o, "width"), _num(g, o, "depth"), _num(g, o, "height")) == (Decimal("0.38"), Decimal("0.34"),
                                                                             Decimal("0.25"))
    assert (_num(g, o, "textureWidthPx"), _num(g, o, "textureHeightPx")) == (1024, 674)
    assert str(g.value(RH[o], RH.frontTextureAsset)) == "compact_printer/front_texture.png"
    assert str(g.value(RH[o], RH.modelAsset)) == "compact_printer/compact_printer.obj"
    # tray 2 cm above the base, 7 cm high: its front centre at 5.5 cm on the face (x = depth/2)
    assert [_num(g, f"{o}_lower_tray_joint", k) for k in "xyz"] == [Decimal("0.17"), 0, Decimal("0.055")]
    assert _num(g, f"{o}_lower_tray_joint", "upperLimit") == Decimal("0.22")
    # the handle bar 4 cm + half its 2 cm in front of the tray, its rest frame on the body
    assert _num(g, f"{o}_tray_handle_joint", "x") == Decimal("0.05")
    assert [_num(g, f"{o}_tray_handle_rest_joint", k) for k in "xz"] == [Decimal("0.22"), Decimal("0.055")]
    # the cover hinges at the back top edge of the body; the grip 1 cm behind the 4 cm lip's edge
    assert [_num(g, f"{o}_upper_cover_joint", k) for k in "xz"] == [Decimal("-0.17"), Decimal("0.22")]
    assert [_num(g, f"{o}_hinge_axis", k) for k in ("x", "z", "dy")] == [Decimal("-0.17"), Decimal("0.22"), -1]
    assert _num(g, f"{o}_lid_grip_point", "x") == Decimal("0.37")
    assert _num(g, f"{o}_lid_rest_plane", "z") == Decimal("0.25")
    # the button 5 cm from the left edge (body -y), 4.5 cm below the seam, 1 cm out of the face
    assert [_num(g, f"{o}_power_button_joint", k) for k in "xyz"] == [Decimal("0.18"), Decimal("-0.14"),
                                                                      Decimal("0.175")]
    assert [_num(g, f"{o}_button_rest_plane", k) for k in "xyz"] == [Decimal("0.18"), Decimal("-0.14"),
                                                                     Decimal("0.175")]
    assert _num(g, f"{o}_status_light_joint", "y") == Decimal("-0.09")
    assert _num(g, f"{o}_stand_point", "x") == Decimal("1.17")
    assert sorted(assets) == [f"{o}/{name}" for name in ASSET_FILES]
    # the stored picture is the example's (already 1024 px wide); the skin shows it
    assert assets[f"{o}/front_texture.png"][:8] == b"\x89PNG\r\n\x1a\n"
    assert b"map_Kd compact_printer_atlas.png" in assets[f"{o}/compact_printer.mtl"]
    v = np.array([[float(x) for x in ln.split()[1:]] for ln in assets[f"{o}/compact_printer.obj"].decode().splitlines()
                  if ln.startswith("v ")])
    assert v.min(axis=0) == pytest.approx([-0.17, -0.19, 0.0]) and v.max(axis=0) == pytest.approx([0.17, 0.19, 0.25])


def test_a_drawn_front_and_errors_that_name_the_key(tmp_path):
    drawn = EXAMPLE.read_text().replace("texture: compact_printer_front.png",
                                        "texture: {brand: ACME, model: Mini 2, seed: 5, ink: [10, 120, 40]}")
    text, assets = yaml_entry(drawn, source=str(tmp_path / "drawn.yaml"))
    assert len(assets) == 4 and "rh:textureHeightPx 674" in text
    bad = (EXAMPLE.read_text().replace("travel: 1.75, ", "").replace("side: left", "side: top")
           .replace("seed", "sede"))
    with pytest.raises(ExtensionError) as e:
        yaml_entry(bad.replace("inset: 0.05", "inset: 0.5"), source=str(EXAMPLE))
    errors = e.value.errors
    assert "printer.cover.travel: missing" in errors
    assert any(m.startswith("printer.button.side: 'top' is neither left nor right") for m in errors)
    assert any(m.startswith("printer.button.inset: 0.5 m") for m in errors)
    with pytest.raises(ExtensionError, match=r"printer.texture.sede: unknown key.*did you mean printer.texture.seed"):
        yaml_entry(drawn.replace("seed", "sede"), source=str(EXAMPLE))


# ------------------------------------------------------------------------------ broken pictures
def _not_an_image(folder: Path) -> str:
    (folder / "front.png").write_text("this is not a picture\n")
    return "front.png"


def _too_big(folder: Path) -> str:
    with open(folder / "front.png", "wb") as f:  # sparse: no disk used
        f.write(b"\x89PNG\r\n\x1a\n")
        f.truncate(MAX_TEXTURE_BYTES + 1)
    return "front.png"


def _truncated(folder: Path) -> str:
    (folder / "front.png").write_bytes(PICTURE.read_bytes()[:5000])
    return "front.png"


def _wrong_aspect(folder: Path) -> str:
    from PIL import Image

    Image.open(PICTURE).resize((1024, 1024)).save(folder / "square.png")
    return "square.png"


def _escaping_link(folder: Path) -> str:
    outside = folder.parent / f"{folder.name}-outside.png"
    shutil.copy(PICTURE, outside)
    os.symlink(outside, folder / "link.png")
    return "link.png"


def _gif(folder: Path) -> str:
    from PIL import Image

    Image.open(PICTURE).save(folder / "front.gif")
    return "front.gif"


BROKEN_PICTURES = {
    "missing": (lambda folder: "nowhere.png", "printer.texture: 'nowhere.png': no such file"),
    "not an image": (_not_an_image, "'front.png' is not an image: a PNG or a JPEG file is needed"),
    "a GIF": (_gif, "is not an image: a PNG or a JPEG file is needed"),
    "too big": (_too_big, f"more than the {MAX_TEXTURE_BYTES // 2 ** 20} MiB a texture may have"),
    "truncated": (_truncated, "'front.png' is not a readable image"),
    "wrong aspect": (_wrong_aspect, "is 1024 x 1024 px (aspect 1.000), but the front is 0.38 m wide and 0.25 m high"),
    "climbing out": (lambda folder: "../front.png", "climbs out of the description's folder"),
    "absolute": (lambda folder: str(PICTURE), "must be a path relative to the description's folder"),
    "a link out": (_escaping_link, "leads out of the description's folder"),
    "a folder": (lambda folder: (folder / "sub").mkdir() or "sub", "'sub' is not a regular file"),
}


@pytest.mark.parametrize("case", sorted(BROKEN_PICTURES))
def test_broken_pictures_are_rejected_and_the_layer_is_untouched(case, tmp_path):
    make, message = BROKEN_PICTURES[case]
    folder = tmp_path / "files"
    folder.mkdir()
    (tmp_path / "front.png").write_bytes(PICTURE.read_bytes())  # what "../front.png" would find
    path = _example_in(folder, make(folder), picture=False)
    fresh, kept = tmp_path / "fresh_layer", tmp_path / "layer"
    kept.mkdir()
    (kept / "other.ttl").write_text("# another entry\n")
    before = _snapshot(kept)
    for layer in (fresh, kept):
        with pytest.raises(ExtensionError) as e:
            add_file(path, layer_dir=layer, cache_dir=tmp_path / "cache")
        assert any(message in m for m in e.value.errors), e.value.errors
    assert not fresh.exists() and _snapshot(kept) == before


# ------------------------------------------------------------------------------ the layer
@pytest.fixture(scope="module")
def added(tmp_path_factory, cache_dir):
    """The example printer added to a layer of its own (HermiT once)."""
    layer = tmp_path_factory.mktemp("printer-layer")
    result = add_file(EXAMPLE, layer_dir=layer, cache_dir=cache_dir)
    return SimpleNamespace(layer=layer, result=result, kb=result.kb)


@pytest.mark.java
def test_kb_add_stores_the_picture_and_the_skin_with_the_entry(added):
    assert added.result.objects == ["compact_printer"]
    assert layer_files(added.layer) == [added.layer / "compact_printer.ttl"]
    folder = entry_asset_dir(added.layer, "compact_printer")
    assert folder == added.layer / "assets" / "compact_printer"
    assert sorted(p.name for p in folder.iterdir()) == ASSET_FILES
    _, assets = yaml_entry(EXAMPLE.read_text(), source=str(EXAMPLE))
    for rel, data in assets.items():
        assert (added.layer / "assets" / rel).read_bytes() == data
    assert not [p for p in (added.layer / "assets").iterdir() if p.name.startswith(".")]  # no staging left


@pytest.mark.java
def test_the_builder_and_the_recogniser_find_the_layer_assets(added):
    from perception.recognition import PlanarModel
    from sim.articulated import ArticulatedModel

    model = ArticulatedModel.from_kb(added.kb, "compact_printer")
    skin = next(s for link in model.links if link.name == "body" for s in link.shapes if s.kind == "mesh")
    assert Path(skin.mesh) == added.layer / "assets" / "compact_printer" / "compact_printer.obj"
    planar = PlanarModel.from_kb(added.kb, "compact_printer")
    assert planar.source == added.layer / "assets" / "compact_printer" / "front_texture.png"
    assert planar.texture.shape == (674, 1024) and (planar.width, planar.height) == (0.38, 0.25)
    assert added.kb.graph.value(RH.compact_printer, RH.refineEstimateWithin).toPython() == Decimal("1.3")


@pytest.mark.java
def test_the_recogniser_finds_the_new_printer_in_a_rendered_view(added):
    from perception.camera import CameraIntrinsics, Pose, look_at
    from perception.recognition import PlanarModel, PlanarRecogniser
    from sim.articulated import ArticulatedModel, load_articulated
    from sim.camera import render
    from sim.world import World

    K = CameraIntrinsics.from_vertical_fov(640, 480, math.radians(60.0))
    world = World(gui=False)
    try:
        yaw = math.radians(170.0)
        body = load_articulated(world, ArticulatedModel.from_kb(added.kb, "compact_printer"),
                                position=[2.0, 0.3, 0.6], yaw=yaw)
        position, rotation = body.link_pose("body")
        normal, lateral = rotation[:, 0], rotation[:, 1]
        centre = position + rotation @ np.array([0.17, 0.0, 0.125])
        own = PlanarRecogniser(PlanarModel.from_kb(added.kb, "compact_printer"), K)
        shipped = PlanarRecogniser(PlanarModel.from_kb(added.kb, "printer"), K)
        # head-on from 1 m, and from 1.5 m 20 degrees off (the run's first detection was at
        # 1.9 m; in this bare scene, from 2 m on, the 0.38 m front is found at some angles only)
        for distance, angle in ((1.0, 0.0), (1.5, 20.0)):
            a = math.radians(angle)
            eye = centre + distance * (math.cos(a) * normal + math.sin(a) * lateral)
            eye[2] = 1.15
            cam = Pose(eye, look_at(eye, centre))
            image = render(world.client, *cam, K)
            det = own.detect(image, cam)
            assert det.found, (distance, det.reason)
            err = float(np.linalg.norm(det.pose_world.position - position))
            R = det.pose_world.rotation
            dyaw = math.degrees(math.atan2(R[1, 0], R[0, 0]) - yaw)
            dyaw = abs((dyaw + 180.0) % 360.0 - 180.0)
            assert err <= 0.01 and dyaw <= 1.0, (distance, err, dyaw)
            # the shipped printer's picture is another texture: it is not found here
            assert not shipped.detect(image, cam).found
    finally:
        world.close()


@pytest.mark.java
def test_a_rejected_or_interrupted_add_leaves_no_assets(tmp_path, cache_dir, monkeypatch):
    import ontology.extension as ext

    layer = tmp_path / "layer"
    with pytest.raises(ExtensionError, match="the simulation says no"):
        add_file(EXAMPLE, layer_dir=layer, cache_dir=cache_dir, check=lambda kb, r: ["the simulation says no"])
    assert not layer.exists()

    def stopped(target, text):
        raise KeyboardInterrupt

    monkeypatch.setattr(ext, "write_atomically", stopped)
    with pytest.raises(KeyboardInterrupt):
        add_file(EXAMPLE, layer_dir=layer, cache_dir=cache_dir)
    assert layer_files(layer) == [] and not entry_asset_dir(layer, "compact_printer").exists()
    assert [p.name for p in layer.iterdir()] in (["assets", ".lock"], [".lock", "assets"])
    assert list((layer / "assets").iterdir()) == []
    # an asset folder that no Turtle names (an add killed in between) is replaced by the next add
    monkeypatch.undo()
    stale = entry_asset_dir(layer, "compact_printer")
    stale.mkdir(parents=True)
    (stale / "stale.png").write_bytes(b"old")
    add_file(EXAMPLE, layer_dir=layer, cache_dir=cache_dir)
    assert sorted(p.name for p in stale.iterdir()) == ASSET_FILES


@pytest.mark.java
def test_kb_remove_takes_the_assets_too(tmp_path, cache_dir):
    layer = tmp_path / "layer"
    add_file(EXAMPLE, layer_dir=layer, cache_dir=cache_dir)
    assert "compact_printer" in layer_entries(layer_files(layer))
    remove_entry("compact_printer", layer_dir=layer, cache_dir=cache_dir)
    assert layer_files(layer) == [] and not entry_asset_dir(layer, "compact_printer").exists()


# ------------------------------------------------------------------------------ the whole task
@pytest.mark.sweep  # minutes of wall time: make test-sweep
@pytest.mark.java
def test_pr2_operates_the_second_printer(tmp_path, capsys, monkeypatch):
    from planner.cli import main

    layer = tmp_path / "layer"
    monkeypatch.setenv("ROBOHOW_KB", str(layer))
    assert main(["kb", "add", str(EXAMPLE)]) == 0
    capsys.readouterr()
    out = tmp_path / "run"
    code = main(["run", "operate_printer", "--object", "compact_printer", "--robot", "pr2", "--seed", "1",
                 "--out", str(out), "--quiet"])
    stdout = capsys.readouterr().out
    s = json.loads((out / "summary.json").read_text())
    assert code == 0 and stdout.startswith("SUCCESS"), stdout
    assert s["object"] == "compact_printer" and s["world"]["met"] is True
    met = {c["goal"].split()[0]: c["met"] for c in s["world"]["conditions"]}
    assert met == {"compact_printer/lower_tray_joint": True, "compact_printer/upper_cover_joint": True,
                   "compact_printer/power_on": True}
    assert s["scene_values"]["compact_printer/lower_tray_joint"] >= 0.15
    assert s["scene_values"]["compact_printer/upper_cover_joint"] >= math.radians(60)
    final = s["sensing"]["vision"]["final_estimate"]
    assert final["estimate_error_m"] <= 0.01 and final["estimate_angle_error_deg"] <= 2.0
