"""Algorithm 1 online: epochs of planned inputs streamed one command per sample, with no gap.

:class:`EpochStreamer` is the planner node's logic without ROS.  The node feeds it every
settled state (:class:`~input_design_ros.identification.pairing.Settled`, after adding the completed sample to
the session) and publishes what it answers; solves run elsewhere (the node's worker thread)
and come back through :meth:`EpochStreamer.on_solved`.  Call both from one thread.

The schedule, epoch e lasting ``H = horizon_steps`` samples:

- *Arming.*  When excitation is enabled and the session has a model, the first plan is solved
  from the measured state and the input applied over the last sample.  Meanwhile that input is
  held (real time) or the answer waits for the solve (lockstep: the bridge waits too, so sim
  time stands still and runs are deterministic).
- *Epoch start.*  When plan e starts, plan e+1 is launched from the state predicted at its
  start (the measured state now, rolled through the current model with plan e's inputs), from
  plan e's last input (so the next plan's first command joins it within the slew limit), warm
  started from plan e, on a snapshot of the statistics as of this sample plus the information
  plan e's samples will add (its predicted states and inputs: ``SolveRequest.ahead``), so that
  plan e+1 is designed, and its tr Gamma predicted, as if epoch e were already in.
- *Late plans.*  If plan e+1 is not ready when plan e ends, the last input is held (real
  time; counted and said) until it is, then the plan starts at once; after ``max_hold_s`` the
  streamer releases control to the vehicle and re-arms.  In lockstep the answer waits instead.
  A plan that failed (infeasible, solver error) is the safe plan ``plan_inputs`` returns -
  hold the last input - and its status says why.
- Every command is checked against the box and slew limit from the input actually applied
  over the last sample, and limited if it would leave them (counted; expected never).
- *Deadlines.*  A plan is launched one epoch (H samples) before it must start, so in real time
  every solve gets ``deadline_s``: the configured value, else :data:`~input_design_ros.parameters.DEADLINE_SHARE` of the
  epoch's length (the rest covers hand-back, finalising and a late Newton step; the measured
  overshoot is in docs/methods.md).  The planner returns its best feasible iterate by then, status
  ``deadline``.  Lockstep has no wall-clock budget (the bridge waits) and a deadline would make
  runs depend on machine load, so none is derived there.  The derived value assumes the bridge
  runs at real-time factor 1; set ``deadline_s`` for faster-than-real-time runs.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from input_design_ros.design import slew
from input_design_ros.design.planner import Plan, PlanSettings
from input_design_ros.identification.checks import DataError
from input_design_ros.identification.pairing import Settled
from input_design_ros.parameters import DEADLINE_SHARE

from .session import IdentificationSession, Snapshot

COMMAND = "command"
RELEASE = "release"
DEFER = "defer"  # lockstep: the answer for this sample comes with on_solved

# Why a command was sent (Reply.note).
PLANNED = "planned"
ARMING = "arming"
LATE = "late"


@dataclass(frozen=True)
class Reply:
    """The answer for the sample stamped ``stamp_ns``: a COMMAND (u (m,), data units), a
    RELEASE, or DEFER.  ``started`` is the epoch whose plan starts at this sample, if any."""

    kind: str
    stamp_ns: int
    u: np.ndarray | None = None
    note: str = ""
    started: StreamedEpoch | None = None


@dataclass(frozen=True)
class SolveRequest:
    """What to plan: ``epoch`` starting at ``start_stamp_ns`` from state x0 (n,) after input
    u_prev (m,), data units; ``snapshot`` the statistics it plans on."""

    id: int
    epoch: int
    start_stamp_ns: int
    x0: np.ndarray
    u_prev: np.ndarray
    warm_start: np.ndarray | None
    snapshot: Snapshot
    launched_stamp_ns: int
    ahead: tuple[np.ndarray, np.ndarray] | None = None  # (X (n, k), U (m, k)): samples due before the start


@dataclass
class StreamedEpoch:
    """One epoch's figures (normalised units for tr Gamma): predicted after the plan, and the
    model's at launch; ``late_samples`` the samples held waiting for it."""

    epoch: int
    start_stamp_ns: int
    method: str
    status: str = "solving"
    message: str = ""
    solve_time_s: float = float("nan")
    iterations: int = 0
    predicted_trace_gamma: float = float("nan")
    trace_gamma_at_launch: float = float("nan")
    rmse_at_launch: float = float("nan")
    samples_at_launch: float = 0.0
    late_samples: int = 0
    feasible: bool = True
    plan: Plan | None = field(default=None, repr=False)
    time_to_target_s: float = float("nan")  # set by the flight supervisor, when it runs one
    truth_rmse: float = float("nan")

    def to_dict(self) -> dict:
        return {k: v for k, v in self.__dict__.items() if k != "plan"}


# What a promise is held to: predicted / reached tr Gamma inside this band (issue 22's).
PROMISE_BAND = (0.67, 1.5)


def reached_trace_gamma(epochs: list[dict]) -> dict[int, float]:
    """Epoch -> the tr Gamma its plan reached, from records with ``epoch`` and the tr Gamma at
    launch (``trace_gamma_at_launch`` or, as the planner publishes it, ``trace_gamma``).  Epoch e's
    plan flies from epoch e+1's launch to epoch e+2's (each plan is launched one epoch ahead), so
    what it reached is the tr Gamma at e+2's launch; epochs without both records (the last two, or
    before a re-arm) are not in it."""
    def launch(r):
        return float(r.get("trace_gamma_at_launch", r.get("trace_gamma", float("nan"))))

    by_epoch = {int(r["epoch"]): r for r in epochs if "epoch" in r}
    return {e: launch(by_epoch[e + 2]) for e in sorted(by_epoch) if e + 1 in by_epoch and e + 2 in by_epoch}


def prediction_ratios(epochs: list[dict]) -> list[float]:
    """Predicted / reached tr Gamma per epoch (:func:`reached_trace_gamma`), where both are finite."""
    predicted = {int(r["epoch"]): float(r.get("predicted_trace_gamma", float("nan"))) for r in epochs if "epoch" in r}
    out = []
    for e, reached in reached_trace_gamma(epochs).items():
        p = predicted[e]
        if np.isfinite(p) and np.isfinite(reached) and reached > 0:
            out.append(p / reached)
    return out


def promise_summary(epochs: list[dict]) -> dict:
    """Median predicted / reached tr Gamma, the share of epochs inside :data:`PROMISE_BAND`, and how
    many ratios there were."""
    r = np.asarray(prediction_ratios(epochs), float)
    lo, hi = PROMISE_BAND
    return {"prediction_ratio_median": float(np.median(r)) if r.size else float("nan"),
            "prediction_ratio_in_band": float(np.mean((r >= lo) & (r <= hi))) if r.size else float("nan"),
            "prediction_ratios": int(r.size)}


def epoch_settings(settings: PlanSettings, lockstep: bool) -> PlanSettings:
    """The settings every streamed solve uses: ``deadline_s`` derived from the epoch when unset
    (real time only; see the module docstring)."""
    if settings.deadline_s is not None or lockstep:
        return settings
    return dataclasses.replace(settings, deadline_s=DEADLINE_SHARE * settings.horizon_steps * settings.dt)


class EpochStreamer:
    """See the module docstring.  ``submit(request)`` must eventually lead to exactly one
    :meth:`on_solved` call for it (on the streamer's thread)."""

    def __init__(self, session: IdentificationSession, settings: PlanSettings, method: str,
                 submit: Callable[[SolveRequest], None], lockstep: bool = False, max_hold_s: float = 0.0,
                 enabled: bool = True):
        self.session = session
        self.settings = epoch_settings(settings, lockstep)
        self.method = method
        self.submit = submit
        self.lockstep = lockstep
        self.enabled = enabled
        # Each planned input is checked against the input applied over the last sample; a flight
        # supervisor, which shapes and limits what is sent itself, turns this off (the plan is then
        # checked against the input planned before it).
        self.check_against_applied = True
        # How a plan will fly, from the measured state at its start: the model rolled with the
        # plan's inputs (replace), or the closed loop that tracks the plan (additive: the flight
        # supervisor sets it).  (x (n,), plan) -> (states (H+1, n), applied inputs (H, m)), data units.
        self.predict_flight: Callable[[np.ndarray, Plan], tuple[np.ndarray, np.ndarray]] = \
            lambda x, plan: (self.session.predict(x, plan.u), np.asarray(plan.u, float))
        self.H = settings.horizon_steps
        self.dt_ns = int(round(settings.dt * 1e9))
        self.max_hold_samples = max(1, int(round((max_hold_s or self.H * settings.dt) / settings.dt)))
        self.lo, self.hi = settings.input_box()
        self.delta = np.asarray(settings.delta_max, float)
        self.records: list[StreamedEpoch] = []
        self.counts = {"commands": 0, "releases": 0, "held_samples": 0, "limited": 0, "epochs": 0,
                       "abandoned": 0}
        self._next_id = 0
        self._clear()

    def _clear(self) -> None:
        self._active: tuple[StreamedEpoch, int] | None = None  # (record, start stamp)
        self._ready: tuple[SolveRequest, Plan] | None = None
        self._pending: SolveRequest | None = None
        self._deferred: Settled | None = None
        self._held = 0
        self._last_sent: np.ndarray | None = None

    # -- control --------------------------------------------------------------------------------
    def set_enabled(self, enabled: bool) -> None:
        """Excitation on or off; off releases at the next sample and forgets every plan."""
        if not enabled and self.enabled:
            self._abandon()
        self.enabled = enabled

    def solve(self, request: SolveRequest) -> Plan:
        """The plan a request asks for (on any thread: it reads only the request's snapshot)."""
        return self.session.plan(self.method, self.settings, request.x0, request.u_prev,
                                 warm_start=request.warm_start, snapshot=request.snapshot, ahead=request.ahead)

    def replan(self) -> None:
        """Abandon the current and next plan; a new one is armed from the next sample's state."""
        self._abandon()

    def on_stale(self) -> None:
        """The vehicle went silent: forget the plans; re-arm when states come back."""
        self._abandon()

    def _abandon(self) -> None:
        if self._active is not None or self._pending is not None or self._ready is not None:
            self.counts["abandoned"] += 1
        self._clear()

    def position(self, stamp_ns: int) -> tuple[Plan, int] | None:
        """The flying plan and the index of the sample stamped ``stamp_ns`` in it (None between
        plans or past its end)."""
        if self._active is None:
            return None
        record, start = self._active
        idx = self._index(stamp_ns, start)
        return (record.plan, idx) if 0 <= idx < self.H else None

    # -- the stream ----------------------------------------------------------------------------
    def on_settled(self, st: Settled) -> Reply:
        """The answer for a settled state (its sample, if any, already added to the session)."""
        if not self.enabled:
            if self._active is not None:
                self._abandon()
            return self._release(st)
        if self._active is None:
            # Only arming needs the fit now (a refit per sample costs ~0.2 ms); a flying plan
            # needs it again at its epoch's end.
            if self.session.try_estimate()[0] is None:
                return self._release(st)
            return self._arm(st)
        record, start = self._active
        idx = self._index(st.stamp_ns, start)
        if idx < self.H:
            return self._command(st, record.plan.u[idx], PLANNED)
        return self._next_epoch(st)

    def on_solved(self, request: SolveRequest, plan: Plan | None, error: str = "") -> Reply | None:
        """A finished solve (plan None: it raised, ``error`` says how).  Returns the deferred
        answer it unblocks (lockstep), if any."""
        if self._pending is None or request.id != self._pending.id:
            return None  # abandoned meanwhile
        self._pending = None
        if plan is None:
            u = np.tile(request.u_prev, (self.H, 1))
            x = np.tile(request.x0, (self.H + 1, 1))
            plan = Plan(self.method, "solver_error", u, x, float("nan"), float("nan"), 0,
                        message=f"{error}; holding the last input", feasible=False)
        self._ready = (request, plan)
        deferred, self._deferred = self._deferred, None
        return self.on_settled(deferred) if deferred is not None else None

    # -- internals ------------------------------------------------------------------------------
    def _index(self, stamp_ns: int, start_ns: int) -> int:
        return int(round((stamp_ns - start_ns) / self.dt_ns))

    def _arm(self, st: Settled) -> Reply:
        if self._ready is not None:  # the first plan is back: it starts now
            return self._start(st, late=self._ready[0].start_stamp_ns != st.stamp_ns)
        if self._pending is None:
            if st.u_prev is None:
                return self._release(st)  # the input to join is unknown: wait for a full sample
            self._launch(0 if not self.records else self.records[-1].epoch + 1, st.stamp_ns, st.x, st.u_prev,
                         None, st.stamp_ns)
        if self.lockstep:
            return self._defer(st)
        if self._held >= self.max_hold_samples:
            self._abandon()  # slower than max_hold: let the vehicle fly, arm afresh next sample
            return self._release(st)
        return self._hold(st, self._pending.u_prev, ARMING)

    def _next_epoch(self, st: Settled) -> Reply:
        record, _ = self._active
        if self._ready is not None:
            return self._start(st, late=self._ready[0].start_stamp_ns != st.stamp_ns)
        if self._pending is None:  # no next plan was launched: let the vehicle fly, re-arm
            self._abandon()
            return self._release(st)
        if self.lockstep:
            return self._defer(st)
        if self._held >= self.max_hold_samples:
            self._abandon()
            return self._release(st)
        return self._hold(st, record.plan.u[-1], LATE)

    def _start(self, st: Settled, late: bool) -> Reply:
        request, plan = self._ready
        self._ready = None
        est = request.snapshot.estimate
        record = StreamedEpoch(
            request.epoch, st.stamp_ns, self.method, plan.status, plan.message, plan.solve_time_s,
            plan.iterations, plan.objective, est.trace_gamma, est.rmse, est.samples,
            self._held if late else 0, plan.feasible, plan)
        self._held = 0
        self.records.append(record)
        self.counts["epochs"] += 1
        self._active = (record, st.stamp_ns)
        # Plan e+1 from the state predicted at its start, on the statistics as of now and the
        # information epoch e will add.
        try:
            X, U = self.predict_flight(st.x, plan)
            self._launch(record.epoch + 1, st.stamp_ns + self.H * self.dt_ns, X[-1], plan.u[-1], plan.u,
                         st.stamp_ns, ahead=(X[:-1].T, U.T))
        except DataError as exc:  # the data became degenerate: fly this plan, then re-arm
            record.message = "; ".join(filter(None, [record.message, f"no next plan: {exc}"]))
        reply = self._command(st, plan.u[0], PLANNED)
        return Reply(reply.kind, reply.stamp_ns, reply.u, reply.note, started=record)

    def _launch(self, epoch: int, start_ns: int, x0, u_prev, warm, now_ns: int, ahead=None) -> None:
        self._next_id += 1
        request = SolveRequest(self._next_id, epoch, start_ns, np.asarray(x0, float).copy(),
                               np.asarray(u_prev, float).copy(), None if warm is None else np.array(warm),
                               self.session.snapshot(), now_ns, ahead)
        self._pending = request
        self.submit(request)

    def _command(self, st: Settled, u: np.ndarray, note: str) -> Reply:
        ref = st.u_prev if st.u_prev is not None and self.check_against_applied else self._last_sent
        ref = st.u_prev if ref is None else ref
        if not slew.within(u, ref, self.lo, self.hi, self.delta):
            self.counts["limited"] += 1
            u = slew.limit(u, ref, self.lo, self.hi, self.delta)
        self._last_sent = np.array(u, float)
        self.counts["commands"] += 1
        return Reply(COMMAND, st.stamp_ns, self._last_sent.copy(), note)

    def _hold(self, st: Settled, u: np.ndarray, note: str) -> Reply:
        self._held += 1
        self.counts["held_samples"] += 1
        return self._command(st, u, note)

    def _release(self, st: Settled) -> Reply:
        self._last_sent = None
        self.counts["releases"] += 1
        return Reply(RELEASE, st.stamp_ns)

    def _defer(self, st: Settled) -> Reply:
        self._deferred = st
        return Reply(DEFER, st.stamp_ns)
