"""The recorder and the player on a live graph (multi-process, bounded in time).

A publisher in the test process sends sensor_msgs/Imu at 2 kHz (in 10 ms batches, stamps carry
the sequence number) plus Temperature at 100 Hz; ``ins record`` runs as a separate process."""

from __future__ import annotations

import itertools
import os
import signal
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from bagdata import imu, temperature
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from rosbags.highlevel import AnyReader
from sensor_msgs.msg import Imu, Temperature

from harness import ProcessManager, RosHarness
from ins_bag.info import bag_info, format_info
from ins_bag.reader import BagReader
from ins_bag.recover import recover

RATE_HZ = 2000
BATCH = 20  # messages per 10 ms tick


def _seq(m: Imu) -> int:
    t = m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec
    return (t - 1_700_000_000_000_000_000) // 500_000


class _Source:
    """Publishes IMU at 2 kHz and temperature at 100 Hz from the test process."""

    def __init__(self, ros: RosHarness) -> None:
        self.node = ros.node("bag_test_source")
        qos = QoSProfile(depth=4000, reliability=ReliabilityPolicy.RELIABLE)
        self.imu_pub = self.node.create_publisher(Imu, "/imu/data_raw", qos)
        self.temp_pub = self.node.create_publisher(Temperature, "/imu/temperature", qos)
        self.rng = np.random.default_rng(66)
        self.sent = 0
        self.ros = ros

    def connected(self) -> bool:
        return bool(self.imu_pub.get_subscription_count() and
                    self.temp_pub.get_subscription_count())

    def run(self, seconds: float, on_tick: Any = None) -> None:
        t0 = time.monotonic()
        tick = 0
        while time.monotonic() - t0 < seconds:
            target = t0 + tick * BATCH / RATE_HZ
            while time.monotonic() < target:
                self.ros.executor.spin_once(timeout_sec=0.0)
                time.sleep(0.0005)
            for _ in range(BATCH):
                self.imu_pub.publish(imu(self.sent, self.rng))
                if self.sent % 20 == 0:
                    self.temp_pub.publish(temperature(self.sent // 20))
                self.sent += 1
            tick += 1
            if on_tick is not None:
                on_tick()


def _start_recorder(procs: ProcessManager, out: Path, *extra: str) -> Any:
    return procs.start("ins_bringup", "ins", ["record", "-o", str(out), "/imu/data_raw",
                                              "/imu/temperature", *extra], name="recorder")


def _wait_connected(src: _Source, rec: Any, timeout_s: float = 15.0) -> None:
    ok = src.ros.spin_until(src.connected, timeout_s)
    assert ok, "recorder did not subscribe: " + rec.output()[-2000:]
    src.ros.spin_for(0.3)


@pytest.mark.integration
@pytest.mark.timeout(90)
def test_record_2khz_sigint_round_trip(procs: ProcessManager, ros: RosHarness,
                                       tmp_path: Path) -> None:
    out = tmp_path / "run.mcap"
    calib = tmp_path / "board.yaml"
    calib.write_text("adxl210:\n  gain: 2.2\n  fc_hz: 50\nchannels: [ax, ay, az]\n")
    rec = _start_recorder(procs, out, "--metadata", f"board={calib}")
    src = _Source(ros)
    _wait_connected(src, rec)
    src.run(3.0)
    ros.spin_for(0.5)
    assert procs.stop(rec) == 0, rec.output()[-2000:]  # SIGINT closes the file properly
    assert "wrote" in rec.log_path.read_text()

    with BagReader(out) as r:
        assert r.indexed and not r.problems
        counts = r.message_counts()
        assert counts["/imu/data_raw"] == src.sent, "messages were lost at 2 kHz"
        assert counts["/imu/temperature"] == (src.sent + 19) // 20
        board = r.metadata["board"][0]
        assert board["adxl210.gain"] == "2.2" and board["channels"] == "[ax, ay, az]"
        assert board["_yaml"] == calib.read_text()
        ours = [deserialize_message(m.data, Imu) for m in r.messages(["/imu/data_raw"])]
        stamps = [m.publish_time_ns for m in r.messages(["/imu/data_raw"])]
        qos = r.qos("/imu/data_raw")
    assert [_seq(m) for m in ours] == list(range(src.sent))
    assert stamps[5] == 1_700_000_000_000_000_000 + 5 * 500_000  # publish_time = header stamp
    # discovery carries reliability/durability/deadline..., not history/depth (as in rosbag2)
    assert len(qos) == 1 and qos[0].reliability == "reliable"
    assert qos[0].durability == "volatile"
    ref = [imu(i, np.random.default_rng(66)) for i in range(1)]
    assert ours[0] == ref[0]
    with AnyReader([out]) as ar:
        conns = [c for c in ar.connections if c.topic == "/imu/data_raw"]
        rb = [ar.deserialize(raw, c.msgtype) for c, _, raw in ar.messages(connections=conns)]
    assert len(rb) == src.sent
    assert all(a.linear_acceleration.z == b.linear_acceleration.z for a, b in zip(rb, ours,
                                                                                  strict=True))


@pytest.mark.integration
@pytest.mark.timeout(90)
def test_kill9_at_2khz_loses_at_most_about_one_second(procs: ProcessManager, ros: RosHarness,
                                                      tmp_path: Path) -> None:
    out = tmp_path / "killed.mcap"
    rec = _start_recorder(procs, out, "--flush-period", "0.5")
    src = _Source(ros)
    _wait_connected(src, rec)
    src.run(3.0)
    sent_at_kill = src.sent
    os.killpg(rec.pid, signal.SIGKILL)
    rec.popen.wait(timeout=10)

    info = bag_info(out)
    assert not info.closed_properly and not info.indexed
    assert "NOT CLOSED" in format_info(info)
    fixed = tmp_path / "fixed.mcap"
    report = recover(out, fixed)
    with BagReader(fixed) as r:
        assert r.indexed
        seqs = [_seq(deserialize_message(m.data, Imu)) for m in r.messages(["/imu/data_raw"])]
    assert report.messages >= len(seqs) > 0
    assert seqs == list(range(len(seqs))), "the recovered part has gaps"
    lost = sent_at_kill - len(seqs)
    assert lost <= 1.2 * RATE_HZ, f"lost {lost} messages ({lost / RATE_HZ:.2f} s)"


@pytest.mark.integration
@pytest.mark.timeout(90)
def test_play_timing_rate_topics_and_clock(procs: ProcessManager, ros: RosHarness,
                                           tmp_path: Path) -> None:
    from rclpy.serialization import serialize_message
    from rosgraph_msgs.msg import Clock

    from ins_bag.qos import OfferedQos
    from ins_bag.writer import BagWriter

    bag = tmp_path / "play.mcap"
    t0 = 1_700_000_000_000_000_000
    rng = np.random.default_rng(5)
    with BagWriter(bag, "zstd") as w:
        w.add_channel("/imu/data_raw", "sensor_msgs/msg/Imu", [OfferedQos(depth=1000)])
        w.add_channel("/imu/temperature", "sensor_msgs/msg/Temperature", [OfferedQos()])
        for i in range(600):  # 2 s at 300 Hz
            w.write("/imu/data_raw", serialize_message(imu(i, rng)), t0 + i * 3_333_333)
            if i % 30 == 0:
                w.write("/imu/temperature", serialize_message(temperature(i)), t0 + i * 3_333_333)
    node = ros.node("bag_test_sink")
    got: list[tuple[int, Imu]] = []
    temps: list[Temperature] = []
    clocks: list[int] = []
    qos = QoSProfile(depth=2000, reliability=ReliabilityPolicy.RELIABLE)
    node.create_subscription(Imu, "/imu/data_raw",
                             lambda m: got.append((time.monotonic_ns(), m)), qos)
    node.create_subscription(Temperature, "/imu/temperature", temps.append, qos)
    node.create_subscription(Clock, "/clock",
                             lambda m: clocks.append(m.clock.sec * 10**9 + m.clock.nanosec), qos)
    player = procs.start("ins_bringup", "ins", ["play", str(bag), "--rate", "2.0", "--clock",
                                                "--topics", "imu/data_raw", "--delay", "2.0"],
                         name="player")
    assert ros.spin_until(lambda: not player.running() and len(got) >= 600, 30.0), \
        player.output()[-2000:]
    ros.spin_for(0.3)
    assert player.popen.returncode == 0, player.output()[-2000:]
    assert len(got) == 600 and not temps  # topic selection
    # header stamps never rewritten: every message carries the stamp it was written with
    # (T0_NS + i·0.5 ms, unrelated to the log times t0 + i·3.33 ms and to the play time)
    sent = [imu(i, np.random.default_rng(5)).header.stamp for i in range(600)]
    assert [(m.header.stamp.sec, m.header.stamp.nanosec) for _, m in got] == \
        [(s.sec, s.nanosec) for s in sent]
    wall = np.array([t for t, _ in got], dtype=np.int64)
    span_s = (wall[-1] - wall[0]) / 1e9
    assert span_s == pytest.approx(599 * 3_333_333 / 1e9 / 2.0, rel=0.05)  # --rate 2
    assert clocks and clocks[0] >= t0 and max(clocks) <= t0 + 600 * 3_333_333
    assert all(b >= a for a, b in itertools.pairwise(clocks))
