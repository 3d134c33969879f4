"""The GPS measurement models of :class:`ins_nav_core.aiding.Aiding` (pure; a mixin).

Position (WGS-84 → ENU of the datum, antenna lever arm, the step from the last sample to the
fix's stamp), velocity (ENU), the measurement covariance from the message, the gate's
rejections and the reset after ``gps_max_rejections`` in a row, and the coarse heading from
the GPS course. See :mod:`ins_nav_core.aiding` for the filter as a whole.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from ins_nav_core.aiding_types import COV_KNOWN, COV_UNKNOWN, GpsFix, GpsVelocity
from ins_nav_core.errors_model import N_ERR
from ins_nav_core.step import rotate_heading
from ins_sim.geodesy import geodetic_to_enu

if TYPE_CHECKING:
    from ins_nav_core.aiding_history import Dynamic
    from ins_nav_core.aiding_types import AidingConfig, AidingCounters
    from ins_nav_core.core import NavCore

__all__ = ["GpsUpdates", "skew"]

Float = NDArray[np.float64]


def skew(v: Float) -> Float:
    """[v×], the matrix of the cross product with ``v``."""
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


class GpsUpdates:
    """GPS position and velocity updates (the attributes it uses are the filter's)."""

    config: AidingConfig
    core: NavCore
    counters: AidingCounters
    datum: tuple[float, float, float] | None
    dyn: Dynamic
    _counting: bool

    def _update(self, H: Float, r: Float, R: Float, gate: bool) -> bool:
        raise NotImplementedError

    def _apply_fix(self, t_m: int, fix: GpsFix) -> None:
        core = self.core
        s = core._st[0]
        dt = max(0.0, (t_m - int(s["t_prev_ns"])) * 1e-9)
        c = s["c_nb"].reshape(3, 3)
        cl = c @ np.asarray(self.config.lever_arm_m)
        pred = s["pos_enu_m"] + s["vel_enu_m_s"] * dt + cl
        if self.datum is None:  # odom origin = the position of initialisation
            from ins_sim.geodesy import enu_to_geodetic

            lat, lon, alt = enu_to_geodetic(-pred, (fix.lat_deg, fix.lon_deg, fix.alt_m))
            self.datum = (float(lat), float(lon), float(alt))
        z = geodetic_to_enu(fix.lat_deg, fix.lon_deg, fix.alt_m, self.datum)
        cov = self._fix_cov(fix)
        H = np.zeros((3, N_ERR))
        H[:, 0:3] = np.eye(3)
        H[:, 3:6] = dt * np.eye(3)
        H[:, 6:9] = -skew(cl)
        if self._update(H, np.asarray(z - pred, dtype=np.float64), cov, gate=True):
            self._accepted(t_m)
            self.counters.fixes_used += self._counting
        else:
            self._rejected(z - cl, None, cov)

    def _fix_cov(self, fix: GpsFix) -> Float:
        """ENU covariance of a fix: as given (KNOWN), its diagonal (DIAGONAL_KNOWN,
        APPROXIMATED), or ``gps_unknown_sigma_m`` (UNKNOWN)."""
        cov = np.asarray(fix.cov_enu_m2, dtype=np.float64).reshape(3, 3)
        if fix.cov_type == COV_UNKNOWN:
            return np.eye(3) * self.config.gps_unknown_sigma_m ** 2
        if fix.cov_type != COV_KNOWN:
            return np.diag(np.diag(cov))
        return cov

    def _apply_velocity(self, t_m: int, vel: GpsVelocity) -> None:
        core = self.core
        s = core._st[0]
        v = np.asarray(vel.vel_enu_m_s, dtype=np.float64)
        cov = np.asarray(vel.cov_m2_s2, dtype=np.float64).reshape(3, 3)
        if self.config.heading_from_course and not self.dyn.heading_aligned:
            self._align_heading(v, cov)
        H = np.zeros((3, N_ERR))
        H[:, 3:6] = np.eye(3)
        if self._update(H, v - s["vel_enu_m_s"], cov, gate=True):
            self.dyn.vel_rejections_in_row = 0
            self.dyn.last_update_ns = t_m
            self.counters.velocities_used += self._counting
        else:
            self._rejected(None, v, cov)

    def _accepted(self, t_m: int) -> None:
        self.dyn.rejections_in_row = 0
        self.dyn.last_update_ns = t_m

    def _rejected(self, pos: Float | None, vel: Float | None, cov: Float) -> None:
        """A measurement refused by the gate. Position fixes and velocities count apart: a
        solution whose velocity is far off (and overconfident) refuses every GPS velocity while
        its position still passes, so each kind resets itself after ``gps_max_rejections`` in
        a row."""
        self.counters.rejected_innovation += self._counting
        d = self.dyn
        if pos is not None:
            d.rejections_in_row += 1
            if d.rejections_in_row < self.config.gps_max_rejections:
                return
            d.rejections_in_row = 0
        else:
            d.vel_rejections_in_row += 1
            if d.vel_rejections_in_row < self.config.gps_max_rejections:
                return
            d.vel_rejections_in_row = 0
        # The solution is far from a consistent GPS: take the GPS and start the filter again.
        core = self.core
        s = core._st[0]
        P = core.errors.P
        if pos is not None:
            s["pos_enu_m"] = pos
            P[0:3, :] = 0.0
            P[:, 0:3] = 0.0
            P[0:3, 0:3] = cov
        if vel is not None:
            s["vel_enu_m_s"] = vel
            P[3:6, :] = 0.0
            P[:, 3:6] = 0.0
            P[3:6, 3:6] = cov
        self.counters.gps_resets += self._counting

    def _align_heading(self, v: Float, cov: Float) -> None:
        speed = float(math.hypot(v[0], v[1]))
        if speed < self.config.heading_min_speed_m_s:
            return
        core = self.core
        s = core._st[0]
        c = s["c_nb"].reshape(3, 3)
        yaw_fwd = math.atan2(c[1, 0], c[0, 0])  # ENU yaw of the forward axis
        delta = math.atan2(v[1], v[0]) - yaw_fwd
        delta = math.atan2(math.sin(delta), math.cos(delta))
        rotate_heading(core._st, core._cfg, delta)
        s["vel_enu_m_s"] = v
        P = core.errors.P
        P[3:6, :] = 0.0
        P[:, 3:6] = 0.0
        P[3:6, 3:6] = cov
        P[8, :] = 0.0
        P[:, 8] = 0.0
        P[8, 8] = math.radians(5.0) ** 2 + float(cov[0, 0] + cov[1, 1]) / speed ** 2
        self.dyn.heading_aligned = True
        self.counters.heading_alignments += 1
