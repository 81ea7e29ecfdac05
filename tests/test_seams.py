"""The seams of issue #7, each shown by a client: a frame source that biases an object's
pose moves where the robot goes; a humanoid balances on its feet and a push makes it fall
(a failure, not a hang); the platform's safety constraints ride on every program.

Runs go through :func:`planner.runner.simulate` with short programs; the long end-to-end
scenarios are in ``tests/test_scenarios.py``.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pybullet as p
import pytest

from controller.language import program_from_data
from ontology.kb import KnowledgeBase
from planner.runner import RunConfig, simulate
from planner.sensing import OffsetSource
from sim.platform import PlatformModel
from sim.scene import kind_for

DRAWER = Path(__file__).resolve().parent / "data" / "drawer_program.json"
QUIET = lambda m: None  # noqa: E731


@pytest.fixture(scope="module")
def kb():
    return KnowledgeBase.load()


def _approach_only(timeout: float = 20.0) -> dict:
    """The drawer program's S.1 (go to the handle), ending in success when it is there."""
    d = json.loads(DRAWER.read_text())
    d["states"] = {"S.1": {"task": "approach", "timeout": timeout, "transitions": {"approached": "success"}}}
    return d


class Probe:
    """A source that publishes nothing and records the true tool and handle positions."""

    name = "probe"

    def __init__(self, scene):
        self.scene = scene
        self.tool: list = []
        self.handle: list = []

    def update(self, t):
        self.tool.append(self.scene.robot.frame_pose("tool")[0].copy())
        self.handle.append(self.scene.link_state("chest/handle")[0].copy())

    def values(self):
        return {}

    def object_poses(self):
        return {}


def _run_with_sources(kb, program_data, robot, sources, seed=0):
    platform = PlatformModel.from_kb(kb, robot)
    kind = kind_for(kb, "chest_of_drawers")
    model = kind.model_from_kb(kb, "chest_of_drawers")
    cfg = RunConfig(robot=robot, object="chest_of_drawers", seed=seed)
    return simulate(program_from_data(program_data), platform, [model], cfg, kinds=[kind],
                    sources=sources, progress=QUIET)


def test_a_biased_frame_source_moves_where_the_robot_goes(kb):
    """The robot acts on what it senses: with the chest reported 3 cm to the side (and
    1 cm up), the tool stops 3 cm (1 cm) away from the true handle, in the run loop that
    does not know which source said what."""
    offset = np.array([0.0, 0.03, 0.01])
    probes: dict = {}

    def probe(name):
        def make(scene, truth):
            probes[name] = Probe(scene)
            return probes[name]
        return make

    def biased(scene, truth):
        return OffsetSource(truth, "chest", offset)

    plain = _run_with_sources(kb, _approach_only(), "panda", [probe("plain")])
    moved = _run_with_sources(kb, _approach_only(), "panda", [biased, probe("moved")])
    assert plain.success and moved.success  # each reached the handle it believed in
    for name, expected in (("plain", np.zeros(3)), ("moved", offset)):
        tool, handle = probes[name].tool[-1], probes[name].handle[-1]
        np.testing.assert_allclose(tool - handle, expected, atol=0.01)
    # and the believed grasp error, the program's own expression, is small in both
    col = moved.trace_header.index("grasp_to_handle")
    assert moved.trace[-1][col] < 0.01


def test_talos_stands_and_a_push_is_a_fall_that_ends_the_run(kb):
    """TALOS standing free in the physics: with nothing to do it stays up (the balance
    template holds it); pushed hard at the pelvis it tilts past 10 degrees and its own
    safety monitor ends the program in failure on 'fell', well before the timeout."""
    from knowledge.reasoner import Reasoner

    data = Reasoner(kb).spec("open_drawer", robot="talos")
    data["states"] = {"S.1": {"task": "approach", "timeout": 3.0,
                              "transitions": {"fell": "failure", "fell_down": "failure"}}}
    # the approach task without its reaching constraints: hold the elbow, stand and balance
    data["expressions"]["elbow"] = {"type": "joint", "joint": "arm_right_4_joint"}
    data["constraints"]["hold_elbow"] = {"expression": "elbow", "behaviour": "positioning",
                                         "target": -0.525366, "specification": 1.0}
    task = data["tasks"]["approach"]
    task["primary"] = ["hold_elbow"]
    task["monitors"] = [m for m in task["monitors"] if m in ("tilted_over", "sunk")]

    def probe(scene, truth):
        return Probe(scene)

    standing = _run_with_sources(kb, data, "talos", [probe])
    assert standing.final_state == "failure" and standing.transitions[-1]["event"] == "timeout"
    tilt = standing.scene_values["robot/base_tilt"]
    assert tilt < np.radians(2)

    def push(scene, truth):
        robot = scene.robot

        def shove():
            if scene.world.time < 0.5:
                p.applyExternalForce(robot.id, -1, [350.0, 0.0, 0.0], [0, 0, 0], p.LINK_FRAME,
                                     physicsClientId=scene.world.client)
        scene.world.add_pre_step(shove)
        return Probe(scene)

    pushed = _run_with_sources(kb, data, "talos", [push])
    assert pushed.final_state == "failure"
    assert pushed.transitions[-1]["event"] in ("fell", "fell_down")
    assert pushed.sim_time_s < 3.0


def test_the_sources_a_program_calls_for_come_from_the_registry_by_what_they_publish(monkeypatch):
    """planner.source_kinds: a monitor reading <object>/<variable> gets the source registered
    for <variable>; nothing else is made, and a new entry needs no change in the planner."""
    from types import SimpleNamespace

    from planner import source_kinds

    made = []
    monkeypatch.setitem(source_kinds.SOURCES, "wetness", lambda kb, program, platform, model, obj:
                        made.append((model.scene_name, obj)) or "factory")
    model = SimpleNamespace(scene_name="towel")
    watching = SimpleNamespace(monitors={"dry": SimpleNamespace(type="external", variable="towel/wetness"),
                                         "t": SimpleNamespace(type="external", variable="state_time")})
    assert source_kinds.perception_sources(None, watching, None, model, "towel") == ["factory"]
    assert made == [("towel", "towel")]
    unwatched = SimpleNamespace(monitors={"t": SimpleNamespace(type="external", variable="state_time")})
    assert source_kinds.perception_sources(None, unwatched, None, model, "towel") == []
