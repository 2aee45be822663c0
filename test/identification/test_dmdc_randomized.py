"""The randomized range-finder path of DMDc against the exact (Gram) path and known systems."""

import importlib
import tracemalloc
import warnings

import numpy as np
import pytest
from support.dmdc import svd_reference

from input_design_ros.identification.checks import DataError
from input_design_ros.identification.dmdc import dmdc

dmdc_module = importlib.import_module("input_design_ros.identification.dmdc")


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
    # B in full space: the true input direction Q B as well as the exact path finds it (noise
    # moves both ~2 %), the sketch's own share a fraction of that
    PB_true = Q @ np.random.default_rng(0).normal(size=(8, 1))  # latent_system's first draw
    PB_fast, PB_exact = fast.basis @ fast.B, exact.basis @ exact.B
    err = np.linalg.norm(PB_exact - PB_true)
    assert err < 0.03 * np.linalg.norm(PB_true) and np.linalg.norm(PB_fast - PB_true) < 1.1 * err
    assert np.linalg.norm(PB_fast - PB_exact) < 0.25 * err
    # the energies: numpy's singular values over exact totals (the sketch's kept singular values
    # are ~1e-5 low, the totals are sums of squares, not sketched)
    ez, ex = _energies(X[:, :-1], U, X[:, 1:], 9, 8)
    assert fast.energy_z == pytest.approx(ez, rel=2e-4)
    assert fast.energy_x == pytest.approx(ex, rel=2e-4)
    assert fast.samples == exact.samples == 600


def _energies(X, U, Xn, p, r):
    """Fractions of ||Z||_F^2 and ||X'||_F^2 in the leading p and r singular values (numpy)."""
    sz = np.linalg.svd(np.vstack([X, U]), compute_uv=False)
    sx = np.linalg.svd(Xn, compute_uv=False)
    return np.sum(sz[:p] ** 2) / np.sum(sz**2), np.sum(sx[:r] ** 2) / np.sum(sx**2)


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
    # X and X' are summed separately here (consecutive: from the one sum of S)
    ez, ex = _energies(X[:, :-1], U, X[:, 1:], 9, 8)
    for model in (a, b):
        assert model.energy_z == pytest.approx(ez, rel=2e-4)
        assert model.energy_x == pytest.approx(ex, rel=2e-4)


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
    with pytest.raises(ValueError) as err:
        dmdc(X, U, solver="lanczos")
    assert str(err.value) == "solver must be one of gram, randomized, got 'lanczos'"
    with pytest.raises(DataError, match="zero"):
        dmdc(np.zeros((300, 101)), np.zeros((1, 100)), r=2, p=3, solver="randomized")


@pytest.mark.parametrize("consecutive", [True, False])
def test_the_fused_sketch_is_an_orthonormal_range_and_its_exact_projection(consecutive):
    """The two products of each fused pass are formed chunk by chunk (n = 1000 is not a whole
    number of chunks): Q must be orthonormal, Bt must be M^T Q exactly, and Q must hold the
    leading column space of M (here exactly rank 6, inside the sketch)."""
    from input_design_ros.identification import dmdc as dmdc_module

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
    with pytest.raises(DataError) as err:
        dmdc(X, U, r=4, p=5, solver="randomized")
    assert str(err.value) == "X contains NaN/inf in row 17 (first at sample 42; 1 values in all)"
    X[17, 42] = 0.0
    X[5, -1] = -np.inf  # the last snapshot is only in X'
    with pytest.raises(DataError) as err:
        dmdc(X, U, r=4, p=5, solver="randomized")
    assert str(err.value) == "X' contains NaN/inf in row 5 (first at sample 99; 1 values in all)"
    X[5, -1] = 0.0
    # the overflow is reported once, as the error: no RuntimeWarning from the sketch before it
    with warnings.catch_warnings():
        warnings.simplefilter("error")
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


@pytest.fixture
def trace(monkeypatch):
    """Records the width of every sketch taken and every call of the exact path's eigensolver."""
    log = {"widths": [], "exact": 0}
    sketch, top_eig = dmdc_module._sketch, dmdc_module._top_eig

    def spy_sketch(blocks, width, power_iters, rng):
        log["widths"].append(width)
        return sketch(blocks, width, power_iters, rng)

    def spy_top_eig(G):
        log["exact"] += 1
        return top_eig(G)

    monkeypatch.setattr(dmdc_module, "_sketch", spy_sketch)
    monkeypatch.setattr(dmdc_module, "_top_eig", spy_top_eig)
    return log


def _taken(log):
    out = (list(log["widths"]), log["exact"])
    log["widths"].clear()
    log["exact"] = 0
    return out


def test_the_solver_and_the_ranks_choose_the_path_and_the_width(trace):
    """The documented rule: "gram" never sketches; "randomized" with p, r or energy (any one)
    sketches l = max(sketch, rank + oversample) columns, doubles while the kept ranks plus the
    margin do not fit, and takes the exact path only past k / 2 columns. (The widths are
    given, not the defaults: those are internal accuracy, free to change.)"""
    rnd = dict(solver="randomized", sketch=32, oversample=10)
    X, U, _, _ = latent_system(n=2000, k=300, seed=8)
    exact = dmdc(X, U, r=8, p=9)
    assert _taken(trace) == ([], 2)
    fast = dmdc(X, U, r=8, p=9, **rnd)
    assert _taken(trace) == ([32], 0) and (fast.r, fast.p) == (8, 9)
    # exactly rank + oversample columns: enough, no doubling
    fast = dmdc(X, U, r=8, p=9, solver="randomized", sketch=2, oversample=6)
    assert _taken(trace) == ([15], 0)
    assert _eig_distance(fast.A, np.linalg.eigvals(exact.A)) < 5e-3
    # r = p is allowed (the output space as rich as Z)
    same = dmdc(X, U, r=8, p=8, **rnd)
    assert _taken(trace) == ([32], 0) and (same.r, same.p) == (8, 8)
    ref = dmdc(X, U, r=8, p=8)
    _taken(trace)
    assert _eig_distance(same.A, np.linalg.eigvals(ref.A)) < 1e-4
    # the energy ranks are not known in advance: sketch columns, doubled until they fit
    auto = dmdc(X, U, energy=0.9, solver="randomized", sketch=8, oversample=6)
    widths, calls = _taken(trace)
    assert calls == 0 and len(widths) >= 2
    assert widths == [8 * 2**i for i in range(len(widths))]
    assert max(auto.p, auto.r) + 6 <= widths[-1]
    # any one of p, r, energy selects the sketch (exactly rank-8 data: the default ranks, all
    # numerically nonzero modes, are 8 for X' and 9 for Z)
    X0, U0, _, _ = latent_system(n=2000, k=300, noise=0.0, seed=8)
    for kw in (dict(p=9), dict(r=8), dict(energy=0.99)):
        model = dmdc(X0, U0, **rnd, **kw)
        assert _taken(trace) == ([32], 0), kw
        ref = dmdc(X0, U0, **kw)
        _taken(trace)
        assert (model.r, model.p) == (ref.r, ref.p) == (8, 9), kw
        np.testing.assert_allclose(model.sv_x, ref.sv_x, rtol=1e-7)
    # k / 2 columns still sketch; past them the exact path runs
    X, U, _, _ = latent_system(n=500, k=64, noise=1e-3, seed=9)
    dmdc(X, U, r=2, p=3, **rnd)
    assert _taken(trace) == ([32], 0)
    dmdc(X[:, :-1], U[:, :-1], r=2, p=3, **rnd)
    assert _taken(trace) == ([], 2)


def test_the_randomized_path_needs_no_k_by_k_matrix():
    """O(n l) extra memory, not O(k^2): with k = 3000 samples the whole call stays under a
    quarter of one k x k float64 matrix (72 MB; the exact path's Gram matrix is one, a full
    SVD's V another). tracemalloc sees every numpy array allocated."""
    X, U, _, _ = latent_system(n=1000, k=3000, seed=9)
    tracemalloc.start()
    try:
        model = dmdc(X, U, r=8, p=9, solver="randomized")
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert (model.r, model.p) == (8, 9)
    assert peak < 0.25 * 8 * 3000**2


def test_randomized_argument_errors_name_the_problem():
    X, U, _, _ = latent_system(n=300, k=100, seed=10)
    for kw, message in (
        (dict(p=0, r=4), "p must be at least 1, got 0"),
        (dict(p=5, r=0), "r must be at least 1, got 0"),
        (dict(p=2, r=3), "r = 3 exceeds p = 2: the output space cannot be richer than Z"),
    ):
        with pytest.raises(DataError) as err:
            dmdc(X, U, solver="randomized", **kw)
        assert str(err.value) == message


def _rank_one(k, u):
    """Exactly rank-1 snapshots: a scalar a_{t+1} = 0.9 a_t + u_t lifted to 200 pixels."""
    rng = np.random.default_rng(11)
    a = np.zeros(k + 1)
    a[0] = 1.0
    for t in range(k):
        a[t + 1] = 0.9 * a[t] + u[t]
    return np.outer(rng.normal(size=200), a)


def test_a_one_column_sketch_at_the_smallest_sample_count():
    """sketch=1, oversample=0, r = p = 1 on exactly rank-1 snapshots: one column holds the
    whole range, so the model is the two-SVD one; k = r + m samples leave no degree of freedom."""
    u = np.random.default_rng(12).normal(size=10)
    kw = dict(r=1, p=1, solver="randomized", sketch=1, oversample=0)
    with pytest.raises(DataError) as err:
        dmdc(_rank_one(2, u), u[None, :2], **kw)
    assert str(err.value) == "too few samples: 2 for r + m = 2 reduced regressors"
    X = _rank_one(3, u)
    model = dmdc(X, u[None, :3], **kw)
    A_ref, B_ref, St, Sh = svd_reference(X, u[None, :3], 1, 1)
    np.testing.assert_allclose(model.sv_z, St, rtol=1e-12)
    np.testing.assert_allclose(model.sv_x, Sh, rtol=1e-12)
    np.testing.assert_allclose(model.basis @ model.A @ model.basis.T, A_ref, atol=1e-12)
    np.testing.assert_allclose(model.basis @ model.B, B_ref, atol=1e-12)
    # an input that never moves: the reduced regressors are rank-deficient
    zero = np.zeros(10)
    with pytest.raises(DataError) as err:
        dmdc(_rank_one(10, zero), zero[None, :], **kw)
    assert str(err.value).startswith("reduced data are rank-deficient (")
    assert str(err.value).endswith("); excite every input")


def test_zero_regressors_or_zero_next_states_are_zero_data():
    X, U, _, _ = latent_system(n=300, k=100, seed=13)
    S = np.zeros_like(X)
    S[:, -1] = 1.0  # only the last state (in X' alone); X and U zero: nothing to regress on
    with pytest.raises(DataError) as err:
        dmdc(S, np.zeros_like(U), r=2, p=3, solver="randomized")
    assert str(err.value) == "all snapshots are zero"
    S = np.zeros_like(X)
    S[:, 0] = 1.0  # only the first state: X' zero, nothing to predict
    with pytest.raises(DataError) as err:
        dmdc(S, U, r=2, p=3, solver="randomized")
    assert str(err.value) == "all snapshots are zero"


def test_many_inputs_few_states_keep_p_up_to_n_plus_m():
    """n = 30 states, m = 20 inputs: p may exceed n (Z has n + m rows), for a given p and for
    the energy floor r + m. A 32-column sketch spans all 30 states, so the model is exact."""
    rng = np.random.default_rng(14)
    n, m, k = 30, 20, 400
    modes, _ = np.linalg.qr(rng.normal(size=(n, 4)))
    U = rng.normal(size=(m, k))
    L = np.zeros((4, k + 1))
    A4, B4 = 0.9 * np.linalg.qr(rng.normal(size=(4, 4)))[0], rng.normal(size=(4, m))
    for t in range(k):
        L[:, t + 1] = A4 @ L[:, t] + B4 @ U[:, t]
    X = modes @ L + 0.01 * rng.normal(size=(n, k + 1))
    fast = dmdc(X, U, p=25, r=4, solver="randomized", oversample=2)
    exact = dmdc(X, U, p=25, r=4)
    assert (fast.p, fast.r) == (exact.p, exact.r) == (25, 4)
    np.testing.assert_allclose(fast.sv_z, exact.sv_z, rtol=1e-9)
    assert _eig_distance(fast.A, np.linalg.eigvals(exact.A)) < 1e-8
    fast = dmdc(X, U, energy=0.9, solver="randomized", oversample=2)
    sz = np.linalg.svd(np.vstack([X[:, :-1], U]), compute_uv=False)
    sx = np.linalg.svd(X[:, 1:], compute_uv=False)
    r = int(np.argmax(np.cumsum(sx**2) / np.sum(sx**2) >= 0.9 - 1e-12)) + 1
    p = int(np.argmax(np.cumsum(sz**2) / np.sum(sz**2) >= 0.9 - 1e-12)) + 1
    assert p < r + m  # the floor r + m decides here, and it passes n
    assert (fast.p, fast.r) == (r + m, r)


def test_single_precision_snapshots_give_double_precision_energies():
    """float32 snapshots are converted once, up front: the sums of squares behind the energies
    are double-precision sums (a float32 dot product over a chunk is good to ~1e-7 only)."""
    X, U, _, _ = latent_system(n=2000, k=300, noise=0.0, seed=15)
    X32, U32 = X.astype(np.float32), U.astype(np.float32)
    model = dmdc(X32, U32, r=8, p=9, solver="randomized")
    ez, ex = _energies(X32[:, :-1].astype(float), U32.astype(float), X32[:, 1:].astype(float), 9, 8)
    assert model.energy_z == pytest.approx(ez, rel=1e-10)
    assert model.energy_x == pytest.approx(ex, rel=1e-10)


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_a_fused_pass_is_both_products(dtype):
    """``Y = M W`` and ``C = M^T Y`` for M given as blocks of different widths (and column
    spaces) over rows that are not a whole number of chunks, against numpy's products; in
    float32 the products and their results are single precision, the sum of squares double."""
    rng = np.random.default_rng(16)
    blocks = [rng.normal(size=(600, 30)), 1e-3 * rng.normal(size=(600, 50))]
    M = np.hstack(blocks)
    W = rng.normal(size=(80, 7))
    Y, C, total = dmdc_module._fused_pass(blocks, W, sumsq=True, dtype=dtype)
    assert Y.dtype == dtype and C.dtype == dtype
    assert Y.shape == (600, 7) and C.shape == (80, 7)
    Y_ref = M @ W
    C_ref = M.T @ Y_ref
    tol = 1e-13 if dtype == np.float64 else 1e-5
    np.testing.assert_allclose(Y, Y_ref, atol=tol * np.abs(Y_ref).max())
    for a, b in ((0, 30), (30, 80)):  # each block's rows of C to its own scale
        np.testing.assert_allclose(C[a:b], C_ref[a:b], atol=tol * np.abs(C_ref[a:b]).max())
    assert total == pytest.approx(np.sum(M**2), rel=1e-13)


def test_the_cholesky_qr_factor_is_the_dense_qr_factor():
    """_orth_factor's R is the R of a Householder QR (numpy's, rows signed to a positive
    diagonal) and Y R^-1 is orthonormal to machine precision; None for a sketch of lower rank
    than its width and for one whose Gram matrix overflows."""
    rng = np.random.default_rng(17)
    Y = rng.normal(size=(500, 12)) * np.geomspace(1.0, 1e-4, 12)  # condition number ~1e4
    R = dmdc_module._orth_factor(Y, Y.T @ Y)
    R_qr = np.linalg.qr(Y)[1]
    R_qr *= np.sign(np.diag(R_qr))[:, None]
    np.testing.assert_array_equal(R, np.triu(R))
    np.testing.assert_allclose(R, R_qr, rtol=0, atol=1e-12 * np.abs(R_qr).max())
    Q = Y @ np.linalg.inv(R)
    np.testing.assert_allclose(Q.T @ Q, np.eye(12), atol=1e-13)
    low = rng.normal(size=(500, 3)) @ rng.normal(size=(3, 6))  # rank 3 in 6 columns
    assert dmdc_module._orth_factor(low, low.T @ low) is None
    huge = rng.normal(size=(25, 3)) * np.array([1.0, 1e-100, 1e164])  # Y^T Y holds inf
    with np.errstate(all="ignore"):
        assert dmdc_module._orth_factor(huge, huge.T @ huge) is None


@pytest.fixture
def passes(monkeypatch):
    """Records each fused pass's precision and what _orth_factor is given and returns."""
    log = {"dtypes": [], "orth": []}
    fused, orth = dmdc_module._fused_pass, dmdc_module._orth_factor

    def spy_fused(blocks, W, sumsq=False, dtype=np.float64):
        log["dtypes"].append(np.dtype(dtype).name)
        return fused(blocks, W, sumsq=sumsq, dtype=dtype)

    def spy_orth(Y, gram):
        R = orth(Y, gram)
        log["orth"].append((Y, gram, R))
        return R

    monkeypatch.setattr(dmdc_module, "_fused_pass", spy_fused)
    monkeypatch.setattr(dmdc_module, "_orth_factor", spy_orth)
    return log


def _scaled(M, mean_square):
    return M * np.sqrt(mean_square / np.mean(M**2))


@pytest.mark.parametrize("power_iters", [0, 1, 2])
def test_the_sketch_reads_the_snapshots_power_iters_plus_one_times(passes, power_iters):
    """One pass per iteration plus the first, which is single precision when an iteration
    follows; Y^T Y comes free from W^T M^T Y and feeds the Cholesky QR; without iterations
    the one (double) pass is the exact projection."""
    rng = np.random.default_rng(18)
    M = rng.normal(size=(1000, 6)) @ rng.normal(size=(6, 81)) + 1e-3 * rng.normal(size=(1000, 81))
    Q, Bt, total = dmdc_module._sketch([M], 10, power_iters, np.random.default_rng(0))
    assert passes["dtypes"] == ["float32"] * (power_iters > 0) + ["float64"] * max(power_iters, 1)
    [(Y, gram, R)] = passes["orth"]
    np.testing.assert_allclose(gram, Y.T @ Y, rtol=0, atol=1e-12 * np.abs(gram).max())
    assert R is not None  # a full-rank sketch: Cholesky QR, no Householder
    np.testing.assert_allclose(Q, Y @ np.linalg.inv(R), atol=1e-12)
    np.testing.assert_allclose(Q.T @ Q, np.eye(10), atol=1e-12)
    # Bt = C R^-1: exact to rounding times the sketch's conditioning (a float32 pass: ~1e-7)
    Bt_ref = M.T @ Q
    np.testing.assert_allclose(Bt, Bt_ref, rtol=0, atol=1e-10 * np.abs(Bt_ref).max())
    assert total == pytest.approx(np.sum(M**2), rel=1e-12)


@pytest.mark.parametrize("mean_square, guarded", [(1.0, False), (5e19, False), (2e20, True),
                                                  (2e-20, False), (5e-21, True)])
def test_the_single_precision_pass_runs_inside_its_range_only(passes, mean_square, guarded):
    """F32_SAFE bounds the mean square (over n x k entries) for which the float32 first pass
    is used; outside it the pass is repeated in double precision, and the sketch is the same."""
    rng = np.random.default_rng(19)
    M = _scaled(rng.normal(size=(1000, 6)) @ rng.normal(size=(6, 81)), mean_square)
    Q, Bt, total = dmdc_module._sketch([M], 10, 1, np.random.default_rng(0))
    assert passes["dtypes"] == ["float32"] + ["float64"] * (2 if guarded else 1)
    np.testing.assert_allclose(Q @ (Q.T @ M), M, atol=1e-9 * np.abs(M).max())
    np.testing.assert_allclose(Bt, M.T @ Q, atol=1e-10 * np.abs(M).max())
