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
