"""Tests of planner.outputs beyond what the end-to-end runs check: what the plot marks."""
from __future__ import annotations

import json
from pathlib import Path

import pytest

from controller.language import program_from_data
from planner.outputs import plot_expressions

DRAWER = Path(__file__).resolve().parent / "data" / "drawer_program.json"
pytest.importorskip("matplotlib")


def _banded(monkeypatch, program, tmp_path) -> set[str]:
    """The expressions that get the green 'monitored' band in expressions.png."""
    from matplotlib.axes import Axes

    drawn: list[tuple] = []
    plot = Axes.plot

    def recording(self, *args, **kwargs):
        drawn.append((kwargs.get("color"), kwargs.get("label")))
        return plot(self, *args, **kwargs)

    monkeypatch.setattr(Axes, "plot", recording)
    exprs = [n for n, e in program.expressions.items() if e.type != "joint"]
    header = ["t", "state"] + exprs
    rows = [[0.01 * k, "S.1"] + [0.1] * len(exprs) for k in range(5)]
    plot_expressions(tmp_path / "expressions.png", program, header, rows, [], "test")
    # each band is drawn just before its expression's labelled line
    return {label for (c, _), (_, label) in zip(drawn, drawn[1:]) if c == "limegreen"}


def test_expressions_monitored_through_a_composite_are_banded(monkeypatch, tmp_path):
    d = json.loads(DRAWER.read_text())
    d["monitors"]["aligned"] = {"type": "expression", "expression": "grasp_handle_misalignment",
                                "comparison": "GREATER", "lower": 3.13, "event": "aligned"}
    d["monitors"]["ready"] = {"type": "all", "monitors": ["at_handle", "aligned"], "event": "ready"}
    d["tasks"]["approach"]["monitors"] = ["ready"]
    d["states"]["S.1"]["transitions"] = {"ready": "S.2"}
    assert _banded(monkeypatch, program_from_data(d), tmp_path) == {"grasp_to_handle", "grasp_handle_misalignment"}
