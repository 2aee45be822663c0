"""Faults and bad input with real processes: a killed planner, a silent bridge, malformed
messages, a recorder killed mid-flight.  No node may die of them; each is counted or said."""

from __future__ import annotations

import signal

import numpy as np
import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticStatus
from support.ros_graph import Graph, Probe, spin_until

from input_design_ros.bag import BagReader
from input_design_ros.nodes import messages as M

pytestmark = pytest.mark.ros

# Real time, sped up: 10 Hz of simulated time at 4x (the example plant, 6 s initial flight);
# the other nodes follow the bridge's /clock.
FAST_WALL = {"mode": "real_time", "real_time_factor": 4.0}


@pytest.fixture
def probe(ros_env):
    context = rclpy.Context()
    rclpy.init(context=context)
    p = Probe(context)
    yield p
    p.close()
    rclpy.try_shutdown(context=context)


@pytest.fixture
def graph(ros_env, tmp_path):
    g = Graph(ros_env, tmp_path)
    yield g
    g.close()


def start_graph(graph, probe, **bridge):
    graph.start("identifier", use_sim_time=True)
    graph.start("planner", use_sim_time=True)
    graph.start("sim_bridge", wait_for_subscribers=3, **{**FAST_WALL, **bridge})
    spin_until(probe.spin, lambda: probe.value("planner", "epoch", -1) >= 1, 60, "the planner's second epoch",
               lambda: graph.log("planner") + graph.log("sim_bridge"))


def test_killed_planner_hands_control_to_the_stabiliser_and_the_bridge_flies_on(graph, probe):
    start_graph(graph, probe)
    assert probe.value("sim_bridge", "watchdog_takeovers") == 0
    graph.procs["planner"].kill()  # SIGKILL: no release, no goodbye
    graph.wait("planner", 10)
    n_states = len(probe.states)
    spin_until(probe.spin, lambda: probe.value("sim_bridge", "watchdog_takeovers", 0) >= 1, 10,
               "the watchdog takeover", lambda: graph.log("sim_bridge"))
    probe.spin(1.0)
    assert len(probe.states) > n_states + 10, "the bridge keeps publishing"
    assert graph.alive("sim_bridge") and graph.alive("identifier")
    assert probe.value("sim_bridge", "watchdog_takeovers") == 1
    assert probe.value("sim_bridge", "commands_outside_limits") == 0


def test_silent_bridge_is_noticed_and_the_graph_recovers_when_it_returns(graph, probe):
    start_graph(graph, probe)
    graph.procs["sim_bridge"].kill()
    graph.wait("sim_bridge", 10)
    spin_until(probe.spin, lambda: probe.levels.get("planner") == DiagnosticStatus.STALE
               and probe.levels.get("identifier") == DiagnosticStatus.STALE, 10, "STALE diagnostics")
    n_commands = len(probe.commands)
    probe.spin(1.0)
    assert len(probe.commands) == n_commands, "no streaming to a silent vehicle"
    assert "vehicle is silent" in graph.log("planner") and "vehicle is silent" in graph.log("identifier")
    graph.start("sim_bridge_again", "sim_bridge", **FAST_WALL)
    spin_until(probe.spin, lambda: probe.levels.get("planner") == DiagnosticStatus.OK
               and len([c for c in probe.commands[n_commands:] if c[1]]) > 20, 30, "commands again",
               lambda: graph.log("planner"))
    assert graph.alive("planner") and graph.alive("identifier")
    # The restart is a new stream (its stamps jump back) or a gap - never a sample across it.
    # The identifier says so in its next diagnostics (once a second), which may trail the commands.
    spin_until(probe.spin, lambda: probe.value("identifier", "gaps", 0) + probe.value("identifier", "time_jumps", 0)
               >= 1, 5, "the identifier to count the restart", lambda: str(probe.status.get("identifier")))


def test_malformed_states_and_commands_are_rejected_and_counted(graph, probe):
    start_graph(graph, probe)
    node = probe.node
    pub_state = node.create_publisher(M.JointState, M.STATE, M.STREAM_QOS)
    pub_cmd = node.create_publisher(M.JointState, M.COMMANDS, M.STREAM_QOS)
    spin_until(probe.spin, lambda: pub_state.get_subscription_count() >= 2 and pub_cmd.get_subscription_count() >= 1,
               10, "the injectors to match")
    spin_until(probe.spin, lambda: "identifier" in probe.status, 10, "the identifier's diagnostics")
    rejected_before = probe.value("identifier", "rejected")
    now = probe.states[-1][0]  # the vehicle's (simulated) time
    names = ["x1", "x2", "v1", "v2"]
    for msg in (M.joint_state(now, names, [np.nan, 0, 0, 0]),          # NaN
                M.joint_state(now, ["x1", "speed"], [0.0, 0.0]),       # names that do not cover the states
                M.joint_state(now, names, [0.0, 0.0]),                 # wrong size
                M.joint_state(now + 10 * 10**9, names, [0, 0, 0, 0]),  # from the future
                M.joint_state(now - 500_000_000, names, [0, 0, 0, 0])):  # older than the last state
        pub_state.publish(msg)
    sample = probe.states[-1][0]
    for msg in (M.joint_state(sample, ["f1", "rudder"], [0.0, 0.0]),       # unknown name
                M.joint_state(sample, ["f1", "f2"], [np.nan, 0.0]),        # NaN
                M.joint_state(sample, ["f1"], [0.0]),                      # wrong size
                M.joint_state(sample + 60 * 10**9, ["f1", "f2"], [0.0, 0.0])):  # from the future
        pub_cmd.publish(msg)
    # Each reason counted (a loaded machine may add others, e.g. a late command going stale).
    ident_reasons = {"malformed": 1, "name_mismatch": 2, "future": 1, "out_of_order": 1}
    bridge_reasons = ("unknown_names", "not_finite", "wrong_size", "future")
    spin_until(probe.spin, lambda: all(probe.value("identifier", r, 0) >= n for r, n in ident_reasons.items())
               and all(probe.value("sim_bridge", r, 0) >= 1 for r in bridge_reasons), 10,
               "every rejection to be counted by its reason", lambda: str(probe.status))
    assert probe.value("identifier", "rejected") >= rejected_before + 5
    bridge = probe.status["sim_bridge"]
    assert int(bridge["commands_outside_limits"]) == 0
    for name in ("identifier", "planner", "sim_bridge"):
        assert graph.alive(name), graph.log(name)
    assert "rejected" in graph.log("identifier") and "command rejected" in graph.log("sim_bridge")


def _flushed_states(path) -> int:
    """States already on disk in a bag that is still being written (0 before its first chunk)."""
    if not any(path.glob("*.mcap")):
        return 0
    with BagReader(path) as reader:
        return sum(1 for _ in reader.messages(topics=["/aircraft/state"]))


def test_recorder_killed_mid_flight_leaves_a_readable_bag(graph, probe, tmp_path):
    graph.start("recorder", bag_path=str(tmp_path / "bag"))
    graph.start("sim_bridge", wait_for_subscribers=2, **FAST_WALL)
    # Killed once states are on disk (the recorder flushes each second of wall time; on a loaded
    # machine 100 states can come before the first flush).  How much is lost after the last
    # flush depends on the machine's speed, so it is not asserted; what was on disk must stay.
    flushed = [0]

    def ready():
        if len(probe.states) < 100:
            return False
        flushed[0] = _flushed_states(tmp_path / "bag")
        return flushed[0] > 0

    spin_until(probe.spin, ready, 60, "states in the recorder's bag")
    graph.procs["recorder"].send_signal(signal.SIGKILL)
    graph.wait("recorder", 10, probe.spin)
    probe.spin(0.2)
    with BagReader(tmp_path / "bag") as reader:
        recorded = [int(m.publish_time_ns) for m in reader.messages(topics=["/aircraft/state"])]
        assert reader.truncated  # never closed: no summary, no metadata.yaml
    assert flushed[0] <= len(recorded) <= len(probe.states), (flushed[0], len(recorded), len(probe.states))
    assert recorded == sorted(recorded)


def test_sigint_closes_the_bag_with_every_received_message(graph, probe, tmp_path):
    graph.start("recorder", bag_path=str(tmp_path / "bag"))
    graph.start("sim_bridge", wait_for_subscribers=2, duration_s=8.0, **FAST_WALL)
    graph.wait("sim_bridge", 60, probe.spin)
    probe.spin(0.5)
    assert graph.stop("recorder") == 0
    with BagReader(tmp_path / "bag") as reader:
        assert not reader.truncated
        states = list(reader.messages(topics=["/aircraft/state"]))
    assert len(states) == len(probe.states) == 81  # 8 s at 10 Hz and the first sample
    assert "closed" in graph.log("recorder")
