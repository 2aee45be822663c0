"""`input-design demo`: the real-time ROS graph, started the way a launch file would.

Each node is its own process (recorder, identifier, planner, then the bridge, which waits for
the other three); this process watches the figures they publish, prints one line per epoch,
stops the graph in order when the flight ends (or on Ctrl-C: bridge first, recorder last, so
the bag holds everything), and writes ``summary.json``, the logs, the bag and its report under
``--out``.
"""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from datetime import datetime
from pathlib import Path

from input_design_ros.nodes.demo_graph import DEMO_PLANTS, config_path, demo_graph

STOP_TIMEOUT_S = 15.0


def add_commands(sub) -> None:
    p = sub.add_parser("demo", help="the main job: the ROS graph flies the trimmed Cessna 172 with designed "
                                    "inputs, in real time, recorded to MCAP")
    p.add_argument("--plant", "--aircraft", dest="aircraft", choices=tuple(DEMO_PLANTS), default="c172",
                   help="what the bridge flies (--aircraft is the older name): aircraft, the linear example, "
                        "or linear_field (a 160 x 320 field identified by streaming DMDc)")
    p.add_argument("--method", help="planner or baseline (default: the config's, auto)")
    p.add_argument("--duration", type=float, help="simulated seconds (default: "
                   + ", ".join(f"{k} {v.duration_s:g}" for k, v in DEMO_PLANTS.items()) + ")")
    p.add_argument("--fast", action="store_true", help="lockstep on /clock: as fast as the graph, deterministic")
    p.add_argument("--out", help="output folder (default runs/<date-time>)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--json", action="store_true", help="print one summary object")
    p.add_argument("--no-report", action="store_true", help="skip the report of the bag")
    p.set_defaults(func=cmd_demo)


def _say(text: str, quiet: bool) -> None:
    print(text, file=sys.stderr if quiet else sys.stdout, flush=True)


def cmd_demo(args) -> int:
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    from input_design_ros.nodes.monitor import Monitor

    out = Path(args.out or Path("runs") / datetime.now().strftime("%Y%m%d-%H%M%S"))
    if (out / "bag").exists():
        raise ValueError(f"{out / 'bag'} exists: choose another --out (a recording is never overwritten)")
    (out / "logs").mkdir(parents=True, exist_ok=True)
    duration = args.duration if args.duration is not None else DEMO_PLANTS[args.aircraft].duration_s
    cfg = config_path(args.aircraft)
    specs = demo_graph(out, args.fast, duration, args.seed, args.method)
    quiet = args.json
    _say(f"demo: {args.aircraft}, {'fast (lockstep)' if args.fast else 'real time'}, {duration:g} s, "
         f"params {cfg}, output {out}/", quiet)

    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    monitor = Monitor(on_epoch=lambda r: _say(_epoch_line(r), quiet),
                      on_status=_progress_printer(quiet))
    procs: dict[str, subprocess.Popen] = {}
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    t0 = time.monotonic()
    status = 0
    try:
        for spec in specs:
            if spec.executable == "sim_bridge":
                _wait_for_figures(monitor)
            log = open(out / "logs" / f"{spec.executable}.log", "wb")  # noqa: SIM115 - closed with the process
            procs[spec.executable] = subprocess.Popen(spec.command(cfg), stdout=log, stderr=subprocess.STDOUT,
                                                      stdin=subprocess.DEVNULL, env=env)
        bridge = procs["sim_bridge"]
        while bridge.poll() is None:
            dead = [n for n, p in procs.items() if n != "sim_bridge" and p.poll() is not None]
            if dead:
                raise RuntimeError(f"{', '.join(dead)} stopped early; see {out / 'logs'}")
            rclpy.spin_once(monitor, timeout_sec=0.1)
        if bridge.returncode != 0:
            raise RuntimeError(f"sim_bridge exited with status {bridge.returncode}; see {out / 'logs'}")
        _spin_for(monitor, 1.5)  # the nodes' last figures after the final sample
    except KeyboardInterrupt:
        _say("demo: interrupted; stopping the graph", quiet)
        status = 130
    except RuntimeError as exc:
        _say(f"demo: {exc}", quiet)
        status = 1
    finally:
        _stop(procs, monitor)
    wall = time.monotonic() - t0
    summary = _summary(monitor, procs, out, wall, args)
    monitor.destroy_node()
    rclpy.try_shutdown()
    if not args.no_report and (out / "bag").exists():
        summary["report"] = _report(out, quiet)
    (out / "summary.json").write_text(json.dumps(summary, indent=2, default=float))
    if args.json:
        print(json.dumps(summary, default=float))
    else:
        _say(_table(monitor.epochs), quiet)
        _say(_final_line(summary), quiet)
    return status or (1 if summary["commands_outside_limits"] else 0)


def _wait_for_figures(monitor, timeout_s: float = 30.0) -> None:
    """Before the flight starts: this process must hear the planner's and identifier's figures
    from the first epoch on (a fast flight can be over before discovery would catch up)."""
    import rclpy

    from input_design_ros.nodes import messages as M

    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if monitor.count_publishers(M.EPOCH) and monitor.count_publishers(M.UNCERTAINTY):
            break
        rclpy.spin_once(monitor, timeout_sec=0.05)
    _spin_for(monitor, 0.3)  # discovery is per endpoint: give matching a moment


def _spin_for(node, seconds: float) -> None:
    import rclpy

    end = time.monotonic() + seconds
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.05)


def _stop(procs: dict, monitor) -> None:
    """Bridge, planner, identifier, then the recorder: it hears everything the others say."""
    import rclpy

    for name in ("sim_bridge", "planner", "identifier", "recorder"):
        p = procs.get(name)
        if p is None or p.poll() is not None:
            continue
        p.send_signal(signal.SIGINT)
        end = time.monotonic() + STOP_TIMEOUT_S
        while p.poll() is None and time.monotonic() < end:
            rclpy.spin_once(monitor, timeout_sec=0.05)
        if p.poll() is None:
            p.kill()
            p.wait()


def _progress_printer(quiet: bool):
    """During the initial flight, a line every 10 simulated seconds."""
    state = {"next": 10.0}

    def on_status(name: str, values: dict) -> None:
        if name != "input_design: sim_bridge":
            return
        t = float(values.get("sim_time_s", 0.0))
        initial = float(values.get("initial_flight_s", 0.0))
        if t >= state["next"] and t <= initial:
            _say(f"initial flight  t {t:6.1f} s of {initial:g} s (stabiliser + random excitation)", quiet)
            state["next"] = 10.0 * (math.floor(t / 10.0) + 1)

    return on_status


def _epoch_line(r: dict) -> str:
    nan = math.nan
    late = f"  late {int(r['late_samples'])}" if r.get("late_samples") else ""
    return (f"epoch {int(r.get('epoch', -1)):3d}  t {r.get('flight_time_s', r['start_s']):7.1f} s  "
            f"tr Gamma {r.get('trace_gamma', nan):.3e} -> {r.get('predicted_trace_gamma', nan):.3e} predicted  "
            f"RMSE {r.get('rmse', nan):.3e}  solve {r.get('solve_time_s', nan):6.3f} s{late}")


def _table(epochs: list[dict]) -> str:
    lines = ["", "| epoch | start (s) | tr Gamma at launch | predicted after | RMSE | solve (s) | late samples |",
             "|---|---|---|---|---|---|---|"]
    for r in epochs:
        lines.append(f"| {int(r.get('epoch', -1))} | {r.get('flight_time_s', r['start_s']):.1f} | "
                     f"{r.get('trace_gamma', math.nan):.3e} | "
                     f"{r.get('predicted_trace_gamma', math.nan):.3e} | {r.get('rmse', math.nan):.3e} | "
                     f"{r.get('solve_time_s', math.nan):.3f} | {int(r.get('late_samples', 0))} |")
    return "\n".join(lines)


def _median(values):
    values = sorted(v for v in values if not math.isnan(v))
    if not values:
        return math.nan
    mid = len(values) // 2
    return values[mid] if len(values) % 2 else 0.5 * (values[mid - 1] + values[mid])


def _summary(monitor, procs, out: Path, wall: float, args) -> dict:
    solve = [float(r.get("solve_time_s", math.nan)) for r in monitor.epochs]
    unc = monitor.uncertainty
    sim_s = monitor.figure("sim_bridge", "sim_time_s", math.nan)
    return {
        "aircraft": args.aircraft, "plant": args.aircraft, "fast": args.fast, "seed": args.seed,
        "method": monitor.figure("planner", "method", args.method),
        "epochs": len(monitor.epochs),
        "final_trace_gamma": unc.get("trace_gamma", math.nan),
        "final_rmse": unc.get("rmse", math.nan),
        "final_samples": unc.get("samples", math.nan),
        "solve_time_median_s": _median(solve),
        "solve_time_max_s": max((v for v in solve if not math.isnan(v)), default=math.nan),
        "commands_sent": monitor.figure("planner", "commands_total", 0),
        "commands_received": monitor.figure("sim_bridge", "received", 0),
        "commands_outside_limits": monitor.figure("sim_bridge", "commands_outside_limits", 0),
        "commands_rejected": monitor.figure("sim_bridge", "commands_rejected", 0),
        "watchdog_takeovers": monitor.figure("sim_bridge", "watchdog_takeovers", 0),
        "samples_rejected": monitor.figure("identifier", "rejected", 0),
        "late_samples": sum(int(r.get("late_samples", 0)) for r in monitor.epochs),
        "sim_time_s": sim_s,
        "real_time_factor": monitor.figure("sim_bridge", "real_time_factor", math.nan),
        "wall_time_s": wall,
        "exit_codes": {n: p.returncode for n, p in procs.items()},
        "out": str(out), "bag": str(out / "bag"),
        "epoch_figures": monitor.epochs,
    }


def _final_line(s: dict) -> str:
    return (f"\n{s['epochs']} epochs, {s['sim_time_s']:.0f} s simulated in {s['wall_time_s']:.0f} s: final tr Gamma "
            f"{s['final_trace_gamma']:.3e}, RMSE {s['final_rmse']:.3e}; {int(s['commands_sent'])} commands sent, "
            f"{int(s['commands_outside_limits'])} outside limits, {int(s['watchdog_takeovers'])} watchdog takeovers, "
            f"{int(s['samples_rejected'])} samples rejected; bag, logs and report in {s['out']}/")


def _report(out: Path, quiet: bool) -> str | None:
    try:
        from input_design_ros.reports.bag import write_report
    except ImportError:
        return None
    try:
        write_report(out / "bag", out / "report")
    except Exception as exc:  # the flight is recorded either way; say why the report is missing
        _say(f"demo: no report ({type(exc).__name__}: {exc})", quiet)
        return None
    return str(out / "report")
