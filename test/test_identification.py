"""Least squares, its covariance as a statistic, and the online form."""

import re

import numpy as np
import pytest
from threadpoolctl import threadpool_limits

from input_design_ros.identification import (
    DataError,
    Scaling,
    SufficientStats,
    fit_least_squares,
    identify,
)


def simulate(A, B, k, sigma, rng, u_std=1.0, x0=None):
    n, m = B.shape
    X = np.zeros((n, k + 1))
    if x0 is not None:
        X[:, 0] = x0
    U = rng.normal(0.0, u_std, (m, k))
    V = rng.normal(0.0, sigma, (n, k))
    for t in range(k):
        X[:, t + 1] = A @ X[:, t] + B @ U[:, t] + V[:, t]
    return X, U


@pytest.fixture(autouse=True)
def one_blas_thread():
    """Thousands of tiny fits: BLAS threads only contend (on a loaded 2-core machine they made
    the Monte-Carlo tests ~50x slower)."""
    with threadpool_limits(limits=1):
        yield


@pytest.fixture
def system():
    A = np.array([[0.9, 0.2, 0.0], [-0.1, 0.8, 0.1], [0.0, 0.05, 0.7]])
    B = np.array([[0.5, 0.0], [0.0, 0.3], [0.2, 0.1]])
    return A, B


def test_recovers_known_system(system):
    A, B = system
    rng = np.random.default_rng(0)
    X, U = simulate(A, B, 5000, 0.01, rng)
    fit = fit_least_squares(X, U)
    assert np.allclose(fit.A, A, atol=5e-3)
    assert np.allclose(fit.B, B, atol=5e-3)
    assert fit.sigma2 == pytest.approx(1e-4, rel=0.05)
    assert fit.trace_cov == pytest.approx(fit.n * np.trace(fit.gamma))
    assert fit.rmse == pytest.approx(np.sqrt(fit.trace_cov / (3 * 5)))


# Monte-Carlo tolerances are Z standard errors of the estimate at hand, computed from the
# number of draws (and the draws' own spread), not fixed percentages: a 4-sigma miss on one
# of the ~30 checks below has probability ~2e-3, and the seeds are fixed.
Z_TOL = 4.0


def test_predicted_covariance_matches_monte_carlo(system):
    """The paper's heart: Cov(Theta) = I (x) sigma^2 (Z Z^T)^-1, as a statistic.

    Fix the regressors Z (inputs and states of one noisy trajectory used as a fixed design) and
    redraw only the noise on X' = Theta Z + V: the code's estimates must then be spread exactly
    as its own Gamma says, entry by entry, rows uncorrelated, and the predicted trace must match
    the mean squared error.
    """
    A, B = system
    n, m = B.shape
    d = n + m
    rng = np.random.default_rng(1)
    sigma = 0.05
    X, U = simulate(A, B, 60, sigma, rng)
    Z = np.vstack([X[:, :-1], U])
    k = Z.shape[1]
    theta = np.hstack([A, B])
    draws = 4000
    est = np.empty((draws, n, d))
    gammas = np.empty((draws, d, d))
    for i in range(draws):
        Xn = theta @ Z + rng.normal(0, sigma, (n, k))
        fit = fit_least_squares(X[:, :-1], U, Xn)
        est[i] = fit.theta
        gammas[i] = fit.gamma
    # Gamma is sigma2_hat (Z Z^T)^-1 exactly, draw by draw.
    np.testing.assert_allclose(fit.gamma / fit.sigma2, np.linalg.inv(Z @ Z.T), rtol=1e-9)
    err = est - theta
    true_gamma = sigma**2 * np.linalg.inv(Z @ Z.T)
    g = np.sqrt(np.diag(true_gamma))

    # Entry-wise: the Monte-Carlo covariance of the rows (mean known to be zero; the n rows
    # pooled, R n samples) against the mean of the code's Gamma.  Var of an entry of a sample
    # covariance of N(0, G) vectors is (G_ii G_jj + G_ij^2) / N; the mean Gamma adds the
    # spread of sigma2_hat, Var = 2 sigma^4 / (n (k - d)) per draw.
    rows = err.reshape(draws * n, d)
    emp = rows.T @ rows / rows.shape[0]
    mean_gamma = gammas.mean(axis=0)
    se_emp = np.sqrt((np.outer(g**2, g**2) + true_gamma**2) / rows.shape[0])
    se_mean = np.abs(true_gamma) * np.sqrt(2.0 / (n * (k - d) * draws))
    z = np.abs(emp - mean_gamma) / np.hypot(se_emp, se_mean)
    assert z.max() < Z_TOL, z
    # The code's Gamma is unbiased for the true one (E sigma2_hat = sigma^2 in a fixed design).
    z_true = np.abs(mean_gamma - true_gamma) / (se_mean + 1e-300 * (se_mean == 0))
    assert z_true.max() < Z_TOL, z_true
    # Different rows are uncorrelated: E[e_0i e_1j] = 0, se sqrt(G_ii G_jj / R).
    cross = err[:, 0, :].T @ err[:, 1, :] / draws
    assert (np.abs(cross) / (np.outer(g, g) / np.sqrt(draws))).max() < Z_TOL

    # Trace: the mean squared error of Theta against the mean predicted n tr Gamma, the
    # standard error of each from the spread of its R per-draw values.
    sq = np.sum(err**2, axis=(1, 2))
    pred = n * np.trace(gammas, axis1=1, axis2=2)
    se = np.hypot(sq.std(ddof=1), pred.std(ddof=1)) / np.sqrt(draws)
    assert abs(sq.mean() - pred.mean()) < Z_TOL * se
    assert abs(pred.mean() - n * np.trace(true_gamma)) < Z_TOL * pred.std(ddof=1) / np.sqrt(draws)


def _sigma2_ratios(system, draws, k, sigma, rng, fixed_design):
    A, B = system
    n, m = B.shape
    X0, U0 = simulate(A, B, k, sigma, rng)
    out = np.empty(draws)
    for i in range(draws):
        if fixed_design:
            Xn = A @ X0[:, :-1] + B @ U0 + rng.normal(0, sigma, (n, k))
            out[i] = fit_least_squares(X0[:, :-1], U0, Xn).sigma2
        else:
            X, U = simulate(A, B, k, sigma, rng)
            out[i] = fit_least_squares(X, U).sigma2
    return out / sigma**2


def test_sigma2_estimator_is_unbiased_at_small_k(system):
    """SSR / (n (k - d)) is exactly unbiased when the regressors are fixed (Gauss-Markov): at
    k = 12, d = 5 the degrees-of-freedom correction is a factor 12/7, so a wrong count (k - d
    +- 1, k, d) moves the mean by >= 12 %, against a 4-sigma band of ~2 % here."""
    ratio = _sigma2_ratios(system, 4000, 12, 0.1, np.random.default_rng(2), fixed_design=True)
    assert abs(ratio.mean() - 1.0) < Z_TOL * ratio.std(ddof=1) / np.sqrt(ratio.size)


def test_sigma2_small_sample_bias_with_dynamic_regressors(system):
    """On a real trajectory the regressors x_t depend on past noise, Gauss-Markov does not
    hold, and sigma2_hat has a known small-sample bias downwards of order 1/k (as for any
    least-squares AR fit).  Here, k = 12 from x_0 = 0: E[sigma2_hat] / sigma^2 = 0.985 +- 0.002
    (20000 draws).  The test allows that bias (down to -3 %) but no upward bias beyond the
    draws' standard error, and is far tighter than the 12/7 the dof correction is worth."""
    ratio = _sigma2_ratios(system, 4000, 12, 0.1, np.random.default_rng(2), fixed_design=False)
    se = ratio.std(ddof=1) / np.sqrt(ratio.size)
    assert 0.97 < ratio.mean() < 1.0 + Z_TOL * se


def test_online_equals_batch(system):
    A, B = system
    rng = np.random.default_rng(3)
    X, U = simulate(A, B, 300, 0.02, rng)
    batch = fit_least_squares(X, U)
    stats = SufficientStats(3, 2)
    for t in range(U.shape[1]):
        stats.add(X[:, t], U[:, t], X[:, t + 1])
    online = stats.fit()
    for name in ("A", "B", "gamma"):
        np.testing.assert_allclose(getattr(online, name), getattr(batch, name), rtol=1e-9, atol=1e-12)
    assert online.sigma2 == pytest.approx(batch.sigma2, rel=1e-9)
    # Blocks and merges give the same statistics.
    first = SufficientStats.from_data(X[:, :101], U[:, :100])
    second = SufficientStats.from_data(X[:, 100:], U[:, 100:])
    merged = first.merge(second).fit()
    np.testing.assert_allclose(merged.A, batch.A, rtol=1e-9, atol=1e-12)
    blocks = SufficientStats(3, 2)
    blocks.add_block(X[:, :101], U[:, :100])
    blocks.add_block(X[:, 100:], U[:, 100:])
    np.testing.assert_allclose(blocks.ZZ, stats.ZZ, rtol=1e-12)


def test_forgetting_tracks_a_changed_system(system):
    A, B = system
    rng = np.random.default_rng(4)
    A2 = A.copy()
    A2[0, 0] = 0.5
    X1, U1 = simulate(A, B, 400, 0.01, rng)
    X2, U2 = simulate(A2, B, 400, 0.01, rng, x0=X1[:, -1])
    forget = SufficientStats(3, 2, forgetting=0.98)
    forget.add_block(X1, U1)
    for t in range(U2.shape[1]):
        forget.add(X2[:, t], U2[:, t], X2[:, t + 1])
    keep = SufficientStats.from_data(X1, U1).merge(SufficientStats.from_data(X2, U2))
    assert abs(forget.fit().A[0, 0] - 0.5) < 0.02
    assert abs(keep.fit().A[0, 0] - 0.5) > 0.1
    # Block update with forgetting equals per-sample updates.
    per_sample = SufficientStats(3, 2, forgetting=0.98)
    for t in range(U1.shape[1]):
        per_sample.add(X1[:, t], U1[:, t], X1[:, t + 1])
    block = SufficientStats(3, 2, forgetting=0.98)
    block.add_block(X1, U1)
    np.testing.assert_allclose(block.ZZ, per_sample.ZZ, rtol=1e-10)
    assert block.count == pytest.approx(per_sample.count)


def test_scaling_keeps_the_model_exact(system):
    A, B = system
    rng = np.random.default_rng(5)
    X, U = simulate(A, B, 2000, 0.01, rng)
    # Put the states in wildly different units.
    units = np.array([1000.0, 1.0, 0.001])
    Dx = np.diag(units)
    Xd = Dx @ X
    fit, scaled, scaling = identify(Xd, U)
    np.testing.assert_allclose(np.linalg.inv(Dx) @ fit.A @ Dx, A, atol=5e-3)
    A_back, B_back = scaling.model_to_scaled(*scaling.model_to_data(scaled.A, scaled.B))
    np.testing.assert_allclose(A_back, scaled.A, rtol=1e-12)
    assert np.ptp(scaling.x(Xd), axis=1) == pytest.approx(np.ones(3))
    np.testing.assert_allclose(scaling.x_data(scaling.x(Xd)), Xd)
    # The same estimate in data units as an unscaled fit (scaling changes conditioning only).
    raw = fit_least_squares(Xd, U)
    np.testing.assert_allclose(fit.A, raw.A, rtol=1e-6, atol=1e-9)


def test_mean_centering_fits_deviations():
    rng = np.random.default_rng(6)
    A = np.array([[0.8]])
    B = np.array([[0.5]])
    X, U = simulate(A, B, 3000, 0.01, rng)
    fit, _, scaling = identify(X + 100.0, U + 3.0, center="mean")
    assert fit.A[0, 0] == pytest.approx(0.8, abs=0.02)
    assert scaling.x_offset[0] == pytest.approx(100.0, abs=0.1)


@pytest.mark.parametrize(
    "mutate, message",
    [
        (lambda X, U: (np.where(np.arange(X.size).reshape(X.shape) == 7, np.nan, X), U), "NaN"),
        (lambda X, U: (X, np.where(np.arange(U.size).reshape(U.shape) == 53, np.inf, U)), "NaN/inf in u1"),
        (lambda X, U: (X[:, :-1], U), "one more sample"),
        (lambda X, U: (X[:, :5], U[:, :4]), "too few samples"),
        (lambda X, U: (X, np.vstack([U[:1], np.full((1, U.shape[1]), 0.3)])), "constant: u1 (= 0.3)"),
        (lambda X, U: (X, np.vstack([U[:1], np.zeros((1, U.shape[1]))])), "identically zero: u1"),
        (lambda X, U: (X, np.vstack([U[:1], 2 * U[:1]])), "linearly dependent: u0, u1"),
    ],
)
def test_bad_data_is_named(system, mutate, message):
    A, B = system
    X, U = simulate(A, B, 50, 0.01, np.random.default_rng(7))
    X, U = mutate(X, U)
    with pytest.raises(DataError, match=re.escape(message)):
        fit_least_squares(X, U, control_names=["u0", "u1"])
    if X.shape[1] == U.shape[1] + 1 and np.isfinite(X).all() and np.isfinite(U).all():
        with pytest.raises(DataError):
            SufficientStats.from_data(X, U, control_names=["u0", "u1"]).fit()


def test_online_rejects_bad_samples_without_corrupting_state(system):
    stats = SufficientStats(3, 2)
    stats.add(np.ones(3), np.ones(2), np.ones(3))
    before = stats.ZZ.copy()
    with pytest.raises(DataError, match="NaN"):
        stats.add(np.array([1.0, np.nan, 0.0]), np.ones(2), np.ones(3))
    with pytest.raises(DataError, match="sizes"):
        stats.add(np.ones(4), np.ones(2), np.ones(3))
    np.testing.assert_array_equal(stats.ZZ, before)
    assert stats.count == 1


def test_scaling_identity_roundtrip():
    s = Scaling.identity(2, 1)
    np.testing.assert_array_equal(s.x(np.ones((2, 3))), np.ones((2, 3)))


def test_nan_anywhere_in_explicit_next_states_is_named(system):
    A, B = system
    X, U = simulate(A, B, 50, 0.01, np.random.default_rng(8))
    Xn = X[:, 1:].copy()
    Xn[1, 20] = np.nan
    with pytest.raises(DataError, match="NaN"):
        fit_least_squares(X[:, :-1], U, Xn)
