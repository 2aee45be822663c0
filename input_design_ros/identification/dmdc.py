"""Dynamic mode decomposition with control (Proctor et al. 2016), as in the paper (III.A).

``Z = [X; U] ~ U_t S_t V_t^*`` truncated at rank p; ``X' ~ U_h S_h V_h^*`` truncated at r;
``A_tilde = U_h^* X' V_t S_t^-1 U_t1^* U_h`` (r x r), ``B_tilde = U_h^* X' V_t S_t^-1 U_t2^*``
(r x m), and the state is reduced by ``x = U_h x_tilde``.  The planner then runs unchanged on
``(A_tilde, B_tilde)`` with ``Gamma_tilde = sigma2 (Z_tilde Z_tilde^T)^-1``,
``Z_tilde = [U_h^* X; U]``.

Both SVDs come from one Gram matrix of the snapshots (the method of snapshots): with n >> k
the cost is one ``n k^2`` product, every quantity above except the basis itself is then a
k x k computation, and only the first p and r singular vectors are ever formed.  It is exact
for the kept modes; the Gram matrix squares the condition number, so singular values below
~1e-8 of the largest are not resolved, which the truncation discards anyway.

``solver="randomized"`` replaces the ``n k^2`` Gram product by a randomized range finder
(Halko, Martinsson & Tropp 2011, Alg. 4.4: a Gaussian sketch of ``l = rank + oversample``
columns and ``power_iters`` subspace iterations) when the kept ranks are small: ``O(n k l)``
work and ``O(n l)`` extra memory.  The ranks the energy threshold needs are not known in
advance, so the sketch starts at ``max(sketch, oversample)`` columns and doubles until the captured energy of
its leading singular values passes the threshold (the total, ``||Z||_F^2``, is exact); past
``k / 2`` columns the exact path is cheaper and is taken instead.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .checks import DataError, check_finite, split_snapshots
from .statistics import SufficientStats


@dataclass(frozen=True)
class DMDcModel:
    """Reduced model.  basis (n x r) orthonormal POD modes of X'; A (r x r), B (r x m) reduced
    dynamics; sv_z (p,), sv_x (r,) kept singular values; energy_z, energy_x the fractions of
    ``||Z||_F^2`` and ``||X'||_F^2`` they capture; sigma2 and gamma the reduced noise variance
    and covariance ``sigma2 (Z_tilde Z_tilde^T)^-1`` ((r+m) x (r+m))."""

    A: np.ndarray
    B: np.ndarray
    basis: np.ndarray
    sv_z: np.ndarray
    sv_x: np.ndarray
    energy_z: float
    energy_x: float
    sigma2: float
    gamma: np.ndarray
    samples: int

    @property
    def r(self) -> int:
        return self.A.shape[0]

    @property
    def p(self) -> int:
        return self.sv_z.size

    @property
    def trace_gamma(self) -> float:
        return float(np.trace(self.gamma))

    def project(self, X: np.ndarray) -> np.ndarray:
        """Full states (n,) or (n, k) -> reduced coordinates (r,) or (r, k)."""
        return self.basis.T @ X

    def lift(self, Xr: np.ndarray) -> np.ndarray:
        """Reduced coordinates -> full states."""
        return self.basis @ Xr

    def predict(self, x: np.ndarray, u_seq: np.ndarray) -> np.ndarray:
        """Full-state prediction (n, H+1) from x (n,) under inputs u_seq (H, m)."""
        z = self.project(x)
        out = [z]
        for u in np.atleast_2d(u_seq):
            z = self.A @ z + self.B @ u
            out.append(z)
        return self.lift(np.array(out).T)

    def reduced_stats(self, X: np.ndarray, U: np.ndarray) -> SufficientStats:
        """Sufficient statistics of the data in reduced coordinates, for the planner and for
        online updates (project each new sample with :meth:`project` and ``add`` it)."""
        X, U, Xn = split_snapshots(X, U)
        return SufficientStats.from_data(self.project(X), U, self.project(Xn))


# Eigenvalues of a Gram matrix are accurate to ~eps * largest, so singular values below
# sqrt(eps) ~ 1.5e-8 of the largest are noise; 1e-7 leaves a margin.
SV_RTOL = 1e-7


def _rank(sv: np.ndarray, rank: int | None, energy: float | None, total: float, name: str,
          cap: int) -> int:
    nonzero = min(int(np.sum(sv > sv[0] * SV_RTOL)), cap)
    if rank is not None:
        if rank < 1:
            raise DataError(f"{name} must be at least 1, got {rank}")
        return min(int(rank), nonzero)
    if energy is None:
        return nonzero
    if not 0.0 < energy <= 1.0:
        raise DataError(f"energy threshold must be in (0, 1], got {energy}")
    cum = np.cumsum(sv**2) / total
    return int(min(np.searchsorted(cum, energy - 1e-12) + 1, sv.size))


def _top_eig(G: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    w, V = np.linalg.eigh(G)
    w, V = w[::-1], V[:, ::-1]
    return np.sqrt(np.clip(w, 0.0, None)), V


SOLVERS = ("gram", "randomized")


def dmdc(X: np.ndarray, U: np.ndarray, p: int | None = None, r: int | None = None,
         energy: float | None = None, Xnext: np.ndarray | None = None, solver: str = "gram",
         sketch: int = 32, oversample: int = 10, power_iters: int = 1, seed: int = 0) -> DMDcModel:
    """DMDc from snapshots X (n x (k+1)) and U (m x k) (or X, X' both n x k via ``Xnext``).

    p: rank for Z; r: rank for X' (r <= p); or ``energy`` in (0, 1] picks both as the smallest
    ranks capturing that fraction of the squared singular values (the paper used 0.9 for the
    cylinder).  Defaults: all numerically nonzero modes (DMDc then equals least squares).

    solver: ``"gram"`` (exact, the method of snapshots) or ``"randomized"`` (see the module
    docstring; ``sketch`` first sketch width, ``oversample`` columns beyond the kept rank,
    ``power_iters`` subspace iterations, ``seed`` of the Gaussian sketch).  Without ``p``,
    ``r`` or ``energy`` every mode is kept and the randomized solver falls back to the exact.
    """
    if solver not in SOLVERS:
        raise ValueError(f"solver must be one of {', '.join(SOLVERS)}, got {solver!r}")
    if solver == "randomized" and (p is not None or r is not None or energy is not None):
        model = _dmdc_randomized(X, U, p, r, energy, Xnext, sketch, oversample, power_iters, seed)
        if model is not None:
            return model
    consecutive = Xnext is None
    S = np.asarray(X, dtype=float)
    X, U, Xn = _checked_snapshots(X, U, Xnext)
    n, k = X.shape
    m = U.shape[0]
    # Gram matrices of the snapshots: everything below is k x k work.  Consecutive snapshots
    # share all but one column, so one (k+1) x (k+1) product gives all three blocks.
    with np.errstate(over="ignore", invalid="ignore"):  # finite data can overflow here: said below
        if consecutive:
            G = S.T @ S
            GX, GXn, GXXn = G[:-1, :-1], G[1:, 1:], G[:-1, 1:]
        else:
            GX, GXn, GXXn = X.T @ X, Xn.T @ Xn, X.T @ Xn
        GZ = GX + U.T @ U
    if not (np.all(np.isfinite(GZ)) and np.all(np.isfinite(GXn)) and np.all(np.isfinite(GXXn))):
        raise DataError("the snapshots overflow double precision (their products are not finite); "
                        "rescale them")
    sz, Vz = _top_eig(GZ)
    sx, Vx = _top_eig(GXn)
    if sz[0] <= 0 or sx[0] <= 0:
        raise DataError("all snapshots are zero")
    p = _rank(sz, p, energy, float(np.sum(sz**2)), "p", n + m)
    r = _rank(sx, r, energy, float(np.sum(sx**2)), "r", n)
    if energy is not None:
        # Z must keep at least as many modes as the reduced regressors [x_tilde; u].
        p = max(p, min(r + m, _rank(sz, None, None, 0.0, "p", n + m)))
    if r > p:
        raise DataError(f"r = {r} exceeds p = {p}: the output space cannot be richer than Z")
    if k <= r + m:
        raise DataError(f"too few samples: {k} for r + m = {r + m} reduced regressors")
    Sz, Vz = sz[:p], Vz[:, :p]
    Sx, Vx = sx[:r], Vx[:, :r]
    # U_t = Z V_t S_t^-1 split into state rows (U_t1 = X V_t S_t^-1) and input rows.
    Ut2 = (U @ Vz) / Sz
    # U_h = X' V_h S_h^-1, so U_h^* X' = S_h V_h^*  and  U_t1^* U_h = S_t^-1 V_t^* X^T X' V_h S_h^-1.
    UhXn = Sx[:, None] * Vx.T  # r x k
    core = UhXn @ (Vz / Sz)  # U_h^* X' V_t S_t^-1, r x p
    Ut1_Uh = ((Vz / Sz).T @ GXXn @ Vx) / Sx  # p x r
    A = core @ Ut1_Uh
    B = core @ Ut2.T
    basis = (Xn @ Vx) / Sx
    # Reduced data: X_tilde = U_h^* X = S_h^-1 V_h^* X'^T X.
    Xr = (Vx.T @ GXXn.T) / Sx[:, None]
    Xnr = UhXn
    resid = Xnr - A @ Xr - B @ U
    dof = k - r - m
    sigma2 = float(np.sum(resid**2)) / (r * dof)
    Zr = np.vstack([Xr, U])
    W = Zr @ Zr.T
    try:
        gamma = sigma2 * np.linalg.inv(W)
    except np.linalg.LinAlgError as exc:
        raise DataError(f"reduced data are rank-deficient ({exc}); excite every input") from exc
    return DMDcModel(
        A=A, B=B, basis=basis, sv_z=Sz, sv_x=Sx,
        energy_z=float(np.sum(Sz**2) / np.sum(sz**2)),
        energy_x=float(np.sum(Sx**2) / np.sum(sx**2)),
        sigma2=sigma2, gamma=gamma, samples=k,
    )



def _sumsq(M: np.ndarray) -> float:
    if M.flags.c_contiguous:
        return float(np.vdot(M, M))  # BLAS, threaded
    return float(np.einsum("ij,ij->", M, M))  # no n x k temporary


# Rows per chunk of a fused pass: 256 rows x 1000 samples (2 MB) stay in cache between the
# two products each chunk takes part in.
CHUNK_ROWS = 256


def _fused_pass(blocks: list[np.ndarray], W: np.ndarray, sumsq: bool = False, dtype=np.float64):
    """``Y = [B_1 ... B_j] W`` (n x l) and ``C = [B_1 ... B_j]^T Y`` (k x l) in one read of
    the blocks: each chunk of rows is multiplied twice while it is in cache, so the pass costs
    one sweep over the snapshots' memory instead of two.  With ``sumsq`` also the sum of the
    squared entries in double precision (NaN/inf propagate into it).  ``dtype`` float32 runs
    the products in single precision (twice the rate), each chunk converted while in cache."""
    n = blocks[0].shape[0]
    widths = [b.shape[1] for b in blocks]
    edges = np.cumsum([0, *widths])
    W = W.astype(dtype, copy=False)
    Ws = [W[a:b] for a, b in zip(edges[:-1], edges[1:])]
    Y = np.empty((n, W.shape[1]), dtype)
    C = np.zeros((int(edges[-1]), W.shape[1]), dtype)
    Cs = [C[a:b] for a, b in zip(edges[:-1], edges[1:])]
    total = 0.0
    for i in range(0, n, CHUNK_ROWS):
        rows = slice(i, i + CHUNK_ROWS)
        y = Y[rows]
        chunks = [b[rows] for b in blocks]
        if sumsq:
            total += sum(_sumsq(c) for c in chunks)
        if dtype != np.float64:
            chunks = [c.astype(dtype) for c in chunks]
        np.matmul(chunks[0], Ws[0], out=y)
        for c, w in zip(chunks[1:], Ws[1:]):
            y += c @ w
        for c, acc in zip(chunks, Cs):
            acc += c.T @ y
    return Y, C, total


# Mean squares of the snapshots within which the single-precision pass neither overflows nor
# underflows: its products reach ~n k^0.5 times the mean square, float32 spans 1e-38 to 3e38.
F32_SAFE = (1e-20, 1e20)


def _orth_factor(Y: np.ndarray, gram: np.ndarray) -> np.ndarray | None:
    """R (l x l, upper) with ``Y R^-1`` orthonormal, from ``gram = Y^T Y`` (Cholesky QR, a
    second pass on ``Y R_1^-1`` restoring orthogonality to machine precision); None when Y is
    too ill-conditioned for it."""
    try:
        R1 = np.linalg.cholesky(gram).T
        Q1 = Y @ np.linalg.inv(R1)
        R2 = np.linalg.cholesky(Q1.T @ Q1).T
    except np.linalg.LinAlgError:
        return None
    R = R2 @ R1
    return R if np.all(np.isfinite(R)) else None


def _sketch(blocks: list[np.ndarray], width: int, power_iters: int, rng):
    """Orthonormal Q (n, width) spanning the leading column space of ``M = hstack(blocks)``,
    ``Bt = M^T Q`` (k, width) and ``sum(M**2)`` (Halko et al. Alg. 4.4 with ``power_iters``
    subspace iterations, the blocks never copied).

    Each of the ``power_iters + 1`` passes is :func:`_fused_pass`: from ``Y = M W`` it also
    forms ``M^T Y``, which is both the next iteration's start (``W = orth(M^T Y)``, so the
    subspace is that of ``(M M^T)^q M Omega``) and, after the last pass,
    ``Bt = M^T Y R^-1`` for ``Q = Y R^-1``; ``Y^T Y = W^T M^T Y`` comes free.  The snapshots
    are read ``power_iters + 1`` times in all (the sum of squares rides on the first pass).

    With power iterations the first pass only finds the subspace the next one refines, so it
    runs in single precision (twice the rate): its error (~1e-7) tilts the start of the
    iteration, not the exactness of the final projection."""
    k = sum(b.shape[1] for b in blocks)
    W = rng.standard_normal((k, width))
    Y, C, total = _fused_pass(blocks, W, sumsq=True, dtype=np.float32 if power_iters else np.float64)
    if not np.isfinite(total):
        return None, None, total
    if power_iters and not F32_SAFE[0] < total / (blocks[0].shape[0] * k) < F32_SAFE[1]:
        Y, C, _ = _fused_pass(blocks, W)  # single precision would overflow or underflow
    for _ in range(power_iters):
        W, _ = np.linalg.qr(C.astype(float))
        Y, C, _ = _fused_pass(blocks, W)
    gram = W.T @ C
    R = _orth_factor(Y, 0.5 * (gram + gram.T))
    if R is None:  # rank-deficient sketch (data of lower rank than the sketch): Householder
        Q = np.linalg.qr(Y)[0]
        return Q, np.vstack([b.T @ Q for b in blocks]), total
    Rinv = np.linalg.inv(R)
    return Y @ Rinv, C @ Rinv, total


def _checked_snapshots(X, U, Xnext):
    """X, U, X' as :func:`~input_design_ros.identification.checks.split_snapshots` gives them, each
    checked finite (a :class:`DataError` names the first bad entry)."""
    X, U, Xn = split_snapshots(X, U, Xnext)
    check_finite("X", X)
    check_finite("X'", Xn)
    check_finite("U", U)
    return X, U, Xn


def _dmdc_randomized(S, U, p, r, energy, Xnext, sketch, oversample, power_iters, seed):
    """The randomized path; None when the ranks turn out too large for it to pay.

    One sketch Q of the snapshots' column space serves both SVDs: ``X ~ Q Bx``,
    ``X' ~ Q Bn`` with Bx, Bn small, so Z = [X; U] ~ diag(Q, I) [Bx; U] and every factor
    below is a (width x k) computation; only the basis Q (Bn V_h / S_h) is n-sized."""
    X, U, Xn = split_snapshots(S, U, Xnext)
    check_finite("U", U)
    n, k = X.shape
    m = U.shape[0]
    consecutive = Xnext is None
    blocks = [np.asarray(S, float)] if consecutive else [X, Xn]
    rng = np.random.default_rng(seed)
    width = max(sketch, max(p or 0, r or 0) + oversample)
    tz = tn = None  # ||Z||_F^2 and ||X'||_F^2: the same for every sketch
    while True:
        if 2 * width > k:
            return None  # the exact Gram path is cheaper from here
        with np.errstate(over="ignore", invalid="ignore"):  # bad values are named below
            Q, Bt, total = _sketch(blocks, width, power_iters, rng)
        if tz is None:
            if not np.isfinite(total):
                for name, block in zip(("X", "X'"), (X, Xn)):
                    check_finite(name, block)  # names the first bad entry
                raise DataError(f"the snapshots overflow double precision (sum of squares {total})")
            # total covers S (consecutive) or X and X' (separate): what X and X' each hold follows
            tx = total - _sumsq(blocks[0][:, -1:]) if consecutive else _sumsq(X)
            tn = total - _sumsq(blocks[0][:, :1]) if consecutive else total - tx
            tz = tx + _sumsq(U)
        Bx, Bn = (Bt[:-1].T, Bt[1:].T) if consecutive else (Bt[:k].T, Bt[k:].T)
        _, sz, Vzt = np.linalg.svd(np.vstack([Bx, U]), full_matrices=False)
        _, sx, Vxt = np.linalg.svd(Bn, full_matrices=False)
        if sz[0] <= 0 or sx[0] <= 0:
            raise DataError("all snapshots are zero")
        pz = _rank(sz, p, energy, tz, "p", n + m)
        rx = _rank(sx, r, energy, tn, "r", n)
        if energy is not None:
            pz = max(pz, min(rx + m, _rank(sz, None, None, 0.0, "p", n + m)))
        # the sketch must hold the kept modes plus a margin, or the last of them are inexact
        if max(pz, rx) + oversample <= Q.shape[1]:
            break
        width *= 2
    p, r = pz, rx
    if r > p:
        raise DataError(f"r = {r} exceeds p = {p}: the output space cannot be richer than Z")
    if k <= r + m:
        raise DataError(f"too few samples: {k} for r + m = {r + m} reduced regressors")
    Sz, Vz = sz[:p], Vzt[:p].T
    Sx, Vx = sx[:r], Vxt[:r].T
    # The Gram path's formulas with U_h = Q Wh, Wh = Bn V_h S_h^-1 (width x r, orthonormal).
    Wh = (Bn @ Vx) / Sx
    Ut1 = (Bx @ Vz) / Sz  # U_t1 in Q coordinates (width x p)
    Ut2 = (U @ Vz) / Sz  # m x p
    UhXn = Wh.T @ Bn  # r x k
    core = UhXn @ (Vz / Sz)
    A = core @ (Ut1.T @ Wh)
    B = core @ Ut2.T
    Xr = Wh.T @ Bx
    resid = UhXn - A @ Xr - B @ U
    sigma2 = float(np.sum(resid**2)) / (r * (k - r - m))
    Zr = np.vstack([Xr, U])
    try:
        gamma = sigma2 * np.linalg.inv(Zr @ Zr.T)
    except np.linalg.LinAlgError as exc:
        raise DataError(f"reduced data are rank-deficient ({exc}); excite every input") from exc
    return DMDcModel(A=A, B=B, basis=Q @ Wh, sv_z=Sz, sv_x=Sx,
                     energy_z=float(np.sum(Sz**2) / tz), energy_x=float(np.sum(Sx**2) / tn),
                     sigma2=sigma2, gamma=gamma, samples=k)
