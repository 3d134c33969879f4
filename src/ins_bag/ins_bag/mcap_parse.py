"""MCAP records read back from bytes (pure; the reading half of :mod:`ins_bag.mcap_records`).

The layout is the one :mod:`ins_bag.mcap_records` writes (https://mcap.dev/spec): every record
is ``opcode u8, content length u64, content``; strings are ``u32 length + UTF-8``, maps ``u32
byte length + pairs``; all little endian. The functions here parse one record body each (they
raise ``ValueError``, ``struct.error`` or ``UnicodeDecodeError`` on a damaged one: see
:data:`DAMAGE`), take a chunk's payload apart and decompress it, and read a whole summary
section into a :class:`Summary`. :class:`ins_bag.bag_index.BagIndex` puts them together on a
file.
"""

from __future__ import annotations

import struct
import zlib
from dataclasses import dataclass, field
from typing import NamedTuple

from ins_bag.mcap_records import MAGIC, Op
from ins_bag.qos import OfferedQos, parse_qos

__all__ = [
    "DAMAGE", "FOOTER_LEN", "MAGIC", "MSG", "REC", "BagMessage", "ChannelInfo", "ChunkInfo",
    "ChunkPayload", "SchemaInfo", "Summary", "chunk_payload", "crc_ok", "decompress",
    "parse_channel", "parse_chunk_index", "parse_metadata", "parse_schema", "parse_statistics",
    "parse_summary", "read_str", "read_str_map",
]

#: The record prefix: opcode, content length.
REC = struct.Struct("<BQ")
#: The fixed fields of a Message record: channel id, sequence, log time, publish time.
MSG = struct.Struct("<HIQQ")
#: A Footer record: opcode, length, summary start, summary offset start, summary CRC.
FOOTER_LEN = 1 + 8 + 20 + 8
#: What the parsers raise on a damaged record.
DAMAGE = (ValueError, struct.error, UnicodeDecodeError)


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
    #: the chunk's MessageIndex records (ChunkIndex): file offset per channel, total length
    index_offsets: dict[int, int] = field(default_factory=dict)
    index_length: int = 0


def read_str(buf: bytes, off: int) -> tuple[str, int]:
    """The string at ``off`` and the offset after it."""
    (n,) = struct.unpack_from("<I", buf, off)
    off += 4
    if off + n > len(buf):
        raise ValueError("string runs past the record")
    return bytes(buf[off:off + n]).decode("utf-8"), off + n


def read_str_map(buf: bytes, off: int) -> tuple[dict[str, str], int]:
    """The string map at ``off`` and the offset after it."""
    (n,) = struct.unpack_from("<I", buf, off)
    off += 4
    end = off + n
    out: dict[str, str] = {}
    while off < end:
        k, off = read_str(buf, off)
        v, off = read_str(buf, off)
        out[k] = v
    return out, end


def decompress(compression: str, data: bytes, size: int) -> bytes:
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


def parse_schema(body: bytes) -> SchemaInfo:
    (sid,) = struct.unpack_from("<H", body, 0)
    name, off = read_str(body, 2)
    enc, off = read_str(body, off)
    (n,) = struct.unpack_from("<I", body, off)
    return SchemaInfo(sid, name, enc, bytes(body[off + 4: off + 4 + n]))


def parse_channel(body: bytes) -> ChannelInfo:
    cid, sid = struct.unpack_from("<HH", body, 0)
    topic, off = read_str(body, 4)
    enc, off = read_str(body, off)
    meta, _ = read_str_map(body, off)
    return ChannelInfo(cid, topic, sid, enc, meta)


def parse_chunk_index(body: bytes) -> ChunkInfo:
    start, end, offset, length = struct.unpack_from("<QQQQ", body, 0)
    off = 32
    (n,) = struct.unpack_from("<I", body, off)
    if n % 10 or 36 + n + 8 > len(body):
        raise ValueError("chunk index: message index offsets of a bad length")
    pairs = [struct.unpack_from("<HQ", body, 36 + k) for k in range(0, n, 10)]
    off += 4 + n
    (index_length,) = struct.unpack_from("<Q", body, off)
    comp, _ = read_str(body, off + 8)
    return ChunkInfo(offset, length, start, end, comp, index_offsets=dict(pairs),
                     index_length=index_length)


def parse_statistics(body: bytes) -> tuple[dict[int, int], tuple[int, int] | None]:
    """(channel id -> message count, (first, last) log time or None without messages)."""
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


def parse_metadata(body: bytes) -> tuple[str, dict[str, str]]:
    name, off = read_str(body, 0)
    data, _ = read_str_map(body, off)
    return name, data


@dataclass
class Summary:
    """What a summary section holds (the records a reader uses)."""

    schemas: dict[int, SchemaInfo] = field(default_factory=dict)
    channels: dict[int, ChannelInfo] = field(default_factory=dict)
    chunks: list[ChunkInfo] = field(default_factory=list)
    metadata_index: list[tuple[int, int]] = field(default_factory=list)  # (offset, length)
    statistics: tuple[dict[int, int], tuple[int, int] | None] | None = None


def parse_summary(summary: bytes) -> Summary:
    """The records of a summary section (raises one of :data:`DAMAGE` when damaged)."""
    out = Summary()
    off = 0
    while off < len(summary):
        op, length = REC.unpack_from(summary, off)
        body = summary[off + 9: off + 9 + length]
        off += 9 + length
        if op == Op.SCHEMA:
            s = parse_schema(body)
            out.schemas[s.id] = s
        elif op == Op.CHANNEL:
            c = parse_channel(body)
            out.channels[c.id] = c
        elif op == Op.CHUNK_INDEX:
            out.chunks.append(parse_chunk_index(body))
        elif op == Op.METADATA_INDEX:
            moff, mlen = struct.unpack_from("<QQ", body, 0)
            out.metadata_index.append((moff, mlen))
        elif op == Op.STATISTICS:
            out.statistics = parse_statistics(body)
    return out


class ChunkPayload(NamedTuple):
    """A Chunk record's body: its uncompressed size and CRC, compression, compressed bytes."""

    size: int
    crc: int
    compression: str
    data: bytes


def chunk_payload(body: bytes) -> ChunkPayload:
    size, crc = struct.unpack_from("<QI", body, 16)
    comp, off = read_str(body, 28)
    (n,) = struct.unpack_from("<Q", body, off)
    return ChunkPayload(size, crc, comp, bytes(body[off + 8: off + 8 + n]))


def crc_ok(data: bytes, crc: int) -> bool:
    """Whether ``data`` has the CRC (0: none was written)."""
    return not crc or zlib.crc32(data) == crc

