"""Allan deviation of the simulated board at rest against the board file's noise figures.

Goals (issue 16): ARW and VRW within 10 %, bias instability within 30 % of the configured
values. The board is simulated with an ideal ADC (``quantise=False``): on the 12-bit board the
gyro noise is far below one step and σ(τ) reads the quantisation (the command says so). The
board file's ``noise_density`` is one-sided, so the IEEE random walk is N = ND/√2; its bias
instability is a first-order Gauss–Markov bias of σ_b, read at its bump as ≈ 0.93·σ_b
(:mod:`ins_calib.allan`). At 300 Hz the 50 Hz filters alias no noise (at 100 Hz they would add
about 7 % to the ADXL210/ENC03 figures).
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
from calibdata import BOARD_YAML, G, last_json, run_ins
from ins_calib.allan import allan_axis
from ins_calib.simbag import simulate, write_bag

from ins_daq_driver.board import load_board

SENSORS = ("enc03", "enc03", "env05")  # imu_link x, y, z gyros (x_imu = y_board)


def test_arw_and_vrw_from_a_bag(tmp_path: Path) -> None:
    rate = 300.0
    rec = simulate("static_level", 300.0, rate, seed=7, quantise=False,
                   min_internal_rate_hz=1000.0)
    bag = write_bag(tmp_path / "static.mcap", rec)
    code, out, err = run_ins(["allan", str(bag), "--json", "-o", str(tmp_path / "allan.png")])
    assert code == 0, err
    res = last_json(out)
    s = rec.sim.board.sensors
    arw = [s[n].noise_density / math.sqrt(2) * 60.0 for n in SENSORS]  # °/s/√Hz → °/√h
    vrw = s["adxl210"].noise_density * G / math.sqrt(2) * 60.0  # g/√Hz → m/s/√h
    np.testing.assert_allclose(res["gyro_arw_deg_sqrt_h"], arw, rtol=0.10)
    np.testing.assert_allclose(res["accel_vrw_m_s_sqrt_h"], [vrw] * 3, rtol=0.10)
    assert set(res) >= {"gyro_bias_instability_deg_h", "accel_bias_instability_m_s2"}
    assert res["quantisation_limited"] == []
    assert (tmp_path / "allan.png").stat().st_size > 10_000


def test_bias_instability_over_four_hours() -> None:
    # Bias instability is a long-τ property: without the analog filters (and so without
    # oversampling) the board can be simulated at 10 Hz, which keeps four hours cheap.
    b = load_board(BOARD_YAML)
    b = dataclasses.replace(b, channels=tuple(dataclasses.replace(c, filter_fc_hz=None)
                                              for c in b.channels))
    rate = 10.0
    rec = simulate("static_level", 4 * 3600.0, rate, seed=3, board=b, quantise=False,
                   min_internal_rate_hz=rate)
    s = rec.sim.board.sensors
    for k, name in enumerate(SENSORS):
        a = allan_axis(rec.rate_b_rad_s[:, k], rate)
        sigma = math.radians(s[name].bias_instability_sigma)
        assert a.bias_from_peak, name
        assert a.bias_instability == pytest.approx(sigma, rel=0.30), name
        # the bump sits near 1.9 correlation times (octave-spaced τ: within a factor of 2)
        tau = 1.9 * s[name].bias_instability_tau_s
        assert tau / 2 <= a.bias_tau_s <= tau * 2, name
    for k in range(3):
        a = allan_axis(rec.accel_b_m_s2[:, k], rate)
        sigma = s["adxl210"].bias_instability_sigma * G
        assert a.bias_instability == pytest.approx(sigma, rel=0.30)


def test_quantised_gyros_are_flagged_and_bad_input_refused(tmp_path: Path) -> None:
    bag = write_bag(tmp_path / "q.mcap", simulate("static_level", 120.0, 100.0, seed=1,
                                                   min_internal_rate_hz=1000.0))
    code, out, err = run_ins(["allan", str(bag), "--json"])
    assert code == 0, err
    assert last_json(out)["quantisation_limited"] == ["rate_x", "rate_y", "rate_z"]
    assert "quantisation" in out
    short = write_bag(tmp_path / "s.mcap", simulate("static_level", 20.0, 50.0, seed=1))
    code, _, err = run_ins(["allan", str(short)])
    assert code != 0 and err.count("\n") == 1 and "too short" in err
    moving = write_bag(tmp_path / "m.mcap", simulate("turntable", 150.0, 50.0, seed=1))
    code, _, err = run_ins(["allan", str(moving)])
    assert code != 0 and err.count("\n") == 1 and "moved" in err
