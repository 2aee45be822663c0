"""What the baselines' public functions promise beyond feasibility, found unguarded by a
mutation run: each bad argument gets its own message naming it, the Nyquist warning says
which frequency and where the caller called from, and delta_max converges to the closed form
on whichever path computes it."""

import math
import re
import warnings

import numpy as np
import pytest

from input_design_ros.design.baselines import delta_max_from_frequency, ramp_feasible

OK = dict(u_prev=[0.0, 0.0], u_min=[-1.0, -1.0], u_max=[1.0, 1.0], delta_max=[0.5, 0.5])


@pytest.mark.parametrize("u_raw, kw, message", [
    ([["a", "b"]], {}, "u_raw must be a real array of shape (H, m)"),
    (np.zeros(3), {}, "u_raw must have shape (H, m) with H, m >= 1, got (3,)"),
    (np.zeros((0, 2)), {}, "u_raw must have shape (H, m) with H, m >= 1, got (0, 2)"),
    (np.zeros((2, 0)), {}, "u_raw must have shape (H, m) with H, m >= 1, got (2, 0)"),
    ([[0.0, np.inf]], {}, "u_raw must be finite (no NaN/inf)"),
    (np.zeros((2, 2)), {"delta_max": [0.5, -0.1]}, "delta_max must be >= 0, got [0.5, -0.1]"),
    (np.zeros((2, 2)), {"u_prev": [np.inf, 0.0]}, "u_prev must be finite, got [inf, 0.0]"),
    (np.zeros((2, 2)), {"u_prev": [0.0]}, "u_prev must have shape (2,), got shape (1,)"),
    (np.zeros((2, 2)), {"u_min": [0.5, -1.0], "u_max": [0.0, 1.0]},
     "u_min must be <= u_max elementwise; violated at inputs [0] (u_min=[0.5], u_max=[0.0])"),
])
def test_ramp_feasible_rejects_each_bad_argument_by_name(u_raw, kw, message):
    with pytest.raises(ValueError) as err:
        ramp_feasible(u_raw, **{**OK, **kw})
    assert str(err.value) == message


def test_ramp_feasible_far_outside_warning_names_itself():
    with pytest.warns(RuntimeWarning) as rec:
        out = ramp_feasible(np.zeros((4, 1)), [3.0], [-1.0], [1.0], [0.5])
    np.testing.assert_allclose(out[:, 0], [2.5, 2.0, 1.5, 1.0])
    w = rec[0]
    assert str(w.message).startswith("ramp_feasible: u_prev is farther than delta_max outside")
    assert "entering it after [4.0] steps" in str(w.message)
    # Not asserted: which frame the warning is attributed to.  stacklevel=3 in _check_start
    # names ramp_feasible's own line in baselines.py, one frame short of the caller (reported
    # to design/'s owner; this file does not edit design/).


@pytest.mark.parametrize("args, message", [
    ((["x"], 1.0, 0.1), "amplitude and f_max must be real numbers or arrays"),
    ((np.nan, 1.0, 0.1), "amplitude contains NaN"),
    ((np.inf, 1.0, 0.1), "amplitude must be finite"),
    ((-1.0, 1.0, 0.1), "amplitude must be >= 0"),
    ((1.0, -1.0, 0.1), "f_max must be >= 0"),
    ((1.0, np.inf, 0.1), "f_max must be finite"),
    ((np.ones(2), np.ones(3), 0.1), "amplitude shape (2,) and f_max shape (3,) do not broadcast"),
])
def test_delta_max_rejects_each_bad_argument_by_name(args, message):
    with pytest.raises(ValueError) as err:
        delta_max_from_frequency(*args)
    assert str(err.value) == message


def test_delta_max_nyquist_warning_names_the_frequency_and_the_caller():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        delta_max_from_frequency(1.0, 4.99, 0.1)  # just below Nyquist (5 Hz): silent
    with pytest.warns(RuntimeWarning) as rec:
        delta_max_from_frequency(1.0, np.array([1.0, 5.0, 6.0]), 0.1)
    msg = str(rec[0].message)
    assert re.search(r"f_max \[5\.0, 6\.0\] Hz is at or above the Nyquist frequency 5 Hz", msg), msg
    assert rec[0].filename == __file__


@pytest.mark.parametrize("f, dt", [(math.sqrt(2.0), 0.1), (math.pi / 7, 0.05), (0.123456789, 0.01)])
def test_delta_max_converges_to_the_long_run_mean_when_not_periodic(f, dt):
    """f dt irrational: the sampled phases fill the circle and the mean |step| of a unit sine is
    (4/pi)|sin(pi f dt)|.  The averaging window (whole periods, >= 20 000 steps) gets it to
    ~1e-5 (docstring); a window of a fraction of a period would be off by percent."""
    want = 4.0 / math.pi * abs(math.sin(math.pi * f * dt))
    assert delta_max_from_frequency(2.0, f, dt) == pytest.approx(2.0 * want, rel=2e-5)


def test_delta_max_periodic_case_is_the_exact_average_over_one_period():
    # f dt = 1/4: the sampled unit sine is 0, 1, 0, -1, ... so every step is exactly 1.
    assert delta_max_from_frequency(1.0, 2.5, 0.1) == pytest.approx(1.0, abs=1e-12)
    # f dt = 1/6: steps sin(60 deg), sin(120)-sin(60) = 0, ... mean = (4 sin 60) / 6.
    assert delta_max_from_frequency(1.0, 1.0 / 0.6, 0.1) == pytest.approx(4 * math.sin(math.pi / 3) / 6, abs=1e-12)
    out = delta_max_from_frequency(np.array([[1.0], [2.0]]), np.array([2.5, 0.0]), 0.1)
    assert out.shape == (2, 2)
    np.testing.assert_allclose(out, [[1.0, 0.0], [2.0, 0.0]], atol=1e-12)
    assert isinstance(delta_max_from_frequency(1.0, 2.5, 0.1), float)
