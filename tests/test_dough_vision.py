"""The dough's outline from an image (perception/dough_vision.py, issue #9): an ellipse drawn
on the table through the camera's own projection is measured back in metres, from above and
from an oblique head camera."""
from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from perception.camera import CameraIntrinsics, Pose, look_at, project
from perception.dough_vision import DoughVisionError, measure_outline

TABLE, THICK = 0.75, 0.012
PLANE = TABLE + THICK / 2


def _image(K: CameraIntrinsics, cam: Pose, centre, major, minor, yaw) -> np.ndarray:
    """The table (dark) and a dough-coloured ellipse on the plane, drawn through ``project``."""
    t = np.linspace(0, 2 * math.pi, 720, endpoint=False)
    c, s = math.cos(yaw), math.sin(yaw)
    x = centre[0] + c * major / 2 * np.cos(t) - s * minor / 2 * np.sin(t)
    y = centre[1] + s * major / 2 * np.cos(t) + c * minor / 2 * np.sin(t)
    px = project(K, cam, np.column_stack([x, y, np.full_like(x, PLANE)])).pixels
    img = np.zeros((K.height, K.width, 3), np.uint8)
    img[:] = (95, 62, 40)
    # fillPoly fills pixel centres inside the outline: shift by 1/2 to OpenCV's pixel grid
    cv2.fillPoly(img, [np.round(px * 16).astype(np.int32)], (235, 214, 160), lineType=cv2.LINE_8, shift=4)
    return img


@pytest.mark.parametrize("eye, size", [((0.05, 0.0, TABLE + 0.8), (320, 240)),
                                       ((0.05, 0.0, TABLE + 0.8), (640, 480)),
                                       ((-0.45, 0.10, TABLE + 0.75), (640, 480))])
def test_the_outline_is_measured_on_the_table_in_metres(eye, size):
    target = np.array([0.05, 0.0, TABLE])
    cam = Pose(np.array(eye, dtype=float), look_at(eye, target, up=(1.0, 0.0, 0.0) if eye[0] > 0 else (0, 0, 1)))
    K = CameraIntrinsics.from_vertical_fov(*size, math.radians(40.0))
    major, minor, yaw = 0.20, 0.10, math.radians(25.0)
    m = measure_outline(_image(K, cam, (0.06, 0.01), major, minor, yaw), K, cam, PLANE)
    assert m is not None
    # to a pixel and a half on the plane (2.4 mm per pixel at 320 x 240 from 0.8 m, 1.2 at
    # 640 x 480): this image's edge pixels are filled as cv2.fillPoly fills them, not as the
    # renderer does, whose edge the +1 px correction was measured on
    pixel = float(np.linalg.norm(cam.position - (0.06, 0.01, PLANE))) / K.fx
    tol = max(0.002, 1.5 * pixel)
    assert abs(m.major - major) <= tol and abs(m.minor - minor) <= tol, (m.major, m.minor, tol)
    assert np.linalg.norm(m.centre - (0.06, 0.01)) <= 0.002
    assert abs(math.degrees(m.orientation) - 25.0) <= 1.5, math.degrees(m.orientation)
    assert m.circularity == pytest.approx(m.minor / m.major) and abs(m.circularity - 0.5) < 0.02
    assert abs(m.area - math.pi * major * minor / 4) / (math.pi * major * minor / 4) < 0.03


def test_no_dough_and_bad_queries():
    K = CameraIntrinsics.from_vertical_fov(320, 240, math.radians(40.0))
    eye = (0.0, 0.0, TABLE + 0.8)
    cam = Pose(np.array(eye), look_at(eye, (0.0, 0.0, TABLE), up=(1.0, 0.0, 0.0)))
    blank = np.full((240, 320, 3), 90, np.uint8)
    assert measure_outline(blank, K, cam, PLANE) is None
    cut = _image(K, cam, (0.26, 0.0), 0.2, 0.1, 0.0)  # half out of the view
    assert measure_outline(cut, K, cam, PLANE) is None
    with pytest.raises(DoughVisionError, match="intrinsics are 320 x 240"):
        measure_outline(np.zeros((480, 640, 3), np.uint8), K, cam, PLANE)
    with pytest.raises(DoughVisionError, match="uint8"):
        measure_outline(np.zeros((240, 320, 3), np.float32), K, cam, PLANE)
    up = Pose(np.array(eye), look_at(eye, (0.0, 0.0, TABLE + 2.0), up=(1.0, 0.0, 0.0)))
    with pytest.raises(DoughVisionError, match="does not look down"):
        measure_outline(_image(K, cam, (0.0, 0.0), 0.2, 0.1, 0.0), K, up, PLANE)


def test_the_robot_in_front_of_the_outline_means_no_measurement():
    """occluders: the pixels the robot's own body covers (a self-filter) are no dough; an
    outline that comes within a few pixels of them may be cut, so there is no measurement,
    while a robot elsewhere in the image changes nothing."""
    K = CameraIntrinsics.from_vertical_fov(320, 240, math.radians(30.0))
    eye = (0.0, 0.0, TABLE + 0.8)
    cam = Pose(np.array(eye), look_at(eye, (0.0, 0.0, TABLE), up=(1.0, 0.0, 0.0)))
    img = _image(K, cam, (0.0, 0.0), 0.2, 0.1, 0.0)
    clear = measure_outline(img, K, cam, PLANE)
    arm = np.zeros(img.shape[:2], bool)
    arm[:, :20] = True  # far from the dough: nothing changes
    img_arm = img.copy()
    img_arm[arm] = (250, 250, 250)  # a white arm, as light as the dough
    beside = measure_outline(img_arm, K, cam, PLANE, occluders=arm)
    assert beside is not None and beside.major == pytest.approx(clear.major, abs=1e-9)
    over = np.zeros(img.shape[:2], bool)
    over[110:130, 150:320] = True  # across the dough
    img_over = img.copy()
    img_over[over] = (250, 250, 250)
    assert measure_outline(img_over, K, cam, PLANE, occluders=over) is None
    with pytest.raises(DoughVisionError, match="occluder mask"):
        measure_outline(img, K, cam, PLANE, occluders=np.zeros((10, 10), bool))
