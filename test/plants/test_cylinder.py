"""plants/cylinder.py: the rotating-cylinder plant (lbmpy): its state, physics, limits and config.

One coarse grid (the --quick one) for every test, so the kernels compile and the wake spins up
once per test run (support/cylinder.py builds it once for the plant and experiment tests); the
tests that fly it are slow for that reason.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from support.cylinder import quick_cylinder

from input_design_ros.plants.base import PlantConfigError

pytest.importorskip("lbmpy")


@pytest.fixture(scope="module")
def plant(tmp_path_factory):
    return quick_cylinder(tmp_path_factory)[0]


@pytest.mark.slow
def test_state_is_the_vorticity_image_raveled_row_major(plant):
    rows, cols = plant.field_shape
    assert (rows, cols) == (plant.ny, plant.nx) == (80, 160)
    x = plant.reset()
    assert x.shape == (rows * cols,) and len(plant.state_names) == x.size
    assert plant.state_names[0] == "w_0_0" and plant.state_names[cols + 2] == "w_1_2"
    field = x.reshape(plant.field_shape)
    # The cylinder (radius 10 cells at column 25, mid-height) reads zero; the flow around it not.
    cy, cx = rows // 2, int(plant.center[0])
    assert np.all(field[cy - 5:cy + 5, cx - 5:cx + 5] == 0.0)
    assert np.abs(field[cy - 13:cy + 13, cx + 11:cx + 14]).max() > 1.0
    assert plant.dt == 0.1 and plant.control_names == ("theta",)


@pytest.mark.slow
def test_rotation_sign_by_kelvins_theorem(plant):
    """Spinning the body counter-clockwise (theta increasing) gives it vorticity +2 Omega; the
    circulation around a large loop cannot change (Kelvin), so the boundary layer the wall
    drags into the fluid carries negative vorticity - and positive for clockwise turning.
    Checks the input's sign convention and the wall boundary end to end."""
    rows, cols = plant.field_shape
    yy, xx = np.mgrid[0:rows, 0:cols]
    r = np.hypot(xx + 0.5 - plant.center[0], (rows - 1 - yy) + 0.5 - plant.center[1])
    ring = (r > plant.radius + 1) & (r < plant.radius + 4)
    circulation = {}
    for sign in (1, -1):
        plant.reset()
        for k in range(10):
            x = plant.step([sign * 0.3 * (k + 1)])  # 3 rad per convective unit
        circulation[sign] = x.reshape(rows, cols)[ring].sum()
    assert circulation[1] < 0 < circulation[-1]


@pytest.mark.slow
def test_unforced_wake_sheds_at_the_known_strouhal_number(plant):
    """Re = 50 on the radius (100 on the diameter): St = f D / U ~ 0.16-0.17 unconfined, higher
    with this channel's 25 % blockage; a broken solver gives no periodic wake or a wrong rate."""
    plant.reset()
    probe = []
    for _ in range(400):  # 40 convective units of the radius
        x = plant.step([0.0]).reshape(plant.field_shape)
        probe.append(x[plant.field_shape[0] // 2, int(plant.center[0] + 4 * plant.radius)])
    p = np.array(probe) - np.mean(probe)
    up = np.flatnonzero((p[:-1] < 0) & (p[1:] >= 0))
    assert len(up) >= 3
    period = np.mean(np.diff(up)) * plant.dt  # in R / U
    strouhal_d = 2.0 / period  # f D / U with D = 2 R
    assert 0.15 < strouhal_d < 0.3


@pytest.mark.slow
def test_commands_are_clamped_to_the_angle_and_rate_limits(plant):
    plant.reset()
    plant.step([1e9])
    assert plant.last_clamped and plant.last_u[0] == pytest.approx(plant.max_rate * plant.dt)
    for _ in range(200):
        plant.step([1e9])
    assert plant.last_u[0] <= plant.u_max[0]
    with pytest.raises(ValueError, match="finite"):
        plant.step([math.nan])


@pytest.mark.slow
def test_the_starting_angle_is_invisible_to_the_flow(plant):
    """reset(theta=...) turns the body only: the flow sees the angle's rate, so the same turns
    from another starting angle give the same vorticity (the experiment's forcing phase)."""
    x0 = plant.reset()
    a = [plant.step([0.1 * k]) for k in range(1, 4)]
    assert np.array_equal(plant.reset(theta=5.0), x0) and plant.last_u[0] == 5.0
    b = [plant.step([5.0 + 0.1 * k]) for k in range(1, 4)]
    np.testing.assert_allclose(np.array(b), np.array(a), rtol=0, atol=1e-9 * np.max(np.abs(a)))


@pytest.mark.slow
def test_restore_replays_the_flow_exactly(plant):
    plant.reset()
    plant.step([0.2])
    snap = plant.snapshot()
    a = [plant.step([0.2 + 0.1 * k]) for k in range(5)]
    plant.restore(snap)
    b = [plant.step([0.2 + 0.1 * k]) for k in range(5)]
    np.testing.assert_array_equal(np.array(a), np.array(b))


@pytest.mark.slow
def test_spin_up_is_cached_by_config(plant):
    files = list(plant.cache_dir.glob("cylinder_spinup_160x80_*.npy"))
    assert [f.name for f in files] == [f"cylinder_spinup_160x80_{plant.cache_key()}.npy"]
    np.testing.assert_array_equal(np.load(files[0]), plant._spun_up)


@pytest.mark.parametrize("cfg, match", [
    ({"grid": "320by160"}, "WIDTHxHEIGHT"),
    ({"grid": "60x40"}, "width >= 2 x height"),
    ({"length": "chord"}, "radius' or 'diameter"),
    ({"omega": 1.0}, "unknown key"),
    ({"max_rate": 40.0}, "Mach 0.2"),
])
def test_bad_config_is_one_clear_error(cfg, match):
    from input_design_ros.plants.cylinder import CylinderPlant

    with pytest.raises(PlantConfigError, match=match):
        CylinderPlant({"grid": "160x80", **cfg})
