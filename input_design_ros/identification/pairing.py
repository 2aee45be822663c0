"""The pairing rule: stamped states and inputs -> samples ``(x_t, u_t) -> x_{t+1}``.

One function of the stamps alone, so the identifier node, the planner node and the bag path
(which replays the recorded messages through the same :class:`SamplePairer`) pair the same
messages the same way.  Stamps are integer nanoseconds.

The rule, on the design-rate grid of period ``dt`` with tolerance ``tol * dt``:

1. **States.**  A state is accepted when its stamp is later than the last accepted one.  It
   continues the chain when it lies one period after it (within the tolerance); later than
   that is a *gap* (the chain restarts: no sample spans a gap); earlier than that is *off the
   grid* (rejected).  An equal stamp is a *duplicate*, an earlier one *out of order* (both
   rejected) - except a jump back of more than ``reset_after_s``, which is a new stream (a
   restarted simulator or bag): the chain restarts and the jump is counted.  Stamps further in
   the future than ``max_future_s`` of the caller's clock, NaN/inf values and wrong sizes are
   rejected too.
2. **Inputs.**  ``u_t`` is the input message stamped within the tolerance of the state's stamp
   ``s_t``: the command (or measured actuator position) held from that sample to the next.  A
   second input in the same window is a duplicate.  Inputs must be published at the sample rate
   and stamped with the sample they start at; the bridge and the planner do.
3. **Samples.**  ``(x_t, u_t, x_{t+1})`` is emitted as soon as all three are in.  When no input
   lies in ``s_t``'s window - an input stamped after the window has arrived, or ``max_pending``
   later states have - sample t is dropped (*no input*), never paired with a neighbour's input.

Every accepted state is *settled* exactly once, in stamp order: when its sample completes,
when it is dropped for want of an input, or at once when it starts a chain.  The planner acts
on settled states (it then knows ``u_{t-1}``); the identifier on the samples.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

# Reasons a message is rejected; the counters carry these names.
DUPLICATE = "duplicate"
OUT_OF_ORDER = "out_of_order"
OFF_GRID = "off_grid"
FUTURE = "future"
MALFORMED = "malformed"
NO_INPUT = "no_input"
# Not the pairer's own: a message whose names or lengths do not cover the configured signals
# (counted by whoever calls select()).
NAME_MISMATCH = "name_mismatch"
REJECT_REASONS = (DUPLICATE, OUT_OF_ORDER, OFF_GRID, FUTURE, MALFORMED)


class SignalMismatch(ValueError):
    """A message's names do not cover the configured signals; the message names the missing ones."""


def select(names: Sequence[str], values: Sequence[float], wanted: Sequence[str]) -> np.ndarray:
    """The values of ``wanted`` (in that order) from a named message (``names`` (k,), ``values`` (k,)).

    Extra names are ignored, so a vehicle may publish more than is identified.  Raises
    :class:`SignalMismatch` for missing names, repeated names or unequal lengths.  ``names``
    None: an unnamed vector already in ``wanted``'s order (a field), taken when its size matches.
    """
    if names is None:
        values = np.asarray(values, dtype=float).reshape(-1)
        if values.size != len(wanted):
            raise SignalMismatch(f"{values.size} values for {len(wanted)} signals")
        return values
    if len(names) != len(values):
        raise SignalMismatch(f"{len(names)} names but {len(values)} values")
    index = {}
    for i, name in enumerate(names):
        if name in index:
            raise SignalMismatch(f"name '{name}' appears twice")
        index[name] = i
    missing = [w for w in wanted if w not in index]
    if missing:
        raise SignalMismatch(f"missing {_few(missing)} (message has {_few(names) or 'no names'})")
    return np.array([values[index[w]] for w in wanted], dtype=float)


def _few(names: Sequence[str], shown: int = 8) -> str:
    """Names for a message: a field has tens of thousands."""
    if len(names) <= shown:
        return ", ".join(names)
    return f"{', '.join(names[:shown])} ... ({len(names)} names)"


@dataclass(frozen=True)
class Sample:
    """One identification sample in data units: x (n,) at ``stamp_ns``, u (m,) held to the next
    state, x_next (n,) one period later."""

    stamp_ns: int
    x: np.ndarray
    u: np.ndarray
    x_next: np.ndarray


@dataclass(frozen=True)
class Settled:
    """A state the planner may act on: x (n,) at ``stamp_ns``; ``u_prev`` (m,) the input held over
    the period that ended at it (None at a chain start or when it never came); ``sample`` the
    sample that period completed (None likewise)."""

    stamp_ns: int
    x: np.ndarray
    u_prev: np.ndarray | None
    sample: Sample | None


@dataclass
class _Pending:
    stamp_ns: int
    x: np.ndarray
    next_stamp: int | None = None
    x_next: np.ndarray | None = None


@dataclass
class SamplePairer:
    """Pairs stamped states (n values) and inputs (m values) by the rule in the module docstring.

    ``add_state`` and ``add_input`` return what became complete, in stamp order: a list of
    :class:`Settled` (each carrying its :class:`Sample` when one completed).  ``counts`` holds
    accepted states/inputs, samples, gaps, jumps and one counter per rejection reason.
    """

    dt: float
    n: int
    m: int
    tolerance: float = 0.25
    max_pending: int = 10
    max_future_s: float | None = None
    reset_after_s: float = 1.0
    counts: dict[str, int] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not self.dt > 0:
            raise ValueError(f"dt must be positive, got {self.dt}")
        self._period = int(round(self.dt * 1e9))
        self._tol = int(round(self.tolerance * self._period))
        for key in ("states", "inputs", "samples", "gaps", "time_jumps", NO_INPUT, *REJECT_REASONS):
            self.counts.setdefault(key, 0)
        self._clear()

    def _clear(self) -> None:
        self._last_state: int | None = None
        self._last_input: int | None = None
        self._pending: deque[_Pending] = deque()  # accepted states not yet settled, oldest first
        self._inputs: deque[tuple[int, np.ndarray]] = deque()

    def reset(self) -> None:
        """Forget pending messages (not the counters): the next state starts a chain."""
        self._clear()

    @property
    def last_state_stamp(self) -> int | None:
        return self._last_state

    def rejected(self) -> int:
        return sum(self.counts[r] for r in REJECT_REASONS)

    # -- states --------------------------------------------------------------------------
    def add_state(self, stamp_ns: int, x: np.ndarray, now_ns: int | None = None) -> list[Settled] | str:
        """Offer a state (n,) stamped ``stamp_ns``; ``now_ns`` is the caller's clock (None: no
        future check).  Returns what settled, or the rejection reason (a string)."""
        stamp_ns = int(stamp_ns)
        x = np.asarray(x, dtype=float).reshape(-1)
        if x.size != self.n or not np.all(np.isfinite(x)):
            return self._reject(MALFORMED)
        if now_ns is not None and self.max_future_s is not None and stamp_ns > now_ns + self.max_future_s * 1e9:
            return self._reject(FUTURE)
        last = self._last_state
        if last is not None and stamp_ns <= last:
            if last - stamp_ns > self.reset_after_s * 1e9:
                self.counts["time_jumps"] += 1
                out = self._flush_all()
                self._clear()
                return out + self._accept_state(stamp_ns, x, chained=False)
            return self._reject(DUPLICATE if stamp_ns == last else OUT_OF_ORDER)
        if last is None:
            return self._accept_state(stamp_ns, x, chained=False)
        step = stamp_ns - last
        if step < self._period - self._tol:
            return self._reject(OFF_GRID)
        if step > self._period + self._tol:
            self.counts["gaps"] += 1
            return self._flush_all() + self._accept_state(stamp_ns, x, chained=False)
        return self._accept_state(stamp_ns, x, chained=True)

    def _accept_state(self, stamp_ns: int, x: np.ndarray, chained: bool) -> list[Settled]:
        self.counts["states"] += 1
        self._last_state = stamp_ns
        out: list[Settled] = []
        if chained and self._pending and self._pending[-1].next_stamp is None:
            prev = self._pending[-1]
            prev.next_stamp, prev.x_next = stamp_ns, x
        self._pending.append(_Pending(stamp_ns, x))
        if not chained:
            # A chain start settles at once: nothing before it can be paired with it.
            out.append(self._settle_head_start())
        out += self._resolve()
        while len(self._pending) > self.max_pending + 1:
            out += self._drop_head()
        return out

    def _settle_head_start(self) -> Settled:
        p = self._pending[-1]
        return Settled(p.stamp_ns, p.x, None, None)

    # -- inputs ---------------------------------------------------------------------------
    def add_input(self, stamp_ns: int, u: np.ndarray, now_ns: int | None = None) -> list[Settled] | str:
        """Offer an input (m,) stamped with the sample it starts at.  Returns what settled, or
        the rejection reason."""
        stamp_ns = int(stamp_ns)
        u = np.asarray(u, dtype=float).reshape(-1)
        if u.size != self.m or not np.all(np.isfinite(u)):
            return self._reject(MALFORMED)
        if now_ns is not None and self.max_future_s is not None and stamp_ns > now_ns + self.max_future_s * 1e9:
            return self._reject(FUTURE)
        last = self._last_input
        if last is not None:
            if stamp_ns < last and last - stamp_ns > self.reset_after_s * 1e9:
                self._inputs.clear()  # a new stream; its states restart the chain themselves
            elif stamp_ns <= last:
                return self._reject(DUPLICATE if stamp_ns == last else OUT_OF_ORDER)
            elif stamp_ns - last < self._period - 2 * self._tol:
                return self._reject(DUPLICATE)  # a second input for the same grid point
        self.counts["inputs"] += 1
        self._last_input = stamp_ns
        self._inputs.append((stamp_ns, u))
        return self._resolve()

    # -- matching ---------------------------------------------------------------------------
    def _input_for(self, stamp_ns: int) -> tuple[np.ndarray | None, bool]:
        """(input in the window of stamp_ns or None, whether that answer is final)."""
        lo, hi = stamp_ns - self._tol, stamp_ns + self._tol
        while self._inputs and self._inputs[0][0] < lo:
            self._inputs.popleft()  # older than every pending window: never needed again
        if self._inputs and self._inputs[0][0] <= hi:
            return self._inputs[0][1], True
        return None, bool(self._inputs)  # an input after the window: none will come for it

    def _resolve(self) -> list[Settled]:
        out: list[Settled] = []
        while self._pending and self._pending[0].next_stamp is not None:
            head = self._pending[0]
            u, final = self._input_for(head.stamp_ns)
            if u is None and not final:
                break
            self._pending.popleft()
            if u is None:
                self.counts[NO_INPUT] += 1
                out.append(Settled(head.next_stamp, head.x_next, None, None))
                continue
            sample = Sample(head.stamp_ns, head.x, u, head.x_next)
            self.counts["samples"] += 1
            out.append(Settled(head.next_stamp, head.x_next, u, sample))
        return out

    def _drop_head(self) -> list[Settled]:
        head = self._pending.popleft()
        if head.next_stamp is None:
            return []
        self.counts[NO_INPUT] += 1
        return [Settled(head.next_stamp, head.x_next, None, None)]

    def _flush_all(self) -> list[Settled]:
        """Before a gap: settle what can be settled, drop the rest (their inputs never came)."""
        out = self._resolve()
        while self._pending:
            out += self._drop_head()
        return out

    def _reject(self, reason: str) -> str:
        self.counts[reason] += 1
        return reason


class SampleFeed:
    """Named, stamped messages into a session: :func:`select` the configured signals, pair
    them, add every completed sample.  The nodes and the bag path feed the same object, so a
    message is used, or rejected for the same reason, on both.

    ``session`` is an :class:`~input_design_ros.loop.session.IdentificationSession` (anything with
    ``settings.state_names``/``control_names`` and ``add(x, u, x_next, stamp_ns)``).
    """

    def __init__(self, session, pairer: SamplePairer):
        self.session = session
        self.pairer = pairer
        self.pairer.counts.setdefault(NAME_MISMATCH, 0)
        self.last_mismatch = ""

    @property
    def counts(self) -> dict[str, int]:
        return self.pairer.counts

    def rejected(self) -> int:
        return self.pairer.rejected() + self.pairer.counts[NAME_MISMATCH]

    def state(self, stamp_ns: int, names, values, now_ns: int | None = None) -> list[Settled] | str:
        """A state message; what settled, or the rejection reason."""
        return self._offer(self.pairer.add_state, self.session.settings.state_names, stamp_ns, names, values, now_ns)

    def input(self, stamp_ns: int, names, values, now_ns: int | None = None) -> list[Settled] | str:
        """An input message (held from the sample it is stamped with); what settled, or why not."""
        return self._offer(self.pairer.add_input, self.session.settings.control_names, stamp_ns, names, values,
                           now_ns)

    def _offer(self, add, wanted, stamp_ns, names, values, now_ns):
        try:
            picked = select(names, values, wanted)
        except SignalMismatch as exc:
            self.pairer.counts[NAME_MISMATCH] += 1
            self.last_mismatch = str(exc)
            return NAME_MISMATCH
        result = add(stamp_ns, picked, now_ns)
        if not isinstance(result, str):
            for settled in result:
                if settled.sample is not None:
                    s = settled.sample
                    self.session.add(s.x, s.u, s.x_next, s.stamp_ns)
        return result
