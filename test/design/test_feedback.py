"""design/feedback.py: a plan of total inputs and its perturbation on top of the vehicle's
controller are the same flight (issue 20: excitation on top of the vehicle's controller)."""

import numpy as np

from input_design_ros.design.feedback import Feedback, closed_loop, closed_loop_rollout, perturbation
from input_design_ros.design.problem import DesignProblem, DesignSpec
from input_design_ros.plants.stabilizer import LQRStabilizer

rng = np.random.default_rng(4)
n, m, H = 3, 2, 12
A = np.array([[1.05, 0.1, 0.0], [0.0, 0.9, 0.2], [0.1, 0.0, 0.8]])  # unstable open loop
B = rng.standard_normal((n, m))
K = LQRStabilizer.from_model(A, B, np.eye(n), np.eye(m), np.zeros(n)).K
x_trim, u_trim = np.array([1.0, -2.0, 0.5]), np.array([0.3, -0.1])
FB = Feedback.build(K, x_trim, u_trim)


def open_loop(x0, u):
    x = [x0]
    for ut in u:
        x.append(x_trim + A @ (x[-1] - x_trim) + B @ (ut - u_trim))
    return np.array(x)


def test_the_perturbation_flown_in_closed_loop_is_the_plan():
    x0 = x_trim + rng.standard_normal(n) * 0.1
    u = u_trim + rng.standard_normal((H, m))
    x = open_loop(x0, u)
    du = perturbation(FB, u, x)
    X, U = closed_loop_rollout(A, B, FB, x0, du)
    np.testing.assert_allclose(X, x, atol=1e-12)
    np.testing.assert_allclose(U, u, atol=1e-12)
    # the regressors [x; -K x + du] the identifier sees are the plan's [x; u]
    Z_plan = np.hstack([x[:H], u])
    Z_cl = np.hstack([X[:H], FB.command(X[:H]) + du])
    np.testing.assert_allclose(Z_cl, Z_plan, atol=1e-12)


def test_the_controller_stabilises_what_the_plant_does_not():
    assert np.max(np.abs(np.linalg.eigvals(A))) > 1
    assert np.max(np.abs(np.linalg.eigvals(closed_loop(A, B, K)))) < 1


def test_flat_gain_and_sizes():
    assert np.array_equal(Feedback.build(K.ravel(), x_trim, u_trim).K, K)
    for bad in (np.zeros(5), np.full((m, n), np.nan)):
        try:
            Feedback.build(bad, x_trim, u_trim)
        except ValueError:
            continue
        raise AssertionError("a bad gain was accepted")


def test_closed_loop_state_margins_match_monte_carlo():
    """The plan's beta-sigma margins under feedback: Sigma by A - B K, checked against the spread
    of 4,000 closed-loop runs driven by the model's noise (standard error of a std: s / sqrt(2N))."""
    sigma2 = 0.01
    spec = DesignSpec(horizon=H, u_min=-np.ones(m), u_max=np.ones(m), delta_max=np.ones(m), feedback_gain=K)
    sig = DesignProblem(A, B, sigma2, np.eye(n + m), np.zeros(n), np.zeros(m), spec).state_sigma()
    N = 4000
    noise = np.random.default_rng(7).standard_normal((N, H, n)) * np.sqrt(sigma2)
    Acl = closed_loop(A, B, K)
    x = np.zeros((N, n))
    for t in range(H):
        x = x @ Acl.T + noise[:, t]
        se = sig[t + 1] / np.sqrt(2 * N)
        assert np.all(np.abs(x.std(axis=0) - sig[t + 1]) < 5 * se)
    open_sig = DesignProblem(A, B, sigma2, np.eye(n + m), np.zeros(n), np.zeros(m),
                             DesignSpec(horizon=H, u_min=-np.ones(m), u_max=np.ones(m),
                                        delta_max=np.ones(m))).state_sigma()
    assert np.linalg.norm(open_sig[-1]) > np.linalg.norm(sig[-1])  # the unstable open loop spreads wider
