"""The graph as a user runs it: real node processes over real DDS, in fast (lockstep) mode on
the known linear plant, every message recorded; then the bag read back offline."""

from __future__ import annotations

import json
import time

import numpy as np
import pytest
from support.cli import cli as run_cli
from support.ros_graph import DT_NS, LINEAR, Graph, joint_states, last_status, private_env

from input_design_ros.bag import BagReader
from input_design_ros.bag.samples import read_samples, recorded_models
from input_design_ros.config import command_limits, load_params, with_plant_info
from input_design_ros.design.slew import within
from input_design_ros.identification.least_squares import fit_least_squares
from input_design_ros.plants.two_mass import two_mass_model

pytestmark = pytest.mark.ros

DURATION = 20.0  # simulated seconds: 6 s initial flight, then 30-sample epochs at 10 Hz


def fly(graph: Graph, folder, seed: int = 0, duration: float = DURATION):
    """recorder, identifier, planner, then the lockstep bridge for ``duration``; stop in order."""
    graph.start("recorder", use_sim_time=True, bag_path=str(folder / "bag"))
    graph.start("identifier", use_sim_time=True, save_dir=str(folder))
    graph.start("planner", use_sim_time=True, seed=seed)
    graph.start("sim_bridge", mode="lockstep", duration_s=duration, seed=seed, wait_for_subscribers=3)
    assert graph.wait("sim_bridge", 120) == 0, graph.log("sim_bridge")
    for name in ("planner", "identifier", "recorder"):
        assert graph.stop(name) == 0, graph.log(name)
    return folder / "bag"


def flight(folder, seed=0):
    graph = Graph(private_env(folder), folder)
    try:
        return fly(graph, folder, seed), graph
    finally:
        graph.close()


@pytest.fixture(scope="module")
def flown(tmp_path_factory):
    """One recorded fast flight shared by the tests that only read it."""
    return flight(tmp_path_factory.mktemp("flight"))


def test_the_loop_closes_and_the_estimate_converges_to_the_truth(flown):
    bag, graph = flown
    assert "epoch 3" in graph.log("planner"), graph.log("planner")
    models = recorded_models(bag)
    assert len(models) > 100
    truth = np.hstack(two_mass_model())
    # 200 samples of the noisy (sigma 0.01) plant: within a few standard errors of the truth,
    # and closer than the first fit.
    assert np.max(np.abs(models[-1][1] - truth)) < 0.05
    assert np.abs(models[-1][1] - truth).mean() < np.abs(models[0][1] - truth).mean()


def test_no_streamed_command_leaves_its_limits(flown):
    bag, _ = flown
    applied = {stamp: u for stamp, _, u in joint_states(bag, "/aircraft/applied_controls")}
    commands = [c for c in joint_states(bag, "/aircraft/controls") if c[2].size]  # not the releases
    assert len(commands) > 100
    info = {"u_min": [-1.0, -1.0], "u_max": [1.0, 1.0]}  # the example plant's own limits
    lo, hi, delta = command_limits(with_plant_info(load_params(LINEAR, "planner"), info), ["f1", "f2"], 0.1)
    for stamp, names, u in commands:
        assert names == ["f1", "f2"]
        assert within(u, applied.get(stamp - DT_NS), lo, hi, delta), (stamp, u, applied.get(stamp - DT_NS))
    # ... and the bridge, which checks every command it receives against the same limits, agrees.
    bridge = last_status(bag, "input_design: sim_bridge")
    assert int(bridge["commands_outside_limits"]) == 0 and int(bridge["received"]) > 100
    assert int(bridge["watchdog_takeovers"]) == 0 and int(bridge["commands_rejected"]) == 0


def test_identify_bag_equals_the_identifiers_last_published_model(flown):
    bag, _ = flown
    got = read_samples(bag)
    est = got.session.estimate()
    live = recorded_models(bag)[-1][1]
    np.testing.assert_allclose(est.theta, live, rtol=1e-9, atol=1e-12)
    # The online estimate equals a batch QR fit of the samples it accepted, in its coordinates.
    data = got.session.data()
    sc = est.scaling
    batch = fit_least_squares(sc.x(data["X"]), sc.u(data["U"]), sc.x(data["Xnext"]))
    np.testing.assert_allclose(np.hstack(sc.model_to_data(batch.A, batch.B)), live, rtol=1e-9, atol=1e-12)
    assert got.counts["samples"] == data["X"].shape[1] == int(round(DURATION / 0.1))
    assert last_status(bag, "input_design: identifier")["rejected"] == "0"


def test_two_fast_runs_with_the_same_seed_fly_the_same_states(flown, tmp_path):
    bag, _ = flown
    again, _ = flight(tmp_path, seed=0)
    a, b = joint_states(bag, "/aircraft/state"), joint_states(again, "/aircraft/state")
    assert len(a) == len(b) == int(round(DURATION / 0.1)) + 1
    for (sa, na, xa), (sb, nb, xb) in zip(a, b):
        assert sa == sb and na == nb
        np.testing.assert_array_equal(xa, xb)


def test_replay_into_an_identifier_reaches_the_live_estimate(flown, tmp_path):
    """The recorded state, inputs and plant description, replayed on /clock at 4x into a fresh
    identifier: it ends where the live identifier ended."""
    bag, _ = flown
    graph = Graph(private_env(tmp_path), tmp_path)
    try:
        graph.start("identifier", use_sim_time=True)
        graph.start("recorder", use_sim_time=True, bag_path=str(tmp_path / "bag"), topics_regex="^/input_design/model$")
        graph.start("replay", bag_path=str(bag), rate=4.0, wait_for_subscribers=1,
                    topics="[/aircraft/state, /aircraft/applied_controls, /aircraft/plant_info]")
        assert graph.wait("replay", 60) == 0, graph.log("replay")
        for name in ("identifier", "recorder"):
            assert graph.stop(name) == 0, graph.log(name)
    finally:
        graph.close()
    replayed = recorded_models(tmp_path / "bag")[-1][1]
    np.testing.assert_allclose(replayed, recorded_models(bag)[-1][1], rtol=1e-9, atol=1e-12)
    assert "replayed 402 messages" in graph.log("replay")  # 201 states, 200 inputs, 1 plant_info


@pytest.mark.parametrize("executable", ["sim_bridge", "identifier", "planner", "recorder", "replay"])
def test_every_node_starts_from_a_params_file_and_stops_cleanly(executable, flown, tmp_path):
    bag, _ = flown
    extra = {"recorder": {"bag_path": str(tmp_path / "new_bag")}, "replay": {"bag_path": str(bag), "loop": True},
             "sim_bridge": {"startup_wait_s": 0.0}}.get(executable, {})
    graph = Graph(private_env(tmp_path), tmp_path)
    try:
        graph.start(executable, **extra)
        time.sleep(3.0)
        assert graph.alive(executable), graph.log(executable)
        assert graph.stop(executable) == 0, graph.log(executable)
    finally:
        graph.close()
    assert "Traceback" not in graph.log(executable)


def test_a_bad_params_file_is_one_line_and_status_2(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("/**:\n  ros__parameters:\n    horizon_steps: 30\n    method: fastest\n")
    graph = Graph(private_env(tmp_path), tmp_path, params_file=bad)
    try:
        graph.start("planner")
        assert graph.wait("planner", 30) == 2
    finally:
        graph.close()
    assert graph.log("planner").strip().splitlines()[-1].startswith("planner: error: method must be one of")


def test_every_recorded_message_decodes_through_independent_readers(flown):
    """The recorder's bag of a real flight (every type the graph publishes) through rosbags'
    strict reader and mcap-ros2-support's schema decoder, message for message."""
    from mcap_ros2.reader import read_ros2_messages
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore

    bag, _ = flown
    store = get_typestore(Stores.ROS2_JAZZY)
    ours = {}
    with BagReader(bag) as reader:
        for msg in reader.messages():
            ours.setdefault(msg.topic, []).append(msg)
    with Reader(bag) as rb:
        counts = {}
        for connection, timestamp, raw in rb.messages():
            mine = ours[connection.topic][counts.get(connection.topic, 0)]
            counts[connection.topic] = counts.get(connection.topic, 0) + 1
            assert bytes(raw) == mine.data and timestamp == mine.log_time_ns
            store.deserialize_cdr(raw, connection.msgtype)  # strict: raises on any byte too many
        assert counts == {t: len(m) for t, m in ours.items()}
    types = {m[0].type for m in ours.values() if m}
    assert {"sensor_msgs/msg/JointState", "std_msgs/msg/Float64MultiArray", "trajectory_msgs/msg/JointTrajectory",
            "std_msgs/msg/String", "diagnostic_msgs/msg/DiagnosticArray", "rosgraph_msgs/msg/Clock"} <= types
    mcap_files = sorted(bag.glob("*.mcap"))
    decoded = sum(1 for f in mcap_files for _ in read_ros2_messages(str(f)))
    assert decoded == sum(len(m) for m in ours.values())


def test_plan_and_export_a_bag_from_the_command_line(flown, tmp_path):
    bag, _ = flown

    def cli(*args):
        return run_cli(*args, timeout=120).stdout

    plan = json.loads(cli("plan", bag, "--config", LINEAR, "--method", "lp", "--json"))
    assert np.array(plan["u"]).shape == (30, 2) and plan["status"] in ("optimal", "max_iters")
    assert np.all(np.abs(plan["u"]) <= 1.0 + 1e-12)
    cli("export", bag, "--out", tmp_path / "flight.npz")
    from_npz = json.loads(cli("identify", tmp_path / "flight.npz", "--config", LINEAR, "--json"))
    from_bag = json.loads(cli("identify", bag, "--json"))
    # The NPZ path freezes its scaling from all samples, the bag path from the first
    # min_samples (as the identifier does); [A B] in data units agree to rounding.
    np.testing.assert_allclose(from_npz["A"], from_bag["A"], rtol=1e-8, atol=1e-10)
    assert from_bag["pairing"]["samples"] == from_npz["samples"] == 200
    cli("export", bag, "--out", tmp_path / "flight.csv")
    assert len((tmp_path / "flight.csv").read_text().splitlines()) == 201


def test_a_recorder_never_overwrites_a_bag(flown, tmp_path):
    bag, _ = flown
    graph = Graph(private_env(tmp_path), tmp_path)
    try:
        graph.start("recorder", bag_path=str(bag))
        assert graph.wait("recorder", 30) == 2
    finally:
        graph.close()
    last = graph.log("recorder").strip().splitlines()[-1]
    assert last.startswith("recorder: error:") and str(bag) in last
