"""The knowledge base's ontology: files, HermiT consistency and inferences, templates, cache.

The reasoning tests need a Java runtime (HermiT); they are skipped without one.  One cold
load (HermiT, ~5 s) is shared by the module; the cache tests add one more.
"""
from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
import rdflib
from rdflib import OWL, RDF, RDFS, BNode, Literal, URIRef

import ontology.kb as kb_module
from ontology import (
    RH,
    SHIPPED_FILES,
    InconsistentKnowledgeBaseError,
    KnowledgeBase,
    KnowledgeBaseError,
    UnknownNameError,
)

REPO = Path(__file__).resolve().parents[1]
requires_java = pytest.mark.java  # skipped without a Java runtime (tests/conftest.py)


@pytest.fixture(scope="module")
def kb(cache_dir) -> KnowledgeBase:  # (tests using it are marked requires_java)
    return KnowledgeBase.load(cache_dir=cache_dir)


@pytest.fixture(scope="module")
def asserted() -> rdflib.Graph:
    return KnowledgeBase.load(reason=False).graph


# ------------------------------------------------------------------------------ files
def test_files_parse_and_declare_every_term():
    """Each file is Turtle with an ontology header; every rh: term is declared (Protégé-clean)."""
    merged = rdflib.Graph()
    for path in SHIPPED_FILES:
        g = rdflib.Graph().parse(path, format="turtle")
        assert len(g) > 50, path
        assert any(str(o).startswith("https://robohow.invalid/ontology") for o in g.subjects(RDF.type, OWL.Ontology))
        merged += g
    declared_props = set()
    for kind in (OWL.ObjectProperty, OWL.DatatypeProperty, OWL.AnnotationProperty):
        declared_props |= set(merged.subjects(RDF.type, kind))
    classes = set(merged.subjects(RDF.type, OWL.Class))
    undeclared = set()
    for s, p, o in merged:
        if str(p).startswith(str(RH)) and p not in declared_props:
            undeclared.add(p)
        if p == RDF.type and str(o).startswith(str(RH)) and o not in classes:
            undeclared.add(o)
        if isinstance(s, URIRef) and str(s).startswith(str(RH)) and (s, RDF.type, None) not in merged:
            undeclared.add(s)
    assert not undeclared, sorted(map(str, undeclared))
    for s in set(merged.subjects(RDF.type, OWL.NamedIndividual)):
        assert any(c != OWL.NamedIndividual for c in merged.objects(s, RDF.type)), f"{s} has no class"


def test_bad_turtle_names_the_file(tmp_path):
    bad = tmp_path / "broken.ttl"
    bad.write_text("@prefix rh: <https://robohow.invalid/ontology#> .\nrh:x rh:y .\n")
    with pytest.raises(KnowledgeBaseError, match="broken.ttl"):
        KnowledgeBase.load([*SHIPPED_FILES, bad], reason=False)


def test_missing_java_is_a_typed_error(tmp_path, monkeypatch):
    import owlready2

    from ontology import ReasonerUnavailableError

    monkeypatch.setattr(owlready2, "JAVA_EXE", str(tmp_path / "no-java-here"))
    with pytest.raises(ReasonerUnavailableError, match="Java runtime"):
        KnowledgeBase.load(cache_dir=tmp_path)


# ------------------------------------------------------------------------------ reasoning
@requires_java
def test_hermit_finds_the_kb_consistent(kb):
    assert kb.reasoned
    assert len(kb.graph) > len(KnowledgeBase.load(reason=False).graph)


@requires_java
def test_inconsistent_addition_raises_typed_error(tmp_path, cache_dir):
    extra = tmp_path / "bad.ttl"
    extra.write_text("@prefix rh: <https://robohow.invalid/ontology#> .\nrh:panda a rh:Object .\n")
    with pytest.raises(InconsistentKnowledgeBaseError) as info:
        KnowledgeBase.load([*SHIPPED_FILES, extra], cache_dir=cache_dir)
    err = info.value
    assert "rh:panda" in err.individuals
    assert any("rh:panda" in c and "rh:Platform" in c and "disjoint" in c for c in err.causes), err.causes
    assert extra in err.files
    assert not list(cache_dir.glob(".inferred-*")), "no partial cache file is left behind"


@requires_java
def test_inferred_capabilities(kb, asserted):
    # nothing is asserted: every platform capability comes from the reasoner
    assert not list(asserted.subject_objects(RH.hasCapability))
    panda, pr2 = set(kb.capabilities("panda")), set(kb.capabilities("pr2"))
    assert "ForceSensingAtTool" in panda  # joint torque sensing in the arm
    assert (RH.panda_joint_torque, RDF.type, RH.ToolWrenchSensor) in kb.graph
    assert "ForceSensingAtTool" not in pr2 and "PhysicalInteractionControl" not in pr2
    assert "CompliantPositioningControl" in pr2  # compliance from the motor efforts
    assert "Navigation" in kb.capabilities("tiago") and "Navigation" in pr2
    assert "Navigation" not in panda and "Vision" not in panda
    assert "Balance" in kb.capabilities("talos")
    assert "Balance" not in kb.capabilities("tiago")
    for legged in ("romeo", "talos", "hrp2", "hrp4"):
        assert (RH[legged], RH.requiresCapability, RH.Balance) in kb.graph
        assert "Balance" in kb.capabilities(legged)
    sims = {kb.name(s): str(o) for s, o in kb.graph.subject_objects(RH.simulationModel)}
    assert sims == {"panda": "panda", "tiago": "tiago", "pr2": "pr2", "romeo": "romeo", "talos": "talos_full"}
    assert kb.robots() == sorted(["panda", "tiago", "pr2", "romeo", "talos", "boxy", "hrp2", "hrp4"])


def _recipe_holds(g: rdflib.Graph, platform: URIRef, cap: URIRef, seen: frozenset = frozenset()) -> bool:
    """A capability recipe evaluated without the reasoner (what Prolog explanations walk)."""
    if cap in seen:
        return False
    seen = seen | {cap}
    alternatives = list(g.objects(cap, RH.alternativeCapability))
    if alternatives:
        return any(_recipe_holds(g, platform, a, seen) for a in alternatives)
    framework = g.value(platform, RH.controlFramework)
    sources = 0
    for needed in g.objects(cap, RH.requiresCapability):
        if not _recipe_holds(g, platform, needed, seen):
            return False
    for cls in g.objects(cap, RH.providedByComponent):
        sources += 1
        if not any((c, RDF.type, cls) in g for c in g.objects(platform, RH.hasComponent)):
            return False
    behaviour = g.value(cap, RH.forBehaviour)
    if behaviour is not None:
        sources += 1
        if (framework, RH.implementsBehaviour, behaviour) not in g:
            return False
    if (cap, RDF.type, RH.ExpressionCapability) in g:
        sources += 1
        if (framework, RH.providesCapability, cap) not in g:
            return False
    return sources > 0


@requires_java
def test_capability_recipes_agree_with_the_reasoner(kb):
    g = kb.graph
    caps = set(g.subjects(RDF.type, RH.Capability))
    assert len(caps) >= 25
    for robot in kb.robots():
        inferred = set(g.objects(RH[robot], RH.hasCapability))
        by_recipe = {c for c in caps if _recipe_holds(g, RH[robot], c)}
        assert by_recipe == inferred, (robot, sorted(map(kb.name, by_recipe ^ inferred)))


@requires_java
def test_classification_pull_openable(kb):
    pull = {kb.name(s) for s in kb.graph.subjects(RDF.type, RH.PullOpenable)}
    assert pull == {"chest_of_drawers", "printer"}
    assert (RH.printer, RDF.type, RH.HingeOpenable) in kb.graph
    assert (RH.printer, RDF.type, RH.ButtonOperated) in kb.graph
    assert (RH.dough, RDF.type, RH.PullOpenable) not in kb.graph
    assert (RH.chest_drawer, RDF.type, RH.PrismaticPart) in kb.graph
    assert (RH.chest_drawer, RH.movedByJoint, RH.chest_drawer_joint) in kb.graph  # inverse materialised
    assert (RH.chest_of_drawers, RH.hasPart, RH.chest_handle) in kb.graph  # transitive part-of


@requires_java
def test_ordered_actions(kb):
    assert kb.tasks() == ["open_door", "open_drawer", "operate_printer", "roll_dough"]
    assert kb.actions("open_drawer") == ["approach", "grasp", "open"]
    assert kb.actions("open_door") == ["approach", "grasp", "swing"]
    assert kb.actions("operate_printer") == ["search", "navigate", "look", "open_lower_tray", "let_go",
                                             "open_upper_cover", "push_power_button"]
    assert kb.actions("roll_dough") == ["raise_tool", "approach_pin", "descend", "grasp", "lift", "to_start", "press", "roll_out", "lift_off", "recentre", "press_again", "roll_back", "lift_off_again", "look"]
    assert kb.actions("operate_printer", expand=True)[6:9] == [
        "open_lower_tray/approach", "open_lower_tray/grasp", "open_lower_tray/open"]
    assert (RH.roll_dough, RH.repeatUntil, RH.rd_circular) in kb.graph
    assert (RH.open_drawer_approach, RH.precedes, RH.open_drawer_open) in kb.graph
    assert kb.objects() == ["chest_of_drawers", "dough", "filing_cabinet", "office_chair", "office_desk_1",
                            "office_desk_2", "printer", "rolling_pin", "storage_box", "table"]


@requires_java
def test_requirements_travel_up_to_the_task(kb):
    needs = {kb.name(c) for c in kb.graph.objects(RH.roll_dough_roll_out, RH.requiresCapability)}
    assert {"PhysicalInteractionControl", "ForceSensingAtTool", "MoveTowardControl", "ForceLimitControl"} <= needs
    op = {kb.name(c) for c in kb.graph.objects(RH.operate_printer, RH.requiresCapability)}
    assert {"Navigation", "Vision", "GripForceSensing", "CompliantPositioningControl"} <= op


@requires_java
def test_every_drawer_role_is_bound_by_the_chest(kb):
    g = kb.graph
    roles = set(g.objects(RH.open_drawer, RH.requiresRole))
    assert {kb.name(r) for r in roles} == {
        "HandlePoint", "HandleAxis", "HandleNormal", "HandleRestPoint", "OpeningAxis",
        "robot_tool", "robot_finger_left", "robot_finger_right"}
    for obj, task in (("chest_of_drawers", "open_drawer"), ("printer", "open_drawer"),
                      ("printer", "operate_printer"), ("dough", "roll_dough")):
        bound = _features(g, RH[obj], RH[task])
        for role in g.objects(RH[task], RH.requiresRole):
            if (role, RDF.type, RH.FeatureRole) in g:
                assert role in bound, (obj, kb.name(role))
    # every drawer constraint and monitor has an expression, a behaviour / comparison and a level
    for tpl in (RH.tpl_drawer_approach, RH.tpl_drawer_grasp, RH.tpl_drawer_open):
        for c in g.objects(tpl, RH.hasConstraint):
            assert g.value(c, RH.onExpression) and g.value(c, RH.behaviour) and g.value(c, RH.level), c
        for m in g.objects(tpl, RH.hasMonitor):
            assert g.value(m, RH.comparison) and g.value(m, RH.event) and g.value(m, RH.outcome), m


# ------------------------------------------------------------------------------ templates
def _num(v):
    return float(v.toPython()) if isinstance(v, Literal) else v


def _features(g, obj, task) -> dict:
    """Role -> feature over the object and the task's other objects (one feature per role)."""
    out = {}
    for o in [obj, *g.objects(task, RH.usesObject)]:
        scene = str(g.value(o, RH.sceneName))
        for f in g.objects(o, RH.hasFeature):
            role = g.value(f, RH.hasRole)
            assert role not in out, f"two features play {role}"
            out[role] = (f, scene)
    return out


def _entity(g, prim, features) -> tuple[str, dict]:
    """Object frame and entity of a primitive spec, by the rules of VOCABULARY.md."""
    etype = str(g.value(g.value(prim, RH.entityType), RH.languageName))
    role = g.value(prim, RH.bindsRole)
    xyz = [g.value(prim, p) for p in (RH.x, RH.y, RH.z)]
    dxyz = [g.value(prim, p) for p in (RH.dx, RH.dy, RH.dz)]
    given = any(v is not None for v in xyz + dxyz)
    if (role, RDF.type, RH.FeatureRole) not in g:
        frame = str(g.value(role, RH.languageName))
        origin, direction = [_num(v) for v in xyz], [_num(v) for v in dxyz]
    else:
        feat, scene = features[role]
        frame = f"{scene}/{g.value(g.value(feat, RH.locatedIn), RH.linkName)}"
        anchor = [_num(g.value(feat, p)) or 0.0 for p in (RH.x, RH.y, RH.z)]
        if given:
            origin = [a + (_num(v) or 0.0) for a, v in zip(anchor, xyz)]
            direction = [_num(v) for v in dxyz]
        else:
            origin = anchor
            direction = [_num(g.value(feat, p)) for p in (RH.dx, RH.dy, RH.dz)]
            if g.value(prim, RH.reversed) is not None and g.value(prim, RH.reversed).toPython():
                direction = [-d for d in direction]
    if etype == "point":
        return frame, {"type": "point", "x": origin[0], "y": origin[1], "z": origin[2]}
    if etype == "versor":
        return frame, {"type": "versor", "x": direction[0], "y": direction[1], "z": direction[2]}
    key = "direction" if etype == "line" else "normal"
    return frame, {"type": etype, "origin": origin, key: direction}


def _lit(v):
    if v is None:
        return None
    py = v.toPython()
    return py if isinstance(py, str) else float(py)


def _primitive_actions(g, activity, prefix=""):
    actions = sorted(g.objects(activity, RH.hasAction), key=lambda a: int(g.value(a, RH.actionIndex)))
    for a in actions:
        name = str(g.value(a, RH.programName))
        sub = g.value(a, RH.performs)
        if sub is not None:
            yield from _primitive_actions(g, sub, f"{prefix}{name}_")
        else:
            yield f"{prefix}{name}", a


def _reference_program(kb, task: str, obj: str) -> dict:
    """Bind a task's templates to an object and write the task-language program.

    An executable statement of the binding rules (VOCABULARY.md, "From a template to a
    program"), used here to check that the templates are complete; the knowledge base's
    spec emission must produce the same programs.
    """
    g, t = kb.graph, RH[task]
    features = _features(g, RH[obj], t)
    prog = {"robohow": 1, "name": str(g.value(t, RH.programName)),
            "description": str(g.value(t, RH.description)), "primitives": {}, "expressions": {},
            "constraints": {}, "monitors": {}, "tasks": {}, "states": {}}
    scene = str(g.value(RH[obj], RH.sceneName))

    def add_expression(e):
        name = str(g.value(e, RH.programName))
        etype = g.value(e, RH.expressionType)
        if etype == RH.joint_value:
            prog["expressions"][name] = {"type": "joint", "joint": str(g.value(e, RH.jointSelector))}
            return name
        refs = {}
        for slot in (RH.p1, RH.p2):
            prim = g.value(e, slot)
            pname = str(g.value(prim, RH.programName))
            frame, entity = _entity(g, prim, features)
            prog["primitives"][pname] = {"object_frame": frame, "entity": entity}
            refs[slot] = pname
        prog["expressions"][name] = {"type": str(g.value(etype, RH.languageName)),
                                     "p1": refs[RH.p1], "p2": refs[RH.p2]}
        return name

    def add_monitor(m):
        name = str(g.value(m, RH.programName))
        if (m, RDF.type, RH.CompositeMonitorSpec) in g:  # all / any of other monitors
            kind = "all" if g.value(m, RH.allOf) is not None else "any"
            parts = sorted(g.objects(m, RH.allOf if kind == "all" else RH.anyOf), key=order)
            prog["monitors"][name] = {"type": kind, "event": str(g.value(m, RH.event)),
                                      "monitors": [add_monitor(x) for x in parts]}
            return name
        spec = {"event": str(g.value(m, RH.event)),
                "comparison": str(g.value(g.value(m, RH.comparison), RH.languageName))}
        if (m, RDF.type, RH.ExpressionMonitorSpec) in g:
            spec.update(type="expression", expression=add_expression(g.value(m, RH.onExpression)),
                        variable=str(g.value(g.value(m, RH.variable), RH.languageName)))
        else:
            var = str(g.value(g.value(m, RH.externalVariable), RH.languageName))
            spec.update(type="external", variable=var.replace("{object}", scene))
        for key in ("lower", "upper", "value", "tolerance"):
            v = _lit(g.value(m, RH[key]))
            if v is not None:
                spec[key] = v
        prog["monitors"][name] = spec
        return name

    def order(node):
        v = g.value(node, RH.order)
        return (int(v) if v is not None else 0, str(g.value(node, RH.programName)))

    steps = list(_primitive_actions(g, t))
    repeat = g.value(t, RH.repeatUntil)
    for i, (task_name, action) in enumerate(steps):
        tpl = g.value(action, RH.hasTemplate)
        levels = {"safety": [], "primary": [], "auxiliary": []}
        parts = [tpl, *g.objects(tpl, RH.includesTemplate)]
        for c in sorted({c for part in parts for c in g.objects(part, RH.hasConstraint)}, key=order):
            name = str(g.value(c, RH.programName))
            spec = {"expression": add_expression(g.value(c, RH.onExpression)),
                    "behaviour": str(g.value(g.value(c, RH.behaviour), RH.languageName))}
            for key in ("target", "velocity", "force", "lower", "upper", "specification", "weight"):
                v = _lit(g.value(c, RH[key]))
                if v is not None:
                    spec[key] = v
            traj = g.value(c, RH.trajectory)
            if traj is not None:
                spec["trajectory"] = {"type": "trapezoidal", "max_velocity": _lit(g.value(traj, RH.maxVelocity)),
                                      "max_acceleration": _lit(g.value(traj, RH.maxAcceleration))}
            prog["constraints"][name] = spec
            levels[str(g.value(g.value(c, RH.level), RH.languageName))].append(name)
        for e in dict.fromkeys(e for part in parts for e in g.objects(part, RH.tracesExpression)):
            add_expression(e)
        monitors = sorted({m for part in parts for m in g.objects(part, RH.hasMonitor)}, key=order)
        if repeat is not None and i == 0:
            monitors.append(repeat)
        nxt = f"S.{i + 2}" if i + 1 < len(steps) else ("S.1" if repeat is not None else "success")
        transitions = {}
        for m in monitors:
            outcome = g.value(m, RH.outcome)
            transitions[str(g.value(m, RH.event))] = {RH.proceed: nxt, RH.fail: "failure",
                                                      RH.finish: "success"}[outcome]
        prog["tasks"][task_name] = {k: v for k, v in levels.items() if v or k == "primary"}
        prog["tasks"][task_name]["monitors"] = [add_monitor(m) for m in monitors]
        prog["states"][f"S.{i + 1}"] = {"task": task_name, "timeout": _lit(g.value(action, RH.timeout)),
                                       "transitions": transitions}
    prog.update(initial="S.1", success=["success"], failure=["failure"])
    return prog


def _floats(x):
    if isinstance(x, dict):
        return {k: _floats(v) for k, v in x.items()}
    if isinstance(x, list):
        return [_floats(v) for v in x]
    if isinstance(x, (int, float)) and not isinstance(x, bool):
        return float(x)
    return x


@requires_java
def test_drawer_program_is_regenerated_from_the_templates(kb):
    shipped = json.loads((REPO / "tests" / "data" / "drawer_program.json").read_text())
    regenerated = _reference_program(kb, "open_drawer", "chest_of_drawers")
    for section in ("primitives", "expressions", "constraints", "monitors", "tasks", "states"):
        assert _floats(regenerated[section]) == _floats(shipped[section]), section
    assert _floats(regenerated) == _floats(shipped)


@requires_java
@pytest.mark.parametrize("task, obj", [("open_drawer", "printer"), ("operate_printer", "printer"),
                                       ("roll_dough", "dough")])
def test_every_template_binds_to_a_valid_program(kb, task, obj):
    from controller.language import program_from_data

    program = program_from_data(_reference_program(kb, task, obj))
    assert len(program.states) == len(kb.actions(task, expand=True))
    if task == "open_drawer":
        assert program.primitives["handle_position"].object_frame == "printer/tray_handle"


SHIPPED_CHEST_YAML = """\
object: chest_of_drawers
scene_name: chest
support_height: 0.55
body:   {width: 0.60, depth: 0.40, height: 0.36, wall_thickness: 0.018}
drawer: {height: 0.14, clearance: 0.004, mass: 2.0, travel: 0.30, resistance: 8.0}
handle: {length: 0.20, thickness: 0.02, standoff: 0.05, friction: 1.0}
"""


def test_the_shipped_chest_is_what_its_dimensions_give(asserted):
    """objects.ttl's chest (links with their shapes, joints, features) is what
    ontology/furniture.py writes from its few dimensions: one generator for the shipped and
    the added furniture, so what the simulation builds of either follows the same rules."""
    import yaml

    from ontology.furniture import chest_turtle
    from ontology.short_form import read_short_form

    kind, spec = read_short_form(yaml.safe_load(SHIPPED_CHEST_YAML))
    assert kind == "chest"
    spec["iri_prefix"] = "chest"
    spec["label"] = "chest of drawers"
    text = chest_turtle(**spec)
    prefixes = "@prefix rh: <https://robohow.invalid/ontology#> .\n@prefix owl: <http://www.w3.org/2002/07/owl#> .\n" \
               "@prefix rdfs: <http://www.w3.org/2000/01/rdf-schema#> .\n@prefix xsd: <http://www.w3.org/2001/XMLSchema#> .\n"
    new = rdflib.Graph().parse(data=prefixes + text, format="turtle")
    skip = {RDFS.comment, RDFS.label, RH.description}
    subjects = {s for s in new.subjects() if isinstance(s, rdflib.URIRef)}
    assert RH.chest_of_drawers in subjects and RH.chest_drawer_joint in subjects
    for s in subjects:
        mine = {(p, o) for p, o in new.predicate_objects(s) if p not in skip}
        shipped = {(p, o) for p, o in asserted.predicate_objects(s) if p not in skip}
        assert _floats_po(mine) == _floats_po(shipped), s


def _floats_po(pairs):
    """(predicate, object) pairs with numbers as floats (1.0 and 1 are the same length)."""
    out = set()
    for p, o in pairs:
        if isinstance(o, rdflib.Literal) and o.datatype in (rdflib.XSD.decimal, rdflib.XSD.integer, rdflib.XSD.double):
            o = round(float(o.toPython()), 12)
        out.add((p, o))
    return out


# ------------------------------------------------------------------------------ API, cache
@requires_java
def test_query_api(kb, tmp_path):
    rows = kb.sparql("SELECT ?j WHERE { ?j a rh:PrismaticJoint ; rh:parentLink/^rh:hasLink ?o }", o="printer")
    assert {kb.name(r[0]) for r in rows} == {"printer_lower_tray_joint", "printer_power_button_joint"}
    assert kb.sparql("ASK { rh:panda rh:hasCapability rh:ForceSensingAtTool }") == [(True,)]
    with pytest.raises(UnknownNameError, match="known: boxy"):
        kb.capabilities("r2d2")
    with pytest.raises(UnknownNameError):
        kb.actions("make_coffee")
    with pytest.raises(KnowledgeBaseError, match="SPARQL"):
        kb.sparql("SELECT WHERE {")
    out = kb.export_turtle(tmp_path / "kb.ttl")
    back = rdflib.Graph().parse(out, format="turtle")
    assert len(back) == len(kb.graph)
    assert (RH.pr2, RH.hasCapability, RH.Navigation) in back


def _ground(g: rdflib.Graph) -> set:
    return {t for t in g if not any(isinstance(x, BNode) for x in t)}


@requires_java
def test_cache_is_used_and_identical(kb, cache_dir, monkeypatch):
    assert not kb.from_cache and kb.cache_file is not None and kb.cache_file.parent == cache_dir

    def no_reasoning(asserted):
        raise AssertionError("HermiT ran although the cache holds this knowledge base")

    monkeypatch.setattr(kb_module, "_hermit", no_reasoning)  # how fast it loads: benchmarks/
    again = KnowledgeBase.load(cache_dir=cache_dir)
    assert again.from_cache
    assert len(again.graph) == len(kb.graph)
    assert _ground(again.graph) == _ground(kb.graph)


@requires_java
def test_cache_is_keyed_by_contents_and_invalidated_by_a_change(kb, cache_dir, tmp_path):
    copies = []
    for path in SHIPPED_FILES:
        copies.append(tmp_path / path.name)
        shutil.copy(path, copies[-1])
    same = KnowledgeBase.load(copies, cache_dir=cache_dir)
    assert same.from_cache and same.cache_file == kb.cache_file  # same contents, other paths

    # the change: VOCABULARY.md's worked example (a cabinet with a hinged door) added to objects.ttl
    vocabulary = (REPO / "ontology" / "VOCABULARY.md").read_text()
    example = vocabulary.split("<!-- example: small_cabinet -->")[1].split("```turtle")[1].split("```")[0]
    body = "\n".join(line for line in example.splitlines() if not line.startswith("@prefix"))
    objects = tmp_path / "objects.ttl"
    objects.write_text(objects.read_text() + body)
    changed = KnowledgeBase.load(copies, cache_dir=cache_dir)
    assert not changed.from_cache and changed.cache_file != kb.cache_file
    assert "small_cabinet" in changed.objects()
    g = changed.graph
    assert (RH.small_cabinet, RDF.type, RH.HingeOpenable) in g
    assert (RH.small_cabinet, RDF.type, RH.PullOpenable) not in g
    assert (RH.small_cabinet_door, RH.movedByJoint, RH.small_cabinet_door_joint) in g
    assert KnowledgeBase.load(copies, cache_dir=cache_dir).from_cache
