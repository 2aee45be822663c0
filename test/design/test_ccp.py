"""The convex-concave planners of design/ccp.py: starts, the SDP, LP and Frank-Wolfe loops, their stopping
rules, deadlines and fallbacks.

Each test checks a documented behaviour against a hand-worked system or an independent computation (numpy
recomputation of the objective, tr W_hat, log det), never against the planner's own output; deadlines and
solver failures are reached by replacing the clock or the solver with monkeypatch, never by timing."""

import dataclasses
import time
import warnings

import numpy as np
import pytest
from support.design_cases import (
    design_problem,
    linearisation_points,
    random_case,
    scalar_problem,
    tr_inv,
    true_objective,
)

from input_design_ros.design import ccp, status
from input_design_ros.design.ccp import LazyLP, SDPStep, feasible_start, frank_wolfe, plan_ccp, sinusoid_start
from input_design_ros.design.planner import plan_inputs
from input_design_ros.design.problem import DesignProblem, DesignSpec, InfeasibleDesign
from input_design_ros.design.solvers import LinearProgram
from input_design_ros.design.status import DEADLINE, INFEASIBLE, MAX_ITERS, SOLVER_ERROR, USABLE
from input_design_ros.design.trace_inverse_ipm import TraceInverseIPM

# -- starts --------------------------------------------------------------------------------------------------------

# Found by mutation sample 13 (ccp feasible_start__mutmut_21, feasible_start__mutmut_28).
def test_feasible_start_prefers_the_earlier_of_two_equally_good_candidates():
    # x_0 = 0 and u_prev = 0: Zn = E v, so W (and the objective) are the same for v and -v.
    problem = scalar_problem(H=3)
    v = np.array([0.7, -0.2, 0.4])
    assert true_objective(problem, v) == true_objective(problem, -v)
    for first in (v, -v):
        status, best = feasible_start(problem, LazyLP(problem.constraints), [first, -first])
        assert status == "optimal"
        np.testing.assert_array_equal(best, first)


# Found by mutation sample 18 (ccp feasible_start__mutmut_5).
def test_a_candidate_outside_the_box_is_clipped_into_it_before_it_is_judged():
    # Box [-1, 1], slew limit 2 from 0: each candidate is feasible once clipped (steps of at
    # most 1.2), so it is the start (not an LP point).
    problem = scalar_problem(H=3)
    for c, start in (([-1.5, 0.2, 0.4], [-1.0, 0.2, 0.4]), ([0.3, 1.5, 0.6], [0.3, 1.0, 0.6])):
        status, v = feasible_start(problem, LazyLP(problem.constraints), [c])
        assert status == "optimal"
        np.testing.assert_array_equal(v, start)


# Found by mutation sample 13 (ccp feasible_start__mutmut_21, feasible_start__mutmut_28).
def test_feasible_start_passes_the_deadline_to_its_lp():
    # No candidate: the start comes from the LP, which must get the (passed) deadline.
    problem = scalar_problem(H=3)
    assert feasible_start(problem, LazyLP(problem.constraints), [], deadline=-1.0) == (DEADLINE, None)


# Found by mutation sample 12 (the first sampled run of design/).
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


# Found by mutation sample 13 (ccp sinusoid_start__mutmut_45).
def test_the_sinusoid_start_draws_a_frequency_for_each_input():
    # Slew 10 never binds and the box is wide: each input is mid + a sin(w t + phi) exactly,
    # so u[t+1] + u[t-1] = 2 cos(w) u[t] + const gives each input's own w.
    m, H = 3, 40
    spec = DesignSpec(horizon=H, u_min=-np.ones(m), u_max=np.ones(m), delta_max=10 * np.ones(m))
    p = DesignProblem(0.5 * np.eye(2), np.ones((2, m)), 0.01, np.eye(2 + m), np.zeros(2), np.zeros(m), spec)
    for seed in range(3):
        u = sinusoid_start(p, np.random.default_rng(seed)).reshape(H, m)
        cosw = []
        for j in range(m):
            x = u[:, j]
            M = np.column_stack([x[1:-1], np.ones(H - 2)])
            coef = np.linalg.lstsq(M, x[2:] + x[:-2], rcond=None)[0]
            assert np.max(np.abs(M @ coef - x[2:] - x[:-2])) < 1e-9
            cosw.append(coef[0] / 2)
        assert np.min(np.abs(np.diff(np.sort(cosw)))) > 1e-6  # three different frequencies
        # ... and its own phase: x = c + p sin(w t) + q cos(w t) at that w, phase atan2(q, p).
        t = np.arange(H)
        phases = []
        for j, cw in enumerate(cosw):
            w = np.arccos(cw)
            M = np.column_stack([np.ones(H), np.sin(w * t), np.cos(w * t)])
            _, ps, qs = np.linalg.lstsq(M, u[:, j], rcond=None)[0]
            phases.append(np.arctan2(qs, ps))
        gaps = np.abs(np.angle(np.exp(1j * (np.array(phases)[:, None] - np.array(phases)[None, :]))))
        assert np.min(gaps[np.triu_indices(m, 1)]) > 1e-3, phases


# Found by mutation sample 12 (the first sampled run of design/).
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


# Found by mutation sample 16 (ccp sinusoid_start__mutmut_4, sinusoid_start__mutmut_64).
def test_the_sinusoid_start_swings_each_input_over_30_to_100_percent_of_its_half_box():
    # The reference's start: per input a sinusoid about the box centre with an amplitude drawn
    # from 30-100 % of the half-width.  Box [-2, 4] (centre 1, half-width 3), no slew limit in
    # the way (delta 100), u_prev at the centre; 200 steps reach each sinusoid's peak.
    spec = DesignSpec(horizon=200, u_min=np.array([-2.0, -2.0]), u_max=np.array([4.0, 4.0]),
                      delta_max=np.full(2, 100.0))
    problem = DesignProblem(np.array([[0.5]]), np.ones((1, 2)), 0.01, np.eye(3), np.zeros(1),
                            np.ones(2), spec)
    peaks = []
    for seed in range(10):
        u = sinusoid_start(problem, np.random.default_rng(seed)).reshape(200, 2)
        assert np.all(u >= -2.0) and np.all(u <= 4.0)
        peaks.append(np.max(np.abs(u - 1.0), axis=0) / 3.0)
    peaks = np.array(peaks)
    assert peaks.max() <= 1.0 + 1e-12
    assert peaks.min() >= 0.3 * 0.9  # a sampled sinusoid's peak is within 10 % of its amplitude here
    assert np.ptp(peaks) > 0.2  # the amplitudes are drawn, not fixed


# -- every method: raw outputs, warnings, time, the plan's box -----------------------------------------------------

def test_lp_and_frank_wolfe_raw_outputs_meet_their_rows():
    for seed in range(4):
        problem, settings, _ = design_problem(seed, H=15)
        for method in ("lp", "fw"):
            res = plan_ccp(problem, method, [])
            assert res.ok and res.solver_violation <= 1e-7, (method, res.solver_violation)


# Found by mutation sample 12 (the first sampled run of design/).
@pytest.mark.parametrize("method", ["fw", "dopt", "lp", "sdp"])
def test_planning_raises_no_warnings(method):
    problem = design_problem(0)[0]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        res = plan_ccp(problem, method)
    assert res.ok


# Found by mutation sample 14 (ccp _finish__mutmut_31).
def test_a_plan_reports_the_time_it_took():
    problem = design_problem(2, H=8)[0]
    for method in ("sdp", "lp", "fw"):
        t0 = time.perf_counter()
        res = plan_ccp(problem, method)
        took = time.perf_counter() - t0
        assert 0.0 < res.solve_time_s <= took


# Found by mutation sample 12 (the first sampled run of design/).
def test_finish_clips_a_plan_into_the_box_on_both_sides():
    p = scalar_problem()
    res = ccp._finish(p, "sdp", "optimal", np.array([-1.0 - 1e-9, 0.2, 1.0 + 1e-9]), 1, time.perf_counter(), [])
    np.testing.assert_array_equal(res.u[:, 0], [-1.0, 0.2, 1.0])


# Found by mutation sample 12 (the first sampled run of design/).
def test_an_unknown_sdp_solver_is_named_with_the_choices():
    with pytest.raises(ValueError, match=r"^unknown sdp_solver 'mosek'; choose from ipm, clarabel$"):
        plan_ccp(scalar_problem(), "sdp", sdp_solver="mosek")


# Found by mutation sample 13 (ccp plan_ccp__mutmut_97, plan_ccp__mutmut_116).
def test_the_default_iteration_caps_are_the_documented_ones(monkeypatch):
    # README: default 10 sdp, 3 lp.  tol < 0 never converges, and an SDP step that returns
    # its own linearisation point never raises the objective.
    problem = design_problem(2, H=8)[0]
    res = plan_ccp(problem, "lp", tol=-1.0)
    assert (res.status, res.iterations) == (MAX_ITERS, 3)
    monkeypatch.setattr(ccp.SDPStep, "solve", lambda self, v, deadline: ("optimal", v.copy()))
    res = plan_ccp(problem, "sdp", tol=-1.0)
    assert (res.status, res.iterations) == (MAX_ITERS, 10)
    assert len(res.history) == 11


# -- the SDP planner -----------------------------------------------------------------------------------------------

@pytest.mark.parametrize("seed", range(6))
def test_sdp_iterates_never_increase_the_true_objective(seed):
    fit, stats, scaling, X, U, settings, _ = random_case(seed, state_bounds=False)
    # Start from the reference's sinusoid so the procedure has work to do.
    s = dataclasses.replace(settings, sdp_init="sinusoid", ccp_tol=1e-6)
    plan = plan_inputs("sdp", fit, stats.ZZ, scaling, X[:, -1], U[:, -1], s)
    h = np.array(plan.history)
    assert len(h) >= 2
    assert np.all(np.diff(h) <= 1e-9 * h[:-1]), h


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


# Found by mutation sample 12 (the first sampled run of design/).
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


# Found by mutation sample 12 (the first sampled run of design/).
def test_an_sdp_step_that_keeps_the_objective_is_accepted_and_ends_the_run(monkeypatch):
    # A step back to the same plan: the objective did not rise, so it is an accepted iterate
    # (history grows by one) and the relative decrease 0 <= tol stops the run.
    problem = design_problem(2, H=10)[0]
    monkeypatch.setattr(ccp.SDPStep, "solve", lambda self, v, deadline: ("optimal", v.copy()))
    res = plan_ccp(problem, "sdp")
    assert res.status == "optimal" and res.iterations == 1
    assert len(res.history) == 2 and res.history[0] == res.history[1]


# Found by mutation sample 13 (ccp SDPStep.__init____mutmut_2, SDPStep.solve__mutmut_22, SDPStep.solve__mutmut_26).
def test_sdp_step_defaults_to_the_ipm_and_records_clarabel_by_name():
    problem, settings, _ = design_problem(1, H=8)
    v = linearisation_points(problem, settings, count=1)[0]
    ipm_step, clarabel_step = SDPStep(problem), SDPStep(problem, "clarabel")
    st1, v1 = ipm_step.solve(v, None)
    st2, v2 = clarabel_step.solve(v, None)
    assert (st1, st2) == ("optimal", "optimal")
    assert ipm_step.used == ["ipm"] and clarabel_step.used == ["clarabel"]
    C, L = problem.lmi_affine(problem.z_new(v))
    assert tr_inv(C, L, v1) == pytest.approx(tr_inv(C, L, v2), rel=1e-5)


# Found by mutation sample 12 (the first sampled run of design/).
def test_the_chosen_sdp_solver_is_the_one_used(monkeypatch):
    def no_ipm(*args, **kwargs):
        raise AssertionError("the IPM was built although Clarabel was chosen")

    problem = design_problem(2, H=10)[0]
    monkeypatch.setattr(ccp, "TraceInverseIPM", no_ipm)
    res = plan_ccp(problem, "sdp", sdp_solver="clarabel")
    assert res.status == "optimal" and res.history[-1] < res.history[0]


# Found by mutation sample 12 (the first sampled run of design/).
def test_clarabel_takes_over_a_step_the_ipm_cannot_finish(monkeypatch):
    # Terminal hold: an equality row, so the Clarabel step is also put back onto it.
    problem = design_problem(0, H=10, terminal_input_hold=True)[0]
    monkeypatch.setattr(ccp.TraceInverseIPM, "solve", lambda self, C, L, v0, deadline=None: ("numerical_error", None))
    res = plan_ccp(problem, "sdp")
    assert res.status == "optimal" and res.history[-1] < res.history[0]
    np.testing.assert_allclose(res.u[-1], res.u[-2], atol=1e-9)
    assert problem.constraints.violation(res.u.reshape(-1)) <= 1e-7


# Found by mutation sample 12 (the first sampled run of design/).
def test_an_sdp_step_that_breaks_its_rows_is_not_taken(monkeypatch):
    problem = design_problem(2, H=10)[0]
    bad = problem.constraints.ub + 1e-3  # outside the box (and so some slew rows)
    monkeypatch.setattr(ccp.SDPStep, "solve", lambda self, v, deadline: ("optimal", bad.copy()))
    res = plan_ccp(problem, "sdp")
    assert res.status == status.SOLVER_ERROR
    worst = problem.constraints.violation(bad)
    assert res.message == f"SDP step: a step broke its rows by {worst:.2g}; returning the feasible starting plan"
    assert problem.constraints.violation(res.u.reshape(-1)) <= 1e-9


# Found by mutation sample 18 (ccp _ccp_lp__mutmut_112, _ccp_sdp__mutmut_82).
def test_an_sdp_whose_later_step_fails_ends_optimal_at_its_last_iterate(monkeypatch):
    # The first SDP step succeeds, the second (replaced) fails: the first step's iterate is the
    # plan, converged as far as the solver could take it.
    problem = design_problem(2, H=8)[0]
    real, steps = SDPStep.solve, []

    def second_fails(self, v, deadline):
        if steps:
            return "numerical_error", None
        steps.append(real(self, v, deadline))
        return steps[0]

    monkeypatch.setattr(SDPStep, "solve", second_fails)
    res = plan_ccp(problem, "sdp", max_iters=5, tol=0.0)
    assert (res.status, res.iterations) == ("optimal", 2)
    np.testing.assert_allclose(res.u.reshape(-1), np.clip(steps[0][1], problem.constraints.lb, problem.constraints.ub))


# -- the LP planner ------------------------------------------------------------------------------------------------

# Found by mutation sample 12 (the first sampled run of design/).
def test_one_lp_iteration_is_one_iteration():
    problem = design_problem(0)[0]
    res = plan_ccp(problem, "lp", max_iters=1)
    assert res.iterations == 1 and len(res.history) == 2
    assert res.history[1] < res.history[0]


# Found by mutation sample 13 (ccp _ccp_lp__mutmut_40, _ccp_lp__mutmut_69, _ccp_lp__mutmut_86).
def test_one_lp_iteration_that_leaves_w_singular_says_so():
    # Two new columns cannot make a 3 x 3 information matrix from zero invertible.
    spec = DesignSpec(horizon=2, u_min=-np.ones(1), u_max=np.ones(1), delta_max=np.ones(1))
    p = DesignProblem(np.diag([0.9, 0.5]), np.array([[1.0], [0.5]]), 0.01, np.zeros((3, 3)),
                      np.zeros(2), np.zeros(1), spec)
    res = plan_ccp(p, "lp", max_iters=1)
    assert res.status == MAX_ITERS and res.iterations == 1
    assert "non-singular" in res.message


# Found by mutation sample 12 (the first sampled run of design/).
def test_an_lp_plan_that_never_makes_w_invertible_says_so_with_a_usable_status():
    # Two new columns cannot make a 3 x 3 information matrix from zero invertible.
    spec = DesignSpec(horizon=2, u_min=-np.ones(1), u_max=np.ones(1), delta_max=np.ones(1))
    p = DesignProblem(np.diag([0.9, 0.5]), np.array([[1.0], [0.5]]), 0.01, np.zeros((3, 3)),
                      np.zeros(2), np.zeros(1), spec)
    res = plan_ccp(p, "lp")
    assert res.status in USABLE
    assert "non-singular" in res.message
    assert res.objective == np.inf


# Found by mutation sample 18 (ccp _ccp_lp__mutmut_112, _ccp_sdp__mutmut_82).
def test_an_lp_whose_every_iterate_leaves_w_singular_keeps_its_start_and_says_so(monkeypatch):
    # The objective (replaced) is inf at every LP iterate: no iterate is kept, the start is.
    problem = scalar_problem(H=3)
    v0 = np.array([0.5, 0.0, -0.5])
    f0 = problem.objective(v0)
    monkeypatch.setattr(problem, "objective", lambda v: f0 if np.array_equal(v, v0) else np.inf)
    res = ccp._ccp_lp(problem, LazyLP(problem.constraints), v0, 2, 1e-3, 0.0, None)
    np.testing.assert_array_equal(res.u.reshape(-1), v0)
    assert res.message == "no LP iterate gave a non-singular information matrix"


# Found by mutation sample 12 (the first sampled run of design/).
def test_the_lp_stops_when_tr_w_hat_settles():
    problem = design_problem(0)[0]
    res = plan_ccp(problem, "lp", max_iters=50)
    assert res.status == "optimal" and res.iterations < 50


def _record_lp(monkeypatch):
    """Wrap LinearProgram.solve: record (cost, deadline, status, v) of every call."""
    calls = []
    orig = LinearProgram.solve

    def solve(self, cost, deadline=None):
        st, v = orig(self, cost, deadline)
        calls.append((np.array(cost, float), deadline, st, None if v is None else v.copy()))
        return st, v

    monkeypatch.setattr(LinearProgram, "solve", solve)
    return calls


# Found by mutation sample 13 (ccp _ccp_lp__mutmut_40, _ccp_lp__mutmut_69, _ccp_lp__mutmut_86).
def test_the_lp_planner_stops_exactly_when_tr_w_hat_settles(monkeypatch):
    # tr W_hat = |Z0 + E v|_F^2 recomputed for each LP iterate: the run ends "optimal" at the
    # first iterate whose tr W_hat is within tol of the previous one, and not before.  Cases
    # whose LP iterates keep moving for 3-4 steps (measured), not just repeat at step 2.
    for seed, kw in [(4, dict(H=8, tight=1.3)), (6, dict(H=8)), (2, dict(H=20))]:
        calls = _record_lp(monkeypatch)
        problem = design_problem(seed, **kw)[0]
        tol = 1e-3
        res = plan_ccp(problem, "lp", max_iters=12, tol=tol)
        steps = [v for cost, *_, v in calls if np.any(cost)]  # not the zero-cost feasible start
        trw = [float(np.sum((problem.Z0 + problem.E @ v) ** 2)) for v in steps]
        settled = [abs(b - a) <= tol * abs(a) for a, b in zip(trw, trw[1:])]
        assert not any(settled[:-1])
        assert (res.status == "optimal") == (bool(settled) and settled[-1])
        assert res.iterations == len(steps)
        monkeypatch.undo()


# Found by mutation sample 13 (ccp _ccp_lp__mutmut_40, _ccp_lp__mutmut_69, _ccp_lp__mutmut_86).
def test_an_lp_iterate_that_breaks_its_rows_is_not_taken(monkeypatch):
    problem = scalar_problem(H=3)
    monkeypatch.setattr(LinearProgram, "solve", lambda self, cost, deadline=None:
                        ("optimal", np.full(problem.nv, 5.0)))  # outside the box |u| <= 1
    res = plan_ccp(problem, "lp")
    start = np.clip(sinusoid_start(problem, np.random.default_rng(0)), -1, 1)
    assert res.status in USABLE
    np.testing.assert_allclose(res.u.reshape(-1), start, atol=1e-12)


# -- Frank-Wolfe ---------------------------------------------------------------------------------------------------

# Found by mutation sample 12 (the first sampled run of design/).
def test_frank_wolfe_improves_on_its_start():
    # Its line search must find a real decrease: the plan is better than the start by more
    # than the tolerance, and each recorded value is the true objective of its iterate.
    for seed in (0, 2):
        problem = design_problem(seed)[0]
        res = plan_ccp(problem, "fw")
        assert len(res.history) >= 2
        assert res.history[-1] < res.history[0] * (1 - 1e-2)
        assert res.objective == pytest.approx(true_objective(problem, res.u.reshape(-1)), rel=1e-9)


def _start(problem):
    return feasible_start(problem, LazyLP(problem.constraints),
                          [sinusoid_start(problem, np.random.default_rng(0))])[1]


# Found by mutation sample 13 (ccp frank_wolfe__mutmut_2, frank_wolfe__mutmut_16, frank_wolfe__mutmut_99).
def test_frank_wolfe_by_default_minimises_the_trace_and_says_max_iters_at_its_cap():
    problem = design_problem(0, H=8)[0]
    v0 = _start(problem)
    res = frank_wolfe(problem, LazyLP(problem.constraints), v0, 2, 0.0, 0.0)
    assert res.method == "fw"
    assert res.status == MAX_ITERS and res.iterations == 2
    assert res.history[0] == pytest.approx(true_objective(problem, v0), rel=1e-12)
    assert true_objective(problem, res.u.reshape(-1)) < true_objective(problem, v0)


def _logdet(problem, v):
    Zn = problem.Z0 + problem.E @ v
    sign, ld = np.linalg.slogdet(problem.W_past + Zn @ Zn.T)
    assert sign > 0
    return ld


# Found by mutation sample 13 (ccp _criterion__mutmut_18, _criterion__mutmut_28).
@pytest.mark.parametrize("seed", [0, 3])
def test_d_optimal_frank_wolfe_raises_log_det_w(seed):
    problem = design_problem(seed, H=8)[0]
    res = plan_ccp(problem, "dopt")
    assert res.ok and res.iterations >= 1
    assert _logdet(problem, res.u.reshape(-1)) > _logdet(problem, _start(problem)) + 1e-3


# Found by mutation sample 18 (ccp _criterion__mutmut_25, _criterion__mutmut_30).
@pytest.mark.parametrize("criterion", ["fw", "dopt"])
def test_frank_wolfe_gives_its_lp_the_gradient_of_its_criterion(criterion, monkeypatch):
    # The LP's cost at each iterate is the gradient of the criterion in v (A: sigma2 tr W^-1,
    # D: -log det W of W = W_past + Zn Zn^T), checked by central differences.
    problem = design_problem(4, H=6)[0]
    seen = []
    real = LazyLP.solve

    def spy(self, cost, deadline=None):
        seen.append(np.array(cost, float))
        return real(self, cost, deadline)

    monkeypatch.setattr(LazyLP, "solve", spy)
    lp = LazyLP(problem.constraints)
    _, v0 = feasible_start(problem, lp, [sinusoid_start(problem, np.random.default_rng(1))])

    def crit(v):
        if criterion == "fw":
            return true_objective(problem, v)
        Zn = problem.z_new(v)
        return -float(np.linalg.slogdet(problem.W_past + Zn @ Zn.T)[1])

    frank_wolfe(problem, lp, v0, 1, 0.0, 0.0, criterion=criterion)
    h = 1e-6
    numeric = np.array([(crit(v0 + h * e) - crit(v0 - h * e)) / (2 * h) for e in np.eye(problem.nv)])
    np.testing.assert_allclose(seen[0], numeric, rtol=1e-5, atol=1e-7 * np.abs(numeric).max())


def _crit(problem, criterion, v):
    return -_logdet(problem, v) if criterion == "dopt" else true_objective(problem, v)


# Found by mutation sample 13 (ccp _criterion__mutmut_18, _criterion__mutmut_28).
@pytest.mark.parametrize("criterion", ["fw", "dopt"])
def test_each_frank_wolfe_vertex_minimises_the_criterions_gradient_over_the_polytope(monkeypatch, criterion):
    # The gradient by central differences of the criterion recomputed with numpy, the
    # minimum of g . x over every row by scipy's linprog: the vertex the planner steps to must
    # reach that minimum.
    from scipy.optimize import linprog

    for seed in (0, 3):
        problem = design_problem(seed, H=8)[0]
        cons = problem.constraints
        v0 = _start(problem)
        calls = _record_lp(monkeypatch)
        plan_ccp(problem, criterion, max_iters=1, tol=0.0)
        monkeypatch.undo()
        s = calls[-1][3]
        h = 1e-6
        g = np.array([(_crit(problem, criterion, v0 + h * e) - _crit(problem, criterion, v0 - h * e)) / (2 * h)
                      for e in np.eye(problem.nv)])
        ref = linprog(g, A_ub=cons.A_ub, b_ub=cons.b_ub, A_eq=cons.A_eq if cons.b_eq.size else None,
                      b_eq=cons.b_eq if cons.b_eq.size else None, bounds=list(zip(cons.lb, cons.ub)),
                      method="highs")
        assert ref.status == 0
        spread = float(np.abs(g) @ (cons.ub - cons.lb))
        assert g @ s <= ref.fun + 1e-6 * spread


# Found by mutation sample 13 (ccp frank_wolfe__mutmut_2, frank_wolfe__mutmut_16, frank_wolfe__mutmut_99).
@pytest.mark.parametrize("criterion", ["fw", "dopt"])
def test_the_frank_wolfe_line_search_is_exact(monkeypatch, criterion):
    # Step k from v_(k-1) towards the LP vertex s_k: v_k must minimise the criterion
    # (recomputed with numpy) over the segment, to the line search's 1e-4 in the step.
    for seed in (0, 1, 2):
        problem = design_problem(seed, H=8)[0]
        v_prev = _start(problem)
        for k in range(1, 5):
            calls = _record_lp(monkeypatch)
            res = plan_ccp(problem, criterion, max_iters=k, tol=0.0)
            monkeypatch.undo()
            if res.iterations < k:
                break
            s, v_k = calls[-1][3], res.u.reshape(-1)
            values = [_crit(problem, criterion, v_prev + g * (s - v_prev)) for g in np.linspace(0.0, 1.0, 1001)]
            assert _crit(problem, criterion, v_k) <= min(values) + 1e-7 * abs(min(values))
            v_prev = v_k


# Found by mutation sample 15 (ccp frank_wolfe__mutmut_123).
def test_frank_wolfe_stops_at_the_first_iterate_that_improves_by_less_than_a_tenth_of_tol(monkeypatch):
    # tr Gamma recomputed with numpy for each iterate (the plan of a run capped at k steps is
    # its k-th iterate): the run ends "optimal" at the first iterate whose relative improvement
    # is at most tol / 10, solves no LP after it, and well before its cap of 50 iterations.
    tol = 1e-2
    for seed, kw in [(0, dict(H=8)), (4, dict(H=8, tight=1.3)), (0, dict(H=20))]:
        problem = design_problem(seed, **kw)[0]
        calls = _record_lp(monkeypatch)
        res = plan_ccp(problem, "fw", max_iters=50, tol=tol)
        steps = sum(1 for cost, *_ in calls if np.any(cost))  # not the zero-cost feasible start
        monkeypatch.undo()
        f = [true_objective(problem, _start(problem))]
        f += [true_objective(problem, plan_ccp(problem, "fw", max_iters=k, tol=0.0).u.reshape(-1))
              for k in range(1, res.iterations + 1)]
        rel = [(a - b) / abs(a) for a, b in zip(f, f[1:])]
        assert res.status == "optimal" and res.iterations < 50
        assert rel[-1] <= 0.1 * tol and all(r > 0.1 * tol for r in rel[:-1])
        assert steps == res.iterations == len(res.history) - 1


# Found by mutation sample 18 (ccp frank_wolfe__mutmut_58).
def test_frank_wolfe_keeps_its_iterate_when_the_lp_vertex_breaks_the_rows(monkeypatch):
    # HiGHS outside its tolerance (a vertex 0.5 outside the box, replaced): every iterate so far
    # is feasible, so Frank-Wolfe stops with the last one as its plan.
    problem = scalar_problem(H=3)
    v0 = np.array([0.5, 0.0, -0.5])
    monkeypatch.setattr(LazyLP, "solve", lambda self, cost, deadline=None: ("optimal", np.full(3, 1.5)))
    res = frank_wolfe(problem, LazyLP(problem.constraints), v0, 5, 1e-6, 0.0)
    np.testing.assert_array_equal(res.u.reshape(-1), v0)
    assert res.iterations == 1 and res.history == [pytest.approx(problem.objective(v0))]


# -- a first step that fails ---------------------------------------------------------------------------------------

# Found by mutation sample 15 (ccp _ccp_sdp__mutmut_82, _ccp_lp__mutmut_52).
@pytest.mark.parametrize("method, step, word, message", [
    ("sdp", "SDPStep", "NumericalError", "SDP step: NumericalError; returning the feasible starting plan"),
    ("lp", "LazyLP", "Solve error", "HiGHS: Solve error"),
])
def test_a_first_step_that_fails_returns_the_feasible_start_as_that_planners_solver_error(
        monkeypatch, method, step, word, message):
    # The start is feasible (no LP needed for it), the solver's first step fails: the plan is the
    # start, under the planner's own name, with the start's objective as its one history entry.
    problem = design_problem(2, H=8)[0]
    start = _start(problem)
    monkeypatch.setattr(getattr(ccp, step), "solve", lambda self, *a, **k: (word, None))
    res = plan_ccp(problem, method)
    assert (res.method, res.status, res.message, res.iterations) == (method, SOLVER_ERROR, message, 0)
    np.testing.assert_allclose(res.u.reshape(-1), start, atol=1e-12)
    assert isinstance(res.history, list) and len(res.history) == 1
    assert res.history[0] == pytest.approx(true_objective(problem, start), rel=1e-12)


# Found by mutation sample 12 (the first sampled run of design/).
def test_an_sdp_step_that_fails_first_returns_the_feasible_start(monkeypatch):
    problem = design_problem(2, H=10)[0]
    monkeypatch.setattr(ccp.SDPStep, "solve", lambda self, v, deadline: ("NumericalError", None))
    res = plan_ccp(problem, "sdp")
    assert res.status == status.SOLVER_ERROR and res.iterations == 0
    assert "SDP step: NumericalError" in res.message
    start = sinusoid_start(problem, np.random.default_rng(0))
    np.testing.assert_allclose(res.u.reshape(-1), start, atol=1e-12)
    assert problem.constraints.violation(res.u.reshape(-1)) <= 1e-9


# Found by mutation sample 12 (the first sampled run of design/).
def test_an_lp_that_fails_at_its_first_step_returns_the_start_under_its_own_name(monkeypatch):
    problem = design_problem(2, H=10)[0]
    monkeypatch.setattr(ccp.LazyLP, "solve", lambda self, cost, deadline=None: ("Time limit reached", None))
    res = plan_ccp(problem, "lp")
    assert (res.method, res.status, res.iterations) == ("lp", status.SOLVER_ERROR, 0)
    assert res.message == "HiGHS: Time limit reached"
    np.testing.assert_allclose(res.u.reshape(-1), sinusoid_start(problem, np.random.default_rng(0)), atol=1e-12)


# Found by mutation sample 12 (the first sampled run of design/).
def test_a_linear_algebra_failure_is_named_in_the_status_message():
    # Frank-Wolfe needs W^-1, which does not exist here (two columns, W_past = 0, d = 3).
    spec = DesignSpec(horizon=2, u_min=-np.ones(1), u_max=np.ones(1), delta_max=np.ones(1))
    p = DesignProblem(np.diag([0.9, 0.5]), np.array([[1.0], [0.5]]), 0.01, np.zeros((3, 3)),
                      np.zeros(2), np.zeros(1), spec)
    res = plan_ccp(p, "fw")
    assert res.status == status.SOLVER_ERROR and res.message == "LinAlgError: Singular matrix"


# -- fallbacks -----------------------------------------------------------------------------------------------------

def _no_feasible_candidate(monkeypatch):
    """A problem whose only candidate (the sinusoid start, replaced) breaks the slew limit 0.1
    from the last input 0.05, so a feasible start must come from the LP."""
    spec = DesignSpec(horizon=3, u_min=-np.ones(1), u_max=np.ones(1), delta_max=0.1 * np.ones(1))
    monkeypatch.setattr(ccp, "sinusoid_start", lambda problem, rng: np.array([1.0, -1.0, 1.0]))
    return DesignProblem(np.array([[0.5]]), np.array([[1.0]]), 0.01, np.eye(2), np.zeros(1),
                         np.array([0.05]), spec)


def _fallback_case(cause, monkeypatch):
    """(problem, plan_ccp keywords, status, message) of a plan that must fall back on ``cause``."""
    if cause == "deadline":
        return (_no_feasible_candidate(monkeypatch), dict(deadline=-1.0), DEADLINE,
                "the deadline passed before any feasible plan was found; holding the last input")
    if cause == "infeasible":
        # x_{t+1} = 0.5 x_t + u_t from 0 with |u| <= 1 reaches at most 1.5 in two steps, not 10.
        problem = scalar_problem(H=2, trim_return=(0,), trim_return_tol=np.zeros(1), x_target=np.array([10.0]))
        return problem, {}, INFEASIBLE, "no plan satisfies the constraints (HiGHS: infeasible)"

    def singular(*args, **kw):
        raise np.linalg.LinAlgError("Singular matrix")

    monkeypatch.setattr(ccp, "feasible_start", singular)
    return scalar_problem(H=3), {}, SOLVER_ERROR, "LinAlgError: Singular matrix"


# Found by mutation sample 15 (a None method lived at each: ccp plan_ccp__mutmut_35, _49, _153).
@pytest.mark.parametrize("method", ["sdp", "lp", "fw", "dopt"])
@pytest.mark.parametrize("cause", ["deadline", "infeasible", "solver_error"])
def test_every_fallback_plan_carries_the_method_asked_for_and_says_why(monkeypatch, cause, method):
    # A caller files the fallback under the planner it asked for (the node's plan message, an
    # experiment's table): it must not come back without a method.
    problem, kw, status, message = _fallback_case(cause, monkeypatch)
    res = plan_ccp(problem, method, **kw)
    assert (res.method, res.status, res.message) == (method, status, message)
    np.testing.assert_allclose(res.u.reshape(-1), problem.hold_plan())
    assert res.iterations == 0 and res.history == []


# Found by mutation sample 13 (ccp fallback__mutmut_6, plan_ccp__mutmut_44, plan_ccp__mutmut_46).
def test_an_infeasible_design_found_while_planning_is_a_status_not_an_exception(monkeypatch):
    problem = scalar_problem(H=3)

    def infeasible(*args, **kw):
        raise InfeasibleDesign("state 0 cannot be kept")

    monkeypatch.setattr(ccp, "feasible_start", infeasible)
    for method in ("sdp", "lp", "fw"):
        res = plan_ccp(problem, method)
        assert res.status == INFEASIBLE
        assert res.message == "state 0 cannot be kept"
        np.testing.assert_allclose(res.u.reshape(-1), problem.hold_plan())
        assert res.iterations == 0


# -- deadlines before the first iteration --------------------------------------------------------------------------

# Found by mutation sample 13 (ccp fallback__mutmut_6, plan_ccp__mutmut_44, plan_ccp__mutmut_46).
def test_a_deadline_before_any_feasible_plan_holds_the_last_input_and_says_so(monkeypatch):
    # Every candidate breaks the slew limit 0.1 and the deadline has passed: no LP is tried.
    problem = _no_feasible_candidate(monkeypatch)
    res = plan_ccp(problem, "sdp", deadline=-1.0)
    assert res.status == DEADLINE
    assert "the deadline passed before any feasible plan was found" in res.message
    assert "holding the last input" in res.message
    np.testing.assert_allclose(res.u.reshape(-1), [0.05, 0.05, 0.05])
    assert res.iterations == 0 and res.history == []


# Found by mutation sample 15 (ccp LazyLP.solve__mutmut_3).
def test_a_plan_out_of_time_before_any_feasible_start_builds_no_lp_model(monkeypatch):
    # Building HiGHS' model is most of a large plan's set-up; past the deadline it is skipped.
    # In time, one model serves the feasible start and every LP step of the plan.
    built = []

    class Counted(LinearProgram):
        def __init__(self, cons):
            built.append("a HiGHS model")
            super().__init__(cons)

    monkeypatch.setattr(ccp, "LinearProgram", Counted)
    problem = _no_feasible_candidate(monkeypatch)
    assert plan_ccp(problem, "lp", deadline=-1.0).status == DEADLINE
    assert built == []
    res = plan_ccp(problem, "lp")
    assert res.ok and res.iterations >= 1
    assert len(built) == 1


# Found by mutation sample 13 (ccp plan_ccp__mutmut_66, plan_ccp__mutmut_73).
@pytest.mark.parametrize("method", ["sdp", "lp", "fw", "dopt"])
def test_a_deadline_before_the_first_iteration_returns_the_start_with_its_objective(method):
    problem = scalar_problem(H=3)
    start = np.clip(sinusoid_start(problem, np.random.default_rng(0)), -1, 1)
    res = plan_ccp(problem, method, deadline=-1.0)
    assert res.status == DEADLINE and res.iterations == 0
    np.testing.assert_allclose(res.u.reshape(-1), start, atol=1e-12)
    assert len(res.history) == 1
    assert res.history[0] == pytest.approx(true_objective(problem, start), rel=1e-12)
    assert "deadline" in res.message and "start" in res.message


# Found by mutation sample 16 (ccp LazyLP.solve__mutmut_2, plan_ccp__mutmut_60).
@pytest.mark.parametrize("method", ["sdp", "lp", "fw", "dopt"])
def test_a_plan_whose_deadline_passes_right_after_its_feasible_start_is_that_start(method, monkeypatch):
    # The clock is replaced: the deadline passes the moment a feasible start is found.
    state = {"started": False}
    real = ccp.feasible_start

    def starting(*args, **kw):
        out = real(*args, **kw)
        state["started"] = True
        return out

    monkeypatch.setattr(ccp, "feasible_start", starting)
    monkeypatch.setattr(ccp, "past", lambda deadline: deadline is not None and state["started"])
    problem = scalar_problem(H=3)
    res = plan_ccp(problem, method, [np.array([0.5, 0.0, -0.5])], deadline=1e18)
    assert (res.method, res.status, res.iterations) == (method, DEADLINE, 0)
    assert res.message == ccp.BEFORE_FIRST_ITERATION
    assert res.history == [pytest.approx(res.objective)]


# Found by mutation sample 16 (ccp _ccp_lp__mutmut_101).
@pytest.mark.parametrize("run", [
    lambda p, v: ccp._ccp_sdp(p, v, 3, 1e-3, 0.0, -1.0, "ipm"),
    lambda p, v: ccp._ccp_lp(p, LazyLP(p.constraints), v, 3, 1e-3, 0.0, -1.0),
    lambda p, v: frank_wolfe(p, LazyLP(p.constraints), v, 3, 1e-3, 0.0, deadline=-1.0),
], ids=["sdp", "lp", "fw"])
def test_a_method_whose_deadline_comes_before_its_first_iteration_keeps_its_start_and_says_so(run):
    # The deadline can pass between plan_ccp's check and the method's first one: every method
    # then keeps its feasible start, runs no iteration and says what plan_ccp says there.
    problem = scalar_problem(H=3)
    v0 = np.array([0.5, 0.0, -0.5])
    res = run(problem, v0)
    assert (res.status, res.iterations) == (DEADLINE, 0)
    np.testing.assert_array_equal(res.u.reshape(-1), v0)
    assert res.history == [pytest.approx(problem.objective(v0))]
    assert res.message == ccp.BEFORE_FIRST_ITERATION


# -- deadlines during the iterations -------------------------------------------------------------------------------

# Found by mutation sample 12 (the first sampled run of design/).
@pytest.mark.parametrize("method, solver", [("sdp", "ipm"), ("sdp", "clarabel"), ("lp", "ipm"), ("fw", "ipm")])
def test_a_deadline_that_never_comes_changes_nothing(method, solver):
    # An hour away: the solvers get a finite time limit that never binds.
    problem = design_problem(2, H=10)[0]
    free = plan_ccp(problem, method, sdp_solver=solver)
    timed = plan_ccp(problem, method, sdp_solver=solver, deadline=time.perf_counter() + 3600.0)
    assert free.status == timed.status == "optimal"
    np.testing.assert_allclose(timed.u, free.u, atol=1e-9)


# Found by mutation sample 12 (the first sampled run of design/).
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
    assert res.status == status.DEADLINE and res.iterations == 1
    np.testing.assert_allclose(res.u, one.u, atol=1e-12)


# Found by mutation sample 12 (the first sampled run of design/).
def test_an_improving_iterate_at_the_deadline_is_kept(monkeypatch):
    # The SDP step reports the deadline with a feasible iterate better than the start: the
    # planner returns that iterate (status deadline), not the start.
    problem = design_problem(0)[0]
    better = plan_ccp(problem, "sdp").u.reshape(-1)
    monkeypatch.setattr(ccp.SDPStep, "solve", lambda self, v, deadline: (status.DEADLINE, better.copy()))
    res = plan_ccp(problem, "sdp")
    assert res.status == status.DEADLINE
    np.testing.assert_allclose(res.u.reshape(-1), better, atol=1e-12)
    assert len(res.history) == 2
    assert res.history[-1] == pytest.approx(true_objective(problem, better), rel=1e-9)


# Found by mutation sample 13 (ccp _ccp_sdp__mutmut_48).
def test_an_iterate_at_the_deadline_that_does_not_improve_is_not_taken(monkeypatch):
    problem = scalar_problem(H=3)
    monkeypatch.setattr(ccp.SDPStep, "solve", lambda self, v, deadline: (DEADLINE, v.copy()))
    res = plan_ccp(problem, "sdp")
    assert res.status == DEADLINE
    assert len(res.history) == 1


# Found by mutation sample 13 (ccp SDPStep.__init____mutmut_2, SDPStep.solve__mutmut_22, SDPStep.solve__mutmut_26).
def test_sdp_step_by_clarabel_stops_at_a_passed_deadline():
    problem, settings, _ = design_problem(1, H=8)
    v = linearisation_points(problem, settings, count=1)[0]
    assert SDPStep(problem, "clarabel").solve(v, -1.0) == (DEADLINE, None)


# Found by mutation sample 15 (ccp SDPStep.solve__mutmut_13).
def test_every_ipm_step_of_the_sdp_gets_the_planners_deadline(monkeypatch):
    # The IPM checks the deadline every Newton step; a step given no deadline runs to the end.
    seen = []
    orig = TraceInverseIPM.solve

    def solve(self, C, L, v0, deadline=None):
        seen.append(deadline)
        return orig(self, C, L, v0, deadline)

    monkeypatch.setattr(TraceInverseIPM, "solve", solve)
    deadline = 1e12  # perf_counter never gets there
    res = plan_ccp(design_problem(2, H=8)[0], "sdp", deadline=deadline)
    assert res.ok and seen
    assert seen == [deadline] * len(seen)


# Found by mutation sample 13 (ccp _ccp_lp__mutmut_40, _ccp_lp__mutmut_69, _ccp_lp__mutmut_86).
@pytest.mark.parametrize("method", ["lp", "fw"])
def test_every_lp_solve_gets_the_planners_deadline(monkeypatch, method):
    calls = _record_lp(monkeypatch)
    deadline = 1e12  # perf_counter never gets there
    res = plan_ccp(design_problem(2, H=8)[0], method, deadline=deadline)
    assert res.ok and calls
    assert all(d == deadline for _, d, _, _ in calls)


# Found by mutation sample 14 (ccp _ccp_lp__mutmut_124).
def test_an_lp_cut_short_by_the_deadline_in_its_first_solve_says_so(monkeypatch):
    # HiGHS stops at the deadline before any LP iterate: the feasible start is the plan, and the
    # message names the deadline (it said "no LP iterate gave a non-singular information matrix").
    problem = design_problem(2, H=10)[0]
    monkeypatch.setattr(ccp.LazyLP, "solve", lambda self, cost, deadline=None: (status.DEADLINE, None))
    res = plan_ccp(problem, "lp")
    assert (res.method, res.status, res.iterations) == ("lp", status.DEADLINE, 1)
    assert res.message == "the deadline came during the first LP solve; the feasible start is kept"
    assert problem.constraints.violation(res.u.reshape(-1)) <= 1e-9


# Found by mutation sample 15 (ccp frank_wolfe__mutmut_53).
@pytest.mark.parametrize("criterion", ["fw", "dopt"])
def test_frank_wolfe_whose_lp_the_deadline_stops_says_deadline_and_keeps_its_last_iterate(monkeypatch, criterion):
    # HiGHS solves the first step's LP, then stops at the deadline in the second: the plan is
    # the first iterate (the same as a run capped at one iteration), and the status says why.
    problem = design_problem(2, H=8)[0]
    one = plan_ccp(problem, criterion, max_iters=1, tol=0.0)
    assert one.iterations == 1 and len(one.history) == 2
    orig, solved = LinearProgram.solve, []

    def solve(self, cost, deadline=None):
        if np.any(cost):  # a step's LP, not the zero-cost feasible start
            if solved:
                return DEADLINE, None
            solved.append(cost)
        return orig(self, cost, deadline)

    monkeypatch.setattr(LinearProgram, "solve", solve)
    res = plan_ccp(problem, criterion, tol=0.0)
    assert (res.method, res.status) == (criterion, DEADLINE)
    np.testing.assert_allclose(res.u, one.u, atol=1e-12)
    assert len(res.history) == 2


# -- with a sigma^2 model (validity_model): issue 22, item 2 ------------------------------------------------------


def _growth_model(problem, seed, scale=1.0):
    """A sigma^2 predictor with random non-negative growth on every regressor's z^2 and z^4."""
    from input_design_ros.design.validity import Sigma2Model, n_features

    rng = np.random.default_rng(seed)
    d = problem.n + problem.m
    coef = scale * rng.uniform(0.0, 1.0, n_features(d)) * problem.sigma2 * problem.n
    count = 40.0 + d
    return Sigma2Model(coef, problem.sigma2 * problem.n * (count - d), count, problem.n, d)


def _priced_by_hand(problem, model, v):
    """tr Gamma after v with the model's sigma^2, from its coefficients (not the module's predict)."""
    Zn = problem.Z0 + problem.E @ v
    d = Zn.shape[0]
    c = model.coef
    resid = Zn.shape[1] * c[0] + np.sum(c[1:1 + d, None] * Zn**2 + c[1 + d:, None] * Zn**4)
    s2 = (model.ssr + resid) / (model.n * (model.count + Zn.shape[1] - model.d))
    return s2 * float(np.trace(np.linalg.inv(problem.W_past + Zn @ Zn.T)))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_priced_frank_wolfe_follows_the_gradient_of_tr_gamma_with_the_predicted_sigma2(seed):
    problem = design_problem(seed, H=8)[0]
    model = _growth_model(problem, seed)
    value, grad_zn = ccp._criterion(problem, "fw", model)
    v = _start(problem)
    Zn = problem.z_new(v)
    g = np.einsum("at,ati->i", grad_zn(problem.W_past + Zn @ Zn.T, Zn), problem.E)
    h = 1e-6 * max(1.0, float(np.max(np.abs(v))))
    for i in (0, problem.nv // 2, problem.nv - 1):
        e = np.zeros(problem.nv)
        e[i] = h
        numeric = (_priced_by_hand(problem, model, v + e) - _priced_by_hand(problem, model, v - e)) / (2 * h)
        assert g[i] == pytest.approx(numeric, rel=1e-4, abs=1e-12 * abs(_priced_by_hand(problem, model, v)))


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("method", ["lp", "fw"])
def test_priced_planners_never_end_above_their_best_start_on_tr_gamma_with_the_predicted_sigma2(seed, method):
    problem = design_problem(seed, H=10)[0]
    model = _growth_model(problem, seed, scale=float(np.geomspace(0.01, 100, 6)[seed]))
    rng = np.random.default_rng(seed)
    cons = problem.constraints
    starts = [_start(problem)] + [rng.uniform(cons.lb, cons.ub) for _ in range(3)]
    res = plan_ccp(problem, method, starts, sigma2_model=model, seed=seed)
    assert res.ok
    candidates = starts + [sinusoid_start(problem, np.random.default_rng(seed))]
    best = min(_priced_by_hand(problem, model, s) for s in candidates if cons.violation(s) <= 1e-7)
    assert _priced_by_hand(problem, model, res.u.reshape(-1)) <= best * (1 + 1e-9)
    assert problem.constraints.violation(res.u.reshape(-1)) <= 1e-7


def test_the_priced_lp_steps_toward_the_vertex_of_the_whitened_surrogate_over_sigma2(monkeypatch):
    problem = design_problem(1, H=8)[0]
    model = _growth_model(problem, 1, scale=0.01)
    costs = []
    real = LinearProgram.solve

    def recording(self, cost, deadline=None):
        costs.append(np.array(cost))
        return real(self, cost, deadline)

    monkeypatch.setattr(LinearProgram, "solve", recording)
    v0 = _start(problem)
    costs.clear()
    res = ccp._ccp_lp_priced(problem, LazyLP(problem.constraints), v0, 1, 1e-3, time.perf_counter(), None, model)
    Zn = problem.Z0 + problem.E @ v0
    d, H = Zn.shape
    Wi = np.linalg.inv(problem.W_past + Zn @ Zn.T)
    c = model.coef
    dof = model.n * (model.count + H - model.d)
    s2 = (model.ssr + H * c[0] + np.sum(c[1:1 + d, None] * Zn**2 + c[1 + d:, None] * Zn**4)) / dof
    ds2 = (2 * c[1:1 + d, None] * Zn + 4 * c[1 + d:, None] * Zn**3) / dof
    # d log sigma^2 - d log tr(W_k^-1 W) at v0, by the chain rule through Zn = Z0 + E v
    expected = np.einsum("at,ati->i", ds2 / s2 - 2.0 * Wi @ Zn / d, problem.E)
    np.testing.assert_allclose(costs[0], expected, rtol=1e-9, atol=1e-14)
    # the step lies on the segment from the start to the LP's vertex and lowers the priced criterion
    assert _priced_by_hand(problem, model, res.u.reshape(-1)) <= _priced_by_hand(problem, model, v0)


def test_with_a_sigma2_model_every_planner_ends_no_worse_than_its_best_start():
    # auto, lp, fw and sdp, through plan_inputs: the plan's predicted tr Gamma (sigma^2 included)
    # is at most the best of the starts the planner was given, recomputed here from baseline_inputs
    from support.design_cases import two_state_fit

    from input_design_ros.design.planner import PlanSettings, baseline_inputs, build_problem
    from input_design_ros.identification.scaling import Scaling

    fit, stats, X, U = two_state_fit()
    sc = Scaling.identity(2, 1)
    settings = PlanSettings(horizon_steps=30, u_min=-np.ones(1), u_max=np.ones(1), delta_max=np.full(1, 0.4),
                            dt=0.1, validity_model="quadratic", starts=("prbs", "random", "multisine"))
    problem = build_problem(fit, stats.ZZ, sc, X[:, -1], np.zeros(1), settings)
    for scale in (0.01, 1.0, 30.0):
        model = _growth_model(problem, 3, scale)
        best = min(_priced_by_hand(problem, model, baseline_inputs(b, settings, np.zeros(1), 1, 0).reshape(-1))
                   for b in settings.starts)
        for method in ("auto", "lp", "fw", "sdp"):
            plan = plan_inputs(method, fit, stats.ZZ, sc, X[:, -1], np.zeros(1), settings, sigma2_model=model)
            assert plan.objective <= best * (1 + 1e-6), (method, scale)
            assert plan.objective == pytest.approx(_priced_by_hand(problem, model, plan.u.reshape(-1)), rel=1e-9)
            if (method, scale) == ("sdp", 0.01):  # its unpriced polish ended above the start: it says so
                assert "the best start, scaled, is predicted lower" in plan.message
