"""The slew rule: every input sequence and every single command within its box and slew limit.

One home for the rule that no command ever leaves its limits:

- :func:`delta_max_from_frequency` derives the slew limit from the highest excitation
  frequency (the reference's rule: the mean step of a full-amplitude sine at ``f_max``);
- :func:`ramp_feasible` makes any sequence (H, m) feasible from the last applied input:
  clipped to the box, then rate-limited at ``delta_max`` per step (every planner's and baseline's
  plan passes through it);
- :func:`violation`, :func:`within` and :func:`limit` check and limit one command (m,) at a
  time: the planner what it streams, the vehicle's command gate what it receives;
- :func:`max_step`, the figure of merit that reports a sequence's largest step.

Units are the caller's (data units, or deviations from trim).  ``u_prev`` (m,) is the input
applied over the previous sample and the first step ``|u[0] - u_prev|`` counts; ``delta_max``
(m,) is the largest ``|u_{t+1} - u_t|`` (``inf``: no limit, ``0``: hold).  When ``u_prev`` lies
farther than ``delta_max`` outside the box no sequence can keep both: the slew limit wins (an
actuator cannot jump), the sequence ramps into the box and stays inside once there.
"""

from __future__ import annotations

import math
import warnings
from fractions import Fraction

import numpy as np

from .arguments import box_args, columns_arg, float_arg, vec_arg

# Minimum number of samples averaged by delta_max_from_frequency (whole periods are added until
# at least this many steps are covered); above _MAX_SAMPLES_PER_PERIOD the closed form is used.
_MIN_SAMPLES = 20_000
_MAX_SAMPLES_PER_PERIOD = 100_000


def _unit_mean_step(f: float, dt: float) -> float:
    """Mean |step| of sin(2 pi f t) sampled at dt over whole periods (see delta_max_from_frequency)."""
    if f == 0.0:
        return 0.0
    spp = 1.0 / (f * dt)  # samples per period
    if spp > _MAX_SAMPLES_PER_PERIOD:
        return 4.0 / math.pi * abs(math.sin(math.pi * f * dt))
    ratio = Fraction(f * dt).limit_denominator(_MAX_SAMPLES_PER_PERIOD)
    if abs(float(ratio) - f * dt) <= 1e-12 * f * dt:
        # f dt = p / q: the sampled sine repeats every q samples (p whole periods); exact average
        n = ratio.denominator
    else:
        periods = max(1, math.ceil(_MIN_SAMPLES / spp))
        n = max(1, round(periods * spp))
    t = np.arange(n + 1) * dt
    return float(np.mean(np.abs(np.diff(np.sin(2.0 * np.pi * f * t)))))


def delta_max_from_frequency(amplitude, f_max, dt):
    """Slew limit the reference derives from the highest multisine frequency.

    ``delta_max = mean_t |s(t + dt) - s(t)|`` for ``s(t) = amplitude * sin(2 pi f_max t)`` sampled
    at ``t = 0, dt, 2 dt, ...`` over whole periods of the sine. When ``f_max * dt = p / q`` (as a
    float, denominator up to 1e5) the sampled sine repeats every q samples and the average over
    those q samples is exact for that phase alignment (F-16: 1.7 / 15 = 17 / 150); otherwise
    whole periods covering at least ~20 000 steps are averaged (converged to ~1e-5). For very
    slow sines (>1e5 samples per period) the closed form of the long-run mean,
    ``(4/pi) * amplitude * |sin(pi f_max dt)|``, is used; it agrees with the sampled average
    to ~1e-5 whenever the sampled sine is not periodic with a short period.

    F-16 setting (15 Hz, ``f_max = 1.7`` Hz): ``delta_max ~= 0.444 * amplitude`` per step.
    ``f_max`` at or above Nyquist (``f_max * dt >= 0.5``) gives a ``RuntimeWarning`` (aliasing).

    Parameters
    ----------
    amplitude : float or array (m,)
        Sine amplitude(s), >= 0, in input units.
    f_max : float or array (m,)
        Highest frequency [Hz], >= 0 (0 gives 0).
    dt : float
        Sample period [s], > 0.

    Returns
    -------
    float or ndarray of the broadcast shape of ``amplitude`` and ``f_max``: max step per sample
    in input units.
    """
    dt = float_arg("dt", dt, positive=True)
    try:
        amp = np.asarray(amplitude, dtype=float)
        f = np.asarray(f_max, dtype=float)
    except (TypeError, ValueError):
        raise ValueError("amplitude and f_max must be real numbers or arrays") from None
    for name, a in (("amplitude", amp), ("f_max", f)):
        if np.isnan(a).any():
            raise ValueError(f"{name} contains NaN")
        if not np.isfinite(a).all():
            raise ValueError(f"{name} must be finite")
        if (a < 0).any():
            raise ValueError(f"{name} must be >= 0")
    try:
        amp_b, f_b = np.broadcast_arrays(amp, f)
    except ValueError:
        raise ValueError(f"amplitude shape {amp.shape} and f_max shape {f.shape} do not broadcast") from None

    if (f_b * dt >= 0.5).any():
        msg = (f"delta_max_from_frequency: f_max {np.unique(f_b[f_b * dt >= 0.5]).tolist()} Hz is at or "
               f"above the Nyquist frequency {0.5 / dt:g} Hz; the sampled sine aliases, so the "
               f"result is the mean step of the aliased sequence")
        warnings.warn(msg, RuntimeWarning, stacklevel=2)
    f_unique, inverse = np.unique(f_b, return_inverse=True)
    unit = np.array([_unit_mean_step(float(fv), dt) for fv in f_unique])
    out = amp_b * unit[inverse].reshape(f_b.shape)
    return float(out) if out.ndim == 0 else out


def max_step(u, u_prev=None):
    """Largest per-step change of each input.

    Parameters
    ----------
    u : array (H, m) or (H,)
        Input sequence(s).
    u_prev : array (m,) or None
        If given, the step ``u[0] - u_prev`` is included.

    Returns
    -------
    ndarray (m,) (a float for 1-D ``u``): ``max_t |u[t+1] - u[t]|`` in input units
    (0 for H = 1 without ``u_prev``).
    """
    a, one_d = columns_arg("u", u)
    if u_prev is not None:
        up = vec_arg("u_prev", u_prev, a.shape[1], allow_inf=False)
        a = np.vstack([up[None, :], a])
    s = np.abs(np.diff(a, axis=0)).max(axis=0) if a.shape[0] > 1 else np.zeros(a.shape[1])
    return float(s[0]) if one_d else s


def slew_step(cur: np.ndarray, target: np.ndarray, d: np.ndarray) -> np.ndarray:
    """One rate-limited move from ``cur`` towards ``target``: lands exactly on ``target`` when it is
    within ``d``, else moves by exactly ``d`` towards it (so no rounding pushes it past a bound)."""
    diff = target - cur
    return np.where(np.abs(diff) <= d, target, cur + np.sign(diff) * d)


def check_start(u_prev, lo, hi, d, what: str) -> None:
    gap = np.maximum(lo - u_prev, 0.0) + np.maximum(u_prev - hi, 0.0)
    bad = np.flatnonzero(gap > d)
    if bad.size:
        with np.errstate(divide="ignore", invalid="ignore"):
            steps = np.where(d[bad] > 0, np.ceil(gap[bad] / np.where(d[bad] > 0, d[bad], 1.0)), np.inf)
        msg = (f"{what}: u_prev is farther than delta_max outside [u_min, u_max] for inputs "
               f"{bad.tolist()} (gap {gap[bad].tolist()}); the slew limit takes precedence and the "
               f"sequence ramps into the box at delta_max per step, entering it after "
               f"{steps.tolist()} steps")
        warnings.warn(msg, RuntimeWarning, stacklevel=3)


def ramp_feasible(u_raw, u_prev, u_min, u_max, delta_max):
    """Make any desired input sequence feasible: clip to the box, then rate-limit from ``u_prev``.

    Algorithm (per input, independently; O(H m)):

    1. ``target_t = clip(u_raw_t, u_min, u_max)``;
    2. ``u_{-1} = u_prev`` and, for ``t = 0 .. H-1``,
       ``u_t = target_t`` if ``|target_t - u_{t-1}| <= delta_max``, else
       ``u_t = u_{t-1} + sign(target_t - u_{t-1}) * delta_max``.

    So the output follows the target wherever it can and otherwise chases it at exactly the slew
    limit (a step of size ``D`` becomes a ramp of ``ceil(D / delta_max)`` steps). It is the greedy
    tracker: each ``u_t`` is the feasible value closest to ``target_t`` given ``u_{t-1}``.

    Guarantees: ``|u_0 - u_prev| <= delta_max`` and ``|u_{t+1} - u_t| <= delta_max`` always.
    ``u_min <= u_t <= u_max`` for all t whenever ``u_prev`` is within ``delta_max`` of the box (in
    particular when it is inside). If ``u_prev`` is farther outside, no sequence can satisfy both
    constraints; the slew limit wins, the sequence moves into the box at ``delta_max`` per step and
    stays inside once there, and a ``RuntimeWarning`` says how many steps that takes.
    Already-feasible sequences are returned unchanged (bit for bit).

    Parameters
    ----------
    u_raw : array (H, m)
        Desired sequence, input units (finite).
    u_prev : array (m,)
        Last applied input.
    u_min, u_max : array (m,)
        Amplitude box (``±inf`` allowed).
    delta_max : array (m,)
        Max ``|Δu|`` per step, >= 0 (``inf`` allowed).

    Returns
    -------
    ndarray (H, m), float.
    """
    try:
        a = np.asarray(u_raw, dtype=float)
    except (TypeError, ValueError):
        raise ValueError("u_raw must be a real array of shape (H, m)") from None
    if a.ndim != 2 or a.shape[0] < 1 or a.shape[1] < 1:
        raise ValueError(f"u_raw must have shape (H, m) with H, m >= 1, got {a.shape}")
    if not np.isfinite(a).all():
        raise ValueError("u_raw must be finite (no NaN/inf)")
    H, m = a.shape
    d = vec_arg("delta_max", delta_max, m, nonneg=True)
    up = vec_arg("u_prev", u_prev, m, allow_inf=False)
    lo, hi = box_args(u_min, u_max, m)
    return ramp_unchecked(a, up, lo, hi, d, "ramp_feasible")


def ramp_unchecked(a, up, lo, hi, d, what):
    check_start(up, lo, hi, d, what)
    target = np.clip(a, lo, hi)
    out = np.empty_like(target)
    cur = up
    for t in range(target.shape[0]):
        cur = slew_step(cur, target[t], d)
        out[t] = cur
    return out


# Relative slack for "within": the limiter lands exactly on a bound or moves by exactly delta,
# but u - u_prev in floating point can exceed delta by an ulp.
TOLERANCE = 1e-9


def violation(u: np.ndarray, u_prev: np.ndarray | None, lo: np.ndarray, hi: np.ndarray,
              delta: np.ndarray | None) -> float:
    """How far u leaves its box or slew limit, in its own units (0.0 when within)."""
    u = np.asarray(u, float)
    worst = float(np.max(np.maximum(lo - u, 0.0) + np.maximum(u - hi, 0.0), initial=0.0))
    if u_prev is not None and delta is not None:
        worst = max(worst, float(np.max(np.abs(u - np.asarray(u_prev, float)) - delta, initial=0.0)))
    return worst


def within(u, u_prev, lo, hi, delta) -> bool:
    scale = 1.0 + float(np.max(np.abs(np.concatenate([np.ravel(u), np.ravel(np.where(np.isfinite(hi), hi, 0))]))))
    return violation(u, u_prev, lo, hi, delta) <= TOLERANCE * scale


def limit(u: np.ndarray, u_prev: np.ndarray | None, lo: np.ndarray, hi: np.ndarray,
          delta: np.ndarray | None) -> np.ndarray:
    """The feasible command closest to u: clipped to the box, then moved at most delta from
    u_prev (the slew limit wins when u_prev is outside the box: an actuator cannot jump)."""
    u = np.asarray(u, float)
    if u_prev is None or delta is None:
        return np.clip(u, lo, hi)
    return ramp_feasible(u[None, :], u_prev, lo, hi, delta)[0]
