"""Promises of design/ that the sampled mutation run (docs/mutation.md) found unguarded.

Each test checks a documented behaviour against a small system worked out by hand (or an
independent computation), never against the planner's own output.
"""

import dataclasses
import inspect
import json
import os
import re
import time
import types
import warnings

import clarabel
import numpy as np
import pytest
from test_design import random_case
from test_design_solver import design_problem, tr_inv, true_objective

from input_design_ros.design import ccp, planner, solvers
from input_design_ros.design.ccp import USABLE, plan_ccp, sinusoid_start
from input_design_ros.design.planner import PlanSettings, baseline_inputs, build_problem, plan_inputs
from input_design_ros.design.problem import DesignProblem, DesignSpec, InfeasibleDesign, LinearConstraints
from input_design_ros.design.trinv import TraceInverseIPM, _band_matvec, _max_step, _pairs
from input_design_ros.identification import Scaling, SufficientStats
from input_design_ros.plants.linear import LinearPlant

A1, B1 = np.array([[0.5]]), np.array([[1.0]])  # x_{t+1} = 0.5 x_t + u_t


def scalar_problem(H=3, **spec_kw):
    spec = DesignSpec(horizon=H, u_min=-np.ones(1), u_max=np.ones(1), delta_max=2 * np.ones(1), **spec_kw)
    return DesignProblem(A1, B1, 0.01, np.eye(2), np.zeros(1), np.zeros(1), spec)


def two_state_fit(seed=0, k=40):
    A = np.diag([0.9, 0.5])
    B = np.array([[1.0], [0.5]])
    plant = LinearPlant(A, B, noise_std=0.05, seed=seed)
    U = np.random.default_rng(seed).uniform(-1, 1, (1, k))
    X = [plant.reset()]
    for t in range(k):
        X.append(plant.step(U[:, t]))
    X = np.array(X).T
    stats = SufficientStats.from_data(X, U)
    return stats.fit(), stats, X, U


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


def test_a_plan_with_nan_or_inf_is_never_feasible():
    """NaN compares False with every bound: the violation must not read as 0 (found by the
    mutation audit: a NaN plan passed as feasible, saved only by its NaN objective)."""
    p = scalar_problem(beta=0.0, x_max=np.array([0.5]))
    for bad in (np.nan, np.inf, -np.inf):
        v = np.zeros(3)
        v[1] = bad
        assert p.constraints.violation(v) == np.inf


def test_an_lp_plan_that_never_makes_w_invertible_says_so_with_a_usable_status():
    # Two new columns cannot make a 3 x 3 information matrix from zero invertible.
    spec = DesignSpec(horizon=2, u_min=-np.ones(1), u_max=np.ones(1), delta_max=np.ones(1))
    p = DesignProblem(np.diag([0.9, 0.5]), np.array([[1.0], [0.5]]), 0.01, np.zeros((3, 3)),
                      np.zeros(2), np.zeros(1), spec)
    res = plan_ccp(p, "lp")
    assert res.status in USABLE
    assert "non-singular" in res.message
    assert res.objective == np.inf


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


def test_an_unknown_sdp_solver_is_named_with_the_choices():
    with pytest.raises(ValueError, match=r"^unknown sdp_solver 'mosek'; choose from ipm, clarabel$"):
        plan_ccp(scalar_problem(), "sdp", sdp_solver="mosek")


@pytest.mark.parametrize("seed", [0, 1])
def test_the_sdp_stops_at_the_first_relative_decrease_below_tol(seed):
    # The objective here is ~1e-2 (normalised tr Gamma), so a rule that mixed up relative and
    # absolute decrease would stop at a different iterate.
    problem = design_problem(seed)[0]
    tol = 1e-3
    res = plan_ccp(problem, "sdp", max_iters=50, tol=tol)
    h = np.array(res.history)
    assert res.status == "optimal" and h.size >= 3
    drops = (h[:-1] - h[1:]) / h[:-1]
    assert np.all(drops[:-1] > tol) and 0 <= drops[-1] <= tol
    assert h[-1] == pytest.approx(true_objective(problem, res.u.reshape(-1)), rel=1e-9)


def test_band_matvec_multiplies_by_the_symmetric_banded_matrix():
    rng = np.random.default_rng(3)
    for n, bw in [(7, 0), (7, 1), (9, 3), (5, 4)]:
        D = rng.normal(size=(n, n))
        D = np.triu(np.tril(D + D.T, bw), -bw)
        ab = np.zeros((bw + 1, n))  # LAPACK upper banded storage: ab[bw + i - j, j] = D[i, j]
        for i in range(n):
            for j in range(i, min(n, i + bw + 1)):
                ab[bw + i - j, j] = D[i, j]
        x = rng.normal(size=n)
        np.testing.assert_allclose(_band_matvec(ab, x), D @ x, rtol=1e-12, atol=1e-12)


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


def test_the_sinusoid_start_is_a_sinusoid_within_the_slew_limit():
    # A slow enough sinusoid is never touched by the slew limiter: after the ramp-in from the
    # last input it keeps the recurrence u[t+1] + u[t-1] = 2 cos(w) u[t] + const exactly.
    m, H = 2, 60
    spec = DesignSpec(horizon=H, u_min=-np.ones(m), u_max=np.ones(m), delta_max=0.2 * np.ones(m))
    p = DesignProblem(0.5 * np.eye(2), np.eye(2), 0.01, np.eye(4), np.zeros(2), np.zeros(m), spec)
    for seed in range(5):
        u = sinusoid_start(p, np.random.default_rng(seed)).reshape(H, m)
        assert np.all(np.abs(np.diff(np.vstack([np.zeros(m), u]), axis=0)) <= 0.2 + 1e-12)
        for j in range(m):
            x = u[15:, j]
            M = np.column_stack([x[1:-1], np.ones(x.size - 2)])
            coef = np.linalg.lstsq(M, x[2:] + x[:-2], rcond=None)[0]
            assert np.max(np.abs(M @ coef - x[2:] - x[:-2])) < 1e-9
            assert np.ptp(x) > 0.1  # a sinusoid, not a constant


def test_an_improving_iterate_at_the_deadline_is_kept(monkeypatch):
    # The SDP step reports the deadline with a feasible iterate better than the start: the
    # planner returns that iterate (status deadline), not the start.
    problem = design_problem(0)[0]
    better = plan_ccp(problem, "sdp").u.reshape(-1)
    monkeypatch.setattr(ccp.SDPStep, "solve", lambda self, v, deadline: (ccp.DEADLINE, better.copy()))
    res = plan_ccp(problem, "sdp")
    assert res.status == ccp.DEADLINE
    np.testing.assert_allclose(res.u.reshape(-1), better, atol=1e-12)
    assert len(res.history) == 2
    assert res.history[-1] == pytest.approx(true_objective(problem, better), rel=1e-9)


@pytest.mark.parametrize("method, solver", [("sdp", "ipm"), ("sdp", "clarabel"), ("lp", "ipm"), ("fw", "ipm")])
def test_a_deadline_that_never_comes_changes_nothing(method, solver):
    # An hour away: the solvers get a finite time limit that never binds.
    problem = design_problem(2, H=10)[0]
    free = plan_ccp(problem, method, sdp_solver=solver)
    timed = plan_ccp(problem, method, sdp_solver=solver, deadline=time.perf_counter() + 3600.0)
    assert free.status == timed.status == "optimal"
    np.testing.assert_allclose(timed.u, free.u, atol=1e-9)


def test_pairs_finds_each_row_and_its_exact_negative():
    rng = np.random.default_rng(5)
    r = rng.normal(size=(4, 6))
    A = np.vstack([r[0], r[1], -r[0], r[2], -r[1], r[3], -1.0000001 * r[3]])  # the last: not exact
    i, j = _pairs(A)
    found = {frozenset(p) for p in zip(i.tolist(), j.tolist())}
    assert found == {frozenset((0, 2)), frozenset((1, 4))}
    for a, b in zip(i, j):
        np.testing.assert_array_equal(A[b], -A[a])
    assert i.dtype.kind == j.dtype.kind == "i"
    for empty in (*_pairs(np.zeros((0, 3))), *_pairs(r)):  # no rows; no pairs
        assert empty.size == 0 and empty.dtype.kind == "i"  # usable as (empty) indices


def test_max_step_is_the_largest_step_to_the_boundary_up_to_one():
    x = np.array([1.0, 2.0, 0.5])
    assert _max_step(x, np.array([0.0, 1.0, 2.0])) == 1.0  # no component decreases
    assert _max_step(x, np.array([-4.0, 1.0, -0.25])) == 0.25  # x0 + 0.25 * -4 = 0
    assert _max_step(x, np.array([-0.5, -0.5, -0.1])) == 1.0  # the boundary is beyond a = 1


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


def test_a_trim_return_with_tolerance_admits_the_whole_band():
    # x_3 = 0.25 u_0 + 0.5 u_1 + u_2 from x_0 = 0 must end within 0.2 of 0.
    p = scalar_problem(trim_return=(0,), trim_return_tol=np.array([0.2]))
    for u2, worst in [(-0.1, 0.0), (0.1, 0.0), (-0.2, 0.0), (0.3, 0.1), (-0.5, 0.3)]:
        assert p.constraints.violation(np.array([0.0, 0.0, u2])) == pytest.approx(worst, abs=1e-12)


def test_onto_equalities_is_the_least_norm_correction():
    # Terminal hold (u_2 = u_1) and a pinned input: the result meets every equality and moves
    # v only within the row space of the equalities (the pseudo-inverse projection).
    spec = DesignSpec(horizon=3, u_min=np.array([-1.0, 0.3]), u_max=np.array([1.0, 0.3]),
                      delta_max=np.ones(2), terminal_input_hold=True)
    p = DesignProblem(0.5 * np.eye(2), np.eye(2), 0.01, np.eye(4), np.zeros(2), np.array([0.0, 0.3]), spec)
    v = np.random.default_rng(1).uniform(-1, 1, p.nv)
    w = TraceInverseIPM(p.constraints).onto_equalities(v)
    assert w[4] == pytest.approx(w[2]) and w[5] == pytest.approx(w[3])  # u_2 = u_1
    np.testing.assert_allclose(w[1::2], 0.3)  # the pinned input
    # Independent: project v onto {u_2 = u_1, pinned = 0.3} with the pseudo-inverse.
    Aeq = np.zeros((5, 6))
    Aeq[0, [4, 2]] = 1, -1
    Aeq[1, [5, 3]] = 1, -1
    Aeq[2:, [1, 3, 5]] = np.eye(3)
    beq = np.array([0, 0, 0.3, 0.3, 0.3])
    np.testing.assert_allclose(w, v - np.linalg.pinv(Aeq) @ (Aeq @ v - beq), atol=1e-12)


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


def test_finish_clips_a_plan_into_the_box_on_both_sides():
    p = scalar_problem()
    res = ccp._finish(p, "sdp", "optimal", np.array([-1.0 - 1e-9, 0.2, 1.0 + 1e-9]), 1, time.perf_counter(), [])
    np.testing.assert_array_equal(res.u[:, 0], [-1.0, 0.2, 1.0])


def test_a_clarabel_time_limit_is_reported_as_the_deadline(monkeypatch):
    problem = design_problem(2, H=10)[0]
    sdp = solvers.SchurSDP(problem, problem.constraints)

    class OutOfTime:
        def __init__(self, *args):
            pass

        def solve(self):
            return types.SimpleNamespace(status=clarabel.SolverStatus.MaxTime, x=np.zeros(1000))

    monkeypatch.setattr(solvers.clarabel, "DefaultSolver", OutOfTime)
    C, L = problem.lmi_affine(problem.z_new(problem.hold_plan()))
    assert sdp.solve(C, L, deadline=time.perf_counter() + 3600.0) == (ccp.DEADLINE, None)


@pytest.mark.parametrize("method", ["lp", "fw", "sdp"])
def test_a_deadline_after_the_first_step_returns_that_step(method, monkeypatch):
    # The clock is replaced: "past the deadline" becomes true once the first step has been
    # solved, so the planner must stop at the top of its second iteration.
    problem = design_problem(4, H=10)[0]
    one = plan_ccp(problem, method, max_iters=1)
    stepped = []

    def counted(real):
        def solve(self, *args):
            out = real(self, *args)
            stepped.append(1)
            return out
        return solve

    cls = ccp.SDPStep if method == "sdp" else ccp.LazyLP
    monkeypatch.setattr(cls, "solve", counted(cls.solve))
    monkeypatch.setattr(ccp, "past", lambda deadline: deadline is not None and bool(stepped))
    res = plan_ccp(problem, method, deadline=time.perf_counter() + 3600.0)
    assert res.status == ccp.DEADLINE and res.iterations == 1
    np.testing.assert_allclose(res.u, one.u, atol=1e-12)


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
    assert plan.status == ccp.DEADLINE and plan.iterations == 0
    assert plan.objective == pytest.approx(best, rel=1e-9)


def test_bounds_narrower_than_the_margin_name_the_first_step_where_they_are():
    # sigma_1 = sqrt(0.01) = 0.1, sigma_2 = sqrt(0.01 * 1.25) = 0.1118: with beta = 1.96 the
    # margins are 0.196 and 0.2191, so bounds of +-0.2 first fail at step 2.
    with pytest.raises(InfeasibleDesign, match=re.escape(
            "state 0 bounds [-0.2, 0.2] are narrower than the uncertainty margin beta*sigma = 0.2191 at step 2")):
        scalar_problem(x_min=np.array([-0.2]), x_max=np.array([0.2]))


def test_an_ipm_out_of_time_at_its_start_returns_no_iterate():
    # A deadline already passed: the start is no improvement, so there is nothing to return.
    problem = design_problem(2, H=10)[0]
    v0 = problem.hold_plan()
    C, L = problem.lmi_affine(problem.z_new(v0))
    ipm = TraceInverseIPM(problem.constraints)
    assert ipm.solve(C, L, v0, deadline=time.perf_counter() - 1.0) == (ccp.DEADLINE, None)
    assert ipm.solve(C, L, v0)[0] == "optimal"  # and it was not optimal already


def test_invalid_settings_without_a_usable_slew_limit_move_into_the_box_at_once():
    fit, stats, X, U = two_state_fit()
    settings = PlanSettings(horizon_steps=3, u_min=np.array([1.0]), u_max=np.array([3.0]),
                            delta_max=np.array([np.nan]), dt=0.1)
    plan = plan_inputs("lp", fit, stats.ZZ, Scaling.identity(2, 1), X[:, -1], np.array([5.0]), settings)
    assert plan.status == "invalid"
    np.testing.assert_array_equal(plan.u, np.full((3, 1), 3.0))


def test_a_fallback_that_breaks_the_state_bounds_is_not_feasible():
    # x_0 = 3 is already above x_max = 1 and x_1 >= 0.9 * 3 - 1: no plan keeps the bound.
    fit, stats, X, U = two_state_fit()
    settings = PlanSettings(horizon_steps=4, u_min=-np.ones(1), u_max=np.ones(1), delta_max=np.ones(1),
                            dt=0.1, x_min=np.array([-1.0, -10.0]), x_max=np.array([1.0, 10.0]), beta=0.0)
    plan = plan_inputs("lp", fit, stats.ZZ, Scaling.identity(2, 1), np.array([3.0, 0.0]), U[:, -1], settings)
    assert plan.status == "infeasible" and not plan.feasible
    assert np.max(plan.x[1:, 0]) > 1.0


def test_an_sdp_step_that_fails_first_returns_the_feasible_start(monkeypatch):
    problem = design_problem(2, H=10)[0]
    monkeypatch.setattr(ccp.SDPStep, "solve", lambda self, v, deadline: ("NumericalError", None))
    res = plan_ccp(problem, "sdp")
    assert res.status == ccp.SOLVER_ERROR and res.iterations == 0
    assert "SDP step: NumericalError" in res.message
    start = sinusoid_start(problem, np.random.default_rng(0))
    np.testing.assert_allclose(res.u.reshape(-1), start, atol=1e-12)
    assert problem.constraints.violation(res.u.reshape(-1)) <= 1e-9


def test_a_wrong_warm_start_is_the_whole_message_when_the_planner_has_none():
    fit, stats, X, U = two_state_fit()
    settings = PlanSettings(horizon_steps=6, u_min=-np.ones(1), u_max=np.ones(1), delta_max=np.ones(1), dt=0.1)
    plan = plan_inputs("lp", fit, stats.ZZ, Scaling.identity(2, 1), X[:, -1], U[:, -1], settings,
                       warm_start=np.zeros((3, 1)))
    assert plan.status in USABLE
    assert plan.message == "warm start of shape (3, 1) ignored (expected (6, 1))"


def test_clarabel_gets_the_time_that_is_left(monkeypatch):
    # Half a second left (the clock is replaced): Clarabel runs with that limit and solves.
    problem = design_problem(2, H=10)[0]
    sdp = solvers.SchurSDP(problem, problem.constraints)
    monkeypatch.setattr(solvers, "time_left", lambda deadline: 0.5)
    C, L = problem.lmi_affine(problem.z_new(problem.hold_plan()))
    status, v = sdp.solve(C, L, deadline=123.0)
    assert status == "optimal" and v is not None
    assert sdp.settings.time_limit == 0.5


def test_a_w_past_of_the_wrong_size_is_named():
    with pytest.raises(ValueError, match=re.escape("W_past is (3, 3), expected (2, 2)")):
        DesignProblem(A1, B1, 0.01, np.eye(3), np.zeros(1), np.zeros(1), scalar_problem().spec)


def test_a_nearly_singular_w_hat_counts_as_singular():
    # Eigenvalues 1e-13, 1, 1e3: below 1e-14 of the largest, so no value (the step is halved).
    problem = scalar_problem()
    ipm = TraceInverseIPM(problem.constraints)
    Lt = np.zeros((problem.nv, 2, 2))
    assert ipm._eval(np.diag([1e-13, 1e3]), Lt, np.zeros(problem.nv), 1.0) is None
    W3 = np.diag([1e-13, 1.0, 1e3])
    assert ipm._eval(W3, np.zeros((1, 3, 3)), np.zeros(1), 1.0) is None
    f, g, V = ipm._eval(np.diag([1e-10, 1.0, 1e3]), np.zeros((1, 3, 3)), np.zeros(1), 1.0)
    assert f == pytest.approx(1e10 + 1.0 + 1e-3)


def test_relative_input_bounds_are_about_the_trim():
    s = PlanSettings(horizon_steps=2, u_min=np.array([-1.0, -0.2]), u_max=np.array([2.0, 0.2]),
                     delta_max=np.ones(2), dt=0.1, u_bounds_relative=True, u_trim=np.array([0.5, 3.0]))
    lo, hi = s.input_box()
    np.testing.assert_array_equal(lo, [-0.5, 2.8])
    np.testing.assert_array_equal(hi, [2.5, 3.2])
    lo, hi = dataclasses.replace(s, u_trim=None).input_box()
    np.testing.assert_array_equal(lo, [-1.0, -0.2])
    np.testing.assert_array_equal(hi, [2.0, 0.2])


def test_the_iteration_cap_reaches_the_sdp_after_frank_wolfe():
    # A tolerance nothing meets: the SDP polish runs to its cap, the configured one.
    fit, stats, scaling, X, U, settings, _ = random_case(0)
    s = dataclasses.replace(settings, ccp_max_iters=2, ccp_tol=1e-12)
    plan = plan_inputs("sdp", fit, stats.ZZ, scaling, X[:, -1], U[:, -1], s)
    assert plan.status == "max_iters" and plan.iterations == 2 and len(plan.history) == 3


def test_the_lp_stops_when_tr_w_hat_settles():
    problem = design_problem(0)[0]
    res = plan_ccp(problem, "lp", max_iters=50)
    assert res.status == "optimal" and res.iterations < 50


@pytest.mark.parametrize("tol, target", [(-0.1, None), (np.nan, None), (0.1, np.array([np.inf]))])
def test_a_trim_return_tolerance_must_be_a_number_at_least_zero(tol, target):
    with pytest.raises(ValueError, match="trim return needs finite tolerances >= 0 and a finite target"):
        scalar_problem(trim_return=(0,), trim_return_tol=np.array([tol]), x_target=target)


def test_a_baseline_out_of_time_holds_the_last_input_and_says_so():
    fit, stats, X, U = two_state_fit()
    settings = PlanSettings(horizon_steps=5, u_min=-np.ones(1), u_max=np.ones(1), delta_max=np.ones(1),
                            dt=0.1, deadline_s=1e-9)
    plan = plan_inputs("prbs", fit, stats.ZZ, Scaling.identity(2, 1), X[:, -1], np.array([0.25]), settings)
    assert plan.status == ccp.DEADLINE
    assert plan.message == "deadline before the baseline was drawn; holding the last input"
    np.testing.assert_array_equal(plan.u, np.full((5, 1), 0.25))


def test_plans_that_cannot_be_kept_say_feasible_false_not_none():
    fit, stats, X, U = two_state_fit()
    box = dict(u_min=-np.ones(1), u_max=np.ones(1), delta_max=np.ones(1), dt=0.1, beta=1.96)
    # Bounds narrower than the margin: the baseline is flown as designed, the planner holds.
    narrow = PlanSettings(horizon_steps=6, x_min=np.array([-1e-3, -10.0]), x_max=np.array([1e-3, 10.0]), **box)
    for method in ("prbs", "lp"):
        plan = plan_inputs(method, fit, stats.ZZ, Scaling.identity(2, 1), X[:, -1], U[:, -1], narrow)
        assert plan.feasible is False and plan.to_dict()["feasible"] is False
        assert plan.method == method


def test_no_time_left_means_no_clarabel_solve(monkeypatch):
    problem = design_problem(2, H=10)[0]
    sdp = solvers.SchurSDP(problem, problem.constraints)

    def never(*args):
        raise AssertionError("Clarabel was started with no time left")

    monkeypatch.setattr(solvers.clarabel, "DefaultSolver", never)
    monkeypatch.setattr(solvers, "time_left", lambda deadline: 0.0)
    C, L = problem.lmi_affine(problem.z_new(problem.hold_plan()))
    assert sdp.solve(C, L, deadline=123.0) == (ccp.DEADLINE, None)


def test_the_banner_guard_leaves_stdout_and_stderr_as_they_were(capfd):
    solvers._swallow_highs_banner()
    os.write(1, b"out")
    os.write(2, b"err")
    captured = capfd.readouterr()
    assert captured.out == "out" and captured.err == "err"


def test_an_sdp_step_that_breaks_its_rows_is_not_taken(monkeypatch):
    problem = design_problem(2, H=10)[0]
    bad = problem.constraints.ub + 1e-3  # outside the box (and so some slew rows)
    monkeypatch.setattr(ccp.SDPStep, "solve", lambda self, v, deadline: ("optimal", bad.copy()))
    res = plan_ccp(problem, "sdp")
    assert res.status == ccp.SOLVER_ERROR
    worst = problem.constraints.violation(bad)
    assert res.message == f"SDP step: a step broke its rows by {worst:.2g}; returning the feasible starting plan"
    assert problem.constraints.violation(res.u.reshape(-1)) <= 1e-9


def test_an_sdp_step_that_keeps_the_objective_is_accepted_and_ends_the_run(monkeypatch):
    # A step back to the same plan: the objective did not rise, so it is an accepted iterate
    # (history grows by one) and the relative decrease 0 <= tol stops the run.
    problem = design_problem(2, H=10)[0]
    monkeypatch.setattr(ccp.SDPStep, "solve", lambda self, v, deadline: ("optimal", v.copy()))
    res = plan_ccp(problem, "sdp")
    assert res.status == "optimal" and res.iterations == 1
    assert len(res.history) == 2 and res.history[0] == res.history[1]


def test_one_lp_iteration_is_one_iteration():
    problem = design_problem(0)[0]
    res = plan_ccp(problem, "lp", max_iters=1)
    assert res.iterations == 1 and len(res.history) == 2
    assert res.history[1] < res.history[0]


def test_frank_wolfe_improves_on_its_start():
    # Its line search must find a real decrease: the plan is better than the start by more
    # than the tolerance, and each recorded value is the true objective of its iterate.
    for seed in (0, 2):
        problem = design_problem(seed)[0]
        res = plan_ccp(problem, "fw")
        assert len(res.history) >= 2
        assert res.history[-1] < res.history[0] * (1 - 1e-2)
        assert res.objective == pytest.approx(true_objective(problem, res.u.reshape(-1)), rel=1e-9)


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


@pytest.mark.parametrize("solver", ["clarabel", "ipm"])
def test_constraints_without_a_lazy_mask_are_all_active(solver):
    problem = design_problem(0, H=10, tight=1.0)[0]
    cons = dataclasses.replace(problem.constraints, lazy=None)
    v0 = problem.hold_plan()
    C, L = problem.lmi_affine(problem.z_new(v0))
    if solver == "clarabel":
        s = solvers.SchurSDP(problem, cons)
        status, v = s.solve(C, L)
        ref = solvers.SchurSDP(problem, problem.constraints).solve(C, L)[1]
        atol = 1e-4
    else:
        s = TraceInverseIPM(cons)
        status, v = s.solve(C, L, v0)
        ref = TraceInverseIPM(problem.constraints).solve(C, L, v0)[1]
        atol = 1e-6
    assert s.active.shape == cons.b_ub.shape and s.active.all()
    assert status == "optimal" and cons.violation(v) <= 1e-6
    assert tr_inv(C, L, v) == pytest.approx(tr_inv(C, L, ref), rel=atol)


def test_an_lp_that_fails_at_its_first_step_returns_the_start_under_its_own_name(monkeypatch):
    problem = design_problem(2, H=10)[0]
    monkeypatch.setattr(ccp.LazyLP, "solve", lambda self, cost, deadline=None: ("Time limit reached", None))
    res = plan_ccp(problem, "lp")
    assert (res.method, res.status, res.iterations) == ("lp", ccp.SOLVER_ERROR, 0)
    assert res.message == "HiGHS: Time limit reached"
    np.testing.assert_allclose(res.u.reshape(-1), sinusoid_start(problem, np.random.default_rng(0)), atol=1e-12)


@pytest.mark.parametrize("method", ["fw", "dopt", "lp", "sdp"])
def test_planning_raises_no_warnings(method):
    problem = design_problem(0)[0]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        res = plan_ccp(problem, method)
    assert res.ok


def test_highs_gets_the_time_that_is_left(monkeypatch):
    problem = design_problem(2, H=10)[0]
    lp = solvers.LinearProgram(problem.constraints)
    monkeypatch.setattr(solvers, "time_left", lambda deadline: 0.5)
    status, v = lp.solve(np.zeros(problem.nv), deadline=123.0)
    assert status == "optimal" and v is not None
    assert lp._h.getOptionValue("time_limit")[1] == 0.5


def test_the_chosen_sdp_solver_is_the_one_used(monkeypatch):
    def no_ipm(*args, **kwargs):
        raise AssertionError("the IPM was built although Clarabel was chosen")

    problem = design_problem(2, H=10)[0]
    monkeypatch.setattr(ccp, "TraceInverseIPM", no_ipm)
    res = plan_ccp(problem, "sdp", sdp_solver="clarabel")
    assert res.status == "optimal" and res.history[-1] < res.history[0]


def test_clarabel_takes_over_a_step_the_ipm_cannot_finish(monkeypatch):
    # Terminal hold: an equality row, so the Clarabel step is also put back onto it.
    problem = design_problem(0, H=10, terminal_input_hold=True)[0]
    monkeypatch.setattr(ccp.TraceInverseIPM, "solve", lambda self, C, L, v0, deadline=None: ("numerical_error", None))
    res = plan_ccp(problem, "sdp")
    assert res.status == "optimal" and res.history[-1] < res.history[0]
    np.testing.assert_allclose(res.u[-1], res.u[-2], atol=1e-9)
    assert problem.constraints.violation(res.u.reshape(-1)) <= 1e-7


def test_a_linear_algebra_failure_is_named_in_the_status_message():
    # Frank-Wolfe needs W^-1, which does not exist here (two columns, W_past = 0, d = 3).
    spec = DesignSpec(horizon=2, u_min=-np.ones(1), u_max=np.ones(1), delta_max=np.ones(1))
    p = DesignProblem(np.diag([0.9, 0.5]), np.array([[1.0], [0.5]]), 0.01, np.zeros((3, 3)),
                      np.zeros(2), np.zeros(1), spec)
    res = plan_ccp(p, "fw")
    assert res.status == ccp.SOLVER_ERROR and res.message == "LinAlgError: Singular matrix"


def test_the_sinusoid_start_stays_in_its_band_below_nyquist():
    # With a slew limit that never binds, each input's frequency is drawn from [0.1, 0.5]
    # cycles a sample (0.2-1.0 of Nyquist).  A sampled sinusoid's recurrence gives cos(2 pi f)
    # and so its frequency folded into [0, 0.5]: a draw above Nyquist would fold to near 0
    # (f = 1 is a constant), which this band rules out.
    m, H = 3, 200
    spec = DesignSpec(horizon=H, u_min=-np.ones(m), u_max=np.ones(m), delta_max=50.0 * np.ones(m))
    p = DesignProblem(0.5 * np.eye(2), np.ones((2, m)), 0.01, np.eye(2 + m), np.zeros(2), np.zeros(m), spec)
    folded = []
    for seed in range(40):
        u = sinusoid_start(p, np.random.default_rng(seed)).reshape(H, m)
        for j in range(m):
            x = u[5:, j]
            M = np.column_stack([x[1:-1], np.ones(x.size - 2)])
            two_cos = np.linalg.lstsq(M, x[2:] + x[:-2], rcond=None)[0][0]
            folded.append(np.arccos(np.clip(two_cos / 2, -1, 1)) / (2 * np.pi))
    folded = np.array(folded)
    assert folded.min() >= 0.1 - 1e-6 and folded.max() <= 0.5 + 1e-6
    assert np.ptp(folded) > 0.2  # the draws spread over the band


def record_plan_ccp(monkeypatch) -> list[dict]:
    """The arguments (defaults filled in) of every planner.plan_ccp call from now on."""
    seen = []
    real = planner.plan_ccp

    def recording(*args, **kw):
        bound = inspect.signature(real).bind(*args, **kw)
        bound.apply_defaults()
        seen.append(bound.arguments)
        return real(*args, **kw)

    monkeypatch.setattr(planner, "plan_ccp", recording)
    return seen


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


def test_every_input_pinned_with_an_empty_row_returns_the_pinned_plan():
    # An inequality row with no entries (a trim return on a state no input moves) and every
    # input pinned: the IPM still has one slack to drive and must return the pinned values.
    nv = 3
    pin = np.array([0.2, -0.1, 0.5])
    cons = LinearConstraints(A_ub=np.zeros((1, nv)), b_ub=np.array([1.0]), A_eq=np.zeros((0, nv)),
                             b_eq=np.zeros(0), lb=pin.copy(), ub=pin.copy())
    L = np.zeros((2, 2, nv))
    L[0, 0, 0] = L[1, 1, 1] = 1.0
    status, v = TraceInverseIPM(cons).solve(np.eye(2), L, np.zeros(nv))
    assert status == "optimal"
    np.testing.assert_allclose(v, pin, atol=1e-12)


def test_a_box_narrower_than_pair_width_relative_to_its_bounds_is_pinned():
    # Width 1e-9 at bounds near 10: below PAIR_WIDTH (1e-10) times 1 + |lb| + |ub| = 21, so the
    # input is an equality at the box's centre.  As an inequality pair 1e-9 wide the IPM has
    # no interior to work in and does not converge (measured: max_iters).
    lb, ub = np.array([10.0, -1.0, -1.0]), np.array([10.0 + 1e-9, 1.0, 1.0])
    cons = LinearConstraints(A_ub=np.zeros((0, 3)), b_ub=np.zeros(0), A_eq=np.zeros((0, 3)),
                             b_eq=np.zeros(0), lb=lb, ub=ub)
    L = np.zeros((2, 2, 3))
    L[0, 0, 0], L[1, 1, 1], L[0, 0, 2] = 0.01, 1.0, 0.5
    L[0, 1, 2] = L[1, 0, 2] = 0.3
    status, v = TraceInverseIPM(cons).solve(0.1 * np.eye(2), L, np.array([10.0, 0.0, 0.0]))
    assert status == "optimal"
    assert v[0] == pytest.approx(0.5 * (lb[0] + ub[0]), abs=1e-12)
    assert np.all(v[1:] >= lb[1:] - 1e-9) and np.all(v[1:] <= ub[1:] + 1e-9)
