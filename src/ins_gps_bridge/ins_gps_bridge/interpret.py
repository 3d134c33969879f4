"""The interpretation of one receiver epoch (its NMEA sentences) into a :class:`GpsFix` (pure).

Interpretation (every talker: GP, GN, GL, GA, GB, BD, GQ; NMEA 2.x to 4.11):

- Several talkers of one sentence type in an epoch (GPGGA + GLGGA, GNRMC + GPRMC) are merged:
  GN (the combined solution) is preferred, then GP, then the first received; the satellites in
  use are GN's count, or the sum over the talkers without GN.
- Fix status from GGA quality: 0 invalid, 6 dead reckoning, 7 manual, 8 simulator -> NO_FIX;
  1 GPS and 3 PPS -> FIX; 2 DGPS/SBAS -> SBAS_FIX; 4 RTK fixed, 5 RTK float -> GBAS_FIX. Without
  GGA, from GNS or RMC: RMC status must be ``A`` (NMEA 4.10 adds a navigational-status field
  after the mode; the mode indicator A/D/P/R/F/E/N decides as for GGA). No fix -> NaN
  latitude, longitude and altitude, never 0, 0 (also for a cold-start placeholder position).
- Altitude above the WGS-84 ellipsoid: h = GGA altitude (MSL) + geoid separation N. A receiver
  that leaves N empty gets N from the geoid model (:mod:`ins_gps_bridge.geoid`, EGM2008 by
  default; counted as ``no_geoid_separation`` / ``geoid_from_model``).
- Position covariance in ENU (x east, y north, z up), m²: from GST when it carries the latitude,
  longitude and altitude standard deviations, ``diag(σ_lon², σ_lat², σ_alt²)`` = DIAGONAL_KNOWN;
  else from the dilution of precision and a user equivalent range error (UERE, config):
  ``diag((HDOP·UERE)², (HDOP·UERE)², (VDOP·UERE)²)`` = APPROXIMATED, with VDOP from GSA or, when
  there is no GSA, ``vdop_fallback_factor · HDOP``; neither -> UNKNOWN (zeros).
- Velocity, ENU, from RMC (else VTG) speed over ground s (knots -> m/s: × 1852/3600) and course
  over ground χ (true, degrees clockwise from north): v_e = s·sin χ, v_n = s·cos χ, v_u = 0
  (unknown: variance :data:`UNKNOWN_VARIANCE`). An empty course below ``course_min_speed_m_s``
  means standing still (v = 0); above it the velocity is unavailable.
- UTC time from the receiver only: time of day from the sentence, date from RMC (``ddmmyy``, years
  80-99 -> 19xx, else 20xx) or ZDA in the same epoch, else the last valid date seen, advanced by
  one day when the time of day wraps past midnight. Never the computer's date. The time is
  *valid* (``GpsFix.time_valid``) with RMC status A, or with a fix and a known date; a
  cold-start battery clock (RMC V, no fix) is not, and its date is never carried over. A leap
  second (``23:59:60.x``) cannot be written in POSIX time; it is reported as
  23:59:59.999999999 of that day and counted.
"""

from __future__ import annotations

import calendar
import math
from collections.abc import Callable, Hashable
from dataclasses import dataclass, field
from typing import TypeVar

from ins_gps_bridge.fix import (
    UNKNOWN_VARIANCE,
    CovarianceType,
    FixStatus,
    GpsFix,
    InterpreterConfig,
    NmeaCounters,
    Service,
    diag3,
)
from ins_gps_bridge.geoid import GeoidModel
from ins_gps_bridge.nmea_fields import Gga, Gns, Gsa, Gst, Parsed, Rmc, Vtg, Zda

__all__ = ["POSITION_KINDS", "REPEATABLE", "Epoch", "EpochInterpreter", "single_keys"]

_TALKER_SERVICE = {"GP": Service.GPS, "GL": Service.GLONASS, "GA": Service.GALILEO,
                   "GB": Service.COMPASS, "BD": Service.COMPASS, "GQ": Service.GPS,
                   "QZ": Service.GPS}
# NMEA 4.10 GSA/GSV system ID -> service.
_SYSTEM_ID_SERVICE = {1: Service.GPS, 2: Service.GLONASS, 3: Service.GALILEO, 4: Service.COMPASS,
                      5: Service.GPS}
_GGA_QUALITY_STATUS = {0: FixStatus.NO_FIX, 1: FixStatus.FIX, 2: FixStatus.SBAS_FIX,
                       3: FixStatus.FIX, 4: FixStatus.GBAS_FIX, 5: FixStatus.GBAS_FIX,
                       6: FixStatus.NO_FIX, 7: FixStatus.NO_FIX, 8: FixStatus.NO_FIX}
_MODE_STATUS = {"A": FixStatus.FIX, "D": FixStatus.SBAS_FIX, "P": FixStatus.FIX,
                "R": FixStatus.GBAS_FIX, "F": FixStatus.GBAS_FIX, "E": FixStatus.NO_FIX,
                "N": FixStatus.NO_FIX, "M": FixStatus.NO_FIX, "S": FixStatus.NO_FIX}
# Sentences allowed several times in one epoch (one per constellation or page).
REPEATABLE = frozenset({"GSA", "GSV", "TXT"})
POSITION_KINDS = frozenset({"GGA", "RMC", "GNS"})
_TALKER_PREFERENCE = ("GN", "GP")

@dataclass
class Epoch:
    first_ns: int
    last_ns: int
    tod_s: float | None = None
    parts: dict[tuple[str, str], Parsed] = field(default_factory=dict)  # (talker, type)
    gsa: list[Gsa] = field(default_factory=list)
    keys: set[tuple[str, str]] = field(default_factory=set)
    talkers: set[str] = field(default_factory=set)
    system_ids: set[int] = field(default_factory=set)
    last_key: Hashable | None = None
    late: bool = False  # the time of an epoch already published

    def pick(self, kind: str) -> tuple[str, Parsed] | None:
        """The preferred talker's sentence of ``kind``: GN, then GP, then the first."""
        cands = [(t, p) for (t, k), p in self.parts.items() if k == kind]
        for pref in _TALKER_PREFERENCE:
            for t, p in cands:
                if t == pref:
                    return t, p
        return cands[0] if cands else None


@dataclass(frozen=True, slots=True)
class _Solution:
    """Fix status and position of an epoch (before altitude, covariance, time)."""

    status: FixStatus
    lat: float | None
    lon: float | None
    alt_msl: float | None
    sep: float | None
    hdop: float | None
    num_sats: int | None
    quality: int | None



class EpochInterpreter:
    """One epoch's sentences -> :class:`GpsFix`; keeps the last valid date between epochs."""

    def __init__(self, config: InterpreterConfig, counters: NmeaCounters, geoid: GeoidModel,
                 problem: Callable[[str, str], None]) -> None:
        self.config = config
        self.counters = counters
        self.geoid = geoid
        self._problem = problem
        self._last_date: tuple[int, int, int] | None = None
        self._last_tod: float | None = None

    def interpret(self, ep: Epoch) -> GpsFix:
        cfg = self.config
        sol = self._solution(ep)
        gsa_vdop = next((g.vdop for g in ep.gsa if g.vdop is not None), None)
        hdop = sol.hdop if sol.hdop is not None else next(
            (g.hdop for g in ep.gsa if g.hdop is not None), None)
        rmc = _as(ep.pick("RMC"), Rmc)
        vtg = _as(ep.pick("VTG"), Vtg)
        nan = math.nan
        lat_o = lon_o = alt_o = nan
        cov: tuple[float, ...] = (0.0,) * 9
        cov_type = CovarianceType.UNKNOWN
        vel: tuple[float, float, float] | None = None
        geoid_source = ""
        if sol.status != FixStatus.NO_FIX:
            assert sol.lat is not None and sol.lon is not None
            lat_o, lon_o = sol.lat, sol.lon
            alt_o, geoid_source = self._altitude(sol)
            cov, cov_type = self._covariance(_as(ep.pick("GST"), Gst), hdop, gsa_vdop)
            vel = self._velocity(rmc, vtg)
        tod, utc_ns, leap, valid = self._utc(ep, rmc, sol.status)
        vs = cfg.velocity_stddev_m_s ** 2
        return GpsFix(
            rx_t_ns=ep.first_ns, status=sol.status, service=_service_bits(ep), lat_deg=lat_o,
            lon_deg=lon_o, alt_m=alt_o, position_cov_enu_m2=cov, cov_type=cov_type,
            vel_enu_m_s=vel, vel_cov_enu_m2_s2=(vs, vs, UNKNOWN_VARIANCE),
            utc_time_of_day_s=tod, utc_t_ns=utc_ns, leap_second=leap, quality=sol.quality,
            num_sats=sol.num_sats, hdop=hdop, vdop=gsa_vdop,
            sentence_types=tuple(sorted({k for _, k in ep.parts} | ({"GSA"} if ep.gsa
                                                                     else set()))),
            time_valid=valid, geoid_source=geoid_source)

    def _solution(self, ep: Epoch) -> _Solution:
        """Fix status and position: GGA, else GNS, else RMC (preferred talker of each)."""
        gga, gns, rmc = ep.pick("GGA"), ep.pick("GNS"), ep.pick("RMC")
        if gga is not None and isinstance(gga[1], Gga):
            g = gga[1]
            self.counters.placeholder_positions += int(g.placeholder)
            sol = _Solution(_GGA_QUALITY_STATUS.get(g.quality, FixStatus.NO_FIX), g.lat_deg,
                            g.lon_deg, g.alt_msl_m, g.geoid_sep_m, g.hdop,
                            _satellites(ep, "GGA", gga[0]), g.quality)
        elif gns is not None and isinstance(gns[1], Gns):
            n = gns[1]
            status = max([_MODE_STATUS.get(ch, FixStatus.NO_FIX) for ch in n.mode]
                         or [FixStatus.NO_FIX])
            sol = _Solution(status, n.lat_deg, n.lon_deg, n.alt_msl_m, n.geoid_sep_m, n.hdop,
                            _satellites(ep, "GNS", gns[0]), None)
        else:
            r = _as(rmc, Rmc)
            status = FixStatus.NO_FIX
            if r is not None and r.active:
                status = _MODE_STATUS.get(r.mode, FixStatus.NO_FIX) if r.mode else FixStatus.FIX
            sol = _Solution(status, r.lat_deg if r else None, r.lon_deg if r else None, None,
                            None, None, None, None)
        if sol.status != FixStatus.NO_FIX and (sol.lat is None or sol.lon is None):
            # the sentences were fine, the epoch is not: counted apart from rejected sentences
            self._problem("fixes_without_position", "fix reported without a position")
            self.counters.fixes_without_position += 1
            sol = _Solution(FixStatus.NO_FIX, None, None, None, None, sol.hdop, sol.num_sats,
                            sol.quality)
        return sol

    def _altitude(self, sol: _Solution) -> tuple[float, str]:
        """Ellipsoidal height and where its geoid separation came from."""
        if sol.alt_msl is None:
            return math.nan, ""
        if sol.sep is not None:
            return sol.alt_msl + sol.sep, "receiver"
        assert sol.lat is not None and sol.lon is not None
        self.counters.no_geoid_separation += 1
        if self.geoid.name == "none":
            return sol.alt_msl, "none"
        self.counters.geoid_from_model += 1
        return sol.alt_msl + self.geoid.separation_m(sol.lat, sol.lon), self.geoid.name

    def _covariance(self, gst: Gst | None, hdop: float | None,
                    vdop: float | None) -> tuple[tuple[float, ...], CovarianceType]:
        cfg = self.config
        if (gst is not None and gst.sd_lat_m is not None and gst.sd_lon_m is not None
                and gst.sd_alt_m is not None):
            return (diag3(gst.sd_lon_m ** 2, gst.sd_lat_m ** 2, gst.sd_alt_m ** 2),
                    CovarianceType.DIAGONAL_KNOWN)
        if hdop is None:
            return (0.0,) * 9, CovarianceType.UNKNOWN
        vd = vdop if vdop is not None else cfg.vdop_fallback_factor * hdop
        h_var = (hdop * cfg.uere_m) ** 2
        return diag3(h_var, h_var, (vd * cfg.uere_m) ** 2), CovarianceType.APPROXIMATED

    def _utc(self, ep: Epoch, rmc: Rmc | None,
             status: FixStatus) -> tuple[float | None, int | None, bool, bool]:
        """(time of day, POSIX ns, leap second, valid) from the receiver's time and date."""
        tod = ep.tod_s
        zda = _as(ep.pick("ZDA"), Zda)
        date = (rmc.date if rmc is not None else None) or (zda.date if zda is not None else None)
        if tod is None:
            return None, None, False, False
        if date is None and self._last_date is not None and self._last_tod is not None:
            date = self._last_date
            if tod + 43200.0 < self._last_tod:  # wrapped past midnight
                date = _next_day(date)
        if date is None:
            self.counters.no_date += 1
            return tod, None, False, False
        valid = (rmc is not None and rmc.active) or status != FixStatus.NO_FIX
        if not valid:
            self.counters.time_not_valid += 1
        else:
            self._last_date, self._last_tod = date, tod
        day_ns = calendar.timegm((date[0], date[1], date[2], 0, 0, 0)) * 1_000_000_000
        if tod >= 86400.0:
            self.counters.leap_seconds += 1
            return tod, day_ns + 86_400_000_000_000 - 1, True, valid
        return tod, day_ns + round(tod * 1e9), False, valid

    def _velocity(self, rmc: Rmc | None, vtg: Vtg | None) -> tuple[float, float, float] | None:
        speed = course = None
        if rmc is not None and rmc.speed_m_s is not None:
            speed, course = rmc.speed_m_s, rmc.course_deg
        elif vtg is not None and vtg.speed_m_s is not None:
            speed, course = vtg.speed_m_s, vtg.course_deg
        if speed is None:
            return None
        if course is None:
            if speed < self.config.course_min_speed_m_s:
                return (0.0, 0.0, 0.0)
            return None
        chi = math.radians(course)
        return (speed * math.sin(chi), speed * math.cos(chi), 0.0)


_T = TypeVar("_T")


def _as(picked: tuple[str, Parsed] | None, cls: type[_T]) -> _T | None:
    if picked is None or not isinstance(picked[1], cls):
        return None
    return picked[1]


def single_keys(keys: set[tuple[str, str]]) -> set[tuple[str, str]]:
    """The keys of sentences that come once per epoch."""
    return {k for k in keys if k[1] not in REPEATABLE and k[0] != "P"}


def _satellites(ep: Epoch, kind: str, talker: str) -> int | None:
    """Satellites in use: the combined (GN) count, else the sum over the talkers."""
    chosen = ep.parts[(talker, kind)]
    if talker == "GN":
        return getattr(chosen, "num_sats", None)
    counts = [n for (t, k), p in ep.parts.items()
              if k == kind and t != "GN" and (n := getattr(p, "num_sats", None)) is not None]
    return sum(counts) if counts else None


def _service_bits(ep: Epoch) -> int:
    service = 0
    for t in ep.talkers:
        service |= int(_TALKER_SERVICE.get(t, 0))
    for sid in ep.system_ids:
        service |= int(_SYSTEM_ID_SERVICE.get(sid, 0))
    return service or int(Service.GPS)


def _next_day(date: tuple[int, int, int]) -> tuple[int, int, int]:
    y, m, d = date
    if d < calendar.monthrange(y, m)[1]:
        return (y, m, d + 1)
    if m < 12:
        return (y, m + 1, 1)
    return (y + 1, 1, 1)


