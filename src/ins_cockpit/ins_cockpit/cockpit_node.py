"""The cockpit's rclpy side: reads the graph's topics into :class:`CockpitState` and calls the
strapdown node's services for the page.

Cost does not grow with the topics' rates: the subscriptions (best-effort: a slow cockpit
never holds a publisher back) live on a second node that no executor spins, so a message never
wakes this process. ``ins/attitude``, ``ins/odom``, ``sim/truth``, ``imu/temperature`` and
``ins/fix`` keep one message (KEEP_LAST 1: DDS replaces it with the newest); ``gps/fix`` and
``/diagnostics`` keep ``queue_depth`` (slow, and each one counts). A steady-clock timer at
``update_rate_hz`` takes what is there, updates the state and tells the web server to push
(:meth:`CockpitServer.tick`). The ``received`` counters count what was taken.

Service calls arrive from the web thread through :meth:`CockpitNode.call` (thread-safe): a
queue and a guard condition hand them to this node's executor, which calls ``ins/initialize``,
``ins/reset`` or ``ins/set_righting`` and completes the web side's future with the answer.
"""

from __future__ import annotations

import concurrent.futures
import math
import queue
from collections.abc import Callable
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Vector3Stamped
from nav_msgs.msg import Odometry
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import NavSatFix, Temperature
from std_srvs.srv import SetBool, Trigger

from ins_cockpit.server import SERVICES
from ins_cockpit.state import CockpitState, Diagnostic
from ins_common.config import config_path
from ins_common.params import Param
from ins_common.ros.diagnostics import OK, DiagnosticsPublisher
from ins_common.ros.params import declare_parameters
from ins_common.ros.qos import best_effort, latched
from ins_common.ros.take import take_waiting

__all__ = ["PARAMS", "CockpitNode"]

PACKAGE = "ins_cockpit"

PARAMS = [
    Param("update_rate_hz", float, "rate of the page's live updates, Hz", 1.0, 60.0),
    Param("track_period_s", float, "spacing of stored track points, s", 0.05, 10.0),
    Param("track_max_points", int, "points kept per track", 10, 100000),
    Param("service_timeout_s", float, "longest wait for a service answer, s", 1.0, 300.0),
    Param("service_min_interval_s", float, "least spacing of calls of one service, s", 0.0,
          60.0),
    Param("queue_depth", int, "KEEP_LAST depth of the gps/fix and /diagnostics taps", 1, 1000),
]

# topic -> message class; "latest": only the newest message of a tick is decoded
_LATEST = {"ins/attitude": Vector3Stamped, "ins/odom": Odometry, "sim/truth": Odometry,
           "imu/temperature": Temperature, "ins/fix": NavSatFix}
_EVERY = {"gps/fix": NavSatFix, "/diagnostics": DiagnosticArray}


def _stamp_s(header: Any) -> float:
    return float(header.stamp.sec) + float(header.stamp.nanosec) * 1e-9


class CockpitNode(Node):
    """Timer-driven reader of the graph for the cockpit page."""

    def __init__(self, state_factory: Callable[[dict[str, Any]], CockpitState] | None = None,
                 **kwargs: Any) -> None:
        super().__init__("cockpit", **kwargs)
        self.params = declare_parameters(self, PARAMS, config_path(PACKAGE, "cockpit.yaml"))
        p = self.params
        self.state = (state_factory(p) if state_factory is not None else
                      CockpitState(p["track_period_s"], p["track_max_points"]))
        self.on_tick: Callable[[], None] = lambda: None
        # The subscriptions' node is never spun (see the module docstring).
        self._taps = Node("cockpit_taps", context=self.context,
                          namespace=self.get_namespace())
        # latest-only topics keep one message: DDS replaces it, nothing queues up to be taken
        self._subs = {t: self._taps.create_subscription(cls, t, _ignore, best_effort(1), raw=True)
                      for t, cls in _LATEST.items()}
        self._subs.update({t: self._taps.create_subscription(
            cls, t, _ignore, best_effort(p["queue_depth"]), raw=True)
            for t, cls in _EVERY.items()})
        self._datum_sub = self._taps.create_subscription(NavSatFix, "ins/datum", _ignore,
                                                         latched(1), raw=True)
        self._srv_clients = {
            "initialize": self.create_client(Trigger, SERVICES["initialize"]),
            "reset": self.create_client(Trigger, SERVICES["reset"]),
            "set_righting": self.create_client(SetBool, SERVICES["set_righting"]),
        }
        self._requests: queue.SimpleQueue[tuple[str, bool | None,
                                                concurrent.futures.Future[tuple[bool, str]]]]
        self._requests = queue.SimpleQueue()
        self._request_guard = self.create_guard_condition(self._serve_requests)
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.ticks = 0
        self.create_timer(1.0 / p["update_rate_hz"], self._tick, clock=self._steady)
        #: extra values for /diagnostics from the web side (clients, frames, refused calls)
        self.web_status: Callable[[], dict[str, object]] = dict
        self._diag = DiagnosticsPublisher(self, "cockpit")
        self.create_timer(1.0, self._publish_diagnostics, clock=self._steady)

    # ------------------------------------------------------------------ topics
    def _drain(self, topic: str) -> list[bytes]:
        sub = self._subs[topic]
        out: list[bytes] = []
        while (data := take_waiting(sub)) is not None:
            out.append(data)
        return out

    def _latest(self, topic: str) -> tuple[Any, int] | None:
        datas = self._drain(topic)
        if not datas:
            return None
        return deserialize_message(datas[-1], _LATEST[topic]), len(datas)

    def _tick(self) -> None:
        st = self.state
        st.set_now(self.get_clock().now().nanoseconds * 1e-9)
        if (datum := take_waiting(self._datum_sub)) is not None:
            d = deserialize_message(datum, NavSatFix)
            st.set_datum(d.latitude, d.longitude, d.altitude)
        for raw in self._drain("gps/fix"):
            m = deserialize_message(raw, NavSatFix)
            st.add_gps_fix(_stamp_s(m.header), int(m.status.status), m.latitude, m.longitude,
                           m.altitude)
        for raw in self._drain("/diagnostics"):
            arr = deserialize_message(raw, DiagnosticArray)
            for s in arr.status:
                level = s.level[0] if isinstance(s.level, bytes) else int(s.level)
                st.update_diagnostic(Diagnostic(
                    name=str(s.name), level=int(level), message=str(s.message),
                    hardware_id=str(s.hardware_id),
                    values={str(kv.key): str(kv.value) for kv in s.values}))
        self._tick_latest(st)
        self.ticks += 1
        self.on_tick()

    def _tick_latest(self, st: CockpitState) -> None:
        if got := self._latest("ins/attitude"):
            m, n = got
            st.set_attitude(_stamp_s(m.header), m.vector.x, m.vector.y, m.vector.z, n)
        if got := self._latest("ins/odom"):
            m, n = got
            pos, vel = m.pose.pose.position, m.twist.twist.linear
            speed = math.sqrt(vel.x * vel.x + vel.y * vel.y + vel.z * vel.z)
            st.set_odom(_stamp_s(m.header), pos.x, pos.y, pos.z, speed, n)
        if got := self._latest("sim/truth"):
            m, n = got
            st.set_truth(_stamp_s(m.header), m.pose.pose.position.x, m.pose.pose.position.y, n)
        if got := self._latest("imu/temperature"):
            m, n = got
            st.set_temperature(m.temperature, n)
        if got := self._latest("ins/fix"):
            st.set_fused_fix(got[0].altitude)

    def _publish_diagnostics(self) -> None:
        values: dict[str, object] = {"ticks": self.ticks,
                                     **{f"received_{k}": v for k, v in
                                        self.state.counters.items()},
                                     **self.web_status()}
        self._diag.publish(OK, "serving", values)

    # ------------------------------------------------------------------ services
    def call(self, key: str, data: bool | None) -> concurrent.futures.Future[tuple[bool, str]]:
        """Call a strapdown service (any thread); the future gets (success, message)."""
        fut: concurrent.futures.Future[tuple[bool, str]] = concurrent.futures.Future()
        self._requests.put((key, data, fut))
        self._request_guard.trigger()
        return fut

    def _serve_requests(self) -> None:
        while True:
            try:
                key, data, fut = self._requests.get_nowait()
            except queue.Empty:
                return
            client = self._srv_clients[key]
            if not client.service_is_ready():
                fut.set_result((False, f"{client.srv_name} is not available (is strapdown_node "
                                       "running in this namespace and domain?)"))
                continue
            req = SetBool.Request(data=bool(data)) if key == "set_righting" else Trigger.Request()
            ros_fut = client.call_async(req)

            def done(f: Any, fut: concurrent.futures.Future[tuple[bool, str]] = fut) -> None:
                if fut.done():
                    return
                exc = f.exception()
                if exc is not None:
                    fut.set_result((False, f"the call failed: {exc}"))
                else:
                    res = f.result()
                    fut.set_result((bool(res.success), str(res.message)))

            ros_fut.add_done_callback(done)

    def close(self) -> None:
        self._taps.destroy_node()


def _ignore(msg: Any) -> None:  # pragma: no cover - the taps node is never spun
    pass
