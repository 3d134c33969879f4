"""Attitude representations and conversions in the paper's convention (pure; no rclpy).

Frames: ``b`` = ``imu_link`` (x forward, y left, z up); ``n`` = ENU (x east, y north, z up).
The paper's board axes are x right, y forward, z up; its reference frame is the ENU frame turned
so that its y axis is the initial forward direction.

Paper Euler angles (§6.1.2, corrected in DESIGN.md §4): heading γ about z, then pitch β about the
once-rotated transverse axis x′, then bank α about the twice-rotated forward axis y″ (right-hand
rule, board axes)::

    C_ref←board = Rz(γ)·Rx(β)·Ry(α)

Expressed in ``imu_link`` (FLU) axes the same rotation is the aerospace Z-Y-X sequence with
φ = α, θ = −β and ψ = ψ0 + γ, where ψ0 is the ENU yaw of the forward axis at initialisation
(``initial_heading_deg``, default 90° = north)::

    C_nb = Rz(ψ)·Ry(θ)·Rx(φ)

Euler-angle rates from body rates (ω_x, ω_y, ω_z in ``imu_link``)::

    α̇ = ω_x − tanβ·(sinα·ω_y + cosα·ω_z)
    β̇ = −(cosα·ω_y − sinα·ω_z)
    γ̇ = (sinα·ω_y + cosα·ω_z) / cosβ

which is DESIGN.md §4's matrix with board rates (ω_x,b = −ω_y, ω_y,b = ω_x, ω_z,b = ω_z).
Quaternions are (w, x, y, z), Hamilton product, ``q_nb`` rotates body vectors into ENU.

The scalar functions are written once and serve twice: called from Python they run as plain
Python on floats; decorated with numba's ``register_jitable`` they are also compiled into the
navigation loop (:mod:`ins_nav_core.step`), so the compiled and the Python path are the same
code. The ``*_array`` helpers are vectorised numpy versions for tests and batch work.
"""

from __future__ import annotations

import math

import numpy as np
from numba.extending import register_jitable
from numpy.typing import NDArray

__all__ = [
    "Mat3",
    "Quat",
    "euler_rates",
    "euler_to_matrix",
    "euler_to_quat",
    "matrix_to_euler",
    "matrix_to_quat",
    "quat_integrate",
    "quat_multiply",
    "quat_normalise",
    "quat_to_euler",
    "quat_to_matrix",
    "quat_to_matrix_array",
    "rotation_angle_between",
    "wrap_angle",
]

Quat = tuple[float, float, float, float]
# Row-major 3×3 matrix as a flat 9-tuple: (m00, m01, m02, m10, ..., m22).
Mat3 = tuple[float, float, float, float, float, float, float, float, float]
Array = NDArray[np.float64]


@register_jitable
def euler_to_matrix(alpha: float, beta: float, gamma: float, psi0: float) -> Mat3:
    """``C_nb`` (body ``imu_link`` → ENU) for paper angles and initial forward yaw ``psi0``."""
    cf, sf = math.cos(alpha), math.sin(alpha)
    ct, st = math.cos(beta), -math.sin(beta)  # θ = −β
    psi = psi0 + gamma
    cp, sp = math.cos(psi), math.sin(psi)
    return (
        cp * ct, cp * st * sf - sp * cf, cp * st * cf + sp * sf,
        sp * ct, sp * st * sf + cp * cf, sp * st * cf - cp * sf,
        -st, ct * sf, ct * cf,
    )


@register_jitable
def matrix_to_euler(c: Mat3, psi0: float) -> tuple[float, float, float]:
    """Paper angles (α, β, γ) of ``C_nb``; γ wrapped to (−π, π]."""
    s = max(-1.0, min(1.0, c[6]))  # C[2,0] = −sinθ = sinβ
    beta = math.asin(s)
    alpha = math.atan2(c[7], c[8])
    psi = math.atan2(c[3], c[0])
    return alpha, beta, wrap_angle(psi - psi0)


@register_jitable
def wrap_angle(a: float) -> float:
    """Angle wrapped to (−π, π]."""
    a = float(np.fmod(a + math.pi, 2.0 * math.pi))  # C fmod (numba has no math.fmod)
    if a <= 0.0:
        a += 2.0 * math.pi
    return a - math.pi


@register_jitable
def euler_rates(
    alpha: float, beta: float, wx: float, wy: float, wz: float
) -> tuple[float, float, float]:
    """(α̇, β̇, γ̇) from body rates in ``imu_link`` (singular at β = ±90°)."""
    sa, ca = math.sin(alpha), math.cos(alpha)
    cb = math.cos(beta)
    u = sa * wy + ca * wz
    return wx - math.tan(beta) * u, -(ca * wy - sa * wz), u / cb


@register_jitable
def euler_to_quat(alpha: float, beta: float, gamma: float, psi0: float) -> Quat:
    """``q_nb`` for paper angles (Z-Y-X with φ = α, θ = −β, ψ = ψ0 + γ)."""
    hr, hp, hy = 0.5 * alpha, -0.5 * beta, 0.5 * (psi0 + gamma)
    cr, sr = math.cos(hr), math.sin(hr)
    cp, sp = math.cos(hp), math.sin(hp)
    cy, sy = math.cos(hy), math.sin(hy)
    return (
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    )


@register_jitable
def quat_to_matrix(q: Quat) -> Mat3:
    w, x, y, z = q
    xx, yy, zz = x * x, y * y, z * z
    xy, xz, yz = x * y, x * z, y * z
    wx, wy, wz = w * x, w * y, w * z
    return (
        1.0 - 2.0 * (yy + zz), 2.0 * (xy - wz), 2.0 * (xz + wy),
        2.0 * (xy + wz), 1.0 - 2.0 * (xx + zz), 2.0 * (yz - wx),
        2.0 * (xz - wy), 2.0 * (yz + wx), 1.0 - 2.0 * (xx + yy),
    )


@register_jitable
def quat_to_euler(q: Quat, psi0: float) -> tuple[float, float, float]:
    return matrix_to_euler(quat_to_matrix(q), psi0)


@register_jitable
def matrix_to_quat(c: Mat3) -> Quat:
    """Quaternion of a rotation matrix (Shepperd's method, w ≥ 0)."""
    m00, m01, m02, m10, m11, m12, m20, m21, m22 = c
    tr = m00 + m11 + m22
    if tr > 0.0:
        s = 2.0 * math.sqrt(tr + 1.0)
        q = (0.25 * s, (m21 - m12) / s, (m02 - m20) / s, (m10 - m01) / s)
    elif m00 > m11 and m00 > m22:
        s = 2.0 * math.sqrt(1.0 + m00 - m11 - m22)
        q = ((m21 - m12) / s, 0.25 * s, (m01 + m10) / s, (m02 + m20) / s)
    elif m11 > m22:
        s = 2.0 * math.sqrt(1.0 + m11 - m00 - m22)
        q = ((m02 - m20) / s, (m01 + m10) / s, 0.25 * s, (m12 + m21) / s)
    else:
        s = 2.0 * math.sqrt(1.0 + m22 - m00 - m11)
        q = ((m10 - m01) / s, (m02 + m20) / s, (m12 + m21) / s, 0.25 * s)
    if q[0] < 0.0:
        q = (-q[0], -q[1], -q[2], -q[3])
    return quat_normalise(q)


@register_jitable
def quat_multiply(a: Quat, b: Quat) -> Quat:
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    )


@register_jitable
def quat_normalise(q: Quat) -> Quat:
    n = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    return (q[0] / n, q[1] / n, q[2] / n, q[3] / n)


@register_jitable
def quat_integrate(q: Quat, wx: float, wy: float, wz: float, dt: float) -> Quat:
    """``q ⊗ exp(ω·dt/2)``: exact for a body rate ω constant over ``dt``."""
    ang = math.sqrt(wx * wx + wy * wy + wz * wz) * dt
    if ang < 1e-9:
        h = 0.5 * dt
        dq = (1.0, wx * h, wy * h, wz * h)
    else:
        s = math.sin(0.5 * ang) / ang * dt
        dq = (math.cos(0.5 * ang), wx * s, wy * s, wz * s)
    return quat_normalise(quat_multiply(q, dq))


def quat_to_matrix_array(q: Array) -> Array:
    """Vectorised :func:`quat_to_matrix`: (N, 4) → (N, 3, 3)."""
    w, x, y, z = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    c = np.empty((len(q), 3, 3))
    c[:, 0, 0] = 1 - 2 * (y * y + z * z)
    c[:, 0, 1] = 2 * (x * y - w * z)
    c[:, 0, 2] = 2 * (x * z + w * y)
    c[:, 1, 0] = 2 * (x * y + w * z)
    c[:, 1, 1] = 1 - 2 * (x * x + z * z)
    c[:, 1, 2] = 2 * (y * z - w * x)
    c[:, 2, 0] = 2 * (x * z - w * y)
    c[:, 2, 1] = 2 * (y * z + w * x)
    c[:, 2, 2] = 1 - 2 * (x * x + y * y)
    return c


def rotation_angle_between(a: Array, b: Array) -> Array:
    """Angle (rad) of the rotation between quaternion arrays ``a`` and ``b`` (N, 4).

    Uses ``2·atan2(‖vec(a⁻¹⊗b)‖, |w(a⁻¹⊗b)|)``, accurate for tiny angles (unlike arccos).
    """
    aw, av = a[:, 0], -a[:, 1:]
    bw, bv = b[:, 0], b[:, 1:]
    w = aw * bw - np.sum(av * bv, axis=1)
    v = aw[:, None] * bv + bw[:, None] * av + np.cross(av, bv)
    return np.asarray(2.0 * np.arctan2(np.linalg.norm(v, axis=1), np.abs(w)), dtype=np.float64)
