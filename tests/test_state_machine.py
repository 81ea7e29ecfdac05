"""Tests of planner.state_machine: events switch states, timeouts and faults end in failure."""
from __future__ import annotations

import copy
import json
from pathlib import Path

import pytest

from controller.language import program_from_data
from planner.state_machine import StateMachine, Transition

DRAWER = Path(__file__).resolve().parent / "data" / "drawer_program.json"
DRAWER_DATA = json.loads(DRAWER.read_text())


def drawer(mutate=None):
    data = copy.deepcopy(DRAWER_DATA)
    if mutate:
        mutate(data)
    return program_from_data(data)


def test_initial_state():
    sm = StateMachine(drawer())
    assert sm.state == "S.1" and sm.task == "approach"
    assert not sm.finished and not sm.succeeded
    assert sm.transitions == [] and sm.entered_at == 0.0
    assert sm.time_in_state(1.5) == 1.5


def test_transition_on_event():
    sm = StateMachine(drawer())
    tr = sm.handle(2.5, ["approached"])
    assert isinstance(tr, Transition)
    assert (tr.t, tr.source, tr.target, tr.event) == (2.5, "S.1", "S.2", "approached")
    assert sm.state == "S.2" and sm.task == "grasp"
    assert sm.entered_at == 2.5 and sm.time_in_state(3.0) == pytest.approx(0.5)
    assert sm.transitions == [tr]


def test_no_event_no_transition():
    sm = StateMachine(drawer())
    assert sm.handle(1.0, []) is None
    assert sm.state == "S.1" and sm.transitions == []


def test_events_the_state_does_not_handle_are_ignored():
    sm = StateMachine(drawer())
    # 'grasped' and 'opened' belong to other states; 'lost' is not an S.1 event either
    assert sm.handle(1.0, ["grasped", "opened", "lost", "whatever"]) is None
    assert sm.state == "S.1"


@pytest.mark.parametrize("events,target,event", [
    (["missed", "grasped"], "failure", "missed"),
    (["grasped", "missed"], "S.3", "grasped"),
    (["unrelated", "grasped", "missed"], "S.3", "grasped"),
])
def test_first_handled_event_wins(events, target, event):
    sm = StateMachine(drawer())
    sm.handle(1.0, ["approached"])
    tr = sm.handle(2.0, events)
    assert (tr.target, tr.event) == (target, event)
    assert sm.state == target


def test_one_transition_per_call():
    sm = StateMachine(drawer())
    tr = sm.handle(1.0, ["approached", "grasped", "opened"])
    assert tr.target == "S.2" and sm.state == "S.2"  # 'grasped' is not taken in the same call
    assert len(sm.transitions) == 1


def test_timeout_goes_to_first_failure_state_when_unhandled():
    sm = StateMachine(drawer())
    timeout = sm.program.states["S.1"].timeout
    assert sm.handle(timeout - 1e-6, []) is None
    tr = sm.handle(timeout, [])
    assert (tr.source, tr.target, tr.event) == ("S.1", "failure", "timeout")
    assert sm.finished and not sm.succeeded


def test_timeout_is_measured_from_state_entry():
    sm = StateMachine(drawer())
    sm.handle(10.0, ["approached"])  # S.2 has a 5 s timeout
    assert sm.handle(14.9, []) is None
    tr = sm.handle(15.0, [])
    assert tr.event == "timeout" and tr.source == "S.2"


def test_handled_event_beats_timeout_at_the_same_instant():
    sm = StateMachine(drawer())
    tr = sm.handle(100.0, ["approached"])
    assert tr.event == "approached" and tr.target == "S.2"


def test_declared_timeout_transition_is_taken():
    sm = StateMachine(drawer(lambda d: d["states"]["S.1"]["transitions"].update(timeout="S.3")))
    tr = sm.handle(25.0, [])
    assert (tr.target, tr.event) == ("S.3", "timeout")
    assert not sm.finished


def test_first_failure_state_is_used():
    def two_failures(d):
        d["failure"] = ["aborted", "failure"]
    sm = StateMachine(drawer(two_failures))
    tr = sm.handle(0.1, ["fault"])
    assert tr.target == "aborted" and sm.finished and not sm.succeeded


def test_fault_goes_to_failure_when_unhandled():
    sm = StateMachine(drawer())
    tr = sm.handle(0.5, ["fault"])
    assert (tr.source, tr.target, tr.event) == ("S.1", "failure", "fault")
    assert sm.finished and not sm.succeeded and sm.task is None


def test_fault_first_in_the_event_list_wins():
    """The controller puts 'fault' first; the state machine acts on it before other events."""
    sm = StateMachine(drawer())
    tr = sm.handle(0.5, ["fault", "approached"])
    assert tr.event == "fault" and sm.state == "failure"


def test_declared_fault_transition_is_taken():
    sm = StateMachine(drawer(lambda d: d["states"]["S.2"]["transitions"].update(fault="S.1")))
    sm.handle(1.0, ["approached"])
    tr = sm.handle(1.5, ["fault"])
    assert (tr.source, tr.target) == ("S.2", "S.1") and sm.task == "approach"


def test_success_path_and_flags():
    sm = StateMachine(drawer())
    sm.handle(3.0, ["approached"])
    sm.handle(4.0, ["grasped"])
    assert not sm.finished
    tr = sm.handle(9.0, ["opened"])
    assert tr.target == "success"
    assert sm.finished and sm.succeeded and sm.task is None
    # a finished machine ignores everything, timeouts included
    assert sm.handle(1e6, ["fault", "approached"]) is None
    assert sm.state == "success" and len(sm.transitions) == 3


def test_failure_state_via_monitor():
    sm = StateMachine(drawer())
    sm.handle(3.0, ["approached"])
    sm.handle(4.0, ["missed"])
    assert sm.finished and not sm.succeeded and sm.state == "failure"


def test_transitions_list_as_dicts():
    sm = StateMachine(drawer())
    sm.handle(1.0 / 3.0, ["approached"])
    sm.handle(2.0, ["grasped"])
    sm.handle(2.5, ["lost"])
    assert [tr.as_dict() for tr in sm.transitions] == [
        {"t": 0.333333, "from": "S.1", "to": "S.2", "event": "approached"},
        {"t": 2.0, "from": "S.2", "to": "S.3", "event": "grasped"},
        {"t": 2.5, "from": "S.3", "to": "failure", "event": "lost"},
    ]
    assert set(sm.transitions[0].as_dict()) == {"t", "from", "to", "event"}
    json.dumps([tr.as_dict() for tr in sm.transitions])  # serialisable for the run report


def test_events_list_is_not_modified():
    sm = StateMachine(drawer())
    events = ["nothing"]
    sm.handle(100.0, events)  # the timeout is added internally
    assert events == ["nothing"]


def _wait_for_near_and_aligned(d):
    """S.1 ends on grasp_ready (near AND aligned); S.2 also ends early on lost_or_late."""
    d["monitors"].update(
        near={"type": "expression", "expression": "grasp_to_handle", "comparison": "LESS", "upper": 0.002,
              "event": "near"},
        aligned={"type": "expression", "expression": "grasp_handle_misalignment", "comparison": "GREATER",
                 "lower": 3.13, "event": "aligned"},
        grasp_ready={"type": "all", "monitors": ["near", "aligned"], "event": "grasp_ready"},
        late={"type": "external", "variable": "state_time", "comparison": "GREATER", "lower": 4.0,
              "event": "late"},
        lost_or_late={"type": "any", "monitors": ["grasp_lost", "late"], "event": "give_up"})
    d["tasks"]["approach"]["monitors"] = ["grasp_ready"]
    d["states"]["S.1"]["transitions"] = {"grasp_ready": "S.2"}
    d["tasks"]["grasp"]["monitors"].append("lost_or_late")
    d["states"]["S.2"]["transitions"]["give_up"] = "failure"


def test_composite_monitor_events_switch_states():
    sm = StateMachine(drawer(_wait_for_near_and_aligned))
    # the members' events are not the state's: only the composite's moves it
    assert sm.handle(1.0, ["near", "aligned"]) is None and sm.state == "S.1"
    tr = sm.handle(2.0, ["grasp_ready"])
    assert (tr.source, tr.target, tr.event) == ("S.1", "S.2", "grasp_ready")
    assert sm.handle(3.0, ["lost", "late"]) is None and sm.state == "S.2"
    tr = sm.handle(3.5, ["give_up"])
    assert (tr.source, tr.target, tr.event) == ("S.2", "failure", "give_up")
    assert sm.finished and not sm.succeeded


def test_a_state_entered_more_often_than_its_max_entries_raises_repeats_after_its_monitors():
    """max_entries bounds a repeated round: the state raises ``repeats`` once entered more
    often, after its own monitors' events (a round that reached its goal still succeeds);
    unhandled, it ends in the first failure state."""
    def loop(data):
        data["states"]["S.3"]["transitions"]["opened"] = "S.1"  # a round: S.1 -> S.2 -> S.3 -> S.1
        data["states"]["S.1"]["max_entries"] = 2
    sm = StateMachine(drawer(loop))
    for t in (1.0, 2.0, 3.0):
        assert sm.handle(t, ["approached", "grasped", "opened"][int(t) - 1:int(t)]) is not None
    assert sm.state == "S.1" and sm.entries["S.1"] == 2  # the second entry: allowed
    for t in (4.0, 5.0, 6.0):
        sm.handle(t, ["approached", "grasped", "opened"][int(t) - 4:int(t) - 3])
    assert sm.state == "S.1" and sm.entries["S.1"] == 3
    assert sm.handle(6.5, ["approached"]).event == "approached"  # its own event first
    sm2 = StateMachine(drawer(loop))
    for t, ev in enumerate(["approached", "grasped", "opened"] * 2, 1):
        sm2.handle(float(t), [ev])
    tr = sm2.handle(7.0, [])
    assert (tr.source, tr.target, tr.event) == ("S.1", "failure", "repeats")
