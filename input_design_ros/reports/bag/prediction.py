"""The final model's predictions: one step from each measured sample, and open loop over each
epoch from its measured first state with the applied inputs."""

from __future__ import annotations

import numpy as np

from .flight import _match
from .values import _finite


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


def _window_plan(stamps: np.ndarray, epochs: list[dict], default_h: int) -> tuple[list[int], list[int], str]:
    """(start stamps, lengths, what they are) of the windows to predict over: the epochs, else
    consecutive windows of ``default_h`` samples."""
    if epochs:
        starts = [e["start_ns"] for e in epochs]
        # An epoch cut short (replanned early, or the flight ended) is predicted over what was flown.
        lengths = [min(e["samples_planned"], e["samples_flown"]) or e["samples_planned"] for e in epochs]
        return starts, lengths, "epochs"
    starts, lengths = [], []
    i = 0
    while i < stamps.size:
        starts.append(int(stamps[i]))
        lengths.append(default_h)
        i += default_h
    return starts, lengths, f"windows of {default_h} samples (no epochs in the bag)"


def _prediction(session, est, data, dt_ns, epochs, default_h) -> dict | None:
    """One-step residuals of the final model over every sample, and its open-loop predictions
    over every epoch (over consecutive windows of ``default_h`` samples when there are none)."""
    if est is None or data is None or data["X"].shape[1] == 0:
        return None
    X, U, Xn, stamps = data["X"], data["U"], data["Xnext"], data["stamps_ns"]
    resid = Xn - one_step_prediction(est, X, U)
    measured = np.hstack([X, Xn])
    span = measured.max(axis=1) - measured.min(axis=1)
    span = np.where(span > 0, span, np.nan)
    starts, lengths, kind = _window_plan(stamps, epochs, default_h)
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
