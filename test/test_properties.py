"""Property-based tests (hypothesis) of the invariants a user relies on, over random problems.

Every plan stays within its box and slew limit from the last applied input; the linearised
information W_hat is below the true W; online statistics equal a batch weighted least-squares
fit computed independently; scalings round-trip.  Only public API: design/ internals change.
Example counts are kept small (CI cost), deadline=None (the machine is shared and noisy).
"""

from __future__ import annotations

import dataclasses
import re

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from input_design_ros.design import baselines
from input_design_ros.design.planner import PlanSettings, build_problem, plan_inputs
from input_design_ros.identification import Scaling, SufficientStats, fit_least_squares
from input_design_ros.validity import QuadraticStats

# derandomize: the same examples on every run (CI must not flake on a new draw); database=None:
# nothing written into the tree.  Raise max_examples locally to search harder.
_COMMON = dict(deadline=None, derandomize=True, database=None, suppress_health_check=[HealthCheck.too_slow])
FAST = settings(max_examples=25, **_COMMON)
PLANS = settings(max_examples=20, **_COMMON)
seeds = st.integers(0, 2**31 - 1)
TOL = 1e-9


def _limits(rng, m):
    """A random box (not always containing 0), slew limit and last input, data units."""
    centre = rng.uniform(-2.0, 2.0, m)
    half = rng.uniform(0.05, 2.0, m)
    lo, hi = centre - half, centre + half
    d = rng.uniform(0.02, 1.0, m) * (hi - lo)
    # The last input: inside the box, or outside it but within one slew step.
    u_prev = rng.uniform(lo - 0.9 * d, hi + 0.9 * d)
    return lo, hi, d, u_prev


def _assert_within(u, u_prev, lo, hi, d):
    assert np.isfinite(u).all()
    assert (u >= lo - TOL).all() and (u <= hi + TOL).all(), (u.min(axis=0) - lo, hi - u.max(axis=0))
    steps = np.abs(np.diff(np.vstack([u_prev[None, :], u]), axis=0))
    assert (steps <= d + TOL).all(), steps.max(axis=0) - d


@FAST
@given(seed=seeds, m=st.integers(1, 3), H=st.integers(2, 40), p_hold=st.floats(0.0, 0.95))
def test_random_markov_within_box_and_slew(seed, m, H, p_hold):
    rng = np.random.default_rng(seed)
    lo, hi, d, u_prev = _limits(rng, m)
    u = baselines.random_markov(H, m, d, u_prev, lo, hi, seed, p_hold=p_hold)
    assert u.shape == (H, m)
    _assert_within(u, u_prev, lo, hi, d)


@FAST
@given(seed=seeds, m=st.integers(1, 3), H=st.integers(2, 60), clock=st.integers(1, 5))
def test_prbs_within_box_and_slew(seed, m, H, clock):
    rng = np.random.default_rng(seed)
    lo, hi, d, u_prev = _limits(rng, m)
    u = baselines.prbs(H, m, 0.05, d, u_prev, lo, hi, seed, clock_steps=clock)
    assert u.shape == (H, m)
    _assert_within(u, u_prev, lo, hi, d)


@FAST
@given(seed=seeds, m=st.integers(1, 3), H=st.integers(12, 80))
def test_multisine_within_box_and_slew(seed, m, H):
    rng = np.random.default_rng(seed)
    lo, hi, d, u_prev = _limits(rng, m)
    dt = 0.05
    res = baselines.orthogonal_multisine(H, dt, m, 0.5 * (hi - lo), 1.0 / (H * dt), 0.8 * 0.5 / dt, d,
                                         u_prev, lo, hi, seed, n_starts=1, phase_iters=5)
    assert res.u.shape == (H, m)
    _assert_within(res.u, u_prev, lo, hi, d)


@FAST
@given(seed=seeds, m=st.integers(1, 3), H=st.integers(1, 30))
def test_ramp_feasible_output_within_limits_for_any_raw_signal(seed, m, H):
    """Whatever a solver hands over (here: wild raw values), the limiter's output is feasible."""
    rng = np.random.default_rng(seed)
    lo, hi, d, u_prev = _limits(rng, m)
    raw = rng.normal(0.0, 5.0, (H, m))
    _assert_within(baselines.ramp_feasible(raw, u_prev, lo, hi, d), u_prev, lo, hi, d)


def _model(rng, n, m, k=80, sigma=0.05):
    A = rng.normal(size=(n, n))
    A *= rng.uniform(0.3, 0.97) / max(np.max(np.abs(np.linalg.eigvals(A))), 1e-9)
    B = rng.normal(size=(n, m))
    X = np.zeros((n, k + 1))
    U = rng.normal(size=(m, k))
    for t in range(k):
        X[:, t + 1] = A @ X[:, t] + B @ U[:, t] + sigma * rng.normal(size=n)
    return X, U


def _plan_case(seed, n, m, H):
    rng = np.random.default_rng(seed)
    X, U = _model(rng, n, m)
    scaling = Scaling.from_data(X, U)
    fit = fit_least_squares(scaling.x(X), scaling.u(U))
    Z = np.vstack([scaling.x(X[:, :-1]), scaling.u(U)])
    lo, hi, d, u_prev = _limits(rng, m)
    s = PlanSettings(horizon_steps=H, u_min=lo, u_max=hi, delta_max=d, dt=0.05, seed=seed % 1000)
    return fit, Z @ Z.T, scaling, X[:, -1], u_prev, s


@PLANS
@given(seed=seeds, n=st.integers(1, 3), m=st.integers(1, 2), H=st.integers(2, 10),
       method=st.sampled_from(["sdp", "lp", "fw", "random", "prbs", "multisine"]))
def test_every_plan_within_box_and_slew_from_last_input(seed, n, m, H, method):
    fit, W, scaling, x0, u_prev, s = _plan_case(seed, n, m, H)
    lo, hi = s.input_box()
    if method == "multisine" and H < 2 * m + 1:
        # Too few harmonics below Nyquist for distinct frequencies per input (the default band
        # is empty at H = 2): a configuration error, said in the status; the plan is the safe hold.
        plan = plan_inputs(method, fit, W, scaling, x0, u_prev, s)
        assert plan.status == "invalid" and re.search("lengthen H|f_min", plan.message), plan.message
        _assert_within(plan.u, u_prev, lo, hi, s.delta_max)
        return
    plan = plan_inputs(method, fit, W, scaling, x0, u_prev, s)
    assert plan.u.shape == (H, m)
    _assert_within(plan.u, u_prev, lo, hi, s.delta_max)
    assert np.isfinite(plan.objective)


@PLANS
@given(seed=seeds, n=st.integers(1, 3), m=st.integers(1, 2), H=st.integers(2, 10),
       method=st.sampled_from(["sdp", "lp", "auto"]))
def test_validity_scaled_plans_within_box_and_slew_from_last_input(seed, n, m, H, method):
    """validity_model: the amplitude chosen keeps every command within its limits."""
    fit, W, scaling, x0, u_prev, s = _plan_case(seed, n, m, H)
    X, U = _model(np.random.default_rng(seed), n, m)  # the data _plan_case identified from
    Xs, Us, Xn = scaling.x(X[:, :-1]), scaling.u(U), scaling.x(X[:, 1:])
    quad = QuadraticStats(n, m)
    quad.add_block(Xs, Us, Xn)
    model = quad.model(SufficientStats.from_data(Xs, Us, Xn))
    plan = plan_inputs(method, fit, W, scaling, x0, u_prev, dataclasses.replace(s, validity_model="quadratic"),
                       sigma2_model=model)
    lo, hi = s.input_box()
    _assert_within(plan.u, u_prev, lo, hi, s.delta_max)
    assert 0.0 <= plan.amplitude <= 1.0


@FAST
@given(seed=seeds, n=st.integers(1, 3), m=st.integers(1, 2), H=st.integers(2, 8))
def test_linearised_information_is_below_the_true_one(seed, n, m, H):
    """W_hat(v; Zc) <= W(v) for every plan v and linearisation point, with equality at v = vc,
    and W(v) = W_past + Zn Zn^T with Zn simulated here from the model (not the code's)."""
    fit, W_past, scaling, x0, u_prev, s = _plan_case(seed, n, m, H)
    problem = build_problem(fit, W_past, scaling, x0, u_prev, s)
    rng = np.random.default_rng(seed + 1)
    v, vc = rng.normal(size=(2, H * m))
    # Independent simulation of the appended regressors in normalised coordinates.
    x = scaling.x(x0)
    cols = []
    for u in v.reshape(H, m):
        cols.append(np.concatenate([x, u]))
        x = fit.A @ x + fit.B @ u
    Zn = np.array(cols).T
    W = problem.information(v)
    np.testing.assert_allclose(W, W_past + Zn @ Zn.T, rtol=1e-9, atol=1e-9 * np.abs(W).max())
    C, L = problem.lmi_affine(problem.z_new(vc))
    W_hat = C + L @ v
    gap = np.linalg.eigvalsh(W - W_hat)
    assert gap.min() >= -1e-9 * np.abs(W).max()
    # The gap is (Zn - Zc)(Zn - Zc)^T exactly.
    dZ = Zn - problem.z_new(vc)
    np.testing.assert_allclose(W - W_hat, dZ @ dZ.T, atol=1e-8 * np.abs(W).max())
    np.testing.assert_allclose(C + L @ vc, problem.information(vc), atol=1e-9 * np.abs(W).max())


def _weighted_reference(X, U, lam):
    """Weighted least squares straight from the definition (weights lam^age), by lstsq."""
    Xp, Xn = X[:, :-1], X[:, 1:]
    Z = np.vstack([Xp, U])
    k, n, d = Z.shape[1], X.shape[0], Z.shape[0]
    w = lam ** np.arange(k - 1, -1, -1)
    sw = np.sqrt(w)
    theta = np.linalg.lstsq((Z * sw).T, (Xn * sw).T, rcond=None)[0].T
    ssr = np.sum(w * (Xn - theta @ Z) ** 2)
    sigma2 = ssr / (n * (w.sum() - d))
    gamma = sigma2 * np.linalg.inv((Z * w) @ Z.T)
    return dict(theta=theta, sigma2=sigma2, gamma=gamma, ZZ=(Z * w) @ Z.T, XnZ=(Xn * w) @ Z.T,
                XnXn=(Xn * w) @ Xn.T, Zsum=Z @ w, count=w.sum())


def _assert_stats(stats, ref, rtol):
    for name in ("ZZ", "XnZ", "XnXn", "Zsum"):
        got, want = getattr(stats, name), ref[name]
        np.testing.assert_allclose(got, want, rtol=rtol, atol=rtol * np.abs(want).max(), err_msg=name)
    assert np.isclose(stats.count, ref["count"], rtol=1e-12)
    fit = stats.fit()
    np.testing.assert_allclose(fit.theta, ref["theta"], rtol=1e-6, atol=1e-8)
    np.testing.assert_allclose(fit.sigma2, ref["sigma2"], rtol=1e-6)
    np.testing.assert_allclose(fit.gamma, ref["gamma"], rtol=1e-6, atol=1e-12)


@FAST
@given(seed=seeds, n=st.integers(1, 3), m=st.integers(1, 2), k=st.integers(20, 80),
       forgetting=st.one_of(st.just(1.0), st.floats(0.9, 0.999)), split=st.floats(0.1, 0.9))
def test_online_equals_batch(seed, n, m, k, forgetting, split):
    """Per-sample adds, two blocks, and (without forgetting) a merge all hold the weighted
    sums of the data and give the weighted least-squares fit, weight forgetting^age."""
    rng = np.random.default_rng(seed)
    X, U = _model(rng, n, m, k)
    ref = _weighted_reference(X, U, forgetting)
    one = SufficientStats(n, m, forgetting=forgetting)
    for t in range(k):
        one.add(X[:, t], U[:, t], X[:, t + 1])
    _assert_stats(one, ref, 1e-9)
    j = int(split * k)
    blocks = SufficientStats(n, m, forgetting=forgetting)
    blocks.add_block(X[:, : j + 1], U[:, :j])
    blocks.add_block(X[:, j:], U[:, j:])
    _assert_stats(blocks, ref, 1e-9)
    if forgetting == 1.0:
        merged = SufficientStats.from_data(X[:, : j + 1], U[:, :j]).merge(
            SufficientStats.from_data(X[:, j:], U[:, j:]))
        _assert_stats(merged, ref, 1e-9)
        batch = fit_least_squares(X, U)
        np.testing.assert_allclose(batch.theta, ref["theta"], rtol=1e-6, atol=1e-8)
        np.testing.assert_allclose(batch.sigma2, ref["sigma2"], rtol=1e-6)


@FAST
@given(seed=seeds, n=st.integers(1, 4), m=st.integers(1, 3), k=st.integers(2, 40),
       center=st.sampled_from(["none", "mean"]), mag=st.floats(-3, 3))
def test_scaling_round_trips(seed, n, m, k, center, mag):
    rng = np.random.default_rng(seed)
    X = rng.normal(10.0**mag, 10.0 ** (mag + rng.uniform(-1, 1, (n, 1))), (n, k))
    U = rng.normal(0.0, 10.0 ** rng.uniform(-2, 2, (m, 1)), (m, k))
    s = Scaling.from_data(X, U, center=center)
    offset_x = X.mean(axis=1) if center == "mean" else np.zeros(n)
    offset_u = U.mean(axis=1) if center == "mean" else np.zeros(m)
    np.testing.assert_allclose(s.x_offset, offset_x)
    np.testing.assert_allclose(s.u_offset, offset_u)
    # Each signal spans one unit after scaling (its range in the data it was built from).
    np.testing.assert_allclose(np.ptp(s.x(X), axis=1), 1.0, rtol=1e-9)
    np.testing.assert_allclose(np.ptp(s.u(U), axis=1), 1.0, rtol=1e-9)
    np.testing.assert_allclose(s.x_data(s.x(X)), X, rtol=1e-12, atol=1e-12 * np.abs(X).max())
    np.testing.assert_allclose(s.u_data(s.u(U)), U, rtol=1e-12, atol=1e-12 * np.abs(U).max())
    np.testing.assert_allclose(s.x(X[:, 0]), s.x(X)[:, 0])  # 1-D and 2-D agree
    np.testing.assert_allclose(s.u_data(s.u(U[:, 0])), U[:, 0], rtol=1e-12, atol=1e-12 * np.abs(U).max())
    # A model maps between units as x_s = Dx^-1 (x - x_o): the two conversions are inverse and
    # predict the same next state for any deviation (dx, du).
    A_s, B_s = rng.normal(size=(n, n)), rng.normal(size=(n, m))
    A, B = s.model_to_data(A_s, B_s)
    Dx, Du = np.diag(s.x_scale), np.diag(s.u_scale)
    np.testing.assert_allclose(A, Dx @ A_s @ np.linalg.inv(Dx), rtol=1e-9, atol=1e-12 * np.abs(A).max())
    np.testing.assert_allclose(B, Dx @ B_s @ np.linalg.inv(Du), rtol=1e-9, atol=1e-12 * np.abs(B).max())
    back = s.model_to_scaled(A, B)
    np.testing.assert_allclose(back[0], A_s, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(back[1], B_s, rtol=1e-9, atol=1e-12)
