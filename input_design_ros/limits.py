"""Command limits checked one command at a time: the planner checks what it streams and the
bridge what it receives, with the same two functions (the sequence limiter is
:func:`~input_design_ros.design.baselines.ramp_feasible`).

A command u (m,) is within its limits when ``lo <= u <= hi`` and ``|u - u_prev| <= delta``
(``u_prev`` (m,) the input applied over the previous sample; None skips the slew check).
"""

from __future__ import annotations

import numpy as np

from .design.baselines import ramp_feasible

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
