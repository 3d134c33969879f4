"""The simulated receiver's output: its configuration, the truth it samples, and the NMEA
sentences and UBX frames of each epoch (pure; see :mod:`ins_gps_bridge.sim_receiver` for the
styles, the pacing and the pty writer that use them)."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from datetime import UTC, datetime, timedelta
from typing import Any

import numpy as np

from ins_gps_bridge.nmea import KNOT_M_S, with_checksum
from ins_sim.geodesy import enu_to_geodetic

__all__ = [
    "GPS_UTC_LEAP_S",
    "STYLES",
    "CircleTruth",
    "SimReceiverConfig",
    "TruthFn",
    "truth_function",
    "ubx_nav_frames",
]

STYLES = ("ublox6", "ublox_m8", "ublox_f9", "sirf", "mtk", "gpgl", "quectel")

TruthFn = Callable[[float], tuple[Sequence[float], Sequence[float]]]
"""``t_s -> (pos_enu_m, vel_enu_m_s)``: truth relative to the origin, ENU."""


@dataclass(frozen=True)
class SimReceiverConfig:
    """Settings of the simulated receiver (SI units)."""

    rate_hz: float = 1.0
    style: str = "ublox_m8"
    seed: int = 0
    origin_llh: tuple[float, float, float] = (47.3769, 8.5417, 460.0)  # Zurich, h ellipsoidal
    geoid_separation_m: float = 47.4
    horizontal_sigma_m: float = 1.5
    vertical_sigma_m: float = 3.0
    velocity_sigma_m_s: float = 0.05
    num_sats: int = 9
    hdop: float = 0.9
    vdop: float = 1.4
    pdop: float = 1.7
    start_utc: datetime = datetime(2000, 6, 15, 10, 0, 0, tzinfo=UTC)
    no_fix_periods: tuple[tuple[float, float], ...] = ()
    outages: tuple[tuple[float, float], ...] = ()
    inject_ubx: bool = False  # write a binary UBX frame between epochs (u-blox NMEA+UBX output)
    baud: int = 9600  # pace of the writer, 10 bits a byte; 0 = each epoch in one burst
    output_delay_s: float = 0.0  # from the epoch's time to its first byte (real ones: 20-50 ms)
    geoid_separation_in_gga: bool = True
    cold_start_placeholder: bool = False  # no-fix GGA with the 8960.0000 placeholder latitude
    cold_start_date: datetime | None = None  # no-fix RMC (status V) date from a wrong clock
    nmea: bool = True
    ubx_nav: bool = False  # UBX-NAV-PVT (+ NAV-COV with ubx_cov) before the NMEA of each epoch
    ubx_cov: bool = True
    ubx_first: bool = True  # UBX frames before the epoch's NMEA (False: after)
    stall_s: float = 0.0  # the writer stops this long inside every stall_every-th epoch …
    stall_every: int = 0  # … (0 = never) after its stall_after-th sentence (a USB stall)
    stall_after: int = 2

    def __post_init__(self) -> None:
        if self.style not in STYLES:
            raise ValueError(f"unknown receiver style {self.style!r}; one of: {', '.join(STYLES)}")
        if self.baud < 0:
            raise ValueError(f"baud must be >= 0, got {self.baud}")
        if not (0.0 < self.rate_hz <= 50.0):
            raise ValueError(f"rate_hz must be in (0, 50], got {self.rate_hz}")


@dataclass(frozen=True)
class CircleTruth:
    """A small truth trajectory: at rest for ``rest_s``, then a horizontal circle at constant
    speed, centred ``radius_m`` north of the origin (for tests and demos without ``ins_sim``)."""

    radius_m: float = 50.0
    speed_m_s: float = 5.0
    rest_s: float = 0.0

    def __call__(self, t_s: float) -> tuple[Sequence[float], Sequence[float]]:
        if t_s <= self.rest_s:
            return (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
        w = self.speed_m_s / self.radius_m
        a = w * (t_s - self.rest_s)  # angle swept, counter-clockwise seen from above
        pos = (self.radius_m * math.sin(a), self.radius_m * (1.0 - math.cos(a)), 0.0)
        vel = (self.speed_m_s * math.cos(a), self.speed_m_s * math.sin(a), 0.0)
        return pos, vel


def truth_function(truth: Any) -> TruthFn:
    """Adapt an ``ins_sim`` trajectory (``sample(t)`` -> ``pos_n_m``, ``vel_n_m_s``) or a
    callable to :data:`TruthFn`."""
    sample = getattr(truth, "sample", None)
    if callable(sample):
        def fn(t_s: float) -> tuple[Sequence[float], Sequence[float]]:
            s = sample(t_s)
            return (tuple(np.asarray(s.pos_n_m, dtype=float).reshape(3)),
                    tuple(np.asarray(s.vel_n_m_s, dtype=float).reshape(3)))
        return fn
    if callable(truth):
        return truth
    raise TypeError("truth must be a callable t -> (pos_enu_m, vel_enu_m_s) or a trajectory "
                    "with sample(t)")


def _origin_of(truth: Any, default: tuple[float, float, float]) -> tuple[float, float, float]:
    o = getattr(truth, "origin_llh", None)
    if o is None:
        return default
    lat, lon, h = (float(v) for v in o)
    return (lat, lon, h)


# ---------------------------------------------------------------------------------------------
# Sentence formatting


def _lat_field(lat_deg: float, decimals: int) -> str:
    hemi = "N" if lat_deg >= 0 else "S"
    a = abs(lat_deg)
    d = int(a)
    m = round((a - d) * 60.0, decimals)
    if m >= 60.0:
        d, m = d + 1, 0.0
    return f"{d:02d}{m:0{3 + decimals}.{decimals}f},{hemi}"


def _lon_field(lon_deg: float, decimals: int) -> str:
    hemi = "E" if lon_deg >= 0 else "W"
    a = abs(lon_deg)
    d = int(a)
    m = round((a - d) * 60.0, decimals)
    if m >= 60.0:
        d, m = d + 1, 0.0
    return f"{d:03d}{m:0{3 + decimals}.{decimals}f},{hemi}"


def _time_field(t: datetime, decimals: int) -> str:
    frac = t.microsecond / 1e6
    s = f"{t.hour:02d}{t.minute:02d}{t.second:02d}"
    return s + f"{frac:.{decimals}f}"[1:]


_SATS: dict[str, list[tuple[int, int, int, int]]] = {
    # talker -> (id, elevation deg, azimuth deg, C/N0 dB-Hz)
    "GP": [(2, 61, 48, 44), (5, 35, 112, 40), (12, 72, 276, 46), (15, 18, 203, 33),
           (20, 44, 307, 41), (25, 27, 61, 38), (29, 9, 154, 28)],
    "GL": [(65, 42, 85, 39), (72, 58, 320, 43), (81, 21, 188, 34)],
    "GA": [(7, 49, 132, 41), (27, 33, 254, 37), (30, 64, 17, 45)],
    "GB": [(19, 38, 98, 36), (22, 55, 214, 42)],
}
_SYSTEM_IDS = {"GP": 1, "GL": 2, "GA": 3, "GB": 4}


def _gsv(talker: str, sats: list[tuple[int, int, int, int]], signal_id: str | None) -> list[str]:
    n = len(sats)
    pages = max(1, math.ceil(n / 4))
    out = []
    for p in range(pages):
        chunk = sats[4 * p: 4 * p + 4]
        fields = [f"{talker}GSV", str(pages), str(p + 1), f"{n:02d}"]
        for sid, el, az, cn in chunk:
            fields += [f"{sid:02d}", f"{el:02d}", f"{az:03d}", f"{cn:02d}"]
        if signal_id is not None:
            fields.append(signal_id)
        out.append(",".join(fields))
    return out


def _gsa(talker: str, fix: bool, ids: list[int], cfg: SimReceiverConfig,
         system_id: int | None) -> str:
    used = [f"{i:02d}" for i in ids[:12]] if fix else []
    used += [""] * (12 - len(used))
    dops = ([f"{cfg.pdop:.2f}", f"{cfg.hdop:.2f}", f"{cfg.vdop:.2f}"] if fix
            else ["99.99", "99.99", "99.99"])
    fields = [f"{talker}GSA", "A", "3" if fix else "1", *used, *dops]
    if system_id is not None:
        fields.append(str(system_id))
    return ",".join(fields)


def _in(periods: Sequence[tuple[float, float]], t: float) -> bool:
    return any(a <= t < b for a, b in periods)


@dataclass
class _State:
    rng: np.random.Generator
    last_pos: tuple[float, float, float] | None = None  # last fix (lat, lon, h) for SiRF


@dataclass(frozen=True)
class _Style:
    """How a receiver family prints (talkers, NMEA version, decimals, sentence order)."""

    talker: str  # of the position sentences
    version: str
    dec_time: int
    dec_ll: int
    constellations: tuple[str, ...]
    gsa_talker: str | None  # None: each constellation its own talker
    system_ids: bool
    position_talkers: tuple[str, ...]  # several: one GGA/RMC per talker (GP + GL receivers)
    order: tuple[str, ...]  # GGA RMC VTG GSA GSV GLL GST ZDA


_STYLE_TABLE = {
    "ublox6": _Style("GP", "2.3", 2, 5, ("GP",), "GP", False, ("GP",),
                     ("RMC", "VTG", "GGA", "GSA", "GSV", "GLL", "GST", "ZDA")),
    "ublox_m8": _Style("GN", "4.0", 2, 5, ("GP", "GL"), "GN", False, ("GN",),
                       ("RMC", "VTG", "GGA", "GSA", "GSV", "GLL", "GST", "ZDA")),
    "ublox_f9": _Style("GN", "4.10", 2, 5, ("GP", "GL", "GA", "GB"), "GN", True, ("GN",),
                       ("RMC", "VTG", "GGA", "GSA", "GSV", "GLL", "GST", "ZDA")),
    "sirf": _Style("GP", "2.2", 3, 4, ("GP",), "GP", False, ("GP",),
                   ("GGA", "GSA", "GSV", "RMC", "VTG")),
    "mtk": _Style("GP", "3.01", 3, 4, ("GP",), "GP", False, ("GP",),
                  ("RMC", "VTG", "GGA", "GSA", "GSV")),
    "gpgl": _Style("GP", "4.0", 2, 5, ("GP", "GL"), None, False, ("GP", "GL"),
                   ("GGA", "RMC", "VTG", "GSA", "GSV", "GST")),
    "quectel": _Style("GN", "4.0", 3, 4, ("GP", "GL"), None, False, ("GN",),
                      ("RMC", "VTG", "GGA", "GSA", "GSV", "GLL", "TXT", "PQTM")),
}


@dataclass(frozen=True)
class _Meas:
    """One epoch's receiver output before formatting."""

    k: int
    utc: datetime
    fix: bool
    lat: float
    lon: float
    h: float
    speed: float
    course: float


def _measure(k: int, truth: TruthFn, cfg: SimReceiverConfig,
             origin: tuple[float, float, float], st: _State) -> _Meas:
    t_s = k / cfg.rate_hz
    pos, vel = truth(t_s)
    noise = st.rng.standard_normal(6)  # always drawn: the noise sequence does not depend on fixes
    pos_n = np.asarray(pos, dtype=float) + np.array([
        cfg.horizontal_sigma_m * noise[0], cfg.horizontal_sigma_m * noise[1],
        cfg.vertical_sigma_m * noise[2]])
    vel_n = np.asarray(vel, dtype=float) + cfg.velocity_sigma_m_s * np.array(
        [noise[3], noise[4], 0.0])
    lat_a, lon_a, h_a = enu_to_geodetic(pos_n, origin)
    speed = math.hypot(float(vel_n[0]), float(vel_n[1]))
    course = math.degrees(math.atan2(float(vel_n[0]), float(vel_n[1]))) % 360.0
    fix = not _in(cfg.no_fix_periods, t_s)
    m = _Meas(k, cfg.start_utc + timedelta(seconds=t_s), fix, float(lat_a), float(lon_a),
              float(h_a), speed, course)
    if fix:
        st.last_pos = (m.lat, m.lon, m.h)
    return m


def _ll(lat: float, lon: float, sty: _Style) -> str:
    return f"{_lat_field(lat, sty.dec_ll)},{_lon_field(lon, sty.dec_ll)}"


def _gga_body(m: _Meas, sty: _Style, talker: str, cfg: SimReceiverConfig, st: _State) -> str:
    tm = _time_field(m.utc, sty.dec_time)
    sep = f"{cfg.geoid_separation_m:.1f}" if cfg.geoid_separation_in_gga else ""
    if m.fix:
        return (f"{talker}GGA,{tm},{_ll(m.lat, m.lon, sty)},1,{cfg.num_sats:02d},"
                f"{cfg.hdop:.2f},{m.h - cfg.geoid_separation_m:.1f},M,{sep},M,,")
    if sty.version == "2.2" and st.last_pos is not None:
        # SiRF keeps printing its last position without a fix.
        la, lo, hh = st.last_pos
        return (f"{talker}GGA,{tm},{_ll(la, lo, sty)},0,00,,"
                f"{hh - cfg.geoid_separation_m:.1f},M,{sep},M,,")
    if cfg.cold_start_placeholder:
        return f"{talker}GGA,{tm},8960.0000,N,00000.0000,E,0,00,99.9,0.0,M,0.0,M,,"
    return f"{talker}GGA,{tm},,,,,0,00,99.99,,,,,,"


def _ll_or_empty(m: _Meas, sty: _Style, st: _State) -> str:
    if m.fix:
        return _ll(m.lat, m.lon, sty)
    if sty.version == "2.2" and st.last_pos is not None:
        return _ll(st.last_pos[0], st.last_pos[1], sty)
    return ",,,"


def _rmc_body(m: _Meas, sty: _Style, talker: str, cfg: SimReceiverConfig, st: _State) -> str:
    utc = m.utc if m.fix or cfg.cold_start_date is None else cfg.cold_start_date
    date = f"{utc.day:02d}{utc.month:02d}{utc.year % 100:02d}"
    course = f"{m.course:.2f}" if m.fix and m.speed >= 0.1 else ""
    speed = f"{m.speed / KNOT_M_S:.3f}" if m.fix else ""
    fields = [f"{talker}RMC", _time_field(m.utc, sty.dec_time), "A" if m.fix else "V",
              _ll_or_empty(m, sty, st), speed, course, date, "", ""]
    if sty.version != "2.2":
        fields.append("A" if m.fix else "N")
    if sty.version == "4.10":
        fields.append("V")  # navigational status: V = equipment does not give status
    return ",".join(fields)


def _vtg_body(m: _Meas, sty: _Style, talker: str) -> str:
    course = f"{m.course:.2f}" if m.speed >= 0.1 else ""
    body = (f"{talker}VTG,{course},T,,M,{m.speed / KNOT_M_S:.3f},N,{m.speed * 3.6:.3f},K"
            if m.fix else f"{talker}VTG,,,,,,,,")
    if sty.version != "2.2":  # NMEA 2.2 VTG has no mode field
        body += ",A" if m.fix else ",N"
    return body


def _gst_body(m: _Meas, sty: _Style, talker: str, cfg: SimReceiverConfig) -> str:
    tm = _time_field(m.utc, sty.dec_time)
    if not m.fix:
        return f"{talker}GST,{tm},,,,,,,"
    hs = cfg.horizontal_sigma_m
    return (f"{talker}GST,{tm},{hs * 1.2:.1f},{hs:.1f},{hs:.1f},0.0,{hs:.1f},{hs:.1f},"
            f"{cfg.vertical_sigma_m:.1f}")


def _sat_bodies(m: _Meas, sty: _Style, cfg: SimReceiverConfig) -> tuple[list[str], list[str]]:
    gsa, gsv = [], []
    signal = "1" if sty.system_ids else None
    for t in sty.constellations:
        ids = [s[0] for s in _SATS[t]]
        gsa.append(_gsa(sty.gsa_talker or t, m.fix, ids, cfg,
                        _SYSTEM_IDS[t] if sty.system_ids else None))
        gsv += _gsv(t, _SATS[t], signal)
    return gsa, gsv


def _epoch_sentences(k: int, truth: TruthFn, cfg: SimReceiverConfig, origin: tuple[float, float,
                     float], st: _State) -> list[str]:
    """The sentences (with checksums, no CR/LF) of epoch ``k`` in the style's order."""
    sty = _STYLE_TABLE[cfg.style]
    m = _measure(k, truth, cfg, origin, st)
    tm = _time_field(m.utc, sty.dec_time)
    mode = ("," + ("A" if m.fix else "N")) if sty.version != "2.2" else ""
    gsa, gsv = _sat_bodies(m, sty, cfg)
    pt = sty.position_talkers
    parts = {
        "GGA": [_gga_body(m, sty, t, cfg, st) for t in pt],
        "RMC": [_rmc_body(m, sty, t, cfg, st) for t in pt],
        "VTG": [_vtg_body(m, sty, sty.talker)],
        "GSA": gsa,
        "GSV": gsv,
        "GLL": [f"{sty.talker}GLL,{_ll_or_empty(m, sty, st)},{tm},{'A' if m.fix else 'V'}"
                + mode],
        "GST": [_gst_body(m, sty, sty.talker, cfg)],
        "ZDA": [f"{sty.talker}ZDA,{tm},{m.utc.day:02d},{m.utc.month:02d},{m.utc.year:04d},"
                "00,00"],
        "TXT": ["GPTXT,01,01,02,ANTSTATUS=OK"],
        # Quectel's proprietary estimated position error (after everything else)
        "PQTM": [f"PQTMEPE,2,{cfg.horizontal_sigma_m:.3f},{cfg.horizontal_sigma_m:.3f},"
                 f"{cfg.vertical_sigma_m:.3f},{cfg.horizontal_sigma_m * 1.414:.3f},"
                 f"{math.hypot(cfg.horizontal_sigma_m * 1.414, cfg.vertical_sigma_m):.3f}"],
    }
    return [with_checksum(b) for kind in sty.order for b in parts[kind]]


def _ubx_frame(k: int) -> bytes:
    """A UBX-NAV-TIMEGPS-like binary frame (sync chars, class/id, length, payload, checksum)."""
    payload = bytes((k * 7 + i * 13) % 256 for i in range(16))
    body = bytes([0x01, 0x20]) + len(payload).to_bytes(2, "little") + payload
    a = b = 0
    for ch in body:
        a = (a + ch) & 0xFF
        b = (b + a) & 0xFF
    return b"\xb5\x62" + body + bytes([a, b])


_GPS_EPOCH = datetime(1980, 1, 6, tzinfo=UTC)
GPS_UTC_LEAP_S = 18
"""GPS − UTC in seconds (since 2017) used for the simulated iTOW."""


def ubx_nav_frames(k: int, truth: Any, cfg: SimReceiverConfig, st: _State | None = None,
                   origin: tuple[float, float, float] | None = None) -> list[bytes]:
    """UBX-NAV-PVT and (with ``cfg.ubx_cov``) UBX-NAV-COV of epoch ``k``, built with pyubx2.

    With ``st`` the measurement shares the NMEA sentences' noise draw (call after
    :func:`_epoch_sentences` for the same epoch with a copy of the state)."""
    from pyubx2 import GET, UBXMessage

    state = st if st is not None else _State(np.random.default_rng(cfg.seed))
    m = _measure(k, truth_function(truth), cfg, origin or _origin_of(truth, cfg.origin_llh),
                 state)
    gps_s = (m.utc - _GPS_EPOCH).total_seconds() + GPS_UTC_LEAP_S
    itow = round((gps_s % 604800.0) * 1000.0)
    chi = math.radians(m.course)
    vel_n, vel_e = m.speed * math.cos(chi), m.speed * math.sin(chi)
    pvt = UBXMessage(
        "NAV", "NAV-PVT", GET, iTOW=itow, year=m.utc.year, month=m.utc.month, day=m.utc.day,
        hour=m.utc.hour, min=m.utc.minute, second=m.utc.second, validDate=1, validTime=1,
        fullyResolved=1, tAcc=30, nano=m.utc.microsecond * 1000, fixType=3 if m.fix else 0,
        gnssFixOk=int(m.fix), numSV=cfg.num_sats if m.fix else 0, lon=m.lon, lat=m.lat,
        height=round(m.h * 1000.0), hMSL=round((m.h - cfg.geoid_separation_m) * 1000.0),
        hAcc=round(cfg.horizontal_sigma_m * 1000.0), vAcc=round(cfg.vertical_sigma_m * 1000.0),
        velN=round(vel_n * 1000.0), velE=round(vel_e * 1000.0), velD=0,
        gSpeed=round(m.speed * 1000.0), headMot=m.course,
        sAcc=round(cfg.velocity_sigma_m_s * 1000.0), headAcc=1.0, pDOP=cfg.pdop)
    frames = [pvt.serialize()]
    if cfg.ubx_cov:
        h2, v2, s2 = cfg.horizontal_sigma_m ** 2, cfg.vertical_sigma_m ** 2, (
            cfg.velocity_sigma_m_s ** 2)
        cov = UBXMessage(
            "NAV", "NAV-COV", GET, iTOW=itow, posCovValid=int(m.fix), velCovValid=int(m.fix),
            posCovNN=h2, posCovNE=0.1 * h2, posCovND=0.05 * h2, posCovEE=1.2 * h2,
            posCovED=-0.02 * h2, posCovDD=v2, velCovNN=s2, velCovNE=0.0, velCovND=0.0,
            velCovEE=s2, velCovED=0.0, velCovDD=2.0 * s2)
        frames.append(cov.serialize())
    return frames


def _epoch_bytes(k: int, fn: TruthFn, cfg: SimReceiverConfig,
                 origin: tuple[float, float, float], st: _State) -> list[bytes]:
    """What the receiver writes for epoch ``k``, piece by piece (sentences and frames)."""
    rng_state = st.rng.bit_generator.state
    last = st.last_pos
    pieces = [(s + "\r\n").encode() for s in _epoch_sentences(k, fn, cfg, origin, st)]
    if not cfg.nmea:
        pieces = []
    if cfg.ubx_nav:
        twin = _State(np.random.default_rng(), last)
        twin.rng.bit_generator.state = rng_state  # the same measurement as the NMEA
        frames = ubx_nav_frames(k, fn, cfg, twin, origin)
        pieces = frames + pieces if cfg.ubx_first else pieces + frames
    if cfg.inject_ubx:
        pieces.append(_ubx_frame(k))
    return pieces


def _stall_at(cfg: SimReceiverConfig, k: int) -> tuple[int, float] | None:
    if cfg.stall_every > 0 and cfg.stall_s > 0 and k % cfg.stall_every == 0:
        return cfg.stall_after, cfg.stall_s
    return None
