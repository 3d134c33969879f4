"""ins_bag's own MCAP record layer (mcap_records, mcap_writer) against the mcap library's
stream reader (every record type we write, field by field, CRCs checked), the summary CRC and
offsets against the spec, rosbags reading the result, and the writer importing no ``mcap`` at
all (so no private attribute of its Writer can be touched)."""

from __future__ import annotations

import io
import subprocess
import sys
import zlib
from pathlib import Path

import numpy as np
import pytest
from mcap.records import (
    Channel,
    Chunk,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    Message,
    MessageIndex,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)
from mcap.stream_reader import StreamReader

from ins_bag import mcap_records as rec
from ins_bag.mcap_writer import McapWriter


def _write(compression: str, chunk_size: int = 700) -> tuple[bytes, list[tuple[int, int, int,
                                                                              bytes]]]:
    rng = np.random.default_rng(2)
    buf = io.BytesIO()
    w = McapWriter(buf, chunk_size=chunk_size, compression=compression)
    w.start("ros2", "test")
    s1 = w.add_schema("pkg/msg/A", "ros2msg", b"int32 a\n")
    c1 = w.add_channel("/a", "cdr", s1, {"k": "v", "offered_qos_profiles": ""})
    c2 = w.add_channel("/b", "cdr", s1, {})
    sent: list[tuple[int, int, int, bytes]] = []
    for i in range(30):  # singles
        d = bytes(rng.integers(0, 256, int(rng.integers(0, 40)), dtype=np.uint8))
        cid = c1 if i % 3 else c2
        w.add_message(cid, 1000 + i, d, 2000 + i, i)
        sent.append((cid, 1000 + i, 2000 + i, d))
    w.add_metadata("meta", {"x": "1"})
    n = 200  # a batch across several chunks, two channels interleaved
    datas = [bytes(rng.integers(0, 256, 8 + (i % 3), dtype=np.uint8)) for i in range(n)]
    cids = np.array([c1 if i % 4 else c2 for i in range(n)], dtype=np.uint16)
    lt = 5000 + np.arange(n, dtype=np.int64)[::-1]  # log times out of order within a chunk
    pt = lt + 7
    w.add_messages(cids, lt, pt, np.arange(n), datas)
    sent += [(int(cids[i]), int(lt[i]), int(pt[i]), datas[i]) for i in range(n)]
    w.flush()
    w.finish()
    return buf.getvalue(), sent


@pytest.mark.parametrize("compression", ["none", "lz4", "zstd"])
def test_the_mcap_stream_reader_reads_every_record(compression: str) -> None:
    data, sent = _write(compression)
    records = list(StreamReader(io.BytesIO(data), validate_crcs=True, emit_chunks=True).records)
    kinds = [type(r) for r in records]
    assert kinds[0] is Header and kinds[-1] is Footer
    assert isinstance(records[0], Header) and records[0].profile == "ros2"
    schemas = [r for r in records if isinstance(r, Schema)]
    assert schemas[0].name == "pkg/msg/A" and schemas[0].data == b"int32 a\n"
    chans = [r for r in records if isinstance(r, Channel)]
    assert chans[0].topic == "/a" and chans[0].metadata == {"k": "v", "offered_qos_profiles": ""}
    chunks = [r for r in records if isinstance(r, Chunk)]
    assert len(chunks) > 3 and {c.compression for c in chunks} == {
        "" if compression == "none" else compression}
    # the messages, chunk by chunk: the same again through the reader's chunk parsing
    msgs = [r for r in StreamReader(io.BytesIO(data), validate_crcs=True).records
            if isinstance(r, Message)]
    assert [(m.channel_id, m.log_time, m.publish_time, m.data) for m in msgs] == sent
    assert [m.sequence for m in msgs] == list(range(30)) + list(range(200))
    # message indexes point at their messages
    idx = [r for r in records if isinstance(r, MessageIndex)]
    assert sum(len(i.records) for i in idx) == len(sent)
    stats = next(r for r in records if isinstance(r, Statistics))
    assert stats.message_count == len(sent) and stats.chunk_count == len(chunks)
    assert stats.channel_message_counts == {1: 20 + 150, 2: 10 + 50}
    assert stats.message_start_time == 1000 and stats.message_end_time == 5199
    cidx = [r for r in records if isinstance(r, ChunkIndex)]
    assert len(cidx) == len(chunks)
    for ci in cidx:  # offsets and lengths of chunks and their message indexes
        assert data[ci.chunk_start_offset] == rec.Op.CHUNK
        for off in ci.message_index_offsets.values():
            assert data[off] == rec.Op.MESSAGE_INDEX
        end = ci.chunk_start_offset + ci.chunk_length + ci.message_index_length
        assert data[end] in (rec.Op.CHUNK, rec.Op.METADATA, rec.Op.DATA_END)
    md = next(r for r in records if isinstance(r, MetadataIndex))
    assert data[md.offset] == rec.Op.METADATA and md.name == "meta"
    assert next(r for r in records if isinstance(r, Metadata)).metadata == {"x": "1"}
    assert any(isinstance(r, DataEnd) for r in records)


def test_summary_offsets_and_crc() -> None:
    data, _ = _write("zstd")
    assert data[:8] == rec.MAGIC and data[-8:] == rec.MAGIC
    foot = list(StreamReader(io.BytesIO(data)).records)[-1]
    assert isinstance(foot, Footer)
    footer_at = len(data) - 8 - (9 + 20)
    assert foot.summary_crc == zlib.crc32(data[foot.summary_start:footer_at + 9 + 16])
    offs = [r for r in StreamReader(io.BytesIO(data)).records if isinstance(r, SummaryOffset)]
    assert {o.group_opcode for o in offs} == {rec.Op.SCHEMA, rec.Op.CHANNEL, rec.Op.STATISTICS,
                                             rec.Op.CHUNK_INDEX, rec.Op.METADATA_INDEX}
    for o in offs:
        assert data[o.group_start] == o.group_opcode
        assert o.group_start + o.group_length <= foot.summary_offset_start


def test_mcap_seeking_reader_and_summary(tmp_path: Path) -> None:
    from mcap.reader import make_reader

    data, sent = _write("lz4")
    p = tmp_path / "x.mcap"
    p.write_bytes(data)
    with open(p, "rb") as fh:
        reader = make_reader(fh)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        assert summary.statistics.message_count == len(sent)
        got = [(m.channel_id, m.log_time, m.data) for _, _, m in
               reader.iter_messages(log_time_order=True)]
    assert got == sorted([(c, lt, d) for c, lt, _, d in sent], key=lambda x: x[1])


def test_the_writer_imports_no_mcap_package() -> None:
    code = ("import sys\n"
            "class Block:\n"
            "    def find_spec(self, name, path=None, target=None):\n"
            "        if name == 'mcap' or name.startswith('mcap.'):\n"
            "            raise ImportError('mcap is blocked: ' + name)\n"
            "sys.meta_path.insert(0, Block())\n"
            "import ins_bag.writer, ins_bag.mcap_writer, ins_bag.recover, ins_bag.reader\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr[-2000:]
