"""``diagnostic_msgs/DiagnosticArray`` of one status as little-endian CDR bytes, without rclpy:
what ``ins replay`` writes once per ``diagnostics_period_s`` of a bag (building the message
and serialising it through rclpy cost about 0.2 ms each, 7 % of a replay of a 60-minute bag).
The fields and the value strings are those of :func:`ins_common.ros.diagnostics.status_array`
(``tests/test_cdr.py`` reads both back through rclpy); padding is zero."""

from __future__ import annotations

import struct
from collections.abc import Mapping

__all__ = ["diagnostic_array"]


class _Writer:
    def __init__(self) -> None:
        self.parts: list[bytes] = [b"\x00\x01\x00\x00"]
        self.pos = 0  # from the end of the encapsulation header

    def _align4(self) -> None:
        if pad := -self.pos % 4:
            self.parts.append(b"\x00" * pad)
            self.pos += pad

    def u32(self, v: int, fmt: str = "<I") -> None:
        self._align4()
        self.parts.append(struct.pack(fmt, v))
        self.pos += 4

    def string(self, s: str) -> None:
        b = s.encode() + b"\x00"
        self.u32(len(b))
        self.parts.append(b)
        self.pos += len(b)

    def octet(self, v: int) -> None:
        self.parts.append(bytes([v]))
        self.pos += 1


def diagnostic_array(stamp_ns: int, level: int, name: str, message: str, hardware_id: str,
                     values: Mapping[str, object]) -> bytes:
    """The CDR of a DiagnosticArray stamped ``stamp_ns`` (frame id empty) holding one status
    with ``values`` as strings (``str()`` of each)."""
    w = _Writer()
    sec, nsec = divmod(int(stamp_ns), 1_000_000_000)
    w.u32(sec, "<i")
    w.u32(nsec)
    w.string("")
    w.u32(1)  # one status
    w.octet(level)
    w.string(name)
    w.string(message)
    w.string(hardware_id)
    w.u32(len(values))
    for k, v in values.items():
        w.string(str(k))
        w.string(str(v))
    return b"".join(w.parts)
