"""A robot loaded in a :class:`~sim.world.World`, driven by the controller's velocities.

Joints and links are always addressed by URDF *name* (never by PyBullet index order,
which differs from pinocchio's for most robots).  PyBullet keeps continuous joints as a
single angle (pinocchio uses (cos, sin)); fixed joints are links in PyBullet, so fixed
URDF joints such as ``panda_hand_joint`` can carry a force-torque sensor.

Bases (``PlatformModel.base_kind``):

* ``fixed``: loaded with a fixed base where the scene puts it;
* ``planar``: a wheeled base moves by its commanded twist through three virtual joints
  (prismatic x, prismatic y, continuous yaw; :func:`sim.urdf.derived_urdf`) driven by
  velocity motors whose force is the base's drive force: the base follows the command in
  free space and stops against walls and furniture, which it collides with (its contacts
  with the floor are switched off: the virtual joints carry it);
* ``floating``: the robot stands free on its feet (box feet from the knowledge base's
  footprints), spawned so that its soles touch the floor in its home posture; only its
  joints are commanded.  With ``joint_drive = position`` the joints follow position motors
  on the integrated velocity command (velocity motors let a standing humanoid sag and fall:
  measured with TALOS, whose stance ankle's velocity error grew until it fell).
"""
from __future__ import annotations

from typing import Dict, Iterable, Mapping, Optional, Sequence, Tuple

import numpy as np
from controller.frames import cross3
from .world import quiet_stdout as _quiet  # noqa: F401  (imports pybullet silently first)
import pybullet as p  # noqa: E402

from .platform import PlatformModel
from .urdf import VIRTUAL_BASE_JOINTS
from .world import World

__all__ = ["BulletRobot", "pose_matrix", "rpy_matrix"]


def rpy_matrix(rpy: Sequence[float]) -> np.ndarray:
    """URDF roll-pitch-yaw -> rotation matrix ``Rz(y) Ry(p) Rx(r)``."""
    return np.array(p.getMatrixFromQuaternion(p.getQuaternionFromEuler([float(a) for a in rpy]))
                    ).reshape(3, 3)


def pose_matrix(pos, quat) -> Tuple[np.ndarray, np.ndarray]:
    return np.asarray(pos, float).copy(), np.array(p.getMatrixFromQuaternion(quat)).reshape(3, 3)


class BulletRobot:
    """A robot from a :class:`~sim.platform.PlatformModel` (see the module docstring).

    Parameters
    ----------
    world:
        The :class:`~sim.world.World` to load into.
    description:
        The platform model (URDF, joints, frames, gripper, base kind...).
    base_position, base_yaw:
        Where the base link (URDF root) starts [m, rad]; a floating base is lifted so that
        its soles touch the floor.

    After loading, the robot is at ``description.home`` with every non-controlled joint
    held by position control and the controlled joints commanded to zero velocity; finger
    friction is the gripper's; the wrist F/T sensor (if any) is enabled.
    """

    #: position drive: how far [rad or m] a joint target may run ahead of the measured value
    POSITION_LEAD = 0.05

    def __init__(self, world: World, description: PlatformModel, *,
                 base_position: Sequence[float] = (0.0, 0.0, 0.0), base_yaw: float = 0.0) -> None:
        self.world = world
        self.description = d = description
        self._cid = cid = world.client
        self.base_kind = d.base_kind
        pos = [float(v) for v in base_position]
        orn = p.getQuaternionFromEuler([0.0, 0.0, float(base_yaw)])
        path = d.bullet_urdf()
        if d.base_kind == "planar":  # the virtual joints carry the base from the world origin
            self.id: int = world.load_urdf(path, fixed_base=True, flags=p.URDF_USE_INERTIA_FROM_FILE)
        else:
            self.id = world.load_urdf(path, position=pos, orientation=orn, fixed_base=d.base_kind == "fixed",
                                      flags=p.URDF_USE_INERTIA_FROM_FILE)

        self.joint_index: Dict[str, int] = {}      # every URDF joint (fixed included)
        self.link_index: Dict[str, int] = {}       # child link name -> index (base -> -1)
        self.joint_type: Dict[str, int] = {}
        self.joint_limits: Dict[str, Tuple[float, float]] = {}
        self.urdf_effort: Dict[str, float] = {}
        base_name = p.getBodyInfo(self.id, physicsClientId=cid)[0].decode()
        self.link_index[base_name] = -1
        for i in range(p.getNumJoints(self.id, physicsClientId=cid)):
            info = p.getJointInfo(self.id, i, physicsClientId=cid)
            jname, lname = info[1].decode(), info[12].decode()
            self.joint_index[jname] = i
            self.link_index[lname] = i
            self.joint_type[jname] = info[2]
            self.joint_limits[jname] = (float(info[8]), float(info[9]))
            self.urdf_effort[jname] = float(info[10])
        virtual = VIRTUAL_BASE_JOINTS if d.base_kind == "planar" else ()
        self.movable_joints: Tuple[str, ...] = tuple(
            n for n, t in self.joint_type.items() if t != p.JOINT_FIXED and n not in virtual)
        missing = [j for j in (*d.controlled_joints, *d.mimic, *d.home) if j not in self.joint_index]
        if missing:
            raise ValueError(f"{d.name}: joints not in the URDF: {missing}")
        for alias, frame in d.frames.items():
            if frame.parent_link not in self.link_index:
                raise ValueError(f"{d.name}: frame {alias!r} parent link {frame.parent_link!r} not in the URDF")

        # mimic followers per master
        self._followers: Dict[str, list] = {}
        for j, (master, mult, off) in d.mimic.items():
            self._followers.setdefault(master, []).append((j, float(mult), float(off)))

        # F/T sensor
        self._ft_index: Optional[int] = None
        self._bias = np.zeros(6)
        if d.ft_sensor_joint is not None:
            self._ft_index = self.joint_index[d.ft_sensor_joint]
            p.enableJointForceTorqueSensor(self.id, self._ft_index, True, physicsClientId=cid)
            info = p.getDynamicsInfo(self.id, self._ft_index, physicsClientId=cid)
            # reaction torque is reported about the child link's inertial-frame origin
            # (local inertial position; the inertial orientation is identity for the
            # hand links of panda and pr2, so the reported axes are the link axes)
            self._ft_com = np.asarray(info[3], float)
            # the hand: the sensor's child link and everything beyond it
            parents = {j: p.getJointInfo(self.id, j, physicsClientId=cid)[16]
                       for j in range(p.getNumJoints(self.id, physicsClientId=cid))}
            # (and every other hand beyond its own hand joint: what both wrists' sensors
            # measure together, a tool held in two hands)
            hand = {self._ft_index} | {self.joint_index[g.hand_joint] for g in d.other_grippers if g.hand_joint}
            changed = True
            while changed:
                changed = False
                for j, parent in parents.items():
                    if parent in hand and j not in hand:
                        hand.add(j)
                        changed = True
            self._hand_links = frozenset(hand)

        # PyBullet gives links without <inertial> a mass of 1 kg (pr2 has ~40 such frame
        # links, e.g. r_gripper_tool_frame); pinocchio treats them as massless.  Make them
        # negligible (1 g) so the dynamics and the wrist F/T reading are not distorted.
        from .urdf import Urdf

        self.massless_links = Urdf.read(d.urdf).links_without_inertial
        for lname in self.massless_links:
            li = self.link_index.get(lname)
            if li is not None:
                p.changeDynamics(self.id, li, mass=1e-3, localInertiaDiagonal=[1e-7] * 3,
                                 physicsClientId=cid)

        # the grippers by hand ('' robot/tool's, 'left_' a second hand's) and by master joint
        self._pads = {g.hand: ([self.link_index[n] for n in g.left_links], [self.link_index[n] for n in g.right_links])
                      for g in d.grippers}
        self._gripper_of = {j: g for g in d.grippers for j in g.joints}
        self._gripper_masters = frozenset(self._gripper_of)
        self._squeezing = frozenset(j for g in d.grippers for j in g.squeezing_followers)
        for g in d.grippers:
            self.set_finger_friction(g.friction, hand=g.hand)

        for lname in d.collision_free_links:  # safety volumes: no contacts
            p.setCollisionFilterGroupMask(self.id, self.link_index[lname], 0, 0, physicsClientId=cid)
        self._virtual = [self.joint_index[j] for j in virtual]
        if d.base_kind == "planar":
            # the virtual joints carry the base: no contact with the floor (it would brake it)
            for li in range(-1, p.getNumJoints(self.id, physicsClientId=cid)):
                if world.plane_id is not None:
                    p.setCollisionFilterPair(self.id, world.plane_id, li, -1, 0, physicsClientId=cid)
            for j, v in zip(self._virtual, (pos[0], pos[1], float(base_yaw))):
                p.resetJointState(self.id, j, v, 0.0, physicsClientId=cid)
        self._targets: Dict[str, float] = {}  # position drive: the integrated commands
        self.reset_joints(d.home)
        if d.base_kind == "floating":
            self.place_on_floor(pos[:2], float(base_yaw))
        self.hold_posture()
        self.command(np.zeros(len(d.base_dofs) + len(d.controlled_joints)))

    # ------------------------------------------------------------------ joints
    def _idx(self, name: str) -> int:
        try:
            return self.joint_index[name]
        except KeyError:
            raise KeyError(f"{self.description.name}: unknown joint {name!r}") from None

    def force_limit(self, joint: str) -> float:
        """Motor force/torque limit [N or Nm] used for ``joint``."""
        lim = self.description.joint_force_limits.get(joint)
        return float(lim) if lim is not None else self.urdf_effort[joint]

    def reset_joints(self, values: Mapping[str, float]) -> None:
        """Teleport joints to ``{name: value}`` (zero velocity).  Mimic followers of any
        master in ``values`` are set too unless given explicitly."""
        vals = self.description.with_mimic(values)
        for name, v in vals.items():
            p.resetJointState(self.id, self._idx(name), float(v), 0.0, physicsClientId=self._cid)

    def joint_positions(self, names: Iterable[str]) -> np.ndarray:
        """Joint positions [rad or m] in the order of ``names`` (continuous joints: the angle)."""
        return np.array([p.getJointState(self.id, self._idx(n), physicsClientId=self._cid)[0]
                         for n in names])

    def joint_velocities(self, names: Iterable[str]) -> np.ndarray:
        """Joint velocities [rad/s or m/s] in the order of ``names``."""
        return np.array([p.getJointState(self.id, self._idx(n), physicsClientId=self._cid)[1]
                         for n in names])

    def joint_values(self, names: Optional[Iterable[str]] = None) -> Dict[str, float]:
        """``{name: position}`` for ``names`` (default: all movable joints)."""
        names = tuple(self.movable_joints if names is None else names)
        return dict(zip(names, self.joint_positions(names).tolist()))

    def command_velocities(self, names: Sequence[str], velocities: Sequence[float]) -> None:
        """Velocity-control ``names`` at ``velocities`` [rad/s or m/s] with the
        description's force limits.  The command stays active until replaced.

        Mimic followers of a commanded master track ``multiplier * q_master + offset``
        with a position motor (target velocity ``multiplier * v_master``), so they cannot
        drift away from the master.
        """
        velocities = np.asarray(velocities, float).reshape(-1)
        if len(velocities) != len(names):
            raise ValueError(f"{len(names)} joint names but {len(velocities)} velocities")
        cid = self._cid
        for name, v in zip(names, velocities):
            target = float(v)
            if name in self._gripper_masters:
                target = self._squeeze_target(name, target)
            p.setJointMotorControl2(self.id, self._idx(name), p.VELOCITY_CONTROL,
                                    targetVelocity=target, force=self.force_limit(name),
                                    physicsClientId=cid)
            for follower, mult, off in self._followers.get(name, ()):
                if follower in self._squeezing:
                    # the opposite finger gets the master's velocity motor and force, so
                    # that both pads press equally (GripperModel.squeezing_followers)
                    p.setJointMotorControl2(self.id, self._idx(follower), p.VELOCITY_CONTROL,
                                            targetVelocity=mult * target, force=self.force_limit(name),
                                            physicsClientId=cid)
                    continue
                qm = p.getJointState(self.id, self._idx(name), physicsClientId=cid)[0]
                p.setJointMotorControl2(self.id, self._idx(follower), p.POSITION_CONTROL,
                                        targetPosition=mult * qm + off,
                                        targetVelocity=mult * float(v),
                                        force=self.force_limit(follower),
                                        positionGain=0.3, velocityGain=1.0,
                                        physicsClientId=cid)

    def command(self, qdot: Sequence[float], dt: Optional[float] = None) -> None:
        """Command the controller's variables: the base velocities (``base_dofs``, in the
        base frame) and the controlled joints' velocities, in that order.

        A planar base's twist (v_x, v_y, ω) becomes the virtual joints' rates
        ẋ = c v_x − s v_y, ẏ = s v_x + c v_y, θ̇ = ω; a floating base is not commanded (it
        moves through its feet).  Joints follow velocity motors, or with the position drive
        position motors on the integrated command over the control period ``dt`` (kept
        within :attr:`POSITION_LEAD` of the measured value); the gripper always has velocity
        motors (it squeezes)."""
        d = self.description
        qdot = np.asarray(qdot, float).reshape(-1)
        nb = len(d.base_dofs)
        if len(qdot) != nb + len(d.controlled_joints):
            raise ValueError(f"{nb + len(d.controlled_joints)} controller variables but {len(qdot)} velocities")
        cid = self._cid
        if d.base_kind == "planar":
            yaw = p.getJointState(self.id, self._virtual[2], physicsClientId=cid)[0]
            c, s_ = np.cos(yaw), np.sin(yaw)
            vx, vy, w = qdot[:3]
            p.setJointMotorControlArray(self.id, self._virtual, p.VELOCITY_CONTROL,
                                        targetVelocities=[c * vx - s_ * vy, s_ * vx + c * vy, w],
                                        forces=[d.drive_force] * 3, physicsClientId=cid)
        joints, v = d.controlled_joints, qdot[nb:]
        if d.joint_drive == "position":
            by_velocity = [k for k, j in enumerate(joints) if j in self._gripper_masters]
            dt = self.world.time_step if dt is None else float(dt)  # the control period
            for k, name in enumerate(joints):
                if k in by_velocity:
                    continue
                idx = self._idx(name)
                q = p.getJointState(self.id, idx, physicsClientId=cid)[0]
                target = self._targets.get(name, q) + float(v[k]) * dt
                target = min(max(target, q - self.POSITION_LEAD), q + self.POSITION_LEAD)
                self._targets[name] = target
                p.setJointMotorControl2(self.id, idx, p.POSITION_CONTROL, targetPosition=target,
                                        targetVelocity=float(v[k]), force=self.force_limit(name),
                                        positionGain=0.1, velocityGain=1.0, physicsClientId=cid)
            self.command_velocities([joints[k] for k in by_velocity], v[by_velocity])
        else:
            self.command_velocities(joints, v)

    def base_state(self) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The base link's world position [m], rotation, and twist (v, ω) in the base frame
        [m/s, rad/s] (the controller's base variables are its components)."""
        cid = self._cid
        if self.base_kind == "planar":
            (x, vx_w), (y, vy_w), (yaw, w) = ((s[0], s[1]) for s in
                                              p.getJointStates(self.id, self._virtual, physicsClientId=cid))
            c, s_ = np.cos(yaw), np.sin(yaw)
            P, R = self.link_pose(self.description.base_link)
            return P, R, np.array([c * vx_w + s_ * vy_w, -s_ * vx_w + c * vy_w, 0.0, 0.0, 0.0, w])
        P, R, v, w = _link_state(self.id, self.link_index[self.description.base_link], cid)
        return P, R, np.concatenate([R.T @ v, R.T @ w])

    def base_yaw(self) -> float:
        R = self.base_state()[1]
        return float(np.arctan2(R[1, 0], R[0, 0]))

    def place_on_floor(self, xy: Sequence[float], yaw: float, clearance: float = 1e-4) -> None:
        """Put a floating base's link at ``xy``, level, turned by ``yaw``, at the height where
        its lowest sole (or link) touches the floor, at rest."""
        cid = self._cid
        orn = p.getQuaternionFromEuler([0.0, 0.0, float(yaw)])
        _set_base_link_pose(self.id, [xy[0], xy[1], 0.0], orn, cid)
        p.resetBaseVelocity(self.id, [0, 0, 0], [0, 0, 0], physicsClientId=cid)
        if any(a in self.description.frames for a in ("left_sole", "right_sole")):
            lowest = min(self.frame_pose(a)[0][2] for a in ("left_sole", "right_sole") if a in self.description.frames)
        else:
            lowest = min(p.getAABB(self.id, li, physicsClientId=cid)[0][2]
                         for li in range(-1, p.getNumJoints(self.id, physicsClientId=cid)))
        _set_base_link_pose(self.id, [xy[0], xy[1], clearance - lowest], orn, cid)

    def _squeeze_target(self, name: str, v: float) -> float:
        """Target speed for a gripper master (see ``GripperModel.squeeze_speed``)."""
        g = self._gripper_of[name]
        sign = 1.0 if g.closed_position > g.open_position else -1.0
        closing = v * sign
        if closing <= 0.0:
            return v
        qd = p.getJointState(self.id, self._idx(name), physicsClientId=self._cid)[1]
        if abs(qd) > 0.5 * abs(v):
            return v
        for li in (li for pads in self._pads[g.hand] for li in pads):
            for c in p.getContactPoints(bodyA=self.id, linkIndexA=li, physicsClientId=self._cid):
                if c[2] != self.id and c[9] > 0.05:
                    return sign * max(abs(v), g.squeeze_speed)
        return v

    def hold_posture(self, names: Optional[Iterable[str]] = None,
                     targets: Optional[Mapping[str, float]] = None) -> None:
        """Position-control joints the controller does not drive.

        ``names`` defaults to every movable joint that is neither controlled nor a mimic
        follower.  Targets default to ``description.home`` where given, else the current
        position.
        """
        d = self.description
        if names is None:
            skip = set(d.controlled_joints) | set(d.mimic)
            names = [n for n in self.movable_joints if n not in skip]
        targets = dict(targets or {})
        for n in names:
            if n in targets:
                t = targets[n]
            elif n in d.home:
                t = d.home[n]
            else:
                t = p.getJointState(self.id, self._idx(n), physicsClientId=self._cid)[0]
            p.setJointMotorControl2(self.id, self._idx(n), p.POSITION_CONTROL,
                                    targetPosition=float(t), targetVelocity=0.0,
                                    force=self.force_limit(n), physicsClientId=self._cid)

    # ------------------------------------------------------------------ kinematics
    def link_pose(self, link: str) -> Tuple[np.ndarray, np.ndarray]:
        """World pose ``(position (3,), R (3,3))`` of a URDF link frame (not its inertial frame)."""
        try:
            li = self.link_index[link]
        except KeyError:
            raise KeyError(f"{self.description.name}: unknown link {link!r}") from None
        return _link_pose(self.id, li, self._cid)

    def link_velocity(self, link: str) -> Tuple[np.ndarray, np.ndarray]:
        """World linear velocity of the link frame origin [m/s] and angular velocity [rad/s]."""
        li = self.link_index[link]
        return _link_state(self.id, li, self._cid)[2:]

    def frame_pose(self, alias: str) -> Tuple[np.ndarray, np.ndarray]:
        """World pose of a generic frame of the platform (``tool``, ``hand``, ...)."""
        try:
            frame = self.description.frames[alias]
        except KeyError:
            raise KeyError(f"{self.description.name}: unknown frame alias {alias!r}; "
                           f"known: {sorted(self.description.frames)}") from None
        P, R = self.link_pose(frame.parent_link)
        return P + R @ np.asarray(frame.xyz, float), R @ rpy_matrix(frame.rpy)

    def gripper_width(self, hand: str = "") -> float:
        """Current ``finger_left``-``finger_right`` distance [m] (of the hand with that
        frame prefix: ``left_`` for robot/left_tool's)."""
        return float(np.linalg.norm(self.frame_pose(f"{hand}finger_left")[0] - self.frame_pose(f"{hand}finger_right")[0]))

    # ------------------------------------------------------------------ sensing
    def raw_wrench_world(self) -> np.ndarray:
        """Un-tared :meth:`wrench_world` (includes the hand's weight and inertia)."""
        if self._ft_index is None:
            raise RuntimeError(f"{self.description.name} has no force-torque sensor")
        cid = self._cid
        r = np.asarray(p.getJointState(self.id, self._ft_index, physicsClientId=cid)[2], float)
        # PyBullet: the force the parent (arm) exerts on the child (hand) subtree, in the
        # child link frame, torque about the child's inertial-frame origin (measured).
        # The quasi-static wrench of the environment (+ gravity) on the hand is its negative.
        f_l = -r[:3]
        t_com = -r[3:]
        t_o = t_com + cross3(self._ft_com, f_l)  # about the link (sensor) frame origin
        _, R = _link_pose(self.id, self._ft_index, cid)
        return np.concatenate([R @ f_l, R @ t_o])

    def wrench_world(self) -> np.ndarray:
        """Wrist wrench ``(fx, fy, fz, tx, ty, tz)`` [N, Nm] in WORLD axes, minus the
        :meth:`tare` bias.

        Sign: it is the wrench the environment applies to the hand (everything beyond the
        sensor joint), torque about the sensor frame origin (the child link frame of
        ``ft_sensor_joint``).  Before taring it includes the hand's weight (about -7.5 N
        along world z for the panda, -13.4 N for the pr2 hand).  While the robot pulls a
        drawer open, the drawer's resistance appears as a force pointing back toward the
        chest (measured: -7.4 N (panda) / -8.05 N (pr2) along the opening direction for an
        8 N resistance).
        """
        return self.raw_wrench_world() - self._bias

    def contact_wrench_world(self) -> np.ndarray:
        """Wrench ``(fx, fy, fz, tx, ty, tz)`` [N, Nm] that contacts with other bodies apply
        to the hand (the sensor's child link and every link beyond it), torque about the
        sensor frame origin, in WORLD axes.  On a robot with a second driven hand its
        links count too: the reading is the sum of both wrists' sensors, as a tool held in
        both hands is felt.

        This is what an ideal wrist force-torque sensor reads once the hand's own weight and
        inertia are compensated: no tare is needed, and a hand that rotates does not see
        its weight move between axes.  It is summed from the contact points of the last
        step, so forces internal to the hand (a gripper squeezing) cancel.  During a drawer
        pull it agrees with the joint reaction of :meth:`wrench_world` to ~0.5 N (measured
        on panda and pr2).
        """
        if self._ft_index is None:
            raise RuntimeError(f"{self.description.name} has no force-torque sensor")
        cid = self._cid
        origin, _ = _link_pose(self.id, self._ft_index, cid)
        F = np.zeros(3)
        T = np.zeros(3)
        for c in p.getContactPoints(bodyA=self.id, physicsClientId=cid):
            if c[3] not in self._hand_links or c[2] == self.id:
                continue
            # force on A: normal force along contactNormalOnB (points from B to A), plus the
            # two friction components along their directions
            f = (c[9] * np.asarray(c[7]) + c[10] * np.asarray(c[11]) + c[12] * np.asarray(c[13]))
            F += f
            T += cross3(np.asarray(c[5]) - origin, f)
        return np.concatenate([F, T])

    def tare(self) -> np.ndarray:
        """Store the current raw reading as bias (call at rest); returns the bias."""
        self._bias = self.raw_wrench_world()
        return self._bias.copy()

    def finger_contacts(self, body_id: Optional[int] = None, link_index: Optional[int] = None,
                        hand: str = "") -> Dict[str, float]:
        """Summed contact normal force [N] of each finger of ``hand``'s gripper (its frame
        prefix: '' for robot/tool's) on ``body_id`` (optionally one link), or on any body
        but the robot itself when ``body_id`` is None.

        Uses the contact points of the last simulation step.
        """
        out = {}
        left, right = self._pads[hand]
        for key, links in (("finger_left", left), ("finger_right", right)):
            total = 0.0
            for li in links:
                kw = dict(bodyA=self.id, linkIndexA=li, physicsClientId=self._cid)
                if body_id is not None:
                    kw["bodyB"] = int(body_id)
                    if link_index is not None:
                        kw["linkIndexB"] = int(link_index)
                for c in p.getContactPoints(**kw):
                    if c[2] != self.id:
                        total += float(c[9])
            out[key] = total
        return out

    def link_contact_force(self, link: str) -> float:
        """Sum of the contact normal forces [N] on the robot link ``link`` from anything but
        the robot itself (the contact points of the last simulation step)."""
        li = self.link_index[link]
        return float(sum(c[9] for c in p.getContactPoints(bodyA=self.id, linkIndexA=li, physicsClientId=self._cid)
                         if c[2] != self.id))

    def contact_force(self, body_id: int) -> float:
        """Sum of contact normal forces [N] between any robot link and ``body_id``."""
        return float(sum(c[9] for c in p.getContactPoints(bodyA=self.id, bodyB=int(body_id),
                                                          physicsClientId=self._cid)))

    def set_finger_friction(self, mu: float, hand: str = "") -> None:
        """Lateral friction coefficient of the finger links of ``hand``'s gripper (PyBullet
        multiplies it with the other body's coefficient); also sets the pads' contact
        stiffness and damping."""
        g = next(g for g in self.description.grippers if g.hand == hand)
        for li in (li for pads in self._pads[hand] for li in pads):
            p.changeDynamics(self.id, li, lateralFriction=float(mu), contactStiffness=g.pad_stiffness,
                             contactDamping=g.pad_damping, physicsClientId=self._cid)


# ---------------------------------------------------------------------- helpers
def _set_base_link_pose(body: int, position, quaternion, cid: int) -> None:
    """Place the base *link* frame (PyBullet's reset places the base's inertial frame, which
    the URDF's inertia may tilt: 7° for TALOS' pelvis)."""
    lpos, lorn = p.getDynamicsInfo(body, -1, physicsClientId=cid)[3:5]
    wpos, worn = p.multiplyTransforms(position, quaternion, lpos, lorn)
    p.resetBasePositionAndOrientation(body, wpos, worn, physicsClientId=cid)


def _base_link_pose(body: int, cid: int) -> Tuple[np.ndarray, np.ndarray]:
    pos, orn = p.getBasePositionAndOrientation(body, physicsClientId=cid)  # inertial frame
    lpos, lorn = p.getDynamicsInfo(body, -1, physicsClientId=cid)[3:5]
    ipos, iorn = p.invertTransform(lpos, lorn)
    wpos, worn = p.multiplyTransforms(pos, orn, ipos, iorn)
    return pose_matrix(wpos, worn)


def _link_pose(body: int, li: int, cid: int) -> Tuple[np.ndarray, np.ndarray]:
    if li == -1:
        return _base_link_pose(body, cid)
    s = p.getLinkState(body, li, computeForwardKinematics=1, physicsClientId=cid)
    return pose_matrix(s[4], s[5])


def _link_state(body: int, li: int, cid: int):
    """(pos, R, v, w) of a link frame in world; v is the velocity of the link frame origin."""
    if li == -1:
        P, R = _base_link_pose(body, cid)
        lin, ang = p.getBaseVelocity(body, physicsClientId=cid)
        com = np.asarray(p.getBasePositionAndOrientation(body, physicsClientId=cid)[0])
        w = np.asarray(ang, float)
        return P, R, np.asarray(lin, float) + cross3(w, P - com), w
    s = p.getLinkState(body, li, computeLinkVelocity=1, computeForwardKinematics=1,
                       physicsClientId=cid)
    P, R = pose_matrix(s[4], s[5])
    com = np.asarray(s[0], float)
    w = np.asarray(s[7], float)
    v = np.asarray(s[6], float) + cross3(w, P - com)  # getLinkState gives the COM velocity
    return P, R, v, w
