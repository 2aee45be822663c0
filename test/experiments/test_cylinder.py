"""experiments/cylinder.py and reports/cylinder.py: `experiment cylinder --quick` plans in
reduced coordinates, flies the plans, and its report re-summarises to the same numbers."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from support.cylinder import quick_cylinder

from input_design_ros.experiments.cylinder import forcing_phase, paper_forcing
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
    # the planners keep validity_delta_max (config/cylinder.yaml), the baselines delta_max
    assert np.all(np.abs(np.diff(np.asarray(by["sdp"]["u"])[:, 0])) <= 0.05 + 1e-9)
    assert by["sdp"]["phase"] == 0.0  # seed 0: the paper's forcing
    for png in ("cylinder_inputs.png", "cylinder_prediction.png"):
        assert (out / png).stat().st_size > 10_000
    # `report DIR` re-summarises the folder to the same numbers
    assert main(["report", str(out), "--json"]) == 0
    again = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert again["methods"] == summary["methods"]


def test_runs_differ_in_the_initial_forcing_s_phase():
    """Seed 0 flies the paper's forcing; other seeds spread round the circle, so runs differ in
    their initial data (the flow itself is deterministic)."""
    assert forcing_phase(0) == 0.0
    phases = [forcing_phase(s) for s in range(1, 8)]
    assert all(0.0 < p < 2 * math.pi for p in phases) and len({round(p, 6) for p in phases}) == 7
    t = np.linspace(0.0, 50.0, 11)
    np.testing.assert_allclose(paper_forcing(t), 8 * math.pi * np.sin(0.125 * t))
    np.testing.assert_allclose(paper_forcing(t, 1.0), 8 * math.pi * np.sin(0.125 * t + 1.0))
