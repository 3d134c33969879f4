"""``diagnostic_msgs/DiagnosticArray`` of one status as little-endian CDR bytes, without rclpy:
what ``ins replay`` writes once per ``diagnostics_period_s`` of a bag (27 µs for the
navigation's 51 values, against 72 µs for building the message and serialising it in rclpy).
The fields and the value strings are those of :func:`ins_common.ros.diagnostics.status_array`
(``tests/test_cdr.py`` reads both back through rclpy); padding is zero."""

from __future__ import annotations

import struct
from collections.abc import Iterable, Mapping

__all__ = ["diagnostic_array"]


_PAD = (b"", b"\x00", b"\x00\x00", b"\x00\x00\x00")
_U32 = struct.Struct("<I").pack


def _strings(parts: list[bytes], texts: Iterable[str], pos: int) -> int:
    """Append CDR strings (aligned length, bytes, NUL) at ``pos``; returns the position after."""
    for text in texts:
        pad = _PAD[-pos % 4]
        b = text.encode() + b"\x00"
        parts += (pad, _U32(len(b)), b)
        pos += len(pad) + 4 + len(b)
    return pos


def diagnostic_array(stamp_ns: int, level: int, name: str, message: str, hardware_id: str,
                     values: Mapping[str, object]) -> bytes:
    """The CDR of a DiagnosticArray stamped ``stamp_ns`` (frame id empty) holding one status
    with ``values`` as strings (``str()`` of each)."""
    sec, nsec = divmod(int(stamp_ns), 1_000_000_000)
    # header (stamp, frame id "": length 1 and its NUL, padded), one status, its level octet
    parts = [b"\x00\x01\x00\x00", struct.pack("<iII", sec, nsec, 1), b"\x00\x00\x00\x00",
             _U32(1), bytes([level])]
    pos = _strings(parts, (name, message, hardware_id), 21)  # from the encapsulation's end
    pad = _PAD[-pos % 4]
    parts += (pad, _U32(len(values)))
    _strings(parts, [t for k, v in values.items() for t in (str(k), str(v))], pos + len(pad) + 4)
    return b"".join(parts)
