"""Field cases the mutation run of ``ins_gps_bridge.nmea_fields`` found untested
(docs/mutation.md): an empty position is 'no position' (not a placeholder, not an error), a
coordinate without its hemisphere is an error (never a position of unknown sign), and the
system ID of the tolerated GSA variants."""

from __future__ import annotations

import pytest

from ins_gps_bridge.nmea_fields import FieldError, parse_fields


def _fields(body: str) -> list[str]:
    return body.split(",")[1:]  # without the talker + sentence type


def test_an_empty_position_is_no_position_not_a_placeholder() -> None:
    gga = parse_fields("GGA", _fields("GPGGA,123519.00,,,,,0,00,,,M,,M,,"))
    assert gga.lat_deg is None and gga.lon_deg is None  # type: ignore[union-attr]
    assert gga.placeholder is False  # type: ignore[union-attr]


@pytest.mark.parametrize("ll", ["4807.038,,01131.000,E", "4807.038,N,01131.000,",
                                ",N,01131.000,E", "4807.038,N,,E"])
def test_a_coordinate_without_its_hemisphere_or_value_is_an_error(ll: str) -> None:
    with pytest.raises(FieldError, match="incomplete or has a wrong hemisphere"):
        parse_fields("GGA", _fields(f"GPGGA,123519.00,{ll},1,08,0.9,545.4,M,46.9,M,,"))


@pytest.mark.parametrize(("body", "system_id"), [
    ("GNGSA,A,3,02,05,,,,,,,,,,,1.7,0.9,1.4,1,X", 1),  # a field of its own after the ID
    ("GNGSA,A,3,02,05,,,,,,,,,,,1.7,0.9,1.4,4,X", 4),
    ("GPGSA,A,3,02,05,12,15,20,25,29,31,33,35,37,39,41,43,1.7,0.9,1.4", None),  # 14 slots
    ("GNGSA,A,3,02,05,12,15,20,25,29,31,33,35,37,39,41,43,1.7,0.9,1.4,3", 3),
])
def test_gsa_variants_keep_their_system_id(body: str, system_id: int | None) -> None:
    gsa = parse_fields("GSA", _fields(body))
    assert gsa.variant is True  # type: ignore[union-attr]
    assert (gsa.pdop, gsa.hdop, gsa.vdop) == (1.7, 0.9, 1.4)  # type: ignore[union-attr]
    assert gsa.system_id == system_id  # type: ignore[union-attr]


@pytest.mark.parametrize(("body", "variant", "system_id"), [
    ("GNGSA,A,3,02,05,,,,,,,,,,,1.7,0.9,1.4,", False, None),  # an empty system ID: standard
    ("GNGSA,A,3,02,05,,,,,,,,,,,1.7,0.9,1.4,2", False, 2),
    ("GNGSA,A,3,02,05,,,,,,,,,,,1.7,0.9,1.4,12", True, None),  # one hex digit, or not an ID
    ("GNGSA,A,3,02,05,,,,,,,,,,,1.7,0.9,1.4,AB", True, None),
])
def test_gsa_system_id_is_one_hex_digit(body: str, variant: bool, system_id: int | None) -> None:
    gsa = parse_fields("GSA", _fields(body))
    assert (gsa.variant, gsa.system_id) == (variant, system_id)  # type: ignore[union-attr]
    assert (gsa.pdop, gsa.hdop, gsa.vdop) == (1.7, 0.9, 1.4)  # type: ignore[union-attr]


@pytest.mark.parametrize("ll", ["807.038,N,01131.000,E", "4807.038,N,1131.000,E",
                                "48.038,N,01131.000,E"])
def test_a_coordinate_with_too_few_degree_digits_is_an_error(ll: str) -> None:
    with pytest.raises(FieldError, match=r"is not \(d\)ddmm.mmmm"):
        parse_fields("GGA", _fields(f"GPGGA,123519.00,{ll},1,08,0.9,545.4,M,46.9,M,,"))


@pytest.mark.parametrize(("yy", "year"), [("79", 2079), ("80", 1980), ("99", 1999), ("00", 2000)])
def test_rmc_two_digit_years_pivot_at_80(yy: str, year: int) -> None:
    rmc = parse_fields("RMC", _fields(f"GPRMC,123519.00,A,4807.038,N,01131.000,E,001.0,084.4,"
                                      f"2303{yy},003.1,W,A"))
    assert rmc.date == (year, 3, 23)  # type: ignore[union-attr]
    # one knot is 1852 m per hour (the definition, not the module's constant)
    assert rmc.speed_m_s == pytest.approx(1852.0 / 3600.0, rel=1e-15)  # type: ignore[union-attr]


def test_gga_without_a_quality_field_is_no_fix() -> None:
    gga = parse_fields("GGA", _fields("GPGGA,123519.00,,,,,,08,0.9,,M,,M,,"))
    assert gga.quality == 0  # type: ignore[union-attr]


def test_gns_fields_in_place() -> None:
    gns = parse_fields("GNS", _fields("GNGNS,123519.00,4807.038,N,01131.000,E,AA,08,1.3,545.4,"
                                      "46.9,,,V"))
    assert (gns.num_sats, gns.hdop, gns.alt_msl_m, gns.geoid_sep_m) == (  # type: ignore[union-attr]
        8, 1.3, 545.4, 46.9)
