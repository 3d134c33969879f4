"""``daq_node``'s parameters and the pure construction they drive (no rclpy): the parameter
table (``PARAMS``, defaults in ``config/daq_node.yaml``), the board file look-up and the source
(simulated board or NI card) the values describe. Tests and tools build the node's own source
from here without a ROS graph."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ins_common.config import config_path
from ins_common.errors import ConfigError
from ins_common.params import Param
from ins_daq_driver.board import Board
from ins_daq_driver.source import DaqSource
from ins_sim.trajectory import SCENARIOS, make_trajectory

__all__ = ["PACKAGE", "PARAMS", "make_source", "resolve_board_file"]

PACKAGE = "ins_daq_driver"

PARAMS: list[Param] = [
    Param("backend", str, "data source: sim (simulated board) or nidaqmx (NI card)",
          choices=("sim", "nidaqmx")),
    Param("rate_hz", float, "sample rate per channel, Hz", min=1.0, max=2000.0),
    Param("frame_id", str, "frame of imu/data_raw and imu/temperature"),
    Param("sim_scenario", str, "simulated truth scenario", choices=SCENARIOS),
    Param("sim_seed", int, "seed of the simulated board", min=0, max=2**31 - 1),
    Param("board_file", str, "board file: name in share/ins_daq_driver/config or a path"),
    Param("linear_acceleration_stddev", float, "1-sigma on the accel covariance diagonal, m/s^2",
          min=0.0, max=100.0),
    Param("angular_velocity_stddev", float, "1-sigma on the rate covariance diagonal, rad/s",
          min=0.0, max=10.0),
    Param("temperature_stddev", float, "1-sigma of imu/temperature (variance = square), degC",
          min=0.0, max=100.0),
    Param("latency_budget_s", float,
          "longest wait from a sample's stamp to its publication (sets the batch), s",
          min=0.0005, max=0.1),
    Param("temperature_rate_hz", float, "rate of imu/temperature, Hz (>= rate_hz: every sample)",
          min=0.1, max=2000.0),
    Param("diagnostics_period_s", float, "period of /diagnostics, s", min=0.1, max=60.0),
    Param("wait_for_subscribers", int,
          "hold the first sample until imu/data_raw has this many subscribers (0: never)",
          min=0, max=100),
    Param("device", str, "NI device name (NI MAX), e.g. Dev1"),
    Param("ni_buffer_s", float, "NI input buffer length, s", min=10.0, max=600.0),
    Param("ni_read_period_s", float, "NI reader thread block length, s", min=0.005, max=1.0),
    Param("ni_timeout_s", float, "NI read timeout beyond the block length, s", min=0.1, max=60.0),
    Param("sim_min_internal_rate_hz", float, "sim analog chain internal rate floor, Hz",
          min=100.0, max=20000.0),
    Param("sim_temperature_profile", str, "sim board air temperature profile",
          choices=("constant", "warmup", "chamber")),
    Param("sim_temperature_c", float, "constant / warm-up start / chamber first level, degC",
          min=-40.0, max=85.0),
    Param("sim_temperature_end_c", float, "warm-up end / chamber last level, degC",
          min=-40.0, max=85.0),
    Param("sim_temperature_tau_s", float, "warm-up time constant, s", min=1.0, max=100000.0),
    Param("sim_chamber_hold_s", float, "chamber: time at each level, s", min=1.0, max=100000.0),
    Param("sim_chamber_step_c", float, "chamber: step between levels, degC", min=0.1, max=100.0),
    Param("sim_chamber_ramp_c_per_min", float, "chamber: ramp rate, degC/min",
          min=0.01, max=100.0),
    Param("sim_truth_rate_hz", float, "rate of sim/truth (at IMU sample instants), Hz; 0 = off",
          min=0.0, max=2000.0),
    Param("sim_start_time_s", float,
          "ROS time (epoch s) of simulated t = 0; 0.0 = when the node starts",
          min=0.0, max=1.0e10),
]


def resolve_board_file(name: str) -> Path:
    """A board file name in the package's config directory, or a path."""
    if not name:
        raise ConfigError("parameter 'board_file' must not be empty")
    p = Path(name).expanduser()
    if p.is_absolute() or p.parent != Path(".") or p.is_file():
        if not p.is_file():
            raise ConfigError(f"parameter 'board_file': no such file: {p}")
        return p
    return config_path(PACKAGE, name)


def make_source(values: dict[str, Any], board: Board) -> DaqSource:
    """Build the configured backend (pure construction; the NI driver is opened at start)."""
    if values["backend"] == "sim":
        from ins_daq_driver.sim_source import SimBoard, SimSource, TemperatureProfile

        profile = TemperatureProfile(
            kind=values["sim_temperature_profile"], start_c=values["sim_temperature_c"],
            end_c=values["sim_temperature_end_c"], tau_s=values["sim_temperature_tau_s"],
            step_c=values["sim_chamber_step_c"], hold_s=values["sim_chamber_hold_s"],
            ramp_c_per_min=values["sim_chamber_ramp_c_per_min"],
        )
        traj = make_trajectory(values["sim_scenario"])
        sim = SimBoard(board, traj.sample, values["rate_hz"], values["sim_seed"], profile,
                       min_internal_rate_hz=values["sim_min_internal_rate_hz"])
        return SimSource(sim)
    from ins_daq_driver.nidaqmx_source import NidaqmxSource

    return NidaqmxSource(board, device=values["device"], rate_hz=values["rate_hz"],
                         buffer_s=values["ni_buffer_s"], read_period_s=values["ni_read_period_s"],
                         timeout_s=values["ni_timeout_s"])
