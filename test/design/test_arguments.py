"""The argument checks of design/arguments.py: every signal generator and slew function names the bad
argument and what is wrong with it."""

import warnings

import numpy as np
import pytest
from support.design_cases import GOOD_SIGNAL_ARGS

from input_design_ros.design.baselines import orthogonal_multisine, prbs, random_markov, relative_peak_factor
from input_design_ros.design.slew import delta_max_from_frequency, max_step, ramp_feasible

# -- the arguments every design shares -----------------------------------------------------------------------------

GOOD_ARRAYS = dict(H=10, m=2, delta_max=np.ones(2), u_prev=np.zeros(2), u_min=-np.ones(2),
                   u_max=np.ones(2), seed=0)


@pytest.mark.parametrize("bad, name", [
    (dict(H=0), "H"),
    (dict(H=2.5), "H"),
    (dict(delta_max=np.array([1.0, -0.1])), "delta_max"),
    (dict(delta_max=np.ones(3)), "delta_max"),
    (dict(u_prev=np.array([np.nan, 0.0])), "u_prev"),
    (dict(u_min=np.array([0.5, -1.0]), u_max=np.array([0.0, 1.0])), "u_min"),
    (dict(u_max=np.ones((2, 1))), "u_max"),
])
def test_bad_arguments(bad, name):
    kw = {**GOOD_ARRAYS, **bad}
    with pytest.raises(ValueError, match=name):
        random_markov(**kw)
    with pytest.raises(ValueError, match=name):
        prbs(dt=0.1, **kw)
    with pytest.raises(ValueError, match=name):
        orthogonal_multisine(dt=0.1, amplitude=np.ones(2), f_min=0.1, f_max=2.0, **kw)


def _call_random_markov(**kw):
    return random_markov(**kw)


def _call_prbs(**kw):
    return prbs(dt=0.1, **kw)


def _call_multisine(**kw):
    return orthogonal_multisine(dt=0.1, amplitude=np.ones(2), f_min=0.1, f_max=2.0, **kw)


DESIGNS = [_call_random_markov, _call_prbs, _call_multisine]


# Found by the second full mutation run of design/baselines.py (the slew rule lived there then).
@pytest.mark.parametrize("design", DESIGNS, ids=["random_markov", "prbs", "orthogonal_multisine"])
@pytest.mark.parametrize("bad, message", [
    (dict(H=0), "H must be >= 1, got 0"),
    (dict(H="10"), "H must be an integer, got '10'"),
    (dict(m=0), "m must be >= 1, got 0"),
    (dict(m=2.0), "m must be an integer, got 2.0"),
    (dict(delta_max=[-0.1, 1.0]), "delta_max must be >= 0, got [-0.1, 1.0]"),
    (dict(delta_max=[0.5, np.nan]), "delta_max contains NaN at inputs [1]"),
    (dict(u_prev=[np.inf, 0.0]), "u_prev must be finite, got [inf, 0.0]"),
    (dict(u_prev=[0.0, np.nan]), "u_prev contains NaN at inputs [1]"),
    (dict(u_prev="x"), "u_prev must be a real array of shape (2,), got 'x'"),
    (dict(u_min=[np.inf, -1.0], u_max=[np.inf, 1.0]), "u_min must not be +inf"),
    (dict(u_min=[-np.inf, -1.0], u_max=[-np.inf, 1.0]), "u_max must not be -inf"),
    (dict(u_min=[-1.0, -1.0, -1.0]), "u_min must have shape (2,), got shape (3,)"),
    (dict(u_max=[1.0, np.nan]), "u_max contains NaN at inputs [1]"),
])
def test_designs_reject_each_bad_common_argument_by_name(design, bad, message):
    with pytest.raises(ValueError) as err:
        design(**{**GOOD_SIGNAL_ARGS, **bad})
    assert str(err.value) == message


# -- scalar arguments and the figures of merit ---------------------------------------------------------------------

# Found by the second full mutation run of design/baselines.py (the slew rule lived there then).
@pytest.mark.parametrize("call, message", [
    (lambda: random_markov(p_hold=-0.5, **GOOD_SIGNAL_ARGS), "p_hold must be in [0, 1], got -0.5"),
    (lambda: random_markov(p_hold=np.inf, **GOOD_SIGNAL_ARGS), "p_hold must be finite, got inf"),
    (lambda: random_markov(p_hold=np.nan, **GOOD_SIGNAL_ARGS), "p_hold is NaN"),
    (lambda: prbs(dt=np.inf, **GOOD_SIGNAL_ARGS), "dt must be finite, got inf"),
    (lambda: prbs(dt=0.1, bit_period=np.inf, **GOOD_SIGNAL_ARGS), "bit_period must be finite, got inf"),
    (lambda: prbs(dt=0.1, nbits=1, **GOOD_SIGNAL_ARGS), "nbits must be >= 2, got 1"),
    (lambda: prbs(dt=0.1, nbits="4", **GOOD_SIGNAL_ARGS), "nbits must be an integer, got '4'"),
    (lambda: orthogonal_multisine(dt=np.inf, amplitude=1.0, f_min=0.1, f_max=2.0, **GOOD_SIGNAL_ARGS),
     "dt must be finite, got inf"),
    (lambda: orthogonal_multisine(dt=0.1, amplitude=1.0, f_min=-0.1, f_max=2.0, **GOOD_SIGNAL_ARGS),
     "f_min must be >= 0, got -0.1"),
    (lambda: orthogonal_multisine(dt=0.1, amplitude=1.0, f_min=0.1, f_max=np.nan, **GOOD_SIGNAL_ARGS), "f_max is NaN"),
])
def test_scalar_arguments_rejected_by_name(call, message):
    with pytest.raises(ValueError) as err:
        call()
    assert str(err.value) == message


def test_bad_arguments_other():
    with pytest.raises(ValueError, match="u_raw"):
        ramp_feasible(np.zeros(5), [0.0], [-1.0], [1.0], [1.0])
    with pytest.raises(ValueError, match="u_raw"):
        ramp_feasible(np.array([[np.nan]]), [0.0], [-1.0], [1.0], [1.0])
    with pytest.raises(ValueError, match="dt"):
        delta_max_from_frequency(1.0, 1.7, 0.0)
    with pytest.raises(ValueError, match="f_max"):
        delta_max_from_frequency(1.0, np.nan, 0.1)
    with pytest.raises(ValueError, match="f_min"):
        orthogonal_multisine(dt=0.1, amplitude=np.ones(2), f_min=2.0, f_max=1.0, **GOOD_ARRAYS)
    with pytest.raises(ValueError, match="p_hold"):
        random_markov(p_hold=1.5, **GOOD_ARRAYS)
    with pytest.raises(ValueError, match="amplitude"):
        prbs(dt=0.1, **{**GOOD_ARRAYS, "u_min": [-np.inf, -1.0], "u_max": [np.inf, 1.0]})
    with pytest.raises(ValueError, match="u"):
        relative_peak_factor(np.array([[np.nan]]))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        ramp_feasible(np.zeros((3, 1)), [1.4], [-1.0], [1.0], [0.5])  # within one step: no warning


# Found by the second full mutation run of design/baselines.py (the slew rule lived there then).
@pytest.mark.parametrize("figure", [relative_peak_factor, max_step], ids=["relative_peak_factor", "max_step"])
@pytest.mark.parametrize("u, message", [
    ([["a", "b"]], "u must be a real array"),
    (np.zeros(0), "u must have shape (H,) or (H, m) with H, m >= 1, got (0,)"),
    (np.zeros((0, 2)), "u must have shape (H,) or (H, m) with H, m >= 1, got (0, 2)"),
    (np.zeros((2, 0)), "u must have shape (H,) or (H, m) with H, m >= 1, got (2, 0)"),
    (np.zeros((2, 2, 2)), "u must have shape (H,) or (H, m) with H, m >= 1, got (2, 2, 2)"),
    ([[0.0, np.nan]], "u contains NaN"),
])
def test_figures_of_merit_reject_a_bad_u_by_name(figure, u, message):
    with pytest.raises(ValueError) as err:
        figure(u)
    assert str(err.value) == message
