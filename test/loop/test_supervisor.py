"""loop/supervisor.py through the batch flight loop (experiments/flight_test.py), which runs the
planner node's and the bridge's rules sample by sample: aborts, re-arm, operator and pilot,
stop rules, fades and additive excitation (issue 20)."""

import numpy as np
import pytest

from input_design_ros.config import load_params
from input_design_ros.experiments.flight_test import fly_supervised
from input_design_ros.loop import supervisor as S
from input_design_ros.parameters import shipped_config

INF = np.inf


@pytest.fixture(scope="module")
def example():
    return load_params(shipped_config("example.yaml"), node="planner")


@pytest.fixture(scope="module")
def unstable():
    return load_params(shipped_config("unstable.yaml"), node="planner")


def outside(flight, lo, hi):
    X = flight.X[:, :-1].T
    return np.any((X < lo) | (X > hi), axis=1)


LIM = 0.25  # the two-mass example's x1 [m]: its excited flight swings to about twice this


@pytest.mark.slow
def test_a_measured_breach_releases_in_the_same_sample_and_rearms_after_the_band(example):
    lo, hi = np.array([-LIM, -INF, -INF, -INF]), np.array([LIM, INF, INF, INF])
    p = dict(example, **{"envelope.x_min": lo.tolist(), "envelope.x_max": hi.tolist(), "envelope.predict_steps": 0,
                         "envelope.rearm_s": 1.0})
    f = fly_supervised(p, 30.0)
    out = outside(f, lo, hi)
    assert out.sum() == f.breach_samples > 0
    assert f.figures["envelope_aborts"] >= 1 and f.figures["abort_latency_samples_max"] == 0
    assert not np.any(f.excited & out)  # no planner input flew a sample whose state was outside
    assert f.excited_outside_envelope == 0 and f.figures["excitation_outside_envelope"] == 0
    assert f.gate["outside_limits"] == 0 and f.applied_outside_limits == 0
    event = next(e for e in f.events if e["reason"] == S.ENVELOPE)
    assert event["state"] == "x1" and abs(event["value"]) > abs(event["limit"]) == pytest.approx(LIM)
    assert f.figures["rearms"] >= 1
    # each re-arm came only after rearm_s (10 samples) inside the band (0.8 x the limit)
    k_abort = int(round(event["t_s"] / 0.1))
    next_excited = k_abort + int(np.argmax(f.excited[k_abort:]))
    assert next_excited - k_abort >= 10
    assert np.all(np.abs(f.X[0, next_excited - 10:next_excited]) <= 0.8 * LIM + 1e-12)


@pytest.mark.slow
def test_the_predictive_check_shrinks_or_aborts_before_the_state_leaves(example):
    lo, hi = np.array([-LIM, -INF, -INF, -INF]), np.array([LIM, INF, INF, INF])
    p = dict(example, **{"envelope.x_min": lo.tolist(), "envelope.x_max": hi.tolist(), "envelope.rearm_s": 1.0})
    with_prediction = fly_supervised(p, 30.0)
    without = fly_supervised(dict(p, **{"envelope.predict_steps": 0}), 30.0)
    f = with_prediction.figures
    assert f["predicted_shrinks"] + f["aborts_predicted_envelope"] > 0
    # the lightly damped two-mass system swings on after a release (its controller is none), so
    # breaches remain, but far fewer, and with fewer aborts more of the flight is excited
    assert with_prediction.breach_samples < 0.5 * without.breach_samples
    assert with_prediction.excited.sum() > 1.5 * without.excited.sum()
    assert with_prediction.excited_outside_envelope == without.excited_outside_envelope == 0


def test_operator_abort_holds_until_enabled_and_pilot_input_hands_back(example):
    def operator(k, sup):
        if k == 120:
            sup.abort(k * 100_000_000)
        if k == 160:
            sup.enable(True, k * 100_000_000)
        if k == 220:
            sup.on_pilot(k * 100_000_000, ["f1", "f2"], [0.0, -0.3], 0.05)

    f = fly_supervised(example, 30.0, operator=operator)
    assert [e["reason"] for e in f.events] == [S.OPERATOR, S.PILOT]
    assert f.excited[100:120].all() and not f.excited[120:160].any() and f.excited[161:220].any()
    assert not f.excited[220:].any()
    assert f.figures["stopped_by"] == S.BY_OPERATOR and f.figures["excitation"] == S.ABORTED
    assert f.events[1]["state"] == "f2" and f.events[1]["value"] == -0.3


def test_stop_rule_stops_at_the_target_and_fades_out(example):
    p = dict(example, **{"stop.trace_gamma": 4e-5, "fade_s": 1.0})
    f = fly_supervised(p, 30.0)
    fig = f.figures
    assert fig["stopped_by"] == S.BY_TARGET and fig["stop_reason"] == "trace_gamma"
    assert [e["reason"] for e in f.events] == [S.TARGET] and fig["aborts"] == 0  # said, not an abort
    k_met = int(round(fig["target_met_s"] / 0.1))
    assert f.excited[k_met - 1] and not f.excited[k_met + 10:].any()
    assert fig["time_to_target_s"] == 0.0
    assert f.applied_outside_limits == 0  # the fade-out within the box and slew limit the whole way


def test_the_fade_in_starts_from_the_input_the_vehicle_flew(example):
    f = fly_supervised(dict(example, fade_s=2.0), 12.0)
    k0 = int(np.argmax(f.excited))
    first = f.U[:, k0]
    assert np.allclose(first, f.U[:, k0 - 1], atol=0.12)  # amplitude 0 at the first excited sample
    spread = [np.abs(f.U[:, k0 + j] - first).max() for j in (5, 25)]
    assert spread[0] < spread[1]


def test_additive_identifies_the_unstable_plant_inside_the_envelope(unstable):
    lo, hi = np.array([-4, -0.08, -0.3, -0.15]), np.array([4, 0.08, 0.3, 0.15])
    p = dict(unstable, **{"envelope.x_min": lo.tolist(), "envelope.x_max": hi.tolist(), "excitation": "additive"})
    f = fly_supervised(p, 60.0)
    assert f.breach_samples == 0 and f.events == []
    assert f.excited.sum() > 300
    assert f.final_truth_rmse < 0.5 * f.initial_truth_rmse
    assert f.gate["outside_limits"] == 0 and f.applied_outside_limits == 0


def test_failed_plans_abort(example):
    # a state bound no flight of the swinging two-mass system can meet: every plan is infeasible
    p = dict(example, x_bounds="relative_to_trim", x_trim=[0, 0, 0, 0], x_min=[-0.001, -9, -9, -9],
             x_max=[0.001, 9, 9, 9], **{"abort.failed_epochs": 2, "envelope.rearm_s": 0.0})
    f = fly_supervised(p, 20.0)
    assert [e["status"] for e in f.epochs] == ["infeasible", "infeasible"]
    assert [e["reason"] for e in f.events] == [S.FAILED_PLANS]
    k = int(round(f.events[0]["t_s"] / 0.1))
    assert not f.excited[k:].any()  # released at the second failed epoch's start, and not re-armed
    assert f.figures["stopped_by"] == S.BY_ABORT


def _amplitude_run(example, k_off, fade_s=3.0, **extra):
    """The flight with the operator's off at sample k_off (None: never)."""
    def operator(k, sup):
        if k == k_off:
            sup.enable(False, k * 100_000_000)

    return fly_supervised(dict(example, fade_s=fade_s, **extra), 20.0, operator=operator)


def test_a_fade_out_starts_from_the_amplitude_it_is_at(example):
    """Review of issue 20: switched off during the fade-in, the excitation must not jump back to full."""
    base = _amplitude_run(example, None)
    k0 = int(np.argmax(base.excited))  # the first excited sample; the fade-in lasts 30 samples
    off = _amplitude_run(example, k0 + 3)
    # while the base flight keeps fading in, the switched-off one only moves toward its start input
    dev_base = np.abs(base.U[:, k0 + 3:k0 + 10] - base.U[:, [k0]]).max()
    dev_off = np.abs(off.U[:, k0 + 3:k0 + 10] - off.U[:, [k0]]).max()
    assert dev_off <= dev_base
    assert not off.excited[k0 + 3 + 30:].any() and off.figures["stopped_by"] == S.BY_OPERATOR


def test_an_automatic_abort_during_a_fade_out_ends_the_stop_it_interrupted(example):
    """Review of issue 20: an operator's off that is fading out must not become an automatic
    abort that re-arms by itself."""
    lo, hi = np.array([-LIM, -INF, -INF, -INF]), np.array([LIM, INF, INF, INF])
    p = {"envelope.x_min": lo.tolist(), "envelope.x_max": hi.tolist(), "envelope.rearm_s": 1.0}
    f = _amplitude_run(example, 78, **p)
    assert f.figures["stopped_by"] == S.BY_OPERATOR and f.figures["excitation"] == S.OFF
    assert not f.excited[78 + 30:].any()
    k_later = [int(round(e["t_s"] / 0.1)) for e in f.events if e["t_s"] > 7.8]
    assert k_later  # an automatic abort came during the fade-out (and did not re-arm)


def test_enable_after_a_met_target_excites_again(example):
    def operator(k, sup):
        if k == 200:
            sup.enable(True, k * 100_000_000)

    f = fly_supervised(dict(example, **{"stop.trace_gamma": 4e-5}), 30.0, operator=operator)
    k_met = int(round(f.figures["target_met_s"] / 0.1))
    assert k_met < 200 and not f.excited[k_met:200].any() and f.excited[200:].any()
    assert [e["reason"] for e in f.events] == [S.TARGET]  # the rule has had its say: no second stop


def test_additive_needs_a_state_model(unstable):
    from input_design_ros.config import ConfigError

    with pytest.raises(ConfigError, match="least-squares"):
        fly_supervised(dict(unstable, excitation="additive", model="dmdc"), 5.0)


@pytest.mark.slow
def test_holding_still_by_choice_is_not_a_failed_plan(example, monkeypatch):
    # every plan comes back held (design/holding.py: predicted worse than holding the last input), and
    # the hold breaks the plan's own constraints: neither counts toward abort.failed_epochs
    from input_design_ros.design.holding import HELD
    from input_design_ros.loop.session import IdentificationSession

    real = IdentificationSession.plan

    def held(self, *args, **kw):
        plan = real(self, *args, **kw)
        plan.u[:] = plan.u[0]
        plan.hold_verdict, plan.feasible = HELD, False
        return plan

    monkeypatch.setattr(IdentificationSession, "plan", held)
    f = fly_supervised(dict(example, **{"abort.failed_epochs": 2}), 20.0)
    assert len(f.epochs) >= 3 and all(e["hold_verdict"] == HELD for e in f.epochs)
    assert f.events == [] and f.figures["stopped_by"] != S.BY_ABORT


@pytest.mark.slow
def test_over_the_vehicles_controller_a_held_plan_is_no_perturbation(unstable, monkeypatch):
    # additive excitation with every plan held (design/holding.py): the vehicle flies exactly what its
    # controller flies with the excitation off; the same plans not held do perturb it
    from input_design_ros.design.holding import HELD
    from input_design_ros.loop.session import IdentificationSession

    p = dict(unstable, excitation="additive")
    off = fly_supervised(dict(p, enabled=False), 30.0)
    flown = fly_supervised(p, 30.0)
    real = IdentificationSession.plan

    def held(self, *args, **kw):
        plan = real(self, *args, **kw)
        plan.u[:] = plan.u[0]
        plan.hold_verdict = HELD
        return plan

    monkeypatch.setattr(IdentificationSession, "plan", held)
    f = fly_supervised(p, 30.0)
    assert f.epochs and all(e["hold_verdict"] == HELD for e in f.epochs)
    np.testing.assert_array_equal(f.X, off.X)
    np.testing.assert_array_equal(f.U, off.U)
    assert np.abs(flown.X - off.X).max() > 0.1
