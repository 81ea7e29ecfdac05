"""The dough scenario's seams (issue #9): the scene kind of rh:Dough builds the table, the
dough and the rolling pin from the knowledge base; the pin pressed into the dough in the
physics rolls the model and feels its force; the camera above the table measures the
outline as the model has it; the run's report pairs rolls with looks; a held object's
frames move with the tool.  The whole run (pick the pin up, roll until round) is in the
sweep-marked test at the end (``make test-sweep``)."""
from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from knowledge.reasoner import Reasoner

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def reasoner() -> Reasoner:
    return Reasoner.load()


@pytest.fixture(scope="module")
def plan(reasoner):
    from planner.plan import kb_plan

    f = reasoner.feasibility("roll_dough", robot="panda", obj="dough", placement="near", part=None)
    return kb_plan(reasoner, "roll_dough", obj="dough", robot="panda", placement="near", part=None, feasibility=f)


def _scene(plan, seed=1):
    from sim.scene import build_scene
    from sim.world import World

    world = World(gui=False, time_step=1.0 / 240.0)
    scene = build_scene(world, plan.platform, plan.models, seed=seed, placement="near", kinds=plan.kinds)
    return world, scene


def test_the_plan_brings_the_table_the_pin_the_camera_and_the_worlds_goal(plan):
    from planner.plan import no_dry_run

    assert [m.name for m in plan.models] == ["dough", "rolling_pin", "table"]
    assert plan.models[1].free_body and not plan.models[2].free_body
    assert len(plan.sources) == 1  # the camera above the table (the program watches dough/clear_views)
    goals = {c.value: (c.lower, c.upper) for c in plan.goal.conditions}
    assert goals == {"dough/circularity": (0.9, None), "dough/thickness": (0.005, 0.016),
                     "dough/volume_drift": (None, 1e-9)}
    assert "no dry run for a dough" in no_dry_run(plan, "near")


def test_the_scene_puts_the_dough_on_its_table_and_the_pin_beside_it(plan):
    from sim.dough_scene import TOOL_SHIFT
    from sim.scene import PlacementError, build_scene
    from sim.world import World

    world, scene = _scene(plan)
    try:
        dough, table, pin = (scene.objects[n] for n in ("dough", "table", "rolling_pin"))
        top = 0.75
        assert dough.centre[2] == pytest.approx(top)
        base = scene.robot.base_state()[0]
        assert base[2] == pytest.approx(top)  # the fixed-base arm is mounted on the table top
        lo, hi = plan.platform.work_surface.lower, plan.platform.work_surface.upper
        assert lo[0] - 1e-9 <= dough.centre[0] - base[0] <= hi[0] + 1e-9
        P, R = pin.link_pose("body")
        spot = table.link_pose("top")[0] + np.array([-0.15, -0.30, 0.0])
        assert np.all(np.abs(P[:2] - spot[:2]) <= TOOL_SHIFT + 1e-6)
        assert P[2] == pytest.approx(top + 0.03, abs=2e-3)  # lying on its roller
        values = scene.object_values()
        assert values["dough/circularity"] == pytest.approx(0.5, abs=0.01)
        assert values["dough/volume"] == pytest.approx(264.4e-6, rel=0.005)
        assert values["dough/rolls"] == 0.0 and values["dough/model_error"] == 0.0
        shape_P, shape_R = dough.link_pose("shape")
        assert shape_R[0, 0] >= 0.0 and abs(shape_R[2, 2] - 1.0) < 1e-9  # x along the minor axis, the way with x >= 0
    finally:
        world.close()
    world = World(gui=False, time_step=1.0 / 240.0)
    try:
        with pytest.raises(PlacementError, match="only the near placement"):
            build_scene(world, plan.platform, plan.models, seed=1, placement="far", kinds=plan.kinds)
    finally:
        world.close()


def test_talos_takes_the_pin_by_both_handles_from_across_the_table(reasoner, plan):
    """A robot with robot/left_tool gets the two-handed templates (rh:replacesTemplate): both
    hands on the handles, the left one kept where it took the pin relative to the right one;
    its scene lays the pin on the table's TwoHandedToolSpot, across in front of the dough.
    The panda's program names no second hand and its pin lies beside the dough."""
    from planner.plan import kb_plan
    from sim.dough_scene import TOOL_SHIFT, TOOL_YAW

    f = reasoner.feasibility("roll_dough", robot="talos", obj="dough", placement="near", part=None)
    talos = kb_plan(reasoner, "roll_dough", obj="dough", robot="talos", placement="near", part=None, feasibility=f)
    assert {"robot/left_tool", "robot/left_finger_left", "robot/left_finger_right"} <= talos.program.frames()
    assert [g.hand for g in talos.platform.grippers] == ["", "left_"]
    roll = talos.program.tasks["roll_out"]
    assert roll.holds == ["rolling_pin"] and "left_pin_lost" in roll.monitors
    assert {"press_down", "keep_left_along_tool_x", "keep_left_y_vs_tool_z", "close_left_gripper"} <= set(roll.primary)
    assert "both_closed" in talos.program.tasks["grasp"].monitors
    assert not any(fr.startswith("robot/left_") for fr in plan.program.frames())
    assert plan.platform.other_grippers == ()
    world, scene = _scene(talos, seed=1)
    try:
        table, pin = scene.objects["table"], scene.objects["rolling_pin"]
        P, R = pin.link_pose("body")
        spot = table.link_pose("top")[0] + np.array([-0.33, 0.0, 0.0])
        assert np.all(np.abs(P[:2] - spot[:2]) <= TOOL_SHIFT + 1e-6)
        across = math.atan2(R[1, 0], R[0, 0])  # its axis along the table's y: the left handle on the left
        assert abs(across - math.pi / 2) <= TOOL_YAW + 1e-6
    finally:
        world.close()


def test_a_pin_pressed_into_the_dough_rolls_the_model_and_is_pushed_back(plan):
    import pybullet as p

    from sim.bullet_robot import _set_base_link_pose

    world, scene = _scene(plan)
    try:
        dough, pin = scene.objects["dough"], scene.objects["rolling_pin"]
        v0 = dough.dough.volume
        c = dough.centre
        orn = p.getQuaternionFromEuler([0.0, 0.0, math.pi / 2])  # across x: it rolls along x
        cid = world.client
        p.changeDynamics(pin.id, -1, mass=0.0, physicsClientId=cid)  # held still: a hand would
        z = c[2] + 0.03 + 0.012  # its bottom 12 mm over the table, in the 20 mm dough
        _set_base_link_pose(pin.id, [c[0], c[1], z], orn, cid)  # by its axis, not its centre of mass
        world.step(2)
        assert dough.force > 5.0  # the dough pushes back where the pin sinks in
        for k in range(1, 40):  # moved along x, 2 mm a step
            _set_base_link_pose(pin.id, [c[0] + 0.002 * k, c[1], z], orn, cid)
            world.step(1)
        assert dough.rolls and dough.rolls[-1].displaced_m3 > 1e-6
        assert abs(dough.dough.volume - v0) <= 1e-12 * v0
        _set_base_link_pose(pin.id, [c[0], c[1], z + 0.1], orn, cid)
        world.step(1)
        assert dough.force == 0.0 and math.isfinite(dough.rolls[-1].t_end)  # lifted off: the roll is over
        assert scene.object_values()["dough/rolls"] == 1.0
    finally:
        world.close()


def test_the_camera_above_the_table_measures_the_outline_the_model_has(plan):
    world, scene = _scene(plan, seed=3)
    try:
        from planner.sensing import SceneTruth

        source = plan.sources[0](scene, SceneTruth(scene))
        source.update(0.0)
        m = source.measurement
        assert m is not None and source.clear_views == 1
        truth = scene.objects["dough"].outline()
        assert abs(m.major - truth.major) <= 0.002 and abs(m.minor - truth.minor) <= 0.002
        values = source.values()
        assert values["dough/circularity"] == pytest.approx(m.circularity)
        P, R = source.frames()["dough/shape"]
        assert np.linalg.norm(P[:2] - (scene.objects["dough"].centre[:2] + truth.centre)) < 0.002
        source.update(0.1)  # before its period: no new image
        assert len(source.log) == 1
    finally:
        world.close()


def test_a_held_objects_frame_moves_with_the_tool():
    """Task.holds: the frames of a held object get the tool's Jacobian, carried to them."""
    import example_robot_data as erd

    from controller.controller import TaskController
    from controller.kinematics import FrameAlias, RobotKinematics
    from controller.language import program_from_data

    kin = RobotKinematics(erd.load("panda").urdf, controlled_joints=[f"panda_joint{i}" for i in range(1, 8)],
                          aliases={"tool": FrameAlias("panda_hand_tcp")})
    kin.set_ordered_positions(kin.controlled_joints, np.array([0.1, -0.5, 0.2, -2.0, 0.1, 1.8, 0.7]))
    tool_at = kin.frame_state("robot/tool").position
    pin_at = tool_at + np.array([0.0, 0.0, -0.004])  # sits 4 mm under the pads' middle

    def prog(holds):
        return program_from_data({
            "robohow": 1, "name": "h",
            "primitives": {"pin": {"object_frame": "pin/body", "entity": {"type": "point", "x": 0.1, "y": 0, "z": 0}},
                           "floor": {"object_frame": "world", "entity": {"type": "plane", "origin": [0, 0, 0],
                                                                          "normal": [0, 0, 1]}}},
            "expressions": {"height": {"type": "point_plane_distance", "p1": "floor", "p2": "pin"}},
            "constraints": {"c": {"expression": "height", "behaviour": "positioning", "target": 0.5}},
            "tasks": {"t": {"primary": ["c"], "holds": holds}},
            "states": {"s": {"task": "t", "timeout": 1, "transitions": {"timeout": "done"}}},
            "initial": "s", "success": ["done"], "failure": ["failed"]})

    def objects(name):
        assert name == "pin/body"
        return pin_at, np.eye(3), np.zeros(3), np.zeros(3)

    free = TaskController(prog([]), kin, objects=objects)
    free.new_step()
    free.start_task("t", 0.0)
    assert not free.expression_value("height").jacobian.any()  # a frame in the world: no joint moves it
    held = TaskController(prog(["pin"]), kin, objects=objects)
    held.new_step()
    held.start_task("t", 0.0)
    J = held.expression_value("height").jacobian
    tool = kin.frame_state("robot/tool")
    d = pin_at + np.array([0.1, 0.0, 0.0]) - tool.position  # the point on the pin, from the tool
    expected = tool.jacobian[2] - np.cross(d, tool.jacobian[3:].T).T[2]  # z of v + ω × d
    assert J == pytest.approx(expected, abs=1e-9)
    assert held.expression_value("height").value == pytest.approx(pin_at[2])


def test_the_report_pairs_rolls_with_the_looks_after_them():
    from planner.dough_report import rolls_record

    sensing = {
        "simulation": {"dough": {"rolls": [
            {"t_start": 10.0, "t_end": 12.0, "stroke_directions_deg": [90.0], "displaced_cm3": 20.0,
             "mean_force_n": 11.0, "peak_force_n": 16.0},
            {"t_start": 14.0, "t_end": 16.0, "stroke_directions_deg": [-90.0], "displaced_cm3": 25.0,
             "mean_force_n": 13.0, "peak_force_n": 18.0},
            {"t_start": 30.0, "t_end": None, "stroke_directions_deg": [0.0], "displaced_cm3": 1.0,
             "mean_force_n": 1.0, "peak_force_n": 1.0}]}},
        "dough_vision": {"measured": 2, "log": [
            {"t": 0.0, "measured": True, "circularity": 0.5, "major_m": 0.2, "minor_m": 0.1},
            {"t": 13.0, "measured": False},
            {"t": 18.0, "measured": True, "circularity": 0.7, "major_m": 0.19, "minor_m": 0.133,
             "truth": {"major": 0.19, "minor": 0.134, "circularity": 0.705}, "axis_error_m": 0.001}]}}
    rolls = rolls_record(sensing, 15.0)
    assert len(rolls) == 1  # the unfinished press at 30 s is no roll
    r = rolls[0]
    assert r["presses"] == 2 and r["directions_deg"] == [90.0, -90.0] and r["displaced_cm3"] == 45.0
    assert r["mean_force_n"] == 12.0 and r["peak_force_n"] == 18.0 and r["set_point_n"] == 15.0
    assert r["circularity_before"] == 0.5 and r["measured"]["circularity"] == 0.7 and r["true"]["minor"] == 0.134
    assert rolls_record({"dough_vision": sensing["dough_vision"]}, 15.0) is None


def test_the_force_tracking_counts_the_steps_on_the_dough_and_those_where_it_is_regulated():
    """Over the rolling states' steps with the pin on the dough (model force > 0); regulated:
    those where the pin is not held at its guide (the task's position limit on geometry)."""
    from controller.language import program_from_data
    from planner.dough_report import force_tracking

    program = program_from_data({
        "robohow": 1, "name": "p",
        "primitives": {"up": {"object_frame": "world", "entity": {"type": "plane", "normal": {"x": 0, "y": 0, "z": 1}}},
                       "tool": {"object_frame": "robot/tool", "entity": {"type": "point"}}},
        "expressions": {"height": {"type": "point_plane_distance", "p1": "up", "p2": "tool"},
                        "along": {"type": "point_plane_distance", "p1": "up", "p2": "tool"}},
        "constraints": {"press": {"expression": "height", "behaviour": "physical_interaction", "force": -10.0},
                        "roll": {"expression": "along", "behaviour": "move_toward", "velocity": 0.05},
                        "guide": {"expression": "height", "behaviour": "position_limit", "lower": 0.03}},
        "tasks": {"rolling": {"safety": ["guide"], "primary": ["press", "roll"]},
                  "idle": {"primary": ["roll"]}},
        "states": {"S.1": {"task": "rolling", "timeout": 1, "transitions": {"timeout": "S.2"}},
                   "S.2": {"task": "idle", "timeout": 1, "transitions": {"timeout": "done"}}},
        "initial": "S.1", "success": ["done"], "failure": ["fail"]})
    header = ["t", "state", "height", "force.press", "setpoint.press", "scene.dough/rolling_force"]
    rows = [[0.0, "S.1", 0.040, -8.0, -10.0, 8.0],   # pressing, free: error 2
            [0.1, "S.1", 0.040, -12.0, -10.0, 12.0],  # free: error -2
            [0.2, "S.1", 0.0305, -4.0, -10.0, 4.0],   # at the guide: error 6, not regulated
            [0.3, "S.1", 0.050, -0.5, -10.0, 0.0],    # off the dough: not counted
            [0.4, "S.2", 0.040, 0.0, "", 3.0]]        # not a rolling state
    out = force_tracking(program, header, rows)["press"]
    assert out["steps"] == 3 and out["rms_error_n"] == pytest.approx(math.sqrt((4 + 4 + 36) / 3), abs=1e-3)
    assert out["regulated"] == {"rms_error_n": 2.0, "rms_error_fraction": 0.2, "steps": 2}


@pytest.mark.sweep
@pytest.mark.parametrize("robot, obj", [("panda", "dough"), ("panda", "small_dough"), ("talos", "dough")])
def test_a_robot_rolls_a_dough_round(tmp_path, robot, obj):
    """robohow run roll_dough --robot R --seed 1: the pin picked up (by TALOS in both hands),
    the dough rolled until the camera says it is round, judged by the model (and the second
    dough, added with kb add).  TALOS' outcomes are sensitive to round-off (the README); seed 1
    succeeds with and without this machine's OPENBLAS_CORETYPE, and this runs without it."""
    env = {"ROBOHOW_KB": str(tmp_path / "kb"), "PATH": "/usr/bin:/bin"}
    (tmp_path / "kb").mkdir()
    py = [sys.executable, "-m", "planner.cli"]
    if obj == "small_dough":
        subprocess.run(py + ["kb", "add", str(REPO / "examples" / "small_dough.ttl")], cwd=REPO, env=env, check=True,
                       capture_output=True)
    out = tmp_path / "run"
    r = subprocess.run(py + ["run", "roll_dough", "--object", obj, "--robot", robot, "--seed", "1", "--out", str(out)],
                       cwd=REPO, env=env, capture_output=True, text=True, timeout=1200)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    s = json.loads((out / "summary.json").read_text())
    assert s["success"] and s["world"]["met"]
    assert 1 <= len(s["rolls"]) <= 5
    assert all(abs(x["measured"]["circularity"] - x["true"]["circularity"]) < 0.03 for x in s["rolls"])


def test_a_runs_summary_gets_its_object_kinds_report_and_no_other():
    """robohow run adds the dough's rolls and force tracking through planner.reports (by the
    scene kind's knowledge-base class), and nothing for a kind that has no report."""
    from types import SimpleNamespace

    from planner.reports import run_reports
    from sim.dough_scene import DoughKind
    from sim.scene import ArticulatedKind

    program = SimpleNamespace(constraints={}, tasks={}, states={})
    result = SimpleNamespace(trace_header=["t", "state"], trace=[], sensing={
        "simulation": {"dough": {"rolls": [{"t_start": 1.0, "t_end": 2.0, "stroke_directions_deg": [0.0],
                                             "displaced_cm3": 3.0, "mean_force_n": 9.0, "peak_force_n": 12.0}]}},
        "dough_vision": {"measured": 1, "log": [{"t": 3.0, "measured": True, "circularity": 0.6}]}})
    report = run_reports([DoughKind(), ArticulatedKind()], program, result)
    assert list(report) == ["rolls"] and report["rolls"][0]["measured"]["circularity"] == 0.6
    assert run_reports([ArticulatedKind()], program, result) == {}


def test_showing_the_dough_again_and_again_costs_no_memory(plan):
    """The height field is replaced in place: a hundred new pictures of the dough (a long
    run's worth) leave the process's memory where it was (a new field each time leaked
    about 24 MB in PyBullet), and the camera sees the last one."""
    import os

    def rss_mb() -> float:
        return int(open("/proc/self/statm").read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2 ** 20

    world, scene = _scene(plan, seed=3)
    try:
        from planner.sensing import SceneTruth

        body = scene.objects["dough"]
        body.show()
        before = rss_mb()
        for _ in range(100):
            body.show()
        assert rss_mb() - before < 100
        full = body.outline()
        h = body.dough.h
        h[: h.shape[0] // 2, :] = 0.0  # half of the dough gone: the picture must say so
        body._version += 1  # the model changed outside the physics (as show's callers do)
        body.show()
        half = body.outline()
        assert min(abs(half.major - full.major), abs(half.minor - full.minor)) > 0.01
        source = plan.sources[0](scene, SceneTruth(scene))
        source.update(0.0)
        m = source.measurement
        assert abs(m.major - half.major) <= 0.003 and abs(m.minor - half.minor) <= 0.003
    finally:
        world.close()
