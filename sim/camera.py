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

The camera's own housing.  TinyRenderer does not clip triangles at the near plane: a
triangle with a vertex on the eye plane divides by w = 0, its bounding box becomes NaN and
the rasteriser loops over 2^31 columns (the process hangs inside ``getCameraImage``;
bullet3 issue #2297, "freezes when camera exactly on joint").  A robot's sensor mount is
modelled in the camera's own plane: pr2's ``high_def_frame`` is a 4 cm box whose front
face lies exactly on the eye plane of ``wide_stereo_optical_frame`` (z = 0 in the camera
frame), and since it is bolted to the camera, rounding alone decides whether w is 0 in
an image (it was, on seed 2 of the printer scenario).  :func:`housing_links` names the
visuals bolted to the camera (fixed joints) near it, and :func:`render` leaves them out
of that one image; a real camera does not see its own mount either.  The moving link
the camera is bolted to (the head) stays visible: its mesh is not modelled on the
camera's plane.
"""
from __future__ import annotations

from contextlib import contextmanager
from typing import Iterator, Optional, Sequence, Tuple

import numpy as np

from .world import quiet_stdout as _quiet

with _quiet(stderr=True):
    import pybullet as p  # noqa: E402

from perception.camera import CameraGeometryError, CameraIntrinsics  # noqa: E402

__all__ = ["render", "render_with_bodies", "view_matrix", "projection_matrix", "housing_links", "TINY_RENDERER_PIXEL_OFFSET",
           "HOUSING_RADIUS"]

#: (du, dv) [px]: where TinyRenderer samples a pixel relative to OpenCV's pixel centre
TINY_RENDERER_PIXEL_OFFSET = (0.0, 1.0)

#: [m] a visual bolted to the camera whose origin is this close to it is its housing
HOUSING_RADIUS = 0.25

#: a link of a body: (body id, link index), -1 for the base
BodyLink = Tuple[int, int]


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


def housing_links(client_id: int, body: int, camera_link: int, *, radius: float = HOUSING_RADIUS) -> list[BodyLink]:
    """The links of ``body`` that are the camera's housing (module docstring): rigidly
    attached to ``camera_link`` through fixed joints, with a visual whose origin is within
    ``radius`` of the camera link's origin.  The camera link itself is included."""
    cid = int(client_id)
    n = p.getNumJoints(body, physicsClientId=cid)
    parent = {j: p.getJointInfo(body, j, physicsClientId=cid)[16] for j in range(n)}
    fixed = {j for j in range(n) if p.getJointInfo(body, j, physicsClientId=cid)[2] == p.JOINT_FIXED}
    root = camera_link
    while root in fixed:  # up to the moving link the camera is bolted to
        root = parent[root]
    rigid, frontier = {root}, [root]
    while frontier:
        link = frontier.pop()
        for child in (j for j in fixed if parent[j] == link):
            rigid.add(child)
            frontier.append(child)
    cam = np.asarray(_link_world(cid, body, camera_link)[0])
    near = set()
    for shape in p.getVisualShapeData(body, physicsClientId=cid):
        link = shape[1]
        if link not in rigid or link == root and root != camera_link:
            continue
        pos, R = _link_world(cid, body, link)
        origin = np.asarray(pos) + R @ np.asarray(shape[5], float)
        if np.linalg.norm(origin - cam) <= radius:
            near.add(link)
    return sorted((body, link) for link in near | {camera_link})


def _link_world(cid: int, body: int, link: int):
    if link < 0:
        pos, quat = p.getBasePositionAndOrientation(body, physicsClientId=cid)
    else:
        pos, quat = p.getLinkState(body, link, computeForwardKinematics=True, physicsClientId=cid)[4:6]
    return pos, np.asarray(p.getMatrixFromQuaternion(quat), float).reshape(3, 3)


@contextmanager
def _invisible(client_id: int, links: Sequence[BodyLink]) -> Iterator[None]:
    """The visuals of ``links`` at alpha 0 for the duration, their colours restored after."""
    cid = int(client_id)
    wanted = set(links)
    saved = []  # (body, link, shape index within the link, rgba)
    for body in sorted({b for b, _ in wanted}):
        counts: dict[int, int] = {}
        for shape in p.getVisualShapeData(body, physicsClientId=cid):
            link = shape[1]
            k = counts.get(link, 0)
            counts[link] = k + 1
            if (body, link) in wanted and shape[7][3] > 0.0:
                saved.append((body, link, k, list(shape[7])))
    try:
        for body, link, k, rgba in saved:
            p.changeVisualShape(body, link, shapeIndex=k, rgbaColor=rgba[:3] + [0.0], physicsClientId=cid)
        yield
    finally:
        for body, link, k, rgba in saved:
            p.changeVisualShape(body, link, shapeIndex=k, rgbaColor=rgba, physicsClientId=cid)


def render(client_id: int, position: Sequence[float], rotation, intrinsics: CameraIntrinsics,
           near: float = 0.05, far: float = 20.0, *,
           light_direction: Optional[Sequence[float]] = None, shadow: bool = True,
           hidden: Sequence[BodyLink] = ()) -> np.ndarray:
    """The RGB image, (H, W, 3) uint8, of a camera at world pose (``position``,
    ``rotation``; OpenCV convention) with ``intrinsics``, rendered by ER_TINY_RENDERER.

    ``light_direction`` is PyBullet's (the direction *towards* the light, world frame;
    default: PyBullet's own).  Costs about 150 ms at 640 x 480 and 40 ms at 320 x 240 in
    a furnished room (2-core machine); the time grows with the pixels covered.  The
    ``hidden`` links (the camera's housing: :func:`housing_links`) are not drawn.
    """
    return render_with_bodies(client_id, position, rotation, intrinsics, near, far, light_direction=light_direction,
                              shadow=shadow, hidden=hidden)[0]


def render_with_bodies(client_id: int, position: Sequence[float], rotation, intrinsics: CameraIntrinsics,
                       near: float = 0.05, far: float = 20.0, *,
                       light_direction: Optional[Sequence[float]] = None, shadow: bool = True,
                       hidden: Sequence[BodyLink] = ()) -> Tuple[np.ndarray, np.ndarray]:
    """:func:`render`'s image and, (H, W) int, the body id seen at each pixel (-1: none).
    The ids are for what a robot knows of its own body (a self-filter draws the robot's
    model where its joints put it), never for finding objects."""
    W, H = int(intrinsics.width), int(intrinsics.height)
    V = view_matrix(position, rotation)
    P = projection_matrix(intrinsics, near, far)
    kwargs = {}
    if light_direction is not None:
        kwargs["lightDirection"] = [float(v) for v in light_direction]
    with _invisible(client_id, hidden):
        _, _, rgba, _, seg = p.getCameraImage(
            W, H, V.T.ravel().tolist(), P.T.ravel().tolist(), renderer=p.ER_TINY_RENDERER,
            shadow=int(bool(shadow)), physicsClientId=int(client_id), **kwargs)
    img = np.asarray(rgba, dtype=np.uint8).reshape(H, W, 4)
    return np.ascontiguousarray(img[:, :, :3]), np.asarray(seg, dtype=np.int64).reshape(H, W)
