"""loop/stop_rules.py: the stop targets and the time-to-target estimate (issue 20: stop rules
and time to target)."""

import math
from types import SimpleNamespace

import numpy as np
import pytest

from input_design_ros.loop.stop_rules import (
    REL_STD,
    TIME_LIMIT,
    TRACE_GAMMA,
    StopRule,
    StopTargets,
    entry_mask,
    relative_std,
)

STATES, CONTROLS = ("u", "w", "q"), ("elevator", "throttle")


def test_entry_mask():
    mask = entry_mask(["B[*,elevator]", "A[q,w]"], STATES, CONTROLS)
    assert mask.shape == (3, 5)
    assert set(zip(*np.nonzero(mask))) == {(0, 3), (1, 3), (2, 3), (2, 1)}
    assert entry_mask([], STATES, CONTROLS)[:, 3:].all() and not entry_mask([], STATES, CONTROLS)[:, :3].any()
    with pytest.raises(ValueError, match="unknown control 'aileron'"):
        entry_mask(["B[q,aileron]"], STATES, CONTROLS)
    with pytest.raises(ValueError, match="is not"):
        entry_mask(["C[q,q]"], STATES, CONTROLS)


def test_relative_std_is_scale_free():
    theta = np.array([[0.5, 2.0], [-1.0, 0.0]])
    gamma = np.diag([0.01, 0.04])
    np.testing.assert_allclose(relative_std(theta, gamma), [[0.2, 0.1], [0.1, np.inf]])
    # normalising each signal by s (a 2-state, 0-input model): theta_ij -> theta_ij s_j / s_i and
    # row i's covariance gamma_jk -> gamma_jk s_j s_k / s_i^2; the ratios stay
    s = np.array([3.0, 0.5])
    scaled = theta * s[None, :] / s[:, None]
    for i in range(2):
        row_gamma = gamma * np.outer(s, s) / s[i] ** 2
        np.testing.assert_allclose(relative_std(scaled[i:i + 1], row_gamma), relative_std(theta, gamma)[i:i + 1])


def fit(trace_gamma, theta=None, gamma=None):
    theta = np.ones((2, 3)) if theta is None else theta
    gamma = np.eye(3) * trace_gamma / 3 if gamma is None else gamma
    return SimpleNamespace(trace_gamma=trace_gamma, theta=theta, gamma=gamma, n=2)


@pytest.mark.parametrize("rate_after", [1.0, 4.0, 0.25])
def test_time_to_target_follows_the_information_rate(rate_after):
    """Information (1 / tr Gamma) accrues at one rate over the first 100 samples (the initial
    flight) and at another after (the designed inputs): once two epochs at the new rate are
    seen the estimate is the exact time left, whatever the first rate was."""
    dt, target = 0.1, 1e-3
    rule = StopRule(StopTargets(trace_gamma=target), dt)

    def info(N):
        return 0.01 * min(N, 100) + 0.01 * rate_after * max(N - 100, 0)

    N_target = 100 + (1 / target - info(100)) / (0.01 * rate_after)
    for i, N in enumerate((100.0, 200.0, 300.0, 400.0)):
        met, left, ratios = rule.check(fit(1 / info(N)), N, N * dt)
        assert met is None and ratios[TRACE_GAMMA] == pytest.approx(1 / info(N) / target)
        if i == 0:
            assert left == pytest.approx(N * (ratios[TRACE_GAMMA] - 1) * dt)  # as if every sample had been alike
        if i >= 2:
            assert left == pytest.approx((N_target - N) * dt, rel=1e-6)
    assert rule.check(fit(target * 0.99), N_target, 0.0)[0] == TRACE_GAMMA


def test_rel_std_target_and_time_limit():
    theta = np.array([[1.0, 1.0, 0.1], [1.0, 1.0, 0.2]])
    mask = np.zeros((2, 3), bool)
    mask[:, 2] = True  # the B column
    rule = StopRule(StopTargets(rel_std=0.05, mask=mask, time_s=30.0), 0.1)
    # sd of the B column 0.01: relative 0.1 and 0.05 -> worst 0.1 / 0.05 = 2 -> ratio 4 (squared)
    met, left, ratios = rule.check(fit(0, theta, np.diag([1e-6, 1e-6, 1e-4])), 100, 10.0)
    assert met is None and ratios[REL_STD] == pytest.approx(4.0)
    assert left == pytest.approx(min(100 * 3 * 0.1, 20.0))
    assert rule.check(fit(0, theta, np.diag([1e-6, 1e-6, 1e-6])), 200, 11.0)[0] == REL_STD
    assert rule.check(fit(0, theta, np.diag([1e-6, 1e-6, 1e-4])), 300, 30.0)[0] == TIME_LIMIT


def test_no_targets_no_estimate():
    rule = StopRule(StopTargets(), 0.1)
    assert not rule.targets.any
    met, left, _ = rule.check(fit(1.0), 100, 1.0)
    assert met is None and math.isnan(left)
