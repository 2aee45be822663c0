"""`input-design demo`: the real-time ROS graph, started the way a launch file would.

Each node is its own process (recorder, identifier, planner, then the bridge, which waits for
the other three), all given one params file, ``<out>/params.yaml``: the plant's shipped file
(or ``--params FILE``) with the ``-p name:=value`` overrides, which records what was flown.
This process watches the figures they publish, prints one line per epoch, stops the graph in
order when the flight ends (or on Ctrl-C: bridge first, recorder last, so the bag holds
everything), and writes ``summary.json``, the logs, the bag and its report under ``--out``.

A node that fails before the flight (the bridge included) ends the demo with one line: which
node, how it ended, its last line (the one-line reason), and its log; the bag is still closed
and summary.json written, but no table and no report.  When a node other than the bridge dies
in flight the flight goes on: it is said once (which node, how it ended, at which sim time),
the bridge's watchdog hands control to its stabiliser, and the summary lists it under
``node_deaths``.  Only the bridge's end ends the flight.
"""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from contextlib import contextmanager
from datetime import datetime
from pathlib import Path

from input_design_ros.loop.streaming import PROMISE_BAND, promise_summary, reached_trace_gamma
from input_design_ros.loop.supervisor import TARGET
from input_design_ros.nodes.demo_graph import (
    DEMO_OPTIONS,
    DEMO_PLANTS,
    ParamsError,
    config_path,
    demo_graph,
    file_value,
    flight_params,
    parse_overrides,
    write_params,
)

STOP_TIMEOUT_S = 15.0
BRIDGE = "sim_bridge"


def add_commands(sub) -> None:
    p = sub.add_parser("demo", help="the main job: the ROS graph flies the trimmed Cessna 172 with designed "
                                    "inputs, in real time, recorded to MCAP")
    p.add_argument("--plant", "--aircraft", dest="aircraft", choices=tuple(DEMO_PLANTS), default="c172",
                   help="what the bridge flies (--aircraft is the older name): aircraft, the linear example, "
                        "linear_field (a 160 x 320 field identified by streaming DMDc), an unstable linear plant")
    p.add_argument("--params", metavar="FILE",
                   help="ROS params file to fly instead of the plant's shipped config/*.yaml (--plant then "
                        "only names the default duration)")
    p.add_argument("-p", dest="overrides", action="append", default=[], metavar="NAME:=VALUE",
                   help="override one parameter for every node, as ROS does (repeatable; YAML values: "
                        "-p horizon_steps:=40 -p x_max:=[0.1,0.2] -p plant.turbulence.severity:=6)")
    p.add_argument("--method", help="planner or baseline (default: the params file's, auto)")
    p.add_argument("--duration", type=float, help="simulated seconds (default: "
                   + ", ".join(f"{k} {v.duration_s:g}" for k, v in DEMO_PLANTS.items()) + ")")
    p.add_argument("--fast", action="store_true", help="lockstep on /clock: as fast as the graph, deterministic")
    p.add_argument("--out", help="output folder (default runs/<date-time>)")
    p.add_argument("--seed", type=int, help="seed of the plant's noise, the initial flight and the planner "
                                            "(default: the params file's, else 0)")
    p.add_argument("--json", action="store_true", help="print one summary object")
    p.add_argument("--no-report", action="store_true", help="skip the report of the bag")
    p.set_defaults(func=cmd_demo)


def _say(text: str, quiet: bool) -> None:
    print(text, file=sys.stderr if quiet else sys.stdout, flush=True)


class _NodeFailed(RuntimeError):
    """A node that could not start: the demo ends with its status (2: a params mistake)."""

    def __init__(self, message: str, status: int):
        super().__init__(message)
        self.status = status


class _Signals:
    """SIGINT, SIGTERM, SIGHUP.  While armed, the first raises ``KeyboardInterrupt`` (the graph
    is then stopped in order) and disarms; one while disarmed (during the stop) only counts in
    ``hurry``: at 1 the nodes still running are killed instead of waited for, except the
    recorder, which still closes its bag; at 2 the recorder too.  Never a traceback."""

    SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)

    def __init__(self):
        self.armed = True
        self.hurry = 0
        self._previous: dict = {}

    def __enter__(self):
        for sig in self.SIGNALS:
            self._previous[sig] = signal.signal(sig, self._handle)
        return self

    def __exit__(self, *exc) -> None:
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)

    def _handle(self, signum, frame) -> None:
        if self.armed:
            self.armed = False
            raise KeyboardInterrupt
        self.hurry += 1

    @contextmanager
    def arm(self):
        """Interruptible again inside the block (the report)."""
        self.armed = True
        try:
            yield
        finally:
            self.armed = False


def _flight_choices(args, overrides: dict, sections: dict) -> tuple[float, int, str | None]:
    """(duration, seed, method) of the flight: the option, else its ``-p``, else the params
    file's value, else the demo's default (the plant's duration, seed 0, the file's method)."""

    def pick(option_value, name: str, node: str):
        option = DEMO_OPTIONS[name]
        if name in overrides:
            if option_value is not None and overrides[name] != option_value:
                raise ParamsError(f"{option} {option_value} and -p {name}:={overrides[name]} disagree: give one")
            return overrides[name]
        if option_value is not None:
            return option_value
        return file_value(sections, name, node)

    duration = pick(args.duration, "duration_s", BRIDGE)
    if duration is None or float(duration) <= 0:  # 0 in a file: the bridge's "forever"; the demo ends
        duration = DEMO_PLANTS[args.aircraft].duration_s
    seed = pick(args.seed, "seed", "planner")
    method = args.method if args.method is not None else overrides.get("method")
    if "method" in overrides and args.method is not None and overrides["method"] != args.method:
        raise ParamsError(f"--method {args.method} and -p method:={overrides['method']} disagree: give one")
    return float(duration), int(seed or 0), method


def _prepare(args):
    """The flight's params, checked before anything starts: (source, overrides, sections,
    duration, seed, method); ParamsError (one line, exit 2) for any mistake."""
    if args.params:
        source = Path(args.params)
    else:
        try:
            source = config_path(args.aircraft)
        except FileNotFoundError as exc:
            raise ParamsError(f"--plant {args.aircraft}: {exc}") from None
    overrides = parse_overrides(args.overrides)
    sections = flight_params(source, overrides)
    return (source, overrides, sections, *_flight_choices(args, overrides, sections))


def cmd_demo(args) -> int:
    out = Path(args.out or Path("runs") / datetime.now().strftime("%Y%m%d-%H%M%S"))
    if (out / "bag").exists():
        raise ValueError(f"{out / 'bag'} exists: choose another --out (a recording is never overwritten)")
    source, overrides, sections, duration, seed, method = _prepare(args)
    (out / "logs").mkdir(parents=True, exist_ok=True)
    given = " ".join(f"-p {item}" for item in args.overrides)
    params_file = write_params(out / "params.yaml", sections,
                               f"What this flight's nodes were given: {source}{' with ' + given if given else ''}\n"
                               f"(input-design demo; the demo's own overrides per node are in summary.json)")
    specs = demo_graph(out, args.fast, duration, seed, method)
    quiet = args.json
    plant = flown_name(args.aircraft, args.params, overrides, sections)
    _say(f"demo: {plant}, {'fast (lockstep)' if args.fast else 'real time'}, {duration:g} s, "
         f"params {source}{' ' + given if given else ''} -> {params_file}, output {out}/", quiet)
    with _Signals() as signals:
        flight = dict(plant=plant, seed=seed, duration_s=duration, params=str(params_file),
                      params_source=str(source), overrides=overrides)
        return _fly(args, out, specs, flight, quiet, signals)


def flown_name(plant: str, params_file, overrides: dict, sections: dict) -> str:
    """The name the demo's first line and summary.json give what is flown: ``--plant``'s
    (``c172``), unless a ``--params`` file or a ``-p plant.kind`` / ``-p plant.aircraft``
    decides what the bridge flies: then the bridge's name for it (``-p plant.aircraft:=pa28``:
    ``pa28``)."""
    if params_file or "plant.kind" in overrides or "plant.aircraft" in overrides:
        return _plant_name(sections)
    return plant


def _plant_name(sections: dict) -> str:
    """What a params file (with its overrides) flies, named as the bridge names it (``c172p``, ``linear``, ...)."""
    kind = file_value(sections, "plant.kind", BRIDGE) or "jsbsim"
    return str(file_value(sections, "plant.aircraft", BRIDGE) or "c172p") if kind == "jsbsim" else str(kind)


def _fly(args, out: Path, specs, flight: dict, quiet: bool, signals: _Signals) -> int:
    """Start the graph, watch it until the bridge ends, stop it, summarise; the exit status."""
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    from input_design_ros.nodes.monitor import Monitor

    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    monitor = Monitor(lockstep=args.fast, on_epoch=lambda r: _say(_epoch_line(r), quiet),
                      on_status=_progress_printer(quiet),
                      on_abort=lambda e: _say(_abort_line(e), quiet))
    procs: dict[str, subprocess.Popen] = {}
    deaths: list[dict] = []
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    t0 = time.monotonic()
    status = 0
    unstarted = False  # a node failed before the flight: one line, no table

    def watch() -> None:
        """Say once of each node (not the bridge) that has ended by itself; the flight goes on,
        unless it has not begun (no sample from the bridge yet): then the demo ends here."""
        for name, p in procs.items():
            if name == BRIDGE or p.poll() is None or any(d["node"] == name for d in deaths):
                continue
            t = monitor.sim_time_s()
            deaths.append({"node": name, "returncode": p.returncode, "sim_time_s": t})
            if BRIDGE not in procs or (math.isnan(t) and not monitor.epochs):  # not one sample flown yet
                raise _NodeFailed(f"{name} {_ended(p.returncode)} before the flight{_last_error(out, name, p)}; "
                                  f"see {out / 'logs' / (name + '.log')}", 2 if p.returncode == 2 else 1)
            _say(f"demo: {name} {_ended(p.returncode)} {_at(t)}{_last_error(out, name, p)}; the flight "
                 f"goes on (the bridge's watchdog hands control to its stabiliser)", quiet)

    try:
        try:
            for spec in specs:
                if spec.executable == BRIDGE:
                    _wait_for_figures(monitor, watch)
                log = open(out / "logs" / f"{spec.executable}.log", "wb")  # noqa: SIM115 - closed below
                # Its own process group: a Ctrl-C at the terminal reaches this process only, which
                # stops the nodes in order (and none is interrupted while it still imports).
                procs[spec.executable] = subprocess.Popen(spec.command(Path(flight["params"])), stdout=log,
                                                          stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                                          env=env, process_group=0)
                log.close()  # the child has its own copy
            bridge = procs[BRIDGE]
            while bridge.poll() is None:
                watch()
                rclpy.spin_once(monitor, timeout_sec=0.1)
            if bridge.returncode != 0:
                deaths.append({"node": BRIDGE, "returncode": bridge.returncode, "sim_time_s": monitor.sim_time_s()})
                if not monitor.epochs and math.isnan(monitor.sim_time_s()):  # not one sample flown
                    raise _NodeFailed(f"{BRIDGE} {_ended(bridge.returncode)} before the flight"
                                      f"{_last_error(out, BRIDGE, bridge)}; see {out / 'logs' / (BRIDGE + '.log')}",
                                      2 if bridge.returncode == 2 else 1)
                raise RuntimeError(f"sim_bridge {_ended(bridge.returncode)} {_at(monitor.sim_time_s())}: "
                                   f"the flight is over; see {out / 'logs'}")
            _spin_for(monitor, 1.5, watch)  # the nodes' last figures after the final sample
        finally:
            signals.armed = False  # from here on a signal only hurries the stop
    except KeyboardInterrupt:
        _say("demo: interrupted; stopping the graph", quiet)
        status = 130
    except _NodeFailed as exc:
        _say(f"demo: {exc}", quiet)
        status = exc.status
        unstarted = True
    except RuntimeError as exc:
        _say(f"demo: {exc}", quiet)
        status = 1
    finally:
        _stop(procs, monitor, signals)
    if signals.hurry:
        status = 130
    wall = time.monotonic() - t0
    summary = _summary(monitor, procs, out, wall, args, dict(
        flight, node_deaths=deaths, node_overrides={s.executable: s.overrides for s in specs}))
    if summary["stopped_by"] == "duration":  # what the planner cannot know
        if any(d["node"] == BRIDGE for d in deaths):
            summary["stopped_by"] = "bridge"
        elif status == 130:
            summary["stopped_by"] = "operator"  # Ctrl-C
    monitor.destroy_node()
    rclpy.try_shutdown()
    if not args.no_report and (out / "bag").exists() and status != 130 and not unstarted:
        try:
            with signals.arm():
                summary["report"] = _report(out, quiet)
        except KeyboardInterrupt:
            _say("demo: interrupted; no report", quiet)
            summary["report"] = None
            status = 130
    (out / "summary.json").write_text(json.dumps(summary, indent=2, default=float))
    if args.json:
        print(json.dumps(summary, default=float))
    elif not unstarted:  # else the line that said which node failed, why, and its log is all
        _say(_table(monitor.epochs), quiet)
        _say(_final_line(summary), quiet)
    return status or (1 if summary["commands_outside_limits"] else 0)


def _ended(returncode: int) -> str:
    if returncode < 0:
        try:
            return f"was killed by {signal.Signals(-returncode).name}"
        except ValueError:
            return f"was killed by signal {-returncode}"
    return f"exited with status {returncode}"


def _at(t: float) -> str:
    return "at an unknown sim time (no figure from the bridge yet)" if math.isnan(t) else f"at t {t:.1f} s"


def _last_error(out: Path, name: str, p: subprocess.Popen) -> str:
    """A node that exited with an error: its log's last line (its one-line error), as " (...)"."""
    if p.returncode is None or p.returncode <= 0:
        return ""
    try:
        lines = [ln for ln in (out / "logs" / f"{name}.log").read_text(errors="replace").splitlines() if ln.strip()]
    except OSError:
        return ""
    if not lines:
        return ""
    last = lines[-1].strip()
    return f" ({last.removeprefix(f'{name}: error: ')[:300]})"


def _wait_for_figures(monitor, watch=None, timeout_s: float = 30.0) -> None:
    """Before the flight starts: this process must hear the planner's and identifier's figures
    from the first epoch on (a fast flight can be over before discovery would catch up).
    ``watch()`` is called meanwhile (a node that cannot start ends the demo there)."""
    import rclpy

    from input_design_ros.nodes import messages as M

    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if watch is not None:
            watch()
        if monitor.count_publishers(M.EPOCH) and monitor.count_publishers(M.UNCERTAINTY):
            break
        rclpy.spin_once(monitor, timeout_sec=0.05)
    _spin_for(monitor, 0.3, watch)  # discovery is per endpoint: give matching a moment


def _spin_for(node, seconds: float, watch=None) -> None:
    import rclpy

    end = time.monotonic() + seconds
    while time.monotonic() < end:
        if watch is not None:
            watch()
        rclpy.spin_once(node, timeout_sec=0.05)


def _stop(procs: dict, monitor, signals: _Signals | None = None) -> None:
    """Bridge, planner, identifier, then the recorder: it hears everything the others say.

    SIGTERM, which every node takes as SIGINT (a clean stop through its ``close()``), and which
    ends a node still importing without a traceback; SIGKILL after STOP_TIMEOUT_S, or at once
    when a signal asked this process to hurry (the recorder only at the second)."""
    import rclpy

    def hurry(name: str) -> bool:
        return signals is not None and signals.hurry >= (2 if name == "recorder" else 1)

    for name in ("sim_bridge", "planner", "identifier", "recorder"):
        p = procs.get(name)
        if p is None or p.poll() is not None:
            continue
        p.send_signal(signal.SIGTERM)
        end = time.monotonic() + STOP_TIMEOUT_S
        while p.poll() is None and time.monotonic() < end and not hurry(name):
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
    reached_at = reached_trace_gamma(epochs)
    lines = ["", "| epoch | start (s) | tr Gamma at launch | predicted after | holding still | reached | RMSE "
             "| solve (s) | late samples |", "|---|---|---|---|---|---|---|---|---|"]
    for r in epochs:
        e = int(r.get("epoch", -1))
        reached = reached_at.get(e, math.nan)
        lines.append(f"| {e} | {r.get('flight_time_s', r['start_s']):.1f} | "
                     f"{r.get('trace_gamma', math.nan):.3e} | "
                     f"{r.get('predicted_trace_gamma', math.nan):.3e} | {r.get('hold_trace_gamma', math.nan):.3e} | "
                     f"{reached:.3e} | {r.get('rmse', math.nan):.3e} | "
                     f"{r.get('solve_time_s', math.nan):.3f} | {int(r.get('late_samples', 0))} |")
    promise = promise_summary(epochs)
    if promise["prediction_ratios"]:
        lo, hi = PROMISE_BAND
        lines += ["", f"predicted / reached tr Gamma: median {promise['prediction_ratio_median']:.2f}, "
                      f"within [{lo}, {hi}] in {promise['prediction_ratio_in_band']:.0%} of "
                      f"{promise['prediction_ratios']} epochs"]
    return "\n".join(lines)


def _median(values):
    values = sorted(v for v in values if not math.isnan(v))
    if not values:
        return math.nan
    mid = len(values) // 2
    return values[mid] if len(values) % 2 else 0.5 * (values[mid - 1] + values[mid])


def _number(value, default=math.nan):
    try:
        return float(value)
    except (TypeError, ValueError):
        return default


def _count(value, default=0):
    """An integer figure; NaN ('not known') stays NaN, anything unreadable is ``default``."""
    v = _number(value, None)
    if v is None:
        return default
    return v if math.isnan(v) else int(v)


def _summary(monitor, procs, out: Path, wall: float, args, extra: dict) -> dict:
    solve = [float(r.get("solve_time_s", math.nan)) for r in monitor.epochs]
    unc = monitor.uncertainty
    # The bridge's last figure, or (a bridge that died between figures) its last /clock.
    sim_s = max((v for v in (_number(monitor.figure("sim_bridge", "sim_time_s", math.nan)), monitor.sim_time_s())
                 if not math.isnan(v)), default=math.nan)

    def planner(key: str, default):
        return monitor.figure("planner", key, default)

    return {
        "aircraft": extra["plant"], "plant": extra["plant"], "fast": args.fast, "seed": extra["seed"],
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
        "envelope_breaches": _count(planner("envelope_breaches", 0)),
        "envelope_aborts": _count(planner("envelope_aborts", 0)),
        "abort_latency_samples_max": _count(planner("abort_latency_samples_max", math.nan), math.nan),
        "excitation_outside_envelope": _count(planner("excitation_outside_envelope", 0)),
        "aborts": [e for e in monitor.aborts if e.get("reason") != TARGET],  # a met target is a stop
        "target_met_s": _number(planner("target_met_s", math.nan)),
        "stopped_by": str(planner("stopped_by", "duration")),
        "time_to_target_s": _number(planner("time_to_target_s", math.nan)),
        **promise_summary(monitor.epochs),
        "truth_rmse": _number(planner("truth_rmse", math.nan)),
        "node_deaths": extra["node_deaths"],
        "sim_time_s": sim_s,
        "duration_s": extra["duration_s"],
        "real_time_factor": monitor.figure("sim_bridge", "real_time_factor", math.nan),
        "wall_time_s": wall,
        "exit_codes": {n: p.returncode for n, p in procs.items()},
        "out": str(out), "bag": str(out / "bag"),
        "params": extra["params"], "params_source": extra["params_source"], "overrides": extra["overrides"],
        "node_overrides": extra["node_overrides"],
        "epoch_figures": monitor.epochs,
    }


def _final_line(s: dict) -> str:
    deaths = "".join(f"; {d['node']} {_ended(d['returncode'])} "
                     + ("(time unknown)" if math.isnan(d["sim_time_s"]) else f"at t {d['sim_time_s']:.1f} s")
                     for d in s["node_deaths"])
    return (f"\n{s['epochs']} epochs, {s['sim_time_s']:.0f} s simulated in {s['wall_time_s']:.0f} s: final tr Gamma "
            f"{s['final_trace_gamma']:.3e}, RMSE {s['final_rmse']:.3e}; {int(s['commands_sent'])} commands sent, "
            f"{int(s['commands_outside_limits'])} outside limits, {int(s['watchdog_takeovers'])} watchdog takeovers, "
            f"{int(s['samples_rejected'])} samples rejected; {s['envelope_breaches']} envelope breaches, "
            f"{s['envelope_aborts']} envelope aborts ({len(s['aborts'])} aborts in all), stopped by "
            f"{s['stopped_by']}{deaths}; bag, logs and report in {s['out']}/")


def _abort_line(e: dict) -> str:
    def num(v):
        return f"{v:.4g}" if isinstance(v, (int, float)) else str(v)

    what = e.get("text") or f"{e.get('state')} {num(e.get('value'))} (limit {num(e.get('limit'))})"
    if e.get("reason") == TARGET:
        return f"demo: excitation stopped at t {num(e.get('t_s'))} s: {what}"
    return f"demo: excitation aborted at t {num(e.get('t_s'))} s ({e.get('reason')}): {what}"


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
