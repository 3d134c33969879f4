"""The whole graph's cost at 2 kHz (issue 19): ``daq_node`` (simulated drive) at 2 kHz,
``strapdown_node`` and ``ins record`` of every topic, CPU per process over a window after the
start-up, the messages per second the recorder was offered and what it lost.

Each configuration of ``strapdown_node``'s output rates is a fresh graph, run one after the
other in the same invocation; the baseline is every output at every sample (``odom_rate_hz``,
``imu_data_rate_hz`` and ``attitude_rate_hz`` 0, the only behaviour before issue 19). The
window is ``INS_BENCH_GRAPH_S`` seconds (default 20) after ``WARM_S`` of data;
``INS_BENCH_GRAPH_RATES`` adds a configuration to try
(``odom_rate_hz:=50.0,imu_data_rate_hz:=200.0``).

Run: ``source scripts/env.sh && python bench/run.py -k 'graph.*'``.
"""

from __future__ import annotations

import os
import time
from collections.abc import Iterable
from pathlib import Path

from benchcase import Figure, case, cpu_s
from harness import ProcessManager, repo_root

WARM_S = 10.0
EVERY_SAMPLE = ["odom_rate_hz:=0.0", "imu_data_rate_hz:=0.0", "attitude_rate_hz:=0.0"]


def _wait_output(proc: object, text: str, timeout_s: float) -> None:
    deadline = time.monotonic() + timeout_s
    while text not in proc.output():  # type: ignore[attr-defined]
        if time.monotonic() > deadline or not proc.running():  # type: ignore[attr-defined]
            raise RuntimeError(f"{text!r} not seen: {proc.output()[-1500:]}")  # type: ignore
        time.sleep(0.05)


def _graph(tag: str, nav_params: list[str], seconds: float, log_dir: Path) -> dict[str, float]:
    """One graph: CPU per process over ``seconds`` after ``WARM_S`` of data; the bag's counts."""
    from ins_bag.graph_topics import record_type_args
    from ins_bag.reader import BagReader

    procs = ProcessManager(repo_root() / "ros2_ws" / "install", log_dir)
    bag = log_dir / f"{tag}.mcap"
    out: dict[str, float] = {}
    try:
        rec = procs.start("ins_bringup", "ins", ["record", "-o", str(bag), "--overwrite",
                                                 *record_type_args()], name=f"record_{tag}")
        _wait_output(rec, "recording to", 60.0)
        daq = procs.start("ins_daq_driver", "daq_node", [
            "--ros-args", "-p", "sim_scenario:=drive", "-p", "rate_hz:=2000.0",
            "-p", "wait_for_subscribers:=2"], name=f"daq_{tag}")
        args = [a for p in nav_params for a in ("-p", p)]
        nav = procs.start("ins_nav_core", "strapdown_node", ["--ros-args", *args],
                          name=f"nav_{tag}")
        _wait_output(daq, "source running", 60.0)
        time.sleep(WARM_S)
        pids = {"daq_node": daq.pid, "strapdown_node": nav.pid, "recorder": rec.pid}
        c0, w0 = {k: cpu_s(p) for k, p in pids.items()}, time.monotonic()
        time.sleep(seconds)
        w1 = time.monotonic()
        out |= {k: 100.0 * (cpu_s(p) - c0[k]) / (w1 - w0) for k, p in pids.items()}
        procs.stop(nav)
        procs.stop(daq)
        time.sleep(0.5)
        procs.stop(rec)
    finally:
        procs.stop_all()
    with BagReader(bag) as r:
        meta = r.metadata.get("ins_recorder", [{}])[0]
        counts = r.message_counts()
        lo, hi = r.time_range_ns() or (0, 1)
        span_s = (hi - lo) / 1e9
        odom_t = [m.log_time_ns for m in r.messages(["/ins/odom"])]
    out["lost"] = float(meta.get("messages_lost", -1))
    out["offered"] = sum(counts.values()) / max(span_s, 1e-9)
    # while navigating (the drive starts with the rest the navigation initialises on)
    out["odom_hz"] = (len(odom_t) - 1) / max((odom_t[-1] - odom_t[0]) / 1e9, 1e-9) \
        if len(odom_t) > 1 else 0.0
    bag.unlink(missing_ok=True)
    return out


@case("graph.cpu_2khz")
def graph_cpu_2khz() -> Iterable[Figure]:
    """The 2 kHz graph + recorder: CPU per process, msg/s recorded, loss; rates vs every sample."""
    seconds = float(os.environ.get("INS_BENCH_GRAPH_S", "20"))
    log_dir = repo_root() / "bench" / "results" / "graph_logs"
    configs = {"every sample": EVERY_SAMPLE, "defaults": []}
    extra = os.environ.get("INS_BENCH_GRAPH_RATES")
    if extra:
        configs[extra] = extra.split(",")
    res = {tag: _graph(tag.replace(" ", "_").replace(":=", "_").replace(",", "_"), p,
                       seconds, log_dir) for tag, p in configs.items()}
    base = res["every sample"]
    procs = ("daq_node", "strapdown_node", "recorder")
    for tag, r in res.items():
        if tag == "every sample":
            continue
        whole = sum(r[k] for k in procs)
        yield Figure(f"{tag}: whole graph CPU (daq_node + strapdown_node + recorder)", whole,
                     "% of one core", baseline=sum(base[k] for k in procs),
                     baseline_name="every output at every sample", goal="< 60")
        for k in procs:
            yield Figure(f"{tag}: {k} CPU", r[k], "% of one core", baseline=base[k],
                         baseline_name="every output at every sample")
        yield Figure(f"{tag}: messages recorded per second", r["offered"], "msg/s",
                     baseline=base["offered"], baseline_name="every output at every sample")
        yield Figure(f"{tag}: ins/odom rate", r["odom_hz"], "Hz", baseline=base["odom_hz"],
                     baseline_name="every output at every sample")
        yield Figure(f"{tag}: messages lost by the recorder", r["lost"], "messages",
                     baseline=base["lost"], baseline_name="every output at every sample",
                     goal="0")
