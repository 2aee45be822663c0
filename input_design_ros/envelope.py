"""Where the linear model holds: state bounds from the envelope of the data it was fitted on.

A model fitted on small excursions predicts well only near them: on the JSBSim F-16 the
one-step residual of both the fitted model and the simulator's own linearisation grows with
the square of the input amplitude (``tools/residuals.py``), so a plan that drives the states
beyond the fitted envelope raises the re-estimated sigma^2 - and with it the paper's
objective - by more than its extra information lowers ``tr (Z Z^T)^-1``.  Bounding the
planned (predicted, beta-sigma tightened) trajectory by that envelope keeps the designed
inputs where the identification is valid.

``factor`` scales the envelope about its centre: 1 = the range of the states seen, 1.5 = half
as wide again, 0 = off.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .design.planner import PlanSettings


def envelope_bounds(lo: np.ndarray, hi: np.ndarray, factor: float) -> tuple[np.ndarray, np.ndarray]:
    """The envelope [lo, hi] (n,) of the states seen, data units, scaled by ``factor`` > 0
    about its centre; returns (x_min, x_max) (n,)."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    if lo.shape != hi.shape or np.any(lo > hi):
        raise ValueError("envelope: lo and hi must have one shape and lo <= hi")
    if not factor > 0:
        raise ValueError(f"envelope factor must be > 0, got {factor!r}")
    centre, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
    return centre - factor * half, centre + factor * half


def within_envelope(settings: PlanSettings, lo: np.ndarray, hi: np.ndarray) -> PlanSettings:
    """``settings`` with its state bounds intersected with the scaled envelope
    (``settings.x_envelope``); unchanged when that is 0."""
    if not settings.x_envelope:
        return settings
    e_min, e_max = envelope_bounds(lo, hi, settings.x_envelope)
    x_min = e_min if settings.x_min is None else np.maximum(np.asarray(settings.x_min, float), e_min)
    x_max = e_max if settings.x_max is None else np.minimum(np.asarray(settings.x_max, float), e_max)
    # A configured box that lies outside the envelope leaves an empty set for that state; the
    # configured bound is the user's hard limit, so it wins.
    empty = x_min > x_max
    if np.any(empty):
        x_min = np.where(empty, -np.inf if settings.x_min is None else settings.x_min, x_min)
        x_max = np.where(empty, np.inf if settings.x_max is None else settings.x_max, x_max)
    return dataclasses.replace(settings, x_min=x_min, x_max=x_max)
