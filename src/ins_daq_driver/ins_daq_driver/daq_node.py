"""``daq_node``: the sensor board on ROS (thin node; the work is in board, sources, chain).

Publishes (INTERFACE.md): ``imu/data_raw`` (sensor_msgs/Imu, imu_link, SI, uncompensated,
``orientation_covariance[0] = -1``), ``imu/temperature`` (sensor_msgs/Temperature, °C),
``/diagnostics``, and ``imu/board_calibration`` (std_msgs/String, reliable, transient-local,
depth 1): the text of the board file the conversion used, so a recording can be turned back into
raw ADC codes (``board.si_to_ticks``) and re-converted with another calibration.

With ``backend: sim`` it also publishes ``sim/truth`` (nav_msgs/Odometry, ``odom`` →
``base_link``, reliable) at ``sim_truth_rate_hz``: the truth the board was simulated from, at
IMU sample instants and with those samples' stamps (see ``sim_truth``).

A timer (``publish_period_s``) takes every sample the source has made available and publishes
them in a batch; stamps are the sample clock (``t0 + n / rate``), never the publish time.

Time origin: ``t0`` is the ROS time at start, or, for the simulated board,
``sim_start_time_s`` when it is set (> 0): simulated time t = 0 is then that ROS time (epoch
seconds), sample n is stamped ``sim_start_time_s + n / rate`` and is published once that time has
come, so another simulator (the simulated GPS receiver) can run on the same timeline. A start
time more than ``MAX_START_LAG_S`` in the past is refused (it would publish a burst).
"""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import Imu, Temperature
from std_msgs.msg import String

from ins_common.config import config_path
from ins_common.errors import ConfigError
from ins_common.ros.diagnostics import ERROR, OK, WARN, DiagnosticsPublisher
from ins_common.ros.params import Param, declare_parameters
from ins_common.ros.qos import depth_for, reliable
from ins_common.ros.runner import run_node
from ins_daq_driver.board import CHANNEL_NAMES, Board, load_board
from ins_daq_driver.sim_source import SimSource
from ins_daq_driver.sim_truth import TruthBlock, TruthTap
from ins_daq_driver.source import DaqBlock, DaqSource
from ins_sim.trajectory import SCENARIOS, make_trajectory

__all__ = ["MAX_START_LAG_S", "PARAMS", "DaqNode", "main"]

PACKAGE = "ins_daq_driver"
#: How far in the past ``sim_start_time_s`` may lie (node start-up takes a moment), s.
MAX_START_LAG_S = 5.0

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
    Param("publish_period_s", float, "publish timer period, s", min=0.001, max=0.1),
    Param("diagnostics_period_s", float, "period of /diagnostics, s", min=0.1, max=60.0),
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
        from ins_daq_driver.sim_source import SimBoard, TemperatureProfile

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


class DaqNode(Node):
    """Publishes the board's samples (see the module docstring)."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("daq_node", **kwargs)
        self.values = declare_parameters(self, PARAMS, config_path(PACKAGE, "daq_node.yaml"))
        v = self.values
        if not v["frame_id"]:
            raise ConfigError("parameter 'frame_id' must not be empty")
        if not v["device"] and v["backend"] == "nidaqmx":
            raise ConfigError("parameter 'device' must name the NI device (e.g. Dev1)")
        self.board_path = resolve_board_file(v["board_file"])
        self.board = load_board(self.board_path)
        self.source: DaqSource = make_source(v, self.board)

        rate = v["rate_hz"]
        qos = reliable(depth_for(rate))
        self.pub_imu = self.create_publisher(Imu, "imu/data_raw", qos)
        self.pub_temp = self.create_publisher(Temperature, "imu/temperature", qos)
        latched = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                             reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.pub_cal = self.create_publisher(String, "imu/board_calibration", latched)
        self.pub_cal.publish(String(data=self.board.source_text))
        self.diag = DiagnosticsPublisher(self, hardware_id=f"{v['backend']}:{self.board.board_id}")

        # Reused messages: publish() serialises at once, so only the changing fields are set.
        self._imu = Imu()
        self._imu.header.frame_id = v["frame_id"]
        self._imu.orientation.w = 1.0
        self._imu.orientation_covariance[0] = -1.0
        va = v["linear_acceleration_stddev"] ** 2
        vw = v["angular_velocity_stddev"] ** 2
        for i in (0, 4, 8):
            self._imu.linear_acceleration_covariance[i] = va
            self._imu.angular_velocity_covariance[i] = vw
        self._temp = Temperature()
        self._temp.header.frame_id = v["frame_id"]
        self._temp.variance = v["temperature_stddev"] ** 2

        self._truth: TruthTap | None = None
        if isinstance(self.source, SimSource) and v["sim_truth_rate_hz"] > 0.0:
            self._truth = TruthTap(make_trajectory(v["sim_scenario"]).sample,
                                   self.source.rate_hz, v["sim_truth_rate_hz"])
            self.pub_truth = self.create_publisher(
                Odometry, "sim/truth", reliable(depth_for(self._truth.truth_rate_hz)))
            self._odom = Odometry()
            self._odom.header.frame_id = "odom"
            self._odom.child_frame_id = "base_link"

        self._published = 0
        self._expected_index = 0
        self._gaps = 0
        self._saturated = np.zeros(7, dtype=np.int64)
        self._window_start = time.monotonic()
        self._window_count = 0
        self._closed = False
        # Read again in the same tick only while the source is catching up (a full block).
        self._catch_up = max(2, 2 * math.ceil(rate * v["publish_period_s"]))
        self._start_source()
        self.get_logger().info(
            f"{v['backend']} source running at {self.source.rate_hz:g} Hz "
            f"(board {self.board.board_id}: {self.board_path})"
        )
        self.create_timer(v["publish_period_s"], self._on_tick)
        self.create_timer(v["diagnostics_period_s"], self._on_diagnostics)

    def _start_source(self) -> None:
        ros_now_ns = self.get_clock().now().nanoseconds
        start_s = self.values["sim_start_time_s"]
        if start_s <= 0.0:
            self.source.start(ros_now_ns)
            return
        if not isinstance(self.source, SimSource):
            self.get_logger().warning("sim_start_time_s applies to backend sim only; ignored")
            self.source.start(ros_now_ns)
            return
        t0_ns = round(start_s * 1e9)
        lag_s = (ros_now_ns - t0_ns) / 1e9
        if lag_s > MAX_START_LAG_S:
            raise ConfigError(
                f"parameter 'sim_start_time_s' ({start_s:.3f}) is {lag_s:.1f} s in the past "
                f"(more than {MAX_START_LAG_S:g} s): give a time ahead of the start, or 0.0"
            )
        # Sample 0 becomes due when the ROS clock reaches t0 (same instant on the monotonic clock).
        self.source.start(t0_ns, mono0_ns=self.source.now_ns() + (t0_ns - ros_now_ns))

    def _on_tick(self) -> None:
        while True:
            block = self.source.read()
            if block is None:
                return
            self._publish(block)
            if len(block) < self._catch_up:
                return

    def _publish(self, block: DaqBlock) -> None:
        if block.first_index != self._expected_index:
            self._gaps += block.first_index - self._expected_index
        self._expected_index = block.first_index + len(block)
        self._saturated += self.board.saturated(block.volts).sum(axis=0)
        accel, rate, temp = self.board.volts_to_imu(block.volts)
        a_l = accel.tolist()
        w_l = rate.tolist()
        T_l = temp.tolist()
        t_l = block.t_ns.tolist()
        imu, tmsg = self._imu, self._temp
        stamp_i, stamp_t = imu.header.stamp, tmsg.header.stamp
        la, av = imu.linear_acceleration, imu.angular_velocity
        pub_imu, pub_temp = self.pub_imu.publish, self.pub_temp.publish
        for t_ns, a, w, T in zip(t_l, a_l, w_l, T_l, strict=True):
            sec, nsec = divmod(t_ns, 1_000_000_000)
            stamp_i.sec = sec
            stamp_i.nanosec = nsec
            la.x, la.y, la.z = a
            av.x, av.y, av.z = w
            pub_imu(imu)
            stamp_t.sec = sec
            stamp_t.nanosec = nsec
            tmsg.temperature = T
            pub_temp(tmsg)
        self._published += len(t_l)
        self._window_count += len(t_l)
        if self._truth is not None:
            tb = self._truth.block(block.first_index, len(block))
            if tb is not None:
                self._publish_truth(tb, block)

    def _publish_truth(self, tb: TruthBlock, block: DaqBlock) -> None:
        odom = self._odom
        stamp = odom.header.stamp
        pose, twist = odom.pose.pose, odom.twist.twist
        p, q, lin, ang = pose.position, pose.orientation, twist.linear, twist.angular
        stamps = block.t_ns[tb.index - block.first_index].tolist()
        rows = zip(stamps, tb.pos_n_m.tolist(), tb.quat_nb_xyzw.tolist(),
                   tb.vel_b_m_s.tolist(), tb.rate_b_rad_s.tolist(), strict=True)
        for t_ns, pos, quat, vel, w in rows:
            stamp.sec, stamp.nanosec = divmod(t_ns, 1_000_000_000)
            p.x, p.y, p.z = pos
            q.x, q.y, q.z, q.w = quat
            lin.x, lin.y, lin.z = vel
            ang.x, ang.y, ang.z = w
            self.pub_truth.publish(odom)

    def _on_diagnostics(self) -> None:
        now = time.monotonic()
        dt = max(now - self._window_start, 1e-9)
        measured = self._window_count / dt
        self._window_start, self._window_count = now, 0
        st = self.source.stats()
        level, msg = OK, "running"
        if st.last_error:
            level, msg = ERROR, st.last_error
        elif st.overruns or self._gaps:
            level, msg = WARN, f"{st.overruns} overrun(s), {self._gaps} sample(s) lost"
        elif self._saturated.any():
            level, msg = WARN, "saturated samples"
        values: dict[str, object] = {
            "backend": self.source.backend,
            "rate_hz_configured": self.values["rate_hz"],
            "rate_hz_actual": self.source.rate_hz,
            "rate_hz_measured": round(measured, 2),
            "samples_published": self._published,
            "overruns": st.overruns,
            "dropped_samples": max(st.dropped_samples, self._gaps),
            "board_file": str(self.board_path),
        }
        for k, name in enumerate(CHANNEL_NAMES):
            values[f"saturated_{name}"] = int(self._saturated[k])
        self.diag.publish(level, msg, values)

    def close(self) -> None:
        if not self._closed:
            self._closed = True
            self.source.stop()


def main(args: list[str] | None = None) -> None:
    sys.exit(run_node(lambda: DaqNode(), "daq_node", args))
