"""Truth trajectories shared by the simulated sensor board and the simulated GPS receiver.

Every trajectory is analytic: attitude as paper Euler angles with their exact time derivatives,
position with exact velocity and acceleration. Body rates and specific force follow from them
exactly, so a perfect IMU generated here integrates back to the trajectory (the navigation's
zero test) up to the integrator's own error.

Frames and conventions (INTERFACE.md):

- navigation frame ``n``: ENU (x east, y north, z up), origin at the trajectory start;
- body frame ``b``: ``imu_link``, REP-103 (x forward, y left, z up);
- paper Euler angles ``euler_rad = (α, β, γ)``: bank α about the forward axis (positive = right
  side down), pitch β about the transverse axis (positive = nose up), heading γ about the
  vertical (positive = counter-clockwise from above, 0 = initial heading).

With ψ = ψ0 + γ the ENU yaw of the forward axis (ψ0 = ``initial_yaw_rad``, default north =
π/2), θ = −β and φ = α, the body→ENU rotation is the aerospace Z-Y-X sequence
``C_nb = Rz(ψ)·Ry(θ)·Rx(φ)`` in FLU axes. Body rates from Euler-angle rates::

    ω_x = φ̇ − ψ̇·sinθ
    ω_y = θ̇·cosφ + ψ̇·sinφ·cosθ
    ω_z = −θ̇·sinφ + ψ̇·cosφ·cosθ

and the specific force is ``f_b = C_nbᵀ·(a_n + (0, 0, g))`` (at rest and level: (0, 0, +g)).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "RATE_TABLE_PLAN",
    "SCENARIOS",
    "TUMBLE_POSES_DEG",
    "Trajectory",
    "TruthState",
    "euler_to_quat_nb",
    "make_trajectory",
]

Array = NDArray[np.float64]
GRAVITY_M_S2 = 9.80665
# ETH Zurich, Hönggerberg campus (approximate), height above the WGS-84 ellipsoid.
DEFAULT_ORIGIN_LLH = (47.40830, 8.50760, 540.0)


@dataclass(frozen=True)
class TruthState:
    """Truth at the times ``t_s`` (shape (N,)); vectors are (N, 3), quaternions (N, 4)."""

    t_s: Array
    pos_n_m: Array
    vel_n_m_s: Array
    acc_n_m_s2: Array
    euler_rad: Array
    quat_nb: Array
    rate_b_rad_s: Array
    specific_force_b_m_s2: Array


@dataclass(frozen=True)
class _Motion:
    """Values and first derivatives returned by a scenario's motion function."""

    euler: Array  # (N, 3) α, β, γ
    euler_dot: Array  # (N, 3)
    pos: Array  # (N, 3)
    vel: Array
    acc: Array


MotionFn = Callable[[Array], _Motion]


def euler_to_quat_nb(euler_rad: Array, initial_yaw_rad: float) -> Array:
    """Quaternion (w, x, y, z) of C_nb for paper Euler angles (N, 3)."""
    phi = euler_rad[:, 0]
    theta = -euler_rad[:, 1]
    psi = initial_yaw_rad + euler_rad[:, 2]
    cr, sr = np.cos(phi / 2), np.sin(phi / 2)
    cp, sp = np.cos(theta / 2), np.sin(theta / 2)
    cy, sy = np.cos(psi / 2), np.sin(psi / 2)
    return np.stack(
        [
            cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
        ],
        axis=1,
    )


def _c_nb(euler_rad: Array, initial_yaw_rad: float) -> Array:
    """Rotation matrices body→ENU, shape (N, 3, 3)."""
    phi = euler_rad[:, 0]
    theta = -euler_rad[:, 1]
    psi = initial_yaw_rad + euler_rad[:, 2]
    cf, sf = np.cos(phi), np.sin(phi)
    ct, st = np.cos(theta), np.sin(theta)
    cp, sp = np.cos(psi), np.sin(psi)
    c = np.empty((len(phi), 3, 3))
    c[:, 0, 0] = cp * ct
    c[:, 0, 1] = cp * st * sf - sp * cf
    c[:, 0, 2] = cp * st * cf + sp * sf
    c[:, 1, 0] = sp * ct
    c[:, 1, 1] = sp * st * sf + cp * cf
    c[:, 1, 2] = sp * st * cf - cp * sf
    c[:, 2, 0] = -st
    c[:, 2, 1] = ct * sf
    c[:, 2, 2] = ct * cf
    return c


@dataclass(frozen=True)
class Trajectory:
    """A named truth trajectory; ``sample`` is pure and vectorised over time."""

    name: str
    duration_s: float
    motion: MotionFn = field(repr=False)
    initial_yaw_rad: float = math.pi / 2
    origin_llh: tuple[float, float, float] = DEFAULT_ORIGIN_LLH
    gravity_m_s2: float = GRAVITY_M_S2
    rest_s: float = 0.0  # length of the initial at-rest period (for initialisation)

    def sample(self, t_s: Array | float) -> TruthState:
        t = np.atleast_1d(np.asarray(t_s, dtype=np.float64))
        m = self.motion(t)
        phi, theta = m.euler[:, 0], -m.euler[:, 1]
        dphi, dtheta, dpsi = m.euler_dot[:, 0], -m.euler_dot[:, 1], m.euler_dot[:, 2]
        cf, sf, ct, st = np.cos(phi), np.sin(phi), np.cos(theta), np.sin(theta)
        rate = np.stack(
            [dphi - dpsi * st, dtheta * cf + dpsi * sf * ct, -dtheta * sf + dpsi * cf * ct],
            axis=1,
        )
        c = _c_nb(m.euler, self.initial_yaw_rad)
        f_n = m.acc + np.array([0.0, 0.0, self.gravity_m_s2])
        f_b = np.einsum("nji,nj->ni", c, f_n)
        return TruthState(
            t_s=t,
            pos_n_m=m.pos,
            vel_n_m_s=m.vel,
            acc_n_m_s2=m.acc,
            euler_rad=m.euler,
            quat_nb=euler_to_quat_nb(m.euler, self.initial_yaw_rad),
            rate_b_rad_s=rate,
            specific_force_b_m_s2=f_b,
        )


# --------------------------------------------------------------------------- scenarios


def _zeros(t: Array) -> Array:
    return np.zeros((len(t), 3))


def _static(euler0: tuple[float, float, float]) -> MotionFn:
    def motion(t: Array) -> _Motion:
        e = np.tile(np.asarray(euler0, dtype=np.float64), (len(t), 1))
        z = _zeros(t)
        return _Motion(e, z, z, z.copy(), z.copy())

    return motion


def _smoothstep(t: Array, t0: float, ramp_s: float) -> tuple[Array, Array]:
    """C¹ envelope 0→1 over [t0, t0 + ramp_s] (3u² − 2u³) and its derivative."""
    u = np.clip((t - t0) / ramp_s, 0.0, 1.0)
    inside = (t > t0) & (t < t0 + ramp_s)
    e = u * u * (3.0 - 2.0 * u)
    de = np.where(inside, 6.0 * u * (1.0 - u) / ramp_s, 0.0)
    return e, de


def _gyrating(
    rest_s: float, amp_bank_deg: float, amp_pitch_deg: float, amp_heading_deg: float,
    period_s: float, ramp_s: float,
) -> MotionFn:
    """Slow gyrating hand motion about a fixed point (the paper's dynamic test, §7.2)."""
    w = 2.0 * math.pi / period_s
    amps = np.radians([amp_bank_deg, amp_pitch_deg, amp_heading_deg])
    # Incommensurate frequencies so the motion gyrates rather than rocks; every angle starts at
    # zero and stays within its amplitude (|pitch| ≤ 0.8·70° = 56°, clear of the singularity).
    freqs = np.array([w, w * 1.31, w * 0.73])

    def motion(t: Array) -> _Motion:
        env, denv = _smoothstep(t, rest_s, ramp_s)
        tau = np.maximum(t - rest_s, 0.0)[:, None]
        s = np.sin(freqs * tau)
        c = np.cos(freqs * tau) * freqs
        moving = (t > rest_s)[:, None]
        e = amps * env[:, None] * s
        de = amps * (denv[:, None] * s + env[:, None] * np.where(moving, c, 0.0))
        z = _zeros(t)
        return _Motion(e, de, z, z.copy(), z.copy())

    return motion


def _turntable(rest_s: float, rate_deg_s: float, ramp_s: float, axis: str) -> MotionFn:
    """Rotation at constant rate after a linear ramp (board centred on the table)."""
    r = math.radians(rate_deg_s)
    idx = {"bank": 0, "pitch": 1, "heading": 2}[axis]

    def motion(t: Array) -> _Motion:
        tau = np.clip(t - rest_s, 0.0, None)
        in_ramp = tau < ramp_s
        rate = np.where(in_ramp, r * tau / ramp_s, r)
        angle = np.where(
            in_ramp, 0.5 * r * tau * tau / ramp_s, 0.5 * r * ramp_s + r * (tau - ramp_s)
        )
        e = _zeros(t)
        de = _zeros(t)
        e[:, idx] = angle
        de[:, idx] = rate
        z = _zeros(t)
        return _Motion(e, de, z, z.copy(), z.copy())

    return motion


#: Six-position tumble plus six oblique poses (paper Euler angles α, β, γ in degrees): the six
#: faces (z up, z down, left side up, left side down, nose up, nose down) give every
#: accelerometer ±1 g; the oblique poses make the full model (scale factors and cross-axis
#: terms) observable from |f| = g alone (issue 16: at least nine distinct orientations).
TUMBLE_POSES_DEG: tuple[tuple[float, float, float], ...] = (
    (0.0, 0.0, 0.0), (180.0, 0.0, 20.0), (90.0, 0.0, 40.0), (-90.0, 0.0, 60.0),
    (0.0, 90.0, 80.0), (0.0, -90.0, 100.0),
    (45.0, 35.0, 0.0), (-45.0, 35.0, 30.0), (135.0, 35.0, 60.0), (-135.0, 35.0, 90.0),
    (45.0, -35.0, 120.0), (-135.0, -35.0, 150.0),
)

#: Rate-table plan: (axis, rate °/s, whole turns) per spin, in order.
RATE_TABLE_PLAN: tuple[tuple[str, float, int], ...] = tuple(
    (axis, rate, 1) for axis in ("bank", "pitch", "heading") for rate in (30.0, -30.0, 60.0, -60.0)
)


def _tumble(
    rest_s: float, hold_s: float, move_s: float, poses_deg: tuple[tuple[float, float, float], ...]
) -> tuple[MotionFn, float]:
    """Board held still in each pose, smooth (C¹) moves of ``move_s`` between them.

    Pose 0 is held for ``rest_s``, every later pose for ``hold_s``; each Euler angle goes from
    one pose to the next along a smoothstep, so rates and specific force stay continuous.
    """
    poses = np.radians(np.asarray(poses_deg, dtype=np.float64))
    starts = rest_s + np.arange(len(poses) - 1) * (move_s + hold_s)  # start of move k → k + 1
    end = float(rest_s + (len(poses) - 1) * (move_s + hold_s))

    def motion(t: Array) -> _Motion:
        e = np.tile(poses[0], (len(t), 1))
        de = _zeros(t)
        for k, t0 in enumerate(starts):
            env, denv = _smoothstep(t, float(t0), move_s)
            step = poses[k + 1] - poses[k]
            e += env[:, None] * step
            de += denv[:, None] * step
        z = _zeros(t)
        return _Motion(e, de, z, z.copy(), z.copy())

    return motion, end


def _rate_table(
    rest_s: float, plan: tuple[tuple[str, float, int], ...], ramp_s: float, pause_s: float
) -> tuple[MotionFn, float]:
    """Spins about one body axis at a time: rest, ramp up, constant rate, ramp down, pause.

    Each spin turns by exactly its whole number of turns (the constant-rate part lasts
    ``turns·360°/|rate| − ramp_s``), so the board is back in its start pose after each; only one
    Euler angle moves at a time, which makes the body rate exactly ±rate on that axis (bank → x,
    heading → z, pitch → −y for the level start pose).
    """
    idx = {"bank": 0, "pitch": 1, "heading": 2}
    spins: list[tuple[float, int, float, float]] = []  # (t0, axis, rate rad/s, plateau s)
    t0 = rest_s
    for axis, rate_deg_s, turns in plan:
        if axis not in idx or rate_deg_s == 0.0 or turns < 1:
            raise ValueError(f"rate table: bad spin ({axis!r}, {rate_deg_s}, {turns})")
        plateau = turns * 360.0 / abs(rate_deg_s) - ramp_s
        if plateau < 0.0:
            raise ValueError(f"rate table: {rate_deg_s} °/s is too fast for {turns} turn(s)")
        spins.append((t0, idx[axis], math.radians(rate_deg_s), plateau))
        t0 += 2.0 * ramp_s + plateau + pause_s
    end = t0

    def motion(t: Array) -> _Motion:
        e = _zeros(t)
        de = _zeros(t)
        for s0, j, r, plateau in spins:
            tau = np.clip(t - s0, 0.0, 2.0 * ramp_s + plateau)
            t1, t2 = ramp_s, ramp_s + plateau
            up = tau < t1
            flat = (tau >= t1) & (tau < t2)
            down = tau >= t2
            td = tau - t2
            rate = np.where(up, r * tau / ramp_s,
                            np.where(flat, r, r * (1.0 - td / ramp_s)))
            angle = np.where(
                up, 0.5 * r * tau * tau / ramp_s,
                np.where(flat, 0.5 * r * ramp_s + r * (tau - t1),
                         0.5 * r * ramp_s + r * plateau + r * (td - 0.5 * td * td / ramp_s)))
            e[:, j] += angle
            de[:, j] += np.where(down & (td >= ramp_s), 0.0, rate)
        z = _zeros(t)
        return _Motion(e, de, z, z.copy(), z.copy())

    return motion, end


@dataclass(frozen=True)
class _Segment:
    """A drive segment: constant longitudinal acceleration or constant yaw rate, not both."""

    t0: float
    duration: float
    accel: float  # m/s²
    yaw_rate: float  # rad/s
    pos0: tuple[float, float]
    heading0: float  # γ at start (rad)
    speed0: float


def _drive_segments(rest_s: float, initial_yaw_rad: float) -> list[_Segment]:
    """A car run: rest, accelerate, straights and 90° turns, brake, rest (about 120 s)."""
    plan: list[tuple[float, float, float]] = [  # (duration s, accel m/s², yaw rate °/s)
        (rest_s, 0.0, 0.0),
        (6.0, 2.0, 0.0),  # 0 → 12 m/s
        (15.0, 0.0, 0.0),
        (10.0, 0.0, 9.0),  # left 90°
        (20.0, 0.0, 0.0),
        (10.0, 0.0, -9.0),  # right 90°
        (15.0, 0.0, 0.0),
        (10.0, 0.0, 18.0),  # left 180°
        (10.0, 0.0, 0.0),
        (8.0, -1.5, 0.0),  # 12 → 0 m/s
        (10.0, 0.0, 0.0),
    ]
    segs: list[_Segment] = []
    t0, x, y, heading, speed = 0.0, 0.0, 0.0, 0.0, 0.0
    for duration, accel, yaw_deg_s in plan:
        r = math.radians(yaw_deg_s)
        seg = _Segment(t0, duration, accel, r, (x, y), heading, speed)
        segs.append(seg)
        x, y, heading, speed = _segment_end(seg, initial_yaw_rad)
        t0 += duration
    return segs


def _segment_state(
    seg: _Segment, tau: Array, initial_yaw_rad: float
) -> tuple[Array, Array, Array, Array, Array]:
    """Position (x, y), velocity, acceleration (N, 2 each), heading γ and its rate (N,)."""
    psi0 = initial_yaw_rad + seg.heading0
    v0, a, r = seg.speed0, seg.accel, seg.yaw_rate
    n = len(tau)
    if r == 0.0:
        s = v0 * tau + 0.5 * a * tau * tau
        v = v0 + a * tau
        u = np.array([math.cos(psi0), math.sin(psi0)])
        pos = np.asarray(seg.pos0) + s[:, None] * u
        vel = v[:, None] * u
        acc = np.full((n, 2), a) * u
        gamma = np.full(n, seg.heading0)
        gamma_dot = np.zeros(n)
    else:
        psi = psi0 + r * tau
        rad = v0 / r
        pos = np.asarray(seg.pos0) + rad * np.stack(
            [np.sin(psi) - math.sin(psi0), -(np.cos(psi) - math.cos(psi0))], axis=1
        )
        vel = v0 * np.stack([np.cos(psi), np.sin(psi)], axis=1)
        acc = v0 * r * np.stack([-np.sin(psi), np.cos(psi)], axis=1)
        gamma = seg.heading0 + r * tau
        gamma_dot = np.full(n, r)
    return pos, vel, acc, gamma, gamma_dot


def _segment_end(seg: _Segment, initial_yaw_rad: float) -> tuple[float, float, float, float]:
    pos, vel, _, gamma, _ = _segment_state(seg, np.array([seg.duration]), initial_yaw_rad)
    return float(pos[0, 0]), float(pos[0, 1]), float(gamma[0]), float(np.hypot(*vel[0]))


def _drive(rest_s: float, initial_yaw_rad: float) -> tuple[MotionFn, float]:
    segs = _drive_segments(rest_s, initial_yaw_rad)
    end = segs[-1].t0 + segs[-1].duration

    def motion(t: Array) -> _Motion:
        n = len(t)
        e, de = np.zeros((n, 3)), np.zeros((n, 3))
        pos, vel, acc = np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((n, 3))
        tc = np.clip(t, 0.0, end)
        for i, seg in enumerate(segs):
            last = i == len(segs) - 1
            mask = (tc >= seg.t0) & ((tc < seg.t0 + seg.duration) | last)
            if not mask.any():
                continue
            p, v, a, g, gd = _segment_state(seg, tc[mask] - seg.t0, initial_yaw_rad)
            pos[mask, :2], vel[mask, :2], acc[mask, :2] = p, v, a
            e[mask, 2], de[mask, 2] = g, gd
        return _Motion(e, de, pos, vel, acc)

    return motion, end


SCENARIOS = ("static_level", "static_tilted", "gyrating", "turntable", "drive", "tumble",
             "rate_table")


def make_trajectory(
    name: str,
    *,
    duration_s: float = 120.0,
    rest_s: float = 10.0,
    initial_yaw_rad: float = math.pi / 2,
    origin_llh: tuple[float, float, float] = DEFAULT_ORIGIN_LLH,
    gravity_m_s2: float = GRAVITY_M_S2,
    tilt_bank_deg: float = 10.0,
    tilt_pitch_deg: float = 5.0,
    gyrate_amplitude_deg: float = 70.0,
    gyrate_period_s: float = 8.0,
    turntable_rate_deg_s: float = 30.0,
    turntable_axis: str = "heading",
    tumble_hold_s: float = 10.0,
    tumble_move_s: float = 4.0,
    tumble_poses_deg: tuple[tuple[float, float, float], ...] = TUMBLE_POSES_DEG,
    rate_table_plan: tuple[tuple[str, float, int], ...] = RATE_TABLE_PLAN,
    rate_table_ramp_s: float = 2.0,
    rate_table_pause_s: float = 5.0,
) -> Trajectory:
    """Build the named scenario (one of :data:`SCENARIOS`).

    ``rest_s`` is the at-rest period at the start of the moving scenarios (for the
    initialisation window). ``duration_s`` is informational for the static, gyrating and
    turntable scenarios (they are defined for all t ≥ 0); the drive, the tumble (``rest_s`` in
    the first pose, then ``tumble_hold_s`` in each further pose of ``tumble_poses_deg``, moves
    of ``tumble_move_s``) and the rate table (``rate_table_plan``: whole turns about one axis at
    a time, ramps of ``rate_table_ramp_s``, pauses of ``rate_table_pause_s``) have their own;
    both hold still after their end.
    """
    if name == "static_level":
        motion: MotionFn = _static((0.0, 0.0, 0.0))
    elif name == "static_tilted":
        motion = _static((math.radians(tilt_bank_deg), math.radians(tilt_pitch_deg), 0.0))
    elif name == "gyrating":
        # Bank and pitch up to the amplitude (the paper's deflections up to 70°), heading less.
        a = gyrate_amplitude_deg
        motion = _gyrating(rest_s, a, a * 0.8, a * 0.5, gyrate_period_s, ramp_s=3.0)
    elif name == "turntable":
        if turntable_axis not in ("bank", "pitch", "heading"):
            raise ValueError(
                f"turntable_axis must be bank, pitch or heading, not {turntable_axis!r}"
            )
        motion = _turntable(rest_s, turntable_rate_deg_s, ramp_s=2.0, axis=turntable_axis)
    elif name == "drive":
        motion, duration_s = _drive(rest_s, initial_yaw_rad)
    elif name == "tumble":
        motion, duration_s = _tumble(rest_s, tumble_hold_s, tumble_move_s, tumble_poses_deg)
        duration_s += tumble_hold_s
    elif name == "rate_table":
        motion, duration_s = _rate_table(rest_s, rate_table_plan, rate_table_ramp_s,
                                         rate_table_pause_s)
    else:
        raise ValueError(f"unknown scenario {name!r}; choose one of {', '.join(SCENARIOS)}")
    return Trajectory(
        name=name,
        duration_s=duration_s,
        motion=motion,
        initial_yaw_rad=initial_yaw_rad,
        origin_llh=origin_llh,
        gravity_m_s2=gravity_m_s2,
        rest_s=0.0 if name.startswith("static") else rest_s,
    )
