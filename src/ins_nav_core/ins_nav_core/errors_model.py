"""Error-state covariance of the strapdown solution (pure; no rclpy).

The 15-element error state, true minus estimated, with the attitude error φ defined in the
navigation frame (C_nb,true = (I + [φ×])·C_nb,est):

    x = (δp_n [0:3], δv_n [3:6], φ_n [6:9], δb_a [9:12], δb_g [12:15])

    δṗ = δv
    δv̇ = −[f_n×]·φ − C_nb·δb_a + accelerometer noise
    φ̇  = −C_nb·δb_g + gyro noise
    δḃ = random walk

This is the propagation a GPS-aided error-state Kalman filter and zero-velocity updates need;
:meth:`ErrorModel.update` is the generic measurement update (Joseph form) they will call. The
righting loop is not a Kalman filter, but while it is active it bounds the tilt: the model books
that by limiting the tilt variance to the loop's steady state (:meth:`ErrorModel.bound_tilt`).
Propagation is first order, over the time accumulated since the last call (the core calls it
every ``covariance_interval_s``, not every sample).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ins_nav_core.attitude import Mat3

__all__ = ["ErrorModel", "ErrorModelConfig"]

Array = NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class ErrorModelConfig:
    accel_noise_density: float = 0.006  # m/s²/√Hz  (ADXL210 ~500 µg/√Hz)
    gyro_noise_density: float = 0.0017  # rad/s/√Hz
    accel_bias_stddev_m_s2: float = 0.03  # after initialisation (≈ ½ ADC step)
    gyro_bias_stddev_rad_s: float = 0.0016  # after initialisation (≈ ½ ADC step, ENC03)
    accel_bias_walk: float = 1e-4  # m/s²/√s
    gyro_bias_walk: float = 1e-4  # rad/s/√s
    init_tilt_stddev_rad: float = math.radians(1.0)
    init_heading_stddev_rad: float = math.radians(5.0)
    init_pos_stddev_m: float = 0.01
    init_vel_stddev_m_s: float = 0.01


class ErrorModel:
    def __init__(self, config: ErrorModelConfig) -> None:
        self.config = config
        self.P: Array = np.zeros((15, 15))
        self.reset()

    def reset(self) -> None:
        c = self.config
        d = np.concatenate([
            np.full(3, c.init_pos_stddev_m ** 2),
            np.full(3, c.init_vel_stddev_m_s ** 2),
            [c.init_tilt_stddev_rad ** 2, c.init_tilt_stddev_rad ** 2,
             c.init_heading_stddev_rad ** 2],
            np.full(3, c.accel_bias_stddev_m_s2 ** 2),
            np.full(3, c.gyro_bias_stddev_rad_s ** 2),
        ])
        self.P = np.diag(d)

    def propagate(self, c_nb: Mat3, f_n: tuple[float, float, float], dt: float) -> None:
        if dt <= 0.0:
            return
        cfg = self.config
        C = np.array(c_nb, dtype=np.float64).reshape(3, 3)
        fx, fy, fz = f_n
        F = np.zeros((15, 15))
        F[0:3, 3:6] = np.eye(3)
        F[3:6, 6:9] = -np.array([[0.0, -fz, fy], [fz, 0.0, -fx], [-fy, fx, 0.0]])
        F[3:6, 9:12] = -C
        F[6:9, 12:15] = -C
        Phi = np.eye(15) + F * dt + 0.5 * (F @ F) * dt * dt
        q = np.concatenate([
            np.zeros(3),
            np.full(3, cfg.accel_noise_density ** 2),
            np.full(3, cfg.gyro_noise_density ** 2),
            np.full(3, cfg.accel_bias_walk ** 2),
            np.full(3, cfg.gyro_bias_walk ** 2),
        ]) * dt
        P = Phi @ self.P @ Phi.T
        P[np.diag_indices(15)] += q
        self.P = 0.5 * (P + P.T)

    def update(self, H: Array, residual: Array, R: Array) -> Array:
        """Kalman update of the covariance; returns the error-state correction K·residual."""
        P = self.P
        S = H @ P @ H.T + R
        K = np.linalg.solve(S, H @ P).T
        I_KH = np.eye(15) - K @ H
        self.P = I_KH @ P @ I_KH.T + K @ R @ K.T
        return np.asarray(K @ residual, dtype=np.float64)

    def bound_tilt(self, variance_rad2: float) -> None:
        """Righting bounds the tilt: scale the tilt rows/columns so their variance ≤ the bound.

        D·P·D with D diagonal keeps P symmetric positive semi-definite.
        """
        for i in (6, 7):
            v = self.P[i, i]
            if v > variance_rad2:
                s = math.sqrt(variance_rad2 / v)
                self.P[i, :] *= s
                self.P[:, i] *= s

    def pose_covariance(self) -> list[float]:
        """6×6 row-major (x, y, z, rot x, rot y, rot z) in ``odom``."""
        out = np.zeros((6, 6))
        out[0:3, 0:3] = self.P[0:3, 0:3]
        out[0:3, 3:6] = self.P[0:3, 6:9]
        out[3:6, 0:3] = self.P[6:9, 0:3]
        out[3:6, 3:6] = self.P[6:9, 6:9]
        return [float(v) for v in out.ravel()]

    def twist_covariance(self, c_nb: Mat3, rate_var: float) -> list[float]:
        """6×6 of (v_b, ω_b) in ``base_link``: v_b = C_nbᵀ·v_n."""
        C = np.array(c_nb, dtype=np.float64).reshape(3, 3)
        out = np.zeros((6, 6))
        out[0:3, 0:3] = C.T @ self.P[3:6, 3:6] @ C
        out[3:6, 3:6] = np.eye(3) * rate_var + C.T @ self.P[12:15, 12:15] @ C
        return [float(v) for v in out.ravel()]

    def attitude_covariance(self) -> list[float]:
        return [float(v) for v in self.P[6:9, 6:9].ravel()]
