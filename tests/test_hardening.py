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
    from ontology.extension import add_object

    path = tmp_path / "big.ttl"
    path.write_text("# padding\n" * (MiB // 2))
    with pytest.raises(ExtensionError) as info:
        add_object(path, layer_dir=tmp_path / "kb")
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
