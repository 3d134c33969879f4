"""``strapdown_node``: the navigation core on ROS (thin node; the maths is in :mod:`.core`).

Subscribes ``imu/data_raw`` (sensor_msgs/Imu) and ``imu/temperature`` (sensor_msgs/Temperature);
publishes ``ins/odom`` (nav_msgs/Odometry: odom → base_link, pose in ENU, twist in base_link),
``imu/data`` (sensor_msgs/Imu, compensated and bias-corrected, with the orientation),
``ins/attitude`` (geometry_msgs/Vector3Stamped: bank, pitch, heading in the paper's convention),
``/tf`` (``odom_frame`` → ``base_frame`` at every ``ins/odom``; ``publish_tf``), ``/tf_static``
(``base_frame`` → ``imu_frame``, the ``mounting``) and ``/diagnostics``; serves
``ins/initialize``, ``ins/set_righting`` and ``ins/reset`` (INTERFACE.md). Every output is
stamped with the stamp of the IMU sample it belongs to.

Data path (for latency and CPU): the subscriptions take the CDR bytes (``raw``); each executor
dispatch takes every sample already waiting (temperature first), decodes them together with
:mod:`ins_nav_core.cdr`, runs them through :meth:`NavCore.add_imu_block` (the compiled loop
``ins replay`` uses) and publishes the outputs as CDR bytes from the same templates as ``ins
replay``. Temperatures apply by stamp (:class:`ins_nav_core.core.TemperatureHold`): a sample
whose stamp is beyond the newest temperature stamp is held at most ``temperature_sync_wait_s``
(steady clock; a timer releases it) for the temperature of its stamp, so the solution does not
depend on the arrival order of the two topics. The message conversions ``to_odometry``,
``to_imu``, ``to_attitude`` (:mod:`.ros_msgs`) are the reference the templates are tested against
(``tests/nav/test_cdr.py``).
"""

from __future__ import annotations

import sys
import threading
import time
from typing import Any

import numpy as np
from geometry_msgs.msg import TwistWithCovarianceStamped, Vector3Stamped
from nav_msgs.msg import Odometry
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup, ReentrantCallbackGroup
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.task import Future
from sensor_msgs.msg import Imu, NavSatFix, Temperature
from std_srvs.srv import SetBool, Trigger

from ins_common.config import config_path
from ins_common.errors import ConfigError
from ins_common.ros.diagnostics import DiagnosticsPublisher
from ins_common.ros.params import declare_parameters
from ins_common.ros.qos import best_effort, latched, no_publisher_events, reliable
from ins_common.ros.runner import run_node
from ins_common.ros.take import InputLoss, take_waiting, take_waiting_with_info
from ins_nav_core import cdr
from ins_nav_core.core import NavBlock, NavPhase
from ins_nav_core.gps_msgs import fix_from_msg, velocity_from_msg
from ins_nav_core.hold import TemperatureHold
from ins_nav_core.mounting import Frames, TfEncoder
from ins_nav_core.nav_status import WARN, navigation_status
from ins_nav_core.outputs import FrameTable, OutputStage, TopicRates
from ins_nav_core.params import PACKAGE, PARAMS, build_core
from ins_nav_core.ros_msgs import to_attitude, to_imu, to_odometry
from ins_nav_core.step import warm_up

__all__ = [
    "EXECUTOR", "EXECUTOR_THREADS", "PARAMS", "StrapdownNode", "build_core", "main", "to_attitude",
    "to_imu", "to_odometry",
]

_DRAIN_MAX = 500  # samples integrated per executor dispatch at most


class StrapdownNode(Node):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__("strapdown_node", **kwargs)
        self.params = declare_parameters(
            self, PARAMS, config_path(PACKAGE, "strapdown_node.yaml")
        )
        p = self.params
        self.core = build_core(p)
        self._lock = threading.Lock()
        self._data_timeout_s = float(p["data_timeout_s"])
        self._last_sample_wall = 0.0
        self._gps_frame = "gps"
        self.frames = fr = Frames.from_params(p)
        self._out = OutputStage(fr.odom, fr.base, int(p["publish_every"]),
                                float(p["fix_rate_hz"]), imu_frame=fr.imu,
                                mounting=fr.mounting, publish_tf=fr.publish_tf,
                                rates=TopicRates.from_params(p))
        self._hold = TemperatureHold(self.core, float(p["temperature_sync_wait_s"]))
        self._frames = FrameTable()
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        warm_up()  # compile or load the compiled loop now, not on the first sample
        depth = int(p["queue_depth"])
        sub_qos = best_effort(depth) if p["best_effort"] else reliable(depth)
        data_group = MutuallyExclusiveCallbackGroup()
        quiet = no_publisher_events()  # fewer handlers per executor wake-up (ins_common.ros.qos)
        service_group = ReentrantCallbackGroup()
        self.pub_odom = self.create_publisher(Odometry, "ins/odom", reliable(depth),
                                              event_callbacks=quiet)
        self.pub_imu = self.create_publisher(Imu, "imu/data", reliable(depth),
                                             event_callbacks=quiet)
        self.pub_att = self.create_publisher(Vector3Stamped, "ins/attitude", reliable(depth),
                                             event_callbacks=quiet)
        self.pub_fix = self.create_publisher(NavSatFix, "ins/fix", reliable(100),
                                             event_callbacks=quiet)
        self.pub_datum = self.create_publisher(NavSatFix, "ins/datum", latched(),
                                               event_callbacks=quiet)
        self.pub_tf: Any = None
        if fr.publish_tf:
            self._start_tf(fr, depth)
        self._fix_sub = self.create_subscription(NavSatFix, "gps/fix", self._on_gps_fix,
                                                 reliable(50), callback_group=data_group)
        self._vel_sub = self.create_subscription(TwistWithCovarianceStamped, "gps/vel",
                                                 self._on_gps_vel, reliable(50),
                                                 callback_group=data_group)
        self._imu_loss = InputLoss()  # samples that never reached the core (counted, reported)
        self._imu_sub = self.create_subscription(Imu, "imu/data_raw", self._on_imu, sub_qos,
                                                 callback_group=data_group, raw=True,
                                                 event_callbacks=self._imu_loss.event_callbacks())
        self._temp_sub = self.create_subscription(
            Temperature, "imu/temperature", self._on_temperature, sub_qos,
            callback_group=data_group, raw=True)
        self.create_service(Trigger, "ins/initialize", self._srv_initialize,
                            callback_group=service_group)
        self.create_service(SetBool, "ins/set_righting", self._srv_set_righting,
                            callback_group=service_group)
        self.create_service(Trigger, "ins/reset", self._srv_reset, callback_group=service_group)
        self.diag = DiagnosticsPublisher(self, f"strapdown:{fr.imu}", part="navigation")
        self.create_timer(float(p["diagnostics_period_s"]), self._publish_diagnostics,
                          callback_group=data_group)
        wait = float(p["temperature_sync_wait_s"])
        if wait > 0:  # releases held samples when no more messages come (steady clock)
            self.create_timer(max(0.002, wait / 4), self._release_held,
                              callback_group=data_group, clock=self._steady)
        self.get_logger().info(
            f"strapdown_node: mechanisation {p['mechanisation']}, righting {p['righting']}, "
            f"init {p['init_mode']} over {p['init_duration_s']} s"
            + (" (auto)" if p["auto_initialize"] else " (waiting for ins/initialize)")
        )

    def _start_tf(self, fr: Frames, depth: int) -> None:
        """``/tf`` and ``/tf_static`` with tf2's QoS (``tf2_ros.TransformBroadcaster``: reliable,
        volatile; ``StaticTransformBroadcaster``: reliable, transient local, depth 1); the static
        mounting is sent once, latched. ``/tf`` goes out with every ``ins/odom`` and keeps the
        same history (``queue_depth``; tf2's 100 lost transforms to a recorder stalled for
        50 ms at 2 kHz in the soak)."""
        try:
            from tf2_msgs.msg import TFMessage
        except ImportError:
            raise ConfigError("publish_tf is true but tf2_msgs is not installed (on a ROS "
                              "install: apt install ros-jazzy-tf2-msgs; here: bash "
                              "scripts/setup.sh builds it); or set publish_tf:=false") from None
        self.pub_tf = self.create_publisher(TFMessage, "/tf", reliable(depth),
                                            event_callbacks=no_publisher_events())
        self.pub_tf_static = self.create_publisher(TFMessage, "/tf_static", latched(1),
                                                   event_callbacks=no_publisher_events())
        stamp = self.get_clock().now().nanoseconds
        m = fr.mounting
        self.pub_tf_static.publish(TfEncoder(fr.base, fr.imu).encode_one(
            stamp, m.translation_m, m.quat_bi))

    # ------------------------------------------------------------------ data
    @staticmethod
    def _take(sub: Any) -> Any:
        """One more message already waiting for ``sub`` (None when its queue is empty)."""
        return take_waiting(sub)

    def _on_imu(self, data: bytes) -> None:
        """Integrate this sample and every sample already waiting (one executor dispatch per
        batch instead of per sample: the executor's per-callback overhead would otherwise limit
        the node to a few hundred samples per second). Waiting temperature samples are handed
        to the core first; the core applies each by its stamp. One argument (the EventsExecutor
        cannot call a callback with the message info, :mod:`ins_common.ros.executors`): this
        sample counts as seen without its sequence number, the drained ones with theirs."""
        temps: list[bytes] = []
        while (tm := self._take(self._temp_sub)) is not None:
            temps.append(tm)
        # GPS messages waiting now: handed in after the IMU samples drained below are in the
        # hold (so none looks ahead of the IMU received) and before they are navigated; each
        # applies at its stamp (a late one by a roll-back), whatever the order.
        gps: list[Any] = []
        while (fx := self._take(self._fix_sub)) is not None:
            gps.append(fx)
        while (vl := self._take(self._vel_sub)) is not None:
            gps.append(vl)
        datas = [data]
        self._imu_loss.seen(None)
        for _ in range(_DRAIN_MAX):
            got = take_waiting_with_info(self._imu_sub)
            if got is None:
                break
            datas.append(got[0])
            self._imu_loss.seen(got[1])
        self._process_imu(datas, self._decode_temperatures(temps) if temps else [], gps)

    def _process_imu(self, datas: list[bytes], temps: list[tuple[int, float]],
                     gps: list[Any] | None = None) -> None:
        dec = cdr.decode_imu_any(datas)
        tags = self._frames.tags(dec)
        now = self._steady.now().nanoseconds
        with self._lock:
            self._last_sample_wall = time.monotonic()
            for t_temp, temp_c in temps:
                self._hold.add_temperature(t_temp, temp_c, now)
            self._hold.add_imu(dec.t_ns, dec.imu, tags, now)
        for msg in gps or []:
            if isinstance(msg, NavSatFix):
                self._on_gps_fix(msg)
            else:
                self._on_gps_vel(msg)
        self._release(now)

    def _release_held(self) -> None:
        if self._hold.held:
            self._release(self._steady.now().nanoseconds)

    def _release(self, now: int) -> None:
        with self._lock:
            before = self.core.last_event
            runs = self._hold.release(now)
            event = self.core.last_event
        if event != before and event:
            self.get_logger().info(event)
        for tags, blk in runs:
            self._publish(tags, blk)

    def _publish(self, tags: np.ndarray, blk: NavBlock) -> None:
        names = self._frames.names
        enc = self._out.encode(blk, [names[f] for f in tags.tolist()])
        if enc.aligned:  # every topic at the same solutions
            for i in range(len(enc.odom)):
                self.pub_odom.publish(enc.odom[i])
                self.pub_imu.publish(enc.imu[i])
                self.pub_att.publish(enc.attitude[i])
                if enc.tf:
                    self.pub_tf.publish(enc.tf[i])
        else:  # per-topic rates
            for i in range(len(enc.odom)):
                self.pub_odom.publish(enc.odom[i])
                if enc.tf:
                    self.pub_tf.publish(enc.tf[i])
            for data in enc.imu:
                self.pub_imu.publish(data)
            for data in enc.attitude:
                self.pub_att.publish(data)
        for topic, _, msg in self._out.gps_messages(blk, enc.index, self.core.aiding.datum,
                                                    self._gps_frame):
            (self.pub_datum if topic == "ins/datum" else self.pub_fix).publish(msg)

    def _on_gps_fix(self, msg: NavSatFix) -> None:
        self._gps_frame = msg.header.frame_id or self._gps_frame
        with self._lock:
            self.core.add_gps_fix(fix_from_msg(msg))

    def _on_gps_vel(self, msg: TwistWithCovarianceStamped) -> None:
        with self._lock:
            self.core.add_gps_velocity(velocity_from_msg(msg))

    def _on_temperature(self, data: bytes) -> None:
        datas = [data]
        while (tm := self._take(self._temp_sub)) is not None:
            datas.append(tm)
        samples = self._decode_temperatures(datas)
        now = self._steady.now().nanoseconds
        with self._lock:
            for t_ns, temp_c in samples:
                self._hold.add_temperature(t_ns, temp_c, now)
        self._release(now)

    @staticmethod
    def _decode_temperatures(datas: list[bytes]) -> list[tuple[int, float]]:
        dec = cdr.decode_temperature_any(datas)
        return list(zip(dec.t_ns.tolist(), dec.temp_c.tolist(), strict=True))

    def _publish_diagnostics(self) -> None:
        with self._lock:
            level, message, st = navigation_status(self.core)
        self._imu_loss.refresh(self._imu_sub)
        st.update(self._out.sent_counts())  # "outputs" counts solutions, these messages
        st["imu_input_lost"] = self._imu_loss.total
        st["imu_lost_events"], st["imu_sequence_gaps"] = (self._imu_loss.lost_events,
                                                          self._imu_loss.gaps)
        if self._imu_loss.total:
            level = WARN
            message += (f"; {self._imu_loss.total} imu/data_raw samples lost before the node "
                        "(queue_depth too small for a stall?)")
        self.diag.publish(level, message, st)

    # ------------------------------------------------------------------ services
    async def _sleep(self, seconds: float) -> None:
        """Wait without holding an executor thread (a one-shot timer completes a future)."""
        fut: Future = Future()
        timer: Any = None

        def fire() -> None:
            timer.cancel()
            if not fut.done():
                fut.set_result(True)

        timer = self.create_timer(seconds, fire)
        try:
            await fut
        finally:
            self.destroy_timer(timer)

    async def _srv_initialize(
        self, req: Trigger.Request, resp: Trigger.Response
    ) -> Trigger.Response:
        """Answers once the window is done (a coroutine: the node keeps integrating meanwhile,
        also on a single-threaded executor)."""
        with self._lock:
            ok, why = self.core.request_initialize()
            gen = self.core.init_generation
            self._last_sample_wall = time.monotonic()
        if not ok:
            resp.success, resp.message = False, why
            return resp
        while True:
            await self._sleep(0.02)
            with self._lock:
                core = self.core
                if core.init_generation != gen:
                    res = core.last_init
                    resp.success = bool(res and res.ok)
                    resp.message = res.reason if res else "initialisation ended"
                    return resp
                if core.phase is not NavPhase.INITIALISING:
                    resp.success, resp.message = False, "initialisation aborted by ins/reset"
                    return resp
                if time.monotonic() - self._last_sample_wall > self._data_timeout_s:
                    core.reset()
                    resp.success = False
                    resp.message = (f"data stopped: no imu/data_raw for {self._data_timeout_s} s "
                                    "during initialisation")
                    return resp

    def _srv_set_righting(
        self, req: SetBool.Request, resp: SetBool.Response
    ) -> SetBool.Response:
        with self._lock:
            self.core.set_righting(bool(req.data))
        resp.success = True
        resp.message = f"righting {'on' if req.data else 'off'}"
        return resp

    def _srv_reset(self, req: Trigger.Request, resp: Trigger.Response) -> Trigger.Response:
        with self._lock:
            self.core.reset()
        resp.success = True
        resp.message = "navigation dropped; waiting for ins/initialize"
        return resp


#: Executor of the shipped node (:mod:`ins_common.ros.executors`): one thread, rclpy's
#: SingleThreadedExecutor. Every callback of this node is short (ins/initialize waits as a
#: coroutine), and rclpy's MultiThreadedExecutor added 2–50 ms (p50) of dispatch latency between
#: a sample's arrival and its ins/odom (bench/bench_nav.py, live latency). The C++
#: EventsExecutor runs this node too (``INS_ROS_EXECUTOR=events``; the one-argument callbacks
#: are for it) but is not the default: it deadlocks a process in which another thread
#: publishes (tests/test_ros_executors.py), which a node composed into a user's process cannot
#: rule out. The node tests run it the same way (tests/nav/rosnav.py).
EXECUTOR = "single"
EXECUTOR_THREADS = 1


def main(args: list[str] | None = None) -> None:
    sys.exit(run_node(lambda: StrapdownNode(), "strapdown_node", args,
                      threads=EXECUTOR_THREADS, executor_kind=EXECUTOR))


if __name__ == "__main__":
    main()
