"""Least-squares identification of ``x_{t+1} = A x_t + B u_t + v_t`` and its covariance.

Notation (the paper's, Section III): ``X`` (n x k) states, ``U`` (m x k) inputs held between
samples, ``X'`` (n x k) next states, ``Z = [X; U]`` (d x k, d = n + m), ``Theta = [A B] = X' Z^+``.
With ``v_t ~ N(0, sigma^2 I)``: ``Cov(Theta) = I_n (x) Gamma``, ``Gamma = sigma^2 (Z Z^T)^-1``,
``tr Cov = n tr Gamma`` and ``RMSE = sqrt(tr Cov / (n (n + m)))``.

Everything here works in whatever coordinates it is given.  The scalar-noise model only makes
sense when signals are of comparable size, so callers identify in the coordinates of a
:class:`~input_design_ros.identification.scaling.Scaling` (each signal divided by its range in
the first data set), and :func:`identify` does both.  ``sigma2``, ``Gamma``, ``trace_gamma`` and
``rmse`` are then in those normalised units; ``A`` and ``B`` are mapped back to data units.
The online form of the same fit is :class:`~input_design_ros.identification.statistics.SufficientStats`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from .checks import DataError, check_finite, default_names, rank_report, split_snapshots
from .scaling import Scaling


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
    xn = default_names(state_names, "x", n)
    un = default_names(control_names, "u", m)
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
    xn = default_names(state_names, "x", n)
    un = default_names(control_names, "u", m)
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
        xn = default_names(state_names, "x", X.shape[0])
        un = default_names(control_names, "u", U.shape[0])
        check_finite("X", X, xn)
        check_finite("U", U, un)
        scaling = Scaling.from_data(X, U, center=center)
    scaled = fit_least_squares(scaling.x(X), scaling.u(U), None, state_names, control_names)
    A, B = scaling.model_to_data(scaled.A, scaled.B)
    data = LeastSquaresFit(A, B, scaled.sigma2, scaled.gamma, scaled.samples,
                           scaled.state_names, scaled.control_names)
    return data, scaled, scaling
