"""Shared helpers of the bag tests: deterministic messages of the project's types."""

from __future__ import annotations

import numpy as np
from nav_msgs.msg import Odometry
from sensor_msgs.msg import Imu, NavSatFix, Temperature

T0_NS = 1_700_000_000_000_000_000


def imu(i: int, rng: np.random.Generator) -> Imu:
    m = Imu()
    m.header.stamp.sec, m.header.stamp.nanosec = divmod(T0_NS + i * 500_000, 1_000_000_000)
    m.header.frame_id = "imu_link"
    a = rng.normal(0.0, 0.05, 3)
    w = rng.normal(0.0, 0.01, 3)
    m.linear_acceleration.x, m.linear_acceleration.y = float(a[0]), float(a[1])
    m.linear_acceleration.z = 9.81 + float(a[2])
    m.angular_velocity.x, m.angular_velocity.y, m.angular_velocity.z = (float(v) for v in w)
    m.orientation_covariance[0] = -1.0
    return m


def temperature(i: int) -> Temperature:
    m = Temperature()
    m.header.stamp.sec, m.header.stamp.nanosec = divmod(T0_NS + i * 10_000_000, 1_000_000_000)
    m.temperature = 25.0 + 0.001 * i
    m.variance = 0.01
    return m


def fix(i: int) -> NavSatFix:
    m = NavSatFix()
    m.header.stamp.sec = T0_NS // 1_000_000_000 + i
    m.latitude, m.longitude, m.altitude = 47.37 + i * 1e-6, 8.54, 500.0
    return m


def odom(i: int) -> Odometry:
    m = Odometry()
    m.header.stamp.sec = T0_NS // 1_000_000_000 + i
    m.header.frame_id, m.child_frame_id = "odom", "base_link"
    m.pose.pose.position.x = float(i)
    m.pose.covariance[0] = 1.0
    return m

