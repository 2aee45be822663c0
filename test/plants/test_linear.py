"""plants/linear.py: the linear field plant is its latent system lifted into an image, row-major;
the process disturbance is the Gauss-Markov process it says, seeded, and off by default."""

import numpy as np
import pytest
from support.fields import LATENT

from input_design_ros.plants.factory import make_plant
from input_design_ros.plants.two_mass import two_mass_model


def test_the_field_plant_is_its_latent_system_lifted_row_major():
    plant = make_plant(dict(LATENT, field_shape=[6, 9]))
    assert plant.field_shape == (6, 9) and len(plant.state_names) == 54
    M = plant.modes
    np.testing.assert_allclose(M.T @ M, np.eye(2), atol=1e-12)
    # Mode 1 varies along the columns only: row-major, each image row is the same cosine.
    assert np.allclose(M[:, 1].reshape(6, 9), M[:, 1].reshape(6, 9)[0])
    A, B = plant.truth()
    x = plant.reset()
    for u in (0.3, -1.0, 0.7):
        xn = plant.step([u])
        np.testing.assert_allclose(xn, M @ A @ M.T @ x + (M @ B)[:, 0] * u, atol=1e-12)
        x = xn
    assert plant.step([5.0]) is not None and plant.last_clamped  # limits hold for a field too


# -- the process disturbance ------------------------------------------------------------------
# Statistics of a first-order Gauss-Markov sequence of N samples with correlation a per sample
# (large-sample standard errors): the sample std's relative error sqrt((1 + a^2) / (2 N (1 - a^2)));
# the lag-k autocorrelation's sqrt(((1 + a^2)(1 - a^2k) / (1 - a^2) - 2k a^2k) / N) (Bartlett:
# sqrt((1 - a^2) / N) at lag 1); the correlation of two independent ones' sqrt((1 + a^2) /
# (N (1 - a^2))).  Every check is within 4 of them (over 15 seeds the scores' std was 0.8-1.2).

A2 = [[0.9, 0.1], [-0.2, 0.8]]
B2 = [[0.0], [0.5]]
N_SAMPLES = 20_000


def _disturbances(plant, steps: int) -> np.ndarray:
    """(n, steps): d_t recovered from the physics, x_{t+1} - A x_t - B u_t (noise off, u = 0)."""
    A, B = plant.truth()
    x = plant.reset()
    out = np.zeros((x.size, steps))
    for t in range(steps):
        xn = plant.step(np.zeros(B.shape[1]))
        out[:, t] = xn - A @ x
        x = xn
    return out


def _lag_corr(a: np.ndarray, b: np.ndarray, lag: int = 0) -> float:
    a, b = a - a.mean(), b - b.mean()
    return float(np.dot(a[: a.size - lag], b[lag:]) / np.sqrt(np.dot(a, a) * np.dot(b, b)))


@pytest.mark.parametrize("tau_s", [0.5, 0.0])
def test_the_disturbance_is_gauss_markov_with_the_given_std_and_time_constant(tau_s):
    std, dt = np.array([0.05, 0.2]), 0.1
    plant = make_plant({"kind": "linear", "A": A2, "B": B2, "dt": dt,
                        "disturbance.std": std.tolist(), "disturbance.tau_s": tau_s}, seed=11)
    d = _disturbances(plant, N_SAMPLES)
    a = np.exp(-dt / tau_s) if tau_s else 0.0
    se_std = np.sqrt((1 + a**2) / (2 * N_SAMPLES * (1 - a**2)))
    se_r1 = np.sqrt((1 - a**2) / N_SAMPLES)
    se_cross = np.sqrt((1 + a**2) / (N_SAMPLES * (1 - a**2)))
    np.testing.assert_allclose(d.std(axis=1), std, rtol=4 * se_std)
    assert np.all(np.abs(d.mean(axis=1)) < 4 * std * np.sqrt((1 + a) / ((1 - a) * N_SAMPLES)))
    for i in range(2):
        assert _lag_corr(d[i], d[i], 1) == pytest.approx(a, abs=4 * se_r1)
        se_r2 = np.sqrt(((1 + a**2) ** 2 - 4 * a**4) / N_SAMPLES)
        assert _lag_corr(d[i], d[i], 2) == pytest.approx(a**2, abs=4 * se_r2)
    assert abs(_lag_corr(d[0], d[1])) < 4 * se_cross  # independent per state
    np.testing.assert_array_equal(d[:, -1], plant.last_disturbance)


def test_the_disturbance_starts_stationary():
    """d_0 over many seeds has the stationary std already: no transient to wait out."""
    std = 0.3
    plant = make_plant({"kind": "linear", "A": A2, "B": B2, "dt": 0.1, "disturbance": {"std": std, "tau_s": 5.0}})
    first = []
    for seed in range(2000):
        plant.reset(seed)
        first.append(plant.step([0.0]))  # x0 = 0 and u = 0: the first state is d_0
    np.testing.assert_allclose(np.std(first, axis=0), std, rtol=4 / np.sqrt(2 * 2000))


def test_the_disturbance_is_seeded_and_leaves_the_noise_alone():
    cfg = {"kind": "linear", "A": A2, "B": B2, "dt": 0.1, "noise_std": 0.01, "u_min": -1.0, "u_max": 1.0}
    disturbed = dict(cfg, disturbance={"std": 0.05, "tau_s": 1.0})
    U = np.random.default_rng(0).uniform(-1, 1, (200, 1))

    def fly(plant, seed=None):
        X = [plant.reset(seed)]
        D = []
        for u in U:
            X.append(plant.step(u))
            D.append(plant.last_disturbance)
        return np.array(X), np.array(D)

    a, b = make_plant(disturbed, seed=3), make_plant(disturbed, seed=3)
    Xa, Da = fly(a)
    np.testing.assert_array_equal(fly(b)[0], Xa)  # deterministic per seed
    np.testing.assert_array_equal(fly(a)[0], Xa)  # reset restarts it
    np.testing.assert_array_equal(fly(a, 3)[0], Xa)
    assert np.abs(fly(a, 4)[1] - Da).max() > 1e-3  # another seed, another disturbance
    # The noise stream is the undisturbed plant's: the two differ by the disturbance alone,
    # e' = A e + d, so its draws did not shift the noise's.
    X0, _ = fly(make_plant(cfg, seed=3))
    A = np.asarray(A2)
    e = np.zeros(2)
    for t in range(len(U)):
        e = A @ e + Da[t]
        np.testing.assert_allclose(Xa[t + 1] - X0[t + 1], e, atol=1e-12)


def test_no_disturbance_is_bit_for_bit_the_plant_without_one():
    cfg = {"kind": "linear", "A": A2, "B": B2, "noise_std": 0.01}
    U = np.random.default_rng(1).uniform(-1, 1, (50, 1))
    base = make_plant(cfg, seed=2)
    X = [base.reset()] + [base.step(u) for u in U]
    for extra in ({"disturbance.tau_s": 3.0}, {"disturbance": {"std": 0.0}}, {"disturbance.std": [0.0, 0.0]}):
        plant = make_plant(dict(cfg, **extra), seed=2)
        np.testing.assert_array_equal([plant.reset()] + [plant.step(u) for u in U], X)
        assert not plant.last_disturbance.any()


def test_the_example_plant_takes_the_disturbance_as_a_linear_plant_built_with_it():
    A, B = two_mass_model()
    common = {"noise_std": 0.01, "disturbance.std": [0.0, 0.0, 0.02, 0.01], "disturbance.tau_s": 0.5}
    example = make_plant({"kind": "example", **common}, seed=7)
    linear = make_plant({"kind": "linear", "A": A.tolist(), "B": B.tolist(), "dt": 0.1, "u_min": -1.0,
                         "u_max": 1.0, **common}, seed=7)
    U = np.random.default_rng(2).uniform(-1, 1, (40, 2))
    np.testing.assert_array_equal([example.step(u) for u in U], [linear.step(u) for u in U])
    assert np.abs(example.last_disturbance[2:]).max() > 0 and not example.last_disturbance[:2].any()


def test_a_field_plants_disturbance_is_latent_so_the_field_stays_rank_q():
    plant = make_plant(dict(LATENT, field_shape=[6, 9], disturbance={"std": 0.1, "tau_s": 0.3}), seed=1)
    M = plant.modes
    A, B = plant.truth()
    x = plant.reset()
    for u in (0.3, -1.0, 0.7):
        xn = plant.step([u])
        residual = xn - M @ (A @ M.T @ x + B[:, 0] * u)
        np.testing.assert_allclose(residual, M @ plant.last_disturbance, atol=1e-12)
        assert np.abs(plant.last_disturbance).max() > 0
        x = xn
