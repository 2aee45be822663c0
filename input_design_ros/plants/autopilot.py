"""A waypoint autopilot for initial data like the reference's F-16 flight.

The paper's reference code collects its F-16 initial data over 300 s under a waypoint
autopilot - 14 waypoints with +-1000 ft altitude steps and heading changes, flown by the
simulator's LQR inner loop, with no added excitation - so the model is fitted over a wide
envelope and its sigma^2 already holds that envelope's nonlinearity.  This is the same idea on
any JSBSim aircraft: a discrete LQR about trim (on the plant's own truth, restricted to the
states it is closed on) tracking a reference that moves, at a standard rate, towards each
leg's heading and altitude:

    u_k = -K (x_k - r_k) - K_i xi_k,   xi_{k+1} = xi_k + dt C (x_k - r_k),
    r_k = x_trim except psi_ref, h_ref   (rate-limited to the leg's targets)

with an integrator per input on the errors in airspeed, altitude, heading and sideslip (C),
as the reference's inner loop integrates its tracking errors.  That is what keeps the initial
data identifiable: a static ``u = -K (x - r)`` with two moving references makes the commands
a function of the state plus two signals, so ``Z = [X; U]`` has rank n + 2 of n + m, up to
saturation and nonlinearity (11 of 100 flights were rank-deficient that way); the
integrators are controller states the model does not see, one per input.  They stop
integrating while a command is at its limit (no windup).

Each leg turns by a random 20-60 deg left or right and steps the altitude to trim - 1000 ft,
trim or trim + 1000 ft (drawn from the run's seed); the reference turns at 3 deg/s and climbs
at 10 m/s, so the LQR sees small errors and the aircraft banks and climbs through the whole
flight.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .base import PlantConfigError
from .stabilizer import LQRStabilizer

DEG = math.pi / 180.0
FT = 0.3048
# The states the autopilot regulates (those FGLinearization is closed on, with heading) and
# their weights (Bryson: a deviation that is "a lot"); position and engine are left free.
AUTOPILOT_STATES = {"vt": 5.0, "alpha": 2 * DEG, "beta": 2 * DEG, "phi": 10 * DEG, "theta": 3 * DEG,
                    "psi": 5 * DEG, "p": 10 * DEG, "q": 5 * DEG, "r": 5 * DEG, "h": 20.0}
COMMAND_SCALE = 0.15  # the normalised command deviation that is "a lot" (R weight), every input
# Integrated tracking errors and the integral that is "a lot": the state's weight over 10 s.
INTEGRATED_STATES = ("vt", "h", "psi", "beta")
INTEGRAL_TIME_S = 10.0
HEADING_RATE = 3 * DEG  # rad/s: a standard-rate turn
CLIMB_RATE = 10.0  # m/s (~2000 ft/min)
ALTITUDE_STEP = 1000 * FT
TURN_RANGE = (20 * DEG, 60 * DEG)


@dataclass
class WaypointAutopilot:
    """Controller ``u = autopilot(x)``: x (n,) the plant's measured state (SI), u (m,) command
    deviations.  Called once per design step, in order (it keeps the leg and the reference)."""

    K: np.ndarray  # (m, n): zero columns for the states it leaves free
    x_trim: np.ndarray  # (n,)
    i_psi: int
    i_h: int
    dt: float
    targets: list[tuple[float, float]]  # per leg: (psi, h) absolute [rad, m]
    leg_steps: int
    K_i: np.ndarray | None = None  # (m, j) integrator gains, None: no integral action
    C: np.ndarray | None = None  # (j, n) the integrated errors
    u_limits: tuple[np.ndarray, np.ndarray] | None = None  # (u_min, u_max): integration stops there
    k: int = 0
    ref: np.ndarray = field(default=None)  # type: ignore[assignment]
    xi: np.ndarray = field(default=None)  # type: ignore[assignment]

    def __post_init__(self) -> None:
        if self.ref is None:
            self.ref = np.asarray(self.x_trim, float).copy()
        if self.xi is None and self.C is not None:
            self.xi = np.zeros(self.C.shape[0])

    def __call__(self, x: np.ndarray) -> np.ndarray:
        psi_t, h_t = self.targets[min(self.k // self.leg_steps, len(self.targets) - 1)]
        self.k += 1
        r = self.ref
        r[self.i_psi] += np.clip(psi_t - r[self.i_psi], -HEADING_RATE * self.dt, HEADING_RATE * self.dt)
        r[self.i_h] += np.clip(h_t - r[self.i_h], -CLIMB_RATE * self.dt, CLIMB_RATE * self.dt)
        e = np.asarray(x, float) - r
        u = -self.K @ e
        if self.K_i is None:
            return u
        u = u - self.K_i @ self.xi
        if self.u_limits is None or np.all((u > self.u_limits[0]) & (u < self.u_limits[1])):
            self.xi = self.xi + self.dt * (self.C @ e)
        return u

    @classmethod
    def for_plant(cls, plant, seconds: float, waypoints: int, seed: int) -> WaypointAutopilot:
        """The autopilot for a JSBSim plant that reports ``psi`` and ``h``; ``waypoints`` legs
        of equal time over ``seconds``, drawn from ``seed``."""
        names = list(plant.state_names)
        missing = [s for s in ("psi", "h") if s not in names]
        if missing:
            raise PlantConfigError(f"initial_flight.autopilot: waypoints steers heading and altitude: add "
                                   f"{' and '.join(missing)} to plant.states")
        if not hasattr(plant, "truth_of"):
            raise PlantConfigError("initial_flight.autopilot: waypoints needs a JSBSim plant (an LQR on its truth)")
        sub = [s for s in names if s in AUTOPILOT_STATES]
        A, B = plant.truth_of(sub)
        ns, m = len(sub), B.shape[1]
        integ = [s for s in INTEGRATED_STATES if s in sub][:m]
        Ci = np.zeros((len(integ), ns))
        Ci[np.arange(len(integ)), [sub.index(s) for s in integ]] = 1.0
        # LQI: the plant's truth augmented with xi_{k+1} = xi_k + dt Ci x_k
        A_aug = np.block([[A, np.zeros((ns, len(integ)))], [plant.dt * Ci, np.eye(len(integ))]])
        B_aug = np.vstack([B, np.zeros((len(integ), m))])
        Q = np.diag([1.0 / AUTOPILOT_STATES[s] ** 2 for s in sub]
                    + [1.0 / (AUTOPILOT_STATES[s] * INTEGRAL_TIME_S) ** 2 for s in integ])
        R = np.eye(m) / COMMAND_SCALE**2
        K_aug = LQRStabilizer.from_model(A_aug, B_aug, Q, R, np.zeros(ns + len(integ))).K
        cols = [names.index(s) for s in sub]
        K = np.zeros((m, len(names)))
        K[:, cols] = K_aug[:, :ns]
        C = np.zeros((len(integ), len(names)))
        C[:, cols] = Ci
        x_trim = np.asarray(plant.x_trim, float)
        i_psi, i_h = names.index("psi"), names.index("h")
        rng = np.random.default_rng(seed)
        psi, targets = x_trim[i_psi], []
        for _ in range(waypoints):
            psi += rng.choice((-1.0, 1.0)) * rng.uniform(*TURN_RANGE)
            targets.append((psi, x_trim[i_h] + rng.choice((-1.0, 0.0, 1.0)) * ALTITUDE_STEP))
        leg_steps = max(1, int(round(seconds / waypoints / plant.dt)))
        limits = (np.asarray(plant.u_min, float), np.asarray(plant.u_max, float)) if hasattr(plant, "u_max") else None
        return cls(K, x_trim, i_psi, i_h, plant.dt, targets, leg_steps, K_i=K_aug[:, ns:], C=C, u_limits=limits)
