"""All the geometric expressions of a task, evaluated in a handful of numpy calls per step.

:mod:`controller.geometry` evaluates one expression at a time on Python floats (~5 us each
plus ~5 us per frame).  :class:`BatchEvaluator` is built once per task from the expression
specs and evaluates them all at once, with the same math, thresholds and fallbacks.

Chain rule
----------
Every world vector v_i a task reads is fixed in one object frame f(i) with world rotation R
and origin o; its lever l_i = R l_local (the rotated local vector) gives its motion from the
frame twist t_f = (v, w) = J_f qdot + twist_ff_f (LOCAL_WORLD_ALIGNED)::

    point  p_i = l_i + o:  dp_i/dt = v + w x l_i  = [ I  -[l_i]x] t_f
    versor n_i = l_i:      dn_i/dt =     w x n_i  = [ 0  -[n_i]x] t_f        (B_i, 3 x 6)

With the expression gradients g_ki = dy_k/dv_i (3,), dy_k/dt = sum_i g_ki^T B_i t_f(i), so for
all K expressions at once::

    [jacobians | rates] = Gamma @ B @ T        (K, n + 1)

    Gamma (K, 3N)   the gradients, g_ki in columns 3i..3i+2 (summed if v_i is read twice);
    B     (3N, 6F)  block (i, f(i)) = B_i: constant but for the -[l_i]x entries;
    T     (6F, n+1) block f = [J_f | twist_ff_f].

One step therefore is

1. per frame, small writes: [R^T; o] into ``H`` (4F, 3) and [J | twist_ff] into ``T``
   (the Jacobian is skipped for a static frame, the twist for a frame without known motion);
2. all levers and world points in one product ``X = L @ H`` (L constant: the local
   coordinates in the frame's columns, a homogeneous 1 for the world points);
3. per expression *family* one vectorised kernel over all its expressions, on
   ``X.take(rows)``: the values and the gradients, with the scalar code's fallbacks;
4. Gamma by one ``np.bincount`` of all the gradients, the levers ``put`` into B, two products
   (from ``SPARSE_FROM`` expressions on, Gamma's non-zero entries times the rows of B @ T).

No per-vector (3, n) Jacobian is ever formed.  The results equal the scalar ones up to
rounding (~1e-16 relative to the terms), except within rounding of a threshold (where the
scalar code itself jumps to its fallback).

Families
--------
* ``distance`` (o, n, p): line_point_distance, and point_point_distance as the case n = 0
  (then s = 0 and r = w exactly);
* ``projection`` (o, n, p): point_on_line_projection and point_plane_distance;
* ``line_line`` (o1, n1, o2, n2): line_line_distance, line_line_projection_1/2;
* ``angle`` (a, b): versor_versor_angle, incident_angle (plane normal, versor),
  plane_plane_angle (both normals).

An evaluator holds reused buffers: it is not thread-safe.  The returned arrays are fresh at
every call (callers may keep them).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import partial
from typing import Callable, Mapping, Sequence

import numpy as np

from .frames import ZERO_TWIST, FrameState
from .geometry import DISTANCE_EPS, PARALLEL_EPS, SIN_EPS, check_primitive_kinds

__all__ = ["BatchEvaluator", "FAMILIES", "TYPES", "specs_from_program"]

SPARSE_FROM = 64  # expressions from which Gamma's non-zero entries are used alone (see BatchEvaluator)

_P1 = np.array((1, 2, 0))
_P2 = np.array((2, 0, 1))
_ONES33 = np.ones((3, 3))

# numpy costs ~0.25 us per same-shape ufunc on tiny arrays but ~0.75 us once it broadcasts or
# reduces: the kernels therefore keep every per-expression scalar replicated in 3 columns,
# (K, 3) like the vectors, and take dot products with ndarray.dot (the fastest product).


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise a x b of (..., 3) arrays (np.cross costs ~15 us; this ~2 us).

    Same operations and order as the scalar code: c0 = a1 b2 - a2 b1, etc.
    """
    return a.take(_P1, -1) * b.take(_P2, -1) - a.take(_P2, -1) * b.take(_P1, -1)


def _dot3(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise a.b of (..., 3) arrays, replicated in 3 columns (same shape as a)."""
    return (a * b).dot(_ONES33)


def _inverse(x: np.ndarray, ok: np.ndarray) -> np.ndarray:
    """1 / x where ``ok``, exactly 0 elsewhere (1 / inf), without a division warning."""
    return np.reciprocal(np.where(ok, x, np.inf))


# ------------------------------------------------------------------------------------------
# Kernels: V (S, K, 3) holds the S slot vectors of K expressions; each kernel returns the
# values (K,) and the gradients dy/d(slot vector), one (K, 3) array per slot.
# ------------------------------------------------------------------------------------------
def distance_kernel(V: np.ndarray) -> tuple[np.ndarray, list[np.ndarray]]:
    """Point-line distance (a point-point distance is the case n = 0).  Slots (o, n, p).

    w = p - o, s = w.n, r = w - s n, y = |r|;  with u = r / y:
    dy/dp = u,  dy/do = -u,  dy/dn = -s u.
    Cone at y = 0: for y < DISTANCE_EPS the gradients (hence Jacobian and rate) are zero.
    """
    o, n, p = V[0], V[1], V[2]
    w = p - o
    s = _dot3(w, n)
    r = w - s * n
    y = np.sqrt(_dot3(r, r))
    u = r * _inverse(y, y >= DISTANCE_EPS)
    return y[:, 0], [-u, -(s * u), u]


def projection_kernel(V: np.ndarray) -> tuple[np.ndarray, list[np.ndarray]]:
    """Signed projection of a point on a line / signed distance from a plane.  Slots (o, n, p).

    y = (p - o).n;  dy/do = -n,  dy/dn = p - o,  dy/dp = n.  Smooth everywhere.
    """
    o, n, p = V[0], V[1], V[2]
    w = p - o
    return (w * n).dot(_ONES33[0]), [-n, w, n]


def angle_kernel(V: np.ndarray) -> tuple[np.ndarray, list[np.ndarray]]:
    """theta = atan2(|a x b|, a.b) in [0, pi].  Slots (a, b), any non-zero vectors.

    d theta/da = -(b - (a.b / |a|^2) a) / |a x b|,  d theta/db = -(a - (a.b / |b|^2) b) / |a x b|.
    At 0 and pi (|a x b| < SIN_EPS |a||b|) the gradients are zero.
    """
    a, b = V[0], V[1]
    c = _cross(a, b)
    sn = np.sqrt(_dot3(c, c))  # |a||b| sin(theta)
    cs = _dot3(a, b)  # |a||b| cos(theta)
    aa, bb = _dot3(a, a), _dot3(b, b)
    inv = _inverse(sn, sn >= SIN_EPS * np.sqrt(aa * bb))
    return np.arctan2(sn[:, 0], cs[:, 0]), [(cs / aa * a - b) * inv, (cs / bb * b - a) * inv]


def line_line_kernel(V: np.ndarray, segments: Sequence[tuple[str, slice]]) -> tuple[np.ndarray, list[np.ndarray]]:
    """Closest points f1 = o1 + s1 n1, f2 = o2 + s2 n2 of two lines.  Slots (o1, n1, o2, n2).

    w = o1 - o2, b = n1.n2, m = n1 x n2, k = |m|^2, P = w.n1, Q = w.n2:
    s1 = (b Q - P) / k,  s2 = (Q - b P) / k,  r = f1 - f2 = (w.m / k) m.
    Parallel lines (k < PARALLEL_EPS^2): s1 = 0, s2 = Q, r = w - Q n2.
    With gw = dy/do1 = -dy/do2, the rows of ``segments`` (type name, contiguous slice) get

    * line_line_distance: y = |r|, u = r / y, gw = u, dy/dn1 = s1 u, dy/dn2 = -s2 u
      (zero for y < DISTANCE_EPS);
    * line_line_projection_1: y = s1, gw = -(n1 - b n2) / k, dy/dn1 = -(r - b s1 n2) / k,
      dy/dn2 = (s2 n1 + b r) / k; parallel: y = 0, zero gradients;
    * line_line_projection_2: y = s2, gw = (n2 - b n1) / k, dy/dn1 = (s1 n2 - b r) / k,
      dy/dn2 = (r + b s2 n1) / k; parallel: y = Q, gw = n2, dy/dn1 = 0, dy/dn2 = w.
    """
    o1, n1, o2, n2 = V[0], V[1], V[2], V[3]
    w = o1 - o2
    b = _dot3(n1, n2)
    m = _cross(n1, n2)
    k = _dot3(m, m)
    P, Q = _dot3(w, n1), _dot3(w, n2)
    par = k < PARALLEL_EPS * PARALLEL_EPS
    kk = np.where(par, 1.0, k)  # a safe divisor
    ik = _inverse(k, ~par)  # 1/k, 0 when parallel (zero gradients)
    s1 = np.where(par, 0.0, (b * Q - P) / kk)
    s2 = np.where(par, Q, (Q - b * P) / kk)
    r = np.where(par, w - Q * n2, _dot3(w, m) / kk * m)
    y = np.empty_like(k)
    gw, gn1, gn2 = np.empty_like(w), np.empty_like(w), np.empty_like(w)
    for name, sl in segments:
        bs, iks, s1s, s2s, a, c, rs = b[sl], ik[sl], s1[sl], s2[sl], n1[sl], n2[sl], r[sl]
        if name == "line_line_distance":
            ys = np.sqrt(_dot3(rs, rs))
            u = rs * _inverse(ys, ys >= DISTANCE_EPS)
            y[sl], gw[sl], gn1[sl], gn2[sl] = ys, u, s1s * u, -s2s * u
        elif name == "line_line_projection_1":  # parallel rows: ik = 0 -> zero gradients
            y[sl] = s1s
            gw[sl] = -(a - bs * c) * iks
            gn1[sl] = -(rs - bs * s1s * c) * iks
            gn2[sl] = (s2s * a + bs * rs) * iks
        else:  # line_line_projection_2
            ps = par[sl]
            y[sl] = s2s
            gw[sl] = np.where(ps, c, (c - bs * a) * iks)
            gn1[sl] = (s1s * c - bs * rs) * iks  # parallel: 0
            gn2[sl] = np.where(ps, w[sl], (rs + bs * s2s * a) * iks)
    return y[:, 0], [gw, gn1, -gw, gn2]


@dataclass(frozen=True)
class _TypeInfo:
    family: str
    # slot -> (argument 0/1, vector 0/1 of that primitive) or None for the zero vector;
    # a primitive's vectors: point (p,), versor (n,), line/plane (origin, direction/normal)
    slots: tuple


_P, _N = (0, 0), (0, 1)  # first argument: its point / origin, its direction / normal
_Q, _M = (1, 0), (1, 1)  # second argument
TYPES: dict[str, _TypeInfo] = {
    "point_point_distance": _TypeInfo("distance", (_P, None, _Q)),
    "line_point_distance": _TypeInfo("distance", (_P, _N, _Q)),
    "point_on_line_projection": _TypeInfo("projection", (_P, _N, _Q)),
    "point_plane_distance": _TypeInfo("projection", (_P, _N, _Q)),
    "line_line_distance": _TypeInfo("line_line", (_P, _N, _Q, _M)),
    "line_line_projection_1": _TypeInfo("line_line", (_P, _N, _Q, _M)),
    "line_line_projection_2": _TypeInfo("line_line", (_P, _N, _Q, _M)),
    "versor_versor_angle": _TypeInfo("angle", (_P, _Q)),
    "incident_angle": _TypeInfo("angle", (_N, _Q)),
    "plane_plane_angle": _TypeInfo("angle", (_N, _M)),
}

FAMILIES: dict[str, Callable] = {
    "distance": distance_kernel,
    "projection": projection_kernel,
    "line_line": line_line_kernel,
    "angle": angle_kernel,
}


def _vec3(x, what: str) -> tuple[float, float, float]:
    a = np.asarray(x, dtype=float)
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        raise ValueError(f"{what} must be a finite 3-vector, got {x!r}")
    return tuple(a.tolist())


def _versor3(x, what: str) -> tuple[float, float, float]:
    """Normalised like geometry.versor_in_world (unchanged within 1e-14 of unit norm)."""
    a = np.asarray(_vec3(x, what))
    norm2 = float(a @ a)
    if not norm2 > 0.0:
        raise ValueError(f"{what} must be a non-zero 3-vector, got {x!r}")
    if abs(norm2 - 1.0) > 1e-14:
        a = a / math.sqrt(norm2)
    return tuple(a.tolist())


class _Layout:
    """The distinct local points and versors of one frame (a vector used twice is stored once)."""

    def __init__(self):
        self.points: list[tuple] = []
        self.versors: list[tuple] = []

    @staticmethod
    def _index(items: list, value: tuple) -> int:
        if value not in items:
            items.append(value)
        return items.index(value)

    def add(self, kind: str, local, what: str) -> list[tuple[str, int]]:
        """The (point|versor, index) of each vector of the entity."""
        if kind == "point":
            return [("point", self._index(self.points, _vec3(local, what)))]
        if kind == "versor":
            return [("versor", self._index(self.versors, _versor3(local, what)))]
        if kind in ("line", "plane"):
            origin, direction = local
            return [("point", self._index(self.points, _vec3(origin, f"{what} origin"))),
                    ("versor", self._index(self.versors, _versor3(direction, f"{what} direction")))]
        raise ValueError(f"{what}: unknown primitive kind {kind!r}")


class BatchEvaluator:
    """Evaluates a fixed list of geometric expressions on the frames of a task.

    ``specs``: ``(key, type_name, (frame1, kind1, local1), (frame2, kind2, local2))`` with
    kind in point/versor/line/plane and local the entity's coordinates in its frame: point
    (3,) [m], versor (3,) (normalised), line/plane (origin (3,), direction/normal (3,)).
    ``frames``: the object frame names, in the order they are read (each spec frame must be
    listed; frames no spec uses are dropped, see :attr:`frames`).  ``n``: joint variables.

    :meth:`evaluate` returns (values (K,), jacobians (K, n), rates (K,)) in spec order, with
    dy/dt = jacobian @ qdot + rate, exactly like ``EXPRESSIONS[type].evaluate``.
    """

    def __init__(self, specs: Sequence[tuple], frames: Sequence[str], n: int):
        frames = list(frames)
        if len(set(frames)) != len(frames):
            raise ValueError(f"frames listed twice in {frames}")
        self.n = n = int(n)
        self.keys: tuple = tuple(s[0] for s in specs)
        if len(set(self.keys)) != len(self.keys):
            raise ValueError("expression keys must be unique")
        self.index: dict = {key: i for i, key in enumerate(self.keys)}
        self.types: tuple[str, ...] = tuple(s[1] for s in specs)
        K = len(specs)

        # 1. distinct local vectors per frame, and the (frame, point|versor, index) of every slot
        layouts: dict[str, _Layout] = {}
        slot_refs: list[list] = []  # per spec: the (frame, kind, i) of each family slot, or None
        for key, type_name, *prims in specs:
            check_primitive_kinds(type_name, prims[0][1], prims[1][1])  # Unknown/IllegalPrimitive errors
            vecs = []
            for j, (frame, kind, local) in enumerate(prims):
                if frame not in frames:
                    raise ValueError(f"{key}: frame {frame!r} is not in frames {frames}")
                vecs.append([(frame,) + v for v in
                             layouts.setdefault(frame, _Layout()).add(kind, local, f"{key} p{j + 1}")])
            slot_refs.append([None if s is None else vecs[s[0]][s[1]] for s in TYPES[type_name].slots])
        self.frames: tuple[str, ...] = tuple(f for f in frames if f in layouts)
        F = len(self.frames)

        # 2. rows of X = L @ H: the levers of all N vectors (frame blocks: points, versors),
        #    then the world points, then one zero vector (the n of a point-point distance)
        lever_row, value_row = {}, {}
        N = sum(len(layouts[f].points) + len(layouts[f].versors) for f in self.frames)
        n_pts = sum(len(layouts[f].points) for f in self.frames)
        L = np.zeros((N + n_pts + 1, 4 * F))
        B = np.zeros((3 * N, 6 * F))
        skew_pos, skew_src, skew_sign = [], [], []
        i, j = 0, N
        for fi, f in enumerate(self.frames):
            c = 4 * fi
            for kind in ("point", "versor"):
                for vi, local in enumerate(getattr(layouts[f], kind + "s")):
                    L[i, c:c + 3] = local
                    lever_row[f, kind, vi] = value_row[f, kind, vi] = i
                    if kind == "point":
                        L[j, c:c + 3] = local
                        L[j, c + 3] = 1.0
                        value_row[f, kind, vi] = j
                        j += 1
                        B[3 * i:3 * i + 3, 6 * fi:6 * fi + 3] = np.eye(3)
                    # -[l]x = ((0, l2, -l1), (-l2, 0, l0), (l1, -l0, 0)) at columns 6 f + 3 ..
                    for row, col, comp, sign in ((0, 1, 2, 1.0), (0, 2, 1, -1.0), (1, 0, 2, -1.0),
                                                 (1, 2, 0, 1.0), (2, 0, 1, 1.0), (2, 1, 0, -1.0)):
                        skew_pos.append((3 * i + row) * 6 * F + 6 * fi + 3 + col)
                        skew_src.append(3 * i + comp)
                        skew_sign.append(sign)
                    i += 1
        zero = N + n_pts
        self._L, self._B = L, B
        self._skew_pos, self._skew_src = np.array(skew_pos, np.intp), np.array(skew_src, np.intp)
        self._skew_sign = np.array(skew_sign)

        # 3. kernel groups (families in FAMILIES order; line-line rows sorted by type so that
        #    each type is a contiguous slice) and where each gradient entry goes in Gamma
        self._groups: list[tuple[Callable, np.ndarray]] = []  # (kernel, slot rows of X (S, K_g))
        flat: list[int] = []
        dummy = K * 3 * N  # the bin of the zero vector's (zero) gradients, dropped
        order: list[int] = []
        for family, kernel in FAMILIES.items():
            rows = [r for r in range(K) if TYPES[self.types[r]].family == family]
            if not rows:
                continue
            if family == "line_line":
                rows.sort(key=lambda r: list(TYPES).index(self.types[r]))
                segments, start = [], 0
                for t in dict.fromkeys(self.types[r] for r in rows):
                    count = sum(self.types[r] == t for r in rows)
                    segments.append((t, slice(start, start + count)))
                    start += count
                kernel = partial(kernel, segments=tuple(segments))
            n_slots = len(slot_refs[rows[0]])
            idx = np.empty((n_slots, len(rows)), dtype=np.intp)
            for s in range(n_slots):
                for g, r in enumerate(rows):
                    ref = slot_refs[r][s]
                    idx[s, g] = zero if ref is None else value_row[ref]
                    flat += [dummy] * 3 if ref is None else [r * 3 * N + 3 * lever_row[ref] + c for c in range(3)]
            self._groups.append((kernel, idx))
            order += rows
        self._flat = np.array(flat, dtype=np.intp)
        self._gamma_size, self._gamma_shape = dummy + 1, (K, 3 * N)
        self._order = np.argsort(np.array(order, dtype=np.intp))
        self.K = K
        # Many expressions: Gamma (K, 3N) is mostly zeros (<= 12 entries a row) and the dense
        # Gamma @ B costs O(K N F), quadratic in the task size.  Then the step keeps Gamma's
        # non-zero entries only (the same bincount sums, over the distinct (expression, row)
        # pairs: a vector read twice still cancels exactly), forms BT = B @ T (3N, n + 1) and
        # sums each expression's entries times their rows of BT (pairs sorted by expression,
        # one reduceat): linear in K, equal to the dense products up to rounding.  Tasks of
        # usual size (tens of expressions) keep the dense products: a few µs there, and their
        # rounding unchanged.
        self._sparse = K >= SPARSE_FROM
        self._sp_keep = np.flatnonzero(self._flat < dummy)  # the zero vector's entries are dropped
        pairs, self._sp_pair = np.unique(self._flat[self._sp_keep], return_inverse=True)  # sorted: r, then row
        expr_of, self._sp_rows = np.divmod(pairs, max(3 * N, 1))
        self._sp_starts = np.searchsorted(expr_of, np.arange(K))  # every expression has entries
        self._sp_npairs = len(pairs)

        # 4. per-step buffers: H = [R_f^T; o_f] blocks, T = [J_f | twist_ff_f] blocks, and the
        #    per-frame views written at each step
        self._H = np.zeros((4 * F, 3))
        self._T = np.zeros((6 * F, n + 1))
        self._slots = [(name, self._H[4 * f:4 * f + 3], self._H[4 * f + 3], self._T[6 * f:6 * f + 6, :n],
                        self._T[6 * f:6 * f + 6, n]) for f, name in enumerate(self.frames)]
        self._j_set = [False] * F  # the T block holds a non-zero Jacobian / twist
        self._t_set = [False] * F

    def __repr__(self) -> str:
        return f"BatchEvaluator({self.K} expressions, frames={list(self.frames)}, n={self.n})"

    def _load_frames(self, frame_states: Mapping[str, FrameState]) -> None:
        """Write every frame's pose into H and its [J | twist_ff] into T."""
        j_set, t_set = self._j_set, self._t_set
        for f, (name, HR, Ho, TJ, Tt) in enumerate(self._slots):
            fs = frame_states[name]
            HR[...] = fs.rotation.T
            Ho[...] = fs.position
            if not fs.static:
                TJ[...] = fs.jacobian
                j_set[f] = True
            elif j_set[f]:  # static now: the block must be zero again
                TJ[...] = 0.0
                j_set[f] = False
            tw = fs.twist_ff
            if tw is not ZERO_TWIST:
                Tt[...] = tw
                t_set[f] = True
            elif t_set[f]:
                Tt[...] = 0.0
                t_set[f] = False

    def evaluate(self, frame_states: Mapping[str, FrameState]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(values (K,), jacobians (K, n), rates (K,)) in spec order, for these frame states.

        ``frame_states[name]`` is read for every name of :attr:`frames`.
        """
        n = self.n
        if not self.K:
            return np.zeros(0), np.zeros((0, n)), np.zeros(0)
        self._load_frames(frame_states)
        X = self._L.dot(self._H)  # (levers, world points, zero vector) (N + Np + 1, 3)
        ys, grads = [], []
        for kernel, idx in self._groups:
            y, gs = kernel(X.take(idx, 0))
            ys.append(y)
            grads += gs
        g = np.concatenate(grads).ravel()
        B = self._B
        B.put(self._skew_pos, X.ravel().take(self._skew_src) * self._skew_sign)  # -[l_i]x blocks
        if self._sparse:  # (see __init__)
            gamma = np.bincount(self._sp_pair, g.take(self._sp_keep), minlength=self._sp_npairs)
            terms = B.dot(self._T).take(self._sp_rows, 0) * gamma[:, None]
            JR = np.add.reduceat(terms, self._sp_starts, 0)  # (K, n + 1): [jacobian | rate]
        else:
            gamma = np.bincount(self._flat, g, minlength=self._gamma_size)
            JR = gamma[:-1].reshape(self._gamma_shape).dot(B).dot(self._T)  # (K, n + 1): [jacobian | rate]
        values = (ys[0] if len(ys) == 1 else np.concatenate(ys)).take(self._order)
        return values, JR[:, :n], JR[:, n]


def _entity_local(entity):
    """(kind, local coordinates) of a language entity (point/versor/line/plane)."""
    t = entity.type
    if t in ("point", "versor"):
        return t, entity.coords()
    direction = entity.direction if t == "line" else entity.normal
    return t, (entity.origin.as_tuple(), direction.as_tuple())


def specs_from_program(program, names: Sequence[str]) -> tuple[list[tuple], list[str]]:
    """(specs, frames) of the geometric expressions ``names`` of a language Program.

    Primitive references may be names of ``program.primitives`` or inline primitives;
    ``frames`` lists every object frame they use, in first-use order.
    """
    specs, frames = [], []
    for name in names:
        expr = program.expressions[name]
        prims = []
        for ref in (expr.p1, expr.p2):
            prim = program.primitives[ref] if isinstance(ref, str) else ref
            prims.append((prim.object_frame,) + _entity_local(prim.entity))
            if prim.object_frame not in frames:
                frames.append(prim.object_frame)
        specs.append((name, expr.type, prims[0], prims[1]))
    return specs, frames
