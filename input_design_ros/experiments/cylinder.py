"""The paper's cylinder experiment (Section V.A, Fig. 3): DMDc, then designed rotations.

One run: from the cached spun-up wake, fly the paper's initial forcing
``theta(t) = 8 pi sin(0.125 t + phase)`` (angle [rad], t in convective units; the phase per run's
seed, :func:`forcing_phase`, 0 for seed 0) for
``initial_flight.seconds`` convective units; reduce the vorticity snapshots by DMDc (energy
0.9, as the paper); every method plans the next ``horizon_steps`` rotation angles in the
reduced coordinates (the same :class:`~input_design_ros.loop.session.IdentificationSession` and
planners as every other plant, on ``x_tilde = U_hat^T x``); each plan is flown in the flow
solver from the same flow state (restored from a snapshot).  Scores per method:

- ``objective``: tr Cov of the reduced model refit on initial + flown data (initial basis and
  scaling, sigma2 re-estimated from all of it), the quantity every planner minimises;
  ``objective_common_sigma`` the same with the initial sigma2 (the information alone);
- ``prediction_error``: a DMDc model refit on all the method's data predicts the vorticity
  ``PREDICT_UNITS`` convective units ahead under a common test input; relative Frobenius error
  against the solver over that window (``prediction_error_end`` at its last sample), and the
  same for the initial model (``prediction_error_initial_model``) and for holding the last
  field (``prediction_error_persistence``) as reference points.
"""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np

from input_design_ros.config import plan_settings
from input_design_ros.identification.dmdc import dmdc
from input_design_ros.loop.epochs import fly
from input_design_ros.loop.session import IdentificationSession, SessionSettings
from input_design_ros.parameters import default

ENERGY = 0.9  # DMDc energy threshold (the paper's)
PREDICT_UNITS = 10.0  # convective units predicted ahead (the paper's Fig. 3)
TEST_AMPLITUDE = math.pi  # rad, the common test input's swing about each method's last angle
TEST_PERIOD = 10.0  # convective units


def paper_forcing(t: np.ndarray, phase: float = 0.0) -> np.ndarray:
    """theta(t) = 8 pi sin(0.125 t + phase) [rad], t in convective time units."""
    return 8.0 * math.pi * np.sin(0.125 * np.asarray(t, float) + phase)


def forcing_phase(seed: int) -> float:
    """The initial forcing's phase [rad] for a run's seed: 0 (the paper's) for seed 0, then the
    golden-ratio sequence round the circle, so runs differ in their initial data (the flow is
    deterministic: without it they would differ only in the planners' seeds)."""
    return 2.0 * math.pi * ((seed * (math.sqrt(5.0) - 1.0) / 2.0) % 1.0)


def test_input(u_last: float, steps: int, dt: float, lo: float, hi: float) -> np.ndarray:
    """(steps, 1) the common prediction input: a sine about the last angle, inside the limits."""
    t = dt * np.arange(1, steps + 1)
    return np.clip(u_last + TEST_AMPLITUDE * np.sin(2 * math.pi * t / TEST_PERIOD), lo, hi)[:, None]


def _relative_error(pred: np.ndarray, true: np.ndarray) -> float:
    return float(np.linalg.norm(pred - true) / max(np.linalg.norm(true), 1e-300))


def run_cylinder(scenario, run: int, seed: int, methods: tuple[str, ...], figures: bool = False) -> list[dict]:
    """One run; a row per method.  ``figures`` adds the fields of Fig. 3 under ``_fields``
    (float32, popped by the caller before the rows are written)."""
    plant = scenario.make_plant(seed)
    dt = plant.dt
    seconds = float(scenario.params.get("initial_flight.seconds", default("initial_flight.seconds")))
    k0 = int(round(seconds / dt))
    phase = forcing_phase(seed)
    # the body starts at the forcing's angle (the flow sees only its rate), so no turn to reach it
    x0 = plant.reset(seed, theta=float(paper_forcing(0.0, phase)))
    t_fly = time.perf_counter()
    Xf, U0 = fly(plant, paper_forcing(dt * np.arange(1, k0 + 1), phase)[:, None])
    X0 = np.hstack([x0[:, None], Xf])
    del Xf
    flow_s = time.perf_counter() - t_fly
    snap = plant.snapshot()
    t0 = time.perf_counter()
    solver = str(scenario.params.get("dmdc.solver", default("dmdc.solver")))
    model = dmdc(X0, U0, energy=ENERGY, solver=solver)
    dmdc_s = time.perf_counter() - t0
    Xr = model.project(X0)
    names = tuple(f"mode{i}" for i in range(model.r))
    settings = dataclasses.replace(plan_settings(scenario.params, names, plant.control_names, dt=dt), seed=seed)
    # validity_model: the session keeps the quadratic residual statistics of the reduced model
    reduced = SessionSettings(names, tuple(plant.control_names), dt, offset="none", max_kept=0,
                              quadratic_stats=settings.validity_model != "off")
    session = IdentificationSession.from_data(Xr, U0, reduced)
    est = session.estimate()
    steps_ahead = int(round(PREDICT_UNITS / dt))
    rows = []
    for method in methods:
        plant.restore(snap)
        plan = session.plan(method, settings, Xr[:, -1], U0[:, -1])
        t_fly = time.perf_counter()
        Xp, Up = fly(plant, plan.u)
        flow_s += time.perf_counter() - t_fly
        Xall_r = np.hstack([Xr, model.project(Xp)])
        U_all = np.hstack([U0, Up])
        scored = IdentificationSession.from_data(Xall_r, U_all, reduced, scaling=session.scaling)
        refit_r = scored.estimate()
        ZZ = scored.snapshot().stats.ZZ
        X_all = np.hstack([X0, Xp])
        refit = dmdc(X_all, U_all, energy=ENERGY, solver=solver)
        Ut = test_input(float(Up[0, -1]), steps_ahead, dt, float(plant.u_min[0]), float(plant.u_max[0]))
        x_end = X_all[:, -1]
        del X_all, Xp
        t_fly = time.perf_counter()
        Xt, Ut_applied = fly(plant, Ut)
        flow_s += time.perf_counter() - t_fly
        pred = refit.predict(x_end, Ut_applied.T)[:, 1:]
        pred0 = model.predict(x_end, Ut_applied.T)[:, 1:]
        row = {"run": run, "seed": seed, "method": method, "status": plan.status, "feasible": plan.feasible,
               "solve_time_s": plan.solve_time_s, "iterations": plan.iterations,
               "predicted": est.fit.n * plan.objective, "initial_objective": est.trace_cov,
               "objective": refit_r.trace_cov, "rmse": refit_r.rmse, "sigma2": refit_r.sigma2,
               "initial_sigma2": est.sigma2,
               "objective_common_sigma": est.fit.n * est.sigma2 * float(np.trace(np.linalg.inv(ZZ))),
               "prediction_error": _relative_error(pred, Xt),
               "prediction_error_end": _relative_error(pred[:, -1], Xt[:, -1]),
               "prediction_error_initial_model": _relative_error(pred0, Xt),
               "prediction_error_persistence": _relative_error(np.repeat(x_end[:, None], steps_ahead, 1), Xt),
               "r": model.r, "p": model.p, "r_refit": refit.r, "n": int(X0.shape[0]),
               "initial_samples": k0, "phase": phase, "dmdc_s": dmdc_s, "dmdc_solver": solver,
               "plant_clamped": bool(np.any(Up != plan.u.T)),
               "u0": U0[0].tolist(), "u": Up.T.tolist()}
        if figures:
            row["_fields"] = {"actual": Xt[:, -1].astype(np.float32), "predicted": pred[:, -1].astype(np.float32),
                              "shape": list(plant.field_shape)}
        rows.append(row)
    for row in rows:
        row["flow_time_s"] = flow_s
    return rows
