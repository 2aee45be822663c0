"""A built-in example system for the CLI, the demo and the tests: two masses on springs.

States (SI): x1, x2 positions [m], v1, v2 velocities [m/s]; inputs f1, f2 forces [N].
Discretised exactly (zero-order hold) at dt = 0.1 s, with process noise.
"""

from __future__ import annotations

import numpy as np

from .linear import LinearPlant

STATE_NAMES = ("x1", "x2", "v1", "v2")
CONTROL_NAMES = ("f1", "f2")
DT = 0.1


def two_mass_model(dt: float = DT) -> tuple[np.ndarray, np.ndarray]:
    """Discrete (A 4x4, B 4x2): masses 1 kg and 2 kg, springs 4 N/m to the wall and 2 N/m
    between them, dampers 0.3 N s/m."""
    from scipy.signal import cont2discrete  # scipy.signal costs ~0.5 s to import: only here

    m1, m2, k1, k12, c = 1.0, 2.0, 4.0, 2.0, 0.3
    Ac = np.array([
        [0, 0, 1, 0],
        [0, 0, 0, 1],
        [-(k1 + k12) / m1, k12 / m1, -c / m1, 0],
        [k12 / m2, -k12 / m2, 0, -c / m2],
    ])
    Bc = np.array([[0, 0], [0, 0], [1 / m1, 0], [0, 1 / m2]])
    A, B, *_ = cont2discrete((Ac, Bc, np.eye(4), np.zeros((4, 2))), dt, method="zoh")
    return A, B


def example_plant(seed: int = 0, noise_std: float = 0.01) -> LinearPlant:
    A, B = two_mass_model()
    return LinearPlant(A, B, noise_std=noise_std, dt=DT, u_min=-np.ones(2), u_max=np.ones(2),
                       state_names=STATE_NAMES, control_names=CONTROL_NAMES, seed=seed)


def example_data(seconds: float = 6.0, seed: int = 0, amplitude: float = 0.3):
    """Fly the example plant with small random held inputs: X (4 x (k+1)), U (2 x k)."""
    plant = example_plant(seed)
    rng = np.random.default_rng(seed + 1)
    k = int(round(seconds / DT))
    U = np.repeat(rng.uniform(-amplitude, amplitude, (2, (k + 4) // 5)), 5, axis=1)[:, :k]
    X = [plant.reset()]
    for t in range(k):
        X.append(plant.step(U[:, t]))
    return np.array(X).T, U, plant
