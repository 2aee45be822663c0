"""The ROS graph's timing: state -> command latency at 50 Hz, replan time per epoch, demo speed.

1. ``latency``: sim_bridge (``mode: real_time``, the two-mass plant of bench/configs/linear_50hz.yaml
   at dt = 0.02 s), the planner, an echo process (``bench/_graph.py echo``: republishes every
   state on ``bench/state_echo`` at once, the bare DDS hop) and a probe node in this process.
   The probe stamps every ``aircraft/state``, ``aircraft/controls`` and echo message on arrival
   (``time.monotonic_ns()`` in its callback; the middleware's receive and source stamps are kept
   too) and, per sample stamp s_k, reports command(s_k) - state(s_k) and echo(s_k) - state(s_k).
   Samples are classified by the planner's epochs (``input_design/epoch``, stamped with the epoch
   start; plan e+1 is launched from the state that starts epoch e and takes the solve_time_s that
   epoch e+1 reports): ``epoch_start`` (the launching sample itself), ``during_replan`` (stamp
   within the solve after it, plus one sample), ``no_replan`` (the rest after the first epoch),
   ``before_first_epoch`` (releases and arming) and ``unknown`` (after the last epoch start, whose
   successor's solve time is not known).  Two configurations in the same run: ``method: sdp``
   (replans of ~0.05-0.3 s) and ``method: random`` (instant solves: the baseline).
   A command that misses its sample shows in ``aircraft/applied_controls``: the bridge held the
   previous command over it (counted where the two commands differ).
2. ``replan``: ``input-design demo --fast --aircraft c172 [--method M]`` (lockstep) for auto, lp
   and sdp: every epoch's solve_time_s against the epoch length H dt (and against the epoch's
   wall time in lockstep, H dt / real-time factor).
3. ``demo_fast``: the real-time factor and wall time of ``input-design demo --fast --aircraft c172
   --json --no-report`` (default method), median of ``--demo-runs``; the auto runs of 2 are these.

Each configuration and demo runs in its own random ROS_DOMAIN_ID with localhost-only discovery.

Usage:  .venv/bin/python bench/bench_graph.py [--seconds 25] [--demo-runs 3]    (~3-3.5 min)
"""

from __future__ import annotations

import argparse
import json
import math
import os
import random
import shutil
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import _graph
import _util  # noqa: F401  (puts the checkout on sys.path)
from _util import ROOT, emit, log, machine, protect_stdout

protect_stdout()
ENV = _graph.ros_env()

import numpy as np  # noqa: E402
import rclpy  # noqa: E402
import yaml  # noqa: E402
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

from input_design_ros.nodes import messages as M  # noqa: E402
from input_design_ros.plants.two_mass import two_mass_model  # noqa: E402

BENCH = Path(__file__).resolve().parent
LINEAR_50HZ = BENCH / "configs" / "linear_50hz.yaml"
C172 = ROOT / "config" / "c172.yaml"
BRIDGE = "input_design_ros.nodes.sim_bridge"
PLANNER = "input_design_ros.nodes.planner"


def percentiles(values) -> dict:
    v = np.asarray([x for x in values if x is not None and math.isfinite(x)], float)
    if v.size == 0:
        return {"n": 0}
    return {"n": int(v.size), "p50": float(np.percentile(v, 50)), "p90": float(np.percentile(v, 90)),
            "p99": float(np.percentile(v, 99)), "max": float(v.max()), "mean": float(v.mean())}


# -- 1. latency ------------------------------------------------------------------------------------
class Probe:
    """Arrival times per stamp of states, commands and echoes; epochs; the newest diagnostics."""

    def __init__(self):
        self.node = rclpy.create_node("bench_probe")
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        self.reset()
        n = self.node
        n.create_subscription(JointState, M.STATE, lambda m, i: self._arrival(self.state, m, i), M.STREAM_QOS)
        n.create_subscription(JointState, _graph.ECHO_TOPIC, lambda m, i: self._arrival(self.echo, m, i),
                              M.STREAM_QOS)
        n.create_subscription(JointState, M.COMMANDS, lambda m, i: self._arrival(self.cmd, m, i), M.STREAM_QOS)
        n.create_subscription(JointState, M.APPLIED, self._applied, M.STREAM_QOS)
        n.create_subscription(JointState, M.EPOCH, self._epoch, M.VIEW_QOS)
        n.create_subscription(DiagnosticArray, M.DIAGNOSTICS, self._diag, M.VIEW_QOS)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def reset(self) -> None:
        self.state: dict[int, tuple] = {}
        self.echo: dict[int, tuple] = {}
        self.cmd: dict[int, tuple] = {}
        self.applied: dict[int, tuple] = {}
        self.epochs: list[tuple[int, dict]] = []
        self.status: dict[str, dict] = {}

    def _arrival(self, table, msg, info) -> None:
        t = time.monotonic_ns()
        stamp = M.from_time(msg.header.stamp)
        table[stamp] = (t, int(info.get("received_timestamp") or 0), int(info.get("source_timestamp") or 0),
                        tuple(msg.position))

    def _applied(self, msg) -> None:
        self.applied[M.from_time(msg.header.stamp)] = tuple(msg.position)

    def _epoch(self, msg) -> None:
        stamp, names, values = M.named_values(msg)
        self.epochs.append((stamp, dict(zip(names, values))))

    def _diag(self, msg) -> None:
        for s in msg.status:
            self.status[s.name.split(": ")[-1]] = {kv.key: kv.value for kv in s.values}

    def _spin(self) -> None:
        while not self._stop.is_set():
            self.executor.spin_once(timeout_sec=0.05)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5)
        self.executor.shutdown()
        self.node.destroy_node()


def classify(stamps: list[int], epochs: list[tuple[int, dict]], dt_ns: int) -> dict[int, str]:
    """Each sample stamp -> before_first_epoch / epoch_start / during_replan / no_replan / unknown."""
    starts = sorted((int(f["epoch"]), s, float(f.get("solve_time_s", math.nan))) for s, f in epochs)
    by_epoch = {e: (s, solve) for e, s, solve in starts}
    out = {}
    if not starts:
        return {s: "unknown" for s in stamps}
    first = starts[0][1]
    start_list = [(s, e) for e, s, _ in starts]
    for stamp in stamps:
        if stamp < first:
            out[stamp] = "before_first_epoch"
            continue
        # the epoch this sample flies in: the last start at or before it
        start, e = max((s, e) for s, e in start_list if s <= stamp)
        if stamp == start:
            out[stamp] = "epoch_start"
            continue
        nxt = by_epoch.get(e + 1)
        if nxt is None or not math.isfinite(nxt[1]):
            out[stamp] = "unknown"
        elif stamp - start < nxt[1] * 1e9 + dt_ns:
            out[stamp] = "during_replan"
        else:
            out[stamp] = "no_replan"
    return out


def _num(d: dict, key: str):
    v = d.get(key)
    try:
        return float(v)
    except (TypeError, ValueError):
        return v


def latency_run(probe: Probe, label: str, method: str, seconds: float, work: Path) -> dict:
    log(f"latency: {label} (method {method}, {seconds:g} s real time at 50 Hz)")
    probe.reset()
    procs = _graph.Procs(work / label)
    dt_ns = 20_000_000
    try:
        procs.start("echo", [sys.executable, str(BENCH / "_graph.py"), "echo"])
        procs.start("planner", _graph.node_command(PLANNER, LINEAR_50HZ, method=method))
        # state subscribers: planner, echo, probe
        procs.start("sim_bridge", _graph.node_command(BRIDGE, LINEAR_50HZ, mode="real_time", duration_s=float(seconds),
                                                      wait_for_subscribers=3))
        code = procs.wait("sim_bridge", timeout=seconds + 90)
        time.sleep(1.5)  # the planner's and the bridge's last diagnostics
        planner_code = procs.stop("planner")
        procs.stop("echo")
    finally:
        procs.close()
    status = {k: dict(v) for k, v in probe.status.items()}
    epochs = list(probe.epochs)
    state, cmd, echo, applied = dict(probe.state), dict(probe.cmd), dict(probe.echo), dict(probe.applied)
    stamps = sorted(set(state) & set(cmd))
    classes = classify(stamps, epochs, dt_ns)
    rows: dict[str, dict[str, list]] = {}
    missed = {}
    prev_cmd = None
    for s in stamps:
        c = classes[s]
        r = rows.setdefault(c, {"latency": [], "echo": [], "latency_middleware": [], "echo_middleware": [],
                                "dds_state_hop": [], "dds_command_hop": [],
                                "planner_publish_after_state_publish": [], "echo_publish_after_state_publish": [],
                                "probe_callback_delay_state": []})
        ts, tc = state[s], cmd[s]
        r["latency"].append((tc[0] - ts[0]) / 1e6)
        if ts[1] and tc[1]:
            r["latency_middleware"].append((tc[1] - ts[1]) / 1e6)
        if s in echo:
            r["echo"].append((echo[s][0] - ts[0]) / 1e6)
            if echo[s][1] and ts[1]:
                r["echo_middleware"].append((echo[s][1] - ts[1]) / 1e6)
            if echo[s][2] and ts[2]:
                r["echo_publish_after_state_publish"].append((echo[s][2] - ts[2]) / 1e6)
        if ts[1] and ts[2]:
            r["dds_state_hop"].append((ts[1] - ts[2]) / 1e6)
        if tc[1] and tc[2]:
            r["dds_command_hop"].append((tc[1] - tc[2]) / 1e6)
        if tc[2] and ts[2]:
            r["planner_publish_after_state_publish"].append((tc[2] - ts[2]) / 1e6)
        # the probe's own executor: monotonic arrival in the callback vs the middleware's receive stamp
        # (realtime clock), relative to the median offset between the two clocks (taken below)
        r["probe_callback_delay_state"].append((ts[0], ts[1]))
        # missed sample: the bridge applied the previous command over sample s
        u, a = tc[3], applied.get(s)
        m = missed.setdefault(c, {"distinguishable": 0, "missed": 0, "no_command_values": 0})
        if not u:
            m["no_command_values"] += 1
        elif prev_cmd is not None and a is not None and prev_cmd[3] and len(a) == len(u) \
                and max(abs(x - y) for x, y in zip(u, prev_cmd[3])) > 1e-12:
            m["distinguishable"] += 1
            if max(abs(x - y) for x, y in zip(a, u)) > 1e-9:
                m["missed"] += 1
        prev_cmd = tc
    all_pairs = [p for r in rows.values() for p in r["probe_callback_delay_state"]]
    offset = statistics.median(t1 - t0 for t0, t1 in all_pairs if t1) if all_pairs else 0.0
    by_class = {}
    for c, r in sorted(rows.items()):
        delays = [(t0 - t1 + offset) / 1e6 for t0, t1 in r.pop("probe_callback_delay_state") if t1]
        d = {k: percentiles(v) for k, v in r.items()}
        d["probe_callback_delay_state_ms_rel_median"] = percentiles(delays)
        lat, ech = d["latency"], d["echo"]
        if lat.get("n") and ech.get("n"):
            d["latency_over_echo"] = {q: lat[q] / ech[q] for q in ("p50", "p99") if ech[q] > 0}
        a, b = d["planner_publish_after_state_publish"], d["echo_publish_after_state_publish"]
        if a.get("n") and b.get("n"):
            d["planner_over_echo_publish_after_state_publish"] = {q: a[q] / b[q] for q in ("p50", "p99") if b[q] > 0}
        d["over_one_sample_share"] = float(np.mean(np.asarray(r["latency"]) > dt_ns / 1e6))
        d["commands"] = missed.get(c, {})
        by_class[c] = d
    steady = [c for c in ("epoch_start", "during_replan", "no_replan") if c in rows]
    merged = [x for c in steady for x in rows[c]["latency"]]
    merged_echo = [x for c in steady for x in rows[c]["echo"]]
    missed_all = {k: sum(missed.get(c, {}).get(k, 0) for c in steady) for k in ("distinguishable", "missed")}
    pl, br = status.get("planner", {}), status.get("sim_bridge", {})
    solve = [float(f.get("solve_time_s", math.nan)) for _, f in epochs]
    out = {
        "method": method, "seconds": seconds, "exit_codes": {"sim_bridge": code, "planner": planner_code},
        "samples_state": len(state), "samples_with_command": len(stamps), "samples_echoed": len(echo),
        "epochs": len(epochs), "solve_time_s": percentiles(solve),
        "latency_ms_after_first_epoch": percentiles(merged), "echo_ms_after_first_epoch": percentiles(merged_echo),
        "latency_middleware_ms_after_first_epoch": percentiles(
            [x for c in steady for x in rows[c]["latency_middleware"]]),
        "commands_after_first_epoch": missed_all,
        "by_class_ms": by_class,
        "planner": {k: _num(pl, k) for k in ("held_samples_total", "commands_total", "releases_total",
                                             "limited_total", "epochs_total", "abandoned_total", "rejected")},
        "late_samples_per_epoch": [int(f.get("late_samples", 0)) for _, f in epochs],
        "late_samples_total": int(sum(f.get("late_samples", 0) for _, f in epochs)),
        "bridge": {k: _num(br, k) for k in ("samples", "overruns", "received", "stale", "commands_rejected",
                                            "watchdog_takeovers", "samples_commanded", "samples_stabiliser",
                                            "commands_outside_limits", "real_time_factor")},
        "planner_log_tail": procs.log("planner").splitlines()[-3:],
    }
    if merged and merged_echo:
        lp, le = percentiles(merged), percentiles(merged_echo)
        out["latency_over_echo_after_first_epoch"] = {q: lp[q] / le[q] for q in ("p50", "p99")}
    log(f"  {label}: latency p50 {out['latency_ms_after_first_epoch'].get('p50', math.nan):.2f} ms, "
        f"p99 {out['latency_ms_after_first_epoch'].get('p99', math.nan):.2f} ms; echo p50 "
        f"{out['echo_ms_after_first_epoch'].get('p50', math.nan):.2f} ms; epochs {len(epochs)}")
    return out


def planner_logic_offline(samples: int = 2500, warm: int = 300) -> dict:
    """The planner's per-sample Python without ROS, on the same plant and config (method random, solves
    run between samples and not timed): SamplePairer.add_input + add_state, session.add and
    EpochStreamer.on_settled (which refits the estimate every sample) - what the node does per sample
    besides the executor, message conversion and DDS."""
    from input_design_ros.config import load_params, plan_settings, resolve, session_settings, with_plant_info
    from input_design_ros.identification.pairing import SamplePairer
    from input_design_ros.loop.session import IdentificationSession
    from input_design_ros.loop.streaming import EpochStreamer
    from input_design_ros.plants.factory import make_plant, plant_info

    params = load_params(LINEAR_50HZ, node="planner")
    raw = yaml.safe_load(LINEAR_50HZ.read_text())["/**"]["ros__parameters"]["plant"]
    plant = make_plant(raw, seed=0)
    merged = with_plant_info(resolve(params, "planner"), plant_info(plant))
    s = session_settings(merged)
    session = IdentificationSession(s)
    pairer = SamplePairer(s.dt, s.n, s.m, tolerance=merged["pairing.tolerance"],
                          max_pending=merged["pairing.max_pending"])
    requests = []
    streamer = EpochStreamer(session, plan_settings(merged, s.state_names, s.control_names, dt=s.dt), "random",
                             requests.append)
    dt_ns = int(round(s.dt * 1e9))
    rng = np.random.default_rng(0)
    x = plant.reset()
    pairer.add_state(0, x)
    per_sample, refit = [], []

    def settle(out) -> None:
        for st in out if not isinstance(out, str) else []:
            if st.sample is not None:
                session.add(st.sample.x, st.sample.u, st.sample.x_next, st.sample.stamp_ns)
            streamer.on_settled(st)

    u = np.zeros(s.m)
    for k in range(samples):
        if k % 5 == 0:
            u = rng.uniform(-0.5, 0.5, s.m)
        x = plant.step(u)
        t0 = time.perf_counter()
        settle(pairer.add_input(k * dt_ns, u))
        settle(pairer.add_state((k + 1) * dt_ns, x))
        per_sample.append((time.perf_counter() - t0) * 1e3)
        while requests:  # the worker thread's part, outside the timing
            r = requests.pop()
            streamer.on_solved(r, session.plan("random", streamer.settings, r.x0, r.u_prev, snapshot=r.snapshot))
        if k >= warm and k % 10 == 0:
            session._version += 1  # a refit as after every new sample (est is cached per version)
            t0 = time.perf_counter()
            session.estimate()
            refit.append((time.perf_counter() - t0) * 1e3)
    return {"per_sample_ms": percentiles(per_sample[warm:]), "estimate_refit_ms": percentiles(refit),
            "samples": samples - warm, "epochs": len(streamer.records)}


def check_config() -> None:
    cfg = yaml.safe_load(LINEAR_50HZ.read_text())["/**"]["ros__parameters"]["plant"]
    A, B = two_mass_model(0.02)
    assert np.allclose(np.reshape(cfg["A"], (4, 4)), A, rtol=1e-12, atol=1e-15), "linear_50hz.yaml: A"
    assert np.allclose(np.reshape(cfg["B"], (4, 2)), B, rtol=1e-12, atol=1e-15), "linear_50hz.yaml: B"
    assert cfg["dt"] == 0.02


# -- 2./3. demos -----------------------------------------------------------------------------------
def other_domain() -> str:
    mine = os.environ["ROS_DOMAIN_ID"]
    while True:
        d = str(random.SystemRandom().randint(1, 101))
        if d != mine:
            return d


def demo(method: str | None, work: Path, tag: str) -> dict:
    out = work / f"demo_{tag}"
    cmd = _graph.cli() + ["demo", "--fast", "--aircraft", "c172", "--json", "--no-report", "--out", str(out)]
    if method:
        cmd += ["--method", method]
    env = dict(os.environ, ROS_DOMAIN_ID=other_domain())
    log(f"demo {tag}: {' '.join(cmd[1:])} (domain {env['ROS_DOMAIN_ID']})")
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=work, timeout=600)
    outer = time.perf_counter() - t0
    lines = [ln for ln in proc.stdout.splitlines() if ln.startswith("{")]
    if proc.returncode != 0 or not lines:
        raise RuntimeError(f"demo {tag} failed ({proc.returncode}):\n{proc.stderr[-3000:]}")
    s = json.loads(lines[-1])
    s["process_wall_s"] = outer
    s["command"] = " ".join(["input-design", *cmd[1:]]) if Path(cmd[0]).name == "input-design" else " ".join(cmd)
    shutil.rmtree(out, ignore_errors=True)
    log(f"  rtf {s.get('real_time_factor')}, wall {s.get('wall_time_s'):.1f} s, epochs {s.get('epochs')}, "
        f"solve median {s.get('solve_time_median_s'):.3f} s")
    return s


def c172_epoch_length() -> tuple[int, float]:
    p = yaml.safe_load(C172.read_text())["/**"]["ros__parameters"]
    return int(p["horizon_steps"]), 1.0 / float(p["plant"]["design_rate_hz"])


def replan_figures(runs: list[dict], H: int, dt: float) -> dict:
    epoch_s = H * dt
    solves = [float(r.get("solve_time_s", math.nan)) for s in runs for r in s["epoch_figures"]]
    solves = [v for v in solves if math.isfinite(v)]
    rtf = statistics.median(float(s["real_time_factor"]) for s in runs)
    wall_epoch = epoch_s / rtf
    med, mx = statistics.median(solves), max(solves)
    return {
        "runs": len(runs), "epochs": len(solves), "epoch_length_s": epoch_s, "H": H, "dt_s": dt,
        "solve_time_s": {"median": med, "max": mx, "min": min(solves), "p90": float(np.percentile(solves, 90))},
        "first_epoch_solve_s": [float(s["epoch_figures"][0]["solve_time_s"]) for s in runs if s["epoch_figures"]],
        "solve_over_epoch": {"median": med / epoch_s, "max": mx / epoch_s},
        "lockstep_wall_epoch_s": wall_epoch,
        "solve_over_lockstep_wall_epoch": {"median": med / wall_epoch, "max": mx / wall_epoch},
        "late_samples": sum(int(s.get("late_samples", 0)) for s in runs),
        "real_time_factor_median": rtf,
        "per_run_solve_median_s": [s.get("solve_time_median_s") for s in runs],
    }


def demos(args, result: dict, work: Path) -> None:
    H, dt = c172_epoch_length()
    runs = {"auto": [], "lp": [], "sdp": []}
    # interleaved, so a noisy minute does not land on one method only
    order = ["auto", "lp", "auto", "sdp"] + ["auto"] * (args.demo_runs - 2) if args.demo_runs >= 2 else \
        ["auto", "lp", "sdp"]
    for i, m in enumerate(order):
        runs[m].append(demo(None if m == "auto" else m, work, f"{i}_{m}"))
    result["replan_c172_lockstep"] = {m: replan_figures(r, H, dt) for m, r in runs.items() if r}
    fast = runs["auto"]
    rtf = [float(s["real_time_factor"]) for s in fast]
    wall = [float(s["wall_time_s"]) for s in fast]
    result["demo_fast_c172"] = {
        "command": fast[0]["command"], "runs": len(fast),
        "real_time_factor": {"median": statistics.median(rtf), "min": min(rtf), "max": max(rtf), "all": rtf},
        "wall_time_s": {"median": statistics.median(wall), "min": min(wall), "all": wall},
        "process_wall_s": [s["process_wall_s"] for s in fast],
        "sim_time_s": fast[0].get("sim_time_s"), "epochs": [s.get("epochs") for s in fast],
        "late_samples": [s.get("late_samples") for s in fast],
        "commands_outside_limits": [s.get("commands_outside_limits") for s in fast],
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=25.0, help="real-time flight per latency configuration")
    parser.add_argument("--demo-runs", type=int, default=3)
    parser.add_argument("--replan-method", default="sdp", help="the latency configuration with replans")
    parser.add_argument("--no-demos", action="store_true", help="latency only (a quick look)")
    args = parser.parse_args()
    check_config()
    result = {"bench": "graph", "machine": machine(), "ros_env": {k: v for k, v in ENV.items() if k != "ROS_LOG_DIR"},
              "config": str(LINEAR_50HZ.relative_to(ROOT))}
    work = Path(tempfile.mkdtemp(prefix="bench_graph_"))
    t_start = time.perf_counter()
    try:
        rclpy.init()
        probe = Probe()
        try:
            lat = {}
            lat["replan"] = latency_run(probe, "replan", args.replan_method, args.seconds, work)
            lat["instant"] = latency_run(probe, "instant", "random", args.seconds, work)
        finally:
            probe.close()
            rclpy.try_shutdown()
        log("planner logic offline (no ROS)")
        lat["planner_logic_offline"] = planner_logic_offline()
        a, b = lat["replan"], lat["instant"]
        ratios = {}
        for q in ("p50", "p99"):
            x = a["by_class_ms"].get("during_replan", {}).get("latency", {}).get(q)
            y = a["by_class_ms"].get("no_replan", {}).get("latency", {}).get(q)
            z = b["latency_ms_after_first_epoch"].get(q)
            if x and y:
                ratios[f"during_replan_over_no_replan_{q}"] = x / y
            if x and z:
                ratios[f"during_replan_over_instant_method_{q}"] = x / z
        lat["ratios"] = ratios
        result["latency_50hz"] = lat

        if not args.no_demos:
            demos(args, result, work)
    finally:
        shutil.rmtree(work, ignore_errors=True)
        shutil.rmtree(ENV["ROS_LOG_DIR"], ignore_errors=True)
    result["bench_wall_s"] = time.perf_counter() - t_start
    emit(result)


if __name__ == "__main__":
    main()
