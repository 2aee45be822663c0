"""The epochs: one row per plan the planner launched, with what was flown of it, and the plans
laid end to end against the inputs the vehicle applied."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .flight import _Flight, _match
from .signals import _Signals
from .values import _finite


@dataclass(frozen=True)
class _Epochs:
    rows: list[dict]  # one per epoch, as the summary gives them
    default_h: int  # samples of a plan: the prediction's window when the bag has no epochs
    notes: list[str]

    @property
    def start_s(self) -> list[float]:
        return [e["start_s"] for e in self.rows]

    def end_ns(self, dt_ns: int) -> list[int]:
        return [e["start_ns"] + e["samples_planned"] * dt_ns for e in self.rows]


def _epochs(fl: _Flight, sig: _Signals, sample_stamps: np.ndarray, p: dict) -> _Epochs:
    plan_stamps = sorted(fl.plans)
    starts = sorted(set(plan_stamps) | set(fl.epochs))
    horizon = {s: len(fl.plans[s][1]) for s in plan_stamps}
    default_h = int(p.get("horizon_steps") or (max(horizon.values()) if horizon else round(5.0 / sig.dt)))
    unc_stamps = np.array([s for s, _ in fl.uncertainty], dtype=np.int64)
    unc_tg = np.array([f.get("trace_gamma", np.nan) for _, f in fl.uncertainty], float)
    rows, notes = [], []
    for i, s in enumerate(starts):
        h = horizon.get(s, default_h)
        next_start = starts[i + 1] if i + 1 < len(starts) else None
        row = _epoch(fl, sig, s, i, h, next_start, sample_stamps, unc_stamps, unc_tg)
        rows.append(row)
        if row["samples_flown"] < h:
            notes.append(f"epoch {row['epoch']} (t = {(s - sig.t0) / 1e9:.1f} s) flew {row['samples_flown']} of "
                         f"its {h} planned samples"
                         + (" (the flight ended)" if next_start is None else " (replanned early)"))
    if len(rows) > 1 and any(e["samples_at_launch"] is not None for e in rows):
        notes.append("each epoch's predicted tr Gamma is the planner's at launch: its plan appended to the "
                     "samples then known (the previous epoch was still flying), so after the first epoch it "
                     "does not include the previous epoch's samples that the achieved value has")
    return _Epochs(rows=rows, default_h=default_h, notes=notes)


def _epoch(fl: _Flight, sig: _Signals, s: int, i: int, h: int, next_start: int | None, sample_stamps: np.ndarray,
           unc_stamps: np.ndarray, unc_tg: np.ndarray) -> dict:
    """The row of the epoch launched at stamp ``s`` (the i-th), planned for ``h`` samples."""
    fig = fl.epochs.get(s, {})
    number = int(fig["epoch"]) if _finite(fig.get("epoch")) is not None else i
    dt_ns, tol = sig.dt_ns, sig.tol
    end = s + h * dt_ns
    stop = min(end, next_start) if next_start is not None else end
    flown = int(np.count_nonzero((sample_stamps >= s - tol) & (sample_stamps < stop - tol)))
    achieved = None
    # Only a fully flown epoch reached the tr Gamma its plan predicted for its end.
    if flown >= h and unc_stamps.size:
        j = _match(unc_stamps, np.array([end - dt_ns]), tol)[0]
        achieved = _finite(unc_tg[j]) if j >= 0 else None
    meta = fl.epoch_meta.get(number, {})
    return {
        "epoch": number, "start_ns": int(s), "start_s": float((s - sig.t0) / 1e9), "samples_planned": h,
        "samples_flown": flown, "method": meta.get("method", ""), "status": meta.get("status", ""),
        "solve_time_s": _finite(fig.get("solve_time_s")), "iterations": _finite(fig.get("iterations")),
        "trace_gamma_at_launch": _finite(fig.get("trace_gamma")),
        "samples_at_launch": _finite(fig.get("samples")),
        "predicted_trace_gamma": _finite(fig.get("predicted_trace_gamma")),
        "achieved_trace_gamma": achieved, "late_samples": _finite(fig.get("late_samples")),
    }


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
