"""Named state of the navigation: numpy structured dtypes shared by Python and the compiled loop.

One record of :data:`NAV_STATE` is the whole carried solution; the navigation step
(:mod:`ins_nav_core.step`) reads and writes it by field name, from Python and from numba alike
(numba compiles field access of a record to a fixed offset). :data:`NAV_CONFIG` holds the
configuration the step needs, :data:`SOLUTION` and :data:`COVARIANCE` name the columns of a
block of outputs (:class:`ins_nav_core.core.NavBlock`), which stay plain ``(N, 22)`` and
``(N, 83)`` float arrays for numpy work (``view_solution`` gives the named view).

Vocabulary (as in the package docstring): ``_b`` = ``imu_link`` axes (x forward, y left, z up),
``_enu``/``_n`` = the ``odom`` frame (x east, y north, z up); ``quat_nb`` is (w, x, y, z) and
rotates body vectors into ENU; ``c_nb`` is the same rotation as a row-major 3×3; angles in rad,
stamps in integer ns, SI units elsewhere.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "COVARIANCE", "NAV_CONFIG", "NAV_STATE", "SOLUTION", "new_config", "new_state",
    "view_covariance", "view_solution",
]

F8 = np.float64

#: The carried solution (one record).
NAV_STATE = np.dtype([
    ("pos_enu_m", F8, (3,)),
    ("vel_enu_m_s", F8, (3,)),
    ("accel_prev_enu_m_s2", F8, (3,)),  # a_n of the previous sample (trapezoidal rule)
    ("rate_prev_b_rad_s", F8, (3,)),  # corrected rate of the previous sample (mid-point rule)
    ("righting_bias_rad_s", F8, (3,)),  # the righting loop's rate-drift estimate b̂
    ("righting_holdoff_s", F8),
    ("righting_gated_s", F8),
    ("righting_active", F8),  # 1.0 while the loop pulls
    ("righting_error_rad", F8, (3,)),
    ("righting_error_lp_rad", F8, (3,)),  # the loop's error low-passed over 0.2/c_reg_phi
    ("righting_disturbance_rad2", F8),  # peak-held |low-passed error|², decaying at 2·c_reg_phi
    ("righting_active_s", F8),  # time the loop pulled since the last covariance propagation
    ("tilt_var_rad2", F8),  # the larger tilt variance of P (for the innovation gate)
    ("euler_rad", F8, (3,)),  # paper (α, β, γ) — the Euler mechanisation's state
    ("near_singularity", F8),
    ("singularity_events", np.int64),  # times the pitch came within singular_pitch_deg of ±90°
    ("quat_nb", F8, (4,)),  # the quaternion mechanisation's state
    ("c_nb", F8, (9,)),  # C_nb of the current attitude (either mechanisation)
    ("cov_dt_s", F8),  # time since the last covariance propagation
    ("cov_fdt_enu", F8, (3,)),  # ∫ f_n dt over that time (the propagation's mean f_n)
    ("cov_wdt_b", F8, (3,)),  # ∫ ω_b dt over that time (corrected rate)
    ("has_cov", F8),
    ("cov", F8, (83,)),  # the latest published covariances (COVARIANCE layout)
    ("accel_bias_m_s2", F8, (3,)),  # zero offsets subtracted (initialisation + filter)
    ("gyro_bias_rad_s", F8, (3,)),
    ("gyro_scale", F8, (3,)),  # relative scale-factor errors of the gyros (filter estimate)
    ("comp", F8, (6,)),  # temperature correction relative to T_ref (accel 3, gyro 3)
    ("comp_on", F8),  # compensation applies (a reference temperature was taken)
    ("righting_on", F8),
    ("righting_allowed", F8),  # 0.0: the motion gate of the aiding holds the loop off
    ("rest_f_b", F8, (3,)),  # mean specific force of the window the rest detector called rest
    ("t_prev_ns", np.int64),
    ("t_temp_ns", np.int64),  # stamp of the latest applied temperature
    ("has_temp", np.int64),
])

#: What the step needs to know (one record, built once per core).
NAV_CONFIG = np.dtype([
    ("gravity_m_s2", F8),
    ("c_reg_phi", F8),
    ("c_reg_omega", F8),
    ("righting_accel_gate_m_s2", F8),
    ("righting_rate_gate_rad_s", F8),
    ("righting_holdoff_s", F8),
    ("righting_max_bias_rad_s", F8),
    ("righting_innovation_rad", F8),  # > 0: righting_gate innovation (no rate gate)
    # > 0: the rest detector's permission holds only while the specific force stays this close
    # to the rest window's mean (the detector decides a step late)
    ("righting_rest_tol_m_s2", F8),
    ("n_estimated", F8),  # error states the filter corrects (the rest are considered only)
    ("gap_threshold_s", F8),
    ("plausible_accel_m_s2", F8),  # |f| per axis above this: not a measurement
    ("plausible_rate_rad_s", F8),
    ("temperature_timeout_s", F8),
    ("covariance_interval_s", F8),
    ("cos_singular_pitch", F8),
    ("psi0_rad", F8),
    ("quaternion", F8),  # 0: Euler mechanisation, 1: quaternion
    ("accel_noise_density", F8),
    ("gyro_noise_density", F8),
    ("accel_bias_stddev_m_s2", F8),
    ("gyro_bias_stddev_rad_s", F8),
    ("accel_bias_walk", F8),
    ("gyro_bias_walk", F8),
])

#: Columns of a block's solution rows (22 floats).
SOLUTION = np.dtype([
    ("pos_enu_m", F8, (3,)),
    ("vel_enu_m_s", F8, (3,)),
    ("vel_b_m_s", F8, (3,)),
    ("quat_nb", F8, (4,)),  # (w, x, y, z)
    ("euler_rad", F8, (3,)),  # paper bank α, pitch β, heading γ
    ("rate_b_rad_s", F8, (3,)),  # bias-corrected rate
    ("accel_b_m_s2", F8, (3,)),  # compensated specific force
])

#: Columns of a block's covariance rows (83 floats).
COVARIANCE = np.dtype([
    ("pose", F8, (36,)),  # 6×6 (x, y, z, rot x, rot y, rot z) in odom
    ("twist", F8, (36,)),  # 6×6 (v_b, ω_b) in base_link
    ("attitude", F8, (9,)),  # 3×3 of the attitude error
    ("rate_var", F8),
    ("accel_var", F8),
])

N_SOLUTION = SOLUTION.itemsize // 8
N_COVARIANCE = COVARIANCE.itemsize // 8


def new_state() -> NDArray[np.void]:
    """A one-record state array (pass it whole; the step takes record 0)."""
    st = np.zeros(1, dtype=NAV_STATE)
    st[0]["quat_nb"][0] = 1.0
    st[0]["c_nb"][[0, 4, 8]] = 1.0
    st[0]["righting_allowed"] = 1.0
    return st


def new_config() -> NDArray[np.void]:
    return np.zeros(1, dtype=NAV_CONFIG)


def view_solution(out: NDArray[np.float64]) -> NDArray[np.void]:
    """Named view (N,) of solution rows (N, 22) (no copy)."""
    return np.ascontiguousarray(out).view(SOLUTION)[:, 0]


def view_covariance(cov: NDArray[np.float64]) -> NDArray[np.void]:
    """Named view (N,) of covariance rows (N, 83) (no copy)."""
    return np.ascontiguousarray(cov).view(COVARIANCE)[:, 0]
