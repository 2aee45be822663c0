"""The linear truth of a JSBSim plant: ``FGLinearization`` mapped onto the plant's vectors.

JSBSim's ``FGLinearization`` at the trim point gives continuous ``A``, ``B`` over its own states
Vt, Alpha, Theta, Q, [Rpm], Beta, Phi, P, Psi, R, Latitude, Longitude, Alt and inputs ThtlCmd,
DaCmd, DeCmd, DrCmd (:class:`Linearization`, :func:`_linearize`).  :func:`map_linearization`
maps them onto the plant's state and input vectors by the chain rule (``y = C x_lin`` at trim,
``A_y = C A C^+``, ``B_y = C B``, units converted) using :data:`LINEARIZATION_MAP` and
:data:`LINEARIZATION_INPUTS`; :func:`zoh` discretises the result at the design rate.

``FGLinearization`` re-initialises the model it is given (it perturbs the initial condition),
leaves the time step at 0 (JSBSim issue 989) and has been seen to hang when called far from
trim, so the plant calls it once, right after trimming, on an instance of its own.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from .aircraft import FT, ControlSpec, StateSpec


class TruthError(RuntimeError):
    """The linear truth cannot be expressed on the plant's state / input vectors."""


@dataclass(frozen=True)
class Linearization:
    """``FGLinearization``'s output in its own units (ft, ft/s, rad, rad/s, norm).

    ``A`` (p, p) and ``B`` (p, q) are continuous-time (per second) over the ``p`` states
    ``x_names`` and ``q`` inputs ``u_names``; ``x0`` (p,) and ``u0`` (q,) are the trim point.
    """

    x_names: tuple[str, ...]
    x_units: tuple[str, ...]
    u_names: tuple[str, ...]
    u_units: tuple[str, ...]
    A: np.ndarray
    B: np.ndarray
    x0: np.ndarray
    u0: np.ndarray
    seconds: float  # wall time FGLinearization took


_R2D = 180.0 / math.pi


def _simple(state: str, factor: float = 1.0) -> Callable[[Mapping[str, float]], dict[str, float]]:
    return lambda trim: {state: factor}


def _u_row(t):
    a, b, v = t["Alpha"], t["Beta"], t["Vt"]
    return {"Vt": math.cos(a) * math.cos(b), "Alpha": -v * math.sin(a) * math.cos(b),
            "Beta": -v * math.cos(a) * math.sin(b)}


def _v_row(t):
    b, v = t["Beta"], t["Vt"]
    return {"Vt": math.sin(b), "Beta": v * math.cos(b)}


def _w_row(t):
    a, b, v = t["Alpha"], t["Beta"], t["Vt"]
    return {"Vt": math.sin(a) * math.cos(b), "Alpha": v * math.cos(a) * math.cos(b),
            "Beta": -v * math.sin(a) * math.sin(b)}


# JSBSim property -> its first-order dependence on FGLinearization's states at trim, in the
# property's own units per the linearisation state's unit (ft/s, rad, rad/s, ft).
LINEARIZATION_MAP: dict[str, Callable[[Mapping[str, float]], dict[str, float]]] = {
    "velocities/vt-fps": _simple("Vt"),
    "aero/alpha-rad": _simple("Alpha"),
    "aero/alpha-deg": _simple("Alpha", _R2D),
    "aero/beta-rad": _simple("Beta"),
    "aero/beta-deg": _simple("Beta", _R2D),
    "attitude/phi-rad": _simple("Phi"),
    "attitude/roll-rad": _simple("Phi"),
    "attitude/phi-deg": _simple("Phi", _R2D),
    "attitude/theta-rad": _simple("Theta"),
    "attitude/pitch-rad": _simple("Theta"),
    "attitude/theta-deg": _simple("Theta", _R2D),
    "attitude/psi-rad": _simple("Psi"),
    "attitude/heading-true-rad": _simple("Psi"),
    "attitude/psi-deg": _simple("Psi", _R2D),
    "velocities/p-rad_sec": _simple("P"),
    "velocities/q-rad_sec": _simple("Q"),
    "velocities/r-rad_sec": _simple("R"),
    "velocities/p-aero-rad_sec": _simple("P"),
    "velocities/q-aero-rad_sec": _simple("Q"),
    "velocities/r-aero-rad_sec": _simple("R"),
    "position/h-sl-ft": _simple("Alt"),
    "position/h-sl-meters": _simple("Alt", FT),
    "velocities/u-fps": _u_row,
    "velocities/v-fps": _v_row,
    "velocities/w-fps": _w_row,
    "velocities/u-aero-fps": _u_row,
    "velocities/v-aero-fps": _v_row,
    "velocities/w-aero-fps": _w_row,
}

# Control property (index suffix stripped) -> FGLinearization input.
LINEARIZATION_INPUTS = {
    "fcs/throttle-cmd-norm": "ThtlCmd",
    "fcs/aileron-cmd-norm": "DaCmd",
    "fcs/elevator-cmd-norm": "DeCmd",
    "fcs/rudder-cmd-norm": "DrCmd",
}

# FGLinearization states that never enter the truth: latitude/longitude only integrate, and
# the propeller RPM row is not a dynamic (FGStateSpace re-settles the propeller to steady state
# at every evaluation, so its thrust is already quasi-steady in the other rows).
_ALWAYS_DROPPED = ("Latitude", "Longitude", "Rpm0", "Rpm1", "Rpm2", "Rpm3")
# ... and states that may be dropped when not reported, because nothing depends on them.
_DROPPED_UNLESS_REPORTED = ("Psi",)


def map_linearization(
    lin: Linearization,
    states: Sequence[StateSpec],
    controls: Sequence[ControlSpec],
    ignore: Sequence[str] = (),
) -> tuple[np.ndarray, np.ndarray]:
    """Continuous ``(A, B)`` of the plant's SI state deviation for its command deviation.

    ``y = C x_S`` with ``x_S`` the linearisation states the truth keeps; requires ``C`` to have
    full column rank (every kept state recoverable from the reported ones), else the truth is
    not closed on the plant's vector and :class:`TruthError` says what is missing.
    """
    names = list(lin.x_names)
    unknown = sorted(set(ignore) - set(names))
    if unknown:
        raise TruthError(f"truth_ignore: {unknown} are not FGLinearization states; they are {names}")
    trim = dict(zip(names, lin.x0))
    rows = []
    for s in states:
        if s.prop not in LINEARIZATION_MAP:
            raise TruthError(
                f"state {s.name!r} ({s.prop}) has no known relation to FGLinearization's states "
                f"{names}; known properties: {sorted(LINEARIZATION_MAP)}"
            )
        row = np.zeros(len(names))
        for k, v in LINEARIZATION_MAP[s.prop](trim).items():
            row[names.index(k)] = v * s.scale
        rows.append(row)
    C = np.array(rows)

    used = {names[j] for j in np.flatnonzero(np.any(C != 0, axis=0))}
    keep = [
        j for j, nm in enumerate(names)
        if nm not in _ALWAYS_DROPPED and nm not in ignore and (nm not in _DROPPED_UNLESS_REPORTED or nm in used)
    ]
    C_S = C[:, keep]
    sv = np.linalg.svd(C_S, compute_uv=False)
    if C_S.shape[0] < C_S.shape[1] or sv[-1] < 1e-9 * sv[0]:
        covered = np.linalg.matrix_rank(C_S, tol=1e-9 * sv[0])
        missing = [names[j] for j in keep if not np.any(C[:, j] != 0)]
        raise TruthError(
            f"the truth is not closed on the plant's states: FGLinearization needs "
            f"{[names[j] for j in keep]} but the reported states {[s.name for s in states]} "
            f"determine only {covered} of them (not reported at all: {missing}). Add states "
            f"that measure them, or list them in truth_ignore to freeze them at trim."
        )
    C_pinv = np.linalg.pinv(C_S)
    A = C_S @ lin.A[np.ix_(keep, keep)] @ C_pinv

    u_names = list(lin.u_names)
    cols = []
    for c in controls:
        key = c.prop.split("[")[0]
        if key not in LINEARIZATION_INPUTS:
            raise TruthError(
                f"control {c.name!r} ({c.prop}) is not one of FGLinearization's inputs "
                f"({sorted(LINEARIZATION_INPUTS)} -> {u_names}); no truth for it"
            )
        cols.append(u_names.index(LINEARIZATION_INPUTS[key]))
    B = C_S @ lin.B[np.ix_(keep, cols)]
    return A, B


def zoh(A: np.ndarray, B: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Zero-order-hold discretisation: ``expm([[A, B], [0, 0]] dt)``."""
    n, m = B.shape
    M = np.zeros((n + m, n + m))
    M[:n, :n], M[:n, n:] = A, B
    E = sla.expm(M * dt)
    return E[:n, :n], E[:n, n:]


def _linearize(fdm, dt_int: float) -> Linearization:
    """``FGLinearization`` of a freshly trimmed instance (it leaves dt at 0: restore it)."""
    import jsbsim  # only reached with an FGFDMExec in hand, so jsbsim is installed

    t0 = time.perf_counter()
    lin = jsbsim.FGLinearization(fdm)
    seconds = time.perf_counter() - t0
    fdm.set_dt(dt_int)  # JSBSim issue 989
    return Linearization(
        x_names=tuple(lin.x_names),
        x_units=tuple(lin.x_units),
        u_names=tuple(lin.u_names),
        u_units=tuple(lin.u_units),
        A=np.array(lin.system_matrix, dtype=float),
        B=np.array(lin.input_matrix, dtype=float),
        x0=np.array(lin.x0, dtype=float),
        u0=np.array(lin.u0, dtype=float),
        seconds=seconds,
    )
