"""Batch CDR encoding: byte-identical to rclpy's serialize_message of the same messages, for
random values and frame ids of every padding length; bad templates and sentinels are refused."""

from __future__ import annotations

import numpy as np
import pytest

from ins_daq_driver.cdr import BatchEncoder, locate


@pytest.mark.parametrize("frame_id", ["imu_link", "i", "ab", "abc", "imu", "base_link_imu0",
                                      "x" * 7, "y" * 12])
def test_imu_and_temperature_batches_equal_rclpy_serialisation(frame_id: str) -> None:
    from rclpy.serialization import deserialize_message, serialize_message
    from sensor_msgs.msg import Imu, Temperature

    from ins_daq_driver.daq_node import imu_encoder, temperature_encoder

    rng = np.random.default_rng(len(frame_id))
    n = 50
    t_ns = 1_797_000_000_000_000_000 + np.cumsum(rng.integers(1, 10**9, n))
    sec, nanosec = np.divmod(t_ns, 1_000_000_000)
    accel = rng.normal(0.0, 20.0, (n, 3))
    rate = rng.normal(0.0, 5.0, (n, 3))
    temp = rng.uniform(-40.0, 85.0, n)
    got_i = imu_encoder(frame_id, 0.05**2, 0.005**2).encode(
        {"sec": sec, "nanosec": nanosec, "accel": accel, "rate": rate}, n)
    got_t = temperature_encoder(frame_id, 0.1**2).encode(
        {"sec": sec, "nanosec": nanosec, "temperature": temp}, n)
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
        assert got_i[k] == serialize_message(m)
        t = Temperature()
        t.header.frame_id = frame_id
        t.header.stamp = m.header.stamp
        t.temperature = float(temp[k])
        t.variance = 0.1**2
        assert got_t[k] == serialize_message(t)
    back = deserialize_message(got_i[-1], Imu)
    assert back.linear_acceleration.z == accel[-1, 2] and back.header.frame_id == frame_id


def test_encoder_with_no_rows_and_scalar_values() -> None:
    template = b"\x00\x01\x00\x00" + bytes(16)
    enc = BatchEncoder(template, {"a": (4, "<i4", 1), "b": (12, "<f8", 1)})
    assert enc.encode({"a": 1, "b": 2.0}, 0) == []
    out = enc.encode({"a": np.array([1, 2]), "b": 0.5}, 2)
    assert out[0][4:8] == (1).to_bytes(4, "little") and out[1][4:8] == (2).to_bytes(4, "little")
    assert out[0][12:] == np.float64(0.5).tobytes() and out[0][8:12] == bytes(4)


def test_bad_templates_and_sentinels_are_refused() -> None:
    with pytest.raises(ValueError, match="little-endian"):
        BatchEncoder(b"\x00\x00\x00\x00" + bytes(8), {"a": (4, "<i4", 1)})
    with pytest.raises(ValueError, match="outside"):
        BatchEncoder(b"\x00\x01\x00\x00" + bytes(4), {"a": (4, "<f8", 1)})
    t = b"\x00\x01\x00\x00" + bytes(8)
    with pytest.raises(ValueError, match="not found"):
        locate(t, {"a": t}, {"a": b"\x07\x07"})
    marked = b"\x00\x01\x00\x00" + b"\x07\x07" + b"\x01" + bytes(5)
    with pytest.raises(ValueError, match="more than"):
        locate(t, {"a": marked}, {"a": b"\x07\x07"})
    assert locate(t, {"a": b"\x00\x01\x00\x00\x00\x07\x07" + bytes(5)}, {"a": b"\x07\x07"}) == {
        "a": 5}


def test_truth_batches_equal_rclpy_serialisation() -> None:
    from nav_msgs.msg import Odometry
    from rclpy.serialization import serialize_message

    from ins_daq_driver.daq_node import truth_encoder

    rng = np.random.default_rng(5)
    n = 30
    sec = rng.integers(0, 2**31 - 1, n)
    nanosec = rng.integers(0, 10**9, n)
    pose = rng.normal(0.0, 100.0, (n, 7))
    twist = rng.normal(0.0, 3.0, (n, 6))
    got = truth_encoder().encode({"sec": sec, "nanosec": nanosec, "pose": pose, "twist": twist}, n)
    for k in range(n):
        m = Odometry()
        m.header.frame_id, m.child_frame_id = "odom", "base_link"
        m.header.stamp.sec, m.header.stamp.nanosec = int(sec[k]), int(nanosec[k])
        p, o = m.pose.pose.position, m.pose.pose.orientation
        p.x, p.y, p.z, o.x, o.y, o.z, o.w = pose[k]
        t = m.twist.twist
        t.linear.x, t.linear.y, t.linear.z, t.angular.x, t.angular.y, t.angular.z = twist[k]
        assert got[k] == serialize_message(m)
