"""Plan the next inputs in data units: the one entry point the CLI, the epoch loop and the
planner node call.

The model and statistics come in normalised coordinates (a :class:`Scaling`); bounds, states
and the returned plan are in the data's own units.  ``objective`` is the predicted
``tr Gamma`` in normalised units after the plan is flown, with the identified ``sigma2`` (with
``validity_model``, with the sigma^2 predicted after the plan).
"""

from __future__ import annotations

import dataclasses
import time
import warnings
from dataclasses import dataclass, field

import numpy as np

from input_design_ros.identification.least_squares import LeastSquaresFit
from input_design_ros.identification.scaling import Scaling
from input_design_ros.identification.statistics import SufficientStats
from input_design_ros.parameters import default

from . import baselines, flight_inputs
from .ccp import PlanResult, best_candidate, fallback, past, plan_ccp, priced
from .holding import HELD, KEPT, no_worse_than_holding
from .problem import DesignProblem, DesignSpec, InfeasibleDesign, ramp_to
from .slew import ramp_feasible
from .solvers import one_blas_thread
from .status import DEADLINE, INFEASIBLE, INVALID, OPTIMAL
from .validity import AMPLITUDES, AmplitudeChoice, Sigma2Model, choose_amplitude, predicted

PLANNERS = ("sdp", "lp", "fw", "dopt", "auto")
# The flight-test engineer's inputs (design/flight_inputs.py) after the reference's baselines.
BASELINES = ("multisine", "random", "prbs", "chirp", "chirp_log", "3-2-1-1", "doublet")
METHODS = PLANNERS + BASELINES
# What flight-test engineers fly (SIDPAC, ArduPilot SystemID, PX4 autotune): the planners' bar
STANDARD_INPUTS = ("multisine", "chirp", "chirp_log", "3-2-1-1", "doublet")
SIGMA2_FLOOR = 1e-12
FEASIBLE_TOL = 1e-6  # largest constraint violation (normalised units) a feasible plan may have


@dataclass(frozen=True)
class PlanSettings:
    """Everything a plan needs besides the model, in data units.

    u_min/u_max (m,): input bounds, absolute unless ``u_bounds_relative`` (then about ``u_trim``).
    delta_max (m,): slew limit per step.  x_min/x_max (n,) absolute, +-inf where unbounded.
    trim_return: indices of states that must end within ``trim_return_tol`` (data units) of
    ``x_trim``.  f_min/f_max [Hz]: the band of the multisine, the chirps and (its geometric centre)
    the 3-2-1-1 and doublet; dt [s] the sample period.  standard_inputs_multi / _fade: how the
    chirps, 3-2-1-1s and doublets share the horizon between inputs and how much of a chirp fades
    (see :mod:`input_design_ros.design.flight_inputs`).
    x_envelope: > 0 intersects the state bounds with the range of the states the model was fitted
    on, scaled about its centre by this factor (see :mod:`input_design_ros.design.bounds`; applied by
    the session, which knows that range); 0 = off.  u_amplitude (m,): the reference's rule, inputs
    within +-u_amplitude of the last applied one, and x_bounds_from_start: x_min/x_max relative
    to the plan's first state (both applied by the session, see
    :mod:`input_design_ros.design.bounds`).
    deadline_s [s]: return within this long of the call with the best feasible plan so far
    (status ``deadline``); None: no deadline.  sdp_solver: ``ipm`` (the structure-exploiting
    interior-point method) or ``clarabel`` (the generic SDP, the reference) for the SDP steps.
    validity_model: ``quadratic`` scales every planner's plan towards the quietest feasible plan by
    the one of ``validity_amplitudes`` whose tr Gamma is smallest with the sigma^2 predicted after
    flying it (see :mod:`input_design_ros.design.validity`; the session supplies the predictor); ``off``
    plans with the identified sigma^2 alone.  validity_buildup > 0: amplitudes whose predicted
    states go further from trim than this many times the furthest seen are not tried (the
    flight-test build-up; the quiet plan always is).  validity_significance > 0: the residual's
    growth counts only if significant at this level (0: always, as estimated).
    validity_delta_max (m,): the planners' own slew limit, data units (the smaller of it and
    delta_max per input): the rate where the model holds (:func:`planner_settings`); the
    baselines keep delta_max.  None: delta_max.
    """

    horizon_steps: int
    u_min: np.ndarray
    u_max: np.ndarray
    delta_max: np.ndarray
    dt: float
    # The defaults are the parameter table's (test/test_parameters.py holds them together).
    u_trim: np.ndarray | None = default("u_trim")
    u_bounds_relative: bool = default("u_bounds") == "relative_to_trim"
    x_min: np.ndarray | None = default("x_min")
    x_max: np.ndarray | None = default("x_max")
    x_trim: np.ndarray | None = default("x_trim")
    beta: float = default("beta")
    trim_return: tuple[int, ...] = tuple(default("trim_return"))
    trim_return_tol: np.ndarray | float = default("trim_return_tol")[0]  # one value: every state's
    terminal_input_hold: bool = default("terminal_input_hold")
    ccp_max_iters: int | None = default("ccp_max_iters")
    ccp_tol: float = default("ccp_tol")
    sdp_init: str = default("sdp_init")  # fw (Frank-Wolfe, then SDP) | best (of the starts) | sinusoid (reference)
    starts: tuple[str, ...] = tuple(default("starts"))
    f_min: float | None = default("f_min_hz")
    f_max: float | None = default("f_max_hz")
    seed: int = default("seed")
    standard_inputs_multi: str = default("standard_inputs.multi")
    standard_inputs_fade: float = default("standard_inputs.fade")
    x_envelope: float = default("x_envelope")
    u_amplitude: np.ndarray | None = default("u_amplitude")
    x_bounds_from_start: bool = default("x_bounds") == "relative_to_last"
    deadline_s: float | None = default("deadline_s")
    sdp_solver: str = default("sdp_solver")
    validity_model: str = default("validity_model")
    validity_amplitudes: tuple[float, ...] = AMPLITUDES
    validity_buildup: float = default("validity_buildup")
    validity_significance: float = default("validity_significance")
    validity_delta_max: np.ndarray | None = default("validity_delta_max")
    # Additive excitation: the vehicle's controller gain K (m, n) on state deviations, data units.
    # The predicted states' spread (the beta-sigma margins) then grows by A - B K, not by A.
    feedback_gain: np.ndarray | None = None

    def input_box(self) -> tuple[np.ndarray, np.ndarray]:
        lo, hi = np.asarray(self.u_min, float), np.asarray(self.u_max, float)
        if self.u_bounds_relative:
            trim = np.zeros_like(lo) if self.u_trim is None else np.asarray(self.u_trim, float)
            lo, hi = trim + lo, trim + hi
        return lo, hi


@dataclass
class Plan:
    """A plan in data units.  u (H, m) applied after the last sample, x (H+1, n) predicted
    from the last measured state.  ``feasible`` is False for a baseline that breaks a state or
    terminal constraint (baselines do not know the model)."""

    method: str
    status: str
    u: np.ndarray
    x: np.ndarray
    objective: float
    solve_time_s: float
    iterations: int
    history: list[float] = field(default_factory=list)
    message: str = ""
    feasible: bool = True
    # Largest change (data units) the final limiter made to the solver's plan: ~1e-9 for a
    # planner, whose solution already meets the limits; the baselines are built within them.
    limiter_change: float = 0.0
    # validity_model: the amplitude kept (1 = the planner's plan) and the sigma^2 predicted
    # after flying it (nan without a predictor).
    amplitude: float = 1.0
    predicted_sigma2: float = float("nan")
    # design/holding.py: kept, shrunk or held against holding still, whose predicted tr Gamma
    # is hold_objective (nan for baselines and fallbacks, which are not checked)
    hold_verdict: str = KEPT
    hold_objective: float = float("nan")

    @property
    def excites(self) -> bool:
        """Whether flying it excites: a feasible design, not one held back to the hold plan (over
        a vehicle's controller such plans fly as no perturbation)."""
        return self.feasible and self.hold_verdict != HELD

    def to_dict(self) -> dict:
        return {
            "method": self.method, "status": self.status, "u": self.u.tolist(),
            "x": self.x.tolist(), "objective": self.objective,
            "solve_time_s": self.solve_time_s, "iterations": self.iterations,
            "history": self.history, "message": self.message, "feasible": self.feasible,
            "limiter_change": self.limiter_change, "amplitude": self.amplitude,
            "predicted_sigma2": self.predicted_sigma2, "hold_verdict": self.hold_verdict,
            "hold_objective": self.hold_objective,
        }


def build_problem(fit: LeastSquaresFit, W_past: np.ndarray, scaling: Scaling, x0: np.ndarray,
                  u_prev: np.ndarray, settings: PlanSettings) -> DesignProblem:
    """The design problem in normalised coordinates from data-unit settings."""
    n = fit.n
    lo, hi = settings.input_box()
    sx, su = scaling.x_scale, scaling.u_scale
    x_min = None if settings.x_min is None else scaling.x(np.asarray(settings.x_min, float))
    x_max = None if settings.x_max is None else scaling.x(np.asarray(settings.x_max, float))
    x_trim = np.zeros(n) if settings.x_trim is None else np.asarray(settings.x_trim, float)
    tol = np.broadcast_to(np.asarray(settings.trim_return_tol, float), (len(settings.trim_return),))
    idx = list(settings.trim_return)
    spec = DesignSpec(
        horizon=settings.horizon_steps,
        u_min=scaling.u(lo), u_max=scaling.u(hi),
        delta_max=np.asarray(settings.delta_max, float) / su,
        x_min=x_min, x_max=x_max, beta=settings.beta,
        trim_return=tuple(idx), trim_return_tol=tol / sx[idx] if idx else None,
        x_target=scaling.x(x_trim), terminal_input_hold=settings.terminal_input_hold,
        u_target=None if settings.u_trim is None else scaling.u(np.asarray(settings.u_trim, float)),
        feedback_gain=None if settings.feedback_gain is None
        else np.asarray(settings.feedback_gain, float) * sx[None, :] / su[:, None],
    )
    # Noise-free data give sigma2 = 0: tr Gamma is then 0 for every plan, but its minimiser
    # (which scales linearly with sigma2) is still the informative plan, so design on a floor.
    if not np.isfinite(fit.sigma2):
        raise ValueError(f"sigma2 must be finite, got {fit.sigma2}")
    sigma2 = max(fit.sigma2, SIGMA2_FLOOR)
    return DesignProblem(fit.A, fit.B, sigma2, W_past, scaling.x(x0), scaling.u(u_prev), spec)


def baseline_inputs(method: str, problem_settings: PlanSettings, u_prev: np.ndarray, m: int,
                    seed: int, deadline: float | None = None) -> np.ndarray:
    """(H, m) baseline sequence in data units within the same amplitude and slew limits.
    ``deadline`` (perf_counter value) bounds the multisine's phase optimisation.  The multisine,
    the chirps and the multi-steps share one band (default: one period per horizon to 80 % of
    Nyquist) and one amplitude (the box's half-width about its centre)."""
    s = problem_settings
    H = s.horizon_steps
    lo, hi = s.input_box()
    delta = np.asarray(s.delta_max, float)
    u_prev = np.asarray(u_prev, float)
    nyquist = 0.5 / s.dt
    f_max = s.f_max if s.f_max is not None else 0.8 * nyquist
    f_min = s.f_min if s.f_min is not None else 1.0 / (H * s.dt)
    amp = 0.5 * (hi - lo)
    if method == "multisine":
        return baselines.orthogonal_multisine(H, s.dt, m, amp, f_min, f_max, delta, u_prev,
                                              lo, hi, seed, deadline=deadline).u
    if method in ("chirp", "chirp_log"):
        return flight_inputs.chirp(H, s.dt, m, f_min, f_max, delta, u_prev, lo, hi,
                                   sweep="log" if method == "chirp_log" else "linear",
                                   fade=s.standard_inputs_fade, multi=s.standard_inputs_multi, amplitude=amp)
    if method in ("3-2-1-1", "doublet"):
        return flight_inputs.multistep(method, H, s.dt, m, flight_inputs.band_centre(f_min, f_max), delta,
                                       u_prev, lo, hi, amplitude=amp)
    if method == "random":
        return baselines.random_markov(H, m, delta, u_prev, lo, hi, seed)
    if method == "prbs":
        return baselines.prbs(H, m, s.dt, delta, u_prev, lo, hi, seed)
    raise ValueError(f"unknown baseline {method!r}")


def planner_settings(method: str, settings: PlanSettings) -> PlanSettings:
    """The settings a planner (not a baseline) plans under: with ``validity_delta_max`` its slew
    limit is the smaller of that and ``delta_max`` per input.  The one-step model's residual can
    grow with the input's *rate* where a variance law in the regressors cannot see it: the
    cylinder wake sees only the angle's rate, its initial data turn at full rate only briefly,
    and plans at the slew limit throughout left a sigma^2 6-27x the initial one
    (docs/experiments.md, the cylinder wake).  The starts are drawn within it too."""
    if method not in PLANNERS or settings.validity_delta_max is None:
        return settings
    tight = np.minimum(np.asarray(settings.delta_max, float),
                       np.broadcast_to(np.asarray(settings.validity_delta_max, float), np.shape(settings.delta_max)))
    return dataclasses.replace(settings, delta_max=tight)


def plan_inputs(method: str, fit: LeastSquaresFit, W_past: np.ndarray, scaling: Scaling,
                x0: np.ndarray, u_prev: np.ndarray, settings: PlanSettings,
                warm_start: np.ndarray | None = None, sigma2_model: Sigma2Model | None = None) -> Plan:
    """Plan ``settings.horizon_steps`` inputs with ``method`` (one of :data:`METHODS`).

    fit: the normalised-coordinate fit (A, B, sigma2); W_past (d x d) = Z Z^T of the normalised
    data so far; x0 (n,) last measured state and u_prev (m,) last applied input, data units.
    warm_start (H, m), data units: e.g. the previous epoch's plan, tried as a starting point.
    sigma2_model: with ``settings.validity_model == "quadratic"``, the predictor of sigma^2 after
    a plan (normalised, over the same data as ``fit``) by which a planner's plan is scaled down.
    Never raises for infeasible or degenerate designs: the status says what happened and the
    plan is then the safe fallback (hold the last input, moved into the box at the slew limit).
    """
    if method not in METHODS:
        raise ValueError(f"unknown method {method!r}; choose from {', '.join(METHODS)}")
    t0 = time.perf_counter()
    with one_blas_thread():
        try:
            settings = planner_settings(method, settings)
            return _plan(method, fit, W_past, scaling, x0, u_prev, settings, warm_start, sigma2_model)
        except (ValueError, np.linalg.LinAlgError) as exc:  # NaN/inf or sizes in data or settings
            return _invalid_plan(method, settings, x0, u_prev, fit.m, f"{type(exc).__name__}: {exc}", t0)


def _invalid_plan(method, settings, x0, u_prev, m, message, t0) -> Plan:
    """The safe plan when the data or settings are unusable (NaN/inf, wrong sizes): per input,
    the last input moved into the box at the slew limit (the side of it that is finite, where only
    one is; held where the box is inverted); where the last input is not a finite number of the
    right size, the box centre (its finite end, where only one is; 0 where neither is).  x holds
    x0 for every step (no model to predict with), objective is NaN: status ``invalid`` says so."""
    H = max(int(settings.horizon_steps), 0)
    lo, hi = (np.broadcast_to(np.asarray(b, float).reshape(-1), (m,)).copy()
              if np.size(b) in (1, m) else np.full(m, np.nan) for b in settings.input_box())
    delta = np.asarray(settings.delta_max, float).reshape(-1)
    delta = np.broadcast_to(delta, (m,)).copy() if delta.size in (1, m) else np.full(m, np.nan)
    prev = np.asarray(u_prev, float).reshape(-1)
    prev = prev if prev.size == m else np.full(m, np.nan)
    # A bound that is not a finite number bounds nothing; a box with only one finite end (a
    # u_max of inf is unusable settings too) still keeps that end.
    lo_ok, hi_ok = np.isfinite(lo), np.isfinite(hi)
    floor, ceiling = np.where(lo_ok, lo, -np.inf), np.where(hi_ok, hi, np.inf)
    with np.errstate(invalid="ignore"):  # -inf + inf where neither end is finite: not selected
        centre = np.select([lo_ok & hi_ok, lo_ok, hi_ok], [0.5 * (floor + ceiling), floor, ceiling], 0.0)
    start = np.where(np.isfinite(prev), prev, centre)
    inverted = floor > ceiling
    target = np.where(inverted, start, np.clip(start, floor, ceiling))
    step = np.where(np.isfinite(delta) & (delta >= 0) & np.isfinite(prev), delta, np.inf)
    u = ramp_to(start, target, step, H)
    x0 = np.asarray(x0, float).reshape(-1)
    return Plan(method, INVALID, u, np.tile(x0, (H + 1, 1)), float("nan"),
                time.perf_counter() - t0, 0, [], message, feasible=False)


def _plan(method, fit, W_past, scaling, x0, u_prev, settings, warm_start, sigma2_model=None) -> Plan:
    t0 = time.perf_counter()
    deadline = None if settings.deadline_s is None else t0 + float(settings.deadline_s)
    notes = []
    if warm_start is not None and np.shape(warm_start) != (settings.horizon_steps, fit.m):
        notes.append(f"warm start of shape {np.shape(warm_start)} ignored "
                     f"(expected {(settings.horizon_steps, fit.m)})")
        warm_start = None
    try:
        problem = build_problem(fit, W_past, scaling, x0, u_prev, settings)
    except InfeasibleDesign as exc:
        if method in BASELINES and np.all(np.less_equal(*settings.input_box())):
            # A baseline does not use the model, so state bounds it cannot keep do not stop it
            # (an experiment compares it as designed); it says so and is not feasible.
            problem = build_problem(fit, W_past, scaling, x0, u_prev, _without_state_bounds(settings))
            out = _baseline_plan(method, problem, settings, u_prev, fit.m, scaling, deadline, t0)
            out.feasible = False
            out.message = f"flown as designed; its state bounds cannot be kept: {exc}"
            return out
        return _fallback_plan(method, fit, W_past, scaling, x0, u_prev, settings, str(exc), t0)
    seed = settings.seed
    if method in BASELINES:
        return _baseline_plan(method, problem, settings, u_prev, fit.m, scaling, deadline, t0)
    init = []
    if warm_start is not None:
        init.append(scaling.u(np.asarray(warm_start, float).T).T.reshape(-1))
    if not (method == "sdp" and settings.sdp_init == "sinusoid"):
        # The objective has many local optima; every planner starts from the best of a few
        # cheap feasible signals (the reference's sinusoid start is always among them).
        # Drawn even past the deadline (each is bounded by it): a planner out of time returns
        # the best of them, never a bare hold when a feasible start exists.
        for b in settings.starts:
            u = baseline_inputs(b, settings, u_prev, fit.m, seed, deadline)
            init.append(scaling.u(u.T).T.reshape(-1))
    pricing = sigma2_model if settings.validity_model == "quadratic" else None
    res = _solve(method, problem, init, settings, seed, deadline, pricing)
    choice = None
    if settings.validity_model == "quadratic" and res.ok:
        if sigma2_model is None:
            notes.append("validity_model: no sigma^2 predictor yet (too few samples or statistics "
                         "not kept); the plan is unscaled")
        elif past(deadline):
            notes.append("validity_model: deadline reached; the plan is unscaled")
        else:
            choice = choose_amplitude(problem, res.u.reshape(-1), sigma2_model, settings.validity_amplitudes)
            choice = _no_worse_than_the_starts(problem, init, sigma2_model, settings, choice, notes)
            res.u = problem.inputs(choice.v).copy()
    model = sigma2_model if choice is not None else None
    check = None
    if res.ok:  # a design, not the fallback: never one predicted worse than holding still
        check = no_worse_than_holding(problem, res.u.reshape(-1), model, settings.validity_amplitudes,
                                      FEASIBLE_TOL)
        if check.verdict != KEPT:
            res.u = problem.inputs(check.v).copy()
        if check.message:
            notes.append(check.message)
    if notes:
        res.message = "; ".join([res.message, *notes] if res.message else notes)
    plan = _finalise(res, problem, scaling, settings, u_prev, t0)
    if check is not None:
        # the prediction the plan was chosen by: tr Gamma with the sigma^2 it will leave
        plan.objective, sigma2 = predicted(problem, scaling.u(plan.u.T).T.reshape(-1), model)
        plan.hold_verdict, plan.hold_objective = check.verdict, check.hold_trace_gamma
        plan.amplitude = check.amplitude * (choice.alpha if choice is not None else 1.0)
        if model is not None:
            plan.predicted_sigma2 = sigma2
    return plan


def _no_worse_than_the_starts(problem, init, model, settings, choice: AmplitudeChoice, notes) -> AmplitudeChoice:
    """The planner's scaled plan, or the best feasible start scaled by the same rule where that is
    predicted lower (sigma^2 included): the SDP's steps price no sigma^2, so its polish can end
    above the start it left; with this no planner ends above the best start it was given."""
    best, best_f = best_candidate(problem, init, priced(problem, model), FEASIBLE_TOL)
    if best is None or best_f >= choice.trace_gamma:
        return choice
    other = choose_amplitude(problem, best, model, settings.validity_amplitudes)
    if other.trace_gamma >= choice.trace_gamma:
        return choice
    notes.append(f"validity_model: the best start, scaled, is predicted lower ({other.trace_gamma:.4g} against "
                 f"{choice.trace_gamma:.4g}) and is flown instead")
    return other


def _solve(method, problem, init, settings, seed, deadline, sigma2_model=None) -> PlanResult:
    """Run planner ``method`` on ``problem`` from the starts ``init`` (with a sigma^2 model: the
    start, the LP's and Frank–Wolfe's steps judged by the sigma^2 a plan will leave)."""
    iters, tol = settings.ccp_max_iters, settings.ccp_tol
    kw = dict(deadline=deadline, sdp_solver=settings.sdp_solver, sigma2_model=sigma2_model)
    if method == "auto":
        return _auto(problem, init, iters, tol, seed, deadline, sigma2_model)
    if method == "sdp" and settings.sdp_init == "fw":
        # Frank-Wolfe reaches a near-stationary point at LP cost; the SDP then only polishes.
        start = plan_ccp(problem, "fw", init, None, tol, seed, deadline=deadline, sigma2_model=sigma2_model)
        if start.status == DEADLINE:  # no time for the SDP: Frank-Wolfe's best is the plan
            start.method = "sdp"
            return start
        res = plan_ccp(problem, "sdp", [start.u.reshape(-1)] if start.ok else init, iters, tol, seed, **kw)
        res.solver_violation = max(res.solver_violation, start.solver_violation)
        return res
    return plan_ccp(problem, method, init, iters, tol, seed, **kw)


def _finalise(res: PlanResult, problem: DesignProblem, scaling: Scaling, settings: PlanSettings,
              u_prev: np.ndarray, t0: float) -> Plan:
    """Data-unit plan with the limits enforced exactly (solvers are accurate to ~1e-7)."""
    lo, hi = settings.input_box()
    wanted = scaling.u_data(res.u.T).T
    u = ramp_feasible(wanted, u_prev, lo, hi, np.asarray(settings.delta_max, float))
    v = scaling.u(u.T).T.reshape(-1)
    return Plan(
        method=res.method, status=res.status, u=u, x=scaling.x_data(problem.states(v).T).T,
        objective=problem.objective(v), solve_time_s=time.perf_counter() - t0,
        iterations=res.iterations, history=list(res.history), message=res.message,
        # The fallback holds the input inside its limits but may well break state bounds.
        feasible=problem.constraints.violation(v) <= FEASIBLE_TOL,
        limiter_change=float(np.max(np.abs(u - wanted), initial=0.0)),
    )


def _auto(problem, init, iters, tol, seed, deadline=None, sigma2_model=None) -> PlanResult:
    """Frank–Wolfe from the best of the LP plan and the starts: never worse than either (on tr
    Gamma with the sigma^2 ``sigma2_model`` predicts, when there is one)."""
    lp = plan_ccp(problem, "lp", init, iters, tol, seed, deadline=deadline, sigma2_model=sigma2_model)
    if lp.status == DEADLINE:  # no time for Frank-Wolfe: the LP's best is the plan
        lp.method = "auto"
        return lp
    cands = list(init) + ([lp.u.reshape(-1)] if lp.ok else [])
    res = plan_ccp(problem, "fw", cands, iters, tol, seed, deadline=deadline, sigma2_model=sigma2_model)
    res.method = "auto"
    res.solver_violation = max(res.solver_violation, lp.solver_violation)
    return res


def _without_state_bounds(settings: PlanSettings, **changes) -> PlanSettings:
    """``settings`` without state boxes and trim returns (and with ``changes``)."""
    return dataclasses.replace(settings, x_min=None, x_max=None, trim_return=(), trim_return_tol=0.0, **changes)


def _baseline_plan(method, problem, settings, u_prev, m, scaling, deadline, t0) -> Plan:
    if past(deadline):  # not even time to draw the signal: hold the last input
        res = fallback(problem, method, DEADLINE, "deadline before the baseline was drawn; "
                       "holding the last input", t0)
        return _finalise(res, problem, scaling, settings, u_prev, t0)
    u = baseline_inputs(method, settings, u_prev, m, settings.seed, deadline)
    v = scaling.u(u.T).T.reshape(-1)
    violation = problem.constraints.violation(v)
    f = problem.objective(v)
    # A multisine whose phase optimisation the deadline cut short says so.
    out = Plan(method, DEADLINE if past(deadline) else OPTIMAL, u,
               scaling.x_data(problem.states(v).T).T, f, time.perf_counter() - t0, 0, [f])
    out.feasible = violation <= FEASIBLE_TOL
    if not out.feasible:
        out.message = f"breaks a state/terminal constraint by {violation:.3g} (normalised)"
    return out


def _fallback_plan(method, fit, W_past, scaling, x0, u_prev, settings, message, t0) -> Plan:
    """Safe plan when the problem cannot even be built (bounds narrower than the margin, or
    an input box with u_min > u_max, where the only safe command is the last one)."""
    lo, hi = settings.input_box()
    bad = lo > hi
    u_prev = np.asarray(u_prev, float)
    relaxed = _without_state_bounds(settings, u_min=np.where(bad, u_prev, lo), u_max=np.where(bad, u_prev, hi),
                                    u_bounds_relative=False)
    problem = build_problem(fit, W_past, scaling, x0, u_prev, relaxed)
    res = fallback(problem, method, INFEASIBLE, message, t0)
    plan = _finalise(res, problem, scaling, relaxed, u_prev, t0)
    plan.feasible = False
    return plan


def warm_up(method: str, starts: tuple[str, ...] = ("prbs", "random")) -> float:
    """Plan once on a tiny problem so every import, solver start-up and cache the first real
    plan would pay happens now (a live planner calls this before it streams: the first solve
    held the GIL for ~0.6 s importing scipy.signal and solver modules).  Returns seconds."""
    t0 = time.perf_counter()
    rng = np.random.default_rng(0)
    X = np.cumsum(rng.standard_normal((2, 41)), axis=1) * 0.1
    U = rng.standard_normal((1, 40))

    stats = SufficientStats.from_data(X, U)
    settings = PlanSettings(horizon_steps=4, u_min=-np.ones(1), u_max=np.ones(1), delta_max=np.ones(1), dt=1.0,
                            starts=starts, ccp_max_iters=1)
    with warnings.catch_warnings():  # what a 4-step toy problem is too short for says nothing of the real one
        warnings.simplefilter("ignore", RuntimeWarning)
        plan_inputs(method, stats.fit(), stats.ZZ, Scaling.identity(2, 1), X[:, -1], U[:, -1], settings)
    return time.perf_counter() - t0
