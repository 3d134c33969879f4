"""WGS-84 geodesy: geodetic <-> ECEF <-> local ENU (pure numpy, no rclpy).

Conventions
-----------
- Geodetic coordinates ``(lat_deg, lon_deg, h_m)``: latitude and longitude in degrees (north and
  east positive), ``h_m`` the height above the WGS-84 **ellipsoid** in metres (not above mean sea
  level: MSL altitude + geoid separation = ellipsoidal height, as NMEA GGA reports them).
- ECEF ``(x, y, z)`` in metres: origin at the Earth's centre, x through (0°N, 0°E), z through the
  north pole.
- Local ENU ``(e, n, u)`` in metres: the local tangent plane at an origin ``origin_llh``, x east,
  y north, z up (the project's navigation frame ``odom``).

Equations (WGS-84: a = 6378137 m, f = 1/298.257223563, e² = f(2 − f)):

    N(φ) = a / sqrt(1 − e² sin²φ)                          prime vertical radius
    x = (N + h) cosφ cosλ,  y = (N + h) cosφ sinλ,  z = (N(1 − e²) + h) sinφ

    ENU ← ECEF rotation at (φ0, λ0):
        R = [[−sinλ0,         cosλ0,        0    ],
             [−sinφ0 cosλ0,  −sinφ0 sinλ0,  cosφ0],
             [ cosφ0 cosλ0,   cosφ0 sinλ0,  sinφ0]]
        enu = R · (ecef − ecef0)

ECEF → geodetic uses Bowring's initial value followed by Newton-style fixed-point iterations on
the latitude (converges to < 1e-12 rad in three iterations for any height from −10 km to
geostationary orbit); the height is computed with the formula that stays well conditioned near the
poles.

All functions accept scalars or numpy arrays (broadcasting over the leading dimensions; the last
axis holds the three components where a function takes a vector).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "WGS84_A_M",
    "WGS84_B_M",
    "WGS84_E2",
    "WGS84_F",
    "ecef_to_enu",
    "ecef_to_geodetic",
    "enu_to_ecef",
    "enu_to_geodetic",
    "geodetic_to_ecef",
    "geodetic_to_enu",
    "meridian_radius_m",
    "prime_vertical_radius_m",
    "rotation_enu_from_ecef",
]

WGS84_A_M = 6378137.0
WGS84_F = 1.0 / 298.257223563
WGS84_B_M = WGS84_A_M * (1.0 - WGS84_F)
WGS84_E2 = WGS84_F * (2.0 - WGS84_F)
_EP2 = WGS84_E2 / (1.0 - WGS84_E2)  # second eccentricity squared

FloatArray = NDArray[np.float64]


def prime_vertical_radius_m(lat_deg: ArrayLike) -> FloatArray:
    """N(φ) = a / sqrt(1 − e² sin²φ), metres."""
    s = np.sin(np.radians(np.asarray(lat_deg, dtype=float)))
    return np.asarray(WGS84_A_M / np.sqrt(1.0 - WGS84_E2 * s * s))


def meridian_radius_m(lat_deg: ArrayLike) -> FloatArray:
    """M(φ) = a (1 − e²) / (1 − e² sin²φ)^{3/2}, metres (north-south radius of curvature)."""
    s = np.sin(np.radians(np.asarray(lat_deg, dtype=float)))
    return np.asarray(WGS84_A_M * (1.0 - WGS84_E2) / (1.0 - WGS84_E2 * s * s) ** 1.5)


def geodetic_to_ecef(lat_deg: ArrayLike, lon_deg: ArrayLike, h_m: ArrayLike) -> FloatArray:
    """Geodetic (deg, deg, m above the ellipsoid) to ECEF; returns ``[..., 3]`` metres."""
    lat = np.radians(np.asarray(lat_deg, dtype=float))
    lon = np.radians(np.asarray(lon_deg, dtype=float))
    h = np.asarray(h_m, dtype=float)
    n = WGS84_A_M / np.sqrt(1.0 - WGS84_E2 * np.sin(lat) ** 2)
    x = (n + h) * np.cos(lat) * np.cos(lon)
    y = (n + h) * np.cos(lat) * np.sin(lon)
    z = (n * (1.0 - WGS84_E2) + h) * np.sin(lat)
    return np.stack(np.broadcast_arrays(x, y, z), axis=-1)


def ecef_to_geodetic(ecef_m: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
    """ECEF ``[..., 3]`` metres to ``(lat_deg, lon_deg, h_m)`` (height above the ellipsoid)."""
    p_ecef = np.asarray(ecef_m, dtype=float)
    x, y, z = p_ecef[..., 0], p_ecef[..., 1], p_ecef[..., 2]
    lon = np.arctan2(y, x)
    p = np.hypot(x, y)
    # Bowring's initial parametric latitude, then fixed-point refinement of the latitude.
    beta = np.arctan2(z * WGS84_A_M, p * WGS84_B_M)
    lat = np.arctan2(z + _EP2 * WGS84_B_M * np.sin(beta) ** 3,
                     p - WGS84_E2 * WGS84_A_M * np.cos(beta) ** 3)
    for _ in range(3):
        beta = np.arctan2((1.0 - WGS84_F) * np.sin(lat), np.cos(lat))
        lat = np.arctan2(z + _EP2 * WGS84_B_M * np.sin(beta) ** 3,
                         p - WGS84_E2 * WGS84_A_M * np.cos(beta) ** 3)
    s = np.sin(lat)
    n = WGS84_A_M / np.sqrt(1.0 - WGS84_E2 * s * s)
    # h = p cosφ + z sinφ − a²/N : well conditioned at every latitude.
    h = p * np.cos(lat) + z * s - WGS84_A_M * WGS84_A_M / n
    return np.degrees(lat), np.degrees(lon), np.asarray(h)


def rotation_enu_from_ecef(lat_deg: float, lon_deg: float) -> FloatArray:
    """The 3×3 rotation R with ``enu = R · Δecef`` at the given origin."""
    lat = np.radians(float(lat_deg))
    lon = np.radians(float(lon_deg))
    sl, cl = np.sin(lat), np.cos(lat)
    so, co = np.sin(lon), np.cos(lon)
    return np.array([
        [-so, co, 0.0],
        [-sl * co, -sl * so, cl],
        [cl * co, cl * so, sl],
    ])


def ecef_to_enu(ecef_m: ArrayLike, origin_llh: tuple[float, float, float]) -> FloatArray:
    """ECEF ``[..., 3]`` to ENU ``[..., 3]`` metres relative to ``origin_llh``."""
    origin = geodetic_to_ecef(*origin_llh)
    r = rotation_enu_from_ecef(origin_llh[0], origin_llh[1])
    d = np.asarray(ecef_m, dtype=float) - origin
    return np.asarray(d @ r.T)


def enu_to_ecef(enu_m: ArrayLike, origin_llh: tuple[float, float, float]) -> FloatArray:
    """ENU ``[..., 3]`` metres relative to ``origin_llh`` to ECEF ``[..., 3]``."""
    origin = geodetic_to_ecef(*origin_llh)
    r = rotation_enu_from_ecef(origin_llh[0], origin_llh[1])
    return np.asarray(np.asarray(enu_m, dtype=float) @ r + origin)


def geodetic_to_enu(
    lat_deg: ArrayLike, lon_deg: ArrayLike, h_m: ArrayLike, origin_llh: tuple[float, float, float]
) -> FloatArray:
    """Geodetic to ENU ``[..., 3]`` metres relative to ``origin_llh``."""
    return ecef_to_enu(geodetic_to_ecef(lat_deg, lon_deg, h_m), origin_llh)


def enu_to_geodetic(
    enu_m: ArrayLike, origin_llh: tuple[float, float, float]
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """ENU ``[..., 3]`` metres relative to ``origin_llh`` to ``(lat_deg, lon_deg, h_m)``."""
    return ecef_to_geodetic(enu_to_ecef(enu_m, origin_llh))
