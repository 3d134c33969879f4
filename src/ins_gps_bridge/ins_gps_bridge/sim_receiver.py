"""A simulated GNSS receiver that writes NMEA (and UBX) for a truth trajectory to a pty.

Pure Python (no rclpy). The receiver samples a truth trajectory (ENU position and velocity
relative to an origin, the same trajectory the simulated sensor board uses), adds white noise
(horizontal σ_h and vertical σ_v on the position, σ_vel on the velocity), converts to WGS-84
(:mod:`ins_sim.geodesy`) and prints the sentences of one epoch with correct checksums, at
``rate_hz``:

- GGA (MSL altitude = ellipsoidal height − geoid separation; the separation field left empty
  with ``geoid_separation_in_gga=False``), RMC, VTG, GSA, GSV, GST (reporting σ_h / σ_v), ZDA,
  GLL; with ``ubx_nav`` also UBX-NAV-PVT and NAV-COV (pyubx2) of the same measurement, before the
  NMEA (``nmea=False``: UBX only).
- ``style`` mimics the orderings of real receiver families (generated here: no real receiver
  logs could be fetched on this machine):

  ========== ======= ======== ==================================================================
  style      talker  NMEA     order and notes
  ========== ======= ======== ==================================================================
  ublox6     GP      2.3      RMC VTG GGA GSA GSV GLL GST ZDA (GST after GSV, as u-blox with
                              GST enabled)
  ublox_m8   GN      4.0      same order; GN position, one GSA per constellation, GP/GL GSV
  ublox_f9   GN      4.10     same order; RMC with navigational status, GSA/GSV with system and
                              signal IDs, GPS, GLONASS, Galileo, BeiDou
  sirf       GP      2.2      GGA GSA GSV RMC VTG (the epoch goes on after GSV); 3-decimal
                              time; without a fix it prints the last position with quality 0
  mtk        GP      3.01     RMC VTG GGA GSA GSV
  gpgl       GP+GL   4.0      GPGGA GLGGA GPRMC GLRMC VTG GPGSA GLGSA GSV GST: one position
                              sentence per talker, no GN (multi-talker receivers)
  quectel    GN      4.0      RMC VTG GGA GPGSA GLGSA GSV GLL TXT $PQTMEPE: text and a
                              proprietary sentence end the epoch; 4-decimal minutes
  ========== ======= ======== ==================================================================

- ``no_fix_periods`` ((t0, t1) pairs, s): the receiver talks but has no fix (with
  ``cold_start_placeholder`` its GGA holds ``8960.0000`` latitude, with ``cold_start_date`` its
  RMC (status V) a wrong battery-clock date); ``outages``: it is silent.

Time: epoch k is at simulated time t = k / rate_hz from ``start_utc``; the receiver's UTC is
``start_utc + t``. Truth is a callable ``t_s -> (pos_enu_m, vel_enu_m_s)`` or any object with
``sample(t_s)`` returning an object with ``pos_n_m`` and ``vel_n_m_s`` (``ins_sim``
trajectories, whose ``origin_llh`` is then used).

Pace: like a real receiver, the writer sends sentence by sentence at the serial speed ``baud``
(10 bits a byte), starting ``output_delay_s`` (default 0, so the first byte's receive stamp is
the epoch's time) after the epoch; ``baud=0`` writes each epoch in one burst (the old way).

Use: :func:`nmea_epoch` / :func:`nmea_stream` produce the bytes in-process, one burst per epoch;
:func:`serial_stream` gives them timed as a serial reader receives them, with optional stalls
(deterministic tests and benchmarks); :class:`SimReceiver` runs a writer thread on a pty
(``open_pty()`` returns the slave path a serial reader opens; ``link`` makes a stable symlink to
it, like ``/dev/serial/by-id``); ``unplug()`` closes the pty as a pulled cable does,
``replug()`` opens a new one behind the same link.
"""

from __future__ import annotations

import contextlib
import math
import os
import threading
import time
import tty
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ins_gps_bridge.sim_output import (
    STYLES,
    CircleTruth,
    SimReceiverConfig,
    TruthFn,
    _epoch_bytes,
    _epoch_sentences,
    _in,
    _origin_of,
    _stall_at,
    _State,
    truth_function,
    ubx_nav_frames,
)

__all__ = [
    "STYLES",
    "CircleTruth",
    "SimReceiver",
    "SimReceiverConfig",
    "TruthFn",
    "nmea_epoch",
    "nmea_stream",
    "replay_serial",
    "serial_stream",
    "start_sim_receiver",
    "truth_function",
    "ubx_nav_frames",
]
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
    """``(t_s, bytes)`` for each epoch in ``[0, duration_s)``, each epoch in one burst (empty
    bytes during outages). :func:`serial_stream` gives the bytes as a serial line delivers
    them."""
    cfg = config if config is not None else SimReceiverConfig()
    fn = truth_function(truth)
    origin = _origin_of(truth, cfg.origin_llh)
    st = _State(np.random.default_rng(cfg.seed))
    out = []
    for k in range(math.ceil(duration_s * cfg.rate_hz - 1e-9)):
        t = k / cfg.rate_hz
        data = b"".join(_epoch_bytes(k, fn, cfg, origin, st))
        out.append((t, b"" if _in(cfg.outages, t) else data))
    return out


def serial_stream(truth: Any, duration_s: float, config: SimReceiverConfig | None = None,
                  stalls: Sequence[tuple[int, int, float]] = (),
                  chunk_bytes: int = 32) -> list[tuple[float, bytes]]:
    """The receiver's bytes as a reader of the serial line gets them: ``(t_s, chunk)``.

    Epoch k starts ``output_delay_s`` after its time k / rate_hz; each byte takes 10 bits at
    ``config.baud`` (a receiver that cannot send an epoch within its period falls behind, as a
    real one would); a reader gets ``chunk_bytes`` at a time (a UART FIFO / USB packet), never
    across a sentence end. ``stalls``: ``(epoch k, after piece i, seconds)`` — the line stops for
    that long after the i-th sentence (or frame) of epoch k (a USB or scheduler stall), besides
    the ``stall_*`` stalls of the config (which :class:`SimReceiver` makes in real time too).
    """
    cfg = config if config is not None else SimReceiverConfig()
    if cfg.baud <= 0:
        raise ValueError("serial_stream needs config.baud > 0")
    fn = truth_function(truth)
    origin = _origin_of(truth, cfg.origin_llh)
    st = _State(np.random.default_rng(cfg.seed))
    byte_s = 10.0 / cfg.baud
    stall = {(k, i): s for k, i, s in stalls}
    n_epochs = math.ceil(duration_s * cfg.rate_hz - 1e-9)
    for k in range(n_epochs):
        at = _stall_at(cfg, k)
        if at is not None:
            stall.setdefault((k, at[0]), at[1])
    out: list[tuple[float, bytes]] = []
    t_line = 0.0  # when the line is free again
    for k in range(math.ceil(duration_s * cfg.rate_hz - 1e-9)):
        t_epoch = k / cfg.rate_hz
        pieces = _epoch_bytes(k, fn, cfg, origin, st)
        if _in(cfg.outages, t_epoch):
            continue
        t = max(t_line, t_epoch + cfg.output_delay_s)
        for i, piece in enumerate(pieces):
            for j in range(0, len(piece), chunk_bytes):
                part = piece[j:j + chunk_bytes]
                t += len(part) * byte_s
                out.append((t, part))
            t += stall.get((k, i), 0.0)
        t_line = t
    return out


# ---------------------------------------------------------------------------------------------
# The receiver on a pty


PACE_BYTES = 8
"""The pty writer hands on an epoch's first bytes this many at once, so the first byte's receive
time is within 8 byte times of the epoch's (8 ms at 9600 baud); then sentence by sentence."""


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
        line_free = 0.0
        while True:
            delay = t0 + k / cfg.rate_hz - time.monotonic()
            if self._stop.wait(timeout=max(0.0, delay)):
                return
            t = k / cfg.rate_hz
            pieces = _epoch_bytes(k, self._truth, cfg, self.origin_llh, self._state)
            if not _in(cfg.outages, t):
                if cfg.baud > 0:
                    start = max(line_free, t0 + t + cfg.output_delay_s)
                    line_free = self._write_paced(pieces, start, _stall_at(cfg, k))
                    if line_free < 0:
                        return
                else:
                    self._write(b"".join(pieces))
                self.epochs_written += 1
            k += 1

    def _write_paced(self, pieces: list[bytes], start: float,
                     stall: tuple[int, float] | None = None) -> float:
        """Write sentence by sentence, each when its last byte would have left the wire at the
        baud rate — the epoch's first :data:`PACE_BYTES` on their own, as a UART FIFO hands
        them on — and ``stall`` = (after piece i, seconds); returns when the line is free (−1
        when stopped)."""
        byte_s = 10.0 / self.config.baud
        t = start
        for i, piece in enumerate(pieces):
            parts = [piece[:PACE_BYTES], piece[PACE_BYTES:]] if i == 0 else [piece]
            for part in parts:
                t += len(part) * byte_s
                if self._stop.wait(timeout=max(0.0, t - time.monotonic())):
                    return -1.0
                self._write(part)
            if stall is not None and stall[0] == i:
                t += stall[1]
        return t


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


def replay_serial(chunks: Sequence[tuple[float, bytes]], decoder: Any,
                  poll_period_s: float = 0.02, tail_s: float = 2.0) -> list[tuple[float, Any]]:
    """Feed timed chunks (:func:`serial_stream`) to a ``GpsStreamDecoder`` the way ``gps_node``
    does — bytes at their arrival time, ``poll`` every ``poll_period_s`` in between — with no
    real waiting. Returns ``(t_s when published, fix)``; times are seconds of the stream."""
    out: list[tuple[float, Any]] = []
    s = 1_000_000_000
    t_poll = 0.0
    for t, data in chunks:
        while t_poll < t:
            out += [(t_poll, f) for f in decoder.poll(round(t_poll * s))]
            t_poll += poll_period_s
        out += [(t, f) for f in decoder.feed(data, round(t * s))]
    end = (chunks[-1][0] if chunks else 0.0) + tail_s
    while t_poll < end:
        out += [(t_poll, f) for f in decoder.poll(round(t_poll * s))]
        t_poll += poll_period_s
    out += [(end, f) for f in decoder.flush()]
    return out
