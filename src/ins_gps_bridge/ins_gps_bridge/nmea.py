"""NMEA 0183 (and UBX) interpretation: bytes from a serial line -> one :class:`GpsFix` per
receiver epoch.

Pure (no rclpy); time is an argument (``rx_t_ns``, the caller's receive clock). Stages:

1. :class:`~ins_gps_bridge.framing.NmeaFramer` cuts the bytes into candidate sentences and UBX
   frames, each with the receive time of its first byte; the rest is counted as garbage.
2. Each sentence is parsed with ``pynmea2.parse(line, check=True)`` (checksum always checked);
   the fields are read by :mod:`ins_gps_bridge.nmea_fields` (strict, tolerant of known
   receiver variants). UBX frames go to :mod:`ins_gps_bridge.ubx` (NAV-PVT, NAV-COV).
3. :class:`NmeaInterpreter` groups the sentences of one epoch — every sentence, used or not,
   and every byte count as the receiver talking — and ends it as
   :class:`~ins_gps_bridge.epochs.EpochClock` says: another time of fix, a repeated sentence of
   the same talker and type, the receiver's learned last sentence, or a learned quiet gap.
   One fix per epoch: sentences that arrive with the time of an epoch already published are
   counted (``late_sentences``), never published again.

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
from collections.abc import Hashable
from dataclasses import dataclass, field
from typing import TypeVar

import pynmea2

from ins_gps_bridge.epochs import EpochClock
from ins_gps_bridge.fix import (
    UNKNOWN_VARIANCE,
    CovarianceType,
    FixStatus,
    GpsFix,
    InterpreterConfig,
    NmeaCounters,
    Problem,
    Service,
    WarningThrottle,
    clip,
    diag3,
)
from ins_gps_bridge.framing import NmeaFramer
from ins_gps_bridge.geoid import GeoidModel, load_geoid
from ins_gps_bridge.nmea_fields import (
    KNOT_M_S,
    USED,
    FieldError,
    Gga,
    Gns,
    Gsa,
    Gst,
    Parsed,
    Rmc,
    Vtg,
    Zda,
    parse_fields,
)

__all__ = [
    "KNOT_M_S",
    "UNKNOWN_VARIANCE",
    "CovarianceType",
    "FixStatus",
    "GpsFix",
    "GpsStreamDecoder",
    "InterpreterConfig",
    "NmeaCounters",
    "NmeaFramer",
    "NmeaInterpreter",
    "Problem",
    "Service",
    "WarningThrottle",
    "nmea_checksum",
    "with_checksum",
]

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
_REPEATABLE = frozenset({"GSA", "GSV", "TXT"})
_POSITION_KINDS = frozenset({"GGA", "RMC", "GNS"})
_TALKER_PREFERENCE = ("GN", "GP")
_UBX_HOLD_NS = 3_000_000_000  # NMEA epochs are not published this long after a NAV-PVT


def nmea_checksum(body: str) -> int:
    """XOR of the characters between ``$`` and ``*``."""
    c = 0
    for ch in body.encode("ascii"):
        c ^= ch
    return c


def with_checksum(body: str) -> str:
    """``$<body>*HH`` for a sentence body such as ``GPGGA,...`` (no CR/LF)."""
    return f"${body}*{nmea_checksum(body):02X}"


@dataclass
class _Epoch:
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


@dataclass(frozen=True, slots=True)
class _Sentence:
    talker: str
    kind: str
    data: list[str]
    last_page: bool = True


class NmeaInterpreter:
    """Groups parsed sentences into epochs and interprets each epoch into a :class:`GpsFix`."""

    def __init__(self, config: InterpreterConfig, counters: NmeaCounters | None = None) -> None:
        self.config = config
        self.counters = counters if counters is not None else NmeaCounters()
        self.problems: list[Problem] = []
        self.clock = EpochClock(config.epoch_gap_s)
        self.geoid: GeoidModel = load_geoid(config.geoid_model)
        self._epoch: _Epoch | None = None
        self._last_date: tuple[int, int, int] | None = None
        self._last_tod: float | None = None
        self._published_tod: float | None = None
        self._published_end_ns = 0
        self._published_keys: set[tuple[str, str]] = set()

    # -- input -----------------------------------------------------------------------------

    def _parse(self, line: str) -> _Sentence | None:
        """pynmea2 with the checksum checked; None (counted) for what cannot be read."""
        c = self.counters
        try:
            msg = pynmea2.parse(line, check=True)
        except pynmea2.ChecksumError as exc:
            c.checksum_errors += 1
            self._problem("checksum_errors", f"{exc.args[0]}: {clip(line)!r}")
            return None
        except pynmea2.SentenceTypeError:
            c.unknown_types += 1
            self._problem("unknown_types", f"unknown sentence type: {clip(line)!r}")
            return None
        except (pynmea2.ParseError, ValueError, IndexError, TypeError, AttributeError):
            c.parse_errors += 1
            self._problem("parse_errors", f"not an NMEA sentence: {clip(line)!r}")
            return None
        kind = getattr(msg, "sentence_type", None)
        talker = getattr(msg, "talker", None)
        data: list[str] = msg.data
        if not isinstance(kind, str) or not isinstance(talker, str):
            # Proprietary ($PUBX, $PSRF...) or query sentences: valid, part of the epoch,
            # told apart by their address (and u-blox's message ID).
            fields = line[1:].split("*", 1)[0].split(",", 2)
            addr = ",".join(fields[:2]) if fields[0] == "PUBX" else fields[0]
            return _Sentence("P", addr, data)
        last_page = kind != "GSV" or (len(data) > 1 and data[0].strip() == data[1].strip())
        return _Sentence(talker, kind, data, last_page)

    def feed_line(self, line: str, rx_t_ns: int, start_ns: int | None = None) -> list[GpsFix]:
        """Interpret one candidate sentence whose last byte arrived at ``rx_t_ns`` (and its
        first at ``start_ns``, default the same); returns finished epochs."""
        c = self.counters
        c.sentences += 1
        self.clock.bytes_at(rx_t_ns)
        start = rx_t_ns if start_ns is None else start_ns
        s = self._parse(line)
        if s is None:
            return []
        parsed: Parsed | None = None
        if s.kind in USED:
            try:
                parsed = parse_fields(s.kind, s.data)
            except FieldError as exc:
                c.field_errors += 1
                self._problem("field_errors", f"{s.talker}{s.kind}: {exc}")
                return []
        else:
            c.ignored += 1
        c.sentences_ok += 1
        key = (s.talker, s.kind)
        out = self._close_if_new(key, getattr(parsed, "tod_s", None), start)
        self._add(key, s, parsed, start, rx_t_ns)
        last_key = (s.talker, s.kind, s.last_page)
        assert self._epoch is not None
        self._epoch.last_key = last_key
        if self.clock.is_last(last_key):
            out += self._close(by_content=True, boundary_ns=None)
        return out

    def _close_if_new(self, key: tuple[str, str], tod: float | None,
                      start_ns: int) -> list[GpsFix]:
        ep = self._epoch
        if ep is None:
            return []
        new_time = tod is not None and ep.tod_s is not None and abs(tod - ep.tod_s) > 5e-4
        repeated = key[1] not in _REPEATABLE and key[0] != "P" and key in ep.keys
        if new_time or repeated:
            return self._close(by_content=True, boundary_ns=start_ns)
        return []

    def _add(self, key: tuple[str, str], s: _Sentence, parsed: Parsed | None, start_ns: int,
             end_ns: int) -> None:
        ep = self._epoch
        if ep is None:
            ep = self._epoch = _Epoch(first_ns=start_ns, last_ns=end_ns)
            self.clock.opened(start_ns)
        ep.last_ns = max(ep.last_ns, end_ns)
        ep.keys.add(key)
        if s.talker != "P":
            ep.talkers.add(s.talker)
        tod = getattr(parsed, "tod_s", None)
        if tod is not None and ep.tod_s is None:
            ep.tod_s = tod
            # The rest of an epoch already published (it was closed too early), unless it
            # repeats one of that epoch's sentences: then it is a new epoch with the same time
            # (a receiver whose clock stands still without a fix).
            ep.late = (self._published_tod is not None
                       and abs(tod - self._published_tod) <= 5e-4
                       and not (_single(ep.keys) & self._published_keys))
        elif ep.late and key in self._published_keys:
            ep.late = False
        if isinstance(parsed, Gsa):
            ep.gsa.append(parsed)
            self.counters.gsa_variants += int(parsed.variant)
            if parsed.system_id is not None:
                ep.system_ids.add(parsed.system_id)
        elif parsed is not None:
            ep.parts.setdefault(key, parsed)

    def poll(self, now_ns: int) -> list[GpsFix]:
        """Close the open epoch if the line has been quiet for the learned gap until
        ``now_ns``."""
        if self._epoch is not None and self.clock.quiet_since_ns(now_ns) > self.clock.gap_ns():
            return self._close(by_content=False, boundary_ns=None)
        return []

    def flush(self) -> list[GpsFix]:
        """Close the open epoch now (end of a stream)."""
        return self._close(by_content=False, boundary_ns=None) if self._epoch else []

    def _problem(self, kind: str, detail: str) -> None:
        if len(self.problems) < 1000:
            self.problems.append(Problem(kind, detail))

    # -- interpretation --------------------------------------------------------------------

    def _close(self, by_content: bool, boundary_ns: int | None) -> list[GpsFix]:
        """End the open epoch: its fix, or nothing when it held no position sentence or
        repeats the time of an epoch already published."""
        ep = self._epoch
        assert ep is not None
        self._epoch = None
        self.clock.closed(ep.last_ns, ep.last_key, boundary_ns, by_content)
        if ep.late:
            self.counters.late_sentences += len(ep.keys)
            self.clock.split(max(0, ep.first_ns - self._published_end_ns))
            return []
        if not any(k in _POSITION_KINDS for _, k in ep.parts):
            return []
        fix = self._interpret(ep)
        self._published_tod = ep.tod_s
        self._published_end_ns = ep.last_ns
        self._published_keys = _single(ep.keys)
        c = self.counters
        c.epochs += 1
        if fix.has_fix:
            c.fixes += 1
        else:
            c.no_fix_epochs += 1
        return [fix]

    def _interpret(self, ep: _Epoch) -> GpsFix:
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

    def _solution(self, ep: _Epoch) -> _Solution:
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
            self._problem("field_errors", "fix reported without a position")
            self.counters.field_errors += 1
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

    def _utc(self, ep: _Epoch, rmc: Rmc | None,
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


def _single(keys: set[tuple[str, str]]) -> set[tuple[str, str]]:
    """The keys of sentences that come once per epoch."""
    return {k for k in keys if k[1] not in _REPEATABLE and k[0] != "P"}


def _satellites(ep: _Epoch, kind: str, talker: str) -> int | None:
    """Satellites in use: the combined (GN) count, else the sum over the talkers."""
    chosen = ep.parts[(talker, kind)]
    if talker == "GN":
        return getattr(chosen, "num_sats", None)
    counts = [n for (t, k), p in ep.parts.items()
              if k == kind and t != "GN" and (n := getattr(p, "num_sats", None)) is not None]
    return sum(counts) if counts else None


def _service_bits(ep: _Epoch) -> int:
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


class GpsStreamDecoder:
    """Framer + interpreters: feed raw serial bytes with their receive time, get fixes.

    A mixed UBX + NMEA stream: every sentence and frame is read; while NAV-PVT frames arrive
    (within 3 s) they give the fixes and the NMEA epochs are counted (``nmea_superseded``); a
    fix of one source for the receiver time just published by the other is dropped too, so
    there is one fix per receiver epoch whatever the order of the two outputs.
    """

    def __init__(self, config: InterpreterConfig | None = None) -> None:
        from ins_gps_bridge.ubx import UbxInterpreter

        self.config = config if config is not None else InterpreterConfig()
        self.counters = NmeaCounters()
        self.framer = NmeaFramer(self.counters, self.config.max_line_length)
        self.interpreter = NmeaInterpreter(self.config, self.counters)
        self.ubx = UbxInterpreter(self.counters)
        self._last_out: GpsFix | None = None

    def feed(self, data: bytes, rx_t_ns: int) -> list[GpsFix]:
        lines = self.framer.feed(data, rx_t_ns)
        out = self._framed(lines, rx_t_ns)
        self.interpreter.clock.bytes_at(rx_t_ns)
        return self._unique(out)

    def _framed(self, lines: list[str], rx_t_ns: int) -> list[GpsFix]:
        out: list[GpsFix] = []
        for line, start in zip(lines, self.framer.starts, strict=True):
            out.extend(self._nmea(self.interpreter.feed_line(line, rx_t_ns, start), rx_t_ns))
        for frame, start in self.framer.take_frames():
            out.extend(self.ubx.feed_frame(frame, start))
        return out

    def _drop(self, fixes: list[GpsFix]) -> None:
        c = self.counters
        c.nmea_superseded += len(fixes)
        c.epochs -= len(fixes)  # counted once, as the epochs of the other source
        c.fixes -= sum(f.has_fix for f in fixes)
        c.no_fix_epochs -= sum(not f.has_fix for f in fixes)

    def _nmea(self, fixes: list[GpsFix], now_ns: int) -> list[GpsFix]:
        last = self.ubx.last_pvt_rx_ns
        if fixes and last is not None and now_ns - last < _UBX_HOLD_NS:
            self._drop(fixes)
            return []
        return fixes

    def _unique(self, fixes: list[GpsFix]) -> list[GpsFix]:
        out: list[GpsFix] = []
        for f in fixes:
            prev = self._last_out
            if (prev is not None and prev.source != f.source
                    and prev.utc_time_of_day_s is not None and f.utc_time_of_day_s is not None
                    and abs(prev.utc_time_of_day_s - f.utc_time_of_day_s) < 1e-3):
                self._drop([f])
                continue
            self._last_out = f
            out.append(f)
        return out

    def poll(self, now_ns: int) -> list[GpsFix]:
        out = self._nmea(self.interpreter.poll(now_ns), now_ns)
        if self.interpreter.clock.quiet_since_ns(now_ns) > self.interpreter.clock.gap_ns():
            out += self.ubx.poll_quiet()
            if self.framer.pending:
                out += self._framed(self.framer.flush(), now_ns)
        return self._unique(out)

    def flush(self) -> list[GpsFix]:
        """End of the stream: close everything that is open."""
        last = self.interpreter.clock.last_byte_ns or 0
        out = self._framed(self.framer.flush(), last)
        out += self._nmea(self.interpreter.flush(), last)
        out += self.ubx.flush()
        return self._unique(out)

    def take_problems(self) -> list[Problem]:
        """The bad-input reports since the last call (oldest first)."""
        out = self.framer.problems + self.interpreter.problems + self.ubx.problems
        self.framer.problems = []
        self.interpreter.problems = []
        self.ubx.problems = []
        return out
