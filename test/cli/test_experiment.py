"""cli/experiment.py: `input-design experiment` on the example plant: its JSON summary, CSV and figures."""

import csv
import json

import numpy as np
import pytest
from support.cli import cli

pytestmark = pytest.mark.ros  # the CLI as a subprocess, as a user runs it


def test_experiment_smoke_json(tmp_path):
    proc = cli("experiment", "example", "--runs", 2, "--methods", "sdp,lp,multisine,random",
               "--jobs", 1, "--out", tmp_path, "--json")
    out = json.loads(proc.stdout)
    assert out["aircraft"] == "example" and out["runs"] == 2
    for m in ("sdp", "lp", "multisine", "random"):
        e = out["methods"][m]
        for key in ("objective_median", "objective_iqr", "rmse_truth_median", "solve_time_median_s"):
            assert np.isfinite(e[key])
        assert e["objective_median"] > 0 and e["rmse_truth_median"] > 0
    # The designed inputs beat the baselines on the objective they minimise (each run pairs
    # the same initial data), and the CSV holds one row per run and method.
    obj = {m: out["methods"][m]["objective_median"] for m in ("sdp", "lp", "multisine", "random")}
    assert obj["sdp"] < obj["multisine"] and obj["sdp"] < obj["random"]
    with (tmp_path / "runs.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert sorted((r["run"], r["method"]) for r in rows) == sorted(
        (str(run), m) for run in range(2) for m in ("sdp", "lp", "multisine", "random"))
    assert "sdp_vs_multisine" in out["tests"]
    assert json.loads((tmp_path / "summary.json").read_text())["methods"].keys() == out["methods"].keys()
    for f in ("runs.csv", "summary.md", "summary.json", "inputs.png", "objective_box.png", "solve_time_box.png"):
        assert (tmp_path / f).exists()
