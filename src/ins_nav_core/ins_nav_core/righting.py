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
With ``righting_gate: rest`` the loop is also held off unless the rest detector of
:mod:`ins_nav_core.aiding` says the board is still (``righting_allowed`` of the state, and the
sample's specific force is near the mean of the window called rest, ``_still``): a
vehicle accelerating forward changes ‖f‖ by only √(a² + g²) − g (0.2 m/s² for 2 m/s²), under
the gate, and would otherwise be taken for a tilt. ``righting_gate: innovation`` (the default)
keeps the loop working while the board turns about a fixed point, as an AHRS does: no rate
gate; instead the measured vertical must lie within ``righting_innovation_gate_deg`` of the
estimated one (wider while the tilt is uncertain), or the rest detector says rest — a forward
acceleration of 2 m/s² tilts the measured vertical by 11° and is refused. ``righting_gate:
accel`` is the paper's.

:func:`correction` is the loop, written once on a :data:`ins_nav_core.state.NAV_STATE` record
and a :data:`~ins_nav_core.state.NAV_CONFIG` record and compiled into the navigation loop;
:class:`Righting` is a Python view of the loop's fields of a state record.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from numba.extending import register_jitable

__all__ = ["Righting", "RightingConfig", "correction"]


@dataclass(frozen=True, slots=True)
class RightingConfig:
    c_reg_phi: float = 0.2
    c_reg_omega: float = 0.01
    accel_gate_m_s2: float = 0.3
    rate_gate_rad_s: float = 0.35
    holdoff_s: float = 0.5
    gravity_m_s2: float = 9.80665
    max_bias_rad_s: float = 0.1
    innovation_gate_rad: float = 0.0  # > 0: righting_gate innovation (no rate gate)


@register_jitable
def correction(s: Any, cfg: Any, fx: float, fy: float, fz: float, wx: float, wy: float,
               wz: float, dt: float) -> tuple[float, float, float]:
    """Rate to add to the body rate (ω_corr − ω) for this sample; updates b̂ (record ``s``)."""
    b = s["righting_bias_rad_s"]
    if s["righting_on"] == 0.0:
        s["righting_active"] = 0.0
        return -b[0], -b[1], -b[2]
    g = cfg["gravity_m_s2"]
    norm = math.sqrt(fx * fx + fy * fy + fz * fz)
    quiet = abs(norm - g) <= cfg["righting_accel_gate_m_s2"] and norm > 0.0
    inn = cfg["righting_innovation_rad"]
    allowed = s["righting_allowed"] != 0.0 and _still(s, cfg, fx, fy, fz)
    if inn > 0.0:  # righting_gate: innovation
        quiet = quiet and (allowed or _innovation_ok(s, fx / norm, fy / norm, fz / norm, inn))
    else:
        rg = cfg["righting_rate_gate_rad_s"]
        quiet = quiet and wx * wx + wy * wy + wz * wz <= rg * rg and allowed
    if not quiet:
        s["righting_holdoff_s"] = cfg["righting_holdoff_s"]
    elif s["righting_holdoff_s"] > 0.0:
        s["righting_holdoff_s"] -= dt
        quiet = False
    if not quiet:
        s["righting_active"] = 0.0
        s["righting_gated_s"] += dt
        return -b[0], -b[1], -b[2]
    s["righting_active"] = 1.0
    inv = 1.0 / norm
    mx, my, mz = fx * inv, fy * inv, fz * inv
    c = s["c_nb"]
    # Estimated up in body axes at this sample: the third row of C_nb (the previous sample's
    # attitude) carried over this sample's rotation, u̇ = −ω × u, so the pull does not lag the
    # specific force by one sample (0.05° at 15°/s otherwise).
    ux, uy, uz = c[6], c[7], c[8]
    ux, uy, uz = (ux - (wy * uz - wz * uy) * dt, uy - (wz * ux - wx * uz) * dt,
                  uz - (wx * uy - wy * ux) * dt)
    ex = my * uz - mz * uy
    ey = mz * ux - mx * uz
    ez = mx * uy - my * ux
    e = s["righting_error_rad"]
    e[0], e[1], e[2] = ex, ey, ez
    kp = cfg["c_reg_phi"]
    _track_disturbance(s, kp, ex, ey, ez, dt)
    ki = cfg["c_reg_omega"] * dt
    lim = cfg["righting_max_bias_rad_s"]
    b[0] = min(lim, max(-lim, b[0] - ki * ex))
    b[1] = min(lim, max(-lim, b[1] - ki * ey))
    b[2] = min(lim, max(-lim, b[2] - ki * ez))
    return kp * ex - b[0], kp * ey - b[1], kp * ez - b[2]


@register_jitable
def _still(s: Any, cfg: Any, fx: float, fy: float, fz: float) -> bool:
    """The rest detector decides on the window before each step, so the first samples of a
    start from rest are still called rest: its permission holds only while the specific force
    stays within ``righting_rest_tol_m_s2`` (3× the detector's threshold) of the mean of the
    window it called rest (a car pulling away at 2 m/s² is refused at once; before, the loop
    pulled toward its 11° for a step: 0.25° of tilt, 4 m after 30 s)."""
    tol = cfg["righting_rest_tol_m_s2"]
    if tol <= 0.0:
        return True
    m = s["rest_f_b"]
    dx, dy, dz = fx - m[0], fy - m[1], fz - m[2]
    return dx * dx + dy * dy + dz * dz <= tol * tol


@register_jitable
def _innovation_ok(s: Any, mx: float, my: float, mz: float, inn: float) -> bool:
    """``righting_gate: innovation``: the measured vertical (unit ``m``, body axes) is within
    the gate of the estimated one — a vehicle's acceleration tilts it by atan(a/g) (11° for
    2 m/s²), a rotation about a fixed point does not. The gate widens with the tilt's own
    uncertainty (3σ, at most three times ``righting_innovation_gate_deg``), so a solution that
    drifted while gated can be pulled back."""
    c = s["c_nb"]
    ux, uy, uz = c[6], c[7], c[8]
    ex, ey, ez = my * uz - mz * uy, mz * ux - mx * uz, mx * uy - my * ux
    e2 = ex * ex + ey * ey + ez * ez
    lim = max(inn, min(3.0 * math.sqrt(max(s["tilt_var_rad2"], 0.0)), 3.0 * inn))
    return e2 <= lim * lim


@register_jitable
def _track_disturbance(s: Any, kp: float, ex: float, ey: float, ez: float, dt: float) -> None:
    """How far the accelerometers' vertical has recently pulled away from the attitude.

    At rest the loop's error is the accelerometer noise, which a low-pass over 0.2/kp averages
    away; an acceleration the gates let through tilts the measured vertical by ε, the low-passed
    error shows most of ε before the loop has followed it, and the loop's tilt is then off by up
    to ε until it has pulled back (time constant 1/kp). The peak of |low-passed error|², held
    and decaying at 2·kp (the variance's decay), is that disturbance: the covariance takes it as
    noise the loop feeds into the tilt (``step._propagate_span``).
    """
    lp = s["righting_error_lp_rad"]
    a = min(1.0, 5.0 * kp * dt) if kp > 0.0 else 1.0
    lp[0] += a * (ex - lp[0])
    lp[1] += a * (ey - lp[1])
    lp[2] += a * (ez - lp[2])
    m2 = lp[0] * lp[0] + lp[1] * lp[1] + lp[2] * lp[2]
    held = s["righting_disturbance_rad2"] * math.exp(-2.0 * kp * dt)
    s["righting_disturbance_rad2"] = m2 if m2 > held else held


class Righting:
    """The loop's fields of a state record (``s`` is record 0 of a state array)."""

    def __init__(self, config: RightingConfig, state: Any) -> None:
        self.config = config
        self._st = state

    @property
    def enabled(self) -> bool:
        return bool(self._st[0]["righting_on"] != 0.0)

    @enabled.setter
    def enabled(self, on: bool) -> None:
        self._st[0]["righting_on"] = 1.0 if on else 0.0

    @property
    def active(self) -> bool:
        return bool(self._st[0]["righting_active"] != 0.0)

    @property
    def bias_rad_s(self) -> list[float]:
        return [float(v) for v in self._st[0]["righting_bias_rad_s"]]

    @property
    def gated_for_s(self) -> float:
        return float(self._st[0]["righting_gated_s"])

    @property
    def error_rad(self) -> tuple[float, float, float]:
        e = self._st[0]["righting_error_rad"].tolist()
        return e[0], e[1], e[2]

    def reset(self) -> None:
        s = self._st[0]
        s["righting_bias_rad_s"] = 0.0
        s["righting_active"] = 0.0
        s["righting_gated_s"] = 0.0
        s["righting_holdoff_s"] = 0.0
        s["righting_error_rad"] = 0.0
        s["righting_error_lp_rad"] = 0.0
        s["righting_disturbance_rad2"] = 0.0
        s["righting_active_s"] = 0.0
