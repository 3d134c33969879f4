"""Shared helpers of the INS packages.

Vocabulary used across the project (also in field names):

- ``t_ns``: a time in integer nanoseconds (sample clock or ROS time), ``dt_s``: seconds.
- Frames: ``_b`` board/body frame ``imu_link`` (x forward, y left, z up, REP-103),
  ``_n`` navigation frame ``odom`` (ENU: x east, y north, z up).
- ``accel_b_m_s2``: specific force in the body frame (at rest and level ≈ (0, 0, +g)).
- ``rate_b_rad_s``: angular rate in the body frame.

The modules directly in this package are pure (no rclpy); ``ins_common.ros`` holds the thin
rclpy helpers that every node uses (parameter declaration from config, QoS, diagnostics and the
node runner).
"""

__all__ = ["config", "errors", "types"]
