"""Recorders of a run: what the run loop hands each control step to (planner/runner.py).

:class:`TraceRecorder` keeps the rows of ``trace.csv``: time, state, the value of every
expression of the program, every monitored value, every constraint's set-point, the force
along force-regulated constraints, the values the sources publish, the QP residuals and
what the sources record against the simulation's truth (``truth.*``: a pose estimate's
error).
:class:`SlackRecorder` keeps each constraint's largest QP slack (how far the solution was
from meeting it) and where that was.  :class:`VideoRecorder` keeps frames for ``run.gif``.
None is part of the loop: a run without video has no video recorder.
"""
from __future__ import annotations

import math

import numpy as np

from controller.language import FORCE_BEHAVIOURS, JointExpression, Program

__all__ = ["TraceRecorder", "SlackRecorder", "VideoRecorder"]


class TraceRecorder:
    def __init__(self):
        self.header: list[str] = []
        self.rows: list[list] = []

    def start(self, controller, program: Program, external: dict) -> None:
        self.program = program
        self.controller = controller
        self.exprs = [n for n, e in program.expressions.items()
                      if not (isinstance(e, JointExpression) and e.joint == "*")]
        self.monitors = list(program.monitors)
        star = {c for c, spec in program.constraints.items()
                if isinstance(program.expressions[spec.expression], JointExpression)
                and program.expressions[spec.expression].joint == "*"}
        self.constraints = [c for c in program.constraints if c not in star]
        self.forces = [c for c, spec in program.constraints.items() if spec.behaviour in FORCE_BEHAVIOURS and c not in star]
        self.published = sorted(k for k in external if k != "state_time")
        self.runtime = {name: controller.monitor_runtime(name) for name in self.monitors}
        self.header = (["t", "state"] + self.exprs + [f"monitor.{m}" for m in self.monitors]
                       + [f"setpoint.{c}" for c in self.constraints] + [f"force.{c}" for c in self.forces]
                       + [f"scene.{k}" for k in self.published] + ["qp.primary_residual", "qp.auxiliary_residual"])
        self.diagnostics: list[str] | None = None  # the sources' truth columns, from the first step

    def record(self, step) -> None:
        c, program, external = self.controller, self.program, step.external
        row = [round(step.t, 6), step.state]
        row.extend(c.expression_values(self.exprs))
        row.extend(c.monitored_value(self.runtime[name], external) for name in self.monitors)
        row.extend(c.last_setpoints.get(name, math.nan) for name in self.constraints)
        task = program.tasks[step.machine.task] if not step.finished else None
        active = set(task.primary + task.safety + task.auxiliary) if task else set()
        row.extend(c.expression_force(program.constraints[name].expression) if name in active else math.nan
                   for name in self.forces)
        row.extend(external.get(k, math.nan) for k in self.published)
        residuals = step.result.residuals if step.result is not None else {}
        row.extend((residuals.get("primary", math.nan), residuals.get("auxiliary", math.nan)))
        if self.diagnostics is None:
            self.diagnostics = sorted(step.diagnostics)
            self.header += [f"truth.{k}" for k in self.diagnostics]
        row.extend(step.diagnostics.get(k, math.nan) for k in self.diagnostics)
        self.rows.append(row)


class SlackRecorder:
    """Each constraint's largest |slack| over the run, with the state and time it was in.

    The QP's slack on a row is what its solution leaves of the row's demand (the rate the
    constraint asks for, in its units per second): 0 where it is met.  Per task the largest
    values are kept as arrays (a row's place in its level is fixed while its task runs),
    named from the task's rows when it starts and folded into the run's when it ends, so
    that a step costs a few array operations.
    """

    def __init__(self):
        self.largest: dict[str, dict] = {}  # constraint -> {"slack", "level", "state", "t"}
        self._task = None
        self._levels: dict[str, tuple] = {}  # level -> (largest |slack| per row, state, t per row, names)

    def start(self, controller, program, external) -> None:
        self.controller = controller

    def record(self, step) -> None:
        result = step.result
        if result is None or step.finished:
            return
        task = step.machine.task
        if task != self._task:
            self._fold()
            self._task = task
        for level, slack in zip(result.slack_levels, result.slacks):
            size = np.abs(slack)
            kept = self._levels.get(level)
            if kept is None or kept[0].shape != size.shape:
                self._fold_level(level)
                names = self.controller.level_rows(level)[0]  # named now: the task is the one solved
                if len(names) != size.size:
                    names = [f"{level}[{i}]" for i in range(size.size)]
                self._levels[level] = (size.copy(), [step.state] * size.size, np.full(size.size, step.t), names)
                continue
            bigger = size > kept[0]
            if bigger.any():
                kept[0][bigger] = size[bigger]
                kept[2][bigger] = step.t
                for i in np.flatnonzero(bigger):
                    kept[1][i] = step.state

    def finish(self) -> dict[str, dict]:
        self._fold()
        return dict(sorted(self.largest.items(), key=lambda kv: -kv[1]["slack"]))

    def _fold(self) -> None:
        for level in list(self._levels):
            self._fold_level(level)

    def _fold_level(self, level: str) -> None:
        kept = self._levels.pop(level, None)
        if kept is None:
            return
        for name, value, state, t in zip(kept[3], kept[0], kept[1], kept[2]):
            if value > self.largest.get(name, {}).get("slack", -1.0):
                self.largest[name] = {"slack": round(float(value), 6), "level": level, "state": state,
                                      "t": round(float(t), 4)}


class VideoRecorder:
    """A frame every ``period`` seconds of simulated time, and the last one; at most
    :attr:`MAX_FRAMES` (a long run keeps every other frame and doubles the period, so memory
    stays bounded: 320x240 RGB is 230 kB a frame)."""

    MAX_FRAMES = 600

    def __init__(self, scene, period: float = 0.1):
        self.scene, self.period = scene, period
        self.frames: list[np.ndarray] = []
        self._next = 0.0

    def start(self, controller, program, external) -> None:
        self._next = 0.0

    def record(self, step) -> None:
        if step.t + 1e-9 >= self._next:
            self.frames.append(self.scene.render())
            self._next += self.period
            if len(self.frames) >= self.MAX_FRAMES:
                self.frames = self.frames[::2]
                self.period *= 2.0

    def finish(self) -> list[np.ndarray]:
        self.frames.append(self.scene.render())
        return self.frames
