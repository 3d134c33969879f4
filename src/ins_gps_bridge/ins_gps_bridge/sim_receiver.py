"""A simulated GNSS receiver that writes NMEA for a truth trajectory to a pseudo-terminal.

Pure Python (no rclpy). The receiver samples a truth trajectory (ENU position and velocity
relative to an origin, the same trajectory the simulated sensor board uses), adds white noise
(horizontal σ_h and vertical σ_v on the position, σ_vel on the velocity), converts to WGS-84
(:mod:`ins_sim.geodesy`) and prints the sentences of one epoch with correct checksums, at
``rate_hz``:

- GGA (MSL altitude = ellipsoidal height − geoid separation), RMC, VTG, GSA, GSV, GST (reporting
  σ_h / σ_v), ZDA, GLL.
- ``style`` mimics real receivers:

  ========== ======= ======== ==================================================================
  style      talker  NMEA     notes
  ========== ======= ======== ==================================================================
  ublox6     GP      2.3      RMC/VTG with mode indicator; GST and ZDA enabled
  ublox_m8   GN      4.0      GN position sentences, one GSA per constellation, GP/GL GSV
  ublox_f9   GN      4.10     RMC with navigational status, GSA/GSV with system/signal IDs,
                              GPS, GLONASS, Galileo, BeiDou
  sirf       GP      2.2      GGA first, RMC without mode, 3-decimal time; without a fix it
                              keeps printing the last position with quality 0 / status V
  ========== ======= ======== ==================================================================

- ``no_fix_periods`` ((t0, t1) pairs, s): the receiver talks but has no fix; ``outages``: it is
  silent (nothing is written).

Time: epoch k is at simulated time t = k / rate_hz from ``start_utc``; the receiver's UTC is
``start_utc + t``. Truth is a callable ``t_s -> (pos_enu_m, vel_enu_m_s)`` or any object with
``sample(t_s)`` returning an object with ``pos_n_m`` and ``vel_n_m_s`` (``ins_sim`` trajectories,
whose ``origin_llh`` is then used).

Use: :func:`nmea_epoch` / :func:`nmea_stream` produce the bytes in-process (tests, benchmarks);
:class:`SimReceiver` runs a writer thread on a pty (``open_pty()`` returns the slave path a
serial reader opens; ``link`` makes a stable symlink to it, like ``/dev/serial/by-id``);
``unplug()`` closes the pty as a pulled cable does, ``replug()`` opens a new one behind the same
link.
"""

from __future__ import annotations

import contextlib
import math
import os
import threading
import time
import tty
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from datetime import UTC, datetime, timedelta
from pathlib import Path
from typing import Any

import numpy as np

from ins_gps_bridge.nmea import KNOT_M_S, with_checksum
from ins_sim.geodesy import enu_to_geodetic

__all__ = [
    "STYLES",
    "CircleTruth",
    "SimReceiver",
    "SimReceiverConfig",
    "TruthFn",
    "nmea_epoch",
    "nmea_stream",
    "start_sim_receiver",
    "truth_function",
]

STYLES = ("ublox6", "ublox_m8", "ublox_f9", "sirf")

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

    def __post_init__(self) -> None:
        if self.style not in STYLES:
            raise ValueError(f"unknown receiver style {self.style!r}; one of: {', '.join(STYLES)}")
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


def _epoch_sentences(k: int, truth: TruthFn, cfg: SimReceiverConfig, origin: tuple[float, float,
                     float], st: _State) -> list[str]:
    t_s = k / cfg.rate_hz
    utc = cfg.start_utc + timedelta(seconds=t_s)
    style = cfg.style
    sirf = style == "sirf"
    dec_t = 3 if sirf else 2
    dec_ll = 4 if sirf else 5
    tm = _time_field(utc, dec_t)
    date = f"{utc.day:02d}{utc.month:02d}{utc.year % 100:02d}"
    fix = not _in(cfg.no_fix_periods, t_s)

    pos, vel = truth(t_s)
    noise = st.rng.standard_normal(6)  # always drawn: the noise sequence does not depend on fixes
    pos_n = np.asarray(pos, dtype=float) + np.array([
        cfg.horizontal_sigma_m * noise[0], cfg.horizontal_sigma_m * noise[1],
        cfg.vertical_sigma_m * noise[2]])
    vel_n = np.asarray(vel, dtype=float) + cfg.velocity_sigma_m_s * np.array(
        [noise[3], noise[4], 0.0])
    lat_a, lon_a, h_a = enu_to_geodetic(pos_n, origin)
    lat, lon, h = float(lat_a), float(lon_a), float(h_a)
    msl = h - cfg.geoid_separation_m
    speed = math.hypot(float(vel_n[0]), float(vel_n[1]))
    course = math.degrees(math.atan2(float(vel_n[0]), float(vel_n[1]))) % 360.0
    kn = speed / KNOT_M_S
    course_s = f"{course:.2f}" if speed >= 0.1 else ""
    if fix:
        st.last_pos = (lat, lon, h)

    if style == "ublox6":
        pt, mode_ver = "GP", "2.3"
    elif style in ("ublox_m8", "ublox_f9"):
        pt, mode_ver = "GN", "4.10" if style == "ublox_f9" else "4.0"
    else:
        pt, mode_ver = "GP", "2.2"
    f410 = mode_ver == "4.10"
    has_mode = mode_ver != "2.2"

    sep = f"{cfg.geoid_separation_m:.1f}"
    if fix:
        ll = f"{_lat_field(lat, dec_ll)},{_lon_field(lon, dec_ll)}"
        gga = (f"{pt}GGA,{tm},{ll},1,{cfg.num_sats:02d},{cfg.hdop:.2f},{msl:.1f},M,{sep},M,,")
    elif sirf and st.last_pos is not None:
        # SiRF keeps printing its last position without a fix.
        la, lo, hh = st.last_pos
        ll = f"{_lat_field(la, dec_ll)},{_lon_field(lo, dec_ll)}"
        gga = f"{pt}GGA,{tm},{ll},0,00,,{hh - cfg.geoid_separation_m:.1f},M,{sep},M,,"
    else:
        ll = ",,,"
        gga = f"{pt}GGA,{tm},,,,,0,00,99.99,,,,,,"

    status = "A" if fix else "V"
    mode = ("A" if fix else "N")
    rmc_fields = [f"{pt}RMC", tm, status, ll]  # ll is empty without a fix, except for SiRF
    sp = f"{kn:.3f}" if fix else ""
    rmc_fields += [sp, course_s if fix else "", date, "", ""]
    if has_mode:
        rmc_fields.append(mode)
    if f410:
        rmc_fields.append("V")  # navigational status: V = equipment does not give status
    rmc = ",".join(rmc_fields)
    vtg = (f"{pt}VTG,{course_s if fix else ''},T,,M,{sp},N,{(speed * 3.6 if fix else 0):.3f},K"
           if fix else f"{pt}VTG,,,,,,,,")
    if has_mode:  # NMEA 2.2 VTG has no mode field
        vtg += f",{mode}"
    if fix:
        gst = (f"{pt}GST,{tm},{cfg.horizontal_sigma_m * 1.2:.1f},{cfg.horizontal_sigma_m:.1f},"
               f"{cfg.horizontal_sigma_m:.1f},0.0,{cfg.horizontal_sigma_m:.1f},"
               f"{cfg.horizontal_sigma_m:.1f},{cfg.vertical_sigma_m:.1f}")
    else:
        gst = f"{pt}GST,{tm},,,,,,,"
    zda = f"{pt}ZDA,{tm},{utc.day:02d},{utc.month:02d},{utc.year:04d},00,00"
    gll = f"{pt}GLL,{ll},{tm},{status}" + (f",{mode}" if has_mode else "")

    if style == "ublox6":
        gsa = [_gsa("GP", fix, [s[0] for s in _SATS["GP"]], cfg, None)]
        gsv = _gsv("GP", _SATS["GP"], None)
    elif style == "ublox_m8":
        gsa = [_gsa("GN", fix, [s[0] for s in _SATS[t]], cfg, None) for t in ("GP", "GL")]
        gsv = _gsv("GP", _SATS["GP"], None) + _gsv("GL", _SATS["GL"], None)
    elif style == "ublox_f9":
        talkers = ("GP", "GL", "GA", "GB")
        gsa = [_gsa("GN", fix, [s[0] for s in _SATS[t]], cfg, _SYSTEM_IDS[t]) for t in talkers]
        gsv = [g for t in talkers for g in _gsv(t, _SATS[t], "1")]
    else:
        gsa = [_gsa("GP", fix, [s[0] for s in _SATS["GP"]], cfg, None)]
        gsv = _gsv("GP", _SATS["GP"], None)

    bodies = [gga, *gsa, *gsv, rmc, vtg] if sirf else [rmc, vtg, gga, *gsa, *gsv, gll, gst, zda]
    return [with_checksum(b) for b in bodies]


def _ubx_frame(k: int) -> bytes:
    """A UBX-NAV-TIMEGPS-like binary frame (sync chars, class/id, length, payload, checksum)."""
    payload = bytes((k * 7 + i * 13) % 256 for i in range(16))
    body = bytes([0x01, 0x20]) + len(payload).to_bytes(2, "little") + payload
    a = b = 0
    for ch in body:
        a = (a + ch) & 0xFF
        b = (b + a) & 0xFF
    return b"\xb5\x62" + body + bytes([a, b])


def nmea_epoch(k: int, truth: Any, config: SimReceiverConfig | None = None,
               rng: np.random.Generator | None = None) -> list[str]:
    """The sentences (with checksums, no CR/LF) of epoch ``k`` for a one-off call.

    For a sequence use :func:`nmea_stream` or :class:`SimReceiver`, which keep the receiver's
    state (noise generator, SiRF's last position) between epochs.
    """
    cfg = config if config is not None else SimReceiverConfig()
    st = _State(rng if rng is not None else np.random.default_rng(cfg.seed))
    return _epoch_sentences(k, truth_function(truth), cfg, _origin_of(truth, cfg.origin_llh), st)


def nmea_stream(truth: Any, duration_s: float,
                config: SimReceiverConfig | None = None) -> list[tuple[float, bytes]]:
    """``(t_s, bytes)`` for each epoch in ``[0, duration_s)`` (empty bytes during outages)."""
    cfg = config if config is not None else SimReceiverConfig()
    fn = truth_function(truth)
    origin = _origin_of(truth, cfg.origin_llh)
    st = _State(np.random.default_rng(cfg.seed))
    out = []
    for k in range(math.ceil(duration_s * cfg.rate_hz - 1e-9)):
        t = k / cfg.rate_hz
        sentences = _epoch_sentences(k, fn, cfg, origin, st)
        data = b"" if _in(cfg.outages, t) else ("\r\n".join(sentences) + "\r\n").encode()
        if data and cfg.inject_ubx:
            data += _ubx_frame(k)
        out.append((t, data))
    return out


# ---------------------------------------------------------------------------------------------
# The receiver on a pty


class SimReceiver:
    """Simulated receiver writing NMEA to a pseudo-terminal in real time (a writer thread).

    ``SimReceiver(truth, config).open_pty(link)`` -> the path a serial reader opens;
    ``start()`` / ``stop()`` the writer thread; ``unplug()`` / ``replug()`` the cable;
    ``close()`` (or the context manager) releases everything.
    """

    def __init__(self, truth: Any, config: SimReceiverConfig | None = None,
                 chunk_bytes: tuple[int, int] = (1, 96)) -> None:
        self.config = config if config is not None else SimReceiverConfig()
        self._truth = truth_function(truth)
        self.origin_llh = _origin_of(truth, self.config.origin_llh)
        self._state = _State(np.random.default_rng(self.config.seed))
        self._chunk_rng = np.random.default_rng(self.config.seed + 1)
        self._chunk = chunk_bytes
        self._lock = threading.Lock()
        self._master: int | None = None
        self._slave: int | None = None
        self._link: Path | None = None
        self.slave_path: str | None = None
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self.epochs_written = 0
        self.bytes_written = 0
        self.bytes_dropped = 0
        self.t0_monotonic: float | None = None
        self._lost: list[int] = []

    # -- pty --------------------------------------------------------------------------------

    def open_pty(self, link: str | os.PathLike[str] | None = None) -> str:
        """Create the pty (raw mode); returns ``link`` (a symlink to the slave) or the slave
        path."""
        with self._lock:
            if self._master is not None:
                raise RuntimeError("the pty is already open")
            master, slave = os.openpty()
            try:
                tty.setraw(slave)  # no echo, no CR/LF translation: a plain 8N1 line
                os.set_blocking(master, False)
                path = os.ttyname(slave)
            except BaseException:
                os.close(master)
                os.close(slave)
                raise
            self._master, self._slave, self.slave_path = master, slave, path
            if link is not None:
                self._link = Path(link)
            if self._link is not None:
                tmp = self._link.with_name(self._link.name + ".tmp")
                with contextlib.suppress(FileNotFoundError):
                    tmp.unlink()
                os.symlink(path, tmp)
                os.replace(tmp, self._link)
                return str(self._link)
            return path

    def unplug(self) -> None:
        """Close the pty (the reader sees the device vanish) and remove the link."""
        with self._lock:
            for fd in (self._master, self._slave):
                if fd is not None:
                    with contextlib.suppress(OSError):
                        os.close(fd)
            self._master = self._slave = None
            if self._link is not None:
                with contextlib.suppress(FileNotFoundError):
                    self._link.unlink()

    def replug(self) -> str:
        """Open a new pty behind the same link (or a new slave path without a link)."""
        return self.open_pty()

    @property
    def plugged(self) -> bool:
        return self._master is not None

    # -- writer -----------------------------------------------------------------------------

    def start(self, t0_monotonic: float | None = None) -> None:
        """Start writing. Epoch k (simulated time k / rate_hz) is written at ``t0_monotonic +
        k / rate_hz`` on ``time.monotonic()`` (default: now), so a caller can align the
        receiver's simulated time with another simulator's (e.g. the simulated board)."""
        if self._thread is not None:
            raise RuntimeError("already started")
        self._stop.clear()
        self.t0_monotonic = time.monotonic() if t0_monotonic is None else t0_monotonic
        self._thread = threading.Thread(target=self._run, name="sim-gps", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
            self._thread = None

    def close(self) -> None:
        self.stop()
        self.unplug()

    def __enter__(self) -> SimReceiver:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def truth_at(self, t_s: float) -> tuple[Sequence[float], Sequence[float]]:
        """Truth (ENU position, velocity) at simulated time ``t_s``."""
        return self._truth(t_s)

    def write_raw(self, data: bytes) -> None:
        """Write arbitrary bytes to the line now, in one piece (fault injection: garbage, bad
        sentences). Returns without writing when unplugged."""
        with self._lock:
            if self._master is not None:
                with contextlib.suppress(OSError):
                    self.bytes_written += os.write(self._master, data)

    def _write(self, data: bytes) -> None:
        lo, hi = self._chunk
        i = 0
        while i < len(data):
            n = int(self._chunk_rng.integers(lo, hi + 1))
            part = data[i:i + n]
            i += n
            with self._lock:
                fd = self._master
                if fd is None:
                    self.bytes_dropped += len(part)
                    continue
                try:
                    w = os.write(fd, part)
                    self.bytes_written += w
                    self.bytes_dropped += len(part) - w
                except BlockingIOError:  # nobody reads: the line drops bytes like a UART
                    self.bytes_dropped += len(part)
                except OSError:
                    self.bytes_dropped += len(part)

    def _run(self) -> None:
        cfg = self.config
        t0 = self.t0_monotonic
        assert t0 is not None
        # A start time in the past: skip the epochs that are already due (a receiver that was
        # switched on earlier), keep the simulated time aligned.
        k = max(0, math.ceil((time.monotonic() - t0) * cfg.rate_hz - 1e-9))
        while True:
            delay = t0 + k / cfg.rate_hz - time.monotonic()
            if self._stop.wait(timeout=max(0.0, delay)):
                return
            t = k / cfg.rate_hz
            sentences = _epoch_sentences(k, self._truth, cfg, self.origin_llh, self._state)
            if not _in(cfg.outages, t):
                data = ("\r\n".join(sentences) + "\r\n").encode()
                if cfg.inject_ubx:
                    data += _ubx_frame(k)
                self._write(data)
                self.epochs_written += 1
            k += 1


def start_sim_receiver(truth: Any, link: str | os.PathLike[str] | None = None,
                       config: SimReceiverConfig | None = None,
                       t0_monotonic: float | None = None) -> tuple[SimReceiver, str]:
    """Open a pty, start writing; returns the receiver (call ``close()``) and the port path.

    ``t0_monotonic``: the ``time.monotonic()`` instant of simulated time 0 (default: now)."""
    rx = SimReceiver(truth, config)
    try:
        path = rx.open_pty(link)
        rx.start(t0_monotonic)
    except BaseException:
        rx.close()
        raise
    return rx, path
