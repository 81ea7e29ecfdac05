"""Robot kinematics for the controller (pinocchio).

The controller's variables are the velocities of the *controlled* joints of a robot
description (an arm and the master joint of its gripper, say).  Every other joint of the
URDF is held where the simulation keeps it; *mimic* joints (a parallel gripper's second
finger) follow their master, so their effect is folded into the master's Jacobian column:

    v_full = S · q̇_ctrl,   S[v(master), k] = 1,   S[v(mimic), k] = multiplier,

and every frame Jacobian handed to the expressions is J_ctrl = J_full · S (6 × n_ctrl,
LOCAL_WORLD_ALIGNED, see :mod:`controller.frames`).

Joints are mapped to the simulator by URDF name, never by order; continuous joints are one
angle outside and (cos, sin) inside pinocchio.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np
import pinocchio as pin

from controller.frames import ZERO_TWIST, FrameState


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


class RobotKinematics:
    """A fixed-base pinocchio model placed in the world, seen through its controlled joints.

    ``base_position`` / ``base_yaw`` place the URDF root in the world.  ``aliases`` adds
    generic frames (``tool``, ``finger_left``, ...) that programs name as ``robot/<alias>``.
    """

    def __init__(self, urdf_path: str, *, controlled_joints: Sequence[str],
                 mimic: Mapping[str, tuple[str, float, float]] | None = None,
                 aliases: Mapping[str, FrameAlias] | None = None,
                 base_position=(0.0, 0.0, 0.0), base_yaw: float = 0.0):
        try:
            self.model = pin.buildModelFromUrdf(str(urdf_path))
        except (RuntimeError, ValueError) as exc:
            raise KinematicsError(f"cannot build a pinocchio model from {urdf_path}: {exc}") from None
        model = self.model
        base = pin.SE3(_rpy_matrix((0.0, 0.0, base_yaw)), np.asarray(base_position, float))
        # Put the base placement into the model so that data.oMf is in the world frame.
        for j in range(1, model.njoints):
            if model.parents[j] == 0:
                model.jointPlacements[j] = base * model.jointPlacements[j]
        for f in model.frames:
            if f.parentJoint == 0:
                f.placement = base * f.placement
        self.base_placement = base

        self.aliases = dict(aliases or {})
        for alias, spec in self.aliases.items():
            if not model.existFrame(spec.parent_link):
                raise KinematicsError(f"frame alias {alias!r}: the URDF has no link {spec.parent_link!r}")
            parent = model.frames[model.getFrameId(spec.parent_link)]
            offset = pin.SE3(_rpy_matrix(spec.rpy), np.asarray(spec.xyz, float))
            model.addFrame(pin.Frame(f"robot/{alias}", parent.parentJoint, model.getFrameId(spec.parent_link),
                                     parent.placement * offset, pin.FrameType.OP_FRAME))
        self.data = model.createData()

        # 1-dof joints by name (everything the simulator sees as a movable joint)
        self.joint_names: list[str] = []
        self._q_slot: dict[str, tuple[int, bool]] = {}  # name -> (idx_q, continuous)
        self._v_index: dict[str, int] = {}
        for j in range(1, model.njoints):
            jm = model.joints[j]
            if jm.nv != 1:
                raise KinematicsError(f"joint {model.names[j]!r} has {jm.nv} dof; only 1-dof joints are supported")
            name = model.names[j]
            self.joint_names.append(name)
            self._q_slot[name] = (jm.idx_q, jm.nq == 2)
            self._v_index[name] = jm.idx_v

        self.mimic = dict(mimic or {})
        self.controlled_joints = list(controlled_joints)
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
        self.lower_limits = np.array([lo[self._q_slot[j][0]] for j in self.controlled_joints])
        self.upper_limits = np.array([hi[self._q_slot[j][0]] for j in self.controlled_joints])
        for k, j in enumerate(self.controlled_joints):
            if self._q_slot[j][1]:  # continuous: no position limit
                self.lower_limits[k], self.upper_limits[k] = -np.inf, np.inf
        self.velocity_limits = np.array([model.velocityLimit[self._v_index[j]] for j in self.controlled_joints])

        self.q = pin.neutral(model)
        self._angle: dict[str, float] = {}  # continuous joints: the angle as given
        self.q_ctrl = np.zeros(n)  # controlled joint positions [rad or m]
        # per-step copies as one gather: the controlled joints that are not continuous
        # (k in q_ctrl, index in q); continuous ones are read from _angle
        plain = [(k, self._q_slot[j][0]) for k, j in enumerate(self.controlled_joints) if not self._q_slot[j][1]]
        self._plain_k = np.array([k for k, _ in plain], dtype=int)
        self._plain_q = np.array([i for _, i in plain], dtype=int)
        self._continuous_ctrl = [(k, j) for k, j in enumerate(self.controlled_joints) if self._q_slot[j][1]]
        # q slots of a name order that set_ordered_positions has seen with no continuous joint
        self._plain_orders: dict[tuple, np.ndarray | None] = {}
        self._oMf = self.data.oMf  # the frame placements (a view of data, bound once)
        self._frame_ids: dict[str, int] = {}
        self._updated = False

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
        slots = self._plain_orders.get(key, False)
        if slots is False:  # first time this order: one scatter if no joint is continuous
            found = [self._q_slot.get(name) for name in names]
            slots = None if len(set(key)) < len(key) or any(f is None or f[1] for f in found) \
                else np.array([f[0] for f in found], dtype=int)
            if len(self._plain_orders) < 64:  # a control loop uses one or two orders
                self._plain_orders[key] = slots
        if slots is not None and hasattr(values, "__len__") and len(values) == len(slots):
            q[slots] = values  # the control loop's case: a fixed order, one numpy call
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
        pin.computeJointJacobians(self.model, self.data, self.q)  # also runs forward kinematics
        pin.updateFramePlacements(self.model, self.data)
        self._updated = True

    def joint_positions(self) -> dict[str, float]:
        """All 1-dof joint values by URDF name (continuous joints as an angle)."""
        return {name: self._angle.get(name, 0.0) if continuous else float(self.q[idx])
                for name, (idx, continuous) in self._q_slot.items()}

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
        fid = self.frame_id(name)
        T = self._oMf[fid].homogeneous  # a fresh 4 x 4 copy: one call instead of two copies
        J = pin.getFrameJacobian(self.model, self.data, fid, pin.LOCAL_WORLD_ALIGNED)
        return FrameState(T[:3, 3], T[:3, :3], self.reduce_jacobian(J), ZERO_TWIST)

    def reduce_jacobian(self, J_full: np.ndarray) -> np.ndarray:
        """J_full · S: columns of the controlled joints, mimic joints folded into their master."""
        if self._mimic_rows:
            # one small product (~3x cheaper than gathering columns and adding the mimic
            # ones): each column has one or two non-zero terms, J[:, v(master)] + mult J[:, v(mimic)]
            return J_full.dot(self._S)
        if self._ctrl_slice is not None:
            return J_full[:, self._ctrl_slice]
        return J_full[:, self._ctrl_v]

