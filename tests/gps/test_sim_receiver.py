"""The simulated receiver: its sentences, styles, noise, no-fix periods and outages, and the pty
with unplug/replug read through the real serial reader (no ROS)."""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
import pynmea2
import pytest

from ins_gps_bridge.nmea import CovarianceType, FixStatus, GpsFix, GpsStreamDecoder, Service
from ins_gps_bridge.serial_source import SerialSource
from ins_gps_bridge.sim_receiver import (
    STYLES,
    CircleTruth,
    SimReceiver,
    SimReceiverConfig,
    nmea_stream,
    replay_serial,
    serial_stream,
)
from ins_sim.geodesy import geodetic_to_enu

S = 1_000_000_000


def decode_stream(stream: list[tuple[float, bytes]]) -> tuple[list[GpsFix], GpsStreamDecoder]:
    """Decode one burst per epoch (nmea_stream), polling between epochs."""
    dec = GpsStreamDecoder()
    fixes: list[GpsFix] = []
    for t, data in stream:
        fixes += dec.poll(int(t * S))
        fixes += dec.feed(data, int(t * S))
    fixes += dec.flush()
    return fixes, dec


def decode_serial(truth: object, duration_s: float,
                  cfg: SimReceiverConfig) -> tuple[list[GpsFix], GpsStreamDecoder]:
    """Decode the receiver's bytes as the serial line delivers them (sentence by sentence at
    cfg.baud), polled every 20 ms as gps_node does."""
    dec = GpsStreamDecoder()
    return [f for _, f in replay_serial(serial_stream(truth, duration_s, cfg), dec)], dec


@pytest.mark.parametrize("style", STYLES)
def test_every_sentence_has_a_valid_checksum_and_parses(style: str) -> None:
    stream = nmea_stream(CircleTruth(), 5.0, SimReceiverConfig(style=style,
                                                               no_fix_periods=((2.0, 3.0),)))
    types = set()
    for _, data in stream:
        for line in data.decode("ascii").split("\r\n"):
            if line:
                assert len(line) + 2 <= 82, line  # NMEA 0183 line length
                msg = pynmea2.parse(line, check=True)
                types.add(getattr(msg, "sentence_type", "proprietary"))
    expected = {"GGA", "RMC", "VTG", "GSA", "GSV"}
    if style.startswith("ublox"):
        expected |= {"GST", "ZDA", "GLL"}
    if style == "gpgl":
        expected |= {"GST"}
    if style == "quectel":
        expected |= {"GLL", "TXT", "proprietary"}
    assert types == expected


@pytest.mark.parametrize("style", STYLES)
def test_styles_decode_to_truth_within_noise(style: str) -> None:
    cfg = SimReceiverConfig(style=style, seed=3, horizontal_sigma_m=1.5, vertical_sigma_m=3.0,
                            no_fix_periods=((20.0, 25.0),))
    truth = CircleTruth(radius_m=40.0, speed_m_s=4.0, rest_s=2.0)
    fixes, dec = decode_serial(truth, 40.0, cfg)
    assert len(fixes) == 40
    assert dec.counters.rejected == 0 and dec.counters.garbage_bytes == 0
    errs_h, errs_v, errs_vel = [], [], []
    for k, f in enumerate(fixes):
        t = k / cfg.rate_hz
        assert f.utc_t_ns == int((cfg.start_utc.timestamp() + t) * S)
        if 20.0 <= t < 25.0:
            assert f.status == FixStatus.NO_FIX and math.isnan(f.lat_deg)
            continue
        assert f.status == FixStatus.FIX
        enu = geodetic_to_enu(f.lat_deg, f.lon_deg, f.alt_m, cfg.origin_llh)
        pos, vel = truth(t)
        errs_h.append(np.hypot(enu[0] - pos[0], enu[1] - pos[1]))
        errs_v.append(enu[2] - pos[2])
        assert f.vel_enu_m_s is not None
        errs_vel.append(np.hypot(f.vel_enu_m_s[0] - vel[0], f.vel_enu_m_s[1] - vel[1]))
        if style in ("sirf", "mtk", "quectel"):
            assert f.cov_type == CovarianceType.APPROXIMATED
        else:
            assert f.cov_type == CovarianceType.DIAGONAL_KNOWN
            assert f.position_cov_enu_m2[0] == pytest.approx(1.5 ** 2)
            assert f.position_cov_enu_m2[8] == pytest.approx(3.0 ** 2)
    # Horizontal error of 2-D Gaussian noise σ = 1.5 m: RMS ≈ σ·√2 ≈ 2.1 m; nothing beyond 5σ.
    rms_h = float(np.sqrt(np.mean(np.square(errs_h))))
    assert 1.2 < rms_h < 3.2, rms_h
    assert max(errs_h) < 5 * 1.5 * math.sqrt(2)
    assert 1.5 < float(np.std(errs_v)) < 4.5 and abs(float(np.mean(errs_v))) < 1.6
    assert max(errs_vel) < 0.4  # σ_vel = 0.05 m/s per axis (+ knot/degree rounding)


def test_styles_report_their_constellations() -> None:
    svc = {}
    for style in STYLES:
        fixes, _ = decode_stream(nmea_stream(CircleTruth(), 2.0, SimReceiverConfig(style=style)))
        svc[style] = fixes[0].service
    assert svc["ublox6"] == Service.GPS and svc["sirf"] == Service.GPS
    assert svc["ublox_m8"] == Service.GPS | Service.GLONASS
    assert svc["mtk"] == Service.GPS and svc["gpgl"] == Service.GPS | Service.GLONASS
    assert svc["ublox_f9"] == Service.GPS | Service.GLONASS | Service.GALILEO | Service.COMPASS


def test_f9_style_is_nmea410() -> None:
    (_, data), *_ = nmea_stream(CircleTruth(), 1.0, SimReceiverConfig(style="ublox_f9"))
    rmc = next(ln for ln in data.decode().split("\r\n") if ln.startswith("$GNRMC"))
    msg = pynmea2.parse(rmc, check=True)
    assert len(msg.data) == 13 and msg.data[-1] == "V"  # NMEA 4.10 navigational status


def test_sirf_prints_positions_without_fix() -> None:
    stream = nmea_stream(CircleTruth(), 4.0, SimReceiverConfig(style="sirf",
                                                               no_fix_periods=((2.0, 4.0),)))
    gga = next(ln for ln in stream[3][1].decode().split("\r\n") if "GGA" in ln)
    assert ",0,00," in gga and ",N," in gga  # quality 0 with a position
    fixes, _ = decode_stream(stream)
    assert [f.status for f in fixes] == [FixStatus.FIX] * 2 + [FixStatus.NO_FIX] * 2


def test_outages_are_silent_and_ubx_is_tolerated() -> None:
    cfg = SimReceiverConfig(outages=((1.0, 3.0),), inject_ubx=True)
    stream = nmea_stream(CircleTruth(), 5.0, cfg)
    assert [len(d) == 0 for _, d in stream] == [False, True, True, False, False]
    fixes, dec = decode_stream(stream)
    assert len(fixes) == 3 and all(f.has_fix for f in fixes)
    # Issue 13 changed this expectation: a valid UBX frame is now framed and counted (and
    # skipped as an unused class), no longer garbage.
    c = dec.counters
    assert c.garbage_bytes == 0 and c.rejected == 0 and c.ubx_frames == 3 and c.ubx_unused == 3


def test_pty_unplug_replug_through_the_serial_reader(tmp_path: Path) -> None:
    link = tmp_path / "ttyGPS"
    # 10 Hz needs a fast line: the receiver writes at its baud rate, sentence by sentence.
    rx = SimReceiver(CircleTruth(), SimReceiverConfig(rate_hz=10.0, seed=1, baud=115200))
    src: SerialSource | None = None
    try:
        port = rx.open_pty(link)
        assert port == str(link) and link.is_symlink()
        rx.start()
        src = SerialSource(port, 115200, backoff_min_s=0.05, backoff_max_s=0.2)
        src.start()
        dec = GpsStreamDecoder()
        fixes: list[GpsFix] = []

        def pump(until: float) -> None:
            while time.monotonic() < until:
                assert src is not None
                for t, data in src.drain():
                    fixes.extend(dec.feed(data, t))
                fixes.extend(dec.poll(time.monotonic_ns()))
                time.sleep(0.01)

        pump(time.monotonic() + 1.0)
        n1 = len(fixes)
        assert n1 >= 5 and src.status().connected
        rx.unplug()
        assert not link.exists()
        pump(time.monotonic() + 0.6)
        st = src.status()
        assert not st.connected and st.disconnects == 1 and st.last_error
        n2 = len(fixes)
        rx.replug()
        deadline = time.monotonic() + 5.0
        while len(fixes) < n2 + 5 and time.monotonic() < deadline:
            pump(time.monotonic() + 0.1)
        assert len(fixes) >= n2 + 5
        assert src.status().connects == 2
        assert all(f.has_fix for f in fixes)
        assert dec.counters.rejected == 0
        events = src.take_events()
        assert any("lost" in e for e in events) and sum("open at" in e for e in events) == 2
    finally:
        if src is not None:
            src.stop()
        rx.close()
    assert not rx.plugged


def test_receiver_follows_an_ins_sim_trajectory_and_its_origin() -> None:
    from ins_sim.trajectory import make_trajectory

    traj = make_trajectory("drive", rest_s=5.0, origin_llh=(46.5, 7.25, 800.0))
    cfg = SimReceiverConfig(style="ublox_f9", seed=11, horizontal_sigma_m=1.0,
                            vertical_sigma_m=2.0)
    fixes, dec = decode_stream(nmea_stream(traj, 60.0, cfg))
    assert len(fixes) == 60 and dec.counters.rejected == 0
    truth = traj.sample(np.arange(60.0))
    enu = np.stack([geodetic_to_enu(f.lat_deg, f.lon_deg, f.alt_m, traj.origin_llh)
                    for f in fixes])
    err_h = np.hypot(*(enu[:, :2] - truth.pos_n_m[:, :2]).T)
    assert float(np.max(err_h)) < 5 * 1.0 * math.sqrt(2)
    assert float(np.max(np.abs(enu[:, 2] - truth.pos_n_m[:, 2]))) < 5 * 2.0
    moved = float(np.max(np.hypot(truth.pos_n_m[:, 0], truth.pos_n_m[:, 1])))
    assert moved > 50.0  # the drive really goes somewhere: errors are not trivially small
    vel = np.array([f.vel_enu_m_s for f in fixes])
    assert float(np.max(np.abs(vel[:, :2] - truth.vel_n_m_s[:, :2]))) < 0.4


def test_serial_source_reports_a_path_that_is_not_a_serial_port(tmp_path: Path) -> None:
    not_a_tty = tmp_path / "plain_file"
    not_a_tty.write_bytes(b"$GPGGA\r\n")
    for port in (str(not_a_tty), str(tmp_path / "missing")):
        src = SerialSource(port, 9600, backoff_min_s=0.05, backoff_max_s=0.1)
        try:
            src.start()
            deadline = time.monotonic() + 3.0
            while src.status().failed_opens < 3 and time.monotonic() < deadline:
                time.sleep(0.02)
            st = src.status()
            assert not st.connected and st.failed_opens >= 3  # keeps retrying with backoff
            events = src.take_events()
            assert len(events) == 1  # one report, not one per retry
            assert port in events[0] and "\n" not in events[0]
        finally:
            src.stop()


def test_start_time_aligns_simulated_time(tmp_path: Path) -> None:
    from ins_gps_bridge.sim_receiver import start_sim_receiver

    cfg = SimReceiverConfig(rate_hz=10.0, baud=115200)
    rx, port = start_sim_receiver(CircleTruth(), tmp_path / "tty", cfg,
                                  t0_monotonic=time.monotonic() - 3.0)
    src = SerialSource(port, 9600, backoff_min_s=0.05, backoff_max_s=0.1)
    try:
        src.start()
        dec = GpsStreamDecoder()
        fixes: list[GpsFix] = []
        deadline = time.monotonic() + 5.0
        while len(fixes) < 3 and time.monotonic() < deadline:
            for t, data in src.drain():
                fixes += dec.feed(data, t)
            time.sleep(0.02)
        assert len(fixes) >= 3
        first_t = (fixes[0].utc_t_ns or 0) / S - cfg.start_utc.timestamp()
        assert first_t >= 3.0  # epochs before "now" were skipped, not written late
    finally:
        src.stop()
        rx.close()
