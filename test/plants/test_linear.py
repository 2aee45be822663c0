"""plants/linear.py: the linear field plant is its latent system lifted into an image, row-major."""

import numpy as np
from support.fields import LATENT

from input_design_ros.plants.factory import make_plant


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
