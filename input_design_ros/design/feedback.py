"""Excitation on top of the vehicle's own controller: the closed-loop view of a plan.

In additive mode the vehicle keeps flying under its controller

    u_t = u_trim - K (x_t - x_trim) + du_t                (m,), data units

and the planner chooses the perturbation ``du``.  With the open-loop model
``x_{t+1} = A x_t + B u_t`` (deviations) the closed-loop prediction is
``x_{t+1} = (A - B K) x_t + B du_t``, and the data the identifier fits are still the
regressors ``z_t = [x_t; u_t] = [x_t; -K x_t + du_t]``: the open-loop A and B are identified
from the total applied input.

For a given start x_0 the map from ``du_0..du_{H-1}`` to the total inputs ``u_0..u_{H-1}`` is
affine and invertible (lower block-triangular with identity blocks: ``u_t = du_t - K x_t`` and
x_t depends only on earlier inputs), and the predicted states and regressors are the same
functions of ``u`` as in the open-loop problem.  So the closed-loop design problem over ``du``
- information of ``[x; -K x + du]``, states by ``A - B K``, box and slew limits on the sum -
*is* the open-loop problem over ``u`` after a change of variables: its optimum maps to the
optimum.  The planner therefore solves in ``u`` (where the limits on the sum are simple bounds)
and :func:`perturbation` maps the plan back to ``du`` along its predicted states;
:func:`closed_loop_rollout` rolls ``du`` through ``A - B K`` and recovers the same states and
inputs (the tests check both directions).  docs/flight-test.md has the identifiability
argument: why ``[X; U]`` stays full rank under feedback.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Feedback:
    """The vehicle's controller ``u = u_trim - K (x - x_trim)``: K (m, n), x_trim (n,),
    u_trim (m,), data units."""

    K: np.ndarray
    x_trim: np.ndarray
    u_trim: np.ndarray

    @classmethod
    def build(cls, K, x_trim, u_trim) -> Feedback:
        x_trim = np.asarray(x_trim, float).reshape(-1)
        u_trim = np.asarray(u_trim, float).reshape(-1)
        K = np.asarray(K, float)
        if K.ndim == 1:
            if K.size != u_trim.size * x_trim.size:
                raise ValueError(f"feedback_gain has {K.size} values; expected m x n = {u_trim.size} x "
                                 f"{x_trim.size} (row-major)")
            K = K.reshape(u_trim.size, x_trim.size)
        if K.shape != (u_trim.size, x_trim.size):
            raise ValueError(f"feedback_gain is {K.shape}, expected ({u_trim.size}, {x_trim.size})")
        if not np.all(np.isfinite(K)):
            raise ValueError("feedback_gain must be finite")
        return cls(K, x_trim, u_trim)

    def command(self, x: np.ndarray) -> np.ndarray:
        """The controller's output (m,) at states x (n,) or (T, n) -> (T, m)."""
        x = np.asarray(x, float)
        return self.u_trim - (x - self.x_trim) @ self.K.T


def perturbation(feedback: Feedback, u: np.ndarray, x: np.ndarray) -> np.ndarray:
    """du (H, m) that, added to the controller along the predicted states x (H or H+1, n), gives
    the planned total inputs u (H, m)."""
    u = np.asarray(u, float)
    return u - feedback.command(np.asarray(x, float)[: u.shape[0]])


def closed_loop(A: np.ndarray, B: np.ndarray, K: np.ndarray) -> np.ndarray:
    """A - B K (n, n): the closed-loop dynamics of deviations."""
    return np.asarray(A, float) - np.asarray(B, float) @ np.asarray(K, float)


def closed_loop_rollout(A: np.ndarray, B: np.ndarray, feedback: Feedback, x0: np.ndarray, du: np.ndarray
                        ) -> tuple[np.ndarray, np.ndarray]:
    """States (H+1, n) and total inputs (H, m) of the open-loop model (A, B on deviations from
    trim) flown under the controller plus du (H, m) from x0 (n,), data units."""
    x = np.asarray(x0, float).copy()
    X, U = [x.copy()], []
    for d in np.asarray(du, float):
        u = feedback.command(x) + d
        x = feedback.x_trim + A @ (x - feedback.x_trim) + B @ (u - feedback.u_trim)
        X.append(x.copy())
        U.append(u)
    return np.array(X), np.array(U)
