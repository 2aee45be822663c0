"""The recorder node: throughput over DDS, its CPU share in the demo, and ``identify BAG`` speed.

1. ``throughput``: ``bench/_graph.py publish`` (a process) sends ``sensor_msgs/JointState`` (13 names,
   13 positions, a frame id; reliable, keep_last 1000) on ``/bench/joint_states`` at each of
   ``--rates`` for ``--seconds`` to a fresh recorder (``python -m input_design_ros.nodes.recorder
   --ros-args -p bag_path:=... -p topics:=[/bench/joint_states]``); the bag is then counted with
   ``BagReader`` against what was sent.  The recorder's CPU share over the stream comes from
   /proc.  Baselines in the same run: ``bench/_graph.py sink`` (a raw subscription with the
   recorder's QoS and the nodes' loop - SingleThreadedExecutor.spin_once(0.1) - that only
   counts: what that loop delivers to Python at all) at the same rates; the same sink on rclpy's
   experimental ``EventsExecutor`` at the rates from 20k/s (is the loop the limit?); both sinks
   with 20 more, idle, subscriptions at 2.5k/s (does the cost per message grow with the node's
   entities, as the recorder has one subscription per topic?); and ``BagWriter.write`` alone
   (no DDS) for as many of the same messages (at most 1e5), as bench/bench_bag.py does it.
2. ``demo_cpu``: ``input-design demo --fast --aircraft c172 --json --no-report`` (and, unless
   ``--no-realtime``, a real-time ``--duration 30``): each node process's utime + stime, read
   from ``/proc/PID/stat`` every 20 ms while it lives (the demo's children whose command line
   holds ``input_design_ros.nodes.``), the demo process's own, and the whole tree's from
   ``wait4`` (what the sampling missed is ``unattributed_s``); ``after_startup`` counts from the
   demo's first "initial flight t 10 s" progress line to the end (imports and start-up excluded).
3. ``identify``: a synthetic bag written with BagWriter - a 9-state, 4-input known linear plant
   with the C172's signal names flown with held random inputs at 10 Hz: ``/aircraft/state`` and
   ``/aircraft/applied_controls`` JointStates as the bridge publishes them (applied u_k logged
   just before x_{k+1}) and ``/aircraft/plant_info`` (the bridge's YAML) - ``--messages`` in all.
   Timed: ``input-design identify BAG --json`` (the whole command), ``read_samples`` in
   process, ``BagReader`` iteration alone and iteration + ``decode``; baseline ``input-design
   identify FILE.npz --json`` on the same samples from ``input-design export BAG --out FILE.npz``.
   Reported per 1e5 messages.  The demo bag of 2 is read in process too (every topic the demo
   records, not just the two).

Each graph runs in its own random ROS_DOMAIN_ID with localhost-only discovery.

Usage:  .venv/bin/python bench/bench_recorder.py [--rates 1000,2500,5000,10000,20000,50000] [--seconds 2]
        [--messages 100000] [--no-realtime]             (~3.5 min; ~2.8 min with --no-realtime)
"""

from __future__ import annotations

import argparse
import json
import math
import os
import random
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import _graph
import _util  # noqa: F401  (puts the checkout on sys.path)
from _util import emit, log, machine, protect_stdout, summary, timed

protect_stdout()
ENV = _graph.ros_env()

import numpy as np  # noqa: E402
from rclpy.serialization import serialize_message  # noqa: E402

from input_design_ros.bag import BagReader, BagWriter, decode, qos_to_dict  # noqa: E402
from input_design_ros.bag.samples import read_samples  # noqa: E402
from input_design_ros.nodes import messages as M  # noqa: E402
from input_design_ros.plants.factory import make_plant, plant_info  # noqa: E402

BENCH = Path(__file__).resolve().parent
RECORDER = "input_design_ros.nodes.recorder"
TOPIC = "/bench/joint_states"
TYPE = "sensor_msgs/msg/JointState"
PROGRESS = re.compile(r"initial flight\s+t\s+([0-9.]+) s")
JS_QOS = [{"history": "keep_last", "depth": 1000, "reliability": "reliable", "durability": "volatile"}]


def new_domain() -> str:
    """A fresh random domain for the next graph (never the one a previous step used)."""
    used = {os.environ["ROS_DOMAIN_ID"]}
    while True:
        d = str(random.SystemRandom().randint(1, 101))
        if d not in used:
            os.environ["ROS_DOMAIN_ID"] = d
            return d


def bag_count(path: Path, topic: str | None = None) -> tuple[int, int]:
    n = size = 0
    with BagReader(path) as bag:
        for msg in bag.messages(topics=None if topic is None else [topic]):
            n += 1
            size += len(msg.data)
    return n, size


# -- 1. throughput ---------------------------------------------------------------------------------
def stream_step(kind: str, rate: float, seconds: float, work: Path, idle: int = 0) -> dict:
    """One rate into a fresh recorder (kind 'recorder') or sink ('sink', 'sink_events'); ``idle``
    extra subscriptions on the sink."""
    domain = new_domain()
    folder = work / f"{kind}_{int(rate)}_{idle}"
    procs = _graph.Procs(folder)
    bag = folder / "bag"
    try:
        if kind == "recorder":
            sub = procs.start(kind, _graph.node_command(RECORDER, None, bag_path=str(bag), topics=f"[{TOPIC}]"))
        else:
            executor = "events" if kind == "sink_events" else "single"
            sub = procs.start(kind, [sys.executable, str(BENCH / "_graph.py"), "sink", "--topic", TOPIC,
                                     "--executor", executor, "--idle-subscriptions", str(idle)])
        procs.start("publisher", [sys.executable, str(BENCH / "_graph.py"), "publish", "--topic", TOPIC,
                                  "--rate", str(rate), "--seconds", str(seconds)])
        cpu: list[tuple[float, float]] = []
        pub = procs.procs["publisher"]
        deadline = time.monotonic() + seconds + 90
        while pub.poll() is None and time.monotonic() < deadline:
            c = _graph.cpu_seconds(sub.pid)
            if c is not None:
                cpu.append((time.monotonic(), c))
            time.sleep(0.05)
        procs.wait("publisher", timeout=5)
        time.sleep(0.5)  # the last chunk of callbacks
        c = _graph.cpu_seconds(sub.pid)
        if c is not None:
            cpu.append((time.monotonic(), c))
        procs.stop(kind, timeout=30)
        sent = procs.json_line("publisher") or {}
        got = procs.json_line(kind) if kind != "recorder" else None
    finally:
        procs.close()
    out = {"rate_requested": rate, "domain": domain, "idle_subscriptions": idle, "publisher": sent}
    if kind == "recorder":
        n, size = bag_count(bag, TOPIC)
        tail = [ln for ln in procs.log("recorder").splitlines() if "closed" in ln][-1:]
        out.update(received=n, payload_bytes=size, recorder_close_line=tail[0] if tail else "")
    else:
        got = got or {}
        out.update(received=got.get("messages", 0), payload_bytes=got.get("bytes", 0),
                   lost_events=got.get("lost", 0))
    k = int(sent.get("sent", 0))
    out["lost"] = k - out["received"]
    out["lost_share"] = out["lost"] / k if k else math.nan
    window = sent.get("elapsed_s") or math.nan
    out["received_per_s"] = out["received"] / window
    out["received_MB_per_s"] = out["payload_bytes"] / 1e6 / window
    t0, t1 = sent.get("monotonic_start"), sent.get("monotonic_acked")
    if t0 and t1 and len(cpu) >= 2:
        out["cpu_share_of_one_core"] = _cpu_share(cpu, t0, t1)
    if out.get("cpu_share_of_one_core") is not None and out["received"]:
        out["cpu_us_per_received_message"] = out["cpu_share_of_one_core"] * window / out["received"] * 1e6
    log(f"  {kind} {rate:>7.0f}/s (+{idle} idle subs): sent {k} at {sent.get('achieved_rate', math.nan):.0f}/s, got "
        f"{out['received']} ({out['lost']} lost), cpu {out.get('cpu_share_of_one_core', math.nan):.2f}")
    return out


def _cpu_share(samples: list[tuple[float, float]], t0: float, t1: float) -> float:
    ts = np.array([s[0] for s in samples])
    cs = np.array([s[1] for s in samples])
    a, b = np.interp([t0, t1], ts, cs)
    return float((b - a) / max(t1 - t0, 1e-9))


def throughput(rates: list[float], seconds: float, work: Path) -> dict:
    rec, sink, events = [], [], []
    for rate in rates:
        log(f"throughput: {rate:g} msg/s for {seconds:g} s")
        rec.append(stream_step("recorder", rate, seconds, work))
        sink.append(stream_step("sink", rate, seconds, work))
        if rate >= 20_000:
            events.append(stream_step("sink_events", rate, seconds, work))

    def verdict(rows):
        lossless = [r for r in rows if r["lost"] == 0 and r["publisher"].get("sent")]
        lossy = [r for r in rows if r["lost"] > 0]
        best = max(lossless, key=lambda r: r["received_per_s"], default=None)
        return {
            "max_lossless": None if best is None else {
                "rate_requested": best["rate_requested"], "messages_per_s": best["received_per_s"],
                "MB_per_s": best["received_MB_per_s"]},
            "first_lossy": None if not lossy else {
                "rate_requested": lossy[0]["rate_requested"], "achieved_publish_rate":
                lossy[0]["publisher"].get("achieved_rate"), "lost_share": lossy[0]["lost_share"],
                "received_per_s": lossy[0]["received_per_s"]},
            "max_received_per_s": max(r["received_per_s"] for r in rows),
        }

    # Does the per-message cost grow with the entities in the node (the recorder has one
    # subscription per topic)?  A lossless rate, the sink with 20 more (idle) subscriptions.
    idle_rate = 2500.0
    log(f"throughput: sink with 20 idle subscriptions at {idle_rate:g} msg/s")
    idle = {"rate_requested": idle_rate, "idle_subscriptions": 20,
            "single": stream_step("sink", idle_rate, seconds, work, idle=20),
            "events": stream_step("sink_events", idle_rate, seconds, work, idle=20)}
    base = next((r for r in sink if r["rate_requested"] == idle_rate), None)
    if base is not None and base.get("cpu_us_per_received_message") and idle["single"].get(
            "cpu_us_per_received_message"):
        idle["single_cpu_per_message_over_no_idle"] = \
            idle["single"]["cpu_us_per_received_message"] / base["cpu_us_per_received_message"]
    return {"seconds_per_rate": seconds, "recorder": rec, "sink": sink, "sink_events_executor": events,
            "sink_with_idle_subscriptions": idle,
            "recorder_verdict": verdict(rec), "sink_verdict": verdict(sink),
            "sink_events_executor_verdict": verdict(events) if events else None}


def writer_baseline(n: int, work: Path, repeats: int = 3) -> dict:
    """BagWriter.write alone for n of the stream's messages (stamp varied per message)."""
    msg = _graph.stream_message()
    datas = []
    for k in range(n):
        msg.header.stamp.sec = k
        datas.append(bytes(serialize_message(msg)))
    mb = sum(map(len, datas)) / 1e6
    out = {"messages": n, "message_bytes": len(datas[0])}
    for compression in ("zstd", "none"):
        counter = iter(range(10**6))

        def write_once() -> None:
            t0 = 1_700_000_000_000_000_000
            with BagWriter(work / f"writer_{compression}_{next(counter)}", compression=compression) as bag:
                bag.add_topic(TOPIC, TYPE, JS_QOS)
                for k, data in enumerate(datas):
                    bag.write(TOPIC, data, t0 + k * 100_000, t0 + k * 100_000 - 50_000)

        times, _ = timed(write_once, repeats=repeats)
        best = min(times)
        out[compression] = {**summary(times), "messages_per_s": n / best, "MB_per_s": mb / best}
    return out


# -- 2. CPU share in the demo ----------------------------------------------------------------------
def demo_cpu(work: Path, fast: bool, duration: float | None) -> dict:
    domain = new_domain()
    out_dir = work / ("demo_fast" if fast else "demo_realtime")
    cmd = _graph.cli() + ["demo", "--aircraft", "c172", "--json", "--no-report", "--out", str(out_dir)]
    if fast:
        cmd.append("--fast")
    if duration is not None:
        cmd += ["--duration", f"{duration:g}"]
    shown = " ".join(["input-design", *cmd[1:]])
    log(f"demo cpu: {shown} (domain {domain})")
    stdout = work / f"demo_{'fast' if fast else 'rt'}.out"
    with open(stdout, "wb") as f, open(work / f"demo_{'fast' if fast else 'rt'}.err", "wb") as err:
        proc = subprocess.Popen(cmd, stdout=f, stderr=err, stdin=subprocess.DEVNULL, env=dict(os.environ),
                                cwd=work)
    t0 = time.monotonic()
    last: dict[int, tuple[str, float]] = {}
    own = 0.0
    rusage = status = None
    mark = None  # (sim s, {node: cpu s}) when the demo said "initial flight t 10.0 s": start-up is over
    err_path, err_pos = work / f"demo_{'fast' if fast else 'rt'}.err", 0
    scan_until = t0 + 20.0  # the four nodes start within seconds; then only their stat files are read
    while True:
        pid, status, rusage = os.wait4(proc.pid, os.WNOHANG)
        if pid == proc.pid:
            break
        c = _graph.cpu_seconds(proc.pid)
        own = c if c is not None else own
        if len(last) < 4 and time.monotonic() < scan_until:
            for child, line in _graph.children(proc.pid).items():
                name = _graph.node_name(line)
                if name is not None and child not in last:
                    last[child] = (name, 0.0)
        for child, (name, _) in list(last.items()):
            c = _graph.cpu_seconds(child)
            if c is not None:
                last[child] = (name, c)
        if mark is None:
            with open(err_path, "rb") as f:
                f.seek(err_pos)
                chunk = f.read()
            cut = chunk.rfind(b"\n") + 1
            err_pos += cut
            found = PROGRESS.findall(chunk[:cut].decode(errors="replace"))
            if found:
                mark = (float(found[0]), {name: c for name, c in last.values()}, own)
        time.sleep(0.02)
    proc.returncode = os.waitstatus_to_exitcode(status)
    wall = time.monotonic() - t0
    total = rusage.ru_utime + rusage.ru_stime
    lines = [ln for ln in stdout.read_text().splitlines() if ln.startswith("{")]
    s = json.loads(lines[-1]) if lines else {}
    nodes = {name: c for name, c in last.values()}
    attributed = sum(nodes.values()) + own
    sim_s = float(s.get("sim_time_s") or math.nan)
    bag = out_dir / "bag"
    messages = BagReader(bag).message_count if bag.exists() else 0
    rec = nodes.get("recorder", math.nan)
    res = {
        "command": shown, "exit_code": proc.returncode, "wall_s": wall, "sim_time_s": sim_s,
        "real_time_factor": s.get("real_time_factor"), "epochs": s.get("epochs"),
        "cpu_s": {**nodes, "demo_process": own}, "cpu_total_tree_s": total,
        "unattributed_s": total - attributed,
        "share_of_nodes": {k: v / sum(nodes.values()) for k, v in nodes.items()},
        "share_of_tree": {**{k: v / total for k, v in nodes.items()}, "demo_process": own / total},
        "cores_busy_mean": total / wall,
        "recorder_cpu_s_per_sim_s": rec / sim_s,
        "after_startup": _after_startup(mark, nodes, own, sim_s),
        "bag_messages": messages,
        "recorder_cpu_us_per_message": rec / messages * 1e6 if messages else math.nan,
        "bag": str(bag),
    }
    log(f"  cpu {json.dumps({k: round(v, 2) for k, v in res['cpu_s'].items()})}, total {total:.2f} s, "
        f"wall {wall:.1f} s, bag {messages} messages")
    return res


def _after_startup(mark, nodes: dict, own: float, sim_s: float) -> dict | None:
    """CPU from the first progress line (sim time t0, start-up and the first seconds done) to the
    end: per node, per simulated second."""
    if mark is None:
        return None
    t_sim, at, own_at = mark
    span = sim_s - t_sim
    cpu = {k: nodes[k] - at.get(k, 0.0) for k in nodes}
    total = sum(cpu.values())
    return {"from_sim_s": t_sim, "sim_s": span, "cpu_s": {**cpu, "demo_process": own - own_at},
            "cpu_s_per_sim_s": {k: v / span for k, v in cpu.items()},
            "share_of_nodes": {k: v / total for k, v in cpu.items()} if total > 0 else {},
            "startup_cpu_s": at}


# -- 3. identify BAG ----------------------------------------------------------------------------------
C172_STATES = ["vt", "alpha", "beta", "phi", "theta", "p", "q", "r", "h"]
C172_INPUTS = ["elevator", "aileron", "rudder", "throttle"]


def synthetic_bag(path: Path, messages: int, seed: int = 0) -> dict:
    """states k+1, inputs k, one plant_info: ``messages`` in all."""
    k = (messages - 2) // 2
    rng = np.random.default_rng(seed)
    Q, _ = np.linalg.qr(rng.normal(size=(9, 9)))
    A = 0.95 * Q
    B = 0.3 * rng.normal(size=(9, 4))
    plant = make_plant({"kind": "linear", "A": A.tolist(), "B": B.tolist(), "dt": 0.1, "u_min": -1.0, "u_max": 1.0,
                        "noise_std": 0.01, "state_names": C172_STATES, "control_names": C172_INPUTS}, seed=seed)
    info = dict(plant_info(plant), delta_max=None, mode="lockstep")
    U = np.repeat(rng.uniform(-0.5, 0.5, (k // 5 + 1, 4)), 5, axis=0)[:k]
    dt_ns = 100_000_000
    t0 = 1_700_000_000_000_000_000
    x = plant.reset()
    stream_qos = [qos_to_dict(M.STREAM_QOS)]
    with BagWriter(path, compression="zstd") as bag:
        bag.add_topic("/aircraft/plant_info", "std_msgs/msg/String", [qos_to_dict(M.LATCHED_QOS)])
        bag.add_topic("/aircraft/state", TYPE, stream_qos)
        bag.add_topic("/aircraft/applied_controls", TYPE, stream_qos)
        bag.write("/aircraft/plant_info", bytes(serialize_message(M.yaml_string(info))), t0 - 1_000_000)
        for i in range(k + 1):
            stamp = t0 + i * dt_ns
            bag.write("/aircraft/state", bytes(serialize_message(M.joint_state(stamp, C172_STATES, x))),
                      stamp + 500_000, stamp + 300_000)
            if i == k:
                break
            u = U[i]
            x = plant.step(u)
            bag.write("/aircraft/applied_controls", bytes(serialize_message(M.joint_state(stamp, C172_INPUTS, u))),
                      stamp + dt_ns + 400_000, stamp + dt_ns + 200_000)
    return {"states": k + 1, "inputs": k, "messages": 2 * k + 2}


def run_cli(args: list[str], cwd: Path) -> tuple[float, dict]:
    t0 = time.perf_counter()
    proc = subprocess.run(_graph.cli() + args, capture_output=True, text=True, cwd=cwd, timeout=600)
    dt = time.perf_counter() - t0
    if proc.returncode != 0:
        raise RuntimeError(f"input-design {' '.join(args)} failed ({proc.returncode}): {proc.stderr[-2000:]}")
    lines = [ln for ln in proc.stdout.splitlines() if ln.startswith("{")]
    return dt, (json.loads(lines[-1]) if lines else {})


def iterate(path: Path, topics=None, decode_too: bool = False) -> int:
    n = 0
    with BagReader(path) as bag:
        for msg in bag.messages(topics=topics):
            if decode_too:
                decode(msg)
            n += 1
    return n


def identify_bench(work: Path, messages: int, repeats: int, demo_bag: Path | None) -> dict:
    bag = work / "long_bag"
    t0 = time.perf_counter()
    made = synthetic_bag(bag, messages)
    log(f"identify: synthetic bag of {made['messages']} messages written in {time.perf_counter() - t0:.1f} s")
    n_msgs = made["messages"]
    per = 1e5 / n_msgs
    size = sum(p.stat().st_size for p in bag.glob("*.mcap"))
    res: dict = {"bag": {**made, "file_bytes": size, "compression": "zstd"}}

    two = ["/aircraft/state", "/aircraft/applied_controls"]
    t_iter, n = timed(lambda: iterate(bag, two), repeats=repeats)
    assert n == n_msgs - 1
    t_dec, _ = timed(lambda: iterate(bag, two, decode_too=True), repeats=repeats, warmup=0)
    t_read, got = timed(lambda: read_samples(bag), repeats=repeats, warmup=0)
    t0 = time.perf_counter()
    got.session.estimate()
    t_est = time.perf_counter() - t0
    cmd_times, out_bag = [], None
    for _ in range(repeats):
        dt, out_bag = run_cli(["identify", str(bag), "--json"], work)
        cmd_times.append(dt)
    npz = work / "samples.npz"
    t_export, _ = run_cli(["export", str(bag), "--out", str(npz)], work)
    npz_times, out_npz = [], None
    for _ in range(repeats):
        dt, out_npz = run_cli(["identify", str(npz), "--json"], work)
        npz_times.append(dt)
    help_times = [run_cli(["--help"], work)[0] for _ in range(repeats)]

    def norm(times):
        return {**summary(times), "s_per_1e5_messages": statistics.median(times) * per}

    res.update({
        "identify_bag_command": {**norm(cmd_times), "command": "input-design identify BAG --json"},
        "identify_npz_command": {**norm(npz_times), "command": "input-design identify FILE.npz --json",
                                 "baseline_for": "identify_bag_command"},
        "export_bag_to_npz_command_s": t_export,
        "cli_startup_help_s": summary(help_times),
        "read_samples_in_process": norm(t_read),
        "estimate_after_read_s": t_est,
        "bag_reader_iteration": norm(t_iter),
        "bag_reader_iteration_plus_decode": norm(t_dec),
        "samples": out_bag.get("samples"),
        "trace_gamma_bag": out_bag.get("trace_gamma"), "trace_gamma_npz": out_npz.get("trace_gamma"),
    })
    med = statistics.median
    res["ratios"] = {
        "identify_bag_over_identify_npz": med(cmd_times) / med(npz_times),
        "identify_bag_minus_npz_s_per_1e5": (med(cmd_times) - med(npz_times)) * per,
        "read_samples_over_iteration": med(t_read) / med(t_iter),
        "decode_share_of_read_samples": (med(t_dec) - med(t_iter)) / med(t_read),
        "iteration_share_of_read_samples": med(t_iter) / med(t_read),
        "pairing_and_session_share_of_read_samples": (med(t_read) - med(t_dec)) / med(t_read),
    }
    if demo_bag is not None and demo_bag.exists():
        total = BagReader(demo_bag).message_count
        t_demo, g = timed(lambda: read_samples(demo_bag), repeats=repeats)
        with BagReader(demo_bag) as b:
            two_n = sum(t.message_count for t in b.topics if t.name in two)
        res["demo_bag_read_samples_in_process"] = {
            **summary(t_demo), "bag_messages": total, "state_and_input_messages": two_n,
            "s_per_1e5_bag_messages": statistics.median(t_demo) * 1e5 / total,
            "s_per_1e5_state_and_input_messages": statistics.median(t_demo) * 1e5 / two_n,
            "samples": g.session.samples}
    log(f"  identify BAG {med(cmd_times):.2f} s, identify npz {med(npz_times):.2f} s, read_samples "
        f"{med(t_read):.2f} s, iteration {med(t_iter):.2f} s (+decode {med(t_dec):.2f} s)")
    return res


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rates", default="1000,2500,5000,10000,20000,50000")
    parser.add_argument("--seconds", type=float, default=2.0, help="stream length per rate")
    parser.add_argument("--messages", type=int, default=100_000, help="synthetic bag size for identify")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--no-realtime", action="store_true", help="skip the 30 s real-time demo")
    args = parser.parse_args()
    rates = [float(r) for r in args.rates.split(",")]
    result = {"bench": "recorder", "machine": machine(),
              "ros_env": {k: v for k, v in ENV.items() if k not in ("ROS_LOG_DIR", "ROS_DOMAIN_ID")},
              "note": "each graph in its own random ROS_DOMAIN_ID; ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST"}
    work = Path(tempfile.mkdtemp(prefix="bench_recorder_"))
    t_start = time.perf_counter()
    try:
        result["throughput"] = throughput(rates, args.seconds, work)
        n = min(100_000, int(max(r["publisher"].get("sent", 0) for r in result["throughput"]["recorder"]))) or 100_000
        log(f"BagWriter baseline: {n} messages")
        wb = writer_baseline(n, work)
        result["bag_writer_baseline"] = wb
        best = result["throughput"]["recorder_verdict"]["max_lossless"]
        if best:
            result["throughput"]["recorder_lossless_over_bag_writer_zstd"] = \
                best["messages_per_s"] / wb["zstd"]["messages_per_s"]
        result["throughput"]["recorder_max_received_over_sink_max_received"] = \
            result["throughput"]["recorder_verdict"]["max_received_per_s"] / \
            result["throughput"]["sink_verdict"]["max_received_per_s"]

        cpu = {"fast": demo_cpu(work, fast=True, duration=None)}
        if not args.no_realtime:
            cpu["realtime_30s"] = demo_cpu(work, fast=False, duration=30.0)
        result["demo_cpu"] = cpu
        result["identify"] = identify_bench(work, args.messages, args.repeats, Path(cpu["fast"]["bag"]))
    finally:
        shutil.rmtree(work, ignore_errors=True)
        shutil.rmtree(ENV["ROS_LOG_DIR"], ignore_errors=True)
    result["bench_wall_s"] = time.perf_counter() - t_start
    emit(result)


if __name__ == "__main__":
    main()
