"""Parameters of the navigation (pure; no rclpy): the declared parameters of ``strapdown_node``
(:data:`PARAMS`, whose defaults and documentation live in ``config/strapdown_node.yaml``), the
core's typed configuration (:class:`NavConfig`, built by :meth:`NavConfig.from_params`), the
frame names, and :func:`build_core`. The node and ``ins replay`` both import this module, so
offline replay needs no rclpy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from ins_common.config import config_path
from ins_common.errors import ConfigError
from ins_common.params import Param
from ins_nav_core.aiding import AidingConfig
from ins_nav_core.alignment import AlignmentConfig
from ins_nav_core.compensation import CompensationModel, load_compensation
from ins_nav_core.errors_model import N_ERR, ErrorModelConfig
from ins_nav_core.righting import RightingConfig
from ins_nav_core.state import new_config

if TYPE_CHECKING:
    from ins_nav_core.core import NavCore

__all__ = ["BASE_FRAME", "ODOM_FRAME", "PACKAGE", "PARAMS", "PRESETS", "NavConfig", "build_core",
           "load_compensation_param", "preset_path"]

PACKAGE = "ins_nav_core"
ODOM_FRAME = "odom"
BASE_FRAME = "base_link"

PARAMS: list[Param] = [
    Param("mechanisation", str, "attitude mechanisation", choices=("euler", "quaternion")),
    Param("righting", bool, "gravity-vector righting on at start"),
    Param("auto_initialize", bool, "initialise on the first init_duration_s of data"),
    Param("init_duration_s", float, "at-rest initialisation window, s", min=0.5, max=600.0),
    Param("init_mode", str, "initialisation mode", choices=("assume_level", "level_from_gravity")),
    Param("initial_heading_deg", float, "ENU yaw of the forward axis at initialisation, deg",
          min=-360.0, max=360.0),
    Param("gravity", float, "gravity magnitude, m/s^2", min=9.7, max=9.9),
    Param("c_reg_phi", float, "righting proportional gain, 1/s", min=0.0, max=10.0),
    Param("c_reg_omega", float, "righting rate-drift integral gain, 1/s^2", min=0.0, max=10.0),
    Param("righting_accel_gate_m_s2", float, "righting off while ||f|-g| above, m/s^2",
          min=0.0, max=10.0),
    Param("righting_rate_gate_rad_s", float, "righting off while |w| above, rad/s",
          min=0.0, max=10.0),
    Param("righting_holdoff_s", float, "righting gate hold-off, s", min=0.0, max=60.0),
    Param("righting_max_bias_rad_s", float, "limit of the rate-drift estimate, rad/s",
          min=0.0, max=1.0),
    Param("init_max_accel_stddev_m_s2", float, "init: max accel std dev, m/s^2", min=0.0,
          max=10.0),
    Param("init_max_rate_stddev_rad_s", float, "init: max gyro std dev, rad/s", min=0.0, max=1.0),
    Param("init_max_rate_mean_rad_s", float, "init: max mean rate, rad/s", min=0.0, max=1.0),
    Param("init_max_gravity_error_m_s2", float, "init: max ||f|-g|, m/s^2", min=0.0, max=10.0),
    Param("factory_accel_bias_m_s2", list, "factory accelerometer zero offsets x, y, z, m/s^2"),
    Param("factory_accel_bias_stddev_m_s2", float, "error of the factory offsets, m/s^2",
          min=0.0, max=10.0),
    Param("level_tolerance_deg", float, "assume_level: largest tilt taken for level, deg",
          min=0.0, max=90.0),
    Param("compensation", bool, "apply the temperature compensation"),
    Param("compensation_file", str, "compensation model file (empty: installed default)"),
    Param("temperature_timeout_s", float, "temperature stream timeout, s", min=0.1, max=60.0),
    Param("temperature_sync_wait_s", float,
          "hold an IMU sample at most this long for the temperature of its stamp, s",
          min=0.0, max=1.0),
    Param("gap_threshold_s", float, "IMU gap that resets the navigation, s", min=0.01, max=60.0),
    Param("plausible_accel_m_s2", float, "an accelerometer reading above this is refused, m/s^2",
          min=1.0, max=10000.0),
    Param("plausible_rate_rad_s", float, "a gyro reading above this is refused, rad/s",
          min=0.1, max=1000.0),
    Param("plausible_temperature_min_c", float, "a temperature below this is refused, degC",
          min=-273.0, max=1000.0),
    Param("plausible_temperature_max_c", float, "a temperature above this is refused, degC",
          min=-273.0, max=1000.0),
    Param("plausible_temperature_rate_c_s", float,
          "a temperature changing faster than this is refused, degC/s", min=0.0, max=1000.0),
    Param("singular_pitch_deg", float, "Euler singularity warning pitch, deg", min=45.0,
          max=89.9),
    Param("accel_noise_density", float, "accel white noise, m/s^2/sqrt(Hz)", min=0.0, max=1.0),
    Param("gyro_noise_density", float, "gyro white noise, rad/s/sqrt(Hz)", min=0.0, max=1.0),
    Param("accel_bias_stddev_m_s2", float, "accel offset uncertainty, m/s^2", min=0.0, max=10.0),
    Param("gyro_bias_stddev_rad_s", float, "gyro offset uncertainty, rad/s", min=0.0, max=1.0),
    Param("accel_bias_walk", float, "accel offset random walk, m/s^2/sqrt(s)", min=0.0, max=1.0),
    Param("gyro_bias_walk", float, "gyro offset random walk, rad/s/sqrt(s)", min=0.0, max=1.0),
    Param("gyro_scale_stddev", float, "gyro relative scale-factor uncertainty", min=0.0,
          max=0.5),
    Param("init_tilt_stddev_deg", float, "initial tilt uncertainty, deg", min=0.0, max=90.0),
    Param("init_heading_stddev_deg", float, "initial heading uncertainty, deg", min=0.0,
          max=180.0),
    Param("covariance_interval_s", float, "covariance propagation interval, s", min=0.001,
          max=1.0),
    Param("gps_aiding", bool, "fuse gps/fix and gps/vel in the error-state Kalman filter"),
    Param("zupt", bool, "zero-velocity and zero-rate updates when the rest detector fires"),
    Param("righting_gate", str, "what holds the righting loop off",
          choices=("innovation", "rest", "accel")),
    Param("righting_innovation_gate_deg", float,
          "righting_gate innovation: largest angle between measured and estimated vertical, deg",
          min=0.1, max=30.0),
    Param("aiding_step_s", float, "rest detector step and state snapshot interval, s",
          min=0.01, max=1.0),
    Param("rest_window_s", float, "rest detector window, s", min=0.05, max=10.0),
    Param("rest_accel_stddev_m_s2", float, "rest: max accel std dev, m/s^2", min=0.0, max=10.0),
    Param("rest_rate_stddev_rad_s", float, "rest: max gyro std dev, rad/s", min=0.0, max=1.0),
    Param("rest_max_speed_m_s", float, "rest: max estimated speed, m/s", min=0.0, max=10.0),
    Param("rest_max_rate_rad_s", float, "rest: max mean corrected rate, rad/s", min=0.0,
          max=1.0),
    Param("rest_max_horizontal_accel_m_s2", float,
          "rest: max horizontal mean specific force, m/s^2", min=0.0, max=10.0),
    Param("zupt_sigma_m_s", float, "zero-velocity update std dev, m/s", min=1e-4, max=10.0),
    Param("zaru_sigma_rad_s", float, "zero-rate update std dev, rad/s", min=1e-5, max=1.0),
    Param("gps_gate_chi2", float, "innovation gate (normalised innovation squared)", min=0.1,
          max=1e6),
    Param("gps_max_rejections", int, "rejections in a row before a reset to the GPS", min=1,
          max=1000),
    Param("gps_unknown_sigma_m", float, "position std dev of a fix with unknown covariance, m",
          min=0.01, max=1000.0),
    Param("gps_max_age_s", float, "oldest measurement applied (state history), s", min=0.1,
          max=10.0),
    Param("gps_max_future_s", float, "a measurement ahead of the IMU by more is refused, s",
          min=0.0, max=10.0),
    Param("gps_lever_arm_m", list, "GPS antenna position in imu_link x, y, z, m"),
    Param("heading_from_course", bool, "coarse heading from the GPS course at first motion"),
    Param("heading_min_speed_m_s", float, "GPS speed for the coarse heading, m/s", min=0.5,
          max=100.0),
    Param("nhc", bool, "non-holonomic constraint: no lateral/vertical velocity (vehicles)"),
    Param("nhc_sigma_m_s", float, "non-holonomic constraint std dev, m/s", min=1e-3, max=10.0),
    Param("nhc_min_speed_m_s", float, "non-holonomic constraint above this speed, m/s",
          min=0.0, max=100.0),
    Param("use_datum", bool, "take the odom origin's geodetic position from datum"),
    Param("datum", list, "geodetic position of the odom origin: lat deg, lon deg, alt m"),
    Param("fix_rate_hz", float, "rate of ins/fix, Hz", min=0.1, max=1000.0),
    Param("best_effort", bool, "subscribe best-effort instead of reliable"),
    Param("queue_depth", int, "subscription/publisher queue depth", min=10, max=100000),
    Param("publish_every", int, "publish every n-th solution", min=1, max=1000),
    Param("odom_rate_hz", float, "highest rate of ins/odom and /tf, Hz (0: every solution)",
          min=0.0, max=100000.0),
    Param("imu_data_rate_hz", float, "highest rate of imu/data, Hz (0: every solution)",
          min=0.0, max=100000.0),
    Param("attitude_rate_hz", float, "highest rate of ins/attitude, Hz (0: every solution)",
          min=0.0, max=100000.0),
    Param("diagnostics_period_s", float, "diagnostics period, s", min=0.1, max=60.0),
    Param("data_timeout_s", float, "no data for this long: ins/initialize fails, s", min=0.1,
          max=60.0),
    # frames and TF (INTERFACE.md: TF)
    Param("publish_tf", bool, "broadcast odom_frame -> base_frame on /tf"),
    Param("odom_frame", str, "frame of the navigation solution (ENU)"),
    Param("base_frame", str, "the vehicle's frame"),
    Param("imu_frame", str, "the board's frame (child of base_frame on /tf_static)"),
    Param("mounting", list, "base_frame -> imu_frame: x, y, z m, roll, pitch, yaw rad"),
]


@dataclass(frozen=True, slots=True)
class NavConfig:
    """Everything the core needs; built from the node parameters by :meth:`from_params`."""

    mechanisation: str = "euler"
    righting: bool = True
    auto_initialize: bool = True
    initial_heading_deg: float = 90.0
    gravity_m_s2: float = 9.80665
    alignment: AlignmentConfig = field(default_factory=AlignmentConfig)
    righting_config: RightingConfig = field(default_factory=RightingConfig)
    errors: ErrorModelConfig = field(default_factory=ErrorModelConfig)
    compensation: bool = True
    gap_threshold_s: float = 0.5
    plausible_accel_m_s2: float = 100.0
    plausible_rate_rad_s: float = 10.0
    plausible_temperature_min_c: float = -40.0
    plausible_temperature_max_c: float = 85.0
    plausible_temperature_rate_c_s: float = 1.0
    temperature_timeout_s: float = 2.0
    singular_pitch_deg: float = 85.0
    covariance_interval_s: float = 0.05
    aiding: AidingConfig = field(default_factory=AidingConfig)

    def step_record(self) -> NDArray[np.void]:
        """This configuration as the record the compiled step reads
        (:data:`ins_nav_core.state.NAV_CONFIG`)."""
        rc, ec = self.righting_config, self.errors
        a = new_config()
        c = a[0]
        c["gravity_m_s2"] = self.gravity_m_s2
        c["c_reg_phi"], c["c_reg_omega"] = rc.c_reg_phi, rc.c_reg_omega
        c["righting_accel_gate_m_s2"] = rc.accel_gate_m_s2
        c["righting_rate_gate_rad_s"] = rc.rate_gate_rad_s
        c["righting_holdoff_s"] = rc.holdoff_s
        c["righting_max_bias_rad_s"] = rc.max_bias_rad_s
        c["righting_innovation_rad"] = rc.innovation_gate_rad
        c["righting_rest_tol_m_s2"] = (0.0 if self.aiding.righting_gate == "accel"
                                       else 3.0 * self.aiding.rest_accel_stddev_m_s2)
        c["gap_threshold_s"] = self.gap_threshold_s
        c["plausible_accel_m_s2"] = self.plausible_accel_m_s2
        c["plausible_rate_rad_s"] = self.plausible_rate_rad_s
        c["temperature_timeout_s"] = self.temperature_timeout_s
        c["covariance_interval_s"] = self.covariance_interval_s
        c["cos_singular_pitch"] = math.cos(math.radians(self.singular_pitch_deg))
        c["psi0_rad"] = math.radians(self.initial_heading_deg)
        c["quaternion"] = 0.0 if self.mechanisation == "euler" else 1.0
        # the gyro scale factors are estimated only with GPS (considered otherwise)
        c["n_estimated"] = float(N_ERR if self.aiding.gps_aiding else N_ERR - 3)
        c["accel_noise_density"], c["gyro_noise_density"] = (ec.accel_noise_density,
                                                             ec.gyro_noise_density)
        c["accel_bias_stddev_m_s2"] = ec.accel_bias_stddev_m_s2
        c["gyro_bias_stddev_rad_s"] = ec.gyro_bias_stddev_rad_s
        c["accel_bias_walk"], c["gyro_bias_walk"] = ec.accel_bias_walk, ec.gyro_bias_walk
        return a

    @staticmethod
    def from_params(p: dict[str, Any]) -> NavConfig:
        """From a parameter mapping with the names of ``config/strapdown_node.yaml``."""
        g = float(p["gravity"])
        fb = p.get("factory_accel_bias_m_s2", [0.0, 0.0, 0.0])
        if len(fb) != 3:
            raise ValueError("factory_accel_bias_m_s2 must have 3 elements")
        lever = [float(v) for v in p.get("gps_lever_arm_m", [0.0, 0.0, 0.0])]
        datum = [float(v) for v in p.get("datum", [0.0, 0.0, 0.0])]
        if len(lever) != 3 or len(datum) != 3:
            raise ValueError("gps_lever_arm_m and datum must have 3 elements")
        if abs(datum[0]) > 90.0 or abs(datum[1]) > 180.0:
            raise ValueError(f"datum {datum} is not a latitude/longitude in degrees")
        return NavConfig(
            mechanisation=str(p["mechanisation"]),
            righting=bool(p["righting"]),
            auto_initialize=bool(p["auto_initialize"]),
            initial_heading_deg=float(p["initial_heading_deg"]),
            gravity_m_s2=g,
            alignment=AlignmentConfig(
                duration_s=float(p["init_duration_s"]),
                mode=str(p["init_mode"]),
                gravity_m_s2=g,
                max_accel_stddev_m_s2=float(p["init_max_accel_stddev_m_s2"]),
                max_rate_stddev_rad_s=float(p["init_max_rate_stddev_rad_s"]),
                max_rate_mean_rad_s=float(p["init_max_rate_mean_rad_s"]),
                max_gravity_error_m_s2=float(p["init_max_gravity_error_m_s2"]),
                factory_accel_bias_m_s2=(float(fb[0]), float(fb[1]), float(fb[2])),
                level_tolerance_rad=math.radians(float(p.get("level_tolerance_deg", 90.0))),
            ),
            righting_config=RightingConfig(
                c_reg_phi=float(p["c_reg_phi"]),
                c_reg_omega=float(p["c_reg_omega"]),
                accel_gate_m_s2=float(p["righting_accel_gate_m_s2"]),
                rate_gate_rad_s=float(p["righting_rate_gate_rad_s"]),
                holdoff_s=float(p["righting_holdoff_s"]),
                gravity_m_s2=g,
                max_bias_rad_s=float(p["righting_max_bias_rad_s"]),
                innovation_gate_rad=(
                    math.radians(float(p.get("righting_innovation_gate_deg", 2.0)))
                    if p.get("righting_gate", "accel") == "innovation" else 0.0),
            ),
            errors=ErrorModelConfig(
                accel_noise_density=float(p["accel_noise_density"]),
                gyro_noise_density=float(p["gyro_noise_density"]),
                accel_bias_stddev_m_s2=float(p["accel_bias_stddev_m_s2"]),
                gyro_bias_stddev_rad_s=float(p["gyro_bias_stddev_rad_s"]),
                accel_bias_walk=float(p["accel_bias_walk"]),
                gyro_bias_walk=float(p["gyro_bias_walk"]),
                gyro_scale_stddev=float(p.get("gyro_scale_stddev", 0.05)),
                init_tilt_stddev_rad=math.radians(float(p["init_tilt_stddev_deg"])),
                factory_accel_bias_stddev_m_s2=float(
                    p.get("factory_accel_bias_stddev_m_s2", 0.2)),
                init_heading_stddev_rad=math.radians(float(p["init_heading_stddev_deg"])),
            ),
            compensation=bool(p["compensation"]),
            gap_threshold_s=float(p["gap_threshold_s"]),
            plausible_accel_m_s2=float(p.get("plausible_accel_m_s2", 100.0)),
            plausible_rate_rad_s=float(p.get("plausible_rate_rad_s", 10.0)),
            plausible_temperature_min_c=float(p.get("plausible_temperature_min_c", -40.0)),
            plausible_temperature_max_c=float(p.get("plausible_temperature_max_c", 85.0)),
            plausible_temperature_rate_c_s=float(p.get("plausible_temperature_rate_c_s", 1.0)),
            temperature_timeout_s=float(p["temperature_timeout_s"]),
            singular_pitch_deg=float(p["singular_pitch_deg"]),
            covariance_interval_s=float(p["covariance_interval_s"]),
            aiding=AidingConfig(
                gps_aiding=bool(p.get("gps_aiding", False)),
                zupt=bool(p.get("zupt", False)),
                righting_gate=str(p.get("righting_gate", "accel")),
                step_s=float(p.get("aiding_step_s", 0.1)),
                rest_window_s=float(p.get("rest_window_s", 0.5)),
                rest_accel_stddev_m_s2=float(p.get("rest_accel_stddev_m_s2", 0.1)),
                rest_rate_stddev_rad_s=float(p.get("rest_rate_stddev_rad_s", 0.01)),
                rest_max_speed_m_s=float(p.get("rest_max_speed_m_s", 0.5)),
                rest_max_rate_rad_s=float(p.get("rest_max_rate_rad_s", 0.05)),
                rest_max_horizontal_accel_m_s2=float(
                    p.get("rest_max_horizontal_accel_m_s2", 0.3)),
                zupt_sigma_m_s=float(p.get("zupt_sigma_m_s", 0.02)),
                zaru_sigma_rad_s=float(p.get("zaru_sigma_rad_s", 0.002)),
                gps_gate_chi2=float(p.get("gps_gate_chi2", 16.3)),
                gps_max_rejections=int(p.get("gps_max_rejections", 5)),
                gps_unknown_sigma_m=float(p.get("gps_unknown_sigma_m", 5.0)),
                gps_max_age_s=float(p.get("gps_max_age_s", 2.0)),
                gps_max_future_s=float(p.get("gps_max_future_s", 1.0)),
                lever_arm_m=(lever[0], lever[1], lever[2]),
                heading_from_course=bool(p.get("heading_from_course", True)),
                heading_min_speed_m_s=float(p.get("heading_min_speed_m_s", 3.0)),
                datum=tuple(datum) if p.get("use_datum", False) else (),
                nhc=bool(p.get("nhc", False)),
                nhc_sigma_m_s=float(p.get("nhc_sigma_m_s", 0.3)),
                nhc_min_speed_m_s=float(p.get("nhc_min_speed_m_s", 1.0)),
            ),
        )


PRESETS = ("paper_regulated", "paper_unregulated", "paper")


def preset_path(name: str) -> Path:
    """The installed parameter file of a named preset (``config/presets/NAME.yaml``): the
    paper's modes, ``paper_regulated`` (Table 5: accel-gated righting, no ZUPT, no GPS) and
    ``paper_unregulated`` (Table 4: no righting either); ``paper`` = ``paper_regulated``."""
    if name not in PRESETS:
        raise ConfigError(f"unknown preset {name!r}; one of {', '.join(PRESETS)}")
    return config_path(PACKAGE, f"presets/{name}.yaml")


def load_compensation_param(value: str) -> CompensationModel:
    path = Path(value) if value else config_path(PACKAGE, "compensation_eth2000.yaml")
    if value and not path.is_absolute() and not path.exists():
        path = config_path(PACKAGE, value)
    return load_compensation(path)


def build_core(params: dict[str, Any]) -> NavCore:
    """The navigation core for validated parameter values (the node and ``ins replay``)."""
    from ins_nav_core.core import NavCore

    try:
        cfg = NavConfig.from_params(params)
    except (KeyError, ValueError) as exc:
        raise ConfigError(f"invalid strapdown parameters: {exc}") from None
    model = load_compensation_param(str(params["compensation_file"])) if cfg.compensation else None
    return NavCore(cfg, model)
