"""Reading a serial port in a background thread, with reconnect and backoff (pure; no rclpy).

:class:`SerialSource` opens ``port`` with pyserial (8N1, ``baud``), reads whatever arrives
(``read(max(1, in_waiting))`` with a short timeout, so the thread notices a stop request
quickly) and hands ``(rx_t_ns, bytes)`` chunks to a thread-safe queue that the owner drains
without blocking (e.g. from a ROS timer). Lines are *not* reassembled here: chunks are raw bytes,
the :class:`ins_gps_bridge.framing.NmeaFramer` reassembles sentences split across reads.
``on_connect`` bytes (a receiver configuration, e.g. UBX-CFG-VALSET) are written after every
successful open.

When the port cannot be opened or disappears (USB adapter unplugged, pty closed), the error is
recorded (``SerialException``, ``OSError`` or ``termios.error``, whichever pyserial lets through)
and the thread retries with exponential backoff: ``backoff_min_s``, doubling on every failed
attempt up to ``backoff_max_s``, reset to the minimum after a successful open. The receive time
comes from the ``clock`` given by the owner (``() -> int`` nanoseconds), so a node can use its ROS
clock.
"""

from __future__ import annotations

import contextlib
import queue
import termios
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

import serial

__all__ = ["SERIAL_ERRORS", "SerialSource", "SerialStatus"]

SERIAL_ERRORS: tuple[type[Exception], ...] = (serial.SerialException, OSError, termios.error)
_OPEN_ERRORS: tuple[type[Exception], ...] = (*SERIAL_ERRORS, ValueError)


@dataclass(frozen=True)
class SerialStatus:
    """A snapshot of the reader's state."""

    port: str
    connected: bool
    connects: int
    disconnects: int
    failed_opens: int
    bytes_read: int
    last_error: str
    next_retry_s: float  # current backoff


class SerialSource:
    """Background reader of a serial port; see the module docstring."""

    def __init__(
        self,
        port: str,
        baud: int,
        clock: Callable[[], int] = time.monotonic_ns,
        backoff_min_s: float = 0.5,
        backoff_max_s: float = 8.0,
        read_timeout_s: float = 0.05,
        max_queue_chunks: int = 10000,
        on_connect: bytes = b"",
    ) -> None:
        if backoff_min_s <= 0 or backoff_max_s < backoff_min_s:
            raise ValueError("need 0 < backoff_min_s <= backoff_max_s")
        self.port = port
        self.baud = baud
        self._clock = clock
        self.backoff_min_s = backoff_min_s
        self.backoff_max_s = backoff_max_s
        self.read_timeout_s = read_timeout_s
        self.chunks: queue.Queue[tuple[int, bytes]] = queue.Queue(maxsize=max_queue_chunks)
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._lock = threading.Lock()
        self._serial: serial.Serial | None = None
        self._connected = False
        self._connects = 0
        self._disconnects = 0
        self._failed_opens = 0
        self._bytes = 0
        self._dropped_chunks = 0
        self._last_error = ""
        self._backoff = backoff_min_s
        self._events: list[str] = []
        self.on_connect = on_connect  # written to the port after every successful open

    # -- control ------------------------------------------------------------------------------

    def start(self) -> None:
        if self._thread is not None:
            raise RuntimeError("already started")
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, name=f"serial:{self.port}", daemon=True)
        self._thread.start()

    def stop(self, timeout_s: float = 2.0) -> None:
        """Stop the thread and close the port (idempotent)."""
        self._stop.set()
        t = self._thread
        if t is not None:
            t.join(timeout=timeout_s)
            self._thread = None
        self._close_port()

    def status(self) -> SerialStatus:
        with self._lock:
            return SerialStatus(self.port, self._connected, self._connects, self._disconnects,
                                self._failed_opens, self._bytes, self._last_error, self._backoff)

    def take_events(self) -> list[str]:
        """State changes since the last call (connected / lost / open failed), oldest first."""
        with self._lock:
            ev, self._events = self._events, []
        return ev

    def drain(self, max_chunks: int = 1000) -> list[tuple[int, bytes]]:
        """The chunks received so far (never blocks)."""
        out: list[tuple[int, bytes]] = []
        for _ in range(max_chunks):
            try:
                out.append(self.chunks.get_nowait())
            except queue.Empty:
                break
        return out

    @property
    def dropped_chunks(self) -> int:
        return self._dropped_chunks

    # -- thread -------------------------------------------------------------------------------

    def _event(self, text: str) -> None:
        with self._lock:
            if len(self._events) < 100:
                self._events.append(text)

    def _open(self) -> bool:
        try:
            ser = serial.Serial(
                port=self.port, baudrate=self.baud, bytesize=serial.EIGHTBITS,
                parity=serial.PARITY_NONE, stopbits=serial.STOPBITS_ONE,
                timeout=self.read_timeout_s, exclusive=False,
            )
        except _OPEN_ERRORS as exc:
            msg = _one_line(exc)
            with self._lock:
                first = self._failed_opens == 0 or self._last_error != msg
                self._failed_opens += 1
                self._last_error = msg
            if first:
                self._event(f"cannot open serial port {self.port}: {msg}; retrying with backoff "
                            f"up to {self.backoff_max_s:g} s")
            return False
        with self._lock:
            self._serial = ser
            self._connected = True
            self._connects += 1
            self._backoff = self.backoff_min_s
            self._failed_opens = 0
        self._event(f"serial port {self.port} open at {self.baud} baud")
        if self.on_connect:
            try:
                ser.write(self.on_connect)
                self._event(f"sent {len(self.on_connect)} configuration bytes to {self.port}")
            except SERIAL_ERRORS as exc:
                self._event(f"cannot configure the receiver on {self.port}: {_one_line(exc)}")
        return True

    def _close_port(self) -> None:
        with self._lock:
            ser, self._serial = self._serial, None
            self._connected = False
        if ser is not None:
            with contextlib.suppress(*SERIAL_ERRORS):
                ser.close()

    def _run(self) -> None:
        while not self._stop.is_set():
            if self._serial is None and not self._open():
                with self._lock:
                    wait = self._backoff
                    self._backoff = min(self.backoff_max_s, self._backoff * 2.0)
                if self._stop.wait(wait):
                    break
                continue
            ser = self._serial
            assert ser is not None
            try:
                waiting = ser.in_waiting
                data = ser.read(max(1, min(waiting, 4096)))
            except SERIAL_ERRORS as exc:
                msg = _one_line(exc)
                self._close_port()
                with self._lock:
                    self._disconnects += 1
                    self._last_error = msg
                self._event(f"serial port {self.port} lost: {msg}; reconnecting")
                continue
            if data:
                t_ns = self._clock()
                with self._lock:
                    self._bytes += len(data)
                try:
                    self.chunks.put_nowait((t_ns, data))
                except queue.Full:
                    self._dropped_chunks += 1
        self._close_port()


def _one_line(exc: BaseException) -> str:
    text = str(exc).strip().replace("\n", " ") or type(exc).__name__
    return f"{type(exc).__name__}: {text}"
