"""Real nodes as real processes for the graph tests (no mocks): start, watch, stop, read logs;
and the recorded bag of a flight read back (states and commands, the last diagnostics).

Each test gets its own DDS domain from the ``ros_env`` fixture (or ``private_env`` for a
module-scoped flight); processes inherit it.
"""

from __future__ import annotations

import os
import random
import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import rclpy

from input_design_ros.bag import BagReader, decode
from input_design_ros.nodes.demo_graph import NodeSpec
from input_design_ros.parameters import CONFIG_DIR

MODULES = {
    "sim_bridge": "input_design_ros.nodes.sim_bridge",
    "identifier": "input_design_ros.nodes.identifier",
    "planner": "input_design_ros.nodes.planner",
    "recorder": "input_design_ros.nodes.recorder",
    "replay": "input_design_ros.nodes.replay",
}
LINEAR = CONFIG_DIR / "example.yaml"
DT_NS = 100_000_000  # the shipped plants' sample time, 0.1 s


def private_env(folder) -> dict:
    """What the ros_env fixture sets, for module-scoped flights."""
    return {"ROS_DOMAIN_ID": str(random.SystemRandom().randint(1, 101)),
            "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST", "RMW_IMPLEMENTATION": "rmw_fastrtps_cpp",
            "ROS_LOG_DIR": str(folder / "ros_log")}


class Graph:
    """Processes of one test.  ``close()`` kills whatever is left (always call it)."""

    def __init__(self, env: dict, folder: Path, params_file: Path = LINEAR):
        self.env = {**os.environ, **env, "PYTHONUNBUFFERED": "1"}
        self.folder = folder
        self.params_file = params_file
        self.procs: dict[str, subprocess.Popen] = {}
        self._logs: dict[str, Path] = {}

    def start(self, name: str, executable: str | None = None, **overrides) -> subprocess.Popen:
        executable = executable or name
        spec = NodeSpec(executable, MODULES[executable], overrides)
        log = self.folder / f"{name}.log"
        self._logs[name] = log
        with open(log, "ab") as f:
            proc = subprocess.Popen(spec.command(self.params_file), stdout=f, stderr=subprocess.STDOUT,
                                    stdin=subprocess.DEVNULL, env=self.env)
        self.procs[name] = proc
        return proc

    def log(self, name: str) -> str:
        return self._logs[name].read_text(errors="replace")

    def wait(self, name: str, timeout: float, spin=None) -> int:
        """Wait for a process to end by itself; ``spin(seconds)`` keeps a test node listening."""
        proc = self.procs[name]
        end = time.monotonic() + timeout
        while proc.poll() is None:
            if time.monotonic() > end:
                raise AssertionError(f"{name} still running after {timeout:.0f} s; its log:\n{self.log(name)}")
            spin(0.05) if spin is not None else time.sleep(0.05)
        return proc.returncode

    def stop(self, name: str, sig=signal.SIGINT, timeout: float = 20.0, spin=None) -> int:
        proc = self.procs[name]
        if proc.poll() is None:
            proc.send_signal(sig)
        return self.wait(name, timeout, spin)

    def alive(self, name: str) -> bool:
        return self.procs[name].poll() is None

    def close(self) -> None:
        for proc in self.procs.values():
            if proc.poll() is None:
                proc.kill()
                proc.wait(timeout=10)


def spinner(node):
    """spin(seconds) for a test-process node."""

    def spin(seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=min(0.05, max(0.0, end - time.monotonic())))

    return spin


def spin_until(spin, done, timeout: float, what: str, logs=None) -> None:
    end = time.monotonic() + timeout
    while not done():
        if time.monotonic() > end:
            tail = f"\n{logs()}" if logs else ""
            raise AssertionError(f"timed out after {timeout:.0f} s waiting for {what}{tail}")
        spin(0.05)


def joint_states(bag, topic):
    out = []
    with BagReader(bag) as reader:
        for msg in reader.messages(topics=[topic]):
            js = decode(msg)
            out.append((js.header.stamp.sec * 10**9 + js.header.stamp.nanosec, list(js.name), np.array(js.position)))
    return out


def last_status(bag, name):
    last = None
    with BagReader(bag) as reader:
        for msg in reader.messages(topics=["/diagnostics"]):
            for s in decode(msg).status:
                if s.name == name:
                    last = {kv.key: kv.value for kv in s.values}
    return last



class Probe:
    """A listening node in the test process: diagnostics by node, states and commands seen."""

    def __init__(self, context):
        from diagnostic_msgs.msg import DiagnosticArray
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Float64MultiArray

        from input_design_ros.nodes import messages as M

        self.node = rclpy.create_node("test_probe", context=context)
        self.executor = rclpy.executors.SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.status: dict[str, dict] = {}
        self.levels: dict[str, bytes] = {}
        self.states: list[tuple[int, list]] = []
        self.commands: list[tuple[int, list]] = []
        self.models: list = []
        n = self.node
        n.create_subscription(DiagnosticArray, M.DIAGNOSTICS, self._diag, M.VIEW_QOS)
        n.create_subscription(JointState, M.STATE, lambda m: self.states.append(M.named_values(m)[::2]),
                              M.STREAM_QOS)
        n.create_subscription(JointState, M.COMMANDS, lambda m: self.commands.append(M.named_values(m)[::2]),
                              M.STREAM_QOS)
        n.create_subscription(Float64MultiArray, M.MODEL, lambda m: self.models.append(M.model_matrix(m)),
                              M.LATCHED_QOS)

    def _diag(self, msg) -> None:
        for s in msg.status:
            self.status[s.name.split(": ")[-1]] = {kv.key: kv.value for kv in s.values}
            self.levels[s.name.split(": ")[-1]] = s.level

    def spin(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.02)

    def value(self, node: str, key: str, default=None):
        v = self.status.get(node, {}).get(key)
        return default if v is None else float(v)

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
