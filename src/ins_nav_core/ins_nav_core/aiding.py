"""GPS-aided navigation: a loosely coupled, closed-loop error-state Kalman filter (pure).

The filter runs on the 18 error states the core already propagates
(:mod:`ins_nav_core.errors_model`: δp, δv, φ, δb_a, δb_g, δs_g, true − estimated); each update's
correction is fed back into the solution and the sensor offsets at once
(:func:`ins_nav_core.step.apply_correction`) and the error state restarts at zero.

Measurements (all at their own stamp):

- **GPS position** (``gps/fix``): WGS-84 geodetic → ENU of the datum; h(x) = p + v·Δt + C_nb·l
  (l = antenna lever arm in ``imu_link``, Δt from the last sample to the fix), so
  H = [I, Δt·I, −[(C_nb·l)×], 0, 0, 0]; R from the message (DIAGONAL_KNOWN, KNOWN, APPROXIMATED as
  given; UNKNOWN → ``gps_unknown_sigma_m``).
- **GPS velocity** (``gps/vel``, ENU): H = [0, I, 0, 0, 0, 0], R from the message.
- **Zero velocity and zero angular rate** (ZUPT/ZARU) when the rest detector fires: the
  standard deviations of the raw accelerometers and gyros over ``rest_window_s`` are below their
  thresholds, the mean corrected specific force vertical within
  ``rest_max_horizontal_accel_m_s2`` (+ 3 g·σ of the tilt; a car braking smoothly to a stop is
  quiet too), the mean corrected rate below ``rest_max_rate_rad_s`` (a turntable at constant
  rate is quiet too) and the estimated speed below ``rest_max_speed_m_s`` (a car at constant
  speed on a smooth road is quiet too). ZARU: the corrected rate at rest is the gyro offset
  error (y = ω̂ = δb_g, H = [0, 0, 0, 0, I, 0]). With ``righting_gate: rest`` the righting loop
  is held off unless the detector says rest (motion is no longer taken for tilt); with
  ``innovation`` (the default) the detector's rest also opens the loop's innovation gate.
- **Coarse heading from the GPS course** at the first motion above ``heading_min_speed_m_s``
  (the forward axis is taken along the ground track): the attitude is turned about the
  vertical by the difference, so a wrong ``initial_heading_deg`` (even by 180°) is fixed; the
  filter refines the heading from the velocity updates in accelerations and turns.

Gating: an update whose normalised innovation squared rᵀS⁻¹r exceeds ``gps_gate_chi2`` is
rejected and counted (never absorbed); after ``gps_max_rejections`` rejections in a row (the
solution drifted away during an outage, or a bad start) the position and velocity are reset
to the GPS and the reset counted. NO_FIX, non-finite values, zero or negative covariances,
fixes older than ``gps_max_age_s`` or more than ``gps_max_future_s`` ahead of the newest IMU
sample are ignored and counted.

Delayed measurements (the IMU runs ahead of a fix by the receiver's latency): **state history
and re-propagation**. Every ``step_s`` of IMU time the core snapshots its state record, P and
this object's state; the navigated samples of the last ``gps_max_age_s`` are kept. A
measurement stamped after the newest sample waits in a queue and is applied when the IMU
reaches its stamp; one stamped before it rolls the solution back to the snapshot before its
stamp and re-navigates the kept samples with every measurement of that span in stamp order. So
the solution does not depend on when a fix arrives (live == ``ins replay``), with the
temperature corrections, re-applied at the samples where they first applied (the events are
kept with the history).

Datum: ``odom`` keeps its origin at the position of initialisation; its geodetic position is
the ``datum`` parameter, else the mean of the fixes stamped inside the initialisation window,
else the first fix after it moved by the solution's position at that fix.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from ins_nav_core.aiding_gps import GpsUpdates
from ins_nav_core.aiding_history import Dynamic, StateHistory, order
from ins_nav_core.aiding_types import (
    COV_UNKNOWN,
    STATUS_NO_FIX,
    AidingConfig,
    AidingCounters,
    GpsFix,
    GpsVelocity,
)
from ins_nav_core.errors_model import N_ERR
from ins_nav_core.step import filter_update

if TYPE_CHECKING:
    from ins_nav_core.core import NavCore

__all__ = ["Aiding", "AidingConfig", "AidingCounters", "GpsFix", "GpsVelocity"]

Float = NDArray[np.float64]
class Aiding(GpsUpdates, StateHistory):
    """The filter's measurements, rest detector, datum and state history for one core (the GPS
    measurement models in :class:`~ins_nav_core.aiding_gps.GpsUpdates`, the history and
    roll-back in :class:`~ins_nav_core.aiding_history.StateHistory`)."""

    def __init__(self, config: AidingConfig, core: NavCore) -> None:
        self.config = config
        self.core = core
        self.counters = AidingCounters()
        self.datum: tuple[float, float, float] | None = None
        self._init_fixes: list[GpsFix] = []
        self._counting = True
        self.reset()

    # ------------------------------------------------------------------ lifecycle
    def reset(self) -> None:
        self.dyn = Dynamic()
        self._queue: list[tuple[int, int, Any]] = []  # (stamp, seq, measurement) not applied yet
        self._applied: list[tuple[int, int, Any]] = []  # applied, kept for re-propagation
        self._seq = 0
        self._rollback_to: int | None = None
        self._recount: set[int] = set()  # measurements re-applied by a roll-back: counted once
        self._rerun = False
        self._snaps: list[tuple[int, Any, Float, Dynamic, list[tuple[int, int, Any]]]] = []
        self._hist_t: list[NDArray[np.int64]] = []
        self._hist_imu: list[Float] = []
        # temperature corrections as applied (stamp, comp, t_temp_ns, has_temp, comp_on), so a
        # re-navigation applies each at the same sample as the first pass
        self.comp_events: list[tuple[int, Float, int, int, float]] = []
        self.datum = None if not self.config.datum else (
            float(self.config.datum[0]), float(self.config.datum[1]), float(self.config.datum[2]))
        self._init_fixes = []

    def on_initialised(self, t_ns: int) -> None:
        """The window ended with a solution at ``t_ns``: datum, history and steps start."""
        self.reset_history(t_ns)
        if self.datum is None and self._init_fixes:
            lat = float(np.mean([f.lat_deg for f in self._init_fixes]))
            lon = float(np.mean([f.lon_deg for f in self._init_fixes]))
            alt = float(np.mean([f.alt_m for f in self._init_fixes]))
            self.datum = (lat, lon, alt)
            # The datum is a mean of N noisy fixes: where the board is relative to it is
            # known to the fixes' covariance / N, not to init_pos_stddev_m (the GPS can only
            # pull the solution onto the truth if the covariance admits the datum's error).
            covs = [self._fix_cov(f) for f in self._init_fixes]
            P = self.core.errors.P
            P[0:3, :] = 0.0
            P[:, 0:3] = 0.0
            P[0:3, 0:3] = np.mean(covs, axis=0) / len(covs)
        self._init_fixes = []
        self._set_allowed()

    def reset_history(self, t_ns: int) -> None:
        self.dyn = Dynamic(next_step_ns=t_ns)
        self._queue = [m for m in self._queue if m[0] > t_ns]
        self._applied, self._snaps, self._hist_t, self._hist_imu = [], [], [], []
        self.comp_events = []

    # ------------------------------------------------------------------ measurements in
    def add_fix(self, fix: GpsFix) -> None:
        self.counters.fixes += 1
        if fix.status <= STATUS_NO_FIX:
            self.counters.rejected_no_fix += 1
            return
        cov = np.asarray(fix.cov_enu_m2, dtype=np.float64).reshape(3, 3)
        if fix.cov_type == COV_UNKNOWN:
            cov = np.eye(3) * self.config.gps_unknown_sigma_m ** 2
        ok = (math.isfinite(fix.lat_deg) and math.isfinite(fix.lon_deg)
              and math.isfinite(fix.alt_m) and abs(fix.lat_deg) <= 90.0
              and abs(fix.lon_deg) <= 180.0 and bool(np.isfinite(cov).all())
              and bool((np.diag(cov) > 0.0).all()))
        if not ok:
            self.counters.rejected_invalid += 1
            return
        from ins_nav_core.core import NavPhase

        if self.core.phase is NavPhase.INITIALISING:
            self._init_fixes.append(fix)
            return
        if not self.config.gps_aiding:
            return
        self._queue_measurement(fix.t_ns, fix)

    def add_velocity(self, vel: GpsVelocity) -> None:
        self.counters.velocities += 1
        cov = np.asarray(vel.cov_m2_s2, dtype=np.float64).reshape(3, 3)
        v = np.asarray(vel.vel_enu_m_s, dtype=np.float64)
        if not (np.isfinite(v).all() and np.isfinite(cov).all() and (np.diag(cov) > 0).all()):
            self.counters.rejected_invalid += 1
            return
        if not self.config.gps_aiding:
            return
        self._queue_measurement(vel.t_ns, vel)

    def _queue_measurement(self, t_ns: int, m: Any) -> None:
        from ins_nav_core.core import NavPhase

        core = self.core
        t_last = core.t_prev_ns
        if core.phase is not NavPhase.NAVIGATING or t_last is None:
            self.counters.rejected_not_navigating += 1
            return
        newest = max(t_last, core.t_received_ns or t_last)  # received, maybe not navigated
        if t_ns > newest + self.config.gps_max_future_s * 1e9:
            self.counters.rejected_future += 1
            return
        oldest = self._snaps[0][0] if self._snaps else t_last
        if t_ns < oldest or t_ns < t_last - self.config.gps_max_age_s * 1e9:
            self.counters.rejected_stale += 1
            return
        self._seq += 1
        item = (int(t_ns), self._seq, m)
        self._queue.append(item)
        self._queue.sort(key=order)
        if t_ns <= t_last:  # late: roll back before the next samples (once for all late ones)
            self._rollback_to = t_ns if self._rollback_to is None else min(self._rollback_to,
                                                                            t_ns)

    def note_temperature(self, t_ns: int) -> None:
        """The core applied a temperature of stamp ``t_ns`` (kept while it may be re-run)."""
        if not self._snaps:
            return
        s = self.core._st[0]
        self.comp_events.append((int(t_ns), s["comp"].copy(), int(s["t_temp_ns"]),
                                 int(s["has_temp"]), float(s["comp_on"])))

    def flush(self) -> None:
        """Do the roll-back that late measurements asked for (the core calls this before it
        navigates new samples or shows its solution)."""
        if self._rollback_to is not None:
            t_m, self._rollback_to = self._rollback_to, None
            self._rollback(t_m)

    # ------------------------------------------------------------------ the core's loop
    def next_stop_ns(self) -> int:
        """The compiled loop stops before the first sample at or after this stamp."""
        nxt = self.dyn.next_step_ns
        if self._queue:
            nxt = min(nxt, self._queue[0][0])
        return nxt

    def before_sample(self, t_ns: int) -> None:
        """Called before navigating the sample at ``t_ns`` (the state is at the previous one)."""
        d = self.dyn
        step_due = t_ns >= d.next_step_ns
        if step_due:  # before anything happens at this sample: a re-run repeats it all
            self._snapshot()
        while self._queue and self._queue[0][0] <= t_ns:
            item = self._queue.pop(0)
            self._counting = item[1] not in self._recount
            self._apply(item)
            self._recount.discard(item[1])
            self._applied.append(item)
        if step_due:
            self._end_step(t_ns)

    def after_block(self, t_ns: NDArray[np.int64], imu: Float) -> None:
        """The samples just navigated (one step at most): rest statistics and history."""
        if len(t_ns) == 0:
            return
        acc = self.dyn.acc
        acc[0] += len(t_ns)
        acc[1:7] += imu.sum(axis=0)
        acc[7:13] += (imu * imu).sum(axis=0)
        self._hist_t.append(t_ns.copy())
        self._hist_imu.append(imu.copy())

    # ------------------------------------------------------------------ steps
    def _end_step(self, t_ns: int) -> None:
        d = self.dyn
        cfg = self.config
        if d.acc[0] > 0:
            d.steps.append(d.acc.copy())
        d.acc = np.zeros(13)
        keep = max(1, round(cfg.rest_window_s / cfg.step_s))
        if len(d.steps) > keep:
            del d.steps[:-keep]
        d.at_rest = self._rest(keep)
        self._set_allowed()
        if (cfg.zupt and d.at_rest
                and (t_ns - d.last_zupt_ns) * 1e-9 >= cfg.rest_window_s - 0.5 * cfg.step_s):
            self._zupt()
            d.last_zupt_ns = t_ns
        elif cfg.nhc and not d.at_rest:
            self._nhc()
        d.next_step_ns = t_ns + round(cfg.step_s * 1e9)
        self._trim(t_ns)

    def _window_totals(self) -> Float:
        """The rest window's sums (n, Σx 6, Σx² 6) over its steps (a few; adding them one by
        one is cheaper than numpy's sum of a list)."""
        steps = self.dyn.steps
        tot = steps[0].copy()
        for x in steps[1:]:
            tot += x
        return tot

    def _rest(self, keep: int) -> bool:
        # Plain floats, cheapest test first (every aiding step runs this; numpy on 13 numbers
        # cost 90 µs a step): the same conditions as the docstring of the module.
        d = self.dyn
        cfg = self.config
        if len(d.steps) < keep:
            return False
        t = self._window_totals().tolist()
        n = t[0]
        if n < 3:
            return False
        mean = [t[1 + i] / n for i in range(6)]
        var = [max(t[7 + i] / n - mean[i] * mean[i], 0.0) for i in range(6)]
        if not (math.sqrt(var[0] + var[1] + var[2]) < cfg.rest_accel_stddev_m_s2
                and math.sqrt(var[3] + var[4] + var[5]) < cfg.rest_rate_stddev_rad_s):
            return False
        s = self.core._st[0]
        vx, vy, vz = s["vel_enu_m_s"].tolist()
        if not math.sqrt(vx * vx + vy * vy + vz * vz) < cfg.rest_max_speed_m_s:
            return False
        b = s["gyro_bias_rad_s"].tolist()
        k = (s["comp"].tolist() if s["comp_on"] != 0.0 and s["has_temp"] != 0
             else [0.0] * 6)
        w = [mean[3 + i] - b[i] - k[3 + i] for i in range(3)]
        if not math.sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2]) < cfg.rest_max_rate_rad_s:
            return False
        # the corrected specific force of the window: at rest it is gravity along the estimated
        # vertical (a smooth braking to a stop is quiet too, but its force is not vertical)
        ab = s["accel_bias_m_s2"].tolist()
        f = [mean[i] - ab[i] - k[i] for i in range(3)]
        c = s["c_nb"].tolist()
        fe = c[0] * f[0] + c[1] * f[1] + c[2] * f[2]
        fn = c[3] * f[0] + c[4] * f[1] + c[5] * f[2]
        lim = (cfg.rest_max_horizontal_accel_m_s2
               + 3.0 * self.core.config.gravity_m_s2 * math.sqrt(max(float(s["tilt_var_rad2"]),
                                                                      0.0)))
        if not math.sqrt(fe * fe + fn * fn) < lim:
            return False
        s["rest_f_b"] = f  # the righting's rest permission holds while each sample's stays
        return True         # near it (righting._still)

    def _set_allowed(self) -> None:
        s = self.core._st[0]
        s["righting_allowed"] = 1.0 if (self.config.righting_gate == "accel"
                                        or self.dyn.at_rest) else 0.0  # rest, innovation

    def _zupt(self) -> None:
        core, cfg = self.core, self.config
        s = core._st[0]
        tot = self._window_totals()
        mean_rate = tot[4:7] / tot[0]
        use_k = s["comp_on"] != 0.0 and s["has_temp"] != 0
        k = s["comp"][3:6] if use_k else np.zeros(3)
        w_hat = mean_rate - s["gyro_bias_rad_s"] - k - s["righting_bias_rad_s"]
        H = np.zeros((6, N_ERR))
        H[0:3, 3:6] = np.eye(3)
        H[3:6, 12:15] = np.eye(3)
        r = np.concatenate([-s["vel_enu_m_s"], w_hat])
        R = np.diag([cfg.zupt_sigma_m_s ** 2] * 3 + [cfg.zaru_sigma_rad_s ** 2] * 3)
        self._update(H, r, R, gate=False)
        if not self._rerun:
            self.counters.zupts += 1

    def _nhc(self) -> None:
        """Non-holonomic constraint of a ground vehicle: lateral and vertical body velocity
        ≈ 0. v_b = C_nbᵀ·v_n, so δv_b = C_nbᵀ·δv + C_nbᵀ·[v̂×]·φ (row i of C_nbᵀ·[v̂×] is
        c_i × v̂, c_i the column i of C_nb)."""
        s = self.core._st[0]
        vx, vy, vz = s["vel_enu_m_s"].tolist()
        if math.sqrt(vx * vx + vy * vy + vz * vz) < self.config.nhc_min_speed_m_s:
            return
        c = s["c_nb"].tolist()  # row-major C_nb
        H = np.zeros((2, N_ERR))
        r = np.empty(2)
        for row, i in enumerate((1, 2)):
            cx, cy, cz = c[i], c[3 + i], c[6 + i]  # column i of C_nb
            H[row, 3:9] = (cx, cy, cz, cy * vz - cz * vy, cz * vx - cx * vz, cx * vy - cy * vx)
            r[row] = -(cx * vx + cy * vy + cz * vz)
        R = np.eye(2) * self.config.nhc_sigma_m_s ** 2
        if self._update(H, r, R, gate=False) and not self._rerun:
            self.counters.nhc_updates += 1

    # ------------------------------------------------------------------ updates
    def _update(self, H: Float, r: Float, R: Float, gate: bool) -> bool:
        core = self.core
        g = self.config.gps_gate_chi2 if gate else 0.0
        nis = filter_update(core._st, core._cfg, core.errors.P, np.ascontiguousarray(H),
                            np.ascontiguousarray(r, dtype=np.float64), np.ascontiguousarray(R),
                            g)
        if nis < 0.0:
            self.counters.rejected_invalid += self._counting
            return False
        self.dyn.last_nis = nis / len(r)
        return not (gate and nis > g)

    def _apply(self, item: tuple[int, int, Any]) -> None:
        t_m, _, m = item
        if isinstance(m, GpsFix):
            self._apply_fix(t_m, m)
        else:
            self._apply_velocity(t_m, m)

    # ------------------------------------------------------------------ views
    def status(self) -> dict[str, object]:
        c = self.counters
        d = self.dyn
        t = self.core.t_prev_ns
        age = (None if d.last_update_ns is None or t is None
               else round((t - d.last_update_ns) * 1e-9, 3))
        s = self.core._st[0]
        return {
            "gps_aiding": self.config.gps_aiding,
            "aiding_state": ("aided" if age is not None and age < 3.0 else
                             "dead reckoning" if d.last_update_ns is not None else "no gps yet"),
            "last_update_age_s": age,
            "normalised_innovation": round(d.last_nis, 3),
            "at_rest": d.at_rest,
            "heading_aligned": d.heading_aligned,
            "datum": self.datum,
            "accel_bias_m_s2": tuple(round(float(b), 5) for b in s["accel_bias_m_s2"]),
            "gyro_bias_rad_s": tuple(round(float(b), 6) for b in s["gyro_bias_rad_s"]),
            "gyro_scale": tuple(round(float(b), 5) for b in s["gyro_scale"]),
            **{f"gps_{k}": v for k, v in vars(c).items()},
        }
