"""Strict-priority hierarchical QP over joint velocities, with two solver back ends.

Levels (§6.1 of the paper): the *hard* rows (safety constraints) and the joint velocity
box must hold; then each soft level k (primary, then auxiliary) is solved as

    minimise_{q̇, s}   ½ ε ‖q̇‖² + ½ Σ_i w_i s_i²
    subject to        l_h ≤ A_h q̇ ≤ u_h                       (safety, hard)
                      q̇_min ≤ q̇ ≤ q̇_max                       (joint velocity box)
                      l_j + s*_j − τ ≤ A_j q̇ ≤ u_j + s*_j + τ    (every higher soft level j)
                      l_k ≤ A_k q̇ − s ≤ u_k                     (this level, slack s)

where s*_j is the optimal slack found at level j (zero for a satisfied inequality, the
residual of an unreachable equality) and τ a small tolerance for the solver's accuracy.
Fixing the higher levels' rows at their optimum is what makes the hierarchy strict: an
auxiliary constraint can only use the freedom the primary ones leave.  ε is a small damping
that keeps the problem strictly convex (and the solution bounded near singularities).

Back ends share one interface (:class:`DenseQPSolver`): ``daqp`` (dual active set, dense)
and ``osqp`` (ADMM, sparse; used through its direct API with a fixed sparsity pattern per
problem structure, matrices updated in place and warm-started).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np
import scipy.sparse as sp
from scipy.linalg.lapack import dpotrf

INF = 1e20  # a bound this large is no bound (both back ends accept it)


class QPError(RuntimeError):
    """A QP had no solution (infeasible hard constraints, or the solver failed)."""


class DenseQPSolver:
    """minimise ½ zᵀHz + fᵀz  s.t.  z_lo ≤ z ≤ z_hi,  lo ≤ A z ≤ hi."""

    name = "abstract"
    tolerance = 1e-7  # accuracy to allow when fixing a solved level
    exact = False  # inexact solvers get solved levels fixed through an orthonormal basis

    def solve(self, H, f, A, lo, hi, z_lo, z_hi, *, dense_cols: int | None = None, key=None,
              packed=None) -> np.ndarray:
        """``dense_cols``: the leading columns of A that may hold any value (the rest keep
        A's pattern); ``key`` names the problem (a level) for solvers that keep state;
        ``packed`` (optional): (z_lo ‖ lo, z_hi ‖ hi) as two arrays, when the caller keeps
        the bounds that way (z_lo, lo, ... are then views of them)."""
        raise NotImplementedError


class DaqpSolver(DenseQPSolver):
    """daqp: dual active-set, exact on small dense problems."""

    name = "daqp"
    tolerance = 1e-7
    exact = True  # an active-set solution: clearly independent rows can be fixed as they are

    def __init__(self):
        import daqp  # noqa: F401  (fail early if missing)

        self._daqp = daqp
        self._sense: dict[int, np.ndarray] = {}

    def solve(self, H, f, A, lo, hi, z_lo, z_hi, *, dense_cols=None, key=None, packed=None):
        if packed is not None:  # daqp takes the variable bounds first: no copy needed
            bl, bu = packed
        else:
            bu = np.concatenate((z_hi, hi))
            bl = np.concatenate((z_lo, lo))
        sense = self._sense.get(bu.shape[0])
        if sense is None:
            sense = self._sense[bu.shape[0]] = np.zeros(bu.shape[0], dtype=np.int32)
        x, _fval, exitflag, _info = self._daqp.solve(H, f, A, bu, bl, sense)
        if exitflag < 1:
            raise QPError(f"daqp exit flag {exitflag} ({'infeasible' if exitflag == -1 else 'failed'})")
        return x


class OsqpSolver(DenseQPSolver):
    """osqp through its direct API: fixed sparsity per problem shape, warm-started updates."""

    name = "osqp"
    tolerance = 1e-4  # ADMM is accurate to ~eps; fixing a level tighter than that is infeasible

    def __init__(self, *, eps: float = 1e-6, max_iter: int = 4000):
        import osqp  # noqa: F401

        self._osqp = osqp
        self._eps = eps
        self._max_iter = max_iter
        self._cache: dict[tuple, tuple] = {}

    def solve(self, H, f, A, lo, hi, z_lo, z_hi, *, dense_cols=None, key=None, packed=None):
        nz, m = H.shape[0], A.shape[0]
        cache_key = (key, nz, m)  # one workspace per level: warm starts from that level's last solve
        # osqp has no variable bounds: they are rows on top of A; unbounded variables (the
        # slacks) need none
        bounded = (z_lo > -INF) | (z_hi < INF)
        l = np.concatenate((z_lo[bounded], lo))
        u = np.concatenate((z_hi[bounded], hi))
        l[l <= -INF] = -np.inf  # osqp treats only ±inf (≥ 1e30) as no bound
        u[u >= INF] = np.inf
        entry = self._cache.get(cache_key)
        pattern = bounded.tobytes()
        if entry is None or entry[3] != pattern:
            full_A = np.vstack((np.eye(nz)[bounded], A))
            P_mask = np.triu(np.ones((nz, nz), dtype=bool)) & (np.abs(np.triu(H)) > 0)
            # structural pattern: the leading (joint velocity) columns may take any value
            # later, the slack columns keep their pattern (an identity block)
            A_mask = full_A != 0
            if dense_cols is None:
                A_mask[:] = True
            else:
                A_mask[bounded.sum():, :dense_cols] = True
            P = _csc_from_mask(np.triu(H), P_mask)
            Am = _csc_from_mask(full_A, A_mask)
            solver = self._osqp.OSQP()
            solver.setup(P, f, Am, l, u, verbose=False, polishing=True, warm_starting=True,
                         eps_abs=self._eps, eps_rel=self._eps, max_iter=self._max_iter)
            # per-solve updates: the identity rows of full_A are kept (only A is rewritten)
            # and the values are gathered with precomputed flat indices (one take each)
            entry = self._cache[cache_key] = (solver, _csc_index(P_mask), _csc_index(A_mask), pattern, full_A,
                                              full_A.shape[0] - m)
        else:
            solver, P_idx, A_idx, _, full_A, n_bounded = entry
            full_A[n_bounded:] = A
            # P_mask lies in the upper triangle: H's entries there are triu(H)'s
            solver.update(q=f, l=l, u=u, Px=H.take(P_idx), Ax=full_A.take(A_idx))
        try:
            res = solver.solve(raise_error=False)  # statuses are handled here, not raised
        except Exception as exc:  # osqp's own errors become QP failures (a fault, not a crash)
            raise QPError(f"osqp: {exc}") from None
        status = res.info.status_val
        if status not in (1, 2):  # solved, solved inaccurate
            raise QPError(f"osqp status {res.info.status}")
        return np.array(res.x)  # a copy: the next solve may reuse osqp's buffer


def _csc_index(mask: np.ndarray) -> np.ndarray:
    """Flat (C-order) indices of mask's entries in CSC (column-major) order: M.take(idx) are
    the values of M at mask as a CSC matrix stores them (= M.T[mask.T])."""
    cols, rows = np.nonzero(mask.T)  # sorted by column, then row
    return rows * mask.shape[1] + cols


def _csc_from_mask(M: np.ndarray, mask: np.ndarray) -> sp.csc_matrix:
    rows_t, cols_t = np.nonzero(mask.T)  # sorted by column, then row
    indices = cols_t  # row indices of the original matrix
    counts = np.bincount(rows_t, minlength=M.shape[1])
    indptr = np.concatenate(([0], np.cumsum(counts)))
    return sp.csc_matrix((M.T[mask.T], indices, indptr), shape=M.shape)


SOLVERS = {"daqp": DaqpSolver, "osqp": OsqpSolver}


def _well_conditioned_rows(A: np.ndarray, ratio: float = 1e-3) -> bool:
    """Whether the rows of A are clearly independent: the Cholesky factor of A Aᵀ has no
    diagonal entry below ``ratio`` times the largest (~1.5 µs, against ~15 for an SVD).

    LAPACK's potrf is called directly: np.linalg.cholesky's wrapper costs ~5 µs more on
    these tiny matrices.  Same factorisation (the upper factor: its diagonal is the lower
    one's); info > 0 where numpy would raise (not positive definite)."""
    c, info = dpotrf(A.dot(A.T))
    if info != 0:
        return False
    d = c.diagonal().tolist()  # (Python's min / max: ~3x cheaper than numpy's on 10 entries)
    # OpenBLAS's potrf can return info 0 with NaN pivots: NaN means not well conditioned
    return min(d) > ratio * max(d) and not math.isnan(sum(d))


def make_solver(name: str) -> DenseQPSolver:
    try:
        return SOLVERS[name]()
    except KeyError:
        raise ValueError(f"unknown QP solver {name!r} (known: {', '.join(SOLVERS)})") from None


@dataclass
class Level:
    """Rows lo ≤ A q̇ ≤ hi of one priority level, with a weight per row."""

    A: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    weight: np.ndarray

    @staticmethod
    def empty(n: int) -> "Level":
        return Level(np.zeros((0, n)), np.zeros(0), np.zeros(0), np.zeros(0))

    @property
    def size(self) -> int:
        return self.A.shape[0]


@dataclass
class HierarchyResult:
    qdot: np.ndarray
    slacks: list[np.ndarray] = field(default_factory=list)  # optimal slack per soft level
    truncated_at: int | None = None  # index of the first soft level that could not be solved


class HierarchicalQP:
    """Solves hard rows + a sequence of soft levels lexicographically (see module doc)."""

    def __init__(self, n: int, *, solver: DenseQPSolver | str = "daqp", damping: float = 1e-5):
        self.n = n
        self.solver = make_solver(solver) if isinstance(solver, str) else solver
        self.damping = damping
        self._workspaces: dict = {}

    def solve(self, hard: Level, soft: Sequence[Level], qdot_lo: np.ndarray, qdot_hi: np.ndarray) -> HierarchyResult:
        n, tol, solver = self.n, self.solver.tolerance, self.solver
        levels = [lvl for lvl in soft if lvl.A.shape[0]] or [Level.empty(n)]
        # rows every later level must keep: (A, lo, hi) pieces, the hard rows first
        fixed = [(hard.A, hard.lo, hard.hi)] if hard.A.shape[0] else []
        m_fix = hard.A.shape[0]
        slacks: list[np.ndarray] = []
        qdot = None  # set by the first level (which must solve)
        last = len(levels) - 1
        for k, level in enumerate(levels):
            H, f, A, lo, hi, z_lo, z_hi, h_slack, packed = self._workspace(m_fix, level.A.shape[0])
            row = 0
            for a, l, h in fixed:
                r = a.shape[0]
                A[row:row + r, :n] = a
                lo[row:row + r] = l
                hi[row:row + r] = h
                row += r
            A[m_fix:, :n] = level.A
            lo[m_fix:] = level.lo
            hi[m_fix:] = level.hi
            # a faded row keeps a tiny weight: the Hessian must stay positive definite
            # (h_slack is a strided view of H's slack diagonal: one call writes it)
            np.maximum(level.weight, 1e-9, out=h_slack)
            z_lo[:n] = qdot_lo
            z_hi[:n] = qdot_hi
            try:
                z = solver.solve(H, f, A, lo, hi, z_lo, z_hi, dense_cols=n, key=k, packed=packed)
            except QPError:
                if k == 0:
                    raise
                # a lower level that the solver cannot fit under the fixed higher ones keeps
                # the higher levels' solution (they stay optimal); the first level must solve
                return HierarchyResult(qdot.copy(), slacks, truncated_at=k)
            qdot, slack = z[:n], z[n:]
            slacks.append(slack)
            if k < last:
                for piece in self._fix(level, qdot, slack, tol, solver.exact):
                    fixed.append(piece)
                    m_fix += piece[0].shape[0]
        return HierarchyResult(qdot.copy(), slacks)

    def _workspace(self, m_fix: int, m: int) -> tuple:
        """QP matrices of one level's shape, allocated once (constant parts filled in).

        The bounds live in two packed arrays (z_lo ‖ lo, z_hi ‖ hi), the layout daqp takes;
        z_lo, lo, ... are views of them, so a level writes its bounds once and no back end
        needs to concatenate."""
        key = (m_fix, m)
        ws = self._workspaces.get(key)
        if ws is None:
            n = self.n
            nz = n + m
            H = np.zeros((nz, nz))
            H[np.arange(n), np.arange(n)] = self.damping
            h_slack = H.reshape(-1)[n * (nz + 1)::nz + 1]  # a view: the slack part of diag(H)
            A = np.zeros((m_fix + m, nz))
            A[m_fix:, n:] = -np.eye(m)
            bl = np.full(nz + m_fix + m, -INF)
            bu = np.full(nz + m_fix + m, INF)
            ws = self._workspaces[key] = (H, np.zeros(nz), A, bl[nz:], bu[nz:], bl[:nz], bu[:nz], h_slack,
                                          (bl, bu))
        return ws

    @staticmethod
    def _fix(level: Level, qdot, slack, tol, exact: bool) -> list[tuple]:
        """Keep a solved level at its optimum for the levels below: the (A, lo, hi) rows to add.

        Equality rows are fixed as A q̇ = A q̇* (= b + s*) when they are clearly independent
        and the solver is exact; otherwise through an orthonormal basis V of their row space,
        V q̇ = V q̇* (equivalent, and well conditioned even when rows are nearly dependent,
        which an active-set solver cannot take as separate equalities).  Inequality rows
        keep their bounds, shifted by their optimal slack.
        """
        pieces = []
        eq = level.lo == level.hi
        if not eq.size:
            return pieces
        n_eq = np.count_nonzero(eq)  # (cheaper than eq.all() and eq.any())
        all_eq = n_eq == eq.size
        if n_eq:
            A_eq = level.A if all_eq else level.A[eq]  # all equalities (the common case): no copy
            if exact and _well_conditioned_rows(A_eq):  # the common case: fix the rows themselves
                V, band = A_eq, tol
            else:
                _, sv, Vt = np.linalg.svd(A_eq, full_matrices=False)
                V = Vt[sv > 1e-9 * max(sv[0], 1e-300)]
                band = tol / max(1.0, sv[0])  # keeps every original row within ≈ ±tol
            target = V.dot(qdot)
            pieces.append((V, target - band, target + band))
        if not all_eq:
            ineq = ~eq
            pieces.append((level.A[ineq], level.lo[ineq] + slack[ineq] - tol, level.hi[ineq] + slack[ineq] + tol))
        return pieces
