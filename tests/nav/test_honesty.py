"""Navigation honesty (issue 17): the published covariance against the real error where the
solution is wrong, the righting loop's gates, the rest detector under constant rotation, the
latched singularity count. The simulated board (the paper's sensor errors) or perfect IMUs."""

from __future__ import annotations

import math

import numpy as np
import pytest
from navdata import (
    ImuData,
    compensation,
    make_aided_config,
    make_config,
    perfect_imu,
    quat_to_c,
    run_aided,
    sim_board_imu,
)

from ins_nav_core.core import NavCore
from ins_sim.trajectory import make_trajectory


def _attitude_error(out: np.ndarray, d: ImuData, idx: np.ndarray) -> np.ndarray:
    """φ (ENU, rad) with C_true = (I + [φ×])·C_est at the rows ``idx``."""
    assert d.truth is not None
    dc = quat_to_c(d.truth.quat_nb[idx]) @ np.swapaxes(quat_to_c(out[idx, 9:13]), 1, 2)
    return 0.5 * np.stack([dc[:, 2, 1] - dc[:, 1, 2], dc[:, 0, 2] - dc[:, 2, 0],
                           dc[:, 1, 0] - dc[:, 0, 1]], -1)


def _tilt_inside_2sigma(core: NavCore, d: ImuData) -> tuple[float, float]:
    """Share of 1 s epochs whose tilt error lies inside the published 2σ ellipse, and the
    published σ over the real RMS error."""
    valid, out, cov = run_aided(core, d, [], [], latency_s=0.1)
    idx = np.flatnonzero(valid)[300::300]
    phi = _attitude_error(out, d, idx)[:, :2]
    blk = cov[idx, 0:36].reshape(-1, 6, 6)[:, 3:5, 3:5]
    chi2 = np.einsum("ni,ni->n", phi, np.linalg.solve(blk, phi[..., None])[..., 0])
    sigma = math.sqrt(float(np.mean(np.trace(blk, axis1=1, axis2=2))))
    rms = math.sqrt(float(np.mean(np.sum(phi ** 2, axis=1))))
    return float(np.mean(chi2 <= 6.18)), sigma / rms


@pytest.fixture(scope="module")
def drive() -> ImuData:
    return sim_board_imu("drive", 130.0, seed=1, rest_s=10.0)


def test_the_tilt_covariance_under_the_papers_righting_covers_the_error(drive: ImuData) -> None:
    """The paper's accel-gated righting takes the car's accelerations for tilt (degrees off);
    the published tilt σ must say so (before: 11 % inside 2σ, σ 0.18° for 6.5° of error)."""
    share, ratio = _tilt_inside_2sigma(NavCore(make_config(), compensation()), drive)
    assert share >= 0.8
    assert 0.5 <= ratio <= 4.0


def test_the_tilt_covariance_of_the_defaults_covers_the_error(drive: ImuData) -> None:
    share, ratio = _tilt_inside_2sigma(NavCore(make_aided_config(), compensation()), drive)
    assert share >= 0.8
    assert ratio <= 4.0


def test_the_innovation_gate_rights_a_gyrating_board_but_not_an_accelerating_car() -> None:
    """righting_gate innovation (the default) has no rate gate: a board gyrating about a fixed
    point is righted most of the time; the paper's rate gate (0.35 rad/s) keeps it off. In the
    drive's accelerations the measured vertical is off by atan(a/g) and the loop stays off."""
    d = perfect_imu(make_trajectory("gyrating", rest_s=10.0), 40.0)
    imu = np.hstack([d.accel, d.rate])
    share = {}
    for gate in ("innovation", "accel"):
        core = NavCore(make_aided_config(righting_gate=gate), compensation())
        active = []
        for s in range(0, len(d.t_ns), 30):
            core.add_imu_block(d.t_ns[s:s + 30], imu[s:s + 30])
            if d.t_ns[s] > 15e9:
                active.append(core.righting.active)
        share[gate] = float(np.mean(active))
    assert share["innovation"] > 0.9
    assert share["accel"] < 0.5
    car = perfect_imu(make_trajectory("drive", rest_s=10.0), 40.0)
    assert car.truth is not None
    acc = np.linalg.norm(car.truth.acc_n_m_s2[:, :2], axis=1)
    core = NavCore(make_aided_config(), compensation())
    imu = np.hstack([car.accel, car.rate])
    pulled_hard = []
    for s in range(0, len(car.t_ns), 30):
        core.add_imu_block(car.t_ns[s:s + 30], imu[s:s + 30])
        if acc[s] > 1.0:  # > 5.8° between the measured and the true vertical
            pulled_hard.append(core.righting.active)
    assert pulled_hard and not any(pulled_hard)


def test_a_constant_rate_turn_is_not_rest() -> None:
    """A turntable at a constant 30 °/s is as quiet as a board at rest; the rest detector must
    not take it for rest (a zero-rate update would call the turn a gyro offset)."""
    d = perfect_imu(make_trajectory("turntable", rest_s=10.0), 40.0)
    core = NavCore(make_aided_config(), compensation())
    run_aided(core, d, [], [])
    st = core.status()
    assert st["at_rest"] is False
    assert max(abs(v) for v in st["gyro_bias_rad_s"]) < 0.01  # not the turn's 0.52 rad/s


def test_a_fast_pass_near_the_singularity_is_counted() -> None:
    """The Euler mechanisation's singularity is a latched count on /diagnostics: a pass through
    pitch 90° between two status messages is not missed."""
    n, rate = 3000, 300.0
    t_ns = np.round(np.arange(n) / rate * 1e9).astype(np.int64)
    g = 9.80665
    imu = np.zeros((n, 6))
    imu[:, 2] = g
    core = NavCore(make_config(righting=False, init_duration_s=1.0), compensation())
    core.add_imu_block(t_ns[:600], imu[:600])  # 2 s at rest: initialised
    w = math.radians(180.0)  # pitch through +90° and on, 1 s per half turn
    imu2 = imu[600:1200].copy()
    imu2[:, 4] = -w
    core.add_imu_block(t_ns[600:1200], imu2)
    assert core.status()["singularity_events"] >= 1


@pytest.mark.parametrize(("bank", "pitch", "levelled"), [(10.0, 5.0, True), (2.0, -1.5, False)])
def test_assume_level_levels_a_board_tilted_beyond_its_tolerance(
        bank: float, pitch: float, levelled: bool) -> None:
    """assume_level (the contract's default) takes a board for level only within
    level_tolerance_deg (5°): beyond, the window's gravity is believed, and the answer of
    ins/initialize says so; the paper presets (90°) keep the paper's rule."""
    d = perfect_imu(make_trajectory("static_tilted", tilt_bank_deg=bank, tilt_pitch_deg=pitch,
                                    rest_s=10.0), 10.0)
    core = NavCore(make_aided_config(compensation=False), compensation())
    valid, out, _cov = run_aided(core, d, [], [])
    assert core.last_init is not None and core.last_init.levelled_from_gravity is levelled
    phi = _attitude_error(out, d, np.flatnonzero(valid)[-1:])[0]
    if levelled:
        assert "levelled from gravity" in core.last_init.reason
        assert "tilted 11.2°" in core.last_init.reason
        assert np.degrees(np.hypot(phi[0], phi[1])) < 0.01
    else:  # within the tolerance: level, the tilt went into the accelerometer offsets
        assert core.last_init.reason == "initialised"
        assert np.degrees(np.hypot(phi[0], phi[1])) == pytest.approx(math.hypot(bank, pitch),
                                                                     rel=0.01)
    paper = NavCore(make_config(compensation=False, level_tolerance_deg=90.0), compensation())
    run_aided(paper, d, [], [])
    assert paper.last_init is not None and not paper.last_init.levelled_from_gravity


def test_the_tilt_covariance_of_a_tilted_board_covers_the_error() -> None:
    """A board set down 11° tilted on the simulated board: the tilt left is the accelerometer
    offsets / g, and the published σ covers it (before: 0 % inside 2σ, σ 30× too small, the
    11° called 0.2°); it does not walk at rest (the offsets' random walk of the board)."""
    d = sim_board_imu("static_tilted", 60.0, seed=0, rest_s=10.0)
    share, ratio = _tilt_inside_2sigma(NavCore(make_aided_config(), compensation()), d)
    assert share >= 0.8
    assert ratio <= 4.0
    core = NavCore(make_aided_config(), compensation())
    valid, out, _cov = run_aided(core, d, [], [])
    phi = _attitude_error(out, d, np.flatnonzero(valid)[[300, -1]])
    assert np.degrees(np.abs(phi[1, :2] - phi[0, :2])).max() < 0.3  # before: 1.2° in 54 s


def test_a_car_pulling_away_from_rest_keeps_its_attitude() -> None:
    """The rest detector decides on the window before each step, and the board's anti-alias
    filters (2nd-order Butterworth, 50 Hz: 4.5 ms of delay) move the start of the car's 2 m/s²
    just past a step boundary: for the first step of the drive the detector still says rest.
    The righting's rest permission must not take that acceleration for tilt (before: 0.25° of
    tilt at once, 4.2 m off 30 s after the start on these perfect but filtered sensors)."""
    from scipy import signal

    d = perfect_imu(make_trajectory("drive", rest_s=10.0), 40.0)
    d.temp_c = np.full(len(d.t_ns), 25.0)
    sos = signal.butter(2, 50.0, fs=300.0, output="sos")
    for arr in (d.accel, d.rate):
        for k in range(3):
            arr[:, k] = signal.sosfilt(sos, arr[:, k], zi=signal.sosfilt_zi(sos) * arr[0, k])[0]
    core = NavCore(make_aided_config(), compensation())
    valid, out, _cov = run_aided(core, d, [], [])
    assert d.truth is not None
    at = np.array([round(t * 300) for t in (12.0, 16.0, 30.0)])
    tilt = np.degrees(np.hypot(*_attitude_error(out, d, at)[:, :2].T))
    assert tilt.max() < 0.05
    t0 = int(np.argmax(valid))
    i30 = t0 + 30 * 300
    assert np.hypot(*(out[i30, 0:2] - d.truth.pos_n_m[i30, 0:2])) < 0.5


def test_a_car_braking_smoothly_to_a_stop_is_not_taken_for_rest() -> None:
    """A constant deceleration is as quiet as rest and, at the end of a stop, below the rest
    detector's speed limit: a zero-velocity update there is wrong by the remaining speed (the
    live drive demo showed 0.6 m/s of error after the final stop, then 0.85 m/s until the GPS
    reset it). The mean specific force must be vertical for rest."""
    d = perfect_imu(make_trajectory("drive", rest_s=10.0), 130.0)
    d.temp_c = np.full(len(d.t_ns), 25.0)
    assert d.truth is not None
    core = NavCore(make_aided_config(), compensation())
    valid, out, _cov = run_aided(core, d, [], [])
    speed = np.linalg.norm(d.truth.vel_n_m_s, axis=1)
    moving = np.flatnonzero(speed > 0.01)
    stop = int(moving[-1])  # the car's final stop
    win = slice(stop - 3 * 300, min(len(speed), stop + 5 * 300))
    err = np.linalg.norm(out[win, 3:6] - d.truth.vel_n_m_s[win], axis=1)
    assert valid[win].all()
    assert err.max() < 0.1, err.max()
