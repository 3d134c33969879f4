"""The cockpit's cost: ``ins cockpit`` CPU at 20 Hz with a page open, the navigation's timing
(``ins/odom`` arrival − stamp, ``strapdown_node`` CPU) with and without it, and the page's
frame rate and stamp-to-page latency in headless chromium.

One graph (``daq_node`` on the simulated drive at 300 Hz, ``strapdown_node``) runs throughout;
the first window is measured without the cockpit (the baseline), the second with ``ins cockpit
--param update_rate_hz=20.0`` and one WebSocket client in this process (the cockpit's own cost,
no browser), the third with the page open in Debian's chromium (Playwright: frame rate and
latency; the browser itself takes CPU from the graph), and a last one without the cockpit again
(the baseline is both windows without it: the load of a shared machine drifts). Each window
is ``WINDOW_S`` long.
"""

from __future__ import annotations

import os
import re
import shutil
import threading
import time
from collections.abc import Iterable
from typing import Any

from benchcase import Figure, case, cpu_s
from harness import ProcessManager, RosHarness, repo_root

WINDOW_S = 20.0


def _pct(values: list[float], q: float) -> float:
    v = sorted(values)
    return v[min(len(v) - 1, int(len(v) * q))] if v else float("nan")


class _OdomLatency:
    """Arrival − header stamp of ``ins/odom`` in this process, ms."""

    def __init__(self, ros: RosHarness) -> None:
        from nav_msgs.msg import Odometry

        from ins_common.ros.qos import reliable

        self.samples: list[float] = []
        self.recording = False
        node = ros.node("bench_cockpit_odom")
        node.create_subscription(Odometry, "ins/odom", self._on, reliable(300))
        self._ros = ros
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _on(self, msg: Any) -> None:
        if self.recording:
            t = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
            self.samples.append((time.time() - t) * 1e3)

    def _spin(self) -> None:
        while not self._stop.is_set():
            self._ros.executor.spin_once(timeout_sec=0.05)

    def flowing(self, nav: Any, timeout_s: float = 90.0, settle_s: float = 3.0) -> None:
        """Wait until ``nav`` (a started strapdown_node) publishes ins/odom, then ``settle_s``."""
        deadline = time.monotonic() + timeout_s
        while not self.window(1.0):
            if time.monotonic() > deadline:
                raise RuntimeError(f"no ins/odom: {nav.output()[-1500:]}")
        time.sleep(settle_s)

    def window_with_cpu(self, seconds: float, pid: int) -> tuple[list[float], float]:
        """:meth:`window` and the CPU of process ``pid`` over it, % of one core."""
        c0, w0 = cpu_s(pid), time.monotonic()
        samples = self.window(seconds)
        return samples, 100.0 * (cpu_s(pid) - c0) / (time.monotonic() - w0)

    def window(self, seconds: float) -> list[float]:
        self.samples = []
        self.recording = True
        time.sleep(seconds)
        self.recording = False
        return list(self.samples)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5)


def _wait_output(proc: Any, pattern: str, timeout_s: float = 60.0) -> re.Match[str]:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        m = re.search(pattern, proc.output())
        if m:
            return m
        if not proc.running():
            break
        time.sleep(0.1)
    raise RuntimeError(f"{pattern!r} not seen: {proc.output()[-1500:]}")


def _ws_window(url: str, seconds: float, lat: _OdomLatency, procs: dict[str, int]
               ) -> dict[str, Any]:
    """The cockpit with one WebSocket client in this process (no browser): its CPU, the
    navigation's timing and the frames per second the client gets."""
    import asyncio

    import aiohttp

    async def client() -> int:
        frames = 0
        async with aiohttp.ClientSession() as s, \
                s.ws_connect(url.replace("http://", "ws://") + "ws") as w:
            await w.receive(timeout=10)
            await asyncio.sleep(2.0)
            c0 = {k: cpu_s(pid) for k, pid in procs.items()}
            lat.samples, lat.recording = [], True
            t0 = time.monotonic()
            while time.monotonic() - t0 < seconds:
                try:
                    await w.receive(timeout=1.0)
                    frames += 1
                except TimeoutError:
                    pass
            lat.recording = False
            dt = time.monotonic() - t0
            out["cpu"] = {k: 100.0 * (cpu_s(pid) - c0[k]) / dt for k, pid in procs.items()}
            out["ws_frames_per_s"] = frames / dt
        return frames

    out: dict[str, Any] = {}
    asyncio.run(client())
    out["odom_latency_ms"] = list(lat.samples)
    return out


def _page_window(url: str, seconds: float, lat: _OdomLatency, procs: dict[str, int]
                 ) -> dict[str, Any]:
    from playwright.sync_api import sync_playwright

    chromium = shutil.which("chromium")
    if chromium is None:
        raise RuntimeError("chromium is not installed (bash scripts/setup.sh as root)")
    out: dict[str, Any] = {}
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=chromium, args=["--no-sandbox"])
        page = browser.new_page(viewport={"width": 1280, "height": 760})
        page.goto(url)
        deadline = time.monotonic() + 30
        while not page.evaluate("window.cockpit && window.cockpit.frames > 20"):
            if time.monotonic() > deadline:
                raise RuntimeError("the page got no frames")
            page.wait_for_timeout(100)
        page.wait_for_timeout(2000)
        c0 = {k: cpu_s(pid) for k, pid in procs.items()}
        f0, w0 = page.evaluate("window.cockpit.frames"), time.monotonic()
        fps: list[float] = []
        page_lat: list[float] = []
        lat.samples, lat.recording = [], True
        while time.monotonic() - w0 < seconds:
            page.wait_for_timeout(250)
            fps.append(page.evaluate("window.cockpit.fps"))
            page_lat.append(page.evaluate("window.cockpit.latency_ms"))
        lat.recording = False
        w1 = time.monotonic()
        out["ws_frames_per_s"] = (page.evaluate("window.cockpit.frames") - f0) / (w1 - w0)
        out["cpu"] = {k: 100.0 * (cpu_s(pid) - c0[k]) / (w1 - w0) for k, pid in procs.items()}
        out["fps"] = fps[4:] or fps
        out["page_latency_ms"] = [v for v in page_lat if v is not None]
        out["odom_latency_ms"] = list(lat.samples)
        docs = os.environ.get("INS_BENCH_SCREENSHOT")
        if docs:
            page.screenshot(path=docs)
        browser.close()
    return out


@case("cockpit.live")
def cockpit_live() -> Iterable[Figure]:
    """ins cockpit at 20 Hz beside the graph: its CPU, the navigation with/without it, page fps."""
    procs = ProcessManager(repo_root() / "ros2_ws" / "install",
                           repo_root() / "bench" / "results" / "cockpit_logs")
    ros = RosHarness()
    lat = _OdomLatency(ros)
    try:
        daq = procs.start("ins_daq_driver", "daq_node", [
            "--ros-args", "-p", "backend:=sim", "-p", "sim_scenario:=drive",
            "-p", "rate_hz:=300.0"])
        nav = procs.start("ins_nav_core", "strapdown_node", [])
        lat.flowing(nav)
        without, nav_cpu_without = lat.window_with_cpu(WINDOW_S, nav.pid)
        cockpit = procs.start("ins_bringup", "ins", [
            "cockpit", "--port", "0", "--param", "update_rate_hz=20.0"], name="cockpit")
        url = _wait_output(cockpit, r"ins cockpit: (http://\S+)").group(1)
        ws = _ws_window(url, WINDOW_S, lat, {"cockpit": cockpit.pid, "nav": nav.pid})
        page = _page_window(url, WINDOW_S, lat, {"cockpit": cockpit.pid, "nav": nav.pid})
        procs.stop(cockpit)
        # a second window without the cockpit: the load of a shared machine drifts
        again, cpu_again = lat.window_with_cpu(WINDOW_S, nav.pid)
        without += again
        nav_cpu_without = (nav_cpu_without + cpu_again) / 2
        # the baseline of the cockpit's own cost: ins/attitude at every sample (the default
        # before attitude_rate_hz), one WebSocket client
        procs.stop(nav)
        procs.stop(daq)  # again from the drive's rest, where the navigation initialises
        daq = procs.start("ins_daq_driver", "daq_node", [
            "--ros-args", "-p", "backend:=sim", "-p", "sim_scenario:=drive",
            "-p", "rate_hz:=300.0"], name="daq_node_2")
        nav = procs.start("ins_nav_core", "strapdown_node", [
            "--ros-args", "-p", "attitude_rate_hz:=0.0"], name="strapdown_full_rate")
        lat.flowing(nav)
        cockpit = procs.start("ins_bringup", "ins", [
            "cockpit", "--port", "0", "--param", "update_rate_hz=20.0"], name="cockpit_full")
        url = _wait_output(cockpit, r"ins cockpit: (http://\S+)").group(1)
        full = _ws_window(url, WINDOW_S, lat, {"cockpit": cockpit.pid, "nav": nav.pid})
        del daq
    finally:
        lat.close()
        procs.stop_all()
        ros.close()
    with_ = ws["odom_latency_ms"]
    yield Figure("cockpit CPU at 20 Hz, one WebSocket client", ws["cpu"]["cockpit"],
                 "% of one core", baseline=full["cpu"]["cockpit"],
                 baseline_name="the same, ins/attitude at every sample (attitude_rate_hz 0)",
                 goal="<= 5")
    yield Figure("WebSocket frames per second (20 Hz)", ws["ws_frames_per_s"], "1/s",
                 goal=">= 20")
    yield Figure("ins/odom stamp to arrival p50, with the cockpit", _pct(with_, 0.5), "ms",
                 baseline=_pct(without, 0.5), baseline_name="without the cockpit")
    yield Figure("ins/odom stamp to arrival p99, with the cockpit", _pct(with_, 0.99), "ms",
                 baseline=_pct(without, 0.99), baseline_name="without the cockpit")
    yield Figure("strapdown_node CPU, with the cockpit", ws["cpu"]["nav"], "% of one core",
                 baseline=nav_cpu_without, baseline_name="without the cockpit")
    yield Figure("cockpit CPU at 20 Hz, page open in chromium", page["cpu"]["cockpit"],
                 "% of one core", goal="<= 5")
    yield Figure("WebSocket frames received by the page", page["ws_frames_per_s"], "1/s",
                 goal=">= 20")
    yield Figure("page frame rate (headless chromium) p50", _pct(page["fps"], 0.5), "fps",
                 goal=">= 30")
    yield Figure("page frame rate (headless chromium) min", min(page["fps"]), "fps")
    yield Figure("ins/attitude stamp to page p50", _pct(page["page_latency_ms"], 0.5), "ms",
                 goal="< 100")
    yield Figure("ins/attitude stamp to page p95", _pct(page["page_latency_ms"], 0.95), "ms")
