"""Printer recognition benchmark: render views of the printer, recognise it, score and time it.

    .venv/bin/python benchmarks/recognition.py --json [--views 20] [--negatives 10] [--seed 0]
                                               [--images DIR]

Scene (PyBullet, headless, ``sim.world.World``): a 6 m x 6 m room (checker floor, walls of
1 m x 2.5 m textured panels), the printer's OBJ with its atlas (``ontology/assets/printer``)
on a 0.70 m cabinet at (2.6, 0) facing -x, and four distractor boxes on stands, every face
showing a random texture (blobs, bars, a word; OBJs, since PyBullet's GEOM_BOX crops a
texture on each face).  Views: ``--views`` cameras (seeded) 0.8–3.0 m from the printer's
face centre, up to 45° off its normal, 1.1–1.4 m high, aimed ±12° / ±5° off the face so the
printer is not centred, each with a random light direction; plus ``--negatives`` cameras
turned > 60° away from the printer (false positives).  Each view is rendered at 640 x 480
and at 320 x 240 (vertical field of view 60°, ``sim.camera.render``, ER_TINY_RENDERER;
``--images`` writes them out) and searched by:

* ``coarse_to_fine``: ``perception.recognition.PlanarRecogniser`` as shipped (synthesised
  training views, coarse image, close looks at proposals, upright fit);
* ``free_pose``: the same, returning the 6-DOF PnP pose rather than the upright fit
  (``upright_refine=False``);
* ``single_pass``: the same model, one search of the whole image (``close_looks=False``);
* ``pyramid_single_pass``: the feasibility study's model (the texture at 1, 1/2, 1/4, 1/8,
  ``TrainingViews.pyramid()``) and one search;
* ``tracking``: ``coarse_to_fine`` given a prior (``detect(..., prior=)``), as a run's
  camera is once the printer was found: the true pose 5 cm and 3° off (an estimate about ten
  times worse than the runs' first ones), on the printer-free views too.

Reported per resolution and configuration: recognition time per image (p50 / p95 [ms], wall
clock, OpenCV's default threads), the detection rate (accepted with the root position
within 30 cm of the truth; ``wrong``: accepted but farther), the rate per distance band,
the errors of the correct ones (root position [cm], yaw [deg], p50 / p90 / max), the false
positives on the printer-free views and their time; the render time per image; SIFT alone
at 640 x 480, 320 x 240 and 384 x 288 (``sift_reference_ms``: the machine's speed in this
run, the bulk of a search's cost); and the target (p50 <= 60 ms at 640 x 480, also as a
multiple of one whole-image SIFT pass) for a first detection and for tracking.  Ground truth: the printer body's
``getBasePositionAndOrientation``.  The machine is shared: the load average at start and
end is in the report.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path
from typing import NamedTuple, Optional

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from report_output import finish  # noqa: E402  (benchmarks/, the script's own folder)

from sim.world import World, quiet_stdout  # noqa: E402

with quiet_stdout(stderr=True):
    import pybullet as p  # noqa: E402

from ontology.assets import ASSET_DIR  # noqa: E402
from ontology.kb import KnowledgeBase  # noqa: E402
from perception.camera import CameraIntrinsics, Pose, look_at  # noqa: E402
from perception.recognition import PlanarModel, PlanarRecogniser, TrainingViews  # noqa: E402
from sim.camera import render  # noqa: E402

PRINTER_XY = (2.6, 0.0)
PRINTER_YAW = math.pi          # front (+x of the printer) facing the room's -x
CABINET_HEIGHT = 0.70
VFOV = math.radians(60.0)
RESOLUTIONS = ((640, 480), (320, 240))
CORRECT_M = 0.30               # accepted within this of the truth: a correct detection
TARGET_640_P50_MS = 60.0
PRIOR_ERROR_M = 0.05           # tracking: the prior's position error
PRIOR_YAW_DEG = 3.0            # and its yaw error
DISTANCE_BANDS = ((0.8, 1.5), (1.5, 2.25), (2.25, 3.0))


class Scene(NamedTuple):
    """The built room: the printer's body id, its true root pose and its face centre."""

    client: int
    printer: int
    printer_pose: Pose
    face_centre: np.ndarray
    face_normal: np.ndarray


class View(NamedTuple):
    """One camera: world pose (OpenCV axes), light direction, distance and angle to the face."""

    pose: Pose
    light: np.ndarray
    distance_m: float
    angle_deg: float


def _texture_file(folder: Path, name: str, rng, size: int = 256) -> str:
    """A random distractor texture (blobs, bars, a word) as a PNG; returns its path."""
    import cv2

    img = np.full((size, size, 3), rng.integers(120, 230, size=3), dtype=np.uint8)
    for _ in range(14):
        c = tuple(int(v) for v in rng.integers(0, size, 2))
        cv2.circle(img, c, int(rng.integers(6, 30)), tuple(int(v) for v in rng.integers(0, 255, 3)), -1)
    for _ in range(10):
        x, y = (int(v) for v in rng.integers(0, size - 40, 2))
        cv2.rectangle(img, (x, y), (x + int(rng.integers(4, 40)), y + int(rng.integers(4, 40))),
                      tuple(int(v) for v in rng.integers(0, 255, 3)), -1)
    word = "".join(chr(int(c)) for c in rng.integers(65, 91, 6))
    cv2.putText(img, word, (10, size // 2), cv2.FONT_HERSHEY_SIMPLEX, 1.2, (20, 20, 20), 3)
    path = folder / f"{name}.png"
    cv2.imwrite(str(path), img)
    return str(path)


def _box(cid: int, half, position, yaw: float = 0.0, rgba=(0.6, 0.6, 0.6, 1.0)) -> int:
    """A plain coloured box (visual only)."""
    vis = p.createVisualShape(p.GEOM_BOX, halfExtents=list(half), rgbaColor=list(rgba), physicsClientId=cid)
    return p.createMultiBody(0, -1, vis, basePosition=list(position),
                             baseOrientation=p.getQuaternionFromEuler([0, 0, yaw]), physicsClientId=cid)


# the six faces of a box as corner sign triples, counter-clockwise seen from outside, from
# the texture's bottom-left corner (PyBullet's GEOM_BOX crops its texture on every face, so
# distractors are OBJs that show the whole texture on each face, like the printer)
_FACES = (((1, -1, -1), (1, 1, -1), (1, 1, 1), (1, -1, 1)), ((-1, 1, -1), (-1, -1, -1), (-1, -1, 1), (-1, 1, 1)),
          ((1, 1, -1), (-1, 1, -1), (-1, 1, 1), (1, 1, 1)), ((-1, -1, -1), (1, -1, -1), (1, -1, 1), (-1, -1, 1)),
          ((-1, -1, 1), (1, -1, 1), (1, 1, 1), (-1, 1, 1)), ((-1, 1, -1), (1, 1, -1), (1, -1, -1), (-1, -1, -1)))


def _textured_box(cid: int, folder: Path, name: str, half, position, yaw: float, rng) -> int:
    """A box whose every face shows a whole random texture (an OBJ written to ``folder``)."""
    texture = _texture_file(folder, name, rng)
    lines = [f"mtllib {name}.mtl", "vt 0 0", "vt 1 0", "vt 1 1", "vt 0 1", "usemtl m"]
    for i, face in enumerate(_FACES):
        lines += [f"v {sx * half[0]:.4f} {sy * half[1]:.4f} {sz * half[2]:.4f}" for sx, sy, sz in face]
        lines.append(" ".join(["f"] + [f"{4 * i + j + 1}/{j + 1}" for j in range(4)]))
    (folder / f"{name}.obj").write_text("\n".join(lines) + "\n")
    (folder / f"{name}.mtl").write_text(f"newmtl m\nKa 1 1 1\nKd 1 1 1\nmap_Kd {name}.png\n")
    vis = p.createVisualShape(p.GEOM_MESH, fileName=str(folder / f"{name}.obj"), physicsClientId=cid)
    body = p.createMultiBody(0, -1, vis, basePosition=list(position),
                             baseOrientation=p.getQuaternionFromEuler([0, 0, yaw]), physicsClientId=cid)
    p.changeVisualShape(body, -1, textureUniqueId=p.loadTexture(texture, physicsClientId=cid), physicsClientId=cid)
    return body


def build_scene(world: World, folder: Path, rng) -> Scene:
    """The room, the printer on its cabinet and four distractors (module docstring)."""
    cid = world.client
    # walls: 1 m wide textured panels around the 6 m x 6 m room centred at the origin
    for side in range(4):
        for k in range(6):
            along = -2.5 + k
            pos = [(3.05, along), (-3.05, along), (along, 3.05), (along, -3.05)][side]
            half = (0.05, 0.5, 1.25) if side < 2 else (0.5, 0.05, 1.25)
            _textured_box(cid, folder, f"wall{side}_{k}", half, (pos[0], pos[1], 1.25), 0.0, rng)
    x, y = PRINTER_XY
    _box(cid, (0.22, 0.26, CABINET_HEIGHT / 2), (x, y, CABINET_HEIGHT / 2), PRINTER_YAW, rgba=(0.45, 0.35, 0.28, 1))
    printer_dir = ASSET_DIR / "printer"
    vis = p.createVisualShape(p.GEOM_MESH, fileName=str(printer_dir / "printer.obj"), physicsClientId=cid)
    orn = p.getQuaternionFromEuler([0, 0, PRINTER_YAW])
    body = p.createMultiBody(0, -1, vis, basePosition=[x, y, CABINET_HEIGHT], baseOrientation=orn, physicsClientId=cid)
    tex = p.loadTexture(str(printer_dir / "printer_atlas.png"), physicsClientId=cid)
    p.changeVisualShape(body, -1, textureUniqueId=tex, physicsClientId=cid)
    for i, (pos, yaw) in enumerate([((2.5, 1.3), 0.3), ((0.4, -2.4), 1.2), ((-1.8, 1.9), -0.4), ((-2.2, -1.0), 2.0)]):
        size = rng.uniform(0.25, 0.45, 3)
        _textured_box(cid, folder, f"box{i}", size / 2, (pos[0], pos[1], size[2] / 2 + 0.4), yaw, rng)
        _box(cid, (size[0] / 2, size[1] / 2, 0.2), (pos[0], pos[1], 0.2), yaw, rgba=(0.35, 0.33, 0.3, 1))
    position, quat = p.getBasePositionAndOrientation(body, physicsClientId=cid)
    R = np.array(p.getMatrixFromQuaternion(quat)).reshape(3, 3)
    truth = Pose(np.array(position), R)
    face_centre = truth.apply([0.20, 0.0, 0.175])  # the printer is 0.40 deep, 0.35 high
    return Scene(cid, body, truth, face_centre, R[:, 0])


def printer_views(scene: Scene, n: int, rng) -> list[View]:
    """``n`` cameras looking roughly at the printer's face (module docstring)."""
    views = []
    normal, lateral = scene.face_normal, np.cross([0.0, 0.0, 1.0], scene.face_normal)
    for _ in range(n):
        d = rng.uniform(0.8, 3.0)
        ang = rng.uniform(-45.0, 45.0)
        a = math.radians(ang)
        eye = scene.face_centre + d * (math.cos(a) * normal + math.sin(a) * lateral)
        eye[2] = rng.uniform(1.1, 1.4)
        R = look_at(eye, scene.face_centre)
        off = _pan(math.radians(rng.uniform(-12, 12))) @ _tilt(math.radians(rng.uniform(-5, 5)))
        views.append(View(Pose(eye, R @ off), _light(rng), float(np.linalg.norm(eye - scene.face_centre)), abs(ang)))
    return views


def away_views(scene: Scene, n: int, rng) -> list[View]:
    """``n`` cameras in the room looking away from the printer (> 60° from it)."""
    views = []
    while len(views) < n:
        eye = np.array([rng.uniform(-2.2, 2.2), rng.uniform(-2.2, 2.2), rng.uniform(1.1, 1.4)])
        heading = rng.uniform(-math.pi, math.pi)
        forward = np.array([math.cos(heading), math.sin(heading), -0.15])
        to_printer = scene.face_centre - eye
        cos = forward @ to_printer / (np.linalg.norm(forward) * np.linalg.norm(to_printer))
        if cos > math.cos(math.radians(60)):
            continue
        views.append(View(Pose(eye, look_at(eye, eye + forward)), _light(rng), math.nan, math.nan))
    return views


def _pan(a: float) -> np.ndarray:
    """A camera-frame rotation about its y (down) axis: a pan of ``a``."""
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def _tilt(a: float) -> np.ndarray:
    """A camera-frame rotation about its x (right) axis: a tilt of ``a``."""
    c, s = math.cos(a), math.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def _light(rng) -> np.ndarray:
    az, el = rng.uniform(-math.pi, math.pi), rng.uniform(math.radians(30), math.radians(80))
    return np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])


def _yaw(R: np.ndarray) -> float:
    return math.atan2(R[1, 0], R[0, 0])


def _stats(values, digits: int = 2) -> dict:
    v = np.asarray(values, dtype=float)
    if not len(v):
        return {"p50": None, "p90": None, "max": None}
    return {"p50": round(float(np.percentile(v, 50)), digits), "p90": round(float(np.percentile(v, 90)), digits),
            "max": round(float(v.max()), digits)}


def _ms(samples) -> dict:
    v = np.asarray(samples, dtype=float) * 1e3
    return {"p50": round(float(np.percentile(v, 50)), 1), "p95": round(float(np.percentile(v, 95)), 1),
            "n": int(len(v))}


def tracking_priors(truth: Pose, n: int, rng) -> list[Pose]:
    """``n`` priors for the tracking configuration: the true pose moved by
    :data:`PRIOR_ERROR_M` in a random horizontal direction and turned by ±:data:`PRIOR_YAW_DEG`
    about the vertical, an estimate about ten times worse than the runs' first ones."""
    priors = []
    for _ in range(n):
        a, dyaw = rng.uniform(-math.pi, math.pi), math.radians(rng.choice([-1.0, 1.0]) * PRIOR_YAW_DEG)
        c, s_ = math.cos(dyaw), math.sin(dyaw)
        Rz = np.array([[c, -s_, 0.0], [s_, c, 0.0], [0.0, 0.0, 1.0]])
        priors.append(Pose(truth.position + PRIOR_ERROR_M * np.array([math.cos(a), math.sin(a), 0.0]),
                           Rz @ truth.rotation))
    return priors


def score(recogniser: PlanarRecogniser, images, views: list[View], negatives, scene: Scene,
          priors: Optional[list[Pose]] = None) -> dict:
    """Detection rate, errors and times of one configuration on the rendered views
    (with ``priors``, view i is searched with prior i: tracking)."""
    times, t_err, yaw_err, bands = [], [], [], {f"{a}-{b}": [0, 0] for a, b in DISTANCE_BANDS}
    correct = wrong = 0
    reasons = []
    for i, (img, view) in enumerate(zip(images, views)):
        det = recogniser.detect(img, view.pose, prior=None if priors is None else priors[i])
        times.append(det.seconds)
        band = next(f"{a}-{b}" for a, b in DISTANCE_BANDS if view.distance_m < b or b == DISTANCE_BANDS[-1][1])
        bands[band][1] += 1
        if not det.found:
            reasons.append(det.reason)
            continue
        err = float(np.linalg.norm(det.pose_world.position - scene.printer_pose.position))
        if err > CORRECT_M:
            wrong += 1
            continue
        correct += 1
        bands[band][0] += 1
        t_err.append(err * 100.0)
        dyaw = _yaw(det.pose_world.rotation) - _yaw(scene.printer_pose.rotation)
        yaw_err.append(abs(math.degrees(math.atan2(math.sin(dyaw), math.cos(dyaw)))))
    neg_times, false_pos = [], 0
    for i, (img, view) in enumerate(negatives):
        det = recogniser.detect(img, view.pose, prior=None if priors is None else priors[len(views) + i])
        neg_times.append(det.seconds)
        false_pos += det.found
    return {"detect_ms": _ms(times), "detection_rate": round(correct / max(1, len(views)), 3),
            "correct": correct, "wrong": wrong, "views": len(views),
            "rate_by_distance_m": {k: (round(c / n, 2) if n else None) for k, (c, n) in bands.items()},
            "translation_cm": _stats(t_err), "yaw_deg": _stats(yaw_err),
            "false_positives": f"{false_pos}/{len(negatives)}", "negative_detect_ms": _ms(neg_times) if neg_times else None,
            "miss_reasons": reasons[:6]}


def sift_reference(rgb: np.ndarray, repeats: int = 5) -> dict:
    """The machine's speed in this run: OpenCV SIFT (detect and describe) on a 640 x 480
    view, on it halved (the coarse search) and on a 384 x 288 crop (a close look), the
    median of ``repeats`` [ms]."""
    import cv2

    gray = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY)
    sift = cv2.SIFT_create()
    out = {}
    for name, img in (("640x480", gray), ("320x240", cv2.resize(gray, (320, 240), interpolation=cv2.INTER_AREA)),
                      ("384x288", np.ascontiguousarray(gray[96:384, 128:512]))):
        times = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            sift.detectAndCompute(img, None)
            times.append(time.perf_counter() - t0)
        out[name] = round(float(np.median(times)) * 1e3, 1)
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true", help="print one JSON document")
    ap.add_argument("--views", type=int, default=20, help="printer views (default 20)")
    ap.add_argument("--negatives", type=int, default=10, help="printer-free views (default 10)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--images", metavar="DIR", help="also write the rendered views there (PNG)")
    args = ap.parse_args(argv)
    import tempfile

    import cv2

    t_start = time.perf_counter()
    rng = np.random.default_rng(args.seed)
    report = {"benchmark": "recognition", "views": args.views, "negatives": args.negatives, "seed": args.seed,
              "load_average_1min_at_start": round(os.getloadavg()[0], 2), "cpus": os.cpu_count(),
              "opencv": cv2.__version__, "opencv_threads": cv2.getNumThreads()}
    kb = KnowledgeBase.load(reason=False)
    t0 = time.perf_counter()
    model = PlanarModel.from_kb(kb, "printer")
    n_feat = len(model.features.texture_px)
    report["model"] = {"features": n_feat, "learn_s": round(time.perf_counter() - t0, 2)}
    t0 = time.perf_counter()
    pyramid = PlanarModel.from_kb(kb, "printer", training=TrainingViews.pyramid())
    report["pyramid_model"] = {"features": len(pyramid.features.texture_px), "learn_s": round(time.perf_counter() - t0, 2)}
    configs = {"coarse_to_fine": (model, {}), "free_pose": (model, {"upright_refine": False}),
               "single_pass": (model, {"close_looks": False}),
               "pyramid_single_pass": (pyramid, {"close_looks": False})}
    with tempfile.TemporaryDirectory() as tmp, World(gui=False) as world:
        scene = build_scene(world, Path(tmp), rng)
        views = printer_views(scene, args.views, rng)
        negatives = away_views(scene, args.negatives, rng)
        # their own generator: the other configurations' views do not depend on them
        priors = tracking_priors(scene.printer_pose, len(views) + len(negatives), np.random.default_rng(args.seed + 1))
        report["resolutions"] = {}
        for W, H in RESOLUTIONS:
            print(f"[bench] {W}x{H} ...", file=sys.stderr, flush=True)
            K = CameraIntrinsics.from_vertical_fov(W, H, VFOV)
            render_times, images, neg_images = [], [], []
            for view in views + negatives:
                t0 = time.perf_counter()
                img = render(scene.client, view.pose.position, view.pose.rotation, K, light_direction=view.light)
                render_times.append(time.perf_counter() - t0)
                (images if len(images) < len(views) else neg_images).append(img)
                if args.images:
                    kind = "view" if len(neg_images) == 0 else "away"
                    index = len(images) - 1 if kind == "view" else len(neg_images) - 1
                    Path(args.images).mkdir(parents=True, exist_ok=True)
                    cv2.imwrite(str(Path(args.images) / f"{W}x{H}_{kind}{index:02d}.png"), img[:, :, ::-1])
            entry = {"render_ms": _ms(render_times), "fx_px": round(K.fx, 1), "configs": {}}
            if (W, H) == RESOLUTIONS[0]:
                report["sift_reference_ms"] = sift_reference(images[0])
            for name, (m, kwargs) in configs.items():
                rec = PlanarRecogniser(m, K, **kwargs)
                entry["configs"][name] = score(rec, images, views, list(zip(neg_images, negatives)), scene)
            entry["configs"]["tracking"] = score(PlanarRecogniser(model, K), images, views,
                                                 list(zip(neg_images, negatives)), scene, priors)
            report["resolutions"][f"{W}x{H}"] = entry
    p50 = report["resolutions"]["640x480"]["configs"]["coarse_to_fine"]["detect_ms"]["p50"]
    sift = report["sift_reference_ms"]["640x480"]
    # the machine's speed in this run: the p50 over one SIFT pass on a whole 640 x 480 image
    tracked = report["resolutions"]["640x480"]["configs"]["tracking"]["detect_ms"]["p50"]
    report["targets"] = {
        "recognition_640x480_p50_ms": {"target": f"<= {TARGET_640_P50_MS:g}", "measured": p50,
                                       "met": p50 <= TARGET_640_P50_MS,
                                       "measured_over_sift_640x480": round(p50 / sift, 2)},
        "tracking_640x480_p50_ms": {"target": f"<= {TARGET_640_P50_MS:g}", "measured": tracked,
                                    "met": tracked <= TARGET_640_P50_MS,
                                    "measured_over_sift_640x480": round(tracked / sift, 2)}}
    return finish(report, t_start, as_json=args.json)


if __name__ == "__main__":
    sys.exit(main())
