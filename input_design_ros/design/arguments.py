"""Argument checks shared by the signal generators and the slew rule: one message per bad argument.

Each returns the value in the form the caller computes with (an int, a float, a float (m,)
array, a box) or raises ``ValueError`` naming the argument and what was wrong with it.
"""

from __future__ import annotations

import math

import numpy as np


def int_arg(name: str, value, minimum: int = 1) -> int:
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise ValueError(f"{name} must be an integer, got {value!r}")
    if value < minimum:
        raise ValueError(f"{name} must be >= {minimum}, got {value}")
    return int(value)


def float_arg(name: str, value, *, positive: bool = False, nonneg: bool = False,
              allow_inf: bool = False) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a real number, got {value!r}") from None
    if math.isnan(v):
        raise ValueError(f"{name} is NaN")
    if not allow_inf and math.isinf(v):
        raise ValueError(f"{name} must be finite, got {v}")
    if positive and not v > 0:
        raise ValueError(f"{name} must be > 0, got {v}")
    if nonneg and v < 0:
        raise ValueError(f"{name} must be >= 0, got {v}")
    return v


def vec_arg(name: str, value, m: int, *, allow_inf: bool = True, nonneg: bool = False) -> np.ndarray:
    """``value`` as a float (m,) array (scalars broadcast); ValueError naming ``name`` otherwise."""
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a real array of shape ({m},), got {value!r}") from None
    if a.ndim == 0:
        a = np.full(m, float(a))
    if a.shape != (m,):
        raise ValueError(f"{name} must have shape ({m},), got shape {a.shape}")
    if np.isnan(a).any():
        raise ValueError(f"{name} contains NaN at inputs {np.flatnonzero(np.isnan(a)).tolist()}")
    if not allow_inf and not np.isfinite(a).all():
        raise ValueError(f"{name} must be finite, got {a.tolist()}")
    if nonneg and (a < 0).any():
        raise ValueError(f"{name} must be >= 0, got {a.tolist()}")
    return a.copy()


def box_args(u_min, u_max, m: int) -> tuple[np.ndarray, np.ndarray]:
    lo = vec_arg("u_min", u_min, m)
    hi = vec_arg("u_max", u_max, m)
    if (lo == np.inf).any():
        raise ValueError("u_min must not be +inf")
    if (hi == -np.inf).any():
        raise ValueError("u_max must not be -inf")
    bad = np.flatnonzero(lo > hi)
    if bad.size:
        raise ValueError(f"u_min must be <= u_max elementwise; violated at inputs {bad.tolist()} "
                         f"(u_min={lo[bad].tolist()}, u_max={hi[bad].tolist()})")
    return lo, hi


def columns_arg(name: str, u) -> tuple[np.ndarray, bool]:
    try:
        a = np.asarray(u, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a real array") from None
    one_d = a.ndim == 1
    if one_d:
        a = a[:, None]
    if a.ndim != 2 or a.shape[0] < 1 or a.shape[1] < 1:
        raise ValueError(f"{name} must have shape (H,) or (H, m) with H, m >= 1, got {np.shape(u)}")
    if np.isnan(a).any():
        raise ValueError(f"{name} contains NaN")
    return a, one_d
