"""Random problems, systems and checks that several test files of test/design/ share.

- Signals (design/slew.py, design/baselines.py): ``random_problem`` (a box containing 0, a slew limit and a
  reachable last input), ``assert_feasible``, ``GOOD_SIGNAL_ARGS`` (valid arguments of every design).
- Planning problems (design/ccp.py, planner.py, problem.py, solvers.py, trace_inverse_ipm.py):
  ``random_case`` (a random stable system, a short noisy record, random feasible bounds), ``check_limits``,
  ``design_problem`` and ``linearisation_points`` built on it, the hand-worked scalar system
  ``A1, B1``/``scalar_problem``, ``two_state_fit``, the independent objectives ``tr_inv`` and
  ``true_objective``, and ``record_plan_ccp`` (the arguments of every planner.plan_ccp call).
- Property tests (hypothesis; their settings are support.hypothesis_settings'): ``random_limits`` (a box not
  always containing 0), ``assert_within`` and ``plan_case`` (a fit of support.identification's ``random_data``).
"""

import dataclasses
import inspect

import numpy as np

from input_design_ros.design import planner
from input_design_ros.design.ccp import SDPStep, feasible_start, sinusoid_start
from input_design_ros.design.planner import PlanSettings, build_problem
from input_design_ros.design.problem import DesignProblem, DesignSpec
from input_design_ros.design.solvers import LinearProgram
from input_design_ros.identification.least_squares import fit_least_squares
from input_design_ros.identification.scaling import Scaling
from input_design_ros.identification.statistics import SufficientStats
from input_design_ros.plants.linear import LinearPlant

from .identification import random_data

# -- signals --------------------------------------------------------------------------------------------------------
TOL = 1e-12


def assert_feasible(u, u_prev, lo, hi, d, H, m):
    assert u.shape == (H, m)
    assert np.isfinite(u).all()
    assert (u >= lo - TOL).all() and (u <= hi + TOL).all()
    steps = np.abs(np.diff(np.vstack([u_prev[None, :], u]), axis=0))
    assert (steps <= d + TOL).all(), steps.max(axis=0) - d


def random_problem(rng, m, u_prev_outside=False):
    """Random box containing 0 (deviation convention), random slew limit, u_prev reachable."""
    lo = -rng.uniform(0.1, 3.0, m)
    hi = rng.uniform(0.1, 3.0, m)
    d = rng.uniform(0.01, 1.5, m)
    if u_prev_outside:
        # outside the box but within one slew step of it: exact feasibility is still possible
        side = rng.integers(0, 2, m).astype(bool)
        u_prev = np.where(side, hi + rng.uniform(0, 1, m) * d, lo - rng.uniform(0, 1, m) * d)
    else:
        u_prev = rng.uniform(lo, hi)
    return u_prev, lo, hi, d


GOOD_SIGNAL_ARGS = dict(H=10, m=2, delta_max=[0.5, 0.5], u_prev=[0.0, 0.0], u_min=[-1.0, -1.0], u_max=[1.0, 1.0],
                        seed=0)


# -- planning problems ----------------------------------------------------------------------------------------------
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


# -- property tests (hypothesis) ------------------------------------------------------------------------------------
PROPERTY_TOL = 1e-9


def random_limits(rng, m):
    """A random box (not always containing 0), slew limit and last input, data units."""
    centre = rng.uniform(-2.0, 2.0, m)
    half = rng.uniform(0.05, 2.0, m)
    lo, hi = centre - half, centre + half
    d = rng.uniform(0.02, 1.0, m) * (hi - lo)
    # The last input: inside the box, or outside it but within one slew step.
    u_prev = rng.uniform(lo - 0.9 * d, hi + 0.9 * d)
    return lo, hi, d, u_prev


def assert_within(u, u_prev, lo, hi, d):
    assert np.isfinite(u).all()
    assert (u >= lo - PROPERTY_TOL).all() and (u <= hi + PROPERTY_TOL).all(), (u.min(axis=0) - lo, hi - u.max(axis=0))
    steps = np.abs(np.diff(np.vstack([u_prev[None, :], u]), axis=0))
    assert (steps <= d + PROPERTY_TOL).all(), steps.max(axis=0) - d


def plan_case(seed, n, m, H):
    """A fit of random_data, its W, scaling, last state and input and random PlanSettings (random_limits)."""
    rng = np.random.default_rng(seed)
    X, U = random_data(rng, n, m)
    scaling = Scaling.from_data(X, U)
    fit = fit_least_squares(scaling.x(X), scaling.u(U))
    Z = np.vstack([scaling.x(X[:, :-1]), scaling.u(U)])
    lo, hi, d, u_prev = random_limits(rng, m)
    s = PlanSettings(horizon_steps=H, u_min=lo, u_max=hi, delta_max=d, dt=0.05, seed=seed % 1000)
    return fit, Z @ Z.T, scaling, X[:, -1], u_prev, s
