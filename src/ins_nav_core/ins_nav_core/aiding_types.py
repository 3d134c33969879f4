"""The GPS filter's configuration, measurements and counters (pure; see :mod:`.aiding`).

``GpsFix`` is a ``gps/fix`` as the filter takes it: WGS-84 latitude/longitude in degrees,
ellipsoidal altitude in m, the ENU position covariance (3×3 row-major, m²) with the message's
covariance type, and its status; ``GpsVelocity`` a ``gps/vel``: ENU velocity (m/s) and its
3×3 covariance. Stamps are integer ns.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["COV_APPROXIMATED", "COV_DIAGONAL_KNOWN", "COV_KNOWN", "COV_UNKNOWN",
           "STATUS_NO_FIX", "AidingConfig", "AidingCounters", "GpsFix", "GpsVelocity"]

COV_UNKNOWN, COV_APPROXIMATED, COV_DIAGONAL_KNOWN, COV_KNOWN = 0, 1, 2, 3
STATUS_NO_FIX = -1


@dataclass(frozen=True, slots=True)
class AidingConfig:
    gps_aiding: bool = True
    zupt: bool = True
    righting_gate: str = "innovation"  # "innovation", "rest" or "accel" (the paper's)
    step_s: float = 0.1
    rest_window_s: float = 0.5
    rest_accel_stddev_m_s2: float = 0.1
    rest_rate_stddev_rad_s: float = 0.01
    rest_max_speed_m_s: float = 0.5
    rest_max_rate_rad_s: float = 0.05
    rest_max_horizontal_accel_m_s2: float = 0.3
    zupt_sigma_m_s: float = 0.02
    zaru_sigma_rad_s: float = 0.002
    gps_gate_chi2: float = 16.3
    gps_max_rejections: int = 5
    gps_unknown_sigma_m: float = 5.0
    gps_max_age_s: float = 2.0
    gps_max_future_s: float = 1.0
    lever_arm_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    heading_from_course: bool = True
    heading_min_speed_m_s: float = 3.0
    datum: tuple[float, ...] = ()
    nhc: bool = False
    nhc_sigma_m_s: float = 0.3
    nhc_min_speed_m_s: float = 1.0

    @property
    def active(self) -> bool:
        """Whether anything here runs (else the core is the paper's pure strapdown)."""
        return self.gps_aiding or self.zupt or self.righting_gate != "accel"


@dataclass(frozen=True, slots=True)
class GpsFix:
    t_ns: int
    lat_deg: float
    lon_deg: float
    alt_m: float
    cov_enu_m2: tuple[float, ...]  # 3×3 row-major
    cov_type: int
    status: int


@dataclass(frozen=True, slots=True)
class GpsVelocity:
    t_ns: int
    vel_enu_m_s: tuple[float, float, float]
    cov_m2_s2: tuple[float, ...]  # 3×3 row-major


@dataclass
class AidingCounters:
    fixes: int = 0
    fixes_used: int = 0
    velocities: int = 0
    velocities_used: int = 0
    rejected_no_fix: int = 0
    rejected_invalid: int = 0
    rejected_stale: int = 0
    rejected_future: int = 0
    rejected_not_navigating: int = 0
    rejected_innovation: int = 0
    gps_resets: int = 0
    zupts: int = 0
    nhc_updates: int = 0
    rollbacks: int = 0
    heading_alignments: int = 0
