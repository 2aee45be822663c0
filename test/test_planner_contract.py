"""Contracts of plan_inputs (design/planner.py) and DesignProblem (design/problem.py) that a
mutation-testing sample found unchecked: bad input gets a clear error, text numbers plan like
numbers, the invalid-input hold stays safe, and each planner starts and reports as promised.

Expected values are worked by hand on small systems (x_{t+1} = 0.5 x_t + u_t) or computed
independently of the code under test."""

import dataclasses
import json
import time

import numpy as np
import pytest
from test_design_contract import A1, B1, record_plan_ccp, scalar_problem, two_state_fit

from input_design_ros.design import ccp, planner
from input_design_ros.design.planner import FEASIBLE_TOL, PlanSettings, build_problem, plan_inputs
from input_design_ros.design.problem import DesignProblem, DesignSpec, LinearConstraints
from input_design_ros.identification import Scaling, SufficientStats
from input_design_ros.validity import QuadraticStats


def scalar_spec(H=2, **kw):
    base = dict(horizon=H, u_min=-np.ones(1), u_max=np.ones(1), delta_max=np.ones(1))
    return DesignSpec(**{**base, **kw})


def make(A=A1, B=B1, sigma2=0.01, W=None, x0=(0.0,), u_prev=(0.0,), **spec_kw):
    W = np.eye(2) if W is None else W
    return DesignProblem(A, B, sigma2, W, np.asarray(x0), np.asarray(u_prev), scalar_spec(**spec_kw))


def fit_with_inputs(m, seed=0, k=30):
    """A fit with m inputs (only its size matters where it is used: invalid data)."""
    rng = np.random.default_rng(seed)
    X, U = rng.standard_normal((2, k + 1)), rng.standard_normal((m, k))
    stats = SufficientStats.from_data(X, U)
    return stats.fit(), stats


# -- LinearConstraints.violation -------------------------------------------------------------

def test_violation_counts_inputs_outside_the_box_on_either_side():
    # Box [-1, 1], slew limit 2 from 0: 1.5 then held keeps every slew row, so only the box
    # can report it: 0.5 above u_max; -1.25 is 0.25 below u_min.
    p = scalar_problem()
    assert p.constraints.violation(np.full(3, 1.5)) == pytest.approx(0.5)
    assert p.constraints.violation(np.full(3, -1.25)) == pytest.approx(0.25)
    assert p.constraints.violation(np.array([1.0, 1.0, 1.0])) == 0.0


# -- DesignProblem: inputs and validation ----------------------------------------------------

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


def test_the_data_columns_are_each_step_s_state_and_input_whatever_the_plan_s_shape():
    # x0 = 2, u = 1, -1, 0.5: x = 2, 0.5*2 + 1 = 2, 0.5*2 - 1 = 0 (x3 = 0.5 is not a column).
    p = make(H=3, x0=(2.0,), delta_max=np.full(1, 2.0))
    expected = np.array([[2.0, 2.0, 0.0], [1.0, -1.0, 0.5]])
    v = np.array([1.0, -1.0, 0.5])
    for shape in ((3,), (3, 1), (1, 3)):
        np.testing.assert_allclose(p.z_new(v.reshape(shape)), expected)
    W = np.eye(2) + expected @ expected.T
    assert p.objective(v.reshape(3, 1)) == pytest.approx(0.01 * np.trace(np.linalg.inv(W)))


# -- build_problem: data-unit settings in normalised coordinates ------------------------------

def test_build_problem_normalises_every_setting_by_the_scaling():
    fit, stats, X, U = two_state_fit()
    sc = Scaling(np.array([1.0, -2.0]), np.array([2.0, 4.0]), np.array([0.5]), np.array([0.25]))
    s = PlanSettings(horizon_steps=3, u_min=np.array([-1.0]), u_max=np.array([1.5]), delta_max=np.array([0.5]),
                     dt=0.1, u_trim=np.array([0.75]), x_min=np.array([-9.0, -10.0]), x_max=np.array([9.0, 10.0]),
                     x_trim=np.array([3.0, 2.0]), trim_return=(1,), trim_return_tol=np.array([0.8]), beta=0.0)
    p = build_problem(fit, stats.ZZ, sc, np.array([2.0, 0.0]), np.array([0.5]), s)
    spec = p.spec
    np.testing.assert_allclose(spec.u_min, [(-1.0 - 0.5) / 0.25])
    np.testing.assert_allclose(spec.u_max, [(1.5 - 0.5) / 0.25])
    np.testing.assert_allclose(spec.delta_max, [0.5 / 0.25])
    np.testing.assert_allclose(spec.x_min, [(-9.0 - 1.0) / 2.0, (-10.0 + 2.0) / 4.0])
    np.testing.assert_allclose(spec.x_max, [(9.0 - 1.0) / 2.0, (10.0 + 2.0) / 4.0])
    np.testing.assert_allclose(spec.x_target, [(3.0 - 1.0) / 2.0, (2.0 + 2.0) / 4.0])
    np.testing.assert_allclose(spec.trim_return_tol, [0.8 / 4.0])
    np.testing.assert_allclose(spec.u_target, [(0.75 - 0.5) / 0.25])
    np.testing.assert_allclose(p.x0, [(2.0 - 1.0) / 2.0, (0.0 + 2.0) / 4.0])
    np.testing.assert_allclose(p.u_prev, [0.0])


def test_a_trim_return_ends_at_the_trim_state_not_at_zero():
    fit, stats, X, U = two_state_fit()
    s = PlanSettings(horizon_steps=6, u_min=-np.ones(1), u_max=np.ones(1), delta_max=np.ones(1), dt=0.1,
                     x_trim=np.array([0.3, 0.0]), trim_return=(0,), trim_return_tol=0.0)
    plan = plan_inputs("lp", fit, stats.ZZ, Scaling.identity(2, 1), np.zeros(2), np.zeros(1), s)
    assert plan.feasible and plan.status in ccp.USABLE
    x = np.zeros(2)  # the fit's own model, stepped independently
    for u in plan.u:
        x = fit.A @ x + fit.B @ u
    assert x[0] == pytest.approx(0.3, abs=1e-6)
    assert plan.x[-1, 0] == pytest.approx(0.3, abs=1e-6)


# -- text settings ----------------------------------------------------------------------------

TEXT = dict(u_min=["-1"], u_max=["1"], delta_max=["0.5"], u_trim=["0.2"], x_min=["-5", "-5"],
            x_max=["5", "5"], x_trim=["0", "0"])


def _numbers(d):
    return {k: np.array([float(s) for s in v]) for k, v in d.items()}


@pytest.mark.parametrize("method", ["lp", "prbs", "random", "multisine"])
def test_settings_given_as_text_plan_exactly_like_the_numbers(method):
    fit, stats, X, U = two_state_fit()
    base = dict(horizon_steps=5, dt=0.1, u_bounds_relative=True)
    text, num = PlanSettings(**base, **TEXT), PlanSettings(**base, **_numbers(TEXT))
    a = plan_inputs(method, fit, stats.ZZ, Scaling.identity(2, 1), X[:, -1], U[:, -1], text)
    b = plan_inputs(method, fit, stats.ZZ, Scaling.identity(2, 1), X[:, -1], U[:, -1], num)
    assert a.status == b.status != "invalid"
    np.testing.assert_array_equal(a.u, b.u)
    np.testing.assert_array_equal(a.x, b.x)
    assert np.all(a.u >= 0.2 - 1 - 1e-12) and np.all(a.u <= 0.2 + 1 + 1e-12)


def test_invalid_data_with_text_settings_hold_like_the_numbers():
    fit, stats, X, U = two_state_fit()
    base = dict(horizon_steps=4, dt=0.1, u_bounds_relative=True)
    x0 = ["nan", "0"]
    a = plan_inputs("sdp", fit, stats.ZZ, Scaling.identity(2, 1), x0, ["2"], PlanSettings(**base, **TEXT))
    b = plan_inputs("sdp", fit, stats.ZZ, Scaling.identity(2, 1), np.array([np.nan, 0.0]), np.array([2.0]),
                    PlanSettings(**base, **_numbers(TEXT)))
    assert a.status == b.status == "invalid"
    # 2 -> the box [-0.8, 1.2] at 0.5 a step: 1.5, 1.2, 1.2, 1.2
    np.testing.assert_allclose(a.u[:, 0], [1.5, 1.2, 1.2, 1.2])
    np.testing.assert_array_equal(a.u, b.u)
    np.testing.assert_array_equal(a.x, b.x)
    assert a.x.dtype == float


def test_the_hold_plan_ramps_a_last_input_outside_the_box_into_it_at_the_slew_limit():
    # Box [-1, 1], slew 1: from 2.5 the hold is 1.5 then 1.0; from -2.5, -1.5 then -1.0.
    for u_prev, hold in ((2.5, [1.5, 1.0]), (-2.5, [-1.5, -1.0]), (0.25, [0.25, 0.25])):
        np.testing.assert_array_equal(make(u_prev=(u_prev,)).hold_plan(), hold)


# -- the invalid-input safe hold ----------------------------------------------------------------

def _invalid(m, settings, u_prev, x0=None):
    fit, stats = fit_with_inputs(m)
    x0 = np.array([np.nan, 0.0]) if x0 is None else x0  # unusable data: no model-based plan
    return plan_inputs("lp", fit, stats.ZZ, Scaling.identity(2, m), x0, u_prev, settings)


def _assert_safe(plan, u_prev, delta, lo=None, hi=None):
    assert plan.status == "invalid" and not plan.feasible and plan.message
    assert np.all(np.isfinite(plan.u))
    steps = np.abs(np.diff(np.vstack([np.reshape(u_prev, (1, -1)), plan.u]), axis=0))
    assert np.all(steps <= np.asarray(delta) + 1e-12)
    if lo is not None:
        assert np.all(plan.u[-1] >= lo) and np.all(plan.u[-1] <= hi)


def test_a_scalar_box_holds_every_input_inside_it():
    s = PlanSettings(horizon_steps=4, u_min=np.array([1.0]), u_max=np.array([3.0]), delta_max=np.array([0.5]), dt=0.1)
    plan = _invalid(2, s, np.array([5.0, 0.0]))
    _assert_safe(plan, [5.0, 0.0], 0.5, 1.0, 3.0)
    np.testing.assert_allclose(plan.u, [[4.5, 0.5], [4.0, 1.0], [3.5, 1.0], [3.0, 1.0]])


def test_a_box_of_the_wrong_size_still_gets_a_safe_hold_of_the_last_input():
    s = PlanSettings(horizon_steps=3, u_min=np.array([1.0, 1.0]), u_max=np.array([3.0, 3.0]),
                     delta_max=np.array([0.5]), dt=0.1)
    plan = _invalid(3, s, np.array([5.0, 2.0, 0.0]))
    _assert_safe(plan, [5.0, 2.0, 0.0], 0.5)
    np.testing.assert_array_equal(plan.u, np.tile([5.0, 2.0, 0.0], (3, 1)))


def test_column_vectors_hold_like_flat_ones():
    s = PlanSettings(horizon_steps=3, u_min=np.array([1.0, -1.0]), u_max=np.array([3.0, 1.0]),
                     delta_max=np.array([0.5, 0.25]), dt=0.1)
    flat = _invalid(2, s, np.array([5.0, 2.0]))
    col = _invalid(2, dataclasses.replace(s, delta_max=np.array([[0.5], [0.25]])), np.array([[5.0], [2.0]]),
                   x0=np.array([[np.nan], [0.0]]))
    np.testing.assert_allclose(flat.u, [[4.5, 1.75], [4.0, 1.5], [3.5, 1.25]])
    np.testing.assert_array_equal(col.u, flat.u)
    np.testing.assert_array_equal(col.x, flat.x)  # x0 held for each step, (H + 1, n)
    assert flat.x.shape == (4, 2)
    assert col.status == "invalid"


def test_missing_values_hold_safely():
    s = PlanSettings(horizon_steps=3, u_min=np.array([1.0]), u_max=np.array([3.0]), delta_max=np.array([0.5]), dt=0.1)
    # No last input: the box centre; no slew limit: into the box at once; no x0: NaN states.
    np.testing.assert_array_equal(_invalid(1, s, [None]).u, np.full((3, 1), 2.0))
    no_delta = _invalid(1, dataclasses.replace(s, delta_max=[None]), np.array([5.0]), x0=np.zeros(2))
    assert no_delta.status == "invalid" and "delta_max" in no_delta.message
    np.testing.assert_array_equal(no_delta.u, np.full((3, 1), 3.0))
    plan = _invalid(1, s, np.array([2.0]), x0=[None, 1.0])
    assert plan.x.dtype == float and plan.x.shape == (4, 2)
    assert np.all(np.isnan(plan.x[:, 0])) and np.all(plan.x[:, 1] == 1.0)


def test_an_unbounded_box_without_a_last_input_holds_zero():
    s = PlanSettings(horizon_steps=3, u_min=np.array([-np.inf]), u_max=np.array([np.inf]),
                     delta_max=np.array([0.5]), dt=0.1)
    np.testing.assert_array_equal(_invalid(1, s, np.array([np.nan])).u, np.zeros((3, 1)))


@pytest.mark.parametrize("lo, hi, sign", [(1.0, np.inf, 1.0), (-np.inf, -1.0, -1.0)])
def test_a_half_open_box_keeps_its_finite_end(lo, hi, sign):
    # An infinite u_max (or u_min) is unusable settings, so the plan is 'invalid'; its hold
    # still keeps the finite end |u| >= 1: without a last input it holds that end, from 0 it
    # ramps out to it at the slew limit 0.5 (found by this test: it held 0, outside the box).
    s = PlanSettings(horizon_steps=3, u_min=np.array([lo]), u_max=np.array([hi]),
                     delta_max=np.array([0.5]), dt=0.1)
    plan = _invalid(1, s, np.array([np.nan]))
    _assert_safe(plan, plan.u[0], 0.5)
    np.testing.assert_array_equal(plan.u[:, 0], np.full(3, sign))
    plan = _invalid(1, s, np.zeros(1), x0=np.zeros(2))
    _assert_safe(plan, np.zeros(1), 0.5)
    assert ("u_max" if sign > 0 else "u_min") in plan.message
    np.testing.assert_array_equal(plan.u[:, 0], sign * np.array([0.5, 1.0, 1.0]))


def test_a_last_input_of_the_wrong_size_holds_the_box_centre():
    # u_prev with two values for one input: no last input to hold, so the box centre 2 of
    # [1, 3], and the message names what was wrong.
    s = PlanSettings(horizon_steps=3, u_min=np.array([1.0]), u_max=np.array([3.0]), delta_max=np.array([0.5]), dt=0.1)
    plan = _invalid(1, s, np.array([5.0, 0.0]), x0=np.zeros(2))
    assert plan.status == "invalid" and not plan.feasible
    assert plan.message == "ValueError: u_prev has 2 values, expected 1"
    np.testing.assert_array_equal(plan.u, np.full((3, 1), 2.0))


def test_a_fit_whose_sigma2_is_not_finite_is_an_invalid_plan_that_names_it():
    fit, stats, X, U = two_state_fit()
    bad = dataclasses.replace(fit, sigma2=float("nan"))
    with pytest.raises(ValueError, match=r"^sigma2 must be finite, got nan$"):
        build_problem(bad, stats.ZZ, Scaling.identity(2, 1), X[:, -1], U[:, -1], small_settings())
    plan = plan_inputs("lp", bad, stats.ZZ, Scaling.identity(2, 1), X[:, -1], U[:, -1], small_settings())
    assert (plan.status, plan.message) == ("invalid", "ValueError: sigma2 must be finite, got nan")


def test_the_invalid_plan_has_an_empty_history_like_any_plan_without_iterates():
    s = PlanSettings(horizon_steps=2, u_min=-np.ones(1), u_max=np.ones(1), delta_max=np.ones(1), dt=0.1)
    plan = _invalid(1, s, np.zeros(1))
    assert plan.history == [] and plan.iterations == 0
    assert json.loads(json.dumps(plan.to_dict(), default=str))["history"] == []


# -- starts, warm starts and the solver each method uses --------------------------------------

def small_settings(**kw):
    return PlanSettings(horizon_steps=6, u_min=-np.ones(1), u_max=np.ones(1), delta_max=np.full(1, 0.5),
                        dt=0.1, **kw)


def test_a_warm_start_is_used_and_the_plan_is_no_worse_than_it(monkeypatch):
    calls = record_plan_ccp(monkeypatch)
    fit, stats, X, U = two_state_fit()
    s = small_settings(starts=(), ccp_max_iters=2)
    # Frank-Wolfe never leaves its best start for a worse plan; the warm start is within the
    # box and the slew limit from u_prev = 0.2, so it is a start.
    warm = np.array([[0.5, 1.0, 0.5, 0.0, -0.5, -1.0]]).T
    u_prev = np.array([0.2])
    plan = plan_inputs("fw", fit, stats.ZZ, Scaling.identity(2, 1), X[:, -1], u_prev, s, warm_start=warm)
    assert plan.status in ccp.USABLE and "warm start" not in plan.message
    problem = build_problem(fit, stats.ZZ, Scaling.identity(2, 1), X[:, -1], u_prev, s)
    assert problem.constraints.violation(warm.reshape(-1)) == 0.0
    assert plan.objective <= problem.objective(warm.reshape(-1)) + 1e-12
    # It is the solver's start (the only one: no baseline starts), in normalised units.
    assert len(calls) == 1 and len(calls[0]["init"]) == 1
    np.testing.assert_array_equal(calls[0]["init"][0], warm.reshape(-1))


@pytest.mark.parametrize("sdp_init, first, n_starts", [("sinusoid", "sdp", 0), ("best", "sdp", 2), ("fw", "fw", 2)])
def test_the_reference_sdp_starts_from_the_sinusoid_alone_and_the_others_from_the_starts(
        sdp_init, first, n_starts, monkeypatch):
    fit, stats, X, U = two_state_fit()
    calls = []
    real = planner.plan_ccp

    def spy(problem, method, init=None, *a, **k):
        calls.append((method, list(init or [])))
        return real(problem, method, init, *a, **k)

    monkeypatch.setattr(planner, "plan_ccp", spy)
    s = small_settings(sdp_init=sdp_init, ccp_max_iters=1)
    plan = plan_inputs("sdp", fit, stats.ZZ, Scaling.identity(2, 1), X[:, -1], U[:, -1], s)
    assert plan.method == "sdp" and plan.status in ccp.USABLE
    assert calls[0][0] == first and len(calls[0][1]) == n_starts


@pytest.mark.parametrize("method, first, stages", [("sdp", "fw", ["fw"]), ("auto", "lp", ["lp"])])
def test_a_planner_whose_first_stage_runs_out_of_time_keeps_its_name(method, first, stages, monkeypatch):
    # The SDP's Frank-Wolfe start, auto's LP: out of time, that stage's best is the plan, under
    # the planner's own name, and no later stage runs.
    fit, stats, X, U = two_state_fit()
    real, methods = planner.plan_ccp, []

    def out_of_time(problem, stage, *a, **k):
        methods.append(stage)
        res = real(problem, stage, *a, **k)
        if stage == first:
            res.status = ccp.DEADLINE
        return res

    monkeypatch.setattr(planner, "plan_ccp", out_of_time)
    plan = plan_inputs(method, fit, stats.ZZ, Scaling.identity(2, 1), X[:, -1], U[:, -1], small_settings())
    assert (plan.method, plan.status) == (method, ccp.DEADLINE)
    assert methods == stages


def test_an_sdp_starts_where_its_frank_wolfe_start_ended(monkeypatch):
    # sdp_init "fw": Frank-Wolfe from the starts, then the SDP from Frank-Wolfe's plan alone,
    # so the plan's history begins at Frank-Wolfe's objective, below the best start's.
    fit, stats, X, U = two_state_fit()
    real, calls = planner.plan_ccp, []

    def spy(problem, method, init=None, *a, **k):
        res = real(problem, method, init, *a, **k)
        calls.append((method, [np.reshape(c, -1) for c in init], res))
        return res

    monkeypatch.setattr(planner, "plan_ccp", spy)
    settings = dataclasses.replace(small_settings(), horizon_steps=10)  # 6 steps: Frank-Wolfe keeps its start
    plan = plan_inputs("sdp", fit, stats.ZZ, Scaling.identity(2, 1), X[:, -1], U[:, -1], settings)
    (fw, _, start), (sdp, sdp_init, _) = calls
    assert (fw, sdp, plan.method) == ("fw", "sdp", "sdp")
    assert start.ok and start.objective < start.history[0]  # it moved off the best start
    assert len(sdp_init) == 1
    np.testing.assert_array_equal(sdp_init[0], start.u.reshape(-1))
    assert plan.history[0] == pytest.approx(start.objective, rel=1e-12)


def test_every_planner_reports_its_own_name():
    fit, stats, X, U = two_state_fit()
    for method in planner.PLANNERS:
        plan = plan_inputs(method, fit, stats.ZZ, Scaling.identity(2, 1), X[:, -1], U[:, -1],
                           small_settings(ccp_max_iters=1))
        assert plan.method == method


@pytest.mark.parametrize("lp_ok", [True, False])
def test_auto_starts_frank_wolfe_from_the_lp_plan_only_when_the_lp_worked(lp_ok, monkeypatch):
    fit, stats, X, U = two_state_fit()
    real, lp_plans, fw_starts = planner.plan_ccp, [], []

    def spy(problem, method, init=None, *a, **k):
        res = real(problem, method, init, *a, **k)
        if method == "lp":
            if not lp_ok:  # a failed LP's plan is no start (its u is the hold, or worse)
                res.status = "solver_error"
            lp_plans.append(res.u.copy())
        if method == "fw":
            fw_starts.append([np.reshape(c, -1) for c in init])
        return res

    monkeypatch.setattr(planner, "plan_ccp", spy)
    plan = plan_inputs("auto", fit, stats.ZZ, Scaling.identity(2, 1), X[:, -1], U[:, -1],
                       small_settings(ccp_max_iters=1))
    assert plan.method == "auto"
    (starts,), (lp_u,) = fw_starts, lp_plans
    assert len(starts) == 2 + lp_ok  # the two baseline starts, then the LP plan if it worked
    if lp_ok:
        np.testing.assert_array_equal(starts[-1], lp_u.reshape(-1))


# -- finalising: the feasibility tolerance, baselines' bookkeeping ----------------------------

@pytest.mark.parametrize("violation, feasible", [(FEASIBLE_TOL, True), (np.nextafter(FEASIBLE_TOL, 1.0), False)])
def test_a_plan_is_feasible_up_to_and_including_the_tolerance(violation, feasible, monkeypatch):
    fit, stats, X, U = two_state_fit()
    # The solver replaced by the hold, the violation by the value under test: only the final check is left.
    monkeypatch.setattr(planner, "_solve", lambda method, problem, *a: ccp.fallback(problem, method, "optimal", "", 0))
    monkeypatch.setattr(LinearConstraints, "violation", lambda self, v: float(violation))
    plan = plan_inputs("lp", fit, stats.ZZ, Scaling.identity(2, 1), X[:, -1], U[:, -1], small_settings())
    assert plan.feasible is feasible


@pytest.mark.parametrize("method", planner.BASELINES)
def test_a_baseline_runs_no_iterations_and_its_history_is_its_objective(method):
    fit, stats, X, U = two_state_fit()
    plan = plan_inputs(method, fit, stats.ZZ, Scaling.identity(2, 1), X[:, -1], U[:, -1], small_settings())
    assert plan.iterations == 0 and plan.history == [plan.objective]
    assert np.isfinite(plan.objective)


def test_the_fallback_keeps_a_relative_box_about_the_trim():
    # State bounds narrower than the margin: no plan can be built, the fallback holds 5.5,
    # which is inside the box 5 +- 1 (a box taken as relative twice would be 10 +- 1).
    fit, stats, X, U = two_state_fit()
    s = small_settings(u_trim=np.array([5.0]), u_bounds_relative=True, x_min=np.array([-1e-3, -10.0]),
                       x_max=np.array([1e-3, 10.0]))
    plan = plan_inputs("lp", fit, stats.ZZ, Scaling.identity(2, 1), np.zeros(2), np.array([5.5]), s)
    assert plan.status == "infeasible" and not plan.feasible
    np.testing.assert_array_equal(plan.u, np.full((6, 1), 5.5))


def test_a_validity_model_without_a_predictor_says_the_plan_is_unscaled():
    fit, stats, X, U = two_state_fit()
    plan = plan_inputs("lp", fit, stats.ZZ, Scaling.identity(2, 1), X[:, -1], U[:, -1],
                       small_settings(validity_model="quadratic", ccp_max_iters=1), sigma2_model=None)
    assert plan.amplitude == 1.0
    assert plan.message.endswith("validity_model: no sigma^2 predictor yet (too few samples or statistics "
                                 "not kept); the plan is unscaled")


def _sigma2_model(X, U):
    """The quadratic validity model of the data a fit came from (identity scaling)."""
    quad = QuadraticStats(X.shape[0], U.shape[0])
    quad.add_block(X[:, :-1], U, X[:, 1:])
    return quad.model(SufficientStats.from_data(X, U))


def test_a_validity_model_at_the_deadline_says_the_plan_is_unscaled():
    # deadline_s 0 has passed when the planner looks: the LP keeps its feasible start (a usable
    # plan), and choosing an amplitude would cost time the plan does not have.
    fit, stats, X, U = two_state_fit()
    model = _sigma2_model(X, U)
    settings = small_settings(validity_model="quadratic", deadline_s=0.0)
    plan = plan_inputs("lp", fit, stats.ZZ, Scaling.identity(2, 1), X[:, -1], U[:, -1], settings,
                       sigma2_model=model)
    assert plan.status == ccp.DEADLINE and plan.amplitude == 1.0
    assert plan.message.endswith("validity_model: deadline reached; the plan is unscaled")
    # With time, the same model does choose (and says nothing about the deadline).
    timed = plan_inputs("lp", fit, stats.ZZ, Scaling.identity(2, 1), X[:, -1], U[:, -1],
                        small_settings(validity_model="quadratic", ccp_max_iters=1), sigma2_model=model)
    assert "deadline" not in timed.message and np.isfinite(timed.predicted_sigma2)


def test_a_validity_model_chooses_among_the_settings_amplitudes_only():
    fit, stats, X, U = two_state_fit()
    model = _sigma2_model(X, U)
    for amplitudes in ((0.5,), (0.25,)):
        plan = plan_inputs("lp", fit, stats.ZZ, Scaling.identity(2, 1), X[:, -1], U[:, -1],
                           small_settings(validity_model="quadratic", ccp_max_iters=1,
                                          validity_amplitudes=amplitudes), sigma2_model=model)
        assert plan.amplitude == amplitudes[0], (amplitudes, plan.amplitude)


@pytest.mark.parametrize("method", ["multisine", "prbs", "random"])
def test_a_baseline_out_of_time_before_it_is_drawn_holds_and_keeps_its_name(method):
    fit, stats, X, U = two_state_fit()
    plan = plan_inputs(method, fit, stats.ZZ, Scaling.identity(2, 1), X[:, -1], U[:, -1],
                       small_settings(deadline_s=0.0))
    assert (plan.method, plan.status) == (method, ccp.DEADLINE)
    assert plan.message == "deadline before the baseline was drawn; holding the last input"
    np.testing.assert_array_equal(plan.u, np.full((6, 1), U[0, -1]))


def test_the_settings_tolerance_and_sdp_solver_reach_every_solver_call(monkeypatch):
    # ccp_tol stops every CCP stage (auto's LP and Frank-Wolfe, the SDP's Frank-Wolfe start and
    # the SDP); ccp_max_iters caps each but the SDP's Frank-Wolfe start (it runs to its own
    # cap); every stage starts from the baseline starts (auto's Frank-Wolfe also from the LP's
    # plan); sdp_solver picks the SDP step's solver.
    calls = record_plan_ccp(monkeypatch)
    fit, stats, X, U = two_state_fit()
    settings = small_settings(ccp_tol=3e-4, ccp_max_iters=2, sdp_solver="clarabel")
    for method in ("auto", "sdp", "lp"):
        plan_inputs(method, fit, stats.ZZ, Scaling.identity(2, 1), X[:, -1], U[:, -1], settings)
    assert [c["method"] for c in calls] == ["lp", "fw", "fw", "sdp", "lp"]
    assert all(c["tol"] == 3e-4 for c in calls), [c["tol"] for c in calls]
    assert [c["max_iters"] for c in calls] == [2, 2, None, 2, 2]
    assert [len(c["init"]) for c in calls] == [2, 3, 2, 1, 2]  # prbs and random; + the LP plan; FW's plan
    assert calls[-1]["sdp_solver"] == "clarabel"


def test_warm_up_returns_the_seconds_it_took():
    t0 = time.perf_counter()
    took = planner.warm_up("lp")
    assert 0.0 < took <= time.perf_counter() - t0


def test_a_solver_message_and_the_planners_notes_are_both_kept():
    # The deadline (deadline_s 0: already passed when the planner looks) stops the LP before its
    # first iteration, which it says; the warm start of the wrong shape is a note of the planner's.
    fit, stats, X, U = two_state_fit()
    plan = plan_inputs("lp", fit, stats.ZZ, Scaling.identity(2, 1), X[:, -1], U[:, -1],
                       small_settings(deadline_s=0.0), warm_start=np.zeros((3, 1)))
    assert plan.status == ccp.DEADLINE
    assert plan.message == ("deadline before the first iteration: the best feasible start; "
                            "warm start of shape (3, 1) ignored (expected (6, 1))")


def test_a_fallback_keeps_a_pinned_input_at_its_pinned_value():
    # State 0's bounds (+-1e-6) are narrower than the beta*sigma margin, so the problem cannot
    # be built and the fallback plans; an input pinned by u_min == u_max is a valid box, not an
    # inverted one, so the plan goes there (from the last input 0.2, one slew step) instead of
    # holding the last input outside it.
    fit, stats, X, U = two_state_fit()
    settings = PlanSettings(horizon_steps=4, u_min=np.array([0.5]), u_max=np.array([0.5]), delta_max=np.ones(1),
                            dt=0.1, x_min=np.array([-1e-6, -10.0]), x_max=np.array([1e-6, 10.0]))
    plan = plan_inputs("lp", fit, stats.ZZ, Scaling.identity(2, 1), np.zeros(2), np.array([0.2]), settings)
    assert plan.status == "infeasible" and plan.feasible is False
    assert "narrower than the uncertainty margin" in plan.message
    np.testing.assert_allclose(plan.u, 0.5)


def test_an_invalid_plan_is_not_feasible_and_says_false():
    fit, stats, X, U = two_state_fit()
    settings = PlanSettings(horizon_steps=3, u_min=-np.ones(1), u_max=np.ones(1), delta_max=np.ones(1), dt=0.1)
    plan = plan_inputs("sdp", fit, stats.ZZ, Scaling.identity(2, 1), np.array([np.nan, 0.0]), U[:, -1], settings)
    assert plan.status == "invalid"
    assert plan.feasible is False


def test_a_trim_return_on_a_state_that_does_not_exist_is_named():
    spec = DesignSpec(horizon=3, u_min=-np.ones(1), u_max=np.ones(1), delta_max=np.ones(1), trim_return=(0, 5),
                      trim_return_tol=np.zeros(2), x_target=np.zeros(1))
    with pytest.raises(ValueError) as err:
        DesignProblem(A1, B1, 0.01, np.eye(2), np.zeros(1), np.zeros(1), spec)
    assert str(err.value) == "trim_return indices (0, 5) outside 0..0"
    one_past = dataclasses.replace(spec, trim_return=(0, 1))  # n = 1 state: index 1 is one past
    with pytest.raises(ValueError, match=r"^trim_return indices \(0, 1\) outside 0\.\.0$"):
        DesignProblem(A1, B1, 0.01, np.eye(2), np.zeros(1), np.zeros(1), one_past)


def test_a_trim_return_without_a_tolerance_is_exact():
    exact = make(H=3, trim_return=(0,), trim_return_tol=None, x_target=np.full(1, 0.25))
    zero = make(H=3, trim_return=(0,), trim_return_tol=np.zeros(1), x_target=np.full(1, 0.25))
    assert np.all(np.isfinite(exact.constraints.b_ub))
    np.testing.assert_array_equal(exact.constraints.b_ub, zero.constraints.b_ub)
    np.testing.assert_array_equal(exact.constraints.A_ub, zero.constraints.A_ub)


def test_every_constraint_row_has_a_label_naming_its_kind():
    p = scalar_problem(H=3, x_max=np.array([0.5]), beta=0.0)
    c = p.constraints
    assert len(c.labels) == c.b_ub.size
    assert c.labels[: 2 * p.nv] == ["slew"] * (2 * p.nv)


def test_every_solver_and_baseline_call_of_a_plan_gets_its_deadline(monkeypatch):
    # deadline_s bounds the whole replan: each planner step (auto's LP and Frank-Wolfe), each
    # baseline start and a baseline plan are given the same absolute deadline.
    seen = []
    real_base = planner.baseline_inputs

    def base_spy(method, settings, u_prev, m, seed, deadline=None):
        seen.append(("baseline", method, deadline))
        return real_base(method, settings, u_prev, m, seed, deadline)

    calls = record_plan_ccp(monkeypatch)
    monkeypatch.setattr(planner, "baseline_inputs", base_spy)
    fit, stats, X, U = two_state_fit()
    settings = PlanSettings(horizon_steps=6, u_min=-np.ones(1), u_max=np.ones(1), delta_max=np.ones(1), dt=0.1,
                            deadline_s=3600.0)
    for method in ("auto", "multisine"):
        plan_inputs(method, fit, stats.ZZ, Scaling.identity(2, 1), X[:, -1], U[:, -1], settings)
    seen += [("ccp", c["method"], c["deadline"]) for c in calls]
    assert {(k, m) for k, m, _ in seen} >= {("ccp", "lp"), ("ccp", "fw"), ("baseline", "prbs"),
                                            ("baseline", "random"), ("baseline", "multisine")}
    assert all(d is not None and d > 0 for _, _, d in seen), seen


def test_a_multisine_plan_uses_the_whole_input_box():
    # The baseline's amplitude is half the box width about its centre: with a slew limit that
    # never binds, the multisine's peak deviation from the centre -0.5 of [-2, 1] is 1.5.
    fit, stats, X, U = two_state_fit()
    settings = PlanSettings(horizon_steps=60, u_min=np.array([-2.0]), u_max=np.array([1.0]), delta_max=np.full(1, 10.0),
                            dt=0.1)
    plan = plan_inputs("multisine", fit, stats.ZZ, Scaling.identity(2, 1), X[:, -1], np.array([-0.5]), settings)
    assert np.max(np.abs(plan.u + 0.5)) == pytest.approx(1.5, abs=1e-9)


def test_an_invalid_plan_carries_the_method_asked_for_and_the_time_it_took():
    fit, stats, X, U = two_state_fit()
    settings = PlanSettings(horizon_steps=3, u_min=-np.ones(1), u_max=np.ones(1), delta_max=np.ones(1), dt=0.1)
    t0 = time.perf_counter()
    plan = plan_inputs("lp", fit, stats.ZZ, Scaling.identity(2, 1), np.array([np.nan, 0.0]), U[:, -1], settings)
    assert (plan.status, plan.method) == ("invalid", "lp")
    assert 0.0 < plan.solve_time_s <= time.perf_counter() - t0


def test_a_slew_limit_of_the_wrong_size_still_gets_a_safe_hold_inside_the_box():
    # delta_max has 3 values for 2 inputs: no usable slew limit, so each input goes straight
    # into its box ([1, 3]: 5 -> 3, 2 stays) and is held there.
    s = PlanSettings(horizon_steps=3, u_min=np.array([1.0, 1.0]), u_max=np.array([3.0, 3.0]),
                     delta_max=np.array([0.5, 0.5, 0.5]), dt=0.1)
    plan = _invalid(2, s, np.array([5.0, 2.0]))
    assert plan.status == "invalid"
    np.testing.assert_array_equal(plan.u, np.tile([3.0, 2.0], (3, 1)))


def test_an_inverted_input_box_holds_the_last_input_even_above_the_box():
    # u_min 2 > u_max 1: no command is inside the box, so the only safe one is the last (1.5).
    fit, stats, X, U = two_state_fit()
    s = dataclasses.replace(small_settings(), u_min=np.array([2.0]), u_max=np.array([1.0]))
    for u_prev in (1.5, 0.3):
        plan = plan_inputs("lp", fit, stats.ZZ, Scaling.identity(2, 1), X[:, -1], np.array([u_prev]), s)
        assert plan.status == "infeasible" and not plan.feasible
        np.testing.assert_array_equal(plan.u, np.full((6, 1), u_prev))


def test_an_sdp_whose_frank_wolfe_start_fails_starts_from_the_baseline_starts(monkeypatch):
    calls = record_plan_ccp(monkeypatch)
    real = planner.plan_ccp

    def fw_fails(problem, method, *a, **k):
        res = real(problem, method, *a, **k)
        if method == "fw":
            res.status = ccp.SOLVER_ERROR
        return res

    monkeypatch.setattr(planner, "plan_ccp", fw_fails)
    fit, stats, X, U = two_state_fit()
    plan_inputs("sdp", fit, stats.ZZ, Scaling.identity(2, 1), X[:, -1], U[:, -1], small_settings())
    assert [c["method"] for c in calls] == ["fw", "sdp"]
    assert len(calls[1]["init"]) == 2  # prbs and random, not the failed start
    for a, b in zip(calls[1]["init"], calls[0]["init"]):
        np.testing.assert_array_equal(a, b)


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


def test_a_baseline_whose_state_bounds_cannot_be_kept_still_gets_the_deadline(monkeypatch):
    # Narrow state bounds make the problem unbuildable; a baseline is then flown as designed
    # without them, and its phase search is still bounded by the replan's deadline.
    seen = []
    real = planner._baseline_plan

    def spy(method, problem, settings, u_prev, m, scaling, deadline, t0):
        seen.append(deadline)
        return real(method, problem, settings, u_prev, m, scaling, deadline, t0)

    monkeypatch.setattr(planner, "_baseline_plan", spy)
    fit, stats, X, U = two_state_fit()
    settings = PlanSettings(horizon_steps=8, u_min=-np.ones(1), u_max=np.ones(1), delta_max=np.ones(1), dt=0.1,
                            x_min=np.array([-1e-6, -10.0]), x_max=np.array([1e-6, 10.0]), deadline_s=3600.0)
    plan = plan_inputs("multisine", fit, stats.ZZ, Scaling.identity(2, 1), np.zeros(2), U[:, -1], settings)
    assert plan.feasible is False and "state bounds cannot be kept" in plan.message
    assert len(seen) == 1 and seen[0] is not None and seen[0] > 0


@pytest.mark.parametrize("f_min, f_max, band", [(None, None, (1.0 / (40 * 0.1), 0.8 * 5.0)), (0.5, 2.0, (0.5, 2.0))])
def test_a_multisine_plan_uses_the_settings_band_or_the_default_one(f_min, f_max, band, monkeypatch):
    # f_min / f_max bound the multisine's band; unset, it runs from one period per horizon
    # (1 / (H dt) = 0.25 Hz) to 80 % of Nyquist (0.8 * 5 Hz at dt = 0.1 s).
    seen = []
    real = planner.baselines.orthogonal_multisine

    def spy(H, dt, m, amp, lo_f, hi_f, *args, **kw):
        seen.append((lo_f, hi_f))
        return real(H, dt, m, amp, lo_f, hi_f, *args, **kw)

    monkeypatch.setattr(planner.baselines, "orthogonal_multisine", spy)
    fit, stats, X, U = two_state_fit()
    settings = PlanSettings(horizon_steps=40, u_min=-np.ones(1), u_max=np.ones(1), delta_max=np.ones(1), dt=0.1,
                            f_min=f_min, f_max=f_max)
    plan = plan_inputs("multisine", fit, stats.ZZ, Scaling.identity(2, 1), X[:, -1], U[:, -1], settings)
    assert plan.status in ccp.USABLE
    assert seen == [pytest.approx(band)]


@pytest.mark.parametrize("method", ["multisine", "prbs", "random"])
def test_a_baseline_plan_reports_the_time_it_took(method):
    fit, stats, X, U = two_state_fit()
    t0 = time.perf_counter()
    plan = plan_inputs(method, fit, stats.ZZ, Scaling.identity(2, 1), X[:, -1], U[:, -1], small_settings())
    assert 0.0 < plan.solve_time_s <= time.perf_counter() - t0


def test_a_multisine_whose_phase_search_the_deadline_cuts_says_deadline(monkeypatch):
    # The clock is replaced: there is time to start the baseline, none once it is drawn.
    checks = []

    def past(deadline):
        checks.append(deadline)
        return len(checks) > 1  # the check before drawing: time left; every later one: none

    monkeypatch.setattr(planner, "past", past)
    fit, stats, X, U = two_state_fit()
    plan = plan_inputs("multisine", fit, stats.ZZ, Scaling.identity(2, 1), X[:, -1], U[:, -1],
                       small_settings(deadline_s=3600.0))
    assert plan.status == ccp.DEADLINE and len(checks) == 2
    assert np.all(np.abs(plan.u) <= 1.0) and np.isfinite(plan.objective)
