"""When the model is good enough: stop rules, and how much flight time reaching them will take.

Targets (any one met stops the excitation):

- ``trace_gamma``: tr Gamma (normalised units) at or below the target;
- ``rel_std``: every watched entry of [A B] has a standard deviation at or below this share of
  its magnitude.  Gamma (d, d) is the covariance of each row of [A B] in normalised units, so
  entry (i, j) has variance ``Gamma[j, j]``; the ratio sd / |value| is the same in data units (a
  per-signal scaling multiplies both by s_i / s_j);
- ``time_s``: a flight-time limit.

**Time to target.**  Each information target is turned into a progress ratio ``r`` that is 1
when met and inversely proportional to the information gathered (tr Gamma ~ sigma^2 / info,
and a relative variance likewise): ``r = tr Gamma / target`` and ``r = max (rel sd / target)^2``.
So ``1 / r`` grows linearly with the information, and at the rate the current excitation adds
it: a line is fitted to ``1 / r`` against the sample count N over the last :data:`HISTORY`
epochs, and the samples still needed are where it reaches 1 (with one epoch seen, or a line
that does not rise: ``N (r - 1)``, as if every sample so far had been as informative).  Times
dt that is the flight time left.  The smallest estimate over the set targets is reported (the
time limit bounds it).
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

TRACE_GAMMA = "trace_gamma"
REL_STD = "rel_std"
TIME_LIMIT = "time_limit"

HISTORY = 4  # epochs the rate of information is fitted over: recent enough to follow the excitation

_ENTRY = re.compile(r"^\s*([AB])\s*\[\s*([^,\]]+?)\s*,\s*([^\]]+?)\s*\]\s*$")


def entry_mask(entries: Sequence[str], state_names: Sequence[str], control_names: Sequence[str]) -> np.ndarray:
    """Boolean mask (n, n + m) over [A B] for entries like ``B[*,elevator]`` or ``A[q,alpha]``;
    empty: every entry of B.  Unknown names raise ValueError naming the choices."""
    n, m = len(state_names), len(control_names)
    mask = np.zeros((n, n + m), bool)
    if not entries:
        mask[:, n:] = True
        return mask
    for text in entries:
        match = _ENTRY.match(str(text))
        if match is None:
            raise ValueError(f"stop.entries: {text!r} is not A[state,state] or B[state,control] (* for all)")
        which, row, col = match.groups()
        cols = list(state_names) if which == "A" else list(control_names)
        rows_i = range(n) if row == "*" else [_index(state_names, row, "state")]
        cols_j = range(len(cols)) if col == "*" else [_index(cols, col, "state" if which == "A" else "control")]
        offset = 0 if which == "A" else n
        for i in rows_i:
            for j in cols_j:
                mask[i, offset + j] = True
    return mask


def _index(names: Sequence[str], name: str, what: str) -> int:
    if name not in names:
        raise ValueError(f"stop.entries: unknown {what} {name!r}; {what}s are {', '.join(names)}")
    return list(names).index(name)


def relative_std(theta: np.ndarray, gamma: np.ndarray) -> np.ndarray:
    """sd / |value| (n, d) of every entry of theta = [A B] (n, d) with row covariance gamma (d, d)
    (inf where the value is 0)."""
    sd = np.sqrt(np.clip(np.diag(gamma), 0.0, None))[None, :]
    with np.errstate(divide="ignore", invalid="ignore"):
        out = sd / np.abs(theta)
    return np.where(np.isnan(out), np.inf, out)


@dataclass(frozen=True)
class StopTargets:
    """trace_gamma (normalised; 0 off), rel_std (share; 0 off) over ``mask`` (n, n + m), time_s
    [s] of flight (0 off)."""

    trace_gamma: float = 0.0
    rel_std: float = 0.0
    mask: np.ndarray | None = None
    time_s: float = 0.0

    @property
    def any(self) -> bool:
        return bool(self.trace_gamma > 0 or self.rel_std > 0 or self.time_s > 0)


@dataclass
class StopRule:
    """Evaluates the targets on a fit (call :meth:`check` at every epoch) and keeps the history
    the time-to-target estimate needs."""

    targets: StopTargets
    dt: float
    history: dict[str, list[tuple[float, float]]] = field(default_factory=dict)  # target -> [(N, r)]

    def ratios(self, fit) -> dict[str, float]:
        """Progress ratio per information target (<= 1: met) of a LeastSquaresFit (normalised)."""
        out = {}
        if self.targets.trace_gamma > 0:
            out[TRACE_GAMMA] = fit.trace_gamma / self.targets.trace_gamma
        if self.targets.rel_std > 0:
            rel = relative_std(fit.theta, fit.gamma)
            mask = self.targets.mask if self.targets.mask is not None else np.s_[:, fit.n:]
            out[REL_STD] = float(np.max(rel[mask]) / self.targets.rel_std) ** 2
        return out

    def check(self, fit, samples: float, flight_time_s: float) -> tuple[str | None, float, dict[str, float]]:
        """(the target met or None, the estimated flight time left to the nearest target [s] - 0
        when met, nan without information targets - and the ratios)."""
        ratios = self.ratios(fit)
        left = []
        for name, r in ratios.items():
            if not math.isfinite(r):
                continue
            hist = self.history.setdefault(name, [])
            hist.append((float(samples), float(r)))
            del hist[:-HISTORY]
            if r <= 1.0:
                return name, 0.0, ratios
            left.append(self._samples_left(hist) * self.dt)
        if self.targets.time_s > 0:
            remaining = self.targets.time_s - flight_time_s
            if remaining <= 0:
                return TIME_LIMIT, 0.0, ratios
            left = [min(v, remaining) for v in left] or [remaining]
        return None, (min(left) if left else math.nan), ratios

    @staticmethod
    def _samples_left(hist: list[tuple[float, float]]) -> float:
        N, r = hist[-1]
        pts = [(a, 1.0 / b) for a, b in hist if b > 0 and math.isfinite(b)]
        if len(pts) >= 2 and len({a for a, _ in pts}) >= 2:
            slope, offset = np.polyfit([a for a, _ in pts], [f for _, f in pts], 1)
            if slope > 0:
                return max(0.0, (1.0 - offset) / slope - N)
        return max(N, 1.0) * (r - 1.0)
