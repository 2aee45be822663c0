"""DMDc against least squares and on a high-dimensional system with low-rank dynamics."""

import numpy as np
import pytest
from support.dmdc import svd_reference

from input_design_ros.identification.checks import DataError
from input_design_ros.identification.dmdc import dmdc
from input_design_ros.identification.least_squares import fit_least_squares


def test_full_rank_dmdc_equals_least_squares():
    n, m = 6, 2
    X, U = _noisy_system(np.random.default_rng(0), n=n, m=m, k=200, sigma=0.01, radius=0.9)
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
    with pytest.raises(DataError, match="r must be at least 1, got 0"):
        dmdc(rng.normal(size=(5, 40)), rng.normal(size=(1, 39)), r=0)
    with pytest.raises(DataError, match="too few"):
        dmdc(rng.normal(size=(50, 6)), rng.normal(size=(1, 5)))


def _noisy_system(rng, n=8, m=2, k=300, sigma=0.05, radius=0.95):
    A = rng.normal(size=(n, n))
    A *= radius / np.max(np.abs(np.linalg.eigvals(A)))
    B = rng.normal(size=(n, m))
    X = np.zeros((n, k + 1))
    U = rng.normal(size=(m, k))
    for t in range(k):
        X[:, t + 1] = A @ X[:, t] + B @ U[:, t] + sigma * rng.normal(size=n)
    return X, U


@pytest.mark.parametrize("p, r", [(10, 8), (9, 8), (8, 6), (7, 4), (5, 3), (3, 1)])
def test_truncation_matches_truncated_svd_reference(p, r):
    """The Gram-matrix path must give the textbook two-SVD model at every (p, r), and the
    truncation must be real: the reduced operators have rank r and the fit error grows as p
    and r shrink (n = 8, m = 2, so (10, 8) is the untruncated least-squares model)."""
    rng = np.random.default_rng(10)
    X, U = _noisy_system(rng)
    n, m = X.shape[0], U.shape[0]
    model = dmdc(X, U, p=p, r=r)
    A_ref, B_ref, St, Sh = svd_reference(X, U, p, r)
    assert (model.p, model.r) == (p, r)
    assert model.A.shape == (r, r) and model.B.shape == (r, m) and model.basis.shape == (n, r)
    np.testing.assert_allclose(model.sv_z, St, rtol=1e-8)
    np.testing.assert_allclose(model.sv_x, Sh, rtol=1e-8)
    P = model.basis
    np.testing.assert_allclose(P.T @ P, np.eye(r), atol=1e-9)
    scale = np.max(np.abs(A_ref))
    np.testing.assert_allclose(P @ model.A @ P.T, A_ref, atol=1e-7 * scale)
    np.testing.assert_allclose(P @ model.B, B_ref, atol=1e-7 * np.max(np.abs(B_ref)))
    # Theta = [A B] in full space lives in the r POD modes of X': rank r, not n.
    theta = np.hstack([P @ model.A @ P.T, P @ model.B])
    assert np.linalg.matrix_rank(theta, tol=1e-9 * scale) == r
    # One-step prediction error over the data equals the reference model's.
    Xp, Xn = X[:, :-1], X[:, 1:]
    err = np.linalg.norm(Xn - P @ (model.A @ (P.T @ Xp) + model.B @ U))
    err_ref = np.linalg.norm(Xn - A_ref @ Xp - B_ref @ U)
    assert err == pytest.approx(err_ref, rel=1e-8)
    full = dmdc(X, U)
    err_full = np.linalg.norm(Xn - full.basis @ (full.A @ (full.basis.T @ Xp) + full.B @ U))
    if (p, r) == (n + m, n):
        assert err == pytest.approx(err_full, rel=1e-9)
    else:
        assert err > err_full * (1 + 1e-3)
    # Reduced noise statistics from the reduced regressors Z~ = [U_h^T X; U] and the reduced
    # residual, per reduced state over k - r - m degrees of freedom.
    Zr = np.vstack([P.T @ Xp, U])
    res = P.T @ Xn - model.A @ (P.T @ Xp) - model.B @ U
    sigma2 = np.sum(res**2) / (r * (Xp.shape[1] - r - m))
    assert model.sigma2 == pytest.approx(sigma2, rel=1e-8)
    np.testing.assert_allclose(model.gamma, sigma2 * np.linalg.inv(Zr @ Zr.T), rtol=1e-6)
    all_sv = np.linalg.svd(np.vstack([Xp, U]), compute_uv=False)
    assert model.energy_z == pytest.approx(np.sum(St**2) / np.sum(all_sv**2))


def _full_space(model):
    P = model.basis
    return P @ model.A @ P.T, P @ model.B


def test_explicit_next_states_and_scale_invariance():
    rng = np.random.default_rng(11)
    X, U = _noisy_system(rng)
    ref = dmdc(X, U, p=7, r=5)
    pairs = dmdc(X[:, :-1], U, p=7, r=5, Xnext=X[:, 1:])
    for a, b in zip(_full_space(ref), _full_space(pairs)):
        np.testing.assert_allclose(a, b, atol=1e-9)
    assert pairs.samples == ref.samples == 300
    # Tiny data (all singular values below 1) are data, not zeros: the same linear model.
    small = dmdc(1e-4 * X, 1e-4 * U, p=7, r=5)
    for a, b in zip(_full_space(ref), _full_space(small)):
        np.testing.assert_allclose(a, b, atol=1e-7)
    assert small.sigma2 == pytest.approx(1e-8 * ref.sigma2, rel=1e-6)


def test_energy_picks_the_smallest_ranks_capturing_the_fraction():
    rng = np.random.default_rng(12)
    X, U = _noisy_system(rng)
    n, m = X.shape[0], U.shape[0]
    sz = np.linalg.svd(np.vstack([X[:, :-1], U]), compute_uv=False)
    sx = np.linalg.svd(X[:, 1:], compute_uv=False)
    for energy in (0.5, 0.9, 0.99, 1.0):
        model = dmdc(X, U, energy=energy)
        r = int(np.argmax(np.cumsum(sx**2) / np.sum(sx**2) >= energy - 1e-12)) + 1
        p = int(np.argmax(np.cumsum(sz**2) / np.sum(sz**2) >= energy - 1e-12)) + 1
        p = max(p, min(r + m, n + m))  # Z keeps at least the r + m reduced regressors
        assert (model.r, model.p) == (r, p), energy
        assert model.energy_x == pytest.approx(np.sum(sx[:r] ** 2) / np.sum(sx**2), rel=1e-9)
        assert model.energy_x >= energy - 1e-12
        A_ref, B_ref, _, _ = svd_reference(X, U, p, r)
        np.testing.assert_allclose(_full_space(model)[0], A_ref, atol=1e-7)
    for bad in (0.0, 1.5):
        with pytest.raises(DataError, match=rf"energy threshold must be in \(0, 1\], got {bad}"):
            dmdc(X, U, energy=bad)


def test_energy_on_rank_deficient_data_stays_finite():
    """A state that never moves gives a zero singular value, which the Gram matrix returns as
    a tiny negative eigenvalue: it must count as zero energy, not as NaN."""
    rng = np.random.default_rng(13)
    X, U = _noisy_system(rng, n=4, m=1)
    X[3] = 0.0
    model = dmdc(X, U, energy=0.999)
    assert np.isfinite(model.A).all() and np.isfinite(model.sv_z).all() and np.isfinite(model.sv_x).all()
    assert model.r <= 3 and 0.999 <= model.energy_x <= 1.0


def test_reduced_stats_are_the_projected_data():
    rng = np.random.default_rng(14)
    X, U = _noisy_system(rng)
    model = dmdc(X, U, r=5, p=10)
    stats = model.reduced_stats(X, U)
    P = model.basis
    Z = np.vstack([P.T @ X[:, :-1], U])
    Xn = P.T @ X[:, 1:]
    np.testing.assert_allclose(stats.ZZ, Z @ Z.T, rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(stats.XnZ, Xn @ Z.T, rtol=1e-10, atol=1e-10)
    assert (stats.n, stats.m, stats.count) == (5, 2, 300)
    # Untruncated (r = n, p = n + m), the reduced coordinates are a rotation and the reduced
    # least-squares fit is the DMDc model itself.
    model = dmdc(X, U)
    fit = model.reduced_stats(X, U).fit()
    np.testing.assert_allclose(fit.A, model.A, atol=1e-8)
    np.testing.assert_allclose(fit.B, model.B, atol=1e-8)
    assert fit.sigma2 == pytest.approx(model.sigma2, rel=1e-8)
    np.testing.assert_allclose(fit.gamma, model.gamma, rtol=1e-6)


def test_dmdc_argument_errors_name_the_problem():
    rng = np.random.default_rng(15)
    X, U = _noisy_system(rng, n=4, m=1, k=30)
    for kw, message in (
        (dict(p=0), "p must be at least 1, got 0"),
        (dict(p=2, r=3), "r = 3 exceeds p = 2: the output space cannot be richer than Z"),
    ):
        with pytest.raises(DataError) as err:
            dmdc(X, U, **kw)
        assert str(err.value) == message
    # k = r + m leaves no degrees of freedom; one more sample does.
    with pytest.raises(DataError) as err:
        dmdc(X[:, :5], U[:, :4], r=3, p=4)
    assert str(err.value) == "too few samples: 4 for r + m = 4 reduced regressors"
    dmdc(X[:, :6], U[:, :5], r=3, p=4)
    for where, message in (("X", "X contains NaN/inf"), ("Xn", "X' contains NaN/inf"),
                           ("U", "U contains NaN/inf")):
        Xp, Xn, Ub = X[:, :-1].copy(), X[:, 1:].copy(), U.copy()
        {"X": Xp, "Xn": Xn, "U": Ub}[where][0, 3] = np.nan
        with pytest.raises(DataError) as err:
            dmdc(Xp, Ub, Xnext=Xn)
        assert str(err.value).startswith(message)
    with pytest.raises(DataError) as err:
        dmdc(np.zeros((4, 31)), np.zeros((1, 30)))
    assert str(err.value) == "all snapshots are zero"


def test_a_still_state_is_not_a_mode_beside_a_dominant_one():
    """'Numerically nonzero' is relative to the largest singular value: a state that never
    moves gives Gram eigenvalues at rounding level (~1e-8 of the largest singular value after
    the square root), which stay out even when every other mode is 1e4 times smaller than the
    first. Untruncated, the model is then least squares on the moving states."""
    rng = np.random.default_rng(16)
    X, U = _noisy_system(rng, n=4, m=1)
    X[0] *= 1e4  # a change of units of state 0: the same linear system
    still = np.vstack([X, np.zeros((1, X.shape[1]))])
    model = dmdc(still, U)
    assert (model.r, model.p) == (4, 5)
    ls = fit_least_squares(X, U)
    A, B = _full_space(model)
    np.testing.assert_allclose(A[:4, :4], ls.A, atol=1e-6 * np.abs(ls.A).max())
    np.testing.assert_allclose(B[:4], ls.B, atol=1e-6 * np.abs(ls.B).max())
    assert np.abs(A[4]).max() < 1e-9 * np.abs(ls.A).max() and np.abs(B[4]).max() < 1e-9 * np.abs(ls.B).max()


def test_single_precision_snapshots_give_the_double_precision_model():
    """float32 data are converted before the Gram product: the model is the exact one of the
    same values in double precision (a float32 Gram matrix would be good to ~1e-4 only)."""
    rng = np.random.default_rng(17)
    X, U = _noisy_system(rng)
    X32, U32 = X.astype(np.float32), U.astype(np.float32)
    model = dmdc(X32, U32, p=7, r=5)
    A_ref, B_ref, St, Sh = svd_reference(X32.astype(float), U32.astype(float), 7, 5)
    np.testing.assert_allclose(model.sv_z, St, rtol=1e-9)
    np.testing.assert_allclose(model.sv_x, Sh, rtol=1e-9)
    A, B = _full_space(model)
    np.testing.assert_allclose(A, A_ref, atol=1e-8 * np.abs(A_ref).max())
    np.testing.assert_allclose(B, B_ref, atol=1e-8 * np.abs(B_ref).max())


def test_degenerate_data_get_a_clear_error():
    rng = np.random.default_rng(18)
    X, U = _noisy_system(rng, n=4, m=1, k=30)
    # one sample cannot fit r + m = 2 regressors (a 1 x 1 Gram matrix has one eigenvalue)
    with pytest.raises(DataError) as err:
        dmdc(X[:, :2], U[:, :1])
    assert str(err.value) == "too few samples: 1 for r + m = 2 reduced regressors"
    # an input that never moves: its row of Z~ Z~^T is zero
    with pytest.raises(DataError) as err:
        dmdc(X, np.zeros_like(U), r=3, p=4)
    assert str(err.value).startswith("reduced data are rank-deficient (")
    assert str(err.value).endswith("); excite every input")
    # nothing to regress on: states (but the last) and inputs all zero
    S = np.zeros_like(X)
    S[:, -1] = 1.0
    with pytest.raises(DataError) as err:
        dmdc(S, np.zeros_like(U))
    assert str(err.value) == "all snapshots are zero"
    # nothing to predict: every next state zero
    S = np.zeros_like(X)
    S[:, 0] = 1.0
    with pytest.raises(DataError) as err:
        dmdc(S, U)
    assert str(err.value) == "all snapshots are zero"


def test_energy_ranks_when_z_needs_more_modes_than_the_regressors():
    """Separate X' lets Z = [X; U] be flat (every mode needed) while X' has one dominant mode:
    the energy rank of Z, not r + m, decides p. And with many inputs and few states the floor
    r + m reaches past n."""
    rng = np.random.default_rng(19)
    n, m, k = 10, 1, 300
    X = rng.normal(size=(n, k))
    U = rng.normal(size=(m, k))
    Xn = np.outer(rng.normal(size=n), rng.normal(size=n) @ X) + 0.01 * rng.normal(size=(n, k))
    sz = np.linalg.svd(np.vstack([X, U]), compute_uv=False)
    sx = np.linalg.svd(Xn, compute_uv=False)
    model = dmdc(X, U, energy=0.9, Xnext=Xn)
    r = int(np.argmax(np.cumsum(sx**2) / np.sum(sx**2) >= 0.9 - 1e-12)) + 1
    p = int(np.argmax(np.cumsum(sz**2) / np.sum(sz**2) >= 0.9 - 1e-12)) + 1
    assert r + m < p  # the case this test is for
    assert (model.r, model.p) == (r, p)
    assert model.energy_z == pytest.approx(np.sum(sz[:p] ** 2) / np.sum(sz**2), rel=1e-9)
    # n = 3 states, m = 3 inputs
    X, U = _noisy_system(rng, n=3, m=3)
    sz = np.linalg.svd(np.vstack([X[:, :-1], U]), compute_uv=False)
    sx = np.linalg.svd(X[:, 1:], compute_uv=False)
    model = dmdc(X, U, energy=0.5)
    r = int(np.argmax(np.cumsum(sx**2) / np.sum(sx**2) >= 0.5 - 1e-12)) + 1
    p = int(np.argmax(np.cumsum(sz**2) / np.sum(sz**2) >= 0.5 - 1e-12)) + 1
    assert p < r + 3 and (model.r, model.p) == (r, r + 3)


OVERFLOW = ("the snapshots overflow double precision (their products are not finite); rescale them")


@pytest.mark.parametrize("solver", ["gram", "randomized"])
@pytest.mark.parametrize("layout", ["consecutive", "separate", "only_next"])
def test_finite_snapshots_whose_products_overflow_get_a_data_error(solver, layout):
    # 1e160 is finite, but its squares are not: the Gram matrices overflow.  The user gets the
    # reason, not a ZeroDivisionError from the eigen-solver or a model of infs.  "only_next":
    # X and U are ordinary and only X' is huge, so only X'^T X' overflows (X^T X' stays finite).
    rng = np.random.default_rng(0)
    X = 1e160 * rng.standard_normal((50, 41))
    U = rng.standard_normal((2, 40))
    if layout == "consecutive":
        args, kw = (X, U), {}
    elif layout == "separate":
        args, kw = (X[:, :-1], U), {"Xnext": X[:, 1:]}
    else:
        args, kw = (X[:, :-1] / 1e160, U), {"Xnext": X[:, 1:]}
    with np.errstate(all="raise"):  # and no numpy floating-point warning on the way
        with pytest.raises(DataError) as err:
            dmdc(*args, r=3, p=5, solver=solver, **kw)
    assert str(err.value) == OVERFLOW
