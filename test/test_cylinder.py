"""The rotating-cylinder plant (lbmpy) and `experiment cylinder --quick`.

One coarse grid (the --quick one) for every test, so the kernels compile and the wake spins up
once per test run: the plant tests build it, the experiment test reuses its cache folder.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from input_design_ros.plants.base import PlantConfigError
from input_design_ros.report_cylinder import QUICK

pytest.importorskip("lbmpy")

GRID = {k[len("plant."):]: v for k, v in QUICK.items() if k.startswith("plant.")}


@pytest.fixture(scope="module")
def workdir(tmp_path_factory):
    return tmp_path_factory.mktemp("cylinder")


@pytest.fixture(scope="module")
def plant(workdir):
    from input_design_ros.plants.factory import make_plant

    return make_plant({"kind": "cylinder", **GRID, "cache_dir": str(workdir / "runs" / ".cache")})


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


def test_the_kernels_leave_ieee_floats_alone(plant):
    # pystencils' default -Ofast links crtfastmath, which turns on flush-to-zero for the whole
    # process when the module loads: subnormals would silently become 0 in every other
    # computation of a bridge or experiment hosting the plant.
    plant.step(np.array([0.5]))
    tiny = np.array([5e-324])
    assert (tiny * 1.0)[0] != 0.0 and np.nextafter(0.0, 1.0) * 1.0 != 0.0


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


def test_commands_are_clamped_to_the_angle_and_rate_limits(plant):
    plant.reset()
    plant.step([1e9])
    assert plant.last_clamped and plant.last_u[0] == pytest.approx(plant.max_rate * plant.dt)
    for _ in range(200):
        plant.step([1e9])
    assert plant.last_u[0] <= plant.u_max[0]
    with pytest.raises(ValueError, match="finite"):
        plant.step([math.nan])


def test_restore_replays_the_flow_exactly(plant):
    plant.reset()
    plant.step([0.2])
    snap = plant.snapshot()
    a = [plant.step([0.2 + 0.1 * k]) for k in range(5)]
    plant.restore(snap)
    b = [plant.step([0.2 + 0.1 * k]) for k in range(5)]
    np.testing.assert_array_equal(np.array(a), np.array(b))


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


def test_missing_compiler_names_what_to_install(monkeypatch):
    import shutil

    from input_design_ros.plants import cylinder_lbm

    monkeypatch.setattr(shutil, "which", lambda name: None)
    with pytest.raises(PlantConfigError, match="install gcc"):
        cylinder_lbm.check_compiler()


@pytest.mark.timeout(240)
def test_quick_experiment_plans_in_reduced_coordinates_and_flies_the_plans(plant, workdir, monkeypatch, capsys):
    """The CLI end to end on the coarse grid (the spin-up comes from the plant tests' cache)."""
    from input_design_ros.cli import main

    monkeypatch.chdir(workdir)
    out = workdir / "out"
    assert main(["experiment", "cylinder", "--quick", "--methods", "sdp,random", "--jobs", "1",
                 "--out", str(out), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert summary["n"] == 80 * 160 and 1 <= summary["r"] < 30
    rows = json.loads((out / "runs.json").read_text())
    by = {r["method"]: r for r in rows}
    assert set(by) == {"sdp", "random"}
    for r in rows:
        assert r["status"] == "optimal" and np.isfinite(r["objective"]) and r["objective"] > 0
        assert np.isfinite(r["prediction_error"]) and len(r["u"]) == QUICK["horizon_steps"]
        assert np.all(np.abs(np.diff(np.asarray(r["u"])[:, 0])) <= math.pi * 0.1 + 1e-9)  # delta_max
    # the SDP minimises the predicted objective; the random sequence is feasible for it
    assert by["sdp"]["predicted"] <= by["random"]["predicted"] * (1 + 1e-6)
    for png in ("cylinder_inputs.png", "cylinder_prediction.png"):
        assert (out / png).stat().st_size > 10_000
    # `report DIR` re-summarises the folder to the same numbers
    assert main(["report", str(out), "--json"]) == 0
    again = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert again["methods"] == summary["methods"]
