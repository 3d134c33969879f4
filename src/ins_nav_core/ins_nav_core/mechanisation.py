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

The steps are the functions :func:`euler_step` and :func:`quaternion_step` on a
:data:`ins_nav_core.state.NAV_STATE` record (fields ``euler_rad``, ``quat_nb``, ``c_nb``,
``near_singularity``), written once and compiled into the navigation loop
(``register_jitable``); the two classes are small Python views over such a record for tests and
interactive use.
"""

from __future__ import annotations

import math
from typing import Any, Protocol

from numba.extending import register_jitable

from ins_nav_core.attitude import (
    Mat3,
    Quat,
    euler_rates,
    euler_to_matrix,
    euler_to_quat,
    matrix_to_euler,
    matrix_to_quat,
    quat_integrate,
    quat_normalise,
    quat_to_matrix,
    wrap_angle,
)
from ins_nav_core.state import new_state

__all__ = [
    "EulerMechanisation", "Mechanisation", "QuaternionMechanisation", "euler_step",
    "make_mechanisation", "quaternion_step", "set_attitude", "set_attitude_matrix",
]


@register_jitable
def _store_matrix(s: Any, c: Mat3) -> None:
    m = s["c_nb"]
    for i in range(9):
        m[i] = c[i]


@register_jitable
def euler_step(s: Any, cos_limit: float, psi0: float, wx: float, wy: float, wz: float,
               dt: float) -> None:
    """One step of the paper's angles with the mid-point rule (state record ``s``)."""
    e = s["euler_rad"]
    a, b, g = e[0], e[1], e[2]
    if abs(math.cos(b)) < cos_limit:
        if s["near_singularity"] == 0.0:
            s["singularity_events"] += 1  # latched: a fast pass is not missed by a 1 Hz status
        s["near_singularity"] = 1.0
        q = quat_integrate(euler_to_quat(a, b, g, 0.0), wx, wy, wz, dt)
        a, b, g = matrix_to_euler(quat_to_matrix(q), 0.0)
    else:
        s["near_singularity"] = 0.0
        da, db, dg = euler_rates(a, b, wx, wy, wz)
        h = 0.5 * dt
        am, bm = a + da * h, b + db * h
        if abs(math.cos(bm)) < cos_limit:
            a, b, g = a + da * dt, b + db * dt, g + dg * dt
        else:
            da, db, dg = euler_rates(am, bm, wx, wy, wz)
            a, b, g = a + da * dt, b + db * dt, g + dg * dt
    if b > 0.5 * math.pi or b < -0.5 * math.pi:
        # Passing over the vertical: the same attitude with β folded back into ±90°.
        b = math.copysign(math.pi, b) - b
        a += math.pi
        g += math.pi
    a, g = wrap_angle(a), wrap_angle(g)
    e[0], e[1], e[2] = a, b, g
    _store_matrix(s, euler_to_matrix(a, b, g, psi0))


@register_jitable
def quaternion_step(s: Any, wx: float, wy: float, wz: float, dt: float) -> None:
    """``q ← q ⊗ exp(ω·dt/2)`` on the state record ``s``."""
    qs = s["quat_nb"]
    q = quat_integrate((qs[0], qs[1], qs[2], qs[3]), wx, wy, wz, dt)
    qs[0], qs[1], qs[2], qs[3] = q[0], q[1], q[2], q[3]
    _store_matrix(s, quat_to_matrix(q))


@register_jitable
def set_attitude(s: Any, quaternion: bool, cos_limit: float, psi0: float, alpha: float,
                 beta: float, gamma: float) -> None:
    """Set the attitude of either mechanisation from paper angles."""
    if quaternion:
        q = euler_to_quat(alpha, beta, gamma, psi0)
        qs = s["quat_nb"]
        qs[0], qs[1], qs[2], qs[3] = q[0], q[1], q[2], q[3]
        _store_matrix(s, quat_to_matrix(q))
    else:
        e = s["euler_rad"]
        e[0], e[1], e[2] = alpha, beta, gamma
        s["near_singularity"] = 1.0 if abs(math.cos(beta)) < cos_limit else 0.0
        _store_matrix(s, euler_to_matrix(alpha, beta, gamma, psi0))


@register_jitable
def set_attitude_matrix(s: Any, quaternion: bool, cos_limit: float, psi0: float, m: Mat3
                        ) -> None:
    """Set the attitude of either mechanisation from a C_nb that may be slightly off
    orthonormal (a small-angle correction): re-orthonormalised through its quaternion."""
    q = quat_normalise(matrix_to_quat(m))
    if quaternion:
        qs = s["quat_nb"]
        qs[0], qs[1], qs[2], qs[3] = q[0], q[1], q[2], q[3]
        _store_matrix(s, quat_to_matrix(q))
    else:
        a, b, g = matrix_to_euler(quat_to_matrix(q), psi0)
        set_attitude(s, False, cos_limit, psi0, a, b, g)


@register_jitable
def attitude_quat(s: Any, quaternion: bool, psi0: float) -> Quat:
    if quaternion:
        q = s["quat_nb"]
        return (q[0], q[1], q[2], q[3])
    e = s["euler_rad"]
    return euler_to_quat(e[0], e[1], e[2], psi0)


@register_jitable
def attitude_euler(s: Any, quaternion: bool, psi0: float) -> tuple[float, float, float]:
    if quaternion:
        c = s["c_nb"]
        return matrix_to_euler((c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7], c[8]), psi0)
    e = s["euler_rad"]
    return (e[0], e[1], e[2])


class Mechanisation(Protocol):
    """What the navigation core needs from an attitude representation."""

    name: str

    @property
    def near_singularity(self) -> bool: ...
    def set_attitude(self, alpha: float, beta: float, gamma: float) -> None: ...
    def step(self, wx: float, wy: float, wz: float, dt: float) -> None: ...
    def matrix(self) -> Mat3: ...
    def euler(self) -> tuple[float, float, float]: ...
    def quat(self) -> Quat: ...


class _View:
    """A mechanisation as a view over a state record (its own, or the core's)."""

    name = ""
    _quaternion = False

    def __init__(self, psi0_rad: float, singular_pitch_rad: float = math.radians(85.0),
                 state: Any = None) -> None:
        self.psi0 = psi0_rad
        self.cos_limit = math.cos(singular_pitch_rad)
        self._st = new_state() if state is None else state
        self.set_attitude(0.0, 0.0, 0.0)

    @property
    def near_singularity(self) -> bool:
        return bool(self._st[0]["near_singularity"] != 0.0)

    def set_attitude(self, alpha: float, beta: float, gamma: float) -> None:
        set_attitude(self._st[0], self._quaternion, self.cos_limit, self.psi0, alpha, beta, gamma)

    def matrix(self) -> Mat3:
        c = self._st[0]["c_nb"].tolist()
        return (c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7], c[8])

    def euler(self) -> tuple[float, float, float]:
        a, b, g = attitude_euler(self._st[0], self._quaternion, self.psi0)
        return float(a), float(b), float(g)

    def quat(self) -> Quat:
        w, x, y, z = attitude_quat(self._st[0], self._quaternion, self.psi0)
        return float(w), float(x), float(y), float(z)


class EulerMechanisation(_View):
    """The paper's heading–pitch–bank angles integrated from Euler-angle rates."""

    name = "euler"

    @property
    def alpha(self) -> float:
        return float(self._st[0]["euler_rad"][0])

    @property
    def beta(self) -> float:
        return float(self._st[0]["euler_rad"][1])

    @property
    def gamma(self) -> float:
        return float(self._st[0]["euler_rad"][2])

    def step(self, wx: float, wy: float, wz: float, dt: float) -> None:
        euler_step(self._st[0], self.cos_limit, self.psi0, wx, wy, wz, dt)


class QuaternionMechanisation(_View):
    """Body→ENU quaternion integrated with the exact constant-rate increment (no singularity
    in the integration; only the displayed Euler angles degrade)."""

    name = "quaternion"
    _quaternion = True

    @property
    def q(self) -> Quat:
        return self.quat()

    def step(self, wx: float, wy: float, wz: float, dt: float) -> None:
        quaternion_step(self._st[0], wx, wy, wz, dt)


def make_mechanisation(name: str, psi0_rad: float, singular_pitch_rad: float,
                       state: Any = None) -> Mechanisation:
    if name == "euler":
        return EulerMechanisation(psi0_rad, singular_pitch_rad, state)
    if name == "quaternion":
        return QuaternionMechanisation(psi0_rad, singular_pitch_rad, state)
    raise ValueError(f"mechanisation must be 'euler' or 'quaternion', not {name!r}")
