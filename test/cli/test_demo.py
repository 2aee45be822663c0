"""cli/demo.py: `input-design demo` end to end on the linear plant, fast: the summary a user reads,
the bag, the report, the flight's params file; a node killed in flight does not end the flight."""

import json
import signal
import subprocess
import threading
import time

import psutil
import pytest
import yaml
from support.cli import COMMAND, cli

pytestmark = pytest.mark.ros  # the demo graph: node processes over DDS


def test_fast_linear_demo_summary_bag_and_report(ros_env, tmp_path):
    out = tmp_path / "run"
    done = cli("demo", "--aircraft", "linear", "--fast", "--duration", "20", "--out", out, "--json", timeout=240)
    summary = json.loads(done.stdout)
    for key in ("epochs", "final_trace_gamma", "final_rmse", "solve_time_median_s", "solve_time_max_s",
                "commands_sent", "commands_outside_limits", "watchdog_takeovers", "samples_rejected",
                "envelope_breaches", "envelope_aborts", "abort_latency_samples_max", "stopped_by",
                "time_to_target_s", "truth_rmse", "excitation_outside_envelope", "aborts", "node_deaths",
                "prediction_ratio_median", "prediction_ratio_in_band", "prediction_ratios"):
        assert key in summary, key
    assert summary["epochs"] >= 4 and summary["commands_sent"] > 100
    # every plan but the last two is judged where it is reached (loop/streaming.py prediction_ratios)
    assert summary["prediction_ratios"] == summary["epochs"] - 2
    assert 0.0 <= summary["prediction_ratio_in_band"] <= 1.0 and summary["prediction_ratio_median"] > 0
    assert all(e["hold_trace_gamma"] > 0 and 0.0 <= e["amplitude"] <= 1.0 for e in summary["epoch_figures"])
    assert summary["commands_outside_limits"] == 0 and summary["watchdog_takeovers"] == 0
    assert summary["samples_rejected"] == 0 and summary["final_samples"] == 200
    assert summary["exit_codes"] == {"recorder": 0, "identifier": 0, "planner": 0, "sim_bridge": 0}
    assert summary["node_deaths"] == [] and summary["aborts"] == [] and summary["stopped_by"] == "duration"
    assert isinstance(summary["envelope_breaches"], int) and isinstance(summary["envelope_aborts"], int)
    assert (out / "bag" / "metadata.yaml").exists() and (out / "summary.json").exists()
    assert summary["params"] == str(out / "params.yaml") and (out / "params.yaml").exists()
    for figure in ("states_inputs.png", "uncertainty.png", "planned_vs_flown.png", "prediction.png", "summary.md"):
        assert (out / "report" / figure).stat().st_size > 1000, figure


@pytest.mark.parametrize("args, message", [
    (["-p", "horizon_step:=40"], "unknown parameter 'horizon_step' (did you mean 'horizon_steps'?)"),
    (["--params", "missing.yaml"], "cannot read params file missing.yaml"),
    (["--seed", "1", "-p", "seed:=2"], "--seed 1 and -p seed:=2 disagree"),
])
def test_a_params_mistake_exits_2_with_one_line_before_anything_starts(ros_env, tmp_path, args, message):
    out = tmp_path / "run"
    done = cli("demo", "--plant", "linear", "--fast", "--out", out, *args, check=False, timeout=60)
    assert done.returncode == 2, done.stderr
    assert message in done.stderr and "Traceback" not in done.stderr
    assert len(done.stderr.strip().splitlines()) == 1, done.stderr
    assert not out.exists()  # nothing started, nothing written


class _Demo:
    """``input-design demo ... --json`` as a subprocess whose stderr lines are read as they come."""

    def __init__(self, *args):
        self.proc = subprocess.Popen([*COMMAND, "demo", *map(str, args), "--json"], stdout=subprocess.PIPE,
                                     stderr=subprocess.PIPE, text=True)
        self.lines: list[str] = []
        self._stdout: list[str] = []
        self._readers = [threading.Thread(target=lambda: self.lines.extend(iter(self.proc.stderr.readline, "")),
                                          daemon=True),
                         threading.Thread(target=lambda: self._stdout.append(self.proc.stdout.read()), daemon=True)]
        for reader in self._readers:
            reader.start()
        self.nodes: list = []

    @property
    def stderr(self) -> str:
        return "".join(self.lines)

    def wait_for_line(self, start: str, timeout: float = 120.0) -> None:
        end = time.monotonic() + timeout
        while not any(line.startswith(start) for line in self.lines):
            assert self.proc.poll() is None, self.stderr
            assert time.monotonic() < end, f"no line {start!r} within {timeout:.0f} s:\n{self.stderr}"
            time.sleep(0.05)
        self.nodes = self.children()

    def children(self) -> list:
        try:
            return psutil.Process(self.proc.pid).children(recursive=True)
        except psutil.NoSuchProcess:
            return []

    def node(self, module: str):
        for child in self.nodes:
            try:
                if module in child.cmdline():
                    return child
            except psutil.NoSuchProcess:
                continue
        raise AssertionError(f"no {module} among {len(self.nodes)} children")

    def finish(self, timeout: float = 180.0) -> dict:
        """The summary the demo printed once it has ended by itself."""
        self.proc.wait(timeout=timeout)
        for reader in self._readers:
            reader.join(timeout=10)
        return json.loads("".join(self._stdout))

    def close(self) -> None:
        """Whatever is left is killed (the nodes run in their own process groups)."""
        if self.proc.poll() is None:
            for child in self.nodes or self.children():
                child.kill()
            self.proc.kill()
            self.proc.wait()
        for reader in self._readers:
            reader.join(timeout=10)
        self.proc.stdout.close()
        self.proc.stderr.close()


def _no_traceback_anywhere(demo: _Demo, out) -> None:
    assert "Traceback" not in demo.stderr, demo.stderr
    for log in (out / "logs").iterdir():
        assert "Traceback" not in log.read_text(errors="replace"), log.name


@pytest.mark.slow
def test_a_killed_planner_does_not_end_the_flight(ros_env, tmp_path):
    """kill -9 of the planner in flight: said once, the bridge's watchdog flies on to the end,
    the summary names the death, and no log holds a traceback (nor the demo's own output)."""
    out = tmp_path / "run"
    duration = 30.0
    demo = _Demo("--plant", "linear", "--fast", "--duration", duration, "--out", out, "--no-report",
                 "-p", "horizon_steps:=25", "-p", "seed:=3")
    try:
        demo.wait_for_line("epoch   1 ")  # two designed epochs in
        demo.node("input_design_ros.nodes.planner").kill()
        summary = demo.finish()
    finally:
        demo.close()
    assert demo.proc.returncode == 0, demo.stderr
    assert summary["sim_time_s"] == pytest.approx(duration)
    [death] = summary["node_deaths"]
    assert death["node"] == "planner" and death["returncode"] == -9
    assert 6.0 < death["sim_time_s"] < duration, demo.stderr
    assert summary["watchdog_takeovers"] >= 1 and summary["commands_outside_limits"] == 0
    assert summary["exit_codes"] == {"recorder": 0, "identifier": 0, "planner": -9, "sim_bridge": 0}
    # The identifier kept identifying under the stabiliser (not every sample: with nobody to
    # wait for, the lockstep bridge flies the rest faster than the identifier pairs them).
    assert summary["final_samples"] > 10 * death["sim_time_s"] + 100
    assert demo.stderr.count("demo: planner was killed by SIGKILL") == 1, demo.stderr
    _no_traceback_anywhere(demo, out)
    # What was flown: the -p values in the one params file every node was given.
    params = yaml.safe_load((out / "params.yaml").read_text())["/**"]["ros__parameters"]
    assert params["horizon_steps"] == 25 and params["seed"] == 3 and params["plant"]["kind"] == "example"
    assert summary["seed"] == 3 and summary["overrides"] == {"horizon_steps": 25, "seed": 3}
    starts = [e["start_s"] for e in summary["epoch_figures"][:2]]
    assert starts[1] - starts[0] == pytest.approx(2.5)  # 25 steps of 0.1 s


@pytest.mark.slow
def test_ctrl_c_twice_stops_the_graph_without_a_traceback_and_the_bag_is_closed(ros_env, tmp_path):
    """SIGINT to the demo alone (the nodes have their own process groups), then again while it
    stops: the nodes still running are killed but the recorder, which closes its bag."""
    out = tmp_path / "run"
    demo = _Demo("--plant", "linear", "--fast", "--duration", 120, "--out", out)
    try:
        demo.wait_for_line("epoch   1 ")
        demo.proc.send_signal(signal.SIGINT)
        time.sleep(0.3)
        demo.proc.send_signal(signal.SIGINT)
        summary = demo.finish(timeout=60)
    finally:
        demo.close()
    assert demo.proc.returncode == 130, demo.stderr
    assert "demo: interrupted; stopping the graph" in demo.stderr
    assert summary["stopped_by"] == "operator" and summary["sim_time_s"] < 120
    assert summary["exit_codes"]["recorder"] == 0 and "report" not in summary  # no report of an interrupted run
    assert (out / "bag" / "metadata.yaml").exists() and (out / "summary.json").exists()
    _no_traceback_anywhere(demo, out)
