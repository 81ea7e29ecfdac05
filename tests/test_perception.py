"""Camera math, PyBullet rendering and recognition of the printer's front (perception/, sim/camera.py).

The printer's OBJ with its atlas stands on a 0.70 m stand in a headless PyBullet world
with two textured distractor boxes; sim.camera.render gives the images and the body's
``getBasePositionAndOrientation`` the truth.
"""
from __future__ import annotations

import math
from pathlib import Path

import cv2
import numpy as np
import pytest

from sim.world import World  # (imports pybullet quietly first)
import pybullet as p

from ontology.assets import ASSET_DIR
from ontology.kb import RH, KnowledgeBase
from perception.camera import CameraGeometryError, CameraIntrinsics, Pose, look_at, project
from perception.recognition import (Detection, PlanarModel, PlanarRecogniser, RecognitionConfigError,
                                    RecognitionInputError, RecognitionModelError, box_front_face)
from sim.camera import render

PRINTER_XY = (2.0, 0.3)
PRINTER_YAW = math.radians(170.0)  # its front faces roughly -x, not axis-aligned
STAND = 0.70
CAMERA_Z = 1.15
K640 = CameraIntrinsics.from_vertical_fov(640, 480, math.radians(60.0))


# ----------------------------------------------------------------------- fixtures
def _texture_box(cid: int, folder: Path, name: str, half, position, yaw: float, seed: int) -> int:
    """A box showing a whole random texture (blobs, bars, a word) on each face: an OBJ with
    UVs, since PyBullet's GEOM_BOX crops a texture on every face."""
    rng = np.random.default_rng(seed)
    img = np.full((256, 256, 3), rng.integers(120, 230, size=3), dtype=np.uint8)
    for _ in range(14):
        cv2.circle(img, tuple(int(v) for v in rng.integers(0, 256, 2)), int(rng.integers(6, 30)),
                   tuple(int(v) for v in rng.integers(0, 255, 3)), -1)
    for _ in range(10):
        x, y = (int(v) for v in rng.integers(0, 216, 2))
        cv2.rectangle(img, (x, y), (x + int(rng.integers(4, 40)), y + int(rng.integers(4, 40))),
                      tuple(int(v) for v in rng.integers(0, 255, 3)), -1)
    cv2.putText(img, "ACME 42", (10, 128), cv2.FONT_HERSHEY_SIMPLEX, 1.2, (20, 20, 20), 3)
    cv2.imwrite(str(folder / f"{name}.png"), img)
    faces = (((1, -1, -1), (1, 1, -1), (1, 1, 1), (1, -1, 1)), ((-1, 1, -1), (-1, -1, -1), (-1, -1, 1), (-1, 1, 1)),
             ((1, 1, -1), (-1, 1, -1), (-1, 1, 1), (1, 1, 1)), ((-1, -1, -1), (1, -1, -1), (1, -1, 1), (-1, -1, 1)),
             ((-1, -1, 1), (1, -1, 1), (1, 1, 1), (-1, 1, 1)))
    lines = [f"mtllib {name}.mtl", "vt 0 0", "vt 1 0", "vt 1 1", "vt 0 1", "usemtl m"]
    for i, face in enumerate(faces):
        lines += [f"v {a * half[0]} {b * half[1]} {c * half[2]}" for a, b, c in face]
        lines.append("f " + " ".join(f"{4 * i + j + 1}/{j + 1}" for j in range(4)))
    (folder / f"{name}.obj").write_text("\n".join(lines) + "\n")
    (folder / f"{name}.mtl").write_text(f"newmtl m\nKd 1 1 1\nmap_Kd {name}.png\n")
    vis = p.createVisualShape(p.GEOM_MESH, fileName=str(folder / f"{name}.obj"), physicsClientId=cid)
    body = p.createMultiBody(0, -1, vis, basePosition=list(position),
                             baseOrientation=p.getQuaternionFromEuler([0, 0, yaw]), physicsClientId=cid)
    p.changeVisualShape(body, -1, textureUniqueId=p.loadTexture(str(folder / f"{name}.png"), physicsClientId=cid),
                        physicsClientId=cid)
    return body


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    """The world, the printer's true root pose, its face centre and outward normal."""
    folder = tmp_path_factory.mktemp("perception-scene")
    world = World(gui=False)
    cid = world.client
    x, y = PRINTER_XY
    orn = p.getQuaternionFromEuler([0, 0, PRINTER_YAW])
    stand = p.createVisualShape(p.GEOM_BOX, halfExtents=[0.22, 0.26, STAND / 2], rgbaColor=[0.45, 0.35, 0.28, 1],
                                physicsClientId=cid)
    p.createMultiBody(0, -1, stand, basePosition=[x, y, STAND / 2], baseOrientation=orn, physicsClientId=cid)
    shape = p.createVisualShape(p.GEOM_MESH, fileName=str(ASSET_DIR / "printer" / "printer.obj"), physicsClientId=cid)
    printer = p.createMultiBody(0, -1, shape, basePosition=[x, y, STAND], baseOrientation=orn, physicsClientId=cid)
    tex = p.loadTexture(str(ASSET_DIR / "printer" / "printer_atlas.png"), physicsClientId=cid)
    p.changeVisualShape(printer, -1, textureUniqueId=tex, physicsClientId=cid)
    # distractors: one beside the printer, one behind the cameras
    _texture_box(cid, folder, "beside", (0.2, 0.2, 0.25), (1.9, 1.2, 0.25), 0.4, seed=1)
    _texture_box(cid, folder, "behind", (0.3, 0.3, 0.4), (-0.2, 0.4, 0.4), -0.3, seed=2)
    position, quat = p.getBasePositionAndOrientation(printer, physicsClientId=cid)
    truth = Pose(np.array(position), np.array(p.getMatrixFromQuaternion(quat)).reshape(3, 3))
    yield {"world": world, "client": cid, "truth": truth, "face_centre": truth.apply([0.20, 0.0, 0.175]),
           "normal": truth.rotation[:, 0], "lateral": truth.rotation[:, 1]}
    world.close()


@pytest.fixture(scope="module")
def model():
    return PlanarModel.from_kb(KnowledgeBase.load(reason=False), "printer")


@pytest.fixture(scope="module")
def recogniser(model):
    return PlanarRecogniser(model, K640)


def _camera(scene, distance: float, angle_deg: float = 0.0) -> Pose:
    """A camera ``distance`` from the face centre, ``angle_deg`` off its normal (towards the
    printer's +y), CAMERA_Z high, looking at the face centre."""
    a = math.radians(angle_deg)
    eye = scene["face_centre"] + distance * (math.cos(a) * scene["normal"] + math.sin(a) * scene["lateral"])
    eye[2] = CAMERA_Z
    return Pose(eye, look_at(eye, scene["face_centre"]))


def _errors(det: Detection, truth: Pose) -> tuple[float, float]:
    """Root position error [m] and yaw error [deg] of a detection's world pose."""
    R = det.pose_world.rotation
    dyaw = math.atan2(R[1, 0], R[0, 0]) - math.atan2(truth.rotation[1, 0], truth.rotation[0, 0])
    return (float(np.linalg.norm(det.pose_world.position - truth.position)),
            abs(math.degrees(math.atan2(math.sin(dyaw), math.cos(dyaw)))))


# ----------------------------------------------------------------------- camera math
def test_intrinsics_from_vertical_fov():
    K = CameraIntrinsics.from_vertical_fov(640, 480, math.radians(60.0))
    assert K.fx == pytest.approx(415.692, abs=1e-3) and K.fy == K.fx
    assert (K.cx, K.cy) == (320.0, 240.0)
    assert np.allclose(K.matrix(), [[K.fx, 0, 320], [0, K.fy, 240], [0, 0, 1]])
    assert math.degrees(K.horizontal_fov) == pytest.approx(75.18, abs=0.01)
    half = K.scaled(0.5)
    assert (half.width, half.height, half.cx, half.cy) == (320, 240, 159.75, 119.75)
    assert half.vertical_fov == pytest.approx(K.vertical_fov)
    with pytest.raises(CameraGeometryError):
        CameraIntrinsics.from_vertical_fov(640, 480, 0.0)


def test_look_at_and_project():
    R = look_at((0, 0, 1), (5, 0, 1))  # looking along world +x
    assert np.allclose(R, np.column_stack([(0, -1, 0), (0, 0, -1), (1, 0, 0)]))
    cam = Pose((0.0, 0.0, 1.0), R)
    pts = project(K640, cam, [(2, 0, 1), (2, -0.5, 1.5), (-1, 0, 1)])
    assert np.allclose(pts.pixels[0], (320, 240))
    # 0.5 m to the camera's right (world -y) and 0.5 m up, 2 m ahead
    assert np.allclose(pts.pixels[1], (320 + K640.fx / 4, 240 - K640.fy / 4))
    assert np.isnan(pts.pixels[2]).all() and pts.depth[2] < 0
    assert np.allclose((cam @ cam.inverse()).rotation, np.eye(3))
    with pytest.raises(CameraGeometryError):
        look_at((0, 0, 0), (0, 0, 3))


def test_render_projects_world_points_where_K_does():
    """Sphere centroids in the image land where K projects their centres (off-centre
    principal point, fx != fy, odd size): the view and projection matrices are exact."""
    K = CameraIntrinsics(321, 243, 250.0, 262.0, 170.3, 110.7)
    points = [(2.0, 0.1, 1.0), (2.2, 0.6, 1.35), (1.8, -0.5, 0.7), (2.5, -0.2, 1.5)]
    with World(gui=False, ground=False) as world:
        cid = world.client
        for q in points:
            vis = p.createVisualShape(p.GEOM_SPHERE, radius=0.025, rgbaColor=[1, 0, 0, 1], physicsClientId=cid)
            p.createMultiBody(0, -1, vis, basePosition=q, physicsClientId=cid)
        eye = np.array([0.0, 0.1, 1.0])
        cam = Pose(eye, look_at(eye, (2.0, 0.0, 1.1)))
        img = render(cid, cam.position, cam.rotation, K).astype(int)
    assert img.shape == (243, 321, 3)
    red = (img[:, :, 0] > 120) & (img[:, :, 1] < 60) & (img[:, :, 2] < 60)
    n, labels = cv2.connectedComponents(red.astype(np.uint8))
    assert n - 1 == len(points)
    found = [np.array(np.nonzero(labels == i))[::-1].mean(axis=1) for i in range(1, n)]  # (u, v)
    expected = project(K, cam, points).pixels
    for e in expected:
        assert min(np.linalg.norm(f - e) for f in found) < 0.5, (e, found)


# ----------------------------------------------------------------------- the model
def test_model_from_the_shipped_kb(model):
    assert model.name == "printer" and model.texture.shape == (796, 1024) and model.texture.dtype == np.uint8
    assert (model.width, model.height) == (0.45, 0.35)
    # the texture's corners on the printer's +x face (root at the bottom centre, z up):
    # top-left at y = -w/2 (the viewer's left), z = h; bottom-right at y = +w/2, z = 0
    corners = model.face_to_object.apply(model.face_corners)
    assert np.allclose(corners, [[0.2, -0.225, 0.35], [0.2, 0.225, 0.35], [0.2, 0.225, 0.0], [0.2, -0.225, 0.0]])
    assert len(model.features.texture_px) > 1000
    assert model.features is model.features  # learnt once


def test_face_convention_agrees_with_the_obj_uvs(model):
    """Every vertex of the OBJ's front face sits where the model puts its texture pixel."""
    text = (ASSET_DIR / "printer" / "printer.obj").read_text().splitlines()
    v = [tuple(map(float, ln.split()[1:])) for ln in text if ln.startswith("v ")]
    vt = [tuple(map(float, ln.split()[1:])) for ln in text if ln.startswith("vt ")]
    front = next(ln for ln in text if ln.startswith("f ") and ln.split()[1].split("/")[2] == "1")
    atlas = 1024  # the atlas is square; the front texture fills its top 796 rows
    W, H = model.texture_size
    for corner in front.split()[1:]:
        vi, ti, _ = (int(k) - 1 for k in corner.split("/"))
        u_obj, v_obj = vt[ti]
        pixel = (u_obj * W - 0.5, (1.0 - v_obj) * atlas - 0.5)  # OBJ v = 0 is the image bottom
        assert np.allclose(model.object_point(pixel)[0], v[vi], atol=1e-6)


def test_model_errors_name_what_is_missing(tmp_path):
    kb = KnowledgeBase.load(reason=False)
    with pytest.raises(RecognitionModelError, match="rh:chest_of_drawers has no rh:frontTextureAsset"):
        PlanarModel.from_kb(kb, "chest_of_drawers")
    with pytest.raises(RecognitionModelError, match="knows no object rh:no_such_thing"):
        PlanarModel.from_kb(kb, "no_such_thing")
    with pytest.raises(RecognitionModelError, match="not a file"):
        PlanarModel.from_kb(kb, "printer", asset_dir=tmp_path)
    g = kb.graph
    width = g.value(RH.printer, RH.width)
    g.remove((RH.printer, RH.width, width))
    try:
        with pytest.raises(RecognitionModelError, match="rh:printer has no rh:width"):
            PlanarModel.from_kb(g, "printer")
    finally:
        g.add((RH.printer, RH.width, width))
    with pytest.raises(RecognitionModelError, match="grayscale uint8"):
        PlanarModel("x", np.zeros((10, 10, 3), np.float32), 0.1, 0.1, box_front_face(0.1, 0.1, 0.1))
    with pytest.raises(RecognitionModelError, match="too few SIFT features"):
        PlanarModel.box_front("blank", np.full((64, 64), 128, np.uint8), width=0.1, depth=0.1, height=0.1).features


# ----------------------------------------------------------------------- recognition
def test_found_at_1m_head_on(scene, recogniser, model):
    cam = _camera(scene, 1.0)
    det = recogniser.detect(render(scene["client"], *cam, K640), cam)
    assert det.found, det.reason
    assert det.reason == "" and det.inliers >= 25 and det.reprojection_px < 1.5
    err, yaw = _errors(det, scene["truth"])
    assert err <= 0.01 and yaw <= 2.0, (err, yaw)
    assert det.tilt_deg < 2.0 and det.distance_m == pytest.approx(np.linalg.norm(cam.position - scene["face_centre"]),
                                                                  abs=0.02)
    # the camera-frame pose is the world pose seen from the camera
    assert np.allclose((cam @ det.pose_camera).position, det.pose_world.position)
    truth_corners = project(K640, cam, scene["truth"].apply(model.face_to_object.apply(model.face_corners))).pixels
    assert np.abs(det.corners_px - truth_corners).max() < 3.0
    assert np.allclose(det.pose_world.rotation[:, 2], (0, 0, 1))  # the upright fit (upright_refine)
    # the free 6-DOF fit agrees at this range
    free = PlanarRecogniser(model, K640, upright_refine=False).detect(render(scene["client"], *cam, K640), cam)
    assert free.found and np.linalg.norm(free.pose_world.position - det.pose_world.position) < 0.01
    assert free.tilt_deg < 2.0 and free.reprojection_px < det.reprojection_px + 0.3


def test_found_at_2m_30deg(scene, recogniser):
    cam = _camera(scene, 2.0, 30.0)
    det = recogniser.detect(render(scene["client"], *cam, K640), cam)
    assert det.found, det.reason
    err, yaw = _errors(det, scene["truth"])
    assert err <= 0.05 and yaw <= 4.0, (err, yaw)


def test_found_at_3m(scene, recogniser):
    cam = _camera(scene, 3.0)
    det = recogniser.detect(render(scene["client"], *cam, K640), cam)
    assert det.found, det.reason
    err, _ = _errors(det, scene["truth"])
    assert err <= 0.10, err
    assert det.zoom > 1.0  # a 62 px wide face needs the close look


def _moved(pose: Pose, dx: float, dy: float, dyaw_deg: float) -> Pose:
    c, s = math.cos(math.radians(dyaw_deg)), math.sin(math.radians(dyaw_deg))
    return Pose(pose.position + np.array([dx, dy, 0.0]), np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]) @ pose.rotation)


def test_a_prior_is_tracked_with_one_close_look(scene, recogniser, model):
    """Given where the printer was estimated (5 cm and 3° off), the face's quad under that
    prior is looked at first and decides; with no prior the cold stages decide."""
    cam = _camera(scene, 2.0, 20.0)
    img = render(scene["client"], *cam, K640)
    truth_corners = project(K640, cam, scene["truth"].apply(model.face_to_object.apply(model.face_corners))).pixels
    assert np.abs(recogniser.prior_quad(scene["truth"], cam) - truth_corners).max() < 1e-6
    cold = recogniser.detect(img, cam)
    assert cold.found and cold.stage in ("close look", "whole image")
    det = recogniser.detect(img, cam, prior=_moved(scene["truth"], 0.04, -0.03, 3.0))
    assert det.found and det.stage == "prior look", det.reason
    err, yaw = _errors(det, scene["truth"])
    assert err <= 0.05 and yaw <= 4.0, (err, yaw)


def test_a_wrong_prior_falls_back_to_the_cold_search(scene, recogniser):
    """A prior 1.5 m off (its quad on the wall beside the printer, or behind the camera):
    the prior look fails and the coarse-to-fine search still finds the printer."""
    cam = _camera(scene, 1.5)
    img = render(scene["client"], *cam, K640)
    for prior in (_moved(scene["truth"], 0.0, 1.5, 0.0), Pose(cam.position - 2.0 * scene["normal"],
                                                                scene["truth"].rotation)):
        det = recogniser.detect(img, cam, prior=prior)
        assert det.found and det.stage != "prior look", det.reason
        err, _ = _errors(det, scene["truth"])
        assert err <= 0.03, err
    with pytest.raises(RecognitionInputError, match="a prior needs the camera's world pose"):
        recogniser.detect(img, prior=scene["truth"])


def test_not_found_when_turned_away(scene, recogniser):
    """The camera at the 1 m spot turned round: the distractor behind it fills the view."""
    cam = _camera(scene, 1.0)
    eye = cam.position
    away = Pose(eye, look_at(eye, (-0.2, 0.4, 0.5)))
    img = render(scene["client"], *away, K640)
    assert img.std() > 20  # there is texture to match against
    det = recogniser.detect(img, away)
    assert not det.found and det.reason, det


def test_upright_gate_rejects_a_tilted_fit(scene, recogniser):
    """Told a camera pose rolled 30° about its optical axis, the printer would stand 30°
    tilted in the world: rejected by the upright gate, accepted without the camera pose."""
    cam = _camera(scene, 1.0)
    img = render(scene["client"], *cam, K640)
    c, s = math.cos(math.radians(30.0)), math.sin(math.radians(30.0))
    rolled = Pose(cam.position, cam.rotation @ np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]))
    det = recogniser.detect(img, rolled)
    # (the camera looks down a little, so the roll tilts the printer's z by a bit less)
    assert not det.found and det.reason.startswith("not upright: ") and "° tilt > 10°" in det.reason
    assert 26.0 < det.tilt_deg < 30.0
    assert recogniser.detect(img).found  # no camera pose: no upright gate, no world pose
    assert recogniser.detect(img).pose_world is None


def test_bad_parameters_raise(model):
    with pytest.raises(RecognitionConfigError, match="ratio and vote_ratio") as err:
        PlanarRecogniser(model, K640, ratio=1.5, min_inliers=3)
    assert "min_inliers" in str(err.value)  # every problem is named


def test_bad_queries_raise(recogniser):
    with pytest.raises(RecognitionInputError, match="intrinsics are 640 x 480"):
        recogniser.detect(np.zeros((240, 320, 3), np.uint8))
    with pytest.raises(RecognitionInputError, match="uint8"):
        recogniser.detect(np.zeros((480, 640, 3), np.float32))
    det = recogniser.detect(np.full((480, 640, 3), 90, np.uint8))
    assert not det.found and det.reason == "0 image features < 25"


def test_a_recogniser_matches_the_same_whatever_ran_before_in_the_process(model):
    """FLANN's randomised k-d trees draw their splits from OpenCV's RNG: a recogniser
    resets it before building them, so that two built with other draws in between (a
    campaign worker's trials one after the other) find the same neighbours."""
    first = PlanarRecogniser(model, K640)
    cv2.randu(np.zeros((100, 10), np.float32), 0.0, 1.0)  # what another trial, or anything else, drew
    second = PlanarRecogniser(model, K640)
    rng = np.random.default_rng(0)
    query = model.features.descriptors[rng.choice(len(model.features.descriptors), 400, replace=False)]
    query = (query + rng.normal(0.0, 25.0, query.shape)).astype(np.float32)  # near, not on, the model's
    a, _ = first._match(query)
    b, _ = second._match(query)
    assert np.array_equal(a, b)
