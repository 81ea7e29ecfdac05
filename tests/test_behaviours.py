"""Tests of the trajectory generator, the behaviours' rows (Table 4) and the monitors' predicates."""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from controller import behaviours as bh
from controller.language import ExpressionMonitor, ExternalMonitor
from controller.monitors import DEFAULT_EQUAL_TOLERANCE, Comparison, MonitorRuntime
from controller.trajectory import TrapezoidalProfile

DT = 1.0 / 120.0


def m(y=0.0, rate_ff=0.0, t=0.0, dt=DT, force=math.nan) -> bh.Measurement:
    return bh.Measurement(y=y, rate_ff=rate_ff, t=t, dt=dt, force=force)


# ------------------------------------------------------------------------------------------
# TrapezoidalProfile
# ------------------------------------------------------------------------------------------
def samples(p: TrapezoidalProfile, n=4001, extra=0.5):
    ts = np.linspace(0.0, p.duration + extra, n)
    ys, vs = zip(*(p.sample(float(t)) for t in ts))
    return ts, np.array(ys), np.array(vs)


def check_profile(p: TrapezoidalProfile):
    """Goal exactly at T, |v| ≤ v_max, |a| ≤ a_max, ẏ consistent with y, monotone, continuous."""
    T = p.duration
    scale = max(1.0, abs(p.start), abs(p.goal))
    y_T, v_T = p.sample(T)  # at T: the goal, to rounding (T itself is rounded)
    assert y_T == pytest.approx(p.goal, abs=1e-12 * scale)
    assert v_T == pytest.approx(0.0, abs=1e-12 * max(1.0, p.max_velocity))
    assert p.sample(T * (1 + 1e-12) + 1e-12) == (p.goal, 0.0)  # after T: exactly
    assert p.sample(T + 1.0) == (p.goal, 0.0)
    assert p.sample(0.0) == (p.start, 0.0)
    assert p.sample(-1.0) == (p.start, 0.0)
    ts, ys, vs = samples(p)
    span = abs(p.goal - p.start)
    assert np.all(np.abs(vs) <= p.max_velocity * (1 + 1e-12) + 1e-15)
    dv = np.diff(vs) / np.diff(ts)
    assert np.all(np.abs(dv) <= p.max_acceleration * (1 + 1e-9) + 1e-9)
    # position: monotone toward the goal, within [start, goal], continuous
    sign = 1.0 if p.goal >= p.start else -1.0
    assert np.all(sign * np.diff(ys) >= -1e-12 * scale)
    assert np.all(np.minimum(p.start, p.goal) - 1e-12 * scale <= ys)
    assert np.all(ys <= np.maximum(p.start, p.goal) + 1e-12 * scale)
    h = ts[1] - ts[0]
    assert np.max(np.abs(np.diff(ys))) <= p.max_velocity * h * (1 + 1e-9) + 1e-12 * scale
    # ẏ is the derivative of y (midpoint rule)
    mid_v = 0.5 * (vs[1:] + vs[:-1])
    np.testing.assert_allclose(np.diff(ys) / h, mid_v, atol=p.max_acceleration * h + 1e-9 * scale / h)
    # and before T the set-point is not yet at the goal (if there is a distance to cover)
    if span > 0:
        y_before, _ = p.sample(T * (1 - 1e-3))
        assert y_before != p.goal


def test_trapezoid_reaches_goal_exactly_at_duration():
    p = TrapezoidalProfile(0.2, 1.2, max_velocity=0.5, max_acceleration=1.0)
    # D = 1 ≥ v²/a = 0.25: trapezoid, T = D/v + v/a = 2.5
    assert p.duration == pytest.approx(2.5)
    check_profile(p)
    # accelerate for 0.5 s, cruise at v_max, decelerate for 0.5 s
    assert p.sample(0.25) == pytest.approx((0.2 + 0.5 * 1.0 * 0.25 ** 2, 0.25))
    assert p.sample(1.0)[1] == pytest.approx(0.5)
    assert p.sample(2.25)[1] == pytest.approx(0.25)
    assert p.sample(1.25)[0] == pytest.approx(0.7)  # symmetric: half way at T/2


def test_triangular_profile():
    p = TrapezoidalProfile(0.0, 0.1, max_velocity=1.0, max_acceleration=2.0)
    # D = 0.1 < v²/a = 0.5: triangle, peak √(aD), T = 2√(D/a)
    assert p.duration == pytest.approx(2 * math.sqrt(0.1 / 2.0))
    peak = math.sqrt(2.0 * 0.1)
    _, _, vs = samples(p)
    assert np.max(vs) == pytest.approx(peak, rel=1e-3)
    assert np.max(vs) < p.max_velocity
    assert p.sample(p.duration / 2) == pytest.approx((0.05, peak))
    check_profile(p)


def test_boundary_between_triangle_and_trapezoid():
    p = TrapezoidalProfile(0.0, 0.5, max_velocity=1.0, max_acceleration=2.0)  # D = v²/a exactly
    assert p.duration == pytest.approx(1.0)
    check_profile(p)


def test_negative_direction():
    p = TrapezoidalProfile(1.0, -0.5, max_velocity=0.4, max_acceleration=0.8)
    check_profile(p)
    _, ys, vs = samples(p)
    assert np.all(vs <= 0.0) and vs.min() == pytest.approx(-0.4)
    assert p.duration == pytest.approx(1.5 / 0.4 + 0.4 / 0.8)
    mirrored = TrapezoidalProfile(-1.0, 0.5, max_velocity=0.4, max_acceleration=0.8)
    for t in np.linspace(0, p.duration, 37):
        y, v = p.sample(float(t))
        ym, vm = mirrored.sample(float(t))
        assert y == pytest.approx(-ym) and v == pytest.approx(-vm)


def test_zero_distance():
    p = TrapezoidalProfile(0.3, 0.3, max_velocity=1.0, max_acceleration=1.0)
    assert p.duration == 0.0
    for t in (-1.0, 0.0, 0.5, 10.0):
        assert p.sample(t) == (0.3, 0.0)


@pytest.mark.parametrize("v,a", [(0.0, 1.0), (1.0, 0.0), (-1.0, 1.0), (1.0, -2.0)])
def test_non_positive_limits_rejected(v, a):
    with pytest.raises(ValueError):
        TrapezoidalProfile(0.0, 1.0, max_velocity=v, max_acceleration=a)


@settings(max_examples=60, deadline=None, derandomize=True)
@given(start=st.floats(-2, 2), goal=st.floats(-2, 2),
       v=st.floats(0.01, 3.0), a=st.floats(0.01, 10.0))
def test_profile_properties(start, goal, v, a):
    p = TrapezoidalProfile(start, goal, v, a)
    D = abs(goal - start)
    expected = D / v + v / a if D >= v * v / a else 2 * math.sqrt(D / a)
    assert p.duration == pytest.approx(expected, rel=1e-9, abs=1e-12)
    check_profile(p)


# ------------------------------------------------------------------------------------------
# behaviours: the rows of Table 4
# ------------------------------------------------------------------------------------------
def test_positioning_without_trajectory():
    b = bh.Positioning(0.3, pole=2.0)
    b.start(1.0)
    lo, hi = b.bounds(m(y=1.0, rate_ff=0.1))
    assert lo == hi == pytest.approx(2.0 * (0.3 - 1.0) - 0.1)
    assert b.setpoint() == 0.3
    # at the target the row asks only to cancel the feed-forward motion
    assert b.bounds(m(y=0.3, rate_ff=-0.05)) == pytest.approx((0.05, 0.05))


def test_positioning_closed_loop_converges_with_the_pole():
    b = bh.Positioning(0.0, pole=2.0)
    b.start(1.0)
    y, dt = 1.0, 1e-3
    for k in range(1000):  # 1 s of explicit Euler: y_k = (1 − K dt)^k
        y += b.bounds(m(y=y, t=k * dt, dt=dt))[0] * dt
    assert y == pytest.approx((1 - 2.0 * dt) ** 1000, rel=1e-9)
    assert y == pytest.approx(math.exp(-2.0), rel=3e-3)  # ≈ the pole's e^{−Kt}


def test_positioning_with_trajectory_follows_the_profile():
    b = bh.Positioning(1.0, pole=3.0, trajectory=(0.5, 1.0))
    b.start(0.2)
    profile = TrapezoidalProfile(0.2, 1.0, 0.5, 1.0)
    # at the start, on the set-point: no jump
    assert b.bounds(m(y=0.2, t=0.0)) == pytest.approx((0.0, 0.0))
    for t in (0.3, 1.0, 1.7, profile.duration, profile.duration + 1):
        yd, vd = profile.sample(t)
        y = yd - 0.01  # slightly behind
        lo, hi = b.bounds(m(y=y, rate_ff=0.02, t=t))
        assert lo == hi == pytest.approx(vd + 3.0 * (yd - y) - 0.02)
        assert b.setpoint() == pytest.approx(yd)
    # restarting re-plans from the new initial value
    b.start(1.0)
    assert b.bounds(m(y=1.0, t=0.0)) == pytest.approx((0.0, 0.0))


def test_move_toward_first_order_convergence():
    K, vd = 10.0, 0.3
    b = bh.MoveToward(vd, pole=K)
    b.start(0.0)
    refs = [b.bounds(m(t=k * DT))[0] for k in range(1, 121)]
    for k, ref in enumerate(refs, start=1):
        assert ref == pytest.approx(vd * (1 - math.exp(-K * k * DT)), rel=1e-9)
    assert np.all(np.diff(refs) > 0) and refs[-1] == pytest.approx(vd, rel=1e-4)
    assert b.setpoint() == pytest.approx(refs[-1])
    # the feed-forward rate is cancelled
    lo, hi = b.bounds(m(rate_ff=0.1))
    assert lo == hi == pytest.approx(b.setpoint() - 0.1)
    # a new start begins again from rest
    b.start(5.0)
    assert b.bounds(m())[0] == pytest.approx(vd * (1 - math.exp(-K * DT)))


def test_move_toward_is_independent_of_position():
    b = bh.MoveToward(-0.2, pole=5.0)
    b.start(0.0)
    a = b.bounds(m(y=0.0))
    b2 = bh.MoveToward(-0.2, pole=5.0)
    b2.start(0.0)
    assert b2.bounds(m(y=123.0)) == a
    assert a[0] < 0


def test_physical_interaction_sign_and_formula():
    b = bh.PhysicalInteraction(10.0, pole=5.0, contact_stiffness=2000.0)
    b.start(0.0)
    lo, hi = b.bounds(m(force=4.0))  # pushing less than wanted: push on, along +y
    assert lo == hi == pytest.approx(5.0 * (10.0 - 4.0) / 2000.0)
    assert lo > 0
    lo, _ = b.bounds(m(force=12.0))  # too hard: back off
    assert lo < 0
    assert b.bounds(m(force=10.0, rate_ff=0.01)) == pytest.approx((-0.01, -0.01))
    assert b.setpoint() == 10.0
    assert b.needs_force


def test_physical_interaction_force_ramp_starts_from_zero():
    b = bh.PhysicalInteraction(8.0, pole=5.0, contact_stiffness=1000.0, trajectory=(4.0, 8.0))
    b.start(0.3)
    assert b.bounds(m(force=0.0, t=0.0)) == pytest.approx((0.0, 0.0))
    ramp = TrapezoidalProfile(0.0, 8.0, 4.0, 8.0)
    for t in (0.2, 1.0, ramp.duration + 0.1):
        fd = ramp.sample(t)[0]
        assert b.bounds(m(force=1.0, t=t))[0] == pytest.approx(5.0 * (fd - 1.0) / 1000.0)
        assert b.setpoint() == pytest.approx(fd)


def test_a_profile_carried_into_the_next_task_goes_on_where_it_was():
    """A constraint that stays active from one task to the next keeps its set-point's
    profile, on its own clock (restarted from the measured value, a gripper squeezing a
    part was told to stop closing and let the part go)."""
    prof = TrapezoidalProfile(0.08, 0.0, 0.04, 0.2)
    b = bh.Positioning(0.0, pole=2.0, trajectory=(0.04, 0.2))
    b.start(0.08)
    b.bounds(m(y=0.07, t=0.7))
    assert b.carry_over(0.7)  # the next task starts 0.7 s after this one did
    for t in (0.0, 0.3, prof.duration):  # the next task's time
        yd, vd = prof.sample(0.7 + t)
        assert b.bounds(m(y=0.06, t=t))[0] == pytest.approx(vd + 2.0 * (yd - 0.06))
    assert b.carry_over(5.0) and b.bounds(m(y=0.01, t=0.0))[0] == pytest.approx(2.0 * (0.0 - 0.01))
    # a new start plans anew from the value given
    b.start(0.05)
    assert b.bounds(m(y=0.05, t=0.0)) == pytest.approx((0.0, 0.0))


def test_a_setpoint_held_where_the_task_started_is_taken_anew():
    b = bh.Positioning(None, pole=2.0)  # rh:target "current"
    b.start(0.3)
    assert not b.carry_over(1.0)
    b.start(0.5)
    assert b.bounds(m(y=0.5)) == pytest.approx((0.0, 0.0))


def test_a_force_ramp_and_a_filtered_velocity_are_carried_on():
    ramp = TrapezoidalProfile(0.0, 8.0, 4.0, 8.0)
    press = bh.PhysicalInteraction(8.0, pole=5.0, contact_stiffness=1000.0, trajectory=(4.0, 8.0))
    press.start(0.0)
    assert press.carry_over(0.5)
    press.bounds(m(force=1.0, t=0.2))
    assert press.setpoint() == pytest.approx(ramp.sample(0.7)[0])  # not back at zero force
    move = bh.MoveToward(0.3, pole=10.0)
    move.start(0.0)
    v = [move.bounds(m())[0] for _ in range(30)][-1]
    assert move.carry_over(0.25) and move.bounds(m())[0] > v  # no stop between the tasks
    assert not bh.PositionLimit(0.0, 1.0, pole=5.0).carry_over(1.0)  # stateless: built anew


def test_compliant_positioning_yields_by_force_over_stiffness():
    k, K = 500.0, 2.0
    b = bh.CompliantPositioning(0.1, stiffness=k, pole=K)
    b.start(0.0)
    lam = 5.0
    rest = 0.1 - lam / k
    # at the yielded rest position the row asks for no motion
    assert b.bounds(m(y=rest, force=lam)) == pytest.approx((0.0, 0.0), abs=1e-12)
    # elsewhere it regulates toward that rest position
    lo, hi = b.bounds(m(y=0.1, force=lam, rate_ff=0.03))
    assert lo == hi == pytest.approx(K * (rest - 0.1) - 0.03)
    assert lo < 0  # the robot gives way to the force it applies
    # without a measured force it is plain positioning
    assert b.bounds(m(y=0.0, force=math.nan)) == pytest.approx((K * 0.1, K * 0.1))
    assert b.needs_force


def test_compliant_positioning_with_trajectory():
    b = bh.CompliantPositioning(0.5, stiffness=100.0, pole=2.0, trajectory=(0.2, 0.4))
    b.start(0.0)
    prof = TrapezoidalProfile(0.0, 0.5, 0.2, 0.4)
    yd, vd = prof.sample(1.0)
    lo, _ = b.bounds(m(y=yd, force=1.0, t=1.0))
    assert lo == pytest.approx(vd + 2.0 * (yd - 0.01 - yd))


def test_position_limit_violated_pushes_back_inside():
    K = 5.0
    b = bh.PositionLimit(0.2, 0.8, pole=K)
    d = bh.PositionLimit.margin  # a violated limit aims this far inside the range
    assert 0 < d < 0.01
    lo, hi = b.bounds(m(y=0.1))  # below the lower limit
    assert lo == pytest.approx(K * (0.2 + d - 0.1)) and lo > 0  # must move up, at least this fast
    assert hi == pytest.approx(K * (0.8 - 0.1)) and hi > lo
    lo, hi = b.bounds(m(y=0.9))  # above the upper limit
    assert hi == pytest.approx(K * (0.8 - d - 0.9)) and hi < 0
    assert lo < hi
    lo, hi = b.bounds(m(y=0.2 - 1e-4))  # barely outside: still leaves in finite time
    assert lo == pytest.approx(K * (d + 1e-4))


def test_position_limit_far_inside_imposes_nothing_near_zero():
    K = 5.0
    b = bh.PositionLimit(-1.0, 1.0, pole=K)
    lo, hi = b.bounds(m(y=0.0))
    assert lo == pytest.approx(-K) and hi == pytest.approx(K)
    assert lo < 0 < hi
    # approaching a limit: the allowed speed toward it shrinks linearly with the distance
    lo, hi = b.bounds(m(y=0.99))
    assert hi == pytest.approx(K * 0.01) and lo == pytest.approx(-K * 1.99)
    # the closed loop never crosses the limit (discrete: K dt < 1)
    y = 0.5
    for _ in range(600):
        y += b.bounds(m(y=y))[1] * DT
        assert y <= 1.0
    assert y == pytest.approx(1.0, abs=1e-6)


def test_position_limit_one_sided_and_feed_forward():
    b = bh.PositionLimit(-math.inf, 0.5, pole=2.0)
    lo, hi = b.bounds(m(y=0.0, rate_ff=0.1))
    assert lo == -math.inf and hi == pytest.approx(2.0 * 0.5 - 0.1)
    b = bh.PositionLimit(0.0, math.inf, pole=2.0)
    lo, hi = b.bounds(m(y=1.0, rate_ff=-0.1))
    assert hi == math.inf and lo == pytest.approx(2.0 * (0.0 - 1.0) + 0.1)


def test_velocity_limit():
    b = bh.VelocityLimit(-0.2, 0.3)
    assert b.bounds(m(y=7.0)) == (-0.2, 0.3)
    assert b.bounds(m(rate_ff=0.1)) == pytest.approx((-0.3, 0.2))
    lo, hi = bh.VelocityLimit(-math.inf, 0.3).bounds(m())
    assert lo == -math.inf and hi == 0.3


def test_force_limit():
    K, kc = 5.0, 2000.0
    b = bh.ForceLimit(-1.0, 20.0, pole=K, contact_stiffness=kc)
    lo, hi = b.bounds(m(force=25.0))  # pushing too hard: must back off
    assert hi == pytest.approx(K * (20.0 - 25.0) / kc) and hi < 0
    assert lo == pytest.approx(K * (-1.0 - 25.0) / kc)
    lo, hi = b.bounds(m(force=5.0))  # inside: free in both directions
    assert lo < 0 < hi
    lo, hi = bh.ForceLimit(-math.inf, 20.0, pole=K, contact_stiffness=kc).bounds(m(force=0.0, rate_ff=0.01))
    assert lo == -math.inf and hi == pytest.approx(K * 20.0 / kc - 0.01)
    assert b.needs_force


def test_behaviours_without_set_point_report_nan():
    for b in (bh.PositionLimit(0, 1, pole=1.0), bh.VelocityLimit(-1, 1),
              bh.ForceLimit(-1, 1, pole=1.0, contact_stiffness=1.0)):
        assert math.isnan(b.setpoint())
    assert not bh.Positioning(0.0, pole=1.0).needs_force
    assert not bh.PositionLimit(0, 1, pole=1.0).needs_force


def test_platform_defaults_are_positive():
    d = bh.PlatformDefaults()
    for name in ("positioning_pole", "move_toward_pole", "force_pole", "compliance_pole",
                 "stiffness", "limit_pole", "contact_stiffness"):
        assert getattr(d, name) > 0
    assert d.limit_pole * DT < 1.0  # a limit approached at this pole is not overshot at 120 Hz


# ------------------------------------------------------------------------------------------
# monitors
# ------------------------------------------------------------------------------------------
@pytest.mark.parametrize("comparison,true_at,false_at", [
    (Comparison("LESS", upper=1.0), [0.999, -5.0, -math.inf], [1.0, 1.001, math.inf]),
    (Comparison("GREATER", lower=1.0), [1.001, math.inf], [1.0, 0.0, -math.inf]),
    (Comparison("IN_INTERVAL", lower=0.0, upper=1.0), [0.0, 0.5, 1.0], [-1e-9, 1.0 + 1e-9, math.inf]),
    (Comparison("OUT_INTERVAL", lower=0.0, upper=1.0), [-1e-9, 1.0 + 1e-9, -math.inf, math.inf], [0.0, 0.5, 1.0]),
    (Comparison("EQUAL", value=2.0), [2.0, 2.0 + 0.9e-3, 2.0 - 0.9e-3], [2.0 + 1.1e-3, 1.99, math.inf]),
    (Comparison("EQUAL", value=2.0, tolerance=0.1), [2.09, 1.91], [2.11, 1.89]),
], ids=["LESS", "GREATER", "IN_INTERVAL", "OUT_INTERVAL", "EQUAL_default_tol", "EQUAL_tol"])
def test_comparison_kinds(comparison, true_at, false_at):
    for x in true_at:
        assert comparison.holds(x), x
    for x in false_at:
        assert not comparison.holds(x), x
    assert not comparison.holds(math.nan)


def test_equal_default_tolerance():
    assert DEFAULT_EQUAL_TOLERANCE == pytest.approx(1e-3)
    c = Comparison("EQUAL", value=0.0)
    assert c.holds(DEFAULT_EQUAL_TOLERANCE) and c.holds(-DEFAULT_EQUAL_TOLERANCE)
    assert not c.holds(2 * DEFAULT_EQUAL_TOLERANCE)


@pytest.mark.parametrize("kind", ["LESS", "GREATER", "IN_INTERVAL", "OUT_INTERVAL", "EQUAL"])
def test_nan_never_holds(kind):
    c = Comparison(kind, lower=0.0, upper=1.0, value=0.0, tolerance=math.inf)
    assert not c.holds(math.nan)
    assert not c.holds(float("nan"))


def test_unknown_comparison_raises():
    with pytest.raises(ValueError, match="unknown comparison"):
        Comparison("ALMOST").holds(0.0)


def test_comparison_of_language_monitors():
    em = ExpressionMonitor(type="expression", expression="d", event="near", comparison="LESS", upper=0.01)
    c = Comparison.of(em)
    assert c == Comparison("LESS", None, 0.01, None, None)
    xm = ExternalMonitor(type="external", variable="state_time", event="late", comparison="EQUAL",
                         value=3.0, tolerance=0.5)
    assert Comparison.of(xm).holds(3.4) and not Comparison.of(xm).holds(3.6)


def test_monitor_runtime_check():
    mon = MonitorRuntime("at_handle", "approached", Comparison("LESS", upper=0.008), "grasp_to_handle", "POS")
    assert mon.check(0.005) == "approached"
    assert mon.check(0.008) is None
    assert mon.check(math.nan) is None


finite_or_inf = st.one_of(st.floats(-10, 10, allow_nan=False), st.just(math.inf), st.just(-math.inf))


@settings(max_examples=300, deadline=None)
@given(y=st.floats(-10, 10, allow_nan=False), lower=finite_or_inf, width=st.floats(0, 5),
       pole=st.floats(0.1, 20), rate_ff=st.floats(-1, 1))
def test_the_scalar_position_limit_is_the_reference_law(y, lower, width, pole, rate_ff):
    """PositionLimit.bounds (scalar arithmetic, the fast path) computes exactly
    position_limit_bounds, the law its docstring states (also for infinite limits)."""
    upper = lower + width if math.isfinite(lower) else math.inf
    got = bh.PositionLimit(lower, upper, pole=pole).bounds(m(y=y, rate_ff=rate_ff))
    want = bh.position_limit_bounds(y, lower, upper, pole, rate_ff)
    assert got == (float(want[0]), float(want[1]))
