"""What a run's summary says beyond what every run has, by the kind of its object.

A scene kind (``sim.scene``, registered by knowledge-base class) builds and publishes; what
its runs mean (a dough's rolls against the camera's looks, the press force's tracking) is
read from the run's trace and records by a report here, registered by the same class, so
that ``robohow run`` and a campaign that runs trials through the runner name no object kind.
"""
from __future__ import annotations

import importlib
from typing import Sequence

__all__ = ["REPORTS", "run_reports", "trial_metrics"]

#: knowledge-base class of a scene kind -> module with ``run_report(program, result) -> dict``
#: and, optionally, ``trial_metrics(summary) -> dict`` (the numbers a campaign aggregates)
REPORTS = {"Dough": "planner.dough_report"}


def _report_modules(kinds: Sequence):
    """The report modules of the run's object kinds (``kinds``: its plan's, its own object's
    first), in that order."""
    for kind in kinds:
        module = REPORTS.get(getattr(kind, "kb_class", ""))
        if module is not None:
            yield importlib.import_module(module)


def run_reports(kinds: Sequence, program, result) -> dict:
    """The entries of the reports of the run's object kinds, merged in their order."""
    out: dict = {}
    for module in _report_modules(kinds):
        out.update(module.run_report(program, result))
    return out


def trial_metrics(kinds: Sequence, summary: dict) -> dict:
    """The numbers a campaign aggregates of one run (``summary``: its summary.json), beyond
    the times and verdicts every run has: the force tracking error where a force is
    regulated (``force_rms_fraction``, the largest over the run's force constraints), the
    final pose estimate's error where perception estimated one (``localisation_mm``,
    ``localisation_deg``), then what the reports of the run's object kinds add."""
    out: dict = {}
    tracking = [t.get("regulated", t).get("rms_error_fraction") for t in (summary.get("force_tracking") or {}).values()]
    tracking = [x for x in tracking if x is not None]
    if tracking:
        out["force_rms_fraction"] = max(tracking)
    for record in (summary.get("sensing") or {}).values():
        final = record.get("final_estimate") if isinstance(record, dict) else None
        if final and final.get("position_error_m") is not None:
            fused = final.get("estimate_error_m") is not None  # the estimate acted on, fused over views
            out["localisation_mm"] = round(1000 * final["estimate_error_m" if fused else "position_error_m"], 2)
            out["localisation_deg"] = final["estimate_angle_error_deg" if fused else "angle_error_deg"]
            break
    for module in _report_modules(kinds):
        if hasattr(module, "trial_metrics"):
            out.update(module.trial_metrics(summary))
    return out
