"""Navigation benchmarks (issue 4): per-sample cost of the core, ``ins replay`` throughput,
live latency of ``strapdown_node``, and the static drift table on the simulated board.

Run: ``source scripts/env.sh && python bench/run.py -k 'nav_*'``.
"""

from __future__ import annotations

import math
import os
import random
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from benchcase import Figure, case

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "tests" / "nav"))

import navdata  # noqa: E402


def _sim_static(seconds: float, rate_hz: float = 300.0, seed: int = 0) -> navdata.ImuData:
    return navdata.sim_board_imu("gyrating", seconds, rate_hz=rate_hz, seed=seed, rest_s=6.0)


@case("nav_core_per_sample")
def core_per_sample() -> list[Figure]:
    """Per-sample cost of the core in streaming mode vs the ahrs package's Mahony update."""
    from ahrs.filters import Mahony

    from ins_nav_core.core import NavCore

    d = _sim_static(60.0)
    a, w, t = d.accel.tolist(), d.rate.tolist(), d.t_ns.tolist()
    n = len(t)
    figs: list[Figure] = []
    # Baseline: ahrs Mahony (attitude only; no velocity/position) on the same samples.
    mahony = Mahony(frequency=300.0)
    q = np.array([1.0, 0.0, 0.0, 0.0])
    acc, gyr = d.accel, d.rate
    t0 = time.perf_counter()
    for i in range(n):
        q = mahony.updateIMU(q, gyr[i], acc[i])
    base_us = (time.perf_counter() - t0) / n * 1e6
    for mech in ("euler", "quaternion"):
        core = NavCore(navdata.make_config(mechanisation=mech), navdata.compensation())
        temp = d.temp_c.tolist() if d.temp_c is not None else [25.0] * n
        t0 = time.perf_counter()
        for i in range(n):
            if i % 30 == 0:
                core.add_temperature(t[i], temp[i])
            ai, wi = a[i], w[i]
            core.add_imu(t[i], ai[0], ai[1], ai[2], wi[0], wi[1], wi[2])
        us = (time.perf_counter() - t0) / n * 1e6
        figs.append(Figure(f"core {mech} + righting + compensation", us, "us/sample",
                           baseline=base_us, baseline_name="ahrs Mahony.updateIMU",
                           goal="<= 10"))
    return figs


def _write_input_bag(path: Path, d: navdata.ImuData) -> int:
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import Imu, Temperature

    from ins_bag.writer import BagWriter
    from ins_common.ros.stamps import ns_to_stamp

    n = 0
    assert d.temp_c is not None
    with BagWriter(path, compression="zstd", fsync=False) as bag:
        bag.add_channel("/imu/data_raw", "sensor_msgs/msg/Imu")
        bag.add_channel("/imu/temperature", "sensor_msgs/msg/Temperature")
        m = Imu()
        m.header.frame_id = "imu_link"
        tm = Temperature()
        for i in range(len(d.t_ns)):
            t = int(d.t_ns[i]) + 10**12
            if i % 30 == 0:
                tm.header.stamp = ns_to_stamp(t)
                tm.temperature = float(d.temp_c[i])
                bag.write("/imu/temperature", serialize_message(tm), t)
            m.header.stamp = ns_to_stamp(t)
            m.linear_acceleration.x, m.linear_acceleration.y, m.linear_acceleration.z = (
                float(v) for v in d.accel[i])
            m.angular_velocity.x, m.angular_velocity.y, m.angular_velocity.z = (
                float(v) for v in d.rate[i])
            bag.write("/imu/data_raw", serialize_message(m), t)
            n += 1
    return n


@case("nav_replay_throughput")
def replay_throughput() -> list[Figure]:
    """``ins replay`` end to end from an MCAP file (300 s at 300 Hz) vs reading+decoding only,
    with the parts: read + decode, BagWriter alone, and the start-up (numba load)."""
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import Imu

    from ins_bag.reader import BagReader
    from ins_bag.writer import BagWriter
    from ins_nav_core import cdr, replay

    d = _sim_static(300.0)
    figs: list[Figure] = []
    with tempfile.TemporaryDirectory() as tmp:
        src = Path(tmp) / "in.mcap"
        n = _write_input_bag(src, d)
        t0 = time.perf_counter()
        with BagReader(src) as r:
            for m in r.messages(["/imu/data_raw"]):
                deserialize_message(m.data, Imu)
        base = n / (time.perf_counter() - t0)
        t0 = time.perf_counter()
        with BagReader(src) as r:
            datas = [m.data for m in r.messages(["/imu/data_raw"])]
        cdr.decode_imu(datas)
        fast_read = n / (time.perf_counter() - t0)
        # A fresh process: imports, numba cache load, then the run (what a user waits for).
        code = ("import argparse, sys, time; t0 = time.perf_counter(); "
                "from ins_nav_core import replay, kernel; kernel.warm_up(); "
                "t1 = time.perf_counter(); ap = argparse.ArgumentParser(); "
                "replay.add_arguments(ap); replay.run(ap.parse_args(sys.argv[1:])); "
                "t2 = time.perf_counter(); print(t1 - t0, t2 - t1)")
        res = subprocess.run([sys.executable, "-c", code, str(src), "-o",
                              str(Path(tmp) / "out.mcap"), "--progress", "never"],
                             capture_output=True, text=True, check=True)
        startup_s, run_s = (float(x) for x in res.stdout.strip().splitlines()[-1].split())
        out = Path(tmp) / "out.mcap"
        with BagReader(out) as r:
            msgs = [(m.topic, m.data, m.log_time_ns) for m in r.messages()]
        with BagWriter(Path(tmp) / "w.mcap", compression="zstd", fsync=False) as bag:
            for topic, msgtype in replay.OUT_TOPICS.items():
                bag.add_channel(topic, msgtype)
            t0 = time.perf_counter()
            for topic, data, lt in msgs:
                bag.write(topic, data, lt)
            write_only = n / (time.perf_counter() - t0)
    figs += [
        Figure("ins replay, 3 outputs per sample (steady state, 300 s bag)", n / run_s,
               "samples/s", baseline=base, baseline_name="read + rclpy deserialise only",
               goal=">= 100000"),
        Figure("ins replay incl. start-up (imports, numba cache load)", n / (startup_s + run_s),
               "samples/s"),
        Figure("start-up: imports + numba cache load", startup_s, "s"),
        Figure("read + decode (ins_nav_core.cdr)", fast_read, "samples/s", baseline=base,
               baseline_name="read + rclpy deserialise only"),
        Figure("BagWriter.write of the 3 outputs alone", write_only, "samples/s"),
    ]
    return figs


def _latency_run(rate_hz: float, seconds: float) -> dict[str, float]:
    """Publish imu/data_raw at ``rate_hz`` to a strapdown_node subprocess; time to ins/odom."""
    import rclpy
    from nav_msgs.msg import Odometry
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import Imu

    from ins_common.ros.qos import reliable
    from ins_common.ros.stamps import ns_to_stamp, stamp_to_ns

    exe = HERE.parent / "ros2_ws" / "install" / "ins_nav_core" / "lib" / "ins_nav_core" / \
        "strapdown_node"
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    proc = subprocess.Popen([str(exe), "--ros-args", "-p", "init_duration_s:=1.0"], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    rclpy.init()
    node = rclpy.create_node("nav_latency_bench")
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    sent: dict[int, float] = {}
    lat: list[float] = []

    def on_odom(m: Any) -> None:
        t = stamp_to_ns(m.header.stamp)
        if t in sent:
            lat.append(time.perf_counter() - sent[t])

    node.create_subscription(Odometry, "ins/odom", on_odom, reliable(5000))
    pub = node.create_publisher(Imu, "imu/data_raw", reliable(5000))
    try:
        deadline = time.monotonic() + 20
        while pub.get_subscription_count() == 0 or node.count_publishers("ins/odom") == 0:
            ex.spin_once(timeout_sec=0.05)
            if time.monotonic() > deadline:
                raise RuntimeError("strapdown_node did not come up")
        rng = np.random.default_rng(0)
        n = int(rate_hz * seconds)
        n_init = int(rate_hz * 1.2)
        m = Imu()
        m.header.frame_id = "imu_link"
        t0 = time.perf_counter()
        for i in range(n):
            due = t0 + i / rate_hz
            while True:
                now = time.perf_counter()
                if now >= due:
                    break
                ex.spin_once(timeout_sec=min(0.0005, due - now))
            t_ns = 10**12 + round(i * 1e9 / rate_hz)
            m.header.stamp = ns_to_stamp(t_ns)
            m.linear_acceleration.x = float(rng.normal(0, 0.03))
            m.linear_acceleration.z = 9.80665 + float(rng.normal(0, 0.03))
            if i >= n_init:
                sent[t_ns] = time.perf_counter()
            pub.publish(m)
        end = time.monotonic() + 3
        while time.monotonic() < end and len(lat) < len(sent):
            ex.spin_once(timeout_sec=0.05)
    finally:
        node.destroy_node()
        rclpy.shutdown()
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
    arr = np.array(lat) * 1e3
    return {"p50": float(np.percentile(arr, 50)) if len(arr) else math.nan,
            "p99": float(np.percentile(arr, 99)) if len(arr) else math.nan,
            "dropped": float(len(sent) - len(lat))}


@case("nav_live_latency")
def live_latency() -> list[Figure]:
    """IMU stamp (publish time) → ins/odom reception, strapdown_node as a separate process."""
    os.environ.setdefault("ROS_DOMAIN_ID", str(random.SystemRandom().randint(1, 101)))
    figs: list[Figure] = []
    for rate in (300.0, 2000.0):
        r = _latency_run(rate, 8.0)
        figs += [
            Figure(f"latency p50 at {rate:.0f} Hz", r["p50"], "ms", goal="< 1"),
            Figure(f"latency p99 at {rate:.0f} Hz", r["p99"], "ms"),
            Figure(f"samples without ins/odom at {rate:.0f} Hz", r["dropped"], "samples",
                   goal="0"),
        ]
    return figs


DRIFT_CONFIGS = {
    "paper, unregulated (euler, no comp.)": {"mechanisation": "euler", "righting": False,
                                             "compensation": False},
    "paper, regulated (euler + righting)": {"mechanisation": "euler", "righting": True,
                                            "compensation": False},
    "quaternion + compensation + righting": {"mechanisation": "quaternion", "righting": True,
                                             "compensation": True},
    # The same with a faster righting loop (ω0 = 0.5 rad/s, ζ = 1) than the default.
    "same, righting c_reg_phi 1.0 / c_reg_omega 0.25": {
        "mechanisation": "quaternion", "righting": True, "compensation": True,
        "c_reg_phi": 1.0, "c_reg_omega": 0.25},
}


@case("nav_drift_table")
def drift_table() -> list[Figure]:
    """Static drift on the simulated board after a 20-min warm-up (paper Tables 4 and 5);
    median over seeds 0–4 at 300 Hz."""
    from ins_daq_driver.sim_source import TemperatureProfile
    from ins_nav_core.core import NavCore

    prof = TemperatureProfile(kind="warmup", start_c=25.0, end_c=40.0, tau_s=600.0)
    rows: dict[str, list[list[float]]] = {k: [] for k in DRIFT_CONFIGS}
    for seed in range(5):
        d = navdata.sim_board_imu("static_level", 66.0, seed=seed, temperature=prof,
                                  preroll_s=1200.0)
        for name, kw in DRIFT_CONFIGS.items():
            core = NavCore(navdata.make_config(**kw), navdata.compensation())
            # The temperature stream has been running since switch-on (the 20 min warm-up).
            _, outs = navdata.run_core(core, d, temp_every=10)
            r = navdata.arrays(outs)
            ts = r["t_s"] - r["t_s"][0]
            vals = []
            for T in (30.0, 60.0):
                k = int(np.argmin(np.abs(ts - T)))
                vals += [float(navdata.tilt_deg(r["euler"][k:k + 1])[0]),
                         abs(math.degrees(r["euler"][k, 2])),
                         float(np.hypot(*r["pos"][k, :2]))]
            rows[name].append(vals)
    labels = ("horizontal 30 s", "heading 30 s", "position 30 s",
              "horizontal 60 s", "heading 60 s", "position 60 s")
    units = ("deg", "deg", "m", "deg", "deg", "m")
    figs: list[Figure] = []
    for name, vals in rows.items():
        med = np.median(np.array(vals), axis=0)
        for lab, unit, v in zip(labels, units, med, strict=True):
            figs.append(Figure(f"{name}: {lab}", float(v), unit))
    return figs
