"""identification/least_squares.py: the least-squares fit, its covariance as a statistic, and
``identify`` (the fit in scaled coordinates, reported in data units)."""

import numpy as np
import pytest
from support.identification import CONTROLS, STATES, simulate, three_state_system, two_state_data
from threadpoolctl import threadpool_limits

from input_design_ros.identification.checks import DataError
from input_design_ros.identification.least_squares import fit_least_squares, identify
from input_design_ros.identification.scaling import Scaling
from input_design_ros.identification.statistics import SufficientStats


@pytest.fixture(autouse=True)
def one_blas_thread():
    """Thousands of tiny fits: BLAS threads only contend (on a loaded 2-core machine they made
    the Monte-Carlo tests ~50x slower)."""
    with threadpool_limits(limits=1):
        yield


@pytest.fixture
def system():
    return three_state_system()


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


@pytest.mark.slow  # a Monte-Carlo over thousands of fits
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


@pytest.mark.slow  # a Monte-Carlo over thousands of fits
def test_sigma2_estimator_is_unbiased_at_small_k(system):
    """SSR / (n (k - d)) is exactly unbiased when the regressors are fixed (Gauss-Markov): at
    k = 12, d = 5 the degrees-of-freedom correction is a factor 12/7, so a wrong count (k - d
    +- 1, k, d) moves the mean by >= 12 %, against a 4-sigma band of ~2 % here."""
    ratio = _sigma2_ratios(system, 4000, 12, 0.1, np.random.default_rng(2), fixed_design=True)
    assert abs(ratio.mean() - 1.0) < Z_TOL * ratio.std(ddof=1) / np.sqrt(ratio.size)


@pytest.mark.slow  # a Monte-Carlo over thousands of fits
def test_sigma2_small_sample_bias_with_dynamic_regressors(system):
    """On a real trajectory the regressors x_t depend on past noise, Gauss-Markov does not
    hold, and sigma2_hat has a known small-sample bias downwards of order 1/k (as for any
    least-squares AR fit).  Here, k = 12 from x_0 = 0: E[sigma2_hat] / sigma^2 = 0.985 +- 0.002
    (20000 draws).  The test allows that bias (down to -3 %) but no upward bias beyond the
    draws' standard error, and is far tighter than the 12/7 the dof correction is worth."""
    ratio = _sigma2_ratios(system, 4000, 12, 0.1, np.random.default_rng(2), fixed_design=False)
    se = ratio.std(ddof=1) / np.sqrt(ratio.size)
    assert 0.97 < ratio.mean() < 1.0 + Z_TOL * se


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


# -- Found by the first full mutation run of identification.py (now identification/checks.py,
# least_squares.py, statistics.py and scaling.py): promises no test guarded. Expected values
# are written out, not recomputed with the module's own helpers.
def test_identify_returns_data_units_with_the_scaled_statistics_and_names():
    X, U, A, B = two_state_data()
    fit, scaled, scaling = identify(X, U, state_names=STATES, control_names=CONTROLS)
    raw = fit_least_squares(X, U)
    np.testing.assert_allclose(fit.A, raw.A, rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(fit.B, raw.B, rtol=1e-6, atol=1e-9)
    assert fit.B[0, 0] == pytest.approx(100.0 * 0.5 / 3.0, rel=0.02)
    assert fit.sigma2 == scaled.sigma2 and fit.samples == scaled.samples == 200
    np.testing.assert_array_equal(fit.gamma, scaled.gamma)
    assert fit.state_names == scaled.state_names == STATES
    assert fit.control_names == scaled.control_names == CONTROLS
    np.testing.assert_allclose(scaling.x_scale, np.ptp(X, axis=1))
    # A scaling passed in is the one used (objectives of different data sets stay comparable).
    given = Scaling(np.zeros(2), np.array([50.0, 0.02]), np.zeros(2), np.array([1.0, 1.0]))
    fit2, scaled2, used = identify(X, U, scaling=given)
    assert used is given
    np.testing.assert_allclose(scaled2.A, given.model_to_scaled(fit2.A, fit2.B)[0])
    np.testing.assert_allclose(fit2.A, raw.A, rtol=1e-6, atol=1e-9)
    assert fit2.state_names == ("x0", "x1") and fit2.control_names == ("u0", "u1")


def test_summary_and_predict():
    X, U, _, _ = two_state_data()
    fit = fit_least_squares(X, U, state_names=STATES, control_names=CONTROLS)
    s = fit.summary()
    assert s == {
        "A": fit.A.tolist(), "B": fit.B.tolist(), "sigma2": fit.sigma2,
        "trace_gamma": float(np.trace(fit.gamma)), "trace_cov": 2 * float(np.trace(fit.gamma)),
        "rmse": float(np.sqrt(2 * np.trace(fit.gamma) / (2 * 4))), "samples": 200,
        "state_names": list(STATES), "control_names": list(CONTROLS),
    }
    x, u = np.array([1.0, -2.0]), np.array([0.5, 3.0])
    np.testing.assert_allclose(fit.predict(x, u), fit.A @ x + fit.B @ u)
    np.testing.assert_allclose(fit.predict(np.column_stack([x, x]), np.column_stack([u, u]))[:, 1],
                               fit.A @ x + fit.B @ u)


# -- Found by the second full mutation run of identification.py (names in messages, the rank
# rule's tolerance and scale, constant and dependent signals, forgetting across blocks). Each
# expected value is worked by hand or computed independently (an explicit loop, numpy's SVD),
# never by the module.
def test_a_failed_factorisation_is_a_data_error(monkeypatch):
    # Z Z^T that passes the rank check can still fail Cholesky by rounding (an eigenvalue a few
    # ulps above the threshold); such a failure reaches the caller as a DataError, not LinAlgError.
    import scipy.linalg as sla

    def fail(*args, **kwargs):
        raise np.linalg.LinAlgError("2-th leading minor not positive definite")

    X, U, _, _ = two_state_data(k=30)
    stats = SufficientStats.from_data(X, U)
    monkeypatch.setattr(sla, "cho_factor", fail)
    with pytest.raises(DataError) as err:
        stats.fit()
    assert str(err.value) == ("Z Z^T is not positive definite (2-th leading minor not positive definite); "
                              "excite every signal")
