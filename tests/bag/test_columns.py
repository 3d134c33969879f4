"""``BagReader.message_columns`` gives what ``messages`` gives (same messages, same order, any
batch size) on our bags and on every file of the foreign corpus, and a chunk whose MessageIndex
is damaged is read the ordinary way instead of trusted."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from foreign import IMU, TEMP, make_corpus
from ins_calib.simbag import simulate, write_bag

from ins_bag.columns import chunk_columns
from ins_bag.reader import BagReader

NAMES = ["indexed_zstd", "unchunked", "no_index_no_summary", "lz4", "grouped_by_topic",
         "unknown_type", "ros1"]


def _both(path: Path, topics: list[str], batch: int) -> tuple[list[tuple[str, int, bytes]],
                                                               list[tuple[str, int, bytes]],
                                                               list[int]]:
    with BagReader(path) as r:
        ref = [(m.topic, m.log_time_ns, bytes(m.data)) for m in r.messages(topics)]
        got: list[tuple[str, int, bytes]] = []
        sizes = []
        for c in r.message_columns(topics, batch):
            sizes.append(len(c))
            got += [(c.topics[k], int(t), bytes(d))
                    for k, t, d in zip(c.topic_index.tolist(), c.log_time_ns, c.data,
                                       strict=True)]
    return ref, got, sizes


@pytest.fixture(scope="module")
def own_bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    rec = simulate("gyrating", 20.0, 300.0, seed=3)
    return write_bag(tmp_path_factory.mktemp("cols") / "own.mcap", rec, temperature_every=30)


@pytest.mark.parametrize("batch", [1, 7, 8192])
def test_own_bag_same_messages_same_order(own_bag: Path, batch: int) -> None:
    topics = ["/imu/data_raw", "imu/temperature"]
    ref, got, sizes = _both(own_bag, topics, batch)
    assert len(ref) > 6000 and got == ref
    assert all(s == batch for s in sizes[:-1]) and 0 < sizes[-1] <= batch
    with BagReader(own_bag) as r:  # the fast path really was taken, for every chunk
        wanted = {cid: 0 for cid, c in r.channels.items() if c.topic == "/imu/data_raw"}
        assert len(r.chunks) > 3
        assert all(chunk_columns(r, c, wanted) is not None for c in r.chunks)


@pytest.mark.parametrize("name", NAMES)
def test_foreign_files_same_messages_same_order(tmp_path: Path, name: str) -> None:
    corpus = make_corpus(tmp_path)
    ref, got, _ = _both(corpus[name].path, [IMU, TEMP], 100)
    assert got == ref
    if corpus[name].ros2:
        assert len(ref) > 100


def test_a_damaged_message_index_is_not_trusted(own_bag: Path, tmp_path: Path) -> None:
    bad = tmp_path / "bad.mcap"
    raw = bytearray(own_bag.read_bytes())
    with BagReader(own_bag) as r:
        chunk = r.chunks[1]
        cid = next(cid for cid, c in r.channels.items() if c.topic == "/imu/data_raw")
        at = chunk.index_offsets[cid]
    # the first entry's offset (after op, length, channel id, byte count and its log time)
    pos = at + 1 + 8 + 2 + 4 + 8
    raw[pos:pos + 8] = (int.from_bytes(raw[pos:pos + 8], "little") + 3).to_bytes(8, "little")
    bad.write_bytes(bytes(raw))
    with BagReader(bad) as r:
        assert chunk_columns(r, r.chunks[1], {cid: 0}) is None
    ref, got, _ = _both(bad, ["/imu/data_raw"], 500)
    assert got == ref and len(ref) > 5000
    assert np.all(np.diff([t for _, t, _ in got]) >= 0)


def test_channel_ids_above_255_take_the_index_path(tmp_path: Path) -> None:
    """A file with 300 channels (the IMU on channel 300, the temperature on 299): the index is
    used (the channel check reads both bytes of the id) and gives what messages() gives."""
    from foreign import stream
    from ins_calib.simbag import simulate
    from mcap.writer import Writer

    from ins_bag.schema import message_definition

    rec = simulate("static_level", 3.0, 300.0, seed=6)
    path = tmp_path / "many.mcap"
    with open(path, "wb") as fh:
        w = Writer(fh)
        w.start(profile="ros2", library="test")
        sid = w.register_schema("std_msgs/msg/String", "ros2msg", b"string data\n")
        for i in range(298):
            w.register_channel(f"/unused_{i}", "cdr", sid)
        chans = {}
        for topic, msgtype in ((TEMP, "sensor_msgs/msg/Temperature"),
                               (IMU, "sensor_msgs/msg/Imu")):
            s = w.register_schema(msgtype, "ros2msg", message_definition(msgtype).encode())
            chans[topic] = w.register_channel(topic, "cdr", s)
        assert chans[IMU] >= 256 and chans[TEMP] >= 256
        for seq, (topic, t, data) in enumerate(stream(rec)):
            w.add_message(chans[topic], log_time=t, data=data, publish_time=t, sequence=seq)
        w.finish()
    ref, got, _ = _both(path, [IMU, TEMP], 1000)
    assert got == ref and len(ref) > 900
    with BagReader(path) as r:
        assert chunk_columns(r, r.chunks[0], {chans[IMU]: 0, chans[TEMP]: 1}) \
            is not None


@pytest.mark.parametrize("back", [20, 5])
def test_an_index_entry_past_the_chunk_end_is_not_followed(own_bag: Path, tmp_path: Path,
                                                           back: int) -> None:
    """An entry that points into the last bytes of the chunk (too close to its end for a Message
    record's header) sends the chunk the ordinary way instead of reading past the records."""
    from mcap.records import Chunk
    from mcap.stream_reader import StreamReader

    with open(own_bag, "rb") as fh:
        sizes = [rec.uncompressed_size for rec in StreamReader(fh, emit_chunks=True).records
                 if isinstance(rec, Chunk)]
    raw = bytearray(own_bag.read_bytes())
    with BagReader(own_bag) as r:
        chunk = r.chunks[1]
        cid = next(cid for cid, c in r.channels.items() if c.topic == "/imu/data_raw")
        at = chunk.index_offsets[cid]
    pos = at + 1 + 8 + 2 + 4 + 8  # the first entry's offset field
    raw[pos:pos + 8] = (sizes[1] - back).to_bytes(8, "little")
    bad = tmp_path / "past.mcap"
    bad.write_bytes(bytes(raw))
    with BagReader(bad) as r:
        assert chunk_columns(r, r.chunks[1], {cid: 0}) is None
    ref, got, _ = _both(bad, ["/imu/data_raw"], 500)
    assert got == ref and len(ref) > 5000


def _damaged(own_bag: Path, tmp_path: Path, edit: str) -> tuple[Path, int]:
    """A copy of ``own_bag`` with chunk 1's index damaged (``edit``); the IMU channel id."""
    raw = bytearray(own_bag.read_bytes())
    with BagReader(own_bag) as r:
        chunk = r.chunks[1]
        ids = {c.topic: cid for cid, c in r.channels.items()}
        imu, temp = ids["/imu/data_raw"], ids["/imu/temperature"]
        at_imu, at_temp = chunk.index_offsets[imu], chunk.index_offsets[temp]
    if edit == "other_channel":  # the IMU's first entry points at a temperature record
        first_temp = at_temp + 15 + 8
        raw[at_imu + 23:at_imu + 31] = raw[first_temp:first_temp + 8]
    else:  # the IMU's MessageIndex record is not one
        raw[at_imu] = 0x05
    path = tmp_path / f"{edit}.mcap"
    path.write_bytes(bytes(raw))
    return path, imu


@pytest.mark.parametrize("edit", ["other_channel", "not_an_index_record"])
def test_an_index_that_does_not_match_its_records_is_not_trusted(
        own_bag: Path, tmp_path: Path, edit: str) -> None:
    bad, imu = _damaged(own_bag, tmp_path, edit)
    with BagReader(bad) as r:
        assert chunk_columns(r, r.chunks[1], {imu: 0}) is None
    ref, got, _ = _both(bad, ["/imu/data_raw", "/imu/temperature"], 500)
    assert got == ref and len(ref) > 5000


def test_a_topic_with_one_message_in_a_chunk(tmp_path: Path) -> None:
    """One message of a rare topic among the IMU stream: read alone and with the IMU."""
    from foreign import stream
    from mcap.writer import Writer

    from ins_bag.schema import message_definition

    rec = simulate("static_level", 2.0, 300.0, seed=7)
    msgs = stream(rec)
    path = tmp_path / "rare.mcap"
    with open(path, "wb") as fh:
        w = Writer(fh)
        w.start(profile="ros2", library="test")
        s = w.register_schema("sensor_msgs/msg/Imu", "ros2msg",
                              message_definition("sensor_msgs/msg/Imu").encode())
        imu = w.register_channel(IMU, "cdr", s)
        rare = w.register_channel("/rare", "cdr", s)
        for seq, (_, t, data) in enumerate(m for m in msgs if m[0] == IMU):
            w.add_message(imu, log_time=t, data=data, publish_time=t, sequence=seq)
            if seq == 100:
                w.add_message(rare, log_time=t + 1, data=data, publish_time=t, sequence=0)
        w.finish()
    for topics in (["/rare"], ["/rare", IMU]):
        ref, got, _ = _both(path, topics, 64)
        assert got == ref and any(t == "/rare" for t, _, _ in got), topics
    with BagReader(path) as r:
        assert chunk_columns(r, r.chunks[0], {rare: 0}) is not None


def test_an_index_entry_pointing_at_the_channels_own_record_is_not_trusted(
        tmp_path: Path) -> None:
    """An index entry that points at the Channel record of the same channel inside the chunk
    (its id sits where a Message record's channel id would): not a Message, read the ordinary
    way."""
    import struct

    from foreign import stream
    from mcap.writer import CompressionType, Writer

    from ins_bag.mcap_records import Op
    from ins_bag.schema import message_definition

    msgs = [m for m in stream(simulate("static_level", 1.0, 300.0, seed=3)) if m[0] == IMU]
    path = tmp_path / "chan.mcap"
    with open(path, "wb") as fh:
        w = Writer(fh, compression=CompressionType.NONE)
        w.start(profile="ros2", library="test")
        s = w.register_schema("sensor_msgs/msg/Imu", "ros2msg",
                              message_definition("sensor_msgs/msg/Imu").encode())
        cid = w.register_channel(IMU, "cdr", s)
        for seq, (_, t, data) in enumerate(msgs):
            w.add_message(cid, log_time=t, data=data, publish_time=t, sequence=seq)
        w.finish()
    raw = bytearray(path.read_bytes())
    with BagReader(path) as r:
        chunk = r.chunks[0]
        at = chunk.index_offsets[cid]
        assert chunk.compression in ("", None)
    # the chunk's records (uncompressed): find the Channel record of cid
    records_at = chunk.offset + 1 + 8 + 8 + 8 + 8 + 4 + 4 + 8  # op, len, times, sizes, crc
    assert raw[records_at - 12:records_at - 8] == b"\x00\x00\x00\x00"  # compression ""
    pos, found = records_at, None
    while found is None:
        op, length = raw[pos], struct.unpack_from("<Q", raw, pos + 1)[0]
        if op == Op.CHANNEL and struct.unpack_from("<H", raw, pos + 9)[0] == cid:
            found = pos - records_at
        pos += 9 + length
    raw[at + 23:at + 31] = found.to_bytes(8, "little")  # the first entry's offset
    bad = tmp_path / "chan_bad.mcap"
    bad.write_bytes(bytes(raw))
    with BagReader(bad) as r:
        assert chunk_columns(r, r.chunks[0], {cid: 0}) is None
    ref, got, _ = _both(bad, [IMU], 64)
    assert got == ref and len(ref) == len(msgs)
