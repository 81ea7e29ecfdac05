"""The map a mobile base keeps clear of: obstacle faces of a scene, the nearest-obstacle
source, and the safety constraints on the base's corners (tpl_keep_clear)."""
import math

import numpy as np
import pytest

from planner.sensing import NearestObstacles, Sensing
from sim.scene import ObstacleFace


def _face(cx, cy, nx, ny, half=0.5, owner="desk"):
    return ObstacleFace(np.array([cx, cy], float), np.array([nx, ny], float), half, owner)


def test_a_face_is_a_segment_and_has_an_outer_side():
    front = _face(1.0, 0.0, -1.0, 0.0, half=0.5)  # a desk's front at x = 1, facing -x
    assert front.distance([0.0, 0.0]) == pytest.approx(1.0)
    assert front.distance([0.0, 1.5]) == pytest.approx(math.hypot(1.0, 1.0))  # past its end
    assert front.signed_distance([0.0, 0.0]) == pytest.approx(1.0)
    assert front.signed_distance([1.5, 0.0]) == pytest.approx(-0.5)
    wall = _face(0.0, -2.0, 0.0, 1.0, half=math.inf, owner="wall")
    assert wall.distance([30.0, 0.5]) == pytest.approx(2.5)


def test_the_nearest_faces_in_front_of_the_base_are_published_nearest_first():
    base = np.array([0.0, 0.0])
    square = np.array([[0.2, 0.2], [0.2, -0.2], [-0.2, -0.2], [-0.2, 0.2]])
    faces = [_face(1.0, 0.0, -1.0, 0.0),  # 1.0 ahead
             _face(0.0, -0.6, 0.0, 1.0),  # 0.6 to the right
             _face(0.1, 3.0, 1.0, 0.0),  # a desk's side beside the base: its plane cuts the base
             _face(-3.0, 0.0, 1.0, 0.0),  # 3.0 behind
             _face(0.5, 3.0, -1.0, 0.0, half=0.2)]  # its plane 0.3 ahead, the face itself 2.6 m away
    src = NearestObstacles(faces, lambda: base + square, count=4, reach=5.0)
    src.update(0.0)
    frames = src.frames()
    assert list(frames) == [f"obstacles/nearest_{i}" for i in range(1, 5)]
    P1, R1 = frames["obstacles/nearest_1"]
    assert P1[:2] == pytest.approx([0.0, -0.6]) and R1[:, 0] == pytest.approx([0.0, 1.0, 0.0])
    assert R1[:, 2] == pytest.approx([0.0, 0.0, 1.0]) and np.linalg.det(R1) == pytest.approx(1.0)
    assert frames["obstacles/nearest_2"][0][:2] == pytest.approx([1.0, 0.0])
    assert frames["obstacles/nearest_3"][0][:2] == pytest.approx([0.5, 3.0])  # 2.84 m from the centre
    assert frames["obstacles/nearest_4"][0][:2] == pytest.approx([-3.0, 0.0])
    near = NearestObstacles(faces, lambda: base + square, count=3, reach=1.0)  # faces within 1 m of a corner
    near.update(0.0)
    assert [P[:2].tolist() for P, _ in near.frames().values()][:2] == [[0.0, -0.6], [1.0, 0.0]]
    assert near.frames()["obstacles/nearest_3"] is NearestObstacles.FAR  # fewer faces than asked for
    base[:] = [0.0, -0.4]  # nearer the right-hand face: the ranking follows the base
    src.update(0.1)
    assert src.frames()["obstacles/nearest_1"][0][:2] == pytest.approx([0.0, -0.6])


def test_sensing_gives_published_frames_at_rest_and_other_frames_from_the_scene():
    src = NearestObstacles([_face(1.0, 0.0, -1.0, 0.0)], lambda: np.zeros((1, 2)), count=1, reach=2.0)

    def link_state(name):
        raise KeyError(name)

    sensing = Sensing([src], link_state, lambda obj: None)
    sensing.update(0.0)
    P, R, v, w = sensing.frame("obstacles/nearest_1")
    assert P == pytest.approx([1.0, 0.0, 0.0]) and R[:, 0] == pytest.approx([-1.0, 0.0, 0.0])
    assert not v.any() and not w.any()
    with pytest.raises(KeyError):
        sensing.frame("chest/handle")


class _MovingShape:
    """A source whose one frame moves on every update, held per state or not."""
    name = "shape"

    def __init__(self, per_state: bool):
        self.frames_per_state = per_state
        self.x = 0.0

    def update(self, t):
        self.x = t

    def values(self):
        return {}

    def object_poses(self):
        return {}

    def frames(self):
        return {"dough/shape": (np.array([self.x, 0.0, 0.0]), np.eye(3))}


@pytest.mark.parametrize("per_state", [True, False])
def test_a_frame_held_per_state_moves_only_when_a_state_starts(per_state):
    """frames_per_state: the frame as the state started, whatever the source measures since;
    the obstacles' frames (no flag) follow every update."""
    src = _MovingShape(per_state)
    obstacles = NearestObstacles([_face(1.0, 0.0, -1.0, 0.0)], lambda: np.zeros((1, 2)), count=1, reach=2.0)

    def link_state(name):
        raise KeyError(name)

    sensing = Sensing([src, obstacles], link_state, lambda obj: None)
    sensing.update(0.5)
    sensing.start_state()
    sensing.update(1.5)
    assert sensing.frame("dough/shape")[0][0] == pytest.approx(0.5 if per_state else 1.5)
    assert sensing.frame("obstacles/nearest_1")[0][:2] == pytest.approx([1.0, 0.0])
    sensing.start_state()  # the next state reads the latest
    assert sensing.frame("dough/shape")[0][0] == pytest.approx(1.5)


def test_the_base_stops_short_of_a_wall_it_is_sent_through(tmp_path, capsys):
    """go_before toward a point 4 m out of the printer's handle (beyond the office's far
    wall on this seed): the keep-clear constraints stop the pr2's base with its corners
    5 cm in front of the nearest faces, and the state ends on 'blocked', judged from the
    trace of the corners' distances and the base's own motion."""
    import csv
    import json

    from planner.cli import main

    spec = tmp_path / "go_before.json"
    assert main(["spec", "operate_printer", "--robot", "pr2", "--action", "navigate_go_before",
                 "--out", str(spec)]) == 0
    program = json.loads(spec.read_text())
    program["primitives"]["before_handle"]["entity"]["x"] = 4.0
    assert "keep_corner_1_clear_of_1" in program["tasks"]["navigate_go_before"]["safety"]
    spec.write_text(json.dumps(program))
    out = tmp_path / "run"
    code = main(["run", "operate_printer", "--program", str(spec), "--robot", "pr2", "--object", "printer", "--placement",
                 "in_room", "--seed", "1", "--max-time", "25", "--out", str(out), "--quiet"])
    capsys.readouterr()
    summary = json.loads((out / "summary.json").read_text())
    assert code == 0 and summary["transitions"][-1]["event"] == "before_it", summary["transitions"]
    rows = list(csv.DictReader((out / "trace.csv").open()))
    corners = [c for c in rows[0] if c.startswith("corner_")]
    assert len(corners) == 12
    final = rows[-1]
    # stopped with a corner at the clearance from the nearest face, the others farther
    closest = min(float(final[f"corner_{c}_to_obstacle_1"]) for c in range(1, 5))
    assert 0.035 <= closest <= 0.08, closest
    assert float(rows[0]["before_off_base"]) - float(final["before_off_base"]) > 1.0  # it drove
    assert float(final["before_off_base"]) > 0.3  # and the point itself stayed out of reach
