"""Promises of design/ccp.py, design/solvers.py and design/trinv.py that the ds13 and ds15
mutation samples found unguarded.

Each test checks a documented behaviour against a hand-worked system or an independent
computation (numpy recomputation of the objective, tr W_hat, log det), never against the
planner's own output; deadlines and solver failures are reached by replacing the clock or the
solver with monkeypatch, never by timing.
"""

import time
import types

import numpy as np
import pytest
from test_design_contract import scalar_problem
from test_design_solver import design_problem, linearisation_points, tr_inv, true_objective
from threadpoolctl import ThreadpoolController

from input_design_ros.design import ccp, trinv
from input_design_ros.design.ccp import (
    DEADLINE,
    INFEASIBLE,
    MAX_ITERS,
    SOLVER_ERROR,
    USABLE,
    LazyLP,
    SDPStep,
    feasible_start,
    frank_wolfe,
    plan_ccp,
    sinusoid_start,
)
from input_design_ros.design.problem import DesignProblem, DesignSpec, InfeasibleDesign, LinearConstraints
from input_design_ros.design.solvers import LinearProgram, SchurSDP, one_blas_thread
from input_design_ros.design.trinv import TraceInverseIPM, _pairs


def _box(nv, lo, hi, A_ub=None, b_ub=None, A_eq=None, b_eq=None):
    return LinearConstraints(A_ub=np.zeros((0, nv)) if A_ub is None else np.asarray(A_ub, float),
                             b_ub=np.zeros(0) if b_ub is None else np.asarray(b_ub, float),
                             A_eq=np.zeros((0, nv)) if A_eq is None else np.asarray(A_eq, float),
                             b_eq=np.zeros(0) if b_eq is None else np.asarray(b_eq, float),
                             lb=np.full(nv, float(lo)), ub=np.full(nv, float(hi)))


def _diag_L(scale, nv):
    """L with W_hat = C + diag(scale * v) (d = nv)."""
    L = np.zeros((nv, nv, nv))
    for i in range(nv):
        L[i, i, i] = scale
    return L


class Clock:
    """A perf_counter that advances by one per call."""

    def __init__(self):
        self.now = 0.0

    def perf_counter(self):
        self.now += 1.0
        return self.now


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


# -- solvers.py ------------------------------------------------------------------------------

def test_one_blas_thread_puts_blas_on_one_thread_even_when_more_are_allowed():
    ctl = ThreadpoolController()
    with ctl.limit(limits=2, user_api="blas"):
        outside = [i["num_threads"] for i in ctl.info() if i["user_api"] == "blas"]
        assert outside and max(outside) == 2  # the check below can tell one thread from two
        with one_blas_thread():
            assert [i["num_threads"] for i in ThreadpoolController().info() if i["user_api"] == "blas"] \
                == [1] * len(outside)


def test_highs_is_kept_single_threaded():
    lp = LinearProgram(scalar_problem().constraints)
    assert lp._h.getOptionValue("threads")[1] == 1


def test_an_integer_cost_vector_is_the_same_cost_as_floats():
    # min sum(c_t u_t) over the scalar box |u| <= 1 (slew 2 never binds): u_t = -sign(c_t).
    cons = scalar_problem(H=3).constraints
    cost = np.array([1, -2, 3])
    st, v = LinearProgram(cons).solve(cost)
    assert st == "optimal"
    np.testing.assert_allclose(v, -np.sign(cost), atol=1e-9)


def test_cut_rounds_that_never_end_are_named_by_every_solver(monkeypatch):
    # A constraint set that reports a violated lazy row after every solve: each solver stops
    # after its MAX_CUT_ROUNDS and says why, with no plan.
    problem = scalar_problem(H=3)
    cons = problem.constraints
    cons = LinearConstraints(cons.A_ub, cons.b_ub, cons.A_eq, cons.b_eq, cons.lb, cons.ub,
                             lazy=np.ones(cons.b_ub.size, bool))
    monkeypatch.setattr(cons, "violated", lambda v, rows, tol=1e-9: np.array([0]))
    v0 = np.zeros(problem.nv)
    C, L = problem.lmi_affine(problem.z_new(v0 + 0.5))
    assert LinearProgram(cons).solve(np.ones(problem.nv)) == ("cut rounds exhausted", None)
    assert SchurSDP(problem, cons).solve(C, L) == ("cut rounds exhausted", None)
    assert TraceInverseIPM(cons).solve(C, L, v0 + 0.5) == ("cut rounds exhausted", None)


# -- trinv.py --------------------------------------------------------------------------------

def test_pairs_pairs_duplicated_rows_and_gives_the_same_pairs_every_time():
    # Two copies of a and two of -a: both copies of a find a partner (the second one sits
    # next to the first in the sorted keys).  The pairing is deterministic.
    rng = np.random.default_rng(3)
    a = rng.normal(size=5)
    rest = rng.normal(size=(30, 5))
    A = np.vstack([a, a, -a, -a] + [r for row in rest for r in (row, -row)])
    i, j = _pairs(A)
    assert i.size == 2 + 30
    assert np.unique(np.concatenate([i, j])).size == A.shape[0]  # every row in one pair
    for p, q in zip(i, j):
        np.testing.assert_array_equal(A[q], -A[p])
    for _ in range(3):
        i2, j2 = _pairs(A)
        np.testing.assert_array_equal(i2, i)
        np.testing.assert_array_equal(j2, j)


def test_a_single_entry_row_next_to_an_empty_row_builds_and_solves():
    # The only inequality entries: one row with a single entry, then an empty row (a trim
    # return on a state no input moves); the input is pinned, so there are no box rows.
    pin = np.array([0.3])
    cons = LinearConstraints(A_ub=np.array([[1.0], [0.0]]), b_ub=np.array([1.0, 1.0]),
                             A_eq=np.zeros((0, 1)), b_eq=np.zeros(0), lb=pin.copy(), ub=pin.copy())
    status, v = TraceInverseIPM(cons).solve(np.eye(1), np.ones((1, 1, 1)), np.zeros(1))
    assert status == "optimal"
    np.testing.assert_allclose(v, pin, atol=1e-12)


def test_a_problem_with_every_input_pinned_has_no_inequality_rows_and_solves():
    # lb = ub for both inputs and no rows: nothing is left for G, the Newton system is the
    # equalities alone, and the answer is the pin.
    pin = np.array([0.3, -0.2])
    cons = LinearConstraints(A_ub=np.zeros((0, 2)), b_ub=np.zeros(0), A_eq=np.zeros((0, 2)), b_eq=np.zeros(0),
                             lb=pin.copy(), ub=pin.copy())
    ipm = TraceInverseIPM(cons)
    ipm.trace = []  # traced like any solve: no primal residual without rows
    status, v = ipm.solve(np.eye(2), _diag_L(1.0, 2), np.zeros(2))
    assert status == "optimal" and ipm.G.shape[0] == 0
    assert ipm.trace and all(r_p == 0.0 for _, _, r_p, *_ in ipm.trace)
    np.testing.assert_allclose(v, pin, atol=1e-12)
    # At a deadline before the first step the start is off its equalities: nothing to return.
    assert TraceInverseIPM(cons).solve(np.eye(2), _diag_L(1.0, 2), np.zeros(2), -1.0) == ("deadline", None)


@pytest.mark.parametrize("which", [0, 3])
def test_a_newton_step_with_a_non_finite_part_is_a_numerical_error_not_a_step(which, monkeypatch):
    # A NaN in the step of v (which = 0) or of the multipliers z (which = 3) alone must stop the
    # IPM with status numerical_error and no iterate.
    real = trinv._newton

    def poisoned(*args):
        step = real(*args)
        if step is None:
            return None
        step = list(step)
        step[which] = np.full_like(step[which], np.nan)
        return tuple(step)

    monkeypatch.setattr(trinv, "_newton", poisoned)
    L = np.zeros((2, 2, 1))
    L[0, 0, 0], L[1, 1, 0] = 1.0, -1.0
    assert TraceInverseIPM(_box(1, -0.9, 0.9)).solve(np.eye(2), L, np.array([0.5])) == (trinv.NUMERICAL, None)


def test_a_zero_width_pair_is_an_equality_and_not_also_two_inequalities():
    # v1 + v2 <= 0.5 and -(v1 + v2) <= -0.5: no interior, so it must leave G for A_eq.  With
    # W_hat = diag(1 + v1, 1 + v2) the optimum on v1 + v2 = 0.5 is v = (0.25, 0.25).
    cons = _box(2, -0.9, 0.9, A_ub=[[1.0, 1.0], [-1.0, -1.0]], b_ub=[0.5, -0.5])
    ipm = TraceInverseIPM(cons)
    status, v = ipm.solve(np.eye(2), _diag_L(1.0, 2), np.array([0.25, 0.25]))
    assert status == "optimal"
    np.testing.assert_allclose(v, [0.25, 0.25], atol=1e-6)
    G = ipm.G.toarray()
    assert G.shape[0] == 4  # the box rows only
    assert not np.any(np.abs(G @ np.ones(2)) == 2.0)
    np.testing.assert_allclose(np.abs(ipm.A_eq @ np.ones(2)), [2.0])


def test_a_pair_narrow_relative_to_large_right_hand_sides_is_an_equality():
    # 1000 <= v1 + v2 <= 1000 + 1e-8: 1e-8 wide, within PAIR_WIDTH of its right-hand sides
    # (1e-10 * (1 + 2 * 1000)), so an equality; left as two rows it is a sliver no interior
    # point method can centre in.  With W_hat = diag(1 + v1, 1 + v2) the optimum is (500, 500).
    cons = _box(2, -900.0, 900.0, A_ub=[[1.0, 1.0], [-1.0, -1.0]], b_ub=[1000.0 + 1e-8, -1000.0])
    ipm = TraceInverseIPM(cons)
    status, v = ipm.solve(np.eye(2), _diag_L(1.0, 2), np.array([500.0, 500.0]))
    assert status == "optimal"
    np.testing.assert_allclose(v, [500.0, 500.0], rtol=1e-6)
    assert ipm.G.shape[0] == 4  # the box rows only
    np.testing.assert_allclose(np.abs(ipm.A_eq @ np.ones(2)), [2.0])


def test_an_interior_optimum_is_found_to_the_solver_tolerance():
    # W_hat = diag(1 + v, 1 - v): tr W_hat^-1 = 2 / (1 - v^2), minimal at v = 0 (value 2),
    # strictly inside |v| <= 0.9: the gradient 4v / (1 - v^2)^2 must vanish there.
    L = np.zeros((2, 2, 1))
    L[0, 0, 0], L[1, 1, 0] = 1.0, -1.0
    cons = _box(1, -0.9, 0.9)
    for v0 in (0.5, -0.7, 0.85):
        status, v = TraceInverseIPM(cons).solve(np.eye(2), L, np.array([v0]))
        assert status == "optimal"
        assert abs(v[0]) < 1e-6
        assert tr_inv(np.eye(2), L, v) == pytest.approx(2.0, rel=1e-10)


def test_ipm_counts_every_iteration_of_every_cut_round_and_traces_each_step():
    problem, settings, _ = design_problem(13, H=10, tight=1.3)
    v = linearisation_points(problem, settings, count=1)[0]
    C, L = problem.lmi_affine(problem.z_new(v))
    ipm = TraceInverseIPM(problem.constraints)
    assert ipm.iterations == 0  # nothing solved yet
    ipm.trace = []
    rounds = []
    inner = ipm._ipm

    def counted(*args):
        rounds.append(len(ipm.trace))
        return inner(*args)

    ipm._ipm = counted
    status, v_new = ipm.solve(C, L, v)
    assert status == "optimal"
    # Each round's last iteration returns before its step (so it has no trace entry).
    assert ipm.iterations == len(ipm.trace) + len(rounds) > len(rounds)
    for k, start in enumerate(rounds):
        assert ipm.trace[start][0] == pytest.approx(1.0, rel=1e-12)  # f is relative to the start
    for f, r_d, r_p, mu, alpha, sigma in ipm.trace:
        assert f > 0 and r_d >= 0 and r_p >= 0 and mu > 0 and 0 < alpha <= 1 and sigma >= 0
    # Each round's primal residual (from the slack floor at its start) falls towards the tol.
    ends = [*rounds[1:], len(ipm.trace)]
    for start, end in zip(rounds, ends):
        r_p = [t[2] for t in ipm.trace[start:end]]
        assert r_p[-1] < 1e-4 * r_p[0], r_p
    # the step lowers tr W_hat^-1 (independent inverse)
    assert tr_inv(C, L, v_new) < tr_inv(C, L, v)


def _deadline_runs(monkeypatch, cons, C, L, v0, ks=range(2, 9)):
    """Stop the IPM at its k-th deadline check for each k: [(k, status, v)]."""
    out = []
    for k in ks:
        clock = Clock()
        monkeypatch.setattr(trinv, "time", types.SimpleNamespace(perf_counter=clock.perf_counter))
        out.append((k,) + TraceInverseIPM(cons).solve(C, L, v0, deadline=k - 0.5))
    return out


def test_a_deadline_iterate_off_the_equality_rows_is_not_returned(monkeypatch):
    # Start off v1 + v2 = 1 (inside the box): the early iterates meet the box but not the
    # equality; an iterate returned at the deadline must meet both.
    cons = _box(2, -0.4, 2.0, A_eq=[[1.0, 1.0]], b_eq=[1.0])
    runs = _deadline_runs(monkeypatch, cons, 0.5 * np.eye(2), _diag_L(1.0, 2), np.zeros(2))
    for k, status, v in runs:
        assert status in (DEADLINE, "optimal")  # optimal: converged before the k-th check
        if v is not None:
            assert abs(v.sum() - 1.0) <= 2e-9
            assert np.all(v >= -0.4 - 1e-9) and np.all(v <= 2.0 + 1e-9)
    assert any(st == DEADLINE and v is None for _, st, v in runs)


def test_a_deadline_iterate_that_meets_large_rows_to_their_relative_tolerance_is_returned(monkeypatch):
    # v1 + v2 = 1e6 with W_hat = 1e-6 diag(v): the iterates keep the equality to rounding
    # (~1e-10 at this size, far inside FEAS_TOL * (1 + 1e6)); each improving one is returned,
    # as a deadline iterate, not as a solution.
    cons = _box(2, 1.0, 2e6, A_eq=[[1.0, 1.0]], b_eq=[1e6])
    runs = _deadline_runs(monkeypatch, cons, np.zeros((2, 2)), _diag_L(1e-6, 2), np.array([2e5, 8e5]))
    for k, status, v in runs:
        assert status == DEADLINE
        assert v is not None
        assert abs(v.sum() - 1e6) <= 1e-9 * (1 + 1e6)
        assert tr_inv(np.zeros((2, 2)), _diag_L(1e-6, 2), v) < tr_inv(np.zeros((2, 2)), _diag_L(1e-6, 2),
                                                                      np.array([2e5, 8e5]))


# -- ccp.py: starts and fallbacks ---------------------------------------------------------------

def test_feasible_start_prefers_the_earlier_of_two_equally_good_candidates():
    # x_0 = 0 and u_prev = 0: Zn = E v, so W (and the objective) are the same for v and -v.
    problem = scalar_problem(H=3)
    v = np.array([0.7, -0.2, 0.4])
    assert true_objective(problem, v) == true_objective(problem, -v)
    for first in (v, -v):
        status, best = feasible_start(problem, LazyLP(problem.constraints), [first, -first])
        assert status == "optimal"
        np.testing.assert_array_equal(best, first)


def test_feasible_start_passes_the_deadline_to_its_lp():
    # No candidate: the start comes from the LP, which must get the (passed) deadline.
    problem = scalar_problem(H=3)
    assert feasible_start(problem, LazyLP(problem.constraints), [], deadline=-1.0) == (DEADLINE, None)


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


def _no_feasible_candidate(monkeypatch):
    """A problem whose only candidate (the sinusoid start, replaced) breaks the slew limit 0.1
    from the last input 0.05, so a feasible start must come from the LP."""
    spec = DesignSpec(horizon=3, u_min=-np.ones(1), u_max=np.ones(1), delta_max=0.1 * np.ones(1))
    monkeypatch.setattr(ccp, "sinusoid_start", lambda problem, rng: np.array([1.0, -1.0, 1.0]))
    return DesignProblem(np.array([[0.5]]), np.array([[1.0]]), 0.01, np.eye(2), np.zeros(1),
                         np.array([0.05]), spec)


def test_a_deadline_before_any_feasible_plan_holds_the_last_input_and_says_so(monkeypatch):
    # Every candidate breaks the slew limit 0.1 and the deadline has passed: no LP is tried.
    problem = _no_feasible_candidate(monkeypatch)
    res = plan_ccp(problem, "sdp", deadline=-1.0)
    assert res.status == DEADLINE
    assert "the deadline passed before any feasible plan was found" in res.message
    assert "holding the last input" in res.message
    np.testing.assert_allclose(res.u.reshape(-1), [0.05, 0.05, 0.05])
    assert res.iterations == 0 and res.history == []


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


# -- ccp.py: the SDP planner ---------------------------------------------------------------------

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


def test_sdp_step_by_clarabel_stops_at_a_passed_deadline():
    problem, settings, _ = design_problem(1, H=8)
    v = linearisation_points(problem, settings, count=1)[0]
    assert SDPStep(problem, "clarabel").solve(v, -1.0) == (DEADLINE, None)


def test_an_iterate_at_the_deadline_that_does_not_improve_is_not_taken(monkeypatch):
    problem = scalar_problem(H=3)
    monkeypatch.setattr(ccp.SDPStep, "solve", lambda self, v, deadline: (DEADLINE, v.copy()))
    res = plan_ccp(problem, "sdp")
    assert res.status == DEADLINE
    assert len(res.history) == 1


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


# -- ccp.py: the LP planner ----------------------------------------------------------------------

@pytest.mark.parametrize("method", ["lp", "fw"])
def test_every_lp_solve_gets_the_planners_deadline(monkeypatch, method):
    calls = _record_lp(monkeypatch)
    deadline = 1e12  # perf_counter never gets there
    res = plan_ccp(design_problem(2, H=8)[0], method, deadline=deadline)
    assert res.ok and calls
    assert all(d == deadline for _, d, _, _ in calls)


def test_an_lp_iterate_that_breaks_its_rows_is_not_taken(monkeypatch):
    problem = scalar_problem(H=3)
    monkeypatch.setattr(LinearProgram, "solve", lambda self, cost, deadline=None:
                        ("optimal", np.full(problem.nv, 5.0)))  # outside the box |u| <= 1
    res = plan_ccp(problem, "lp")
    start = np.clip(sinusoid_start(problem, np.random.default_rng(0)), -1, 1)
    assert res.status in USABLE
    np.testing.assert_allclose(res.u.reshape(-1), start, atol=1e-12)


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


def test_one_lp_iteration_that_leaves_w_singular_says_so():
    # Two new columns cannot make a 3 x 3 information matrix from zero invertible.
    spec = DesignSpec(horizon=2, u_min=-np.ones(1), u_max=np.ones(1), delta_max=np.ones(1))
    p = DesignProblem(np.diag([0.9, 0.5]), np.array([[1.0], [0.5]]), 0.01, np.zeros((3, 3)),
                      np.zeros(2), np.zeros(1), spec)
    res = plan_ccp(p, "lp", max_iters=1)
    assert res.status == MAX_ITERS and res.iterations == 1
    assert "non-singular" in res.message


# -- ccp.py: Frank-Wolfe ---------------------------------------------------------------------------

def _logdet(problem, v):
    Zn = problem.Z0 + problem.E @ v
    sign, ld = np.linalg.slogdet(problem.W_past + Zn @ Zn.T)
    assert sign > 0
    return ld


def _start(problem):
    return feasible_start(problem, LazyLP(problem.constraints),
                          [sinusoid_start(problem, np.random.default_rng(0))])[1]


@pytest.mark.parametrize("seed", [0, 3])
def test_d_optimal_frank_wolfe_raises_log_det_w(seed):
    problem = design_problem(seed, H=8)[0]
    res = plan_ccp(problem, "dopt")
    assert res.ok and res.iterations >= 1
    assert _logdet(problem, res.u.reshape(-1)) > _logdet(problem, _start(problem)) + 1e-3


def _crit(problem, criterion, v):
    return -_logdet(problem, v) if criterion == "dopt" else true_objective(problem, v)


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


def test_frank_wolfe_by_default_minimises_the_trace_and_says_max_iters_at_its_cap():
    problem = design_problem(0, H=8)[0]
    v0 = _start(problem)
    res = frank_wolfe(problem, LazyLP(problem.constraints), v0, 2, 0.0, 0.0)
    assert res.method == "fw"
    assert res.status == MAX_ITERS and res.iterations == 2
    assert res.history[0] == pytest.approx(true_objective(problem, v0), rel=1e-12)
    assert true_objective(problem, res.u.reshape(-1)) < true_objective(problem, v0)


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


def test_an_lp_cut_short_by_the_deadline_in_its_first_solve_says_so(monkeypatch):
    # HiGHS stops at the deadline before any LP iterate: the feasible start is the plan, and the
    # message names the deadline (it said "no LP iterate gave a non-singular information matrix").
    problem = design_problem(2, H=10)[0]
    monkeypatch.setattr(ccp.LazyLP, "solve", lambda self, cost, deadline=None: (ccp.DEADLINE, None))
    res = plan_ccp(problem, "lp")
    assert (res.method, res.status, res.iterations) == ("lp", ccp.DEADLINE, 1)
    assert res.message == "the deadline came during the first LP solve; the feasible start is kept"
    assert problem.constraints.violation(res.u.reshape(-1)) <= 1e-9


def test_the_singularity_test_of_w_hat_is_relative_to_its_largest_eigenvalue():
    # Units must not decide it: the same W_hat scaled by 1e-6 (largest eigenvalue 1e-3, below
    # 1) is singular or not exactly when the unscaled one is.
    ipm = TraceInverseIPM(scalar_problem().constraints)
    L0 = np.zeros((1, 3, 3))
    for scale in (1.0, 1e-6):
        assert ipm._eval(scale * np.diag([1e-13, 1.0, 1e3]), L0, np.zeros(1), 1.0) is None
        f, g, V = ipm._eval(scale * np.diag([1e-10, 1.0, 1e3]), L0, np.zeros(1), 1.0)
        assert f == pytest.approx((1e10 + 1.0 + 1e-3) / scale)


def test_a_plan_reports_the_time_it_took():
    problem = design_problem(2, H=8)[0]
    for method in ("sdp", "lp", "fw"):
        t0 = time.perf_counter()
        res = plan_ccp(problem, method)
        took = time.perf_counter() - t0
        assert 0.0 < res.solve_time_s <= took


def test_the_banded_newton_matrix_equals_the_dense_product_with_an_empty_row():
    # G_b^T diag(w) G_b from three bincounts, checked against the dense product, for box and
    # slew rows and one row with no entries at all (it must add nothing).
    base = scalar_problem(H=4).constraints
    cons = LinearConstraints(A_ub=np.vstack([base.A_ub, np.zeros((1, base.lb.size))]),
                             b_ub=np.append(base.b_ub, 1.0), A_eq=base.A_eq, b_eq=base.b_eq, lb=base.lb, ub=base.ub)
    ipm = TraceInverseIPM(cons)
    ipm._build()
    Gb = ipm.G[ipm.band_rows].toarray()
    assert np.any(~Gb.any(axis=1))  # the empty row is among the banded ones
    w = np.random.default_rng(0).uniform(0.5, 2.0, ipm.band_rows.size)
    ab = ipm._banded(w)
    dense = (Gb.T * w) @ Gb
    bw = ipm.bw
    for off in range(bw + 1):
        np.testing.assert_allclose(ab[bw - off, off:], np.diag(dense, off), rtol=1e-14, atol=1e-14)
    assert np.count_nonzero(np.triu(dense, bw + 1)) == 0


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


def test_onto_equalities_puts_a_point_on_a_single_equality_row_by_the_least_norm_move():
    # One equality v1 + v2 = 1: from (0.3, 0.3) the least-norm correction is (0.2, 0.2).
    cons = _box(2, -5.0, 5.0, A_eq=[[1.0, 1.0]], b_eq=[1.0])
    np.testing.assert_allclose(TraceInverseIPM(cons).onto_equalities(np.array([0.3, 0.3])), [0.5, 0.5],
                               atol=1e-14)
    free = _box(2, -5.0, 5.0)  # no equality: unchanged
    np.testing.assert_array_equal(TraceInverseIPM(free).onto_equalities(np.array([0.3, 0.3])), [0.3, 0.3])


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


def test_the_clarabel_sdp_step_prints_nothing(capfd):
    # `input-design ... --json` writes one JSON document to stdout; a solver's log there would
    # corrupt it (HiGHS' start-up banner is swallowed for the same reason).
    problem = design_problem(2, H=8)[0]
    v = np.zeros(problem.nv)
    C, L = problem.lmi_affine(problem.z_new(v))
    capfd.readouterr()
    st, v_new = SchurSDP(problem, problem.constraints).solve(C, L)
    assert st == "optimal" and v_new is not None
    out, err = capfd.readouterr()
    assert out == "" and err == ""


def test_a_candidate_outside_the_box_is_clipped_into_it_before_it_is_judged():
    # Box [-1, 1], slew limit 2 from 0: each candidate is feasible once clipped (steps of at
    # most 1.2), so it is the start (not an LP point).
    problem = scalar_problem(H=3)
    for c, start in (([-1.5, 0.2, 0.4], [-1.0, 0.2, 0.4]), ([0.3, 1.5, 0.6], [0.3, 1.0, 0.6])):
        status, v = feasible_start(problem, LazyLP(problem.constraints), [c])
        assert status == "optimal"
        np.testing.assert_array_equal(v, start)


def test_frank_wolfe_keeps_its_iterate_when_the_lp_vertex_breaks_the_rows(monkeypatch):
    # HiGHS outside its tolerance (a vertex 0.5 outside the box, replaced): every iterate so far
    # is feasible, so Frank-Wolfe stops with the last one as its plan.
    problem = scalar_problem(H=3)
    v0 = np.array([0.5, 0.0, -0.5])
    monkeypatch.setattr(LazyLP, "solve", lambda self, cost, deadline=None: ("optimal", np.full(3, 1.5)))
    res = frank_wolfe(problem, LazyLP(problem.constraints), v0, 5, 1e-6, 0.0)
    np.testing.assert_array_equal(res.u.reshape(-1), v0)
    assert res.iterations == 1 and res.history == [pytest.approx(problem.objective(v0))]


def test_the_lp_prints_nothing(capfd):
    # As the Clarabel step: HiGHS' log on stdout would corrupt `--json` output.
    cons = scalar_problem(H=3).constraints
    capfd.readouterr()
    assert LinearProgram(cons).solve(np.array([1.0, -2.0, 3.0]))[0] == "optimal"
    assert capfd.readouterr() == ("", "")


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


def test_an_lp_whose_every_iterate_leaves_w_singular_keeps_its_start_and_says_so(monkeypatch):
    # The objective (replaced) is inf at every LP iterate: no iterate is kept, the start is.
    problem = scalar_problem(H=3)
    v0 = np.array([0.5, 0.0, -0.5])
    f0 = problem.objective(v0)
    monkeypatch.setattr(problem, "objective", lambda v: f0 if np.array_equal(v, v0) else np.inf)
    res = ccp._ccp_lp(problem, LazyLP(problem.constraints), v0, 2, 1e-3, 0.0, None)
    np.testing.assert_array_equal(res.u.reshape(-1), v0)
    assert res.message == "no LP iterate gave a non-singular information matrix"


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
