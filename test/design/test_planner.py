"""The data-unit entry point of design/planner.py: plan_inputs, PlanSettings, build_problem, the starts and
stages of each method, the safe holds and the deadline.

Bad input gets a clear error, text numbers plan like numbers, the invalid-input hold stays safe, and each
planner starts and reports as promised; the uncertainty margin is checked against Monte Carlo."""

import dataclasses
import json
import re
import time
import warnings

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from support.design_cases import (
    assert_within,
    check_limits,
    design_problem,
    plan_case,
    random_case,
    record_plan_ccp,
    true_objective,
    two_state_fit,
)
from support.hypothesis_settings import PLANS, seeds

from input_design_ros.design import ccp, planner, status
from input_design_ros.design.ccp import plan_ccp, sinusoid_start
from input_design_ros.design.planner import (
    FEASIBLE_TOL,
    METHODS,
    PLANNERS,
    PlanSettings,
    baseline_inputs,
    build_problem,
    plan_inputs,
)
from input_design_ros.design.problem import DesignProblem, DesignSpec, LinearConstraints
from input_design_ros.design.status import DEADLINE, USABLE
from input_design_ros.design.validity import QuadraticStats
from input_design_ros.identification.scaling import Scaling
from input_design_ros.identification.statistics import SufficientStats

# -- every plan within its box and slew limit from the last input --------------------------------------------------

@pytest.mark.parametrize("seed", range(8))
def test_every_plan_respects_input_and_slew_limits(seed):
    fit, stats, scaling, X, U, settings, _ = random_case(seed)
    for method in METHODS:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            plan = plan_inputs(method, fit, stats.ZZ, scaling, X[:, -1], U[:, -1], settings)
        check_limits(plan, settings, U[:, -1])
        assert plan.u.shape == (settings.horizon_steps, fit.m)
        assert plan.x.shape == (settings.horizon_steps + 1, fit.n)
        np.testing.assert_allclose(plan.x[0], X[:, -1])
        if method in PLANNERS:
            assert plan.status in ("optimal", "max_iters"), plan.message
            # Predicted states honour the beta-tightened bounds (the baselines need not).
            assert np.all(plan.x <= settings.x_max + 1e-6)
            assert np.all(plan.x >= settings.x_min - 1e-6)


@PLANS
@given(seed=seeds, n=st.integers(1, 3), m=st.integers(1, 2), H=st.integers(2, 10),
       method=st.sampled_from(["sdp", "lp", "fw", "random", "prbs", "multisine"]))
def test_every_plan_within_box_and_slew_from_last_input(seed, n, m, H, method):
    fit, W, scaling, x0, u_prev, s = plan_case(seed, n, m, H)
    lo, hi = s.input_box()
    if method == "multisine" and H < 2 * m + 1:
        # Too few harmonics below Nyquist for distinct frequencies per input (the default band
        # is empty at H = 2): a configuration error, said in the status; the plan is the safe hold.
        plan = plan_inputs(method, fit, W, scaling, x0, u_prev, s)
        assert plan.status == "invalid" and re.search("lengthen H|f_min", plan.message), plan.message
        assert_within(plan.u, u_prev, lo, hi, s.delta_max)
        return
    plan = plan_inputs(method, fit, W, scaling, x0, u_prev, s)
    assert plan.u.shape == (H, m)
    assert_within(plan.u, u_prev, lo, hi, s.delta_max)
    assert np.isfinite(plan.objective)


def test_the_final_limiter_leaves_planner_plans_alone():
    """Count how often _finalise's ramp_feasible changes a solver plan beyond 1e-6: never."""
    changed = []
    for seed in range(8):
        fit, stats, scaling, X, U, settings, _ = random_case(seed)
        for method in PLANNERS:
            plan = plan_inputs(method, fit, stats.ZZ, scaling, X[:, -1], U[:, -1], settings)
            span = float(np.max(np.asarray(settings.u_max) - np.asarray(settings.u_min)))
            if plan.limiter_change > 1e-6 * span:
                changed.append((seed, method, plan.limiter_change))
    assert changed == []


def test_every_planner_s_raw_output_meets_its_rows_and_reports_its_worst_stage(monkeypatch):
    """The SDP (after its Frank-Wolfe start) and auto (LP, then Frank-Wolfe) report the worst
    raw violation of their stages, each checked against the rows by the stage itself."""
    stages = []
    real = planner.plan_ccp

    def recording(*args, **kw):
        res = real(*args, **kw)
        stages.append(res.solver_violation)
        return res

    monkeypatch.setattr(planner, "plan_ccp", recording)
    for seed in range(3):
        problem, settings, _ = design_problem(seed, H=15)
        for method in ("sdp", "auto"):
            stages.clear()
            res = planner._solve(method, problem, [], settings, 0, None)
            assert len(stages) == 2 and res.ok, (method, res.status)
            assert res.solver_violation == max(stages) <= 1e-7, (method, res.solver_violation, stages)


def test_last_input_outside_the_box_ramps_in_at_the_slew_limit():
    fit, stats, scaling, X, U, settings, _ = random_case(9, state_bounds=False)
    lo, hi = settings.input_box()
    u_prev = hi + 3 * settings.delta_max  # e.g. the bounds were just tightened live
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        plan = plan_inputs("sdp", fit, stats.ZZ, scaling, X[:, -1], u_prev, settings)
    steps = np.abs(np.diff(np.vstack([u_prev, plan.u]), axis=0))
    assert np.all(steps <= settings.delta_max + 1e-12)
    assert np.all(plan.u[3:] <= hi + 1e-12)


# Found in review: a degenerate input that once raised out of plan_inputs.
def test_pinned_control_is_held():
    from input_design_ros.config import plan_settings

    fit, stats, scaling, X, U, settings, _ = random_case(14, state_bounds=False)
    m = fit.m
    lo, hi = -np.ones(m), np.ones(m)
    lo[0] = hi[0] = 0.0
    s = plan_settings({"dt": 0.1, "horizon_steps": 10, "u_min": lo.tolist(), "u_max": hi.tolist(),
                       "f_max_hz": 2.0}, [f"x{i}" for i in range(fit.n)], [f"u{j}" for j in range(m)])
    assert s.delta_max[0] == 0.0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        for method in ("sdp", "lp", "auto", "prbs", "multisine", "random"):
            plan = plan_inputs(method, fit, stats.ZZ, scaling, X[:, -1], np.zeros(m), s)
            np.testing.assert_array_equal(plan.u[:, 0], 0.0)


def test_validity_delta_max_slows_the_planners_and_leaves_the_baselines_alone():
    """validity_delta_max is the planners' own slew limit (the rate where the model holds); the
    baselines keep delta_max, and the config reads it per control."""
    from input_design_ros.config import plan_settings

    fit, stats, scaling, X, U, settings, _ = random_case(9, state_bounds=False)
    m = fit.m
    slow = 0.25 * np.asarray(settings.delta_max, float)
    tight = dataclasses.replace(settings, validity_delta_max=slow)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        for method in ("sdp", "lp", "auto"):
            plan = plan_inputs(method, fit, stats.ZZ, scaling, X[:, -1], U[:, -1], tight)
            assert plan.feasible
            steps = np.abs(np.diff(np.vstack([U[:, -1], plan.u]), axis=0))
            assert np.all(steps <= slow + 1e-12)
            free = plan_inputs(method, fit, stats.ZZ, scaling, X[:, -1], U[:, -1], settings)
            assert np.max(np.abs(np.diff(free.u, axis=0))) > np.max(slow) + 1e-9  # it did bind
        for method in ("multisine", "prbs"):
            np.testing.assert_array_equal(plan_inputs(method, fit, stats.ZZ, scaling, X[:, -1], U[:, -1], tight).u,
                                          plan_inputs(method, fit, stats.ZZ, scaling, X[:, -1], U[:, -1], settings).u)
    s = plan_settings({"dt": 0.1, "horizon_steps": 10, "u_min": [-1.0] * m, "u_max": [1.0] * m,
                       "f_max_hz": 2.0, "validity_delta_max": [0.05] * m},
                      [f"x{i}" for i in range(fit.n)], [f"u{j}" for j in range(m)])
    np.testing.assert_array_equal(s.validity_delta_max, 0.05)
    assert planner.planner_settings("sdp", s).delta_max.tolist() == [min(0.05, d) for d in s.delta_max]
    assert planner.planner_settings("multisine", s) is s
    with pytest.raises(ValueError, match="validity_delta_max"):
        plan_settings({"dt": 0.1, "horizon_steps": 10, "u_min": [-1.0] * m, "u_max": [1.0] * m,
                       "f_max_hz": 2.0, "validity_delta_max": [-1.0] * m},
                      [f"x{i}" for i in range(fit.n)], [f"u{j}" for j in range(m)])


# -- plans and their quality ---------------------------------------------------------------------------------------

def test_predicted_states_follow_the_model():
    fit, stats, scaling, X, U, settings, _ = random_case(11)
    plan = plan_inputs("lp", fit, stats.ZZ, scaling, X[:, -1], U[:, -1], settings)
    A, B = scaling.model_to_data(fit.A, fit.B)
    x = X[:, -1]
    for t, u in enumerate(plan.u):
        x = A @ x + B @ u
        np.testing.assert_allclose(plan.x[t + 1], x, rtol=1e-8, atol=1e-10)


def baseline_objectives(fit, stats, scaling, X, U, settings):
    return {b: plan_inputs(b, fit, stats.ZZ, scaling, X[:, -1], U[:, -1], settings).objective
            for b in ("multisine", "random", "prbs")}


@pytest.mark.slow  # 60 plans: ~1.2 s
def test_sdp_beats_every_baseline_on_random_stable_systems():
    """Measured over 12 random systems: the SDP (default and reference start) wins every time."""
    wins_default = wins_reference = 0
    cases = 12
    for seed in range(cases):
        fit, stats, scaling, X, U, settings, _ = random_case(100 + seed, H=25, state_bounds=False)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            base = baseline_objectives(fit, stats, scaling, X, U, settings)
            sdp = plan_inputs("sdp", fit, stats.ZZ, scaling, X[:, -1], U[:, -1], settings)
            ref = plan_inputs("sdp", fit, stats.ZZ, scaling, X[:, -1], U[:, -1],
                              dataclasses.replace(settings, sdp_init="sinusoid"))
        wins_default += sdp.objective < min(base.values())
        wins_reference += ref.objective < min(base.values())
    assert wins_default == cases
    assert wins_reference >= cases - 1


def test_auto_is_never_worse_than_its_starts_or_the_lp():
    for seed in range(10):
        fit, stats, scaling, X, U, settings, _ = random_case(200 + seed, state_bounds=False)
        args = (fit, stats.ZZ, scaling, X[:, -1], U[:, -1], settings)
        auto = plan_inputs("auto", *args).objective
        for other in ("lp", "random", "prbs"):
            assert auto <= plan_inputs(other, *args).objective * (1 + 1e-9)


def test_same_seed_same_plan():
    fit, stats, scaling, X, U, settings, _ = random_case(5)
    for method in ("sdp", "lp", "auto", "multisine", "random", "prbs"):
        a = plan_inputs(method, fit, stats.ZZ, scaling, X[:, -1], U[:, -1], settings)
        b = plan_inputs(method, fit, stats.ZZ, scaling, X[:, -1], U[:, -1], settings)
        np.testing.assert_array_equal(a.u, b.u)


def test_noise_free_data_still_plan():
    rng = np.random.default_rng(0)
    A, B = np.array([[0.9, 0.1], [0.0, 0.8]]), np.array([[0.0], [1.0]])
    X = np.zeros((2, 31))
    U = rng.uniform(-1, 1, (1, 30))
    for t in range(30):
        X[:, t + 1] = A @ X[:, t] + B @ U[:, t]
    scaling = Scaling.from_data(X, U)
    stats = SufficientStats.from_data(scaling.x(X), scaling.u(U))
    s = PlanSettings(10, -np.ones(1), np.ones(1), 0.5 * np.ones(1), 0.1)
    plan = plan_inputs("sdp", stats.fit(), stats.ZZ, scaling, X[:, -1], U[:, -1], s)
    assert plan.status in ("optimal", "max_iters") and np.isfinite(plan.objective)


def test_trim_return_and_terminal_hold():
    fit, stats, scaling, X, U, settings, _ = random_case(10, H=25, state_bounds=False)
    s = dataclasses.replace(settings, trim_return=(0,), trim_return_tol=0.01,
                            terminal_input_hold=True)
    for method in ("sdp", "lp", "auto"):
        plan = plan_inputs(method, fit, stats.ZZ, scaling, X[:, -1], U[:, -1], s)
        if plan.status == "infeasible":
            continue
        assert abs(plan.x[-1, 0]) <= 0.01 + 1e-6
        np.testing.assert_allclose(plan.u[-1], plan.u[-2], atol=1e-7)


# Found by mutation sample 13.
def test_a_trim_return_ends_at_the_trim_state_not_at_zero():
    fit, stats, X, U = two_state_fit()
    s = PlanSettings(horizon_steps=6, u_min=-np.ones(1), u_max=np.ones(1), delta_max=np.ones(1), dt=0.1,
                     x_trim=np.array([0.3, 0.0]), trim_return=(0,), trim_return_tol=0.0)
    plan = plan_inputs("lp", fit, stats.ZZ, Scaling.identity(2, 1), np.zeros(2), np.zeros(1), s)
    assert plan.feasible and plan.status in status.USABLE
    x = np.zeros(2)  # the fit's own model, stepped independently
    for u in plan.u:
        x = fit.A @ x + fit.B @ u
    assert x[0] == pytest.approx(0.3, abs=1e-6)
    assert plan.x[-1, 0] == pytest.approx(0.3, abs=1e-6)


def test_plans_keep_the_tightened_bounds_and_monte_carlo_mostly_keeps_the_raw_ones():
    """Predicted trajectories keep x_max - beta*sigma; flown with noise, a step breaks the raw
    bound at most as often as the one-sided normal tail at beta = 1.96 allows (2.5 %)."""
    fit, stats, scaling, X, U, settings, plant = random_case(4, H=20)
    tight = np.abs(X).max(axis=1) * 1.2
    settings = dataclasses.replace(settings, x_min=-tight, x_max=tight)
    plan = plan_inputs("sdp", fit, stats.ZZ, scaling, X[:, -1], U[:, -1], settings)
    assert plan.feasible
    problem = build_problem(fit, stats.ZZ, scaling, X[:, -1], U[:, -1], settings)
    margin = settings.beta * problem.state_sigma() * scaling.x_scale
    assert np.all(plan.x[1:] <= tight - margin[1:] + 1e-9 * tight)
    assert np.all(plan.x[1:] >= -tight + margin[1:] - 1e-9 * tight)
    # Monte Carlo of the identified model (normalised units) with its own sigma2.
    rng = np.random.default_rng(0)
    N = 4000
    xn = np.tile(scaling.x(X[:, -1]), (N, 1))
    un = scaling.u(plan.u.T).T
    worst = 0.0
    for t in range(settings.horizon_steps):
        xn = xn @ fit.A.T + un[t] @ fit.B.T + np.sqrt(fit.sigma2) * rng.standard_normal(xn.shape)
        xd = scaling.x_data(xn.T).T
        worst = max(worst, float(np.mean(xd > tight, axis=0).max()), float(np.mean(xd < -tight, axis=0).max()))
    assert worst <= 0.025 + 5 * np.sqrt(0.025 * 0.975 / N)


# -- settings in data units ----------------------------------------------------------------------------------------

# Found by mutation sample 13 (planner build_problem__mutmut_52, build_problem__mutmut_82).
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


# Found by mutation sample 12 (the first sampled run of design/).
def test_relative_input_bounds_are_about_the_trim():
    s = PlanSettings(horizon_steps=2, u_min=np.array([-1.0, -0.2]), u_max=np.array([2.0, 0.2]),
                     delta_max=np.ones(2), dt=0.1, u_bounds_relative=True, u_trim=np.array([0.5, 3.0]))
    lo, hi = s.input_box()
    np.testing.assert_array_equal(lo, [-0.5, 2.8])
    np.testing.assert_array_equal(hi, [2.5, 3.2])
    lo, hi = dataclasses.replace(s, u_trim=None).input_box()
    np.testing.assert_array_equal(lo, [-1.0, -0.2])
    np.testing.assert_array_equal(hi, [2.0, 0.2])


TEXT = dict(u_min=["-1"], u_max=["1"], delta_max=["0.5"], u_trim=["0.2"], x_min=["-5", "-5"],
            x_max=["5", "5"], x_trim=["0", "0"])


def _numbers(d):
    return {k: np.array([float(s) for s in v]) for k, v in d.items()}


# Found by mutation sample 13 (planner PlanSettings.input_box__mutmut_16, PlanSettings.input_box__mutmut_18).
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


def small_settings(**kw):
    return PlanSettings(horizon_steps=6, u_min=-np.ones(1), u_max=np.ones(1), delta_max=np.full(1, 0.5),
                        dt=0.1, **kw)


# Found by mutation sample 15 (planner build_problem__mutmut_89).
def test_a_fit_whose_sigma2_is_not_finite_is_an_invalid_plan_that_names_it():
    fit, stats, X, U = two_state_fit()
    bad = dataclasses.replace(fit, sigma2=float("nan"))
    with pytest.raises(ValueError, match=r"^sigma2 must be finite, got nan$"):
        build_problem(bad, stats.ZZ, Scaling.identity(2, 1), X[:, -1], U[:, -1], small_settings())
    plan = plan_inputs("lp", bad, stats.ZZ, Scaling.identity(2, 1), X[:, -1], U[:, -1], small_settings())
    assert (plan.status, plan.message) == ("invalid", "ValueError: sigma2 must be finite, got nan")


# -- starts, warm starts and the stages of each method -------------------------------------------------------------

# Found by mutation sample 12 (the first sampled run of design/).
def test_warm_up_plans_with_the_method_it_is_given(monkeypatch):
    # The warm-up is there to run the solvers once; an invalid or fallback plan would not.
    seen = []
    real = planner.plan_inputs

    def recording(method, fit, W_past, scaling, x0, u_prev, settings, **kw):
        plan = real(method, fit, W_past, scaling, x0, u_prev, settings, **kw)
        seen.append((method, plan, settings))
        return plan

    monkeypatch.setattr(planner, "plan_inputs", recording)
    assert planner.warm_up("sdp", starts=("prbs",)) > 0
    (method, plan, settings), = seen
    assert method == "sdp" and settings.starts == ("prbs",)
    assert plan.status in USABLE and plan.feasible and np.isfinite(plan.objective)
    assert plan.u.shape == (4, 1) and np.all(np.abs(plan.u) <= 1.0)


# Found by mutation sample 16 (planner _baseline_plan__mutmut_57, warm_up__mutmut_74).
def test_warm_up_returns_the_seconds_it_took():
    t0 = time.perf_counter()
    took = planner.warm_up("lp")
    assert 0.0 < took <= time.perf_counter() - t0


# Found by mutation sample 13 (planner _plan__mutmut_112, _plan__mutmut_117, _plan__mutmut_118).
def test_a_warm_start_is_used_and_the_plan_is_no_worse_than_it(monkeypatch):
    calls = record_plan_ccp(monkeypatch)
    fit, stats, X, U = two_state_fit()
    s = small_settings(starts=(), ccp_max_iters=2)
    # Frank-Wolfe never leaves its best start for a worse plan; the warm start is within the
    # box and the slew limit from u_prev = 0.2, so it is a start.
    warm = np.array([[0.5, 1.0, 0.5, 0.0, -0.5, -1.0]]).T
    u_prev = np.array([0.2])
    plan = plan_inputs("fw", fit, stats.ZZ, Scaling.identity(2, 1), X[:, -1], u_prev, s, warm_start=warm)
    assert plan.status in status.USABLE and "warm start" not in plan.message
    problem = build_problem(fit, stats.ZZ, Scaling.identity(2, 1), X[:, -1], u_prev, s)
    assert problem.constraints.violation(warm.reshape(-1)) == 0.0
    assert plan.objective <= problem.objective(warm.reshape(-1)) + 1e-12
    # It is the solver's start (the only one: no baseline starts), in normalised units.
    assert len(calls) == 1 and len(calls[0]["init"]) == 1
    np.testing.assert_array_equal(calls[0]["init"][0], warm.reshape(-1))


# Found in review: a degenerate input that once raised out of plan_inputs.
def test_wrong_warm_start_is_ignored_and_said():
    fit, stats, scaling, X, U, settings, _ = random_case(15, state_bounds=False)
    plan = plan_inputs("lp", fit, stats.ZZ, scaling, X[:, -1], U[:, -1], settings,
                       warm_start=np.zeros((3, 1)))
    assert plan.status in ("optimal", "max_iters")
    assert "warm start" in plan.message


# Found by mutation sample 12 (the first sampled run of design/).
def test_a_wrong_warm_start_is_the_whole_message_when_the_planner_has_none():
    fit, stats, X, U = two_state_fit()
    settings = PlanSettings(horizon_steps=6, u_min=-np.ones(1), u_max=np.ones(1), delta_max=np.ones(1), dt=0.1)
    plan = plan_inputs("lp", fit, stats.ZZ, Scaling.identity(2, 1), X[:, -1], U[:, -1], settings,
                       warm_start=np.zeros((3, 1)))
    assert plan.status in USABLE
    assert plan.message == "warm start of shape (3, 1) ignored (expected (6, 1))"


# Found by mutation sample 15 (planner _plan__mutmut_187).
def test_a_solver_message_and_the_planners_notes_are_both_kept():
    # The deadline (deadline_s 0: already passed when the planner looks) stops the LP before its
    # first iteration, which it says; the warm start of the wrong shape is a note of the planner's.
    fit, stats, X, U = two_state_fit()
    plan = plan_inputs("lp", fit, stats.ZZ, Scaling.identity(2, 1), X[:, -1], U[:, -1],
                       small_settings(deadline_s=0.0), warm_start=np.zeros((3, 1)))
    assert plan.status == status.DEADLINE
    assert plan.message == ("deadline before the first iteration: the best feasible start; "
                            "warm start of shape (3, 1) ignored (expected (6, 1))")


# Found by mutation sample 13 (planner _plan__mutmut_112, _plan__mutmut_117, _plan__mutmut_118).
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
    assert plan.method == "sdp" and plan.status in status.USABLE
    assert calls[0][0] == first and len(calls[0][1]) == n_starts


# Found by mutation sample 15 (planner _solve__mutmut_67).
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


# Found by mutation sample 18 (planner _solve__mutmut_68).
def test_an_sdp_whose_frank_wolfe_start_fails_starts_from_the_baseline_starts(monkeypatch):
    calls = record_plan_ccp(monkeypatch)
    real = planner.plan_ccp

    def fw_fails(problem, method, *a, **k):
        res = real(problem, method, *a, **k)
        if method == "fw":
            res.status = status.SOLVER_ERROR
        return res

    monkeypatch.setattr(planner, "plan_ccp", fw_fails)
    fit, stats, X, U = two_state_fit()
    plan_inputs("sdp", fit, stats.ZZ, Scaling.identity(2, 1), X[:, -1], U[:, -1], small_settings())
    assert [c["method"] for c in calls] == ["fw", "sdp"]
    assert len(calls[1]["init"]) == 2  # prbs and random, not the failed start
    for a, b in zip(calls[1]["init"], calls[0]["init"]):
        np.testing.assert_array_equal(a, b)


# Found by mutation sample 13 (planner _auto__mutmut_26, _auto__mutmut_47).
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


# Found by mutation sample 13 (planner _auto__mutmut_26, _auto__mutmut_47).
def test_every_planner_reports_its_own_name():
    fit, stats, X, U = two_state_fit()
    for method in planner.PLANNERS:
        plan = plan_inputs(method, fit, stats.ZZ, Scaling.identity(2, 1), X[:, -1], U[:, -1],
                           small_settings(ccp_max_iters=1))
        assert plan.method == method


# Found by mutation sample 12 (the first sampled run of design/).
def test_the_iteration_cap_reaches_the_sdp_after_frank_wolfe():
    # A tolerance nothing meets: the SDP polish runs to its cap, the configured one.
    fit, stats, scaling, X, U, settings, _ = random_case(0)
    s = dataclasses.replace(settings, ccp_max_iters=2, ccp_tol=1e-12)
    plan = plan_inputs("sdp", fit, stats.ZZ, scaling, X[:, -1], U[:, -1], s)
    assert plan.status == "max_iters" and plan.iterations == 2 and len(plan.history) == 3


# Found by mutation sample 12 (the first sampled run of design/).
def test_the_settings_seed_reaches_every_solver_call(monkeypatch):
    # The seed makes a plan reproducible and lets a user ask for another random start; every
    # plan_ccp call of a planner (Frank-Wolfe, then the SDP from it; the LP) gets it.
    calls = record_plan_ccp(monkeypatch)
    fit, stats, X, U = two_state_fit()
    for method in ("sdp", "lp", "auto"):
        settings = PlanSettings(horizon_steps=6, u_min=-np.ones(1), u_max=np.ones(1),
                                delta_max=np.ones(1), dt=0.1, seed=17)
        plan_inputs(method, fit, stats.ZZ, Scaling.identity(2, 1), X[:, -1], U[:, -1], settings)
    seen = [(c["method"], c["seed"]) for c in calls]
    assert [m for m, _ in seen] == ["fw", "sdp", "lp", "lp", "fw"]
    assert all(seed == 17 for _, seed in seen), seen


# Found by mutation sample 16 (planner _solve__mutmut_8, _auto__mutmut_42).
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


# -- baselines through the planner ---------------------------------------------------------------------------------

# Found by mutation sample 12 (the first sampled run of design/).
def test_the_multisine_band_starts_at_one_over_the_horizon_by_default():
    # README: f_min defaults to 1 / horizon. With dt = 2 s a default of dt / H (or anything
    # other than 1 / (H dt)) leaves out the lowest harmonics.
    H, dt = 30, 2.0
    s = PlanSettings(horizon_steps=H, u_min=-np.ones(2), u_max=np.ones(2), delta_max=np.ones(2), dt=dt)
    default = planner.baseline_inputs("multisine", s, np.zeros(2), 2, seed=1)
    explicit = planner.baseline_inputs("multisine", dataclasses.replace(s, f_min=1.0 / (H * dt)),
                                       np.zeros(2), 2, seed=1)
    np.testing.assert_array_equal(default, explicit)
    # ... and ends at 0.8 x Nyquist.
    top = planner.baseline_inputs("multisine", dataclasses.replace(s, f_max=0.8 * 0.5 / dt), np.zeros(2), 2, seed=1)
    np.testing.assert_array_equal(default, top)
    higher = planner.baseline_inputs("multisine", dataclasses.replace(s, f_min=3.0 / (H * dt)),
                                     np.zeros(2), 2, seed=1)
    assert np.max(np.abs(default - higher)) > 0.1


# Found by mutation sample 16 (planner baseline_inputs__mutmut_21).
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
    assert plan.status in status.USABLE
    assert seen == [pytest.approx(band)]


# Found by mutation sample 14 (planner baseline_inputs__mutmut_34).
def test_a_multisine_plan_uses_the_whole_input_box():
    # The baseline's amplitude is half the box width about its centre: with a slew limit that
    # never binds, the multisine's peak deviation from the centre -0.5 of [-2, 1] is 1.5.
    fit, stats, X, U = two_state_fit()
    settings = PlanSettings(horizon_steps=60, u_min=np.array([-2.0]), u_max=np.array([1.0]), delta_max=np.full(1, 10.0),
                            dt=0.1)
    plan = plan_inputs("multisine", fit, stats.ZZ, Scaling.identity(2, 1), X[:, -1], np.array([-0.5]), settings)
    assert np.max(np.abs(plan.u + 0.5)) == pytest.approx(1.5, abs=1e-9)


# Found by mutation sample 13 (planner _baseline_plan__mutmut_58, _baseline_plan__mutmut_65).
@pytest.mark.parametrize("method", planner.BASELINES)
def test_a_baseline_runs_no_iterations_and_its_history_is_its_objective(method):
    fit, stats, X, U = two_state_fit()
    plan = plan_inputs(method, fit, stats.ZZ, Scaling.identity(2, 1), X[:, -1], U[:, -1], small_settings())
    assert plan.iterations == 0 and plan.history == [plan.objective]
    assert np.isfinite(plan.objective)


# Found by mutation sample 16 (planner _baseline_plan__mutmut_57, warm_up__mutmut_74).
@pytest.mark.parametrize("method", ["multisine", "prbs", "random"])
def test_a_baseline_plan_reports_the_time_it_took(method):
    fit, stats, X, U = two_state_fit()
    t0 = time.perf_counter()
    plan = plan_inputs(method, fit, stats.ZZ, Scaling.identity(2, 1), X[:, -1], U[:, -1], small_settings())
    assert 0.0 < plan.solve_time_s <= time.perf_counter() - t0


def test_a_baseline_is_flown_as_designed_when_the_state_margin_leaves_no_room():
    # A baseline does not use the model: bounds narrower than the planners' margin must not
    # turn it into a hold (experiments then compared every method on the same hold).
    fit, stats, scaling, X, U, settings, _ = random_case(8)
    x0 = X[:, -1]
    narrow = dataclasses.replace(settings, x_min=x0 - 1e-9, x_max=x0 + 1e-9)
    for method in ("multisine", "random", "prbs"):
        free = plan_inputs(method, fit, stats.ZZ, scaling, x0, U[:, -1], settings)
        plan = plan_inputs(method, fit, stats.ZZ, scaling, x0, U[:, -1], narrow)
        np.testing.assert_allclose(plan.u, free.u)
        assert not plan.feasible and "cannot be kept" in plan.message
        check_limits(plan, narrow, U[:, -1])


# Found by mutation sample 12 (the first sampled run of design/).
def test_a_baseline_that_breaks_a_state_bound_says_by_how_much():
    fit, stats, X, U = two_state_fit()
    # Bounds the data's own states break: the PRBS (full +-1 steps) runs through them.
    settings = PlanSettings(horizon_steps=20, u_min=-np.ones(1), u_max=np.ones(1), delta_max=2 * np.ones(1),
                            dt=0.1, x_min=np.array([-0.5, -5.0]), x_max=np.array([0.5, 5.0]), beta=0.0)
    plan = plan_inputs("prbs", fit, stats.ZZ, Scaling.identity(2, 1), X[:, -1], U[:, -1], settings)
    assert not plan.feasible
    assert np.max(np.abs(plan.x[:, 0])) > 0.5
    m = re.fullmatch(r"breaks a state/terminal constraint by (\S+) \(normalised\)", plan.message)
    assert m and float(m.group(1)) == pytest.approx(np.max(np.abs(plan.x[1:, 0])) - 0.5, rel=1e-2)


# -- finalising: feasibility and the plan's record -----------------------------------------------------------------

# Found by mutation sample 13 (planner _finalise__mutmut_52).
@pytest.mark.parametrize("violation, feasible", [(FEASIBLE_TOL, True), (np.nextafter(FEASIBLE_TOL, 1.0), False)])
def test_a_plan_is_feasible_up_to_and_including_the_tolerance(violation, feasible, monkeypatch):
    fit, stats, X, U = two_state_fit()
    # The solver replaced by the hold, the violation by the value under test: only the final check is left.
    monkeypatch.setattr(planner, "_solve", lambda method, problem, *a: ccp.fallback(problem, method, "optimal", "", 0))
    monkeypatch.setattr(LinearConstraints, "violation", lambda self, v: float(violation))
    plan = plan_inputs("lp", fit, stats.ZZ, Scaling.identity(2, 1), X[:, -1], U[:, -1], small_settings())
    assert plan.feasible is feasible


# Found by mutation sample 12 (the first sampled run of design/).
def test_plans_that_cannot_be_kept_say_feasible_false_not_none():
    fit, stats, X, U = two_state_fit()
    box = dict(u_min=-np.ones(1), u_max=np.ones(1), delta_max=np.ones(1), dt=0.1, beta=1.96)
    # Bounds narrower than the margin: the baseline is flown as designed, the planner holds.
    narrow = PlanSettings(horizon_steps=6, x_min=np.array([-1e-3, -10.0]), x_max=np.array([1e-3, 10.0]), **box)
    for method in ("prbs", "lp"):
        plan = plan_inputs(method, fit, stats.ZZ, Scaling.identity(2, 1), X[:, -1], U[:, -1], narrow)
        assert plan.feasible is False and plan.to_dict()["feasible"] is False
        assert plan.method == method


# Found by mutation sample 12 (the first sampled run of design/).
def test_plan_to_dict_holds_every_field_under_its_own_name():
    fit, stats, X, U = two_state_fit()
    settings = PlanSettings(horizon_steps=5, u_min=-np.ones(1), u_max=np.ones(1), delta_max=np.ones(1), dt=0.1)
    plan = plan_inputs("prbs", fit, stats.ZZ, Scaling.identity(2, 1), X[:, -1], U[:, -1], settings)
    d = plan.to_dict()
    assert set(d) == {f.name for f in dataclasses.fields(plan)}
    for f in dataclasses.fields(plan):
        value = getattr(plan, f.name)
        # assert_equal counts NaN equal to NaN (a figure that does not apply, e.g. no sigma^2 prediction)
        np.testing.assert_equal(d[f.name], value.tolist() if isinstance(value, np.ndarray) else value)
    json.dumps(d)


# -- the validity model's notes ------------------------------------------------------------------------------------

# Found by mutation sample 13 (planner _plan__mutmut_112, _plan__mutmut_117, _plan__mutmut_118).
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


# Found by mutation sample 16 (planner _plan__mutmut_164).
def test_a_validity_model_at_the_deadline_says_the_plan_is_unscaled():
    # deadline_s 0 has passed when the planner looks: the LP keeps its feasible start (a usable
    # plan), and choosing an amplitude would cost time the plan does not have.
    fit, stats, X, U = two_state_fit()
    model = _sigma2_model(X, U)
    settings = small_settings(validity_model="quadratic", deadline_s=0.0)
    plan = plan_inputs("lp", fit, stats.ZZ, Scaling.identity(2, 1), X[:, -1], U[:, -1], settings,
                       sigma2_model=model)
    assert plan.status == status.DEADLINE and plan.amplitude == 1.0
    assert plan.message.endswith("validity_model: deadline reached; the plan is unscaled")
    # With time, the same model does choose (and says nothing about the deadline).
    timed = plan_inputs("lp", fit, stats.ZZ, Scaling.identity(2, 1), X[:, -1], U[:, -1],
                        small_settings(validity_model="quadratic", ccp_max_iters=1), sigma2_model=model)
    assert "deadline" not in timed.message and np.isfinite(timed.predicted_sigma2)


# Found by mutation sample 17 (planner _auto__mutmut_43, _plan__mutmut_176).
def test_a_validity_model_chooses_among_the_settings_amplitudes_only(monkeypatch):
    # every amplitude choice (the plan's, the best start's) gets the settings' list, and the
    # plan's amplitude is one of them, 1 (as designed) or 0 (held: design/holding.py)
    from input_design_ros.design import planner as P

    seen = []
    real = P.choose_amplitude

    def recording(problem, v, model, amplitudes, *args, **kw):
        seen.append(tuple(amplitudes))
        return real(problem, v, model, amplitudes, *args, **kw)

    monkeypatch.setattr(P, "choose_amplitude", recording)
    fit, stats, X, U = two_state_fit()
    model = _sigma2_model(X, U)
    for amplitudes in ((0.5,), (0.25,)):
        seen.clear()
        plan = plan_inputs("sdp", fit, stats.ZZ, Scaling.identity(2, 1), X[:, -1], U[:, -1],
                           small_settings(validity_model="quadratic", ccp_max_iters=1, sdp_init="sinusoid",
                                          validity_amplitudes=amplitudes), sigma2_model=model)
        assert seen and set(seen) == {amplitudes}
        assert plan.amplitude in (1.0, amplitudes[0], 0.0), (amplitudes, plan.amplitude)


# -- infeasible problems: the fallback plan ------------------------------------------------------------------------

def test_infeasible_state_bounds_give_a_safe_plan_not_an_exception():
    fit, stats, scaling, X, U, settings, _ = random_case(7)
    x0 = X[:, -1]
    # The state is already far outside its box: no plan can satisfy the bounds.
    bad = dataclasses.replace(settings, x_min=x0 + 10.0, x_max=x0 + 11.0)
    for method in ("sdp", "lp", "fw", "auto"):
        plan = plan_inputs(method, fit, stats.ZZ, scaling, x0, U[:, -1], bad)
        assert plan.status == "infeasible"
        assert plan.message
        check_limits(plan, bad, U[:, -1])
        # The fallback holds the last input (already inside the box here).
        np.testing.assert_allclose(plan.u, np.tile(np.clip(U[:, -1], *bad.input_box()), (bad.horizon_steps, 1)))


def test_bounds_narrower_than_the_uncertainty_margin_are_reported():
    fit, stats, scaling, X, U, settings, _ = random_case(8)
    x0 = X[:, -1]
    narrow = dataclasses.replace(settings, x_min=x0 - 1e-9, x_max=x0 + 1e-9)
    plan = plan_inputs("sdp", fit, stats.ZZ, scaling, x0, U[:, -1], narrow)
    assert plan.status == "infeasible" and "margin" in plan.message


# Found by mutation sample 12 (the first sampled run of design/).
def test_a_fallback_that_breaks_the_state_bounds_is_not_feasible():
    # x_0 = 3 is already above x_max = 1 and x_1 >= 0.9 * 3 - 1: no plan keeps the bound.
    fit, stats, X, U = two_state_fit()
    settings = PlanSettings(horizon_steps=4, u_min=-np.ones(1), u_max=np.ones(1), delta_max=np.ones(1),
                            dt=0.1, x_min=np.array([-1.0, -10.0]), x_max=np.array([1.0, 10.0]), beta=0.0)
    plan = plan_inputs("lp", fit, stats.ZZ, Scaling.identity(2, 1), np.array([3.0, 0.0]), U[:, -1], settings)
    assert plan.status == "infeasible" and not plan.feasible
    assert np.max(plan.x[1:, 0]) > 1.0


# Found by mutation sample 14 (planner _fallback_plan__mutmut_3).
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


# Found by mutation sample 13 (planner _fallback_plan__mutmut_17).
def test_the_fallback_keeps_a_relative_box_about_the_trim():
    # State bounds narrower than the margin: no plan can be built, the fallback holds 5.5,
    # which is inside the box 5 +- 1 (a box taken as relative twice would be 10 +- 1).
    fit, stats, X, U = two_state_fit()
    s = small_settings(u_trim=np.array([5.0]), u_bounds_relative=True, x_min=np.array([-1e-3, -10.0]),
                       x_max=np.array([1e-3, 10.0]))
    plan = plan_inputs("lp", fit, stats.ZZ, Scaling.identity(2, 1), np.zeros(2), np.array([5.5]), s)
    assert plan.status == "infeasible" and not plan.feasible
    np.testing.assert_array_equal(plan.u, np.full((6, 1), 5.5))


# Found in review: a degenerate input that once raised out of plan_inputs.
def test_inverted_input_box_holds_the_last_input():
    fit, stats, scaling, X, U, settings, _ = random_case(13, state_bounds=False)
    bad = dataclasses.replace(settings, u_min=settings.u_max + 1.0)
    plan = plan_inputs("sdp", fit, stats.ZZ, scaling, X[:, -1], U[:, -1], bad)
    assert plan.status == "infeasible" and not plan.feasible
    np.testing.assert_allclose(plan.u, np.tile(U[:, -1], (bad.horizon_steps, 1)))


# Found by mutation sample 18 (planner _fallback_plan__mutmut_24).
def test_an_inverted_input_box_holds_the_last_input_even_above_the_box():
    # u_min 2 > u_max 1: no command is inside the box, so the only safe one is the last (1.5).
    fit, stats, X, U = two_state_fit()
    s = dataclasses.replace(small_settings(), u_min=np.array([2.0]), u_max=np.array([1.0]))
    for u_prev in (1.5, 0.3):
        plan = plan_inputs("lp", fit, stats.ZZ, Scaling.identity(2, 1), X[:, -1], np.array([u_prev]), s)
        assert plan.status == "infeasible" and not plan.feasible
        np.testing.assert_array_equal(plan.u, np.full((6, 1), u_prev))


# -- invalid data or settings: the safe hold -----------------------------------------------------------------------

def test_ccp_rejects_nothing_silently():
    """Unknown methods are a clear error (a programming mistake); NaN states are data, so they
    give the safe hold with status ``invalid`` and the reason, never an exception in a node."""
    fit, stats, scaling, X, U, settings, _ = random_case(1)
    with pytest.raises(ValueError, match="unknown method"):
        plan_inputs("newton", fit, stats.ZZ, scaling, X[:, -1], U[:, -1], settings)
    plan = plan_inputs("lp", fit, stats.ZZ, scaling, np.full(fit.n, np.nan), U[:, -1], settings)
    assert plan.status == "invalid" and "x0 must be finite" in plan.message and not plan.feasible
    check_limits(plan, settings, U[:, -1])
    spec = DesignSpec(5, -np.ones(fit.m), np.ones(fit.m), np.ones(fit.m))
    prob = DesignProblem(fit.A, fit.B, fit.sigma2, stats.ZZ, scaling.x(X[:, -1]),
                         scaling.u(U[:, -1]), spec)
    with pytest.raises(ValueError, match="unknown method"):
        plan_ccp(prob, "nope")


# Found in review: a degenerate input that once raised out of plan_inputs.
def test_singular_information_never_raises():
    fit, stats, scaling, X, U, settings, _ = random_case(12, state_bounds=False)
    s = dataclasses.replace(settings, horizon_steps=2)  # 2 new columns cannot fill d > 2
    for method in ("lp", "auto", "fw", "sdp"):
        plan = plan_inputs(method, fit, np.zeros_like(stats.ZZ), scaling, X[:, -1], U[:, -1], s)
        check_limits(plan, s, U[:, -1])


def test_one_step_horizon_and_non_finite_data_never_raise():
    fit, stats, scaling, X, U, settings, _ = random_case(1, H=1)
    for method in METHODS:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            plan = plan_inputs(method, fit, stats.ZZ, scaling, X[:, -1], U[:, -1], settings)
        assert plan.u.shape == (1, fit.m)
        check_limits(plan, settings, U[:, -1])
    x0 = X[:, -1].copy()
    x0[0] = np.nan
    plan = plan_inputs("sdp", fit, stats.ZZ, scaling, x0, U[:, -1], dataclasses.replace(settings, horizon_steps=5))
    assert plan.status == "invalid" and not plan.feasible and "x0" in plan.message
    check_limits(plan, settings, U[:, -1])


# Found by mutation sample 12 (the first sampled run of design/).
def test_invalid_data_hold_the_box_centre_when_the_last_input_is_not_a_number():
    fit, stats, X, U = two_state_fit()
    settings = PlanSettings(horizon_steps=4, u_min=np.array([1.0]), u_max=np.array([3.0]),
                            delta_max=np.array([0.5]), dt=0.1)
    x0 = np.array([np.nan, 0.0])  # unusable data: no model-based plan
    plan = plan_inputs("sdp", fit, stats.ZZ, Scaling.identity(2, 1), x0, np.array([np.nan]), settings)
    assert plan.status == "invalid" and not plan.feasible
    np.testing.assert_array_equal(plan.u, np.full((4, 1), 2.0))
    # A finite last input outside the box ramps in at the slew limit: 5 -> 4.5, 4, 3.5, 3.
    plan = plan_inputs("sdp", fit, stats.ZZ, Scaling.identity(2, 1), x0, np.array([5.0]), settings)
    np.testing.assert_allclose(plan.u[:, 0], [4.5, 4.0, 3.5, 3.0])
    # An inverted box is no target: the last input is held.
    inverted = dataclasses.replace(settings, u_min=np.array([3.0]), u_max=np.array([1.0]))
    plan = plan_inputs("sdp", fit, stats.ZZ, Scaling.identity(2, 1), x0, np.array([5.0]), inverted)
    np.testing.assert_array_equal(plan.u, np.full((4, 1), 5.0))


# Found by mutation sample 13 (planner _invalid_plan__mutmut_24, _invalid_plan__mutmut_28, _invalid_plan__mutmut_30).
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


def fit_with_inputs(m, seed=0, k=30):
    """A fit with m inputs (only its size matters where it is used: invalid data)."""
    rng = np.random.default_rng(seed)
    X, U = rng.standard_normal((2, k + 1)), rng.standard_normal((m, k))
    stats = SufficientStats.from_data(X, U)
    return stats.fit(), stats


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


# Found by mutation sample 13 (planner _invalid_plan__mutmut_24, _invalid_plan__mutmut_28, _invalid_plan__mutmut_30).
def test_a_scalar_box_holds_every_input_inside_it():
    s = PlanSettings(horizon_steps=4, u_min=np.array([1.0]), u_max=np.array([3.0]), delta_max=np.array([0.5]), dt=0.1)
    plan = _invalid(2, s, np.array([5.0, 0.0]))
    _assert_safe(plan, [5.0, 0.0], 0.5, 1.0, 3.0)
    np.testing.assert_allclose(plan.u, [[4.5, 0.5], [4.0, 1.0], [3.5, 1.0], [3.0, 1.0]])


# Found by mutation sample 13.
def test_a_box_of_the_wrong_size_still_gets_a_safe_hold_of_the_last_input():
    s = PlanSettings(horizon_steps=3, u_min=np.array([1.0, 1.0]), u_max=np.array([3.0, 3.0]),
                     delta_max=np.array([0.5]), dt=0.1)
    plan = _invalid(3, s, np.array([5.0, 2.0, 0.0]))
    _assert_safe(plan, [5.0, 2.0, 0.0], 0.5)
    np.testing.assert_array_equal(plan.u, np.tile([5.0, 2.0, 0.0], (3, 1)))


# Found by mutation sample 18 (planner _invalid_plan__mutmut_48, _invalid_plan__mutmut_49, _invalid_plan__mutmut_181).
def test_a_slew_limit_of_the_wrong_size_still_gets_a_safe_hold_inside_the_box():
    # delta_max has 3 values for 2 inputs: no usable slew limit, so each input goes straight
    # into its box ([1, 3]: 5 -> 3, 2 stays) and is held there.
    s = PlanSettings(horizon_steps=3, u_min=np.array([1.0, 1.0]), u_max=np.array([3.0, 3.0]),
                     delta_max=np.array([0.5, 0.5, 0.5]), dt=0.1)
    plan = _invalid(2, s, np.array([5.0, 2.0]))
    assert plan.status == "invalid"
    np.testing.assert_array_equal(plan.u, np.tile([3.0, 2.0], (3, 1)))


# Found by mutation sample 12 (the first sampled run of design/).
def test_invalid_settings_without_a_usable_slew_limit_move_into_the_box_at_once():
    fit, stats, X, U = two_state_fit()
    settings = PlanSettings(horizon_steps=3, u_min=np.array([1.0]), u_max=np.array([3.0]),
                            delta_max=np.array([np.nan]), dt=0.1)
    plan = plan_inputs("lp", fit, stats.ZZ, Scaling.identity(2, 1), X[:, -1], np.array([5.0]), settings)
    assert plan.status == "invalid"
    np.testing.assert_array_equal(plan.u, np.full((3, 1), 3.0))


# Found by mutation sample 13 (planner _invalid_plan__mutmut_24, _invalid_plan__mutmut_28, _invalid_plan__mutmut_30).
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


# Found by mutation sample 13.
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


# Found by mutation sample 13 (planner _invalid_plan__mutmut_24, _invalid_plan__mutmut_28, _invalid_plan__mutmut_30).
def test_an_unbounded_box_without_a_last_input_holds_zero():
    s = PlanSettings(horizon_steps=3, u_min=np.array([-np.inf]), u_max=np.array([np.inf]),
                     delta_max=np.array([0.5]), dt=0.1)
    np.testing.assert_array_equal(_invalid(1, s, np.array([np.nan])).u, np.zeros((3, 1)))


# Found by mutation sample 13 (planner _invalid_plan__mutmut_24, _invalid_plan__mutmut_28, _invalid_plan__mutmut_30).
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


# Found by mutation sample 15 (planner _invalid_plan__mutmut_64).
def test_a_last_input_of_the_wrong_size_holds_the_box_centre():
    # u_prev with two values for one input: no last input to hold, so the box centre 2 of
    # [1, 3], and the message names what was wrong.
    s = PlanSettings(horizon_steps=3, u_min=np.array([1.0]), u_max=np.array([3.0]), delta_max=np.array([0.5]), dt=0.1)
    plan = _invalid(1, s, np.array([5.0, 0.0]), x0=np.zeros(2))
    assert plan.status == "invalid" and not plan.feasible
    assert plan.message == "ValueError: u_prev has 2 values, expected 1"
    np.testing.assert_array_equal(plan.u, np.full((3, 1), 2.0))


# Found by mutation sample 14 (planner _invalid_plan__mutmut_164).
def test_an_invalid_plan_is_not_feasible_and_says_false():
    fit, stats, X, U = two_state_fit()
    settings = PlanSettings(horizon_steps=3, u_min=-np.ones(1), u_max=np.ones(1), delta_max=np.ones(1), dt=0.1)
    plan = plan_inputs("sdp", fit, stats.ZZ, Scaling.identity(2, 1), np.array([np.nan, 0.0]), U[:, -1], settings)
    assert plan.status == "invalid"
    assert plan.feasible is False


# Found by mutation sample 18 (planner _invalid_plan__mutmut_48, _invalid_plan__mutmut_49, _invalid_plan__mutmut_181).
def test_an_invalid_plan_carries_the_method_asked_for_and_the_time_it_took():
    fit, stats, X, U = two_state_fit()
    settings = PlanSettings(horizon_steps=3, u_min=-np.ones(1), u_max=np.ones(1), delta_max=np.ones(1), dt=0.1)
    t0 = time.perf_counter()
    plan = plan_inputs("lp", fit, stats.ZZ, Scaling.identity(2, 1), np.array([np.nan, 0.0]), U[:, -1], settings)
    assert (plan.status, plan.method) == ("invalid", "lp")
    assert 0.0 < plan.solve_time_s <= time.perf_counter() - t0


# Found by mutation sample 13.
def test_the_invalid_plan_has_an_empty_history_like_any_plan_without_iterates():
    s = PlanSettings(horizon_steps=2, u_min=-np.ones(1), u_max=np.ones(1), delta_max=np.ones(1), dt=0.1)
    plan = _invalid(1, s, np.zeros(1))
    assert plan.history == [] and plan.iterations == 0
    assert json.loads(json.dumps(plan.to_dict(), default=str))["history"] == []


# -- deadlines -----------------------------------------------------------------------------------------------------

@pytest.mark.parametrize("method", METHODS)
def test_a_deadline_shorter_than_one_iteration_returns_the_best_start(method):
    fit, stats, scaling, X, U, settings, _ = random_case(3, H=20)
    s = dataclasses.replace(settings, deadline_s=1e-9)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        plan = plan_inputs(method, fit, stats.ZZ, scaling, X[:, -1], U[:, -1], s)
    assert plan.status == DEADLINE, plan.message
    check_limits(plan, settings, U[:, -1])
    if method in PLANNERS:
        assert plan.iterations == 0 and plan.feasible
        problem = build_problem(fit, stats.ZZ, scaling, X[:, -1], U[:, -1], settings)
        starts = [scaling.u(baseline_inputs(b, settings, U[:, -1], fit.m, settings.seed).T).T.reshape(-1)
                  for b in settings.starts]
        starts.append(sinusoid_start(problem, np.random.default_rng(settings.seed)))
        feasible = [problem.objective(v) for v in starts if problem.constraints.violation(v) <= 1e-7]
        assert feasible and plan.objective == pytest.approx(min(feasible), rel=1e-9)


# Found by mutation sample 12 (the first sampled run of design/).
@pytest.mark.parametrize("seed", [8, 9])
def test_a_planner_out_of_time_returns_the_best_start_even_when_it_is_a_baseline(seed):
    # Seeds where the PRBS (8) or the random signal (9) is a better start than the sinusoid,
    # so dropping the baseline starts shows.
    fit, stats, scaling, X, U, settings, _ = random_case(seed, H=20)
    problem = build_problem(fit, stats.ZZ, scaling, X[:, -1], U[:, -1], settings)
    starts = [scaling.u(baseline_inputs(b, settings, U[:, -1], fit.m, settings.seed).T).T.reshape(-1)
              for b in settings.starts]
    sinusoid = problem.objective(sinusoid_start(problem, np.random.default_rng(settings.seed)))
    best = min(true_objective(problem, v) for v in starts if problem.constraints.violation(v) <= 1e-7)
    assert best < sinusoid
    plan = plan_inputs("fw", fit, stats.ZZ, scaling, X[:, -1], U[:, -1],
                       dataclasses.replace(settings, deadline_s=1e-9))
    assert plan.status == status.DEADLINE and plan.iterations == 0
    assert plan.objective == pytest.approx(best, rel=1e-9)


def test_a_deadline_mid_solve_returns_a_feasible_improvement():
    fit, stats, scaling, X, U, settings, _ = random_case(6, H=60)
    full = plan_inputs("sdp", fit, stats.ZZ, scaling, X[:, -1], U[:, -1],
                       dataclasses.replace(settings, sdp_init="sinusoid", ccp_tol=1e-9))
    budget = 0.3 * full.solve_time_s
    t0 = time.perf_counter()
    cut = plan_inputs("sdp", fit, stats.ZZ, scaling, X[:, -1], U[:, -1],
                      dataclasses.replace(settings, sdp_init="sinusoid", ccp_tol=1e-9, deadline_s=budget))
    elapsed = time.perf_counter() - t0
    assert cut.status == DEADLINE and cut.feasible
    assert cut.objective <= cut.history[0] and cut.objective >= full.objective * (1 - 1e-9)
    assert elapsed < budget + 2.0  # generous: shared CI machines; bench/fuzz_design.py measures it


# Found by mutation samples 13 and 15 (planner _solve__mutmut_48, _auto__mutmut_20); the SDP's and auto's tests made
# one.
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
            res.status = status.DEADLINE
        return res

    monkeypatch.setattr(planner, "plan_ccp", out_of_time)
    plan = plan_inputs(method, fit, stats.ZZ, Scaling.identity(2, 1), X[:, -1], U[:, -1], small_settings())
    assert (plan.method, plan.status) == (method, status.DEADLINE)
    assert methods == stages


# Found by mutation sample 14 (planner _auto__mutmut_44, _plan__mutmut_128).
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


# Found by mutation sample 14 (planner _plan__mutmut_53).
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


# Found by mutation sample 12 (the first sampled run of design/).
def test_a_baseline_out_of_time_holds_the_last_input_and_says_so():
    fit, stats, X, U = two_state_fit()
    settings = PlanSettings(horizon_steps=5, u_min=-np.ones(1), u_max=np.ones(1), delta_max=np.ones(1),
                            dt=0.1, deadline_s=1e-9)
    plan = plan_inputs("prbs", fit, stats.ZZ, Scaling.identity(2, 1), X[:, -1], np.array([0.25]), settings)
    assert plan.status == status.DEADLINE
    assert plan.message == "deadline before the baseline was drawn; holding the last input"
    np.testing.assert_array_equal(plan.u, np.full((5, 1), 0.25))


# Found by mutation sample 17 (planner _baseline_plan__mutmut_4, _baseline_plan__mutmut_68).
@pytest.mark.parametrize("method", ["multisine", "prbs", "random"])
def test_a_baseline_out_of_time_before_it_is_drawn_holds_and_keeps_its_name(method):
    fit, stats, X, U = two_state_fit()
    plan = plan_inputs(method, fit, stats.ZZ, Scaling.identity(2, 1), X[:, -1], U[:, -1],
                       small_settings(deadline_s=0.0))
    assert (plan.method, plan.status) == (method, status.DEADLINE)
    assert plan.message == "deadline before the baseline was drawn; holding the last input"
    np.testing.assert_array_equal(plan.u, np.full((6, 1), U[0, -1]))


# Found by mutation sample 12 (the first sampled run of design/).
def test_the_deadline_reaches_the_multisine_phase_search(monkeypatch):
    # The planner's own deadline check is switched off, so only the multisine's phase search
    # sees a deadline that has passed: it must stop (a different signal than the full search).
    fit, stats, X, U = two_state_fit()
    s = PlanSettings(horizon_steps=40, u_min=-np.ones(1), u_max=np.ones(1), delta_max=np.ones(1), dt=0.1)
    monkeypatch.setattr(planner, "past", lambda deadline: False)
    full = plan_inputs("multisine", fit, stats.ZZ, Scaling.identity(2, 1), X[:, -1], U[:, -1], s)
    cut = plan_inputs("multisine", fit, stats.ZZ, Scaling.identity(2, 1), X[:, -1], U[:, -1],
                      dataclasses.replace(s, deadline_s=1e-9))
    stopped = planner.baseline_inputs("multisine", s, U[:, -1], 1, 0, deadline=time.perf_counter() - 1.0)
    np.testing.assert_array_equal(cut.u, stopped)
    assert np.max(np.abs(full.u - cut.u)) > 1e-6


# Found by mutation sample 17 (planner _baseline_plan__mutmut_4, _baseline_plan__mutmut_68).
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
    assert plan.status == status.DEADLINE and len(checks) == 2
    assert np.all(np.abs(plan.u) <= 1.0) and np.isfinite(plan.objective)


