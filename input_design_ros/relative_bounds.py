"""Bounds relative to where the plan starts: the paper's reference rules for the F-16.

The reference designs each plan around the last sample rather than around trim: inputs within
+-amplitude of the last applied input (surfaces +-1 deg; the throttle +-min(u, 0.5), i.e. the
amplitude narrowed so the box stays symmetric inside the throttle's range), the slew limit a
fixed share of that amplitude (0.444 for f_max 1.7 Hz at 15 Hz), and the states within a box
about the last measured state.  Both depend on the plan's start, which only the caller of the
planner knows, so :func:`about_start` turns them into the absolute bounds the planner takes.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .design.planner import PlanSettings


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
