"""NMEA 0183 interpretation: bytes from a serial line -> one :class:`GpsFix` per receiver epoch.

Pure (no rclpy); time is an argument (``rx_t_ns``, the caller's receive clock). Three stages:

1. :class:`NmeaFramer` cuts a byte stream into candidate sentences ``$...`` (without CR/LF),
   reassembling lines split across reads. Anything that cannot be a sentence is dropped and
   counted: bytes between sentences (u-blox UBX binary, line noise), sentences cut off by a new
   ``$`` (truncated), non-printable / non-ASCII bytes inside a sentence, over-long lines. Two
   sentences glued together without CR/LF (``...*5C$GPRMC,...``) are split and both kept.
2. Each candidate is parsed with ``pynmea2.parse(line, check=True)``: a missing or wrong checksum,
   an unknown sentence type or an unparsable line is counted and dropped. The fields are then read
   by position with strict converters (an empty field means "not available"; a malformed field
   drops the sentence and is counted) rather than through pynmea2's attribute conversions, which
   return raw strings on failure and misread NMEA 4.10 RMC as invalid.
3. :class:`NmeaInterpreter` groups the sentences of one epoch (same UTC time of day; sentences
   without a time, VTG and GSA, join the epoch they follow) and builds one :class:`GpsFix` when
   the epoch ends: a sentence with another time arrives, a sentence type repeats, or the line has
   been quiet for ``epoch_gap_s`` (see :meth:`NmeaInterpreter.poll`).

Interpretation (every talker: GP, GN, GL, GA, GB, BD, GQ; NMEA 2.x to 4.11):

- Fix status from GGA quality: 0 invalid, 6 dead reckoning, 7 manual, 8 simulator -> NO_FIX;
  1 GPS and 3 PPS -> FIX; 2 DGPS/SBAS -> SBAS_FIX; 4 RTK fixed, 5 RTK float -> GBAS_FIX. Without
  GGA, from GNS or RMC: RMC status must be ``A`` (NMEA 4.10 adds a navigational-status field
  after the mode; the mode indicator A/D/P/R/F/E/N decides as for GGA). No fix -> NaN
  latitude, longitude and altitude, never 0, 0 (an old SiRF receiver prints its last position
  with quality 0: still NO_FIX).
- Altitude above the WGS-84 ellipsoid: h = GGA altitude (MSL) + geoid separation N. A receiver
  that leaves N empty is taken as N = 0 (counted as ``no_geoid_separation``).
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
  80-99 -> 19xx, else 20xx) or ZDA in the same epoch, else the last date seen, advanced by one day
  when the time of day wraps past midnight. Never the computer's date. A leap second
  (``23:59:60.x``) cannot be written in POSIX time; it is reported as 23:59:59.999999999 of that
  day (so the time reference never runs backwards or jumps into the next day) and counted.
"""

from __future__ import annotations

import calendar
import math
import re
from collections.abc import Iterable
from dataclasses import dataclass, field
from enum import IntEnum

import pynmea2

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
    "Service",
    "WarningThrottle",
    "nmea_checksum",
    "with_checksum",
]

KNOT_M_S = 1852.0 / 3600.0
KMH_M_S = 1.0 / 3.6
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
# Sentences that are valid NMEA but carry nothing the bridge publishes (counted as 'ignored').
_IGNORED = frozenset({"GSV", "GLL", "TXT", "GBS", "GRS", "DTM", "THS", "HDT", "VLW", "RLM"})
# Sentences allowed several times in one epoch (one per constellation).
_REPEATABLE = frozenset({"GSA", "GSV", "TXT"})


def nmea_checksum(body: str) -> int:
    """XOR of the characters between ``$`` and ``*``."""
    c = 0
    for ch in body.encode("ascii"):
        c ^= ch
    return c


def with_checksum(body: str) -> str:
    """``$<body>*HH`` for a sentence body such as ``GPGGA,...`` (no CR/LF)."""
    return f"${body}*{nmea_checksum(body):02X}"


# ---------------------------------------------------------------------------------------------
# Counters and throttled warnings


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
    no_date: int = 0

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


def _clip(s: str, n: int = 60) -> str:
    return s if len(s) <= n else s[: n - 3] + "..."


# ---------------------------------------------------------------------------------------------
# Framing


_STOP = re.compile(rb"[\r\n$]|[^\x20-\x7e]")
_TAIL_CHECKSUM = re.compile(rb"\*[0-9A-Fa-f]{2}$")
_WHITESPACE = re.compile(rb"[\r\n]")
_LINE_END_OR_START = re.compile(rb"[\r\n$]")


class NmeaFramer:
    """Cuts a byte stream into candidate NMEA sentences (``$`` up to, not including, CR/LF)."""

    def __init__(self, counters: NmeaCounters, max_line_length: int = 120) -> None:
        self.counters = counters
        self.max_line_length = max_line_length
        self._buf = bytearray()
        self._discarding = False  # inside an over-long line: drop until the next line end
        self.problems: list[Problem] = []

    def _garbage(self, chunk: bytes | bytearray) -> None:
        n = len(chunk) - len(_WHITESPACE.findall(chunk))
        if n > 0:
            self.counters.garbage_bytes += n

    def feed(self, data: bytes) -> list[str]:
        """Add ``data``; return the complete candidate sentences it finished."""
        self.counters.bytes_in += len(data)
        buf = self._buf
        buf.extend(data)
        out: list[str] = []
        pos = 0
        n = len(buf)
        while pos < n:
            if self._discarding:
                m = _LINE_END_OR_START.search(buf, pos)
                if m is None:
                    pos = n
                    break
                self._discarding = False
                pos = m.start()
                continue
            start = buf.find(b"$", pos)
            if start < 0:
                self._garbage(buf[pos:])
                pos = n
                break
            if start > pos:
                self._garbage(buf[pos:start])
            m = _STOP.search(buf, start + 1)
            if m is None:
                # Incomplete: keep it for the next read unless it is already too long.
                if n - start > self.max_line_length:
                    self._overlong(buf, start, n)
                    pos = n
                    break
                pos = start
                break
            end = m.start()
            stop = buf[end]
            line = bytes(buf[start:end])
            if end - start > self.max_line_length:
                self._overlong(buf, start, end)
                pos = end
                continue
            if stop in (0x0D, 0x0A):
                out.append(line.decode("ascii"))
                pos = m.end()
            elif stop == 0x24:  # '$': a new sentence starts inside this one
                if _TAIL_CHECKSUM.search(line):
                    self.counters.concatenated += 1
                    out.append(line.decode("ascii"))
                else:
                    self.counters.truncated += 1
                    self.counters.garbage_bytes += len(line)
                    self.problems.append(Problem(
                        "truncated", f"sentence cut off by the next one: {_clip(line.decode())!r}"))
                pos = end
            else:  # a byte that is not printable ASCII
                self.counters.non_ascii += 1
                self.counters.garbage_bytes += len(line)
                self.problems.append(Problem(
                    "non_ascii", f"byte 0x{stop:02x} inside {_clip(line.decode())!r}"))
                pos = end
        del buf[:pos]
        return out

    def _overlong(self, buf: bytearray, start: int, end: int) -> None:
        self.counters.overlong += 1
        self.counters.garbage_bytes += end - start
        self.problems.append(Problem(
            "overlong", f"line longer than {self.max_line_length} characters dropped: "
            f"{_clip(bytes(buf[start:end]).decode('ascii', 'replace'))!r}"))
        self._discarding = True


# ---------------------------------------------------------------------------------------------
# Field converters (empty -> None; malformed -> _FieldError)


class _FieldError(ValueError):
    pass


def _f(data: list[str], i: int) -> str:
    return data[i].strip() if i < len(data) else ""


def _float(s: str, what: str) -> float | None:
    if not s:
        return None
    try:
        v = float(s)
    except ValueError:
        raise _FieldError(f"{what} {s!r} is not a number") from None
    if not math.isfinite(v):
        raise _FieldError(f"{what} {s!r} is not finite")
    return v


def _int(s: str, what: str) -> int | None:
    if not s:
        return None
    try:
        return int(s)
    except ValueError:
        raise _FieldError(f"{what} {s!r} is not an integer") from None


def _angle(value: str, hemi: str, what: str, deg_digits: int, limit: float) -> float | None:
    """NMEA ``(d)ddmm.mmmm`` + hemisphere -> signed degrees."""
    if not value and not hemi:
        return None
    if not value or hemi not in ("N", "S", "E", "W"):
        raise _FieldError(f"{what} {value!r},{hemi!r} is incomplete")
    head, _, _frac = value.partition(".")
    if len(head) < deg_digits + 2 or not head.isdigit():
        raise _FieldError(f"{what} {value!r} is not (d)ddmm.mmmm")
    try:
        deg = int(head[:-2])
        minutes = float(value[len(head) - 2:])
    except ValueError:
        raise _FieldError(f"{what} {value!r} is not (d)ddmm.mmmm") from None
    if minutes >= 60.0:
        raise _FieldError(f"{what} {value!r} has minutes >= 60")
    deg_f = deg + minutes / 60.0
    if deg_f > limit:
        raise _FieldError(f"{what} {value!r} is out of range")
    if (what == "latitude" and hemi not in ("N", "S")) or (
            what == "longitude" and hemi not in ("E", "W")):
        raise _FieldError(f"{what} hemisphere {hemi!r} is wrong")
    return -deg_f if hemi in ("S", "W") else deg_f


_TIME_RE = re.compile(r"^(\d\d)(\d\d)(\d\d)(\.\d+)?$")


def _time_of_day(s: str) -> float | None:
    """``hhmmss(.sss)`` -> seconds since UTC midnight; 23:59:60.x (leap second) gives 86400+x."""
    if not s:
        return None
    m = _TIME_RE.match(s)
    if not m:
        raise _FieldError(f"time {s!r} is not hhmmss.ss")
    hh, mm, ss = int(m.group(1)), int(m.group(2)), int(m.group(3))
    frac = float(m.group(4)) if m.group(4) else 0.0
    if hh > 23 or mm > 59 or ss > 60 or (ss == 60 and (hh, mm) != (23, 59)):
        raise _FieldError(f"time {s!r} is out of range")
    return hh * 3600.0 + mm * 60.0 + ss + frac


def _date_ddmmyy(s: str) -> tuple[int, int, int] | None:
    if not s:
        return None
    if len(s) != 6 or not s.isdigit():
        raise _FieldError(f"date {s!r} is not ddmmyy")
    d, mo, yy = int(s[0:2]), int(s[2:4]), int(s[4:6])
    year = 1900 + yy if yy >= 80 else 2000 + yy
    return _check_date(year, mo, d, s)


def _check_date(year: int, month: int, day: int, raw: str) -> tuple[int, int, int]:
    if not (1 <= month <= 12) or not (1 <= day <= calendar.monthrange(year, month)[1]):
        raise _FieldError(f"date {raw!r} does not exist")
    return (year, month, day)


# ---------------------------------------------------------------------------------------------
# Parsed sentences (only the fields the bridge uses)


@dataclass(frozen=True, slots=True)
class _Gga:
    tod_s: float | None
    lat_deg: float | None
    lon_deg: float | None
    quality: int
    num_sats: int | None
    hdop: float | None
    alt_msl_m: float | None
    geoid_sep_m: float | None


@dataclass(frozen=True, slots=True)
class _Rmc:
    tod_s: float | None
    active: bool
    lat_deg: float | None
    lon_deg: float | None
    speed_m_s: float | None
    course_deg: float | None
    date: tuple[int, int, int] | None
    mode: str


@dataclass(frozen=True, slots=True)
class _Vtg:
    course_deg: float | None
    speed_m_s: float | None
    mode: str


@dataclass(frozen=True, slots=True)
class _Gsa:
    fix_type: int | None
    pdop: float | None
    hdop: float | None
    vdop: float | None
    system_id: int | None


@dataclass(frozen=True, slots=True)
class _Gst:
    tod_s: float | None
    sd_lat_m: float | None
    sd_lon_m: float | None
    sd_alt_m: float | None


@dataclass(frozen=True, slots=True)
class _Zda:
    tod_s: float | None
    date: tuple[int, int, int] | None


@dataclass(frozen=True, slots=True)
class _Gns:
    tod_s: float | None
    lat_deg: float | None
    lon_deg: float | None
    mode: str
    num_sats: int | None
    hdop: float | None
    alt_msl_m: float | None
    geoid_sep_m: float | None


_Parsed = _Gga | _Rmc | _Vtg | _Gsa | _Gst | _Zda | _Gns


def _lat(d: list[str], i: int) -> float | None:
    return _angle(_f(d, i), _f(d, i + 1), "latitude", 2, 90.0)


def _lon(d: list[str], i: int) -> float | None:
    return _angle(_f(d, i), _f(d, i + 1), "longitude", 3, 180.0)


def _parse_fields(kind: str, d: list[str]) -> _Parsed:
    if kind == "GGA":
        q = _int(_f(d, 5), "GGA quality")
        return _Gga(_time_of_day(_f(d, 0)), _lat(d, 1), _lon(d, 3), 0 if q is None else q,
                    _int(_f(d, 6), "satellites"), _float(_f(d, 7), "HDOP"),
                    _float(_f(d, 8), "altitude"), _float(_f(d, 10), "geoid separation"))
    if kind == "RMC":
        status = _f(d, 1)
        if status not in ("A", "V", ""):
            raise _FieldError(f"RMC status {status!r} is not A or V")
        kn = _float(_f(d, 6), "speed")
        return _Rmc(_time_of_day(_f(d, 0)), status == "A", _lat(d, 2), _lon(d, 4),
                    None if kn is None else kn * KNOT_M_S, _float(_f(d, 7), "course"),
                    _date_ddmmyy(_f(d, 8)), _f(d, 11))
    if kind == "VTG":
        # NMEA 2.3+: course T, course M, speed N, speed K, mode. Pre-2.3 receivers may omit the
        # unit letters ('VTG,054.7,,034.4,,005.5,,010.2,'); positions are the same.
        kn = _float(_f(d, 4), "speed")
        kmh = _float(_f(d, 6), "speed")
        speed = kn * KNOT_M_S if kn is not None else (None if kmh is None else kmh * KMH_M_S)
        return _Vtg(_float(_f(d, 0), "course"), speed, _f(d, 8))
    if kind == "GSA":
        return _Gsa(_int(_f(d, 1), "GSA fix type"), _float(_f(d, 14), "PDOP"),
                    _float(_f(d, 15), "HDOP"), _float(_f(d, 16), "VDOP"),
                    _int(_f(d, 17), "system ID"))
    if kind == "GST":
        return _Gst(_time_of_day(_f(d, 0)), _float(_f(d, 5), "latitude sigma"),
                    _float(_f(d, 6), "longitude sigma"), _float(_f(d, 7), "altitude sigma"))
    if kind == "ZDA":
        day, month, year = _int(_f(d, 1), "day"), _int(_f(d, 2), "month"), _int(_f(d, 3), "year")
        date = None
        if day is not None and month is not None and year is not None:
            date = _check_date(year, month, day, ",".join(d[1:4]))
        return _Zda(_time_of_day(_f(d, 0)), date)
    if kind == "GNS":
        return _Gns(_time_of_day(_f(d, 0)), _lat(d, 1), _lon(d, 3), _f(d, 5),
                    _int(_f(d, 6), "satellites"), _float(_f(d, 7), "HDOP"),
                    _float(_f(d, 8), "altitude"), _float(_f(d, 9), "geoid separation"))
    raise AssertionError(kind)


_USED = frozenset({"GGA", "RMC", "VTG", "GSA", "GST", "ZDA", "GNS"})


# ---------------------------------------------------------------------------------------------
# Output


@dataclass(frozen=True, slots=True)
class GpsFix:
    """Everything one receiver epoch said, interpreted (SI units, ENU covariances).

    ``rx_t_ns`` is the caller's receive time of the epoch's first sentence. ``utc_t_ns`` is the
    receiver's UTC time as POSIX nanoseconds (None without a receiver date and time).
    Latitude, longitude and altitude are NaN unless ``status`` is a fix; ``alt_m`` is above
    the WGS-84 ellipsoid.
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
    epoch_gap_s: float = 0.2
    max_line_length: int = 120


@dataclass
class _Epoch:
    first_rx_ns: int
    last_rx_ns: int
    tod_s: float | None = None
    parts: dict[str, _Parsed] = field(default_factory=dict)
    gsa: list[_Gsa] = field(default_factory=list)
    talkers: set[str] = field(default_factory=set)
    system_ids: set[int] = field(default_factory=set)


class NmeaInterpreter:
    """Groups parsed sentences into epochs and interprets each epoch into a :class:`GpsFix`."""

    def __init__(self, config: InterpreterConfig, counters: NmeaCounters | None = None) -> None:
        self.config = config
        self.counters = counters if counters is not None else NmeaCounters()
        self.problems: list[Problem] = []
        self._epoch: _Epoch | None = None
        self._last_date: tuple[int, int, int] | None = None
        self._last_tod: float | None = None
        self._gap_ns = int(config.epoch_gap_s * 1e9)

    # -- input -----------------------------------------------------------------------------

    def feed_line(self, line: str, rx_t_ns: int) -> list[GpsFix]:
        """Interpret one candidate sentence received at ``rx_t_ns``; returns finished epochs."""
        c = self.counters
        c.sentences += 1
        try:
            msg = pynmea2.parse(line, check=True)
        except pynmea2.ChecksumError as exc:
            c.checksum_errors += 1
            self._problem("checksum_errors", f"{exc.args[0]}: {_clip(line)!r}")
            return []
        except pynmea2.SentenceTypeError:
            c.unknown_types += 1
            self._problem("unknown_types", f"unknown sentence type: {_clip(line)!r}")
            return []
        except (pynmea2.ParseError, ValueError, IndexError, TypeError, AttributeError):
            c.parse_errors += 1
            self._problem("parse_errors", f"not an NMEA sentence: {_clip(line)!r}")
            return []
        kind = getattr(msg, "sentence_type", None)
        talker = getattr(msg, "talker", None)
        if not isinstance(kind, str) or not isinstance(talker, str):
            # Proprietary ($PUBX, $PSRF...) or query sentences: valid, not used.
            c.sentences_ok += 1
            c.ignored += 1
            return []
        if kind not in _USED:
            c.sentences_ok += 1
            c.ignored += 1
            if kind == "GSV" and self._epoch is not None:
                self._epoch.talkers.add(talker)  # constellations in view (service bits)
            return []
        try:
            parsed = _parse_fields(kind, list(msg.data))
        except _FieldError as exc:
            c.field_errors += 1
            self._problem("field_errors", f"{talker}{kind}: {exc}")
            return []
        c.sentences_ok += 1
        tod = getattr(parsed, "tod_s", None)
        out = self._maybe_close_for(kind, tod, rx_t_ns)
        ep = self._epoch
        assert ep is not None
        ep.last_rx_ns = rx_t_ns
        if tod is not None and ep.tod_s is None:
            ep.tod_s = tod
        ep.talkers.add(talker)
        if isinstance(parsed, _Gsa):
            ep.gsa.append(parsed)
            if parsed.system_id is not None:
                ep.system_ids.add(parsed.system_id)
        else:
            ep.parts[kind] = parsed
        return out

    def _maybe_close_for(self, kind: str, tod: float | None, rx_t_ns: int) -> list[GpsFix]:
        """Close the open epoch if ``kind``/``tod`` cannot belong to it; ensure one is open."""
        out: list[GpsFix] = []
        ep = self._epoch
        if ep is not None:
            stale = rx_t_ns - ep.last_rx_ns > self._gap_ns
            new_time = tod is not None and ep.tod_s is not None and abs(tod - ep.tod_s) > 5e-4
            repeated = kind not in _REPEATABLE and kind in ep.parts
            if stale or new_time or repeated:
                out.extend(self._close())
                ep = None
        if ep is None:
            self._epoch = _Epoch(first_rx_ns=rx_t_ns, last_rx_ns=rx_t_ns)
        else:
            ep.last_rx_ns = rx_t_ns
        return out

    def poll(self, now_ns: int) -> list[GpsFix]:
        """Close the open epoch if the line has been quiet for ``epoch_gap_s`` until ``now_ns``."""
        ep = self._epoch
        if ep is not None and now_ns - ep.last_rx_ns > self._gap_ns:
            return self._close()
        return []

    def flush(self) -> list[GpsFix]:
        """Close the open epoch now (end of a stream)."""
        return self._close() if self._epoch is not None else []

    def _problem(self, kind: str, detail: str) -> None:
        if len(self.problems) < 1000:
            self.problems.append(Problem(kind, detail))

    # -- interpretation --------------------------------------------------------------------

    def _close(self) -> list[GpsFix]:
        """End the open epoch: its fix, or nothing when it held no position sentence."""
        ep = self._epoch
        assert ep is not None
        self._epoch = None
        if not ep.parts.keys() & {"GGA", "RMC", "GNS"}:
            return []
        fix = self._interpret(ep)
        c = self.counters
        c.epochs += 1
        if fix.has_fix:
            c.fixes += 1
        else:
            c.no_fix_epochs += 1
        return [fix]

    def _interpret(self, ep: _Epoch) -> GpsFix:
        cfg = self.config
        gga = ep.parts.get("GGA")
        rmc = ep.parts.get("RMC")
        vtg = ep.parts.get("VTG")
        gst = ep.parts.get("GST")
        zda = ep.parts.get("ZDA")
        gns = ep.parts.get("GNS")
        assert gga is None or isinstance(gga, _Gga)
        assert rmc is None or isinstance(rmc, _Rmc)
        assert vtg is None or isinstance(vtg, _Vtg)
        assert gst is None or isinstance(gst, _Gst)
        assert zda is None or isinstance(zda, _Zda)
        assert gns is None or isinstance(gns, _Gns)

        # Fix status and position source.
        status = FixStatus.NO_FIX
        lat = lon = alt_msl = sep = hdop = None
        num_sats = None
        quality: int | None = None
        if gga is not None:
            quality = gga.quality
            status = _GGA_QUALITY_STATUS.get(gga.quality, FixStatus.NO_FIX)
            lat, lon, alt_msl, sep = gga.lat_deg, gga.lon_deg, gga.alt_msl_m, gga.geoid_sep_m
            hdop, num_sats = gga.hdop, gga.num_sats
        elif gns is not None:
            modes = [_MODE_STATUS.get(ch, FixStatus.NO_FIX) for ch in gns.mode] or [
                FixStatus.NO_FIX]
            status = max(modes)
            lat, lon, alt_msl, sep = gns.lat_deg, gns.lon_deg, gns.alt_msl_m, gns.geoid_sep_m
            hdop, num_sats = gns.hdop, gns.num_sats
        elif rmc is not None:
            if rmc.active:
                status = _MODE_STATUS.get(rmc.mode, FixStatus.NO_FIX) if rmc.mode else FixStatus.FIX
            lat, lon = rmc.lat_deg, rmc.lon_deg
        if status != FixStatus.NO_FIX and (lat is None or lon is None):
            self._problem("field_errors", "fix reported without a position")
            self.counters.field_errors += 1
            status = FixStatus.NO_FIX

        gsa_vdop = next((g.vdop for g in ep.gsa if g.vdop is not None), None)
        gsa_hdop = next((g.hdop for g in ep.gsa if g.hdop is not None), None)
        if hdop is None:
            hdop = gsa_hdop

        nan = math.nan
        cov: tuple[float, ...] = (0.0,) * 9
        cov_type = CovarianceType.UNKNOWN
        vel: tuple[float, float, float] | None = None
        if status == FixStatus.NO_FIX:
            lat_o = lon_o = alt_o = nan
        else:
            assert lat is not None and lon is not None
            lat_o, lon_o = lat, lon
            if alt_msl is None:
                alt_o = nan
            else:
                if sep is None:
                    self.counters.no_geoid_separation += 1
                    sep = 0.0
                alt_o = alt_msl + sep
            if (gst is not None and gst.sd_lat_m is not None and gst.sd_lon_m is not None
                    and gst.sd_alt_m is not None):
                cov = _diag(gst.sd_lon_m ** 2, gst.sd_lat_m ** 2, gst.sd_alt_m ** 2)
                cov_type = CovarianceType.DIAGONAL_KNOWN
            elif hdop is not None:
                vd = gsa_vdop if gsa_vdop is not None else cfg.vdop_fallback_factor * hdop
                h_var = (hdop * cfg.uere_m) ** 2
                cov = _diag(h_var, h_var, (vd * cfg.uere_m) ** 2)
                cov_type = CovarianceType.APPROXIMATED
            vel = self._velocity(rmc, vtg)

        service = 0
        for t in ep.talkers:
            service |= int(_TALKER_SERVICE.get(t, 0))
        for sid in ep.system_ids:
            service |= int(_SYSTEM_ID_SERVICE.get(sid, 0))
        if service == 0:
            service = int(Service.GPS)

        tod = ep.tod_s
        utc_ns: int | None = None
        leap = False
        date = (rmc.date if rmc is not None else None) or (zda.date if zda is not None else None)
        if tod is not None:
            if date is None and self._last_date is not None and self._last_tod is not None:
                date = self._last_date
                if tod + 43200.0 < self._last_tod:  # wrapped past midnight
                    date = _next_day(date)
            if date is not None:
                day_ns = calendar.timegm((date[0], date[1], date[2], 0, 0, 0)) * 1_000_000_000
                if tod >= 86400.0:
                    leap = True
                    self.counters.leap_seconds += 1
                    utc_ns = day_ns + 86_400_000_000_000 - 1
                else:
                    utc_ns = day_ns + round(tod * 1e9)
                self._last_date, self._last_tod = date, tod
            else:
                self.counters.no_date += 1
        vs = cfg.velocity_stddev_m_s ** 2
        return GpsFix(
            rx_t_ns=ep.first_rx_ns, status=status, service=service, lat_deg=lat_o,
            lon_deg=lon_o, alt_m=alt_o, position_cov_enu_m2=cov, cov_type=cov_type,
            vel_enu_m_s=vel, vel_cov_enu_m2_s2=(vs, vs, UNKNOWN_VARIANCE),
            utc_time_of_day_s=tod, utc_t_ns=utc_ns, leap_second=leap, quality=quality,
            num_sats=num_sats, hdop=hdop, vdop=gsa_vdop,
            sentence_types=tuple(sorted(set(ep.parts) | ({"GSA"} if ep.gsa else set()))),
        )

    def _velocity(self, rmc: _Rmc | None, vtg: _Vtg | None) -> tuple[float, float, float] | None:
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


def _diag(a: float, b: float, c: float) -> tuple[float, ...]:
    return (a, 0.0, 0.0, 0.0, b, 0.0, 0.0, 0.0, c)


def _next_day(date: tuple[int, int, int]) -> tuple[int, int, int]:
    y, m, d = date
    if d < calendar.monthrange(y, m)[1]:
        return (y, m, d + 1)
    if m < 12:
        return (y, m + 1, 1)
    return (y + 1, 1, 1)


class GpsStreamDecoder:
    """Framer + interpreter: feed raw serial bytes with their receive time, get fixes."""

    def __init__(self, config: InterpreterConfig | None = None) -> None:
        self.config = config if config is not None else InterpreterConfig()
        self.counters = NmeaCounters()
        self.framer = NmeaFramer(self.counters, self.config.max_line_length)
        self.interpreter = NmeaInterpreter(self.config, self.counters)

    def feed(self, data: bytes, rx_t_ns: int) -> list[GpsFix]:
        out: list[GpsFix] = []
        for line in self.framer.feed(data):
            out.extend(self.interpreter.feed_line(line, rx_t_ns))
        return out

    def poll(self, now_ns: int) -> list[GpsFix]:
        return self.interpreter.poll(now_ns)

    def flush(self) -> list[GpsFix]:
        return self.interpreter.flush()

    def take_problems(self) -> list[Problem]:
        """The bad-input reports since the last call (oldest first)."""
        out = self.framer.problems + self.interpreter.problems
        self.framer.problems = []
        self.interpreter.problems = []
        return out
