"""plants/cylinder_lbm.py: the lattice-Boltzmann kernels keep IEEE floats, and a missing C
compiler is one clear error."""

import numpy as np
import pytest
from support.cylinder import quick_cylinder

from input_design_ros.plants.base import PlantConfigError

pytest.importorskip("lbmpy")


@pytest.fixture(scope="module")
def plant(tmp_path_factory):
    return quick_cylinder(tmp_path_factory)[0]


@pytest.mark.slow
def test_the_kernels_leave_ieee_floats_alone(plant):
    # pystencils' default -Ofast links crtfastmath, which turns on flush-to-zero for the whole
    # process when the module loads: subnormals would silently become 0 in every other
    # computation of a bridge or experiment hosting the plant.
    plant.step(np.array([0.5]))
    tiny = np.array([5e-324])
    assert (tiny * 1.0)[0] != 0.0 and np.nextafter(0.0, 1.0) * 1.0 != 0.0


def test_missing_compiler_names_what_to_install(monkeypatch):
    import shutil

    from input_design_ros.plants import cylinder_lbm

    monkeypatch.setattr(shutil, "which", lambda name: None)
    with pytest.raises(PlantConfigError, match="install gcc"):
        cylinder_lbm.check_compiler()
