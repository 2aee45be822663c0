"""BagWriter / BagReader throughput on a JointState stream, zstd chunks against uncompressed.

The stream is what the recorder writes for the plant's /joint_states: ``sensor_msgs/msg/JointState``
with 13 names and 13 positions (velocity and effort empty), serialized once by rclpy and trimmed
to its exact CDR length, the stamp bytes varied per message so chunks do not compress to nothing.
Times ``BagWriter.write`` for ``--messages`` messages (default 2e5) plus ``close()``, with
``compression="zstd"`` and, as the baseline in the same run, ``"none"``; then
``BagReader.messages()`` over each bag, reported per 1e5 messages. Sizes are the ``.mcap`` files.

Usage:  .venv/bin/python bench/bench_bag.py [--messages 200000] [--repeats 3]
"""

from __future__ import annotations

import argparse
import shutil
import struct
import tempfile
from pathlib import Path

import _util  # noqa: F401  (puts the checkout on sys.path)
from _util import emit, log, machine, protect_stdout, summary, timed

protect_stdout()
from rclpy.serialization import deserialize_message, serialize_message  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

from input_design_ros.bag import BagReader, BagWriter  # noqa: E402

TOPIC = "/joint_states"
TYPE = "sensor_msgs/msg/JointState"
QOS = [{"history": "keep_last", "depth": 10, "reliability": "reliable", "durability": "volatile"}]


def exact_cdr(msg) -> bytes:
    """Shortest prefix of rclpy's buffer that deserializes back equal (its tail may be junk)."""
    raw = bytes(serialize_message(msg))
    lo, hi = 4, len(raw)
    while lo < hi:
        mid = (lo + hi) // 2
        try:
            ok = deserialize_message(raw[:mid], JointState) == msg
        except Exception:  # noqa: BLE001 - rclpy raises RMWError for a short buffer
            ok = False
        lo, hi = (lo, mid) if ok else (mid + 1, hi)
    return raw[:hi]


def payloads(n: int) -> list[bytes]:
    msg = JointState(name=[f"joint_{i}" for i in range(13)], position=[0.1 * i for i in range(13)])
    msg.header.frame_id = "base_link"
    base = bytearray(exact_cdr(msg))
    out = []
    for k in range(n):  # header.stamp (sec, nanosec) sits right after the 4-byte CDR header
        struct.pack_into("<iI", base, 4, 1_700_000_000 + k // 100, (k % 100) * 10_000_000)
        out.append(bytes(base))
    return out


def write_bag(path: Path, datas: list[bytes], compression: str) -> None:
    t0 = 1_700_000_000_000_000_000
    with BagWriter(path, compression=compression) as bag:
        bag.add_topic(TOPIC, TYPE, QOS)
        for k, data in enumerate(datas):
            bag.write(TOPIC, data, t0 + k * 10_000_000, t0 + k * 10_000_000 - 50_000)


def read_bag(path: Path) -> int:
    n = 0
    with BagReader(path) as bag:
        for _ in bag.messages():
            n += 1
    return n


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--messages", type=int, default=200_000)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    datas = payloads(args.messages)
    payload_mb = sum(map(len, datas)) / 1e6
    result = {"bench": "bag", "messages": args.messages, "message_bytes": len(datas[0]), "machine": machine()}
    work = Path(tempfile.mkdtemp(prefix="bench_bag_"))
    try:
        for compression in ("zstd", "none"):
            counter = iter(range(1_000_000))

            def write_once() -> Path:
                path = work / f"{compression}_{next(counter)}"
                write_bag(path, datas, compression)
                return path

            log(f"writing {args.messages} messages, compression={compression}")
            times, path = timed(write_once, repeats=args.repeats)
            size = sum(p.stat().st_size for p in path.glob("*.mcap"))
            log(f"reading {path.name}")
            read_times, count = timed(lambda: read_bag(path), repeats=args.repeats)
            assert count == args.messages
            best = min(times)
            result[f"write_{compression}"] = {
                **summary(times),
                "messages_per_s": args.messages / best,
                "payload_MB_per_s": payload_mb / best,
                "file_MB_per_s": size / 1e6 / best,
                "file_bytes": size,
                "file_bytes_per_message": size / args.messages,
            }
            result[f"read_{compression}"] = {
                **summary(read_times),
                "s_per_1e5_messages": min(read_times) * 1e5 / args.messages,
                "messages_per_s": args.messages / min(read_times),
            }
        result["zstd_vs_none"] = {
            "write_time_ratio": result["write_zstd"]["min_s"] / result["write_none"]["min_s"],
            "size_ratio": result["write_zstd"]["file_bytes"] / result["write_none"]["file_bytes"],
            "read_time_ratio": result["read_zstd"]["min_s"] / result["read_none"]["min_s"],
        }
    finally:
        shutil.rmtree(work, ignore_errors=True)
    emit(result)


if __name__ == "__main__":
    main()
