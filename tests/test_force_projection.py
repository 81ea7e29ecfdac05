"""The generalised force along an expression, from a wrench measured at the wrist."""
import example_robot_data as erd
import numpy as np
import pytest

from controller.controller import TaskController
from controller.kinematics import FrameAlias, RobotKinematics
from controller.language import program_from_data

P = lambda frame, **e: {"object_frame": frame, "entity": e}  # noqa: E731


def _controller(wrench, tasks=None):
    kin = RobotKinematics(erd.load("panda").urdf, controlled_joints=[f"panda_joint{i}" for i in range(1, 8)],
                          aliases={"tool": FrameAlias("panda_hand_tcp"), "sensor": FrameAlias("panda_hand")})
    program = program_from_data({
        "robohow": 1, "name": "f",
        "primitives": {
            "tip": P("robot/tool", type="point", x=0, y=0, z=0),
            "axis": P("world", type="line", origin=[0, 0, 0], direction=[0, 0.6, 0.8]),
            "tool_z": P("robot/tool", type="versor", x=0, y=0, z=1),
            "up": P("world", type="versor", x=0, y=0, z=1),
        },
        "expressions": {"along": {"type": "point_on_line_projection", "p1": "axis", "p2": "tip"},
                        "tilt": {"type": "versor_versor_angle", "p1": "tool_z", "p2": "up"}},
        "constraints": {"c": {"expression": "along", "behaviour": "positioning", "target": 0.0}},
        "tasks": tasks or {"t": {"primary": ["c"]}},
        "states": {"s": {"task": "t", "timeout": 1, "transitions": {"timeout": "done"}}},
        "initial": "s", "success": ["done"], "failure": ["failed"]})
    tc = TaskController(program, kin, objects=lambda name: (_ for _ in ()).throw(KeyError(name)),
                        force_sensor=("robot/sensor", wrench))
    kin.set_ordered_positions(kin.controlled_joints, np.array([0.1, -0.5, 0.2, -2.0, 0.1, 1.8, 0.7]))
    tc.new_step()
    return tc, kin


@pytest.mark.parametrize("seed", range(5))
def test_point_expression_reads_the_force_along_its_gradient_exactly(seed):
    rng = np.random.default_rng(seed)
    F = rng.normal(scale=10.0, size=3)  # [N], applied by the environment at the tool point
    holder = {}
    tc, kin = _controller(lambda: holder["W"])
    c = kin.frame_state("robot/tool").position
    s = kin.frame_state("robot/sensor").position
    holder["W"] = np.concatenate((F, np.cross(c - s, F)))  # the same force, seen at the sensor
    n = np.array([0, 0.6, 0.8])
    # the robot applies -F; its component along the expression's gradient n
    assert tc.expression_force("along") == pytest.approx(-n @ F, rel=1e-9, abs=1e-9)


def test_a_force_across_the_gradient_reads_zero():
    holder = {}
    tc, kin = _controller(lambda: holder["W"])
    c = kin.frame_state("robot/tool").position
    s = kin.frame_state("robot/sensor").position
    F = 10.0 * np.array([1.0, 0.8, -0.6])  # orthogonal to n = (0, 0.6, 0.8)
    holder["W"] = np.concatenate((F, np.cross(c - s, F)))
    assert tc.expression_force("along") == pytest.approx(0.0, abs=1e-9)


def test_angle_expression_reads_a_torque():
    holder = {"W": np.concatenate((np.zeros(3), [0.0, 0.0, 0.0]))}
    tc, _ = _controller(lambda: holder["W"])
    assert tc.expression_force("tilt") == pytest.approx(0.0, abs=1e-12)
    holder["W"] = np.array([0, 0, 0, 1.0, -2.0, 0.5])  # a pure torque [Nm]
    tc.new_step()
    lam = tc.expression_force("tilt")
    assert np.isfinite(lam) and abs(lam) > 0.0
    assert abs(lam) <= np.linalg.norm(holder["W"][3:]) + 1e-9  # a component, never more


def test_a_task_that_tares_the_sensor_reads_from_its_start_and_the_zero_stays():
    """tare_force: the reading when the task starts (a held tool's weight) is the zero from
    then on, also in the tasks after it, until one tares again."""
    holder = {"W": np.array([0.0, 0.0, -5.9, 0.0, 0.0, 0.0])}  # a tool's weight pulls the hand down
    tc, kin = _controller(lambda: holder["W"], tasks={"t": {"primary": ["c"]},
                                                     "press": {"primary": ["c"], "tare_force": True}})
    tc.start_task("t", 0.0)
    weight = tc.expression_force("along")
    assert weight == pytest.approx(-np.array([0, 0.6, 0.8]) @ holder["W"][:3])  # not tared: the weight reads
    tc.start_task("press", 1.0)
    tc.new_step()
    assert tc.expression_force("along") == pytest.approx(0.0, abs=1e-9)
    holder["W"] = holder["W"] + np.array([0.0, 0.0, 15.0, 0.0, 0.0, 0.0])  # the dough pushes back 15 N
    c = kin.frame_state("robot/tool").position
    s = kin.frame_state("robot/sensor").position
    holder["W"][3:] = np.cross(c - s, holder["W"][:3] - np.array([0.0, 0.0, -5.9]))
    tc.new_step()
    assert tc.expression_force("along") == pytest.approx(-0.8 * 15.0, rel=1e-9)
    tc.start_task("t", 2.0)  # a task without tare keeps the zero
    tc.new_step()
    assert tc.expression_force("along") == pytest.approx(-0.8 * 15.0, rel=1e-9)
