"""Paper Table 4 from the live simulated board (issue 17 item 5): ``daq_node -p backend:=sim -p
board_file:=board_eth2000_table4.yaml`` at 300 Hz, static_level, recorded by ``ins record`` for N
minutes, then ``ins allan --json`` on the bag and the paper's unregulated drift (tilt and heading 30
s and 60 s after a 5 s start-up mean, ``tests/daq/table4.py``) over every consecutive 65 s window of
the recording.

The baseline of every figure is the paper's value: Table 4 for the drift, the ENV05's 0.1 °/s
resolution (§7.3.1) for its white noise, and for the rest the figures the board file derives
from Table 4 (``config/board_eth2000_table4.yaml``, comment above ``sensors:``). Run::

    INS_BENCH_TABLE4_MIN=30 INS_BENCH_TABLE4_SEED=0 python bench/run.py -k daq_table4_live

(defaults: 30 min, seed 0; the ENC03's Gauss–Markov bump sits at τ ≈ 200 s, so ``ins allan``
reads it only from recordings of about 20 min or more; the ENV05's at τ ≈ 560 s needs hours —
below that it reports the floor.)

``nav_table4_live``: Tables 4 and 5 through the whole live graph (``daq_node`` on the same
board file → ``strapdown_node`` in the paper's mode, no preroll, no GPS), as a user runs it:
``ins demo --scenario static_level --duration 65 --no-gps --preset paper_unregulated`` (Table
4: tilt and heading 30 s and 60 s after the initialisation) and ``--preset paper_regulated``
(Table 5: horizontal position), ``--param daq_node.board_file=board_eth2000_table4.yaml``,
seeds 0 … N−1, errors from the bag against the simulated truth (``ins report``'s table)::

    INS_BENCH_SEEDS=5 python bench/run.py -k nav_table4_live
"""

from __future__ import annotations

import json
import math
import os
import sys
import tempfile
import time
from collections.abc import Iterable
from pathlib import Path

import numpy as np

from benchcase import Figure, case
from harness import ProcessManager, repo_root

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests" / "daq"))

import table4

AXES = ("x", "y", "z")


def _record(minutes: float, seed: int, tmp: Path) -> Path:
    procs = ProcessManager(repo_root() / "ros2_ws" / "install", tmp / "logs")
    bag = tmp / "static.mcap"
    seconds = minutes * 60.0
    try:
        rec = procs.start_cmd(
            [str(procs.executable("ins_bringup", "ins")), "record", "-o", str(bag),
             "--max-duration", f"{seconds + 5.0:.1f}", "/imu/data_raw", "/imu/temperature",
             "/imu/board_calibration"], name="record")
        procs.start("ins_daq_driver", "daq_node",
                    ["--ros-args", "-p", "backend:=sim", "-p", "rate_hz:=300.0",
                     "-p", f"sim_seed:={seed}", "-p", "sim_scenario:=static_level",
                     "-p", f"board_file:={table4.BOARD_FILE}"])
        deadline = time.monotonic() + seconds + 180.0
        while rec.running() and time.monotonic() < deadline:
            time.sleep(1.0)
        if rec.running():
            raise RuntimeError("ins record did not stop after --max-duration: "
                               + rec.output()[-500:])
    finally:
        procs.stop_all()
    return bag


def _allan_json(bag: Path, tmp: Path) -> dict[str, list[float]]:
    procs = ProcessManager(repo_root() / "ros2_ws" / "install", tmp / "logs")
    p = procs.start_cmd([str(procs.executable("ins_bringup", "ins")), "allan", str(bag),
                         "--json"], name="allan")
    try:
        p.popen.wait(timeout=900)
    finally:
        procs.stop_all()
    for line in reversed(p.output().splitlines()):
        if line.startswith("{"):
            out: dict[str, list[float]] = json.loads(line)
            return out
    raise RuntimeError("ins allan gave no JSON: " + p.output()[-800:])


def _implied_b_deg_h(sensor: str) -> float:
    """Bias instability ``ins allan`` reads at a Gauss–Markov bump: 0.62·σ_b / 0.664."""
    s = table4.board().sensors[sensor]
    return 0.62 * s.bias_instability_sigma / 0.664 * 3600.0


@case("daq_table4_live")
def table4_live() -> Iterable[Figure]:
    """Paper Table 4 and the board's noise figures from N minutes of the live simulated board."""
    from ins_calib.recording import load_recording

    minutes = float(os.environ.get("INS_BENCH_TABLE4_MIN", "30"))
    seed = int(os.environ.get("INS_BENCH_TABLE4_SEED", "0"))
    with tempfile.TemporaryDirectory(prefix="bench_table4_") as d:
        tmp = Path(d)
        bag = _record(minutes, seed, tmp)
        rec = load_recording(bag)
        allan = _allan_json(bag, tmp)
    rate_hz = 300.0
    rate = rec.rate_b_rad_s
    yield Figure("recorded duration", rec.duration_s / 60.0, "min", goal=f"{minutes:g}")
    yield Figure("imu/data_raw samples missing in the bag",
                 float(_missing_samples(rec.t_s, rate_hz)), "samples", goal="0")
    b = table4.board()
    lsb = table4.gyro_lsb_rad_s(b)
    rms = table4.white_rms_lsb(rate, rate_hz, lsb)
    for k, sensor in enumerate(table4.GYRO_SENSORS):
        ax = AXES[k]
        nd = table4.IMPLIED[sensor]["noise_density"]
        base_rms = nd * math.sqrt(1.11 * (50.0 if sensor == "enc03" else 25.0))
        yield Figure(f"gyro {ax} ({sensor}) white noise rms", float(rms[k]), "LSB",
                     baseline=base_rms / math.degrees(lsb[k]),
                     baseline_name="paper resolution 0.1 °/s" if sensor == "env05"
                     else "board file, from Table 4", goal="> 1")
        yield Figure(f"gyro {ax} ({sensor}) ARW (ins allan)", allan["gyro_arw_deg_sqrt_h"][k],
                     "°/√h", baseline=nd / math.sqrt(2.0) * 60.0,
                     baseline_name="implied by the paper (ND/√2)", goal="within 15 %")
        ad30 = table4.adev_at(np.degrees(rate[:, k]) * 3600.0, rate_hz, 30.0)
        yield Figure(f"gyro {ax} ({sensor}) Allan deviation at τ = 30 s", ad30, "°/h",
                     baseline=table4.IMPLIED[sensor]["adev_30s_deg_h"],
                     baseline_name="implied by Table 4", goal="within ×1.5")
        yield Figure(f"gyro {ax} ({sensor}) bias instability (ins allan)",
                     allan["gyro_bias_instability_deg_h"][k], "°/h",
                     baseline=_implied_b_deg_h(sensor),
                     baseline_name="Table 4's Gauss–Markov bias, read at its bump",
                     goal="within 30 % (at the bump)")
    runs = table4.window_drifts(rate, rate_hz)
    med = table4.median_drift(runs)
    for key, paper in table4.TABLE4.items():
        yield Figure(f"{key.replace('_', ' ')} drift, median of {len(runs)} windows of 65 s",
                     med[key], "°", baseline=paper, baseline_name="paper Table 4 (300 Hz)",
                     goal="within ×2")


def _demo_rows(preset: str, seed: int, tmp: Path) -> dict[str, float]:
    """One ``ins demo`` run on the Table 4 board in a paper preset: its drift at 30 and 60 s."""
    from ins_bringup import report
    from ins_bringup.summary import drift_rows

    out = tmp / f"{preset}_{seed}"
    procs = ProcessManager(repo_root() / "ros2_ws" / "install", tmp / "logs")
    p = procs.start_cmd(
        [str(procs.executable("ins_bringup", "ins")), "demo", "--scenario", "static_level",
         "--duration", "65", "--seed", str(seed), "--no-gps", "--no-cockpit", "--no-replay",
         "--preset", preset, "--param", f"daq_node.board_file={table4.BOARD_FILE}",
         "--output", str(out)], name=f"demo_{preset}_{seed}")
    try:
        p.popen.wait(timeout=600)
    finally:
        procs.stop_all()
    if p.popen.returncode != 0:
        raise RuntimeError(f"ins demo failed: {p.output()[-800:]}")
    from ins_calib.recording import load_recording

    bag = out / "run.mcap"
    rows = drift_rows(report.run_data(report.load_recording(bag)))
    res: dict[str, float] = {"missing": float(_missing_samples(load_recording(bag).t_s, 300.0))}
    for r in rows:
        at = f"{r.at_s:.0f}s"
        res[f"tilt_{at}"], res[f"heading_{at}"] = r.tilt_deg, abs(r.heading_deg)
        res[f"position_{at}"] = r.horiz_m
    print(f"  {preset} seed {seed}: " + ", ".join(f"{k} {v:.2f}" for k, v in res.items()),
          flush=True)
    return res


def _missing_samples(t_s: np.ndarray, rate_hz: float) -> int:
    """IMU samples a recording lacks between its first and last (the simulated stamps are
    regular)."""
    return round(float(t_s[-1] - t_s[0]) * rate_hz) + 1 - len(t_s)


TABLE5 = {"position_30s": 8.0, "position_60s": 40.0}


@case("nav_table4_live")
def nav_table4_live() -> Iterable[Figure]:
    """Paper Tables 4 and 5 live (daq_node → strapdown_node, no preroll) on the Table 4 board."""
    seeds = int(os.environ.get("INS_BENCH_SEEDS", "5"))
    with tempfile.TemporaryDirectory(prefix="bench_table4_nav_") as d:
        tmp = Path(d)
        for preset, paper, name in (("paper_unregulated", table4.TABLE4, "Table 4"),
                                    ("paper_regulated", TABLE5, "Table 5")):
            runs = [_demo_rows(preset, s, tmp) for s in range(seeds)]
            yield Figure(f"{preset}: imu/data_raw samples missing in the bags (all seeds)",
                         sum(r["missing"] for r in runs), "samples", goal="0")
            for key, value in paper.items():
                vals = [r[key] for r in runs if key in r]
                unit = "m" if key.startswith("position") else "°"
                yield Figure(f"{preset}: {key.replace('_', ' ')}, median of {len(vals)} "
                             f"seeds (range {min(vals):.2f}–{max(vals):.2f})",
                             float(np.median(vals)), unit, baseline=value,
                             baseline_name=f"paper {name} (300 Hz)", goal="within ×2")
