"""An MCAP file writer on :mod:`ins_bag.mcap_records` (pure; no rclpy, no private API).

What it writes (https://mcap.dev/spec): ``MAGIC, Header``; in the data section the Schema and
Channel records as they are registered (outside chunks, so a reader of a file cut short knows
every channel before its messages), Metadata records, and Chunks of Message records, each
followed by its Message Index records; at :meth:`McapWriter.finish` Data End, the summary
(schemas, channels, Statistics, Chunk Indexes, Metadata Indexes), the Summary Offsets and the
Footer with the summary CRC. Chunks are compressed with ``zstd``, ``lz4`` or not at all, carry
the CRC of their uncompressed records, and close after the message that takes them past
``chunk_size`` (or at :meth:`McapWriter.flush`).

:meth:`McapWriter.add_messages` appends a whole batch with a few numpy operations (records,
message indexes, statistics), giving the same bytes as :meth:`McapWriter.add_message` called
for each message in turn.
"""

from __future__ import annotations

import zlib
from collections.abc import Mapping, Sequence
from typing import IO, Any

import numpy as np
from numpy.typing import NDArray

from ins_bag import mcap_records as rec

__all__ = ["COMPRESSIONS", "McapWriter"]

# zstd level of the chunks: 1, as rosbag2's zstd compressor. On replay's output (1 MB chunks of
# odometry, imu/data and attitude) it compresses 1.7x faster than zstd's default 3, for files
# 2.5 % larger (5.09 against 5.21 to one).
ZSTD_LEVEL = 1

COMPRESSIONS = ("none", "lz4", "zstd")


class _Chunk:
    """The open chunk: its records, time range and per-channel message index entries."""

    def __init__(self) -> None:
        self.parts: list[bytes] = []
        self.size = 0
        self.count = 0
        self.start_ns = 0
        self.end_ns = 0
        # channel -> blocks of (log time, offset) rows; singles gather in a flat list first
        self.index: dict[int, list[NDArray[np.uint64]]] = {}
        self.singles: dict[int, list[int]] = {}

    def _times(self, lo: int, hi: int, n: int) -> None:
        self.start_ns = lo if self.count == 0 else min(self.start_ns, lo)
        self.end_ns = max(self.end_ns, hi)
        self.count += n

    def add_one(self, channel_id: int, log_ns: int, data: bytes) -> None:
        self.index.setdefault(channel_id, [])
        self.singles.setdefault(channel_id, []).extend((log_ns, self.size))
        self._times(log_ns, log_ns, 1)
        self.parts.append(data)
        self.size += len(data)

    def _take_singles(self, channel_id: int) -> None:
        s = self.singles.pop(channel_id, None)
        if s:
            self.index[channel_id].append(np.array(s, dtype=np.uint64).reshape(-1, 2))

    def add_many(self, blob: bytes, cids: NDArray[np.uint16], log_ns: NDArray[np.int64],
                 offsets: NDArray[np.int64]) -> None:
        ids, first = np.unique(cids, return_index=True)
        channels = ids[np.argsort(first)].tolist()  # order of first appearance
        for cid in channels:
            sel = np.flatnonzero(cids == cid) if len(channels) > 1 else slice(None)
            self.index.setdefault(cid, [])
            self._take_singles(cid)
            block = np.empty((len(log_ns[sel]), 2), dtype=np.uint64)
            block[:, 0] = log_ns[sel]
            block[:, 1] = offsets[sel]
            self.index[cid].append(block)
        self._times(int(log_ns.min()), int(log_ns.max()), len(cids))
        self.parts.append(blob)
        self.size += len(blob)

    def message_indexes(self) -> list[tuple[int, bytes]]:
        for cid in list(self.singles):
            self._take_singles(cid)
        return [(cid, rec.message_index(cid, blocks)) for cid, blocks in self.index.items()]


class McapWriter:
    """Writes one MCAP file to ``stream`` (see the module docstring); not thread-safe."""

    def __init__(self, stream: IO[bytes], chunk_size: int = 1024 * 1024,
                 compression: str = "zstd") -> None:
        if compression not in COMPRESSIONS:
            raise ValueError(f"unknown compression {compression!r}")
        self._stream = stream
        self._chunk_size = int(chunk_size)
        self.compression = compression
        self._zstd: Any = None
        if compression == "zstd":
            import zstandard

            self._zstd = zstandard.ZstdCompressor(level=ZSTD_LEVEL)
        self._pos = 0
        self._schemas: list[bytes] = []
        self._channels: list[bytes] = []
        self._chunk_indexes: list[bytes] = []
        self._metadata_indexes: list[bytes] = []
        self._chunk = _Chunk()
        self.message_count = 0
        self._channel_counts: dict[int, int] = {}
        self._start_ns = 0
        self._end_ns = 0
        self._chunk_count = 0

    def _write(self, data: bytes) -> None:
        self._stream.write(data)
        self._pos += len(data)

    def start(self, profile: str, library: str) -> None:
        self._write(rec.MAGIC + rec.header(profile, library))

    def add_schema(self, name: str, encoding: str, data: bytes) -> int:
        sid = len(self._schemas) + 1
        r = rec.schema(sid, name, encoding, data)
        self._schemas.append(r)
        self._write(r)
        return sid

    def add_channel(self, topic: str, message_encoding: str, schema_id: int,
                    metadata: Mapping[str, str]) -> int:
        cid = len(self._channels) + 1
        r = rec.channel(cid, schema_id, topic, message_encoding, metadata)
        self._channels.append(r)
        self._write(r)
        return cid

    def add_metadata(self, name: str, data: Mapping[str, str]) -> None:
        r = rec.metadata(name, data)
        self._metadata_indexes.append(rec.metadata_index(self._pos, len(r), name))
        self._write(r)

    def _count(self, lo: int, hi: int, n: int) -> None:
        self._start_ns = lo if self.message_count == 0 else min(self._start_ns, lo)
        self._end_ns = max(self._end_ns, hi)
        self.message_count += n

    def add_message(self, channel_id: int, log_time_ns: int, data: bytes,
                    publish_time_ns: int, sequence: int = 0) -> None:
        self._count(log_time_ns, log_time_ns, 1)
        self._channel_counts[channel_id] = self._channel_counts.get(channel_id, 0) + 1
        self._chunk.add_one(channel_id, log_time_ns,
                            rec.message(channel_id, sequence, log_time_ns, publish_time_ns, data))
        if self._chunk.size > self._chunk_size:
            self._finish_chunk()

    def add_messages(self, channel_ids: NDArray[np.uint16], log_times_ns: NDArray[np.int64],
                     publish_times_ns: NDArray[np.int64], sequences: NDArray[np.int64] | int,
                     datas: Sequence[bytes], lens: NDArray[np.int64] | None = None) -> None:
        """``add_message`` for each message in turn, in a few numpy operations."""
        n = len(datas)
        if n == 0:
            return
        if lens is None:
            lens = np.fromiter(map(len, datas), dtype=np.int64, count=n)
        head = np.empty(n, dtype=rec.MESSAGE_HEAD)
        head["cid"] = channel_ids
        head["seq"] = sequences
        head["log"] = log_times_ns
        head["pub"] = publish_times_ns
        sizes = lens + rec.MESSAGE_HEAD_SIZE
        cids = head["cid"]
        lt = np.asarray(log_times_ns, dtype=np.int64)
        self._count(int(lt.min()), int(lt.max()), n)
        ids, first, counts = np.unique(cids, return_index=True, return_counts=True)
        order = np.argsort(first)  # first appearance, as add_message counts them
        for cid, k in zip(ids[order].tolist(), counts[order].tolist(), strict=True):
            self._channel_counts[cid] = self._channel_counts.get(cid, 0) + k
        i = 0
        while i < n:
            # as add_message: the chunk closes after the message that takes it past chunk_size
            base = self._chunk.size
            ends = base + np.cumsum(sizes[i:])
            over = int(np.searchsorted(ends, self._chunk_size, side="right"))
            j = min(n, i + over + 1)
            offsets = np.concatenate([[base], ends[: j - i - 1]])
            blob = rec.message_records(head[i:j], datas[i:j], lens[i:j])
            self._chunk.add_many(blob, cids[i:j], lt[i:j], offsets)
            if self._chunk.size > self._chunk_size:
                self._finish_chunk()
            i = j

    def _compress(self, data: bytes) -> tuple[str, bytes]:
        if self.compression == "zstd":
            return "zstd", bytes(self._zstd.compress(data))
        if self.compression == "lz4":
            import lz4.frame  # type: ignore[import-untyped]

            return "lz4", bytes(lz4.frame.compress(data))
        return "", data

    def _finish_chunk(self) -> None:
        ch = self._chunk
        if ch.count == 0:
            return
        self._chunk = _Chunk()
        data = b"".join(ch.parts)
        compression, payload = self._compress(data)
        r = rec.chunk(ch.start_ns, ch.end_ns, len(data), zlib.crc32(data), compression, payload)
        offset = self._pos
        self._write(r)
        index_start = self._pos
        offsets: dict[int, int] = {}
        parts: list[bytes] = []
        at = index_start
        for cid, mi in ch.message_indexes():
            offsets[cid] = at
            parts.append(mi)
            at += len(mi)
        self._write(b"".join(parts))
        self._chunk_indexes.append(rec.chunk_index(
            ch.start_ns, ch.end_ns, offset, len(r), offsets, at - index_start, compression,
            len(payload), len(data)))
        self._chunk_count += 1

    def flush(self) -> None:
        """Close the open chunk (if it holds messages) and flush the stream."""
        self._finish_chunk()
        self._stream.flush()

    def finish(self) -> None:
        """Last chunk, Data End, summary, summary offsets, footer, magic (the stream stays
        open)."""
        self._finish_chunk()
        self._write(rec.data_end(0))
        summary_start = self._pos
        stats = rec.statistics(self.message_count, len(self._schemas), len(self._channels), 0,
                               len(self._metadata_indexes), self._chunk_count, self._start_ns,
                               self._end_ns, self._channel_counts)
        groups = [(rec.Op.SCHEMA, self._schemas), (rec.Op.CHANNEL, self._channels),
                  (rec.Op.STATISTICS, [stats]), (rec.Op.CHUNK_INDEX, self._chunk_indexes),
                  (rec.Op.METADATA_INDEX, self._metadata_indexes)]
        summary: list[bytes] = []
        offsets: list[bytes] = []
        at = summary_start
        for op, records in groups:
            if not records:
                continue
            group = b"".join(records)
            offsets.append(rec.summary_offset(op, at, len(group)))
            summary.append(group)
            at += len(group)
        summary_offset_start = at
        body = b"".join(summary) + b"".join(offsets)
        foot = rec.footer(summary_start, summary_offset_start, 0)
        crc = zlib.crc32(foot[:-4], zlib.crc32(body))  # through summary_offset_start
        self._write(body + rec.footer(summary_start, summary_offset_start, crc) + rec.MAGIC)
