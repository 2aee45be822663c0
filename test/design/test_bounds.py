"""The bounds of design/bounds.py: the state envelope of the data (envelope_bounds, within_envelope) and the
bounds about the plan's start (about_start).

The envelope is checked against numpy over the samples themselves, and the property against a plan that,
without it, leaves that range (so the test fails if the feature is removed).  The bounds about the start
are checked against the reference's own formulas: throttle amplitude min(u, 0.5) of a [0, 1] throttle, slew
0.444 x the amplitude, states boxed about the last sample."""

import dataclasses

import numpy as np
import pytest

from input_design_ros.design.bounds import about_start, envelope_bounds, within_envelope
from input_design_ros.design.planner import PlanSettings
from input_design_ros.loop.session import IdentificationSession, SessionSettings
from input_design_ros.plants.two_mass import CONTROL_NAMES, STATE_NAMES, example_data

# -- x_envelope: the planned states keep to the range of the states the model was fitted on ------------------------

def test_envelope_bounds_scale_about_the_centre():
    lo, hi = np.array([-1.0, 2.0]), np.array([3.0, 2.0])
    np.testing.assert_allclose(envelope_bounds(lo, hi, 1.0), (lo, hi))
    np.testing.assert_allclose(envelope_bounds(lo, hi, 1.5), ([-2.0, 2.0], [4.0, 2.0]))
    with pytest.raises(ValueError):
        envelope_bounds(hi, lo, 1.0)
    with pytest.raises(ValueError):
        envelope_bounds(lo, hi, 0.0)


def plan_settings_(**kw):
    base = dict(horizon_steps=30, u_min=np.array([-1.0, -1.0]), u_max=np.array([1.0, 1.0]),
                delta_max=np.array([0.3, 0.3]), dt=0.1, beta=0.0)
    return PlanSettings(**{**base, **kw})


def test_within_envelope_intersects_and_a_configured_box_outside_wins():
    s = plan_settings_(x_min=np.array([-np.inf, 0.0, -5.0, 10.0]), x_max=np.array([np.inf, 0.5, 5.0, 20.0]),
                       x_envelope=1.0)
    lo, hi = np.array([-1.0, -1.0, -1.0, -1.0]), np.array([1.0, 1.0, 1.0, 1.0])
    out = within_envelope(s, lo, hi)
    np.testing.assert_array_equal(out.x_min, [-1.0, 0.0, -1.0, 10.0])
    np.testing.assert_array_equal(out.x_max, [1.0, 0.5, 1.0, 20.0])  # x4's box [10, 20] misses it
    assert within_envelope(dataclasses.replace(s, x_envelope=0.0), lo, hi) is not out


@pytest.fixture(scope="module")
def small_flight():
    # Weak excitation: a full-limit plan then drives the states well beyond what was seen.
    X, U, plant = example_data(seconds=10.0, seed=5, amplitude=0.1)
    return X, U


def session_settings(**kw):
    return SessionSettings(tuple(STATE_NAMES), tuple(CONTROL_NAMES), 0.1, **kw)


@pytest.mark.parametrize("method", ["sdp", "lp", "auto"])
def test_a_plan_keeps_its_predicted_states_within_the_envelope(small_flight, method):
    X, U = small_flight
    session = IdentificationSession.from_data(X, U, session_settings())
    lo, hi = session.envelope()
    free = session.plan(method, plan_settings_(), X[:, -1], U[:, -1])
    outside = np.maximum(free.x - hi, lo - free.x).max()
    assert outside > 0.2 * (hi - lo).max(), "the test needs a plan that leaves the envelope without the bound"
    bounded = session.plan(method, plan_settings_(x_envelope=1.0), X[:, -1], U[:, -1])
    assert bounded.feasible, bounded.message
    tol = 1e-6 * (hi - lo)
    assert np.all(bounded.x[1:] >= lo - tol) and np.all(bounded.x[1:] <= hi + tol)
    assert bounded.objective > free.objective  # the bound costs information: it is active


# -- about_start: bounds about the plan's start (the paper's reference rules) and min-max scaling ------------------

def settings(**kw):
    base = dict(horizon_steps=20, u_min=np.array([-1.0, 0.0]), u_max=np.array([1.0, 1.0]),
                delta_max=np.array([0.2, 0.4]), dt=0.1, u_amplitude=np.array([0.1, 0.5]))
    return PlanSettings(**{**base, **kw})


@pytest.mark.parametrize("throttle", [0.05, 0.3, 0.5, 0.8])
def test_input_amplitude_is_the_references_rule(throttle):
    u_prev = np.array([0.2, throttle])
    out = about_start(settings(), np.zeros(4), u_prev)
    # a surface: +-0.1 about its last value; the [0, 1] throttle: +-min(u, 0.5), capped by 1 - u
    amp = min(throttle, 0.5, 1.0 - throttle)
    np.testing.assert_allclose(out.u_min, [0.1, throttle - amp])
    np.testing.assert_allclose(out.u_max, [0.3, throttle + amp])
    np.testing.assert_allclose(out.delta_max, [0.2, 0.4 * amp / 0.5])  # the slew shrinks with it
    assert out.u_amplitude is None and not out.u_bounds_relative


def test_a_last_input_outside_the_box_keeps_the_box():
    out = about_start(settings(), np.zeros(4), np.array([1.5, 0.5]))
    np.testing.assert_allclose([out.u_min[0], out.u_max[0]], [-1.0, 1.0])
    np.testing.assert_allclose(out.delta_max[0], 0.2)


def test_states_are_boxed_about_the_first_state():
    x0 = np.array([1.0, -2.0, 0.5, 0.0])
    s = settings(u_amplitude=None, x_min=np.array([-1.0, -np.inf, -0.1, -0.2]),
                 x_max=np.array([2.0, np.inf, 0.1, 0.2]), x_bounds_from_start=True)
    out = about_start(s, x0, np.zeros(2))
    np.testing.assert_allclose(out.x_min, [0.0, -np.inf, 0.4, -0.2])
    np.testing.assert_allclose(out.x_max, [3.0, np.inf, 0.6, 0.2])
    plain = settings(u_amplitude=None)
    assert about_start(plain, x0, np.zeros(2)) is plain  # neither rule set: untouched


def test_a_plan_keeps_to_the_amplitude_about_its_last_input():
    X, U, _ = example_data(seconds=10.0, seed=2)
    s = SessionSettings(tuple(STATE_NAMES), tuple(CONTROL_NAMES), 0.1)
    session = IdentificationSession.from_data(X, U, s)
    u_prev = np.array([0.6, -0.3])
    ps = PlanSettings(horizon_steps=20, u_min=np.array([-1.0, -1.0]), u_max=np.array([1.0, 1.0]),
                      delta_max=np.array([0.1, 0.1]), dt=0.1, u_amplitude=np.array([0.2, 0.2]))
    for method in ("sdp", "lp", "multisine", "random"):
        plan = session.plan(method, ps, X[:, -1], u_prev)
        assert np.all(np.abs(plan.u - u_prev) <= 0.2 + 1e-9), method
        free = session.plan(method, PlanSettings(**{**ps.__dict__, "u_amplitude": None}), X[:, -1], u_prev)
        assert np.abs(free.u - u_prev).max() > 0.25, f"{method}: the test needs a plan that uses more without it"


