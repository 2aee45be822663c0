"""Each abort path of the planner's flight-test supervision with real processes over DDS: the
planner and the lockstep bridge flying the example two-mass plant, a probe in this process
listening to states, commands, /diagnostics and the abort events, and calling the services;
each flight in a ROS domain and a namespace of its own.

The flights are lockstep, so what the planner decides is the same on every run; each test
still asserts the rule (a release for every sample it governs, the figures that say so), not
the particular samples of one run.
"""

from __future__ import annotations

import signal
import subprocess
import uuid
from pathlib import Path

import numpy as np
import pytest
import rclpy
import yaml
from diagnostic_msgs.msg import DiagnosticArray
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from std_srvs.srv import SetBool, Trigger
from support.ros_graph import DT_NS, MODULES, Graph, Probe, spin_until

from input_design_ros.loop import supervisor as S
from input_design_ros.nodes import messages as M
from input_design_ros.nodes.demo_graph import NodeSpec

pytestmark = [pytest.mark.ros, pytest.mark.slow]

STATES = ["x1", "x2", "v1", "v2"]
CONTROLS = ["f1", "f2"]
TRIM = np.zeros(4)  # the example plant's x_trim (its plant_info)
INITIAL_S = 2.0  # the bridge's initial flight; the planner's first fit and epoch come at its end
DURATION = 20.0  # simulated seconds of the flights that run to their end
LONG = 600.0  # the flights a test stops itself (a bound it never reaches)
# An envelope about trim the planner's full-amplitude epochs leave (its inputs swing the masses
# to |x| ~ 0.9) and the initial flight (excitation 0.3, |x| < 0.1) does not; speeds unlimited.
X_MIN = [-0.4, -0.4, -10.0, -10.0]
X_MAX = [0.4, 0.4, 10.0, 10.0]
LO, HI = TRIM + np.array(X_MIN), TRIM + np.array(X_MAX)


def outside(x) -> bool:
    x = np.asarray(x, float)
    return bool(np.any((x < LO) | (x > HI)))


def params_file(folder: Path, **planner) -> Path:
    """The example plant (config/example.yaml) with a 2 s initial flight and the first fit after
    20 samples; ``planner`` only for the planner (the bridge keeps no envelope of its own)."""
    common = {"plant": {"kind": "example", "noise_std": 0.01},
              "initial_flight": {"seconds": INITIAL_S, "excitation": 0.3},
              "horizon_steps": 30, "u_min": [-1.0, -1.0], "u_max": [1.0, 1.0], "f_max_hz": 1.0,
              "method": "sdp", "seed": 0, "min_samples": 20}
    doc = {"/**": {"ros__parameters": common}, "/**/planner": {"ros__parameters": planner}}
    path = folder / "params.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


def remaps(ns: str) -> list[str]:
    """Everything in namespace ``ns``, /clock and /diagnostics too: two runs that drew the same
    ROS domain (1 in 101) stay apart, which a lockstep flight on sim time must."""
    return ["-r", f"__ns:={ns}", "-r", f"{M.CLOCK}:={ns}{M.CLOCK}", "-r", f"{M.DIAGNOSTICS}:={ns}{M.DIAGNOSTICS}"]


class NamespacedGraph(Graph):
    """support.ros_graph.Graph, its nodes in one namespace."""

    def __init__(self, env, folder, params_file, ns: str):
        super().__init__(env, folder, params_file)
        self.ns = ns

    def start(self, name: str, executable: str | None = None, **overrides) -> subprocess.Popen:
        executable = executable or name
        command = NodeSpec(executable, MODULES[executable], overrides).command(self.params_file) + remaps(self.ns)
        self._logs[name] = log = self.folder / f"{name}.log"
        with open(log, "ab") as f:
            self.procs[name] = subprocess.Popen(command, stdout=f, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                                env=self.env)
        return self.procs[name]


class Flight:
    """The planner and the lockstep bridge as processes; the probe (states, commands,
    diagnostics), the abort events and the services in this process; all in a namespace of
    their own (services: ``{ns}/planner/abort``, ...)."""

    def __init__(self, env, folder):
        self.env, self.folder = env, folder
        self.ns = f"/flight_{uuid.uuid4().hex[:8]}"
        self.context = rclpy.Context()
        rclpy.init(context=self.context, args=["--ros-args", *remaps(self.ns)])
        self.probe = Probe(self.context)
        self.events: list[dict] = []
        node = self.probe.node
        self._abort_sub = node.create_subscription(String, M.ABORT, lambda m: self.events.append(
            M.parse_yaml_string(m)), M.EVENTS_QOS)
        self.levels: list[bytes] = []  # every level the planner's status had, in order
        self._diag_sub = node.create_subscription(DiagnosticArray, M.DIAGNOSTICS, self._diag, M.VIEW_QOS)
        self.pilot = node.create_publisher(JointState, M.PILOT, M.STREAM_QOS)
        self.graph: NamespacedGraph | None = None

    def _diag(self, msg) -> None:
        self.levels += [s.level for s in msg.status if s.name == "input_design: planner"]

    def flying_level(self) -> bytes:
        """The planner's last level before the vehicle went silent (STALE once the flight ended)."""
        return [lv for lv in self.levels if lv != M.STALE][-1]

    def logs(self) -> str:
        return "" if self.graph is None else self.graph.log("planner")[-4000:] + self.graph.log("sim_bridge")[-2000:]

    def fly(self, duration: float = DURATION, **planner) -> None:
        """Start the planner, wait until this probe hears its topics, then the bridge."""
        self.graph = NamespacedGraph(self.env, self.folder, params_file(self.folder, **planner), self.ns)
        self.graph.start("planner", use_sim_time=True)
        topics = {f"{self.ns}/{t.lstrip('/')}" for t in (M.COMMANDS, M.ABORT, M.DIAGNOSTICS)}

        def matched():
            subs = [s for s in self.probe.node.subscriptions if s.topic_name in topics]
            return {s.topic_name for s in subs} == topics \
                and all(s.get_publisher_count() >= 1 for s in subs) and self.pilot.get_subscription_count() >= 1

        # A reader that missed the planner's writer would hear none of its commands (volatile).
        spin_until(self.probe.spin, matched, 30, "the probe to match the planner's topics", self.logs)
        self.graph.start("sim_bridge", mode="lockstep", duration_s=duration, wait_for_subscribers=2)
        spin_until(self.probe.spin, lambda: self.probe.value("planner", "epoch", -1) >= 0, 60,
                   "the planner's first epoch", self.logs)

    def land(self) -> dict:
        """Wait for the bridge to end its DURATION, then for the planner's figures of every state."""
        assert self.graph.wait("sim_bridge", 60, self.probe.spin) == 0, self.graph.log("sim_bridge")
        states = int(round(DURATION * 1e9 / DT_NS)) + 1
        spin_until(self.probe.spin, lambda: self.probe.value("planner", "states", 0) >= states, 10,
                   "the planner's last figures", self.logs)
        assert len(self.probe.states) == states
        return self.probe.status["planner"]

    def stop(self) -> None:
        assert self.graph.stop("sim_bridge", signal.SIGINT, spin=self.probe.spin) == 0, self.graph.log("sim_bridge")
        assert self.graph.stop("planner", spin=self.probe.spin) == 0, self.graph.log("planner")

    def call(self, srv_type, name: str, request, timeout: float = 10.0):
        """Call the service ``name`` ("planner/abort") in the flight's namespace."""
        client = self.probe.node.create_client(srv_type, f"{self.ns}/{name}")
        spin_until(self.probe.spin, client.service_is_ready, timeout, f"the service {name}", self.logs)
        future = client.call_async(request)
        spin_until(self.probe.spin, future.done, timeout, f"the answer of {name}", self.logs)
        return future.result()

    def wait_event(self, reason: str, timeout: float = 20.0) -> dict:
        spin_until(self.probe.spin, lambda: any(e["reason"] == reason for e in self.events), timeout,
                   f"a {reason} abort event", lambda: f"events {self.events}\n{self.logs()}")
        return next(e for e in self.events if e["reason"] == reason)

    def commands_after(self, stamp_ns: int) -> list[tuple[int, list]]:
        return [c for c in self.probe.commands if c[0] > stamp_ns]

    def close(self) -> None:
        if self.graph is not None:
            self.graph.close()
        self.probe.close()
        rclpy.try_shutdown(context=self.context)


@pytest.fixture
def flight(ros_env, tmp_path):
    f = Flight(ros_env, tmp_path)
    yield f
    f.close()


def by_stamp(pairs) -> dict[int, list]:
    return {stamp: values for stamp, values in pairs}


def excited(flight) -> list[tuple[int, list]]:
    return [c for c in flight.probe.commands if c[1]]


def test_a_measured_breach_releases_the_breaching_sample_itself(flight):
    """issue 20: each abort path as a real-process test over DDS - the measured envelope.

    Only the measured check acts (predict_steps 0): the planner's epochs swing a mass beyond
    0.4 and it releases in that very sample (latency 0 in lockstep); every sample whose state
    is outside the envelope was answered with a release, and none with a command."""
    flight.fly(**{"envelope.x_min": X_MIN, "envelope.x_max": X_MAX, "envelope.predict_steps": 0})
    diag = flight.land()
    states, commands = by_stamp(flight.probe.states), by_stamp(flight.probe.commands)
    assert not any(outside(x) for s, x in states.items() if s < INITIAL_S * 1e9), "the initial flight stays inside"
    events = [e for e in flight.events if e["reason"] == S.ENVELOPE]
    assert events and len(events) == len(flight.events), flight.events
    assert [e["count"] for e in flight.events] == list(range(1, len(flight.events) + 1))
    for e in events:
        i = STATES.index(e["state"])
        assert e["limit"] in (LO[i], HI[i]) and abs(e["value"]) > abs(e["limit"]), e
        assert np.sign(e["value"]) == np.sign(e["limit"]), e
        # The value is the measured state of the breaching sample, as this probe heard it.
        assert states[e["stamp_ns"]][i] == pytest.approx(e["value"], abs=1e-12), e
        assert e["t_s"] == pytest.approx(e["stamp_ns"] / 1e9), e  # the flight's time: the bridge starts at 0
        assert commands[e["stamp_ns"]] == [], "the breaching sample itself is released"
    out = [s for s, x in states.items() if outside(x)]
    assert len(out) >= len(events)
    missing = [s for s in out if s not in commands]
    assert missing == [], f"states outside the envelope without an answer: {missing}"
    assert [s for s in out if commands[s]] == [], "commands for samples outside the envelope"
    assert len(excited(flight)) >= 30, "the planner excited before the breach"
    assert int(diag["envelope_breaches"]) == len(out)
    assert int(diag["envelope_aborts"]) == int(diag["aborts_envelope"]) == len(events) >= 1
    assert int(diag["aborts"]) == len(events)
    assert int(diag["excitation_outside_envelope"]) == 0
    assert float(diag["abort_latency_samples_max"]) == 0.0
    assert int(diag["aborts_predicted_envelope"]) == 0 and int(diag["predicted_shrinks"]) == 0
    assert int(diag["aborts_residual"]) == 0


def test_a_predicted_breach_releases_before_the_state_leaves_the_envelope(flight):
    """issue 20: each abort path as a real-process test over DDS - the predicted envelope.

    The same envelope with a 10-sample prediction: the planner shrinks its plans and, when even
    the hold plan's prediction leaves the envelope, aborts from a state that is still inside;
    no measured breach ever happens while it excites."""
    flight.fly(**{"envelope.x_min": X_MIN, "envelope.x_max": X_MAX, "envelope.predict_steps": 10})
    diag = flight.land()
    states, commands = by_stamp(flight.probe.states), by_stamp(flight.probe.commands)
    events = [e for e in flight.events if e["reason"] == S.PREDICTED]
    assert events and len(events) == len(flight.events), flight.events
    for e in events:
        i = STATES.index(e["state"])
        assert e["limit"] in (LO[i], HI[i]) and abs(e["value"]) > abs(e["limit"]), e
        assert np.sign(e["value"]) == np.sign(e["limit"]), e
        step = int(e["text"].rsplit("predicted ", 1)[1].split()[0])
        assert 1 <= step <= 10, e["text"]
        assert not outside(states[e["stamp_ns"]]), "a predicted abort comes while the state is inside"
        assert commands[e["stamp_ns"]] == [], "the predicting sample itself is released"
    assert len(excited(flight)) >= 30
    assert [s for s, u in commands.items() if u and outside(states[s])] == [], "commands outside the envelope"
    assert int(diag["aborts_predicted_envelope"]) == int(diag["aborts"]) == len(events)
    assert int(diag["envelope_aborts"]) == 0 and int(diag["aborts_envelope"]) == 0
    assert int(diag["excitation_outside_envelope"]) == 0
    assert int(diag["predicted_shrinks"]) >= 1, "plans are shrunk before an abort is needed"


def test_a_residual_above_its_sigmas_aborts(flight):
    """issue 20: each abort path as a real-process test over DDS - the residual.

    At 0.5 sigma over 3 samples the plant's own noise trips it as soon as the first fit gives
    residuals; with the residual never quiet for the re-arm time, the flight stays released."""
    flight.fly(**{"abort.residual_sigmas": 0.5, "abort.residual_samples": 3})
    diag = flight.land()
    commands = by_stamp(flight.probe.commands)
    e = flight.wait_event(S.RESIDUAL, timeout=1.0)
    assert len(flight.events) == 1, flight.events
    assert e["state"] in STATES and e["limit"] == 0.5 and abs(e["value"]) > 0.5, e
    assert "for 3 samples" in e["text"], e
    # The first fit comes with the 20th sample (t = 2.0 s): three residuals in a row at the soonest.
    assert e["stamp_ns"] >= 2.2e9, e
    assert commands[e["stamp_ns"]] == []
    assert all(u == [] for s, u in commands.items() if s >= e["stamp_ns"]), "releases from the abort on"
    assert int(diag["aborts_residual"]) == int(diag["aborts"]) == 1
    assert int(diag["rearms"]) == 0
    assert diag["excitation"] == S.ABORTED and diag["abort_reason"] == S.RESIDUAL
    assert diag["stopped_by"] == S.BY_ABORT
    assert flight.flying_level() == M.ERROR


def released_until_enabled(flight, event: dict, samples: int = 30) -> None:
    """After an abort that only the operator lifts: ``samples`` later samples (3 s of sim time,
    beyond the automatic re-arm time of 2 s) all released; then enable re-arms and commands with
    positions resume."""
    spin_until(flight.probe.spin, lambda: len(flight.commands_after(event["stamp_ns"])) >= samples, 20,
               f"{samples} samples after the abort", flight.logs)
    after = flight.commands_after(event["stamp_ns"])
    assert [s for s, u in after if u] == [], "commands after the abort, before enable"
    assert flight.probe.levels["planner"] == M.ERROR
    last = flight.probe.commands[-1][0]
    answer = flight.call(SetBool, "planner/enable", SetBool.Request(data=True))
    assert answer.success, answer.message
    spin_until(flight.probe.spin, lambda: len([c for c in excited(flight) if c[0] > last]) >= 10, 20,
               "commands after enable", flight.logs)
    resumed = [c for c in flight.probe.commands if c[0] > last]
    first = next(i for i, (_, u) in enumerate(resumed) if u)
    assert all(len(u) == 2 for _, u in resumed[first:first + 10]), "positions for both controls"
    spin_until(flight.probe.spin, lambda: flight.probe.status["planner"].get("excitation") == S.ARMED
               and flight.probe.value("planner", "rearms") == 1, 5, "the planner re-armed",
               lambda: str(flight.probe.status["planner"]))
    assert flight.probe.levels["planner"] != M.ERROR
    assert len(flight.events) == 1, flight.events


def test_a_pilot_input_above_the_threshold_hands_back_until_enabled(flight):
    """issue 20: each abort path as a real-process test over DDS - the pilot.

    A pilot input of 0.04 (below pilot.threshold 0.05) changes nothing; -0.5 right after it
    aborts with that value; releases until the operator enables, then commands resume."""
    flight.fly(duration=LONG)
    spin_until(flight.probe.spin, lambda: len(excited(flight)) >= 5, 20, "commands with positions", flight.logs)
    stamp = flight.probe.states[-1][0]
    flight.pilot.publish(M.joint_state(stamp, CONTROLS, [0.0, 0.04]))
    flight.pilot.publish(M.joint_state(stamp, CONTROLS, [0.0, -0.5]))
    e = flight.wait_event(S.PILOT)
    assert len(flight.events) == 1, "the input below the threshold did not abort"
    assert e["state"] == "f2" and e["value"] == -0.5 and e["limit"] == 0.05 and e["count"] == 1, e
    assert e["stamp_ns"] >= stamp, e
    spin_until(flight.probe.spin, lambda: flight.probe.status["planner"].get("excitation") == S.ABORTED, 5,
               "the planner's aborted status", lambda: str(flight.probe.status["planner"]))
    diag = flight.probe.status["planner"]
    assert diag["abort_reason"] == S.PILOT and int(diag["aborts_pilot"]) == int(diag["aborts"]) == 1
    assert diag["stopped_by"] == S.BY_OPERATOR  # the pilot took over: an operator's stop, not the rules'
    released_until_enabled(flight, e)
    flight.stop()


def test_an_operator_abort_releases_at_once_and_waits_for_enable(flight):
    """issue 20: each abort path as a real-process test over DDS - the operator.

    /planner/abort releases from the next sample on, reports excitation aborted by the operator
    (ERROR), does not re-arm by itself, and /planner/enable true re-arms."""
    flight.fly(duration=LONG)
    spin_until(flight.probe.spin, lambda: len(excited(flight)) >= 5, 20, "commands with positions", flight.logs)
    answer = flight.call(Trigger, "planner/abort", Trigger.Request())
    assert answer.success, answer.message
    e = flight.wait_event(S.OPERATOR)
    assert len(flight.events) == 1 and e["count"] == 1 and e["text"] == "operator abort", flight.events
    spin_until(flight.probe.spin, lambda: flight.probe.status["planner"].get("excitation") == S.ABORTED, 5,
               "the planner's aborted status", lambda: str(flight.probe.status["planner"]))
    diag = flight.probe.status["planner"]
    assert diag["stopped_by"] == S.BY_OPERATOR and diag["abort_reason"] == S.OPERATOR
    assert int(diag["aborts_operator"]) == int(diag["aborts"]) == 1
    assert diag["last_abort_reason"] == S.OPERATOR
    released_until_enabled(flight, e)
    flight.stop()
