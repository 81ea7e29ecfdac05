"""Robots added from platform files (issue #7 §2): the short YAML form, the structural
checks, ``kb add`` / ``kb robots`` / ``kb remove`` of a robot the project does not ship.

HermiT needs a Java runtime; those tests are skipped without one.
"""
from __future__ import annotations

import contextlib
import io
from pathlib import Path

import pytest
import rdflib
from rdflib import RDF

from ontology import RH, KnowledgeBase
from ontology.extension import ExtensionError, add_file, layer_entries, layer_files, remove_entry, yaml_to_turtle
from ontology.platform_check import check_platform_graph
from planner.cli import main
from sim.platform import PlatformModel

REPO = Path(__file__).resolve().parents[1]
TIAGO_PRO = REPO / "examples" / "tiago_pro.yaml"
requires_java = pytest.mark.java


@pytest.fixture(scope="module")
def base(cache_dir) -> KnowledgeBase:
    return KnowledgeBase.load(cache_dir=cache_dir)


def _graph(text: str) -> rdflib.Graph:
    return rdflib.Graph().parse(data=text, format="turtle")


def _yaml(**changes) -> str:
    """The example's YAML with lines replaced: ``{old: new}``."""
    text = TIAGO_PRO.read_text()
    for old, new in changes.items():
        assert old in text, old
        text = text.replace(old, new)
    return text


# ------------------------------------------------------------------------------ YAML form
def test_the_short_form_is_the_vocabulary_in_snake_case():
    g = _graph(yaml_to_turtle(TIAGO_PRO.read_text(), source="tiago_pro.yaml"))
    robot = RH.tiago_pro
    assert (robot, RDF.type, RH.Platform) in g
    assert str(g.value(robot, RH.baseLinkName)) == "base_footprint"
    assert (robot, RH.controlFramework, RH.robohow_qp) in g
    assert (robot, RH.hasComponent, RH.ros_navigation) in g  # shared, by name
    gripper = RH.tiago_pro_right_gripper
    assert (gripper, RDF.type, RH.ParallelGripper) in g
    assert float(g.value(gripper, RH.maxOpening).toPython()) == pytest.approx(0.077)
    assert g.value(gripper, RH.maxOpening).datatype == rdflib.XSD.decimal
    assert g.value(RH.tiago_pro_right_arm, RH.dof).datatype == rdflib.XSD.integer
    # mappings and rows become the pairs the platform properties use
    assert str(g.value(gripper, RH.mimicJoints)).startswith("gripper_right_finger_joint 1 0, ")
    assert str(g.value(gripper, RH.openingTable)).startswith("0 0.0772, 0.2 0.0624")
    assert str(g.value(robot, RH.homePosture)).startswith("torso_lift_joint 0.35, ")
    tool = RH.tiago_pro_tool_frame
    assert (tool, RH.aliasOf, RH.robot_tool) in g and (robot, RH.hasFrame, tool) in g
    reach = g.value(robot, RH.reachRegion)
    assert float(g.value(reach, RH.depth).toPython()) == pytest.approx(0.12)


@pytest.mark.parametrize("changes, message", [
    ({"max_opening: 0.077\n    master": "max_openin: 0.077\n    master"},
     "components[4].max_openin: unknown key (not a property of the knowledge base); did you mean components[4].max_opening?"),
    ({"class: Torso": "class: Torsoo"}, "components[2].class: Torsoo is not a class of the knowledge base; did you mean Torso?"),
    ({"robot: tiago_pro": "robot: TiagoPro"}, "robot: must be a lower-case name"),
    ({"dof: 7, chain_root": "dof: 7.5, chain_root"}, "components[0].dof: must be a whole number, not 7.5"),
    ({"frames:\n": "frames: [tool]\n"}, "frames: must be a mapping"),
])
def test_the_short_form_names_the_key_it_cannot_translate(changes, message):
    text = _yaml(**changes)
    if "frames: [tool]" in text:  # drop the mapping that followed
        head, _, rest = text.partition("frames: [tool]\n")
        text = head + "frames: [tool]\n" + rest[rest.index("reach_region"):]
    with pytest.raises(ExtensionError) as exc:
        yaml_to_turtle(text, source="bad.yaml")
    assert any(message in e for e in exc.value.errors), exc.value.errors


# ------------------------------------------------------------------------------ structural checks
@pytest.mark.parametrize("changes, message", [
    ({"control_framework: robohow_qp": "control_framework: ros_control"},
     "rh:tiago_pro: rh:controlFramework rh:ros_control is not a known rh:ControlFramework"),
    ({"  tool: {": "  toool: {"}, "rh:aliasOf rh:robot_toool is not a generic robot frame"),
    ({"  - ros_navigation": "  - move_base"},
     "rh:move_base: a component of rh:tiago_pro that is neither described in this file nor a component"),
    ({"simulation_model: tiago_pro\n": ""}, "rh:urdfPath 'tiago_pro_description/robots/tiago_pro.urdf' must be an absolute path"),
    ({"base_link_name: base_footprint\n": ""}, "needs both rh:urdfPath and rh:baseLinkName"),
    ({"reach_region: {x: 0.78, y: -0.15, z: 0.818, depth: 0.12": "reach_region: {x: 0.78, y: -0.15, z: 0.818, depth: -0.12"},
     "rh:depth -0.12 must be positive"),
    ({"robot: tiago_pro": "robot: panda"}, "rh:panda: a robot of this name is already in the knowledge base"),
])
def test_a_platform_file_is_checked_before_hermit(base, changes, message):
    g = _graph(yaml_to_turtle(_yaml(**changes), source="bad.yaml"))
    errors = check_platform_graph(g, base)
    assert any(message in e for e in errors), errors


def test_the_example_passes_the_structural_checks(base):
    g = _graph(yaml_to_turtle(TIAGO_PRO.read_text(), source="tiago_pro.yaml"))
    assert check_platform_graph(g, base) == []


# ------------------------------------------------------------------------------ the layer
def _cli(*args) -> tuple[int, str]:
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        rc = main(list(args))
    return rc, out.getvalue()


@requires_java
def test_kb_add_robots_remove_a_robot(tmp_path, capsys):
    """``kb add`` says it added a robot and what it can do; ``kb robots`` lists it with its
    file; it then reasons and sets up like a shipped one; ``kb remove`` takes it out."""
    layer = tmp_path / "kb"
    rc, out = _cli("kb", "add", str(TIAGO_PRO), "--kb", str(layer))
    assert rc == 0, capsys.readouterr().err
    assert f"added robot tiago_pro to the user knowledge base ({layer / 'tiago_pro.ttl'})" in out
    assert "open_drawer on chest_of_drawers: feasible" in out
    assert "roll_dough on dough: not feasible: " in out  # no wrench at the tool
    assert layer_entries(layer_files(layer))["tiago_pro"].kind == "robot"

    rc, out = _cli("kb", "robots", "--kb", str(layer))
    line = next(x for x in out.splitlines() if x.startswith("tiago_pro "))
    assert "simulated" in line and f"from {layer / 'tiago_pro.ttl'}" in line

    rc, out = _cli("feasible", "open_drawer", "--robot", "tiago_pro", "--kb", str(layer))
    assert rc == 0 and out.startswith("open_drawer on chest_of_drawers with tiago_pro: feasible")
    from ontology.extension import load_layered

    model = PlatformModel.from_kb(load_layered(layer), "tiago_pro")
    assert model.base_kind == "planar" and model.gripper is not None and "tool" in model.frames

    # a second add of the same robot is refused and changes nothing
    before = (layer / "tiago_pro.ttl").read_bytes()
    rc, _ = _cli("kb", "add", str(TIAGO_PRO), "--kb", str(layer))
    assert rc == 2 and "a robot of this name is already in the knowledge base" in capsys.readouterr().err
    assert (layer / "tiago_pro.ttl").read_bytes() == before

    rc, out = _cli("kb", "remove", "tiago_pro", "--kb", str(layer))
    assert rc == 0 and "removed robot tiago_pro" in out
    assert layer_files(layer) == []
    rc, _ = _cli("kb", "remove", "tiago_pro", "--kb", str(layer))
    assert rc == 2 and "is neither an object nor a robot of the user layer" in capsys.readouterr().err


@requires_java
def test_a_robot_the_simulation_cannot_set_up_is_refused(tmp_path, cache_dir):
    """A URDF link that does not exist: the last check reads the model as a run would."""
    bad = tmp_path / "bad.yaml"
    bad.write_text(_yaml(**{"chain_tip: gripper_right_base_link": "chain_tip: no_such_link"}))
    from planner.kb_cli import _usable

    with pytest.raises(ExtensionError) as exc:
        add_file(bad, layer_dir=tmp_path / "kb", cache_dir=cache_dir, check=_usable)
    assert any("has no link 'no_such_link'" in e for e in exc.value.errors), exc.value.errors
    assert not (tmp_path / "kb").exists()


@requires_java
def test_objects_and_robots_in_one_file_are_refused(tmp_path, cache_dir):
    text = yaml_to_turtle(TIAGO_PRO.read_text(), source="tiago_pro.yaml")
    chest = (REPO / "examples" / "filing_drawer.ttl").read_text()
    both = tmp_path / "both.ttl"
    body = "\n".join(line for line in chest.splitlines() if not line.startswith("@prefix"))
    both.write_text(text + "\n" + body)
    with pytest.raises(ExtensionError) as exc:
        add_file(both, layer_dir=tmp_path / "kb", cache_dir=cache_dir)
    assert "add them in separate files" in str(exc.value)


@requires_java
def test_a_platform_file_may_not_change_a_shipped_robot(tmp_path, cache_dir):
    """A new property declared the inverse of rh:hasComponent, asserted of one of the new
    robot's sensors toward panda, would give panda that sensor (and every shipped component
    a new fact): refused, and nothing is written."""
    text = yaml_to_turtle(TIAGO_PRO.read_text(), source="tiago_pro.yaml")
    path = tmp_path / "inverse.ttl"
    path.write_text(text + "\nrh:partOfRobot a owl:ObjectProperty ; owl:inverseOf rh:hasComponent .\n"
                    "rh:tiago_pro_motor_effort rh:partOfRobot rh:panda .\n")
    with pytest.raises(ExtensionError) as exc:
        add_file(path, layer_dir=tmp_path / "kb", cache_dir=cache_dir)
    assert "not change what the knowledge base infers about shipped individuals" in str(exc.value)
    assert not (tmp_path / "kb").exists()


def test_remove_entry_refuses_a_shipped_robot(tmp_path, cache_dir):
    with pytest.raises(ExtensionError) as exc:
        remove_entry("panda", layer_dir=tmp_path / "kb", cache_dir=cache_dir)
    assert "panda is shipped with robohow, not in the user layer" in str(exc.value)
