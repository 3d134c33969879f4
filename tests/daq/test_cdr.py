"""daq_node's batch encoders (ins_daq_driver.encoders on ins_common.cdr): byte-identical to
rclpy's serialize_message of the same messages, for random values and frame ids of every
padding length, but for the alignment padding, which rclpy leaves as whatever its buffer held
(ours is zero)."""

from __future__ import annotations

import numpy as np
import pytest

from ins_common.cdr import padding_mask
from ins_daq_driver.encoders import imu_encoder, temperature_encoder, truth_encoder

pytest.importorskip("rclpy")


def _same(mine: bytes, want: bytes, msgtype: str, frame_id: str) -> bool:
    """Equal but for the padding (rclpy's is undefined); ours is zero."""
    pad = padding_mask(msgtype, frame_id)
    a, b = np.frombuffer(mine, np.uint8), np.frombuffer(want, np.uint8)
    return len(a) == len(b) and np.array_equal(a[~pad], b[~pad]) and not a[pad].any()


@pytest.mark.parametrize("frame_id", ["imu_link", "i", "ab", "abc", "imu", "base_link_imu0",
                                      "x" * 7, "y" * 12])
def test_imu_and_temperature_batches_equal_rclpy_serialisation(frame_id: str) -> None:
    from rclpy.serialization import deserialize_message, serialize_message
    from sensor_msgs.msg import Imu, Temperature

    rng = np.random.default_rng(len(frame_id))
    n = 50
    t_ns = 1_797_000_000_000_000_000 + np.cumsum(rng.integers(1, 10**9, n))
    sec, nanosec = np.divmod(t_ns, 1_000_000_000)
    accel = rng.normal(0.0, 20.0, (n, 3))
    rate = rng.normal(0.0, 5.0, (n, 3))
    temp = rng.uniform(-40.0, 85.0, n)
    got_i = imu_encoder(frame_id, 0.05**2, 0.005**2).encode(
        t_ns, {"linear_acceleration": accel, "angular_velocity": rate})
    got_t = temperature_encoder(frame_id, 0.1**2).encode(t_ns, {"temperature": temp})
    assert len(got_i) == len(got_t) == n
    for k in range(n):
        m = Imu()
        m.header.frame_id = frame_id
        m.header.stamp.sec, m.header.stamp.nanosec = int(sec[k]), int(nanosec[k])
        m.orientation.w = 1.0
        m.orientation_covariance[0] = -1.0
        for i in (0, 4, 8):
            m.linear_acceleration_covariance[i] = 0.05**2
            m.angular_velocity_covariance[i] = 0.005**2
        m.linear_acceleration.x, m.linear_acceleration.y, m.linear_acceleration.z = accel[k]
        m.angular_velocity.x, m.angular_velocity.y, m.angular_velocity.z = rate[k]
        assert _same(got_i[k], serialize_message(m), "sensor_msgs/msg/Imu", frame_id)
        t = Temperature()
        t.header.frame_id = frame_id
        t.header.stamp = m.header.stamp
        t.temperature = float(temp[k])
        t.variance = 0.1**2
        assert _same(got_t[k], serialize_message(t), "sensor_msgs/msg/Temperature",
                     frame_id)
    back = deserialize_message(got_i[-1], Imu)
    assert back.linear_acceleration.z == accel[-1, 2] and back.header.frame_id == frame_id


def test_encoder_with_no_rows_and_scalar_values() -> None:
    enc = temperature_encoder("imu_link", 0.01)
    assert enc.encode(np.array([], dtype=np.int64), {"temperature": 1.0}) == []
    out = enc.encode([1_000_000_001, 2_000_000_002], {"temperature": 0.5})
    assert len(out) == 2 and out[0][4:8] == (1).to_bytes(4, "little")
    assert out[1][8:12] == (2).to_bytes(4, "little")
    assert out[0][-16:-8] == np.float64(0.5).tobytes() == out[1][-16:-8]


def test_truth_batches_equal_rclpy_serialisation() -> None:
    from nav_msgs.msg import Odometry
    from rclpy.serialization import serialize_message

    rng = np.random.default_rng(5)
    n = 30
    sec = rng.integers(0, 2**31 - 1, n)
    nanosec = rng.integers(0, 10**9, n)
    pose = rng.normal(0.0, 100.0, (n, 7))
    twist = rng.normal(0.0, 3.0, (n, 6))
    got = truth_encoder().encode(sec * 1_000_000_000 + nanosec, {
        "position": pose[:, :3], "orientation": pose[:, 3:], "linear": twist[:, :3],
        "angular": twist[:, 3:]})
    for k in range(n):
        m = Odometry()
        m.header.frame_id, m.child_frame_id = "odom", "base_link"
        m.header.stamp.sec, m.header.stamp.nanosec = int(sec[k]), int(nanosec[k])
        p, o = m.pose.pose.position, m.pose.pose.orientation
        p.x, p.y, p.z, o.x, o.y, o.z, o.w = pose[k]
        t = m.twist.twist
        t.linear.x, t.linear.y, t.linear.z, t.angular.x, t.angular.y, t.angular.z = twist[k]
        assert _same(got[k], serialize_message(m), "nav_msgs/msg/Odometry", "odom")
