"""GPS messages to the filter's measurements (pure: works on any object with the fields of
``sensor_msgs/NavSatFix`` and ``geometry_msgs/TwistWithCovarianceStamped``; the node and
``ins replay`` both use it, so both hand the filter the same values)."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from ins_nav_core.aiding import GpsFix, GpsVelocity
from ins_sim.geodesy import enu_to_geodetic

__all__ = ["FusedFixes", "fix_from_msg", "to_navsatfix", "velocity_from_msg"]


def _stamp_ns(header: Any) -> int:
    return int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)


def fix_from_msg(msg: Any) -> GpsFix:
    return GpsFix(_stamp_ns(msg.header), float(msg.latitude), float(msg.longitude),
                  float(msg.altitude), tuple(float(v) for v in msg.position_covariance),
                  int(msg.position_covariance_type), int(msg.status.status))


def velocity_from_msg(msg: Any) -> GpsVelocity:
    lin = msg.twist.twist.linear
    c = [float(v) for v in msg.twist.covariance]
    cov = (c[0], c[1], c[2], c[6], c[7], c[8], c[12], c[13], c[14])
    return GpsVelocity(_stamp_ns(msg.header), (float(lin.x), float(lin.y), float(lin.z)), cov)


class FusedFixes:
    """Which solutions become ``ins/fix`` (one per ``1/rate_hz`` of IMU stamps) and their
    geodetic values; and whether ``ins/datum`` must be (re)sent. The node and ``ins replay``
    both use it, so both write the same fixes."""

    def __init__(self, rate_hz: float) -> None:
        self.period_ns = int(1e9 / rate_hz)
        self.last_ns: int | None = None
        self.datum_sent: tuple[float, float, float] | None = None

    def new_datum(self, datum: tuple[float, float, float] | None) -> bool:
        if datum is None or datum == self.datum_sent:
            return False
        self.datum_sent = datum
        return True

    def rows(self, t_ns: NDArray[np.int64], out: NDArray[np.float64], cov: NDArray[np.float64],
             datum: tuple[float, float, float] | None
             ) -> list[tuple[int, int, tuple[float, float, float], list[float]]]:
        """(row index, stamp, (lat, lon, alt), ENU covariance 3×3) of the rows to send."""
        if datum is None:
            return []
        keep: list[int] = []
        for i, t in enumerate(t_ns.tolist()):
            if self.last_ns is not None and 0 <= t - self.last_ns < self.period_ns:
                continue
            self.last_ns = t
            keep.append(i)
        if not keep:
            return []
        lat, lon, alt = enu_to_geodetic(out[keep, 0:3], datum)
        res = []
        for k, i in enumerate(keep):
            c = cov[i]
            res.append((i, int(t_ns[i]), (float(lat[k]), float(lon[k]), float(alt[k])),
                        [float(c[j]) for j in (0, 1, 2, 6, 7, 8, 12, 13, 14)]))
        return res


def to_navsatfix(t_ns: int, llh: tuple[float, float, float], cov_enu: list[float],
                 frame_id: str) -> Any:
    """A fused (or datum) position as sensor_msgs/NavSatFix: WGS-84, ellipsoidal altitude, ENU
    covariance (KNOWN), status FIX."""
    from sensor_msgs.msg import NavSatFix, NavSatStatus

    m = NavSatFix()
    m.header.stamp.sec, m.header.stamp.nanosec = divmod(int(t_ns), 1_000_000_000)
    m.header.frame_id = frame_id
    m.status.status = NavSatStatus.STATUS_FIX
    m.status.service = NavSatStatus.SERVICE_GPS
    m.latitude, m.longitude, m.altitude = llh
    m.position_covariance = [float(v) for v in cov_enu]
    m.position_covariance_type = NavSatFix.COVARIANCE_TYPE_KNOWN
    return m
