"""GPS bridge benchmarks: NMEA interpretation throughput, and epoch latency over a real pty.

Baselines are measured in the same invocation: bare ``pynmea2.parse(line, check=True)`` over the
same lines (what any NMEA bridge pays at least), and the line rate a receiver can send at all.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import pynmea2

from benchcase import Figure, case
from ins_gps_bridge.nmea import GpsStreamDecoder, InterpreterConfig
from ins_gps_bridge.serial_source import SerialSource
from ins_gps_bridge.sim_receiver import CircleTruth, SimReceiver, SimReceiverConfig, nmea_stream


def _best_of(fn: Callable[[], None], repeats: int = 5) -> float:
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


@case("gps_interpreter")
def bench_interpreter() -> list[Figure]:
    """Sentences/s through framer + pynmea2 + epoch interpretation (u-blox F9 style stream)."""
    stream = nmea_stream(CircleTruth(), 300.0, SimReceiverConfig(style="ublox_f9", rate_hz=1.0))
    data = b"".join(d for _, d in stream)
    lines = [ln for ln in data.decode("ascii").split("\r\n") if ln]
    n = len(lines)
    chunks = [data[i:i + 64] for i in range(0, len(data), 64)]  # serial-sized reads

    def bare() -> None:
        for ln in lines:
            pynmea2.parse(ln, check=True)

    fixes: list[int] = []

    def full() -> None:
        dec = GpsStreamDecoder(InterpreterConfig())
        k = 0
        for i, c in enumerate(chunks):
            k += len(dec.feed(c, i))
        k += len(dec.flush())
        fixes.append(k)

    t_bare = _best_of(bare)
    t_full = _best_of(full)
    assert fixes[-1] == len(stream), "every epoch must give one fix"
    rate_full = n / t_full
    # What a receiver can send: 82-character lines at 115200 baud, 10 bits a character.
    line_rate_115200 = 115200 / 10 / 82
    return [
        Figure("sentences_per_s", rate_full, "1/s", baseline=n / t_bare,
               baseline_name="bare pynmea2.parse(check=True)"),
        Figure("epochs_per_s", len(stream) / t_full, "1/s"),
        Figure("cpu_share_at_115200_baud", 100.0 * line_rate_115200 / rate_full, "%",
               goal="< 10 % of one core for a saturated 115200-baud line"),
    ]


@case("gps_pty_latency")
def bench_pty_latency() -> list[Figure]:
    """Time from writing an epoch to the pty to its fix (pyserial reader + epoch gap)."""
    rx = SimReceiver(CircleTruth(), SimReceiverConfig(rate_hz=5.0, style="ublox_m8"),
                     chunk_bytes=(4096, 4096))
    src: SerialSource | None = None
    latencies: list[float] = []
    gap_s = 0.05
    try:
        port = rx.open_pty()
        src = SerialSource(port, 115200, backoff_min_s=0.05, backoff_max_s=0.1)
        src.start()
        while not src.status().connected:
            time.sleep(0.01)
        rx.start()
        dec = GpsStreamDecoder(InterpreterConfig(epoch_gap_s=gap_s))
        t_end = time.monotonic() + 6.0
        while time.monotonic() < t_end:
            for t, d in src.drain():
                dec.feed(d, t)
            now = time.monotonic_ns()
            for f in dec.poll(now):
                t0 = rx.t0_monotonic
                assert t0 is not None and f.utc_time_of_day_s is not None
                k = round((f.utc_time_of_day_s - 36000.0) * 5.0)  # start_utc is 10:00:00
                latencies.append(now / 1e9 - (t0 + k / 5.0))
            time.sleep(0.002)
    finally:
        if src is not None:
            src.stop()
        rx.close()
    latencies.sort()
    med = latencies[len(latencies) // 2]
    return [
        Figure("epoch_to_fix_median_ms", 1000.0 * med, "ms", baseline=1000.0 * gap_s,
               baseline_name="configured epoch gap (the floor)"),
        Figure("epochs_measured", float(len(latencies)), "1"),
    ]
