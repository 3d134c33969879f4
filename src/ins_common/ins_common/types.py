"""Typed samples exchanged between the cores (frozen dataclasses, SI units, frames in names)."""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["ImuSample", "TemperatureSample"]


@dataclass(frozen=True, slots=True)
class ImuSample:
    """One IMU sample in ``imu_link`` (REP-103 body axes), converted to SI, uncompensated.

    ``t_ns`` is the acquisition time on the sample clock.
    """

    t_ns: int
    accel_b_m_s2: tuple[float, float, float]
    rate_b_rad_s: tuple[float, float, float]


@dataclass(frozen=True, slots=True)
class TemperatureSample:
    """Board temperature in °C at acquisition time ``t_ns``."""

    t_ns: int
    temperature_c: float
