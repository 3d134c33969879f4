"""Gravity-vector righting (the paper's regulation, §6.3 and §7.2.3; pure, no rclpy).

The paper pulls bank and pitch toward the measured gravity vector and regulates the drift of the
rotation rate back to zero (otherwise the attitude is readjusted again and again while the rate
error grows). Here that is a complementary (Mahony-style) loop on the body rate, which acts the
same in both mechanisations:

    v_meas = f_b / ‖f_b‖                    measured 'up' in the body frame
    v_est  = C_nbᵀ · (0, 0, 1)              estimated 'up' (third row of C_nb)
    e      = v_meas × v_est                 tilt error (rad, small angles), perpendicular to up
    ω_corr = ω − b̂ + c_reg_phi · e         rate used by the mechanisation
    b̂     ← b̂ − c_reg_omega · e · dt      rate drift estimate ('regulated back to zero')

``e`` has no component about the vertical, so the heading is left to the gyros. With gains
c_reg_phi = 2ζω₀ and c_reg_omega = ω₀² the tilt loop is a second-order system (ζ = 1 for
c_reg_omega = c_reg_phi²/4).

The loop assumes the board is not accelerating. It is gated off (the rate drift estimate is
frozen, no pull) while |‖f‖ − g| > ``accel_gate_m_s2`` or ‖ω‖ > ``rate_gate_rad_s``, and for
``holdoff_s`` after either condition ends. While gated, the attitude follows the gyros alone.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ins_nav_core.attitude import Mat3

__all__ = ["Righting", "RightingConfig"]


@dataclass(frozen=True, slots=True)
class RightingConfig:
    c_reg_phi: float = 0.2
    c_reg_omega: float = 0.01
    accel_gate_m_s2: float = 0.3
    rate_gate_rad_s: float = 0.35
    holdoff_s: float = 0.5
    gravity_m_s2: float = 9.80665
    max_bias_rad_s: float = 0.1


class Righting:
    def __init__(self, config: RightingConfig, enabled: bool) -> None:
        self.config = config
        self.enabled = enabled
        self.reset()

    def reset(self) -> None:
        self.bias_rad_s = [0.0, 0.0, 0.0]
        self.active = False
        self.gated_for_s = 0.0
        self._holdoff_left_s = 0.0
        self.error_rad = (0.0, 0.0, 0.0)

    def correction(
        self, c: Mat3, fx: float, fy: float, fz: float, wx: float, wy: float, wz: float,
        dt: float,
    ) -> tuple[float, float, float]:
        """Rate to add to the body rate (ω_corr − ω) for this sample; updates b̂."""
        b = self.bias_rad_s
        if not self.enabled:
            self.active = False
            return (-b[0], -b[1], -b[2])
        cfg = self.config
        norm = math.sqrt(fx * fx + fy * fy + fz * fz)
        quiet = (
            abs(norm - cfg.gravity_m_s2) <= cfg.accel_gate_m_s2
            and wx * wx + wy * wy + wz * wz <= cfg.rate_gate_rad_s * cfg.rate_gate_rad_s
            and norm > 0.0
        )
        if not quiet:
            self._holdoff_left_s = cfg.holdoff_s
        elif self._holdoff_left_s > 0.0:
            self._holdoff_left_s -= dt
            quiet = False
        if not quiet:
            self.active = False
            self.gated_for_s += dt
            return (-b[0], -b[1], -b[2])
        self.active = True
        inv = 1.0 / norm
        mx, my, mz = fx * inv, fy * inv, fz * inv
        ex_, ey_, ez_ = c[6], c[7], c[8]  # estimated up in body axes
        ex = my * ez_ - mz * ey_
        ey = mz * ex_ - mx * ez_
        ez = mx * ey_ - my * ex_
        self.error_rad = (ex, ey, ez)
        ki = cfg.c_reg_omega * dt
        lim = cfg.max_bias_rad_s
        b[0] = min(lim, max(-lim, b[0] - ki * ex))
        b[1] = min(lim, max(-lim, b[1] - ki * ey))
        b[2] = min(lim, max(-lim, b[2] - ki * ez))
        kp = cfg.c_reg_phi
        return (kp * ex - b[0], kp * ey - b[1], kp * ez - b[2])
