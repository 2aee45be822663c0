"""rosbag2 test data: every message type the project publishes, filled in, as exact CDR bytes;
bags of them written with BagWriter; the rosbag2 QoS and metadata forms they must carry."""

from __future__ import annotations

import struct
from pathlib import Path

from builtin_interfaces.msg import Duration, Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Point, Pose, PoseWithCovariance, Quaternion, Twist, TwistWithCovariance, Vector3
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import Log, Parameter, ParameterEvent, ParameterType, ParameterValue
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Image, JointState
from std_msgs.msg import Float64MultiArray, Header, MultiArrayDimension, MultiArrayLayout, String
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from input_design_ros.bag import BagWriter

JOINTS = [f"joint_{i}" for i in range(13)]
RELIABLE = {"history": "keep_last", "depth": 10, "reliability": "reliable", "durability": "volatile",
            "deadline": {"sec": 9223372036, "nsec": 854775807}, "lifespan": {"sec": 9223372036, "nsec": 854775807},
            "liveliness": "automatic", "liveliness_lease_duration": {"sec": 9223372036, "nsec": 854775807},
            "avoid_ros_namespace_conventions": False}
V9_KEYS = ["version", "storage_identifier", "duration", "starting_time", "message_count",
           "topics_with_message_count", "compression_format", "compression_mode", "relative_file_paths",
           "files", "custom_data", "ros_distro"]


def exact_cdr(msg) -> bytes:
    """The exact CDR bytes of msg: rclpy's serialize_message may append uninitialised bytes, so
    keep the shortest prefix that still deserializes to an equal message (what a raw
    subscription would deliver, minus any alignment padding)."""
    raw = bytes(serialize_message(msg))
    kind = type(msg)

    def ok(n: int) -> bool:
        try:
            return deserialize_message(raw[:n], kind) == msg
        except Exception:  # rclpy raises RMWError (not exported) for a short buffer
            return False

    assert ok(len(raw))
    lo, hi = 4, len(raw)  # ok(hi) holds; find the smallest n with ok(n)
    while lo < hi:
        mid = (lo + hi) // 2
        if ok(mid):
            hi = mid
        else:
            lo = mid + 1
    return raw[:hi]


def stamp(i: int) -> Time:
    return Time(sec=1_700_000_000 + i, nanosec=1000 * i)


def sample(type_name: str, i: int):
    """Message number i of each type the project publishes, with every kind of field filled."""
    header = Header(stamp=stamp(i), frame_id=f"frame_{i}")
    if type_name == "sensor_msgs/msg/JointState":
        return JointState(header=header, name=JOINTS, position=[0.5 * i + k for k in range(13)],
                          velocity=[-0.25 * k for k in range(13)], effort=[])
    if type_name == "sensor_msgs/msg/Image":
        return Image(header=header, height=2, width=3, encoding="rgb8", is_bigendian=0, step=9,
                     data=bytes((i + k) % 256 for k in range(18)))
    if type_name == "nav_msgs/msg/Odometry":
        return Odometry(
            header=header, child_frame_id="base_link",
            pose=PoseWithCovariance(pose=Pose(position=Point(x=1.0 * i, y=2.0, z=-3.5),
                                              orientation=Quaternion(x=0.0, y=0.0, z=0.5, w=0.75)),
                                    covariance=[0.125 * k for k in range(36)]),
            twist=TwistWithCovariance(twist=Twist(linear=Vector3(x=0.5, y=0.0, z=0.0),
                                                  angular=Vector3(x=0.0, y=0.0, z=-0.25 * i)),
                                      covariance=[float(k) for k in range(36)]))
    if type_name == "trajectory_msgs/msg/JointTrajectory":
        points = [JointTrajectoryPoint(positions=[0.5 * k, 1.5], velocities=[0.0, 0.25], accelerations=[],
                                       effort=[], time_from_start=Duration(sec=k, nanosec=500 + i)) for k in range(3)]
        return JointTrajectory(header=header, joint_names=["a", "b"], points=points)
    if type_name == "std_msgs/msg/Float64MultiArray":
        layout = MultiArrayLayout(dim=[MultiArrayDimension(label="x", size=3, stride=3)], data_offset=0)
        return Float64MultiArray(layout=layout, data=[1.0 * i, 2.5, -3.25])
    if type_name == "std_msgs/msg/String":
        return String(data=f"hello {i} ünïcode")
    if type_name == "diagnostic_msgs/msg/DiagnosticArray":
        status = DiagnosticStatus(level=DiagnosticStatus.WARN, name="planner", message=f"slow {i}",
                                  hardware_id="cpu0", values=[KeyValue(key="solve_s", value="0.25")])
        return DiagnosticArray(header=header, status=[status, DiagnosticStatus(name="idle")])
    if type_name == "rosgraph_msgs/msg/Clock":
        return Clock(clock=stamp(i))
    if type_name == "rcl_interfaces/msg/Log":
        return Log(stamp=stamp(i), level=Log.INFO, name="recorder", msg=f"line {i}", file="x.py",
                   function="f", line=40 + i)
    if type_name == "rcl_interfaces/msg/ParameterEvent":
        value = ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=0.5 * i)
        return ParameterEvent(stamp=stamp(i), node="/planner", new_parameters=[Parameter(name="beta", value=value)],
                              changed_parameters=[], deleted_parameters=[])
    raise AssertionError(type_name)


TOPICS = {
    "/joint_states": "sensor_msgs/msg/JointState",
    "/camera/image": "sensor_msgs/msg/Image",
    "/odom": "nav_msgs/msg/Odometry",
    "/plan": "trajectory_msgs/msg/JointTrajectory",
    "/input": "std_msgs/msg/Float64MultiArray",
    "/status_text": "std_msgs/msg/String",
    "/diagnostics": "diagnostic_msgs/msg/DiagnosticArray",
    "/clock": "rosgraph_msgs/msg/Clock",
    "/rosout": "rcl_interfaces/msg/Log",
    "/parameter_events": "rcl_interfaces/msg/ParameterEvent",
}


def recorded(n_each: int = 3):
    """(topic, type, message, exact bytes, log time ns, publish time ns), interleaved topics."""
    rows = []
    t = 1_700_000_000_000_000_000
    for i in range(n_each):
        for topic, type_name in TOPICS.items():
            msg = sample(type_name, i)
            t += 1_000_000
            rows.append((topic, type_name, msg, exact_cdr(msg), t, t - 123_456))
    return rows


def write_bag(path: Path, rows, **kwargs) -> None:
    with BagWriter(path, **kwargs) as bag:
        for topic, type_name in TOPICS.items():
            bag.add_topic(topic, type_name, [RELIABLE])
        for topic, _, _, data, log_ns, pub_ns in rows:
            bag.write(topic, data, log_ns, pub_ns)


def simple_bag(path: Path, n: int, **kwargs) -> list[bytes]:
    """A bag of n String messages at log times 1000 + 10 i ns; returns their bytes."""
    datas = [exact_cdr(String(data=f"message number {i:06d}")) for i in range(n)]
    with BagWriter(path, **kwargs) as bag:
        bag.add_topic("/s", "std_msgs/msg/String", [RELIABLE])
        for i, data in enumerate(datas):
            bag.write("/s", data, 1000 + 10 * i)
    return datas


def string_cdr(text: str) -> bytes:
    """The exact CDR (little endian) of std_msgs/msg/String: header, length with NUL, text, NUL."""
    raw = text.encode() + b"\x00"
    return b"\x00\x01\x00\x00" + struct.pack("<I", len(raw)) + raw


def all_types_bag(folder: Path):
    """(path, rows): a bag in ``folder`` holding 3 messages of every type of TOPICS, interleaved
    (rows as ``recorded()`` gives them), with custom data."""
    path = folder / "all_types"
    rows = recorded()
    write_bag(path, rows, custom_data={"experiment": "f16", "epoch": "3"})
    return path, rows
