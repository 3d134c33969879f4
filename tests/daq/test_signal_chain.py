"""Analog chain: Butterworth −3 dB at the cut-off, DC group delay √2/(2π f_c) (4.5 ms at 50 Hz,
9.0 ms at 25 Hz) — in the filter alone and through the whole simulated board — and streaming
state (blocks give the same samples as one call)."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from harness import repo_root
from ins_daq_driver.board import Board, load_board
from ins_daq_driver.signal_chain import ButterworthLowpass, SignalChain, oversampling_factor
from ins_daq_driver.sim_source import SimBoard


@pytest.fixture(scope="module")
def board() -> Board:
    return load_board(repo_root() / "config" / "board_eth2000.yaml")


@pytest.mark.parametrize("fc", [50.0, 25.0])
@pytest.mark.parametrize("fs", [2100.0, 2000.0, 150.0 * 14])
def test_minus_3db_at_cutoff(fc: float, fs: float) -> None:
    f = ButterworthLowpass(fc, fs)
    t = np.arange(int(fs * 4)) / fs
    y = f.process(np.sin(2 * math.pi * fc * t))
    steady = y[int(fs * 2):]
    amp = math.sqrt(2.0) * float(np.std(steady))
    assert 20 * math.log10(amp) == pytest.approx(-3.01, abs=0.05)
    # and well inside the passband / stop band
    f2 = ButterworthLowpass(fc, fs)
    y2 = f2.process(np.sin(2 * math.pi * (fc / 10) * t))
    assert math.sqrt(2.0) * np.std(y2[int(fs * 2):]) == pytest.approx(1.0, abs=0.002)


@pytest.mark.parametrize(("fc", "delay_ms"), [(50.0, 4.50), (25.0, 9.00)])
def test_dc_group_delay(fc: float, delay_ms: float) -> None:
    fs = 2100.0
    f = ButterworthLowpass(fc, fs)
    t = np.arange(int(fs * 2)) / fs
    slope = 3.0
    y = f.process(slope * t)
    lag_s = (slope * t[-1] - y[-1]) / slope
    # the bilinear transform at 2.1 kHz is within 0.5 % of the analog prototype's delay
    assert lag_s * 1e3 == pytest.approx(math.sqrt(2) / (2 * math.pi * fc) * 1e3, rel=5e-3)
    assert lag_s * 1e3 == pytest.approx(delay_ms, abs=0.05)


def test_streaming_blocks_equal_one_call(board: Board) -> None:
    rng = np.random.default_rng(11)
    u = rng.normal(0.0, 1.0, (3000, 7)) * [1, 1, 1, 50, 50, 20, 5] + [0, 0, 1, 0, 0, 0, 25]
    whole = SignalChain(board, 2000.0).process(u)
    chain = SignalChain(board, 2000.0)
    parts = [chain.process(u[a:b]) for a, b in [(0, 1), (1, 500), (500, 501), (501, 3000)]]
    np.testing.assert_array_equal(np.concatenate(parts), whole)


def test_constant_input_passes_unchanged_from_the_first_sample(board: Board) -> None:
    chain = SignalChain(board, 2000.0, quantise=False)
    u = np.tile([0.1, -0.2, 1.0, 10.0, -5.0, 3.0, 30.0], (50, 1))
    v = chain.process(u)
    np.testing.assert_allclose(v, np.tile(v[0], (50, 1)), atol=1e-12)


def test_oversampling_factor() -> None:
    assert oversampling_factor(300.0, 2000.0) == 7
    assert oversampling_factor(2000.0, 2000.0) == 1
    assert oversampling_factor(150.0, 2000.0) == 14
    assert oversampling_factor(5000.0, 2000.0) == 1


@pytest.mark.parametrize(("channel", "fc"), [(3, 50.0), (5, 25.0)])
def test_group_delay_through_the_simulated_board(board: Board, channel: int, fc: float) -> None:
    """A rate ramp on one gyro reads late by √2/(2π f_c) at the ADC output (errors off)."""
    slope_dps = 20.0  # °/s per s
    rate_hz = 300.0
    imu_axis = {3: 1, 5: 2}[channel]  # board x = imu −y, board z = imu z
    sign = {3: -1.0, 5: 1.0}[channel]

    def truth(t: np.ndarray) -> SimpleNamespace:
        w = np.zeros((len(t), 3))
        w[:, imu_axis] = sign * np.radians(slope_dps * t)
        f = np.zeros((len(t), 3))
        f[:, 2] = 9.80665
        return SimpleNamespace(specific_force_b_m_s2=f, rate_b_rad_s=w)

    sim = SimBoard(board, truth, rate_hz, seed=0, errors=False, quantise=False)
    t_s, volts = sim.generate(int(rate_hz * 2))
    si = board.volts_to_si(volts)
    measured_dps = np.degrees(si[-100:, channel])
    lag_s = np.mean(slope_dps * t_s[-100:] - measured_dps) / slope_dps
    assert lag_s == pytest.approx(math.sqrt(2) / (2 * math.pi * fc), rel=0.01)
