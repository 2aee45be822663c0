"""x_envelope: the planned states keep to the range of the states the model was fitted on.

The envelope is checked against numpy over the samples themselves, and the property against
a plan that, without it, leaves that range (so the test fails if the feature is removed)."""

import dataclasses

import numpy as np
import pytest

from input_design_ros.config import ConfigError, load_params, plan_settings
from input_design_ros.design.planner import PlanSettings
from input_design_ros.envelope import envelope_bounds, within_envelope
from input_design_ros.examples import CONTROL_NAMES, STATE_NAMES, example_data
from input_design_ros.session import IdentificationSession, SessionSettings


@pytest.fixture(scope="module")
def small_flight():
    # Weak excitation: a full-limit plan then drives the states well beyond what was seen.
    X, U, plant = example_data(seconds=10.0, seed=5, amplitude=0.1)
    return X, U


def session_settings(**kw):
    return SessionSettings(tuple(STATE_NAMES), tuple(CONTROL_NAMES), 0.1, **kw)


def plan_settings_(**kw):
    base = dict(horizon_steps=30, u_min=np.array([-1.0, -1.0]), u_max=np.array([1.0, 1.0]),
                delta_max=np.array([0.3, 0.3]), dt=0.1, beta=0.0)
    return PlanSettings(**{**base, **kw})


def test_envelope_bounds_scale_about_the_centre():
    lo, hi = np.array([-1.0, 2.0]), np.array([3.0, 2.0])
    np.testing.assert_allclose(envelope_bounds(lo, hi, 1.0), (lo, hi))
    np.testing.assert_allclose(envelope_bounds(lo, hi, 1.5), ([-2.0, 2.0], [4.0, 2.0]))
    with pytest.raises(ValueError):
        envelope_bounds(hi, lo, 1.0)
    with pytest.raises(ValueError):
        envelope_bounds(lo, hi, 0.0)


def test_within_envelope_intersects_and_a_configured_box_outside_wins():
    s = plan_settings_(x_min=np.array([-np.inf, 0.0, -5.0, 10.0]), x_max=np.array([np.inf, 0.5, 5.0, 20.0]),
                       x_envelope=1.0)
    lo, hi = np.array([-1.0, -1.0, -1.0, -1.0]), np.array([1.0, 1.0, 1.0, 1.0])
    out = within_envelope(s, lo, hi)
    np.testing.assert_array_equal(out.x_min, [-1.0, 0.0, -1.0, 10.0])
    np.testing.assert_array_equal(out.x_max, [1.0, 0.5, 1.0, 20.0])  # x4's box [10, 20] misses it
    assert within_envelope(dataclasses.replace(s, x_envelope=0.0), lo, hi) is not out


def test_session_envelope_is_the_range_of_every_state_seen(small_flight):
    X, U = small_flight
    live = IdentificationSession(session_settings(min_samples=20))
    assert live.envelope() is None
    half = U.shape[1] // 2
    for t in range(half):
        live.add(X[:, t], U[:, t], X[:, t + 1])
    live.add_block(X[:, half:], U[:, half:])
    lo, hi = live.envelope()
    np.testing.assert_array_equal(lo, X.min(axis=1))
    np.testing.assert_array_equal(hi, X.max(axis=1))
    batch = IdentificationSession.from_data(X, U, session_settings())
    np.testing.assert_array_equal(batch.snapshot().envelope[0], X.min(axis=1))
    live.reset()
    assert live.envelope() is None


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


def test_x_envelope_is_read_from_the_params_file(tmp_path):
    f = tmp_path / "p.yaml"
    f.write_text("/**:\n  ros__parameters:\n    horizon_steps: 10\n    u_min: [-1.0]\n    u_max: [1.0]\n"
                 "    delta_max: [0.5]\n    x_envelope: 1.5\n")
    assert plan_settings(load_params(f), ["x"], ["u"], dt=0.1).x_envelope == 1.5
    f.write_text(f.read_text().replace("1.5", "-1.0"))
    with pytest.raises(ConfigError, match="x_envelope"):
        plan_settings(load_params(f), ["x"], ["u"], dt=0.1)
