"""Bags of a flight of the example two-mass plant, written without the ROS graph.

The plant is flown as the bridge and planner fly it (an initial segment under released
commands, then epochs of planned inputs), every message serialized by rclpy into a BagWriter
bag, with the identifier's figures from the same session the nodes use.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from rclpy.serialization import serialize_message

from input_design_ros.bag import BagWriter
from input_design_ros.loop.session import IdentificationSession, SessionSettings
from input_design_ros.nodes import messages as M
from input_design_ros.plants.factory import plant_info
from input_design_ros.plants.two_mass import CONTROL_NAMES, DT, STATE_NAMES, example_plant, two_mass_model

DT_NS = int(round(DT * 1e9))
MIN_SAMPLES = 60

TYPES = {
    "/" + M.STATE: "sensor_msgs/msg/JointState", "/" + M.APPLIED: "sensor_msgs/msg/JointState",
    "/" + M.COMMANDS: "sensor_msgs/msg/JointState", "/" + M.PLANT_INFO: "std_msgs/msg/String",
    "/" + M.PLAN: "trajectory_msgs/msg/JointTrajectory", "/" + M.PREDICTED: "trajectory_msgs/msg/JointTrajectory",
    "/" + M.EPOCH: "sensor_msgs/msg/JointState", "/" + M.UNCERTAINTY: "sensor_msgs/msg/JointState",
    M.DIAGNOSTICS: "diagnostic_msgs/msg/DiagnosticArray",
}


def fly(path: Path, seconds: float = 20.0, initial_s: float = 6.0, horizon: int = 30, noise: float = 0.01,
        planner: bool = True, state: bool = True, with_plant_info: bool = True, seed: int = 0,
        latency_s: float = 0.0, **writer) -> dict:
    """Write the bag of one flight of the example plant; returns what went in (truth, X, U).
    ``latency_s``: states and applied inputs are logged up to that much after their stamps
    (uniform), as a recorder receiving them over a network would."""
    jitter = np.random.default_rng(seed + 11)
    plant = example_plant(seed, noise_std=noise)
    rng = np.random.default_rng(seed + 7)
    info = plant_info(plant)
    settings = SessionSettings(STATE_NAMES, CONTROL_NAMES, DT, x_trim=np.zeros(4), u_trim=np.zeros(2),
                               min_samples=MIN_SAMPLES)
    live = IdentificationSession(settings)  # the identifier, sample for sample
    steps, first_plan = int(round(seconds / DT)), int(round(initial_s / DT))
    topics = [t for t in TYPES if (state or t != "/" + M.STATE) and (with_plant_info or t != "/" + M.PLANT_INFO)
              and (planner or t in ("/" + M.STATE, "/" + M.APPLIED, "/" + M.PLANT_INFO))]
    X, U, plan, epochs = [], [], None, 0
    with BagWriter(path, **writer) as bag:
        for t in topics:
            bag.add_topic(t, TYPES[t])

        def put(topic, msg, log_ns):
            if topic in ("/" + M.STATE, "/" + M.APPLIED):
                log_ns += int(jitter.uniform(0.0, latency_s) * 1e9)
            if topic in topics:
                bag.write(topic, serialize_message(msg), log_ns)

        put("/" + M.PLANT_INFO, M.yaml_string({**info, "mode": "lockstep"}), 0)
        x = plant.reset()
        held = rng.uniform(-0.3, 0.3, 2)
        for k in range(steps + 1):
            s = k * DT_NS
            put("/" + M.STATE, M.joint_state(s, STATE_NAMES, x), s)
            X.append(x)
            if k == steps:
                break
            if k < first_plan:
                if k % 5 == 0:
                    held = rng.uniform(-0.3, 0.3, 2)
                u = held
                put("/" + M.COMMANDS, M.joint_state(s, CONTROL_NAMES, None), s)
            else:
                i = (k - first_plan) % horizon
                if i == 0:
                    plan = rng.choice([-0.8, 0.8], size=(horizon, 2))
                    est = live.estimate()
                    A, B = two_mass_model()
                    pred = [x]
                    for row in plan:
                        pred.append(A @ pred[-1] + B @ row)
                    put("/" + M.PLAN, M.trajectory(s, CONTROL_NAMES, plan, DT), s + 1000)
                    put("/" + M.PREDICTED, M.trajectory(s, STATE_NAMES, np.array(pred), DT), s + 1000)
                    put("/" + M.EPOCH, M.figures(s, {
                        "epoch": epochs, "solve_time_s": 0.01 * (epochs + 1), "iterations": 3,
                        "predicted_trace_gamma": 0.5 * est.trace_gamma, "trace_gamma": est.trace_gamma,
                        "rmse": est.rmse, "samples": est.samples, "late_samples": 0}), s + 1000)
                    put(M.DIAGNOSTICS, M.diagnostics(s, "input_design: planner", M.OK, "streaming",
                                                     {"epoch": epochs, "method": "sdp", "status": "optimal"}),
                        s + 1000)
                    epochs += 1
                u = plan[i]
                put("/" + M.COMMANDS, M.joint_state(s, CONTROL_NAMES, u), s + 2000)
            put("/" + M.APPLIED, M.joint_state(s, CONTROL_NAMES, u), s + 3000)
            U.append(np.array(u, float))
            x_next = plant.step(u)
            live.add(x, u, x_next, s)
            est, _ = live.try_estimate()
            if est is not None:
                put("/" + M.UNCERTAINTY, M.figures(s, {"trace_gamma": est.trace_gamma, "trace_cov": est.trace_cov,
                                                       "rmse": est.rmse, "sigma2": est.sigma2,
                                                       "samples": est.samples, "rank": est.rank}),
                    s + DT_NS)
            x = x_next
        put(M.DIAGNOSTICS, M.diagnostics(steps * DT_NS, "input_design: sim_bridge", M.OK, "flying",
                                         {"samples": steps, "commands_outside_limits": 2,
                                          "watchdog_takeovers": 1, "commands_rejected": 0}), steps * DT_NS + 1)
    return {"X": np.array(X).T, "U": np.array(U).T, "live": live, "truth": two_mass_model(), "epochs": epochs}
