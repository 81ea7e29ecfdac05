"""A legged platform walks (issue #8): the knowledge base emits quasi-static steps in the task
language for TALOS where a wheeled robot drives, each step on the stance sole's balance
template (support phases), and TALOS walks them standing free in the physics.

The knowledge-base tests read the emitted programs; the physics test runs the walk's forward
cycle (two steps, 10 cm) and judges it by the feet and the pelvis in PyBullet.  The whole
printer run on TALOS is in the sweep set (``test_talos_operates_the_printer_walking``).
"""
from __future__ import annotations

import math

import numpy as np
import pybullet as p
import pytest

from controller.language import program_from_data
from knowledge.reasoner import KnowledgeBaseError, Reasoner, merge_platform
from ontology.kb import KnowledgeBase
from planner.runner import RunConfig, simulate
from sim.platform import PlatformModel
from sim.scene import kind_for
from sim.world import World

QUIET = lambda m: None  # noqa: E731


@pytest.fixture(scope="module")
def kb():
    return KnowledgeBase.load()


@pytest.fixture(scope="module")
def reasoner(kb):
    return Reasoner(kb)


def _tasks_of(program):
    return [program["states"][s]["task"] for s in program["states"]]


def test_talos_walks_and_searches_by_steps_where_pr2_drives_and_turns(reasoner):
    """The printer program: pr2 keeps the go-to-object skill and the base turn; TALOS (legged
    locomotion) gets the step search and the walk, whose single-support states stand on one
    sole, and whose branches and loops go where the knowledge base says."""
    pr2 = reasoner.spec("operate_printer", robot="pr2")
    talos = reasoner.spec("operate_printer", robot="talos")
    assert _tasks_of(pr2)[:2] == ["search", "navigate_aim"]
    assert all("support" not in t for t in pr2["tasks"].values())
    assert "turn" in pr2["tasks"]["search"]["primary"]
    names = _tasks_of(talos)
    state = {task: s for s, task in zip(talos["states"], names)}
    assert names[0] == "search_turn_shift_over_right" and "search" not in names
    assert not any(n.startswith("navigate_aim") for n in names)
    # the search loops over its turning cycle until the printer is found, then walks
    centre = talos["states"][state["search_turn_centre"]]["transitions"]
    assert centre["com_centred"] == state["search_turn_shift_over_right"]
    assert centre["found"] == state["navigate_decide"]
    # the walk decides, steps, comes back to decide, and leaves for the look when there
    decide = talos["states"][state["navigate_decide"]]["transitions"]
    assert decide["walked_there"] == state["look"]
    assert decide["handle_ahead"] == state["navigate_forward_shift_over_left"]
    assert decide["handle_to_the_left"] == state["navigate_turn_left_shift_over_right"]
    assert decide["handle_to_the_right"] == state["navigate_turn_right_shift_over_left"]
    for cycle in ("forward", "turn_left", "turn_right"):
        assert talos["states"][state[f"navigate_{cycle}_centre"]]["transitions"]["com_centred"] == state["navigate_decide"]
    # the walk targets the printer's (estimated) handle frame, never the world's truth
    target = talos["expressions"]["handle_off_reach"]["p2"]
    assert talos["primitives"][target]["object_frame"].startswith("printer/")


def test_single_support_states_hold_the_stance_sole_only(reasoner):
    """A swing state carries the stance sole's holds and its own support polygon, not the
    swing sole's holds nor the double-support polygon; a double-support state the opposite."""
    talos = reasoner.spec("operate_printer", robot="talos")
    lift_right = talos["tasks"]["navigate_forward_lift_right"]
    assert lift_right["support"] == "left"
    safety = set(lift_right["safety"])
    assert {f"hold_left_sole_{w}" for w in ("along_x", "along_y", "along_z", "x_vs_up", "y_vs_up", "x_vs_y")} <= safety
    assert not any(n.startswith("hold_right_sole") for n in safety)
    assert {f"com_within_left_sole_{e}" for e in ("front", "back", "left", "right")} <= safety
    assert not {"com_within_front", "com_within_right"} & safety
    assert "lift_right_sole" in lift_right["primary"]
    shift = talos["tasks"]["navigate_forward_shift_over_left"]
    assert "support" not in shift
    assert {"hold_right_sole_along_z", "hold_left_sole_along_z", "com_within_front"} <= set(shift["safety"])
    # the falls end every state, whatever it stands on
    for name, st in talos["states"].items():
        assert st["transitions"]["fell"] == "failure" and st["transitions"]["fell_down"] == "failure", name


def test_a_support_phase_the_platform_lacks_is_refused(reasoner):
    """A hand-written program cannot stand a wheeled robot on one sole, nor switch TALOS'
    balance off by naming a support it has no template for."""
    program = reasoner.spec("open_drawer", robot="panda")
    program["tasks"]["approach"]["support"] = "left"
    with pytest.raises(KnowledgeBaseError, match="no support phases"):
        merge_platform(program, reasoner.platform_fragment("panda"))
    fragment = reasoner.platform_fragment("talos")
    assert set(fragment["supports"]) == {"double", "left", "right"}
    with pytest.raises(KnowledgeBaseError, match="has no balance template"):
        merge_platform(program, {**fragment, "supports": {k: v for k, v in fragment["supports"].items()
                                                          if k != "left"}})


def test_the_physics_rate_is_the_platforms_and_finer_on_one_sole(kb):
    talos, pr2 = PlatformModel.from_kb(kb, "talos"), PlatformModel.from_kb(kb, "pr2")
    assert [talos.physics_rate_for(s) for s in ("double", "left", "right")] == [240.0, 960.0, 960.0]
    assert pr2.physics_rate_for("left") == pr2.physics_rate == 240.0


def test_the_world_keeps_its_time_across_a_change_of_time_step():
    world = World(time_step=1.0 / 240.0)
    try:
        world.step(24)
        world.set_time_step(1.0 / 960.0)
        world.step(96)
        assert world.time == pytest.approx(0.2) and world.steps == 120
    finally:
        world.close()


def _forward_cycle(program: dict) -> dict:
    """The walk's forward cycle alone (its nine states; the last one's loop back to the
    decision ends in success instead), with what those states use."""
    by_task = {st["task"]: s for s, st in program["states"].items()}
    names = list(program["states"])
    first, last = by_task["forward_shift_over_left"], by_task["forward_centre"]
    keep = names[names.index(first): names.index(last) + 1]
    out = {k: program[k] for k in ("robohow", "name", "success", "failure")}
    out["initial"] = first
    out["states"] = {}
    for s in keep:
        st = dict(program["states"][s])
        st["transitions"] = {e: (t if t in keep or t in program["failure"] else "success")
                             for e, t in st["transitions"].items()}
        out["states"][s] = st
    tasks = {program["states"][s]["task"] for s in keep}
    out["tasks"] = {t: program["tasks"][t] for t in tasks}
    cons = {c for t in tasks for lv in ("safety", "primary", "auxiliary") for c in program["tasks"][t].get(lv, [])}
    mons, todo = set(), [m for t in tasks for m in program["tasks"][t]["monitors"]]
    while todo:
        m = todo.pop()
        mons.add(m)
        todo += [x for x in program["monitors"][m].get("monitors", []) if x not in mons]
    out["constraints"] = {c: program["constraints"][c] for c in cons}
    out["monitors"] = {m: program["monitors"][m] for m in mons}
    exprs = {program["constraints"][c]["expression"] for c in cons} | \
        {program["monitors"][m]["expression"] for m in mons if "expression" in program["monitors"][m]}
    out["expressions"] = {e: program["expressions"][e] for e in exprs}
    prims = {program["expressions"][e][k] for e in exprs for k in ("p1", "p2") if k in program["expressions"][e]}
    out["primitives"] = {q: program["primitives"][q] for q in prims}
    return out


class FeetProbe:
    """Records, from the physics, the soles' and the pelvis' world poses at every control step."""

    name = "feet probe"

    def __init__(self, scene):
        self.robot = scene.robot
        self.rows: list = []

    def values(self):
        return {}

    def object_poses(self):
        return {}

    def update(self, t):
        r = self.robot
        soles = [np.array(p.getLinkState(r.id, r.link_index[link], physicsClientId=r.world.client)[4])
                 for link in ("left_sole_link", "right_sole_link")]
        P, R, _ = r.base_state()
        self.rows.append((t, soles[0], soles[1], np.array(P), math.acos(min(1.0, R[2][2]))))


def test_talos_walks_two_steps_forward_standing_free(kb, reasoner):
    """The knowledge base's forward cycle on TALOS in the physics (960 Hz, standing free on
    its box feet): the right sole steps 10 cm ahead, the left one joins it, both touch down;
    judged in PyBullet: both soles 9-11 cm further along the robot's heading, the pelvis
    advanced, level within 2 degrees and at standing height all along."""
    program = _forward_cycle(reasoner.spec("open_drawer", robot="talos", placement="far"))
    platform = PlatformModel.from_kb(kb, "talos")
    kind = kind_for(kb, "chest_of_drawers")
    model = kind.model_from_kb(kb, "chest_of_drawers")
    probes = []

    def make(scene, truth):
        probes.append(FeetProbe(scene))
        return probes[-1]

    cfg = RunConfig(robot="talos", object="chest_of_drawers", seed=1, placement="far", max_sim_time=40.0)
    res = simulate(program_from_data(program), platform, [model], cfg, kinds=[kind], sources=[make],
                   progress=QUIET)
    assert res.success, (res.final_state, res.transitions[-3:])
    events = [tr["event"] for tr in res.transitions]
    assert events.count("right_down") == 1 and events.count("left_down") == 1
    rows = probes[0].rows
    t0, l0, r0, b0, _ = rows[0]
    _, l1, r1, b1, _ = rows[-1]
    heading = (r0 - l0)[:2] @ np.array([[0, 1], [-1, 0]])  # left -> right sole, turned +90 degrees: forward
    heading = heading / np.linalg.norm(heading)
    for start, end in ((l0, l1), (r0, r1)):
        advance = (end - start)[:2] @ heading
        sideways = abs((end - start)[:2] @ np.array([-heading[1], heading[0]]))
        assert 0.09 < advance < 0.11 and sideways < 0.01, (advance, sideways)
        assert abs(end[2] - start[2]) < 0.003  # back on the floor
    assert (b1 - b0)[:2] @ heading > 0.07
    tilts = np.array([row[4] for row in rows])
    heights = np.array([row[3][2] for row in rows])
    assert tilts.max() < math.radians(2.0)
    assert heights.min() > 0.95


@pytest.mark.sweep  # hours of wall time on the 2-core machine (960 Hz physics, slow steps): make test-sweep
def test_talos_operates_the_printer_walking(tmp_path, capsys):
    """The whole printer task on TALOS: it turns by steps until it sees the printer, walks to
    it on the estimate, looks, opens the tray, lifts the cover and presses the button,
    standing free the whole time; judged by the printer's state in the physics."""
    import json

    from planner.cli import main

    out = tmp_path / "run"
    code = main(["run", "operate_printer", "--robot", "talos", "--seed", "1", "--max-time", "1800",
                 "--out", str(out), "--quiet"])
    stdout = capsys.readouterr().out
    s = json.loads((out / "summary.json").read_text())
    events = [t["event"] for t in s["transitions"]]
    assert "fell" not in events and "fell_down" not in events, stdout
    assert "found" in events and "walked_there" in events, stdout
    assert code == 0 and s["world"]["met"] is True, stdout
