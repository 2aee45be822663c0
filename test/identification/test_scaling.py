"""identification/scaling.py: scalings from data (offsets, ranges, edge cases) round-trip signals
and models between data units and scaled coordinates."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from support.hypothesis_settings import FAST, seeds

from input_design_ros.identification.scaling import Scaling


def test_scaling_identity_roundtrip():
    s = Scaling.identity(2, 1)
    np.testing.assert_array_equal(s.x(np.ones((2, 3))), np.ones((2, 3)))


# -- Found by the first full mutation run of identification.py (now identification/checks.py,
# least_squares.py, statistics.py and scaling.py): promises no test guarded. Expected values
# are written out, not recomputed with the module's own helpers.
def test_scaling_edge_cases():
    # A signal constant at its given offset (an input held at trim) is left unscaled; one
    # constant elsewhere is scaled by its magnitude, so the rank check still sees it.
    X = np.vstack([np.full(5, 7.0), np.arange(5.0)])
    U = np.vstack([np.full(5, 2.0), np.full(5, -4.0)])
    s = Scaling.from_data(X, U, x_offset=np.array([7.0, 1.0]), u_offset=np.array([2.0, 0.0]))
    np.testing.assert_array_equal(s.x_scale, [1.0, 4.0])
    np.testing.assert_array_equal(s.u_scale, [1.0, 4.0])
    np.testing.assert_array_equal(s.x_offset, [7.0, 1.0])
    np.testing.assert_array_equal(s.u_offset, [2.0, 0.0])
    np.testing.assert_allclose(s.x(np.array([8.0, 3.0])), [1.0, 0.5])
    np.testing.assert_allclose(s.x_data(np.array([1.0, 0.5])), [8.0, 3.0])
    np.testing.assert_allclose(s.u_data(np.array([[1.0], [0.5]])), [[3.0], [2.0]])
    # One sample: ranges are zero, magnitudes are not; no samples: unit scales.
    one = Scaling.from_data(np.array([[2.0], [-0.5]]), np.array([[0.0]]))
    np.testing.assert_array_equal(one.x_scale, [2.0, 0.5])
    np.testing.assert_array_equal(one.u_scale, [1.0])
    none = Scaling.from_data(np.zeros((3, 0)), np.zeros((1, 0)))
    np.testing.assert_array_equal(none.x_scale, np.ones(3))
    assert s.to_dict() == {"x_offset": [7.0, 1.0], "x_scale": [1.0, 4.0],
                           "u_offset": [2.0, 0.0], "u_scale": [1.0, 4.0]}
    with pytest.raises(ValueError, match="center must be 'none' or 'mean'"):
        Scaling.from_data(X, U, center="median")
    # Scaled B: divide by the state's scale, multiply by the input's.
    A_s, B_s = s.model_to_scaled(np.eye(2), np.array([[1.0, 2.0], [3.0, 4.0]]))
    np.testing.assert_allclose(B_s, [[1.0, 8.0], [0.75, 4.0]])


# -- Property-based (hypothesis, derandomised), over random problems.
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
