"""Robot kinematics for the controller (pinocchio).

The controller's variables are the velocities of the robot's *base* (when it moves) and of
its *controlled* joints (arms, legs, torso, the master joint of its gripper).  Every other
joint of the URDF is held where the simulation keeps it; *mimic* joints (a parallel
gripper's second finger) follow their master, so their effect is folded into the master's
Jacobian column:

    v_full = S · q̇_ctrl,   S[v(master), k] = 1,   S[v(mimic), k] = multiplier,

and every frame Jacobian handed to the expressions is J_ctrl = J_full · S (6 × n_ctrl,
LOCAL_WORLD_ALIGNED, see :mod:`controller.frames`).

Bases (``base=``):

* ``fixed``: the URDF root is placed in the world once (``base_position``, ``base_yaw``);
* ``planar``: pinocchio's planar root joint, configuration (x, y, cos θ, sin θ), velocity
  (v_x, v_y, ω_z) in the *base* frame: the variables ``base_x``, ``base_y``, ``base_yaw``
  (a wheeled base; a differential drive keeps ``base_y``'s velocity at zero);
* ``floating``: pinocchio's free-flyer, configuration (position, quaternion), velocity
  (v, ω) in the base frame: ``base_x`` … ``base_yaw`` (a humanoid; the base moves only
  through its feet, so a program holds the soles).

nq ≠ nv for both: the configuration is updated by :meth:`RobotKinematics.set_base_pose`
(from the simulation) or integrated on the configuration space (:meth:`integrate`,
``pin.integrate``).  The position of a base variable (a joint expression on it) is the
world x, y, z and the roll, pitch, yaw of the base.

``robot/com`` is the centre of mass: position, identity axes, the CoM Jacobian.

Joints are mapped to the simulator by URDF name, never by order; continuous joints are one
angle outside and (cos, sin) inside pinocchio.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np
import pinocchio as pin

from controller.frames import ZERO_TWIST, FrameState
from controller.language import BASE_DOFS


class KinematicsError(ValueError):
    """A robot model could not be built or a frame / joint name is unknown."""


@dataclass(frozen=True)
class FrameAlias:
    """A generic frame name (``tool``) defined on a URDF link with a fixed offset."""

    parent_link: str
    xyz: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)


def _rpy_matrix(rpy) -> np.ndarray:
    return pin.rpy.rpyToMatrix(*map(float, rpy))


BASE_KINDS = ("fixed", "planar", "floating")


class RobotKinematics:
    """A pinocchio model in the world, seen through its base and controlled joints (see the
    module docstring).

    ``base_position`` / ``base_yaw`` place a fixed base's URDF root in the world (a moving
    base starts there).  ``aliases`` adds generic frames (``tool``, ``finger_left``, ...)
    that programs name as ``robot/<alias>``.  ``base_velocity_limits`` bound the base
    variables in :attr:`velocity_limits`.
    """

    def __init__(self, urdf_path: str, *, controlled_joints: Sequence[str],
                 mimic: Mapping[str, tuple[str, float, float]] | None = None,
                 aliases: Mapping[str, FrameAlias] | None = None,
                 base: str = "fixed", base_position=(0.0, 0.0, 0.0), base_yaw: float = 0.0,
                 base_velocity_limits: Sequence[float] | None = None):
        if base not in BASE_KINDS:
            raise KinematicsError(f"unknown base kind {base!r} (known: {', '.join(BASE_KINDS)})")
        root = {"fixed": None, "planar": pin.JointModelPlanar, "floating": pin.JointModelFreeFlyer}[base]
        try:
            self.model = (pin.buildModelFromUrdf(str(urdf_path)) if root is None
                          else pin.buildModelFromUrdf(str(urdf_path), root()))
        except (RuntimeError, ValueError) as exc:
            raise KinematicsError(f"cannot build a pinocchio model from {urdf_path}: {exc}") from None
        model = self.model
        self.base_kind = base
        self.base_dofs: tuple[str, ...] = BASE_DOFS[base]
        placement = pin.SE3(_rpy_matrix((0.0, 0.0, base_yaw)), np.asarray(base_position, float))
        if base == "fixed":
            # Put the base placement into the model so that data.oMf is in the world frame.
            for j in range(1, model.njoints):
                if model.parents[j] == 0:
                    model.jointPlacements[j] = placement * model.jointPlacements[j]
            for f in model.frames:
                if f.parentJoint == 0:
                    f.placement = placement * f.placement
        self.base_placement = placement

        self.aliases = dict(aliases or {})
        for alias, spec in self.aliases.items():
            if not model.existFrame(spec.parent_link):
                raise KinematicsError(f"frame alias {alias!r}: the URDF has no link {spec.parent_link!r}")
            parent = model.frames[model.getFrameId(spec.parent_link)]
            offset = pin.SE3(_rpy_matrix(spec.rpy), np.asarray(spec.xyz, float))
            model.addFrame(pin.Frame(f"robot/{alias}", parent.parentJoint, model.getFrameId(spec.parent_link),
                                     parent.placement * offset, pin.FrameType.OP_FRAME))
        self.data = model.createData()

        # 1-dof joints by name (everything the simulator sees as a movable joint); the root
        # joint of a moving base is handled apart (set_base_pose)
        self.joint_names: list[str] = []
        self._q_slot: dict[str, tuple[int, bool]] = {}  # name -> (idx_q, continuous)
        self._v_index: dict[str, int] = {}
        first = 1 if base == "fixed" else 2
        for j in range(first, model.njoints):
            jm = model.joints[j]
            if jm.nv != 1:
                raise KinematicsError(f"joint {model.names[j]!r} has {jm.nv} dof; only 1-dof joints are supported")
            name = model.names[j]
            self.joint_names.append(name)
            self._q_slot[name] = (jm.idx_q, jm.nq == 2)
            self._v_index[name] = jm.idx_v
        for k, name in enumerate(self.base_dofs):  # the root's velocity components
            self._v_index[name] = k

        self.mimic = dict(mimic or {})
        for name in controlled_joints:
            if name in self.base_dofs:
                raise KinematicsError(f"{name!r} names a base variable, not a joint")
        self.controlled_joints = list(self.base_dofs) + list(controlled_joints)
        for name in list(self.controlled_joints) + list(self.mimic) + [m[0] for m in self.mimic.values()]:
            if name not in self._v_index:
                raise KinematicsError(f"the URDF has no movable joint {name!r}")
        for name in self.mimic:
            if name in self.controlled_joints:
                raise KinematicsError(f"joint {name!r} is both controlled and a mimic")
        n = len(self.controlled_joints)
        self.n = n
        self._ctrl_v = np.array([self._v_index[j] for j in self.controlled_joints], dtype=int)
        # contiguous controlled velocities (the common case) are a slice: a view, not a copy
        v0 = int(self._ctrl_v[0]) if n else 0
        self._ctrl_slice = slice(v0, v0 + n) if n and np.array_equal(self._ctrl_v, np.arange(v0, v0 + n)) else None
        mimic_rows = []
        for name, (master, mult, _off) in self.mimic.items():
            if master not in self.controlled_joints:
                raise KinematicsError(f"mimic joint {name!r} follows {master!r}, which is not controlled")
            mimic_rows.append((self._v_index[name], self.controlled_joints.index(master), float(mult)))
        self._mimic_rows = mimic_rows
        self._S = np.zeros((model.nv, n))  # S of the module docstring
        self._S[self._ctrl_v, np.arange(n)] = 1.0
        for v_idx, k, mult in mimic_rows:
            self._S[v_idx, k] += mult

        lo, hi = model.lowerPositionLimit, model.upperPositionLimit
        nb = len(self.base_dofs)
        joints = self.controlled_joints[nb:]
        self.lower_limits = np.array([-np.inf] * nb + [lo[self._q_slot[j][0]] for j in joints])
        self.upper_limits = np.array([np.inf] * nb + [hi[self._q_slot[j][0]] for j in joints])
        for k, j in enumerate(joints, nb):
            if self._q_slot[j][1]:  # continuous: no position limit
                self.lower_limits[k], self.upper_limits[k] = -np.inf, np.inf
        base_limits = list(base_velocity_limits) if base_velocity_limits is not None else [10.0] * nb
        if len(base_limits) != nb:
            raise KinematicsError(f"a {base} base has {nb} velocity limits, not {len(base_limits)}")
        self.velocity_limits = np.array(base_limits + [model.velocityLimit[self._v_index[j]] for j in joints])

        self.q = pin.neutral(model)
        self._angle: dict[str, float] = {}  # continuous joints: the angle as given
        self.q_ctrl = np.zeros(n)  # controlled joint positions [rad or m]
        # per-step copies as one gather: the controlled joints that are not continuous
        # (k in q_ctrl, index in q); continuous ones are read from _angle
        plain = [(k, self._q_slot[j][0]) for k, j in enumerate(joints, nb) if not self._q_slot[j][1]]
        self._plain_k = np.array([k for k, _ in plain], dtype=int)
        self._plain_q = np.array([i for _, i in plain], dtype=int)
        self._continuous_ctrl = [(k, j) for k, j in enumerate(joints, nb) if self._q_slot[j][1]]
        # name orders that set_ordered_positions has seen: (positions in the order and q
        # slots of the joints that are not continuous, [(position, q slot, name)] of those
        # that are), or None (a repeated or unknown name)
        self._orders: dict[tuple, tuple | None] = {}
        self._oMf = self.data.oMf  # the frame placements (a view of data, bound once)
        self._frame_ids: dict[str, int] = {}
        self._updated = False
        self._com = None
        self._base_yaw: float | None = None
        if base != "fixed":
            self.set_base_pose(base_position, _rpy_matrix((0.0, 0.0, base_yaw)))

    # --- state ---------------------------------------------------------------------------

    def set_joint_positions(self, positions: Mapping[str, float]) -> None:
        """Set joint angles / displacements by URDF name (continuous joints: the angle)."""
        for name in positions:
            if name not in self._q_slot:
                raise KinematicsError(f"unknown joint {name!r}")
        self.set_ordered_positions(list(positions), list(positions.values()))

    def set_ordered_positions(self, names: Sequence[str], values: np.ndarray) -> None:
        """Faster variant of :meth:`set_joint_positions` for a fixed name order."""
        q = self.q
        key = tuple(names)
        order = self._orders.get(key, False)
        if order is False:  # first time this order: one scatter for the joints that are not continuous
            found = [self._q_slot.get(name) for name in names]
            order = None
            if len(set(key)) == len(key) and all(f is not None for f in found):
                plain = [(k, f[0]) for k, f in enumerate(found) if not f[1]]
                order = (np.array([k for k, _ in plain], dtype=int), np.array([i for _, i in plain], dtype=int),
                         [(k, f[0], name) for k, (name, f) in enumerate(zip(names, found)) if f[1]])
            if len(self._orders) < 64:  # a control loop uses one or two orders
                self._orders[key] = order
        if order is not None and hasattr(values, "__len__") and len(values) == len(key):
            pos, slots, continuous = order
            if not continuous:
                q[slots] = values  # the common case: a fixed order, one numpy call
            else:  # the plain joints in one call (a wheeled base's wheels are continuous)
                q[slots] = np.asarray(values)[pos]
                for k, idx, name in continuous:
                    value = values[k]
                    q[idx], q[idx + 1] = np.cos(value), np.sin(value)
                    self._angle[name] = float(value)
        else:
            for name, value in zip(names, values):
                idx, continuous = self._q_slot[name]
                if continuous:
                    q[idx], q[idx + 1] = np.cos(value), np.sin(value)
                    self._angle[name] = float(value)
                else:
                    q[idx] = value
        self._refresh()

    def _refresh(self) -> None:
        # a continuous joint keeps the angle it was given (unwrapped, as the simulator
        # reports it), so that its value does not jump by 2π at ±π
        self.q_ctrl[self._plain_k] = self.q[self._plain_q]
        for k, name in self._continuous_ctrl:
            self.q_ctrl[k] = self._angle.get(name, 0.0)
        if self.base_dofs:
            self.q_ctrl[:len(self.base_dofs)] = self._base_coordinates()
        pin.computeJointJacobians(self.model, self.data, self.q)  # also runs forward kinematics
        pin.updateFramePlacements(self.model, self.data)
        self._com = None
        self._updated = True

    # --- a moving base ------------------------------------------------------------------------

    def set_base_pose(self, position, rotation, *, refresh: bool = True) -> None:
        """Place a moving base: world position [m] and rotation (3 × 3) of the URDF root
        (a planar base keeps x, y and the yaw).  ``refresh=False`` defers the kinematics
        update to the next joint update (one forward pass per control step)."""
        if self.base_kind == "fixed":
            raise KinematicsError("a fixed base is placed once, in the constructor")
        R = np.asarray(rotation, float)
        if self.base_kind == "planar":
            yaw = math.atan2(R[1, 0], R[0, 0])
            self.q[:4] = (position[0], position[1], math.cos(yaw), math.sin(yaw))
            self._base_yaw = self._unwrapped(yaw)
        else:
            self.q[:3] = position
            self.q[3:7] = pin.Quaternion(R).coeffs()  # (x, y, z, w), pinocchio's order
            self._base_yaw = self._unwrapped(math.atan2(R[1, 0], R[0, 0]))
        if refresh:
            self._refresh()

    def _unwrapped(self, yaw: float) -> float:
        """The base yaw continued from the previous one (no jump of 2π at ±π)."""
        if self._base_yaw is None:
            return yaw
        return self._base_yaw + math.remainder(yaw - self._base_yaw, 2 * math.pi)

    def base_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """World position and rotation of the URDF root."""
        if self.base_kind == "fixed":
            return self.base_placement.translation.copy(), self.base_placement.rotation.copy()
        M = self.data.oMi[1]
        return M.translation.copy(), M.rotation.copy()

    def _base_coordinates(self) -> np.ndarray:
        """x, y, yaw (planar) or x, y, z, roll, pitch, yaw (floating) of the base."""
        if self.base_kind == "planar":
            return np.array([self.q[0], self.q[1], self._base_yaw])
        rpy = pin.rpy.matrixToRpy(pin.Quaternion(self.q[6], *self.q[3:6]).toRotationMatrix())
        return np.array([*self.q[:3], rpy[0], rpy[1], self._base_yaw])

    def integrate(self, qdot: np.ndarray, dt: float) -> None:
        """Move the configuration by the controlled velocities ``qdot`` for ``dt`` seconds
        (on the configuration space: ``pin.integrate``), as a perfect robot would."""
        v = self._S.dot(np.asarray(qdot, float)) * dt
        for k, name in self._continuous_ctrl:
            self._angle[name] = self._angle.get(name, 0.0) + float(qdot[k]) * dt
        for name, (master, mult, _off) in self.mimic.items():
            if self._q_slot[name][1]:
                self._angle[name] = self._angle.get(name, 0.0) + mult * float(qdot[self.controlled_joints.index(master)]) * dt
        self.q = pin.integrate(self.model, self.q, v)
        if self.base_kind == "planar":
            self._base_yaw = self._unwrapped(math.atan2(self.q[3], self.q[2]))
        elif self.base_kind == "floating":
            R = pin.Quaternion(self.q[6], *self.q[3:6]).toRotationMatrix()
            self._base_yaw = self._unwrapped(math.atan2(R[1, 0], R[0, 0]))
        self._refresh()

    def joint_positions(self) -> dict[str, float]:
        """All 1-dof joint values by URDF name (continuous joints as an angle)."""
        return {name: self._angle.get(name, 0.0) if continuous else float(self.q[idx])
                for name, (idx, continuous) in self._q_slot.items()}

    def variable_value(self, name: str) -> float:
        """The position of a controlled variable or joint: a base variable's world
        coordinate (module docstring) or a joint's value."""
        if name in self.base_dofs:
            return float(self._base_coordinates()[self.base_dofs.index(name)])
        return self.joint_positions()[name]

    # --- frames --------------------------------------------------------------------------

    def frame_id(self, name: str) -> int:
        """Frame id of ``robot/<alias>`` or of a URDF link/frame name."""
        fid = self._frame_ids.get(name)
        if fid is None:
            key = name if name.startswith("robot/") and self.model.existFrame(name) else name.removeprefix("robot/")
            if not self.model.existFrame(key):
                known = ", ".join(sorted(self.aliases))
                raise KinematicsError(f"the robot has no frame {name!r} (aliases: {known}; or a URDF link name)")
            fid = self._frame_ids[name] = self.model.getFrameId(key)
        return fid

    def frame_state(self, name: str) -> FrameState:
        """Pose and controlled-joint Jacobian of a robot frame at the last set configuration."""
        if not self._updated:
            raise KinematicsError("set the joint positions before asking for frames")
        if name == "robot/com":
            return self._com_state()
        fid = self.frame_id(name)
        T = self._oMf[fid].homogeneous  # a fresh 4 x 4 copy: one call instead of two copies
        J = pin.getFrameJacobian(self.model, self.data, fid, pin.LOCAL_WORLD_ALIGNED)
        return FrameState(T[:3, 3], T[:3, :3], self.reduce_jacobian(J), ZERO_TWIST)

    def _com_state(self) -> FrameState:
        if self._com is None:
            Jc = pin.jacobianCenterOfMass(self.model, self.data, False)  # on the current kinematics
            J = np.zeros((6, self.n))
            J[:3] = self.reduce_jacobian(Jc)
            self._com = FrameState(self.data.com[0].copy(), np.eye(3), J, ZERO_TWIST)
        return self._com

    def reduce_jacobian(self, J_full: np.ndarray) -> np.ndarray:
        """J_full · S: columns of the controlled joints, mimic joints folded into their master."""
        if self._mimic_rows:
            # one small product (~3x cheaper than gathering columns and adding the mimic
            # ones): each column has one or two non-zero terms, J[:, v(master)] + mult J[:, v(mimic)]
            return J_full.dot(self._S)
        if self._ctrl_slice is not None:
            return J_full[:, self._ctrl_slice]
        return J_full[:, self._ctrl_v]

