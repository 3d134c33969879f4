"""Messages as columns (issue 19's replay at the speed of the disk): per chunk, the positions of
the wanted messages come from the chunk's MessageIndex records (fixed 16-byte entries, read
with numpy) instead of a walk over every record in Python, and no object is made per message
but its data. :meth:`ins_bag.reader.BagReader.message_columns` gives the same messages in the
same order as :meth:`~ins_bag.reader.BagReader.messages` (``tests/bag/test_columns.py``).

A chunk whose index is missing, or does not match its records (each entry must point at a
Message record of its channel inside the chunk), is read the ordinary way: a foreign or damaged
file loses nothing here that the ordinary reader keeps.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from ins_bag.mcap_parse import MSG, ChunkInfo
from ins_bag.mcap_records import Op

if TYPE_CHECKING:
    from ins_bag.bag_index import BagIndex

__all__ = ["MessageColumns", "chunk_columns"]

_U8 = np.arange(8)


@dataclass(frozen=True)
class MessageColumns:
    """Messages in log-time order: ``topics[topic_index[i]]``, ``log_time_ns[i]``,
    ``data[i]``."""

    topics: list[str]
    topic_index: NDArray[np.intp]
    log_time_ns: NDArray[np.int64]
    data: list[bytes]

    def __len__(self) -> int:
        return len(self.data)


def _u64(buf: NDArray[np.uint8], at: NDArray[np.int64]) -> NDArray[np.int64]:
    return buf[at[:, None] + _U8].view("<u8")[:, 0].astype(np.int64)


def _entries(ix: BagIndex, chunk: ChunkInfo, cids: list[int]) -> dict[int, NDArray[np.int64]]:
    """Offsets in the uncompressed chunk of each channel's messages (its MessageIndex); raises
    ValueError when a record is missing or malformed."""
    base = min(chunk.index_offsets.values())
    blob = ix._read_at(base, chunk.index_length)
    out = {}
    for cid in cids:
        at = chunk.index_offsets[cid] - base
        if at < 0 or at + 15 > len(blob) or blob[at] != Op.MESSAGE_INDEX:
            raise ValueError("no MessageIndex record where the chunk index says")
        length, rec_cid, n = struct.unpack_from("<QHI", blob, at + 1)
        if rec_cid != cid or n % 16 or length != 6 + n or at + 15 + n > len(blob):
            raise ValueError("a malformed MessageIndex record")
        e = np.frombuffer(blob, dtype="<u8", count=n // 8, offset=at + 15).reshape(-1, 2)
        out[cid] = e[:, 1].astype(np.int64)
    return out


def _positions(ix: BagIndex, chunk: ChunkInfo, wanted: dict[int, int]
               ) -> tuple[NDArray[np.int64], NDArray[np.intp], NDArray[np.int64]] | None:
    """(record offset, topic index, channel id) of the wanted channels' messages, from the
    chunk's MessageIndex records; None when the index is missing or malformed."""
    cids = [c for c in wanted if chunk.counts.get(c, 1)]
    if not chunk.index_offsets or any(c not in chunk.index_offsets for c in cids
                                      if chunk.counts.get(c)):
        return None
    cids = [c for c in cids if c in chunk.index_offsets]
    try:
        per = _entries(ix, chunk, cids)
    except (ValueError, struct.error):
        return None
    if not cids:
        z = np.zeros(0, dtype=np.int64)
        return z, z.astype(np.intp), z
    return (np.concatenate([per[c] for c in cids]),
            np.concatenate([np.full(len(per[c]), wanted[c], dtype=np.intp) for c in cids]),
            np.concatenate([np.full(len(per[c]), c, dtype=np.int64) for c in cids]))


def _times_and_ends(records: bytes, offs: NDArray[np.int64], cids: NDArray[np.int64]
                    ) -> tuple[NDArray[np.int64], NDArray[np.int64]] | None:
    """(log time, end) of the Message records at ``offs``; None unless each is a Message
    record of its channel inside ``records``."""
    if len(offs) == 0:
        return offs, offs
    if offs.min() < 0 or offs.max() + 9 + MSG.size > len(records):
        return None
    buf = np.frombuffer(records, dtype=np.uint8)
    length = _u64(buf, offs + 1)
    cid_at = buf[offs + 9].astype(np.int64) | (buf[offs + 10].astype(np.int64) << 8)
    end = offs + 9 + length
    if (np.any(buf[offs] != Op.MESSAGE) or np.any(cid_at != cids)
            or np.any(length < MSG.size) or np.any(end > len(records))):
        return None
    return _u64(buf, offs + 15), end


def chunk_columns(ix: BagIndex, chunk: ChunkInfo, wanted: dict[int, int]
                  ) -> tuple[NDArray[np.intp], NDArray[np.int64], list[bytes]] | None:
    """(topic index, log time, data) of the chunk's messages on the channels of ``wanted``
    (channel id -> topic index), in log-time order (ties in file order); None when the chunk's
    index cannot be used (then read it the ordinary way)."""
    pos = _positions(ix, chunk, wanted)
    if pos is None:
        return None
    offs, tix, cids = pos
    records = ix._read_chunk(chunk, strict=ix.indexed)
    if records is None:
        e = np.zeros(0, dtype=np.int64)
        return e.astype(np.intp), e, []
    te = _times_and_ends(records, offs, cids)
    if te is None:
        return None
    lt, end = te
    order = np.lexsort((offs, lt))
    starts = (offs[order] + 9 + MSG.size).tolist()
    data = [records[s:e] for s, e in zip(starts, end[order].tolist(), strict=True)]
    return tix[order], lt[order], data
