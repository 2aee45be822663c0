"""loop/envelope.py: the measured-state envelope, its hysteresis band and the predictive check
(issue 20: a runtime flight envelope)."""

import numpy as np
import pytest

from input_design_ros.loop.envelope import ABSOLUTE, RATE, FlightEnvelope

NAMES = ("alpha", "q", "h")


def envelope(**kw):
    args = dict(lo=[-0.1, -np.inf, 900.0], hi=[0.1, np.inf, 1100.0], rate=[np.inf, 0.5, np.inf],
                x_trim=[0.0, 0.0, 1000.0], band=0.8)
    args.update(kw)
    return FlightEnvelope.build(NAMES, **args)


def test_nothing_limited_is_no_envelope():
    assert FlightEnvelope.build(NAMES) is None
    assert FlightEnvelope.build(NAMES, lo=[-np.inf] * 3, rate=[np.inf] * 3) is None


def test_breaches_name_the_state_value_and_limit():
    env = envelope()
    assert env.breaches([0.05, 0.0, 1000.0], [0.05, 0.0, 1000.0], 0.1, 7) == []
    (b,) = env.breaches([-0.12, 0.0, 1000.0], None, 0.1, 7)
    assert (b.state, b.kind, b.value, b.limit, b.stamp_ns) == ("alpha", ABSOLUTE, -0.12, -0.1, 7)
    assert "alpha" in b.text() and "-0.1" in b.text()
    (r,) = env.breaches([0.0, 0.1, 1000.0], [0.0, 0.0, 1000.0], 0.1, 8)  # q changes 1.0 /s > 0.5
    assert (r.state, r.kind, r.value, r.limit) == ("q", RATE, pytest.approx(1.0), 0.5)


def test_a_nan_state_is_outside():
    assert [b.state for b in envelope().breaches([np.nan, 0.0, 1000.0], None, 0.1, 0)] == ["alpha"]


def test_the_band_is_measured_from_trim():
    env = envelope(x_trim=[0.05, 0.0, 1000.0])
    # alpha band: 0.05 + 0.8 (lo - 0.05) = -0.07 .. 0.05 + 0.8 (0.1 - 0.05) = 0.09
    assert env.inside_band([-0.069, 0.0, 1000.0], None, 0.1)
    assert not env.inside_band([-0.071, 0.0, 1000.0], None, 0.1)
    assert not env.inside_band([0.0, 0.0, 1000.0], [0.0, -0.045, 1000.0], 0.1)  # rate 0.45 > 0.8 * 0.5


def test_predicted_breach_counts_the_margin_and_the_step():
    env = envelope()
    X = np.array([[0.0, 0.0, 1000.0], [0.08, 0.0, 1000.0], [0.09, 0.0, 1000.0]])
    sig = np.full((3, 3), 0.01)
    assert env.predicted_breach(X, sig, 0.0, 0) is None
    b = env.predicted_breach(X, sig, 2.0, 5)  # 0.08 + 0.02 = 0.10 is on the limit; 0.09 + 0.02 is past it
    assert (b.state, b.step, b.value, b.limit) == ("alpha", 3, pytest.approx(0.11), 0.1)


@pytest.mark.parametrize("kw,match", [(dict(lo=[0.2, -1, 0], hi=[0.1, 1, 1]), "lower limit"),
                                      (dict(lo=[0, 0]), "2 lower limits"), (dict(band=0.0), "band")])
def test_bad_limits_are_clear_errors(kw, match):
    with pytest.raises(ValueError, match=match):
        envelope(**kw)
