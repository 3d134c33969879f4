"""CDR decoding: header stamps of any message, bulk decoders for the fixed layouts (pure; rclpy
only for the ``*_any`` fall-backs): see :mod:`ins_common.cdr`."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ins_common.cdr.layout import (
    CDR_LE,
    LAYOUTS,
    Float,
    Int,
    imu_layout,
    temperature_layout,
)


def header_stamp_ns(data: bytes) -> int | None:
    """The ``header.stamp`` of a CDR message whose first field is a ``std_msgs/Header``
    (either byte order; negative stamps read as 0); None when it is too short."""
    if len(data) < 12:
        return None
    order = "<" if data[1] & 1 else ">"  # encapsulation: 0x0001 little endian, 0x0000 big
    sec = int.from_bytes(data[4:8], "little" if order == "<" else "big", signed=True)
    nanosec = int.from_bytes(data[8:12], "little" if order == "<" else "big")
    t = sec * 1_000_000_000 + nanosec
    return t if t >= 0 else 0


def header_stamps_ns(datas: Sequence[bytes], lens: NDArray[np.int64] | None = None
                     ) -> NDArray[np.int64]:
    """:func:`header_stamp_ns` of many messages at once (``lens``: their lengths, if known);
    -1 where a message is too short. Both byte orders; negative stamps read as 0."""
    n = len(datas)
    out = np.full(n, -1, dtype=np.int64)
    if n == 0:
        return out
    if lens is None:
        lens = np.fromiter(map(len, datas), dtype=np.int64, count=n)
    buf = np.frombuffer(b"".join(datas), dtype=np.uint8)
    starts = np.concatenate([[0], np.cumsum(lens)[:-1]])
    sel = np.flatnonzero(lens >= 12)
    raw = buf[starts[sel, None] + np.arange(1, 12)]  # encapsulation byte 1, then the stamp
    little = (raw[:, 0] & 1).astype(np.bool_)
    le = np.ascontiguousarray(raw[:, 3:11])
    be = le.reshape(-1, 2, 4)[:, :, ::-1].reshape(-1, 8)  # each 4-byte word reversed
    words = np.where(little[:, None], le, be).copy()
    sec = words[:, :4].copy().view("<i4")[:, 0].astype(np.int64)
    nsec = words[:, 4:].copy().view("<u4")[:, 0].astype(np.int64)
    out[sel] = np.maximum(sec * 1_000_000_000 + nsec, 0)
    return out


@dataclass(frozen=True)
class DecodedImu:
    """``sensor_msgs/Imu`` messages in input order: stamps, (ax, ay, az, wx, wy, wz), frame ids
    (``frame[i]`` indexes ``frames``; ``""`` is an empty frame id)."""

    t_ns: Int
    imu: Float
    frame: NDArray[np.intp]
    frames: list[str]


@dataclass(frozen=True)
class DecodedTemperature:
    t_ns: Int
    temp_c: Float


def _frame_id(data: bytes) -> str | None:
    """The header.frame_id of a little-endian CDR message with a Header first (None: not)."""
    if len(data) < 16 or data[:2] != CDR_LE[:2]:
        return None
    n = int.from_bytes(data[12:16], "little")
    if n < 1 or 16 + n > len(data) or data[15 + n] != 0:
        return None
    try:
        return data[16:15 + n].decode()
    except UnicodeDecodeError:
        return None


def _one_group(datas: Sequence[bytes]) -> dict[tuple[int, str], list[int]] | None:
    """The common case at once (numpy): every message as long as the first, with its
    encapsulation and frame id; None otherwise."""
    first = datas[0]
    fid = _frame_id(first)
    if fid is None:
        return None
    n, length = len(datas), len(first)
    lens = np.fromiter(map(len, datas), dtype=np.int64, count=n)
    if np.any(lens != length):
        return None
    head = 16 + len(fid.encode()) + 1  # encapsulation, stamp, frame id length, chars, NUL
    raw = np.frombuffer(b"".join(datas), dtype=np.uint8).reshape(n, length)
    if np.any(raw[:, :4] != raw[0, :4]) or np.any(raw[:, 12:head] != raw[0, 12:head]):
        return None
    return {(length, fid): list(range(n))}


def _groups(datas: Sequence[bytes]) -> dict[tuple[int, str], list[int]]:
    """Message indices grouped by (length, frame id); raises ValueError on what is not LE CDR."""
    if len(datas) > 1 and (one := _one_group(datas)) is not None:
        return one
    groups: dict[tuple[int, str], list[int]] = {}
    # (length, bytes 12 .. end of the frame id: its length and characters, key) of the last one
    prev: tuple[int, bytes, tuple[int, str]] | None = None
    for i, d in enumerate(datas):
        if prev is not None and len(d) == prev[0] and d[:2] == CDR_LE[:2] \
                and d[12:12 + len(prev[1])] == prev[1]:
            groups[prev[2]].append(i)  # same length and frame id as the message before
            continue
        fid = _frame_id(d)
        if fid is None:
            raise ValueError(f"message {i} is not little-endian CDR with a header")
        key = (len(d), fid)
        groups.setdefault(key, []).append(i)
        prev = (len(d), d[12:16 + len(fid.encode()) + 1], key)
    return groups


def _stamps(rec: NDArray[np.void]) -> Int:
    return np.asarray(rec["sec"].astype(np.int64) * 1_000_000_000
                      + rec["nanosec"].astype(np.int64), dtype=np.int64)


@lru_cache(maxsize=64)
def _imu_dtype(frame_id: str) -> np.dtype[np.void]:
    return imu_layout(frame_id).dtype()


@lru_cache(maxsize=64)
def _temperature_dtype(frame_id: str) -> np.dtype[np.void]:
    return temperature_layout(frame_id).dtype()


def decode_imu(datas: Sequence[bytes]) -> DecodedImu:
    """Decode ``sensor_msgs/Imu`` CDR messages (raises ValueError on a malformed one)."""
    n = len(datas)
    t = np.empty(n, dtype=np.int64)
    imu = np.empty((n, 6))
    frame = np.empty(n, dtype=np.intp)
    frames: list[str] = []
    for (length, fid), idx in _groups(datas).items():
        dt = _imu_dtype(fid)
        if dt.itemsize != length:
            raise ValueError(f"an Imu message with frame id {fid!r} has {length} bytes, "
                             f"expected {dt.itemsize}")
        rec = np.frombuffer(b"".join([datas[i] for i in idx]), dtype=dt)
        ii = np.asarray(idx)
        t[ii] = _stamps(rec)
        imu[ii, 0:3] = rec["linear_acceleration"]
        imu[ii, 3:6] = rec["angular_velocity"]
        if fid not in frames:
            frames.append(fid)
        frame[ii] = frames.index(fid)
    return DecodedImu(t, imu, frame, frames)


def decode_temperature(datas: Sequence[bytes]) -> DecodedTemperature:
    """Decode ``sensor_msgs/Temperature`` CDR messages (raises ValueError on a malformed one)."""
    n = len(datas)
    t = np.empty(n, dtype=np.int64)
    temp = np.empty(n)
    for (length, fid), idx in _groups(datas).items():
        dt = _temperature_dtype(fid)
        if dt.itemsize != length:
            raise ValueError(f"a Temperature message has {length} bytes, expected {dt.itemsize}")
        rec = np.frombuffer(b"".join([datas[i] for i in idx]), dtype=dt)
        ii = np.asarray(idx)
        t[ii] = _stamps(rec)
        temp[ii] = rec["temperature"]
    return DecodedTemperature(t, temp)


def _stamp_of(m: Any) -> int:
    return int(m.header.stamp.sec) * 1_000_000_000 + int(m.header.stamp.nanosec)


def decode_imu_any(datas: Sequence[bytes]) -> DecodedImu:
    """:func:`decode_imu`, or rclpy's deserialisation for what it does not read (big-endian
    CDR); rclpy is imported only then."""
    try:
        return decode_imu(datas)
    except ValueError:
        from rclpy.serialization import deserialize_message
        from sensor_msgs.msg import Imu

        msgs = [deserialize_message(d, Imu) for d in datas]
        frames = sorted({m.header.frame_id for m in msgs})
        return DecodedImu(
            np.array([_stamp_of(m) for m in msgs], dtype=np.int64),
            np.array([[m.linear_acceleration.x, m.linear_acceleration.y,
                       m.linear_acceleration.z, m.angular_velocity.x,
                       m.angular_velocity.y, m.angular_velocity.z] for m in msgs],
                     dtype=np.float64).reshape(-1, 6),
            np.array([frames.index(m.header.frame_id) for m in msgs], dtype=np.intp),
            frames)


def decode_temperature_any(datas: Sequence[bytes]) -> DecodedTemperature:
    """:func:`decode_temperature` with the same rclpy fallback."""
    try:
        return decode_temperature(datas)
    except ValueError:
        from rclpy.serialization import deserialize_message
        from sensor_msgs.msg import Temperature

        msgs = [deserialize_message(d, Temperature) for d in datas]
        return DecodedTemperature(
            np.array([_stamp_of(m) for m in msgs], dtype=np.int64),
            np.array([float(m.temperature) for m in msgs], dtype=np.float64))


@lru_cache(maxsize=64)
def _record_dtype(msgtype: str, frame_id: str, child_frame_id: str) -> np.dtype[np.void]:
    return LAYOUTS[msgtype](frame_id, child_frame_id).dtype()


def _child_frame_id(data: bytes, frame_id: str) -> str | None:
    """``Odometry.child_frame_id``: the string after the header (None when malformed)."""
    at = 16 + len(frame_id.encode()) + 1
    at += (-(at - 4)) % 4
    if at + 4 > len(data):
        return None
    n = int.from_bytes(data[at:at + 4], "little")
    if n < 1 or at + 4 + n > len(data) or data[at + 3 + n] != 0:
        return None
    try:
        return data[at + 4:at + 3 + n].decode()
    except UnicodeDecodeError:
        return None


def decode_record(msgtype: str, data: bytes) -> np.void | None:
    """One little-endian CDR message of a layout type (``nav_msgs/msg/Odometry``, …) as a
    structured record of the layout's fields (``rec["sec"]``, ``rec["position"]``, …); None
    when it is not that layout (big-endian, or a length that does not fit): decode it with
    rclpy then. A few µs against rclpy's 0.1–0.7 ms of building message objects."""
    fid = _frame_id(data)
    if fid is None:
        return None
    child = ""
    if msgtype == "nav_msgs/msg/Odometry":
        got = _child_frame_id(data, fid)
        if got is None:
            return None
        child = got
    dt = _record_dtype(msgtype, fid, child)
    if dt.itemsize != len(data):
        return None
    return np.frombuffer(data, dtype=dt)[0]
