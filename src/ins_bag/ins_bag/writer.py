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

import numpy as np
import yaml
from mcap.opcode import Opcode
from mcap.records import MessageIndex
from mcap.writer import CompressionType
from mcap.writer import Writer as _McapWriter
from numpy.typing import NDArray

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


# Message record as laid out in a chunk: opcode, record length, then the Message fields
# (channel id u16, sequence u32, log time u64, publish time u64) and the data.
_MSG_HEAD = np.dtype([("op", "u1"), ("len", "<u8"), ("cid", "<u2"), ("seq", "<u4"),
                      ("log", "<u8"), ("pub", "<u8")])
_MSG_HEAD_SIZE = _MSG_HEAD.itemsize  # 31 = 9 (record prefix) + 22 (message fields)
assert _MSG_HEAD_SIZE == 31


class _PackedMessageIndex(MessageIndex):
    """A chunk's message index for one channel, its entries kept as numpy blocks.

    Writes the same record as :class:`mcap.records.MessageIndex` (which packs each entry with
    two ``struct.pack`` calls, the cost that dominates large batches). Entries the library
    appends to ``records`` (``write`` between batches) are moved into the blocks in order.
    """

    def __init__(self, channel_id: int, records: list[tuple[int, int]]) -> None:
        super().__init__(channel_id=channel_id, records=records)
        self.blocks: list[NDArray[np.uint64]] = []

    def extend(self, log_times: NDArray[np.int64], offsets: NDArray[np.int64]) -> None:
        self._take_records()
        block = np.empty((len(log_times), 2), dtype="<u8")
        block[:, 0] = log_times
        block[:, 1] = offsets
        self.blocks.append(block)

    def _take_records(self) -> None:
        if self.records:
            self.blocks.append(np.array(self.records, dtype="<u8").reshape(-1, 2))
            self.records.clear()  # the same list object: add_message() looks it up each time

    def write(self, stream: Any) -> None:
        self._take_records()
        n = sum(len(b) for b in self.blocks)
        stream.start_record(Opcode.MESSAGE_INDEX)
        stream.write(struct.pack("<HI", self.channel_id, n * 16))
        for b in self.blocks:
            stream.write(b.tobytes())
        stream.finish_record()


def _period(lens: NDArray[np.int64], longest: int = 8) -> int:
    """The shortest period (<= ``longest``) of the message sizes, 0 if there is none."""
    n = len(lens)
    for p in range(1, min(longest, n) + 1):
        q = (n // p) * p
        if bool((lens[:q].reshape(-1, p) == lens[:p]).all()):
            return p
    return 0


def _records_periodic(head: NDArray[Any], datas: Sequence[bytes], lens: NDArray[np.int64]) -> bytes:
    """Message records whose sizes repeat with period ``len(lens)``: a few numpy copies."""
    p = len(lens)
    rows = len(datas) // p
    hs = _MSG_HEAD_SIZE
    width = int(lens.sum()) + p * hs  # bytes of one period of records
    out = np.empty((rows, width), dtype=np.uint8)
    hv = np.frombuffer(head.tobytes(), np.uint8).reshape(rows, p * hs)
    dv = np.frombuffer(b"".join(datas), np.uint8).reshape(rows, -1)
    at = d = 0
    for j in range(p):
        k = int(lens[j])
        out[:, at:at + hs] = hv[:, j * hs:(j + 1) * hs]
        out[:, at + hs:at + hs + k] = dv[:, d:d + k]
        at += hs + k
        d += k
    return out.tobytes()


def _records_joined(head: NDArray[Any], datas: Sequence[bytes]) -> bytes:
    """Message records of any sizes: header slices and data joined."""
    n = len(datas)
    hb = head.tobytes()
    hs = _MSG_HEAD_SIZE
    parts: list[bytes] = [b""] * (2 * n)
    parts[0::2] = map(hb.__getitem__, map(slice, range(0, n * hs, hs),
                                          range(hs, (n + 1) * hs, hs)))
    parts[1::2] = datas
    return b"".join(parts)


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

    def write_many(
        self,
        topic: str | Sequence[str],
        datas: Sequence[bytes],
        log_times_ns: Sequence[int] | NDArray[np.integer[Any]],
        publish_times_ns: Sequence[int] | NDArray[np.integer[Any]] | None = None,
        sequences: Sequence[int] | NDArray[np.integer[Any]] | None = None,
    ) -> None:
        """Append a batch of messages, as ``write`` called for each in turn would.

        ``topic`` is one declared topic for the whole batch, or one per message (so messages of
        several topics keep their interleaving in the file). The records land in the file in the
        order given, with the same log and publish times, message indexes, chunk statistics and
        chunk boundaries (a chunk is closed after the message that takes it past ``chunk_size``)
        as ``write`` gives; the time-based flush is checked once after the batch. With splitting
        enabled each message goes through ``write`` (a split may fall inside the batch).
        """
        self._check_usable()
        n = len(datas)
        topics: Sequence[str] = [topic] * n if isinstance(topic, str) else topic
        if len(topics) != n or len(log_times_ns) != n or (
            publish_times_ns is not None and len(publish_times_ns) != n) or (
            sequences is not None and len(sequences) != n):
            raise BagWriteError("write_many: topics, datas and times differ in length")
        if n == 0:
            return
        uniq = set(topics)
        for t in uniq:
            if t not in self._topics:
                raise BagWriteError(f"topic {t!r} was not declared with add_channel()")
        if self._split_size or self._split_duration_ns:
            for i in range(n):
                self.write(topics[i], datas[i], int(log_times_ns[i]),
                           None if publish_times_ns is None else int(publish_times_ns[i]),
                           0 if sequences is None else int(sequences[i]))
            return
        lens = np.fromiter(map(len, datas), dtype=np.int64, count=n)
        lt = np.maximum(np.asarray(log_times_ns, dtype=np.int64), 0)
        pt = self._publish_times(topics, uniq, datas, lens, log_times_ns, publish_times_ns)
        head = np.empty(n, dtype=_MSG_HEAD)
        head["op"] = int(Opcode.MESSAGE)
        head["len"] = lens + (_MSG_HEAD_SIZE - 9)
        if len(uniq) == 1:
            head["cid"] = self._channel_ids[topics[0]]
        else:
            head["cid"] = np.fromiter(map(self._channel_ids.__getitem__, topics),
                                      dtype=np.uint16, count=n)
        head["seq"] = 0 if sequences is None else np.asarray(sequences, np.int64) & 0xFFFFFFFF
        head["log"] = lt
        head["pub"] = pt
        sizes = lens + _MSG_HEAD_SIZE
        mcap = self._mcap
        assert mcap is not None
        builder = getattr(mcap, "_Writer__chunk_builder")  # noqa: B009 - name-mangled
        i = 0
        while i < n:
            # as write(): the chunk is closed after the message that takes it past chunk_size
            base = builder.count
            ends = base + np.cumsum(sizes[i:])
            over = int(np.searchsorted(ends, self._chunk_size, side="right"))
            j = min(n, i + over + 1)
            offsets = np.concatenate([[base], ends[: j - i - 1]])
            self._guard(lambda i=i, j=j, offsets=offsets: self._append_records(
                builder, topics[i:j], datas[i:j], head[i:j], lens[i:j], lt[i:j], offsets))
            i = j
        cur = self._files[-1]
        for t in uniq:
            k = n if len(uniq) == 1 else int(np.count_nonzero(
                head["cid"] == self._channel_ids[t]))
            self._topics[t].count += k
            cur.per_topic[t] = cur.per_topic.get(t, 0) + k
        cur.count += n
        lo, hi = int(lt.min()), int(lt.max())
        cur.start_ns = lo if cur.start_ns is None else min(cur.start_ns, lo)
        cur.end_ns = hi if cur.end_ns is None else max(cur.end_ns, hi)
        self._dirty = True
        self.maybe_flush()

    def _publish_times(
        self,
        topics: Sequence[str],
        uniq: set[str],
        datas: Sequence[bytes],
        lens: NDArray[np.int64],
        log_times_ns: Sequence[int] | NDArray[np.integer[Any]],
        publish_times_ns: Sequence[int] | NDArray[np.integer[Any]] | None,
    ) -> NDArray[np.int64]:
        """The publish times ``write`` would store (header stamp, else given, else log time)."""
        given = np.asarray(log_times_ns if publish_times_ns is None else publish_times_ns,
                           dtype=np.int64)
        if not any(self._topics[t].header for t in uniq):
            pt = given
        else:
            if all(self._topics[t].header for t in uniq):
                hdr = np.ones(len(topics), dtype=np.bool_)
            else:
                flags = {t: self._topics[t].header for t in uniq}
                hdr = np.fromiter((flags[t] for t in topics), dtype=np.bool_, count=len(topics))
            buf = np.frombuffer(b"".join(datas), dtype=np.uint8)
            starts = np.concatenate([[0], np.cumsum(lens)[:-1]])
            ok = hdr & (lens >= 12)
            little = np.zeros(len(topics), dtype=np.bool_)
            little[ok] = (buf[starts[ok] + 1] & 1).astype(np.bool_)
            sel = np.flatnonzero(ok & little)
            raw = buf[starts[sel, None] + np.arange(4, 12)].copy()
            sec = raw[:, :4].copy().view("<i4")[:, 0].astype(np.int64)
            nsec = raw[:, 4:].copy().view("<u4")[:, 0].astype(np.int64)
            pt = given.copy()
            pt[sel] = np.maximum(sec * 1_000_000_000 + nsec, 0)
            for k in np.flatnonzero(ok & ~little).tolist():  # big-endian CDR: rare
                stamp = header_stamp_ns(datas[k])
                if stamp is not None:
                    pt[k] = stamp
        if (pt < 0).any():
            raise BagWriteError("write_many: publish times must be >= 0")
        return pt

    def _append_records(
        self,
        builder: Any,
        topics: Sequence[str],
        datas: Sequence[bytes],
        head: NDArray[Any],
        lens: NDArray[np.int64],
        lt: NDArray[np.int64],
        offsets: NDArray[np.int64],
    ) -> None:
        """Message records into the mcap writer's open chunk, then close it if it is full."""
        mcap = self._mcap
        assert mcap is not None
        n = len(datas)
        if n == 0:
            return
        p = _period(lens)
        m = (n // p) * p if p else 0  # messages in whole periods: numpy copies
        blob = _records_periodic(head[:m], datas[:m], lens[:p]) if m else b""
        if m < n:
            blob += _records_joined(head[m:], datas[m:])
        assert builder.count == int(offsets[0])
        builder.record_writer.write(blob)
        lo, hi = int(lt.min()), int(lt.max())
        builder.message_start_time = lo if builder.num_messages == 0 else min(
            builder.message_start_time, lo)
        builder.message_end_time = max(builder.message_end_time, hi)
        builder.num_messages += n
        cids = head["cid"]
        indices = builder.message_indices
        ids, first, counts = np.unique(cids, return_index=True, return_counts=True)
        order = np.argsort(first)  # first appearance in the chunk, as add_message()
        channels = ids[order].tolist()
        for cid in channels:
            sel = np.flatnonzero(cids == cid) if len(channels) > 1 else slice(None)
            idx = indices.get(cid)
            if idx is None or not isinstance(idx, _PackedMessageIndex):
                idx = _PackedMessageIndex(cid, [] if idx is None else idx.records)
                indices[cid] = idx
            idx.extend(lt[sel], offsets[sel])
        stats = getattr(mcap, "_Writer__statistics")  # noqa: B009 - name-mangled
        stats.message_start_time = lo if stats.message_count == 0 else min(
            stats.message_start_time, lo)
        stats.message_end_time = max(stats.message_end_time, hi)
        for cid, k in zip(ids.tolist(), counts.tolist(), strict=True):
            stats.channel_message_counts[cid] += k
        stats.message_count += n
        # closes the chunk once it is past chunk_size, as add_message() does
        getattr(mcap, "_Writer__maybe_finalize_chunk")()  # noqa: B009 - name-mangled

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
