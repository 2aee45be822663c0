"""Convex–concave planners on a :class:`DesignProblem` (Section IV, appendix).

- ``sdp``: minimise ``tr W_hat^-1`` at each iterate.  ``W_hat <= W`` so the true
  objective ``tr W^-1`` never rises from one iterate to the next: no line search or tuning.
  Each step is solved by the structure-exploiting interior-point method of :mod:`.trace_inverse_ipm`
  (``sdp_solver="ipm"``, the default) or as the Schur-complement SDP by Clarabel
  (``"clarabel"``, the reference); a step the IPM cannot finish is handed to Clarabel.
- ``lp``: the paper's surrogate ``max tr W_hat``, iterated the same way (a linear program);
  with a sigma^2 model (``validity_model``) whitened by the information so far and each step
  line-searched on tr Gamma with the predicted sigma^2 (:func:`_ccp_lp_priced`).
- ``fw``: Frank–Wolfe on the true objective (with a sigma^2 model, tr W^-1 times the sigma^2 it
  predicts, gradient included): each step is the same LP with the gradient of
  ``tr W^-1`` as its cost, then an exact line search.  It keeps the LP's speed but weights
  directions by ``W^-2``, so it cannot pour all information into one direction as the plain
  LP surrogate can; monotone, so it never ends worse than where it starts.
- ``dopt``: Frank–Wolfe on ``-log det W`` (D-optimal design) with the same machinery.

All planners start from a feasible plan and return feasible plans; every failure becomes a
status and the fallback plan (hold the last input), never an exception.

Deadlines: ``deadline`` is a ``time.perf_counter()`` value.  Every loop checks it before an
iteration and the solvers get the time left (HiGHS and Clarabel time limits, the IPM checks it
every Newton step), so a planner returns within about one Newton step or LP solve after it,
with its best feasible iterate and status :data:`DEADLINE`.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import minimize_scalar

from input_design_ros.parameters import CCP_MAX_ITERS

from .problem import DesignProblem, InfeasibleDesign, trace_gamma
from .slew import ramp_feasible
from .solvers import LinearProgram, SchurSDP
from .status import DEADLINE, INFEASIBLE, MAX_ITERS, OPTIMAL, SOLVER_ERROR, USABLE
from .trace_inverse_ipm import TraceInverseIPM
from .validity import Sigma2Model, predicted

FEAS_TOL = 1e-7

# What a plan says when the deadline came before any iteration of its method.
BEFORE_FIRST_ITERATION = "deadline before the first iteration: the best feasible start"
SDP_SOLVERS = ("ipm", "clarabel")


def past(deadline: float | None) -> bool:
    return deadline is not None and time.perf_counter() >= deadline


class LazyLP:
    """A :class:`LinearProgram` built on its first solve: building HiGHS' model is most of a
    plan's set-up at large sizes (47 ms at n 15, m 6, H 133), wasted when the deadline has
    passed and a feasible start is returned as it is."""

    def __init__(self, cons):
        self.cons = cons
        self._lp = None

    def solve(self, cost, deadline=None):
        if self._lp is None and past(deadline):
            return DEADLINE, None
        if self._lp is None:
            self._lp = LinearProgram(self.cons)
        return self._lp.solve(cost, deadline)


@dataclass
class PlanResult:
    """A plan in planner coordinates.

    u (H, m) inputs, x (H+1, n) predicted states from x_0, objective = predicted tr Gamma after
    the plan, history = objective per accepted iterate (history[0] is the starting plan).
    status: ``optimal`` (converged), ``max_iters``, ``infeasible`` or ``solver_error``; for the
    last two ``u`` is the fallback plan and ``message`` says why.
    """

    method: str
    status: str
    u: np.ndarray
    x: np.ndarray
    objective: float
    iterations: int
    solve_time_s: float
    history: list[float] = field(default_factory=list)
    message: str = ""
    solver_violation: float = 0.0

    @property
    def ok(self) -> bool:
        return self.status in USABLE


def _finish(problem: DesignProblem, method: str, status: str, v: np.ndarray, it: int, t0: float,
            history: list[float], message: str = "", clip: bool = True) -> PlanResult:
    if status == DEADLINE and it == 0 and not message:
        message = BEFORE_FIRST_ITERATION
    if clip:
        v = np.clip(v, problem.constraints.lb, problem.constraints.ub)
    return PlanResult(method, status, problem.inputs(v).copy(), problem.states(v),
                      problem.objective(v), it, time.perf_counter() - t0, history, message)


def fallback(problem: DesignProblem, method: str, status: str, message: str, t0: float) -> PlanResult:
    v = problem.hold_plan()
    # Not clipped: from a last input outside the box the hold ramps in at the slew limit.
    return _finish(problem, method, status, v, 0, t0, [], message, clip=False)


def best_candidate(problem: DesignProblem, candidates, objective: Callable[[np.ndarray], float],
                   tol: float) -> tuple[np.ndarray | None, float]:
    """(v, objective(v)) of the candidate plan, clipped into the box, that breaks no row by more
    than ``tol`` and has the least ``objective``; (None, inf) when none does (the earlier of two
    equally good ones)."""
    best, best_f = None, np.inf
    cons = problem.constraints
    for c in candidates:
        c = np.clip(np.asarray(c, float).reshape(-1), cons.lb, cons.ub)
        if cons.violation(c) <= tol:
            f = objective(c)
            if f < best_f:
                best, best_f = c, f
    return best, best_f


def feasible_start(problem: DesignProblem, lp: LinearProgram, candidates: list[np.ndarray],
                   deadline: float | None = None, objective: Callable[[np.ndarray], float] | None = None):
    """The best feasible candidate plan (by ``objective``, default the true objective), else any
    feasible point."""
    best, _ = best_candidate(problem, candidates, problem.objective if objective is None else objective, FEAS_TOL)
    if best is not None:
        return OPTIMAL, best
    status, v = lp.solve(np.zeros(problem.nv), deadline)
    return status, v


def sinusoid_start(problem: DesignProblem, rng: np.random.Generator) -> np.ndarray:
    """The reference's start: one sinusoid per input with random amplitude and frequency."""
    s = problem.spec
    H, m = problem.H, problem.m
    half = 0.5 * (s.u_max - s.u_min)
    mid = 0.5 * (s.u_max + s.u_min)
    t = np.arange(H)[:, None]
    amp = rng.uniform(0.3, 1.0, m) * half
    # Fastest frequency the slew limit allows at this amplitude: 2 pi f A <= delta.
    f_cap = s.delta_max / (2 * np.pi * np.maximum(amp, 1e-12))
    freq = rng.uniform(0.2, 1.0, m) * np.minimum(f_cap, 0.5)
    u = mid + amp * np.sin(2 * np.pi * freq * t + rng.uniform(0, 2 * np.pi, m))
    return ramp_feasible(u, problem.u_prev, s.u_min, s.u_max, s.delta_max).reshape(-1)


def plan_ccp(problem: DesignProblem, method: str = "sdp", init: list[np.ndarray] | None = None,
             max_iters: int | None = None, tol: float = 1e-3, seed: int = 0,
             deadline: float | None = None, sdp_solver: str = "ipm",
             sigma2_model: Sigma2Model | None = None) -> PlanResult:
    """Run the convex–concave procedure (``sdp``/``lp``) or Frank–Wolfe (``fw``/``dopt``).

    deadline: ``time.perf_counter()`` value to return by (None: none); sdp_solver: ``ipm`` or
    ``clarabel`` for the SDP steps.  sigma2_model (``validity_model``): the start, the LP's steps
    and Frank–Wolfe's (``fw``) are judged by tr Gamma with the sigma^2 it predicts (see
    :func:`priced`); the SDP's steps are not."""
    t0 = time.perf_counter()
    if sdp_solver not in SDP_SOLVERS:
        raise ValueError(f"unknown sdp_solver {sdp_solver!r}; choose from {', '.join(SDP_SOLVERS)}")
    try:
        lp = LazyLP(problem.constraints)
        candidates = list(init or []) + [sinusoid_start(problem, np.random.default_rng(seed))]
        price = None if sigma2_model is None else priced(problem, sigma2_model)
        status, v = feasible_start(problem, lp, candidates, deadline, price)
        if v is None:
            if status == DEADLINE:
                return fallback(problem, method, DEADLINE, "the deadline passed before any "
                                "feasible plan was found; holding the last input", t0)
            return fallback(problem, method, INFEASIBLE,
                            f"no plan satisfies the constraints (HiGHS: {status})", t0)
        if past(deadline):
            return _finish(problem, method, DEADLINE, v, 0, t0, [problem.objective(v)])
        if method == "sdp":
            return _ccp_sdp(problem, v, max_iters or CCP_MAX_ITERS["sdp"], tol, t0, deadline, sdp_solver)
        if method == "lp":
            if price is not None:
                return _ccp_lp_priced(problem, lp, v, max_iters or CCP_MAX_ITERS["lp_priced"], tol, t0, deadline,
                                      sigma2_model)
            return _ccp_lp(problem, lp, v, max_iters or CCP_MAX_ITERS["lp"], tol, t0, deadline)
        if method in ("fw", "dopt"):
            return frank_wolfe(problem, lp, v, max_iters or CCP_MAX_ITERS[method], tol, t0, criterion=method,
                               deadline=deadline, sigma2_model=sigma2_model if method == "fw" else None)
        raise ValueError(f"unknown method {method!r}")
    except InfeasibleDesign as exc:
        return fallback(problem, method, INFEASIBLE, str(exc), t0)
    except (np.linalg.LinAlgError, FloatingPointError, RuntimeError) as exc:
        return fallback(problem, method, SOLVER_ERROR, f"{type(exc).__name__}: {exc}", t0)


class SDPStep:
    """One CCP step ``min tr W_hat^-1``: the IPM, with Clarabel for a step it cannot finish
    (or Clarabel alone).  Both keep their active lazy rows across the CCP iterations."""

    def __init__(self, problem: DesignProblem, solver: str = "ipm"):
        self.problem = problem
        self.ipm = TraceInverseIPM(problem.constraints) if solver == "ipm" else None
        self._clarabel = None
        self.used: list[str] = []  # which solver produced each step (for tests and bench)

    @property
    def clarabel(self) -> SchurSDP:
        if self._clarabel is None:
            self._clarabel = SchurSDP(self.problem, self.problem.constraints)
        return self._clarabel

    def solve(self, v: np.ndarray, deadline: float | None) -> tuple[str, np.ndarray | None]:
        C, L = self.problem.lmi_affine(self.problem.z_new(v))
        if self.ipm is not None:
            st, v_new = self.ipm.solve(C, L, v, deadline)
            if v_new is not None or st == DEADLINE:
                self.used.append("ipm")
                return st, v_new
        self.used.append("clarabel")
        st, v_new = self.clarabel.solve(C, L, deadline)
        if v_new is not None and self.ipm is not None:
            v_new = self.ipm.onto_equalities(v_new)
        return st, v_new


def _ccp_sdp(problem, v, max_iters, tol, t0, deadline, solver) -> PlanResult:
    step = SDPStep(problem, solver)
    f = problem.objective(v)
    history = [f]
    status = MAX_ITERS
    it = 0
    worst = 0.0
    for it in range(1, max_iters + 1):
        if past(deadline):
            status = DEADLINE
            it -= 1
            break
        st, v_new = step.solve(v, deadline)
        if st == DEADLINE:
            status = DEADLINE
            if v_new is not None and problem.constraints.violation(v_new) <= FEAS_TOL:
                v_new = np.clip(v_new, problem.constraints.lb, problem.constraints.ub)
                if problem.objective(v_new) < f:  # a feasible IPM iterate that already improves
                    v = v_new
                    history.append(problem.objective(v))
            break
        viol = np.inf if v_new is None else problem.constraints.violation(v_new)
        if v_new is not None and viol > FEAS_TOL:
            # An inaccurate step (Clarabel on a badly scaled problem broke a slew row by 1e-5,
            # which the final limiter then spread over the plan): keep the feasible iterate.
            st, v_new = f"a step broke its rows by {viol:.2g}", None
        if v_new is None:
            if it == 1:
                return _finish(problem, "sdp", SOLVER_ERROR, v, 0, t0, history,
                               f"SDP step: {st}; returning the feasible starting plan")
            status = OPTIMAL
            break
        v_new = np.clip(v_new, problem.constraints.lb, problem.constraints.ub)
        f_new = problem.objective(v_new)
        if f_new > f:  # only solver inaccuracy can do this: keep the better iterate
            status = OPTIMAL
            break
        worst = max(worst, viol)
        v, f_prev, f = v_new, f, f_new
        history.append(f)
        if (f_prev - f) <= tol * abs(f_prev):
            status = OPTIMAL
            break
    out = _finish(problem, "sdp", status, v, it, t0, history)
    out.solver_violation = worst
    return out


def _ccp_lp(problem, lp, v, max_iters, tol, t0, deadline) -> PlanResult:
    history = [problem.objective(v)]
    best_v, best_f = None, np.inf
    status = MAX_ITERS
    trw_prev = None
    it = 0
    worst = 0.0
    start = v
    for it in range(1, max_iters + 1):
        if past(deadline):
            status, it = DEADLINE, it - 1
            break
        Zc = problem.z_new(v)
        # d tr(W_hat)/dv_i = 2 <Zc, E_i>: maximise it.
        grad = 2.0 * np.einsum("at,ati->i", Zc, problem.E)
        st, v_new = lp.solve(-grad, deadline)
        if v_new is None:
            if st == DEADLINE:
                status = DEADLINE
            elif best_v is None:
                return _finish(problem, "lp", SOLVER_ERROR, v, 0, t0, history, f"HiGHS: {st}")
            break
        viol = problem.constraints.violation(v_new)
        if viol > FEAS_TOL:  # HiGHS outside its tolerance: keep what is feasible
            break
        worst = max(worst, viol)
        v = v_new
        f = problem.objective(v)
        history.append(f)
        if f < best_f:
            best_v, best_f = v, f
        Zn = problem.z_new(v)
        trw = float(np.sum(Zn * Zn))
        if trw_prev is not None and abs(trw - trw_prev) <= tol * abs(trw_prev):
            status = OPTIMAL
            break
        trw_prev = trw
    if best_v is None:  # no iterate (deadline) or every one left W singular: keep the start
        if it == 0:
            msg = ""
        elif status == DEADLINE and len(history) == 1:
            msg = "the deadline came during the first LP solve; the feasible start is kept"
        else:
            msg = "no LP iterate gave a non-singular information matrix"
        out = _finish(problem, "lp", status, start, it, t0, history, msg)
    else:
        out = _finish(problem, "lp", status, best_v, it, t0, history)
    out.solver_violation = worst
    return out


def priced(problem: DesignProblem, model: Sigma2Model) -> Callable[[np.ndarray], float]:
    """Plan v (nv,) -> tr Gamma after it with the sigma^2 ``model`` predicts for its columns: the
    objective a plan is finally chosen by under ``validity_model``."""
    return lambda v: predicted(problem, v, model)[0]


def _lp_vertex(problem, lp, cost, deadline):
    """(stop, vertex, violation) of the LP for ``cost``: vertex None when the solve gave none
    (``stop`` DEADLINE if the deadline cut it) or when HiGHS left its tolerance (every iterate so
    far is feasible: the loop keeps it)."""
    st, s_vertex = lp.solve(cost, deadline)
    if s_vertex is None:
        return (DEADLINE if st == DEADLINE else None), None, 0.0
    viol = problem.constraints.violation(s_vertex)
    if viol > FEAS_TOL:
        return None, None, viol
    return None, s_vertex, viol


def _ccp_lp_priced(problem, lp, v, max_iters, tol, t0, deadline, model) -> PlanResult:
    """The LP surrogate made validity-aware (``validity_model``).  The paper's surrogate of tr W^-1
    is ``max tr W_hat``; this one is the linearised log of ``sigma^2 / tr(W_k^-1 W)``:

    - **the information in the coordinates the information so far whitens**, ``tr(W_k^-1 W)`` at
      the iterate's ``W_k``.  The plain ``tr W`` depends on how the regressors are scaled and
      pours every input into the largest gain, which tr W^-1 barely rewards; whitened, the
      directions already well known weigh little;
    - **divided by the sigma^2 the plan will leave** (the ``model``'s): in log form, the LP's cost
      is ``d log sigma^2 - d log tr(W_k^-1 W)`` at ``v_k`` (the Dinkelbach form of a ratio);
    - **each step taken only as far as it lowers the criterion a plan is finally judged by**
      (tr Gamma with the predicted sigma^2): the LP's vertex ``s`` gives the direction, a bounded
      line search on ``v + gamma (s - v)`` the length, so the plan never ends above its start.

    Measured in the C172 epochs (docs/experiments.md, "The LP that does not lose"; seeds 0 / 100 /
    200, 20 runs, final tr Cov / the multisine's): the plain surrogate's direction with the same line
    search 1.02 (seed 0); whitened 0.96 / 0.96 / 1.03; whitened and priced, 3 steps 0.83 / 0.85 /
    0.99, 10 steps (the default, :data:`~input_design_ros.parameters.CCP_MAX_ITERS`) 0.74 / - / 0.90,
    30 steps - / 0.84 / 0.98."""
    price = priced(problem, model)
    f = price(v)
    history = [problem.objective(v)]
    status = MAX_ITERS
    it = 0
    worst = 0.0
    for it in range(1, max_iters + 1):
        if past(deadline):
            status, it = DEADLINE, it - 1
            break
        Zn = problem.z_new(v)
        Wi = np.linalg.inv(problem.W_past + Zn @ Zn.T)
        gain = 2.0 * np.einsum("at,ati->i", Wi @ Zn, problem.E) / Wi.shape[0]  # of log tr(W_k^-1 W)
        s2 = model.predict(Zn)
        cost = np.einsum("at,ati->i", model.gradient(Zn), problem.E) / s2 if s2 > 0 else 0.0  # of log sigma^2
        stop, s_vertex, viol = _lp_vertex(problem, lp, cost - gain, deadline)
        if s_vertex is None:
            status = stop or status
            break
        worst = max(worst, viol)
        direction = s_vertex - v

        def along(gamma):  # called only in this iteration
            return price(v + gamma * direction)  # noqa: B023

        res = minimize_scalar(along, bounds=(0.0, 1.0), method="bounded", options={"xatol": 1e-3})
        gamma = float(res.x) if res.fun < along(1.0) else 1.0
        f_new = along(gamma)
        if not f_new < f * (1.0 - 0.1 * tol):
            status = OPTIMAL
            break
        v, f = v + gamma * direction, f_new
        history.append(problem.objective(v))
    out = _finish(problem, "lp", status, v, it, t0, history)
    out.solver_violation = worst
    return out


def _criterion(problem: DesignProblem, criterion: str, model: Sigma2Model | None = None):
    """Value and gradient (w.r.t. the new columns Zn) of the design criterion, both of (W, Zn)
    with W = W_past + Zn Zn^T; ``fw`` with a sigma^2 ``model`` is tr W^-1 times its predicted
    sigma^2, whose gradient adds tr W^-1 times the sigma^2's."""
    s2 = problem.sigma2

    def value(W, Zn):
        if criterion == "fw":
            return trace_gamma(W, s2 if model is None else model.predict(Zn))
        sign, logdet = np.linalg.slogdet(0.5 * (W + W.T))
        return -logdet if sign > 0 else np.inf

    def grad_zn(W, Zn):
        Wi = np.linalg.inv(W)
        if criterion != "fw":
            return -2.0 * Wi @ Zn
        if model is None:
            return -2.0 * s2 * (Wi @ Wi) @ Zn
        return -2.0 * model.predict(Zn) * (Wi @ Wi) @ Zn + float(np.trace(Wi)) * model.gradient(Zn)

    return value, grad_zn


def frank_wolfe(problem, lp, v, max_iters, tol, t0, criterion="fw", deadline=None,
                sigma2_model: Sigma2Model | None = None) -> PlanResult:
    value, grad_zn = _criterion(problem, criterion, sigma2_model)
    Zn = problem.z_new(v)
    W = problem.W_past + Zn @ Zn.T
    f = value(W, Zn)
    history = [problem.objective(v)]
    status = MAX_ITERS
    it = 0
    worst = 0.0
    for it in range(1, max_iters + 1):
        if past(deadline):
            status, it = DEADLINE, it - 1
            break
        g = np.einsum("at,ati->i", grad_zn(W, Zn), problem.E)
        stop, s_vertex, viol = _lp_vertex(problem, lp, g, deadline)
        if s_vertex is None:
            status = stop or status
            break
        worst = max(worst, viol)
        direction = s_vertex - v
        gap = -float(g @ direction)  # >= f - f* for convex f; a stationarity measure otherwise
        if gap <= tol * abs(f):
            status = OPTIMAL
            break
        Dn = problem.E @ direction
        cross = Zn @ Dn.T
        quad = Dn @ Dn.T

        def along(gamma):  # called only in this iteration
            return value(W + gamma * (cross + cross.T) + gamma * gamma * quad, Zn + gamma * Dn)  # noqa: B023

        res = minimize_scalar(along, bounds=(0.0, 1.0), method="bounded", options={"xatol": 1e-4})
        gamma = float(res.x) if res.fun < along(1.0) else 1.0
        f_new = along(gamma)
        if not f_new < f:
            status = OPTIMAL
            break
        v = v + gamma * direction
        Zn = problem.z_new(v)
        W = problem.W_past + Zn @ Zn.T
        rel = (f - f_new) / abs(f)
        f = f_new
        history.append(problem.objective(v))
        if rel <= 0.1 * tol:
            status = OPTIMAL
            break
    out = _finish(problem, criterion, status, v, it, t0, history)
    out.solver_violation = worst
    return out
