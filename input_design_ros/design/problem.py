"""The input design problem of the paper (eq. 9), condensed onto the inputs alone.

Planner coordinates: whatever the model is in (the planner wrapper passes normalised units).
Decision variable ``v`` (H*m,) stacks the planned inputs ``u_0..u_{H-1}``, ``v[t*m + j]`` is
input j at step t.  ``u_0`` is applied at the last measured state ``x_0``; the predicted states
are ``x_{t+1} = A x_t + B u_t``, so every state is affine in ``v``:
``x_t = A^t x_0 + sum_{s<t} A^{t-1-s} B u_s``.  Eliminating the states this way leaves a
problem in H*m variables whose constraints are all linear in ``v`` (the naive formulation with
the state trajectory as variables is several times larger and was the slow part).

The plan appends H columns ``z_t = [x_t; u_t]``, t = 0..H-1, to the data, so the objective is
``tr Gamma = sigma2 tr (W_past + Zn Zn^T)^-1`` with ``Zn(v) = Z0 + sum_i v_i E_i`` (d x H).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np


class InfeasibleDesign(ValueError):
    """The constraints admit no plan; the message says which bound and step."""


@dataclass(frozen=True)
class DesignSpec:
    """Constraints of one plan, in planner coordinates (arrays (m,) or (n,)).

    ``x_min``/``x_max`` may hold +-inf (no bound).  ``trim_return`` lists state indices that
    must end within ``trim_return_tol`` of ``x_target`` at step H.  ``terminal_input_hold``
    forces ``u_{H-1} = u_{H-2}``.
    """

    horizon: int
    u_min: np.ndarray
    u_max: np.ndarray
    delta_max: np.ndarray
    x_min: np.ndarray | None = None
    x_max: np.ndarray | None = None
    beta: float = 1.96
    trim_return: tuple[int, ...] = ()
    trim_return_tol: np.ndarray | None = None
    x_target: np.ndarray | None = None
    terminal_input_hold: bool = False
    u_target: np.ndarray | None = None  # the trim input (planner coordinates), for quiet plans
    # Additive excitation: the vehicle's gain K (m, n) in planner coordinates; the state margins
    # then propagate through A - B K (design/feedback.py), the plan itself stays in total inputs.
    feedback_gain: np.ndarray | None = None


@dataclass
class LinearConstraints:
    """``A_ub v <= b_ub`` and ``A_eq v == b_eq`` (dense rows), plus the box on v.

    ``lazy`` marks rows (the state bounds, one per state and step) that the solvers leave out
    until a solution violates them: few of them ever bind, and each is a dense row over all
    H*m inputs, so carrying all of them made every solve several times slower.
    """

    A_ub: np.ndarray
    b_ub: np.ndarray
    A_eq: np.ndarray
    b_eq: np.ndarray
    lb: np.ndarray
    ub: np.ndarray
    labels: list[str] = field(default_factory=list)
    lazy: np.ndarray | None = None

    def violated(self, v: np.ndarray, rows: np.ndarray, tol: float = 1e-9) -> np.ndarray:
        """Indices among ``rows`` whose inequality v breaks by more than tol (scaled)."""
        if rows.size == 0:
            return rows
        slack = self.b_ub[rows] - self.A_ub[rows] @ v
        return rows[slack < -tol * (1.0 + np.abs(self.b_ub[rows]))]

    def violation(self, v: np.ndarray) -> float:
        """Largest violation of any constraint at v (0 if feasible; inf for NaN/inf entries,
        which compare False with every bound and would otherwise read as feasible)."""
        if not np.all(np.isfinite(v)):
            return float("inf")
        worst = max(0.0, float(np.max(self.lb - v, initial=0.0)), float(np.max(v - self.ub, initial=0.0)))
        if self.b_ub.size:
            worst = max(worst, float(np.max(self.A_ub @ v - self.b_ub)))
        if self.b_eq.size:
            worst = max(worst, float(np.max(np.abs(self.A_eq @ v - self.b_eq))))
        return worst


class DesignProblem:
    """One planning instance: model, past information, current state and constraints.

    A (n x n), B (n x m), sigma2 > 0, W_past (d x d) = Z Z^T of the data so far, x0 (n,) the last
    measured state, u_prev (m,) the last applied input.
    """

    def __init__(self, A, B, sigma2, W_past, x0, u_prev, spec: DesignSpec):
        self.A = np.asarray(A, float)
        self.B = np.asarray(B, float)
        self.n, self.m = self.B.shape
        self.d = self.n + self.m
        self.H = int(spec.horizon)
        self.sigma2 = float(sigma2)
        # A copy: the caller's statistics may keep growing (a node adds samples while it plans).
        self.W_past = np.array(W_past, dtype=float)
        self.x0 = np.asarray(x0, float).reshape(-1)
        self.u_prev = np.asarray(u_prev, float).reshape(-1)
        # The limits as numbers, flat (text from a config compares and clips as text otherwise:
        # "10" < "9"); _validate checks their sizes and values.
        self.spec = replace(spec, **{k: np.asarray(getattr(spec, k), float).reshape(-1)
                                     for k in ("u_min", "u_max", "delta_max")})
        self._validate()
        self.nv = self.H * self.m
        self.Phi, self.G = self._prediction()
        # E[a, t, i]: coefficient of v_i in Zn[a, t]; Z0 the part fixed by x0.
        self.E = np.zeros((self.d, self.H, self.nv))
        self.E[: self.n] = self.G[: self.H].transpose(1, 0, 2)
        for t in range(self.H):
            self.E[self.n + np.arange(self.m), t, t * self.m + np.arange(self.m)] = 1.0
        self.Z0 = np.zeros((self.d, self.H))
        self.Z0[: self.n] = (self.Phi[: self.H] @ self.x0).T
        self.constraints = self._constraints()

    # -- construction -------------------------------------------------------------------------
    def _validate(self) -> None:
        n, m, H, s = self.n, self.m, self.H, self.spec
        if self.A.shape != (n, n):
            raise ValueError(f"A is {self.A.shape}, expected ({n}, {n})")
        if H < 1:
            raise ValueError(f"horizon must be at least 1 step, got {H}")
        if not np.isfinite(self.sigma2) or self.sigma2 <= 0:
            raise ValueError(f"sigma2 must be positive and finite, got {self.sigma2}")
        if self.W_past.shape != (self.d, self.d):
            raise ValueError(f"W_past is {self.W_past.shape}, expected ({self.d}, {self.d})")
        for name, arr, size in (("x0", self.x0, n), ("u_prev", self.u_prev, m),
                                ("u_min", s.u_min, m), ("u_max", s.u_max, m),
                                ("delta_max", s.delta_max, m)):
            if arr.size != size:
                raise ValueError(f"{name} has {arr.size} values, expected {size}")
            if not np.all(np.isfinite(arr)):
                raise ValueError(f"{name} must be finite, got {arr}")
        for name, arr in (("A", self.A), ("B", self.B), ("W_past", self.W_past)):
            if not np.all(np.isfinite(arr)):
                raise ValueError(f"{name} contains NaN/inf")
        for name, arr in (("x_min", s.x_min), ("x_max", s.x_max)):
            if arr is not None:
                arr = np.asarray(arr, float).reshape(-1)
                if arr.size != n or np.any(np.isnan(arr)):
                    raise ValueError(f"{name} must hold {n} numbers (+-inf for no bound), got {arr}")
        if not (np.isfinite(s.beta) and s.beta >= 0):
            raise ValueError(f"beta must be finite and >= 0, got {s.beta}")
        if s.trim_return:
            if any(not 0 <= int(i) < n for i in s.trim_return):
                raise ValueError(f"trim_return indices {s.trim_return} outside 0..{n - 1}")
            tol = np.asarray(0.0 if s.trim_return_tol is None else s.trim_return_tol, float)
            target = np.zeros(n) if s.x_target is None else np.asarray(s.x_target, float)
            if not (np.all(np.isfinite(tol)) and np.all(tol >= 0) and np.all(np.isfinite(target))):
                raise ValueError(f"trim return needs finite tolerances >= 0 and a finite target, "
                                 f"got {tol} and {target}")
        if np.any(s.u_min > s.u_max):
            raise InfeasibleDesign(f"u_min > u_max: {s.u_min} > {s.u_max}")
        if np.any(s.delta_max < 0):
            raise ValueError(f"delta_max must be >= 0 (0 holds the input), got {s.delta_max}")

    def _prediction(self) -> tuple[np.ndarray, np.ndarray]:
        """Phi (H+1, n, n) = A^t and G (H+1, n, H*m) with x_t = Phi_t x0 + G_t v."""
        n, H, m = self.n, self.H, self.m
        Phi = np.empty((H + 1, n, n))
        G = np.zeros((H + 1, n, H * m))
        Phi[0] = np.eye(n)
        for t in range(H):
            Phi[t + 1] = self.A @ Phi[t]
            G[t + 1] = self.A @ G[t]
            G[t + 1][:, t * m:(t + 1) * m] = self.B
        return Phi, G

    def state_sigma(self) -> np.ndarray:
        """(H+1, n) standard deviation of the predicted states, Sigma_{t+1} = A S A^T + s2 I; under
        the vehicle's feedback (``feedback_gain`` K) by A - B K: a disturbance is fed back."""
        A = self.A if self.spec.feedback_gain is None else self.A - self.B @ np.asarray(self.spec.feedback_gain)
        S = np.zeros((self.n, self.n))
        out = np.zeros((self.H + 1, self.n))
        for t in range(self.H):
            S = A @ S @ A.T + self.sigma2 * np.eye(self.n)
            out[t + 1] = np.sqrt(np.clip(np.diag(S), 0.0, None))
        return out

    def _constraints(self) -> LinearConstraints:
        s, n, m, H = self.spec, self.n, self.m, self.H
        nv = self.nv
        u_min = np.tile(s.u_min, H)
        u_max = np.tile(s.u_max, H)
        delta = np.tile(s.delta_max, H)
        rows, rhs, labels, lazy = [], [], [], []
        # Slew limits, the first step measured from the last applied input.
        D = np.eye(nv) - np.eye(nv, k=-m)
        prev = np.concatenate([self.u_prev, np.zeros(nv - m)])
        rows += [D, -D]
        rhs += [delta + prev, delta - prev]
        labels += ["slew"] * (2 * nv)
        lazy += [False] * (2 * nv)
        # State bounds tightened by beta * sigma, only where finite and where some input in
        # the box could reach them (the rest can never bind; dropping them keeps solves small).
        if s.x_min is not None or s.x_max is not None:
            x_min = np.full(n, -np.inf) if s.x_min is None else np.asarray(s.x_min, float)
            x_max = np.full(n, np.inf) if s.x_max is None else np.asarray(s.x_max, float)
            sig = s.beta * self.state_sigma()
            mid, half = 0.5 * (u_min + u_max), 0.5 * (u_max - u_min)
            # All steps at once (a Python loop over H x n rows was most of a large plan's
            # set-up); rows in the order (step, state, upper before lower).
            g = self.G[1:]  # (H, n, nv)
            c = self.Phi[1:] @ self.x0  # (H, n)
            reach = np.abs(g) @ half
            centre = c + g @ mid
            hi = x_max - sig[1:]
            lo = x_min + sig[1:]
            narrow = np.argwhere(lo > hi)
            if narrow.size:
                t, i = narrow[0]
                raise InfeasibleDesign(
                    f"state {i} bounds [{x_min[i]:.4g}, {x_max[i]:.4g}] are narrower "
                    f"than the uncertainty margin beta*sigma = {sig[t + 1, i]:.4g} at step {t + 1}"
                )
            with np.errstate(invalid="ignore"):
                up = np.isfinite(hi) & (centre + reach > hi)
                down = np.isfinite(lo) & (centre - reach < lo)
            t, i, side = np.argwhere(np.stack([up, down], axis=-1)).T
            sign = np.where(side == 0, 1.0, -1.0)
            rows.append(g[t, i] * sign[:, None])
            rhs.append(np.where(side == 0, hi[t, i] - c[t, i], c[t, i] - lo[t, i]))
            labels += [f"x{a}<=max at step {b + 1}" if sd == 0 else f"x{a}>=min at step {b + 1}"
                       for a, b, sd in zip(i, t, side)]
            lazy += [True] * t.size
        if s.trim_return:
            target = np.zeros(n) if s.x_target is None else np.asarray(s.x_target, float)
            tol = np.broadcast_to(np.asarray(
                0.0 if s.trim_return_tol is None else s.trim_return_tol, float), (len(s.trim_return),))
            g, c = self.G[H], self.Phi[H] @ self.x0
            for i, tl in zip(s.trim_return, tol):
                rows += [g[i][None], -g[i][None]]
                rhs += [np.array([target[i] + tl - c[i]]), np.array([c[i] - target[i] + tl])]
                labels += [f"trim return x{i}"] * 2
                lazy += [False] * 2
        A_eq, b_eq = np.zeros((0, nv)), np.zeros(0)
        if s.terminal_input_hold:
            # u_{H-1} = u_{H-2}; with one step the input before is the last applied one.
            A_eq = np.zeros((m, nv))
            A_eq[:, (H - 1) * m:] = np.eye(m)
            if H >= 2:
                A_eq[:, (H - 2) * m:(H - 1) * m] -= np.eye(m)
                b_eq = np.zeros(m)
            else:
                b_eq = self.u_prev.copy()
        return LinearConstraints(
            A_ub=np.vstack(rows), b_ub=np.concatenate(rhs), A_eq=A_eq,
            b_eq=b_eq, lb=u_min, ub=u_max, labels=labels,
            lazy=np.array(lazy, dtype=bool),
        )

    # -- evaluation ---------------------------------------------------------------------------
    def inputs(self, v: np.ndarray) -> np.ndarray:
        """(H, m) plan from the stacked vector."""
        return np.asarray(v, float).reshape(self.H, self.m)

    def states(self, v: np.ndarray) -> np.ndarray:
        """(H+1, n) predicted states x_0..x_H under plan v."""
        return self.Phi @ self.x0 + self.G @ np.asarray(v, float).reshape(-1)

    def z_new(self, v: np.ndarray) -> np.ndarray:
        """(d, H) data columns the plan appends."""
        return self.Z0 + self.E @ np.asarray(v, float).reshape(-1)

    def information(self, v: np.ndarray) -> np.ndarray:
        """W (d x d) = W_past + Zn Zn^T after flying plan v (unscaled by sigma2)."""
        Zn = self.z_new(v)
        return self.W_past + Zn @ Zn.T

    def objective(self, v: np.ndarray) -> float:
        """True ``tr Gamma = sigma2 tr W^-1`` after the plan (inf if W is singular)."""
        return trace_gamma(self.information(v), self.sigma2)

    def lmi_affine(self, Zc: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``W_hat(v) = C + sum_i v_i L[:, :, i]``: the linearisation of W at columns Zc (d, H).

        ``W_hat = W_past + Zc Zn^T + Zn Zc^T - Zc Zc^T`` (eq. 10, without the sigma2 factor),
        which is below ``W`` everywhere because ``Z -> Z Z^T`` is matrix convex.
        """
        K = np.einsum("at,bti->abi", Zc, self.E)
        L = K + K.transpose(1, 0, 2)
        C = self.W_past - Zc @ Zc.T + Zc @ self.Z0.T + self.Z0 @ Zc.T
        return C, L

    def hold_plan(self) -> np.ndarray:
        """Hold the last input (moved into the box at the slew limit): the fallback plan."""
        target = np.clip(self.u_prev, self.spec.u_min, self.spec.u_max)
        return ramp_to(self.u_prev, target, self.spec.delta_max, self.H).reshape(-1)


def trace_gamma(W: np.ndarray, sigma2: float) -> float:
    """``sigma2 tr W^-1`` for symmetric W, or inf when W is not positive definite."""
    try:
        L = np.linalg.cholesky(0.5 * (W + W.T))
    except np.linalg.LinAlgError:
        return float("inf")
    Linv = np.linalg.solve(L, np.eye(W.shape[0]))
    return float(sigma2 * np.sum(Linv**2))


def ramp_to(start: np.ndarray, target: np.ndarray, delta: np.ndarray, steps: int) -> np.ndarray:
    """(steps, m) sequence moving from ``start`` towards ``target`` by at most ``delta`` a step."""
    out = np.empty((steps, start.size))
    u = np.asarray(start, float).copy()
    for t in range(steps):
        u = u + np.clip(target - u, -delta, delta)
        out[t] = u
    return out
