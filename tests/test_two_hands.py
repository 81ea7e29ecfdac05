"""A second hand (robot/left_tool): TALOS' left gripper and arm in the platform model, driven
only by a program that names its frames; its pads' force published as robot/left_grip_force."""
from __future__ import annotations

import types

import pytest
from rdflib import Graph

from ontology.kb import RH, KnowledgeBase
from planner.runner import RunConfig, run_program
from sim.platform import PlatformModel, PlatformModelError

LEFT_ARM = {f"arm_left_{i}_joint" for i in range(1, 8)}
LEFT_MASTER = "gripper_left_inner_double_joint"


@pytest.fixture(scope="module")
def kb():
    return KnowledgeBase.load()


@pytest.fixture(scope="module")
def talos(kb):
    return PlatformModel.from_kb(kb, "talos")


def test_talos_has_a_left_hand_of_its_own_arm_and_gripper(talos):
    (left,) = talos.other_grippers
    assert left.hand == "left_" and left.joints == (LEFT_MASTER,) and left.hand_joint == "wrist_left_ft_joint"
    assert talos.gripper.hand == "" and [g.hand for g in talos.grippers] == ["", "left_"]
    # its arm from the torso out, not the torso the right arm shares
    assert set(talos.hand_joints["left_"]) == LEFT_ARM | {LEFT_MASTER}
    for alias in ("left_tool", "left_finger_left", "left_finger_right"):
        assert alias in talos.frames


def test_a_program_without_a_left_frame_leaves_the_left_hand_undriven(kb, talos):
    one = talos.for_frames({"robot/tool", "robot/finger_left", "robot/left_sole", "robot/right_sole", "world"})
    assert one.other_grippers == () and not (LEFT_ARM | {LEFT_MASTER}) & set(one.controlled_joints)
    assert set(one.controlled_joints) == set(talos.controlled_joints) - set(talos.hand_joints["left_"])
    assert all(master != LEFT_MASTER for master, _, _ in one.mimic.values())
    assert talos.for_frames({"robot/left_tool"}) is talos  # a two-handed program drives both
    for name in ("panda", "pr2", "tiago"):  # one-handed platforms are what they were
        model = PlatformModel.from_kb(kb, name)
        assert model.other_grippers == () and model.for_frames({"robot/tool"}) is model


def _edited(kb, remove=(), add=()):
    g = Graph()
    for t in kb.graph:
        g.add(t)
    for t in remove:
        g.remove(t)
    for t in add:
        g.add(t)
    return types.SimpleNamespace(graph=g)


@pytest.mark.parametrize("edit, message", [
    (lambda: ([(RH.talos_left_gripper, RH.toolFrame, RH.talos_left_tool_frame)], []),
     "two grippers serve the same tool frame"),
    (lambda: ([(RH.talos_left_gripper, RH.toolFrame, RH.talos_left_tool_frame)],
              [(RH.talos_left_gripper, RH.toolFrame, RH.talos_left_sole_frame)]),
     "is not one of the platform's frames aliasing a robot/<hand>tool"),
    (lambda: ([(RH.talos, RH.hasFrame, RH.talos_left_finger_right_frame)], []),
     "no robot/left_finger_right frame"),
])
def test_a_second_gripper_must_name_a_hand_the_platform_has(kb, edit, message):
    remove, add = edit()
    with pytest.raises(PlatformModelError, match=message.replace("(", r"\(").replace(")", r"\)")):
        PlatformModel.from_kb(_edited(kb, remove, add), "talos")


def test_a_program_that_names_the_left_tool_drives_the_left_arm_and_gripper():
    """TALOS raises its left hand 10 cm and closes its left gripper in the drawer's scene: the
    physics moves the arm the program drives; the right hand is not in the program."""
    program = {
        "robohow": 1, "name": "left_hand_up",
        "primitives": {
            "left_point": {"object_frame": "robot/left_tool", "entity": {"type": "point", "x": 0, "y": 0, "z": 0}},
            "left_finger_left": {"object_frame": "robot/left_finger_left", "entity": {"type": "point", "x": 0, "y": 0, "z": 0}},
            "left_finger_right": {"object_frame": "robot/left_finger_right", "entity": {"type": "point", "x": 0, "y": 0, "z": 0}},
            "floor": {"object_frame": "world", "entity": {"type": "plane", "origin": [0, 0, 0], "normal": [0, 0, 1]}},
        },
        "expressions": {
            "left_height": {"type": "point_plane_distance", "p1": "floor", "p2": "left_point"},
            "left_fingers": {"type": "point_point_distance", "p1": "left_finger_left", "p2": "left_finger_right"},
            "joints": {"type": "joint", "joint": "*"},
        },
        "constraints": {
            "joint_limits": {"expression": "joints", "behaviour": "position_limit", "lower": "limit", "upper": "limit"},
            "up": {"expression": "left_height", "behaviour": "positioning", "target": 0.85,
                   "trajectory": {"type": "trapezoidal", "max_velocity": 0.1, "max_acceleration": 0.2}},
            "close": {"expression": "left_fingers", "behaviour": "positioning", "target": 0.02},
        },
        "monitors": {
            "raised": {"type": "all", "monitors": ["high", "closed"], "event": "raised"},
            "high": {"type": "expression", "expression": "left_height", "variable": "POS", "comparison": "GREATER",
                     "lower": 0.84, "event": "high"},
            "closed": {"type": "expression", "expression": "left_fingers", "variable": "POS", "comparison": "LESS",
                       "upper": 0.025, "event": "closed"},
        },
        "tasks": {"raise": {"safety": ["joint_limits"], "primary": ["up", "close"], "monitors": ["raised"]}},
        "states": {"S.1": {"task": "raise", "timeout": 8.0, "transitions": {"raised": "success"}}},
        "initial": "S.1", "success": ["success"], "failure": ["failure"],
    }
    from controller.language import program_from_data

    res = run_program(program_from_data(program), RunConfig(robot="talos"), progress=lambda m: None)
    assert res.success, (res.final_state, res.transitions)
    assert res.q_final[LEFT_MASTER] < -0.3  # closed from 0 (open) towards -0.614
    assert abs(res.q_final["arm_right_4_joint"] - (-0.525366)) < 0.05  # the right arm kept its start
    assert res.scene_values["robot/left_grip_force"] == 0.0  # nothing between its pads
    assert res.scene_values["robot/grip_force"] == 0.0
