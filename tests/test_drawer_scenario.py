"""End-to-end: the open-a-drawer program (§7) that the knowledge base emits succeeds
headless on both robots.

``robohow run drawer`` asks the knowledge base whether the robot can open the chest's
drawer, takes the program it emits and runs it.  The same program, unchanged, runs on the
Panda and the PR2 on several seeds (each seed puts the chest somewhere else in the robot's
reach, with a different yaw).  Each run goes through the CLI in-process
(``planner.cli.main``) and is checked on what it leaves on disk: summary.json,
program.json, trace.csv, expressions.png.
"""
from __future__ import annotations

import contextlib
import csv
import io
import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from controller.language import JointExpression, load_program, program_from_data
from planner.cli import main
from planner.runner import RunConfig, run_program

DRAWER = Path(__file__).resolve().parent / "data" / "drawer_program.json"
ROBOTS = ("panda", "pr2")
SEEDS = (0, 1, 2)
DRAWER_TRAVEL = 0.30  # [m]
MIN_OPENING = 0.15  # [m]
EXPECTED_PATH = [("S.1", "S.2", "approached"), ("S.2", "S.3", "grasped"), ("S.3", "success", "opened")]
SUMMARY_KEYS = {"success", "robot_success", "world", "task", "object", "robot", "seed", "program",
                "program_name", "feasibility", "final_state", "sim_time_s", "sim_time_budget_s", "wall_time_s",
                "transitions", "q_final", "scene_values", "interrupted", "placement", "scene"}


@dataclass
class Run:
    robot: str
    seed: int
    rc: int
    out: Path
    stdout: str
    summary: dict
    header: list[str]
    rows: list[dict]

    def column(self, name: str) -> np.ndarray:
        return np.array([math.nan if r[name] == "" else float(r[name]) for r in self.rows])


@pytest.fixture(scope="module")
def program():
    return load_program(DRAWER)


@pytest.fixture(scope="module", params=[(r, s) for r in ROBOTS for s in SEEDS],
                ids=[f"{r}-seed{s}" for r in ROBOTS for s in SEEDS])
def run(request, tmp_path_factory) -> Run:
    robot, seed = request.param
    out = tmp_path_factory.mktemp(f"{robot}-seed{seed}")
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        rc = main(["run", "drawer", "--robot", robot, "--seed", str(seed), "--out", str(out), "--quiet"])
    summary = json.loads((out / "summary.json").read_text())
    with (out / "trace.csv").open(newline="") as fh:
        reader = csv.reader(fh)
        header = next(reader)
        raw = list(reader)
    rows = [dict(zip(header, r)) for r in raw]
    assert all(len(r) == len(header) for r in raw), "ragged trace.csv"
    return Run(robot, seed, rc, out, buf.getvalue(), summary, header, rows)


# --- summary.json ---------------------------------------------------------------------------

def test_the_dry_run_before_it_took_the_run_s_path(run):
    """The kinematic dry run (planner/dry_run.py) ran first and went the same way."""
    d = run.summary["dry_run"]
    assert d["ok"] is True and d["complete"] is True
    assert d["path"] == [run.summary["transitions"][0]["from"]] + [tr["to"] for tr in run.summary["transitions"]]


def test_run_succeeds_with_the_emitted_program(run):
    s = run.summary
    assert run.rc == 0, (s["final_state"], s["transitions"], s.get("faults"))
    assert run.stdout.startswith("SUCCESS: S.1 -> S.2 -> S.3 -> success")
    assert SUMMARY_KEYS <= set(s)
    assert s["success"] is True and s["robot_success"] is True and s["interrupted"] is False
    assert s["final_state"] == "success"
    # the world judges too: the drawer is open by the task's goal, measured in the physics
    assert s["world"]["goal"] == "chest/drawer_joint >= 0.18" and s["world"]["met"] is True
    assert s["world"]["value"] == s["scene_values"]["chest/drawer_joint"] >= 0.18
    assert (s["task"], s["object"], s["robot"], s["seed"]) == ("open_drawer", "chest_of_drawers", run.robot, run.seed)
    assert s["program"] == "knowledge base" and s["feasibility"]["feasible"] is True
    # the program that ran is the knowledge base's, which tests/test_knowledge.py holds equal
    # to the frozen copy the controller tests use, with the platform's safety constraints
    from knowledge.reasoner import Reasoner, merge_platform

    expected = merge_platform(json.loads(DRAWER.read_text()), Reasoner.load().platform_fragment(run.robot))
    assert json.loads((run.out / "program.json").read_text()) == expected
    assert 0 < s["sim_time_s"] < 40.0 and s["wall_time_s"] > 0


def test_transitions_follow_s1_s2_s3_success(run):
    trs = run.summary["transitions"]
    assert all(set(tr) >= {"t", "from", "to", "event"} for tr in trs)
    assert [(tr["from"], tr["to"], tr["event"]) for tr in trs] == EXPECTED_PATH
    times = [tr["t"] for tr in trs]
    assert 0 < times[0] < times[1] < times[2] <= run.summary["sim_time_s"]


def test_drawer_opened_through_the_physics(run):
    opening = run.summary["scene_values"]["chest/drawer_joint"]
    assert MIN_OPENING <= opening <= DRAWER_TRAVEL + 1e-6
    # it was closed at the start and the robot opened it in S.3 (not before)
    drawer = run.column("scene.chest/drawer_joint")
    states = [r["state"] for r in run.rows]
    assert drawer[0] == pytest.approx(0.0, abs=1e-3)
    before = drawer[[s in ("S.1", "S.2") for s in states]]
    assert before.max() < 0.01
    assert drawer[-1] >= MIN_OPENING


def test_q_final_within_urdf_limits(run):
    import pinocchio as pin

    from ontology.kb import KnowledgeBase
    from sim.platform import PlatformModel

    desc = PlatformModel.from_kb(KnowledgeBase.load(), run.robot)
    model = pin.buildModelFromUrdf(desc.urdf)
    q = run.summary["q_final"]
    assert all(math.isfinite(v) for v in q.values())
    checked = 0
    for name in desc.controlled_joints:
        assert name in q, f"controlled joint {name} missing from q_final"
        jid = model.getJointId(name)
        assert jid < model.njoints, name
        if model.joints[jid].nq != 1:  # continuous joint (cos, sin): no position limit
            continue
        i = model.idx_qs[jid]
        lo, hi = model.lowerPositionLimit[i], model.upperPositionLimit[i]
        assert lo - 1e-3 <= q[name] <= hi + 1e-3, f"{name} = {q[name]:.4f} outside [{lo:.4f}, {hi:.4f}]"
        checked += 1
    assert checked >= 6


# --- trace.csv ------------------------------------------------------------------------------

def test_trace_has_a_column_per_expression_and_monitor(run, program):
    header = run.header
    assert header[:2] == ["t", "state"]
    assert len(set(header)) == len(header), "duplicate trace columns"
    for name, expr in program.expressions.items():
        if isinstance(expr, JointExpression) and expr.joint == "*":
            assert name not in header
        else:
            assert name in header, f"no trace column for expression {name}"
    for name in program.monitors:
        assert f"monitor.{name}" in header, f"no trace column for monitor {name}"
    for name, c in program.constraints.items():  # every constraint's expression is traced
        expr = program.expressions[c.expression]
        if not (isinstance(expr, JointExpression) and expr.joint == "*"):
            assert c.expression in header


def test_trace_rows_in_time_and_state_order(run):
    t = run.column("t")
    assert len(t) > 100
    assert t[0] == 0.0
    assert np.all(np.diff(t) > 0), "trace time is not strictly increasing"
    assert t[-1] <= run.summary["sim_time_s"] + 1e-9
    states = [r["state"] for r in run.rows]
    visited = [s for k, s in enumerate(states) if k == 0 or s != states[k - 1]]
    assert visited == ["S.1", "S.2", "S.3", "success"]  # the last row: the terminal instant
    # the state machine acts before the step is commanded: the first row of a state is at
    # the time of the transition that entered it (summary.json)
    for tr in run.summary["transitions"][:2]:
        first = next(k for k, s in enumerate(states) if s == tr["to"])
        assert t[first] == pytest.approx(tr["t"], abs=1e-5)
        assert states[first - 1] == tr["from"]


def test_trace_values_are_finite_and_monitors_match(run, program):
    for name, expr in program.expressions.items():
        if name in run.header:
            assert np.all(np.isfinite(run.column(name))), f"non-finite values of {name}"
    for name, m in program.monitors.items():
        mon = run.column(f"monitor.{name}")
        assert np.all(np.isfinite(mon)), name
        if m.type == "expression" and m.variable == "POS":
            np.testing.assert_allclose(mon, run.column(m.expression), rtol=1e-5, atol=1e-9)
        elif m.type == "external":
            np.testing.assert_allclose(mon, run.column(f"scene.{m.variable}"), rtol=1e-5, atol=1e-9)


def test_transitions_fired_by_their_monitors(run, program):
    """At each transition the monitor that raises the event meets its threshold in the trace
    (the row at the transition's instant: recorded after the switch, same measurements)."""
    t = run.column("t")
    for tr in run.summary["transitions"]:
        k = int(np.argmin(np.abs(t - tr["t"])))
        assert abs(t[k] - tr["t"]) < 1e-5 and run.rows[k]["state"] == tr["to"]
        assert run.rows[k - 1]["state"] == tr["from"]
        task = program.tasks[program.states[tr["from"]].task]
        raising = [n for n in task.monitors if program.monitors[n].event == tr["event"]]
        assert raising
        ok = []
        for n in raising:
            m, v = program.monitors[n], float(run.rows[k][f"monitor.{n}"])
            ok.append((m.lower is None or v > m.lower) and (m.upper is None or v < m.upper))
        assert any(ok), (tr, {n: run.rows[k][f"monitor.{n}"] for n in raising})


# --- expressions.png ------------------------------------------------------------------------

def test_expressions_plot_written(run):
    from PIL import Image

    png = run.out / "expressions.png"
    with Image.open(png) as im:
        assert im.format == "PNG"
        assert im.size[0] >= 600 and im.size[1] >= 400
        grey = im.convert("L")
        assert sum(1 for n in grey.histogram() if n) > 10  # not blank
    assert not (run.out / "run.gif").exists()


# --- seeds ----------------------------------------------------------------------------------

def _short_program():
    d = json.loads(DRAWER.read_text())
    d["states"]["S.1"]["timeout"] = 0.25
    return program_from_data(d)


def test_same_seed_same_run_and_seeds_differ():
    program = _short_program()
    quiet = lambda m: None  # noqa: E731
    a = run_program(program, RunConfig(robot="panda", seed=4), progress=quiet)
    b = run_program(program, RunConfig(robot="panda", seed=4), progress=quiet)
    c = run_program(program, RunConfig(robot="panda", seed=5), progress=quiet)
    assert a.trace_header == b.trace_header == c.trace_header
    assert a.trace == b.trace
    assert a.q_final == b.q_final
    assert a.trace[0][2:] != c.trace[0][2:]  # another handle pose


# --- composite monitors through the runner ---------------------------------------------------

def test_composite_monitors_in_a_run_and_its_trace():
    """The runner reads a composite's value through the controller (1.0 / 0.0 in the trace)
    and its event ends the state: "give_up" = late (0.1 s in the state) OR at the handle."""
    d = json.loads(DRAWER.read_text())
    d["monitors"].update(
        late={"type": "external", "variable": "state_time", "comparison": "GREATER", "lower": 0.1,
              "event": "late"},
        give_up={"type": "any", "monitors": ["late", "at_handle"], "event": "give_up"},
        never={"type": "all", "monitors": ["late", "at_handle"], "event": "never"})
    d["tasks"]["approach"]["monitors"] = ["give_up", "never"]
    d["states"]["S.1"]["transitions"] = {"give_up": "failure", "never": "S.2"}
    res = run_program(program_from_data(d), RunConfig(robot="panda", seed=0), progress=lambda m: None)
    col = {name: i for i, name in enumerate(res.trace_header)}
    t = np.array([row[col["t"]] for row in res.trace])
    give_up = np.array([row[col["monitor.give_up"]] for row in res.trace])
    never = np.array([row[col["monitor.never"]] for row in res.trace])
    late = np.array([row[col["monitor.late"]] for row in res.trace])
    (tr,) = res.transitions
    assert (tr["from"], tr["to"], tr["event"]) == ("S.1", "failure", "give_up")
    assert tr["t"] == pytest.approx(t[t > 0.1][0], abs=1e-6)  # the first instant after 0.1 s
    s1 = np.array([row[col["state"]] == "S.1" for row in res.trace])
    np.testing.assert_array_equal(give_up[s1], (late[s1] > 0.1).astype(float))
    np.testing.assert_array_equal(never, np.zeros(len(never)))  # far from the handle throughout
    assert not res.success
