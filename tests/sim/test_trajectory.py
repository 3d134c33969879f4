"""The truth trajectories are self-consistent: derivatives, rates, specific force, continuity."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ins_sim.trajectory import SCENARIOS, make_trajectory


def _quat_mul(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    w1, x1, y1, z1 = p.T
    w2, x2, y2, z2 = q.T
    return np.stack([
        w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
        w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
        w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
        w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
    ], axis=1)


def _rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    qv = np.concatenate([np.zeros((len(v), 1)), v], axis=1)
    conj = q * np.array([1.0, -1.0, -1.0, -1.0])
    return _quat_mul(_quat_mul(q, qv), conj)[:, 1:]


@pytest.mark.parametrize("name", SCENARIOS)
def test_derivatives_are_consistent(name: str) -> None:
    traj = make_trajectory(name)
    t = np.linspace(0.5, min(traj.duration_s, 110.0), 4001)
    h = 1e-5
    a, b, c = traj.sample(t - h), traj.sample(t), traj.sample(t + h)
    vel_num = (c.pos_n_m - a.pos_n_m) / (2 * h)
    acc_num = (c.vel_n_m_s - a.vel_n_m_s) / (2 * h)
    # Segment boundaries of the drive are kinks in acceleration: compare away from them.
    ok = np.linalg.norm(acc_num - b.acc_n_m_s2, axis=1) < 1e-3
    assert ok.mean() > 0.99
    np.testing.assert_allclose(vel_num, b.vel_n_m_s, atol=1e-5)
    # Body rate from the quaternion derivative: q̇ = ½ q ⊗ (0, ω).
    dq = (c.quat_nb - a.quat_nb) / (2 * h)
    conj = b.quat_nb * np.array([1.0, -1.0, -1.0, -1.0])
    omega = 2.0 * _quat_mul(conj, dq)[:, 1:]
    good = np.linalg.norm(omega - b.rate_b_rad_s, axis=1) < 1e-5
    assert good.mean() > 0.99
    # Specific force rotated to ENU minus gravity is the kinematic acceleration.
    f_n = _rotate(b.quat_nb, b.specific_force_b_m_s2)
    np.testing.assert_allclose(f_n - [0, 0, traj.gravity_m_s2], b.acc_n_m_s2, atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(b.quat_nb, axis=1), 1.0, atol=1e-12)


def test_static_level_reads_plus_g_and_points_north() -> None:
    s = make_trajectory("static_level").sample(np.array([0.0, 50.0]))
    np.testing.assert_allclose(s.specific_force_b_m_s2, [[0, 0, 9.80665]] * 2, atol=1e-12)
    # Forward axis (body x) is north in ENU with the default initial heading.
    fwd = _rotate(s.quat_nb, np.array([[1.0, 0.0, 0.0]] * 2))
    np.testing.assert_allclose(fwd, [[0, 1, 0]] * 2, atol=1e-12)


def test_tilt_signs_follow_the_paper() -> None:
    # Bank positive = right side down: gravity then has a component along +y (left is up, so
    # the specific force, which points up, leans toward the left axis).
    s = make_trajectory("static_tilted", tilt_bank_deg=10.0, tilt_pitch_deg=0.0).sample(0.0)
    assert s.specific_force_b_m_s2[0, 1] == pytest.approx(9.80665 * math.sin(math.radians(10)))
    # Pitch positive = nose up: the specific force leans toward forward... i.e. f_x > 0.
    s = make_trajectory("static_tilted", tilt_bank_deg=0.0, tilt_pitch_deg=5.0).sample(0.0)
    assert s.specific_force_b_m_s2[0, 0] == pytest.approx(9.80665 * math.sin(math.radians(5)))


def test_moving_scenarios_start_at_rest() -> None:
    for name in ("gyrating", "turntable", "drive"):
        traj = make_trajectory(name, rest_s=10.0)
        s = traj.sample(np.linspace(0.0, 9.9, 100))
        assert np.abs(s.rate_b_rad_s).max() < 1e-12, name
        assert np.abs(s.vel_n_m_s).max() < 1e-12, name


def test_drive_is_continuous_and_returns_to_rest() -> None:
    traj = make_trajectory("drive")
    t = np.arange(0.0, traj.duration_s, 0.01)
    s = traj.sample(t)
    assert np.abs(np.diff(s.pos_n_m, axis=0)).max() < 0.2  # ≤ 12 m/s · 10 ms plus margin
    speed = np.linalg.norm(s.vel_n_m_s, axis=1)
    assert speed.max() == pytest.approx(12.0, abs=1e-9)
    assert speed[-1] < 1e-9
    # Total heading change: +90 − 90 + 180 degrees.
    assert math.degrees(s.euler_rad[-1, 2]) == pytest.approx(180.0, abs=1e-6)


def test_unknown_scenario_is_a_clear_error() -> None:
    with pytest.raises(ValueError, match="unknown scenario 'nope'"):
        make_trajectory("nope")


def test_gyrating_deflections_stay_within_the_amplitudes() -> None:
    traj = make_trajectory("gyrating", gyrate_amplitude_deg=70.0)
    e = np.degrees(traj.sample(np.arange(0.0, 300.0, 0.01)).euler_rad)
    peak = np.abs(e).max(axis=0)
    assert peak[0] == pytest.approx(70.0, abs=0.5)  # bank reaches the paper's 70°
    assert peak[0] <= 70.0 + 1e-9 and peak[1] <= 56.0 + 1e-9 and peak[2] <= 35.0 + 1e-9
