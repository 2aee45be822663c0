"""Tests for the baseline input designs (multisine, random Markov, PRBS, feasibility helper)."""

import warnings

import numpy as np
import pytest

from input_design_ros.design.baselines import (
    MultisineResult,
    delta_max_from_frequency,
    max_step,
    orthogonal_multisine,
    prbs,
    ramp_feasible,
    random_markov,
    relative_peak_factor,
)

TOL = 1e-12


def assert_feasible(u, u_prev, lo, hi, d, H, m):
    assert u.shape == (H, m)
    assert np.isfinite(u).all()
    assert (u >= lo - TOL).all() and (u <= hi + TOL).all()
    steps = np.abs(np.diff(np.vstack([u_prev[None, :], u]), axis=0))
    assert (steps <= d + TOL).all(), steps.max(axis=0) - d


def random_problem(rng, m, u_prev_outside=False):
    """Random box containing 0 (deviation convention), random slew limit, u_prev reachable."""
    lo = -rng.uniform(0.1, 3.0, m)
    hi = rng.uniform(0.1, 3.0, m)
    d = rng.uniform(0.01, 1.5, m)
    if u_prev_outside:
        # outside the box but within one slew step of it: exact feasibility is still possible
        side = rng.integers(0, 2, m).astype(bool)
        u_prev = np.where(side, hi + rng.uniform(0, 1, m) * d, lo - rng.uniform(0, 1, m) * d)
    else:
        u_prev = rng.uniform(lo, hi)
    return u_prev, lo, hi, d


# ------------------------------------------------------------------------------------------
# delta_max, RPF, max step
# ------------------------------------------------------------------------------------------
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


def test_relative_peak_factor_known_signals():
    t = np.arange(1000)
    sine = np.sin(2 * np.pi * 5 * t / 1000)
    square = np.sign(sine + 1e-9)
    assert relative_peak_factor(sine) == pytest.approx(1.0, abs=1e-3)
    assert relative_peak_factor(square) == pytest.approx(1 / np.sqrt(2), abs=1e-3)
    r = relative_peak_factor(np.column_stack([sine, 3 * sine, square]))
    assert r.shape == (3,)
    np.testing.assert_allclose(r[:2], r[0])
    # rms about zero, not the mean: a constant offset lowers the RPF
    assert relative_peak_factor(sine + 1.0) < relative_peak_factor(sine)
    assert np.isnan(relative_peak_factor(np.zeros(5)))


def test_max_step():
    u = np.array([[0.0, 1.0], [0.5, 1.0], [0.0, 3.0]])
    np.testing.assert_allclose(max_step(u), [0.5, 2.0])
    np.testing.assert_allclose(max_step(u, u_prev=[-1.0, 1.0]), [1.0, 2.0])
    np.testing.assert_allclose(max_step(u[:1]), [0.0, 0.0])


# ------------------------------------------------------------------------------------------
# ramp_feasible
# ------------------------------------------------------------------------------------------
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


def test_ramp_feasible_keeps_feasible_and_ramps_steps():
    u = np.linspace(-0.5, 0.5, 11)[:, None]
    np.testing.assert_array_equal(ramp_feasible(u, [-0.5], [-1], [1], [0.1 + 1e-12]), u)
    # a step of 2 at slew 0.3 becomes a ramp of ceil(2 / 0.3) = 7 steps
    raw = np.full((10, 1), 1.0)
    v = ramp_feasible(raw, [-1.0], [-1.0], [1.0], [0.3])[:, 0]
    np.testing.assert_allclose(v[:6], -1.0 + 0.3 * np.arange(1, 7))
    np.testing.assert_allclose(v[6:], 1.0)


def test_ramp_feasible_far_outside_box_warns_and_enters():
    with pytest.warns(RuntimeWarning, match="slew limit takes precedence"):
        v = ramp_feasible(np.zeros((10, 1)), [3.0], [-1.0], [1.0], [0.5])[:, 0]
    np.testing.assert_allclose(v[:4], [2.5, 2.0, 1.5, 1.0])
    assert (np.abs(np.diff(np.r_[3.0, v])) <= 0.5 + TOL).all()
    assert (v[3:] <= 1.0).all()


def test_ramp_feasible_inf_and_zero_slew():
    raw = np.array([[5.0, 5.0], [-5.0, -5.0]])
    u = ramp_feasible(raw, [0.0, 0.2], [-1, -1], [1, 1], [np.inf, 0.0])
    np.testing.assert_array_equal(u, [[1.0, 0.2], [-1.0, 0.2]])


# ------------------------------------------------------------------------------------------
# orthogonal multisine
# ------------------------------------------------------------------------------------------
def f16_multisine(**kw):
    m = 4
    a = np.ones(m)
    d = delta_max_from_frequency(a, 1.7, 1 / 15)
    args = dict(H=105, dt=1 / 15, m=m, amplitude=a, f_min=0.1, f_max=1.7, delta_max=d,
                u_prev=np.zeros(m), u_min=-a, u_max=a, seed=0)
    args.update(kw)
    return orthogonal_multisine(**args), d


def test_multisine_orthogonal_distinct_and_feasible():
    r, d = f16_multisine()
    assert isinstance(r, MultisineResult)
    u = r.u
    assert_feasible(u, np.zeros(4), -np.ones(4), np.ones(4), d, 105, 4)
    ks = np.concatenate(r.harmonics)
    assert ks.size == np.unique(ks).size  # no shared frequency
    assert all(h.size >= 2 for h in r.harmonics)
    f = np.concatenate(r.frequencies)
    assert (f >= 0.1 - 1e-12).all() and (f <= 1.7 + 1e-12).all() and not r.widened
    G = u.T @ u
    n = np.sqrt(np.diag(G))
    assert np.abs(G / np.outer(n, n) - np.eye(4)).max() < 1e-10
    np.testing.assert_allclose(u.mean(axis=0), 0, atol=1e-12)
    # starts next to a zero crossing, so no ramp was needed from u_prev = 0
    assert (np.abs(u[0]) <= d + TOL).all()
    np.testing.assert_array_equal(r.ramp_deviation, 0)
    # Reported figures from their definitions, not through the helpers the code uses:
    # RPF = range / (2 sqrt 2 rms about zero) (Morelli), max step from u_prev = 0.
    rpf = np.ptp(u, axis=0) / (2 * np.sqrt(2) * np.sqrt(np.mean(u**2, axis=0)))
    np.testing.assert_allclose(r.rpf, rpf, rtol=1e-12)
    np.testing.assert_allclose(r.max_step, np.maximum(np.abs(u[0]), np.abs(np.diff(u, axis=0)).max(axis=0)))
    np.testing.assert_allclose(np.abs(u).max(axis=0), r.amplitude)
    assert ((r.scale > 0) & (r.scale <= 1)).all()


def test_multisine_short_horizon_still_orthogonal():
    """H = 25 at 2 Hz (C172): the reference's reshape made inputs share harmonics here."""
    m = 4
    a = np.full(m, 0.3)
    d = delta_max_from_frequency(a, 0.9, 0.5)  # f_max below the 1 Hz Nyquist frequency
    r = orthogonal_multisine(25, 0.5, m, a, 0.1, 1.7, d, np.zeros(m), -a, a, seed=3)
    ks = np.concatenate(r.harmonics)
    assert ks.size == np.unique(ks).size
    assert r.band[1] < 1.0  # below Nyquist
    G = r.u.T @ r.u
    n = np.sqrt(np.diag(G))
    assert np.abs(G / np.outer(n, n) - np.eye(m)).max() < 1e-10
    assert_feasible(r.u, np.zeros(m), -a, a, d, 25, m)


def test_multisine_phase_optimiser_beats_schroeder_beats_random():
    m = 2
    a = np.ones(m)
    kw = dict(H=300, dt=0.05, m=m, amplitude=a, f_min=0.1, f_max=2.0, delta_max=np.full(m, 10.0),
              u_prev=np.zeros(m), u_min=-a, u_max=a)
    schroeder = orthogonal_multisine(seed=0, phases="schroeder", **kw).rpf
    opt = orthogonal_multisine(seed=0, phases="optimized", n_starts=2, phase_iters=60, **kw).rpf
    rand = np.array([orthogonal_multisine(seed=s, phases="random", **kw).rpf for s in range(10)])
    assert (opt < schroeder - 0.05).all(), (opt, schroeder)
    assert (schroeder < np.median(rand, axis=0)).all(), (schroeder, rand)
    assert (opt < 1.1).all()


def test_multisine_f16_optimised_rpf_not_worse_than_schroeder():
    opt, _ = f16_multisine()
    sch, _ = f16_multisine(phases="schroeder")
    assert (opt.rpf <= sch.rpf + 1e-9).all()
    assert opt.rpf.mean() < sch.rpf.mean() - 0.05


def test_multisine_deterministic():
    r1, _ = f16_multisine(seed=7)
    r2, _ = f16_multisine(seed=7)
    np.testing.assert_array_equal(r1.u, r2.u)


def test_multisine_slew_scaling():
    m = 2
    a = np.ones(m)
    d = np.array([0.05, 10.0])
    r = orthogonal_multisine(105, 1 / 15, m, a, 0.1, 1.7, d, np.zeros(m), -a, a, seed=0)
    assert r.scale[0] < 1 and r.scale[1] == 1
    assert r.max_step[0] == pytest.approx(0.05, rel=1e-9)
    assert r.amplitude[1] == pytest.approx(1.0)
    assert_feasible(r.u, np.zeros(m), -a, a, d, 105, m)


def test_multisine_band_widened_or_impossible():
    with pytest.warns(RuntimeWarning, match="widened"):
        r = orthogonal_multisine(40, 0.1, 3, np.ones(3), 0.5, 0.6, np.ones(3), np.zeros(3),
                                 -np.ones(3), np.ones(3), seed=0)
    assert r.widened
    ks = np.concatenate(r.harmonics)
    assert ks.size == np.unique(ks).size == 3
    with pytest.raises(ValueError, match="lengthen H"):
        orthogonal_multisine(6, 0.1, 3, np.ones(3), 0.0, 100.0, np.ones(3), np.zeros(3),
                             -np.ones(3), np.ones(3), seed=0)


def test_multisine_n_components_and_box_and_u_prev():
    rng = np.random.default_rng(5)
    for _ in range(15):
        m = int(rng.integers(1, 4))
        u_prev, lo, hi, d = random_problem(rng, m, u_prev_outside=bool(rng.integers(2)))
        r = orthogonal_multisine(120, 0.05, m, rng.uniform(0.1, 4, m), 0.2, 3.0, d, u_prev, lo, hi,
                                 seed=int(rng.integers(100)), n_components=4, phase_iters=20,
                                 n_starts=1)
        assert all(h.size <= 4 for h in r.harmonics)
        assert_feasible(r.u, u_prev, lo, hi, d, 120, m)


# ------------------------------------------------------------------------------------------
# random Markov and PRBS
# ------------------------------------------------------------------------------------------
def test_random_markov_feasible_and_deterministic():
    rng = np.random.default_rng(2)
    for k in range(60):
        m = int(rng.integers(1, 5))
        H = int(rng.integers(1, 80))
        u_prev, lo, hi, d = random_problem(rng, m, u_prev_outside=k % 2 == 1)
        u = random_markov(H, m, d, u_prev, lo, hi, seed=k)
        assert_feasible(u, u_prev, lo, hi, d, H, m)
        np.testing.assert_array_equal(u, random_markov(H, m, d, u_prev, lo, hi, seed=k))


def test_random_markov_statistics():
    m = 3
    u = random_markov(4000, m, np.full(m, 0.01), np.zeros(m), -np.full(m, 10.0), np.full(m, 10.0),
                      seed=0)
    steps = np.diff(np.vstack([np.zeros(m), u]), axis=0)
    assert np.isin(np.round(np.abs(steps), 12), [0.0, 0.01]).all()
    assert np.mean(steps == 0) == pytest.approx(0.75, abs=0.03)
    assert not np.array_equal(u[:, 0], u[:, 1])


def test_prbs_feasible_and_deterministic():
    rng = np.random.default_rng(3)
    for k in range(60):
        m = int(rng.integers(1, 5))
        H = int(rng.integers(1, 120))
        u_prev, lo, hi, d = random_problem(rng, m, u_prev_outside=k % 2 == 1)
        u = prbs(H, m, 0.1, d, u_prev, lo, hi, seed=k)
        assert_feasible(u, u_prev, lo, hi, d, H, m)
        np.testing.assert_array_equal(u, prbs(H, m, 0.1, d, u_prev, lo, hi, seed=k))


def test_prbs_is_maximal_length_and_ramps():
    m, nbits, clock = 3, 5, 4
    N = 2**nbits - 1
    a = np.full(m, 1.0)
    d = np.full(m, 0.7)  # 2a / d -> ceil(2.86) = 3 ramp steps < clock
    H = 2 * N * clock
    u = prbs(H, m, 0.1, d, np.zeros(m), -a, a, seed=1, clock_steps=clock, nbits=nbits)
    assert_feasible(u, np.zeros(m), -a, a, d, H, m)
    ends = u[clock - 1::clock]  # last sample of each bit: the level has been reached
    np.testing.assert_allclose(np.abs(ends), 1.0)
    bits = np.sign(ends)
    for j in range(m):
        b = bits[:, j]
        np.testing.assert_array_equal(b[:N], b[N:2 * N])  # period N ...
        ac = np.array([b[:N] @ np.roll(b[:N], s) for s in range(N)])
        assert ac[0] == N and (ac[1:] == -1).all()  # ... and the m-sequence autocorrelation
        assert b[:N].sum() == 1  # 2^(n-1) ones, 2^(n-1) - 1 zeros
    # inputs differ from each other
    for i in range(m):
        for j in range(i + 1, m):
            assert not np.array_equal(bits[:, i], bits[:, j])
    # a full swing is a ramp at the slew limit
    # a full swing of 2 is a ramp at the slew limit: 0.7, 0.7, 0.6 (the first bit, a swing of 1
    # from u_prev = 0, is 0.7, 0.3)
    steps = np.abs(np.diff(u[clock - 1:], axis=0))
    assert steps.max() == pytest.approx(0.7)
    np.testing.assert_allclose(np.unique(np.round(steps, 9)), [0.0, 0.6, 0.7])


def test_prbs_default_clock_reaches_levels():
    m = 2
    a = np.array([1.0, 0.5])
    d = delta_max_from_frequency(a, 1.7, 1 / 15)
    u = prbs(105, m, 1 / 15, d, np.zeros(m), -a, a, seed=0)
    assert_feasible(u, np.zeros(m), -a, a, d, 105, m)
    # ceil(2 / 0.444) = 5 ramp steps, so the default clock is 6 and each level is reached
    for j in range(m):
        assert np.isclose(np.abs(u[:, j]), a[j]).mean() > 0.2


# ------------------------------------------------------------------------------------------
# argument checking
# ------------------------------------------------------------------------------------------
GOOD = dict(H=10, m=2, delta_max=np.ones(2), u_prev=np.zeros(2), u_min=-np.ones(2),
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
    kw = {**GOOD, **bad}
    with pytest.raises(ValueError, match=name):
        random_markov(**kw)
    with pytest.raises(ValueError, match=name):
        prbs(dt=0.1, **kw)
    with pytest.raises(ValueError, match=name):
        orthogonal_multisine(dt=0.1, amplitude=np.ones(2), f_min=0.1, f_max=2.0, **kw)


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
        orthogonal_multisine(dt=0.1, amplitude=np.ones(2), f_min=2.0, f_max=1.0, **GOOD)
    with pytest.raises(ValueError, match="p_hold"):
        random_markov(p_hold=1.5, **GOOD)
    with pytest.raises(ValueError, match="amplitude"):
        prbs(dt=0.1, **{**GOOD, "u_min": [-np.inf, -1.0], "u_max": [np.inf, 1.0]})
    with pytest.raises(ValueError, match="u"):
        relative_peak_factor(np.array([[np.nan]]))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        ramp_feasible(np.zeros((3, 1)), [1.4], [-1.0], [1.0], [0.5])  # within one step: no warning


def test_box_excluding_zero_oscillates_about_midpoint():
    lo, hi = np.array([0.5, -3.0]), np.array([2.0, -1.0])
    d = np.array([0.2, 0.2])
    u_prev = np.array([1.25, -2.0])
    r = orthogonal_multisine(100, 0.1, 2, np.ones(2), 0.1, 2.0, d, u_prev, lo, hi, seed=0)
    np.testing.assert_allclose(r.center, [1.25, -2.0])
    assert_feasible(r.u, u_prev, lo, hi, d, 100, 2)
    np.testing.assert_allclose(r.u.mean(axis=0), r.center, atol=1e-12)
    u = prbs(100, 2, 0.1, d, u_prev, lo, hi, seed=0)
    assert_feasible(u, u_prev, lo, hi, d, 100, 2)
    np.testing.assert_allclose(u.max(axis=0), hi)
    with pytest.raises(ValueError, match="excludes 0"):
        prbs(10, 1, 0.1, [0.1], [1.0], [0.5], [np.inf], seed=0, amplitude=[0.2])
