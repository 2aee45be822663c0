"""Bounds that depend on the data or on where a plan starts, resolved before the planner runs.

The session applies both (it knows the data and the plan's start) and hands the planner a
:class:`~input_design_ros.design.planner.PlanSettings` with plain absolute bounds.

**The envelope** (:func:`within_envelope`, ``x_envelope``): where the linear model holds.  A
model fitted on small excursions predicts well only near them: on the JSBSim F-16 the one-step
residual of both the fitted model and the simulator's own linearisation grows with the square
of the input amplitude (``tools/residuals.py``), so a plan that drives the states beyond the
fitted envelope raises the re-estimated sigma^2 - and with it the paper's objective - by more
than its extra information lowers ``tr (Z Z^T)^-1``.  Bounding the planned (predicted,
beta-sigma tightened) trajectory by that envelope keeps the designed inputs where the
identification is valid.  ``factor`` scales the envelope about its centre: 1 = the range of
the states seen, 1.5 = half as wide again, 0 = off.

**About the start** (:func:`about_start`, ``u_amplitude``, ``x_bounds: relative_to_last``): the
paper's reference rules for the F-16.  The reference designs each plan around the last sample
rather than around trim: inputs within +-amplitude of the last applied input (surfaces +-1 deg;
the throttle +-min(u, 0.5), i.e. the amplitude narrowed so the box stays symmetric inside the
throttle's range), the slew limit a fixed share of that amplitude (0.444 for f_max 1.7 Hz at
15 Hz), and the states within a box about the last measured state.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .planner import PlanSettings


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


def about_start(settings: PlanSettings, x0: np.ndarray, u_prev: np.ndarray) -> PlanSettings:
    """``settings`` with ``u_amplitude`` and ``x_bounds_from_start`` resolved for a plan that
    starts at state x0 (n,) after input u_prev (m,), data units; unchanged when neither is set."""
    s = settings
    changes: dict = {}
    if s.x_bounds_from_start:
        x0 = np.asarray(x0, float)
        changes.update(x_bounds_from_start=False,
                       x_min=None if s.x_min is None else x0 + np.asarray(s.x_min, float),
                       x_max=None if s.x_max is None else x0 + np.asarray(s.x_max, float))
    if s.u_amplitude is not None:
        u_prev = np.asarray(u_prev, float)
        lo, hi = s.input_box()
        amp = np.asarray(s.u_amplitude, float)
        room = np.minimum(u_prev - lo, hi - u_prev)
        inside = room >= 0
        # Symmetric about the last input and inside the hard box: the reference's min(u, 0.5).
        # A last input outside the box (never sent by a planner; a pilot's, say) keeps the hard
        # box, into which the planner ramps at the slew limit as always.
        a = np.where(inside, np.minimum(amp, np.maximum(room, 0.0)), 0.0)
        delta = np.asarray(s.delta_max, float)
        share = np.divide(a, amp, out=np.zeros_like(a), where=amp > 0)
        changes.update(u_amplitude=None, u_bounds_relative=False,
                       u_min=np.where(inside, u_prev - a, lo), u_max=np.where(inside, u_prev + a, hi),
                       delta_max=np.where(inside, delta * share, delta))
    return dataclasses.replace(s, **changes) if changes else s
