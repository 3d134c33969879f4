"""Gyro calibration on the simulated rate table against the simulator's truth.

Goals (issue 16): scale factor within 0.5 % from whole turns; biases within ½ LSB (the ENC03's
step is 0.18 °/s, the ENV05's 0.046 °/s; with noise far below one step, the mean of a
quantised constant is off by up to half a step — the limit this board sets).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from calibdata import gyro_truth, last_json, lsb_imu, no_bias_wander, run_ins
from ins_calib.gyro import fit_gyro
from ins_calib.rest import find_rest
from ins_calib.simbag import SimRecording, simulate, to_recording, write_bag

from ins_sim.trajectory import RATE_TABLE_PLAN


@pytest.fixture(scope="module", params=(4, 9))
def table(request: pytest.FixtureRequest) -> SimRecording:
    return simulate("rate_table", 202.0, 100.0, seed=request.param, board=no_bias_wander(),
                    min_internal_rate_hz=1000.0)


@pytest.mark.parametrize("rates", [None, [30.0, 60.0]])
def test_rate_table_recovers_bias_scale_cross_axis(table: SimRecording,
                                                   rates: list[float] | None) -> None:
    r = to_recording(table)
    rests = find_rest(r.t_s, r.accel_b_m_s2, r.rate_b_rad_s)
    assert len(rests) == len(RATE_TABLE_PLAN) + 1  # before, between and after the spins
    cal = fit_gyro(r.t_s, r.rate_b_rad_s, rests, rates)
    K_true, b_true = gyro_truth(table)
    assert cal.method == ("turns" if rates is None else "rates")
    assert len(cal.rotations) == len(RATE_TABLE_PLAN)
    half_lsb = 0.5 * lsb_imu(table.sim.board)[3:6]
    assert np.all(np.abs(cal.bias_rad_s - b_true) <= half_lsb + 1e-9)
    np.testing.assert_allclose(np.diag(cal.K) / np.diag(K_true), 1.0, atol=0.005)
    off = ~np.eye(3, dtype=bool)
    assert np.degrees(np.abs(cal.K - K_true)[off]).max() < 0.2
    assert np.abs(np.diag(K_true) - 1.0).max() > 0.01  # there are scale errors to find


def test_tumble_gives_biases_only_and_the_command_says_so(tmp_path: Path) -> None:
    rec = simulate("tumble", 60.0, 50.0, seed=1, min_internal_rate_hz=1000.0)
    bag = write_bag(tmp_path / "tumble.mcap", rec)
    code, out, err = run_ins(["calibrate", "gyro", str(bag), "--json"])
    assert code == 0, err
    res = last_json(out)
    assert res["method"] == "bias only" and res["scale_factor"] == [None, None, None]
    assert "biases only" in out


def test_command_json_and_bad_rates(tmp_path: Path, table: SimRecording) -> None:
    bag = write_bag(tmp_path / "table.mcap", table)
    code, out, err = run_ins(["calibrate", "gyro", str(bag), "--json", "-o",
                              str(tmp_path / "g.yaml")])
    assert code == 0, err
    res = last_json(out)
    K_true, _ = gyro_truth(table)
    np.testing.assert_allclose(np.array(res["scale_factor"]) / np.diag(K_true), 1.0, atol=0.005)
    assert res["rotations"] == 12 and (tmp_path / "g.yaml").is_file()
    for bad, word in (("abc", "give numbers"), ("0", "non-zero"), ("200", "no constant-rate")):
        code, out, err = run_ins(["calibrate", "gyro", str(bag), "--rates", bad])
        assert code != 0 and err.count("\n") == 1 and word in err, err
    moving = write_bag(tmp_path / "gyr.mcap", simulate("gyrating", 30.0, 50.0, seed=0,
                                                        traj_opts={"rest_s": 1.0}))
    code, _, err = run_ins(["calibrate", "gyro", str(moving)])
    assert code != 0 and err.count("\n") == 1 and "never stayed still" in err


def test_write_board_gyro(tmp_path: Path, table: SimRecording) -> None:
    from ins_daq_driver.board import load_board, si_to_ticks, ticks_to_si

    bag = write_bag(tmp_path / "table.mcap", table)
    out_board = tmp_path / "b.yaml"
    code, _out, err = run_ins(["calibrate", "gyro", str(bag), "--write-board", str(out_board)])
    assert code == 0, err
    old, new = table.sim.board, load_board(out_board)
    assert new.channels[:3] == old.channels[:3]
    ticks = si_to_ticks(old, table.accel_b_m_s2, table.rate_b_rad_s, table.temp_c)
    _acc, rate, _temp = ticks_to_si(new, ticks)
    r = to_recording(table)
    rests = find_rest(r.t_s, r.accel_b_m_s2, rate)
    cal = fit_gyro(r.t_s, rate, rests)
    assert np.all(np.abs(cal.bias_rad_s) < 0.5 * lsb_imu(old)[3:6] + 1e-6)
    np.testing.assert_allclose(np.diag(cal.K), 1.0, atol=2e-3)
