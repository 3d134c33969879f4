"""``BagWriter.maybe_flush`` by its contract: it flushes (and says so) only when there is
something unwritten and the flush period has passed since the last flush; and what it flushed
is on the disk (a reader of the unfinished file, recovered, sees it)."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
from bagdata import imu
from rclpy.serialization import serialize_message

from ins_bag.qos import OfferedQos
from ins_bag.reader import BagReader
from ins_bag.recover import recover
from ins_bag.writer import BagWriter


def test_maybe_flush_only_when_dirty_and_due(tmp_path: Path) -> None:
    path = tmp_path / "f.mcap"
    w = BagWriter(path, "none", flush_period_s=10.0, chunk_size=64 * 1024 * 1024, fsync=False)
    try:
        t = time.monotonic()
        assert w.maybe_flush(t + 100.0) is False  # nothing written yet
        w.add_channel("/imu/data_raw", "sensor_msgs/msg/Imu", [OfferedQos()])
        rng = np.random.default_rng(1)
        for i in range(5):
            w.write("/imu/data_raw", serialize_message(imu(i, rng)), 1_000 + i)
        assert w.maybe_flush(time.monotonic() + 1.0) is False  # not due (period 10 s)
        assert w.maybe_flush(time.monotonic() + 11.0) is True  # due and dirty: flushed
        assert w.maybe_flush(time.monotonic() + 100.0) is False  # nothing new since
        recover(path, tmp_path / "r.mcap")  # the unfinished file holds the five messages
        with BagReader(tmp_path / "r.mcap") as r:
            assert r.message_counts() == {"/imu/data_raw": 5}
    finally:
        w.close()
    assert w.maybe_flush(time.monotonic() + 100.0) is False  # closed


def _imus(n: int) -> list[bytes]:
    rng = np.random.default_rng(2)
    return [serialize_message(imu(i, rng)) for i in range(n)]


def test_defaults_flush_period_and_chunk_size(tmp_path: Path) -> None:
    """The documented defaults: flush every 0.5 s, chunks of 256 KiB (uncompressed)."""
    path = tmp_path / "d.mcap"
    w = BagWriter(path, "none", fsync=False)
    w.add_channel("/imu/data_raw", "sensor_msgs/msg/Imu", [OfferedQos()])
    datas = _imus(2000)  # about 650 kB
    w.write("/imu/data_raw", datas[0], 1)
    w.flush()  # (a first message of a topic may be flushed at once; start from a flush)
    t = time.monotonic()
    w.write("/imu/data_raw", datas[1], 2)
    assert w.maybe_flush(t + 0.45) is False and w.maybe_flush(t + 0.55) is True
    for i, d in enumerate(datas[2:], start=3):
        w.write("/imu/data_raw", d, i)
    w.close()
    with BagReader(path) as r:
        sizes = [c.length for c in r.chunks]  # no compression: about the chunk size
    total = sum(len(d) for d in datas)
    assert 2 <= len(sizes) <= total // (256 * 1024) + 3  # two flushed, then 256 KiB chunks
    assert max(sizes) >= 200 * 1024


def test_write_many_splits_like_write(tmp_path: Path) -> None:
    datas = _imus(1200)
    times = [1_000_000 * (i + 1) for i in range(len(datas))]
    counts = []
    for name, bulk in (("one", False), ("many", True)):
        w = BagWriter(tmp_path / f"{name}.mcap", "none", fsync=False, split_size_bytes=150_000)
        w.add_channel("/imu/data_raw", "sensor_msgs/msg/Imu", [OfferedQos()])
        if bulk:
            w.write_many(["/imu/data_raw"] * len(datas), datas, times)
        else:
            for d, t in zip(datas, times, strict=True):
                w.write("/imu/data_raw", d, t)
        w.close()
        per_file = []
        for p in w.paths:
            with BagReader(p) as r:
                per_file.append(r.message_count)
        counts.append(per_file)
    assert counts[0] == counts[1] and len(counts[0]) >= 2 and sum(counts[0]) == len(datas)


def test_write_many_clamps_negative_log_times_to_zero(tmp_path: Path) -> None:
    path = tmp_path / "z.mcap"
    w = BagWriter(path, "none", fsync=False)
    w.add_channel("/imu/data_raw", "sensor_msgs/msg/Imu", [OfferedQos()])
    w.write_many(["/imu/data_raw"] * 3, _imus(3), [-5, 0, 7])
    w.close()
    with BagReader(path) as r:
        assert [m.log_time_ns for m in r.messages()] == [0, 0, 7]
