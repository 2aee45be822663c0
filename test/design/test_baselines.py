"""The baseline signals of design/baselines.py: orthogonal multisine, random Markov, PRBS and the relative
peak factor."""

import warnings

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from support.design_cases import GOOD_SIGNAL_ARGS, TOL, assert_feasible, assert_within, random_limits, random_problem
from support.hypothesis_settings import FAST, seeds

import input_design_ros.design.baselines as baselines
from input_design_ros.design.baselines import (
    MultisineResult,
    orthogonal_multisine,
    prbs,
    random_markov,
    relative_peak_factor,
)
from input_design_ros.design.slew import delta_max_from_frequency, ramp_feasible

# -- relative_peak_factor ------------------------------------------------------------------------------------------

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


# -- orthogonal multisine: orthogonal, feasible, deterministic -----------------------------------------------------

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


@FAST
@given(seed=seeds, m=st.integers(1, 3), H=st.integers(12, 80))
def test_multisine_within_box_and_slew(seed, m, H):
    rng = np.random.default_rng(seed)
    lo, hi, d, u_prev = random_limits(rng, m)
    dt = 0.05
    res = baselines.orthogonal_multisine(H, dt, m, 0.5 * (hi - lo), 1.0 / (H * dt), 0.8 * 0.5 / dt, d,
                                         u_prev, lo, hi, seed, n_starts=1, phase_iters=5)
    assert res.u.shape == (H, m)
    assert_within(res.u, u_prev, lo, hi, d)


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


def _multisine_kw(**kw):
    base = dict(H=40, dt=0.1, m=2, amplitude=np.ones(2), f_min=0.25, f_max=4.0, delta_max=np.ones(2),
                u_prev=np.zeros(2), u_min=-np.ones(2), u_max=np.ones(2), seed=3)
    base.update(kw)
    return base


# Found by the sampled mutation run of the multisine half of design/baselines.py.
def test_multisine_reports_rpf_and_max_step_of_what_it_commands():
    # A box not containing 0 (centre 2) and a last input far from the signal's start, so the
    # first step (from u_prev) is the largest; both figures recomputed with numpy.
    r = orthogonal_multisine(**_multisine_kw(u_min=np.array([1.0, 1.0]), u_max=np.array([3.0, 3.0]), f_max=1.0,
                                             u_prev=np.array([1.0, 3.0]), delta_max=np.array([2.0, 2.0])))
    x = r.u - 2.0
    rms = np.sqrt(np.mean(x**2, axis=0))
    np.testing.assert_allclose(r.rpf, (x.max(axis=0) - x.min(axis=0)) / (2 * np.sqrt(2) * rms), rtol=1e-12)
    steps = np.abs(np.diff(np.vstack([[1.0, 3.0], r.u]), axis=0)).max(axis=0)
    np.testing.assert_allclose(r.max_step, steps, rtol=1e-12)
    assert np.all(np.abs(r.u[0] - [1.0, 3.0]) > np.abs(np.diff(r.u, axis=0)).max(axis=0) + 0.1)


# Found by the full mutation run of the multisine (design/baselines.py).
def test_multisine_ramp_deviation_is_per_input():
    """Input 0 starts at u_prev = 0.9, farther than delta_max = 0.3 from the signal's start (next to
    a zero crossing, so within one step of 0); input 1 at 0. The same design from u_prev = 0 is the
    designed signal itself, so ramp_deviation is max |u - that| per input: > 0, then 0."""
    kw = _multisine_kw(delta_max=np.full(2, 0.3), phase_iters=0)
    far = orthogonal_multisine(**{**kw, "u_prev": np.array([0.9, 0.0])})
    near = orthogonal_multisine(**kw)
    np.testing.assert_array_equal(near.ramp_deviation, [0.0, 0.0])
    assert far.ramp_deviation.shape == (2,)
    np.testing.assert_allclose(far.ramp_deviation, np.abs(far.u - near.u).max(axis=0), rtol=0, atol=1e-15)
    assert far.ramp_deviation[0] > 0.5 and far.ramp_deviation[1] == 0.0


# Found by the full mutation run of the multisine (design/baselines.py).
def test_multisine_far_start_warning_names_orthogonal_multisine():
    with pytest.warns(RuntimeWarning) as rec:
        orthogonal_multisine(**_multisine_kw(u_prev=[3.0, 0.0], delta_max=[0.5, 0.5], phase_iters=0))
    assert str(rec[0].message).startswith(
        "orthogonal_multisine: u_prev is farther than delta_max outside [u_min, u_max] for inputs [0] (gap [2.0])")


# -- orthogonal multisine: amplitude and centre --------------------------------------------------------------------

# Found by the full mutation run of the multisine (design/baselines.py).
def test_multisine_single_sine_reaches_the_amplitude():
    # One harmonic (T = 4 s, band = 0.25 Hz = harmonic 1): a unit cosine's samples peak at <= 1,
    # and the designed peak |u - center| is still the amplitude, 0.7.
    r = orthogonal_multisine(H=40, dt=0.1, m=1, amplitude=0.7, f_min=0.25, f_max=0.25, delta_max=10.0,
                             u_prev=[0.0], u_min=-1.0, u_max=1.0, seed=0)
    assert r.harmonics[0].tolist() == [1]
    assert np.abs(r.u).max() == pytest.approx(0.7, rel=1e-12)
    np.testing.assert_allclose(r.amplitude, [0.7], rtol=1e-12)


# Found by the full mutation run of the multisine (design/baselines.py).
def test_multisine_infinite_amplitude_fills_a_finite_box():
    # amplitude inf is allowed where the box is finite: the peak is the distance to the nearer bound.
    r = orthogonal_multisine(**_multisine_kw(amplitude=[np.inf, 0.5], u_min=[-1.0, -2.0], u_max=[0.8, 2.0],
                                             delta_max=np.full(2, 10.0), phase_iters=0))
    np.testing.assert_allclose(r.amplitude, [0.8, 0.5], rtol=1e-12)
    np.testing.assert_allclose(np.abs(r.u).max(axis=0), [0.8, 0.5], rtol=1e-12)


# Found by the full mutation run of the multisine (design/baselines.py).
@pytest.mark.parametrize("lo, hi", [(-3.0, -1.0), (1.0, 3.0)])
def test_multisine_about_the_midpoint_of_a_box_excluding_zero(lo, hi):
    # centre -2 (or 2), half-width 1: the peak |u - center| is min(amplitude 5, 1) = 1.
    r = orthogonal_multisine(**_multisine_kw(amplitude=[5.0, 5.0], u_min=[lo, -1.0], u_max=[hi, 1.0],
                                             u_prev=[0.5 * (lo + hi), 0.0], delta_max=np.full(2, 10.0),
                                             phase_iters=0))
    assert r.center[0] == 0.5 * (lo + hi)
    assert r.amplitude[0] == pytest.approx(1.0, rel=1e-12)
    assert np.abs(r.u[:, 0] - r.center[0]).max() == pytest.approx(1.0, rel=1e-12)


# -- orthogonal multisine: harmonics and band ----------------------------------------------------------------------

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


# Found by the sampled mutation run of the multisine half of design/baselines.py.
def test_multisine_widened_above_nyquist_keeps_to_harmonics_below_h_over_2():
    # H = 20, T = 2 s: Nyquist 5 Hz is harmonic 10, which samples cos(pi t) (no sine); a band at
    # 8 Hz is widened downwards to the highest harmonics below it, 9 and 8.
    with pytest.warns(RuntimeWarning, match="widened"):
        r = orthogonal_multisine(**_multisine_kw(H=20, f_min=8.0, f_max=8.0))
    ks = sorted(int(k) for g in r.harmonics for k in g)
    assert ks == [8, 9] and max(ks) < 20 / 2


# Found by the full mutation run of the multisine (design/baselines.py).
def test_multisine_widening_warning_says_what_it_did():
    # H = 20, dt = 0.1: T = 2 s, 1/T = 0.5 Hz, Nyquist 5 Hz (harmonic 10); a band at 8 Hz holds no
    # harmonic below Nyquist, so m = 3 takes the three highest ones, 7, 8 and 9 (3.5 to 4.5 Hz).
    with pytest.warns(RuntimeWarning) as rec:
        r = orthogonal_multisine(**_multisine_kw(H=20, m=3, amplitude=np.ones(3), f_min=8.0, f_max=8.0,
                                                 delta_max=np.ones(3), u_prev=np.zeros(3), u_min=-np.ones(3),
                                                 u_max=np.ones(3), phase_iters=0))
    assert len(rec) == 1
    assert str(rec[0].message) == (
        "orthogonal_multisine: band [8.0, 8.0] Hz holds fewer than m=3 harmonics of 1/T = 0.5 Hz "
        "(T = 2 s, Nyquist 5 Hz); widened to [3.5, 4.5] Hz (harmonics [7, 8, 9])")
    # Which frame it names (stacklevel) is not asserted: mutmut's trampoline adds a frame.
    assert r.widened is True and r.band == (3.5, 4.5)


# Found by the full mutation run of the multisine (design/baselines.py).
@pytest.mark.parametrize("m, f, want", [
    (2, 1.0, [1, 2]),               # band = harmonic 2: the one below it first
    (3, 0.5, [1, 2, 3]),            # band = harmonic 1: nothing below, so upwards
    (9, 0.5, list(range(1, 10))),   # ... up to harmonic 9, the last below H/2 = 10
    (2, 0.75, [1, 2]),              # band between harmonics 1 and 2: the nearest below, then above
])
def test_multisine_widens_downwards_first_then_upwards(m, f, want):
    """H = 20, dt = 0.1 (harmonics of 0.5 Hz, 1..9 below Nyquist); hand-worked expectations."""
    with pytest.warns(RuntimeWarning, match="widened"):
        r = orthogonal_multisine(H=20, dt=0.1, m=m, amplitude=1.0, f_min=f, f_max=f, delta_max=10.0,
                                 u_prev=np.zeros(m), u_min=-1.0, u_max=1.0, seed=0, phase_iters=0)
    assert sorted(int(k) for g in r.harmonics for k in g) == want
    assert r.widened is True


# Found by the full mutation run of the multisine (design/baselines.py).
def test_multisine_band_that_holds_m_harmonics_is_not_widened():
    # T = 2 s: [0.5, 1.0] Hz holds exactly harmonics 1 and 2, one per input: no warning, not widened.
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        r = orthogonal_multisine(H=20, dt=0.1, m=2, amplitude=1.0, f_min=0.5, f_max=1.0, delta_max=10.0,
                                 u_prev=np.zeros(2), u_min=-1.0, u_max=1.0, seed=0, phase_iters=0)
    assert r.widened is False
    assert [g.tolist() for g in r.harmonics] == [[1], [2]]


def _spectrum_harmonics(x):
    """Harmonic indices k < H/2 where the numpy FFT of x has energy (independent of the code)."""
    X = np.fft.fft(x)
    mag = np.abs(X[: (x.size + 1) // 2])
    return np.flatnonzero(mag > 1e-9 * mag.max()), X


# Found by the full mutation run of the multisine (design/baselines.py).
@pytest.mark.parametrize("n_components, want", [
    (None, [list(range(8, 21, 2)), list(range(9, 21, 2))]),
    # 13 candidates 8..20 thinned to 4 spread evenly from end to end: indices 0, 4, 8, 12
    (2, [[8, 16], [12, 20]]),
])
def test_multisine_band_edges_are_inclusive_and_thinning_spans_the_band(n_components, want):
    """H = 80, dt = 0.1: T = 8 s, harmonics of 0.125 Hz; [1.0, 2.5] Hz is harmonics 8..20, both
    edges exactly on a harmonic and so included.  The numpy FFT of each input has energy at
    exactly the reported harmonics."""
    r = orthogonal_multisine(H=80, dt=0.1, m=2, amplitude=1.0, f_min=1.0, f_max=2.5, delta_max=10.0,
                             u_prev=np.zeros(2), u_min=-1.0, u_max=1.0, seed=0, phase_iters=0,
                             n_components=n_components)
    assert [g.tolist() for g in r.harmonics] == want
    assert r.band == (1.0, 2.5)
    for j in range(2):
        np.testing.assert_allclose(r.frequencies[j], np.array(want[j]) / 8.0, rtol=1e-15)
        ks, _ = _spectrum_harmonics(r.u[:, j] - r.center[j])
        assert ks.tolist() == want[j]


def _ms(**kw):
    base = dict(dt=0.1, amplitude=1.0, f_min=0.1, f_max=2.0, **GOOD_SIGNAL_ARGS)
    base.update(kw)
    return orthogonal_multisine(**base)


# Found by the full mutation run of the multisine (design/baselines.py).
def test_multisine_horizon_of_two_m_plus_one_is_long_enough():
    # H = 5: harmonics 1 and 2 lie below H/2 = 2.5, one for each of m = 2 inputs.
    r = _ms(H=5, f_min=0.0, f_max=10.0)
    assert [g.tolist() for g in r.harmonics] == [[1], [2]]


_SHORT_H = ("H=4 gives only 1 harmonics of 1/T below the Nyquist frequency, fewer than m=2 inputs: "
            "distinct frequencies per input are impossible; lengthen H (need H >= 5)")


# Found by the full mutation run of the multisine (design/baselines.py).
@pytest.mark.parametrize("kw, message", [
    (dict(dt=0.0), "dt must be > 0, got 0.0"),
    (dict(dt=-0.1), "dt must be > 0, got -0.1"),
    (dict(amplitude=[1.0, -0.5]), "amplitude must be >= 0, got [1.0, -0.5]"),
    (dict(f_min=0.0, f_max=-0.1), "f_max must be >= 0, got -0.1"),
    (dict(n_components=0), "n_components must be >= 1, got 0"),
    (dict(phase_iters=-1), "phase_iters must be >= 0, got -1"),
    (dict(n_starts=0), "n_starts must be >= 1, got 0"),
    (dict(phases="best"), "phases must be 'optimized', 'schroeder' or 'random', got 'best'"),
    (dict(amplitude=[1.0, np.inf], u_min=[-1.0, -np.inf], u_max=[1.0, np.inf]),
     "amplitude must be finite where the box [u_min, u_max] is unbounded"),
    (dict(H=4), _SHORT_H),
])
def test_multisine_rejects_each_bad_argument_by_name(kw, message):
    with pytest.raises(ValueError) as err:
        _ms(**kw)
    assert str(err.value) == message


# Found by the sampled mutation run of the multisine half of design/baselines.py.
def test_multisine_rejects_a_negative_amplitude():
    with pytest.raises(ValueError, match="amplitude"):
        orthogonal_multisine(**_multisine_kw(amplitude=np.array([1.0, -0.5])))


# -- orthogonal multisine: phases ----------------------------------------------------------------------------------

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


# Found by the sampled mutation run of the multisine half of design/baselines.py.
def test_multisine_phase_iterations_zero_means_schroeder_and_one_means_optimised():
    none = orthogonal_multisine(**_multisine_kw(phase_iters=0))
    schroeder = orthogonal_multisine(**_multisine_kw(phases="schroeder"))
    one = orthogonal_multisine(**_multisine_kw(phase_iters=1))
    for a, b, c in zip(none.phases, schroeder.phases, one.phases):
        np.testing.assert_array_equal(a, b)
        assert np.max(np.abs(np.angle(np.exp(1j * (c - a))))) > 1e-3


def _count_starts(monkeypatch, **kw):
    """How many phase starts each input's optimisation gets."""
    counts = []
    real = baselines._optimise_phases
    monkeypatch.setattr(baselines, "_optimise_phases", lambda theta, starts, *a, **k: counts.append(len(starts)) or
                        real(theta, starts, *a, **k))
    orthogonal_multisine(**_multisine_kw(**kw))
    return counts


# Found by the sampled mutation run of the multisine half of design/baselines.py.
def test_multisine_uses_as_many_starts_as_asked(monkeypatch):
    assert _count_starts(monkeypatch, n_starts=3) == [3, 3]  # Schroeder + 2 random, for each of the two inputs


# Found by the full mutation run of the multisine (design/baselines.py).
def test_multisine_default_is_four_starts(monkeypatch):
    assert _count_starts(monkeypatch, phase_iters=0) == [4, 4]


# Found by the full mutation run of the multisine (design/baselines.py).
def test_multisine_with_no_iterations_keeps_the_best_start_by_peak_factor(monkeypatch):
    """phase_iters=0 with 6 starts: no optimisation, but the best of the starts by the true peak
    factor is kept.  Seed 0, M = 3: a random start beats Schroeder's on each input (by less than
    one unit of peak-to-peak).  The RPF of a sum of M unit cosines at distinct harmonics is
    ptp / (2 sqrt 2 sqrt(M / 2)) = ptp / (2 sqrt M) (Parseval), recomputed from the starts."""
    seen = []
    real = baselines._optimise_phases

    def spy(theta, starts, *a, **k):
        seen.append([np.ptp(np.cos(theta + s).sum(axis=1)) for s in starts])
        return real(theta, starts, *a, **k)

    monkeypatch.setattr(baselines, "_optimise_phases", spy)
    r = orthogonal_multisine(**_multisine_kw(f_max=1.5, n_starts=6, phase_iters=0, seed=0,
                                             delta_max=np.full(2, 10.0)))
    assert [h.size for h in r.harmonics] == [3, 3]
    for j, ptps in enumerate(seen):
        assert np.argmin(ptps) != 0 and ptps[0] - min(ptps) < 1.0  # the case is what it should be
        assert r.rpf[j] == pytest.approx(min(ptps) / (2 * np.sqrt(3)), rel=1e-12)


# Found by the second full mutation run of design/baselines.py.
def test_multisine_random_starts_are_uniform_phases(monkeypatch):
    """The n_starts - 1 random starts are seeded uniform phases on [0, 2 pi) (like
    phases="random"), whatever the number of harmonics M per input (here M = 2, so a range tied
    to M would show).  1000 draws per input: the mean is pi within 5 standard errors
    (2 pi / sqrt(12 * 1000) = 0.057 each), both halves of the circle get about half, and each
    quarter gets 1/4 within 5 standard errors (sqrt(1000 * 3 / 16) = 13.7)."""
    seen = []
    real = baselines._optimise_phases

    def spy(theta, starts, *a, **k):
        seen.append(np.array(starts[1:]))
        return real(theta, starts, *a, **k)

    monkeypatch.setattr(baselines, "_optimise_phases", spy)
    r = orthogonal_multisine(**_multisine_kw(f_max=1.0, n_starts=501, phase_iters=0))
    assert [h.size for h in r.harmonics] == [2, 2]
    for draws in seen:
        x = draws.ravel()
        assert x.size == 1000 and x.min() >= 0.0 and x.max() < 2 * np.pi
        assert abs(x.mean() - np.pi) < 5 * 2 * np.pi / np.sqrt(12 * x.size)
        assert abs(np.mean(x > np.pi) - 0.5) < 5 * np.sqrt(0.25 / x.size)
        counts = np.histogram(x, bins=4, range=(0.0, 2 * np.pi))[0]
        assert np.all(np.abs(counts - 250) < 5 * np.sqrt(1000 * 3 / 16)), counts


def _unshifted(r, j, H):
    return np.mod(r.phases[j] - 2 * np.pi * r.harmonics[j] * r.shift[j] / H, 2 * np.pi)


# Found by the full mutation run of the multisine (design/baselines.py).
def test_multisine_random_phases_are_independent_uniform_draws():
    """phases="random": seeded uniform phases on [0, 2 pi), one per harmonic.  M = 3 harmonics
    (fewer than 2 pi, so a range tied to M would show), 400 seeds: the three phases of a design
    differ, and each quarter of the circle gets 1/4 of the 1200 draws within 5 standard errors
    (sqrt(1200 * 3 / 16) = 15)."""
    draws = []
    for seed in range(400):
        r = orthogonal_multisine(H=40, dt=0.1, m=1, amplitude=1.0, f_min=0.25, f_max=0.75, delta_max=10.0,
                                 u_prev=[0.0], u_min=-1.0, u_max=1.0, seed=seed, phases="random")
        phi = _unshifted(r, 0, 40)
        assert phi.size == 3 and np.min(np.abs(np.diff(np.sort(phi)))) > 1e-9
        draws.append(phi)
    x = np.concatenate(draws)
    counts = np.histogram(x, bins=4, range=(0.0, 2 * np.pi))[0]
    assert np.all(np.abs(counts - 300) < 5 * 15), counts


# Found by the full mutation run of the multisine (design/baselines.py).
def test_multisine_schroeder_phases_are_reported_after_the_shift_and_match_the_spectrum():
    """phases="schroeder": phase_i = -pi i (i - 1) / M before the shift (Schroeder, i = 1..M); the
    reported phases are those of s(t + shift), so phase_i - 2 pi k_i shift / H is Schroeder's; and
    u - center = a * sum cos(2 pi k t / H + phase) with a > 0, so the numpy FFT of u at k has that
    phase and one magnitude for all k (flat spectrum)."""
    H = 40
    r = orthogonal_multisine(**_multisine_kw(phases="schroeder", delta_max=np.full(2, 10.0)))
    assert r.shift.dtype.kind == "i" and r.shift.shape == (2,)
    np.testing.assert_array_equal(r.ramp_deviation, 0.0)
    for j in range(2):
        k = r.harmonics[j]
        M = k.size
        i = np.arange(1, M + 1)
        before = np.angle(np.exp(1j * (r.phases[j] - 2 * np.pi * k * r.shift[j] / H)))
        np.testing.assert_allclose(np.exp(1j * before), np.exp(-1j * np.pi * i * (i - 1) / M), atol=1e-12)
        ks, X = _spectrum_harmonics(r.u[:, j] - r.center[j])
        assert ks.tolist() == k.tolist()
        np.testing.assert_allclose(X[k] / np.abs(X[k]), np.exp(1j * r.phases[j]), atol=1e-9)
        np.testing.assert_allclose(np.abs(X[k]), np.abs(X[k]).mean(), rtol=1e-9)


def _lse(a):
    mx = a.max()
    return mx + np.log(np.exp(a - mx).sum())


# Found by the full mutation run of the multisine (design/baselines.py).
def test_multisine_surrogate_is_soft_max_plus_soft_min_at_the_documented_sharpness(monkeypatch):
    """Each L-BFGS-B stage minimises f(phi) = LSE(beta s) / beta + LSE(-beta s) / beta, s the unit
    signal, with beta = p / sqrt(M / 2) for p = 4, 16, 64 in turn, and the gradient it hands the
    optimiser is that f's (central finite differences, h = 1e-6)."""
    calls = []
    real = baselines.optimize

    class Spy:
        @staticmethod
        def minimize(fun, x0, args=(), **kw):
            calls.append((fun, np.array(x0, dtype=float), args))
            return real.minimize(fun, x0, args=args, **kw)

    monkeypatch.setattr(baselines, "optimize", Spy)
    r = orthogonal_multisine(**_multisine_kw(m=1, amplitude=[1.0], delta_max=[10.0], u_prev=[0.0], u_min=[-1.0],
                                             u_max=[1.0], f_max=1.5, n_starts=1, phase_iters=2))
    k = r.harmonics[0]
    M = k.size
    theta = 2 * np.pi * np.outer(np.arange(40), k) / 40
    assert [c[2] for c in calls] == [(p / np.sqrt(M / 2),) for p in (4.0, 16.0, 64.0)]
    rng = np.random.default_rng(5)
    for fun, _, (beta,) in calls:
        for phi in rng.uniform(0, 2 * np.pi, (3, M)):
            s = np.cos(theta + phi).sum(axis=1)
            f, g = fun(phi, beta)
            assert f == pytest.approx((_lse(beta * s) + _lse(-beta * s)) / beta, rel=1e-12)
            fd = [(fun(phi + e, beta)[0] - fun(phi - e, beta)[0]) / 2e-6 for e in 1e-6 * np.eye(M)]
            np.testing.assert_allclose(g, fd, rtol=1e-5, atol=1e-7)


# Found by the full mutation run of the multisine (design/baselines.py).
def test_multisine_optimiser_is_three_lbfgsb_stages_of_at_most_phase_iters_iterations():
    """Reproduce the documented optimiser independently for one input, one start (Schroeder's) and
    phase_iters = 3: scipy's L-BFGS-B with maxiter 3 on the soft-max surrogate at beta = p / rms,
    p = 4, 16, 64, each stage from the last, the best iterate by true peak-to-peak kept; the
    reported phases are those shifted by the reported shift."""
    from scipy import optimize

    H = 40
    r = orthogonal_multisine(**_multisine_kw(m=1, amplitude=[1.0], delta_max=[10.0], u_prev=[0.0], u_min=[-1.0],
                                             u_max=[1.0], f_max=1.5, n_starts=1, phase_iters=3))
    k = r.harmonics[0]
    M = k.size
    theta = 2 * np.pi * np.outer(np.arange(H), k) / H

    def fg(phi, beta):
        s = np.cos(theta + phi).sum(axis=1)
        wp = np.exp(beta * s - _lse(beta * s))
        wm = np.exp(-beta * s - _lse(-beta * s))
        return (_lse(beta * s) + _lse(-beta * s)) / beta, (wp - wm) @ -np.sin(theta + phi)

    def ptp(phi):
        return np.ptp(np.cos(theta + phi).sum(axis=1))

    i = np.arange(1, M + 1)
    phi = np.mod(-np.pi * i * (i - 1) / M, 2 * np.pi)
    best, best_v = phi, ptp(phi)
    for p in (4.0, 16.0, 64.0):
        res = optimize.minimize(fg, phi, args=(p / np.sqrt(M / 2),), jac=True, method="L-BFGS-B",
                                options={"maxiter": 3})
        assert res.nit <= 3
        phi = res.x
        if ptp(phi) < best_v:
            best, best_v = phi.copy(), ptp(phi)
    want = best + 2 * np.pi * k * r.shift[0] / H
    np.testing.assert_allclose(np.exp(1j * r.phases[0]), np.exp(1j * want), atol=1e-7)


# Found by the full mutation run of the multisine (design/baselines.py).
def test_zero_crossing_shift_picks_a_sample_next_to_a_sign_change():
    """Hand-worked: in [3, 1, 3, -3] (circular) the signs change entering index 3 and index 0, so the
    candidates are 0, 2, 3 (|s| = 3 each; the first wins); index 1 is nearer 0 but is no crossing.
    With no sign change at all, the sample nearest 0."""
    assert baselines._zero_crossing_shift(np.array([3.0, 1.0, 3.0, -3.0])) == 0
    assert baselines._zero_crossing_shift(np.array([2.0, -0.5, 1.0, 3.0])) == 1
    assert baselines._zero_crossing_shift(np.array([1.0, 2.0, 0.5])) == 2


# -- orthogonal multisine: the deadline of the phase search --------------------------------------------------------

class _Clock:
    """perf_counter reads the given values in turn, then the last one for ever."""

    def __init__(self, *readings):
        self.readings = list(readings)

    def perf_counter(self):
        return self.readings.pop(0) if len(self.readings) > 1 else self.readings[0]


# Found by the full mutation run of the multisine (design/baselines.py).
def test_multisine_deadline_reached_exactly_stops_before_any_stage(monkeypatch):
    """A clock reading exactly the deadline has reached it ("stop there"): no stage runs, and the
    first start, Schroeder's, is what is returned for both inputs."""
    monkeypatch.setattr(baselines, "time", _Clock(1.0))
    r = orthogonal_multisine(**_multisine_kw(deadline=1.0))
    monkeypatch.undo()
    schroeder = orthogonal_multisine(**_multisine_kw(phases="schroeder"))
    for a, b in zip(r.phases, schroeder.phases):
        np.testing.assert_array_equal(a, b)


def _stopped_by_the_clock(monkeypatch, clock):
    """Multisines under a stand-in clock with deadline 1.0 (100 and 1 phase iterations per
    stage), and the Schroeder multisine under the real one."""
    def run(**kw):
        monkeypatch.setattr(baselines, "time", clock())
        return orthogonal_multisine(**_multisine_kw(n_starts=1, deadline=1.0, **kw))

    stopped, one = run(phase_iters=100), run(phase_iters=1)
    monkeypatch.undo()
    return stopped, one, orthogonal_multisine(**_multisine_kw(phases="schroeder"))


# Found by the full mutation run of the multisine (design/baselines.py).
def test_multisine_deadline_reached_exactly_inside_a_stage_stops_it(monkeypatch):
    """The clock reads 0 when the first stage starts and exactly the deadline from then on: the
    stage stops after its first iteration, as a stage limited to one iteration does (whose own
    first iteration ends the run the same way), and not after 100."""
    stopped, one, schroeder = _stopped_by_the_clock(monkeypatch, lambda: _Clock(0.0, 1.0))
    np.testing.assert_array_equal(stopped.phases[0], one.phases[0])
    assert np.max(np.abs(np.angle(np.exp(1j * (stopped.phases[0] - schroeder.phases[0]))))) > 1e-3


class _StepClock:
    """A stand-in for the time module whose perf_counter reads 0 once and 2 from then on: a
    deadline of 1 passes right after the first reading, whatever the machine's speed."""

    def __init__(self):
        self.readings = 0

    def perf_counter(self):
        self.readings += 1
        return 0.0 if self.readings == 1 else 2.0


# Found by the second full mutation run of design/baselines.py.
def test_multisine_deadline_passing_inside_a_stage_stops_that_stage(monkeypatch):
    """deadline: "stop there with the best phases so far".  The clock passes the deadline just
    after the first stage of input 0 has started, so that stage stops after the iteration it is
    in: the phases are those of a stage limited to one iteration (phase_iters=1, where the
    same clock stops the run before the second stage), not of a stage run to its 100
    iterations; input 1, started after the deadline, keeps Schroeder's phases."""
    stopped, one_iteration, schroeder = _stopped_by_the_clock(monkeypatch, _StepClock)
    np.testing.assert_array_equal(stopped.phases[0], one_iteration.phases[0])
    np.testing.assert_array_equal(stopped.u, one_iteration.u)
    assert np.max(np.abs(np.angle(np.exp(1j * (stopped.phases[0] - schroeder.phases[0]))))) > 1e-3
    np.testing.assert_array_equal(stopped.phases[1], schroeder.phases[1])


# -- random Markov -------------------------------------------------------------------------------------------------

def test_random_markov_feasible_and_deterministic():
    rng = np.random.default_rng(2)
    for k in range(60):
        m = int(rng.integers(1, 5))
        H = int(rng.integers(1, 80))
        u_prev, lo, hi, d = random_problem(rng, m, u_prev_outside=k % 2 == 1)
        u = random_markov(H, m, d, u_prev, lo, hi, seed=k)
        assert_feasible(u, u_prev, lo, hi, d, H, m)
        np.testing.assert_array_equal(u, random_markov(H, m, d, u_prev, lo, hi, seed=k))


@FAST
@given(seed=seeds, m=st.integers(1, 3), H=st.integers(2, 40), p_hold=st.floats(0.0, 0.95))
def test_random_markov_within_box_and_slew(seed, m, H, p_hold):
    rng = np.random.default_rng(seed)
    lo, hi, d, u_prev = random_limits(rng, m)
    u = baselines.random_markov(H, m, d, u_prev, lo, hi, seed, p_hold=p_hold)
    assert u.shape == (H, m)
    assert_within(u, u_prev, lo, hi, d)


def test_random_markov_statistics():
    m = 3
    u = random_markov(4000, m, np.full(m, 0.01), np.zeros(m), -np.full(m, 10.0), np.full(m, 10.0),
                      seed=0)
    steps = np.diff(np.vstack([np.zeros(m), u]), axis=0)
    assert np.isin(np.round(np.abs(steps), 12), [0.0, 0.01]).all()
    assert np.mean(steps == 0) == pytest.approx(0.75, abs=0.03)
    assert not np.array_equal(u[:, 0], u[:, 1])


WIDE = dict(u_prev=np.zeros(2), u_min=np.full(2, -100.0), u_max=np.full(2, 100.0))


# Found by the first full mutation run of design/baselines.py.
def test_random_markov_coin_is_fair_and_steps_are_exactly_delta():
    """p_hold = 0: every step moves by exactly +-delta_max (here 2.0 > 1, so a step scaled by
    1/delta would show) with a fair coin: the fraction of up-steps is 1/2 within 4 standard
    errors of a binomial over all the draws."""
    H = 400
    u = random_markov(H, 2, np.full(2, 2.0), seed=3, p_hold=0.0, **WIDE)
    steps = np.diff(np.vstack([np.zeros(2), u]), axis=0)
    inside = np.abs(u).max(axis=1) < 98.0  # away from the bounds, where steps are partial
    np.testing.assert_allclose(np.abs(steps[inside]), 2.0)
    up = np.mean(steps[inside] > 0)
    assert abs(up - 0.5) < 4 * np.sqrt(0.25 / steps[inside].size)


# Found by the second full mutation run of design/baselines.py.
def test_random_markov_holds_with_p_hold_and_steps_up_or_down_with_equal_odds():
    """p_hold = 0.3: each step holds with probability 0.3, else moves by exactly +delta or
    -delta with probability 0.35 each; binomial tolerances of 4 standard errors over the
    H * m = 6000 draws (a wide box, so no step is cut at a bound)."""
    H, m, p = 3000, 2, 0.3
    u = random_markov(H, m, np.full(m, 0.01), np.zeros(m), np.full(m, -100.0), np.full(m, 100.0), seed=11, p_hold=p)
    steps = np.round(np.diff(np.vstack([np.zeros(m), u]), axis=0) / 0.01, 9)
    assert np.isin(steps, [-1.0, 0.0, 1.0]).all()
    n = steps.size
    for value, prob in ((0.0, p), (1.0, (1 - p) / 2), (-1.0, (1 - p) / 2)):
        assert abs(np.mean(steps == value) - prob) < 4 * np.sqrt(prob * (1 - prob) / n), value


# Found by the first full mutation run of design/baselines.py.
# slew_step (design/slew.py) computes sign(0) * inf = nan for an infinite slew limit and then discards it
# (np.where picks the target): harmless, but numpy warns; reported to design/'s owner.
@pytest.mark.filterwarnings("ignore:invalid value encountered in multiply:RuntimeWarning")
def test_random_markov_hold_probability_edges_and_arguments():
    held = random_markov(20, 2, np.full(2, 0.1), seed=0, p_hold=1.0, **{**WIDE, "u_prev": [0.3, -0.2]})
    np.testing.assert_array_equal(held, np.tile([0.3, -0.2], (20, 1)))
    random_markov(5, 2, np.full(2, 0.1), seed=0, p_hold=0.0, **WIDE)
    with pytest.raises(ValueError) as err:
        random_markov(5, 2, np.full(2, 0.1), seed=0, p_hold=1.5, **WIDE)
    assert str(err.value) == "p_hold must be in [0, 1], got 1.5"
    with pytest.raises(ValueError) as err:
        random_markov(5, 2, np.full(2, 0.1), seed=0, p_hold="often", **WIDE)
    assert str(err.value) == "p_hold must be a real number, got 'often'"
    # An infinite slew limit is fine in a bounded box, not in an unbounded one.
    u = random_markov(50, 2, np.full(2, np.inf), seed=0, **WIDE)
    assert np.isin(u, [-100.0, 0.0, 100.0]).all()
    with pytest.raises(ValueError) as err:
        random_markov(5, 2, [np.inf, 0.1], np.zeros(2), [-np.inf, -1.0], [1.0, 1.0], 0)
    assert str(err.value) == "delta_max must be finite for inputs whose box [u_min, u_max] is unbounded"
    with pytest.warns(RuntimeWarning, match=r"^random_markov: u_prev is farther than delta_max"):
        random_markov(5, 1, [0.1], [5.0], [-1.0], [1.0], 0)


# -- PRBS ----------------------------------------------------------------------------------------------------------

def test_prbs_feasible_and_deterministic():
    rng = np.random.default_rng(3)
    for k in range(60):
        m = int(rng.integers(1, 5))
        H = int(rng.integers(1, 120))
        u_prev, lo, hi, d = random_problem(rng, m, u_prev_outside=k % 2 == 1)
        u = prbs(H, m, 0.1, d, u_prev, lo, hi, seed=k)
        assert_feasible(u, u_prev, lo, hi, d, H, m)
        np.testing.assert_array_equal(u, prbs(H, m, 0.1, d, u_prev, lo, hi, seed=k))


@FAST
@given(seed=seeds, m=st.integers(1, 3), H=st.integers(2, 60), clock=st.integers(1, 5))
def test_prbs_within_box_and_slew(seed, m, H, clock):
    rng = np.random.default_rng(seed)
    lo, hi, d, u_prev = random_limits(rng, m)
    u = baselines.prbs(H, m, 0.05, d, u_prev, lo, hi, seed, clock_steps=clock)
    assert u.shape == (H, m)
    assert_within(u, u_prev, lo, hi, d)


# Found in review: a degenerate input that once raised out of plan_inputs.
def test_tiny_slew_limit_does_not_blow_up_prbs():
    from input_design_ros.design.baselines import prbs

    u = prbs(50, 2, 0.1, np.full(2, 1e-12), np.zeros(2), -np.ones(2), np.ones(2), 0)
    assert u.shape == (50, 2) and np.all(np.abs(u) <= 50e-12 * (1 + 1e-9))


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


def _m_sequence_15():
    """The 15-bit m-sequence scipy.signal.max_len_seq(4) documents (taps [3], state all ones):
    b[n + 4] = b[n] xor b[n + 3] from 1, 1, 1, 1."""
    b = [1, 1, 1, 1]
    while len(b) < 15:
        b.append(b[-4] ^ b[-1])
    return np.array(b)


# Found by the second full mutation run of design/baselines.py.
def test_prbs_inputs_are_the_documented_m_sequence_and_its_reversal_shifted_n_over_m_apart():
    """prbs docstring: even inputs get the m-sequence itself, odd inputs its time reversal (the
    reciprocal polynomial's m-sequence), input j circularly shifted by r + j * N // m bits with
    r seeded: the inputs' starts are spread evenly round the period, and inputs 0 and 1 are
    different m-sequences (not shifts of each other), so no input is a delayed copy of its
    neighbour.  N = 15, m = 4: shifts r, r + 3, r + 7, r + 11 (input 2 is input 0 seven bits on,
    input 3 is input 1 eight bits on)."""
    N, m = 15, 4
    base = _m_sequence_15()
    rev = base[::-1]
    assert not any(np.array_equal(rev, np.roll(base, s)) for s in range(N))  # really different
    for seed in (0, 5):
        u = prbs(N, m, 0.1, np.full(m, 10.0), np.zeros(m), -np.ones(m), np.ones(m), seed=seed,
                 clock_steps=1, nbits=4)
        bits = (u > 0).astype(int)
        r = [s for s in range(N) if np.array_equal(bits[:, 0], np.roll(base, -s))]
        assert len(r) == 1, "input 0 is not a circular shift of the m-sequence"
        for j in range(m):
            want = np.roll(base if j % 2 == 0 else rev, -((r[0] + j * N // m) % N))
            np.testing.assert_array_equal(bits[:, j], want, err_msg=f"input {j}, seed {seed}")


def _levels(u):
    return sorted(set(np.round(u.ravel(), 12)))


# Found by the first full mutation run of design/baselines.py.
def test_prbs_levels_about_the_box_centre_and_given_amplitude():
    # A box below zero: levels are its ends (centre -2, largest symmetric amplitude 1), and
    # the default amplitude is exactly that 1 (bit 1 -> the upper level).
    u = prbs(120, 1, 0.1, [10.0], [-2.0], [-3.0], [-1.0], seed=0, clock_steps=3)
    assert _levels(u) == [-3.0, -1.0]
    np.testing.assert_array_equal(u, prbs(120, 1, 0.1, [10.0], [-2.0], [-3.0], [-1.0], seed=0, clock_steps=3,
                                          amplitude=[1.0]))
    with pytest.raises(ValueError) as err:
        prbs(20, 1, 0.1, [1.0], [0.0], [-np.inf], [np.inf], seed=0)
    assert str(err.value) == "amplitude is required when the box [u_min, u_max] is unbounded"
    # A given amplitude is used, and capped by the box.
    box = dict(u_prev=[0.0, 0.0], u_min=[-1.0, -1.0], u_max=[1.0, 1.0])
    u = prbs(120, 2, 0.1, [10.0, 10.0], seed=0, clock_steps=3, amplitude=[0.25, 5.0], **box)
    assert _levels(u[3:, 0]) == [-0.25, 0.25] and _levels(u[3:, 1]) == [-1.0, 1.0]
    for bad, message in ((-0.5, "amplitude must be >= 0, got [-0.5, -0.5]"),
                         (np.inf, "amplitude must be finite, got [inf, inf]")):
        with pytest.raises(ValueError) as err:
            prbs(20, 2, 0.1, [1.0, 1.0], seed=0, amplitude=bad, **box)
        assert str(err.value) == message


# Found by the second full mutation run of design/baselines.py.
@pytest.mark.parametrize("amplitude", [None, [0.5]])
@pytest.mark.parametrize("c", [-2.0, 2.0])
def test_prbs_about_an_offset_centre_is_the_zero_centred_sequence_moved(c, amplitude):
    """Levels are centre +- amplitude: a box [c - 1, c + 1] that excludes 0 (centre c) gives the
    sequence of the box [-1, 1] moved by c, with the same default amplitude (1) and clock, for a
    box below zero as for one above it."""
    kw = dict(delta_max=[0.5], seed=4, amplitude=amplitude)
    zero = prbs(80, 1, 0.1, u_prev=[0.0], u_min=[-1.0], u_max=[1.0], **kw)
    moved = prbs(80, 1, 0.1, u_prev=[c], u_min=[c - 1.0], u_max=[c + 1.0], **kw)
    np.testing.assert_allclose(moved, zero + c, atol=1e-12)
    a = 1.0 if amplitude is None else 0.5
    assert moved.min() == pytest.approx(c - a) and moved.max() == pytest.approx(c + a)  # both levels reached


# Found by the first full mutation run of design/baselines.py.
def test_prbs_bit_period_sets_the_clock():
    box = dict(u_prev=[-1.0], u_min=[-1.0], u_max=[1.0])
    by_period = prbs(90, 1, 0.1, [10.0], seed=4, bit_period=0.5, nbits=4, **box)
    by_clock = prbs(90, 1, 0.1, [10.0], seed=4, clock_steps=5, nbits=4, **box)
    np.testing.assert_array_equal(by_period, by_clock)
    # Every level is held for a multiple of 5 samples.
    changes = np.flatnonzero(np.diff(by_clock[:, 0]))
    assert changes.size and np.all((changes + 1) % 5 == 0)
    # A bit shorter than a sample still clocks once per sample.
    np.testing.assert_array_equal(prbs(30, 1, 0.1, [10.0], seed=4, bit_period=0.01, nbits=4, **box),
                                  prbs(30, 1, 0.1, [10.0], seed=4, clock_steps=1, nbits=4, **box))
    for kw, message in (
        (dict(clock_steps=2, bit_period=0.2), "give clock_steps or bit_period, not both"),
        (dict(bit_period=0.0), "bit_period must be > 0, got 0.0"),
        (dict(clock_steps=0), "clock_steps must be >= 1, got 0"),
    ):
        with pytest.raises(ValueError) as err:
            prbs(30, 1, 0.1, [10.0], seed=4, **kw, **box)
        assert str(err.value) == message
    with pytest.raises(ValueError) as err:
        prbs(30, 1, 0.0, [10.0], seed=4, **box)
    assert str(err.value) == "dt must be > 0, got 0.0"


def test_prbs_default_clock_reaches_levels():
    m = 2
    a = np.array([1.0, 0.5])
    d = delta_max_from_frequency(a, 1.7, 1 / 15)
    u = prbs(105, m, 1 / 15, d, np.zeros(m), -a, a, seed=0)
    assert_feasible(u, np.zeros(m), -a, a, d, 105, m)
    # ceil(2 / 0.444) = 5 ramp steps, so the default clock is 6 and each level is reached
    for j in range(m):
        assert np.isclose(np.abs(u[:, j]), a[j]).mean() > 0.2


# Found by the first full mutation run of design/baselines.py.
def test_prbs_default_clock_and_register_length():
    """Default clock: ramp steps ceil(2 a / delta) + 1 over the inputs that can move; default
    register: the longest m-sequence with one whole period N clock <= H (at least 2 bits)."""
    box = dict(u_prev=[0.0, 0.0], u_min=[-1.0, -1.0], u_max=[1.0, 1.0])

    def same(H, d, **explicit):
        np.testing.assert_array_equal(prbs(H, 2, 0.1, d, seed=2, **box),
                                      prbs(H, 2, 0.1, d, seed=2, **explicit, **box))

    same(100, [0.7, 0.7], clock_steps=4, nbits=4)    # ceil(2 / 0.7) + 1 = 4; 15 * 4 <= 100 < 31 * 4
    same(124, [0.7, 0.7], clock_steps=4, nbits=5)    # 31 * 4 = 124 fits exactly
    same(100, [10.0, 10.0], clock_steps=2, nbits=5)  # ceil(0.2) + 1 = 2; 31 * 2 <= 100 < 63 * 2
    same(100, [0.0, 0.7], clock_steps=4, nbits=4)    # an input that cannot move does not count
    same(100, [0.0, 0.3], clock_steps=8, nbits=3)    # ceil(6.67) + 1 = 8; 7 * 8 <= 100 < 15 * 8
    same(5, [0.7, 0.7], clock_steps=4, nbits=2)      # too short for one period: the minimum
    # A zero amplitude (box [0, 1] about 0) needs no ramp: the other input sets the clock.
    u = prbs(100, 2, 0.1, [0.7, 0.7], [0.0, 0.0], [0.0, -1.0], [1.0, 1.0], seed=2)
    np.testing.assert_array_equal(u[:, 0], 0.0)
    np.testing.assert_array_equal(u, prbs(100, 2, 0.1, [0.7, 0.7], [0.0, 0.0], [0.0, -1.0], [1.0, 1.0],
                                          seed=2, clock_steps=4, nbits=4))
    with pytest.raises(ValueError) as err:
        prbs(100, 2, 0.1, [0.7, 0.7], seed=2, nbits=33, **box)
    assert str(err.value) == "nbits must be <= 32, got 33"


# Found by the second full mutation run of design/baselines.py.
def test_prbs_default_clock_and_register_at_their_boundaries():
    """Default clock ceil(2 a / delta) + 1, counting only inputs that can move; default register
    the longest with N * clock <= H.  Each case worked by hand."""
    def same(H, m, d, box, **explicit):
        np.testing.assert_array_equal(prbs(H, m, 0.1, d, np.zeros(m), seed=2, **box),
                                      prbs(H, m, 0.1, d, np.zeros(m), seed=2, **explicit, **box))

    half = dict(u_min=[-0.5], u_max=[0.5])
    same(100, 1, [0.3], half, clock_steps=5, nbits=4)      # a = 0.5: ceil(1 / 0.3) + 1 = 5; 15 * 5 <= 100 < 31 * 5
    one = dict(u_min=[-1.0, -1.0], u_max=[1.0, 1.0])
    same(60, 2, [10.0, 10.0], one, clock_steps=2, nbits=4)  # 31 * 2 = 62 > 60: 4 bits
    same(62, 2, [10.0, 10.0], one, clock_steps=2, nbits=5)  # 31 * 2 = 62 fits exactly: 5 bits
    # An input with delta_max = 0 (a = 1) cannot move, so it does not lengthen the clock:
    # ceil(2 / 10) + 1 = 2 from the other input (not ceil(2 / 1) + 1 = 3).
    same(100, 2, [0.0, 10.0], one, clock_steps=2, nbits=5)
    # No input can move: nothing to clock; every input holds u_prev.
    held = prbs(10, 2, 0.1, [0.0, 0.0], [0.2, -0.3], seed=0, **one)
    np.testing.assert_array_equal(held, np.tile([0.2, -0.3], (10, 1)))


# Found by the second full mutation run of design/baselines.py.
# slew_step's sign(0) * inf (see above): harmless nan that numpy warns about.
@pytest.mark.filterwarnings("ignore:invalid value encountered in multiply:RuntimeWarning")
def test_prbs_default_clock_is_one_sample_when_no_input_needs_a_ramp():
    """An infinite slew limit jumps between the levels (ceil(2 a / inf) = 0 ramp steps) and a
    zero amplitude (box [0, 1] about 0) has nothing to ramp: the default clock is 0 + 1 = 1
    sample per bit, and the register the longest with N <= 100 (63, 6 bits)."""
    args = (100, 2, 0.1, [np.inf, 0.5], [0.0, 0.0], [-1.0, 0.0], [1.0, 1.0])
    u = prbs(*args, seed=2)
    np.testing.assert_array_equal(u, prbs(*args, seed=2, clock_steps=1, nbits=6))
    assert set(u[:, 0]) == {-1.0, 1.0} and (u[:, 1] == 0.0).all()


# Found by the second full mutation run of design/baselines.py.
def test_prbs_warning_names_prbs():
    with pytest.warns(RuntimeWarning, match=r"^prbs: u_prev is farther than delta_max outside .* inputs \[0\] "
                                            r"\(gap \[2\.0\]\).* after \[4\.0\] steps"):
        u = prbs(10, 1, 0.1, [0.5], [3.0], [-1.0], [1.0], seed=0)
    np.testing.assert_allclose(u[:4, 0], [2.5, 2.0, 1.5, 1.0])


# -- every design: boxes that exclude zero, touch it or are pinned -------------------------------------------------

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


# Found by the second full mutation run of design/baselines.py.
def test_a_box_with_zero_on_its_edge_or_inside_oscillates_about_zero():
    """The centre is 0 whenever the box contains 0, including 0 on its edge: then the largest
    symmetric amplitude is the distance to the nearer bound (0.5 for [-1, 0.5], 0 for [-1, 0]),
    not half the box about its midpoint."""
    kw = dict(delta_max=[10.0], u_prev=[0.0], seed=0, clock_steps=2)
    inside = prbs(60, 1, 0.1, u_min=[-1.0], u_max=[0.5], **kw)
    assert sorted(set(inside[:, 0])) == [-0.5, 0.5]
    np.testing.assert_array_equal(prbs(60, 1, 0.1, u_min=[-1.0], u_max=[0.0], **kw), 0.0)
    ms = dict(H=40, dt=0.1, m=1, amplitude=[1.0], f_min=0.25, f_max=2.0, delta_max=[10.0], u_prev=[0.0],
              seed=0, phase_iters=0)
    r = orthogonal_multisine(u_min=[-1.0], u_max=[0.5], **ms)
    np.testing.assert_array_equal(r.center, [0.0])
    assert np.abs(r.u).max() == pytest.approx(0.5, rel=1e-12)
    edge = orthogonal_multisine(u_min=[-1.0], u_max=[0.0], **ms)
    np.testing.assert_array_equal(edge.center, [0.0])
    np.testing.assert_array_equal(edge.u, 0.0)


# Found by the second full mutation run of design/baselines.py.
def test_a_pinned_box_is_valid_and_holds_its_value():
    """u_min == u_max is a valid box (only u_min > u_max is rejected): every design holds that
    input at the pinned value while the other one moves."""
    box = dict(u_min=[0.3, -1.0], u_max=[0.3, 1.0])
    u = ramp_feasible([[5.0, 5.0], [-5.0, -5.0]], [0.3, 0.0], delta_max=[0.5, 0.5], **box)
    np.testing.assert_array_equal(u, [[0.3, 0.5], [0.3, 0.0]])  # input 1: towards 1, then towards -1
    multisine = orthogonal_multisine(40, 0.1, 2, 1.0, 0.25, 2.0, [0.5, 0.5], [0.3, 0.0], seed=1, phase_iters=0, **box)
    for u in (random_markov(30, 2, [0.5, 0.5], [0.3, 0.0], seed=1, **box),
              prbs(30, 2, 0.1, [0.5, 0.5], [0.3, 0.0], seed=1, **box), multisine.u):
        np.testing.assert_array_equal(u[:, 0], 0.3)
        assert np.ptp(u[:, 1]) > 0
