"""The trace-inverse interior-point method of design/trace_inverse_ipm.py (TraceInverseIPM): its steps
against references, its stopping test, its constraint rows and its deadline.

- Against Clarabel at tight tolerance on the same subproblem (1e-6 relative), and against an independent
  formulation (cvxpy ``tr_inv``).
- As a solver: what its stopping test guarantees about the point it returns, that its tolerances are
  relative to the problem's units, what an iterate returned at a deadline meets, that the Woodbury speed
  path changes nothing, and how few iterations Mehrotra's method needs on small well-conditioned problems.

Each check is computed from the problem data in the test (exact optima of separable problems, a plain
inverse for tr W_hat^-1), never from the solver's own residuals (its trace only picks a tol at which its
stopping decision is tight); deadlines are reached by replacing the clock, iteration counts are
deterministic, and nothing is timed."""

import dataclasses
import itertools
import time
import types

import numpy as np
import pytest
from support.design_cases import design_problem, linearisation_points, random_case, scalar_problem, tr_inv

from input_design_ros.design import trace_inverse_ipm
from input_design_ros.design.planner import build_problem
from input_design_ros.design.problem import DesignProblem, DesignSpec, LinearConstraints
from input_design_ros.design.solvers import SchurSDP
from input_design_ros.design.status import DEADLINE, NUMERICAL
from input_design_ros.design.trace_inverse_ipm import TraceInverseIPM, _band_matvec, _max_step, _pairs


def _diag_L(scale, nv=None):
    """L with W_hat = C + diag(scale * v) (d = nv): ``scale`` one number for every v_i (give nv) or (nv,)."""
    scale = np.broadcast_to(np.asarray(scale, float), np.shape(scale) if nv is None else (nv,))
    nv = scale.size
    L = np.zeros((nv, nv, nv))
    L[np.arange(nv), np.arange(nv), np.arange(nv)] = scale
    return L


# -- the SDP step against references -------------------------------------------------------------------------------

CASES = [dict(seed=s) for s in range(6)] + [
    dict(seed=10, trim_return=(0,), trim_return_tol=0.0),          # an equality pair of rows
    dict(seed=11, terminal_input_hold=True),                          # an equality row
    dict(seed=12, delta_max=np.array([0.0, 0.3, 0.3])),               # a pinned input
    dict(seed=13, tight=1.3), dict(seed=14, tight=1.2),              # binding lazy state rows
]


def _pinned(seed, delta_max):
    fit, stats, scaling, X, U, settings, _ = random_case(seed, H=20, state_bounds=False)
    m = fit.m
    delta = np.resize(delta_max, m)
    delta[0] = 0.0
    settings = dataclasses.replace(settings, delta_max=delta)
    return build_problem(fit, stats.ZZ, scaling, X[:, -1], U[:, -1], settings), settings, None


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


def _box(nv, lo, hi, A_ub=None, b_ub=None, A_eq=None, b_eq=None):
    return LinearConstraints(A_ub=np.zeros((0, nv)) if A_ub is None else np.asarray(A_ub, float),
                             b_ub=np.zeros(0) if b_ub is None else np.asarray(b_ub, float),
                             A_eq=np.zeros((0, nv)) if A_eq is None else np.asarray(A_eq, float),
                             b_eq=np.zeros(0) if b_eq is None else np.asarray(b_eq, float),
                             lb=np.full(nv, float(lo)), ub=np.full(nv, float(hi)))


# Found by mutation sample 13 (trace_inverse_ipm TraceInverseIPM._ipm__mutmut_113, TraceInverseIPM._ipm__mutmut_183).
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


# -- the stopping test and its tolerances --------------------------------------------------------------------------

def _cons(nv, lb, ub, A_ub=None, b_ub=None, A_eq=None, b_eq=None):
    return LinearConstraints(A_ub=np.zeros((0, nv)) if A_ub is None else np.asarray(A_ub, float),
                             b_ub=np.zeros(0) if b_ub is None else np.asarray(b_ub, float),
                             A_eq=np.zeros((0, nv)) if A_eq is None else np.asarray(A_eq, float),
                             b_eq=np.zeros(0) if b_eq is None else np.asarray(b_eq, float),
                             lb=np.broadcast_to(np.asarray(lb, float), (nv,)).copy(),
                             ub=np.broadcast_to(np.asarray(ub, float), (nv,)).copy())


def _corner(seed):
    """min sum_i 1 / (c_i + gain_i v_i), gain > 0, over the box and the rows sum_{i in S} v_i <=
    sum_{i in S} ub_i for every non-empty subset S: the optimum is the corner v* = ub, where
    every row but the lower bounds is active (so the gap is mostly suboptimality)."""
    rng = np.random.default_rng(seed)
    nv = 3 + seed % 2
    c, gain = rng.uniform(0.5, 2.0, nv), rng.uniform(0.5, 2.0, nv)
    lb, ub = -rng.uniform(0.1, 0.4, nv), rng.uniform(0.1, 0.4, nv)
    A = np.array([[float(i in S) for i in range(nv)]
                  for k in range(1, nv + 1) for S in itertools.combinations(range(nv), k)])
    cons = _cons(nv, lb, ub, A, A @ ub)
    return cons, np.diag(c), _diag_L(gain), 0.5 * rng.uniform(lb, ub), ub


# Found by mutation sample 14 (trace_inverse_ipm TraceInverseIPM._ipm__mutmut_148 lived).
def test_a_solution_is_within_tol_of_the_optimum_when_the_gap_alone_decides_the_stop():
    """With status optimal the relative gap p mu / max(1, |f|) is at most tol (the module's
    stopping test), and f(v) - f* <= gap + (terms in the residuals, far below it here), so
    (f(v) - f*) / f(v0) <= tol max(1, f(v) / f(v0)), f* = f(ub) exact.

    tol is put just under the gap of a traced iterate whose dual and primal residuals are
    already well below that gap (late iterates of 4 of these 40 problems), so the stop is
    decided by the gap test alone: a test looser by 2 returns that iterate, whose
    suboptimality (0.7-0.8 of its gap at this corner) exceeds tol by 1.3-1.6 times, where
    the next iterate's is 0.02 of tol.  (The iterates do not depend on tol, only where they
    stop.)"""
    checked = 0
    for seed in range(40):
        cons, C, L, v0, v_star = _corner(seed)
        f0, f_star = tr_inv(C, L, v0), tr_inv(C, L, v_star)
        p = 2 * cons.lb.size + cons.b_ub.size  # rows of G: the A_ub rows and both box sides
        # The relative dual residual divides by 1 + max|g|, g the gradient of f / f0: near
        # the end g is that at v*, -gain_i / (c_i + gain_i ub_i)^2 / f0.
        g_star = np.diag(L.sum(axis=2)) / np.diag(C + L @ v_star) ** 2 / f0
        probe = TraceInverseIPM(cons, tol=1e-12)
        probe.trace = []
        probe.solve(C, L, v0)
        for f, r_d, r_p, mu, _, _ in probe.trace:
            gap = mu * p / max(1.0, abs(f))
            if not (max(r_d / (1.0 + g_star.max()), r_p) <= gap / 2.2 and gap < 1e-3):
                continue
            tol = gap / 1.9
            status, v = TraceInverseIPM(cons, tol=tol).solve(C, L, v0)
            assert status == "optimal"
            f_v = tr_inv(C, L, v)
            assert f_v >= f_star * (1 - 1e-12) and cons.violation(v) <= 1e-9
            assert (f_v - f_star) / f0 <= tol * max(1.0, f_v / f0), (seed, tol, (f_v - f_star) / f0 / tol)
            checked += 1
    assert checked >= 10  # 14 such iterates


def _with_equality(seed):
    rng = np.random.default_rng(seed)
    nv = 2 + seed % 4
    c, gain = rng.uniform(2.5, 4.0, nv), rng.uniform(0.5, 2.0, nv) * rng.choice([-1.0, 1.0], nv)
    ne = 1 + seed % (nv - 1)
    A_eq = rng.normal(size=(ne, nv))
    b_eq = rng.uniform(-0.05, 0.05, ne)
    return _cons(nv, -1.0, 1.0, A_eq=A_eq, b_eq=b_eq), np.diag(c), _diag_L(gain), rng.uniform(-0.5, 0.5, nv)


# Found by mutation sample 15 (trace_inverse_ipm TraceInverseIPM._ipm__mutmut_134 lived).
@pytest.mark.parametrize("seed", range(4))
def test_an_equality_row_in_large_units_solves_like_the_same_row_in_unit_units(seed):
    """The equality residual is measured relative to 1 + |b_eq|: the same rows multiplied by
    1e6 (A_eq v = b_eq in other units) are the same problem, solved to the same objective.
    (Its floor in floating point is ~1e-16 |A_eq| |v| = 1e-10 here, so a residual multiplied
    by, not divided by, 1 + |b_eq| (2e4-4e4 here) never gets below tol.)"""
    cons, C, L, v0 = _with_equality(seed)
    big = _cons(cons.lb.size, cons.lb, cons.ub, A_eq=1e6 * cons.A_eq, b_eq=1e6 * cons.b_eq)
    f0 = tr_inv(C, L, v0)
    st1, v1 = TraceInverseIPM(cons).solve(C, L, v0)
    st2, v2 = TraceInverseIPM(big).solve(C, L, v0)
    assert st1 == st2 == "optimal"
    assert abs(tr_inv(C, L, v1) - tr_inv(C, L, v2)) <= 1e-7 * f0
    np.testing.assert_allclose(big.A_eq @ v2, big.b_eq, rtol=1e-9, atol=1e-9 * np.abs(big.A_eq).max())


# Found by mutation sample 17 (trace_inverse_ipm TraceInverseIPM._ipm__mutmut_126).
@pytest.mark.parametrize("seed", range(4))
def test_an_inequality_row_in_large_units_solves_like_the_same_row_in_unit_units(seed):
    """The primal residual is measured relative to 1 + |h|: a general row a v <= b (active at
    the optimum: the objective falls along every gain) multiplied by 1e6 is the same problem,
    solved to the same objective.  (Its floor in floating point is ~1e-16 |h| = 1e-10 in the
    large units, so a residual multiplied by, not divided by, 1 + |h| never gets below tol.)"""
    rng = np.random.default_rng(seed)
    nv = 2 + seed % 4
    C, gain = np.diag(rng.uniform(2.5, 4.0, nv)), rng.uniform(0.5, 2.0, nv)
    a, b = rng.uniform(0.5, 1.5, (1, nv)), np.array([0.3])
    small = _cons(nv, -1.0, 1.0, A_ub=a, b_ub=b)
    big = _cons(nv, -1.0, 1.0, A_ub=1e6 * a, b_ub=1e6 * b)
    v0 = np.full(nv, -0.2)
    L = _diag_L(gain)
    st1, v1 = TraceInverseIPM(small).solve(C, L, v0)
    st2, v2 = TraceInverseIPM(big).solve(C, L, v0)
    assert st1 == st2 == "optimal"
    assert abs(tr_inv(C, L, v1) - tr_inv(C, L, v2)) <= 1e-7 * tr_inv(C, L, v0)
    assert float((a @ v2)[0]) == pytest.approx(0.3, abs=1e-6)  # the row is active


def _small(seed):
    """Small problems in normalised units: nv = 1..6, W_hat = C + sum v_i L_i with rank-2 L_i
    (definite or not), box |v| <= 1, with slew rows, an equality row, or an interior optimum
    well inside the box (bounds inactive)."""
    rng = np.random.default_rng(seed)
    kind = seed % 5
    nv = 1 if kind == 0 else int(rng.integers(2, 7))
    d = int(rng.integers(1, 4)) if kind == 0 else int(rng.integers(max(2, nv // 2), nv + 3))
    L = np.zeros((d, d, nv))
    for i in range(nv):
        a = rng.normal(size=(d, 2))
        L[:, :, i] = a @ np.diag([1.0, -0.5 if kind == 3 else 0.3]) @ a.T
    B = rng.normal(size=(d, d))
    C = B @ B.T + d * np.eye(d)
    A_ub = b_ub = A_eq = b_eq = None
    if kind in (2, 3) and nv > 1:
        A_ub = np.eye(nv)[1:] - np.eye(nv)[:-1]
        b_ub = np.full(nv - 1, 0.5)
    if kind == 1:
        A_eq, b_eq = rng.normal(size=(1, nv)), rng.uniform(-0.3, 0.3, 1)
    if kind == 4:  # tr (diag(2 + v) (+) diag(2 - v))^-1: interior optimum v = 0, bounds far
        d = 2 * nv
        C = 2.0 * np.eye(d)
        L = np.zeros((d, d, nv))
        L[np.arange(nv), np.arange(nv), np.arange(nv)] = 1.0
        L[nv + np.arange(nv), nv + np.arange(nv), np.arange(nv)] = -1.0
    return _cons(nv, -1.0, 1.0, A_ub, b_ub, A_eq, b_eq), C, L, np.zeros(nv) if kind != 4 else rng.uniform(-0.9, 0.9, nv)


MAX_SMALL_ITERS = 16  # measured: at most 12 over the 40 problems below (7.3 on average); +1/3


# Written with the tests for the survivors of mutation samples 14 and 15 (the IPM as a solver).
def test_mehrotra_solves_small_well_conditioned_problems_in_few_iterations():
    """Mehrotra's predictor-corrector converges in a handful of iterations on small
    well-conditioned problems: at most MAX_SMALL_ITERS on each of 40 seeded ones (nv = 1
    included, with equality rows, slew rows, indefinite L_i, and an interior optimum well
    inside the box), each meeting its rows, the interior optima at v = 0."""
    counts = []
    for seed in range(40):
        cons, C, L, v0 = _small(seed)
        ipm = TraceInverseIPM(cons, max_iters=MAX_SMALL_ITERS)
        status, v = ipm.solve(C, L, v0)
        assert status == "optimal", (seed, status)
        assert cons.violation(v) <= 1e-7
        counts.append(ipm.iterations)
        if seed % 5 == 4:
            np.testing.assert_allclose(v, 0.0, atol=1e-6)
    assert max(counts) <= MAX_SMALL_ITERS


# Found by mutation sample 13 (trace_inverse_ipm TraceInverseIPM.__init____mutmut_19, TraceInverseIPM._ipm__mutmut_84,
# TraceInverseIPM._ipm__mutmut_373).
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


# -- the objective and the Newton step -----------------------------------------------------------------------------

# Found by mutation sample 14 (trace_inverse_ipm TraceInverseIPM._eval__mutmut_29).
def test_the_singularity_test_of_w_hat_is_relative_to_its_largest_eigenvalue():
    # Units must not decide it: the same W_hat scaled by 1e-6 (largest eigenvalue 1e-3, below
    # 1) is singular or not exactly when the unscaled one is.
    ipm = TraceInverseIPM(scalar_problem().constraints)
    L0 = np.zeros((1, 3, 3))
    for scale in (1.0, 1e-6):
        assert ipm._eval(scale * np.diag([1e-13, 1.0, 1e3]), L0, np.zeros(1), 1.0) is None
        f, g, V = ipm._eval(scale * np.diag([1e-10, 1.0, 1e3]), L0, np.zeros(1), 1.0)
        assert f == pytest.approx((1e10 + 1.0 + 1e-3) / scale)


# Found by mutation sample 12 (the first sampled run of design/).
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


# Found by mutation sample 17 (trace_inverse_ipm TraceInverseIPM._ipm__mutmut_329).
@pytest.mark.parametrize("which", [0, 3])
def test_a_newton_step_with_a_non_finite_part_is_a_numerical_error_not_a_step(which, monkeypatch):
    # A NaN in the step of v (which = 0) or of the multipliers z (which = 3) alone must stop the
    # IPM with status numerical_error and no iterate.
    real = trace_inverse_ipm._newton

    def poisoned(*args):
        step = real(*args)
        if step is None:
            return None
        step = list(step)
        step[which] = np.full_like(step[which], np.nan)
        return tuple(step)

    monkeypatch.setattr(trace_inverse_ipm, "_newton", poisoned)
    L = np.zeros((2, 2, 1))
    L[0, 0, 0], L[1, 1, 0] = 1.0, -1.0
    assert TraceInverseIPM(_box(1, -0.9, 0.9)).solve(np.eye(2), L, np.array([0.5])) == (
        NUMERICAL, None)


def _woodbury_case(seed, nv=12):
    """A problem the Woodbury factorisation applies to (no equalities, rank-3 Hessian, two dense
    rows, box and slew rows of bandwidth 1)."""
    rng = np.random.default_rng(seed)
    L = np.zeros((2, 2, nv))
    for i in range(nv):
        a = rng.normal(size=2)
        L[:, :, i] = np.outer(a, a)
    dense = rng.uniform(0.5, 1.5, size=(2, nv))
    slew = np.eye(nv)[1:] - np.eye(nv)[:-1]
    A_ub = np.vstack([dense, slew, -slew])
    b_ub = np.concatenate([rng.uniform(0.2, 2.0, 2) * nv / 10, np.full(2 * (nv - 1), 0.3)])
    return _cons(nv, -1.0, 1.0, A_ub, b_ub), np.eye(2), L, np.zeros(nv)


# Found by mutation sample 15 (trace_inverse_ipm TraceInverseIPM._ipm__mutmut_323 lived).
@pytest.mark.parametrize("seed", range(3))
def test_a_corrector_that_woodbury_cannot_solve_accurately_is_solved_densely_to_the_same_step(monkeypatch, seed):
    """When a Woodbury solve fails its residual check, _ipm refactors densely and solves the
    same system: with every corrector's Woodbury solve rejected (the predictor's accepted),
    the iterates are those of the dense factorisation throughout."""
    cons, C, L, v0 = _woodbury_case(seed)

    def run():
        ipm = TraceInverseIPM(cons)
        ipm.trace = []
        status, v = ipm.solve(C, L, v0)
        return status, v, ipm.trace, ipm.iterations

    newton = trace_inverse_ipm._newton
    calls = []

    def reject_correctors(fac, *args):
        # A Woodbury solve right after an accepted Woodbury solve is that iteration's corrector.
        corrector = fac[0] == "wood" and calls[-1:] == [("wood", True)]
        step = None if corrector else newton(fac, *args)
        calls.append((fac[0], step is not None))
        return step

    monkeypatch.setattr(trace_inverse_ipm, "_newton", reject_correctors)
    status, v, trace, iters = run()
    rejected = sum(1 for a, b in zip(calls, calls[1:]) if a == ("wood", True) and b == ("wood", False))
    assert rejected >= len(trace) // 2  # most correctors did take the fallback
    monkeypatch.setattr(trace_inverse_ipm, "_newton", newton)
    monkeypatch.setattr(trace_inverse_ipm, "WOODBURY_SHARE", 0.0)  # dense factorisations only
    status_d, v_d, trace_d, iters_d = run()
    assert status == status_d == "optimal"
    assert iters == iters_d
    np.testing.assert_allclose([t[0] for t in trace], [t[0] for t in trace_d], rtol=1e-7)
    assert abs(tr_inv(C, L, v) - tr_inv(C, L, v_d)) <= 1e-9 * tr_inv(C, L, v0)


# Found by mutation sample 14 (trace_inverse_ipm _build__mutmut_172).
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


# Found by mutation sample 12 (the first sampled run of design/).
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


# Found by mutation sample 12 (the first sampled run of design/).
def test_max_step_is_the_largest_step_to_the_boundary_up_to_one():
    x = np.array([1.0, 2.0, 0.5])
    assert _max_step(x, np.array([0.0, 1.0, 2.0])) == 1.0  # no component decreases
    assert _max_step(x, np.array([-4.0, 1.0, -0.25])) == 0.25  # x0 + 0.25 * -4 = 0
    assert _max_step(x, np.array([-0.5, -0.5, -0.1])) == 1.0  # the boundary is beyond a = 1


# -- rows: pairs, equalities, pinned inputs ------------------------------------------------------------------------

# Found by mutation sample 12 (the first sampled run of design/).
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


# Found by mutation sample 13 (trace_inverse_ipm _pairs__mutmut_16, _pairs__mutmut_40).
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


# Found by mutation sample 13 (trace_inverse_ipm TraceInverseIPM._build__mutmut_34).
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


# Found by mutation sample 16 (trace_inverse_ipm TraceInverseIPM._build__mutmut_17).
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


# Found by mutation sample 12 (the first sampled run of design/).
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


# Found by mutation sample 13 (trace_inverse_ipm TraceInverseIPM._build__mutmut_91,
# TraceInverseIPM._build__mutmut_215).
def test_a_single_entry_row_next_to_an_empty_row_builds_and_solves():
    # The only inequality entries: one row with a single entry, then an empty row (a trim
    # return on a state no input moves); the input is pinned, so there are no box rows.
    pin = np.array([0.3])
    cons = LinearConstraints(A_ub=np.array([[1.0], [0.0]]), b_ub=np.array([1.0, 1.0]),
                             A_eq=np.zeros((0, 1)), b_eq=np.zeros(0), lb=pin.copy(), ub=pin.copy())
    status, v = TraceInverseIPM(cons).solve(np.eye(1), np.ones((1, 1, 1)), np.zeros(1))
    assert status == "optimal"
    np.testing.assert_allclose(v, pin, atol=1e-12)


# Found by mutation sample 12 (the first sampled run of design/).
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


# Found by mutation sample 16 (trace_inverse_ipm TraceInverseIPM._build__mutmut_108).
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


# Found by mutation sample 12 (the first sampled run of design/).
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


# Found by mutation sample 16 (trace_inverse_ipm TraceInverseIPM.onto_equalities__mutmut_2).
def test_onto_equalities_puts_a_point_on_a_single_equality_row_by_the_least_norm_move():
    # One equality v1 + v2 = 1: from (0.3, 0.3) the least-norm correction is (0.2, 0.2).
    cons = _box(2, -5.0, 5.0, A_eq=[[1.0, 1.0]], b_eq=[1.0])
    np.testing.assert_allclose(TraceInverseIPM(cons).onto_equalities(np.array([0.3, 0.3])), [0.5, 0.5],
                               atol=1e-14)
    free = _box(2, -5.0, 5.0)  # no equality: unchanged
    np.testing.assert_array_equal(TraceInverseIPM(free).onto_equalities(np.array([0.3, 0.3])), [0.3, 0.3])


# -- deadlines -----------------------------------------------------------------------------------------------------

# Found by mutation sample 12 (the first sampled run of design/).
def test_an_ipm_out_of_time_at_its_start_returns_no_iterate():
    # A deadline already passed: the start is no improvement, so there is nothing to return.
    problem = design_problem(2, H=10)[0]
    v0 = problem.hold_plan()
    C, L = problem.lmi_affine(problem.z_new(v0))
    ipm = TraceInverseIPM(problem.constraints)
    assert ipm.solve(C, L, v0, deadline=time.perf_counter() - 1.0) == (DEADLINE, None)
    assert ipm.solve(C, L, v0)[0] == "optimal"  # and it was not optimal already


class Clock:
    """A perf_counter that advances by one per call."""

    def __init__(self):
        self.now = 0.0

    def perf_counter(self):
        self.now += 1.0
        return self.now


def _deadline_runs(monkeypatch, cons, C, L, v0, ks=range(2, 9)):
    """Stop the IPM at its k-th deadline check for each k: [(k, status, v)]."""
    out = []
    for k in ks:
        clock = Clock()
        monkeypatch.setattr(trace_inverse_ipm, "time", types.SimpleNamespace(perf_counter=clock.perf_counter))
        out.append((k,) + TraceInverseIPM(cons).solve(C, L, v0, deadline=k - 0.5))
    return out


# Found by mutation sample 13 (trace_inverse_ipm TraceInverseIPM._ipm__mutmut_167).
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


# Found by mutation sample 14 (trace_inverse_ipm TraceInverseIPM._ipm__mutmut_74, _81 lived).
def test_a_deadline_iterate_is_returned_only_if_it_met_the_equality_rows_to_feas_tol(monkeypatch):
    """An iterate returned at the deadline met the equality rows to FEAS_TOL (1 + max|b_eq|)
    before solve() projected it onto them.  W_hat = diag(0.5 + v), v1 = v2 (b_eq = 0), from
    (1, -0.3): the equality residual falls ~100x per iteration and is 1.34e-9 at the sixth
    check, inside (FEAS_TOL, 2 FEAS_TOL], so that iterate is withheld."""
    cons = _cons(2, -0.4, 2.0, A_eq=[[1.0, -1.0]], b_eq=[0.0])
    projected = []
    onto = TraceInverseIPM.onto_equalities

    def recording(self, v):
        projected.append(float(np.max(np.abs(self.A_eq @ v - self.b_eq))))
        return onto(self, v)

    monkeypatch.setattr(TraceInverseIPM, "onto_equalities", recording)
    withheld = 0
    for k in range(2, 13):
        monkeypatch.setattr(trace_inverse_ipm, "time", types.SimpleNamespace(perf_counter=Clock().perf_counter))
        projected.clear()
        status, v = TraceInverseIPM(cons).solve(0.5 * np.eye(2), _diag_L(np.ones(2)), np.array([1.0, -0.3]),
                                                deadline=k - 0.5)
        assert status in ("deadline", "optimal")  # optimal: converged before the k-th check
        if v is None:
            withheld += 1
        elif status == "deadline":
            assert projected[0] <= trace_inverse_ipm.FEAS_TOL * (1.0 + 0.0), (k, projected[0])
            assert abs(v[0] - v[1]) <= 1e-15
    assert withheld >= 1


# Found by mutation sample 13 (trace_inverse_ipm TraceInverseIPM._ipm__mutmut_113, TraceInverseIPM._ipm__mutmut_183).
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
