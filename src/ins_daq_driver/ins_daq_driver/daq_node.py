"""``daq_node``: the sensor board on ROS (thin node; the work is in board, sources, chain).

Publishes (INTERFACE.md): ``imu/data_raw`` (sensor_msgs/Imu, imu_link, SI, uncompensated,
``orientation_covariance[0] = -1``), ``imu/temperature`` (sensor_msgs/Temperature, °C),
``/diagnostics``, and ``imu/board_calibration`` (std_msgs/String, reliable, transient-local,
depth 1): the text of the board file the conversion used, so a recording can be turned back into
raw ADC codes (``board.si_to_ticks``) and re-converted with another calibration.

With ``backend: sim`` it also publishes ``sim/truth`` (nav_msgs/Odometry, ``odom`` →
``base_link``, reliable) at ``sim_truth_rate_hz``: the truth the board was simulated from, at
IMU sample instants and with those samples' stamps (see ``sim_truth``).

Samples go out within ``latency_budget_s`` of their stamps: a publisher thread ticks on the
sample clock, every ``k`` samples, the largest batch the budget allows
(:mod:`ins_daq_driver.pacing`: 300 Hz and 2 ms, a tick per sample; 2 kHz, 4 samples) — a thread
rather than a timer because an rclpy executor wake-up costs more than the tick's work (see
``_pace``); a source error in it stops the node through the executor as before. Each tick
takes what the source has made available (more only while it catches up after a stall); stamps
are the sample clock (``t0 + n / rate``), never the publish time. ``imu/temperature`` goes out
at ``temperature_rate_hz``: the temperature of every m-th sample (m = rate_hz /
temperature_rate_hz, by sample index, same stamp), published just before that IMU sample. A
batch is serialised at once (:class:`ins_common.cdr.Encoder`, the templates in
:mod:`ins_daq_driver.encoders`) and published as serialised messages: per sample only the
publish calls are left in Python. ``/diagnostics`` (``diagnostics_period_s``, 1 Hz) also says
how late the ticks came against the sample clock.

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
import threading
import time
from typing import Any

import numpy as np
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import Imu, Temperature
from std_msgs.msg import String

from ins_common.config import config_path
from ins_common.errors import ConfigError, InsError
from ins_common.ros.diagnostics import ERROR, OK, WARN, DiagnosticsPublisher
from ins_common.ros.params import declare_parameters
from ins_common.ros.qos import depth_for, no_publisher_events, reliable
from ins_common.ros.runner import run_node
from ins_daq_driver.board import CHANNEL_NAMES, load_board
from ins_daq_driver.encoders import imu_encoder, temperature_encoder, truth_encoder
from ins_daq_driver.pacing import Pacing
from ins_daq_driver.params import PACKAGE, PARAMS, make_source, resolve_board_file
from ins_daq_driver.sim_source import SimSource
from ins_daq_driver.sim_truth import TruthBlock, TruthTap
from ins_daq_driver.source import DaqBlock, DaqSource
from ins_sim.trajectory import make_trajectory

__all__ = ["MAX_CATCH_UP_BURST_S", "MAX_CATCH_UP_FACTOR", "MAX_START_LAG_S", "PARAMS", "DaqNode",
           "main"]

#: The longest ``wait_for_subscribers`` holds the first sample, s.
WAIT_FOR_SUBSCRIBERS_MAX_S = 10.0
#: A ``sim_start_time_s`` further in the past than this is logged as a late start, s.
MAX_START_LAG_S = 0.5
#: Catching up (a late start, a stalled process): at most this many times real time ...
MAX_CATCH_UP_FACTOR = 4.0
#: ... and at most this much data at once (plus one source block), s.
MAX_CATCH_UP_BURST_S = 1.0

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
        quiet = no_publisher_events()  # fewer handlers per executor wake-up (ins_common.ros.qos)
        self.pub_imu = self.create_publisher(Imu, "imu/data_raw", qos, event_callbacks=quiet)
        self.pub_temp = self.create_publisher(Temperature, "imu/temperature", qos,
                                              event_callbacks=quiet)
        latched = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                             reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.pub_cal = self.create_publisher(String, "imu/board_calibration", latched,
                                             event_callbacks=quiet)
        self.pub_cal.publish(String(data=self.board.source_text))
        self.diag = DiagnosticsPublisher(self, hardware_id=f"{v['backend']}:{self.board.board_id}",
                                         part="acquisition")

        # Constant fields (frame, covariances) are in the encoders' templates.
        self._enc_imu = imu_encoder(v["frame_id"], v["linear_acceleration_stddev"] ** 2,
                                    v["angular_velocity_stddev"] ** 2)
        self._enc_temp = temperature_encoder(v["frame_id"], v["temperature_stddev"] ** 2)
        self._to_imu = self.board.imu_converter()
        # Volts safely inside these bounds are not at the lowest / highest ADC code.
        self._v_lo = self.board.v_min + 1.5 * self.board.lsb_v
        self._v_hi = self.board.v_min + (self.board.max_code - 1.5) * self.board.lsb_v

        self._truth: TruthTap | None = None
        if isinstance(self.source, SimSource) and v["sim_truth_rate_hz"] > 0.0:
            self._truth = TruthTap(make_trajectory(v["sim_scenario"]).sample,
                                   self.source.rate_hz, v["sim_truth_rate_hz"])
            self.pub_truth = self.create_publisher(
                Odometry, "sim/truth", reliable(depth_for(self._truth.truth_rate_hz)),
                event_callbacks=no_publisher_events())
            self._enc_truth = truth_encoder()

        self._published = 0
        self._temps_published = 0
        self._expected_index = 0
        self._gaps = 0
        self._saturated = np.zeros(7, dtype=np.int64)
        self._window_start = time.monotonic()
        self._window_count = 0
        self._closed = False
        self._last_tick = time.monotonic()
        self._credit = 0.0
        self._start_lag_s = 0.0
        self._start_source()
        rate = self.source.rate_hz  # as running (the NI card may round it)
        # Every temp_every-th sample (by sample index) also goes out on imu/temperature.
        self._temp_every = max(1, round(rate / v["temperature_rate_hz"]))
        self.pacing = Pacing(rate, v["latency_budget_s"])
        # Read again in the same tick only while the source is catching up (a full block), and
        # then no faster than MAX_CATCH_UP_FACTOR x real time (see _on_tick).
        self._catch_up = 2 * self.pacing.batch + 1
        self._late_min_ns = math.inf  # ticks against their instants, this diagnostics window
        self._late_max_ns = -math.inf
        self._wait_subs = int(v["wait_for_subscribers"])  # 0 once matched or given up
        self._wait_deadline = 0.0  # monotonic end of the wait, set at the first tick
        self._failure: InsError | None = None
        self._failed = self.create_guard_condition(self._raise_failure)
        self._stop = threading.Event()
        self._pacer = threading.Thread(target=self._pace, name="daq_pacer", daemon=True)
        self._pacer.start()
        self.get_logger().info(
            f"{v['backend']} source running at {rate:g} Hz, published in batches of "
            f"{self.pacing.batch} (board {self.board.board_id}: {self.board_path})"
        )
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

    def _sample_clock(self) -> tuple[SimSource, int] | None:
        """The source and when its sample 0 is due on its (steady) clock, if it says so."""
        src = self.source
        if isinstance(src, SimSource) and src.mono0_ns is not None:
            return src, src.mono0_ns
        return None

    def _pace(self) -> None:
        """The publisher thread: a tick at each instant of :mod:`ins_daq_driver.pacing` on the
        sample clock (or every period when the source has none), until close(). A thread, not a
        timer: an executor wake-up costs more than the tick's work (about 0.2 ms in rclpy's
        Python executor, two wake-ups per sample at 300 Hz)."""
        prev = 0
        period = self.pacing.period_ns
        try:
            while not self._stop.is_set():
                clock = self._sample_clock()
                now = time.monotonic_ns() if clock is None else clock[0].now_ns()
                if clock is not None:
                    target = self.pacing.first_tick_ns(max(now, prev + 1), clock[1])
                else:
                    target = prev + period if now - prev < 2 * period else now
                if target > now and self._stop.wait((target - now) / 1e9):
                    return
                prev = target
                late = (time.monotonic_ns() if clock is None else clock[0].now_ns()) - target
                self._late_min_ns = min(self._late_min_ns, late)
                self._late_max_ns = max(self._late_max_ns, late)
                self._on_tick()
        except InsError as exc:  # to the executor: the node stops with one line
            self._failure = exc
            self._failed.trigger()

    def _raise_failure(self) -> None:
        if self._failure is not None:
            raise self._failure

    def _subscribers_missing(self, now: float) -> bool:
        """``wait_for_subscribers``: True while the first sample is held for them."""
        if not self._wait_subs:
            return False
        if not self._wait_deadline:
            self._wait_deadline = now + WAIT_FOR_SUBSCRIBERS_MAX_S
        if self.pub_imu.get_subscription_count() >= self._wait_subs:
            self._wait_subs = 0
            return False
        if now < self._wait_deadline:
            return True
        self.get_logger().warning(
            f"imu/data_raw has {self.pub_imu.get_subscription_count()} of the "
            f"{self._wait_subs} subscribers waited for after {WAIT_FOR_SUBSCRIBERS_MAX_S:g} s: "
            "publishing anyway")
        self._wait_subs = 0
        return False

    def _on_tick(self) -> None:
        # A token bucket: MAX_CATCH_UP_FACTOR x real time of samples, at most
        # MAX_CATCH_UP_BURST_S of them at once (plus one source block).
        now = time.monotonic()
        if self._subscribers_missing(now):
            self._last_tick = now  # the backlog then goes out at the catch-up rate
            return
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
        accel, rate, temp = self._to_imu(volts)
        imu_b = self._enc_imu.encode(block.t_ns, {"linear_acceleration": accel,
                                                  "angular_velocity": rate})
        pub_imu = self.pub_imu.publish
        every = self._temp_every
        first = (-block.first_index) % every  # the block's first sample index that is k·every
        if every == 1 or first < n:
            # A temperature goes out before the IMU sample of the same stamp, so a subscriber
            # holding IMU samples for it has it when the sample arrives.
            k = np.arange(first, n, every)
            temp_b = self._enc_temp.encode(block.t_ns[k], {"temperature": temp[k]})
            pub_temp = self.pub_temp.publish
            at = k.tolist()
            j, nxt = 0, at[0]
            for i, bi in enumerate(imu_b):
                if i == nxt:
                    pub_temp(temp_b[j])
                    j += 1
                    nxt = at[j] if j < len(at) else -1
                pub_imu(bi)
            self._temps_published += len(at)
        else:
            for bi in imu_b:
                pub_imu(bi)
        self._published += n
        self._window_count += n
        if self._truth is not None:
            tb = self._truth.block(block.first_index, n)
            if tb is not None:
                self._publish_truth(tb, block)

    def _publish_truth(self, tb: TruthBlock, block: DaqBlock) -> None:
        t_ns = block.t_ns[tb.index - block.first_index]
        for data in self._enc_truth.encode(t_ns, {
                "position": tb.pos_n_m, "orientation": tb.quat_nb_xyzw,
                "linear": tb.vel_b_m_s, "angular": tb.rate_b_rad_s}):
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
        elif self._published == 0 and self._wait_subs:
            msg = f"waiting for {self._wait_subs} subscriber(s) of imu/data_raw"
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
            "temperatures_published": self._temps_published,
            "temperature_rate_hz": round(self.source.rate_hz / self._temp_every, 3),
            "batch_samples": self.pacing.batch,
            "publish_period_ms": round(self.pacing.period_s * 1e3, 3),
        }
        values.update(self._phase_report())
        for k, name in enumerate(CHANNEL_NAMES):
            values[f"saturated_{name}"] = int(self._saturated[k])
        self.diag.publish(level, msg, values)

    def _phase_report(self) -> dict[str, object]:
        """How late the ticks came after their instants over the last window, ms."""
        lo, hi = self._late_min_ns, self._late_max_ns
        self._late_min_ns, self._late_max_ns = math.inf, -math.inf
        if not math.isfinite(lo):
            return {}
        return {"tick_late_min_ms": round(lo / 1e6, 3), "tick_late_max_ms": round(hi / 1e6, 3)}

    def close(self) -> None:
        if not self._closed:
            self._closed = True
            self._stop.set()
            if self._pacer is not threading.current_thread():
                self._pacer.join(timeout=2.0)
            self.source.stop()


def main(args: list[str] | None = None) -> None:
    # The default two-thread executor. A single-threaded one saved about 1.5 % CPU at 300 Hz;
    # its 2 kHz arrival p99 in bench_daq (111, 351 ms) was worse than the two-thread runs then
    # (20, 22 ms) but within their scatter later (107 ms) on the shared machine: not adopted.
    sys.exit(run_node(lambda: DaqNode(), "daq_node", args))
