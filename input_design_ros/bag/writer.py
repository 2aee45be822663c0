"""BagWriter: a rosbag2 (Jazzy) bag on MCAP, written from serialized CDR bytes, no rosbag2 needed.

Layout: ``<path>/<name>_0.mcap`` (``_1``, ... after a split) and, at close, ``<path>/metadata.yaml``.
Each file: profile ``ros2``; one ``ros2msg`` schema per type; one ``cdr`` channel per topic with
``offered_qos_profiles`` and ``topic_type_hash``; a ``rosbag2`` Metadata record at open and again
at close (readers take the last); zstd- or un-compressed chunks with message indexes; summary
with statistics at close. Times are integer nanoseconds.

Durability: a chunk goes to the OS (``write(2)``, no fsync) when it is full, when its oldest
message is ``flush_period_s`` old (checked in ``write``), and on ``flush()`` (the recorder calls
it from a timer so a stream that went quiet is saved too). A killed process loses at most the
chunk in progress; ``BagReader`` reads such a file up to its last whole chunk.

Compression is MCAP chunk compression, as rosbag2's storage presets (``zstd_fast``,
``zstd_small``) do it, so metadata.yaml keeps ``compression_format: ""`` and
``compression_mode: ""``: those two fields describe rosbag2's own layer (``--compression-mode
file|message``), which compresses whole files (``.mcap.zstd``) or each message's bytes, and
which this writer does not use.
"""

from __future__ import annotations

import os
import threading
import time
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .. import __version__
from .errors import BagError, BagExistsError, BagWriteError
from .metadata import BagInfo, FileRecord, TopicRecord, serialized_metadata, write_metadata_file
from .msgdefs import canonical_type_name, full_definition, hash_to_str
from .msgdefs import type_hash as default_type_hash
from .qos import dump_qos_list, qos_to_dict

DEFAULT_CHUNK_SIZE = 768 * 1024  # rosbag2's MCAP default
# Per-message bytes of a Message record besides its data (opcode, length, channel id, sequence,
# two times) plus its message-index entry: for the split-size estimate of the open chunk.
_MESSAGE_OVERHEAD = 9 + 2 + 4 + 8 + 8 + 16


@dataclass
class TopicStats:
    """Messages and payload bytes written on one topic."""

    messages: int = 0
    bytes: int = 0


@dataclass
class BagStats:
    """What a BagWriter wrote: totals, per topic, the files, and messages dropped after a disk error."""

    messages: int = 0
    bytes: int = 0
    topics: dict[str, TopicStats] = field(default_factory=dict)
    files: list[str] = field(default_factory=list)
    dropped: int = 0
    error: BagWriteError | None = None


class _DiskFile:
    """The raw file under one ``.mcap``: no user-space buffer, so each write reaches the OS at once.

    A write the OS refuses part-way is cut back off (ftruncate), so the file always ends on the
    boundary of whole records the MCAP writer handed over.
    """

    def __init__(self, path: Path) -> None:
        self.path = path
        # O_EXCL: never open a file that exists, even if the folder was made by us a moment ago.
        self._fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_CLOEXEC", 0), 0o644)
        self.size = 0

    def raw_write(self, data: memoryview) -> int:
        """One ``write(2)``; the seam tests replace to simulate a full disk."""
        return os.write(self._fd, data)

    def write(self, data: bytes | bytearray | memoryview) -> int:
        view = memoryview(data).cast("B")
        done = 0
        try:
            while done < len(view):
                done += self.raw_write(view[done:])
        except OSError:
            try:
                os.ftruncate(self._fd, self.size)
                os.lseek(self._fd, self.size, os.SEEK_SET)
            except OSError:
                pass  # the original error is the one to report
            raise
        self.size += done
        return done

    def tell(self) -> int:
        return self.size

    def flush(self) -> None:
        """Nothing is buffered here; the MCAP writer calls this after finishing a chunk."""

    def sync(self) -> None:
        os.fsync(self._fd)

    def close(self) -> None:
        if self._fd >= 0:
            fd, self._fd = self._fd, -1
            os.close(fd)


@dataclass
class _Topic:
    record: TopicRecord
    definition: str
    bytes: int = 0
    channel_id: int = 0


class BagWriter:
    """Write a rosbag2 bag folder of MCAP files from already-serialized CDR messages.

    ``path`` is the bag folder and must not exist (BagExistsError). ``compression`` is the MCAP
    chunk compression, ``"zstd"`` or ``"none"``. ``chunk_size`` in bytes (uncompressed).
    ``flush_period_s``: the longest a written message waits in memory before its chunk goes to
    the OS. ``split_max_bytes`` / ``split_max_duration_s``: start ``<name>_<N+1>.mcap`` when the
    current file has reached that size / log-time span. ``custom_data``: string map for
    metadata. ``clock``: seconds, monotonic, for the flush period only.

    Thread-safe (one lock), so a timer may call ``flush()`` while callbacks ``write()``.
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        *,
        compression: str = "zstd",
        chunk_size: int = DEFAULT_CHUNK_SIZE,
        flush_period_s: float = 1.0,
        split_max_bytes: int | None = None,
        split_max_duration_s: float | None = None,
        custom_data: Mapping[str, str] | None = None,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        from mcap.writer import CompressionType

        compressions = {"zstd": CompressionType.ZSTD, "none": CompressionType.NONE}
        if compression not in compressions:
            raise BagError(f"compression must be one of {sorted(compressions)}, not {compression!r}")
        if chunk_size <= 0 or flush_period_s <= 0:
            raise BagError("chunk_size and flush_period_s must be positive")
        self.path = Path(path)
        if self.path.exists() or self.path.is_symlink():
            raise BagExistsError(str(self.path))
        try:
            self.path.mkdir(parents=True)
        except FileExistsError:
            raise BagExistsError(str(self.path)) from None
        except OSError as exc:
            raise BagWriteError(str(self.path), exc) from exc
        self._name = self.path.name
        self._compression = compressions[compression]
        self._chunk_size = int(chunk_size)
        self._flush_period = float(flush_period_s)
        self._split_bytes = int(split_max_bytes) if split_max_bytes else None
        self._split_ns = int(split_max_duration_s * 1e9) if split_max_duration_s else None
        self._clock = clock
        self._info = BagInfo(custom_data={str(k): str(v) for k, v in (custom_data or {}).items()})
        self._topics: dict[str, _Topic] = {}
        self._lock = threading.RLock()
        self._error: BagWriteError | None = None
        self._closed = False
        self._dropped = 0
        self._disk: _DiskFile | None = None
        self._mcap: Any = None
        self._file: FileRecord | None = None
        self._schema_ids: dict[str, int] = {}
        self._pending = 0  # messages in the chunk in progress
        self._pending_bytes = 0
        self._pending_since = 0.0
        self._disk_size_seen = 0
        try:
            self._open_file()
        except OSError as exc:
            raise self._fail(exc) from exc

    # -- public API -----------------------------------------------------------------------------
    def add_topic(
        self,
        name: str,
        type_name: str,
        offered_qos: Iterable[Any] = (),
        type_hash: object = None,
    ) -> None:
        """Register a topic: its schema (once per type) and channel in the current file.

        ``offered_qos``: the publishers' profiles (dicts or rclpy QoSProfile/TopicEndpointInfo).
        ``type_hash``: ``RIHS01_...`` (or rclpy TypeHash); default from the type's ``.json``.
        Raises BagError, for this topic only, if the type's definition cannot be resolved or the
        topic was added before with another type.
        """
        canonical = canonical_type_name(type_name)
        with self._lock:
            if self._closed:
                raise BagError(f"bag {self.path} is closed")
            known = self._topics.get(name)
            if known is not None:
                if known.record.type != canonical:
                    raise BagError(f"topic {name!r} is already recorded as {known.record.type}, not {canonical}")
                return
            definition = full_definition(canonical)
            digest = hash_to_str(type_hash) if type_hash is not None else default_type_hash(canonical)
            record = TopicRecord(name, canonical, [qos_to_dict(q) for q in offered_qos], digest)
            topic = _Topic(record, definition)
            self._topics[name] = topic
            self._info.topics.append(record)
            if self._error is None:
                try:
                    self._register(topic)
                except OSError as exc:
                    raise self._fail(exc) from exc

    def write(self, topic: str, data: bytes, log_time_ns: int, publish_time_ns: int | None = None) -> None:
        """Store one serialized message exactly as given (never re-serialized), sequence 0.

        ``log_time_ns``: receive time; ``publish_time_ns``: the publisher's send time, default
        ``log_time_ns``. Raises BagWriteError once if the disk refuses the data; later messages
        are then counted in ``stats.dropped`` and not written.
        """
        with self._lock:
            entry = self._topics.get(topic)
            if entry is None:
                raise BagError(f"topic {topic!r} was not added to bag {self.path}; call add_topic first")
            if self._error is not None or self._closed:
                self._dropped += 1
                return
            log_time_ns = int(log_time_ns)
            publish = log_time_ns if publish_time_ns is None else int(publish_time_ns)
            try:
                if self._split_due(log_time_ns):
                    self._finish_file()
                    self._open_file()  # re-registers every topic: entry.channel_id is the new file's
                self._mcap.add_message(entry.channel_id, log_time_ns, data, publish, 0)
            except OSError as exc:
                raise self._fail(exc) from exc
            size = len(data)
            entry.record.message_count += 1
            entry.bytes += size
            self._file.add(log_time_ns)
            now = self._clock()
            if self._disk.size != self._disk_size_seen:
                # The MCAP writer closed a full chunk, this message included.
                self._disk_size_seen = self._disk.size
                self._pending = 0
                self._pending_bytes = 0
                return
            if self._pending == 0:
                self._pending_since = now
            self._pending += 1
            self._pending_bytes += size + _MESSAGE_OVERHEAD
            if now - self._pending_since >= self._flush_period:
                self._flush_locked()

    def flush(self) -> None:
        """Close the chunk in progress and hand it to the OS now (no fsync). Cheap when idle.

        The recorder calls this from a timer (about every ``flush_period_s``) so messages of a
        stream that went quiet do not wait in memory.
        """
        with self._lock:
            if self._error is None and not self._closed:
                self._flush_locked()

    tick = flush

    def close(self) -> BagStats:
        """Finish the MCAP file and write metadata.yaml; idempotent. Returns the statistics.

        After a disk error the files are left as they were (read them as a crashed recording)
        and no metadata.yaml is written, since its counts would include lost messages.
        """
        with self._lock:
            if self._closed:
                return self.stats
            self._closed = True
            if self._error is not None:
                return self.stats
            try:
                self._finish_file()
            except OSError as exc:
                raise self._fail(exc) from exc
            try:
                write_metadata_file(self.path, self._info)
            except OSError as exc:
                self._error = BagWriteError(str(self.path / "metadata.yaml"), exc)
                raise self._error from exc
            return self.stats

    @property
    def stats(self) -> BagStats:
        """Messages and bytes per topic and in total, files, drops, and the disk error if any."""
        with self._lock:
            topics = {name: TopicStats(t.record.message_count, t.bytes) for name, t in self._topics.items()}
            return BagStats(
                messages=sum(t.messages for t in topics.values()),
                bytes=sum(t.bytes for t in topics.values()),
                topics=topics,
                files=[f.path for f in self._info.files],
                dropped=self._dropped,
                error=self._error,
            )

    @property
    def error(self) -> BagWriteError | None:
        """The disk error that stopped the recording, or None."""
        return self._error

    @property
    def closed(self) -> bool:
        return self._closed

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()

    # -- internals ------------------------------------------------------------------------------
    def _open_file(self) -> None:
        from mcap.writer import IndexType, Writer


        name = f"{self._name}_{len(self._info.files)}.mcap"
        self._disk = _DiskFile(self.path / name)
        self._disk_size_seen = 0
        self._pending = 0
        self._pending_bytes = 0
        self._mcap = Writer(
            self._disk,
            chunk_size=self._chunk_size,
            compression=self._compression,
            index_types=IndexType.ALL,
            repeat_channels=True,
            repeat_schemas=True,
            use_chunking=True,
            use_statistics=True,
            use_summary_offsets=True,
            enable_crcs=True,
        )
        self._schema_ids = {}
        self._file = FileRecord(name)
        self._info.files.append(self._file)
        self._mcap.start(profile="ros2", library=f"input_design_ros.bag {__version__}")
        # rosbag2 writes the record at open with what it knows, then again at close.
        self._mcap.add_metadata("rosbag2", {"serialized_metadata": serialized_metadata(self._info)})
        for topic in self._topics.values():
            self._register(topic)
        self._disk_size_seen = self._disk.size

    def _register(self, topic: _Topic) -> None:
        record = topic.record
        schema_id = self._schema_ids.get(record.type)
        if schema_id is None:
            schema_id = self._mcap.register_schema(record.type, "ros2msg", topic.definition.encode("utf-8"))
            self._schema_ids[record.type] = schema_id
        topic.channel_id = self._mcap.register_channel(
            topic=record.name,
            message_encoding="cdr",
            schema_id=schema_id,
            metadata={"offered_qos_profiles": dump_qos_list(record.offered_qos), "topic_type_hash": record.type_hash},
        )

    def _split_due(self, log_time_ns: int) -> bool:
        file = self._file
        if file.message_count == 0:
            return False
        if self._split_bytes is not None and self._disk.size + self._pending_bytes > self._split_bytes:
            return True
        return self._split_ns is not None and log_time_ns - file.start_ns > self._split_ns

    def _flush_locked(self) -> None:
        if self._pending:
            try:
                self._mcap.flush()
            except OSError as exc:
                raise self._fail(exc) from exc
            self._disk_size_seen = self._disk.size
            self._pending = 0
            self._pending_bytes = 0

    def _finish_file(self) -> None:
        self._mcap.add_metadata("rosbag2", {"serialized_metadata": serialized_metadata(self._info)})
        self._mcap.finish()
        self._disk.sync()  # a finished file is made durable once, at its end
        self._disk.close()

    def _fail(self, exc: OSError) -> BagWriteError:
        path = self._disk.path if self._disk is not None else self.path
        self._error = BagWriteError(str(path), exc)
        if self._disk is not None:
            try:
                self._disk.close()
            except OSError:
                pass
        return self._error
