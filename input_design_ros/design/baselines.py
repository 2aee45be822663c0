"""The baseline signals the informative-input planners are compared against (and may start from).

Everything here is pure numpy/scipy (no ROS, no solver) and deterministic given ``seed``
(``np.random.default_rng(seed)``).

Conventions shared by every function
------------------------------------
- Inputs are *deviations* in the caller's units (e.g. rad or normalised command on top of trim).
- ``H`` is the number of planned steps, ``dt`` the sample period [s], ``m`` the number of inputs.
- ``u_prev`` (m,) is the last applied input; the first planned value ``u[0]`` is one step after it.
- ``u_min``, ``u_max`` (m,) are the amplitude box (``±inf`` allowed where a function does not need
  a finite box); ``delta_max`` (m,) is the largest allowed ``|u_{t+1} - u_t|`` per step, *including*
  the first step ``|u[0] - u_prev|`` (``inf`` = no slew limit, ``0`` = hold ``u_prev``).
  Scalars are broadcast to (m,).
- Every returned sequence has shape (H, m) and satisfies ``u_min <= u <= u_max`` and
  ``|u[0] - u_prev| <= delta_max``, ``|u[t+1] - u[t]| <= delta_max`` (to rounding, ~1e-15).
  The one case where both cannot hold is ``u_prev`` farther than ``delta_max`` outside the box:
  then the slew limit wins (an actuator cannot jump), the sequence ramps into the box at the slew
  limit and is inside it from then on; :func:`~input_design_ros.design.slew.ramp_feasible` documents this
  and warns.

Contents
--------
- :func:`relative_peak_factor` -- Morelli's figure of merit (``max_step`` and the slew rule
  itself, :func:`~input_design_ros.design.slew.ramp_feasible`, live in :mod:`.slew`).
- :func:`orthogonal_multisine` -- Morelli (2021) orthogonal phase-optimised multisines.
- :func:`random_markov` -- the reference's "random" baseline.
- :func:`prbs` -- maximal-length PRBS with slew-limited transitions.

Bad arguments (NaN, wrong shapes, negative ``delta_max``, ``u_min > u_max``, ``H < 1``, ...) raise
``ValueError`` naming the argument.
"""

from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass

import numpy as np
from scipy import optimize

from .arguments import box_args, columns_arg, float_arg, int_arg, vec_arg
from .slew import check_start, max_step, ramp_unchecked, slew_step

__all__ = [
    "MultisineResult",
    "orthogonal_multisine",
    "prbs",
    "random_markov",
    "relative_peak_factor",
]


def _common_args(H, m, delta_max, u_prev, u_min, u_max):
    H = int_arg("H", H)
    m = int_arg("m", m)
    d = vec_arg("delta_max", delta_max, m, nonneg=True)
    up = vec_arg("u_prev", u_prev, m, allow_inf=False)
    lo, hi = box_args(u_min, u_max, m)
    return H, m, d, up, lo, hi


def _center_of(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """0 where the box contains 0 (deviation convention), else the box midpoint."""
    has0 = (lo <= 0.0) & (0.0 <= hi)
    bad = np.flatnonzero(~has0 & ~(np.isfinite(lo) & np.isfinite(hi)))
    if bad.size:
        raise ValueError(f"u_min/u_max: the box of inputs {bad.tolist()} excludes 0 and is unbounded, "
                         f"so there is no centre to oscillate about")
    with np.errstate(invalid="ignore"):
        return np.where(has0, 0.0, 0.5 * (lo + hi))


def relative_peak_factor(u):
    """Relative peak factor per input, Morelli's definition.

    ``RPF_j = (max_t u_tj - min_t u_tj) / (2 sqrt(2) rms_j)`` with ``rms_j = sqrt(mean_t u_tj^2)``
    taken about **zero** (not about the mean): ``u`` is a perturbation about trim, so an offset
    counts as excitation. A single full sine has RPF 1; a square wave 1/sqrt(2) ~= 0.707. Lower is
    better (more energy for a given amplitude). A column that is identically zero has RPF ``nan``.

    Parameters
    ----------
    u : array (H, m) or (H,)
        Input sequence(s), any units.

    Returns
    -------
    ndarray (m,) (a float for 1-D ``u``), dimensionless.
    """
    a, one_d = columns_arg("u", u)
    rms = np.sqrt(np.mean(a * a, axis=0))
    ptp = a.max(axis=0) - a.min(axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        r = np.where(rms > 0, ptp / (2.0 * math.sqrt(2.0) * np.where(rms > 0, rms, 1.0)), np.nan)
    return float(r[0]) if one_d else r


# --------------------------------------------------------------------------------------------
# orthogonal multisine
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class MultisineResult:
    """Output of :func:`orthogonal_multisine`.

    Attributes
    ----------
    u : ndarray (H, m)
        The feasible input sequence (deviations, input units).
    harmonics : tuple of m int arrays
        Harmonic indices ``k`` of each input (frequency ``k / (H dt)``); no index is shared.
    frequencies : tuple of m float arrays
        The same as frequencies [Hz].
    phases : tuple of m float arrays
        Phases [rad] after the time shift: before amplitude scaling input j is
        ``sum_i cos(2 pi k_i t / H + phase_i)``, ``t = 0..H-1``.
    rpf : ndarray (m,)
        Relative peak factor of each returned column about ``center`` (see
        :func:`relative_peak_factor`).
    scale : ndarray (m,)
        Factor (<= 1) by which the amplitude was reduced so the largest step respects
        ``delta_max`` (1 = amplitude-limited, < 1 = slew-limited).
    amplitude : ndarray (m,)
        Peak ``|u - center|`` of the designed signal (box-fitted amplitude times ``scale``).
    max_step : ndarray (m,)
        Largest ``|Δu|`` of ``u`` including the first step from ``u_prev``.
    shift : ndarray (m,) int
        Circular shift [samples] applied so each signal starts next to a zero crossing.
    center : ndarray (m,)
        Value the signal oscillates about (0 unless the box excludes 0; then its midpoint).
    band : tuple (f_lo, f_hi)
        Lowest and highest frequency used [Hz].
    widened : bool
        True if the requested band held fewer than m harmonics and was widened.
    ramp_deviation : ndarray (m,)
        ``max |u - designed signal|``: nonzero only if :func:`ramp_feasible` had to ramp from a
        ``u_prev`` away from the signal's start (orthogonality then holds only approximately).
    """

    u: np.ndarray
    harmonics: tuple
    frequencies: tuple
    phases: tuple
    rpf: np.ndarray
    scale: np.ndarray
    amplitude: np.ndarray
    max_step: np.ndarray
    shift: np.ndarray
    center: np.ndarray
    band: tuple
    widened: bool
    ramp_deviation: np.ndarray


def _select_harmonics(H, dt, m, f_min, f_max, n_components):
    """Distinct harmonics per input (interleaved), widening the band if it holds < m of them."""
    T = H * dt
    k_nyq = (H - 1) // 2  # largest k with k < H/2 (k = H/2 samples sin(pi t) = 0)
    if k_nyq < m:
        raise ValueError(
            f"H={H} gives only {k_nyq} harmonics of 1/T below the Nyquist frequency, fewer than "
            f"m={m} inputs: distinct frequencies per input are impossible; lengthen H (need H >= {2 * m + 1})")
    k_lo = max(1, math.ceil(f_min * T - 1e-9))
    k_hi = min(k_nyq, math.floor(f_max * T + 1e-9))
    ks = list(range(k_lo, k_hi + 1))
    widened = False
    if len(ks) < m:
        widened = True
        # widen towards the lowest harmonics first (nearest to the band first), then upwards
        below = list(range(min(k_lo, k_nyq + 1) - 1, 0, -1))
        above = list(range(max(k_hi, k_lo - 1) + 1, k_nyq + 1))
        for k in below + above:
            if len(ks) >= m:
                break
            if k not in ks:
                ks.append(k)
        ks.sort()
        msg = (f"orthogonal_multisine: band [{f_min}, {f_max}] Hz holds fewer than m={m} harmonics of "
               f"1/T = {1 / T:.6g} Hz (T = {T:.6g} s, Nyquist {0.5 / dt:.6g} Hz); widened to "
               f"[{ks[0] / T:.6g}, {ks[-1] / T:.6g}] Hz (harmonics {ks})")
        warnings.warn(msg, RuntimeWarning, stacklevel=3)
    ks = np.asarray(ks, dtype=int)
    if n_components is not None and ks.size > m * n_components:
        idx = np.unique(np.round(np.linspace(0, ks.size - 1, m * n_components)).astype(int))
        ks = ks[idx]
    return [ks[j::m].copy() for j in range(m)], widened


def _schroeder_phases(M: int) -> np.ndarray:
    """Schroeder phases for a flat spectrum of M cosines: phi_i = -pi i (i - 1) / M, i = 1..M."""
    i = np.arange(1, M + 1)
    return np.mod(-np.pi * i * (i - 1) / M, 2.0 * np.pi)


def _unit_signal(theta: np.ndarray, phi: np.ndarray) -> np.ndarray:
    return np.cos(theta + phi).sum(axis=1)


def _stop_at(deadline):
    """An L-BFGS-B callback that ends the run at ``deadline`` (None: no callback)."""
    if deadline is None:
        return None

    def callback(intermediate_result):
        if time.perf_counter() >= deadline:
            raise StopIteration

    return callback


def _optimise_phases(theta, start_list, iters, deadline=None):
    """Minimise the sampled peak-to-peak of sum_i cos(theta[:, i] + phi_i) (RPF up to a constant,
    since the rms is fixed by the amplitudes) from each start; return the best phases found.

    Surrogate: soft-max(s) + soft-max(-s) with log-sum-exp at increasing sharpness
    ``beta = p / rms``, p in (4, 16, 64), each stage L-BFGS-B with analytic gradient and at most
    ``iters`` iterations. Every stage's iterate is scored by the true peak-to-peak.
    ``deadline`` (a ``time.perf_counter()`` value): stop there with the best phases so far (the
    first start, Schroeder's, is always scored).
    """
    M = theta.shape[1]
    rms = math.sqrt(M / 2.0)

    def fg(phi, beta):
        arg = theta + phi
        s = np.cos(arg).sum(axis=1)
        ds = -np.sin(arg)
        a = beta * s
        ap = np.exp(a - a.max())
        am = np.exp(-a - (-a).max())
        zp, zm = ap.sum(), am.sum()
        f = (a.max() + math.log(zp)) / beta + ((-a).max() + math.log(zm)) / beta
        w = ap / zp - am / zm
        return f, np.einsum("t,ti->i", w, ds)  # not BLAS: tiny products, threads only contend

    def ptp(phi):
        s = _unit_signal(theta, phi)
        return float(s.max() - s.min())

    best_phi, best = None, np.inf
    for phi0 in start_list:
        phi = np.asarray(phi0, dtype=float)
        v = ptp(phi)
        if v < best - 1e-12:
            best_phi, best = phi.copy(), v
        if iters <= 0:
            continue
        for p in (4.0, 16.0, 64.0):
            if deadline is not None and time.perf_counter() >= deadline:
                return best_phi
            res = optimize.minimize(fg, phi, args=(p / rms,), jac=True, method="L-BFGS-B",
                                    options={"maxiter": int(iters)}, callback=_stop_at(deadline))
            phi = res.x
            v = ptp(phi)
            if v < best - 1e-12:
                best_phi, best = phi.copy(), v
    return np.mod(best_phi, 2.0 * np.pi)


def _zero_crossing_shift(s: np.ndarray) -> int:
    """Index of the sample closest to zero among those adjacent to a (circular) sign change."""
    prev = np.roll(s, 1)
    cross = np.flatnonzero((np.sign(prev) != np.sign(s)) | (s == 0))
    if cross.size == 0:
        return int(np.argmin(np.abs(s)))
    cand = np.unique(np.concatenate([cross, (cross - 1) % s.size]))
    return int(cand[np.argmin(np.abs(s[cand]))])


def orthogonal_multisine(H, dt, m, amplitude, f_min, f_max, delta_max, u_prev, u_min, u_max, seed,
                         n_components=None, phase_iters=100, n_starts=4, phases="optimized",
                         deadline=None):
    """Mutually orthogonal, phase-optimised multisines after Morelli (2021).

    Morelli, "Optimal input design for aircraft stability and control flight testing", J. Optim.
    Theory Appl. 191 (2021). Steps:

    1. ``T = H dt``; candidate frequencies are the harmonics ``k / T`` with
       ``f_min <= k/T <= f_max`` and ``1 <= k < H/2`` (below Nyquist).
    2. Input j takes harmonics ``K[j], K[j+m], K[j+2m], ...`` of the sorted candidates ``K`` (so the
       inputs interleave across the band and **no frequency is shared**; sampled sinusoids at
       distinct harmonics are exactly orthogonal over the H samples, and each has zero mean).
       With ``n_components`` the candidates are first thinned to ``m * n_components`` spread evenly
       over the band. If the band holds fewer than m harmonics it is widened (lowest harmonics
       first, then upwards) with a ``RuntimeWarning``; if even all ``(H-1)//2`` sub-Nyquist
       harmonics are fewer than m, ``ValueError`` (H too short).
    3. Flat power spectrum (equal amplitudes). Phases: ``"optimized"`` (default) starts from
       Schroeder phases plus ``n_starts - 1`` seeded random starts and minimises the sampled RPF of
       each input by L-BFGS-B on a log-sum-exp surrogate of ``max - min`` (``phase_iters`` iterations
       per sharpness stage, 3 stages), keeping the best by the true RPF; ``"schroeder"`` and
       ``"random"`` (seeded uniform) skip the optimiser (for comparison).
    4. Each signal is shifted circularly (it is periodic in T, so spectrum, orthogonality and RPF are
       unchanged) by an integer number of samples to start at the sample nearest a zero crossing;
       hence ``|u[0] - center| <= one step of the signal``.
    5. Scale to the amplitude: peak ``|u - center| = min(amplitude, u_max - center, center - u_min)``
       (``center`` = 0 if the box contains 0, else its midpoint). Then, if the largest step exceeds
       ``delta_max``, reduce the amplitude by ``scale = delta_max / max step`` (reported).
    6. :func:`ramp_feasible` from ``u_prev`` (a no-op when ``u_prev`` is within ``delta_max`` of
       ``u[0]``; otherwise the start ramps at the slew limit and ``ramp_deviation`` reports it).

    Parameters
    ----------
    H : int >= 1           horizon [steps]
    dt : float > 0         sample period [s]
    m : int >= 1           number of inputs
    amplitude : (m,) >= 0  desired peak deviation, input units
    f_min, f_max : float   band [Hz], 0 <= f_min <= f_max
    delta_max : (m,) >= 0  max |Δu| per step
    u_prev : (m,)          last applied input
    u_min, u_max : (m,)    amplitude box
    seed : int | None | Generator   seeds the random phase starts
    n_components : int | None       max sines per input (None: every available harmonic)
    phase_iters : int >= 0          L-BFGS-B iterations per stage (0: no optimisation)
    n_starts : int >= 1             optimiser starts (Schroeder + n_starts - 1 random)
    phases : "optimized" | "schroeder" | "random"

    Returns
    -------
    MultisineResult with ``u`` of shape (H, m).
    """
    H, m, d, up, lo, hi = _common_args(H, m, delta_max, u_prev, u_min, u_max)
    dt = float_arg("dt", dt, positive=True)
    amp = vec_arg("amplitude", amplitude, m, allow_inf=True, nonneg=True)
    f_min = float_arg("f_min", f_min, nonneg=True)
    f_max = float_arg("f_max", f_max, nonneg=True)
    if f_min > f_max:
        raise ValueError(f"f_min ({f_min}) must be <= f_max ({f_max})")
    if n_components is not None:
        n_components = int_arg("n_components", n_components)
    phase_iters = int_arg("phase_iters", phase_iters, minimum=0)
    n_starts = int_arg("n_starts", n_starts)
    if phases not in ("optimized", "schroeder", "random"):
        raise ValueError(f"phases must be 'optimized', 'schroeder' or 'random', got {phases!r}")
    rng = np.random.default_rng(seed)

    groups, widened = _select_harmonics(H, dt, m, f_min, f_max, n_components)
    center = _center_of(lo, hi)
    fit = np.minimum(amp, np.minimum(hi - center, center - lo))
    if not np.isfinite(fit).all():
        raise ValueError("amplitude must be finite where the box [u_min, u_max] is unbounded")

    t = np.arange(H)
    u_pure = np.empty((H, m))
    out_phases, shifts, scales, peaks = [], np.zeros(m, dtype=int), np.ones(m), np.zeros(m)
    for j, ks in enumerate(groups):
        theta = 2.0 * np.pi * np.outer(t, ks) / H
        M = ks.size
        schroeder = _schroeder_phases(M)
        if phases == "schroeder":
            phi = schroeder
        elif phases == "random":
            phi = rng.uniform(0.0, 2.0 * np.pi, M)
        else:
            starts = [schroeder] + [rng.uniform(0.0, 2.0 * np.pi, M) for _ in range(n_starts - 1)]
            phi = _optimise_phases(theta, starts, phase_iters, deadline)
        s = _unit_signal(theta, phi)
        sh = _zero_crossing_shift(s)
        shifts[j] = sh
        phi = np.mod(phi + 2.0 * np.pi * ks * sh / H, 2.0 * np.pi)  # s(t + sh)
        out_phases.append(phi)
        s = _unit_signal(theta, phi)
        peak = np.abs(s).max()
        x = s * (fit[j] / peak) if peak > 0 and fit[j] > 0 else np.zeros(H)
        step = np.abs(np.diff(x)).max() if H > 1 else 0.0
        if step > d[j]:
            scales[j] = d[j] / step
            x = x * scales[j]
        peaks[j] = fit[j] * scales[j]
        u_pure[:, j] = center[j] + x

    u = ramp_unchecked(u_pure, up, lo, hi, d, "orthogonal_multisine")
    T = H * dt
    all_k = np.concatenate(groups)
    return MultisineResult(
        u=u,
        harmonics=tuple(groups),
        frequencies=tuple(g / T for g in groups),
        phases=tuple(out_phases),
        rpf=relative_peak_factor(u - center),
        scale=scales,
        amplitude=peaks,
        max_step=max_step(u, up),
        shift=shifts,
        center=center,
        band=(float(all_k.min() / T), float(all_k.max() / T)),
        widened=widened,
        ramp_deviation=np.abs(u - u_pure).max(axis=0),
    )


# --------------------------------------------------------------------------------------------
# random Markov input and PRBS
# --------------------------------------------------------------------------------------------
def random_markov(H, m, delta_max, u_prev, u_min, u_max, seed, p_hold=0.75):
    """The reference's "random" input: a slew-limited Markov sequence.

    At each step and for each input independently: with probability ``p_hold`` hold, otherwise
    step by ``+delta_max`` or ``-delta_max`` (sign fair coin); the proposal is clamped to
    ``[u_min, u_max]`` (a step out of the box becomes a partial step to the bound, or a hold at it).
    Starts from ``u_prev``; if ``u_prev`` is outside the box the proposal clamping pulls it back in
    at ``delta_max`` per step (see :func:`ramp_feasible`).

    Parameters
    ----------
    H, m : int >= 1
    delta_max : (m,) >= 0; must be finite where the box is unbounded
    u_prev, u_min, u_max : (m,)
    seed : int | None | Generator
    p_hold : float in [0, 1]

    Returns
    -------
    ndarray (H, m).
    """
    H, m, d, up, lo, hi = _common_args(H, m, delta_max, u_prev, u_min, u_max)
    p_hold = float_arg("p_hold", p_hold)
    if not 0.0 <= p_hold <= 1.0:
        raise ValueError(f"p_hold must be in [0, 1], got {p_hold}")
    if (np.isinf(d) & ~(np.isfinite(lo) & np.isfinite(hi))).any():
        raise ValueError("delta_max must be finite for inputs whose box [u_min, u_max] is unbounded")
    check_start(up, lo, hi, d, "random_markov")
    rng = np.random.default_rng(seed)
    hold = rng.random((H, m)) < p_hold
    sign = rng.integers(0, 2, size=(H, m)) * 2.0 - 1.0
    out = np.empty((H, m))
    cur = up
    for t in range(H):
        with np.errstate(invalid="ignore"):
            prop = np.where(hold[t], cur, cur + sign[t] * d)
        cur = slew_step(cur, np.clip(prop, lo, hi), d)
        out[t] = cur
    return out


def prbs(H, m, dt, delta_max, u_prev, u_min, u_max, seed, amplitude=None, clock_steps=None,
         nbits=None, bit_period=None):
    """Maximal-length pseudo-random binary sequences with slew-limited transitions.

    Each input gets an m-sequence of ``N = 2**nbits - 1`` bits (``scipy.signal.max_len_seq``):
    even inputs the sequence itself, odd inputs its time reversal (the m-sequence of the reciprocal
    feedback polynomial, i.e. different taps), each circularly shifted by ``r + j * N // m`` bits
    (``r`` seeded), so no two inputs are equal while N > m. Bits map to levels
    ``center ± amplitude`` and each bit is held ``clock_steps`` samples; the sequence repeats
    periodically if the horizon is longer than one period.

    Transitions: the held levels go through :func:`ramp_feasible`, so a level change is a linear
    ramp at the slew limit: ``2 * amplitude`` takes ``ceil(2 amplitude / delta_max)`` steps (the
    last one partial). By default ``clock_steps`` is that number plus one, so every bit reaches its
    level and holds it for at least one sample; with a smaller ``clock_steps`` the levels are not
    reached (a triangle-like wave). ``|Δu| <= delta_max`` therefore always holds.

    Parameters
    ----------
    H, m : int >= 1
    dt : float > 0                sample period [s] (used with ``bit_period``)
    delta_max, u_prev, u_min, u_max : (m,)
    seed : int | None | Generator  seeds the bit offset ``r``
    amplitude : (m,) or None       level half-spread; default (and upper limit) the largest
                                   symmetric amplitude the box allows about ``center`` (0 if the
                                   box contains 0, else its midpoint)
    clock_steps : int or None      samples per bit (default: ramp steps + 1)
    nbits : int in [2, 32] or None shift-register length (default: the largest with one full
                                   period ``N * clock_steps <= H``, at least 2)
    bit_period : float or None     alternative to ``clock_steps``: seconds per bit,
                                   ``clock_steps = max(1, round(bit_period / dt))``

    Returns
    -------
    ndarray (H, m).
    """
    H, m, d, up, lo, hi = _common_args(H, m, delta_max, u_prev, u_min, u_max)
    dt = float_arg("dt", dt, positive=True)
    center = _center_of(lo, hi)
    fit = np.minimum(hi - center, center - lo)
    if amplitude is None:
        if not np.isfinite(fit).all():
            raise ValueError("amplitude is required when the box [u_min, u_max] is unbounded")
        a = fit
    else:
        a = np.minimum(vec_arg("amplitude", amplitude, m, allow_inf=False, nonneg=True), fit)
    if clock_steps is not None and bit_period is not None:
        raise ValueError("give clock_steps or bit_period, not both")
    if bit_period is not None:
        bit_period = float_arg("bit_period", bit_period, positive=True)
        clock_steps = max(1, round(bit_period / dt))
    elif clock_steps is not None:
        clock_steps = int_arg("clock_steps", clock_steps)
    else:
        with np.errstate(divide="ignore", invalid="ignore"):
            ramp = np.where(a > 0, np.ceil(2.0 * a / np.where(d > 0, d, 1.0)), 0.0)
        ramp = np.where((d == 0) & (a > 0), np.inf, ramp)
        finite = ramp[np.isfinite(ramp)]
        clock_steps = int(finite.max() if finite.size else 0) + 1
    if nbits is None:
        nbits = 2
        while nbits < 32 and (2 ** (nbits + 1) - 1) * clock_steps <= H:
            nbits += 1
    else:
        nbits = int_arg("nbits", nbits, minimum=2)
        if nbits > 32:
            raise ValueError(f"nbits must be <= 32, got {nbits}")
    rng = np.random.default_rng(seed)

    from scipy.signal import max_len_seq  # scipy.signal costs ~0.3 s to import: only here

    base = max_len_seq(nbits)[0].astype(float)
    N = base.size
    r = int(rng.integers(N))
    n_bits = -(-H // clock_steps)
    raw = np.empty((H, m))
    for j in range(m):
        seq = base if j % 2 == 0 else base[::-1]
        seq = np.roll(seq, -((r + j * N // m) % N))
        bits = np.resize(seq, n_bits)
        # Index rather than np.repeat: a tiny slew limit makes clock_steps astronomically long.
        raw[:, j] = (center[j] + a[j] * (2.0 * bits - 1.0))[np.arange(H) // clock_steps]
    return ramp_unchecked(raw, up, lo, hi, d, "prbs")
