"""Attitude against the AHRS filters users already have (issue 17): ahrs' Madgwick and Mahony.

The same simulated-board data (``ins_daq_driver.sim_source`` offline, 300 Hz, the paper's sensor
errors, quantised; ``INS_BENCH_SEEDS`` seeds, median) go through the project's navigation core —
the defaults (``config/strapdown_node.yaml``, no GPS) and the paper's presets — and through
``ahrs.filters.Madgwick`` and ``ahrs.filters.Mahony`` (the package's default gains) started with
what ours starts with: the tilt the accelerometers show over the initialisation window (heading
from the truth; the figure leaves heading out). The same filters started from the true attitude,
information no filter on a real board has, are shown beside them ("from the true attitude"; before
24 Dec these were the only ahrs figures). Figure: the RMS of the tilt error (angle between the
estimated and the true vertical, heading left out) from the end of the initialisation window to the
end. Scenarios: static_level (60 s), static_tilted (60 s at bank 5°, pitch 10°: set down tilted),
gyrating (60 s, ±70°), turntable (60 s, 30°/s about the vertical), drive (130 s). Started from the
true attitude, the ahrs filters on a still board drift toward what the accelerometer offsets show,
and away from it by what their uncorrected gyro offsets push. Static scenarios also show the tilt
of the accelerometers' mean vertical: at rest a tilt and an accelerometer offset cannot be told
apart, so this is the floor of any filter without GPS. Each scenario also gives the worst seed.

    INS_BENCH_SEEDS=5 python bench/run.py -k 'ahrs_*'
"""

from __future__ import annotations

import math
import os
import sys
from pathlib import Path
from typing import Any

import numpy as np

from benchcase import Figure, case

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "tests" / "nav"))

import navdata  # noqa: E402

SCENARIOS = {"static_level": 60.0, "static_tilted": 60.0, "gyrating": 60.0, "turntable": 60.0,
             "drive": 130.0}
OURS = {"defaults": {}, "paper_regulated": {"righting": True},
        "paper_unregulated": {"righting": False}}


def _up_body_from_quat(q: Any) -> Any:
    """Third row of the rotation matrix of (w, x, y, z) quaternions: the ENU 'up' in body axes
    when q rotates body vectors into the earth frame."""
    w, x, y, z = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    return np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1)


def _tilt_err_deg(up_est: Any, up_true: Any) -> Any:
    c = np.einsum("ni,ni->n", up_est, up_true) / (
        np.linalg.norm(up_est, axis=1) * np.linalg.norm(up_true, axis=1))
    return np.degrees(np.arccos(np.clip(c, -1.0, 1.0)))


def _with_up(q: Any, up_b: Any) -> Any:
    """The attitude ``q`` (w, x, y, z; body → earth) turned about a body axis by the smallest
    rotation that makes its up (in body axes) point along ``up_b``: heading kept, tilt from
    ``up_b``."""
    from ins_nav_core.attitude import quat_multiply

    u = _up_body_from_quat(np.asarray(q, dtype=float)[None, :])[0]
    a = np.asarray(up_b, dtype=float) / np.linalg.norm(up_b)
    axis = np.cross(u, a)
    s, c = np.linalg.norm(axis), float(np.dot(u, a))
    if s < 1e-15:
        return np.asarray(q, dtype=float)
    half = 0.5 * math.atan2(s, c)
    # q ⊗ conj(r), r the body rotation taking u to a: up_body(q ⊗ r*) = R·u = a
    r = np.concatenate([[math.cos(half)], -math.sin(half) * axis / s])
    return np.array(quat_multiply(tuple(map(float, q)), tuple(map(float, r))))


def tilt_rms(scenario: str, seed: int) -> dict[str, float]:
    """Tilt RMS (degrees) per filter for one run."""
    from ahrs.filters import Madgwick, Mahony

    from ins_nav_core.core import NavCore

    d = navdata.sim_board_imu(scenario, SCENARIOS[scenario], seed=seed, rest_s=10.0)
    assert d.truth is not None
    up_true = _up_body_from_quat(d.truth.quat_nb)
    res: dict[str, float] = {}
    start = None
    for name, over in OURS.items():
        cfg = (navdata.make_aided_config() if name == "defaults"
               else navdata.make_config(**over))
        core = NavCore(cfg, navdata.compensation())
        valid, out, _ = navdata.run_aided(core, d, [], [], latency_s=0.1)
        i0 = int(np.argmax(valid))
        start = i0 if start is None else max(start, i0)
        err = _tilt_err_deg(_up_body_from_quat(out[:, 9:13]), up_true)
        res[name] = float(np.sqrt(np.mean(err[valid][err[valid] == err[valid]] ** 2)))
    assert start is not None
    q_true = d.truth.quat_nb[0]
    # as ours: the vertical the accelerometers show over the initialisation window
    q_window = _with_up(q_true, d.accel[:start].mean(axis=0))
    for name, cls in (("madgwick", Madgwick), ("mahony", Mahony)):
        for suffix, q0 in (("", q_window), (" from the true attitude", q_true)):
            f = cls(gyr=d.rate, acc=d.accel, frequency=300.0, q0=q0)
            err = _tilt_err_deg(_up_body_from_quat(np.asarray(f.Q)), up_true)
            res[name + suffix] = float(np.sqrt(np.mean(err[start:] ** 2)))
    if scenario.startswith("static"):
        # the vertical the accelerometers show at rest (mean over the run): what any filter
        # without GPS converges to, since at rest a tilt and an accelerometer offset look alike
        res["accelerometer vertical"] = float(_tilt_err_deg(
            d.accel.mean(axis=0)[None, :], up_true[:1])[0])
    return res


def _figures(scenario: str) -> list[Figure]:
    seeds = range(int(os.environ.get("INS_BENCH_SEEDS", "3")))
    runs = [tilt_rms(scenario, s) for s in seeds]
    med = {k: float(np.median([r[k] for r in runs])) for k in runs[0]}
    best = min(med["madgwick"], med["mahony"])
    peer = "madgwick" if med["madgwick"] <= med["mahony"] else "mahony"
    figs = [Figure(f"{scenario}: tilt RMS, {k}", v, "deg", best if k in OURS else None,
                   f"ahrs {peer} (better of the two)" if k in OURS else "",
                   "≤ the better AHRS" if k == "defaults" else "")
            for k, v in med.items()]
    for k in ("defaults", "madgwick", "mahony"):
        figs.append(Figure(f"{scenario}: tilt RMS of the worst seed, {k}",
                           max(r[k] for r in runs), "deg"))
    return figs


@case("ahrs_static_level")
def ahrs_static_level() -> list[Figure]:
    """Tilt RMS at rest, 60 s: ours vs ahrs Madgwick/Mahony."""
    return _figures("static_level")


@case("ahrs_static_tilted")
def ahrs_static_tilted() -> list[Figure]:
    """Tilt RMS at rest on a board set down tilted, 60 s: ours vs ahrs Madgwick/Mahony."""
    return _figures("static_tilted")


@case("ahrs_gyrating")
def ahrs_gyrating() -> list[Figure]:
    """Tilt RMS gyrating ±70° about a fixed point: ours vs ahrs Madgwick/Mahony."""
    return _figures("gyrating")


@case("ahrs_turntable")
def ahrs_turntable() -> list[Figure]:
    """Tilt RMS on a turntable (30°/s about the vertical): ours vs ahrs Madgwick/Mahony."""
    return _figures("turntable")


@case("ahrs_drive")
def ahrs_drive() -> list[Figure]:
    """Tilt RMS on the drive (no GPS): ours vs ahrs Madgwick/Mahony."""
    return _figures("drive")


if __name__ == "__main__":
    for sc in sys.argv[1:] or list(SCENARIOS):
        runs = [tilt_rms(sc, s) for s in range(2)]
        print(sc, {k: round(float(np.median([r[k] for r in runs])), 3) for k in runs[0]})
