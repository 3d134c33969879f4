"""WGS-84 helpers of ins_sim.geodesy: known values, round trips, ENU geometry."""

from __future__ import annotations

import numpy as np
import pytest

from ins_sim import geodesy as g

ZURICH = (47.3769, 8.5417, 460.0)


def test_known_ecef_values() -> None:
    # On the equator at the prime meridian: x = a; at the pole: z = b.
    np.testing.assert_allclose(g.geodetic_to_ecef(0.0, 0.0, 0.0), [g.WGS84_A_M, 0.0, 0.0],
                               atol=1e-6)
    np.testing.assert_allclose(g.geodetic_to_ecef(90.0, 0.0, 0.0), [0.0, 0.0, g.WGS84_B_M],
                               atol=1e-6)
    np.testing.assert_allclose(g.geodetic_to_ecef(0.0, 90.0, 100.0),
                               [0.0, g.WGS84_A_M + 100.0, 0.0], atol=1e-6)
    assert pytest.approx(6356752.314245, abs=1e-6) == g.WGS84_B_M


def test_round_trip_geodetic_ecef() -> None:
    rng = np.random.default_rng(1)
    lat = rng.uniform(-90.0, 90.0, 2000)
    lon = rng.uniform(-180.0, 180.0, 2000)
    h = rng.uniform(-1000.0, 40000.0, 2000)
    lat2, lon2, h2 = g.ecef_to_geodetic(g.geodetic_to_ecef(lat, lon, h))
    np.testing.assert_allclose(lat2, lat, atol=1e-9)
    np.testing.assert_allclose(h2, h, atol=1e-5)
    ok = np.abs(lat) < 89.999  # longitude is undefined at the poles
    np.testing.assert_allclose(lon2[ok], lon[ok], atol=1e-9)


def test_enu_axes_and_round_trip() -> None:
    # 100 m north changes latitude by 100 / (M(φ) + h) rad; 100 m east changes longitude by
    # 100 / ((N + h) cos φ) rad; 100 m up changes the height by 100 m (to first order).
    lat, lon, h = g.enu_to_geodetic(np.array([0.0, 100.0, 0.0]), ZURICH)
    dlat = np.degrees(100.0 / (g.meridian_radius_m(ZURICH[0]) + ZURICH[2]))
    assert float(lat) - ZURICH[0] == pytest.approx(float(dlat), rel=1e-6)
    assert float(lon) == pytest.approx(ZURICH[1], abs=1e-9)
    lat, lon, h = g.enu_to_geodetic(np.array([100.0, 0.0, 0.0]), ZURICH)
    dlon = np.degrees(100.0 / ((g.prime_vertical_radius_m(ZURICH[0]) + ZURICH[2])
                               * np.cos(np.radians(ZURICH[0]))))
    assert float(lon) - ZURICH[1] == pytest.approx(float(dlon), rel=1e-6)
    _, _, h = g.enu_to_geodetic(np.array([0.0, 0.0, 100.0]), ZURICH)
    assert float(h) == pytest.approx(ZURICH[2] + 100.0, abs=1e-6)
    rng = np.random.default_rng(2)
    enu = rng.uniform(-5000.0, 5000.0, (500, 3))
    back = g.geodetic_to_enu(*g.enu_to_geodetic(enu, ZURICH), ZURICH)
    np.testing.assert_allclose(back, enu, atol=1e-6)


def test_rotation_is_orthonormal() -> None:
    r = g.rotation_enu_from_ecef(*ZURICH[:2])
    np.testing.assert_allclose(r @ r.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(r) == pytest.approx(1.0)
