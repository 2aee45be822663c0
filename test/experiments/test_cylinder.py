"""experiments/cylinder.py and reports/cylinder.py: `experiment cylinder --quick` plans in
reduced coordinates, flies the plans, and its report re-summarises to the same numbers."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from support.cylinder import quick_cylinder

from input_design_ros.reports.cylinder import QUICK

pytest.importorskip("lbmpy")


@pytest.fixture(scope="module")
def workdir(tmp_path_factory):
    """A folder whose runs/.cache holds the quick grid's spin-up (shared with the plant tests)."""
    return quick_cylinder(tmp_path_factory)[1]


@pytest.mark.slow
@pytest.mark.timeout(240)
def test_quick_experiment_plans_in_reduced_coordinates_and_flies_the_plans(workdir, monkeypatch, capsys):
    """The CLI end to end on the coarse grid (the spin-up comes from the shared plant's cache)."""
    from input_design_ros.cli.main import main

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
