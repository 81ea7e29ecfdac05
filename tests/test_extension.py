"""The user layer of the knowledge base (ontology/extension.py): YAML form, checks, HermiT, storage.

HermiT needs a Java runtime; those tests are skipped without one.  The module shares one
cache directory and one accepted layer (bedside_cabinet.yaml + filing_drawer.ttl), so it
reasons five times: the shipped files, + the cabinet, + the filing drawer, and the
inconsistent example against the empty and against the accepted layer.
"""
from __future__ import annotations

import math
import re
from pathlib import Path
from types import SimpleNamespace
from typing import Optional

import pytest
import rdflib
from rdflib import RDF, Literal

from ontology import RH, SHIPPED_FILES, KnowledgeBase, KnowledgeBaseError
from ontology.extension import (
    AddResult,
    ExtensionError,
    add_file,
    check_object_graph,
    default_layer_dir,
    layer_files,
    yaml_to_turtle,
)

REPO = Path(__file__).resolve().parents[1]
EXAMPLES = REPO / "examples"
requires_java = pytest.mark.java  # skipped without a Java runtime (tests/conftest.py)

# broken example -> what one of its error messages must say
BROKEN = {
    "missing_handle_axis.ttl": ("no feature plays rh:HandleAxis, which rh:open_drawer needs",),
    "bad_versor.ttl": ("rh:broken_bad_versor_handle_normal: a versor must have unit norm, this one has norm 2",),
    "unknown_joint_type.ttl": ("joint type rh:BallJoint unknown (known: rh:FixedJoint, rh:PrismaticJoint, "
                               "rh:RevoluteJoint)",),
    "inconsistent.ttl": ("HermiT finds the knowledge base inconsistent with this file: "
                         "rh:broken_inconsistent_drawer is both a rh:", "rh:Drawer", "rh:Handle", "disjoint"),
    "not_yaml.yaml": ("not valid YAML: line 5",),
    "missing_travel.yaml": ("drawer.travel: missing",),
    "printer_texture_escapes.yaml": ("printer.texture: '../compact_printer_front.png' climbs out of the "
                                     "description's folder",),
    "printer_texture_not_an_image.yaml": ("printer.texture: 'not_yaml.yaml' is not an image: a PNG or a JPEG "
                                          "file is needed",),
}


def _says(errors: list[str], fragments: tuple[str, ...]) -> bool:
    return any(all(f in e for f in fragments) for e in errors)

# the shipped chest's dimensions in the short form (under another name)
CHEST_YAML = """\
object: chest_copy
label: chest copy
scene_name: chest_copy
body:   {width: 0.60, depth: 0.40, height: 0.36, wall_thickness: 0.018}
drawer: {height: 0.14, clearance: 0.004, mass: 2.0, travel: 0.30, resistance: 8.0}
handle: {length: 0.20, thickness: 0.02, standoff: 0.05, friction: 1.0}
"""


def _snapshot(d: Path) -> Optional[dict]:
    """Every file under ``d`` with its bytes (None when ``d`` does not exist)."""
    if not d.exists():
        return None
    return {str(p.relative_to(d)): p.read_bytes() for p in sorted(d.rglob("*"))}


def _num(v) -> Optional[float]:
    return None if v is None else float(v.toPython())


# ------------------------------------------------------------------------------ fixtures
@pytest.fixture(scope="module")
def base(cache_dir) -> KnowledgeBase:
    return KnowledgeBase.load(cache_dir=cache_dir)


@pytest.fixture(scope="module")
def accepted(tmp_path_factory, cache_dir, base) -> SimpleNamespace:
    """A layer holding the two good examples, added one after the other."""
    layer = tmp_path_factory.mktemp("accepted") / "kb"
    cabinet = add_file(EXAMPLES / "bedside_cabinet.yaml", layer_dir=layer, cache_dir=cache_dir)
    filing = add_file(EXAMPLES / "filing_drawer.ttl", layer_dir=layer, cache_dir=cache_dir)
    return SimpleNamespace(layer=layer, cabinet=cabinet, filing=filing, kb=filing.kb)


# ------------------------------------------------------------------------------ layer dir
def test_default_layer_dir(monkeypatch, tmp_path):
    monkeypatch.setenv("ROBOHOW_KB", str(tmp_path / "mine"))
    assert default_layer_dir() == tmp_path / "mine"
    monkeypatch.delenv("ROBOHOW_KB")
    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path / "data"))
    assert default_layer_dir() == tmp_path / "data" / "robohow" / "kb"
    monkeypatch.delenv("XDG_DATA_HOME")
    monkeypatch.setenv("HOME", str(tmp_path))
    assert default_layer_dir() == tmp_path / ".local" / "share" / "robohow" / "kb"


def test_layer_files(tmp_path):
    assert layer_files(tmp_path / "absent") == []
    for name in ("b.ttl", "a.ttl", "notes.txt", ".a-123.tmp", ".hidden.ttl"):
        (tmp_path / name).write_text("")
    assert layer_files(tmp_path) == [tmp_path / "a.ttl", tmp_path / "b.ttl"]


# ------------------------------------------------------------------------------ YAML form
def test_yaml_round_trip_matches_the_shipped_chest():
    """The YAML of the shipped chest's parameters gives the shipped chest's layout."""
    new = rdflib.Graph().parse(data=yaml_to_turtle(CHEST_YAML, source="chest.yaml"), format="turtle")
    shipped = KnowledgeBase.load(reason=False).graph

    def layout(g, obj):
        joints = {str(g.value(j, RH.jointName)): (
            {c for c in g.objects(j, RDF.type) if c != rdflib.OWL.NamedIndividual},
            str(g.value(g.value(j, RH.parentLink), RH.linkName)),
            str(g.value(g.value(j, RH.childLink), RH.linkName)),
            [_num(g.value(j, RH[p])) for p in ("x", "y", "z", "roll", "pitch", "yaw", "dx", "dy", "dz",
                                                "lowerLimit", "upperLimit", "resistance")])
            for j in g.objects(obj, RH.hasJoint)}
        features = {g.value(f, RH.hasRole): (
            {c for c in g.objects(f, RDF.type) if c != rdflib.OWL.NamedIndividual},
            str(g.value(g.value(f, RH.locatedIn), RH.linkName)),
            [_num(g.value(f, RH[p])) for p in ("x", "y", "z", "dx", "dy", "dz")])
            for f in g.objects(obj, RH.hasFeature)}
        links = {str(g.value(link, RH.linkName)): (
            {c for c in g.objects(link, RDF.type) if c != rdflib.OWL.NamedIndividual},
            {p: _num(o) for p, o in g.predicate_objects(link) if isinstance(o, Literal) and p != RH.linkName
             and o.datatype is not None})
            for link in g.objects(obj, RH.hasLink)}
        root = str(g.value(g.value(obj, RH.rootLink), RH.linkName))
        return joints, features, links, root

    got, want = layout(new, RH.chest_copy), layout(shipped, RH.chest_of_drawers)
    assert got[0].keys() == want[0].keys() == {"drawer_joint", "handle_joint", "handle_rest_joint"}
    for name in want[0]:
        g_types, g_parent, g_child, g_vals = got[0][name]
        w_types, w_parent, w_child, w_vals = want[0][name]
        assert (g_types, g_parent, g_child) == (w_types, w_parent, w_child), name
        assert g_vals == pytest.approx(w_vals, abs=1e-12, nan_ok=False), name
    assert got[1].keys() == want[1].keys() and len(want[1]) == 6
    for role in want[1]:
        assert got[1][role][:2] == want[1][role][:2], role
        assert got[1][role][2] == pytest.approx(want[1][role][2], abs=1e-12), role
    assert got[2] == want[2] and got[3] == want[3] == "body"
    assert (RH.chest_copy, RDF.type, RH.ChestOfDrawers) in new
    assert str(new.value(RH.chest_copy, RH.sceneName)) == "chest_copy"


def test_yaml_numbers_are_exact_decimals():
    text = yaml_to_turtle(CHEST_YAML, source="chest.yaml")
    assert "rh:z 0.268 ;" in text  # 0.36 - 0.018 - 0.004 - 0.07, not 0.26799999999999996
    assert not re.search(r"\d[eE][-+]?\d", text), "no exponents: they would be xsd:double"
    g = rdflib.Graph().parse(data=text, format="turtle")
    for _, p, o in g:
        if isinstance(o, Literal) and p in (RH.x, RH.z, RH.width, RH.upperLimit):
            assert o.datatype == rdflib.XSD.decimal


@pytest.mark.parametrize("edit, message", [
    (lambda t: t.replace(" travel: 0.30,", ""), "drawer.travel: missing"),
    (lambda t: t.replace("mass: 2.0", "mass: heavy"), "drawer.mass: must be a number, not 'heavy'"),
    (lambda t: t.replace("mass: 2.0", "mass: -2.0"), "drawer.mass: must be positive"),
    (lambda t: t.replace("standoff:", "standof:"), "handle.standof: unknown key"),
    (lambda t: t + "colour: red\n", "colour: unknown key"),
    (lambda t: t.replace("object: chest_copy", "object: Chest Copy"), "object: 'Chest Copy' is not a lower-case name"),
    (lambda t: t.replace("object: chest_copy\n", ""), "object: missing"),
    (lambda t: t.replace("body:   {width: 0.60, depth: 0.40, height: 0.36, wall_thickness: 0.018}", "body: 3"),
     "body: must be a mapping"),
    (lambda t: "- a list\n", "must be a mapping"),
])
def test_yaml_errors_name_the_key(edit, message):
    with pytest.raises(ExtensionError) as info:
        yaml_to_turtle(edit(CHEST_YAML), source="x.yaml")
    assert any(message in e for e in info.value.errors), info.value.errors
    assert str(info.value).startswith("x.yaml: rejected")
    assert isinstance(info.value, KnowledgeBaseError)


CUPBOARD = EXAMPLES / "wall_cupboard.yaml"


def test_a_door_without_its_optional_keys_and_doors_that_do_not_fit():
    """damping and clearance are optional; a handle off the door, a bar taller than it and a
    travel beyond half a turn are errors naming the key."""
    text = CUPBOARD.read_text()
    plain = re.sub(r",\s*damping: [0-9.]+", "", text)
    assert "damping:" not in plain
    g = rdflib.Graph().parse(data=yaml_to_turtle(plain, source="c.yaml"), format="turtle")
    assert (None, RH.jointName, Literal("door_joint")) in g
    for old, new, message in [("offset: 0.05", "offset: 3", "door.handle.offset: 3 m from the free edge is off the"),
                              ("length: 0.14", "length: 2.0", "door.handle: a 2.0 m bar"),
                              ("travel: 1.9", "travel: 100", "door.travel: 100 rad must be in (0, pi]")]:
        assert old in text, old
        with pytest.raises(ExtensionError) as info:
            yaml_to_turtle(text.replace(old, new), source="c.yaml")
        assert any(message in e for e in info.value.errors), info.value.errors


def test_the_target_drawer_is_one_of_the_drawers():
    text = (EXAMPLES / "three_drawer_chest.yaml").read_text().replace("target: middle", "target: fourth")
    with pytest.raises(ExtensionError) as info:
        yaml_to_turtle(text, source="c.yaml")
    assert info.value.errors == ["target: 'fourth' is none of the drawers (top, middle, bottom)"]


def test_yaml_lists_every_problem_at_once():
    text = CHEST_YAML.replace(" travel: 0.30,", "").replace("mass: 2.0", "mass: true")
    with pytest.raises(ExtensionError) as info:
        yaml_to_turtle(text, source="x.yaml")
    assert info.value.errors == ["drawer.mass: must be a number, not True", "drawer.travel: missing"]


# ------------------------------------------------------------------------------ checks
def _graph(text: str) -> rdflib.Graph:
    return rdflib.Graph().parse(data=text, format="turtle")


@requires_java
def test_the_yaml_chest_passes_the_checks(base):
    assert check_object_graph(_graph(yaml_to_turtle(CHEST_YAML, source="c.yaml")), base) == []


@requires_java
@pytest.mark.parametrize("old, new, message", [
    ('rh:sceneName "chest_copy"', 'rh:sceneName "chest"', "rh:sceneName 'chest' is already used by rh:chest_of_drawers"),
    ('rh:sceneName "chest_copy"', 'rh:sceneName "robot"', "is reserved"),
    ('rh:linkName "handle" ;', 'rh:linkName "drawer" ;', "link names must be unique within rh:chest_copy"),
    ("rh:dx 1.0 ; rh:dy 0.0 ; rh:dz 0.0 ; rh:lowerLimit", "rh:dx 1.0 ; rh:dy 1.0 ; rh:dz 0.0 ; rh:lowerLimit",
     "rh:chest_copy_drawer_joint: a joint axis must have unit norm, this one has norm 1.41421"),
    ("rh:upperLimit 0.3 ;", "rh:upperLimit -0.1 ;", "rh:lowerLimit 0 must be less than rh:upperLimit -0.1"),
    ("rh:parentLink rh:chest_copy_drawer ;", "rh:parentLink rh:chest_drawer ;",
     "its parent link rh:chest_drawer is not a link of rh:chest_copy"),
    ("rh:hasRole rh:HandlePoint", "rh:hasRole rh:HandlePnt", "did you mean rh:HandlePoint?"),
    ("rh:locatedIn rh:chest_copy_drawer ;", "rh:locatedIn rh:chest_handle ;", "is not a link of rh:chest_copy"),
    ("rh:wallThickness 0.018", "rh:wallThickness 1.8e-2", 'not an xsd:decimal (write 0.2, not 2e-1'),
    ("rh:hasRole rh:FrontPlane", "rh:hasRole rh:HandleAxis", "2 features play rh:HandleAxis"),
    ("rh:chest_copy a owl:NamedIndividual, rh:ChestOfDrawers", "rh:chest_copy a owl:NamedIndividual, rh:Chest",
     "the file describes no rh:Object"),
    ("rh:rootLink rh:chest_copy_body", "rh:rootLink rh:chest_copy_drawer",
     "the root link of rh:chest_copy is the child of rh:chest_copy_drawer_joint"),
    ("rh:chest_copy_drawer_front a owl:NamedIndividual, rh:PlaneFeature", "rh:chest_copy_drawer_front a owl:NamedIndividual, rh:PlaneFeature, rh:PointFeature",
     "2 feature types (rh:PlaneFeature, rh:PointFeature)"),
])
def test_structural_problems_are_named(base, old, new, message):
    text = yaml_to_turtle(CHEST_YAML, source="c.yaml")
    assert old in text
    errors = check_object_graph(_graph(text.replace(old, new, 1)), base)
    assert any(message in e for e in errors), errors


@requires_java
def test_a_new_file_may_not_edit_the_shipped_individuals(base):
    text = yaml_to_turtle(CHEST_YAML, source="c.yaml") + "rh:chest_of_drawers rh:hasFeature rh:chest_copy_drawer_front .\n"
    errors = check_object_graph(_graph(text), base)
    assert any(e.startswith("rh:chest_of_drawers: this name is already used") for e in errors), errors


# ------------------------------------------------------------------------------ add_file
@requires_java
@pytest.mark.parametrize("name", sorted(BROKEN))
def test_broken_examples_are_rejected_and_leave_no_trace(name, tmp_path, cache_dir, base):
    path = EXAMPLES / "broken" / name
    assert path.read_text().startswith("# BROKEN: "), "each broken example says what is wrong"
    layer = tmp_path / "kb"
    with pytest.raises(ExtensionError) as info:
        add_file(path, layer_dir=layer, cache_dir=cache_dir)
    assert _says(info.value.errors, BROKEN[name]), info.value.errors
    assert str(path) in str(info.value)
    assert not layer.exists(), "a rejected file does not even create the layer directory"


@requires_java
@pytest.mark.parametrize("name", sorted(BROKEN))
def test_broken_examples_leave_an_accepted_layer_byte_identical(name, accepted, cache_dir):
    before = _snapshot(accepted.layer)
    with pytest.raises(ExtensionError) as info:
        add_file(EXAMPLES / "broken" / name, layer_dir=accepted.layer, cache_dir=cache_dir)
    assert _says(info.value.errors, BROKEN[name]), info.value.errors
    assert _snapshot(accepted.layer) == before


@requires_java
def test_good_examples_are_accepted(accepted, cache_dir):
    assert isinstance(accepted.cabinet, AddResult)
    assert accepted.cabinet.objects == ["bedside_cabinet"] and accepted.filing.objects == ["filing_drawer"]
    assert accepted.cabinet.path == accepted.layer / "bedside_cabinet.ttl"
    # no temp files; .lock serialises the changes of the layer (ontology.extension.layer_lock)
    assert sorted(_snapshot(accepted.layer)) == [".lock", "bedside_cabinet.ttl", "filing_drawer.ttl"]
    assert accepted.filing.path.read_bytes() == (EXAMPLES / "filing_drawer.ttl").read_bytes()  # Turtle kept as written

    kb = KnowledgeBase.load([*SHIPPED_FILES, *layer_files(accepted.layer)], cache_dir=cache_dir)
    assert kb.from_cache, "the stored files are the ones HermiT reasoned over"
    assert kb.objects() == ["bedside_cabinet", "chest_of_drawers", "dough", "filing_cabinet", "filing_drawer",
                            "office_chair", "office_desk_1", "office_desk_2", "printer", "rolling_pin",
                            "storage_box", "table"]
    assert accepted.kb.objects() == kb.objects()
    assert set(accepted.kb.paths) == {*SHIPPED_FILES, *layer_files(accepted.layer)}
    g = kb.graph
    for obj in ("bedside_cabinet", "filing_drawer"):
        assert (RH[obj], RDF.type, RH.PullOpenable) in g, obj
    assert (RH.filing_drawer, RDF.type, RH.ChestOfDrawers) in g  # through its own subclass
    assert (RH.bedside_cabinet_drawer, RH.movedByJoint, RH.bedside_cabinet_drawer_joint) in g


@requires_java
def test_an_accepted_object_binds_the_open_drawer_templates(accepted):
    from controller.language import program_from_data
    from knowledge.reasoner import Reasoner

    program = program_from_data(Reasoner(accepted.kb).spec("open_drawer", robot="panda", obj="bedside_cabinet"))
    assert program.primitives["handle_position"].object_frame == "cabinet/handle"
    assert program.primitives["opening_axis"].object_frame == "cabinet/handle_rest"


@requires_java
def test_adding_the_same_object_twice_is_a_name_clash(accepted, cache_dir):
    before = _snapshot(accepted.layer)
    with pytest.raises(ExtensionError) as info:
        add_file(EXAMPLES / "bedside_cabinet.yaml", layer_dir=accepted.layer, cache_dir=cache_dir)
    assert info.value.errors == ["rh:bedside_cabinet: an object of this name is already in the knowledge "
                                 "base; pick a new name (or remove the stored file to replace it)"]
    assert _snapshot(accepted.layer) == before


@requires_java
def test_other_formats_and_parse_errors(tmp_path, cache_dir, base):
    bad = tmp_path / "bad.ttl"
    bad.write_text("@prefix rh: <https://robohow.invalid/ontology#> .\nrh:x rh:y .\n")
    with pytest.raises(ExtensionError, match=r"not valid Turtle: line 2"):
        add_file(bad, layer_dir=tmp_path / "kb", cache_dir=cache_dir)
    # RDF/XML is read too (and converted to Turtle): the bad versor is still found
    owl = tmp_path / "bad_versor.owl"
    rdflib.Graph().parse(EXAMPLES / "broken" / "bad_versor.ttl").serialize(owl, format="xml")
    with pytest.raises(ExtensionError, match="this one has norm 2"):
        add_file(owl, layer_dir=tmp_path / "kb", cache_dir=cache_dir)
    with pytest.raises(ExtensionError, match="unsupported file type '.json'"):
        add_file(tmp_path / "x.json", layer_dir=tmp_path / "kb", cache_dir=cache_dir)
    assert not (tmp_path / "kb").exists()


# ------------------------------------------------------------------------------ simulation
@requires_java
def test_articulated_models_from_kb(accepted):
    """What the simulation reads of an added object: its scene name, links with their
    shapes, joints with limits and resistance, features; objects without geometry are
    refused naming what is missing."""
    from sim.articulated import ArticulatedModel, UnbuildableObjectError

    kb = accepted.kb
    cabinet = ArticulatedModel.from_kb(kb, "bedside_cabinet")
    assert cabinet.scene_name == "cabinet" and cabinet.root == "body"
    drawer = cabinet.moving_joint("handle")
    assert (drawer.name, drawer.type, drawer.lower, drawer.upper) == ("drawer_joint", "prismatic", 0.0, 0.25)
    assert drawer.resistance == pytest.approx(5.0)
    assert all(link.shapes for link in cabinet.links if link.name != "handle_rest")
    assert cabinet.feature("HandlePoint").link == "handle"
    filing = ArticulatedModel.from_kb(kb, "filing_drawer")
    assert filing.scene_name == "filing" and filing.moving_joint("handle").upper == pytest.approx(0.40)
    with pytest.raises(UnbuildableObjectError, match="unknown object 'wardrobe'"):
        ArticulatedModel.from_kb(kb, "wardrobe")


@requires_java
def test_an_object_model_the_simulation_cannot_build_is_named(accepted):
    from sim.articulated import ArticulatedModel, UnbuildableObjectError

    g = rdflib.Graph()
    g += accepted.kb.graph
    g.remove((RH.bedside_cabinet_drawer_joint, RH.upperLimit, None))
    with pytest.raises(UnbuildableObjectError) as info:
        ArticulatedModel.from_kb(SimpleNamespace(graph=g), "bedside_cabinet")
    assert "rh:bedside_cabinet_drawer_joint has no rh:upperLimit; the simulation needs it" in str(info.value)


@requires_java
@pytest.mark.parametrize("obj", ["bedside_cabinet", "filing_drawer"])
def test_generated_chest_loads_and_its_drawer_moves_within_limits(accepted, obj):
    import pybullet as p

    from sim.articulated import ArticulatedModel, load_articulated
    from sim.world import World

    model = ArticulatedModel.from_kb(accepted.kb, obj)
    joint = model.moving_joint("handle")
    with World() as world:
        chest = load_articulated(world, model, position=(1.0, 0.0, 0.2), yaw=0.0)
        assert set(chest.links) == {link.name for link in model.links}
        info = p.getJointInfo(chest.id, chest.joints[joint.name], physicsClientId=world.client)
        assert (info[8], info[9]) == pytest.approx((0.0, joint.upper))
        pos, _ = chest.link_pose("handle")
        rest, _ = chest.link_pose("handle_rest")
        assert pos == pytest.approx(rest, abs=1e-6)  # closed: the handle is at its rest frame

        def drive(velocity: float, seconds: float = 2.0) -> list[float]:
            p.setJointMotorControl2(chest.id, chest.joints[joint.name], p.VELOCITY_CONTROL,
                                    targetVelocity=velocity, force=200.0, physicsClientId=world.client)
            trace = []
            for _ in range(int(seconds / world.time_step)):
                world.step()
                trace.append(chest.joint_value(joint.name))
            return trace

        opening = drive(0.3)  # m/s: PyBullet's limits are soft by about one step of travel
        assert max(opening) <= joint.upper + 2e-3
        assert opening[-1] == pytest.approx(joint.upper, abs=5e-3)
        pos, _ = chest.link_pose("handle")
        assert math.dist(pos, rest) == pytest.approx(opening[-1], abs=1e-3)  # slides along the opening axis
        assert chest.published_values()[f"{model.scene_name}/{joint.name}"] == pytest.approx(opening[-1])
        closing = drive(-0.3)
        assert min(closing) >= -2e-3 and closing[-1] == pytest.approx(0.0, abs=5e-3)
