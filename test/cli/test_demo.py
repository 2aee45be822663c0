"""cli/demo.py: `input-design demo` end to end on the linear plant, fast: the summary a user reads,
the bag, the report."""

import json

import pytest
from support.cli import cli

pytestmark = pytest.mark.ros  # the demo graph: node processes over DDS


def test_fast_linear_demo_summary_bag_and_report(ros_env, tmp_path):
    out = tmp_path / "run"
    done = cli("demo", "--aircraft", "linear", "--fast", "--duration", "20", "--out", out, "--json", timeout=240)
    summary = json.loads(done.stdout)
    for key in ("epochs", "final_trace_gamma", "final_rmse", "solve_time_median_s", "solve_time_max_s",
                "commands_sent", "commands_outside_limits", "watchdog_takeovers", "samples_rejected"):
        assert key in summary, key
    assert summary["epochs"] >= 4 and summary["commands_sent"] > 100
    assert summary["commands_outside_limits"] == 0 and summary["watchdog_takeovers"] == 0
    assert summary["samples_rejected"] == 0 and summary["final_samples"] == 200
    assert summary["exit_codes"] == {"recorder": 0, "identifier": 0, "planner": 0, "sim_bridge": 0}
    assert (out / "bag" / "metadata.yaml").exists() and (out / "summary.json").exists()
    for figure in ("states_inputs.png", "uncertainty.png", "planned_vs_flown.png", "prediction.png", "summary.md"):
        assert (out / "report" / figure).stat().st_size > 1000, figure
