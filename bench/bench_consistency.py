"""Does the published covariance tell the truth? Scenario × configuration table (issue 17).

The simulated board (``ins_daq_driver.sim_source`` offline, the paper's sensor errors, quantised)
in every scenario of ``ins_sim`` that the project claims (static_level, static_tilted,
gyrating, turntable, drive) and every configuration a user gets by name: the defaults
(``config/strapdown_node.yaml``) with and without a 1 Hz GPS (σ 1.5 m, 0.1 s late, as on a
live graph), and the paper's presets (``paper_unregulated``: righting off, ``paper_regulated``:
the paper's accel-gated righting). Each run navigates from the initialisation at rest; every
1 s epoch after it is compared with the truth:

- tilt: the attitude error's east/north components φ_e, φ_n against the published 2×2 of the
  pose covariance (χ² ≤ 6.18 is inside the 2σ ellipse); heading: φ_u against its σ;
- horizontal position against the published 2×2 (GPS runs: in the datum's frame).

Reported per (scenario, configuration), pooled over the seeds (the average over Monte-Carlo
runs of a consistency test; until 24 Dec the median over seeds of each run's figures): the share
of all epochs inside 2σ and the ratio of the published σ (RMS over all epochs) to the real RMS
error, for tilt, heading and position. With the truth drawn per seed, one run's error is one
draw, so one run's share is near 0 or 1 and only the pool says how often 2σ holds.
The goal (issue 17): share 0.80–0.99 and ratio ≤ 4 everywhere. Run:

    INS_BENCH_SEEDS=5 python bench/run.py -k nav_consistency
    python bench/bench_consistency.py [--seeds 5] [--scenario drive] [--truth assumed]

The truth's unknowns (``INS_BENCH_TRUTH``, default ``drawn``). A consistency check in the
Monte-Carlo sense (Bar-Shalom's NEES) draws the truth from the prior the filter states: a filter
that carries σ = 5° of heading is honest when the heading it was told is off by N(0, 5°), not
when it is exactly right. The simulated board already draws its zero offsets, scale factors and
misalignments per seed; ``drawn`` (the default) draws the rest per seed as well, from the
configuration's own ``init_heading_stddev_deg`` and ``init_tilt_stddev_deg``, with a generator
seeded by the seed alone (the same standard-normal draw for every configuration of a seed):

- the truth's initial heading is ``initial_heading_deg`` + N(0, init_heading_stddev) (the
  trajectory's ``initial_yaw_rad``; the filter is still told ``initial_heading_deg``), in every
  scenario;
- static_level: the table is tilted by N(0, init_tilt_stddev) in bank and in pitch (every
  configuration takes it for level: ``assume_level``, a tilt below ``level_tolerance_deg``).
  static_tilted keeps its 10° / 5° (the defaults level it from gravity, whose prior is the
  accelerometer offsets the board draws; the presets book the tilt gravity shows as
  uncertainty), and the moving scenarios start level (``make_trajectory`` has no tilt for them).

The paper presets state no prior of their own (the paper has no filter; ``presets/*.yaml`` set
neither key): the covariance they publish starts from the node defaults' 1° and 5°, so those
are drawn for them. ``INS_BENCH_TRUTH=assumed`` is the old test: the truth exactly what the
filter assumes (the table exactly level, the heading exactly ``initial_heading_deg``), where the
real error of those states is ~0 by construction and σ/error measures only the prior.

``INS_BENCH_BOARD=board_eth2000_table4.yaml`` simulates another board file of ``config/`` (the
default is the board file ``daq_node`` uses, ``board_eth2000.yaml``).
"""

from __future__ import annotations

import argparse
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

if os.environ.get("INS_BENCH_BOARD"):
    navdata.BOARD_YAML = HERE.parent / "config" / os.environ["INS_BENCH_BOARD"]

SCENARIOS = {"static_level": 60.0, "static_tilted": 60.0, "gyrating": 60.0,
             "turntable": 60.0, "drive": 130.0}
CONFIGS = ("defaults+gps", "defaults", "paper_regulated", "paper_unregulated")
KINDS = ("tilt", "heading", "position")


def _config(name: str) -> Any:
    if name.startswith("defaults"):
        return navdata.make_aided_config()
    return navdata.make_config(righting=(name == "paper_regulated"))


TRUTHS = ("drawn", "assumed")


def truth_mode() -> str:
    mode = os.environ.get("INS_BENCH_TRUTH", "drawn")
    if mode not in TRUTHS:
        raise ValueError(f"INS_BENCH_TRUTH must be one of {', '.join(TRUTHS)}, not {mode!r}")
    return mode


def truth(scenario: str, cfg: Any, seed: int, mode: str) -> tuple[str, dict[str, float]]:
    """The trajectory (name, make_trajectory options) the board runs for ``cfg`` and ``seed``:
    the truth the filter assumes (``assumed``) or one drawn from the prior it states."""
    heading = math.radians(cfg.initial_heading_deg)
    if mode == "assumed":
        return scenario, {"initial_yaw_rad": heading}
    z = np.random.default_rng([seed, 17]).standard_normal(3)  # apart from the board's stream
    ec = cfg.errors
    opts = {"initial_yaw_rad": heading + float(z[0]) * ec.init_heading_stddev_rad}
    if scenario == "static_level":
        tilt = math.degrees(ec.init_tilt_stddev_rad)
        return "static_tilted", {**opts, "tilt_bank_deg": float(z[1]) * tilt,
                                 "tilt_pitch_deg": float(z[2]) * tilt}
    return scenario, opts


def run_one(scenario: str, config: str, seed: int,
            mode: str = "drawn") -> dict[str, tuple[float, float]]:
    """{kind: (share inside 2σ, published σ / real RMS error)} for one run."""
    from ins_nav_core.core import NavCore
    from ins_sim.geodesy import geodetic_to_enu

    cfg = _config(config)
    name, opts = truth(scenario, cfg, seed, mode)
    d = navdata.sim_board_imu(name, SCENARIOS[scenario], seed=seed, rest_s=10.0, **opts)
    gps = config.endswith("+gps")
    fixes, vels = (navdata.gps_measurements(d.truth, d.t_ns, seed=seed) if gps else ([], []))
    core = NavCore(cfg, navdata.compensation())
    valid, out, cov = navdata.run_aided(core, d, fixes, vels, latency_s=0.1)
    assert d.truth is not None
    off = (geodetic_to_enu(*core.aiding.datum, navdata.DATUM) if gps and core.aiding.datum
           else np.zeros(3))
    t = d.t_ns * 1e-9
    start = t[np.argmax(valid)] + 1.0 if valid.any() else np.inf
    rate = round(1.0 / (t[1] - t[0]))
    idx = np.flatnonzero(valid & (t >= start))[::rate]
    if len(idx) == 0:
        return {k: (float("nan"), float("nan"), float("nan")) for k in KINDS}
    c_est = navdata.quat_to_c(out[idx, 9:13])
    c_true = navdata.quat_to_c(d.truth.quat_nb[idx])
    dc = c_true @ np.swapaxes(c_est, 1, 2)  # ≈ I + [φ×]
    phi = 0.5 * np.stack([dc[:, 2, 1] - dc[:, 1, 2], dc[:, 0, 2] - dc[:, 2, 0],
                          dc[:, 1, 0] - dc[:, 0, 1]], -1)
    pos_err = out[idx, 0:3] + off - d.truth.pos_n_m[idx]
    pose = cov[idx, 0:36].reshape(-1, 6, 6)
    res: dict[str, tuple[float, float, float]] = {}
    for kind, err, blk in (("tilt", phi[:, :2], pose[:, 3:5, 3:5]),
                           ("heading", phi[:, 2:3], pose[:, 5:6, 5:6]),
                           ("position", pos_err[:, :2], pose[:, 0:2, 0:2])):
        chi2 = np.einsum("ni,ni->n", err, np.linalg.solve(blk, err[..., None])[..., 0])
        limit = 6.18 if err.shape[1] == 2 else 4.0
        res[kind] = (float(np.mean(chi2 <= limit)),
                     float(np.mean(np.trace(blk, axis1=1, axis2=2))),  # mean published σ²
                     float(np.mean(np.sum(err ** 2, axis=1))))  # mean squared error
    return res


def table(seeds: int, scenarios: list[str], mode: str = "drawn"
          ) -> dict[tuple[str, str], dict[str, tuple[float, float]]]:
    """Per (scenario, configuration), pooled over the seeds (every run has the same epochs):
    the share of all epochs inside 2σ, and the RMS published σ over the RMS real error."""
    out = {}
    for sc in scenarios:
        for cf in CONFIGS:
            runs = [run_one(sc, cf, s, mode) for s in range(seeds)]
            out[(sc, cf)] = {k: (float(np.mean([r[k][0] for r in runs])),
                                 math.sqrt(sum(r[k][1] for r in runs)
                                           / max(sum(r[k][2] for r in runs), 1e-24)))
                             for k in KINDS}
    return out


def print_table(tab: dict[tuple[str, str], dict[str, tuple[float, float]]]) -> None:
    print(f"{'scenario':14s} {'configuration':18s} " + " ".join(
        f"{k + ' in2σ':>13s} {k + ' σ/err':>13s}" for k in KINDS))
    for (sc, cf), r in tab.items():
        print(f"{sc:14s} {cf:18s} " + " ".join(
            f"{r[k][0]:13.2f} {r[k][1]:13.2f}" for k in KINDS))


@case("nav_consistency")
def nav_consistency() -> list[Figure]:
    """Covariance honesty: share inside 2σ and σ/real error over scenarios × configurations."""
    seeds = int(os.environ.get("INS_BENCH_SEEDS", "3"))
    mode = truth_mode()
    tab = table(seeds, list(SCENARIOS), mode)
    print(f"truth: {mode}")
    print_table(tab)
    figs = []
    for kind in KINDS:
        shares = [r[kind][0] for r in tab.values()]
        ratios = [r[kind][1] for r in tab.values()]
        figs.append(Figure(f"{kind}: lowest share inside 2σ (all scenarios × configs)",
                           float(np.nanmin(shares)), "", None, "", "≥ 0.80"))
        figs.append(Figure(f"{kind}: highest share inside 2σ", float(np.nanmax(shares)), "",
                           None, "", "≤ 0.99"))
        figs.append(Figure(f"{kind}: largest published σ / real RMS error",
                           float(np.nanmax(ratios)), "", None, "", "≤ 4"))
    return figs


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--scenario", action="append", choices=list(SCENARIOS))
    ap.add_argument("--truth", choices=TRUTHS, default=None,
                    help="drawn from the filter's priors (default) or as assumed "
                         "(default: INS_BENCH_TRUTH, else drawn)")
    a = ap.parse_args()
    print_table(table(a.seeds, a.scenario or list(SCENARIOS), a.truth or truth_mode()))
