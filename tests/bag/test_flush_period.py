"""``ins record --flush-period`` end to end: with a chunk size far above what the run writes
(64 MiB, about 100 s of this stream), only the flush period gets data to the disk, so a
recorder killed with SIGKILL loses about one flush period (plus what was still on its way to
it), not everything — the chunk size cannot be what bounds the loss here.

A publisher in this process sends sensor_msgs/Imu at 2 kHz (stamps carry the sequence number)
for 3 s; the recorder is killed right after the last one. The recovered bag must hold a
gapless prefix of the stream missing at most 0.3 s (the flush period) + 0.1 s (the recorder's
write tick) + 1 s of delivery margin for a loaded machine: 2 800 of 6 000 messages. Ignoring
the flush period loses all 6 000."""

from __future__ import annotations

import os
import signal
import time
from pathlib import Path

import numpy as np
import pytest
from bagdata import imu
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message

from harness import ProcessManager, RosHarness
from ins_bag.info import bag_info
from ins_bag.reader import BagReader
from ins_bag.recover import recover

RATE_HZ = 2000
BATCH = 20  # messages per 10 ms
FLUSH_S = 0.3
CHUNK = 64 * 1024 * 1024
T0_NS = 1_700_000_000_000_000_000


def _seq(m: object) -> int:
    st = m.header.stamp  # type: ignore[attr-defined]
    return int((st.sec * 1_000_000_000 + st.nanosec - T0_NS) // 500_000)


@pytest.mark.integration
@pytest.mark.timeout(90)
def test_kill9_loses_about_a_flush_period_with_a_huge_chunk_size(
        procs: ProcessManager, ros: RosHarness, tmp_path: Path) -> None:
    from sensor_msgs.msg import Imu

    out = tmp_path / "killed.mcap"
    rec = procs.start("ins_bringup", "ins", [
        "record", "-o", str(out), "/imu/data_raw", "--chunk-size", str(CHUNK),
        "--flush-period", str(FLUSH_S)], name="recorder")
    node = ros.node("flush_source")
    pub = node.create_publisher(Imu, "/imu/data_raw",
                                QoSProfile(depth=4000, reliability=ReliabilityPolicy.RELIABLE))
    assert ros.spin_until(lambda: pub.get_subscription_count() > 0, 20.0), rec.output()[-2000:]
    ros.spin_for(0.3)
    rng = np.random.default_rng(8)
    sent = 0
    t0 = time.monotonic()
    tick = 0
    while time.monotonic() - t0 < 3.0:  # the publisher's own pacing (2 kHz in 10 ms batches)
        target = t0 + tick * BATCH / RATE_HZ
        while time.monotonic() < target:
            ros.executor.spin_once(timeout_sec=0.0)
            time.sleep(0.0005)
        for _ in range(BATCH):
            pub.publish(imu(sent, rng))
            sent += 1
        tick += 1
    os.killpg(rec.pid, signal.SIGKILL)
    rec.popen.wait(timeout=10)

    assert not bag_info(out).closed_properly
    fixed = tmp_path / "fixed.mcap"
    recover(out, fixed)
    with BagReader(fixed) as r:
        seqs = [_seq(deserialize_message(m.data, Imu)) for m in r.messages(["/imu/data_raw"])]
    assert seqs == list(range(len(seqs))), "the recovered part has gaps"
    lost = sent - len(seqs)
    bound = round((FLUSH_S + 0.1 + 1.0) * RATE_HZ)
    assert len(seqs) > 0 and lost <= bound, \
        f"lost {lost} of {sent} messages ({lost / RATE_HZ:.2f} s; flush period {FLUSH_S} s)"
