"""Fuzz the planners: random planning problems, every method, invariants checked on every call.

Each draw is a random (often hostile) planning problem: sizes n 1-20, m 1-6, H 1-150; input
boxes absolute or relative to a trim, narrow, inverted in one input, pinned inputs
(``delta_max`` 0), a last input outside the box; state boxes that the last state already
violates; trim return with tight (or zero) tolerances and a terminal hold; near-singular and
rank-deficient data (fewer samples than regressors, repeated input columns); NaN/inf in the data
or the settings; huge and tiny signal scales; deadlines from none to shorter than one
iteration.  The method cycles through every planner and baseline, the SDP solver through both.

Invariants (``check``), each a failure if broken:

- ``plan_inputs`` returns (never raises), with u (H, m) finite;
- every command within its box and slew limit, the first step measured from the last input
  (where the last input lies outside the box, moving in at the slew limit is what is allowed);
- ``feasible`` only when the predicted trajectory, recomputed here from A, B and the scaling,
  keeps the state bounds tightened by beta * sigma (sigma propagated here too), the trim return
  and the terminal hold; a planner's ``optimal``/``max_iters`` plan is feasible;
- the status is one of the named statuses; a call with a deadline returns within
  ``--margin`` seconds after it (the run reports the distribution of the overshoot).

It also counts how often ``_finalise``'s limiter changed a planner's plan by more than 1e-6
(relative to the box; expected never: the solvers meet their rows to ~1e-7).

Usage:  .venv/bin/python bench/fuzz_design.py --n 10000 [--seed 0] [--margin 0.25] > fuzz.json
Prints one JSON object: counts per method and status, failures (with the draw's seed so each
can be replayed with ``--replay SEED``), overshoot quantiles, limiter counts.
"""

from __future__ import annotations

import argparse
import dataclasses
import time
import traceback
import warnings
from collections import Counter, defaultdict

import numpy as np

try:  # as a script: bench/_util puts the checkout on sys.path
    import _util  # noqa: F401
except ImportError:  # imported from the tests, which have the package already
    pass

from input_design_ros.design.planner import (  # noqa: E402
    METHODS,
    PLANNERS,
    PlanSettings,
    plan_inputs,
    warm_up,
)
from input_design_ros.design.status import (  # noqa: E402
    DEADLINE,
    INFEASIBLE,
    INVALID,
    MAX_ITERS,
    OPTIMAL,
    SOLVER_ERROR,
)
from input_design_ros.identification.least_squares import LeastSquaresFit  # noqa: E402
from input_design_ros.identification.scaling import Scaling  # noqa: E402

STATUSES = (OPTIMAL, MAX_ITERS, DEADLINE, INFEASIBLE, SOLVER_ERROR, INVALID)
TOL = 1e-9  # relative tolerance on limits (data units)
STATE_TOL = 1e-6  # relative tolerance on the state bounds of a plan claimed feasible
LIMITER_TOL = 1e-6


@dataclasses.dataclass
class Draw:
    seed: int
    method: str
    fit: LeastSquaresFit
    W_past: np.ndarray
    scaling: Scaling
    x0: np.ndarray
    u_prev: np.ndarray
    settings: PlanSettings
    tags: list


def _logu(rng, lo, hi, size=None):
    return np.exp(rng.uniform(np.log(lo), np.log(hi), size))


def draw(seed: int, method: str | None = None) -> Draw:
    """One random planning problem (see the module docstring), reproducible from ``seed``."""
    rng = np.random.default_rng(seed)
    tags = []
    n, m, H = int(rng.integers(1, 21)), int(rng.integers(1, 7)), int(rng.integers(1, 151))
    if method is None:
        method = METHODS[seed % len(METHODS)]
    M = rng.standard_normal((n, n))
    A = rng.uniform(0.2, 1.05) * M / max(np.max(np.abs(np.linalg.eigvals(M))), 1e-12)
    B = rng.standard_normal((n, m)) * _logu(rng, 1e-3, 3.0)
    d = n + m
    # Data: the normalised Z Z^T of k samples; rank-deficient when k < d or inputs repeat.
    k = int(rng.integers(1, 2 * d)) if rng.random() < 0.2 else int(rng.integers(2 * d, 40 * d))
    if k < d:
        tags.append("rank_deficient")
    Z = rng.standard_normal((d, k))
    if m > 1 and rng.random() < 0.15:
        Z[n + 1] = Z[n]
        tags.append("repeated_input")
    if rng.random() < 0.1:
        Z[: n] *= 1e-6
        tags.append("near_singular")
    W_past = Z @ Z.T
    sigma2 = float(_logu(rng, 1e-10, 1.0))
    # Huge and tiny scales: the planner gets data units, the model lives in normalised ones.
    xs = _logu(rng, 1e-4, 1e4, n) if rng.random() < 0.3 else _logu(rng, 0.1, 10.0, n)
    us = _logu(rng, 1e-4, 1e4, m) if rng.random() < 0.3 else _logu(rng, 0.1, 10.0, m)
    if xs.max() / xs.min() > 1e4 or us.max() / us.min() > 1e4:
        tags.append("wide_scales")
    scaling = Scaling(rng.normal(0, 1, n) * xs, xs, rng.normal(0, 1, m) * us, us)
    gamma = sigma2 * np.linalg.pinv(W_past)
    fit = LeastSquaresFit(A, B, sigma2, gamma, float(k))
    x0 = scaling.x_offset + xs * rng.normal(0, 1, n)
    # Inputs: box about the trim (relative) or absolute, possibly narrow / inverted / pinned.
    trim = scaling.u_offset.copy()
    half = us * rng.uniform(0.05, 1.0, m)
    relative = rng.random() < 0.3
    centre = np.zeros(m) if relative else trim
    lo, hi = centre - half, centre + half
    if relative:
        tags.append("relative_box")
    if rng.random() < 0.1:
        j = int(rng.integers(m))
        lo[j] = hi[j] - us[j] * 1e-7
        tags.append("narrow_box")
    if rng.random() < 0.05:
        j = int(rng.integers(m))
        lo[j], hi[j] = hi[j], lo[j]
        tags.append("inverted_box")
    delta = (hi - lo) * rng.uniform(0.02, 1.0, m)
    delta = np.abs(delta)
    if rng.random() < 0.1:
        delta[int(rng.integers(m))] = 0.0
        tags.append("pinned")
    if rng.random() < 0.05:
        delta *= 1e-6
        tags.append("tiny_slew")
    u_prev = trim + rng.uniform(-1, 1, m) * half
    if rng.random() < 0.1:
        u_prev = u_prev + np.sign(rng.standard_normal(m)) * half * rng.uniform(1.0, 4.0, m)
        tags.append("u_prev_outside")
    # States: bounds around the start, sometimes ones the last state already breaks.
    x_min = x_max = None
    if rng.random() < 0.6:
        span = xs * _logu(rng, 0.5, 20.0, n)
        x_min, x_max = x0 - span, x0 + span
        free = rng.random(n) < 0.4
        x_min[free], x_max[free] = -np.inf, np.inf
        tags.append("state_box")
        if rng.random() < 0.2:
            i = int(rng.integers(n))
            x_max[i] = x0[i] - 0.1 * xs[i]
            x_min[i] = min(x_min[i], x_max[i] - xs[i])
            tags.append("x0_violates")
    trim_return, trim_tol = (), 0.0
    if rng.random() < 0.2:
        trim_return = tuple(int(i) for i in rng.choice(n, size=int(rng.integers(1, min(n, 3) + 1)),
                                                         replace=False))
        trim_tol = xs[list(trim_return)] * rng.choice([0.0, 1e-6, 1e-3, 0.5])
        tags.append("trim_return")
    hold = bool(rng.random() < 0.15)
    if hold:
        tags.append("terminal_hold")
    deadline = None
    r = rng.random()
    if r < 0.25:
        deadline = float(rng.uniform(0.0, 0.003))
        tags.append("deadline_tiny")
    elif r < 0.6 or n * m * H > 1500:
        deadline = float(_logu(rng, 0.01, 0.5))
        tags.append("deadline")
    settings = PlanSettings(
        horizon_steps=H, u_min=lo, u_max=hi, delta_max=delta, dt=0.1, u_trim=trim,
        u_bounds_relative=relative, x_min=x_min, x_max=x_max, x_trim=scaling.x_offset.copy(),
        beta=float(rng.choice([0.0, 1.0, 1.96])), trim_return=trim_return, trim_return_tol=trim_tol,
        terminal_input_hold=hold, seed=int(seed % 1000), deadline_s=deadline,
        sdp_solver="clarabel" if rng.random() < 0.15 else "ipm",
        sdp_init=str(rng.choice(["fw", "best", "sinusoid"])),
    )
    if rng.random() < 0.06:  # NaN/inf somewhere in the data or the settings
        where = str(rng.choice(["x0", "u_prev", "W_past", "A", "sigma2", "x_max", "u_min",
                                "delta_max", "trim_tol"]))
        bad = float(rng.choice([np.nan, np.inf, -np.inf]))
        tags.append(f"nonfinite_{where}")
        if where == "x0":
            x0 = x0.copy()
            x0[0] = bad
        elif where == "u_prev":
            u_prev = u_prev.copy()
            u_prev[0] = bad
        elif where == "W_past":
            W_past = W_past.copy()
            W_past[0, 0] = bad
        elif where == "A":
            A = A.copy()
            A[0, 0] = bad
            fit = dataclasses.replace(fit, A=A)
        elif where == "sigma2":
            fit = dataclasses.replace(fit, sigma2=bad)
        elif where == "x_max":
            x_max = np.full(n, np.inf) if x_max is None else x_max.copy()
            x_max[0] = np.nan
            settings = dataclasses.replace(settings, x_max=x_max)
        elif where == "u_min":
            lo = lo.copy()
            lo[0] = bad
            settings = dataclasses.replace(settings, u_min=lo)
        elif where == "delta_max":
            delta = delta.copy()
            delta[0] = bad
            settings = dataclasses.replace(settings, delta_max=delta)
        elif where == "trim_tol":
            settings = dataclasses.replace(settings, trim_return=(0,), trim_return_tol=np.array([np.nan]))
    return Draw(seed, method, fit, W_past, scaling, x0, u_prev, settings, tags)


def warm() -> None:
    """What a planner node does before it streams (imports, solver start-up): deadlines are
    about replans, not about a process's first call."""
    for method in METHODS:
        warm_up(method)


def run(dr: Draw):
    """(plan, elapsed s, error text) for one draw."""
    t0 = time.perf_counter()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            plan = plan_inputs(dr.method, dr.fit, dr.W_past, dr.scaling, dr.x0, dr.u_prev, dr.settings)
        return plan, time.perf_counter() - t0, ""
    except Exception as exc:  # noqa: BLE001  (the invariant is that nothing escapes)
        return None, time.perf_counter() - t0, "".join(traceback.format_exception(exc)[-4:])


def _finite(*arrays) -> bool:
    return all(a is None or np.all(np.isfinite(np.asarray(a, float))) for a in arrays)


def check(dr: Draw, plan, elapsed: float, error: str, margin: float) -> list[str]:
    """The invariants of the module docstring; returns what broke (empty: all hold)."""
    if plan is None:
        return [f"raised: {error}"]
    s, out = dr.settings, []
    H, m = s.horizon_steps, dr.fit.m
    u = np.asarray(plan.u, float)
    if u.shape != (H, m) or not np.all(np.isfinite(u)):
        return [f"u has shape {u.shape} or non-finite values"]
    if plan.status not in STATUSES:
        out.append(f"unknown status {plan.status!r}")
    lo, hi = s.input_box()
    delta = np.asarray(s.delta_max, float)
    prev = np.asarray(dr.u_prev, float)
    limits_ok = _finite(lo, hi, delta, prev) and np.all(delta >= 0)
    if limits_ok:
        scale = 1.0 + np.abs(lo) + np.abs(hi) + np.abs(prev)
        steps = np.abs(np.diff(np.vstack([prev, u]), axis=0))
        if np.any(steps > delta + TOL * scale):
            out.append(f"slew limit broken by {np.max(steps - delta):.3g}")
        # The box, or moving into it at the slew limit from a last input outside it (for an
        # inverted box, u_min > u_max, holding the last input is the only safe command).
        reach = delta * np.arange(1, H + 1)[:, None]
        inverted = lo > hi
        allow_hi = np.where(inverted, prev, np.maximum(hi, prev - reach))
        allow_lo = np.where(inverted, prev, np.minimum(lo, prev + reach))
        if np.any(u > allow_hi + TOL * scale) or np.any(u < allow_lo - TOL * scale):
            out.append("input box broken")
    if plan.feasible:
        out += _check_feasible(dr, plan, u)
    if plan.method in PLANNERS and plan.status in (OPTIMAL, MAX_ITERS) and not plan.feasible:
        out.append(f"{plan.method} says {plan.status} but its plan is not feasible: {plan.message}")
    if s.deadline_s is not None and elapsed > s.deadline_s + margin:
        out.append(f"returned {elapsed - s.deadline_s:.3f} s after its deadline of {s.deadline_s:.3f} s")
    return out


def _check_feasible(dr: Draw, plan, u) -> list[str]:
    """Recompute the trajectory and the uncertainty margin here and test every bound."""
    s, sc, fit = dr.settings, dr.scaling, dr.fit
    if not _finite(fit.A, fit.B, dr.x0, fit.sigma2, dr.W_past):
        return ["feasible claimed on non-finite data"]
    A, B, n = fit.A, fit.B, fit.n
    x = [(np.asarray(dr.x0, float) - sc.x_offset) / sc.x_scale]
    un = (u - sc.u_offset) / sc.u_scale
    for t in range(s.horizon_steps):
        x.append(A @ x[-1] + B @ un[t])
    xd = np.array(x) * sc.x_scale + sc.x_offset
    ref = 1.0 + np.abs(xd)
    if not np.allclose(plan.x, xd, rtol=1e-6, atol=1e-6 * float(np.max(ref))):
        return ["plan.x is not the model's prediction"]
    sigma2 = max(fit.sigma2, 1e-12)
    S = np.zeros((n, n))
    margin = np.zeros((s.horizon_steps + 1, n))
    for t in range(s.horizon_steps):
        S = A @ S @ A.T + sigma2 * np.eye(n)
        margin[t + 1] = s.beta * np.sqrt(np.clip(np.diag(S), 0, None)) * sc.x_scale
    out = []
    tol = STATE_TOL * (1.0 + np.abs(xd[1:]) + margin[1:])
    if s.x_max is not None:
        bad = xd[1:] > np.asarray(s.x_max, float) - margin[1:] + tol
        if np.any(bad):
            out.append("feasible, but a state breaks x_max - beta*sigma")
    if s.x_min is not None:
        bad = xd[1:] < np.asarray(s.x_min, float) + margin[1:] - tol
        if np.any(bad):
            out.append("feasible, but a state breaks x_min + beta*sigma")
    if s.trim_return:
        idx = list(s.trim_return)
        target = np.zeros(n) if s.x_trim is None else np.asarray(s.x_trim, float)
        tl = np.broadcast_to(np.asarray(s.trim_return_tol, float), (len(idx),))
        err = np.abs(xd[-1, idx] - target[idx])
        if np.any(err > tl + STATE_TOL * (1.0 + np.abs(target[idx]) + sc.x_scale[idx])):
            out.append("feasible, but the trim return misses its tolerance")
    if s.terminal_input_hold:
        before = u[-2] if s.horizon_steps >= 2 else np.asarray(dr.u_prev, float)
        if np.any(np.abs(u[-1] - before) > STATE_TOL * (1.0 + np.abs(before))):
            out.append("feasible, but the terminal input is not held")
    return out


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", type=int, default=1000, help="number of draws")
    ap.add_argument("--seed", type=int, default=0, help="first draw's seed (draw i uses seed + i)")
    ap.add_argument("--margin", type=float, default=0.25,
                    help="allowed return after the deadline [s] before a call counts as a failure")
    ap.add_argument("--replay", type=int, default=None, help="run one draw by its seed, print details")
    args = ap.parse_args(argv)
    warm()
    if args.replay is not None:
        dr = draw(args.replay)
        plan, el, err = run(dr)
        print({"method": dr.method, "tags": dr.tags, "status": getattr(plan, "status", None),
               "message": getattr(plan, "message", None), "elapsed_s": el, "error": err,
               "failures": check(dr, plan, el, err, args.margin)})
        return {}
    from _util import emit, log, machine

    t_start = time.perf_counter()
    counts = defaultdict(Counter)
    tags = Counter()
    failures, overshoot, limiter, limiter_seeds = [], [], Counter(), []
    for i in range(args.n):
        seed = args.seed + i
        dr = draw(seed)
        plan, el, err = run(dr)
        bad = check(dr, plan, el, err, args.margin)
        counts[dr.method][plan.status if plan is not None else "raised"] += 1
        tags.update(dr.tags)
        if dr.settings.deadline_s is not None:
            overshoot.append(el - dr.settings.deadline_s)
        if plan is not None and dr.method in PLANNERS and plan.status in (OPTIMAL, MAX_ITERS, DEADLINE):
            lo, hi = dr.settings.input_box()
            big = plan.limiter_change > LIMITER_TOL * (1.0 + float(np.max(np.abs(hi - lo))))
            limiter["changed_beyond_tol" if big else "unchanged"] += 1
            if big:
                limiter_seeds.append(seed)
                log(f"LIMITER seed {seed} {dr.method} {plan.status} {dr.tags}: {plan.limiter_change:.3g}")
        if bad:
            failures.append({"seed": seed, "method": dr.method, "tags": dr.tags, "failures": bad})
            log(f"FAIL seed {seed} {dr.method} {dr.tags}: {bad[0][:200]}")
        if (i + 1) % 250 == 0:
            log(f"{i + 1}/{args.n} draws, {len(failures)} failures, {time.perf_counter() - t_start:.0f} s")
    ov = np.array(overshoot) if overshoot else np.zeros(1)
    out = {
        "bench": "fuzz_design", "machine": machine(), "draws": args.n, "first_seed": args.seed,
        "margin_s": args.margin, "total_s": time.perf_counter() - t_start,
        "counts": {k: dict(v) for k, v in sorted(counts.items())},
        "status_totals": dict(sum(counts.values(), Counter())),
        "tags": dict(tags), "failures": failures[:200], "failure_count": len(failures),
        "deadline_calls": len(overshoot),
        "overshoot_s": {q: float(np.quantile(ov, float(q))) for q in ("0.5", "0.9", "0.99", "0.999", "1.0")},
        "limiter": dict(limiter), "limiter_seeds": limiter_seeds,
    }
    emit(out)
    return out


if __name__ == "__main__":
    main()
