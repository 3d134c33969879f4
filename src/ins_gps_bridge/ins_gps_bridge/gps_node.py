"""``gps_node``: NMEA / UBX from a serial port to ``gps/fix``, ``gps/vel``,
``gps/time_reference``.

A thin node: a :class:`~ins_gps_bridge.serial_source.SerialSource` thread reads the port and
queues raw chunks with their receive time (ROS clock); a timer drains the queue through the pure
:class:`~ins_gps_bridge.nmea.GpsStreamDecoder` and publishes one message set per receiver epoch,
so the executor always spins (parameter services answer even when the port is gone). Header
stamps are the receive time of the epoch's first byte; ``gps/time_reference.time_ref`` is the
receiver's UTC, published only when the receiver vouches for it (``time_ref_allow_invalid``
publishes it anyway). Bad input is counted on ``/diagnostics`` with throttled log warnings; the
geoid model used for receivers without a geoid separation and the learned epoch structure are
shown there too. With ``ubx_configure`` the node configures a u-blox receiver at each connect
(measurement rate, NAV-PVT and NAV-COV on UART1 and USB: CFG-VALSET and CFG-RATE/CFG-MSG).
"""

from __future__ import annotations

import sys
from typing import Any

from geometry_msgs.msg import TwistWithCovarianceStamped
from rclpy.node import Node
from sensor_msgs.msg import NavSatFix, NavSatStatus, TimeReference

from ins_common.config import config_path
from ins_common.errors import ConfigError
from ins_common.ros.diagnostics import ERROR, OK, WARN, DiagnosticsPublisher
from ins_common.ros.params import Param, declare_parameters
from ins_common.ros.qos import depth_for, no_publisher_events, reliable
from ins_common.ros.runner import run_node
from ins_common.ros.stamps import ns_to_stamp
from ins_gps_bridge.geoid import GEOID_MODELS
from ins_gps_bridge.nmea import (
    UNKNOWN_VARIANCE,
    GpsFix,
    GpsStreamDecoder,
    InterpreterConfig,
    WarningThrottle,
)
from ins_gps_bridge.serial_source import SerialSource
from ins_gps_bridge.ubx import ubx_config_frames

__all__ = ["BAUD_RATES", "PARAMS", "GpsNode", "auto_epoch_gap_s", "main"]

BAUD_RATES = (4800, 9600, 19200, 38400, 57600, 115200, 230400, 460800, 921600)

PARAMS: list[Param] = [
    Param("port", str, "serial port path, e.g. /dev/ttyUSB0 or /dev/serial/by-id/..."),
    Param("baud", int, "line speed, baud (8N1): " + ", ".join(map(str, BAUD_RATES)),
          min=4800, max=921600),
    Param("frame_id", str, "frame_id of the GPS messages"),
    Param("uere_m", float, "user equivalent range error for DOP-based covariance, m",
          min=1e-3, max=100.0),
    Param("vdop_fallback_factor", float, "VDOP = factor x HDOP when there is no GSA",
          min=1.0, max=10.0),
    Param("velocity_stddev_m_s", float, "horizontal velocity standard deviation, m/s",
          min=1e-4, max=10.0),
    Param("course_min_speed_m_s", float, "empty course below this speed = standing still, m/s",
          min=0.0, max=5.0),
    Param("epoch_gap_s", float, "quiet time that ends an epoch, s (0 = automatic from baud)",
          min=0.0, max=2.0),
    Param("max_line_length", int, "longest accepted sentence, characters", min=82, max=1024),
    Param("reconnect_min_s", float, "first reconnect delay, s", min=0.05, max=60.0),
    Param("reconnect_max_s", float, "longest reconnect delay, s", min=0.05, max=60.0),
    Param("data_timeout_s", float, "no data for this long is reported, s", min=0.5, max=600.0),
    Param("poll_period_s", float, "queue drain / publish timer period, s", min=0.005, max=0.5),
    Param("diagnostics_period_s", float, "/diagnostics period, s", min=0.1, max=60.0),
    Param("warn_throttle_s", float, "at most one warning per kind per period, s",
          min=0.0, max=3600.0),
    Param("time_ref_source", str, "TimeReference.source"),
    Param("time_ref_allow_invalid", bool,
          "publish gps/time_reference also when the receiver's time is not valid"),
    Param("geoid_model", str, "geoid separation for receivers that omit it: egm2008 or none"),
    Param("ubx_configure", bool, "send UBX-CFG (rate, NAV-PVT, NAV-COV) at every connect"),
    Param("ubx_rate_hz", float, "navigation rate set by ubx_configure, Hz", min=0.1, max=25.0),
]


def auto_epoch_gap_s(baud: int) -> float:
    """The quiet gap until the receiver's epoch structure is learned: 0.4 s (above a 150 ms
    stall of a USB adapter or a loaded scheduler plus the serial reads around it: with 0.25 s a
    SiRF at 4800 baud with 150 ms stalls had its first epochs closed early now and then), at
    least six 32-byte reads."""
    return max(0.4, 6 * 32 * 10 / baud)


class GpsNode(Node):
    """Serial NMEA receiver bridge; see the module docstring."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("gps_node", **kwargs)
        self._source: SerialSource | None = None
        p = declare_parameters(self, PARAMS, config_path("ins_gps_bridge", "gps_node.yaml"))
        if not p["port"].strip():
            raise ConfigError("parameter 'port' is empty: give the serial port, e.g. "
                              "-p port:=/dev/ttyUSB0")
        if p["baud"] not in BAUD_RATES:
            raise ConfigError(f"parameter 'baud' = {p['baud']} is not one of: "
                              + ", ".join(map(str, BAUD_RATES)))
        if p["geoid_model"] not in GEOID_MODELS:
            raise ConfigError(f"parameter 'geoid_model' = {p['geoid_model']!r} is not one of: "
                              + ", ".join(GEOID_MODELS))
        if p["reconnect_max_s"] < p["reconnect_min_s"]:
            raise ConfigError(f"parameter 'reconnect_max_s' = {p['reconnect_max_s']} is below "
                              f"reconnect_min_s = {p['reconnect_min_s']}")
        self.params = p
        gap = p["epoch_gap_s"] or auto_epoch_gap_s(p["baud"])
        self.decoder = GpsStreamDecoder(InterpreterConfig(
            uere_m=p["uere_m"], vdop_fallback_factor=p["vdop_fallback_factor"],
            velocity_stddev_m_s=p["velocity_stddev_m_s"],
            course_min_speed_m_s=p["course_min_speed_m_s"], epoch_gap_s=gap,
            max_line_length=p["max_line_length"], geoid_model=p["geoid_model"]))
        self._frame_id: str = p["frame_id"]
        self._throttle = WarningThrottle(p["warn_throttle_s"])
        qos = reliable(depth_for(20.0))
        quiet = no_publisher_events()  # fewer handlers per executor wake-up (ins_common.ros.qos)
        self._fix_pub = self.create_publisher(NavSatFix, "gps/fix", qos, event_callbacks=quiet)
        self._vel_pub = self.create_publisher(TwistWithCovarianceStamped, "gps/vel", qos,
                                              event_callbacks=quiet)
        self._time_pub = self.create_publisher(TimeReference, "gps/time_reference", qos,
                                               event_callbacks=quiet)
        self._diag = DiagnosticsPublisher(self, hardware_id=f"gps:{p['port']}", part="receiver")
        self._last_fix: GpsFix | None = None
        self._last_fix_ns: int | None = None  # receive time of the last epoch with a fix
        self._last_data_ns = self._now_ns()
        self._started_ns = self._last_data_ns
        self._published = 0
        self._no_fix_warned = False
        self._time_refs_held = 0
        on_connect = ubx_config_frames(p["ubx_rate_hz"]) if p["ubx_configure"] else b""
        self._source = SerialSource(
            p["port"], p["baud"], clock=self._now_ns, backoff_min_s=p["reconnect_min_s"],
            backoff_max_s=p["reconnect_max_s"], on_connect=on_connect)
        self._poll_timer = self.create_timer(p["poll_period_s"], self._poll)
        self._diag_timer = self.create_timer(p["diagnostics_period_s"], self._publish_diagnostics)
        self._source.start()
        self.get_logger().info(
            f"reading NMEA/UBX from {p['port']} at {p['baud']} baud (initial epoch gap "
            f"{gap:.3f} s; geoid: {self.decoder.interpreter.geoid.description})")

    def _now_ns(self) -> int:
        return int(self.get_clock().now().nanoseconds)

    def close(self) -> None:
        """Stop the reader thread and close the port (idempotent)."""
        if self._source is not None:
            self._source.stop()

    # -- periodic work ----------------------------------------------------------------------

    def _poll(self) -> None:
        assert self._source is not None
        log = self.get_logger()
        for text in self._source.take_events():
            if " open at " in text:
                log.info(text)
            else:
                log.warning(text)
        fixes: list[GpsFix] = []
        for t_ns, data in self._source.drain():
            self._last_data_ns = t_ns
            fixes.extend(self.decoder.feed(data, t_ns))
        now = self._now_ns()
        fixes.extend(self.decoder.poll(now))
        for fix in fixes:
            self._publish(fix)
        for line in self._throttle.filter(self.decoder.take_problems(), now):
            log.warning(f"bad NMEA input, {line}")

    def _publish(self, fix: GpsFix) -> None:
        stamp = ns_to_stamp(fix.rx_t_ns)
        msg = NavSatFix()
        msg.header.stamp = stamp
        msg.header.frame_id = self._frame_id
        msg.status.status = int(fix.status)
        msg.status.service = int(fix.service)
        msg.latitude = fix.lat_deg
        msg.longitude = fix.lon_deg
        msg.altitude = fix.alt_m
        msg.position_covariance = [float(v) for v in fix.position_cov_enu_m2]
        msg.position_covariance_type = int(fix.cov_type)
        self._fix_pub.publish(msg)
        self._published += 1
        self._last_fix = fix
        if fix.has_fix:
            self._last_fix_ns = fix.rx_t_ns
            if self._no_fix_warned:
                self.get_logger().info("GPS fix regained")
            self._no_fix_warned = False
        if fix.vel_enu_m_s is not None:
            vel = TwistWithCovarianceStamped()
            vel.header.stamp = stamp
            vel.header.frame_id = self._frame_id
            vel.twist.twist.linear.x, vel.twist.twist.linear.y, vel.twist.twist.linear.z = (
                fix.vel_enu_m_s)
            cov = [0.0] * 36
            cov[0], cov[7], cov[14] = fix.vel_cov_enu_m2_s2
            cov[21] = cov[28] = cov[35] = UNKNOWN_VARIANCE  # angular rates: not measured
            vel.twist.covariance = cov
            self._vel_pub.publish(vel)
        if fix.utc_t_ns is not None and not (fix.time_valid
                                             or self.params["time_ref_allow_invalid"]):
            self._time_refs_held += 1
        elif fix.utc_t_ns is not None:
            tr = TimeReference()
            tr.header.stamp = stamp
            tr.header.frame_id = self._frame_id
            tr.time_ref = ns_to_stamp(fix.utc_t_ns)
            tr.source = self.params["time_ref_source"]
            self._time_pub.publish(tr)

    def _status_line(self, now: int) -> tuple[int, str]:
        assert self._source is not None
        st = self._source.status()
        c = self.decoder.counters
        fix = self._last_fix
        since_fix_s = (now - (self._last_fix_ns if self._last_fix_ns is not None
                              else self._started_ns)) / 1e9
        silent_s = (now - self._last_data_ns) / 1e9
        if not st.connected:
            return ERROR, f"serial port {st.port} not open: {st.last_error}"
        if silent_s > self.params["data_timeout_s"]:
            return WARN, f"no data from {st.port} for {silent_s:.0f} s"
        if fix is None or not fix.has_fix:
            if since_fix_s > 60.0 and not self._no_fix_warned:
                self.get_logger().warning(f"no GPS fix for {since_fix_s:.0f} s")
                self._no_fix_warned = True
            return WARN, f"no fix for {since_fix_s:.0f} s"
        if c.rejected or c.truncated or c.non_ascii or c.overlong:
            return OK, "fix (bad input seen; see counters)"
        return OK, "fix"

    def _publish_diagnostics(self) -> None:
        assert self._source is not None
        now = self._now_ns()
        st = self._source.status()
        level, message = self._status_line(now)
        fix = self._last_fix
        since_fix_s = (now - (self._last_fix_ns if self._last_fix_ns is not None
                              else self._started_ns)) / 1e9
        values: dict[str, object] = {
            "port": st.port, "baud": self.params["baud"], "connected": st.connected,
            "connects": st.connects, "disconnects": st.disconnects,
            "failed_opens": st.failed_opens, "last_error": st.last_error or "-",
            "bytes_read": st.bytes_read, "queue_overflows": self._source.dropped_chunks,
            "messages_published": self._published,
            "fix_status": _STATUS_NAMES.get(int(fix.status), "?") if fix else "none",
            "fix_source": fix.source if fix else "-",
            "satellites": (fix.num_sats if fix and fix.num_sats is not None else "-"),
            "hdop": (f"{fix.hdop:.2f}" if fix and fix.hdop is not None else "-"),
            "seconds_since_fix": f"{since_fix_s:.1f}",
            "seconds_since_data": f"{(now - self._last_data_ns) / 1e9:.1f}",
            "last_sentences": ",".join(fix.sentence_types) if fix else "-",
            "time_valid": fix.time_valid if fix else "-",
            "time_references_held": self._time_refs_held,
            "geoid_model": self.decoder.interpreter.geoid.description,
            "ubx_configure": self.params["ubx_configure"],
        }
        values.update(self.decoder.interpreter.clock.learned())
        values.update(self.decoder.counters.as_dict())
        self._diag.publish(level, message, values)


_STATUS_NAMES = {NavSatStatus.STATUS_NO_FIX: "NO_FIX", NavSatStatus.STATUS_FIX: "FIX",
                 NavSatStatus.STATUS_SBAS_FIX: "SBAS_FIX",
                 NavSatStatus.STATUS_GBAS_FIX: "GBAS_FIX"}


def main() -> None:
    sys.exit(run_node(lambda: GpsNode(), "gps_node"))


if __name__ == "__main__":
    main()
