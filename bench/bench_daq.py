"""DAQ driver benchmarks (issue 3): simulated-board generation speed, daq_node sustaining 2 kHz
for 60 s (drops, rate over wall time, stamp-to-arrival jitter), and daq_node CPU at 300 Hz.

Run: ``source scripts/env.sh && python bench/run.py -k 'daq_*'``. Each case measures its
baseline in the same invocation (truth sampling alone; the configured rate; the node at 10 Hz).
The node runs with its config/ defaults otherwise, so it also publishes ``sim/truth`` (50 Hz).
"""

from __future__ import annotations

import os
import time
from collections.abc import Iterable

import numpy as np

from benchcase import Figure, case
from harness import ProcessManager, RosHarness, repo_root
from ins_daq_driver.board import Board, load_board


def _board() -> Board:
    return load_board(repo_root() / "config" / "board_eth2000.yaml")


@case("daq_sim_generation")
def sim_generation() -> Iterable[Figure]:
    """Simulated board as fast as possible at 2 kHz (gyrating), 60 s of data in 0.1 s blocks."""
    from ins_daq_driver.sim_source import SimBoard
    from ins_sim.trajectory import make_trajectory

    rate, seconds = 2000.0, 60.0
    traj = make_trajectory("gyrating")
    n = int(rate * seconds)
    t = np.arange(n) / rate
    t0 = time.perf_counter()
    for i in range(0, n, 200):
        traj.sample(t[i:i + 200])
    truth_s = time.perf_counter() - t0
    sim = SimBoard(_board(), traj.sample, rate, seed=0)
    t0 = time.perf_counter()
    for _ in range(0, n, 200):
        sim.generate(200)
    sim_s = time.perf_counter() - t0
    yield Figure("samples_per_s", n / sim_s, "samples/s", baseline=n / truth_s,
                 baseline_name="truth trajectory sampling alone")
    yield Figure("x_real_time_2khz", seconds / sim_s, "x", goal=">= 100")


def _run_node(procs: ProcessManager, ros: RosHarness, rate: float, seconds: float,
              warmup_s: float = 3.0) -> dict[str, float]:
    from sensor_msgs.msg import Imu

    from ins_common.ros.qos import reliable

    node = ros.node(f"bench_daq_{int(rate)}")
    stamps: list[int] = []
    arrivals: list[int] = []

    def on_imu(msg: Imu) -> None:
        arrivals.append(time.time_ns())
        stamps.append(msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec)

    node.create_subscription(Imu, "imu/data_raw", on_imu, reliable(int(rate * 2)))
    proc = procs.start("ins_daq_driver", "daq_node",
                       ["--ros-args", "-p", f"rate_hz:={rate}", "-p", "sim_scenario:=gyrating"])
    if not ros.spin_until(lambda: len(stamps) > rate, 30.0):
        raise RuntimeError("daq_node did not start: " + proc.output()[-500:])
    ros.spin_for(warmup_s)
    ticks = os.sysconf("SC_CLK_TCK")

    def cpu_s() -> float:
        with open(f"/proc/{proc.pid}/stat") as fh:
            fields = fh.read().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / ticks

    n0, c0, w0 = len(stamps), cpu_s(), time.monotonic()
    ros.spin_for(seconds)
    n1, c1, w1 = len(stamps), cpu_s(), time.monotonic()
    procs.stop(proc)
    st = np.array(stamps[n0:n1], dtype=np.int64)
    ar = np.array(arrivals[n0:n1], dtype=np.int64)
    gaps = np.diff(st)
    step = 1e9 / rate
    dropped = int(np.sum(np.rint(gaps / step) - 1))
    latency_ms = (ar - st) / 1e6
    latency_ms -= latency_ms.min()
    return {
        "rate": (n1 - n0) / (w1 - w0),
        "dropped": float(dropped),
        "stamp_step_err_ns": float(np.max(np.abs(gaps - step))) if len(gaps) else float("nan"),
        "jitter_p50_ms": float(np.percentile(latency_ms, 50)),
        "jitter_p99_ms": float(np.percentile(latency_ms, 99)),
        "jitter_max_ms": float(latency_ms.max()),
        "cpu_pct": 100.0 * (c1 - c0) / (w1 - w0),
    }


@case("daq_node_2khz_60s")
def node_2khz() -> Iterable[Figure]:
    """daq_node (sim, gyrating) at 2 kHz for 60 s, observed from another process."""
    procs = ProcessManager(repo_root() / "ros2_ws" / "install", repo_root() / "bench" / "results")
    ros = RosHarness()
    try:
        r = _run_node(procs, ros, 2000.0, 60.0)
    finally:
        procs.stop_all()
        ros.close()
    yield Figure("rate_over_wall_time", r["rate"], "Hz", baseline=2000.0,
                 baseline_name="rate_hz", goal="within 1 %")
    yield Figure("dropped_samples", r["dropped"], "samples", goal="0")
    yield Figure("stamp_step_error_max", r["stamp_step_err_ns"], "ns", goal="< 1")
    yield Figure("arrival_minus_stamp_p50", r["jitter_p50_ms"], "ms (rel. to min)")
    yield Figure("arrival_minus_stamp_p99", r["jitter_p99_ms"], "ms (rel. to min)")
    yield Figure("arrival_minus_stamp_max", r["jitter_max_ms"], "ms (rel. to min)")
    yield Figure("cpu_at_2khz", r["cpu_pct"], "% of one core")


@case("daq_node_cpu_300hz")
def node_cpu() -> Iterable[Figure]:
    """CPU of daq_node (sim, gyrating) at 300 Hz over 20 s; baseline the same node at 1 Hz."""
    procs = ProcessManager(repo_root() / "ros2_ws" / "install", repo_root() / "bench" / "results")
    ros = RosHarness()
    try:
        r = _run_node(procs, ros, 300.0, 20.0)
        b = _run_node(procs, ros, 10.0, 20.0)
    finally:
        procs.stop_all()
        ros.close()
    yield Figure("cpu_at_300hz", r["cpu_pct"], "% of one core", baseline=b["cpu_pct"],
                 baseline_name="daq_node at 10 Hz", goal="< 15")
    yield Figure("rate_over_wall_time_300hz", r["rate"], "Hz", baseline=300.0,
                 baseline_name="rate_hz", goal="within 1 %")
