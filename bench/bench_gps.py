"""GPS bridge benchmarks: NMEA interpretation throughput, epoch latency over a real pty with
the receiver writing at the serial speed, epoch assembly of every receiver style (stream time),
and the geoid lookup.

Baselines are measured in the same invocation: bare ``pynmea2.parse(line, check=True)`` over the
same lines (what any NMEA bridge pays at least), the line rate a receiver can send at all, and
the time the receiver's bytes take on the wire (the floor of any latency).
"""

from __future__ import annotations

import subprocess
import sys
import time
import types
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pynmea2

from benchcase import Figure, case
from ins_gps_bridge.nmea import GpsStreamDecoder, InterpreterConfig
from ins_gps_bridge.serial_source import SerialSource
from ins_gps_bridge.sim_receiver import (
    STYLES,
    CircleTruth,
    SimReceiver,
    SimReceiverConfig,
    nmea_stream,
    replay_serial,
    serial_stream,
)


def _best_of(fn: Callable[[], None], repeats: int = 5) -> float:
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


_BEFORE_ISSUE_13 = "2557ec5"  # the last commit before the GPS bridge's rewrite (issue 13)


def _decoder_before_issue_13() -> Any:
    """The decoder class as it was before issue 13, from the git history (None without git):
    a same-run comparison of the old and the new interpretation."""
    try:
        src = subprocess.run(
            ["git", "show", f"{_BEFORE_ISSUE_13}:src/ins_gps_bridge/ins_gps_bridge/nmea.py"],
            cwd=Path(__file__).resolve().parent, capture_output=True, text=True, check=True,
            timeout=30).stdout
    except (OSError, subprocess.SubprocessError):
        return None
    name = "nmea_before_issue_13"
    mod = types.ModuleType(name)
    sys.modules[name] = mod  # dataclasses look their module up
    exec(compile(src, name, "exec"), mod.__dict__)
    return mod.GpsStreamDecoder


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

    old_cls = _decoder_before_issue_13()

    def old() -> None:
        dec = old_cls()
        for i, c in enumerate(chunks):
            dec.feed(c, i)
        dec.flush()

    # Interleaved, best of 7 each: a loaded machine slows all three alike.
    runs = [bare, full] + ([old] if old_cls is not None else [])
    best = [float("inf")] * len(runs)
    for _ in range(7):
        for j, fn in enumerate(runs):
            best[j] = min(best[j], _best_of(fn, repeats=1))
    t_bare, t_full = best[0], best[1]
    t_old = best[2] if old_cls is not None else None
    assert fixes[-1] == len(stream), "every epoch must give one fix"
    rate_full = n / t_full
    # What a receiver can send: 82-character lines at 115200 baud, 10 bits a character.
    line_rate_115200 = 115200 / 10 / 82
    return [
        Figure("sentences_per_s", rate_full, "1/s", baseline=n / t_bare,
               baseline_name="bare pynmea2.parse(check=True)"),
        Figure("sentences_per_s vs the decoder before issue 13", rate_full, "1/s",
               baseline=None if t_old is None else n / t_old,
               baseline_name=f"nmea.py at {_BEFORE_ISSUE_13} (git history)"),
        Figure("epochs_per_s", len(stream) / t_full, "1/s"),
        Figure("cpu_share_at_115200_baud", 100.0 * line_rate_115200 / rate_full, "%",
               goal="< 10 % of one core for a saturated 115200-baud line"),
    ]


@case("gps_pty_latency")
def bench_pty_latency() -> list[Figure]:
    """Time from an epoch's time to its fix over a pty, the receiver writing sentence by
    sentence at 115200 baud (pyserial reader, learned epoch structure)."""
    baud, rate = 115200, 5.0
    cfg = SimReceiverConfig(rate_hz=rate, style="ublox_m8", baud=baud)
    epoch_bytes = len(nmea_stream(CircleTruth(), 1.0 / rate, cfg)[0][1])
    wire_s = cfg.output_delay_s + epoch_bytes * 10 / baud  # last byte leaves the receiver
    rx = SimReceiver(CircleTruth(), cfg)
    src: SerialSource | None = None
    latencies: list[float] = []
    try:
        port = rx.open_pty()
        src = SerialSource(port, baud, backoff_min_s=0.05, backoff_max_s=0.1)
        src.start()
        while not src.status().connected:
            time.sleep(0.01)
        rx.start()
        dec = GpsStreamDecoder(InterpreterConfig())
        t_end = time.monotonic() + 8.0
        while time.monotonic() < t_end:
            fixes = []
            for t, d in src.drain():
                fixes += dec.feed(d, t)
            now = time.monotonic_ns()
            fixes += dec.poll(now)
            for f in fixes:
                t0 = rx.t0_monotonic
                assert t0 is not None and f.utc_time_of_day_s is not None
                k = round((f.utc_time_of_day_s - 36000.0) * rate)  # start_utc is 10:00:00
                latencies.append(now / 1e9 - (t0 + k / rate))
            time.sleep(0.002)
    finally:
        if src is not None:
            src.stop()
        rx.close()
    steady = sorted(latencies[3:])  # after the structure is learned
    med = steady[len(steady) // 2]
    return [
        Figure("epoch_to_fix_median_ms", 1000.0 * med, "ms", baseline=1000.0 * wire_s,
               baseline_name="last byte on the wire (the floor)"),
        Figure("after_last_byte_median_ms", 1000.0 * (med - wire_s), "ms", baseline=50.0,
               baseline_name="old fixed 50 ms quiet gap at >= 38400 baud"),
        Figure("epochs_measured", float(len(latencies)), "1"),
    ]


@case("gps_serial_styles")
def bench_serial_styles() -> list[Figure]:
    """Every receiver style at serial speed with 150 ms stalls (stream time, in-process):
    fixes per epoch, and the delay after the epoch's last byte once the structure is learned."""
    out: list[Figure] = []
    stalls = [(k, 2, 0.15) for k in range(1, 60, 3)]
    for style in STYLES:
        baud = 38400 if style == "ublox_f9" else 9600
        cfg = SimReceiverConfig(style=style, baud=baud, seed=2, no_fix_periods=((20.0, 25.0),))
        chunks = serial_stream(CircleTruth(), 60.0, cfg, stalls)
        published = replay_serial(chunks, GpsStreamDecoder())
        last = {}
        for t, _ in chunks:
            last[int(t)] = t
        delays = sorted(t - last[round(f.utc_time_of_day_s - 36000.0)]
                        for t, f in published[3:] if f.utc_time_of_day_s is not None)
        out.append(Figure(f"{style}@{baud} fixes per epoch", len(published) / 60.0, "1",
                          goal="1"))
        out.append(Figure(f"{style}@{baud} delay after last byte p50",
                          1000.0 * max(0.0, delays[len(delays) // 2]), "ms", baseline=250.0,
                          baseline_name="quiet gap alone (initial 0.25 s)"))
    return out


@case("gps_geoid_lookup")
def bench_geoid() -> list[Figure]:
    """EGM2008 geoid separation: a lookup inside the cached ±1° window, and a window read."""
    from ins_gps_bridge.geoid import GeoidModel

    model = GeoidModel("egm2008")
    t0 = time.perf_counter()
    model.separation_m(47.3769, 8.5417)
    first = time.perf_counter() - t0
    n = 2000
    t0 = time.perf_counter()
    for i in range(n):
        model.separation_m(47.3769 + i * 1e-6, 8.5417)
    per = (time.perf_counter() - t0) / n
    model.close()
    return [Figure("window_read_ms", 1000.0 * first, "ms"),
            Figure("lookup_us", 1e6 * per, "us", goal="<< 1 fix period")]
