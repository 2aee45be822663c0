"""Streaming DMDc: a POD basis kept by rank updates and reduced statistics updated per sample.

For a field of n values (n ~ 5e4) a batch :func:`~input_design_ros.identification.dmdc.dmdc` per sample is
out of the question and no node can hold the k x n snapshots.  :class:`StreamingDMDc` keeps

- ``Q`` (n, r): an orthonormal basis of the states seen, grown one column at a time by the
  residual of a new state (Brand's incremental SVD; Hemati, Williams & Rowley 2014, "Dynamic
  mode decomposition for large and streaming datasets") when its share of the state's energy,
  ``||x - Q Q^T x|| / ||x||``, exceeds ``grow_tol``;
- the reduced sufficient statistics ``sum z~ z~^T``, ``sum x~' z~^T``, ``sum x~' x~'^T`` with
  ``x~ = Q^T x`` and ``z~ = [x~; u]`` (a :class:`~input_design_ros.identification.statistics.SufficientStats`
  of r states), updated per sample in O(n r) time (two projections) and O(r^2) for the sums.

Memory is the basis, O(n r), whatever the number of samples.  When the basis changes the
statistics are carried over exactly: they are quadratic forms in the basis, so a new basis
``Q' = Q P`` (P (r, r') with orthonormal columns: a rotation, truncation or, padded with a zero
row, a new column) gives ``x~' = P^T x~`` and every sum transforms by ``P``.  What the old
samples had outside ``span Q`` (the residuals below ``grow_tol``, the truncated modes) is not
in the sums; :attr:`StreamingDMDc.discarded_energy` says how much.

The model (:meth:`StreamingDMDc.reduction`) is the batch DMDc of the kept statistics: POD modes
of X' from the eigen-decomposition of ``sum x~' x~'^T`` (r x r), truncated to the smallest rank
capturing ``energy`` of ``||X'||_F^2`` (at most ``max_rank``), and the least-squares fit of the
statistics in those modes.  That is O(r^3) and touches no n-vector, so ``Gamma~``, ``sigma2``
and ``tr Gamma~`` are available at every sample.  The stored basis is truncated back to that
criterion only when it reaches ``max_rank + GROW_SLACK`` columns (one O(n r^2) product then),
so the per-sample cost stays O(n r) amortised.

Equivalence with batch DMDc: on data lying exactly in a subspace the online model *is* batch
DMDc with all nonzero modes (test/identification/test_streaming_dmdc.py checks angles and reduced A, B to 1e-8
after alignment); on noisy data the basis misses the residuals it did not take in, which the
same test bounds.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from threadpoolctl import ThreadpoolController

from .checks import DataError
from .least_squares import LeastSquaresFit
from .statistics import SufficientStats

# Columns allowed beyond max_rank before the basis is truncated: the O(n r^2) truncation then
# runs once per GROW_SLACK growths, not at every sample of a noisy stream.
GROW_SLACK = 8
# Eigenvalues of sum x~' x~'^T below this fraction of the largest are numerically zero (squared
# singular values: 1e-14 is dmdc.SV_RTOL^2).
EIG_RTOL = 1e-14
GROW_TOL_MIN = 1e-7
# The per-sample products are memory-bound matrix-vector products: BLAS threads do not speed
# them up, and on a shared machine (four nodes on two cores) they thrash - 9 ms instead of
# 2.4 ms for n = 51,200, r = 20 - so an update runs on one BLAS thread.
_BLAS = ThreadpoolController()


@dataclass(frozen=True)
class ReducedBasis:
    """Reduced coordinates ``x~ = V^T Q^T x`` of normalised states: ``Q`` (n, r) the stored basis
    (only its first ``r`` columns are read; they never change once written), ``V`` (r, k) the
    POD modes kept.  ``project``: (n,) or (n, j) -> (k,) or (k, j); ``lift`` the inverse on the span."""

    Q: np.ndarray
    r: int
    V: np.ndarray

    @property
    def n(self) -> int:
        return self.Q.shape[0]

    @property
    def k(self) -> int:
        return self.V.shape[1]

    def project(self, x: np.ndarray) -> np.ndarray:
        return self.V.T @ (self.Q[:, :self.r].T @ x)

    def lift(self, z: np.ndarray) -> np.ndarray:
        return self.Q[:, :self.r] @ (self.V @ z)

    def modes(self) -> np.ndarray:
        """The basis (n, k) itself (one O(n r k) product)."""
        return self.Q[:, :self.r] @ self.V


@dataclass(frozen=True)
class Reduction:
    """The model at one sample: ``basis``; ``stats`` the sufficient statistics in its k
    coordinates (``stats.ZZ`` is the planner's ``W_past``); ``fit`` their least-squares fit
    (A~ (k, k), B~ (k, m), sigma2, Gamma~ ((k+m) x (k+m))); ``energy`` the share of
    ``||X'||_F^2`` the k modes capture (discarded residuals counted as lost)."""

    basis: ReducedBasis
    stats: SufficientStats
    fit: LeastSquaresFit
    energy: float


class StreamingDMDc:
    """Streaming DMDc for n states and m inputs (see the module docstring).

    energy in (0, 1]: share of ``||X'||_F^2`` the model keeps; max_rank: at most that many
    modes; grow_tol in [1e-7, 1]: relative residual ``||x - Q Q^T x|| / ||x||`` above which a state
    grows the basis; forgetting as :class:`SufficientStats` (the energies decay with it).
    """

    def __init__(self, n: int, m: int, energy: float = 0.999, max_rank: int = 30, grow_tol: float = 1e-3,
                 forgetting: float = 1.0, control_names: tuple[str, ...] | None = None):
        if not 0.0 < energy <= 1.0:
            raise ValueError(f"dmdc.energy must be in (0, 1], got {energy}")
        if max_rank < 1:
            raise ValueError(f"dmdc.max_rank must be at least 1, got {max_rank}")
        if not GROW_TOL_MIN <= grow_tol <= 1.0:  # below, rounding in |v|^2 - |c|^2 would grow the basis
            raise ValueError(f"dmdc.grow_tol must be in [{GROW_TOL_MIN:g}, 1], got {grow_tol}")
        self.n, self.m = int(n), int(m)
        self.energy, self.max_rank, self.grow_tol = float(energy), int(max_rank), float(grow_tol)
        self.forgetting = float(forgetting)
        self.control_names = control_names
        self._cap = min(self.max_rank + GROW_SLACK, self.n)
        self._Q = np.empty((self.n, self._cap), order="F")
        self.r = 0
        self.stats = SufficientStats(0, self.m, self.forgetting, (), control_names)
        self.xn_energy = 0.0  # sum ||x'||^2 (normalised units, with forgetting)
        self.discarded_energy = 0.0  # of it, what the statistics do not hold
        self.truncations = 0
        self._cached: tuple[np.ndarray, np.ndarray, int] | None = None  # last x', its coefficients, r then

    # -- the statistics' interface (what the session calls) -----------------------------------
    @property
    def count(self) -> float:
        return self.stats.count

    @property
    def ZZ(self) -> np.ndarray:
        """``sum z~ z~^T`` ((r+m) x (r+m)) in the stored basis."""
        return self.stats.ZZ

    def _accumulate(self, x: np.ndarray, u: np.ndarray, xn: np.ndarray) -> None:
        """One checked sample in normalised units: x (n,), u (m,), x' (n,).  O(n r)."""
        with _BLAS.limit(limits=1, user_api="blas"):
            self._update(x, u, xn)

    def _update(self, x: np.ndarray, u: np.ndarray, xn: np.ndarray) -> None:
        if self.r + 2 > self._cap:  # room for x and x' to grow the basis
            self._truncate()
        if self.forgetting < 1.0:
            self.xn_energy *= self.forgetting
            self.discarded_energy *= self.forgetting
        cached = self._cached
        if cached is not None and cached[2] == self.r and np.array_equal(cached[0], x):
            cx = cached[1]  # x is the last sample's x': its coefficients are known
        else:
            cx = self._coefficients(x, count=False)
        r_x = self.r
        cn = self._coefficients(xn, count=True)
        if self.r > r_x:  # x' grew the basis: x's components along the new columns, exactly
            cx = np.concatenate([cx, self._Q[:, r_x:self.r].T @ x])
        self._cached = (xn, cn, self.r)
        self.stats._accumulate(cx, u, cn)

    def add_block(self, X: np.ndarray, U: np.ndarray, Xn: np.ndarray) -> None:
        """k checked samples (n, k), (m, k), (n, k), oldest first."""
        for j in range(X.shape[1]):
            self._accumulate(X[:, j], U[:, j], Xn[:, j])

    def copy(self) -> StreamingDMDc:
        """A consistent copy for another thread: O(r^2); the basis is shared (columns below r
        are never written again, and a truncation writes a new array)."""
        out = StreamingDMDc.__new__(StreamingDMDc)
        out.__dict__.update(self.__dict__)
        out.stats = self.stats.copy()
        out._cap = self.r  # a copy must never write into the shared buffer
        return out

    def fit(self) -> LeastSquaresFit:
        return self.reduction().fit

    # -- the model --------------------------------------------------------------------------
    def reduction(self) -> Reduction:
        """The reduced model of every sample so far (O(r^3)); :class:`DataError` when there is none."""
        if self.r == 0:
            raise DataError("all states are zero: no basis yet")
        w, V = self._pod()
        k = self._rank(w)
        P = V[:, :k]
        stats = _transformed(self.stats, P, tuple(f"mode{i}" for i in range(k)))
        fit = stats.fit()
        energy = float(w[:k].sum() / self.xn_energy) if self.xn_energy > 0 else 1.0
        return Reduction(ReducedBasis(self._Q, self.r, P), stats, fit, energy)

    def _pod(self) -> tuple[np.ndarray, np.ndarray]:
        """POD of X' within the basis: eigenvalues (descending, >= 0) and vectors of sum x~' x~'^T."""
        w, V = np.linalg.eigh(self.stats.XnXn)
        return np.clip(w[::-1], 0.0, None), V[:, ::-1]

    def _rank(self, w: np.ndarray) -> int:
        nonzero = max(1, int(np.sum(w > EIG_RTOL * max(w[0], 1e-300))))
        total = max(self.xn_energy, float(w.sum()))
        cum = np.cumsum(w) / total if total > 0 else np.ones_like(w)
        reach = int(np.searchsorted(cum, self.energy - 1e-12) + 1)
        return max(1, min(reach, nonzero, self.max_rank))

    # -- the basis --------------------------------------------------------------------------
    def _coefficients(self, v: np.ndarray, count: bool) -> np.ndarray:
        """Q^T v, growing the basis by v's residual when it is above grow_tol of v.

        The basis (n x r, ~15 MB at n = 51,200) does not fit in cache, so each pass over it is
        the cost: a state that does not grow the basis reads it once (its residual energy is
        ``|v|^2 - |c|^2``, exact enough for a threshold of grow_tol^2 >> eps); one that grows
        it reads it again for the residual and twice more to re-orthogonalise it (classical
        Gram-Schmidt, "twice is enough"), so the basis stays orthonormal to ~eps."""
        r = self.r
        Q = self._Q[:, :r]
        vv = float(v @ v)
        if count:
            self.xn_energy += vv
        c = Q.T @ v
        ee = max(vv - float(c @ c), 0.0)
        if ee <= (self.grow_tol**2) * vv or vv == 0.0:
            if count:
                self.discarded_energy += ee
            return c
        e = v - Q @ c
        c2 = Q.T @ e  # always: one pass's error compounds over growths (measured: 1e-6 by r = 11)
        e -= Q @ c2
        c += c2
        rho = float(np.sqrt(e @ e))
        if r >= self._cap:  # a copy's basis is full: it does not grow
            if count:
                self.discarded_energy += rho**2
            return c
        self._Q[:, r] = e / rho
        self.r = r + 1
        self.stats = _transformed(self.stats, np.eye(r, r + 1), self.stats.state_names + (f"q{r}",))
        return np.concatenate([c, [rho]])

    def _truncate(self) -> None:
        """Back to the energy criterion: Q <- Q V_k (the POD modes kept), statistics by V_k."""
        w, V = self._pod()
        k = min(self._rank(w), self.max_rank)
        P = V[:, :k]
        self.discarded_energy += float(w[k:].sum())
        Q = np.empty((self.n, self._cap), order="F")  # a new array: snapshots keep the old one
        Q[:, :k] = self._Q[:, :self.r] @ P
        self._Q, self.r = Q, k
        self.stats = _transformed(self.stats, P, tuple(f"q{i}" for i in range(k)))
        self._cached = None
        self.truncations += 1

    @property
    def basis_bytes(self) -> int:
        """Memory held for the basis (the only n-sized array)."""
        return int(self._Q.nbytes)


def _transformed(stats: SufficientStats, P: np.ndarray, names: tuple[str, ...]) -> SufficientStats:
    """The statistics in coordinates ``x~' = P^T x~`` (P (r, r')): every sum is a quadratic form."""
    r, r2 = P.shape
    m = stats.m
    T = np.zeros((r2 + m, r + m))
    T[:r2, :r] = P.T
    T[r2:, r:] = np.eye(m)
    return SufficientStats(r2, m, stats.forgetting, names, stats.control_names,
                           T @ stats.ZZ @ T.T, P.T @ stats.XnZ @ T.T, P.T @ stats.XnXn @ P,
                           T @ stats.Zsum, stats.count)
