"""Promises of the interior-point method in design/trinv.py (TraceInverseIPM._ipm) as a solver:
what its stopping test guarantees about the point it returns, that its tolerances are relative
to the problem's units, what an iterate returned at a deadline meets, that the Woodbury speed
path changes nothing, and how few iterations Mehrotra's method needs on small well-conditioned
problems.

Each check is computed from the problem data in the test (exact optima of separable problems,
a plain inverse for tr W_hat^-1), never from the solver's own residuals (its trace only picks a
tol at which its stopping decision is tight); deadlines are reached by replacing the clock,
iteration counts are deterministic, and nothing is timed.
"""

import itertools
import types

import numpy as np
import pytest
from test_ccp_contract import Clock

from input_design_ros.design import trinv
from input_design_ros.design.problem import LinearConstraints
from input_design_ros.design.trinv import TraceInverseIPM


def _cons(nv, lb, ub, A_ub=None, b_ub=None, A_eq=None, b_eq=None):
    return LinearConstraints(A_ub=np.zeros((0, nv)) if A_ub is None else np.asarray(A_ub, float),
                             b_ub=np.zeros(0) if b_ub is None else np.asarray(b_ub, float),
                             A_eq=np.zeros((0, nv)) if A_eq is None else np.asarray(A_eq, float),
                             b_eq=np.zeros(0) if b_eq is None else np.asarray(b_eq, float),
                             lb=np.broadcast_to(np.asarray(lb, float), (nv,)).copy(),
                             ub=np.broadcast_to(np.asarray(ub, float), (nv,)).copy())


def _diag_L(scale):
    """L with W_hat = C + diag(scale * v) (d = nv)."""
    nv = scale.size
    L = np.zeros((nv, nv, nv))
    L[np.arange(nv), np.arange(nv), np.arange(nv)] = scale
    return L


def tr_inv(C, L, v):
    """tr (C + L v)^-1 by a plain inverse (independent of the solver)."""
    return float(np.trace(np.linalg.inv(C + L @ v)))


# -- the stopping test's gap bound -------------------------------------------------------------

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


# -- relative tolerances -----------------------------------------------------------------------

def _with_equality(seed):
    rng = np.random.default_rng(seed)
    nv = 2 + seed % 4
    c, gain = rng.uniform(2.5, 4.0, nv), rng.uniform(0.5, 2.0, nv) * rng.choice([-1.0, 1.0], nv)
    ne = 1 + seed % (nv - 1)
    A_eq = rng.normal(size=(ne, nv))
    b_eq = rng.uniform(-0.05, 0.05, ne)
    return _cons(nv, -1.0, 1.0, A_eq=A_eq, b_eq=b_eq), np.diag(c), _diag_L(gain), rng.uniform(-0.5, 0.5, nv)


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
        monkeypatch.setattr(trinv, "time", types.SimpleNamespace(perf_counter=Clock().perf_counter))
        projected.clear()
        status, v = TraceInverseIPM(cons).solve(0.5 * np.eye(2), _diag_L(np.ones(2)), np.array([1.0, -0.3]),
                                                deadline=k - 0.5)
        assert status in ("deadline", "optimal")  # optimal: converged before the k-th check
        if v is None:
            withheld += 1
        elif status == "deadline":
            assert projected[0] <= trinv.FEAS_TOL * (1.0 + 0.0), (k, projected[0])
            assert abs(v[0] - v[1]) <= 1e-15
    assert withheld >= 1


# -- the Woodbury path's fallback --------------------------------------------------------------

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

    newton = trinv._newton
    calls = []

    def reject_correctors(fac, *args):
        # A Woodbury solve right after an accepted Woodbury solve is that iteration's corrector.
        corrector = fac[0] == "wood" and calls[-1:] == [("wood", True)]
        step = None if corrector else newton(fac, *args)
        calls.append((fac[0], step is not None))
        return step

    monkeypatch.setattr(trinv, "_newton", reject_correctors)
    status, v, trace, iters = run()
    rejected = sum(1 for a, b in zip(calls, calls[1:]) if a == ("wood", True) and b == ("wood", False))
    assert rejected >= len(trace) // 2  # most correctors did take the fallback
    monkeypatch.setattr(trinv, "_newton", newton)
    monkeypatch.setattr(trinv, "WOODBURY_SHARE", 0.0)  # dense factorisations only
    status_d, v_d, trace_d, iters_d = run()
    assert status == status_d == "optimal"
    assert iters == iters_d
    np.testing.assert_allclose([t[0] for t in trace], [t[0] for t in trace_d], rtol=1e-7)
    assert abs(tr_inv(C, L, v) - tr_inv(C, L, v_d)) <= 1e-9 * tr_inv(C, L, v0)


# -- few iterations ----------------------------------------------------------------------------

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
