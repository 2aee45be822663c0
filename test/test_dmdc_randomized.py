"""The randomized range-finder path of DMDc against the exact (Gram) path and known systems."""

import numpy as np
import pytest

from input_design_ros.dmdc import dmdc
from input_design_ros.identification import DataError


def latent_system(n=4000, k=600, pairs=4, noise=0.02, seed=0):
    """Snapshots of ``pairs`` lightly damped oscillators driven by one input, lifted to n
    pixels by an orthonormal basis, plus white noise; and the true eigenvalues."""
    rng = np.random.default_rng(seed)
    r = 2 * pairs
    eig = 0.97 * np.exp(1j * np.linspace(0.1, 0.9, pairs))
    A = np.zeros((r, r))
    for j, e in enumerate(eig):
        A[2 * j:2 * j + 2, 2 * j:2 * j + 2] = [[e.real, -e.imag], [e.imag, e.real]]
    B = rng.normal(size=(r, 1))
    U = rng.normal(size=(1, k))
    L = np.zeros((r, k + 1))
    for t in range(k):
        L[:, t + 1] = A @ L[:, t] + B[:, 0] * U[0, t]
    Q, _ = np.linalg.qr(rng.normal(size=(n, r)))
    X = Q @ L + noise * rng.normal(size=(n, k + 1))
    return X, U, np.concatenate([eig, eig.conj()]), Q


def _eig_distance(A, true):
    est = np.linalg.eigvals(A)
    return np.max(np.min(np.abs(true[:, None] - est[None, :]), axis=1))


def test_randomized_recovers_the_true_eigenvalues_and_modes():
    X, U, true, Q = latent_system()
    exact = dmdc(X, U, r=8, p=9)
    fast = dmdc(X, U, r=8, p=9, solver="randomized")
    assert (fast.r, fast.p) == (8, 9)
    # both find the true dynamics to the noise level; the sketch's own error is far below it
    err = _eig_distance(exact.A, true)
    assert err < 5e-3 and _eig_distance(fast.A, true) < 5e-3
    assert _eig_distance(fast.A, np.linalg.eigvals(exact.A)) < 0.1 * err
    # the basis spans the true modes as well as the exact one does (noise tilts both alike)
    true_cos = np.linalg.svd(Q.T @ exact.basis, compute_uv=False).min()
    assert true_cos > 0.98 and np.linalg.svd(Q.T @ fast.basis, compute_uv=False).min() > true_cos - 1e-3
    assert np.linalg.svd(exact.basis.T @ fast.basis, compute_uv=False).min() > 0.9999
    np.testing.assert_allclose(fast.basis.T @ fast.basis, np.eye(8), atol=1e-10)
    # sigma2 is itself an estimate, relative standard error sqrt(2 / (r dof)) ~ 2 % here: the
    # sketch may move it by a fraction of that
    rel = 0.25 * np.sqrt(2.0 / (8 * (600 - 9)))
    assert fast.sigma2 == pytest.approx(exact.sigma2, rel=rel)
    assert fast.trace_gamma == pytest.approx(exact.trace_gamma, rel=rel)


def test_energy_threshold_picks_the_same_ranks_growing_the_sketch():
    """sketch=2 columns cannot hold the 0.9-energy ranks: the sketch doubles until it does."""
    X, U, _, _ = latent_system(seed=1)
    exact = dmdc(X, U, energy=0.9)
    fast = dmdc(X, U, energy=0.9, solver="randomized", sketch=2, oversample=6)
    assert (fast.r, fast.p) == (exact.r, exact.p)
    np.testing.assert_allclose(fast.sv_x, exact.sv_x, rtol=1e-5)
    assert fast.energy_x == pytest.approx(exact.energy_x, rel=1e-5)
    assert _eig_distance(fast.A, np.linalg.eigvals(exact.A)) < 1e-3


def test_separate_next_states_give_the_same_model():
    X, U, _, _ = latent_system(n=1500, k=400, seed=2)
    a = dmdc(X, U, r=8, p=9, solver="randomized")
    b = dmdc(X[:, :-1], U, r=8, p=9, solver="randomized", Xnext=X[:, 1:])
    assert _eig_distance(a.A, np.linalg.eigvals(b.A)) < 1e-4  # different sketches, same subspace


def test_large_ranks_fall_back_to_the_exact_path():
    X, U, _, _ = latent_system(n=500, k=60, noise=1e-3, seed=3)
    exact = dmdc(X, U, energy=0.9)
    fast = dmdc(X, U, energy=0.9, solver="randomized")  # a 32-column sketch of 60 samples
    np.testing.assert_array_equal(fast.A, exact.A)  # the same code ran
    # no rank or energy asked: every mode is kept, which only the exact path can do
    X, U, _, _ = latent_system(n=10, k=200, seed=3)
    np.testing.assert_array_equal(dmdc(X, U, solver="randomized").A, dmdc(X, U).A)


def test_bad_input_is_a_clear_error():
    X, U, _, _ = latent_system(n=300, k=100, seed=4)
    X[3, 7] = np.nan
    with pytest.raises(DataError):
        dmdc(X, U, r=4, p=5, solver="randomized")
    with pytest.raises(ValueError, match="solver"):
        dmdc(X, U, solver="lanczos")
    with pytest.raises(DataError, match="zero"):
        dmdc(np.zeros((300, 101)), np.zeros((1, 100)), r=2, p=3, solver="randomized")


@pytest.mark.parametrize("consecutive", [True, False])
def test_the_fused_sketch_is_an_orthonormal_range_and_its_exact_projection(consecutive):
    """The two products of each fused pass are formed chunk by chunk (n = 1000 is not a whole
    number of chunks): Q must be orthonormal, Bt must be M^T Q exactly, and Q must hold the
    leading column space of M (here exactly rank 6, inside the sketch)."""
    from input_design_ros import dmdc as dmdc_module

    rng = np.random.default_rng(5)
    M = rng.normal(size=(1000, 6)) @ rng.normal(size=(6, 81)) * np.geomspace(1, 1e-3, 81)
    blocks = [M] if consecutive else [M[:, :40], M[:, 40:]]
    Q, Bt, total = dmdc_module._sketch(blocks, 10, 1, np.random.default_rng(0))
    np.testing.assert_allclose(Q.T @ Q, np.eye(10), atol=1e-12)
    np.testing.assert_allclose(Bt, M.T @ Q, atol=1e-10 * np.abs(M).max())
    assert total == pytest.approx(np.sum(M**2), rel=1e-12)
    np.testing.assert_allclose(Q @ (Q.T @ M), M, atol=1e-9 * np.abs(M).max())


def test_exactly_low_rank_data_below_the_sketch_width_match_the_exact_path():
    """Rank 4 data under a 32-column sketch: the sketch itself is rank-deficient (its Cholesky
    QR fails and Householder QR takes over); the model must still be the exact one."""
    X, U, true, _ = latent_system(n=3000, k=300, pairs=2, noise=0.0, seed=6)
    exact = dmdc(X, U, r=4, p=5)
    fast = dmdc(X, U, r=4, p=5, solver="randomized")
    assert _eig_distance(fast.A, true) < 1e-8 and _eig_distance(exact.A, true) < 1e-8
    np.testing.assert_allclose(fast.basis.T @ fast.basis, np.eye(4), atol=1e-10)


def test_bad_values_are_named_or_called_an_overflow():
    X, U, _, _ = latent_system(n=300, k=100, seed=4)
    X[17, 42] = np.inf
    with pytest.raises(DataError, match="row 17 .*sample 42"):
        dmdc(X, U, r=4, p=5, solver="randomized")
    X[17, 42] = 0.0
    with pytest.raises(DataError, match="overflow"):
        dmdc(X * 1e160, U, r=4, p=5, solver="randomized")
    U[0, 3] = np.nan
    with pytest.raises(DataError, match="U contains NaN"):
        dmdc(X, U, r=4, p=5, solver="randomized")


@pytest.mark.parametrize("scale", [1e-30, 1e30])
def test_snapshots_beyond_single_precision_give_the_same_model(scale):
    """The first sketch pass runs in float32; data whose products leave its range must take
    the double-precision pass instead, not a garbage subspace (or a silent NaN)."""
    X, U, _, _ = latent_system(n=2000, k=300, seed=7)
    ref = dmdc(X, U, r=8, p=9, solver="randomized")
    big = dmdc(X * scale, U * scale, r=8, p=9, solver="randomized")  # the same system, rescaled
    assert np.all(np.isfinite(big.A))
    assert _eig_distance(big.A, np.linalg.eigvals(ref.A)) < 1e-6
