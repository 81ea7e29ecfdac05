"""What summary.json says of a run that rolled a dough: one record per roll, and how well
the press force followed its set-point.

A *roll* is one round of the program (issue #9): from one look at the dough to the next
one, the strokes of the pin between them (``sim.dough_scene`` records every time the pin
came down and pressed: its strokes' directions, the volume moved, the model's force).  Its
record pairs them with the camera's measurement after the round and the model's true
outline at that moment (``perception.dough_source``), and the press force's set-point.

The force tracking error is the RMS of the measured force along the press (the controller's
``force.<constraint>`` column) minus its set-point, over the control steps of the states
that roll (their task presses and moves along: a ``physical_interaction`` and a
``move_toward`` constraint) while the pin is on the dough (the model's force is positive:
``scene.<dough>/rolling_force``); as a fraction of the set-point too.  It is also given over
the steps where the force is regulated (``regulated``): those where no position limit of the
rolling task's own (a geometric expression: the pin's guide over the dough) is within
``AT_LIMIT`` of its bound.  Where the dough is too thin for the pin, held at its guide, to
be pressed at the set-point, the limit holds the pin up and the force is what the dough
gives there, by design.
"""
from __future__ import annotations

import math
from typing import Optional

import numpy as np

__all__ = ["run_report", "trial_metrics", "rolls_record", "force_tracking", "AT_LIMIT"]

AT_LIMIT = 1e-3  #: [m or rad] a position limit this near its bound holds the motion


def run_report(program, result) -> dict:
    """What summary.json adds for a run that rolled a dough (``planner.reports``):
    ``force_tracking`` and ``rolls``, each when there is one."""
    out: dict = {}
    tracking = force_tracking(program, result.trace_header, result.trace)
    if tracking:
        out["force_tracking"] = tracking
    presses = [abs(c.force) for c in program.constraints.values() if c.behaviour == "physical_interaction"]
    rolls = rolls_record(result.sensing, presses[0] if presses else None)
    if rolls is not None:
        out["rolls"] = rolls
    return out


def trial_metrics(summary: dict) -> dict:
    """What a campaign aggregates of a dough run: ``rolls`` (rounds rolled),
    ``circularity`` (the model's, at the end) and ``circularity_camera`` (the last look's)."""
    out: dict = {}
    rolls = summary.get("rolls")
    if rolls is not None:
        out["rolls"] = len(rolls)
        measured = [r["measured"]["circularity"] for r in rolls if r.get("measured")]
        if measured:
            out["circularity_camera"] = measured[-1]
    for name, value in (summary.get("scene_values") or {}).items():
        if name.endswith("/circularity"):  # the dough's, as the simulation publishes it
            out["circularity"] = round(value, 4)
    return out


def _records(sensing: dict) -> tuple[Optional[dict], Optional[dict]]:
    body = next((v for v in sensing.get("simulation", {}).values() if isinstance(v, dict) and "rolls" in v), None)
    vision = next((v for v in sensing.values() if isinstance(v, dict) and "measured" in v and "log" in v), None)
    return body, vision


def rolls_record(sensing: dict, set_point: Optional[float]) -> Optional[list]:
    """One record per roll (module docstring), or None when the run rolled no dough."""
    body, vision = _records(sensing)
    if body is None or vision is None:
        return None
    looks = [r for r in vision["log"] if r.get("measured")]
    strokes = [r for r in body["rolls"] if r.get("t_end") is not None]
    out, i = [], 0
    previous = looks[0] if looks else None
    while i < len(strokes):
        after = next((r for r in looks if r["t"] >= strokes[i]["t_end"]), None)
        group = [s for s in strokes[i:] if after is None or s["t_end"] <= after["t"]]
        i += len(group)
        forces_mean = [s["mean_force_n"] for s in group]
        record = {"roll": len(out) + 1, "presses": len(group),
                  "directions_deg": [s.get("direction_deg", (s["stroke_directions_deg"] or [None])[0]) for s in group],
                  "displaced_cm3": round(sum(s["displaced_cm3"] for s in group), 3),
                  "mean_force_n": round(float(np.mean(forces_mean)), 3) if forces_mean else None,
                  "peak_force_n": max((s["peak_force_n"] for s in group), default=None),
                  "set_point_n": set_point,
                  "circularity_before": previous.get("circularity") if previous else None}
        if after is not None:
            record.update(measured={k: after.get(k) for k in ("major_m", "minor_m", "circularity", "orientation_deg")},
                          true=after.get("truth"), axis_error_m=after.get("axis_error_m"))
        out.append(record)
        previous = after
    return out


def _number(value) -> float:
    try:
        return float(value)
    except (TypeError, ValueError):  # a trace read back from trace.csv: '' for a value not measured
        return math.nan


def force_tracking(program, header: list, rows: list) -> dict:
    """The press force's tracking error per ``physical_interaction`` constraint (module
    docstring): set-point, RMS error [N], that over the set-point, the steps it is over."""
    from controller.language import GeometricExpression

    contact = next((i for i, h in enumerate(header) if h.startswith("scene.") and h.endswith("/rolling_force")), None)
    if contact is None:
        return {}
    state_col = header.index("state") if "state" in header else None
    rolling = {name for name, task in program.tasks.items()
               if {"move_toward", "physical_interaction"} <= {program.constraints[c].behaviour for c in task.primary}}
    rolling_states = {s for s, st in program.states.items() if st.task in rolling}
    # per rolling state: (column, lower, upper) of its task's own position limits on geometry
    limits = {}
    for s, st in program.states.items():
        if s in rolling_states:
            task = program.tasks[st.task]
            limits[s] = [(header.index(c.expression), c.lower, c.upper)
                         for c in map(program.constraints.get, task.safety + task.primary)
                         if c is not None and c.behaviour == "position_limit" and c.expression in header
                         and isinstance(program.expressions[c.expression], GeometricExpression)]

    def at_limit(row) -> bool:
        for col, lo, hi in limits.get(row[state_col], ()):
            y = _number(row[col])
            if (isinstance(lo, (int, float)) and y - lo < AT_LIMIT) or (isinstance(hi, (int, float)) and hi - y < AT_LIMIT):
                return True
        return False

    out = {}
    for name, c in program.constraints.items():
        if c.behaviour != "physical_interaction" or f"force.{name}" not in header or not c.force:
            continue
        fi, si = header.index(f"force.{name}"), header.index(f"setpoint.{name}")
        err, free = [], []
        for row in rows:
            if state_col is not None and row[state_col] not in rolling_states:
                continue
            f, sp, model = _number(row[fi]), _number(row[si]), _number(row[contact])
            if math.isfinite(f) and math.isfinite(sp) and model > 0.0:
                err.append(f - sp)
                free.append(state_col is None or not at_limit(row))
        if err:
            out[name] = {"set_point_n": float(c.force), **_rms(err, c.force),
                         "regulated": _rms([e for e, ok in zip(err, free) if ok], c.force)}
    return out


def _rms(err: list, set_point: float) -> dict:
    if not err:
        return {"rms_error_n": None, "rms_error_fraction": None, "steps": 0}
    rms = float(np.sqrt(np.mean(np.square(err))))
    return {"rms_error_n": round(rms, 3), "rms_error_fraction": round(rms / abs(float(set_point)), 4), "steps": len(err)}
