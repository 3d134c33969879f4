"""Crash-safe, rosbag2-compatible MCAP writer (pure; no rclpy).

What a file holds (what ``ros2 bag`` with the MCAP storage plugin writes, and what Foxglove and
``rosbags`` read):

- header profile ``ros2``; one schema per message type, name ``pkg/msg/Type``, encoding
  ``ros2msg``, data = the complete definition (:mod:`ins_bag.schema`);
- one channel per topic, message encoding ``cdr``, metadata ``offered_qos_profiles``
  (:mod:`ins_bag.qos`) and ``topic_type_hash`` (RIHS01);
- messages with ``log_time`` = receive time and ``publish_time`` = the header stamp where the type
  starts with a ``std_msgs/Header`` (else the given publish time, else the log time);
- metadata records given by the caller (e.g. board calibration, node parameters) and, at close,
  the ``rosbag2`` record (``serialized_metadata``: rosbag2's bag metadata YAML, version 9);
- chunks compressed with ``none``, ``lz4`` or ``zstd``, with message indexes and a summary.

Crash safety: the header is written and flushed (and fsync'ed) when the file is opened; the open
chunk is closed and flushed at least every ``flush_period_s`` of wall time (and whenever it grows
past ``chunk_size``), so a killed process loses at most about ``flush_period_s`` of messages and
leaves a file that :class:`ins_bag.reader.BagReader` reads and ``ins recover`` rewrites as a clean,
indexed file. ``fsync=True`` also survives power loss up to the last flush. A write error (disk
full, file-size limit, I/O error) raises :class:`BagWriteError` with one line; what was flushed
before stays readable.

Splitting: with ``split_size_bytes`` or ``split_duration_s`` the output is ``<stem>_0.mcap``,
``<stem>_1.mcap``, … each a complete bag (schemas, channels and metadata repeated).

The writer is not thread-safe: call it from one thread (the recorder's executor thread).
"""

from __future__ import annotations

import contextlib
import errno
import os
import struct
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import TracebackType
from typing import IO, Any

import yaml
from mcap.writer import CompressionType
from mcap.writer import Writer as _McapWriter

from ins_bag.errors import BagWriteError
from ins_bag.qos import OfferedQos, dump_qos
from ins_bag.schema import has_header, message_definition, normalize_type, type_hash

__all__ = ["COMPRESSIONS", "BagWriter", "header_stamp_ns", "rosbag2_metadata_yaml"]

COMPRESSIONS: dict[str, CompressionType] = {
    "none": CompressionType.NONE,
    "lz4": CompressionType.LZ4,
    "zstd": CompressionType.ZSTD,
}
LIBRARY = "ins_bag/0.1.0 (mcap-python)"
ROS_DISTRO = "jazzy"


def header_stamp_ns(cdr: bytes) -> int | None:
    """The ``header.stamp`` of a CDR message whose first field is a ``std_msgs/Header``."""
    if len(cdr) < 12:
        return None
    fmt = "<iI" if cdr[1] & 1 else ">iI"  # encapsulation: 0x0001 little endian, 0x0000 big
    sec, nanosec = struct.unpack_from(fmt, cdr, 4)
    t = sec * 1_000_000_000 + nanosec
    return t if t >= 0 else 0


@dataclass
class _TopicInfo:
    topic: str
    msgtype: str  # pkg/msg/Type
    qos: list[OfferedQos]
    definition: str
    count: int = 0
    header: bool = False


@dataclass
class _FileStats:
    path: Path
    start_ns: int | None = None
    end_ns: int | None = None
    count: int = 0
    per_topic: dict[str, int] = field(default_factory=dict)


def rosbag2_metadata_yaml(
    files: Sequence[_FileStats], topics: Mapping[str, _TopicInfo], compression: str
) -> str:
    """rosbag2's ``BagMetadata`` (version 9) as YAML, for the ``rosbag2`` metadata record."""
    starts = [f.start_ns for f in files if f.start_ns is not None]
    ends = [f.end_ns for f in files if f.end_ns is not None]
    start = min(starts) if starts else 0
    duration = (max(ends) - start) if ends else 0
    counts: dict[str, int] = {}
    for f in files:
        for t, n in f.per_topic.items():
            counts[t] = counts.get(t, 0) + n
    doc: dict[str, Any] = {
        "version": 9,
        "storage_identifier": "mcap",
        "duration": {"nanoseconds": int(duration)},
        "starting_time": {"nanoseconds_since_epoch": int(start)},
        "message_count": int(sum(f.count for f in files)),
        "topics_with_message_count": [
            {
                "topic_metadata": {
                    "name": info.topic,
                    "type": info.msgtype,
                    "serialization_format": "cdr",
                    "offered_qos_profiles": [q.as_dict() for q in info.qos],
                    "type_description_hash": type_hash(info.msgtype),
                },
                "message_count": int(counts.get(info.topic, 0)),
            }
            for info in topics.values()
        ],
        # Chunk compression is a storage setting in rosbag2's MCAP plugin, not bag compression.
        "compression_format": "",
        "compression_mode": "",
        "relative_file_paths": [f.path.name for f in files],
        "files": [
            {
                "path": f.path.name,
                "starting_time": {"nanoseconds_since_epoch": int(f.start_ns or 0)},
                "duration": {"nanoseconds": int((f.end_ns or 0) - (f.start_ns or 0))},
                "message_count": int(f.count),
            }
            for f in files
        ],
        "custom_data": {"ins_bag.chunk_compression": compression},
        "ros_distro": ROS_DISTRO,
    }
    text: str = yaml.safe_dump(doc, sort_keys=False, default_flow_style=False)
    return text


def _write_error(path: Path, exc: OSError) -> BagWriteError:
    if exc.errno in (errno.ENOSPC, errno.EFBIG, errno.EDQUOT):
        what = "disk full (or file size limit reached)"
    else:
        what = exc.strerror or str(exc)
    return BagWriteError(
        f"cannot write {path}: {what}; everything up to the last flush is kept "
        f"(run: ins recover {path} -o FIXED.mcap)"
    )


class BagWriter:
    """Writes one rosbag2-compatible MCAP bag (or a split series), crash-safe.

    Typical use (e.g. ``ins replay`` writing its outputs)::

        with BagWriter("out.mcap", compression="zstd") as bag:
            bag.add_channel("ins/odom", "nav_msgs/msg/Odometry", [OfferedQos(depth=300)])
            bag.write("ins/odom", cdr_bytes, log_time_ns=t_ns)

    ``topic`` names are stored as given; pass absolute names (``/imu/data_raw``) for bags that
    ``ros2 bag play`` should publish in the root namespace. For rclpy message objects see
    :mod:`ins_bag.rosmsg`.
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        compression: str = "zstd",
        *,
        chunk_size: int = 256 * 1024,
        flush_period_s: float = 0.5,
        fsync: bool = True,
        split_size_bytes: int = 0,
        split_duration_s: float = 0.0,
        overwrite: bool = False,
    ) -> None:
        if compression not in COMPRESSIONS:
            raise BagWriteError(
                f"unknown compression {compression!r}: use one of {', '.join(COMPRESSIONS)}"
            )
        if flush_period_s <= 0:
            raise BagWriteError(f"flush period must be > 0 s, got {flush_period_s}")
        if split_size_bytes < 0 or split_duration_s < 0:
            raise BagWriteError("split size and duration must be >= 0")
        self._base = Path(path)
        self.compression = compression
        self._chunk_size = int(chunk_size)
        self._flush_period_s = float(flush_period_s)
        self._fsync = fsync
        self._split_size = int(split_size_bytes)
        self._split_duration_ns = int(split_duration_s * 1e9)
        self._overwrite = overwrite
        self._topics: dict[str, _TopicInfo] = {}
        self._metadata: list[tuple[str, dict[str, str]]] = []
        self._files: list[_FileStats] = []
        self._stream: IO[bytes] | None = None
        self._mcap: _McapWriter | None = None
        self._schema_ids: dict[str, int] = {}
        self._channel_ids: dict[str, int] = {}
        self._dirty = False
        self._last_flush = time.monotonic()
        self._closed = False
        self._failed: BagWriteError | None = None
        self._open_next()

    # -- public API -------------------------------------------------------------------------

    @property
    def paths(self) -> list[Path]:
        """The files written so far (one unless splitting)."""
        return [f.path for f in self._files]

    @property
    def path(self) -> Path:
        """The file being written now."""
        return self._files[-1].path

    @property
    def message_count(self) -> int:
        return sum(f.count for f in self._files)

    def topic_counts(self) -> dict[str, int]:
        return {t: info.count for t, info in self._topics.items()}

    def has_channel(self, topic: str) -> bool:
        return topic in self._topics

    def add_channel(
        self,
        topic: str,
        msgtype: str,
        qos: Sequence[OfferedQos] = (),
        definition: str | None = None,
    ) -> None:
        """Declare a topic (once; later calls for the same topic are ignored).

        ``msgtype`` is ``pkg/msg/Type`` (or ``pkg/Type``); the schema text is built from the
        installed definitions unless ``definition`` is given (e.g. copied from another bag).
        """
        self._check_usable()
        if topic in self._topics:
            return
        full = normalize_type(msgtype)
        text = definition if definition is not None else message_definition(full)
        try:
            header = has_header(full)
        except Exception:  # no .msg installed: schema came from another bag
            header = False
        info = _TopicInfo(topic=topic, msgtype=full, qos=list(qos), definition=text,
                          header=header)
        self._topics[topic] = info
        self._guard(lambda: self._register(info))

    def add_metadata(self, name: str, data: Mapping[str, str]) -> None:
        """Store a metadata record now (and again in every later split file)."""
        self._check_usable()
        clean = {str(k): str(v) for k, v in data.items()}
        self._metadata.append((name, clean))
        mcap = self._mcap
        assert mcap is not None
        self._guard(lambda: mcap.add_metadata(name, clean))
        self._guard(self._flush_stream)

    def write(
        self,
        topic: str,
        data: bytes,
        log_time_ns: int,
        publish_time_ns: int | None = None,
        sequence: int = 0,
    ) -> None:
        """Append one CDR-serialised message on a declared topic."""
        self._check_usable()
        info = self._topics.get(topic)
        if info is None:
            raise BagWriteError(f"topic {topic!r} was not declared with add_channel()")
        if publish_time_ns is None or info.header:
            stamp = header_stamp_ns(data) if info.header else None
            publish_time_ns = stamp if stamp is not None else (
                publish_time_ns if publish_time_ns is not None else log_time_ns)
        log_time_ns = max(0, int(log_time_ns))
        cur = self._files[-1]
        if self._split_due(cur, log_time_ns):
            self._guard(self._rotate)
            cur = self._files[-1]
        mcap = self._mcap
        assert mcap is not None
        cid = self._channel_ids[topic]
        self._guard(lambda: mcap.add_message(cid, log_time_ns, data, int(publish_time_ns),
                                             sequence & 0xFFFFFFFF))
        info.count += 1
        cur.count += 1
        cur.per_topic[topic] = cur.per_topic.get(topic, 0) + 1
        cur.start_ns = log_time_ns if cur.start_ns is None else min(cur.start_ns, log_time_ns)
        cur.end_ns = log_time_ns if cur.end_ns is None else max(cur.end_ns, log_time_ns)
        self._dirty = True
        self.maybe_flush()

    def maybe_flush(self, now: float | None = None) -> bool:
        """Flush if the flush period has passed since the last flush; True when it flushed."""
        if self._closed or self._failed is not None or not self._dirty:
            return False
        t = time.monotonic() if now is None else now
        if t - self._last_flush < self._flush_period_s:
            return False
        self.flush()
        return True

    def flush(self) -> None:
        """Close the open chunk and write it out (and fsync when enabled)."""
        self._check_usable()
        mcap = self._mcap
        assert mcap is not None
        self._guard(mcap.flush)
        self._guard(self._flush_stream)
        self._dirty = False
        self._last_flush = time.monotonic()

    def close(self) -> None:
        """Finish the file: last chunk, ``rosbag2`` metadata record, indexes, summary, footer."""
        if self._closed:
            return
        self._closed = True
        if self._failed is not None:
            self._abandon()
            return
        try:
            self._finish_current()
        except OSError as exc:
            self._abandon()
            raise _write_error(self.path, exc) from None

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    # -- internals --------------------------------------------------------------------------

    def _check_usable(self) -> None:
        if self._failed is not None:
            raise self._failed
        if self._closed:
            raise BagWriteError(f"{self._base} is already closed")

    def _guard(self, fn: Any) -> None:
        try:
            fn()
        except OSError as exc:
            self._failed = _write_error(self.path, exc)
            raise self._failed from None

    def _flush_stream(self) -> None:
        assert self._stream is not None
        self._stream.flush()
        if self._fsync:
            with contextlib.suppress(OSError):  # e.g. /dev/full or pipes cannot fsync
                os.fsync(self._stream.fileno())

    def _next_path(self) -> Path:
        if not (self._split_size or self._split_duration_ns):
            return self._base
        return self._base.with_name(
            f"{self._base.stem}_{len(self._files)}{self._base.suffix or '.mcap'}")

    def _open_next(self) -> None:
        path = self._next_path()
        mode = "wb" if self._overwrite else "xb"
        try:
            stream = open(path, mode)  # noqa: SIM115 - closed in close()/_abandon()
        except FileExistsError:
            raise BagWriteError(
                f"{path} already exists: choose another name or pass --overwrite"
            ) from None
        except OSError as exc:
            raise BagWriteError(
                f"cannot create {path}: {exc.strerror or exc}"
                + (" (does the directory exist?)" if exc.errno == errno.ENOENT else "")
            ) from None
        self._stream = stream
        self._files.append(_FileStats(path=path))
        self._schema_ids = {}
        self._channel_ids = {}
        self._mcap = _McapWriter(stream, chunk_size=self._chunk_size,
                                 compression=COMPRESSIONS[self.compression])
        mcap = self._mcap
        self._guard(lambda: mcap.start(profile="ros2", library=LIBRARY))
        self._guard(self._flush_stream)  # the file is a readable MCAP from now on
        for info in self._topics.values():
            self._guard(lambda info=info: self._register(info))
        for name, data in self._metadata:
            self._guard(lambda name=name, data=data: mcap.add_metadata(name, data))
        self._guard(self._flush_stream)
        self._last_flush = time.monotonic()

    def _register(self, info: _TopicInfo) -> None:
        mcap = self._mcap
        assert mcap is not None
        sid = self._schema_ids.get(info.msgtype)
        if sid is None:
            sid = mcap.register_schema(info.msgtype, "ros2msg", info.definition.encode("utf-8"))
            self._schema_ids[info.msgtype] = sid
        self._channel_ids[info.topic] = mcap.register_channel(
            info.topic, "cdr", sid,
            {"offered_qos_profiles": dump_qos(info.qos),
             "topic_type_hash": type_hash(info.msgtype)},
        )

    def _split_due(self, cur: _FileStats, log_time_ns: int) -> bool:
        if cur.count == 0:
            return False
        if self._split_duration_ns and cur.start_ns is not None and (
            log_time_ns - cur.start_ns >= self._split_duration_ns
        ):
            return True
        if self._split_size:
            assert self._stream is not None
            return self._stream.tell() >= self._split_size
        return False

    def _finish_current(self) -> None:
        mcap = self._mcap
        assert mcap is not None and self._stream is not None
        # rosbag2 writes its metadata record for the file being closed.
        mcap.add_metadata("rosbag2", {
            "serialized_metadata": rosbag2_metadata_yaml(
                [self._files[-1]], self._topics_in(self._files[-1]), self.compression),
        })
        mcap.finish()
        self._flush_stream()
        self._stream.close()

    def _topics_in(self, f: _FileStats) -> dict[str, _TopicInfo]:
        return {t: i for t, i in self._topics.items() if t in self._channel_ids}

    def _rotate(self) -> None:
        self._finish_current()
        self._open_next()

    def _abandon(self) -> None:
        if self._stream is not None:
            with contextlib.suppress(OSError):
                self._stream.close()
