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
them in a batch (one read per tick, more only while the source catches up after a stall, so a
sample arrives within about one period of its stamp); stamps are the sample clock
(``t0 + n / rate``), never the publish time. A batch is serialised at once
(``cdr.BatchEncoder``, byte-identical to rclpy's serialisation of the same messages) and
published as serialised messages: per sample only the publish calls are left in Python.

Time origin: ``t0`` is the ROS time at start, or, for the simulated board,
``sim_start_time_s`` when it is set (> 0): simulated time t = 0 is then that ROS time (epoch
seconds), sample n is stamped ``sim_start_time_s + n / rate`` and is published once that time has
come, so another simulator (the simulated GPS receiver) can run on the same timeline. A start
time already in the past (a node that was slow to start on a loaded machine) is never refused:
the samples due since then are published at up to ``MAX_CATCH_UP_FACTOR`` times real time (and
at most ``MAX_CATCH_UP_BURST_S`` of them at once), so the timeline and every sample are kept and
the burst is bounded; the lag is logged and
``/diagnostics`` reports ``start_lag_s`` and ``backlog_s`` (WARN while catching up).
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message
from sensor_msgs.msg import Imu, Temperature
from std_msgs.msg import String

from ins_common.config import config_path
from ins_common.errors import ConfigError
from ins_common.ros.diagnostics import ERROR, OK, WARN, DiagnosticsPublisher
from ins_common.ros.params import Param, declare_parameters
from ins_common.ros.qos import depth_for, reliable
from ins_common.ros.runner import run_node
from ins_daq_driver.board import CHANNEL_NAMES, Board, load_board
from ins_daq_driver.cdr import BatchEncoder, locate
from ins_daq_driver.sim_source import SimSource
from ins_daq_driver.sim_truth import TruthBlock, TruthTap
from ins_daq_driver.source import DaqBlock, DaqSource
from ins_sim.trajectory import SCENARIOS, make_trajectory

__all__ = ["MAX_CATCH_UP_BURST_S", "MAX_CATCH_UP_FACTOR", "MAX_START_LAG_S", "PARAMS", "DaqNode",
           "main"]

PACKAGE = "ins_daq_driver"
#: A ``sim_start_time_s`` further in the past than this is logged as a late start, s.
MAX_START_LAG_S = 0.5
#: Catching up (a late start, a stalled process): at most this many times real time ...
MAX_CATCH_UP_FACTOR = 4.0
#: ... and at most this much data at once (plus one source block), s.
MAX_CATCH_UP_BURST_S = 1.0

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


Setter = Callable[[Any, Any], None]


def batch_encoder(make: Callable[[], Any], fields: dict[str, tuple[Setter, Any, str, int]]
                  ) -> BatchEncoder:
    """A :class:`BatchEncoder` for the messages ``make()`` returns, whose fields ``name`` are
    set by ``setter(msg, value)``; ``value`` is a sentinel used to find the field's offset (for
    a vector, its first component: the others follow it, ``count`` values of ``dtype``)."""
    template = serialize_message(make())
    marked: dict[str, bytes] = {}
    sentinels: dict[str, bytes] = {}
    for name, (setter, value, dtype, _count) in fields.items():
        msg = make()
        setter(msg, value)
        marked[name] = serialize_message(msg)
        sentinels[name] = np.array(value, dtype=dtype).tobytes()
    offsets = locate(template, marked, sentinels)
    return BatchEncoder(template, {name: (offsets[name], dtype, count)
                                   for name, (_s, _v, dtype, count) in fields.items()})


def _set_sec(m: Any, v: Any) -> None:
    m.header.stamp.sec = v


def _set_nanosec(m: Any, v: Any) -> None:
    m.header.stamp.nanosec = v


def _stamp_fields() -> dict[str, tuple[Setter, Any, str, int]]:
    # Sentinels: values that occur nowhere else in the message.
    return {"sec": (_set_sec, 0x5A3C1E0F, "<i4", 1),
            "nanosec": (_set_nanosec, 987_654_321, "<u4", 1)}


def imu_encoder(frame_id: str, accel_var: float, rate_var: float) -> BatchEncoder:
    """``imu/data_raw`` batches: fields sec, nanosec, accel (3), rate (3)."""

    def make() -> Imu:
        m = Imu()
        m.header.frame_id = frame_id
        m.orientation.w = 1.0
        m.orientation_covariance[0] = -1.0
        for i in (0, 4, 8):
            m.linear_acceleration_covariance[i] = accel_var
            m.angular_velocity_covariance[i] = rate_var
        return m

    def set_accel(m: Any, v: Any) -> None:
        m.linear_acceleration.x = v

    def set_rate(m: Any, v: Any) -> None:
        m.angular_velocity.x = v

    return batch_encoder(make, {**_stamp_fields(), "accel": (set_accel, 1.234567e-201, "<f8", 3),
                                "rate": (set_rate, 7.654321e-203, "<f8", 3)})


def temperature_encoder(frame_id: str, variance: float) -> BatchEncoder:
    """``imu/temperature`` batches: fields sec, nanosec, temperature."""

    def make() -> Temperature:
        m = Temperature()
        m.header.frame_id = frame_id
        m.variance = variance
        return m

    def set_temp(m: Any, v: Any) -> None:
        m.temperature = v

    return batch_encoder(make, {**_stamp_fields(),
                                "temperature": (set_temp, 3.14159e-205, "<f8", 1)})


def truth_encoder() -> BatchEncoder:
    """``sim/truth`` batches (Odometry odom → base_link, covariances zero: truth is exact):
    fields sec, nanosec, pose (position x, y, z and orientation x, y, z, w), twist (linear,
    angular)."""

    def make() -> Odometry:
        m = Odometry()
        m.header.frame_id = "odom"
        m.child_frame_id = "base_link"
        m.pose.pose.orientation.w = 1.0
        return m

    def set_pose(m: Any, v: Any) -> None:
        m.pose.pose.position.x = v

    def set_twist(m: Any, v: Any) -> None:
        m.twist.twist.linear.x = v

    return batch_encoder(make, {**_stamp_fields(), "pose": (set_pose, 1.234567e-201, "<f8", 7),
                                "twist": (set_twist, 7.654321e-203, "<f8", 6)})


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

        # Constant fields (frame, covariances) are in the encoders' templates.
        self._enc_imu = imu_encoder(v["frame_id"], v["linear_acceleration_stddev"] ** 2,
                                    v["angular_velocity_stddev"] ** 2)
        self._enc_temp = temperature_encoder(v["frame_id"], v["temperature_stddev"] ** 2)
        # Volts safely inside these bounds are not at the lowest / highest ADC code.
        self._v_lo = self.board.v_min + 1.5 * self.board.lsb_v
        self._v_hi = self.board.v_min + (self.board.max_code - 1.5) * self.board.lsb_v

        self._truth: TruthTap | None = None
        if isinstance(self.source, SimSource) and v["sim_truth_rate_hz"] > 0.0:
            self._truth = TruthTap(make_trajectory(v["sim_scenario"]).sample,
                                   self.source.rate_hz, v["sim_truth_rate_hz"])
            self.pub_truth = self.create_publisher(
                Odometry, "sim/truth", reliable(depth_for(self._truth.truth_rate_hz)))
            self._enc_truth = truth_encoder()

        self._published = 0
        self._expected_index = 0
        self._gaps = 0
        self._saturated = np.zeros(7, dtype=np.int64)
        self._window_start = time.monotonic()
        self._window_count = 0
        self._closed = False
        # Read again in the same tick only while the source is catching up (a full block), and
        # then no faster than MAX_CATCH_UP_FACTOR x real time (see _on_tick).
        self._catch_up = max(2, 2 * math.ceil(rate * v["publish_period_s"]))
        self._last_tick = time.monotonic()
        self._credit = 0.0
        self._start_lag_s = 0.0
        self._start_source()
        self.get_logger().info(
            f"{v['backend']} source running at {self.source.rate_hz:g} Hz "
            f"(board {self.board.board_id}: {self.board_path})"
        )
        self.create_timer(v["publish_period_s"], self._on_tick)
        self.create_timer(v["diagnostics_period_s"], self._on_diagnostics)

    def _start_source(self) -> None:
        self._start_at_ns = 0  # ROS time of sample 0 when it lies ahead (sim_start_time_s)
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
            # Slow to start (a loaded machine): keep the timeline, publish the backlog bounded.
            self._start_lag_s = lag_s
            self.get_logger().warning(
                f"started {lag_s:.1f} s after sim_start_time_s: publishing the "
                f"{math.floor(lag_s * self.values['rate_hz'])} samples due since then at up to "
                f"{MAX_CATCH_UP_FACTOR:g}x real time")
        # Sample 0 becomes due when the ROS clock reaches t0 (same instant on the monotonic clock).
        self._start_at_ns = t0_ns
        self.source.start(t0_ns, mono0_ns=self.source.now_ns() + (t0_ns - ros_now_ns))

    def _on_tick(self) -> None:
        # A token bucket: MAX_CATCH_UP_FACTOR x real time of samples, at most
        # MAX_CATCH_UP_BURST_S of them at once (plus one source block).
        now = time.monotonic()
        rate = self.source.rate_hz
        self._credit = min(self._credit + MAX_CATCH_UP_FACTOR * rate * (now - self._last_tick),
                           MAX_CATCH_UP_BURST_S * rate)
        self._last_tick = now
        while self._credit > 0:
            block = self.source.read()
            if block is None:
                return
            self._publish(block)
            self._credit -= len(block)
            if len(block) < self._catch_up:
                return

    def _publish(self, block: DaqBlock) -> None:
        if block.first_index != self._expected_index:
            self._gaps += block.first_index - self._expected_index
        n = len(block)
        self._expected_index = block.first_index + n
        volts = block.volts
        if volts.min() < self._v_lo or volts.max() > self._v_hi:
            self._saturated += self.board.saturated(volts).sum(axis=0)
        accel, rate, temp = self.board.volts_to_imu(volts)
        sec, nanosec = np.divmod(block.t_ns, 1_000_000_000)
        imu_b = self._enc_imu.encode({"sec": sec, "nanosec": nanosec, "accel": accel,
                                      "rate": rate}, n)
        temp_b = self._enc_temp.encode({"sec": sec, "nanosec": nanosec, "temperature": temp}, n)
        pub_imu, pub_temp = self.pub_imu.publish, self.pub_temp.publish
        for bi, bt in zip(imu_b, temp_b, strict=True):
            pub_imu(bi)
            pub_temp(bt)
        self._published += n
        self._window_count += n
        if self._truth is not None:
            tb = self._truth.block(block.first_index, n)
            if tb is not None:
                self._publish_truth(tb, block)

    def _publish_truth(self, tb: TruthBlock, block: DaqBlock) -> None:
        sec, nanosec = np.divmod(block.t_ns[tb.index - block.first_index], 1_000_000_000)
        pose = np.concatenate([tb.pos_n_m, tb.quat_nb_xyzw], axis=1)
        twist = np.concatenate([tb.vel_b_m_s, tb.rate_b_rad_s], axis=1)
        for data in self._enc_truth.encode({"sec": sec, "nanosec": nanosec, "pose": pose,
                                            "twist": twist}, len(tb)):
            self.pub_truth.publish(data)

    def _on_diagnostics(self) -> None:
        now = time.monotonic()
        dt = max(now - self._window_start, 1e-9)
        measured = self._window_count / dt
        self._window_start, self._window_count = now, 0
        st = self.source.stats()
        due = getattr(self.source, "due", None)
        backlog_s = (due() / self.source.rate_hz) if callable(due) else 0.0
        level, msg = OK, "running"
        if st.last_error:
            level, msg = ERROR, st.last_error
        elif st.overruns or self._gaps:
            level, msg = WARN, f"{st.overruns} overrun(s), {self._gaps} sample(s) lost"
        elif self._saturated.any():
            level, msg = WARN, "saturated samples"
        elif backlog_s > 0.5:
            level, msg = WARN, f"catching up: {backlog_s:.1f} s behind"
        elif self._published == 0 and self._start_at_ns > self.get_clock().now().nanoseconds:
            msg = "waiting for sim_start_time_s"
        values: dict[str, object] = {
            "backend": self.source.backend,
            "rate_hz_configured": self.values["rate_hz"],
            "rate_hz_actual": self.source.rate_hz,
            "rate_hz_measured": round(measured, 2),
            "samples_published": self._published,
            "overruns": st.overruns,
            "dropped_samples": max(st.dropped_samples, self._gaps),
            "board_file": str(self.board_path),
            "start_lag_s": round(self._start_lag_s, 3),
            "backlog_s": round(backlog_s, 3),
        }
        for k, name in enumerate(CHANNEL_NAMES):
            values[f"saturated_{name}"] = int(self._saturated[k])
        self.diag.publish(level, msg, values)

    def close(self) -> None:
        if not self._closed:
            self._closed = True
            self.source.stop()


def main(args: list[str] | None = None) -> None:
    # The default two-thread executor. A single-threaded one saved about 1.5 % CPU at 300 Hz;
    # its 2 kHz arrival p99 in bench_daq (111, 351 ms) was worse than the two-thread runs then
    # (20, 22 ms) but within their scatter later (107 ms) on the shared machine: not adopted.
    sys.exit(run_node(lambda: DaqNode(), "daq_node", args))
