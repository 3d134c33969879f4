"""Error-state covariance of the strapdown solution (pure; no rclpy).

The 18-element error state, true minus estimated, with the attitude error φ defined in the
navigation frame (C_nb,true = (I + [φ×])·C_nb,est):

    x = (δp_n [0:3], δv_n [3:6], φ_n [6:9], δb_a [9:12], δb_g [12:15], δs_g [15:18])

    δṗ = δv
    δv̇ = −[f_n×]·φ − C_nb·δb_a + accelerometer noise
    φ̇  = −C_nb·(δb_g + diag(ω_b)·δs_g) + gyro noise
    δḃ = random walk,  δṡ = 0

δs_g are the gyros' relative scale-factor errors (ω_meas = (1 + s)·ω + b): on a turntable or a
board that gyrates they, not the offsets, are what tilts and turns the solution (ENC03 ±5 %), so
a covariance without them is overconfident exactly there; with GPS they become observable.

This is the propagation a GPS-aided error-state Kalman filter and zero-velocity updates need;
:meth:`ErrorModel.update` is the generic measurement update (Joseph form) they will call. The
righting loop is not a Kalman filter, but it is a fixed-gain feedback on the tilt: while it pulls,
its effect on the error state is part of the dynamics (:func:`propagate`, ``loop_gain``), so the
covariance shrinks only the tilt the accelerometers can see, and grows with the accelerations
the loop's gates let through (``loop_var``); there is no cap on the variance.
Propagation is second order in Φ (Φ = I + F·dt + ½F²dt²), over the time accumulated since the
last call (the core calls it every ``covariance_interval_s``, not every sample).

The functions (:func:`propagate`, :func:`publish_covariance`,
:func:`kalman_update`) are written once with explicit loops and compiled into the navigation
loop (``register_jitable``); :class:`ErrorModel` holds ``P`` and calls them from Python.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numba.extending import register_jitable
from numpy.typing import NDArray

__all__ = [
    "N_ERR", "ErrorModel", "ErrorModelConfig", "kalman_update", "propagate",
    "publish_covariance",
]

Array = NDArray[np.float64]

N_ERR = 18  #: size of the error state


@dataclass(frozen=True, slots=True)
class ErrorModelConfig:
    accel_noise_density: float = 0.006  # m/s²/√Hz  (ADXL210 ~500 µg/√Hz)
    gyro_noise_density: float = 0.0017  # rad/s/√Hz
    accel_bias_stddev_m_s2: float = 0.03  # after initialisation (≈ ½ ADC step)
    gyro_bias_stddev_rad_s: float = 0.0016  # after initialisation (≈ ½ ADC step, ENC03)
    accel_bias_walk: float = 1e-4  # m/s²/√s
    gyro_bias_walk: float = 1e-4  # rad/s/√s
    init_tilt_stddev_rad: float = math.radians(1.0)
    # Error of factory_accel_bias_m_s2 (level_from_gravity: the tilt it leaves, × g), m/s²
    factory_accel_bias_stddev_m_s2: float = 0.2
    init_heading_stddev_rad: float = math.radians(5.0)
    init_pos_stddev_m: float = 0.01
    init_vel_stddev_m_s: float = 0.01
    gyro_scale_stddev: float = 0.05  # relative scale-factor error of the gyros (ENC03 ±5 %)


@register_jitable
def _matmul(a: Any, b: Any, out: Any) -> None:
    n, m, k_n = a.shape[0], b.shape[1], a.shape[1]
    for i in range(n):
        for j in range(m):
            acc = 0.0
            for k in range(k_n):
                acc += a[i, k] * b[k, j]
            out[i, j] = acc


@register_jitable
def propagate(P: Any, c: Any, fnx: float, fny: float, fnz: float, dt: float,
              cfg: Any, loop_gain: float = 0.0, loop_var: float = 0.0, wx: float = 0.0,
              wy: float = 0.0, wz: float = 0.0) -> None:
    """``P ← Φ·P·Φᵀ + Q·dt`` in place (``c`` = C_nb row-major, ``f_n`` the specific force in
    ENU, ``ω`` the corrected body rate, ``cfg`` a NAV_CONFIG record for the noise figures).

    ``loop_gain`` > 0: the righting loop pulled (gain c_reg_phi, averaged over ``dt``). It drives
    the tilt toward the offset-corrected accelerometers' vertical, so the tilt error φ_e, φ_n
    decays toward the tilt that the horizontal specific-force error −[f_n×]·φ − C_nb·δb_a
    stands for (u_e = −δf_n/g, u_n = δf_e/g): φ̇_h += −loop_gain·u. A tilt that the
    accelerometer offsets explain (a tilted board initialised as level) is therefore not
    reduced. ``loop_var`` (rad²/s) is the noise the loop feeds in: the accelerometer noise and
    the accelerations it mistook for gravity.
    """
    if dt <= 0.0:
        return
    n = N_ERR
    F = np.zeros((n, n))
    w = (wx, wy, wz)
    for i in range(3):
        F[i, 3 + i] = 1.0
        for j in range(3):
            F[3 + i, 9 + j] = -c[3 * i + j]
            F[6 + i, 12 + j] = -c[3 * i + j]
            F[6 + i, 15 + j] = -c[3 * i + j] * w[j]
    F[3, 7], F[3, 8] = fnz, -fny  # −[f_n×]
    F[4, 6], F[4, 8] = -fnz, fnx
    F[5, 6], F[5, 7] = fny, -fnx
    if loop_gain > 0.0:
        k = loop_gain / cfg["gravity_m_s2"]
        for j in range(6, 12):
            F[6, j] += k * F[4, j]
            F[7, j] -= k * F[3, j]
    FF = np.empty((n, n))
    _matmul(F, F, FF)
    Phi = np.empty((n, n))
    for i in range(n):
        for j in range(n):
            Phi[i, j] = (1.0 if i == j else 0.0) + F[i, j] * dt + 0.5 * FF[i, j] * dt * dt
    T = np.empty((n, n))
    _matmul(Phi, P, T)
    Q = np.empty((n, n))
    PhiT = Phi.T.copy()
    _matmul(T, PhiT, Q)
    an2, gn2 = cfg["accel_noise_density"] ** 2, cfg["gyro_noise_density"] ** 2
    aw2, gw2 = cfg["accel_bias_walk"] ** 2, cfg["gyro_bias_walk"] ** 2
    for i in range(3):
        Q[3 + i, 3 + i] += an2 * dt
        Q[6 + i, 6 + i] += gn2 * dt
        Q[9 + i, 9 + i] += aw2 * dt
        Q[12 + i, 12 + i] += gw2 * dt
    Q[6, 6] += loop_var * dt
    Q[7, 7] += loop_var * dt
    for i in range(n):
        for j in range(n):
            P[i, j] = 0.5 * (Q[i, j] + Q[j, i])


@register_jitable
def publish_covariance(out: Any, P: Any, c: Any, rate_var: float, accel_var: float) -> None:
    """The published covariances (``ins_nav_core.state.COVARIANCE`` layout, 83 floats) from P:
    pose 6×6 (position, attitude) in odom; twist 6×6 in base_link: Cᵀ·P_vv·C and
    rate_var·I + Cᵀ·P_bgbg·C; attitude 3×3; rate and acceleration variance."""
    idx = (0, 1, 2, 6, 7, 8)
    for i in range(6):
        for j in range(6):
            out[6 * i + j] = P[idx[i], idx[j]]
    o = 36
    for i in range(36):
        out[o + i] = 0.0
    for blk in range(2):
        base = 3 if blk == 0 else 12
        for i in range(3):
            for j in range(3):
                acc = 0.0
                for k in range(3):
                    t = 0.0
                    for m in range(3):
                        t += P[base + k, base + m] * c[3 * m + j]
                    acc += c[3 * k + i] * t
                if blk == 1 and i == j:
                    acc += rate_var
                out[o + 6 * (3 * blk + i) + 3 * blk + j] = acc
    for i in range(3):
        for j in range(3):
            out[72 + 3 * i + j] = P[6 + i, 6 + j]
    out[81] = rate_var
    out[82] = accel_var


@register_jitable
def kalman_update(P: Any, H: Any, r: Any, R: Any, n_estimated: int = N_ERR) -> Any:
    """Kalman update of ``P`` in place (Joseph form); returns the error-state correction K·r.

    States from ``n_estimated`` on are *considered* (Schmidt-Kalman): their gain is zero, so
    they are never corrected, but their uncertainty still widens the others' (the Joseph form
    holds for any gain). The gyro scale factors are considered without GPS: a zero-velocity
    update or the non-holonomic constraint cannot tell them from an attitude error.

    ``H`` (m, N_ERR), ``r`` (m,) the residual z − h(x̂), ``R`` (m, m) the measurement covariance.
    """
    m = H.shape[0]
    n = P.shape[0]
    PHt = np.empty((n, m))
    _matmul(P, H.T.copy(), PHt)
    S = np.empty((m, m))
    _matmul(H, PHt, S)
    for i in range(m):
        for j in range(m):
            S[i, j] += R[i, j]
    K = np.linalg.solve(S, PHt.T.copy()).T.copy()  # (n, m)
    for i in range(n_estimated, n):  # consider states (Schmidt): kept in P, never corrected
        for j in range(m):
            K[i, j] = 0.0
    A = np.empty((n, n))
    _matmul(K, H, A)
    for i in range(n):
        for j in range(n):
            A[i, j] = (1.0 if i == j else 0.0) - A[i, j]
    T = np.empty((n, n))
    _matmul(A, P, T)
    P1 = np.empty((n, n))
    _matmul(T, A.T.copy(), P1)
    KR = np.empty((n, m))
    _matmul(K, R, KR)
    KRK = np.empty((n, n))
    _matmul(KR, K.T.copy(), KRK)
    for i in range(n):
        for j in range(n):
            P[i, j] = 0.5 * (P1[i, j] + KRK[i, j] + P1[j, i] + KRK[j, i])
    dx = np.zeros(n)
    for i in range(n):
        acc = 0.0
        for j in range(m):
            acc += K[i, j] * r[j]
        dx[i] = acc
    return dx


class ErrorModel:
    """The N_ERR × N_ERR error covariance ``P`` and its initial value."""

    def __init__(self, config: ErrorModelConfig) -> None:
        self.config = config
        self.P: Array = np.zeros((N_ERR, N_ERR))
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
            np.full(3, c.gyro_scale_stddev ** 2),
        ])
        self.P[:] = np.diag(d)  # in place: the compiled loop holds this array

    def seed_tilt(self, c_nb: Array, gravity_m_s2: float, variance_rad2: float) -> None:
        """At initialisation the tilt and the accelerometer offsets are one unknown: at rest
        only their sum is measured (assume_level puts all of it in the offsets,
        level_from_gravity all of it in the tilt). Replace the tilt block by ``variance_rad2``
        per horizontal axis, fully correlated with the offsets so that the specific force they
        explain together, −[f_n×]·φ − C_nb·δb_a, is exact at rest (f_n = g·up)."""
        c = np.asarray(c_nb, dtype=np.float64).reshape(3, 3)
        g = gravity_m_s2
        J = np.zeros((N_ERR, 2))
        J[6, 0] = J[7, 1] = 1.0
        J[9:12, 0] = -c.T @ np.array([0.0, g, 0.0])  # δb_a = −C_nbᵀ·[f_n×]·φ
        J[9:12, 1] = -c.T @ np.array([-g, 0.0, 0.0])
        P = self.P
        P[6:8, :] = 0.0
        P[:, 6:8] = 0.0
        P += variance_rad2 * (J @ J.T)

    def update(self, H: Array, residual: Array, R: Array) -> Array:
        """Kalman update of the covariance; returns the error-state correction K·residual."""
        return np.asarray(kalman_update(self.P, np.ascontiguousarray(H, dtype=np.float64),
                                        np.ascontiguousarray(residual, dtype=np.float64),
                                        np.ascontiguousarray(R, dtype=np.float64)))
