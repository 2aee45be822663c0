"""The validity model of design/validity.py: plans that account for the sigma^2 the linear model's validity
will cost.

Against a known plant whose one-step map has a quadratic term the linear model class cannot hold: with the
feature the planner predicts the re-estimated sigma^2 of its own flown plan and flies one that ends with a
lower sigma^2 and a lower paper objective than the plain plan."""

import dataclasses

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from support.design_cases import assert_within, plan_case
from support.hypothesis_settings import PLANS, seeds
from support.identification import random_data

from input_design_ros.design.planner import PlanSettings, plan_inputs
from input_design_ros.design.validity import QuadraticStats, features
from input_design_ros.identification.statistics import SufficientStats
from input_design_ros.loop.session import IdentificationSession, SessionSettings

QUAD = 0.05  # x1' gains QUAD x2^2, x2' loses QUAD x1 x2: the square of the excursion, which no linear model holds


AMP = 0.8  # the initial flight's largest input: its data show the growth, at smaller excursions than a plan's


A = np.array([[0.8, 0.2], [-0.2, 0.8]])


B = np.array([[0.0], [0.5]])


NOISE = 0.01


def step(x, u, rng, q=QUAD):
    quad = q * np.array([x[1] ** 2, -x[0] * x[1]])
    return A @ x + B @ u + quad + NOISE * rng.standard_normal(2)


def fly(x, U, rng, q=QUAD):
    xs = [x]
    for u in U:
        xs.append(step(xs[-1], u, rng, q))
    return np.array(xs).T  # (2, k+1)


def initial_data(seed, k=200, q=QUAD):
    """Random held inputs of growing amplitude, up to AMP of the +-1 box."""
    rng = np.random.default_rng(seed)
    amp = np.linspace(0.02, AMP, k)
    U = (amp * np.repeat(rng.uniform(-1, 1, k // 5), 5))[None, :]
    X = fly(np.zeros(2), U.T, rng, q)
    return X, U, rng


SESSION = SessionSettings(("x1", "x2"), ("u",), 1.0, x_trim=np.zeros(2), u_trim=np.zeros(1), offset="none",
                          max_kept=0, quadratic_stats=True)


SETTINGS = PlanSettings(horizon_steps=80, u_min=-np.ones(1), u_max=np.ones(1), delta_max=np.full(1, 0.5), dt=1.0,
                        ccp_max_iters=5)


def flown_score(X0, U0, plan, rng, scaling):
    """The refit on initial + flown data in the initial data's scaling (the paper's objective)."""
    Xp = fly(X0[:, -1], plan.u, rng)
    session = IdentificationSession.from_data(np.hstack([X0, Xp[:, 1:]]), np.hstack([U0, plan.u.T]), SESSION,
                                              scaling=scaling)
    return session.estimate()


@pytest.mark.parametrize("method", ["sdp", "lp", "auto"])
def test_validity_lowers_the_reestimated_sigma2_and_the_objective(method):
    wins_sigma, wins_obj, preds = 0, 0, []
    seeds = range(5)
    for seed in seeds:
        X0, U0, rng = initial_data(seed)
        session = IdentificationSession.from_data(X0, U0, SESSION)
        plain = session.plan(method, SETTINGS, X0[:, -1], U0[:, -1])
        aware = session.plan(method, dataclasses.replace(SETTINGS, validity_model="quadratic"), X0[:, -1], U0[:, -1])
        assert plain.amplitude == 1.0 and np.isnan(plain.predicted_sigma2)
        for plan in (plain, aware):  # every command within the box and the slew limit
            assert np.all(np.abs(plan.u) <= 1.0 + 1e-9)
            steps = np.diff(np.vstack([U0[:, -1:].T, plan.u]), axis=0)
            assert np.all(np.abs(steps) <= 0.5 + 1e-9)
        state = rng.bit_generator.state
        e_plain = flown_score(X0, U0, plain, rng, session.scaling)
        rng.bit_generator.state = state  # the same noise for both flights
        e_aware = flown_score(X0, U0, aware, rng, session.scaling)
        wins_sigma += e_aware.sigma2 < e_plain.sigma2
        wins_obj += e_aware.trace_cov < e_plain.trace_cov
        preds.append((aware.predicted_sigma2, e_aware.sigma2))
    assert wins_sigma == len(seeds) and wins_obj == len(seeds), (wins_sigma, wins_obj)
    # the prediction is of the flown data's sigma^2 (unnormalised here: offset none, ranges of the data)
    ratio = np.array([p / a for p, a in preds])
    assert np.all((ratio > 0.5) & (ratio < 2.0)), ratio


@PLANS
@given(seed=seeds, n=st.integers(1, 3), m=st.integers(1, 2), H=st.integers(2, 10),
       method=st.sampled_from(["sdp", "lp", "auto"]))
def test_validity_scaled_plans_within_box_and_slew_from_last_input(seed, n, m, H, method):
    """validity_model: the amplitude chosen keeps every command within its limits."""
    fit, W, scaling, x0, u_prev, s = plan_case(seed, n, m, H)
    X, U = random_data(np.random.default_rng(seed), n, m)  # the data plan_case identified from
    Xs, Us, Xn = scaling.x(X[:, :-1]), scaling.u(U), scaling.x(X[:, 1:])
    quad = QuadraticStats(n, m)
    quad.add_block(Xs, Us, Xn)
    model = quad.model(SufficientStats.from_data(Xs, Us, Xn))
    plan = plan_inputs(method, fit, W, scaling, x0, u_prev, dataclasses.replace(s, validity_model="quadratic"),
                       sigma2_model=model)
    lo, hi = s.input_box()
    assert_within(plan.u, u_prev, lo, hi, s.delta_max)
    assert 0.0 <= plan.amplitude <= 1.0


def test_the_residual_growth_model_recovers_a_known_law():
    """Squared residuals that grow as 1 + 4 z1^2 + 9 z2^4 (the linear model exact) are fitted
    from the statistics alone, for the current fit."""
    rng = np.random.default_rng(0)
    k = 20000
    Z = rng.uniform(-1, 1, (2, k))
    sd = np.sqrt(1 + 4 * Z[0] ** 2 + 9 * Z[1] ** 4)  # residual energy of one state
    Xn = 0.5 * Z[:1] + 0.1 * Z[1:] + 0.01 * sd * rng.standard_normal(k)
    quad = QuadraticStats(1, 1)
    quad.add_block(Z[:1], Z[1:], Xn)
    model = quad.model(SufficientStats.from_data(Z[:1], Z[1:], Xn))
    assert features(np.zeros((2, 1))).shape == (5, 1)
    assert np.all(model.coef >= 0)
    pts = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [0.5, -0.5], [-0.8, 0.9]]).T
    law = 1e-4 * (1 + 4 * pts[0] ** 2 + 9 * pts[1] ** 4)
    np.testing.assert_allclose(model.residual_energy(pts), law, rtol=0.25)
    # and it extrapolates with the law's own growth, not linearly: twice the largest input seen
    far = np.array([[0.0], [2.0]])
    assert model.residual_energy(far)[0] == pytest.approx(1e-4 * (1 + 9 * 16), rel=0.3)


def test_buildup_keeps_the_plan_within_its_multiple_of_the_excursions_seen():
    X0, U0, rng = initial_data(0)
    session = IdentificationSession.from_data(X0, U0, SESSION)
    settings = dataclasses.replace(SETTINGS, validity_model="quadratic", validity_buildup=1.0)
    plan = session.plan("auto", settings, X0[:, -1], U0[:, -1])
    free = session.plan("auto", dataclasses.replace(settings, validity_buildup=0.0), X0[:, -1], U0[:, -1])
    lo, hi = session.envelope()
    far = np.maximum(np.abs(lo), np.abs(hi))  # trim is 0 here
    assert np.all(np.max(np.abs(plan.x[1:]), axis=0) <= far + 1e-9) or plan.amplitude == 0.0
    assert np.any(np.max(np.abs(free.x[1:]), axis=0) > far)  # without it the plan goes further


def test_a_linear_plant_is_not_shrunk_with_the_significance_test():
    """Without a nonlinearity the squared residuals do not grow: with validity_significance the
    growth terms are not significant, so the plan is the plain one (without the test, chance
    growth - NNLS estimates of zero terms are >= 0 - shrinks some plans: checked below)."""
    shrunk_without = 0
    for seed in range(5):
        X0, U0, rng = initial_data(seed, q=0.0)
        session = IdentificationSession.from_data(X0, U0, SESSION)
        plain = session.plan("sdp", SETTINGS, X0[:, -1], U0[:, -1])
        aware_settings = dataclasses.replace(SETTINGS, validity_model="quadratic")
        shrunk_without += session.plan("sdp", aware_settings, X0[:, -1], U0[:, -1]).amplitude < 1.0
        aware = session.plan("sdp", dataclasses.replace(aware_settings, validity_significance=0.003),
                             X0[:, -1], U0[:, -1])
        assert aware.amplitude == 1.0
        np.testing.assert_allclose(aware.u, plain.u, atol=1e-9)
        assert np.isfinite(aware.predicted_sigma2)
    assert shrunk_without > 0


def test_a_scaled_plan_reports_tr_gamma_with_the_sigma2_it_was_chosen_by():
    # Independent of the planner: the statistics of initial + predicted flight (a session fed
    # the plan's own predicted states, in the initial scaling) give W after the plan; the plan's
    # objective is its predicted sigma^2 times tr W^-1, not the plain sigma^2's.
    X0, U0, rng = initial_data(0)
    session = IdentificationSession.from_data(X0, U0, SESSION)
    plan = session.plan("sdp", dataclasses.replace(SETTINGS, validity_model="quadratic"), X0[:, -1], U0[:, -1])
    assert plan.amplitude < 1.0 and np.isfinite(plan.predicted_sigma2)
    np.testing.assert_allclose(plan.x[0], X0[:, -1])
    after = IdentificationSession.from_data(np.hstack([X0, plan.x[1:].T]), np.hstack([U0, plan.u.T]), SESSION,
                                            scaling=session.scaling)
    W = after.snapshot().stats.ZZ
    assert plan.objective == pytest.approx(plan.predicted_sigma2 * np.trace(np.linalg.inv(W)), rel=1e-6)
    assert plan.predicted_sigma2 != pytest.approx(session.estimate().sigma2, rel=1e-3)


def test_the_epoch_in_flight_counts_in_the_predicted_sigma2_as_in_the_information():
    # after(Za) then the plan's columns predicts what both blocks at once would: the residual sum and
    # the degrees of freedom of the in-flight samples are added, nothing else changes
    X0, U0, rng = initial_data(1)
    quad = QuadraticStats(2, 1)
    quad.add_block(X0[:, :-1], U0, X0[:, 1:])
    model = quad.model(SufficientStats.from_data(X0, U0))
    Za, Zp = rng.normal(size=(3, 17)), rng.normal(size=(3, 9))
    later = model.after(Za)
    assert later.predict(Zp) == pytest.approx(model.predict(np.hstack([Za, Zp])), rel=1e-12)
    assert later.count == model.count + 17 and later.ssr > model.ssr
    assert later.coef is model.coef and model.after(np.zeros((3, 0))).predict(Zp) == model.predict(Zp)
