"""``strapdown_node``: the navigation core on ROS (thin node; the maths is in :mod:`.core`).

Subscribes ``imu/data_raw`` (sensor_msgs/Imu) and ``imu/temperature`` (sensor_msgs/Temperature);
publishes ``ins/odom`` (nav_msgs/Odometry: odom → base_link, pose in ENU, twist in base_link),
``imu/data`` (sensor_msgs/Imu, compensated and bias-corrected, with the orientation),
``ins/attitude`` (geometry_msgs/Vector3Stamped: bank, pitch, heading in the paper's convention)
and ``/diagnostics``; serves ``ins/initialize``, ``ins/set_righting`` and ``ins/reset``
(INTERFACE.md). Every output is stamped with the stamp of the IMU sample it belongs to.

The message conversions are module functions so that ``ins replay`` builds byte-identical
messages from the same :class:`~ins_nav_core.core.NavOutput`.
"""

from __future__ import annotations

import sys
import threading
import time
from pathlib import Path
from typing import Any

from geometry_msgs.msg import Vector3Stamped
from nav_msgs.msg import Odometry
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup, ReentrantCallbackGroup
from rclpy.node import Node
from sensor_msgs.msg import Imu, Temperature
from std_srvs.srv import SetBool, Trigger

from ins_common.config import config_path
from ins_common.errors import ConfigError
from ins_common.ros.diagnostics import OK, WARN, DiagnosticsPublisher
from ins_common.ros.params import Param, declare_parameters
from ins_common.ros.qos import best_effort, reliable
from ins_common.ros.runner import run_node
from ins_common.ros.stamps import ns_to_stamp, stamp_to_ns
from ins_nav_core.compensation import CompensationModel, load_compensation
from ins_nav_core.core import NavConfig, NavCore, NavOutput, NavPhase

__all__ = [
    "PARAMS", "StrapdownNode", "build_core", "main", "to_attitude", "to_imu", "to_odometry",
]

PACKAGE = "ins_nav_core"
ODOM_FRAME = "odom"
_DRAIN_MAX = 500  # samples integrated per executor dispatch at most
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
    Param("compensation", bool, "apply the temperature compensation"),
    Param("compensation_file", str, "compensation model file (empty: installed default)"),
    Param("temperature_timeout_s", float, "temperature stream timeout, s", min=0.1, max=60.0),
    Param("gap_threshold_s", float, "IMU gap that resets the navigation, s", min=0.01, max=60.0),
    Param("singular_pitch_deg", float, "Euler singularity warning pitch, deg", min=45.0,
          max=89.9),
    Param("accel_noise_density", float, "accel white noise, m/s^2/sqrt(Hz)", min=0.0, max=1.0),
    Param("gyro_noise_density", float, "gyro white noise, rad/s/sqrt(Hz)", min=0.0, max=1.0),
    Param("accel_bias_stddev_m_s2", float, "accel offset uncertainty, m/s^2", min=0.0, max=10.0),
    Param("gyro_bias_stddev_rad_s", float, "gyro offset uncertainty, rad/s", min=0.0, max=1.0),
    Param("accel_bias_walk", float, "accel offset random walk, m/s^2/sqrt(s)", min=0.0, max=1.0),
    Param("gyro_bias_walk", float, "gyro offset random walk, rad/s/sqrt(s)", min=0.0, max=1.0),
    Param("init_tilt_stddev_deg", float, "initial tilt uncertainty, deg", min=0.0, max=90.0),
    Param("init_heading_stddev_deg", float, "initial heading uncertainty, deg", min=0.0,
          max=180.0),
    Param("covariance_interval_s", float, "covariance propagation interval, s", min=0.001,
          max=1.0),
    Param("best_effort", bool, "subscribe best-effort instead of reliable"),
    Param("queue_depth", int, "subscription/publisher queue depth", min=10, max=100000),
    Param("publish_every", int, "publish every n-th solution", min=1, max=1000),
    Param("diagnostics_period_s", float, "diagnostics period, s", min=0.1, max=60.0),
    Param("data_timeout_s", float, "no data for this long: ins/initialize fails, s", min=0.1,
          max=60.0),
]


def load_compensation_param(value: str) -> CompensationModel:
    path = Path(value) if value else config_path(PACKAGE, "compensation_eth2000.yaml")
    if value and not path.is_absolute() and not path.exists():
        path = config_path(PACKAGE, value)
    return load_compensation(path)


def build_core(params: dict[str, Any]) -> NavCore:
    """The navigation core for validated parameter values (shared with ``ins replay``)."""
    try:
        cfg = NavConfig.from_params(params)
    except (KeyError, ValueError) as exc:
        raise ConfigError(f"invalid strapdown parameters: {exc}") from None
    model = load_compensation_param(str(params["compensation_file"])) if cfg.compensation else None
    return NavCore(cfg, model)


def to_odometry(out: NavOutput) -> Odometry:
    m = Odometry()
    m.header.stamp = ns_to_stamp(out.t_ns)
    m.header.frame_id = ODOM_FRAME
    m.child_frame_id = BASE_FRAME
    pp = m.pose.pose
    pp.position.x, pp.position.y, pp.position.z = out.pos_n_m
    q = out.quat_nb
    pp.orientation.w, pp.orientation.x, pp.orientation.y, pp.orientation.z = q
    m.pose.covariance = out.pose_cov
    tw = m.twist.twist
    tw.linear.x, tw.linear.y, tw.linear.z = out.vel_b_m_s
    tw.angular.x, tw.angular.y, tw.angular.z = out.rate_b_rad_s
    m.twist.covariance = out.twist_cov
    return m


def to_imu(out: NavOutput, frame_id: str) -> Imu:
    m = Imu()
    m.header.stamp = ns_to_stamp(out.t_ns)
    m.header.frame_id = frame_id
    q = out.quat_nb
    m.orientation.w, m.orientation.x, m.orientation.y, m.orientation.z = q
    m.orientation_covariance = out.attitude_cov
    m.angular_velocity.x, m.angular_velocity.y, m.angular_velocity.z = out.rate_b_rad_s
    m.angular_velocity_covariance = out.rate_cov
    a = m.linear_acceleration
    a.x, a.y, a.z = out.accel_b_m_s2
    m.linear_acceleration_covariance = out.accel_cov
    return m


def to_attitude(out: NavOutput) -> Vector3Stamped:
    m = Vector3Stamped()
    m.header.stamp = ns_to_stamp(out.t_ns)
    m.header.frame_id = ODOM_FRAME
    m.vector.x, m.vector.y, m.vector.z = out.euler_rad
    return m


class StrapdownNode(Node):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__("strapdown_node", **kwargs)
        self.params = declare_parameters(
            self, PARAMS, config_path(PACKAGE, "strapdown_node.yaml")
        )
        p = self.params
        self.core = build_core(p)
        self._lock = threading.Lock()
        self._publish_every = int(p["publish_every"])
        self._data_timeout_s = float(p["data_timeout_s"])
        self._n_out = 0
        self._last_sample_wall = 0.0
        self._imu_frame = "imu_link"
        depth = int(p["queue_depth"])
        sub_qos = best_effort(depth) if p["best_effort"] else reliable(depth)
        data_group = MutuallyExclusiveCallbackGroup()
        service_group = ReentrantCallbackGroup()
        self.pub_odom = self.create_publisher(Odometry, "ins/odom", reliable(depth))
        self.pub_imu = self.create_publisher(Imu, "imu/data", reliable(depth))
        self.pub_att = self.create_publisher(Vector3Stamped, "ins/attitude", reliable(depth))
        self._imu_sub = self.create_subscription(Imu, "imu/data_raw", self._on_imu, sub_qos,
                                                 callback_group=data_group)
        self._temp_sub = self.create_subscription(
            Temperature, "imu/temperature", self._on_temperature, sub_qos,
            callback_group=data_group)
        self.create_service(Trigger, "ins/initialize", self._srv_initialize,
                            callback_group=service_group)
        self.create_service(SetBool, "ins/set_righting", self._srv_set_righting,
                            callback_group=service_group)
        self.create_service(Trigger, "ins/reset", self._srv_reset, callback_group=service_group)
        self.diag = DiagnosticsPublisher(self, "strapdown")
        self.create_timer(float(p["diagnostics_period_s"]), self._publish_diagnostics,
                          callback_group=data_group)
        self.get_logger().info(
            f"strapdown_node: mechanisation {p['mechanisation']}, righting {p['righting']}, "
            f"init {p['init_mode']} over {p['init_duration_s']} s"
            + (" (auto)" if p["auto_initialize"] else " (waiting for ins/initialize)")
        )

    # ------------------------------------------------------------------ data
    @staticmethod
    def _take(sub: Any) -> Any:
        """Take one more waiting message from ``sub`` (None when its queue is empty)."""
        try:
            with sub.handle:
                info = sub.handle.take_message(sub.msg_type, sub.raw)
        except Exception:  # an API change must not stop the node: no draining then
            return None
        return None if info is None else info[0]

    def _on_imu(self, msg: Imu) -> None:
        """Integrate this sample and every sample already waiting (one executor dispatch per
        batch instead of per sample: the executor's per-callback overhead would otherwise limit
        the node to a few hundred samples per second). Waiting temperature samples go first."""
        while (tm := self._take(self._temp_sub)) is not None:
            self._on_temperature(tm)
        self._process_imu(msg)
        for _ in range(_DRAIN_MAX):
            nxt = self._take(self._imu_sub)
            if nxt is None:
                break
            self._process_imu(nxt)

    def _process_imu(self, msg: Imu) -> None:
        t_ns = stamp_to_ns(msg.header.stamp)
        a, w = msg.linear_acceleration, msg.angular_velocity
        with self._lock:
            self._last_sample_wall = time.monotonic()
            before = self.core.last_event
            out = self.core.add_imu(t_ns, a.x, a.y, a.z, w.x, w.y, w.z)
            event = self.core.last_event
        if event != before and event:
            self.get_logger().info(event)
        if msg.header.frame_id:
            self._imu_frame = msg.header.frame_id
        if out is None:
            return
        self._n_out += 1
        if self._n_out % self._publish_every:
            return
        self.pub_odom.publish(to_odometry(out))
        self.pub_imu.publish(to_imu(out, self._imu_frame))
        self.pub_att.publish(to_attitude(out))

    def _on_temperature(self, msg: Temperature) -> None:
        with self._lock:
            self.core.add_temperature(stamp_to_ns(msg.header.stamp), float(msg.temperature))

    def _publish_diagnostics(self) -> None:
        with self._lock:
            st = self.core.status()
            phase = self.core.phase
            singular = self.core.near_singularity
            t_last = self.core._t_prev_ns
            temp_ok = t_last is not None and self.core.temperature_ok(t_last)
            comp_wanted = self.core.comp_model is not None
        level, message = OK, str(st["phase"])
        if phase is not NavPhase.NAVIGATING:
            level = WARN
            if st["last_init"] and st["init_failures"]:
                message += f" (last window: {st['last_init']})"
        if singular:
            level = WARN
            message = "Euler mechanisation near pitch ±90°: stepping on a quaternion (singular)"
        if comp_wanted and not temp_ok:
            level = WARN
            message += "; no imu/temperature: temperature compensation off"
        st["temperature_stream"] = temp_ok
        self.diag.publish(level, message, st, name="strapdown_node: navigation")

    # ------------------------------------------------------------------ services
    def _srv_initialize(self, req: Trigger.Request, resp: Trigger.Response) -> Trigger.Response:
        with self._lock:
            ok, why = self.core.request_initialize()
            gen = self.core.init_generation
            self._last_sample_wall = time.monotonic()
        if not ok:
            resp.success, resp.message = False, why
            return resp
        while True:
            time.sleep(0.02)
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


def main(args: list[str] | None = None) -> None:
    sys.exit(run_node(lambda: StrapdownNode(), "strapdown_node", args, threads=3))


if __name__ == "__main__":
    main()
