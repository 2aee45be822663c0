"""The planner node when its solver misbehaves: it raises, or it is slower than an epoch.  The
node (in this process, so its solver can be replaced) flies against a real bridge process over
DDS in real time; it must hold a safe input, say so, and go on."""

from __future__ import annotations

import threading
import time

import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from support.ros_graph import LINEAR, Graph, Probe, spin_until

from input_design_ros.nodes import planner as planner_node

pytestmark = pytest.mark.ros


@pytest.fixture
def planner(ros_env, tmp_path, request):
    """A Planner node in this process whose _solve is replaced by request.param."""
    rclpy.init(args=["--ros-args", "--params-file", str(LINEAR), "-p", "method:=lp"])
    node = planner_node.Planner()
    node._solve = request.param.__get__(node)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    stop = threading.Event()

    def spin():
        while not stop.is_set():
            executor.spin_once(timeout_sec=0.05)

    thread = threading.Thread(target=spin)
    thread.start()
    graph = Graph(ros_env, tmp_path)
    probe = Probe(rclpy.get_default_context())
    try:
        yield node, graph, probe
    finally:
        stop.set()
        thread.join(timeout=10)
        graph.close()
        probe.close()
        node.close()
        node.destroy_node()
        rclpy.try_shutdown()


def raising(self, request):
    raise FloatingPointError("injected solver failure")


def slow(self, request):
    time.sleep(2.0)  # 20 samples at 10 Hz: well beyond one sample, within max_hold (one 3 s epoch)
    return planner_node.Planner._solve(self, request)


@pytest.mark.parametrize("planner", [raising], indirect=True)
def test_a_raising_solver_holds_the_last_input_and_goes_on(planner):
    node, graph, probe = planner
    graph.start("sim_bridge", mode="real_time", real_time_factor=1.0, wait_for_subscribers=1)
    spin_until(probe.spin, lambda: node.streamer is not None and len(node.streamer.records) >= 2, 40,
               "two epochs", lambda: graph.log("sim_bridge"))
    rec = node.streamer.records[0]
    assert rec.status == "solver_error" and "injected solver failure" in rec.message and not rec.feasible
    held = [u for _, u in probe.commands if u][-5:]
    assert all(u == held[0] for u in held)  # a held input, the same every sample
    probe.spin(1.5)
    assert probe.value("sim_bridge", "commands_outside_limits") == 0
    assert probe.value("sim_bridge", "watchdog_takeovers") == 0
    assert probe.levels.get("planner") == b"\x01"  # WARN: the plan is not a designed one
    assert graph.alive("sim_bridge")


@pytest.mark.parametrize("planner", [slow], indirect=True)
def test_a_slow_solver_holds_a_safe_input_then_flies_the_late_plan(planner):
    node, graph, probe = planner
    graph.start("sim_bridge", mode="real_time", real_time_factor=1.0, wait_for_subscribers=1)
    spin_until(probe.spin, lambda: node.streamer is not None and len(node.streamer.records) >= 1, 40,
               "the first (late) epoch", lambda: graph.log("sim_bridge"))
    rec = node.streamer.records[0]
    assert rec.late_samples >= 15  # 2 s at 10 Hz, held
    assert node.streamer.counts["held_samples"] >= 15 and node.streamer.counts["limited"] == 0
    probe.spin(1.5)
    assert probe.value("sim_bridge", "commands_outside_limits") == 0
    assert probe.value("sim_bridge", "watchdog_takeovers") == 0
