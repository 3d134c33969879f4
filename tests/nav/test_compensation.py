"""Temperature compensation (paper §6.5): model, config, and the fit on the simulated board."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from navdata import (
    ImuData,
    arrays,
    compensation,
    make_aided_config,
    make_config,
    perfect_imu,
    run_core,
    sim_board_imu,
    tilt_deg,
)

from ins_common.errors import ConfigError
from ins_nav_core.compensation import (
    CHANNELS,
    ChannelModel,
    TemperatureTracker,
    fit_channel,
    load_compensation,
)
from ins_nav_core.core import NavCore
from ins_sim.trajectory import make_trajectory

ENC03_TICK_DEG_S = 0.18219
ADXL_TICK_MG = 5.549


def test_config_matches_the_papers_magnitudes() -> None:
    m = compensation()
    span = 60.0  # °C
    ticks = {ch: abs(c.bias(span, 0.0) - c.bias(0.0, 0.0)) / c.si_per_unit
             for ch, c in zip(CHANNELS, m.channels, strict=True)}
    for ch in ("accel_x", "accel_y", "accel_z"):
        assert 3 <= ticks[ch] <= 8  # paper: about 5 ticks over 60 °C
    for ch in ("rate_x", "rate_y"):
        assert 100 <= ticks[ch] <= 200  # paper: about 150 ticks over 60 °C
    assert 20 <= ticks["rate_z"] <= 40  # paper: about 30 ticks over 60 °C
    # Paper's ADXL210 formula: 0.1 tick/°C; here the 5-ticks-over-60 °C figure (0.083).
    assert m.channels[0].si_per_unit == pytest.approx(ADXL_TICK_MG * 1e-3 * 9.80665, rel=1e-3)
    assert m.channels[3].si_per_unit == pytest.approx(math.radians(ENC03_TICK_DEG_S), rel=1e-3)


def test_tracker_mean_and_rate_of_a_ramp() -> None:
    tr = TemperatureTracker((60.0,), (30.0,), 5.0)
    rate = 0.02  # °C/s
    for k in range(0, 6000):
        tr.update(k * 100_000_000, 20.0 + rate * k * 0.1)
    assert tr.dtdt[30.0] == pytest.approx(rate, rel=0.01)
    # An exponential mean with τ = 30 s lags a ramp by τ.
    assert tr.means[60.0] == pytest.approx(20.0 + rate * 599.9 - rate * 30.0, abs=0.01)


def test_bad_compensation_files_are_clear_errors(tmp_path: Path) -> None:
    p = tmp_path / "c.yaml"
    p.write_text("channels: {rate_q: {poly: [1.0]}}\n")
    with pytest.raises(ConfigError, match="unknown channels rate_q"):
        load_compensation(p)
    p.write_text("channels: {rate_x: {poly: [a]}}\n")
    with pytest.raises(ConfigError, match="'poly' must be a list of numbers"):
        load_compensation(p)
    p.write_text("channels: {rate_x: {dtdt_tau_s: 0}}\n")
    with pytest.raises(ConfigError, match="dtdt_tau_s"):
        load_compensation(p)
    with pytest.raises(ConfigError, match="not found"):
        load_compensation(tmp_path / "none.yaml")


def test_polynomial_input_transform_paper_env05_form() -> None:
    """The paper's ENV05 polynomial in temperature-channel ticks, b = −P(x)."""
    paper = (2.608e-5, -0.0435, 23.213, -1981.2)
    c = ChannelModel(poly=tuple(-v for v in paper), x0=380.0, x_per_c=2.6, si_per_unit=1.0)
    x = 380.0 + 2.6 * 30.0
    assert c.bias(30.0, 0.0) == pytest.approx(-np.polyval(paper, x))


@pytest.fixture(scope="module")
def chamber_run() -> ImuData:
    from ins_daq_driver.sim_source import TemperatureProfile

    prof = TemperatureProfile(kind="chamber", start_c=40.0, end_c=20.0, step_c=10.0,
                              hold_s=250.0, ramp_c_per_min=2.0)
    return sim_board_imu("static_level", 1350.0, rate_hz=100.0, seed=11, temperature=prof)


def test_dtdt_fit_on_the_simulated_board_reproduces_the_config(chamber_run: ImuData) -> None:
    """The ENC03 dynamic term the paper could not fit: refit it on the simulated board and
    compare with config/compensation_eth2000.yaml (and the static slopes with the paper)."""
    d = chamber_run
    assert d.temp_c is not None
    m = compensation()
    n = 100
    N = len(d.t_ns) // n
    t = d.t_ns[: N * n : n].tolist()
    temp = d.temp_c[: N * n].reshape(N, n).mean(1).tolist()
    vals = np.concatenate([d.accel, d.rate], 1)[: N * n].reshape(N, n, 6).mean(1)
    for j in (3, 4, 5):
        c = m.channels[j]
        slope, dyn = fit_channel(t, temp, vals[:, j].tolist(), c.mean_window_s, c.dtdt_tau_s,
                                 m.dtdt_smooth_s, skip_s=120.0)
        assert slope / c.si_per_unit == pytest.approx(c.poly[0], rel=0.1), CHANNELS[j]
        assert dyn / c.si_per_unit == pytest.approx(c.dtdt, rel=0.1), CHANNELS[j]


def test_compensation_reduces_the_gyro_drift_in_a_temperature_ramp(chamber_run: ImuData) -> None:
    """Unregulated, 60 s in the middle of a 2 °C/min ramp: the tilt drift with the fitted
    compensation is a fraction of the drift without it."""
    d = chamber_run
    assert d.temp_c is not None
    i0 = 250 * 100 + 60 * 100  # inside the first ramp
    sel = slice(i0, i0 + 65 * 100)
    part = ImuData(d.t_ns[sel], d.accel[sel], d.rate[sel], d.temp_c[sel])
    res = {}
    for comp in (False, True):
        core = NavCore(make_config(righting=False, compensation=comp), compensation())
        # The temperature stream runs before the navigation starts (daq_node publishes it from
        # its start): the smoothed dT/dt has settled (it needs a few dtdt_tau_s).
        for k in range(i0 - 200 * 100, i0, 10):
            core.add_temperature(int(d.t_ns[k]), float(d.temp_c[k]))
        _, outs = run_core(core, part, temp_every=10)
        assert core.compensating == comp
        res[comp] = tilt_deg(arrays(outs)["euler"])[-1]
    assert res[False] > 2.0  # the ramp's dT/dt drives the ENC03 far (≈ 0.3°/s)
    assert res[True] < 0.25 * res[False]


@pytest.mark.parametrize("config", ["defaults", "paper_unregulated"])
@pytest.mark.parametrize("temp_every", [1, 60])
def test_a_quantised_noisy_temperature_channel_invents_no_drift(
    config: str, temp_every: int,
) -> None:
    """Issue 17's case: a perfect IMU at rest whose temperature channel has only the board's
    12-bit steps (0.078 °C) and 0.03 °C of noise around a constant 25 °C. Compensation on (the
    default), no temperature history before the start: the tracker must not take the first,
    quantised reading or the noise for a trend (< 0.05° tilt, < 0.5 m after 34 s). Before the
    fix: up to 0.22° (defaults) and 3° / 180 m (unregulated)."""
    cfg = make_aided_config() if config == "defaults" else make_config(righting=False)
    lsb = 0.078
    for seed in range(3):
        d = perfect_imu(make_trajectory("static_level"), 34.0)
        rng = np.random.default_rng(seed)
        d.temp_c = np.round((25.0 + 0.03 * rng.standard_normal(len(d.t_ns))) / lsb) * lsb
        core = NavCore(cfg, compensation())
        _, outs = run_core(core, d, temp_every=temp_every)
        assert core.compensating
        a = arrays(outs)
        assert tilt_deg(a["euler"])[-1] < 0.05, seed
        assert np.linalg.norm(a["pos"][-1]) < 0.5, seed


def test_the_significance_threshold_passes_a_real_change() -> None:
    """The soft threshold takes only the noise margin off: a 1 °C step of the mean temperature
    and a 0.02 °C/s ramp are compensated to within a few standard errors."""
    m = compensation()
    tr = m.tracker()
    rng = np.random.default_rng(1)
    t = 0
    for _ in range(50):  # 10 s at 5 Hz at 25 °C: the reference
        t += 200_000_000
        tr.update(t, 25.0 + 0.03 * rng.standard_normal())
    ref = tr.reference()
    assert all(abs(v) < 1e-12 for v in tr.relative_biases(m, ref))
    for k in range(3000):  # 600 s of a 0.02 °C/s ramp
        t += 200_000_000
        tr.update(t, 25.0 + 0.02 * 0.2 * k + 0.03 * rng.standard_normal())
    rel = tr.relative_biases(m, ref)
    raw = tr.biases(m)
    for j in (3, 4):  # the ENC03: static slope and dT/dt term
        c = m.channels[j]
        full = raw[j] - c.bias(ref.means[c.mean_window_s], 0.0)
        assert rel[j] == pytest.approx(full, rel=0.02), CHANNELS[j]
