"""Algorithm 1: identify -> plan -> fly the plan -> append the data -> replan, over any plant.

The loop runs one :class:`~input_design_ros.loop.session.IdentificationSession` (the scaling is
fixed from the initial data so objectives of different epochs and methods compare), adds every
flown sample online and refits after each epoch; the planner node streams the same loop
(:mod:`input_design_ros.loop.streaming`) over the same session.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from input_design_ros.design.holding import KEPT
from input_design_ros.design.planner import Plan, PlanSettings
from input_design_ros.identification.least_squares import LeastSquaresFit
from input_design_ros.identification.scaling import Scaling
from input_design_ros.parameters import default
from input_design_ros.plants.base import Plant

from .session import Estimate, IdentificationSession, SessionSettings


@dataclass
class EpochResult:
    """One epoch.  ``predicted`` is the plan's predicted tr Gamma; ``trace_gamma``/``rmse``
    come from the refit after flying it (normalised units); ``rmse_truth`` is the parameter
    RMSE against the true model in the same normalised coordinates (nan without truth)."""

    epoch: int
    samples: int
    flight_time_s: float
    predicted: float
    trace_gamma: float
    trace_cov: float
    rmse: float
    rmse_truth: float
    solve_time_s: float
    status: str
    iterations: int
    sigma2: float = float("nan")  # re-estimated after the epoch (normalised)
    amplitude: float = 1.0  # validity_model: the plan's mean amplitude kept (1 = as optimised)
    predicted_sigma2: float = float("nan")  # validity_model: the sigma^2 the plan predicted
    hold_verdict: str = KEPT  # design/holding.py: kept, shrunk or held against holding still

    def to_dict(self) -> dict:
        return dict(self.__dict__)


@dataclass
class EpochRun:
    method: str
    scaling: Scaling
    records: list[EpochResult] = field(default_factory=list)
    plans: list[Plan] = field(default_factory=list)
    X: np.ndarray | None = None  # n x (k+1) all states flown, data units
    U: np.ndarray | None = None  # m x k all inputs applied
    # the model after each record (epoch 0 = the initial data's), e.g. to score on held-out flight
    estimates: list[Estimate] = field(default_factory=list)


def truth_rmse(fit_scaled: LeastSquaresFit, scaling: Scaling, truth) -> float:
    """Entry-wise RMSE of [A B] against the truth (data units) in normalised coordinates."""
    if truth is None:
        return float("nan")
    A_s, B_s = scaling.model_to_scaled(*truth)
    err = np.hstack([fit_scaled.A - A_s, fit_scaled.B - B_s])
    return float(np.sqrt(np.mean(err**2)))


def plant_session_settings(plant: Plant, params: Mapping[str, Any] | None = None) -> SessionSettings:
    """How the batch paths identify a simulated plant: deviations from its trim (or the
    scenario's ``scaling.offset`` where it names one), nothing kept beyond the statistics (the
    loop keeps the flown data itself); the quadratic residual statistics when the scenario's
    ``validity_model`` (default: the table's) asks for them."""
    offset = (params or {}).get("scaling.offset", "auto")
    validity = (params or {}).get("validity_model", default("validity_model"))
    return SessionSettings(tuple(plant.state_names), tuple(plant.control_names), plant.dt,
                           x_trim=np.asarray(plant.x_trim, float), u_trim=np.asarray(plant.u_trim, float),
                           offset="trim" if offset == "auto" else offset, max_kept=0,
                           quadratic_stats=validity != "off")


def fly(plant: Plant, u_seq: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Apply u_seq (H, m) from the plant's current state; return the states after each step
    (n, H) and the inputs the plant actually applied (m, H) after its own clamping."""
    xs, us = [], []
    for u in u_seq:
        u_cmd = np.clip(u, plant.u_min, plant.u_max)
        xs.append(np.asarray(plant.step(u_cmd), float))
        us.append(np.asarray(getattr(plant, "last_u", u_cmd), float))
    return np.array(xs).T, np.array(us).T


def run_epochs(plant: Plant, X0: np.ndarray, U0: np.ndarray, settings: PlanSettings,
               method: str, epochs: int, truth=None, scaling: Scaling | None = None,
               on_epoch: Callable[[EpochResult], None] | None = None,
               session_settings: SessionSettings | None = None) -> EpochRun:
    """Run ``epochs`` rounds of Algorithm 1 from initial data X0 (n x (k+1)), U0 (m x k).

    The plant must be in the state X0[:, -1] (the caller flew the initial data on it).  The
    scaling defaults to the initial data's ranges about the plant's trim (``session_settings``,
    default :func:`plant_session_settings`, say otherwise).
    """
    ss = session_settings if session_settings is not None else plant_session_settings(plant)
    session = IdentificationSession.from_data(X0, U0, ss, scaling=scaling)
    run = EpochRun(method, session.scaling)
    Xs, Us = [np.asarray(X0, float)], [np.asarray(U0, float)]
    x, u_prev = Xs[0][:, -1], Us[0][:, -1]
    est = session.estimate()
    run.records.append(EpochResult(0, int(est.samples), est.samples * plant.dt, float("nan"),
                                   est.trace_gamma, est.trace_cov, est.rmse,
                                   truth_rmse(est.fit, est.scaling, truth), 0.0, "initial", 0,
                                   sigma2=est.sigma2))
    run.estimates.append(est)
    warm = None
    for e in range(1, epochs + 1):
        t0 = time.perf_counter()
        plan = session.plan(method, settings, x, u_prev, warm_start=warm)
        solve = time.perf_counter() - t0
        Xf, Uf = fly(plant, plan.u)
        session.add_block(np.hstack([x[:, None], Xf[:, :-1]]), Uf, Xf)
        Xs.append(Xf)
        Us.append(Uf)
        x, u_prev, warm = Xf[:, -1], Uf[:, -1], plan.u
        est = session.estimate()
        rec = EpochResult(e, int(est.samples), est.samples * plant.dt, plan.objective,
                          est.trace_gamma, est.trace_cov, est.rmse,
                          truth_rmse(est.fit, est.scaling, truth), solve, plan.status, plan.iterations,
                          sigma2=est.sigma2, amplitude=plan.amplitude, predicted_sigma2=plan.predicted_sigma2,
                          hold_verdict=plan.hold_verdict)
        run.records.append(rec)
        run.estimates.append(est)
        run.plans.append(plan)
        if on_epoch is not None:
            on_epoch(rec)
    run.X = np.hstack(Xs)
    run.U = np.hstack(Us)
    return run
