"""The waypoint autopilot that flies the paper-faithful F-16's initial data, and truth_of."""

import math

import numpy as np
import pytest

from input_design_ros.plants.autopilot import ALTITUDE_STEP, WaypointAutopilot
from input_design_ros.plants.base import PlantConfigError
from input_design_ros.plants.jsbsim_plant import JSBSimPlant
from input_design_ros.plants.stabilizer import fly_initial_data

PAPER_STATES = ["vt", "alpha", "beta", "phi", "theta", "psi", "p", "q", "r", "pn", "pe", "h", "pow"]


@pytest.fixture(scope="module")
def plant():
    return JSBSimPlant(aircraft="f16", states=PAPER_STATES, u_max=[0.3, 0.3, 0.3, 1.0], seed=0)


def test_truth_of_a_subset_drops_what_does_not_feed_back(plant):
    nine = ["vt", "alpha", "beta", "phi", "theta", "p", "q", "r", "h"]
    A10, B10 = plant.truth_of(nine[:5] + ["psi"] + nine[5:])
    A9, B9 = plant.truth_of(nine)
    keep = [0, 1, 2, 3, 4, 6, 7, 8, 9]
    # heading feeds (almost) nothing back - FGLinearization's numerical derivatives leave ~1e-5
    # in its column - so dropping it changes the other rows only at that level
    np.testing.assert_allclose(A10[:, 5], np.eye(10)[:, 5], atol=1e-4)
    np.testing.assert_allclose(A10[np.ix_(keep, keep)], A9, rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(B10[keep], B9, rtol=1e-6, atol=1e-6)
    with pytest.raises(Exception, match="not states"):
        plant.truth_of(["vt", "zeta"])


def test_the_autopilot_turns_climbs_and_descends_without_excitation(plant):
    seconds, legs = 80.0, 4
    pilot = WaypointAutopilot.for_plant(plant, seconds, legs, seed=3)
    X, U = fly_initial_data(plant, seconds, 0.0, seed=3, controller=pilot)
    i = {n: k for k, n in enumerate(PAPER_STATES)}
    trim = plant.x_trim
    psi_targets = np.array([t[0] for t in pilot.targets])
    h_targets = np.array([t[1] for t in pilot.targets])
    assert np.all(np.abs(np.diff(np.r_[trim[i["psi"]], psi_targets])) >= math.radians(20) - 1e-9)
    # it banks to turn and follows the reference within a few degrees by each leg's end
    assert np.abs(X[i["phi"]] - trim[i["phi"]]).max() > math.radians(10)
    leg = pilot.leg_steps
    ends = X[:, leg::leg][:, :legs]
    ref_psi = np.array([_reference(trim[i["psi"]], psi_targets, leg, plant.dt, math.radians(3), k * leg)
                        for k in range(1, legs + 1)])
    # an LQR tracking a ramp lags it (no feed-forward): within 15 deg at each leg's end
    assert np.abs(ends[i["psi"]] - ref_psi).max() < math.radians(15)
    if np.any(h_targets != trim[i["h"]]):
        assert np.abs(X[i["h"]] - trim[i["h"]]).max() > 0.3 * ALTITUDE_STEP
    assert np.all(np.isfinite(X)) and np.ptp(U, axis=1).min() > 0  # every input moved: the LQR's own
    again = WaypointAutopilot.for_plant(plant, seconds, legs, seed=3)
    X2, _ = fly_initial_data(plant, seconds, 0.0, seed=3, controller=again)
    np.testing.assert_array_equal(X, X2)


def _reference(start, targets, leg_steps, dt, rate, steps):
    r = start
    for k in range(steps):
        t = targets[min(k // leg_steps, len(targets) - 1)]
        r += np.clip(t - r, -rate * dt, rate * dt)
    return r


def test_it_needs_heading_and_altitude():
    nine = JSBSimPlant(aircraft="f16", seed=0)
    with pytest.raises(PlantConfigError, match="psi"):
        WaypointAutopilot.for_plant(nine, 60.0, 4, seed=0)


def test_integral_action_gives_the_commands_dynamics_of_their_own(plant):
    """u = -K (x - r) with only psi_ref and h_ref moving puts u + K (x - x_trim) = K (r - x_trim)
    in a 2-dimensional subspace: without excitation Z = [X; U] then has rank n + 2, not n + m.
    The integrators add one independent signal per input.  Checked on the samples no command
    was clamped at (the clamp is a nonlinearity of its own)."""
    seconds, legs = 60.0, 3
    spread = {}
    for integral in (False, True):
        pilot = WaypointAutopilot.for_plant(plant, seconds, legs, seed=5)
        if not integral:
            pilot.K_i = None
        X, U = fly_initial_data(plant, seconds, 0.0, seed=5, controller=pilot)
        inside = np.all((U > plant.u_min[:, None] + 1e-9) & (U < plant.u_max[:, None] - 1e-9), axis=0)
        assert inside.sum() > 200
        D = U + pilot.K @ (X[:, :-1] - plant.x_trim[:, None])
        sv = np.linalg.svd(D[:, inside], compute_uv=False)
        spread[integral] = sv / sv[0]
    assert spread[False][2] < 1e-9  # exactly two directions
    assert spread[True][3] > 1e-3  # all four inputs move on their own
