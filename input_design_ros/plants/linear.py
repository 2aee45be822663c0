"""A known discrete linear plant ``x_{t+1} = A x_t + B u_t + v_t``, ``v_t ~ N(0, sigma^2 I)``.

For tests, for the epoch loop without a simulator, and for users who have a model (from
config lists or an NPZ with arrays ``A``, ``B``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np


class LinearPlant:
    """A (n x n), B (n x m), noise_std sigma (state units), dt [s]; u clamped to [u_min, u_max]."""

    kind = "linear"  # what plant_info reports; the factory's example plant overrides it

    def __init__(self, A, B, noise_std: float = 0.0, dt: float = 1.0, x0=None,
                 u_min=None, u_max=None, state_names=None, control_names=None, seed: int = 0):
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
        self.reset(seed)

    @classmethod
    def from_npz(cls, path: str | Path, **kwargs) -> LinearPlant:
        with np.load(path) as data:
            return cls(data["A"], data["B"], **kwargs)

    def truth(self) -> tuple[np.ndarray, np.ndarray]:
        return self.A.copy(), self.B.copy()

    def reset(self, seed: int | None = None) -> np.ndarray:
        self._rng = np.random.default_rng(self._seed if seed is None else seed)
        self.x = self._x0.copy()
        self.last_x = self.x.copy()
        self.last_u = np.zeros(self.B.shape[1])
        return self.x.copy()

    def step(self, u) -> np.ndarray:
        u = np.asarray(u, float).reshape(-1)
        if u.size != self.B.shape[1] or not np.all(np.isfinite(u)):
            raise ValueError(f"command must be {self.B.shape[1]} finite values, got {u}")
        uc = np.clip(u, self.u_min, self.u_max)
        self.last_clamped = bool(np.any(uc != u))
        noise = self.noise_std * self._rng.standard_normal(self.x.size) if self.noise_std else 0.0
        self.x = self.A @ self.x + self.B @ uc + noise
        self.last_u = uc
        self.last_x = self.x.copy()
        return self.x.copy()
