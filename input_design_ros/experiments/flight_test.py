"""A supervised flight in one process: the demo graph's rules, sample by sample, without DDS.

:func:`fly_supervised` runs what the ROS graph runs in lockstep - the bridge's
:class:`~input_design_ros.loop.vehicle.VehicleSide` (command gate, controller, additive sum, the
vehicle's own envelope) and the planner's :class:`~input_design_ros.loop.supervisor.FlightSupervisor`
over an :class:`~input_design_ros.loop.streaming.EpochStreamer` - with each solve done at once
(the lockstep bridge waits for it too), so runs are deterministic and many of them fit a
benchmark (``bench/bench_flight_test.py``).  Every sample is checked here as well, from the
vehicle's side: a sample flown with the planner's input while the measured state was outside
the envelope is counted (``excited_outside_envelope``, which must stay 0), and every applied
input is checked against the box and the slew limit (``applied_outside_limits``).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from input_design_ros.config import (
    command_limits,
    flight_envelope,
    flight_settings,
    method_param,
    plan_settings,
    session_settings,
    with_plant_info,
)
from input_design_ros.design import slew
from input_design_ros.identification.pairing import Sample, Settled
from input_design_ros.loop.command_gate import COMMANDED, CommandGate
from input_design_ros.loop.epochs import truth_rmse
from input_design_ros.loop.session import IdentificationSession
from input_design_ros.loop.streaming import COMMAND, DEFER, RELEASE, EpochStreamer
from input_design_ros.loop.supervisor import REPLACE, FlightSupervisor, closed_loop_settings
from input_design_ros.loop.vehicle import VehicleSide
from input_design_ros.plants.factory import (
    InitialFlight,
    controller_info,
    make_plant,
    make_stabilizer,
    plant_info,
)


@dataclass
class SupervisedFlight:
    """What one flight did: ``figures`` the supervisor's (breaches, aborts, stop), ``gate`` and
    ``vehicle`` the vehicle side's counters, the vehicle-side checks, the final model's figures
    (normalised units) and the abort events; X (n, k+1) states, U (m, k) applied inputs and
    ``excited`` (k,) whether the planner's input flew each sample."""

    figures: dict
    gate: dict
    vehicle: dict
    excited_outside_envelope: int
    applied_outside_limits: int
    breach_samples: int
    final_trace_gamma: float
    final_rmse: float
    final_truth_rmse: float
    initial_truth_rmse: float
    events: list[dict]
    flight_time_s: float
    # per epoch: epoch, t_s (its start), status, time_to_target_s, truth_rmse, trace_gamma_at_launch,
    # predicted_trace_gamma, message, hold_verdict, hold_trace_gamma, predicted_sigma2, amplitude
    epochs: list[dict]
    X: np.ndarray = field(repr=False)
    U: np.ndarray = field(repr=False)
    excited: np.ndarray = field(repr=False)

    def summary(self) -> dict:
        out = {k: v for k, v in self.__dict__.items() if k not in ("X", "U", "excited")}
        return out


def fly_supervised(params: Mapping[str, Any], duration_s: float, seed: int = 0,
                   operator: Callable[[int, FlightSupervisor], None] | None = None) -> SupervisedFlight:
    """Fly ``duration_s`` simulated seconds of the scenario ``params`` (flat keys, as a params
    file gives every node: ``plant.*``, the planner's, the bridge's) with plant seed ``seed``.
    ``operator(k, supervisor)`` runs before sample k is answered: what an operator or a pilot
    does (``supervisor.abort``, ``enable``, ``on_pilot``)."""
    params = dict(params)
    section = {k[len("plant."):]: v for k, v in params.items() if k.startswith("plant.") and v is not None}
    plant = make_plant(section, seed=seed)
    stabilizer = make_stabilizer(plant)
    info = dict(plant_info(plant), **controller_info(stabilizer))  # what the bridge publishes
    merged = with_plant_info(params, info)
    names, controls, dt = tuple(plant.state_names), tuple(plant.control_names), float(plant.dt)
    lo, hi, delta = command_limits(merged, controls, dt)
    additive = merged.get("excitation", REPLACE) != REPLACE
    gate = CommandGate(controls, lo, hi, delta, dt, additive=additive)
    initial = InitialFlight(plant, float(merged.get("initial_flight.seconds", 60.0)),
                            float(merged.get("initial_flight.excitation", 0.5)), seed, stabilizer)
    x_trim = np.asarray(plant.x_trim, float)
    vehicle = VehicleSide(gate, initial.command, flight_envelope(merged, names, x_trim), dt)
    session = IdentificationSession(session_settings(merged, info))
    settings = plan_settings(merged, names, controls, dt=dt)
    flight = flight_settings(merged, session.settings, info)
    box = settings.input_box()  # the vehicle's: additive plans keep to a share of it
    settings = closed_loop_settings(settings, flight)
    queue: list = []
    streamer = EpochStreamer(session, settings, method_param(merged), queue.append, lockstep=True,
                             max_hold_s=float(merged.get("max_hold_s", 0.0)),
                             enabled=bool(merged.get("enabled", True)))
    sup = FlightSupervisor(streamer, flight, box=box)
    env = flight.envelope

    dt_ns = int(round(dt * 1e9))
    steps = int(round(duration_s / dt))
    x = initial.x0
    X, U, excited = [x.copy()], [], []
    x_prev = u_prev = None
    outside_excited = outside_limits = breach_samples = 0
    for k in range(steps):
        stamp = k * dt_ns
        sample = None if u_prev is None else Sample((k - 1) * dt_ns, X[-2], u_prev, x)
        if sample is not None:
            session.add(sample.x, sample.u, sample.x_next, sample.stamp_ns)
        if operator is not None:
            operator(k, sup)
        reply = sup.on_settled(Settled(stamp, x, u_prev, sample))
        while reply.kind == DEFER:
            request = queue.pop(0)
            answer = sup.on_solved(request, streamer.solve(request))
            reply = answer if answer is not None else reply
        _solve_pending(queue, streamer, sup)
        if reply.kind == COMMAND:
            gate.offer(stamp, controls, reply.u, stamp)
        elif reply.kind == RELEASE:
            gate.offer(stamp, controls, [], stamp)
        u, who = vehicle.input_for(k, stamp, x, x_prev, u_prev)
        outside = env is not None and bool(env.breaches(x, x_prev, dt, stamp))
        breach_samples += outside
        flown_by_planner = who == COMMANDED and not (additive and reply.kind != COMMAND)
        if outside and flown_by_planner:
            outside_excited += 1
        if who == COMMANDED and not slew.within(u, u_prev, lo, hi, delta):
            outside_limits += 1
        x_prev = x
        x = plant.step(u)
        u_prev = np.asarray(plant.last_u, float)
        X.append(x.copy())
        U.append(u_prev)
        excited.append(flown_by_planner)
    est, _ = session.try_estimate()
    truth = flight.truth
    final = (math.nan, math.nan, math.nan) if est is None else (
        est.trace_gamma, est.rmse, truth_rmse(est.fit, est.scaling, truth) if truth is not None else math.nan)
    figures = sup.figures()
    return SupervisedFlight(
        figures=figures, gate=dict(gate.counts), vehicle=dict(vehicle.counts), excited_outside_envelope=outside_excited,
        applied_outside_limits=outside_limits, breach_samples=breach_samples, final_trace_gamma=final[0],
        final_rmse=final[1], final_truth_rmse=final[2], initial_truth_rmse=figures["initial_truth_rmse"],
        events=[e.to_dict() for e in sup.events], flight_time_s=steps * dt,
        epochs=[{"epoch": r.epoch, "t_s": sup.flight_time_s(r.start_stamp_ns), "status": r.status,
                 "time_to_target_s": r.time_to_target_s, "truth_rmse": r.truth_rmse,
                 "trace_gamma_at_launch": r.trace_gamma_at_launch, "predicted_trace_gamma": r.predicted_trace_gamma,
                 "message": r.message, **_plan_figures(r.plan)} for r in streamer.records],
        X=np.array(X).T, U=np.array(U).T, excited=np.array(excited, bool))


def _plan_figures(plan) -> dict:
    """What an epoch's plan predicted besides its tr Gamma (normalised units)."""
    if plan is None:
        return {}
    return {"hold_verdict": plan.hold_verdict, "hold_trace_gamma": plan.hold_objective,
            "predicted_sigma2": plan.predicted_sigma2, "amplitude": plan.amplitude}


def _solve_pending(queue, streamer, sup) -> None:
    """Plans launched ahead (the next epoch's) are solved at once: a solver that is never late."""
    while queue:
        request = queue.pop(0)
        sup.on_solved(request, streamer.solve(request))
