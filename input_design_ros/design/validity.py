"""Where the linear model holds, as a number: the sigma^2 a plan will leave behind.

The planners minimise ``tr Gamma = sigma2 tr W^-1`` with the sigma^2 identified so far, as if
flying the plan could not change it.  It does: on the JSBSim aircraft the one-step residual of
the linear model grows with the square of the excursion from trim (``tools/residuals.py``:
quadratic products of the states remove it), so a plan at the full limits lowers ``tr W^-1``
and raises the re-estimated sigma^2 - on the C172 over epochs by more, so the paper's objective
rose.  An engineer would fly smaller where the model is worse; this module says how much worse.

Model of the residual (normalised coordinates, O(d^3) statistics over every sample so far):

    E |x' - Theta z|^2 = g(z)^T c,   g(z) = [1, z_j^2, z_j^4 (each of the d regressors)],  c >= 0

the squared one-step residual of the *current* fit Theta, summed over states, regressed on the
squares and fourth powers of each scaled deviation (a model error grows the residual with z^2,
a quadratic nonlinearity with z^4; non-negative least squares, so a signal whose excursion never
raised the residual predicts nothing and the prediction grows with the excursion; optionally
the growth terms count only when jointly significant, see :func:`_growth_significant`).  Fitting
r^2 rather than the quadratic terms themselves is deliberate: a regression of x' on every
quadratic monomial (d^2/2 of them) fitted the C172's initial data well and predicted a flown
plan's next states 20-70x worse than the linear model.  For a candidate plan with predicted
columns ``Zn`` (d, H), :meth:`Sigma2Model.predict` gives ``(SSR + sum_t g(z_t)^T c) /
(n (N + H - d))``, the sigma^2 of a refit if the refit absorbed none of the new residual (a
conservative figure: on the C172's first plan it predicted 5.5e-5 where the refit gave 4.8e-5).
The planner then scales its plan towards the quietest feasible plan (:func:`quiet_plan`) and
keeps the amplitude whose ``sigma2_pred tr (W + Zn Zn^T)^-1`` is smallest
(:func:`choose_amplitude`).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from input_design_ros.identification.statistics import SufficientStats, block_weights
from input_design_ros.parameters import default

from .problem import trace_gamma


def n_features(d: int) -> int:
    """Length of g(z) for d regressors: 1, then z_j^2 and z_j^4 for each."""
    return 1 + 2 * d


def features(Z: np.ndarray) -> np.ndarray:
    """g (1 + 2d, k) of columns Z (d, k): a row of ones, z_j^2, z_j^4."""
    Z = np.asarray(Z, float)
    Z2 = Z**2
    return np.vstack([np.ones((1, Z.shape[1])), Z2, Z2**2])


@dataclass
class QuadraticStats:
    """Statistics for regressing the squared one-step residual on g(z), for whatever linear
    model is current: ``T[j] = sum_k g_j(z_k) w_k w_k^T`` with ``w = [x'; z]`` and
    ``G = sum g g^T``; the same forgetting as the linear statistics they ride along with."""

    n: int
    m: int
    forgetting: float = 1.0
    T: np.ndarray = field(default=None)  # type: ignore[assignment]
    G: np.ndarray = field(default=None)  # type: ignore[assignment]
    count: float = 0.0

    def __post_init__(self) -> None:
        d = self.n + self.m
        p = n_features(d)
        if self.T is None:
            self.T = np.zeros((p, self.n + d, self.n + d))
            self.G = np.zeros((p, p))

    def add_block(self, X: np.ndarray, U: np.ndarray, Xn: np.ndarray) -> None:
        """k samples, normalised coordinates: X (n, k), U (m, k), Xn (n, k), oldest first."""
        Z = np.vstack([X, U])
        F = features(Z)
        Wk = np.vstack([Xn, Z])
        w, decay = block_weights(self.forgetting, F.shape[1])
        if decay != 1.0:
            self.T *= decay
            self.G *= decay
        self.count = self.count * decay + float(w.sum())
        Fw = F * w
        self.G += Fw @ F.T
        self.T += np.einsum("jk,ak,bk->jab", Fw, Wk, Wk, optimize=True)

    def copy(self) -> QuadraticStats:
        return QuadraticStats(self.n, self.m, self.forgetting, self.T.copy(), self.G.copy(), self.count)

    def model(self, linear: SufficientStats, significance: float = 0.0) -> Sigma2Model | None:
        """The sigma^2 predictor for the current least-squares fit of ``linear`` (the same
        samples); None while there are too few samples or the fit is undefined.
        ``significance`` > 0: the growth terms count only if jointly significant at that level
        (below)."""
        from scipy.optimize import nnls

        p = self.G.shape[0]
        if self.count <= p + 1 or linear.count <= linear.d:
            return None
        try:
            fit = linear.fit()
        except ValueError:
            return None
        M = np.hstack([np.eye(self.n), -fit.theta])
        b = np.einsum("ia,jab,ib->j", M, self.T, M, optimize=True)  # sum_k g_j(z_k) |r_k|^2
        # min |r^2 - g^T c|^2 over c >= 0 from the normal equations: G = L L^T
        reg = 1e-12 * max(float(np.trace(self.G)), 1e-300)
        try:
            L = np.linalg.cholesky(self.G + reg * np.eye(p))
        except np.linalg.LinAlgError:
            return None
        coef, _ = nnls(L.T, np.linalg.solve(L, b))
        if significance > 0 and not _growth_significant(coef, self.G, self.T[0], M, self.count, reg,
                                                        significance):
            coef = np.zeros(p)
            coef[0] = max(b[0] / self.G[0, 0], 0.0)  # the mean squared residual, no growth
        ssr = fit.sigma2 * self.n * (linear.count - linear.d)
        return Sigma2Model(coef, ssr, float(linear.count), self.n, linear.d)


def _growth_significant(coef, G, T0, M, count, reg, level) -> bool:
    """Whether the growth terms ``coef[1:]`` are jointly significant at ``level``: with Gaussian
    residuals of second moment S, Var |r|^2 = 2 tr S^2, so Cov(c) ~ 2 tr S^2 G^-1, and their Wald
    statistic must clear chi^2 (2d dof).  NNLS estimates of terms that are truly 0 are >= 0, so
    without this a linear plant always "grows" a little and its plans shrink for nothing."""
    from scipy.stats import chi2

    p = G.shape[0]
    S = M @ T0 @ M.T / count
    cov = 2.0 * float(np.sum(S * S)) * np.linalg.inv(G + reg * np.eye(p))
    cg = coef[1:]
    try:
        wald = float(cg @ np.linalg.solve(cov[1:, 1:], cg))
    except np.linalg.LinAlgError:
        return False
    return wald > chi2.ppf(1.0 - level, p - 1)


@dataclass(frozen=True)
class Sigma2Model:
    """Predicts the sigma^2 after appending plan columns (see the module text): ``coef`` (p,)
    of the squared one-step residual (summed over states) on g(z); ``ssr`` the current fit's
    residual sum of squares over ``count`` samples of n states and d regressors."""

    coef: np.ndarray
    ssr: float
    count: float
    n: int
    d: int
    # build-up: (2, n) lowest and highest state seen (normalised); a plan whose predicted states
    # go further from trim than ``buildup`` x the furthest seen is not trusted (0: off)
    seen: np.ndarray | None = None
    buildup: float = 0.0

    def trusted(self, X: np.ndarray, ref: np.ndarray) -> bool:
        """Whether predicted states X (H, n) stay within the build-up bound about ref (n,)."""
        if not self.buildup or self.seen is None:
            return True
        far = np.maximum(np.abs(self.seen[0] - ref), np.abs(self.seen[1] - ref))
        return bool(np.all(np.max(np.abs(X - ref), axis=0) <= self.buildup * far + 1e-12))

    def residual_energy(self, Zn: np.ndarray) -> np.ndarray:
        """(H,) expected squared one-step residual, summed over states, at columns Zn (d, H)."""
        return self.coef @ features(Zn)

    def predict(self, Zn: np.ndarray) -> float:
        """Expected sigma^2 of the data so far plus columns Zn (d, H) under today's model."""
        Zn = np.asarray(Zn, float)
        H = Zn.shape[1]
        dof = self.n * (self.count + H - self.d)
        ssr = self.ssr + float(np.sum(self.residual_energy(Zn)))
        return max(ssr, 0.0) / dof if dof > 0 else float("inf")

    def gradient(self, Zn: np.ndarray) -> np.ndarray:
        """(d, H) derivative of :meth:`predict` with respect to the columns Zn (d, H), where the
        residual sum is positive (the clamp at 0 is flat)."""
        Zn = np.asarray(Zn, float)
        dof = self.n * (self.count + Zn.shape[1] - self.d)
        if dof <= 0:
            return np.zeros_like(Zn)
        c2, c4 = self.coef[1:1 + self.d, None], self.coef[1 + self.d:, None]
        return (2.0 * c2 * Zn + 4.0 * c4 * Zn**3) / dof

    def after(self, Z: np.ndarray) -> Sigma2Model:
        """This predictor once the columns Z (d, k) have arrived with the residual it expects for
        them: the samples of the epoch in flight, which a plan launched before they arrive builds
        on (its information counts them, so its sigma^2 does too).  ``after(Za).predict(Zp)`` is
        ``predict([Za Zp])``."""
        Z = np.asarray(Z, float)
        return dataclasses.replace(self, ssr=self.ssr + float(np.sum(self.residual_energy(Z))),
                                   count=self.count + Z.shape[1])

    def current(self) -> float:
        """sigma^2 of the linear fit of the data so far (no plan): the identified one."""
        return self.predict(np.zeros((self.d, 0)))


def predicted(problem, v: np.ndarray, model: Sigma2Model | None) -> tuple[float, float]:
    """(tr Gamma, sigma^2) predicted after flying plan v (H*m,) of ``problem`` (a
    :class:`~input_design_ros.design.problem.DesignProblem`): the sigma^2 the model predicts for
    the plan's columns, or the identified sigma^2 without a model."""
    s2 = problem.sigma2 if model is None else model.predict(problem.z_new(v))
    return trace_gamma(problem.information(v), s2), s2


AMPLITUDES = tuple(default("validity_amplitudes"))


@dataclass(frozen=True)
class AmplitudeChoice:
    """The amplitude kept: ``alpha`` the mean of ``per_input`` (m,) (1 = the planner's plan, 0 =
    the quiet plan), the plan ``v`` (H*m,), its predicted ``sigma2`` and predicted ``tr Gamma``
    with it; ``table`` holds (alpha, sigma2, tr Gamma) for every feasible common amplitude."""

    alpha: float
    v: np.ndarray
    sigma2: float
    trace_gamma: float
    table: tuple[tuple[float, float, float], ...]
    per_input: np.ndarray | None = None


QUIET_STATE_STEPS = 10  # predicted states the quiet plan keeps near trim: every H/10-th step


def quiet_plan(problem) -> np.ndarray:
    """The feasible plan (H*m,) that flies closest to trim: least ``sum_t |x_t - x_trim|_1 +
    |u_t - u_trim|_1`` (normalised units; the states at :data:`QUIET_STATE_STEPS` evenly spaced
    steps, which keeps the LP small) under every constraint of ``problem``, by one sparse LP;
    holding the last input when the LP fails (e.g. no feasible plan)."""
    import scipy.sparse as sp
    from scipy.optimize import linprog

    H, n, nv = problem.H, problem.n, problem.nv
    cons, spec = problem.constraints, problem.spec
    x_ref = np.zeros(n) if spec.x_target is None else np.asarray(spec.x_target, float)
    u_ref = np.clip(problem.u_prev if spec.u_target is None else spec.u_target, spec.u_min, spec.u_max)
    steps = np.unique(np.linspace(1, H, min(H, QUIET_STATE_STEPS)).round().astype(int))
    G = problem.G[steps].reshape(-1, nv)
    c = (problem.Phi[steps] @ problem.x0).reshape(-1) - np.tile(x_ref, steps.size)
    ns = G.shape[0]
    I_s, I_v = sp.identity(ns, format="csr"), sp.identity(nv, format="csr")
    A_ub = sp.bmat([
        [G, -I_s, None], [-G, -I_s, None],  # |x_t - x_ref| <= s
        [I_v, None, -I_v], [-I_v, None, -I_v],  # |u_t - u_ref| <= t
        [sp.csr_matrix(cons.A_ub), sp.csr_matrix((cons.A_ub.shape[0], ns)), sp.csr_matrix((cons.A_ub.shape[0], nv))],
    ], format="csr")
    u_rep = np.tile(u_ref, H)
    b_ub = np.concatenate([-c, c, u_rep, -u_rep, cons.b_ub])
    A_eq = sp.hstack([cons.A_eq, sp.csr_matrix((cons.A_eq.shape[0], ns + nv))], format="csr") \
        if cons.b_eq.size else None
    bounds = np.column_stack([np.concatenate([cons.lb, np.zeros(ns + nv)]),
                              np.concatenate([cons.ub, np.full(ns + nv, np.inf)])])
    cost = np.concatenate([np.zeros(nv), np.ones(ns), np.ones(nv)])
    try:
        res = linprog(cost, A_ub=A_ub, b_ub=b_ub, A_eq=A_eq, b_eq=cons.b_eq if A_eq is not None else None,
                      bounds=bounds, method="highs")
    except ValueError:
        res = None
    if res is None or res.status != 0:
        return problem.hold_plan()
    return np.clip(res.x[:nv], cons.lb, cons.ub)


def choose_amplitude(problem, v: np.ndarray, model: Sigma2Model, amplitudes=AMPLITUDES,
                     tol: float = 1e-6, per_input: bool = True) -> AmplitudeChoice:
    """Scale the plan ``v`` of ``problem`` (a :class:`~input_design_ros.design.problem.DesignProblem`)
    towards the quiet plan (:func:`quiet_plan`) by each of ``amplitudes`` and keep the one
    whose predicted ``sigma2 tr W^-1`` is smallest; then (``per_input``) try each input's own
    amplitude from the same list, coordinate by coordinate, keeping what lowers it (the
    nonlinearity sits in some states, driven by some inputs: a rudder that excites sideslip
    may need scaling where the elevator does not).

    ``v_a = q + a (v - q)`` (per input) is a convex combination of two plans, so its inputs stay in the box
    and within the slew limits, and its predicted states within their bounds, whenever both
    plans do; each candidate is checked against every constraint anyway and ``v`` itself is always
    a candidate, so the choice is never less feasible than the planner's plan."""

    v = np.asarray(v, float).reshape(-1)
    quiet = quiet_plan(problem)
    m = problem.m
    grid = sorted({1.0, *(float(x) for x in amplitudes)}, reverse=True)

    ref = np.zeros(problem.n) if problem.spec.x_target is None else np.asarray(problem.spec.x_target, float)

    def score(alpha, untrusted_ok=False):
        va = quiet + np.tile(alpha, problem.H) * (v - quiet)
        if np.all(alpha == 1.0):
            va = v
        elif problem.constraints.violation(va) > tol:
            return None
        if not (untrusted_ok or np.all(alpha == 0.0) or model.trusted(problem.states(va)[1:], ref)):
            return None
        s2 = model.predict(problem.z_new(va))
        return va, s2, trace_gamma(problem.information(va), s2)

    rows, best = [], None
    for a in grid:  # one amplitude for every input
        alpha = np.full(m, a)
        got = score(alpha)
        if got is None:
            continue
        rows.append((a, got[1], got[2]))
        if best is None or got[2] < best[3]:
            best = (alpha, *got)
    if best is None:  # neither the quiet plan nor any trusted amplitude: the plan as optimised
        best = (np.ones(m), *score(np.ones(m), untrusted_ok=True))
    if per_input and m > 1:  # then each input's own, coordinate by coordinate
        for _ in range(2):
            improved = False
            for j in range(m):
                for a in grid:
                    if a == best[0][j]:
                        continue
                    alpha = best[0].copy()
                    alpha[j] = a
                    got = score(alpha)
                    if got is not None and got[2] < best[3] * (1 - 1e-9):
                        best, improved = (alpha, *got), True
            if not improved:
                break
    return AmplitudeChoice(float(np.mean(best[0])), best[1], best[2], best[3], tuple(rows), best[0])
