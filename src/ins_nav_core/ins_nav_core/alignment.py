"""Initialisation (paper §6.4 and §7.2.4; pure, no rclpy).

The paper needs 15 initial values: six zero offsets, the reference temperature, v0 = 0, s0 = 0
and the attitude φ0. The board must be at rest for the window; the mean of each channel is
taken, and the window is refused when any channel's standard deviation exceeds its threshold
(the board moved), when the mean rate is larger than any plausible zero offset (the board
turned steadily), or when the mean specific force is not about g.

Modes:

- ``assume_level`` (the paper's): flat and at rest, so α = β = 0, γ = 0 (heading =
  ``initial_heading_deg``); accelerometer zero offsets = mean − (0, 0, g), gyro zero offsets =
  mean rate. Any real tilt t is absorbed into the accelerometer offsets (≈ g·t).
- ``level_from_gravity``: the accelerometer zero offsets come from a factory calibration
  (config); bank and pitch follow from the averaged, offset-corrected specific force
  (α = atan2(f_y, f_z), β = atan2(f_x, √(f_y² + f_z²)) in ``imu_link``), so a tilted start is
  right. Gyro zero offsets = mean rate.

``assume_level`` believes the board flat only as far as ``level_tolerance_rad``: a window whose
gravity shows more tilt than that (a board mounted or set down tilted; the accelerometer offsets
cannot explain it) is levelled from gravity instead, with the factory offsets, and the result
says so (``levelled_from_gravity``). π/2 (the paper presets) keeps the paper's rule: always level.

The Earth rate (15 °/h ≈ 0.004 °/s, below one ADC step of every gyro of the board) is not
separated from the gyro zero offsets.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ins_nav_core.compensation import CHANNELS

__all__ = ["AlignmentConfig", "AlignmentResult", "AlignmentWindow"]

_SENSOR_NAMES = (
    "accelerometer x", "accelerometer y", "accelerometer z", "gyro x", "gyro y", "gyro z",
)


@dataclass(frozen=True, slots=True)
class AlignmentConfig:
    duration_s: float = 5.0
    mode: str = "assume_level"
    gravity_m_s2: float = 9.80665
    max_accel_stddev_m_s2: float = 0.3
    max_rate_stddev_rad_s: float = 0.03
    max_rate_mean_rad_s: float = 0.35
    max_gravity_error_m_s2: float = 1.0
    factory_accel_bias_m_s2: tuple[float, float, float] = (0.0, 0.0, 0.0)
    min_samples: int = 10
    level_tolerance_rad: float = math.pi / 2


@dataclass(frozen=True, slots=True)
class AlignmentResult:
    ok: bool
    reason: str
    accel_bias_m_s2: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rate_bias_rad_s: tuple[float, float, float] = (0.0, 0.0, 0.0)
    euler_rad: tuple[float, float, float] = (0.0, 0.0, 0.0)
    temperature_ref_c: float | None = None
    stddev: tuple[float, ...] = ()
    samples: int = 0
    # Angle between the window's mean specific force and the body z axis, rad: the tilt that
    # assume_level attributes to the accelerometer offsets.
    gravity_tilt_rad: float = 0.0
    # Bank and pitch taken from the window's gravity (level_from_gravity, or assume_level on a
    # board tilted beyond its level tolerance).
    levelled_from_gravity: bool = False


class AlignmentWindow:
    """Accumulates the at-rest window sample by sample (O(1) memory)."""

    def __init__(self, config: AlignmentConfig, t0_ns: int) -> None:
        self.config = config
        self.t0_ns = t0_ns
        self.t_last_ns = t0_ns
        self.n = 0
        self._ref = [0.0] * 6  # first sample: shift for a numerically safe variance
        self._s = [0.0] * 6
        self._ss = [0.0] * 6

    def add(self, t_ns: int, values: tuple[float, float, float, float, float, float]) -> bool:
        """Add one sample (ax, ay, az, wx, wy, wz); returns True once the window is full."""
        if self.n == 0:
            self._ref = list(values)
        s, ss, ref = self._s, self._ss, self._ref
        for i in range(6):
            d = values[i] - ref[i]
            s[i] += d
            ss[i] += d * d
        self.n += 1
        self.t_last_ns = t_ns
        if self.n % 32 == 0 and self._moved():
            return True  # refuse early: no point in waiting for the end of the window
        return self.elapsed_s >= self.config.duration_s and self.n >= self.config.min_samples

    def _std(self) -> list[float]:
        n = self.n
        return [math.sqrt(max(0.0, self._ss[i] / n - (self._s[i] / n) ** 2)) for i in range(6)]

    def _moved(self) -> bool:
        cfg = self.config
        std = self._std()
        return any(std[i] > cfg.max_accel_stddev_m_s2 for i in range(3)) or any(
            std[i] > cfg.max_rate_stddev_rad_s for i in range(3, 6))

    @property
    def elapsed_s(self) -> float:
        return (self.t_last_ns - self.t0_ns) * 1e-9

    def finish(self, temperature_ref_c: float | None) -> AlignmentResult:
        cfg = self.config
        n = self.n
        if n < cfg.min_samples:
            return AlignmentResult(False, f"only {n} samples in the initialisation window")
        mean = [self._ref[i] + self._s[i] / n for i in range(6)]
        std = self._std()
        moved = []
        for i in range(6):
            limit = cfg.max_accel_stddev_m_s2 if i < 3 else cfg.max_rate_stddev_rad_s
            if std[i] > limit:
                unit = "m/s²" if i < 3 else "rad/s"
                moved.append(f"{_SENSOR_NAMES[i]} ({CHANNELS[i]}) standard deviation "
                             f"{std[i]:.4g} {unit} > {limit:.4g}")
        if moved:
            return AlignmentResult(
                False, "the board moved during initialisation: " + "; ".join(moved),
                stddev=tuple(std), samples=n,
            )
        for i in range(3, 6):
            if abs(mean[i]) > cfg.max_rate_mean_rad_s:
                return AlignmentResult(
                    False,
                    f"the board turned during initialisation: {_SENSOR_NAMES[i]} mean "
                    f"{mean[i]:.4g} rad/s > {cfg.max_rate_mean_rad_s:.4g}",
                    stddev=tuple(std), samples=n,
                )
        fb = (mean[0], mean[1], mean[2])
        g = cfg.gravity_m_s2
        norm = math.sqrt(fb[0] ** 2 + fb[1] ** 2 + fb[2] ** 2)
        if abs(norm - g) > cfg.max_gravity_error_m_s2:
            return AlignmentResult(
                False,
                f"mean specific force {norm:.3f} m/s² is not gravity ({g:.3f}): "
                "check the accelerometer calibration",
                stddev=tuple(std), samples=n,
            )
        rate_bias = (mean[3], mean[4], mean[5])
        if cfg.mode not in ("assume_level", "level_from_gravity"):
            raise ValueError(f"unknown init_mode {cfg.mode!r}")
        tilt = math.acos(max(-1.0, min(1.0, fb[2] / norm)))
        levelled = cfg.mode == "level_from_gravity" or tilt > cfg.level_tolerance_rad
        if levelled:
            accel_bias = cfg.factory_accel_bias_m_s2
            fx, fy, fz = (fb[i] - accel_bias[i] for i in range(3))
            euler = (math.atan2(fy, fz), math.atan2(fx, math.hypot(fy, fz)), 0.0)
        else:
            accel_bias = (fb[0], fb[1], fb[2] - g)
            euler = (0.0, 0.0, 0.0)
        reason = "initialised"
        if levelled and cfg.mode == "assume_level":
            reason = (f"initialised, levelled from gravity: the board is tilted "
                      f"{math.degrees(tilt):.1f}° (assume_level holds to "
                      f"{math.degrees(cfg.level_tolerance_rad):.1f}°)")
        return AlignmentResult(
            True, reason, accel_bias, rate_bias, euler, temperature_ref_c,
            tuple(std), n, tilt, levelled,
        )
