"""The ROS 2 foundation: real rclpy over real DDS (Fast DDS), between two processes.

A publisher runs in a separate Python process and sends `sensor_msgs/msg/JointState`; this
process subscribes, once typed and once `raw=True`, and checks what arrives. Nothing is
mocked. Each test gets its own random ROS_DOMAIN_ID and localhost-only discovery (the
`ros_env` fixture in conftest.py) and a unique topic name, so concurrent test runs on the
same machine do not hear each other.
"""

from __future__ import annotations

import os
import select
import subprocess
import sys
import textwrap
import time
import uuid

import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import JointState

pytestmark = pytest.mark.ros

RMW = "rmw_fastrtps_cpp"
JOINT_NAMES = ["elevator", "aileron", "rudder"]
FRAME_ID = "base_link"
DISCOVERY_TIMEOUT_S = 30.0  # first message must arrive within this; Fast DDS needs ~1 s here
STARTUP_TIMEOUT_S = 30.0    # the publisher process must print READY within this
WANTED = 5                  # messages to collect per subscription

# The publisher: message k carries position = [k, 2k, 3k] (as floats), velocity = [0.5k],
# effort = [], header.frame_id = FRAME_ID and a stamp from its clock. It prints READY once
# its publisher exists, publishes at 50 Hz, and stops by itself after a deadline, so it never
# outlives the test even if the test process dies.
PUBLISHER_SCRIPT = textwrap.dedent("""
    import sys
    import rclpy
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState

    topic, names, frame_id, lifetime = sys.argv[1], sys.argv[2].split(','), sys.argv[3], float(sys.argv[4])
    rclpy.init()
    try:
        node = rclpy.create_node('test_joint_state_publisher')
        qos = QoSProfile(depth=50, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE)
        pub = node.create_publisher(JointState, topic, qos)
        print('READY', flush=True)
        count = 0
        start = node.get_clock().now()

        def tick():
            global count
            msg = JointState()
            msg.header.stamp = node.get_clock().now().to_msg()
            msg.header.frame_id = frame_id
            msg.name = names
            msg.position = [float(count * (i + 1)) for i in range(len(names))]
            msg.velocity = [0.5 * count]
            pub.publish(msg)
            count += 1

        node.create_timer(0.02, tick)
        while rclpy.ok() and (node.get_clock().now() - start).nanoseconds < lifetime * 1e9:
            rclpy.spin_once(node, timeout_sec=0.1)
    finally:
        rclpy.try_shutdown()
""")


@pytest.fixture
def topic():
    return "/test_ros_dds/joint_state_" + uuid.uuid4().hex[:12]


@pytest.fixture
def publisher(ros_env, topic, tmp_path):
    """Start the publisher process; yield it; always kill it."""
    stderr_path = tmp_path / "publisher.stderr"
    with open(stderr_path, "wb") as stderr:
        proc = subprocess.Popen(
            [sys.executable, "-c", PUBLISHER_SCRIPT,
             topic, ",".join(JOINT_NAMES), FRAME_ID, str(DISCOVERY_TIMEOUT_S + 30)],
            stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=stderr,
            env={**os.environ, **ros_env, "PYTHONUNBUFFERED": "1"},
        )
    try:
        ready, _, _ = select.select([proc.stdout], [], [], STARTUP_TIMEOUT_S)
        line = proc.stdout.readline().decode(errors="replace").strip() if ready else ""
        if line != "READY":
            proc.kill()
            proc.wait(timeout=10)
            pytest.fail(
                f"publisher process did not print READY within {STARTUP_TIMEOUT_S:.0f} s "
                f"(exit code {proc.returncode}, first line {line!r}); its stderr:\n"
                + stderr_path.read_text(errors="replace"))
        proc.stderr_path = stderr_path
        yield proc
    finally:
        if proc.poll() is None:
            proc.terminate()
            try:
                proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(timeout=5)
        proc.stdout.close()


def _qos():
    return QoSProfile(depth=50, history=HistoryPolicy.KEEP_LAST,
                      reliability=ReliabilityPolicy.RELIABLE)


def _spin_until(executor, done, publisher, timeout_s, what):
    """Spin until done() is true; fail clearly on timeout or if the publisher died."""
    deadline = time.monotonic() + timeout_s
    while not done():
        if publisher.poll() is not None:
            pytest.fail(f"publisher process exited early with code {publisher.returncode} "
                        f"while waiting for {what}:\n"
                        + publisher.stderr_path.read_text(errors="replace"))
        if time.monotonic() > deadline:
            pytest.fail(f'timed out after {timeout_s:.0f} s waiting for {what} '
                        f'(ROS_DOMAIN_ID={os.environ.get("ROS_DOMAIN_ID")}, rmw {RMW})')
        executor.spin_once(timeout_sec=0.05)


def _check_joint_state(msg: JointState) -> int:
    """Assert the content rule of the publisher; return the message's counter k."""
    assert isinstance(msg, JointState), type(msg)
    assert list(msg.name) == JOINT_NAMES
    assert msg.header.frame_id == FRAME_ID
    assert len(msg.position) == len(JOINT_NAMES)
    k = msg.position[0]
    assert k == int(k) and k >= 0, msg.position
    assert list(msg.position) == [k * (i + 1) for i in range(len(JOINT_NAMES))]
    assert list(msg.velocity) == [0.5 * k]
    assert list(msg.effort) == []
    assert msg.header.stamp.sec > 0, "publisher stamps with its clock"
    return int(k)


@pytest.fixture
def ros_node(ros_env):
    """An rclpy context, node and executor in this process, shut down afterwards."""
    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        node = rclpy.create_node("test_ros_dds_listener", context=context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        try:
            yield node, executor
        finally:
            executor.shutdown()
            node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)


def test_rmw_is_fast_dds(ros_node):
    assert rclpy.get_rmw_implementation_identifier() == RMW


def test_joint_state_across_processes(ros_node, publisher, topic):
    node, executor = ros_node
    received: list[JointState] = []
    node.create_subscription(JointState, topic, received.append, _qos())

    _spin_until(executor, lambda: len(received) >= WANTED, publisher, DISCOVERY_TIMEOUT_S,
                f"{WANTED} JointState messages on {topic}")

    counters = [_check_joint_state(m) for m in received]
    assert counters == sorted(counters) and len(set(counters)) == len(counters), \
        f"reliable, ordered delivery from one publisher expected; got counters {counters}"
    stamps = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in received]
    assert stamps == sorted(stamps), "stamps must not go backwards"


def test_raw_subscription_gets_exact_cdr_bytes(ros_node, publisher, topic):
    node, executor = ros_node
    raw: list[bytes] = []
    node.create_subscription(JointState, topic, raw.append, _qos(), raw=True)

    _spin_until(executor, lambda: len(raw) >= WANTED, publisher, DISCOVERY_TIMEOUT_S,
                f"{WANTED} raw JointState messages on {topic}")

    for data in raw:
        assert isinstance(data, bytes), type(data)
        # CDR encapsulation header: representation id 0x0001 (CDR, little endian), options 0.
        assert data[:4] == b"\x00\x01\x00\x00", data[:4].hex()
        msg = deserialize_message(data, JointState)
        _check_joint_state(msg)
        # Round trip through rclpy's serializer gives the same message back. Not the same
        # bytes: CDR alignment padding is unspecified (the publisher's padding bytes are
        # whatever was in its buffer), and rclpy's buffer can run past the payload.
        again = serialize_message(msg)
        assert len(again) >= len(data)
        assert deserialize_message(again[:len(data)], JointState) == msg
