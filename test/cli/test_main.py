"""cli/main.py: the `input-design` command line (identify, plan, example-data): the JSON contracts
and one-line errors."""

import csv
import json
import subprocess
import sys

import numpy as np
import pytest
from support.cli import cli

from input_design_ros.parameters import CONFIG_DIR

pytestmark = pytest.mark.ros  # the CLI as a subprocess, as a user runs it


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    path = tmp_path_factory.mktemp("data") / "ex.npz"
    cli("example-data", path, "--seconds", 30)
    return path


def test_identify_json_recovers_the_example_system(data):
    out = json.loads(cli("identify", data, "--json").stdout)
    truth = np.load(data)
    A, B = np.array(out["A"]), np.array(out["B"])
    assert A.shape == (4, 4) and B.shape == (4, 2)
    assert np.max(np.abs(A - truth["A_true"])) < 0.05
    assert np.max(np.abs(B - truth["B_true"])) < 0.05
    assert out["samples"] == 300
    # The statistics from their definitions (README: each signal divided by its range, no
    # offset), by numpy's lstsq rather than the package's QR path.
    X, U = truth["X"], truth["U"]
    Xs, Us = X / np.ptp(X, axis=1)[:, None], U / np.ptp(U, axis=1)[:, None]
    Z, Xn = np.vstack([Xs[:, :-1], Us]), Xs[:, 1:]
    theta = np.linalg.lstsq(Z.T, Xn.T, rcond=None)[0].T
    sigma2 = np.sum((Xn - theta @ Z) ** 2) / (4 * (300 - 6))
    trace_gamma = sigma2 * np.trace(np.linalg.inv(Z @ Z.T))
    assert out["sigma2"] == pytest.approx(sigma2, rel=1e-8)
    assert out["trace_gamma"] == pytest.approx(trace_gamma, rel=1e-8)
    assert out["trace_cov"] == pytest.approx(4 * trace_gamma, rel=1e-8)
    assert out["rmse"] == pytest.approx(np.sqrt(trace_gamma / 6), rel=1e-8)
    assert out["state_names"] == ["x1", "x2", "v1", "v2"]
    assert "A =" in cli("identify", data).stdout


def test_identify_csv_selects_columns(data, tmp_path):
    d = np.load(data)
    X, U = d["X"], d["U"]
    path = tmp_path / "log.csv"
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["time", "x1", "x2", "v1", "v2", "f1", "f2", "unused"])
        for t in range(X.shape[1]):
            u = U[:, t] if t < U.shape[1] else [0.0, 0.0]
            w.writerow([t * 0.1, *X[:, t], *u, 7])
    csv_fit = json.loads(cli("identify", path, "--states", "x1,x2,v1,v2", "--controls", "f1,f2", "--json").stdout)
    npz_fit = json.loads(cli("identify", data, "--json").stdout)
    np.testing.assert_allclose(csv_fit["A"], npz_fit["A"], rtol=1e-6, atol=1e-9)
    bad = cli("identify", path, "--states", "x1,speed", "--controls", "f1", check=False)
    assert bad.returncode != 0 and "no column(s) speed" in bad.stderr
    assert len(bad.stderr.strip().splitlines()) == 1


def test_plan_json_contract_and_determinism(data):
    cfg = CONFIG_DIR / "example_planner.yaml"
    out = json.loads(cli("plan", data, "--config", cfg, "--json").stdout)
    H, m, n = 30, 2, 4
    assert out["method"] == "sdp" and out["status"] in ("optimal", "max_iters")
    u, x = np.array(out["u"]), np.array(out["x"])
    assert u.shape == (H, m) and x.shape == (H + 1, n)
    np.testing.assert_allclose(x[0], np.load(data)["X"][:, -1])
    assert np.all(np.abs(u) <= 1.0 + 1e-12)
    assert np.all(np.abs(np.diff(u, axis=0)) <= 0.6 + 1e-12)
    assert out["objective"] < out["current_objective"]
    for key in ("solve_time_s", "iterations"):
        assert key in out
    again = json.loads(cli("plan", data, "--config", cfg, "--json").stdout)
    assert again["u"] == out["u"]
    base = json.loads(cli("plan", data, "--config", cfg, "--method", "multisine", "--json").stdout)
    assert base["method"] == "multisine" and base["objective"] > out["objective"]


@pytest.mark.parametrize("args, message", [
    (["identify", "missing.npz"], "no such file"),
    (["identify", "notes.txt"], "unsupported data file"),
    (["plan", "DATA", "--config", "missing.yaml"], "cannot read config"),
])
def test_errors_are_one_line(data, tmp_path, args, message):
    (tmp_path / "notes.txt").write_text("x")
    args = [str(data) if a == "DATA" else (str(tmp_path / a) if a.endswith((".npz", ".txt")) else a) for a in args]
    proc = cli(*args, check=False)
    assert proc.returncode == 2
    assert message in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1


def test_rank_deficient_data_is_explained(tmp_path):
    X = np.random.default_rng(0).normal(size=(2, 41))
    U = np.full((1, 40), 0.5)
    path = tmp_path / "const.npz"
    np.savez(path, X=X, U=U, control_names=np.array(["elevator"]))
    proc = cli("identify", path, check=False)
    assert proc.returncode == 2 and "constant: elevator" in proc.stderr


def test_python_dash_m_runs_the_same_command(data):
    """``python -m input_design_ros.cli`` (the package's __main__) is the console script's command."""
    via_m = subprocess.run([sys.executable, "-m", "input_design_ros.cli", "identify", str(data), "--json"],
                           capture_output=True, text=True, timeout=300)
    assert via_m.returncode == 0, via_m.stderr
    assert json.loads(via_m.stdout) == json.loads(cli("identify", data, "--json").stdout)
