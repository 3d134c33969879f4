"""Fixtures of the cockpit tests: Debian's chromium driven by Playwright, ``ins cockpit`` as a
process of the built workspace, and a stand-in for the graph (publishers and an
``ins/initialize`` server) spun on a thread of this process."""

from __future__ import annotations

import re
import shutil
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest

from harness import ManagedProcess, ProcessManager, RosHarness, repo_root


def chromium_path() -> str:
    """Debian's chromium (scripts/setup.sh installs it); the test fails, never skips, without."""
    for name in ("chromium", "chromium-browser"):
        path = shutil.which(name)
        if path:
            return path
    pytest.fail("chromium is not installed: run bash scripts/setup.sh as root "
                "(apt-get install chromium)")


@pytest.fixture(scope="module")
def browser() -> Iterator[Any]:
    from playwright.sync_api import sync_playwright

    with sync_playwright() as pw:
        b = pw.chromium.launch(executable_path=chromium_path(),
                               args=["--no-sandbox", "--disable-gpu"])
        try:
            yield b
        finally:
            b.close()


def wait_js(page: Any, expr: str, timeout_s: float = 20.0) -> Any:
    """Poll ``expr`` in the page until it is truthy (page.evaluate: the page's CSP forbids the
    string evaluation of Playwright's wait_for_function)."""
    deadline = time.monotonic() + timeout_s
    value = None
    while time.monotonic() < deadline:
        value = page.evaluate(expr)
        if value:
            return value
        page.wait_for_timeout(50)
    seen = page.evaluate("JSON.stringify(window.cockpit && {shown: window.cockpit.shown, "
                         "errors: window.cockpit.errors.slice(0, 3), "
                         "nav: window.cockpit.model.nav, frames: window.cockpit.frames, "
                         "connected: window.cockpit.connected})")
    raise AssertionError(f"not true within {timeout_s} s: {expr} (last {value!r}; {seen})")


class Cockpit:
    """``ins cockpit`` started from the built workspace; ``url`` once it listens."""

    def __init__(self, procs: ProcessManager) -> None:
        self.procs = procs
        self.proc: ManagedProcess | None = None
        self.port = 0
        self.url = ""

    def start(self, *extra: str, timeout_s: float = 30.0) -> str:
        self.proc = self.procs.start("ins_bringup", "ins",
                                     ["cockpit", "--port", str(self.port), *extra],
                                     name="cockpit")
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            m = re.search(r"ins cockpit: (http://\S+)", self.proc.output())
            if m:
                self.url = m.group(1)
                self.port = int(re.search(r":(\d+)/", self.url).group(1))  # type: ignore[union-attr]
                return self.url
            if not self.proc.running():
                break
            time.sleep(0.05)
        raise AssertionError(f"ins cockpit did not start: {self.proc.output()[-2000:]}")

    def stop(self) -> int:
        assert self.proc is not None
        return self.procs.stop(self.proc)


@pytest.fixture
def cockpit(procs: ProcessManager) -> Cockpit:
    return Cockpit(procs)


class FakeGraph:
    """Publishes ins/attitude, ins/odom, gps/fix and /diagnostics like the graph does, and
    answers ins/initialize; values are set by the test."""

    def __init__(self, ros: RosHarness, sim_time_s: float | None = None) -> None:
        from diagnostic_msgs.msg import DiagnosticArray
        from geometry_msgs.msg import Vector3Stamped
        from nav_msgs.msg import Odometry
        from sensor_msgs.msg import NavSatFix
        from std_srvs.srv import Trigger

        from ins_common.ros.qos import reliable

        self.node = ros.node("fake_graph")
        self.bank_deg = 0.0
        self.pitch_deg = 0.0
        self.heading_deg = 0.0
        self.diag_message = "navigating"
        self.attitude_on = True  # False: ins/odom only (the page before any attitude)
        self.init_calls = 0
        # sim time: stamps and /clock start at sim_time_s and advance with the wall clock
        self.sim_t0 = (sim_time_s, time.monotonic()) if sim_time_s is not None else None
        self.fix_age_s = 0.0  # gps/fix stamped this long before now
        if self.sim_t0 is not None:
            from rosgraph_msgs.msg import Clock

            self._clock_cls = Clock
            self._clock = self.node.create_publisher(Clock, "/clock", reliable(10))
        self._att = self.node.create_publisher(Vector3Stamped, "ins/attitude", reliable(300))
        self._odom = self.node.create_publisher(Odometry, "ins/odom", reliable(300))
        self._fix = self.node.create_publisher(NavSatFix, "gps/fix", reliable(10))
        self._diag = self.node.create_publisher(DiagnosticArray, "/diagnostics", reliable(10))
        self._types = (Vector3Stamped, Odometry, NavSatFix, DiagnosticArray)
        self.node.create_service(Trigger, "ins/initialize", self._initialize)
        from std_srvs.srv import SetBool

        self.righting_calls: list[bool] = []
        self.reset_calls = 0
        self.node.create_service(SetBool, "ins/set_righting", self._set_righting)
        self.node.create_service(Trigger, "ins/reset", self._reset)
        self.node.create_timer(0.02, self._publish)
        self.node.create_timer(0.5, self._publish_slow)
        self._ros = ros
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        while not self._stop.is_set():
            self._ros.executor.spin_once(timeout_sec=0.05)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5)

    def _initialize(self, req: Any, resp: Any) -> Any:
        self.init_calls += 1
        resp.success = True
        resp.message = f"test server: initialised (call {self.init_calls})"
        return resp

    def now(self, minus_s: float = 0.0) -> Any:
        from builtin_interfaces.msg import Time

        if self.sim_t0 is None:
            t_ns = self.node.get_clock().now().nanoseconds
        else:
            t_ns = int((self.sim_t0[0] + time.monotonic() - self.sim_t0[1]) * 1e9)
        sec, nsec = divmod(t_ns - int(minus_s * 1e9), 1_000_000_000)
        return Time(sec=sec, nanosec=nsec)

    def _set_righting(self, req: Any, resp: Any) -> Any:
        self.righting_calls.append(bool(req.data))
        resp.success, resp.message = True, f"test server: righting {'on' if req.data else 'off'}"
        return resp

    def _reset(self, req: Any, resp: Any) -> Any:
        self.reset_calls += 1
        resp.success, resp.message = True, "test server: reset"
        return resp

    def _publish(self) -> None:
        import math

        Vector3Stamped, Odometry, _, _ = self._types
        stamp = self.now()
        if self.sim_t0 is not None:
            self._clock.publish(self._clock_cls(clock=stamp))
        m = Vector3Stamped()
        m.header.stamp, m.header.frame_id = stamp, "odom"
        m.vector.x = math.radians(self.bank_deg)
        m.vector.y = math.radians(self.pitch_deg)
        m.vector.z = math.radians(self.heading_deg)
        if self.attitude_on:
            self._att.publish(m)
        o = Odometry()
        o.header.stamp, o.header.frame_id = stamp, "odom"
        o.pose.pose.position.x, o.pose.pose.position.y = 3.0, 4.0
        o.twist.twist.linear.x = 2.5
        self._odom.publish(o)

    def _publish_slow(self) -> None:
        from diagnostic_msgs.msg import DiagnosticStatus, KeyValue

        _, _, NavSatFix, DiagnosticArray = self._types
        fix = NavSatFix()
        fix.header.stamp, fix.header.frame_id = self.now(self.fix_age_s), "gps"
        fix.status.status = 0
        fix.latitude, fix.longitude, fix.altitude = 47.4, 8.5, 500.0
        self._fix.publish(fix)
        arr = DiagnosticArray()
        arr.header.stamp = fix.header.stamp
        arr.status = [
            DiagnosticStatus(level=bytes([1]), name="strapdown_node: navigation",
                             message=self.diag_message, hardware_id="<b>strapdown</b>",
                             values=[KeyValue(key="phase", value="navigating"),
                                     KeyValue(key="righting", value="True"),
                                     KeyValue(key="<i>key</i>", value="<img src=x>")]),
            DiagnosticStatus(level=bytes([0]), name="gps_node", message="fix",
                             hardware_id="nmea",
                             values=[KeyValue(key="satellites", value="8"),
                                     KeyValue(key="hdop", value="1.10")]),
        ]
        self._diag.publish(arr)


@pytest.fixture
def fake_graph(ros: RosHarness) -> Iterator[FakeGraph]:
    g = FakeGraph(ros)
    try:
        yield g
    finally:
        g.close()


@pytest.fixture
def console_errors() -> Callable[[Any], list[str]]:
    def attach(page: Any) -> list[str]:
        errors: list[str] = []
        page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
        page.on("pageerror", lambda e: errors.append(f"pageerror: {e}"))
        return errors
    return attach


def docs_dir() -> Path:
    return repo_root() / "docs"
