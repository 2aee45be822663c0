"""One session for every path: the live form (samples one by one, scaling frozen after
min_samples) equals the batch form on the same samples; snapshots are consistent while
another thread adds samples."""

import threading

import numpy as np
import pytest

from input_design_ros.design.planner import PlanSettings, plan_inputs
from input_design_ros.examples import CONTROL_NAMES, STATE_NAMES, example_data
from input_design_ros.identification import DataError, Scaling, fit_least_squares
from input_design_ros.session import IdentificationSession, SessionSettings


def settings(**kw):
    return SessionSettings(tuple(STATE_NAMES), tuple(CONTROL_NAMES), 0.1, **kw)


@pytest.fixture(scope="module")
def data():
    X, U, plant = example_data(seconds=20.0, seed=3)
    return X + np.array([[1.0], [2.0], [0.0], [0.0]]), U, plant


def live(X, U, s):
    session = IdentificationSession(s)
    for t in range(U.shape[1]):
        session.add(X[:, t], U[:, t], X[:, t + 1], stamp_ns=t)
    return session


@pytest.mark.parametrize("offset", ["none", "mean", "trim", "auto"])
def test_live_session_equals_batch_on_the_same_samples(data, offset):
    X, U, _ = data
    k = U.shape[1]
    s = settings(offset=offset, min_samples=k, x_trim=np.array([1.0, 2.0, 0.0, 0.0]))
    a = live(X, U, s).estimate()
    b = IdentificationSession.from_data(X, U, s).estimate()
    for field in ("x_offset", "x_scale", "u_offset", "u_scale"):
        np.testing.assert_allclose(getattr(a.scaling, field), getattr(b.scaling, field), rtol=1e-14)
    np.testing.assert_allclose(a.theta, b.theta, rtol=1e-10, atol=1e-12)
    assert a.sigma2 == pytest.approx(b.sigma2, rel=1e-9)
    np.testing.assert_allclose(a.fit.gamma, b.fit.gamma, rtol=1e-8)
    # ... and both equal an independent QR fit in the same coordinates.
    sc = a.scaling
    ref = fit_least_squares(sc.x(X), sc.u(U))
    np.testing.assert_allclose(a.fit.theta, ref.theta, rtol=1e-8, atol=1e-10)
    assert a.last_stamp_ns == k - 1 and a.samples == k


def test_offsets_are_what_they_say(data):
    X, U, _ = data
    trim = np.array([1.0, 2.0, 0.0, 0.0])
    sc = IdentificationSession.from_data(X, U, settings(offset="trim", x_trim=trim)).scaling
    np.testing.assert_array_equal(sc.x_offset, trim)
    sc = IdentificationSession.from_data(X, U, settings(offset="mean")).scaling
    np.testing.assert_allclose(sc.x_offset, X[:, :-1].mean(axis=1))
    sc = IdentificationSession.from_data(X, U, settings(offset="auto")).scaling
    np.testing.assert_array_equal(sc.x_offset, 0.0)
    with pytest.raises(ValueError, match="needs x_trim"):
        settings(offset="trim")


def test_scaling_is_frozen_after_min_samples(data):
    X, U, _ = data
    s = settings(min_samples=50)
    session = IdentificationSession(s)
    with pytest.raises(DataError, match="collecting: 0 of 50"):
        session.estimate()
    for t in range(49):
        session.add(X[:, t], U[:, t], X[:, t + 1])
    assert session.scaling is None and session.try_estimate()[0] is None
    session.add(X[:, 49], U[:, 49], X[:, 50])
    frozen = session.scaling
    expected = s.scaling(X[:, :50], U[:, :50], X[:, 1:51])
    np.testing.assert_array_equal(frozen.x_scale, expected.x_scale)
    for t in range(50, U.shape[1]):
        session.add(X[:, t], U[:, t], X[:, t + 1])
    assert session.scaling is frozen  # later, wider data do not move it
    est = session.estimate()
    ref = fit_least_squares(frozen.x(X), frozen.u(U))
    np.testing.assert_allclose(est.fit.theta, ref.theta, rtol=1e-8, atol=1e-10)


def test_bad_samples_are_refused_and_leave_the_session_unchanged(data):
    X, U, _ = data
    session = IdentificationSession.from_data(X, U, settings())
    before = session.estimate()
    with pytest.raises(DataError, match="NaN"):
        session.add([np.nan, 0, 0, 0], [0, 0], [0, 0, 0, 0])
    with pytest.raises(DataError, match="expected n=4"):
        session.add([0, 0, 0], [0, 0], [0, 0, 0, 0])
    assert session.estimate() is before


def test_degenerate_data_say_why(data):
    X, U, _ = data
    U = U.copy()
    U[1] = 0.0
    session = IdentificationSession.from_data(X, U, settings())
    est, why = session.try_estimate()
    assert est is None and "f2" in why
    assert session.rank() == 5


def test_plan_and_predict_use_the_snapshot_model(data):
    X, U, _ = data
    session = IdentificationSession.from_data(X, U, settings())
    ps = PlanSettings(horizon_steps=15, u_min=-np.ones(2), u_max=np.ones(2), delta_max=0.5 * np.ones(2), dt=0.1)
    snap = session.snapshot()
    plan = session.plan("lp", ps, X[:, -1], U[:, -1], snapshot=snap)
    direct = plan_inputs("lp", snap.estimate.fit, snap.stats.ZZ, snap.estimate.scaling, X[:, -1], U[:, -1], ps)
    np.testing.assert_array_equal(plan.u, direct.u)
    est = snap.estimate
    x = X[:, -1] - est.scaling.x_offset
    for u in plan.u:  # the data-unit model acts on deviations from the offsets
        x = est.A @ x + est.B @ (u - est.scaling.u_offset)
    np.testing.assert_allclose(session.predict(X[:, -1], plan.u)[-1], x + est.scaling.x_offset, atol=1e-10)
    np.testing.assert_allclose(session.predict(X[:, -1], plan.u), plan.x, atol=1e-9)


def test_snapshots_stay_consistent_while_another_thread_adds(data):
    X, U, _ = data
    k0 = 100
    session = IdentificationSession.from_data(X[:, : k0 + 1], U[:, :k0], settings())
    stop = threading.Event()
    seen = []

    def planner():
        while not stop.is_set():
            snap = session.snapshot()
            # A consistent snapshot: its fit is the fit of exactly its statistics.
            seen.append((snap.stats.count, snap.estimate.samples, snap.estimate.trace_gamma,
                         snap.stats.fit().trace_gamma))

    thread = threading.Thread(target=planner)
    thread.start()
    for t in range(k0, U.shape[1]):
        session.add(X[:, t], U[:, t], X[:, t + 1])
    stop.set()
    thread.join()
    assert len(seen) > 0
    for count, samples, tg, tg_stats in seen:
        assert count == samples
        assert tg == pytest.approx(tg_stats, rel=1e-12)
    assert session.samples == U.shape[1]


def test_kept_data_are_bounded_and_in_data_units(data):
    X, U, _ = data
    session = live(X, U, settings(min_samples=10, max_kept=30))
    kept = session.data()
    assert kept["X"].shape == (4, 30) and kept["U"].shape == (2, 30)
    np.testing.assert_array_equal(kept["Xnext"], X[:, -30:])
    np.testing.assert_array_equal(kept["stamps_ns"], np.arange(U.shape[1] - 30, U.shape[1]))
    session.reset()
    assert session.samples == 0 and session.data()["X"].shape == (4, 0)


def test_a_given_scaling_is_kept(data):
    X, U, _ = data
    sc = Scaling.identity(4, 2)
    session = IdentificationSession.from_data(X, U, settings(), scaling=sc)
    assert session.scaling is sc
    session.reset()
    assert session.scaling is sc
