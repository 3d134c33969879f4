"""Cutting a serial byte stream into NMEA sentences and UBX frames (pure; no rclpy).

:class:`NmeaFramer` finds candidate sentences ``$...`` (without CR/LF), reassembling lines split
across reads, and u-blox UBX binary frames (``0xB5 0x62``, class, id, little-endian length,
payload, 8-bit Fletcher checksum over class..payload). Anything else is dropped and counted:
bytes between sentences (line noise, binary that is not a valid UBX frame), sentences cut off by
a new ``$`` (truncated), non-printable / non-ASCII bytes inside a sentence, over-long lines. Two
sentences glued together without CR/LF (``...*5C$GPRMC,...``) are split and both kept.

Each sentence and frame comes with the receive time of the read that brought its first byte
(``starts`` / the frame tuples), so epochs can be timed from the bytes themselves.
"""

from __future__ import annotations

import re

from ins_gps_bridge.fix import NmeaCounters, Problem, clip

__all__ = ["MAX_UBX_PAYLOAD", "NmeaFramer", "ubx_checksum"]

MAX_UBX_PAYLOAD = 1024
"""Longest UBX payload taken as a frame (NAV-PVT is 92 bytes); longer lengths are line noise."""

_STOP = re.compile(rb"[\r\n$]|[^\x20-\x7e]")
_TAIL_CHECKSUM = re.compile(rb"\*[0-9A-Fa-f]{2}$")
_WHITESPACE = re.compile(rb"[\r\n]")
_LINE_END_OR_START = re.compile(rb"[\r\n$]")


def ubx_checksum(body: bytes | bytearray) -> bytes:
    """The two UBX checksum bytes (8-bit Fletcher) over class, id, length and payload."""
    a = b = 0
    for ch in body:
        a = (a + ch) & 0xFF
        b = (b + a) & 0xFF
    return bytes((a, b))


class NmeaFramer:
    """Cuts a byte stream into candidate NMEA sentences and UBX frames; see the module
    docstring."""

    def __init__(self, counters: NmeaCounters, max_line_length: int = 120) -> None:
        self.counters = counters
        self.max_line_length = max_line_length
        self._buf = bytearray()
        self._buf_t_ns = 0  # receive time of the first byte kept in the buffer
        self._discarding = False  # inside an over-long line: drop until the next line end
        self.problems: list[Problem] = []
        self.starts: list[int] = []  # receive time of the first byte of each line of feed()
        self.frames: list[tuple[bytes, int]] = []  # (UBX frame, first-byte time), until taken
        self._flushing = False

    def _garbage(self, chunk: bytes | bytearray) -> None:
        n = len(chunk) - len(_WHITESPACE.findall(chunk))
        if n > 0:
            self.counters.garbage_bytes += n

    def take_frames(self) -> list[tuple[bytes, int]]:
        out, self.frames = self.frames, []
        return out

    def feed(self, data: bytes, t_ns: int = 0) -> list[str]:
        """Add ``data`` (received at ``t_ns``); return the complete candidate sentences it
        finished (their first-byte times in :attr:`starts`; UBX frames in :attr:`frames`)."""
        self.counters.bytes_in += len(data)
        buf = self._buf
        old_len = len(buf)
        if old_len == 0:
            self._buf_t_ns = t_ns
        buf.extend(data)
        out: list[str] = []
        self.starts = []
        pos = self._scan(buf, out, old_len, t_ns)
        if pos >= old_len and pos < len(buf):
            self._buf_t_ns = t_ns
        del buf[:pos]
        return out

    def flush(self) -> list[str]:
        """End of the stream: an unfinished UBX header is line noise; frame what follows."""
        self._flushing = True
        try:
            return self.feed(b"", self._buf_t_ns)
        finally:
            self._flushing = False

    @property
    def pending(self) -> bool:
        """Bytes are held waiting for the rest of a line or frame."""
        return bool(self._buf)

    def _scan(self, buf: bytearray, out: list[str], old_len: int, t_ns: int) -> int:
        pos = 0
        n = len(buf)
        ubx = -2  # next UBX sync at or after pos (-1: none left), looked up when passed
        while pos < n:
            if self._discarding:
                m = _LINE_END_OR_START.search(buf, pos)
                if m is None:
                    return n
                self._discarding = False
                pos = m.start()
                continue
            if -1 != ubx < pos:
                ubx = buf.find(b"\xb5\x62", pos)
            dollar = buf.find(b"$", pos)
            start = dollar if ubx < 0 or 0 <= dollar < ubx else ubx
            if start < 0:
                self._garbage(buf[pos:])
                return n
            if start > pos:
                self._garbage(buf[pos:start])
            when = self._buf_t_ns if start < old_len else t_ns
            if buf[start] == 0xB5:
                nxt = self._frame(buf, start, when)
            else:
                nxt = self._line(buf, start, out, when)
            if nxt is None:
                return start  # incomplete: keep for the next read
            pos = nxt
        return pos

    def _frame(self, buf: bytearray, start: int, when: int) -> int | None:
        n = len(buf)
        if n - start < 6:
            return start + 2 if self._flushing else None
        length = buf[start + 4] | (buf[start + 5] << 8)
        if length > MAX_UBX_PAYLOAD:
            self.counters.garbage_bytes += 2
            return start + 2
        end = start + 8 + length
        if n < end:
            if self._flushing:
                self.counters.garbage_bytes += 2
                return start + 2
            return None
        frame = bytes(buf[start:end])
        if ubx_checksum(frame[2:-2]) != frame[-2:]:
            self.counters.ubx_checksum_errors += 1
            self.counters.garbage_bytes += 2
            return start + 2  # rescan what follows the sync characters
        self.counters.ubx_frames += 1
        self.frames.append((frame, when))
        return end

    def _line(self, buf: bytearray, start: int, out: list[str], when: int) -> int | None:
        n = len(buf)
        m = _STOP.search(buf, start + 1)
        if m is None:
            if n - start > self.max_line_length:
                self._overlong(buf, start, n)
                return n
            return None
        end = m.start()
        stop = buf[end]
        line = bytes(buf[start:end])
        if end - start > self.max_line_length:
            self._overlong(buf, start, end)
            return end
        if stop in (0x0D, 0x0A):
            out.append(line.decode("ascii"))
            self.starts.append(when)
            nxt = m.end()
            return nxt + 1 if stop == 0x0D and nxt < n and buf[nxt] == 0x0A else nxt
        if stop == 0x24:  # '$': a new sentence starts inside this one
            if _TAIL_CHECKSUM.search(line):
                self.counters.concatenated += 1
                out.append(line.decode("ascii"))
                self.starts.append(when)
            else:
                self.counters.truncated += 1
                self.counters.garbage_bytes += len(line)
                self.problems.append(Problem(
                    "truncated", f"sentence cut off by the next one: {clip(line.decode())!r}"))
            return end
        # a byte that is not printable ASCII (perhaps the start of a UBX frame)
        self.counters.non_ascii += 1
        self.counters.garbage_bytes += len(line)
        self.problems.append(Problem(
            "non_ascii", f"byte 0x{stop:02x} inside {clip(line.decode())!r}"))
        return end

    def _overlong(self, buf: bytearray, start: int, end: int) -> None:
        self.counters.overlong += 1
        self.counters.garbage_bytes += end - start
        self.problems.append(Problem(
            "overlong", f"line longer than {self.max_line_length} characters dropped: "
            f"{clip(bytes(buf[start:end]).decode('ascii', 'replace'))!r}"))
        self._discarding = True
