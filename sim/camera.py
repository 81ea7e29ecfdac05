"""Render what a pinhole camera at a world pose sees (PyBullet's TinyRenderer).

The camera is given as :mod:`perception.camera` describes it: a world pose in the OpenCV
convention (x right, y down, z forward) and intrinsics K.  The view and projection
matrices handed to ``p.getCameraImage`` are built so that a world point X_w shows at
exactly the pixel K projects it to, z (u, v, 1)^T = K R^T (X_w - p) (checked in
tests/test_perception.py to ~0.1 px on sphere centroids, also off-centre and with
fx != fy).

View matrix.  OpenGL's eye frame has x right, y up, z backward, i.e. its axes are the
OpenCV camera's times diag(1, -1, -1): R_gl = R diag(1, -1, -1) and::

    V = [[R_gl^T, -R_gl^T p],
         [0 0 0,   1       ]]

Projection matrix.  With d = -z_gl > 0 the depth and screen coordinates
x_s = (x_ndc + 1) W / 2, y_s = (y_ndc + 1) H / 2, matching u = fx x / d + cx needs::

    P = [[2 fx / W, 0,         1 - 2 (cx + du) / W,  0              ],
         [0,        2 fy / H,  2 (cy + dv) / H - 1,  0              ],
         [0,        0,         -(f + n) / (f - n),   -2 f n / (f - n)],
         [0,        0,         -1,                   0              ]]

The pixel offsets (du, dv) = (0, 1) are TinyRenderer's: it samples pixel column i at
x_s = i (not i + 1/2 as OpenGL does) and returns row r = H - 1 - y_s, so a pixel centre
(u, v) in OpenCV's convention sits at x_s = u, y_s = H - 1 - v.  (Measured: without them
every point shows 1.0 px higher than K predicts; with them the error is <= 0.15 px.)
The hardware OpenGL renderer samples at pixel centres and would need other offsets (not
measured: only ER_TINY_RENDERER is used here, headless and deterministic).

PyBullet takes both matrices as 16 floats in column-major order (``M.T.ravel()``).
"""
from __future__ import annotations

from typing import Optional, Sequence

import numpy as np

from .world import quiet_stdout as _quiet

with _quiet(stderr=True):
    import pybullet as p  # noqa: E402

from perception.camera import CameraGeometryError, CameraIntrinsics  # noqa: E402

__all__ = ["render", "view_matrix", "projection_matrix", "TINY_RENDERER_PIXEL_OFFSET"]

#: (du, dv) [px]: where TinyRenderer samples a pixel relative to OpenCV's pixel centre
TINY_RENDERER_PIXEL_OFFSET = (0.0, 1.0)


def view_matrix(position: Sequence[float], rotation) -> np.ndarray:
    """The 4 x 4 OpenGL view matrix V (world -> GL eye frame) of an OpenCV camera pose."""
    P = np.asarray(position, dtype=float).reshape(3)
    R_gl = np.asarray(rotation, dtype=float).reshape(3, 3) @ np.diag([1.0, -1.0, -1.0])
    V = np.eye(4)
    V[:3, :3] = R_gl.T
    V[:3, 3] = -R_gl.T @ P
    return V


def projection_matrix(intrinsics: CameraIntrinsics, near: float, far: float, *,
                      pixel_offset: Sequence[float] = TINY_RENDERER_PIXEL_OFFSET) -> np.ndarray:
    """The 4 x 4 OpenGL projection matrix of K (module docstring), clipping at ``near``
    and ``far`` [m] along the optical axis."""
    if not 0.0 < near < far:
        raise CameraGeometryError(f"need 0 < near < far, got near={near}, far={far}")
    W, H = float(intrinsics.width), float(intrinsics.height)
    du, dv = (float(v) for v in pixel_offset)
    P = np.zeros((4, 4))
    P[0, 0] = 2.0 * intrinsics.fx / W
    P[0, 2] = 1.0 - 2.0 * (intrinsics.cx + du) / W
    P[1, 1] = 2.0 * intrinsics.fy / H
    P[1, 2] = 2.0 * (intrinsics.cy + dv) / H - 1.0
    P[2, 2] = -(far + near) / (far - near)
    P[2, 3] = -2.0 * far * near / (far - near)
    P[3, 2] = -1.0
    return P


def render(client_id: int, position: Sequence[float], rotation, intrinsics: CameraIntrinsics,
           near: float = 0.05, far: float = 20.0, *,
           light_direction: Optional[Sequence[float]] = None, shadow: bool = True) -> np.ndarray:
    """The RGB image, (H, W, 3) uint8, of a camera at world pose (``position``,
    ``rotation``; OpenCV convention) with ``intrinsics``, rendered by ER_TINY_RENDERER.

    ``light_direction`` is PyBullet's (the direction *towards* the light, world frame;
    default: PyBullet's own).  Costs about 150 ms at 640 x 480 and 40 ms at 320 x 240 in
    a furnished room (2-core machine); the time grows with the pixels covered.
    """
    W, H = int(intrinsics.width), int(intrinsics.height)
    V = view_matrix(position, rotation)
    P = projection_matrix(intrinsics, near, far)
    kwargs = {}
    if light_direction is not None:
        kwargs["lightDirection"] = [float(v) for v in light_direction]
    _, _, rgba, _, _ = p.getCameraImage(
        W, H, V.T.ravel().tolist(), P.T.ravel().tolist(), renderer=p.ER_TINY_RENDERER,
        shadow=int(bool(shadow)), physicsClientId=int(client_id), **kwargs)
    img = np.asarray(rgba, dtype=np.uint8).reshape(H, W, 4)
    return np.ascontiguousarray(img[:, :, :3])
