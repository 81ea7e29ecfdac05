"""Monitors (§6.2): predicates on a monitored value that raise an event when they hold.

An expression monitor watches the position (value), velocity (J q̇ + ẏ_ff) or force of an
expression; an external monitor watches a named value computed elsewhere: the time spent in
the current state, a value the simulation publishes (``chest/drawer_joint``), a measurement
from perception; a composite monitor (``all`` / ``any``) holds when all / any of the monitors
it lists hold.  A monitor is level-triggered: it raises its event at every control instant at
which its predicate holds; the state machine acts on the first one.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Iterable

DEFAULT_EQUAL_TOLERANCE = 1e-3  # [unit of the value] for EQUAL without a tolerance


@dataclass(frozen=True)
class Comparison:
    """One of EQUAL, LESS, GREATER, IN_INTERVAL, OUT_INTERVAL with its bounds."""

    kind: str
    lower: float | None = None
    upper: float | None = None
    value: float | None = None
    tolerance: float | None = None

    def holds(self, x: float) -> bool:
        if math.isnan(x):
            return False  # a value that is not measured satisfies nothing
        k = self.kind
        if k == "LESS":
            return x < self.upper
        if k == "GREATER":
            return x > self.lower
        if k == "IN_INTERVAL":
            return self.lower <= x <= self.upper
        if k == "OUT_INTERVAL":
            return x < self.lower or x > self.upper
        if k == "EQUAL":
            tol = DEFAULT_EQUAL_TOLERANCE if self.tolerance is None else self.tolerance
            return abs(x - self.value) <= tol
        raise ValueError(f"unknown comparison {k!r}")

    @staticmethod
    def of(spec) -> "Comparison":
        """From a language monitor (any object with comparison/lower/upper/value/tolerance)."""
        return Comparison(spec.comparison, spec.lower, spec.upper, spec.value, spec.tolerance)


@dataclass(frozen=True)
class MonitorRuntime:
    """A monitor of the active task: which value it reads and when it fires."""

    name: str
    event: str
    comparison: Comparison
    expression: str | None  # expression name, or None for an external monitor
    variable: str  # POS / VEL / FORCE, or the external value's name

    def check(self, value: float) -> str | None:
        return self.event if self.comparison.holds(value) else None


@dataclass(frozen=True)
class CompositeRuntime:
    """An ``all`` / ``any`` monitor: it holds when all / any of its members hold.

    Its monitored value is 1.0 when it holds and 0.0 when not (never NaN: a member whose
    value is not measured does not hold, as for any monitor).  ``combine`` takes the
    members' truth values lazily, so ``all`` stops at the first member that fails and
    ``any`` at the first that holds.
    """

    name: str
    event: str
    kind: str  # "all" or "any"
    members: tuple[MonitorRuntime | CompositeRuntime, ...]

    def combine(self, held: Iterable[bool]) -> bool:
        return _COMBINE[self.kind](held)

    def check(self, value: float) -> str | None:
        """The event if the monitored value (1.0 or 0.0) says that the composite holds."""
        return self.event if value == 1.0 else None


_COMBINE: dict[str, Callable[[Iterable[bool]], bool]] = {"all": all, "any": any}
