"""End to end, through the command line (issue #7's "done when"): TALOS opens the drawer
standing free, wheeled robots drive to a far chest first, a fixed-base robot is refused a
far one, the examples' three-drawer chest and hinged cupboard are added and opened, and a
robot the project does not ship is added from its platform file and runs the drawer.

``make test`` runs one representative case each (about two minutes on 2 cores); the seed
sweeps behind the README's table are marked ``sweep``: ``make test-sweep`` runs them
(about 20 minutes).
"""
from __future__ import annotations

import contextlib
import csv
import io
import json
from pathlib import Path

import pytest

from planner.cli import main

REPO = Path(__file__).resolve().parents[1]
EXAMPLES = REPO / "examples"
requires_java = pytest.mark.java


def _run(*args) -> tuple[int, str, dict, list[dict]]:
    """``robohow run ...`` in-process: exit code, standard output, summary, trace rows."""
    out_dir = Path(args[args.index("--out") + 1])
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        rc = main(["run", *args, "--quiet"])
    summary = json.loads((out_dir / "summary.json").read_text()) if (out_dir / "summary.json").exists() else {}
    rows = []
    if (out_dir / "trace.csv").exists():
        with (out_dir / "trace.csv").open(newline="") as fh:
            rows = list(csv.DictReader(fh))
    return rc, buf.getvalue(), summary, rows


@pytest.fixture(scope="module")
def layer(tmp_path_factory) -> list[str]:
    """A user layer with the examples' furniture and robot, added through the command line."""
    path = tmp_path_factory.mktemp("layer") / "kb"
    for name in ("three_drawer_chest.yaml", "wall_cupboard.yaml", "tiago_pro.yaml"):
        with contextlib.redirect_stdout(io.StringIO()):
            assert main(["kb", "add", str(EXAMPLES / name), "--kb", str(path)]) == 0, name
    return ["--kb", str(path)]


# ------------------------------------------------------------------------------ TALOS
def test_talos_opens_the_drawer_standing_free(tmp_path):
    """The centre of mass stays in the support polygon shrunk by 2 cm on every control step
    (the trace's distances to its four edges stay at least 2 cm, less the QP's tolerance),
    the pelvis stays up and the soles on the floor; the world measures the drawer open."""
    out = tmp_path / "talos"
    rc, stdout, s, rows = _run("drawer", "--robot", "talos", "--seed", "1", "--out", str(out))
    assert rc == 0, (s.get("transitions"), s.get("faults"))
    assert stdout.startswith("SUCCESS: S.1 -> S.2 -> S.3 -> success")
    assert s["world"]["met"] and s["scene_values"]["chest/drawer_joint"] >= 0.18
    program = json.loads((out / "program.json").read_text())
    assert {"com_within_front", "com_within_back", "com_within_left", "com_within_right",
            "hold_left_sole_along_z", "hold_right_sole_along_z"} <= set(program["tasks"]["open"]["safety"])
    assert all(program["states"][st]["transitions"]["fell"] == "failure" for st in program["states"])
    for edge in ("com_inside_front", "com_inside_back", "com_inside_left", "com_inside_right"):
        assert min(float(r[edge]) for r in rows) >= 0.02 - 1e-3, edge
    assert max(float(r["monitor.tilted_over"]) for r in rows) < 0.1745  # never tilted 10 degrees
    assert min(float(r["monitor.sunk"]) for r in rows) > 0.77
    assert max(abs(float(r["left_sole_along_z"])) for r in rows) < 0.005  # the soles stay down


# ------------------------------------------------------------------------------ far
@pytest.mark.parametrize("robot", ["pr2", "tiago"])
def test_a_wheeled_robot_drives_to_a_far_chest_and_opens_it(tmp_path, robot):
    out = tmp_path / robot
    rc, stdout, s, rows = _run("drawer", "--robot", robot, "--placement", "far", "--seed", "1", "--out", str(out))
    assert rc == 0, (s.get("transitions"), s.get("faults"))
    assert [t["to"] for t in s["transitions"]][-4:] == ["S.5", "S.6", "S.7", "success"]
    assert s["placement"] == "far" and 1.5 <= (sum(c * c for c in s["scene"]["anchor"][:2]) ** 0.5) <= 3.5
    assert s["world"]["met"]  # opened through the physics, 1.5 m or more beyond any arm's reach
    if robot == "tiago":  # a differential drive never slides sideways
        program = json.loads((out / "program.json").read_text())
        assert "no_lateral_motion" in program["tasks"]["navigate"]["safety"]


def test_a_fixed_base_robot_is_refused_a_far_object(tmp_path, capsys):
    out = tmp_path / "panda"
    assert main(["run", "drawer", "--robot", "panda", "--placement", "far", "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert "I cannot do open_drawer on chest_of_drawers with panda" in err
    assert "panda has no NavigationController" in err and not out.exists()


# ------------------------------------------------------------------------------ examples
@requires_java
@pytest.mark.parametrize("robot", ["panda", "pr2"])
def test_the_middle_drawer_of_a_three_drawer_chest(tmp_path, layer, robot):
    rc, _, s, _ = _run("open_drawer", "--object", "three_drawer_chest", "--robot", robot, "--seed", "0",
                       "--out", str(tmp_path / robot), *layer)
    assert rc == 0, (s.get("transitions"), s.get("faults"))
    assert s["world"]["goal"] == "chest3/middle_drawer_joint >= 0.18" and s["world"]["met"]
    assert s["scene_values"]["chest3/top_drawer_joint"] < 0.01  # the others stay shut


@requires_java
@pytest.mark.parametrize("robot", ["panda", "pr2"])
def test_a_hinged_door_opened_to_sixty_degrees(tmp_path, layer, robot):
    rc, _, s, _ = _run("open_door", "--object", "wall_cupboard", "--robot", robot, "--seed", "0",
                       "--out", str(tmp_path / robot), *layer)
    assert rc == 0, (s.get("transitions"), s.get("faults"))
    assert s["world"]["goal"] == "cupboard/door_joint >= 1.0472" and s["world"]["met"]


@requires_java
def test_a_robot_added_from_its_platform_file_opens_the_drawer(tmp_path, layer):
    rc, stdout, s, _ = _run("drawer", "--robot", "tiago_pro", "--seed", "0", "--out", str(tmp_path / "pro"), *layer)
    assert rc == 0, (s.get("transitions"), s.get("faults"))
    assert stdout.startswith("SUCCESS") and s["robot"] == "tiago_pro" and s["world"]["met"]


# ------------------------------------------------------------------------------ sweeps
SWEEP = [("open_drawer", None, r, "near", seed) for r in ("panda", "pr2", "tiago", "talos", "tiago_pro")
         for seed in range(5)] + \
        [("open_drawer", None, r, "far", seed) for r in ("pr2", "tiago", "tiago_pro") for seed in range(5)] + \
        [("open_drawer", "three_drawer_chest", r, "near", seed) for r in ("panda", "pr2", "tiago", "talos", "tiago_pro")
         for seed in range(5)] + \
        [("open_door", "wall_cupboard", r, "near", seed) for r in ("panda", "pr2", "tiago_pro") for seed in range(5)]


@pytest.mark.sweep
@requires_java
@pytest.mark.parametrize("task, obj, robot, placement, seed", SWEEP,
                         ids=[f"{t}-{o or 'default'}-{r}-{p}-{s}" for t, o, r, p, s in SWEEP])
def test_sweep(tmp_path, layer, task, obj, robot, placement, seed):
    extra = ["--object", obj] if obj else []
    rc, _, s, _ = _run(task, *extra, "--robot", robot, "--placement", placement, "--seed", str(seed),
                       "--out", str(tmp_path / "run"), *layer)
    assert rc == 0, (s.get("transitions"), s.get("world"), s.get("faults"))
