"""The CDR encoders of ``daq_node``'s streams (pure; no rclpy).

``daq_node`` publishes ``imu/data_raw`` and ``imu/temperature`` (and ``sim/truth``) as
serialised messages written a block at a time by :class:`ins_common.cdr.Encoder`: the constant
fields (frame ids, covariances, ``orientation_covariance[0] = -1``) are in each encoder's
template; per block only the stamps and the values change. The bytes equal rclpy's
serialisation of the same messages (``tests/daq/test_cdr.py``).
"""

from __future__ import annotations

import numpy as np

from ins_common.cdr import Encoder, imu_layout, odometry_layout, temperature_layout

__all__ = ["imu_encoder", "temperature_encoder", "truth_encoder"]


def _diag3(value: float) -> np.ndarray:
    return np.diag([value] * 3).reshape(9)


def imu_encoder(frame_id: str, accel_var: float, rate_var: float) -> Encoder:
    """``imu/data_raw``: no orientation (identity quaternion, ``orientation_covariance[0] =
    -1``), diagonal covariances; per message ``linear_acceleration`` and ``angular_velocity``."""
    orientation_cov = np.zeros(9)
    orientation_cov[0] = -1.0
    return Encoder(imu_layout(frame_id), {
        "orientation": [0.0, 0.0, 0.0, 1.0], "orientation_covariance": orientation_cov,
        "linear_acceleration_covariance": _diag3(accel_var),
        "angular_velocity_covariance": _diag3(rate_var)})


def temperature_encoder(frame_id: str, variance: float) -> Encoder:
    """``imu/temperature``: per message ``temperature``, constant ``variance``."""
    return Encoder(temperature_layout(frame_id), {"variance": variance})


def truth_encoder() -> Encoder:
    """``sim/truth`` (Odometry ``odom`` → ``base_link``, covariances zero: truth is exact): per
    message ``position``, ``orientation`` (x, y, z, w), ``linear`` and ``angular`` (body)."""
    return Encoder(odometry_layout("odom", "base_link"), {"orientation": [0.0, 0.0, 0.0, 1.0]})
