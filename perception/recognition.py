"""Model-based recognition of a textured planar face on a box-shaped object (SIFT, OpenCV).

The model is an image of one face (the printer's front texture, ``rh:frontTextureAsset``)
with its metric size and where it lies on the object.  A query image is searched for it
and, when found, the object's root pose is estimated in the camera frame (and in the world
when the camera's world pose is given).

Face coordinates
----------------
A texture of W_px x H_px pixels covers a face ``width`` x ``height`` [m].  Texture pixel
(u, v) (OpenCV's convention: (0, 0) is the centre of the top-left pixel, u right, v down)
is the metric face point::

    s = (u + 1/2) width / W_px ,    t = (v + 1/2) height / H_px ,    X_f = (s, t, 0)

in the *face frame*: origin at the texture's top-left corner, x along u, y along v, z = x × y
(into the object when the texture is seen from outside, the right way round).  The model's
``face_to_object`` pose maps face to object root coordinates, X_o = R_fo X_f + p_fo.  For a
box's front (+x) face with the root at the centre of the bottom face, x out of the front,
z up (:func:`box_front_face`), u runs along +y (the viewer's right when facing the front)
and v down along -z::

    p_fo = (depth / 2, -width / 2, height),   R_fo = [e_y, -e_z, -e_x]  (columns)

Model features (:class:`TrainingViews`)
---------------------------------------
The face is 40–400 px wide in a 640 x 480 image (0.6–4 m with a 60° vertical field of
view), seen up to ~50° off its normal, and PyBullet's TinyRenderer samples textures
nearest-neighbour without mipmaps, so a distant face is an aliased decimation of the
texture, not a smooth downscale.  The model's SIFT features are therefore learnt from
*synthesised views* of the texture: it is warped by the homography of a virtual camera at
each of :attr:`TrainingViews.scales` (face width / texture width) and each off-axis view
(yaw about the face's vertical, pitch about its horizontal), resampled nearest-neighbour
(the renderer) and bilinearly (a camera that filters), and every keypoint found is mapped
back to texture pixels through the inverse homography (~8k features, ~1.3 s once per
model).  The feasibility study's merged pyramid (the texture area-downscaled to 1, 1/2,
1/4, 1/8, :meth:`TrainingViews.pyramid`) is kept for comparison: on the shipped texture it
finds the printer in 8 of 40 benchmark views (0.8–3 m, up to 45°) in one pass, the
synthesised views in 12 of 40, and with the close looks below in 37 of 40.

Pipeline of one search (:meth:`PlanarRecogniser._search`)
---------------------------------------------------------
1. SIFT keypoints and descriptors on the grayscale image.
2. The :data:`_KNN` nearest model descriptors of each image descriptor (FLANN k-d trees,
   L2) and Lowe's ratio test d1 < ``ratio`` d2, with d2 the nearest descriptor of a
   *different* texture point: the views hold each texture point many times, with nearly
   equal descriptors, and a plain k = 2 test rejects exactly the points learnt best
   (:meth:`PlanarRecogniser._match`).
3. A RANSAC homography H (model px -> image px; OpenCV's USAC, ``ransac_px`` threshold).
4. Gates on the homography: at least ``min_inliers`` inliers (25 removed every false
   positive the feasibility study saw on printer-free images); the face's projected quad
   convex and in the model's orientation (a mirrored quad is a face seen from behind, i.e.
   a wrong fit), all corners in front of the camera's horizon (homogeneous w > 0); area >
   ``min_area_px``; inliers spanning ≥ ``min_spread`` of the texture in u and in v (a fit on
   one small patch extrapolates the whole face badly).
5. Pose: IPPE (``cv2.SOLVEPNP_IPPE``) on all inliers mapped to metric face points X_f, both
   of its solutions refined by Levenberg–Marquardt (``cv2.solvePnPRefineLM``) on all
   inliers: (R_cf, t_cf) with X_c = R_cf X_f + t_cf.  The object's root pose in the camera
   frame is then::

       R_co = R_cf R_fo^T ,   t_co = t_cf - R_co p_fo

   (Inlier PnP is 1.5–2x more accurate than PnP on the homography's 4 corners.)
6. Plausibility gates per IPPE solution (better reprojection first; the first that passes
   all is returned): the face's corners in front of the camera (z_c > 0); the face facing
   the camera (its outward normal -R_cf e_z points back at the camera: (R_cf e_z) · c > 0
   for the face centre c); the distance |c| in ``distance_range``; the RMS reprojection
   error over the inliers ≤ ``max_reprojection_px``; and, when the camera's world pose
   (p_wc, R_wc) is given, the object standing upright.  Its world pose is
   p_wo = R_wc t_co + p_wc, R_wo = R_wc R_co, and its tilt the angle between R_wo e_z and
   world ``up``.  A tilt ≤ ``max_tilt_deg`` passes.  A larger one fails (IPPE's planar flip,
   a wrong fit) unless ``upright_refine`` is on and the *upright fit* explains the inliers
   about as well: its RMS ≤ min(``max_reprojection_px``, 1.5 x the free fit's + 0.5 px).
   The upright fit (:meth:`PlanarRecogniser._upright_fit`) is the pose with R_wo =
   R_z(psi) (z along ``up``), fitted over (psi, p_wo) by Levenberg–Marquardt to the same
   inliers; with ``upright_refine`` (default) it is the pose returned.  The reason: a face
   a few tens of pixels wide pins its tilt down poorly (10–30° errors at 3 m in 6-DOF),
   and the free fit's tilt error leaks into its yaw and position; the upright fit about
   halves the position error (benchmark, 40 views: p50 / p90 0.35 / 1.7 cm instead of
   0.67 / 2.9 cm).  It assumes the object really stands upright (the printer on its
   cabinet).

Coarse to fine (:meth:`PlanarRecogniser.detect`)
------------------------------------------------
A face 60–120 px wide gives too few features for 25 inliers, yet often enough to say where
it is.  A *close look* cuts out a proposal's bounding box (plus ``zoom_margin`` of its size
on every side), upscales it bilinearly by z = clip(``zoom_target_px`` / box width, 1,
``zoom_max``) and searches it with every gate, as the image of a virtual camera with the
same pose::

    fx' = z fx,  fy' = z fy,  cx' = z (cx - x0 + 1/2) - 1/2,  cy' = z (cy - y0 + 1/2) - 1/2

for the crop's first column x0 and row y0 (so the pose needs no correction).  Its RANSAC
threshold is ``ransac_px`` sqrt(z) zoomed pixels (the upscaled image is smooth: its
keypoints are located to a fraction of a *query* pixel, not of a zoomed one; sqrt(z)
found the most in the benchmark); area and reprojection gates are in query pixels.
Proposals come from a search that failed: its homography's quad when that had
``zoom_min_inliers`` inliers and a sane shape, else a Hough vote of its matches on the
face's centre and scale (:meth:`PlanarRecogniser._vote`, over the matches passing the
looser ``vote_ratio``), needing ``zoom_min_votes`` agreeing matches.  The order:

1. the query downscaled by ``coarse_scale`` (320 x 240 for 640 x 480; skipped below 320
   px wide) is searched; its detection or proposal gets a close look;
2. failing that, the whole query is searched; accepted, or its proposal gets a close look.

Tracking: given a ``prior`` (where the object was estimated to be, in the world) and the
camera's pose, :meth:`PlanarRecogniser.detect` first looks closely at the face's quad
projected under the prior (:meth:`PlanarRecogniser.prior_quad`), the crop sized as for a
proposal; only when that fails does it search as above.  A robot that walks or drives to
an object it has found re-detects it at the cost of that one crop (~1/3 of a whole-query
SIFT pass) instead of a coarse and a whole search.

Only a full-resolution search or a close look is accepted (poses from a 320 px image are
2–5x less accurate, feasibility study).  Cost, 640 x 480, 2-core machine: SIFT is the bulk
(the whole query ~60 ms idle, the coarse image a quarter of that, a close look's crop of
~384 x 288 a third); matching 3–10 ms per search, USAC ~1 ms, the upright fit ~2 ms.  A
printer within ~2 m is typically found by the coarse search and one close look; a farther
one, or none, costs the coarse search, the whole query and possibly a close look.  In the
benchmark (``benchmarks/recognition.py``, 20 views 0.8–3 m, quiet machine) the median
:meth:`detect` costs 1.01 times one SIFT pass over the whole image (38 ms while SIFT took
38 ms), a printer-free view 1.6 times; given a prior (tracking), 0.70 times.

A rejected query gives a :class:`Detection` with ``found=False`` and a ``reason`` naming
the gate of the whole-query search (``"12 inliers < 25"``, ``"not upright: 37.0° tilt >
10°"``), followed by the close looks' (``"; close look x3.1: 19 inliers < 25"``); it never
raises for an image that simply does not show the object.  Errors are raised for a bad
model (:class:`RecognitionModelError`) or a bad query (:class:`RecognitionInputError`).
"""
from __future__ import annotations

import itertools
import math
import time
from dataclasses import dataclass, field, replace
from functools import cached_property
from pathlib import Path
from typing import NamedTuple, Optional, Sequence, Union

import cv2
import numpy as np

from .camera import CameraIntrinsics, Pose

__all__ = [
    "RecognitionModelError", "RecognitionConfigError", "RecognitionInputError", "TrainingViews", "ModelFeatures",
    "PlanarModel", "PlanarRecogniser", "Detection", "box_front_face", "learn_features",
]

#: neighbours per query descriptor: the best, its copies from other views, a rival
_KNN = 6
#: FLANN randomised k-d trees and leaves checked per query: finds the true nearest
#: neighbour of the (distinctive) correct matches; the rest are rejected anyway
_FLANN_TREES, _FLANN_CHECKS = 4, 32
#: a close look's RANSAC threshold is ransac_px * zoom ** this [zoomed px] (module docstring)
_ZOOM_RANSAC_EXP = 0.5
#: synthetic views' margin around the warped face [px] (its background is the texture's median)
_MARGIN_PX = 8


def _seed_opencv_rng() -> None:
    """Reset OpenCV's random number generator (``cv::theRNG``, which FLANN draws its k-d
    trees' splits from) to the state a fresh process starts with (``RNG(0)`` is the default
    ``0xffffffff``): a fresh run builds the trees it always built."""
    cv2.setRNGSeed(0)


class RecognitionModelError(ValueError):
    """A recognition model cannot be built: a knowledge-base fact or the texture file is
    missing or inconsistent, or the arguments are not a planar model."""


class RecognitionConfigError(ValueError):
    """A :class:`PlanarRecogniser` parameter out of range (the message lists them all)."""


class RecognitionInputError(ValueError):
    """A query image the recogniser cannot take: not uint8 RGB (H, W, 3) or grayscale
    (H, W), or not the size of the recogniser's intrinsics."""


def box_front_face(width: float, depth: float, height: float) -> Pose:
    """Face-to-object pose of the front (+x) face of a ``depth`` (x) x ``width`` (y) x
    ``height`` (z) box whose root is at the centre of its bottom face: the texture's
    top-left corner at (depth/2, -width/2, height), u along +y, v along -z (module
    docstring)."""
    R = np.column_stack([(0.0, 1.0, 0.0), (0.0, 0.0, -1.0), (-1.0, 0.0, 0.0)])
    return Pose(np.array([depth / 2.0, -width / 2.0, height]), R)


_INTERPOLATIONS = {"nearest": cv2.INTER_NEAREST, "linear": cv2.INTER_LINEAR, "area": cv2.INTER_AREA}


@dataclass(frozen=True)
class TrainingViews:
    """The synthesised views the model's features are learnt from (module docstring).

    ``scales``: face width / texture width of the frontal views (default 1/2 down to 1/23
    in steps of sqrt 2: 512 to 45 px for the 1024 px printer texture); ``views_deg``:
    (yaw, pitch) [deg] of the virtual camera about the face's vertical and horizontal axes
    (positive pitch: the camera above the face, looking down); ``interpolations``: how the
    texture is resampled, ``"nearest"`` (TinyRenderer), ``"linear"``, or ``"area"``
    (``cv2.resize``, frontal views only: the plain image pyramid).
    """

    scales: tuple[float, ...] = tuple(2.0 ** (-k / 2.0) for k in range(2, 10))
    views_deg: tuple[tuple[float, float], ...] = ((0.0, 0.0), (35.0, 0.0), (-35.0, 0.0), (0.0, 20.0))
    interpolations: tuple[str, ...] = ("nearest", "linear")

    def __post_init__(self) -> None:
        if not self.scales or any(not 0.0 < s <= 1.0 for s in self.scales):
            raise RecognitionModelError(f"training scales must be in (0, 1], got {self.scales}")
        for name in self.interpolations:
            if name not in _INTERPOLATIONS:
                raise RecognitionModelError(f"unknown interpolation {name!r}; known: {', '.join(_INTERPOLATIONS)}")
        if "area" in self.interpolations and any(v != (0.0, 0.0) for v in self.views_deg):
            raise RecognitionModelError("'area' resampling is for frontal views (0, 0) only")
        if any(abs(y) >= 80.0 or abs(p) >= 80.0 for y, p in self.views_deg):
            raise RecognitionModelError(f"training views must be within 80° of the face normal, got {self.views_deg}")

    @classmethod
    def pyramid(cls, scales: Sequence[float] = (1.0, 0.5, 0.25, 0.125)) -> "TrainingViews":
        """The texture downscaled (INTER_AREA) at ``scales``, frontal only: the image
        pyramid of the feasibility study, kept for comparison."""
        return cls(tuple(float(s) for s in scales), ((0.0, 0.0),), ("area",))


class ModelFeatures(NamedTuple):
    """A model's SIFT features over its training views, merged.

    ``texture_px`` (N, 2) full-resolution texture pixels, ``face_points`` (N, 3) metric face
    coordinates (s, t, 0), ``descriptors`` (N, 128) float32, ``scales`` (N,) the training
    scale each was found at, ``sizes`` (N,) the keypoint's diameter in texture pixels
    (its diameter in the view / the view's scale)."""

    texture_px: np.ndarray
    face_points: np.ndarray
    descriptors: np.ndarray
    scales: np.ndarray
    sizes: np.ndarray


def _sift() -> "cv2.SIFT":
    if not hasattr(cv2, "SIFT_create"):  # pragma: no cover - OpenCV < 4.4 without contrib
        raise RecognitionModelError(f"this OpenCV ({cv2.__version__}) has no SIFT (cv2.SIFT_create)")
    return cv2.SIFT_create()


def _view_homography(size: tuple[int, int], scale: float, yaw_deg: float, pitch_deg: float) -> tuple[np.ndarray, tuple[int, int]]:
    """Homography texture px -> view px of a virtual camera (focal f) looking at the face's
    centre from distance f / scale, rotated by yaw then pitch; and the view's size.

    The face point X = (u - W/2, v - H/2, 0) (texture pixels as length) is seen at
    X_c = R X + (0, 0, f / scale) with R = R_y(yaw) R_x(pitch), so
    H = diag(f, f, 1) [r1, r2, t - r1 W/2 - r2 H/2], then shifted so that the warped face
    lies ``_MARGIN_PX`` inside the view.  Pixel centres map to pixel centres (OpenCV's
    ``warpPerspective`` convention), so a view keypoint's texture pixel is H^-1 (x, y, 1).
    """
    W, H = size
    f = 1000.0
    a, b = math.radians(yaw_deg), math.radians(pitch_deg)
    Ry = np.array([[math.cos(a), 0.0, math.sin(a)], [0.0, 1.0, 0.0], [-math.sin(a), 0.0, math.cos(a)]])
    Rx = np.array([[1.0, 0.0, 0.0], [0.0, math.cos(b), -math.sin(b)], [0.0, math.sin(b), math.cos(b)]])
    R = Ry @ Rx
    t = np.array([0.0, 0.0, f / scale])
    Hm = np.diag([f, f, 1.0]) @ np.column_stack([R[:, 0], R[:, 1], t - R[:, 0] * W / 2.0 - R[:, 1] * H / 2.0])
    corners = np.array([[-0.5, -0.5, 1.0], [W - 0.5, -0.5, 1.0], [W - 0.5, H - 0.5, 1.0], [-0.5, H - 0.5, 1.0]])
    c = corners @ Hm.T
    c = c[:, :2] / c[:, 2:3]
    lo = c.min(axis=0)
    shift = np.array([[1.0, 0.0, _MARGIN_PX - lo[0]], [0.0, 1.0, _MARGIN_PX - lo[1]], [0.0, 0.0, 1.0]])
    out = np.ceil(c.max(axis=0) - lo + 2 * _MARGIN_PX).astype(int)
    return shift @ Hm, (int(out[0]), int(out[1]))


def learn_features(texture: np.ndarray, training: TrainingViews) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """SIFT over the synthesised views of ``texture`` (:class:`TrainingViews`): texture
    pixels (N, 2), descriptors (N, 128), scales (N,), sizes (N,) in texture pixels.
    Keypoints whose centre maps outside the texture (the face's outline against the
    synthetic background) are dropped: their descriptors depend on the background."""
    sift = _sift()
    Ht, Wt = texture.shape
    background = int(np.median(texture))
    pts, descs, scales, sizes = [], [], [], []
    for scale, (yaw, pitch), interp in itertools.product(training.scales, training.views_deg,
                                                         training.interpolations):
        if interp == "area":
            img = texture if scale == 1.0 else cv2.resize(texture, (max(1, round(Wt * scale)), max(1, round(Ht * scale))),
                                                          interpolation=cv2.INTER_AREA)
            sx, sy = img.shape[1] / Wt, img.shape[0] / Ht
            Hinv = np.array([[1.0 / sx, 0.0, 0.5 / sx - 0.5], [0.0, 1.0 / sy, 0.5 / sy - 0.5], [0.0, 0.0, 1.0]])
        else:
            Hm, out = _view_homography((Wt, Ht), scale, yaw, pitch)
            img = cv2.warpPerspective(texture, Hm, out, flags=_INTERPOLATIONS[interp],
                                      borderMode=cv2.BORDER_CONSTANT, borderValue=background)
            Hinv = np.linalg.inv(Hm)
        kps, desc = sift.detectAndCompute(img, None)
        if desc is None or not kps:
            continue
        xy = np.column_stack([np.array([k.pt for k in kps], dtype=float), np.ones(len(kps))]) @ Hinv.T
        uv = xy[:, :2] / xy[:, 2:3]
        inside = (uv[:, 0] >= 0) & (uv[:, 0] <= Wt - 1) & (uv[:, 1] >= 0) & (uv[:, 1] <= Ht - 1)
        pts.append(uv[inside])
        descs.append(desc[inside].astype(np.float32))
        scales.append(np.full(int(inside.sum()), scale))
        sizes.append(np.array([k.size for k in kps], dtype=float)[inside] / scale)
    if not pts:
        return np.zeros((0, 2)), np.zeros((0, 128), np.float32), np.zeros(0), np.zeros(0)
    return np.vstack(pts), np.vstack(descs), np.concatenate(scales), np.concatenate(sizes)


@dataclass(frozen=True, eq=False)
class PlanarModel:
    """A textured planar face of an object.

    ``texture``: grayscale uint8 (H_px, W_px); ``width`` [m] along the texture's u,
    ``height`` [m] along v; ``face_to_object``: the face frame's pose in the object's root
    frame (module docstring: texture pixel (u, v) lies at R_fo X_f(u, v) + p_fo);
    ``training``: the views its features are learnt from.  The SIFT features are computed
    on first use of :attr:`features` (about 1 s for the printer) and kept.
    """

    name: str
    texture: np.ndarray
    width: float
    height: float
    face_to_object: Pose
    source: Optional[Path] = field(default=None, compare=False)
    training: TrainingViews = TrainingViews()

    def __post_init__(self) -> None:
        tex = np.asarray(self.texture)
        if tex.ndim != 2 or tex.dtype != np.uint8 or min(tex.shape) < 16:
            raise RecognitionModelError(
                f"model {self.name!r}: the texture must be a grayscale uint8 image of at least 16 x 16 px, "
                f"got dtype {tex.dtype} shape {tex.shape}")
        if not (self.width > 0 and self.height > 0):
            raise RecognitionModelError(f"model {self.name!r}: face size must be positive, got "
                                        f"{self.width} x {self.height} m")
        try:
            pose = Pose.of(*self.face_to_object)
        except Exception as exc:
            raise RecognitionModelError(f"model {self.name!r}: face_to_object is not a pose: {exc}") from None
        if not isinstance(self.training, TrainingViews):
            raise RecognitionModelError(f"model {self.name!r}: training must be TrainingViews")
        tex = np.ascontiguousarray(tex).copy()
        tex.setflags(write=False)  # the cached features describe this exact image
        object.__setattr__(self, "texture", tex)
        object.__setattr__(self, "face_to_object", pose)
        object.__setattr__(self, "width", float(self.width))
        object.__setattr__(self, "height", float(self.height))

    # ------------------------------------------------------------------ constructors
    @classmethod
    def box_front(cls, name: str, texture: np.ndarray, *, width: float, depth: float, height: float,
                  source: Optional[Path] = None, training: TrainingViews = TrainingViews()) -> "PlanarModel":
        """The front (+x) face of a box (:func:`box_front_face`) showing ``texture``;
        RGB textures are converted to grayscale."""
        tex = np.asarray(texture)
        if tex.ndim == 3 and tex.shape[2] in (3, 4) and tex.dtype == np.uint8:
            tex = cv2.cvtColor(tex, cv2.COLOR_RGB2GRAY if tex.shape[2] == 3 else cv2.COLOR_RGBA2GRAY)
        return cls(name, tex, width, height, box_front_face(width, depth, height), source, training)

    @classmethod
    def from_kb(cls, kb, obj: str = "printer", *, asset_dir: Optional[Path] = None,
                training: TrainingViews = TrainingViews()) -> "PlanarModel":
        """The front face of ``obj`` from the knowledge base: ``rh:frontTextureAsset`` (a
        path relative to ``asset_dir``; by default looked up in the shipped assets, then in
        the user layer ``kb`` was loaded from: :func:`ontology.assets.resolve_asset`),
        ``rh:width`` (y), ``rh:depth`` (x), ``rh:height`` (z), checked against
        ``rh:textureWidthPx`` / ``rh:textureHeightPx`` when present.

        ``kb`` is a :class:`ontology.kb.KnowledgeBase` (its asserted graph suffices) or an
        rdflib graph.  Raises :class:`RecognitionModelError` naming the missing fact or file.
        """
        from ontology.kb import RH

        graph = getattr(kb, "graph", kb)
        name = obj[3:] if obj.startswith("rh:") else obj
        iri = RH[name]
        if (iri, None, None) not in graph:
            raise RecognitionModelError(f"the knowledge base knows no object rh:{name}")

        def fact(prop: str):
            v = graph.value(iri, RH[prop])
            if v is None:
                raise RecognitionModelError(f"rh:{name} has no rh:{prop} (needed for its recognition model)")
            return v.toPython() if hasattr(v, "toPython") else v

        def metres(prop: str) -> float:
            raw = fact(prop)  # (its RecognitionModelError is a ValueError: not caught below)
            try:
                value = float(raw)
            except (TypeError, ValueError):
                raise RecognitionModelError(f"rh:{name} rh:{prop} is not a number") from None
            if not value > 0:
                raise RecognitionModelError(f"rh:{name} rh:{prop} must be positive, got {value}")
            return value

        relative = str(fact("frontTextureAsset"))
        width, depth, height = metres("width"), metres("depth"), metres("height")
        if asset_dir is None:  # the shipped assets, then the user layer's (kb add)
            from ontology.assets import asset_roots, resolve_asset

            path = resolve_asset(relative, kb)
            if path is None:
                raise RecognitionModelError(
                    f"rh:{name} rh:frontTextureAsset {relative!r} is not a file in "
                    f"{', '.join(str(r) for r in asset_roots(kb))} "
                    "(python -m ontology.assets regenerates the shipped assets)")
        else:
            path = Path(asset_dir) / relative
            if not path.is_file():
                raise RecognitionModelError(f"rh:{name} rh:frontTextureAsset {relative!r} is not a file in {asset_dir} "
                                            "(python -m ontology.assets regenerates the shipped assets)")
        texture = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
        if texture is None:
            raise RecognitionModelError(f"rh:{name}: cannot read the texture image {path}")
        for prop, size in (("textureWidthPx", texture.shape[1]), ("textureHeightPx", texture.shape[0])):
            declared = graph.value(iri, RH[prop])
            if declared is not None and int(declared.toPython()) != size:
                raise RecognitionModelError(f"rh:{name} rh:{prop} is {int(declared.toPython())} but {path.name} "
                                            f"is {texture.shape[1]} x {texture.shape[0]} px")
        return cls.box_front(name, texture, width=width, depth=depth, height=height, source=path,
                             training=training)

    # ------------------------------------------------------------------ geometry
    @property
    def texture_size(self) -> tuple[int, int]:
        """(W_px, H_px)."""
        return int(self.texture.shape[1]), int(self.texture.shape[0])

    def face_point(self, uv) -> np.ndarray:
        """Metric face coordinates (N, 3) (s, t, 0) of texture pixels (N, 2) or (2,)."""
        uv = np.atleast_2d(np.asarray(uv, dtype=float))
        W, H = self.texture_size
        return np.column_stack([(uv[:, 0] + 0.5) * self.width / W, (uv[:, 1] + 0.5) * self.height / H,
                                np.zeros(len(uv))])

    def object_point(self, uv) -> np.ndarray:
        """Object root-frame coordinates (N, 3) of texture pixels (N, 2) or (2,): where a
        point drawn on the texture (a button) is in the object's frame."""
        return self.face_to_object.apply(self.face_point(uv))

    @property
    def face_corners(self) -> np.ndarray:
        """The face's corners (4, 3) in face coordinates: top-left, top-right,
        bottom-right, bottom-left of the texture."""
        w, h = self.width, self.height
        return np.array([[0.0, 0.0, 0.0], [w, 0.0, 0.0], [w, h, 0.0], [0.0, h, 0.0]])

    @property
    def texture_corners(self) -> np.ndarray:
        """The same corners (4, 2) in texture pixels (pixel edges, hence the -1/2)."""
        W, H = self.texture_size
        return np.array([[-0.5, -0.5], [W - 0.5, -0.5], [W - 0.5, H - 0.5], [-0.5, H - 0.5]])

    # ------------------------------------------------------------------ features
    @cached_property
    def features(self) -> ModelFeatures:
        """The SIFT features of :attr:`training`'s views (:func:`learn_features`)."""
        texture_px, desc, scales, sizes = learn_features(self.texture, self.training)
        if len(texture_px) < 8:
            raise RecognitionModelError(f"model {self.name!r}: its texture has too few SIFT features "
                                        f"({len(texture_px)}) to be recognised")
        return ModelFeatures(texture_px, self.face_point(texture_px), desc, scales, sizes)


@dataclass(frozen=True, eq=False)
class Detection:
    """The outcome of one :meth:`PlanarRecogniser.detect`.

    ``found``: accepted by every gate; ``reason``: why not (empty when found);
    ``matches``: ratio-test matches; ``inliers``: RANSAC homography inliers;
    ``pose_camera``: the object's root pose in the camera frame (OpenCV axes), ``pose_world``
    the same in the world (only with a camera pose; with ``upright_refine`` both are the
    upright fit's); ``reprojection_px``: RMS reprojection error of the inliers under that
    pose [query px]; ``corners_px`` (4, 2): the face's
    corners in the query image (top-left, top-right, bottom-right, bottom-left of the
    texture; from the pose when there is one, else from the homography), for drawing;
    ``distance_m``: distance from the camera to the face's centre; ``tilt_deg``: angle of
    the free (6-DOF) fit's z axis from world up, a measure of the fit's quality; ``zoom``:
    the upscaling of the search that decided (1 for the whole query); ``stage``: that
    search, ``"prior look"``, ``"close look"`` or ``"whole image"`` (empty when none was
    accepted); ``seconds``: time spent in :meth:`~PlanarRecogniser.detect`.
    Quantities a rejected query did not reach are None / NaN.  For a rejection by a
    plausibility gate the rejected pose is kept (``pose_camera``, ``pose_world``) for
    diagnosis; ``found`` says whether to use it.
    """

    found: bool
    reason: str
    matches: int = 0
    inliers: int = 0
    pose_camera: Optional[Pose] = None
    pose_world: Optional[Pose] = None
    reprojection_px: float = math.nan
    corners_px: Optional[np.ndarray] = None
    distance_m: float = math.nan
    tilt_deg: float = math.nan
    zoom: float = 1.0
    stage: str = ""
    seconds: float = 0.0


class _Candidate(NamedTuple):
    """One refined IPPE solution and what the plausibility gates made of it."""

    reason: str            # empty: passed
    pose_camera: Pose
    pose_world: Optional[Pose]
    rms_px: float          # query pixels
    distance_m: float
    tilt_deg: float
    corners_px: np.ndarray  # query pixels


class _View(NamedTuple):
    """The image one search runs on: the query, or a crop of it upscaled by ``zoom``, as the
    image of a virtual camera K (module docstring, "Coarse to fine").  View pixel x maps to query
    pixel (x + 1/2) / zoom - 1/2 + origin."""

    gray: np.ndarray
    K: np.ndarray
    zoom: float
    origin: np.ndarray  # (x0, y0): the crop's first column and row in the query

    def to_query(self, px: np.ndarray) -> np.ndarray:
        return (np.asarray(px, dtype=float) + 0.5) / self.zoom - 0.5 + self.origin


class _Search(NamedTuple):
    """A search's detection and, when it failed, the quad [query px] of a weaker fit worth
    zooming into (or None)."""

    detection: Detection
    proposal: Optional[np.ndarray]


class PlanarRecogniser:
    """Finds a :class:`PlanarModel` in images of a camera with ``intrinsics``.

    Gates (module docstring): ``min_inliers`` RANSAC inliers, ``ratio`` for Lowe's test,
    ``ransac_px`` homography threshold, ``min_spread`` fraction of the texture the inliers
    must span in u and v, ``min_area_px`` projected face area, ``distance_range`` [m] of
    the face centre, ``max_reprojection_px`` RMS, ``max_tilt_deg`` from ``up`` (only with
    a camera pose); ``upright_refine``: return the upright fit when the camera pose is
    given (and let it excuse a noisy tilt).  Close looks (module docstring, "Coarse to
    fine"): ``close_looks`` (False: one search of the whole query), ``coarse_scale`` (None:
    no coarse search), ``zoom_max`` (1: crops only), ``zoom_target_px`` the face width
    aimed at, ``zoom_min_inliers`` for a homography to be looked at, ``zoom_min_votes``
    for the matches' vote (:meth:`_vote`, on the matches passing the looser
    ``vote_ratio``) when no homography qualifies, ``zoom_margin`` of the proposal's box
    added on each side.  :class:`RecognitionConfigError` for parameters out of range.
    """

    def __init__(self, model: PlanarModel, intrinsics: CameraIntrinsics, *, min_inliers: int = 25,
                 ratio: float = 0.75, ransac_px: float = 3.0, min_spread: float = 0.2,
                 max_tilt_deg: float = 10.0, min_area_px: float = 150.0,
                 distance_range: tuple[float, float] = (0.2, 8.0), max_reprojection_px: float = 3.0,
                 up: Sequence[float] = (0.0, 0.0, 1.0), zoom_max: float = 4.0, zoom_target_px: float = 256.0,
                 zoom_min_inliers: int = 8, zoom_min_votes: int = 5, zoom_margin: float = 0.25,
                 vote_ratio: float = 0.85, coarse_scale: Optional[float] = 0.5, close_looks: bool = True,
                 upright_refine: bool = True) -> None:
        problems = []
        if min_inliers < 4 or zoom_min_inliers < 4:
            problems.append(f"min_inliers and zoom_min_inliers must be >= 4 (a homography), "
                            f"got {min_inliers}, {zoom_min_inliers}")
        if zoom_min_votes < 2:
            problems.append(f"zoom_min_votes must be >= 2, got {zoom_min_votes}")
        if not (0.0 < ratio <= 1.0 and 0.0 < vote_ratio <= 1.0):
            problems.append(f"ratio and vote_ratio must be in (0, 1], got {ratio}, {vote_ratio}")
        if not 0.0 < distance_range[0] < distance_range[1]:
            problems.append(f"distance_range must be 0 < near < far, got {distance_range}")
        if not (zoom_max >= 1.0 and zoom_target_px > 0 and zoom_margin >= 0):
            problems.append(f"need zoom_max >= 1, zoom_target_px > 0, zoom_margin >= 0, got "
                            f"{zoom_max}, {zoom_target_px}, {zoom_margin}")
        if coarse_scale is not None and not 0.0 < coarse_scale < 1.0:
            problems.append(f"coarse_scale must be in (0, 1) or None, got {coarse_scale}")
        if not (ransac_px > 0 and max_reprojection_px > 0 and max_tilt_deg > 0):
            problems.append("ransac_px, max_reprojection_px and max_tilt_deg must be positive")
        if not np.linalg.norm(np.asarray(up, dtype=float)) > 0:
            problems.append(f"up must be a non-zero vector, got {up}")
        if not isinstance(model, PlanarModel) or not isinstance(intrinsics, CameraIntrinsics):
            problems.append("model must be a PlanarModel and intrinsics CameraIntrinsics")
        if problems:
            raise RecognitionConfigError("; ".join(problems))
        self.model = model
        self.intrinsics = intrinsics
        self.min_inliers = int(min_inliers)
        self.ratio = float(ratio)
        self.ransac_px = float(ransac_px)
        self.min_spread = float(min_spread)
        self.max_tilt_deg = float(max_tilt_deg)
        self.min_area_px = float(min_area_px)
        self.distance_range = (float(distance_range[0]), float(distance_range[1]))
        self.max_reprojection_px = float(max_reprojection_px)
        up_v = np.asarray(up, dtype=float).reshape(3)
        self.up = up_v / np.linalg.norm(up_v)
        self.zoom_max = float(zoom_max)
        self.zoom_target_px = float(zoom_target_px)
        self.zoom_min_inliers = int(zoom_min_inliers)
        self.zoom_min_votes = int(zoom_min_votes)
        self.vote_ratio = float(vote_ratio)
        self.zoom_margin = float(zoom_margin)
        self.coarse_scale = None if coarse_scale is None else float(coarse_scale)
        self.close_looks = bool(close_looks)
        self.upright_refine = bool(upright_refine)
        self._K = intrinsics.matrix()
        self._sift = _sift()
        self._features = model.features
        # k-d trees over the model's descriptors, built once (~0.1 s for ~8k descriptors);
        # exact brute force costs ~85 ms per query against them, the trees ~10 ms.  Their
        # random splits come from OpenCV's RNG: reset first, so that every recogniser builds
        # the same trees whatever ran before in the process (a campaign's worker runs trial
        # after trial: without it a trial's matches, and outcome, depended on the ones before)
        _seed_opencv_rng()
        self._index = cv2.flann_Index(self._features.descriptors, dict(algorithm=1, trees=_FLANN_TREES))

    # ------------------------------------------------------------------ entry point
    def detect(self, rgb: np.ndarray, camera_pose: Optional[Union[Pose, tuple]] = None, *,
               prior: Optional[Union[Pose, tuple]] = None) -> Detection:
        """Search ``rgb`` ((H, W, 3) uint8 RGB, or (H, W) grayscale, the intrinsics' size)
        for the model; ``camera_pose`` is the camera's world pose (OpenCV axes), which
        enables the upright gate and :attr:`Detection.pose_world`.

        ``prior``: where the object was estimated to be (its root's world pose; needs
        ``camera_pose``).  The face's quad under the prior gets the first close look
        (:meth:`prior_quad`); accepted, the image costs one crop's search instead of the
        coarse and whole-query ones (tracking, module docstring).

        Coarse to fine (module docstring): the coarse image's detection or proposal
        gets a close look; failing that, the whole query is searched and its proposal gets
        a close look.  Only a full-resolution or close-look search is accepted.
        """
        t0 = time.perf_counter()
        gray = self._gray(rgb)
        cam = Pose.of(*camera_pose) if camera_pose is not None else None
        looked: list[np.ndarray] = []   # proposals already looked at closely
        notes: list[str] = []           # why those looks failed

        def close_look(quad: Optional[np.ndarray], what: str = "close look") -> Optional[Detection]:
            if quad is None or not self.close_looks or any(_box_iou(quad, q) > 0.5 for q in looked):
                return None
            looked.append(quad)
            view = self._crop_view(gray, quad)
            if view is None:
                return None
            det = self._search(view, cam).detection
            if det.found:
                return replace(det, stage=what)
            notes.append(f"{what} x{view.zoom:.1f}: {det.reason}")
            return None

        def done(det: Detection) -> Detection:
            return replace(det, seconds=time.perf_counter() - t0)

        if prior is not None:
            if cam is None:
                raise RecognitionInputError("a prior needs the camera's world pose")
            det = close_look(self.prior_quad(Pose.of(*prior), cam), "prior look")
            if det is not None:
                return done(det)
        coarse = self._coarse_view(gray)
        if coarse is not None:
            found = self._search(coarse, cam)
            det = close_look(found.detection.corners_px if found.detection.found else found.proposal)
            if det is not None:
                return done(det)
        full = self._search(_View(gray, self._K, 1.0, np.zeros(2)), cam)
        if full.detection.found:
            return done(replace(full.detection, stage="whole image"))
        det = close_look(full.proposal)
        if det is not None:
            return done(det)
        return done(replace(full.detection, reason="; ".join([full.detection.reason] + notes)))

    def prior_quad(self, prior: Pose, cam: Pose) -> Optional[np.ndarray]:
        """The face's corners (4, 2) [query px] for the object at ``prior`` seen from
        ``cam`` (world poses, the camera's in OpenCV axes): X_c = R_wc^T (R_wo X_o + p_wo
        - p_wc), projected by K.  None when a corner is not in front of the camera
        (z_c < 0.1 m) or the quad misses the image."""
        X_w = prior.apply(self.model.face_to_object.apply(self.model.face_corners))
        X_c = (X_w - np.asarray(cam.position)) @ np.asarray(cam.rotation)
        if np.any(X_c[:, 2] < 0.1):
            return None
        quad = _pinhole(self._K, X_c)
        lo, hi = quad.min(axis=0), quad.max(axis=0)
        if hi[0] < 0 or hi[1] < 0 or lo[0] > self.intrinsics.width - 1 or lo[1] > self.intrinsics.height - 1:
            return None
        return quad

    # ------------------------------------------------------------------ stages
    def _gray(self, img: np.ndarray) -> np.ndarray:
        a = np.asarray(img)
        if a.dtype != np.uint8 or not (a.ndim == 2 or (a.ndim == 3 and a.shape[2] in (3, 4))):
            raise RecognitionInputError(f"query must be uint8 (H, W, 3) RGB or (H, W) grayscale, "
                                        f"got dtype {a.dtype} shape {a.shape}")
        if a.shape[:2] != (self.intrinsics.height, self.intrinsics.width):
            raise RecognitionInputError(f"query is {a.shape[1]} x {a.shape[0]} px but the intrinsics are "
                                        f"{self.intrinsics.width} x {self.intrinsics.height}")
        if a.ndim == 2:
            return a
        return cv2.cvtColor(a, cv2.COLOR_RGB2GRAY if a.shape[2] == 3 else cv2.COLOR_RGBA2GRAY)

    def _scaled_view(self, gray: np.ndarray, zoom: float, x0: int, y0: int, x1: int, y1: int) -> _View:
        """Query columns x0..x1-1 and rows y0..y1-1 resampled by ``zoom`` so that
        x' = zoom (x - x0 + 1/2) - 1/2 exactly (one factor for both axes), with the
        virtual camera's K (module docstring, "Coarse to fine").  Downscaling averages (INTER_AREA),
        upscaling interpolates bilinearly."""
        out = (max(1, int(math.ceil((x1 - x0) * zoom - 1e-9))), max(1, int(math.ceil((y1 - y0) * zoom - 1e-9))))
        if zoom < 1.0:
            src = gray[y0:y1, x0:x1]
            img = cv2.resize(src, out, interpolation=cv2.INTER_AREA)
            zoom = img.shape[1] / src.shape[1]  # exact when the size divides (640 -> 320)
        else:
            M = np.array([[zoom, 0.0, zoom * (0.5 - x0) - 0.5], [0.0, zoom, zoom * (0.5 - y0) - 0.5]])
            img = cv2.warpAffine(gray, M, out, flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        k = self.intrinsics
        K = np.array([[k.fx * zoom, 0.0, zoom * (k.cx - x0 + 0.5) - 0.5],
                      [0.0, k.fy * zoom, zoom * (k.cy - y0 + 0.5) - 0.5],
                      [0.0, 0.0, 1.0]])
        return _View(img, K, zoom, np.array([x0, y0], dtype=float))

    def _coarse_view(self, gray: np.ndarray) -> Optional[_View]:
        """The whole query at ``coarse_scale`` (None when that is off or would be narrower
        than 320 px, where SIFT finds too little to locate anything)."""
        s = self.coarse_scale
        Hq, Wq = gray.shape
        if not self.close_looks or s is None or s >= 1.0 or Wq * s < 320 or (Hq * s) % 1 or (Wq * s) % 1:
            return None
        return self._scaled_view(gray, s, 0, 0, Wq, Hq)

    def _crop_view(self, gray: np.ndarray, quad: np.ndarray) -> Optional[_View]:
        """The crop around ``quad`` (query px) plus ``zoom_margin`` of its size on every
        side, upscaled so that the face becomes ``zoom_target_px`` wide (between 1 and
        ``zoom_max``); None when the crop is degenerate."""
        lo, hi = quad.min(axis=0), quad.max(axis=0)
        size = hi - lo
        if not np.all(np.isfinite(quad)) or np.any(size < 4.0):
            return None
        zoom = float(np.clip(self.zoom_target_px / float(size[0]), 1.0, self.zoom_max))
        Hq, Wq = gray.shape
        x0, y0 = (int(max(0, math.floor(v))) for v in lo - self.zoom_margin * size)
        x1 = int(min(Wq, math.ceil(hi[0] + self.zoom_margin * size[0]) + 1))
        y1 = int(min(Hq, math.ceil(hi[1] + self.zoom_margin * size[1]) + 1))
        if x1 - x0 < 8 or y1 - y0 < 8:
            return None
        return self._scaled_view(gray, zoom, x0, y0, x1, y1)

    def _features_of(self, gray: np.ndarray) -> tuple[np.ndarray, np.ndarray, Optional[np.ndarray]]:
        """SIFT keypoint positions (N, 2), diameters (N,) and descriptors (N, 128)."""
        kps, desc = self._sift.detectAndCompute(gray, None)
        if desc is None or not kps:
            return np.zeros((0, 2)), np.zeros(0), None
        return np.array([k.pt for k in kps], dtype=float), np.array([k.size for k in kps], dtype=float), desc

    def _vote(self, query_px: np.ndarray, query_size: np.ndarray, m_idx: np.ndarray,
              max_width: float) -> Optional[np.ndarray]:
        """Where the matches agree the face is: a Hough vote on its centre and scale
        (Lowe 2004, without rotation: the face stands upright and the camera does not roll
        much), for the zoomed search when too few matches fit one homography.

        Match i (query keypoint q_i of diameter d_i, texture point m_i of diameter D_i)
        predicts the scale s_i = d_i / D_i [view px per texture px] and the face centre
        c_i = q_i + s_i (c_tex - m_i).  The match with the most others within
        0.2 s_i W_px of its centre and a factor 1.6 of its scale wins, among the matches
        predicting a face at most ``max_width`` view px wide (a larger face needs no close
        look, and wide tolerances at large scales let chance matches agree); with at least
        ``zoom_min_votes`` such votes (itself included), the proposal is the face's box around the votes'
        median centre at their median scale, (4, 2) view px, else None.
        """
        feats = self._features
        W, H = self.model.texture_size
        centre_tex = np.array([W / 2.0 - 0.5, H / 2.0 - 0.5])
        scale = query_size / feats.sizes[m_idx]
        centre = query_px + scale[:, None] * (centre_tex - feats.texture_px[m_idx])
        near = np.linalg.norm(centre[:, None] - centre[None], axis=2) < 0.2 * scale[:, None] * W
        alike = np.abs(np.log(scale[:, None] / scale[None])) < math.log(1.6)
        small = scale * W <= max_width  # larger faces are matched without a close look
        votes = near & alike & small[:, None] & small[None]
        best = int(np.argmax(votes.sum(axis=1)))
        members = votes[best]
        if members.sum() < self.zoom_min_votes:
            return None
        c = np.median(centre[members], axis=0)
        s = float(np.median(scale[members]))
        half = s * np.array([W, H]) / 2.0
        return np.array([c - half, c + [half[0], -half[1]], c + half, c + [-half[0], half[1]]])

    def _match(self, desc: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Each query descriptor's nearest model feature (n,) and its ratio d1 / d2 (n,).

        Lowe's test d1 < ratio d2 compares the best model descriptor with the best one of
        a *different* texture point.  The training views hold each texture point many
        times with nearly equal descriptors, and a plain k = 2 test rejects exactly those
        points (measured with the 4-scale pyramid: 7 matches instead of ~45 on a 1 m view).
        So the :data:`_KNN` nearest neighbours are taken and d2 is the first whose texture
        position lies more than max(2 px, half the best's keypoint diameter) from the
        best's; when all of them are the same point the match is kept.
        """
        k = min(_KNN, len(self._features.descriptors))
        idx, dist2 = self._index.knnSearch(desc, k, params=dict(checks=_FLANN_CHECKS))
        valid = idx >= 0  # (a tree search may come back short)
        idx = np.where(valid, idx, 0).astype(np.int64)
        dist = np.where(valid, np.sqrt(np.maximum(dist2.astype(float), 0.0)), np.inf)  # FLANN: squared L2
        n = len(idx)
        feats = self._features
        pos = feats.texture_px[idx]                                    # (n, k, 2)
        sep = np.linalg.norm(pos - pos[:, :1], axis=2)                 # from the best's position
        same = sep <= np.maximum(2.0, 0.5 * feats.sizes[idx[:, :1]])  # (n, k): the best's point
        other = ~same & np.isfinite(dist)
        has_other = other.any(axis=1)
        d2 = np.where(has_other, dist[np.arange(n), np.argmax(other, axis=1)], np.inf)
        with np.errstate(invalid="ignore", divide="ignore"):
            ratio = np.where(np.isfinite(dist[:, 0]), dist[:, 0] / d2, np.inf)  # 0 when unrivalled
        return idx[:, 0], ratio

    def _search(self, view: _View, cam: Optional[Pose]) -> _Search:
        """Steps 1–6 on one view.  A failed search on the whole query proposes where to
        look closer: its homography's quad when that had ``zoom_min_inliers`` inliers
        and a sane shape, else the matches' vote (:meth:`_vote`), else nothing."""
        need = self.min_inliers
        zoom = view.zoom
        query_px, query_size, desc = self._features_of(view.gray)
        if desc is None or len(query_px) < need:
            return _Search(Detection(False, f"{len(query_px)} image features < {need}", zoom=zoom), None)
        nearest, ratio = self._match(desc)
        q_idx = np.flatnonzero(ratio < self.ratio)
        m_idx = nearest[q_idx]
        n_match = len(q_idx)
        base = dict(matches=n_match, zoom=zoom)
        may_propose = zoom <= 1.0 and self.close_looks  # the coarse or the full query

        def vote() -> Optional[np.ndarray]:
            # where to look closer, from the matches alone: the looser vote_ratio lets the
            # few correct matches of a distant face through (the close look re-checks all)
            loose = np.flatnonzero(ratio < self.vote_ratio)
            if not may_propose or len(loose) < self.zoom_min_votes:
                return None
            box = self._vote(query_px[loose], query_size[loose], nearest[loose],
                             max_width=self.zoom_target_px * view.zoom)
            return None if box is None else view.to_query(box)

        if n_match < need:
            return _Search(Detection(False, f"{n_match} ratio-test matches < {need}", **base), vote())
        src = self._features.texture_px[m_idx].astype(np.float32)
        dst = query_px[q_idx].astype(np.float32)

        threshold = self.ransac_px * max(1.0, zoom) ** _ZOOM_RANSAC_EXP
        # USAC (LO-RANSAC with SPRT verification): the inliers plain RANSAC finds, at ~1 ms
        # instead of 20-50 ms when few or none of the matches agree (the usual query)
        H, mask = cv2.findHomography(src, dst, cv2.USAC_DEFAULT, threshold, maxIters=2000, confidence=0.995)
        if H is None or mask is None:
            return _Search(Detection(False, "no homography (RANSAC found no consistent set)", **base), vote())
        inl = mask.ravel().astype(bool)
        n_inl = int(inl.sum())
        base["inliers"] = n_inl
        corners_h = np.column_stack([self.model.texture_corners, np.ones(4)]) @ H.T
        # all corners on the inliers' side of the horizon (homogeneous w of one sign)
        w_in = np.column_stack([src[inl], np.ones(n_inl)]) @ H[2]
        sign = np.sign(np.median(w_in)) or 1.0
        if np.any(corners_h[:, 2] * sign <= 0):
            return _Search(Detection(False, "face quad crosses the horizon (degenerate homography)", **base),
                           vote())
        quad = view.to_query(corners_h[:, :2] / corners_h[:, 2:3])
        base["corners_px"] = quad
        shape = _quad_shape(quad)
        if shape:
            return _Search(Detection(False, shape, **base), vote())
        # a sane fit too weak for the gates below is worth a close look
        proposal = quad if may_propose and n_inl >= self.zoom_min_inliers else vote()
        if n_inl < need:
            return _Search(Detection(False, f"{n_inl} inliers < {need}", **base), proposal)
        area = _quad_area(quad)
        if area <= self.min_area_px:
            return _Search(Detection(False, f"face area {area:.0f} px² <= {self.min_area_px:g}", **base), None)
        W, Hh = self.model.texture_size
        span_u = float(np.ptp(src[inl, 0])) / W
        span_v = float(np.ptp(src[inl, 1])) / Hh
        if min(span_u, span_v) < self.min_spread:
            return _Search(Detection(False, f"inliers span {span_u:.0%} x {span_v:.0%} of the face "
                                            f"(< {self.min_spread:.0%})", **base), proposal)

        cands = self._pose_candidates(self._features.face_points[m_idx[inl]], dst[inl].astype(np.float64),
                                      view, cam)
        if not cands:
            return _Search(Detection(False, "PnP failed", **base), proposal)
        best = next((c for c in cands if not c.reason), None)
        if best is None:  # report the better-fitting solution's failure, and the other's
            first = cands[0]
            reason = first.reason
            if len(cands) > 1 and cands[1].reason != first.reason:
                reason += f" (other IPPE solution: {cands[1].reason})"
            return _Search(Detection(False, reason, pose_camera=first.pose_camera, pose_world=first.pose_world,
                                     reprojection_px=first.rms_px, distance_m=first.distance_m,
                                     tilt_deg=first.tilt_deg, **base), proposal)
        base["corners_px"] = best.corners_px
        return _Search(Detection(True, "", pose_camera=best.pose_camera, pose_world=best.pose_world,
                                 reprojection_px=best.rms_px, distance_m=best.distance_m,
                                 tilt_deg=best.tilt_deg, **base), None)

    def _pose_candidates(self, obj: np.ndarray, img: np.ndarray, view: _View,
                         cam: Optional[Pose]) -> list[_Candidate]:
        """IPPE's two solutions, each LM-refined on all inliers and put through the
        plausibility gates, in IPPE's order (lower reprojection error first)."""
        try:
            n, rvecs, tvecs, _ = cv2.solvePnPGeneric(obj, img, view.K, None, flags=cv2.SOLVEPNP_IPPE)
        except cv2.error:
            return []
        out = []
        for rvec, tvec in zip(rvecs[:n], tvecs[:n]):
            rvec, tvec = cv2.solvePnPRefineLM(obj, img, view.K, None, rvec.copy(), tvec.copy())
            out.append(self._judge(obj, img, rvec, tvec, view, cam))
        return out

    def _judge(self, obj, img, rvec, tvec, view: _View, cam: Optional[Pose]) -> _Candidate:
        """The plausibility gates (module docstring, step 6) on one refined PnP solution;
        with a camera pose the returned pose is the upright fit (:meth:`_upright_fit`)
        when ``upright_refine``."""
        R_cf = cv2.Rodrigues(rvec)[0]
        t_cf = tvec.reshape(3)
        proj, _ = cv2.projectPoints(obj, rvec, tvec, view.K, None)
        rms = float(np.sqrt(np.mean(np.sum((proj.reshape(-1, 2) - img) ** 2, axis=1)))) / view.zoom
        fo = self.model.face_to_object
        R_co = R_cf @ fo.rotation.T
        pose_c = Pose(t_cf - R_co @ fo.position, R_co)
        corners_c = self.model.face_corners @ R_cf.T + t_cf
        centre = corners_c.mean(axis=0)
        dist = float(np.linalg.norm(centre))
        corners_px, _ = cv2.projectPoints(self.model.face_corners, rvec, tvec, view.K, None)
        corners_px = view.to_query(corners_px.reshape(4, 2))
        pose_w = cam @ pose_c if cam is not None else None
        tilt = math.nan
        if pose_w is not None:
            tilt = math.degrees(math.acos(float(np.clip(pose_w.rotation[:, 2] @ self.up, -1.0, 1.0))))

        def cand(reason: str) -> _Candidate:
            return _Candidate(reason, pose_c, pose_w, rms, dist, tilt, corners_px)

        if np.any(corners_c[:, 2] <= 0):
            return cand("face behind the camera")
        if R_cf[:, 2] @ centre <= 0:  # outward normal -R_cf e_z must point back at the camera
            return cand("face turned away from the camera")
        lo, hi = self.distance_range
        if not lo <= dist <= hi:
            return cand(f"implausible distance {dist:.2f} m (outside {lo:g}-{hi:g} m)")
        if rms > self.max_reprojection_px:
            return cand(f"reprojection {rms:.1f} px RMS > {self.max_reprojection_px:g}")
        if pose_w is None:
            return cand("")
        upright = None
        if self.upright_refine or tilt > self.max_tilt_deg:
            upright = self._upright_fit(self.model.face_to_object.apply(obj), img, view, cam, pose_w)
        if tilt > self.max_tilt_deg:
            # a distant face pins its tilt down poorly: with upright_refine (the upright pose
            # is what is returned) the tilt is noise when that pose explains the inliers
            # about as well as the free one; without, the free pose must be upright itself
            explained = (self.upright_refine and upright is not None
                         and upright[1] <= min(self.max_reprojection_px, 1.5 * rms + 0.5))
            if not explained:
                left = "" if upright is None else f"; an upright pose leaves {upright[1]:.1f} px RMS"
                return cand(f"not upright: {tilt:.1f}° tilt > {self.max_tilt_deg:g}°{left}")
        if upright is None or not self.upright_refine:
            return cand("")
        pose_w, rms_up = upright
        pose_c = cam.inverse() @ pose_w
        R_cf = pose_c.rotation @ fo.rotation
        t_cf = pose_c.rotation @ fo.position + pose_c.position
        corners_c = self.model.face_corners @ R_cf.T + t_cf
        corners_px = view.to_query(_pinhole(view.K, corners_c))
        return _Candidate("", pose_c, pose_w, rms_up, float(np.linalg.norm(corners_c.mean(axis=0))), tilt,
                          corners_px)

    def _upright_fit(self, X_o: np.ndarray, img: np.ndarray, view: _View, cam: Pose,
                     start: Pose) -> Optional[tuple[Pose, float]]:
        """The object's world pose with its z axis along ``up``, fitted to the inliers:
        parameters (psi, t) of R_wo = R_up R_z(psi), p_wo = t, minimising the reprojection
        residuals K R_wc^T (R_wo X_o + t - p_wc) - x over the inliers X_o (object frame)
        and x (view px) by Levenberg–Marquardt (scipy), started from the free pose's yaw
        and position.  R_up turns e_z onto ``up`` (identity for z up).  Returns the pose
        and its RMS reprojection error [query px], or None if the fit fails."""
        from scipy.optimize import least_squares

        R_up = _align_z(self.up)
        R0 = R_up.T @ start.rotation
        x0 = np.array([math.atan2(R0[1, 0], R0[0, 0]), *start.position])
        R_cw, p_wc, K = cam.rotation.T, cam.position, view.K

        def residuals(x: np.ndarray) -> np.ndarray:
            c, s = math.cos(x[0]), math.sin(x[0])
            R_wo = R_up @ np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
            X_c = (X_o @ R_wo.T + x[1:] - p_wc) @ R_cw.T
            return (_pinhole(K, X_c) - img).ravel()

        try:
            sol = least_squares(residuals, x0, method="lm", x_scale=np.array([0.1, 0.1, 0.1, 0.1]))
        except (ValueError, np.linalg.LinAlgError):
            return None
        if not sol.success or not np.all(np.isfinite(sol.fun)):
            return None
        c, s = math.cos(sol.x[0]), math.sin(sol.x[0])
        R_wo = R_up @ np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        rms = float(np.sqrt(np.mean(sol.fun.reshape(-1, 2) ** 2) * 2.0)) / view.zoom
        return Pose(sol.x[1:].copy(), R_wo), rms


def _pinhole(K: np.ndarray, X_c: np.ndarray) -> np.ndarray:
    """Pixels (N, 2) of camera points (N, 3): (fx x / z + cx, fy y / z + cy); points at or
    behind the camera are pushed to z = 1 mm (a fit that walks there pays for it)."""
    z = np.maximum(X_c[:, 2], 1e-3)
    return np.column_stack([K[0, 0] * X_c[:, 0] / z + K[0, 2], K[1, 1] * X_c[:, 1] / z + K[1, 2]])


def _align_z(up: np.ndarray) -> np.ndarray:
    """The rotation taking e_z onto the unit vector ``up`` (the shortest one; Rodrigues)."""
    axis = np.cross([0.0, 0.0, 1.0], up)
    sin, cos = float(np.linalg.norm(axis)), float(up[2])
    if sin < 1e-12:
        return np.eye(3) if cos > 0 else np.diag([1.0, -1.0, -1.0])
    k = axis / sin
    Kx = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + sin * Kx + (1.0 - cos) * Kx @ Kx


def _quad_shape(quad: np.ndarray) -> str:
    """Empty if the quad (4, 2) is strictly convex and keeps the texture's orientation
    (u right, v down: every corner turns the same way as (0,0)->(W,0)->(W,H), i.e. the
    cross products of consecutive edges are all positive in image coordinates), else why
    not."""
    e = np.roll(quad, -1, axis=0) - quad
    e_next = np.roll(e, -1, axis=0)
    cross = e[:, 0] * e_next[:, 1] - e[:, 1] * e_next[:, 0]
    if np.all(cross > 0):
        return ""
    if np.all(cross < 0):
        return "face quad mirrored (would be seen from behind)"
    return "face quad not convex"


def _box_iou(a: np.ndarray, b: np.ndarray) -> float:
    """Intersection over union of the bounding boxes of two point sets (N, 2)."""
    lo = np.maximum(a.min(axis=0), b.min(axis=0))
    hi = np.minimum(a.max(axis=0), b.max(axis=0))
    inter = float(np.prod(np.clip(hi - lo, 0.0, None)))
    union = float(np.prod(np.ptp(a, axis=0)) + np.prod(np.ptp(b, axis=0))) - inter
    return inter / union if union > 0 else 0.0


def _quad_area(quad: np.ndarray) -> float:
    """Shoelace area [px²] of a quad (4, 2)."""
    x, y = quad[:, 0], quad[:, 1]
    return 0.5 * abs(float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))
