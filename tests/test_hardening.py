"""Hostile inputs (issue #7 §4): bounded documents, a layer that cannot change the shipped
knowledge base, serialised layer changes, bounded queries, interrupts.

Blow-ups are detected with generous bounds only (an address-space limit on a subprocess,
a subprocess timeout), never with timed assertions.
"""
from __future__ import annotations

import json
import os
import resource
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from controller.language import ProgramError, load_program
from ontology.extension import ExtensionError, yaml_to_turtle
from planner.cli import main

REPO = Path(__file__).resolve().parents[1]
ROBOHOW = Path(sys.executable).with_name("robohow")
DRAWER = REPO / "tests" / "data" / "drawer_program.json"
MiB = 1024 * 1024

CHEST_YAML = """\
object: {name}
scene_name: {name}
body:   {{width: 0.60, depth: 0.40, height: 0.36, wall_thickness: 0.018}}
drawer: {{height: 0.14, clearance: 0.004, mass: 2.0, travel: 0.30, resistance: 8.0}}
handle: {{length: 0.20, thickness: 0.02, standoff: 0.05, friction: 1.0}}
"""


def robohow_cmd() -> list[str]:
    return [str(ROBOHOW)] if ROBOHOW.exists() else [sys.executable, "-m", "planner.cli"]


def bounded_run(args: list[str], *, memory: int = 1024 * MiB, timeout: float = 60, **kwargs):
    """Run ``args`` with at most ``memory`` bytes of address space; a hang raises
    TimeoutExpired (the test fails), a blow-up ends in MemoryError or a kill."""
    def limit():
        resource.setrlimit(resource.RLIMIT_AS, (memory, memory))

    return subprocess.run(args, preexec_fn=limit, capture_output=True, text=True, timeout=timeout, **kwargs)


def billion_laughs(levels: int = 9) -> str:
    """The classic YAML bomb: each anchor holds nine aliases of the one before (9^9 leaves)."""
    lines = ['l0: &l0 ["lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol"]']
    for i in range(1, levels + 1):
        lines.append(f"l{i}: &l{i} [{', '.join([f'*l{i - 1}'] * 9)}]")
    return "\n".join(lines) + "\n"


def program_errors(path) -> list[tuple[str, str]]:
    with pytest.raises(ProgramError) as info:
        load_program(path)
    assert "\n" not in str(info.value)
    return info.value.errors


# ------------------------------------------------------------------------------------------
# bounded documents: size
# ------------------------------------------------------------------------------------------
def test_validate_dev_zero_is_refused_at_the_size_cap():
    """It read /dev/zero to the end (24 GB); now it stops after 4 MiB + 1 byte."""
    res = bounded_run([*robohow_cmd(), "validate", "/dev/zero"])
    assert res.returncode == 2, res.stderr[-2000:]
    lines = res.stderr.strip().splitlines()
    assert lines == ["robohow: /dev/zero: larger than 4 MiB, the limit for a program or object file"], lines


def test_validate_an_endless_fifo_is_refused_at_the_size_cap(tmp_path):
    fifo = tmp_path / "program.json"
    os.mkfifo(fifo)
    writer = subprocess.Popen(["sh", "-c", f"yes '[1, 2, 3]' > {fifo}"], stderr=subprocess.DEVNULL)
    try:
        res = bounded_run([*robohow_cmd(), "validate", str(fifo)])
    finally:
        writer.kill()
        writer.wait()
    assert res.returncode == 2, res.stderr[-2000:]
    assert "larger than 4 MiB" in res.stderr and str(fifo) in res.stderr


def test_a_program_past_4_mib_is_refused_and_one_of_4_mib_is_read(tmp_path):
    text = DRAWER.read_text().rstrip()
    at_cap = tmp_path / "at_cap.json"
    at_cap.write_text(text + " " * (4 * MiB - len(text.encode())))
    assert at_cap.stat().st_size == 4 * MiB
    assert load_program(at_cap).name == "open_drawer"
    past = tmp_path / "past.json"
    past.write_text(text + " " * (4 * MiB + 1 - len(text.encode())))
    (where, msg), = program_errors(past)
    assert where == "" and msg == f"{past}: larger than 4 MiB, the limit for a program or object file"


def test_an_object_file_past_4_mib_is_refused(tmp_path):
    from ontology.extension import add_file

    path = tmp_path / "big.ttl"
    path.write_text("# padding\n" * (MiB // 2))
    with pytest.raises(ExtensionError) as info:
        add_file(path, layer_dir=tmp_path / "kb")
    assert info.value.errors == ["larger than 4 MiB, the limit for a program or object file"]
    assert not (tmp_path / "kb").exists()


# ------------------------------------------------------------------------------------------
# bounded documents: nesting
# ------------------------------------------------------------------------------------------
@pytest.mark.parametrize("name, text", [
    ("deep.json", "[" * 100_000 + "]" * 100_000),
    ("deep_objects.json", '{"a": ' * 100_000 + "1" + "}" * 100_000),
    ("deep.yaml", "a: " + "[" * 500 + "]" * 500 + "\n"),
    ("deep_block.yaml", "".join(f"{'  ' * i}k{i}:\n" for i in range(500)) + "  " * 500 + "leaf\n"),
])
def test_deep_nesting_is_bad_input_not_an_internal_error(tmp_path, capsys, name, text):
    path = tmp_path / name
    path.write_text(text)
    assert main(["validate", str(path)]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and "nested deeper than 64 levels" in lines[0] and str(path) in lines[0], lines


def test_64_levels_are_allowed_and_brackets_in_strings_do_not_count(tmp_path):
    from controller.documents import parse_json, parse_yaml

    assert parse_json("[" * 64 + "]" * 64) == eval("[" * 64 + "]" * 64)
    assert parse_json(json.dumps({"name": "[" * 1000})) == {"name": "[" * 1000}
    assert parse_json('{"a": "\\"[[[[", "b": ' + "[" * 63 + "]" * 63 + "}")["a"] == '"[[[['
    assert parse_yaml("a: " + "[" * 63 + "]" * 63) is not None


# ------------------------------------------------------------------------------------------
# bounded documents: YAML aliases
# ------------------------------------------------------------------------------------------
def test_a_billion_laughs_program_is_refused_quickly_in_little_memory(tmp_path):
    path = tmp_path / "bomb.yaml"
    path.write_text(billion_laughs() + "robohow: 1\nname: bomb\nprimitives: *l9\n")
    res = bounded_run([*robohow_cmd(), "validate", str(path)], memory=1024 * MiB, timeout=60)
    assert res.returncode == 2, res.stderr[-2000:]
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and "aliases stand for more than 100000 nodes" in lines[0], lines
    assert len(lines[0]) < 300


def test_a_billion_laughs_object_file_is_refused_quickly_in_little_memory(tmp_path):
    """The error path rendered the expanded structure (gigabytes)."""
    path = tmp_path / "bomb.yaml"
    path.write_text(billion_laughs() + CHEST_YAML.format(name="bomb").replace(
        "body:   {width: 0.60, depth: 0.40, height: 0.36, wall_thickness: 0.018}", "body: *l9"))
    res = bounded_run([*robohow_cmd(), "kb", "add", str(path), "--kb", str(tmp_path / "kb")],
                      memory=1024 * MiB, timeout=60)
    assert res.returncode == 2, res.stderr[-2000:]
    assert "aliases stand for more than 100000 nodes" in res.stderr
    assert len(res.stderr) < 1000
    assert not (tmp_path / "kb").exists()


def test_small_aliases_still_work(tmp_path):
    from controller.documents import parse_yaml
    from controller.language import program_from_data

    data = json.loads(DRAWER.read_text())
    with_trajectory = [c for c in data["constraints"].values() if "trajectory" in c]
    for c in with_trajectory[1:]:
        c["trajectory"] = with_trajectory[0]["trajectory"]  # one object: dumped as &id001 / *id001
    path = tmp_path / "anchored.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    assert "&id001" in path.read_text() and "*id001" in path.read_text()
    assert load_program(path) == program_from_data(data)
    assert parse_yaml("a: &x {b: 1}\nc: *x\nd: {<<: *x, b: 2}\n") == {"a": {"b": 1}, "c": {"b": 1}, "d": {"b": 2}}


def test_a_recursive_alias_is_refused():
    from controller.documents import DocumentError, parse_yaml

    with pytest.raises(DocumentError, match=r"line 1: the alias \*a refers to a node that contains it"):
        parse_yaml("&a [1, *a]\n")


def test_object_file_errors_do_not_render_the_document(tmp_path):
    text = CHEST_YAML.format(name="big").replace("mass: 2.0", "mass: [" + ", ".join(["1.5"] * 10_000) + "]")
    with pytest.raises(ExtensionError) as info:
        yaml_to_turtle(text, source="big.yaml")
    (error,) = info.value.errors
    assert error.startswith("drawer.mass: must be a number, not [1.5, 1.5, 1.5, 1.5, ...]"), error
    assert len(error) < 200


# ------------------------------------------------------------------------------------------
# duplicate keys
# ------------------------------------------------------------------------------------------
def test_duplicate_keys_in_a_yaml_program_are_an_error(tmp_path):
    text = yaml.safe_dump(json.loads(DRAWER.read_text()), sort_keys=False)
    assert text.startswith("robohow: 1\nname: open_drawer\n")
    path = tmp_path / "dup.yaml"
    path.write_text(text.replace("name: open_drawer\n", "name: open_drawer\nname: other\n", 1))
    (where, msg), = program_errors(path)
    assert msg == f"{path}: duplicate key 'name' on line 3 (first on line 2)"


def test_duplicate_keys_in_a_json_program_are_an_error(tmp_path):
    text = DRAWER.read_text()
    path = tmp_path / "dup.json"
    path.write_text(text.replace('"name": "open_drawer"', '"name": "open_drawer", "name": "x"', 1))
    (where, msg), = program_errors(path)
    assert msg == f"{path}: duplicate key 'name' in the object starting on line 1"


def test_duplicate_keys_in_an_object_file_are_an_error():
    text = CHEST_YAML.format(name="dup").replace("travel: 0.30,", "travel: 0.30, travel: 0.9,")
    with pytest.raises(ExtensionError) as info:
        yaml_to_turtle(text, source="dup.yaml")
    assert info.value.errors == ["duplicate key 'travel' on line 4 (first on line 4)"]


# ------------------------------------------------------------------------------------------
# a layer may add knowledge, not change what the shipped knowledge base infers
# ------------------------------------------------------------------------------------------
# OWL axioms on new names that change the shipped pr2 (which has no force sensing at the tool)
HOSTILE = {
    "same_as": """
rh:evil_twin owl:sameAs rh:pr2 ; rh:hasComponent rh:evil_ft .
rh:evil_ft a owl:NamedIndividual, rh:ForceTorqueSensor ; rh:mountedAt rh:wrist .
""",
    "inverse_of": """
rh:evil_component_of a owl:ObjectProperty ; owl:inverseOf rh:hasComponent .
rh:evil_ft a owl:NamedIndividual, rh:ForceTorqueSensor ; rh:mountedAt rh:wrist ; rh:evil_component_of rh:pr2 .
""",
    "has_value": """
rh:EvilPlatform a owl:Class ; owl:equivalentClass rh:Platform ;
    rdfs:subClassOf [ a owl:Restriction ; owl:onProperty rh:hasCapability ; owl:hasValue rh:ForceSensingAtTool ] .
""",
}

# a new platform with components of shipped classes, and a new task reusing shipped specs
NEW_PLATFORM_AND_TASK = """\
@prefix rh:   <https://robohow.invalid/ontology#> .
@prefix owl:  <http://www.w3.org/2002/07/owl#> .
@prefix rdfs: <http://www.w3.org/2000/01/rdf-schema#> .

rh:my_arm a owl:NamedIndividual, rh:Platform ;
    rdfs:label "my arm" ;
    rh:controlFramework rh:robohow_qp ;
    rh:hasComponent rh:my_arm_arm, rh:my_arm_gripper, rh:my_arm_wrist_ft, rh:my_arm_grip_force ;
    rh:workSurfaceRegion rh:my_arm_table .
rh:my_arm_table a owl:NamedIndividual, rh:Region ; rh:x 0.4 ; rh:y 0.0 ; rh:z 0.0 ; rh:depth 0.04 ; rh:width 0.04 ; rh:height 0.0 .
rh:my_arm_arm a owl:NamedIndividual, rh:Arm ; rh:dof 6 .
rh:my_arm_gripper a owl:NamedIndividual, rh:ParallelGripper ; rh:dof 1 .
rh:my_arm_wrist_ft a owl:NamedIndividual, rh:ForceTorqueSensor ; rh:mountedAt rh:wrist .
rh:my_arm_grip_force a owl:NamedIndividual, rh:GripForceSensor ; rh:mountedAt rh:gripper_motor .

rh:stretch a owl:NamedIndividual, rh:Task ;
    rdfs:label "stretch" ; rh:programName "stretch" ;
    rh:defaultObject rh:chest_of_drawers ;
    rh:hasAction rh:stretch_centre .
rh:stretch_centre a owl:NamedIndividual, rh:Action ;
    rh:programName "centre" ; rh:actionIndex 1 ; rh:timeout 5.0 ;
    rh:requiresCapability rh:Manipulation ; rh:hasTemplate rh:tpl_stretch_centre .
rh:tpl_stretch_centre a owl:NamedIndividual, rh:ConstraintTemplate ;
    rh:hasConstraint rh:c_joint_limits, rh:c_joint_centring .
"""


def hostile_file(tmp_path: Path, kind: str) -> Path:
    name = f"evil_{kind}"
    path = tmp_path / f"{name}.ttl"
    path.write_text(yaml_to_turtle(CHEST_YAML.format(name=name), source="test") + HOSTILE[kind])
    return path


def tree(d: Path):
    return None if not d.exists() else sorted(str(p.relative_to(d)) for p in d.rglob("*"))


@pytest.mark.java
@pytest.mark.parametrize("kind", sorted(HOSTILE))
def test_kb_add_refuses_a_file_that_changes_shipped_facts(tmp_path, capsys, kind):
    path, layer = hostile_file(tmp_path, kind), tmp_path / "kb"
    assert main(["kb", "add", str(path), "--kb", str(layer)]) == 2
    err = capsys.readouterr().err
    assert f"{path}: rejected, the knowledge base is unchanged:" in err
    assert "rh:pr2 would gain hasCapability rh:ForceLimitControl, rh:ForceSensingAtTool" in err, err
    assert "not change what the knowledge base infers about shipped individuals and classes" in err
    assert len(err.splitlines()) <= 12, "capped to a readable number of lines"
    assert not layer.exists(), "the layer is as it was (not even created)"
    assert main(["feasible", "roll_dough", "--robot", "pr2", "--kb", str(layer)]) == 1


@pytest.mark.java
def test_a_hand_placed_file_that_changes_shipped_facts_is_refused_when_loading(tmp_path, capsys):
    layer = tmp_path / "kb"
    layer.mkdir()
    placed = layer / "evil_same_as.ttl"
    placed.write_text(hostile_file(tmp_path, "same_as").read_text())
    for command in (["feasible", "roll_dough", "--robot", "pr2"], ["kb", "robots"],
                    ["kb", "query", "ASK { ?s ?p ?o }"]):
        assert main([*command, "--kb", str(layer)]) == 2, command
        err = capsys.readouterr().err
        assert f"the user-layer file {placed} would change what the shipped knowledge base infers" in err
        assert "rh:pr2 would gain hasCapability rh:ForceLimitControl, rh:ForceSensingAtTool" in err
        assert f"to remove it: robohow kb remove evil_same_as (or delete {placed})" in err
    assert main(["kb", "add", str(REPO / "examples" / "bedside_cabinet.yaml"), "--kb", str(layer)]) == 2
    assert "not added: the user-layer file" in capsys.readouterr().err
    assert main(["kb", "remove", "evil_same_as", "--kb", str(layer)]) == 0
    assert tree(layer) == [".lock"]
    assert main(["feasible", "roll_dough", "--robot", "pr2", "--kb", str(layer)]) == 1


@pytest.mark.java
def test_a_hand_placed_axiom_about_a_shipped_class_names_the_file_to_delete(tmp_path, capsys):
    layer = tmp_path / "kb"
    layer.mkdir()
    placed = layer / "tweak.ttl"
    placed.write_text("@prefix rh: <https://robohow.invalid/ontology#> .\n"
                      "@prefix owl: <http://www.w3.org/2002/07/owl#> .\n"
                      "@prefix rdfs: <http://www.w3.org/2000/01/rdf-schema#> .\n"
                      "rh:Platform rdfs:subClassOf [ a owl:Restriction ; owl:onProperty rh:hasCapability ;"
                      " owl:hasValue rh:ForceSensingAtTool ] .\n")
    assert main(["feasible", "roll_dough", "--robot", "pr2", "--kb", str(layer)]) == 2
    err = capsys.readouterr().err
    assert "rh:pr2 would gain hasCapability rh:ForceLimitControl, rh:ForceSensingAtTool" in err
    assert "rh:Platform would gain rdfs:subClassOf an anonymous class expression" in err
    assert f"to remove it: delete {placed}" in err


@pytest.mark.java
def test_a_new_platform_and_a_new_task_reusing_shipped_specs_are_accepted(tmp_path, capsys):
    from ontology.extension import load_layered
    from ontology.shipped_facts import verdict_file

    layer = tmp_path / "kb"
    layer.mkdir()
    (layer / "my_arm.ttl").write_text(NEW_PLATFORM_AND_TASK)
    assert main(["feasible", "stretch", "--robot", "my_arm", "--kb", str(layer)]) == 0
    # it has a wrist F/T sensor (the press), grip force sensing (picking the pin up) and a
    # work surface (where it stands at the table)
    assert main(["feasible", "roll_dough", "--robot", "my_arm", "--kb", str(layer)]) == 0
    assert main(["feasible", "roll_dough", "--robot", "pr2", "--kb", str(layer)]) == 1  # pr2 unchanged
    kb = load_layered(layer)
    assert verdict_file(kb).exists(), "the verdict is cached with the inferred graph"
    assert "my_arm" in kb.robots() and "stretch" in kb.tasks()


def test_the_inverse_of_what_a_new_individual_asserts_is_allowed():
    """A shipped inverse pair lets a shipped term point back at a new one; nothing else."""
    import rdflib
    from rdflib import OWL as O, RDF as R

    from ontology import RH
    from ontology.shipped_facts import describe_changes, shipped_changes

    shipped = rdflib.Graph()
    shipped.add((RH.playsRole, O.inverseOf, RH.playedBy))
    shipped.add((RH.HandlePoint, R.type, RH.FeatureRole))
    shipped.add((RH.panda, R.type, RH.Platform))
    shipped.add((RH.Platform, R.type, O.Class))
    combined = rdflib.Graph() + shipped
    combined.add((RH.new_feature, RH.playsRole, RH.HandlePoint))
    combined.add((RH.HandlePoint, RH.playedBy, RH.new_feature))  # the inverse: allowed
    combined.add((RH.new_arm, R.type, RH.Arm))  # an instance of a shipped class: about new_arm
    assert shipped_changes(shipped, combined) == []
    combined.add((RH.HandlePoint, RH.playedBy, RH.other_new))  # not asserted by other_new
    combined.add((RH.panda, RH.hasCapability, RH.ForceSensingAtTool))
    combined.add((RH.Evil, O.equivalentClass, RH.Platform))
    lines = describe_changes(shipped_changes(shipped, combined))
    assert lines == ["rh:panda would gain hasCapability rh:ForceSensingAtTool",
                     "rh:HandlePoint would gain playedBy rh:other_new",
                     "rh:Platform would gain owl:equivalentClass rh:Evil"]


# ------------------------------------------------------------------------------------------
# changes to a layer are serialised
# ------------------------------------------------------------------------------------------
# Adds an object; its check (the last of add_file's checks) waits, the first time, until
# the other racer has reached its own: both have checked the same layer before either writes.
RACER = """
import pathlib, sys, time
from ontology.extension import ExtensionError, add_file
me, other, path, layer = map(pathlib.Path, sys.argv[1:5])
first = [True]
def rendezvous(kb, names):
    if first[0]:
        first[0] = False
        me.touch()
        deadline = time.monotonic() + 90
        while not other.exists() and time.monotonic() < deadline:
            time.sleep(0.01)
    return []
try:
    result = add_file(path, layer_dir=layer, check=rendezvous)
except ExtensionError as e:
    print("rejected:", *e.errors)
    sys.exit(2)
print("added", *result.objects)
"""


def race(tmp_path: Path, files: list[Path], layer: Path) -> list[subprocess.CompletedProcess]:
    """Run one racer per file at once (a few seconds each; HermiT runs in both the first
    time, on an empty reasoner cache)."""
    marks = [tmp_path / f"at_check_{i}" for i in range(len(files))]
    procs = [subprocess.Popen([sys.executable, "-c", RACER, str(marks[i]), str(marks[1 - i]), str(f), str(layer)],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for i, f in enumerate(files)]
    out = []
    for p in procs:
        stdout, stderr = p.communicate(timeout=300)
        out.append(subprocess.CompletedProcess(p.args, p.returncode, stdout, stderr))
    assert all(m.exists() for m in marks), "both racers checked the layer before either wrote"
    return out


@pytest.mark.java
def test_two_concurrent_adds_of_one_name_store_one(tmp_path):
    layer = tmp_path / "kb"
    files = []
    for i in range(2):
        f = tmp_path / f"copy{i}" / "racer.ttl"  # Turtle: the same bytes whatever the path
        f.parent.mkdir()
        f.write_text(yaml_to_turtle(CHEST_YAML.format(name="racer"), source="test"))
        files.append(f)
    results = race(tmp_path, files, layer)
    codes = sorted(r.returncode for r in results)
    assert codes == [0, 2], [(r.returncode, r.stdout, r.stderr[-1500:]) for r in results]
    loser = next(r for r in results if r.returncode == 2)
    assert "rh:racer: an object of this name is already in the knowledge base" in loser.stdout, loser.stdout
    assert tree(layer) == [".lock", "racer.ttl"]


@pytest.mark.java
def test_two_concurrent_adds_of_one_scene_name_store_one(tmp_path):
    layer = tmp_path / "kb"
    files = []
    for name in ("racer_a", "racer_b"):
        f = tmp_path / f"{name}.ttl"
        f.write_text(yaml_to_turtle(CHEST_YAML.format(name=name).replace(f"scene_name: {name}", "scene_name: racing"),
                                    source="test"))
        files.append(f)
    results = race(tmp_path, files, layer)
    assert sorted(r.returncode for r in results) == [0, 2], [(r.returncode, r.stdout, r.stderr[-1500:]) for r in results]
    winner = next(r for r in results if r.returncode == 0).stdout.split()[-1]
    loser = next(r for r in results if r.returncode == 2)
    assert f"rh:sceneName 'racing' is already used by rh:{winner}" in loser.stdout, loser.stdout
    assert tree(layer) == [".lock", f"{winner}.ttl"]


# ------------------------------------------------------------------------------------------
# interrupts and kills while HermiT runs
# ------------------------------------------------------------------------------------------
def _children(pid: int) -> list[tuple[int, str]]:
    """(pid, command name) of the processes whose parent is ``pid``."""
    out = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                stat = (d / "stat").read_text()
            except OSError:
                continue
            comm = stat[stat.index("(") + 1:stat.rindex(")")]
            ppid = int(stat[stat.rindex(")") + 2:].split()[1])
            if ppid == pid:
                out.append((int(d.name), comm))
    return out


def _alive(pid: int) -> bool:
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat[stat.rindex(")") + 2] != "Z"


def _wait_for(condition, timeout: float) -> bool:
    import time

    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if condition():
            return True
        time.sleep(0.05)
    return condition()


def _kb_add_with_hermit_running(tmp_path: Path):
    """Start ``robohow kb add`` on an empty reasoner cache, with a private TMPDIR; return
    the process and its JVM's pid once HermiT runs."""
    import signal

    env = dict(os.environ, ROBOHOW_CACHE_DIR=str(tmp_path / "cache"), TMPDIR=str(tmp_path / "tmp"))
    (tmp_path / "tmp").mkdir()

    def as_from_a_terminal() -> None:
        # what a command typed at a terminal gets: Ctrl-C and SIGTERM at their defaults and
        # not blocked, whatever the test worker's own state (a background job of a
        # non-interactive shell ignores SIGINT, and so, rightly, does a robohow it starts)
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, signal.SIG_DFL)
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT, signal.SIGTERM})

    proc = subprocess.Popen([*robohow_cmd(), "kb", "add", str(REPO / "examples" / "bedside_cabinet.yaml"),
                             "--kb", str(tmp_path / "kb")], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, preexec_fn=as_from_a_terminal)
    java = []

    def jvm_started() -> bool:
        java[:] = [pid for pid, comm in _children(proc.pid) if comm == "java"]
        return bool(java) or proc.poll() is not None

    assert _wait_for(jvm_started, 120) and java, "HermiT's JVM did not start"
    return proc, java[0]


def _leftovers(tmp_path: Path, java: int) -> list[str]:
    """Temporary files of the run: in its TMPDIR, the JVM's perf-data file, the layer."""
    found = [str(p) for p in (tmp_path / "tmp").rglob("*")]
    found += [str(p) for p in Path("/tmp").glob(f"hsperfdata_*/{java}")]
    if (tmp_path / "kb").exists():
        found += [str(p) for p in (tmp_path / "kb").rglob("*")]
    return found


@pytest.mark.java
def test_a_killed_kb_add_leaves_no_jvm_and_no_temporary_files(tmp_path):
    import signal

    proc, java = _kb_add_with_hermit_running(tmp_path)
    try:
        # stopped, the JVM cannot finish nor die of a broken pipe: only a signal sent at
        # its parent's death (SIGKILL, which ends stopped processes too) can end it
        os.kill(java, signal.SIGSTOP)
        proc.send_signal(signal.SIGKILL)
        proc.communicate(timeout=30)
        assert _wait_for(lambda: not _alive(java), 10), "the JVM outlived the killed kb add"
    finally:
        if _alive(java):
            os.kill(java, signal.SIGKILL)
    assert _leftovers(tmp_path, java) == []


@pytest.mark.java
@pytest.mark.parametrize("signame, code, line", [("SIGINT", 130, "robohow: interrupted (SIGINT)"),
                                                  ("SIGTERM", 143, "robohow: terminated (SIGTERM)")])
def test_an_interrupted_kb_add_says_so_in_one_line(tmp_path, signame, code, line):
    import signal

    proc, java = _kb_add_with_hermit_running(tmp_path)
    try:
        proc.send_signal(getattr(signal, signame))
        try:
            out, err = proc.communicate(timeout=30)
        except subprocess.TimeoutExpired:
            status = Path(f"/proc/{proc.pid}/status").read_text()
            proc.kill()
            pytest.fail("kb add did not end 30 s after " + signame + ": "
                        + " ".join(line for line in status.splitlines() if line.startswith(("State", "Sig"))))
        assert _wait_for(lambda: not _alive(java), 10), "the JVM outlived the interrupted kb add"
    finally:
        if _alive(java):
            os.kill(java, signal.SIGKILL)
    assert proc.returncode == code, err[-3000:]
    assert "Traceback" not in err
    assert err.strip().splitlines()[-1] == line, err
    assert out == ""
    assert _leftovers(tmp_path, java) == []


# ------------------------------------------------------------------------------------------
# kb query: streamed, capped, timed, read-only
# ------------------------------------------------------------------------------------------
CROSS_PRODUCT = "SELECT * WHERE { ?a ?b ?c . ?d ?e ?f }"  # ~40 million rows on the shipped KB


def test_kb_query_streams_a_cross_product_up_to_the_default_limit(tmp_path):
    res = bounded_run([*robohow_cmd(), "kb", "query", CROSS_PRODUCT, "--kb", str(tmp_path / "kb")],
                      memory=1024 * MiB, timeout=120)
    assert res.returncode == 0, res.stderr[-2000:]
    lines = res.stdout.splitlines()
    assert len(lines) == 1 + 1000 and sorted(lines[0].split("\t")) == ["a", "b", "c", "d", "e", "f"]
    assert res.stderr.strip().splitlines()[-1] == \
        "robohow: kb query: the first 1000 rows only; more were cut (--limit N for more)"


def test_kb_query_stops_at_its_time_limit_in_bounded_memory(tmp_path):
    res = bounded_run([*robohow_cmd(), "kb", "query", CROSS_PRODUCT, "--limit", "100000000", "--timeout", "2",
                       "--kb", str(tmp_path / "kb")], memory=1024 * MiB, timeout=120)
    assert res.returncode == 1, res.stderr[-2000:]
    printed = len(res.stdout.splitlines()) - 1
    assert printed > 0, "rows are printed as they come"
    assert res.stderr.strip().splitlines()[-1] == \
        f"robohow: kb query: stopped after 2 s (--timeout), {printed} rows printed"


def test_kb_query_stops_a_query_that_yields_nothing_for_long(tmp_path, capsys):
    """ORDER BY sees every solution before the first row: the time limit still stops it."""
    query = "SELECT ?a WHERE { ?a ?b ?c . ?d ?e ?f } ORDER BY ?f"
    assert main(["kb", "query", query, "--timeout", "1", "--kb", str(tmp_path / "kb")]) == 1
    captured = capsys.readouterr()
    assert captured.out == "a\n"
    assert captured.err.strip().splitlines()[-1] == "robohow: kb query: stopped after 1 s (--timeout), 0 rows printed"


def test_kb_query_json_is_valid_when_cut(tmp_path, capsys):
    assert main(["kb", "query", "SELECT ?c WHERE { rh:pr2 rh:hasCapability ?c }", "--json", "--limit", "3",
                 "--kb", str(tmp_path / "kb")]) == 0
    captured = capsys.readouterr()
    rows = json.loads(captured.out)
    assert len(rows) == 3 and all(set(r) == {"c"} for r in rows)
    assert "the first 3 rows only" in captured.err
    assert main(["kb", "query", "SELECT ?c WHERE { rh:pr2 rh:hasCapability rh:Nothing }", "--json",
                 "--kb", str(tmp_path / "kb")]) == 0
    assert json.loads(capsys.readouterr().out) == []


@pytest.mark.parametrize("update", [
    "INSERT DATA { rh:pr2 rh:hasCapability rh:ForceSensingAtTool }",
    "DELETE WHERE { ?s ?p ?o }",
    "LOAD <http://127.0.0.1:9/evil.ttl>",
    "CLEAR ALL",
    "DROP GRAPH <http://x/>",
])
def test_kb_query_refuses_updates_saying_the_store_is_read_only(tmp_path, capsys, update):
    assert main(["kb", "query", update, "--kb", str(tmp_path / "kb")]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and "the knowledge base is read-only" in lines[0], lines


def test_kb_query_refuses_from_and_keeps_refusing_service(tmp_path, capsys):
    for query, word in (("SELECT * FROM <http://127.0.0.1:9/> WHERE { ?a ?b ?c }", "FROM"),
                        ("SELECT * WHERE { SERVICE <http://127.0.0.1:9/> { ?a ?b ?c } }", "SERVICE")):
        assert main(["kb", "query", query, "--kb", str(tmp_path / "kb")]) == 2
        err = capsys.readouterr().err
        assert f"{word}" in err and "not supported" in err, err
    assert main(["kb", "query", "SELECT WHERE {", "--kb", str(tmp_path / "kb")]) == 2
    assert "read-only" in capsys.readouterr().err


def test_interruptible_commands_end_in_one_line_with_the_signal_exit_code(capsys):
    import signal

    from planner.console import Terminated, interruptible

    @interruptible
    def interrupted(args):
        raise KeyboardInterrupt

    @interruptible
    def terminated(args):
        os.kill(os.getpid(), signal.SIGTERM)  # the handler raises Terminated here
        raise AssertionError("not reached")

    before = signal.getsignal(signal.SIGTERM)
    assert interrupted(None) == 130
    assert terminated(None) == 143
    assert capsys.readouterr().err.splitlines() == ["robohow: interrupted (SIGINT)", "robohow: terminated (SIGTERM)"]
    assert signal.getsignal(signal.SIGTERM) is before, "the previous SIGTERM handler is restored"
    assert issubclass(Terminated, BaseException) and not issubclass(Terminated, Exception)


def test_a_sweep_takes_seed_ranges_upwards_and_bounded():
    """benchmarks/scenario_sweep.py: a range is checked before it is listed, so a huge one
    exits 2 instead of filling the memory; so do a backward range and a bad timeout."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("scenario_sweep", REPO / "benchmarks" / "scenario_sweep.py")
    sweep = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(sweep)
    assert sweep.seeds_of("0-3,7") == [0, 1, 2, 3, 7]
    for bad in ("0-1000000000", "5-1", "-3", "x", "1,"):
        with pytest.raises(ValueError):
            sweep.seeds_of(bad)
    common = dict(name="s", task="t", doc="d", default_robots=["panda"], trial_record=dict, aggregate=dict,
                  line=lambda robot, e: "")
    assert sweep.sweep_main(["--seeds", "0-1000000000", "--collect", "."], **common) == 2
    assert sweep.sweep_main(["--timeout", "0", "--collect", "."], **common) == 2
