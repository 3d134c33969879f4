"""ins_common.cdr against rclpy.serialization, for every layout it has (Imu, Temperature,
NavSatFix, Odometry, Vector3Stamped) and frame ids of every alignment case: the batch encoder's
bytes equal serialize_message of the same messages (all but the padding, whose value rclpy
leaves undefined), the layouts' dtypes read rclpy's bytes back,
and the header stamp readers agree with each other in both byte orders."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

from ins_common import cdr

pytest.importorskip("rclpy")

FRAMES = ["", "a", "ab", "abc", "imu", "imu_link", "imu_link_x", "a_rather_long_frame_id_name_0"]


def _set_vec(obj: Any, names: str, values: Any) -> None:
    for name, v in zip(names, values, strict=True):
        setattr(obj, name, float(v))


def _imu(m: Any, r: dict[str, Any]) -> None:
    _set_vec(m.orientation, "xyzw", r["orientation"])
    m.orientation_covariance = [float(x) for x in r["orientation_covariance"]]
    _set_vec(m.angular_velocity, "xyz", r["angular_velocity"])
    m.angular_velocity_covariance = [float(x) for x in r["angular_velocity_covariance"]]
    _set_vec(m.linear_acceleration, "xyz", r["linear_acceleration"])
    m.linear_acceleration_covariance = [float(x) for x in r["linear_acceleration_covariance"]]


def _temperature(m: Any, r: dict[str, Any]) -> None:
    m.temperature, m.variance = float(r["temperature"]), float(r["variance"])


def _navsatfix(m: Any, r: dict[str, Any]) -> None:
    m.status.status, m.status.service = int(r["status"]), int(r["service"])
    m.latitude, m.longitude, m.altitude = (float(r[k]) for k in ("latitude", "longitude",
                                                                  "altitude"))
    m.position_covariance = [float(x) for x in r["position_covariance"]]
    m.position_covariance_type = int(r["position_covariance_type"])


def _odometry(m: Any, r: dict[str, Any]) -> None:
    _set_vec(m.pose.pose.position, "xyz", r["position"])
    _set_vec(m.pose.pose.orientation, "xyzw", r["orientation"])
    m.pose.covariance = [float(x) for x in r["pose_covariance"]]
    _set_vec(m.twist.twist.linear, "xyz", r["linear"])
    _set_vec(m.twist.twist.angular, "xyz", r["angular"])
    m.twist.covariance = [float(x) for x in r["twist_covariance"]]


def _vector3(m: Any, r: dict[str, Any]) -> None:
    _set_vec(m.vector, "xyz", r["vector"])


def _cases() -> list[tuple[str, Callable[[str], cdr.Layout], Any, Callable[..., None]]]:
    from geometry_msgs.msg import Vector3Stamped
    from nav_msgs.msg import Odometry
    from sensor_msgs.msg import Imu, NavSatFix, Temperature

    return [
        ("imu", cdr.imu_layout, Imu, _imu),
        ("temperature", cdr.temperature_layout, Temperature, _temperature),
        ("navsatfix", cdr.navsatfix_layout, NavSatFix, _navsatfix),
        ("odometry", lambda f: cdr.odometry_layout(f, "base_link_" + f), Odometry, _odometry),
        ("vector3_stamped", cdr.vector3_stamped_layout, Vector3Stamped, _vector3),
    ]


def _random_rows(dtype: np.dtype[np.void], n: int, rng: np.random.Generator
                 ) -> dict[str, np.ndarray]:
    rows: dict[str, np.ndarray] = {}
    for name in dtype.names or ():
        if name in ("sec", "nanosec"):
            continue
        base, shape = dtype.fields[name][0].base, dtype.fields[name][0].shape  # type: ignore[index]
        size = (n, *shape)
        if base.kind == "f":
            rows[name] = rng.normal(0.0, 100.0, size)
        else:
            info = np.iinfo(base)
            rows[name] = rng.integers(info.min, info.max, size, endpoint=True).astype(base)
    return rows


@pytest.mark.parametrize("fid", FRAMES)
def test_every_layout_encodes_as_rclpy_serialises(fid: str) -> None:
    from rclpy.serialization import deserialize_message, serialize_message

    rng = np.random.default_rng(len(fid) + 11)
    n = 9
    t_ns = (rng.integers(0, 2**31 - 1, n) * 1_000_000_000 + rng.integers(0, 10**9, n))
    for name, layout, cls, fill in _cases():
        lay = layout(fid)
        enc = cdr.Encoder(lay)
        rows = _random_rows(enc.dtype, n, rng)
        got = enc.encode(t_ns, rows)
        assert len(got) == n and all(len(g) == lay.size for g in got), name
        mask = cdr.padding_mask(lay.msgtype, fid, "base_link_" + fid)
        for i in range(n):
            m = cls()
            m.header.frame_id = fid
            m.header.stamp.sec, m.header.stamp.nanosec = divmod(int(t_ns[i]), 1_000_000_000)
            if name == "odometry":
                m.child_frame_id = "base_link_" + fid
            fill(m, {k: v[i] for k, v in rows.items()})
            want = serialize_message(m)
            # every byte but the alignment padding, whose value rclpy leaves undefined (ours
            # is zero)
            a, b = np.frombuffer(got[i], np.uint8), np.frombuffer(want, np.uint8)
            assert len(a) == len(b) and np.array_equal(a[~mask], b[~mask]), (name, i)
            assert not a[mask].any(), name
            assert deserialize_message(got[i], cls) == m, name
            back = np.frombuffer(want, dtype=enc.dtype)[0]
            assert int(back["sec"]) * 1_000_000_000 + int(back["nanosec"]) == int(t_ns[i])
            for k, v in rows.items():
                assert np.array_equal(back[k], v[i]), (name, k)


def test_constants_are_in_the_template_and_values_override_them() -> None:
    enc = cdr.Encoder(cdr.temperature_layout("t"), {"variance": 0.25, "temperature": 7.0})
    a, b = enc.encode([5, 6], {"temperature": [1.0, 2.0]})
    rec = np.frombuffer(a + b, dtype=enc.dtype)
    assert rec["variance"].tolist() == [0.25, 0.25] and rec["temperature"].tolist() == [1.0, 2.0]
    assert rec["nanosec"].tolist() == [5, 6]
    assert enc.encode([]) == []


def test_header_stamps_in_both_byte_orders_and_short_messages() -> None:
    rng = np.random.default_rng(8)
    datas: list[bytes] = []
    want: list[int] = []
    for _ in range(40):
        sec = int(rng.integers(-5, 2**31 - 1))
        nsec = int(rng.integers(0, 10**9))
        tail = bytes(int(rng.integers(0, 30)))
        if rng.random() < 0.5:
            d = b"\x00\x01\x00\x00" + sec.to_bytes(4, "little", signed=True) + nsec.to_bytes(
                4, "little") + tail
        else:
            d = b"\x00\x00\x00\x00" + sec.to_bytes(4, "big", signed=True) + nsec.to_bytes(
                4, "big") + tail
        datas.append(d)
        want.append(max(sec * 1_000_000_000 + nsec, 0))
    datas += [b"", b"\x00\x01", bytes(11)]
    want += [-1, -1, -1]
    got = cdr.header_stamps_ns(datas)
    assert got.tolist() == want
    assert [cdr.header_stamp_ns(d) for d in datas] == [None if w < 0 else w for w in want]
    assert cdr.header_stamps_ns([]).tolist() == []


def test_decoders_refuse_what_they_cannot_read() -> None:
    with pytest.raises(ValueError):
        cdr.decode_imu([b"\x00\x00\x00\x00" + bytes(400)])  # big-endian
    with pytest.raises(ValueError):
        cdr.decode_temperature([b"\x00\x01\x00\x00" + bytes(8) + b"\x02\x00\x00\x00ab"])
    enc = cdr.Encoder(cdr.imu_layout("imu_link"))
    d = enc.encode([3_000_000_004], {"linear_acceleration": [[1.0, 2.0, 3.0]]})
    dec = cdr.decode_imu(d)
    assert dec.t_ns.tolist() == [3_000_000_004] and dec.imu[0, :3].tolist() == [1.0, 2.0, 3.0]
    assert dec.frames == ["imu_link"]


@pytest.mark.parametrize("fid", FRAMES)
def test_decode_record_reads_what_rclpy_serialises(fid: str) -> None:
    """One message at a time, frame ids (and Odometry's child frame id) read from the bytes."""
    from rclpy.serialization import serialize_message

    rng = np.random.default_rng(len(fid) + 23)
    for name, layout, cls, fill in _cases():
        lay = layout(fid)
        rows = _random_rows(lay.dtype(), 1, rng)
        m = cls()
        m.header.frame_id = fid
        m.header.stamp.sec, m.header.stamp.nanosec = 1_700_000_123, 456_789
        if name == "odometry":
            m.child_frame_id = "base_link_" + fid
        fill(m, {k: v[0] for k, v in rows.items()})
        data = serialize_message(m)
        rec = cdr.decode_record(lay.msgtype, data)
        assert rec is not None, name
        assert (int(rec["sec"]), int(rec["nanosec"])) == (1_700_000_123, 456_789), name
        for k, v in rows.items():
            assert np.array_equal(rec[k], v[0]), (name, k)
        # not this layout: cut short, one byte more, big-endian encapsulation
        assert cdr.decode_record(lay.msgtype, data[:-1]) is None, name
        assert cdr.decode_record(lay.msgtype, data + b"\x00") is None, name
        assert cdr.decode_record(lay.msgtype, b"\x00\x00" + data[2:]) is None, name


@pytest.mark.parametrize("name", ["", "n", "strapdown_node: navigation", "ü-Knoten: navigation"])
def test_diagnostic_array_reads_back_as_status_array_builds_it(name: str) -> None:
    """ins replay's /diagnostics bytes (ins_common.cdr.diagnostics) read back through rclpy as
    the message ins_common.ros.diagnostics.status_array builds, for strings of every length
    modulo 4, unicode and empty ones, and every value type the nodes report."""
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.serialization import deserialize_message

    from ins_common.cdr.diagnostics import diagnostic_array
    from ins_common.ros.diagnostics import status_array

    values: dict[str, object] = {"samples": 12345, "phase": "navigating", "ok": True,
                                 "sigma": 0.000123, "": "", "k" * (len(name) % 4 + 1): -7}
    for level in (0, 1, 2):
        got = deserialize_message(
            diagnostic_array(1_700_000_001_000_000_123, level, name, "msg" * (level + 1),
                             "strapdown:imu_link", values), DiagnosticArray)
        ref = status_array(1_700_000_001_000_000_123, level, name, "msg" * (level + 1),
                           "strapdown:imu_link", values)
        assert got == ref
        assert got.status[0].values[0].value == "12345" and got.header.stamp.nanosec == 123
