"""Solver back ends for one convex step: HiGHS for the linear programs, Clarabel for the SDP.

Both are built once per :class:`DesignProblem` (the constraints do not change while the
convex–concave procedure iterates) and then updated: the LP only changes its cost vector, so
HiGHS re-solves from the previous basis; the SDP rebuilds only the rows of its matrix cone.
"""

from __future__ import annotations

import os
import sys
import time

import clarabel
import highspy
import numpy as np
import scipy.sparse as sp
from threadpoolctl import ThreadpoolController

from .problem import DesignProblem, LinearConstraints
from .status import DEADLINE, INFEASIBLE, OPTIMAL


def _swallow_highs_banner() -> None:
    """HiGHS prints a banner on stdout when the first instance in a process is built, before
    any option can silence it; it would corrupt ``--json`` output.  Build that first instance
    here, at import, with the stdout descriptor pointed at /dev/null."""
    sys.stdout.flush()
    saved = os.dup(1)
    try:
        with open(os.devnull, "wb") as null:
            os.dup2(null.fileno(), 1)
            highspy.Highs()
    finally:
        os.dup2(saved, 1)
        os.close(saved)


_swallow_highs_banner()


MAX_CUT_ROUNDS = 20
# One BLAS thread while planning: the matrices are small (a few hundred rows), and on a shared
# 2-core machine OpenBLAS' threads fought the node's other work: a 420x420 Cholesky took 0.35 s
# with the default threads and 2.7 ms with one (load average 5.7, measured at fc03b42).
_BLAS = ThreadpoolController()


def one_blas_thread():
    """Context manager: BLAS on one thread inside it (threadpoolctl; nests)."""
    return _BLAS.limit(limits=1, user_api="blas")

# Solver time limits are floored here: HiGHS and Clarabel treat 0 as "no limit" or refuse it.
MIN_TIME_LIMIT_S = 1e-4


def time_left(deadline: float | None) -> float:
    """Seconds until ``deadline`` (a perf_counter value; inf for None)."""
    return np.inf if deadline is None else deadline - time.perf_counter()


class LinearProgram:
    """``min c^T v`` over the design constraints, warm-started across cost changes.

    Lazy rows join the model when a solution violates them and stay for later solves; adding
    rows keeps HiGHS' basis, so the dual simplex resumes where it stopped.
    """

    def __init__(self, cons: LinearConstraints):
        self.cons = cons
        self.nv = cons.lb.size
        lazy = np.zeros(cons.b_ub.size, bool) if cons.lazy is None else cons.lazy
        self.pending = np.flatnonzero(lazy)
        h = highspy.Highs()
        h.setOptionValue("output_flag", False)
        # One core of two may be busy with a node's other work: keep HiGHS single-threaded.
        h.setOptionValue("threads", 1)
        inf = highspy.kHighsInf
        core = np.flatnonzero(~lazy)
        A = np.vstack([cons.A_ub[core], cons.A_eq])
        lower = np.concatenate([np.full(core.size, -inf), cons.b_eq])
        upper = np.concatenate([cons.b_ub[core], cons.b_eq])
        lp = highspy.HighsLp()
        lp.num_col_ = self.nv
        lp.num_row_ = A.shape[0]
        lp.col_cost_ = np.zeros(self.nv)
        lp.col_lower_ = cons.lb
        lp.col_upper_ = cons.ub
        lp.row_lower_ = lower
        lp.row_upper_ = upper
        csc = sp.csc_matrix(A)
        lp.a_matrix_.format_ = highspy.MatrixFormat.kColwise
        lp.a_matrix_.start_ = csc.indptr
        lp.a_matrix_.index_ = csc.indices
        lp.a_matrix_.value_ = csc.data
        h.passModel(lp)
        self._h = h
        self._idx = np.arange(self.nv, dtype=np.int32)

    def solve(self, cost: np.ndarray, deadline: float | None = None) -> tuple[str, np.ndarray | None]:
        """Return ``(status, v)``; status is ``"optimal"``, ``"infeasible"``, ``"deadline"`` or
        HiGHS' word.  ``deadline``: a perf_counter value, passed to HiGHS as its time limit."""
        self._h.changeColsCost(self.nv, self._idx, np.asarray(cost, float))
        for _ in range(MAX_CUT_ROUNDS):
            left = time_left(deadline)
            if left <= 0:
                return DEADLINE, None
            self._h.setOptionValue("time_limit", float(max(left, MIN_TIME_LIMIT_S)) if np.isfinite(left)
                                   else highspy.kHighsInf)
            self._h.run()
            status = self._h.getModelStatus()
            if status == highspy.HighsModelStatus.kTimeLimit:
                return DEADLINE, None
            if status == highspy.HighsModelStatus.kInfeasible:
                return INFEASIBLE, None
            if status != highspy.HighsModelStatus.kOptimal:
                return self._h.modelStatusToString(status), None
            v = np.asarray(self._h.getSolution().col_value, float)
            cut = self.cons.violated(v, self.pending)
            if cut.size == 0:
                return OPTIMAL, v
            self._add_rows(cut)
        return "cut rounds exhausted", None

    def _add_rows(self, rows: np.ndarray) -> None:
        csr = sp.csr_matrix(self.cons.A_ub[rows])
        self._h.addRows(rows.size, np.full(rows.size, -highspy.kHighsInf), self.cons.b_ub[rows],
                        csr.nnz, csr.indptr[:-1].astype(np.int32), csr.indices.astype(np.int32),
                        csr.data)
        self.pending = np.setdiff1d(self.pending, rows)


class SchurSDP:
    """``min tr Y  s.t.  [[Y, I], [I, W_hat(v)]] >= 0`` plus the linear design constraints.

    Variables ``[v; y]`` with y the upper triangle of Y.  Clarabel's PSD cone takes the upper
    triangle of the 2d x 2d matrix column by column with off-diagonal entries scaled by sqrt 2.
    """

    def __init__(self, problem: DesignProblem, cons: LinearConstraints, tol: float = 1e-6):
        d, nv = problem.d, problem.nv
        self.d, self.nv = d, nv
        self.cons = cons
        lazy = np.zeros(cons.b_ub.size, bool) if cons.lazy is None else cons.lazy
        self.active = ~lazy
        iu, ju = np.triu_indices(d)
        self.ny = iu.size
        ymap = -np.ones((d, d), dtype=int)
        ymap[iu, ju] = np.arange(self.ny)
        ymap[ju, iu] = np.arange(self.ny)
        nx = nv + self.ny
        self.n_eq = cons.b_eq.size
        # Column-major upper triangle of the 2d x 2d matrix.
        D2 = 2 * d
        cols = np.concatenate([np.full(j + 1, j) for j in range(D2)])
        rows = np.concatenate([np.arange(j + 1) for j in range(D2)])
        self.scale = np.where(rows == cols, 1.0, np.sqrt(2.0))
        self.psd_dim = D2
        in_y = cols < d
        in_w = rows >= d
        self.k_y = np.flatnonzero(in_y)
        self.y_col = nv + ymap[rows[in_y], cols[in_y]]
        self.k_w = np.flatnonzero(in_w)
        self.w_ab = (rows[in_w] - d, cols[in_w] - d)
        k_i = np.flatnonzero((rows < d) & (cols >= d) & (rows == cols - d))
        self.b_const = np.zeros(rows.size)
        self.b_const[k_i] = np.sqrt(2.0)  # the identity block
        self.Ay = sp.csc_matrix((-self.scale[self.k_y], (self.k_y, self.y_col)),
                                shape=(rows.size, nx))
        self._lin_cache = None
        self.q = np.zeros(nx)
        self.q[nv + ymap[np.arange(d), np.arange(d)]] = 1.0
        self.P = sp.csc_matrix((nx, nx))
        s = clarabel.DefaultSettings()
        s.verbose = False
        s.tol_gap_abs = tol
        s.tol_gap_rel = tol
        s.tol_feas = tol
        s.max_threads = 1
        # Measured at F-16 size (n=13, m=4, H=105): faer's supernodal LDL suits the dense block
        # that W_hat(v) puts on every input, and iterative refinement doubled the solve time
        # without changing the plan (every iterate is checked against the true objective).
        s.direct_solve_method = "faer"
        s.iterative_refinement_enable = False
        self.settings = s

    def _linear_rows(self):
        """Equality, active inequality and box rows; rebuilt only when a cut joins."""
        key = int(self.active.sum())
        if self._lin_cache is not None and self._lin_cache[0] == key:
            return self._lin_cache[1]
        cons, nv = self.cons, self.nv
        rows = np.flatnonzero(self.active)
        eye_v = sp.eye(nv, format="csr")
        lin = sp.vstack([sp.csr_matrix(cons.A_eq), sp.csr_matrix(cons.A_ub[rows]), eye_v, -eye_v])
        A = sp.hstack([lin, sp.csr_matrix((lin.shape[0], self.ny))]).tocsc()
        b = np.concatenate([cons.b_eq, cons.b_ub[rows], cons.ub, -cons.lb])
        self._lin_cache = (key, (A, b))
        return A, b

    def solve(self, C: np.ndarray, L: np.ndarray, deadline: float | None = None
              ) -> tuple[str, np.ndarray | None]:
        """Solve with ``W_hat(v) = C + L v`` (C d x d, L d x d x nv); return (status, v).

        Lazy rows the solution violates are added and the SDP re-solved until none is.
        ``deadline`` (perf_counter value) becomes Clarabel's time limit."""
        for _ in range(MAX_CUT_ROUNDS):
            left = time_left(deadline)
            if left <= 0:
                return DEADLINE, None
            self.settings.time_limit = float(max(left, MIN_TIME_LIMIT_S)) if np.isfinite(left) else np.inf
            status, v = self._solve_once(C, L)
            if v is None:
                return status, None
            cut = self.cons.violated(v, np.flatnonzero(~self.active), tol=1e-7)
            if cut.size == 0:
                return status, v
            self.active[cut] = True
        return "cut rounds exhausted", None

    def _solve_once(self, C, L):
        a, b = self.w_ab
        scale_w = self.scale[self.k_w]
        # s = b - A x: W_hat entries enter with -scale * L (a dense block over the inputs),
        # the Y entries with -scale (fixed, built once).
        Lw = -(scale_w[:, None] * L[a, b, :])
        Aw = sp.csc_matrix((Lw.ravel(), (np.repeat(self.k_w, self.nv), np.tile(np.arange(self.nv), self.k_w.size))),
                           shape=self.Ay.shape)
        b_psd = self.b_const.copy()
        b_psd[self.k_w] = scale_w * C[a, b]
        A_lin, b_lin = self._linear_rows()
        A = sp.vstack([A_lin, self.Ay + Aw]).tocsc()
        bvec = np.concatenate([b_lin, b_psd])
        cones = [clarabel.ZeroConeT(self.n_eq), clarabel.NonnegativeConeT(b_lin.size - self.n_eq),
                 clarabel.PSDTriangleConeT(self.psd_dim)]
        solver = clarabel.DefaultSolver(self.P, self.q, A, bvec, cones, self.settings)
        sol = solver.solve()
        status = str(sol.status)
        if status == "MaxTime":
            return DEADLINE, None
        if status.endswith("Solved"):  # Solved or AlmostSolved
            return OPTIMAL, np.asarray(sol.x[: self.nv], float)
        return status, None
