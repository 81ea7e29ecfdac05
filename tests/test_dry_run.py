"""The kinematic dry run (planner/dry_run.py) and its grasp stand-in (planner/grasp_standin.py).

The dry run must pass where the physics succeeds (the shipped drawer program on the panda)
and fail, naming the state, the monitor and how far it stayed, where the geometry rules the
program out: a handle out of reach, an opening beyond the drawer's travel, a grasp beside
the bar.  What only the physics can tell (a force-regulating state, a goal on an object
that nothing gripped moves) is not checked, and it says so.  The command line runs it
before the simulation (``run``) and after a feasible answer for a scene (``feasible
--placement``).  Each dry run here is a few hundred kinematic steps at 60 Hz.
"""
from __future__ import annotations

import copy
import json
import math
import types
from pathlib import Path

import numpy as np
import pytest

from controller.language import load_program, program_from_data
from planner import dry_run as dr
from planner.cli import main
from planner.grasp_standin import GraspStandIn, joint_after_tool, solids_of

REPO = Path(__file__).resolve().parents[1]
DRAWER = REPO / "tests" / "data" / "drawer_program.json"
PRESS = REPO / "examples" / "programs" / "press_drawer_front.yaml"


@pytest.fixture(scope="module")
def kb():
    from ontology.kb import KnowledgeBase

    return KnowledgeBase.load()


@pytest.fixture(scope="module")
def panda(kb):
    from sim.platform import PlatformModel

    return PlatformModel.from_kb(kb, "panda")


@pytest.fixture(scope="module")
def chest(kb):
    from sim.scene import object_model

    return object_model(kb, "chest_of_drawers")


def drawer_data() -> dict:
    return json.loads(DRAWER.read_text())


def handle_moved(data: dict, offset) -> dict:
    """The drawer program aimed at a point ``offset`` (handle frame) from the handle."""
    d = copy.deepcopy(data)
    for k in ("handle_axis_x", "handle_axis_y", "handle_axis_z"):
        d["primitives"][k]["entity"]["origin"] = list(offset)
    d["primitives"]["handle_position"]["entity"].update(x=offset[0], y=offset[1], z=offset[2])
    return d


def handle_too_high() -> dict:
    """The handle 1 m above the real one (the handle frame's y axis points down): out of the
    panda's reach."""
    return handle_moved(drawer_data(), (0.0, -1.0, 0.0))


def dry(program, platform, model, seed=0):
    return dr.dry_run(program, platform, [model], seed=seed)


# --- where the physics succeeds -------------------------------------------------------------

def test_the_drawer_program_is_reached_on_the_panda(panda, chest):
    d = dry(program_from_data(drawer_data()), panda, chest)
    assert d.ok and d.complete and d.final_state == "success"
    assert d.path == ["S.1", "S.2", "S.3", "success"]
    assert [(s.state, s.status, s.event) for s in d.states] == [
        ("S.1", dr.REACHED, "approached"), ("S.2", dr.REACHED, "grasped"), ("S.3", dr.REACHED, "opened")]
    s1, s2, s3 = d.states
    assert s1.goals[0].monitor == "at_handle" and s1.goals[0].closest < 0.008
    # the pads stopped on the bar (2 cm thick), pressing: the grip force passed 5 N
    assert s2.fired[0].monitor == "fingers_closed" and s2.fired[0].final > 5.0
    assert "chest/handle" in s3.holding and "drawer_joint" in s3.holding
    # the drawer followed the hand: the handle moved 18 cm from its closed position
    assert s3.fired[0].monitor == "drawer_open" and s3.fired[0].final > 0.18
    assert d.steps == round(d.sim_time_s * dr.DRY_RUN_RATE)
    assert "S.1 -> S.2 -> S.3 -> success reached" in d.summary() and "s wall" in d.summary()
    assert d.reasons() == []
    assert json.loads(json.dumps(d.to_json()))["states"][2]["event"] == "opened"


# --- where the geometry rules it out --------------------------------------------------------

def test_a_handle_out_of_reach_stalls_in_the_approach(panda, chest):
    d = dry(program_from_data(handle_too_high()), panda, chest)
    assert not d.ok and not d.complete
    f = d.failure
    assert f.state == "S.1" and f.status == dr.STALLED
    assert f.duration_s < 20.0  # it stopped before the state's timeout: no progress, no motion
    gap = f.goals[0]
    assert gap.monitor == "at_handle" and gap.reads == "grasp_to_handle" and gap.condition == "< 0.008"
    assert gap.gap > 0.5 and gap.gap == pytest.approx(gap.closest - 0.008)
    assert any(u.startswith("approach_y") for u in f.unmet)  # the 1 m the hand cannot climb
    text = "\n".join(d.reasons())
    assert "S.1 (task approach) stalled" in text and "at_handle (grasp_to_handle < 0.008) stayed" in text
    assert d.summary().startswith("dry run: S.1 FAILED")
    help_text = "\n".join(d.request_for_help("open_drawer on chest_of_drawers"))
    assert "with panda here (seed 0, near). Please help." in help_text and "--no-feasibility-check" in help_text


def test_an_opening_beyond_the_travel_stalls_with_the_drawer_in_the_hand(panda, chest):
    data = drawer_data()
    data["monitors"]["drawer_open"]["lower"] = 0.8  # the drawer travels 0.30 m, the pull aims at 0.20
    d = dry(program_from_data(data), panda, chest)
    f = d.failure
    assert [s.status for s in d.states] == [dr.REACHED, dr.REACHED, dr.STALLED] and f.state == "S.3"
    gap = f.goals[0]
    assert gap.monitor == "drawer_open" and gap.closest == pytest.approx(0.20, abs=0.01)
    assert gap.gap == pytest.approx(0.8 - gap.closest)
    assert "drawer_joint" in f.holding


def test_a_grasp_in_front_of_the_bar_closes_on_nothing(panda, chest):
    data = drawer_data()
    data["constraints"]["approach_x"]["target"] = 0.05  # 5 cm out of the drawer, in front of the bar
    data["constraints"]["hold_x"]["target"] = 0.05
    data["monitors"]["at_handle"]["upper"] = 0.06
    d = dry(program_from_data(data), panda, chest)
    f = d.failure
    assert (f.state, f.status, f.event, f.target) == ("S.2", dr.FAILED, "missed", "failure")
    assert f.fired[0].monitor == "grasp_missed" and f.fired[0].final < 0.008
    assert f.holding == "nothing"


# --- what only the physics can tell ---------------------------------------------------------

def test_a_force_regulating_state_is_not_checked(panda, chest):
    d = dry(load_program(PRESS), panda, chest)
    assert d.ok and not d.complete
    assert [(s.state, s.status) for s in d.states] == [("approach", dr.REACHED), ("press", dr.NOT_CHECKED)]
    assert "physical_interaction" in d.states[-1].note and "press not checked" in d.summary()


def test_a_goal_on_an_object_nothing_gripped_is_not_checked(panda, chest):
    data = drawer_data()  # S.1 waits for the drawer to open, which only a push could do
    data["monitors"]["at_handle"] = {"type": "external", "variable": "chest/drawer_joint", "comparison": "GREATER",
                                     "lower": 0.1, "event": "approached"}
    d = dry(program_from_data(data), panda, chest)
    assert d.ok and not d.complete
    s = d.states[-1]
    assert (s.state, s.status) == ("S.1", dr.NOT_CHECKED) and "reads only chest" in s.note


# --- the stand-in's geometry ----------------------------------------------------------------

def test_the_gripped_joint_follows_the_tool():
    slide = types.SimpleNamespace(type="prismatic", lower=0.0, upper=0.3)
    x = np.array([1.0, 0.0, 0.0])
    # only the displacement along the axis moves a drawer, clamped at its travel
    assert joint_after_tool(slide, 0.05, [0, 0, 0], [0.1, 0.2, -0.3], [0, 0, 0], x) == pytest.approx(0.15)
    assert joint_after_tool(slide, 0.05, [0, 0, 0], [0.9, 0, 0], [0, 0, 0], x) == 0.3
    hinge = types.SimpleNamespace(type="revolute", lower=0.0, upper=1.9)
    z = np.array([0.0, 0.0, 1.0])
    a = math.radians(30)  # the tool turned 30 degrees about the hinge (and rose: not a turn)
    q = joint_after_tool(hinge, 0.2, [0.5, 0, 0], [0.5 * math.cos(a), 0.5 * math.sin(a), 0.4], [0, 0, 0], z)
    assert q == pytest.approx(0.2 + a)
    assert joint_after_tool(hinge, 0.2, [0.5, 0, 0], [0.5 * math.cos(a), -0.5 * math.sin(a), 0], [0, 0, 0], z) == 0.0


def test_a_solid_is_as_wide_as_the_pads_find_it(chest):
    bar = next(s for s in solids_of("chest", chest) if s.link == "handle")  # 2 x 2 x 20 cm
    R = np.eye(3)
    assert bar.width(np.array([1.0, 0, 0]), R) == pytest.approx(0.02)  # across the bar: its thickness
    assert bar.width(np.array([1.0, 1.0, 0]) / math.sqrt(2), R) == pytest.approx(0.02 * math.sqrt(2))
    assert bar.width(np.array([0, 0, 1.0]), R) == pytest.approx(0.2)
    assert bar.distance(np.array([0.005, 0, 0]), np.zeros(3), R) == 0.0  # inside
    assert bar.distance(np.array([0.03, 0, 0.1]), np.zeros(3), R) == pytest.approx(0.02)


def test_the_pads_press_with_the_motor_limit_through_the_fingers(panda):
    from planner.runner import make_kinematics

    kin = make_kinematics(panda, (0.0, 0.0, 0.0), 0.0)
    kin.set_joint_positions(panda.with_mimic(dict(panda.home)))
    grasp = GraspStandIn(panda, kin, {})
    assert grasp.active
    widths = grasp._widths
    assert np.all(np.diff(widths) > 0) and widths[0] == pytest.approx(0.0, abs=1e-3)
    assert widths[-1] == pytest.approx(panda.gripper.open_width, abs=0.005)
    # each finger slides by q: w = 2 q, so each pad presses with the motor's 20 N
    assert grasp.pad_force(0.02) == pytest.approx(panda.gripper.force, rel=1e-3)


@pytest.mark.parametrize("kind, bounds, x, gap", [
    ("LESS", {"upper": 0.008}, 0.5, 0.492), ("LESS", {"upper": 0.008}, 0.001, 0.0),
    ("GREATER", {"lower": 5.0}, 2.0, 3.0), ("IN_INTERVAL", {"lower": -0.02, "upper": 0.02}, 0.05, 0.03),
    ("OUT_INTERVAL", {"lower": -0.1, "upper": 0.1}, 0.02, 0.08), ("EQUAL", {"value": 1.0, "tolerance": 0.1}, 1.5, 0.4),
    ("LESS", {"upper": 0.008}, math.nan, math.inf),
])
def test_how_far_a_monitor_is_from_holding(kind, bounds, x, gap):
    from controller.monitors import Comparison

    assert dr._gap(Comparison(kind, **bounds), x) == pytest.approx(gap)


# --- the command line -----------------------------------------------------------------------

def test_run_stops_before_the_simulation_when_the_dry_run_fails(tmp_path, capsys):
    program = tmp_path / "high.json"
    program.write_text(json.dumps(handle_too_high()))
    out = tmp_path / "out"
    assert main(["run", "drawer", "--robot", "panda", "--program", str(program), "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert "robohow: I cannot do the program 'open_drawer' with panda here (seed 0, near). Please help." in err
    assert "S.1 (task approach) stalled" in err and "at_handle (grasp_to_handle < 0.008) stayed" in err
    assert "(to run it in simulation all the same: --no-feasibility-check)" in err
    assert not out.exists()  # nothing was simulated


def test_no_feasibility_check_skips_the_dry_run(tmp_path, capsys):
    program = tmp_path / "high.json"
    program.write_text(json.dumps(handle_too_high()))
    out = tmp_path / "out"
    assert main(["run", "drawer", "--robot", "panda", "--program", str(program), "--out", str(out),
                 "--no-feasibility-check", "--max-time", "0.5"]) == 1
    captured = capsys.readouterr()
    assert "dry run" not in captured.err and captured.out.startswith("FAILURE: S.1 -> failure")
    assert json.loads((out / "summary.json").read_text())["dry_run"] is None


def test_feasible_with_a_placement_adds_the_dry_run(capsys):
    assert main(["feasible", "open_drawer", "--robot", "panda", "--placement", "near", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["feasible"] is True
    assert data["dry_run"]["ok"] is True and data["dry_run"]["complete"] is True
    assert data["dry_run"]["seed"] == 0 and data["dry_run"]["path"] == ["S.1", "S.2", "S.3", "success"]
    assert main(["feasible", "open_drawer", "--robot", "panda"]) == 0  # no scene: no dry run
    assert "dry run" not in capsys.readouterr().out


def test_feasible_for_a_robot_the_simulation_does_not_run_keeps_the_symbolic_answer(capsys):
    assert main(["feasible", "open_drawer", "--robot", "boxy", "--seed", "1"]) == 0
    out = capsys.readouterr().out
    assert "dry run (seed 1, near): none:" in out and "reasoning only" in out
