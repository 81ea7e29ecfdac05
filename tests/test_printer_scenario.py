"""The printer scenario: the printer's physics, the office, the robot's eyes, and the whole task.

The end-to-end runs are the issue's own: ``robohow run operate_printer --robot pr2 --seed 1``
succeeds by the world's measure (tray open, cover open, printer on), and with the printer
hidden from every camera the run fails with the request for help (12 s of its search, in
``make test``).  The whole run and the seed sweep are marked ``sweep`` (``make test-sweep``):
the camera's images make them minutes long.
"""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

from ontology.kb import KnowledgeBase
from perception.camera import CameraIntrinsics, Pose, look_at
from sim.articulated import ArticulatedModel, load_articulated
from sim.world import World

pybullet = pytest.importorskip("pybullet")


@pytest.fixture(scope="module")
def kb():
    return KnowledgeBase.load()


@pytest.fixture(scope="module")
def printer_model(kb):
    return ArticulatedModel.from_kb(kb, "printer")


@pytest.fixture
def printer(printer_model):
    world = World(gui=False)
    yield world, load_articulated(world, printer_model, position=[0.0, 0.0, 0.6], yaw=0.0)
    world.close()


# ------------------------------------------------------------------------------ the printer
def test_cover_falls_closed_below_its_detent_and_stays_open_above(printer):
    world, body = printer
    body.set_joint_value("upper_cover_joint", 0.9)  # 52 degrees: gravity beats the hinge's friction
    world.step(480)
    assert body.joint_value("upper_cover_joint") < 0.05
    body.set_joint_value("upper_cover_joint", 1.4)  # 80 degrees: the friction holds it
    world.step(480)
    assert body.joint_value("upper_cover_joint") > 1.35


def test_power_button_toggles_once_per_press_and_lights_the_status_light(printer):
    world, body = printer
    light = body.links["status_light"]

    def colour():
        return pybullet.getVisualShapeData(body.id, physicsClientId=world.client)

    def light_rgba():
        return next(d[7] for d in colour() if d[1] == light)

    off = light_rgba()
    values = body.published_values()
    assert values["printer/power_on"] == 0.0
    # held pressed past the latch for a while: on, once (no chatter while a finger rests on it)
    for _ in range(60):
        body.set_joint_value("power_button_joint", 0.0038)
        world.step(1)
    assert body.published_values()["printer/power_on"] == 1.0
    assert light_rgba() != off and light_rgba()[1] > 0.9  # green
    # let go: the spring returns it; a second press switches the printer off again
    world.step(240)
    assert body.joint_value("power_button_joint") < 0.001
    body.set_joint_value("power_button_joint", 0.0038)
    world.step(2)
    assert body.published_values()["printer/power_on"] == 0.0


def test_tray_holds_where_it_is_left(printer):
    world, body = printer
    body.set_joint_value("lower_tray_joint", 0.12)
    world.step(480)
    assert body.joint_value("lower_tray_joint") == pytest.approx(0.12, abs=1e-3)


def test_hidden_printer_is_invisible_to_a_camera(printer):
    from perception.recognition import PlanarModel, PlanarRecogniser
    from sim.camera import render

    world, body = printer
    kb = KnowledgeBase.load()
    K = CameraIntrinsics.from_vertical_fov(640, 480, 1.0)
    eye = np.array([1.2, 0.05, 1.0])
    cam = Pose.of(eye, look_at(eye, [0.2, 0.0, 0.78]))
    recogniser = PlanarRecogniser(PlanarModel.from_kb(kb, "printer"), K)
    seen = recogniser.detect(render(world.client, cam.position, cam.rotation, K, shadow=False), camera_pose=cam)
    assert seen.found
    body.hide()
    unseen = recogniser.detect(render(world.client, cam.position, cam.rotation, K, shadow=False), camera_pose=cam)
    assert not unseen.found and unseen.reason


# ------------------------------------------------------------------------------ the office
@pytest.fixture(scope="module")
def office(kb, printer_model):
    from sim.room import RoomModel
    from sim.scene import kind_for

    room = RoomModel.from_kb(kb, "office")
    furniture = {name: kind_for(kb, name).model_from_kb(kb, name) for name in room.furnishings}
    return room, furniture


def test_office_layout_puts_the_printer_on_a_desk_out_of_the_robots_view(office, printer_model):
    from sim.room import _footprint, _point_box_distance, furnish, object_hidden

    room, furniture = office
    hfov = math.radians(75.0)
    layouts = [furnish(room, furniture, printer_model, seed=s, camera_hfov=hfov) for s in range(10)]
    again = furnish(room, furniture, printer_model, seed=3, camera_hfov=hfov)
    assert np.allclose(again.object_position, layouts[3].object_position) and again.robot_yaw == layouts[3].robot_yaw
    assert len({tuple(np.round(l.object_position, 3)) for l in layouts}) >= 8  # the seed moves it
    for layout in layouts:
        assert layout.support in room.supports
        assert layout.object_position[2] == pytest.approx(0.60)  # on the desk's top
        assert np.all(np.abs(layout.object_position[:2]) < [room.depth / 2, room.width / 2])
        facing = np.array([math.cos(layout.object_yaw), math.sin(layout.object_yaw)])
        assert facing @ -layout.object_position[:2] > 0  # its front faces into the room
        assert np.linalg.norm(layout.robot_xy) <= room.start_radius + 1e-9
        for name, model in furniture.items():
            slot = layout.slots[name]
            lo, hi = _footprint(model)
            assert _point_box_distance(layout.robot_xy, lo, hi, slot.position, slot.yaw) >= 0.75
        assert object_hidden(layout, hfov)


def test_room_reader_names_what_is_wrong(kb):
    from rdflib import Literal

    from ontology.kb import RH
    from sim.articulated import UnbuildableObjectError
    from sim.room import RoomModel

    g = kb.graph
    try:
        g.set((RH.office, RH.startRadius, Literal(9.0)))
        with pytest.raises(UnbuildableObjectError, match="startRadius 9 m does not fit"):
            RoomModel.from_kb(kb, "office")
    finally:
        g.set((RH.office, RH.startRadius, Literal(0.9)))


# ------------------------------------------------------------------------------ seeing
def test_an_object_tracked_but_not_found_has_no_frame():
    from planner.sensing import Sensing

    class Looking:
        name = "vision"

        def update(self, t):
            pass

        def values(self):
            return {"printer/detected": 0.0}

        def object_poses(self):
            return {"printer": None}

    truth_pose = (np.zeros(3), np.eye(3))
    sensing = Sensing([Looking()], lambda frame: (np.ones(3), np.eye(3), np.zeros(3), np.zeros(3)),
                      lambda obj: truth_pose)
    sensing.update(0.0)
    P, R, v, w = sensing.frame("printer/body")
    assert np.all(np.isnan(P)) and np.all(np.isnan(R))
    P, _, _, _ = sensing.frame("chest/body")  # an object nobody tracks: the truth
    assert np.allclose(P, 1.0)


def test_fuse_weights_positions_and_takes_the_nearest_rotation():
    """The estimate fuses the detections: a weighted mean of positions, and of rotations the
    one nearest the weighted sum (yaws +-10 degrees with equal weights: no yaw)."""
    from perception.source import fuse

    def yawed(deg, x):
        c, s_ = math.cos(math.radians(deg)), math.sin(math.radians(deg))
        return Pose(np.array([x, 0.0, 0.0]), np.array([[c, -s_, 0], [s_, c, 0], [0, 0, 1]]))

    mean = fuse([(1.0, yawed(10.0, 0.0)), (1.0, yawed(-10.0, 1.0))])
    assert np.allclose(mean.position, [0.5, 0, 0]) and np.allclose(mean.rotation, np.eye(3))
    near = fuse([(1.0 / 1.2 ** 4, yawed(0.0, 0.0)), (1.0 / 2.4 ** 4, yawed(30.0, 1.7))])
    assert near.position[0] == pytest.approx(0.1, abs=1e-9)  # 1/17 of the way: weights d^-4
    assert np.allclose(near.rotation @ near.rotation.T, np.eye(3)) and np.linalg.det(near.rotation) > 0
    assert 0.0 < math.degrees(math.atan2(near.rotation[1, 0], near.rotation[0, 0])) < 30.0 / 16
    with pytest.raises(ValueError, match="at least one pose"):
        fuse([])


def test_recognition_source_estimates_refines_and_stops_looking(printer, kb):
    from perception.recognition import PlanarModel, PlanarRecogniser
    from perception.source import NOT_YET, RecognitionSource
    from sim.camera import render

    world, body = printer
    K = CameraIntrinsics.from_vertical_fov(640, 480, 1.0)
    eye = {"p": np.array([2.6, 0.3, 1.2])}
    renders = []

    def camera_pose():
        return Pose.of(eye["p"], look_at(eye["p"], [0.2, 0.0, 0.78]))

    def draw(pose):
        renders.append(pose)
        return render(world.client, pose.position, pose.rotation, K, shadow=False)

    source = RecognitionSource("printer", PlanarRecogniser(PlanarModel.from_kb(kb, "printer"), K), camera_pose, draw,
                               lambda: Pose.of(*body.link_pose("body")), period=0.5, operating_range=1.3)
    assert source.values()["printer/estimate_range"] == NOT_YET and source.object_poses() == {"printer": None}
    source.update(0.0)
    assert source.values()["printer/detected"] == 1.0
    far = source.values()["printer/estimate_range"]
    assert 2.0 < far < 2.6
    source.update(0.2)  # before its period: no image
    assert len(renders) == 1
    source.update(0.5)  # no closer: an image would not change the estimate, none is taken
    assert len(renders) == 1
    eye["p"] = np.array([1.2, 0.05, 1.1])
    source.update(1.0)
    assert source.settled and source.values()["printer/estimate_range"] < 1.3
    source.update(1.5)  # settled: it no longer looks
    assert len(renders) == 2
    summary = source.summary()
    assert summary["final_estimate"]["estimate_error_m"] < 0.01 and summary["final_estimate"]["estimate_angle_error_deg"] < 2
    assert summary["first_estimate"]["position_error_m"] < 0.10
    # the closer image was searched where the first estimate put the face (tracking)
    assert [r["stage"] for r in summary["log"]] == [summary["log"][0]["stage"], "prior look"]
    assert summary["log"][0]["stage"] in ("close look", "whole image") and summary["prior_looks_accepted"] == 1
    P, R = source.object_poses()["printer"]
    assert np.linalg.norm(P - body.link_pose("body")[0]) < 0.01


def test_how_close_the_camera_refines_is_knowledge(kb):
    """The object's rh:refineEstimateWithin, else the program's bound on its estimate_range,
    else 0 (refine as long as the camera gets closer); a bad value is named."""
    from types import SimpleNamespace

    import rdflib

    from ontology.kb import RH
    from planner.console import CommandError
    from planner.source_kinds import _refine_within

    look = SimpleNamespace(type="external", variable="printer/estimate_range", upper=1.5)
    program = SimpleNamespace(monitors={"estimated_close": look})
    assert _refine_within(kb, "printer", program, "printer/estimate_range") == pytest.approx(1.3)
    bare = SimpleNamespace(graph=rdflib.Graph())
    assert _refine_within(bare, "printer", program, "printer/estimate_range") == 1.5
    assert _refine_within(bare, "printer", SimpleNamespace(monitors={}), "printer/estimate_range") == 0.0
    bare.graph.add((RH.printer, RH.refineEstimateWithin, rdflib.Literal("near")))
    with pytest.raises(CommandError, match="rh:refineEstimateWithin must be a distance >= 0"):
        _refine_within(bare, "printer", program, "printer/estimate_range")


# ------------------------------------------------------------------------------ the whole task
def _run(tmp_path, capsys, *argv):
    from planner.cli import main

    out = tmp_path / "run"
    code = main(["run", "operate_printer", *argv, "--out", str(out), "--quiet"])
    stdout = capsys.readouterr().out
    return code, json.loads((out / "summary.json").read_text()), stdout


def test_feasible_in_a_room_says_why_there_is_no_dry_run(capsys):
    from planner.cli import main

    assert main(["feasible", "operate_printer", "--robot", "pr2", "--seed", "3"]) == 0
    out = capsys.readouterr().out
    assert "feasible" in out and "dry run (seed 3, in_room): none: no dry run in a room" in out


@pytest.mark.sweep  # about 2 minutes of wall time: make test-sweep
def test_pr2_operates_the_printer(tmp_path, capsys):
    code, s, stdout = _run(tmp_path, capsys, "--robot", "pr2", "--seed", "1")
    assert code == 0 and stdout.startswith("SUCCESS"), stdout
    assert s["placement"] == "in_room" and s["world"]["met"] is True
    met = {c["goal"].split()[0]: c["met"] for c in s["world"]["conditions"]}
    assert met == {"printer/lower_tray_joint": True, "printer/upper_cover_joint": True, "printer/power_on": True}
    assert s["scene_values"]["printer/lower_tray_joint"] >= 0.15
    assert s["scene_values"]["printer/upper_cover_joint"] >= math.radians(60)
    vision = s["sensing"]["vision"]
    assert vision["first_estimate"]["position_error_m"] <= 0.10
    assert vision["final_estimate"]["estimate_error_m"] <= 0.01 and vision["final_estimate"]["estimate_angle_error_deg"] <= 2.0
    states = [t["to"] for t in s["transitions"]]
    assert states[0] == "S.2" and states[-1] == "success"
    header = (tmp_path / "run" / "trace.csv").read_text().splitlines()[0].split(",")
    assert "truth.printer/estimate_error_m" in header and "scene.printer/detected" in header


def test_a_printer_nobody_can_see_ends_in_a_request_for_help(tmp_path, capsys):
    # 12 s of the 40 s search (the budget ends it in the search state as its timeout would:
    # the same way to the failure state and its request for help; the whole search is
    # `robohow run operate_printer --robot pr2 --hide-object`, about two minutes)
    code, s, stdout = _run(tmp_path, capsys, "--robot", "pr2", "--seed", "1", "--hide-object", "--max-time", "12")
    assert code == 1 and stdout.startswith("FAILURE")
    last = s["transitions"][-1]
    assert (last["from"], last["to"], last["event"]) == ("S.1", "failure", "budget")
    assert "the printer was not found" in s["help_request"] and "0 detections" in s["help_request"]
    assert "REQUEST FOR HELP: the printer was not found" in stdout
    assert s["sensing"]["vision"]["images"] >= 20  # it looked the whole time (two images a second)


@pytest.mark.sweep
@pytest.mark.parametrize("robot", ["pr2"])
@pytest.mark.parametrize("seed", range(10))
def test_printer_sweep(tmp_path, capsys, robot, seed):
    code, s, stdout = _run(tmp_path, capsys, "--robot", robot, "--seed", str(seed))
    assert code == 0 and s["world"]["met"], stdout
