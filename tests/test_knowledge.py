"""The Prolog rules (knowledge/robohow.pl) through pyswip: feasibility and its explanation
chains, action sequences, spec emission, and the CLI commands built on them.

The shipped knowledge base is loaded through the shared reasoner cache (keyed by the files'
contents); a second knowledge base adds two test platforms to exercise the chains the
shipped robots do not show (a legged robot without balance control, a framework that lacks
a behaviour).
"""
from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from controller.language import json_schema, program_from_data
from knowledge.reasoner import InfeasibleTaskError, Reasoner, render_chain
from ontology.kb import SHIPPED_FILES, KnowledgeBase, UnknownNameError
from planner.cli import main

REPO = Path(__file__).resolve().parents[1]
GOLDEN = REPO / "tests" / "data" / "drawer_program.json"
requires_java = pytest.mark.java  # skipped without a Java runtime (tests/conftest.py)
pytestmark = requires_java

TEST_PLATFORMS = """
@prefix rh: <https://robohow.invalid/ontology#> .
@prefix owl: <http://www.w3.org/2002/07/owl#> .
# a legged robot with walking but no balance controller
rh:wobbly a owl:NamedIndividual, rh:Platform ; rh:controlFramework rh:robohow_qp ;
    rh:hasComponent rh:wobbly_arm, rh:wobbly_gripper, rh:wobbly_leg, rh:wobbly_grip_sensor, rh:sot_walking .
rh:wobbly_arm a owl:NamedIndividual, rh:Arm .
rh:wobbly_gripper a owl:NamedIndividual, rh:ParallelGripper .
rh:wobbly_leg a owl:NamedIndividual, rh:Leg .
rh:wobbly_grip_sensor a owl:NamedIndividual, rh:GripForceSensor ; rh:mountedAt rh:gripper_motor .
# an arm with every sensor, controlled by a positioning-only framework (seed §7.4)
rh:stiff_arm a owl:NamedIndividual, rh:Platform ; rh:controlFramework rh:etasl_etc ;
    rh:hasComponent rh:stiff_arm_arm, rh:stiff_arm_gripper, rh:stiff_arm_torque, rh:stiff_arm_grip_sensor .
rh:stiff_arm_arm a owl:NamedIndividual, rh:Arm .
rh:stiff_arm_gripper a owl:NamedIndividual, rh:ParallelGripper .
rh:stiff_arm_torque a owl:NamedIndividual, rh:JointTorqueSensing ; rh:mountedAt rh:arm_joints .
rh:stiff_arm_grip_sensor a owl:NamedIndividual, rh:GripForceSensor ; rh:mountedAt rh:gripper_motor .
"""


@pytest.fixture(scope="module")
def reasoner() -> Reasoner:
    return Reasoner.load()


@pytest.fixture(scope="module")
def test_platforms(tmp_path_factory) -> Reasoner:
    d = tmp_path_factory.mktemp("kb_platforms")
    extra = d / "test_platforms.ttl"
    extra.write_text(TEST_PLATFORMS)
    return Reasoner(KnowledgeBase.load(list(SHIPPED_FILES) + [extra], cache_dir=d / "cache"))


def _steps(chain, kind):
    return [s for s in chain if s["step"] == kind]


# ------------------------------------------------------------------------------ feasibility
def test_drawer_is_feasible_on_the_simulated_arms(reasoner):
    for robot in ("panda", "pr2"):
        f = reasoner.feasibility("open_drawer", robot=robot)
        assert f.feasible and f.object == "chest_of_drawers"
        assert [a.name for a in f.actions] == ["approach", "grasp", "open"]
        assert all(a.feasible and not a.missing for a in f.actions)
        assert f.explanations() == [] and f.remedies() == []


def test_panda_cannot_navigate_to_the_printer(reasoner):
    f = reasoner.feasibility("operate_printer", robot="panda")
    assert not f.feasible
    verdict = {a.name: a for a in f.actions}
    assert not verdict["search"].feasible and not verdict["navigate_aim"].feasible
    # the manipulation actions on the printer itself are within the panda's reach of skills
    assert verdict["open_lower_tray_grasp"].feasible and verdict["push_power_button_press"].feasible
    nav = verdict["navigate_aim"].missing
    needs = [[s["capability"] for s in _steps(c, "needs")] for c in nav]
    assert ["Navigation", "Locomotion"] in needs and ["Navigation"] in needs
    locomotion = next(c for c in nav if [s["capability"] for s in _steps(c, "needs")] == ["Navigation", "Locomotion"])
    branches = {b["capability"]: b["reasons"] for b in _steps(locomotion, "none_of")[0]["branches"]}
    assert set(branches) == {"WheeledLocomotion", "LeggedLocomotion"}
    assert [r[-1]["component"] for r in branches["WheeledLocomotion"]] == ["MobileBase"]
    assert {r[-1]["component"] for r in branches["LeggedLocomotion"]} == {"Leg", "WalkingController"}
    text = "\n".join(f.explanations())
    assert "navigate_aim: needs Navigation -> panda has no NavigationController" in text
    assert "panda has no MobileBase" in text
    assert "search: monitor found -> value object_detected -> needs Vision -> panda has no Camera" in text


def test_no_force_sensing_no_force_behaviour(reasoner):
    """The issue's example: roll dough on pr2 needs force sensing at the tool, which it lacks."""
    f = reasoner.feasibility("roll_dough", robot="pr2")
    assert not f.feasible
    # the presses and the rolls need the force, and so does the descent onto the pin (it stops
    # where the hand is down on the pin: TALOS' palm meets the roller above its axis); moving it does not
    assert [a.name for a in f.actions if not a.feasible] == ["raise_tool", "descend", "press", "roll_out", "press_again", "roll_back"]
    # (and the first: where it would stand at the table is not known, told once)
    assert [render_chain(c) for c in f.actions[0].missing] == [
        "dough rests on table: pr2 has no rh:workSurfaceRegion (where its tool works on a table top, and so where it stands at one)"]
    chains = {render_chain(c) for c in next(a for a in f.actions if a.name == "roll_out").missing}
    assert ("constraint press_down -> behaviour physical_interaction -> needs PhysicalInteractionControl"
            " -> needs ForceSensingAtTool -> pr2 has no ToolWrenchSensor") in {c.split(" (")[0] for c in chains}
    assert any("behaviour force_limit -> needs ForceLimitControl -> needs ForceSensingAtTool" in c for c in chains)
    assert f.remedies()[0].startswith("give pr2 a rh:workSurfaceRegion")
    assert f.remedies()[1].startswith("give pr2 a ToolWrenchSensor")
    # the panda measures joint torques: it can
    assert reasoner.feasibility("roll_dough", robot="panda").feasible


def test_an_object_without_the_features_is_explained(reasoner):
    f = reasoner.feasibility("open_drawer", robot="panda", obj="dough")
    assert not f.feasible
    leaves = {c[-1]["role"] for a in f.actions for c in a.missing if c[-1]["step"] == "no_feature"}
    assert leaves == {"HandlePoint", "HandleAxis", "HandleNormal", "HandleRestPoint", "OpeningAxis"}
    assert all(c[-1]["object"] == "dough" for a in f.actions for c in a.missing)
    assert any("primitive opening_axis -> dough has no feature playing OpeningAxis" in e for e in f.explanations())
    # the printer's tray is a handled prismatic part: it binds the drawer task
    assert reasoner.feasibility("open_drawer", robot="panda", obj="printer").feasible


EXTRA_ACTION = """
@prefix rh: <https://robohow.invalid/ontology#> .
@prefix owl: <http://www.w3.org/2002/07/owl#> .
# a fourth action of open_drawer that needs a capability only through another capability
# (no used thing needs it directly) and a role that no primitive binds: both without a path
rh:Fancy a owl:NamedIndividual, rh:SensingCapability ; rh:requiresCapability rh:Vision .
rh:open_drawer rh:hasAction rh:open_drawer_look .
rh:open_drawer_open rh:nextAction rh:open_drawer_look .
rh:open_drawer_look a owl:NamedIndividual, rh:Action ; rh:programName "look" ; rh:actionIndex 4 ;
    rh:requiresCapability rh:Fancy ; rh:requiresRole rh:StandPoint .
rh:fancy_panda a owl:NamedIndividual, rh:Platform ; rh:controlFramework rh:robohow_qp ;
    rh:hasComponent rh:fancy_arm ; rh:hasCapability rh:Fancy .
rh:fancy_arm a owl:NamedIndividual, rh:Arm .
"""


@pytest.fixture(scope="module")
def extra_action(tmp_path_factory) -> Reasoner:
    d = tmp_path_factory.mktemp("kb_extra_action")
    (d / "extra.ttl").write_text(EXTRA_ACTION)
    return Reasoner(KnowledgeBase.load(list(SHIPPED_FILES) + [d / "extra.ttl"], cache_dir=d / "cache"))


def test_a_need_without_a_path_is_still_missing(extra_action):
    """The verdict does not depend on finding a chain: Vision is needed only through Fancy,
    which the robot claims, and StandPoint by the action itself (no primitive binds it)."""
    f = extra_action.feasibility("open_drawer", robot="fancy_panda")
    look = f.actions[-1]
    assert look.name == "look" and not look.feasible
    text = [render_chain(c) for c in look.missing]
    assert "needs Vision -> fancy_panda has no Camera" in text
    assert any(t.startswith("chest_of_drawers has no feature playing StandPoint") for t in text)


def test_reloading_a_knowledge_base_drops_the_tables_of_the_other(reasoner, extra_action):
    """One Prolog engine per process: answers tabled for one knowledge base must not leak
    into another (open_drawer has 3 actions in the shipped one, 4 in the other)."""
    for _ in range(2):
        assert [a.name for a in reasoner.feasibility("open_drawer", robot="panda").actions] == [
            "approach", "grasp", "open"]
        assert reasoner.feasibility("open_drawer", robot="panda").feasible
        verdict = extra_action.feasibility("open_drawer", robot="panda")
        assert [a.name for a in verdict.actions] == ["approach", "grasp", "open", "look"]
        assert not verdict.feasible and [a.name for a in verdict.actions if not a.feasible] == ["look"]


def test_platform_requirements_and_framework_limits(test_platforms):
    wobbly = test_platforms.feasibility("open_drawer", robot="wobbly")
    assert not wobbly.feasible
    assert [render_chain(c) for c in wobbly.platform] == [
        "needs Balance -> wobbly has no BalanceController"
        " (keeps the centre of mass in the support polygon (a safety constraint of legged platforms))"]
    stiff = test_platforms.feasibility("open_drawer", robot="stiff_arm")
    assert not stiff.feasible and stiff.platform == []
    assert [a.name for a in stiff.actions if not a.feasible] == ["grasp"]
    (chain,) = stiff.actions[1].missing
    # one chain for the behaviour, through one of the constraints that use it
    assert re.fullmatch(r"constraint hold_\w+ -> behaviour compliant_positioning -> needs "
                        r"CompliantPositioningControl -> its control framework etasl_etc lacks compliant_positioning",
                        render_chain(chain))
    # the shipped humanoids have their balance controllers
    assert test_platforms.feasibility("open_drawer", robot="talos").platform == []


def test_matrix_over_every_robot(reasoner):
    rows = {f.robot: f.feasible for f in reasoner.matrix("roll_dough")}
    assert set(rows) == set(reasoner.kb.robots())
    assert rows["panda"] and rows["talos"] and not rows["pr2"]
    assert {f.robot: f.feasible for f in reasoner.matrix("operate_printer")}["panda"] is False


def test_unknown_names_are_typed_errors(reasoner):
    with pytest.raises(UnknownNameError, match="unknown robot 'r2d2'.*known: boxy"):
        reasoner.feasibility("open_drawer", robot="r2d2")
    with pytest.raises(UnknownNameError, match="unknown task"):
        reasoner.actions("make_coffee")
    with pytest.raises(UnknownNameError, match="unknown object"):
        reasoner.actions("open_drawer", obj="x') , halt, ('")  # never reaches Prolog


# ------------------------------------------------------------------------------ actions
def test_action_sequences(reasoner):
    names = lambda task, obj=None: [a["name"] for a in reasoner.actions(task, obj=obj)["actions"]]  # noqa: E731
    assert names("open_drawer") == ["approach", "grasp", "open"]
    assert names("operate_printer") == [
        "search", "navigate_aim", "navigate_go_before", "navigate_turn", "navigate_navigate", "look",
        "open_lower_tray_approach", "open_lower_tray_grasp", "open_lower_tray_open", "let_go",
        "open_upper_cover_reach_lip", "open_upper_cover_lift", "push_power_button_come_out",
        "push_power_button_reach_button", "push_power_button_press", "push_power_button_release"]
    assert names("roll_dough") == ["raise_tool", "approach_pin", "descend", "grasp", "lift", "to_start", "press", "roll_out", "lift_off", "recentre", "press_again", "roll_back", "lift_off_again", "look"]
    assert names("operate_printer") == [n.replace("/", "_") for n in reasoner.kb.actions("operate_printer", expand=True)]
    tray = reasoner.actions("operate_printer")["actions"][8]  # open_lower_tray_open
    frames = {b["role"]: b["frame"] for b in tray["bound"]}
    assert frames["HandlePoint"] == "printer/tray_handle" and frames["OpeningAxis"] == "printer/tray_handle_rest"


# ------------------------------------------------------------------------------ specs
def test_drawer_spec_is_the_frozen_program(reasoner):
    """The controller tests use tests/data/drawer_program.json: it must be what the KB emits."""
    assert reasoner.spec("open_drawer", robot="panda") == json.loads(GOLDEN.read_text())


@pytest.mark.parametrize("task, obj, robot", [
    ("open_drawer", None, "pr2"), ("open_drawer", "printer", "panda"), ("operate_printer", None, "tiago"),
    ("roll_dough", None, "panda")])
def test_emitted_specs_validate(reasoner, task, obj, robot):
    import jsonschema

    data = reasoner.spec(task, robot=robot, obj=obj)
    jsonschema.Draft202012Validator(json_schema()).validate(data)
    program = program_from_data(data)
    assert len(program.states) == len(reasoner.actions(task, obj=obj)["actions"])
    if task == "roll_dough":  # the hand up and the pick-up once, then the round (from to_start, rh:repeatFrom) until circular
        last = f"S.{len(program.states)}"
        assert program.states[last].transitions == {"seen": "S.6", "pin_lost": "failure"}
        first = program.states["S.6"]
        assert first.task == "to_start" and first.transitions["circular"] == "success"
        assert first.max_entries == 8 and first.transitions["repeats"] == "failure"  # rh:maxRepeats 8
        assert "not round" in first.help
        assert program.monitors["circular"].variable == "dough/circularity"
        assert program.tasks["press"].tare_force and not program.tasks["roll_out"].tare_force


def test_a_platform_frame_replaces_a_template(reasoner):
    """tpl_reach_lip_under replaces tpl_reach_lip on a platform that defines robot/lift
    (tiago's Hey5: palm up, the fingers in under the lip); pr2 has none and reaches with
    its tool's approach."""
    tiago = reasoner.spec("operate_printer", robot="tiago")["tasks"]["open_upper_cover_reach_lip"]
    pr2 = reasoner.spec("operate_printer", robot="pr2")["tasks"]["open_upper_cover_reach_lip"]
    assert tiago["auxiliary"][:2] == ["lift_point_in", "lift_side_up"] and "point_in" not in tiago["auxiliary"]
    assert pr2["auxiliary"][0] == "point_in" and "lift_side_up" not in pr2["auxiliary"]
    assert tiago["primary"][0] == "reach_under_x" and pr2["primary"][0] == "reach_lip_x"
    assert tiago["monitors"] == ["lid_open", "under_lip"] and pr2["monitors"] == ["at_lip", "lid_open"]
    prims = reasoner.spec("operate_printer", robot="tiago")["primitives"]
    assert prims["lift_side"]["object_frame"] == "robot/lift"
    assert "robot/lift" not in json.dumps(reasoner.spec("operate_printer", robot="pr2"))


def test_every_replacing_template_needs_a_robot_frame_of_its_own(reasoner):
    """A template that replaces another (rh:replacesTemplate) is chosen only on a robot that
    defines every robot frame it binds: so it must bind one the replaced template does not
    (else it would replace it on every robot), and no template has two stand-ins (which one
    a robot got would depend on the order of the triples)."""
    from rdflib import RDF

    from ontology.kb import RH

    g = reasoner.kb.graph
    robot_roles = set(g.subjects(RDF.type, RH.RobotFrameRole))
    pairs = list(g.subject_objects(RH.replacesTemplate))
    assert pairs, "the shipped knowledge base has a replacing template (tpl_reach_lip_under)"
    for variant, own in pairs:
        assert (own, RDF.type, RH.ConstraintTemplate) in g and (variant, RDF.type, RH.ConstraintTemplate) in g
        own_roles = set(g.objects(own, RH.requiresRole)) & robot_roles
        variant_roles = set(g.objects(variant, RH.requiresRole)) & robot_roles
        assert variant_roles - own_roles, f"{variant} binds no robot frame that {own} does not"
    owners = [own for _, own in pairs]
    assert len(owners) == len(set(owners)), "a template with two stand-ins"


def test_spec_refuses_an_infeasible_pair(reasoner):
    with pytest.raises(InfeasibleTaskError) as exc:
        reasoner.spec("roll_dough", robot="pr2")
    assert not exc.value.feasibility.feasible and "ToolWrenchSensor" in str(exc.value)


def test_program_feasibility_of_a_hand_written_program(reasoner):
    from controller.language import load_program

    press = load_program(REPO / "examples" / "programs" / "press_drawer_front.yaml")
    assert reasoner.program_feasibility(press, robot="panda").feasible
    f = reasoner.program_feasibility(press, robot="pr2")
    assert not f.feasible
    assert {c[-1]["component"] for c in f.actions[0].missing} == {"ToolWrenchSensor"}
    assert reasoner.program_feasibility(program_from_data(json.loads(GOLDEN.read_text())), robot="pr2").feasible


def test_program_feasibility_of_a_program_with_composite_monitors(reasoner):
    """A composite monitor needs nothing of the robot itself: its members do."""
    data = json.loads(GOLDEN.read_text())
    data["monitors"]["ready"] = {"type": "all", "monitors": ["at_handle", "fingers_closed"], "event": "ready"}
    data["tasks"]["approach"]["monitors"].append("ready")
    program = program_from_data(data)
    assert reasoner.program_feasibility(program, robot="panda").feasible
    assert reasoner.program_feasibility(program, robot="pr2").feasible


# ------------------------------------------------------------------------------ CLI
def test_cli_feasible_exit_codes(capsys):
    assert main(["feasible", "open_drawer", "--robot", "panda"]) == 0
    assert "open_drawer on chest_of_drawers with panda: feasible" in capsys.readouterr().out
    assert main(["feasible", "operate_printer", "--robot", "panda"]) == 1
    out = capsys.readouterr().out
    assert "NOT feasible" in out and "panda has no NavigationController" in out
    assert main(["feasible", "open_drawer", "--robot", "r2d2"]) == 2
    assert "unknown robot 'r2d2'" in capsys.readouterr().err
    assert main(["feasible", "open_drawer", "--robot", "panda", "--object", "sofa"]) == 2
    assert main(["feasible", "roll_dough", "--robot", "all", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert {r["robot"]: r["feasible"] for r in rows}["pr2"] is False
    assert any("ToolWrenchSensor" in e for r in rows if r["robot"] == "pr2" for e in r["explanations"])


def test_cli_actions_spec_and_kb_listings(capsys, tmp_path):
    assert main(["actions", "operate_printer", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["actions"][1]["name"] == "navigate_aim"
    assert main(["spec", "open_drawer", "--robot", "pr2", "--out", str(tmp_path / "p.json")]) == 0
    pr2 = json.loads((tmp_path / "p.json").read_text())
    # the pr2's program is the panda's plus exactly its platform's safety constraints (its
    # wheeled base: speed limits, staying put unless the task moves it)
    from knowledge.reasoner import Reasoner, merge_platform

    reasoner = Reasoner.load()
    fragment = reasoner.platform_fragment("pr2")
    assert set(fragment["templates"]) == {"tpl_base_speed", "tpl_base_stays"}
    assert pr2 == merge_platform(json.loads(GOLDEN.read_text()), fragment) != json.loads(GOLDEN.read_text())
    assert all(set(t["safety"]) >= {"base_speed_limit", "base_turn_limit"} for t in pr2["tasks"].values())
    assert reasoner.platform_fragment("panda")["constraints"] == {}
    capsys.readouterr()
    assert main(["spec", "roll_dough", "--robot", "pr2"]) == 1
    captured = capsys.readouterr()
    assert captured.out == "" and "Please help" in captured.err and "give pr2 a ToolWrenchSensor" in captured.err
    for what in ("robots", "objects", "tasks"):
        assert main(["kb", what, "--json"]) == 0
        names = [r["name"] for r in json.loads(capsys.readouterr().out)]
        assert names == sorted(names) and names
    assert main(["kb", "query", "ASK { rh:pr2 rh:hasCapability rh:Navigation }"]) == 0
    assert capsys.readouterr().out.strip() == "true"
    assert main(["kb", "query", "SELECT WHERE {"]) == 2


def test_run_stops_before_simulating_when_infeasible(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["run", "roll_dough", "--robot", "pr2", "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert "I cannot do roll_dough on dough with pr2" in err
    assert "What would make it possible" in err and "panda" in err
    assert not out.exists()
    press = REPO / "examples" / "programs" / "press_drawer_front.yaml"
    assert main(["run", "drawer", "--robot", "pr2", "--program", str(press), "--out", str(out)]) == 1
    assert "--no-feasibility-check" in capsys.readouterr().err and not out.exists()
    # reasoning-only and not-yet-simulated robots are bad input for a run
    assert main(["run", "open_drawer", "--robot", "boxy", "--out", str(out)]) == 2
    assert "reasoning only" in capsys.readouterr().err
    assert main(["run", "open_drawer", "--object", "printer", "--out", str(out)]) == 2
    assert "printer's HandlePoint is 0.66 m high (on a 0.60 m support), outside panda's reach" in capsys.readouterr().err


def test_cold_cli_subprocess():
    """A fresh process answers (the reasoner cache is warm after the fixtures above)."""
    res = subprocess.run([sys.executable, "-m", "planner.cli", "feasible", "roll_dough", "--robot", "pr2"],
                         capture_output=True, text=True, cwd=REPO, timeout=120)
    assert res.returncode == 1, res.stderr
    assert "roll" in res.stdout and "ToolWrenchSensor" in res.stdout


def _snapshot(d: Path) -> dict:
    return {p.name: p.read_bytes() for p in sorted(d.iterdir())} if d.exists() else {}


def test_cli_kb_add_then_plan_and_run_the_new_object(tmp_path, capsys):
    """The issue's "done when": an added object is listed, plannable and runnable; a broken
    file exits 2 and leaves the layer byte-identical."""
    layer = tmp_path / "layer"
    kb = ["--kb", str(layer)]
    assert main(["kb", "add", str(REPO / "examples" / "bedside_cabinet.yaml"), *kb]) == 0
    assert "added object bedside_cabinet" in capsys.readouterr().out
    before = _snapshot(layer)
    assert list(before) == [".lock", "bedside_cabinet.ttl"]  # .lock: kb add and kb remove hold it
    umask = os.umask(0)
    os.umask(umask)
    assert (layer / "bedside_cabinet.ttl").stat().st_mode & 0o777 == 0o666 & ~umask  # an ordinary file
    for broken in sorted((REPO / "examples" / "broken").iterdir()):
        assert main(["kb", "add", str(broken), *kb]) == 2, broken
        assert "rejected" in capsys.readouterr().err
        assert _snapshot(layer) == before, broken
    assert main(["kb", "objects", "--json", *kb]) == 0
    rows = {r["name"]: r for r in json.loads(capsys.readouterr().out)}
    assert rows["bedside_cabinet"]["scene_name"] == "cabinet" and "PullOpenable" in rows["bedside_cabinet"]["classes"]
    assert main(["actions", "open_drawer", "--object", "bedside_cabinet", "--json", *kb]) == 0
    bound = json.loads(capsys.readouterr().out)["actions"][0]["bound"]
    assert {b["frame"] for b in bound} == {"cabinet/handle"}
    assert main(["feasible", "open_drawer", "--object", "bedside_cabinet", "--robot", "panda", *kb]) == 0
    out = tmp_path / "run"
    capsys.readouterr()
    assert main(["run", "open_drawer", "--object", "bedside_cabinet", "--robot", "panda", "--seed", "0",
                 "--out", str(out), "--quiet", *kb]) == 0
    assert capsys.readouterr().out.startswith("SUCCESS: S.1 -> S.2 -> S.3 -> success")
    summary = json.loads((out / "summary.json").read_text())
    assert summary["object"] == "bedside_cabinet"
    assert summary["scene_values"]["cabinet/drawer_joint"] >= 0.15  # opened in the physics
    program = json.loads((out / "program.json").read_text())
    assert program["primitives"]["handle_position"]["object_frame"] == "cabinet/handle"
    # without the layer the object is unknown
    assert main(["feasible", "open_drawer", "--object", "bedside_cabinet", "--robot", "panda",
                 "--kb", str(tmp_path / "empty")]) == 2


# ------------------------------------------------------------------------------ edge cases
def test_a_drawer_too_short_for_the_task_is_explained(tmp_path, capsys):
    """The object-side limit: open_drawer pulls 0.20 m; a drawer that opens 5 cm cannot."""
    short = tmp_path / "short_cabinet.yaml"
    short.write_text((REPO / "examples" / "bedside_cabinet.yaml").read_text()
                     .replace("bedside_cabinet", "short_cabinet").replace("travel: 0.25", "travel: 0.05")
                     .replace("scene_name: cabinet", "scene_name: short"))
    kb = ["--kb", str(tmp_path / "layer")]
    assert main(["kb", "add", str(short), *kb]) == 0
    out = capsys.readouterr().out
    assert "open_drawer on short_cabinet: not feasible with any robot" in out
    assert main(["feasible", "open_drawer", "--object", "short_cabinet", "--robot", "panda", *kb]) == 1
    out = capsys.readouterr().out
    assert ("open      missing:\n      moves short_cabinet_drawer_joint by 0.2, beyond its range of 0.05") in out
    assert "approach  ok" in out and "grasp     ok" in out


def test_kb_add_refuses_an_object_the_simulation_cannot_build(tmp_path, capsys):
    """Its shapes are what the simulation builds: a box of zero height is refused by kb add
    (the structural checks pass; building it is the last check) and nothing is stored."""
    text = (REPO / "examples" / "filing_drawer.ttl").read_text()
    flat = text.replace("rh:depth 0.018 ; rh:width 0.018 ; rh:height 0.16", "rh:depth 0.018 ; rh:width 0.018 ; rh:height 0.0", 1)
    assert flat != text
    path = tmp_path / "flat.ttl"
    path.write_text(flat)
    layer = tmp_path / "layer"
    assert main(["kb", "add", str(path), "--kb", str(layer)]) == 2
    err = capsys.readouterr().err
    assert "rh:filing_shape_15: a box needs a positive size" in err
    assert not layer.exists()


def test_bad_layer_paths_and_outputs_are_bad_input(tmp_path, capsys):
    a_file = tmp_path / "a_file"
    a_file.write_text("")
    assert main(["kb", "objects", "--kb", str(a_file)]) == 2
    assert main(["kb", "add", str(REPO / "examples" / "bedside_cabinet.yaml"), "--kb", str(a_file)]) == 2
    assert "not a directory" in capsys.readouterr().err and a_file.read_text() == ""
    assert main(["spec", "open_drawer", "--robot", "panda", "--out", str(tmp_path / "no" / "p.json")]) == 2
    assert main(["run", "drawer", "--robot", "all"]) == 2
    assert main(["spec", "drawer", "--robot", "panda"]) == 2  # "drawer" is run's short name only
    assert "unknown task 'drawer'" in capsys.readouterr().err
    assert main(["kb", "query", "SELECT ?o WHERE { ?o rh:sceneName ?n FILTER(regex(?n, '(')) }"]) == 2
    assert main(["kb", "query", "SELECT * WHERE { SERVICE <http://127.0.0.1:9/> { ?a ?b ?c } }"]) == 2
    assert "SERVICE" in capsys.readouterr().err
    assert main(["kb", "query", "SELECT ?o ?asset WHERE { ?o a rh:Object OPTIONAL { ?o rh:modelAsset ?asset } }",
                 "--json"]) == 0
    rows = {r["o"]: r["asset"] for r in json.loads(capsys.readouterr().out)}
    assert rows["printer"] == "printer/printer.obj" and rows["dough"] is None


def test_program_feasibility_sees_object_values(reasoner):
    """A program's external values are named <object>/<value>; the KB's {object}/<value>."""
    program = program_from_data(reasoner.spec("operate_printer", robot="tiago"))
    f = reasoner.program_feasibility(program, robot="panda")
    assert not f.feasible
    assert any("value object_detected -> needs Vision -> panda has no Camera" in e for e in f.explanations())


def test_the_override_runs_what_the_robot_lacks_but_not_what_the_object_lacks(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["run", "open_drawer", "--object", "dough", "--robot", "panda", "--no-feasibility-check",
                 "--out", str(out)]) == 1
    assert "dough has no feature playing HandlePoint" in capsys.readouterr().err and not out.exists()
    short = tmp_path / "short.yaml"
    short.write_text((REPO / "examples" / "bedside_cabinet.yaml").read_text()
                     .replace("bedside_cabinet", "short_cabinet").replace("travel: 0.25", "travel: 0.05"))
    kb = ["--kb", str(tmp_path / "layer")]
    assert main(["kb", "add", str(short), *kb]) == 0
    assert main(["run", "open_drawer", "--object", "short_cabinet", "--no-feasibility-check",
                 "--out", str(out), *kb]) == 1
    err = capsys.readouterr().err
    assert "moves short_cabinet_drawer_joint by 0.2, beyond its range of 0.05" in err and not out.exists()
    press = REPO / "examples" / "programs" / "press_drawer_front.yaml"
    assert main(["run", "drawer", "--robot", "pr2", "--program", str(press), "--no-feasibility-check",
                 "--seed", "1", "--out", str(out), "--quiet"]) == 0
    captured = capsys.readouterr()
    assert "running anyway" in captured.err and "pr2 has no ToolWrenchSensor" in captured.err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["feasibility"]["feasible"] is False and summary["success"] is True


def test_kb_add_of_an_object_without_geometry_is_for_reasoning(tmp_path, capsys):
    """An object without shapes is accepted for reasoning: kb add says the simulation cannot
    build it, and run refuses it with the reason (exit 2)."""
    text = (REPO / "examples" / "filing_drawer.ttl").read_text()
    bare = tmp_path / "bare.ttl"
    bare.write_text(text[:text.index("# Geometry:")])
    kb = ["--kb", str(tmp_path / "layer")]
    assert main(["kb", "add", str(bare), *kb]) == 0
    out = capsys.readouterr().out
    assert "open_drawer on filing_drawer: feasible with" in out
    assert "the simulation cannot build it yet" in out and "try: robohow run" not in out
    assert main(["run", "open_drawer", "--object", "filing_drawer", "--out", str(tmp_path / "o"), *kb]) == 2
    assert "its links have no geometry (rh:hasShape)" in capsys.readouterr().err


def test_cli_kb_remove(tmp_path, capsys):
    """Removing an object deletes its layer file, unless it is shipped, unknown, or another
    layer file needs what it declares (here the class rh:FilingCabinet)."""
    layer = tmp_path / "layer"
    kb = ["--kb", str(layer)]
    filing = (REPO / "examples" / "filing_drawer.ttl").read_text()
    second = (filing.replace("rh:filing_", "rh:second_").replace('rh:sceneName "filing"', 'rh:sceneName "second"')
              .replace("layer/filing_drawer>", "layer/second_drawer>")
              .replace('rh:FilingCabinet a owl:Class ; rdfs:subClassOf rh:ChestOfDrawers ; rdfs:label "filing cabinet" .', ""))
    assert "rh:second_drawer a owl:NamedIndividual, rh:FilingCabinet" in second
    (tmp_path / "second.ttl").write_text(second)
    assert main(["kb", "add", str(REPO / "examples" / "filing_drawer.ttl"), *kb]) == 0
    assert main(["kb", "add", str(tmp_path / "second.ttl"), *kb]) == 0
    capsys.readouterr()
    before = _snapshot(layer)
    assert main(["kb", "remove", "chest_of_drawers", *kb]) == 2
    assert "shipped with robohow" in capsys.readouterr().err
    assert main(["kb", "remove", "filing_drawer", *kb]) == 2
    assert "second_drawer.ttl uses FilingCabinet, declared in filing_drawer.ttl" in capsys.readouterr().err
    assert _snapshot(layer) == before
    assert main(["kb", "remove", "second_drawer", *kb]) == 0
    assert main(["kb", "remove", "filing_drawer", *kb]) == 0
    assert _snapshot(layer) == {".lock": b""}  # the layer's lock file stays
    assert main(["feasible", "open_drawer", "--object", "filing_drawer", "--robot", "panda", *kb]) == 2


def test_spec_of_one_action(reasoner, capsys, tmp_path):
    grasp = program_from_data(reasoner.spec("open_drawer", robot="panda", action="grasp"))
    assert grasp.name == "open_drawer_grasp" and list(grasp.states) == ["S.1"]
    assert grasp.states["S.1"].task == "grasp"
    assert grasp.states["S.1"].transitions == {"missed": "failure", "grasped": "success"}
    whole = reasoner.spec("open_drawer", robot="panda")
    # exactly the grasp task of the whole program, with the same constraint specs
    assert set(grasp.constraints) == set(whole["tasks"]["grasp"]["primary"] + whole["tasks"]["grasp"]["safety"]
                                         + whole["tasks"]["grasp"].get("auxiliary", []))
    one = reasoner.spec("open_drawer", robot="panda", action="grasp")
    assert one["constraints"] == {k: whole["constraints"][k] for k in one["constraints"]}
    assert one["tasks"]["grasp"] == whole["tasks"]["grasp"]
    with pytest.raises(UnknownNameError, match="unknown action of open_drawer 'fly'"):
        reasoner.spec("open_drawer", robot="panda", action="fly")
    # the panda cannot do the printer task, but it can open the tray once it stands there
    assert main(["spec", "operate_printer", "--robot", "panda", "--action", "open_lower_tray_grasp",
                 "--out", str(tmp_path / "tray.json")]) == 0
    assert main(["spec", "operate_printer", "--robot", "panda", "--action", "navigate_aim"]) == 1
    assert "panda has no NavigationController" in capsys.readouterr().err
    assert main(["spec", "open_drawer", "--robot", "panda", "--action", "fly"]) == 2


def test_talos_spec_is_pandas_plus_exactly_its_balance(reasoner):
    """`spec open_drawer --robot talos` differs from `--robot panda` by exactly TALOS' balance
    template: the same sections plus the balance's own names, every task with them at the
    same levels, every state with the falls going to failure; nothing of the panda's changed."""
    panda = reasoner.spec("open_drawer", robot="panda")
    talos = reasoner.spec("open_drawer", robot="talos")
    balance = {"com_within_front", "com_within_back", "com_within_left", "com_within_right",
               "pelvis_level_x", "pelvis_level_y", "pelvis_floor", "pelvis_speed_limit", "pelvis_side_speed_limit",
               "pelvis_vertical_speed_limit", "pelvis_roll_rate_limit", "pelvis_pitch_rate_limit",
               "pelvis_yaw_rate_limit"} | {f"hold_{side}_sole_{what}" for side in ("left", "right")
                                           for what in ("along_x", "along_y", "along_z", "x_vs_up", "y_vs_up", "x_vs_y")}
    auxiliary = {"centre_com_x", "centre_com_y", "pelvis_upright_x", "pelvis_upright_y", "torso_upright"}
    for section in ("primitives", "expressions", "constraints", "monitors"):
        assert {k: v for k, v in talos[section].items() if k in panda[section]} == panda[section], section
    assert set(talos["constraints"]) - set(panda["constraints"]) == balance | auxiliary
    assert set(talos["monitors"]) - set(panda["monitors"]) == {"tilted_over", "sunk"}
    for name, task in talos["tasks"].items():
        mine = panda["tasks"][name]
        assert set(task["safety"]) - set(mine["safety"]) == balance, name
        assert set(task["auxiliary"]) - set(mine["auxiliary"]) == auxiliary, name
        assert task["primary"] == mine["primary"] and set(task["monitors"]) - set(mine["monitors"]) == {"tilted_over", "sunk"}
    for name, state in talos["states"].items():
        extra = {k: v for k, v in state["transitions"].items() if k not in panda["states"][name]["transitions"]}
        assert extra == {"fell": "failure", "fell_down": "failure"}, name
