"""One session for every path: the live form (samples one by one, scaling frozen after
min_samples) equals the batch form on the same samples; snapshots are consistent while
another thread adds samples; the same session runs streaming DMDc for fields (model auto)."""

import threading

import numpy as np
import pytest
from support.dmdc import latent_field

from input_design_ros.config import session_settings
from input_design_ros.design.planner import PlanSettings, plan_inputs
from input_design_ros.identification.checks import DataError
from input_design_ros.identification.dmdc import dmdc
from input_design_ros.identification.least_squares import fit_least_squares
from input_design_ros.identification.scaling import Scaling
from input_design_ros.loop.session import DMDC, LEAST_SQUARES, IdentificationSession, SessionSettings
from input_design_ros.plants.fields import field_names
from input_design_ros.plants.two_mass import CONTROL_NAMES, STATE_NAMES, example_data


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


# -- the same session object serves streaming DMDc -------------------------------------------
def field_session(n, m=1, **kw):
    names = tuple(f"p{i}" for i in range(n))
    settings = SessionSettings(names, tuple(f"u{j}" for j in range(m)), 0.1, model=DMDC, min_samples=20,
                               dmdc_energy=1.0, **kw)
    return IdentificationSession(settings)


def test_session_with_dmdc_is_batch_dmdc_in_its_scaling_and_plans_within_limits():
    _, X, U, _ = latent_field(n=1500, k=200, seed=4)
    session = field_session(1500)
    for t in range(200):
        session.add(X[:, t], U[:, t], X[:, t + 1], stamp_ns=t * 100_000_000)
    est = session.estimate()
    sc = est.scaling
    assert np.unique(sc.x_scale).size == 1  # one scale for the field
    batch = dmdc(sc.x(X), sc.u(U))
    assert est.reduction.basis.k == batch.r == 6
    assert est.trace_gamma == pytest.approx(batch.trace_gamma, rel=1e-7)
    assert est.sigma2 == pytest.approx(batch.sigma2, rel=1e-7)
    assert session.data()["X"].shape == (1500, 0)  # no k x n snapshots kept
    # One step of the session's prediction is the batch model's, lifted to the field.
    pred = session.predict(X[:, 150], U[:, 150:151].T)
    lifted = sc.x_data(batch.lift(batch.A @ batch.project(sc.x(X[:, 150])) + batch.B @ sc.u(U[:, 150])))
    np.testing.assert_allclose(pred[1], lifted, atol=1e-8 * np.abs(X).max())
    settings = PlanSettings(horizon_steps=20, u_min=np.array([-1.0]), u_max=np.array([1.0]),
                            delta_max=np.array([0.5]), dt=0.1)
    plan = session.plan("auto", settings, X[:, -1], U[:, -1])
    assert plan.x.shape == (21, 6) and session.plan_state_names(plan)[0] == "mode0"
    assert np.all(np.abs(plan.u) <= 1.0 + 1e-12)
    assert np.all(np.abs(np.diff(np.vstack([U[:, -1:].T, plan.u]), axis=0)) <= 0.5 + 1e-12)
    assert plan.objective < est.trace_gamma  # the plan informs


def test_session_rejects_a_bad_field_sample():
    session = field_session(100)
    x = np.ones(100)
    x[7] = np.nan
    with pytest.raises(DataError, match="p7"):
        session.add(x, np.zeros(1), np.ones(100))
    with pytest.raises(DataError, match="sizes"):
        session.add(np.ones(99), np.zeros(1), np.ones(100))
    assert session.samples == 0


def test_model_auto_is_dmdc_for_fields_only():
    small = session_settings({"state_names": ["a", "b"], "control_names": ["u"], "dt": 0.1})
    field = session_settings({"state_names": list(field_names((40, 80))), "control_names": ["u"], "dt": 0.1})
    assert small.model == LEAST_SQUARES and field.model == DMDC


@pytest.fixture(scope="module")
def small_flight():
    # Weak excitation: a full-limit plan then drives the states well beyond what was seen.
    X, U, plant = example_data(seconds=10.0, seed=5, amplitude=0.1)
    return X, U


def test_session_envelope_is_the_range_of_every_state_seen(small_flight):
    X, U = small_flight
    live = IdentificationSession(settings(min_samples=20))
    assert live.envelope() is None
    half = U.shape[1] // 2
    for t in range(half):
        live.add(X[:, t], U[:, t], X[:, t + 1])
    live.add_block(X[:, half:], U[:, half:])
    lo, hi = live.envelope()
    np.testing.assert_array_equal(lo, X.min(axis=1))
    np.testing.assert_array_equal(hi, X.max(axis=1))
    batch = IdentificationSession.from_data(X, U, settings())
    np.testing.assert_array_equal(batch.snapshot().envelope[0], X.min(axis=1))
    live.reset()
    assert live.envelope() is None


def test_min_offset_scales_every_signal_to_the_unit_interval():
    X, U, _ = example_data(seconds=10.0, seed=2)
    s = SessionSettings(tuple(STATE_NAMES), tuple(CONTROL_NAMES), 0.1, offset="min")
    sc = IdentificationSession.from_data(X, U, s).scaling
    for scaled in (sc.x(X), sc.u(U)):
        np.testing.assert_allclose(scaled.min(axis=1), 0.0, atol=1e-12)
        np.testing.assert_allclose(scaled.max(axis=1), 1.0, atol=1e-12)
