"""Force behaviours in the physics: the shipped press program holds a 5 N contact force.

The program (examples/programs/press_drawer_front.yaml) brings the closed gripper to the
drawer's front panel beside the handle and then runs a physical-interaction constraint with
a -5 N set-point (the robot pushes into the panel) under a 20 N force limit.  The force is
the one measured in the simulation (the wrench the contacts apply to the hand).
"""
from pathlib import Path

import numpy as np
import pytest

from controller.language import load_program
from planner.runner import RunConfig, run_program

PROGRAM = Path(__file__).resolve().parents[1] / "examples" / "programs" / "press_drawer_front.yaml"


@pytest.fixture(scope="module", params=["panda", "pr2"])
def press_run(request):
    return request.param, run_program(load_program(PROGRAM), RunConfig(robot=request.param, seed=1),
                                       progress=lambda m: None)


def test_press_reaches_and_holds_the_force_setpoint(press_run):
    robot, res = press_run
    assert res.success, (robot, res.final_state, res.transitions)
    assert [t["to"] for t in res.transitions] == ["press", "success"]
    col = {name: i for i, name in enumerate(res.trace_header)}
    rows = [r for r in res.trace if r[1] == "press"]
    t = np.array([r[0] for r in rows])
    force = np.array([r[col["force.press"]] for r in rows])
    setpoint = np.array([r[col["setpoint.press"]] for r in rows])
    assert setpoint[-1] == pytest.approx(-5.0)
    settled = t > t[-1] - 2.0  # the last two seconds of the press
    assert np.mean(force[settled]) == pytest.approx(-5.0, abs=0.5)
    assert np.std(force[settled]) < 0.3
    # the approach stops short of the panel (the fingertips of both robots reach beyond the
    # grasp centre differently): contact is made under force control, never above the limit
    assert np.min(force) > -20.0
    # the panel was pressed, not pushed away: the drawer stays closed
    assert abs(res.scene_values["chest/drawer_joint"]) < 1e-3


def test_before_contact_the_force_is_zero(press_run):
    _, res = press_run
    col = {name: i for i, name in enumerate(res.trace_header)}
    approach = [r for r in res.trace if r[1] == "approach"]
    assert approach and all(np.isnan(r[col["force.press"]]) for r in approach)  # not active yet
