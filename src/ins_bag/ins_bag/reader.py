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

The opening (summary or scan, damage) is :class:`ins_bag.bag_index.BagIndex`, the record
parsers :mod:`ins_bag.mcap_parse`; the record layout is :mod:`ins_bag.mcap_records`.
"""

from __future__ import annotations

import bisect
import heapq
import itertools
from array import array
from collections.abc import Callable, Iterable, Iterator

import numpy as np
from numpy.typing import NDArray

from ins_bag.bag_index import BagIndex
from ins_bag.columns import MessageColumns, chunk_columns
from ins_bag.errors import BagFormatError
from ins_bag.mcap_parse import MSG, REC, BagMessage, ChannelInfo, ChunkInfo, SchemaInfo
from ins_bag.mcap_records import MAGIC, Op
from ins_bag.qos import OfferedQos

__all__ = ["MAGIC", "BagMessage", "BagReader", "ChannelInfo", "ChunkInfo", "SchemaInfo"]

_MESSAGE, _CHUNK = int(Op.MESSAGE), int(Op.CHUNK)

_Selector = Callable[[int], "tuple[str, str] | None"]


class BagReader(BagIndex):
    """An MCAP bag opened for reading (see the module docstring).

    Attributes after opening (:class:`ins_bag.bag_index.BagIndex`): ``profile``, ``library``,
    ``indexed`` (a summary with chunk indexes was read), ``closed_properly`` (the file ends
    with a footer), ``problems`` (one-line descriptions of damage found), ``schemas``,
    ``channels``, ``chunks``, ``metadata`` (name -> list of key/value maps).
    """

    # -- public API -------------------------------------------------------------------------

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
        wanted = None if topics is None else _topic_names(topics)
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
        for group in _time_groups(chunks):
            yield from self._merge(group, sel, lo, hi)

    def message_columns(self, topics: Iterable[str], batch: int = 8192
                        ) -> Iterator[MessageColumns]:
        """The messages :meth:`messages` gives for ``topics`` (same order), as
        :class:`~ins_bag.columns.MessageColumns` of ``batch`` messages each (the last one fewer):
        chunks through their MessageIndex records (:mod:`ins_bag.columns`), the rest (no index,
        chunks overlapping in time, no chunks) through :meth:`messages`."""
        wanted_topics = _topic_names(topics)
        chans = {cid: c.topic for cid, c in self.channels.items() if c.topic in wanted_topics}
        names = sorted(set(chans.values()))
        wanted = {cid: names.index(t) for cid, t in chans.items()}
        parts: list[tuple[NDArray[np.intp], NDArray[np.int64], list[bytes]]] = []
        n = 0
        for part in self._column_parts(wanted, names):
            parts.append(part)
            n += len(part[2])
            while n >= batch:
                head, parts = _split(parts, batch)
                n -= batch
                yield MessageColumns(names, *head)
        if n:
            yield MessageColumns(names, *_split(parts, n)[0])

    def _column_parts(self, wanted: dict[int, int], names: list[str]
                      ) -> Iterator[tuple[NDArray[np.intp], NDArray[np.int64], list[bytes]]]:
        def from_messages(msgs: Iterator[BagMessage]
                          ) -> Iterator[tuple[NDArray[np.intp], NDArray[np.int64], list[bytes]]]:
            # in pieces: a merge or an unchunked file streams, as messages() does
            while ms := list(itertools.islice(msgs, 8192)):
                yield (np.array([names.index(m.topic) for m in ms], dtype=np.intp),
                       np.array([m.log_time_ns for m in ms], dtype=np.int64),
                       [m.data for m in ms])

        chunks = [c for c in self.chunks if not c.counts or wanted.keys() & c.counts.keys()]
        if self._unchunked or not wanted:
            yield from from_messages(iter(self.messages(names)))
            return
        sel = {cid: (names[k], self._msgtype(self.channels[cid])) for cid, k in wanted.items()}
        for group in _time_groups(chunks):
            cols = chunk_columns(self, group[0], wanted) if len(group) == 1 else None
            if cols is not None:
                yield cols
            else:
                yield from from_messages(self._merge(group, sel.get, 0, 2**64))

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
            if op == _MESSAGE:
                cid, _, log_t, _ = MSG.unpack_from(body, 0)
                if sel(cid) is not None and lo <= log_t < hi:
                    in_order = in_order and log_t >= last
                    last = log_t
                    times.append(log_t)
                    offsets.append(off)
            elif op == _CHUNK:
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
            _, length = REC.unpack(rec)
            body = self._fh.read(length)
            cid, _, log_t, pub_t = MSG.unpack_from(body, 0)
            s = sel(cid)
            assert s is not None
            yield BagMessage(s[0], s[1], log_t, pub_t, bytes(body[MSG.size:]))

    # -- channels ---------------------------------------------------------------------------

    def _msgtype(self, c: ChannelInfo) -> str:
        s = self.schemas.get(c.schema_id)
        return s.name if s is not None else ""

    def _channel_by_topic(self, topic: str) -> ChannelInfo:
        for c in self.channels.values():
            if c.topic == topic or c.topic == "/" + topic.lstrip("/"):
                return c
        raise BagFormatError(f"{self.path}: no topic {topic!r} in the bag")


def _split(parts: list[tuple[NDArray[np.intp], NDArray[np.int64], list[bytes]]], n: int
           ) -> tuple[tuple[NDArray[np.intp], NDArray[np.int64], list[bytes]],
                      list[tuple[NDArray[np.intp], NDArray[np.int64], list[bytes]]]]:
    """The first ``n`` messages of ``parts`` as one part, and the rest."""
    tix = np.concatenate([p[0] for p in parts])
    lt = np.concatenate([p[1] for p in parts])
    data = [d for p in parts for d in p[2]]
    rest = [(tix[n:], lt[n:], data[n:])] if len(data) > n else []
    return (tix[:n], lt[:n], data[:n]), rest


def _topic_names(topics: Iterable[str]) -> set[str]:
    """The topics as given and with a leading ``/``."""
    return {n for t in topics for n in (t, t if t.startswith("/") else "/" + t)}


def _time_groups(chunks: list[ChunkInfo]) -> Iterator[list[ChunkInfo]]:
    """``chunks`` by start time in groups that overlap in time (each group merged by log time;
    a chunk starting where the group ends needs no merge: ties keep file order)."""
    group: list[ChunkInfo] = []
    group_end = -1
    for chunk in sorted(chunks, key=lambda c: (c.start_ns, c.offset)):
        if group and chunk.start_ns >= group_end:
            yield group
            group = []
        group.append(chunk)
        group_end = max(group_end, chunk.end_ns)
    if group:
        yield group
