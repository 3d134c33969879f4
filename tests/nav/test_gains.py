"""Every gain and threshold of the strapdown core at a value other than its default, each with
the behaviour it is there for (a gain hard-coded to its default fails here).

Righting (``ins_nav_core.righting``): on a board at rest whose attitude estimate is off by a
small tilt ε, or whose gyro drifts by d after the initialisation, the loop is linear::

    ε' = d − b̂ − c_reg_phi·ε          b̂' = c_reg_omega·ε

(characteristic s² + c_reg_phi·s + c_reg_omega: a first-order decay exp(−c_reg_phi·t) without
the integral, ω₀ = √c_reg_omega and ζ = c_reg_phi/(2ω₀) with it; steady state b̂ = d, or
ε = d / c_reg_phi without the integral). The tests integrate that model and compare the core's
published attitude and rate-drift estimate with it.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from navdata import make_config

from ins_nav_core.core import NavCore, NavPhase

G = 9.80665
RATE = 300.0
DT_NS = round(1e9 / RATE)


def _static(n: int, t0_ns: int = 0, f: tuple[float, float, float] = (0.0, 0.0, G),
            w: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> tuple[np.ndarray, np.ndarray]:
    """``n`` samples of a still board (specific force ``f``, rate ``w``) from ``t0_ns``."""
    t = t0_ns + DT_NS * np.arange(n, dtype=np.int64)
    return t, np.tile(np.array([*f, *w], dtype=np.float64), (n, 1))


def _initialised(**cfg: object) -> tuple[NavCore, int]:
    """A core initialised level on 1 s of a perfect still board; the next free stamp."""
    core = NavCore(make_config(init_duration_s=1.0, compensation=False, **cfg))
    t, imu = _static(310)
    core.add_imu_block(t, imu)
    assert core.phase is NavPhase.NAVIGATING
    return core, int(t[-1]) + DT_NS


def _loop_model(kp: float, ki: float, d: float, eps0: float, n: int) -> np.ndarray:
    """The linear righting loop above, sample by sample (the core's order: b̂ first); rows
    (ε, b̂) after each sample."""
    dt = 1.0 / RATE
    eps, b = eps0, 0.0
    out = np.empty((n, 2))
    for i in range(n):
        b += ki * dt * eps
        eps += (d - b - kp * eps) * dt
        out[i] = eps, b
    return out


@pytest.mark.parametrize("kp", [0.5, 1.5])
def test_c_reg_phi_sets_the_tilt_time_constant(kp: float) -> None:
    """Without the integral, a 2° tilt error decays as exp(−c_reg_phi·t)."""
    core, t0 = _initialised(c_reg_phi=kp, c_reg_omega=0.0)
    tilt = math.radians(2.0)  # the board is tilted, the estimate still level: ε₀ = −2°
    n = round(4.0 / kp * RATE)
    t, imu = _static(n, t0, f=(0.0, G * math.sin(tilt), G * math.cos(tilt)))
    roll = core.add_imu_block(t, imu).solution["euler_rad"][:, 0]
    ts = (t - t0 + DT_NS) * 1e-9
    theory = tilt * (1.0 - np.exp(-kp * ts))
    assert np.abs(roll - theory).max() <= 0.02 * tilt
    # the default gain (0.2) would be at 1 − e^{−0.2·t}: far from it at t = 1/kp
    k = int(np.searchsorted(ts, 1.0 / kp))
    assert abs(roll[k] - tilt * (1.0 - math.exp(-0.2 / kp))) > 0.2 * tilt


@pytest.mark.parametrize(("kp", "ki"), [(0.4, 0.04), (0.8, 0.04), (0.3, 0.1), (0.4, 0.0)])
def test_c_reg_omega_estimates_a_rate_drift_as_the_second_order_loop(kp: float,
                                                                       ki: float) -> None:
    """A gyro drift of 5 mrad/s appears after the initialisation: the drift estimate b̂ and
    the tilt follow the second-order loop (critically damped for (0.4, 0.04), under-damped for
    (0.3, 0.1)); without the integral the tilt settles at d / c_reg_phi."""
    d = 0.005
    core, t0 = _initialised(c_reg_phi=kp, c_reg_omega=ki)
    n = round(60.0 * RATE)
    t, imu = _static(n, t0, w=(d, 0.0, 0.0))
    bias, roll = [], []
    for s in range(0, n, 30):
        blk = core.add_imu_block(t[s:s + 30], imu[s:s + 30])
        bias.append(core.righting.bias_rad_s[0])
        roll.append(blk.solution["euler_rad"][-1, 0])
    model = _loop_model(kp, ki, d, 0.0, n)[29::30]
    assert np.abs(np.array(bias) - model[:, 1]).max() <= 0.02 * d
    assert np.abs(np.array(roll) - model[:, 0]).max() <= 0.02 * max(d / kp, 1e-3)
    if ki > 0:
        assert bias[-1] == pytest.approx(d, rel=0.05) and abs(roll[-1]) < 0.1 * d / kp
    else:
        assert bias[-1] == 0.0 and roll[-1] == pytest.approx(d / kp, rel=0.02)


def test_righting_max_bias_limits_the_drift_estimate() -> None:
    """With the limit below the drift the estimate stops at the limit and the tilt settles at
    (d − limit) / c_reg_phi."""
    d, lim, kp = 0.005, 0.002, 0.4
    core, t0 = _initialised(c_reg_phi=kp, c_reg_omega=0.04, righting_max_bias_rad_s=lim)
    t, imu = _static(round(60.0 * RATE), t0, w=(d, 0.0, 0.0))
    roll = core.add_imu_block(t, imu).solution["euler_rad"][:, 0]
    assert core.righting.bias_rad_s[0] == pytest.approx(lim, abs=1e-15)
    assert roll[-1] == pytest.approx((d - lim) / kp, rel=0.02)


@pytest.mark.parametrize(("gate", "excess", "active"), [(0.2, 0.25, False), (1.0, 0.5, True)])
def test_righting_accel_gate(gate: float, excess: float, active: bool) -> None:
    """| |f| − g | against the gate: 0.25 m/s² passes the default gate 0.3 but not 0.2; 0.5
    passes 1.0 (not the default)."""
    core, t0 = _initialised(righting_accel_gate_m_s2=gate, init_max_gravity_error_m_s2=1.0)
    t, imu = _static(600, t0, f=(0.0, 0.0, G + excess))
    core.add_imu_block(t, imu)
    assert core.righting.active is active


@pytest.mark.parametrize(("gate", "active"), [(0.1, False), (0.35, True)])
def test_righting_rate_gate(gate: float, active: bool) -> None:
    """A steady 0.2 rad/s turn about the vertical (gravity stays on the body z axis)."""
    core, t0 = _initialised(righting_rate_gate_rad_s=gate)
    t, imu = _static(600, t0, w=(0.0, 0.0, 0.2))
    core.add_imu_block(t, imu)
    assert core.righting.active is active


@pytest.mark.parametrize("axis", [0, 1, 2])
@pytest.mark.parametrize(("gate", "active"), [(0.1, False), (0.35, True)])
def test_righting_rate_gate_on_every_axis(gate: float, active: bool, axis: int) -> None:
    """The gate is on |ω|: a 0.2 rad/s rate about any one body axis (the specific force kept on
    z, so only the rate gate can decide)."""
    w = [0.0, 0.0, 0.0]
    w[axis] = 0.2
    core, t0 = _initialised(righting_rate_gate_rad_s=gate)
    t, imu = _static(600, t0, w=(w[0], w[1], w[2]))
    core.add_imu_block(t, imu)
    assert core.righting.active is active


def test_a_gated_righting_keeps_subtracting_each_axis_drift_estimate() -> None:
    """Drifts of 4 and −3 mrad/s on x and y, learned by the loop in 60 s at rest; then the
    accelerations gate the righting off: the published rate is still ω − b̂ on every axis
    (≈ 0), each axis with its own estimate."""
    d = (0.004, -0.003, 0.0)
    core, t0 = _initialised(c_reg_phi=0.4, c_reg_omega=0.04, init_max_gravity_error_m_s2=1.0)
    t, imu = _static(round(60.0 * RATE), t0, w=d)
    core.add_imu_block(t, imu)
    b = core.righting.bias_rad_s
    assert b[0] == pytest.approx(d[0], rel=0.05) and b[1] == pytest.approx(d[1], rel=0.05)
    t, imu = _static(300, int(t[-1]) + DT_NS, f=(0.0, 0.0, G + 0.8), w=d)
    blk = core.add_imu_block(t, imu)
    assert not core.righting.active
    rate = blk.solution["rate_b_rad_s"][-1]
    np.testing.assert_allclose(rate, np.subtract(d, core.righting.bias_rad_s), atol=1e-12)
    assert np.abs(rate).max() < 3e-4
    # the attitude integrates ω − b̂ too: 1 s gated turns it by less than the residual drift
    eul = blk.solution["euler_rad"]
    assert np.abs(eul[-1, :2] - eul[0, :2]).max() < 1e-5  # 3e-3 rad with b̂_z used for y


@pytest.mark.parametrize("holdoff", [0.1, 2.0])
def test_righting_holdoff_after_the_gate(holdoff: float) -> None:
    """After a 0.5 s burst of rotation above the gate the loop stays off for holdoff_s."""
    core, t0 = _initialised(righting_holdoff_s=holdoff)
    burst = round(0.5 * RATE)
    t1, imu1 = _static(burst, t0, w=(0.0, 0.0, 1.0))
    core.add_imu_block(t1, imu1)
    assert not core.righting.active
    t2, imu2 = _static(round((holdoff + 1.0) * RATE), int(t1[-1]) + DT_NS)
    first_active = None
    for i in range(len(t2)):
        core.add_imu_block(t2[i:i + 1], imu2[i:i + 1])
        if core.righting.active:
            first_active = i
            break
    assert first_active is not None
    assert abs(first_active / RATE - holdoff) <= 2.0 / RATE


@pytest.mark.parametrize(("threshold", "reset"), [(0.2, True), (1.0, False)])
def test_gap_threshold(threshold: float, reset: bool) -> None:
    """A 0.3 s gap: below a 1 s threshold it is one longer step, above 0.2 s a reset."""
    core, t0 = _initialised(gap_threshold_s=threshold)
    t, imu = _static(10, t0 + 300_000_000 - DT_NS)
    blk = core.add_imu_block(t, imu)
    assert core.counters.resets_gap == int(reset)
    assert bool(blk.valid.all()) is not reset
    assert (core.phase is NavPhase.INITIALISING) is reset


@pytest.mark.parametrize(("limit", "value", "refused"), [(20.0, 30.0, True), (40.0, 30.0, False)])
def test_plausible_accel(limit: float, value: float, refused: bool) -> None:
    core, t0 = _initialised(plausible_accel_m_s2=limit)
    t, imu = _static(5, t0)
    imu[2, 0] = value
    blk = core.add_imu_block(t, imu)
    assert core.counters.rejected_implausible == int(refused)
    assert bool(blk.valid[2]) is not refused


@pytest.mark.parametrize(("limit", "value", "refused"), [(2.0, 3.0, True), (4.0, 3.0, False)])
def test_plausible_rate(limit: float, value: float, refused: bool) -> None:
    core, t0 = _initialised(plausible_rate_rad_s=limit)
    t, imu = _static(5, t0)
    imu[2, 4] = value
    blk = core.add_imu_block(t, imu)
    assert core.counters.rejected_implausible == int(refused)
    assert bool(blk.valid[2]) is not refused


def test_plausible_temperature_range_and_rate() -> None:
    """Refused: below min, above max, faster than the rate (+ 0.5 °C for the channel's steps)
    from the last accepted one; accepted: inside, slower."""
    core = NavCore(make_config(plausible_temperature_min_c=10.0, plausible_temperature_max_c=40.0,
                               plausible_temperature_rate_c_s=0.1))
    s = 1_000_000_000
    core.add_temperature(0, 9.5)  # below min
    core.add_temperature(s, 40.5)  # above max
    assert core.counters.temperature_rejected == 2
    core.add_temperature(2 * s, 20.0)
    core.add_temperature(12 * s, 21.4)  # 1.4 °C in 10 s ≤ 0.1·10 + 0.5: accepted
    core.add_temperature(13 * s, 22.1)  # 0.7 °C in 1 s > 0.1·1 + 0.5: refused
    assert core.counters.temperature_rejected == 3
    # the defaults (−40…85 °C, 1 °C/s) accept each of them
    for seq in ([(0, 9.5)], [(0, 40.5)], [(12 * s, 21.4), (13 * s, 22.1)]):
        dflt = NavCore(make_config())
        for k, c in seq:
            dflt.add_temperature(k, c)
        assert dflt.counters.temperature_rejected == 0


def _init_result(imu_fn: object, **cfg: object) -> tuple[bool, str]:
    core = NavCore(make_config(init_duration_s=1.0, compensation=False, **cfg))
    t, imu = _static(400)
    imu = imu_fn(imu)  # type: ignore[operator]
    core.add_imu_block(t, imu)
    res = core.last_init
    assert res is not None
    return res.ok, res.reason


def _noisy(col: int, sigma: float) -> object:
    def f(imu: np.ndarray) -> np.ndarray:
        imu = imu.copy()
        imu[:, col] += np.random.default_rng(3).normal(0.0, sigma, len(imu))
        return imu
    return f


def _offset(col: int, value: float) -> object:
    def f(imu: np.ndarray) -> np.ndarray:
        imu = imu.copy()
        imu[:, col] += value
        return imu
    return f


@pytest.mark.parametrize(("key", "limit", "fn", "words"), [
    ("init_max_accel_stddev_m_s2", 0.05, _noisy(1, 0.1), "moved"),
    ("init_max_rate_stddev_rad_s", 0.005, _noisy(5, 0.01), "moved"),
    ("init_max_rate_mean_rad_s", 0.05, _offset(3, 0.1), "turned"),
    ("init_max_gravity_error_m_s2", 0.2, _offset(2, 0.3), "not gravity"),
])
def test_initialisation_limits(key: str, limit: float, fn: object, words: str) -> None:
    """Each limit refuses a window the default accepts (and the default value accepts it)."""
    ok, reason = _init_result(fn, **{key: limit})
    assert not ok and words in reason
    ok, reason = _init_result(fn)
    assert ok, reason


@pytest.mark.parametrize(("singular", "near"), [(60.0, True), (85.0, False)])
def test_singular_pitch(singular: float, near: bool) -> None:
    """A board pitched 70° (level_from_gravity): near the Euler singularity for a 60° limit."""
    p = math.radians(70.0)
    core = NavCore(make_config(init_duration_s=1.0, compensation=False, righting=False,
                               init_mode="level_from_gravity", singular_pitch_deg=singular))
    t, imu = _static(400, f=(G * math.sin(p), 0.0, G * math.cos(p)))
    blk = core.add_imu_block(t, imu)
    assert blk.valid.any()
    assert abs(blk.solution["euler_rad"][-1, 1]) == pytest.approx(p, abs=1e-6)
    assert core.near_singularity is near


@pytest.mark.parametrize("interval", [0.01, 0.2])
def test_covariance_interval(interval: float) -> None:
    """The published covariance changes once per covariance_interval_s (righting off: it
    grows every propagation)."""
    core, t0 = _initialised(covariance_interval_s=interval, righting=False)
    t, imu = _static(round(3.0 * RATE), t0)
    cov = core.add_imu_block(t, imu).cov
    changed = np.flatnonzero(np.any(np.diff(cov, axis=0) != 0.0, axis=1))
    spacing_s = np.diff(changed) / RATE
    assert len(changed) >= 3.0 / (interval + 1.01 / RATE) - 2
    assert spacing_s.min() >= interval - 1e-9 and spacing_s.max() <= interval + 1.01 / RATE


def test_initial_attitude_uncertainties() -> None:
    """The first published attitude covariance is the configured initial uncertainty (tilt
    and heading), righting off; to the first propagation step (5 ms)."""
    core = NavCore(make_config(init_duration_s=1.0, compensation=False, righting=False,
                               init_tilt_stddev_deg=3.0, init_heading_stddev_deg=20.0))
    t, imu = _static(310)
    blk = core.add_imu_block(t, imu)
    first = int(np.argmax(blk.valid))
    att = blk.output(first).attitude_cov
    assert att[0] == pytest.approx(math.radians(3.0) ** 2, rel=0.01)
    assert att[4] == pytest.approx(math.radians(3.0) ** 2, rel=0.01)
    assert att[8] == pytest.approx(math.radians(20.0) ** 2, rel=0.01)
