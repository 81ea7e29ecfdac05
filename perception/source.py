"""A sensing source that sees: the robot's camera, rendered, recognised, as an object's pose.

:class:`RecognitionSource` plugs into the run loop's sources (``planner.sensing``).  Every
``period`` seconds of simulated time it renders the robot's camera (its pose from the
robot's own kinematic chain, its intrinsics from the knowledge base), runs the model-based
recogniser (``perception.recognition``) and, on an accepted detection, updates its estimate
of the object's root pose.  Until the first accepted detection the object has no frame
(``object_poses`` says ``None``): the program cannot act on where the object really is.

Which detections make the estimate: a closer view is a better one (the pose error grows
with the distance: a few millimetres at 1 m, centimetres at 3 m), so an accepted detection
counts when it was made at least ``refine_step`` closer than the closest so far, or within
``operating_range`` (the object's ``rh:refineEstimateWithin``, ``planner.plan``).  The
estimate fuses every detection that counted, each weighted by the inverse of its variance,
taken as growing with the distance d to the fourth power (a PnP pose's depth error grows
with d²)::

    w_i = d_i^-4 ,   p = Σ w_i p_i / Σ w_i ,   R = the rotation nearest Σ w_i R_i

(the chordal mean: U diag(1, 1, det U Vᵀ) Vᵀ for Σ w_i R_i = U S Vᵀ).  The closest views
dominate, and one unlucky close view no longer decides alone (pr2, seed 0: a detection
from 1.26 m 15.7 mm off, after one from 1.40 m 3.2 mm off, made the cover's grasp slip).
The current estimate is the recogniser's prior: it looks where the estimate says the face
is first (tracking, ``perception.recognition``).  Once a detection within
``operating_range`` counted, the source stops looking: the robot acts on that estimate, and
an arm that comes into view while it works cannot spoil it.

Published values (``<object>`` is the object's scene name):

``<object>/detected``
    1 once the object has been found (an estimate exists), else 0.
``<object>/estimate_range``
    the camera's distance to the object's face at the closest view in the estimate [m]
    (1e3 before the first one): a monitor waits on it to re-estimate at close range.
``<object>/false_detections``
    how many detections the gates rejected although the recogniser matched something.

Every image's outcome is logged (:attr:`RecognitionSource.log`) with its detection's error
against the simulation's truth and the error of the estimate after it (position [m] and
angle [rad]); the truth is used for the record only, never for the estimate.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, List, Mapping, Optional, Sequence

import numpy as np

from .camera import CameraIntrinsics, Pose
from .recognition import Detection, PlanarRecogniser

__all__ = ["RecognitionSource", "EstimateRecord", "NOT_YET"]

NOT_YET = 1e3  #: m, ``estimate_range`` before the first estimate


@dataclass(frozen=True)
class EstimateRecord:
    """One image: when, what the recogniser said, and the estimate's error if accepted."""

    t: float
    found: bool
    reason: str
    inliers: int
    distance_m: float
    used: bool  # went into the estimate
    position_error_m: float = math.nan  # the detection's
    angle_error_rad: float = math.nan
    seconds: float = 0.0
    stage: str = ""  # the recogniser's search that decided (Detection.stage)
    estimate_error_m: float = math.nan  # the estimate's after this image (fused)
    estimate_angle_error_rad: float = math.nan

    def as_dict(self) -> dict:
        return {"t": round(self.t, 4), "found": self.found, "stage": self.stage, "reason": self.reason,
                "inliers": self.inliers,
                "distance_m": _r(self.distance_m), "used": self.used,
                "position_error_m": _r(self.position_error_m), "angle_error_deg": _r(math.degrees(self.angle_error_rad)),
                "estimate_error_m": _r(self.estimate_error_m),
                "estimate_angle_error_deg": _r(math.degrees(self.estimate_angle_error_rad)),
                "seconds": round(self.seconds, 4)}


def _r(x: float, digits: int = 4):
    return None if x is None or not math.isfinite(x) else round(float(x), digits)


def pose_error(estimate: Pose, truth: Pose) -> tuple[float, float]:
    """Position error [m] and rotation angle of R_est R_trueᵀ [rad]."""
    dp = float(np.linalg.norm(np.asarray(estimate.position) - np.asarray(truth.position)))
    c = (np.trace(np.asarray(estimate.rotation) @ np.asarray(truth.rotation).T) - 1.0) / 2.0
    return dp, float(math.acos(max(-1.0, min(1.0, c))))


def fuse(views: Sequence[tuple[float, Pose]]) -> Pose:
    """The weighted mean of poses ``(w_i, pose_i)``: positions averaged, rotations by the
    chordal mean (the rotation nearest Σ w_i R_i in the Frobenius norm)."""
    w = np.array([v[0] for v in views], dtype=float)
    if not len(w) or not np.all(w > 0):
        raise ValueError("fuse needs at least one pose, all weights positive")
    P = np.array([np.asarray(v[1].position, dtype=float) for v in views])
    M = sum(wi * np.asarray(v[1].rotation, dtype=float) for wi, v in zip(w, views))
    U, _, Vt = np.linalg.svd(M)
    D = np.diag([1.0, 1.0, float(np.sign(np.linalg.det(U @ Vt))) or 1.0])
    return Pose((w[:, None] * P).sum(axis=0) / w.sum(), U @ D @ Vt)


class RecognitionSource:
    """The robot's camera and a recogniser as a source (module docstring).

    ``camera_pose()`` is the camera's world pose (OpenCV axes) now; ``render(pose)`` the
    image it sees; ``truth()`` the object's true root pose (for the record only).
    """

    def __init__(self, obj: str, recogniser: PlanarRecogniser, camera_pose: Callable[[], Pose],
                 render: Callable[[Pose], np.ndarray], truth: Callable[[], Pose], *, operating_range: float,
                 period: float = 0.5, refine_step: float = 0.15, name: str = "vision"):
        if not period > 0:
            raise ValueError(f"period must be positive, got {period!r}")
        if not operating_range >= 0:
            raise ValueError(f"operating_range must be >= 0 [m], got {operating_range!r}")
        self.obj, self.name = obj, name
        self.recogniser = recogniser
        self._camera_pose, self._render, self._truth = camera_pose, render, truth
        self.period, self.operating_range, self.refine_step = float(period), float(operating_range), float(refine_step)
        self.estimate: Optional[Pose] = None
        self.estimate_range = NOT_YET
        self._views: List[tuple[float, Pose]] = []  # (weight, world pose) of the detections fused
        self.false_detections = 0
        self.log: List[EstimateRecord] = []
        self._next = 0.0
        w, h = recogniser.model.texture_size
        self._face_centre = recogniser.model.object_point((w / 2.0, h / 2.0))[0]  # in the object's frame

    @property
    def settled(self) -> bool:
        """An estimate was made within the operating range: the source no longer looks."""
        return self.estimate is not None and self.estimate_range <= self.operating_range

    def update(self, t: float) -> None:
        if self.settled or t + 1e-9 < self._next:
            return
        self._next = t + self.period
        cam = self._camera_pose()
        if self.estimate is not None and not self._may_refine(cam):
            return  # no closer than the estimate's view: an image would not change it
        det = self.recogniser.detect(self._render(cam), camera_pose=cam, prior=self.estimate)
        used = det.found and self._better(det)
        if det.found is False and det.inliers >= self.recogniser.min_inliers // 2 and det.pose_camera is not None:
            self.false_detections += 1  # it matched something and a gate rejected it
        err = (math.nan, math.nan)
        if det.found and det.pose_world is not None:
            err = pose_error(det.pose_world, self._truth())
        est_err = (math.nan, math.nan)
        if used:
            self._views.append((float(det.distance_m) ** -4, det.pose_world))
            self.estimate = fuse(self._views)
            self.estimate_range = min(self.estimate_range, float(det.distance_m))
            est_err = pose_error(self.estimate, self._truth())
        self.log.append(EstimateRecord(t, det.found, det.reason, det.inliers, det.distance_m, used, err[0], err[1],
                                       det.seconds, det.stage, est_err[0], est_err[1]))

    def _may_refine(self, cam: Pose) -> bool:
        """Whether a view from ``cam`` could count: the camera is nearer the estimated object
        than ``refine_step`` short of the closest view so far, or within the operating range."""
        face = self.estimate.rotation @ self._face_centre + self.estimate.position
        d = float(np.linalg.norm(np.asarray(cam.position) - face))
        return d <= self.estimate_range - self.refine_step or d <= self.operating_range

    def _better(self, det: Detection) -> bool:
        if det.pose_world is None or not math.isfinite(det.distance_m):
            return False
        return self.estimate is None or det.distance_m <= self.estimate_range - self.refine_step \
            or det.distance_m <= self.operating_range

    def values(self) -> Mapping[str, float]:
        return {f"{self.obj}/detected": 0.0 if self.estimate is None else 1.0,
                f"{self.obj}/estimate_range": float(self.estimate_range),
                f"{self.obj}/false_detections": float(self.false_detections)}

    def object_poses(self) -> Mapping[str, Optional[tuple]]:
        if self.estimate is None:
            return {self.obj: None}
        return {self.obj: (self.estimate.position, self.estimate.rotation)}

    def diagnostics(self) -> dict:
        """The current estimate's error against the truth now: ``<object>/estimate_error_m``
        and ``<object>/estimate_error_deg`` (NaN before the first estimate)."""
        err = (math.nan, math.nan) if self.estimate is None else pose_error(self.estimate, self._truth())
        return {f"{self.obj}/estimate_error_m": err[0], f"{self.obj}/estimate_error_deg": math.degrees(err[1])}

    def summary(self) -> dict:
        """What summary.json records: every image's outcome, and the records of the first
        and the last detection that went into the estimate (``position_error_m``: that
        detection's error; ``estimate_error_m``: the fused estimate's after it, what the
        robot acts on)."""
        used = [r for r in self.log if r.used]
        out = {"images": len(self.log), "detections": sum(r.found for r in self.log),
               "false_detections": self.false_detections,
               "recognition_ms_p50": _r(1e3 * float(np.median([r.seconds for r in self.log])), 2) if self.log else None,
               "recognition_ms_mean": _r(1e3 * float(np.mean([r.seconds for r in self.log])), 2) if self.log else None,
               "prior_looks_accepted": sum(r.stage == "prior look" for r in self.log)}
        if used:
            first, last = used[0], used[-1]
            out["first_estimate"] = first.as_dict()
            out["final_estimate"] = last.as_dict()
        out["log"] = [r.as_dict() for r in self.log]
        return out


def camera_intrinsics(camera) -> CameraIntrinsics:
    """The intrinsics of a platform's camera model (``sim.platform.CameraModel``)."""
    return CameraIntrinsics.from_vertical_fov(camera.width, camera.height, camera.vfov)


__all__ += ["camera_intrinsics", "pose_error", "fuse"]
