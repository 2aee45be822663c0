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

Known linear plants need none while they are stable, and get a zero gain; an open-loop unstable
one (spectral radius of ``A`` >= 1, e.g. ``config/unstable.yaml``) would diverge under the
excitation alone, so it gets the same Bryson LQR on its exact ``A``, ``B``
(:func:`linear_plant_lqr`), with typical deviations taken from a config or derived from how far
the inputs can push each state (:func:`reach_deviation`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from .aircraft import STATE_CATALOGUE

STABILIZER_TYPES = ("auto", "lqr", "none")
REACH_SECONDS = 1.0  # reach_deviation's horizon: "a lot" is what the inputs do in about a second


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
        return cls.bryson(A, B, dev, input_scale(plant.u_min, plant.u_max), plant.x_trim, input_share)

    @classmethod
    def bryson(
        cls,
        A: np.ndarray,
        B: np.ndarray,
        typical_deviation: np.ndarray,
        u_lim: np.ndarray,
        x_ref: np.ndarray,
        input_share: float = 0.5,
    ) -> LQRStabilizer:
        """:meth:`from_model` with Bryson's-rule weights: ``Q = diag(1 / typical_deviation^2)``
        ((n,) state units; an entry of ``inf`` weighs that state 0) and
        ``R = diag(1 / (input_share * u_lim)^2)`` ((m,) the inputs' limits, command units)."""
        Q = np.diag(1.0 / typical_deviation**2)
        R = np.diag(1.0 / (input_share * u_lim) ** 2)
        return cls.from_model(A, B, Q, R, x_ref)


def input_scale(u_min, u_max) -> np.ndarray:
    """Each input's limit as one size (m,): the nearer of ``-u_min`` and ``u_max``, or the
    farther where the nearer is 0 (a one-sided input such as a throttle at idle)."""
    u_min, u_max = np.asarray(u_min, dtype=float), np.asarray(u_max, dtype=float)
    u_lim = np.minimum(-u_min, u_max)
    return np.where(u_lim > 0, u_lim, np.maximum(-u_min, u_max))


def spectral_radius(A: np.ndarray) -> float:
    """``max |eig(A)|``: >= 1 means the discrete plant is not asymptotically stable open loop."""
    return float(np.max(np.abs(np.linalg.eigvals(np.asarray(A, dtype=float)))))


def reach_deviation(A: np.ndarray, B: np.ndarray, u_lim: np.ndarray, steps: int) -> np.ndarray:
    """How far the inputs can push each state in ``steps`` samples (n,), state units.

    The square root of the diagonal of ``sum_{k < steps} A^k B diag(u_lim^2) B' A^k'``: the rms
    state a random input of the limits' size reaches.  A typical deviation for Bryson's rule
    that needs no per-plant tuning: the LQR then spends about half the limits on the
    excursions the inputs themselves could cause.  A state no input reaches gets ``inf``
    (weight 0).
    """
    A, B = np.asarray(A, dtype=float), np.asarray(B, dtype=float)
    M = B * np.asarray(u_lim, dtype=float)  # B diag(u_lim)
    W = np.zeros((A.shape[0], A.shape[0]))
    for _ in range(steps):
        W += M @ M.T
        M = A @ M
    reach = np.sqrt(np.clip(np.diag(W), 0.0, None))
    # Relative to the largest reach, below rounding is "not reached".
    return np.where(reach > 1e-12 * max(reach.max(), 1e-300), reach, np.inf)


@dataclass(frozen=True)
class StabilizerSettings:
    """A known linear plant's stabiliser, as ``plant.stabilizer.*`` asks for it.

    ``type``: ``auto`` (an LQR when the plant is open-loop unstable, spectral radius >= 1, else
    none), ``lqr`` (always) or ``none`` (a zero gain: the excitation alone);
    ``typical_deviation`` (n,) state units: Bryson's "a lot" per state (default
    :func:`reach_deviation` over :data:`REACH_SECONDS`).
    """

    type: str = "auto"
    typical_deviation: tuple[float, ...] | None = None

    def __post_init__(self):
        if self.type not in STABILIZER_TYPES:
            raise ValueError(f"stabilizer type {self.type!r} is not one of {', '.join(STABILIZER_TYPES)}")


def linear_plant_lqr(plant, settings: StabilizerSettings | None = None) -> LQRStabilizer | None:
    """The LQR a known linear plant (``truth()`` its exact discrete ``A``, ``B``) is flown under,
    or ``None`` where it needs none (``settings.type`` ``none``, or ``auto`` and stable).

    Bryson's weights as :meth:`LQRStabilizer.from_plant`: ``Q = diag(1 / typical_deviation^2)``,
    ``R = diag(1 / (0.5 u_lim)^2)`` (:func:`input_scale` of the finite limits), about
    ``x_trim``.  A field plant (``modes``) is stabilised in its latent state and the gain is
    lifted, ``K modes'`` (m, rows * cols): the field is ``modes z`` exactly; its stabiliser then
    keeps no design model (``closed_loop_poles`` needs the latent ``A - B K``).
    Raises ``ValueError`` for unbounded inputs or a plant no LQR can stabilise.
    """
    settings = settings or StabilizerSettings()
    if settings.type == "none":
        return None
    A, B = plant.truth()
    radius = spectral_radius(A)
    if settings.type == "auto" and radius < 1.0:
        return None
    u_lim = input_scale(plant.u_min, plant.u_max)
    if not np.all(np.isfinite(u_lim)) or np.any(u_lim <= 0):
        names = [str(c) for c, v in zip(plant.control_names, u_lim) if not (math.isfinite(v) and v > 0)]
        raise ValueError(f"the LQR stabiliser of this linear plant (spectral radius {radius:.4g}) weighs each "
                         f"input by its limit, but input(s) {names} have none: give the plant finite "
                         f"u_min / u_max")
    if settings.typical_deviation is None:
        dev = reach_deviation(A, B, u_lim, max(A.shape[0], math.ceil(REACH_SECONDS / plant.dt - 1e-9)))
    else:
        dev = np.broadcast_to(np.asarray(settings.typical_deviation, dtype=float), (A.shape[0],))
    modes = getattr(plant, "modes", None)
    x_ref = np.zeros(A.shape[0]) if modes is not None else plant.x_trim
    try:
        lqr = LQRStabilizer.bryson(A, B, dev, u_lim, x_ref)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise ValueError(f"no LQR stabilises this linear plant (spectral radius {radius:.4g}): {exc}; an "
                         f"unstable mode no input reaches cannot be stabilised") from None
    closed = spectral_radius(A - B @ lqr.K)
    if not closed < 1.0:  # the DARE's solution is stabilising only for a stabilisable (A, B)
        raise ValueError(f"no LQR stabilises this linear plant (spectral radius {radius:.4g}, closed loop "
                         f"{closed:.4g}): an unstable mode no input reaches cannot be stabilised")
    if modes is None:
        return lqr
    return LQRStabilizer(K=lqr.K @ modes.T, x_ref=np.asarray(plant.x_trim, dtype=float).copy())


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
