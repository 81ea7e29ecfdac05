"""Behaviours (Table 4 of the paper) as velocity-resolved rows  lo ≤ J q̇ ≤ hi.

Every behaviour turns the value y of its expression (with Jacobian J and the feed-forward
rate ẏ_ff of known object motion, so that ẏ = J q̇ + ẏ_ff) into bounds on J q̇.  Forces are
generalised forces λ along the expression, *applied by the robot* in the direction of
increasing y (so that λ ẏ is the power the robot delivers), see :mod:`controller.forces`.

| behaviour              | row                                                    | specification |
|------------------------|--------------------------------------------------------|---------------|
| positioning            | J q̇ = ẏ_d + K (y_d − y) − ẏ_ff                         | pole K [1/s]  |
| move toward            | J q̇ = v_f − ẏ_ff,  v̇_f = K (v_d − v_f)                  | pole K [1/s]  |
| physical interaction   | J q̇ = K (λ_d − λ) / k_c − ẏ_ff                         | pole K [1/s]  |
| compliant positioning  | J q̇ = ẏ_d + K_p (y_d − λ/k − y) − ẏ_ff                 | stiffness k   |
| position limit         | K (y_lo − y) ≤ J q̇ + ẏ_ff ≤ K (y_hi − y)               | (pole K)      |
| velocity limit         | v_lo ≤ J q̇ + ẏ_ff ≤ v_hi                               | —             |
| force limit            | K (λ_lo − λ)/k_c ≤ J q̇ + ẏ_ff ≤ K (λ_hi − λ)/k_c        | (pole K)      |

k_c is the platform's assumed contact stiffness [N/m]: in a velocity-resolved scheme a force
error becomes a velocity through it.  A position limit that starts violated has a bound of
the right sign that drives y back inside (never a conflict that freezes the robot).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from controller.trajectory import TrapezoidalProfile


@dataclass(frozen=True)
class PlatformDefaults:
    """Specifications used when a constraint gives none (per robot platform)."""

    positioning_pole: float = 2.0  # [1/s]
    move_toward_pole: float = 10.0  # [1/s]
    force_pole: float = 5.0  # [1/s]
    compliance_pole: float = 2.0  # [1/s] K_p of compliant positioning
    stiffness: float = 2000.0  # [N/m] apparent stiffness of compliant positioning
    limit_pole: float = 5.0  # [1/s] how fast a position limit may be approached
    contact_stiffness: float = 2000.0  # [N/m] assumed environment stiffness k_c


@dataclass
class Measurement:
    """What a behaviour needs at one control instant."""

    y: float
    rate_ff: float
    t: float  # [s] since the task started
    dt: float  # [s] control period
    force: float = math.nan  # [N or Nm], robot-applied, along increasing y


class Behaviour:
    """A behaviour bound to one expression; ``bounds`` gives (lo, hi) for J q̇."""

    needs_force = False

    def start(self, y0: float) -> None:
        """Called when the task becomes active, with the expression's current value."""

    def carry_over(self, elapsed: float) -> bool:
        """The constraint stays active in the next task, which starts ``elapsed`` [s] after
        this behaviour started: True if it goes on as it was (a set-point profile or a force
        ramp on its own clock, a filtered velocity), False if it starts anew (``start``).
        A stateless behaviour starts anew, which is the same."""
        return False

    def bounds(self, m: Measurement) -> tuple[float, float]:
        raise NotImplementedError

    def setpoint(self) -> float:
        """The current set-point (for traces); NaN when the behaviour has none."""
        return math.nan


class _SetpointMixin:
    def _init_setpoint(self, target: float | None, trajectory) -> None:
        self.hold_current = target is None  # "current": the value at task start
        self.target = math.nan if target is None else target
        self.trajectory = trajectory  # (max_velocity, max_acceleration) or None
        self._profile = None
        self._yd = target
        self._clock = 0.0  # [s] added to the task's time: how long the profile ran in earlier tasks

    def start(self, y0: float) -> None:
        self._clock = 0.0
        if self.hold_current:
            self.target = y0
        if self.trajectory is not None:
            vmax, amax = self.trajectory
            self._profile = TrapezoidalProfile(y0, self.target, vmax, amax)
        self._yd = y0 if self._profile is not None else self.target

    def carry_over(self, elapsed: float) -> bool:
        # a set-point held where the task started is taken anew; a profile towards a fixed
        # target goes on (restarted from the measured value, a gripper squeezing a part
        # would be told to stop closing, and let go)
        if self.hold_current:
            return False
        self._clock += elapsed
        return True

    def sample(self, t: float) -> tuple[float, float]:
        """The set-point and its rate at ``t`` [s] since the task started (the profile's,
        or the constant target); remembered for :meth:`setpoint`."""
        if self._profile is None:
            return self.target, 0.0
        self._yd, vd = self._profile.sample(t + self._clock)
        return self._yd, vd

    def setpoint(self) -> float:
        return self._yd


class Positioning(_SetpointMixin, Behaviour):
    def __init__(self, target: float, *, pole: float, trajectory=None):
        self._init_setpoint(target, trajectory)
        self.pole = pole

    def bounds(self, m):
        yd, vd = self.sample(m.t)
        ref = vd + self.pole * (yd - m.y) - m.rate_ff
        return ref, ref


class MoveToward(Behaviour):
    def __init__(self, velocity: float, *, pole: float):
        self.velocity = velocity
        self.pole = pole
        self._v = 0.0

    def start(self, y0):
        self._v = 0.0

    def carry_over(self, elapsed):
        return True  # the filtered velocity goes on: no stop between two tasks moving alike

    def bounds(self, m):
        # exact discretisation of v̇ = K (v_d − v): smooth start, then the commanded rate
        self._v += (1.0 - math.exp(-self.pole * m.dt)) * (self.velocity - self._v)
        ref = self._v - m.rate_ff
        return ref, ref

    def setpoint(self):
        return self._v


class PhysicalInteraction(Behaviour):
    needs_force = True

    def __init__(self, force: float, *, pole: float, contact_stiffness: float, trajectory=None):
        self.force = force
        self.pole = pole
        self.contact_stiffness = contact_stiffness
        self.trajectory = trajectory
        self._profile = None
        self._fd = force
        self._clock = 0.0

    def start(self, y0):
        self._profile = None  # force ramps start from zero applied force
        self._clock = 0.0
        if self.trajectory is not None:
            self._profile = TrapezoidalProfile(0.0, self.force, *self.trajectory)

    def carry_over(self, elapsed):
        self._clock += elapsed  # the ramp goes on: the press does not let up between tasks
        return True

    def bounds(self, m):
        fd = self._profile.sample(m.t + self._clock)[0] if self._profile is not None else self.force
        self._fd = fd
        ref = self.pole * (fd - m.force) / self.contact_stiffness - m.rate_ff
        return ref, ref

    def setpoint(self):
        return self._fd


class CompliantPositioning(_SetpointMixin, Behaviour):
    needs_force = True

    def __init__(self, target: float, *, stiffness: float, pole: float, trajectory=None):
        self._init_setpoint(target, trajectory)
        self.stiffness = stiffness
        self.pole = pole

    def bounds(self, m):
        yd, vd = self.sample(m.t)
        force = 0.0 if math.isnan(m.force) else m.force
        rest = yd - force / self.stiffness  # yields to the environment: δy = −λ/k
        ref = vd + self.pole * (rest - m.y) - m.rate_ff
        return ref, ref


MARGIN = 1e-3  # [unit of y] a violated position limit aims this far inside the range


def position_limit_bounds(y, lower, upper, pole: float, rate_ff=0.0):
    """Bounds of J q̇ for lower ≤ y ≤ upper: K (lower − y) ≤ J q̇ + ẏ_ff ≤ K (upper − y).

    Outside the range the bound aims ``MARGIN`` inside it, so that a violated limit is
    left in finite time instead of approached asymptotically.  Works on floats and on
    arrays (one row per joint); an infinite limit gives an infinite bound.
    """
    lo_goal = np.where(y < lower, lower + MARGIN, lower)
    hi_goal = np.where(y > upper, upper - MARGIN, upper)
    return pole * (lo_goal - y) - rate_ff, pole * (hi_goal - y) - rate_ff


class PositionLimit(Behaviour):
    """lower ≤ y ≤ upper, see :func:`position_limit_bounds`."""

    margin = MARGIN

    def __init__(self, lower: float, upper: float, *, pole: float):
        self.lower, self.upper, self.pole = lower, upper, pole

    def bounds(self, m):
        # position_limit_bounds in scalar arithmetic (same operations, same result):
        # np.where on one float costs ~30x more, and a balance template has many such rows
        y, lower, upper = m.y, self.lower, self.upper
        lo_goal = lower + MARGIN if y < lower else lower
        hi_goal = upper - MARGIN if y > upper else upper
        return self.pole * (lo_goal - y) - m.rate_ff, self.pole * (hi_goal - y) - m.rate_ff


class VelocityLimit(Behaviour):
    def __init__(self, lower: float, upper: float):
        self.lower, self.upper = lower, upper

    def bounds(self, m):
        return self.lower - m.rate_ff, self.upper - m.rate_ff


class ForceLimit(Behaviour):
    needs_force = True

    def __init__(self, lower: float, upper: float, *, pole: float, contact_stiffness: float):
        self.lower, self.upper = lower, upper
        self.pole, self.contact_stiffness = pole, contact_stiffness

    def bounds(self, m):
        gain = self.pole / self.contact_stiffness
        lo = gain * (self.lower - m.force) - m.rate_ff if math.isfinite(self.lower) else -math.inf
        hi = gain * (self.upper - m.force) - m.rate_ff if math.isfinite(self.upper) else math.inf
        return lo, hi
