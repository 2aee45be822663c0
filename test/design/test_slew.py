"""The slew rule of design/slew.py: delta_max from a frequency, the largest step, ramp_feasible and the
one-command check (violation, within, limit)."""

import math
import re
import warnings

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from support.design_cases import TOL, assert_feasible, assert_within, random_limits, random_problem
from support.hypothesis_settings import FAST, seeds

from input_design_ros.design import slew
from input_design_ros.design.baselines import random_markov, relative_peak_factor
from input_design_ros.design.slew import delta_max_from_frequency, max_step, ramp_feasible

# -- delta_max_from_frequency --------------------------------------------------------------------------------------

def test_delta_max_f16_figure():
    d = delta_max_from_frequency(1.0, 1.7, 1 / 15)
    assert d == pytest.approx(0.444, abs=1e-3)
    # brute force: mean |step| over 17 whole periods = 150 samples (1.7 Hz * 150 / 15 Hz = 17)
    t = np.arange(151) / 15
    assert d == pytest.approx(np.mean(np.abs(np.diff(np.sin(2 * np.pi * 1.7 * t)))), abs=1e-9)


def test_delta_max_vectorised_and_linear_in_amplitude():
    amp = np.array([1.0, 2.0, 0.5, 0.0])
    d = delta_max_from_frequency(amp, 1.7, 1 / 15)
    assert d.shape == (4,)
    np.testing.assert_allclose(d, amp * delta_max_from_frequency(1.0, 1.7, 1 / 15))
    d2 = delta_max_from_frequency(1.0, np.array([0.0, 0.5, 1.7]), 1 / 15)
    assert d2[0] == 0 and 0 < d2[1] < d2[2]
    # slow sine: closed form (4/pi) sin(pi f dt) ~ 4 f dt
    assert delta_max_from_frequency(1.0, 1e-4, 0.01) == pytest.approx(4e-6, rel=1e-6)
    with pytest.warns(RuntimeWarning, match="Nyquist"):
        delta_max_from_frequency(1.0, 1.7, 0.5)


# Found by the first full mutation run of design/baselines.py (the slew rule lived there then).
@pytest.mark.parametrize("f, dt", [(math.sqrt(2.0), 0.1), (math.pi / 7, 0.05), (0.123456789, 0.01)])
def test_delta_max_converges_to_the_long_run_mean_when_not_periodic(f, dt):
    """f dt irrational: the sampled phases fill the circle and the mean |step| of a unit sine is
    (4/pi)|sin(pi f dt)|.  The averaging window (whole periods, >= 20 000 steps) gets it to
    ~1e-5 (docstring); a window of a fraction of a period would be off by percent."""
    want = 4.0 / math.pi * abs(math.sin(math.pi * f * dt))
    assert delta_max_from_frequency(2.0, f, dt) == pytest.approx(2.0 * want, rel=2e-5)


# Found by the first full mutation run of design/baselines.py (the slew rule lived there then).
def test_delta_max_periodic_case_is_the_exact_average_over_one_period():
    # f dt = 1/4: the sampled unit sine is 0, 1, 0, -1, ... so every step is exactly 1.
    assert delta_max_from_frequency(1.0, 2.5, 0.1) == pytest.approx(1.0, abs=1e-12)
    # f dt = 1/6: steps sin(60 deg), sin(120)-sin(60) = 0, ... mean = (4 sin 60) / 6.
    assert delta_max_from_frequency(1.0, 1.0 / 0.6, 0.1) == pytest.approx(4 * math.sin(math.pi / 3) / 6, abs=1e-12)
    out = delta_max_from_frequency(np.array([[1.0], [2.0]]), np.array([2.5, 0.0]), 0.1)
    assert out.shape == (2, 2)
    np.testing.assert_allclose(out, [[1.0, 0.0], [2.0, 0.0]], atol=1e-12)
    # Scalars in, a Python float out (as documented), not a numpy scalar or 0-d array.
    assert type(delta_max_from_frequency(1.0, 2.5, 0.1)) is float


# Found by the first full mutation run of design/baselines.py (the slew rule lived there then).
def test_delta_max_nyquist_warning_names_the_frequency():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        delta_max_from_frequency(1.0, 4.99, 0.1)  # just below Nyquist (5 Hz): silent
    with pytest.warns(RuntimeWarning, match=r"f_max \[5\.0\] Hz is at or above"):
        delta_max_from_frequency(1.0, 5.0, 0.1)  # exactly at Nyquist
    with pytest.warns(RuntimeWarning) as rec:
        delta_max_from_frequency(1.0, np.array([1.0, 5.0, 6.0]), 0.1)
    msg = str(rec[0].message)
    assert re.search(r"f_max \[5\.0, 6\.0\] Hz is at or above the Nyquist frequency 5 Hz", msg), msg
    # Which frame the warning names (stacklevel) is not asserted: mutmut's trampoline adds a
    # frame, so the check would fail under the mutation run (docs/mutation.md).


# Found by the first full mutation run of design/baselines.py (the slew rule lived there then).
@pytest.mark.parametrize("args, message", [
    ((["x"], 1.0, 0.1), "amplitude and f_max must be real numbers or arrays"),
    ((1.0, "fast", 0.1), "amplitude and f_max must be real numbers or arrays"),
    ((1.0, 1.0, 0.0), "dt must be > 0, got 0.0"),
    ((np.nan, 1.0, 0.1), "amplitude contains NaN"),
    ((np.inf, 1.0, 0.1), "amplitude must be finite"),
    ((-1.0, 1.0, 0.1), "amplitude must be >= 0"),
    ((1.0, -1.0, 0.1), "f_max must be >= 0"),
    ((1.0, np.inf, 0.1), "f_max must be finite"),
    ((np.ones(2), np.ones(3), 0.1), "amplitude shape (2,) and f_max shape (3,) do not broadcast"),
    ((1.0, 1.0, np.inf), "dt must be finite, got inf"),
    ((1.0, 1.0, np.nan), "dt is NaN"),
    ((1.0, 1.0, "slow"), "dt must be a real number, got 'slow'"),
])
def test_delta_max_rejects_each_bad_argument_by_name(args, message):
    with pytest.raises(ValueError) as err:
        delta_max_from_frequency(*args)
    assert str(err.value) == message


# -- max_step, the largest step of a sequence ----------------------------------------------------------------------

def test_max_step():
    u = np.array([[0.0, 1.0], [0.5, 1.0], [0.0, 3.0]])
    np.testing.assert_allclose(max_step(u), [0.5, 2.0])
    np.testing.assert_allclose(max_step(u, u_prev=[-1.0, 1.0]), [1.0, 2.0])
    np.testing.assert_allclose(max_step(u[:1]), [0.0, 0.0])


# Found by the second full mutation run of design/baselines.py (the slew rule lived there then).
def test_figures_of_merit_of_one_dimensional_input_are_floats():
    # Two samples: one step of 0.5.  One sample and a u_prev: the step from u_prev, 1 - 0.25.
    assert max_step([0.0, 0.5]) == 0.5 and type(max_step([0.0, 0.5])) is float
    assert max_step([0.25], u_prev=[1.0]) == 0.75 and type(max_step([0.25], u_prev=[1.0])) is float
    assert max_step([0.25]) == 0.0
    # A two-sample square wave +-1: range 2, rms 1, so RPF = 2 / (2 sqrt 2) = 1 / sqrt 2.
    r = relative_peak_factor([1.0, -1.0])
    assert type(r) is float and r == pytest.approx(1.0 / math.sqrt(2.0), rel=1e-15)


# Found by the second full mutation run of design/baselines.py (the slew rule lived there then).
@pytest.mark.parametrize("u_prev, message", [
    ([np.inf, 0.0], "u_prev must be finite, got [inf, 0.0]"),
    ([0.0, np.nan], "u_prev contains NaN at inputs [1]"),
    ([0.0], "u_prev must have shape (2,), got shape (1,)"),
    ("x", "u_prev must be a real array of shape (2,), got 'x'"),
])
def test_max_step_rejects_a_bad_u_prev_by_name(u_prev, message):
    with pytest.raises(ValueError) as err:
        max_step(np.zeros((3, 2)), u_prev=u_prev)
    assert str(err.value) == message


# -- ramp_feasible: every sequence within its box and slew limit ---------------------------------------------------

@pytest.mark.parametrize("outside", [False, True])
def test_ramp_feasible_random(outside):
    rng = np.random.default_rng(1)
    for _ in range(100):
        m = int(rng.integers(1, 5))
        H = int(rng.integers(1, 40))
        u_prev, lo, hi, d = random_problem(rng, m, outside)
        raw = rng.normal(0, 3, (H, m))
        u = ramp_feasible(raw, u_prev, lo, hi, d)
        assert_feasible(u, u_prev, lo, hi, d, H, m)


@FAST
@given(seed=seeds, m=st.integers(1, 3), H=st.integers(1, 30))
def test_ramp_feasible_output_within_limits_for_any_raw_signal(seed, m, H):
    """Whatever a solver hands over (here: wild raw values), the limiter's output is feasible."""
    rng = np.random.default_rng(seed)
    lo, hi, d, u_prev = random_limits(rng, m)
    raw = rng.normal(0.0, 5.0, (H, m))
    assert_within(slew.ramp_feasible(raw, u_prev, lo, hi, d), u_prev, lo, hi, d)


def test_ramp_feasible_keeps_feasible_and_ramps_steps():
    u = np.linspace(-0.5, 0.5, 11)[:, None]
    np.testing.assert_array_equal(ramp_feasible(u, [-0.5], [-1], [1], [0.1 + 1e-12]), u)
    # a step of 2 at slew 0.3 becomes a ramp of ceil(2 / 0.3) = 7 steps
    raw = np.full((10, 1), 1.0)
    v = ramp_feasible(raw, [-1.0], [-1.0], [1.0], [0.3])[:, 0]
    np.testing.assert_allclose(v[:6], -1.0 + 0.3 * np.arange(1, 7))
    np.testing.assert_allclose(v[6:], 1.0)


def test_ramp_feasible_inf_and_zero_slew():
    raw = np.array([[5.0, 5.0], [-5.0, -5.0]])
    u = ramp_feasible(raw, [0.0, 0.2], [-1, -1], [1, 1], [np.inf, 0.0])
    np.testing.assert_array_equal(u, [[1.0, 0.2], [-1.0, 0.2]])


# -- ramp_feasible from a last input outside the box ---------------------------------------------------------------

def test_ramp_feasible_far_outside_box_warns_and_enters():
    with pytest.warns(RuntimeWarning, match="slew limit takes precedence"):
        v = ramp_feasible(np.zeros((10, 1)), [3.0], [-1.0], [1.0], [0.5])[:, 0]
    np.testing.assert_allclose(v[:4], [2.5, 2.0, 1.5, 1.0])
    assert (np.abs(np.diff(np.r_[3.0, v])) <= 0.5 + TOL).all()
    assert (v[3:] <= 1.0).all()


# Found by the first full mutation run of design/baselines.py (the slew rule lived there then).
def test_ramp_feasible_far_outside_warning_names_itself():
    with pytest.warns(RuntimeWarning) as rec:
        out = ramp_feasible(np.zeros((4, 1)), [3.0], [-1.0], [1.0], [0.5])
    np.testing.assert_allclose(out[:, 0], [2.5, 2.0, 1.5, 1.0])
    w = rec[0]
    assert str(w.message).startswith("ramp_feasible: u_prev is farther than delta_max outside")
    assert "entering it after [4.0] steps" in str(w.message)
    # Not asserted: which frame the warning is attributed to.  stacklevel=3 in check_start
    # (design/slew.py) names ramp_feasible's own line in slew.py, one frame short of the caller
    # (reported to design/'s owner; the tests do not edit design/).


# Found by the second full mutation run of design/baselines.py (the slew rule lived there then).
@pytest.mark.parametrize("u_prev, want", [(1.5, [1.0, 0.5, 0.0]), (-1.5, [-1.0, -0.5, 0.0])])
def test_a_start_exactly_delta_max_outside_enters_in_one_step_without_warning(u_prev, want):
    # "within delta_max of the box" includes exactly delta_max: the first step lands on the bound.
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        out = ramp_feasible(np.zeros((3, 1)), [u_prev], [-1.0], [1.0], [0.5])
        np.testing.assert_array_equal(out[:, 0], want)
        u = random_markov(20, 1, [0.5], [u_prev], [-1.0], [1.0], seed=0)
    assert u[0, 0] == want[0] and (np.abs(u) <= 1.0).all()  # a hold or either step lands on the bound


# Found by the second full mutation run of design/baselines.py (the slew rule lived there then).
def test_a_start_outside_with_zero_slew_limit_never_enters_and_says_so():
    with pytest.warns(RuntimeWarning) as rec:
        out = ramp_feasible(np.zeros((2, 2)), [2.0, 0.0], [-1.0, -1.0], [1.0, 1.0], [0.0, 0.5])
    np.testing.assert_array_equal(out, [[2.0, 0.0], [2.0, 0.0]])
    assert str(rec[0].message) == (
        "ramp_feasible: u_prev is farther than delta_max outside [u_min, u_max] for inputs [0] (gap [1.0]); "
        "the slew limit takes precedence and the sequence ramps into the box at delta_max per step, "
        "entering it after [inf] steps")


# -- ramp_feasible's arguments -------------------------------------------------------------------------------------

OK = dict(u_prev=[0.0, 0.0], u_min=[-1.0, -1.0], u_max=[1.0, 1.0], delta_max=[0.5, 0.5])


# Found by the first full mutation run of design/baselines.py (the slew rule lived there then).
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
    (np.zeros((2, 2)), {"u_prev": [0.0, np.nan]}, "u_prev contains NaN at inputs [1]"),
    (np.zeros((2, 2)), {"u_prev": "x"}, "u_prev must be a real array of shape (2,), got 'x'"),
    (np.zeros((2, 2)), {"u_min": [np.inf, -1.0], "u_max": [np.inf, 1.0]}, "u_min must not be +inf"),
    (np.zeros((2, 2)), {"u_min": [-np.inf, -1.0], "u_max": [-np.inf, 1.0]}, "u_max must not be -inf"),
    (np.zeros((2, 2)), {"u_min": [-1.0, -1.0, -1.0]}, "u_min must have shape (2,), got shape (3,)"),
    (np.zeros((2, 2)), {"u_max": [1.0, np.nan]}, "u_max contains NaN at inputs [1]"),
])
def test_ramp_feasible_rejects_each_bad_argument_by_name(u_raw, kw, message):
    with pytest.raises(ValueError) as err:
        ramp_feasible(u_raw, **{**OK, **kw})
    assert str(err.value) == message


# -- one command: violation, within, limit -------------------------------------------------------------------------

@pytest.mark.parametrize("u, ref, ok", [([0.5, 0.0], [0.0, 0.0], True), ([0.5 + 1e-6, 0.0], [0.0, 0.0], False),
                                        ([1.2, 0.0], [1.0, 0.0], False), ([0.3, 0.0], None, True)])
def test_within_and_limit(u, ref, ok):
    lo, hi, d = -np.ones(2), np.ones(2), np.array([0.5, 0.5])
    assert slew.within(np.array(u), None if ref is None else np.array(ref), lo, hi, d) == ok
    fixed = slew.limit(np.array(u), None if ref is None else np.array(ref), lo, hi, d)
    assert slew.within(fixed, None if ref is None else np.array(ref), lo, hi, d)
