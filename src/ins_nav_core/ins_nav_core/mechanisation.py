"""Attitude mechanisations: the paper's Euler angles and a quaternion (pure; no rclpy).

Both integrate the corrected body rate ω (``imu_link``, rad/s, the mean over the sample
interval) and expose ``C_nb`` for the transformation of the specific force (paper §6.2).

- :class:`EulerMechanisation` (paper §6.1.2, 'Espresso'): integrates (α, β, γ) with the
  Euler-angle rates of :func:`ins_nav_core.attitude.euler_rates`, evaluated at the mid-point of
  the interval (second order; the paper used a first-order step). The rates are singular at
  β = ±90°: when |β| exceeds ``singular_pitch_rad`` the step is taken on the quaternion of the
  current angles instead (exact for constant ω) and ``near_singularity`` is set, so the node can
  say so on ``/diagnostics`` while the solution stays valid.
- :class:`QuaternionMechanisation` (the paper's recommendation in §7.2.5): ``q ← q ⊗ exp(ω·dt/2)``,
  no singularity.
"""

from __future__ import annotations

import math
from typing import Protocol

from ins_nav_core.attitude import (
    Mat3,
    Quat,
    euler_rates,
    euler_to_matrix,
    euler_to_quat,
    quat_integrate,
    quat_to_euler,
    quat_to_matrix,
    wrap_angle,
)

__all__ = ["EulerMechanisation", "Mechanisation", "QuaternionMechanisation", "make_mechanisation"]


class Mechanisation(Protocol):
    """What the navigation core needs from an attitude representation."""

    name: str
    near_singularity: bool

    def set_attitude(self, alpha: float, beta: float, gamma: float) -> None: ...
    def step(self, wx: float, wy: float, wz: float, dt: float) -> None: ...
    def matrix(self) -> Mat3: ...
    def euler(self) -> tuple[float, float, float]: ...
    def quat(self) -> Quat: ...


class EulerMechanisation:
    """The paper's heading–pitch–bank angles integrated from Euler-angle rates."""

    name = "euler"

    def __init__(self, psi0_rad: float, singular_pitch_rad: float = math.radians(85.0)) -> None:
        self.psi0 = psi0_rad
        self.cos_limit = math.cos(singular_pitch_rad)
        self.alpha = 0.0
        self.beta = 0.0
        self.gamma = 0.0
        self.near_singularity = False
        self._c: Mat3 = euler_to_matrix(0.0, 0.0, 0.0, psi0_rad)

    def set_attitude(self, alpha: float, beta: float, gamma: float) -> None:
        self.alpha, self.beta, self.gamma = alpha, beta, gamma
        self.near_singularity = abs(math.cos(beta)) < self.cos_limit
        self._c = euler_to_matrix(alpha, beta, gamma, self.psi0)

    def step(self, wx: float, wy: float, wz: float, dt: float) -> None:
        a, b, g = self.alpha, self.beta, self.gamma
        if abs(math.cos(b)) < self.cos_limit:
            self.near_singularity = True
            q = quat_integrate(euler_to_quat(a, b, g, 0.0), wx, wy, wz, dt)
            a, b, g = quat_to_euler(q, 0.0)
        else:
            self.near_singularity = False
            da, db, dg = euler_rates(a, b, wx, wy, wz)
            h = 0.5 * dt
            am, bm = a + da * h, b + db * h
            if abs(math.cos(bm)) < self.cos_limit:
                a, b, g = a + da * dt, b + db * dt, g + dg * dt
            else:
                da, db, dg = euler_rates(am, bm, wx, wy, wz)
                a, b, g = a + da * dt, b + db * dt, g + dg * dt
        if b > 0.5 * math.pi or b < -0.5 * math.pi:
            # Passing over the vertical: the same attitude with β folded back into ±90°.
            b = math.copysign(math.pi, b) - b
            a += math.pi
            g += math.pi
        self.alpha, self.beta, self.gamma = wrap_angle(a), b, wrap_angle(g)
        self._c = euler_to_matrix(self.alpha, self.beta, self.gamma, self.psi0)

    def matrix(self) -> Mat3:
        return self._c

    def euler(self) -> tuple[float, float, float]:
        return self.alpha, self.beta, self.gamma

    def quat(self) -> Quat:
        return euler_to_quat(self.alpha, self.beta, self.gamma, self.psi0)


class QuaternionMechanisation:
    """Body→ENU quaternion integrated with the exact constant-rate increment."""

    name = "quaternion"

    def __init__(self, psi0_rad: float, singular_pitch_rad: float = math.radians(85.0)) -> None:
        self.psi0 = psi0_rad
        self.cos_limit = math.cos(singular_pitch_rad)
        self.q: Quat = euler_to_quat(0.0, 0.0, 0.0, psi0_rad)
        self._c: Mat3 = quat_to_matrix(self.q)
        # No singularity in the integration; only the displayed Euler angles degrade.
        self.near_singularity = False

    def set_attitude(self, alpha: float, beta: float, gamma: float) -> None:
        self.q = euler_to_quat(alpha, beta, gamma, self.psi0)
        self._c = quat_to_matrix(self.q)

    def step(self, wx: float, wy: float, wz: float, dt: float) -> None:
        self.q = quat_integrate(self.q, wx, wy, wz, dt)
        self._c = quat_to_matrix(self.q)

    def matrix(self) -> Mat3:
        return self._c

    def euler(self) -> tuple[float, float, float]:
        return quat_to_euler(self.q, self.psi0)

    def quat(self) -> Quat:
        return self.q


def make_mechanisation(name: str, psi0_rad: float, singular_pitch_rad: float) -> Mechanisation:
    if name == "euler":
        return EulerMechanisation(psi0_rad, singular_pitch_rad)
    if name == "quaternion":
        return QuaternionMechanisation(psi0_rad, singular_pitch_rad)
    raise ValueError(f"mechanisation must be 'euler' or 'quaternion', not {name!r}")
