"""The simulated board: level mean, noise density from a PSD, the paper's temperature-drift
magnitudes (§6.5), the half-LSB start-up bias that explains the paper's drift (DESIGN.md §3),
scenarios through the axis map, determinism, and pacing against a (fake) monotonic clock."""

from __future__ import annotations

import math
from types import SimpleNamespace
from typing import cast

import numpy as np
import pytest
import yaml
from scipy import signal

from harness import repo_root
from ins_common.errors import ConfigError
from ins_daq_driver.board import Board, load_board, parse_board
from ins_daq_driver.sim_source import SimBoard, SimSource, TemperatureProfile, TruthSampler
from ins_sim.trajectory import make_trajectory

G = 9.80665


@pytest.fixture(scope="module")
def board() -> Board:
    return load_board(repo_root() / "config" / "board_eth2000.yaml")


def _static(board: Board, rate: float, seed: int = 0, **kw: object) -> SimBoard:
    return SimBoard(board, make_trajectory("static_level").sample, rate, seed, **kw)  # type: ignore[arg-type]


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_at_rest_level_reads_plus_g_on_imu_z(board: Board, seed: int) -> None:
    _, v = _static(board, 300.0, seed).generate(3000)
    accel, rate, temp = board.volts_to_imu(v)
    mean = accel.mean(axis=0)
    # errors on: within the turn-on bias (0.02 g, 1σ) plus misalignment, far from any other axis
    assert mean[2] == pytest.approx(G, abs=0.1 * G)
    assert abs(mean[0]) < 0.1 * G and abs(mean[1]) < 0.1 * G
    assert np.all(np.abs(np.degrees(rate.mean(axis=0))) < 10.0)
    assert temp.mean() == pytest.approx(25.0, abs=0.1)
    # errors off: exactly (0, 0, g) within half an LSB
    _, v0 = _static(board, 300.0, seed, errors=False).generate(300)
    a0, w0, _ = board.volts_to_imu(v0)
    assert np.all(np.abs(a0 - [0.0, 0.0, G]) <= board.lsb_si()[0] / 2 + 1e-12)
    assert np.all(np.abs(w0) <= board.lsb_si()[3] / 2 + 1e-12)


def _psd_density(x: np.ndarray, fs: float, fc: float, band: tuple[float, float]) -> float:
    """One-sided noise density in the band, corrected for the Butterworth passband droop."""
    f, p = signal.welch(x - x.mean(), fs=fs, nperseg=8192)
    sel = (f >= band[0]) & (f <= band[1])
    h2 = 1.0 / (1.0 + (f[sel] / fc) ** 4)
    return float(math.sqrt(np.mean(p[sel] / h2)))


def test_accelerometer_noise_density_within_10_percent(board: Board) -> None:
    """Full chain incl. 12-bit quantisation (at 2 kHz its noise is ≪ the ADXL210's)."""
    fs = 2000.0
    _, v = _static(board, fs, seed=4).generate(int(fs * 60))
    si = board.volts_to_si(v)
    for ch in (0, 1, 2):
        nd_g = _psd_density(si[:, ch] / G, fs, 50.0, (1.0, 20.0))
        assert nd_g == pytest.approx(board.sensors["adxl210"].noise_density, rel=0.10)


@pytest.mark.parametrize(("ch", "sensor", "fc"), [(3, "enc03", 50.0), (5, "env05", 25.0)])
def test_gyro_noise_density_within_10_percent(board: Board, ch: int, sensor: str,
                                              fc: float) -> None:
    """Before quantisation (the gyros' noise is below one LSB by design, see test below)."""
    fs = 2000.0
    _, v = _static(board, fs, seed=5, quantise=False).generate(int(fs * 60))
    si = board.volts_to_si(v)
    nd = _psd_density(np.degrees(si[:, ch]), fs, fc, (1.0, 10.0))
    assert nd == pytest.approx(board.sensors[sensor].noise_density, rel=0.10)


def _chamber_run(board: Board, dynamic: bool = True) -> tuple[np.ndarray, np.ndarray, SimBoard]:
    prof = TemperatureProfile(kind="chamber", start_c=60.0, end_c=10.0, step_c=10.0,
                              hold_s=1500.0, ramp_c_per_min=1.0)
    b = board
    if not dynamic:
        sensors = {k: s.__class__(**{**s.__dict__, "temp_dynamic_ticks_per_c_s": 0.0})
                   for k, s in board.sensors.items()}
        b = Board(**{**board.__dict__, "sensors": sensors})
    sim = SimBoard(b, make_trajectory("static_level").sample, 20.0, seed=2, temperature=prof,
                   min_internal_rate_hz=200.0)
    n = int((6 * 1500.0 + 50 * 60.0) * 20.0)
    t, v = sim.generate(n)
    return t, v, sim


def test_paper_temperature_drift_magnitudes(board: Board) -> None:
    """Paper §6.5 over 60 °C: ADXL210 about 5 ticks, ENC03 about 150, ENV05 about 30 (static)."""
    t, v, _ = _chamber_run(board)
    ticks = board.volts_to_ticks(v).astype(float)
    hold = 1500.0
    ramp = 10 * 60.0

    def level_mean(i: int) -> np.ndarray:
        end = hold * (i + 1) + ramp * i
        sel = (t > end - 300.0) & (t < end)
        out: np.ndarray = ticks[sel].mean(axis=0)
        return out

    hot, cold = level_mean(0), level_mean(5)  # 60 °C and 10 °C, settled
    per_60c = (hot - cold) * 60.0 / 50.0
    assert per_60c[0] == pytest.approx(5.0, abs=1.5)  # ax (horizontal: no scale-factor term)
    assert per_60c[1] == pytest.approx(5.0, abs=1.5)  # ay
    assert per_60c[3] == pytest.approx(150.0, rel=0.15)  # wx ENC03
    assert per_60c[4] == pytest.approx(150.0, rel=0.15)  # wy ENC03
    assert per_60c[5] == pytest.approx(30.0, rel=0.2)  # wz ENV05
    # the temperature channel follows the chamber
    temp = board.volts_to_si(v)[:, 6]
    assert temp[(t > 1200) & (t < 1500)].mean() == pytest.approx(60.0, abs=0.2)


def test_enc03_dynamic_drift_is_of_the_size_of_the_static_part(board: Board) -> None:
    """Paper §6.5: the ENC03 also drifts with dT/dt, by about as much as the static part."""
    t, v_dyn, _ = _chamber_run(board, dynamic=True)
    _, v_sta, _ = _chamber_run(board, dynamic=False)
    d = (board.volts_to_ticks(v_dyn) - board.volts_to_ticks(v_sta)).astype(float)
    smooth = signal.lfilter(np.ones(200) / 200, [1.0], d, axis=0)  # 10 s mean
    static_per_step = 2.5 * 10.0  # ticks per 10 °C step
    peak_enc = np.max(np.abs(smooth[:, 3]))
    peak_env = np.max(np.abs(smooth[:, 5]))
    assert 0.5 * static_per_step < peak_enc < 3.0 * static_per_step
    assert peak_env < 0.25 * peak_enc
    # and it vanishes when the temperature holds
    settled = (t > 1200) & (t < 1500)
    assert np.max(np.abs(smooth[settled, 3])) < 1.5


def test_half_lsb_startup_bias_reproduces_the_paper_drift(board: Board) -> None:
    """With gyro noise below one LSB, a start-up mean of the ticks misses the true zero by up
    to half an ADC step; ½ LSB of the ENC03 is 0.09 °/s → 2.7° per 30 s, ENV05 0.69° (Table 4)."""
    errs_enc, errs_env, errs_acc = [], [], []
    for seed in range(16):
        q = _static(board, 300.0, seed).generate(1500)[1]  # 5 s at rest
        a = _static(board, 300.0, seed, quantise=False).generate(1500)[1]
        lsb = board.lsb_v
        e = (q.mean(axis=0) - a.mean(axis=0)) / lsb  # error of the averaged zero, in LSB
        errs_acc.append(abs(e[0]))
        errs_enc.append(abs(e[3]))
        errs_env.append(abs(e[5]))
    # offsets are uniform over the code: |error| up to ½ LSB, ¼ LSB on average
    assert 0.35 < max(errs_enc) <= 0.52 and 0.15 < np.mean(errs_enc) < 0.35
    assert 0.25 < max(errs_env) <= 0.52 and 0.12 < np.mean(errs_env) < 0.35
    assert max(errs_acc) < 0.1  # the ADXL210's own noise (≈0.8 LSB) dithers its quantiser
    half_lsb_enc = math.degrees(board.lsb_si()[3]) / 2
    half_lsb_env = math.degrees(board.lsb_si()[5]) / 2
    assert half_lsb_enc * 30 == pytest.approx(2.7, abs=0.05)
    assert half_lsb_env * 30 == pytest.approx(0.69, abs=0.02)


def test_turntable_reads_its_rate_on_the_z_gyro(board: Board) -> None:
    traj = make_trajectory("turntable", rest_s=2.0, turntable_rate_deg_s=30.0)
    sim = SimBoard(board, traj.sample, 300.0, seed=0, errors=False)
    t, v = sim.generate(300 * 10)
    si = board.volts_to_si(v)
    sel = t > 6.0
    assert np.degrees(si[sel, 5]).mean() == pytest.approx(30.0, abs=0.05)


def test_static_tilted_bank_shows_on_imu_y(board: Board) -> None:
    """Bank α (right side down) → +g·sin α on imu +y; pitch β (nose up) → +g·sin β on imu x."""
    traj = make_trajectory("static_tilted", tilt_bank_deg=10.0, tilt_pitch_deg=5.0)
    _, v = SimBoard(board, traj.sample, 300.0, seed=0, errors=False).generate(600)
    accel, _, _ = board.volts_to_imu(v)
    m = accel.mean(axis=0)
    expected = traj.sample(np.array([0.0])).specific_force_b_m_s2[0]
    np.testing.assert_allclose(m, expected, atol=board.lsb_si()[0])
    assert m[1] > 0.15 * G and m[0] > 0.05 * G


def test_gyrating_scenario_stays_inside_the_ranges(board: Board) -> None:
    traj = make_trajectory("gyrating")
    _, v = SimBoard(board, traj.sample, 300.0, seed=0).generate(300 * 40)
    assert not board.saturated(v).any()


def test_deterministic_and_block_invariant(board: Board) -> None:
    traj = make_trajectory("gyrating")
    a = SimBoard(board, traj.sample, 300.0, seed=9).generate(1000)[1]
    s = SimBoard(board, traj.sample, 300.0, seed=9)
    b = np.concatenate([s.generate(n)[1] for n in (1, 299, 400, 300)])
    np.testing.assert_array_equal(a, b)
    c = SimBoard(board, traj.sample, 300.0, seed=10).generate(1000)[1]
    assert not np.array_equal(a, c)


def test_sim_source_paces_to_the_monotonic_clock(board: Board) -> None:
    now = [0]
    src = SimSource(_static(board, 300.0), max_block_s=0.25, monotonic_ns=lambda: now[0])
    assert src.read() is None  # not started
    src.start(5_000_000_000)
    b0 = src.read()
    assert b0 is not None and len(b0) == 1 and b0.t_ns[0] == 5_000_000_000
    assert src.read() is None
    now[0] = 1_000_000_000  # 1 s later: samples 1…300 are due
    total = 1
    while (b := src.read()) is not None:
        assert b.first_index == total and len(b) <= 75
        total += len(b)
    assert total == 301
    now[0] = 11_000_000_000  # a 10 s stall: caught up over several reads, nothing lost
    reads = 0
    while (b := src.read()) is not None:
        total += len(b)
        reads += 1
    assert total == 3301 and reads == 40
    src.stop()
    now[0] = 12_000_000_000
    assert src.read() is None


def test_bad_profile_and_rate_are_config_errors(board: Board) -> None:
    with pytest.raises(ConfigError):
        TemperatureProfile(kind="sauna")
    with pytest.raises(ConfigError):
        _static(board, 0.0)


def test_temperature_profiles() -> None:
    warm = TemperatureProfile(kind="warmup", start_c=20.0, end_c=40.0, tau_s=100.0)
    assert warm.air_c(np.array([0.0, 100.0, 1e6])) == pytest.approx([20.0, 40 - 20 / math.e, 40])
    ch = TemperatureProfile(kind="chamber", start_c=60.0, end_c=10.0, hold_s=1200.0,
                            ramp_c_per_min=1.0)
    assert ch.levels() == [60.0, 50.0, 40.0, 30.0, 20.0, 10.0]
    assert ch.air_c(np.array([600.0, 1200.0 + 300.0, 2400.0 + 600.0])) == pytest.approx(
        [60.0, 55.0, 50.0])
    _ = SimpleNamespace


def test_sim_source_start_time_in_the_future_delays_the_first_sample(board: Board) -> None:
    now = [10_000_000_000]
    src = SimSource(_static(board, 300.0), monotonic_ns=lambda: now[0])
    src.start(7_000_000_000, mono0_ns=now[0] + 2_000_000_000)  # sample 0 due in 2 s
    assert src.now_ns() == now[0] and src.read() is None
    now[0] += 1_999_999_999
    assert src.read() is None
    now[0] += 1
    b = src.read()
    assert b is not None and b.first_index == 0 and len(b) == 1
    assert b.t_ns[0] == 7_000_000_000
    now[0] += 1_000_000_000
    n = 1
    while (b := src.read()) is not None:
        n += len(b)
    assert n == 301


def test_sim_source_generating_ahead_keeps_every_sample(board: Board) -> None:
    """Blocks handed out by the paced source are exactly the board's samples, in order."""
    traj = make_trajectory("gyrating", rest_s=0.2)
    now = [0]
    src = SimSource(SimBoard(board, traj.sample, 500.0, seed=4), max_block_s=0.1,
                    monotonic_ns=lambda: now[0], gen_block_s=0.3)
    src.start(0)
    rng = np.random.default_rng(3)
    got = []
    for _ in range(200):
        now[0] += int(rng.integers(1, 30_000_000))  # 1 … 30 ms between reads
        while (b := src.read()) is not None:
            got.append(b)
    volts = np.concatenate([b.volts for b in got])
    assert [b.first_index for b in got] == list(np.cumsum([0] + [len(b) for b in got[:-1]]))
    ref = SimBoard(board, traj.sample, 500.0, seed=4).generate(len(volts))[1]
    np.testing.assert_array_equal(volts, ref)
    assert len(volts) == math.floor(now[0] * 500.0 / 1e9) + 1
    assert src.stats().samples == len(volts)


# ------------------------------------------- cases the mutation run of sim_source found untested


def _constant_truth(f_imu: list[float], w_imu: list[float]) -> TruthSampler:
    """A truth sampler holding one specific force (m/s²) and rate (rad/s) in imu_link."""

    def sample(t: np.ndarray) -> SimpleNamespace:
        n = len(t)
        return SimpleNamespace(specific_force_b_m_s2=np.tile(f_imu, (n, 1)),
                               rate_b_rad_s=np.tile(w_imu, (n, 1)))

    return cast(TruthSampler, sample)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_each_triad_has_its_own_misalignment(board: Board, seed: int) -> None:
    """A rate about board z leaks into the x and y gyros through the gyro triad's misalignment
    (``misalign[1]``), a specific force along board z into the x and y accelerometers through
    the accelerometer triad's (``misalign[0]``); same seed, so every other error cancels."""
    g = board.gravity_m_s2
    w = math.radians(30.0)  # imu z = board z

    def run(f_z: float, w_z: float) -> tuple[SimBoard, np.ndarray]:
        sim = SimBoard(board, _constant_truth([0.0, 0.0, f_z], [0.0, 0.0, w_z]), 300.0, seed,
                       quantise=False)
        return sim, sim.generate(300)[1]

    sim, base = run(g, 0.0)
    _, spun = run(g, w)
    _, pushed = run(2.0 * g, 0.0)
    v_per_unit = np.array([c.v_per_unit for c in board.channels])
    # 25 °C: no temperature terms; the bow nonlinearity of a 0.3 °/s cross-rate is ~1e-5 °/s
    gyro_dps = (spun - base)[:, 3:5] / v_per_unit[3:5]
    expected_dps = (1.0 + sim.scale_error[3:5]) * sim.misalign[1][0:2, 2] * 30.0
    np.testing.assert_allclose(gyro_dps, np.broadcast_to(expected_dps, gyro_dps.shape), atol=1e-3)
    accel_g = (pushed - base)[:, 0:2] / v_per_unit[0:2]
    expected_g = (1.0 + sim.scale_error[0:2]) * sim.misalign[0][0:2, 2] * 1.0
    np.testing.assert_allclose(accel_g, np.broadcast_to(expected_g, accel_g.shape), atol=1e-4)


@pytest.mark.parametrize("air_c", [45.0, 5.0])
def test_the_quadratic_temperature_drift_is_per_degree_squared(board: Board, air_c: float) -> None:
    """``temp_static_ticks_per_c2`` (0 in the shipped board file, a user's may set it): a2 · ΔT²
    ADC ticks on every inertial channel, the same 20 ticks 20 °C above and below 25 °C."""
    data = yaml.safe_load(board.source_text)
    for s in data["sensors"].values():
        s["temp_static_ticks_per_c2"] = 0.05
    curved = parse_board(data)
    prof = TemperatureProfile(kind="constant", start_c=air_c)

    def run(b: Board) -> np.ndarray:
        return SimBoard(b, make_trajectory("static_level").sample, 300.0, seed=3,
                        temperature=prof, quantise=False).generate(300)[1]

    ticks = (run(curved) - run(board))[:, :6] / board.lsb_v
    np.testing.assert_allclose(ticks, 0.05 * (air_c - 25.0) ** 2, atol=1e-6)


@pytest.mark.parametrize("field", ["tau_s", "hold_s", "ramp_c_per_min", "step_c"])
@pytest.mark.parametrize("value", [0.0, -0.5])
def test_profile_times_ramp_and_step_must_be_positive(field: str, value: float) -> None:
    with pytest.raises(ConfigError, match="must be > 0"):
        TemperatureProfile(kind="chamber", **{field: value})


def test_temperature_profile_defaults_are_the_nodes_and_the_papers() -> None:
    """A profile built without every figure (``SimBoard``'s default, a script's) behaves as
    daq_node's documented defaults (config/daq_node.yaml) and, for the chamber, as the paper:
    each level held 20 min, then a 1 °C/min ramp."""
    from ins_common.config import load_node_params

    p = load_node_params(repo_root() / "config" / "daq_node.yaml")
    d = TemperatureProfile()
    assert (d.kind, d.start_c, d.end_c, d.tau_s, d.hold_s, d.step_c, d.ramp_c_per_min) == (
        p["sim_temperature_profile"], p["sim_temperature_c"], p["sim_temperature_end_c"],
        p["sim_temperature_tau_s"], p["sim_chamber_hold_s"], p["sim_chamber_step_c"],
        p["sim_chamber_ramp_c_per_min"])
    ch = TemperatureProfile(kind="chamber", start_c=60.0, end_c=10.0)
    air = ch.air_c(np.array([0.0, 1199.9, 1200.0, 1230.0, 1800.0, 1800.0 + 1200.0]))
    np.testing.assert_allclose(air, [60.0, 60.0, 60.0, 59.5, 50.0, 50.0])
