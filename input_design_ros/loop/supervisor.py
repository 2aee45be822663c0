"""Flight-test supervision of the streamed epochs: envelope, aborts, re-arm, stop rules, fades.

:class:`FlightSupervisor` wraps an :class:`~input_design_ros.loop.streaming.EpochStreamer` and
sees every settled state before it does.  The planner node and the batch flight loop
(:mod:`input_design_ros.experiments.flight_test`) both run it, so a rule lives here once.  No ROS.

Per sample, in this order:

1. **Measured envelope.**  A state outside the :class:`~input_design_ros.loop.envelope.FlightEnvelope`
   (a limit or a rate) aborts excitation in the same sample: the answer for the breaching
   sample is already a release, so the vehicle's controller flies it.
2. **Residual.**  The one-step residual of the newest sample (normalised, per state) above
   ``residual_sigmas`` sigma for ``residual_samples`` samples in a row aborts: the model no
   longer describes the flight.
3. **Re-arm.**  After an automatic abort (envelope, predicted, residual, failed plans) excitation
   re-arms once every state stayed inside the hysteresis band for ``rearm_s`` (0: never by
   itself).  Pilot and operator aborts and met targets wait for the operator (:meth:`enable`).
4. **The streamer** answers; at each epoch start the plan's record is scored: ``failed_epochs``
   failed or late plans in a row abort; the stop rule is evaluated (a target met fades out
   and stops; the time left to the target goes on the record).
5. **Each command** is checked predictively: the model rolls the next ``predict_steps`` planned
   inputs from the measured state; if a predicted state plus beta sigma leaves the envelope, the
   rest of the epoch's plan shrinks toward the hold plan (amplitudes :data:`SHRINK`), and if even
   the hold plan leaves it, excitation aborts.  Then the fade (``fade_s`` in after arming and out
   before a stop) scales it, and it is limited to the box and slew limit from the applied input.
   In additive mode the answer is the perturbation along the plan's predicted states
   (:func:`~input_design_ros.design.feedback.perturbation`), with the same shrink and fade.

In replace mode shrink and fade move the command toward ``ref``, the input applied when the
excitation period began (the controller's last output); in additive mode they scale the
perturbation (0: the controller alone).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

from input_design_ros.design import slew
from input_design_ros.design.feedback import Feedback, perturbation
from input_design_ros.design.holding import HELD
from input_design_ros.identification.pairing import Settled

from .envelope import Breach, FlightEnvelope
from .epochs import truth_rmse
from .stop_rules import StopRule, StopTargets
from .streaming import COMMAND, DEFER, RELEASE, EpochStreamer, Reply, SolveRequest

REPLACE = "replace"
ADDITIVE = "additive"

# What excitation is doing.
ARMED = "armed"
FADING_OUT = "fading_out"
ABORTED = "aborted"
STOPPED = "stopped"
OFF = "off"

# Why it stopped.
ENVELOPE = "envelope"
PREDICTED = "predicted_envelope"
RESIDUAL = "residual"
FAILED_PLANS = "failed_plans"
PILOT = "pilot"
OPERATOR = "operator"
AUTOMATIC = (ENVELOPE, PREDICTED, RESIDUAL, FAILED_PLANS)  # these re-arm by themselves
TARGET = "target"  # not an abort: the stop rule's target was met (an event too, not counted as an abort)

# The flight's end, as reported (stopped_by).
BY_DURATION = "duration"
BY_TARGET = "target"
BY_OPERATOR = "operator"
BY_ABORT = "abort"

SHRINK = (0.5, 0.25, 0.0)  # amplitudes tried, in order, when a prediction leaves the envelope


@dataclass(frozen=True)
class FlightSettings:
    """excitation REPLACE or ADDITIVE (then ``feedback`` is the vehicle's controller); envelope
    None = none; rearm_s [s] (0: operator only); predict_steps (0: no predictive check); beta the
    margin in predicted std; residual_sigmas (0: off) over residual_samples; failed_epochs (0:
    off); fade_s [s]; targets the stop rule; truth (A, B) data units for ``truth_rmse``."""

    excitation: str = REPLACE
    envelope: FlightEnvelope | None = None
    rearm_s: float = 2.0
    predict_steps: int = 10
    beta: float = 1.96
    residual_sigmas: float = 0.0
    residual_samples: int = 5
    failed_epochs: int = 3
    fade_s: float = 0.0
    targets: StopTargets = field(default_factory=StopTargets)
    feedback: Feedback | None = None
    truth: tuple[np.ndarray, np.ndarray] | None = None
    additive_share: float = 0.5

    def __post_init__(self) -> None:
        if self.excitation not in (REPLACE, ADDITIVE):
            raise ValueError(f"excitation must be {REPLACE} or {ADDITIVE}, got {self.excitation!r}")
        if self.excitation == ADDITIVE and self.feedback is None:
            raise ValueError("additive excitation needs the vehicle controller's gain (feedback_gain, or a vehicle "
                             "whose plant_info reports one)")


def closed_loop_settings(settings, flight: FlightSettings):
    """The plan settings a flight plans with: in additive mode with the vehicle's gain, so the
    plan's state margins grow by the closed loop, and within ``additive_share`` of the box, so
    the controller keeps authority to correct (its sum is limited by the vehicle)."""
    if flight.excitation != ADDITIVE:
        return settings
    lo, hi = settings.input_box()
    mid, half = 0.5 * (lo + hi), 0.5 * flight.additive_share * (hi - lo)
    return dataclasses.replace(settings, feedback_gain=flight.feedback.K, u_min=mid - half, u_max=mid + half,
                               u_bounds_relative=False)


@dataclass(frozen=True)
class AbortEvent:
    """An abort (or a stop): reason, when (stamp and flight time), and for envelope aborts the
    state, its value and the limit (data units; per second for a rate)."""

    reason: str
    stamp_ns: int
    t_s: float
    text: str
    state: str = ""
    value: float = float("nan")
    limit: float = float("nan")

    def to_dict(self) -> dict:
        return dict(self.__dict__)


class FlightSupervisor:
    """See the module docstring.  Call from the streamer's thread; every method that can change
    what the vehicle flies returns the :class:`Reply` to send (or None)."""

    def __init__(self, streamer: EpochStreamer, settings: FlightSettings, box: tuple | None = None):
        self.streamer = streamer
        # The supervisor shapes each command (shrink, fade, the perturbation) and limits what it
        # sends against the applied input itself; the streamer checks its plan only against what
        # it planned before (checked against the applied, a shrunk input would clip the plan).
        streamer.check_against_applied = False
        self.session = streamer.session
        self.settings = settings
        s = self.session.settings
        self.dt = s.dt
        self.dt_ns = int(round(s.dt * 1e9))
        self.lo, self.hi, self.delta = streamer.lo, streamer.hi, streamer.delta
        # What the vehicle limits a sum to (additive mode plans within a share of it): the rollout
        # of the predictive check clips to this.  (lo, hi) (m,), data units.
        self.vehicle_lo, self.vehicle_hi = (self.lo, self.hi) if box is None else (np.asarray(box[0], float),
                                                                                   np.asarray(box[1], float))
        self.stop_rule = StopRule(settings.targets, s.dt) if settings.targets.any else None
        self.state = ARMED if streamer.enabled else OFF
        self.events: list[AbortEvent] = []
        self.counts = {k: 0 for k in ("envelope_breaches", "envelope_aborts", "aborts", "predicted_shrinks",
                                      "rearms", "excitation_outside_envelope", "limited", "excited_samples",
                                      "not_finite")}
        self.abort_latency_samples_max: int | None = None
        self.stop_reason = ""
        self.time_to_target_s = math.nan
        self.target_met_s = math.nan
        self.truth_rmse = math.nan
        self.initial_truth_rmse = math.nan
        self._abort_reason = ""
        self._first_ns: int | None = None
        self._prev: Settled | None = None
        self._deferred: Settled | None = None  # a lockstep sample waiting for its plan
        self._residual_run = 0
        self._clean_since: int | None = None
        self._breach_since: int | None = None
        self._period_start: int | None = None  # stamp excitation (re-)armed at: the fade-in
        self._fade_out_start: int | None = None
        self._fade_from = 1.0  # the amplitude a fade-out starts from
        self._ref: np.ndarray | None = None
        self._shrink = 1.0
        self._shrink_epoch = -1
        self._failed_run = 0
        self._outside = False
        self._last_predicted: Breach | None = None
        if settings.excitation == ADDITIVE:
            streamer.predict_flight = self._tracking_flight

    def _tracking_flight(self, x0: np.ndarray, plan) -> tuple[np.ndarray, np.ndarray]:
        """Additive: the states (H+1, n) and the inputs applied (H, m) when the controller tracks
        the plan from x0 (n,), u_t = u_plan_t - K (x_t - x_plan_t) (an open-loop roll of an
        unstable model from a measured state that is off the plan would diverge; the vehicle's
        loop does not)."""
        est = self.session.estimate()
        if est.reduction is not None:  # additive needs a state model (config refuses dmdc); be safe
            return self.session.predict(x0, plan.u), np.asarray(plan.u, float)
        sc, fit, K = est.scaling, est.fit, self.settings.feedback.K
        x = np.asarray(x0, float)
        X, U = [x], []
        for t in range(plan.u.shape[0]):
            # A failed or held plan is flown as no perturbation (_shape): the controller alone.
            u = plan.u[t] - K @ (x - plan.x[t]) if plan.excites else self.settings.feedback.command(x)
            x = sc.x_data(fit.A @ sc.x(x) + fit.B @ sc.u(u))
            X.append(x)
            U.append(u)
        return np.array(X), np.array(U)

    # -- what the flight looks like -------------------------------------------------------------
    @property
    def excitation_on(self) -> bool:
        return self.state in (ARMED, FADING_OUT)

    @property
    def stopped_by(self) -> str:
        if self.state == STOPPED:
            return BY_TARGET
        if self.state == OFF and self._abort_reason == OPERATOR:
            return BY_OPERATOR
        if self.state == ABORTED:
            return BY_OPERATOR if self._abort_reason in (OPERATOR, PILOT) else BY_ABORT
        return BY_DURATION

    def figures(self) -> dict:
        """Counters and the flight's figures, for /diagnostics and the batch results."""
        out = dict(self.counts, excitation=self.state, stopped_by=self.stopped_by, stop_reason=self.stop_reason,
                   abort_reason=self._abort_reason, time_to_target_s=self.time_to_target_s,
                   target_met_s=self.target_met_s, truth_rmse=self.truth_rmse,
                   initial_truth_rmse=self.initial_truth_rmse,
                   abort_latency_samples_max=(math.nan if self.abort_latency_samples_max is None
                                              else self.abort_latency_samples_max))
        for reason in (*AUTOMATIC, PILOT, OPERATOR):
            out[f"aborts_{reason}"] = sum(e.reason == reason for e in self.events)
        return out

    def flight_time_s(self, stamp_ns: int) -> float:
        return 0.0 if self._first_ns is None else (stamp_ns - self._first_ns) / 1e9

    # -- operator --------------------------------------------------------------------------------
    def abort(self, stamp_ns: int, reason: str = OPERATOR, text: str = "operator abort") -> Reply | None:
        """Stop exciting now (no fade); automatic reasons re-arm by themselves, the rest wait for
        :meth:`enable`.  Returns the release for a sample still waiting for its answer."""
        self._abort(AbortEvent(reason, stamp_ns, self.flight_time_s(stamp_ns), text))
        return self._answer_deferred()

    def on_pilot(self, stamp_ns: int, names, values, threshold: float) -> Reply | None:
        """Pilot inputs (share of full stick, -1..1, by control name): any above ``threshold``
        aborts and hands back to the vehicle."""
        vals = np.abs(np.asarray(values, float))
        if not self.excitation_on or vals.size == 0 or not np.any(vals > threshold):
            return None
        j = int(np.nanargmax(vals))
        event = AbortEvent(PILOT, stamp_ns, self.flight_time_s(stamp_ns),
                           f"pilot input on {names[j]} ({values[j]:+.3f}) above {threshold:g}", str(names[j]),
                           float(values[j]), float(threshold))
        self._abort(event)
        return self._answer_deferred()

    def enable(self, on: bool, stamp_ns: int | None = None) -> Reply | None:
        """The operator's switch: on re-arms from any abort or stop; off fades out (if fade_s)
        and stops."""
        if on:
            if self.state == STOPPED:  # the operator wants more than the target: the rule has had its say
                self.stop_rule = None
            if not self.excitation_on:
                self._arm(stamp_ns)
            elif self.state == FADING_OUT:
                self.state = ARMED
                self._fade_out_start = None
            return None
        if self.state == FADING_OUT:  # already fading out: it ends as the operator's stop
            self._abort_reason = OPERATOR
            return None
        if self.excitation_on:
            self._abort_reason = OPERATOR
            if self.settings.fade_s > 0 and stamp_ns is not None:
                self._start_fade_out(stamp_ns)
                self.stop_reason = OPERATOR
                return None
        self.state = OFF
        self._abort_reason = OPERATOR
        self.streamer.set_enabled(False)
        return self._answer_deferred()

    # -- the stream -----------------------------------------------------------------------------
    def on_settled(self, st: Settled) -> Reply:
        if self._first_ns is None:
            self._first_ns = st.stamp_ns
        prev = self._prev if self._prev is not None and st.stamp_ns - self._prev.stamp_ns == self.dt_ns else None
        self._prev = st
        env = self.settings.envelope
        breaches = [] if env is None else env.breaches(st.x, None if prev is None else prev.x, self.dt, st.stamp_ns)
        self._outside = bool(breaches)
        if breaches:
            self.counts["envelope_breaches"] += 1
            if self.excitation_on:
                self.counts["envelope_aborts"] += 1
                self._breach_since = st.stamp_ns
                b = breaches[0]
                self._abort(self._breach_event(ENVELOPE, b, st.stamp_ns))
        self._check_residual(st)
        self._maybe_rearm(st, prev)
        if self.state == FADING_OUT and self._fade() <= 0.0:
            self._finish_stop(st.stamp_ns)
        reply = self.streamer.on_settled(st)
        return self._finish(st, reply)

    def on_solved(self, request: SolveRequest, plan, error: str = "") -> Reply | None:
        reply = self.streamer.on_solved(request, plan, error)
        if reply is None or self._deferred is None:
            return reply
        st, self._deferred = self._deferred, None
        return self._finish(st, reply)

    def replan(self) -> Reply | None:
        """Drop the current and next plan (a new one is armed from the next state); returns the
        release for a sample still waiting for its answer."""
        self.streamer.replan()
        return self._answer_deferred()

    def on_stale(self) -> None:
        self.streamer.on_stale()
        self._deferred = None

    # -- internals: aborts and arming -----------------------------------------------------------
    def _abort(self, event: AbortEvent) -> None:
        if not self.excitation_on and event.reason in AUTOMATIC:
            return
        self.events.append(event)
        self.counts["aborts"] += 1
        if self.state == FADING_OUT and event.reason in AUTOMATIC:
            # A stop was already under way (operator, target): it ends now, as that stop - an
            # automatic abort must not turn it into something that re-arms by itself.
            self._finish_stop(event.stamp_ns)
            return
        self.state = ABORTED
        self._abort_reason = event.reason
        self._clean_since = None
        self._fade_out_start = None
        self.streamer.set_enabled(False)

    def _breach_event(self, reason: str, b: Breach, stamp_ns: int) -> AbortEvent:
        return AbortEvent(reason, stamp_ns, self.flight_time_s(stamp_ns), b.text(), b.state, b.value, b.limit)

    def _arm(self, stamp_ns: int | None) -> None:
        if self.state == ABORTED:
            self.counts["rearms"] += 1
        self.state = ARMED
        self._abort_reason = ""
        self._period_start = stamp_ns
        self._fade_out_start = None
        self._ref = None
        self._residual_run = 0
        self.streamer.set_enabled(True)

    def _maybe_rearm(self, st: Settled, prev: Settled | None) -> None:
        if self.state != ABORTED or self._abort_reason not in AUTOMATIC or self.settings.rearm_s <= 0:
            return
        env = self.settings.envelope
        clean = (env is None or env.inside_band(st.x, None if prev is None else prev.x, self.dt)) \
            and self._residual_run == 0
        if not clean:
            self._clean_since = None
            return
        if self._clean_since is None:
            self._clean_since = st.stamp_ns
        if (st.stamp_ns - self._clean_since) / 1e9 >= self.settings.rearm_s:
            self._arm(st.stamp_ns)

    def _check_residual(self, st: Settled) -> None:
        s = self.settings
        if s.residual_sigmas <= 0 or st.sample is None:
            return
        est, _ = self.session.try_estimate()
        if est is None or est.reduction is not None:
            return
        sc, fit = est.scaling, est.fit
        r = sc.x(st.sample.x_next) - fit.A @ sc.x(st.sample.x) - fit.B @ sc.u(st.sample.u)
        sigma = math.sqrt(max(fit.sigma2, 0.0))
        over = np.abs(r) > s.residual_sigmas * sigma
        self._residual_run = self._residual_run + 1 if np.any(over) else 0
        if self._residual_run >= s.residual_samples and self.excitation_on:
            i = int(np.argmax(np.abs(r)))
            self._abort(AbortEvent(RESIDUAL, st.stamp_ns, self.flight_time_s(st.stamp_ns),
                                   f"one-step residual of {self.session.settings.state_names[i]} above "
                                   f"{s.residual_sigmas:g} sigma for {self._residual_run} samples",
                                   self.session.settings.state_names[i], float(r[i] / sigma), s.residual_sigmas))

    def _fade(self, stamp_ns: int | None = None) -> float:
        """The excitation's amplitude share now (1 without a fade)."""
        fade = self.settings.fade_s
        if fade <= 0:
            return 1.0
        t = self._prev.stamp_ns if stamp_ns is None else stamp_ns
        if self.state == FADING_OUT and self._fade_out_start is not None:
            return self._fade_from * max(0.0, 1.0 - (t - self._fade_out_start) / 1e9 / fade)
        if self._period_start is None:
            self._period_start = t
        return min(1.0, max(0.0, (t - self._period_start) / 1e9 / fade))

    def _start_fade_out(self, stamp_ns: int) -> None:
        self._fade_from = self._fade(stamp_ns)  # from where the amplitude is, not from 1
        self.state, self._fade_out_start = FADING_OUT, stamp_ns

    def _finish_stop(self, stamp_ns: int) -> None:
        self.state = OFF if self._abort_reason == OPERATOR else STOPPED
        self._fade_out_start = None
        self.streamer.set_enabled(False)

    def _answer_deferred(self) -> Reply | None:
        if self._deferred is None:
            return None
        st, self._deferred = self._deferred, None
        return self._finish(st, Reply(RELEASE, st.stamp_ns))

    # -- internals: the answer ------------------------------------------------------------------
    def _finish(self, st: Settled, reply: Reply) -> Reply:
        if reply.kind == DEFER:
            self._deferred = st
            return reply
        if reply.started is not None:
            reply = self._score_epoch(st, reply)
        if reply.kind == COMMAND and self.excitation_on:
            reply = self._shape(st, reply)
        elif reply.kind == COMMAND:  # aborted in this very sample (a started plan failed)
            self.streamer.set_enabled(False)
            reply = Reply(RELEASE, st.stamp_ns, started=reply.started)
        if reply.kind == RELEASE and self.state == ARMED:
            # the streamer let the vehicle fly (arming, a missing or late plan): the next
            # excitation period fades in again, from the input the vehicle then flies
            self._period_start, self._ref = None, None
        if reply.kind == RELEASE and self._breach_since is not None:
            lat = int(round((st.stamp_ns - self._breach_since) / self.dt_ns))
            self.abort_latency_samples_max = max(lat, self.abort_latency_samples_max or 0)
            self._breach_since = None
        if reply.kind == COMMAND:
            self.counts["excited_samples"] += 1
            if self._outside:
                self.counts["excitation_outside_envelope"] += 1
        return reply

    def _score_epoch(self, st: Settled, reply: Reply) -> Reply:
        record = reply.started
        s = self.settings
        # holding still because every design was predicted worse is a choice, not a failure
        held = record.plan is not None and record.plan.hold_verdict == HELD
        bad = (not record.feasible and not held) or record.late_samples > 0
        self._failed_run = self._failed_run + 1 if bad else 0
        if s.failed_epochs and self._failed_run >= s.failed_epochs and self.excitation_on:
            self._abort(AbortEvent(FAILED_PLANS, st.stamp_ns, self.flight_time_s(st.stamp_ns),
                                   f"{self._failed_run} epochs in a row failed or came late "
                                   f"(last: {record.status}, {record.late_samples} samples late)"))
            self._failed_run = 0
        est, _ = self.session.try_estimate()
        if est is not None and est.reduction is None:
            if s.truth is not None:
                self.truth_rmse = truth_rmse(est.fit, est.scaling, s.truth)
                if math.isnan(self.initial_truth_rmse):
                    self.initial_truth_rmse = self.truth_rmse
                record.truth_rmse = self.truth_rmse
            if self.stop_rule is not None:
                met, left, _ = self.stop_rule.check(est.fit, est.samples, self.flight_time_s(st.stamp_ns))
                self.time_to_target_s = left
                record.time_to_target_s = left
                if met is not None and self.state == ARMED:
                    self.stop_reason = met
                    self.target_met_s = self.flight_time_s(st.stamp_ns)
                    self.events.append(AbortEvent(TARGET, st.stamp_ns, self.target_met_s,
                                                  f"stop rule met ({met}); the model keeps being identified"))
                    if s.fade_s > 0:
                        self._start_fade_out(st.stamp_ns)
                    else:
                        self._finish_stop(st.stamp_ns)
        return reply

    def _shape(self, st: Settled, reply: Reply) -> Reply:
        """Predictive check, shrink, fade, limits and (additive) the perturbation, for a command."""
        s = self.settings
        pos = self.streamer.position(st.stamp_ns)
        if self._ref is None:
            self._ref = np.array(st.u_prev if st.u_prev is not None else reply.u, float)
        if pos is None:  # a hold while a plan is late or arming: the controller's input / no perturbation
            u_plan, du, epoch = reply.u, None, None
        else:
            plan, idx = pos
            epoch = id(plan)
            if self._shrink_epoch != epoch:
                self._shrink, self._shrink_epoch = 1.0, epoch
            u_plan = reply.u
            # Additive: a failed or held plan (the hold plan) is no perturbation, the controller flies.
            du = (perturbation(s.feedback, plan.u[idx:], plan.x[idx:])
                  if s.excitation == ADDITIVE and plan.excites else None)
            if s.envelope is not None and s.predict_steps > 0:
                if not self._predict_ok(st, plan, idx, du):
                    self._abort_predicted(st)
                    return Reply(RELEASE, st.stamp_ns, started=reply.started)
        amp = self._shrink * self._fade(st.stamp_ns)
        if s.excitation == ADDITIVE:
            d = np.zeros_like(reply.u) if du is None else du[0]
            if not np.all(np.isfinite(d)):  # a plan with NaN states: never a NaN perturbation
                self.counts["not_finite"] += 1
                return Reply(RELEASE, st.stamp_ns, started=reply.started)
            return Reply(COMMAND, st.stamp_ns, amp * d, reply.note, reply.started)
        u = self._ref + amp * (np.asarray(u_plan, float) - self._ref)
        if st.u_prev is not None and not slew.within(u, st.u_prev, self.lo, self.hi, self.delta):
            self.counts["limited"] += 1
            u = slew.limit(u, st.u_prev, self.lo, self.hi, self.delta)
        return Reply(COMMAND, st.stamp_ns, u, reply.note, reply.started)

    def _predict_ok(self, st: Settled, plan, idx: int, du: np.ndarray | None) -> bool:
        """Whether the next predict_steps states, under the plan (shrunk if need be) from the
        measured state, stay inside the envelope with beta sigma; shrinks self._shrink if that
        is what it takes.  False: even the hold plan leaves it."""
        est, _ = self.session.try_estimate()
        if est is None or est.reduction is not None:
            return True
        T = self.settings.predict_steps
        fade = self._fade(st.stamp_ns)
        for amp in (self._shrink, *[a for a in SHRINK if a < self._shrink]):
            X, sig = self._rollout(est, st.x, plan, idx, du, amp * fade, T)
            if self.settings.envelope.predicted_breach(X, sig, self.settings.beta, st.stamp_ns) is None:
                if amp < self._shrink:
                    self.counts["predicted_shrinks"] += 1
                    self._shrink = amp
                return True
        self._last_predicted = self.settings.envelope.predicted_breach(X, sig, self.settings.beta, st.stamp_ns)
        return False

    def _abort_predicted(self, st: Settled) -> None:
        b = self._last_predicted
        if b is None:
            event = AbortEvent(PREDICTED, st.stamp_ns, self.flight_time_s(st.stamp_ns), "predicted envelope breach")
        else:
            event = self._breach_event(PREDICTED, b, st.stamp_ns)
        self._abort(event)

    def _rollout(self, est, x0, plan, idx: int, du, amp: float, T: int) -> tuple[np.ndarray, np.ndarray]:
        """Predicted states (T, n) one..T samples ahead and their std (T, n), data units."""
        sc, fit = est.scaling, est.fit
        s = self.settings
        H = plan.u.shape[0]
        x = np.asarray(x0, float)
        ref = self._ref
        A_c = fit.A
        if s.excitation == ADDITIVE:
            fb = s.feedback
            K_s = (fb.K * sc.x_scale[None, :]) / sc.u_scale[:, None]
            A_c = fit.A - fit.B @ K_s
        X, sig = [], []
        S = np.zeros_like(fit.A)
        noise = fit.sigma2 * np.eye(fit.n)
        for t in range(T):
            k = idx + t
            if s.excitation == ADDITIVE:
                d = du[t] if du is not None and t < du.shape[0] else 0.0
                u = s.feedback.command(x) + amp * d
            else:
                planned = plan.u[min(k, H - 1)]
                u = ref + amp * (planned - ref)
            u = np.clip(u, self.vehicle_lo, self.vehicle_hi)  # as the vehicle limits it
            x = sc.x_data(fit.A @ sc.x(x) + fit.B @ sc.u(u))
            S = A_c @ S @ A_c.T + noise
            X.append(x)
            sig.append(np.sqrt(np.clip(np.diag(S), 0.0, None)) * sc.x_scale)
        return np.array(X), np.array(sig)
