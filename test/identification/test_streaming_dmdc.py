"""Streaming DMDc against batch DMDc: equal on exactly low-rank data, close (and as close to
the truth) on noisy data, with flat memory and an exact carry-over of the statistics."""

import numpy as np
import pytest
import scipy.linalg as sla
from support.dmdc import latent_field

from input_design_ros.identification.checks import DataError
from input_design_ros.identification.dmdc import dmdc
from input_design_ros.identification.statistics import SufficientStats
from input_design_ros.identification.streaming_dmdc import GROW_SLACK, StreamingDMDc, _transformed


def stream(X, U, **kw):
    s = StreamingDMDc(X.shape[0], U.shape[0], **kw)
    for t in range(U.shape[1]):
        s._accumulate(X[:, t], U[:, t], X[:, t + 1])
    return s


def aligned(batch, red):
    """The rotation R (r, r) taking online reduced coordinates to batch ones (orthogonal Procrustes)."""
    Ub, _, Vb = np.linalg.svd(batch.basis.T @ red.basis.modes())
    return Ub @ Vb


def test_exactly_low_rank_data_give_batch_dmdc():
    _, X, U, _ = latent_field()
    batch = dmdc(X, U)
    red = stream(X, U, energy=1.0, max_rank=30).reduction()
    assert red.basis.k == batch.r == 6
    assert np.max(sla.subspace_angles(batch.basis, red.basis.modes())) < 1e-8
    R = aligned(batch, red)
    np.testing.assert_allclose(R @ red.fit.A @ R.T, batch.A, atol=1e-8)
    np.testing.assert_allclose(R @ red.fit.B, batch.B, atol=1e-8)
    assert red.fit.sigma2 == pytest.approx(batch.sigma2, rel=1e-8)
    assert red.fit.trace_gamma == pytest.approx(batch.trace_gamma, rel=1e-8)
    T = np.zeros((7, 7))
    T[:6, :6], T[6, 6] = R, 1.0
    np.testing.assert_allclose(T @ red.fit.gamma @ T.T, batch.gamma, rtol=1e-6, atol=1e-12)


def test_model_is_available_at_every_sample():
    """Gamma, sigma2 and tr Gamma after each sample equal batch DMDc on the samples so far."""
    _, X, U, _ = latent_field(n=500, k=60, seed=3)
    s = StreamingDMDc(500, 1, energy=1.0)
    for t in range(60):
        s._accumulate(X[:, t], U[:, t], X[:, t + 1])
        if t + 1 in (20, 40, 60):
            red, batch = s.reduction(), dmdc(X[:, :t + 2], U[:, :t + 1])
            assert red.fit.trace_gamma == pytest.approx(batch.trace_gamma, rel=1e-7)
            assert red.fit.sigma2 == pytest.approx(batch.sigma2, rel=1e-7)


def test_noisy_data_stay_close_to_batch_and_to_the_truth():
    """Field noise 1e-3 on every value (the signal's entries are ~0.03): the online basis leaves out
    residuals below grow_tol = 1e-3 of a state and truncates at max_rank + GROW_SLACK.  Stated bound:
    principal angles to batch DMDc (same rank) below 1e-3 rad, the angle to the true subspace within
    10 % of batch's, aligned A~, B~ within 1e-4 and tr Gamma~ within 1 %."""
    Phi, X, U, rng = latent_field(k=400)
    X = X + 1e-3 * rng.normal(size=X.shape)
    batch = dmdc(X, U, r=6, p=7)
    s = stream(X, U, energy=1.0, max_rank=6, grow_tol=1e-3)
    assert s.truncations > 0  # the noise grew the basis and it was truncated back
    red = s.reduction()
    assert np.max(sla.subspace_angles(batch.basis, red.basis.modes())) < 1e-3
    truth_online = np.max(sla.subspace_angles(Phi, red.basis.modes()))
    truth_batch = np.max(sla.subspace_angles(Phi, batch.basis))
    assert truth_online < 1.1 * truth_batch
    R = aligned(batch, red)
    np.testing.assert_allclose(R @ red.fit.A @ R.T, batch.A, atol=1e-4)
    np.testing.assert_allclose(R @ red.fit.B, batch.B, atol=1e-4)
    assert red.fit.trace_gamma == pytest.approx(batch.trace_gamma, rel=1e-2)
    assert 0 < s.discarded_energy / s.xn_energy < 1e-3


def test_memory_is_the_basis_alone():
    """A noisy stream grows the basis at nearly every sample: it never holds more than
    max_rank + GROW_SLACK columns and its memory does not grow with the samples."""
    _, X, U, rng = latent_field(n=800, k=500, seed=5)
    X = X + 1e-2 * rng.normal(size=X.shape)
    s = StreamingDMDc(800, 1, energy=0.99, max_rank=10)
    held = set()
    for t in range(500):
        s._accumulate(X[:, t], U[:, t], X[:, t + 1])
        assert s.r <= 10 + GROW_SLACK
        held.add(s.basis_bytes)
    assert held == {800 * (10 + GROW_SLACK) * 8}
    assert s.truncations > 10


def test_carry_over_is_exact():
    """Statistics in basis Q then transformed by P equal the statistics computed in basis Q P."""
    rng = np.random.default_rng(2)
    n, r, m, k = 50, 7, 2, 40
    Q, _ = np.linalg.qr(rng.normal(size=(n, r)))
    P, _ = np.linalg.qr(rng.normal(size=(r, 4)))
    X, U, Xn = rng.normal(size=(n, k)), rng.normal(size=(m, k)), rng.normal(size=(n, k))
    in_q = SufficientStats.from_data(Q.T @ X, U, Q.T @ Xn)
    direct = SufficientStats.from_data((Q @ P).T @ X, U, (Q @ P).T @ Xn)
    moved = _transformed(in_q, P, tuple("abcd"))
    for name in ("ZZ", "XnZ", "XnXn", "Zsum"):
        np.testing.assert_allclose(getattr(moved, name), getattr(direct, name), atol=1e-12)


def test_bad_data_say_why():
    s = StreamingDMDc(100, 1)
    with pytest.raises(DataError, match="no basis"):
        s.reduction()
    _, X, U, _ = latent_field(n=100, k=50, seed=1)
    for t in range(50):
        s._accumulate(X[:, t], np.zeros(1), X[:, t + 1])  # the input never moves
    with pytest.raises(DataError, match="zero"):
        s.reduction()
    with pytest.raises(ValueError, match="energy"):
        StreamingDMDc(10, 1, energy=0.0)


def oscillators(n, pairs, k, seed):
    """Lightly damped latent oscillators (the wake's kind of data): consecutive states differ
    little, so each new basis column is a small residual of its state."""
    rng = np.random.default_rng(seed)
    A = np.zeros((2 * pairs, 2 * pairs))
    for j, (rho, w) in enumerate(zip(rng.uniform(0.985, 0.999, pairs), rng.uniform(0.02, 0.6, pairs))):
        A[2 * j:2 * j + 2, 2 * j:2 * j + 2] = rho * np.array([[np.cos(w), -np.sin(w)], [np.sin(w), np.cos(w)]])
    B = rng.normal(size=2 * pairs)
    Phi, _ = np.linalg.qr(rng.normal(size=(n, 2 * pairs)))
    U = (np.sin(0.0125 * np.arange(k)) + 0.5 * rng.normal(size=k))[None, :]
    Z = np.zeros((2 * pairs, k + 1))
    Z[:, 0] = rng.normal(size=2 * pairs)
    for t in range(k):
        Z[:, t + 1] = A @ Z[:, t] + B * U[0, t]
    return Phi @ Z, U, rng


@pytest.mark.parametrize("noise", [0.0, 1e-2])
def test_the_basis_stays_orthonormal_and_the_energy_below_the_total(noise):
    """Twenty latent modes, the basis grown to 28 columns and truncated over and over: one
    Gram-Schmidt pass per growth lost orthogonality geometrically (1e-6 by the eleventh column)."""
    X, U, rng = oscillators(3000, 10, 400, seed=7)
    X = X + noise * np.abs(X).mean() * rng.normal(size=X.shape)
    s = stream(X, U, energy=0.999, max_rank=20)
    Q = s._Q[:, :s.r]
    assert np.abs(Q.T @ Q - np.eye(s.r)).max() < 1e-10
    assert np.trace(s.stats.XnXn) <= s.xn_energy * (1 + 1e-12)
    assert 0.99 < s.reduction().energy <= 1.0
