"""Bounds about the plan's start (the paper's reference rules) and min-max scaling.

Checked against the reference's own formulas: throttle amplitude min(u, 0.5) of a [0, 1]
throttle, slew 0.444 x the amplitude, states boxed about the last sample."""

import numpy as np
import pytest

from input_design_ros.config import ConfigError, load_params, plan_settings
from input_design_ros.design.planner import PlanSettings
from input_design_ros.examples import CONTROL_NAMES, STATE_NAMES, example_data
from input_design_ros.relative_bounds import about_start
from input_design_ros.session import IdentificationSession, SessionSettings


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


def test_min_offset_scales_every_signal_to_the_unit_interval():
    X, U, _ = example_data(seconds=10.0, seed=2)
    s = SessionSettings(tuple(STATE_NAMES), tuple(CONTROL_NAMES), 0.1, offset="min")
    sc = IdentificationSession.from_data(X, U, s).scaling
    for scaled in (sc.x(X), sc.u(U)):
        np.testing.assert_allclose(scaled.min(axis=1), 0.0, atol=1e-12)
        np.testing.assert_allclose(scaled.max(axis=1), 1.0, atol=1e-12)


def test_the_params_file_sets_them(tmp_path):
    f = tmp_path / "p.yaml"
    f.write_text("/**:\n  ros__parameters:\n    horizon_steps: 10\n    u_min: [-1.0]\n    u_max: [1.0]\n"
                 "    u_amplitude: [0.2]\n    f_max_hz: 1.7\n    x_bounds: relative_to_last\n"
                 "    x_min: [-1.0]\n    x_max: [1.0]\n")
    ps = plan_settings(load_params(f), ["x"], ["u"], dt=1 / 15)
    assert ps.x_bounds_from_start and ps.u_amplitude.tolist() == [0.2]
    assert ps.delta_max[0] == pytest.approx(0.444 * 0.2, rel=0.01)  # from the amplitude, not the box
    f.write_text(f.read_text().replace("[0.2]", "[-0.2]"))
    with pytest.raises(ConfigError, match="u_amplitude"):
        plan_settings(load_params(f), ["x"], ["u"], dt=1 / 15)
