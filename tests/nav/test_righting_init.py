"""Righting, initialisation and robustness of the core (pure; no rclpy)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from navdata import ImuData, arrays, make_config, perfect_imu, run_core, tilt_deg

from ins_nav_core.alignment import AlignmentConfig, AlignmentWindow
from ins_nav_core.core import NavCore, NavPhase
from ins_sim.trajectory import make_trajectory

G = 9.80665


def _noisy_static(seconds: float, seed: int, scenario: str = "static_level",
                  **opts: object) -> ImuData:
    data = perfect_imu(make_trajectory(scenario, **opts), seconds)  # type: ignore[arg-type]
    rng = np.random.default_rng(seed)
    data.accel += rng.normal(0.0, 0.04, data.accel.shape)
    data.rate += rng.normal(0.0, 0.002, data.rate.shape)
    return data


# ------------------------------------------------------------------ righting


@pytest.mark.parametrize("mech", ["euler", "quaternion"])
def test_righting_bounds_tilt_and_estimates_the_rate_drift(mech: str) -> None:
    """Static, a gyro bias appears after the initialisation: without righting the tilt grows
    as ω·t; with righting it stays bounded and the drift estimate converges to the bias."""
    bias = np.array([math.radians(0.2), math.radians(-0.15), 0.0])
    data = _noisy_static(5.0 + 120.0, seed=3)
    late = data.t_ns * 1e-9 > 5.0 + 1 / 600
    data.rate[late] += bias
    free = arrays(run_core(NavCore(make_config(mechanisation=mech, righting=False,
                                               compensation=False)), data)[1])
    core = NavCore(make_config(mechanisation=mech, righting=True, compensation=False))
    reg = arrays(run_core(core, data)[1])
    assert tilt_deg(free["euler"])[-1] > 20.0  # ≈ 0.25°/s · 120 s
    assert tilt_deg(reg["euler"]).max() < 2.0
    assert tilt_deg(reg["euler"])[-3000:].max() < 0.5
    est = np.array(core.righting.bias_rad_s)
    assert np.allclose(est[:2], bias[:2], atol=math.radians(0.02))
    # Position with righting: bounded by the tilt transient, far below the free run.
    assert np.hypot(*reg["pos"][-1, :2]) < 0.05 * np.hypot(*free["pos"][-1, :2])


def test_righting_switch_at_run_time() -> None:
    bias = math.radians(0.2)
    data = _noisy_static(5.0 + 60.0, seed=4)
    data.rate[data.t_ns * 1e-9 > 5.0, 0] += bias
    core = NavCore(make_config(righting=True, compensation=False))
    core.set_righting(False)
    r = arrays(run_core(core, data)[1])
    assert tilt_deg(r["euler"])[-1] == pytest.approx(0.2 * 60.0, rel=0.05)


def test_horizontal_acceleration_is_gated() -> None:
    """A 3 m/s² forward acceleration segment (the drive scenario): with the gate the attitude
    stays within what the gate lets through; without the gate righting pulls it ~17° off."""
    tr = make_trajectory("drive")
    data = perfect_imu(tr, 60.0)
    assert data.truth is not None
    # A strong acceleration: replace the drive's by a constant 3 m/s² forward push 20–26 s.
    seg = (data.t_ns * 1e-9 > 20.0) & (data.t_ns * 1e-9 < 26.0)
    data2 = perfect_imu(make_trajectory("static_level"), 60.0)
    data2.accel[seg, 0] += 3.0
    gated = NavCore(make_config(righting=True, compensation=False))
    ungated = NavCore(make_config(righting=True, compensation=False,
                                  righting_accel_gate_m_s2=10.0))
    rg = arrays(run_core(gated, data2)[1])
    ru = arrays(run_core(ungated, data2)[1])
    # |f| = √(g² + 9) − g = 0.45 m/s² > gate 0.3: no pull while accelerating.
    assert tilt_deg(rg["euler"]).max() < 0.01
    assert tilt_deg(ru["euler"]).max() > 5.0
    assert gated.righting.gated_for_s >= 6.0


def test_gate_lets_through_at_most_the_gated_amount() -> None:
    """An acceleration just under the gate (1.5 m/s²: |f| − g = 0.11 m/s²) is not detected;
    the pull then is bounded by the apparent tilt atan(a/g) and the loop's time constant."""
    data = perfect_imu(make_trajectory("static_level"), 60.0)
    seg = (data.t_ns * 1e-9 > 20.0) & (data.t_ns * 1e-9 < 22.0)
    data.accel[seg, 0] += 1.5
    r = arrays(run_core(NavCore(make_config(righting=True, compensation=False)), data)[1])
    bound = math.degrees(math.atan(1.5 / G)) * (1 - math.exp(-0.2 * 2.0)) * 1.2
    assert 0.1 < tilt_deg(r["euler"]).max() < bound


# ------------------------------------------------------------------ initialisation


def test_initialisation_refuses_a_moving_board_and_names_the_sensor() -> None:
    data = perfect_imu(make_trajectory("gyrating", rest_s=0.0), 5.0)
    win = AlignmentWindow(AlignmentConfig(duration_s=4.0), int(data.t_ns[0]))
    for i in range(len(data.t_ns)):
        if win.add(int(data.t_ns[i]), (*data.accel[i], *data.rate[i])):
            break
    res = win.finish(25.0)
    assert not res.ok
    assert "moved" in res.reason and "gyro" in res.reason


def test_initialisation_refuses_a_steady_turn() -> None:
    data = perfect_imu(make_trajectory("turntable", rest_s=0.0, turntable_rate_deg_s=30.0), 9.0)
    sel = data.t_ns * 1e-9 > 3.0  # after the ramp: constant 30 °/s, low variance
    core = NavCore(make_config(compensation=False, righting=False, auto_initialize=False))
    core.request_initialize()
    run_core(core, ImuData(data.t_ns[sel], data.accel[sel], data.rate[sel]))
    assert core.last_init is not None and not core.last_init.ok
    assert "turned" in core.last_init.reason and "gyro z" in core.last_init.reason
    assert core.phase is NavPhase.WAITING


def test_assume_level_vs_level_from_gravity_on_a_tilted_board() -> None:
    tr = make_trajectory("static_tilted", tilt_bank_deg=10.0, tilt_pitch_deg=5.0)
    data = perfect_imu(tr, 20.0)
    level = arrays(run_core(NavCore(make_config(compensation=False, righting=False)), data)[1])
    grav = arrays(run_core(NavCore(make_config(compensation=False, righting=False,
                                               init_mode="level_from_gravity")), data)[1])
    assert np.allclose(level["euler"][-1], 0.0, atol=1e-9)  # the paper's assumption
    assert np.allclose(np.degrees(grav["euler"][-1]), [10.0, 5.0, 0.0], atol=1e-6)
    # Both are self-consistent at rest (the tilt went into the offsets or into the attitude).
    assert np.abs(level["pos"][-1]).max() < 1e-6 and np.abs(grav["pos"][-1]).max() < 1e-6


def test_level_from_gravity_uses_the_factory_offsets() -> None:
    data = perfect_imu(make_trajectory("static_level"), 10.0)
    data.accel[:, 0] += 0.1
    bad = arrays(run_core(NavCore(make_config(compensation=False, righting=False,
                                              init_mode="level_from_gravity")), data)[1])
    good = arrays(run_core(NavCore(make_config(
        compensation=False, righting=False, init_mode="level_from_gravity",
        factory_accel_bias_m_s2=[0.1, 0.0, 0.0])), data)[1])
    assert abs(math.degrees(bad["euler"][-1, 1]) - math.degrees(math.asin(0.1 / G))) < 0.01
    assert np.allclose(good["euler"][-1], 0.0, atol=1e-9)


def test_init_estimates_offsets_and_reference_temperature() -> None:
    data = _noisy_static(10.0, seed=5)
    data.accel += [0.2, -0.1, 0.3]
    data.rate += [0.01, -0.02, 0.005]
    data.temp_c = np.full(len(data.t_ns), 31.5)
    core = NavCore(make_config(righting=False), compensation=None)
    run_core(core, data)
    res = core.last_init
    assert res is not None and res.ok
    assert np.allclose(res.accel_bias_m_s2, [0.2, -0.1, 0.3], atol=0.01)
    assert np.allclose(res.rate_bias_rad_s, [0.01, -0.02, 0.005], atol=5e-4)
    assert res.temperature_ref_c == pytest.approx(31.5)


# ------------------------------------------------------------------ robustness


def _feed(core: NavCore, t_s: float, a: tuple[float, float, float] = (0.0, 0.0, G)) -> object:
    return core.add_imu(round(t_s * 1e9), *a, 0.0, 0.0, 0.0)


def test_nonfinite_samples_are_rejected_and_counted_and_lose_nothing() -> None:
    core = NavCore(make_config(init_duration_s=1.0, compensation=False))
    for k in range(400):
        _feed(core, k / 300)
    assert core.phase is NavPhase.NAVIGATING
    before = (list(core.pos_enu_m), list(core.vel_enu_m_s), core.mech.quat())
    assert core.add_imu(round(400 / 300 * 1e9), math.nan, 0.0, G, 0.0, 0.0, 0.0) is None
    assert core.add_imu(round(401 / 300 * 1e9), 0.0, math.inf, G, 0.0, 0.0, 0.0) is None
    assert core.counters.rejected_nonfinite == 2
    assert (list(core.pos_enu_m), list(core.vel_enu_m_s), core.mech.quat()) == before
    assert _feed(core, 402 / 300) is not None  # next good sample carries on (dt covers it)


def test_duplicate_stamp_rejected_backward_jump_and_gap_reinitialise() -> None:
    core = NavCore(make_config(init_duration_s=1.0, compensation=False, gap_threshold_s=0.5))
    for k in range(400):
        _feed(core, k / 300)
    assert _feed(core, 399 / 300) is None and core.counters.rejected_duplicate == 1
    # backwards: reset and initialise again
    assert _feed(core, 0.5) is None
    assert core.counters.resets_backwards == 1 and core.phase is NavPhase.INITIALISING
    for k in range(1, 400):
        _feed(core, 0.5 + k / 300)
    assert core.phase is NavPhase.NAVIGATING and core.counters.initialisations == 2
    t = 0.5 + 399 / 300
    assert _feed(core, t + 0.6) is None  # gap of 0.6 s > 0.5 s
    assert core.counters.resets_gap == 1 and core.phase is NavPhase.INITIALISING
    # A short gap (below the threshold) is integrated over: dt from the stamps.
    for k in range(1, 400):
        _feed(core, t + 0.6 + k / 300)
    assert core.phase is NavPhase.NAVIGATING
    assert _feed(core, t + 0.6 + 400 / 300 + 0.3) is not None


def test_missing_temperature_falls_back_to_no_compensation() -> None:
    from navdata import compensation

    data = _noisy_static(10.0, seed=6)
    core = NavCore(make_config(init_duration_s=2.0, temperature_timeout_s=1.0), compensation())
    # Temperature only during the first 3 s (init), then it stops.
    n3 = 900
    data.temp_c = np.full(len(data.t_ns), 25.0)
    run_core(core, ImuData(data.t_ns[:n3], data.accel[:n3], data.rate[:n3], data.temp_c[:n3]))
    assert core.compensating
    core.add_temperature(round(2.9e9), 35.0)  # a 10 °C jump: a large correction...
    assert core.temperature_ok(round(3.0e9))
    _, outs = run_core(core, ImuData(data.t_ns[n3:], data.accel[n3:], data.rate[n3:]))
    # ...which is dropped once the stream is older than the timeout (no compensation).
    assert not core.temperature_ok(int(data.t_ns[-1]))
    assert outs[-1].accel_b_m_s2 == pytest.approx(
        tuple(data.accel[-1] - np.array(core.accel_bias_m_s2)), abs=1e-12)


def test_no_temperature_at_initialisation_means_no_compensation() -> None:
    from navdata import compensation

    data = _noisy_static(6.0, seed=8)
    core = NavCore(make_config(), compensation())
    run_core(core, data)
    assert core.phase is NavPhase.NAVIGATING and not core.compensating
    assert "without temperature compensation" in core.last_event


def test_auto_initialise_retries_after_a_refused_window() -> None:
    # A moving stretch (refused early, as soon as the variance shows it), then rest.
    moving = perfect_imu(make_trajectory("gyrating", rest_s=0.0), 6.0)
    rest = perfect_imu(make_trajectory("static_level"), 8.0)
    rest.t_ns = rest.t_ns + moving.t_ns[-1] + round(1e9 / 300)
    core = NavCore(make_config(compensation=False))
    run_core(core, moving)
    assert core.counters.init_failures >= 1 and core.phase is NavPhase.INITIALISING
    run_core(core, rest)
    assert core.phase is NavPhase.NAVIGATING


def test_request_initialize_while_running_is_refused() -> None:
    core = NavCore(make_config(compensation=False))
    ok, why = core.request_initialize()
    assert not ok and "already running" in why
    core.reset()
    assert core.phase is NavPhase.WAITING
    assert _feed(core, 0.0) is None and core.phase is NavPhase.WAITING
    ok, _ = core.request_initialize()
    assert ok and core.phase is NavPhase.INITIALISING


def test_covariances_are_filled_and_grow_without_righting() -> None:
    data = _noisy_static(5.0 + 30.0, seed=9)
    _, outs = run_core(NavCore(make_config(righting=False, compensation=False)), data)
    first, last = outs[0], outs[-1]
    for o in (first, last):
        assert any(v != 0.0 for v in o.pose_cov) and any(v != 0.0 for v in o.twist_cov)
        assert all(np.isfinite(o.pose_cov))
        p = np.array(o.pose_cov).reshape(6, 6)
        assert np.all(np.linalg.eigvalsh(0.5 * (p + p.T)) > -1e-12)
    assert last.pose_cov[0] > 10 * first.pose_cov[0]
    # The 1-σ position after 30 s covers the analytic ½·b·t² of the configured offset σ.
    assert math.sqrt(last.pose_cov[0]) > 0.5 * 0.03 * 30.0**2


@pytest.mark.parametrize("axis", ["bank", "pitch", "heading"])
def test_righting_compares_gravity_with_the_current_attitude(axis: str) -> None:
    """A perfect IMU turning at 15°/s about each axis, righting on and active throughout (the
    rotation is about the board itself: |f| = g, under the rate gate): the measured vertical is
    compared with the attitude carried over this sample's rotation, so the loop pulls nowhere
    (with the previous sample's attitude it pulls by the one-sample lag, 0.05° at 15°/s)."""
    d = perfect_imu(make_trajectory("turntable", turntable_axis=axis, turntable_rate_deg_s=15.0,
                                    rest_s=6.0), 36.0)
    assert d.truth is not None
    core = NavCore(make_config(righting=True, compensation=False, mechanisation="quaternion"))
    blk = core.add_imu_block(d.t_ns, np.hstack([d.accel, d.rate]))
    assert core.righting.active and blk.valid[-1]

    def up(q: np.ndarray) -> np.ndarray:
        w, x, y, z = q.T
        return np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1)

    ok = blk.valid
    c = np.einsum("ni,ni->n", up(blk.out[ok, 9:13]), up(d.truth.quat_nb[ok]))
    assert np.degrees(np.arccos(np.clip(c, -1.0, 1.0))).max() < 0.005
