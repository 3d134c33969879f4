"""CDR (de)serialisation of the navigation's messages for whole arrays at once (pure; no rclpy).

ROS 2 messages on the wire are XCDR1 with a 4-byte encapsulation header (``00 01 00 00`` =
little endian); every field is aligned to its own size counted from the end of that header.
``sensor_msgs/Imu``, ``sensor_msgs/Temperature``, ``nav_msgs/Odometry`` and
``geometry_msgs/Vector3Stamped`` are fixed-size apart from their strings (``header.frame_id``,
``child_frame_id``), so for a given frame id every field sits at a fixed offset:

- decoding: messages of the same length and frame id are joined and read with one numpy
  structured dtype (:func:`decode_imu`, :func:`decode_temperature`);
- encoding: each output type has a byte template (the strings filled in, numbers zero) and a
  structured dtype over it; a block of solutions is written into N copies of the template
  (:class:`Encoder`).

``tests/nav/test_cdr.py`` checks both directions against ``rclpy.serialization`` for several
frame id lengths: every byte equal except the alignment padding, which rclpy leaves as whatever
its buffer held before (here it is always zero; :func:`padding_mask` says where it is).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numpy.typing import NDArray

from ins_nav_core.state import view_covariance, view_solution

__all__ = [
    "DecodedImu", "DecodedTemperature", "Encoder", "decode_imu", "decode_imu_any",
    "decode_temperature", "decode_temperature_any", "padding_mask",
]

_LE = b"\x00\x01\x00\x00"
Float = NDArray[np.float64]
Int = NDArray[np.int64]


class _Layout:
    """Offsets of fields while appending them in CDR order (alignment from byte 4)."""

    def __init__(self) -> None:
        self.buf = bytearray(_LE)
        self.names: list[str] = []
        self.formats: list[str] = []
        self.offsets: list[int] = []
        self.padding: list[int] = []  # alignment bytes (their value is not part of the message)

    def _align(self, n: int) -> None:
        pad = (-(len(self.buf) - 4)) % n
        self.padding += range(len(self.buf), len(self.buf) + pad)
        self.buf += bytes(pad)

    def field(self, name: str, fmt: str, size: int, count: int = 1) -> None:
        self._align(size)
        self.names.append(name)
        self.formats.append(fmt if count == 1 else f"({count},){fmt}")
        self.offsets.append(len(self.buf))
        self.buf += bytes(size * count)

    def string(self, value: str) -> None:
        raw = value.encode() + b"\x00"
        self._align(4)
        self.buf += len(raw).to_bytes(4, "little") + raw

    def header(self, frame_id: str) -> None:
        self.field("sec", "<i4", 4)
        self.field("nanosec", "<u4", 4)
        self.string(frame_id)

    def dtype(self) -> np.dtype[np.void]:
        return np.dtype({"names": self.names, "formats": self.formats,
                         "offsets": self.offsets, "itemsize": len(self.buf)})


def _imu_layout(frame_id: str) -> _Layout:
    lay = _Layout()
    lay.header(frame_id)
    lay.field("orientation", "<f8", 8, 4)  # x, y, z, w
    lay.field("orientation_covariance", "<f8", 8, 9)
    lay.field("angular_velocity", "<f8", 8, 3)
    lay.field("angular_velocity_covariance", "<f8", 8, 9)
    lay.field("linear_acceleration", "<f8", 8, 3)
    lay.field("linear_acceleration_covariance", "<f8", 8, 9)
    return lay


def _temperature_layout(frame_id: str) -> _Layout:
    lay = _Layout()
    lay.header(frame_id)
    lay.field("temperature", "<f8", 8)
    lay.field("variance", "<f8", 8)
    return lay


def _odometry_layout(frame_id: str, child_frame_id: str) -> _Layout:
    lay = _Layout()
    lay.header(frame_id)
    lay.string(child_frame_id)
    lay.field("position", "<f8", 8, 3)
    lay.field("orientation", "<f8", 8, 4)
    lay.field("pose_covariance", "<f8", 8, 36)
    lay.field("linear", "<f8", 8, 3)
    lay.field("angular", "<f8", 8, 3)
    lay.field("twist_covariance", "<f8", 8, 36)
    return lay


def _vector3_stamped_layout(frame_id: str) -> _Layout:
    lay = _Layout()
    lay.header(frame_id)
    lay.field("vector", "<f8", 8, 3)
    return lay


def padding_mask(msgtype: str, frame_id: str = "") -> NDArray[np.bool_]:
    """True at the alignment bytes of an encoded ``nav_msgs/msg/Odometry``,
    ``sensor_msgs/msg/Imu``, ``sensor_msgs/msg/Temperature`` or
    ``geometry_msgs/msg/Vector3Stamped`` (Odometry: ``frame_id`` must be ``odom``, child
    ``base_link``)."""
    layouts = {
        "nav_msgs/msg/Odometry": lambda: _odometry_layout(frame_id, "base_link"),
        "sensor_msgs/msg/Imu": lambda: _imu_layout(frame_id),
        "sensor_msgs/msg/Temperature": lambda: _temperature_layout(frame_id),
        "geometry_msgs/msg/Vector3Stamped": lambda: _vector3_stamped_layout(frame_id),
    }
    lay = layouts[msgtype]()
    mask = np.zeros(len(lay.buf), dtype=np.bool_)
    mask[lay.padding] = True
    return mask


@dataclass(frozen=True)
class DecodedImu:
    """``imu/data_raw`` messages in input order: stamps, (ax, ay, az, wx, wy, wz), frame ids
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
    if len(data) < 16 or data[:2] != _LE[:2]:
        return None
    n = int.from_bytes(data[12:16], "little")
    if n < 1 or 16 + n > len(data) or data[15 + n] != 0:
        return None
    return data[16:15 + n].decode()


def _groups(datas: Sequence[bytes]) -> dict[tuple[int, str], list[int]]:
    """Message indices grouped by (length, frame id); raises ValueError on what is not LE CDR."""
    groups: dict[tuple[int, str], list[int]] = {}
    # (length, bytes 12 .. end of the frame id: its length and characters, key) of the last one
    prev: tuple[int, bytes, tuple[int, str]] | None = None
    for i, d in enumerate(datas):
        if prev is not None and len(d) == prev[0] and d[12:12 + len(prev[1])] == prev[1]:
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
    return _imu_layout(frame_id).dtype()


@lru_cache(maxsize=64)
def _temperature_dtype(frame_id: str) -> np.dtype[np.void]:
    return _temperature_layout(frame_id).dtype()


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


class _Template:
    def __init__(self, lay: _Layout) -> None:
        self.bytes = np.frombuffer(bytes(lay.buf), dtype=np.uint8)
        self.dtype = lay.dtype()
        self.size = len(lay.buf)

    def block(self, n: int) -> tuple[NDArray[np.uint8], NDArray[np.void]]:
        raw = np.tile(self.bytes, n)
        return raw, raw.view(self.dtype)


def _xyzw(q_wxyz: Float) -> Float:
    """ROS quaternions are (x, y, z, w); the solution's are (w, x, y, z)."""
    return q_wxyz[:, [1, 2, 3, 0]]


def _split(raw: NDArray[np.uint8], size: int) -> list[bytes]:
    b = raw.tobytes()
    return [b[i:i + size] for i in range(0, len(b), size)]


class Encoder:
    """CDR bytes of ``ins/odom``, ``imu/data`` and ``ins/attitude`` for a block of solutions.

    Inputs are rows of :class:`ins_nav_core.core.NavBlock` (``out`` and ``cov``) with their
    stamps; the messages are those of ``strapdown_node.to_odometry``, ``to_imu`` and
    ``to_attitude``.
    """

    def __init__(self, odom_frame: str = "odom", base_frame: str = "base_link") -> None:
        self._odom = _Template(_odometry_layout(odom_frame, base_frame))
        self._att = _Template(_vector3_stamped_layout(odom_frame))
        self._imu: dict[str, _Template] = {}

    @staticmethod
    def _stamp(rec: NDArray[np.void], t_ns: Int) -> None:
        sec, nsec = np.divmod(t_ns, 1_000_000_000)
        rec["sec"] = sec
        rec["nanosec"] = nsec

    def odometry(self, t_ns: Int, out: Float, cov: Float) -> list[bytes]:
        raw, rec = self._odom.block(len(t_ns))
        self._stamp(rec, t_ns)
        sol, cv = view_solution(out), view_covariance(cov)
        rec["position"] = sol["pos_enu_m"]
        rec["orientation"] = _xyzw(sol["quat_nb"])
        rec["pose_covariance"] = cv["pose"]
        rec["linear"] = sol["vel_b_m_s"]
        rec["angular"] = sol["rate_b_rad_s"]
        rec["twist_covariance"] = cv["twist"]
        return _split(raw, self._odom.size)

    def imu(self, t_ns: Int, out: Float, cov: Float, frame_id: str) -> list[bytes]:
        tpl = self._imu.get(frame_id)
        if tpl is None:
            tpl = self._imu[frame_id] = _Template(_imu_layout(frame_id))
        raw, rec = tpl.block(len(t_ns))
        self._stamp(rec, t_ns)
        sol, cv = view_solution(out), view_covariance(cov)
        rec["orientation"] = _xyzw(sol["quat_nb"])
        rec["orientation_covariance"] = cv["attitude"]
        rec["angular_velocity"] = sol["rate_b_rad_s"]
        rv, av = cv["rate_var"], cv["accel_var"]
        rc = np.zeros((len(t_ns), 9))
        rc[:, 0] = rc[:, 4] = rc[:, 8] = rv
        rec["angular_velocity_covariance"] = rc
        rec["linear_acceleration"] = sol["accel_b_m_s2"]
        ac = np.zeros((len(t_ns), 9))
        ac[:, 0] = ac[:, 4] = ac[:, 8] = av
        rec["linear_acceleration_covariance"] = ac
        return _split(raw, tpl.size)

    def attitude(self, t_ns: Int, out: Float) -> list[bytes]:
        raw, rec = self._att.block(len(t_ns))
        self._stamp(rec, t_ns)
        rec["vector"] = view_solution(out)["euler_rad"]
        return _split(raw, self._att.size)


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
            np.array([m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec
                      for m in msgs], dtype=np.int64),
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
            np.array([m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec
                      for m in msgs], dtype=np.int64),
            np.array([float(m.temperature) for m in msgs], dtype=np.float64))
