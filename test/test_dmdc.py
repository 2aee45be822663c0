"""DMDc against least squares and on a high-dimensional system with low-rank dynamics."""

import numpy as np
import pytest

from input_design_ros.dmdc import dmdc
from input_design_ros.identification import DataError, fit_least_squares


def test_full_rank_dmdc_equals_least_squares():
    rng = np.random.default_rng(0)
    n, m, k = 6, 2, 200
    A = rng.normal(size=(n, n))
    A *= 0.9 / np.max(np.abs(np.linalg.eigvals(A)))
    B = rng.normal(size=(n, m))
    X = np.zeros((n, k + 1))
    U = rng.normal(size=(m, k))
    for t in range(k):
        X[:, t + 1] = A @ X[:, t] + B @ U[:, t] + 0.01 * rng.normal(size=n)
    ls = fit_least_squares(X, U)
    model = dmdc(X, U)
    assert (model.p, model.r) == (n + m, n)
    P = model.basis
    np.testing.assert_allclose(P @ model.A @ P.T, ls.A, atol=1e-8)
    np.testing.assert_allclose(P @ model.B, ls.B, atol=1e-8)
    # Reduced coordinates are a rotation: the covariance traces agree too.
    assert model.trace_gamma == pytest.approx(ls.trace_gamma, rel=1e-6)
    assert model.sigma2 == pytest.approx(ls.sigma2, rel=1e-6)


def test_high_dimensional_low_rank_dynamics_recover_eigenvalues():
    """n = 3000 'pixels' driven by r = 4 latent modes (two damped oscillators) and one input."""
    rng = np.random.default_rng(1)
    n, r, m, k = 3000, 4, 1, 400
    eig = np.array([0.95 * np.exp(0.3j), 0.9 * np.exp(1.1j)])
    blocks = [np.array([[e.real, -e.imag], [e.imag, e.real]]) for e in eig]
    Ar = np.zeros((r, r))
    Ar[:2, :2], Ar[2:, 2:] = blocks
    Br = rng.normal(size=(r, m))
    modes, _ = np.linalg.qr(rng.normal(size=(n, r)))
    z = np.zeros((r, k + 1))
    U = rng.normal(size=(m, k))
    for t in range(k):
        z[:, t + 1] = Ar @ z[:, t] + Br @ U[:, t]
    X = modes @ z + 1e-4 * rng.normal(size=(n, k + 1))
    model = dmdc(X, U, r=r, p=r + m)
    got = np.sort_complex(np.linalg.eigvals(model.A))
    want = np.sort_complex(np.concatenate([eig, eig.conj()]))
    np.testing.assert_allclose(got, want, atol=2e-3)
    # Energy truncation finds the same rank.
    auto = dmdc(X, U, energy=0.999)
    assert auto.r == r
    # Predictions in full space follow the data.
    pred = model.predict(X[:, 0], U[:, :20].T)
    rel = np.linalg.norm(pred - X[:, :21]) / np.linalg.norm(X[:, :21])
    assert rel < 0.02


def test_dmdc_bad_data():
    X = np.zeros((5, 11))
    with pytest.raises(DataError, match="zero"):
        dmdc(X, np.ones((1, 10)))
    with pytest.raises(DataError, match="NaN"):
        dmdc(np.full((5, 11), np.nan), np.ones((1, 10)))
    rng = np.random.default_rng(2)
    with pytest.raises(DataError, match="too few"):
        dmdc(rng.normal(size=(50, 6)), rng.normal(size=(1, 5)))
