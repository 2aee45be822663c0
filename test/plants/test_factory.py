"""Plant factory: every kind builds, linear plants step exactly, errors name the field (field
plants' too), ``plant_info`` serialises (with the truth where there is one), JSBSim's wind and
turbulence start after a calm trim, and the step-wise initial flight is the batch one bit for bit."""

from __future__ import annotations

import json

import numpy as np
import pytest
import yaml
from support.fields import LATENT
from support.plants import fly_stepwise

from input_design_ros.plants.factory import (
    InitialFlight,
    PlantConfigError,
    fly_initial_data,
    make_plant,
    make_stabilizer,
    plant_info,
)
from input_design_ros.plants.linear import LinearPlant
from input_design_ros.plants.two_mass import STATE_NAMES, two_mass_model

A2 = [[0.9, 0.1], [-0.2, 0.8]]
B2 = [[0.0], [0.5]]
INFO_KEYS = {"kind", "state_names", "control_names", "dt", "x_trim", "u_trim", "u_min", "u_max", "truth_A", "truth_B"}
M_PER_FT = 0.3048  # international foot


@pytest.fixture(scope="module")
def c172p():
    # Noise and turbulence on, so the flight test also checks that both forms draw the plant's
    # random numbers in the same order; the dotted keys are what a ROS params file gives.
    return make_plant({"kind": "jsbsim", "aircraft": "c172p", "design_rate_hz": 10.0,
                       "measurement_noise_std": 1e-3, "turbulence.type": "milspec",
                       "turbulence.windspeed_20ft_mps": 4.0, "turbulence.severity": 2}, seed=5)


# -- building ------------------------------------------------------------------------------

def test_jsbsim_is_the_default_kind():
    plant = make_plant({"aircraft": "c172p", "compute_truth": False}, seed=1)
    assert plant.kind == "jsbsim" and plant.aircraft == "c172p" and plant.dt == pytest.approx(0.1)


def test_dotted_keys_nest_for_jsbsim(c172p):
    assert c172p.config.turbulence == {"type": "milspec", "windspeed_20ft_mps": 4.0, "severity": 2}
    assert c172p.config.seed == 5  # the factory's seed argument wins


def test_example_plant_builds():
    plant = make_plant({"kind": "example", "noise_std": 0.0}, seed=2)
    A, B = two_mass_model()
    np.testing.assert_array_equal(plant.truth()[0], A)
    assert plant.kind == "example" and plant.state_names == STATE_NAMES and plant.noise_std == 0.0
    assert make_plant({"kind": "example"}).noise_std == 0.01


def _steps_exactly(plant: LinearPlant, A, B, x0) -> None:
    A, B = np.asarray(A, float), np.asarray(B, float)
    x = plant.reset()
    np.testing.assert_array_equal(x, x0)
    for u in np.random.default_rng(0).uniform(-1, 1, (20, B.shape[1])):
        expected = A @ x + B @ u
        x = plant.step(u)
        np.testing.assert_array_equal(x, expected)
        assert not plant.last_clamped


def test_linear_plant_from_lists_steps_exactly():
    plant = make_plant({"kind": "linear", "A": A2, "B": B2, "dt": 0.05, "u_min": -2.0, "u_max": 2.0,
                        "state_names": ["pos", "vel"], "control_names": ["force"], "x0": [1.0, -0.5]})
    assert plant.kind == "linear" and plant.dt == 0.05
    assert plant.state_names == ("pos", "vel") and plant.control_names == ("force",)
    np.testing.assert_array_equal(plant.u_min, [-2.0]) and np.testing.assert_array_equal(plant.u_max, [2.0])
    _steps_exactly(plant, A2, B2, [1.0, -0.5])


def test_linear_plant_from_flat_row_major_lists():
    """ROS parameters cannot nest lists: A as n*n and B as n*m numbers, row-major."""
    plant = make_plant({"kind": "linear", "A": [0.9, 0.1, -0.2, 0.8], "B": [0.0, 0.5]})
    np.testing.assert_array_equal(plant.A, A2)
    np.testing.assert_array_equal(plant.B, B2)


def test_linear_plant_from_npz_steps_exactly(tmp_path):
    A, B = two_mass_model()
    path = tmp_path / "model.npz"
    np.savez(path, A=A, B=B)
    plant = make_plant({"kind": "linear", "npz": str(path), "noise_std": 0.0, "dt": 0.1})
    assert plant.state_names == ("x0", "x1", "x2", "x3") and plant.control_names == ("u0", "u1")
    _steps_exactly(plant, A, B, np.zeros(4))


# -- errors --------------------------------------------------------------------------------

@pytest.mark.parametrize("params, field", [
    ({"kind": "quadrotor"}, "plant.kind"),
    ({"kind": "linear", "A": A2}, "plant.B"),
    ({"kind": "linear"}, "plant.A and plant.B"),
    ({"kind": "linear", "A": [[1.0, 0.0]], "B": [[1.0]]}, "plant.A must be square"),
    ({"kind": "linear", "A": [1.0, 2.0, 3.0], "B": [1.0]}, "plant.A"),
    ({"kind": "linear", "A": [[1.0, "x"], [0.0, 1.0]], "B": B2}, "plant.A"),
    ({"kind": "linear", "A": A2, "B": [[1.0], [2.0], [3.0]]}, "plant.B must have one row per state"),
    ({"kind": "linear", "A": A2, "B": [1.0, 2.0, 3.0]}, "plant.B"),
    ({"kind": "linear", "A": A2, "B": B2, "C": [[1.0, 0.0]]}, "plant.C"),
    ({"kind": "linear", "A": A2, "B": B2, "npz": "m.npz"}, "not both"),
    ({"kind": "linear", "A": A2, "B": B2, "noise_std": -1}, "plant.noise_std"),
    ({"kind": "linear", "A": A2, "B": B2, "dt": 0}, "plant.dt"),
    ({"kind": "linear", "A": A2, "B": B2, "u_max": [1.0, 2.0]}, "plant.u_max"),
    ({"kind": "linear", "A": A2, "B": B2, "u_min": 1.0, "u_max": 0.0}, "plant.u_min"),
    ({"kind": "linear", "A": A2, "B": B2, "state_names": ["a"]}, "plant.state_names"),
    ({"kind": "linear", "A": A2, "B": B2, "x0": [0.0]}, "plant.x0"),
    ({"kind": "example", "aircraft": "f16"}, "plant.aircraft"),
    ({"kind": "example", "noise_std": "loud"}, "plant.noise_std"),
    ({"kind": "linear", "A": A2, "B": B2, "foo.bar": 1}, "plant.foo.bar"),
    # the disturbance and stabiliser sections, nested or dotted
    ({"kind": "linear", "A": A2, "B": B2, "disturbance.std": -0.1}, "plant.disturbance.std must be finite"),
    ({"kind": "linear", "A": A2, "B": B2, "disturbance.std": [0.1, 0.1, 0.1]},
     "plant.disturbance.std must be a number or 2"),
    ({"kind": "linear", "A": A2, "B": B2, "disturbance": {"std": "gusty"}}, "plant.disturbance.std"),
    ({"kind": "linear", "A": A2, "B": B2, "disturbance.tau_s": -1.0}, "plant.disturbance.tau_s"),
    ({"kind": "linear", "A": A2, "B": B2, "disturbance.seed": 3}, "plant.disturbance.seed"),
    ({"kind": "linear", "A": A2, "B": B2, "disturbance": 0.1}, "plant.disturbance must be a mapping"),
    ({"kind": "linear", "A": A2, "B": B2, "disturbance": {"std": 0.1}, "disturbance.tau_s": 1.0}, "given both"),
    ({"kind": "example", "disturbance": {"std": [0.1, -0.1, 0.0, 0.0]}}, "plant.disturbance.std"),
    ({"kind": "linear", "A": A2, "B": B2, "stabilizer.type": "pid"}, "plant.stabilizer.type"),
    ({"kind": "linear", "A": A2, "B": B2, "stabilizer": {"typical_deviation": 0.0}},
     "plant.stabilizer.typical_deviation"),
    ({"kind": "linear", "A": A2, "B": B2, "stabilizer.gain": 2.0}, "plant.stabilizer.gain"),
])
def test_errors_name_the_field(params, field):
    with pytest.raises(PlantConfigError) as err:
        make_plant(params)
    assert field in str(err.value)
    assert isinstance(err.value, ValueError)  # so the CLI reports it as one line


def test_npz_errors_name_the_file_and_the_arrays(tmp_path):
    with pytest.raises(PlantConfigError, match="plant.npz: cannot read"):
        make_plant({"kind": "linear", "npz": str(tmp_path / "missing.npz")})
    np.savez(tmp_path / "half.npz", A=np.eye(2))
    with pytest.raises(PlantConfigError, match=r"plant.npz: .*half.npz has no array\(s\) \['B'\]"):
        make_plant({"kind": "linear", "npz": str(tmp_path / "half.npz")})


@pytest.mark.parametrize("extra, match", [
    ({"field_shape": [0, 4]}, "positive"),
    ({"field_shape": "big"}, "rows, cols"),
    ({"field_shape": [1, 1]}, "fewer values"),
    ({"field_shape": [4, 4], "x0": [0.0] * 16}, "plant.x0"),
])
def test_bad_field_configs_say_what_to_fix(extra, match):
    with pytest.raises(PlantConfigError, match=match):
        make_plant(dict(LATENT, **extra))


def test_jsbsim_config_errors_are_plant_config_errors():
    with pytest.raises(PlantConfigError, match="unknown JSBSim plant config key"):
        make_plant({"kind": "jsbsim", "aircraft": "c172p", "altitude": 1000})
    with pytest.raises(PlantConfigError, match="plant.turbulence is given both"):
        make_plant({"aircraft": "c172p", "turbulence": {"type": "none"}, "turbulence.severity": 1})
    with pytest.raises(PlantConfigError, match=r"wind: unknown key\(s\) \['west_mps'\]"):
        make_plant({"aircraft": "c172p", "compute_truth": False, "wind.west_mps": 3.0})
    with pytest.raises(PlantConfigError, match="wind.down_mps must be a finite speed"):
        make_plant({"aircraft": "c172p", "compute_truth": False, "wind.down_mps": float("nan")})


def test_the_stabilizer_section_takes_a_bare_type_beside_dotted_keys():
    """A ROS params file may hold plant.stabilizer: lqr and plant.stabilizer.typical_deviation."""
    plant = make_plant({"kind": "linear", "A": A2, "B": B2, "stabilizer": "lqr", "stabilizer.typical_deviation": 2.0})
    assert plant.stabilizer_settings.type == "lqr" and plant.stabilizer_settings.typical_deviation == (2.0, 2.0)
    with pytest.raises(PlantConfigError, match="given both"):
        make_plant({"kind": "linear", "A": A2, "B": B2, "stabilizer": "lqr", "stabilizer.type": "none"})


def test_initial_flight_needs_finite_limits():
    plant = make_plant({"kind": "linear", "A": A2, "B": B2, "control_names": ["force"]})
    with pytest.raises(ValueError, match=r"\['force'\].*u_min / u_max"):
        InitialFlight(plant, 1.0, 0.5, 0, controller=make_stabilizer(plant))


# -- stabiliser and plant_info -------------------------------------------------------------

def test_make_stabilizer(c172p):
    lqr = make_stabilizer(c172p)
    assert np.abs(lqr.K).max() > 0 and np.abs(lqr.closed_loop_poles).max() < 1.0
    np.testing.assert_array_equal(lqr.x_ref, c172p.x_trim)
    example = make_plant({"kind": "example"})
    zero = make_stabilizer(example)
    assert zero.K.shape == (2, 4) and not zero.K.any()
    np.testing.assert_array_equal(zero(np.ones(4)), np.zeros(2))


def _info_round_trips(info: dict) -> None:
    assert yaml.safe_load(yaml.safe_dump(info)) == info
    assert json.loads(json.dumps(info)) == info


def test_plant_info_of_every_kind_serialises(c172p):
    infos = {
        "jsbsim": plant_info(c172p),
        "example": plant_info(make_plant({"kind": "example"})),
        "linear": plant_info(make_plant({"kind": "linear", "A": A2, "B": B2})),  # unbounded: +-inf
    }
    for kind, info in infos.items():
        assert set(info) - {"aircraft"} == INFO_KEYS and info["kind"] == kind
        n, m = len(info["state_names"]), len(info["control_names"])
        assert len(info["x_trim"]) == n and all(len(info[k]) == m for k in ("u_trim", "u_min", "u_max"))
        assert all(type(v) is float for k in ("x_trim", "u_trim", "u_min", "u_max") for v in info[k])
        assert type(info["dt"]) is float
        _info_round_trips(info)
    jsb = infos["jsbsim"]
    assert jsb["aircraft"] == "c172p" and jsb["state_names"] == list(c172p.state_names)
    assert jsb["x_trim"] == c172p.x_trim.tolist() and jsb["u_max"] == c172p.u_max.tolist()
    assert infos["linear"]["u_max"] == [float("inf")]


def test_plant_info_gives_the_truth_row_major(c172p):
    A, B = two_mass_model()
    info = plant_info(make_plant({"kind": "example"}))
    assert all(type(v) is float for k in ("truth_A", "truth_B") for v in info[k])
    np.testing.assert_array_equal(np.reshape(info["truth_A"], (4, 4)), A)  # row by row
    np.testing.assert_array_equal(np.reshape(info["truth_B"], (4, 2)), B)
    assert plant_info(make_plant({"kind": "linear", "A": A2, "B": B2}))["truth_B"] == [0.0, 0.5]
    jsb = plant_info(c172p)
    np.testing.assert_array_equal(np.reshape(jsb["truth_A"], (9, 9)), c172p.truth()[0])
    # No truth without a linearisation, nor for a field plant (its truth is latent).
    assert "truth_A" not in plant_info(make_plant({"aircraft": "c172p", "compute_truth": False}))
    assert "truth_A" not in plant_info(make_plant(dict(LATENT, field_shape=[4, 5])))


# -- JSBSim disturbances ----------------------------------------------------------------------

def _fly_still(plant, steps: int = 20, seed: int = 1) -> np.ndarray:
    return np.array([plant.reset(seed)] + [plant.step(np.zeros(len(plant.control_names))) for _ in range(steps)])


def test_a_steady_wind_sets_jsbsim_after_a_calm_trim(c172p):
    wind = {"wind.north_mps": 5.0, "wind.east_mps": -2.0, "wind.down_mps": 0.5}
    windy = make_plant({"aircraft": "c172p", "design_rate_hz": 10.0, **wind}, seed=5)
    for key, prop in (("north", "atmosphere/wind-north-fps"), ("east", "atmosphere/wind-east-fps"),
                      ("down", "atmosphere/wind-down-fps")):
        assert windy.fdm[prop] == pytest.approx(wind[f"wind.{key}_mps"] / M_PER_FT, rel=1e-12)
    # Trimmed (and its truth linearised) in calm air: the same trim and truth as without wind.
    calm = make_plant({"aircraft": "c172p", "design_rate_hz": 10.0, "wind.north_mps": 0.0}, seed=5)
    assert calm.fdm["atmosphere/wind-north-fps"] == pytest.approx(0.0, abs=1e-9)  # JSBSim's IC leaves ~1e-14
    np.testing.assert_array_equal(windy.x_trim, calm.x_trim)
    np.testing.assert_array_equal(windy.trim_commands, calm.trim_commands)
    np.testing.assert_allclose(windy.truth()[0], c172p.truth()[0], rtol=1e-9, atol=1e-12)
    # Heading north, a 5 m/s wind towards the north is a tailwind: the airspeed drops by it at once.
    X, Xc = _fly_still(windy, 1), _fly_still(calm, 1)
    assert X[1, 0] - Xc[1, 0] == pytest.approx(-5.0, abs=0.3)


def test_severe_turbulence_moves_the_aircraft_calm_air_does_not_and_a_reset_repeats_it():
    cfg = {"aircraft": "c172p", "compute_truth": False}
    calm = _fly_still(make_plant(cfg))
    rough = make_plant(dict(cfg, **{"turbulence.type": "milspec", "turbulence.severity": 6}))
    X = _fly_still(rough)
    np.testing.assert_array_equal(X[0], calm[0])  # the same calm trim
    assert np.abs(X - calm)[:, 1].max() > 0.005  # alpha [rad]: gusts of several m/s at 55 m/s
    assert np.abs(calm - calm[0]).max(axis=0)[1] < 1e-3  # calm air holds the trim
    np.testing.assert_array_equal(_fly_still(rough), X)  # seeded: the reset flies it again


# -- the step-wise initial flight ------------------------------------------------------------

@pytest.mark.parametrize("kind", ["jsbsim", "example"])
def test_stepwise_initial_flight_is_fly_initial_data_bit_for_bit(kind, request):
    if kind == "jsbsim":
        plant, seconds = request.getfixturevalue("c172p"), 5.0
    else:
        plant, seconds = make_plant({"kind": "example", "noise_std": 0.01}), 6.0
    controller = make_stabilizer(plant)
    X_batch, U_batch = fly_initial_data(plant, seconds, 0.5, seed=3, controller=controller)
    flight = InitialFlight(plant, seconds, 0.5, 3, controller)
    assert flight.steps == int(round(seconds / plant.dt)) == U_batch.shape[1]
    assert flight.excitation.shape == (len(plant.control_names), flight.steps)
    X_step, U_step = fly_stepwise(plant, flight)
    np.testing.assert_array_equal(X_step, X_batch)
    np.testing.assert_array_equal(U_step, U_batch)
    assert np.abs(U_batch).max() > 0 and np.ptp(X_batch, axis=1).max() > 0  # it did fly, excited

    # hold-only mode once the excitation is over: the stabiliser's command alone
    x = X_step[:, -1]
    for k in range(flight.steps, flight.steps + 3):
        u = flight.command(k, x)
        np.testing.assert_array_equal(u, controller(x))
        np.testing.assert_array_equal(u, flight.hold(x))
        x = plant.step(u)
    with pytest.raises(ValueError, match="k must be >= 0"):
        flight.command(-1, x)
