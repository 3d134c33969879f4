"""GPS-aided navigation on the project's simulated board (``ins_nav_core.aiding``).

The ``drive`` scenario (10 s at rest, then accelerations, 90° and 180° turns, a stop; 130 s)
at 300 Hz with a 1 Hz GPS (σ 1.5 m per axis, velocity σ 0.1 m/s) whose messages reach the core
0.1 s after their stamps, as on a live graph, over ``INS_BENCH_SEEDS`` seeds (default 5;
median of each figure): fused horizontal RMS against the raw fixes' (the baseline, same run),
the error 10 s and 30 s into a GPS outage (60–90 s), the share of 1 s epochs whose horizontal
error lies inside the 2σ ellipse, the error without any GPS 30 s and 60 s after the start of
navigation (the drive starts 5 s after it), and the core's cost per sample with aiding on (CPU time
including the roll-backs of the late measurements, the Python block loop and the rest
detector) against the same core with the paper preset (no aiding) on the same data.
No peer filter (pyins or similar) is run here yet.

``aiding_nogps_budget``: the no-GPS drive's error 30 s after the start of navigation with groups
of the board file's sensor errors switched off (zeroed in a copy of ``board_eth2000.yaml``) and
on a perfect IMU — where the error comes from.
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

import numpy as np

from benchcase import Figure, case

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "tests" / "nav"))

import navdata  # noqa: E402


def _run(seed: int, outage: tuple[float, float] | None, aided: bool = True,
         gps: bool = True) -> tuple[dict[str, float], float]:
    from ins_nav_core.core import NavCore
    from ins_sim.geodesy import geodetic_to_enu

    d = navdata.sim_board_imu("drive", 130.0, seed=seed, rest_s=10.0)
    fixes, vels = navdata.gps_measurements(d.truth, d.t_ns, seed=seed, outage_s=outage)
    if not gps:
        fixes, vels = [], []
    cfg = navdata.make_aided_config() if aided else navdata.make_config()
    core = NavCore(cfg, navdata.compensation())
    c0 = time.process_time()
    valid, out, cov = navdata.run_aided(core, d, fixes if aided else [], vels if aided else [],
                                        latency_s=0.1)
    cpu_us = (time.process_time() - c0) / len(d.t_ns) * 1e6
    if not aided:
        return {}, cpu_us
    off = (geodetic_to_enu(*core.aiding.datum, navdata.DATUM) if core.aiding.datum
           else np.zeros(3))
    err = out[:, 0:3] + off - d.truth.pos_n_m
    h = np.hypot(err[:, 0], err[:, 1])
    t = d.t_ns * 1e-9
    sel = valid & (t > 20.0)
    raw = np.array([geodetic_to_enu(f.lat_deg, f.lon_deg, f.alt_m, navdata.DATUM)
                    for f in fixes]).reshape(-1, 3)
    idx = np.searchsorted(d.t_ns, [f.t_ns for f in fixes])
    raw_h = np.hypot(*(raw[:, :2] - d.truth.pos_n_m[idx, :2]).T) if len(fixes) else h
    inside = []
    for i in np.flatnonzero(sel)[::300]:
        C = np.array([[cov[i, 0], cov[i, 1]], [cov[i, 6], cov[i, 7]]])
        inside.append(float(err[i, :2] @ np.linalg.solve(C, err[i, :2])) <= 6.18)
    res = {"fused_rms": float(np.sqrt(np.mean(h[sel] ** 2))),
           "raw_rms": float(np.sqrt(np.mean(raw_h ** 2))), "inside": float(np.mean(inside))}
    nav0 = t[np.argmax(valid)]  # start of navigation
    for at in (30.0, 60.0):
        res[f"h{at:.0f}"] = float(h[min(len(h) - 1, round((nav0 + at) * 300))])
    if outage:
        res["out10"] = float(h[round((outage[0] + 10) * 300)])
        res["out30"] = float(h[round(outage[1] * 300) - 1])
        res["back10"] = float(h[round((outage[1] + 10) * 300)])
    return res, cpu_us


@case("aiding_drive_gps")
def aiding_drive_gps() -> list[Figure]:
    seeds = range(int(os.environ.get("INS_BENCH_SEEDS", "5")))
    runs = [_run(s, None) for s in seeds]
    outs = [_run(s, (60.0, 90.0)) for s in seeds]
    plain = [_run(s, None, aided=False)[1] for s in seeds]
    nogps = [_run(s, None, gps=False) for s in seeds]
    med = lambda k, rs: float(np.median([r[0][k] for r in rs]))  # noqa: E731
    return [
        Figure("fused horizontal RMS (drive, GPS 1 Hz σ 1.5 m)", med("fused_rms", runs), "m",
               med("raw_rms", runs), "raw GPS fixes", "< 1.5 m, < raw"),
        Figure("share of epochs inside the 2σ ellipse", med("inside", runs), "",
               None, "", "0.85 .. 0.99"),
        Figure("outage: error 10 s in", med("out10", outs), "m", None, "", "< 3 m"),
        Figure("outage: error 30 s in", med("out30", outs), "m", None, "", "< 15 m"),
        Figure("outage: error 10 s after the GPS returns", med("back10", outs), "m", None, "",
               "< 3 m"),
        Figure("no GPS, driving: error 30 s after the start of navigation", med("h30", nogps),
               "m", None, "", "< 3 m"),
        Figure("no GPS, driving: error 60 s after the start of navigation", med("h60", nogps),
               "m", None, "", "< 30 m"),
        Figure("core CPU per sample, aiding on (incl. roll-backs)",
               float(np.median([r[1] for r in runs])), "µs", float(np.median(plain)),
               "paper preset, same data", "≤ 15 µs"),
    ]


# Error groups of the board file zeroed for the no-GPS budget (every sensor's keys of that name).
_BUDGET = {
    "the board as it is": (),
    "without white noise (no dither of the 12-bit steps)": ("noise_density",),
    "without turn-on offsets, scale factors, misalignment, non-linearity": (
        "turn_on_bias_sigma", "scale_factor_sigma", "misalignment_sigma_deg", "nonlinearity_fs"),
    "without bias instability": ("bias_instability_sigma",),
    "every sensor error off (12-bit steps and filters only)": (
        "noise_density", "bias_instability_sigma", "scale_factor_sigma", "turn_on_bias_sigma",
        "misalignment_sigma_deg", "nonlinearity_fs", "temp_static_ticks_per_c",
        "temp_dynamic_ticks_per_c_s", "scale_factor_tempco_per_c", "noise_c"),
}


def _nogps_h30(seed: int, board: Path | None) -> float:
    """Horizontal error 30 s after the start of navigation, no GPS, the defaults; ``board``
    None: a perfect IMU (the trajectory's own specific force and rate)."""
    from ins_nav_core.core import NavCore

    if board is None:
        d = navdata.perfect_imu(navdata.make_trajectory("drive", rest_s=10.0), 70.0)
        d.temp_c = np.full(len(d.t_ns), 25.0)
    else:
        saved, navdata.BOARD_YAML = navdata.BOARD_YAML, board
        try:
            d = navdata.sim_board_imu("drive", 70.0, seed=seed, rest_s=10.0)
        finally:
            navdata.BOARD_YAML = saved
    core = NavCore(navdata.make_aided_config(), navdata.compensation())
    valid, out, _cov = navdata.run_aided(core, d, [], [], latency_s=0.1)
    assert d.truth is not None
    h = np.hypot(*(out[:, 0:2] - d.truth.pos_n_m[:, 0:2]).T)
    t = d.t_ns * 1e-9
    return float(h[round((t[np.argmax(valid)] + 30.0) * 300)])


@case("aiding_nogps_budget")
def aiding_nogps_budget() -> list[Figure]:
    """Where the no-GPS drive error comes from: the same drive with groups of the board's
    errors switched off in its board file, and on a perfect IMU."""
    import re
    import tempfile

    seeds = range(int(os.environ.get("INS_BENCH_SEEDS", "5")))
    text = Path(navdata.BOARD_YAML).read_text()
    figs = []
    with tempfile.TemporaryDirectory() as tmp:
        for i, (label, keys) in enumerate(_BUDGET.items()):
            board = Path(tmp) / f"board{i}.yaml"
            t = text
            for key in keys:
                t = re.sub(rf"(\n\s+{key}:\s*)[-0-9.e]+", r"\g<1>0.0", t)
            board.write_text(t)
            figs.append(Figure(f"no GPS, 30 s: {label}",
                               float(np.median([_nogps_h30(s, board) for s in seeds])), "m",
                               None, "", "< 3 m" if not keys else ""))
    figs.append(Figure("no GPS, 30 s: a perfect IMU (the trajectory's own values)",
                       _nogps_h30(0, None), "m", None, "", ""))
    return figs
