"""BatchEvaluator equals the scalar expressions of controller.geometry.

Every expression type is checked against ``EXPRESSIONS[type].evaluate`` on the world
primitives of ``point_in_world`` / ``versor_in_world`` (values, Jacobians, feed-forward
rates) on robot-like frames (random Jacobian), static frames, frames moved by a known twist
and frames with both, at random configurations and at (and near) every ill-defined point.
Equality is to 1e-12 relative to the size of the expression's terms (max(1, |row|)).
"""
from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np
import pytest

from controller import geometry as geo
from controller.batch import SPARSE_FROM, TYPES, BatchEvaluator, specs_from_program
from controller.frames import ZERO_TWIST, FrameState

N = 7
TOL = 1e-12
FRAME_KINDS = ("robot", "static", "moving", "driven", "world")
DRAWER = Path(__file__).resolve().parent / "data" / "drawer_program.json"


# --- frames, primitives and the scalar reference ----------------------------------------------

def random_rotation(rng) -> np.ndarray:
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q * np.sign(np.diag(r))
    return q if np.linalg.det(q) > 0 else -q


def exact_rotation(rng) -> np.ndarray:
    """A signed permutation with det +1: world coordinates are computed without rounding."""
    while True:
        R = np.eye(3)[rng.permutation(3)] * rng.choice((-1.0, 1.0), size=3)
        if np.linalg.det(R) > 0:
            return R


def make_frame(rng, kind: str, n: int = N, rotation=None) -> FrameState:
    """robot: random Jacobian; static: nothing moves it; moving: static with a known twist;
    driven: random Jacobian and a known twist; world: the identity."""
    if kind == "world":
        return FrameState(np.zeros(3), np.eye(3), np.zeros((6, n)), ZERO_TWIST, static=True)
    R = random_rotation(rng) if rotation is None else rotation
    p = rng.normal(scale=0.5, size=3)
    J = rng.normal(size=(6, n)) if kind in ("robot", "driven") else np.zeros((6, n))
    tw = rng.normal(size=6) if kind in ("moving", "driven") else ZERO_TWIST
    return FrameState(p, R, J, tw, static=kind in ("static", "moving"))


def unit(v) -> np.ndarray:
    v = np.asarray(v, float)
    return v / np.linalg.norm(v)


def random_local(rng, kind: str):
    if kind == "point":
        return rng.normal(scale=0.3, size=3)
    if kind == "versor":
        return unit(rng.normal(size=3))
    return rng.normal(scale=0.3, size=3), unit(rng.normal(size=3))


def world(frame: FrameState, kind: str, local):
    if kind == "point":
        return geo.point_in_world(frame, local)
    if kind == "versor":
        return geo.versor_in_world(frame, local)
    if kind == "line":
        return geo.line_in_world(frame, *local)
    return geo.plane_in_world(frame, *local)


def scalar(specs, states):
    vals = [geo.EXPRESSIONS[t].evaluate(world(states[a[0]], a[1], a[2]), world(states[b[0]], b[1], b[2]))
            for _, t, a, b in specs]
    return (np.array([v.value for v in vals]), np.array([v.jacobian for v in vals]).reshape(len(vals), -1),
            np.array([v.rate_ff for v in vals]))


def batch(specs, states, n: int = N, frames=None):
    frames = frames or list(dict.fromkeys(f for s in specs for f in (s[2][0], s[3][0])))
    be = BatchEvaluator(specs, frames, n)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no RuntimeWarning (division, invalid value) either
        with np.errstate(all="raise"):
            out = be.evaluate(states)
    return be, out


def assert_matches(specs, states, n: int = N, out=None):
    """Batch == scalar for every spec (to TOL relative to max(1, |row|)); returns both."""
    if out is None:
        _, out = batch(specs, states, n)
    v, J, r = out
    K = len(specs)
    assert v.shape == (K,) and J.shape == (K, n) and r.shape == (K,)
    assert np.all(np.isfinite(v)) and np.all(np.isfinite(J)) and np.all(np.isfinite(r))
    rv, rJ, rr = scalar(specs, states)
    scale = np.maximum(1.0, np.max(np.abs(np.column_stack((rv, rJ, rr))), axis=1))
    for k, (key, *_rest) in enumerate(specs):
        err = max(abs(v[k] - rv[k]), np.max(np.abs(J[k] - rJ[k]), initial=0.0), abs(r[k] - rr[k]))
        assert err <= TOL * scale[k], f"{key}: |batch - scalar| = {err:.3g} (scale {scale[k]:.3g})"
    return (v, J, r), (rv, rJ, rr)


def random_specs(rng, type_names, K: int, frame_names) -> list:
    specs = []
    for k in range(K):
        t = type_names[k % len(type_names)]
        cls = geo.EXPRESSIONS[t]
        a = (str(rng.choice(frame_names)), cls.p1, random_local(rng, cls.p1))
        b = (str(rng.choice(frame_names)), cls.p2, random_local(rng, cls.p2))
        specs.append((f"{t}_{k}", t, a, b))
    return specs


def frame_pool(rng, n: int = N) -> dict[str, FrameState]:
    return {f"{kind}/{i}": make_frame(rng, kind, n) for i in range(2) for kind in FRAME_KINDS}


# --- every type on random frames --------------------------------------------------------------

def test_types_cover_the_geometry_registry():
    assert set(TYPES) == set(geo.EXPRESSIONS)


@pytest.mark.parametrize("K", [1, 20])
@pytest.mark.parametrize("type_name", sorted(geo.EXPRESSIONS))
def test_each_type_matches_scalar(type_name, K):
    rng = np.random.default_rng([K, sorted(geo.EXPRESSIONS).index(type_name)])
    for _ in range(5):
        states = frame_pool(rng)
        assert_matches(random_specs(rng, [type_name], K, list(states)), states)


@pytest.mark.parametrize("kind", FRAME_KINDS)
@pytest.mark.parametrize("type_name", sorted(geo.EXPRESSIONS))
def test_each_type_on_each_frame_kind(type_name, kind):
    """Both primitives on frames of one kind (two different frames and the same frame)."""
    rng = np.random.default_rng([FRAME_KINDS.index(kind), sorted(geo.EXPRESSIONS).index(type_name), 7])
    states = {"a/f": make_frame(rng, kind), "b/f": make_frame(rng, kind)}
    specs = random_specs(rng, [type_name], 6, ["a/f", "b/f"])
    specs += random_specs(rng, [type_name], 2, ["a/f"])
    specs = [(f"{s[0]}#{i}",) + s[1:] for i, s in enumerate(specs)]
    (v, J, r), _ = assert_matches(specs, states)
    if kind in ("static", "world"):
        assert not J.any() and not r.any()
    if kind == "moving":
        assert not J.any()


# --- ill-defined points -----------------------------------------------------------------------

def _rot_about(axis, angle) -> np.ndarray:
    x, y, z = unit(axis)
    c, s = math.cos(angle), math.sin(angle)
    K = np.array([[0, -z, y], [z, 0, -x], [-y, x, 0]])
    return np.eye(3) + s * K + (1 - c) * K @ K


def singular_cases(rng):
    """(name, type, p1, p2, zero) on frames 'a/f' and 'b/f' (both with the same rotation).

    ``zero`` True: the fallback with a zero Jacobian and rate must be taken; False: the
    Jacobian must not be zero (e.g. just above a threshold: the regular branch); None: smooth,
    not checked."""
    p = rng.normal(scale=0.3, size=3)
    d = unit(rng.normal(size=3))
    e = unit(np.cross(d, rng.normal(size=3)))  # orthogonal to d
    A, B = "a/f", "b/f"

    def tilt(v, angle):  # v rotated by ``angle`` about an axis orthogonal to it
        return _rot_about(np.cross(v, e if abs(v @ e) < 0.9 else d), angle) @ v

    cases = [
        # point-point distance: coincident, below DISTANCE_EPS, just above it
        ("ppd_zero", "point_point_distance", (A, "point", p), (A, "point", p), True),
        ("ppd_1e-12", "point_point_distance", (A, "point", p), (A, "point", p + 1e-12 * d), True),
        ("ppd_1e-7", "point_point_distance", (A, "point", p), (A, "point", p + 1e-7 * d), False),
        # line-point distance: point at the origin, on the line, below and above threshold
        ("lpd_origin", "line_point_distance", (A, "line", (p, d)), (A, "point", p), True),
        ("lpd_on_line", "line_point_distance", (A, "line", (p, d)), (A, "point", p + 0.7 * d), True),
        ("lpd_1e-12", "line_point_distance", (A, "line", (p, d)), (A, "point", p + 0.7 * d + 1e-12 * e), True),
        ("lpd_1e-7", "line_point_distance", (A, "line", (p, d)), (A, "point", p + 0.7 * d + 1e-7 * e), False),
        # projections are smooth; the point at the origin
        ("polp_origin", "point_on_line_projection", (A, "line", (p, d)), (A, "point", p), None),
        ("ppld_origin", "point_plane_distance", (A, "plane", (p, d)), (A, "point", p), None),
        ("polp_frames", "point_on_line_projection", (A, "line", (p, d)), (B, "point", p), None),
        # angles at 0 and pi, below SIN_EPS and just above it
        ("vva_0", "versor_versor_angle", (A, "versor", d), (A, "versor", d), True),
        ("vva_pi", "versor_versor_angle", (A, "versor", d), (A, "versor", -d), True),
        ("vva_0_frames", "versor_versor_angle", (A, "versor", d), (B, "versor", d), True),
        ("vva_1e-12", "versor_versor_angle", (A, "versor", d), (B, "versor", tilt(d, 1e-12)), True),
        ("vva_pi-1e-12", "versor_versor_angle", (A, "versor", d), (B, "versor", -tilt(d, 1e-12)), True),
        ("vva_1e-6", "versor_versor_angle", (A, "versor", d), (B, "versor", tilt(d, 1e-6)), False),
        ("vva_pi-1e-6", "versor_versor_angle", (A, "versor", d), (B, "versor", -tilt(d, 1e-6)), False),
        ("incident_0", "incident_angle", (A, "plane", (p, d)), (B, "versor", d), True),
        ("incident_pi", "incident_angle", (A, "plane", (p, d)), (B, "versor", -d), True),
        ("incident_1e-6", "incident_angle", (A, "plane", (p, d)), (B, "versor", tilt(d, 1e-6)), False),
        ("ppa_0", "plane_plane_angle", (A, "plane", (p, d)), (B, "plane", (p + e, d)), True),
        ("ppa_pi", "plane_plane_angle", (A, "plane", (p, d)), (B, "plane", (-p, -d)), True),
        ("ppa_pi-1e-6", "plane_plane_angle", (A, "plane", (p, d)), (B, "plane", (-p, -tilt(d, 1e-6))), False),
    ]
    # line-line: intersecting, identical (one vector), parallel / antiparallel in two frames,
    # below PARALLEL_EPS, and clearly skew.  Parallel fallbacks: the distance keeps non-zero
    # gradients (distance of o1 from line 2), projection 1 is zero, projection 2 has its own.
    lines = [
        ("intersecting", (A, "line", (p, d)), (A, "line", (p + 0.4 * d, e))),
        ("identical", (A, "line", (p, d)), (A, "line", (p, d))),
        ("parallel", (A, "line", (p, d)), (B, "line", (p + 0.3 * e, d))),
        ("antiparallel", (A, "line", (p, d)), (B, "line", (p + 0.3 * e + 0.2 * d, -d))),
        ("parallel_1e-11", (A, "line", (p, d)), (B, "line", (p + 0.3 * e, tilt(d, 1e-11)))),
        ("skew_1e-2", (A, "line", (p, d)), (B, "line", (p + 0.3 * e, tilt(d, 1e-2)))),
    ]
    for t in ("line_line_distance", "line_line_projection_1", "line_line_projection_2"):
        for name, a, b in lines:
            if name in ("intersecting", "skew_1e-2"):
                zero = name == "intersecting" and t == "line_line_distance"
            elif name == "identical":
                zero = True  # distance 0 / s1 = 0 / s2 = 0 with gradients on one vector only
            else:
                zero = t == "line_line_projection_1"
            cases.append((f"{t}_{name}", t, a, b, zero))
    return cases


@pytest.mark.parametrize("rotations", ["random", "exact"])
@pytest.mark.parametrize("kind", ["robot", "moving", "driven"])
def test_ill_defined_points(kind, rotations):
    rng = np.random.default_rng([FRAME_KINDS.index(kind), rotations == "exact"])
    for trial in range(3):
        R = random_rotation(rng) if rotations == "random" else exact_rotation(rng)
        states = {"a/f": make_frame(rng, kind, rotation=R), "b/f": make_frame(rng, kind, rotation=R.copy())}
        cases = singular_cases(rng)
        if rotations == "random":  # just above a threshold the rounding of R (1e-16) is
            cases = [c for c in cases if not c[0].endswith(("1e-7", "1e-6"))]  # amplified by 1/eps
        specs = [(name, t, a, b) for name, t, a, b, _ in cases]
        (v, J, r), (rv, rJ, rr) = assert_matches(specs, states)
        for k, (name, t, a, b, zero) in enumerate(cases):
            if zero is not None:
                assert (not J[k].any() and r[k] == 0.0) == zero, name


def test_parallel_lines_fallback_values():
    """The documented parallel-line fallbacks: s1 = 0, s2 = (o1 - o2).n2, distance of o1 to line 2."""
    rng = np.random.default_rng(3)
    states = {"a/f": make_frame(rng, "robot", rotation=np.eye(3)), "b/f": make_frame(rng, "driven", rotation=np.eye(3))}
    o1, o2, d = np.array([0.1, 0.2, 0.3]), np.array([0.5, -0.1, 0.0]), unit([1.0, 2.0, 2.0])
    specs = [(t, t, ("a/f", "line", (o1, d)), ("b/f", "line", (o2, d)))
             for t in ("line_line_distance", "line_line_projection_1", "line_line_projection_2")]
    (v, J, r), _ = assert_matches(specs, states)
    w = (o1 + states["a/f"].position) - (o2 + states["b/f"].position)
    assert v[0] == pytest.approx(np.linalg.norm(w - (w @ d) * d), abs=1e-15)
    assert v[1] == 0.0 and not J[1].any() and r[1] == 0.0
    assert v[2] == pytest.approx(w @ d, abs=1e-15) and J[2].any()


# --- mixed batches ----------------------------------------------------------------------------

@pytest.mark.parametrize("K", [1, 20])
def test_mixed_batch(K):
    """Several types and frames in one batch, primitives shared between expressions."""
    rng = np.random.default_rng(K)
    types = sorted(geo.EXPRESSIONS)
    for _ in range(5):
        states = frame_pool(rng)
        frames = list(states)
        pool = {kind: [(str(rng.choice(frames)), kind, random_local(rng, kind)) for _ in range(3)]
                for kind in geo.PRIMITIVE_KINDS}
        specs = []
        for k in range(K):
            t = types[rng.integers(len(types))] if K < len(types) else types[k % len(types)]
            cls = geo.EXPRESSIONS[t]
            a, b = pool[cls.p1][rng.integers(3)], pool[cls.p2][rng.integers(3)]
            specs.append((f"e{k}", t, a, b))
        assert_matches(specs, states)


@pytest.mark.parametrize("K", [SPARSE_FROM, 150])
def test_large_batch_sums_the_gradient_entries_alone(K):
    """From SPARSE_FROM expressions on, the Jacobians and rates are summed from Gamma's
    non-zero entries only (linear in K): equal to the scalar code and to the dense products
    (to TOL), and the exact zeros of the fallbacks and of a vector read twice are kept."""
    rng = np.random.default_rng(K)
    types = sorted(geo.EXPRESSIONS)
    for _ in range(3):
        states = frame_pool(rng)
        specs = random_specs(rng, types, K, list(states))
        be, out = batch(specs, states)
        assert be._sparse
        assert_matches(specs, states, out=out)
        be._sparse = False  # the dense products on the same evaluator
        v, J, r = be.evaluate(states)
        scale = np.maximum(1.0, np.max(np.abs(np.column_stack((v, J, r))), axis=1))
        assert np.all(np.abs(np.column_stack((J, r)) - np.column_stack(out[1:])) <= TOL * scale[:, None])
        assert np.array_equal(v, out[0])
    # the ill-defined points, repeated up to K expressions
    R = random_rotation(rng)
    states = {"a/f": make_frame(rng, "driven", rotation=R), "b/f": make_frame(rng, "driven", rotation=R.copy())}
    cases = [c for c in singular_cases(rng) if not c[0].endswith(("1e-7", "1e-6"))]
    cases = [(f"{name}#{i}", t, a, b, zero) for i in range(-(-K // len(cases))) for name, t, a, b, zero in cases]
    be, (v, J, r) = batch([c[:4] for c in cases], states)
    assert be._sparse
    for k, (name, t, a, b, zero) in enumerate(cases):
        if zero:
            assert not J[k].any() and r[k] == 0.0, name


def test_same_primitive_twice():
    """One primitive in many expressions, an expression twice, an expression of a primitive with itself."""
    rng = np.random.default_rng(11)
    states = frame_pool(rng)
    tool_p = ("robot/0", "point", np.array([0.0, 0.0, 0.1]))
    tool_z = ("robot/0", "versor", np.array([0.0, 0.0, 1.0]))
    tool_axis = ("robot/0", "line", (np.array([0.0, 0.0, 0.1]), np.array([0.0, 0.0, 1.0])))
    target_x = ("moving/0", "line", (np.zeros(3), np.array([1.0, 0.0, 0.0])))
    target_z = ("moving/0", "versor", np.array([0.0, 0.0, 1.0]))
    target_plane = ("driven/1", "plane", (np.zeros(3), np.array([0.0, 0.0, 1.0])))
    specs = [
        ("pos_x", "point_on_line_projection", target_x, tool_p),
        ("pos_x_again", "point_on_line_projection", target_x, tool_p),
        ("ang", "versor_versor_angle", tool_z, target_z),
        ("ang_self", "versor_versor_angle", tool_z, tool_z),  # 0: fallback
        ("dist_self", "point_point_distance", tool_p, tool_p),  # 0: fallback
        ("axis_tool_point", "line_point_distance", tool_axis, tool_p),  # the point on its own line
        ("axis_axis", "line_line_distance", tool_axis, tool_axis),  # parallel (identical)
        ("plane_tool", "point_plane_distance", target_plane, tool_p),
        ("incident", "incident_angle", target_plane, tool_z),
        ("plane_self", "plane_plane_angle", target_plane, target_plane),
    ]
    (v, J, r), _ = assert_matches(specs, states)
    np.testing.assert_array_equal(J[0], J[1])
    for k in (3, 4, 5, 6, 9):
        assert not J[k].any() and r[k] == 0.0, specs[k][0]


def test_frames_change_between_steps():
    """The reused buffers follow a frame that turns static / loses its twist; results stay fresh."""
    rng = np.random.default_rng(5)
    specs = random_specs(rng, sorted(geo.EXPRESSIONS), 20, ["x/a", "y/b"])
    be = BatchEvaluator(specs, ["x/a", "y/b"], N)
    kinds = [("driven", "robot"), ("static", "moving"), ("robot", "world"), ("world", "static"), ("driven", "driven")]
    kept = []
    for ka, kb in kinds:
        states = {"x/a": make_frame(rng, ka), "y/b": make_frame(rng, kb)}
        out = be.evaluate(states)
        assert_matches(specs, states, out=out)
        kept.append(([o.copy() for o in out], out, states))
    for copies, out, states in kept:  # earlier results were not overwritten by later steps
        for c, o in zip(copies, out):
            np.testing.assert_array_equal(c, o)


def test_frame_order_and_unused_frames():
    rng = np.random.default_rng(2)
    states = frame_pool(rng)
    specs = random_specs(rng, sorted(geo.EXPRESSIONS), 10, ["robot/0", "moving/1"])
    be = BatchEvaluator(specs, ["static/0", "moving/1", "robot/0"], N)
    assert be.frames == ("moving/1", "robot/0")
    used = {f: states[f] for f in be.frames}  # unused frames need not be given
    assert_matches(specs, states, out=be.evaluate(used))
    assert be.keys == tuple(s[0] for s in specs) and be.index[specs[3][0]] == 3


def test_empty_and_errors():
    be = BatchEvaluator([], ["robot/0"], N)
    v, J, r = be.evaluate({})
    assert v.shape == (0,) and J.shape == (0, N) and r.shape == (0,)
    p = ("a/f", "point", (0.0, 0.0, 0.0))
    v_ = ("a/f", "versor", (0.0, 0.0, 1.0))
    with pytest.raises(geo.UnknownExpressionError):
        BatchEvaluator([("k", "point_point_angle", p, p)], ["a/f"], N)
    with pytest.raises(geo.IllegalPrimitiveError):
        BatchEvaluator([("k", "point_point_distance", p, v_)], ["a/f"], N)
    with pytest.raises(ValueError, match="not in frames"):
        BatchEvaluator([("k", "point_point_distance", p, p)], ["b/f"], N)
    with pytest.raises(ValueError, match="non-zero"):
        BatchEvaluator([("k", "versor_versor_angle", v_, ("a/f", "versor", (0.0, 0.0, 0.0)))], ["a/f"], N)
    with pytest.raises(ValueError, match="unique"):
        BatchEvaluator([("k", "point_point_distance", p, p)] * 2, ["a/f"], N)


def test_unnormalised_versors_are_normalised_like_versor_in_world():
    rng = np.random.default_rng(4)
    states = {"a/f": make_frame(rng, "driven")}
    specs = [("ang", "versor_versor_angle", ("a/f", "versor", (0.0, 0.0, 2.0)), ("a/f", "versor", (1.0, 1.0, 0.3))),
             ("proj", "point_on_line_projection", ("a/f", "line", ((0.1, 0, 0), (3.0, 0, 0))),
              ("a/f", "point", (1, 2, 3)))]
    assert_matches(specs, states)


# --- the shipped drawer program ---------------------------------------------------------------

def _approach_expressions(program) -> list[str]:
    task = program.tasks["approach"]
    names = []
    for c in list(task.safety) + list(task.primary) + list(task.auxiliary):
        names.append(program.constraints[c].expression)
    names += [program.monitors[m].expression for m in task.monitors]
    geometric = [e for e in dict.fromkeys(names) if program.expressions[e].type != "joint"]
    return geometric


def test_drawer_approach_specs_match_scalar():
    from controller.language import load_program
    program = load_program(DRAWER)
    names = _approach_expressions(program)
    assert len(names) == 9
    specs, frames = specs_from_program(program, names)
    assert set(frames) == {"robot/tool", "robot/finger_left", "robot/finger_right", "chest/handle"}
    rng = np.random.default_rng(9)
    for handle in ("static", "moving"):
        states = {f: make_frame(rng, "robot", n=8) for f in frames if f.startswith("robot/")}
        states["chest/handle"] = make_frame(rng, handle, n=8)
        assert_matches(specs, states, n=8)


def test_drawer_approach_matches_the_controller():
    """specs_from_program + BatchEvaluator == TaskController.expression_value (panda, drawer)."""
    erd = pytest.importorskip("example_robot_data")
    pytest.importorskip("pinocchio")
    from controller.controller import TaskController
    from controller.kinematics import FrameAlias, RobotKinematics
    from controller.language import load_program

    arm = [f"panda_joint{i}" for i in range(1, 8)]
    kin = RobotKinematics(str(erd.load("panda").urdf), controlled_joints=arm + ["panda_finger_joint1"],
                          mimic={"panda_finger_joint2": ("panda_finger_joint1", 1.0, 0.0)},
                          aliases={"tool": FrameAlias("panda_hand_tcp"), "finger_left": FrameAlias("panda_leftfinger"),
                                   "finger_right": FrameAlias("panda_rightfinger")})
    handle_R = np.array([[-1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 1.0, 0.0]])
    program = load_program(DRAWER)
    tc = TaskController(program, kin, objects=lambda name: (np.array([0.6, 0.0, 0.8]), handle_R,
                                                            np.array([0.05, 0.0, 0.0]), np.array([0.0, 0.0, 0.1])))
    names = _approach_expressions(program)
    specs, frames = specs_from_program(program, names)
    be = BatchEvaluator(specs, frames, kin.n)
    rng = np.random.default_rng(0)
    for _ in range(5):
        q = np.r_[rng.uniform(-1.5, 1.5, size=7), 0.02]
        kin.set_ordered_positions(kin.controlled_joints, q)
        tc.new_step()
        states = {f: kin.frame_state(f) for f in frames if f.startswith("robot/")}
        states["chest/handle"] = FrameState(np.array([0.6, 0.0, 0.8]), handle_R, np.zeros((6, kin.n)),
                                            np.array([0.05, 0.0, 0.0, 0.0, 0.0, 0.1]), static=True)
        v, J, r = be.evaluate(states)
        for k, name in enumerate(names):
            ref = tc.expression_value(name)
            assert v[k] == pytest.approx(ref.value, abs=1e-12)
            np.testing.assert_allclose(J[k], ref.jacobian, rtol=0, atol=1e-12)
            assert r[k] == pytest.approx(ref.rate_ff, abs=1e-12)
