"""ins_nav_core.cdr against rclpy.serialization: decoding the inputs and encoding the outputs
of whole blocks, for several frame id lengths (every CDR alignment case)."""

from __future__ import annotations

import numpy as np
import pytest

from ins_nav_core import cdr
from ins_nav_core.core import NavBlock

pytest.importorskip("rclpy")

FRAMES = ["", "a", "ab", "abc", "imu", "imu_link", "imu_link_x", "a_rather_long_frame_id_name_0"]


def _imu_msgs(rng: np.random.Generator, fid: str, n: int) -> tuple[list[bytes], list[int],
                                                                    np.ndarray]:
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import Imu

    from ins_common.ros.stamps import ns_to_stamp

    out, ts, vals = [], [], []
    for _ in range(n):
        m = Imu()
        t = int(rng.integers(0, 2**31 - 1)) * 1_000_000_000 + int(rng.integers(0, 10**9))
        m.header.stamp = ns_to_stamp(t)
        m.header.frame_id = fid
        v = rng.normal(size=10)
        m.linear_acceleration.x, m.linear_acceleration.y, m.linear_acceleration.z = v[0:3]
        m.angular_velocity.x, m.angular_velocity.y, m.angular_velocity.z = v[3:6]
        m.orientation.x, m.orientation.y, m.orientation.z, m.orientation.w = v[6:10]
        m.orientation_covariance[0] = -1.0
        m.angular_velocity_covariance[4] = float(rng.normal())
        out.append(serialize_message(m))
        ts.append(t)
        vals.append(v[0:6])
    return out, ts, np.array(vals)


def test_decode_imu_equals_rclpy_for_every_frame_length() -> None:
    rng = np.random.default_rng(3)
    datas: list[bytes] = []
    ts: list[int] = []
    vals: list[np.ndarray] = []
    fids: list[str] = []
    for fid in FRAMES:  # interleaved frame ids: the decoder groups them and keeps the order
        d, t, v = _imu_msgs(rng, fid, 7)
        datas += d
        ts += t
        vals.append(v)
        fids += [fid] * 7
    order = rng.permutation(len(datas))
    datas = [datas[i] for i in order]
    dec = cdr.decode_imu(datas)
    assert dec.t_ns.tolist() == [ts[i] for i in order]
    assert np.array_equal(dec.imu, np.vstack(vals)[order])
    assert [dec.frames[k] for k in dec.frame] == [fids[i] for i in order]


@pytest.mark.parametrize("odd", ["imu_lin", "imu_linj", ""])
def test_one_frame_batches_and_the_odd_one_out(odd: str) -> None:
    """A batch of one frame id (read at once) and the same batch with one message of another
    frame id of the same length (or another length) in the middle: each gets its own frame."""
    rng = np.random.default_rng(5)
    datas, ts, vals = _imu_msgs(rng, "imu_link", 40)
    dec = cdr.decode_imu(datas)
    assert dec.t_ns.tolist() == ts and np.array_equal(dec.imu, vals) and dec.frames == ["imu_link"]
    other, t2, v2 = _imu_msgs(rng, odd, 1)
    mixed = datas[:20] + other + datas[20:]
    dec = cdr.decode_imu(mixed)
    assert dec.t_ns.tolist() == ts[:20] + t2 + ts[20:]
    assert np.array_equal(dec.imu, np.vstack([vals[:20], v2, vals[20:]]))
    assert [dec.frames[k] for k in dec.frame] == ["imu_link"] * 20 + [odd] + ["imu_link"] * 20
    with pytest.raises(ValueError):  # one big-endian message among them
        cdr.decode_imu([*datas[:20], b"\x00\x00" + datas[20][2:], *datas[21:]])


def test_decode_temperature_equals_rclpy() -> None:
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import Temperature

    from ins_common.ros.stamps import ns_to_stamp

    rng = np.random.default_rng(4)
    for fid in FRAMES:
        datas, want = [], []
        for _ in range(5):
            m = Temperature()
            t = int(rng.integers(0, 2**31 - 1)) * 1_000_000_000 + int(rng.integers(0, 10**9))
            m.header.stamp = ns_to_stamp(t)
            m.header.frame_id = fid
            m.temperature = float(rng.uniform(-20, 80))
            m.variance = 0.01
            datas.append(serialize_message(m))
            want.append((t, m.temperature))
        dec = cdr.decode_temperature(datas)
        assert list(zip(dec.t_ns.tolist(), dec.temp_c.tolist(), strict=True)) == want


def test_malformed_input_is_a_value_error() -> None:
    with pytest.raises(ValueError):
        cdr.decode_imu([b"\x00\x00\x00\x00" + bytes(400)])  # big-endian header
    with pytest.raises(ValueError):
        cdr.decode_imu([b"\x00\x01\x00\x00" + bytes(20)])  # too short for an Imu


@pytest.mark.parametrize("fid", FRAMES)
def test_encoded_outputs_equal_the_node_messages(fid: str) -> None:
    """Byte for byte what rclpy serialises for the node's own conversions (to_odometry, to_imu,
    to_attitude), except alignment padding, whose value rclpy leaves undefined."""
    from geometry_msgs.msg import Vector3Stamped
    from nav_msgs.msg import Odometry
    from rclpy.serialization import deserialize_message, serialize_message
    from sensor_msgs.msg import Imu

    from ins_nav_core.strapdown_node import to_attitude, to_imu, to_odometry

    rng = np.random.default_rng(len(fid))
    n = 6
    out = rng.normal(size=(n, 22))
    cov = rng.normal(size=(n, 83))
    t = np.array([1_700_000_000_123_456_789 + i * 3_333_333 for i in range(n)], dtype=np.int64)
    blk = NavBlock(t, np.ones(n, dtype=np.bool_), out, cov)
    enc = cdr.Encoder()
    got = {"nav_msgs/msg/Odometry": (enc.odometry(t, out, cov), "odom"),
           "sensor_msgs/msg/Imu": (enc.imu(t, out, cov, fid), fid),
           "geometry_msgs/msg/Vector3Stamped": (enc.attitude(t, out), "odom")}
    for i in range(n):
        o = blk.output(i)
        ref = {"nav_msgs/msg/Odometry": (to_odometry(o), Odometry),
               "sensor_msgs/msg/Imu": (to_imu(o, fid), Imu),
               "geometry_msgs/msg/Vector3Stamped": (to_attitude(o), Vector3Stamped)}
        for typ, (msg, cls) in ref.items():
            mine, frame = got[typ][0][i], got[typ][1]
            want = serialize_message(msg)
            assert len(mine) == len(want), typ
            keep = ~cdr.padding_mask(typ, frame)
            a = np.frombuffer(mine, dtype=np.uint8)
            b = np.frombuffer(want, dtype=np.uint8)
            assert np.array_equal(a[keep], b[keep]), typ
            assert not a[~keep].any()  # our padding is zero
            assert deserialize_message(mine, cls) == msg
