"""The navigation step, once: steps 2–7 of :mod:`ins_nav_core.core` for one IMU sample (pure).

:func:`nav_step` composes the single copies of the maths — compensation and zero offsets,
the righting loop (:func:`ins_nav_core.righting.correction`), the attitude update with the
mid-interval rate (:mod:`ins_nav_core.mechanisation`), the transformation of the specific force
to ENU with gravity removed and the trapezoidal integration, and the decimated covariance
propagation (:mod:`ins_nav_core.errors_model`) — on a :data:`ins_nav_core.state.NAV_STATE`
record. :func:`navigate_block` runs it over consecutive samples, compiled with numba, and stops
*before* any sample that needs a decision of the Python pipeline (a non-finite value, a
duplicate stamp, a backward jump, a gap above ``gap_threshold_s``); it returns the index of the
first sample it did not process. :class:`ins_nav_core.core.NavCore` calls it for every
navigating sample, one or many at a time: there is no second implementation. With
``NUMBA_DISABLE_JIT=1`` the same functions run as plain Python (``tests/nav`` checks both give
the same numbers).

Equations per sample (dt from the stamps; f, ω measured; k the temperature correction; b the
zero offsets; r the righting correction)::

    f_b = f − b_a − k_a            ω = ω_m − b_g − k_g + r(f_b, ω, C_nb)
    attitude ← step(½(ω + ω_prev), dt)
    a_n = C_nb·f_b − (0, 0, g)
    v ← v + ½(a_prev + a_n)·dt     p ← p + ½(v_prev + v)·dt

Compilation: ``@njit(cache=True)``; the first call in a fresh install compiles (a few seconds)
and writes the cache next to this module (or under ``NUMBA_CACHE_DIR``); later processes load
it. :func:`warm_up` does that at node start.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import njit
from numba.extending import register_jitable

from ins_nav_core.errors_model import (
    N_ERR,
    kalman_update,
    propagate,
    publish_covariance,
)
from ins_nav_core.mechanisation import (
    attitude_euler,
    attitude_quat,
    euler_step,
    quaternion_step,
    set_attitude_matrix,
)
from ins_nav_core.righting import correction
from ins_nav_core.state import N_COVARIANCE, N_SOLUTION, new_config, new_state

__all__ = [
    "apply_correction", "filter_update", "nav_step", "navigate_block", "propagate_now",
    "rotate_heading", "warm_up",
]


@register_jitable
def _propagate_span(s: Any, cfg: Any, P: Any, fnx: float, fny: float, fnz: float) -> None:
    """Propagate P over the time accumulated since the last propagation (with the mean specific
    force of that time; ``f_n`` is used only for a zero-length span), with the righting
    loop's share of it: its gain averaged over the span, and the noise it feeds into the tilt —
    the accelerometer noise through the loop (kp²·(N_a/g)²) and the accelerations it took for
    gravity (righting._track_disturbance: a disturbance d² held for ~1/kp is 2·kp·d²)."""
    span = s["cov_dt_s"]
    fdt, wdt = s["cov_fdt_enu"], s["cov_wdt_b"]
    wx = wy = wz = 0.0
    if span > 0.0:  # the mean specific force over the span: a single sample's noise would
        fnx, fny, fnz = fdt[0] / span, fdt[1] / span, fdt[2] / span  # feign observability
        wx, wy, wz = wdt[0] / span, wdt[1] / span, wdt[2] / span
    fdt[0], fdt[1], fdt[2] = 0.0, 0.0, 0.0
    wdt[0], wdt[1], wdt[2] = 0.0, 0.0, 0.0
    kp = cfg["c_reg_phi"]
    g = cfg["gravity_m_s2"]
    share = min(1.0, s["righting_active_s"] / span) if span > 0.0 and g > 0.0 else 0.0
    sig = cfg["accel_noise_density"] / g if g > 0.0 else 0.0
    loop_var = share * (kp * kp * sig * sig + 2.0 * kp * s["righting_disturbance_rad2"])
    propagate(P, s["c_nb"], fnx, fny, fnz, span, cfg, kp * share, loop_var, wx, wy, wz)
    s["cov_dt_s"] = 0.0
    s["righting_active_s"] = 0.0
    s["tilt_var_rad2"] = max(P[6, 6], P[7, 7])


@register_jitable
def _covariance(s: Any, cfg: Any, P: Any, fnx: float, fny: float, fnz: float,
                dt: float) -> None:
    """Propagate P over the accumulated time and refresh the published covariances."""
    c = s["c_nb"]
    _propagate_span(s, cfg, P, fnx, fny, fnz)
    bw = 0.5 / dt if dt > 0 else 150.0  # Nyquist bandwidth of the samples
    rate_var = cfg["gyro_noise_density"] ** 2 * bw + cfg["gyro_bias_stddev_rad_s"] ** 2
    accel_var = cfg["accel_noise_density"] ** 2 * bw + cfg["accel_bias_stddev_m_s2"] ** 2
    publish_covariance(s["cov"], P, c, rate_var, accel_var)
    s["has_cov"] = 1.0


@register_jitable
def nav_step(s: Any, cfg: Any, P: Any, t: int, ax: float, ay: float, az: float,
             wx: float, wy: float, wz: float, sol: Any, cov: Any) -> None:
    """Navigate one sample (stamp ``t`` after ``s['t_prev_ns']``); writes the solution row
    ``sol`` (SOLUTION layout) and ``cov`` (COVARIANCE layout)."""
    t_prev = s["t_prev_ns"]
    s["t_prev_ns"] = t
    dt = (t - t_prev) * 1e-9
    # 2.+3. compensation (relative to T_ref) and zero offsets
    k = s["comp"]
    use_k = (s["comp_on"] != 0.0 and s["has_temp"] != 0
             and abs(t - s["t_temp_ns"]) * 1e-9 <= cfg["temperature_timeout_s"])
    ab, gb = s["accel_bias_m_s2"], s["gyro_bias_rad_s"]
    if use_k:
        fx, fy, fz = ax - ab[0] - k[0], ay - ab[1] - k[1], az - ab[2] - k[2]
        wx, wy, wz = wx - gb[0] - k[3], wy - gb[1] - k[4], wz - gb[2] - k[5]
    else:
        fx, fy, fz = ax - ab[0] - 0.0, ay - ab[1] - 0.0, az - ab[2] - 0.0
        wx, wy, wz = wx - gb[0] - 0.0, wy - gb[1] - 0.0, wz - gb[2] - 0.0
    gs = s["gyro_scale"]  # the filter's scale-factor estimate (0 without aiding)
    wx, wy, wz = wx / (1.0 + gs[0]), wy / (1.0 + gs[1]), wz / (1.0 + gs[2])
    wdt = s["cov_wdt_b"]
    wdt[0] += wx * dt
    wdt[1] += wy * dt
    wdt[2] += wz * dt
    # 4. righting
    cx, cy, cz = correction(s, cfg, fx, fy, fz, wx, wy, wz, dt)
    if s["righting_active"] != 0.0:
        s["righting_active_s"] += dt
    rb = s["righting_bias_rad_s"]
    rx, ry, rz = wx - rb[0], wy - rb[1], wz - rb[2]  # bias-corrected, without the pull
    wx, wy, wz = wx + cx, wy + cy, wz + cz
    # 5. attitude with the mid-interval rate
    wp = s["rate_prev_b_rad_s"]
    mx, my, mz = 0.5 * (wx + wp[0]), 0.5 * (wy + wp[1]), 0.5 * (wz + wp[2])
    quat_mode = cfg["quaternion"] != 0.0
    psi0 = cfg["psi0_rad"]
    if quat_mode:
        quaternion_step(s, mx, my, mz, dt)
    else:
        euler_step(s, cfg["cos_singular_pitch"], psi0, mx, my, mz, dt)
    wp[0], wp[1], wp[2] = wx, wy, wz
    # 6. transformation, gravity, trapezoidal integration
    c = s["c_nb"]
    g = cfg["gravity_m_s2"]
    anx = c[0] * fx + c[1] * fy + c[2] * fz
    any_ = c[3] * fx + c[4] * fy + c[5] * fz
    anz = c[6] * fx + c[7] * fy + c[8] * fz - g
    h = 0.5 * dt
    v, p, a0 = s["vel_enu_m_s"], s["pos_enu_m"], s["accel_prev_enu_m_s2"]
    v0x, v0y, v0z = v[0], v[1], v[2]
    vx = v0x + (a0[0] + anx) * h
    vy = v0y + (a0[1] + any_) * h
    vz = v0z + (a0[2] + anz) * h
    v[0], v[1], v[2] = vx, vy, vz
    p[0] += (v0x + vx) * h
    p[1] += (v0y + vy) * h
    p[2] += (v0z + vz) * h
    a0[0], a0[1], a0[2] = anx, any_, anz
    # 7. covariance, decimated
    s["cov_dt_s"] += dt
    fdt = s["cov_fdt_enu"]
    fdt[0] += anx * dt
    fdt[1] += any_ * dt
    fdt[2] += (anz + g) * dt
    if s["has_cov"] == 0.0 or s["cov_dt_s"] >= cfg["covariance_interval_s"]:
        _covariance(s, cfg, P, anx, any_, anz + g, dt)
    # outputs (SOLUTION layout)
    sol[0], sol[1], sol[2] = p[0], p[1], p[2]
    sol[3], sol[4], sol[5] = vx, vy, vz
    sol[6] = c[0] * vx + c[3] * vy + c[6] * vz
    sol[7] = c[1] * vx + c[4] * vy + c[7] * vz
    sol[8] = c[2] * vx + c[5] * vy + c[8] * vz
    q0, q1, q2, q3 = attitude_quat(s, quat_mode, psi0)
    e0, e1, e2 = attitude_euler(s, quat_mode, psi0)
    sol[9], sol[10], sol[11], sol[12] = q0, q1, q2, q3
    sol[13], sol[14], sol[15] = e0, e1, e2
    sol[16], sol[17], sol[18] = rx, ry, rz
    sol[19], sol[20], sol[21] = fx, fy, fz
    cs = s["cov"]
    for j in range(N_COVARIANCE):
        cov[j] = cs[j]


@njit(cache=True)
def navigate_block(t_ns: Any, imu: Any, st: Any, cfg_a: Any, P: Any, out: Any, cov: Any,
                   valid: Any, start: int, end: int) -> int:
    """Navigate samples ``start``, ``start + 1``, … before ``end`` of the block (``imu`` (N, 6)
    = f, ω), setting ``valid`` of each; returns the index of the first sample not processed
    (``end`` when all were; otherwise that sample is an event for the Python pipeline)."""
    s = st[0]
    cfg = cfg_a[0]
    n = min(end, t_ns.shape[0])
    gap = cfg["gap_threshold_s"]
    amax = cfg["plausible_accel_m_s2"]
    wmax = cfg["plausible_rate_rad_s"]
    i = start
    while i < n:
        t = t_ns[i]
        ax, ay, az = imu[i, 0], imu[i, 1], imu[i, 2]
        wx, wy, wz = imu[i, 3], imu[i, 4], imu[i, 5]
        if not (math.isfinite(ax) and math.isfinite(ay) and math.isfinite(az)
                and math.isfinite(wx) and math.isfinite(wy) and math.isfinite(wz)):
            return i
        if (abs(ax) > amax or abs(ay) > amax or abs(az) > amax
                or abs(wx) > wmax or abs(wy) > wmax or abs(wz) > wmax):
            return i  # outside what the sensors can measure: the Python side rejects it
        t_prev = s["t_prev_ns"]
        if t <= t_prev or (t - t_prev) * 1e-9 > gap:
            return i
        nav_step(s, cfg, P, t, ax, ay, az, wx, wy, wz, out[i], cov[i])
        valid[i] = True
        i += 1
    return n


@njit(cache=True)
def propagate_now(st: Any, cfg_a: Any, P: Any) -> None:
    """Bring P up to the latest sample (before a measurement update): propagate over the time
    accumulated since the last decimated propagation, with the latest C_nb and f_n."""
    s = st[0]
    cfg = cfg_a[0]
    if s["cov_dt_s"] > 0.0:
        a = s["accel_prev_enu_m_s2"]
        _propagate_span(s, cfg, P, a[0], a[1], a[2] + cfg["gravity_m_s2"])


@njit(cache=True)
def apply_correction(st: Any, cfg_a: Any, dx: Any) -> None:
    """Feed back an error-state correction (true − estimated, :mod:`.errors_model`): position,
    velocity, attitude ((I + [φ×])·C_nb, re-orthonormalised through the quaternion) and the
    zero offsets (the filter's bias states are offsets of the sensors)."""
    s = st[0]
    cfg = cfg_a[0]
    p, v = s["pos_enu_m"], s["vel_enu_m_s"]
    for i in range(3):
        p[i] += dx[i]
        v[i] += dx[3 + i]
    px, py, pz = dx[6], dx[7], dx[8]
    c = s["c_nb"]
    m = (c[0] - pz * c[3] + py * c[6], c[1] - pz * c[4] + py * c[7],
         c[2] - pz * c[5] + py * c[8],
         c[3] + pz * c[0] - px * c[6], c[4] + pz * c[1] - px * c[7],
         c[5] + pz * c[2] - px * c[8],
         c[6] - py * c[0] + px * c[3], c[7] - py * c[1] + px * c[4],
         c[8] - py * c[2] + px * c[5])
    set_attitude_matrix(s, cfg["quaternion"] != 0.0, cfg["cos_singular_pitch"],
                        cfg["psi0_rad"], m)
    ab, gb, gs = s["accel_bias_m_s2"], s["gyro_bias_rad_s"], s["gyro_scale"]
    for i in range(3):
        ab[i] += dx[9 + i]
        gb[i] += dx[12 + i]
        gs[i] += dx[15 + i]


@njit(cache=True)
def filter_update(st: Any, cfg_a: Any, P: Any, H: Any, r: Any, R: Any, gate: float) -> float:
    """One measurement update, compiled: P brought to the latest sample, the normalised
    innovation squared rᵀS⁻¹r computed; if it is within ``gate`` (or ``gate`` ≤ 0: no gate)
    the Kalman update of P and the feedback of the correction into the state. Returns the NIS
    (negative when S is not positive definite or the correction is not finite; nothing
    applied then); the caller compares it with the gate to know whether it was applied."""
    propagate_now(st, cfg_a, P)
    m = H.shape[0]
    S = H @ P @ H.T + R
    for i in range(m):
        if not S[i, i] > 0.0:
            return -1.0
    nis = float(r @ np.linalg.solve(S, r))
    if not math.isfinite(nis) or nis < 0.0:
        return -1.0
    if gate > 0.0 and nis > gate:
        return nis
    Pc = P.copy()
    dx = kalman_update(P, H, r, R, int(cfg_a[0]["n_estimated"]))
    for i in range(dx.shape[0]):
        if not math.isfinite(dx[i]):
            P[:, :] = Pc
            return -1.0
    apply_correction(st, cfg_a, dx)
    return nis


@njit(cache=True)
def rotate_heading(st: Any, cfg_a: Any, delta: float) -> None:
    """Turn the solution about the vertical by ``delta`` (rad, counter-clockwise): attitude
    C_nb ← Rz(δ)·C_nb, velocity and the last acceleration ← Rz(δ)·(·)."""
    s = st[0]
    cfg = cfg_a[0]
    cd, sd = math.cos(delta), math.sin(delta)
    c = s["c_nb"]
    m = (cd * c[0] - sd * c[3], cd * c[1] - sd * c[4], cd * c[2] - sd * c[5],
         sd * c[0] + cd * c[3], sd * c[1] + cd * c[4], sd * c[2] + cd * c[5],
         c[6], c[7], c[8])
    set_attitude_matrix(s, cfg["quaternion"] != 0.0, cfg["cos_singular_pitch"],
                        cfg["psi0_rad"], m)
    v = s["vel_enu_m_s"]
    x, y = v[0], v[1]
    v[0], v[1] = cd * x - sd * y, sd * x + cd * y
    a = s["accel_prev_enu_m_s2"]
    x, y = a[0], a[1]
    a[0], a[1] = cd * x - sd * y, sd * x + cd * y


def warm_up() -> None:
    """Compile (or load from the cache) once, e.g. at node start, not on the first sample."""
    for mech in (0.0, 1.0):
        st = new_state()
        cfg = new_config()
        cfg[0]["quaternion"] = mech
        cfg[0]["gap_threshold_s"] = 1.0
        cfg[0]["plausible_accel_m_s2"] = 100.0
        cfg[0]["plausible_rate_rad_s"] = 10.0
        cfg[0]["covariance_interval_s"] = 0.05
        P = np.eye(N_ERR)
        navigate_block(np.array([1, 2], dtype=np.int64), np.zeros((2, 6)), st, cfg, P,
                       np.zeros((2, N_SOLUTION)), np.zeros((2, N_COVARIANCE)),
                       np.zeros(2, dtype=np.bool_), 0, 2)
        propagate_now(st, cfg, P)
        apply_correction(st, cfg, np.zeros(N_ERR))
        rotate_heading(st, cfg, 0.0)
        filter_update(st, cfg, P, np.eye(3, N_ERR), np.zeros(3), np.eye(3), 0.0)


def _check_cache() -> None:
    """numba's cache of these functions is keyed on this file only: drop it when any module
    compiled into them changed (:mod:`ins_nav_core.jit_cache`)."""
    from pathlib import Path

    from numba.core.dispatcher import Dispatcher

    from ins_nav_core import jit_cache

    jit_cache.invalidate_if_stale(
        [v for v in globals().values() if isinstance(v, Dispatcher)],
        jit_cache.jitted_sources(Path(__file__).parent))


_check_cache()
