"""loop/streaming.py: the planner's epochs streamed one command per sample, closed in-process on
a known linear plant with the vehicle's command gate exactly as the nodes wire them (pairer ->
session -> streamer -> gate -> plant)."""

import dataclasses

import numpy as np
import pytest
from support.design_cases import design_problem

from input_design_ros.design import slew
from input_design_ros.design.planner import PlanSettings
from input_design_ros.identification.pairing import SamplePairer
from input_design_ros.loop import command_gate as cg
from input_design_ros.loop.session import IdentificationSession, SessionSettings
from input_design_ros.loop.streaming import COMMAND, DEFER, RELEASE, EpochStreamer, epoch_settings
from input_design_ros.parameters import DEADLINE_SHARE
from input_design_ros.plants.factory import InitialFlight, make_stabilizer
from input_design_ros.plants.two_mass import CONTROL_NAMES, STATE_NAMES, example_plant

H = 20
INITIAL = 60


def plan_settings(dt):
    return PlanSettings(horizon_steps=H, u_min=-np.ones(2), u_max=np.ones(2), delta_max=0.4 * np.ones(2), dt=dt,
                        x_min=np.array([-np.inf, -np.inf, -2.0, -2.0]), x_max=np.array([np.inf, np.inf, 2.0, 2.0]),
                        trim_return=(0, 1), trim_return_tol=np.array([0.5, 0.5]))


class Loop:
    """The graph in one process.  ``solve_delay`` ticks pass before a solve comes back
    (real time); in lockstep the answer waits for it, as the bridge does."""

    def __init__(self, method="auto", lockstep=True, solve_delay=0, seed=0, fail=False, max_hold_s=0.0,
                 ahead=True):
        self.plant = example_plant(seed=seed, noise_std=0.01)
        dt = self.plant.dt
        self.ns = int(round(dt * 1e9))
        self.ps = plan_settings(dt)
        self.session = IdentificationSession(SessionSettings(tuple(STATE_NAMES), tuple(CONTROL_NAMES), dt,
                                                             min_samples=INITIAL))
        self.pairer = SamplePairer(dt, 4, 2)
        self.queue = []
        self.streamer = EpochStreamer(self.session, self.ps, method, self.queue.append, lockstep=lockstep,
                                      max_hold_s=max_hold_s)
        lo, hi = self.ps.input_box()
        self.gate = cg.CommandGate(CONTROL_NAMES, lo, hi, self.ps.delta_max, dt)
        self.flight = InitialFlight(self.plant, INITIAL * dt, 0.5, seed, make_stabilizer(self.plant))
        self.solve_delay, self.fail, self.ahead = solve_delay, fail, ahead
        self.x = self.flight.x0
        self.u_prev = None
        self.applied, self.sources, self.replies = [], [], []

    def _solve(self, request):
        if self.fail:
            return self.streamer.on_solved(request, None, "RuntimeError: boom")
        if not self.ahead:  # as before the epoch in flight was counted
            request = dataclasses.replace(request, ahead=None)
        return self.streamer.on_solved(request, self.streamer.solve(request))

    def _deliver(self, reply, k):
        self.replies.append(reply)
        if reply.kind == COMMAND:
            self.gate.offer(reply.stamp_ns, CONTROL_NAMES, reply.u, k * self.ns)
        elif reply.kind == RELEASE:
            self.gate.offer(reply.stamp_ns, CONTROL_NAMES, [], k * self.ns)

    def step(self, k):
        if k > 0:
            for st in self.pairer.add_input((k - 1) * self.ns, self.u_prev):
                raise AssertionError("states settle on their own arrival here")
        for st in self.pairer.add_state(k * self.ns, self.x):
            if st.sample is not None:
                self.session.add(st.sample.x, st.sample.u, st.sample.x_next, st.sample.stamp_ns)
            reply = self.streamer.on_settled(st)
            if reply.kind == DEFER:  # solve what is queued; abandoned requests answer None
                reply = None
                while reply is None:
                    reply = self._solve(self.queue.pop(0))
                assert reply.kind == COMMAND
            self._deliver(reply, k)
        waited = k - self.queue[0].launched_stamp_ns // self.ns if self.queue else -1
        if not self.streamer.lockstep and waited >= self.solve_delay:
            extra = self._solve(self.queue.pop(0))
            assert extra is None  # real time: nothing waits for a solve
        u, source = self.gate.select(k * self.ns, self.u_prev)
        if u is None:
            u = self.flight.command(k, self.x)
        self.sources.append(source)
        self.applied.append(np.array(u))
        self.x = self.plant.step(u)
        self.u_prev = self.plant.last_u

    def run(self, steps):
        for k in range(steps):
            self.step(k)
        return self


def test_lockstep_epochs_follow_each_other_without_a_gap_and_within_limits():
    loop = Loop(lockstep=True).run(INITIAL + 6 * H + 1)
    recs = loop.streamer.records
    assert [r.epoch for r in recs] == list(range(len(recs))) and len(recs) >= 6
    starts = [r.start_stamp_ns // loop.ns for r in recs]
    assert starts[0] == INITIAL  # the state that completes the min_samples-th sample
    assert np.all(np.diff(starts) == H), starts  # epoch e+1 starts the sample after e ends
    assert all(r.late_samples == 0 for r in recs) and loop.streamer.counts["held_samples"] == 0
    lo, hi = loop.ps.input_box()
    for k in range(1, len(loop.applied)):
        # Every applied input, including the first after the stabiliser, is within the limits.
        if loop.sources[k] == cg.COMMANDED:
            assert slew.within(loop.applied[k], loop.applied[k - 1], lo, hi, loop.ps.delta_max)
    assert loop.gate.counts["outside_limits"] == 0 and loop.streamer.counts["limited"] == 0
    assert loop.gate.counts["watchdog_takeovers"] == 0
    # The commands flown are the plans' inputs, sample for sample.
    first = starts[0]
    flown = np.array(loop.applied[first:first + H])
    np.testing.assert_allclose(flown, recs[0].plan.u, atol=0)


def test_identification_improves_epoch_after_epoch():
    loop = Loop(lockstep=True).run(INITIAL + 6 * H + 1)
    tg = [r.trace_gamma_at_launch for r in loop.streamer.records]
    # Plans 0 and 1 are both launched when plan 0 starts (plan e+1 is solved while e flies, on
    # the statistics at e's start); from then on every plan sees a better model.
    assert tg[1] == tg[0]
    assert all(b < a for a, b in zip(tg[1:], tg[2:])), tg


def test_lockstep_runs_are_deterministic():
    a = Loop(lockstep=True, seed=4).run(INITIAL + 3 * H)
    b = Loop(lockstep=True, seed=4).run(INITIAL + 3 * H)
    np.testing.assert_array_equal(np.array(a.applied), np.array(b.applied))


def test_real_time_late_plans_hold_the_last_input_then_start():
    loop = Loop(lockstep=False, solve_delay=3).run(INITIAL + 5 * H)
    recs = loop.streamer.records
    assert len(recs) >= 3
    assert loop.streamer.counts["held_samples"] > 0
    # The first plan comes back after the 3rd sample following its launch: the launch sample
    # and those 3 are held.
    assert recs[0].late_samples == 4
    # Later plans were launched an epoch ahead, so they are on time.
    assert all(r.late_samples == 0 for r in recs[1:])
    assert loop.gate.counts["outside_limits"] == 0 and loop.streamer.counts["limited"] == 0


def test_a_plan_later_than_max_hold_releases_to_the_vehicle():
    loop = Loop(lockstep=False, solve_delay=10, max_hold_s=0.5)  # 5 samples at dt 0.1
    loop.run(INITIAL + 8)
    kinds = [r.kind for r in loop.replies[INITIAL:]]
    assert RELEASE in kinds
    assert loop.streamer.counts["abandoned"] >= 1
    assert loop.gate.counts["outside_limits"] == 0


def test_a_solver_that_raises_gives_a_held_input():
    loop = Loop(lockstep=True, fail=True).run(INITIAL + 2 * H)
    rec = loop.streamer.records[0]
    assert rec.status == "solver_error" and "boom" in rec.message and not rec.feasible
    held = np.array(loop.applied[INITIAL:INITIAL + H])
    # Held at the input applied over the sample before the plan (not zeros, not trim).
    np.testing.assert_array_equal(held, np.tile(loop.applied[INITIAL - 1], (H, 1)))
    assert np.abs(held[0]).max() > 0
    assert loop.gate.counts["outside_limits"] == 0


def test_disable_releases_and_enable_rearms():
    loop = Loop(lockstep=True)
    loop.run(INITIAL + H)
    loop.streamer.set_enabled(False)
    for k in range(INITIAL + H, INITIAL + H + 5):
        loop.step(k)
    assert [r.kind for r in loop.replies[-5:]] == [RELEASE] * 5
    assert loop.sources[-1] == cg.STABILISER
    loop.streamer.set_enabled(True)
    for k in range(INITIAL + H + 5, INITIAL + 2 * H):
        loop.step(k)
    assert loop.replies[-1].kind == COMMAND
    assert loop.gate.counts["watchdog_takeovers"] == 0  # releases are not takeovers


class CorruptLoop(Loop):
    """A planner whose plans break every limit (+-3 against a box of +-1, slew 0.4): the
    streamer's own limiter must keep what it sends within limits from the applied input."""

    def _solve(self, request):
        plan = self.session.plan(self.streamer.method, self.ps, request.x0, request.u_prev,
                                 request.warm_start, snapshot=request.snapshot)
        plan.u = 3.0 * np.where(np.arange(H)[:, None] % 2 == 0, 1.0, -1.0) * np.ones((H, 2))
        return self.streamer.on_solved(request, plan)


# The next plan is launched from the corrupt plan's last input (+-3, outside the box), so its
# baseline starts warn that they ramp in: expected here (and noted: the streamer plans e+1
# from plan e's last input as planned, not as limited).
@pytest.mark.filterwarnings("ignore:.*u_prev is farther than delta_max outside:RuntimeWarning")
def test_the_streamer_limits_a_plan_that_breaks_its_limits_against_the_applied_input():
    loop = CorruptLoop(lockstep=True).run(INITIAL + 2 * H)
    assert loop.streamer.counts["limited"] >= 2 * H - 1
    lo, hi = loop.ps.input_box()
    for k in range(INITIAL, len(loop.applied)):
        assert slew.within(loop.applied[k], loop.applied[k - 1], lo, hi, loop.ps.delta_max), k
    # The first command after the stabiliser is limited from the stabiliser's input, so the
    # gate never had to step in.
    assert loop.sources[INITIAL - 1] == cg.STABILISER and loop.sources[INITIAL] == cg.COMMANDED
    assert loop.gate.counts["outside_limits"] == 0


class SlowSecondLoop(Loop):
    """The first plan comes back at once, every later one ``slow`` samples after launch."""

    def __init__(self, slow, **kw):
        super().__init__(lockstep=False, **kw)
        self.slow = slow

    @property
    def solve_delay(self):
        return 0 if not self.queue or self.queue[0].epoch == 0 else self.slow

    @solve_delay.setter
    def solve_delay(self, value):
        pass


def test_a_next_plan_later_than_max_hold_releases_after_the_epoch():
    """Plan 1 is launched when plan 0 starts and is H + 10 samples late: at plan 0's end the
    streamer holds its last input for max_hold (5 samples), then releases to the vehicle."""
    loop = SlowSecondLoop(slow=H + 10, max_hold_s=0.5).run(INITIAL + 2 * H)
    first = loop.streamer.records[0]
    end = first.start_stamp_ns // loop.ns + H
    kinds = [r.kind for r in loop.replies[end:end + 7]]
    assert kinds[:5] == [COMMAND] * 5 and RELEASE in kinds[5:], kinds
    held = np.array([r.u for r in loop.replies[end:end + 5]])
    np.testing.assert_array_equal(held, np.tile(first.plan.u[-1], (5, 1)))
    assert loop.streamer.counts["abandoned"] >= 1


def test_an_answer_to_an_abandoned_request_is_ignored():
    loop = Loop(lockstep=False, solve_delay=10**6)  # nothing is solved on its own
    loop.run(INITIAL + 2)
    old = loop.queue.pop(0)
    loop.streamer.replan()
    loop.step(INITIAL + 2)  # re-arms: a new request
    new = loop.queue.pop(0)
    assert new.id != old.id
    stale = loop.session.plan(loop.streamer.method, loop.ps, old.x0, old.u_prev, snapshot=old.snapshot)
    assert loop.streamer.on_solved(old, stale) is None
    loop.step(INITIAL + 3)
    assert loop.streamer.records == []  # the stale plan did not start
    fresh = loop.session.plan(loop.streamer.method, loop.ps, new.x0, new.u_prev, snapshot=new.snapshot)
    loop.streamer.on_solved(new, fresh)
    loop.step(INITIAL + 4)
    assert len(loop.streamer.records) == 1 and loop.streamer.records[0].plan is fresh


def test_a_next_plan_that_cannot_be_launched_releases_and_rearms(monkeypatch):
    from input_design_ros.identification.checks import DataError

    loop = Loop(lockstep=True)
    loop.run(INITIAL + 5)
    real_predict = loop.session.predict

    def failing(*args, **kwargs):
        raise DataError("injected: degenerate data")

    monkeypatch.setattr(loop.session, "predict", failing)
    for k in range(INITIAL + 5, INITIAL + H + 5):  # epoch 1 starts, its successor cannot launch
        loop.step(k)
    monkeypatch.setattr(loop.session, "predict", real_predict)
    for k in range(INITIAL + H + 5, INITIAL + 3 * H):
        loop.step(k)
    kinds = [r.kind for r in loop.replies]
    assert RELEASE in kinds[INITIAL + H:]  # the epoch without a successor ended in a release
    assert any("no next plan" in r.message for r in loop.streamer.records)
    assert kinds[-1] == COMMAND and loop.gate.counts["outside_limits"] == 0  # re-armed


def test_streamer_derives_the_deadline_from_the_epoch_in_real_time_only():
    _, settings, _ = design_problem(0)
    real = epoch_settings(settings, lockstep=False)
    assert real.deadline_s == pytest.approx(DEADLINE_SHARE * settings.horizon_steps * settings.dt)
    assert epoch_settings(settings, lockstep=True).deadline_s is None
    given = dataclasses.replace(settings, deadline_s=0.01)
    assert epoch_settings(given, lockstep=False).deadline_s == 0.01


def test_a_next_plan_counts_the_epoch_in_flight():
    """Plan e+1 is solved while epoch e flies. Counting e's predicted samples (``ahead``) makes its
    predicted tr Gamma what the identifier reaches once e+1 has flown (the tr Gamma at the launch of
    e+3), on a known plant with process noise: median ratio ~1 and every epoch within [0.67, 1.5]
    (the issue's band). Without them, the same loop is pessimistic by one epoch's information
    (measured: median 1.35, up to 1.9)."""
    def ratios(ahead):
        out = []
        for seed in (0, 1):
            loop = Loop(method="sdp", lockstep=True, seed=seed, ahead=ahead).run(INITIAL + 8 * H + 1)
            rec = loop.streamer.records
            out += [rec[e].predicted_trace_gamma / rec[e + 2].trace_gamma_at_launch for e in range(1, len(rec) - 2)]
        return np.array(out)

    with_ahead, without = ratios(True), ratios(False)
    assert 0.9 < np.median(with_ahead) < 1.1 and np.all((with_ahead > 0.67) & (with_ahead < 1.5)), with_ahead
    assert np.median(without) > 1.15, without
    # What is counted: the flying plan's own inputs (replace mode) and the states the model predicts
    # for them from the measured state; the arming plan has nothing in flight.
    loop, seen = Loop(method="sdp", lockstep=True), []
    loop.streamer.submit = lambda request: (seen.append(request), loop.queue.append(request))
    loop.run(INITIAL + 3 * H + 1)
    assert seen[0].ahead is None and len(seen) >= 3
    for request in seen[1:]:
        X, U = request.ahead
        assert X.shape == (4, H) and U.shape == (2, H)
        np.testing.assert_array_equal(U.T, request.warm_start)  # warm started from the plan in flight
        assert X[:, 0].shape == request.x0.shape  # from the measured state at the flying plan's start


def test_a_plans_promise_is_judged_at_the_launch_two_epochs_on():
    # plan e flies from e+1's launch to e+2's: its reached tr Gamma is e+2's at launch; a gap in
    # the epochs (a re-arm) or the last two epochs have none
    from input_design_ros.loop.streaming import PROMISE_BAND, prediction_ratios, promise_summary

    recs = [{"epoch": e, "predicted_trace_gamma": p, "trace_gamma": g}
            for e, p, g in [(0, 4.0, 10.0), (1, 3.0, 9.0), (2, 2.0, 5.0), (3, 1.0, 2.0), (5, 1.0, 1.0),
                            (6, 9.0, 1.0), (7, 1.0, 0.5)]]
    assert prediction_ratios(recs) == [4.0 / 5.0, 3.0 / 2.0, 1.0 / 0.5]
    out = promise_summary(recs)
    assert out["prediction_ratios"] == 3 and out["prediction_ratio_median"] == pytest.approx(1.5)
    assert PROMISE_BAND == (0.67, 1.5) and out["prediction_ratio_in_band"] == pytest.approx(2 / 3)
    named = [{("trace_gamma_at_launch" if k == "trace_gamma" else k): v for k, v in r.items()}
             for r in recs]  # the streamer's own name
    assert prediction_ratios(named) == prediction_ratios(recs)
    assert promise_summary([])["prediction_ratios"] == 0


def test_a_plan_launched_ahead_prices_the_epoch_in_flights_residual(monkeypatch):
    # session.plan with ``ahead``: the sigma^2 predictor it hands the planner has the in-flight samples'
    # expected residual and degrees of freedom added (validity_model), as the information has their columns
    from input_design_ros.design.validity import QuadraticStats
    from input_design_ros.loop import session as S
    from input_design_ros.loop.session import IdentificationSession, SessionSettings

    rng = np.random.default_rng(0)
    U = rng.uniform(-1, 1, (1, 120))
    X = np.zeros((2, 121))
    for k in range(120):
        X[:, k + 1] = np.array([[0.9, 0.1], [-0.1, 0.8]]) @ X[:, k] + np.array([0.0, 0.5]) * U[0, k] \
            + 0.05 * X[1, k] ** 2 + 0.01 * rng.standard_normal(2)
    ss = SessionSettings(("a", "b"), ("u",), 0.1, x_trim=np.zeros(2), u_trim=np.zeros(1), offset="none",
                         max_kept=0, quadratic_stats=True)
    session = IdentificationSession.from_data(X, U, ss)
    seen = []
    real = S.plan_inputs

    def recording(*args, **kw):
        seen.append(kw["sigma2_model"])
        return real(*args, **kw)

    monkeypatch.setattr(S, "plan_inputs", recording)
    settings = PlanSettings(horizon_steps=10, u_min=-np.ones(1), u_max=np.ones(1), delta_max=np.ones(1), dt=0.1,
                            validity_model="quadratic")
    ahead = (X[:, -8:], U[:, -8:])
    session.plan("sdp", settings, X[:, -1], U[:, -1])
    session.plan("sdp", settings, X[:, -1], U[:, -1], ahead=ahead)
    plain, counted = seen
    sc = session.scaling
    assert counted.count == plain.count + 8
    np.testing.assert_allclose(counted.ssr, plain.after(np.vstack([sc.x(ahead[0]), sc.u(ahead[1])])).ssr)
    assert isinstance(session.snapshot().quadratic, QuadraticStats)
