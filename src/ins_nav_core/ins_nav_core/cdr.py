"""The navigation's messages as CDR for whole blocks (pure; no rclpy).

The layouts, decoders and the batch encoder are :mod:`ins_common.cdr` (one module for the
project; re-exported here under the names the node and ``ins replay`` use). :class:`Encoder`
maps a block of solutions (the named fields of :mod:`ins_nav_core.state`) onto the
``ins/odom``, ``imu/data`` and ``ins/attitude`` layouts. ``tests/nav/test_cdr.py`` checks the
bytes against rclpy's serialisation of ``strapdown_node.to_odometry``, ``to_imu`` and
``to_attitude``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ins_common.cdr import (
    DecodedImu,
    DecodedTemperature,
    decode_imu,
    decode_imu_any,
    decode_temperature,
    decode_temperature_any,
    imu_layout,
    odometry_layout,
    padding_mask,
    vector3_stamped_layout,
)
from ins_common.cdr import Encoder as _Encoder
from ins_nav_core.state import view_covariance, view_solution

__all__ = [
    "DecodedImu", "DecodedTemperature", "Encoder", "decode_imu", "decode_imu_any",
    "decode_temperature", "decode_temperature_any", "padding_mask",
]

Float = NDArray[np.float64]
Int = NDArray[np.int64]


def _xyzw(q_wxyz: Float) -> Float:
    """ROS quaternions are (x, y, z, w); the solution's are (w, x, y, z)."""
    return q_wxyz[:, [1, 2, 3, 0]]


def _diag3(v: Float) -> Float:
    """Row-major 3 x 3 covariances with ``v`` on the diagonal."""
    c = np.zeros((len(v), 9))
    c[:, 0] = c[:, 4] = c[:, 8] = v
    return c


class Encoder:
    """CDR bytes of ``ins/odom``, ``imu/data`` and ``ins/attitude`` for a block of solutions.

    Inputs are rows of :class:`ins_nav_core.core.NavBlock` (``out`` and ``cov``) with their
    stamps; the messages are those of ``strapdown_node.to_odometry``, ``to_imu`` and
    ``to_attitude``.
    """

    def __init__(self, odom_frame: str = "odom", base_frame: str = "base_link") -> None:
        self._odom = _Encoder(odometry_layout(odom_frame, base_frame))
        self._att = _Encoder(vector3_stamped_layout(odom_frame))
        self._imu: dict[str, _Encoder] = {}

    def odometry(self, t_ns: Int, out: Float, cov: Float) -> list[bytes]:
        sol, cv = view_solution(out), view_covariance(cov)
        return self._odom.encode(t_ns, {
            "position": sol["pos_enu_m"], "orientation": _xyzw(sol["quat_nb"]),
            "pose_covariance": cv["pose"], "linear": sol["vel_b_m_s"],
            "angular": sol["rate_b_rad_s"], "twist_covariance": cv["twist"]})

    def imu(self, t_ns: Int, out: Float, cov: Float, frame_id: str) -> list[bytes]:
        enc = self._imu.get(frame_id)
        if enc is None:
            enc = self._imu[frame_id] = _Encoder(imu_layout(frame_id))
        sol, cv = view_solution(out), view_covariance(cov)
        return enc.encode(t_ns, {
            "orientation": _xyzw(sol["quat_nb"]), "orientation_covariance": cv["attitude"],
            "angular_velocity": sol["rate_b_rad_s"],
            "angular_velocity_covariance": _diag3(cv["rate_var"]),
            "linear_acceleration": sol["accel_b_m_s2"],
            "linear_acceleration_covariance": _diag3(cv["accel_var"])})

    def attitude(self, t_ns: Int, out: Float) -> list[bytes]:
        return self._att.encode(t_ns, {"vector": view_solution(out)["euler_rad"]})
