"""What a run's summary says beyond what every run has, by the kind of its object.

A scene kind (``sim.scene``, registered by knowledge-base class) builds and publishes; what
its runs mean (a dough's rolls against the camera's looks, the press force's tracking) is
read from the run's trace and records by a report here, registered by the same class, so
that ``robohow run`` and a campaign that runs trials through the runner name no object kind.
"""
from __future__ import annotations

import importlib
from typing import Sequence

__all__ = ["REPORTS", "run_reports"]

#: knowledge-base class of a scene kind -> module with ``run_report(program, result) -> dict``
REPORTS = {"Dough": "planner.dough_report"}


def run_reports(kinds: Sequence, program, result) -> dict:
    """The entries of the reports of the run's object kinds (``kinds``: its plan's, its own
    object's first), merged in that order."""
    out: dict = {}
    for kind in kinds:
        module = REPORTS.get(getattr(kind, "kb_class", ""))
        if module is not None:
            out.update(importlib.import_module(module).run_report(program, result))
    return out
