"""JSBSim plant: trim, stepping, limits, isolation, the linear truth and the stabiliser.

Numbers measured here (JSBSim 1.3.3, default conditions; run ``pytest -s`` to see them):

- truth vs nonlinear sim, doublets at the limits (``truth_doublet_errors``, 'normalized'):
  surfaces within ~0.12 for the F-16 and ~0.09 for the c172p, every state; F-16 throttle
  ~0.25 on airspeed (the engine's thrust gain differs ~9 % from the quasi-steady
  linearisation); c172p throttle ~1.3 on airspeed: the piston engine's ~1.5 s thrust lag is
  not a state of ``FGLinearization``, so that column is not to be trusted (documented, not
  asserted).
- stabilised initial data (LQR + held random excitation at half the limits): F-16 60 s
  |phi| < 2.5 deg, |d theta| < 1.3 deg, |dh| < 17 ft; c172p 50 s |phi| < 1.6 deg,
  |d theta| < 1.4 deg, |dh| < 14 ft.  Open loop with the same excitation the F-16 loses
  ~1,000 ft in 60 s.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

# No importorskip: jsbsim is pinned in requirements.lock, so a broken install must fail these
# tests (the imports below need it), not turn them into skips.
from input_design_ros.plants.aircraft import AIRCRAFT_DEFAULTS, FT  # noqa: E402
from input_design_ros.plants.base import Plant  # noqa: E402
from input_design_ros.plants.jsbsim_diagnostics import truth_doublet_errors  # noqa: E402
from input_design_ros.plants.jsbsim_plant import (  # noqa: E402
    JSBSimConfigError,
    JSBSimPlant,
    JSBSimPlantConfig,
    TrimError,
    TruthError,
    resolve_config,
    zoh,
)
from input_design_ros.plants.stabilizer import (  # noqa: E402
    LQRStabilizer,
    fly_initial_data,
    held_random_excitation,
)

DEG = math.pi / 180


@pytest.fixture(scope="module")
def f16():
    return JSBSimPlant(aircraft="f16")


@pytest.fixture(scope="module")
def c172p():
    return JSBSimPlant(aircraft="c172p")


@pytest.fixture(scope="module", params=["f16", "c172p"])
def plant(request, f16, c172p):
    return {"f16": f16, "c172p": c172p}[request.param]


# -- config --------------------------------------------------------------------------------

def test_design_rate_must_divide_integration_rate():
    with pytest.raises(JSBSimConfigError, match="integer multiple") as err:
        resolve_config(JSBSimPlantConfig(aircraft="f16", design_rate_hz=15, integration_rate_hz=100))
    assert "15" in str(err.value) and "100" in str(err.value)
    r = resolve_config(JSBSimPlantConfig(aircraft="c172p", design_rate_hz=2, integration_rate_hz=120))
    assert r.substeps == 60 and r.dt == pytest.approx(0.5)


@pytest.mark.parametrize("bad, match", [
    ({"aircraft": "b52"}, "aircraft"),
    ({"aircraft": "f16", "altitude": 3000}, "unknown JSBSim plant config key"),
    ({"aircraft": "f16", "states": ["vt", "speed"]}, "speed"),
    ({"aircraft": "f16", "u_max": [0.1, 0.1]}, "u_max must have 4"),
    ({"aircraft": "f16", "altitude_m": 3000, "altitude_ft": 10000}, "not both"),
    ({"aircraft": "f16", "airspeed_mps": -5}, "airspeed_mps"),
    ({"aircraft": "f16", "turbulence": {"type": "gusty"}}, "turbulence.type"),
])
def test_bad_config_names_the_field(bad, match):
    with pytest.raises(JSBSimConfigError, match=match):
        resolve_config(JSBSimPlantConfig.from_mapping(bad))


def test_trim_failure_is_a_clear_error():
    with pytest.raises(TrimError) as err:
        JSBSimPlant(aircraft="f16", airspeed_mps=30.0, altitude_m=12000.0)
    text = str(err.value)
    assert "f16" in text and "12000" in text and "30.00 m/s" in text


# -- the plant -----------------------------------------------------------------------------

def test_implements_plant_protocol_and_trims_at_the_condition(plant):
    assert isinstance(plant, Plant)
    d = AIRCRAFT_DEFAULTS[plant.aircraft]
    n, m = len(plant.state_names), len(plant.control_names)
    assert plant.x_trim.shape == (n,) and plant.u_trim.shape == (m,) and not plant.u_trim.any()
    assert plant.u_min.shape == plant.u_max.shape == (m,)
    assert np.all(plant.u_min <= 0) and np.all(plant.u_max >= 0)
    assert plant.dt == pytest.approx(1 / d.design_rate_hz)
    x = dict(zip(plant.state_names, plant.x_trim))
    assert x["vt"] == pytest.approx(d.airspeed_mps, abs=1e-6)
    assert x["h"] == pytest.approx(d.altitude_m, abs=1e-3)
    assert abs(x["phi"]) < 0.2 * DEG and abs(x["beta"]) < 0.1 * DEG
    assert plant.state_units == ("m/s", "rad", "rad", "rad", "rad", "rad/s", "rad/s", "rad/s", "m")
    throttle = plant.control_names.index("throttle")
    assert 0 < plant.trim_commands[throttle] < 1
    # JSBSim issue 989: FGLinearization leaves dt at 0; the flying instance must have the real one.
    assert plant.fdm.get_delta_t() == pytest.approx(plant.integration_dt)


def test_unexcited_flight_stays_at_trim(plant):
    x0 = plant.reset()
    np.testing.assert_array_equal(x0, plant.x_trim)
    for _ in range(int(round(5 / plant.dt))):
        x = plant.step(np.zeros(len(plant.control_names)))
    dev = dict(zip(plant.state_names, x - plant.x_trim))
    assert abs(dev["vt"]) < 0.5 and abs(dev["h"]) < 3.0 and abs(dev["theta"]) < 0.1 * DEG
    assert plant.time == pytest.approx(5.0)


def test_reset_reproduces_the_flight_exactly(f16):
    rng = np.random.default_rng(3)
    U = rng.uniform(-1, 1, (45, 4)) * f16.u_max

    def fly():
        X = [f16.reset()]
        X += [f16.step(u) for u in U]
        return np.array(X)

    np.testing.assert_array_equal(fly(), fly())


def test_commands_are_clamped_to_limits_and_physical_range():
    p = JSBSimPlant(aircraft="c172p", compute_truth=False, u_max=[0.05, 0.03, 0.05, 0.9])
    throttle = p.control_names.index("throttle")
    # throttle trims at ~0.72: +0.9 would leave [0, 1], so the effective limit is 1 - trim.
    assert p.u_max[throttle] == pytest.approx(1.0 - p.trim_commands[throttle])
    p.step(np.array([0.01, 0.0, 0.0, 0.0]))
    assert not p.last_clamped
    p.step(np.array([1.0, -1.0, 0.0, 5.0]))
    assert p.last_clamped
    np.testing.assert_allclose(p.last_u, [0.05, -0.03, 0.0, p.u_max[throttle]])
    assert p.fdm["fcs/throttle-cmd-norm"] == pytest.approx(1.0)
    with pytest.raises(ValueError, match="4 entries"):
        p.step(np.zeros(3))
    with pytest.raises(ValueError, match="NaN"):
        p.step(np.array([np.nan, 0, 0, 0]))


def test_f16_limits_are_one_degree_of_surface(f16):
    """The F-16 default limits are the paper's +-1 deg of surface deflection around trim.

    Read three integration steps (25 ms) after the command, once the rate-limited actuators
    have got there and before feedback acts: the yaw damper (which ``fcs/fbw-override`` does
    not bypass) takes back ~25 % of the rudder within a design step.
    """
    surfaces = {
        "elevator": ("fcs/elevator-cmd-norm", "fcs/elevator-pos-rad"),
        "aileron": ("fcs/aileron-cmd-norm", "fcs/left-aileron-pos-rad"),
        "rudder": ("fcs/rudder-cmd-norm", "fcs/rudder-pos-rad"),
    }
    for name, (command, position) in surfaces.items():
        f16.reset()
        j = f16.control_names.index(name)
        before = f16.fdm[position]
        f16.fdm[command] = f16.trim_commands[j] + f16.u_max[j]
        for _ in range(3):  # actuators are rate-limited (aileron: 0.055 per step at 120 Hz)
            f16.fdm.run()
        deflection = abs(f16.fdm[position] - before) / DEG
        print(f"f16 {name}: u_max {f16.u_max[j]:.4f} -> {deflection:.3f} deg")
        assert deflection == pytest.approx(1.0, abs=0.05), name
    f16.reset()


def test_interleaved_plants_do_not_interfere():
    """Two F-16s (and a Cessna between them) stepped interleaved fly as each does alone,
    with turbulence on, so JSBSim's random generators are per instance too."""
    cfg = {"turbulence": {"type": "milspec", "windspeed_20ft_mps": 8.0, "severity": 3}, "compute_truth": False}
    a = JSBSimPlant(aircraft="f16", **cfg)
    b = JSBSimPlant(aircraft="f16", **cfg)
    c = JSBSimPlant(aircraft="c172p", **cfg)
    U = np.random.default_rng(0).uniform(-1, 1, (60, 4))
    alone_a = [a.reset(7)] + [a.step(u * a.u_max) for u in U]
    alone_c = [c.reset(7)] + [c.step(u * c.u_max) for u in U]
    xa, xb, xc = [a.reset(7)], [b.reset(7)], [c.reset(7)]
    for u in U:
        xa.append(a.step(u * a.u_max))
        xc.append(c.step(u * c.u_max))
        xb.append(b.step(u * b.u_max))
    np.testing.assert_array_equal(np.array(xa), np.array(alone_a))
    np.testing.assert_array_equal(np.array(xb), np.array(alone_a))
    np.testing.assert_array_equal(np.array(xc), np.array(alone_c))
    other_seed = [a.reset(8)] + [a.step(u * a.u_max) for u in U]
    assert np.abs(np.array(other_seed) - np.array(alone_a)).max() > 1e-3  # turbulence is seeded


def test_measurement_noise_is_seeded_and_sized():
    std = np.array([0.1, 0.001, 0.001, 0.002, 0.001, 0.003, 0.003, 0.003, 0.5])
    p = JSBSimPlant(aircraft="f16", compute_truth=False, measurement_noise_std=std, seed=4)
    runs = []
    for _ in range(2):
        X = [p.reset(11)] + [p.step(np.zeros(4)) for _ in range(300)]
        runs.append(np.array(X))
    np.testing.assert_array_equal(runs[0], runs[1])
    resid = np.diff(runs[0], axis=0)  # trim barely moves in 20 s: differences are noise
    np.testing.assert_allclose(resid.std(axis=0) / math.sqrt(2), std, rtol=0.2)
    # x_trim itself stays noise-free: the same as a noise-free plant's, and across resets.
    quiet = JSBSimPlant(aircraft="f16", compute_truth=False, seed=4)
    np.testing.assert_array_equal(p.x_trim, quiet.x_trim)
    assert np.abs(p.reset(11) - p.x_trim).max() > 0


def test_heading_is_unwrapped():
    p = JSBSimPlant(aircraft="f16", compute_truth=False,
                    states=["vt", "alpha", "beta", "phi", "theta", "psi", "p", "q", "r", "h"])
    i = p.state_names.index("psi")
    X = [p.reset()]
    for k in range(150):  # a gentle left turn through heading 0 = 2 pi
        X.append(p.step(np.array([0.0, -p.u_max[1] if k < 15 else 0.0, 0.0, 0.0])))
    psi = np.array(X)[:, i]
    assert p.fdm["attitude/psi-rad"] > math.pi  # JSBSim's own heading wrapped to ~2 pi...
    assert psi.min() - psi[0] < -2 * DEG  # ...the plant's turned left of the trim heading
    assert np.abs(np.diff(psi)).max() < 0.05  # without a 2 pi jump
    for _ in range(2):  # and a new flight starts at the trim heading, not on the last branch
        assert abs(p.reset()[i]) < 1e-9
        for _ in range(60):
            p.step(np.array([0.0, -p.u_max[1], 0.0, 0.0]))  # a steady roll: many turns


# -- the truth -----------------------------------------------------------------------------

def test_truth_shapes_and_physics(f16):
    A_c, B_c = f16.truth_continuous()
    A_d, B_d = f16.truth()
    n, m = len(f16.state_names), len(f16.control_names)
    assert A_c.shape == A_d.shape == (n, n) and B_c.shape == B_d.shape == (n, m)
    np.testing.assert_allclose(zoh(A_c, B_c, f16.dt)[0], A_d)
    i = f16.state_names.index
    vt = f16.x_trim[i("vt")]
    # kinematics that must come out of the chain rule exactly: theta' = q, h' = V (theta - alpha)
    assert A_c[i("theta"), i("q")] == pytest.approx(1.0, abs=1e-3)
    assert A_c[i("h"), i("theta")] == pytest.approx(vt, rel=1e-3)
    assert A_c[i("h"), i("alpha")] == pytest.approx(-vt, rel=1e-3)
    assert A_c[i("vt"), i("theta")] == pytest.approx(-9.80665, rel=0.01)  # -g, in m/s^2
    # the elevator pitches the nose (JSBSim: positive elevator command = trailing edge down)
    assert B_c[i("q"), f16.control_names.index("elevator")] < 0
    assert np.all(np.abs(np.linalg.eigvals(A_d)) < 1.0 + 1e-6)  # bare F-16 here is stable
    lin = f16.linearization
    print(f"f16 FGLinearization: {lin.seconds:.3f} s, states {lin.x_names}, inputs {lin.u_names}")


def test_truth_predicts_doublets(plant):
    """Small-perturbation check of the discrete truth against the nonlinear simulation."""
    res = truth_doublet_errors(plant)
    norm = res["normalized"]
    print(f"\n{plant.aircraft} doublet prediction error (rms error / largest rms response of "
          f"the state), rows {plant.control_names}, columns {plant.state_names}:")
    print(np.array2string(norm, precision=3, suppress_small=True))
    surfaces = [plant.control_names.index(s) for s in ("elevator", "aileron", "rudder")]
    # Every state except airspeed: airspeed answers the lateral doublets only to second order
    # (drag with sideslip), which no linearisation at trim can predict; checked separately.
    others = [j for j, s in enumerate(plant.state_names) if s != "vt"]
    assert norm[np.ix_(surfaces, others)].max() < 0.15
    elevator, vt = plant.control_names.index("elevator"), plant.state_names.index("vt")
    assert norm[elevator, vt] < 0.2
    if plant.aircraft == "f16":
        assert norm[plant.control_names.index("throttle")].max() < 0.35


def test_uvw_states_by_chain_rule():
    """Body velocities instead of (vt, alpha, beta): the truth follows by the chain rule."""
    p = JSBSimPlant(aircraft="f16", states=["u", "v", "w", "phi", "theta", "p", "q", "r", "h"])
    assert p.state_units[:3] == ("m/s", "m/s", "m/s")
    norm = truth_doublet_errors(p)["normalized"]
    assert norm[p.control_names.index("elevator")].max() < 0.15


def test_truth_refuses_an_open_state_vector():
    p = JSBSimPlant(aircraft="f16", states=["vt", "alpha", "beta", "phi", "theta", "p", "q", "r"])
    with pytest.raises(TruthError, match="Alt"):
        p.truth()
    with pytest.raises(TruthError, match="truth_ignore"):
        JSBSimPlant(aircraft="f16", truth_ignore=["Altitude"]).truth()
    frozen = JSBSimPlant(aircraft="f16", states=["vt", "alpha", "beta", "phi", "theta", "p", "q", "r"],
                         truth_ignore=["Alt"])
    assert frozen.truth()[0].shape == (8, 8)


# -- stabiliser and initial data -----------------------------------------------------------

def test_held_random_excitation_is_bounded_and_held():
    e = held_random_excitation(np.array([0.1, 0.02]), 2000, np.random.default_rng(0), mean_hold_steps=5)
    assert e.shape == (2, 2000)
    assert np.all(np.abs(e[0]) <= 0.1) and np.all(np.abs(e[1]) <= 0.02)
    switches = np.mean(np.diff(e, axis=1) != 0, axis=1)
    np.testing.assert_allclose(switches, 0.2, atol=0.04)


@pytest.mark.parametrize("aircraft, seconds", [("f16", 60.0), ("c172p", 50.0)])
def test_initial_data_stays_near_trim_and_identifies(aircraft, seconds, f16, c172p):
    plant = {"f16": f16, "c172p": c172p}[aircraft]
    lqr = LQRStabilizer.from_plant(plant)
    assert np.abs(lqr.closed_loop_poles).max() < 1.0
    X, U = fly_initial_data(plant, seconds, 0.5, seed=0, controller=lqr)
    k = int(round(seconds / plant.dt))
    assert X.shape == (len(plant.state_names), k + 1) and U.shape == (len(plant.control_names), k)
    assert np.all(U >= plant.u_min[:, None] - 1e-12) and np.all(U <= plant.u_max[:, None] + 1e-12)
    d = X - plant.x_trim[:, None]
    i = plant.state_names.index
    phi, theta = np.abs(d[i("phi")]).max() / DEG, np.abs(d[i("theta")]).max() / DEG
    dh = np.abs(d[i("h")]).max() / FT
    print(f"\n{aircraft} {seconds:.0f} s initial data: max |phi| {phi:.2f} deg, "
          f"max |theta - theta_trim| {theta:.2f} deg, max |h - h_trim| {dh:.1f} ft")
    assert phi < 5 and theta < 5 and dh < 100
    # The data are exciting: least squares on them recovers the truth.
    A, B = plant.truth()
    Z = np.vstack([d[:, :-1], U])
    theta_hat = d[:, 1:] @ np.linalg.pinv(Z)
    scale = np.concatenate([np.abs(d).max(axis=1), np.abs(U).max(axis=1)])
    rel = (theta_hat - np.hstack([A, B])) * scale / scale[: len(A), None]
    ref = np.hstack([A, B]) * scale / scale[: len(A), None]
    print(f"{aircraft}: least squares vs truth, scaled relative error {np.linalg.norm(rel) / np.linalg.norm(ref):.3f}")
    assert np.linalg.norm(rel) / np.linalg.norm(ref) < 0.15


def test_open_loop_excitation_drifts_so_the_stabiliser_matters(f16):
    X, _ = fly_initial_data(f16, 60.0, 0.5, seed=0, controller=lambda x: np.zeros(4))
    dh = np.abs(X[f16.state_names.index("h")] - f16.x_trim[f16.state_names.index("h")]).max() / FT
    print(f"\nf16 60 s open loop with the same excitation: max |h - h_trim| {dh:.0f} ft")
    assert dh > 100


def test_split_modules_are_re_exported():
    from input_design_ros.plants import jsbsim_config, jsbsim_plant, jsbsim_truth

    assert jsbsim_plant.JSBSimPlantConfig is jsbsim_config.JSBSimPlantConfig
    assert jsbsim_plant.resolve_config is jsbsim_config.resolve_config
    assert jsbsim_plant.JSBSimConfigError is jsbsim_config.JSBSimConfigError
    assert jsbsim_plant.zoh is jsbsim_truth.zoh and jsbsim_plant.TruthError is jsbsim_truth.TruthError
    assert jsbsim_plant.map_linearization is jsbsim_truth.map_linearization
    for name in jsbsim_plant.__all__:
        assert hasattr(jsbsim_plant, name), name
