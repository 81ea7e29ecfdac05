"""The dough's outline from a camera image: segmented, back-projected onto the table, an ellipse.

:func:`measure_outline` finds the dough in an RGB image of a camera with known intrinsics
and world pose (a camera above the table, or a robot's head camera) and fits an ellipse to
its outline *on the table*, in metres, so that the camera need not look straight down:

1. segmentation: the dough is the light region on a darker table (HSV value channel, Otsu's
   threshold, a 3 x 3 opening), its largest outer contour;
2. every contour pixel (u, v) is back-projected onto the plane z = ``plane_height`` (the
   table top plus half the dough's thickness: the outline is the dough's rounded edge):
   the ray d = R_wc K⁻¹ (u, v, 1) from the camera centre c meets it at
   c + d (plane_height - c_z) / d_z;
3. ``cv2.fitEllipse`` on those metric points gives the centre, the axes and the orientation.

OpenCV's contour runs through the centres of the boundary pixels, half a pixel inside the
region on every side: each axis is lengthened by the size of one pixel on the plane at the
dough (the distance over the focal length), the correction the feasibility study measured
(axes within 1.8 mm at 320 x 240 from 0.8 m above).

The measurement: ``circularity`` is the minor over the major axis (the vocabulary's
``dough/circularity``), ``orientation`` the major axis' angle in the world's x-y plane
(radians, in (-pi/2, pi/2]), ``area`` [m²] the contour's area on the plane.
"""
from __future__ import annotations

import math
from typing import NamedTuple, Optional

import cv2
import numpy as np

from .camera import CameraIntrinsics, Pose

__all__ = ["DoughMeasurement", "measure_outline", "fit_outline", "DoughVisionError"]


class DoughVisionError(ValueError):
    """A query the measurement cannot take (its size, its type, a camera that cannot see the plane)."""


class DoughMeasurement(NamedTuple):
    """The dough's outline fitted as an ellipse on the table plane (module docstring)."""

    centre: np.ndarray      # (x, y) [m], world
    major: float            # [m] full axis lengths
    minor: float
    orientation: float      # [rad] the major axis' angle from world x
    area: float             # [m²]
    circularity: float      # minor / major
    pixels: int             # contour points used


def measure_outline(rgb: np.ndarray, intrinsics: CameraIntrinsics, camera_pose: Pose, plane_height: float,
                    *, min_pixels: int = 20, min_contrast: int = 20,
                    occluders: Optional[np.ndarray] = None, margin_px: int = 2) -> Optional[DoughMeasurement]:
    """The dough's ellipse on the plane z = ``plane_height`` (module docstring), or None when
    the image shows no region of at least ``min_pixels`` contour points, has less than
    ``min_contrast`` levels between its darkest and lightest pixel, or the region touches
    the image's edge (the outline is not all in view).

    ``occluders`` (bool, H x W) are the pixels the robot's own body covers (what a robot
    knows from its model and joints, a self-filter): they are no dough, and a region that
    comes within ``margin_px`` of one may be cut by it, so there is no measurement (None)."""
    a = np.asarray(rgb)
    if a.dtype != np.uint8 or a.ndim != 3 or a.shape[2] not in (3, 4):
        raise DoughVisionError(f"the image must be uint8 (H, W, 3) RGB, got dtype {a.dtype} shape {a.shape}")
    if a.shape[:2] != (intrinsics.height, intrinsics.width):
        raise DoughVisionError(f"the image is {a.shape[1]} x {a.shape[0]} px but the intrinsics are "
                               f"{intrinsics.width} x {intrinsics.height}")
    value = cv2.cvtColor(np.ascontiguousarray(a[:, :, :3]), cv2.COLOR_RGB2HSV)[:, :, 2]
    if int(value.max()) - int(value.min()) < min_contrast:
        return None  # one colour only: nothing to tell apart
    _, mask = cv2.threshold(value, 0, 255, cv2.THRESH_BINARY + cv2.THRESH_OTSU)
    if occluders is not None:
        occ = np.asarray(occluders, dtype=bool)
        if occ.shape != mask.shape:
            raise DoughVisionError(f"the occluder mask is {occ.shape[1]} x {occ.shape[0]} px, the image "
                                   f"{mask.shape[1]} x {mask.shape[0]}")
        mask[occ] = 0
    mask = cv2.morphologyEx(mask, cv2.MORPH_OPEN, np.ones((3, 3), np.uint8))
    contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    if not contours:
        return None
    largest = max(contours, key=cv2.contourArea)
    contour = largest.reshape(-1, 2).astype(float)
    if len(contour) < max(5, min_pixels):
        return None
    if occluders is not None and occ.any():
        region = np.zeros(mask.shape, np.uint8)
        cv2.drawContours(region, [largest], -1, 255, thickness=cv2.FILLED)
        grown = cv2.dilate(region, np.ones((2 * margin_px + 1, 2 * margin_px + 1), np.uint8))
        if np.any(occ & (grown > 0)):
            return None  # the robot is in front of (or beside) the outline: it may cut it
    if contour[:, 0].min() <= 0 or contour[:, 1].min() <= 0 or contour[:, 0].max() >= intrinsics.width - 1 \
            or contour[:, 1].max() >= intrinsics.height - 1:
        return None  # cut by the image's edge: not the whole outline
    pose = Pose.of(*camera_pose)
    c = np.asarray(pose.position, dtype=float)
    K_inv = np.linalg.inv(intrinsics.matrix())
    rays = np.column_stack([contour, np.ones(len(contour))]) @ K_inv.T @ np.asarray(pose.rotation).T
    if np.any(rays[:, 2] * (plane_height - c[2]) <= 0):
        raise DoughVisionError("the camera does not look down onto the plane at every outline pixel")
    t = (plane_height - c[2]) / rays[:, 2]
    on_plane = c[None, :2] + rays[:, :2] * t[:, None]
    # half a pixel lost on each side: one pixel on the plane at the dough's distance (from
    # the outline's mean: the ellipse's centre to well under a pixel's worth of scale)
    cx, cy = on_plane.mean(axis=0)
    pixel = float(np.linalg.norm(np.array([cx, cy, plane_height]) - c)) / intrinsics.fx
    return fit_outline(on_plane, pixel, pixels=len(contour))


def fit_outline(points: np.ndarray, spacing: float, *, pixels: Optional[int] = None) -> DoughMeasurement:
    """The ellipse of an outline's points (N, 2) [m] on the plane, each axis lengthened by
    ``spacing`` (the contour runs through the centres of the boundary pixels or cells, half
    a spacing inside on every side).  The simulation's truth fits the height field's
    outline with it, as the camera's is fitted (``sim.dough``)."""
    pts = np.asarray(points, dtype=np.float32).reshape(-1, 2)
    if len(pts) < 5:
        raise DoughVisionError(f"an ellipse needs at least 5 outline points, got {len(pts)}")
    (cx, cy), (d1, d2), angle_deg = cv2.fitEllipse(pts)
    major, minor = max(d1, d2) + spacing, min(d1, d2) + spacing
    axis_angle = math.radians(angle_deg) + (0.0 if d1 >= d2 else math.pi / 2)
    orientation = math.atan2(math.sin(axis_angle), math.cos(axis_angle))
    if orientation <= -math.pi / 2:
        orientation += math.pi
    elif orientation > math.pi / 2:
        orientation -= math.pi
    area = float(cv2.contourArea(pts))
    return DoughMeasurement(np.array([cx, cy]), float(major), float(minor), orientation, area, float(minor / major),
                            len(pts) if pixels is None else int(pixels))
