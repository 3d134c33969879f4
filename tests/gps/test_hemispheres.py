"""All four hemispheres (N/S × E/W) through the GPS bridge (``GpsStreamDecoder``): the NMEA
path (GGA, GNS, RMC each alone; hand-written sentences, and the simulated receiver's streams
checked against pynmea2's own reading and the truth) and the UBX path (NAV-PVT from pyubx2,
and the simulated u-blox stream). A dropped S or W sign would put a fix on the other side of
the earth; nothing else in the GPS tests leaves the northern and eastern hemispheres."""

from __future__ import annotations

import math

import numpy as np
import pynmea2
import pytest

from ins_gps_bridge.fix import FixStatus, GpsFix
from ins_gps_bridge.nmea import GpsStreamDecoder, with_checksum
from ins_gps_bridge.sim_receiver import CircleTruth, SimReceiverConfig, nmea_stream, serial_stream
from ins_sim.geodesy import enu_to_geodetic

S = 1_000_000_000

# (lat, lon) with the NMEA fields they are written as: ddmm.mmmm,N|S,dddmm.mmmm,E|W
PLACES = {
    "N_E": (48.1173, 11.516666666666667, "4807.0380,N,01131.0000,E"),  # Munich
    "S_E": (-33.85675, 151.215, "3351.4050,S,15112.9000,E"),  # Sydney
    "N_W": (40.68925, -74.0445, "4041.3550,N,07402.6700,W"),  # New York
    "S_W": (-22.95195, -43.2105, "2257.1170,S,04312.6300,W"),  # Rio de Janeiro
}
SENTENCES = {
    "GGA": "GPGGA,123519.00,{ll},1,08,0.9,545.4,M,46.9,M,,",
    "GNS": "GNGNS,123519.00,{ll},AA,08,0.9,545.4,46.9,,,V",
    "RMC": "GPRMC,123519.00,A,{ll},022.4,084.4,230394,003.1,W,A",
}


def _decode(lines: list[bytes]) -> tuple[list[GpsFix], GpsStreamDecoder]:
    dec = GpsStreamDecoder()
    out: list[GpsFix] = []
    for i, data in enumerate(lines):
        out += dec.feed(data, 1000 * S + i * 10_000_000)
    return out + dec.flush(), dec


@pytest.mark.parametrize("kind", sorted(SENTENCES))
@pytest.mark.parametrize("place", sorted(PLACES))
def test_nmea_sentence_alone_keeps_the_hemisphere(place: str, kind: str) -> None:
    lat, lon, ll = PLACES[place]
    body = SENTENCES[kind].format(ll=ll)
    (f,), dec = _decode([(with_checksum(body) + "\r\n").encode()])
    assert dec.counters.rejected == 0
    assert f.status == FixStatus.FIX
    assert f.lat_deg == pytest.approx(lat, abs=1e-12)
    assert f.lon_deg == pytest.approx(lon, abs=1e-12)
    ref = pynmea2.parse(with_checksum(body))  # independent reading of the same fields
    assert (f.lat_deg, f.lon_deg) == pytest.approx((ref.latitude, ref.longitude), abs=1e-12)


def _origin(place: str) -> tuple[float, float, float]:
    lat, lon, _ = PLACES[place]
    return (lat, lon, 50.0)


TRUTH = CircleTruth(radius_m=40.0, speed_m_s=4.0, rest_s=1.0)


def _truth_llh(t_s: float, origin: tuple[float, float, float]) -> tuple[float, float]:
    pos, _vel = TRUTH(t_s)
    lat, lon, _h = enu_to_geodetic(np.asarray(pos, dtype=np.float64), origin)
    return float(lat), float(lon)


@pytest.mark.parametrize("place", sorted(PLACES))
def test_simulated_nmea_receiver_in_every_hemisphere(place: str) -> None:
    """The simulated receiver (u-blox M8 sentences) at an origin in each hemisphere: every fix
    is what pynmea2 reads from the same epoch, and within 5 m of the truth."""
    cfg = SimReceiverConfig(style="ublox_m8", origin_llh=_origin(place), horizontal_sigma_m=0.5)
    epochs = nmea_stream(TRUTH, 6.0, cfg)
    fixes, dec = _decode([data for _, data in epochs])
    assert dec.counters.rejected == 0 and len(fixes) == len(epochs) == 6
    for f, (t_s, data) in zip(fixes, epochs, strict=True):
        gga = next(m for m in (pynmea2.parse(ln) for ln in data.decode().split("\r\n") if ln)
                   if getattr(m, "sentence_type", "") == "GGA")
        assert (f.lat_deg, f.lon_deg) == pytest.approx((gga.latitude, gga.longitude), abs=1e-9)
        lat, lon = _truth_llh(t_s, cfg.origin_llh)
        assert math.copysign(1.0, f.lat_deg) == math.copysign(1.0, lat)
        assert math.copysign(1.0, f.lon_deg) == math.copysign(1.0, lon)
        north_m = (f.lat_deg - lat) * 111_000.0
        east_m = (f.lon_deg - lon) * 111_000.0 * math.cos(math.radians(lat))
        assert math.hypot(north_m, east_m) < 5.0


@pytest.mark.parametrize("place", sorted(PLACES))
def test_ubx_nav_pvt_in_every_hemisphere(place: str) -> None:
    from pyubx2 import GET, UBXMessage

    lat, lon, _ = PLACES[place]
    fields = {"iTOW": 1000, "year": 2026, "month": 6, "day": 15, "hour": 12,
              "validDate": 1, "validTime": 1, "fullyResolved": 1, "fixType": 3,
              "gnssFixOk": 1, "lat": lat, "lon": lon, "height": 500_000, "velN": 1000,
              "velE": -2000, "velD": 500}
    frame = UBXMessage("NAV", "NAV-PVT", GET, **fields).serialize()
    (f,), _ = _decode([frame])
    assert f.source == "ubx" and f.status == FixStatus.FIX
    assert f.lat_deg == pytest.approx(lat, abs=1e-7)  # NAV-PVT carries 1e-7 deg
    assert f.lon_deg == pytest.approx(lon, abs=1e-7)
    assert f.vel_enu_m_s == pytest.approx((-2.0, 1.0, -0.5))


@pytest.mark.parametrize("place", sorted(PLACES))
def test_simulated_ubx_receiver_in_every_hemisphere(place: str) -> None:
    """The simulated u-blox F9 sending NAV-PVT/NAV-COV beside NMEA, read as a serial line."""
    from ins_gps_bridge.sim_receiver import replay_serial

    cfg = SimReceiverConfig(style="ublox_f9", baud=115200, ubx_nav=True,
                            origin_llh=_origin(place), horizontal_sigma_m=0.5)
    dec = GpsStreamDecoder()
    fixes = [f for _, f in replay_serial(serial_stream(TRUTH, 6.0, cfg, []), dec)]
    assert len(fixes) == 6 and all(f.source == "ubx" for f in fixes)
    for k, f in enumerate(fixes):
        lat, lon = _truth_llh(float(k), cfg.origin_llh)
        assert math.copysign(1.0, f.lat_deg) == math.copysign(1.0, lat)
        assert math.copysign(1.0, f.lon_deg) == math.copysign(1.0, lon)
        north_m = (f.lat_deg - lat) * 111_000.0
        east_m = (f.lon_deg - lon) * 111_000.0 * math.cos(math.radians(lat))
        assert math.hypot(north_m, east_m) < 5.0
