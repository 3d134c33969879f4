"""Temperature calibration on the simulated climate chamber against the simulator's truth.

Goals (issue 16): coefficients within 10 %; compensated bias residual over the chamber range
< 2 LSB. The written file is read back with the node's loader
(``ins_nav_core.compensation.load_compensation``) and applied the way the node applies it.

Truth in ticks (board file ``sensors:``), imu_link signs (y = −board x): ADXL210 static 0.0833
ticks/°C, the z axis (reading +1 g) plus its scale-factor tempco 1e-4/°C × 1 g = 0.018 ticks/°C;
ENC03 2.5 ticks/°C and 3000 ticks/(°C/s); ENV05 0.5 ticks/°C and 300 ticks/(°C/s).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from calibdata import COMP_YAML, board, last_json, lsb_imu, run_ins
from ins_calib.simbag import SimRecording, simulate, to_recording, write_bag
from ins_calib.thermal import channel_tick_sizes, fit_temperature

from ins_daq_driver.board import Board
from ins_daq_driver.sim_source import TemperatureProfile
from ins_nav_core.compensation import TemperatureTracker, load_compensation

# 40 → 30 → 20 °C, 250 s holds, 2 °C/min ramps: 1350 s
CHAMBER = TemperatureProfile(kind="chamber", start_c=40.0, end_c=20.0, step_c=10.0,
                             hold_s=250.0, ramp_c_per_min=2.0)
DURATION_S = 1350.0


def _static_truth(b: Board) -> np.ndarray:
    a, e3, e5 = b.sensors["adxl210"], b.sensors["enc03"], b.sensors["env05"]
    lsb_g = b.lsb_v / b.channels[2].v_per_unit
    z_extra = a.scale_factor_tempco_per_c / lsb_g
    return np.array([a.temp_static_ticks_per_c, -a.temp_static_ticks_per_c,
                     a.temp_static_ticks_per_c + z_extra, e3.temp_static_ticks_per_c,
                     -e3.temp_static_ticks_per_c, e5.temp_static_ticks_per_c])


def _dynamic_truth(b: Board) -> np.ndarray:
    e3, e5 = b.sensors["enc03"], b.sensors["env05"]
    return np.array([e3.temp_dynamic_ticks_per_c_s, -e3.temp_dynamic_ticks_per_c_s,
                     e5.temp_dynamic_ticks_per_c_s])


@pytest.fixture(scope="module", params=(11, 3))
def chamber(request: pytest.FixtureRequest) -> SimRecording:
    return simulate("static_level", DURATION_S, 100.0, seed=request.param,
                    temperature=CHAMBER, min_internal_rate_hz=500.0)


def _fit(rec: SimRecording):  # type: ignore[no-untyped-def]
    tmpl = load_compensation(COMP_YAML)
    r = to_recording(rec)
    return r, fit_temperature(r, channel_tick_sizes(rec.board_text),
                              [c.mean_window_s for c in tmpl.channels],
                              [c.dtdt_tau_s for c in tmpl.channels], tmpl.dtdt_tau_s)


def test_chamber_fit_recovers_the_coefficients(chamber: SimRecording) -> None:
    _r, fit = _fit(chamber)
    b = chamber.sim.board
    slopes = np.array([c.slope_ticks_per_c(30.0) for c in fit.channels])
    np.testing.assert_allclose(slopes / _static_truth(b), 1.0, atol=0.10)
    dyn = np.array([c.dtdt_ticks for c in fit.channels[3:]])
    np.testing.assert_allclose(dyn / _dynamic_truth(b), 1.0, atol=0.10)
    assert [c.dtdt_ticks for c in fit.channels[:3]] == [0.0, 0.0, 0.0]  # not fitted: accels
    assert all(c.order == 1 for c in fit.channels)  # the board's drift is linear
    assert max(c.residual_max_ticks for c in fit.channels) < 2.0
    assert min(c.raw_span_ticks for c in fit.channels[3:5]) > 100.0  # ENC03: there was drift


def test_written_file_loads_and_compensates_as_the_node_does(tmp_path: Path) -> None:
    rec = simulate("static_level", DURATION_S, 100.0, seed=5, temperature=CHAMBER,
                   min_internal_rate_hz=500.0)
    bag = write_bag(tmp_path / "chamber.mcap", rec)
    comp = tmp_path / "comp.yaml"
    code, out, err = run_ins(["calibrate", "temperature", str(bag), "-o", str(comp), "--json",
                              "--plot", str(tmp_path / "fit.png")])
    assert code == 0, err
    res = last_json(out)
    assert res["file"] == str(comp) and (tmp_path / "fit.png").stat().st_size > 10_000
    model = load_compensation(comp)
    assert model.dtdt_smooth_s == res["dtdt_smooth_s"]
    # apply it like strapdown_node: tracker over the temperatures, b(T̄, Ṫ) per sample
    tr = TemperatureTracker(model.windows_s, model.dtdt_taus_s, model.dtdt_smooth_s)
    n = len(rec.t_ns)
    y = np.concatenate([rec.accel_b_m_s2, rec.rate_b_rad_s], axis=1)
    step = 10  # every 10th sample: 10 Hz of temperature, the compensation of 1 s means
    comp_b = np.empty((n // step, 6))
    for k, i in enumerate(range(0, n - n % step, step)):
        tr.update(int(rec.t_ns[i]), float(rec.temp_c[i]))
        comp_b[k] = tr.biases(model)
    lsb = lsb_imu(rec.sim.board)
    ym = y[: n - n % step].reshape(-1, step, 6).mean(axis=1)
    resid = (ym - comp_b) / lsb
    resid -= resid.mean(axis=0)  # the zero offsets of the initialisation
    m = len(resid) // 100 * 100  # 10 s means
    r10 = resid[:m].reshape(-1, 100, 6).mean(axis=1)
    raw = (ym / lsb)[:m].reshape(-1, 100, 6).mean(axis=1)
    assert np.abs(r10).max() < 2.0
    assert np.ptp(raw[:, 3]) > 100.0  # … of an ENC03 that drifted by over 100 ticks


def test_cross_validation_picks_a_quadratic_when_the_drift_is_one() -> None:
    b = board(enc03={"temp_static_ticks_per_c2": 0.1})
    rec = simulate("static_level", DURATION_S, 100.0, seed=2, board=b, temperature=CHAMBER,
                   min_internal_rate_hz=500.0)
    _r, fit = _fit(rec)
    rx, ry = fit.channels[3], fit.channels[4]
    assert rx.order == 2 and ry.order == 2
    assert rx.poly_ticks[0] == pytest.approx(0.1, rel=0.1)
    assert ry.poly_ticks[0] == pytest.approx(-0.1, rel=0.1)
    # d/dT of 2.5·(T−25) + 0.1·(T−25)² at 30 °C is 3.5 ticks/°C
    assert rx.slope_ticks_per_c(30.0) == pytest.approx(3.5, rel=0.1)
    assert fit.channels[0].order == 1


def test_refusals(tmp_path: Path) -> None:
    flat = write_bag(tmp_path / "flat.mcap", simulate("static_level", 60.0, 50.0, seed=0))
    code, _out, err = run_ins(["calibrate", "temperature", str(flat), "-o",
                              str(tmp_path / "c.yaml")])
    assert code != 0 and err.count("\n") == 1 and "spans only" in err, err
    moving = write_bag(tmp_path / "gyr.mcap", simulate("gyrating", 60.0, 50.0, seed=0,
                                                        traj_opts={"rest_s": 2.0}))
    code, _out, err = run_ins(["calibrate", "temperature", str(moving), "-o",
                              str(tmp_path / "c.yaml")])
    assert code != 0 and err.count("\n") == 1 and "moved" in err, err
    assert not (tmp_path / "c.yaml").exists()
