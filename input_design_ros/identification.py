"""Least-squares identification of ``x_{t+1} = A x_t + B u_t + v_t`` and its covariance.

Notation (the paper's, Section III): ``X`` (n x k) states, ``U`` (m x k) inputs held between
samples, ``X'`` (n x k) next states, ``Z = [X; U]`` (d x k, d = n + m), ``Theta = [A B] = X' Z^+``.
With ``v_t ~ N(0, sigma^2 I)``: ``Cov(Theta) = I_n (x) Gamma``, ``Gamma = sigma^2 (Z Z^T)^-1``,
``tr Cov = n tr Gamma`` and ``RMSE = sqrt(tr Cov / (n (n + m)))``.

Everything here works in whatever coordinates it is given.  The scalar-noise model only makes
sense when signals are of comparable size, so callers identify in the coordinates of a
:class:`Scaling` (each signal divided by its range in the first data set, not shifted, so the
model stays linear and maps back to data units exactly).  ``sigma2``, ``Gamma``, ``trace_gamma``
and ``rmse`` are then in those normalised units; ``A`` and ``B`` are mapped back to data units.

:class:`SufficientStats` is the online form: ``Z Z^T``, ``X' Z^T``, ``X' X'^T`` and the sample
count, updated per sample in O(d^2) and giving the batch fit.  The design layer needs exactly
``Z Z^T``, so the same object feeds the planner.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg as sla

# Singular values of Z below this fraction of the largest make Z Z^T numerically singular:
# (1e-8)^2 = 1e-16 is at the edge of float64 for the Gram matrix.
RANK_RTOL = 1e-8


class DataError(ValueError):
    """Identification data that cannot give a trustworthy fit; the message names the problem."""


def _names(names: Sequence[str] | None, prefix: str, count: int) -> list[str]:
    if names is None:
        return [f"{prefix}{i}" for i in range(count)]
    names = [str(s) for s in names]
    if len(names) != count:
        raise DataError(f"{len(names)} {prefix} names given for {count} {prefix} signals")
    return names


def check_finite(name: str, array: np.ndarray, signal_names: Sequence[str] | None = None) -> None:
    """Raise :class:`DataError` naming the first signals (rows) and sample holding NaN/inf."""
    bad = ~np.isfinite(array)
    if not bad.any():
        return
    if array.ndim == 1:
        idx = np.flatnonzero(bad)
        label = signal_names[idx[0]] if signal_names is not None else f"entry {idx[0]}"
        raise DataError(f"{name} contains NaN/inf ({bad.sum()} values, first: {label})")
    rows = np.flatnonzero(bad.any(axis=1))
    labels = [signal_names[r] if signal_names is not None else f"row {r}" for r in rows[:5]]
    col = int(np.flatnonzero(bad[rows[0]])[0])
    raise DataError(
        f"{name} contains NaN/inf in {', '.join(labels)} (first at sample {col}; "
        f"{int(bad.sum())} values in all)"
    )


def split_snapshots(
    X: np.ndarray, U: np.ndarray, Xnext: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Return ``(X, U, X')`` from snapshot data, validated.

    ``X`` is either n x (k+1) consecutive states (``Xnext`` omitted: ``X' = X[:, 1:]``) or
    n x k with ``Xnext`` n x k given.  ``U`` is m x k, ``u_t`` held from sample t to t+1.
    """
    X = np.asarray(X, dtype=float)
    U = np.asarray(U, dtype=float)
    if X.ndim != 2 or U.ndim != 2:
        raise DataError(f"X and U must be 2-D (signals x samples); got X{X.shape}, U{U.shape}")
    if Xnext is None:
        if X.shape[1] != U.shape[1] + 1:
            raise DataError(
                f"X must hold one more sample than U (k+1 states for k inputs): "
                f"X has {X.shape[1]} samples, U has {U.shape[1]}"
            )
        return X[:, :-1], U, X[:, 1:]
    Xnext = np.asarray(Xnext, dtype=float)
    if Xnext.shape != X.shape or X.shape[1] != U.shape[1]:
        raise DataError(f"shapes disagree: X{X.shape}, U{U.shape}, X'{Xnext.shape}")
    return X, U, Xnext


def rank_report(
    gram: np.ndarray,
    names: Sequence[str],
    samples: int,
    zsum: np.ndarray | None = None,
    rtol: float = RANK_RTOL,
) -> str | None:
    """Explain why the data ``Z`` (``gram = Z Z^T``, row sums ``zsum``) cannot give a fit.

    Names identically zero signals, constant signals (their effect is indistinguishable from
    an offset the model does not have, so the issue is excitation even when Z is full rank),
    and linearly dependent groups.  Returns None when the data are fine.
    """
    d = gram.shape[0]
    diag = np.diag(gram)
    zero = [names[i] for i in range(d) if diag[i] <= 0.0]
    constant = []
    if zsum is not None and samples > 1:
        mean = zsum / samples
        var = diag / samples - mean**2
        constant = [
            f"{names[i]} (= {mean[i]:.6g})"
            for i in range(d)
            if diag[i] > 0.0 and var[i] <= 1e-12 * mean[i] ** 2
        ]
    # Rank and dependencies of the signals that are not identically zero: each zero signal is an
    # exact null direction of its own, and eigh mixes those into the others' (the same eigenvalue
    # 0), which named one dependency twice, as a single signal, or not at all.
    live = np.flatnonzero(diag > 0.0)
    null = np.zeros(0, dtype=bool)
    if live.size:
        s, w, V, null = _null_directions(gram[np.ix_(live, live)], rtol)
    rank = int(live.size - null.sum())
    if rank == d and not zero and not constant:
        return None
    parts = [f"rank-deficient data: Z = [X; U] has rank {rank} of {d} over {samples:g} samples"]
    if rank == d:
        parts[0] = f"degenerate data over {samples:g} samples"
    if zero:
        parts.append("identically zero: " + ", ".join(zero))
    if constant:
        parts.append("constant: " + ", ".join(constant))
    for j in np.flatnonzero(null):
        v = V[:, j] / s
        v = v / np.max(np.abs(v))
        involved = [names[live[i]] for i in np.flatnonzero(np.abs(v) > 0.05)]
        if len(involved) == 1:
            parts.append(f"{involved[0]} carries no independent information")
        else:
            parts.append("linearly dependent: " + ", ".join(involved))
    parts.append("excite every input with a varying signal")
    return "; ".join(parts)


def _null_directions(gram: np.ndarray, rtol: float = RANK_RTOL):
    """Scale to unit diagonal (so the test is about collinearity, not units), then find the
    eigen-directions below d rtol^2 of the largest (a singular value of the unit-diagonal Z
    below sqrt(d) rtol of the largest; the sqrt(d) grows the tolerance with the number of
    signals, as the usual max(shape) eps rule does): (scale, eigenvalues, vectors, null mask)."""
    diag = np.diag(gram)
    s = np.sqrt(np.where(diag > 0, diag, 1.0))
    corr = gram / np.outer(s, s)
    w, V = np.linalg.eigh(corr)
    null = w < (rtol**2) * max(w[-1], 1e-300) * gram.shape[0]
    return s, w, V, null


def numerical_rank(gram: np.ndarray, rtol: float = RANK_RTOL) -> int:
    """Rank of ``Z Z^T`` (d x d) as the fit sees it: directions below ``sqrt(d) rtol`` of the
    largest singular value of the unit-diagonal Z, and identically zero signals, do not count."""
    gram = np.asarray(gram, float)
    if gram.size == 0:
        return 0
    _, _, _, null = _null_directions(gram, rtol)
    zero = int(np.sum(np.diag(gram) <= 0.0))
    return int(max(0, gram.shape[0] - max(int(null.sum()), zero)))


@dataclass(frozen=True)
class LeastSquaresFit:
    """A least-squares model and its uncertainty.

    A (n x n), B (n x m), gamma (d x d) = sigma2 (Z Z^T)^-1, sigma2 = SSR / (n (k - d)): the
    unbiased residual variance per state for k samples and d = n + m regressors per row.
    """

    A: np.ndarray
    B: np.ndarray
    sigma2: float
    gamma: np.ndarray
    samples: float
    state_names: tuple[str, ...] = ()
    control_names: tuple[str, ...] = ()

    @property
    def n(self) -> int:
        return self.A.shape[0]

    @property
    def m(self) -> int:
        return self.B.shape[1]

    @property
    def theta(self) -> np.ndarray:
        return np.hstack([self.A, self.B])

    @property
    def trace_gamma(self) -> float:
        return float(np.trace(self.gamma))

    @property
    def trace_cov(self) -> float:
        """``tr Cov(Theta) = n tr Gamma``: the paper's objective."""
        return self.n * self.trace_gamma

    @property
    def rmse(self) -> float:
        """``sqrt(tr Cov / (n (n + m)))``: expected parameter RMSE of an unbiased estimate."""
        return float(np.sqrt(self.trace_cov / (self.n * (self.n + self.m))))

    def predict(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """One step ``A x + B u`` for x (n,) or (n, k) and u (m,) or (m, k)."""
        return self.A @ x + self.B @ u

    def summary(self) -> dict:
        return {
            "A": self.A.tolist(),
            "B": self.B.tolist(),
            "sigma2": self.sigma2,
            "trace_gamma": self.trace_gamma,
            "trace_cov": self.trace_cov,
            "rmse": self.rmse,
            "samples": int(round(self.samples)),
            "state_names": list(self.state_names),
            "control_names": list(self.control_names),
        }


def _fit_from_gram(
    ZZ: np.ndarray,
    Zsum: np.ndarray,
    XnZ: np.ndarray,
    ssr_fn,
    samples: float,
    n: int,
    m: int,
    state_names: Sequence[str] | None,
    control_names: Sequence[str] | None,
) -> LeastSquaresFit:
    d = n + m
    xn = _names(state_names, "x", n)
    un = _names(control_names, "u", m)
    if samples <= d:
        raise DataError(
            f"too few samples: {samples:g} for {d} regressors (n={n} states + m={m} inputs); "
            f"need more than {d} to estimate [A B] and its noise"
        )
    report = rank_report(ZZ, xn + un, samples, Zsum)
    if report is not None:
        raise DataError(report)
    try:
        chol = sla.cho_factor(ZZ, lower=True)
    except np.linalg.LinAlgError as exc:
        raise DataError(f"Z Z^T is not positive definite ({exc}); excite every signal") from exc
    theta = sla.cho_solve(chol, XnZ.T).T
    ssr = max(float(ssr_fn(theta)), 0.0)
    sigma2 = ssr / (n * (samples - d))
    gamma = sigma2 * sla.cho_solve(chol, np.eye(d))
    gamma = 0.5 * (gamma + gamma.T)
    return LeastSquaresFit(
        A=theta[:, :n],
        B=theta[:, n:],
        sigma2=sigma2,
        gamma=gamma,
        samples=samples,
        state_names=tuple(xn),
        control_names=tuple(un),
    )


def fit_least_squares(
    X: np.ndarray,
    U: np.ndarray,
    Xnext: np.ndarray | None = None,
    state_names: Sequence[str] | None = None,
    control_names: Sequence[str] | None = None,
) -> LeastSquaresFit:
    """Batch least squares ``Theta = X' Z^+`` (see :func:`split_snapshots` for shapes).

    Solved with an orthogonal factorisation of ``Z^T`` rather than the normal equations, so it
    is the accurate reference the online statistics are tested against.
    """
    X, U, Xn = split_snapshots(X, U, Xnext)
    n, m = X.shape[0], U.shape[0]
    xn = _names(state_names, "x", n)
    un = _names(control_names, "u", m)
    check_finite("X", np.hstack([X, Xn]), xn)
    check_finite("U", U, un)
    Z = np.vstack([X, U])
    k = Z.shape[1]
    if k <= n + m:
        raise DataError(
            f"too few samples: {k} for {n + m} regressors (n={n} states + m={m} inputs); "
            f"need more than {n + m}"
        )
    report = rank_report(Z @ Z.T, xn + un, k, Z.sum(axis=1))
    if report is not None:
        raise DataError(report)
    Q, R = np.linalg.qr(Z.T)
    theta = sla.solve_triangular(R, Q.T @ Xn.T).T
    resid = Xn - theta @ Z
    sigma2 = float(np.sum(resid**2)) / (n * (k - n - m))
    Rinv = sla.solve_triangular(R, np.eye(n + m))
    gamma = sigma2 * (Rinv @ Rinv.T)
    return LeastSquaresFit(theta[:, :n], theta[:, n:], sigma2, gamma, k, tuple(xn), tuple(un))


def block_weights(forgetting: float, k: int) -> tuple[np.ndarray, float]:
    """Weights (k,) of a block of k samples, oldest first, under exponential ``forgetting``,
    and the factor ``forgetting**k`` by which everything before the block decays."""
    if forgetting < 1.0:
        return forgetting ** np.arange(k - 1, -1, -1), forgetting**k
    return np.ones(k), 1.0


@dataclass
class SufficientStats:
    """Online least-squares statistics for n states and m inputs.

    ``ZZ`` (d x d) = sum z z^T, ``XnZ`` (n x d) = sum x' z^T, ``XnXn`` (n x n) = sum x' x'^T and
    ``Zsum`` (d,) = sum z (to name constant signals) and
    ``count`` = number of samples (or, with exponential forgetting ``0 < forgetting <= 1``, the
    effective weight sum ``sum lambda^age``).  Updates cost O(d^2) per sample.
    """

    n: int
    m: int
    forgetting: float = 1.0
    state_names: tuple[str, ...] | None = None
    control_names: tuple[str, ...] | None = None
    ZZ: np.ndarray = field(default=None)  # type: ignore[assignment]
    XnZ: np.ndarray = field(default=None)  # type: ignore[assignment]
    XnXn: np.ndarray = field(default=None)  # type: ignore[assignment]
    Zsum: np.ndarray = field(default=None)  # type: ignore[assignment]
    count: float = 0.0

    def __post_init__(self) -> None:
        if not 0.0 < self.forgetting <= 1.0:
            raise ValueError(f"forgetting must be in (0, 1], got {self.forgetting}")
        d = self.n + self.m
        if self.ZZ is None:
            self.ZZ = np.zeros((d, d))
            self.XnZ = np.zeros((self.n, d))
            self.XnXn = np.zeros((self.n, self.n))
            self.Zsum = np.zeros(d)

    @property
    def d(self) -> int:
        return self.n + self.m

    def add(self, x: np.ndarray, u: np.ndarray, x_next: np.ndarray) -> None:
        """Add one sample: state x (n,), input u (m,) held over the step, next state (n,)."""
        x = np.asarray(x, dtype=float).reshape(-1)
        u = np.asarray(u, dtype=float).reshape(-1)
        xn = np.asarray(x_next, dtype=float).reshape(-1)
        if x.size != self.n or u.size != self.m or xn.size != self.n:
            raise DataError(
                f"sample sizes x={x.size}, u={u.size}, x'={xn.size}; expected n={self.n}, m={self.m}"
            )
        check_finite("sample x", x, self.state_names)
        check_finite("sample u", u, self.control_names)
        check_finite("sample x'", xn, self.state_names)
        self._accumulate(x, u, xn)

    def _accumulate(self, x: np.ndarray, u: np.ndarray, xn: np.ndarray) -> None:
        """:meth:`add` for a sample its caller has already checked (sizes, finite): the
        session validates in data units once, so the per-sample path does not check twice."""
        z = np.concatenate([x, u])
        lam = self.forgetting
        if lam < 1.0:
            self.ZZ *= lam
            self.XnZ *= lam
            self.XnXn *= lam
            self.Zsum *= lam
            self.count *= lam
        self.ZZ += np.outer(z, z)
        self.Zsum += z
        self.XnZ += np.outer(xn, z)
        self.XnXn += np.outer(xn, xn)
        self.count += 1.0

    def add_block(self, X: np.ndarray, U: np.ndarray, Xnext: np.ndarray | None = None) -> None:
        """Append k samples at once (shapes as :func:`split_snapshots`), oldest first."""
        X, U, Xn = split_snapshots(X, U, Xnext)
        if X.shape[0] != self.n or U.shape[0] != self.m:
            raise DataError(f"block has n={X.shape[0]}, m={U.shape[0]}; expected {self.n}, {self.m}")
        check_finite("X", np.hstack([X, Xn]), self.state_names)
        check_finite("U", U, self.control_names)
        Z = np.vstack([X, U])
        w, decay = block_weights(self.forgetting, Z.shape[1])
        if decay != 1.0:
            self.ZZ *= decay
            self.XnZ *= decay
            self.XnXn *= decay
            self.Zsum *= decay
        self.count = self.count * decay + float(w.sum())
        self.ZZ += (Z * w) @ Z.T
        self.XnZ += (Xn * w) @ Z.T
        self.XnXn += (Xn * w) @ Xn.T
        self.Zsum += Z @ w

    def merge(self, other: SufficientStats) -> SufficientStats:
        """Statistics of both data sets (order does not matter without forgetting)."""
        if (other.n, other.m) != (self.n, self.m):
            raise DataError(f"cannot merge n,m={other.n},{other.m} into {self.n},{self.m}")
        out = self.copy()
        out.ZZ += other.ZZ
        out.XnZ += other.XnZ
        out.XnXn += other.XnXn
        out.Zsum += other.Zsum
        out.count += other.count
        return out

    def copy(self) -> SufficientStats:
        return SufficientStats(
            self.n, self.m, self.forgetting, self.state_names, self.control_names,
            self.ZZ.copy(), self.XnZ.copy(), self.XnXn.copy(), self.Zsum.copy(), self.count,
        )

    def fit(self) -> LeastSquaresFit:
        """The least-squares fit of all data so far; :class:`DataError` if it is not defined."""

        def ssr(theta: np.ndarray) -> float:
            # SSR = tr(X'X'^T) - tr(Theta Z X'^T) at the least-squares optimum.
            return float(np.trace(self.XnXn) - np.sum(theta * self.XnZ))

        return _fit_from_gram(
            self.ZZ, self.Zsum, self.XnZ, ssr, self.count, self.n, self.m,
            self.state_names, self.control_names,
        )

    @classmethod
    def from_data(cls, X, U, Xnext=None, forgetting: float = 1.0, state_names=None,
                  control_names=None) -> SufficientStats:
        X, U, Xn = split_snapshots(X, U, Xnext)
        stats = cls(X.shape[0], U.shape[0], forgetting,
                    tuple(state_names) if state_names is not None else None,
                    tuple(control_names) if control_names is not None else None)
        stats.add_block(X, U, Xn)
        return stats


@dataclass(frozen=True)
class Scaling:
    """Per-signal normalisation ``s = (value - offset) / scale`` for states and inputs.

    The default offsets are zero: shifting would add a constant term the linear model lacks.
    ``scale`` is each signal's range (max - min) in the data it was built from, as the reference
    min-max scales rows, so every normalised signal spans about one unit.  Build it once from the
    first data set and keep it: objectives in different scalings are not comparable.
    """

    x_offset: np.ndarray
    x_scale: np.ndarray
    u_offset: np.ndarray
    u_scale: np.ndarray

    @classmethod
    def identity(cls, n: int, m: int) -> Scaling:
        return cls(np.zeros(n), np.ones(n), np.zeros(m), np.ones(m))

    @classmethod
    def from_data(cls, X: np.ndarray, U: np.ndarray, center: str = "none",
                  x_offset: np.ndarray | None = None,
                  u_offset: np.ndarray | None = None) -> Scaling:
        """Scaling from X (n x samples) and U (m x samples).

        center: ``"none"`` (offset zero, or the ``x_offset``/``u_offset`` given, e.g. trim) or
        ``"mean"`` (offset = mean of each signal: fits a model of deviations from the mean,
        right when the data hover around an equilibrium that is not the origin).
        """
        X = np.asarray(X, dtype=float)
        U = np.asarray(U, dtype=float)
        if center == "mean":
            xo, uo = X.mean(axis=1), U.mean(axis=1)
        elif center == "none":
            xo = np.zeros(X.shape[0]) if x_offset is None else np.asarray(x_offset, float)
            uo = np.zeros(U.shape[0]) if u_offset is None else np.asarray(u_offset, float)
        else:
            raise ValueError(f"center must be 'none' or 'mean', got {center!r}")
        return cls(xo, _row_scale(X - xo[:, None]), uo, _row_scale(U - uo[:, None]))

    def x(self, X: np.ndarray) -> np.ndarray:
        """Normalise states, X (n,) or (n, k)."""
        return _apply(X, self.x_offset, self.x_scale)

    def u(self, U: np.ndarray) -> np.ndarray:
        return _apply(U, self.u_offset, self.u_scale)

    def x_data(self, Xs: np.ndarray) -> np.ndarray:
        """Back to data units."""
        return _unapply(Xs, self.x_offset, self.x_scale)

    def u_data(self, Us: np.ndarray) -> np.ndarray:
        return _unapply(Us, self.u_offset, self.u_scale)

    def model_to_data(self, A_s: np.ndarray, B_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Normalised model -> data units (acting on deviations from the offsets)."""
        A = self.x_scale[:, None] * A_s / self.x_scale[None, :]
        B = self.x_scale[:, None] * B_s / self.u_scale[None, :]
        return A, B

    def model_to_scaled(self, A: np.ndarray, B: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        A_s = A * self.x_scale[None, :] / self.x_scale[:, None]
        B_s = B * self.u_scale[None, :] / self.x_scale[:, None]
        return A_s, B_s

    def to_dict(self) -> dict:
        return {k: getattr(self, k).tolist() for k in ("x_offset", "x_scale", "u_offset", "u_scale")}


def _row_scale(D: np.ndarray) -> np.ndarray:
    if D.shape[1] == 0:
        return np.ones(D.shape[0])
    rng = D.max(axis=1) - D.min(axis=1)
    mag = np.abs(D).max(axis=1)
    # A constant row is scaled by its magnitude and an all-zero row left alone: the rank check
    # names such signals, scaling must not hide them behind a division by zero.
    return np.where(rng > 0, rng, np.where(mag > 0, mag, 1.0))


def _apply(V, offset, scale):
    V = np.asarray(V, dtype=float)
    return (V - offset) / scale if V.ndim == 1 else (V - offset[:, None]) / scale[:, None]


def _unapply(V, offset, scale):
    V = np.asarray(V, dtype=float)
    return V * scale + offset if V.ndim == 1 else V * scale[:, None] + offset[:, None]


def identify(
    X: np.ndarray,
    U: np.ndarray,
    state_names: Sequence[str] | None = None,
    control_names: Sequence[str] | None = None,
    scaling: Scaling | None = None,
    center: str = "none",
) -> tuple[LeastSquaresFit, LeastSquaresFit, Scaling]:
    """Identify from snapshots X (n x (k+1)) and U (m x k) in normalised coordinates.

    Returns ``(fit_data, fit_scaled, scaling)``: ``fit_data`` has A, B in data units (acting on
    deviations from the scaling offsets) and the normalised ``sigma2``/``gamma``/``rmse`` of
    ``fit_scaled``, which is the fit the planner works with.
    """
    X = np.asarray(X, dtype=float)
    U = np.asarray(U, dtype=float)
    split_snapshots(X, U)
    if scaling is None:
        xn = _names(state_names, "x", X.shape[0])
        un = _names(control_names, "u", U.shape[0])
        check_finite("X", X, xn)
        check_finite("U", U, un)
        scaling = Scaling.from_data(X, U, center=center)
    scaled = fit_least_squares(scaling.x(X), scaling.u(U), None, state_names, control_names)
    A, B = scaling.model_to_data(scaled.A, scaled.B)
    data = LeastSquaresFit(A, B, scaled.sigma2, scaled.gamma, scaled.samples,
                           scaled.state_names, scaled.control_names)
    return data, scaled, scaling
