"""The `input-design` command line: the JSON contracts and one-line errors."""

import csv
import json
import subprocess
import sys

import numpy as np
import pytest

from input_design_ros.experiments import CONFIG_DIR


def cli(*args, check=True):
    proc = subprocess.run([sys.executable, "-m", "input_design_ros.cli", *map(str, args)],
                          capture_output=True, text=True, timeout=300)
    if check and proc.returncode != 0:
        raise AssertionError(f"exit {proc.returncode}: {proc.stderr}")
    return proc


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
