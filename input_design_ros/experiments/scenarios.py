"""The paper's comparison experiments (Section V) on any plant a scenario config describes.

A *scenario* is a ROS 2 params file (``config/f16.yaml``, ``config/c172.yaml``,
``config/example.yaml``) holding the plant (``plant.*``), the initial flight
(``experiment.*``) and the planner settings (the same keys the planner node reads).

Single-plan mode (the paper's Fig. 4): each run flies fresh initial data with its own seed
under a stabilising controller, identifies, lets every method plan the same next horizon from
the same state, flies each plan open loop in the (nonlinear) simulator, and scores the flown
data.  Epochs mode (Algorithm 1): each method replans and flies ``epochs`` times in a row.
Runs are independent and seeded by ``seed + run``, so results do not depend on ``--jobs``.

Validation on held-out flight (issue 21, item 3): after every method of a run has flown, the
plant flies the run's validation segment and every method's model is scored on it
(:mod:`.validation_flight`).
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from input_design_ros.config import ConfigError, load_params, plan_settings, with_plant_info
from input_design_ros.design.baselines import relative_peak_factor
from input_design_ros.design.planner import BASELINES, METHODS, PlanSettings
from input_design_ros.design.slew import max_step
from input_design_ros.identification.checks import DataError
from input_design_ros.loop.epochs import fly, plant_session_settings, run_epochs, truth_rmse
from input_design_ros.loop.session import IdentificationSession
from input_design_ros.parameters import default, shipped_config
from input_design_ros.plants.autopilot import WaypointAutopilot
from input_design_ros.plants.cylinder_lbm import FlowDiverged
from input_design_ros.plants.factory import fly_initial_data, make_plant, make_stabilizer, plant_info
from input_design_ros.plants.jsbsim_truth import TruthError

from .cylinder import run_cylinder
from .validation_flight import fly_validation, truth_fit, validation_scores

# The named scenarios and their shipped params files.  ``f16`` is the scenario the paper reports
# (its reference code's setting, config/f16_paper.yaml); ``f16_small`` the small-perturbation one
# (config/f16.yaml, also the demo's F-16).  Any other shipped file runs by its stem.
SCENARIO_FILES = {"f16": "f16_paper.yaml", "f16_small": "f16.yaml", "c172": "c172.yaml",
                  "example": "example.yaml", "cylinder": "cylinder.yaml"}
SCENARIOS = tuple(SCENARIO_FILES)



def scenario_path(name_or_path: str) -> Path:
    """A scenario name (a shipped params file, config/<name>.yaml) or a YAML path."""
    p = Path(name_or_path)
    if p.suffix in (".yaml", ".yml"):
        return p
    try:
        return shipped_config(SCENARIO_FILES.get(name_or_path, f"{name_or_path}.yaml"))
    except FileNotFoundError:
        raise ConfigError(f"unknown scenario '{name_or_path}': use one of {', '.join(SCENARIOS)} "
                          f"or a path to a scenario YAML") from None


@dataclass
class Scenario:
    """A plant factory plus the planner settings and the initial flight, from one config."""

    name: str
    params: dict[str, Any]

    @classmethod
    def load(cls, name_or_path: str) -> Scenario:
        path = scenario_path(name_or_path)
        scenario = cls(name_or_path if name_or_path in SCENARIO_FILES else path.stem, load_params(path, node="planner"))
        method, _ = scenario.validation
        if method not in BASELINES:  # before any run flies, not as a NaN in every row
            raise ConfigError(f"validation.input: {method!r} is not a baseline; use one of {', '.join(BASELINES)}")
        return scenario

    @property
    def validation(self) -> tuple[str, float]:
        """(``validation.input``, ``validation.seconds``) of the held-out flight (module docstring)."""
        return (str(self.params.get("validation.input", default("validation.input"))),
                float(self.params.get("validation.seconds", default("validation.seconds"))))

    def section(self, prefix: str) -> dict[str, Any]:
        n = len(prefix) + 1
        return {k[n:]: v for k, v in self.params.items() if k.startswith(prefix + ".")}

    def make_plant(self, seed: int):
        """The plant ``plant.*`` describes, noise seeded by ``seed`` (see :func:`plants.factory.make_plant`)."""

        return make_plant(self.section("plant"), seed)

    def settings(self, plant) -> PlanSettings:
        """The planner settings, with the plant's names, rate, trim and limits where the
        scenario leaves them out (as a planner node gets them from the bridge)."""

        params = with_plant_info(self.params, plant_info(plant))
        return plan_settings(params, plant.state_names, plant.control_names, dt=plant.dt)

    def fly_initial(self, plant, seed: int) -> tuple[np.ndarray, np.ndarray]:
        """Initial data (X n x (k+1) absolute, U m x k applied) under the stabiliser."""

        seconds = float(self.params.get("initial_flight.seconds", default("initial_flight.seconds")))
        share = float(self.params.get("initial_flight.excitation", default("initial_flight.excitation")))
        if self.params.get("initial_flight.autopilot", default("initial_flight.autopilot")) == "waypoints":

            waypoints = int(self.params.get("initial_flight.waypoints", default("initial_flight.waypoints")))
            controller = WaypointAutopilot.for_plant(plant, seconds, waypoints, seed)
        else:
            controller = make_stabilizer(plant)
        return fly_initial_data(plant, seconds, share, seed, controller=controller)


def run_single(scenario: Scenario, run: int, seed: int, methods: tuple[str, ...]) -> list[dict]:
    """One run of the single-plan comparison; a row per method (with its final model's scores
    on the run's validation segment)."""
    rows, finals = [], []
    plant = scenario.make_plant(seed)
    truth = _truth(plant)
    settings = dataclasses.replace(scenario.settings(plant), seed=seed)
    session_settings = plant_session_settings(plant, scenario.params)
    reference = None
    for method in methods:
        X0, U0 = scenario.fly_initial(plant, seed)
        if reference is None:
            reference = (X0, U0)
        elif not (np.array_equal(X0, reference[0]) and np.array_equal(U0, reference[1])):
            raise RuntimeError("the plant did not replay the initial flight identically")
        session = IdentificationSession.from_data(X0, U0, session_settings)
        scaling, est = session.scaling, session.estimate()
        plan = session.plan(method, settings, X0[:, -1], U0[:, -1])
        Xp, Up = fly(plant, plan.u)
        Xall = np.hstack([X0[:, -1:], Xp])
        x_dev = scaling.x(Xall) - scaling.x(np.asarray(plant.x_trim)[:, None])
        row = {"run": run, "seed": seed, "method": method, "status": plan.status,
               "feasible": plan.feasible, "solve_time_s": plan.solve_time_s,
               "iterations": plan.iterations, "predicted": est.fit.n * plan.objective,
               "hold_verdict": plan.hold_verdict,
               "initial_objective": est.trace_cov,
               "initial_rmse_truth": truth_rmse(est.fit, scaling, truth),
               "max_abs_state_dev": np.max(np.abs(x_dev)),
               "plant_clamped": bool(np.any(Up != plan.u.T))}
        final = IdentificationSession.from_data(np.hstack([X0, Xp]), np.hstack([U0, Up]), session_settings,
                                                scaling=scaling)
        row.update(_scores(final, scaling, truth, est.sigma2))
        finals.append(final.estimate())
        for j, name in enumerate(plant.control_names):
            row[f"rpf_{name}"] = float(relative_peak_factor(Up.T)[j])
            row[f"max_step_{name}"] = float(max_step(Up.T, U0[:, -1])[j])
        row["u"] = Up.T.tolist()
        rows.append(row)
    # after every method has flown: it cannot change what they flew
    segment = fly_validation(plant, settings, seed, *scenario.validation)
    reference = truth_fit(truth, finals[0].scaling, segment) if finals else float("nan")
    for row, final in zip(rows, finals):
        row.update(validation_scores(final, segment, plant.state_names), val_fit_pct_truth=reference,
                   **_validation_keys(scenario))
    return rows


def _truth(plant):
    """The plant's discrete truth, or None where it has none for its state vector (e.g. the
    reference's F-16 states, with position and engine): truth RMSEs are then NaN."""

    try:
        return plant.truth()
    except TruthError:
        return None


def _score(X, U, session_settings, scaling, truth, sigma2_initial) -> dict:
    """Identify from all flown data (initial + plan; x_{k+1} pairs with the plan's u_0)."""
    return _scores(IdentificationSession.from_data(X, U, session_settings, scaling=scaling), scaling, truth,
                   sigma2_initial)


def _scores(session, scaling, truth, sigma2_initial) -> dict:
    """The scores of a session refit on all flown data (:func:`_score`)."""
    est = session.estimate()
    ZZ = session.snapshot().stats.ZZ
    return {
        "objective": est.trace_cov,
        "objective_common_sigma": est.fit.n * sigma2_initial * float(np.trace(np.linalg.inv(ZZ))),
        "rmse": est.rmse,
        "rmse_truth": truth_rmse(est.fit, scaling, truth),
        "sigma2": est.sigma2,
    }


def run_epochs_mode(scenario: Scenario, run: int, seed: int, methods: tuple[str, ...],
                    epochs: int) -> list[dict]:
    """One run of Algorithm 1 per method from the same initial data; a row per epoch (with that
    epoch's model scored on the run's validation segment)."""
    rows, estimates = [], []
    plant = scenario.make_plant(seed)
    truth = _truth(plant)
    settings = dataclasses.replace(scenario.settings(plant), seed=seed)
    session_settings = plant_session_settings(plant, scenario.params)
    for method in methods:
        X0, U0 = scenario.fly_initial(plant, seed)
        result = run_epochs(plant, X0, U0, settings, method, epochs, truth=truth,
                            session_settings=session_settings)
        for rec, est in zip(result.records, result.estimates):
            rows.append({"run": run, "seed": seed, "method": method, **rec.to_dict()})
            estimates.append(est)
    segment = fly_validation(plant, settings, seed, *scenario.validation)
    reference = truth_fit(truth, estimates[0].scaling, segment) if estimates else float("nan")
    for row, est in zip(rows, estimates):
        row.update(validation_scores(est, segment, plant.state_names), val_fit_pct_truth=reference,
                   **_validation_keys(scenario))
    return rows


def _validation_keys(scenario: Scenario) -> dict:
    """What each row's held-out scores were made on (the reports read it back)."""
    method, seconds = scenario.validation
    return {"val_input": method, "val_seconds": seconds}


def execute(scenario_name: str, runs: int, methods: tuple[str, ...], seed: int, jobs: int,
            epochs: int = 0, progress: bool = True, scheduler: str | None = None,
            overrides: dict[str, Any] | None = None) -> tuple[list[dict], float]:
    """Run the experiment in ``jobs`` local processes, or on the Dask cluster at ``scheduler``
    (``tcp://host:8786``, or a ``distributed.Client`` / ``LocalCluster`` object); rows sorted by
    (run, method order), so results do not depend on where or in which order runs finished.
    ``overrides`` replace scenario parameters (e.g. ``plant.grid``) in every run."""
    for m in methods:
        if m not in METHODS:
            raise ConfigError(f"unknown method {m!r}; choose from {', '.join(METHODS)}")
    t0 = time.perf_counter()
    tasks = [(scenario_name, r, seed + r, methods, epochs, jobs if scheduler is None else 1, dict(overrides or {}))
             for r in range(runs)]
    rows: list[dict] = []
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=runs, desc=f"{scenario_name} {'epochs' if epochs else 'runs'}",
                   unit="run", file=__import__("sys").stderr)
    if scheduler is not None:
        from .cluster import run_on_cluster

        rows = run_on_cluster(scheduler, _task, tasks, bar)
    elif jobs <= 1:
        for t in tasks:
            rows += _task(t)
            if bar:
                bar.update()
    else:
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor, as_completed

        # spawn: JSBSim and the solvers hold native state that must not be forked mid-flight.
        with ProcessPoolExecutor(max_workers=jobs, mp_context=mp.get_context("spawn")) as pool:
            futures = [pool.submit(_task, t) for t in tasks]
            for f in as_completed(futures):
                rows += f.result()
                if bar:
                    bar.update()
    if bar:
        bar.close()
    order = {m: i for i, m in enumerate(methods)}
    rows.sort(key=lambda r: (r["run"], order[r["method"]], r.get("epoch", 0)))
    return rows, time.perf_counter() - t0


def _task(task) -> list[dict]:
    import warnings

    name, run, seed, methods, epochs, jobs, overrides = task
    if jobs > 1:
        # `jobs` processes share the cores: BLAS pools of their own (numpy's and scipy's each
        # bundle one) would oversubscribe them, and the matrices here are small.
        from threadpoolctl import threadpool_limits

        threadpool_limits(1)
    scenario = Scenario.load(name)
    scenario.params.update(overrides)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        try:
            if scenario.params.get("plant.kind") == "cylinder":

                # the first run carries the fields Fig. 3 draws
                return run_cylinder(scenario, run, seed, methods, figures=run == 0)
            if epochs:
                return run_epochs_mode(scenario, run, seed, methods, epochs)
            return run_single(scenario, run, seed, methods)
        except (DataError, FlowDiverged) as exc:
            # One degenerate run (e.g. an input that never moved, a flow that blew up) must not
            # sink a 100-run experiment: it is kept as a failed row per method and counted.
            return [{"run": run, "seed": seed, "method": m, "status": f"error: {exc}",
                     "epoch": 0} for m in methods]
