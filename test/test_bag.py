"""input_design_ros.bag: rosbag2 MCAP bags written and read without rosbag2.

Real messages (rclpy types serialized by rclpy), real files; the independent readers are the
`rosbags` library (which validates metadata.yaml and the MCAP layout) and `mcap_ros2` (which
decodes with the schema text we wrote). Nothing of mcap or rosbags is mocked; the disk-full
case replaces only the single write(2) call of our file wrapper. No timing thresholds.
"""

from __future__ import annotations

import array
import dataclasses
import errno
import shutil
import types
import warnings
from pathlib import Path

import numpy as np
import pytest
import yaml
from ament_index_python.packages import get_package_share_directory
from builtin_interfaces.msg import Duration, Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Point, Pose, PoseWithCovariance, Quaternion, Twist, TwistWithCovariance, Vector3
from mcap.reader import make_reader
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import Log, Parameter, ParameterEvent, ParameterType, ParameterValue
from rclpy.serialization import deserialize_message, serialize_message
from rosbags.rosbag2 import Reader as RosbagsReader
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2 import Writer as RosbagsWriter
from rosbags.typesys import Stores, get_typestore
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Image, JointState
from std_msgs.msg import Float64MultiArray, Header, MultiArrayDimension, MultiArrayLayout, String
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from input_design_ros.bag import (
    BagError,
    BagExistsError,
    BagReader,
    BagWriteError,
    BagWriter,
    decode,
    full_definition,
    type_hash,
)
from input_design_ros.bag import writer as writer_module
from input_design_ros.bag.msgdefs import dependencies

JOINTS = [f"joint_{i}" for i in range(13)]
RELIABLE = {"history": "keep_last", "depth": 10, "reliability": "reliable", "durability": "volatile",
            "deadline": {"sec": 9223372036, "nsec": 854775807}, "lifespan": {"sec": 9223372036, "nsec": 854775807},
            "liveliness": "automatic", "liveliness_lease_duration": {"sec": 9223372036, "nsec": 854775807},
            "avoid_ros_namespace_conventions": False}
V9_KEYS = ["version", "storage_identifier", "duration", "starting_time", "message_count",
           "topics_with_message_count", "compression_format", "compression_mode", "relative_file_paths",
           "files", "custom_data", "ros_distro"]


# -- helpers -------------------------------------------------------------------------------------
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


def plain(value):
    """Message values as plain Python (dicts, lists, ints, floats, str) for any of the three
    decoders: rclpy classes, rosbags dataclasses, mcap_ros2 namespaces."""
    if hasattr(value, "get_fields_and_field_types"):
        out = {}
        for name, kind in value.get_fields_and_field_types().items():
            item = getattr(value, name)
            out[name] = item[0] if kind == "octet" and isinstance(item, bytes) else plain(item)
        return out
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        # rosbags keeps __msgtype__ and the constants (upper case) as fields too
        names = [f.name for f in dataclasses.fields(value) if not f.name.startswith("__") and not f.name.isupper()]
        return {name: plain(getattr(value, name)) for name in names}
    if isinstance(value, types.SimpleNamespace):
        return {name: plain(getattr(value, name)) for name in type(value).__slots__}
    if isinstance(value, (bytes, bytearray)):
        return list(value)
    if isinstance(value, (list, tuple, array.array, np.ndarray)):
        return [plain(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    return value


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


# -- round trip through three readers ------------------------------------------------------------
@pytest.fixture(scope="module")
def full_bag(tmp_path_factory):
    path = tmp_path_factory.mktemp("bags") / "all_types"
    rows = recorded()
    write_bag(path, rows, custom_data={"experiment": "f16", "epoch": "3"})
    return path, rows


def test_own_reader_returns_exact_bytes_and_times(full_bag):
    path, rows = full_bag
    with BagReader(path) as bag:
        assert not bag.truncated and bag.problems == []
        assert [t.name for t in bag.topics] == list(TOPICS)
        for info in bag.topics:
            assert info.type == TOPICS[info.name]
            assert info.message_count == 3
            assert info.offered_qos == [RELIABLE]
            assert info.type_hash == type_hash(info.type) and info.type_hash.startswith("RIHS01_")
        got = list(bag.messages())
        assert bag.custom_data == {"experiment": "f16", "epoch": "3"}
    assert [(m.topic, m.type, m.data, m.log_time_ns, m.publish_time_ns) for m in got] == [
        (topic, type_name, data, log_ns, pub_ns) for topic, type_name, _, data, log_ns, pub_ns in rows]
    for m, row in zip(got, rows):
        assert decode(m) == row[2]


def test_rosbags_reads_folder_and_values_match(full_bag):
    path, rows = full_bag
    store = get_typestore(Stores.ROS2_JAZZY)
    with RosbagsReader(path) as reader:  # validates metadata.yaml and the MCAP layout
        assert {c.topic: c.msgtype for c in reader.connections} == TOPICS
        assert {c.topic: c.msgcount for c in reader.connections} == dict.fromkeys(TOPICS, 3)
        assert {c.topic: c.digest for c in reader.connections} == {t: type_hash(ty) for t, ty in TOPICS.items()}
        assert reader.message_count == len(rows)
        qos = reader.connections[0].ext.offered_qos_profiles
        assert len(qos) == 1 and qos[0].reliability.name == "RELIABLE" and qos[0].depth == 10
        got = [(c.topic, ts, bytes(raw)) for c, ts, raw in reader.messages()]
    assert [(topic, log_ns, data) for topic, _, _, data, log_ns, _ in rows] == got
    for (topic, type_name, msg, data, _, _) in rows:
        assert plain(store.deserialize_cdr(data, type_name)) == plain(msg), topic


def test_mcap_ros2_decodes_with_our_schema_text(full_bag):
    with warnings.catch_warnings():  # the module warns that it is deprecated, on import
        warnings.simplefilter("ignore", DeprecationWarning)
        from mcap_ros2.reader import read_ros2_messages
    path, rows = full_bag
    decoded = list(read_ros2_messages(str(path / "all_types_0.mcap")))
    assert len(decoded) == len(rows)
    for item, (topic, type_name, msg, data, log_ns, pub_ns) in zip(decoded, rows):
        assert item.channel.topic == topic and item.schema.name == type_name
        assert item.schema.encoding == "ros2msg" and item.schema.data.decode() == full_definition(type_name)
        assert item.log_time_ns == log_ns and item.publish_time_ns == pub_ns and item.sequence_count == 0
        assert plain(item.ros_msg) == plain(msg), topic


def test_mcap_layout_is_rosbag2s(full_bag):
    path, _ = full_bag
    with open(path / "all_types_0.mcap", "rb") as stream:
        reader = make_reader(stream)
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
        assert summary.statistics.message_count == 30 and summary.chunk_indexes
        assert all(ci.compression == "zstd" for ci in summary.chunk_indexes)
        assert sorted(s.name for s in summary.schemas.values()) == sorted(set(TOPICS.values()))
        for channel in summary.channels.values():
            assert channel.message_encoding == "cdr"
            assert yaml.safe_load(channel.metadata["offered_qos_profiles"]) == [RELIABLE]
            assert channel.metadata["topic_type_hash"] == type_hash(TOPICS[channel.topic])
        records = [m for m in reader.iter_metadata() if m.name == "rosbag2"]
    assert len(records) == 2  # at open (placeholder) and at close; readers take the last
    final = yaml.safe_load(records[-1].metadata["serialized_metadata"])
    assert list(final) == V9_KEYS and final["message_count"] == 30
    assert yaml.safe_load(records[0].metadata["serialized_metadata"])["message_count"] == 0


def test_metadata_yaml_is_version_9(full_bag):
    path, rows = full_bag
    meta = yaml.safe_load((path / "metadata.yaml").read_text())
    info = meta["rosbag2_bagfile_information"]
    assert list(meta) == ["rosbag2_bagfile_information"] and list(info) == V9_KEYS
    assert info["version"] == 9 and info["storage_identifier"] == "mcap" and info["ros_distro"] == "jazzy"
    first, last = rows[0][4], rows[-1][4]
    assert info["starting_time"] == {"nanoseconds_since_epoch": first}
    assert info["duration"] == {"nanoseconds": last - first}
    assert info["message_count"] == len(rows)
    assert info["compression_format"] == "" and info["compression_mode"] == ""
    assert info["relative_file_paths"] == ["all_types_0.mcap"]
    assert info["files"] == [{"path": "all_types_0.mcap", "starting_time": {"nanoseconds_since_epoch": first},
                              "duration": {"nanoseconds": last - first}, "message_count": len(rows)}]
    assert info["custom_data"] == {"experiment": "f16", "epoch": "3"}
    for entry, (topic, type_name) in zip(info["topics_with_message_count"], TOPICS.items()):
        assert list(entry) == ["topic_metadata", "message_count"] and entry["message_count"] == 3
        assert entry["topic_metadata"] == {
            "name": topic, "type": type_name, "serialization_format": "cdr",
            "offered_qos_profiles": [RELIABLE], "type_description_hash": type_hash(type_name)}
        assert list(entry["topic_metadata"]["offered_qos_profiles"][0]) == list(RELIABLE)


def test_empty_bag_and_topic_without_messages(tmp_path):
    with BagWriter(tmp_path / "empty") as bag:
        bag.add_topic("/quiet", "std_msgs/msg/String", [])
    info = yaml.safe_load((tmp_path / "empty" / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["message_count"] == 0 and info["custom_data"] is None
    assert info["topics_with_message_count"][0]["topic_metadata"]["offered_qos_profiles"] == []
    with BagReader(tmp_path / "empty") as bag:
        assert [(t.name, t.message_count) for t in bag.topics] == [("/quiet", 0)]
        assert list(bag.messages()) == [] and not bag.truncated
    with RosbagsReader(tmp_path / "empty") as reader:
        assert reader.message_count == 0


# -- message definitions -------------------------------------------------------------------------
def _msg(pkg: str, name: str) -> str:
    return (Path(get_package_share_directory(pkg)) / "msg" / f"{name}.msg").read_text()


def test_joint_state_definition_is_rosbag2s_text():
    sep = "\n" + "=" * 80 + "\n"
    expected = (_msg("sensor_msgs", "JointState")
                + sep + "MSG: std_msgs/Header\n" + _msg("std_msgs", "Header")
                + sep + "MSG: builtin_interfaces/Time\n" + _msg("builtin_interfaces", "Time"))
    assert full_definition("sensor_msgs/msg/JointState") == expected
    assert full_definition("sensor_msgs/msg/JointState").count("# This is a message that holds data") == 1


def test_nested_definitions_order_depth_first_alphabetical():
    def names(type_name):
        return [line[5:] for line in full_definition(type_name).splitlines() if line.startswith("MSG: ")]

    assert names("nav_msgs/msg/Odometry") == [
        "geometry_msgs/PoseWithCovariance", "geometry_msgs/Pose", "geometry_msgs/Point", "geometry_msgs/Quaternion",
        "geometry_msgs/TwistWithCovariance", "geometry_msgs/Twist", "geometry_msgs/Vector3",
        "std_msgs/Header", "builtin_interfaces/Time"]
    # same-package fields ("DiagnosticStatus[] status", "KeyValue[] values") get the package prefixed
    assert names("diagnostic_msgs/msg/DiagnosticArray") == [
        "diagnostic_msgs/DiagnosticStatus", "diagnostic_msgs/KeyValue", "std_msgs/Header", "builtin_interfaces/Time"]
    assert names("trajectory_msgs/msg/JointTrajectory") == [
        "std_msgs/Header", "builtin_interfaces/Time", "trajectory_msgs/JointTrajectoryPoint",
        "builtin_interfaces/Duration"]
    assert names("rcl_interfaces/msg/ParameterEvent") == [
        "builtin_interfaces/Time", "rcl_interfaces/Parameter", "rcl_interfaces/ParameterValue"]
    assert names("std_msgs/msg/String") == []


def test_dependency_parser_handles_msg_syntax():
    text = "\n".join([
        "# comment naming geometry_msgs/Point p",
        "  # indented comment",
        "",
        "int32 X=5  # a constant",
        'string NAME="a b"',
        "string<=10 bounded",
        "wstring wide",
        "float64[] values",
        "uint8[4] fixed",
        "int16[<=3] bounded_array",
        "float32 with_default 1.5",
        'string[] strings ["a", "b"]',
        "Local local",
        "Local[<=2] locals",
        "std_msgs/Header header",
        "geometry_msgs/Point[3] points  # trailing comment",
    ])
    assert dependencies(text, "my_pkg") == ["geometry_msgs/Point", "my_pkg/Local", "std_msgs/Header"]


@pytest.mark.parametrize("type_name", sorted(set(TOPICS.values())))
def test_type_hash_matches_rosbags_computation(type_name):
    assert type_hash(type_name) == get_typestore(Stores.ROS2_JAZZY).hash_rihs01(type_name)


def test_unresolvable_type_fails_for_that_topic_only(tmp_path):
    with pytest.raises(BagError, match="no_such_pkg/msg/Thing"):
        full_definition("no_such_pkg/msg/Thing")
    with pytest.raises(BagError, match="std_msgs/msg/NoSuchType"):
        full_definition("std_msgs/msg/NoSuchType")
    with pytest.raises(BagError, match="not of the form"):
        full_definition("JointState")
    assert type_hash("no_such_pkg/msg/Thing") == ""
    datas = [exact_cdr(String(data="kept"))]
    with BagWriter(tmp_path / "bag") as bag:
        with pytest.raises(BagError, match="no_such_pkg/msg/Thing"):
            bag.add_topic("/broken", "no_such_pkg/msg/Thing", [])
        bag.add_topic("/ok", "std_msgs/msg/String", [])
        bag.write("/ok", datas[0], 5)
        with pytest.raises(BagError, match="/broken"):
            bag.write("/broken", b"\x00\x01\x00\x00", 6)
    with BagReader(tmp_path / "bag") as bag:
        assert [t.name for t in bag.topics] == ["/ok"]
        assert [m.data for m in bag.messages()] == datas


# -- the writer's guarantees ---------------------------------------------------------------------
def test_existing_folder_is_never_overwritten(tmp_path):
    existing = tmp_path / "run1"
    existing.mkdir()
    (existing / "keep.txt").write_text("old data")
    with pytest.raises(BagExistsError) as caught:
        BagWriter(existing)
    assert str(existing) in str(caught.value) and "not overwriting" in str(caught.value)
    assert len(str(caught.value).splitlines()) == 1
    assert sorted(p.name for p in existing.iterdir()) == ["keep.txt"]
    assert isinstance(caught.value, BagError) and isinstance(caught.value, ValueError)


class FakeClock:
    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


def _read_copy(src: Path, dst: Path) -> BagReader:
    shutil.copyfile(src, dst)
    return BagReader(dst)


def test_flush_period_puts_chunks_on_disk_while_open(tmp_path):
    clock = FakeClock()
    datas = [exact_cdr(String(data=f"m{i}")) for i in range(8)]
    bag = BagWriter(tmp_path / "live", flush_period_s=1.0, clock=clock)
    bag.add_topic("/s", "std_msgs/msg/String", [])
    live = tmp_path / "live" / "live_0.mcap"
    for i in range(5):  # within one flush period: all still in the chunk in memory
        clock.now = 0.1 * i
        bag.write("/s", datas[i], 100 + i)
    with _read_copy(live, tmp_path / "copy1.mcap") as copy:
        assert copy.truncated and list(copy.messages()) == []
    clock.now = 1.0  # the oldest unflushed message is now one period old: this write closes the chunk
    bag.write("/s", datas[5], 105)
    with _read_copy(live, tmp_path / "copy2.mcap") as copy:
        assert copy.truncated and [m.data for m in copy.messages()] == datas[:6]
    clock.now = 1.2
    bag.write("/s", datas[6], 106)
    bag.flush()  # the recorder's timer: an idle stream is saved too
    bag.flush()  # nothing pending: no empty chunk
    with _read_copy(live, tmp_path / "copy3.mcap") as copy:
        assert [m.data for m in copy.messages()] == datas[:7]
    bag.write("/s", datas[7], 107)
    stats = bag.close()
    assert bag.close() is not None  # idempotent
    assert stats.messages == 8 and stats.topics["/s"].messages == 8
    assert stats.bytes == sum(map(len, datas)) and stats.files == ["live_0.mcap"]
    with BagReader(tmp_path / "live") as done:
        assert not done.truncated and [m.data for m in done.messages()] == datas


def test_split_by_size_gives_several_files_read_in_order(tmp_path):
    datas = simple_bag(tmp_path / "split", 3000, chunk_size=16 * 1024, split_max_bytes=40 * 1024)
    files = sorted((tmp_path / "split").glob("*.mcap"))
    assert len(files) >= 3
    info = yaml.safe_load((tmp_path / "split" / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["relative_file_paths"] == [f"split_{i}.mcap" for i in range(len(files))]
    assert [f["path"] for f in info["files"]] == info["relative_file_paths"]
    assert sum(f["message_count"] for f in info["files"]) == 3000 == info["message_count"]
    with BagReader(tmp_path / "split") as bag:
        got = list(bag.messages())
        assert bag.topics[0].message_count == 3000
    assert [m.data for m in got] == datas and [m.log_time_ns for m in got] == [1000 + 10 * i for i in range(3000)]
    with RosbagsReader(tmp_path / "split") as reader:
        assert [bytes(raw) for _, _, raw in reader.messages()] == datas
    total = 0
    for f in files:  # each file stands alone: schema and channel re-registered
        with BagReader(f) as part:
            assert part.topics[0].type == "std_msgs/msg/String" and part.topics[0].offered_qos == [RELIABLE]
            total += len(list(part.messages()))
    assert total == 3000


def test_split_by_duration(tmp_path):
    simple_bag(tmp_path / "dur", 100, split_max_duration_s=250e-9)  # messages 10 ns apart
    info = yaml.safe_load((tmp_path / "dur" / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert len(info["files"]) == 4
    for f in info["files"]:
        assert f["duration"]["nanoseconds"] <= 250
    with BagReader(tmp_path / "dur") as bag:
        assert len(list(bag.messages())) == 100


def test_uncompressed_and_out_of_order_times(tmp_path):
    rng = np.random.default_rng(7)
    times = [int(t) for t in rng.integers(0, 500, size=2000)]
    datas = [exact_cdr(String(data=f"{i}")) for i in range(2000)]
    with BagWriter(tmp_path / "raw", compression="none", chunk_size=4096) as bag:
        bag.add_topic("/a", "std_msgs/msg/String", [])
        bag.add_topic("/b", "std_msgs/msg/String", [])
        for i, (t, d) in enumerate(zip(times, datas)):
            bag.write("/a" if i % 3 else "/b", d, t, t + 1)
    with BagReader(tmp_path / "raw") as bag:
        got = list(bag.messages())
        only_b = list(bag.messages(topics="/b", start_ns=100, end_ns=200))
    order = sorted(range(2000), key=lambda i: times[i])  # stable: ties keep write order
    assert [m.data for m in got] == [datas[i] for i in order]
    assert [m.data for m in only_b] == [datas[i] for i in order if i % 3 == 0 and 100 <= times[i] < 200]
    with open(tmp_path / "raw" / "raw_0.mcap", "rb") as stream:
        assert {ci.compression for ci in make_reader(stream).get_summary().chunk_indexes} == {""}


def test_out_of_order_times_within_one_chunk_come_back_sorted(tmp_path):
    """One chunk (default size) holding messages written out of log-time order: the reader
    sorts them (across chunks the merge does it; within a chunk only the sort does)."""
    times = [int(t) for t in np.random.default_rng(8).permutation(50)]
    datas = [exact_cdr(String(data=f"{i}")) for i in range(50)]
    with BagWriter(tmp_path / "one") as bag:
        bag.add_topic("/a", "std_msgs/msg/String", [])
        for t, d in zip(times, datas):
            bag.write("/a", d, t)
    with open(tmp_path / "one" / "one_0.mcap", "rb") as stream:
        assert len(make_reader(stream).get_summary().chunk_indexes) == 1
    with BagReader(tmp_path / "one") as bag:
        got = list(bag.messages())
    assert [m.log_time_ns for m in got] == list(range(50))
    assert [m.data for m in got] == [datas[times.index(t)] for t in range(50)]


def _fill_disk_after(monkeypatch, limit: int) -> None:
    """Let the file wrapper's write(2) calls put `limit` bytes in total, then fail with ENOSPC,
    a partial write first, as a full disk does."""
    state = {"left": limit}
    real = writer_module._DiskFile.raw_write

    def raw_write(self, data):
        if state["left"] <= 0:
            raise OSError(errno.ENOSPC, "No space left on device")
        part = data[: state["left"]]
        state["left"] -= len(part)
        return real(self, part)

    monkeypatch.setattr(writer_module._DiskFile, "raw_write", raw_write)


def test_disk_full_raises_once_and_keeps_what_was_written(tmp_path, monkeypatch):
    rng = np.random.default_rng(3)  # incompressible payloads, so the disk fills
    datas = [exact_cdr(String(data=f"{i:05d} " + rng.bytes(100).hex())) for i in range(3000)]
    _fill_disk_after(monkeypatch, 100_000)
    bag = BagWriter(tmp_path / "full", chunk_size=8 * 1024)
    bag.add_topic("/s", "std_msgs/msg/String", [RELIABLE])
    errors = []
    for i, data in enumerate(datas):
        try:
            bag.write("/s", data, 1000 + i)
        except BagWriteError as exc:
            errors.append((i, exc))
    assert len(errors) == 1
    index, error = errors[0]
    assert "full_0.mcap" in str(error) and "No space left on device" in str(error)
    assert error.errno == errno.ENOSPC and bag.error is error
    stats = bag.close()  # after the error: no exception, no metadata.yaml with wrong counts
    assert stats.dropped == len(datas) - index - 1 and stats.error is error
    assert not (tmp_path / "full" / "metadata.yaml").exists()
    size = (tmp_path / "full" / "full_0.mcap").stat().st_size
    assert size <= 100_000
    with BagReader(tmp_path / "full") as reader:  # what reached the disk reads back intact
        got = [m.data for m in reader.messages()]
        assert reader.truncated
    assert 0 < len(got) <= index and got == datas[: len(got)]


def test_disk_full_at_open_names_the_file(tmp_path, monkeypatch):
    _fill_disk_after(monkeypatch, 0)
    with pytest.raises(BagWriteError, match="No space left on device"):
        BagWriter(tmp_path / "nospace")


# -- reading what other writers wrote, and broken input ------------------------------------------
def test_reads_bag_written_by_rosbags(tmp_path):
    store = get_typestore(Stores.ROS2_JAZZY)
    js = store.types["sensor_msgs/msg/JointState"]
    header = store.types["std_msgs/msg/Header"]
    time_type = store.types["builtin_interfaces/msg/Time"]
    writer = RosbagsWriter(tmp_path / "theirs", version=9, storage_plugin=StoragePlugin.MCAP)
    written = []
    with writer:
        conn = writer.add_connection("/joint_states", "sensor_msgs/msg/JointState", typestore=store)
        text = writer.add_connection("/text", "std_msgs/msg/String", typestore=store)
        for i in range(50):
            msg = js(header=header(stamp=time_type(sec=i, nanosec=0), frame_id="f"), name=JOINTS,
                     position=np.arange(13, dtype=np.float64) * i, velocity=np.zeros(0), effort=np.zeros(0))
            data = bytes(store.serialize_cdr(msg, "sensor_msgs/msg/JointState"))
            writer.write(conn, 10_000 + i, data)
            written.append(("/joint_states", data, 10_000 + i))
            if i % 10 == 0:
                note = store.types["std_msgs/msg/String"](data=f"t{i}")
                data = bytes(store.serialize_cdr(note, "std_msgs/msg/String"))
                writer.write(text, 10_000 + i, data)
                written.append(("/text", data, 10_000 + i))
    assert [p.name for p in (tmp_path / "theirs").glob("*.mcap")] == ["theirs.mcap"]  # no _0
    for source in (tmp_path / "theirs", tmp_path / "theirs" / "theirs.mcap"):
        with BagReader(source) as bag:
            assert {t.name: (t.type, t.message_count) for t in bag.topics} == {
                "/joint_states": ("sensor_msgs/msg/JointState", 50), "/text": ("std_msgs/msg/String", 5)}
            got = list(bag.messages())
            assert not bag.truncated
        assert [(m.topic, m.data, m.log_time_ns) for m in got] == written
        assert all(m.publish_time_ns == m.log_time_ns for m in got)
        assert decode(got[-1]).position.tolist() == [49.0 * k for k in range(13)]


def test_reads_a_folder_without_metadata_yaml(tmp_path):
    datas = simple_bag(tmp_path / "nometa", 500, chunk_size=2048, split_max_bytes=4096)
    (tmp_path / "nometa" / "metadata.yaml").unlink()
    with BagReader(tmp_path / "nometa") as bag:
        assert len(bag.files) > 10  # more than the reader keeps open at once
        assert [m.data for m in bag.messages()] == datas
        assert bag.topics[0].offered_qos == [RELIABLE]  # from the channel metadata
        assert bag.topics[0].type_hash == type_hash("std_msgs/msg/String")


def test_not_a_bag_is_a_clear_error(tmp_path):
    with pytest.raises(BagError, match="no bag at"):
        BagReader(tmp_path / "missing")
    (tmp_path / "empty").mkdir()
    with pytest.raises(BagError, match="not a bag"):
        BagReader(tmp_path / "empty")
    (tmp_path / "notes.mcap").write_bytes(b"hello world, not mcap at all")
    with pytest.raises(BagError, match="not an MCAP file"):
        BagReader(tmp_path / "notes.mcap")
    (tmp_path / "badmeta").mkdir()
    (tmp_path / "badmeta" / "metadata.yaml").write_text("just: text\n")
    with pytest.raises(BagError, match="not rosbag2 metadata"):
        BagReader(tmp_path / "badmeta")
