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
    from ins_nav_core import step as kernel

    kernel.warm_up()
    imu = np.hstack([d.accel, d.rate])
    temp = d.temp_c.tolist() if d.temp_c is not None else [25.0] * n
    for mech in ("euler", "quaternion"):
        # Reference path (pure Python, one call per sample).
        core = NavCore(navdata.make_config(mechanisation=mech), navdata.compensation())
        t0 = time.perf_counter()
        for i in range(n):
            if i % 30 == 0:
                core.add_temperature(t[i], temp[i])
            ai, wi = a[i], w[i]
            core.add_imu(t[i], ai[0], ai[1], ai[2], wi[0], wi[1], wi[2])
        us = (time.perf_counter() - t0) / n * 1e6
        figs.append(Figure(f"core {mech} + righting + compensation, add_imu (reference)", us,
                           "us/sample", baseline=base_us, baseline_name="ahrs Mahony.updateIMU"))
        # Compiled loop, streaming: blocks as they arrive (1 = one call per sample; 6 = a
        # 20 ms batch of daq_node at 300 Hz; 30 = between two temperature samples, as replay).
        for block in (1, 6, 30):
            core = NavCore(navdata.make_config(mechanisation=mech), navdata.compensation())
            t0 = time.perf_counter()
            for s in range(0, n, block):
                if s % 30 == 0:
                    core.add_temperature(t[s], temp[s])
                core.add_imu_block(d.t_ns[s:s + block], imu[s:s + block])
            us = (time.perf_counter() - t0) / n * 1e6
            figs.append(Figure(f"core {mech} + righting + compensation, add_imu_block "
                               f"of {block}", us, "us/sample", baseline=base_us,
                               baseline_name="ahrs Mahony.updateIMU", goal="<= 10"))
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
    and vs itself writing with ``BagWriter.write`` per message (the way before ``write_many``),
    with the parts: read + decode, BagWriter alone (``write`` per message vs ``write_many`` in
    replay's batches), and the start-up (numba load)."""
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
                "from ins_nav_core import replay, step; step.warm_up(); "
                "t1 = time.perf_counter(); ap = argparse.ArgumentParser(); "
                "replay.add_arguments(ap); replay.run(ap.parse_args(sys.argv[1:])); "
                "t2 = time.perf_counter(); print(t1 - t0, t2 - t1)")
        res = subprocess.run([sys.executable, "-c", code, str(src), "-o",
                              str(Path(tmp) / "out.mcap"), "--progress", "never"],
                             capture_output=True, text=True, check=True)
        startup_s, run_s = (float(x) for x in res.stdout.strip().splitlines()[-1].split())
        # The same run with write_many replaced by one BagWriter.write per message (before).
        per_message = ("from ins_bag.writer import BagWriter\n"
                       "def _one_by_one(self, topics, datas, times, *a, **k):\n"
                       "    for t, d, lt in zip(topics, datas, times):\n"
                       "        self.write(t, d, int(lt))\n"
                       "BagWriter.write_many = _one_by_one\n")
        res = subprocess.run([sys.executable, "-c", per_message + code, str(src), "-o",
                              str(Path(tmp) / "out_write.mcap"), "--progress", "never"],
                             capture_output=True, text=True, check=True)
        write_run_s = float(res.stdout.strip().splitlines()[-1].split()[1])
        # The same bag with the paper preset (no zero-velocity updates, GPS filter steps).
        preset = str(HERE.parent / "config" / "presets" / "paper.yaml")
        res = subprocess.run([sys.executable, "-c", code, str(src), "-o",
                              str(Path(tmp) / "out_paper.mcap"), "--progress", "never",
                              "--params", preset],
                             capture_output=True, text=True, check=True)
        paper_run_s = float(res.stdout.strip().splitlines()[-1].split()[1])
        out = Path(tmp) / "out.mcap"
        with BagReader(out) as r:
            # the navigation outputs (replay also writes /diagnostics, 1 Hz, left out here)
            outs = ["/" + topic for topic in replay.OUT_TOPICS]
            msgs = [(m.topic, m.data, m.log_time_ns) for m in r.messages(outs)]
        with BagWriter(Path(tmp) / "w.mcap", compression="zstd", fsync=False) as bag:
            for topic, msgtype in replay.OUT_TOPICS.items():
                bag.add_channel("/" + topic, msgtype)
            t0 = time.perf_counter()
            for topic, data, lt in msgs:
                bag.write(topic, data, lt)
            write_only = n / (time.perf_counter() - t0)
        # the same messages in replay's batches (3 * BATCH messages per write_many call)
        topics = [m[0] for m in msgs]
        datas = [m[1] for m in msgs]
        lts = np.array([m[2] for m in msgs], dtype=np.int64)
        with BagWriter(Path(tmp) / "wm.mcap", compression="zstd", fsync=False) as bag:
            for topic, msgtype in replay.OUT_TOPICS.items():
                bag.add_channel("/" + topic, msgtype)
            step = 3 * replay.BATCH
            t0 = time.perf_counter()
            for i in range(0, len(msgs), step):
                bag.write_many(topics[i:i + step], datas[i:i + step], lts[i:i + step])
            write_many = n / (time.perf_counter() - t0)
    figs += [
        Figure("ins replay, defaults (steady state, 300 s bag)", n / run_s,
               "samples/s", baseline=base, baseline_name="read + rclpy deserialise only",
               goal=">= 100000"),
        Figure("ins replay (write_many) vs the same with a write per message", n / run_s,
               "samples/s", baseline=n / write_run_s,
               baseline_name="ins replay, BagWriter.write per output message"),
        Figure("ins replay, defaults (aiding on) vs the paper preset", n / run_s, "samples/s",
               baseline=n / paper_run_s, baseline_name="ins replay --params paper.yaml"),
        Figure("ins replay incl. start-up (imports, numba cache load)", n / (startup_s + run_s),
               "samples/s"),
        Figure("start-up: imports + numba cache load", startup_s, "s"),
        Figure("read + decode (ins_nav_core.cdr)", fast_read, "samples/s", baseline=base,
               baseline_name="read + rclpy deserialise only"),
        Figure("BagWriter.write of the outputs alone", write_only, "samples/s"),
        Figure("BagWriter.write_many of the outputs alone", write_many, "samples/s",
               baseline=write_only, baseline_name="BagWriter.write per message"),
    ]
    return figs


_PUBLISHER = r"""
import sys, time
import numpy as np
import rclpy
from sensor_msgs.msg import Imu
from ins_common.ros.qos import reliable
rate, seconds, batch = float(sys.argv[1]), float(sys.argv[2]), int(sys.argv[3])
rclpy.init()
node = rclpy.create_node("nav_latency_publisher")
pub = node.create_publisher(Imu, "imu/data_raw", reliable(5000))
deadline = time.monotonic() + 20
while pub.get_subscription_count() < 2 and time.monotonic() < deadline:
    time.sleep(0.01)
time.sleep(0.5)
rng = np.random.default_rng(0)
m = Imu()
m.header.frame_id = "imu_link"
n = int(rate * seconds)
t0 = time.perf_counter()
w0 = time.time_ns()
for i in range(0, n, batch):
    due = t0 + (i + batch) / rate  # a batch goes out when its last sample is acquired
    while time.perf_counter() < due:
        time.sleep(min(0.0005, max(0.0, due - time.perf_counter())))
    for k in range(i, min(n, i + batch)):
        # stamp = acquisition time of the sample on the wall clock (CLOCK_REALTIME)
        t = w0 + round(k * 1e9 / rate) if batch > 1 else time.time_ns()
        m.header.stamp.sec, m.header.stamp.nanosec = divmod(t, 1_000_000_000)
        m.linear_acceleration.x = float(rng.normal(0, 0.03))
        m.linear_acceleration.z = 9.80665 + float(rng.normal(0, 0.03))
        pub.publish(m)
print("sent", n, flush=True)
time.sleep(1.0)
node.destroy_node()
rclpy.shutdown()
"""


def _stamp_ns(data: bytes) -> int:
    sec = int.from_bytes(data[4:8], "little", signed=True)
    return sec * 1_000_000_000 + int.from_bytes(data[8:12], "little")


def _latency_run(rate_hz: float, seconds: float, batch: int,
                 node_cmd: list[str] | None = None) -> dict[str, float]:
    """imu/data_raw from a publisher process (per sample, or in DAQ-style batches) to a
    strapdown_node process; this process receives ins/odom and imu/data_raw.

    Figures: stamp → publication by the node (DDS source timestamp of ins/odom), stamp →
    reception here, and the transport alone (imu/data_raw received here), all on the
    wall clock of this machine."""
    import rclpy
    from nav_msgs.msg import Odometry
    from sensor_msgs.msg import Imu

    from ins_common.ros.qos import reliable

    exe = HERE.parent / "ros2_ws" / "install" / "ins_nav_core" / "lib" / "ins_nav_core" / \
        "strapdown_node"
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    cmd = node_cmd if node_cmd is not None else [str(exe)]
    # ins/odom at every sample (the default is 100 Hz): the latency of each sample is measured
    node_proc = subprocess.Popen([*cmd, "--ros-args", "-p", "init_duration_s:=1.0",
                                  "-p", "odom_rate_hz:=0.0"],
                                 env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                 start_new_session=True)
    pub_proc: subprocess.Popen[str] | None = None
    rclpy.init()
    node = rclpy.create_node("nav_latency_bench")
    odom_sub = node.create_subscription(Odometry, "ins/odom", lambda m: None, reliable(5000),
                                        raw=True)
    raw_sub = node.create_subscription(Imu, "imu/data_raw", lambda m: None, reliable(5000),
                                       raw=True)
    pub_lat: list[int] = []
    rx_lat: list[int] = []
    tr_lat: list[int] = []
    n_raw = 0

    def take(sub: Any) -> tuple[bytes, dict[str, int]] | None:
        with sub.handle:
            r = sub.handle.take_message(sub.msg_type, True)
        return None if r is None else (r[0], r[1])

    try:
        deadline = time.monotonic() + 20
        while node.count_publishers("ins/odom") == 0 or node.count_subscribers(
                "imu/data_raw") < 2:
            time.sleep(0.05)
            if time.monotonic() > deadline:
                raise RuntimeError("strapdown_node did not come up")
        pub_proc = subprocess.Popen(
            [sys.executable, "-c", _PUBLISHER, str(rate_hz), str(seconds), str(batch)],
            env=env, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
            start_new_session=True)
        t_init_ns: int | None = None
        end = time.monotonic() + seconds + 25
        idle_since = time.monotonic()
        while time.monotonic() < end:
            got = False
            while (r := take(raw_sub)) is not None:
                now = time.time_ns()
                st = _stamp_ns(r[0])
                if t_init_ns is None:
                    t_init_ns = st + int(1.5e9)  # the node's 1 s window, and some margin
                n_raw += 1
                if st >= t_init_ns:
                    tr_lat.append(now - st)
                got = True
            while (r := take(odom_sub)) is not None:
                now = time.time_ns()
                st = _stamp_ns(r[0])
                if t_init_ns is not None and st >= t_init_ns:
                    rx_lat.append(now - st)
                    pub_lat.append(int(r[1]["source_timestamp"]) - st)
                got = True
            if got:
                idle_since = time.monotonic()
            elif pub_proc.poll() is not None and time.monotonic() - idle_since > 1.0:
                break
            else:
                time.sleep(0.0002)
    finally:
        node.destroy_node()
        rclpy.shutdown()
        for proc in (pub_proc, node_proc):
            if proc is None:
                continue
            proc.terminate()
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
    def pct(v: list[int], q: float) -> float:
        return float(np.percentile(np.array(v) * 1e-6, q)) if v else math.nan

    return {"pub_p50": pct(pub_lat, 50), "pub_p99": pct(pub_lat, 99),
            "rx_p50": pct(rx_lat, 50), "rx_p99": pct(rx_lat, 99),
            "tr_p50": pct(tr_lat, 50), "tr_p99": pct(tr_lat, 99),
            "dropped": float(len(tr_lat) - len(rx_lat)), "n": float(len(tr_lat))}


@case("nav_live_latency")
def live_latency() -> list[Figure]:
    """IMU stamp → ins/odom publication by strapdown_node (its own process; publisher and
    receiver in two more processes), per-sample and DAQ-style 20 ms batches."""
    os.environ.setdefault("ROS_DOMAIN_ID", str(random.SystemRandom().randint(1, 101)))
    figs: list[Figure] = []
    for rate in (300.0, 2000.0):
        for batch in (1, int(rate * 0.02)):
            how = "per sample" if batch == 1 else f"batches of {batch} (20 ms, as daq_node)"
            r = _latency_run(rate, 8.0, batch)
            figs += [
                Figure(f"{rate:.0f} Hz {how}: stamp -> ins/odom publication p50", r["pub_p50"],
                       "ms", baseline=r["tr_p50"], baseline_name="transport alone p50",
                       goal="< 1" if batch == 1 else ""),
                Figure(f"{rate:.0f} Hz {how}: stamp -> ins/odom publication p99", r["pub_p99"],
                       "ms", baseline=r["tr_p99"], baseline_name="transport alone p99"),
                Figure(f"{rate:.0f} Hz {how}: stamp -> ins/odom reception p50", r["rx_p50"],
                       "ms"),
                Figure(f"{rate:.0f} Hz {how}: samples without ins/odom", r["dropped"],
                       "samples", goal="0"),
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
    # config/strapdown_node.yaml as it is (no preset): zero-velocity updates, innovation-gated
    # righting, the filter; no GPS in this static run.
    "config/ defaults (ZUPT, innovation-gated righting; no GPS)": {"_aided": True},
}


@case("nav_drift_table")
def drift_table() -> list[Figure]:
    """Static drift on the simulated board after a 20-min warm-up (paper Tables 4 and 5);
    median over seeds 0–4 at 300 Hz. The paper rows run config/presets/paper.yaml (righting
    gated by | |f| − g | only, no ZUPT, no GPS) with the changes named; the last row the
    defaults as they are."""
    from ins_daq_driver.sim_source import TemperatureProfile
    from ins_nav_core.core import NavCore

    prof = TemperatureProfile(kind="warmup", start_c=25.0, end_c=40.0, tau_s=600.0)
    rows: dict[str, list[list[float]]] = {k: [] for k in DRIFT_CONFIGS}
    for seed in range(5):
        d = navdata.sim_board_imu("static_level", 66.0, seed=seed, temperature=prof,
                                  preroll_s=1200.0)
        for name, kw in DRIFT_CONFIGS.items():
            cfg = (navdata.make_aided_config() if kw.get("_aided")
                   else navdata.make_config(**kw))  # the others: the paper preset + kw
            core = NavCore(cfg, navdata.compensation())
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


@case("nav_executor_cpu")
def executor_cpu() -> list[Figure]:
    """strapdown_node's CPU and ins/odom latency at 300 Hz (daq_node, drive) in rclpy's
    SingleThreadedExecutor (the shipped default) against the C++ EventsExecutor
    (``INS_ROS_EXECUTOR=events``, ins_common.ros.executors), one after the other on one graph:
    the node is restarted with the other executor, the rest keeps running."""
    from bench_cockpit import WINDOW_S, _OdomLatency, _pct
    from harness import ProcessManager, RosHarness, repo_root

    os.environ.setdefault("ROS_DOMAIN_ID", str(random.SystemRandom().randint(1, 101)))
    procs = ProcessManager(repo_root() / "ros2_ws" / "install",
                           repo_root() / "bench" / "results" / "executor_logs")
    ros = RosHarness()
    lat = _OdomLatency(ros)
    got: dict[str, dict[str, float]] = {}
    try:
        procs.start("ins_daq_driver", "daq_node", [
            "--ros-args", "-p", "backend:=sim", "-p", "sim_scenario:=drive",
            "-p", "rate_hz:=300.0"])
        for kind in ("single", "events", "single"):
            nav = procs.start("ins_nav_core", "strapdown_node", [],
                              env={"INS_ROS_EXECUTOR": kind}, name=f"nav_{kind}")
            lat.flowing(nav)
            window, cpu = lat.window_with_cpu(WINDOW_S, nav.pid)
            prev = got.get(kind)
            row = {"cpu": cpu, "p50": _pct(window, 0.5), "p99": _pct(window, 0.99),
                   "rate": len(window) / WINDOW_S}
            # the baseline runs before and after: the mean of both, against load drift
            got[kind] = row if prev is None else {k: (prev[k] + v) / 2 for k, v in row.items()}
            procs.stop(nav)
    finally:
        lat.close()
        procs.stop_all()
        ros.close()
    s, e = got["single"], got["events"]
    return [
        Figure("strapdown_node CPU at 300 Hz, EventsExecutor", e["cpu"], "% of one core",
               baseline=s["cpu"], baseline_name="SingleThreadedExecutor (default)"),
        Figure("ins/odom stamp to arrival p50, EventsExecutor", e["p50"], "ms",
               baseline=s["p50"], baseline_name="SingleThreadedExecutor (default)"),
        Figure("ins/odom stamp to arrival p99, EventsExecutor", e["p99"], "ms",
               baseline=s["p99"], baseline_name="SingleThreadedExecutor (default)"),
        Figure("ins/odom rate, EventsExecutor", e["rate"], "1/s",
               baseline=s["rate"], baseline_name="SingleThreadedExecutor (default)"),
    ]
