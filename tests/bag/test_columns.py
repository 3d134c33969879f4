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
    with BagReader(own_bag) as r:  # the fast path really was taken for these chunks
        wanted = {cid: 0 for cid, c in r.channels.items() if c.topic == "/imu/data_raw"}
        assert chunk_columns(r, r.chunks[0], wanted, 0, 2**64) is not None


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
        assert chunk_columns(r, r.chunks[1], {cid: 0}, 0, 2**64) is None
    ref, got, _ = _both(bad, ["/imu/data_raw"], 500)
    assert got == ref and len(ref) > 5000
    assert np.all(np.diff([t for _, t, _ in got]) >= 0)
