"""The dry run's kinematic stand-in for a grasp: what only the physics would decide.

The dry run (:mod:`planner.dry_run`) integrates the controller's velocities on the robot's
kinematic model; nothing touches anything.  A grasp needs three things the physics gives a
run, and this module stands in for each with a plain geometric rule that names no object
kind (every object link with a box or cylinder shape is treated alike; a mesh is never
gripped):

* **the fingers stop on what is between the pads.**  While the gripper closes, a solid of
  an object link whose surface is within :data:`GRASP_TOLERANCE` of the grasp centre
  (``robot/tool``'s origin, between the pads) stops the pads at its width along the closing
  direction (``robot/tool``'s y axis): for a box of half sizes h and the closing direction u
  in the box's axes, ``w = 2 Σ |u_i| h_i``; for a cylinder of radius r and length L with u
  at cos θ = u_z to its axis, ``w = 2 (r sin θ + L/2 |cos θ|)``.  That is the KB's
  ``rh:thickness`` for a bar handle grasped across, and what the finger distance reads in
  the physics with the bar between the pads (whose compliance the stand-in ignores, as it
  ignores which pad touches first: the run's compliant grasp centres the hand on the bar).
  The master joint's closing velocity is cut where the pads reach that width (the width
  as a function of the master is tabulated once on the kinematic model: the pads' distance
  depends on the gripper's joints only).  With nothing between the pads they close fully.
* **the grasped part follows the hand.**  Once the pads rest on a link moved by a joint
  (the first movable joint from the link up to the object's root), that joint follows the
  tool from where both were at the contact: a prismatic joint by the tool's displacement
  along the joint's axis, ``q = q₀ + a·(p − p₀)``; a revolute joint by the tool's angle
  about the hinge axis (a through o), ``q = q₀ + atan2(a·(r₀ × r), r₀·r)`` with r₀, r the
  parts of p₀ − o and p − o across the axis; clamped to the joint's limits.  The joint is
  set in the scene's PyBullet world without stepping it (``resetJointState``, with the
  joint's velocity), so object frames and published joint values are read as in a run.
  The grip ends when the gripper opens past the width by :data:`RELEASE_GAP`, or when the
  solid leaves the tolerance (the tool slipped off: a part at its limit while the hand goes
  on); the fingers then close on nothing.  Nothing else moves an object: no push, spring
  or gravity (:mod:`planner.dry_run` says what that means for a state's verdict).
* **the grip force.**  The dry run measures no force.  While the pads rest on a solid and
  the gripper is commanded to close, ``robot/grip_force`` reads the force the master's motor
  limit τ (the gripper's ``rh:fingerForce`` unless the joint force limits say otherwise)
  gives at the pads, ``F = 2 τ / |dw/dq|`` at the pads' width w (the run's blocked velocity
  motor squeezes at that limit; 20 N for the panda, 28 N for the pr2, 25 N for TALOS, 19 N
  for TIAGo, whose hand squeezes harder in the physics: every finger joint has the master's
  motor); 0 otherwise.  A monitor waiting for the pads to press more than F₀ fires once they
  rest on the part if F₀ < F.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional

import numpy as np

from sim.bullet_robot import rpy_matrix

__all__ = ["GraspStandIn", "joint_after_tool", "solids_of", "GRASP_TOLERANCE", "RELEASE_GAP"]

GRASP_TOLERANCE = 0.01  #: m, grasp centre to a solid's surface for the pads to close on it
RELEASE_GAP = 0.002  #: m, pads opened this far past the solid's width let it go
_TABLE_SAMPLES = 41  # master positions of the width table


@dataclass(frozen=True)
class _Solid:
    """A box or cylinder of an object link: its pose in the link frame and its size."""

    obj: str
    link: str
    kind: str  # box or cylinder
    centre: np.ndarray  # in the link frame
    R: np.ndarray  # shape axes in the link frame
    size: np.ndarray  # box: half sizes; cylinder: (radius, radius, half length)

    def world(self, link_pose) -> tuple[np.ndarray, np.ndarray]:
        P, R = link_pose
        return P + R @ self.centre, R @ self.R

    def distance(self, p: np.ndarray, c: np.ndarray, R: np.ndarray) -> float:
        """Distance of world point ``p`` to the solid at world pose (c, R) (0 inside)."""
        x = R.T @ (p - c)
        if self.kind == "box":
            return float(np.linalg.norm(np.maximum(np.abs(x) - self.size, 0.0)))
        radial = max(math.hypot(x[0], x[1]) - self.size[0], 0.0)
        return math.hypot(radial, max(abs(x[2]) - self.size[2], 0.0))

    def width(self, u: np.ndarray, R: np.ndarray) -> float:
        """The solid's width along world direction ``u`` (module docstring)."""
        us = R.T @ u
        if self.kind == "box":
            return float(2.0 * np.abs(us) @ self.size)
        cz = min(abs(float(us[2])), 1.0)
        return 2.0 * (self.size[0] * math.sqrt(1.0 - cz * cz) + self.size[2] * cz)


@dataclass
class _Grip:
    """The pads resting on a solid, and the part's joint following the tool."""

    solid: _Solid
    width: float  # the pads' distance on it
    body: object  # the SimObject
    joint: object  # its JointModel moved by the grip (None: the link is fixed)
    q0: float = 0.0
    q: float = 0.0
    tool0: Optional[np.ndarray] = None
    axis: Optional[np.ndarray] = None  # world, at the contact
    origin: Optional[np.ndarray] = None


class GraspStandIn:
    """The stand-in of one dry run (module docstring).

    ``platform``: the sim.platform.PlatformModel; ``kin``: the dry run's kinematics;
    ``objects``: the scene's bodies by scene name (sim.articulated.SimObject).  A platform
    without a gripper or without the ``tool``, ``finger_left`` and ``finger_right`` frames
    has nothing to stand in for (:attr:`active` is False)."""

    def __init__(self, platform, kin, objects: dict):
        g = platform.gripper
        self.kin = kin
        self.objects = objects
        self.grip: Optional[_Grip] = None
        self.pressing = False
        self.force = float(platform.joint_force_limits.get(g.joints[0], g.force)) if g is not None else 0.0
        self.active = g is not None and all(a in platform.frames for a in ("tool", "finger_left", "finger_right"))
        if not self.active:
            return
        self.master = g.joints[0]
        self.k = kin.controlled_joints.index(self.master)
        self._widths, self._masters = self._width_table(platform, g)
        self._solids = [s for name, body in objects.items() for s in solids_of(name, body.model)]

    # --- the width of the pads against the master joint ------------------------------
    def _width_table(self, platform, g) -> tuple[np.ndarray, np.ndarray]:
        """(pad distances ascending, their master positions) from the open position toward
        the closed one, on the kinematic model, as far as the distance decreases (a
        linkage's pad frames may pass each other just before fully closed: the pads would
        have met there); the posture is restored afterwards."""
        kin = self.kin
        saved = kin.joint_positions()
        lo, hi = kin.lower_limits[self.k], kin.upper_limits[self.k]
        opened, closed = (min(max(x, lo), hi) for x in (g.open_position, g.closed_position))
        masters = np.linspace(opened, closed, _TABLE_SAMPLES)
        widths = []
        for q in masters:
            kin.set_joint_positions(platform.with_mimic({self.master: float(q)}))
            widths.append(self._pad_distance())
        kin.set_joint_positions(saved)
        widths = np.array(widths)
        n = 1
        while n < len(widths) and widths[n] < widths[n - 1]:
            n += 1
        widths, masters = widths[:n][::-1], masters[:n][::-1]  # widths ascending
        # the distance's rate with the master, for the pads' force (grip_force)
        self._rate = np.gradient(widths, masters) if n > 1 else np.ones(1)
        order = np.argsort(masters)
        self._by_master = (masters[order], widths[order])  # masters ascending
        return widths, masters

    def _pad_distance(self) -> float:
        return float(np.linalg.norm(self.kin.frame_state("robot/finger_left").position
                                    - self.kin.frame_state("robot/finger_right").position))

    def _master_for(self, width: float) -> float:
        return float(np.interp(width, self._widths, self._masters))

    def _width_at(self, q: float) -> float:
        return float(np.interp(q, *self._by_master))

    # --- one step ------------------------------------------------------------------------
    @property
    def grip_force(self) -> float:
        """``robot/grip_force`` of the stand-in (module docstring)."""
        return self.pad_force(self.grip.width) if self.pressing else 0.0

    def pad_force(self, width: float) -> float:
        """The force [N] each pad presses with when the master's motor pushes at its limit
        τ with the pads ``width`` apart: F = 2 τ / |dw/dq| (virtual work: over δq the motor
        does τ δq and each pad moves |dw/dq| δq / 2)."""
        rate = abs(float(np.interp(width, self._widths, self._rate)))
        return 2.0 * self.force / rate if rate > 1e-9 else math.inf

    def limit(self, qdot: np.ndarray, dt: float) -> np.ndarray:
        """The controller's velocities with the master's closing cut where the pads meet
        a solid; starts and ends grips.  Call with the kinematics of this step."""
        self.pressing = False
        if not self.active:
            return qdot
        q = float(self.kin.q_ctrl[self.k])
        v = float(qdot[self.k])
        width, next_width = self._width_at(q), self._width_at(q + v * dt)
        closing = next_width < width - 1e-12
        tool = self.kin.frame_state("robot/tool")
        if self.grip is not None:
            c, R = self.grip.solid.world(self.grip.body.link_pose(self.grip.solid.link))
            slipped = self.grip.solid.distance(tool.position, c, R) > GRASP_TOLERANCE
            if slipped or (not closing and next_width > self.grip.width + RELEASE_GAP):
                self.grip = None
        if self.grip is None and closing:
            self.grip = self._contact(tool, width, next_width)
        if self.grip is None or not closing:
            return qdot
        qdot = np.array(qdot, float)
        qdot[self.k] = (self._master_for(self.grip.width) - q) / dt if next_width < self.grip.width else v
        self.pressing = True
        return qdot

    def _contact(self, tool, width: float, next_width: float) -> Optional[_Grip]:
        """The solid the closing pads reach in this step, if any (the nearest to the grasp
        centre within the tolerance that fits between the pads)."""
        best = None
        closing_dir = tool.rotation[:, 1]
        for solid in self._solids:
            body = self.objects[solid.obj]
            c, R = solid.world(body.link_pose(solid.link))
            d = solid.distance(tool.position, c, R)
            if d > GRASP_TOLERANCE:
                continue
            w = solid.width(closing_dir, R)
            if next_width <= w <= width + 1e-9 and (best is None or d < best[0]):
                best = (d, solid, w, body)
        if best is None:
            return None
        _, solid, w, body = best
        joint = body.model.moving_joint(solid.link)
        grip = _Grip(solid, w, body, joint)
        if joint is not None:
            grip.q0 = grip.q = body.joint_value(joint.name)
            grip.tool0 = tool.position.copy()
            P, R = body.link_pose(joint.parent)
            grip.origin = P + R @ np.asarray(joint.xyz, float)
            grip.axis = R @ rpy_matrix(joint.rpy) @ np.asarray(joint.axis, float)
        return grip

    def follow(self, dt: float) -> None:
        """Move the gripped part's joint after the tool (module docstring); call after
        the kinematics has moved."""
        grip = self.grip
        if grip is None or grip.joint is None:
            return
        j = grip.joint
        q = joint_after_tool(j, grip.q0, grip.tool0, self.kin.frame_state("robot/tool").position,
                             grip.origin, grip.axis)
        grip.body.set_joint_value(j.name, q, (q - grip.q) / dt)
        grip.body.update_latches()
        grip.q = q

    def describe(self) -> Optional[str]:
        """What the pads hold now, in words (None: nothing)."""
        if self.grip is None:
            return None
        s = self.grip.solid
        moved = f", moving {s.obj}/{self.grip.joint.name}" if self.grip.joint is not None else ""
        return f"{s.obj}/{s.link} ({self.grip.width:.3f} m between the pads{moved})"

    def holds_part_of(self, obj: str) -> bool:
        """Whether the pads hold a movable part of the object ``obj``."""
        return self.grip is not None and self.grip.joint is not None and self.grip.solid.obj == obj


def joint_after_tool(joint, q0: float, tool0, tool, origin, axis) -> float:
    """The value of a gripped part's ``joint`` (a JointModel) when the tool has moved from
    ``tool0`` (where it was when the joint read ``q0``) to ``tool``; ``origin`` and ``axis``
    (unit) are the joint's in the world (module docstring); clamped to the joint's limits."""
    tool0, tool, origin, axis = (np.asarray(v, float) for v in (tool0, tool, origin, axis))
    if joint.type == "prismatic":
        q = q0 + float(axis @ (tool - tool0))
    else:
        r0, r = tool0 - origin, tool - origin
        r0, r = r0 - (axis @ r0) * axis, r - (axis @ r) * axis
        q = q0 + math.atan2(float(axis @ np.cross(r0, r)), float(r0 @ r))
    return min(max(q, joint.lower), joint.upper)


def solids_of(obj: str, model) -> list[_Solid]:
    """The boxes and cylinders of an articulated model's links, where pads can stop."""
    out = []
    for link in model.links:
        for shape in link.shapes:
            if shape.kind == "box":
                size = np.asarray(shape.size, float) / 2
            elif shape.kind == "cylinder":
                size = np.array([shape.size[0], shape.size[0], shape.size[2] / 2])
            else:
                continue
            out.append(_Solid(obj, link.name, shape.kind, np.asarray(shape.xyz, float), rpy_matrix(shape.rpy), size))
    return out
