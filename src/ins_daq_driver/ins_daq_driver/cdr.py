"""Batch CDR encoding of fixed-layout messages (pure; no rclpy).

``daq_node`` publishes two messages per sample (``imu/data_raw``, ``imu/temperature``). Filling
a message object field by field and letting rclpy convert it costs far more Python work per
sample than the data itself; here a whole block is written at once instead. A message type whose
serialised form has a fixed layout for the values that change (stamp, vectors, scalars; the
strings — ``frame_id`` — stay constant) is serialised once as a *template*; the changing fields
sit at fixed byte offsets in it, found by serialising the template once more with a distinct
sentinel in each field (:func:`locate`). :class:`BatchEncoder` then writes N copies of the
template with the block's values in those fields (a numpy structured view with unaligned
fields) and cuts it into N ``bytes`` ready for ``Publisher.publish``.

The result is byte-identical to serialising each message (tests compare with rclpy's own
``serialize_message``). Only little-endian CDR (encapsulation ``00 01``) is handled.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from numpy.typing import NDArray

__all__ = ["BatchEncoder", "locate"]

CDR_LE = b"\x00\x01"


def locate(template: bytes, marked: Mapping[str, bytes], sentinels: Mapping[str, bytes]
           ) -> dict[str, int]:
    """Byte offset of each field: ``marked[name]`` is the template serialised with the field
    set to the sentinel whose packed bytes are ``sentinels[name]`` (everything else equal)."""
    offsets: dict[str, int] = {}
    for name, data in marked.items():
        pat = sentinels[name]
        at = data.find(pat)
        if at < 0 or data.find(pat, at + 1) >= 0 or len(data) != len(template):
            raise ValueError(f"field {name!r}: sentinel not found exactly once at a fixed size")
        if data[:at] != template[:at] or data[at + len(pat):] != template[at + len(pat):]:
            raise ValueError(f"field {name!r}: the sentinel changed more than the field")
        offsets[name] = at
    return offsets


class BatchEncoder:
    """N messages at once from a template and the offsets/dtypes of the changing fields.

    ``fields`` maps a name to ``(offset, dtype, count)``, e.g. ``("stamp_sec", 4, "<i4", 1)``
    as ``{"stamp_sec": (4, "<i4", 1)}``; vectors of ``count`` values are consecutive.
    """

    def __init__(self, template: bytes, fields: Mapping[str, tuple[int, str, int]]) -> None:
        if template[:2] != CDR_LE:
            raise ValueError("only little-endian CDR is supported")
        self.template = bytes(template)
        self.size = len(template)
        names = list(fields)
        formats: list[object] = [
            np.dtype(dt) if n == 1 else np.dtype((dt, (n,))) for (_o, dt, n) in fields.values()
        ]
        offsets = [o for (o, _dt, _n) in fields.values()]
        for name, (o, dt, n) in fields.items():
            if o < 4 or o + np.dtype(dt).itemsize * n > self.size:
                raise ValueError(f"field {name!r} lies outside the message body")
        self.dtype = np.dtype({"names": names, "formats": formats, "offsets": offsets,
                               "itemsize": self.size})

    def encode(self, values: Mapping[str, NDArray[np.generic] | float | int], n: int
               ) -> list[bytes]:
        """``n`` serialised messages; each value is an (n,) or (n, count) array or a scalar."""
        if n <= 0:
            return []
        buf = bytearray(self.template * n)
        rows = np.frombuffer(buf, dtype=self.dtype)
        for name, v in values.items():
            rows[name] = v
        size = self.size
        data = bytes(buf)
        return [data[i:i + size] for i in range(0, n * size, size)]
