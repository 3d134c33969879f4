"""Bag benchmarks: record throughput without loss, playback timing error, file size per hour.

Run: ``source scripts/env.sh && python bench/run.py -k 'bag.*'`` (needs the built workspace:
the recorder and the player run as separate ``ins`` processes, like in the demo).
"""

from __future__ import annotations

import os
import random
import subprocess
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("ROS_DOMAIN_ID", str(random.SystemRandom().randint(1, 101)))

from benchcase import Figure, case
from harness import ProcessManager, RosHarness, repo_root

T0_NS = 1_700_000_000_000_000_000
ACC_LSB = 9.80665 * 5.55e-3  # ADXL210 through the 12-bit ADC (DESIGN.md §3)
GYRO_LSB = np.deg2rad(0.18)


def _imu(i: int, rng: np.random.Generator, dt_ns: int) -> object:
    from sensor_msgs.msg import Imu

    m = Imu()
    m.header.stamp.sec, m.header.stamp.nanosec = divmod(T0_NS + i * dt_ns, 1_000_000_000)
    m.header.frame_id = "imu_link"
    a = np.round(rng.normal([0.0, 0.0, 9.81], 0.04) / ACC_LSB) * ACC_LSB
    w = np.round(rng.normal(0.0, 0.002, 3) / GYRO_LSB) * GYRO_LSB
    m.linear_acceleration.x, m.linear_acceleration.y, m.linear_acceleration.z = map(float, a)
    m.angular_velocity.x, m.angular_velocity.y, m.angular_velocity.z = map(float, w)
    m.orientation_covariance[0] = -1.0
    m.linear_acceleration_covariance[0] = m.linear_acceleration_covariance[4] = 1.9e-3
    m.angular_velocity_covariance[0] = m.angular_velocity_covariance[4] = 1e-5
    return m


def _record_at(rate_hz: int, seconds: float, compression: str, tmp: Path) -> tuple[int, int]:
    """(sent, recorded) for IMU published at ``rate_hz`` to an ``ins record`` process."""
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import Imu

    from ins_bag.reader import BagReader

    out = tmp / f"rec_{rate_hz}_{compression}.mcap"
    procs = ProcessManager(repo_root() / "ros2_ws" / "install", tmp / "logs")
    ros = RosHarness()
    try:
        rec = procs.start("ins_bringup", "ins", ["record", "-o", str(out), "/imu/data_raw",
                                                 "--compression", compression])
        node = ros.node("bench_source")
        pub = node.create_publisher(Imu, "/imu/data_raw",
                                    QoSProfile(depth=20000, reliability=ReliabilityPolicy.RELIABLE))
        if not ros.spin_until(lambda: pub.get_subscription_count() > 0, 20.0):
            raise RuntimeError("recorder did not subscribe: " + rec.output()[-500:])
        ros.spin_for(0.3)
        rng = np.random.default_rng(1)
        msgs = [_imu(i, rng, 500_000) for i in range(2000)]
        batch = max(1, rate_hz // 200)
        sent = 0
        t0 = time.monotonic()
        while time.monotonic() - t0 < seconds:
            target = t0 + sent / rate_hz
            while time.monotonic() < target:
                time.sleep(0.0002)
            for _ in range(batch):
                pub.publish(msgs[sent % len(msgs)])
                sent += 1
        ros.spin_for(1.0)
        procs.stop(rec)
        with BagReader(out) as r:
            return sent, r.message_count
    finally:
        procs.stop_all()
        ros.close()


@case("bag.record_throughput")
def record_throughput() -> Iterator[Figure]:
    """Highest IMU rate recorded by `ins record` with no loss (zstd; baseline: no compression)."""
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        best: dict[str, float] = {}
        for compression in ("none", "zstd"):
            best[compression] = 0.0
            for rate in (2000, 5000, 8000, 12000):
                sent, got = _record_at(rate, 4.0, compression, tmp)
                print(f"[bench] record {compression} {rate} msg/s: sent {sent} recorded {got}")
                if got != sent:
                    break
                best[compression] = float(rate)
    yield Figure("no-loss rate (zstd)", best["zstd"], "msg/s", baseline=best["none"],
                 baseline_name="compression none", goal=">= 5000")


@case("bag.playback_timing")
def playback_timing() -> Iterator[Figure]:
    """`ins play` spacing error against the recorded spacing (300 Hz IMU, 5 s)."""
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import Imu

    from ins_bag.writer import BagWriter

    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        bag = tmp / "play.mcap"
        rng = np.random.default_rng(2)
        dt_ns = 3_333_333
        n = 1500
        jitter = rng.integers(0, 200_000, n)  # receive-time jitter as a recording has it
        log_times = [T0_NS + i * dt_ns + int(jitter[i]) for i in range(n)]
        with BagWriter(bag, "zstd") as w:
            w.add_channel("/imu/data_raw", "sensor_msgs/msg/Imu")
            for i in range(n):
                w.write("/imu/data_raw", serialize_message(_imu(i, rng, dt_ns)), log_times[i])
        procs = ProcessManager(repo_root() / "ros2_ws" / "install", tmp / "logs")
        ros = RosHarness()
        try:
            arrivals: list[int] = []
            node = ros.node("bench_sink")
            node.create_subscription(Imu, "/imu/data_raw",
                                     lambda _m: arrivals.append(time.monotonic_ns()),
                                     QoSProfile(depth=5000,
                                                reliability=ReliabilityPolicy.RELIABLE))
            player = procs.start("ins_bringup", "ins", ["play", str(bag), "--delay", "2.0"])
            ros.spin_until(lambda: len(arrivals) >= n or not player.running(), 40.0,
                           step_s=0.0)
            ros.spin_for(0.3)
            procs.stop(player)
        finally:
            procs.stop_all()
            ros.close()
        if len(arrivals) != n:
            raise RuntimeError(f"received {len(arrivals)} of {n} messages")
        rel_wall = np.array(arrivals, dtype=np.int64) - arrivals[0]
        rel_bag = np.array(log_times, dtype=np.int64) - log_times[0]
        err = rel_wall - rel_bag
        err = np.abs(err - np.median(err)) / 1e6
    yield Figure("timing error p50", float(np.percentile(err, 50)), "ms", goal="< 0.5")
    yield Figure("timing error p99", float(np.percentile(err, 99)), "ms", goal="< 2")


@case("bag.size_per_hour")
def size_per_hour() -> Iterator[Figure]:
    """File size per hour of 300 Hz imu/data_raw + 10 Hz imu/temperature (60 s, scaled x60)."""
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import Temperature

    from ins_bag.writer import BagWriter

    rng = np.random.default_rng(3)
    seconds, rate = 60, 300
    dt_ns = 1_000_000_000 // rate
    imus = [serialize_message(_imu(i, rng, dt_ns)) for i in range(seconds * rate)]
    temps = []
    for i in range(seconds * 10):
        t = Temperature()
        t.header.stamp.sec, t.header.stamp.nanosec = divmod(T0_NS + i * 100_000_000, 10**9)
        t.temperature, t.variance = round(25.0 + 0.08 * rng.integers(0, 3), 2), 0.0064
        temps.append(serialize_message(t))
    sizes: dict[str, float] = {}
    write_s: dict[str, float] = {}
    with tempfile.TemporaryDirectory() as d:
        for comp in ("none", "lz4", "zstd"):
            path = Path(d) / f"{comp}.mcap"
            t0 = time.perf_counter()
            with BagWriter(path, comp, fsync=False) as w:
                w.add_channel("/imu/data_raw", "sensor_msgs/msg/Imu")
                w.add_channel("/imu/temperature", "sensor_msgs/msg/Temperature")
                for i, data in enumerate(imus):
                    w.write("/imu/data_raw", data, T0_NS + i * dt_ns + 100_000)
                    if i % 30 == 0:
                        w.write("/imu/temperature", temps[i // 30], T0_NS + i * dt_ns + 150_000)
            write_s[comp] = time.perf_counter() - t0
            sizes[comp] = path.stat().st_size * 3600 / seconds / 1e6
    for comp in ("none", "lz4", "zstd"):
        yield Figure(f"size per hour ({comp})", sizes[comp], "MB/h", baseline=sizes["none"],
                     baseline_name="none")
    yield Figure("writer throughput (zstd, in-process)", len(imus) * 1.0333 / write_s["zstd"],
                 "msg/s", baseline=len(imus) * 1.0333 / write_s["none"], baseline_name="none")


def _writer_before() -> type:
    """``BagWriter`` as it was before the own MCAP record layer (issue 10 item 5: it drove the
    mcap package's Writer, ``write_many`` through its name-mangled private attributes), loaded
    from git history so that both run in the same invocation."""
    import sys
    import types

    rev = os.environ.get("INS_BENCH_WRITER_BEFORE", "f71ac63^")
    src = subprocess.run(["git", "-C", str(repo_root()), "show",
                          f"{rev}:src/ins_bag/ins_bag/writer.py"],
                         check=True, capture_output=True, text=True).stdout
    mod = types.ModuleType("ins_bag_writer_before")
    sys.modules[mod.__name__] = mod
    exec(compile(src, f"writer.py@{rev}", "exec"), mod.__dict__)
    cls: type = mod.BagWriter
    return cls


@case("bag.writer_before_after")
def writer_before_after() -> Iterator[Figure]:
    """BagWriter with the own MCAP layer vs the mcap-package writer it replaced (same run): the
    three navigation outputs (odom, imu, attitude) of 20 000 samples, write_many in batches of
    300 samples and write per message; zstd; best of 3 rounds, alternating."""
    from ins_bag.writer import BagWriter
    from ins_common.cdr import Encoder, imu_layout, odometry_layout, vector3_stamped_layout

    old_cls = _writer_before()
    rng = np.random.default_rng(4)
    n = 20_000
    t = T0_NS + np.arange(n, dtype=np.int64) * 3_333_333
    odom = Encoder(odometry_layout("odom", "base_link")).encode(
        t, {"position": rng.normal(size=(n, 3)), "pose_covariance": rng.normal(size=(n, 36))})
    imu = Encoder(imu_layout("imu_link")).encode(t, {"angular_velocity": rng.normal(size=(n, 3))})
    att = Encoder(vector3_stamped_layout("odom")).encode(t, {"vector": rng.normal(size=(n, 3))})
    topics = ["/ins/odom", "/imu/data", "/ins/attitude"] * n
    datas = [d for trio in zip(odom, imu, att, strict=True) for d in trio]
    logs = np.repeat(t + 500_000, 3)
    types = {"/ins/odom": "nav_msgs/msg/Odometry", "/imu/data": "sensor_msgs/msg/Imu",
             "/ins/attitude": "geometry_msgs/msg/Vector3Stamped"}

    def run(cls: type, many: bool, path: Path) -> float:
        t0 = time.perf_counter()
        with cls(path, "zstd", fsync=False, overwrite=True) as w:
            for topic, typ in types.items():
                w.add_channel(topic, typ)
            if many:
                step = 900
                for i in range(0, len(datas), step):
                    w.write_many(topics[i:i + step], datas[i:i + step], logs[i:i + step])
            else:
                for i, d in enumerate(datas):
                    w.write(topics[i], d, int(logs[i]))
        return len(datas) / (time.perf_counter() - t0)

    best: dict[tuple[str, bool], float] = {}
    sizes: dict[str, int] = {}
    with tempfile.TemporaryDirectory() as d:
        for _ in range(3):
            for name, cls in (("before", old_cls), ("after", BagWriter)):
                for many in (True, False):
                    path = Path(d) / f"{name}_{many}.mcap"
                    rate = run(cls, many, path)
                    best[(name, many)] = max(best.get((name, many), 0.0), rate)
                    sizes[name] = path.stat().st_size
    yield Figure("write_many (batches of 900 messages)", best[("after", True)], "msg/s",
                 baseline=best[("before", True)], baseline_name="mcap-package writer, before")
    yield Figure("write per message", best[("after", False)], "msg/s",
                 baseline=best[("before", False)], baseline_name="mcap-package writer, before")
    yield Figure("file size", sizes["after"] / 1e6, "MB", baseline=sizes["before"] / 1e6,
                 baseline_name="mcap-package writer, before")


if __name__ == "__main__":  # pragma: no cover
    subprocess.run(["python", str(Path(__file__).parent / "run.py"), "-k", "bag.*"], check=False)
