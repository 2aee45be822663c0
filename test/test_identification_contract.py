"""The smaller promises of identification.py a mutation run found unguarded: names carried
into fits and error messages, the fields of the data-unit fit, edge cases of scaling and rank,
and every size check on the online path.  Expected values are written out, not recomputed
with the module's own helpers."""

import numpy as np
import pytest

from input_design_ros.identification import (
    DataError,
    Scaling,
    SufficientStats,
    block_weights,
    check_finite,
    fit_least_squares,
    identify,
    numerical_rank,
    rank_report,
)

STATES = ("pitch", "q")
CONTROLS = ("elevator", "throttle")


def _data(k=200, seed=0):
    rng = np.random.default_rng(seed)
    A = np.array([[0.9, 0.1], [-0.2, 0.7]])
    B = np.array([[0.5, 0.0], [0.1, 0.3]])
    X = np.zeros((2, k + 1))
    U = rng.normal(size=(2, k))
    for t in range(k):
        X[:, t + 1] = A @ X[:, t] + B @ U[:, t] + 0.01 * rng.normal(size=2)
    # Data units far from 1 and an offset, so a scaling that is not applied shows.
    return np.diag([100.0, 0.01]) @ X, 3.0 * U, A, B


def test_identify_returns_data_units_with_the_scaled_statistics_and_names():
    X, U, A, B = _data()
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


@pytest.mark.parametrize("where, named, message", [
    ("X", True, "X contains NaN/inf in q (first at sample 7"),
    ("U", True, "U contains NaN/inf in throttle (first at sample 7"),
    ("X", False, "X contains NaN/inf in x1 (first at sample 7"),
    ("U", False, "U contains NaN/inf in u1 (first at sample 7"),
])
def test_identify_names_the_signal_holding_a_nan(where, named, message):
    X, U, _, _ = _data()
    (X if where == "X" else U)[1, 7] = np.nan
    names = dict(state_names=STATES, control_names=CONTROLS) if named else {}
    with pytest.raises(DataError) as err:
        identify(X, U, **names)
    assert str(err.value).startswith(message)


def test_summary_and_predict():
    X, U, _, _ = _data()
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


def test_scaling_edge_cases():
    # A signal constant at its given offset (an input held at trim) is left unscaled; one
    # constant elsewhere is scaled by its magnitude, so the rank check still sees it.
    X = np.vstack([np.full(5, 7.0), np.arange(5.0)])
    U = np.vstack([np.full(5, 2.0), np.full(5, -4.0)])
    s = Scaling.from_data(X, U, x_offset=np.array([7.0, 1.0]), u_offset=np.array([2.0, 0.0]))
    np.testing.assert_array_equal(s.x_scale, [1.0, 4.0])
    np.testing.assert_array_equal(s.u_scale, [1.0, 4.0])
    np.testing.assert_array_equal(s.x_offset, [7.0, 1.0])
    np.testing.assert_array_equal(s.u_offset, [2.0, 0.0])
    np.testing.assert_allclose(s.x(np.array([8.0, 3.0])), [1.0, 0.5])
    np.testing.assert_allclose(s.x_data(np.array([1.0, 0.5])), [8.0, 3.0])
    np.testing.assert_allclose(s.u_data(np.array([[1.0], [0.5]])), [[3.0], [2.0]])
    # One sample: ranges are zero, magnitudes are not; no samples: unit scales.
    one = Scaling.from_data(np.array([[2.0], [-0.5]]), np.array([[0.0]]))
    np.testing.assert_array_equal(one.x_scale, [2.0, 0.5])
    np.testing.assert_array_equal(one.u_scale, [1.0])
    none = Scaling.from_data(np.zeros((3, 0)), np.zeros((1, 0)))
    np.testing.assert_array_equal(none.x_scale, np.ones(3))
    assert s.to_dict() == {"x_offset": [7.0, 1.0], "x_scale": [1.0, 4.0],
                           "u_offset": [2.0, 0.0], "u_scale": [1.0, 4.0]}
    with pytest.raises(ValueError, match="center must be 'none' or 'mean'"):
        Scaling.from_data(X, U, center="median")
    # Scaled B: divide by the state's scale, multiply by the input's.
    A_s, B_s = s.model_to_scaled(np.eye(2), np.array([[1.0, 2.0], [3.0, 4.0]]))
    np.testing.assert_allclose(B_s, [[1.0, 8.0], [0.75, 4.0]])


def test_numerical_rank_known_matrices():
    assert numerical_rank(np.zeros((0, 0))) == 0
    assert numerical_rank(np.zeros((1, 1))) == 0
    assert numerical_rank(np.zeros((3, 3))) == 0
    assert numerical_rank(np.eye(3, dtype=int)) == 3
    assert numerical_rank(0.5 * np.eye(2)) == 2  # small but nonzero energy counts
    v = np.array([1.0, 2.0, 3.0])
    w = np.array([0.0, 1.0, -1.0])
    assert numerical_rank(np.outer(v, v) + np.outer(w, w)) == 2
    # A zero signal next to two good ones.
    assert numerical_rank(np.diag([1.0, 0.0, 4.0])) == 2
    # Collinear to 1e-10 (below RANK_RTOL = 1e-8) is rank-deficient; to 1e-6 is not.
    for eps, rank in ((1e-10, 1), (1e-6, 2)):
        Z = np.array([[1.0, 0.0, 1.0, 2.0], [1.0, eps, 1.0, 2.0]])
        assert numerical_rank(Z @ Z.T) == rank


def test_online_fit_names_samples_and_too_few():
    X, U, _, _ = _data(k=4)
    stats = SufficientStats(2, 2, state_names=STATES, control_names=CONTROLS)
    stats.add_block(X, U)
    # k = d = 4 samples: no degrees of freedom left for the noise.
    with pytest.raises(DataError, match=r"too few samples: 4 for 4 regressors .*need more than 4"):
        stats.fit()
    X, U, _, _ = _data(k=30)
    named = SufficientStats.from_data(X, U, state_names=STATES, control_names=CONTROLS).fit()
    assert named.state_names == STATES and named.control_names == CONTROLS and named.samples == 30
    plain = SufficientStats.from_data(X, U).fit()
    assert plain.state_names == ("x0", "x1") and plain.control_names == ("u0", "u1")


@pytest.mark.parametrize("bad", [{"x": np.ones(3)}, {"u": np.ones(1)}, {"x_next": np.ones(1)}])
def test_online_add_checks_each_size(bad):
    sample = {"x": np.ones(2), "u": np.ones(2), "x_next": np.ones(2)} | bad
    stats = SufficientStats(2, 2)
    with pytest.raises(DataError, match="sample sizes"):
        stats.add(**sample)
    assert stats.count == 0


@pytest.mark.parametrize("field, message", [
    ("x", "sample x contains NaN/inf (1 values, first: q)"),
    ("u", "sample u contains NaN/inf (1 values, first: throttle)"),
    ("x_next", "sample x' contains NaN/inf (1 values, first: q)"),
])
def test_online_add_names_the_bad_signal(field, message):
    sample = {"x": np.ones(2), "u": np.ones(2), "x_next": np.ones(2)}
    sample[field] = np.array([1.0, np.inf])
    stats = SufficientStats(2, 2, state_names=STATES, control_names=CONTROLS)
    with pytest.raises(DataError) as err:
        stats.add(**sample)
    assert str(err.value) == message


def test_online_block_checks():
    stats = SufficientStats(2, 2, control_names=CONTROLS)
    with pytest.raises(DataError, match=r"block has n=3, m=2; expected 2, 2"):
        stats.add_block(np.ones((3, 6)), np.ones((2, 5)))
    with pytest.raises(DataError, match=r"block has n=2, m=1; expected 2, 2"):
        stats.add_block(np.ones((2, 6)), np.ones((1, 5)))
    U = np.ones((2, 5))
    U[1, 2] = np.nan
    with pytest.raises(DataError, match=r"^U contains NaN/inf in throttle"):
        stats.add_block(np.ones((2, 6)), U)
    X = np.ones((2, 6))
    X[0, 5] = np.nan  # in X' only
    with pytest.raises(DataError, match=r"^X contains NaN/inf in row 0"):
        stats.add_block(X, np.ones((2, 5)))
    assert stats.count == 0
    for lam in (0.0, -0.5, 1.5):
        with pytest.raises(ValueError, match="forgetting must be in"):
            SufficientStats(2, 2, forgetting=lam)
    SufficientStats(2, 2, forgetting=1.0)


def test_merge_copy_and_explicit_pairs():
    X, U, _, _ = _data(k=40)
    stats = SufficientStats.from_data(X, U, state_names=STATES, control_names=CONTROLS)
    copy = stats.copy()
    assert copy.fit().state_names == STATES and copy.fit().control_names == CONTROLS
    copy.add(X[:, 0], U[:, 0], X[:, 1])
    assert stats.count == 40 and copy.count == 41  # a copy, not a view
    pairs = SufficientStats.from_data(X[:, :-1], U, X[:, 1:])
    np.testing.assert_allclose(pairs.XnZ, stats.XnZ)
    shifted = SufficientStats.from_data(X[:, :-1], U, X[:, 1:] + 1.0)
    assert not np.allclose(shifted.XnZ, stats.XnZ)  # the explicit next states are the ones used
    with pytest.raises(DataError) as err:
        stats.merge(SufficientStats(3, 2))
    assert str(err.value) == "cannot merge n,m=3,2 into 2,2"


def test_numerical_rank_honours_its_tolerance():
    Z = np.array([[1.0, 0.0, 1.0, 2.0], [1.0, 1e-4, 1.0, 2.0]])
    assert numerical_rank(Z @ Z.T) == 2
    assert numerical_rank(Z @ Z.T, rtol=1e-3) == 1


def _three_two(k=50, seed=7):
    rng = np.random.default_rng(seed)
    return rng.normal(size=(3, k + 1)), rng.normal(size=(2, k))


@pytest.mark.parametrize("inputs, message", [
    (lambda U: np.vstack([U[:1], 2 * U[:1]]),
     "rank-deficient data: Z = [X; U] has rank 4 of 5 over 50 samples; linearly dependent: u0, u1; "
     "excite every input with a varying signal"),
    (lambda U: np.vstack([U[:1], np.zeros((1, U.shape[1]))]),
     "rank-deficient data: Z = [X; U] has rank 4 of 5 over 50 samples; identically zero: u1; "
     "excite every input with a varying signal"),
    (lambda U: np.zeros_like(U),
     "rank-deficient data: Z = [X; U] has rank 3 of 5 over 50 samples; identically zero: u0, u1; "
     "excite every input with a varying signal"),
    (lambda U: np.vstack([U[:1], np.full((1, U.shape[1]), 0.3)]),
     "degenerate data over 50 samples; constant: u1 (= 0.3); excite every input with a varying signal"),
])
def test_rank_report_full_messages(inputs, message):
    X, U = _three_two()
    with pytest.raises(DataError) as err:
        fit_least_squares(X, inputs(U))
    assert str(err.value) == message
    with pytest.raises(DataError) as err:
        SufficientStats.from_data(X, inputs(U)).fit()
    assert str(err.value) == message


def test_snapshot_shape_and_count_messages():
    X, U = _three_two(k=5)
    with pytest.raises(DataError) as err:
        fit_least_squares(X, U)  # k = d = 5
    assert str(err.value) == "too few samples: 5 for 5 regressors (n=3 states + m=2 inputs); need more than 5"
    for Xb, Ub in ((X[0], U), (X, U[0])):
        with pytest.raises(DataError) as err:
            fit_least_squares(Xb, Ub)
        assert str(err.value) == f"X and U must be 2-D (signals x samples); got X{Xb.shape}, U{Ub.shape}"
    for Xn, Ub in ((X[:, 1:4], U), (X[:, 1:], U[:, :4])):
        with pytest.raises(DataError) as err:
            fit_least_squares(X[:, :-1], Ub, Xn)
        assert str(err.value) == f"shapes disagree: X{X[:, :-1].shape}, U{Ub.shape}, X'{Xn.shape}"


# --- Gaps a second mutation run found (names in messages, the rank rule's tolerance and scale,
# constant and dependent signals, forgetting across blocks).  Each expected value is worked by
# hand or computed independently (an explicit loop, numpy's SVD), never by the module.


@pytest.mark.parametrize("where, row, names, label", [
    ("X", 1, True, "q"), ("X", 1, False, "x1"), ("U", 1, True, "throttle"), ("U", 0, False, "u0"),
])
def test_batch_fit_names_the_signal_holding_a_nan(where, row, names, label):
    # fit_least_squares on its own (identify checks before it): a NaN in X's column 7 is both a
    # regressor x_7 and the target of step 6, so X and X' hold 2 bad values; in U, 1.
    X, U, _, _ = _data()
    (X if where == "X" else U)[row, 7] = np.nan
    kw = dict(state_names=STATES, control_names=CONTROLS) if names else {}
    with pytest.raises(DataError) as err:
        fit_least_squares(X, U, **kw)
    count = 2 if where == "X" else 1
    assert str(err.value) == f"{where} contains NaN/inf in {label} (first at sample 7; {count} values in all)"


def test_nan_messages_list_the_first_five_signals():
    A = np.ones((7, 4))
    A[[0, 3], 2] = np.inf
    with pytest.raises(DataError) as err:
        check_finite("X", A, ["a", "b", "c", "d", "e", "f", "g"])
    assert str(err.value) == "X contains NaN/inf in a, d (first at sample 2; 2 values in all)"
    A[:, 2] = np.nan  # all seven rows: the message names five and counts all
    with pytest.raises(DataError) as err:
        check_finite("X", A)
    assert str(err.value) == ("X contains NaN/inf in row 0, row 1, row 2, row 3, row 4 "
                              "(first at sample 2; 7 values in all)")


def test_wrong_number_of_names_is_said():
    X, U, _, _ = _data(k=20)
    with pytest.raises(DataError) as err:
        fit_least_squares(X, U, state_names=["pitch"])
    assert str(err.value) == "1 x names given for 2 x signals"
    with pytest.raises(DataError) as err:
        SufficientStats.from_data(X, U, control_names=["a", "b", "c"]).fit()
    assert str(err.value) == "3 u names given for 2 u signals"


def test_block_nan_in_a_state_names_the_state():
    # The online block path names states as the batch fit and the per-sample path do.
    X = np.ones((2, 6))
    X[1, 3] = np.nan
    stats = SufficientStats(2, 2, state_names=STATES, control_names=CONTROLS)
    with pytest.raises(DataError) as err:
        stats.add_block(X, np.ones((2, 5)))
    assert str(err.value) == "X contains NaN/inf in q (first at sample 3; 2 values in all)"
    assert stats.count == 0


def test_numerical_rank_is_about_collinearity_not_units():
    # Two independent signals, one 1e-10 the size of the other: rank 2 (a Gram diagonal below
    # 1 is scaled like any other); the unscaled eigenvalue ratio 1e-20 would say 1.
    assert numerical_rank(np.diag([1e-20, 1.0])) == 2
    Z = np.array([[1.0, 0.0, 1.0, 2.0], [0.0, 1e-10, 2e-10, -1e-10]])
    assert numerical_rank(Z @ Z.T) == 2
    # ... and a dependent pair stays dependent in any units.
    Z = np.array([[1.0, 0.0, 1.0, 2.0], [2e-10, 0.0, 2e-10, 4e-10]])
    assert numerical_rank(Z @ Z.T) == 1


def test_numerical_rank_tolerance_is_relative_to_the_largest_direction():
    # Unit-diagonal Gram [[1, .9], [.9, 1]]: eigenvalues 0.1 and 1.9, singular values of Z in
    # the ratio sqrt(0.1 / 1.9) = 0.229: below rtol = 0.25, so rank 1 (a threshold divided by
    # the largest eigenvalue instead of multiplied would keep it).
    G = np.array([[1.0, 0.9], [0.9, 1.0]])
    assert np.sqrt(0.1 / 1.9) < 0.25
    assert numerical_rank(G, rtol=0.25) == 1
    assert numerical_rank(G) == 2
    # A direction exactly at the threshold is not below it: the identity (every eigenvalue 1,
    # threshold rtol^2 * 1 * d = 0.25 * 4 = 1 exactly) keeps its full rank.
    assert numerical_rank(np.eye(4), rtol=0.5) == 4


def test_rank_report_honours_its_tolerance_and_needs_no_row_sums():
    G = np.array([[1.0, 0.9], [0.9, 1.0]])
    assert rank_report(G, ["a", "b"], 10) is None
    assert rank_report(G, ["a", "b"], 10, rtol=0.25) == (
        "rank-deficient data: Z = [X; U] has rank 1 of 2 over 10 samples; linearly dependent: a, b; "
        "excite every input with a varying signal")


def test_rank_report_two_samples_can_show_a_constant():
    # z_1 = (1, 5), z_2 = (2, 5): full rank, but b never moves.
    Z = np.array([[1.0, 2.0], [5.0, 5.0]])
    assert rank_report(Z @ Z.T, ["a", "b"], 2, Z.sum(axis=1)) == (
        "degenerate data over 2 samples; constant: b (= 5); excite every input with a varying signal")


@pytest.mark.parametrize("level, shown", [(0.01, "0.01"), (1e-3, "0.001"), (1e3, "1000")])
def test_constant_is_judged_relative_to_the_signal_size(level, shown):
    # u1 = level * (1 +- 1e-7) alternating: mean = level, variance = 1e-14 level^2 exactly in
    # reals, far below the 1e-12 mean^2 that counts as constant, at any level (a small level,
    # sum of squares below 1, included).
    X, U = _three_two()
    u1 = level * (1.0 + 1e-7 * (-1.0) ** np.arange(U.shape[1]))
    assert np.var(u1) / np.mean(u1) ** 2 < 1e-12
    with pytest.raises(DataError) as err:
        fit_least_squares(X, np.vstack([U[:1], u1]))
    assert str(err.value) == (f"degenerate data over 50 samples; constant: u1 (= {shown}); "
                              "excite every input with a varying signal")


def test_two_constant_inputs():
    # u0 = 0.3 and u1 = -2: each constant, and together dependent (2 u0 + 0.3 u1 = 0).
    X, U = _three_two()
    U = np.vstack([np.full(U.shape[1], 0.3), np.full(U.shape[1], -2.0)])
    with pytest.raises(DataError) as err:
        fit_least_squares(X, U)
    assert str(err.value) == (
        "rank-deficient data: Z = [X; U] has rank 4 of 5 over 50 samples; constant: u0 (= 0.3), u1 (= -2); "
        "linearly dependent: u0, u1; excite every input with a varying signal")


def test_dependency_is_named_by_its_coefficients_in_data_units():
    # u2 = u0 + 10 u1 with u1 a hundredth the size of u0: the dependency u0 + 10 u1 - u2 = 0 has
    # coefficients (0.1, 1, -0.1) of the largest, all above 5 %, so all three are named.
    rng = np.random.default_rng(3)
    X = rng.normal(size=(1, 41))
    u0, u1 = rng.normal(size=40), 0.01 * rng.normal(size=40)
    U = np.vstack([u0, u1, u0 + 10 * u1])
    # Independently: the left singular vector of Z for its smallest singular value.
    c = np.linalg.svd(np.vstack([X[:, :-1], U]))[0][:, -1]
    np.testing.assert_allclose(np.abs(c[1:]) / np.abs(c).max(), [0.1, 1.0, 0.1], rtol=1e-6)
    with pytest.raises(DataError) as err:
        fit_least_squares(X, U)
    assert str(err.value) == (
        "rank-deficient data: Z = [X; U] has rank 3 of 4 over 40 samples; linearly dependent: u0, u1, u2; "
        "excite every input with a varying signal")


def test_a_signal_that_is_a_small_multiple_of_another_carries_no_information():
    # u0 = u1 / 100: the dependency 100 u0 - u1 = 0 has coefficients (1, -0.01) of the largest,
    # so u0 alone is named.
    X, U = _three_two()
    U = np.vstack([U[0] / 100.0, U[0]])
    with pytest.raises(DataError) as err:
        fit_least_squares(X, U)
    assert str(err.value) == (
        "rank-deficient data: Z = [X; U] has rank 4 of 5 over 50 samples; u0 carries no independent "
        "information; excite every input with a varying signal")


def test_a_failed_factorisation_is_a_data_error(monkeypatch):
    # Z Z^T that passes the rank check can still fail Cholesky by rounding (an eigenvalue a few
    # ulps above the threshold); such a failure reaches the caller as a DataError, not LinAlgError.
    import scipy.linalg as sla

    def fail(*args, **kwargs):
        raise np.linalg.LinAlgError("2-th leading minor not positive definite")

    X, U, _, _ = _data(k=30)
    stats = SufficientStats.from_data(X, U)
    monkeypatch.setattr(sla, "cho_factor", fail)
    with pytest.raises(DataError) as err:
        stats.fit()
    assert str(err.value) == ("Z Z^T is not positive definite (2-th leading minor not positive definite); "
                              "excite every signal")


def test_block_weights_by_hand():
    w, decay = block_weights(0.5, 3)
    np.testing.assert_array_equal(w, [0.25, 0.5, 1.0])  # oldest first
    assert decay == 0.125
    w, decay = block_weights(1.0, 3)
    np.testing.assert_array_equal(w, [1.0, 1.0, 1.0])
    assert decay == 1.0
    w, decay = block_weights(0.9, 1)
    np.testing.assert_array_equal(w, [1.0])
    assert decay == 0.9


@pytest.mark.parametrize("lam", [1.0, 0.9])
def test_blocks_and_samples_with_forgetting_equal_the_explicit_weighted_sums(lam):
    # Three blocks and two single samples in a row: every statistic is the sum over all K
    # samples of lam^age times its term, age K-1 for the oldest; the weight sum is the
    # geometric series (1 - lam^K) / (1 - lam) (K without forgetting).
    rng = np.random.default_rng(11)
    n, m, K = 2, 1, 23
    X, U = rng.normal(size=(n, K + 1)), rng.normal(size=(m, K))
    stats = SufficientStats(n, m, forgetting=lam)
    stats.add_block(X[:, :8], U[:, :7])
    stats.add(X[:, 7], U[:, 7], X[:, 8])
    stats.add_block(X[:, 8:16], U[:, 8:15])
    stats.add(X[:, 15], U[:, 15], X[:, 16])
    stats.add_block(X[:, 16:], U[:, 16:])
    ZZ, XnZ, XnXn, Zsum = np.zeros((3, 3)), np.zeros((2, 3)), np.zeros((2, 2)), np.zeros(3)
    for t in range(K):
        a = lam ** (K - 1 - t)
        z = np.concatenate([X[:, t], U[:, t]])
        ZZ += a * np.outer(z, z)
        XnZ += a * np.outer(X[:, t + 1], z)
        XnXn += a * np.outer(X[:, t + 1], X[:, t + 1])
        Zsum += a * z
    for got, want in ((stats.ZZ, ZZ), (stats.XnZ, XnZ), (stats.XnXn, XnXn), (stats.Zsum, Zsum)):
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12)
    assert stats.count == pytest.approx(K if lam == 1.0 else (1 - lam**K) / (1 - lam), rel=1e-12)


def test_online_sample_may_come_as_a_column_or_a_scalar():
    # add() takes any array of n (m, n) values: a column read from a message, or a bare number
    # for a one-state, one-input model.  Expected: the outer products written out.
    x, u, xn = np.array([1.0, -2.0]), np.array([0.5, 3.0]), np.array([4.0, 0.25])
    z = np.array([1.0, -2.0, 0.5, 3.0])
    col = SufficientStats(2, 2)
    col.add(x[:, None], u[None, :], xn[:, None])
    np.testing.assert_array_equal(col.ZZ, np.outer(z, z))
    np.testing.assert_array_equal(col.XnZ, np.outer(xn, z))
    np.testing.assert_array_equal(col.XnXn, np.outer(xn, xn))
    np.testing.assert_array_equal(col.Zsum, z)
    one = SufficientStats(1, 1)
    one.add(2.0, 3.0, 5.0)
    np.testing.assert_array_equal(one.ZZ, [[4.0, 6.0], [6.0, 9.0]])
    np.testing.assert_array_equal(one.XnZ, [[10.0, 15.0]])
    # A NaN in a column next state is named as in a flat one.
    stats = SufficientStats(2, 2, state_names=STATES, control_names=CONTROLS)
    with pytest.raises(DataError) as err:
        stats.add(x, u, np.array([[1.0], [np.nan]]))
    assert str(err.value) == "sample x' contains NaN/inf (1 values, first: q)"


@pytest.mark.parametrize("seed", range(12))
def test_a_zero_signal_beside_a_dependent_pair_names_each_once(seed):
    # u0 identically zero and u1 = x0 / 2 (x0 - 2 u1 = 0: coefficients 0.5 and 1 of the largest):
    # rank 2 of 4, u0 named zero and the pair named once, whatever the data.  eigh used to mix
    # u0's null direction into the pair's and named the pair twice (seeds 0, 8 and 11 here).
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(2, 31)) * np.array([[1e-3], [1e3]])
    U = np.vstack([np.zeros(30), 0.5 * X[0, :-1]])
    message = ("rank-deficient data: Z = [X; U] has rank 2 of 4 over 30 samples; identically zero: u0; "
               "linearly dependent: x0, u1; excite every input with a varying signal")
    with pytest.raises(DataError) as err:
        fit_least_squares(X, U)
    assert str(err.value) == message
    with pytest.raises(DataError) as err:
        SufficientStats.from_data(X, U).fit()
    assert str(err.value) == message


def test_all_signals_zero():
    # Nothing moves at all: rank 0, every signal named, no dependency to name.
    message = ("rank-deficient data: Z = [X; U] has rank 0 of 4 over 30 samples; identically zero: x0, x1, u0, u1; "
               "excite every input with a varying signal")
    with pytest.raises(DataError) as err:
        fit_least_squares(np.zeros((2, 31)), np.zeros((2, 30)))
    assert str(err.value) == message
    with pytest.raises(DataError) as err:
        SufficientStats.from_data(np.zeros((2, 31)), np.zeros((2, 30))).fit()
    assert str(err.value) == message
