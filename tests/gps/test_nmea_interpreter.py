"""Unit tests of the NMEA interpretation (ins_gps_bridge.nmea): sentences, talkers, versions,
fix status, altitude, covariance, velocity, receiver time, epochs."""

from __future__ import annotations

import calendar
import math

import pytest

from ins_gps_bridge.nmea import (
    KNOT_M_S,
    CovarianceType,
    FixStatus,
    GpsFix,
    GpsStreamDecoder,
    InterpreterConfig,
    NmeaInterpreter,
    Service,
    WarningThrottle,
    with_checksum,
)

S = 1_000_000_000
T0 = 1_000 * S

GGA = "GPGGA,123519.00,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,"
RMC_23 = "GPRMC,123519.00,A,4807.038,N,01131.000,E,022.4,084.4,230394,003.1,W,A"
LAT = 48 + 7.038 / 60
LON = 11 + 31.0 / 60


def decode(bodies: list[str], cfg: InterpreterConfig | None = None,
           gap_ms: int = 10) -> tuple[list[GpsFix], GpsStreamDecoder]:
    """Feed sentences (bodies without $/checksum, or full lines starting with '$') ``gap_ms``
    apart, then flush."""
    dec = GpsStreamDecoder(cfg)
    out: list[GpsFix] = []
    for i, b in enumerate(bodies):
        line = b if b.startswith("$") else with_checksum(b)
        out += dec.feed((line + "\r\n").encode(), T0 + i * gap_ms * 1_000_000)
    out += dec.flush()
    return out, dec


def one(bodies: list[str], cfg: InterpreterConfig | None = None) -> GpsFix:
    fixes, _ = decode(bodies, cfg)
    assert len(fixes) == 1, fixes
    return fixes[0]


def posix_ns(y: int, mo: int, d: int, hh: int, mm: int, ss: int, frac_ns: int = 0) -> int:
    return calendar.timegm((y, mo, d, hh, mm, ss)) * S + frac_ns


# -- GGA ----------------------------------------------------------------------------------------


def test_gga_fix_position_altitude_ellipsoidal_and_hdop_covariance() -> None:
    f = one([GGA], InterpreterConfig(uere_m=4.0, vdop_fallback_factor=2.0))
    assert f.status == FixStatus.FIX
    assert f.lat_deg == pytest.approx(LAT, abs=1e-12)
    assert f.lon_deg == pytest.approx(LON, abs=1e-12)
    assert f.alt_m == pytest.approx(545.4 + 46.9)  # MSL + geoid separation
    assert f.cov_type == CovarianceType.APPROXIMATED
    h_var = (0.9 * 4.0) ** 2
    assert f.position_cov_enu_m2 == pytest.approx(
        (h_var, 0, 0, 0, h_var, 0, 0, 0, (2.0 * 0.9 * 4.0) ** 2))
    assert f.num_sats == 8 and f.quality == 1
    assert f.service == Service.GPS
    assert f.rx_t_ns == T0


@pytest.mark.parametrize(("quality", "status"), [
    (0, FixStatus.NO_FIX), (1, FixStatus.FIX), (2, FixStatus.SBAS_FIX), (3, FixStatus.FIX),
    (4, FixStatus.GBAS_FIX), (5, FixStatus.GBAS_FIX), (6, FixStatus.NO_FIX),
    (7, FixStatus.NO_FIX), (8, FixStatus.NO_FIX), (9, FixStatus.NO_FIX)])
def test_gga_quality_to_status(quality: int, status: FixStatus) -> None:
    f = one([GGA.replace(",E,1,08,", f",E,{quality},08,")])
    assert f.status == status
    if status == FixStatus.NO_FIX:
        # Never 0, 0: a receiver with quality 0 or dead reckoning gives NaN.
        assert math.isnan(f.lat_deg) and math.isnan(f.lon_deg) and math.isnan(f.alt_m)
        assert f.cov_type == CovarianceType.UNKNOWN
        assert f.vel_enu_m_s is None
    else:
        assert f.lat_deg == pytest.approx(LAT)


def test_no_fix_empty_fields_gives_nan_not_zero() -> None:
    f = one(["GPGGA,,,,,,0,00,99.99,,,,,,", "GPRMC,,V,,,,,,,,,,N"])
    assert f.status == FixStatus.NO_FIX
    assert math.isnan(f.lat_deg) and math.isnan(f.lon_deg) and math.isnan(f.alt_m)
    assert f.utc_t_ns is None


def test_sirf_position_without_fix_is_no_fix() -> None:
    # Old SiRF receivers keep printing the last position with quality 0 and RMC status V.
    f = one(["GPGGA,123519.000,4807.0380,N,01131.0000,E,0,00,,545.4,M,46.9,M,,0000",
             "GPRMC,123519.000,V,4807.0380,N,01131.0000,E,0.00,0.00,230394,,"])
    assert f.status == FixStatus.NO_FIX
    assert math.isnan(f.lat_deg)


def test_missing_geoid_separation_comes_from_the_geoid_model() -> None:
    # Issue 13 changed this expectation: N = 0 (MSL taken as ellipsoidal) became the model's N.
    from ins_gps_bridge.geoid import load_geoid

    f, dec = decode(["GPGGA,123519.00,4807.038,N,01131.000,E,1,08,0.9,545.4,M,,M,,"])
    n = load_geoid("egm2008").separation_m(LAT, LON)
    assert f[0].alt_m == pytest.approx(545.4 + n, abs=1e-9)
    assert 44.0 < n < 48.0  # near Munich: EGM96 gives 45.5 m (egm96 docs), EGM2008 within 1 m
    assert f[0].geoid_source == "egm2008"
    assert dec.counters.no_geoid_separation == 1 and dec.counters.geoid_from_model == 1
    f, dec = decode(["GPGGA,123519.00,4807.038,N,01131.000,E,1,08,0.9,545.4,M,,M,,"],
                    InterpreterConfig(geoid_model="none"))
    assert f[0].alt_m == pytest.approx(545.4) and f[0].geoid_source == "none"
    assert dec.counters.no_geoid_separation == 1 and dec.counters.geoid_from_model == 0


def test_gst_gives_diagonal_known_enu_covariance() -> None:
    f = one([GGA, "GPGST,123519.00,1.2,0.8,0.6,45.0,0.7,0.5,1.5"])
    assert f.cov_type == CovarianceType.DIAGONAL_KNOWN
    # ENU: x east = longitude sigma (0.5), y north = latitude sigma (0.7), z up = altitude.
    assert f.position_cov_enu_m2 == pytest.approx((0.25, 0, 0, 0, 0.49, 0, 0, 0, 2.25))


def test_gst_with_empty_sigmas_falls_back_to_hdop_and_gsa_vdop() -> None:
    f = one([GGA, "GPGSA,A,3,01,02,03,04,,,,,,,,,1.8,0.9,1.5", "GPGST,123519.00,,,,,,,"],
            InterpreterConfig(uere_m=3.0))
    assert f.cov_type == CovarianceType.APPROXIMATED
    assert f.position_cov_enu_m2[0] == pytest.approx((0.9 * 3.0) ** 2)
    assert f.position_cov_enu_m2[8] == pytest.approx((1.5 * 3.0) ** 2)
    assert f.vdop == pytest.approx(1.5)


def test_no_dop_at_all_gives_unknown_covariance() -> None:
    f = one(["GPGGA,123519.00,4807.038,N,01131.000,E,1,08,,545.4,M,46.9,M,,"])
    assert f.has_fix and f.cov_type == CovarianceType.UNKNOWN
    assert f.position_cov_enu_m2 == (0.0,) * 9


# -- RMC / VTG ----------------------------------------------------------------------------------


def test_rmc_nmea23_velocity_enu_and_date() -> None:
    f = one([RMC_23])
    assert f.status == FixStatus.FIX  # RMC alone: mode A
    assert math.isnan(f.alt_m)
    s = 22.4 * KNOT_M_S
    chi = math.radians(84.4)
    assert f.vel_enu_m_s == pytest.approx((s * math.sin(chi), s * math.cos(chi), 0.0))
    assert f.utc_t_ns == posix_ns(1994, 3, 23, 12, 35, 19)


def test_rmc_nmea22_without_mode_field() -> None:
    f = one(["GPRMC,123519,A,4807.038,N,01131.000,E,022.4,084.4,230394,003.1,W"])
    assert f.status == FixStatus.FIX and f.lat_deg == pytest.approx(LAT)


def test_ublox_nmea410_rmc_is_valid() -> None:
    # u-blox NMEA 4.10: mode indicator + navigational status 'V'; pynmea2's is_valid says False.
    f = one(["GNRMC,123519.00,A,4807.03800,N,01131.00000,E,0.013,,230394,,,A,V"])
    assert f.status == FixStatus.FIX
    assert f.lat_deg == pytest.approx(LAT)
    assert f.vel_enu_m_s == (0.0, 0.0, 0.0)  # course empty, slow: standing still


@pytest.mark.parametrize(("mode", "status"), [
    ("A", FixStatus.FIX), ("D", FixStatus.SBAS_FIX), ("R", FixStatus.GBAS_FIX),
    ("F", FixStatus.GBAS_FIX), ("E", FixStatus.NO_FIX), ("N", FixStatus.NO_FIX)])
def test_rmc_mode_indicator(mode: str, status: FixStatus) -> None:
    f = one([f"GNRMC,123519.00,A,4807.038,N,01131.000,E,1.0,90.0,230394,,,{mode},V"])
    assert f.status == status


def test_rmc_status_void_is_no_fix() -> None:
    f = one([RMC_23.replace(",A,4807", ",V,4807")])
    assert f.status == FixStatus.NO_FIX and math.isnan(f.lat_deg)


def test_fast_without_course_gives_no_velocity() -> None:
    f = one(["GPRMC,123519.00,A,4807.038,N,01131.000,E,10.0,,230394,,,A"])
    assert f.has_fix and f.vel_enu_m_s is None


def test_vtg_velocity_when_no_rmc_and_kmh_only() -> None:
    f = one([GGA, "GPVTG,180.0,T,,M,,N,36.0,K,A"])
    assert f.vel_enu_m_s == pytest.approx((0.0, -10.0, 0.0), abs=1e-9)
    f = one([GGA, "GPVTG,090.0,T,,M,2.0,N,3.704,K,A"])
    assert f.vel_enu_m_s == pytest.approx((2.0 * KNOT_M_S, 0.0, 0.0), abs=1e-9)


# -- Talkers, GSA, GNS ---------------------------------------------------------------------------


@pytest.mark.parametrize(("talker", "service"), [
    ("GP", Service.GPS), ("GL", Service.GLONASS), ("GA", Service.GALILEO),
    ("GB", Service.COMPASS), ("BD", Service.COMPASS), ("GN", Service.GPS)])
def test_every_talker(talker: str, service: Service) -> None:
    f = one([GGA.replace("GPGGA", f"{talker}GGA")])
    assert f.status == FixStatus.FIX and f.lat_deg == pytest.approx(LAT)
    assert f.service == service


def test_gn_service_from_nmea410_gsa_system_ids() -> None:
    f = one([GGA.replace("GPGGA", "GNGGA"),
             "GNGSA,A,3,02,05,,,,,,,,,,,1.7,0.9,1.4,1",
             "GNGSA,A,3,65,72,,,,,,,,,,,1.7,0.9,1.4,2",
             "GNGSA,A,3,07,27,,,,,,,,,,,1.7,0.9,1.4,3",
             "GNGSA,A,3,19,22,,,,,,,,,,,1.7,0.9,1.4,4"])
    assert f.service == Service.GPS | Service.GLONASS | Service.GALILEO | Service.COMPASS
    assert f.vdop == pytest.approx(1.4)


def test_gn_service_from_gsv_talkers() -> None:
    f = one([GGA.replace("GPGGA", "GNGGA"), "GPGSV,1,1,01,02,61,048,44",
             "GLGSV,1,1,01,65,42,085,39"])
    assert f.service == Service.GPS | Service.GLONASS


def test_gns_sentence() -> None:
    f = one(["GNGNS,123519.00,4807.038,N,01131.000,E,AANN,08,0.9,545.4,46.9,,,V"])
    assert f.status == FixStatus.FIX
    assert f.alt_m == pytest.approx(592.3)


# -- Time ---------------------------------------------------------------------------------------


def test_zda_date_and_fractional_seconds() -> None:
    f = one(["GPGGA,235958.25,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,",
             "GPZDA,235958.25,31,12,2026,00,00"])
    assert f.utc_t_ns == posix_ns(2026, 12, 31, 23, 59, 58, 250_000_000)
    assert f.utc_time_of_day_s == pytest.approx(86398.25)


def test_date_carries_over_and_rolls_at_midnight_without_computer_clock() -> None:
    fixes, _dec = decode([
        "GPRMC,235959.50,A,4807.038,N,01131.000,E,0.0,,311226,,,A",
        "GPGGA,000000.50,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,",  # no date here
        "GPGGA,000001.50,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,"])
    assert [f.utc_t_ns for f in fixes] == [
        posix_ns(2026, 12, 31, 23, 59, 59, 500_000_000),
        posix_ns(2027, 1, 1, 0, 0, 0, 500_000_000),
        posix_ns(2027, 1, 1, 0, 0, 1, 500_000_000)]


def test_without_any_date_there_is_no_time_reference() -> None:
    fixes, dec = decode([GGA])
    assert fixes[0].utc_t_ns is None and fixes[0].utc_time_of_day_s == pytest.approx(45319.0)
    assert dec.counters.no_date == 1


def test_leap_second_23_59_60() -> None:
    fixes, dec = decode([
        "GPRMC,235959.00,A,4807.038,N,01131.000,E,0.0,,311216,,,A",
        "GPRMC,235960.00,A,4807.038,N,01131.000,E,0.0,,311216,,,A",
        "GPRMC,235960.50,A,4807.038,N,01131.000,E,0.0,,311216,,,A",
        "GPRMC,000000.00,A,4807.038,N,01131.000,E,0.0,,010117,,,A"])
    assert [f.status for f in fixes] == [FixStatus.FIX] * 4
    t = [f.utc_t_ns for f in fixes]
    assert t[0] == posix_ns(2016, 12, 31, 23, 59, 59)
    # Inside the leap second: held at the last nanosecond of the day, never backwards.
    assert t[1] == t[2] == posix_ns(2017, 1, 1, 0, 0, 0) - 1
    assert t[3] == posix_ns(2017, 1, 1, 0, 0, 0)
    assert [f.leap_second for f in fixes] == [False, True, True, False]
    assert dec.counters.leap_seconds == 2


def test_sixty_seconds_outside_a_leap_second_is_a_field_error() -> None:
    fixes, dec = decode(["GPGGA,123560.00,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,"])
    assert fixes == [] and dec.counters.field_errors == 1


# -- Epochs -------------------------------------------------------------------------------------


def test_one_fix_per_epoch_combining_sentences() -> None:
    ep1 = ["GNRMC,123519.00,A,4807.038,N,01131.000,E,1.0,90.0,230394,,,A,V",
           "GNVTG,090.0,T,,M,1.0,N,1.852,K,A", GGA.replace("GPGGA", "GNGGA"),
           "GNGSA,A,3,01,02,03,,,,,,,,,,1.5,0.9,1.2,1", "GPGSV,1,1,01,02,61,048,44",
           "GNGST,123519.00,1.2,0.8,0.6,45.0,0.7,0.6,1.5", "GNZDA,123519.00,23,03,1994,00,00"]
    ep2 = [b.replace("123519", "123520") for b in ep1]
    fixes, dec = decode(ep1 + ep2)
    assert len(fixes) == 2
    f = fixes[0]
    assert set(f.sentence_types) == {"RMC", "VTG", "GGA", "GSA", "GST", "ZDA"}
    assert f.alt_m == pytest.approx(592.3) and f.cov_type == CovarianceType.DIAGONAL_KNOWN
    assert f.vel_enu_m_s is not None and f.vel_enu_m_s[0] == pytest.approx(KNOT_M_S)
    assert fixes[1].utc_t_ns == f.utc_t_ns + S  # type: ignore[operator]
    assert dec.counters.epochs == 2 and dec.counters.fixes == 2


def test_epoch_ends_on_quiet_line_via_poll() -> None:
    it = NmeaInterpreter(InterpreterConfig(epoch_gap_s=0.2))
    assert it.feed_line(with_checksum(GGA), T0) == []
    assert it.poll(T0 + 100_000_000) == []
    fixes = it.poll(T0 + 300_000_000)
    assert len(fixes) == 1 and fixes[0].has_fix
    assert it.poll(T0 + 900_000_000) == []


def test_repeated_sentence_without_time_starts_a_new_epoch() -> None:
    # A receiver with no fix and no time: each GGA is its own epoch.
    fixes, _ = decode(["GPGGA,,,,,,0,00,99.99,,,,,,"] * 3)
    assert len(fixes) == 3 and all(not f.has_fix for f in fixes)


def test_epoch_without_a_position_sentence_gives_nothing() -> None:
    fixes, dec = decode(["GPTXT,01,01,02,ANTSTATUS=OK", "GPVTG,,,,,,,,,N",
                         "GPGSA,A,1,,,,,,,,,,,,,99.99,99.99,99.99"])
    assert fixes == [] and dec.counters.epochs == 0


# -- Bad input is counted ------------------------------------------------------------------------


def test_bad_sentences_are_counted_and_the_good_ones_kept() -> None:
    good = with_checksum(GGA)
    bad_cs = good[:-2] + ("00" if good[-2:] != "00" else "11")
    fixes, dec = decode([
        bad_cs,
        good[:-3],  # no checksum
        with_checksum("GPXYZ,1,2,3"),  # unknown type
        with_checksum("GPGGA,123519.00,48x7.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,"),
        with_checksum("GPGGA,123519.00,4807.038,Q,01131.000,E,1,08,0.9,545.4,M,46.9,M,,"),
        with_checksum("GPRMC,123519.00,A,4807.038,N,01131.000,E,1.0,90.0,310294,,,A"),  # 31 Feb
        "$PUBX,00,081350.00,4717.113210,N*5F",  # proprietary, wrong checksum
        good,
    ])
    c = dec.counters
    assert c.checksum_errors == 3
    assert c.unknown_types == 1
    assert c.field_errors == 3
    assert len(fixes) == 1 and fixes[0].lat_deg == pytest.approx(LAT)
    kinds = {p.kind for p in dec.take_problems()}
    assert {"checksum_errors", "unknown_types", "field_errors"} <= kinds


def test_warning_throttle_limits_per_kind() -> None:
    from ins_gps_bridge.nmea import Problem

    th = WarningThrottle(10.0)
    p = [Problem("checksum_errors", "x")] * 3 + [Problem("truncated", "y")]
    assert len(th.filter(p, 0)) == 2
    assert th.filter(p[:1], 5 * S) == []
    lines = th.filter(p[:1], 11 * S)
    assert len(lines) == 1 and "+3 more" in lines[0]


# -- Receiver variants (issue 13) ----------------------------------------------------------------


@pytest.mark.parametrize("gsa", [
    "GNGSA,A,3,02,05,,,,,,,,,,,1.7,0.9,1.4,1,X",  # a field of its own after the system ID
    "GNGSA,A,3,02,05,,,,,,,,,,,1.7,0.9,1.4,X",  # a system ID that is not one
    "GPGSA,A,3,02,05,12,15,20,25,29,31,33,35,37,39,41,43,1.7,0.9,1.4",  # 14 satellite slots
    "GNGSA,A,3,02,05,12,15,20,25,29,31,33,35,37,39,41,43,1.7,0.9,1.4,1",
])
def test_gsa_variants_keep_their_dops(gsa: str) -> None:
    fixes, dec = decode([GGA, gsa], InterpreterConfig(uere_m=2.0))
    assert len(fixes) == 1 and fixes[0].vdop == pytest.approx(1.4)
    assert fixes[0].position_cov_enu_m2[8] == pytest.approx((1.4 * 2.0) ** 2)
    assert dec.counters.field_errors == 0 and dec.counters.gsa_variants == 1


def test_cold_start_placeholder_latitude_gives_a_no_fix_message() -> None:
    fixes, dec = decode(["GPGGA,000012.00,8960.0000,N,00000.0000,E,0,00,99.9,0.0,M,0.0,M,,",
                         "GPRMC,000012.00,V,8960.0000,N,00000.0000,E,,,220899,,,N"])
    assert len(fixes) == 1
    f = fixes[0]
    assert f.status == FixStatus.NO_FIX and math.isnan(f.lat_deg) and math.isnan(f.alt_m)
    assert dec.counters.field_errors == 0 and dec.counters.placeholder_positions == 1
    # The same placeholder with a fix claimed is an error, as before.
    _, dec = decode(["GPGGA,000012.00,8960.0000,N,00000.0000,E,1,05,1.0,0.0,M,0.0,M,,"])
    assert dec.counters.field_errors == 1


def test_time_of_an_invalid_rmc_is_not_valid_and_its_date_is_not_carried() -> None:
    fixes, dec = decode([
        "GPRMC,120000.00,V,,,,,,,220899,,,N",  # cold start: battery clock in 1999
        "GPGGA,120001.00,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,",  # fix, no date
        "GPRMC,120002.00,A,4807.038,N,01131.000,E,0.0,,150626,,,A",
        "GPGGA,120003.00,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,"])
    assert [f.time_valid for f in fixes] == [False, False, True, True]
    assert fixes[0].utc_t_ns == posix_ns(1999, 8, 22, 12, 0, 0)
    assert fixes[1].utc_t_ns is None  # 1999 was not carried over
    assert fixes[3].utc_t_ns == posix_ns(2026, 6, 15, 12, 0, 3)
    assert dec.counters.time_not_valid == 1 and dec.counters.no_date == 1


def test_repeated_type_of_another_talker_does_not_split_the_epoch() -> None:
    fixes, _ = decode([GGA, GGA.replace("GPGGA", "GLGGA").replace(",08,", ",05,"),
                       RMC_23, RMC_23.replace("GPRMC", "GLRMC")])
    assert len(fixes) == 1 and fixes[0].num_sats == 13
    assert fixes[0].service == Service.GPS | Service.GLONASS


def test_a_stall_inside_an_epoch_does_not_split_it() -> None:
    """Sentences 10 ms apart, then 200 ms of silence inside the epoch (the 0.25 s gap holds),
    then the rest: one fix with everything."""
    dec = GpsStreamDecoder()
    out: list[GpsFix] = []
    t = T0
    for b in [RMC_23, GGA, "GPGSV,1,1,01,02,61,048,44",
              "GPGST,123519.00,1.2,0.8,0.6,45.0,0.7,0.5,1.5"]:
        out += dec.poll(t)
        out += dec.feed((with_checksum(b) + "\r\n").encode(), t)
        t += 10_000_000 if "GSV" not in b else 200_000_000
        out += dec.poll(t - 1)
    out += dec.poll(t + 400_000_000)
    assert len(out) == 1 and out[0].cov_type == CovarianceType.DIAGONAL_KNOWN
    assert out[0].vel_enu_m_s is not None


def test_sentences_of_a_published_epoch_are_counted_not_published_again() -> None:
    it = NmeaInterpreter(InterpreterConfig(epoch_gap_s=0.1))
    assert it.feed_line(with_checksum(GGA), T0) == []
    assert len(it.poll(T0 + 200_000_000)) == 1  # closed by quiet
    assert it.feed_line(with_checksum(RMC_23), T0 + 300_000_000) == []  # same time: late
    assert it.flush() == [] and it.counters.late_sentences == 1


def test_a_clock_standing_still_without_fix_still_gives_a_message_per_epoch() -> None:
    """Same time in every epoch (a receiver whose clock stands still), 1 s apart: each epoch
    repeats the sentences of the last, so each is a new epoch with its NO_FIX message."""
    dec = GpsStreamDecoder()
    out: list[GpsFix] = []
    for k in range(4):
        for i, b in enumerate(["GPRMC,000000.00,V,,,,,,,,,,N", "GPGGA,000000.00,,,,,0,00,,,,,,,",
                               "GPGSV,1,1,00"]):
            t = T0 + k * S + i * 10_000_000
            out += dec.poll(t)
            out += dec.feed((with_checksum(b) + "\r\n").encode(), t)
    out += dec.poll(T0 + 5 * S)
    assert len(out) == 4 and all(f.status == FixStatus.NO_FIX for f in out)
    assert dec.counters.late_sentences == 0


# -- Found by the mutation run of ins_gps_bridge.nmea (docs/mutation.md) -------------------------


def test_a_split_epoch_widens_the_quiet_gap_past_its_pause() -> None:
    """An epoch closed too early by quiet (its RMC came 300 ms after its GGA): the pause that
    split it counts, so the next epoch is not closed by quiet until 1.5 x 300 ms have passed
    — and then it is."""
    it = NmeaInterpreter(InterpreterConfig(epoch_gap_s=0.1))
    assert it.feed_line(with_checksum(GGA), T0) == []
    assert len(it.poll(T0 + 200_000_000)) == 1  # closed by the 0.1 s gap: too early
    assert it.feed_line(with_checksum(RMC_23), T0 + 300_000_000) == []  # the rest, late
    t1 = T0 + S
    assert it.feed_line(with_checksum(GGA.replace("123519", "123520")), t1) == []
    assert it.counters.late_sentences == 1
    assert it.poll(t1 + 400_000_000) == []  # 0.1 s gap no more: 1.5 x 300 ms
    fixes = it.poll(t1 + 500_000_000)
    assert len(fixes) == 1 and fixes[0].utc_time_of_day_s == pytest.approx(45320.0)


def test_a_qzss_talker_counts_as_gps_next_to_another_system() -> None:
    f = one([GGA.replace("GPGGA", "GAGGA"), "QZGSV,1,1,01,193,61,048,44"])
    assert f.service == Service.GALILEO | Service.GPS


def test_proprietary_sentences_are_told_apart_by_their_message_id() -> None:
    """A u-blox epoch RMC, PUBX,00, GGA, PUBX,04: the learned last sentence is PUBX,04, not
    any PUBX (which would end the epoch at PUBX,00 and lose its GGA as late)."""
    dec = GpsStreamDecoder()
    out: list[tuple[int, int, GpsFix]] = []
    for k in range(5):
        hms = f"1235{19 + k}.00"
        epoch = [f"GPRMC,{hms},A,4807.038,N,01131.000,E,022.4,084.4,230394,003.1,W,A",
                 f"PUBX,00,{hms},4807.038000,N,01131.000000,E,545.4,G3,2.1,2.0,0.007,77.52,"
                 "0.007,,0.92,1.19,0.77,9,0,0",
                 f"GPGGA,{hms},4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,",
                 f"PUBX,04,{hms},230394,045319.00,1196,15D,1930035,-2660.664,43"]
        for i, b in enumerate(epoch):
            t = T0 + k * S + i * 10_000_000
            out += [(k, i, f) for f in dec.feed((with_checksum(b) + "\r\n").encode(), t)]
    out += [(5, 0, f) for f in dec.flush()]
    assert len(out) == 5 and dec.counters.late_sentences == 0
    assert all(set(f.sentence_types) == {"RMC", "GGA"} and f.num_sats == 8 for *_, f in out)
    # once learned (two epochs ending alike), each fix is out at its epoch's PUBX,04
    assert [(k, i) for k, i, _ in out[2:]] == [(2, 3), (3, 3), (4, 3)]
    assert dec.interpreter.clock.learned()["epoch_last_sentence"] == "PUBX,04"


def test_known_sentences_not_used_are_counted_as_ignored() -> None:
    _, dec = decode([GGA, "GPGSV,1,1,01,02,61,048,44", "GPTXT,01,01,02,ANTSTATUS=OK", RMC_23])
    c = dec.counters
    assert (c.sentences, c.sentences_ok, c.ignored) == (4, 4, 2)
