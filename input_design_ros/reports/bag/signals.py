"""The flight's signals: which states and inputs, their samples on the header stamps, the sample
period, the units and the limits - from the params, else plant_info, else the first messages."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from input_design_ros.bag import BagError

from .flight import APPLIED, COMMANDS, PLANT_INFO, STATE, _Flight, _match, _matrix
from .values import _finite, _vector


@dataclass(frozen=True)
class _Signals:
    """States Xs (k, n) at stamps_x and applied inputs Us (k, m) at stamps_u (ns, sorted)."""

    state_names: list[str]
    control_names: list[str]
    units_x: list[str | None]
    units_u: list[str | None]
    stamps_x: np.ndarray
    Xs: np.ndarray
    stamps_u: np.ndarray
    Us: np.ndarray
    dt: float
    commanded: np.ndarray | None  # stamps of the planner's commands; None when no command was recorded
    first_plan_ns: int | None
    notes: list[str]

    @property
    def n(self) -> int:
        return len(self.state_names)

    @property
    def m(self) -> int:
        return len(self.control_names)

    @property
    def dt_ns(self) -> int:
        return int(round(self.dt * 1e9))

    @property
    def tol(self) -> float:
        return 0.25 * self.dt_ns

    @property
    def t0(self) -> int:
        return int(self.stamps_x[0])

    def tsec(self, stamps) -> np.ndarray:
        return (np.asarray(stamps, dtype=np.int64) - self.t0) / 1e9

    def designed(self, stamps: np.ndarray) -> np.ndarray:
        """Which samples flew the planner's commands (else: the vehicle's own controller)."""
        if self.commanded is not None:
            return _match(self.commanded, stamps, self.tol) >= 0
        # Without the command topic, the first plan is the best guess at the planner taking over.
        return np.asarray(stamps) >= self.first_plan_ns if self.first_plan_ns is not None \
            else np.zeros(len(stamps), bool)


@dataclass(frozen=True)
class _Limits:
    """Input and state bounds in data units, None where unknown."""

    u_lo: np.ndarray | None
    u_hi: np.ndarray | None
    x_lo: np.ndarray | None
    x_hi: np.ndarray | None

    def known(self) -> bool:
        return any(b is not None for b in (self.x_lo, self.x_hi, self.u_lo, self.u_hi))


def _signals(bag: Path, fl: _Flight, info: dict | None, p: dict) -> _Signals:
    src = info or {}
    notes: list[str] = []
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
    stamps_u, Us, skipped_u = _matrix(fl.applied_raw, control_names) if control_names else (
        np.zeros(0, dtype=np.int64), np.zeros((0, 0)), 0)
    for what, skipped in ((STATE, skipped_x), (APPLIED, skipped_u)):
        if skipped:
            notes.append(f"{skipped} messages on {what} lack some of the signals and were left out of the figures")
    commanded = None
    if fl.topics.get(COMMANDS, ("", 0))[1]:
        commanded = np.array(sorted(s for s, _, v in fl.commands if v is not None), dtype=np.int64)
    return _Signals(
        state_names=state_names, control_names=control_names,
        units_x=list(src.get("state_units") or [None] * len(state_names)),
        units_u=list(src.get("control_units") or [None] * len(control_names)),
        stamps_x=stamps_x, Xs=Xs, stamps_u=stamps_u, Us=Us, dt=dt, commanded=commanded,
        first_plan_ns=min(fl.plans) if fl.plans else None, notes=notes)


def _limits(info: dict | None, p: dict, n: int, m: int) -> _Limits:
    """Input limits from plant_info or the params; state bounds from the params only (plant_info
    has none)."""
    src = info or {}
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
    return _Limits(u_lo=u_lo, u_hi=u_hi, x_lo=x_lo, x_hi=x_hi)
