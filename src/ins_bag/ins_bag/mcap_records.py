"""MCAP records as bytes (pure; the format of https://mcap.dev/spec, major version 0).

Every record is ``opcode u8, content length u64, content``; integers are little endian; a
string is ``u32 length`` + UTF-8; ``bytes`` in a Schema are ``u32 length`` + data; a map is
``u32 byte length`` + its key/value pairs; a Chunk's records are ``u64 length`` + data. A file
is ``MAGIC, Header, data section (… Data End), summary section, summary offsets, Footer,
MAGIC``.

The functions here serialise one record each; :func:`message_records` writes many Message
records at once with numpy (the 31-byte prefix of each as a structured array), the path of
``BagWriter.write_many``. :class:`ins_bag.mcap_writer.McapWriter` puts them together into a
file; :mod:`ins_bag.reader` parses the same layout.
"""

from __future__ import annotations

import struct
from collections.abc import Iterable, Mapping, Sequence
from enum import IntEnum
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "MAGIC", "MESSAGE_HEAD", "MESSAGE_HEAD_SIZE", "Op", "channel", "chunk", "chunk_index",
    "data_end", "footer", "header", "message", "message_index", "message_records", "metadata",
    "metadata_index", "record", "schema", "statistics", "summary_offset",
]

MAGIC = b"\x89MCAP0\r\n"


class Op(IntEnum):
    """Record opcodes."""

    HEADER = 0x01
    FOOTER = 0x02
    SCHEMA = 0x03
    CHANNEL = 0x04
    MESSAGE = 0x05
    CHUNK = 0x06
    MESSAGE_INDEX = 0x07
    CHUNK_INDEX = 0x08
    ATTACHMENT = 0x09
    ATTACHMENT_INDEX = 0x0A
    STATISTICS = 0x0B
    METADATA = 0x0C
    METADATA_INDEX = 0x0D
    SUMMARY_OFFSET = 0x0E
    DATA_END = 0x0F


def record(op: Op, *parts: bytes) -> bytes:
    """One record: opcode, content length, the content (``parts`` joined)."""
    body = b"".join(parts)
    return struct.pack("<BQ", op, len(body)) + body


def _str(s: str) -> bytes:
    raw = s.encode("utf-8")
    return struct.pack("<I", len(raw)) + raw


def _str_map(d: Mapping[str, str]) -> bytes:
    body = b"".join(_str(k) + _str(v) for k, v in d.items())
    return struct.pack("<I", len(body)) + body


def header(profile: str, library: str) -> bytes:
    return record(Op.HEADER, _str(profile), _str(library))


def footer(summary_start: int, summary_offset_start: int, summary_crc: int) -> bytes:
    return record(Op.FOOTER, struct.pack("<QQI", summary_start, summary_offset_start,
                                         summary_crc))


def schema(schema_id: int, name: str, encoding: str, data: bytes) -> bytes:
    return record(Op.SCHEMA, struct.pack("<H", schema_id), _str(name), _str(encoding),
                  struct.pack("<I", len(data)), data)


def channel(channel_id: int, schema_id: int, topic: str, message_encoding: str,
            metadata: Mapping[str, str]) -> bytes:
    return record(Op.CHANNEL, struct.pack("<HH", channel_id, schema_id), _str(topic),
                  _str(message_encoding), _str_map(metadata))


def message(channel_id: int, sequence: int, log_time: int, publish_time: int,
            data: bytes) -> bytes:
    return record(Op.MESSAGE, struct.pack("<HIQQ", channel_id, sequence, log_time,
                                          publish_time), data)


#: The start of a Message record: opcode, record length, channel id, sequence, log time,
#: publish time (the data follows).
MESSAGE_HEAD = np.dtype([("op", "u1"), ("len", "<u8"), ("cid", "<u2"), ("seq", "<u4"),
                         ("log", "<u8"), ("pub", "<u8")])
MESSAGE_HEAD_SIZE = MESSAGE_HEAD.itemsize  # 31 = 9 (record prefix) + 22 (message fields)


def _period(lens: NDArray[np.int64], longest: int = 8) -> int:
    """The shortest period (<= ``longest``) of the message sizes, 0 if there is none."""
    n = len(lens)
    for p in range(1, min(longest, n) + 1):
        q = (n // p) * p
        if bool((lens[:q].reshape(-1, p) == lens[:p]).all()):
            return p
    return 0


def _records_periodic(head: NDArray[Any], datas: Sequence[bytes], lens: NDArray[np.int64]
                      ) -> bytes:
    """Message records whose sizes repeat with period ``len(lens)``: a few numpy copies."""
    p = len(lens)
    rows = len(datas) // p
    hs = MESSAGE_HEAD_SIZE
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
    hs = MESSAGE_HEAD_SIZE
    parts: list[bytes] = [b""] * (2 * n)
    parts[0::2] = map(hb.__getitem__, map(slice, range(0, n * hs, hs),
                                          range(hs, (n + 1) * hs, hs)))
    parts[1::2] = datas
    return b"".join(parts)


def message_records(head: NDArray[Any], datas: Sequence[bytes], lens: NDArray[np.int64]
                    ) -> bytes:
    """Message records of ``datas`` (sizes ``lens``) with their prefixes ``head`` (a
    :data:`MESSAGE_HEAD` array; ``op`` and ``len`` filled in here), in order."""
    n = len(datas)
    if n == 0:
        return b""
    head["op"] = int(Op.MESSAGE)
    head["len"] = lens + (MESSAGE_HEAD_SIZE - 9)
    p = _period(lens)
    m = (n // p) * p if p else 0  # messages in whole periods: numpy copies
    blob = _records_periodic(head[:m], datas[:m], lens[:p]) if m else b""
    if m < n:
        blob += _records_joined(head[m:], datas[m:])
    return blob


def chunk(start_ns: int, end_ns: int, uncompressed_size: int, uncompressed_crc: int,
          compression: str, data: bytes) -> bytes:
    return record(Op.CHUNK, struct.pack("<QQQI", start_ns, end_ns, uncompressed_size,
                                        uncompressed_crc), _str(compression),
                  struct.pack("<Q", len(data)), data)


def message_index(channel_id: int, entries: Iterable[NDArray[np.uint64]]) -> bytes:
    """The chunk's (log time, offset in the uncompressed chunk) pairs of one channel, as
    blocks of (n, 2) ``<u8`` arrays in order."""
    body = b"".join(np.ascontiguousarray(e, dtype="<u8").tobytes() for e in entries)
    return record(Op.MESSAGE_INDEX, struct.pack("<HI", channel_id, len(body)), body)


def chunk_index(start_ns: int, end_ns: int, chunk_offset: int, chunk_length: int,
                message_index_offsets: Mapping[int, int], message_index_length: int,
                compression: str, compressed_size: int, uncompressed_size: int) -> bytes:
    offsets = b"".join(struct.pack("<HQ", c, o) for c, o in message_index_offsets.items())
    return record(Op.CHUNK_INDEX, struct.pack("<QQQQ", start_ns, end_ns, chunk_offset,
                                              chunk_length),
                  struct.pack("<I", len(offsets)), offsets,
                  struct.pack("<Q", message_index_length), _str(compression),
                  struct.pack("<QQ", compressed_size, uncompressed_size))


def statistics(message_count: int, schema_count: int, channel_count: int,
               attachment_count: int, metadata_count: int, chunk_count: int, start_ns: int,
               end_ns: int, channel_message_counts: Mapping[int, int]) -> bytes:
    counts = b"".join(struct.pack("<HQ", c, n) for c, n in channel_message_counts.items())
    return record(Op.STATISTICS, struct.pack("<QHIIIIQQ", message_count, schema_count,
                                             channel_count, attachment_count, metadata_count,
                                             chunk_count, start_ns, end_ns),
                  struct.pack("<I", len(counts)), counts)


def metadata(name: str, data: Mapping[str, str]) -> bytes:
    return record(Op.METADATA, _str(name), _str_map(data))


def metadata_index(offset: int, length: int, name: str) -> bytes:
    return record(Op.METADATA_INDEX, struct.pack("<QQ", offset, length), _str(name))


def summary_offset(group_opcode: Op, group_start: int, group_length: int) -> bytes:
    return record(Op.SUMMARY_OFFSET, struct.pack("<BQQ", group_opcode, group_start,
                                                 group_length))


def data_end(data_section_crc: int = 0) -> bytes:
    return record(Op.DATA_END, struct.pack("<I", data_section_crc))
