"""Object frames as the controller sees them at one control instant.

Every geometric primitive of the task language is an entity (point, versor, line, plane)
expressed in an *object frame*.  At run time a frame is resolved to a :class:`FrameState`:
its pose in the world and how that pose moves.

Motion of a frame has two sources:

* the robot's controlled joints, through the frame Jacobian ``jacobian`` (6 x n,
  LOCAL_WORLD_ALIGNED convention: rows 0-2 the linear velocity of the frame *origin* in
  world coordinates [m/s per unit joint velocity], rows 3-5 the angular velocity in world
  coordinates [rad/s per unit joint velocity]);
* known motion that no joint of ours causes (an object link that moves, a base driven by
  someone else), given as the feed-forward twist ``twist_ff`` = (v, w) of the frame origin
  in world coordinates [m/s, rad/s].

A frame fixed in the world has a zero Jacobian and a zero feed-forward twist.
"""
from __future__ import annotations

import numpy as np


def cross3(a, b) -> np.ndarray:
    """a x b of two 3-vectors (arrays or tuples), in floats: np.cross costs ~15 us on
    3-vectors (it broadcasts and moves axes), this ~2 us."""
    a0, a1, a2 = float(a[0]), float(a[1]), float(a[2])
    b0, b1, b2 = float(b[0]), float(b[1]), float(b[2])
    return np.array((a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0))


ZERO_TWIST = np.zeros(6)
ZERO_TWIST.flags.writeable = False  # shared: "no known motion" (checked by identity on hot paths)


class FrameState:
    """Pose and velocity map of one object frame in the world.

    ``position`` (3,) [m], ``rotation`` (3, 3) world_R_frame, ``jacobian`` (6, n) as in the
    module docstring, ``twist_ff`` (6,) [m/s, rad/s]; ``static`` is True when no controlled
    joint moves the frame (jacobian ≡ 0).  A plain slotted class: several are built per
    control step.
    """

    __slots__ = ("position", "rotation", "jacobian", "twist_ff", "static")

    def __init__(self, position: np.ndarray, rotation: np.ndarray, jacobian: np.ndarray,
                 twist_ff: np.ndarray = ZERO_TWIST, static: bool = False):
        self.position = position
        self.rotation = rotation
        self.jacobian = jacobian
        self.twist_ff = twist_ff
        self.static = static

    def __repr__(self) -> str:
        return f"FrameState(position={self.position!r}, static={self.static})"

    @staticmethod
    def fixed(position, rotation, n: int) -> "FrameState":
        """A frame fixed in the world (no joint moves it, nothing else does either)."""
        return FrameState(np.asarray(position, float), np.asarray(rotation, float),
                          np.zeros((6, n)), np.zeros(6), static=True)
