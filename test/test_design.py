"""The planners: constraints, the majorization property, quality against baselines, failures."""

import dataclasses
import warnings

import numpy as np
import pytest

from input_design_ros.design.ccp import plan_ccp
from input_design_ros.design.planner import METHODS, PlanSettings, plan_inputs
from input_design_ros.design.problem import DesignProblem, DesignSpec
from input_design_ros.identification import Scaling, SufficientStats
from input_design_ros.plants.linear import LinearPlant


def random_case(seed, H=20, state_bounds=True, k=30):
    """A random stable system, a short noisy data record and random (feasible) bounds."""
    rng = np.random.default_rng(seed)
    n, m = int(rng.integers(2, 6)), int(rng.integers(1, 4))
    A = rng.normal(size=(n, n))
    A *= rng.uniform(0.3, 0.97) / np.max(np.abs(np.linalg.eigvals(A)))
    B = rng.normal(size=(n, m))
    plant = LinearPlant(A, B, noise_std=0.05, seed=seed)
    U = rng.uniform(-0.3, 0.3, (m, k))
    X = [plant.reset()]
    for t in range(k):
        X.append(plant.step(U[:, t]))
    X = np.array(X).T
    lo = -rng.uniform(0.2, 2.0, m)
    hi = rng.uniform(0.2, 2.0, m)
    delta = rng.uniform(0.05, 1.0, m)
    x_min = x_max = None
    if state_bounds:
        span = np.abs(X).max(axis=1)
        x_min, x_max = -rng.uniform(2, 6, n) * span, rng.uniform(2, 6, n) * span
    settings = PlanSettings(horizon_steps=H, u_min=lo, u_max=hi, delta_max=delta, dt=0.1,
                            x_min=x_min, x_max=x_max, seed=seed)
    scaling = Scaling.from_data(X, U)
    stats = SufficientStats.from_data(scaling.x(X), scaling.u(U))
    return stats.fit(), stats, scaling, X, U, settings, plant


def check_limits(plan, settings, u_prev):
    u = plan.u
    lo, hi = settings.input_box()
    assert np.all(np.isfinite(u))
    assert np.all(u >= lo - 1e-12) and np.all(u <= hi + 1e-12)
    steps = np.abs(np.diff(np.vstack([u_prev, u]), axis=0))
    assert np.all(steps <= settings.delta_max + 1e-12)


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
        if method not in ("multisine", "random", "prbs"):
            assert plan.status in ("optimal", "max_iters"), plan.message
            # Predicted states honour the beta-tightened bounds (the baselines need not).
            assert np.all(plan.x <= settings.x_max + 1e-6)
            assert np.all(plan.x >= settings.x_min - 1e-6)


def test_predicted_states_follow_the_model():
    fit, stats, scaling, X, U, settings, _ = random_case(11)
    plan = plan_inputs("lp", fit, stats.ZZ, scaling, X[:, -1], U[:, -1], settings)
    A, B = scaling.model_to_data(fit.A, fit.B)
    x = X[:, -1]
    for t, u in enumerate(plan.u):
        x = A @ x + B @ u
        np.testing.assert_allclose(plan.x[t + 1], x, rtol=1e-8, atol=1e-10)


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


@pytest.mark.parametrize("seed", range(6))
def test_sdp_iterates_never_increase_the_true_objective(seed):
    fit, stats, scaling, X, U, settings, _ = random_case(seed, state_bounds=False)
    # Start from the reference's sinusoid so the procedure has work to do.
    s = dataclasses.replace(settings, sdp_init="sinusoid", ccp_tol=1e-6)
    plan = plan_inputs("sdp", fit, stats.ZZ, scaling, X[:, -1], U[:, -1], s)
    h = np.array(plan.history)
    assert len(h) >= 2
    assert np.all(np.diff(h) <= 1e-9 * h[:-1]), h


def baseline_objectives(fit, stats, scaling, X, U, settings):
    return {b: plan_inputs(b, fit, stats.ZZ, scaling, X[:, -1], U[:, -1], settings).objective
            for b in ("multisine", "random", "prbs")}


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


# Degenerate inputs found in review: each once raised out of plan_inputs.

def test_singular_information_never_raises():
    fit, stats, scaling, X, U, settings, _ = random_case(12, state_bounds=False)
    s = dataclasses.replace(settings, horizon_steps=2)  # 2 new columns cannot fill d > 2
    for method in ("lp", "auto", "fw", "sdp"):
        plan = plan_inputs(method, fit, np.zeros_like(stats.ZZ), scaling, X[:, -1], U[:, -1], s)
        check_limits(plan, s, U[:, -1])


def test_inverted_input_box_holds_the_last_input():
    fit, stats, scaling, X, U, settings, _ = random_case(13, state_bounds=False)
    bad = dataclasses.replace(settings, u_min=settings.u_max + 1.0)
    plan = plan_inputs("sdp", fit, stats.ZZ, scaling, X[:, -1], U[:, -1], bad)
    assert plan.status == "infeasible" and not plan.feasible
    np.testing.assert_allclose(plan.u, np.tile(U[:, -1], (bad.horizon_steps, 1)))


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


def test_tiny_slew_limit_does_not_blow_up_prbs():
    from input_design_ros.design.baselines import prbs

    u = prbs(50, 2, 0.1, np.full(2, 1e-12), np.zeros(2), -np.ones(2), np.ones(2), 0)
    assert u.shape == (50, 2) and np.all(np.abs(u) <= 50e-12 * (1 + 1e-9))


def test_wrong_warm_start_is_ignored_and_said():
    fit, stats, scaling, X, U, settings, _ = random_case(15, state_bounds=False)
    plan = plan_inputs("lp", fit, stats.ZZ, scaling, X[:, -1], U[:, -1], settings,
                       warm_start=np.zeros((3, 1)))
    assert plan.status in ("optimal", "max_iters")
    assert "warm start" in plan.message
