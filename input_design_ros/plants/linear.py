"""A known discrete linear plant ``x_{t+1} = A x_t + B u_t + v_t + d_t``, ``v_t ~ N(0, sigma^2 I)``.

For tests, for the epoch loop without a simulator, and for users who have a model (from
config lists or an NPZ with arrays ``A``, ``B``).

``v`` is the identification model's own noise (white, ``noise_std``).  ``d`` is an optional
process disturbance that is *not* part of that model, to exercise a controller or a planner's
robustness: first-order Gauss-Markov (coloured) noise per state,

    d_{t+1} = a d_t + sqrt(1 - a^2) std w_t,   w_t ~ N(0, I),   a = exp(-dt / tau_s),

started from its stationary distribution N(0, std^2), so its std is ``std`` at every step
and its lag-k autocorrelation ``a^k`` (``tau_s`` 0: white).  It draws from a random stream of its
own, seeded by the plant's seed, so turning it on leaves ``v`` (and every existing flight with
it off) bit for bit what it was.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

# The disturbance's random stream: the plant's seed, spawned (``SeedSequence`` spawn key) so
# it is independent of the noise stream ``default_rng(seed)`` draws from.
_DISTURBANCE_STREAM = 1


class LinearPlant:
    """A (n x n), B (n x m), noise_std sigma (state units), dt [s]; u clamped to [u_min, u_max].

    ``disturbance_std`` (scalar or (n,), state units per sample, >= 0; default 0 = off) and
    ``disturbance_tau_s`` (s, >= 0; 0 = white) set the process disturbance ``d`` (module
    docstring); ``last_disturbance`` (n,) is the ``d`` the last ``step`` added (zeros when off).
    """

    kind = "linear"  # what plant_info reports; the factory's example plant overrides it
    # What plant.stabilizer.* asked for (a stabilizer.StabilizerSettings, set by the factory;
    # None: the default, auto): factory.make_stabilizer reads it, the plant never does.
    stabilizer_settings = None

    def __init__(self, A, B, noise_std: float = 0.0, dt: float = 1.0, x0=None,
                 u_min=None, u_max=None, state_names=None, control_names=None, seed: int = 0,
                 disturbance_std=0.0, disturbance_tau_s: float = 0.0):
        self.A = np.asarray(A, float)
        self.B = np.asarray(B, float)
        n, m = self.B.shape
        if self.A.shape != (n, n):
            raise ValueError(f"A is {self.A.shape} but B has {n} rows")
        if not (np.all(np.isfinite(self.A)) and np.all(np.isfinite(self.B))):
            raise ValueError("A and B must be finite")
        self.noise_std = float(noise_std)
        self.dt = float(dt)
        self.state_names = tuple(state_names or (f"x{i}" for i in range(n)))
        self.control_names = tuple(control_names or (f"u{j}" for j in range(m)))
        self.x_trim = np.zeros(n)
        self.u_trim = np.zeros(m)
        self.u_min = np.full(m, -np.inf) if u_min is None else np.asarray(u_min, float)
        self.u_max = np.full(m, np.inf) if u_max is None else np.asarray(u_max, float)
        self._x0 = np.zeros(n) if x0 is None else np.asarray(x0, float)
        self._seed = seed
        self.last_clamped = False
        self._set_disturbance(disturbance_std, disturbance_tau_s)
        self.reset(seed)

    @classmethod
    def from_npz(cls, path: str | Path, **kwargs) -> LinearPlant:
        with np.load(path) as data:
            return cls(data["A"], data["B"], **kwargs)

    def truth(self) -> tuple[np.ndarray, np.ndarray]:
        return self.A.copy(), self.B.copy()

    def reset(self, seed: int | None = None) -> np.ndarray:
        """Back to ``x0``; ``seed`` (default: the plant's) restarts the noise and the disturbance."""
        seed = self._seed if seed is None else seed
        self._rng = np.random.default_rng(seed)
        self._restart_disturbance(seed)
        self.x = self._x0.copy()
        self.last_x = self.x.copy()
        self.last_u = np.zeros(self.B.shape[1])
        return self.x.copy()

    def set_disturbance(self, std=0.0, tau_s: float = 0.0) -> None:
        """Set the process disturbance (std scalar or (n,) state units, tau_s [s]) and restart it
        from the seed of the last reset: a plant built and then given a disturbance flies as one
        built with it."""
        self._set_disturbance(std, tau_s)
        self._restart_disturbance(self._reset_seed)

    def _set_disturbance(self, std, tau_s: float) -> None:
        size = self.A.shape[0]  # the dynamic state: a field plant's latent one
        try:
            std = np.broadcast_to(np.asarray(std, dtype=float), (size,)).copy()
        except ValueError:
            raise ValueError(f"disturbance std must be a number or {size} numbers (one per state), "
                             f"got {np.shape(std)}") from None
        if not np.all(np.isfinite(std)) or np.any(std < 0):
            raise ValueError(f"disturbance std must be finite numbers >= 0, got {std.tolist()}")
        tau_s = float(tau_s)
        if not math.isfinite(tau_s) or tau_s < 0:
            raise ValueError(f"disturbance tau_s must be a finite number of seconds >= 0, got {tau_s}")
        self.disturbance_std = std
        self.disturbance_tau_s = tau_s
        # a = exp(-dt / tau): the per-sample correlation of a continuous first-order process
        # sampled every dt; the innovation's sqrt(1 - a^2) keeps the stationary std at ``std``.
        self._dist_a = math.exp(-self.dt / tau_s) if tau_s > 0 else 0.0
        self._dist_gain = math.sqrt(1.0 - self._dist_a**2)
        self._disturbed = bool(np.any(std > 0))

    def _restart_disturbance(self, seed) -> None:
        self._reset_seed = seed
        size = self.A.shape[0]
        self.last_disturbance = np.zeros(size)
        if not self._disturbed:
            self._dist_rng, self._d = None, np.zeros(size)
            return
        self._dist_rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(_DISTURBANCE_STREAM,)))
        self._d = self.disturbance_std * self._dist_rng.standard_normal(size)  # stationary start

    def _next_disturbance(self) -> np.ndarray:
        """The ``d_t`` (A.shape[0],) to add at this step; advances the process to ``d_{t+1}``."""
        d = self._d
        w = self._dist_rng.standard_normal(d.size)
        self._d = self._dist_a * d + self._dist_gain * self.disturbance_std * w
        self.last_disturbance = d.copy()
        return d

    def _applied(self, u) -> np.ndarray:
        """The command u (m,) checked and clamped to the limits (``last_clamped`` says if it was)."""
        u = np.asarray(u, float).reshape(-1)
        if u.size != self.B.shape[1] or not np.all(np.isfinite(u)):
            raise ValueError(f"command must be {self.B.shape[1]} finite values, got {u}")
        uc = np.clip(u, self.u_min, self.u_max)
        self.last_clamped = bool(np.any(uc != u))
        return uc

    def step(self, u) -> np.ndarray:
        uc = self._applied(u)
        noise = self.noise_std * self._rng.standard_normal(self.x.size) if self.noise_std else 0.0
        self.x = self.A @ self.x + self.B @ uc + noise
        if self._disturbed:  # not even + 0 when off: flights without it stay bit for bit
            self.x = self.x + self._next_disturbance()
        self.last_u = uc
        self.last_x = self.x.copy()
        return self.x.copy()


def field_modes(shape: tuple[int, int], q: int) -> np.ndarray:
    """q orthonormal smooth fields (rows * cols, q), row-major: the 2-D DCT-II basis images of
    lowest total frequency (exactly orthonormal, so the latent state is ``modes.T @ field``)."""
    rows, cols = (int(v) for v in shape)
    if q > rows * cols:
        raise ValueError(f"{q} modes do not fit a {rows} x {cols} field")
    pairs = sorted(((a, b) for a in range(rows) for b in range(cols) if a + b < q + 1),
                   key=lambda ab: (ab[0] + ab[1], ab[0]))[:q]

    def dct(k: int, size: int) -> np.ndarray:
        v = np.cos(np.pi * k * (np.arange(size) + 0.5) / size)
        return v / np.linalg.norm(v)

    return np.stack([np.outer(dct(a, rows), dct(b, cols)).ravel() for a, b in pairs], axis=1)


class FieldLinearPlant(LinearPlant):
    """A known linear plant whose measured state is a field: latent ``z' = A z + B u + v``
    (A (q, q), B (q, m), v ~ N(0, noise_std^2 I)) seen as ``x = modes @ z``, a ``field_shape``
    (rows, cols) image flattened row-major (n = rows * cols, :func:`field_modes`).  The field's
    dynamics are exactly rank q - ``x' = (modes A modes^T) x + (modes B) u`` - so the graph and
    its tests have exact truth for DMDc at any n without an n x n matrix."""

    def __init__(self, A, B, field_shape, **kwargs):
        names = kwargs.pop("state_names", None)
        x0 = kwargs.pop("x0", None)
        super().__init__(A, B, **kwargs)
        self.field_shape = (int(field_shape[0]), int(field_shape[1]))
        n = self.field_shape[0] * self.field_shape[1]
        self.modes = field_modes(self.field_shape, self.A.shape[0])
        self.state_names = tuple(names) if names is not None else tuple(f"f{i}" for i in range(n))
        self._z0 = np.zeros(self.A.shape[0]) if x0 is None else self.modes.T @ np.asarray(x0, float)
        self.x_trim = np.zeros(n)
        self.reset(self._seed)

    def truth(self) -> tuple[np.ndarray, np.ndarray]:
        """The latent (A (q, q), B (q, m)); the field's are ``modes A modes^T`` and ``modes B``."""
        return self.A.copy(), self.B.copy()

    def reset(self, seed: int | None = None) -> np.ndarray:
        if not hasattr(self, "modes"):  # LinearPlant.__init__ resets before the modes exist
            return super().reset(seed)
        super().reset(seed)
        self.z = self._z0.copy()
        self.x = self.modes @ self.z
        self.last_x = self.x.copy()
        return self.x.copy()

    def step(self, u) -> np.ndarray:
        uc = self._applied(u)
        noise = self.noise_std * self._rng.standard_normal(self.z.size) if self.noise_std else 0.0
        self.z = self.A @ self.z + self.B @ uc + noise
        if self._disturbed:  # in the latent state, so the field stays exactly rank q
            self.z = self.z + self._next_disturbance()
        self.last_u = uc
        self.x = self.modes @ self.z
        self.last_x = self.x.copy()
        return self.x.copy()
