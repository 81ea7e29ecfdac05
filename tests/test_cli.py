"""End-to-end tests of the ``robohow`` command line: exit codes, error messages, output files.

Exit codes: 0 success, 1 the task ended in a failure state, 2 bad input.  A few cases run
the installed console script in a subprocess (real exit codes and stderr); the rest call
``planner.cli.main`` in-process, which returns the exit code, to keep the suite fast.
"""
from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import pytest

from planner.cli import main
from planner.runner import RunConfig, run_program
from controller.language import ProgramError, program_from_data

REPO = Path(__file__).resolve().parents[1]
ROBOHOW = Path(sys.executable).with_name("robohow")
DRAWER = REPO / "tests" / "data" / "drawer_program.json"
DT = 1.0 / 120.0  # control period [s] (RunConfig.control_rate)


def drawer_data() -> dict:
    return json.loads(DRAWER.read_text())


def write_program(tmp_path: Path, data, name: str = "program.json") -> Path:
    path = tmp_path / name
    path.write_text(json.dumps(data) if not isinstance(data, str) else data)
    return path


def robohow(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    exe = [str(ROBOHOW)] if ROBOHOW.exists() else [sys.executable, "-m", "planner.cli"]
    return subprocess.run(exe + list(args), capture_output=True, text=True, timeout=120, cwd=cwd)


def stderr_lines(text: str) -> list[str]:
    return [ln for ln in text.splitlines() if ln.strip()]


# --- program variants -----------------------------------------------------------------------

def variant_unreachable_opening() -> dict:
    """The drawer program, but S.3 waits for an opening 0.5 m beyond the drawer's 0.30 m travel."""
    d = drawer_data()
    d["monitors"]["drawer_open"]["lower"] = 0.30 + 0.5
    d["states"]["S.3"]["timeout"] = 3.0
    return d


def variant_short_s1(timeout: float = 0.5) -> dict:
    """S.1 times out long before the hand reaches the handle -> failure (a quick run)."""
    d = drawer_data()
    d["states"]["S.1"]["timeout"] = timeout
    return d


def variant_unpublished_variable() -> dict:
    d = drawer_data()
    d["monitors"]["lid_up"] = {"type": "external", "variable": "chest/lid_angle", "event": "lid_opened",
                               "comparison": "GREATER", "lower": 0.1}
    d["tasks"]["open"]["monitors"].append("lid_up")
    d["states"]["S.3"]["transitions"]["lid_opened"] = "failure"
    return d


def _versor_norm_2(d):
    d["primitives"]["grasp_normal"]["entity"]["x"] = 2.0


def _unknown_state(d):
    d["states"]["S.1"]["transitions"]["approached"] = "S.9"


def _missing_timeout_and_bad_weight(d):
    del d["states"]["S.2"]["timeout"]
    d["constraints"]["pull_open"]["weight"] = -1.0


def _unknown_constraint(d):
    d["tasks"]["grasp"]["primary"][2] = "hold_zz"


def _bad_comparison_bounds(d):
    d["monitors"]["at_handle"]["lower"] = 0.001  # LESS takes only 'upper'


MALFORMED = {
    # id: (mutation, [(path, message fragment)] expected on stderr)
    "versor_norm_2": (_versor_norm_2, [("primitives.grasp_normal.entity", "norm 2")]),
    "unknown_state": (_unknown_state, [("states.S.1.transitions.approached", "unknown state 'S.9'")]),
    "two_errors": (_missing_timeout_and_bad_weight, [("states.S.2.timeout", "required"),
                                                     ("constraints.pull_open.weight", "greater than 0")]),
    "unknown_constraint": (_unknown_constraint, [("tasks.grasp.primary.2", "unknown constraint 'hold_zz'")]),
    "comparison_bounds": (_bad_comparison_bounds, [("monitors.at_handle", "takes no lower")]),
}


def malformed_program(tmp_path: Path, key: str) -> Path:
    d = drawer_data()
    MALFORMED[key][0](d)
    return write_program(tmp_path, d, f"{key}.json")


# --- validate -------------------------------------------------------------------------------

def test_validate_shipped_program_subprocess():
    res = robohow("validate", str(DRAWER))
    assert res.returncode == 0, res.stderr
    assert "valid program 'open_drawer'" in res.stdout
    assert "3 states" in res.stdout


@pytest.mark.parametrize("key", list(MALFORMED))
def test_validate_malformed_names_field_path(tmp_path, capsys, key):
    path = malformed_program(tmp_path, key)
    assert main(["validate", str(path)]) == 2
    out, err = capsys.readouterr()
    assert "valid program" not in out
    lines = stderr_lines(err)
    expected = MALFORMED[key][1]
    assert len(lines) == len(expected), lines  # one line per error
    for line in lines:
        assert line.startswith(f"robohow: {path}: "), line
    for field_path, fragment in expected:
        hits = [ln for ln in lines if f": {field_path}: " in ln]
        assert hits, f"no error line names {field_path!r}: {lines}"
        assert fragment in hits[0], hits[0]


def test_validate_malformed_subprocess(tmp_path):
    path = malformed_program(tmp_path, "versor_norm_2")
    res = robohow("validate", str(path))
    assert res.returncode == 2
    assert res.stdout == ""
    assert stderr_lines(res.stderr) == [
        f"robohow: {path}: primitives.grasp_normal.entity: a versor must have unit norm, this one has norm 2"]


@pytest.mark.parametrize("content, fragment", [
    ('{"robohow": 1,', "not valid JSON"),
    ("[1, 2, 3]", "a program is a JSON object, got list"),
    (None, "No such file or directory"),
], ids=["truncated_json", "not_an_object", "missing_file"])
def test_validate_unreadable_file(tmp_path, capsys, content, fragment):
    path = tmp_path / "p.json"
    if content is not None:
        path.write_text(content)
    assert main(["validate", str(path)]) == 2
    lines = stderr_lines(capsys.readouterr().err)
    assert len(lines) == 1 and fragment in lines[0], lines
    assert lines[0].startswith("robohow: ")


def test_validate_yaml_program(tmp_path, capsys):
    import yaml

    path = tmp_path / "drawer.yaml"
    path.write_text(yaml.safe_dump(drawer_data()))
    assert main(["validate", str(path)]) == 0
    assert "valid program 'open_drawer'" in capsys.readouterr().out


# --- schema ---------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def schema() -> dict:
    res = robohow("schema")
    assert res.returncode == 0, res.stderr
    return json.loads(res.stdout)


def test_schema_is_a_valid_json_schema(schema):
    import jsonschema

    jsonschema.validators.validator_for(schema).check_schema(schema)
    assert schema["$schema"].startswith("https://json-schema.org/draft/2020-12")


def test_shipped_program_validates_against_schema(schema):
    import jsonschema

    jsonschema.validate(drawer_data(), schema, cls=jsonschema.Draft202012Validator)


def test_schema_accepts_coordinate_lists_and_rejects_structural_errors(schema):
    import jsonschema

    v = jsonschema.Draft202012Validator(schema)
    d = drawer_data()
    d["primitives"]["grasp_axis"]["entity"]["direction"] = [0, 0, 1]
    assert not list(v.iter_errors(d))
    program_from_data(d)  # the language agrees
    for mutate in (lambda d: d.pop("states"),
                   lambda d: d["states"]["S.2"].pop("timeout"),
                   lambda d: d["constraints"]["pull_open"].update(weight=-1),
                   lambda d: d["monitors"]["at_handle"].update(comparison="SMALLER"),
                   lambda d: d.update(unknown_field=1)):
        bad = drawer_data()
        mutate(bad)
        assert list(v.iter_errors(bad)), "the schema accepted a malformed program"


# --- run: bad input (exit 2) ----------------------------------------------------------------

def test_run_unknown_robot_subprocess(tmp_path):
    res = robohow("run", "drawer", "--robot", "r2d2", "--out", str(tmp_path / "out"))
    assert res.returncode == 2
    err = res.stderr
    assert "unknown robot 'r2d2'" in err
    assert "panda" in err and "pr2" in err
    assert not (tmp_path / "out" / "summary.json").exists()


def test_run_unknown_task(tmp_path, capsys):
    assert main(["run", "kitchen", "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert "unknown task 'kitchen'" in err and "open_drawer" in err
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("key", ["versor_norm_2", "unknown_state"])
def test_run_malformed_program_subprocess(tmp_path, key):
    path = malformed_program(tmp_path, key)
    res = robohow("run", "drawer", "--program", str(path), "--out", str(tmp_path / "out"))
    assert res.returncode == 2
    (field_path, fragment), = MALFORMED[key][1]
    assert f"{path}: {field_path}: " in res.stderr, res.stderr
    assert fragment in res.stderr
    assert not (tmp_path / "out" / "summary.json").exists()


@pytest.mark.parametrize("content, fragment", [
    (None, "No such file or directory"),
    ('{"robohow": 1, "name": ', "not valid JSON"),
], ids=["missing_file", "bad_json"])
def test_run_bad_program_file(tmp_path, capsys, content, fragment):
    path = tmp_path / "p.json"
    if content is not None:
        path.write_text(content)
    assert main(["run", "drawer", "--program", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert fragment in err and str(path) in err
    assert not (tmp_path / "out" / "summary.json").exists()


def test_run_unpublished_external_variable(tmp_path, capsys):
    path = write_program(tmp_path, variant_unpublished_variable())
    assert main(["validate", str(path)]) == 0  # well-formed: only the scene can tell
    capsys.readouterr()
    assert main(["run", "drawer", "--program", str(path), "--out", str(tmp_path / "out"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "'chest/lid_angle'" in err
    assert "not published" in err and "chest/drawer_joint" in err  # says what is published
    assert not (tmp_path / "out" / "summary.json").exists()


def test_run_output_directory_cannot_be_created(tmp_path, capsys):
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    assert main(["run", "drawer", "--out", str(blocker / "out"), "--quiet"]) == 2
    assert "cannot create output directory" in capsys.readouterr().err


def test_run_bad_seed_is_a_usage_error():
    with pytest.raises(SystemExit) as exc:
        main(["run", "drawer", "--seed", "abc"])
    assert exc.value.code == 2


# --- run: the task ends in a failure state (exit 1) -----------------------------------------
# These programs fail in the kinematic dry run already (tests/test_dry_run.py), which stops
# before simulating; --no-feasibility-check skips it, so that the simulation's failure path
# is what they test.

def test_run_unreachable_opening_times_out_subprocess(tmp_path):
    """S.3 waits for an impossible opening; its 3 s timeout ends the task in ``failure``."""
    program = write_program(tmp_path, variant_unreachable_opening())
    out = tmp_path / "out"
    res = robohow("run", "drawer", "--robot", "panda", "--seed", "0", "--program", str(program),
                  "--out", str(out), "--quiet", "--no-feasibility-check")
    assert res.returncode == 1, res.stdout + res.stderr
    assert res.stdout.startswith("FAILURE: S.1 -> S.2 -> S.3 -> failure")

    s = json.loads((out / "summary.json").read_text())
    assert s["success"] is False
    assert s["final_state"] == "failure"
    assert s["program"] == str(program)
    steps = [(tr["from"], tr["to"], tr["event"]) for tr in s["transitions"]]
    assert steps == [("S.1", "S.2", "approached"), ("S.2", "S.3", "grasped"), ("S.3", "failure", "timeout")]
    assert s["transitions"][-1]["event"] == "timeout"
    in_s3 = s["transitions"][2]["t"] - s["transitions"][1]["t"]
    assert in_s3 == pytest.approx(3.0, abs=2 * DT)
    assert s["transitions"][-1]["t"] <= s["sim_time_s"] + 1e-9
    # a failed run still leaves its outputs (but no gif without --video)
    for name in ("trace.csv", "expressions.png"):
        assert (out / name).stat().st_size > 0
    assert not (out / "run.gif").exists()
    with (out / "trace.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert rows[-1]["state"] == "failure" and rows[-2]["state"] == "S.3"  # the terminal instant last
    # the monitor never came close to its threshold
    assert max(float(r["monitor.drawer_open"]) for r in rows if r["state"] == "S.3") < 0.5


def test_run_early_timeout_in_process(tmp_path, capsys):
    out = tmp_path / "out"
    program = write_program(tmp_path, variant_short_s1(0.5))
    assert main(["run", "drawer", "--program", str(program), "--out", str(out), "--quiet",
                 "--solver", "osqp", "--no-feasibility-check"]) == 1
    assert capsys.readouterr().out.startswith("FAILURE: S.1 -> failure")
    s = json.loads((out / "summary.json").read_text())
    assert s["final_state"] == "failure" and s["success"] is False
    assert s["solver"] == "osqp"
    assert [(tr["from"], tr["to"], tr["event"]) for tr in s["transitions"]] == [("S.1", "failure", "timeout")]
    assert s["transitions"][0]["t"] == pytest.approx(0.5, abs=2 * DT)


def test_video_writes_animated_gif(tmp_path, capsys):
    from PIL import Image

    out = tmp_path / "out"
    program = write_program(tmp_path, variant_short_s1(0.6))
    rc = main(["run", "drawer", "--robot", "panda", "--seed", "1", "--program", str(program),
               "--out", str(out), "--video", "--quiet", "--no-feasibility-check"])
    assert rc == 1
    assert "run.gif" in capsys.readouterr().out
    gif = out / "run.gif"
    assert gif.stat().st_size > 0
    with Image.open(gif) as im:
        assert im.format == "GIF"
        assert im.n_frames > 1
        assert im.size[0] >= 100 and im.size[1] >= 100
        im.seek(im.n_frames - 1)
        assert im.getextrema() != ((0, 0),) * len(im.getbands())  # not a blank frame


def test_default_output_directory_is_under_runs(tmp_path):
    program = write_program(tmp_path, variant_short_s1(0.2))
    res = robohow("run", "drawer", "--program", str(program), "--seed", "3", "--quiet", "--no-feasibility-check",
                  cwd=tmp_path)
    assert res.returncode == 1
    dirs = list((tmp_path / "runs").glob("open_drawer-chest_of_drawers-panda-seed3-*"))
    assert len(dirs) == 1 and (dirs[0] / "summary.json").exists()


# --- run_program API ------------------------------------------------------------------------

def test_max_sim_time_transition_time_is_the_run_end():
    program = program_from_data(drawer_data())
    res = run_program(program, RunConfig(max_sim_time=0.3), progress=lambda m: None)
    assert res.final_state == "failure"
    assert res.transitions[-1]["event"] == "budget"  # the run must end: straight to failure
    assert res.transitions[-1]["t"] <= res.sim_time_s + 1e-9


@pytest.mark.parametrize("name", ["state", "t", "monitor.x"])
def test_expression_names_that_would_clash_with_trace_columns_are_rejected(name):
    d = variant_short_s1(0.1)
    d["expressions"][name] = d["expressions"].pop("finger_distance")
    for c in d["constraints"].values():
        if c["expression"] == "finger_distance":
            c["expression"] = name
    for m in d["monitors"].values():
        if m.get("expression") == "finger_distance":
            m["expression"] = name
    with pytest.raises(ProgramError) as err:
        program_from_data(d)
    assert any(path == f"expressions.{name}" for path, _ in err.value.errors)


def test_trace_columns_are_unique():
    res = run_program(program_from_data(variant_short_s1(0.1)), RunConfig(), progress=lambda m: None)
    assert len(set(res.trace_header)) == len(res.trace_header), "duplicate trace.csv columns"
