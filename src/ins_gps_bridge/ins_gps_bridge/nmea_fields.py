"""Reading the fields of the NMEA sentences the bridge uses (pure; no rclpy).

The fields are read by position with strict converters (an empty field means "not available";
a malformed field raises :class:`FieldError` and the sentence is dropped and counted) rather than
through pynmea2's attribute conversions, which return raw strings on failure and misread
NMEA 4.10 RMC as invalid. Known receiver variants are read tolerantly:

- GSA with more than the standard 17/18 fields (receivers that list more than 12 satellites or
  append a field of their own): the DOP triple and the system ID are found from the end; a
  system ID that is not a number is ignored (``variant`` is set, counted by the caller).
- A position without a fix (GGA quality 0, RMC status V): cold-start placeholders such as
  ``8960.0000`` latitude are not a field error; the position is simply not available, so the
  epoch still gives its NO_FIX message.
"""

from __future__ import annotations

import calendar
import math
import re
from collections.abc import Callable
from dataclasses import dataclass

__all__ = ["KMH_M_S", "KNOT_M_S", "FieldError", "Parsed", "parse_fields"]

KNOT_M_S = 1852.0 / 3600.0
KMH_M_S = 1.0 / 3.6


class FieldError(ValueError):
    """A field of a sentence that cannot be read (the sentence is dropped and counted)."""


def _f(data: list[str], i: int) -> str:
    return data[i].strip() if 0 <= i < len(data) else ""


def _float(s: str, what: str) -> float | None:
    if not s:
        return None
    try:
        v = float(s)
    except ValueError:
        raise FieldError(f"{what} {s!r} is not a number") from None
    if not math.isfinite(v):
        raise FieldError(f"{what} {s!r} is not finite")
    return v


def _int(s: str, what: str) -> int | None:
    if not s:
        return None
    try:
        return int(s)
    except ValueError:
        raise FieldError(f"{what} {s!r} is not an integer") from None


def _dm_degrees(value: str, what: str, deg_digits: int) -> float:
    head, _, _frac = value.partition(".")
    if len(head) < deg_digits + 2 or not head.isdigit():
        raise FieldError(f"{what} {value!r} is not (d)ddmm.mmmm")
    try:
        deg = int(head[:-2])
        minutes = float(value[len(head) - 2:])
    except ValueError:
        raise FieldError(f"{what} {value!r} is not (d)ddmm.mmmm") from None
    if minutes >= 60.0:
        raise FieldError(f"{what} {value!r} has minutes >= 60")
    return deg + minutes / 60.0


_HEMIS = {"latitude": ("N", "S"), "longitude": ("E", "W")}


def _angle(value: str, hemi: str, what: str, deg_digits: int, limit: float) -> float | None:
    """NMEA ``(d)ddmm.mmmm`` + hemisphere -> signed degrees."""
    if not value and not hemi:
        return None
    if not value or hemi not in _HEMIS[what]:
        raise FieldError(f"{what} {value!r},{hemi!r} is incomplete or has a wrong hemisphere")
    deg = _dm_degrees(value, what, deg_digits)
    if deg > limit:
        raise FieldError(f"{what} {value!r} is out of range")
    return -deg if hemi in ("S", "W") else deg


_TIME_RE = re.compile(r"^(\d\d)(\d\d)(\d\d)(\.\d+)?$")


def _time_of_day(s: str) -> float | None:
    """``hhmmss(.sss)`` -> seconds since UTC midnight; 23:59:60.x (leap second) gives 86400+x."""
    if not s:
        return None
    m = _TIME_RE.match(s)
    if not m:
        raise FieldError(f"time {s!r} is not hhmmss.ss")
    hh, mm, ss = int(m.group(1)), int(m.group(2)), int(m.group(3))
    frac = float(m.group(4)) if m.group(4) else 0.0
    if hh > 23 or mm > 59 or ss > 60 or (ss == 60 and (hh, mm) != (23, 59)):
        raise FieldError(f"time {s!r} is out of range")
    return hh * 3600.0 + mm * 60.0 + ss + frac


def _date_ddmmyy(s: str) -> tuple[int, int, int] | None:
    if not s:
        return None
    if len(s) != 6 or not s.isdigit():
        raise FieldError(f"date {s!r} is not ddmmyy")
    d, mo, yy = int(s[0:2]), int(s[2:4]), int(s[4:6])
    year = 1900 + yy if yy >= 80 else 2000 + yy
    return _check_date(year, mo, d, s)


def _check_date(year: int, month: int, day: int, raw: str) -> tuple[int, int, int]:
    if not (1 <= month <= 12) or not (1 <= day <= calendar.monthrange(year, month)[1]):
        raise FieldError(f"date {raw!r} does not exist")
    return (year, month, day)


# ---------------------------------------------------------------------------------------------
# Parsed sentences (only the fields the bridge uses)


@dataclass(frozen=True, slots=True)
class Gga:
    tod_s: float | None
    lat_deg: float | None
    lon_deg: float | None
    quality: int
    num_sats: int | None
    hdop: float | None
    alt_msl_m: float | None
    geoid_sep_m: float | None
    placeholder: bool = False  # a position that cannot be one (cold start), quality 0


@dataclass(frozen=True, slots=True)
class Rmc:
    tod_s: float | None
    active: bool
    lat_deg: float | None
    lon_deg: float | None
    speed_m_s: float | None
    course_deg: float | None
    date: tuple[int, int, int] | None
    mode: str
    placeholder: bool = False


@dataclass(frozen=True, slots=True)
class Vtg:
    course_deg: float | None
    speed_m_s: float | None
    mode: str


@dataclass(frozen=True, slots=True)
class Gsa:
    fix_type: int | None
    pdop: float | None
    hdop: float | None
    vdop: float | None
    system_id: int | None
    variant: bool = False  # non-standard layout read tolerantly


@dataclass(frozen=True, slots=True)
class Gst:
    tod_s: float | None
    sd_lat_m: float | None
    sd_lon_m: float | None
    sd_alt_m: float | None


@dataclass(frozen=True, slots=True)
class Zda:
    tod_s: float | None
    date: tuple[int, int, int] | None


@dataclass(frozen=True, slots=True)
class Gns:
    tod_s: float | None
    lat_deg: float | None
    lon_deg: float | None
    mode: str
    num_sats: int | None
    hdop: float | None
    alt_msl_m: float | None
    geoid_sep_m: float | None


@dataclass(frozen=True, slots=True)
class TimeOnly:
    """A sentence the bridge does not interpret but whose time of fix marks the epoch (GLL)."""

    tod_s: float | None


Parsed = Gga | Rmc | Vtg | Gsa | Gst | Zda | Gns | TimeOnly


def _position(d: list[str], i: int, valid: bool) -> tuple[float | None, float | None, bool]:
    """Latitude and longitude at fields ``i``..``i+3``; without a fix a placeholder that cannot
    be read is 'not available' instead of an error (third value True)."""
    try:
        return (_angle(_f(d, i), _f(d, i + 1), "latitude", 2, 90.0),
                _angle(_f(d, i + 2), _f(d, i + 3), "longitude", 3, 180.0), False)
    except FieldError:
        if valid:
            raise
        return None, None, True


def _gga(d: list[str]) -> Gga:
    q = _int(_f(d, 5), "GGA quality")
    quality = 0 if q is None else q
    lat, lon, placeholder = _position(d, 1, quality != 0)
    return Gga(_time_of_day(_f(d, 0)), lat, lon, quality, _int(_f(d, 6), "satellites"),
               _float(_f(d, 7), "HDOP"), _float(_f(d, 8), "altitude"),
               _float(_f(d, 10), "geoid separation"), placeholder)


def _rmc(d: list[str]) -> Rmc:
    status = _f(d, 1)
    if status not in ("A", "V", ""):
        raise FieldError(f"RMC status {status!r} is not A or V")
    lat, lon, placeholder = _position(d, 2, status == "A")
    kn = _float(_f(d, 6), "speed")
    return Rmc(_time_of_day(_f(d, 0)), status == "A", lat, lon,
               None if kn is None else kn * KNOT_M_S, _float(_f(d, 7), "course"),
               _date_ddmmyy(_f(d, 8)), _f(d, 11), placeholder)


def _vtg(d: list[str]) -> Vtg:
    # NMEA 2.3+: course T, course M, speed N, speed K, mode. Pre-2.3 receivers may omit the
    # unit letters ('VTG,054.7,,034.4,,005.5,,010.2,'); positions are the same.
    kn = _float(_f(d, 4), "speed")
    kmh = _float(_f(d, 6), "speed")
    speed = kn * KNOT_M_S if kn is not None else (None if kmh is None else kmh * KMH_M_S)
    return Vtg(_float(_f(d, 0), "course"), speed, _f(d, 8))


def _system_id(s: str) -> int | None:
    """NMEA 4.10 system ID (1 GPS … 6 NavIC, hex digit); anything else -> None."""
    if len(s) == 1 and s in "0123456789ABCDEFabcdef":
        return int(s, 16)
    return None


def _gsa(d: list[str]) -> Gsa:
    fix_type = _int(_f(d, 1), "GSA fix type")
    n = len(d)
    if n <= 17 or (n == 18 and (not _f(d, 17) or _system_id(_f(d, 17)) is not None)):
        return Gsa(fix_type, _float(_f(d, 14), "PDOP"), _float(_f(d, 15), "HDOP"),
                   _float(_f(d, 16), "VDOP"), _system_id(_f(d, 17)))
    # A variant: more satellite slots, or a field of its own after the system ID. The DOP
    # triple (decimal numbers, unlike satellite numbers) is at the standard place or is the
    # last three fields before an optional trailing system ID.
    for i in (14, n - 4, n - 3):
        fields = [_f(d, k) for k in range(i, i + 3)]
        if all("." in s for s in fields):
            pdop, hdop, vdop = (_float(s, "DOP") for s in fields)
            return Gsa(fix_type, pdop, hdop, vdop, _system_id(_f(d, i + 3)), variant=True)
    raise FieldError("GSA has no readable PDOP, HDOP, VDOP")


def _gst(d: list[str]) -> Gst:
    return Gst(_time_of_day(_f(d, 0)), _float(_f(d, 5), "latitude sigma"),
               _float(_f(d, 6), "longitude sigma"), _float(_f(d, 7), "altitude sigma"))


def _zda(d: list[str]) -> Zda:
    day, month, year = _int(_f(d, 1), "day"), _int(_f(d, 2), "month"), _int(_f(d, 3), "year")
    date = None
    if day is not None and month is not None and year is not None:
        date = _check_date(year, month, day, ",".join(d[1:4]))
    return Zda(_time_of_day(_f(d, 0)), date)


def _gns(d: list[str]) -> Gns:
    mode = _f(d, 5)
    lat, lon, _ = _position(d, 1, any(ch not in "NEMS" for ch in mode) if mode else False)
    return Gns(_time_of_day(_f(d, 0)), lat, lon, mode, _int(_f(d, 6), "satellites"),
               _float(_f(d, 7), "HDOP"), _float(_f(d, 8), "altitude"),
               _float(_f(d, 9), "geoid separation"))


def _gll(d: list[str]) -> TimeOnly:
    try:
        return TimeOnly(_time_of_day(_f(d, 4)))
    except FieldError:
        return TimeOnly(None)  # GLL is only used to mark the epoch: never an error


_PARSERS: dict[str, Callable[[list[str]], Parsed]] = {
    "GGA": _gga, "RMC": _rmc, "VTG": _vtg, "GSA": _gsa, "GST": _gst, "ZDA": _zda, "GNS": _gns,
    "GLL": _gll}
USED = frozenset(_PARSERS)


def parse_fields(kind: str, data: list[str]) -> Parsed:
    """The fields of a sentence of type ``kind`` (one of :data:`USED`)."""
    return _PARSERS[kind](data)
