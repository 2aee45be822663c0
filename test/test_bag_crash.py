"""input_design_ros.bag after a crash: a killed writer, a torn file, a corrupt chunk, a real
write refusal from the kernel. Whatever reached the disk in whole chunks must read back, with
``truncated`` set and no exception. Subprocesses are real; nothing is mocked; no timing.
"""

from __future__ import annotations

import errno
import json
import os
import shutil
import signal
import struct
import subprocess
import sys
import textwrap

import pytest
from mcap.reader import make_reader

from input_design_ros.bag import BagReader, BagWriter


def string_cdr(text: str) -> bytes:
    """The exact CDR (little endian) of std_msgs/msg/String: header, length with NUL, text, NUL."""
    raw = text.encode() + b"\x00"
    return b"\x00\x01\x00\x00" + struct.pack("<I", len(raw)) + raw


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
