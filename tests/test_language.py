"""Tests of controller.language: the shipped program, round trips, the JSON Schema, error paths.

Every validation error must name the offending field by its dotted path in the program file
(``states.S.1.timeout``), on one line, so that a user can find it.
"""
from __future__ import annotations

import copy
import json
from pathlib import Path

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from controller.language import Program, ProgramError, json_schema, load_program, program_from_data

jsonschema = pytest.importorskip("jsonschema")

DRAWER = Path(__file__).resolve().parent / "data" / "drawer_program.json"
DRAWER_DATA = json.loads(DRAWER.read_text())


def drawer() -> dict:
    """A fresh deep copy of the shipped drawer program's data."""
    return copy.deepcopy(DRAWER_DATA)


def errors_of(data) -> list[tuple[str, str]]:
    """The (path, message) list of a program that must not validate."""
    with pytest.raises(ProgramError) as info:
        program_from_data(data)
    errs = info.value.errors
    assert errs, "a ProgramError without errors"
    for path, msg in errs:
        assert isinstance(path, str) and isinstance(msg, str) and msg
        assert "\n" not in path and "\n" not in msg, "every error must fit on one line"
    # the exception text is one 'path: message' line per error
    lines = str(info.value).split("\n")
    assert len(lines) == len(errs)
    for line, (path, msg) in zip(lines, errs):
        assert line == (f"{path}: {msg}" if path else msg)
    return errs


def paths_of(data) -> list[str]:
    return [p for p, _ in errors_of(data)]


# ------------------------------------------------------------------------------------------
# the shipped program
# ------------------------------------------------------------------------------------------
def test_drawer_program_validates():
    program = load_program(DRAWER)
    assert isinstance(program, Program)
    assert program.name == "open_drawer"
    assert program.initial == "S.1"
    assert set(program.states) == {"S.1", "S.2", "S.3"}
    assert program.success == ["success"] and program.failure == ["failure"]
    # every state's task exists and every constraint / monitor a task names exists
    for state in program.states.values():
        task = program.tasks[state.task]
        for name in task.safety + task.primary + task.auxiliary:
            assert name in program.constraints
        for name in task.monitors:
            assert name in program.monitors
    # the paper's approach monitor: point-point distance between grasp point and handle
    at_handle = program.monitors["at_handle"]
    assert at_handle.expression == "grasp_to_handle" and at_handle.event == "approached"
    assert program.expressions["grasp_to_handle"].type == "point_point_distance"


def test_program_data_is_not_mutated_by_validation():
    data = drawer()
    program_from_data(data)
    assert data == DRAWER_DATA


def test_round_trip_json():
    program = load_program(DRAWER)
    text = json.dumps(program.model_dump(mode="json"))
    again = program_from_data(json.loads(text))
    assert again == program
    assert again.model_dump(mode="json") == program.model_dump(mode="json")


@pytest.mark.parametrize("suffix", [".yaml", ".yml"])
def test_round_trip_yaml(tmp_path, suffix):
    program = load_program(DRAWER)
    path = tmp_path / f"drawer{suffix}"
    path.write_text(yaml.safe_dump(DRAWER_DATA, sort_keys=False))
    assert yaml.safe_load(path.read_text()) == DRAWER_DATA  # it really is YAML, not JSON
    assert load_program(path) == program
    # and the dumped model read back from YAML too
    path2 = tmp_path / f"dumped{suffix}"
    path2.write_text(yaml.safe_dump(program.model_dump(mode="json")))
    assert load_program(path2) == program


def test_yaml_file_with_json_suffix_is_read_as_json(tmp_path):
    path = tmp_path / "drawer.json"
    path.write_text(yaml.safe_dump(DRAWER_DATA))  # block YAML is not JSON
    errs = errors_of_file(path)
    assert errs[0][0] == "" and "not valid JSON" in errs[0][1]


# ------------------------------------------------------------------------------------------
# the published JSON Schema
# ------------------------------------------------------------------------------------------
def _vectors_as_objects(data):
    """The drawer program with every [x, y, z] written as {x, y, z}."""
    if isinstance(data, dict):
        return {k: ({"x": v[0], "y": v[1], "z": v[2]} if k in ("origin", "direction", "normal")
                    and isinstance(v, list) else _vectors_as_objects(v)) for k, v in data.items()}
    if isinstance(data, list):
        return [_vectors_as_objects(v) for v in data]
    return data


def test_json_schema_is_a_valid_draft_2020_12_schema():
    schema = json_schema()
    jsonschema.Draft202012Validator.check_schema(schema)
    assert schema["$schema"] == "https://json-schema.org/draft/2020-12/schema"
    json.dumps(schema)  # serialisable


def test_drawer_program_validates_against_json_schema():
    validator = jsonschema.Draft202012Validator(json_schema())
    errors = [e.message for e in validator.iter_errors(drawer())]
    assert errors == []


def test_drawer_program_with_object_vectors_validates_against_json_schema():
    data = _vectors_as_objects(drawer())
    program_from_data(data)  # the language accepts it
    validator = jsonschema.Draft202012Validator(json_schema())
    assert [e.message for e in validator.iter_errors(data)] == []


@pytest.mark.parametrize("mutate", [
    lambda d: d.pop("states"),
    lambda d: d.update(extra_field=1),
    lambda d: d["states"]["S.1"].pop("timeout"),
    lambda d: d["constraints"]["approach_x"].update(behaviour="hover"),
    lambda d: d["monitors"]["at_handle"].update(variable="ACC"),
    lambda d: d["primitives"]["grasp_point"]["entity"].update(type="circle"),
], ids=["missing_states", "extra_top_level", "state_without_timeout", "unknown_behaviour",
        "unknown_monitor_variable", "unknown_entity"])
def test_json_schema_rejects_invalid_programs(mutate):
    data = _vectors_as_objects(drawer())
    mutate(data)
    validator = jsonschema.Draft202012Validator(json_schema())
    assert list(validator.iter_errors(data)), "the schema accepted an invalid program"
    errors_of(data)  # and so does the language


# ------------------------------------------------------------------------------------------
# one test per class of error: the path names the offending field
# ------------------------------------------------------------------------------------------
def test_versor_not_unit():
    data = drawer()
    data["primitives"]["grasp_normal"]["entity"].update(x=2.0)
    errs = errors_of(data)
    assert len(errs) == 1
    path, msg = errs[0]
    assert path == "primitives.grasp_normal.entity"
    assert "unit norm" in msg and "2" in msg


def test_line_direction_not_unit():
    data = drawer()
    data["primitives"]["grasp_axis"]["entity"]["direction"] = [0, 0, 2]
    (path, msg), = errors_of(data)
    assert path == "primitives.grasp_axis.entity.direction" and "unit norm" in msg


def test_plane_normal_not_unit():
    data = drawer()
    data["primitives"]["wall"] = {"object_frame": "world", "entity": {"type": "plane", "normal": [0, 0, 0.5]}}
    (path, msg), = errors_of(data)
    assert path == "primitives.wall.entity.normal" and "0.5" in msg


def test_versor_within_tolerance_is_accepted():
    data = drawer()
    data["primitives"]["grasp_normal"]["entity"].update(x=1.0 + 5e-7)
    program_from_data(data)
    data["primitives"]["grasp_normal"]["entity"].update(x=1.0 + 5e-6)
    assert paths_of(data) == ["primitives.grasp_normal.entity"]


@pytest.mark.parametrize("where", ["versor", "line_direction"])
def test_huge_versor_coordinate_is_a_program_error(where):
    data = drawer()
    if where == "versor":
        data["primitives"]["grasp_normal"]["entity"]["x"] = 1e200
        expected = "primitives.grasp_normal.entity"
    else:
        data["primitives"]["grasp_axis"]["entity"]["direction"] = [1e200, 0, 1]
        expected = "primitives.grasp_axis.entity.direction"
    assert paths_of(data) == [expected]


def test_non_finite_coordinates():
    data = drawer()
    data["primitives"]["grasp_point"]["entity"]["x"] = float("inf")
    (path, msg), = errors_of(data)
    assert path.startswith("primitives.grasp_point.entity") and "finite" in msg


def test_unknown_expression_type():
    data = drawer()
    data["expressions"]["grasp_to_handle"]["type"] = "point_point_angle"
    (path, msg), = errors_of(data)
    assert path in ("expressions.grasp_to_handle", "expressions.grasp_to_handle.type")
    assert "point_point_angle" in msg and "point_point_distance" in msg  # names the bad and a good tag


def test_illegal_primitive_combination():
    data = drawer()
    data["expressions"]["grasp_axis_to_handle"]["p1"] = "grasp_point"  # a point where a line is due
    (path, msg), = errors_of(data)
    assert path == "expressions.grasp_axis_to_handle"
    assert "line_point_distance" in msg and "point" in msg and "line" in msg


def test_illegal_inline_primitive_combination():
    data = drawer()
    data["expressions"]["grasp_to_handle"]["p2"] = {
        "object_frame": "world", "entity": {"type": "versor", "x": 1, "y": 0, "z": 0}}
    (path, msg), = errors_of(data)
    assert path == "expressions.grasp_to_handle" and "versor" in msg


@pytest.mark.parametrize("mutate,expected", [
    (lambda d: d["expressions"]["grasp_axis_to_handle"].update(p2="nope"),
     "expressions.grasp_axis_to_handle.p2"),
    (lambda d: d["constraints"]["approach_x"].update(expression="nope"),
     "constraints.approach_x.expression"),
    (lambda d: d["monitors"]["at_handle"].update(expression="nope"),
     "monitors.at_handle.expression"),
    (lambda d: d["tasks"]["approach"]["primary"].append("nope"),
     "tasks.approach.primary.{last}"),
    (lambda d: d["tasks"]["approach"]["safety"].insert(0, "nope"),
     "tasks.approach.safety.0"),
    (lambda d: d["tasks"]["approach"]["monitors"].append("nope"),
     "tasks.approach.monitors.1"),
    (lambda d: d["states"]["S.2"].update(task="nope"),
     "states.S.2.task"),
    (lambda d: d["states"]["S.1"]["transitions"].update(approached="S.9"),
     "states.S.1.transitions.approached"),
    (lambda d: d.update(initial="S.9"),
     "initial"),
], ids=["primitive", "expression", "monitor_expression", "constraint", "safety_constraint",
        "monitor", "task", "state", "initial_state"])
def test_unknown_reference(mutate, expected):
    data = drawer()
    mutate(data)
    expected = expected.format(last=len(data["tasks"]["approach"]["primary"]) - 1)
    (path, msg), = errors_of(data)
    assert path == expected
    assert "nope" in msg or "S.9" in msg


def test_all_reference_errors_reported_together():
    data = drawer()
    data["constraints"]["approach_x"]["expression"] = "nope1"
    data["states"]["S.2"]["task"] = "nope2"
    paths = paths_of(data)
    assert "constraints.approach_x.expression" in paths and "states.S.2.task" in paths


# --- monitors: the paper's comparison_type_check --------------------------------------------
BAD_COMPARISONS = {
    "LESS_without_upper": {"comparison": "LESS"},
    "LESS_with_lower": {"comparison": "LESS", "upper": 1.0, "lower": 0.0},
    "GREATER_without_lower": {"comparison": "GREATER", "upper": 1.0},
    "IN_INTERVAL_lower_eq_upper": {"comparison": "IN_INTERVAL", "lower": 0.1, "upper": 0.1},
    "IN_INTERVAL_lower_gt_upper": {"comparison": "IN_INTERVAL", "lower": 0.2, "upper": 0.1},
    "OUT_INTERVAL_missing_upper": {"comparison": "OUT_INTERVAL", "lower": 0.2},
    "EQUAL_with_lower": {"comparison": "EQUAL", "value": 0.0, "lower": -1.0},
    "EQUAL_without_value": {"comparison": "EQUAL", "tolerance": 0.1},
    "LESS_with_tolerance": {"comparison": "LESS", "upper": 1.0, "tolerance": 0.1},
}


def _with_monitor(kind: str, spec: dict) -> dict:
    data = drawer()
    if kind == "expression":
        monitor = {"type": "expression", "expression": "grasp_to_handle", "event": "approached",
                   "variable": "POS", **spec}
    else:
        monitor = {"type": "external", "variable": "state_time", "event": "approached", **spec}
    data["monitors"]["at_handle"] = monitor
    return data


@pytest.mark.parametrize("case", list(BAD_COMPARISONS))
def test_external_monitor_inconsistent_bounds(case):
    (path, msg), = errors_of(_with_monitor("external", BAD_COMPARISONS[case]))
    assert path == "monitors.at_handle"
    assert "comparison" in msg or "below" in msg


@pytest.mark.parametrize("case", list(BAD_COMPARISONS))
def test_expression_monitor_inconsistent_bounds(case):
    (path, msg), = errors_of(_with_monitor("expression", BAD_COMPARISONS[case]))
    assert path == "monitors.at_handle"


def test_expression_monitor_inconsistent_bounds_is_rejected():
    """Whatever the path, the comparison check itself works on expression monitors."""
    for case, spec in BAD_COMPARISONS.items():
        (path, msg), = errors_of(_with_monitor("expression", spec))
        assert path.startswith("monitors.at_handle"), case


@pytest.mark.parametrize("spec", [
    {"comparison": "LESS", "upper": 1.0},
    {"comparison": "GREATER", "lower": 1.0},
    {"comparison": "IN_INTERVAL", "lower": 0.0, "upper": 1.0},
    {"comparison": "OUT_INTERVAL", "lower": 0.0, "upper": 1.0},
    {"comparison": "EQUAL", "value": 0.5},
    {"comparison": "EQUAL", "value": 0.5, "tolerance": 0.01},
])
@pytest.mark.parametrize("kind", ["expression", "external"])
def test_consistent_monitor_bounds_are_accepted(kind, spec):
    program_from_data(_with_monitor(kind, spec))


def test_expression_monitor_extra_field_path():
    data = drawer()
    data["monitors"]["at_handle"]["foo"] = 1
    assert paths_of(data) == ["monitors.at_handle.foo"]


def test_joint_expression_extra_field_path():
    data = drawer()
    data["expressions"]["joints"]["p1"] = "grasp_point"
    assert paths_of(data) == ["expressions.joints.p1"]


def test_external_monitor_extra_field_path():
    data = _with_monitor("external", {"comparison": "LESS", "upper": 1.0})
    data["monitors"]["at_handle"]["foo"] = 1
    assert paths_of(data) == ["monitors.at_handle.foo"]


# --- composite monitors: all / any of other monitors ----------------------------------------
NEAR = {"type": "expression", "expression": "grasp_to_handle", "comparison": "LESS", "upper": 0.002,
        "event": "near"}
ALIGNED = {"type": "expression", "expression": "grasp_handle_misalignment", "comparison": "GREATER",
           "lower": 3.13, "event": "aligned"}
LATE = {"type": "external", "variable": "state_time", "comparison": "GREATER", "lower": 10.0, "event": "late"}


def with_grasp_ready(**monitors) -> dict:
    """The drawer program whose approach waits for ``grasp_ready``: near AND aligned."""
    data = drawer()
    data["monitors"].update(near=NEAR, aligned=ALIGNED, late=LATE,
                            grasp_ready={"type": "all", "monitors": ["near", "aligned"], "event": "grasp_ready"})
    data["monitors"].update(monitors)
    data["tasks"]["approach"]["monitors"] = ["grasp_ready"]
    data["states"]["S.1"]["transitions"] = {"grasp_ready": "S.2"}
    return data


def test_composite_monitors_validate_and_nest():
    data = with_grasp_ready(ready_or_late={"type": "any", "monitors": ["grasp_ready", "late"], "event": "go"})
    data["tasks"]["approach"]["monitors"] = ["ready_or_late", "near"]
    data["states"]["S.1"]["transitions"] = {"go": "S.2", "near": "S.2"}
    program = program_from_data(data)
    ready = program.monitors["grasp_ready"]
    assert ready.type == "all" and ready.monitors == ["near", "aligned"] and ready.event == "grasp_ready"
    assert program.monitors["ready_or_late"].type == "any"
    # what the task's monitors read, composites unfolded: each leaf once, in order
    assert program.monitor_leaves(["ready_or_late", "near"]) == ["near", "aligned", "late"]
    assert program_from_data(json.loads(json.dumps(program.model_dump(mode="json")))) == program


def test_transition_on_a_composite_members_event_needs_the_member_in_the_task():
    """A composite raises its own event only: 'near' is not raised by a task listing grasp_ready."""
    data = with_grasp_ready()
    data["states"]["S.1"]["transitions"]["near"] = "S.2"
    (path, msg), = errors_of(data)
    assert path == "states.S.1.transitions.near"
    assert "'near'" in msg and "grasp_ready" in msg
    data["tasks"]["approach"]["monitors"].append("near")
    program_from_data(data)


@pytest.mark.parametrize("members,expected", [
    (["near", "alligned"], ("monitors.grasp_ready.monitors.1", "unknown monitor 'alligned'")),
    ([], ("monitors.grasp_ready.monitors", "list should have at least 1 item after validation, not 0")),
    (["near", "grasp_ready"], ("monitors.grasp_ready.monitors.1", "monitor 'grasp_ready' cannot list itself")),
    (["near", "aligned", "near"], ("monitors.grasp_ready.monitors.2", "monitor 'near' is already listed")),
    ("near", ("monitors.grasp_ready.monitors", "input should be a valid list")),
], ids=["unknown", "empty", "itself", "twice", "not_a_list"])
def test_bad_composite_member_list(members, expected):
    data = with_grasp_ready()
    data["monitors"]["grasp_ready"]["monitors"] = members
    assert errors_of(data) == [expected]


@pytest.mark.parametrize("extra", [{"comparison": "LESS"}, {"upper": 1.0}, {"variable": "POS"},
                                   {"expression": "grasp_to_handle"}],
                         ids=["comparison", "bound", "variable", "expression"])
def test_composite_monitor_takes_no_comparison(extra):
    data = with_grasp_ready()
    data["monitors"]["grasp_ready"].update(extra)
    (field,) = extra
    assert errors_of(data) == [(f"monitors.grasp_ready.{field}", "extra inputs are not permitted")]


def test_composite_monitor_without_members_or_event():
    data = with_grasp_ready()
    del data["monitors"]["grasp_ready"]["monitors"]
    del data["monitors"]["grasp_ready"]["event"]
    assert sorted(errors_of(data)) == [("monitors.grasp_ready.event", "field required"),
                                       ("monitors.grasp_ready.monitors", "field required")]


def test_composite_monitor_cycle_is_reported_with_its_path():
    data = with_grasp_ready(
        a={"type": "all", "monitors": ["near", "b"], "event": "e"},
        b={"type": "any", "monitors": ["late", "c"], "event": "e"},
        c={"type": "all", "monitors": ["a"], "event": "e"})
    assert errors_of(data) == [("monitors.a.monitors.1", "monitors listing each other in a cycle: a -> b -> c -> a")]


def test_intertwined_composite_monitor_cycles_are_reported_one_at_a_time():
    """c lists a and b, a lists b, b lists c: cycles c a b and c b.  The validator reports a
    cycle of the group (not every cycle: there can be exponentially many); with that one
    broken, the next."""
    data = with_grasp_ready(
        c={"type": "any", "monitors": ["a", "b"], "event": "e"},
        a={"type": "all", "monitors": ["b"], "event": "e"},
        b={"type": "all", "monitors": ["c"], "event": "e"})
    assert errors_of(data) == [("monitors.c.monitors.0", "monitors listing each other in a cycle: c -> a -> b -> c")]
    data["monitors"]["a"]["monitors"] = ["near"]
    assert errors_of(data) == [("monitors.c.monitors.1", "monitors listing each other in a cycle: c -> b -> c")]
    data["monitors"]["b"]["monitors"] = ["a"]
    program_from_data(data)


def test_shared_composite_members_are_no_cycle():
    """A diamond (two composites sharing a member, a third over both) is not a cycle."""
    data = with_grasp_ready(
        near_and_late={"type": "all", "monitors": ["near", "late"], "event": "e1"},
        both={"type": "any", "monitors": ["grasp_ready", "near_and_late", "near"], "event": "e2"})
    program = program_from_data(data)
    assert program.monitor_leaves(["both"]) == ["near", "aligned", "late"]


def test_json_schema_accepts_composite_monitors_and_rejects_bad_ones():
    validator = jsonschema.Draft202012Validator(json_schema())
    data = _vectors_as_objects(with_grasp_ready(either={"type": "any", "monitors": ["grasp_ready", "late"],
                                                        "event": "either"}))
    program_from_data(data)
    assert [e.message for e in validator.iter_errors(data)] == []
    for bad in ({"type": "all", "monitors": [], "event": "e"},
                {"type": "all", "monitors": ["near"], "event": "e", "comparison": "LESS", "upper": 1.0},
                {"type": "any", "monitors": ["near"]},
                {"type": "both", "monitors": ["near"], "event": "e"}):
        data["monitors"]["grasp_ready"] = bad
        assert list(validator.iter_errors(data)), bad
        errors_of(data)  # and so does the language
    # the published descriptions say what a composite is, and that it has no comparison
    defs = json_schema()["$defs"]
    for name, word in (("AllMonitor", "every"), ("AnyMonitor", "at least one")):
        assert word in defs[name]["description"] and "No comparison" in defs[name]["description"]
        assert set(defs[name]["properties"]) == {"type", "monitors", "event"}
        assert defs[name]["additionalProperties"] is False


# --- states, tasks, the program --------------------------------------------------------------
def test_state_without_timeout():
    data = drawer()
    del data["states"]["S.2"]["timeout"]
    (path, msg), = errors_of(data)
    assert path == "states.S.2.timeout" and "required" in msg


@pytest.mark.parametrize("timeout", [0, -1.0])
def test_state_with_non_positive_timeout(timeout):
    data = drawer()
    data["states"]["S.1"]["timeout"] = timeout
    assert paths_of(data) == ["states.S.1.timeout"]


def test_transition_on_event_no_monitor_raises():
    data = drawer()
    data["states"]["S.1"]["transitions"]["grasped"] = "S.3"  # 'grasped' is raised in S.2, not S.1
    (path, msg), = errors_of(data)
    assert path == "states.S.1.transitions.grasped"
    assert "grasped" in msg and "approach" in msg


def test_builtin_events_need_no_monitor():
    data = drawer()
    data["states"]["S.1"]["transitions"].update(timeout="failure", fault="failure")
    program_from_data(data)


def test_task_with_empty_primary():
    data = drawer()
    data["tasks"]["grasp"]["primary"] = []
    (path, msg), = errors_of(data)
    assert path == "tasks.grasp.primary"


def test_task_without_primary():
    data = drawer()
    del data["tasks"]["grasp"]["primary"]
    assert paths_of(data) == ["tasks.grasp.primary"]


@pytest.mark.parametrize("where,expected", [
    (lambda d: d, "gain"),
    (lambda d: d["constraints"]["approach_x"], "constraints.approach_x.gain"),
    (lambda d: d["constraints"]["approach_x"]["trajectory"], "constraints.approach_x.trajectory.gain"),
    (lambda d: d["states"]["S.1"], "states.S.1.gain"),
    (lambda d: d["tasks"]["open"], "tasks.open.gain"),
    (lambda d: d["primitives"]["grasp_point"], "primitives.grasp_point.gain"),
    (lambda d: d["primitives"]["grasp_axis"]["entity"], "primitives.grasp_axis.entity.gain"),
    (lambda d: d["expressions"]["grasp_to_handle"], "expressions.grasp_to_handle.gain"),
], ids=["top", "constraint", "trajectory", "state", "task", "primitive", "entity", "expression"])
def test_extra_unknown_field(where, expected):
    data = drawer()
    where(data)["gain"] = 3
    (path, msg), = errors_of(data)
    assert path == expected and "extra" in msg


def test_centre_target_on_geometric_expression():
    data = drawer()
    data["constraints"]["approach_x"]["target"] = "centre"
    (path, msg), = errors_of(data)
    assert path == "constraints.approach_x.target" and "joint" in msg


def test_centre_target_on_joint_expression_is_accepted():
    data = drawer()
    data["constraints"]["joint_centring"]["target"] = "centre"
    program_from_data(data)


def test_limit_bound_on_geometric_expression():
    data = drawer()
    data["constraints"]["opening_limit"] = {"expression": "opening", "behaviour": "position_limit",
                                            "lower": "limit"}
    assert paths_of(data) == ["constraints.opening_limit.lower"]


def test_position_limit_lower_above_upper():
    data = drawer()
    data["constraints"]["opening_limit"] = {"expression": "opening", "behaviour": "position_limit",
                                            "lower": 0.3, "upper": 0.1}
    assert paths_of(data) == ["constraints.opening_limit"]


def test_terminal_state_also_running_state():
    data = drawer()
    data["success"].append("S.3")
    (path, msg), = errors_of(data)
    assert path == "success.1" and "S.3" in msg
    data = drawer()
    data["failure"] = ["S.2"]
    paths = paths_of(data)
    assert "failure.0" in paths


def test_state_both_success_and_failure():
    data = drawer()
    data["failure"].append("success")
    assert "success" in paths_of(data)


def test_bad_object_frame_name():
    data = drawer()
    data["primitives"]["grasp_point"]["object_frame"] = "tool"
    assert paths_of(data) == ["primitives.grasp_point.object_frame"]


def test_wrong_language_version():
    data = drawer()
    data["robohow"] = 2
    assert paths_of(data) == ["robohow"]


@pytest.mark.parametrize("value", [[], "program", 3, None, 1.5, True])
def test_non_object_top_level(value):
    (path, msg), = errors_of(value)
    assert path == "" and "object" in msg


def errors_of_file(path) -> list[tuple[str, str]]:
    with pytest.raises(ProgramError) as info:
        load_program(path)
    assert "\n" not in str(info.value)
    return info.value.errors


def test_invalid_json_text(tmp_path):
    path = tmp_path / "broken.json"
    path.write_text('{"robohow": 1, "name": ')
    (path_, msg), = errors_of_file(path)
    assert path_ == "" and "not valid JSON" in msg and "broken.json" in msg


def test_invalid_yaml_text(tmp_path):
    path = tmp_path / "broken.yaml"
    path.write_text("robohow: 1\nname: [unclosed\n")
    with pytest.raises(ProgramError) as info:
        load_program(path)
    (path_, msg), = info.value.errors
    assert path_ == "" and "not valid YAML" in msg and "broken.yaml" in msg


def test_invalid_yaml_text_is_one_line(tmp_path):
    path = tmp_path / "broken.yaml"
    path.write_text("robohow: 1\nname: [unclosed\n")
    errors_of_file(path)


def test_json_top_level_not_an_object(tmp_path):
    path = tmp_path / "list.json"
    path.write_text("[1, 2, 3]")
    (path_, msg), = errors_of_file(path)
    assert path_ == "" and "list" in msg


def test_missing_file(tmp_path):
    path = tmp_path / "nowhere" / "program.json"
    (path_, msg), = errors_of_file(path)
    assert path_ == "" and "cannot read" in msg and "program.json" in msg


def test_directory_instead_of_file(tmp_path):
    (path_, msg), = errors_of_file(tmp_path)
    assert path_ == "" and "cannot read" in msg


# ------------------------------------------------------------------------------------------
# fuzz: random mutations of the drawer program never crash the validator
# ------------------------------------------------------------------------------------------
JSON_SCALARS = {
    "null": st.none(),
    "bool": st.booleans(),
    "int": st.integers(min_value=-10**6, max_value=10**6),
    # |x| ≤ 1e100 keeps mutated programs valid often enough for both outcomes; huge
    # coordinates have their own test (test_huge_versor_coordinate_is_a_program_error)
    "float": st.floats(min_value=-1e100, max_value=1e100, allow_nan=False),
    "str": st.text(max_size=8),
}
KEY_NAMES = st.text(alphabet="abcdefghijklmnopqrstuvwxyz_", min_size=1, max_size=8)


def _json_type(value) -> str:
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "bool"
    if isinstance(value, int):
        return "int"
    if isinstance(value, float):
        return "float"
    if isinstance(value, str):
        return "str"
    return "list" if isinstance(value, list) else "dict"


def _json_value(kind: str):
    if kind in JSON_SCALARS:
        return JSON_SCALARS[kind]
    leaf = st.one_of(*JSON_SCALARS.values())
    if kind == "list":
        return st.lists(leaf, max_size=3)
    return st.dictionaries(KEY_NAMES, leaf, max_size=3)


def _containers(data, path=()):
    """Every (path, container) of a JSON document, the root included."""
    out = [(path, data)]
    items = data.items() if isinstance(data, dict) else enumerate(data)
    for k, v in items:
        if isinstance(v, (dict, list)):
            out.extend(_containers(v, path + (k,)))
    return out


@st.composite
def mutated_programs(draw):
    data = drawer()
    for _ in range(draw(st.integers(min_value=1, max_value=3))):
        containers = [(p, c) for p, c in _containers(data) if c]
        if not containers:
            break
        _path, node = draw(st.sampled_from(containers))
        key = draw(st.sampled_from(sorted(node) if isinstance(node, dict) else list(range(len(node)))))
        op = draw(st.sampled_from(["delete", "replace", "rename"] if isinstance(node, dict)
                                  else ["delete", "replace"]))
        if op == "delete":
            del node[key]
        elif op == "replace":
            other = [k for k in ("null", "bool", "int", "float", "str", "list", "dict")
                     if k != _json_type(node[key])]
            node[key] = draw(_json_value(draw(st.sampled_from(other))))
        else:
            new = draw(KEY_NAMES.filter(lambda k: k not in node))
            node[new] = node.pop(key)
    return data


TOP_LEVEL_FIELDS = set(Program.model_fields)


@settings(max_examples=200, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(mutated_programs())
def test_fuzz_mutations_give_program_or_program_error(data):
    snapshot = copy.deepcopy(data)
    try:
        result = program_from_data(data)
    except ProgramError as exc:
        assert exc.errors
        allowed = TOP_LEVEL_FIELDS | set(data)
        for path, msg in exc.errors:
            assert isinstance(path, str) and isinstance(msg, str) and msg
            assert "\n" not in path and "\n" not in msg
            if path:
                parts = path.split(".")
                assert all(parts), f"empty component in {path!r}"
                assert parts[0] in allowed, f"{path!r} does not start with a top-level key"
    else:
        assert isinstance(result, Program)
    assert data == snapshot  # validation never edits its input


def test_fuzz_strategy_produces_both_outcomes():
    """The mutation strategy must reach both outcomes, or the fuzz test proves little."""
    outcomes = set()

    @settings(max_examples=300, deadline=None, derandomize=True)
    @given(mutated_programs())
    def probe(data):
        try:
            program_from_data(data)
            outcomes.add("program")
        except ProgramError:
            outcomes.add("error")

    probe()
    assert outcomes == {"program", "error"}


def test_a_task_holds_only_objects_the_program_has_frames_on():
    data = json.loads((Path(__file__).resolve().parent / "data" / "drawer_program.json").read_text())
    ok = copy.deepcopy(data)
    first = next(iter(ok["tasks"]))
    ok["tasks"][first]["holds"] = ["chest"]
    assert program_from_data(ok).tasks[first].holds == ["chest"]
    bad = copy.deepcopy(data)
    bad["tasks"][first]["holds"] = ["chset"]
    with pytest.raises(ProgramError, match=r"holds.0.*'chset' is no object"):
        program_from_data(bad)
