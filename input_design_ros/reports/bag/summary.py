"""The report as plain values (what :func:`write_report` returns), with the notes on anything odd."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from input_design_ros.identification.pairing import REJECT_REASONS

from .epochs import _Epochs
from .flight import BRIDGE_STATUS, IDENTIFIER_STATUS, PLANNER_STATUS, _Flight
from .identify import _final, _Identification
from .prediction import _prediction_summary
from .signals import _Signals
from .values import _finite, _g


def _bag_notes(fl: _Flight) -> list[str]:
    if not fl.truncated:
        return []
    why_torn = f" ({'; '.join(fl.problems)})" if fl.problems else ""
    return ["the bag is truncated (the recording was not closed or a chunk is unreadable): "
            "the report covers what reached the disk" + why_torn]


def _model_notes(final: dict | None, live_final: dict | None, est, identifier: dict, n: int,
                 uncertainty: list) -> list[str]:
    """Where the recomputed model and the identifier's published one disagree, and why tr Gamma
    fell less than the data would suggest."""
    notes = []
    if final and live_final and _finite(live_final.get("samples")) == final["samples"]:
        rel = abs(final["trace_gamma"] - live_final.get("trace_gamma", np.nan)) / max(final["trace_gamma"], 1e-300)
        if not rel <= 1e-6:  # also when the identifier published no tr Gamma (NaN)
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
    if len(uncertainty) > 1:
        (_, f0), (_, f1) = uncertainty[0], uncertainty[-1]
        s0, s1, g0, g1 = (_finite(v) for v in (f0.get("sigma2"), f1.get("sigma2"), f0.get("trace_gamma"),
                                                f1.get("trace_gamma")))
        if s0 and s1 and g0 and g1 and s1 > 2 * s0:
            notes.append(f"σ² grew {s1 / s0:.1f}× over the flight ({s0:.3g} -> {s1:.3g}): the linear model fits the "
                         f"later data worse (the excitation takes the vehicle further from where the scaling was "
                         f"frozen), so tr Γ fell only {g0 / g1:.1f}× although tr (Z Zᵀ)⁻¹ fell "
                         f"{(g0 / s0) / (g1 / s1):.1f}×")
    return notes


def _flight_notes(bridge: dict, counts: dict, rejected: int | None, pva: dict) -> list[str]:
    """What the vehicle and the pairing counted, and plans the vehicle did not fly as planned."""
    notes = []
    for key in ("commands_outside_limits", "watchdog_takeovers", "commands_rejected"):
        if _finite(bridge.get(key)):
            notes.append(f"the vehicle reports {key.replace('_', ' ')}: {bridge[key]}")
    if counts.get("no_input") or counts.get("gaps") or rejected:
        notes.append(f"pairing: {rejected} states/inputs rejected, {counts.get('no_input', 0)} samples without "
                     f"an input, {counts.get('gaps', 0)} gaps")
    if pva["max_abs_difference"] and any(v > 1e-9 for v in pva["max_abs_difference"].values()):
        notes.append("the applied inputs differ from the plans (see planned_vs_flown.png): "
                     + ", ".join(f"{k} up to {v:.3g}" for k, v in pva["max_abs_difference"].items() if v > 1e-9))
    return notes


def _result(bag: Path, out: Path, files: dict, fl: _Flight, info: dict | None, sig: _Signals,
            ident: _Identification, epochs: _Epochs, pva: dict, prediction: dict | None) -> dict:
    counts = ident.counts
    bridge = fl.status.get(BRIDGE_STATUS, {}).get("values", {})
    identifier = fl.status.get(IDENTIFIER_STATUS, {}).get("values", {})
    final = _final(ident.est)
    live_final = dict(fl.uncertainty[-1][1]) if fl.uncertainty else None
    solve_times = [e["solve_time_s"] for e in epochs.rows if e["solve_time_s"] is not None]
    rejected = sum(int(counts.get(r, 0)) for r in REJECT_REASONS) if counts else None
    notes = [*_bag_notes(fl), *sig.notes, *ident.notes, *epochs.notes,
             *_model_notes(final, live_final, ident.est, identifier, sig.n, fl.uncertainty),
             *_flight_notes(bridge, counts, rejected, pva)]
    duration = (fl.end_ns - fl.start_ns) / 1e9 if fl.start_ns is not None and fl.end_ns is not None else 0.0
    return {
        "bag": str(bag), "out": str(out),
        "files": {**{k: str(v) for k, v in files.items()}, "summary": str(out / "summary.md")},
        "duration_s": duration, "flight_s": float((sig.stamps_x[-1] - sig.t0) / 1e9),
        "topics": {name: count for name, (_, count) in fl.topics.items()},
        "truncated": bool(fl.truncated), "problems": list(fl.problems),
        "plant": info, "state_names": sig.state_names, "control_names": sig.control_names, "dt": sig.dt,
        "epochs": epochs.rows, "solve_times_s": solve_times,
        "trace_gamma": final["trace_gamma"] if final else None, "rmse": final["rmse"] if final else None,
        "final": final, "final_error": "" if final else ident.why, "live_final": live_final,
        "samples": counts, "paired_samples": int(ident.sample_stamps.size), "rejected_samples": rejected,
        "commands_outside_limits": bridge.get("commands_outside_limits"),
        "watchdog_takeovers": bridge.get("watchdog_takeovers"),
        "bridge": bridge, "planner": fl.status.get(PLANNER_STATUS, {}).get("values", {}), "identifier": identifier,
        "planned_vs_applied": pva, "prediction": _prediction_summary(prediction, sig.state_names),
        "warnings": [{"time_s": (t - (fl.start_ns or 0)) / 1e9, "level": lv, "node": node, "message": text}
                     for t, lv, node, text in fl.warnings],
        "params": {k: v for k, v in ident.params.items()}, "notes": notes,
    }
