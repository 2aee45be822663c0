"""The report of one recorded flight: figures and a Markdown summary from the bag alone.

:func:`write_report` reads a bag of the demo (any rosbag2 MCAP bag with the project's topics;
no ROS graph) in one streaming pass, runs the identification through
:func:`~input_design_ros.bag.samples.read_samples` - the live identifier's pairing and session -
and writes into a folder:

- ``states_inputs.png``: every state and applied input over time, the initial flight (vehicle's
  stabiliser, random excitation) in blue and the planner's designed inputs in orange, a dashed
  line at every epoch start (the paper's Fig. 5); input limits (plant_info) and state bounds
  (params ``x_min``/``x_max``) dotted where known;
- ``uncertainty.png``: tr Gamma and RMSE (log) as the identifier published them, the same
  recomputed from the bag, and per epoch the planner's predicted tr Gamma against the one
  reached when the epoch was flown;
- ``planned_vs_flown.png``: per input, the epochs' plans on their own times against the input
  the vehicle applied;
- ``prediction.png``: the final model's one-step error per state, and its open-loop prediction
  over every epoch (from the measured state at the epoch start, with the applied inputs)
  against the measured states;
- ``summary.md``: what the bag holds, the plant, the epochs, the final figures, the pairing and
  vehicle counters, the prediction errors, the figures, and anything odd.

Time axes are seconds of the messages' header stamps (the sim time in lockstep) from the first
state.  A sample's tr Gamma is plotted at the time of its newest state.

``params``: flat parameters as for ``read_samples`` (e.g. ``load_params(cfg, "identifier")``);
the signals, dt and trim come from the bag's ``aircraft/plant_info`` where the params leave
them out, and from the first state / input message when neither has them.  ``min_samples``
(which freezes the scaling, so it changes every normalised figure) is, when the params do not
give it, the one the identifier ran with: from its log line, else the sample count of its first
published fit - so the report's final figures are the ones published live.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .bag import BagError, BagReader, decode
from .pairing import REJECT_REASONS

STATE = "/aircraft/state"
APPLIED = "/aircraft/applied_controls"
COMMANDS = "/aircraft/controls"
PLANT_INFO = "/aircraft/plant_info"
PLAN = "/input_design/plan"
PREDICTED = "/input_design/predicted"
EPOCH = "/input_design/epoch"
UNCERTAINTY = "/input_design/uncertainty"
DIAGNOSTICS = "/diagnostics"
ROSOUT = "/rosout"
BRIDGE_STATUS = "input_design: sim_bridge"
PLANNER_STATUS = "input_design: planner"
IDENTIFIER_STATUS = "input_design: identifier"

FIGURES = ("states_inputs", "uncertainty", "planned_vs_flown", "prediction")
DPI = 110
BLUE, ORANGE, GREY = "tab:blue", "tab:orange", "0.55"
MAX_PREDICTION_STATES = 6
MAX_CHECKPOINTS = 300

_BOX = {"boxstyle": "round,pad=0.2", "fc": "white", "ec": "none", "alpha": 0.8}
_FIRST_FIT = re.compile(r"first fit after (\d+) samples")
_EPOCH_LOG = re.compile(r"^epoch (\d+) t=\S+ s (\S+) (\S+):")


@dataclass
class _Flight:
    """What one pass over the bag gave (stamps in ns, header stamps)."""

    topics: dict[str, tuple[str, int]] = field(default_factory=dict)  # name -> (type, count)
    state_raw: list = field(default_factory=list)  # (stamp, names, values)
    applied_raw: list = field(default_factory=list)
    commands: list = field(default_factory=list)  # (stamp, names, values or None for a release)
    plans: dict[int, tuple[list[str], np.ndarray]] = field(default_factory=dict)  # stamp -> (names, rows)
    predicted: dict[int, tuple[list[str], np.ndarray]] = field(default_factory=dict)
    epochs: dict[int, dict[str, float]] = field(default_factory=dict)  # stamp -> figures
    uncertainty: list = field(default_factory=list)  # (stamp, figures)
    status: dict[str, dict[str, Any]] = field(default_factory=dict)  # name -> last level/message/values
    epoch_meta: dict[int, dict[str, str]] = field(default_factory=dict)  # epoch -> method, status
    warnings: list = field(default_factory=list)  # (log time, level, node, text)
    first_fit_samples: int | None = None
    start_ns: int | None = None
    end_ns: int | None = None
    truncated: bool = False
    problems: list[str] = field(default_factory=list)


# -- reading ---------------------------------------------------------------------------------------
def _stamp(header) -> int:
    return int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)


def _value(text: str) -> Any:
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            continue
    return text


def _read(path: Path) -> tuple[_Flight, dict | None]:
    import yaml

    from .nodes.messages import trajectory_rows

    fl = _Flight()
    info = None
    with BagReader(path) as reader:
        fl.topics = {t.name: (t.type, t.message_count) for t in reader.topics}
        fl.start_ns, fl.end_ns = reader.start_ns, reader.end_ns
        if fl.topics.get(STATE, ("", 0))[1] == 0:
            have = ", ".join(sorted(n for n, (_, c) in fl.topics.items() if c)) or "none"
            raise BagError(f"{path}: no messages on {STATE}, nothing to report (topics with messages: {have})")
        wanted = [t for t in (PLANT_INFO, STATE, APPLIED, COMMANDS, PLAN, PREDICTED, EPOCH, UNCERTAINTY,
                              DIAGNOSTICS, ROSOUT) if fl.topics.get(t, ("", 0))[1]]
        for msg in reader.messages(topics=wanted):
            m = decode(msg)
            topic = msg.topic
            if topic == STATE:
                fl.state_raw.append((_stamp(m.header), tuple(m.name), np.asarray(m.position, float)))
            elif topic == APPLIED:
                fl.applied_raw.append((_stamp(m.header), tuple(m.name), np.asarray(m.position, float)))
            elif topic == COMMANDS:
                values = np.asarray(m.position, float) if len(m.position) else None
                fl.commands.append((_stamp(m.header), tuple(m.name), values))
            elif topic in (PLAN, PREDICTED):
                stamp, names, _, rows = trajectory_rows(m)
                (fl.plans if topic == PLAN else fl.predicted)[stamp] = (names, rows)
            elif topic == EPOCH:
                fl.epochs[_stamp(m.header)] = dict(zip(m.name, (float(v) for v in m.position)))
            elif topic == UNCERTAINTY:
                fl.uncertainty.append((_stamp(m.header), dict(zip(m.name, (float(v) for v in m.position)))))
            elif topic == DIAGNOSTICS:
                for st in m.status:
                    values = {kv.key: _value(kv.value) for kv in st.values}
                    fl.status[st.name] = {"level": int.from_bytes(st.level, "little") if isinstance(st.level, bytes)
                                          else int(st.level), "message": st.message, "values": values,
                                          "log_time_ns": msg.log_time_ns}
                    if st.name == PLANNER_STATUS and isinstance(values.get("epoch"), int):
                        fl.epoch_meta[values["epoch"]] = {"method": str(values.get("method", "")),
                                                          "status": str(values.get("status", ""))}
            elif topic == ROSOUT:
                if m.level >= 30:
                    fl.warnings.append((msg.log_time_ns, int(m.level), m.name, m.msg))
                if m.name == "identifier" and (hit := _FIRST_FIT.search(m.msg)):
                    fl.first_fit_samples = int(hit.group(1))
                if m.name == "planner" and (hit := _EPOCH_LOG.match(m.msg)):
                    fl.epoch_meta.setdefault(int(hit.group(1)), {"method": hit.group(2), "status": hit.group(3)})
            elif topic == PLANT_INFO:
                data = yaml.safe_load(m.data)
                info = data if isinstance(data, dict) else info
        fl.truncated = reader.truncated
        fl.problems = list(reader.problems)
    return fl, info


def _matrix(raw: list, names: list[str]) -> tuple[np.ndarray, np.ndarray, int]:
    """(stamps (k,), values (k, len(names)), messages skipped for not carrying every name)."""
    stamps, rows, skipped = [], [], 0
    index_of: dict[tuple, list[int] | None] = {}
    for stamp, msg_names, values in raw:
        idx = index_of.get(msg_names, ())
        if idx == ():
            where = {n: i for i, n in enumerate(msg_names)}
            idx = index_of[msg_names] = [where[n] for n in names] if all(n in where for n in names) else None
        if idx is None or len(values) != len(msg_names):
            skipped += 1
            continue
        stamps.append(stamp)
        rows.append(values[idx])
    if not rows:
        return np.zeros(0, dtype=np.int64), np.zeros((0, len(names))), skipped
    stamps = np.asarray(stamps, dtype=np.int64)
    rows = np.asarray(rows, float)
    order = np.argsort(stamps, kind="stable")
    return stamps[order], rows[order], skipped


def _match(sorted_stamps: np.ndarray, query: np.ndarray, tol_ns: float) -> np.ndarray:
    """Index into ``sorted_stamps`` of the stamp within ``tol_ns`` of each query, -1 if none."""
    query = np.asarray(query, dtype=np.int64)
    if sorted_stamps.size == 0:
        return np.full(query.shape, -1)
    pos = np.clip(np.searchsorted(sorted_stamps, query), 1, sorted_stamps.size - 1) if sorted_stamps.size > 1 \
        else np.zeros(query.shape, dtype=int)
    best = pos.copy()
    if sorted_stamps.size > 1:
        left = pos - 1
        closer = np.abs(sorted_stamps[left] - query) <= np.abs(sorted_stamps[pos] - query)
        best = np.where(closer, left, pos)
    ok = np.abs(sorted_stamps[best] - query) <= tol_ns
    return np.where(ok, best, -1)


# -- the model's predictions -----------------------------------------------------------------------
def one_step_prediction(estimate, X: np.ndarray, U: np.ndarray) -> np.ndarray:
    """x_{t+1} predicted from each measured (x_t, u_t) by ``estimate`` (a session Estimate):
    X (n, k), U (m, k) data units -> (n, k) data units (what ``session.predict`` gives per step)."""
    sc, fit = estimate.scaling, estimate.fit
    return sc.x_data(fit.A @ sc.x(np.asarray(X, float)) + fit.B @ sc.u(np.asarray(U, float)))


def _windows(stamps: np.ndarray, dt_ns: int, starts: list[int], lengths: list[int]) -> list[tuple[int, int]]:
    """(first sample index, samples) of each window: consecutive samples from its start stamp."""
    out = []
    tol = 0.25 * dt_ns
    for start, length in zip(starts, lengths):
        i0 = int(_match(stamps, np.array([start]), tol)[0])
        if i0 < 0:
            continue
        h = 1
        while h < length and i0 + h < stamps.size and abs(stamps[i0 + h] - stamps[i0 + h - 1] - dt_ns) <= tol:
            h += 1
        out.append((i0, h))
    return out


# -- helpers ---------------------------------------------------------------------------------------
def _runs(flag: np.ndarray):
    if flag.size == 0:
        return
    edges = np.flatnonzero(np.diff(flag.astype(np.int8))) + 1
    bounds = np.concatenate([[0], edges, [flag.size]])
    for a, b in zip(bounds[:-1], bounds[1:]):
        yield int(a), int(b), bool(flag[a])


def _two_colour(ax, t: np.ndarray, y: np.ndarray, flag: np.ndarray, step: bool = False, lw: float = 1.0) -> None:
    """y over t, each segment from sample i to i+1 blue or orange as flag[i]."""
    for a, b, designed in _runs(flag):
        stop = min(b + 1, t.size)
        ax.plot(t[a:stop], y[a:stop], color=ORANGE if designed else BLUE, lw=lw,
                drawstyle="steps-post" if step else "default")


def _flag_handles(flag: np.ndarray, initial: str, designed: str, lw: float) -> list:
    """Legend entries for the colours that occur."""
    from matplotlib.lines import Line2D

    out = []
    if not np.all(flag):
        out.append(Line2D([], [], color=BLUE, lw=lw, label=initial))
    if np.any(flag):
        out.append(Line2D([], [], color=ORANGE, lw=lw, label=designed))
    return out


def _epoch_lines(ax, times) -> None:
    if len(times):
        ax.vlines(times, 0, 1, transform=ax.get_xaxis_transform(), colors=GREY, lw=0.6, linestyles="--", zorder=0)


def _vector(value, size: int) -> np.ndarray | None:
    if value is None:
        return None
    arr = np.full(size, float(value)) if np.ndim(value) == 0 else np.asarray(value, float).reshape(-1)
    return arr if arr.size == size else None


def _finite(x) -> float | None:
    try:
        v = float(x)
    except (TypeError, ValueError):
        return None
    return v if math.isfinite(v) else None


def _g(v, digits: int = 4) -> str:
    f = _finite(v)
    return "-" if f is None else f"{f:.{digits}g}"


def _positive(y: np.ndarray) -> np.ndarray:
    y = np.asarray(y, float).copy()
    y[~(y > 0)] = np.nan
    return y


def _message_figure(path: Path, text: str) -> None:
    fig = _figure((7, 2.2))
    ax = fig.add_subplot()
    ax.axis("off")
    ax.text(0.5, 0.5, text, ha="center", va="center", wrap=True)
    _save(fig, path)


def _figure(size):
    from matplotlib.figure import Figure

    return Figure(figsize=size, layout="constrained")


def _save(fig, path: Path) -> None:
    fig.savefig(path, dpi=DPI)


def _label(name: str, unit: str | None) -> str:
    return f"{name} [{unit}]" if unit else name


def _grid(fig, k: int, ncols: int):
    """k axes in a column-major grid sharing x; the bottom one of each column gets tick labels."""
    nrows = math.ceil(k / ncols)
    axes = fig.subplots(nrows, ncols, sharex=True, squeeze=False)
    used = []
    for i in range(nrows * ncols):
        r, c = i % nrows, i // nrows
        ax = axes[r, c]
        if i < k:
            used.append(ax)
            if r == nrows - 1 or i == k - 1:
                ax.tick_params(labelbottom=True)
                ax.set_xlabel("time [s]")
        else:
            ax.set_visible(False)
    return used


# -- the report ------------------------------------------------------------------------------------
def write_report(bag: str | Path, out: str | Path, params: Mapping | None = None) -> dict:
    """Write the figures and ``summary.md`` of the flight in ``bag`` into folder ``out``.

    Returns the summary as plain values: ``files`` (name -> path), ``duration_s``, ``topics``,
    ``truncated``, ``plant``, ``state_names``, ``control_names``, ``dt``, ``epochs`` (one dict per
    epoch), ``solve_times_s``, ``trace_gamma``/``rmse`` and ``final`` (the recomputed estimate),
    ``live_final`` (the identifier's last published figures), ``samples`` (the pairing counters),
    ``rejected_samples``, ``commands_outside_limits``, ``watchdog_takeovers``, ``bridge`` /
    ``planner`` / ``identifier`` (their last diagnostics), ``planned_vs_applied``, ``prediction``,
    ``warnings``, ``params`` (what the identification ran with) and ``notes``.  Raises
    :class:`BagError` for a bag without state messages.
    """
    from .bag.samples import read_samples

    bag, out = Path(bag), Path(out)
    fl, info = _read(bag)
    p: dict[str, Any] = dict(params or {})
    notes: list[str] = []
    if fl.truncated:
        why_torn = f" ({'; '.join(fl.problems)})" if fl.problems else ""
        notes.append("the bag is truncated (the recording was not closed or a chunk is unreadable): "
                     "the report covers what reached the disk" + why_torn)

    # -- signals and grid --------------------------------------------------------------------------
    src = info or {}
    state_names = list(p.get("state_names") or src.get("state_names") or fl.state_raw[0][1])
    applied_names = fl.applied_raw[0][1] if fl.applied_raw else next((c[1] for c in fl.commands), ())
    control_names = list(p.get("control_names") or src.get("control_names") or applied_names)
    stamps_x, Xs, skipped_x = _matrix(fl.state_raw, state_names)
    if stamps_x.size == 0:
        raise BagError(f"{bag}: no {STATE} message carries the states {', '.join(state_names)}")
    dt = _finite(p.get("dt")) or _finite(src.get("dt"))
    if dt is None:
        steps = np.diff(stamps_x)
        dt = float(np.median(steps[steps > 0])) / 1e9 if np.any(steps > 0) else 1.0
        notes.append(f"dt {dt:g} s taken from the state stamps (no plant_info, none in the params)")
    if info is None:
        notes.append(f"no {PLANT_INFO} recorded: states and inputs named from the "
                     + ("params" if p.get("state_names") else "first messages"))
    dt_ns = int(round(dt * 1e9))
    n, m = len(state_names), len(control_names)
    t0 = int(stamps_x[0])

    def tsec(stamps) -> np.ndarray:
        return (np.asarray(stamps, dtype=np.int64) - t0) / 1e9

    stamps_u, Us, skipped_u = _matrix(fl.applied_raw, control_names) if control_names else (
        np.zeros(0, dtype=np.int64), np.zeros((0, 0)), 0)
    for what, skipped in ((STATE, skipped_x), (APPLIED, skipped_u)):
        if skipped:
            notes.append(f"{skipped} messages on {what} lack some of the signals and were left out of the figures")

    # Which samples flew the planner's commands (else: the vehicle's own controller).
    commanded = np.array(sorted(s for s, _, v in fl.commands if v is not None), dtype=np.int64)
    plan_stamps = sorted(fl.plans)
    tol = 0.25 * dt_ns

    def designed(stamps: np.ndarray) -> np.ndarray:
        if fl.topics.get(COMMANDS, ("", 0))[1]:
            return _match(commanded, stamps, tol) >= 0
        return np.asarray(stamps) >= plan_stamps[0] if plan_stamps else np.zeros(len(stamps), bool)

    # -- identification: the identifier's own path -------------------------------------------------
    ident_params = dict(p)
    if ident_params.get("min_samples") is None:
        inferred = fl.first_fit_samples
        how = "the identifier's log"
        if inferred is None and fl.uncertainty:
            first = _finite(fl.uncertainty[0][1].get("samples"))
            inferred = int(round(first)) if first else None
            how = "its first published fit"
        if inferred:
            ident_params["min_samples"] = inferred
            notes.append(f"min_samples {inferred} (it freezes the scaling) taken from {how}; pass params to override")
    names_override = {} if (info or p.get("state_names")) else {"state_names": state_names}
    if not (info or p.get("control_names")):
        names_override["control_names"] = control_names
    if not (info or p.get("dt")):
        ident_params["dt"] = dt
    got, session, est, why = None, None, None, "no input topic"
    if fl.topics.get(APPLIED, ("", 0))[1] and m:
        got = read_samples(bag, ident_params, **names_override)
        session = got.session
        est, why = session.try_estimate()
    else:
        notes.append(f"no {APPLIED} messages: nothing to identify")
    data = session.data() if session is not None else None

    # -- epochs ------------------------------------------------------------------------------------
    starts = sorted(set(plan_stamps) | set(fl.epochs))
    horizon = {s: len(fl.plans[s][1]) for s in plan_stamps}
    default_h = int(p.get("horizon_steps") or (max(horizon.values()) if horizon else round(5.0 / dt)))
    sample_stamps = data["stamps_ns"] if data is not None else np.zeros(0, dtype=np.int64)
    unc_stamps = np.array([s for s, _ in fl.uncertainty], dtype=np.int64)
    unc_tg = np.array([f.get("trace_gamma", np.nan) for _, f in fl.uncertainty], float)
    epochs = []
    for i, s in enumerate(starts):
        fig = fl.epochs.get(s, {})
        number = int(fig["epoch"]) if _finite(fig.get("epoch")) is not None else i
        h = horizon.get(s, default_h)
        end = s + h * dt_ns
        stop = min(end, starts[i + 1]) if i + 1 < len(starts) else end
        flown = int(np.count_nonzero((sample_stamps >= s - tol) & (sample_stamps < stop - tol)))
        achieved = None
        if flown >= h and unc_stamps.size:
            j = _match(unc_stamps, np.array([end - dt_ns]), tol)[0]
            achieved = _finite(unc_tg[j]) if j >= 0 else None
        meta = fl.epoch_meta.get(number, {})
        epochs.append({
            "epoch": number, "start_ns": int(s), "start_s": float((s - t0) / 1e9), "samples_planned": h,
            "samples_flown": flown, "method": meta.get("method", ""), "status": meta.get("status", ""),
            "solve_time_s": _finite(fig.get("solve_time_s")), "iterations": _finite(fig.get("iterations")),
            "trace_gamma_at_launch": _finite(fig.get("trace_gamma")),
            "samples_at_launch": _finite(fig.get("samples")),
            "predicted_trace_gamma": _finite(fig.get("predicted_trace_gamma")),
            "achieved_trace_gamma": achieved, "late_samples": _finite(fig.get("late_samples")),
        })
        if flown < h:
            notes.append(f"epoch {number} (t = {(s - t0) / 1e9:.1f} s) flew {flown} of its {h} planned samples"
                         + (" (the flight ended)" if i == len(starts) - 1 else " (replanned early)"))
    epoch_t = [e["start_s"] for e in epochs]
    if len(epochs) > 1 and any(e["samples_at_launch"] is not None for e in epochs):
        notes.append("each epoch's predicted tr Gamma is the planner's at launch: its plan appended to the "
                     "samples then known (the previous epoch was still flying), so after the first epoch it "
                     "does not include the previous epoch's samples that the achieved value has")

    # -- limits ------------------------------------------------------------------------------------
    merged = {**{k: v for k, v in src.items() if v is not None}, **{k: v for k, v in p.items() if v is not None}}
    u_lo, u_hi = _vector(merged.get("u_min"), m), _vector(merged.get("u_max"), m)
    u_trim = _vector(merged.get("u_trim"), m)
    if merged.get("u_bounds") == "relative_to_trim" and u_trim is not None:
        u_lo = None if u_lo is None else u_lo + u_trim
        u_hi = None if u_hi is None else u_hi + u_trim
    x_lo, x_hi = _vector(p.get("x_min"), n), _vector(p.get("x_max"), n)
    x_trim = _vector(merged.get("x_trim"), n)
    if p.get("x_bounds") == "relative_to_trim":
        x_lo = None if x_lo is None or x_trim is None else x_lo + x_trim
        x_hi = None if x_hi is None or x_trim is None else x_hi + x_trim
    units_x = list(src.get("state_units") or [None] * n)
    units_u = list(src.get("control_units") or [None] * m)

    out.mkdir(parents=True, exist_ok=True)
    files = {name: out / f"{name}.png" for name in FIGURES}

    # -- 1. states and inputs ----------------------------------------------------------------------
    t_x, flag_x = tsec(stamps_x), designed(stamps_x)
    t_u, flag_u = tsec(stamps_u), designed(stamps_u)
    k = n + m
    ncols = 1 if k <= 5 else (2 if k <= 14 else 3)
    fig = _figure((6.2 * ncols, 1.35 * math.ceil(k / ncols) + 1.0))
    axes = _grid(fig, k, ncols)
    for i, ax in enumerate(axes[:n]):
        _two_colour(ax, t_x, Xs[:, i], flag_x)
        for b in (x_lo, x_hi):
            if b is not None and math.isfinite(b[i]):
                ax.axhline(b[i], color="tab:red", lw=0.7, ls=":")
        ax.set_ylabel(_label(state_names[i], units_x[i]), fontsize=8)
    for j, ax in enumerate(axes[n:]):
        if t_u.size:
            t_ext = np.append(t_u, t_u[-1] + dt)
            _two_colour(ax, t_ext, np.append(Us[:, j], Us[-1, j]), np.append(flag_u, flag_u[-1]), step=True)
        for b in (u_lo, u_hi):
            if b is not None and math.isfinite(b[j]):
                ax.axhline(b[j], color="tab:red", lw=0.7, ls=":")
        ax.set_ylabel(_label(control_names[j], units_u[j]) + "\n(input)", fontsize=8)
    for ax in axes:
        _epoch_lines(ax, epoch_t)
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.25)
    from matplotlib.lines import Line2D

    handles = _flag_handles(np.concatenate([flag_x, flag_u]), "initial flight (vehicle's stabiliser, random "
                            "excitation)", "designed inputs (planner)", 1.5)
    if epoch_t:
        handles.append(Line2D([], [], color=GREY, ls="--", lw=0.8, label="epoch start (replanning)"))
    if any(b is not None for b in (x_lo, x_hi, u_lo, u_hi)):
        handles.append(Line2D([], [], color="tab:red", ls=":", label="limits"))
    fig.legend(handles=handles, loc="outside lower center", ncol=len(handles), fontsize=8, frameon=False)
    fig.suptitle(f"{bag.name}: states and applied inputs", fontsize=10)
    _save(fig, files["states_inputs"])

    # -- recomputed uncertainty curve --------------------------------------------------------------
    recomputed = _recompute(session, data, dt_ns) if est is not None else None

    # -- 2. uncertainty ----------------------------------------------------------------------------
    fig = _figure((9.0, 7.6))
    ax_g, ax_r, ax_s = fig.subplots(3, 1, sharex=True, height_ratios=(1.4, 1, 1))
    if fl.uncertainty:
        t_unc = tsec(unc_stamps + dt_ns)
        ax_g.plot(t_unc, _positive(unc_tg), color=BLUE, lw=1.2, label="identifier, live (/input_design/uncertainty)")
        for ax, key in ((ax_r, "rmse"), (ax_s, "sigma2")):
            ax.plot(t_unc, _positive([f.get(key, np.nan) for _, f in fl.uncertainty]), color=BLUE, lw=1.2,
                    label="identifier, live")
    if recomputed is not None:
        t_rc = tsec(recomputed["stamps_ns"])
        ax_g.plot(t_rc, _positive(recomputed["trace_gamma"]), color="k", lw=0.9, ls=(0, (4, 3)),
                  label="recomputed from the bag (read_samples)")
        for ax, key in ((ax_r, "rmse"), (ax_s, "sigma2")):
            ax.plot(t_rc, _positive(recomputed[key]), color="k", lw=0.9, ls=(0, (4, 3)), label="recomputed")
    ends = [(e["start_ns"] + e["samples_planned"] * dt_ns) for e in epochs]
    pred = [(tsec([s])[0], e["predicted_trace_gamma"]) for s, e in zip(ends, epochs) if e["predicted_trace_gamma"]]
    ach = [(tsec([s])[0], e["achieved_trace_gamma"]) for s, e in zip(ends, epochs) if e["achieved_trace_gamma"]]
    for (tp, vp), e in zip(pred, [e for e in epochs if e["predicted_trace_gamma"]]):
        if e["achieved_trace_gamma"]:
            ax_g.plot([tp, tp], [vp, e["achieved_trace_gamma"]], color=ORANGE, lw=0.8, alpha=0.6)
    if pred:
        ax_g.plot(*zip(*pred), "v", color=ORANGE, ms=6, label="predicted by the planner for the epoch's end")
    if ach:
        ax_g.plot(*zip(*ach), "o", mfc="none", color=BLUE, ms=6, label="reached at the epoch's end")
    if not fl.uncertainty and recomputed is None:
        ax_g.text(0.5, 0.5, f"no uncertainty: {why}", transform=ax_g.transAxes, ha="center")
    for ax, label in ((ax_g, "tr Γ"), (ax_r, "parameter RMSE"), (ax_s, "σ² (residual variance)")):
        if ax.lines:
            ax.set_yscale("log")
            ax.legend(fontsize=7, loc="best")
        _epoch_lines(ax, epoch_t)
        ax.set_ylabel(label)
        ax.grid(alpha=0.25, which="both")
    ax_s.set_xlabel("time [s] (at the newest state of the fit)")
    ax_g.set_title(f"{bag.name}: uncertainty of the identified model (normalised units)", fontsize=10)
    _save(fig, files["uncertainty"])

    # -- 3. planned vs flown -----------------------------------------------------------------------
    plan_t, plan_u = _concatenated_plans(fl.plans, control_names, dt_ns)
    pva = _planned_vs_applied(plan_t, plan_u, stamps_u, Us, control_names, tol)
    step_t, step_u = _steps(plan_t, plan_u, dt_ns)
    if m:
        fig = _figure((9.5, 1.7 * m + 1.0))
        axes = fig.subplots(m, 1, sharex=True, squeeze=False)[:, 0]
        for j, ax in enumerate(axes):
            if t_u.size:
                ax.plot(np.append(t_u, t_u[-1] + dt), np.append(Us[:, j], Us[-1, j]), color="k", lw=0.9,
                        drawstyle="steps-post", label="applied (/aircraft/applied_controls)")
            if plan_t.size:
                ax.plot(tsec(step_t), step_u[:, j], color=ORANGE, lw=1.4, ls="--", drawstyle="steps-post",
                        label="planned (/input_design/plan)")
            for b in (u_lo, u_hi):
                if b is not None and math.isfinite(b[j]):
                    ax.axhline(b[j], color="tab:red", lw=0.7, ls=":")
            _epoch_lines(ax, epoch_t)
            ax.set_ylabel(_label(control_names[j], units_u[j]), fontsize=8)
            ax.tick_params(labelsize=7)
            ax.grid(alpha=0.25)
        fig.legend(*axes[0].get_legend_handles_labels(), loc="outside lower center", ncol=2, fontsize=8,
                   frameon=False)
        axes[-1].set_xlabel("time [s]")
        title = f"{bag.name}: planned against applied inputs"
        if not plan_t.size:
            title += " (no plans in the bag)"
        axes[0].set_title(title, fontsize=10)
        _save(fig, files["planned_vs_flown"])
    else:
        _message_figure(files["planned_vs_flown"], "no inputs in the bag")

    # -- 4. prediction -----------------------------------------------------------------------------
    prediction = _prediction(session, est, data, dt_ns, epochs, default_h, state_names)
    if prediction is None:
        _message_figure(files["prediction"], f"no model to predict with: {why}")
    else:
        _prediction_figure(files["prediction"], prediction, state_names, units_x, tsec, epoch_t, bag.name,
                           designed(sample_stamps))

    # -- the summary -------------------------------------------------------------------------------
    counts = dict(got.counts) if got is not None else {}
    bridge = fl.status.get(BRIDGE_STATUS, {}).get("values", {})
    planner = fl.status.get(PLANNER_STATUS, {}).get("values", {})
    identifier = fl.status.get(IDENTIFIER_STATUS, {}).get("values", {})
    final = None
    if est is not None:
        final = {"trace_gamma": float(est.trace_gamma), "trace_cov": float(est.trace_cov), "rmse": float(est.rmse),
                 "sigma2": float(est.sigma2), "samples": float(est.samples), "rank": int(est.rank)}
    live_final = dict(fl.uncertainty[-1][1]) if fl.uncertainty else None
    if final and live_final and _finite(live_final.get("samples")) == final["samples"]:
        rel = abs(final["trace_gamma"] - live_final.get("trace_gamma", np.nan)) / max(final["trace_gamma"], 1e-300)
        if not rel <= 1e-6:
            notes.append(f"the recomputed final tr Gamma {final['trace_gamma']:.6g} differs from the identifier's "
                         f"{live_final.get('trace_gamma', float('nan')):.6g} ({rel:.1%}): the flight's params "
                         "(scaling.offset, forgetting, min_samples) differ from these")
    elif final and live_final:
        notes.append(f"the identifier's last published fit has {_g(live_final.get('samples'))} samples, the bag "
                     f"gives {final['samples']:.0f}")
    if est is not None and "offsets_x" in identifier:
        live_off = np.array([_finite(v) for v in str(identifier["offsets_x"]).split(",")], dtype=float)
        if live_off.size == n and not np.allclose(live_off, est.scaling.x_offset, rtol=1e-5, atol=1e-9):
            notes.append("the identifier's state offsets differ from the recomputed ones: pass the flight's "
                         "scaling.offset")
    if len(fl.uncertainty) > 1:
        (_, f0), (_, f1) = fl.uncertainty[0], fl.uncertainty[-1]
        s0, s1, g0, g1 = (_finite(v) for v in (f0.get("sigma2"), f1.get("sigma2"), f0.get("trace_gamma"),
                                                f1.get("trace_gamma")))
        if s0 and s1 and g0 and g1 and s1 > 2 * s0:
            notes.append(f"σ² grew {s1 / s0:.1f}× over the flight ({s0:.3g} -> {s1:.3g}): the linear model fits the "
                         f"later data worse (the excitation takes the vehicle further from where the scaling was "
                         f"frozen), so tr Γ fell only {g0 / g1:.1f}× although tr (Z Zᵀ)⁻¹ fell "
                         f"{(g0 / s0) / (g1 / s1):.1f}×")
    solve_times = [e["solve_time_s"] for e in epochs if e["solve_time_s"] is not None]
    rejected = sum(int(counts.get(r, 0)) for r in REJECT_REASONS) if counts else None
    for key in ("commands_outside_limits", "watchdog_takeovers", "commands_rejected"):
        if _finite(bridge.get(key)):
            notes.append(f"the vehicle reports {key.replace('_', ' ')}: {bridge[key]}")
    if counts.get("no_input") or counts.get("gaps") or rejected:
        notes.append(f"pairing: {rejected} states/inputs rejected, {counts.get('no_input', 0)} samples without "
                     f"an input, {counts.get('gaps', 0)} gaps")
    if pva["max_abs_difference"] and any(v > 1e-9 for v in pva["max_abs_difference"].values()):
        notes.append("the applied inputs differ from the plans (see planned_vs_flown.png): "
                     + ", ".join(f"{k} up to {v:.3g}" for k, v in pva["max_abs_difference"].items() if v > 1e-9))
    duration = (fl.end_ns - fl.start_ns) / 1e9 if fl.start_ns is not None and fl.end_ns is not None else 0.0
    result = {
        "bag": str(bag), "out": str(out),
        "files": {**{k: str(v) for k, v in files.items()}, "summary": str(out / "summary.md")},
        "duration_s": duration, "flight_s": float((stamps_x[-1] - t0) / 1e9),
        "topics": {name: count for name, (_, count) in fl.topics.items()},
        "truncated": bool(fl.truncated), "problems": list(fl.problems),
        "plant": info, "state_names": state_names, "control_names": control_names, "dt": dt,
        "epochs": epochs, "solve_times_s": solve_times,
        "trace_gamma": final["trace_gamma"] if final else None, "rmse": final["rmse"] if final else None,
        "final": final, "final_error": "" if final else why, "live_final": live_final,
        "samples": counts, "paired_samples": int(sample_stamps.size), "rejected_samples": rejected,
        "commands_outside_limits": bridge.get("commands_outside_limits"),
        "watchdog_takeovers": bridge.get("watchdog_takeovers"),
        "bridge": bridge, "planner": planner, "identifier": identifier,
        "planned_vs_applied": pva, "prediction": _prediction_summary(prediction, state_names),
        "warnings": [{"time_s": (t - (fl.start_ns or 0)) / 1e9, "level": lv, "node": node, "message": text}
                     for t, lv, node, text in fl.warnings],
        "params": {k: v for k, v in ident_params.items()}, "notes": notes,
    }
    (out / "summary.md").write_text(_markdown(result, fl, info, bag, files, t0))
    return result


def _recompute(session, data, dt_ns: int) -> dict | None:
    """tr Gamma and RMSE after every (up to MAX_CHECKPOINTS evenly spaced) sample, by feeding the
    kept samples again, in order, into a fresh session with the same settings."""
    from .session import IdentificationSession

    X, U, Xn, stamps = data["X"], data["U"], data["Xnext"], data["stamps_ns"]
    k = X.shape[1]
    if k == 0:
        return None
    fresh = IdentificationSession(session.settings)
    first = min(session.settings.min_samples, k)
    checkpoints = np.unique(np.linspace(first, k, min(MAX_CHECKPOINTS, k - first + 1)).round().astype(int))
    out = {"stamps_ns": [], "trace_gamma": [], "rmse": [], "sigma2": []}
    done = 0
    for c in checkpoints:
        if c > done:
            fresh.add_block(X[:, done:c], U[:, done:c], Xn[:, done:c], stamps[done:c])
            done = c
        est, _ = fresh.try_estimate()
        if est is not None:
            out["stamps_ns"].append(int(stamps[c - 1]) + dt_ns)
            out["trace_gamma"].append(est.trace_gamma)
            out["rmse"].append(est.rmse)
            out["sigma2"].append(est.sigma2)
    return {key: np.asarray(v) for key, v in out.items()} if out["stamps_ns"] else None


def _concatenated_plans(plans: dict, control_names: list[str], dt_ns: int) -> tuple[np.ndarray, np.ndarray]:
    """The planned samples on their own times (k,) ns and inputs (k, m), each plan cut where the
    next one starts."""
    times, rows = [], []
    starts = sorted(plans)
    for i, s in enumerate(starts):
        names, u = plans[s]
        where = {nm: c for c, nm in enumerate(names)}
        if not u.size or not all(nm in where for nm in control_names):
            continue
        u = u[:, [where[nm] for nm in control_names]]
        t = s + np.arange(u.shape[0], dtype=np.int64) * dt_ns
        if i + 1 < len(starts):
            keep = t < starts[i + 1]
            t, u = t[keep], u[keep]
        times.append(t)
        rows.append(u)
    if not times:
        return np.zeros(0, dtype=np.int64), np.zeros((0, len(control_names)))
    return np.concatenate(times), np.vstack(rows)


def _steps(t: np.ndarray, u: np.ndarray, dt_ns: int) -> tuple[np.ndarray, np.ndarray]:
    """Samples held over their period, for a steps-post line: each run of consecutive samples
    gets its end point, and a NaN row where the next sample does not follow at once."""
    if not t.size:
        return t, u
    times, rows = [], []
    breaks = np.flatnonzero(np.diff(t) != dt_ns) + 1
    for a, b in zip(np.concatenate([[0], breaks]), np.concatenate([breaks, [t.size]])):
        times += [t[a:b], t[b - 1:b] + dt_ns, t[b - 1:b] + dt_ns]
        rows += [u[a:b], u[b - 1:b], np.full((1, u.shape[1]), np.nan)]
    return np.concatenate(times), np.vstack(rows)


def _planned_vs_applied(plan_t, plan_u, stamps_u, Us, control_names, tol) -> dict:
    """Each planned sample against the input applied over it: the largest difference per input,
    and how many planned samples have no applied input (not flown)."""
    idx = _match(stamps_u, plan_t, tol) if plan_t.size else np.zeros(0, dtype=int)
    hit = idx >= 0
    diff = np.abs(plan_u[hit] - Us[idx[hit]]) if np.any(hit) else np.zeros((0, len(control_names)))
    return {"planned_samples": int(plan_t.size), "flown_samples": int(np.count_nonzero(hit)),
            "not_flown": int(np.count_nonzero(~hit)),
            "max_abs_difference": {nm: float(diff[:, j].max()) for j, nm in enumerate(control_names)}
            if diff.size else {}}


def _prediction(session, est, data, dt_ns, epochs, default_h, state_names) -> dict | None:
    """One-step residuals of the final model over every sample, and its open-loop predictions
    over every epoch (over consecutive windows of ``default_h`` samples when there are none)."""
    if est is None or data is None or data["X"].shape[1] == 0:
        return None
    X, U, Xn, stamps = data["X"], data["U"], data["Xnext"], data["stamps_ns"]
    resid = Xn - one_step_prediction(est, X, U)
    measured = np.hstack([X, Xn])
    span = measured.max(axis=1) - measured.min(axis=1)
    span = np.where(span > 0, span, np.nan)
    if epochs:
        starts = [e["start_ns"] for e in epochs]
        lengths = [min(e["samples_planned"], e["samples_flown"]) or e["samples_planned"] for e in epochs]
        kind = "epochs"
    else:
        starts, lengths = [], []
        i = 0
        while i < stamps.size:
            starts.append(int(stamps[i]))
            lengths.append(default_h)
            i += default_h
        kind = f"windows of {default_h} samples (no epochs in the bag)"
    windows = []
    errors = []
    for i0, h in _windows(stamps, dt_ns, starts, lengths):
        pred = session.predict(X[:, i0], U[:, i0:i0 + h].T, estimate=est)  # (h + 1, n)
        meas = np.hstack([X[:, i0:i0 + 1], Xn[:, i0:i0 + h]]).T
        times = stamps[i0] + np.arange(h + 1, dtype=np.int64) * dt_ns
        windows.append({"stamps_ns": times, "predicted": pred, "measured": meas})
        errors.append(pred[1:] - meas[1:])
    err = np.vstack(errors) if errors else np.zeros((0, X.shape[0]))
    one_rms = np.sqrt(np.mean(resid**2, axis=1))
    multi_rms = np.sqrt(np.mean(err**2, axis=0)) if err.size else np.full(X.shape[0], np.nan)
    return {"resid": resid, "resid_stamps_ns": stamps + dt_ns, "span": span, "one_rms": one_rms,
            "multi_rms": multi_rms, "windows": windows, "kind": kind, "multi_steps": int(err.shape[0])}


def _prediction_summary(pr: dict | None, names: list[str]) -> dict | None:
    if pr is None:
        return None

    def named(v):
        return {nm: _finite(x) for nm, x in zip(names, v)}

    return {"one_step_rms": named(pr["one_rms"]), "one_step_rel": named(pr["one_rms"] / pr["span"]),
            "multi_step_rms": named(pr["multi_rms"]), "multi_step_rel": named(pr["multi_rms"] / pr["span"]),
            "range": named(pr["span"]), "windows": len(pr["windows"]), "multi_steps": pr["multi_steps"],
            "window_kind": pr["kind"]}


def _prediction_figure(path, pr, names, units, tsec, epoch_t, title, flag) -> None:

    n = len(names)
    rel = pr["multi_rms"] / pr["span"] if np.any(np.isfinite(pr["multi_rms"])) else pr["one_rms"] / pr["span"]
    if n <= MAX_PREDICTION_STATES:
        shown = list(range(n))
        which = ""
    else:
        order = np.argsort(np.where(np.isfinite(rel), -rel, np.inf), kind="stable")
        shown = sorted(int(i) for i in order[:MAX_PREDICTION_STATES])
        which = f" ({MAX_PREDICTION_STATES} of {n} states: the largest relative multi-step errors)"
    fig = _figure((11.0, 1.55 * len(shown) + 1.1))
    axes = fig.subplots(len(shown), 2, squeeze=False, sharex="col")
    t_res = tsec(pr["resid_stamps_ns"])
    # Every window in one line per series, NaN between windows.
    gap = np.full((1, n), np.nan)
    t_win = np.concatenate([np.append(tsec(w["stamps_ns"]), np.nan) for w in pr["windows"]]) if pr["windows"] else None
    meas_win = np.vstack([np.vstack([w["measured"], gap]) for w in pr["windows"]]) if pr["windows"] else None
    pred_win = np.vstack([np.vstack([w["predicted"], gap]) for w in pr["windows"]]) if pr["windows"] else None
    t_first = np.array([tsec(w["stamps_ns"][:1])[0] for w in pr["windows"]])
    first = np.array([w["predicted"][0] for w in pr["windows"]]).reshape(-1, n)
    for row, i in enumerate(shown):
        ax_e, ax_p = axes[row]
        _two_colour(ax_e, t_res, pr["resid"][i], flag, lw=0.7)
        ax_e.axhline(0.0, color="k", lw=0.5)
        ax_e.set_ylabel(_label(names[i], units[i]), fontsize=8)
        ax_e.text(0.01, 0.92, f"RMS {pr['one_rms'][i]:.3g} ({pr['one_rms'][i] / pr['span'][i]:.2%} of range)",
                  transform=ax_e.transAxes, fontsize=7, va="top", bbox=_BOX)
        _epoch_lines(ax_e, epoch_t)
        if pr["windows"]:
            ax_p.plot(t_win, meas_win[:, i], color="k", lw=0.9, label="measured")
            ax_p.plot(t_win, pred_win[:, i], color=ORANGE, lw=1.1, ls="--",
                      label="final model, open loop from the window's first state")
            ax_p.plot(t_first, first[:, i], "o", color=ORANGE, ms=2.5)
        ax_p.text(0.01, 0.92, f"RMS {pr['multi_rms'][i]:.3g} ({pr['multi_rms'][i] / pr['span'][i]:.2%} of range)",
                  transform=ax_p.transAxes, fontsize=7, va="top", bbox=_BOX)
        _epoch_lines(ax_p, epoch_t)
        for ax in (ax_e, ax_p):
            ax.tick_params(labelsize=7)
            ax.grid(alpha=0.25)
    axes[0, 0].set_title("one-step error x(t+1) - prediction (data units)", fontsize=9)
    axes[0, 1].set_title(f"multi-step prediction over {pr['kind']}", fontsize=9)
    handles = _flag_handles(flag, "one-step error, initial flight", "one-step error, designed inputs", 0.8)
    if pr["windows"]:
        handles += axes[0, 1].get_legend_handles_labels()[0]
    fig.legend(handles=handles, loc="outside lower center", ncol=len(handles), fontsize=8, frameon=False)
    if pr["windows"]:
        lo = tsec(pr["windows"][0]["stamps_ns"][:1])[0]
        hi = tsec(pr["windows"][-1]["stamps_ns"][-1:])[0]
        pad = 0.02 * max(hi - lo, 1e-9)
        axes[0, 1].set_xlim(lo - pad, hi + pad)
    axes[-1, 0].set_xlabel("time [s]")
    axes[-1, 1].set_xlabel("time [s]")
    fig.suptitle(f"{title}: prediction by the final model{which}", fontsize=10)
    _save(fig, path)


# -- Markdown --------------------------------------------------------------------------------------
def _table(header: list[str], rows: list[list[Any]]) -> list[str]:
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    out += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return out + [""]


def _markdown(r: dict, fl: _Flight, info: dict | None, bag: Path, files: dict, t0: int) -> str:
    L = [f"# Flight report: `{bag.name}`", ""]
    L += [f"Bag `{bag}`: {r['duration_s']:.1f} s of log time, {sum(r['topics'].values())} messages on "
          f"{len(r['topics'])} topics; states over {r['flight_s']:.1f} s (header stamps from "
          f"{t0 / 1e9:.9g} s)." + (" **The bag is truncated**: the report covers what reached the disk."
                                   if r["truncated"] else ""), ""]
    L += _table(["topic", "type", "messages"], [[f"`{name}`", f"`{fl.topics[name][0]}`", count]
                                                for name, count in r["topics"].items()])
    L += ["## Plant", ""]
    if info:
        keys = [k for k in ("kind", "aircraft", "mode") if k in info]
        L += ["- " + ", ".join(f"{k}: {info[k]}" for k in keys)] if keys else []
    else:
        L += [f"- no `{PLANT_INFO}` in the bag"]
    L += [f"- states ({len(r['state_names'])}): {', '.join(r['state_names'])}",
          f"- inputs ({len(r['control_names'])}): {', '.join(r['control_names'])}", f"- dt: {r['dt']:g} s"]
    if info:
        for key in ("u_min", "u_max", "delta_max"):
            if info.get(key) is not None:
                L.append(f"- {key}: " + ", ".join(_g(v) for v in np.ravel(info[key])))
    L += [""]
    L += ["## Epochs", ""]
    if r["epochs"]:
        rows = [[e["epoch"], f"{e['start_s']:.2f}", e["method"] or "-", e["status"] or "-", _g(e["solve_time_s"], 3),
                 _g(e["iterations"]), _g(e["trace_gamma_at_launch"]), _g(e["predicted_trace_gamma"]),
                 _g(e["achieved_trace_gamma"]), f"{e['samples_flown']}/{e['samples_planned']}",
                 _g(e["late_samples"])] for e in r["epochs"]]
        L += _table(["epoch", "start [s]", "method", "status", "solve [s]", "iterations", "tr Γ at launch",
                     "predicted tr Γ", "achieved tr Γ", "samples flown", "late samples"], rows)
        st = r["solve_times_s"]
        if st:
            L += [f"Solve time: median {np.median(st):.3g} s, max {max(st):.3g} s over {len(st)} epochs. "
                  "tr Γ in normalised units; predicted = the planner's for the end of the epoch, achieved = "
                  "the identifier's when the epoch's last sample was in.", ""]
    else:
        L += ["No epochs: no planner recorded (`/input_design/plan`, `/input_design/epoch`).", ""]
    L += ["## Identification (final)", ""]
    f, live = r["final"], r["live_final"]
    if f:
        keys = ["trace_gamma", "trace_cov", "rmse", "sigma2", "samples", "rank"]
        rows = [["recomputed from the bag (`read_samples`)", *(_g(f[k], 6) for k in keys)]]
        if live:
            rows.append(["identifier, last published", *(_g(live.get(k), 6) for k in keys)])
        L += _table(["", "tr Γ", "tr Cov", "RMSE", "σ²", "samples", "rank"], rows)
        L += ["σ², tr Γ, tr Cov, RMSE in normalised units (each signal / its range).", ""]
    else:
        L += [f"No model: {r['final_error']}.", ""]
    if r["samples"]:
        L += ["Pairing (`BagSamples.counts`):", ""]
        L += _table(list(r["samples"]), [list(r["samples"].values())])
    for title, values in (("Vehicle (`input_design: sim_bridge` diagnostics)", r["bridge"]),
                          ("Planner (`input_design: planner` diagnostics)", r["planner"])):
        if values:
            L += [f"{title}:", ""]
            L += _table(["key", "value"], [[k, v] for k, v in values.items()])
    pva = r["planned_vs_applied"]
    if pva["planned_samples"]:
        L += [f"Planned samples: {pva['planned_samples']}, flown {pva['flown_samples']}, not flown "
              f"{pva['not_flown']}; largest |planned - applied|: "
              + ", ".join(f"{k} {v:.3g}" for k, v in pva["max_abs_difference"].items()), ""]
    L += ["## Prediction by the final model", ""]
    pr = r["prediction"]
    if pr:
        L += [f"One-step: every paired sample. Multi-step: open loop from the measured state at the start of "
              f"each of {pr['windows']} {pr['window_kind']}, with the applied inputs ({pr['multi_steps']} "
              "predicted states). RMS in data units and relative to each state's range over the flight.", ""]
        rows = [[nm, _g(pr["range"][nm]), _g(pr["one_step_rms"][nm]), _pct(pr["one_step_rel"][nm]),
                 _g(pr["multi_step_rms"][nm]), _pct(pr["multi_step_rel"][nm])] for nm in r["state_names"]]
        L += _table(["state", "range", "one-step RMS", "relative", "multi-step RMS", "relative"], rows)
    else:
        L += [f"No model: {r['final_error']}.", ""]
    if r["warnings"]:
        L += ["## Warnings and errors logged", ""]
        level = {30: "WARN", 40: "ERROR", 50: "FATAL"}
        L += [f"- {w['time_s']:.1f} s {level.get(w['level'], w['level'])} [{w['node']}] {w['message']}"
              for w in r["warnings"][:20]]
        if len(r["warnings"]) > 20:
            L += [f"- ... and {len(r['warnings']) - 20} more"]
        L += [""]
    if r["notes"]:
        L += ["## Notes", ""] + [f"- {note}" for note in r["notes"]] + [""]
    L += ["## Figures", ""]
    captions = {
        "states_inputs": "States and applied inputs: blue = initial flight, orange = designed inputs, "
                         "dashed = epoch starts.",
        "uncertainty": "tr Γ and RMSE over time; triangles = predicted for each epoch's end, circles = reached.",
        "planned_vs_flown": "Planned (dashed) against applied inputs.",
        "prediction": "One-step errors and open-loop predictions of the final model.",
    }
    for name, path in files.items():
        L += [f"![{captions[name]}]({Path(path).name})", "", f"*{captions[name]}*", ""]
    return "\n".join(L)


def _pct(v) -> str:
    f = _finite(v)
    return "-" if f is None else f"{f:.2%}"
