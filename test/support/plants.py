"""A plant flown sample by sample through an InitialFlight, as the bridge flies it."""

import numpy as np

from input_design_ros.plants.factory import InitialFlight


def fly_stepwise(plant, flight: InitialFlight) -> tuple[np.ndarray, np.ndarray]:
    """States X (n, steps + 1) and applied inputs U (m, steps) of ``flight`` on ``plant``."""
    X, U = [flight.x0], []
    x = flight.x0
    for k in range(flight.steps):
        x = plant.step(flight.command(k, x))
        X.append(x)
        U.append(plant.last_u)
    return np.array(X).T, np.array(U).T
