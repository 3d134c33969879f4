"""DAQ driver benchmarks (issue 3): simulated-board generation speed, daq_node sustaining 2 kHz
for 60 s (drops, rate over wall time, stamp-to-arrival jitter), and daq_node CPU at 300 Hz.

Run: ``source scripts/env.sh && python bench/run.py -k 'daq_*'``. Each case measures its
baseline in the same invocation (truth sampling alone; the configured rate; the node at 10 Hz).
The node runs with its config/ defaults otherwise, so it also publishes ``sim/truth`` (50 Hz).
"""

from __future__ import annotations

import itertools
import os
import sys
import time
from collections.abc import Iterable

import numpy as np

from benchcase import Figure, case, cpu_s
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


_RUNS = itertools.count()


def _latency_run(procs: ProcessManager, ros: RosHarness, rate: float, daq_params: list[str],
                 seconds: float, nav_params: list[str] | None = None) -> dict[str, float]:
    """daq_node (and with ``nav_params`` strapdown_node) for ``seconds``: stamp -> receipt of
    imu/data_raw (or ins/odom) in ms, absolute (stamps are the ROS = system clock; receipt is
    the middleware's ``received_timestamp``), and the CPU of each process in % of one core."""
    from nav_msgs.msg import Odometry
    from sensor_msgs.msg import Imu

    from ins_common.cdr import header_stamp_ns
    from ins_common.ros.qos import reliable
    from ins_common.ros.take import take_waiting_with_info

    topic, cls = ("ins/odom", Odometry) if nav_params is not None else ("imu/data_raw", Imu)
    lat: list[int] = []

    def note(data: bytes, info: dict[str, int]) -> None:
        lat.append(int(info["received_timestamp"]) - (header_stamp_ns(data) or 0))

    def on_msg(data: bytes, info: dict[str, int]) -> None:
        # raw, and draining what waits: the receiver's own cost kept small; the receipt time is
        # the middleware's (received_timestamp), not when this process got round to it
        note(data, info)
        while (got := take_waiting_with_info(sub)) is not None:
            note(*got)

    node = ros.node(f"bench_latency_{next(_RUNS)}")
    sub = node.create_subscription(cls, topic, on_msg, reliable(int(rate * 2)), raw=True)
    # the navigation initialises at rest: a board at rest for it, the gyrating one otherwise
    scenario = "gyrating" if nav_params is None else "static_level"
    args = ["--ros-args", "-p", f"rate_hz:={rate}", "-p", f"sim_scenario:={scenario}"]
    for p in daq_params:
        args += ["-p", p]
    daq = procs.start("ins_daq_driver", "daq_node", args)
    nav = None
    if nav_params is not None:
        nargs = ["--ros-args"]
        for p in nav_params:
            nargs += ["-p", p]
        nav = procs.start("ins_nav_core", "strapdown_node", nargs)
    try:
        if not ros.spin_until(lambda: len(lat) > rate, 90.0):
            raise RuntimeError(f"no {topic}: " + daq.output()[-300:]
                               + ("" if nav is None else nav.output()[-300:]))
        ros.spin_for(2.0)
        n0, w0 = len(lat), time.monotonic()
        c0 = {"daq": cpu_s(daq.pid)} | ({} if nav is None else {"nav": cpu_s(nav.pid)})
        ros.spin_for(seconds)
        n1, w1 = len(lat), time.monotonic()
        c1 = {"daq": cpu_s(daq.pid)} | ({} if nav is None else {"nav": cpu_s(nav.pid)})
    finally:
        for p in (nav, daq):
            if p is not None:
                procs.stop(p)
        node.destroy_subscription(sub)
    ms = np.array(lat[n0:n1], dtype=np.float64) / 1e6
    out = {"p50": float(np.percentile(ms, 50)), "p99": float(np.percentile(ms, 99)),
           "rate": (n1 - n0) / (w1 - w0)}
    for k in c0:
        out[f"cpu_{k}"] = 100.0 * (c1[k] - c0[k]) / (w1 - w0)
    return out


#: the former fixed 20 ms batches with a temperature per sample (the baseline of each run)
BEFORE = ["latency_budget_s:=0.02"]


def _before(rate: float) -> list[str]:
    return [*BEFORE, f"temperature_rate_hz:={rate}"]


@case("daq_latency_budget")
def latency_budget() -> Iterable[Figure]:
    """daq_node (sim, gyrating) at 300 Hz and 2 kHz, 15 s each: stamp -> receipt of
    imu/data_raw (another process) and CPU, with the defaults (latency_budget_s 2 ms,
    imu/temperature 5 Hz) against the former 20 ms batches with a temperature per sample."""
    procs = ProcessManager(repo_root() / "ros2_ws" / "install", repo_root() / "bench" / "results")
    ros = RosHarness()
    res: dict[tuple[float, str], dict[str, float]] = {}
    try:
        for rate in (300.0, 2000.0):
            res[(rate, "before")] = _latency_run(procs, ros, rate, _before(rate), 15.0)
            res[(rate, "after")] = _latency_run(procs, ros, rate, [], 15.0)
    finally:
        procs.stop_all()
        ros.close()
    for rate in (300.0, 2000.0):
        a, b = res[(rate, "after")], res[(rate, "before")]
        tag = f"{rate:g} Hz"
        base = "20 ms batches, temperature per sample"
        yield Figure(f"{tag}: stamp -> imu/data_raw receipt p50", a["p50"], "ms",
                     baseline=b["p50"], baseline_name=base, goal="< 2" if rate < 1000 else "")
        yield Figure(f"{tag}: stamp -> imu/data_raw receipt p99", a["p99"], "ms",
                     baseline=b["p99"], baseline_name=base)
        yield Figure(f"{tag}: daq_node CPU", a["cpu_daq"], "% of one core",
                     baseline=b["cpu_daq"], baseline_name=base)
        yield Figure(f"{tag}: imu/data_raw rate", a["rate"], "Hz", baseline=b["rate"],
                     baseline_name=base)


@case("daq_to_odom_latency")
def to_odom_latency() -> Iterable[Figure]:
    """daq_node (board at rest) -> strapdown_node (defaults) at 300 Hz and 2 kHz, 12 s each after
    the 5 s initialisation: stamp -> ins/odom
    receipt. Baseline: the former 20 ms batches with a temperature per sample. Also the defaults
    with strapdown_node's temperature hold off (temperature_sync_wait_s 0): what the hold costs
    when imu/temperature comes at 5 Hz."""
    procs = ProcessManager(repo_root() / "ros2_ws" / "install", repo_root() / "bench" / "results")
    ros = RosHarness()
    res: dict[tuple[float, str], dict[str, float]] = {}
    runs = {"before": (_before, []), "after": (lambda r: [], []),
            "nohold": (lambda r: [], ["temperature_sync_wait_s:=0.0"]),
            "fulltemp": (lambda r: [f"temperature_rate_hz:={r}"], [])}
    try:
        for rate in (300.0, 2000.0):
            for key, (daq, nav) in runs.items():
                try:
                    res[(rate, key)] = r = _latency_run(procs, ros, rate, daq(rate), 12.0, nav)
                    print(f"[bench] {rate:g} Hz {key}: {r}", file=sys.stderr, flush=True)
                except RuntimeError as exc:  # a loaded machine: say so, keep the others
                    print(f"[bench] {rate:g} Hz {key}: {exc}"[:300], file=sys.stderr)
    finally:
        procs.stop_all()
        ros.close()
    base = "20 ms batches, temperature per sample"
    for rate in (300.0, 2000.0):
        tag = f"{rate:g} Hz"
        b = res.get((rate, "before"))
        for key, what in (("after", "defaults (2 ms budget, temperature 5 Hz)"),
                          ("fulltemp", "2 ms budget, temperature per sample"),
                          ("nohold", "defaults, strapdown temperature hold off")):
            a = res.get((rate, key))
            if a is None or b is None:
                continue
            yield Figure(f"{tag} {what}: stamp -> ins/odom p50", a["p50"], "ms",
                         baseline=b["p50"], baseline_name=base,
                         goal="< 2" if rate < 1000 else "")
            yield Figure(f"{tag} {what}: stamp -> ins/odom p99", a["p99"], "ms",
                         baseline=b["p99"], baseline_name=base,
                         goal="< 5" if rate < 1000 else "< 10")
            yield Figure(f"{tag} {what}: CPU daq_node + strapdown_node",
                         a["cpu_daq"] + a["cpu_nav"], "% of one core",
                         baseline=b["cpu_daq"] + b["cpu_nav"], baseline_name=base)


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
