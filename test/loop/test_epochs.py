"""loop/epochs.py: Algorithm 1 (batch epochs) on a known linear plant with process noise."""

import numpy as np
import pytest

from input_design_ros.design.planner import PlanSettings
from input_design_ros.loop.epochs import run_epochs
from input_design_ros.plants.two_mass import example_data


def run(method, seed, epochs=4):
    X0, U0, plant = example_data(seconds=4.0, seed=seed)
    settings = PlanSettings(horizon_steps=20, u_min=-np.ones(2), u_max=np.ones(2),
                            delta_max=0.6 * np.ones(2), dt=plant.dt, seed=seed)
    return run_epochs(plant, X0, U0, settings, method, epochs, truth=plant.truth())


def test_records_and_data_grow_consistently():
    res = run("lp", 0, epochs=3)
    assert [r.epoch for r in res.records] == [0, 1, 2, 3]
    assert [r.samples for r in res.records] == [40, 60, 80, 100]
    assert res.X.shape == (4, 101) and res.U.shape == (2, 100)
    # Limits on what the planner commanded, before fly() clips it to the plant's box: the
    # applied inputs are then the plan itself (the plant clamped nothing).
    u_prev = res.U[:, 39]
    for plan in res.plans:
        assert np.all(np.abs(plan.u) <= 1.0 + 1e-9)
        assert np.all(np.abs(np.diff(np.vstack([u_prev, plan.u]), axis=0)) <= 0.6 + 1e-9)
        u_prev = plan.u[-1]
    np.testing.assert_array_equal(res.U[:, 40:], np.vstack([p.u for p in res.plans]).T)
    # The online statistics equal a batch (QR) fit of everything flown.
    from input_design_ros.identification.least_squares import fit_least_squares

    batch = fit_least_squares(res.scaling.x(res.X), res.scaling.u(res.U))
    assert np.isclose(batch.trace_gamma, res.records[-1].trace_gamma, rtol=1e-9)


@pytest.mark.slow  # 80 epochs of planning and flying
def test_designed_inputs_identify_faster_than_random():
    """Over 10 seeds, the truth RMSE after 4 epochs is lower with the SDP planner than with
    random inputs in most runs and on the median (a paired comparison of the same initial
    data and noise seed).  Measured: median ratio 0.50, SDP lower in 10 of 10 runs (and 0.29,
    10 of 10, against the orthogonal multisine)."""
    sdp, rnd = [], []
    for seed in range(10):
        sdp.append(run("sdp", seed).records[-1].rmse_truth)
        rnd.append(run("random", seed).records[-1].rmse_truth)
    sdp, rnd = np.array(sdp), np.array(rnd)
    assert np.median(sdp / rnd) < 0.8
    assert np.sum(sdp < rnd) >= 8
