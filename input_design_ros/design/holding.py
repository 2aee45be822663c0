"""Never a plan predicted worse than holding still.

A plan's predicted ``tr Gamma`` after it is flown is the planner's promise.  Holding the last
input is a plan too (the fallback one), and it also adds samples: the states drift, the model's
information grows a little, and the sigma^2 stays what the model already fits.  A design can be
predicted to end above that when its excursions raise the predicted sigma^2 more than their
information lowers ``tr W^-1`` (``validity_model``), and then flying it would be a promise to
do worse than doing nothing.  :func:`no_worse_than_holding` checks every planner's plan against
the hold, and shrinks it toward the hold (``v_a = hold + a (v - hold)``, the largest amplitude
of the list that is feasible and predicted no worse) or holds - where the hold keeps the plan's
constraints (a state bound, the trim return): a hold that breaks them is no safe alternative.  The verdict is one of
:data:`KEPT`, :data:`SHRUNK`, :data:`HELD` and the plan's message says which and why.

Coordinates: plans ``v`` (H*m,) in the planner's normalised units; ``tr Gamma`` normalised.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .problem import DesignProblem
from .validity import Sigma2Model, predicted

KEPT = "kept"  # predicted no worse than holding still: flown as designed
SHRUNK = "shrunk"  # scaled toward the hold until it is predicted no worse
HELD = "held"  # no scaled plan is: the hold plan itself
VERDICTS = (KEPT, SHRUNK, HELD)

# A plan predicted within this share above the hold counts as no worse (rounding, not a promise).
RELATIVE_TOL = 1e-9


@dataclass(frozen=True)
class HoldCheck:
    """What :func:`no_worse_than_holding` decided: ``v`` the plan to fly, its predicted ``trace_gamma``
    and ``sigma2``, the hold's ``hold_trace_gamma``, ``amplitude`` the share of the plan kept
    (1 kept, 0 held) and ``message`` (empty when kept)."""

    verdict: str
    v: np.ndarray
    trace_gamma: float
    sigma2: float
    hold_trace_gamma: float
    amplitude: float
    message: str = ""


def no_worse_than_holding(problem: DesignProblem, v: np.ndarray, model: Sigma2Model | None,
                          amplitudes, feasible_tol: float) -> HoldCheck:
    """Plan ``v`` (H*m,) if it is predicted no worse than holding the last input (the
    problem's hold plan), else the largest of ``amplitudes`` (in (0, 1)) toward the hold that is
    feasible (violation <= ``feasible_tol``) and predicted no worse, else the hold - if the hold
    itself keeps the constraints; a hold that would break them is no alternative, and ``v`` is
    kept with a message saying so."""
    v = np.asarray(v, float).reshape(-1)
    hold = problem.hold_plan()
    f_hold, s2_hold = predicted(problem, hold, model)
    f, s2 = predicted(problem, v, model)
    bar = f_hold * (1.0 + RELATIVE_TOL)
    if not (f > bar):  # an inf hold (singular information) bars nothing
        return HoldCheck(KEPT, v, f, s2, f_hold, 1.0)
    why = f"predicted tr Gamma {f:.4g} above holding still's {f_hold:.4g}"
    for a in sorted((float(x) for x in amplitudes if 0.0 < float(x) < 1.0), reverse=True):
        va = hold + a * (v - hold)
        if problem.constraints.violation(va) > feasible_tol:
            continue
        fa, s2a = predicted(problem, va, model)
        if fa <= bar:
            return HoldCheck(SHRUNK, va, fa, s2a, f_hold, a,
                             f"{why}: shrunk to {a:g} of the plan toward the hold ({fa:.4g})")
    if problem.constraints.violation(hold) > feasible_tol:
        # the hold would leave a state bound or the trim return the plan keeps: not an option
        return HoldCheck(KEPT, v, f, s2, f_hold, 1.0,
                         f"{why}, but holding breaks the plan's constraints: flown as designed")
    return HoldCheck(HELD, hold, f_hold, s2_hold, f_hold, 0.0, f"{why}: holding the last input")
