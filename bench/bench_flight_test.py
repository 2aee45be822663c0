"""Flight-test supervision, measured: envelope aborts in turbulence, the unstable plant in both
excitation modes, and the stop rule's time-to-target estimate (docs/flight-test.md).

Every run is a lockstep flight of :func:`input_design_ros.experiments.flight_test.fly_supervised`
(the planner node's and the bridge's rules, sample by sample, no DDS), seeded by its run index.
Scenarios are the shipped params files plus the overrides printed in the JSON, so any run can
be flown again on the ROS graph with ``./run demo --plant P -p key:=value ...``.

    .venv/bin/python bench/bench_flight_test.py            > flight_test.json   # 20 runs each, ~4 min
    .venv/bin/python bench/bench_flight_test.py --runs 5   > flight_test.json   # ~1 min
"""

from __future__ import annotations

import argparse
import math
import statistics
import time

import numpy as np
from _util import emit, log, machine, protect_stdout

from input_design_ros.config import load_params
from input_design_ros.experiments.flight_test import fly_supervised
from input_design_ros.parameters import shipped_config

INF = math.inf
# The C172 at 1200 m in severe turbulence (MIL-F-8785C severity 6), with an envelope on the
# attitude and flow angles about trim that the stabilised aircraft alone leaves now and then.
C172_SEVERE = {
    "plant.turbulence.type": "milspec", "plant.turbulence.severity": 6,
    #                 vt    alpha  beta  phi   theta  p     q     r     h
    "envelope.x_min": [-INF, -0.1, -0.2, -0.6, -0.5, -INF, -INF, -INF, -INF],
    "envelope.x_max": [INF, 0.1, 0.2, 0.6, 0.5, INF, INF, INF, INF],
}
UNSTABLE_ENVELOPE = {  # vt [m/s], alpha [rad], q [rad/s], theta [rad] about trim
    "envelope.x_min": [-4.0, -0.08, -0.3, -0.15],
    "envelope.x_max": [4.0, 0.08, 0.3, 0.15],
}
STOP_TARGET = {"stop.trace_gamma": 1.5e-5}


def params(config: str, **overrides) -> dict:
    return dict(load_params(shipped_config(config), node="planner"), **overrides)


def run_many(name: str, p: dict, duration_s: float, runs: int) -> list:
    out = []
    t0 = time.perf_counter()
    for seed in range(runs):
        out.append(fly_supervised(p, duration_s, seed=seed))
    log(f"{name}: {runs} runs in {time.perf_counter() - t0:.0f} s")
    return out


def abort_figures(flights) -> dict:
    """What every envelope target is judged on, over a set of runs."""
    lat = [f.figures["abort_latency_samples_max"] for f in flights]
    lat = [v for v in lat if not math.isnan(v)]
    return {
        "runs": len(flights),
        "runs_with_breach": sum(f.breach_samples > 0 for f in flights),
        "breach_samples": [f.breach_samples for f in flights],
        "envelope_aborts": [f.figures["envelope_aborts"] for f in flights],
        "aborts_by_reason": {r: sum(f.figures[f"aborts_{r}"] for f in flights)
                             for r in ("envelope", "predicted_envelope", "residual", "failed_plans")},
        "abort_latency_samples_max": max(lat) if lat else None,
        "excited_outside_envelope": sum(f.excited_outside_envelope for f in flights),
        "commands_outside_limits": sum(f.gate["outside_limits"] for f in flights),
        "applied_outside_limits": sum(f.applied_outside_limits for f in flights),
        "vehicle_envelope_overrides": sum(f.vehicle["envelope_overrides"] for f in flights),
        "excited_share": statistics.mean(float(f.excited.mean()) for f in flights),
    }


def c172(runs: int) -> dict:
    p = params("c172.yaml", **C172_SEVERE)
    excited = run_many("c172 severe, excited", p, 120.0, runs)
    quiet = run_many("c172 severe, no excitation", dict(p, enabled=False), 120.0, runs)
    pairs = [(a.final_trace_gamma, b.final_trace_gamma, a.final_truth_rmse, b.final_truth_rmse)
             for a, b in zip(excited, quiet)]
    return {
        "overrides": C172_SEVERE, "duration_s": 120.0, **abort_figures(excited),
        "trace_gamma_excited_median": statistics.median(v[0] for v in pairs),
        "trace_gamma_no_excitation_median": statistics.median(v[1] for v in pairs),
        "runs_excited_trace_gamma_better": sum(v[0] < v[1] for v in pairs),
        "truth_rmse_excited_median": statistics.median(v[2] for v in pairs),
        "truth_rmse_no_excitation_median": statistics.median(v[3] for v in pairs),
        "runs_excited_truth_rmse_better": sum(v[2] < v[3] for v in pairs),
    }


def c172_modes(runs: int) -> dict:
    """Replace against additive excitation on the C172 (its LQR stabiliser as the controller), in
    calm air (no envelope) and in severe turbulence (the envelope above)."""
    out = {}
    for label, extra in (("calm_replace", {}), ("calm_additive", {"excitation": "additive"}),
                         ("severe_additive", dict(C172_SEVERE, excitation="additive"))):
        flights = run_many(f"c172 {label}", params("c172.yaml", **extra), 120.0, runs)
        out[label] = {
            "extra": extra, **abort_figures(flights),
            "trace_gamma_median": statistics.median(f.final_trace_gamma for f in flights),
            "truth_rmse_median": statistics.median(f.final_truth_rmse for f in flights),
            "limited_sums": sum(f.gate["limited_sums"] for f in flights),
        }
    return out


def unstable(runs: int) -> dict:
    out = {"overrides": UNSTABLE_ENVELOPE, "duration_s": 60.0}
    for label, extra in (("additive", {"excitation": "additive"}),
                         ("replace_measured_only", {"excitation": "replace", "envelope.predict_steps": 0}),
                         ("replace", {"excitation": "replace"})):
        flights = run_many(f"unstable {label}", params("unstable.yaml", **UNSTABLE_ENVELOPE, **extra), 60.0, runs)
        gain = [f.initial_truth_rmse / f.final_truth_rmse for f in flights]
        breached = [f for f in flights if f.breach_samples > 0]
        out[label] = {
            "extra": extra, **abort_figures(flights),
            "truth_rmse_gain_min": min(gain), "truth_rmse_gain_median": statistics.median(gain),
            "runs_gain_at_least_2": sum(g >= 2 for g in gain),
            # a breach counts as aborted when excitation was off for every breaching sample
            "breaching_runs_all_aborted": all(f.excited_outside_envelope == 0 for f in breached),
        }
    return out


def stop_rule(runs: int) -> dict:
    p = params("unstable.yaml", **UNSTABLE_ENVELOPE, excitation="additive", **STOP_TARGET)
    flights = run_many("unstable additive, stop at tr Gamma", p, 120.0, runs)
    per_run = []
    for f in flights:
        met = f.figures["target_met_s"]
        est = [(e["t_s"], e["time_to_target_s"]) for e in f.epochs if not math.isnan(e["time_to_target_s"])]
        errors = [(t, left, (t + left) - met) for t, left in est if left > 0] if not math.isnan(met) else []
        per_run.append({
            "stopped_by": f.figures["stopped_by"], "target_met_s": met,
            "excited_after_target": int(f.excited[int(round(met / 0.1)) + 1:].sum()) if not math.isnan(met) else None,
            # the estimate at each epoch: predicted arrival (t + left) minus the actual arrival [s]
            "first_estimate": None if not errors else {"t_s": errors[0][0], "left_s": errors[0][1],
                                                       "error_s": errors[0][2]},
            # the first with a rate of information to go by (two epochs seen)
            "second_estimate": None if len(errors) < 2 else {"t_s": errors[1][0], "left_s": errors[1][1],
                                                             "error_s": errors[1][2]},
            "median_abs_error_s": None if not errors else statistics.median(abs(e[2]) for e in errors),
            "last_estimate_error_s": None if not errors else errors[-1][2],
        })
    met = [r for r in per_run if r["stopped_by"] == "target"]
    return {"overrides": STOP_TARGET, "duration_s": 120.0, "runs": len(flights), "runs_stopped_at_target": len(met),
            "runs_excited_after_target": sum(bool(r["excited_after_target"]) for r in met),
            "median_of_median_abs_error_s": statistics.median(r["median_abs_error_s"] for r in met
                                                             if r["median_abs_error_s"] is not None) if met else None,
            "second_estimate_abs_error_s_median": statistics.median(
                abs(r["second_estimate"]["error_s"]) for r in met if r["second_estimate"]) if met else None,
            "target_met_s": [r["target_met_s"] for r in per_run],
            "per_run": per_run}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=20)
    args = ap.parse_args()
    protect_stdout()
    start = machine()
    np.seterr(all="ignore")
    result = {"bench": "flight_test", "runs": args.runs, "c172_severe_turbulence": c172(args.runs),
              "c172_modes": c172_modes(args.runs), "unstable": unstable(args.runs),
              "stop_rule": stop_rule(args.runs)}
    result["machine"] = start
    emit(result)


if __name__ == "__main__":
    main()
