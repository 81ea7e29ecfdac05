"""The assets the knowledge base references (ontology/assets): they exist, agree with the
KB's numbers, and PyBullet shows the printer's front texture on its model."""
from __future__ import annotations


import numpy as np
import pytest
import rdflib
from PIL import Image

from ontology.assets import ASSET_DIR, asset_path, make_printer_assets, printer_front_from_kb
from ontology.kb import RH, SHIPPED_FILES


@pytest.fixture(scope="module")
def asserted() -> rdflib.Graph:
    g = rdflib.Graph()
    for path in SHIPPED_FILES:
        g.parse(str(path), format="turtle")
    return g


@pytest.fixture(scope="module")
def front(asserted):
    return printer_front_from_kb(asserted)


def test_every_referenced_asset_is_shipped(asserted):
    referenced = [str(o) for p in (RH.modelAsset, RH.frontTextureAsset) for o in asserted.objects(None, p)]
    assert sorted(referenced) == ["printer/front_texture.png", "printer/printer.obj"]
    for rel in referenced:
        assert asset_path(rel).stat().st_size > 0
    with pytest.raises(FileNotFoundError, match="python -m ontology.assets"):
        asset_path("printer/missing.obj")


def test_front_texture_agrees_with_the_model(front):
    img = np.asarray(Image.open(ASSET_DIR / "printer" / "front_texture.png").convert("RGB"))
    assert img.shape == (front.height_px, front.width_px, 3) == (796, 1024, 3)
    # the power button is drawn where the KB's button joint puts it (dark face, green ring)
    u, v = front.pixel(front.button_y, front.button_z)
    assert tuple(img[int(v), int(u) + 6]) == (30, 30, 34)
    r = front.px(front.button_radius)
    assert tuple(img[int(v), int(u - r + 1)]) == (120, 220, 120)
    # the tray's handle slot at the tray joint's height, centred
    u, v = front.pixel(0.0, front.tray_z)
    assert tuple(img[int(v), int(u)]) == (45, 45, 50)
    # the model's aspect is the face's
    assert front.width_px / front.height_px == pytest.approx(front.width / front.height, rel=1e-3)


def test_model_is_the_printer_box(front):
    lines = (ASSET_DIR / "printer" / "printer.obj").read_text().splitlines()
    v = np.array([[float(x) for x in line.split()[1:]] for line in lines if line.startswith("v ")])
    assert v.min(axis=0) == pytest.approx([-front.depth / 2, -front.width / 2, 0.0])
    assert v.max(axis=0) == pytest.approx([front.depth / 2, front.width / 2, front.height])
    assert sum(line.startswith("f ") for line in lines) == 6
    assert "map_Kd printer_atlas.png" in (ASSET_DIR / "printer" / "printer.mtl").read_text()


def test_regenerated_assets_match_the_shipped_ones(tmp_path, front):
    written = make_printer_assets(tmp_path, front)
    assert {p.name for p in written} == {p.name for p in (ASSET_DIR / "printer").iterdir()}
    assert (tmp_path / "printer" / "printer.obj").read_text() == (ASSET_DIR / "printer" / "printer.obj").read_text()
    new = np.asarray(Image.open(tmp_path / "printer" / "front_texture.png"), dtype=float)
    old = np.asarray(Image.open(ASSET_DIR / "printer" / "front_texture.png"), dtype=float)
    # identical with this Pillow; another one may anti-alias the text a little differently
    assert np.abs(new - old).mean() < 2.0


def test_pybullet_shows_the_front_texture(front):
    from sim.world import World  # (imports pybullet quietly first)
    import pybullet as p

    world = World()
    try:
        cid = world.client
        shape = p.createVisualShape(p.GEOM_MESH, fileName=str(ASSET_DIR / "printer" / "printer.obj"),
                                    physicsClientId=cid)
        body = p.createMultiBody(baseMass=0, baseVisualShapeIndex=shape, basePosition=[0, 0, 0],
                                 physicsClientId=cid)
        tex = p.loadTexture(str(ASSET_DIR / "printer" / "printer_atlas.png"), physicsClientId=cid)
        p.changeVisualShape(body, -1, textureUniqueId=tex, physicsClientId=cid)
        # look at the front face (+x) head-on from 1 m
        rgb = world.render_rgb(320, 240, target=(0.2, 0.0, front.height / 2), distance=1.0, yaw=90.0,
                               pitch=0.0, fov=40.0)
    finally:
        world.close()
    # a pinhole camera 1 m in front of the face: a face point (y, z) is seen at
    # u = w/2 + f y, v = h/2 - f (z - h_face/2), f from the vertical field of view
    h, w, _ = rgb.shape
    f = (h / 2) / np.tan(np.radians(40.0) / 2)

    def seen(y: float, z: float) -> np.ndarray:
        return rgb[int(round(h / 2 - f * (z - front.height / 2))), int(round(w / 2 + f * y))].astype(int)

    # the power button is dark where the KB puts it, on the viewer's left (y < 0); at the
    # mirrored point is the bright green display: the texture is on, the right way round
    button = seen(front.button_y, front.button_z)
    mirrored = seen(-front.button_y, front.button_z)
    assert button.sum() < 120, button
    assert mirrored[1] > mirrored[0] + 20 and mirrored[1] > mirrored[2] + 20 and mirrored.sum() > 250, mirrored
