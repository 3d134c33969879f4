"""GPS-aided navigation (ins_nav_core.aiding): the error-state filter on the simulated board
driving with a 1 Hz GPS (σ 1.5 m) whose fixes arrive 0.1 s after their stamps (the filter rolls
back and re-navigates), the same drive through an outage, a wrong initial heading, the
independence of the solution from the arrival time of a fix, and bad measurements."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from navdata import (
    DATUM,
    ImuData,
    compensation,
    gps_measurements,
    make_aided_config,
    run_aided,
    sim_board_imu,
)

from ins_nav_core.aiding import GpsFix, GpsVelocity
from ins_nav_core.attitude import rotation_angle_between
from ins_nav_core.core import NavCore, NavPhase
from ins_sim.geodesy import geodetic_to_enu

RATE = 300


@pytest.fixture(scope="module")
def drive() -> ImuData:
    return sim_board_imu("drive", 130.0, seed=0, rest_s=10.0)


def _horizontal_error(core: NavCore, d: ImuData, out: np.ndarray) -> np.ndarray:
    """Horizontal error against the truth, in the truth's frame (the datum is estimated)."""
    assert core.aiding.datum is not None
    off = geodetic_to_enu(*core.aiding.datum, DATUM)
    err = out[:, 0:3] + off - d.truth.pos_n_m  # type: ignore[union-attr]
    return np.asarray(np.hypot(err[:, 0], err[:, 1]))


def test_fused_position_beats_the_raw_fixes_and_the_covariance_holds(drive: ImuData) -> None:
    d = drive
    fixes, vels = gps_measurements(d.truth, d.t_ns, seed=0)  # type: ignore[arg-type]
    core = NavCore(make_aided_config(), compensation())
    valid, out, cov = run_aided(core, d, fixes, vels, latency_s=0.1)
    t = d.t_ns * 1e-9
    h = _horizontal_error(core, d, out)
    sel = valid & (t > 20.0)
    fused_rms = float(np.sqrt(np.mean(h[sel] ** 2)))
    raw = np.array([geodetic_to_enu(f.lat_deg, f.lon_deg, f.alt_m, DATUM) for f in fixes])
    idx = np.searchsorted(d.t_ns, [f.t_ns for f in fixes])
    raw_rms = float(np.sqrt(np.mean(np.sum((raw[:, :2] - d.truth.pos_n_m[idx, :2]) ** 2, 1))))
    assert fused_rms < 1.5 and fused_rms < 0.7 * raw_rms, (fused_rms, raw_rms)
    c = core.aiding.counters
    assert c.rollbacks > 100 and c.fixes_used >= 0.9 * len(fixes)
    assert c.fixes_used <= len(fixes) and c.velocities_used <= len(vels)
    # covariance honesty: share of 1 s epochs whose horizontal error is inside the 2σ ellipse
    inside = []
    for i in np.flatnonzero(sel)[::RATE]:
        e = (out[i, 0:2] + geodetic_to_enu(*core.aiding.datum, DATUM)[:2]  # type: ignore[misc]
             - d.truth.pos_n_m[i, :2])  # type: ignore[union-attr]
        C = np.array([[cov[i, 0], cov[i, 1]], [cov[i, 6], cov[i, 7]]])
        inside.append(float(e @ np.linalg.solve(C, e)) <= 6.18)  # χ², 2 dof, 95.4 %
    assert 0.7 <= np.mean(inside) <= 1.0, np.mean(inside)
    # attitude after the first turn
    q = np.degrees(rotation_angle_between(out[sel, 9:13], d.truth.quat_nb[sel]))  # type: ignore[union-attr]
    assert q[t[sel] > 45.0].max() < 5.0
    # at the final stop
    assert np.linalg.norm(out[-1, 3:6]) < 0.05
    assert np.isfinite(out[valid]).all() and np.isfinite(cov[valid]).all()


def test_outage_grows_the_covariance_and_the_fixes_pull_back(drive: ImuData) -> None:
    d = drive
    fixes, vels = gps_measurements(d.truth, d.t_ns, seed=1, outage_s=(60.0, 90.0))  # type: ignore[arg-type]
    core = NavCore(make_aided_config(), compensation())
    valid, out, cov = run_aided(core, d, fixes, vels, latency_s=0.1)
    h = _horizontal_error(core, d, out)
    sig = np.sqrt(cov[:, 0] + cov[:, 7])
    at = lambda s: round(s * RATE) - 1  # noqa: E731
    assert sig[at(89.0)] > 3 * sig[at(59.0)]  # the covariance says so
    assert h[at(89.0)] < 3.0 * sig[at(89.0)]
    assert h[at(70.0)] < 3.0  # 10 s into the outage (with the non-holonomic constraint)
    assert h[at(89.9)] < 15.0  # 30 s into it
    assert h[at(100.0)] < 3.0  # back within 3 m 10 s after the GPS returns
    assert np.isfinite(out[valid]).all()


def test_wrong_initial_heading_is_fixed_by_the_gps_course(drive: ImuData) -> None:
    d = drive
    fixes, vels = gps_measurements(d.truth, d.t_ns, seed=2)  # type: ignore[arg-type]
    core = NavCore(make_aided_config(initial_heading_deg=-90.0), compensation())  # 180° off
    valid, out, _ = run_aided(core, d, fixes, vels, latency_s=0.1)
    assert core.aiding.counters.heading_alignments == 1
    t = d.t_ns * 1e-9
    sel = valid & (t > 46.0)  # 30 s of driving with turns after the start at 16 s
    q = np.degrees(rotation_angle_between(out[sel, 9:13], d.truth.quat_nb[sel]))  # type: ignore[union-attr]
    assert q.max() < 5.0


def test_the_solution_does_not_depend_on_when_a_fix_arrives() -> None:
    """Fixes handed in before the IMU reaches their stamp (queued) and 0.25 s after it (roll
    back and re-navigate, the temperature corrections re-applied where they first applied) give
    the same solution."""
    d = sim_board_imu("drive", 40.0, seed=4, rest_s=10.0)
    # from 7 s on: both ways hand every fix to a navigating core (initialised at 5 s)
    fixes, vels = gps_measurements(d.truth, d.t_ns, seed=4, start_s=7.0)  # type: ignore[arg-type]
    res = []
    for latency in (-0.5, 0.25):
        core = NavCore(make_aided_config(), compensation())
        valid, out, _ = run_aided(core, d, fixes, vels, latency_s=latency, block=7)
        res.append((valid, out, core.aiding.counters))
    assert np.array_equal(res[0][0], res[1][0])
    assert res[0][2].rollbacks == 0 and res[1][2].rollbacks > 20
    assert res[0][2].fixes_used == res[1][2].fixes_used
    # The solutions published between a fix's stamp and its arrival cannot know it; after
    # the arrival (and the roll-back) the two runs agree.
    phase = np.mod(d.t_ns * 1e-9, 1.0)  # the fixes are stamped on whole seconds
    v = res[0][0] & (d.t_ns * 1e-9 > 7.0) & (phase > 0.3) & (phase < 0.95)
    assert v.sum() > 5000
    assert np.abs(res[0][1][v] - res[1][1][v]).max() < 1e-9


def _navigating_core() -> tuple[NavCore, ImuData]:
    d = sim_board_imu("static_level", 12.0, seed=5)
    core = NavCore(make_aided_config(compensation=False))
    run_aided(core, d, [], [])
    assert core.phase is NavPhase.NAVIGATING
    return core, d


def _fix(t_ns: int, east: float = 0.0, var: float = 2.0, cov_type: int = 2,
         status: int = 0, lat: float | None = None) -> GpsFix:
    from ins_sim.geodesy import enu_to_geodetic

    la, lo, al = enu_to_geodetic(np.array([east, 0.0, 0.0]), DATUM)
    return GpsFix(t_ns, float(la) if lat is None else lat, float(lo), float(al),
                  (var, 0.0, 0.0, 0.0, var, 0.0, 0.0, 0.0, var), cov_type, status)


def test_bad_measurements_are_rejected_and_counted() -> None:
    core, d = _navigating_core()
    t = int(d.t_ns[-1])
    a = core.aiding
    a.add_fix(_fix(t, lat=math.nan))
    a.add_fix(_fix(t, var=0.0))
    a.add_fix(_fix(t, var=-1.0))
    a.add_fix(_fix(t, status=-1))
    a.add_fix(_fix(t + 3_000_000_000))  # 3 s in the future
    a.add_fix(_fix(t - 5_000_000_000))  # 5 s old
    a.add_velocity(GpsVelocity(t, (math.nan, 0.0, 0.0), (0.01,) * 9))
    c = a.counters
    assert c.rejected_invalid == 4 and c.rejected_no_fix == 1
    assert c.rejected_future == 1 and c.rejected_stale == 1
    assert c.fixes_used == 0
    # a fix 1 km away: rejected by the innovation gate, the solution stays where it was
    imu = np.hstack([d.accel, d.rate])
    dt = 1_000_000_000 // RATE
    before = np.array(core.pos_enu_m)
    a.add_fix(_fix(t, east=0.0))  # a good fix first: sets the datum
    a.add_fix(_fix(t + dt, east=1000.0))
    blk = core.add_imu_block(t + dt * np.arange(1, 31), imu[:30])
    assert a.counters.rejected_innovation == 1
    assert np.linalg.norm(np.array(core.pos_enu_m) - before) < 2.0
    assert np.isfinite(blk.out[blk.valid]).all() and np.isfinite(core.errors.P).all()
    # a velocity without any fix is used (no datum needed)
    a.add_velocity(GpsVelocity(t + 40 * dt, (0.0, 0.0, 0.0), (0.01, 0, 0, 0, 0.01, 0, 0, 0, 0.01)))
    core.add_imu_block(t + dt * np.arange(31, 61), imu[30:60])
    assert a.counters.velocities_used == 1


def test_gps_without_imu_is_counted_not_used() -> None:
    core = NavCore(make_aided_config(compensation=False))
    core.add_gps_fix(_fix(1_000_000_000))
    core.add_gps_velocity(GpsVelocity(1_000_000_000, (1.0, 0.0, 0.0), (0.01,) * 9))
    assert core.aiding.counters.rejected_not_navigating == 1  # the fix went to the init window
    assert core.aiding.counters.fixes == 1


def test_no_gps_driving_the_defaults_stay_within_3_m_for_30_s() -> None:
    """No GPS at all on the drive (accelerations, 90° and 180° turns), the defaults: < 3 m
    30 s after the start of navigation and < 30 m after 60 s, median of five boards (seeds);
    before the righting's rest permission checked the sample: 5.0 m and 22.8 m."""
    h30, h60 = [], []
    for seed in range(5):
        d = sim_board_imu("drive", 70.0, seed=seed, rest_s=10.0)
        core = NavCore(make_aided_config(), compensation())
        valid, out, _ = run_aided(core, d, [], [], latency_s=0.1)
        assert d.truth is not None
        h = np.hypot(*(out[:, 0:2] - d.truth.pos_n_m[:, 0:2]).T)
        t0 = int(np.argmax(valid))
        h30.append(float(h[t0 + 30 * RATE]))
        h60.append(float(h[min(len(h) - 1, t0 + 60 * RATE)]))
    assert float(np.median(h30)) < 3.0, h30
    assert float(np.median(h60)) < 30.0, h60


def test_zero_velocity_updates_hold_a_resting_board() -> None:
    """No GPS, at rest for 300 s: drift < 1 m, speed < 0.02 m/s."""
    d = sim_board_imu("static_level", 300.0, seed=3)
    core = NavCore(make_aided_config(), compensation())
    _valid, out, _ = run_aided(core, d, [], [])
    assert core.aiding.counters.zupts > 500
    assert np.linalg.norm(out[-1, 0:3]) < 1.0
    assert np.linalg.norm(out[-1, 3:6]) < 0.02


def test_a_far_off_overconfident_velocity_is_reset_by_consistent_gps_velocities() -> None:
    """Velocities refused by the gate count apart from fixes: five in a row reset the velocity
    to the GPS (position fixes passing meanwhile do not hold that off)."""
    core, d = _navigating_core()
    core.aiding.config = replace(core.aiding.config, zupt=False)  # nothing else corrects it
    v0 = core.vel_enu_m_s
    # a velocity error the covariance denies: +2 m/s east, through the public feedback
    core.apply_correction([0.0, 0.0, 0.0, 2.0 - v0[0], -v0[1], -v0[2]] + [0.0] * 9)
    assert core.vel_enu_m_s == pytest.approx([2.0, 0.0, 0.0], abs=1e-12)
    imu = np.hstack([d.accel, d.rate])
    dt = 1_000_000_000 // RATE
    t = int(d.t_ns[-1])
    a = core.aiding
    cov = (0.0025, 0.0, 0.0, 0.0, 0.0025, 0.0, 0.0, 0.0, 0.0025)
    for k in range(1, 7):
        t_k = t + 60 * k * dt
        a.add_fix(_fix(t_k - dt, var=4.0))  # passes the gate between the refused velocities
        a.add_velocity(GpsVelocity(t_k, (0.0, 0.0, 0.0), cov))
        core.add_imu_block(t + dt * np.arange(60 * k - 59, 60 * k + 1), imu[:60])
    assert a.counters.fixes_used >= 5
    assert a.counters.rejected_innovation >= 5 and a.counters.gps_resets == 1
    assert np.linalg.norm(core.vel_enu_m_s) < 0.2


def test_absurd_sensor_values_are_refused_and_counted_never_integrated() -> None:
    """One accelerometer sample of 1e30, ten temperatures of 1e30, a 33 ms glitch to 150 °C:
    refused and counted; the solution stays finite and where it was; ins/reset clears the
    temperature history."""
    d = sim_board_imu("static_level", 20.0, seed=8)
    assert d.temp_c is not None
    imu = np.hstack([d.accel, d.rate])
    imu[3000, 0] = 1e30
    imu[3300, 4] = -1e6
    temp = d.temp_c.copy()
    temp[3600:3610] = 1e30
    temp[4200:4210] = 150.0  # 33 ms at 300 Hz
    core = NavCore(make_aided_config(), compensation())
    for s in range(0, len(d.t_ns), 30):
        e = s + 30
        for j in range(s, e):
            core.add_temperature(int(d.t_ns[j]), float(temp[j]))
        b = core.add_imu_block(d.t_ns[s:e], imu[s:e])
        assert np.isfinite(b.out[b.valid]).all()
    c = core.counters
    assert c.rejected_implausible == 2 and c.temperature_rejected == 20
    assert np.linalg.norm(core.pos_enu_m) < 0.5 and np.linalg.norm(core.vel_enu_m_s) < 0.05
    assert abs(core.temperature.latest_c - 25.0) < 2.0
    core.reset()
    assert not core.temperature.valid
