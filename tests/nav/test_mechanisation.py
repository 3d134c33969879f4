"""Zero tests, analytic error cases and the two mechanisations (issue 4, 'Must show')."""

from __future__ import annotations

import math

import numpy as np
import pytest
from navdata import ImuData, arrays, make_config, perfect_imu, run_core

from ins_nav_core.attitude import (
    euler_rates,
    euler_to_matrix,
    euler_to_quat,
    matrix_to_euler,
    quat_to_matrix,
    quat_to_matrix_array,
    rotation_angle_between,
)
from ins_nav_core.core import NavCore
from ins_nav_core.mechanisation import EulerMechanisation, QuaternionMechanisation
from ins_sim.trajectory import make_trajectory

G = 9.80665
MECHS = ("euler", "quaternion")


def _core(mech: str, **kw: object) -> NavCore:
    return NavCore(make_config(mechanisation=mech, righting=False, compensation=False, **kw))


# ------------------------------------------------------------------ conventions


def test_matrix_matches_truth_convention_and_round_trips() -> None:
    rng = np.random.default_rng(1)
    for _ in range(200):
        a, g = rng.uniform(-math.pi, math.pi, 2)
        b = rng.uniform(-1.5, 1.5)
        psi0 = rng.uniform(-math.pi, math.pi)
        c = euler_to_matrix(a, b, g, psi0)
        assert np.allclose(quat_to_matrix(euler_to_quat(a, b, g, psi0)), c, atol=1e-12)
        a2, b2, g2 = matrix_to_euler(c, psi0)
        assert np.allclose(euler_to_matrix(a2, b2, g2, psi0), c, atol=1e-9)
        m = np.array(c).reshape(3, 3)
        assert np.allclose(m @ m.T, np.eye(3), atol=1e-12)
    # Against ins_sim (the lead's independent implementation of the paper convention).
    tr = make_trajectory("gyrating")
    s = tr.sample(np.linspace(10, 30, 50))
    mine = np.array([euler_to_matrix(*e, tr.initial_yaw_rad) for e in s.euler_rad])
    assert np.allclose(mine.reshape(-1, 3, 3), quat_to_matrix_array(s.quat_nb), atol=1e-12)


def test_paper_signs() -> None:
    """Bank positive = right side down; pitch positive = nose up; heading CCW; 90° = north."""
    psi0 = math.radians(90.0)
    c = np.array(euler_to_matrix(0.0, 0.0, 0.0, psi0)).reshape(3, 3)
    assert np.allclose(c @ [1, 0, 0], [0, 1, 0], atol=1e-12)  # forward = north
    c = np.array(euler_to_matrix(0.2, 0.0, 0.0, psi0)).reshape(3, 3)
    assert (c @ [0, -1, 0])[2] < 0  # right side (−y_imu) goes down
    c = np.array(euler_to_matrix(0.0, 0.2, 0.0, psi0)).reshape(3, 3)
    assert (c @ [1, 0, 0])[2] > 0  # nose up
    c = np.array(euler_to_matrix(0.0, 0.0, 0.2, psi0)).reshape(3, 3)
    assert (c @ [1, 0, 0])[0] < 0  # CCW from north turns the nose west
    # DESIGN.md §4 rate equations with board rates (ω_xb = −ω_y, ω_yb = ω_x, ω_zb = ω_z).
    a, b, wx, wy, wz = 0.3, -0.4, 0.1, -0.2, 0.05
    wxb, wyb, wzb = -wy, wx, wz
    expect = (wyb + math.tan(b) * (math.sin(a) * wxb - math.cos(a) * wzb),
              math.cos(a) * wxb + math.sin(a) * wzb,
              (-math.sin(a) * wxb + math.cos(a) * wzb) / math.cos(b))
    assert np.allclose(euler_rates(a, b, wx, wy, wz), expect, atol=1e-15)


# ------------------------------------------------------------------ zero tests


@pytest.mark.parametrize("mech", MECHS)
@pytest.mark.parametrize(
    ("scenario", "pos_tol_m", "att_tol_deg"),
    [("static_level", 1e-9, 1e-9), ("gyrating", 0.2, 0.005), ("turntable", 1e-6, 1e-6),
     ("drive", 0.1, 0.05)],
)
def test_perfect_imu_integrates_back_to_the_trajectory(
    mech: str, scenario: str, pos_tol_m: float, att_tol_deg: float
) -> None:
    """Static rest (initialisation window), then motion: position and attitude match truth."""
    tr = make_trajectory(scenario)
    data = perfect_imu(tr, 60.0)
    idx, outs = run_core(_core(mech, init_duration_s=5.0), data)
    assert outs, "never initialised"
    assert data.truth is not None
    r = arrays(outs)
    truth_p = data.truth.pos_n_m[idx] - data.truth.pos_n_m[idx[0]]
    assert np.abs(r["pos"] - truth_p).max() < pos_tol_m
    assert np.abs(r["vel"] - data.truth.vel_n_m_s[idx]).max() < pos_tol_m
    att = np.degrees(rotation_angle_between(r["quat"], data.truth.quat_nb[idx]))
    assert att.max() < att_tol_deg
    # The motion really happened (the test can fail): the truth moved or turned.
    if scenario != "static_level":
        moved = np.abs(truth_p).max() > 1.0 or np.ptp(data.truth.euler_rad[idx], axis=0).max() > 1
        assert moved


@pytest.mark.parametrize("mech", MECHS)
@pytest.mark.parametrize("heading_deg", [90.0, 0.0, -30.0])
def test_initial_heading_rotates_the_solution(mech: str, heading_deg: float) -> None:
    tr = make_trajectory("drive", initial_yaw_rad=math.radians(heading_deg))
    data = perfect_imu(tr, 40.0)
    idx, outs = run_core(_core(mech, initial_heading_deg=heading_deg), data)
    assert data.truth is not None
    r = arrays(outs)
    truth_p = data.truth.pos_n_m[idx] - data.truth.pos_n_m[idx[0]]
    assert np.abs(r["pos"] - truth_p).max() < 0.1
    assert np.abs(truth_p).max() > 10.0


# ------------------------------------------------------------------ analytic cases


def _static(seconds: float, rate_hz: float = 300.0) -> ImuData:
    return perfect_imu(make_trajectory("static_level"), seconds, rate_hz)


def _after_init(data: ImuData, start_s: float) -> np.ndarray:
    return np.asarray(data.t_ns * 1e-9 >= start_s)


@pytest.mark.parametrize("mech", MECHS)
def test_one_degree_attitude_error_gives_308_m_after_60_s(mech: str) -> None:
    """DESIGN.md §5: 1° tilt error, perfect sensors: 308.1 m and 10.27 m/s after 60 s."""
    data = _static(0.0)
    core = _core(mech, init_duration_s=1.0)
    data = _static(1.0 + 60.0 + 1 / 300)
    # Initialise on the level board, then tilt the *estimate* by 1° of pitch.
    n_init = 301
    run_core(core, ImuData(data.t_ns[:n_init], data.accel[:n_init], data.rate[:n_init]))
    assert core.phase.name == "NAVIGATING"
    core.mech.set_attitude(0.0, math.radians(1.0), 0.0)
    _, outs = run_core(core, ImuData(data.t_ns[n_init:], data.accel[n_init:], data.rate[n_init:]))
    r = arrays(outs)
    k = int(np.argmin(np.abs(r["t_s"] - r["t_s"][0] - 60.0)))
    dist = float(np.hypot(*r["pos"][k, :2]))
    speed = float(np.hypot(*r["vel"][k, :2]))
    expect = G * math.sin(math.radians(1.0))
    assert dist == pytest.approx(0.5 * expect * 60.0**2, rel=2e-3)
    assert dist == pytest.approx(308.1, abs=0.6)
    assert speed == pytest.approx(10.27, abs=0.02)


@pytest.mark.parametrize("mech", MECHS)
@pytest.mark.parametrize("axis", [0, 1])
def test_horizontal_accelerometer_bias_gives_half_b_t_squared(mech: str, axis: int) -> None:
    b = 0.05
    data = _static(5.0 + 30.0)
    late = _after_init(data, 5.0 + 1 / 600)
    data.accel[late, axis] += b
    idx, outs = run_core(_core(mech), data)
    r = arrays(outs)
    t_run = data.t_ns[idx] * 1e-9 - 5.0
    expect = 0.5 * b * t_run**2
    # Forward (x_imu) is north (y_n), left (y_imu) is west (−x_n).
    got = r["pos"][:, 1] if axis == 0 else -r["pos"][:, 0]
    assert got[-1] == pytest.approx(expect[-1], rel=1e-2)
    assert np.abs(got - expect).max() < 0.01 * expect[-1] + 1e-3


@pytest.mark.parametrize("mech", MECHS)
def test_horizontal_gyro_bias_gives_tilt_wt_and_position_g_w_t3_over_6(mech: str) -> None:
    w = math.radians(0.1)
    data = _static(5.0 + 30.0)
    late = _after_init(data, 5.0 + 1 / 600)
    data.rate[late, 0] += w  # about forward: bank
    idx, outs = run_core(_core(mech), data)
    r = arrays(outs)
    t_run = data.t_ns[idx] * 1e-9 - 5.0
    assert r["euler"][-1, 0] == pytest.approx(w * t_run[-1], rel=1e-3)
    # Bank right-side-down tips gravity toward the right (east for forward = north): the
    # computed specific force leaks to −east... position magnitude g·ω·t³/6.
    dist = np.hypot(r["pos"][:, 0], r["pos"][:, 1])
    expect = G * w * t_run**3 / 6
    assert dist[-1] == pytest.approx(expect[-1], rel=1e-2)
    assert abs(r["pos"][-1, 1]) < 1e-3 * dist[-1]  # no northward error from a bank error


@pytest.mark.parametrize("mech", MECHS)
@pytest.mark.parametrize("axis", ["bank", "pitch", "heading"])
def test_constant_rate_rotation_ends_at_the_exact_attitude(mech: str, axis: str) -> None:
    """A constant body rate about one axis for 2 s from level."""
    rate = math.radians(20.0)
    comp = {"bank": 0, "pitch": 1, "heading": 2}[axis]
    m = EulerMechanisation(math.pi / 2) if mech == "euler" else QuaternionMechanisation(math.pi / 2)
    w = [0.0, 0.0, 0.0]
    # paper bank α̇ = ω_x; pitch β̇ = −ω_y; heading γ̇ = ω_z (from level)
    w[comp] = rate if comp != 1 else -rate
    dt = 1 / 300
    for _ in range(600):
        m.step(w[0], w[1], w[2], dt)
    e = np.array(m.euler())
    expect = np.zeros(3)
    expect[comp] = rate * 2.0
    assert np.allclose(e, expect, atol=1e-9)


# ------------------------------------------------------------------ Euler vs quaternion


def test_euler_and_quaternion_agree_away_from_the_singularity() -> None:
    tr = make_trajectory("gyrating", gyrate_amplitude_deg=50.0)
    data = perfect_imu(tr, 40.0)
    rng = np.random.default_rng(7)
    data.accel += rng.normal(0, 0.05, data.accel.shape)
    data.rate += rng.normal(0, 0.003, data.rate.shape)
    _, oe = run_core(_core("euler"), data)
    _, oq = run_core(_core("quaternion"), data)
    re, rq = arrays(oe), arrays(oq)
    assert np.degrees(rotation_angle_between(re["quat"], rq["quat"])).max() < 0.01
    assert np.abs(re["pos"] - rq["pos"]).max() < 0.05


def test_euler_reports_the_singularity_and_stays_valid() -> None:
    """Pitch up through 90° and back: Euler flags it and still matches the quaternion."""
    cases = []
    for cls in (EulerMechanisation, QuaternionMechanisation):
        m = cls(math.pi / 2, math.radians(85.0))
        flagged = False
        dt = 1 / 300
        # nose up at 30 °/s for 4 s (to 120°: over the top), then a roll, then back
        for k in range(2400):
            wy = -math.radians(30.0) if k < 1200 else 0.0
            wx = math.radians(10.0) if 1200 <= k < 1800 else 0.0
            wy = wy if k < 1200 else (math.radians(30.0) if k >= 1800 else 0.0)
            m.step(wx, wy, 0.0, dt)
            flagged |= m.near_singularity
        cases.append((flagged, m.quat()))
    (fe, qe), (fq, qq) = cases
    assert fe and not fq
    ang = rotation_angle_between(np.array([qe]), np.array([qq]))[0]
    assert math.degrees(ang) < 0.05
