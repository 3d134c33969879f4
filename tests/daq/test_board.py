"""Board model: LSB sizes, round trips within 1 LSB, raw-tick recovery, saturation, the
board→imu_link axis map, and one-line errors for bad board files."""

from __future__ import annotations

import math

import numpy as np
import pytest
import yaml

from harness import repo_root
from ins_common.errors import ConfigError
from ins_daq_driver.board import Board, load_board, parse_board, si_to_ticks, ticks_to_si

G = 9.80665
BOARD_FILE = repo_root() / "config" / "board_eth2000.yaml"


@pytest.fixture(scope="module")
def board() -> Board:
    return load_board(BOARD_FILE)


def test_lsb_sizes_match_design(board: Board) -> None:
    """DESIGN.md §3: 1 LSB = 1.2207 mV; 5.55 mg; 0.18 °/s (ENC03); 0.046 °/s (ENV05); 0.08 °C."""
    assert board.lsb_v == pytest.approx(1.2207e-3, rel=1e-4)
    lsb = board.lsb_si()
    assert lsb[0:3] / G * 1e3 == pytest.approx([5.55] * 3, rel=2e-3)
    assert np.degrees(lsb[3:5]) == pytest.approx([0.182] * 2, rel=3e-3)
    assert np.degrees(lsb[5]) == pytest.approx(0.0462, rel=3e-3)
    assert lsb[6] == pytest.approx(0.0783, rel=3e-3)


def test_round_trip_within_one_lsb(board: Board) -> None:
    rng = np.random.default_rng(7)
    n = 5000
    accel = rng.uniform(-10.0 * G, 10.0 * G, (n, 3))
    rate = np.radians(rng.uniform(-80.0, 80.0, (n, 3)))
    temp = rng.uniform(-10.0, 80.0, n)
    ticks = si_to_ticks(board, accel, rate, temp)
    a2, w2, t2 = ticks_to_si(board, ticks)
    lsb = board.lsb_si()
    assert np.all(np.abs(board.imu_to_board(a2 - accel)) <= lsb[0:3] * 0.5 + 1e-12)
    assert np.all(np.abs(board.imu_to_board(w2 - rate)) <= lsb[3:6] * 0.5 + 1e-12)
    assert np.all(np.abs(t2 - temp) <= lsb[6] * 0.5 + 1e-12)
    # volts ↔ SI exactly inverse (no quantisation)
    v = board.imu_to_volts(accel, rate, temp)
    a3, w3, t3 = board.volts_to_imu(v)
    np.testing.assert_allclose(a3, accel, atol=1e-9)
    np.testing.assert_allclose(w3, rate, atol=1e-12)
    np.testing.assert_allclose(t3, temp, atol=1e-9)


def test_raw_ticks_recovered_exactly_from_published_si(board: Board) -> None:
    rng = np.random.default_rng(3)
    ticks = rng.integers(0, 4096, (2000, 7))
    accel, rate, temp = ticks_to_si(board, ticks)
    np.testing.assert_array_equal(si_to_ticks(board, accel, rate, temp), ticks)


def test_recalibration_with_another_board_file(board: Board) -> None:
    """Ticks recovered with the recording's calibration convert with a different one."""
    data = yaml.safe_load(BOARD_FILE.read_text())
    data["channels"]["ax"]["sensitivity_v_per_unit"] = 0.105
    other = parse_board(data)
    ticks = np.full((1, 7), 2048 + 100)
    a_old, _, _ = ticks_to_si(board, ticks)
    a_new, _, _ = ticks_to_si(other, si_to_ticks(board, *ticks_to_si(board, ticks)))
    # ax is board x = imu −y: 100 ticks at 105 mV/g instead of 100 mV/g
    assert a_new[0, 1] == pytest.approx(a_old[0, 1] * 100 / 105, rel=1e-9)


def test_saturation_clips_to_the_range(board: Board) -> None:
    accel = np.array([[0.0, 0.0, 15.0 * G], [0.0, 0.0, -15.0 * G], [0.0, 0.0, G]])
    v = board.imu_to_volts(accel, np.zeros((3, 3)), np.full(3, 25.0))
    ticks = board.volts_to_ticks(v)
    assert ticks[0, 2] == 4095 and ticks[1, 2] == 0
    sat = board.saturated(v)
    assert sat[0, 2] and sat[1, 2] and not sat[2, 2]
    q = board.quantise_volts(v)
    assert q[0, 2] == pytest.approx(4095 * board.lsb_v) and q[1, 2] == 0.0
    # Range of the ADXL210 channel: ±2.5 V / 0.22 V/g ≈ ±11.4 g
    a_max, _, _ = ticks_to_si(board, np.full((1, 7), 4095))
    assert board.imu_to_board(a_max)[0, 2] / G == pytest.approx(11.36, abs=0.01)


@pytest.mark.parametrize(
    ("imu_axis", "board_axis", "sign"),
    [(0, 1, 1.0), (1, 0, -1.0), (2, 2, 1.0)],  # x_imu = y_b, y_imu = −x_b, z_imu = z_b
)
def test_axis_map_each_axis(board: Board, imu_axis: int, board_axis: int, sign: float) -> None:
    """A positive input on one imu_link axis moves exactly one board channel, with the sign of
    INTERFACE.md, for both the accelerometers and the gyros."""
    e = np.zeros((1, 3))
    e[0, imu_axis] = 1.0
    v = board.imu_to_volts(e * G, e * 0.5, np.array([35.0]))
    dv = v[0] - board.zero_v()
    for triad in (0, 3):
        moved = np.flatnonzero(np.abs(dv[triad:triad + 3]) > 1e-9)
        assert list(moved) == [board_axis]
        assert math.copysign(1.0, dv[triad + board_axis]) == sign


def test_tilt_right_reads_plus_y(board: Board) -> None:
    """Right side down by α: the reaction to gravity has +g·sin α on imu +y, −g·sin α on board x."""
    alpha = math.radians(20.0)
    f_imu = np.array([[0.0, G * math.sin(alpha), G * math.cos(alpha)]])
    f_b = board.imu_to_board(f_imu)
    assert f_b[0, 0] == pytest.approx(-G * math.sin(alpha))  # board x = right
    ticks = si_to_ticks(board, f_imu, np.zeros((1, 3)), np.array([25.0]))
    assert ticks[0, 0] < 2048  # ax (right) below the working point


def _bad(mutate: object) -> str:
    data = yaml.safe_load(BOARD_FILE.read_text())
    assert callable(mutate)
    mutate(data)
    with pytest.raises(ConfigError) as info:
        parse_board(data)
    msg = str(info.value)
    assert "\n" not in msg and msg.startswith("board file:")
    return msg


def test_bad_board_files_fail_with_one_line() -> None:
    assert "bits" in _bad(lambda d: d["adc"].update(bits=40))
    assert "axis_map" in _bad(lambda d: d["axis_map"]["x"].update(board_axis="x"))
    assert "axis_map" in _bad(lambda d: d["axis_map"]["z"].update(sign=-1))  # left-handed
    assert "gain" in _bad(lambda d: d["channels"]["wz"].update(gain=-1.0))
    assert "zero_v" in _bad(lambda d: d["channels"]["ay"].update(zero_v=7.0))
    assert "channels" in _bad(lambda d: d["channels"].pop("T"))
    assert "noise_density" in _bad(lambda d: d["sensors"]["enc03"].update(noise_density="x"))
    assert "unknown" in _bad(lambda d: d["sensors"]["enc03"].update(nosie=1.0))


def test_missing_board_file_is_config_error(tmp_path: object) -> None:
    with pytest.raises(ConfigError):
        load_board("/nonexistent/board.yaml")


def test_the_cached_converter_gives_the_same_bits_as_volts_to_imu() -> None:
    board = load_board(repo_root() / "config" / "board_eth2000.yaml")
    rng = np.random.default_rng(9)
    conv = board.imu_converter()
    for n in (1, 4, 300):
        volts = rng.uniform(0.0, 5.0, (n, 7))
        for a, b in zip(conv(volts), board.volts_to_imu(volts), strict=True):
            assert a.tobytes() == b.tobytes()
