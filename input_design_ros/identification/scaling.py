"""Per-signal normalisation of states and inputs, the coordinates every fit and plan work in."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Scaling:
    """Per-signal normalisation ``s = (value - offset) / scale`` for states and inputs.

    The default offsets are zero: shifting would add a constant term the linear model lacks.
    ``scale`` is each signal's range (max - min) in the data it was built from, as the reference
    min-max scales rows, so every normalised signal spans about one unit.  Build it once from the
    first data set and keep it: objectives in different scalings are not comparable.
    """

    x_offset: np.ndarray
    x_scale: np.ndarray
    u_offset: np.ndarray
    u_scale: np.ndarray

    @classmethod
    def identity(cls, n: int, m: int) -> Scaling:
        return cls(np.zeros(n), np.ones(n), np.zeros(m), np.ones(m))

    @classmethod
    def from_data(cls, X: np.ndarray, U: np.ndarray, center: str = "none",
                  x_offset: np.ndarray | None = None,
                  u_offset: np.ndarray | None = None) -> Scaling:
        """Scaling from X (n x samples) and U (m x samples).

        center: ``"none"`` (offset zero, or the ``x_offset``/``u_offset`` given, e.g. trim) or
        ``"mean"`` (offset = mean of each signal: fits a model of deviations from the mean,
        right when the data hover around an equilibrium that is not the origin).
        """
        X = np.asarray(X, dtype=float)
        U = np.asarray(U, dtype=float)
        if center == "mean":
            xo, uo = X.mean(axis=1), U.mean(axis=1)
        elif center == "none":
            xo = np.zeros(X.shape[0]) if x_offset is None else np.asarray(x_offset, float)
            uo = np.zeros(U.shape[0]) if u_offset is None else np.asarray(u_offset, float)
        else:
            raise ValueError(f"center must be 'none' or 'mean', got {center!r}")
        return cls(xo, _row_scale(X - xo[:, None]), uo, _row_scale(U - uo[:, None]))

    def x(self, X: np.ndarray) -> np.ndarray:
        """Normalise states, X (n,) or (n, k)."""
        return _apply(X, self.x_offset, self.x_scale)

    def u(self, U: np.ndarray) -> np.ndarray:
        return _apply(U, self.u_offset, self.u_scale)

    def x_data(self, Xs: np.ndarray) -> np.ndarray:
        """Back to data units."""
        return _unapply(Xs, self.x_offset, self.x_scale)

    def u_data(self, Us: np.ndarray) -> np.ndarray:
        return _unapply(Us, self.u_offset, self.u_scale)

    def model_to_data(self, A_s: np.ndarray, B_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Normalised model -> data units (acting on deviations from the offsets)."""
        A = self.x_scale[:, None] * A_s / self.x_scale[None, :]
        B = self.x_scale[:, None] * B_s / self.u_scale[None, :]
        return A, B

    def model_to_scaled(self, A: np.ndarray, B: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        A_s = A * self.x_scale[None, :] / self.x_scale[:, None]
        B_s = B * self.u_scale[None, :] / self.x_scale[:, None]
        return A_s, B_s

    def to_dict(self) -> dict:
        return {k: getattr(self, k).tolist() for k in ("x_offset", "x_scale", "u_offset", "u_scale")}


def _row_scale(D: np.ndarray) -> np.ndarray:
    if D.shape[1] == 0:
        return np.ones(D.shape[0])
    rng = D.max(axis=1) - D.min(axis=1)
    mag = np.abs(D).max(axis=1)
    # A constant row is scaled by its magnitude and an all-zero row left alone: the rank check
    # names such signals, scaling must not hide them behind a division by zero.
    return np.where(rng > 0, rng, np.where(mag > 0, mag, 1.0))


def _apply(V, offset, scale):
    V = np.asarray(V, dtype=float)
    return (V - offset) / scale if V.ndim == 1 else (V - offset[:, None]) / scale[:, None]


def _unapply(V, offset, scale):
    V = np.asarray(V, dtype=float)
    return V * scale + offset if V.ndim == 1 else V * scale[:, None] + offset[:, None]

