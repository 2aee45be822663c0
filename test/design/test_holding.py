"""design/holding.py through plan_inputs: no planner's plan is predicted worse than holding the last
input (issue 22, item 3: "the planner never launches a plan whose prediction is worse than holding
still; it holds, or shrinks the plan, and says so").

The hold's figure is computed here by hand (the states it drifts through by A and B, its sigma^2 from the
model's coefficients), not by the module."""

import dataclasses

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from support.design_cases import assert_within, plan_case, two_state_fit
from support.hypothesis_settings import PLANS, seeds

from input_design_ros.design.holding import HELD, KEPT, SHRUNK, VERDICTS, no_worse_than_holding, predicted
from input_design_ros.design.planner import PLANNERS, PlanSettings, build_problem, plan_inputs
from input_design_ros.design.validity import AMPLITUDES, Sigma2Model, n_features
from input_design_ros.identification.scaling import Scaling

SETTINGS = PlanSettings(horizon_steps=30, u_min=-np.ones(1), u_max=np.ones(1), delta_max=np.full(1, 0.4), dt=0.1,
                        validity_model="quadratic", ccp_max_iters=5)


def punishing_model(fit, count, input_growth):
    """A sigma^2 predictor whose residual grows by ``input_growth`` per unit of u^2 (the input is
    regressor n of d) and by nothing else: the hold (u = 0) adds the mean residual only."""
    n, d = fit.n, fit.n + fit.m
    coef = np.zeros(n_features(d))
    ssr = fit.sigma2 * n * (count - d)
    coef[0] = ssr / count
    coef[1 + n] = input_growth  # z_n^2: the input's square
    return Sigma2Model(coef, ssr, float(count), n, d)


def hold_by_hand(fit, W, x0, model, H):
    """tr Gamma after holding u = 0 for H steps from x0, with the model's sigma^2 for it."""
    x, cols = np.asarray(x0, float), []
    for _ in range(H):
        cols.append(np.concatenate([x, [0.0]]))
        x = fit.A @ x
    Z = np.array(cols).T
    s2 = (model.ssr + H * model.coef[0]) / (model.n * (model.count + H - model.d))
    return s2 * np.trace(np.linalg.inv(W + Z @ Z.T))


@pytest.mark.parametrize("method", PLANNERS)
def test_a_plan_predicted_worse_than_the_hold_is_held_and_says_so(method):
    fit, stats, X, U = two_state_fit()
    model = punishing_model(fit, stats.count, input_growth=1e3)
    x0 = X[:, -1]
    plan = plan_inputs(method, fit, stats.ZZ, Scaling.identity(2, 1), x0, np.zeros(1), SETTINGS, sigma2_model=model)
    assert plan.hold_verdict == HELD and "holding still" in plan.message and "holding the last input" in plan.message
    np.testing.assert_array_equal(plan.u, 0.0)
    assert plan.amplitude == 0.0
    expected = hold_by_hand(fit, stats.ZZ, x0, model, SETTINGS.horizon_steps)
    assert plan.objective == pytest.approx(expected, rel=1e-9)
    assert plan.hold_objective == pytest.approx(expected, rel=1e-9)
    assert not plan.excites  # over a vehicle's controller: no perturbation


def test_a_mildly_punished_plan_is_shrunk_toward_the_hold_not_dropped():
    fit, stats, X, U = two_state_fit()
    x0 = X[:, -1]
    # find the growth at which the full plan loses to the hold but a smaller one still wins
    verdicts = {}
    for growth in np.geomspace(1e-3, 1e3, 25):
        model = punishing_model(fit, stats.count, growth)
        plan = plan_inputs("sdp", fit, stats.ZZ, Scaling.identity(2, 1), x0, np.zeros(1), SETTINGS, sigma2_model=model)
        verdicts.setdefault(plan.hold_verdict, plan)
        assert plan.objective <= plan.hold_objective * (1 + 1e-9)
        assert plan.hold_objective == pytest.approx(hold_by_hand(fit, stats.ZZ, x0, model, 30), rel=1e-9)
    assert set(verdicts) <= set(VERDICTS) and KEPT in verdicts and HELD in verdicts
    if SHRUNK in verdicts:  # the validity model's own amplitudes usually win first
        shrunk = verdicts[SHRUNK]
        assert 0.0 < shrunk.amplitude < 1.0 and "shrunk to" in shrunk.message
        assert_within(shrunk.u, np.zeros(1), -np.ones(1), np.ones(1), np.full(1, 0.4))


def test_without_a_sigma2_model_the_hold_is_priced_with_the_identified_sigma2():
    fit, stats, X, U = two_state_fit()
    plan = plan_inputs("sdp", fit, stats.ZZ, Scaling.identity(2, 1), X[:, -1], np.zeros(1),
                       dataclasses.replace(SETTINGS, validity_model="off"))
    x, cols = X[:, -1], []
    for _ in range(SETTINGS.horizon_steps):
        cols.append(np.concatenate([x, [0.0]]))
        x = fit.A @ x
    Z = np.array(cols).T
    hold = fit.sigma2 * np.trace(np.linalg.inv(stats.ZZ + Z @ Z.T))
    assert plan.hold_verdict == KEPT and plan.hold_objective == pytest.approx(hold, rel=1e-9)
    assert plan.objective < hold  # an informative plan beats drifting


@PLANS
@given(seed=seeds, n=st.integers(1, 3), m=st.integers(1, 2), H=st.integers(2, 10),
       method=st.sampled_from(PLANNERS), growth=st.sampled_from([0.0, 1.0, 1e4]))
def test_no_plan_is_predicted_worse_than_holding_and_every_one_keeps_its_limits(seed, n, m, H, method, growth):
    fit, W, scaling, x0, u_prev, s = plan_case(seed, n, m, H)
    d = n + m
    coef = np.zeros(n_features(d))
    coef[0] = max(fit.sigma2, 1e-12) * n
    coef[1 + n:1 + d] = growth  # every input's square
    model = Sigma2Model(coef, max(fit.sigma2, 1e-12) * n * 50, 50.0 + d, n, d)
    plan = plan_inputs(method, fit, W, scaling, x0, u_prev, dataclasses.replace(s, validity_model="quadratic"),
                       sigma2_model=model)
    lo, hi = s.input_box()
    assert_within(plan.u, u_prev, lo, hi, np.asarray(s.delta_max))
    assert plan.hold_verdict in VERDICTS
    if np.isfinite(plan.hold_objective) and np.isfinite(plan.objective):
        assert plan.objective <= plan.hold_objective * (1 + 1e-6)


def test_shrinking_keeps_the_largest_amplitude_predicted_no_worse_than_the_hold():
    fit, stats, X, U = two_state_fit()
    problem = build_problem(fit, stats.ZZ, Scaling.identity(2, 1), X[:, -1], np.zeros(1), SETTINGS)
    v = plan_inputs("prbs", fit, stats.ZZ, Scaling.identity(2, 1), X[:, -1], np.zeros(1), SETTINGS).u.reshape(-1)
    hold = problem.hold_plan()
    seen = set()
    for growth in np.geomspace(1e-3, 1e2, 41):
        model = punishing_model(fit, stats.count, growth)
        check = no_worse_than_holding(problem, v, model, AMPLITUDES, 1e-6)
        seen.add(check.verdict)
        f_hold = hold_by_hand(fit, stats.ZZ, X[:, -1], model, SETTINGS.horizon_steps)
        assert check.hold_trace_gamma == pytest.approx(f_hold, rel=1e-9)
        assert check.trace_gamma <= f_hold * (1 + 1e-9)
        if check.verdict == SHRUNK:
            a = check.amplitude
            np.testing.assert_allclose(check.v, hold + a * (v - hold))
            assert problem.constraints.violation(check.v) <= 1e-6
            for bigger in (x for x in AMPLITUDES if a < x < 1.0):  # every larger one loses
                assert predicted(problem, hold + bigger * (v - hold), model)[0] > f_hold
    assert seen == set(VERDICTS)
