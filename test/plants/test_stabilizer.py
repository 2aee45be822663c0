"""plants/stabilizer.py on known linear plants: stable ones keep a zero gain, an unstable one
(config/unstable.yaml) gets an LQR whose closed loop is stable, and its initial flight stays in
the envelope the open-loop plant leaves within seconds."""

from __future__ import annotations

import numpy as np
import pytest
from support.fields import LATENT

from input_design_ros.config import load_params
from input_design_ros.parameters import CONFIG_DIR
from input_design_ros.plants.factory import PlantConfigError, fly_initial_data, make_plant, make_stabilizer
from input_design_ros.plants.stabilizer import reach_deviation, spectral_radius

UNSTABLE = CONFIG_DIR / "unstable.yaml"


@pytest.fixture(scope="module")
def unstable_params() -> dict:
    return load_params(UNSTABLE, node="sim_bridge")


def _plant_section(params: dict) -> dict:
    return {k[len("plant."):]: v for k, v in params.items() if k.startswith("plant.")}


@pytest.fixture
def unstable(unstable_params):
    return make_plant(_plant_section(unstable_params), seed=0)


def test_the_unstable_plant_has_one_diverging_mode(unstable):
    eig = np.linalg.eigvals(unstable.truth()[0])
    outside = eig[np.abs(eig) >= 1]
    assert outside.size == 1 and outside.imag == 0 and 1.03 < outside.real[0] < 1.06
    assert np.abs(eig[np.abs(eig) < 1]).max() < 0.999  # the rest asymptotically stable
    assert unstable.state_names == ("vt", "alpha", "q", "theta")
    assert unstable.control_names == ("elevator", "flap") and unstable.dt == 0.1


def test_an_unstable_plant_gets_an_lqr_that_stabilises_it(unstable_params, unstable):
    lqr = make_stabilizer(unstable)
    assert lqr.K.shape == (2, 4) and np.abs(lqr.K).max() > 0
    # every closed-loop pole inside the unit circle; the config's typical deviation leaves the
    # airspeed mode slow on purpose (|pole| ~0.99), the pitch modes fast
    assert np.abs(lqr.closed_loop_poles).max() < 1.0
    assert np.sort(np.abs(lqr.closed_loop_poles))[-2] < 0.95
    np.testing.assert_array_equal(lqr.x_ref, unstable.x_trim)
    # On the plant itself: an alpha upset of 0.05 rad, noise off, decays under the LQR alone
    # (and within the limits) but grows without it.
    upset = make_plant(dict(_plant_section(unstable_params), noise_std=0.0, x0=[0.0, 0.05, 0.0, 0.0]))
    x = upset.reset()
    for _ in range(100):  # 10 s
        x = upset.step(lqr(x))
        assert not upset.last_clamped
    assert np.abs(x[1:]).max() < 1e-3  # the pitch modes settle; the airspeed mode is slow by design
    assert abs(x[0]) < 0.5
    x = upset.reset()
    for _ in range(100):
        x = upset.step(np.zeros(2))
    assert abs(x[1]) > 1.0


def test_the_initial_flight_stays_in_the_envelope_the_open_loop_plant_leaves(unstable_params, unstable):
    seconds = unstable_params["initial_flight.seconds"]
    share = unstable_params["initial_flight.excitation"]
    x_min, x_max = np.array(unstable_params["x_min"]), np.array(unstable_params["x_max"])
    lqr = make_stabilizer(unstable)
    for seed in range(4):
        X, U = fly_initial_data(unstable, seconds, share, seed, controller=lqr)
        dev = X - unstable.x_trim[:, None]
        assert np.all(dev.min(axis=1) > x_min) and np.all(dev.max(axis=1) < x_max), seed  # within the bounds
        assert np.all(np.abs(U).max(axis=1) < unstable.u_max)  # never at the limits: the LQR has margin
        Xo, _ = fly_initial_data(unstable, seconds, share, seed, controller=lambda x: np.zeros(2))
        devo = np.abs(Xo - unstable.x_trim[:, None]).max(axis=1)
        assert np.all(devo > 10 * x_max), seed  # open loop: far outside every bound
    assert unstable_params["min_samples"] == round(seconds / unstable.dt)  # the first fit after it


def test_stabilizer_type_and_typical_deviation(unstable_params):
    section = _plant_section(unstable_params)
    none = make_stabilizer(make_plant(dict(section, **{"stabilizer.type": "none"})))
    assert not none.K.any()
    # Larger typical deviations weigh the states less: a gentler gain, slower poles.
    gentle = make_stabilizer(make_plant(dict(section, **{"stabilizer.typical_deviation": [5.0, 1.0, 2.0, 1.0]})))
    firm = make_stabilizer(make_plant(dict(section, **{"stabilizer.typical_deviation": 0.01})))
    assert np.linalg.norm(gentle.K) < np.linalg.norm(firm.K)
    assert np.abs(gentle.closed_loop_poles).max() > np.abs(firm.closed_loop_poles).max()
    assert np.abs(gentle.closed_loop_poles).max() < 1.0
    # A stable plant keeps its zero gain under auto, and gets an LQR when asked (bare string).
    assert not make_stabilizer(make_plant({"kind": "example"})).K.any()
    lqr = make_stabilizer(make_plant({"kind": "example", "stabilizer": "lqr"}))
    assert np.abs(lqr.K).max() > 0 and np.abs(lqr.closed_loop_poles).max() < 1.0


def test_the_stabilizer_needs_limits_and_a_reachable_unstable_mode():
    with pytest.raises(PlantConfigError, match=r"plant.stabilizer: .*\['u0'\].*u_min / u_max"):
        make_stabilizer(make_plant({"kind": "linear", "A": [[1.05]], "B": [[1.0]]}))
    # The unstable state (1.1) is not reached by the input.
    hidden = make_plant({"kind": "linear", "A": [[1.1, 0.0], [0.0, 0.5]], "B": [[0.0], [1.0]],
                         "u_min": -1.0, "u_max": 1.0})
    with pytest.raises(PlantConfigError, match="cannot be stabilised"):
        make_stabilizer(hidden)


def test_reach_deviation_of_a_double_integrator():
    """Position and velocity a unit input reaches in k steps, against the hand-worked sums."""
    dt, steps = 0.1, 5
    A = np.array([[1.0, dt], [0.0, 1.0]])
    B = np.array([[dt**2 / 2], [dt]])
    # A^k B = [dt^2 (k + 1/2), dt]: sums of squares over k < steps.
    expected = np.sqrt([sum((dt**2 * (k + 0.5)) ** 2 for k in range(steps)), steps * dt**2])
    np.testing.assert_allclose(reach_deviation(A, B, np.array([2.0]), steps), 2.0 * expected, rtol=1e-12)
    unreached = reach_deviation(np.diag([0.5, 0.9]), np.array([[1.0], [0.0]]), np.array([1.0]), 3)
    assert np.isfinite(unreached[0]) and unreached[1] == np.inf  # weight 0 on what no input moves


def test_an_unstable_field_plant_is_stabilised_in_its_latent_state():
    cfg = dict(LATENT, A=[[1.04, -0.2], [0.2, 1.04]], field_shape=[4, 5])
    plant = make_plant(cfg)
    lqr = make_stabilizer(plant)
    assert lqr.K.shape == (1, 20)
    A, B = plant.truth()
    assert spectral_radius(A) > 1 > spectral_radius(A - B @ (lqr.K @ plant.modes))  # the lifted gain
    X, _ = fly_initial_data(plant, 20.0, 0.5, 0, controller=lqr)
    assert np.abs(X).max() < 10.0
