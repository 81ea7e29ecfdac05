"""Trajectory generators: set-points y_d(t), ẏ_d(t) for a constraint (§7.3 of the paper).

A constant target makes a positioning constraint jump; a trapezoidal velocity profile moves
the set-point from the value at task start to the target with bounded velocity and
acceleration, which gives smooth motion and lets the designer resolve race conditions
between concurrent constraints (a slower approach than alignment, as in §7.4).
"""
from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class TrapezoidalProfile:
    """Rest-to-rest trapezoidal velocity profile from ``start`` to ``goal``.

    With D = |goal − start|, v = max_velocity, a = max_acceleration:
    if D ≥ v²/a the profile accelerates for t_a = v/a, cruises at v, decelerates for t_a;
    otherwise it is triangular with peak velocity √(aD).  Duration T = D/v + v/a
    (trapezoid) or 2√(D/a) (triangle).
    """

    start: float
    goal: float
    max_velocity: float  # [unit/s]
    max_acceleration: float  # [unit/s²]

    def __post_init__(self):
        if self.max_velocity <= 0 or self.max_acceleration <= 0:
            raise ValueError("max_velocity and max_acceleration must be positive")
        # the shape is sampled at every control step: computed once (the profile is frozen)
        object.__setattr__(self, "_shape", self._compute_shape())
        object.__setattr__(self, "_sign", 1.0 if self.goal >= self.start else -1.0)

    def _compute_shape(self) -> tuple[float, float, float]:
        """(peak velocity, acceleration time, cruise time)."""
        distance = abs(self.goal - self.start)
        v, a = self.max_velocity, self.max_acceleration
        if distance >= v * v / a:
            return v, v / a, distance / v - v / a
        peak = math.sqrt(a * distance)
        return peak, peak / a, 0.0

    @property
    def duration(self) -> float:
        _, t_acc, t_cruise = self._shape
        return 2 * t_acc + t_cruise

    def sample(self, t: float) -> tuple[float, float]:
        """Set-point position and velocity at time ``t`` [s] since the profile started."""
        sign = self._sign
        peak, t_acc, t_cruise = self._shape
        a = self.max_acceleration
        if t <= 0.0:
            return self.start, 0.0
        if t < t_acc:
            return self.start + sign * 0.5 * a * t * t, sign * a * t
        s_acc = 0.5 * a * t_acc * t_acc
        if t < t_acc + t_cruise:
            return self.start + sign * (s_acc + peak * (t - t_acc)), sign * peak
        t_dec = t - t_acc - t_cruise
        if t_dec < t_acc:
            s = s_acc + peak * t_cruise + peak * t_dec - 0.5 * a * t_dec * t_dec
            return self.start + sign * s, sign * (peak - a * t_dec)
        return self.goal, 0.0
