"""Pinhole camera math: intrinsics, rigid poses, look-at rotations, projection.

Conventions
-----------
Camera frame (OpenCV): x right, y down, z forward along the optical axis.  A camera
point X_c = (x, y, z), z > 0 in front of the camera, projects to the pixel::

    u = fx x / z + cx ,    v = fy y / z + cy        i.e.  z (u, v, 1)^T = K X_c ,

    K = [[fx, 0, cx],
         [0, fy, cy],
         [0,  0,  1]]

with (u, v) = (0, 0) the *centre* of the top-left pixel (OpenCV's convention), u to the
right, v down.

Poses: a :class:`Pose` (position p (3,), rotation R (3, 3)) of a frame B in a frame A maps
B coordinates to A coordinates, X_A = R X_B + p; the columns of R are B's axes in A.  A
camera's world pose therefore has the camera's right / down / forward axes as the columns
of its rotation, and a world point is seen at X_c = R^T (X_w - p).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple, Sequence

import numpy as np

__all__ = ["CameraIntrinsics", "Pose", "Projection", "CameraGeometryError", "look_at", "project"]


class CameraGeometryError(ValueError):
    """Ill-posed camera geometry: a non-positive size or focal length, a degenerate
    look-at (eye on the target, or looking along ``up``), a rotation that is not one."""


@dataclass(frozen=True)
class CameraIntrinsics:
    """Pinhole intrinsics of an image ``width`` x ``height`` [px]: focal lengths ``fx``,
    ``fy`` and principal point ``cx``, ``cy`` [px] (see the module docstring)."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    def __post_init__(self) -> None:
        if int(self.width) <= 0 or int(self.height) <= 0:
            raise CameraGeometryError(f"image size must be positive, got {self.width} x {self.height}")
        if not (self.fx > 0 and self.fy > 0):
            raise CameraGeometryError(f"focal lengths must be positive, got fx={self.fx}, fy={self.fy}")

    @classmethod
    def from_vertical_fov(cls, width: int, height: int, vfov_rad: float) -> "CameraIntrinsics":
        """Square pixels and a centred principal point for a vertical field of view::

            fx = fy = (H / 2) / tan(vfov / 2),   cx = W / 2,   cy = H / 2

        (60° at 640 x 480 gives fx = 415.7 px and a horizontal field of view of 75.2°).
        """
        if not 0.0 < vfov_rad < math.pi:
            raise CameraGeometryError(f"vertical field of view must be in (0, pi) rad, got {vfov_rad}")
        f = (height / 2.0) / math.tan(vfov_rad / 2.0)
        return cls(int(width), int(height), f, f, width / 2.0, height / 2.0)

    def matrix(self) -> np.ndarray:
        """The 3 x 3 camera matrix K."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    def scaled(self, factor: float) -> "CameraIntrinsics":
        """The same camera at ``factor`` times the resolution (same field of view).

        A pixel centre u maps to (u + 1/2) factor - 1/2, so cx' = (cx + 1/2) factor - 1/2
        (likewise cy), and fx' = fx factor.
        """
        w, h = int(round(self.width * factor)), int(round(self.height * factor))
        return CameraIntrinsics(w, h, self.fx * factor, self.fy * factor,
                                (self.cx + 0.5) * factor - 0.5, (self.cy + 0.5) * factor - 0.5)

    @property
    def vertical_fov(self) -> float:
        """Vertical field of view [rad], 2 atan((H / 2) / fy)."""
        return 2.0 * math.atan((self.height / 2.0) / self.fy)

    @property
    def horizontal_fov(self) -> float:
        """Horizontal field of view [rad], 2 atan((W / 2) / fx)."""
        return 2.0 * math.atan((self.width / 2.0) / self.fx)


class Pose(NamedTuple):
    """A rigid transform: ``position`` (3,) [m] and ``rotation`` (3, 3); X_A = R X_B + p."""

    position: np.ndarray
    rotation: np.ndarray

    @classmethod
    def of(cls, position: Sequence[float], rotation) -> "Pose":
        """A pose from array-likes (copied to float arrays; the rotation is checked)."""
        R = np.array(rotation, dtype=float).reshape(3, 3)
        if not (np.allclose(R.T @ R, np.eye(3), atol=1e-6) and np.linalg.det(R) > 0):
            raise CameraGeometryError("rotation is not a proper rotation matrix")
        return cls(np.array(position, dtype=float).reshape(3), R)

    @classmethod
    def identity(cls) -> "Pose":
        return cls(np.zeros(3), np.eye(3))

    def __matmul__(self, other: "Pose") -> "Pose":
        """Composition: (A_T_B @ B_T_C) = A_T_C, R = R1 R2, p = R1 p2 + p1."""
        return Pose(self.rotation @ other.position + self.position, self.rotation @ other.rotation)

    def inverse(self) -> "Pose":
        """B_T_A from A_T_B: R^T, -R^T p."""
        Rt = self.rotation.T
        return Pose(-Rt @ self.position, Rt)

    def apply(self, points) -> np.ndarray:
        """X_A = R X_B + p for points (3,) or (N, 3)."""
        pts = np.asarray(points, dtype=float)
        return pts @ self.rotation.T + self.position


def look_at(eye: Sequence[float], target: Sequence[float], up: Sequence[float] = (0.0, 0.0, 1.0)) -> np.ndarray:
    """The world rotation of an OpenCV camera at ``eye`` looking at ``target`` with the
    image's top towards ``up`` (no roll)::

        z = (target - eye) / |target - eye|      forward
        x = (z x up) / |z x up|                  right
        y = z x x                                down

    The columns of the result are x, y, z.  Raises :class:`CameraGeometryError` when the
    eye is on the target or the view direction is parallel to ``up``.
    """
    e, t, u = (np.asarray(v, dtype=float).reshape(3) for v in (eye, target, up))
    z = t - e
    nz = np.linalg.norm(z)
    if nz < 1e-12:
        raise CameraGeometryError("look_at: eye and target coincide")
    z /= nz
    x = np.cross(z, u)
    nx = np.linalg.norm(x)
    if nx < 1e-9 * max(np.linalg.norm(u), 1e-300):
        raise CameraGeometryError("look_at: the view direction is parallel to up")
    x /= nx
    y = np.cross(z, x)
    return np.column_stack([x, y, z])


class Projection(NamedTuple):
    """Pixels (N, 2) and depths z_c (N,) [m] of projected points (depth <= 0: behind)."""

    pixels: np.ndarray
    depth: np.ndarray


def project(intrinsics: CameraIntrinsics, camera_pose: Pose, points_world) -> Projection:
    """Project world points (3,) or (N, 3) through a camera at world pose ``camera_pose``:
    X_c = R^T (X_w - p), then z (u, v, 1)^T = K X_c.  Points at or behind the camera
    (z_c <= 0) get NaN pixels."""
    pts = np.atleast_2d(np.asarray(points_world, dtype=float))
    Xc = (pts - camera_pose.position) @ camera_pose.rotation
    z = Xc[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        uv = np.column_stack([intrinsics.fx * Xc[:, 0] / z + intrinsics.cx,
                              intrinsics.fy * Xc[:, 1] / z + intrinsics.cy])
    uv[z <= 0] = np.nan
    return Projection(uv, z)

