"""The SDP step's solvers against references, the solvers' raw outputs against their rows, the
uncertainty margin against Monte Carlo, and deadlines.

- The structure-exploiting IPM (design/trinv.py) against Clarabel at tight tolerance on the
  same subproblem (1e-6 relative), and against an independent formulation (cvxpy ``tr_inv``).
- Raw solver outputs (before any clipping or the final limiter) meet every row to ~1e-7, and
  the final limiter leaves planner plans unchanged.
- ``state_sigma`` against a Monte-Carlo propagation of the model with process noise.
- Deadlines shorter than one iteration return the best start, feasible, status ``deadline``.
"""

import dataclasses
import time
import warnings

import numpy as np
import pytest
from test_design import check_limits, random_case

from input_design_ros.design import planner
from input_design_ros.design.ccp import DEADLINE, SDPStep, feasible_start, plan_ccp, sinusoid_start
from input_design_ros.design.planner import METHODS, PLANNERS, baseline_inputs, build_problem, plan_inputs
from input_design_ros.design.problem import DesignProblem, DesignSpec
from input_design_ros.design.solvers import LinearProgram, SchurSDP
from input_design_ros.design.trinv import TraceInverseIPM
from input_design_ros.streaming import DEADLINE_SHARE, epoch_settings


def tr_inv(C, L, v):
    """tr (C + L v)^-1 by a plain inverse (independent of both solvers)."""
    return float(np.trace(np.linalg.inv(C + L @ v)))


def true_objective(problem, v):
    """sigma2 tr (W_past + Zn Zn^T)^-1 recomputed from the data columns."""
    Zn = problem.Z0 + problem.E @ v
    return problem.sigma2 * float(np.trace(np.linalg.inv(problem.W_past + Zn @ Zn.T)))


def design_problem(seed, H=20, state_bounds=True, tight=None, **spec_kw):
    """A random_case problem; ``tight``: state bounds at that multiple of the data's largest
    |x_i| (close enough that lazy state rows bind)."""
    fit, stats, scaling, X, U, settings, _ = random_case(seed, H=H, state_bounds=state_bounds)
    if tight is not None:
        b = tight * np.abs(X).max(axis=1)
        spec_kw = dict(spec_kw, x_min=-b, x_max=b)
    if spec_kw:
        settings = dataclasses.replace(settings, **spec_kw)
    problem = build_problem(fit, stats.ZZ, scaling, X[:, -1], U[:, -1], settings)
    return problem, settings, (fit, stats, scaling, X, U)


def linearisation_points(problem, settings, count=3):
    """The start the planner would use and two CCP iterates after it."""
    lp = LinearProgram(problem.constraints)
    cands = [sinusoid_start(problem, np.random.default_rng(0))]
    _, v = feasible_start(problem, lp, cands)
    points = [v]
    step = SDPStep(problem, "clarabel")
    for _ in range(count - 1):
        _, v = step.solve(v, None)
        v = np.clip(v, problem.constraints.lb, problem.constraints.ub)
        points.append(v)
    return points


CASES = [dict(seed=s) for s in range(6)] + [
    dict(seed=10, trim_return=(0,), trim_return_tol=0.0),          # an equality pair of rows
    dict(seed=11, terminal_input_hold=True),                          # an equality row
    dict(seed=12, delta_max=np.array([0.0, 0.3, 0.3])),               # a pinned input
    dict(seed=13, tight=1.3), dict(seed=14, tight=1.2),              # binding lazy state rows
]


@pytest.mark.parametrize("case", CASES, ids=lambda c: "-".join(f"{k}" for k in c))
def test_ipm_step_matches_clarabel(case):
    problem, settings, _ = design_problem(**case) if "delta_max" not in case else _pinned(**case)
    lazy_bound = 0
    for vc in linearisation_points(problem, settings):
        C, L = problem.lmi_affine(problem.z_new(vc))
        ref = SchurSDP(problem, problem.constraints, tol=1e-10)
        st_ref, v_ref = ref.solve(C, L)
        ipm = TraceInverseIPM(problem.constraints)
        st, v = ipm.solve(C, L, vc)
        assert st == "optimal" and st_ref == "optimal"
        f, f_ref = tr_inv(C, L, v), tr_inv(C, L, v_ref)
        assert abs(f - f_ref) <= 1e-6 * f_ref, (f, f_ref, ipm.iterations)
        assert problem.constraints.violation(v) <= 1e-7
        lazy_bound += int(np.sum(problem.constraints.lazy & ipm.active))
    if case.get("tight"):
        assert lazy_bound > 0  # the case does exercise the lazy rows


def _pinned(seed, delta_max):
    fit, stats, scaling, X, U, settings, _ = random_case(seed, H=20, state_bounds=False)
    m = fit.m
    delta = np.resize(delta_max, m)
    delta[0] = 0.0
    settings = dataclasses.replace(settings, delta_max=delta)
    return build_problem(fit, stats.ZZ, scaling, X[:, -1], U[:, -1], settings), settings, None


def test_ipm_step_matches_an_independent_cvxpy_tr_inv_formulation():
    """cvxpy's tr_inv atom over the same affine W_hat and the same rows (its own conic form)."""
    import cvxpy as cp

    for seed in range(3):
        problem, settings, _ = design_problem(seed, H=8)
        vc = linearisation_points(problem, settings, count=1)[0]
        C, L = problem.lmi_affine(problem.z_new(vc))
        cons = problem.constraints
        v = cp.Variable(problem.nv)
        W = C + sum(L[:, :, i] * v[i] for i in range(problem.nv))
        rows = [cons.A_ub @ v <= cons.b_ub, v >= cons.lb, v <= cons.ub]
        cp.Problem(cp.Minimize(cp.tr_inv(0.5 * (W + W.T))), rows).solve(solver=cp.CLARABEL)
        ipm = TraceInverseIPM(cons)
        st, v_ipm = ipm.solve(C, L, vc)
        f_ref = tr_inv(C, L, np.asarray(v.value))
        assert st == "optimal"
        assert tr_inv(C, L, v_ipm) <= f_ref * (1 + 1e-6)
        assert tr_inv(C, L, v_ipm) >= f_ref * (1 - 1e-5)  # cvxpy's default accuracy


def test_ipm_derivatives_match_finite_differences():
    problem, settings, _ = design_problem(2, H=6)
    vc = linearisation_points(problem, settings, count=1)[0]
    C, L = problem.lmi_affine(problem.z_new(vc))
    ipm = TraceInverseIPM(problem.constraints)
    Lt = np.ascontiguousarray(np.moveaxis(L, 2, 0))
    f, g, V = ipm._eval(C, Lt, vc, 1.0)
    H = V @ V.T
    eps = 1e-5
    rng = np.random.default_rng(0)
    for _ in range(5):
        dv = rng.standard_normal(problem.nv)
        fp, gp, _ = ipm._eval(C, Lt, vc + eps * dv, 1.0, hessian=False)
        fm, gm, _ = ipm._eval(C, Lt, vc - eps * dv, 1.0, hessian=False)
        assert abs((fp - fm) / (2 * eps) - g @ dv) <= 1e-5 * (abs(g @ dv) + 1e-12)
        np.testing.assert_allclose((gp - gm) / (2 * eps), H @ dv, rtol=1e-4, atol=1e-6 * np.abs(H @ dv).max())
    assert abs(f - tr_inv(C, L, vc)) <= 1e-12 * f


@pytest.mark.parametrize("solver", ["ipm", "clarabel"])
def test_raw_sdp_steps_meet_their_rows_and_lower_the_true_objective(solver):
    """Issue 12 (a), (c): each raw step (no clipping) meets every row, lazy ones included, and
    the true objective, recomputed here from W_past + Zn Zn^T, never rises."""
    for seed in range(4):
        problem, settings, _ = design_problem(seed, H=15)
        v = linearisation_points(problem, settings, count=1)[0]
        step = SDPStep(problem, solver)

        f = true_objective(problem, v)
        for _ in range(4):
            st, v_new = step.solve(v, None)
            assert st == "optimal", st
            assert problem.constraints.violation(v_new) <= 1e-7
            f_new = true_objective(problem, v_new)
            assert f_new <= f * (1 + 1e-9), (f_new, f)
            v, f = v_new, f_new


def test_lp_and_frank_wolfe_raw_outputs_meet_their_rows():
    for seed in range(4):
        problem, settings, _ = design_problem(seed, H=15)
        for method in ("lp", "fw"):
            res = plan_ccp(problem, method, [])
            assert res.ok and res.solver_violation <= 1e-7, (method, res.solver_violation)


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


def test_streamer_derives_the_deadline_from_the_epoch_in_real_time_only():
    _, settings, _ = design_problem(0)
    real = epoch_settings(settings, lockstep=False)
    assert real.deadline_s == pytest.approx(DEADLINE_SHARE * settings.horizon_steps * settings.dt)
    assert epoch_settings(settings, lockstep=True).deadline_s is None
    given = dataclasses.replace(settings, deadline_s=0.01)
    assert epoch_settings(given, lockstep=False).deadline_s == 0.01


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
