"""The runtime flight envelope: limits on the *measured* state, checked at every sample.

The plan's state bounds (``x_min``/``x_max``, tightened by beta sigma) hold only for the model's
prediction.  This envelope watches what the vehicle actually does: each state against an
absolute lower/upper limit (data units; ``+-inf`` none) and against a rate limit (the change
between two samples over dt, data units per second).  The planner node and the batch flight
loop abort excitation on a breach (:mod:`input_design_ros.loop.supervisor`); the vehicle side
(:mod:`input_design_ros.loop.vehicle`) keeps its own copy, as a vehicle would.

Re-arming needs hysteresis, or a state sitting on its limit would toggle excitation every
sample: :meth:`FlightEnvelope.inside_band` asks whether every state is within ``band`` (a share)
of its limits, measured from the centre (trim when it lies inside the limits, else the limits'
midpoint), and every rate within ``band`` of its limit.

The predictive check (:meth:`FlightEnvelope.predicted_breach`) takes predicted states (T, n) and
their standard deviations (T, n) and reports the first step whose ``x +- beta sigma`` leaves the
limits.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

ABSOLUTE = "absolute"
RATE = "rate"


@dataclass(frozen=True)
class Breach:
    """One state outside the envelope: ``kind`` ABSOLUTE (value, limit in data units) or RATE
    (value, limit in data units per second); ``step`` > 0 for a predicted breach that many
    samples ahead (0: measured)."""

    state: str
    kind: str
    value: float
    limit: float
    stamp_ns: int
    step: int = 0

    def text(self) -> str:
        what = "rate of " if self.kind == RATE else ""
        when = f" predicted {self.step} samples ahead" if self.step else ""
        return f"{what}{self.state} = {self.value:.4g} beyond its limit {self.limit:.4g}{when}"


@dataclass(frozen=True)
class FlightEnvelope:
    """names (n,); lo, hi (n,) absolute limits, data units (+-inf: none); rate (n,) largest
    |dx/dt| in data units per second (inf: none); centre (n,) what the hysteresis band is measured
    from; band in (0, 1]."""

    names: tuple[str, ...]
    lo: np.ndarray
    hi: np.ndarray
    rate: np.ndarray
    centre: np.ndarray
    band: float = 0.8

    @classmethod
    def build(cls, names: Sequence[str], lo=None, hi=None, rate=None, x_trim=None, band: float = 0.8
              ) -> FlightEnvelope | None:
        """From optional (n,) arrays; None when nothing is limited.  ``x_trim`` (n,) is the centre
        of the band where it lies within the limits."""
        n = len(names)
        lo = np.full(n, -np.inf) if lo is None else np.asarray(lo, float).reshape(-1)
        hi = np.full(n, np.inf) if hi is None else np.asarray(hi, float).reshape(-1)
        rate = np.full(n, np.inf) if rate is None else np.abs(np.asarray(rate, float).reshape(-1))
        for label, arr in (("lower limits", lo), ("upper limits", hi), ("rate limits", rate)):
            if arr.size != n:
                raise ValueError(f"envelope: {arr.size} {label} for {n} states")
            if np.any(np.isnan(arr)):
                raise ValueError(f"envelope: {label} hold NaN")
        if np.any(lo >= hi):
            bad = [names[i] for i in np.flatnonzero(lo >= hi)]
            raise ValueError(f"envelope: lower limit not below the upper one for {', '.join(bad)}")
        if not 0.0 < band <= 1.0:
            raise ValueError(f"envelope: rearm band must be in (0, 1], got {band}")
        if np.all(np.isinf(lo)) and np.all(np.isinf(hi)) and np.all(np.isinf(rate)):
            return None
        both = np.isfinite(lo) & np.isfinite(hi)
        mid = np.where(np.isfinite(lo), lo, np.where(np.isfinite(hi), hi, 0.0))
        mid[both] = 0.5 * (lo[both] + hi[both])
        centre = mid
        if x_trim is not None:
            trim = np.asarray(x_trim, float).reshape(-1)
            centre = np.where((trim > lo) & (trim < hi), trim, mid)
        return cls(tuple(names), lo, hi, rate, centre, float(band))

    # -- measured ------------------------------------------------------------------------------
    def breaches(self, x: np.ndarray, x_prev: np.ndarray | None, dt: float, stamp_ns: int) -> list[Breach]:
        """Every limit the measured state x (n,) breaks (and its rate from x_prev (n,) over dt s).
        A NaN state is a breach of every limit it has: a vehicle that cannot measure is outside."""
        x = np.asarray(x, float).reshape(-1)
        out = []
        for i in np.flatnonzero(~((x >= self.lo) & (x <= self.hi))):
            limit = self.hi[i] if not x[i] < self.lo[i] else self.lo[i]
            if np.isfinite(limit) or np.isnan(x[i]):
                out.append(Breach(self.names[i], ABSOLUTE, float(x[i]), float(limit), int(stamp_ns)))
        if x_prev is not None and dt > 0:
            r = (x - np.asarray(x_prev, float).reshape(-1)) / dt
            for i in np.flatnonzero(~(np.abs(r) <= self.rate)):
                out.append(Breach(self.names[i], RATE, float(r[i]), float(np.copysign(self.rate[i], r[i])),
                                  int(stamp_ns)))
        return out

    def inside_band(self, x: np.ndarray, x_prev: np.ndarray | None, dt: float) -> bool:
        """Whether x (n,) lies within ``band`` of every limit (and its rate within ``band`` of
        every rate limit): the re-arm condition."""
        x = np.asarray(x, float).reshape(-1)
        lo = self.centre + self.band * (self.lo - self.centre)
        hi = self.centre + self.band * (self.hi - self.centre)
        if not np.all((x >= lo) & (x <= hi)):
            return False
        if x_prev is not None and dt > 0:
            r = (x - np.asarray(x_prev, float).reshape(-1)) / dt
            return bool(np.all(np.abs(r) <= self.band * self.rate))
        return True

    # -- predicted -----------------------------------------------------------------------------
    def predicted_breach(self, X: np.ndarray, sigma: np.ndarray, beta: float, stamp_ns: int,
                         first_step: int = 1) -> Breach | None:
        """The first predicted breach among states X (T, n), std sigma (T, n) (data units):
        row t is ``first_step + t`` samples ahead.  Rates are not predicted (the measured check
        catches them a sample later)."""
        X = np.asarray(X, float)
        margin = beta * np.asarray(sigma, float)
        low = X - margin < self.lo
        high = X + margin > self.hi
        bad = low | high | ~np.isfinite(X)
        if not bad.any():
            return None
        t, i = np.argwhere(bad)[0]
        limit = self.lo[i] if low[t, i] else self.hi[i]
        edge = X[t, i] - margin[t, i] if low[t, i] else X[t, i] + margin[t, i]
        return Breach(self.names[i], ABSOLUTE, float(edge), float(limit), int(stamp_ns), int(first_step + t))
