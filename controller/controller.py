"""The velocity-resolved task controller: one step per control period.

Per step: kinematics (set by the caller from the measured joints), then the value, Jacobian
and feed-forward rate of every expression the active task uses, the behaviours' rows, the
strict hierarchy safety ≻ primary ≻ auxiliary (:mod:`controller.qp`), and the monitors.

A failed or infeasible solve never raises out of :meth:`TaskController.step`: it commands
zero velocity and reports the event ``fault``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, Mapping, Sequence

import numpy as np

from controller import behaviours as bh
from controller import language as lang
from controller.frames import ZERO_TWIST, FrameState, cross3
from controller.batch import BatchEvaluator, specs_from_program
from controller.geometry import (EXPRESSIONS, ExpressionValue, WorldLine, WorldPlane, frame_vectors_in_world,
                                 local_skews)
from controller.kinematics import KinematicsError, RobotKinematics
from controller.monitors import Comparison, CompositeRuntime, MonitorRuntime
from controller.qp import HierarchicalQP, Level, QPError

_EQUALITY_BEHAVIOURS = ("positioning", "compliant_positioning", "move_toward", "physical_interaction")

ObjectFrameSource = Callable[[str], tuple]
"""``"<object>/<link>" -> (position (3,), rotation (3,3), linear velocity (3,), angular velocity (3,))``
in the world; raises KeyError for an unknown object or link."""


@dataclass
class StepResult:
    qdot: np.ndarray  # commanded controlled-joint velocities
    events: list[str]  # events raised by the monitors (and ``fault``), in monitor order
    fault: str | None = None
    slacks: list[np.ndarray] = field(default_factory=list)
    truncated_at: int | None = None  # first soft level the QP could not fit (kept the higher ones)
    slack_levels: tuple = ()  # the level name of each entry of ``slacks``

    @property
    def residuals(self) -> dict[str, float]:
        """Level name -> norm of its optimal slack (how far it is from being met)."""
        return {name: float(np.linalg.norm(sl)) for name, sl in zip(self.slack_levels, self.slacks)}


@dataclass
class _Row:
    name: str  # constraint name, with [joint] for expanded joint constraints
    level: str
    expression: str  # expression key in the step cache
    behaviour: bh.Behaviour
    weight: float
    singular_values: tuple = ()  # cone tips of an equality row's expression (faded there)
    cone_radius: float = 0.0
    joint: int | None = None  # the controlled variable a joint expression reads (y = q[joint])

    def effective_weight(self, y: float) -> float:
        """The weight, faded as (d/r)² within r of a cone tip: there the gradient's direction
        is undefined and flips from step to step; a full-weight row would make the QP chatter."""
        if not self.singular_values:
            return self.weight
        d = min(abs(y - s) for s in self.singular_values)
        return self.weight if d >= self.cone_radius else self.weight * (d / self.cone_radius) ** 2


@dataclass
class _JointBlock:
    """A ``joint: "*"`` constraint on many joints, evaluated as arrays (no per-joint objects).

    positioning: J q̇ = K (y_d − q);  position_limit: K (lo − q) ≤ q̇ ≤ K (hi − q);
    velocity_limit: lo ≤ q̇ ≤ hi (rows of the identity).
    """

    name: str
    level: str
    kind: str
    idx: np.ndarray  # controlled-joint indices
    lower: np.ndarray  # target for positioning
    upper: np.ndarray
    pole: float
    weight: float
    A: np.ndarray

    def __post_init__(self):
        self.sel = _as_slice(self.idx)  # all the joints (the common case): a view, not a copy
        # bh.position_limit_bounds with its constant parts hoisted (same operations)
        self._lower_in, self._upper_in = self.lower + bh.MARGIN, self.upper - bh.MARGIN

    def bounds(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        y = q[self.sel]
        if self.kind == "positioning":
            ref = self.pole * (self.lower - y)
            return ref, ref
        if self.kind == "position_limit":
            lo_goal = np.where(y < self.lower, self._lower_in, self.lower)
            hi_goal = np.where(y > self.upper, self._upper_in, self.upper)
            return self.pole * (lo_goal - y), self.pole * (hi_goal - y)
        return self.lower, self.upper


def _as_slice(idx: np.ndarray):
    """``idx`` as a slice when it is a contiguous ascending range (indexing with it is then
    a view instead of a gather), else ``idx`` itself."""
    idx = np.asarray(idx)
    if idx.size and np.array_equal(idx, np.arange(idx[0], idx[0] + idx.size)):
        return slice(int(idx[0]), int(idx[0]) + idx.size)
    return idx


def _entity_vectors(entity) -> tuple[list, list]:
    """The local points and versors an entity is made of."""
    t = entity.type
    if t == "point":
        return [entity.coords()], []
    if t == "versor":
        return [], [entity.coords()]
    if t == "line":
        return [entity.origin.as_tuple()], [entity.direction.as_tuple()]
    return [entity.origin.as_tuple()], [entity.normal.as_tuple()]


class _FrameLayout:
    """All the local points and versors the program fixes in one object frame."""

    def __init__(self):
        self.points: list[tuple] = []
        self.versors: list[tuple] = []

    def add(self, entity) -> tuple[str, list[int], list[int]]:
        pts, vrs = _entity_vectors(entity)
        pi = [self._index(self.points, p) for p in pts]
        vi = [self._index(self.versors, v) for v in vrs]
        return entity.type, pi, vi

    @staticmethod
    def _index(items: list, value: tuple) -> int:
        if value not in items:
            items.append(value)
        return items.index(value)

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        pts = np.array(self.points, float).reshape(-1, 3)
        vrs = np.array(self.versors, float).reshape(-1, 3)
        return pts, vrs, local_skews(pts, vrs)


class TaskController:
    """Runs the tasks of a :class:`~controller.language.Program` on one robot.

    ``objects`` resolves object frames of the scene.  ``force_sensor`` (optional) is
    ``(frame, wrench)``: a robot frame and a callable returning the wrench W = (force [N],
    torque [Nm]) the environment applies to the robot at that frame's origin, in world axes
    (a wrist F/T sensor, or the external wrench a robot estimates from its joint torques).
    Without it, constraints with a force behaviour are rejected by :meth:`check`.
    """

    def __init__(self, program: lang.Program, kinematics: RobotKinematics, *,
                 objects: ObjectFrameSource, defaults: bh.PlatformDefaults | None = None,
                 solver: str = "daqp", qdot_limit: np.ndarray | None = None,
                 force_sensor: tuple[str, Callable[[], np.ndarray]] | None = None, damping: float = 1e-5):
        self.program = program
        self.kin = kinematics
        self.objects = objects
        self.defaults = defaults or bh.PlatformDefaults()
        self.n = kinematics.n
        self.qp = HierarchicalQP(self.n, solver=solver, damping=damping)
        self.qdot_limit = np.asarray(qdot_limit if qdot_limit is not None else kinematics.velocity_limits, float)
        self.force_sensor = force_sensor
        self._wrench_zero = np.zeros(6)  # the sensor reading a task tares away (Task.tare_force)
        self._held: frozenset = frozenset()  # the objects the active task's hand holds (Task.holds)
        self.task_name: str | None = None
        self._rows: list[_Row] = []
        self._monitors: list[MonitorRuntime | CompositeRuntime] = []
        self._runtimes: dict[str, MonitorRuntime | CompositeRuntime] = {}  # by monitor name
        self._t0 = 0.0
        self._frames: dict[str, FrameState] = {}
        self._values: dict[str, ExpressionValue] = {}
        self._prims: dict = {}
        self._force_cache: dict[str, float] = {}
        self._sensor_cache: tuple | None = None
        self._qdot_measured = np.zeros(self.n)
        self._zero_J = np.zeros((6, self.n))
        self._ctrl_index = {j: k for k, j in enumerate(kinematics.controlled_joints)}
        self.last_setpoints: dict[str, float] = {}
        self.last_box: tuple[np.ndarray, np.ndarray] | None = None  # the last step's q̇ bounds
        self._level_names: dict[str, list[str]] = {}
        self._compile_primitives()
        self._expr_batch: BatchEvaluator | None = None  # the active task's expressions
        self._batch_out: tuple | None = None
        self._expr_batches: dict[str, BatchEvaluator] = {}
        self._all_batch: BatchEvaluator | None = None  # every geometric expression (expression_values)
        self._all_out: np.ndarray | None = None
        self._level_buffers: dict = {}
        self._fast_rows = None  # the vectorised positioning rows of the active task
        self._qp_levels = None  # (safety Level, [primary, auxiliary]) over _level_buffers
        self._slack_names: tuple = ()
        self._slow_rows = False  # whether a level has rows off the vectorised path
        self._box_limit = None

    # --- checks ----------------------------------------------------------------------------

    def check(self) -> None:
        """Raise ProgramError if the program cannot run on this robot in this scene."""
        errors: list[tuple[str, str]] = []
        self.kin.set_joint_positions({})  # make sure frames can be evaluated
        for name, prim in self.program.primitives.items():
            self._check_frame(prim.object_frame, f"primitives.{name}.object_frame", errors)
        for name, expr in self.program.expressions.items():
            if isinstance(expr, lang.JointExpression):
                if expr.joint != "*" and expr.joint not in self.kin.joint_names and expr.joint not in self.kin.base_dofs:
                    errors.append((f"expressions.{name}.joint",
                                   f"the robot has no joint {expr.joint!r}"))
                continue
            for slot in ("p1", "p2"):
                ref = getattr(expr, slot)
                if not isinstance(ref, str):
                    self._check_frame(ref.object_frame, f"expressions.{name}.{slot}.object_frame", errors)
        for name, c in self.program.constraints.items():
            expr = self.program.expressions[c.expression]
            if c.behaviour in lang.FORCE_BEHAVIOURS and self.force_sensor is None:
                errors.append((f"constraints.{name}.behaviour",
                               f"{c.behaviour} needs force measurement; this robot has no force sensor"))
            if isinstance(expr, lang.JointExpression) and expr.joint != "*" and expr.joint not in self._ctrl_index \
                    and expr.joint in self.kin.joint_names:
                errors.append((f"constraints.{name}.expression",
                               f"joint {expr.joint!r} is not controlled on this robot "
                               f"(controlled: {', '.join(self.kin.controlled_joints)})"))
            if c.behaviour == "position_limit" and isinstance(expr, lang.JointExpression):
                errors += self._joint_range_errors(name, c, expr)
            if isinstance(expr, lang.JointExpression) and expr.joint in self.kin.base_dofs \
                    and c.behaviour != "velocity_limit":
                errors.append((f"constraints.{name}.behaviour",
                               f"{expr.joint} is a velocity of the base (in its own frame), which only a "
                               "velocity_limit can bound; constrain the base's position with expressions "
                               "on robot/base"))
        for name, m in self.program.monitors.items():
            if isinstance(m, lang.ExpressionMonitor) and m.variable == "FORCE" and self.force_sensor is None:
                errors.append((f"monitors.{name}.variable", "FORCE needs force measurement; this robot has none"))
        if not errors:
            zero = self._wrench_zero  # a check starts every task: it must not tare or hold anything
            for tname, task in self.program.tasks.items():
                self.new_step()
                self.start_task(tname, 0.0)
                if not self._level_buffers["primary"][0].shape[0]:
                    errors.append((f"tasks.{tname}.primary",
                                   "no primary constraint applies on this robot (e.g. centring joints "
                                   "that have no limits)"))
            self.task_name, self._rows, self._blocks, self._monitors = None, [], [], []
            self._expr_batch = None
            self._box_limit, self._level_buffers = None, {}
            self._fast_rows = self._qp_levels = None
            self._wrench_zero, self._held = zero, frozenset()
            self.new_step()
        if errors:
            raise lang.ProgramError(errors)

    def _joint_range_errors(self, name: str, c, expr: lang.JointExpression) -> list[tuple[str, str]]:
        """Numeric bounds of a joint position limit that lie outside the joint's own range.

        On that robot such a bound either never binds (an upper bound above the joint's
        upper limit) or asks for the impossible (an upper bound below its lower limit): both
        say the program was written for another joint or another robot.  ``joint: "*"`` is
        checked on every controlled joint.  (An uncontrolled or unknown joint has its own
        error.)
        """
        joints = self.kin.controlled_joints if expr.joint == "*" else [expr.joint]
        errors = []
        for joint in joints:
            k = self._ctrl_index.get(joint)
            if k is None:
                continue
            lo, hi = self.kin.lower_limits[k], self.kin.upper_limits[k]
            for side in ("lower", "upper"):
                value = getattr(c, side)
                if not isinstance(value, float) or lo <= value <= hi:
                    continue
                never_binds = value > hi if side == "upper" else value < lo
                errors.append((f"constraints.{name}.{side}",
                               f"{value} is outside {joint}'s range [{lo:.6g}, {hi:.6g}]: "
                               + ("it would never bind" if never_binds else "no position of the joint meets it")))
        return errors

    def _check_frame(self, frame: str, path: str, errors: list) -> None:
        try:
            self._frame(frame)
        except (KeyError, KinematicsError) as exc:
            errors.append((path, str(exc.args[0]) if exc.args else str(exc)))
        finally:
            self._frames.clear()
            self._prims.clear()
            self._batches.clear()

    # --- frames and expressions --------------------------------------------------------------

    def _frame(self, name: str) -> FrameState:
        frame = self._frames.get(name)
        if frame is None:
            if name == "world":
                frame = FrameState(np.zeros(3), np.eye(3), self._zero_J, ZERO_TWIST, static=True)
            elif name.startswith("robot/"):
                frame = self.kin.frame_state(name)
            elif name.partition("/")[0] in self._held:
                frame = self._held_frame(name)
            else:
                pos, rot, v, w = self.objects(name)
                twist = np.concatenate((v, w))
                # (np.count_nonzero: a fraction of ndarray.any's cost on hot paths)
                frame = FrameState(np.asarray(pos, float), np.asarray(rot, float), self._zero_J,
                                   twist if np.count_nonzero(twist) else ZERO_TWIST, static=True)
            self._frames[name] = frame
        return frame

    def _held_frame(self, name: str) -> FrameState:
        """A frame of an object the hand holds (Task.holds): where it is sensed, moving
        rigidly with robot/tool: v = v_tool + ω_tool × (p - p_tool), so
        J = [J_v,tool - [p - p_tool]× J_ω,tool ; J_ω,tool]."""
        pos, rot, _, _ = self.objects(name)
        pos = np.asarray(pos, float)
        tool = self.kin.frame_state("robot/tool")
        d = pos - tool.position
        skew = np.array([[0.0, -d[2], d[1]], [d[2], 0.0, -d[0]], [-d[1], d[0], 0.0]])
        J = np.vstack((tool.jacobian[:3] - skew @ tool.jacobian[3:], tool.jacobian[3:]))
        return FrameState(pos, np.asarray(rot, float), J, ZERO_TWIST, static=False)

    def expression_value(self, key: str) -> ExpressionValue:
        """Value, Jacobian and feed-forward rate of an expression at the current step.

        ``key`` is an expression name, or ``name[joint]`` for one joint of a ``*`` expression.
        """
        val = self._values.get(key)
        if val is not None:
            return val
        batch = self._expr_batch
        if batch is not None and key in batch.index:
            values, jac, rates = self._batch_arrays()
            i = batch.index[key]
            val = self._values[key] = ExpressionValue(float(values[i]), jac[i], float(rates[i]))
            return val
        name, _, joint = key.partition("[")
        expr = self.program.expressions[name]
        if isinstance(expr, lang.JointExpression):
            joint = joint[:-1] if joint else expr.joint
            k = self._ctrl_index.get(joint)
            J = np.zeros(self.n)
            if k is None:
                value = self.kin.variable_value(joint)
            else:
                value = float(self.kin.q_ctrl[k])
                J[k] = 1.0
            val = ExpressionValue(value, J, 0.0)
        else:
            val = EXPRESSIONS[expr.type].evaluate(self._primitive(expr.p1), self._primitive(expr.p2))
        self._values[key] = val
        return val

    def _compile_primitives(self) -> None:
        """Group every point and versor of the program by object frame, once."""
        layouts: dict[str, _FrameLayout] = {}
        self._prim_layout: dict = {}
        refs = list(self.program.primitives.items())
        for expr in self.program.expressions.values():
            if isinstance(expr, lang.GeometricExpression):
                refs += [(id(r), r) for r in (expr.p1, expr.p2) if not isinstance(r, str)]
        for key, prim in refs:
            layout = layouts.setdefault(prim.object_frame, _FrameLayout())
            self._prim_layout[key] = (prim.object_frame,) + layout.add(prim.entity)
        self._frame_arrays = {name: layout.arrays() for name, layout in layouts.items()}
        self._batches: dict[str, tuple] = {}

    def _primitive(self, ref):
        """World value of a primitive (named or inline), computed once per step."""
        key = ref if isinstance(ref, str) else id(ref)
        world = self._prims.get(key)
        if world is None:
            frame_name, kind, pi, vi = self._prim_layout[key]
            batch = self._batches.get(frame_name)
            if batch is None:
                batch = self._batches[frame_name] = frame_vectors_in_world(
                    self._frame(frame_name), *self._frame_arrays[frame_name])
            points, versors = batch
            if kind == "point":
                world = points[pi[0]]
            elif kind == "versor":
                world = versors[vi[0]]
            elif kind == "line":
                world = WorldLine(points[pi[0]], versors[vi[0]])
            else:
                world = WorldPlane(points[pi[0]], versors[vi[0]])
            self._prims[key] = world
        return world

    def expression_force(self, key: str) -> float:
        """Generalised force λ [N or Nm] the robot applies along increasing y.

        G = J_y J_s⁺ = (g_v, g_ω) is how y changes with the twist of the sensor frame (at its
        origin s).  Both G and the measured environment wrench W = (F, τ_s) are moved to
        the expression's point c on the robot (the first robot-fixed point, line origin or
        plane origin among its primitives; the sensor origin if it has none):
        g_ω,c = g_ω + g_v × (c − s), τ_c = τ_s − (c − s) × F.  Then
        λ = −(g_v·F + g_ω,c·τ_c) / (|g_v|² + |g_ω,c|²) (the robot applies −W).  For a point
        expression (g_ω,c = 0) this is exactly the force component along its gradient, for
        an angle between robot and world versors (g_v = 0) the torque component.  NaN
        without force measurement, 0 where y does not move with the sensor frame (a
        finger distance: a squeeze is internal to the hand).
        """
        lam = self._force_cache.get(key)
        if lam is not None:
            return lam
        if self.force_sensor is None:
            return math.nan
        pinv_Js, W, s = self._sensor()
        G = self.expression_value(key).jacobian @ pinv_Js
        gv, gw = G[:3], G[3:]
        F, tau = W[:3], W[3:]
        c = self._robot_point(key)
        if c is not None:
            d = c - s
            gw = gw + cross3(gv, d)
            tau = tau - cross3(d, F)
        norm2 = float(gv @ gv + gw @ gw)
        lam = 0.0 if norm2 < 1e-12 else -float(gv @ F + gw @ tau) / norm2
        self._force_cache[key] = lam
        return lam

    def _robot_point(self, key: str) -> np.ndarray | None:
        """World position of the expression's first robot-fixed point (see expression_force)."""
        expr = self.program.expressions.get(key.partition("[")[0])
        if not isinstance(expr, lang.GeometricExpression):
            return None
        for ref in (expr.p1, expr.p2):
            prim = self.program.primitive(ref)
            if prim.object_frame.startswith("robot/") and prim.entity.type != "versor":
                world = self._primitive(ref)
                return (world if prim.entity.type == "point" else world.origin).value
        return None

    def _sensor(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(J_s⁺ (n × 6), W (6,), sensor origin (3,)) at this step."""
        if self._sensor_cache is None:
            frame, wrench = self.force_sensor
            fs = self._frame(frame)
            self._sensor_cache = (np.linalg.pinv(fs.jacobian, rcond=1e-6), np.asarray(wrench(), float) - self._wrench_zero,
                                  fs.position)
        return self._sensor_cache

    def expression_velocity(self, key: str) -> float:
        val = self.expression_value(key)
        return float(val.jacobian @ self._qdot_measured) + val.rate_ff

    def new_step(self, qdot_measured: np.ndarray | None = None) -> None:
        """Forget the previous step's frames and values (call after updating kinematics)."""
        self._frames.clear()
        self._prims.clear()
        self._batches.clear()
        self._batch_out = None
        self._all_out = None
        self._values.clear()
        self._force_cache.clear()
        self._sensor_cache = None
        if qdot_measured is not None:
            self._qdot_measured = np.asarray(qdot_measured, float)

    # --- task activation -------------------------------------------------------------------

    def _joint_targets(self, k: int) -> tuple[float, float, float]:
        lo, hi = self.kin.lower_limits[k], self.kin.upper_limits[k]
        return lo, hi, 0.5 * (lo + hi)

    def _make_behaviour(self, c, key: str, joint_k: int | None) -> bh.Behaviour | None:
        d = self.defaults
        traj = (c.trajectory.max_velocity, c.trajectory.max_acceleration) if getattr(c, "trajectory", None) else None

        def resolve(value, default_inf):
            if value is None:
                return default_inf
            if value == "current":
                return None  # bound when the task starts
            if value == "centre":
                return self._joint_targets(joint_k)[2]
            if value == "limit":
                return self._joint_targets(joint_k)[0 if default_inf < 0 else 1]
            return float(value)

        b = c.behaviour
        if b in ("positioning", "compliant_positioning"):
            target = resolve(c.target, math.nan)
            if c.target == "centre" and not math.isfinite(target):
                return None  # centring a joint that has no limits (continuous): nothing to do
            if b == "positioning":
                return bh.Positioning(target, pole=c.specification or d.positioning_pole, trajectory=traj)
            return bh.CompliantPositioning(target, stiffness=c.specification or d.stiffness,
                                           pole=d.compliance_pole, trajectory=traj)
        if b == "move_toward":
            return bh.MoveToward(c.velocity, pole=c.specification or d.move_toward_pole)
        if b == "physical_interaction":
            return bh.PhysicalInteraction(c.force, pole=c.specification or d.force_pole,
                                          contact_stiffness=d.contact_stiffness, trajectory=traj)
        lower, upper = resolve(c.lower, -math.inf), resolve(c.upper, math.inf)
        if b == "position_limit":
            if not (math.isfinite(lower) or math.isfinite(upper)):
                return None
            return bh.PositionLimit(lower, upper, pole=c.specification or d.limit_pole)
        if b == "velocity_limit":
            return bh.VelocityLimit(lower, upper)
        return bh.ForceLimit(lower, upper, pole=c.specification or d.force_pole,
                             contact_stiffness=d.contact_stiffness)

    def _add_joint_block(self, cname: str, c, level: str) -> bool:
        """Vectorise a ``*`` joint constraint when its behaviour allows; False otherwise.
        ``*`` is every controlled *joint*: a moving base's variables are velocities, not
        joints."""
        d = self.defaults
        lo_lim, hi_lim = self.kin.lower_limits, self.kin.upper_limits
        k_all = np.arange(self.n)
        joints = k_all >= len(self.kin.base_dofs)
        if c.behaviour == "positioning" and c.trajectory is None and c.target != "current":
            if c.target == "centre":  # joints without limits (continuous) have no centre
                bounded = np.isfinite(lo_lim) & np.isfinite(hi_lim)
                target = np.where(bounded, 0.5 * (np.where(bounded, lo_lim, 0) + np.where(bounded, hi_lim, 0)), np.nan)
            else:
                target = np.full(self.n, float(c.target))
            keep = np.isfinite(target) & joints
            block = _JointBlock(cname, level, "positioning", k_all[keep], target[keep], target[keep],
                                c.specification or d.positioning_pole, c.weight, np.eye(self.n)[keep])
        elif c.behaviour in ("position_limit", "velocity_limit"):
            def side(value, lim, inf):
                if value is None:
                    return np.full(self.n, inf)
                return lim.copy() if value == "limit" else np.full(self.n, float(value))
            lower, upper = side(c.lower, lo_lim, -np.inf), side(c.upper, hi_lim, np.inf)
            keep = (np.isfinite(lower) | np.isfinite(upper)) & joints
            pole = (c.specification or d.limit_pole) if c.behaviour == "position_limit" else 0.0
            block = _JointBlock(cname, level, c.behaviour, k_all[keep], lower[keep], upper[keep], pole,
                                c.weight, np.eye(self.n)[keep])
            if level == "safety":
                # joint limits bound the variables themselves (merged into the velocity box)
                self._box_limit = (self._box_limit or []) + [block]
                return True
        else:
            return False
        if block.idx.size:
            self._blocks.append(block)
        return True

    def _build_level_buffers(self) -> None:
        """Row storage of each level for the active task, allocated once per task."""
        n = self.n
        self._level_buffers = {}
        fast = []  # (level, row in the level, row), in level order
        for level in ("safety", "primary", "auxiliary"):
            rows = [r for r in self._rows if r.level == level]
            blocks = [b for b in self._blocks if b.level == level]
            m = len(rows) + sum(b.idx.size for b in blocks)
            A, lo, hi, w = np.zeros((m, n)), np.zeros(m), np.zeros(m), np.zeros(m)
            # positioning rows (no force) on batch-evaluated expressions are computed as
            # arrays, those of all levels together (see _fast_rows); the others row by row,
            # each read straight from where its value is: (i, row, controlled variable of a
            # joint expression, index in the batch), else through expression_value
            row_slots = []
            for i, r in enumerate(rows):
                batch_i = self._expr_batch.index.get(r.expression) if self._expr_batch is not None else None
                if batch_i is not None and type(r.behaviour) is bh.Positioning:
                    fast.append((level, i, r))
                else:
                    if r.joint is not None:
                        A[i, r.joint] = 1.0  # the variable's Jacobian, e_k: constant
                    row_slots.append((i, r, r.joint, batch_i))
            block_slots, i = [], len(rows)
            for b in blocks:
                sl = slice(i, i + b.idx.size)
                A[sl] = b.A
                w[sl] = b.weight
                block_slots.append((sl, b))
                i += b.idx.size
            self._level_buffers[level] = (A, lo, hi, w, row_slots, block_slots)
            self._level_names[level] = [r.name for r in rows] + [
                f"{b.name}[{self.kin.controlled_joints[k]}]" for b in blocks for k in b.idx]
        self._fast_rows = None
        if fast:
            far = 1e300  # "no cone tip"
            tips = np.array([(list(r.singular_values) + [far, far])[:2] for _, _, r in fast])
            # where each level's rows go: (A, lo, hi, w, rows in the level, their range here)
            scatter, start = [], 0
            for level in ("safety", "primary", "auxiliary"):
                mine = [i for lv, i, _ in fast if lv == level]
                if mine:
                    scatter.append(self._level_buffers[level][:4] + (_as_slice(mine), slice(start, start + len(mine))))
                    start += len(mine)
            # set-point and its rate: constant (target, 0) unless a trajectory moves them
            # (those rows' profiles are sampled at each step into yd, vd)
            self._fast_rows = (_as_slice([self._expr_batch.index[r.expression] for _, _, r in fast]),
                               np.array([r.behaviour.target for _, _, r in fast]),
                               np.zeros(len(fast)),
                               [(j, r.behaviour) for j, (_, _, r) in enumerate(fast)
                                if r.behaviour.trajectory is not None],
                               np.array([r.behaviour.pole for _, _, r in fast]),
                               np.array([r.weight for _, _, r in fast]),
                               tips[:, 0].copy(), tips[:, 1].copy(),
                               np.array([r.cone_radius for _, _, r in fast]),
                               [r.name for _, _, r in fast],
                               scatter)
        # the QP's levels view these buffers (filled in place at each step)
        levels = {name: Level(*self._level_buffers[name][:4]) for name in self._level_buffers}
        self._qp_levels = (levels["safety"], [levels["primary"], levels["auxiliary"]])
        # the QP skips empty levels: the names of the slacks it returns
        self._slack_names = tuple(name for name in ("primary", "auxiliary") if levels[name].size)
        self._slow_rows = any(slots[4] for slots in self._level_buffers.values())

    def expression_values(self, names: Sequence[str]) -> list[float]:
        """The values of the expressions ``names`` at this step (no ``*`` joint expressions),
        for a recorder: what the step computed already is read, the program's other
        geometric expressions come from one batch of them all (``controller.batch``: one
        evaluation a step, when read), joint expressions from the joint positions.  The
        same numbers as :meth:`expression_value`, without a Jacobian each."""
        all_batch = self._all_batch
        if all_batch is None:
            geometric = [n for n, e in self.program.expressions.items() if isinstance(e, lang.GeometricExpression)]
            all_batch = self._all_batch = BatchEvaluator(*specs_from_program(self.program, geometric), self.n)
        out = []
        for name in names:
            val = self._values.get(name)
            if val is not None:
                out.append(val.value)
            elif name in all_batch.index:
                if self._all_out is None:
                    self._all_out = all_batch.evaluate({f: self._frame(f) for f in all_batch.frames})[0]
                out.append(float(self._all_out[all_batch.index[name]]))
            else:
                out.append(self.expression_value(name).value)
        return out

    def _batch_arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(values, Jacobians, rates) of the active task's geometric expressions, all at once
        (controller.batch), computed once per step."""
        out = self._batch_out
        if out is None:
            batch = self._expr_batch
            out = self._batch_out = batch.evaluate({f: self._frame(f) for f in batch.frames})
        return out

    def _task_batch(self, task_name: str) -> BatchEvaluator:
        """The batched evaluator of a task's geometric expressions (built once per task)."""
        batch = self._expr_batches.get(task_name)
        if batch is None:
            task = self.program.tasks[task_name]
            names = [self.program.constraints[c].expression
                     for level in ("safety", "primary", "auxiliary") for c in getattr(task, level)]
            # the expressions of the monitors that the task's monitors read (a composite's too)
            names += [m.expression for m in map(self.program.monitors.__getitem__,
                                                self.program.monitor_leaves(task.monitors))
                      if isinstance(m, lang.ExpressionMonitor)]
            names = [e for e in dict.fromkeys(names)
                     if isinstance(self.program.expressions[e], lang.GeometricExpression)]
            batch = self._expr_batches[task_name] = BatchEvaluator(*specs_from_program(self.program, names),
                                                                   self.n)
        return batch

    def start_task(self, task_name: str, t: float) -> None:
        """Activate a task at time ``t`` [s]: bind behaviours, start trajectory generators."""
        task = self.program.tasks[task_name]
        # a constraint that stays active keeps its behaviour (Behaviour.carry_over)
        ending = {(r.level, r.name, r.expression): r.behaviour for r in self._rows}
        elapsed = t - self._t0
        self.task_name = task_name
        self._t0 = t
        self._held = frozenset(task.holds)
        # a held object's frames have another Jacobian now, and forces another zero: nothing
        # computed at this instant for the previous task is reused
        self._frames.clear()
        self._prims.clear()
        self._batches.clear()
        self._values.clear()
        self._force_cache.clear()
        self._sensor_cache = None
        if task.tare_force and self.force_sensor is not None:  # the reading now is the zero, until the next tare
            reading = self.force_sensor[1]()
            if reading is not None:
                self._wrench_zero = np.asarray(reading, float).copy()
        self._expr_batch = self._task_batch(task_name)
        self._batch_out = None  # the previous task's batch arrays are in another order
        self._all_out = None
        self._rows, self._monitors, self._blocks = [], [], []
        self._box_limit = None
        for level in ("safety", "primary", "auxiliary"):
            for cname in getattr(task, level):
                c = self.program.constraints[cname]
                expr = self.program.expressions[c.expression]
                if isinstance(expr, lang.JointExpression) and expr.joint == "*" and self._add_joint_block(cname, c, level):
                    continue
                if isinstance(expr, lang.JointExpression) and expr.joint == "*":
                    targets = [(f"{c.expression}[{j}]", f"{cname}[{j}]", k)
                               for k, j in enumerate(self.kin.controlled_joints) if k >= len(self.kin.base_dofs)]
                elif isinstance(expr, lang.JointExpression):
                    targets = [(c.expression, cname, self._ctrl_index.get(expr.joint))]
                else:
                    targets = [(c.expression, cname, None)]
                for key, row_name, k in targets:
                    behaviour = ending.pop((level, row_name, key), None)
                    if behaviour is None or not behaviour.carry_over(elapsed):
                        behaviour = self._make_behaviour(c, key, k)
                        if behaviour is None:
                            continue
                        behaviour.start(self.expression_value(key).value)
                    if level == "safety" and isinstance(behaviour, bh.PositionLimit) and k is not None:
                        # a joint position limit bounds the variable itself
                        self._box_limit = (self._box_limit or []) + [_JointBlock(
                            row_name, level, "position_limit", np.array([k]), np.array([behaviour.lower]),
                            np.array([behaviour.upper]), behaviour.pole, c.weight, np.eye(self.n)[[k]])]
                    else:
                        row = _Row(row_name, level, key, behaviour, c.weight,
                                   joint=k if isinstance(expr, lang.JointExpression) else None)
                        if isinstance(expr, lang.GeometricExpression) and c.behaviour in _EQUALITY_BEHAVIOURS:
                            cls = EXPRESSIONS[expr.type]
                            row.singular_values, row.cone_radius = cls.singular_values, cls.cone_radius
                        self._rows.append(row)
        self._build_level_buffers()
        self._monitors = [self.monitor_runtime(mname) for mname in task.monitors]

    # --- one control step ------------------------------------------------------------------

    def level_rows(self, level: str) -> tuple[list[str], np.ndarray, np.ndarray, np.ndarray]:
        """The active task's rows of ``level`` (safety, primary, auxiliary) as the last step
        filled them: their names (the constraint's, with ``[joint]`` for one joint of a
        ``*`` constraint), A, lo and hi (lo ≤ A q̇ ≤ hi).  Safety joint position limits are
        not rows: they bound q̇ itself (:attr:`last_box`)."""
        A, lo, hi = self._level_buffers[level][:3]
        return list(self._level_names[level]), A, lo, hi

    def monitor_runtime(self, name: str) -> MonitorRuntime | CompositeRuntime:
        """The runtime form of a program monitor (active or not), to read its value.

        Built once per monitor: composites that share a member share its runtime.
        """
        runtime = self._runtimes.get(name)
        if runtime is None:
            m = self.program.monitors[name]
            if isinstance(m, lang.CompositeMonitor):
                runtime = CompositeRuntime(name, m.event, m.type, tuple(map(self.monitor_runtime, m.monitors)))
            else:
                expression = m.expression if isinstance(m, lang.ExpressionMonitor) else None
                runtime = MonitorRuntime(name, m.event, Comparison.of(m), expression, m.variable)
            self._runtimes[name] = runtime
        return runtime

    def monitored_value(self, monitor: MonitorRuntime | CompositeRuntime, external: Mapping[str, float]) -> float:
        """The value a monitor compares (NaN if not measured); 1.0 / 0.0 for a composite."""
        if isinstance(monitor, CompositeRuntime):
            return 1.0 if self._holds(monitor, external, {}) else 0.0
        if monitor.expression is None:
            return float(external.get(monitor.variable, math.nan))
        if monitor.variable == "POS":
            batch = self._expr_batch
            if batch is not None and monitor.expression in batch.index:  # the value alone (as expression_value)
                return float(self._batch_arrays()[0][batch.index[monitor.expression]])
            return self.expression_value(monitor.expression).value
        if monitor.variable == "VEL":
            return self.expression_velocity(monitor.expression)
        return self.expression_force(monitor.expression)

    def _holds(self, monitor: MonitorRuntime | CompositeRuntime, external: Mapping[str, float],
               held: dict[str, bool]) -> bool:
        """Whether a monitor holds now; ``held`` remembers the monitors already decided at
        this instant, so that a member shared by several composites is evaluated once."""
        result = held.get(monitor.name)
        if result is None:
            if isinstance(monitor, CompositeRuntime):
                result = monitor.combine(self._holds(m, external, held) for m in monitor.members)
            else:
                result = monitor.comparison.holds(self.monitored_value(monitor, external))
            held[monitor.name] = result
        return result

    def step(self, t: float, dt: float, *, external: Mapping[str, float] | None = None) -> StepResult:
        """Compute the joint velocities for time ``t`` [s]; the kinematics must be current."""
        external = external or {}
        tau = t - self._t0
        n = self.n
        setpoints = {}
        # one measurement object, refilled per row (only rows off the fast path read it)
        meas = bh.Measurement(0.0, 0.0, tau, dt) if self._slow_rows else None
        q = self.kin.q_ctrl
        try:
            fast = self._fast_rows
            if fast is not None:
                # bh.Positioning.bounds and _Row.effective_weight for all these rows at once
                # (same operations), then copied into their levels
                idx, yd, vd, profiled, pole, weight, tip0, tip1, radius, names, scatter = fast
                for j, behaviour in profiled:  # moving set-points (a few scalar profiles)
                    yd[j], vd[j] = behaviour.sample(tau)
                values, jac, rates = self._batch_arrays()
                y = values[idx]
                ref = vd + pole * (yd - y) - rates[idx]
                J = jac[idx]
                # cone fading, vectorised
                d = np.minimum(np.abs(y - tip0), np.abs(y - tip1))
                near = d < radius
                if np.count_nonzero(near):  # (a fraction of ndarray.any's cost)
                    weight = weight.copy()
                    weight[near] *= (d[near] / radius[near]) ** 2
                for A, lo, hi, w, pos, sl in scatter:
                    lo[pos] = hi[pos] = ref[sl]
                    A[pos] = J[sl]
                    w[pos] = weight[sl]
                setpoints.update(zip(names, yd.tolist()))
            for A, lo, hi, w, rows, blocks in self._level_buffers.values():
                for i, row, k, batch_i in rows:
                    # the value, rate and Jacobian expression_value would give
                    if k is not None:  # a controlled variable: J = e_k is in A already
                        y, rate_ff = float(q[k]), 0.0
                    elif batch_i is not None:
                        values, jac, rates = self._batch_arrays()
                        y, rate_ff = float(values[batch_i]), float(rates[batch_i])
                        A[i] = jac[batch_i]
                    else:
                        val = self.expression_value(row.expression)
                        y, rate_ff = val.value, val.rate_ff
                        A[i] = val.jacobian
                    meas.y, meas.rate_ff = y, rate_ff
                    meas.force = self.expression_force(row.expression) if row.behaviour.needs_force else math.nan
                    lo[i], hi[i] = row.behaviour.bounds(meas)
                    w[i] = row.effective_weight(y)
                    setpoints[row.name] = row.behaviour.setpoint()
                for sl, block in blocks:
                    lo[sl], hi[sl] = block.bounds(q)
                # (infinite bounds are fine: daqp takes them, the osqp back end maps them)
            qdot_hi = self.qdot_limit
            qdot_lo = -qdot_hi
            if self._box_limit:
                qdot_hi = qdot_hi.copy()
            for block in self._box_limit or ():
                lo, hi = block.bounds(q)
                idx = block.sel
                # a violated limit pushes back inside at most at the joint's velocity limit
                qdot_lo[idx] = np.minimum(np.maximum(qdot_lo[idx], lo), qdot_hi[idx])
                qdot_hi[idx] = np.maximum(np.minimum(qdot_hi[idx], hi), qdot_lo[idx])

            safety, soft = self._qp_levels
            self.last_box = (qdot_lo, qdot_hi)
            result = self.qp.solve(safety, soft, qdot_lo, qdot_hi)
            qdot = result.qdot
            if np.count_nonzero(np.isfinite(qdot)) < n:
                raise QPError("non-finite solution")
            fault, slacks, truncated = None, result.slacks, result.truncated_at
            solved = self._slack_names[:len(slacks)]
        except (QPError, FloatingPointError, np.linalg.LinAlgError) as exc:
            qdot, fault, slacks, truncated = np.zeros(n), f"{type(exc).__name__}: {exc}", [], None
            solved = ()
        self.last_setpoints = setpoints

        events, held = [], {}
        for monitor in self._monitors:
            if self._holds(monitor, external, held):
                events.append(monitor.event)
        if fault is not None:
            events.insert(0, "fault")
        return StepResult(qdot, events, fault, slacks, truncated, solved)
