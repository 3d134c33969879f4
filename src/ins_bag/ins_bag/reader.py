"""Reading MCAP bags, closed or cut short (pure; no rclpy).

:class:`BagReader` opens a file, reads its summary when the file was closed properly (footer,
statistics, chunk indexes) and otherwise scans the data section record by record — the case of
a recorder killed mid-run or a power loss. A scan keeps every complete record; it stops at the
first record that runs past the end of the file (a truncated tail) and skips chunks whose CRC or
compression is damaged, reporting both in :attr:`BagReader.problems`.

Used by ``ins replay`` (issue 4)::

    reader = BagReader("run.mcap")
    for m in reader.messages(["/imu/data_raw", "/imu/temperature"]):
        m.topic, m.msgtype, m.log_time_ns, m.publish_time_ns, m.data   # data: CDR bytes

Messages come in ``log_time`` order (ties in file order), whatever the writer did: chunks are
taken from the index (or the scan) by their time range; a chunk that overlaps no other is read
alone (its messages sorted if they are not), overlapping chunks — a bag written grouped by topic,
several writers — are merged with a heap, each chunk decompressed only when the merge reaches its
start time and dropped when done, so memory holds the chunks that overlap in time, never the
bag. An unchunked file is read twice when its messages are out of order (first their times and
offsets, then the records in order). ``messages(..., log_time_order=False)`` gives file order.
Topic names match exactly or with the leading ``/`` left out (``imu/data_raw`` selects
``/imu/data_raw``). :meth:`BagReader.foreign_encodings` names channels that are not ROS 2 CDR
(a ROS 1 bag, JSON, protobuf): no tool here can decode them, and they say so.

MCAP record layout (https://mcap.dev/spec): ``opcode u8, length u64, body``; strings are ``u32
length + UTF-8``, maps ``u32 byte length + pairs``; all little endian.
"""

from __future__ import annotations

import bisect
import heapq
import os
import struct
import zlib
from array import array
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

from ins_bag.errors import BagFormatError
from ins_bag.qos import OfferedQos, parse_qos

__all__ = ["MAGIC", "BagMessage", "BagReader", "ChannelInfo", "ChunkInfo", "SchemaInfo"]

MAGIC = b"\x89MCAP0\r\n"
_OP_HEADER, _OP_FOOTER, _OP_SCHEMA, _OP_CHANNEL, _OP_MESSAGE, _OP_CHUNK = 1, 2, 3, 4, 5, 6
_OP_CHUNK_INDEX, _OP_STATISTICS, _OP_METADATA, _OP_METADATA_INDEX, _OP_DATA_END = 8, 11, 12, 13, 15
_REC = struct.Struct("<BQ")
_MSG = struct.Struct("<HIQQ")
_FOOTER_LEN = 1 + 8 + 20 + 8


class BagMessage(NamedTuple):
    """One message: CDR bytes with its topic, type (``pkg/msg/Type``) and times in ns."""

    topic: str
    msgtype: str
    log_time_ns: int
    publish_time_ns: int
    data: bytes


@dataclass(frozen=True)
class SchemaInfo:
    id: int
    name: str
    encoding: str
    data: bytes


@dataclass(frozen=True)
class ChannelInfo:
    id: int
    topic: str
    schema_id: int
    message_encoding: str
    metadata: dict[str, str]

    @property
    def qos(self) -> list[OfferedQos]:
        return parse_qos(self.metadata.get("offered_qos_profiles", ""))


@dataclass
class ChunkInfo:
    offset: int
    length: int
    start_ns: int
    end_ns: int
    compression: str
    counts: dict[int, int] = field(default_factory=dict)


_Selector = Callable[[int], "tuple[str, str] | None"]


def _str(buf: bytes, off: int) -> tuple[str, int]:
    (n,) = struct.unpack_from("<I", buf, off)
    off += 4
    if off + n > len(buf):
        raise ValueError("string runs past the record")
    return bytes(buf[off:off + n]).decode("utf-8"), off + n


def _strmap(buf: bytes, off: int) -> tuple[dict[str, str], int]:
    (n,) = struct.unpack_from("<I", buf, off)
    off += 4
    end = off + n
    out: dict[str, str] = {}
    while off < end:
        k, off = _str(buf, off)
        v, off = _str(buf, off)
        out[k] = v
    return out, end


def _decompress(compression: str, data: bytes, size: int) -> bytes:
    if compression == "":
        return data
    if compression == "zstd":
        import zstandard

        return zstandard.ZstdDecompressor().decompress(data, max_output_size=size)
    if compression == "lz4":
        import lz4.frame  # type: ignore[import-untyped]

        out: bytes = lz4.frame.decompress(data)
        return out
    raise ValueError(f"unsupported chunk compression {compression!r}")


class BagReader:
    """An MCAP bag opened for reading (see the module docstring).

    Attributes after opening: ``profile``, ``library``, ``indexed`` (a summary with chunk
    indexes was read), ``closed_properly`` (the file ends with a footer), ``problems`` (one-line
    descriptions of damage found), ``schemas``, ``channels``, ``chunks``, ``metadata``
    (name -> list of key/value maps).
    """

    def __init__(self, path: str | os.PathLike[str], scan: bool = False) -> None:
        """Open ``path``; ``scan=True`` ignores the index and reads every record (recovery)."""
        self.path = Path(path)
        self._force_scan = scan
        try:
            self._fh = open(self.path, "rb")  # noqa: SIM115 - closed in close()
        except FileNotFoundError:
            raise BagFormatError(f"bag not found: {self.path}") from None
        except IsADirectoryError:
            raise BagFormatError(
                f"{self.path} is a directory: give the .mcap file inside it") from None
        except OSError as exc:
            raise BagFormatError(f"cannot open {self.path}: {exc.strerror or exc}") from None
        self.size = os.fstat(self._fh.fileno()).st_size
        self.profile = ""
        self.library = ""
        self.indexed = False
        self.closed_properly = False
        self.problems: list[str] = []
        self.schemas: dict[int, SchemaInfo] = {}
        self.channels: dict[int, ChannelInfo] = {}
        self.chunks: list[ChunkInfo] = []
        self.metadata: dict[str, list[dict[str, str]]] = {}
        self._unchunked = False
        self._stat_counts: dict[int, int] | None = None
        self._stat_range: tuple[int, int] | None = None
        self.readable_end = 0
        self._chunks_read = 0
        try:
            self._open()
        except BaseException:
            self._fh.close()
            raise

    # -- public API -------------------------------------------------------------------------

    def close(self) -> None:
        self._fh.close()

    def __enter__(self) -> BagReader:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def topic_types(self) -> dict[str, str]:
        """topic -> message type (``pkg/msg/Type``)."""
        return {c.topic: self._msgtype(c) for c in self.channels.values()}

    def message_counts(self) -> dict[str, int]:
        """topic -> number of messages."""
        counts: dict[int, int]
        if self._stat_counts is not None:
            counts = self._stat_counts
        else:
            counts = {}
            for ch in self.chunks:
                for cid, n in ch.counts.items():
                    counts[cid] = counts.get(cid, 0) + n
        out: dict[str, int] = {}
        for cid, c in self.channels.items():
            out[c.topic] = out.get(c.topic, 0) + counts.get(cid, 0)
        return out

    @property
    def chunks_read(self) -> int:
        """How many chunks :meth:`messages` has read so far (each is read when the iteration
        reaches it, in order of its start time, and released once its messages are out)."""
        return self._chunks_read

    @property
    def message_count(self) -> int:
        return sum(self.message_counts().values())

    def time_range_ns(self) -> tuple[int, int] | None:
        """(first, last) log time, or None for a bag without messages."""
        if self._stat_range is not None:
            return self._stat_range
        spans = [(c.start_ns, c.end_ns) for c in self.chunks if sum(c.counts.values()) > 0]
        if not spans:
            return None
        return min(s for s, _ in spans), max(e for _, e in spans)

    def compressions(self) -> list[str]:
        return sorted({c.compression or "none" for c in self.chunks})

    def definition(self, topic: str) -> tuple[str, str]:
        """(schema encoding, schema text) of a topic."""
        ch = self._channel_by_topic(topic)
        s = self.schemas.get(ch.schema_id)
        if s is None:
            return "", ""
        return s.encoding, s.data.decode("utf-8")

    def qos(self, topic: str) -> list[OfferedQos]:
        return self._channel_by_topic(topic).qos

    def foreign_encodings(self, topics: Iterable[str] | None = None) -> dict[str, str]:
        """topic -> "message encoding / schema encoding" of the channels that are not ROS 2
        (``cdr`` with a ``ros2msg``/``ros2idl`` schema or none), among ``topics`` (all if None)."""
        wanted = None if topics is None else {"/" + t.lstrip("/") for t in topics}
        out: dict[str, str] = {}
        for c in self.channels.values():
            if wanted is not None and "/" + c.topic.lstrip("/") not in wanted:
                continue
            s = self.schemas.get(c.schema_id)
            senc = s.encoding if s is not None else ""
            if c.message_encoding != "cdr" or senc not in ("", "ros2msg", "ros2idl"):
                out[c.topic] = f"{c.message_encoding or 'none'} / {senc or 'no schema'}"
        return out

    def messages(
        self,
        topics: Iterable[str] | None = None,
        start_ns: int | None = None,
        end_ns: int | None = None,
        log_time_order: bool = True,
    ) -> Iterator[BagMessage]:
        """Messages on ``topics`` (all if None) with ``start_ns <= log_time < end_ns``, in
        log-time order (``log_time_order=False``: file order; see the module docstring).

        In a closed (indexed) file a damaged chunk raises :class:`BagFormatError`; in a file
        cut short the readable messages are given and the damage is in :attr:`problems`.
        """
        wanted: set[str] | None = None
        if topics is not None:
            wanted = set()
            for t in topics:
                wanted.add(t)
                wanted.add(t if t.startswith("/") else "/" + t)
        lo = 0 if start_ns is None else start_ns
        hi = 2**64 if end_ns is None else end_ns
        chan_ok: dict[int, tuple[str, str] | None] = {}

        def sel(cid: int) -> tuple[str, str] | None:
            if cid not in chan_ok:
                c = self.channels.get(cid)
                chan_ok[cid] = (None if c is None or (wanted is not None and c.topic not in wanted)
                                else (c.topic, self._msgtype(c)))
            return chan_ok[cid]

        if self._unchunked:
            yield from self._unchunked_messages(sel, lo, hi, log_time_order)
            return
        wanted_ids = {cid for cid in self.channels if sel(cid) is not None}
        chunks = [c for c in self.chunks if not (c.end_ns < lo or c.start_ns >= hi)
                  and (not c.counts or wanted_ids & c.counts.keys())]
        if not log_time_order:
            for chunk in chunks:
                yield from self._chunk_selection(chunk, sel, lo, hi, sort=False)
            return
        chunks.sort(key=lambda c: (c.start_ns, c.offset))
        group: list[ChunkInfo] = []
        group_end = -1
        for chunk in chunks:
            # a chunk starting where the group ends needs no merge: ties keep file order
            if group and chunk.start_ns >= group_end:
                yield from self._merge(group, sel, lo, hi)
                group = []
            group.append(chunk)
            group_end = max(group_end, chunk.end_ns)
        if group:
            yield from self._merge(group, sel, lo, hi)

    # -- log-time order ---------------------------------------------------------------------

    def _chunk_selection(self, chunk: ChunkInfo, sel: _Selector, lo: int, hi: int,
                         sort: bool = True) -> list[BagMessage]:
        """The selected messages of one chunk (in log-time order with ``sort``)."""
        self._chunks_read += 1
        records = self._read_chunk(chunk, strict=self.indexed)
        if records is None:
            return []
        out = []
        last = -1
        ordered = True
        for cid, log_t, pub_t, data in self._chunk_messages(records):
            s = sel(cid)
            if s is not None and lo <= log_t < hi:
                out.append(BagMessage(s[0], s[1], log_t, pub_t, data))
                if log_t < last:
                    ordered = False
                last = log_t
        if sort and not ordered:
            out.sort(key=lambda m: m.log_time_ns)  # stable: ties keep file order
        return out

    def _merge(self, group: list[ChunkInfo], sel: _Selector, lo: int, hi: int
               ) -> Iterator[BagMessage]:
        """Chunks overlapping in time (sorted by start), merged by log time: a chunk is read
        when the merge reaches its start, released when its last message is out. Each step
        yields the run of one chunk up to the next chunk's head (found by bisection)."""
        if len(group) == 1:
            yield from self._chunk_selection(group[0], sel, lo, hi)
            return
        # (head time, chunk no., position, messages, their times)
        heap: list[tuple[int, int, int, list[BagMessage], list[int]]] = []
        nxt = 0
        while True:
            while nxt < len(group) and (not heap or group[nxt].start_ns <= heap[0][0]):
                msgs = self._chunk_selection(group[nxt], sel, lo, hi)
                if msgs:
                    times = [m.log_time_ns for m in msgs]
                    heapq.heappush(heap, (times[0], nxt, 0, msgs, times))
                nxt += 1
            if not heap:
                return
            _, k, j, msgs, times = heapq.heappop(heap)
            limit = min(heap[0][0] if heap else 2**64,
                        group[nxt].start_ns if nxt < len(group) else 2**64)
            end = max(j + 1, bisect.bisect_left(times, limit, j))
            yield from msgs[j:end]
            if end < len(msgs):
                heapq.heappush(heap, (times[end], k, end, msgs, times))

    def _unchunked_messages(self, sel: _Selector, lo: int, hi: int, ordered: bool
                            ) -> Iterator[BagMessage]:
        """Messages of a file without chunks (or a mix): file order when that is log-time
        order (or asked for); else the message records are located first, then read sorted."""
        times = array("q")
        offsets = array("q")
        nested = False
        last = -1
        in_order = True
        problems = list(self.problems)  # the scan at opening has noted the damage already
        for off, op, _, body in self._records():
            if op == _OP_MESSAGE:
                cid, _, log_t, _ = _MSG.unpack_from(body, 0)
                if sel(cid) is not None and lo <= log_t < hi:
                    in_order = in_order and log_t >= last
                    last = log_t
                    times.append(log_t)
                    offsets.append(off)
            elif op == _OP_CHUNK:
                nested = True
        self.problems = problems
        if in_order or not ordered or nested:
            found: list[BagMessage] = []
            for cid, log_t, pub_t, data in self._scan_unchunked_messages():
                s = sel(cid)
                if s is not None and lo <= log_t < hi:
                    m = BagMessage(s[0], s[1], log_t, pub_t, data)
                    if nested and ordered:
                        found.append(m)  # a rare mix of chunks and loose messages: in memory
                    else:
                        yield m
            found.sort(key=lambda m: m.log_time_ns)
            yield from found
            return
        order = sorted(range(len(times)), key=times.__getitem__)
        for i in order:
            rec = self._read_at(offsets[i], 9)
            _, length = _REC.unpack(rec)
            body = self._fh.read(length)
            cid, _, log_t, pub_t = _MSG.unpack_from(body, 0)
            s = sel(cid)
            assert s is not None
            yield BagMessage(s[0], s[1], log_t, pub_t, bytes(body[_MSG.size:]))

    # -- opening ----------------------------------------------------------------------------

    def _msgtype(self, c: ChannelInfo) -> str:
        s = self.schemas.get(c.schema_id)
        return s.name if s is not None else ""

    def _channel_by_topic(self, topic: str) -> ChannelInfo:
        for c in self.channels.values():
            if c.topic == topic or c.topic == "/" + topic.lstrip("/"):
                return c
        raise BagFormatError(f"{self.path}: no topic {topic!r} in the bag")

    def _read_at(self, offset: int, n: int) -> bytes:
        self._fh.seek(offset)
        return self._fh.read(n)

    def _open(self) -> None:
        head = self._read_at(0, 8)
        if not head:
            raise BagFormatError(f"{self.path} is empty: nothing was recorded into it")
        if head != MAGIC[: len(head)] or len(head) < 8:
            raise BagFormatError(f"{self.path} is not an MCAP file (bad magic bytes)")
        rec = self._read_at(8, 9)
        if len(rec) < 9:
            raise BagFormatError(f"{self.path} is cut short inside the MCAP header")
        op, length = _REC.unpack(rec)
        body = self._read_at(17, length) if op == _OP_HEADER and length < 1 << 20 else b""
        if op != _OP_HEADER or len(body) != length:
            raise BagFormatError(f"{self.path}: damaged MCAP header")
        try:
            self.profile, off = _str(body, 0)
            self.library, _ = _str(body, off)
        except (ValueError, struct.error, UnicodeDecodeError):
            raise BagFormatError(f"{self.path}: damaged MCAP header") from None
        self._data_start = 17 + length
        if self.size >= self._data_start + _FOOTER_LEN:
            tail = self._read_at(self.size - _FOOTER_LEN, _FOOTER_LEN)
            self.closed_properly = tail[-8:] == MAGIC and tail[0] == _OP_FOOTER
        if not self._force_scan and self._read_summary():
            return
        self._scan()

    def _read_summary(self) -> bool:
        if self.size < self._data_start + _FOOTER_LEN:
            return False
        tail = self._read_at(self.size - _FOOTER_LEN, _FOOTER_LEN)
        if tail[-8:] != MAGIC or tail[0] != _OP_FOOTER:
            return False
        summary_start, _summary_offset, crc = struct.unpack_from("<QQI", tail, 9)
        footer_at = self.size - _FOOTER_LEN
        if summary_start == 0:
            return False  # closed, but without a summary: scan
        if not self._data_start <= summary_start <= footer_at:
            self.problems.append("the footer points outside the file: index ignored")
            return False
        summary = self._read_at(summary_start, footer_at - summary_start)
        if crc:
            actual = zlib.crc32(tail[:1 + 8 + 8 + 8], zlib.crc32(summary))
            if actual != crc:
                self.problems.append("the summary fails its CRC: index ignored, file scanned")
                return False
        schemas: dict[int, SchemaInfo] = {}
        channels: dict[int, ChannelInfo] = {}
        chunks: list[ChunkInfo] = []
        meta_index: list[tuple[int, int]] = []
        stats: tuple[dict[int, int], tuple[int, int] | None] | None = None
        try:
            off = 0
            while off < len(summary):
                op, length = _REC.unpack_from(summary, off)
                body = summary[off + 9: off + 9 + length]
                off += 9 + length
                if op == _OP_SCHEMA:
                    s = self._parse_schema(body)
                    schemas[s.id] = s
                elif op == _OP_CHANNEL:
                    c = self._parse_channel(body)
                    channels[c.id] = c
                elif op == _OP_CHUNK_INDEX:
                    chunks.append(self._parse_chunk_index(body))
                elif op == _OP_METADATA_INDEX:
                    moff, mlen = struct.unpack_from("<QQ", body, 0)
                    meta_index.append((moff, mlen))
                elif op == _OP_STATISTICS:
                    stats = self._parse_statistics(body)
        except (ValueError, struct.error, UnicodeDecodeError):
            self.problems.append("the summary is damaged: index ignored, file scanned")
            return False
        if not chunks and stats is not None and sum(stats[0].values()) > 0:
            return False  # unchunked file: scan it
        self.schemas, self.channels, self.chunks = schemas, channels, chunks
        if stats is not None:
            self._stat_counts, self._stat_range = stats
        for moff, mlen in meta_index:
            rec = self._read_at(moff, mlen)
            if len(rec) >= 9 and rec[0] == _OP_METADATA:
                try:
                    self._add_metadata(rec[9:])
                except (ValueError, struct.error, UnicodeDecodeError):
                    self.problems.append(f"damaged metadata record at byte {moff}")
        self.indexed = True
        self.readable_end = self.size
        return True

    def _parse_statistics(self, body: bytes) -> tuple[dict[int, int], tuple[int, int] | None]:
        (count,) = struct.unpack_from("<Q", body, 0)
        start, end = struct.unpack_from("<QQ", body, 8 + 2 + 4 * 4)
        off = 8 + 2 + 4 * 4 + 16
        (n,) = struct.unpack_from("<I", body, off)
        off += 4
        counts: dict[int, int] = {}
        for i in range(n // 10):
            cid, c = struct.unpack_from("<HQ", body, off + 10 * i)
            counts[cid] = c
        return counts, ((start, end) if count else None)

    def _parse_schema(self, body: bytes) -> SchemaInfo:
        (sid,) = struct.unpack_from("<H", body, 0)
        name, off = _str(body, 2)
        enc, off = _str(body, off)
        (n,) = struct.unpack_from("<I", body, off)
        return SchemaInfo(sid, name, enc, bytes(body[off + 4: off + 4 + n]))

    def _parse_channel(self, body: bytes) -> ChannelInfo:
        cid, sid = struct.unpack_from("<HH", body, 0)
        topic, off = _str(body, 4)
        enc, off = _str(body, off)
        meta, _ = _strmap(body, off)
        return ChannelInfo(cid, topic, sid, enc, meta)

    def _parse_chunk_index(self, body: bytes) -> ChunkInfo:
        start, end, offset, length = struct.unpack_from("<QQQQ", body, 0)
        off = 32
        (n,) = struct.unpack_from("<I", body, off)
        off += 4 + n + 8
        comp, _ = _str(body, off)
        return ChunkInfo(offset, length, start, end, comp)

    def _add_metadata(self, body: bytes) -> None:
        name, off = _str(body, 0)
        data, _ = _strmap(body, off)
        self.metadata.setdefault(name, []).append(data)

    # -- scanning an unindexed file ---------------------------------------------------------

    def _records(self) -> Iterator[tuple[int, int, int, bytes]]:
        """(offset, opcode, length, body) of every complete top-level record of the data
        section; notes a truncated tail in ``problems``."""
        off = self._data_start
        while True:
            rec = self._read_at(off, 9)
            if len(rec) == 0:
                self.problems.append(
                    f"the file ends at byte {off} without a footer: the recording was not "
                    "closed (killed or power loss)")
                break
            if len(rec) < 9:
                self._truncated(off)
                break
            op, length = _REC.unpack(rec)
            if op == 0 or op > 0x20 or off + 9 + length > self.size:
                if rec[:8] == MAGIC[:8] or op == 0:
                    self._truncated(off)
                else:
                    self._truncated(off)
                break
            body = self._fh.read(length)
            if len(body) < length:
                self._truncated(off)
                break
            yield off, op, length, body
            off += 9 + length
            self.readable_end = off
            if op in (_OP_DATA_END, _OP_FOOTER):
                break

    def _truncated(self, off: int) -> None:
        self.problems.append(
            f"the file is cut short at byte {off} of {self.size} (the recording was not closed: "
            f"{self.size - off} bytes at the end are unreadable)")

    def _scan(self) -> None:
        self.readable_end = self._data_start
        chunk_count = 0
        for off, op, length, body in self._records():
            try:
                if op == _OP_SCHEMA:
                    s = self._parse_schema(body)
                    self.schemas[s.id] = s
                elif op == _OP_CHANNEL:
                    c = self._parse_channel(body)
                    self.channels[c.id] = c
                elif op == _OP_METADATA:
                    self._add_metadata(body)
                elif op == _OP_MESSAGE:
                    self._unchunked = True
                elif op == _OP_CHUNK:
                    chunk_count += 1
                    start, end = struct.unpack_from("<QQ", body, 0)
                    (comp, _) = _str(body, 8 + 8 + 8 + 4)
                    info = ChunkInfo(off, 9 + length, start, end, comp)
                    records = self._chunk_records(info, body, strict=False)
                    if records is None:
                        continue
                    for cid, *_ in self._chunk_messages(records, schemas_too=True):
                        info.counts[cid] = info.counts.get(cid, 0) + 1
                    self.chunks.append(info)
            except (ValueError, struct.error, UnicodeDecodeError):
                self.problems.append(f"damaged record (opcode {op}) at byte {off}: skipped")
        if self._unchunked:
            self._count_unchunked()

    def _count_unchunked(self) -> None:
        counts: dict[int, int] = {}
        lo, hi = 2**64, -1
        for cid, log_t, _, _ in self._scan_unchunked_messages():
            counts[cid] = counts.get(cid, 0) + 1
            lo, hi = min(lo, log_t), max(hi, log_t)
        self._stat_counts = counts
        self._stat_range = (lo, hi) if hi >= 0 else None

    def _scan_unchunked_messages(self) -> Iterator[tuple[int, int, int, bytes]]:
        problems = list(self.problems)
        for _, op, _, body in self._records():
            if op == _OP_MESSAGE:
                cid, _, log_t, pub_t = _MSG.unpack_from(body, 0)
                yield cid, log_t, pub_t, bytes(body[_MSG.size:])
            elif op == _OP_CHUNK:
                records = self._chunk_records(None, body, strict=False)
                if records is not None:
                    yield from self._chunk_messages(records)
        self.problems = problems

    # -- chunks -----------------------------------------------------------------------------

    def _read_chunk(self, chunk: ChunkInfo, strict: bool) -> bytes | None:
        rec = self._read_at(chunk.offset, chunk.length)
        if len(rec) != chunk.length or rec[0] != _OP_CHUNK:
            return self._chunk_damage(chunk.offset, "is missing or cut short", strict)
        return self._chunk_records(chunk, rec[9:], strict)

    def _chunk_records(self, chunk: ChunkInfo | None, body: bytes, strict: bool) -> bytes | None:
        at = chunk.offset if chunk is not None else -1
        try:
            size, crc = struct.unpack_from("<QI", body, 16)
            comp, off = _str(body, 28)
            (n,) = struct.unpack_from("<Q", body, off)
            data = _decompress(comp, bytes(body[off + 8: off + 8 + n]), size)
        except Exception as exc:  # zstd/lz4 raise their own error types
            return self._chunk_damage(at, f"cannot be decompressed ({exc})", strict)
        if len(data) != size:
            return self._chunk_damage(at, "has the wrong size", strict)
        if crc and zlib.crc32(data) != crc:
            return self._chunk_damage(at, "fails its CRC", strict)
        return data

    def _chunk_damage(self, at: int, what: str, strict: bool) -> bytes | None:
        msg = f"{self.path}: the chunk at byte {at} {what}"
        if strict:
            raise BagFormatError(msg + f"; run: ins recover {self.path} -o FIXED.mcap")
        self.problems.append(msg.split(": ", 1)[1] + ": its messages are lost")
        return None

    def _chunk_messages(
        self, records: bytes, schemas_too: bool = False
    ) -> Iterator[tuple[int, int, int, bytes]]:
        off = 0
        end = len(records)
        mv = memoryview(records)
        while off + 9 <= end:
            op, length = _REC.unpack_from(records, off)
            b = off + 9
            off = b + length
            if off > end:
                raise ValueError("record runs past its chunk")
            if op == _OP_MESSAGE:
                cid, _, log_t, pub_t = _MSG.unpack_from(records, b)
                yield cid, log_t, pub_t, bytes(mv[b + _MSG.size: off])
            elif schemas_too and op == _OP_SCHEMA:
                s = self._parse_schema(records[b:off])
                self.schemas.setdefault(s.id, s)
            elif schemas_too and op == _OP_CHANNEL:
                c = self._parse_channel(records[b:off])
                self.channels.setdefault(c.id, c)
