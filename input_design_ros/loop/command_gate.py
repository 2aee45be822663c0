"""What a vehicle does with the commands it receives: validate, hold, watch, limit, count.

The simulator bridge runs every received command through a :class:`CommandGate` (no ROS here,
so it is tested on its own and a real vehicle's adapter can use it too):

- A command names every control once (any order, no unknown names) with finite values and is
  stamped with the sample it is for.  One with empty values is a *release*: the commander lets
  the vehicle's own controller fly.  Commands older than the newest one, stamped further ahead
  than ``max_future_s`` or older than the watchdog are rejected and counted by reason.
- At each sample the newest command is held (zero-order hold).  When it is older than
  ``watchdog_s`` - the commander stopped - the stabiliser takes over (counted once per
  takeover); after a release it flies without counting a takeover.
- Every applied command is checked against the box and the slew limit from the previously
  applied input; one outside is counted (``outside_limits``: the figure a demo must keep at 0)
  and limited before it reaches the plant.
- With ``additive``, a command is a perturbation the vehicle adds to its own controller's
  output; the box and slew limit then apply to the sum (:meth:`CommandGate.limit_sum`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from input_design_ros.design import slew
from input_design_ros.parameters import WATCHDOG_SAMPLES, default

ACCEPTED = "accepted"
RELEASE = "release"
UNKNOWN_NAMES = "unknown_names"
WRONG_SIZE = "wrong_size"
NOT_FINITE = "not_finite"
STALE = "stale"
FUTURE = "future"
OUT_OF_ORDER = "out_of_order"
REJECTIONS = (UNKNOWN_NAMES, WRONG_SIZE, NOT_FINITE, STALE, FUTURE, OUT_OF_ORDER)

# Who flew a sample.
COMMANDED = "commanded"
STABILISER = "stabiliser"


@dataclass
class _Command:
    stamp_ns: int
    u: np.ndarray | None  # None: a release


@dataclass
class CommandGate:
    """control_names (m,); lo, hi (m,) command box; delta (m,) slew limit per sample or None;
    dt [s]; watchdog_s [s] (0: :data:`~input_design_ros.parameters.WATCHDOG_SAMPLES` samples);
    max_future_s [s].  Units: the commands' own; the defaults are the parameter table's."""

    control_names: Sequence[str]
    lo: np.ndarray
    hi: np.ndarray
    delta: np.ndarray | None
    dt: float
    watchdog_s: float = default("watchdog_s")
    max_future_s: float = default("max_future_s")
    additive: bool = False  # commands are perturbations added to the vehicle's controller (limit_sum)
    counts: dict[str, int] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.control_names = tuple(self.control_names)
        self._index = {name: j for j, name in enumerate(self.control_names)}
        self.watchdog_ns = int(round((self.watchdog_s or WATCHDOG_SAMPLES * self.dt) * 1e9))
        for key in ("received", "releases", "applied", "outside_limits", "watchdog_takeovers",
                    "samples_commanded", "samples_stabiliser", "limited_sums", *REJECTIONS):
            self.counts.setdefault(key, 0)
        self._newest: _Command | None = None
        self._commanding = False
        self.last_reason = ""

    @property
    def rejected(self) -> int:
        return sum(self.counts[r] for r in REJECTIONS)

    def offer(self, stamp_ns: int, names: Sequence[str], values: Sequence[float], now_ns: int) -> str:
        """A received command; ``now_ns`` is the stamp of the sample the vehicle is at.
        Returns ACCEPTED, RELEASE or the rejection reason (``last_reason`` says more)."""
        self.counts["received"] += 1
        stamp_ns = int(stamp_ns)
        u = None
        if len(values) > 0:  # what it says first, then when it says it
            unknown = [n for n in names if n not in self._index]
            if unknown:
                return self._reject(UNKNOWN_NAMES, f"unknown control(s) {', '.join(unknown)}; "
                                                   f"controls are {', '.join(self.control_names)}")
            if len(names) != len(values) or len(set(names)) != len(names) or len(names) != len(self.control_names):
                return self._reject(WRONG_SIZE, f"{len(names)} names, {len(values)} values; expected each of "
                                                f"{', '.join(self.control_names)} once")
            u = np.empty(len(self.control_names))
            for name, value in zip(names, values):
                u[self._index[name]] = value
            if not np.all(np.isfinite(u)):
                return self._reject(NOT_FINITE, "NaN/inf value")
        if stamp_ns > now_ns + self.max_future_s * 1e9:
            return self._reject(FUTURE, f"stamped {(stamp_ns - now_ns) / 1e9:.3f} s ahead of the vehicle")
        if now_ns - stamp_ns > self.watchdog_ns:
            return self._reject(STALE, f"{(now_ns - stamp_ns) / 1e9:.3f} s old (watchdog {self.watchdog_ns / 1e9:g} s)")
        if self._newest is not None and stamp_ns < self._newest.stamp_ns:
            return self._reject(OUT_OF_ORDER, "older than the newest command")
        self._newest = _Command(stamp_ns, u)
        if u is None:
            self.counts["releases"] += 1
            return RELEASE
        return ACCEPTED

    def has_reply_for(self, sample_stamp_ns: int) -> bool:
        """Whether a command or release for this sample (or a later one) has arrived."""
        tol = int(0.25 * self.dt * 1e9)
        return self._newest is not None and self._newest.stamp_ns >= sample_stamp_ns - tol

    def select(self, sample_stamp_ns: int, u_prev: np.ndarray | None) -> tuple[np.ndarray | None, str]:
        """What flies the sample starting at ``sample_stamp_ns``: (command (m,), COMMANDED) - held,
        checked and limited against u_prev (m,), the input applied over the previous sample -
        or (None, STABILISER) for the vehicle's own controller."""
        newest = self._newest
        fresh = newest is not None and newest.u is not None and sample_stamp_ns - newest.stamp_ns <= self.watchdog_ns
        if not fresh:
            if self._commanding and (newest is None or newest.u is not None):
                self.counts["watchdog_takeovers"] += 1
            self._commanding = False
            self.counts["samples_stabiliser"] += 1
            return None, STABILISER
        self._commanding = True
        self.counts["samples_commanded"] += 1
        u = newest.u
        if self.additive:  # a perturbation: the limits apply to the sum (limit_sum)
            self.counts["applied"] += 1
            return u.copy(), COMMANDED
        if not slew.within(u, u_prev, self.lo, self.hi, self.delta):
            self.counts["outside_limits"] += 1
            u = slew.limit(u, u_prev, self.lo, self.hi, self.delta)
        self.counts["applied"] += 1
        return u.copy(), COMMANDED

    def limit_sum(self, u: np.ndarray, u_prev: np.ndarray | None) -> np.ndarray:
        """Additive mode: the controller's output plus the perturbation, u (m,), kept in the box and
        slew limit from u_prev (m,); a sum that had to be limited is counted (``limited_sums``)."""
        if slew.within(u, u_prev, self.lo, self.hi, self.delta):
            return np.asarray(u, float)
        self.counts["limited_sums"] += 1
        return slew.limit(u, u_prev, self.lo, self.hi, self.delta)

    def _reject(self, reason: str, text: str) -> str:
        self.counts[reason] += 1
        self.last_reason = f"{reason}: {text}"
        return reason
