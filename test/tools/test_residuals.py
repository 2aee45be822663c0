"""tools/residuals.py on a plant whose truth is known: the exact linear example.

Its simulator residual is the measurement noise alone, so it must not depend on the plan's
amplitude, and no extra regressor may explain much of it - the two signatures the tool uses
to tell a nonlinearity or a hidden state in JSBSim from noise."""

import importlib.util
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
TOOL = ROOT / "tools" / "residuals.py"


@pytest.fixture(scope="module")
def result():
    spec = importlib.util.spec_from_file_location("residuals_tool", TOOL)
    tool = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(tool)
    return tool.measure("example", ["multisine"], seed=0)


def test_a_linear_plant_has_an_amplitude_free_truth_residual(result):
    amp = result["methods"]["multisine"]["amplitude"]
    truth = np.array([amp[a]["simulator_linearisation"] for a in ("x1", "x0.5", "x0.25")])
    # the same noise draw on each flight
    np.testing.assert_allclose(truth, np.broadcast_to(truth[0], truth.shape), rtol=1e-9)
    assert np.all((truth > 0.5) & (truth < 2.0))  # noise on both segments: about the same std
    # ... while the flights differ: the identified model's error does change with the amplitude
    identified = np.array([amp[a]["identified"] for a in ("x1", "x0.25")])
    assert np.abs(identified[0] - identified[1]).max() > 0.1


def test_no_extra_regressor_explains_noise(result):
    refits = result["methods"]["multisine"]["refit_with"]
    assert set(refits) >= {"none", "command_one_step_earlier", "quadratic_state_products"}
    for name, r in refits.items():
        # 2 or 10 extra regressors on ~100 samples remove a few per cent of white noise, not more
        assert min(r["initial"]) > 0.85, (name, r)
