"""Plain-value helpers: finite floats, per-signal vectors, and how the summary prints numbers."""

from __future__ import annotations

import math

import numpy as np


def _finite(x) -> float | None:
    try:
        v = float(x)
    except (TypeError, ValueError):
        return None
    return v if math.isfinite(v) else None


def _vector(value, size: int) -> np.ndarray | None:
    if value is None:
        return None
    arr = np.full(size, float(value)) if np.ndim(value) == 0 else np.asarray(value, float).reshape(-1)
    return arr if arr.size == size else None


def _g(v, digits: int = 4) -> str:
    f = _finite(v)
    return "-" if f is None else f"{f:.{digits}g}"


def _pct(v) -> str:
    f = _finite(v)
    return "-" if f is None else f"{f:.2%}"
