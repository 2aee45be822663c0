"""bag/reader.py: BagReader reads bags (ours, the rosbags library's, folders without metadata) in
log-time order, and after a crash - a torn file, a corrupt chunk, a copy of a bag still being
written - whatever reached the disk in whole chunks, with ``truncated`` set and no exception.
Real files; nothing is mocked; no timing.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import textwrap

import numpy as np
import pytest
from mcap.reader import make_reader
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2 import Writer as RosbagsWriter
from rosbags.typesys import Stores, get_typestore
from std_msgs.msg import String
from support.bags import JOINTS, RELIABLE, TOPICS, all_types_bag, exact_cdr, simple_bag, string_cdr

from input_design_ros.bag import BagError, BagReader, BagWriter, decode, type_hash


@pytest.fixture(scope="module")
def full_bag(tmp_path_factory):
    return all_types_bag(tmp_path_factory.mktemp("bags"))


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


@pytest.mark.slow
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


# -- after a crash ------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def closed_bag(tmp_path_factory):
    """A finished bag of 1200 messages in small zstd chunks, its bytes, and its chunk extents."""
    path = tmp_path_factory.mktemp("torn") / "whole"
    datas = [string_cdr(f"number {i:05d} {'#' * (i % 37)}") for i in range(1200)]
    with BagWriter(path, chunk_size=2048) as bag:
        bag.add_topic("/s", "std_msgs/msg/String", [])
        for i, data in enumerate(datas):
            bag.write("/s", data, 10 * i)
    file = path / "whole_0.mcap"
    with open(file, "rb") as stream:
        chunks = [(ci.chunk_start_offset, ci.chunk_start_offset + ci.chunk_length, ci.message_end_time)
                  for ci in make_reader(stream).get_summary().chunk_indexes]
    return file.read_bytes(), datas, chunks


@pytest.mark.slow
def test_file_cut_anywhere_reads_up_to_its_last_whole_chunk(tmp_path, closed_bag):
    blob, datas, chunks = closed_bag
    assert len(chunks) > 20
    cuts = set(range(0, len(blob), max(1, len(blob) // 150)))
    for start, end, _ in chunks:  # around every chunk boundary, where off-by-ones live
        cuts |= {start - 1, start, start + 1, start + 9, end - 1, end, end + 1, end + 30}
    cuts |= {len(blob) - 1, len(blob) - 8}
    cut_file = tmp_path / "cut.mcap"
    for cut in sorted(c for c in cuts if 0 <= c < len(blob)):
        cut_file.write_bytes(blob[:cut])
        whole = [last for _, end, last in chunks if end <= cut]
        expected = datas[: (whole[-1] // 10 + 1) if whole else 0]
        if cut < 8:  # not even the magic: not an MCAP file, a clear BagError
            with pytest.raises(ValueError, match="not an MCAP file"):
                BagReader(cut_file)
            continue
        with BagReader(cut_file) as bag:
            got = [m.data for m in bag.messages()]
            assert bag.truncated, cut
        assert got == expected, f"cut at byte {cut} of {len(blob)}"


def test_corrupt_chunk_in_the_middle_is_skipped_and_reported(tmp_path, closed_bag):
    blob, datas, chunks = closed_bag
    start, end, last = chunks[5]
    first = chunks[4][2] // 10 + 1
    damaged = bytearray(blob)
    damaged[start + 60:end - 4] = bytes(end - 4 - start - 60)  # zeros, as after a power cut
    (tmp_path / "bad.mcap").write_bytes(bytes(damaged))
    with BagReader(tmp_path / "bad.mcap") as bag:
        got = [m.data for m in bag.messages()]
        assert bag.truncated and any("unreadable chunk" in p for p in bag.problems)
    assert got == datas[:first] + datas[last // 10 + 1:]


def test_copy_taken_while_recording_reads(tmp_path):
    bag = BagWriter(tmp_path / "open", chunk_size=1024)
    bag.add_topic("/s", "std_msgs/msg/String", [])
    for i in range(500):
        bag.write("/s", string_cdr(f"m{i}"), i)
    shutil.copyfile(tmp_path / "open" / "open_0.mcap", tmp_path / "snapshot.mcap")
    bag.close()
    with BagReader(tmp_path / "snapshot.mcap") as snap:
        got = [m.data for m in snap.messages()]
        assert snap.truncated
    assert 0 < len(got) < 500 and got == [string_cdr(f"m{i}") for i in range(len(got))]


def test_reading_needs_no_ros(tmp_path):
    with BagWriter(tmp_path / "plain") as bag:
        bag.add_topic("/s", "std_msgs/msg/String", [])
        bag.write("/s", string_cdr("no ros here"), 1)
    env = {k: v for k, v in os.environ.items() if k not in ("AMENT_PREFIX_PATH", "RMW_IMPLEMENTATION")}
    script = textwrap.dedent("""
        import sys
        from input_design_ros.bag import BagReader
        with BagReader(sys.argv[1]) as bag:
            print(len(list(bag.messages())), bag.topics[0].type)
        loaded = [m for m in sys.modules if m.split(".")[0] in ("rclpy", "ament_index_python", "std_msgs")]
        print("ros modules:", loaded)
    """)
    result = subprocess.run([sys.executable, "-c", script, str(tmp_path / "plain")], capture_output=True,
                            text=True, timeout=60, env=env)
    assert result.returncode == 0, result.stderr
    assert result.stdout.splitlines() == ["1 std_msgs/msg/String", "ros modules: []"]
