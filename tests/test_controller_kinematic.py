"""Purely kinematic closed loop of the task controller on the panda (no PyBullet).

The loop integrates the commanded velocities exactly, q ← q + q̇ dt at 120 Hz, so every
deviation from the task is the controller's.  The scene is a fake object-frame source: a
static drawer handle ``chest/handle`` (and ``chest/handle_rest`` at the same pose) whose z
axis (the handle bar) is along world y and whose x axis points toward the robot (−world x).

Where the handle is: the drawer program asks for a horizontal approach (tool z = +world x)
with the tool x along the handle (world y).  With that orientation the panda's wrist must sit
high: a handle at (0.55, 0, 0.35) is *not reachable within the joint limits* (an IK search,
L-BFGS-B from 150 random starts inside the limits, stays 2.4 cm / 0.1 rad away; panda_joint6
would need more than its 3.75 rad upper limit), which is also why the knowledge base gives the
panda a reach region (rh:panda_reach) at z 0.78-0.90 m.  The tests use a handle in that box.
"""
from __future__ import annotations

import inspect
import json
from pathlib import Path

import numpy as np
import pytest

from controller.controller import TaskController
from controller.kinematics import FrameAlias, RobotKinematics
from controller.language import FORCE_BEHAVIOURS, ProgramError, load_program, program_from_data
from controller.qp import QPError
from planner.state_machine import StateMachine

pin = pytest.importorskip("pinocchio")
erd = pytest.importorskip("example_robot_data")

pytestmark = pytest.mark.filterwarnings("ignore:The default value of raise_error:PendingDeprecationWarning")

DRAWER = Path(__file__).resolve().parent / "data" / "drawer_program.json"
DT = 1.0 / 120.0
ARM = [f"panda_joint{i}" for i in range(1, 8)]
CONTROLLED = ARM + ["panda_finger_joint1"]
ALL_JOINTS = CONTROLLED + ["panda_finger_joint2"]
START = np.array([0.0, -0.5, 0.0, -2.2, 0.0, 1.8, 0.8, 0.02])  # hand pointing down, fingers half open
HANDLE = np.array([0.6, 0.0, 0.8])
# handle frame in the world: x toward the robot, z (the bar) along world y, y = z × x = world z
HANDLE_R = np.array([[-1.0, 0.0, 0.0],
                     [0.0, 0.0, 1.0],
                     [0.0, 1.0, 0.0]])


@pytest.fixture(scope="module")
def urdf() -> str:
    return str(erd.load("panda").urdf)


def make_kinematics(urdf: str) -> RobotKinematics:
    return RobotKinematics(
        urdf, controlled_joints=CONTROLLED,
        mimic={"panda_finger_joint2": ("panda_finger_joint1", 1.0, 0.0)},
        aliases={"tool": FrameAlias("panda_hand_tcp"),
                 "finger_left": FrameAlias("panda_leftfinger"),
                 "finger_right": FrameAlias("panda_rightfinger")})


def objects(name: str):
    if name in ("chest/handle", "chest/handle_rest"):
        return HANDLE.copy(), HANDLE_R.copy(), np.zeros(3), np.zeros(3)
    raise KeyError(f"no object frame {name!r}")


def set_q(kin: RobotKinematics, q: np.ndarray) -> None:
    kin.set_ordered_positions(ALL_JOINTS, np.append(q, q[-1]))  # the mimic finger follows


def force_source(kin) -> dict:
    """A zero force measurement, in whichever form TaskController takes it.

    The drawer program's grasp/open tasks use compliant_positioning, which needs a force
    source for check(); the approach task does not read it.  (The keyword is being changed
    from ``external_torque`` (joint torques) to ``force_sensor`` (frame, wrench).)
    """
    params = inspect.signature(TaskController.__init__).parameters
    if "force_sensor" in params:
        return {"force_sensor": ("robot/tool", lambda: np.zeros(6))}
    return {"external_torque": lambda: np.zeros(kin.n)}


def make_controller(kin, program, solver, frames=objects):
    return TaskController(program, kin, objects=frames, solver=solver, **force_source(kin))


class Run:
    """The record of one closed-loop run."""

    def __init__(self):
        self.t: list[float] = []
        self.q: list[np.ndarray] = []
        self.qdot: list[np.ndarray] = []
        self.events: list[list[str]] = []
        self.faults: list[str] = []
        self.values: list[dict] = []
        self.levels_solved: list[int] = []  # soft levels the QP solved (2 = primary and auxiliary)
        self.transition = None


WATCH = ("grasp_to_handle", "grasp_handle_misalignment", "approach_misalignment", "finger_distance")


def run_loop(kin, program, *, solver="daqp", q0=START, t_max=None, stop_on_transition=True,
             after_transition=0.0, controller=None) -> Run:
    """Integrate the state machine's first task until it transitions (or t_max)."""
    ctrl = controller or make_controller(kin, program, solver)
    q = np.array(q0, float)
    set_q(kin, q)
    ctrl.check()
    machine = StateMachine(program)
    if t_max is None:
        t_max = program.states[machine.state].timeout + 1.0
    ctrl.new_step(np.zeros(kin.n))
    ctrl.start_task(machine.task, 0.0)
    run, qdot, t, t_stop = Run(), np.zeros(kin.n), 0.0, None
    for _ in range(int(round(t_max / DT))):
        set_q(kin, q)
        ctrl.new_step(qdot)
        res = ctrl.step(t, DT)
        qdot = np.asarray(res.qdot, float)
        run.t.append(t)
        run.q.append(q.copy())
        run.qdot.append(qdot.copy())
        run.events.append(list(res.events))
        run.levels_solved.append(len(res.slacks))
        if res.fault:
            run.faults.append(f"t={t:.3f}: {res.fault}")
        run.values.append({k: ctrl.expression_value(k).value for k in WATCH if k in program.expressions})
        if run.transition is None:
            tr = machine.handle(t, res.events)
            if tr is not None:
                run.transition = tr
                t_stop = t + after_transition
        if t_stop is not None and t >= t_stop and stop_on_transition:
            break
        q = q + qdot * DT
        t += DT
    run.q.append(q.copy())
    return run


@pytest.fixture(scope="module")
def drawer():
    return load_program(DRAWER)


# ------------------------------------------------------------------------------------------
# the approach task of the shipped program
# ------------------------------------------------------------------------------------------
@pytest.mark.parametrize("solver", ["daqp", "osqp"])
def test_approach_reaches_the_handle(urdf, drawer, solver):
    kin = make_kinematics(urdf)
    run = run_loop(kin, drawer, solver=solver)
    state = drawer.states["S.1"]
    tr = run.transition
    assert tr is not None, f"no transition in {state.timeout} s; last values {run.values[-1]}"
    assert run.faults == []
    assert (tr.source, tr.event, tr.target) == ("S.1", "approached", "S.2")
    assert tr.t < state.timeout
    # the monitor's expression at the instant of the event
    final = run.values[-1]
    assert final["grasp_to_handle"] < 0.01
    assert final["grasp_to_handle"] < drawer.monitors["at_handle"].upper
    # the primary constraints are met on arrival: gripper open, tool x along the handle bar
    assert final["finger_distance"] == pytest.approx(0.07, abs=2e-3)
    # ... up to its sign: the program asks for the normal at pi/2 from the handle's x and y
    # axes (smooth there), and the bar is symmetric
    a = final["grasp_handle_misalignment"]
    assert min(a, np.pi - a) < 0.1
    # the approach is smooth in time: the set-point moves at ≤ 0.1 m/s, so not in a jump
    assert tr.t > 1.0


@pytest.mark.parametrize("solver", ["daqp", "osqp"])
def test_approach_respects_joint_and_velocity_limits(urdf, drawer, solver):
    kin = make_kinematics(urdf)
    run = run_loop(kin, drawer, solver=solver)
    q = np.array(run.q)
    qdot = np.array(run.qdot)
    lo, hi = kin.lower_limits, kin.upper_limits
    assert np.all(q >= lo - 1e-9), f"below a lower limit: {np.min(q - lo, axis=0)}"
    assert np.all(q <= hi + 1e-9), f"above an upper limit: {np.max(q - hi, axis=0)}"
    vmax = kin.velocity_limits
    tol = 1e-6 if solver == "daqp" else 1e-4
    assert np.all(np.abs(qdot) <= vmax + tol)
    # and the arm really moved (the limits are not met by standing still)
    assert np.linalg.norm(q[-1] - q[0]) > 0.5


def test_daqp_and_osqp_give_the_same_approach(urdf, drawer):
    runs = {s: run_loop(make_kinematics(urdf), drawer, solver=s) for s in ("daqp", "osqp")}
    t_d, t_o = runs["daqp"].transition.t, runs["osqp"].transition.t
    assert abs(t_d - t_o) <= 0.1
    # the task-space paths agree (the joint postures may differ: the arm is redundant and
    # osqp fixes each level only to its tolerance, so the null-space motion drifts apart)
    n = min(len(runs["daqp"].values), len(runs["osqp"].values))
    for key, tol in (("grasp_to_handle", 2e-3), ("finger_distance", 1e-3),
                     ("grasp_handle_misalignment", 0.03), ("approach_misalignment", 0.05)):
        a = np.array([v[key] for v in runs["daqp"].values[:n]])
        b = np.array([v[key] for v in runs["osqp"].values[:n]])
        assert np.max(np.abs(a - b)) < tol, key


def test_start_outside_a_joint_limit_is_brought_back(urdf, drawer):
    kin = make_kinematics(urdf)
    q0 = START.copy()
    q0[6] = kin.upper_limits[6] + 0.03  # panda_joint7 3 cm·rad beyond its upper limit
    q0[7] = -0.004  # and the finger below its lower limit (0)
    run = run_loop(kin, drawer, q0=q0, t_max=1.5, stop_on_transition=False)
    assert run.faults == []
    q = np.array(run.q)
    over7 = q[:, 6] - kin.upper_limits[6]
    under_f = kin.lower_limits[7] - q[:, 7]
    # the violations shrink at every step, at least as fast as the limit pole allows ...
    k_pole = 5.0  # PlatformDefaults.limit_pole: drawer.json gives no specification
    viol = np.maximum(over7, 0)
    for a, b in zip(viol[:-1], viol[1:]):
        assert b <= a * (1 - k_pole * DT) + 1e-12
    assert over7[int(0.5 / DT)] < 0.03 * np.exp(-k_pole * 0.5) * 1.01
    assert over7[-1] <= 0.03 * np.exp(-k_pole * 1.5) * 1.01
    assert under_f[-1] <= 0.004 * np.exp(-k_pole * 1.5) * 1.01
    assert np.all(np.diff(np.maximum(under_f, 0)) <= 1e-12)
    # ... and the robot does not freeze: the other joints go on with the task
    qdot = np.array(run.qdot)
    assert np.all(np.linalg.norm(qdot[:60], axis=1) > 1e-3)
    assert run.values[-1]["grasp_to_handle"] < run.values[0]["grasp_to_handle"] - 0.02


def test_joint_never_crosses_a_limit_it_approaches(urdf, drawer):
    """A primary that pulls a joint out of its range meets the safety limit, not the target."""
    data = json.loads(DRAWER.read_text())
    data["expressions"]["j4"] = {"type": "joint", "joint": "panda_joint4"}
    data["constraints"]["j4_out"] = {"expression": "j4", "behaviour": "positioning", "target": 0.5,
                                     "specification": 5.0}
    data["tasks"]["approach"]["primary"] = ["j4_out"]
    program = program_from_data(data)
    kin = make_kinematics(urdf)
    run = run_loop(kin, program, t_max=3.0, stop_on_transition=False)
    assert run.faults == []
    q4 = np.array(run.q)[:, 3]
    assert np.all(q4 <= kin.upper_limits[3] + 1e-9)
    assert q4[-1] == pytest.approx(kin.upper_limits[3], abs=1e-3)  # it went as far as allowed


# ------------------------------------------------------------------------------------------
# faults
# ------------------------------------------------------------------------------------------
def test_infeasible_safety_row_is_a_fault_not_an_exception(urdf):
    """A safety limit the robot cannot meet (stay 5 m from a handle 0.4 m away): 'fault'."""
    data = json.loads(DRAWER.read_text())
    data["constraints"]["stay_far"] = {"expression": "grasp_to_handle", "behaviour": "position_limit",
                                       "lower": 5.0}
    data["tasks"]["approach"]["safety"].append("stay_far")
    program = program_from_data(data)
    kin = make_kinematics(urdf)
    ctrl = make_controller(kin, program, "daqp")
    set_q(kin, START)
    ctrl.new_step(np.zeros(kin.n))
    ctrl.start_task("approach", 0.0)
    res = ctrl.step(0.0, DT)
    assert res.fault is not None and "QPError" in res.fault
    assert res.events[0] == "fault"
    np.testing.assert_array_equal(res.qdot, np.zeros(kin.n))
    assert res.qdot.shape == (kin.n,)
    # the state machine ends in failure on it
    machine = StateMachine(program)
    tr = machine.handle(0.0, res.events)
    assert (tr.event, tr.target) == ("fault", "failure")


@pytest.mark.parametrize("solver", ["daqp", "osqp"])
def test_qp_error_gives_zero_velocity_and_fault_event(urdf, drawer, solver, monkeypatch):
    kin = make_kinematics(urdf)
    ctrl = make_controller(kin, drawer, solver)
    set_q(kin, START)
    ctrl.new_step(np.zeros(kin.n))
    ctrl.start_task("approach", 0.0)
    normal = ctrl.step(0.0, DT)
    assert normal.fault is None and np.linalg.norm(normal.qdot) > 1e-3

    def broken(*args, **kwargs):
        raise QPError("injected failure")

    monkeypatch.setattr(ctrl.qp, "solve", broken)
    ctrl.new_step(np.zeros(kin.n))
    res = ctrl.step(DT, DT)
    assert res.events[:1] == ["fault"]
    assert "injected failure" in res.fault
    np.testing.assert_array_equal(res.qdot, np.zeros(kin.n))
    # a fault is not sticky: with the QP back, the same instant gives the same command
    monkeypatch.undo()
    ctrl.new_step(np.zeros(kin.n))
    again = ctrl.step(0.0, DT)
    assert again.fault is None and "fault" not in again.events
    np.testing.assert_allclose(again.qdot, normal.qdot, atol=1e-6 if solver == "daqp" else 1e-3)


def test_monitors_are_evaluated_on_a_fault_step(urdf, drawer, monkeypatch):
    """At the handle, a failing QP still reports 'approached' (after 'fault')."""
    kin = make_kinematics(urdf)
    set_q(kin, START)
    tool = kin.frame_state("robot/tool").position.copy()

    def handle_at_tool(name):  # a handle right at the tool point
        objects(name)  # same names as the normal scene
        return tool, HANDLE_R.copy(), np.zeros(3), np.zeros(3)

    ctrl = make_controller(kin, drawer, "daqp", frames=handle_at_tool)
    ctrl.new_step(np.zeros(kin.n))
    ctrl.start_task("approach", 0.0)

    def broken(*args, **kwargs):
        raise QPError("injected")

    monkeypatch.setattr(ctrl.qp, "solve", broken)
    ctrl.new_step(np.zeros(kin.n))
    res = ctrl.step(0.0, DT)
    assert res.events == ["fault", "approached"]
    np.testing.assert_array_equal(res.qdot, np.zeros(kin.n))


def test_fault_ends_the_run_in_failure(urdf, drawer, monkeypatch):
    kin = make_kinematics(urdf)
    ctrl = make_controller(kin, drawer, "daqp")

    def broken(*args, **kwargs):
        raise QPError("injected")

    monkeypatch.setattr(ctrl.qp, "solve", broken)
    run = run_loop(kin, drawer, controller=ctrl, t_max=1.0)
    assert run.transition is not None and run.transition.event == "fault"
    assert run.transition.target == "failure" and run.transition.t == 0.0
    np.testing.assert_array_equal(run.q[-1], START)  # nothing moved


def test_check_rejects_force_behaviours_without_force_measurement(urdf, drawer):
    kin = make_kinematics(urdf)
    set_q(kin, START)
    ctrl = TaskController(drawer, kin, objects=objects, solver="daqp")
    with pytest.raises(ProgramError) as info:
        ctrl.check()
    paths = sorted(p for p, _ in info.value.errors)
    expected = sorted(f"constraints.{name}.behaviour" for name, c in drawer.constraints.items()
                      if c.behaviour in FORCE_BEHAVIOURS)
    assert "constraints.hold_x.behaviour" in expected
    assert paths == expected


def test_check_rejects_unknown_object_frames(urdf, drawer):
    data = json.loads(DRAWER.read_text())
    data["primitives"]["handle_position"]["object_frame"] = "cupboard/knob"
    program = program_from_data(data)
    kin = make_kinematics(urdf)
    set_q(kin, START)
    with pytest.raises(ProgramError) as info:
        make_controller(kin, program, "daqp").check()
    assert [p for p, _ in info.value.errors] == ["primitives.handle_position.object_frame"]


# ------------------------------------------------------------------------------------------
# after the arrival
# ------------------------------------------------------------------------------------------
def _hold_at_handle(urdf, program, solver, hold=3.0):
    kin = make_kinematics(urdf)
    run = run_loop(kin, program, solver=solver, after_transition=hold)
    assert run.transition is not None and run.transition.event == "approached"
    k0 = int(round((run.transition.t + 1.0) / DT))
    return run, np.array(run.qdot[k0:])


@pytest.mark.parametrize("solver", ["daqp", "osqp"])
def test_holding_at_the_handle_is_quiet(urdf, drawer, solver):
    """Continuing the approach task at the handle: no fault, no chattering, small velocities."""
    run, qdot = _hold_at_handle(urdf, drawer, solver)
    assert run.faults == []
    assert np.max(np.abs(qdot)) < 0.5
    reversals = np.sum((np.sign(qdot[1:]) != np.sign(qdot[:-1])) & (np.abs(qdot[1:]) > 0.2), axis=0)
    assert np.all(reversals == 0)
    assert np.max([v["grasp_to_handle"] for v in run.values[-120:]]) < 0.008


# osqp (ADMM) may stop at its iteration limit on a lower level and drop it (it did on this
# program before the approach cone joined S.1; it still does on TALOS' balance steps, see
# benchmarks/controller_step.py): here both solvers keep every level
@pytest.mark.parametrize("solver", ["daqp", "osqp"])
def test_auxiliary_level_is_solved_at_every_step(urdf, drawer, solver):
    run = run_loop(make_kinematics(urdf), drawer, solver=solver, after_transition=3.0)
    assert run.faults == []
    dropped = [t for t, k in zip(run.t, run.levels_solved) if k < 2]
    assert dropped == []


# ------------------------------------------------------------------------------------------
# composite monitors: a state that waits for two conditions at once
# ------------------------------------------------------------------------------------------
ALIGNED_WITHIN = 0.01  # [rad] the grasp normal within 0.01 rad of antiparallel to the handle axis


def _near(v) -> bool:
    return v["grasp_to_handle"] < 0.002


def _aligned(v) -> bool:
    return v["grasp_handle_misalignment"] > np.pi - ALIGNED_WITHIN


def _wait_for(kind: str):
    """The drawer program whose approach ends on ``ready``: near (2 mm) <kind> aligned (0.01 rad)."""
    data = json.loads(DRAWER.read_text())
    data["monitors"].update(
        near={"type": "expression", "expression": "grasp_to_handle", "comparison": "LESS", "upper": 0.002,
              "event": "near"},
        aligned={"type": "expression", "expression": "grasp_handle_misalignment", "comparison": "GREATER",
                 "lower": np.pi - ALIGNED_WITHIN, "event": "aligned"},
        ready={"type": kind, "monitors": ["near", "aligned"], "event": "ready"})
    data["tasks"]["approach"]["monitors"] = ["ready"]
    data["states"]["S.1"]["transitions"] = {"ready": "S.2"}
    return program_from_data(data)


def test_state_waits_for_both_a_distance_and_an_angle(urdf):
    program = _wait_for("all")
    run = run_loop(make_kinematics(urdf), program, t_max=15.0)
    assert run.faults == []
    tr = run.transition
    assert tr is not None and (tr.source, tr.event, tr.target) == ("S.1", "ready", "S.2")
    k = run.t.index(tr.t)
    before = run.values[:k]
    # the transition is at the first instant at which both hold ...
    assert _near(run.values[k]) and _aligned(run.values[k])
    assert not any(_near(v) and _aligned(v) for v in before)
    # ... and one of them held long before it: the state really waited for the other
    assert sum(_aligned(v) and not _near(v) for v in before) > 60
    # the members' own events are not raised: the task lists only the composite
    assert {e for events in run.events for e in events} == {"ready"}
    assert all(events == ["ready"] for events in run.events[k:])


def test_any_monitor_ends_the_state_on_the_first_condition(urdf):
    run = run_loop(make_kinematics(urdf), _wait_for("any"), t_max=15.0)
    tr = run.transition
    assert tr is not None and tr.event == "ready"
    k = run.t.index(tr.t)
    assert _aligned(run.values[k]) and not _near(run.values[k])  # the angle comes first here
    assert not any(_near(v) or _aligned(v) for v in run.values[:k])


def _composite_controller(urdf, monitors: dict, task_monitors: list[str]):
    data = json.loads(DRAWER.read_text())
    data["monitors"].update(monitors)
    data["tasks"]["approach"]["monitors"] = task_monitors
    data["states"]["S.1"]["transitions"] = {}
    for name in task_monitors:
        data["states"]["S.1"]["transitions"][data["monitors"][name]["event"]] = "S.2"
    program = program_from_data(data)
    kin = make_kinematics(urdf)
    set_q(kin, START)
    ctrl = make_controller(kin, program, "daqp")
    ctrl.check()
    ctrl.new_step(np.zeros(kin.n))
    ctrl.start_task("approach", 0.0)
    return ctrl


LATE = {"type": "external", "variable": "state_time", "comparison": "GREATER", "lower": 1.0, "event": "late"}
CLOSE = {"type": "expression", "expression": "grasp_to_handle", "comparison": "LESS", "upper": 1.0,
         "event": "close"}  # holds at START: the handle is 0.37 m away
TOUCHING = {"type": "expression", "expression": "finger_distance", "comparison": "LESS", "upper": 1e-3,
            "event": "touching"}  # does not hold at START: the fingers are open


def test_composite_monitor_value_in_the_trace(urdf):
    """monitored_value of a composite: 1.0 when it holds, 0.0 when not; an unmeasured member
    (no state_time) holds nothing; the events follow the same values."""
    ctrl = _composite_controller(urdf, {
        "late": LATE, "close": CLOSE, "touching": TOUCHING,
        "close_and_late": {"type": "all", "monitors": ["close", "late"], "event": "both"},
        "late_or_touching": {"type": "any", "monitors": ["late", "touching"], "event": "either"},
        "nested": {"type": "all", "monitors": ["late_or_touching", "close"], "event": "nested"},
    }, ["close_and_late", "late_or_touching", "nested"])
    expected = {  # state_time -> (close_and_late, late_or_touching, nested)
        2.0: (1.0, 1.0, 1.0),
        0.5: (0.0, 0.0, 0.0),
        None: (0.0, 0.0, 0.0),  # not measured: NaN
    }
    for state_time, values in expected.items():
        external = {} if state_time is None else {"state_time": state_time}
        ctrl.new_step(np.zeros(ctrl.n))
        events = ctrl.step(0.0, DT, external=external).events
        got = []
        for name in ("close_and_late", "late_or_touching", "nested"):
            runtime = ctrl.monitor_runtime(name)
            value = ctrl.monitored_value(runtime, external)
            assert runtime.check(value) == (runtime.event if value == 1.0 else None)
            got.append(value)
        assert tuple(got) == values, state_time
        assert events == [e for e, v in zip(("both", "either", "nested"), values) if v == 1.0]
    # the members have their own values too (they are program monitors, traced as such)
    assert ctrl.monitored_value(ctrl.monitor_runtime("close"), {}) == pytest.approx(0.3653, abs=1e-3)
    assert np.isnan(ctrl.monitored_value(ctrl.monitor_runtime("late"), {}))


def test_expressions_read_only_through_a_composite_are_batch_evaluated(urdf):
    """The task's batch of expressions includes those of a composite's members."""
    ctrl = _composite_controller(urdf, {
        "touching": TOUCHING, "late": LATE,
        "far": {"type": "expression", "expression": "handle_displacement", "comparison": "GREATER",
                "lower": 5.0, "event": "far"},
        "far_or_late": {"type": "any", "monitors": ["far", "late"], "event": "e1"},
        "outer": {"type": "all", "monitors": ["touching", "far_or_late"], "event": "e2"},
    }, ["outer"])
    index = ctrl._task_batch("approach").index
    assert "handle_displacement" in index and "finger_distance" in index
    ctrl.new_step(np.zeros(ctrl.n))
    value = ctrl.monitored_value(ctrl.monitor_runtime("far"), {})
    ctrl.new_step(np.zeros(ctrl.n))
    assert value == pytest.approx(ctrl.expression_value("handle_displacement").value, abs=1e-12)


def test_a_shared_member_is_evaluated_once_per_step(urdf, monkeypatch):
    from controller import monitors

    ctrl = _composite_controller(urdf, {
        "late": LATE, "close": CLOSE,
        "close_and_late": {"type": "all", "monitors": ["close", "late"], "event": "both"},
        "late_or_close": {"type": "any", "monitors": ["late", "close"], "event": "either"},
    }, ["close", "close_and_late", "late_or_close"])
    calls = []
    holds = monitors.Comparison.holds

    def counted(self, x):
        calls.append(self)
        return holds(self, x)

    monkeypatch.setattr(monitors.Comparison, "holds", counted)
    ctrl.new_step(np.zeros(ctrl.n))
    res = ctrl.step(0.0, DT, external={"state_time": 2.0})
    assert res.events == ["close", "both", "either"]
    comparisons = [ctrl.monitor_runtime(n).comparison for n in ("close", "late")]
    assert sorted(map(id, calls)) == sorted(map(id, comparisons))  # each once


# ------------------------------------------------------------------------------------------
# joint limits outside the joint's own range
# ------------------------------------------------------------------------------------------
def _check_errors(urdf, constraints: dict) -> list[tuple[str, str]]:
    data = json.loads(DRAWER.read_text())
    data["expressions"].update(elbow={"type": "joint", "joint": "panda_joint4"})
    data["constraints"].update(constraints)
    kin = make_kinematics(urdf)
    set_q(kin, START)
    try:
        make_controller(kin, program_from_data(data), "daqp").check()
    except ProgramError as exc:
        return exc.errors
    return []


@pytest.mark.parametrize("bounds,expected", [
    ({"upper": 5.0}, ("upper", "5.0 is outside panda_joint4's range [-3.0718, -0.0698]: it would never bind")),
    ({"lower": -3.5}, ("lower", "-3.5 is outside panda_joint4's range [-3.0718, -0.0698]: it would never bind")),
    ({"lower": "limit", "upper": -3.5},
     ("upper", "-3.5 is outside panda_joint4's range [-3.0718, -0.0698]: no position of the joint meets it")),
    ({"lower": 0.5}, ("lower", "0.5 is outside panda_joint4's range [-3.0718, -0.0698]: no position of the joint meets it")),
], ids=["upper_never_binds", "lower_never_binds", "upper_impossible", "lower_impossible"])
def test_joint_limit_outside_the_joints_range_is_reported(urdf, bounds, expected):
    side, msg = expected
    errors = _check_errors(urdf, {
        "elbow_limit": {"expression": "elbow", "behaviour": "position_limit", **bounds},
        # and only that one: bounds inside the range, or at its ends, are fine ...
        "elbow_inside": {"expression": "elbow", "behaviour": "position_limit", "lower": -2.0, "upper": -1.0},
        "elbow_at_its_limits": {"expression": "elbow", "behaviour": "position_limit",
                                "lower": -3.0718, "upper": -0.0698},
        # ... and velocities are not positions: only position_limit bounds are checked
        "elbow_speed": {"expression": "elbow", "behaviour": "velocity_limit", "lower": -5.0, "upper": 5.0},
    })
    assert errors == [(f"constraints.elbow_limit.{side}", msg)]


def test_star_joint_limit_is_checked_on_every_controlled_joint(urdf):
    errors = _check_errors(urdf, {"arm_box": {"expression": "joints", "behaviour": "position_limit",
                                              "lower": -1.8, "upper": "limit"}})
    kin = make_kinematics(urdf)
    outside = [j for j, lo in zip(kin.controlled_joints, kin.lower_limits) if -1.8 < lo]
    assert outside == ["panda_joint2", "panda_joint6", "panda_finger_joint1"]
    assert errors == [("constraints.arm_box.lower", f"-1.8 is outside {j}'s range [{lo:.6g}, {hi:.6g}]: it would never bind")
                      for j, lo, hi in zip(kin.controlled_joints, kin.lower_limits, kin.upper_limits) if j in outside]
    assert errors[0][1] == "-1.8 is outside panda_joint2's range [-1.7628, 1.7628]: it would never bind"


def test_a_name_order_with_continuous_joints_sets_every_joint():
    """A wheeled base's order of names holds continuous joints (the wheels): the others are
    scattered in one call, the wheels set apart; the configuration is each joint's value
    ((cos, sin) for a wheel, whose angle is kept as given)."""
    kin = RobotKinematics(str(erd.load("tiago").urdf), controlled_joints=["torso_lift_joint", "arm_1_joint"])
    names = kin.joint_names
    rng = np.random.default_rng(0)
    for values in (rng.uniform(-1.0, 1.0, len(names)), list(rng.uniform(-1.0, 1.0, len(names)))):
        values[names.index("wheel_left_joint")] = 4.0  # beyond π
        kin.set_ordered_positions(names, values)
        expected = pin.neutral(kin.model)
        for name, v in zip(names, values):
            joint = kin.model.joints[kin.model.getJointId(name)]
            expected[joint.idx_q:joint.idx_q + joint.nq] = (np.cos(v), np.sin(v)) if joint.nq == 2 else v
        assert np.array_equal(kin.q, expected)
        assert kin.joint_positions() == pytest.approx(dict(zip(names, values)))


def _started(urdf, program, task: str = "approach"):
    """(kinematics, controller, q) at START with ``task`` started at t = 0 (daqp)."""
    kin = make_kinematics(urdf)
    ctrl = make_controller(kin, program, "daqp")
    q = np.array(START, float)
    set_q(kin, q)
    ctrl.check()
    ctrl.new_step(np.zeros(kin.n))
    ctrl.start_task(task, 0.0)
    return kin, ctrl, q


def test_a_constraint_in_two_tasks_in_a_row_keeps_its_trajectory(urdf, drawer):
    """approach_x (a trajectory to the handle) is in the approach task and again in the
    next one: there its set-point goes on from where it was, it does not start again from
    the measured value; a constraint only the next task has starts there."""
    data = drawer.model_dump(mode="json", exclude_unset=True)
    data["tasks"]["approach_more"] = dict(data["tasks"]["approach"], primary=[
        "align_grasp_axis", "normal_perp_x", "normal_perp_y", "approach_x", "approach_y", "approach_z", "close_gripper"])
    kin, ctrl, q = _started(urdf, program_from_data(data))
    t, qdot = 0.0, np.zeros(kin.n)
    for _ in range(60):  # 0.5 s: the profiles are under way
        set_q(kin, q)
        ctrl.new_step(qdot)
        qdot = np.asarray(ctrl.step(t, DT).qdot, float)
        q, t = q + qdot * DT, t + DT
    set_q(kin, q)
    ctrl.new_step(qdot)
    x_before = ctrl.last_setpoints["approach_x"]
    measured = ctrl.expression_value("grasp_on_handle_x").value
    ctrl.start_task("approach_more", t)
    ctrl.step(t, DT)
    assert ctrl.last_setpoints["approach_x"] == pytest.approx(x_before, abs=1e-3)
    assert abs(ctrl.last_setpoints["approach_x"] - measured) > 5e-3  # it is not the restart's
    finger = ctrl.expression_value("finger_distance").value
    assert ctrl.last_setpoints["close_gripper"] == pytest.approx(finger)  # new here: starts at the value


def test_a_recorders_values_of_every_expression_are_the_steps_own(urdf, drawer):
    """expression_values (one batch of the program's expressions, for the trace) gives the
    numbers expression_value gives, for the active task's expressions and the others, at
    every step of a task and after the next one starts."""
    kin, ctrl, q = _started(urdf, drawer)
    names = [n for n, e in drawer.expressions.items() if not (getattr(e, "joint", None) == "*")]
    t, qdot = 0.0, np.zeros(kin.n)
    for i in range(90):
        if i == 60:
            ctrl.start_task("grasp", t)
        set_q(kin, q)
        ctrl.new_step(qdot)
        qdot = np.asarray(ctrl.step(t, DT).qdot, float)
        recorded = ctrl.expression_values(names)  # first: before anything else reads them
        assert recorded == pytest.approx([ctrl.expression_value(n).value for n in names], abs=1e-12, rel=0)
        q, t = q + qdot * DT, t + DT
