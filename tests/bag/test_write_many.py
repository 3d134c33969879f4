"""BagWriter.write_many: the same file as ``write`` per message, read back by every reader
(ins_bag's BagReader closed, open and cut short; the mcap library's reader; rosbags AnyReader)."""

from __future__ import annotations

import struct
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from bagdata import T0_NS, fix, imu, odom, temperature
from mcap.reader import make_reader
from rclpy.serialization import deserialize_message, serialize_message
from rosbags.highlevel import AnyReader
from sensor_msgs.msg import Imu

from ins_bag.errors import BagWriteError
from ins_bag.reader import BagReader
from ins_bag.writer import BagWriter

TYPES = {
    "/imu/data_raw": "sensor_msgs/msg/Imu",
    "/imu/temperature": "sensor_msgs/msg/Temperature",
    "/gps/fix": "sensor_msgs/msg/NavSatFix",
    "/ins/odom": "nav_msgs/msg/Odometry",
    "/clock": "rosgraph_msgs/msg/Clock",  # no header: publish time as given (or log time)
}
Record = tuple[str, int, int | None, bytes]  # topic, log time, publish time given, data


def _records(n: int, seed: int) -> list[Record]:
    """A mixed stream: every topic, IMU frame ids of several lengths (messages of different
    sizes), a big-endian header, a header too short for a stamp, publish times given or not."""
    rng = np.random.default_rng(seed)
    out: list[Record] = []
    for i in range(n):
        lt = T0_NS + i * 500_000 + int(rng.integers(0, 200_000))
        m = imu(i, rng)
        m.header.frame_id = "imu_link" + "x" * int(rng.integers(0, 4))
        out.append(("/imu/data_raw", lt, None, serialize_message(m)))
        if i % 20 == 0:
            out.append(("/imu/temperature", lt + 1, lt - 5, serialize_message(temperature(i))))
        if i % 97 == 0:
            out.append(("/gps/fix", lt + 2, None, serialize_message(fix(i))))
            out.append(("/ins/odom", lt + 3, None, serialize_message(odom(i))))
        if i % 50 == 0:
            sec, nsec = divmod(lt - 7_000, 1_000_000_000)
            big = b"\x00\x00\x00\x00" + struct.pack(">iI", sec, nsec) + bytes(16)
            out.append(("/imu/temperature", lt + 4, None, big))
            out.append(("/imu/temperature", lt + 5, None, b"\x00\x01\x00\x00\x01"))
            out.append(("/clock", lt + 6, lt - 9 if i % 100 else None,
                        b"\x00\x01\x00\x00" + struct.pack("<iI", *divmod(lt, 1_000_000_000))))
    return out


def _open(path: Path, **kw: object) -> BagWriter:
    w = BagWriter(path, "zstd", chunk_size=6000, flush_period_s=1e9, fsync=False,
                  **kw)  # type: ignore[arg-type]
    for topic, msgtype in TYPES.items():
        w.add_channel(topic, msgtype)
    return w


def _write_one_by_one(path: Path, recs: list[Record]) -> None:
    with _open(path) as w:
        for topic, lt, pt, data in recs:
            w.write(topic, data, lt, pt)


def _batches(recs: list[Record], seed: int) -> list[list[Record]]:
    rng = np.random.default_rng(seed)
    out: list[list[Record]] = []
    i = 0
    while i < len(recs):
        k = int(rng.choice([1, 2, 7, 60, 400]))
        out.append(recs[i:i + k])
        i += k
    return out


def _write_many(w: BagWriter, batch: list[Record]) -> None:
    topics = [r[0] for r in batch]
    datas = [r[3] for r in batch]
    lts = [r[1] for r in batch]
    if len(set(topics)) == 1 and all(r[2] is None for r in batch):
        w.write_many(topics[0], datas, np.array(lts, dtype=np.int64))  # one topic, no pub
    else:
        # write() with publish None means "header stamp, else log time": give that explicitly
        pts = [r[1] if r[2] is None else r[2] for r in batch]
        w.write_many(topics, datas, lts, pts)


def _ours(path: Path) -> list[tuple[str, int, int, bytes]]:
    with BagReader(path) as r:
        return [(m.topic, m.log_time_ns, m.publish_time_ns, m.data) for m in r.messages()]


def _periodic(n: int) -> list[Record]:
    """Like ``ins replay``'s output: three topics in turn, each with one message size."""
    rng = np.random.default_rng(4)
    out: list[Record] = []
    for i in range(n):
        lt = T0_NS + i * 3_333_333
        out.append(("/ins/odom", lt, None, serialize_message(odom(i))))
        out.append(("/imu/data_raw", lt, None, serialize_message(imu(i, rng))))
        out.append(("/imu/temperature", lt, None, serialize_message(temperature(i))))
    return out


@pytest.mark.parametrize("batch", [1, 3, 100, 301, 2000])
def test_periodic_sizes_and_write_between_batches(tmp_path: Path, batch: int) -> None:
    recs = _periodic(700)[:-1]  # not a whole number of periods
    assert len({len(r[3]) for r in recs}) == 3
    a, b = tmp_path / "a" / "run.mcap", tmp_path / "b" / "run.mcap"
    a.parent.mkdir()
    b.parent.mkdir()
    _write_one_by_one(a, recs)
    with _open(b) as w:
        for k, i in enumerate(range(0, len(recs), batch)):
            part = recs[i:i + batch]
            if k % 3 == 2:  # write() in between: same chunk, same message index
                for topic, lt, pt, data in part:
                    w.write(topic, data, lt, pt)
            else:
                _write_many(w, part)
    assert a.read_bytes() == b.read_bytes()
    assert _ours(b) == _ours(a)


@pytest.fixture(scope="module")
def pair(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, list[Record]]:
    recs = _records(3000, seed=11)
    a = tmp_path_factory.mktemp("write") / "run.mcap"
    b = tmp_path_factory.mktemp("write_many") / "run.mcap"
    _write_one_by_one(a, recs)
    with _open(b) as w:
        for batch in _batches(recs, seed=12):
            _write_many(w, batch)
    return a, b, recs


def test_same_file_as_write(pair: tuple[Path, Path, list[Record]]) -> None:
    a, b, recs = pair
    # records, chunk boundaries, message indexes, statistics, summary: byte for byte
    assert a.read_bytes() == b.read_bytes()
    with BagReader(b) as r:
        assert r.indexed and r.closed_properly and not r.problems
        assert len(r.chunks) > 50  # chunk boundaries fell inside batches
        assert r.message_count == len(recs)
    got = _ours(b)
    assert [(t, lt, d) for t, lt, _, d in got] == [(t, lt, d) for t, lt, _, d in recs]
    # publish time: header stamp (either endianness), else the given time, else log time
    for (topic, lt, pt, data), (_, _, pub, _) in zip(recs, got, strict=True):
        if topic == "/clock" or len(data) < 12:
            assert pub == (lt if pt is None else pt)
        else:
            fmt = "<iI" if data[1] & 1 else ">iI"
            sec, nsec = struct.unpack_from(fmt, data, 4)
            assert pub == sec * 1_000_000_000 + nsec


def test_other_readers(pair: tuple[Path, Path, list[Record]]) -> None:
    _, b, recs = pair
    want = [(t, lt, d) for t, lt, _, d in recs]
    ours = _ours(b)
    with b.open("rb") as fh:
        mc = [(c.topic, m.log_time, m.publish_time, m.data)
              for _, c, m in make_reader(fh).iter_messages(log_time_order=False)]
    assert mc == ours
    with b.open("rb") as fh:  # through the message indexes, in log-time order
        timed = [(c.topic, m.log_time, m.data)
                 for _, c, m in make_reader(fh).iter_messages(log_time_order=True)]
    assert sorted(timed) == sorted(want)
    assert [x[1] for x in timed] == sorted(x[1] for x in want)
    with AnyReader([b]) as ar:
        assert ar.message_count == len(recs)
        rb = [(c.topic, t, bytes(raw)) for c, t, raw in ar.messages()]
        imus: list[Any] = [ar.deserialize(raw, c.msgtype) for c, _, raw in ar.messages(
            connections=[c for c in ar.connections if c.topic == "/imu/data_raw"])]
    assert sorted(rb) == sorted(want)
    ref = _imu_msgs(recs)
    assert [m.header.frame_id for m in imus] == [m.header.frame_id for m in ref]
    assert [m.angular_velocity.z for m in imus] == [m.angular_velocity.z for m in ref]


def _imu_msgs(recs: list[Record]) -> list[Imu]:
    return [deserialize_message(d, Imu) for t, _, _, d in recs if t == "/imu/data_raw"]


@pytest.mark.parametrize("cut", [0.25, 0.6, 0.93])
def test_cut_short(pair: tuple[Path, Path, list[Record]], tmp_path: Path, cut: float) -> None:
    a, b, _ = pair
    data = b.read_bytes()
    broken = tmp_path / "broken.mcap"
    broken.write_bytes(data[: int(len(data) * cut)])
    with BagReader(broken) as r:
        assert not r.indexed
        got = [(m.topic, m.log_time_ns, m.publish_time_ns, m.data) for m in r.messages()]
    assert got and got == _ours(a)[: len(got)]


def test_readable_while_open(tmp_path: Path) -> None:
    recs = _records(800, seed=3)
    path = tmp_path / "live.mcap"
    w = _open(path)
    half = len(recs) // 2
    _write_many(w, recs[:half])
    w.flush()
    with BagReader(path) as r:  # as a SIGKILL would leave it
        assert not r.indexed and r.message_count == half
        assert [m.data for m in r.messages()] == [d for *_, d in recs[:half]]
    _write_many(w, recs[half:])
    w.close()
    with BagReader(path) as r:
        assert r.indexed and r.message_count == len(recs)
        assert r.message_counts() == w.topic_counts()


def test_time_flush_and_split_and_errors(tmp_path: Path) -> None:
    recs = [r for r in _records(600, seed=5) if r[0] == "/imu/data_raw"]
    w = BagWriter(tmp_path / "t.mcap", "none", flush_period_s=1e-9, fsync=False)
    w.add_channel("/imu/data_raw", TYPES["/imu/data_raw"])
    w.write_many("/imu/data_raw", [r[3] for r in recs], [r[1] for r in recs])
    with BagReader(tmp_path / "t.mcap") as r:  # flushed by the flush period after the batch
        assert r.message_count == len(recs)
    with pytest.raises(BagWriteError, match="not declared"):
        w.write_many("/nope", [recs[0][3]], [1])
    with pytest.raises(BagWriteError, match="differ in length"):
        w.write_many("/imu/data_raw", [recs[0][3]], [1, 2])
    w.write_many("/imu/data_raw", [], [])
    w.close()
    # splitting: each message as write() would, splits inside the batch
    with BagWriter(tmp_path / "s.mcap", "zstd", split_duration_s=0.1, fsync=False) as s:
        s.add_channel("/imu/data_raw", TYPES["/imu/data_raw"])
        s.write_many("/imu/data_raw", [r[3] for r in recs], [r[1] for r in recs])
    parts = s.paths
    assert len(parts) >= 3
    got = [d for p in parts for _, _, _, d in _ours(p)]
    assert got == [r[3] for r in recs]


def test_sequences_as_write_gives_them(tmp_path: Path) -> None:
    """Sequence numbers given to write_many land in the Message records as ``write`` puts
    them: modulo 2³² (the field is a uint32), read back by the mcap library."""
    seqs = [0, 1, 5, 77, 2**32 + 7, 2**31 + 3, -1]
    data = serialize_message(temperature(1))
    files = {}
    for how in ("write", "write_many"):
        (tmp_path / how).mkdir()
        path = files[how] = tmp_path / how / "run.mcap"  # the name is in the metadata
        with BagWriter(path, "zstd") as w:
            w.add_channel("/imu/temperature", "sensor_msgs/msg/Temperature")
            times = [T0_NS + 1000 * i for i in range(len(seqs))]
            if how == "write":
                for t, q in zip(times, seqs, strict=True):
                    w.write("/imu/temperature", data, t, sequence=q)
            else:
                w.write_many("/imu/temperature", [data] * len(seqs), np.array(times),
                             sequences=np.array(seqs, dtype=np.int64))
    for path in files.values():
        with path.open("rb") as fh:
            got = [m.sequence for _, _, m in make_reader(fh).iter_messages()]
        assert got == [q % 2**32 for q in seqs]
    assert files["write"].read_bytes() == files["write_many"].read_bytes()


def test_a_zero_header_stamp_is_a_publish_time_of_zero(tmp_path: Path) -> None:
    """An unset stamp (0 s, 0 ns: a static transform, a node that never stamps) is a valid
    publish time of 0, from write_many as from write."""
    m = temperature(0)
    m.header.stamp.sec, m.header.stamp.nanosec = 0, 0
    data = serialize_message(m)
    files = {}
    for how in ("write", "write_many"):
        (tmp_path / how).mkdir()
        path = files[how] = tmp_path / how / "run.mcap"
        with BagWriter(path, "zstd") as w:
            w.add_channel("/imu/temperature", "sensor_msgs/msg/Temperature")
            if how == "write":
                w.write("/imu/temperature", data, T0_NS)
            else:
                w.write_many("/imu/temperature", [data], np.array([T0_NS]))
    for path in files.values():
        with path.open("rb") as fh:
            assert [m.publish_time for _, _, m in make_reader(fh).iter_messages()] == [0]
    assert files["write"].read_bytes() == files["write_many"].read_bytes()
