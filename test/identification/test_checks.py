"""identification/checks.py: bad data named - NaN/inf by signal and sample, shapes and counts,
constant, zero and dependent signals, and the numerical rank rule behind them - through every
fit that checks its data (batch, online, ``identify``)."""

import re

import numpy as np
import pytest
from support.identification import CONTROLS, STATES, simulate, three_state_system, three_two, two_state_data

from input_design_ros.identification.checks import DataError, check_finite, numerical_rank, rank_report
from input_design_ros.identification.least_squares import fit_least_squares, identify
from input_design_ros.identification.statistics import SufficientStats


@pytest.fixture
def system():
    return three_state_system()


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


def test_nan_anywhere_in_explicit_next_states_is_named(system):
    A, B = system
    X, U = simulate(A, B, 50, 0.01, np.random.default_rng(8))
    Xn = X[:, 1:].copy()
    Xn[1, 20] = np.nan
    with pytest.raises(DataError, match="NaN"):
        fit_least_squares(X[:, :-1], U, Xn)


# -- Found by the first full mutation run of identification.py (now identification/checks.py,
# least_squares.py, statistics.py and scaling.py): promises no test guarded. Expected values
# are written out, not recomputed with the module's own helpers.
@pytest.mark.parametrize("where, named, message", [
    ("X", True, "X contains NaN/inf in q (first at sample 7"),
    ("U", True, "U contains NaN/inf in throttle (first at sample 7"),
    ("X", False, "X contains NaN/inf in x1 (first at sample 7"),
    ("U", False, "U contains NaN/inf in u1 (first at sample 7"),
])
def test_identify_names_the_signal_holding_a_nan(where, named, message):
    X, U, _, _ = two_state_data()
    (X if where == "X" else U)[1, 7] = np.nan
    names = dict(state_names=STATES, control_names=CONTROLS) if named else {}
    with pytest.raises(DataError) as err:
        identify(X, U, **names)
    assert str(err.value).startswith(message)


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


def test_numerical_rank_honours_its_tolerance():
    Z = np.array([[1.0, 0.0, 1.0, 2.0], [1.0, 1e-4, 1.0, 2.0]])
    assert numerical_rank(Z @ Z.T) == 2
    assert numerical_rank(Z @ Z.T, rtol=1e-3) == 1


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
    X, U = three_two()
    with pytest.raises(DataError) as err:
        fit_least_squares(X, inputs(U))
    assert str(err.value) == message
    with pytest.raises(DataError) as err:
        SufficientStats.from_data(X, inputs(U)).fit()
    assert str(err.value) == message


def test_snapshot_shape_and_count_messages():
    X, U = three_two(k=5)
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


# -- Found by the second full mutation run of identification.py (names in messages, the rank
# rule's tolerance and scale, constant and dependent signals, forgetting across blocks). Each
# expected value is worked by hand or computed independently (an explicit loop, numpy's SVD),
# never by the module.
@pytest.mark.parametrize("where, row, names, label", [
    ("X", 1, True, "q"), ("X", 1, False, "x1"), ("U", 1, True, "throttle"), ("U", 0, False, "u0"),
])
def test_batch_fit_names_the_signal_holding_a_nan(where, row, names, label):
    # fit_least_squares on its own (identify checks before it): a NaN in X's column 7 is both a
    # regressor x_7 and the target of step 6, so X and X' hold 2 bad values; in U, 1.
    X, U, _, _ = two_state_data()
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
    X, U, _, _ = two_state_data(k=20)
    with pytest.raises(DataError) as err:
        fit_least_squares(X, U, state_names=["pitch"])
    assert str(err.value) == "1 x names given for 2 x signals"
    with pytest.raises(DataError) as err:
        SufficientStats.from_data(X, U, control_names=["a", "b", "c"]).fit()
    assert str(err.value) == "3 u names given for 2 u signals"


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
    X, U = three_two()
    u1 = level * (1.0 + 1e-7 * (-1.0) ** np.arange(U.shape[1]))
    assert np.var(u1) / np.mean(u1) ** 2 < 1e-12
    with pytest.raises(DataError) as err:
        fit_least_squares(X, np.vstack([U[:1], u1]))
    assert str(err.value) == (f"degenerate data over 50 samples; constant: u1 (= {shown}); "
                              "excite every input with a varying signal")


def test_two_constant_inputs():
    # u0 = 0.3 and u1 = -2: each constant, and together dependent (2 u0 + 0.3 u1 = 0).
    X, U = three_two()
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
    X, U = three_two()
    U = np.vstack([U[0] / 100.0, U[0]])
    with pytest.raises(DataError) as err:
        fit_least_squares(X, U)
    assert str(err.value) == (
        "rank-deficient data: Z = [X; U] has rank 4 of 5 over 50 samples; u0 carries no independent "
        "information; excite every input with a varying signal")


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
