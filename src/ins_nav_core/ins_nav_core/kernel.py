"""Compiled inner loop of the navigation core: a block of samples per call (pure; no rclpy).

:func:`navigate_block` runs steps 2–7 of :mod:`ins_nav_core.core` (compensation, zero offsets,
righting, attitude update with the mid-interval rate, transformation and trapezoidal
integration, decimated covariance propagation) for consecutive IMU samples while the core is
navigating, with exactly the reference maths of :class:`~ins_nav_core.core.NavCore` (the
attitude functions are those of :mod:`ins_nav_core.attitude`, compiled; the mechanisation
step, the righting loop and the error model are the same equations as
:mod:`ins_nav_core.mechanisation`, :mod:`ins_nav_core.righting` and
:mod:`ins_nav_core.errors_model`, written for arrays; ``tests/nav/test_kernel.py`` checks the
two paths agree to 1e-9).

It stops *before* any sample that needs the reference path's decisions (a non-finite value, a
duplicate stamp, a backward jump, a gap above ``gap_threshold_s``) and returns how many samples
it processed; :class:`NavCore` handles that sample in Python and continues.

Arrays (float64 unless said; the indices are the ``S_*``, ``I_*``, ``C_*`` constants below):

- ``st``: the solution carried from call to call (position, velocity, last a_n and ω, the
  righting loop, the attitude and ``C_nb``, the covariance timer);
- ``ints`` (int64): last IMU stamp, last temperature stamp, whether there is one;
- ``inp``: the inputs owned by the Python side (zero offsets, the temperature correction,
  whether compensation applies, righting on/off);
- ``cfg``: the configuration; ``P``: the 15×15 error covariance (updated in place);
- outputs per sample: ``out`` (N, 22) = p_n 3, v_n 3, v_b 3, q_nb (w, x, y, z) 4, paper Euler
  angles 3, bias-corrected rate 3, compensated specific force 3; ``cov`` (N, 83) = pose 6×6,
  twist 6×6, attitude 3×3, rate variance, acceleration variance.

Compilation: numba ``@njit(cache=True)``; the first call in a fresh install compiles (a few
seconds) and writes the cache next to this module (or under ``NUMBA_CACHE_DIR``); later
processes load it.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import njit
from numpy.typing import NDArray

from ins_nav_core import attitude as _att

__all__ = ["N_COV", "N_OUT", "N_STATE", "navigate_block", "warm_up"]

# --- st: carried state
S_P, S_V, S_APREV, S_WPREV = 0, 3, 6, 9
S_RBIAS, S_HOLDOFF, S_GATED, S_ACTIVE, S_ERR = 12, 15, 16, 17, 18
S_EUL, S_NEARSING, S_QUAT, S_C = 21, 24, 25, 29
S_COVDT, S_HASCOV = 38, 39
S_COV = 40  # the latest covariance row (83)
N_STATE = S_COV + 83
# --- ints
I_TPREV, I_TTEMP, I_HASTEMP = 0, 1, 2
# --- inp
I_ABIAS, I_GBIAS, I_COMP, I_COMPON, I_RIGHTING = 0, 3, 6, 12, 13
N_INP = 14
# --- cfg
(C_G, C_KP, C_KI, C_AGATE, C_RGATE, C_HOLD, C_MAXB, C_GAP, C_TTIMEOUT, C_COVINT, C_COSLIM,
 C_PSI0, C_MECH, C_AND, C_GND, C_ABSD, C_GBSD, C_ABW, C_GBW) = range(19)
N_CFG = 19
N_OUT = 22
N_COV = 83

_euler_rates = njit(cache=True)(_att.euler_rates)
_euler_to_quat = njit(cache=True)(_att.euler_to_quat)
_quat_to_matrix = njit(cache=True)(_att.quat_to_matrix)
_euler_to_matrix = njit(cache=True)(_att.euler_to_matrix)
_quat_multiply = njit(cache=True)(_att.quat_multiply)
_quat_normalise = njit(cache=True)(_att.quat_normalise)


@njit(cache=True)
def _wrap(a: float) -> float:
    """:func:`ins_nav_core.attitude.wrap_angle` (numba has ``np.fmod``, the same C ``fmod``)."""
    a = np.fmod(a + math.pi, 2.0 * math.pi)
    if a <= 0.0:
        a += 2.0 * math.pi
    return a - math.pi


@njit(cache=True)
def _matrix_to_euler(c: Any, psi0: float) -> tuple[float, float, float]:
    """(α, β, γ) of ``C_nb`` (:func:`ins_nav_core.attitude.matrix_to_euler`)."""
    s = max(-1.0, min(1.0, c[6]))
    return math.atan2(c[7], c[8]), math.asin(s), _wrap(math.atan2(c[3], c[0]) - psi0)


@njit(cache=True)
def _quat_integrate(q: Any, wx: float, wy: float, wz: float, dt: float) -> Any:
    """``q ⊗ exp(ω·dt/2)`` (:func:`ins_nav_core.attitude.quat_integrate`)."""
    ang = math.sqrt(wx * wx + wy * wy + wz * wz) * dt
    if ang < 1e-9:
        h = 0.5 * dt
        dq = (1.0, wx * h, wy * h, wz * h)
    else:
        s = math.sin(0.5 * ang) / ang * dt
        dq = (math.cos(0.5 * ang), wx * s, wy * s, wz * s)
    return _quat_normalise(_quat_multiply(q, dq))


@njit(cache=True)
def _store_c(st: Any, c: Any) -> None:
    for i in range(9):
        st[S_C + i] = c[i]


@njit(cache=True)
def _euler_step(st: Any, cfg: Any, wx: float, wy: float, wz: float, dt: float) -> None:
    """:meth:`ins_nav_core.mechanisation.EulerMechanisation.step`."""
    a, b, g = st[S_EUL], st[S_EUL + 1], st[S_EUL + 2]
    cos_limit = cfg[C_COSLIM]
    if abs(math.cos(b)) < cos_limit:
        st[S_NEARSING] = 1.0
        q = _quat_integrate(_euler_to_quat(a, b, g, 0.0), wx, wy, wz, dt)
        a, b, g = _matrix_to_euler(_quat_to_matrix(q), 0.0)
    else:
        st[S_NEARSING] = 0.0
        da, db, dg = _euler_rates(a, b, wx, wy, wz)
        h = 0.5 * dt
        am, bm = a + da * h, b + db * h
        if abs(math.cos(bm)) < cos_limit:
            a, b, g = a + da * dt, b + db * dt, g + dg * dt
        else:
            da, db, dg = _euler_rates(am, bm, wx, wy, wz)
            a, b, g = a + da * dt, b + db * dt, g + dg * dt
    if b > 0.5 * math.pi or b < -0.5 * math.pi:
        b = math.copysign(math.pi, b) - b
        a += math.pi
        g += math.pi
    a, g = _wrap(a), _wrap(g)
    st[S_EUL], st[S_EUL + 1], st[S_EUL + 2] = a, b, g
    _store_c(st, _euler_to_matrix(a, b, g, cfg[C_PSI0]))


@njit(cache=True)
def _quat_step(st: Any, wx: float, wy: float, wz: float, dt: float) -> None:
    """:meth:`ins_nav_core.mechanisation.QuaternionMechanisation.step`."""
    q0 = (st[S_QUAT], st[S_QUAT + 1], st[S_QUAT + 2], st[S_QUAT + 3])
    q = _quat_integrate(q0, wx, wy, wz, dt)
    st[S_QUAT], st[S_QUAT + 1], st[S_QUAT + 2], st[S_QUAT + 3] = q[0], q[1], q[2], q[3]
    _store_c(st, _quat_to_matrix(q))


@njit(cache=True)
def _righting(
    st: Any, cfg: Any, enabled: bool, fx: float, fy: float, fz: float,
    wx: float, wy: float, wz: float, dt: float,
) -> tuple[float, float, float]:
    """:meth:`ins_nav_core.righting.Righting.correction` (rate to add; updates b̂)."""
    b = S_RBIAS
    if not enabled:
        st[S_ACTIVE] = 0.0
        return -st[b], -st[b + 1], -st[b + 2]
    g = cfg[C_G]
    norm = math.sqrt(fx * fx + fy * fy + fz * fz)
    rg = cfg[C_RGATE]
    quiet = (abs(norm - g) <= cfg[C_AGATE] and wx * wx + wy * wy + wz * wz <= rg * rg
             and norm > 0.0)
    if not quiet:
        st[S_HOLDOFF] = cfg[C_HOLD]
    elif st[S_HOLDOFF] > 0.0:
        st[S_HOLDOFF] -= dt
        quiet = False
    if not quiet:
        st[S_ACTIVE] = 0.0
        st[S_GATED] += dt
        return -st[b], -st[b + 1], -st[b + 2]
    st[S_ACTIVE] = 1.0
    inv = 1.0 / norm
    mx, my, mz = fx * inv, fy * inv, fz * inv
    ex_, ey_, ez_ = st[S_C + 6], st[S_C + 7], st[S_C + 8]
    ex = my * ez_ - mz * ey_
    ey = mz * ex_ - mx * ez_
    ez = mx * ey_ - my * ex_
    st[S_ERR], st[S_ERR + 1], st[S_ERR + 2] = ex, ey, ez
    ki = cfg[C_KI] * dt
    lim = cfg[C_MAXB]
    st[b] = min(lim, max(-lim, st[b] - ki * ex))
    st[b + 1] = min(lim, max(-lim, st[b + 1] - ki * ey))
    st[b + 2] = min(lim, max(-lim, st[b + 2] - ki * ez))
    kp = cfg[C_KP]
    return kp * ex - st[b], kp * ey - st[b + 1], kp * ez - st[b + 2]


@njit(cache=True)
def _matmul(a: Any, b: Any, out: Any) -> None:
    n = a.shape[0]
    for i in range(n):
        for j in range(n):
            s = 0.0
            for k in range(n):
                s += a[i, k] * b[k, j]
            out[i, j] = s


@njit(cache=True)
def _propagate(P: Any, c: Any, fnx: float, fny: float, fnz: float, dt: float,
               cfg: Any) -> None:
    """:meth:`ins_nav_core.errors_model.ErrorModel.propagate` (Φ = I + F·dt + ½F²dt²)."""
    if dt <= 0.0:
        return
    F = np.zeros((15, 15))
    for i in range(3):
        F[i, 3 + i] = 1.0
        for j in range(3):
            F[3 + i, 9 + j] = -c[3 * i + j]
            F[6 + i, 12 + j] = -c[3 * i + j]
    F[3, 7], F[3, 8] = fnz, -fny  # −[f_n×]
    F[4, 6], F[4, 8] = -fnz, fnx
    F[5, 6], F[5, 7] = fny, -fnx
    FF = np.empty((15, 15))
    _matmul(F, F, FF)
    Phi = np.empty((15, 15))
    for i in range(15):
        for j in range(15):
            Phi[i, j] = (1.0 if i == j else 0.0) + F[i, j] * dt + 0.5 * FF[i, j] * dt * dt
    T = np.empty((15, 15))
    _matmul(Phi, P, T)
    Q = np.empty((15, 15))
    PhiT = Phi.T.copy()
    _matmul(T, PhiT, Q)
    an2, gn2 = cfg[C_AND] ** 2, cfg[C_GND] ** 2
    aw2, gw2 = cfg[C_ABW] ** 2, cfg[C_GBW] ** 2
    for i in range(3):
        Q[3 + i, 3 + i] += an2 * dt
        Q[6 + i, 6 + i] += gn2 * dt
        Q[9 + i, 9 + i] += aw2 * dt
        Q[12 + i, 12 + i] += gw2 * dt
    for i in range(15):
        for j in range(15):
            P[i, j] = 0.5 * (Q[i, j] + Q[j, i])


@njit(cache=True)
def _covariance(st: Any, P: Any, cfg: Any, fnx: float, fny: float, fnz: float,
                dt: float, righting_on: bool) -> None:
    """:meth:`ins_nav_core.core.NavCore._update_covariance` into ``st[S_COV:]``."""
    c = st[S_C:S_C + 9]
    _propagate(P, c, fnx, fny, fnz, st[S_COVDT], cfg)
    st[S_COVDT] = 0.0
    g = cfg[C_G]
    if righting_on and st[S_ACTIVE] != 0.0:
        sig = cfg[C_AND] / g
        floor = (cfg[C_ABSD] / g) ** 2
        var = sig * sig * cfg[C_KP] * 0.5 + floor
        for i in (6, 7):  # ErrorModel.bound_tilt
            v = P[i, i]
            if v > var:
                s = math.sqrt(var / v)
                for j in range(15):
                    P[i, j] *= s
                for j in range(15):
                    P[j, i] *= s
    bw = 0.5 / dt if dt > 0 else 150.0
    rate_var = cfg[C_GND] ** 2 * bw + cfg[C_GBSD] ** 2
    accel_var = cfg[C_AND] ** 2 * bw + cfg[C_ABSD] ** 2
    o = S_COV
    idx = (0, 1, 2, 6, 7, 8)
    for i in range(6):
        for j in range(6):
            st[o + 6 * i + j] = P[idx[i], idx[j]]
    # twist: Cᵀ·P_vv·C and rate_var·I + Cᵀ·P_bgbg·C
    o = S_COV + 36
    for i in range(36):
        st[o + i] = 0.0
    for blk in range(2):
        base = 3 if blk == 0 else 12
        for i in range(3):
            for j in range(3):
                s = 0.0
                for k in range(3):
                    t = 0.0
                    for m in range(3):
                        t += P[base + k, base + m] * c[3 * m + j]
                    s += c[3 * k + i] * t
                if blk == 1:
                    s += rate_var if i == j else 0.0
                st[o + 6 * (3 * blk + i) + 3 * blk + j] = s
    o = S_COV + 72
    for i in range(3):
        for j in range(3):
            st[o + 3 * i + j] = P[6 + i, 6 + j]
    st[S_COV + 81] = rate_var
    st[S_COV + 82] = accel_var
    st[S_HASCOV] = 1.0


@njit(cache=True)
def navigate_block(
    t_ns: Any, imu: Any, st: Any, ints: Any, inp: Any, cfg: Any, P: Any,
    out: Any, cov: Any, start: int,
) -> int:
    """Navigate samples ``start``, ``start + 1``, … of the block; returns the index of the first
    sample not processed (``len(t_ns)`` when all were; otherwise that sample is an event for
    the reference path)."""
    n = t_ns.shape[0]
    g = cfg[C_G]
    quat_mode = cfg[C_MECH] != 0.0
    righting_on = inp[I_RIGHTING] != 0.0
    comp_on = inp[I_COMPON] != 0.0
    gap = cfg[C_GAP]
    i = start
    while i < n:
        t = t_ns[i]
        ax, ay, az = imu[i, 0], imu[i, 1], imu[i, 2]
        wx, wy, wz = imu[i, 3], imu[i, 4], imu[i, 5]
        if not (math.isfinite(ax) and math.isfinite(ay) and math.isfinite(az)
                and math.isfinite(wx) and math.isfinite(wy) and math.isfinite(wz)):
            return i
        t_prev = ints[I_TPREV]
        if t <= t_prev or (t - t_prev) * 1e-9 > gap:
            return i
        ints[I_TPREV] = t
        dt = (t - t_prev) * 1e-9
        # 2.+3. compensation (relative to T_ref) and zero offsets
        use_k = comp_on and ints[I_HASTEMP] != 0 and \
            abs(t - ints[I_TTEMP]) * 1e-9 <= cfg[C_TTIMEOUT]
        k0 = inp[I_COMP] if use_k else 0.0
        k1 = inp[I_COMP + 1] if use_k else 0.0
        k2 = inp[I_COMP + 2] if use_k else 0.0
        k3 = inp[I_COMP + 3] if use_k else 0.0
        k4 = inp[I_COMP + 4] if use_k else 0.0
        k5 = inp[I_COMP + 5] if use_k else 0.0
        fx = ax - inp[I_ABIAS] - k0
        fy = ay - inp[I_ABIAS + 1] - k1
        fz = az - inp[I_ABIAS + 2] - k2
        wx = wx - inp[I_GBIAS] - k3
        wy = wy - inp[I_GBIAS + 1] - k4
        wz = wz - inp[I_GBIAS + 2] - k5
        # 4. righting
        cx, cy, cz = _righting(st, cfg, righting_on, fx, fy, fz, wx, wy, wz, dt)
        rx, ry, rz = wx - st[S_RBIAS], wy - st[S_RBIAS + 1], wz - st[S_RBIAS + 2]
        wx, wy, wz = wx + cx, wy + cy, wz + cz
        # 5. attitude with the mid-interval rate
        mx = 0.5 * (wx + st[S_WPREV])
        my = 0.5 * (wy + st[S_WPREV + 1])
        mz = 0.5 * (wz + st[S_WPREV + 2])
        if quat_mode:
            _quat_step(st, mx, my, mz, dt)
        else:
            _euler_step(st, cfg, mx, my, mz, dt)
        st[S_WPREV], st[S_WPREV + 1], st[S_WPREV + 2] = wx, wy, wz
        # 6. transformation, gravity, trapezoidal integration
        c = st[S_C:S_C + 9]
        anx = c[0] * fx + c[1] * fy + c[2] * fz
        any_ = c[3] * fx + c[4] * fy + c[5] * fz
        anz = c[6] * fx + c[7] * fy + c[8] * fz - g
        h = 0.5 * dt
        v0x, v0y, v0z = st[S_V], st[S_V + 1], st[S_V + 2]
        vx = v0x + (st[S_APREV] + anx) * h
        vy = v0y + (st[S_APREV + 1] + any_) * h
        vz = v0z + (st[S_APREV + 2] + anz) * h
        st[S_V], st[S_V + 1], st[S_V + 2] = vx, vy, vz
        st[S_P] += (v0x + vx) * h
        st[S_P + 1] += (v0y + vy) * h
        st[S_P + 2] += (v0z + vz) * h
        st[S_APREV], st[S_APREV + 1], st[S_APREV + 2] = anx, any_, anz
        # 7. covariance, decimated
        st[S_COVDT] += dt
        if st[S_HASCOV] == 0.0 or st[S_COVDT] >= cfg[C_COVINT]:
            _covariance(st, P, cfg, anx, any_, anz + g, dt, righting_on)
        # outputs
        o = out[i]
        o[0], o[1], o[2] = st[S_P], st[S_P + 1], st[S_P + 2]
        o[3], o[4], o[5] = vx, vy, vz
        o[6] = c[0] * vx + c[3] * vy + c[6] * vz
        o[7] = c[1] * vx + c[4] * vy + c[7] * vz
        o[8] = c[2] * vx + c[5] * vy + c[8] * vz
        psi0 = cfg[C_PSI0]
        if quat_mode:
            q0, q1, q2, q3 = st[S_QUAT], st[S_QUAT + 1], st[S_QUAT + 2], st[S_QUAT + 3]
            e0, e1, e2 = _matrix_to_euler(c, psi0)
        else:
            e0, e1, e2 = st[S_EUL], st[S_EUL + 1], st[S_EUL + 2]
            q0, q1, q2, q3 = _euler_to_quat(e0, e1, e2, psi0)
        o[9], o[10], o[11], o[12] = q0, q1, q2, q3
        o[13], o[14], o[15] = e0, e1, e2
        o[16], o[17], o[18] = rx, ry, rz
        o[19], o[20], o[21] = fx, fy, fz
        cv = cov[i]
        for j in range(N_COV):
            cv[j] = st[S_COV + j]
        i += 1
    return n


Float = NDArray[np.float64]


def warm_up() -> None:
    """Compile (or load from the cache) once, e.g. at node start, not on the first sample."""
    st = np.zeros(N_STATE)
    st[S_QUAT] = 1.0
    for mech in (0.0, 1.0):
        cfg = np.zeros(N_CFG)
        cfg[C_MECH] = mech
        cfg[C_GAP] = 1.0
        cfg[C_COVINT] = 0.05
        navigate_block(np.array([1, 2], dtype=np.int64), np.zeros((2, 6)), st.copy(),
                       np.zeros(3, dtype=np.int64), np.zeros(N_INP), cfg, np.eye(15),
                       np.zeros((2, N_OUT)), np.zeros((2, N_COV)), 0)
