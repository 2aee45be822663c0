"""A structure-exploiting interior-point method for one SDP step of the convex–concave planner.

Each CCP step of the ``sdp`` planner is ``min tr W_hat(v)^-1`` over the design polytope, with
``W_hat(v) = C + sum_i v_i L_i`` affine (d x d, positive definite near the linearisation point)
and v the H*m stacked inputs.  Clarabel solves it as a generic SDP through the Schur complement
``[[Y, I], [I, W_hat]] >= 0``, which puts a dense (d(d+1)/2) x (H*m) block into every one of its
KKT systems.  Here the objective stays what it is, a smooth convex function of v, and a
primal–dual interior-point method (Mehrotra predictor–corrector) runs on the polytope alone:

- value ``tr A``, gradient ``g_i = -<L_i, A^2>`` and exact Hessian
  ``H_ij = 2 tr(A L_i A L_j A) = 2 <V_i, V_j>`` with ``A = W_hat^-1 = R R^T`` and
  ``V_i = R^T L_i A``: two batched GEMMs and one SYRK (dense BLAS, d^2 (H m)^2 / 2 flops);
- the constraints ``G v <= h`` (box, slew, trim return, the lazy state rows that have joined)
  and ``A_eq v = b_eq`` (terminal hold, plus every inequality pair of zero width, which has
  no interior: a pinned input's slew rows, a trim return with tolerance 0) enter the Newton
  system ``[[H + G^T diag(z/s) G, A_eq^T], [A_eq, -reg]]``;
- every step keeps ``W_hat`` positive definite (Cholesky test, halving) and the slacks and
  multipliers positive (fraction to the boundary).

Units: whatever the problem is in (the planner passes normalised units).  The objective is
divided by its value at the start, so the tolerances are relative.

It starts from any point where ``W_hat`` is positive definite (the linearisation point, which
the CCP keeps feasible); infeasibility in the slacks is driven out by the method itself, so no
phase 1 is needed.  A status other than ``optimal`` tells the caller to fall back (Clarabel).
"""

from __future__ import annotations

import time

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
from scipy.linalg.blas import dsyrk
from scipy.linalg.lapack import dtbtrs

from .problem import LinearConstraints
from .solvers import one_blas_thread
from .status import DEADLINE, MAX_ITERS, NOT_PD, NUMERICAL, OPTIMAL

MAX_CUT_ROUNDS = 20
STEP_TO_BOUNDARY = 0.99
S_FLOOR = 0.1  # initial slack floor (the problem is in normalised units)
# A two-sided pair narrower than this (relative to its right-hand sides) is an equality.
PAIR_WIDTH = 1e-10
# Stop when the largest of the relative dual, primal and equality residuals and the relative
# gap is below the solver's tol (1e-7).  Near the end the multipliers of active rows grow and
# the Newton system's conditioning puts a floor of ~1e-7 under the dual residual; once the gap
# is below STALL_GAP the best iterate is taken if it is within ACCEPT.
STALL_GAP = 1e-13
ACCEPT = 1e-6
# W_hat counts as singular below this share of its largest eigenvalue (tr W_hat^-1 then
# carries no usable curvature and the step is halved).
EIG_FLOOR = 1e-14
# Woodbury when the Hessian's factor has fewer columns than this share of the inputs.
WOODBURY_SHARE = 0.8
WOODBURY_RESIDUAL = 1e-9
FEAS_TOL = 1e-9  # a deadline iterate is returned only if it meets the rows to this (relative)


def _pairs(A: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Index pairs (i, j) of rows with A_j = -A_i exactly (both as given)."""
    if A.shape[0] == 0:
        return np.zeros(0, int), np.zeros(0, int)
    key = A @ np.random.default_rng(0).standard_normal(A.shape[1])
    order = np.argsort(key)
    ks = key[order]
    first, second = [], []
    used = np.zeros(A.shape[0], bool)
    for i in np.flatnonzero(key > 0):
        pos = np.searchsorted(ks, -key[i])
        for cand in (pos - 1, pos, pos + 1):
            if 0 <= cand < ks.size:
                j = order[cand]
                if not used[j] and not used[i] and j != i and np.array_equal(A[j], -A[i]):
                    first.append(i)
                    second.append(j)
                    used[i] = used[j] = True
                    break
    return np.array(first, int), np.array(second, int)


class TraceInverseIPM:
    """``min tr W_hat(v)^-1`` over the design constraints; built once per problem.

    cons: the problem's :class:`LinearConstraints`; lazy rows join when a solution violates
    them and stay for later solves (the active set is shared across CCP iterations).

    At status ``optimal`` the relative dual, primal and equality residuals and the relative gap
    are at most tol, so tr W_hat^-1 is within about tol of its optimum (relative to its value at
    the start); an iterate returned at a deadline met the rows to FEAS_TOL (relative) before
    its projection onto the equalities.  Small well-conditioned problems in normalised units
    take 5-12 iterations (test/design/test_trace_inverse_ipm.py holds 40 of them to at most 16).
    """

    def __init__(self, cons: LinearConstraints, tol: float = 1e-7, max_iters: int = 60):
        self.cons = cons
        self.nv = cons.lb.size
        self.tol = tol
        self.max_iters = max_iters
        lazy = np.zeros(cons.b_ub.size, bool) if cons.lazy is None else cons.lazy
        self.active = ~lazy
        self._built_for = None
        self.iterations = 0  # IPM iterations of the last solve (all cut rounds)
        self.trace: list | None = None  # set to [] to record (f, |r_d|, |r_p|, mu, alpha) per iteration

    # -- constraint matrices ------------------------------------------------------------------
    def _build(self) -> None:
        key = int(self.active.sum())
        if self._built_for == key:
            return
        cons, nv = self.cons, self.nv
        rows = np.flatnonzero(self.active)
        A, b = cons.A_ub[rows], cons.b_ub[rows]
        i, j = _pairs(A)
        width = b[i] + b[j]
        flat = width <= PAIR_WIDTH * (1.0 + np.abs(b[i]) + np.abs(b[j]))
        eq_rows = [cons.A_eq, A[i[flat]]]
        eq_rhs = [cons.b_eq, 0.5 * (b[i[flat]] - b[j[flat]])]
        keep = np.ones(rows.size, bool)
        keep[i[flat]] = keep[j[flat]] = False
        pinned = cons.ub - cons.lb <= PAIR_WIDTH * (1.0 + np.abs(cons.lb) + np.abs(cons.ub))
        free = np.flatnonzero(~pinned)
        eye = sp.eye(nv, format="csr")
        eq_rows.append(eye[np.flatnonzero(pinned)].toarray())
        eq_rhs.append(0.5 * (cons.lb + cons.ub)[pinned])
        self.G = sp.vstack([sp.csr_matrix(A[keep]), eye[free], -eye[free]], format="csr")
        self.GT = self.G.T.tocsr()
        self.h = np.concatenate([b[keep], cons.ub[free], -cons.lb[free]])
        self.A_eq = np.vstack(eq_rows)
        self.b_eq = np.concatenate(eq_rhs)
        # Rows with at most two entries (box, slew) give a banded G^T W G; the others (trim
        # return, state rows that joined) are few and join the Hessian's low-rank factor.
        nnz = np.diff(self.G.indptr)
        first = self.G.indices[self.G.indptr[:-1].clip(max=max(self.G.nnz - 1, 0))] if self.G.nnz else nnz
        last = self.G.indices[(self.G.indptr[1:] - 1).clip(min=0)] if self.G.nnz else nnz
        band = nnz <= 2
        self.bw = int(np.max(np.where(band & (nnz > 0), np.abs(last - first), 0), initial=0))
        self.band_rows = np.flatnonzero(band)
        # Each banded row r as two entries (c1, v1), (c2, v2) (v2 = 0 for a single entry), so
        # G_b^T diag(w) G_b is three bincounts into banded storage, no sparse products.
        Gb = self.G[self.band_rows].tocsr()
        start, count = Gb.indptr[:-1], np.diff(Gb.indptr)
        nz = count > 0
        self._c1 = np.where(nz, Gb.indices[start.clip(max=max(Gb.nnz - 1, 0))], 0) if Gb.nnz else np.zeros(0, int)
        self._v1 = np.where(nz, Gb.data[start.clip(max=max(Gb.nnz - 1, 0))], 0.0) if Gb.nnz else np.zeros(0)
        two = count == 2
        self._c2 = np.where(two, Gb.indices[(start + 1).clip(max=max(Gb.nnz - 1, 0))], self._c1) if Gb.nnz else self._c1
        self._v2 = np.where(two, Gb.data[(start + 1).clip(max=max(Gb.nnz - 1, 0))], 0.0) if Gb.nnz else self._v1
        self.dense_rows = np.flatnonzero(~band)
        self.Gd = self.G[self.dense_rows].toarray()
        self._built_for = key

    # -- the public solve ---------------------------------------------------------------------
    def solve(self, C: np.ndarray, L: np.ndarray, v0: np.ndarray,
              deadline: float | None = None) -> tuple[str, np.ndarray | None]:
        """Minimise with ``W_hat(v) = C + L v`` (C d x d, L d x d x nv) from v0 (nv,).

        Returns (status, v); v is None unless status is ``optimal``, or ``deadline`` with an
        improving iterate that meets the active rows.  ``deadline`` is a
        ``time.perf_counter()`` value: past it the solve stops with status ``deadline``."""
        Lt = np.ascontiguousarray(np.moveaxis(L, 2, 0))  # (nv, d, d)
        v = np.asarray(v0, float).copy()
        self.iterations = 0
        for _ in range(MAX_CUT_ROUNDS):
            self._build()
            with one_blas_thread():
                status, v_new = self._ipm(C, Lt, v, deadline)
            if v_new is None:
                return status, None
            v = self.onto_equalities(v_new)
            if status == DEADLINE:  # out of time mid-solve: not a solution, whatever rows it meets
                return DEADLINE, v
            cut = self.cons.violated(v, np.flatnonzero(~self.active), tol=1e-7)
            if cut.size == 0:
                return OPTIMAL, v
            self.active[cut] = True
        return "cut rounds exhausted", None

    def onto_equalities(self, v: np.ndarray) -> np.ndarray:
        """The least-norm correction of v (nv,) onto the equality rows (the problem's, the
        zero-width pairs and pinned entries).  Each row holds to ~1e-8 after a solve, but a
        pinned input's chain of H zero-width slew rows lets that drift add up along the horizon:
        1.5e-5 in data units after Clarabel in fuzz seed 3608, which the final limiter undid."""
        self._build()
        if self.b_eq.size == 0:
            return v
        r = self.A_eq @ v - self.b_eq
        return v - np.linalg.lstsq(self.A_eq, r, rcond=None)[0]

    # -- the method ---------------------------------------------------------------------------
    def _banded(self, wb):
        """Upper banded storage (bw+1, nv) of ``G_b^T diag(wb) G_b``."""
        bw, nv = self.bw, self.nv
        ab = np.zeros((bw + 1, nv))
        ab[bw] = (np.bincount(self._c1, wb * self._v1**2, nv)
                  + np.bincount(self._c2, wb * self._v2**2, nv))
        lo, hi = np.minimum(self._c1, self._c2), np.maximum(self._c1, self._c2)
        off = hi - lo
        cross = off > 0
        np.add.at(ab, (bw - off[cross], hi[cross]), (wb * self._v1 * self._v2)[cross])
        return ab

    def _factor(self, V, w, reg, dense=False):
        """Factor the Newton matrix ``V V^T + G^T diag(w) G`` (with the equality rows, if any).

        With few low-rank columns and no equalities: Woodbury over the banded part
        ``D = Gb^T diag(w) Gb`` (box and slew rows, bandwidth m), so the work is one banded
        Cholesky, k banded solves and a k x k Cholesky (k = d(d+1)/2 + dense rows) instead of a
        dense (H m) x (H m) Cholesky.  Otherwise a dense factorisation."""
        nv, ne = self.nv, self.b_eq.size
        wd = w[self.dense_rows]
        k = V.shape[1] + self.dense_rows.size
        ab = self._banded(w[self.band_rows])
        bw = self.bw
        ab[bw] += reg * (1.0 + float(np.abs(ab[bw]).max()))
        if not dense and ne == 0 and k < WOODBURY_SHARE * nv and bw < nv // 4:
            cb = sla.cholesky_banded(ab, lower=False, check_finite=False)  # D = Rb^T Rb
            U = np.hstack([V, self.Gd.T * np.sqrt(wd)]) if wd.size else V
            # S = I + U^T D^-1 U = I + Q^T Q with Q = Rb^-T U: one banded triangular solve.
            Q, info = dtbtrs(cb, U, uplo="U", trans="T")
            if info != 0:
                raise np.linalg.LinAlgError(f"dtbtrs info {info}")
            S = dsyrk(1.0, Q, trans=1)
            S[np.diag_indices(k)] += 1.0
            return ("wood", cb, U, sla.cho_factor(S, lower=False, check_finite=False), ab)
        K = dsyrk(1.0, V)
        for off in range(bw + 1):  # the banded part into the upper triangle
            idx = np.arange(nv - off)
            K[idx, idx + off] += ab[bw - off, off:]
        if wd.size:
            K += (self.Gd.T * wd) @ self.Gd
        if ne:
            K = np.triu(K) + np.triu(K, 1).T
            Ae = self.A_eq
            KKT = np.block([[K, Ae.T], [Ae, -reg * np.eye(ne)]])
            return ("lu", sla.lu_factor(KKT, check_finite=False))
        return ("chol", sla.cho_factor(K, lower=False, check_finite=False))

    def _eval(self, C, Lt, v, scale, hessian=True):
        """(f, g, V) of ``scale * tr W_hat(v)^-1`` with Hessian ``V V^T`` (V nv x d(d+1)/2),
        None if W_hat is not positive definite.

        In the eigenbasis ``W_hat = U diag(1/lam) U^T`` (lam the eigenvalues of A = W_hat^-1)
        with ``M_i = U^T L_i U``: ``g_i = -sum_a lam_a^2 M_i[a,a]`` and
        ``H_ij = 2 sum_ab w_ab M_i[a,b] M_j[a,b]``, ``w_ab = lam_a lam_b (lam_a + lam_b) / 2``;
        over the upper triangle that is a Gram matrix over d(d+1)/2 columns: half those of
        the Cholesky form ``V_i = R^T L_i A``, the same numbers."""
        d = C.shape[0]
        W = C + np.tensordot(Lt, v, axes=(0, 0))
        try:
            mu, U = np.linalg.eigh(0.5 * (W + W.T))
        except np.linalg.LinAlgError:
            return None
        if not mu[0] > EIG_FLOOR * max(mu[-1], 0.0):
            return None
        lam = 1.0 / mu
        f = scale * float(lam.sum())
        nv = Lt.shape[0]
        M = U.T @ (Lt.reshape(nv * d, d) @ U).reshape(nv, d, d)  # U^T L_i U, batched over i
        g = -scale * (M.reshape(nv, d * d)[:, ::d + 1] @ (lam * lam))
        if not hessian:
            return f, g, None
        iu, ju = self._triu(d)
        w = lam[iu] * lam[ju] * (lam[iu] + lam[ju]) * np.where(iu == ju, 0.5, 1.0)
        return f, g, M[:, iu, ju] * np.sqrt(2.0 * scale * w)  # Hessian = V V^T

    @staticmethod
    def _triu(d):
        return np.triu_indices(d)

    def _ipm(self, C, Lt, v, deadline):
        G, GT, h, Ae, be = self.G, self.GT, self.h, self.A_eq, self.b_eq
        p, ne, nv = h.size, be.size, self.nv
        first = self._eval(C, Lt, v, 1.0, hessian=False)
        if first is None:
            return NOT_PD, None
        scale = 1.0 / max(first[0], 1e-300)
        f, g, Hf = self._eval(C, Lt, v, scale)
        slack = h - G @ v
        # Slacks at least S_FLOOR and multipliers of the gradient's size spread over the
        # inputs: 11-13 iterations on the benchmark cases, against 30-80 when the start sits
        # on the boundary with small multipliers (both starts measured at e4bc25a).
        s = np.maximum(slack, S_FLOOR)
        z = np.full(p, float(np.max(np.abs(g))) / max(nv, 1) ** 0.5)
        y = np.zeros(ne)
        reg = 1e-11
        h_norm = 1.0 + float(np.max(np.abs(h), initial=0.0))
        e_norm = 1.0 + float(np.max(np.abs(be), initial=0.0))
        best_merit, best_v = np.inf, None
        for _ in range(self.max_iters):
            self.iterations += 1
            r_d = g + GT @ z + (Ae.T @ y if ne else 0.0)
            r_p = G @ v + s - h
            r_e = Ae @ v - be if ne else np.zeros(0)
            mu = float(s @ z) / p if p else 0.0
            merit = max(float(np.max(np.abs(r_d))) / (1.0 + float(np.max(np.abs(g)))),
                        float(np.max(np.abs(r_p), initial=0.0)) / h_norm,
                        float(np.max(np.abs(r_e), initial=0.0)) / e_norm,
                        mu * p / max(1.0, abs(f)))
            if merit < best_merit:
                best_merit, best_v = merit, v
            if merit <= self.tol:
                return OPTIMAL, v
            if p and mu * p <= STALL_GAP * max(1.0, abs(f)):
                # Complementarity is exhausted; what is left is the dual residual's floor.
                # (Without inequality rows there is none: Newton on the equalities goes on.)
                break
            if deadline is not None and time.perf_counter() > deadline:
                feasible = (np.max(G @ v - h, initial=0.0) <= FEAS_TOL * h_norm
                            and np.max(np.abs(r_e), initial=0.0) <= FEAS_TOL * e_norm)
                return DEADLINE, (v if feasible and f < 1.0 else None)
            w = z / s
            try:
                fac = self._factor(Hf, w, reg)
            except (np.linalg.LinAlgError, ValueError):
                return NUMERICAL, None

            res = (r_d, r_p, r_e)
            step = _newton(fac, G, GT, s, z, s * z, res)
            if step is None:
                try:
                    fac = self._factor(Hf, w, reg, dense=True)
                except (np.linalg.LinAlgError, ValueError):
                    return NUMERICAL, None
                step = _newton(fac, G, GT, s, z, s * z, res)
            dv, dy, ds, dz = step
            a_aff = min(_max_step(s, ds), _max_step(z, dz))
            mu_aff = float((s + a_aff * ds) @ (z + a_aff * dz)) / p if p else 0.0
            sigma = (mu_aff / mu) ** 3 if mu > 0 else 0.0
            step = _newton(fac, G, GT, s, z, s * z + ds * dz - sigma * mu, res)
            if step is None:
                fac = self._factor(Hf, w, reg, dense=True)
                step = _newton(fac, G, GT, s, z, s * z + ds * dz - sigma * mu, res)
            dv, dy, ds, dz = step
            if not (np.all(np.isfinite(dv)) and np.all(np.isfinite(dz))):
                return NUMERICAL, None
            alpha = min(1.0, STEP_TO_BOUNDARY * _max_step(s, ds), STEP_TO_BOUNDARY * _max_step(z, dz))
            for _ in range(40):
                ev = self._eval(C, Lt, v + alpha * dv, scale)
                if ev is not None and np.isfinite(ev[0]):
                    break
                alpha *= 0.5
            else:
                return NUMERICAL, None
            if self.trace is not None:
                self.trace.append((f, float(np.max(np.abs(r_d))), float(np.max(np.abs(r_p), initial=0.0)),
                                   mu, alpha, sigma))
            v = v + alpha * dv
            s = s + alpha * ds
            z = z + alpha * dz
            y = y + alpha * dy
            f, g, Hf = ev
        if best_merit <= ACCEPT:
            return OPTIMAL, best_v
        return MAX_ITERS, None


def _newton(fac, G, GT, s, z, r_c, res):
    """Newton direction (dv, dy, ds, dz) for complementarity target r_c, residuals res."""
    r_d, r_p, r_e = res
    nv = r_d.size
    rhs = -r_d + GT @ ((r_c - z * r_p) / s)
    if fac[0] == "lu":
        sol = sla.lu_solve(fac[1], np.concatenate([rhs, -r_e]), check_finite=False)
        dv, dy = sol[:nv], sol[nv:]
    elif fac[0] == "wood":
        _, cb, U, S, ab = fac
        y0 = sla.cho_solve_banded((cb, False), rhs, check_finite=False)
        corr = sla.cho_solve_banded((cb, False), U @ sla.cho_solve(S, U.T @ y0, check_finite=False),
                                    check_finite=False)
        dv, dy = y0 - corr, np.zeros(0)
        # Woodbury loses accuracy when a few rows' weights dwarf the rest (an active state
        # row near the end): check the residual and let the caller refactor densely.
        resid = _band_matvec(ab, dv) + U @ (U.T @ dv) - rhs
        if not np.max(np.abs(resid)) <= WOODBURY_RESIDUAL * (1.0 + np.max(np.abs(rhs))):
            return None
    else:
        dv, dy = sla.cho_solve(fac[1], rhs, check_finite=False), np.zeros(0)
    ds = -r_p - G @ dv
    dz = (-r_c - z * ds) / s
    return dv, dy, ds, dz


def _band_matvec(ab, x):
    """y = D x for symmetric D in upper banded storage ab (bw+1, n)."""
    bw = ab.shape[0] - 1
    y = ab[bw] * x
    for off in range(1, bw + 1):
        band = ab[bw - off, off:]
        y[:-off] += band * x[off:]
        y[off:] += band * x[:-off]
    return y


def _max_step(x: np.ndarray, dx: np.ndarray) -> float:
    """Largest a <= 1 with x + a dx >= 0 (x > 0)."""
    neg = dx < 0
    if not np.any(neg):
        return 1.0
    return float(min(1.0, np.min(-x[neg] / dx[neg])))
