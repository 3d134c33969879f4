"""What the bridge makes of a receiver epoch: :class:`GpsFix`, its enums, the counters (pure).

Units: SI; covariances in ENU (x east, y north, z up), m² and m²/s²; times in nanoseconds
(``*_t_ns``: the caller's receive clock for ``rx_t_ns``, POSIX UTC for ``utc_t_ns``).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from enum import IntEnum

__all__ = [
    "UNKNOWN_VARIANCE",
    "CovarianceType",
    "FixStatus",
    "GpsFix",
    "InterpreterConfig",
    "NmeaCounters",
    "Problem",
    "Service",
    "WarningThrottle",
    "diag3",
]

UNKNOWN_VARIANCE = 1.0e6
"""Variance (SI units squared) given to components a receiver does not measure."""


class FixStatus(IntEnum):
    """Values of ``sensor_msgs/NavSatStatus.status``."""

    NO_FIX = -1
    FIX = 0
    SBAS_FIX = 1
    GBAS_FIX = 2


class Service(IntEnum):
    """Bits of ``sensor_msgs/NavSatStatus.service``."""

    GPS = 1
    GLONASS = 2
    COMPASS = 4  # BeiDou
    GALILEO = 8


class CovarianceType(IntEnum):
    """Values of ``sensor_msgs/NavSatFix.position_covariance_type``."""

    UNKNOWN = 0
    APPROXIMATED = 1
    DIAGONAL_KNOWN = 2
    KNOWN = 3


def diag3(a: float, b: float, c: float) -> tuple[float, ...]:
    """A 3×3 row-major diagonal matrix."""
    return (a, 0.0, 0.0, 0.0, b, 0.0, 0.0, 0.0, c)


@dataclass(frozen=True, slots=True)
class GpsFix:
    """Everything one receiver epoch said, interpreted (SI units, ENU covariances).

    ``rx_t_ns`` is the caller's receive time of the first byte of the epoch's first sentence.
    ``utc_t_ns`` is the receiver's UTC time as POSIX nanoseconds (None without a receiver date
    and time); ``time_valid`` says whether the receiver vouches for it (RMC status A, a fix with
    a known date, UBX validDate/validTime/fullyResolved) — a cold-start battery clock does not.
    Latitude, longitude and altitude are NaN unless ``status`` is a fix; ``alt_m`` is above
    the WGS-84 ellipsoid (``geoid_source``: where the geoid separation came from).
    """

    rx_t_ns: int
    status: FixStatus
    service: int
    lat_deg: float
    lon_deg: float
    alt_m: float
    position_cov_enu_m2: tuple[float, ...]  # 3×3 row-major
    cov_type: CovarianceType
    vel_enu_m_s: tuple[float, float, float] | None
    vel_cov_enu_m2_s2: tuple[float, float, float]  # diagonal (east, north, up)
    utc_time_of_day_s: float | None
    utc_t_ns: int | None
    leap_second: bool = False
    quality: int | None = None
    num_sats: int | None = None
    hdop: float | None = None
    vdop: float | None = None
    sentence_types: tuple[str, ...] = ()
    time_valid: bool = False
    geoid_source: str = ""
    source: str = "nmea"

    @property
    def has_fix(self) -> bool:
        return self.status != FixStatus.NO_FIX


@dataclass(frozen=True)
class InterpreterConfig:
    """Settings of the interpretation (from the node's parameters)."""

    uere_m: float = 4.0
    vdop_fallback_factor: float = 2.0
    velocity_stddev_m_s: float = 0.1
    course_min_speed_m_s: float = 0.2
    epoch_gap_s: float = 0.25  # quiet gap until the receiver's epoch structure is learned
    max_line_length: int = 120
    geoid_model: str = "egm2008"


@dataclass
class NmeaCounters:
    """Running counts of everything the decoder saw (published on ``/diagnostics``)."""

    bytes_in: int = 0
    garbage_bytes: int = 0
    sentences: int = 0  # candidate lines handed to pynmea2
    sentences_ok: int = 0  # parsed and used or deliberately ignored
    checksum_errors: int = 0
    parse_errors: int = 0
    unknown_types: int = 0
    ignored: int = 0
    field_errors: int = 0
    truncated: int = 0
    concatenated: int = 0
    non_ascii: int = 0
    overlong: int = 0
    epochs: int = 0
    fixes: int = 0
    no_fix_epochs: int = 0
    leap_seconds: int = 0
    no_geoid_separation: int = 0
    geoid_from_model: int = 0
    no_date: int = 0
    time_not_valid: int = 0
    gsa_variants: int = 0
    placeholder_positions: int = 0
    late_sentences: int = 0  # sentences of an epoch already published (not published again)
    ubx_frames: int = 0
    ubx_checksum_errors: int = 0
    ubx_unused: int = 0
    nmea_superseded: int = 0  # epochs of one source (mostly NMEA) not published: UBX gave them
    fixes_without_position: int = 0  # an epoch claimed a fix but gave no position: NO_FIX

    def as_dict(self) -> dict[str, int]:
        return dict(self.__dict__)

    @property
    def rejected(self) -> int:
        """Candidate sentences that were dropped."""
        return (self.checksum_errors + self.parse_errors + self.unknown_types
                + self.field_errors)


@dataclass(frozen=True, slots=True)
class Problem:
    """One piece of bad input: a kind (counter name) and a one-line detail."""

    kind: str
    detail: str


class WarningThrottle:
    """At most one warning per kind per ``period_s``; counts what it held back (time is an
    argument)."""

    def __init__(self, period_s: float) -> None:
        self.period_ns = int(period_s * 1e9)
        self._last: dict[str, int] = {}
        self._held: dict[str, int] = {}

    def filter(self, problems: Iterable[Problem], now_ns: int) -> list[str]:
        """The warning lines to emit now for ``problems``."""
        out: list[str] = []
        for p in problems:
            last = self._last.get(p.kind)
            if last is not None and now_ns - last < self.period_ns:
                self._held[p.kind] = self._held.get(p.kind, 0) + 1
                continue
            held = self._held.pop(p.kind, 0)
            self._last[p.kind] = now_ns
            suffix = f" (+{held} more since the last warning)" if held else ""
            out.append(f"{p.kind}: {p.detail}{suffix}")
        return out


def clip(s: str, n: int = 60) -> str:
    return s if len(s) <= n else s[: n - 3] + "..."
