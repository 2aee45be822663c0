"""bag/writer.py: BagWriter writes rosbag2 MCAP bags the independent readers read, and keeps
what reached the disk when the disk, the kernel or a kill stops it.

Real messages (rclpy types serialized by rclpy), real files; the independent readers are the
`rosbags` library (which validates metadata.yaml and the MCAP layout) and `mcap_ros2` (which
decodes with the schema text we wrote). Nothing of mcap or rosbags is mocked; the disk-full
case replaces only the single write(2) call of our file wrapper; killed writers and a real
write refusal from the kernel run in subprocesses. No timing thresholds.
"""

from __future__ import annotations

import array
import dataclasses
import errno
import json
import os
import shutil
import signal
import subprocess
import sys
import textwrap
import types
import warnings
from pathlib import Path

import numpy as np
import pytest
import yaml
from mcap.reader import make_reader
from rosbags.rosbag2 import Reader as RosbagsReader
from rosbags.typesys import Stores, get_typestore
from std_msgs.msg import String
from support.bags import RELIABLE, TOPICS, V9_KEYS, all_types_bag, exact_cdr, simple_bag, string_cdr

from input_design_ros.bag import (
    BagError,
    BagExistsError,
    BagReader,
    BagWriteError,
    BagWriter,
    full_definition,
    type_hash,
)
from input_design_ros.bag import writer as writer_module


@pytest.fixture(scope="module")
def full_bag(tmp_path_factory):
    return all_types_bag(tmp_path_factory.mktemp("bags"))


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


# -- what other readers see ------------------------------------------------------------------------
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


# -- a writer killed, or refused by the kernel ----------------------------------------------------
def run_child(script: str, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", textwrap.dedent(script), *args], capture_output=True, text=True,
                          timeout=120, env=dict(os.environ))


KILLED_WRITER = """
    import os, signal, struct, sys
    from input_design_ros.bag import BagWriter

    def cdr(text):
        raw = text.encode() + b"\\x00"
        return b"\\x00\\x01\\x00\\x00" + struct.pack("<I", len(raw)) + raw

    path, flushed, more = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
    bag = BagWriter(path, chunk_size=1 << 20, flush_period_s=3600.0)
    bag.add_topic("/s", "std_msgs/msg/String", [])
    for i in range(flushed + more):
        bag.write("/s", cdr(f"message {i}"), 1000 + i, 500 + i)
        if i + 1 == flushed:
            bag.flush()  # what the recorder's timer does
    sys.stdout.flush()
    os.kill(os.getpid(), signal.SIGKILL)  # no close(): the last chunk is only in memory
"""


def test_sigkilled_writer_leaves_a_readable_bag(tmp_path):
    result = run_child(KILLED_WRITER, str(tmp_path / "killed"), "700", "40")
    assert result.returncode == -signal.SIGKILL, result.stderr
    assert sorted(p.name for p in (tmp_path / "killed").iterdir()) == ["killed_0.mcap"]  # no metadata.yaml
    with BagReader(tmp_path / "killed") as bag:
        assert bag.truncated and bag.problems
        got = list(bag.messages())
        assert [t.message_count for t in bag.topics] == [700]
    assert [m.data for m in got] == [string_cdr(f"message {i}") for i in range(700)]
    assert [(m.log_time_ns, m.publish_time_ns) for m in got] == [(1000 + i, 500 + i) for i in range(700)]


FILE_SIZE_LIMITED_WRITER = """
    import json, resource, signal, struct, sys
    from input_design_ros.bag import BagWriteError, BagWriter

    def cdr(text):
        raw = text.encode() + b"\\x00"
        return b"\\x00\\x01\\x00\\x00" + struct.pack("<I", len(raw)) + raw

    limit = int(sys.argv[2])
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # then write(2) fails with EFBIG instead
    resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))
    bag = BagWriter(sys.argv[1], compression="none", chunk_size=8192)
    bag.add_topic("/s", "std_msgs/msg/String", [])
    raised = []
    for i in range(2000):
        try:
            bag.write("/s", cdr(f"{i:06d} " + "payload " * 12), 1000 + i)
        except BagWriteError as exc:
            raised.append({"index": i, "text": str(exc), "errno": exc.errno})
    stats = bag.close()
    print(json.dumps({"raised": raised, "dropped": stats.dropped}))
"""


def test_kernel_refusing_writes_raises_once_and_keeps_the_file_valid(tmp_path):
    limit = 60_000
    result = run_child(FILE_SIZE_LIMITED_WRITER, str(tmp_path / "limited"), str(limit))
    assert result.returncode == 0, result.stderr
    report = json.loads(result.stdout)
    assert len(report["raised"]) == 1
    raised = report["raised"][0]
    assert raised["errno"] == errno.EFBIG and os.strerror(errno.EFBIG) in raised["text"]
    assert "limited_0.mcap" in raised["text"]
    assert report["dropped"] == 2000 - raised["index"] - 1
    size = (tmp_path / "limited" / "limited_0.mcap").stat().st_size
    assert size <= limit
    with BagReader(tmp_path / "limited") as bag:
        got = [m.data for m in bag.messages()]
        assert bag.truncated
    assert 0 < len(got) <= raised["index"]
    assert got == [string_cdr(f"{i:06d} " + "payload " * 12) for i in range(len(got))]
