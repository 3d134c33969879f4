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

    def all_acked(self, timeout_s: float) -> bool:
        """Whether the subscribers acknowledged everything sent (within ``timeout_s``)."""
        from rclpy.duration import Duration

        end = time.monotonic() + timeout_s
        pubs = [self.imu_pub, self.temp_pub]
        while pubs and time.monotonic() < end:
            self.ros.executor.spin_once(timeout_sec=0.0)
            pubs = [p for p in pubs if not p.wait_for_all_acked(Duration(seconds=0.1))]
        return not pubs

    def connected(self) -> bool:
        return bool(self.imu_pub.get_subscription_count() and
                    self.temp_pub.get_subscription_count())

    def run(self, seconds: float, on_tick: Any = None, until: Any = None) -> None:
        t0 = time.monotonic()
        tick = 0
        while time.monotonic() - t0 < seconds and not (until is not None and until()):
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


def _wait_connected(src: _Source, rec: Any, timeout_s: float = 30.0) -> None:
    ok = src.ros.spin_until(src.connected, timeout_s)
    assert ok, "recorder did not subscribe: " + rec.output()[-2000:]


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
    # every message is in the recorder's queue (acknowledged) before the SIGINT, however
    # loaded the machine: what it has then, it must write
    assert src.all_acked(30.0), rec.output()[-2000:]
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
@pytest.mark.timeout(120)
def test_kill9_at_2khz_loses_at_most_the_flush_period(procs: ProcessManager, ros: RosHarness,
                                                      tmp_path: Path) -> None:
    """SIGKILL while recording at 2 kHz: what the recorder had received more than about one
    ``--flush-period`` before the kill is in the file. Chunks of 20 MB (10 s of this stream)
    would keep everything in memory: only the flush period bounds the loss. The loss is counted
    against what the recorder said it had received (its /diagnostics every 0.1 s), not against
    what was sent, so a recorder that lags behind on a loaded machine does not count."""
    from diagnostic_msgs.msg import DiagnosticArray

    out = tmp_path / "killed.mcap"
    flush_s = 0.5
    rec = _start_recorder(procs, out, "--flush-period", str(flush_s), "--chunk-size",
                          "20000000", "--diagnostics-period", "0.1", "--no-node-parameters")
    src = _Source(ros)
    reports: list[int] = []
    src.node.create_subscription(
        DiagnosticArray, "/diagnostics",
        lambda m: reports.extend(int(kv.value) for st in m.status
                                 if st.name.startswith("ins_recorder")
                                 for kv in st.values if kv.key == "/imu/data_raw received"),
        QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE))
    _wait_connected(src, rec)
    killed: list[int] = []  # what the recorder had received by its last report before the kill
    seen = [0]

    def kill_on_a_fresh_report() -> None:
        fresh = len(reports) > seen[0]
        seen[0] = len(reports)
        if not killed and fresh and src.sent >= 2 * RATE_HZ and reports[-1] > RATE_HZ:
            killed.append(reports[-1])
            os.killpg(rec.pid, signal.SIGKILL)

    src.run(60.0, on_tick=lambda: kill_on_a_fresh_report() if not killed else None,
            until=lambda: bool(killed))
    assert killed, "the recorder never reported what it received: " + rec.output()[-2000:]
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
    lost = killed[0] - len(seqs)
    # one flush period plus the 0.1 s write tick, and 0.4 s for a loaded machine's timers
    assert lost <= (flush_s + 0.5) * RATE_HZ, f"lost {lost} messages ({lost / RATE_HZ:.2f} s)"


@pytest.mark.integration
@pytest.mark.timeout(150)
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
    # the player's own send times (DDS source timestamps), not when this process got to them
    node.create_subscription(Imu, "/imu/data_raw",
                             lambda m, info: got.append((info["source_timestamp"], m)), qos)
    node.create_subscription(Temperature, "/imu/temperature", temps.append, qos)
    node.create_subscription(Clock, "/clock",
                             lambda m: clocks.append(m.clock.sec * 10**9 + m.clock.nanosec), qos)
    player = procs.start("ins_bringup", "ins", ["play", str(bag), "--rate", "2.0", "--clock",
                                                "--topics", "imu/data_raw", "--delay", "0",
                                                "--wait-for-subscribers", "60"],
                         name="player")
    assert ros.spin_until(lambda: not player.running() and len(got) >= 600, 90.0), \
        player.output()[-2000:]
    assert player.popen.returncode == 0, player.output()[-2000:]
    assert len(got) == 600 and not temps  # topic selection
    # header stamps never rewritten: every message carries the stamp it was written with
    # (T0_NS + i·0.5 ms, unrelated to the log times t0 + i·3.33 ms and to the play time)
    sent = [imu(i, np.random.default_rng(5)).header.stamp for i in range(600)]
    assert [(m.header.stamp.sec, m.header.stamp.nanosec) for _, m in got] == \
        [(s.sec, s.nanosec) for s in sent]
    wall = np.array([t for t, _ in got], dtype=np.int64)
    span_s = (wall[-1] - wall[0]) / 1e9
    # --rate 2: 1 s for the bag's 2 s (rate 1 would take 2 s, rate 4 0.5 s); how exactly the
    # player keeps time is a benchmark (bench/bench_bag.py, playback timing error)
    assert span_s == pytest.approx(599 * 3_333_333 / 1e9 / 2.0, rel=0.25)
    assert clocks and clocks[0] >= t0 and max(clocks) <= t0 + 600 * 3_333_333
    assert all(b >= a for a, b in itertools.pairwise(clocks))
