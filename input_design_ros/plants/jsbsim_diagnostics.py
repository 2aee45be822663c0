"""Diagnostics of a JSBSim plant's truth: how well the linear model predicts the nonlinear sim."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # only for the annotation: the doublets need nothing but the plant's methods
    from .jsbsim_plant import JSBSimPlant


def truth_doublet_errors(
    plant: JSBSimPlant, amplitude: Sequence[float] | None = None, hold_s: float = 1.0, tail_s: float = 2.0
) -> dict[str, np.ndarray]:
    """How well the discrete truth predicts the nonlinear plant: one doublet per input.

    For input ``j`` a doublet ``+a_j`` for ``hold_s``, ``-a_j`` for ``hold_s``, then 0 for
    ``tail_s`` is flown from trim (``a`` defaults to the plant's limits ``u_max``) and
    predicted open loop by ``(A_d, B_d)``.  Returns, as (m, n) arrays (rows = inputs,
    columns = states):

    - ``'relative'``: rms prediction error / rms response, per doublet and state;
    - ``'normalized'``: rms prediction error / the largest rms response of that state over
      all the doublets (so tiny cross-couplings do not read as large errors);
    - ``'response_rms'``: rms response (SI).

    Resets the plant before and after; needs a noise-free, turbulence-free plant to mean much.
    """
    A, B = plant.truth()
    n, m = B.shape
    a = plant.u_max if amplitude is None else np.asarray(amplitude, dtype=float)
    k_hold, k_tail = int(round(hold_s / plant.dt)), int(round(tail_s / plant.dt))
    err = np.zeros((m, n))
    rms = np.zeros((m, n))
    for j in range(m):
        plant.reset()
        x_lin = np.zeros(n)
        sq_e, sq_r = np.zeros(n), np.zeros(n)
        for k in range(2 * k_hold + k_tail):
            u = np.zeros(m)
            u[j] = a[j] if k < k_hold else (-a[j] if k < 2 * k_hold else 0.0)
            dx = plant.step(u) - plant.x_trim
            x_lin = A @ x_lin + B @ plant.last_u
            sq_e += (dx - x_lin) ** 2
            sq_r += dx ** 2
        steps = 2 * k_hold + k_tail
        err[j], rms[j] = np.sqrt(sq_e / steps), np.sqrt(sq_r / steps)
    plant.reset()
    tiny = np.finfo(float).tiny
    return {
        "relative": err / np.maximum(rms, tiny),
        "normalized": err / np.maximum(rms.max(axis=0, keepdims=True), tiny),
        "response_rms": rms,
    }
