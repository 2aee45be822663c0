"""Data for the identification tests: known systems simulated with noise, and small named data sets."""

import numpy as np

STATES = ("pitch", "q")
CONTROLS = ("elevator", "throttle")


def simulate(A, B, k, sigma, rng, u_std=1.0, x0=None):
    """X (n, k+1) from x0 (default 0) under inputs U (m, k) ~ N(0, u_std^2), process noise sigma; X, U."""
    n, m = B.shape
    X = np.zeros((n, k + 1))
    if x0 is not None:
        X[:, 0] = x0
    U = rng.normal(0.0, u_std, (m, k))
    V = rng.normal(0.0, sigma, (n, k))
    for t in range(k):
        X[:, t + 1] = A @ X[:, t] + B @ U[:, t] + V[:, t]
    return X, U



def random_data(rng, n, m, k=80, sigma=0.05):
    """A random stable (n, m) system's noisy record of k steps from 0 under random inputs: X (n, k+1), U (m, k)."""
    A = rng.normal(size=(n, n))
    A *= rng.uniform(0.3, 0.97) / max(np.max(np.abs(np.linalg.eigvals(A))), 1e-9)
    B = rng.normal(size=(n, m))
    X = np.zeros((n, k + 1))
    U = rng.normal(size=(m, k))
    for t in range(k):
        X[:, t + 1] = A @ X[:, t] + B @ U[:, t] + sigma * rng.normal(size=n)
    return X, U

def three_state_system():
    """A stable three-state, two-input (A, B)."""
    A = np.array([[0.9, 0.2, 0.0], [-0.1, 0.8, 0.1], [0.0, 0.05, 0.7]])
    B = np.array([[0.5, 0.0], [0.0, 0.3], [0.2, 0.1]])
    return A, B


def two_state_data(k=200, seed=0):
    """X (2, k+1) of a known two-state system in data units far from 1, U (2, k), and its A, B."""
    rng = np.random.default_rng(seed)
    A = np.array([[0.9, 0.1], [-0.2, 0.7]])
    B = np.array([[0.5, 0.0], [0.1, 0.3]])
    X = np.zeros((2, k + 1))
    U = rng.normal(size=(2, k))
    for t in range(k):
        X[:, t + 1] = A @ X[:, t] + B @ U[:, t] + 0.01 * rng.normal(size=2)
    # Data units far from 1 and an offset, so a scaling that is not applied shows.
    return np.diag([100.0, 0.01]) @ X, 3.0 * U, A, B


def three_two(k=50, seed=7):
    """Random X (3, k+1) and U (2, k)."""
    rng = np.random.default_rng(seed)
    return rng.normal(size=(3, k + 1)), rng.normal(size=(2, k))
