"""A stabilising controller for collecting initial data, and the flight that collects it.

Open loop is not an option for long: the trimmed F-16 given +-5 % random stick for 60 s
rolled to 40 deg and lost 1,600 ft (spiral and phugoid modes are barely stable, and the random
input's low-frequency content drives them).  The paper's reference collects its initial data
under a waypoint autopilot; here a discrete LQR on the plant's own truth model does the job:

    u_k = -K (x_k - x_trim) + e_k,        then clamped by the plant to [u_min, u_max]

Why LQR rather than attitude/altitude hold loops: it is designed from the same truth model the
experiments score against, for any state and input vector a config chooses, with no per-
aircraft tuning; Bryson's rule (weights 1 / typical deviation^2 on states, 1 / (share of
the limit)^2 on inputs) gives sensible gains for both aircraft.  Feedback keeps the aircraft
near trim, where the linear truth holds, while the excitation ``e`` (a held random signal per
input) keeps ``Z = [X; U]`` well conditioned for least squares.  The feedback makes ``U``
correlated with ``X``; that is fine for least squares, which needs only that ``Z Z^T`` be
well conditioned.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from .aircraft import STATE_CATALOGUE


@dataclass
class LQRStabilizer:
    """State feedback ``u = -K (x - x_ref)`` (deviation commands, same units as the plant's).

    ``K`` (m, n), ``x_ref`` (n,) absolute state, ``A``/``B`` the discrete model it was designed
    on (kept for inspection: ``closed_loop_poles``).
    """

    K: np.ndarray
    x_ref: np.ndarray
    A: np.ndarray | None = None
    B: np.ndarray | None = None

    def __call__(self, x: np.ndarray) -> np.ndarray:
        return -self.K @ (np.asarray(x, dtype=float) - self.x_ref)

    @property
    def closed_loop_poles(self) -> np.ndarray:
        if self.A is None or self.B is None:
            raise ValueError("closed_loop_poles needs the design model (A, B)")
        return np.linalg.eigvals(self.A - self.B @ self.K)

    @classmethod
    def from_model(
        cls, A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray, x_ref: np.ndarray
    ) -> LQRStabilizer:
        """Discrete infinite-horizon LQR: ``K = (R + B'PB)^-1 B'PA``, ``P`` from the DARE."""
        P = sla.solve_discrete_are(A, B, Q, R)
        K = np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A)
        return cls(K=K, x_ref=np.asarray(x_ref, dtype=float).copy(), A=A, B=B)

    @classmethod
    def from_plant(
        cls,
        plant,
        typical_deviation: Sequence[float] | None = None,
        input_share: float = 0.5,
    ) -> LQRStabilizer:
        """LQR on ``plant.truth()`` with Bryson's-rule weights.

        ``typical_deviation`` (n,) SI: the excursion from trim that is "a lot" for each state
        (default: the state catalogue's, e.g. 5 m/s, 2 deg, 5 deg/s, 10 m); ``input_share``:
        the share of each input's limit the feedback may typically use (the rest is left to
        the excitation), so ``R = diag(1 / (input_share * u_lim)^2)``.
        """
        A, B = plant.truth()
        if typical_deviation is None:
            missing = [s for s in plant.state_names if s not in STATE_CATALOGUE
                       or STATE_CATALOGUE[s].typical_deviation is None]
            if missing:
                raise ValueError(
                    f"no default typical deviation for state(s) {missing}; pass typical_deviation (n,)"
                )
            typical_deviation = [STATE_CATALOGUE[s].typical_deviation for s in plant.state_names]
        dev = np.asarray(typical_deviation, dtype=float)
        if dev.shape != (A.shape[0],) or np.any(dev <= 0):
            raise ValueError(f"typical_deviation must be {A.shape[0]} positive numbers, got {dev}")
        u_lim = np.minimum(-np.asarray(plant.u_min), np.asarray(plant.u_max))
        u_lim = np.where(u_lim > 0, u_lim, np.maximum(-np.asarray(plant.u_min), np.asarray(plant.u_max)))
        Q = np.diag(1.0 / dev**2)
        R = np.diag(1.0 / (input_share * u_lim) ** 2)
        return cls.from_model(A, B, Q, R, plant.x_trim)


def held_random_excitation(
    amplitude: np.ndarray, steps: int, rng: np.random.Generator, mean_hold_steps: float = 5.0
) -> np.ndarray:
    """(m, steps) piecewise-constant random signal: each input holds a level drawn uniformly
    from ``[-amplitude_j, amplitude_j]`` for a geometric number of steps (mean
    ``mean_hold_steps``), independently per input - broadband up to ~1 / (2 hold) cycles/step."""
    amplitude = np.asarray(amplitude, dtype=float)
    m = amplitude.size
    out = np.zeros((m, steps))
    p_switch = 1.0 / max(mean_hold_steps, 1.0)
    for j in range(m):
        level = rng.uniform(-1, 1)
        for k in range(steps):
            if k > 0 and rng.random() < p_switch:
                level = rng.uniform(-1, 1)
            out[j, k] = level * amplitude[j]
        if steps > 1 and amplitude[j] > 0 and np.ptp(out[j]) == 0:
            # A level held over the whole flight (seen: seed 43, 60 steps) makes the input
            # constant and the data rank-deficient for least squares: switch it half-way.
            out[j, steps // 2:] = -out[j, 0] if out[j, 0] != 0 else amplitude[j]
    return out


class InitialFlight:
    """Stabilised, excited flight one sample at a time: the step-wise form of :func:`fly_initial_data`.

    For callers that step the plant themselves (a real-time ROS bridge steps it from a timer)::

        flight = InitialFlight(plant, seconds, share, seed, controller)  # resets the plant
        x = flight.x0
        for k in range(flight.steps):
            x = plant.step(flight.command(k, x))

    flies exactly (bit for bit) what ``fly_initial_data`` with the same arguments flies, which
    is implemented as :meth:`fly`.  Construction does everything ``fly_initial_data`` does before
    its loop: reset the plant with ``seed`` (``reset=True``), build the default controller after
    that reset, and draw the whole excitation up front from a generator of its own seeded by
    ``seed`` (so stepping later, at any pace, cannot change it).

    Hold-only mode: ``command(k, x)`` for ``k >= steps`` returns ``controller(x)`` alone (no
    excitation), so a bridge may keep calling it with a growing ``k`` to hold the aircraft near
    trim once the excitation phase is over; :meth:`hold` is the same without a step index.

    Attributes: ``plant``; ``controller`` (n,) absolute state -> (m,) deviation command;
    ``steps`` = ``round(seconds / plant.dt)`` (>= 1); ``excitation`` (m, steps) the held random
    signal in the plant's command units, ``excitation[:, k]`` added at step ``k``; ``x0`` (n,)
    the measured state the flight starts from (absolute); ``dt`` (s).
    """

    def __init__(
        self,
        plant,
        seconds: float,
        excitation_amplitude: float | Sequence[float],
        seed: int,
        controller: Callable[[np.ndarray], np.ndarray] | None = None,
        reset: bool = True,
        mean_hold_s: float | None = None,
    ):
        share = np.broadcast_to(np.asarray(excitation_amplitude, dtype=float), np.shape(plant.u_max)).copy()
        if np.any(share < 0) or np.any(share > 1):
            raise ValueError(f"excitation_amplitude is a share of the input limits, 0..1; got {share}")
        steps = int(round(seconds / plant.dt))
        if steps < 1:
            raise ValueError(f"seconds ({seconds}) is shorter than one step ({plant.dt} s)")
        rng = np.random.default_rng(seed)
        x = plant.reset(seed) if reset else None
        if controller is None:
            controller = LQRStabilizer.from_plant(plant)
        if x is None:
            x = getattr(plant, "last_x", None)
            if x is None:
                raise ValueError("reset=False needs a plant that exposes its last measured state as last_x")
        u_lim = np.minimum(-np.asarray(plant.u_min), np.asarray(plant.u_max))
        if not np.all(np.isfinite(u_lim)):
            # The excitation is a share of the limits: unbounded inputs would make it inf/NaN.
            names = getattr(plant, "control_names", range(u_lim.size))
            raise ValueError(
                f"the initial flight's excitation is a share of the input limits, but input(s) "
                f"{[str(nm) for nm, v in zip(names, u_lim) if not np.isfinite(v)]} have none: "
                f"give the plant finite u_min / u_max"
            )
        hold = 5.0 if mean_hold_s is None else mean_hold_s / plant.dt
        self.plant = plant
        self.controller = controller
        self.steps = steps
        self.dt = float(plant.dt)
        self.excitation = held_random_excitation(share * u_lim, steps, rng, mean_hold_steps=hold)
        self.x0 = np.array(x, dtype=float)

    def command(self, k: int, x: np.ndarray) -> np.ndarray:
        """The deviation command (m,) to hold for step ``k`` from measured state ``x`` (n,).

        ``controller(x) + excitation[:, k]`` for ``0 <= k < steps``; ``controller(x)`` alone
        for ``k >= steps`` (hold-only mode).  The plant clamps it to its limits.
        """
        if k < 0:
            raise ValueError(f"step index k must be >= 0, got {k}")
        if k >= self.steps:
            return self.hold(x)
        return self.controller(x) + self.excitation[:, k]

    def hold(self, x: np.ndarray) -> np.ndarray:
        """The controller's command (m,) alone for measured state ``x`` (n,): no excitation."""
        return self.controller(x)

    def fly(self) -> tuple[np.ndarray, np.ndarray]:
        """Fly all ``steps`` from ``x0``; return ``(X, U)`` as :func:`fly_initial_data` does."""
        plant, x = self.plant, self.x0
        X = np.zeros((x.size, self.steps + 1))
        U = np.zeros((self.excitation.shape[0], self.steps))
        X[:, 0] = x
        for k in range(self.steps):
            x = plant.step(self.command(k, x))
            U[:, k] = plant.last_u
            X[:, k + 1] = x
        return X, U


def fly_initial_data(
    plant,
    seconds: float,
    excitation_amplitude: float | Sequence[float],
    seed: int,
    controller: Callable[[np.ndarray], np.ndarray] | None = None,
    reset: bool = True,
    mean_hold_s: float | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Fly ``seconds`` of stabilised, excited flight; return ``(X, U)``.

    ``X`` (n, k+1): absolute measured states, ``X[:, 0]`` the start; ``U`` (m, k): the command
    deviations the plant actually applied (after clamping), ``U[:, t]`` held from ``X[:, t]``
    to ``X[:, t+1]``; ``k = round(seconds / plant.dt)``.

    ``excitation_amplitude``: a share (0..1) of each input's limit, scalar or (m,);
    ``controller``: maps a measured state to a deviation command (default
    :meth:`LQRStabilizer.from_plant`); ``seed`` seeds the excitation and, with ``reset``, the
    plant's reset (noise, turbulence); ``mean_hold_s``: mean hold time of the excitation's
    levels (default 5 design steps).  The same flight step by step: :class:`InitialFlight`.
    """
    return InitialFlight(plant, seconds, excitation_amplitude, seed, controller, reset, mean_hold_s).fly()
