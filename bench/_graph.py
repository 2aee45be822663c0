"""Helpers for the ROS graph benches (bench_graph.py, bench_recorder.py).

- :func:`ros_env`: a private DDS world for this run (random ``ROS_DOMAIN_ID`` 1..101,
  localhost-only discovery, Fast DDS, logs in a temporary folder), set in ``os.environ`` before
  ``rclpy.init`` and handed to every process started here.
- :class:`Procs`: node processes started, stopped (SIGINT, then kill) and reaped by their own
  ``Popen`` handles only.
- :func:`cpu_seconds`, :func:`children`: CPU time (utime + stime) of a process and the children
  of one, from ``/proc`` (psutil is not installed).
- Small nodes run as processes: ``python bench/_graph.py echo`` republishes every
  ``aircraft/state`` on ``bench/state_echo`` at once (the bare DDS hop the planner is compared
  with); ``publish`` sends a paced JointState stream; ``sink`` counts a raw subscription's
  messages (the recorder's input side without the bag).  Each prints one JSON line on stdout.
"""

from __future__ import annotations

import argparse
import json
import os
import random
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

ECHO_TOPIC = "bench/state_echo"
CLK_TCK = os.sysconf("SC_CLK_TCK")
NODE_MARK = "input_design_ros.nodes."


def ros_env() -> dict:
    """Set (and return) the variables of a private DDS domain for this process and its children."""
    env = {
        "AMENT_PREFIX_PATH": os.environ.get("AMENT_PREFIX_PATH") or str(ROOT / ".venv"),
        "RMW_IMPLEMENTATION": "rmw_fastrtps_cpp",
        "ROS_DOMAIN_ID": str(random.SystemRandom().randint(1, 101)),
        "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
        "ROS_LOG_DIR": tempfile.mkdtemp(prefix="bench_roslog_"),
        "PYTHONUNBUFFERED": "1",
    }
    for key in ("ROS_STATIC_PEERS", "ROS_LOCALHOST_ONLY"):
        os.environ.pop(key, None)
    os.environ.update(env)
    return env


def cli() -> list[str]:
    """The ``input-design`` command of this interpreter's environment."""
    script = Path(sys.executable).parent / "input-design"
    return [str(script)] if script.exists() else [sys.executable, "-m", "input_design_ros.cli"]


def node_command(module: str, params_file: Path | None, **overrides) -> list[str]:
    from input_design_ros.nodes.demo_graph import NodeSpec

    if params_file is not None:
        return NodeSpec(module.rsplit(".", 1)[-1], module, overrides).command(params_file)
    args = [sys.executable, "-m", module, "--ros-args"]
    for key, value in overrides.items():
        args += ["-p", f"{key}:={value}"]
    return args


class Procs:
    """Processes of one bench step; :meth:`close` kills whatever is left (always call it)."""

    def __init__(self, folder: Path):
        self.folder = Path(folder)
        self.folder.mkdir(parents=True, exist_ok=True)
        self.procs: dict[str, subprocess.Popen] = {}
        self.logs: dict[str, Path] = {}

    def start(self, name: str, argv: list[str]) -> subprocess.Popen:
        log = self.folder / f"{name}.log"
        self.logs[name] = log
        with open(log, "ab") as f:
            proc = subprocess.Popen(argv, stdout=f, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                    env=dict(os.environ), cwd=self.folder)
        self.procs[name] = proc
        return proc

    def log(self, name: str) -> str:
        return self.logs[name].read_text(errors="replace")

    def json_line(self, name: str) -> dict | None:
        """The last line of a helper's log that is a JSON object."""
        for line in reversed(self.log(name).splitlines()):
            if line.startswith("{"):
                try:
                    return json.loads(line)
                except ValueError:
                    continue
        return None

    def wait(self, name: str, timeout: float) -> int:
        proc = self.procs[name]
        try:
            return proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            raise RuntimeError(f"{name} still running after {timeout:.0f} s; log:\n{self.log(name)[-3000:]}") from None

    def stop(self, name: str, timeout: float = 20.0) -> int:
        proc = self.procs[name]
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
        try:
            return proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            return proc.wait(timeout=10)

    def close(self) -> None:
        for proc in self.procs.values():
            if proc.poll() is None:
                proc.kill()
                proc.wait(timeout=10)


# -- /proc ---------------------------------------------------------------------------------------
def _stat_fields(pid: int) -> list[str] | None:
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    return text[text.rindex(")") + 2:].split()  # fields from 3 (state) on


def cpu_seconds(pid: int) -> float | None:
    """utime + stime of a live (or zombie) process [s]; None once it is gone."""
    f = _stat_fields(pid)
    if f is None:
        return None
    return (int(f[11]) + int(f[12])) / CLK_TCK  # fields 14 and 15 of proc(5)


def children(pid: int) -> dict[int, str]:
    """{pid: command line} of the processes whose parent is ``pid`` (``/proc/PID/task/*/children``,
    else a scan of ``/proc``)."""
    pids: set[int] = set()
    try:
        for task in os.listdir(f"/proc/{pid}/task"):
            pids.update(int(c) for c in Path(f"/proc/{pid}/task/{task}/children").read_text().split())
    except OSError:
        for entry in os.listdir("/proc"):
            f = _stat_fields(int(entry)) if entry.isdigit() else None
            if f is not None and int(f[1]) == pid:
                pids.add(int(entry))
    out = {}
    for child in pids:
        try:
            cmd = Path(f"/proc/{child}/cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
        except OSError:
            continue
        out[child] = cmd.strip()
    return out


def node_name(cmdline: str) -> str | None:
    """``sim_bridge`` for ``... -m input_design_ros.nodes.sim_bridge ...``."""
    for word in cmdline.split():
        if word.startswith(NODE_MARK):
            return word[len(NODE_MARK):]
    return None


# -- helper nodes (run as processes) ---------------------------------------------------------------
def _spin(node, executor_kind: str = "single") -> None:
    """The nodes' own loop (input_design_ros.nodes.runtime): spin_once(0.1) until SIGINT, on a
    SingleThreadedExecutor or (``events``) rclpy's experimental EventsExecutor."""
    import rclpy
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

    if executor_kind == "events":
        from rclpy.experimental import EventsExecutor

        executor = EventsExecutor()
    else:
        executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        while rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass


def echo_main(args) -> None:
    import rclpy
    from sensor_msgs.msg import JointState

    from input_design_ros.nodes import messages as M

    rclpy.init()
    node = rclpy.create_node("bench_echo")
    pub = node.create_publisher(JointState, ECHO_TOPIC, M.STREAM_QOS)
    count = [0]

    def on_state(msg):
        pub.publish(msg)
        count[0] += 1

    node.create_subscription(JointState, M.STATE, on_state, M.STREAM_QOS)
    _spin(node)
    print(json.dumps({"echoed": count[0]}), flush=True)
    node.destroy_node()
    rclpy.try_shutdown()


def _stream_qos():
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


def stream_message():
    """The recorder's test message: JointState, 13 names, 13 positions, a frame id."""
    from sensor_msgs.msg import JointState

    msg = JointState(name=[f"joint_{i}" for i in range(13)], position=[0.1 * i for i in range(13)])
    msg.header.frame_id = "base_link"
    return msg


def publish_main(args) -> None:
    """Wait for ``--subscribers`` matched readers, then send ``rate * seconds`` messages paced to
    ``--rate`` (a busy loop with sleeps when ahead); stamp.sec carries the sequence number."""
    import rclpy
    from rclpy.duration import Duration
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState

    rclpy.init()
    node = rclpy.create_node("bench_publisher")
    pub = node.create_publisher(JointState, args.topic, _stream_qos())
    deadline = time.monotonic() + 30.0
    while pub.get_subscription_count() < args.subscribers and time.monotonic() < deadline:
        time.sleep(0.02)
    matched = pub.get_subscription_count()
    time.sleep(args.settle)  # the reader's side of the match
    msg = stream_message()
    stamp = msg.header.stamp
    total = int(round(args.rate * args.seconds))
    k = 0
    t0 = time.perf_counter()
    mono0 = time.monotonic()
    while k < total:
        now = time.perf_counter() - t0
        due = min(total, int(now * args.rate) + 1)
        if due <= k:
            time.sleep(max(0.0, k / args.rate - now))
            continue
        while k < due:
            stamp.sec = k
            pub.publish(msg)
            k += 1
    elapsed = time.perf_counter() - t0
    acked = pub.wait_for_all_acked(Duration(seconds=30.0))
    acked_s = time.perf_counter() - t0
    print(json.dumps({"monotonic_start": mono0, "monotonic_acked": mono0 + acked_s, "sent": k,
                      "rate_requested": args.rate, "elapsed_s": elapsed, "achieved_rate": k / elapsed,
                      "all_acked": bool(acked), "acked_after_s": acked_s, "matched_subscribers": matched,
                      "serialized_bytes": len(serialize_message(msg))}), flush=True)
    node.destroy_node()
    rclpy.try_shutdown()


def sink_main(args) -> None:
    """A raw subscription with the recorder's QoS (keep_last 1000, reliable) that only counts."""
    import rclpy
    from rclpy.event_handler import SubscriptionEventCallbacks
    from sensor_msgs.msg import JointState

    from input_design_ros.bag import subscription_qos

    rclpy.init()
    node = rclpy.create_node("bench_sink")
    got = {"messages": 0, "bytes": 0, "lost": 0}

    def on_message(data):
        got["messages"] += 1
        got["bytes"] += len(data)

    def on_lost(info):
        got["lost"] += int(info.total_count_change)

    qos = subscription_qos([_stream_qos()])
    node.create_subscription(JointState, args.topic, on_message, qos, raw=True,
                             event_callbacks=SubscriptionEventCallbacks(message_lost=on_lost))
    for i in range(args.idle_subscriptions):  # topics nobody publishes: entities in every wait set
        node.create_subscription(JointState, f"{args.topic}_idle_{i}", on_message, qos, raw=True)
    _spin(node, args.executor)
    print(json.dumps(got), flush=True)
    node.destroy_node()
    rclpy.try_shutdown()


def main() -> None:
    parser = argparse.ArgumentParser(description="helper nodes of the graph benches")
    sub = parser.add_subparsers(dest="what", required=True)
    sub.add_parser("echo")
    p = sub.add_parser("publish")
    p.add_argument("--topic", required=True)
    p.add_argument("--rate", type=float, required=True)
    p.add_argument("--seconds", type=float, required=True)
    p.add_argument("--subscribers", type=int, default=1)
    p.add_argument("--settle", type=float, default=0.5)
    p = sub.add_parser("sink")
    p.add_argument("--topic", required=True)
    p.add_argument("--executor", choices=("single", "events"), default="single")
    p.add_argument("--idle-subscriptions", type=int, default=0)
    args = parser.parse_args()
    {"echo": echo_main, "publish": publish_main, "sink": sink_main}[args.what](args)


if __name__ == "__main__":
    main()
