"""GPS messages to the filter's measurements (pure: works on any object with the fields of
``sensor_msgs/NavSatFix`` and ``geometry_msgs/TwistWithCovarianceStamped``; the node and
``ins replay`` both use it, so both hand the filter the same values)."""

from __future__ import annotations

from typing import Any

from ins_nav_core.aiding import GpsFix, GpsVelocity

__all__ = ["fix_from_msg", "velocity_from_msg"]


def _stamp_ns(header: Any) -> int:
    return int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)


def fix_from_msg(msg: Any) -> GpsFix:
    return GpsFix(_stamp_ns(msg.header), float(msg.latitude), float(msg.longitude),
                  float(msg.altitude), tuple(float(v) for v in msg.position_covariance),
                  int(msg.position_covariance_type), int(msg.status.status))


def velocity_from_msg(msg: Any) -> GpsVelocity:
    lin = msg.twist.twist.linear
    c = [float(v) for v in msg.twist.covariance]
    cov = (c[0], c[1], c[2], c[6], c[7], c[8], c[12], c[13], c[14])
    return GpsVelocity(_stamp_ns(msg.header), (float(lin.x), float(lin.y), float(lin.z)), cov)
