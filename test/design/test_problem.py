"""The planning problem of design/problem.py: DesignProblem, DesignSpec and LinearConstraints.

Expected values are worked by hand on small systems (x_{t+1} = 0.5 x_t + u_t) or computed independently of
the code under test."""

import dataclasses
import re

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from support.design_cases import A1, B1, plan_case, random_case, scalar_problem
from support.hypothesis_settings import FAST, seeds

from input_design_ros.design.planner import build_problem
from input_design_ros.design.problem import DesignProblem, DesignSpec, InfeasibleDesign

# -- the data columns, the information and its linearisation -------------------------------------------------------

def scalar_spec(H=2, **kw):
    base = dict(horizon=H, u_min=-np.ones(1), u_max=np.ones(1), delta_max=np.ones(1))
    return DesignSpec(**{**base, **kw})


def make(A=A1, B=B1, sigma2=0.01, W=None, x0=(0.0,), u_prev=(0.0,), **spec_kw):
    W = np.eye(2) if W is None else W
    return DesignProblem(A, B, sigma2, W, np.asarray(x0), np.asarray(u_prev), scalar_spec(**spec_kw))


# Found by mutation sample 13 (problem DesignProblem.z_new__mutmut_2).
def test_the_data_columns_are_each_step_s_state_and_input_whatever_the_plan_s_shape():
    # x0 = 2, u = 1, -1, 0.5: x = 2, 0.5*2 + 1 = 2, 0.5*2 - 1 = 0 (x3 = 0.5 is not a column).
    p = make(H=3, x0=(2.0,), delta_max=np.full(1, 2.0))
    expected = np.array([[2.0, 2.0, 0.0], [1.0, -1.0, 0.5]])
    v = np.array([1.0, -1.0, 0.5])
    for shape in ((3,), (3, 1), (1, 3)):
        np.testing.assert_allclose(p.z_new(v.reshape(shape)), expected)
    W = np.eye(2) + expected @ expected.T
    assert p.objective(v.reshape(3, 1)) == pytest.approx(0.01 * np.trace(np.linalg.inv(W)))


def test_linearised_information_is_a_lower_bound():
    """W_hat(Z) <= W(Z) for every Z (matrix convexity of Z Z^T): the CCP's key inequality."""
    fit, stats, scaling, X, U, settings, _ = random_case(3, state_bounds=False)
    spec = DesignSpec(20, -np.ones(fit.m), np.ones(fit.m), np.ones(fit.m))
    prob = DesignProblem(fit.A, fit.B, fit.sigma2, stats.ZZ, scaling.x(X[:, -1]),
                         scaling.u(U[:, -1]), spec)
    rng = np.random.default_rng(0)
    for _ in range(20):
        vc, v = rng.uniform(-1, 1, (2, prob.nv))
        C, L = prob.lmi_affine(prob.z_new(vc))
        W_hat = C + L @ v
        gap = np.linalg.eigvalsh(prob.information(v) - W_hat)
        assert gap.min() >= -1e-9 * np.abs(gap).max()
        # ... and tight at the linearisation point.
        np.testing.assert_allclose(C + L @ vc, prob.information(vc), rtol=1e-10, atol=1e-10)


@FAST
@given(seed=seeds, n=st.integers(1, 3), m=st.integers(1, 2), H=st.integers(2, 8))
def test_linearised_information_is_below_the_true_one(seed, n, m, H):
    """W_hat(v; Zc) <= W(v) for every plan v and linearisation point, with equality at v = vc,
    and W(v) = W_past + Zn Zn^T with Zn simulated here from the model (not the code's)."""
    fit, W_past, scaling, x0, u_prev, s = plan_case(seed, n, m, H)
    problem = build_problem(fit, W_past, scaling, x0, u_prev, s)
    rng = np.random.default_rng(seed + 1)
    v, vc = rng.normal(size=(2, H * m))
    # Independent simulation of the appended regressors in normalised coordinates.
    x = scaling.x(x0)
    cols = []
    for u in v.reshape(H, m):
        cols.append(np.concatenate([x, u]))
        x = fit.A @ x + fit.B @ u
    Zn = np.array(cols).T
    W = problem.information(v)
    np.testing.assert_allclose(W, W_past + Zn @ Zn.T, rtol=1e-9, atol=1e-9 * np.abs(W).max())
    C, L = problem.lmi_affine(problem.z_new(vc))
    W_hat = C + L @ v
    gap = np.linalg.eigvalsh(W - W_hat)
    assert gap.min() >= -1e-9 * np.abs(W).max()
    # The gap is (Zn - Zc)(Zn - Zc)^T exactly.
    dZ = Zn - problem.z_new(vc)
    np.testing.assert_allclose(W - W_hat, dZ @ dZ.T, atol=1e-8 * np.abs(W).max())
    np.testing.assert_allclose(C + L @ vc, problem.information(vc), atol=1e-9 * np.abs(W).max())


def test_state_sigma_matches_monte_carlo():
    """Issue 12 (b): the margin's sigma is the std of the model's state under its process noise."""
    rng = np.random.default_rng(5)
    n, m, H, N = 3, 2, 12, 4000
    A = rng.standard_normal((n, n))
    A *= 0.9 / np.max(np.abs(np.linalg.eigvals(A)))
    B = rng.standard_normal((n, m))
    sigma2 = 0.04
    spec = DesignSpec(H, -np.ones(m), np.ones(m), np.ones(m))
    prob = DesignProblem(A, B, sigma2, np.eye(n + m), rng.standard_normal(n), np.zeros(m), spec)
    u = rng.uniform(-1, 1, (H, m))
    x = np.tile(prob.x0, (N, 1))
    samples = [x]
    for t in range(H):
        x = x @ A.T + u[t] @ B.T + np.sqrt(sigma2) * rng.standard_normal((N, n))
        samples.append(x)
    std = np.array([s.std(axis=0) for s in samples])
    mean = np.array([s.mean(axis=0) for s in samples])
    sig = prob.state_sigma()
    # The sample std of N normal draws has relative std 1/sqrt(2N) (1.1 %); allow 5 of them.
    np.testing.assert_allclose(std[1:], sig[1:], rtol=5 / np.sqrt(2 * N))
    np.testing.assert_allclose(mean, prob.states(u.reshape(-1)), atol=5 * sig.max() / np.sqrt(N))


# -- LinearConstraints.violation -----------------------------------------------------------------------------------

# Found by mutation sample 13 (problem LinearConstraints.violation__mutmut_13).
def test_violation_counts_inputs_outside_the_box_on_either_side():
    # Box [-1, 1], slew limit 2 from 0: 1.5 then held keeps every slew row, so only the box
    # can report it: 0.5 above u_max; -1.25 is 0.25 below u_min.
    p = scalar_problem()
    assert p.constraints.violation(np.full(3, 1.5)) == pytest.approx(0.5)
    assert p.constraints.violation(np.full(3, -1.25)) == pytest.approx(0.25)
    assert p.constraints.violation(np.array([1.0, 1.0, 1.0])) == 0.0


# Found by mutation sample 12 (the first sampled run of design/).
@pytest.mark.parametrize("side", ["x_max", "x_min"])
def test_a_state_bound_on_one_side_only_is_enforced(side):
    # beta = 0: no margin. Full input (+1 or -1) from x0 = 0 gives x = 1, 1.5, 1.75 in size,
    # so against a bound of 0.5 the worst violation is 1.25 (at step 3).
    sign = 1.0 if side == "x_max" else -1.0
    p = scalar_problem(beta=0.0, **{side: np.array([0.5 * sign])})
    v = np.full(3, sign)
    np.testing.assert_allclose(p.states(v)[:, 0], sign * np.array([0.0, 1.0, 1.5, 1.75]))
    assert p.constraints.violation(v) == pytest.approx(1.25)
    assert p.constraints.violation(np.zeros(3)) == 0.0
    assert p.constraints.violation(-v) == 0.0  # the other side has no bound


# Found by mutation sample 12 (the first sampled run of design/).
def test_a_plan_with_nan_or_inf_is_never_feasible():
    """NaN compares False with every bound: the violation must not read as 0 (found by the
    mutation audit: a NaN plan passed as feasible, saved only by its NaN objective)."""
    p = scalar_problem(beta=0.0, x_max=np.array([0.5]))
    for bad in (np.nan, np.inf, -np.inf):
        v = np.zeros(3)
        v[1] = bad
        assert p.constraints.violation(v) == np.inf


# Found by mutation sample 12 (the first sampled run of design/).
def test_a_trim_return_with_tolerance_admits_the_whole_band():
    # x_3 = 0.25 u_0 + 0.5 u_1 + u_2 from x_0 = 0 must end within 0.2 of 0.
    p = scalar_problem(trim_return=(0,), trim_return_tol=np.array([0.2]))
    for u2, worst in [(-0.1, 0.0), (0.1, 0.0), (-0.2, 0.0), (0.3, 0.1), (-0.5, 0.3)]:
        assert p.constraints.violation(np.array([0.0, 0.0, u2])) == pytest.approx(worst, abs=1e-12)


# -- the constraint rows -------------------------------------------------------------------------------------------

# Found by mutation sample 12 (the first sampled run of design/).
def test_only_the_state_rows_are_lazy():
    # LinearConstraints.lazy marks the state-bound rows (and nothing else): slew and trim rows
    # are in every solve from the start.
    p = scalar_problem(beta=0.0, x_max=np.array([0.5]), x_min=np.array([-0.5]), trim_return=(0,),
                       trim_return_tol=np.array([0.2]))
    c = p.constraints
    state = np.array([lab.startswith("x0<=max") or lab.startswith("x0>=min") for lab in c.labels])
    assert state.any() and (~state).any()
    np.testing.assert_array_equal(c.lazy, state)
    # Full input reaches +-1, +-1.5, +-1.75 against +-0.5: every step's two rows, in order.
    assert [lab for lab, s in zip(c.labels, state) if s] == [
        f"x0{side} at step {t}" for t in (1, 2, 3) for side in ("<=max", ">=min")]


# Found by mutation sample 14 (problem DesignProblem._constraints__mutmut_53).
def test_every_constraint_row_has_a_label_naming_its_kind():
    p = scalar_problem(H=3, x_max=np.array([0.5]), beta=0.0)
    c = p.constraints
    assert len(c.labels) == c.b_ub.size
    assert c.labels[: 2 * p.nv] == ["slew"] * (2 * p.nv)


# Found by mutation sample 14 (problem DesignProblem._constraints__mutmut_249,
# DesignProblem._constraints__mutmut_262).
def test_a_terminal_input_hold_over_two_steps_holds_the_second_at_the_first():
    spec = DesignSpec(horizon=2, u_min=-np.ones(1), u_max=np.ones(1), delta_max=np.full(1, 2.0),
                      terminal_input_hold=True)
    p = DesignProblem(A1, B1, 0.01, np.eye(2), np.zeros(1), np.array([0.3]), spec)
    np.testing.assert_array_equal(p.constraints.A_eq, [[-1.0, 1.0]])
    np.testing.assert_array_equal(p.constraints.b_eq, [0.0])
    one = DesignProblem(A1, B1, 0.01, np.eye(2), np.zeros(1), np.array([0.3]),
                        DesignSpec(horizon=1, u_min=-np.ones(1), u_max=np.ones(1), delta_max=np.full(1, 2.0),
                                   terminal_input_hold=True))
    np.testing.assert_array_equal(one.constraints.A_eq, [[1.0]])
    np.testing.assert_array_equal(one.constraints.b_eq, [0.3])  # one step: the input before is the last applied


# Found by mutation sample 17 (problem DesignProblem._validate__mutmut_79, DesignProblem._validate__mutmut_116,
# DesignProblem._constraints__mutmut_208).
def test_a_trim_return_without_a_tolerance_is_exact():
    exact = make(H=3, trim_return=(0,), trim_return_tol=None, x_target=np.full(1, 0.25))
    zero = make(H=3, trim_return=(0,), trim_return_tol=np.zeros(1), x_target=np.full(1, 0.25))
    assert np.all(np.isfinite(exact.constraints.b_ub))
    np.testing.assert_array_equal(exact.constraints.b_ub, zero.constraints.b_ub)
    np.testing.assert_array_equal(exact.constraints.A_ub, zero.constraints.A_ub)


# Found by mutation sample 12 (the first sampled run of design/).
def test_bounds_narrower_than_the_margin_name_the_first_step_where_they_are():
    # sigma_1 = sqrt(0.01) = 0.1, sigma_2 = sqrt(0.01 * 1.25) = 0.1118: with beta = 1.96 the
    # margins are 0.196 and 0.2191, so bounds of +-0.2 first fail at step 2.
    with pytest.raises(InfeasibleDesign, match=re.escape(
            "state 0 bounds [-0.2, 0.2] are narrower than the uncertainty margin beta*sigma = 0.2191 at step 2")):
        scalar_problem(x_min=np.array([-0.2]), x_max=np.array([0.2]))


# -- the hold plan -------------------------------------------------------------------------------------------------

# Found by mutation sample 17 (problem DesignProblem.hold_plan__mutmut_4).
def test_the_hold_plan_ramps_a_last_input_outside_the_box_into_it_at_the_slew_limit():
    # Box [-1, 1], slew 1: from 2.5 the hold is 1.5 then 1.0; from -2.5, -1.5 then -1.0.
    for u_prev, hold in ((2.5, [1.5, 1.0]), (-2.5, [-1.5, -1.0]), (0.25, [0.25, 0.25])):
        np.testing.assert_array_equal(make(u_prev=(u_prev,)).hold_plan(), hold)


# -- inputs and validation -----------------------------------------------------------------------------------------

# Found by mutation sample 13 (problem DesignProblem.__init____mutmut_28, DesignProblem.__init____mutmut_34,
# DesignProblem._validate__mutmut_98).
def test_design_problem_takes_text_numbers_like_the_numbers():
    # Values read from a text config ("1", "0.5") convert like np.asarray(..., float).
    spec_kw = dict(trim_return=(0,), trim_return_tol=np.zeros(1))
    text = DesignProblem(A1, B1, 0.01, np.eye(2), ["1"], [["0.5"]],
                         scalar_spec(x_target=["0.25"], u_min=["-1"], u_max=["1"], **spec_kw))
    num = DesignProblem(A1, B1, 0.01, np.eye(2), np.ones(1), np.full(1, 0.5),
                        scalar_spec(x_target=np.full(1, 0.25), **spec_kw))
    v = np.array([0.5, -0.25])
    # x1 = 0.5 * 1 + 0.5 = 1, x2 = 0.5 * 1 - 0.25 = 0.25: the trim target exactly.
    np.testing.assert_array_equal(text.states(v)[:, 0], [1.0, 1.0, 0.25])
    np.testing.assert_array_equal(text.constraints.b_ub, num.constraints.b_ub)
    assert text.constraints.violation(v) == 0.0
    # u_prev given as a column holds like the flat one: into the box [-1, 1] at the slew limit.
    np.testing.assert_array_equal(text.hold_plan(), num.hold_plan())
    np.testing.assert_array_equal(text.u_prev, [0.5])


def _bad(**kw):
    args = dict(A=A1, B=B1, sigma2=0.01, W=np.eye(2), x0=(0.0,), u_prev=(0.0,))
    spec = {k: kw.pop(k) for k in list(kw) if k not in args}
    args.update(kw)
    return lambda: make(**args, **spec)


# Found by mutation sample 13 (problem DesignProblem._validate__mutmut_10, DesignProblem._validate__mutmut_18,
# DesignProblem._validate__mutmut_23).
@pytest.mark.parametrize("build, message", [
    (_bad(sigma2=0.0), r"^sigma2 must be positive and finite, got 0\.0$"),
    (_bad(A=np.eye(2)), r"^A is \(2, 2\), expected \(1, 1\)$"),
    (_bad(u_prev=(0.0, 1.0)), r"^u_prev has 2 values, expected 1$"),
    (_bad(delta_max=np.ones(2)), r"^delta_max has 2 values, expected 1$"),
    (_bad(A=np.array([[np.nan]])), r"^A contains NaN/inf$"),
    (_bad(B=np.array([[np.inf]])), r"^B contains NaN/inf$"),
    (_bad(W=np.diag([1.0, np.nan])), r"^W_past contains NaN/inf$"),
    (_bad(x_min=np.array([np.nan])), r"^x_min must hold 1 numbers \(\+-inf for no bound\), got \[nan\]$"),
    (_bad(x_max=np.array([1.0, 2.0])), r"^x_max must hold 1 numbers \(\+-inf for no bound\), got \[1\. 2\.\]$"),
    (_bad(beta=-1.0), r"^beta must be finite and >= 0, got -1\.0$"),
    (_bad(beta=np.inf), r"^beta must be finite and >= 0, got inf$"),
    (_bad(delta_max=np.array([-0.5])), r"^delta_max must be >= 0 \(0 holds the input\), got \[-0\.5\]$"),
    (_bad(u_min=np.ones(1), u_max=-np.ones(1)), r"^u_min > u_max: \[1\.\] > \[-1\.\]$"),
    (_bad(H=0), r"^horizon must be at least 1 step, got 0$"),
    (_bad(u_min=["10"], u_max=["9"]), r"^u_min > u_max: \[10\.\] > \[9\.\]$"),  # numbers, not text
])
def test_bad_problem_data_is_named_with_the_value_and_what_is_wrong(build, message):
    with pytest.raises(ValueError, match=message):
        build()


# Found by mutation sample 12 (the first sampled run of design/).
def test_a_w_past_of_the_wrong_size_is_named():
    with pytest.raises(ValueError, match=re.escape("W_past is (3, 3), expected (2, 2)")):
        DesignProblem(A1, B1, 0.01, np.eye(3), np.zeros(1), np.zeros(1), scalar_problem().spec)


# Found by mutation sample 14 (problem DesignProblem._validate__mutmut_80).
def test_a_trim_return_on_a_state_that_does_not_exist_is_named():
    spec = DesignSpec(horizon=3, u_min=-np.ones(1), u_max=np.ones(1), delta_max=np.ones(1), trim_return=(0, 5),
                      trim_return_tol=np.zeros(2), x_target=np.zeros(1))
    with pytest.raises(ValueError) as err:
        DesignProblem(A1, B1, 0.01, np.eye(2), np.zeros(1), np.zeros(1), spec)
    assert str(err.value) == "trim_return indices (0, 5) outside 0..0"
    one_past = dataclasses.replace(spec, trim_return=(0, 1))  # n = 1 state: index 1 is one past
    with pytest.raises(ValueError, match=r"^trim_return indices \(0, 1\) outside 0\.\.0$"):
        DesignProblem(A1, B1, 0.01, np.eye(2), np.zeros(1), np.zeros(1), one_past)


# Found by mutation sample 12 (the first sampled run of design/).
@pytest.mark.parametrize("tol, target", [(-0.1, None), (np.nan, None), (0.1, np.array([np.inf]))])
def test_a_trim_return_tolerance_must_be_a_number_at_least_zero(tol, target):
    with pytest.raises(ValueError, match="trim return needs finite tolerances >= 0 and a finite target"):
        scalar_problem(trim_return=(0,), trim_return_tol=np.array([tol]), x_target=target)
